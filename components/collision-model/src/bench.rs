//! The collision model's benchmark (`kiste bench collision`): snapshot build time for a scan
//! of the reference scene, and checks per second for the KR 150 with its gripper against
//! that snapshot and against the true scene. Prints numbers; asserts nothing about time.

use std::time::Instant;

use kiste_robot_model::Joints;
use kiste_scene::{Ray, Scene};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::cell::CellGeometry;
use crate::contents::{ContentsBuilder, HierarchyParams};
use crate::error::CollisionError;
use crate::robot::{HeldParcel, Query, RobotCollider, ToolGeometry};
use crate::world::CollisionWorld;

/// Timing of one kind of check.
#[derive(Debug, Clone, Serialize)]
pub struct CheckTiming {
    /// What was checked.
    pub name: String,
    /// Checks made.
    pub checks: usize,
    /// Share of them in collision.
    pub colliding: f64,
    /// Checks per second (single thread).
    pub checks_per_s: f64,
    /// Mean time per check, µs.
    pub mean_us: f64,
}

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct CollisionBenchReport {
    /// Points in the scan the snapshot was built from.
    pub scan_points: usize,
    /// Of them inside the container.
    pub used_points: u64,
    /// Leaves of the snapshot.
    pub boxes: u32,
    /// Depth reached.
    pub depth: u32,
    /// Median time to build the snapshot from the scan, ms (over `build_runs`).
    pub build_ms_median: f64,
    /// Fastest build, ms.
    pub build_ms_min: f64,
    /// Builds timed.
    pub build_runs: usize,
    /// Time to apply a snapshot (header + slice) to a world, µs.
    pub apply_snapshot_us: f64,
    /// The check timings.
    pub checks: Vec<CheckTiming>,
}

/// A top-down scan of the scene's container on a square grid chosen to give about `points`
/// hits (ray cast, one per grid cell), world frame.
pub fn synthetic_scan(scene: &Scene, points: usize) -> Vec<Point3<f64>> {
    let c = scene.container();
    let (sx, sy) = (c.inner_size.x + 0.2, c.inner_size.y + 0.2);
    let pitch = (sx * sy / points.max(1) as f64).sqrt();
    let (nx, ny) = ((sx / pitch).ceil() as usize, (sy / pitch).ceil() as usize);
    let mut out = Vec::with_capacity(nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let local = Point3::new(
                -sx / 2.0 + (i as f64 + 0.5) * pitch,
                -sy / 2.0 + (j as f64 + 0.5) * pitch,
                3.0,
            );
            let ray = Ray::new(c.pose * local, -Vector3::z(), 5.0);
            if let Some(hit) = scene.cast_ray(&ray) {
                out.push(hit.point);
            }
        }
    }
    out
}

fn time_checks(
    name: &str,
    robot: &RobotCollider,
    world: &CollisionWorld,
    configs: &[Joints],
    query: &Query,
) -> Result<CheckTiming, CollisionError> {
    let start = Instant::now();
    let mut hits = 0usize;
    for q in configs {
        if robot.first_collision(world, q, query)?.is_some() {
            hits += 1;
        }
    }
    let s = start.elapsed().as_secs_f64();
    Ok(CheckTiming {
        name: name.to_owned(),
        checks: configs.len(),
        colliding: hits as f64 / configs.len().max(1) as f64,
        checks_per_s: configs.len() as f64 / s.max(1e-12),
        mean_us: s * 1e6 / configs.len().max(1) as f64,
    })
}

/// Runs the benchmark on a loaded scene (parcels = the true contents): a scan of about
/// `scan_points` points, `checks` configurations per kind (random within the joint limits,
/// and reachable poses above and inside the container), seeded by `seed`.
pub fn run(
    scene: &Scene,
    scan_points: usize,
    checks: usize,
    seed: u64,
    params: &HierarchyParams,
) -> Result<CollisionBenchReport, CollisionError> {
    let cell = CellGeometry::from_scene(scene)?;
    let robot = RobotCollider::kr150(ToolGeometry::suction_cup_60(), &cell)?;
    let scan = synthetic_scan(scene, scan_points);
    let world_pts: Vec<[f64; 3]> = scan.iter().map(|p| [p.x, p.y, p.z]).collect();

    let mut builder = ContentsBuilder::new();
    let mut boxes = Vec::new();
    let runs = 7;
    let mut times = Vec::with_capacity(runs);
    let mut stats = Default::default();
    for _ in 0..runs {
        let t = Instant::now();
        stats = builder.build(
            world_pts.iter().copied(),
            scene.container(),
            params,
            &mut boxes,
        );
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);

    let snapshot = crate::Snapshot {
        version: 1,
        stamp_ns: 0,
        cloud_stamp_ns: 0,
        cloud_sequence: 1,
        container_pose: scene.container().pose,
        depth: stats.depth,
        points: stats.used,
        margin: params.margin,
        wall_clearance: params.wall_clearance,
        boxes: boxes.clone(),
    };
    let header = snapshot.header();
    let mut scanned = CollisionWorld::new(cell.clone());
    scanned.set_snapshot_sample(&header, &boxes)?;
    let t = Instant::now();
    let applies = 100;
    for _ in 0..applies {
        scanned.set_snapshot_sample(&header, &boxes)?;
    }
    let apply_us = t.elapsed().as_secs_f64() * 1e6 / applies as f64;
    let mut truth = CollisionWorld::new(cell);
    truth.set_scene(scene);

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let limits = robot.model().limits();
    let (lo, hi) = (limits.lower(), limits.upper());
    let random: Vec<Joints> = (0..checks)
        .map(|_| std::array::from_fn(|i| rng.random_range(lo[i]..hi[i])))
        .collect();
    // Poses the planner spends its time on: the cup above and inside the container,
    // tilted up to 30°.
    let c = scene.container();
    let mut near = Vec::with_capacity(checks);
    use std::f64::consts::FRAC_PI_2;
    let mut seed_q = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0];
    let mut tries = 0;
    while near.len() < checks && tries < checks * 20 {
        tries += 1;
        let local = Point3::new(
            rng.random_range(-0.5..0.5) * c.inner_size.x,
            rng.random_range(-0.5..0.5) * c.inner_size.y,
            rng.random_range(0.3..1.8),
        );
        let tilt = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-3.1..3.1),
        );
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let tcp = Isometry3::from_parts(Translation3::from((c.pose * local).coords), tilt * down);
        if let Some(q) = robot.ik_tcp(&tcp, &seed_q) {
            near.push(q);
            seed_q = q;
        }
    }
    let held = Query::holding(HeldParcel::under_cup(Vector3::new(0.35, 0.3, 0.2)));
    let plain = Query::default();
    let checks = vec![
        time_checks(
            "random in limits, snapshot",
            &robot,
            &scanned,
            &random,
            &plain,
        )?,
        time_checks(
            "random in limits, true scene",
            &robot,
            &truth,
            &random,
            &plain,
        )?,
        time_checks(
            "over the container, snapshot",
            &robot,
            &scanned,
            &near,
            &plain,
        )?,
        time_checks(
            "over the container, snapshot, held parcel",
            &robot,
            &scanned,
            &near,
            &held,
        )?,
        time_checks(
            "over the container, true scene",
            &robot,
            &truth,
            &near,
            &plain,
        )?,
        time_checks(
            "over the container, true scene, held parcel",
            &robot,
            &truth,
            &near,
            &held,
        )?,
    ];
    Ok(CollisionBenchReport {
        scan_points: scan.len(),
        used_points: stats.used,
        boxes: stats.boxes,
        depth: stats.depth,
        build_ms_median: times[runs / 2],
        build_ms_min: times[0],
        build_runs: runs,
        apply_snapshot_us: apply_us,
        checks,
    })
}
