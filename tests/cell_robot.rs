//! The cell with the moving simulated robot as real processes (path source → motion
//! generator → robot-sim): the `scene` component follows the robot's actual joint positions
//! through the KR 150's forward kinematics — every `contact` message carries the TCP pose of
//! the robot state it was computed from — and the PMD camera, fed by the same robot states,
//! fuses frames taken along the motion into clouds of the container below.

mod common;

use std::time::{Duration, Instant};

use common::{Sandbox, port_count};
use iceoryx2::prelude::*;
use kiste_deployer::rundir::RunInfo;
use kiste_interfaces::{GripperContact, NO_PARCEL, RobotState};
use kiste_realtime::ports::{FrameHeader, Ipc, Payload};
use kiste_realtime::runner::domain_config;
use kiste_scene::PoseConfig;
use kiste_scene::component::{RobotMount, pose_from_msg};

/// The robot swings axis 1 by ±0.25 rad with the flange 1.9 m above the container's front
/// half, tool pointing down (the robot-sim's initial position has axis 1 at 0).
const DEPLOYMENT: &str = r#"(
    name: "cr",
    components: {
        "paths": (type: "path-source", config: (
            targets: List([(0.25, -1.5708, 1.5708, 0.0, 1.5708, 0.0),
                           (-0.25, -1.5708, 1.5708, 0.0, 1.5708, 0.0)]),
            speed_scale: 0.3)),
        "generator": (type: "motion-generator", activity: Periodic(period_ms: 12),
                      config: (cycle_time: 0.012, max_waypoints: 64, limits: Kr150)),
        "robot": (type: "robot-sim", activity: Periodic(period_ms: 12),
                  config: (mode: Ports, setpoint_max_age: 0.03, robot: (step: 0.012))),
        "scene": (type: "scene", config: (scene: "configs/cells/reference-scene.ron")),
        "sensor": (type: "pmd-camera", activity: Triggered(by: ["trigger"], timeout_ms: Some(200)),
                   config: (scene: "configs/cells/reference-scene.ron",
                            sensor: "configs/sensors/pmd-flange.ron", fuse_frames: 2)),
        "check": (type: "cloud-check", config: (min_points: 2000, min_inside: 1500,
                                                min_inside_fraction: 0.3)),
    },
    connections: [
        (from: "paths.path", to: "generator.path", policy: Buffer(4)),
        (from: "generator.setpoint", to: "robot.setpoint", policy: Buffer(4)),
        (from: "generator.setpoint", to: "paths.setpoint", policy: Data),
        (from: "robot.state", to: "generator.state", policy: Data),
        (from: "robot.state", to: "scene.robot", policy: Data),
        (from: "robot.state", to: "sensor.robot", policy: Data),
        (from: "scene.world", to: "sensor.world", policy: Data),
        (from: "sensor.cloud", to: "check.cloud", policy: Buffer(8)),
    ],
)"#;

fn subscriber<T: Payload>(
    node: &Node<Ipc>,
    service: &str,
    buffer: usize,
    until: Instant,
) -> iceoryx2::port::subscriber::Subscriber<Ipc, T, FrameHeader> {
    let name: ServiceName = service.try_into().unwrap();
    loop {
        match node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .user_header::<FrameHeader>()
            .open()
        {
            Ok(svc) => {
                return svc
                    .subscriber_builder()
                    .buffer_size(buffer)
                    .create()
                    .unwrap();
            }
            Err(e) => assert!(Instant::now() < until, "open {service}: {e:?}"),
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Robot states and contact messages of the running deployment, for `window` once both flow.
fn record(run_dir: &std::path::Path, window: Duration) -> (Vec<RobotState>, Vec<GripperContact>) {
    let until = Instant::now() + Duration::from_secs(30);
    let info: RunInfo = loop {
        if let Ok(text) = std::fs::read_to_string(RunInfo::path(run_dir))
            && let Ok(info) = ron::from_str(&text)
        {
            break info;
        }
        assert!(Instant::now() < until, "deployment never came up");
        std::thread::sleep(Duration::from_millis(50));
    };
    let config = domain_config(&info.domain).unwrap();
    let node = NodeBuilder::new()
        .name(&NodeName::new("_cell_test").unwrap())
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .unwrap();
    let states = subscriber::<RobotState>(&node, "robot/state", 1, until);
    let contacts = subscriber::<GripperContact>(&node, "scene/contact", 1, until);
    let (mut s, mut c) = (Vec::new(), Vec::new());
    let mut end: Option<Instant> = None;
    while end.is_none_or(|e| Instant::now() < e) {
        while let Ok(Some(x)) = states.receive() {
            s.push(*x.payload());
        }
        while let Ok(Some(x)) = contacts.receive() {
            c.push(*x.payload());
        }
        if end.is_none() && !s.is_empty() && !c.is_empty() {
            end = Some(Instant::now() + window);
        }
        assert!(Instant::now() < until, "no robot states or contacts");
        std::thread::sleep(Duration::from_millis(1));
    }
    (s, c)
}

#[test]
fn scene_and_pmd_follow_the_moving_robot() {
    let mut sb = Sandbox::new("cr");
    let file = sb.file("cr.ron", DEPLOYMENT);
    let report = sb.dir.join("cr.json");
    let d = sb.deploy_for(&file, "8s", &report);
    let (states, contacts) = record(&sb.run_dir("cr"), Duration::from_secs(3));
    let out = sb.wait(d, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // Every contact carries FK(q) · tool of the robot state with the same stamp.
    let tool = PoseConfig::from_xyz([0.0, 0.0, 0.25])
        .to_isometry("tool")
        .unwrap();
    let mount = RobotMount::kr150(PoseConfig::default().to_isometry("base").unwrap()).unwrap();
    let mut matched = 0;
    let (mut y_min, mut y_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in &contacts {
        let Some(state) = states.iter().find(|s| s.stamp_ns == c.stamp_ns) else {
            continue;
        };
        let expected = mount.flange_pose(&state.position).unwrap() * tool;
        let got = pose_from_msg(&c.tcp_pose).unwrap();
        assert!(
            (got.translation.vector - expected.translation.vector).norm() < 1e-9,
            "{got} vs {expected}"
        );
        assert!(got.rotation.angle_to(&expected.rotation) < 1e-9);
        assert_eq!(c.attached, 0);
        assert_eq!(c.sealed, 0, "the cup is 1.6 m above the pile");
        assert_eq!(c.parcel_id, NO_PARCEL);
        y_min = y_min.min(got.translation.vector.y);
        y_max = y_max.max(got.translation.vector.y);
        matched += 1;
    }
    assert!(
        matched >= 20,
        "{matched} of {} contacts matched a robot state",
        contacts.len()
    );
    assert!(
        y_max - y_min > 0.05,
        "the TCP did not move: {y_min}..{y_max}"
    );

    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for c in ["robot", "scene", "sensor", "check"] {
        assert_eq!(r["components"][c]["restarts"], 0, "{c}: {r:#}");
    }
    // PMD frames from the moving flange, fused in pairs, all showing the container.
    let accepted = port_count(&r, "check", "accepted", "sent");
    assert!(accepted >= 3, "{accepted}: {r:#}");
    assert_eq!(port_count(&r, "check", "rejected", "sent"), 0, "{r:#}");
    assert_eq!(port_count(&r, "sensor", "faults", "sent"), 0, "{r:#}");
}
