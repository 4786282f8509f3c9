//! `kill -9` of the motion generator in the middle of a motion (`configs/motion-sim.ron`):
//! the simulated robot must brake within its limits and report the set-point time-out, and
//! after the supervisor restarts the generator (`restart: OnFailure`) motion must resume
//! from the robot's actual state without a jump — no limit violation at any time, and paths
//! complete again.

mod common;
mod motion_support;

use std::time::{Duration, Instant};

use common::{Sandbox, port_count, shm_files};
use kiste_interfaces::{MotionState, robot_faults};
use motion_support::{Observer, continuity, robot_limit_ratios, speed};

#[test]
fn killed_generator_brakes_the_robot_and_motion_resumes_without_a_jump() {
    let mut sb = Sandbox::new("mkill");
    let name = "ms-kill";
    let report_path = sb.dir.join(format!("{name}.json"));
    // The generator restarts after 1.5 s, when the braked robot is surely at rest: what is
    // tested is the brake and a restart from the resting robot. (Restarted within the brake,
    // the generator takes the robot over while it still moves; that timing varies with the
    // machine's load.)
    let deployment = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/motion-sim.ron"
    ))
    .unwrap();
    let generator_restart = "restart: OnFailure(max: 3),
        ),
        \"robot\"";
    assert!(
        deployment.contains(generator_restart),
        "the generator entry changed shape"
    );
    let file = sb.file(
        "motion-sim.ron",
        &deployment.replacen(
            generator_restart,
            "restart: OnFailure(max: 3),
            backoff: (initial_ms: 1500, max_ms: 1500),
        ),
        \"robot\"",
            1,
        ),
    );
    let d = sb.deploy_bg(
        &file,
        &["--name", name, "--report", report_path.to_str().unwrap()],
    );
    let observer = Observer::start(&sb.run_dir(name), "generator", "robot");
    // a path is running fast
    observer.wait_for(Duration::from_secs(60), "fast motion", |s, _| {
        s.state == MotionState::Moving as u32 && speed(s) > 0.5
    });
    let status = sb.status(name).expect("status");
    let pid = status["components"]["generator"]["pid"].as_u64().unwrap() as i32;
    let completed_before = port_count(&status, "paths", "completed", "sent");
    // SAFETY: killing the generator process of our own deployment.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let killed_at = Instant::now();
    // the robot notices, brakes and comes to rest
    // (Any state since the kill: the rest before the restarted generator takes over can last
    // a single cycle.)
    let braked = observer.wait_for_state(Duration::from_secs(10), "robot at rest", |r| {
        r.faults & robot_faults::SETPOINT_TIMEOUT != 0 && r.velocity.iter().all(|v| *v == 0.0)
    });
    assert_eq!(braked.limit_violations, 0);
    assert_eq!(braked.setpoint_timeouts, 1);
    let brake_time = killed_at.elapsed();
    // restarted, and paths complete again
    sb.wait_status(name, Duration::from_secs(30), "generator restarted", |s| {
        s["components"]["generator"]["restarts"].as_u64() == Some(1)
            && s["components"]["generator"]["state"] == "running"
    });
    sb.wait_status(
        name,
        Duration::from_secs(60),
        "paths after the restart",
        |s| port_count(s, "paths", "completed", "sent") >= completed_before + 2,
    );
    let out = sb.run(&["stop", name]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = sb.wait(d, Duration::from_secs(30));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = observer.finish();

    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    assert_eq!(r["components"]["generator"]["restarts"], 1);
    assert_eq!(port_count(&r, "robot", "violations", "sent"), 0);
    assert_eq!(port_count(&r, "robot", "timeouts", "sent"), 1);
    assert_eq!(r["shm_left"].as_array().unwrap().len(), 0);
    assert!(shm_files(&format!("ks_{name}_")).is_empty());

    // no violation at any time; the braking stayed within the velocity and acceleration limits
    assert!(
        rec.states.iter().all(|s| s.limit_violations == 0),
        "{:?}",
        rec.events
    );
    let (rv, ra) = robot_limit_ratios(&rec.states);
    assert!(
        rv <= 1.0 + 1e-6 && ra <= 1.0 + 1e-6,
        "robot at {rv}×vmax, {ra}×amax"
    );
    assert_eq!(rec.events.len(), 1, "{:?}", rec.events);
    // the new incarnation's first set-point is the robot's actual (resting) position
    let first_new = rec
        .setpoints
        .iter()
        .enumerate()
        .skip(1)
        .find(|(_, (h, _))| h.seq == 1)
        .map(|(i, (_, s))| (i, *s))
        .expect("set-points of the restarted generator");
    let (_, sp) = first_new;
    let at_rest = rec
        .states
        .iter()
        .rev()
        .find(|s| s.stamp_ns <= sp.stamp_ns + 24_000_000 && s.velocity.iter().all(|v| *v == 0.0))
        .expect("robot state at rest before the restart");
    // The robot's last braking cycle reports velocity 0 while its servo still settles by a
    // few µrad; the generator starts from whichever of those states it read. A jump would
    // be of the order of the motion before the kill (mrad per cycle).
    for i in 0..6 {
        assert!(
            (sp.position[i] - at_rest.position[i]).abs() < 1e-5,
            "restart jumped on axis {i}: {sp:?} vs {at_rest:?}"
        );
        assert_eq!(sp.velocity[i], 0.0);
    }
    // and the new stream is continuous
    let c = continuity(&rec.setpoints, 12_000_000);
    assert!(
        c.max_position_error < 1e-4 && c.max_velocity_error < 1e-2,
        "{c:?}"
    );
    // motion resumed: the robot follows set-points again, without faults
    let last = rec.states.last().unwrap();
    assert_eq!(last.faults, 0, "{last:?}");
    assert_eq!(last.enabled, 1);
    eprintln!(
        "kill -9: robot at rest {brake_time:?} after the kill, {} set-points, {c:?}",
        rec.setpoints.len()
    );
}
