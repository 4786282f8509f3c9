//! The KR 150 with its gripper against the reference cell: true scene and snapshots.

mod common;

use common::{HOME, down_at, ik, reference_cell, reference_scene, robot, top_down_scan};
use kiste_collision_model::{
    CellGeometry, CollisionWorld, GraspZone, HeldParcel, HierarchyParams, ObstacleKind, Query,
    RobotPart, build_contents,
};
use kiste_scene::{ContainerPart, Scene};
use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn true_world(scene: &Scene) -> CollisionWorld {
    let mut world = CollisionWorld::new(CellGeometry::from_scene(scene).unwrap());
    world.set_scene(scene);
    world
}

/// The TCP pose with the cup on the centre of a parcel's local +z face, TCP z into the
/// parcel (the pose vision's suction grasp gives).
fn face_grasp(p: &kiste_scene::Parcel) -> Isometry3<f64> {
    p.pose
        * Translation3::new(0.0, 0.0, p.size.z / 2.0)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI)
}

/// `tcp` moved by `d` along its own z axis (positive: into the parcel).
fn along(tcp: &Isometry3<f64>, d: f64) -> Isometry3<f64> {
    tcp * Translation3::new(0.0, 0.0, d)
}

/// The highest parcel lying with its +z face up (within 45°) that the robot can hover over
/// (15 cm out along the face normal) and touch (cup on the face, 1 cm tip clearance) without
/// touching anything else in the true scene. Most parcels of the settled pile cannot be
/// reached that way (the forearm hits the container's front wall, the wrist a neighbour):
/// the collision model is what says so.
fn top_parcel(scene: &Scene) -> (kiste_scene::Parcel, Isometry3<f64>) {
    let world = true_world(scene);
    let robot = robot(world.cell());
    let top = |p: &kiste_scene::Parcel| face_grasp(p).translation.z;
    let mut up: Vec<_> = scene
        .parcels()
        .iter()
        .filter(|p| (p.pose.rotation * Vector3::z()).z > 0.7)
        .collect();
    up.sort_by(|a, b| top(b).total_cmp(&top(a)));
    let clear = Query {
        tool_tip_clearance: 0.01,
        ..Query::default()
    };
    let p = up
        .iter()
        .find(|p| {
            let g = face_grasp(p);
            [(-0.15, Query::default()), (0.0, clear)]
                .iter()
                .all(|(d, q)| {
                    robot
                        .ik_tcp(&along(&g, *d), &HOME)
                        .is_some_and(|j| robot.is_free(&world, &j, q))
                })
        })
        .expect("an approachable parcel");
    (**p, face_grasp(p))
}

#[test]
fn home_pose_is_free_in_the_reference_scene() {
    let scene = reference_scene();
    let world = true_world(&scene);
    assert_eq!(world.parcels().len(), 40);
    let robot = robot(world.cell());
    let contact = robot
        .first_collision(&world, &HOME, &Query::default())
        .unwrap();
    assert_eq!(
        contact,
        None,
        "{:?}",
        contact.map(|c| robot.describe(&world, &c))
    );
    // The TCP hangs 25 cm below the flange at (1.75, 0, 1.895).
    let tcp = robot.tcp(&HOME);
    assert!((tcp.translation.vector - Vector3::new(1.75, 0.0, 1.645)).norm() < 1e-9);
}

#[test]
fn reaching_into_a_parcel_is_a_collision_with_it() {
    let scene = reference_scene();
    let world = true_world(&scene);
    let robot = robot(world.cell());
    let (p, grasp) = top_parcel(&scene);
    // 8 cm out from the face: free.
    let above = ik(&robot, &along(&grasp, -0.08));
    assert!(robot.is_free(&world, &above, &Query::default()));
    // 5 cm into it: the cup hits this parcel.
    let into = ik(&robot, &along(&grasp, 0.05));
    let c = robot
        .first_collision(&world, &into, &Query::default())
        .unwrap()
        .expect("collision");
    assert_eq!(
        c.obstacle,
        ObstacleKind::Parcel(p.id.0),
        "{}",
        robot.describe(&world, &c)
    );
    assert!(matches!(c.part, RobotPart::Tool(_)));
    // The last 6 cm of the tool ignored: free again (the cup may touch the surface).
    let q = Query {
        tool_tip_clearance: 0.06,
        ..Query::default()
    };
    let c = robot.first_collision(&world, &into, &q).unwrap();
    assert_eq!(c, None, "{:?}", c.map(|c| robot.describe(&world, &c)));
    // Padding makes a close pose a collision: 8 cm above with a 10 cm safety distance.
    let padded = Query {
        padding: 0.1,
        ..Query::default()
    };
    assert!(!robot.is_free(&world, &above, &padded));
}

#[test]
fn the_tool_inside_a_wall_or_the_table_is_detected() {
    let scene = reference_scene();
    let world = true_world(&scene);
    let robot = robot(world.cell());
    let c = scene.container();
    // The container's front wall (facing the robot) at mid height.
    let wall = c.pose * Point3::new(-c.inner_size.x / 2.0 - 0.01, 0.0, 1.0);
    let q = ik(&robot, &down_at(wall));
    let contact = robot
        .first_collision(&world, &q, &Query::default())
        .unwrap()
        .expect("hit");
    assert!(
        matches!(contact.part, RobotPart::Tool(_)),
        "{}",
        robot.describe(&world, &contact)
    );
    assert!(
        matches!(
            contact.obstacle,
            ObstacleKind::Container(ContainerPart::Wall(_) | ContainerPart::Rim(_))
        ),
        "{}",
        robot.describe(&world, &contact)
    );
    // The drop-off table (top at 0.75 m): 5 cm into it.
    let table = down_at(Point3::new(0.2, -1.9, 0.70));
    let q = ik(&robot, &table);
    let contact = robot
        .first_collision(&world, &q, &Query::default())
        .unwrap()
        .expect("hit");
    assert_eq!(contact.obstacle, ObstacleKind::DropOff);
    // 5 cm above it: free.
    let q = ik(&robot, &down_at(Point3::new(0.2, -1.9, 0.80)));
    assert!(robot.is_free(&world, &q, &Query::default()));
}

#[test]
fn a_held_parcel_sweeping_through_the_container_wall_is_detected() {
    // An empty container: only the static cell.
    let cell = reference_cell();
    let world = CollisionWorld::new(cell.clone());
    let robot = robot(&cell);
    let a = ik(&robot, &down_at(Point3::new(1.0, 0.0, 1.45)));
    let b = ik(&robot, &down_at(Point3::new(1.8, 0.0, 1.45)));
    let step = 0.01;
    // The empty gripper passes 23 cm above the rim.
    assert!(
        robot
            .segment_free(&world, &a, &b, step, &Query::default())
            .unwrap()
    );
    // A 35 cm deep parcel hangs below the rim's top (1.22 m): it sweeps through the wall.
    let held = HeldParcel::under_cup(Vector3::new(0.3, 0.3, 0.35));
    let q = Query::holding(held);
    assert!(robot.is_free(&world, &a, &q));
    assert!(robot.is_free(&world, &b, &q));
    assert!(!robot.segment_free(&world, &a, &b, step, &q).unwrap());
    let (t, c) = robot
        .first_collision_on_segment(&world, &a, &b, step, &q)
        .unwrap()
        .expect("hit");
    assert!(t > 0.0 && t < 1.0);
    assert_eq!(c.part, RobotPart::Held);
    assert!(
        matches!(c.obstacle, ObstacleKind::Container(_)),
        "{}",
        robot.describe(&world, &c)
    );
    // A flat parcel (10 cm) clears the rim.
    let flat = Query::holding(HeldParcel::under_cup(Vector3::new(0.3, 0.3, 0.10)));
    assert!(robot.segment_free(&world, &a, &b, step, &flat).unwrap());
}

#[test]
fn snapshot_of_a_scan_blocks_the_pile_and_the_grasp_zone_lets_the_cup_touch() {
    let scene = reference_scene();
    let cell = CellGeometry::from_scene(&scene).unwrap();
    let robot = robot(&cell);
    let points = top_down_scan(&scene, 0.01);
    let params = HierarchyParams {
        max_depth: 6,
        ..HierarchyParams::default()
    };
    let (boxes, _) = build_contents(&points, scene.container(), &params);
    let mut world = CollisionWorld::new(cell);
    world.set_container_pose(&scene.container().pose);
    world.set_contents_boxes(&boxes);
    assert!(robot.is_free(&world, &HOME, &Query::default()));

    let (p, face) = top_parcel(&scene);
    // The cup 2 cm into the parcel: the scanned boxes block it.
    let grasp = ik(&robot, &along(&face, 0.02));
    let c = robot
        .first_collision(&world, &grasp, &Query::default())
        .unwrap()
        .expect("blocked");
    assert!(
        matches!(c.obstacle, ObstacleKind::Contents(_)),
        "{}",
        robot.describe(&world, &c)
    );
    // 15 cm out: free.
    let pre = ik(&robot, &along(&face, -0.15));
    let c = robot
        .first_collision(&world, &pre, &Query::default())
        .unwrap();
    assert_eq!(c, None, "{:?}", c.map(|c| robot.describe(&world, &c)));
    let grasp = ik(&robot, &face);
    // The grasped parcel as a zone: the cup may touch (and the parcel be lifted).
    let zone = GraspZone {
        pose: p.pose,
        half_extents: p.size / 2.0 + Vector3::repeat(0.01),
    };
    let held = HeldParcel::from_poses(&robot.tcp(&grasp), &p.pose, p.size);
    let with_zone = Query {
        grasp_zone: Some(zone),
        held: Some(held),
        ..Query::default()
    };
    let free = robot.first_collision(&world, &grasp, &with_zone).unwrap();
    assert_eq!(free, None, "{:?}", free.map(|c| robot.describe(&world, &c)));
    assert!(
        robot
            .segment_free(&world, &grasp, &pre, 0.005, &with_zone)
            .unwrap()
    );
}

#[test]
fn true_scene_check_with_a_held_parcel_after_attach() {
    let mut scene = reference_scene();
    let (p, tcp) = top_parcel(&scene);
    scene.attach(p.id, &tcp).unwrap();
    let world = true_world(&scene);
    assert_eq!(
        world.parcels().len(),
        39,
        "the attached parcel is not an obstacle"
    );
    let robot = robot(world.cell());
    let q = ik(&robot, &tcp);
    let mut held = HeldParcel::from_poses(&tcp, &p.pose, p.size);
    held.inflate = -0.005;
    let query = Query {
        held: Some(held),
        tool_tip_clearance: 0.005,
        ..Query::default()
    };
    let c = robot.first_collision(&world, &q, &query).unwrap();
    assert_eq!(c, None, "{:?}", c.map(|c| robot.describe(&world, &c)));
    // Pushed 10 cm further in with the parcel, it collides with what lies below.
    let lower = ik(&robot, &along(&tcp, 0.10));
    assert!(!robot.is_free(&world, &lower, &query));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let cell = reference_cell();
    let world = CollisionWorld::new(cell.clone());
    let robot = robot(&cell);
    let mut q = HOME;
    q[2] = f64::NAN;
    assert!(
        robot
            .first_collision(&world, &q, &Query::default())
            .is_err()
    );
    assert!(!robot.is_free(&world, &q, &Query::default()));
    assert!(
        robot
            .segment_free(&world, &HOME, &HOME, 0.0, &Query::default())
            .is_err()
    );
    let bad = Query {
        padding: f64::INFINITY,
        ..Query::default()
    };
    assert!(robot.first_collision(&world, &HOME, &bad).is_err());
}
