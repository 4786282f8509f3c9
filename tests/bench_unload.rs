//! `kiste bench unload` runs a deployment's picking pipeline offline, pick after pick, each
//! pick executed in the simulated world and checked by the simulated robot's own collision
//! check. The pile of `configs/scenes/seed11-flush-against-the-back-wall.ron` (a parcel
//! standing flush against the back wall, gripped off its centre, met the wall in the hour's
//! soak) is emptied without a collision; bad input is refused with the file named.

mod common;

use common::Sandbox;

#[test]
fn the_captured_pile_is_unloaded_offline_without_a_collision() {
    let sb = Sandbox::new("bench-unload");
    let scene = "configs/scenes/seed11-flush-against-the-back-wall.ron";
    let out = sb.run(&["bench", "unload", "--scene", scene, "--seed", "1"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON ({e}): {}", String::from_utf8_lossy(&out.stderr)));
    let c = &v["containers"][0];
    assert_eq!(c["parcels"], 5, "{v}");
    let done = ["automatic", "operator", "by_hand"]
        .iter()
        .map(|k| c[k].as_u64().unwrap())
        .sum::<u64>();
    assert_eq!(done, 5, "{v}");
    assert_eq!(c["left"], 0, "{v}");
    assert!(c["automatic"].as_u64().unwrap() >= 1, "{v}");
    assert_eq!(v["contacts"], 0, "{v}");
    assert_eq!(out.status.code(), Some(0), "{v}");
}

#[test]
fn a_missing_scene_file_is_named_and_nothing_runs() {
    let sb = Sandbox::new("bench-unload-bad");
    let out = sb.run(&[
        "bench",
        "unload",
        "--scene",
        "configs/scenes/no-such-pile.ron",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such-pile.ron"), "{err}");
    assert!(out.stdout.is_empty());
}
