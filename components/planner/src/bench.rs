//! The planner benchmark in the reference cell (`kiste bench planner`): grasp queries on the
//! visible top faces of the settled ground-truth parcels, checked against a snapshot built by
//! the collision model from a simulated top-down scan of the same scene.

use std::path::Path;
use std::time::{Duration, Instant};

use kiste_collision_model::{
    CellGeometry, CollisionWorld, HeldParcel, HierarchyParams, Query, ToolGeometry, build_contents,
};
use kiste_interfaces::picking::PickSegment;
use kiste_interfaces::picking::{GraspCandidate, GraspKind};
use kiste_robot_model::Joints;
use kiste_scene::{CellDescription, ObjectKind, Ray, Scene};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::Serialize;

use crate::pick::{PickParams, PickPlan, PickPlanner};

/// Order statistics of one quantity.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Median.
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Mean.
    pub mean: f64,
    /// Largest value.
    pub max: f64,
}

impl Stats {
    /// Statistics of `v` (all zero for an empty slice).
    pub fn of(v: &[f64]) -> Stats {
        if v.is_empty() {
            return Stats::default();
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let rank = |p: f64| s[((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
        Stats {
            median: rank(0.5),
            p99: rank(0.99),
            mean: s.iter().sum::<f64>() / s.len() as f64,
            max: s[s.len() - 1],
        }
    }
}

/// Robot time by [`PickSegment`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SegmentTimes {
    /// Start to the grasp.
    pub approach: Stats,
    /// The grasp to the place pose: lift, transfer and putting down.
    pub transfer: Stats,
    /// Up from the place pose, and back to the scan pose.
    pub retreat: Stats,
}

/// The robot time of `plan`'s segments (approach, transfer, retreat) as the sequencer runs
/// them: each run of blended waypoints up to the stop that ends it as one blended path, each
/// stop after a stop as a line from rest to rest.
pub fn robot_time(planner: &PickPlanner, plan: &PickPlan) -> Result<[f64; 3], String> {
    let parts = robot_time_by_part(planner, plan)?;
    Ok([
        parts[0] + parts[1],
        parts[2] + parts[3] + parts[4],
        parts[5] + parts[6],
    ])
}

/// The robot time of each of `plan`'s seven parts (see [`PartTimes`]), run as in
/// [`robot_time`]: where a pick's time goes.
pub fn robot_time_by_part(planner: &PickPlanner, plan: &PickPlan) -> Result<[f64; 7], String> {
    let model = &planner.params().execution;
    let wps = &plan.waypoints;
    let mut times = [0.0; 7];
    let Some(first) = wps.first() else {
        return Ok(times);
    };
    let mut at = first.position;
    let mut run: Vec<Joints> = Vec::new();
    for (i, w) in wps.iter().enumerate().skip(1) {
        run.push(w.position);
        if w.stop == 0 {
            continue;
        }
        let mode = if run.len() > 1 {
            kiste_motion_generator::follower::PathMode::Blend
        } else {
            kiste_motion_generator::follower::PathMode::StopAtEach
        };
        // A run lies within one part: the part of the stop that ends it.
        let part = plan.waypoint_parts.get(i).copied().unwrap_or(0).min(6);
        times[part] += model.run_time(&at, &run, mode)?;
        at = w.position;
        run.clear();
    }
    Ok(times)
}

/// Robot time by part of a pick: the seven runs between the plan's fixed stops.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PartTimes {
    /// Free space from the start to the pre-grasp.
    pub approach: Stats,
    /// Straight along the grasp normal onto the face.
    pub straight_approach: Stats,
    /// Straight up out of the container with the parcel.
    pub lift: Stats,
    /// Free space to above the drop-off.
    pub transfer: Stats,
    /// Straight down onto the drop-off.
    pub place: Stats,
    /// Straight up from the released parcel.
    pub retreat_up: Stats,
    /// Free space back to the scan pose (none where the pick ends out of the sensors' view).
    pub back: Stats,
}

impl PartTimes {
    /// The statistics of each part over `times` (one `[f64; 7]` per plan).
    pub fn of(times: &[[f64; 7]]) -> PartTimes {
        let part = |k: usize| Stats::of(&times.iter().map(|t| t[k]).collect::<Vec<_>>());
        PartTimes {
            approach: part(0),
            straight_approach: part(1),
            lift: part(2),
            transfer: part(3),
            place: part(4),
            retreat_up: part(5),
            back: part(6),
        }
    }
}

/// What `kiste bench planner` prints (JSON).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PlannerBenchReport {
    /// Queries planned.
    pub total: usize,
    /// Queries with a pick plan.
    pub solved: usize,
    /// Queries solved with one of the three grasps on their primary face.
    pub solved_primary_face: usize,
    /// The seed of the query generator and the planner.
    pub seed: u64,
    /// Budget per query, s.
    pub budget_s: f64,
    /// Parcels of the scene whose top face the scan sees (grasp targets).
    pub visible_parcels: usize,
    /// Points of the simulated scan, and snapshot boxes built from them.
    pub scan_points: usize,
    /// Leaves of the snapshot.
    pub snapshot_boxes: usize,
    /// Time from the request to a complete raw plan (all segments), s.
    pub time_to_first_solution_s: Stats,
    /// Whole planning time including shortcutting, s.
    pub planning_s: Stats,
    /// Joint-space path length of the whole pick before shortcutting, rad.
    pub length_before_shortcut_rad: Stats,
    /// ... and after.
    pub length_after_shortcut_rad: Stats,
    /// Mean relative reduction of the length by shortcutting, percent.
    pub shortcut_reduction_percent: f64,
    /// Waypoints per plan.
    pub waypoints: Stats,
    /// Candidates tried per solved query.
    pub candidates_tried: Stats,
    /// Robot time of each solved plan, run as the sequencer sends it (blended runs blended,
    /// the other waypoints stopped at) by the motion generator's follower, s.
    pub robot_time_s: Stats,
    /// The same by segment: start to grasp, grasp to the place pose, the retreat, s.
    pub robot_time_by_segment_s: SegmentTimes,
    /// The same by part of the pick, s.
    pub robot_time_by_part_s: PartTimes,
    /// Visible faces with a complete pick from the scan pose (three grasps on the face
    /// alone): how much of the pile the arm with this gripper can take right now.
    pub pickable_faces: usize,
    /// Solved queries whose plan, replayed against the true scene (ground-truth parcels, the
    /// true grasped parcel held at the cup from the grasp on), touches something: what the
    /// snapshot could not show (a neighbour overhanging the grasped parcel, a parcel larger
    /// than its visible top).
    pub true_scene_contacts: usize,
    /// The first contact of each such plan: query, segment and what touched what.
    pub true_scene_contact_list: Vec<String>,
    /// Unsolved queries: index and the failure of each tried candidate.
    pub failures: Vec<String>,
}

/// The benchmark world: the planner with the scanned snapshot applied, the scene, and the
/// visible parcels' top faces.
pub struct BenchWorld {
    /// Planner with the snapshot of the simulated scan.
    pub planner: PickPlanner,
    /// The ground-truth scene.
    pub scene: Scene,
    /// Visible top faces: (parcel index, face centre pose with z = outward normal, half sizes
    /// of the face along its x and y).
    pub faces: Vec<(usize, Isometry3<f64>, [f64; 2])>,
    /// Points of the simulated scan.
    pub scan_points: usize,
    /// Snapshot leaves.
    pub boxes: usize,
}

/// Loads the cell file (with settled parcels), scans it top-down on a 1 cm grid, builds the
/// snapshot with the collision model and sets it on a KR 150 pick planner.
pub fn bench_world(cell_file: &Path, params: PickParams) -> Result<BenchWorld, String> {
    let desc = CellDescription::load(cell_file).map_err(|e| e.to_string())?;
    bench_world_from(&desc, ToolGeometry::suction_cup_60(), params)
}

/// [`bench_world`] for a loaded cell description.
pub fn bench_world_from(
    desc: &CellDescription,
    tool: ToolGeometry,
    params: PickParams,
) -> Result<BenchWorld, String> {
    let scene = Scene::load(desc).map_err(|e| e.to_string())?;
    let mut planner = PickPlanner::for_cell(desc, tool, params).map_err(|e| e.to_string())?;
    let container = *scene.container();
    let c = container.pose;
    let (sx, sy) = (container.inner_size.x, container.inner_size.y);
    let mut points = Vec::new();
    let step = 0.01;
    let (nx, ny) = ((sx / step) as usize, (sy / step) as usize);
    for i in 0..=nx {
        for j in 0..=ny {
            let local = Point3::new(
                -sx / 2.0 + i as f64 * step,
                -sy / 2.0 + j as f64 * step,
                3.0,
            );
            let origin = c * local;
            let ray = Ray::new(origin, -Vector3::z(), 5.0);
            if let Some(hit) = scene.cast_ray(&ray) {
                points.push(hit.point);
            }
        }
    }
    let (boxes, _) = build_contents(&points, &container, &HierarchyParams::default());
    planner.set_snapshot_boxes(&boxes);

    let mut faces = Vec::new();
    for (k, p) in scene.parcels().iter().enumerate() {
        let r = p.pose.rotation.to_rotation_matrix();
        let axes = [r * Vector3::x(), r * Vector3::y(), r * Vector3::z()];
        // The face with the most upward outward normal.
        let (mut best, mut sign, mut up) = (0, 1.0, f64::MIN);
        for (a, axis) in axes.iter().enumerate() {
            for s in [1.0, -1.0] {
                if s * axis.z > up {
                    (best, sign, up) = (a, s, s * axis.z);
                }
            }
        }
        let n = axes[best] * sign;
        let centre = p.pose * Point3::from(Vector3::ith(best, sign * p.size[best] / 2.0));
        let (u, v) = ((best + 1) % 3, (best + 2) % 3);
        let half = [p.size[u] / 2.0, p.size[v] / 2.0];
        let x = axes[u];
        let y = n.cross(&x);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, n]));
        let face = Isometry3::from_parts(
            centre.coords.into(),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        // Visible: a ray from above hits this parcel at the face centre.
        let ray = Ray::new(centre + Vector3::z() * 3.0, -Vector3::z(), 5.0);
        let visible = matches!(scene.cast_ray(&ray), Some(h)
            if h.object == ObjectKind::Parcel(p.id) && (h.point - centre).norm() < 0.01);
        if visible && half[0] > 0.045 && half[1] > 0.045 {
            faces.push((k, face, half));
        }
    }
    Ok(BenchWorld {
        planner,
        scene,
        faces,
        scan_points: points.len(),
        boxes: boxes.len(),
    })
}

/// A suction grasp on `face` at offset (`du`, `dv`) from its centre (m), rotated by `yaw`
/// about the face normal; z points into the surface.
pub fn grasp_on_face(face: &Isometry3<f64>, du: f64, dv: f64, yaw: f64, id: u32) -> GraspCandidate {
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    let point = face * Point3::new(du, dv, 0.0);
    let pose = Isometry3::from_parts(point.coords.into(), face.rotation * flip * spin);
    GraspCandidate {
        id,
        kind: GraspKind::Suction as u32,
        pose: kiste_scene::component::pose_to_msg(&pose),
        coverage: 1.0,
        ..Default::default()
    }
}

/// The yaw about `face`'s normal (as [`grasp_on_face`] takes it) that turns a grasp at
/// `point` with its x radially away from the vertical axis through `axis` (the robot's base):
/// how the wrist naturally meets a surface in front of it.
///
/// ```
/// use kiste_planner::bench::radial_yaw;
/// use nalgebra::{Isometry3, Point3, Vector3};
///
/// // A level face straight ahead of the base (+x): the grasp's x (the face's x turned by the
/// // flip onto the surface) already points away from it.
/// let face = Isometry3::translation(2.0, 0.0, 0.5);
/// let yaw = radial_yaw(&face, &Point3::new(2.0, 0.0, 0.5), &Vector3::zeros());
/// assert!(yaw.abs() < 1e-12);
/// ```
pub fn radial_yaw(face: &Isometry3<f64>, point: &Point3<f64>, axis: &Vector3<f64>) -> f64 {
    let radial = Vector3::new(point.x - axis.x, point.y - axis.y, 0.0);
    // The grasp frame before the yaw: the face's, flipped about x onto the surface.
    let gx = face.rotation * Vector3::x();
    let gy = -(face.rotation * Vector3::y());
    radial.dot(&gy).atan2(radial.dot(&gx))
}

/// Visible-face grasps: `n` candidates on one face, the first at its centre, the others at
/// random offsets keeping the 60 mm cup 15 mm inside the face's edges, yaw about the normal turned towards the robot's wrist
/// (the cup is round, so the yaw is free: the one with the smallest wrist rotation is kept
/// first) plus random variation.
pub fn random_candidates(
    face: &Isometry3<f64>,
    half: [f64; 2],
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<GraspCandidate> {
    (0..n)
        .map(|i| {
            let mu = (half[0] - 0.045).max(0.0);
            let mv = (half[1] - 0.045).max(0.0);
            // The first grasp on a face at its centre (farthest from the neighbours), the
            // others anywhere the cup fits.
            let (du, dv) = if i == 0 {
                (0.0, 0.0)
            } else {
                (
                    if mu > 0.0 {
                        rng.random_range(-mu..=mu)
                    } else {
                        0.0
                    },
                    if mv > 0.0 {
                        rng.random_range(-mv..=mv)
                    } else {
                        0.0
                    },
                )
            };
            // Align the grasp's x with the world's radial direction from the robot (how the
            // wrist naturally meets a surface in front of it), then vary.
            let point = face * Point3::new(du, dv, 0.0);
            let yaw = radial_yaw(face, &point, &Vector3::zeros()) + rng.random_range(-0.5..=0.5);
            grasp_on_face(face, du, dv, yaw, i as u32)
        })
        .collect()
}

/// Runs `queries` pick queries from the scan pose or a random free start near it, `budget_s`
/// each. Every query is a ranked list the way the strategy writes one: three grasps on the
/// query's primary face (faces in turn), then one grasp on every other visible face in random
/// order; the planner takes the first candidate with a complete pick.
pub fn run_bench(
    cell_file: &Path,
    queries: usize,
    seed: u64,
    budget_s: f64,
) -> Result<(PlannerBenchReport, Vec<PickPlan>), String> {
    let desc = CellDescription::load(cell_file).map_err(|e| e.to_string())?;
    run_bench_in(
        &desc,
        ToolGeometry::suction_cup_60(),
        queries,
        seed,
        budget_s,
    )
}

/// [`run_bench`] for a loaded cell and a gripper geometry.
pub fn run_bench_in(
    desc: &CellDescription,
    tool: ToolGeometry,
    queries: usize,
    seed: u64,
    budget_s: f64,
) -> Result<(PlannerBenchReport, Vec<PickPlan>), String> {
    let world = bench_world_from(desc, tool, PickParams::default())?;
    if world.faces.is_empty() {
        return Err("no visible parcel top face in the scene".into());
    }
    let planner = &world.planner;
    let scan = planner.params().scan_pose;
    if let Ok(Some(contact)) = planner.robot().first_collision(
        planner.world(),
        &scan,
        &kiste_collision_model::Query::default(),
    ) {
        return Err(format!(
            "the scan pose {scan:?} is in collision: {}",
            planner.robot().describe(planner.world(), &contact)
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut report = PlannerBenchReport {
        total: queries,
        seed,
        budget_s,
        visible_parcels: world.faces.len(),
        scan_points: world.scan_points,
        snapshot_boxes: world.boxes,
        ..Default::default()
    };
    let (mut first, mut total_t, mut raw, mut short, mut wps, mut tried, mut red) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut plans = Vec::new();
    let (mut robot, mut by_segment) = (Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
    let mut by_part: Vec<[f64; 7]> = Vec::new();
    let nf = world.faces.len();
    let truth = CellGeometry::from_scene(&world.scene).map_err(|e| e.to_string())?;
    for q in 0..queries {
        let primary = q % nf;
        let (_, face, half) = world.faces[primary];
        let mut cands = random_candidates(&face, half, 3, &mut rng);
        let mut face_of = vec![primary; 3];
        let mut others: Vec<usize> = (0..nf).filter(|&k| k != primary).collect();
        for i in (1..others.len()).rev() {
            let j = rng.random_range(0..=i);
            others.swap(i, j);
        }
        for k in others {
            let (_, f, h) = world.faces[k];
            let mut c = random_candidates(&f, h, 1, &mut rng)[0];
            c.id = cands.len() as u32;
            cands.push(c);
            face_of.push(k);
        }
        let start: Joints = if q % 2 == 0 {
            scan
        } else {
            // A random free start near the scan pose.
            let mut s = scan;
            for _ in 0..100 {
                let mut t = scan;
                for v in t.iter_mut() {
                    *v += rng.random_range(-0.3..=0.3);
                }
                if planner.within_limits(&t) && planner.start_free(&t) {
                    s = t;
                    break;
                }
            }
            s
        };
        let deadline = Instant::now() + Duration::from_secs_f64(budget_s);
        match planner.plan(&start, &cands, deadline, &mut rng) {
            Ok(plan) => {
                report.solved += 1;
                if plan.rank < 3 {
                    report.solved_primary_face += 1;
                }
                first.push(plan.first_solution_s);
                total_t.push(plan.planning_s);
                raw.push(plan.raw_length);
                short.push(plan.length);
                red.push(100.0 * (1.0 - plan.length / plan.raw_length.max(1e-12)));
                wps.push(plan.waypoints.len() as f64);
                tried.push(plan.tried as f64);
                match robot_time_by_part(planner, &plan) {
                    Ok(t) => {
                        robot.push(t.iter().sum());
                        let segments = [t[0] + t[1], t[2] + t[3] + t[4], t[5] + t[6]];
                        for (all, t) in by_segment.iter_mut().zip(segments) {
                            all.push(t);
                        }
                        by_part.push(t);
                    }
                    Err(e) => report.failures.push(format!("query {q}: robot time: {e}")),
                }
                let parcel = world.faces[face_of[plan.rank]].0;
                if let Some(contact) = true_scene_contact(&world, &truth, parcel, &plan) {
                    report.true_scene_contacts += 1;
                    report
                        .true_scene_contact_list
                        .push(format!("query {q}: {contact}"));
                }
                plans.push(plan);
            }
            Err(f) => report.failures.push(format!("query {q}: {:?}", f.reasons)),
        }
    }
    for (_, face, half) in &world.faces {
        let cands = random_candidates(face, *half, 3, &mut rng);
        let deadline = Instant::now() + Duration::from_secs_f64(budget_s);
        if planner.plan(&scan, &cands, deadline, &mut rng).is_ok() {
            report.pickable_faces += 1;
        }
    }
    report.time_to_first_solution_s = Stats::of(&first);
    report.planning_s = Stats::of(&total_t);
    report.length_before_shortcut_rad = Stats::of(&raw);
    report.length_after_shortcut_rad = Stats::of(&short);
    report.shortcut_reduction_percent = Stats::of(&red).mean;
    report.waypoints = Stats::of(&wps);
    report.candidates_tried = Stats::of(&tried);
    report.robot_time_s = Stats::of(&robot);
    report.robot_time_by_segment_s = SegmentTimes {
        approach: Stats::of(&by_segment[0]),
        transfer: Stats::of(&by_segment[1]),
        retreat: Stats::of(&by_segment[2]),
    };
    report.robot_time_by_part_s = PartTimes::of(&by_part);
    Ok((report, plans))
}

/// The names of a plan's seven parts, in [`PickPlan::waypoint_parts`] order (see
/// [`PartTimes`]).
pub const PART_NAMES: [&str; 7] = [
    "approach",
    "straight approach",
    "lift",
    "transfer",
    "place",
    "straight retreat",
    "retreat",
];

/// Replays `plan` against the true scene: the parcels as they lie (the grasped one `parcel`
/// index excepted), the arm and gripper on every edge, the true grasped parcel held at the cup
/// on the transfer (the cup may touch it on the final approach: that part is checked with the
/// grasped parcel removed and the tool shortened by the tip clearance). The first contact, or
/// `None`.
pub fn true_scene_contact(
    world: &BenchWorld,
    cell: &CellGeometry,
    parcel: usize,
    plan: &PickPlan,
) -> Option<String> {
    true_scene_contact_in(&world.planner, &world.scene, cell, parcel, plan)
}

/// [`true_scene_contact`] of `planner`'s `plan` in `scene` (its static cell `cell`), the
/// grasped parcel at index `parcel` of the scene's parcels.
pub fn true_scene_contact_in(
    planner: &PickPlanner,
    scene: &Scene,
    cell: &CellGeometry,
    parcel: usize,
    plan: &PickPlan,
) -> Option<String> {
    let robot = planner.robot();
    let grasped = &scene.parcels()[parcel];
    let mut all = CollisionWorld::new(cell.clone());
    all.set_scene(scene);
    let mut others = CollisionWorld::new(cell.clone());
    others.set_parcels(
        scene
            .parcels()
            .iter()
            .filter(|p| p.id != grasped.id)
            .map(|p| (p.id.0, p.pose, p.size)),
    );
    let grasp = kiste_scene::component::pose_from_msg(&plan.grasp.pose)?;
    let mut held = HeldParcel::from_poses(&grasp, &grasped.pose, grasped.size);
    held.inflate = -0.005;
    let wps = &plan.waypoints;
    let step = planner.params().rrt.check_step;
    let approach_end = wps
        .iter()
        .rposition(|w| w.segment == PickSegment::Approach as u32)?;
    let pre = (0..approach_end).rev().find(|&i| wps[i].stop == 1)?;
    for i in 0..wps.len() - 1 {
        let seg = wps[i + 1].segment;
        let (w, q) = if seg == PickSegment::Transfer as u32 {
            (&others, Query::holding(held))
        } else if seg == PickSegment::Approach as u32 && i >= pre {
            (
                &others,
                Query {
                    tool_tip_clearance: planner.params().tip_clearance,
                    ..Query::default()
                },
            )
        } else if seg == PickSegment::Approach as u32 {
            (&all, Query::default())
        } else {
            (&others, Query::default())
        };
        if let Ok(Some((t, c))) =
            robot.first_collision_on_segment(w, &wps[i].position, &wps[i + 1].position, step, &q)
        {
            let part = plan
                .waypoint_parts
                .get(i + 1)
                .and_then(|&k| PART_NAMES.get(k))
                .unwrap_or(&"?");
            let (a, b) = (&wps[i].position, &wps[i + 1].position);
            let q: Joints = std::array::from_fn(|j| a[j] + t * (b[j] - a[j]));
            let rise = robot.tcp(&q).translation.z - grasp.translation.z;
            return Some(format!(
                "{part} (edge {i} at {t:.2}, the TCP {rise:+.2} m above the grasp): {}",
                robot.describe(w, &c)
            ));
        }
    }
    None
}
