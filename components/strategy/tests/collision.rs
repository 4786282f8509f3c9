//! The strategy with the real collision filter (kiste-collision-model) in the reference cell.

use std::f64::consts::PI;

use kiste_collision_model::{HierarchyParams, build_contents};
use kiste_interfaces::picking::{GraspCandidate, GraspListHeader};
use kiste_strategy::{
    CollisionConfig, DropReason, SnapshotCollision, Strategy, StrategyConfig, isometry_from_pose,
    pose_from_isometry,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

const CELL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/cells/reference-cell.ron"
);

fn down(id: u32, x: f64, y: f64, z: f64) -> GraspCandidate {
    let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    GraspCandidate {
        id,
        pose: pose_from_isometry(&Isometry3::from_parts(Translation3::new(x, y, z), rot)),
        mse_m2: 1e-6,
        coverage: 1.0,
        ..Default::default()
    }
}

/// A flat surface of scan points at height `z` over `[x0, x1] × [y0, y1]`.
fn surface(x0: f64, x1: f64, y0: f64, y1: f64, z: f64) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    let n = 40;
    for i in 0..=n {
        for j in 0..=n {
            let fx = f64::from(i) / f64::from(n);
            let fy = f64::from(j) / f64::from(n);
            out.push(Point3::new(x0 + fx * (x1 - x0), y0 + fy * (y1 - y0), z));
        }
    }
    out
}

fn verdict(s: &Strategy, f: &SnapshotCollision, c: &GraspCandidate) -> Result<(), DropReason> {
    let container = isometry_from_pose(&pose_from_isometry(&Isometry3::translation(2.0, 0.0, 0.0)));
    s.evaluate(c, container.as_ref(), Some(f)).map(|_| ())
}

#[test]
fn the_gripper_against_the_container_wall_is_dropped() {
    let s = Strategy::new(StrategyConfig::default()).unwrap();
    let f = SnapshotCollision::load(CELL, &CollisionConfig::default()).unwrap();
    // The container's inner +y wall is at y = 0.75; the gripper body has a 6 cm radius.
    assert_eq!(verdict(&s, &f, &down(0, 2.0, 0.0, 0.6)), Ok(()));
    let r = verdict(&s, &f, &down(1, 2.0, 0.72, 0.6));
    assert!(
        matches!(
            r,
            Err(DropReason::CollisionGrasp | DropReason::CollisionPreGrasp)
        ),
        "{r:?}"
    );
    // Without the filter the same grasp passes: it is the collision that drops it.
    let container = Isometry3::translation(2.0, 0.0, 0.0);
    assert!(
        s.evaluate(&down(1, 2.0, 0.72, 0.6), Some(&container), None)
            .is_ok()
    );
}

#[test]
fn a_taller_neighbour_blocks_the_gripper_and_the_cup_may_touch_its_own_surface() {
    let s = Strategy::new(StrategyConfig::default()).unwrap();
    let mut f = SnapshotCollision::load(CELL, &CollisionConfig::default()).unwrap();
    // A low parcel (top at 0.5 m) beside a tall stack (top at 1.0 m), both in the container.
    // (Straight down to 0.3 m at x = 2 m the forearm would touch the container's front wall.)
    let mut points = surface(1.8, 2.2, -0.4, -0.005, 0.5);
    points.extend(surface(1.8, 2.2, 0.005, 0.4, 1.0));
    let container = kiste_scene::CellDescription::load(CELL.as_ref()).unwrap();
    let cell = kiste_collision_model::CellGeometry::from_cell(&container).unwrap();
    let (boxes, stats) = build_contents(&points, cell.container(), &HierarchyParams::default());
    assert_eq!(stats.used as usize, points.len());
    f.world_mut().set_contents_boxes(&boxes);

    // Far from the stack: free, the cup touching the low parcel's box.
    assert_eq!(verdict(&s, &f, &down(0, 2.0, -0.3, 0.5)), Ok(()));
    // 3 cm from the stack: the gripper body (6 cm radius) is inside it.
    let r = verdict(&s, &f, &down(1, 2.0, -0.03, 0.5));
    assert!(
        matches!(
            r,
            Err(DropReason::CollisionGrasp | DropReason::CollisionPreGrasp)
        ),
        "{r:?}"
    );
    // On top of the stack: free.
    assert_eq!(verdict(&s, &f, &down(2, 2.0, 0.2, 1.0)), Ok(()));
    // 10 cm below the stack's surface (a bad fit): the cup itself is in the box, the pre-grasp
    // above it is free.
    assert_eq!(
        verdict(&s, &f, &down(3, 2.0, 0.2, 0.9)),
        Err(DropReason::CollisionGrasp)
    );

    // The same through rank(): the blocked ones are counted, the rest ranked top first.
    let header = GraspListHeader {
        container_pose: pose_from_isometry(&Isometry3::translation(2.0, 0.0, 0.0)),
        ..Default::default()
    };
    let list = [
        down(0, 2.0, -0.3, 0.5),
        down(1, 2.0, -0.03, 0.5),
        down(2, 2.0, 0.2, 1.0),
        down(3, 2.0, 0.2, 0.9),
    ];
    let ranking = s.rank(&header, &list, Some(&f));
    let ids: Vec<u32> = ranking.candidates().map(|c| c.id).collect();
    assert_eq!(ids, [2, 0]);
    assert_eq!(
        ranking.dropped.get(DropReason::CollisionGrasp)
            + ranking.dropped.get(DropReason::CollisionPreGrasp),
        2
    );
}

#[test]
fn a_gripper_whose_tcp_differs_from_the_tool_is_refused() {
    let mut c = StrategyConfig::default();
    c.collision.gripper.tcp.xyz[2] = 0.3;
    assert_eq!(c.validate().unwrap_err().field, "collision.gripper.tcp");
}
