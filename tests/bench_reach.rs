//! `kiste bench reach` maps where a deployment's planner can pick a lone parcel. The parcel
//! cell (`configs/parcel-cell.ron`: the KR 150 on a pedestal, a 1.1 m lance) picks one in
//! every corner of the container's floor; the same cell with the robot on the floor and a
//! 0.9 m lance (how it stood before) picks none there: the arm meets the walls.

mod common;

use common::Sandbox;

/// Runs the map of `deployment` over the floor's four corners; the JSON and the exit code.
fn corners(sb: &Sandbox, deployment: &str) -> (serde_json::Value, Option<i32>) {
    let out = sb.run(&[
        "bench",
        "reach",
        deployment,
        "--grid",
        "2x2",
        "--heights",
        "0.12",
        "--budget",
        "5",
    ]);
    let v = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{deployment}: no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (v, out.status.code())
}

#[test]
fn the_parcel_cell_reaches_the_floors_corners_where_the_floor_robot_does_not() {
    let sb = Sandbox::new("bench-reach");
    let (v, code) = corners(&sb, "configs/parcel-cell.ron");
    assert_eq!(v["total"], 4, "{v}");
    assert_eq!(v["picked"], 4, "{v}");
    assert_eq!(
        v["layers"][0]["map"],
        serde_json::json!(["##", "##"]),
        "{v}"
    );
    assert!(v["robot_time_s"]["median"].as_f64().unwrap() > 0.0, "{v}");
    assert_eq!(code, Some(0));

    // The same deployment with the robot on the floor of the reference cell and the lance
    // 0.9 m long.
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/configs/parcel-cell.ron")).unwrap();
    let floor = text
        .replace(
            "configs/cells/pedestal-cell.ron",
            "configs/cells/reference-cell.ron",
        )
        .replace("xyz: (0.0, 0.0, 1.1)", "xyz: (0.0, 0.0, 0.9)")
        .replace("to: 1.05)", "to: 0.85)")
        .replace("from: 1.05, to: 1.1)", "from: 0.85, to: 0.9)");
    assert_ne!(floor, text);
    let file = sb.dir.join("floor-cell.ron");
    std::fs::write(&file, floor).unwrap();
    let (v, code) = corners(&sb, file.to_str().unwrap());
    assert_eq!(v["total"], 4, "{v}");
    assert_eq!(v["picked"], 0, "{v}");
    assert_eq!(v["failures"]["no approach"], 4, "{v}");
    assert_eq!(code, Some(1));
}

#[test]
fn bad_reach_options_are_refused_before_anything_is_planned() {
    let sb = Sandbox::new("bench-reach-args");
    for (args, what) in [
        (vec!["--grid", "3"], "--grid 3"),
        (vec!["--heights", "0.1,x"], "--heights 0.1,x"),
        (vec!["--budget", "-1"], "--budget -1"),
        (vec!["--tilts", "2"], "--tilts 2"),
    ] {
        let mut all = vec!["bench", "reach", "configs/parcel-cell.ron"];
        all.extend(args);
        let out = sb.run(&all);
        assert_eq!(out.status.code(), Some(2), "{all:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(what), "{all:?}: {err}");
    }
    let out = sb.run(&[
        "bench",
        "reach",
        "configs/parcel-cell.ron",
        "--planner",
        "vision",
    ]);
    assert_ne!(out.status.code(), Some(0));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("'vision'"), "{err}");
}
