//! The reach map of a cell (`kiste bench reach`): where in the container the deployed pick
//! planner can pick a parcel at all.
//!
//! A cell's geometry — where the robot stands, how deep the container is, how long the
//! gripper is — decides which parcels can come out before any estimate does. The map asks
//! the planner, with the deployment's own configuration, for one pick of a lone parcel at
//! every spot of a grid over the container's floor, for parcel tops at several heights, and
//! prints what became of each: picked, or the first reason the planner gave. A cell that
//! cannot pick a lone parcel at the floor by a wall will leave such parcels in every full
//! container too.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use kiste_collision_model::{HierarchyParams, build_contents};
use kiste_interfaces::picking::CollisionBox;
use kiste_robot_model::Joints;
use kiste_scene::ContainerGeometry;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::Serialize;

use crate::bench::{PartTimes, Stats, grasp_on_face, radial_yaw, robot_time_by_part};
use crate::pick::{CandidateFailure, PickPlanner};

/// What the map covers.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachOptions {
    /// Grid spots along the container's x (front to back) and y.
    pub grid: [usize; 2],
    /// Heights of the parcel tops above the container's inner floor, m.
    pub heights: Vec<f64>,
    /// The parcel's footprint (x, y), m: the lone parcel stands this far from the walls at
    /// the grid's outer spots (plus `wall_gap`).
    pub footprint: [f64; 2],
    /// Gap between the outermost parcels and the inner walls, m.
    pub wall_gap: f64,
    /// Tilts of the parcel, rad: 0 lies flat; any other tilt maps the parcel tilted by it
    /// about a horizontal axis four times, its top face rising towards the container's
    /// back, front, left and right wall in turn (its lowest edge on the floor).
    pub tilts: Vec<f64>,
    /// Plan as for an operator's grasp ([`PickPlanner::plan_given`]: no lift guard, the cup
    /// also tilted by `operator_tilt`), as faces steeper than the strategy's
    /// `max_approach_angle` are only ever tried.
    pub operator: bool,
    /// The collision model's box hierarchy the lone parcel's snapshot is built with (from a
    /// simulated top-down scan of it).
    pub hierarchy: HierarchyParams,
    /// Planning budget per spot, s.
    pub budget_s: f64,
    /// Seed of the planner's sampling.
    pub seed: u64,
}

impl Default for ReachOptions {
    fn default() -> Self {
        ReachOptions {
            grid: [6, 7],
            heights: vec![0.15, 0.45, 0.8],
            footprint: [0.3, 0.25],
            wall_gap: 0.02,
            tilts: vec![0.0],
            operator: false,
            hierarchy: HierarchyParams::default(),
            budget_s: 2.0,
            seed: 1,
        }
    }
}

/// One height of the map.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReachLayer {
    /// Top of the parcels above the inner floor (flat; a tilted parcel's thickness), m.
    pub top_above_floor: f64,
    /// The parcel's tilt, rad.
    pub tilt: f64,
    /// The wall its tilted top face rises towards (`back`, `front`, `left`, `right`), or
    /// empty for a flat parcel.
    pub rising_towards: String,
    /// Spots picked.
    pub picked: usize,
    /// Spots tried.
    pub total: usize,
    /// One row per x position, front (towards the robot) first; one character per y
    /// position, +y first: `#` picked, else the failure's code (see the report's legend).
    pub map: Vec<String>,
}

/// What `kiste bench reach` prints (JSON).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReachReport {
    /// Spots picked over all layers.
    pub picked: usize,
    /// Spots tried over all layers.
    pub total: usize,
    /// The layers, lowest first.
    pub layers: Vec<ReachLayer>,
    /// Failures by reason.
    pub failures: BTreeMap<String, usize>,
    /// What the map's characters mean.
    pub legend: BTreeMap<char, String>,
    /// Robot time of the picks that were planned (as the sequencer runs them), s.
    pub robot_time_s: Stats,
    /// The same by part of the pick: where its time goes, s.
    pub robot_time_by_part_s: PartTimes,
    /// Planning time of the picks that were planned, s.
    pub planning_s: Stats,
}

/// The map character and the reason's name of a candidate failure.
fn code(f: &CandidateFailure) -> (char, String) {
    match f {
        CandidateFailure::BadPose => ('b', "bad pose".into()),
        CandidateFailure::NoApproach => ('a', "no approach".into()),
        CandidateFailure::NoLift => ('l', "no lift".into()),
        CandidateFailure::NoPlace => ('p', "no place pose".into()),
        CandidateFailure::NoPath(seg, _) => ('r', format!("no path ({})", seg.as_str())),
        CandidateFailure::TooManyWaypoints(_) => ('w', "too many waypoints".into()),
        CandidateFailure::UnsafeStop(seg) => ('s', format!("unsafe stop ({})", seg.as_str())),
        CandidateFailure::Timeout => ('t', "timeout".into()),
    }
}

/// Where a vertical line at (`x`, `y`) leaves the box of half extents `half` at `pose`
/// upwards (the top a scan from above sees there), or `None` when it misses the box.
fn top_of_box(pose: &Isometry3<f64>, half: &Vector3<f64>, x: f64, y: f64) -> Option<f64> {
    // The line p(z) = (x, y, z) in the box frame: a + z d.
    let a = pose.inverse_transform_point(&Point3::new(x, y, 0.0)).coords;
    let d = pose.inverse_transform_vector(&Vector3::z());
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if a[i].abs() > half[i] {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((-half[i] - a[i]) / d[i], (half[i] - a[i]) / d[i]);
        lo = lo.max(t0.min(t1));
        hi = hi.min(t0.max(t1));
    }
    (lo <= hi).then_some(hi)
}

/// A parcel of edge lengths `size` turned by `rotation`, standing at (`x`, `y`) of
/// `container`'s frame with its lowest corner on the container's floor: its pose in the
/// container frame.
///
/// ```
/// use kiste_planner::reach::on_the_floor;
/// use nalgebra::{UnitQuaternion, Vector3};
///
/// let desc = kiste_scene::CellDescription::load(std::path::Path::new(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/../../configs/cells/reference-cell.ron"
/// )))?;
/// let container = kiste_scene::ContainerGeometry::from_config(&desc.container)?;
/// let flat = on_the_floor(&container, 0.1, 0.2, &Vector3::new(0.3, 0.25, 0.2), UnitQuaternion::identity());
/// // The floor is the 2 cm thick bottom: the centre 10 cm above it.
/// assert!((flat.translation.vector - Vector3::new(0.1, 0.2, 0.12)).norm() < 1e-12);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn on_the_floor(
    container: &ContainerGeometry,
    x: f64,
    y: f64,
    size: &Vector3<f64>,
    rotation: UnitQuaternion<f64>,
) -> Isometry3<f64> {
    let r = rotation.to_rotation_matrix();
    let drop = (0..3).map(|i| r[(2, i)].abs() * size[i] / 2.0).sum::<f64>();
    Isometry3::from_parts(
        Translation3::new(x, y, container.inner_min().z + drop),
        rotation,
    )
}

/// The snapshot boxes of one parcel alone in `container` (at its pose there), as the
/// collision model builds them with `hierarchy` from a top-down scan of it on a 1 cm grid:
/// the parcel of edge lengths `size` at `parcel`, in the container frame. `points` is
/// scratch space.
///
/// ```
/// use kiste_collision_model::HierarchyParams;
/// use kiste_planner::reach::scan_lone_parcel;
/// use nalgebra::{Isometry3, Vector3};
///
/// let desc = kiste_scene::CellDescription::load(std::path::Path::new(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/../../configs/cells/reference-cell.ron"
/// )))?;
/// let container = kiste_scene::ContainerGeometry::from_config(&desc.container)?;
/// // A 30 x 25 x 20 cm parcel on the container's floor (2 cm thick), in its middle.
/// let parcel = Isometry3::translation(0.0, 0.0, 0.12);
/// let size = Vector3::new(0.3, 0.25, 0.2);
/// let boxes =
///     scan_lone_parcel(&container, &parcel, &size, &HierarchyParams::default(), &mut Vec::new());
/// let top = boxes.iter().map(|b| b.max[2]).fold(f64::MIN, f64::max);
/// assert!((top - 0.22).abs() < 0.02, "{top}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn scan_lone_parcel(
    container: &ContainerGeometry,
    parcel: &Isometry3<f64>,
    size: &Vector3<f64>,
    hierarchy: &HierarchyParams,
    points: &mut Vec<Point3<f64>>,
) -> Vec<CollisionBox> {
    let half = size / 2.0;
    let (x, y) = (parcel.translation.x, parcel.translation.y);
    points.clear();
    let n = (half.norm() / 0.01).ceil() as i32;
    for i in -n..=n {
        for j in -n..=n {
            let (px, py) = (x + i as f64 * 0.01, y + j as f64 * 0.01);
            if let Some(z) = top_of_box(parcel, &half, px, py) {
                points.push(container.pose * Point3::new(px, py, z));
            }
        }
    }
    build_contents(points, container, hierarchy).0
}

/// Maps where `planner` can pick a lone parcel, from `start` (the scan pose), with the
/// container at its nominal pose. Each spot's snapshot is built by the collision model
/// (`options.hierarchy`) from a top-down scan of the parcel on a 1 cm grid; the planner's
/// snapshot is left empty afterwards.
///
/// ```
/// use kiste_collision_model::ToolGeometry;
/// use kiste_planner::pick::{PickParams, PickPlanner};
/// use kiste_planner::reach::{ReachOptions, reach_map};
///
/// let desc = kiste_scene::CellDescription::load(std::path::Path::new(concat!(
///     env!("CARGO_MANIFEST_DIR"),
///     "/../../configs/cells/reference-cell.ron"
/// )))?;
/// let mut planner =
///     PickPlanner::for_cell(&desc, ToolGeometry::suction_cup_60(), PickParams::default())?;
/// let start = planner.params().scan_pose;
/// let options = ReachOptions { grid: [1, 1], heights: vec![0.8], ..ReachOptions::default() };
/// let report = reach_map(&mut planner, &start, &options);
/// assert_eq!(report.total, 1);
/// assert_eq!(report.layers[0].map.len(), 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn reach_map(planner: &mut PickPlanner, start: &Joints, options: &ReachOptions) -> ReachReport {
    let container = *planner.world().cell().container();
    let mut scanned = container;
    scanned.pose = *planner.world().container_pose();
    let pose = scanned.pose;
    let inner_min = container.inner_min();
    let size = container.inner_size;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut report = ReachReport {
        legend: BTreeMap::from([('#', "picked".to_string())]),
        ..ReachReport::default()
    };
    let (mut robot, mut planning) = (Vec::new(), Vec::new());
    let mut by_part: Vec<[f64; 7]> = Vec::new();
    // Spot centres along one axis: `n` evenly spaced between the walls, the outermost
    // footprint `wall_gap` from them.
    let spots = |n: usize, lo: f64, len: f64, foot: f64| -> Vec<f64> {
        let (a, b) = (
            lo + options.wall_gap + foot / 2.0,
            lo + len - options.wall_gap - foot / 2.0,
        );
        if n <= 1 || b <= a {
            return vec![(a + b) / 2.0];
        }
        (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect()
    };
    let xs = spots(options.grid[0], inner_min.x, size.x, options.footprint[0]);
    let mut ys = spots(options.grid[1], inner_min.y, size.y, options.footprint[1]);
    ys.reverse();
    // (tilt, the wall the top rises towards, the rotation in the container frame).
    let mut poses: Vec<(f64, &str, UnitQuaternion<f64>)> = Vec::new();
    for &t in &options.tilts {
        if t == 0.0 {
            poses.push((0.0, "", UnitQuaternion::identity()));
            continue;
        }
        // Rising towards +x: turned about -y; towards +y: about +x.
        for (name, axis) in [
            ("back", -Vector3::y_axis()),
            ("front", Vector3::y_axis()),
            ("left", Vector3::x_axis()),
            ("right", -Vector3::x_axis()),
        ] {
            poses.push((t, name, UnitQuaternion::from_axis_angle(&axis, t)));
        }
    }
    let base = planner.robot().base().translation.vector;
    let mut points = Vec::new();
    for &h in &options.heights {
        for &(tilt, towards, rotation) in &poses {
            let mut layer = ReachLayer {
                top_above_floor: h,
                tilt,
                rising_towards: towards.to_string(),
                ..ReachLayer::default()
            };
            let half = Vector3::new(options.footprint[0], options.footprint[1], h) / 2.0;
            for &x in &xs {
                let mut row = String::new();
                for &y in &ys {
                    let local = on_the_floor(&container, x, y, &(2.0 * half), rotation);
                    let boxes = scan_lone_parcel(
                        &scanned,
                        &local,
                        &(2.0 * half),
                        &options.hierarchy,
                        &mut points,
                    );
                    planner.set_snapshot_boxes(&boxes);
                    // The grasp at the top face's centre, the cup's x radially out from the
                    // robot's base (how the wrist meets a surface in front of it).
                    let face = pose * local * Translation3::new(0.0, 0.0, half.z);
                    let centre = Point3::from(face.translation.vector);
                    let candidate =
                        grasp_on_face(&face, 0.0, 0.0, radial_yaw(&face, &centre, &base), 0);
                    let deadline = Instant::now() + Duration::from_secs_f64(options.budget_s);
                    layer.total += 1;
                    let planned = if options.operator {
                        planner.plan_given(start, &candidate, deadline, &mut rng)
                    } else {
                        planner.plan(start, &[candidate], deadline, &mut rng)
                    };
                    match planned {
                        Ok(plan) => {
                            layer.picked += 1;
                            row.push('#');
                            planning.push(plan.planning_s);
                            if let Ok(t) = robot_time_by_part(planner, &plan) {
                                robot.push(t.iter().sum());
                                by_part.push(t);
                            }
                        }
                        Err(failure) => {
                            let (c, name) = failure
                                .reasons
                                .first()
                                .map(|(_, f)| code(f))
                                .unwrap_or(('t', "timeout".into()));
                            row.push(c);
                            *report.failures.entry(name.clone()).or_default() += 1;
                            report
                                .legend
                                .insert(c, name.split(" (").next().unwrap_or(&name).to_string());
                        }
                    }
                }
                layer.map.push(row);
            }
            report.picked += layer.picked;
            report.total += layer.total;
            report.layers.push(layer);
        }
    }
    planner.set_snapshot_boxes(&[]);
    report.robot_time_s = Stats::of(&robot);
    report.robot_time_by_part_s = PartTimes::of(&by_part);
    report.planning_s = Stats::of(&planning);
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertical_line_leaves_a_tilted_box_at_its_top() {
        let half = Vector3::new(0.2, 0.1, 0.05);
        let flat = Isometry3::translation(1.0, 0.0, 0.5);
        assert!((top_of_box(&flat, &half, 1.1, 0.05).unwrap() - 0.55).abs() < 1e-12);
        assert_eq!(top_of_box(&flat, &half, 1.3, 0.0), None);
        // Tilted 45° about y (its top facing +x): at the centre half.z·√2 up, rising to -x.
        let tilted = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_4),
        );
        let top = top_of_box(&tilted, &half, 0.0, 0.0).unwrap();
        assert!((top - 0.05 * 2f64.sqrt()).abs() < 1e-12, "{top}");
        assert!(top_of_box(&tilted, &half, -0.05, 0.0).unwrap() > top);
    }
}
