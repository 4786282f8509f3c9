//! The `vision` component deployed as a process behind a sensor:
//!
//! * the simulated laser scanner over the reference scene → vision: the grasp list says Ok,
//!   the container pose is the cell's true pose, the candidates lie on parcel faces (ground
//!   truth from the scene file) and point into them, the clipped cloud matches the header;
//! * a replay of recorded and made-up clouds (the coarse recorded scan, all points on one
//!   line, a bare floor, an empty container) → one grasp list per cloud with status Ok,
//!   BadCloud, NotLocalised, EmptyContainer; the component never restarts.

mod common;

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use common::{Sandbox, port_count};
use iceoryx2::prelude::*;
use kiste_deployer::rundir::RunInfo;
use kiste_interfaces::picking::{GraspCandidate, GraspListHeader, VisionStatus};
use kiste_interfaces::{PointCloudHeader, PointXYZ};
use kiste_realtime::ports::{Ipc, SliceFrame};
use kiste_realtime::runner::domain_config;
use kiste_scene::Scene;
use kiste_scene::component::pose_from_msg;
use nalgebra::{Point3, Vector3};

type Subscriber<H, E> = iceoryx2::port::subscriber::Subscriber<Ipc, [E], SliceFrame<H>>;

/// The iceoryx2 node of a running deployment (waits for its run info).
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
        .name(&NodeName::new("_vision_test").unwrap())
        .config(&domain_config(&info.domain).unwrap())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .unwrap()
}

/// A subscriber of the slice service `service` (waits until it exists).
fn subscribe<H: ZeroCopySend + std::fmt::Debug, E: ZeroCopySend + std::fmt::Debug>(
    node: &Node<Ipc>,
    service: &str,
    until: Instant,
) -> Subscriber<H, E> {
    let name: ServiceName = service.try_into().unwrap();
    loop {
        match node
            .service_builder(&name)
            .publish_subscribe::<[E]>()
            .user_header::<SliceFrame<H>>()
            .open()
        {
            Ok(svc) => return svc.subscriber_builder().create().unwrap(),
            Err(e) => assert!(Instant::now() < until, "open {service}: {e:?}"),
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Receives until `done` says enough (or panics at `until`).
fn collect<H: ZeroCopySend + Copy + std::fmt::Debug, E: ZeroCopySend + Copy + std::fmt::Debug>(
    sub: &Subscriber<H, E>,
    until: Instant,
    mut done: impl FnMut(&[(H, Vec<E>)]) -> bool,
) -> Vec<(H, Vec<E>)> {
    let mut got = Vec::new();
    loop {
        while let Ok(Some(s)) = sub.receive() {
            got.push((s.user_header().header, s.payload().to_vec()));
        }
        if done(&got) {
            return got;
        }
        assert!(
            Instant::now() < until,
            "timed out with {} samples",
            got.len()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Distance of `p` from the surface of the parcel box and whether `z` (the approach axis)
/// points into the face it is closest to (within 20°); the best parcel.
fn on_a_parcel(scene: &Scene, p: &Point3<f64>, z: &Vector3<f64>) -> (f64, bool) {
    let mut best = (f64::INFINITY, false);
    for parcel in scene.parcels() {
        let l = parcel.pose.inverse_transform_point(p);
        let lz = parcel.pose.rotation.inverse() * z;
        let h = parcel.size / 2.0;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                // Inside the face rectangle (5 mm slack), distance to its plane.
                if l[u].abs() > h[u] + 0.005 || l[v].abs() > h[v] + 0.005 {
                    continue;
                }
                let d = (l[axis] - sign * h[axis]).abs();
                if d < best.0 {
                    let mut inward = Vector3::zeros();
                    inward[axis] = -sign;
                    best = (d, lz.dot(&inward) > 20f64.to_radians().cos());
                }
            }
        }
    }
    best
}

const LASER_DEPLOYMENT: &str = r#"(
    name: "vis-laser",
    components: {
        "scene": (type: "scene", config: (scene: "configs/cells/reference-scene.ron")),
        "sensor": (type: "laser-scanner", activity: Triggered(by: ["trigger"], timeout_ms: Some(1500)),
                   config: (scene: "configs/cells/reference-scene.ron",
                            sensor: "configs/sensors/laser-tilt.ron")),
        "vision": (type: "vision", config: (cell: Some("configs/cells/reference-cell.ron"),
                                             gripper: "configs/grippers/suction-cup-60.ron",
                                             tries: Some(300), max_candidates: 40)),
    },
    connections: [
        (from: "scene.world", to: "sensor.world", policy: Data),
        (from: "sensor.cloud", to: "vision.cloud", policy: Data),
    ],
)"#;

#[test]
fn laser_scan_to_grasps_on_parcels_at_the_true_container_pose() {
    let mut sb = Sandbox::new("vis-laser");
    let file = sb.file("vis.ron", LASER_DEPLOYMENT);
    let report = sb.dir.join("vis.json");
    let d = sb.deploy_for(&file, "12s", &report);
    let until = Instant::now() + Duration::from_secs(60);
    // The test's node goes before the deployment ends (it owns no service).
    let (lists, clouds) = {
        let node = node_of(&sb.run_dir("vis-laser"), until);
        let grasps = subscribe::<GraspListHeader, GraspCandidate>(&node, "vision/grasps", until);
        let clipped = subscribe::<PointCloudHeader, PointXYZ>(&node, "vision/clipped", until);
        let lists = collect(&grasps, until, |g| !g.is_empty());
        let clouds = collect(&clipped, until, |c| !c.is_empty());
        (lists, clouds)
    };
    let out = sb.wait(d, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let (h, candidates) = &lists[0];
    assert_eq!(
        VisionStatus::from_u32(h.status),
        Some(VisionStatus::Ok),
        "{h:?}"
    );
    assert_eq!(h.candidates as usize, candidates.len());
    assert!(!candidates.is_empty(), "no candidates: {h:?}");
    assert!(candidates.len() <= 40);
    assert!(h.accepted as usize >= candidates.len() && h.tries == 300);
    assert!(h.cloud_sequence >= 1 && h.cloud_stamp_ns > 0);
    println!(
        "vision in the deployment: {} candidates, {} accepted of {} tries, {} clipped points, \
         rms {:.2} mm, {:.0} ms",
        candidates.len(),
        h.accepted,
        h.tries,
        h.clipped_points,
        h.container_rms_m * 1e3,
        h.compute_s * 1e3
    );

    // The container stands where the cell says (the scene file is the truth).
    let scene = Scene::load_file(&root().join("configs/cells/reference-scene.ron")).unwrap();
    let truth = scene.truth().container_pose;
    let pose = pose_from_msg(&h.container_pose).expect("a valid container pose");
    let dt = (pose.translation.vector - truth.translation.vector).norm();
    let da = pose.rotation.angle_to(&truth.rotation).to_degrees();
    println!("container pose error: {:.2} mm, {:.3}°", dt * 1e3, da);
    assert!(dt < 0.005 && da < 0.3, "container off by {dt} m, {da}°");

    // Candidates lie on parcel faces and point into them; best first.
    let mut on_face = 0;
    for c in candidates {
        let p = pose_from_msg(&c.pose).expect("a valid grasp pose");
        let z = p.rotation * Vector3::z();
        let (d, into) = on_a_parcel(&scene, &Point3::from(p.translation.vector), &z);
        if d < 0.012 && into {
            on_face += 1;
        }
    }
    println!(
        "{on_face} of {} candidates on a parcel face",
        candidates.len()
    );
    assert!(
        on_face * 10 >= candidates.len() * 9,
        "only {on_face} of {} candidates on a parcel face",
        candidates.len()
    );
    assert!(
        candidates.windows(2).all(|w| w[0].mse_m2 <= w[1].mse_m2),
        "not sorted best first"
    );
    let ids: BTreeSet<u32> = candidates.iter().map(|c| c.id).collect();
    assert_eq!(ids.len(), candidates.len(), "ids repeat");

    // The clipped cloud: the container's inside, as many points as the header says.
    let (ch, points) = clouds
        .iter()
        .find(|(ch, _)| ch.sequence == h.cloud_sequence)
        .expect("a clipped cloud for the grasp list's scan");
    assert_eq!(points.len() as u64, h.clipped_points);
    assert_eq!(ch.dropped_points, 0);
    let inside = points
        .iter()
        .filter(|p| {
            scene
                .container()
                .inner_contains(&Point3::new(p.x as f64, p.y as f64, p.z as f64), 0.01)
        })
        .count();
    assert_eq!(inside, points.len(), "clipped points outside the container");

    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["components"]["vision"]["restarts"], 0, "{r:#}");
    assert!(port_count(&r, "vision", "grasps", "sent") >= 1);
}

/// A PLY of `points` (ASCII).
fn ply(points: &[[f32; 3]]) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nend_header\n",
        points.len()
    );
    for p in points {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    s
}

#[test]
fn every_cloud_gets_a_status_bad_ones_never_a_crash() {
    let mut sb = Sandbox::new("vis-bad");
    let clouds = sb.dir.join("clouds");
    std::fs::create_dir_all(&clouds).unwrap();
    // 1: the coarse recorded scan of the reference scene (6,100 rays) → Ok.
    std::fs::copy(
        root().join("configs/clouds/reference-scene-laser.ply"),
        clouds.join("scan_1.ply"),
    )
    .unwrap();
    // 2: 2,000 points on one line → BadCloud.
    let line: Vec<[f32; 3]> = (0..2000)
        .map(|i| [1.5 + i as f32 * 5e-4, 0.1, 0.5])
        .collect();
    std::fs::write(clouds.join("scan_2.ply"), ply(&line)).unwrap();
    // 3: a bare floor under the container's place → NotLocalised.
    let floor: Vec<[f32; 3]> = (0..10_000)
        .map(|i| {
            [
                1.0 + (i % 100) as f32 * 0.02,
                -1.0 + (i / 100) as f32 * 0.02,
                0.0,
            ]
        })
        .collect();
    std::fs::write(clouds.join("scan_3.ply"), ply(&floor)).unwrap();
    // 4: a scan of the cell with an empty container → EmptyContainer.
    let cell = std::fs::read_to_string(root().join("configs/cells/reference-cell.ron")).unwrap();
    let start = cell.find("contents: Generate(").unwrap();
    let end = start + cell[start..].find(")),").unwrap() + 3;
    let empty = format!("{}contents: Parcels([]),{}", &cell[..start], &cell[end..]);
    let empty_cell = sb.file("empty-cell.ron", &empty);
    let out = sb.run(&[
        "scan",
        "--scene",
        empty_cell.to_str().unwrap(),
        "--sensor",
        "configs/sensors/laser-coarse.ron",
        "-o",
        clouds.join("scan_4.ply").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let deployment = format!(
        r#"(
    name: "vis-bad",
    components: {{
        "sensor": (type: "cloud-replay", activity: Triggered(by: ["trigger"], timeout_ms: Some(400)),
                   config: (path: "{}", sensor_id: "laser", repeat: false)),
        "vision": (type: "vision", config: (cell: Some("configs/cells/reference-cell.ron"),
                                             tries: Some(100))),
    }},
    connections: [
        (from: "sensor.cloud", to: "vision.cloud", policy: Buffer(8)),
    ],
)"#,
        clouds.display()
    );
    let file = sb.file("bad.ron", &deployment);
    let report = sb.dir.join("bad.json");
    let d = sb.deploy_for(&file, "10s", &report);
    let until = Instant::now() + Duration::from_secs(60);
    let lists = {
        let node = node_of(&sb.run_dir("vis-bad"), until);
        let grasps = subscribe::<GraspListHeader, GraspCandidate>(&node, "vision/grasps", until);
        collect(&grasps, until, |g| g.len() >= 4)
    };
    let out = sb.wait(d, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let statuses: Vec<Option<VisionStatus>> = lists
        .iter()
        .map(|(h, _)| VisionStatus::from_u32(h.status))
        .collect();
    println!("statuses: {statuses:?}");
    assert_eq!(
        statuses[..4],
        [
            Some(VisionStatus::Ok),
            Some(VisionStatus::BadCloud),
            Some(VisionStatus::NotLocalised),
            Some(VisionStatus::EmptyContainer),
        ]
    );
    // The coarse scan: the true container pose and some candidates.
    let (h, c) = &lists[0];
    let pose = pose_from_msg(&h.container_pose).unwrap();
    let dt = (pose.translation.vector - Vector3::new(2.0, 0.0, 0.0)).norm();
    assert!(dt < 0.01, "coarse scan: container off by {dt} m");
    assert!(!c.is_empty(), "coarse scan: no candidates");
    // Failures carry no candidates; each list answers its own cloud.
    for (h, c) in &lists[1..4] {
        assert!(c.is_empty() && h.candidates == 0, "{h:?}");
    }
    let seqs: Vec<u64> = lists.iter().map(|(h, _)| h.cloud_sequence).collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");

    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["components"]["vision"]["restarts"], 0, "{r:#}");
    assert_eq!(r["components"]["vision"]["state"], "running", "{r:#}");
}
