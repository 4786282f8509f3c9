//! The automatic unloading cycle end to end, as real processes: `configs/parcel-cell.ron`
//! (scene with the 40-parcel reference container, laser, vision, collision model, strategy,
//! planner, sequencer, motion generator, RSI driver, simulated KR 150 over UDP), shortened for
//! CI by the sequencer's `max_picks`: the first parcels are unloaded to the drop-off, and the
//! simulated robot's independent true-scene check counts no collision and no limit violation.
//! (Emptying the whole container is `kiste deploy configs/parcel-cell.ron`.)

mod common;
mod rsi_support;

use common::{Sandbox, shm_files};
use rsi_support::free_udp_port;

/// Parcels a run unloads before the sequencer reports the job done.
const PICKS: u64 = 2;
/// The same with faults injected: long enough for every planned kill to fall inside it.
const CHAOS_PICKS: u64 = 3;

fn repo_file(path: &str) -> String {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Deploys the cell shortened to `picks` picks on a free RSI port (`extra` arguments
/// appended) and returns the parsed report, the stdout and the tail of the log; panics with
/// both if the deployment failed.
fn unload(
    sb: &Sandbox,
    name: &str,
    picks: u64,
    extra: &[&str],
) -> (serde_json::Value, String, String) {
    // An attempt can fail (no vacuum, no path, a stage killed by a test and timing out): allow
    // more failures in a row than the cell's three before operator help, which no one gives
    // here. The report still counts every failure.
    unload_cell(sb, "configs/parcel-cell.ron", name, picks, extra)
}

/// As [`unload`], for the deployment file `cell` (shaped like `configs/parcel-cell.ron`).
fn unload_cell(
    sb: &Sandbox,
    cell: &str,
    name: &str,
    picks: u64,
    extra: &[&str],
) -> (serde_json::Value, String, String) {
    deploy_cell(
        sb,
        cell,
        name,
        &format!("max_picks: Some({picks}), max_failures: 8, "),
        "",
        extra,
    )
}

/// As [`unload`], with `sequencer_fields` and `scene_fields` (fields and a trailing comma)
/// set in the sequencer's and the scene's config.
fn unload_with(
    sb: &Sandbox,
    name: &str,
    sequencer_fields: &str,
    scene_fields: &str,
    extra: &[&str],
) -> (serde_json::Value, String, String) {
    deploy_cell(
        sb,
        "configs/parcel-cell.ron",
        name,
        sequencer_fields,
        scene_fields,
        extra,
    )
}

/// As [`unload_with`], for the deployment file `cell`.
fn deploy_cell(
    sb: &Sandbox,
    cell: &str,
    name: &str,
    sequencer_fields: &str,
    scene_fields: &str,
    extra: &[&str],
) -> (serde_json::Value, String, String) {
    deploy_text(
        sb,
        &repo_file(cell),
        name,
        sequencer_fields,
        scene_fields,
        extra,
    )
}

/// As [`deploy_cell`], for the deployment's text.
fn deploy_text(
    sb: &Sandbox,
    deployment: &str,
    name: &str,
    sequencer_fields: &str,
    scene_fields: &str,
    extra: &[&str],
) -> (serde_json::Value, String, String) {
    assert!(deployment.matches("49153").count() >= 2);
    let sequencer = "type: \"sequencer\",\n            config: (";
    let scene = "type: \"scene\",\n            config: (";
    assert!(
        deployment.contains(sequencer) && deployment.contains(scene),
        "the sequencer or the scene entry changed shape"
    );
    let port = free_udp_port();
    let file = sb.file(
        "parcel-cell.ron",
        &deployment
            .replace(sequencer, &format!("{sequencer}{sequencer_fields}"))
            .replace(scene, &format!("{scene}{scene_fields}"))
            .replace("49153", &port.to_string()),
    );
    let report_path = sb.dir.join("report.json");
    let out = sb
        .kiste()
        .env("RUST_LOG", "info")
        .arg("deploy")
        .arg(&file)
        .args(["--name", name, "--duration", "240s", "--quiet", "--report"])
        .arg(&report_path)
        .args(extra)
        .output()
        .expect("run kiste deploy");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    let tail = lines[lines.len().saturating_sub(60)..].join("\n");
    assert!(out.status.success(), "deploy failed:\n{stdout}\n{tail}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    (r, stdout, tail)
}

/// What every run must show: the sequencer done after its picks, each parcel at the drop-off
/// with its metrics, no collision, no limit violation, nothing lost or left behind.
fn assert_unloaded(
    sb: &Sandbox,
    r: &serde_json::Value,
    name: &str,
    picks: u64,
    stdout: &str,
    tail: &str,
) {
    let cell = &r["cell"];
    // Every port of the deploy command closed before its domain was removed (iceoryx2 warns
    // of "a corrupted system" when a port outlives its files).
    assert!(
        !stdout.contains("already removed") && !tail.contains("already removed"),
        "{stdout}\n{tail}"
    );
    // On a failure: what the sequencer and the planner warned of, what the simulated robot
    // hit, and what the sequencer did about lost paths (the logs of this run).
    let log_lines = |component: &str, needle: &str| {
        std::fs::read_to_string(sb.run_dir(name).join(format!("logs/{component}.log")))
            .unwrap_or_default()
            .lines()
            .filter(|l| l.contains(needle))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(
        cell["final_state"],
        "Done",
        "{cell:#}\n{}\n{}\n{}",
        log_lines("sequencer", "WARN"),
        log_lines("sequencer", "path lost"),
        log_lines("planner", "WARN")
    );
    assert_eq!(cell["parcels_unloaded"], picks, "{cell:#}");
    // The scene (ground truth) removed that many parcels at the drop-off.
    let scene_log =
        std::fs::read_to_string(sb.run_dir(name).join("logs/scene.log")).expect("the scene's log");
    assert_eq!(
        scene_log.matches("Removed(").count() as u64,
        picks,
        "{scene_log}\nscene: {:#}\ncell: {cell:#}\n{tail}",
        r["components"]["scene"]
    );
    assert_eq!(cell["job_done"], true, "{stdout}\n{tail}");
    assert_eq!(
        cell["collisions"],
        0,
        "{cell:#}\n{}\n{}\n{tail}",
        log_lines("robot", "collision"),
        log_lines("sequencer", "path lost")
    );
    assert_eq!(cell["limit_violations"], 0, "{cell:#}");
    assert_eq!(cell["lost_messages"], 0, "{cell:#}");
    let reports = cell["picks"].as_array().unwrap();
    let done: Vec<&serde_json::Value> = reports.iter().filter(|p| p["succeeded"] == true).collect();
    assert_eq!(done.len() as u64, picks);
    for p in &done {
        assert!(p["execution_s"].as_f64().unwrap() > 0.5, "{p}");
        assert!(p["scan_to_first_setpoint_s"].as_f64().unwrap() > 0.0, "{p}");
        assert!(p["planning_s"].as_f64().unwrap() > 0.0, "{p}");
    }
    assert_eq!(r["shm_left"].as_array().map(Vec::len), Some(0));
    let prefix = format!("ks_{name}_");
    assert!(shm_files(&prefix).is_empty(), "{:?}", shm_files(&prefix));
}

#[test]
fn the_cell_unloads_parcels_to_the_drop_off_without_collisions() {
    let sb = Sandbox::new("unload");
    let (r, stdout, tail) = unload(&sb, "unload", PICKS, &[]);
    assert_unloaded(&sb, &r, "unload", PICKS, &stdout, &tail);
    for (name, c) in r["components"].as_object().unwrap() {
        assert_eq!(c["restarts"], 0, "{name} restarted: {c}");
    }
}

/// `configs/parcel-cell-pmd.ron`: the PMD camera on the flange, two frames per scan fused
/// along the sequencer's scan sweep, instead of the tilting laser.
#[test]
fn the_pmd_cell_unloads_parcels_seen_by_the_camera_on_the_flange() {
    let sb = Sandbox::new("unload-pmd");
    let (r, stdout, tail) =
        unload_cell(&sb, "configs/parcel-cell-pmd.ron", "unloadpmd", PICKS, &[]);
    assert_unloaded(&sb, &r, "unloadpmd", PICKS, &stdout, &tail);
    // Every cloud the camera sent was two frames, one from each scan pose.
    let log = |c: &str| {
        std::fs::read_to_string(sb.run_dir("unloadpmd").join(format!("logs/{c}.log")))
            .unwrap_or_default()
    };
    let sequencer = log("sequencer");
    let scans = sequencer
        .lines()
        .filter(|l| l.contains("StateEntered (Scanning)"))
        .count();
    assert!(scans >= PICKS as usize, "{sequencer}");
    let pmd = &r["components"]["pmd"];
    assert_eq!(pmd["restarts"], 0, "{pmd:#}");
    let (triggers, clouds) = (
        pmd["ports"]["trigger"]["received"].as_u64().unwrap(),
        pmd["ports"]["cloud"]["sent"].as_u64().unwrap(),
    );
    assert!(clouds >= PICKS && triggers == 2 * clouds, "{pmd:#}");
    assert!(log("vision").contains("grasps found"), "{}", log("vision"));
}

/// Vision, planner, strategy and collision model are killed with SIGKILL while picks are
/// under way; each is restarted and the cycle recovers.
#[test]
fn killed_perception_and_planning_components_restart_and_the_cycle_recovers() {
    let sb = Sandbox::new("chaos");
    let spec = "vision@5s,planner@10s,strategy@15s,collision@20s";
    let (r, stdout, tail) = unload(&sb, "chaos", CHAOS_PICKS, &["--chaos", spec]);
    assert_unloaded(&sb, &r, "chaos", CHAOS_PICKS, &stdout, &tail);
    let kills = r["chaos"].as_array().expect("the report lists the kills");
    for k in ["vision", "planner", "strategy", "collision"] {
        let event = kills
            .iter()
            .find(|e| e["component"] == k)
            .unwrap_or_else(|| panic!("{k} was not killed: {kills:?} (the job ended first?)"));
        assert_eq!(event["killed"], true, "{event}");
        assert!(
            r["components"][k]["restarts"].as_u64().unwrap() >= 1,
            "{k}: {}",
            r["components"][k]
        );
    }
    for k in ["generator", "rsi", "robot", "scene", "sequencer"] {
        assert_eq!(
            r["components"][k]["restarts"], 0,
            "{k}: {}",
            r["components"][k]
        );
    }
}

/// The motion generator is killed with SIGKILL while the robot moves: the RSI driver brakes
/// the robot within its limits, the generator restarts from the robot's actual state, the
/// sequencer sends the interrupted path again, and the cycle goes on.
#[test]
fn a_killed_motion_generator_brakes_the_robot_and_the_cycle_continues() {
    let sb = Sandbox::new("genkill");
    let (r, stdout, tail) = unload(&sb, "genkill", PICKS, &["--chaos", "generator@9s"]);
    assert_unloaded(&sb, &r, "genkill", PICKS, &stdout, &tail);
    assert_eq!(r["chaos"][0]["killed"], true, "{}", r["chaos"]);
    assert_eq!(r["components"]["generator"]["restarts"], 1);
    // the driver lost the set-point stream once and braked
    let link = r["components"]["rsi"]["ports"]["setpoint_faults"]["sent"]
        .as_u64()
        .unwrap();
    assert!(link >= 1, "{}", r["components"]["rsi"]);
    for k in ["rsi", "robot", "sequencer", "planner"] {
        assert_eq!(r["components"][k]["restarts"], 0, "{k}");
    }
}

/// The soak, shortened for CI: a container of two parcels, filled again whenever it is empty
/// (`--refill`), unloaded twice. Every parcel reaches the drop-off, nothing collides, no
/// message is lost, every component reports its memory, nothing is left behind. (The
/// hour-long soak: `kiste deploy configs/parcel-cell.ron --duration 1h --refill`.)
#[test]
fn parcels_no_grasp_can_move_are_taken_out_by_hand_and_the_container_is_emptied() {
    // Four parcels the README cell left with seed 8: the top one 31° steep against the front
    // wall, out of the lance's reach, the others under it (configs/scenes/…).
    let scene = "configs/scenes/seed8-stuck-by-the-front-wall.ron";
    let deployment = repo_file("configs/parcel-cell.ron");
    let cell_file = "scene: \"configs/cells/pedestal-cell.ron\"";
    assert_eq!(
        deployment.matches(cell_file).count(),
        2,
        "the scene's and the laser's"
    );
    let deployment = deployment.replace(cell_file, &format!("scene: \"{scene}\""));
    let sb = Sandbox::new("byhand");
    let (r, stdout, tail) =
        deploy_text(&sb, &deployment, "byhand", "empty_confirm: 3.0, ", "", &[]);
    let cell = &r["cell"];
    assert_eq!(cell["final_state"], "Done", "{cell:#}\n{stdout}\n{tail}");
    assert_eq!(cell["job_done"], true, "{cell:#}");
    // Nothing left in the cell, some of it taken out by hand, the rest unloaded.
    assert_eq!(cell["parcels_left"], 0, "{cell:#}\n{stdout}");
    let by_hand = cell["parcels_removed_by_hand"].as_u64().unwrap();
    assert!(by_hand >= 1, "{cell:#}");
    assert_eq!(
        cell["parcels_unloaded"].as_u64().unwrap() + by_hand,
        4,
        "{cell:#}"
    );
    assert!(stdout.contains("taken out by hand"), "{stdout}");
    assert_eq!(cell["collisions"], 0, "{cell:#}");
    assert_eq!(cell["limit_violations"], 0, "{cell:#}");
    assert_eq!(cell["lost_messages"], 0, "{cell:#}");
    let scene_log = std::fs::read_to_string(sb.run_dir("byhand").join("logs/scene.log"))
        .expect("the scene's log");
    assert_eq!(
        scene_log.matches("RemovedByHand(").count() as u64,
        by_hand,
        "{scene_log}"
    );
    assert_eq!(r["shm_left"].as_array().map(Vec::len), Some(0));
    assert!(shm_files("ks_byhand_").is_empty());
}

#[test]
fn refilled_containers_are_unloaded_again_and_nothing_is_lost_or_left() {
    const SOAK_PICKS: u64 = 4;
    let sb = Sandbox::new("refill");
    let (r, stdout, tail) = unload_with(
        &sb,
        "refill",
        &format!("max_picks: Some({SOAK_PICKS}), max_failures: 8, empty_rescan_period: 1.0, "),
        "parcels: Some(2), ",
        &["--refill"],
    );
    assert_unloaded(&sb, &r, "refill", SOAK_PICKS, &stdout, &tail);
    let scene_log = std::fs::read_to_string(sb.run_dir("refill").join("logs/scene.log"))
        .expect("the scene's log");
    // Emptied twice: refilled after the first, and after the second if the run lasted.
    assert!(
        scene_log.matches("container refilled").count() >= 1,
        "{scene_log}"
    );
    for (name, c) in r["components"].as_object().unwrap() {
        assert_eq!(c["restarts"], 0, "{name} restarted: {c}");
        assert!(
            !c["memory"]["samples"].as_array().unwrap().is_empty()
                && c["memory"]["growth_after_warmup_kb"].is_i64(),
            "{name}: {}",
            c["memory"]
        );
    }
}
