//! `configs/motion-rsi.ron` deployed for 25 s on a free port: path source → motion generator
//! → RSI driver ⇄ UDP ⇄ simulated KR 150 playing the KUKA controller. The robot must see no
//! limit violation and never be stopped (no RSI or set-point time-out), motion must happen,
//! late answers must be reported, and everything must be cleaned up. A second run stalls the
//! driver, the simulated controller and the whole cell on purpose (`SIGSTOP`, as a busy
//! machine does): still no limit violation, and motion resumes after every stall.

mod common;
mod rsi_support;

use std::time::Duration;

use common::{Sandbox, finished_report, processes_mentioning};
use rsi_support::{count_after, free_udp_port, link_summary, sent};

/// The deployment file on a free port, written into the sandbox.
fn motion_rsi(sb: &Sandbox) -> std::path::PathBuf {
    let template = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/motion-rsi.ron"),
    )
    .unwrap();
    assert!(
        template.matches("49152").count() >= 2,
        "the driver's port appears for the driver and for the robot"
    );
    let port = free_udp_port();
    sb.file(
        "motion-rsi.ron",
        &template.replace("49152", &port.to_string()),
    )
}

/// Processes stopped with `SIGSTOP`; continued when dropped (also when a test fails).
struct Frozen(Vec<i32>);

impl Frozen {
    fn new(pids: &[i32]) -> Self {
        for &p in pids {
            // SAFETY: signalling a component process of this test's own deployment.
            unsafe { libc::kill(p, libc::SIGSTOP) };
        }
        Frozen(pids.to_vec())
    }
}

impl Drop for Frozen {
    fn drop(&mut self) {
        for &p in &self.0 {
            // SAFETY: as above.
            unsafe { libc::kill(p, libc::SIGCONT) };
        }
    }
}

#[test]
fn stalls_of_driver_and_controller_cause_no_limit_violation_and_motion_resumes() {
    let mut sb = Sandbox::new("rmstall");
    let file = motion_rsi(&sb);
    let report_path = sb.dir.join("stalls.json");
    let report = report_path.to_str().unwrap();
    let run = sb.deploy_bg_logging(
        &file,
        &["--duration", "22s", "--report", report, "--quiet"],
        "info",
    );
    let status = sb.wait_status("motion-rsi", Duration::from_secs(60), "motion", |s| {
        s["components"]["robot"]["ports"]["state"]["sent"]
            .as_u64()
            .is_some_and(|n| n > 200)
    });
    let pid = |name: &str| status["components"][name]["pid"].as_i64().unwrap() as i32;
    let (driver, robot) = (pid("rsi"), pid("robot"));
    let all = [pid("paths"), pid("generator"), driver, robot];
    // A driver late for a few answers (the robot bridges), late long enough for the robot
    // to stop on its own, both stalled together, the controller alone, everything at once.
    let stalls: [(&[i32], u64); 6] = [
        (&[driver], 40),
        (&[driver], 40),
        (&[driver], 130),
        (&[driver, robot], 60),
        (&[robot], 130),
        (&all, 130),
    ];
    for (pids, ms) in stalls {
        let frozen = Frozen::new(pids);
        std::thread::sleep(Duration::from_millis(ms));
        drop(frozen);
        std::thread::sleep(Duration::from_millis(1800));
    }
    let out = sb.wait(run, Duration::from_secs(60));
    let r = finished_report(&out, &report_path);
    let robot = &r["components"]["robot"];
    assert_eq!(sent(&r, "robot", "violations"), 0, "{robot:#}");
    assert!(sent(&r, "robot", "late") > 0, "the stalls were not noticed");
    // Every cycle of the controller ran and was published, also those it caught up after a
    // stall of its own: one answered frame per cycle, or a late one.
    let (cycles, frames) = (sent(&r, "robot", "state"), sent(&r, "rsi", "state"));
    assert!(
        frames <= cycles && cycles <= frames + sent(&r, "robot", "late") + 1,
        "robot cycles {cycles}, frames answered {frames}"
    );
    // Motion resumed after each stall: the driver followed the stream most of the time.
    let line = link_summary(&sb.run_dir("motion-rsi"));
    let tracking = count_after(&line, "cycles tracking").expect("tracking cycles");
    assert!(2 * tracking > frames, "{line}");
    assert!(
        sent(&r, "paths", "completed") > 0,
        "{:#}",
        r["components"]["paths"]
    );
    assert_eq!(r["shm_left"].as_array().map(Vec::len), Some(0), "{r:#}");
}

#[test]
fn motion_over_rsi_runs_without_violations_or_time_outs() {
    let sb = Sandbox::new("rm");
    let file = motion_rsi(&sb);
    let report_path = sb.dir.join("motion-rsi.json");
    let out = sb
        .kiste()
        .env("RUST_LOG", "info")
        .arg("deploy")
        .arg(&file)
        .args(["--duration", "25s", "--quiet", "--report"])
        .arg(&report_path)
        .output()
        .expect("run kiste deploy");
    let r = finished_report(&out, &report_path);
    for name in ["paths", "generator", "rsi", "robot"] {
        let c = &r["components"][name];
        assert_eq!(c["state"], "running", "{name}: {c:#}");
        assert_eq!(c["restarts"], 0, "{name}: {c:#}");
    }
    // The robot: no limit violation, never stopped (neither an RSI time-out after too many
    // late answers nor a set-point time-out), late answers counted.
    assert_eq!(
        sent(&r, "robot", "violations"),
        0,
        "{:#}",
        r["components"]["robot"]
    );
    assert_eq!(
        sent(&r, "robot", "timeouts"),
        0,
        "{:#}",
        r["components"]["robot"]
    );
    let late = sent(&r, "robot", "late");
    let frames = sent(&r, "rsi", "state");
    let robot_cycles = sent(&r, "robot", "state");
    assert!(frames > 100, "the driver answered only {frames} frames");
    // Every robot cycle was a frame for the driver: answered in time, or late.
    assert!(
        frames <= robot_cycles && robot_cycles <= frames + late + 1,
        "robot cycles {robot_cycles}, frames answered {frames}, late {late}"
    );
    // Nothing but the robot talked to the driver, and nothing malformed.
    for port in ["malformed", "foreign", "stale"] {
        assert_eq!(sent(&r, "rsi", port), 0, "rsi.{port}");
    }
    // Lost or refused set-points (a stalled machine) are reported; the driver then brakes
    // within limits, which the zero violations above confirm.
    let _ = sent(&r, "rsi", "setpoint_faults");
    // Motion happened: paths were completed along the way.
    assert!(
        sent(&r, "paths", "completed") > 0,
        "{:#}",
        r["components"]["paths"]
    );
    // The generator's loop statistics are reported.
    let rt = &r["components"]["generator"]["rt"];
    assert!(rt["cycles"].as_u64().unwrap() > 100, "{rt}");
    assert!(rt["deadline_misses"].as_u64().is_some(), "{rt}");
    // The driver's link summary reports the late answers as the robot counted them.
    let line = link_summary(&sb.run_dir("motion-rsi"));
    let reported = count_after(&line, "late answers (robot)").expect("late answers in summary");
    assert!(
        reported <= late,
        "driver saw Delay {reported}, robot counted {late}"
    );
    assert_eq!(count_after(&line, "malformed"), Some(0), "{line}");
    // Everything was cleaned up.
    assert_eq!(r["shm_left"].as_array().map(Vec::len), Some(0), "{r:#}");
    assert!(
        processes_mentioning(sb.dir.to_str().unwrap()).is_empty(),
        "component processes left running"
    );
}
