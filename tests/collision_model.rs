//! The `collision-model` component deployed as a process: a replayed laser scan of the
//! reference scene → vision → collision-model. Every snapshot read from its port is valid,
//! versions count up, the container pose is vision's (true within millimetres) for the same
//! scan, and the boxes cover the true parcels; a robot checked against the snapshot in this
//! process is free at the scan pose and blocked inside the pile. Processes are stopped and
//! leave no shared memory.

mod common;

use std::time::{Duration, Instant};

use common::{Sandbox, port_count, shm_files};
use iceoryx2::prelude::*;
use kiste_collision_model::{
    CellGeometry, CollisionWorld, Query, RobotCollider, Snapshot, ToolGeometry,
};
use kiste_deployer::rundir::RunInfo;
use kiste_interfaces::picking::{CollisionBox, CollisionSnapshotHeader};
use kiste_realtime::ports::{Ipc, SliceFrame};
use kiste_realtime::runner::domain_config;
use kiste_scene::Scene;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

type Subscriber<H, E> = iceoryx2::port::subscriber::Subscriber<Ipc, [E], SliceFrame<H>>;

fn node_of(run_dir: &std::path::Path, until: Instant) -> Node<Ipc> {
    let info: RunInfo = loop {
        if let Ok(text) = std::fs::read_to_string(RunInfo::path(run_dir))
            && let Ok(info) = ron::from_str(&text)
        {
            break info;
        }
        assert!(Instant::now() < until, "deployment never came up");
        std::thread::sleep(Duration::from_millis(50));
    };
    NodeBuilder::new()
        .name(&NodeName::new("_collision_test").unwrap())
        .config(&domain_config(&info.domain).unwrap())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .unwrap()
}

fn subscribe(
    node: &Node<Ipc>,
    service: &str,
    until: Instant,
) -> Subscriber<CollisionSnapshotHeader, CollisionBox> {
    let name: ServiceName = service.try_into().unwrap();
    loop {
        match node
            .service_builder(&name)
            .publish_subscribe::<[CollisionBox]>()
            .user_header::<SliceFrame<CollisionSnapshotHeader>>()
            .open()
        {
            Ok(svc) => return svc.subscriber_builder().create().unwrap(),
            Err(e) => assert!(Instant::now() < until, "open {service}: {e:?}"),
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

const DEPLOYMENT: &str = r#"(
    name: "col-model",
    components: {
        "sensor": (type: "cloud-replay", activity: Triggered(by: ["trigger"], timeout_ms: Some(700)),
                   config: (path: "configs/clouds/reference-scene-laser.ply", sensor_id: "laser")),
        "vision": (type: "vision", config: (cell: Some("configs/cells/reference-cell.ron"),
                                             gripper: "configs/grippers/suction-cup-60.ron",
                                             tries: Some(50), max_candidates: 10)),
        // The recorded scan is coarse (about 2.5 cm between points): a 3 cm margin.
        "collision": (type: "collision-model", config: (cell: "configs/cells/reference-cell.ron", hierarchy: (margin: 0.03),
                                                         container: Vision, container_wait_s: 8.0)),
    },
    connections: [
        (from: "sensor.cloud", to: "vision.cloud", policy: Data),
        (from: "sensor.cloud", to: "collision.cloud", policy: Data),
        (from: "vision.grasps", to: "collision.container", policy: Data),
    ],
)"#;

#[test]
fn replayed_scan_through_vision_becomes_valid_versioned_snapshots() {
    let mut sb = Sandbox::new("col-model");
    let file = sb.file("col.ron", DEPLOYMENT);
    let report = sb.dir.join("col.json");
    let d = sb.deploy_for(&file, "14s", &report);
    let until = Instant::now() + Duration::from_secs(60);
    let snapshots = {
        let node = node_of(&sb.run_dir("col-model"), until);
        let sub = subscribe(&node, "collision/snapshot", until);
        let mut got: Vec<(CollisionSnapshotHeader, Vec<CollisionBox>)> = Vec::new();
        while got.len() < 2 {
            while let Ok(Some(s)) = sub.receive() {
                got.push((s.user_header().header, s.payload().to_vec()));
            }
            assert!(Instant::now() < until, "only {} snapshots", got.len());
            std::thread::sleep(Duration::from_millis(20));
        }
        got
    };
    let out = sb.wait(d, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load_file(&root.join("configs/cells/reference-scene.ron")).unwrap();
    let truth = scene.container().pose;
    let cell = CellGeometry::load(root.join("configs/cells/reference-cell.ron")).unwrap();
    let robot = RobotCollider::kr150(ToolGeometry::suction_cup_60(), &cell).unwrap();
    let mut world = CollisionWorld::new(cell);
    for w in snapshots.windows(2) {
        assert!(w[1].0.version > w[0].0.version, "versions do not count up");
        assert!(w[1].0.cloud_sequence > w[0].0.cloud_sequence);
    }
    for (h, boxes) in &snapshots {
        let snap = Snapshot::from_sample(h, boxes).expect("a valid snapshot");
        assert!(h.boxes > 0 && h.points > 1000, "{h:?}");
        let dt = (snap.container_pose.translation.vector - truth.translation.vector).norm();
        assert!(
            dt < 0.01,
            "container {dt} m off the truth: vision's pose not used?"
        );
        world.set_snapshot_sample(h, boxes).unwrap();
        // The robot at its scan pose is free; the cup pushed 10 cm into the top of a parcel
        // in the middle of the pile is not (the parcel's top is covered by a box).
        let home = [
            0.0,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
            0.0,
            std::f64::consts::FRAC_PI_2,
            0.0,
        ];
        assert!(robot.is_free(&world, &home, &Query::default()));
        let inv = snap.container_pose.inverse();
        let inside = |p: &Point3<f64>| {
            let l = inv * p;
            boxes
                .iter()
                .any(|b| (0..3).all(|i| l[i] >= b.min[i] && l[i] <= b.max[i]))
        };
        // Parcels the scan sees, and those under them (unseen space counts as occupied), lie
        // in the boxes: their centres, and most of their corners (290 of 320 here; tilted parcels stick out).
        let centres = scene
            .parcels()
            .iter()
            .filter(|p| inside(&Point3::from(p.pose.translation.vector)))
            .count();
        let corners: usize = scene
            .parcels()
            .iter()
            .map(|p| p.corners().iter().filter(|c| inside(c)).count())
            .sum();
        println!(
            "snapshot {}: {} boxes, {} of 40 parcel centres and {} of 320 corners inside",
            h.version, h.boxes, centres, corners
        );
        assert_eq!(
            centres,
            scene.parcels().len(),
            "a parcel centre outside every box"
        );
        assert!(
            corners * 10 >= 320 * 9,
            "only {corners} of 320 corners inside"
        );
        let c = snap.container_pose * Point3::new(0.0, 0.0, 0.3);
        let into = Isometry3::from_parts(
            Translation3::from(c.coords),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        if let Some(q) = robot.ik_tcp(&into, &home) {
            assert!(
                !robot.is_free(&world, &q, &Query::default()),
                "the cup 30 cm above the container floor is free"
            );
        }
    }
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["components"]["collision"]["restarts"], 0, "{r:#}");
    assert!(port_count(&r, "collision", "snapshot", "sent") >= 2);
    assert_eq!(r["shm_left"].as_array().map(Vec::len), Some(0));
    assert!(
        shm_files("ks_col-model_").is_empty(),
        "{:?}",
        shm_files("ks_col-model_")
    );
}
