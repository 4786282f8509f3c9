//! The three sensor deployments (`configs/sensor-laser.ron`, `sensor-pmd.ron`,
//! `sensor-replay.ron`) differ in exactly one line, and each, deployed as real processes,
//! feeds the same checking consumer with valid clouds of the container region.

mod common;

use std::time::Duration;

use common::{Sandbox, port_count, shm_files};

const VARIANTS: [&str; 3] = ["laser", "pmd", "replay"];

fn file(variant: &str) -> String {
    format!("configs/sensor-{variant}.ron")
}

fn read(variant: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file(variant));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_variants_differ_only_in_the_sensor_line() {
    let laser = read("laser");
    let base: Vec<&str> = laser.lines().collect();
    for variant in ["pmd", "replay"] {
        let text = read(variant);
        let other: Vec<&str> = text.lines().collect();
        assert_eq!(base.len(), other.len(), "{variant}: line count differs");
        let differing: Vec<(usize, &str)> = base
            .iter()
            .zip(&other)
            .enumerate()
            .filter(|(_, (a, b))| a != b)
            .map(|(i, (_, b))| (i + 1, *b))
            .collect();
        assert_eq!(differing.len(), 1, "{variant}: {differing:#?}");
        assert!(
            differing[0].1.trim_start().starts_with("\"sensor\":"),
            "{variant}: the differing line is not the sensor line: {}",
            differing[0].1
        );
    }
}

fn deploy_and_check(variant: &str) {
    let sb = Sandbox::new(&format!("sw-{variant}"));
    let name = format!("sw-{variant}");
    let report_path = sb.dir.join("report.json");
    let out = sb.run(&[
        "deploy",
        &file(variant),
        "--name",
        &name,
        "--duration",
        "5s",
        "--report",
        report_path.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{variant}: deploy failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    for c in ["scene", "sensor", "check"] {
        let entry = &r["components"][c];
        assert_eq!(entry["restarts"], 0, "{variant}: {c} restarted: {entry}");
        assert_eq!(entry["state"], "running", "{variant}: {c}: {entry}");
    }
    let accepted = port_count(&r, "check", "accepted", "sent");
    let rejected = port_count(&r, "check", "rejected", "sent");
    let sent = port_count(&r, "sensor", "cloud", "sent");
    let received = port_count(&r, "check", "cloud", "received");
    assert!(accepted >= 3, "{variant}: only {accepted} clouds accepted");
    assert_eq!(rejected, 0, "{variant}: {rejected} clouds rejected");
    assert_eq!(accepted, received, "{variant}: every received cloud judged");
    assert!(
        sent >= received,
        "{variant}: {sent} sent, {received} received"
    );
    assert_eq!(port_count(&r, "sensor", "faults", "sent"), 0, "{variant}");
    assert_eq!(port_count(&r, "check", "cloud", "dropped"), 0, "{variant}");
    // The scene component published its world state; the simulated sensors took it.
    assert!(port_count(&r, "scene", "world", "sent") >= 1);
    if variant != "replay" {
        assert!(
            port_count(&r, "sensor", "world", "received") >= 1,
            "{variant}"
        );
    }
    assert_eq!(r["shm_left"].as_array().map(Vec::len), Some(0), "{variant}");
    let prefix = format!("ks_{name}_");
    assert!(shm_files(&prefix).is_empty(), "{:?}", shm_files(&prefix));
}

#[test]
fn laser_variant_feeds_the_consumer() {
    deploy_and_check(VARIANTS[0]);
}

#[test]
fn pmd_variant_feeds_the_consumer() {
    deploy_and_check(VARIANTS[1]);
}

#[test]
fn replay_variant_feeds_the_consumer() {
    deploy_and_check(VARIANTS[2]);
}

#[test]
fn all_variants_validate() {
    let sb = Sandbox::new("sw-validate");
    for v in VARIANTS {
        let out = sb.run(&["validate", &file(v)]);
        assert!(
            out.status.success(),
            "{v}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// `kiste swap` replaces the running laser scanner by a replay and then by the PMD camera:
/// the consumer is never restarted, keeps judging clouds from each new sensor, and the swap
/// reports its gap in data.
#[test]
fn the_sensor_is_swapped_at_run_time_without_restarting_the_consumer() {
    let mut sb = Sandbox::new("sw-live");
    let name = "sw-live";
    let d = sb.deploy_bg(
        std::path::Path::new(&file("laser")),
        &["--name", name, "--quiet"],
    );
    let accepted = |s: &serde_json::Value| port_count(s, "check", "accepted", "sent");
    let before = sb.wait_status(name, Duration::from_secs(60), "laser clouds", |s| {
        accepted(s) >= 2
    });
    let check_pid = before["components"]["check"]["pid"].as_u64();
    let scene_pid = before["components"]["scene"]["pid"].as_u64();
    assert!(check_pid.is_some(), "{before:#}");

    let replay = sb.file(
        "replay.ron",
        "(path: \"configs/clouds/reference-scene-laser.ply\", sensor_id: \"laser\")",
    );
    let pmd = sb.file(
        "pmd.ron",
        "(scene: \"configs/cells/reference-scene.ron\", sensor: \"configs/sensors/pmd-flange.ron\", \
         flange: Some((xyz: (2.0, 0.0, 2.4), rpy: Some((3.14159265, 0.0, 0.0)))))",
    );
    let mut last = before;
    for (new_type, config) in [("cloud-replay", &replay), ("pmd-camera", &pmd)] {
        let out = sb.run(&[
            "swap",
            name,
            "sensor",
            "--type",
            new_type,
            "--config",
            config.to_str().unwrap(),
        ]);
        let msg = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "swap to {new_type}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(msg.contains(&format!("to '{new_type}'")), "{msg}");
        assert!(msg.contains("'check.cloud' longest gap"), "{msg}");
        let seen = accepted(&last);
        let after = sb.wait_status(name, Duration::from_secs(60), new_type, |s| {
            accepted(s) >= seen + 2
        });
        assert_eq!(after["components"]["check"]["pid"].as_u64(), check_pid);
        assert_eq!(after["components"]["scene"]["pid"].as_u64(), scene_pid);
        assert_eq!(after["components"]["sensor"]["type"], new_type, "{after:#}");
        assert_eq!(port_count(&after, "check", "rejected", "sent"), 0);
        last = after;
    }
    assert!(sb.run(&["stop", name]).status.success());
    sb.wait(d, Duration::from_secs(30));
    let prefix = format!("ks_{name}_");
    assert!(shm_files(&prefix).is_empty(), "{:?}", shm_files(&prefix));
}
