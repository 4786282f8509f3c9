//! The planner component's request handling without ports: waiting for new-enough inputs,
//! refusing bad requests, skipping candidates, the plan answering the request.

use std::path::PathBuf;

use kiste_collision_model::{HierarchyParams, ToolGeometry, build_contents};
use kiste_interfaces::picking::{
    CollisionSnapshotHeader, GraspCandidate, GraspListHeader, PickSegment, PlanKind, PlanRequest,
    PlanStatus,
};
use kiste_planner::bench::{bench_world, random_candidates};
use kiste_planner::component::RequestHandler;
use kiste_planner::{PickParams, PickPlanner, PlannerComponent, PlannerConfig};
use kiste_realtime::Component;
use kiste_scene::component::pose_to_msg;
use kiste_scene::{CellDescription, Ray};
use nalgebra::{Point3, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

fn scene_file() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/reference-scene.ron"
    ))
}

/// A handler with the reference scene's snapshot (version 7) and a ranked list (cloud 3)
/// whose first two candidates are unreachable (below the container floor).
fn setup() -> (RequestHandler, Vec<GraspCandidate>) {
    let desc = CellDescription::load(&scene_file()).unwrap();
    let planner =
        PickPlanner::for_cell(&desc, ToolGeometry::suction_cup_60(), PickParams::default())
            .unwrap();
    let world = bench_world(&scene_file(), PickParams::default()).unwrap();
    // The snapshot as the collision model would publish it.
    let scene = &world.scene;
    let c = *scene.container();
    let mut points = Vec::new();
    for i in 0..120 {
        for j in 0..150 {
            let local = Point3::new(-0.6 + i as f64 * 0.01, -0.75 + j as f64 * 0.01, 3.0);
            if let Some(h) = scene.cast_ray(&Ray::new(c.pose * local, -Vector3::z(), 5.0)) {
                points.push(h.point);
            }
        }
    }
    let (boxes, _) = build_contents(&points, &c, &HierarchyParams::default());
    let hierarchy = HierarchyParams::default();
    let header = CollisionSnapshotHeader {
        version: 7,
        container_pose: pose_to_msg(&c.pose),
        boxes: boxes.len() as u32,
        margin: hierarchy.margin,
        wall_clearance: hierarchy.wall_clearance,
        ..Default::default()
    };
    let mut h = RequestHandler::new(planner, 5.0, 1.0, 3);
    h.set_snapshot(&header, &boxes).unwrap();
    // The estimates take the boxes' margin and wall clearance from the snapshot.
    assert_eq!(h.planner().params().snapshot_margin, hierarchy.margin);
    assert_eq!(
        h.planner().params().wall_clearance,
        hierarchy.wall_clearance
    );
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut list: Vec<GraspCandidate> = world
        .faces
        .iter()
        .flat_map(|(_, f, half)| random_candidates(f, *half, 1, &mut rng))
        .collect();
    for (i, c) in list.iter_mut().enumerate().take(2) {
        c.pose.z = -1.0;
        c.id = 100 + i as u32;
    }
    let lh = GraspListHeader {
        cloud_sequence: 3,
        candidates: list.len() as u32,
        ..Default::default()
    };
    h.set_grasps(&lh, &list);
    (h, list)
}

fn request(id: u64) -> PlanRequest {
    PlanRequest {
        request_id: id,
        start: PickParams::default().scan_pose,
        cloud_sequence: 3,
        snapshot_version: 7,
        budget_s: 5.0,
        ..Default::default()
    }
}

#[test]
fn requests_are_answered_with_their_id_and_the_right_status() {
    let (mut h, list) = setup();
    // A plan: the two unreachable candidates are tried first, the third is planned.
    let (ph, wps) = h.handle(&request(11), 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(ph.status), Some(PlanStatus::Ok));
    assert_eq!(ph.request_id, 11);
    assert_eq!(ph.waypoints as usize, wps.len());
    assert!(
        ph.rank >= 2 && ph.tried == ph.rank + 1,
        "rank {} tried {}",
        ph.rank,
        ph.tried
    );
    assert_eq!(ph.grasp.id, list[ph.rank as usize].id);
    let (a, b) = (ph.grasp.pose, list[ph.rank as usize].pose);
    assert!(
        (a.x - b.x).abs() + (a.y - b.y).abs() + (a.z - b.z).abs() < 1e-9,
        "same grasp point"
    );
    assert_eq!((ph.cloud_sequence, ph.snapshot_version), (3, 7));
    assert!(ph.length <= ph.raw_length && ph.length > 0.0);

    // skip = 2: the list after the unreachable ones, rank counted after skipping.
    let skipped = PlanRequest {
        skip: 2,
        ..request(12)
    };
    let (ph2, _) = h.handle(&skipped, 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(ph2.status), Some(PlanStatus::Ok));
    assert_eq!(ph2.grasp.id, list[2 + ph2.rank as usize].id);

    // The operator's grasp only (unreachable here: NoPath after one try).
    let given = PlanRequest {
        grasp_given: 1,
        grasp: list[0],
        ..request(13)
    };
    let (ph3, w3) = h.handle(&given, 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(ph3.status), Some(PlanStatus::NoPath));
    assert_eq!((ph3.tried, w3.len()), (1, 0));

    // Everything skipped.
    let all = PlanRequest {
        skip: list.len() as u32,
        ..request(14)
    };
    assert_eq!(
        h.handle(&all, 0.0).unwrap().0.status,
        PlanStatus::NoCandidates as u32
    );

    // Bad requests: a NaN start, a start outside the limits, no budget.
    let mut nan = request(15);
    nan.start[2] = f64::NAN;
    assert_eq!(
        h.handle(&nan, 0.0).unwrap().0.status,
        PlanStatus::BadRequest as u32
    );
    let mut out = request(16);
    out.start[1] = 0.5;
    assert_eq!(
        h.handle(&out, 0.0).unwrap().0.status,
        PlanStatus::BadRequest as u32
    );
    let zero = PlanRequest {
        budget_s: 0.0,
        ..request(17)
    };
    assert_eq!(
        h.handle(&zero, 0.0).unwrap().0.status,
        PlanStatus::BadRequest as u32
    );

    // A start with the arm in the container wall.
    let mut wall = request(18);
    wall.start = [0.0, -0.6, 1.2, 0.0, 0.5, 0.0];
    let (pw, _) = h.handle(&wall, 0.0).unwrap();
    assert_eq!(
        PlanStatus::from_u32(pw.status),
        Some(PlanStatus::StartInCollision)
    );
}

#[test]
fn stale_inputs_make_a_request_wait_then_fail() {
    let (mut h, _) = setup();
    let newer_cloud = PlanRequest {
        cloud_sequence: 4,
        ..request(21)
    };
    assert!(h.handle(&newer_cloud, 0.0).is_none(), "waits for cloud 4");
    let (ph, _) = h.handle(&newer_cloud, 1.5).unwrap();
    assert_eq!(
        PlanStatus::from_u32(ph.status),
        Some(PlanStatus::NoSnapshot)
    );
    assert_eq!(ph.request_id, 21);
    let newer_snap = PlanRequest {
        snapshot_version: 8,
        ..request(22)
    };
    assert!(h.handle(&newer_snap, 0.5).is_none());
    // A corrupt snapshot is refused and the old one kept.
    let bad = CollisionSnapshotHeader {
        version: 8,
        boxes: 1,
        ..Default::default()
    };
    let nan_box = kiste_interfaces::picking::CollisionBox {
        min: [f64::NAN; 3],
        max: [0.0; 3],
    };
    assert!(h.set_snapshot(&bad, &[nan_box]).is_err());
    let bad_margin = CollisionSnapshotHeader {
        version: 8,
        margin: f64::NAN,
        ..Default::default()
    };
    assert!(h.set_snapshot(&bad_margin, &[]).is_err());
    assert!(h.planner().params().snapshot_margin.is_finite());
    assert!(h.handle(&newer_snap, 0.5).is_none());
    assert_eq!(
        h.handle(&request(23), 0.0).unwrap().0.status,
        PlanStatus::Ok as u32
    );
}

#[test]
fn config_errors_name_the_field() {
    let ok = PlannerConfig::default();
    assert!(PlannerComponent::check_config(&ok).is_ok());
    let cases: Vec<(PlannerConfig, &str)> = vec![
        (
            PlannerConfig {
                approach_distance: f64::NAN,
                ..ok.clone()
            },
            "approach_distance",
        ),
        (
            PlannerConfig {
                lift_height: -1.0,
                ..ok.clone()
            },
            "lift_height",
        ),
        (
            PlannerConfig {
                check_step: 0.5,
                ..ok.clone()
            },
            "check_step",
        ),
        (
            PlannerConfig {
                max_waypoints: 2,
                ..ok.clone()
            },
            "max_waypoints",
        ),
        (
            PlannerConfig {
                cell: String::new(),
                ..ok.clone()
            },
            "cell",
        ),
        (
            PlannerConfig {
                max_budget_s: 0.0,
                ..ok.clone()
            },
            "max_budget_s",
        ),
        (
            PlannerConfig {
                sensor_view: Some(kiste_planner::ViewBox {
                    min: [0.9, 0.9, 0.0],
                    max: [2.8, -0.9, 3.0],
                }),
                ..ok.clone()
            },
            "sensor_view.max[1]",
        ),
    ];
    for (c, field) in cases {
        let e = PlannerComponent::check_config(&c).unwrap_err();
        assert_eq!(e.field, field);
    }
    let mut s = ok.clone();
    s.scan_pose[3] = f64::INFINITY;
    assert_eq!(
        PlannerComponent::check_config(&s).unwrap_err().field,
        "scan_pose[3]"
    );
    // Unknown fields are refused.
    assert!(ron::from_str::<PlannerConfig>("(seed: 2, speed: 3)").is_err());
    assert_eq!(ron::from_str::<PlannerConfig>("(seed: 2)").unwrap().seed, 2);
}

#[test]
fn a_reconnection_is_checked_with_the_plan_it_rejoins() {
    let (mut h, _) = setup();
    let (ph, wps) = h.handle(&request(31), 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(ph.status), Some(PlanStatus::Ok));
    // A newer snapshot arrives meanwhile (empty: the parcel was taken); the way back is
    // still checked against the snapshot the plan was made with.
    let newer = CollisionSnapshotHeader {
        version: 8,
        container_pose: pose_to_msg(h.planner().world().container_pose()),
        ..Default::default()
    };
    h.set_snapshot(&newer, &[]).unwrap();
    let k = wps
        .iter()
        .rposition(|w| w.segment == PickSegment::Transfer as u32)
        .unwrap();
    let mut start = wps[k - 1].position;
    start[0] += 0.01;
    let back = PlanRequest {
        kind: PlanKind::Reconnect as u32,
        plan_request_id: 31,
        segment: PickSegment::Transfer as u32,
        goal: wps[k].position,
        start,
        ..request(32)
    };
    let (pr, way) = h.handle(&back, 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(pr.status), Some(PlanStatus::Ok));
    assert_eq!(pr.request_id, 32);
    assert_eq!(way.last().unwrap().position, wps[k].position);
    assert!(way.iter().all(|w| w.stop == 1 && w.segment == back.segment));
    assert_eq!(
        pr.snapshot_version, 8,
        "the newest snapshot is current again"
    );
    // Carrying on a plan this planner does not know (it restarted): no way, the held
    // parcel is known only from its plan.
    let unknown = PlanRequest {
        plan_request_id: 99,
        ..PlanRequest {
            request_id: 33,
            ..back
        }
    };
    assert_eq!(
        h.handle(&unknown, 0.0).unwrap().0.status,
        PlanStatus::NoPath as u32
    );
    // With the plan's grasp in the request the plan is made again from it (against the
    // newest snapshot), and the way back is checked with every check of the transfer.
    let with_grasp = PlanRequest {
        request_id: 36,
        grasp_given: 1,
        grasp: ph.grasp,
        ..unknown
    };
    let (pr, way) = h.handle(&with_grasp, 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(pr.status), Some(PlanStatus::Ok));
    assert_eq!(way.last().unwrap().position, wps[k].position);
    // With the empty gripper, the line to the scan pose is checked against the newest
    // snapshot.
    let scan = PickParams::default().scan_pose;
    let home = PlanRequest {
        kind: PlanKind::Reconnect as u32,
        plan_request_id: 0,
        segment: PickSegment::Retreat as u32,
        goal: scan,
        start: scan,
        ..request(34)
    };
    let (ph, way) = h.handle(&home, 0.0).unwrap();
    assert_eq!(PlanStatus::from_u32(ph.status), Some(PlanStatus::Ok));
    assert_eq!(way.len(), 1);
    // An unknown kind or segment is a bad request.
    for bad in [
        PlanRequest {
            kind: 7,
            ..request(35)
        },
        PlanRequest { segment: 9, ..home },
    ] {
        assert_eq!(
            h.handle(&bad, 0.0).unwrap().0.status,
            PlanStatus::BadRequest as u32
        );
    }
}
