//! Snapshots through their wire form (header + slice): round trip and refusal of bad data.

mod common;

use std::mem::MaybeUninit;

use kiste_collision_model::{CollisionWorld, HierarchyParams, Snapshot, build_contents};
use kiste_interfaces::picking::CollisionBox;
use nalgebra::{Isometry3, Vector3};

fn snapshot() -> Snapshot {
    let scene = common::reference_scene();
    let points = common::top_down_scan(&scene, 0.02);
    let (boxes, stats) = build_contents(&points, scene.container(), &HierarchyParams::default());
    Snapshot {
        version: 7,
        stamp_ns: 123,
        cloud_stamp_ns: 100,
        cloud_sequence: 3,
        container_pose: Isometry3::new(
            Vector3::new(2.01, -0.02, 0.0),
            Vector3::new(0.0, 0.0, 0.03),
        ),
        depth: stats.depth,
        points: stats.used,
        margin: HierarchyParams::default().margin,
        wall_clearance: HierarchyParams::default().wall_clearance,
        boxes,
    }
}

#[test]
fn round_trip_through_header_and_slice() {
    let snap = snapshot();
    let header = snap.header();
    assert_eq!(header.boxes as usize, snap.boxes.len());
    let mut slice = vec![MaybeUninit::<CollisionBox>::uninit(); snap.boxes.len()];
    snap.write_slice(&mut slice).unwrap();
    let boxes: Vec<CollisionBox> = slice.iter().map(|b| unsafe { b.assume_init() }).collect();
    let back = Snapshot::from_sample(&header, &boxes).unwrap();
    assert_eq!(back.boxes, snap.boxes);
    assert_eq!(back.version, 7);
    assert_eq!(back.cloud_sequence, 3);
    assert!(
        (back.container_pose.translation.vector - snap.container_pose.translation.vector).norm()
            < 1e-12
    );
    assert!(
        back.container_pose
            .rotation
            .angle_to(&snap.container_pose.rotation)
            < 1e-12
    );
    // A world takes the sample directly: container moved, boxes loaded, version kept.
    let mut world = CollisionWorld::new(common::reference_cell());
    world.set_snapshot_sample(&header, &boxes).unwrap();
    assert_eq!(world.snapshot_version(), Some(7));
    assert_eq!(world.contents().len(), snap.boxes.len());
    assert_eq!(world.container_pose().translation.x, 2.01);
    // A slice of the wrong length is refused when writing.
    let mut short = vec![MaybeUninit::<CollisionBox>::uninit(); snap.boxes.len() - 1];
    assert!(snap.write_slice(&mut short).is_err());
}

#[test]
fn corrupt_samples_are_refused_and_leave_the_world_unchanged() {
    let snap = snapshot();
    let header = snap.header();
    let mut world = CollisionWorld::new(common::reference_cell());
    world.set_snapshot_sample(&header, &snap.boxes).unwrap();
    let before = world.contents().len();

    let mut nan = snap.boxes.clone();
    nan[1].max[2] = f64::NAN;
    let mut inverted = snap.boxes.clone();
    inverted[0].min[0] = inverted[0].max[0] + 0.1;
    let mut huge = snap.boxes.clone();
    huge[0].max[1] = 1e9;
    let mut bad_pose = header;
    bad_pose.container_pose.qw = 3.0;
    let mut nan_pose = header;
    nan_pose.container_pose.x = f64::NAN;
    let mut count = header;
    count.boxes += 1;
    let cases: [(&str, _, &[CollisionBox]); 6] = [
        ("NaN box", header, &nan),
        ("min > max", header, &inverted),
        ("huge", header, &huge),
        ("quaternion", bad_pose, &snap.boxes),
        ("NaN pose", nan_pose, &snap.boxes),
        ("count", count, &snap.boxes),
    ];
    for (what, h, boxes) in cases {
        let e = world.set_snapshot_sample(&h, boxes).expect_err(what);
        assert!(!e.to_string().is_empty());
        assert!(Snapshot::from_sample(&h, boxes).is_err(), "{what}");
        assert_eq!(world.contents().len(), before, "{what} changed the world");
        assert_eq!(world.snapshot_version(), Some(7));
    }
    // An empty snapshot is valid (empty container).
    let mut empty = header;
    empty.boxes = 0;
    empty.version = 8;
    world.set_snapshot_sample(&empty, &[]).unwrap();
    assert!(world.contents().is_empty());
}
