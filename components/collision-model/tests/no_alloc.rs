//! Checks allocate nothing (a counting allocator on the test thread): configuration checks,
//! segment checks, with and without a held parcel, against the true scene and a snapshot;
//! re-applying a snapshot sample or a scene state of the same size, or moving the container,
//! allocates nothing either.

mod common;

use kiste_collision_model::{
    CellGeometry, CollisionWorld, HeldParcel, HierarchyParams, Query, Snapshot, build_contents,
};
use kiste_realtime::alloc_count::{CountingAllocator, count_allocations, thread_allocations};
use kiste_scene::component::parcel_pose;
use nalgebra::{Isometry3, Vector3};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn checks_and_same_size_updates_do_not_allocate() {
    let scene = common::reference_scene();
    let cell = CellGeometry::from_scene(&scene).unwrap();
    let robot = common::robot(&cell);
    let mut truth = CollisionWorld::new(cell.clone());
    truth.set_scene(&scene);
    let points = common::top_down_scan(&scene, 0.02);
    let (boxes, stats) = build_contents(&points, scene.container(), &HierarchyParams::default());
    let snap = Snapshot {
        version: 1,
        stamp_ns: 0,
        cloud_stamp_ns: 0,
        cloud_sequence: 1,
        container_pose: scene.container().pose,
        depth: stats.depth,
        points: stats.used,
        margin: HierarchyParams::default().margin,
        wall_clearance: HierarchyParams::default().wall_clearance,
        boxes,
    };
    let header = snap.header();
    let mut scanned = CollisionWorld::new(cell);
    scanned.set_snapshot_sample(&header, &snap.boxes).unwrap();
    let parcels: Vec<_> = scene.parcels().iter().map(parcel_pose).collect();
    truth.set_parcel_poses(&parcels).unwrap();

    let held = Query::holding(HeldParcel::under_cup(Vector3::new(0.3, 0.25, 0.2)));
    let b = common::ik(
        &robot,
        &common::down_at(nalgebra::Point3::new(2.0, 0.0, 1.0)),
    );
    let mut collisions = 0;
    // The counting allocator is installed: a box is one allocation.
    assert_eq!(count_allocations(|| Box::new(1u64)).1, 1);
    let before = thread_allocations();
    for world in [&truth, &scanned] {
        for query in [Query::default(), held] {
            for k in 0..50 {
                let t = k as f64 / 50.0;
                let q: [f64; 6] =
                    std::array::from_fn(|i| common::HOME[i] + (b[i] - common::HOME[i]) * t);
                if robot.first_collision(world, &q, &query).unwrap().is_some() {
                    collisions += 1;
                }
            }
            robot
                .segment_free(world, &common::HOME, &b, 0.01, &query)
                .unwrap();
        }
    }
    // Same-size updates reuse the world's buffers.
    scanned.set_snapshot_sample(&header, &snap.boxes).unwrap();
    truth.set_parcel_poses(&parcels).unwrap();
    truth.set_container_pose(&(Isometry3::translation(0.01, 0.0, 0.0) * scene.container().pose));
    assert_eq!(
        thread_allocations() - before,
        0,
        "checks or same-size updates allocated"
    );
    assert!(
        collisions > 0,
        "the sweep down into the container must hit something"
    );
}
