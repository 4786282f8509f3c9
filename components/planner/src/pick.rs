//! Pick planning (3.4.2): for a ranked list of grasp candidates, the first one for which a
//! complete pick exists — approach along the grasp normal, lift, transfer to the drop-off,
//! place, and return to the scan pose — checked against the newest collision snapshot.
//!
//! Per candidate, in order:
//! 1. the grasp pose and a pre-grasp pose `approach_distance` back along its −z; IK solutions
//!    at the pre-grasp, nearest to the start first, each continued along the straight
//!    Cartesian approach (IK-interpolated, the branch must stay continuous) to the grasp;
//! 2. RRT-Connect from the start to the pre-grasp configuration (empty gripper, padded);
//! 3. the held parcel estimated from the snapshot boxes under the cup (flat top region around
//!    the grasp point), a straight lift by `lift_height` with it;
//! 4. RRT-Connect to a configuration above the drop-off (holding the parcel), straight down
//!    to the place pose (parcel bottom `place_clearance` above the table);
//! 5. straight up by `approach_distance`, RRT-Connect back to the scan pose (empty gripper).
//!
//! A candidate failing anywhere gives way to the next; the request's deadline bounds it all.

use std::time::Instant;

use kiste_collision_model::{
    Aabb, CollisionError, CollisionWorld, HeldParcel, Query, RobotCollider,
};
use kiste_interfaces::picking::{
    CollisionBox, GraspCandidate, GraspKind, PickSegment, PlanWaypoint, approach_distances,
};
use kiste_robot_model::{Joints, RobotModel};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use crate::execution::ExecutionModel;
use crate::path::{path_length, shortcut};
use crate::rrt::{RrtError, RrtParams, rrt_connect};
use crate::space::{Bounds, StateValidity, max_abs_diff};

/// Parameters of pick planning (the component's config maps onto this).
#[derive(Debug, Clone, PartialEq)]
pub struct PickParams {
    /// Pre-grasp distance back along the grasp's −z, and the straight retreat after placing
    /// (m).
    pub approach_distance: f64,
    /// Longest pre-grasp distance tried when the shorter ones are blocked
    /// ([`approach_distances`]; at most `approach_distance` = only that one), m.
    pub max_approach_distance: f64,
    /// Straight lift after gripping: the TCP ends this far above the grasp (m).
    pub lift_height: f64,
    /// If set, the straight lift goes on (where reachable and free) until a parcel reaching
    /// `parcel_height` below the grasp (less where the container floor is nearer: nothing
    /// lies below it) clears the container's rim by this much (m): the
    /// transfer then starts above the walls, which a held parcel larger than its estimate
    /// would otherwise meet when it swings sideways inside the container.
    pub rim_clearance: Option<f64>,
    /// The lift's first part: this far back out along the cup's axis, then straight up (m;
    /// 0 = straight up only). A tilted parcel slides out along its own side faces.
    pub lift_out: f64,
    /// Height of the transfer's RRT goal above the place pose (m).
    pub above_drop: f64,
    /// Gap between the held parcel's lowest point and the drop-off table at the place pose
    /// (m).
    pub place_clearance: f64,
    /// Cartesian interpolation step of the straight motions (m).
    pub cartesian_step: f64,
    /// Spacing of the waypoints a straight motion is first tried blended with (m; at most
    /// every `cartesian_step`): dense waypoints make the generator crawl.
    pub blend_spacing: f64,
    /// How far the TCP may leave a straight motion's line (the polyline through its
    /// `cartesian_step` waypoints) where it runs blended through fewer of them, or straight
    /// in joint space between them (m). The sparser a run, the faster and the less straight:
    /// a run is tried as sparse as `blend_spacing` allows first, and denser where it leaves
    /// the line by more.
    pub straight_tolerance: f64,
    /// Largest single-joint change between two Cartesian steps (rad): more means the IK
    /// branch flipped or a singularity is near, and the straight motion is refused.
    pub max_joint_jump: f64,
    /// The cup may be pressed this far into the grasped surface during the final approach
    /// (the tool is shortened by it there), m.
    pub tip_clearance: f64,
    /// An operator's grasp (no strategy fitted it to the robot) is also tried with the cup's
    /// axis tilted by this much towards each turn's x axis when the approach along the face
    /// normal is blocked (rad; 0: not). A suction cup seals some degrees off the normal, and
    /// the tilt moves the wrist away from a wall.
    pub operator_tilt: f64,
    /// Safety distance of every link and the gripper on the free-space (RRT) motions, m.
    pub padding: f64,
    /// Held parcel size when the snapshot shows nothing under the grasp (m).
    pub default_parcel_size: [f64; 3],
    /// Largest footprint (x, y in the container frame) a held parcel is estimated with (m).
    pub max_parcel_footprint: [f64; 2],
    /// Smallest footprint of the held parcel around the grasp point (m).
    pub min_parcel_footprint: [f64; 2],
    /// Height of the held parcel estimate (capped by the grasp's height above the container
    /// floor), m.
    pub parcel_height: f64,
    /// Depth below the grasped face of the held parcel checked on the straight lift (capped
    /// by its height), m. Beside the parcel and below its top, a top-down scan cannot tell
    /// the parcel's own side faces from a lower neighbour: both are snapshot columns with
    /// lower tops reaching into its footprint. What lies on or leans into the parcel's top
    /// part is checked.
    pub lift_depth: f64,
    /// A snapshot box above the grasped face's plane (by more than `surface_tolerance`, and
    /// by at least `resting_height` if set) within this distance of its flat top refuses the
    /// lift (m; 0 = no such check): it may rest on the parcel's hidden edge.
    pub lift_guard: f64,
    /// How high above the grasped face's plane a neighbour must reach (within `lift_guard` of
    /// the face) to possibly rest on the parcel (m; `None`: any height above the tolerance).
    /// A parcel lying on the hidden edge stands its own thickness above the face, and one
    /// leaning on the edge reaches that height within its thickness of it (the wedge of its
    /// tilted end is at most that wide); a lower neighbour within that reach stands beside
    /// the parcel and is pushed aside by the lift. So with `lift_guard` about the thinnest
    /// parcel's thickness and `resting_height` a little less than it, only a neighbour that
    /// can lie on the parcel refuses the lift.
    pub resting_height: Option<f64>,
    /// The flat top's footprint is shrunk by this much on every side for the lift's check
    /// (m): a loose neighbour reaching that far over the parcel's edge, where a top-down scan
    /// cannot tell it from the parcel's own side, is pushed aside as the parcel rises (the
    /// simulated scene does that with physics; the simulated robot counts it as a collision
    /// only if the neighbour cannot give way).
    pub push_margin: f64,
    /// Flat-top tolerance when growing the parcel footprint over snapshot boxes (m).
    pub surface_tolerance: f64,
    /// How much the snapshot's boxes are grown sideways and upwards (the collision model's
    /// `HierarchyParams::margin`), m. [`PickPlanner::set_snapshot`] sets it from the
    /// snapshot's header.
    pub snapshot_margin: f64,
    /// Points this close to the container's inner walls are left out of the snapshot (the
    /// collision model's `HierarchyParams::wall_clearance`), m: a flat top seen that close to
    /// a wall may be the parcel's up to the wall, so such a parcel is first moved away from the
    /// wall and then lifted as reaching this much further. [`PickPlanner::set_snapshot`] sets
    /// it from the snapshot's header.
    pub wall_clearance: f64,
    /// Where a pick ends (the scan pose), rad, unless `sensor_view` lets it end earlier.
    pub scan_pose: Joints,
    /// The volume the fixed sensors look through at the container (world frame): a pick
    /// whose place pose and straight retreat from it keep every link and the gripper (grown
    /// by `padding`) out of it ends at the top of that retreat, and says so
    /// ([`PickPlan::ends_out_of_view`]): the next scan is taken from the release on, and the
    /// next approach starts there, instead of a way back to the scan pose first. `None`:
    /// every pick ends at the scan pose (a camera on the flange must be taken there).
    pub sensor_view: Option<Aabb>,
    /// RRT-Connect parameters of each free-space segment.
    pub rrt: RrtParams,
    /// Random shortcut attempts per free-space segment.
    pub shortcut_attempts: usize,
    /// IK solutions tried per pose (nearest first).
    pub ik_attempts: usize,
    /// Most waypoints of a whole pick.
    pub max_waypoints: usize,
    /// The motion generator the plan's runs are checked against: a run between two stops
    /// is blended only if the generator's blended trajectory through it is free
    /// ([`crate::execution`]).
    pub execution: ExecutionModel,
}

impl Default for PickParams {
    fn default() -> Self {
        PickParams {
            approach_distance: 0.15,
            max_approach_distance: 0.0,
            lift_height: 0.5,
            rim_clearance: Some(0.05),
            lift_out: 0.0,
            lift_guard: 0.0,
            resting_height: None,
            push_margin: 0.0,
            above_drop: 0.3,
            place_clearance: 0.03,
            cartesian_step: 0.03,
            blend_spacing: 0.3,
            straight_tolerance: 0.02,
            max_joint_jump: 0.2,
            tip_clearance: 0.01,
            operator_tilt: 0.0,
            padding: 0.01,
            default_parcel_size: [0.3, 0.25, 0.2],
            max_parcel_footprint: [0.45, 0.45],
            min_parcel_footprint: [0.3, 0.3],
            parcel_height: 0.4,
            lift_depth: 0.4,
            surface_tolerance: 0.03,
            snapshot_margin: 0.01,
            wall_clearance: 0.01,
            scan_pose: [0.0, -1.3, 1.6, 0.0, 1.3, 0.0],
            sensor_view: None,
            rrt: RrtParams {
                max_iterations: 4000,
                ..RrtParams::default()
            },
            shortcut_attempts: 150,
            ik_attempts: 4,
            max_waypoints: 256,
            execution: ExecutionModel::default(),
        }
    }
}

/// Why one candidate got no pick plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CandidateFailure {
    /// The grasp pose is not a finite rigid transform.
    BadPose,
    /// No IK solution at the grasp or pre-grasp whose straight approach is free.
    NoApproach,
    /// The straight lift with the parcel is blocked or leaves the IK branch.
    NoLift,
    /// No free place pose over the drop-off.
    NoPlace,
    /// A free-space segment found no path (which one, and why).
    NoPath(PickSegment, RrtError),
    /// More waypoints than `max_waypoints`.
    TooManyWaypoints(usize),
    /// A run of this segment that stops at each waypoint would, if the set-point stream
    /// were lost on the way, brake the robot past a waypoint into an obstacle
    /// ([`ExecutionModel::stops_free`]).
    UnsafeStop(PickSegment),
    /// The request's deadline passed.
    Timeout,
}

/// The world one check of a plan part runs in.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckWorld {
    /// The static cell and every snapshot box.
    Snapshot,
    /// The static cell and the snapshot without these boxes (indices into the snapshot the
    /// plan was made with).
    Without(Vec<usize>),
    /// The static cell alone.
    Static,
}

/// How one part of a plan (a free-space path, a straight motion) was checked: free only
/// where every `(world, query)` pair is. Kept with the plan so a way back onto the part
/// ([`PickPlanner::reconnect`]) is checked as the part itself was.
#[derive(Debug, Clone, PartialEq)]
pub struct PartCheck(pub Vec<(CheckWorld, Query)>);

/// What a way back onto a lost path is checked with ([`PickPlanner::reconnect`]).
#[derive(Debug, Clone, Copy)]
pub enum Rejoin<'a> {
    /// The plan the robot was following: the goal is one of its waypoints, and the way is
    /// checked as the goal's part of the plan was.
    Plan(&'a PickPlan),
    /// A plan made again for the same grasp against the same snapshot, the original lost (the
    /// planner restarted): its free-space paths differ from the one the robot followed, so
    /// the way is checked with every check of the goal's segment.
    Remade(&'a PickPlan),
    /// No plan (a motion the sequencer made itself): the empty gripper with the padding
    /// against the whole snapshot.
    Nothing,
}

/// Why no way back onto a path was found ([`PickPlanner::reconnect`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReconnectFailure {
    /// The goal is not a waypoint of the plan in that segment.
    UnknownGoal,
    /// Where the robot stopped is not free even without the padding.
    StartInCollision,
    /// The goal is not free under its part's checks.
    GoalInCollision,
    /// No path within the budget.
    NoPath,
}

/// A planned pick.
#[derive(Debug, Clone, PartialEq)]
pub struct PickPlan {
    /// Waypoints of the three segments in order; each segment starts at the previous one's
    /// last configuration (repeated), so it can be sent to the motion generator on its own.
    pub waypoints: Vec<PlanWaypoint>,
    /// The candidate planned for, its pose as planned: possibly turned about the approach
    /// axis (a round cup is symmetric), which is the pose the robot will take.
    pub grasp: GraspCandidate,
    /// Its index in the list given to [`PickPlanner::plan`].
    pub rank: usize,
    /// Candidates tried, this one included.
    pub tried: usize,
    /// Time from the call until every segment had a (raw) path, s.
    pub first_solution_s: f64,
    /// Whole planning time including shortcutting, s.
    pub planning_s: f64,
    /// Joint-space length before shortcutting, rad.
    pub raw_length: f64,
    /// Joint-space length after shortcutting, rad.
    pub length: f64,
    /// The held parcel the transfer was checked with.
    pub held: HeldParcel,
    /// Snapshot boxes taken for the grasped parcel's: the final approach and the lift were
    /// checked in the world without them ([`PickPlanner::world_without`]).
    pub grasped_boxes: Vec<usize>,
    /// Snapshot boxes the lift was checked without: the grasped parcel's own and the lower
    /// boxes beside it ([`HeldEstimate::below`]).
    pub lift_cleared_boxes: Vec<usize>,
    /// The check of the straight lift (parcel at its flat-top size).
    pub lift_query: Query,
    /// The check of the transfer after the lift and of the place (without the padding the
    /// free-space part had on top).
    pub transfer_query: Query,
    /// `true` if the transfer was checked without the grasped boxes too (the lifted parcel
    /// was not clear of them).
    pub transfer_cleared: bool,
    /// The speed scale the blended runs were checked at: the plan must run at it.
    pub speed_scale: f64,
    /// Runs of the plan blended (their blended trajectory was free; a part that cannot be
    /// blended whole is split into runs from stops), and all runs.
    pub blended_runs: (usize, usize),
    /// The checks of each part of the plan.
    pub part_checks: Vec<PartCheck>,
    /// For each waypoint, the index of its part in `part_checks`.
    pub waypoint_parts: Vec<usize>,
    /// `true`: from the place pose on, the robot is out of `sensor_view`, and the plan ends
    /// at the top of the straight retreat from it (no way back to the scan pose): the next
    /// scan may be taken from the release on.
    pub ends_out_of_view: bool,
}

/// No pick for any candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct PickFailure {
    /// Candidates tried.
    pub tried: usize,
    /// Why each tried candidate failed, by rank.
    pub reasons: Vec<(usize, CandidateFailure)>,
    /// Time spent, s.
    pub planning_s: f64,
}

/// The grasped parcel as the planner assumes it, from the snapshot boxes under the cup.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldEstimate {
    /// For the straight lift out of the pile: the flat top found under the cup (less the
    /// sides of its rectangle that reach over a taller neighbour's column), 5 mm tolerance
    /// for the contacts of a settled pile.
    pub lift: HeldParcel,
    /// For the straight lift against the static cell (a wall is not pushed aside), and for
    /// the transfer where the carried size is not clear of the walls once lifted: the flat
    /// top grown by how far a box under a face of that tilt can reach beyond it, at most the
    /// carried size.
    pub lift_static: HeldParcel,
    /// How far the parcel may reach towards the walls: the flat top grown by how far a box
    /// under a face of that tilt can reach beyond it (not capped by the carried size). A
    /// parcel leaning against a wall has its top's edge a hand's breadth from the wall and
    /// its body on it: this decides whether the lift first moves it off the wall.
    pub wall_reach: HeldParcel,
    /// For the transfer and the place: at least `min_parcel_footprint` around the grasp
    /// point.
    pub carry: HeldParcel,
    /// Indices of the snapshot boxes of the grasped parcel's flat top (its column): no
    /// obstacle for the gripper on the final approach and for the parcel on the lift; every
    /// other box is.
    pub own: Vec<usize>,
    /// Indices of the snapshot boxes within the largest footprint around the grasp point, or
    /// under the lift's flat top, whose tops lie below the grasped face's plane (by more than
    /// `surface_tolerance`): lower neighbours and the parcel's own sides. Lifted straight up, the parcel moves
    /// away from them, so the lift is checked without them too. Where no box holds the
    /// grasped face (`own` empty), also the boxes around the grasp point no higher than the
    /// face: the part of it the scan did see.
    pub below: Vec<usize>,
    /// Indices of the snapshot boxes within `lift_guard` of a box of the flat top and above
    /// the grasped face's plane by more than `surface_tolerance` (and at least
    /// `resting_height`), or on the plane beyond the largest footprint around the grasp:
    /// with any, the lift is refused (a taller neighbour may rest on the parcel's hidden
    /// edge, take it first; or the parcel reaches further than its estimate).
    pub above: Vec<usize>,
    /// How far the parcel must rise straight up from the grasp (m) before its carried size
    /// clears every snapshot box its footprint overlaps, its own column's too (the padding
    /// above their tops): lifted less, the transfer starts in a box.
    pub clear_rise: f64,
}

/// Who chose a grasp, and so what the planner may assume about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GraspSource {
    /// The strategy, from the scan: the lift guard applies, and the strategy already tried
    /// the pose tilted (its `approach_tilt`).
    Ranked,
    /// An operator, who has seen that nothing rests on the parcel: no lift guard; the cup's
    /// axis is also tried tilted by `operator_tilt` (nobody fitted the pose to the robot).
    Operator,
}

/// A configuration check against one world with one query: the bridge between the collision
/// model and the generic planner core.
pub struct Checker<'a> {
    /// The robot with its gripper.
    pub robot: &'a RobotCollider,
    /// Static cell plus snapshot contents.
    pub world: &'a CollisionWorld,
    /// What the check includes (held parcel, padding, shortened tool).
    pub query: Query,
}

impl StateValidity for Checker<'_> {
    fn is_free(&self, q: &Joints) -> bool {
        self.robot.is_free(self.world, q, &self.query)
    }
}

/// A rectangle in the container's x-y plane, turned by `angle` about z.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rectangle {
    centre: [f64; 2],
    angle: f64,
    half: [f64; 2],
}

impl Rectangle {
    fn aligned(lo: [f64; 2], hi: [f64; 2]) -> Self {
        Rectangle {
            centre: [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0],
            angle: 0.0,
            half: [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0],
        }
    }

    /// The smallest-area rectangle around `points` over turns in half-degree steps (a
    /// quarter turn covers every orientation of a rectangle) that lies within the
    /// axis-aligned `bounds` (`lo`, `hi`). The points lie within the bounds, so the
    /// unturned rectangle always does; a turned one around an irregular set can reach
    /// beyond them (a parcel's flat top in a corner, turned 12°, reached 4 cm into the
    /// container's wall, and its lift started in the wall).
    fn smallest_around(points: &[[f64; 2]], bounds: ([f64; 2], [f64; 2])) -> Self {
        const STEPS: usize = 180;
        let mut best: Option<(f64, Rectangle)> = None;
        for i in 0..STEPS {
            let angle = std::f64::consts::FRAC_PI_2 * i as f64 / STEPS as f64;
            let (sin, cos) = angle.sin_cos();
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in points {
                let u = [cos * p[0] + sin * p[1], -sin * p[0] + cos * p[1]];
                for k in 0..2 {
                    lo[k] = lo[k].min(u[k]);
                    hi[k] = hi[k].max(u[k]);
                }
            }
            let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
            if best.is_none_or(|(a, _)| area < a - 1e-12) {
                let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
                let r = Rectangle {
                    centre: [cos * c[0] - sin * c[1], sin * c[0] + cos * c[1]],
                    angle,
                    half: [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0],
                };
                let reach = [
                    r.half[0] * cos + r.half[1] * sin,
                    r.half[0] * sin + r.half[1] * cos,
                ];
                let within = (0..2).all(|k| {
                    r.centre[k] - reach[k] >= bounds.0[k] - 1e-9
                        && r.centre[k] + reach[k] <= bounds.1[k] + 1e-9
                });
                if within || i == 0 {
                    best = Some((area, r));
                }
            }
        }
        best.map(|(_, r)| r).unwrap_or(Rectangle {
            centre: [0.0; 2],
            angle: 0.0,
            half: [0.0; 2],
        })
    }

    /// `p` in the rectangle's own frame (its centre at the origin, its sides along the axes).
    fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let (sin, cos) = self.angle.sin_cos();
        let d = [p[0] - self.centre[0], p[1] - self.centre[1]];
        [cos * d[0] + sin * d[1], -sin * d[0] + cos * d[1]]
    }

    /// The extent of the axis-aligned box `lo`..`hi` along the rectangle's two sides, in the
    /// rectangle's frame.
    fn local_extent(&self, lo: [f64; 2], hi: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for c in [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [lo[0], hi[1]],
            [hi[0], hi[1]],
        ] {
            let u = self.local(c);
            for k in 0..2 {
                min[k] = min[k].min(u[k]);
                max[k] = max[k].max(u[k]);
            }
        }
        (min, max)
    }

    /// Whether the rectangle, shrunk by `shrink` on every side, overlaps the axis-aligned box
    /// `lo`..`hi` (separating axes: the box's two and the rectangle's two).
    fn overlaps(&self, shrink: f64, lo: [f64; 2], hi: [f64; 2]) -> bool {
        let half = [self.half[0] - shrink, self.half[1] - shrink];
        if half[0] <= 0.0 || half[1] <= 0.0 {
            return false;
        }
        let (min, max) = self.local_extent(lo, hi);
        // Touching (to rounding) is not overlapping: a cut leaves the side exactly there.
        const TOUCH: f64 = 1e-9;
        if (0..2).any(|k| min[k] >= half[k] - TOUCH || max[k] <= -half[k] + TOUCH) {
            return false;
        }
        let (sin, cos) = self.angle.sin_cos();
        let reach = [
            half[0] * cos.abs() + half[1] * sin.abs(),
            half[0] * sin.abs() + half[1] * cos.abs(),
        ];
        (0..2).all(|k| {
            lo[k] < self.centre[k] + reach[k] - TOUCH && hi[k] > self.centre[k] - reach[k] + TOUCH
        })
    }

    /// The largest rectangle left by moving one of its sides in until, shrunk by `shrink`,
    /// it no longer overlaps the box `lo`..`hi`, keeping the point `keep` clear of the box and at least `least` of each side. `None` if no side
    /// can be moved so.
    fn cut_away(
        &self,
        shrink: f64,
        lo: [f64; 2],
        hi: [f64; 2],
        keep: [f64; 2],
        least: f64,
    ) -> Option<Rectangle> {
        let (min, max) = self.local_extent(lo, hi);
        let k = self.local(keep);
        let (sin, cos) = self.angle.sin_cos();
        let mut best: Option<(f64, Rectangle)> = None;
        for axis in 0..2 {
            // (new low side, new high side) along `axis`: the high side moved down to the
            // box's near face, or the low side up to its far face.
            let (a, b) = (-self.half[axis], self.half[axis]);
            for (a, b, ok) in [
                (a, min[axis] + shrink, k[axis] <= min[axis]),
                (max[axis] - shrink, b, k[axis] >= max[axis]),
            ] {
                if !ok || b - a < least + 2.0 * shrink || b - a >= 2.0 * self.half[axis] {
                    continue;
                }
                let mut half = self.half;
                half[axis] = (b - a) / 2.0;
                let mut shift = [0.0; 2];
                shift[axis] = (a + b) / 2.0;
                let r = Rectangle {
                    centre: [
                        self.centre[0] + cos * shift[0] - sin * shift[1],
                        self.centre[1] + sin * shift[0] + cos * shift[1],
                    ],
                    angle: self.angle,
                    half,
                };
                let area = half[0] * half[1];
                if best.is_none_or(|(best, _)| area > best) {
                    best = Some((area, r));
                }
            }
        }
        best.map(|(_, r)| r)
    }
}

/// The first item `preferred` accepts, else the first item: evaluates the items lazily and
/// all of them only when none is preferred.
/// Grows a region of `boxes` from `stack` (its members, flagged in `member`) over every box
/// that touches a member within 2 mm (x and y) and is `accepted`; returns the boxes added, in
/// the order found, and flags them.
fn flood_fill(
    boxes: &[CollisionBox],
    member: &mut [bool],
    mut stack: Vec<usize>,
    accepted: impl Fn(&CollisionBox) -> bool,
) -> Vec<usize> {
    let mut added = Vec::new();
    while let Some(k) = stack.pop() {
        let a = boxes[k];
        for (j, b) in boxes.iter().enumerate() {
            let touch = b.min[0] <= a.max[0] + 2e-3
                && b.max[0] >= a.min[0] - 2e-3
                && b.min[1] <= a.max[1] + 2e-3
                && b.max[1] >= a.min[1] - 2e-3;
            if !member[j] && touch && accepted(b) {
                member[j] = true;
                added.push(j);
                stack.push(j);
            }
        }
    }
    added
}

fn first_preferred<T>(items: impl Iterator<Item = T>, preferred: impl Fn(&T) -> bool) -> Option<T> {
    let mut first = None;
    for item in items {
        if preferred(&item) {
            return Some(item);
        }
        first.get_or_insert(item);
    }
    first
}

/// Free only where every check is.
struct AllOf<'a>(Vec<Checker<'a>>);

impl StateValidity for AllOf<'_> {
    fn is_free(&self, q: &Joints) -> bool {
        self.0.iter().all(|c| c.is_free(q))
    }
    fn motion_free(&self, a: &Joints, b: &Joints, max_step: f64) -> bool {
        self.0.iter().all(|c| c.motion_free(a, b, max_step))
    }
}

/// A check with `held` at the cup in `world`, primitives grown by `padding`.
/// Free only where both are.
struct Both<'a, A: StateValidity, B: StateValidity>(&'a A, &'a B);

impl<A: StateValidity, B: StateValidity> StateValidity for Both<'_, A, B> {
    fn is_free(&self, q: &Joints) -> bool {
        self.0.is_free(q) && self.1.is_free(q)
    }
    fn motion_free(&self, a: &Joints, b: &Joints, max_step: f64) -> bool {
        self.0.motion_free(a, b, max_step) && self.1.motion_free(a, b, max_step)
    }
}

/// A straight motion's check: `inner`, and the TCP within `tolerance` of `line` (the TCP
/// positions of the motion's dense waypoints, from its start) and not below `lowest`: a run
/// through fewer of them may be blended or stopped at, where it stays as close to the line
/// as the dense one.
struct NearLine<'a> {
    inner: &'a dyn StateValidity,
    robot: &'a RobotCollider,
    line: Vec<Vector3<f64>>,
    tolerance: f64,
    /// The lowest the TCP may go (world z, m; `NEG_INFINITY`: no floor).
    lowest: f64,
}

/// How far a lift's TCP may sink below the grasp on its way up, m.
const LIFT_SINK: f64 = 0.001;

impl NearLine<'_> {
    fn on_line(&self, q: &Joints) -> bool {
        let p = self.robot.tcp(q).translation.vector;
        if p.z < self.lowest {
            return false;
        }
        let distance = |a: &Vector3<f64>, b: &Vector3<f64>| {
            let ab = b - a;
            let t = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (a + ab * t - p).norm()
        };
        match self.line.as_slice() {
            [] => true,
            [only] => distance(only, only) <= self.tolerance,
            line => line
                .windows(2)
                .any(|w| distance(&w[0], &w[1]) <= self.tolerance),
        }
    }
}

impl StateValidity for NearLine<'_> {
    fn is_free(&self, q: &Joints) -> bool {
        self.on_line(q) && self.inner.is_free(q)
    }
    fn motion_free(&self, a: &Joints, b: &Joints, max_step: f64) -> bool {
        let on_line = Checked(|q: &Joints| self.on_line(q));
        on_line.motion_free(a, b, max_step) && self.inner.motion_free(a, b, max_step)
    }
}

/// A validity from a closure (sampled motions).
struct Checked<F: Fn(&Joints) -> bool>(F);

impl<F: Fn(&Joints) -> bool> StateValidity for Checked<F> {
    fn is_free(&self, q: &Joints) -> bool {
        (self.0)(q)
    }
}

/// The lift of a parcel that may reach a wall: until the TCP has moved `distance` along
/// `away` (horizontal, world frame) from `start`, the parcel as seen (`near`); from there on,
/// as reaching the walls (`far`, grown by the wall clearance).
struct AwayFromWalls<'a> {
    robot: &'a RobotCollider,
    start: Vector3<f64>,
    away: Vector3<f64>,
    distance: f64,
    near: &'a Checker<'a>,
    far: Checker<'a>,
}

impl StateValidity for AwayFromWalls<'_> {
    fn is_free(&self, q: &Joints) -> bool {
        let moved = (self.robot.tcp(q).translation.vector - self.start).dot(&self.away);
        if moved >= self.distance - 1e-3 {
            self.far.is_free(q)
        } else {
            self.near.is_free(q)
        }
    }
}

/// How much further than the collision model's wall clearance a parcel's seen top may end
/// from a wall it is flush against, m: the top's edge falls on a leaf's edge, and the noise
/// thins the points near the clearance.
const SEEN_EDGE: f64 = 0.01;

/// How far inside the container's walls a parcel estimated without a snapshot box under the
/// grasp ends, m.
const INSIDE_MARGIN: f64 = 0.005;

/// How often a run that cannot be blended whole is split in two (at most 2^this pieces).
const MAX_SPLITS: usize = 3;

/// Every `every`-th waypoint of `run`, and its last.
fn thinned(run: &[Joints], every: usize) -> Vec<Joints> {
    run.iter()
        .enumerate()
        .filter(|(i, _)| (i + 1) % every == 0 || i + 1 == run.len())
        .map(|(_, q)| *q)
        .collect()
}

/// How often a stop-at-each line is halved at most where a stop on it would brake past its
/// end into an obstacle ([`safe_stops`]).
const STOP_SPLITS: usize = 3;

/// The stops `wps` from `from` with each line that is not safe to stop on (`stoppable`: a
/// stream lost on the way brakes the robot past its end into an obstacle) halved, and the
/// halves again, up to `splits` times: the robot comes to each stop slower, and brakes
/// shorter. `None` if a line is still unsafe then. (A stop in the middle of a line the robot
/// runs anyway brakes it along the line, which is free.)
fn safe_stops(
    from: &Joints,
    wps: &[Joints],
    splits: usize,
    stoppable: &dyn Fn(&Joints, &[Joints]) -> bool,
) -> Option<Vec<Joints>> {
    fn line(
        a: &Joints,
        b: &Joints,
        splits: usize,
        stoppable: &dyn Fn(&Joints, &[Joints]) -> bool,
        out: &mut Vec<Joints>,
    ) -> bool {
        if stoppable(a, std::slice::from_ref(b)) {
            out.push(*b);
            return true;
        }
        if splits == 0 {
            return false;
        }
        let mid: Joints = std::array::from_fn(|i| 0.5 * (a[i] + b[i]));
        line(a, &mid, splits - 1, stoppable, out) && line(&mid, b, splits - 1, stoppable, out)
    }
    let mut out = Vec::with_capacity(wps.len());
    let mut at = *from;
    for b in wps {
        if !line(&at, b, splits, stoppable, &mut out) {
            return None;
        }
        at = *b;
    }
    Some(out)
}

/// How the generator runs `run` from a stop at `from`: pieces of waypoints, each blended
/// (`true`, ending in a stop) or stopping at each waypoint (`false`). The run is tried
/// blended through every `every`-th of its waypoints, then every half as many (slower: a
/// run refused because a stop on the way would brake into a neighbour is often free a
/// little slower), then through all; if `free` refuses each, it is split at its middle
/// waypoint into two runs from a stop there, at most `splits` times over, before it stops
/// at each waypoint (stopping at all 30 waypoints of a lift took 8 s).
fn blended_pieces(
    from: &Joints,
    run: &[Joints],
    every: usize,
    splits: usize,
    free: &dyn Fn(&Joints, &[Joints]) -> bool,
) -> Vec<(Vec<Joints>, bool)> {
    // (A run of one waypoint is a straight joint-space move: the sequencer sends it
    // stopping, and it was checked as such where it was planned.)
    if run.len() < 2 {
        return vec![(run.to_vec(), false)];
    }
    let mut sparse_every = every.max(1);
    loop {
        let sparse = thinned(run, sparse_every);
        if sparse.len() >= 2 && sparse.len() < run.len() && free(from, &sparse) {
            return vec![(sparse, true)];
        }
        if sparse_every <= 2 {
            break;
        }
        sparse_every /= 2;
    }
    if free(from, run) {
        return vec![(run.to_vec(), true)];
    }
    if splits == 0 || run.len() < 4 {
        return vec![(run.to_vec(), false)];
    }
    let middle = run.len() / 2 - 1;
    let mut pieces = blended_pieces(from, &run[..=middle], every, splits - 1, free);
    pieces.extend(blended_pieces(
        &run[middle],
        &run[middle + 1..],
        every,
        splits - 1,
        free,
    ));
    pieces
}

/// [`blended_pieces`], with what is left stopping at each waypoint thinned where the straight
/// joint-space lines between the thinned waypoints are free (`lines`, from the stop before):
/// a lift out of a narrow pit, where no blend is free, runs through every `every`-th
/// waypoint, or every half as many, instead of stopping at each of its 3 cm steps.
fn run_pieces(
    from: &Joints,
    run: &[Joints],
    every: usize,
    splits: usize,
    free: &dyn Fn(&Joints, &[Joints]) -> bool,
    lines: &dyn Fn(&Joints, &[Joints]) -> bool,
) -> Vec<(Vec<Joints>, bool)> {
    let stops = |from: &Joints, run: &[Joints]| -> Vec<Joints> {
        let mut e = every;
        while e >= 2 {
            let sparse = thinned(run, e);
            if sparse.len() < run.len() && lines(from, &sparse) {
                return sparse;
            }
            e /= 2;
        }
        run.to_vec()
    };
    let pieces = blended_pieces(from, run, every, splits, free);
    if pieces.iter().all(|(_, blend)| !blend) {
        return vec![(stops(from, run), false)];
    }
    let mut start = *from;
    pieces
        .into_iter()
        .map(|(wps, blend)| {
            let piece = if blend { wps } else { stops(&start, &wps) };
            start = *piece.last().unwrap_or(&start);
            (piece, blend)
        })
        .collect()
}

fn carrying_checker<'a>(
    robot: &'a RobotCollider,
    world: &'a CollisionWorld,
    held: HeldParcel,
    padding: f64,
) -> Checker<'a> {
    Checker {
        robot,
        world,
        query: Query {
            held: Some(held),
            padding,
            ..Query::default()
        },
    }
}

/// Plans picks against a collision world that follows the newest snapshot.
pub struct PickPlanner {
    robot: RobotCollider,
    /// The model with the gripper's TCP as its tool (for IK at TCP poses).
    model: RobotModel,
    world: CollisionWorld,
    bounds: Bounds,
    /// Centre of the drop-off table's top face (world).
    drop_top: Isometry3<f64>,
    params: PickParams,
    boxes: Vec<CollisionBox>,
}

impl PickPlanner {
    /// A planner for `robot` in `world` (static cell, contents applied later with
    /// [`Self::set_snapshot_boxes`] or through [`Self::world_mut`]); `drop_top` is the centre of
    /// the drop-off table's top face in the world.
    pub fn new(
        robot: RobotCollider,
        world: CollisionWorld,
        drop_top: Isometry3<f64>,
        params: PickParams,
    ) -> Result<Self, CollisionError> {
        let mut model = robot.model().clone();
        // IK works on base-frame TCP poses; the collider's base is folded in at the call.
        model
            .set_tool(*robot.tool().tcp())
            .map_err(|e| CollisionError::invalid("tool.tcp", e.to_string()))?;
        let bounds = Bounds::from_limits(model.limits());
        Ok(PickPlanner {
            robot,
            model,
            world,
            bounds,
            drop_top,
            params,
            boxes: Vec::new(),
        })
    }

    /// A planner for the KR 150 with `tool` in the cell `desc` (static geometry, nominal
    /// container pose, the drop-off table's top face as the place target).
    pub fn for_cell(
        desc: &kiste_scene::CellDescription,
        tool: kiste_collision_model::ToolGeometry,
        params: PickParams,
    ) -> Result<Self, CollisionError> {
        let model = RobotModel::kr150_r3100_2()
            .map_err(|e| CollisionError::invalid("robot model", e.to_string()))?;
        Self::for_cell_with_model(desc, model, tool, params)
    }

    /// [`Self::for_cell`] for another arm model.
    pub fn for_cell_with_model(
        desc: &kiste_scene::CellDescription,
        model: RobotModel,
        tool: kiste_collision_model::ToolGeometry,
        params: PickParams,
    ) -> Result<Self, CollisionError> {
        let cell = kiste_collision_model::CellGeometry::from_cell(desc)?;
        let robot = RobotCollider::for_cell(model, tool, &cell)?;
        let d = &desc.drop_off;
        let drop = d
            .pose
            .to_isometry("drop_off.pose")
            .map_err(|e| CollisionError::Cell(e.to_string()))?;
        let drop_top = drop * Translation3::new(0.0, 0.0, d.size[2]);
        Self::new(robot, CollisionWorld::new(cell), drop_top, params)
    }

    /// The parameters in use.
    pub fn params(&self) -> &PickParams {
        &self.params
    }

    /// The collider (robot, gripper, base pose).
    pub fn robot(&self) -> &RobotCollider {
        &self.robot
    }

    /// The world checked against.
    pub fn world(&self) -> &CollisionWorld {
        &self.world
    }

    /// Mutable access to the world (container pose, true parcels for tests).
    pub fn world_mut(&mut self) -> &mut CollisionWorld {
        &mut self.world
    }

    /// Applies a received snapshot sample (validated; on error nothing changes) and keeps its
    /// boxes for the held-parcel estimate; the header's `margin` and `wall_clearance` replace
    /// the parameters' `snapshot_margin` and `wall_clearance` (the collision model's own, so
    /// they cannot disagree).
    pub fn set_snapshot(
        &mut self,
        header: &kiste_interfaces::picking::CollisionSnapshotHeader,
        boxes: &[CollisionBox],
    ) -> Result<(), CollisionError> {
        self.world.set_snapshot_sample(header, boxes)?;
        // The boxes' own margin and wall clearance: the estimates take them off again.
        self.params.snapshot_margin = header.margin;
        self.params.wall_clearance = header.wall_clearance;
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
        Ok(())
    }

    /// The snapshot's contents boxes (container frame), as the held-parcel estimates see
    /// them.
    pub fn snapshot_boxes(&self) -> &[CollisionBox] {
        &self.boxes
    }

    /// Sets the contents boxes directly (container frame, trusted).
    pub fn set_snapshot_boxes(&mut self, boxes: &[CollisionBox]) {
        self.world.set_contents_boxes(boxes);
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
    }

    /// The world without the snapshot boxes `skip` (indices into the current snapshot):
    /// the grasped parcel's column removed.
    pub fn world_without(&self, skip: &[usize]) -> CollisionWorld {
        let mut w = self.world.clone();
        let kept: Vec<CollisionBox> = self
            .boxes
            .iter()
            .enumerate()
            .filter(|(i, _)| !skip.contains(i))
            .map(|(_, b)| *b)
            .collect();
        w.set_contents_boxes(&kept);
        w
    }

    /// Checks `q` with the empty gripper and no padding: the start check of a request.
    pub fn start_free(&self, q: &Joints) -> bool {
        self.robot.is_free(&self.world, q, &Query::default())
    }

    /// `true` if `q` is finite and within the robot's limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        self.bounds.contains(q)
    }

    fn base_pose(&self, world_pose: &Isometry3<f64>) -> Isometry3<f64> {
        self.robot.base().inverse() * world_pose
    }

    /// IK solutions (base frame pose from a world pose), nearest to `seed` first.
    fn ik_sorted(&self, world_pose: &Isometry3<f64>, seed: &Joints) -> Vec<Joints> {
        let sols = self.model.ik(&self.base_pose(world_pose));
        let mut v: Vec<Joints> = sols.iter().copied().collect();
        v.sort_by(|a, b| {
            crate::space::distance(a, seed).total_cmp(&crate::space::distance(b, seed))
        });
        v
    }

    /// A straight Cartesian TCP motion from configuration `from` (at pose `a`) to pose `b`,
    /// IK-interpolated on the branch of `from`, each step checked with `checker`. Returns the
    /// configurations after `from` (the last one at `b`).
    fn straight(
        &self,
        from: &Joints,
        a: &Isometry3<f64>,
        b: &Isometry3<f64>,
        checker: &dyn StateValidity,
    ) -> Option<Vec<Joints>> {
        let dist = (b.translation.vector - a.translation.vector).norm();
        let angle = a.rotation.angle_to(&b.rotation);
        let n = ((dist / self.params.cartesian_step).max(angle / 0.1).ceil() as usize).max(1);
        let mut out = Vec::with_capacity(n);
        let mut prev = *from;
        for k in 1..=n {
            let t = k as f64 / n as f64;
            let pose = Isometry3::from_parts(
                Translation3::from(a.translation.vector.lerp(&b.translation.vector, t)),
                a.rotation.slerp(&b.rotation, t),
            );
            let q = self.model.ik_nearest(&self.base_pose(&pose), &prev)?;
            if max_abs_diff(&q, &prev) > self.params.max_joint_jump {
                return None;
            }
            if !checker.motion_free(&prev, &q, self.params.rrt.check_step) {
                return None;
            }
            out.push(q);
            prev = q;
        }
        Some(out)
    }

    /// Why the lift from the grasp is refused, for the planner's debug log: the first leg
    /// (off the walls by `away`'s offset if given, else straight up to `height` above the
    /// grasp) explained with each of `checks` in turn, then the rise from the walls (with
    /// `away`'s checker).
    fn explain_lift(
        &self,
        q_grasp: &Joints,
        grasp: &Isometry3<f64>,
        away: Option<(Vector3<f64>, &Checker<'_>)>,
        height: f64,
        checks: &[(&str, &Checker<'_>)],
        skip: &[usize],
    ) -> String {
        let first = match away {
            Some((offset, _)) => Translation3::from(offset) * grasp,
            None => Translation3::new(0.0, 0.0, height) * grasp,
        };
        for (name, check) in checks {
            if let Some(why) = self.explain_straight(q_grasp, grasp, &first, check, skip) {
                return format!("{name}: {why}");
            }
        }
        if let Some((offset, far)) = away {
            let Some(q_out) = self.straight(q_grasp, grasp, &first, &AllOf(Vec::new())) else {
                return "off the walls: no straight line".into();
            };
            let q_out = q_out.last().copied().unwrap_or(*q_grasp);
            let lifted = Translation3::new(0.0, 0.0, height - offset.z) * first;
            if let Some(why) = self.explain_straight(&q_out, &first, &lifted, far, skip) {
                return format!("up from the walls, as reaching them: {why}");
            }
            for (name, check) in checks.iter().take(1) {
                if let Some(why) = self.explain_straight(&q_out, &first, &lifted, check, skip) {
                    return format!("up from the walls, {name}: {why}");
                }
            }
        }
        "every leg is free on its own (a joint jump or the checks combined)".into()
    }

    /// Why the straight motion [`Self::straight`] from `from` (at `a`) to `b` is refused, for
    /// the planner's debug log: the step, and the IK failure, the joint jump or the contact
    /// (robot part and obstacle). `None` if it is free.
    fn explain_straight(
        &self,
        from: &Joints,
        a: &Isometry3<f64>,
        b: &Isometry3<f64>,
        checker: &Checker<'_>,
        skip: &[usize],
    ) -> Option<String> {
        let dist = (b.translation.vector - a.translation.vector).norm();
        let angle = a.rotation.angle_to(&b.rotation);
        let n = ((dist / self.params.cartesian_step).max(angle / 0.1).ceil() as usize).max(1);
        let mut prev = *from;
        if let Ok(Some(c)) = self
            .robot
            .first_collision(checker.world, from, &checker.query)
        {
            return Some(format!("at the start: {}", self.describe(&c, skip)));
        }
        for k in 1..=n {
            let t = k as f64 / n as f64;
            let pose = Isometry3::from_parts(
                Translation3::from(a.translation.vector.lerp(&b.translation.vector, t)),
                a.rotation.slerp(&b.rotation, t),
            );
            let Some(q) = self.model.ik_nearest(&self.base_pose(&pose), &prev) else {
                return Some(format!("step {k}/{n}: no IK"));
            };
            if max_abs_diff(&q, &prev) > self.params.max_joint_jump {
                return Some(format!(
                    "step {k}/{n}: joint jump {:.3} rad",
                    max_abs_diff(&q, &prev)
                ));
            }
            if let Ok(Some((_, c))) = self.robot.first_collision_on_segment(
                checker.world,
                &prev,
                &q,
                self.params.rrt.check_step,
                &checker.query,
            ) {
                return Some(format!(
                    "step {k}/{n} (z {:.3}): {}",
                    pose.translation.z,
                    self.describe(&c, skip)
                ));
            }
            prev = q;
        }
        None
    }

    /// A contact described for the debug log: part, obstacle, and for a snapshot box its
    /// index in the current snapshot (`skip`: the boxes the checked world was built
    /// without) and its extent in the container frame.
    fn describe(&self, c: &kiste_collision_model::Contact, skip: &[usize]) -> String {
        let part = self.robot.part_name(c.part);
        if let kiste_collision_model::ObstacleKind::Contents(i) = c.obstacle {
            let original = (0..self.boxes.len())
                .filter(|k| !skip.contains(k))
                .nth(i as usize);
            if let Some(k) = original {
                let b = &self.boxes[k];
                return format!(
                    "{part} hits box {k} [{:.3} {:.3} {:.3}]..[{:.3} {:.3} {:.3}]",
                    b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]
                );
            }
        }
        format!(
            "{part} hits {}",
            self.world.cell().obstacle_name(c.obstacle)
        )
    }

    /// The first contact at `q` with `checker`, described (debug log).
    fn explain_at(&self, q: &Joints, checker: &Checker<'_>, skip: &[usize]) -> String {
        match self.robot.first_collision(checker.world, q, &checker.query) {
            Ok(Some(c)) => self.describe(&c, skip),
            Ok(None) => "free".into(),
            Err(e) => e.to_string(),
        }
    }

    /// The held parcel and its column estimated from the snapshot boxes under the grasp:
    /// the boxes whose top lies within `surface_tolerance` of the grasped surface, grown from
    /// the one under the cup over touching neighbours, the footprint capped at
    /// `max_parcel_footprint` around the grasp point, the held parcel at least
    /// `min_parcel_footprint` around it (the column only the flat top found). Without boxes under the cup the
    /// configured default size is used.
    pub fn estimate_parcel(&self, grasp: &Isometry3<f64>) -> HeldEstimate {
        let p = &self.params;
        let inner = self.world.cell().container().inner_size;
        let (ix, iy) = (inner.x / 2.0 - INSIDE_MARGIN, inner.y / 2.0 - INSIDE_MARGIN);
        // A footprint (container frame) cut to the container's inside, keeping `point`.
        let inside_container = |lo: [f64; 2], hi: [f64; 2], point: [f64; 2]| {
            (
                [lo[0].max(-ix).min(point[0]), lo[1].max(-iy).min(point[1])],
                [hi[0].min(ix).max(point[0]), hi[1].min(iy).max(point[1])],
            )
        };
        let container = *self.world.container_pose();
        let g = container.inverse() * Point3::from(grasp.translation.vector);
        let floor_z = self.world.cell().container().wall_thickness;
        let tol = p.surface_tolerance;
        let near = |b: &CollisionBox| b.max[2] >= g.z - tol && b.max[2] <= g.z + tol + 0.05;
        let contains = |b: &CollisionBox| {
            g.x >= b.min[0] - 1e-3
                && g.x <= b.max[0] + 1e-3
                && g.y >= b.min[1] - 1e-3
                && g.y <= b.max[1] + 1e-3
        };
        let seed = self
            .boxes
            .iter()
            .enumerate()
            .filter(|(_, b)| contains(b) && near(b))
            .min_by(|a, b| {
                (a.1.max[2] - g.z)
                    .abs()
                    .total_cmp(&(b.1.max[2] - g.z).abs())
            });
        let (hx, hy) = (
            p.max_parcel_footprint[0] / 2.0,
            p.max_parcel_footprint[1] / 2.0,
        );
        let mut own = Vec::new();
        let mut below = Vec::new();
        let mut above = Vec::new();
        let mut taller = Vec::new();
        let mut lower = Vec::new();
        // The face's boxes up to the whole largest footprint from the grasp (the lift guard's
        // and the wall estimate's).
        let mut wall_face = Vec::new();
        let (lo, hi) = match seed {
            None => {
                // No box of the snapshot holds the face (a top in the sensor's shadow by a
                // wall, which an operator sees): a parcel of the default size around the
                // grasp point, but inside the container — it lies in it, and a wall beside
                // the face would otherwise refuse every lift.
                // What the scan saw within that footprint no higher than the face — lower
                // parcels it stands on or beside, and the part of the face itself it did see
                // (a box top is its highest point plus the margin) — the lift leaves, as a
                // seen face's parcel leaves the lower boxes under its footprint.
                let s = p.default_parcel_size;
                let (lo, hi) = inside_container(
                    [g.x - s[0] / 2.0, g.y - s[1] / 2.0],
                    [g.x + s[0] / 2.0, g.y + s[1] / 2.0],
                    [g.x, g.y],
                );
                below.extend(self.boxes.iter().enumerate().filter_map(|(j, b)| {
                    let inside = b.max[0] > lo[0]
                        && b.min[0] < hi[0]
                        && b.max[1] > lo[1]
                        && b.min[1] < hi[1];
                    (inside && b.max[2] <= g.z + tol + 0.05).then_some(j)
                }));
                (lo, hi)
            }
            Some((i, sb)) => {
                // The grasped face's plane (its normal is the grasp's −z): a box belongs to
                // the face if its top lies within the tolerance of the plane's highest point
                // over the box (the box top is its highest point plus the margin), so a tilted
                // face is followed to its low edge. Relative to the seed box's top.
                let up = container.rotation.inverse() * (grasp.rotation * -Vector3::z());
                let slope = if up.z > 0.5 {
                    [-up.x / up.z, -up.y / up.z]
                } else {
                    [0.0, 0.0]
                };
                let plane_top = |b: &CollisionBox| {
                    let dx = if slope[0] >= 0.0 { b.max[0] } else { b.min[0] };
                    let dy = if slope[1] >= 0.0 { b.max[1] } else { b.min[1] };
                    slope[0] * dx + slope[1] * dy
                };
                let offset = sb.max[2] - plane_top(sb);
                let top_off = |b: &CollisionBox| b.max[2] - (offset + plane_top(b));
                // Boxes on the face's plane within `reach` (m, either way along x and y) of
                // the grasp point.
                let on_face = |b: &CollisionBox, reach: [f64; 2]| {
                    top_off(b).abs() <= tol
                        && b.max[0] > g.x - reach[0]
                        && b.min[0] < g.x + reach[0]
                        && b.max[1] > g.y - reach[1]
                        && b.min[1] < g.y + reach[1]
                };
                let mut member = vec![false; self.boxes.len()];
                member[i] = true;
                own.push(i);
                // Stay within the largest footprint around the grasp point.
                own.extend(flood_fill(&self.boxes, &mut member, vec![i], |b| {
                    on_face(b, [hx, hy])
                }));
                // The whole face: its boxes on the fitted plane or level with the seed, as
                // far as a face holding the grasp point can reach (the lift guard's, and the
                // wall estimate's, see `wall_top`).
                let mut in_wall_face = vec![false; self.boxes.len()];
                in_wall_face[i] = true;
                wall_face.push(i);
                wall_face.extend(flood_fill(&self.boxes, &mut in_wall_face, vec![i], |b| {
                    let level = (b.max[2] - sb.max[2]).abs() <= tol;
                    (level || top_off(b).abs() <= tol)
                        && b.max[0] > g.x - 2.0 * hx
                        && b.min[0] < g.x + 2.0 * hx
                        && b.max[1] > g.y - 2.0 * hy
                        && b.min[1] < g.y + 2.0 * hy
                }));
                let (lo, hi) = own.iter().map(|&k| &self.boxes[k]).fold(
                    ([sb.min[0], sb.min[1]], [sb.max[0], sb.max[1]]),
                    |(lo, hi), b| {
                        (
                            [lo[0].min(b.min[0]), lo[1].min(b.min[1])],
                            [hi[0].max(b.max[0]), hi[1].max(b.max[1])],
                        )
                    },
                );
                for (j, b) in self.boxes.iter().enumerate() {
                    let inside = b.max[0] > g.x - hx
                        && b.min[0] < g.x + hx
                        && b.max[1] > g.y - hy
                        && b.min[1] < g.y + hy;
                    if !member[j] && inside && top_off(b) < -tol {
                        below.push(j);
                    } else if !member[j] && top_off(b) < -tol {
                        lower.push(j);
                    }
                    if !member[j] && inside && top_off(b) > tol {
                        taller.push(j);
                    }
                }
                // Boxes above the grasped face's plane (high enough to rest on the parcel),
                // within `lift_guard` of the flat top found: a neighbour whose edge may rest
                // on the part of the parcel the scan cannot see. Judged against the plane, a
                // tilted face's own continuation beyond the footprint is not a neighbour.
                //
                // Beyond the largest footprint around the grasp, a box rising from the face's
                // box it adjoins counts too: the tilted face goes on past what the estimate
                // holds (a large parcel gripped far from its centre reaches further than the
                // lift and the transfer are checked with). A level continuation there is
                // rather a level neighbour the flood fill ran into.
                //
                // The face the guard looks along is the flood fill's continued up to the
                // full largest footprint around the grasp (the farthest a face holding the
                // grasp point reaches from it): a grasp near one edge of a large parcel
                // sees only the near half within the estimate's footprint, and of the
                // candidates on such a face the planner would try them until one no longer
                // saw the neighbour resting on the far edge (seed 8 of the README cell: the
                // grasp 15 cm off the centre lifted the parcel into one leaning on it).
                let guard = p.lift_guard;
                if guard > 0.0 {
                    // The face as the wall estimate follows it: on the fitted plane or level
                    // with the grasped box. A normal fitted degrees off leaves the level
                    // face's far part out of the plane's tolerance, and a neighbour resting
                    // there unseen (a grasp 15 cm off a level top's centre, fitted 6.7°
                    // tilted, lifted the parcel into the one lying on its far part 0.31 m up;
                    // `kiste bench unload`, seed 10).
                    let face = &wall_face;
                    let least = p.resting_height.unwrap_or(0.0).max(tol);
                    let close = |a: &CollisionBox, b: &CollisionBox, d: f64| {
                        b.max[0] > a.min[0] - d
                            && b.min[0] < a.max[0] + d
                            && b.max[1] > a.min[1] - d
                            && b.min[1] < a.max[1] + d
                    };
                    for (j, b) in self.boxes.iter().enumerate() {
                        if member[j] {
                            continue;
                        }
                        let inside = b.max[0] > g.x - hx
                            && b.min[0] < g.x + hx
                            && b.max[1] > g.y - hy
                            && b.min[1] < g.y + hy;
                        let neighbour = top_off(b) > least
                            && face.iter().any(|&k| close(&self.boxes[k], b, guard));
                        let face_goes_on = !inside
                            && own.iter().any(|&k| {
                                let a = &self.boxes[k];
                                close(a, b, 2e-3) && b.max[2] > a.max[2] + tol
                            });
                        if neighbour || face_goes_on {
                            above.push(j);
                        }
                    }
                }
                (lo, hi)
            }
        };
        let lo = [lo[0].max(g.x - hx), lo[1].max(g.y - hy)];
        let hi = [hi[0].min(g.x + hx), hi[1].min(g.y + hy)];
        let height = p.parcel_height.min(g.z - floor_z).max(0.02);
        let placed = |lo: [f64; 2], hi: [f64; 2], z: f64| {
            container
                * Isometry3::from_parts(
                    Translation3::new((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, z),
                    UnitQuaternion::identity(),
                )
        };
        // Lifted straight up out of a settled pile, the parcel is the flat top found, less
        // the snapshot margin by which its own boxes and its neighbours' boxes are grown.
        // The flat top's footprint is the smallest rectangle around its boxes, turned with
        // the parcel: an axis-aligned one overreaches a turned parcel's corners into its
        // neighbours' columns.
        let corners: Vec<[f64; 2]> = own
            .iter()
            .flat_map(|&k| {
                let b = &self.boxes[k];
                [
                    [b.min[0], b.min[1]],
                    [b.max[0], b.min[1]],
                    [b.min[0], b.max[1]],
                    [b.max[0], b.max[1]],
                ]
            })
            .map(|c| [c[0].clamp(lo[0], hi[0]), c[1].clamp(lo[1], hi[1])])
            .collect();
        // The top lies within the footprint and inside the container.
        let bounds = (
            [lo[0].max(-ix), lo[1].max(-iy)],
            [hi[0].min(ix), hi[1].min(iy)],
        );
        let top = if corners.is_empty() {
            Rectangle::aligned(lo, hi)
        } else {
            let corners: Vec<[f64; 2]> = corners
                .iter()
                .map(|c| {
                    [
                        c[0].clamp(bounds.0[0], bounds.1[0].max(bounds.0[0])),
                        c[1].clamp(bounds.0[1], bounds.1[1].max(bounds.0[1])),
                    ]
                })
                .collect();
            Rectangle::smallest_around(&corners, bounds)
        };
        let lift_h = p.lift_depth.min(height);
        // Loose neighbours reaching `push_margin` over its edge are pushed aside.
        let shrink = 2.0 * p.snapshot_margin + p.push_margin;
        // The flat top is no larger than the face between the taller neighbours around it:
        // the rectangle around an irregular flat top (its boxes grown over a level
        // neighbour's, or a stray box of the same height) can reach over a taller
        // neighbour's column, where this parcel's top cannot be, and then every lift
        // starts in that neighbour. Such a rectangle loses the side facing the neighbour
        // (the grasp point stays on the face).
        let mut lift_top = top;
        for _ in 0..16 {
            let Some(b) = taller
                .iter()
                .map(|&j| &self.boxes[j])
                .find(|b| lift_top.overlaps(shrink, [b.min[0], b.min[1]], [b.max[0], b.max[1]]))
            else {
                break;
            };
            match lift_top.cut_away(
                shrink,
                [b.min[0], b.min[1]],
                [b.max[0], b.max[1]],
                [g.x, g.y],
                0.02,
            ) {
                Some(r) => lift_top = r,
                None => break,
            }
        }
        let lift = {
            let centre = container
                * Isometry3::from_parts(
                    Translation3::new(lift_top.centre[0], lift_top.centre[1], g.z - lift_h / 2.0),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), lift_top.angle),
                );
            HeldParcel {
                // Tolerate the millimetre contacts with neighbours of a parcel in a settled
                // pile.
                inflate: -0.005,
                ..HeldParcel::from_poses(
                    grasp,
                    &centre,
                    Vector3::new(
                        (2.0 * lift_top.half[0] - 2.0 * shrink).max(0.02),
                        (2.0 * lift_top.half[1] - 2.0 * shrink).max(0.02),
                        lift_h,
                    ),
                )
            }
        };
        // A turned flat top's corners reach beyond the largest footprint around the grasp:
        // lower boxes there are below it too (lifted, the parcel moves away from them).
        below.extend(lower.into_iter().filter(|&j| {
            let b = &self.boxes[j];
            lift_top.overlaps(shrink, [b.min[0], b.min[1]], [b.max[0], b.max[1]])
        }));
        // Carried, it is at least `min_parcel_footprint` around the grasp point (a coarse
        // snapshot or a tilted top can hide part of the parcel; carrying a parcel larger
        // than assumed into a wall is worse than a detour), at most the largest footprint.
        let (mx, my) = (
            p.min_parcel_footprint[0] / 2.0,
            p.min_parcel_footprint[1] / 2.0,
        );
        let lo = [
            lo[0].min(g.x - mx).max(g.x - hx),
            lo[1].min(g.y - my).max(g.y - hy),
        ];
        let hi = [
            hi[0].max(g.x + mx).min(g.x + hx),
            hi[1].max(g.y + my).min(g.y + hy),
        ];
        // Nothing seen of it (no box under the cup): it lies inside the container, as the
        // assumed flat top does.
        let (lo, hi) = if own.is_empty() {
            inside_container(lo, hi, [g.x, g.y])
        } else {
            (lo, hi)
        };
        let carry = HeldParcel {
            inflate: 0.0,
            ..HeldParcel::from_poses(
                grasp,
                &placed(lo, hi, g.z - height / 2.0),
                Vector3::new(hi[0] - lo[0], hi[1] - lo[1], height),
            )
        };
        let clear_rise = {
            let pad = p.padding;
            let highest = self
                .boxes
                .iter()
                .filter(|b| {
                    b.max[0] > lo[0] - pad
                        && b.min[0] < hi[0] + pad
                        && b.max[1] > lo[1] - pad
                        && b.min[1] < hi[1] + pad
                })
                .map(|b| b.max[2])
                .fold(floor_z, f64::max);
            (highest + pad + 0.005 - (g.z - height)).max(0.0)
        };
        // Against the walls (not pushed aside) the lift takes the parcel as far as it can
        // reach below its flat top: a level face's box stands on its own footprint, one
        // tilted 20° reaches a third of its depth further. (Always the carried size, at
        // least 30 cm around the grasp, refused every narrow parcel beside a wall.) On every
        // side, not only along the face's inward normal where the body lies: the top seen
        // may end short of the true one (the collision model drops the points within the
        // wall clearance, a camera sees a tilted top in few pixels), and swept along the
        // normal only, a parcel lying 2 cm from the left wall was lifted straight up and met
        // it (the PMD cell, session 14).
        // It lies in the container: grown into a wall, the body of a parcel leaning on that
        // wall started every lift in it, and the last parcels of the soak's third container
        // were never lifted. The grown top is cut to the container's inside.
        //
        // The top it grows is the flat top found, or more where the face goes on towards a
        // wall. The flat top is cut to half the largest footprint on each side of the grasp
        // (further, it would run into level neighbours), but a parcel gripped off its centre
        // reaches further than that on one side: a parcel standing on its side flush against
        // the back wall, 0.41 m long, gripped 9 cm off its centre, reached 30 cm from the
        // grasp to the wall, the estimate 22.5 + 3.6 cm; no lift moved it off the wall
        // first, and lifted straight up it met the wall 12 cm up (seed 11 of the hour's
        // soak, reproduced by `kiste bench unload`). Its face's normal, fitted on a 13 cm
        // wide top, was also 6° off, and against that plane the level top's far part lay
        // more than the tolerance below it. So for the walls the face is followed on the
        // fitted plane or level with the grasped box, up to the whole largest footprint from
        // the grasp; where what it finds spans no more than the largest footprint it is taken
        // whole (one parcel), else the largest footprint's span with the grasp, at the end
        // nearer a wall (the wall is what the estimate is for).
        let wall_top = if wall_face.is_empty() {
            top
        } else {
            let (mut lo, mut hi) = wall_face.iter().map(|&k| &self.boxes[k]).fold(
                ([f64::MAX; 2], [f64::MIN; 2]),
                |(lo, hi), b| {
                    (
                        [lo[0].min(b.min[0]), lo[1].min(b.min[1])],
                        [hi[0].max(b.max[0]), hi[1].max(b.max[1])],
                    )
                },
            );
            let (gp, span, inside) = ([g.x, g.y], [2.0 * hx, 2.0 * hy], [ix, iy]);
            // Between the face's edge and a wall within the largest footprint, a strip in
            // which the scan saw nothing at all (no box at any height) may hold the face's
            // hidden part: the wall's shadow (the laser above the front edge sees no top
            // within some 10 cm of the front wall below half the container's depth) or the
            // points the wall clearance took. The face is taken to reach the wall there (an
            // operator's grasp at the centre of a parcel flush against the front wall, its
            // top seen from 14 cm off the wall on, was lifted straight up and met it 0.35 m
            // up; `kiste bench unload`, seed 11). A strip with anything seen in it ends
            // the face at its edge.
            let seen_in = |k: usize, a: f64, b: f64, cross: (f64, f64)| {
                let o = 1 - k;
                self.boxes.iter().any(|x| {
                    x.max[k] > a + 1e-3
                        && x.min[k] < b - 1e-3
                        && x.max[o] > cross.0
                        && x.min[o] < cross.1
                })
            };
            let (face_lo, face_hi) = (lo, hi);
            for k in 0..2 {
                let o = 1 - k;
                let cross = (face_lo[o], face_hi[o]);
                if inside[k] <= gp[k] + span[k] && !seen_in(k, face_hi[k], inside[k], cross) {
                    hi[k] = inside[k];
                }
                if -inside[k] >= gp[k] - span[k] && !seen_in(k, -inside[k], face_lo[k], cross) {
                    lo[k] = -inside[k];
                }
            }
            for k in 0..2 {
                lo[k] = lo[k].max(gp[k] - span[k]).max(-inside[k]).min(gp[k]);
                hi[k] = hi[k].min(gp[k] + span[k]).min(inside[k]).max(gp[k]);
                if hi[k] - lo[k] > span[k] {
                    if inside[k] - hi[k] <= lo[k] + inside[k] {
                        lo[k] = hi[k] - span[k];
                    } else {
                        hi[k] = lo[k] + span[k];
                    }
                }
            }
            let wider = (0..2).any(|k| lo[k] < bounds.0[k] - 1e-6 || hi[k] > bounds.1[k] + 1e-6);
            if wider {
                Rectangle::aligned(
                    [lo[0].min(bounds.0[0]), lo[1].min(bounds.0[1])],
                    [hi[0].max(bounds.1[0]), hi[1].max(bounds.1[1])],
                )
            } else {
                top
            }
        };
        let up = container.rotation.inverse() * (grasp.rotation * -Vector3::z());
        let spread = height * (1.0 - up.z.clamp(-1.0, 1.0).powi(2)).sqrt();
        let body = {
            let top = wall_top;
            let (sin, cos) = top.angle.sin_cos();
            let half = [top.half[0] + spread, top.half[1] + spread];
            let inside = ([-ix, -iy], [ix, iy]);
            let corners: Vec<[f64; 2]> = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
                .iter()
                .map(|(sx, sy)| {
                    let (cx, cy) = (sx * half[0], sy * half[1]);
                    [
                        (top.centre[0] + cos * cx - sin * cy).clamp(-ix, ix),
                        (top.centre[1] + sin * cx + cos * cy).clamp(-iy, iy),
                    ]
                })
                .collect();
            Rectangle::smallest_around(&corners, inside)
        };
        let wall_reach = (!corners.is_empty()).then(|| {
            let centre = container
                * Isometry3::from_parts(
                    Translation3::new(body.centre[0], body.centre[1], g.z - height / 2.0),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), body.angle),
                );
            HeldParcel {
                inflate: -0.005,
                ..HeldParcel::from_poses(
                    grasp,
                    &centre,
                    Vector3::new(2.0 * body.half[0], 2.0 * body.half[1], height),
                )
            }
        });
        // (The grown top is where the body may be; the carried size around the grasp is a
        // guess for the way over the walls, and by a wall it starts in the wall.)
        let lift_static = wall_reach.unwrap_or(HeldParcel {
            inflate: -0.005,
            ..carry
        });
        HeldEstimate {
            lift,
            lift_static,
            wall_reach: wall_reach.unwrap_or(lift_static),
            carry,
            own,
            below,
            above,
            clear_rise,
        }
    }

    /// Plans a pick for the first feasible candidate of `candidates` (in the given order),
    /// from `start`, before `deadline`.
    pub fn plan(
        &self,
        start: &Joints,
        candidates: &[GraspCandidate],
        deadline: Instant,
        rng: &mut ChaCha8Rng,
    ) -> Result<PickPlan, PickFailure> {
        self.plan_candidates(start, candidates, GraspSource::Ranked, deadline, rng)
    }

    /// Plans a pick for an operator's grasp (the semi-automatic mode): as [`Self::plan`],
    /// but without the lift guard, and with the cup's axis also tilted by `operator_tilt`
    /// where the approach along the face normal is blocked. The guard refuses a lift when the
    /// scan cannot show whether a taller neighbour rests on the parcel's hidden edge; the
    /// operator has looked, and pointed at a parcel nothing rests on. Every collision check
    /// stays.
    pub fn plan_given(
        &self,
        start: &Joints,
        grasp: &GraspCandidate,
        deadline: Instant,
        rng: &mut ChaCha8Rng,
    ) -> Result<PickPlan, PickFailure> {
        self.plan_candidates(
            start,
            std::slice::from_ref(grasp),
            GraspSource::Operator,
            deadline,
            rng,
        )
    }

    fn plan_candidates(
        &self,
        start: &Joints,
        candidates: &[GraspCandidate],
        source: GraspSource,
        deadline: Instant,
        rng: &mut ChaCha8Rng,
    ) -> Result<PickPlan, PickFailure> {
        let t0 = Instant::now();
        let mut reasons = Vec::new();
        for (rank, c) in candidates.iter().enumerate() {
            if Instant::now() >= deadline {
                break;
            }
            match self.plan_candidate(start, c, source, deadline, rng, t0) {
                Ok(mut plan) => {
                    plan.rank = rank;
                    plan.tried = rank + 1;
                    plan.planning_s = t0.elapsed().as_secs_f64();
                    return Ok(plan);
                }
                Err(f) => reasons.push((rank, f)),
            }
        }
        Err(PickFailure {
            tried: reasons.len(),
            reasons,
            planning_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// A checked way from `from`, where the robot stopped off a plan's line, back to its
    /// waypoint `goal` in `segment`: with the checks of the goal's part of the plan (held
    /// parcel, cleared columns, padding), against the snapshot the plan was made with (the
    /// planner's current one: the caller restores it). The straight joint-space line if that
    /// is free, else RRT-Connect with shortcutting. Returns the waypoints after `from`, the
    /// last one `goal`. See [`Rejoin`] for a plan made again and for none.
    ///
    /// Without a plan the check refuses a way back into a grasped parcel's column: carrying,
    /// a plan is needed.
    ///
    /// A stop within the padding of an obstacle is planned from without the padding.
    pub fn reconnect(
        &self,
        rejoin: Rejoin<'_>,
        from: &Joints,
        goal: &Joints,
        segment: PickSegment,
        deadline: Instant,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Joints>, ReconnectFailure> {
        let p = &self.params;
        let checks = match rejoin {
            Rejoin::Plan(plan) => {
                let k = plan
                    .waypoints
                    .iter()
                    .position(|w| w.segment == segment as u32 && w.position == *goal)
                    .ok_or(ReconnectFailure::UnknownGoal)?;
                plan.waypoint_parts
                    .get(k)
                    .and_then(|&part| plan.part_checks.get(part))
                    .cloned()
                    .ok_or(ReconnectFailure::UnknownGoal)?
            }
            Rejoin::Remade(plan) => {
                let mut parts: Vec<usize> = plan
                    .waypoints
                    .iter()
                    .zip(&plan.waypoint_parts)
                    .filter(|(w, _)| w.segment == segment as u32)
                    .map(|(_, &part)| part)
                    .collect();
                parts.dedup();
                let all: Vec<(CheckWorld, Query)> = parts
                    .iter()
                    .filter_map(|&part| plan.part_checks.get(part))
                    .flat_map(|c| c.0.iter().cloned())
                    .collect();
                if all.is_empty() {
                    return Err(ReconnectFailure::UnknownGoal);
                }
                PartCheck(all)
            }
            Rejoin::Nothing => PartCheck(vec![(
                CheckWorld::Snapshot,
                Query {
                    padding: p.padding,
                    ..Query::default()
                },
            )]),
        };
        let worlds: Vec<Option<CollisionWorld>> = checks
            .0
            .iter()
            .map(|(w, _)| match w {
                CheckWorld::Snapshot => None,
                CheckWorld::Without(skip) => Some(self.world_without(skip)),
                CheckWorld::Static => {
                    Some(self.world_without(&(0..self.boxes.len()).collect::<Vec<_>>()))
                }
            })
            .collect();
        let all = |padded: bool| {
            AllOf(
                checks
                    .0
                    .iter()
                    .zip(&worlds)
                    .map(|((_, query), world)| Checker {
                        robot: &self.robot,
                        world: world.as_ref().unwrap_or(&self.world),
                        query: Query {
                            padding: if padded { query.padding } else { 0.0 },
                            ..*query
                        },
                    })
                    .collect(),
            )
        };
        let padded = all(true);
        let unpadded = all(false);
        let validity = if padded.is_free(from) {
            &padded
        } else if unpadded.is_free(from) {
            &unpadded
        } else {
            return Err(ReconnectFailure::StartInCollision);
        };
        if !validity.is_free(goal) {
            return Err(ReconnectFailure::GoalInCollision);
        }
        let mut path = if validity.motion_free(from, goal, p.rrt.check_step) {
            vec![*from, *goal]
        } else {
            rrt_connect(validity, &self.bounds, from, goal, &p.rrt, rng, deadline)
                .map_err(|_| ReconnectFailure::NoPath)?
                .waypoints
        };
        shortcut(
            validity,
            &mut path,
            p.shortcut_attempts,
            p.rrt.check_step,
            rng,
            deadline,
        );
        path.remove(0);
        // The way is run stopping at each waypoint: lines a stream lost on would brake past
        // their end into an obstacle (without the padding, as in a plan) are halved where
        // that makes them safe. Where it does not, the way is sent as it is: it is the way
        // back after a fault, and refusing it would stop the cell where the robot stands.
        let stoppable = |f: &Joints, w: &[Joints]| {
            p.execution
                .stops_free(&unpadded, f, w, p.rrt.check_step)
                .unwrap_or(false)
        };
        match safe_stops(from, &path, STOP_SPLITS, &stoppable) {
            Some(safe) => Ok(safe),
            None => {
                tracing::warn!(
                    "the way back is sent although a stream lost on it could brake the robot \
                     past a stop into an obstacle"
                );
                Ok(path)
            }
        }
    }

    /// Which way, and how far, the parcel held as `held` at `grasp` must move before it is
    /// lifted, if its footprint comes within `clearance` of the container's inner walls: the
    /// horizontal unit vector (world frame) away from those walls and the distance (the
    /// clearance less the gap seen, plus 1 cm). `None` beside no wall, or between two opposite
    /// ones.
    fn away_from_walls(
        &self,
        grasp: &Isometry3<f64>,
        held: &HeldParcel,
        clearance: f64,
    ) -> Option<(Vector3<f64>, f64)> {
        let container = *self.world.container_pose();
        let inner = self.world.cell().container().inner_size;
        let centre = grasp * held.grip;
        let h = held.half_extents();
        let mut offset = Vector3::zeros();
        for axis in 0..2 {
            let reach: f64 = (0..3)
                .map(|k| {
                    (centre.rotation * Vector3::ith(k, h[k]))
                        .dot(&(container.rotation * Vector3::ith(axis, 1.0)))
                        .abs()
                })
                .sum();
            let c = (container.inverse() * Point3::from(centre.translation.vector))[axis];
            let half = inner[axis] / 2.0;
            let (gap_low, gap_high) = (c - reach + half, half - (c + reach));
            let need = |gap: f64| (gap < clearance).then(|| clearance - gap.max(0.0) + 0.01);
            match (need(gap_low), need(gap_high)) {
                (Some(_), Some(_)) => return None,
                (Some(d), None) => offset[axis] = d,
                (None, Some(d)) => offset[axis] = -d,
                (None, None) => {}
            }
        }
        let distance = offset.norm();
        (distance > 0.0).then(|| (container.rotation * offset / distance, distance))
    }

    fn rrt(
        &self,
        checker: &Checker<'_>,
        from: &Joints,
        to: &Joints,
        segment: PickSegment,
        deadline: Instant,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Joints>, CandidateFailure> {
        rrt_connect(
            checker,
            &self.bounds,
            from,
            to,
            &self.params.rrt,
            rng,
            deadline,
        )
        .map(|p| p.waypoints)
        .map_err(|e| match e {
            RrtError::Timeout { .. } => CandidateFailure::Timeout,
            e => CandidateFailure::NoPath(segment, e),
        })
    }

    fn plan_candidate(
        &self,
        start: &Joints,
        c: &GraspCandidate,
        source: GraspSource,
        deadline: Instant,
        rng: &mut ChaCha8Rng,
        t0: Instant,
    ) -> Result<PickPlan, CandidateFailure> {
        let p = &self.params;
        let grasp =
            kiste_scene::component::pose_from_msg(&c.pose).ok_or(CandidateFailure::BadPose)?;
        let own = self.estimate_parcel(&grasp).own;
        let cleared = self.world_without(&own);
        let free = Checker {
            robot: &self.robot,
            world: &self.world,
            query: Query {
                padding: p.padding,
                ..Query::default()
            },
        };
        let touching = Checker {
            robot: &self.robot,
            world: &cleared,
            query: Query {
                tool_tip_clearance: p.tip_clearance,
                ..Query::default()
            },
        };
        // 1. Pre-grasp configuration with a free straight approach: IK solutions nearest to
        //    the strategy's grasp configuration (if it gave a valid one) or to the start, for
        //    the grasp as given and, the cup being round (a two-finger grasp symmetric under a
        //    half turn), rotated about its approach axis.
        let seed = if self.within_limits(&c.joints)
            && c.joints.iter().any(|v| *v != 0.0)
            && (self.robot.tcp(&c.joints).translation.vector - grasp.translation.vector).norm()
                < 1e-3
        {
            c.joints
        } else {
            *start
        };
        let turns: &[f64] = if c.kind == GraspKind::TwoFinger as u32 {
            &[0.0, std::f64::consts::PI]
        } else {
            &[
                0.0,
                std::f64::consts::FRAC_PI_2,
                -std::f64::consts::FRAC_PI_2,
                std::f64::consts::PI,
            ]
        };
        let tilts: &[f64] = if source == GraspSource::Operator && p.operator_tilt > 0.0 {
            &[0.0, p.operator_tilt]
        } else {
            &[0.0]
        };
        let mut approach = None;
        let debug = tracing::enabled!(tracing::Level::DEBUG);
        let mut why: Vec<String> = Vec::new();
        // Tilted, the cup is first tried tilted towards the vertical (the lance steeper: it
        // leans less towards the wall a steep face's normal leans to), then towards each
        // turn's x axis.
        let down = grasp.rotation.inverse() * -Vector3::z();
        let towards_vertical = (down.xy().norm() > 1e-6).then(|| down.y.atan2(down.x));
        // Shortest pre-grasp first; a longer one lies above a pit's taller neighbours.
        'tilts: for &tilt in tilts {
            let tilt_turns: Vec<f64> = if tilt > 0.0 {
                towards_vertical
                    .into_iter()
                    .chain(turns.iter().copied())
                    .collect()
            } else {
                turns.to_vec()
            };
            for d in approach_distances(p.approach_distance, p.max_approach_distance) {
                for &turn in &tilt_turns {
                    let g = grasp
                        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn)
                        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt);
                    let pre = g * Translation3::new(0.0, 0.0, -d);
                    for q_pre in self.ik_sorted(&pre, &seed).into_iter().take(p.ik_attempts) {
                        if !free.is_free(&q_pre) {
                            if debug {
                                why.push(format!(
                                    "{d:.2} m turn {turn:.2} tilt {tilt:.2} pre-grasp: {}",
                                    self.explain_at(&q_pre, &free, &[])
                                ));
                            }
                            continue;
                        }
                        if let Some(line) = self.straight(&q_pre, &pre, &g, &touching) {
                            approach = Some((g, q_pre, line));
                            break 'tilts;
                        }
                        if debug {
                            why.push(format!(
                                "{d:.2} m turn {turn:.2} tilt {tilt:.2} approach: {}",
                                self.explain_straight(&q_pre, &pre, &g, &touching, &own)
                                    .unwrap_or_default()
                            ));
                        }
                    }
                }
            }
        }
        let Some((grasp, q_pre, approach_line)) = approach else {
            if debug {
                tracing::debug!(candidate = c.id, "no approach: {}", why.join("; "));
            }
            return Err(CandidateFailure::NoApproach);
        };
        // The held parcel hangs under the cup as the chosen grasp holds it.
        let est = self.estimate_parcel(&grasp);
        let held = est.lift;
        if source == GraspSource::Ranked && !est.above.is_empty() {
            if debug {
                let g =
                    self.world.container_pose().inverse() * Point3::from(grasp.translation.vector);
                let highest = est
                    .above
                    .iter()
                    .map(|&k| self.boxes[k])
                    .max_by(|a, b| a.max[2].total_cmp(&b.max[2]))
                    .unwrap_or_default();
                tracing::debug!(
                    candidate = c.id,
                    "no lift: {} higher boxes within lift_guard of the face at \
                     ({:.3}, {:.3}, {:.3}); the highest [{:.3} {:.3}]..[{:.3} {:.3} {:.3}]",
                    est.above.len(),
                    g.x,
                    g.y,
                    g.z,
                    highest.min[0],
                    highest.min[1],
                    highest.max[0],
                    highest.max[1],
                    highest.max[2]
                );
            }
            return Err(CandidateFailure::NoLift);
        }
        let mut lift_skip = est.own.clone();
        lift_skip.extend_from_slice(&est.below);
        let lift_world = self.world_without(&lift_skip);
        let holding = Checker {
            robot: &self.robot,
            world: &lift_world,
            query: Query::holding(held),
        };
        let empty_after = Checker {
            robot: &self.robot,
            world: &self.world,
            query: Query {
                padding: p.padding,
                ..Query::default()
            },
        };

        let q_grasp = *approach_line.last().expect("at least one step");
        let c_id = c.id;

        // 2. Start → pre-grasp. A start within the padding of an obstacle (the robot stopped
        //    close to something) is planned from without the padding: refusing it would leave
        //    the robot stuck.
        let unpadded = Checker {
            query: Query::default(),
            ..free
        };
        let approach_checker = if free.is_free(start) {
            &free
        } else {
            &unpadded
        };
        let raw_a = self.rrt(
            approach_checker,
            start,
            &q_pre,
            PickSegment::Approach,
            deadline,
            rng,
        )?;

        // 3. Lift with the parcel.
        //    First `lift_out` back along the cup's axis (a tilted parcel slides out along its
        //    own side faces: lifted straight up, an upward-facing side would sweep into the
        //    neighbour resting against it), then straight up to `lift_height` above the grasp.
        //    If that is blocked (the parcel's top leans towards a wall), straight up.
        //    Moving out along the axis also moves the parcel sideways: against the static
        //    cell (exactly known: container walls) it is checked as the largest parcel
        //    (`max_parcel_footprint` around the grasp point) too.
        let static_world = self.world_without(&(0..self.boxes.len()).collect::<Vec<_>>());
        let reach = {
            let h = est.carry.size.z;
            let centre = Isometry3::from_parts(
                Translation3::from(grasp.translation.vector - Vector3::new(0.0, 0.0, h / 2.0)),
                self.world.container_pose().rotation,
            );
            // Gripped at its edge, the largest parcel reaches its whole footprint to any side.
            HeldParcel::from_poses(
                &grasp,
                &centre,
                Vector3::new(
                    2.0 * p.max_parcel_footprint[0],
                    2.0 * p.max_parcel_footprint[1],
                    h,
                ),
            )
        };
        let holding_static = Checker {
            robot: &self.robot,
            world: &static_world,
            query: Query::holding(reach),
        };
        // The straight lift: the flat top less `push_margin` against the snapshot boxes, the
        // parcel at its carried size against the walls.
        let holding_walls = Checker {
            robot: &self.robot,
            world: &static_world,
            query: Query::holding(est.lift_static),
        };
        let lifting = Both(&holding, &holding_walls);
        // A parcel that may reach within the wall clearance of an inner wall may be up
        // against the wall: its top seen that close (the collision model leaves points that
        // close out), or its body under a tilted top (`wall_reach`). Lifted straight up, such
        // a parcel slides along the wall, and the slightest sway of the motion meets it
        // (measured: a parcel flush against the back wall met it 0.47 m up; one leaning
        // against the front wall, its top's edge 5 cm from it, 0.73 m up). So it is first
        // moved away from those walls by the clearance and 1 cm more (1 cm up too), checked
        // as seen, and lifted from there as reaching the walls.
        // The seen top may end a little short of the clearance (a leaf's edge, the noise),
        // so it counts with `SEEN_EDGE` more: a parcel flush against the back wall, its top
        // seen to 3 cm from the wall, was lifted straight up into it.
        let reach_clearance = p.wall_clearance + SEEN_EDGE;
        let away = self.away_from_walls(&grasp, &est.wall_reach, reach_clearance);
        let lifting_away = away.map(|(direction, distance)| {
            let grown = HeldParcel {
                size: est.lift_static.size
                    + Vector3::new(2.0 * reach_clearance, 2.0 * reach_clearance, 0.0),
                ..est.lift_static
            };
            let walls = AwayFromWalls {
                robot: &self.robot,
                start: grasp.translation.vector,
                away: direction,
                distance,
                near: &holding_walls,
                far: Checker {
                    robot: &self.robot,
                    world: &static_world,
                    query: Query::holding(grown),
                },
            };
            (direction * distance + Vector3::new(0.0, 0.0, 0.01), walls)
        });
        let lifting_away_checks = lifting_away
            .as_ref()
            .map(|(offset, walls)| (*offset, Both(&holding, walls)));
        let mut distances = vec![p.lift_out];
        if p.lift_out > 0.0 {
            distances.push(0.0);
        }
        // Heights the lift ends at above the grasp: clear of the rim first (if configured).
        let mut heights = vec![p.lift_height];
        if let Some(clearance) = p.rim_clearance {
            let container = self.world.cell().container();
            let rim = self.world.container_pose()
                * Point3::new(0.0, 0.0, container.wall_thickness + container.inner_size.z);
            // The parcel reaches at most its estimated depth below the grasp (`parcel_height`,
            // less where the container floor is nearer: nothing lies below the floor).
            let clear = rim.z + est.carry.size.z + clearance - grasp.translation.z;
            if clear > p.lift_height {
                heights.insert(0, clear);
            }
        }
        // Where the rim is out of reach (a parcel at the container's far side, lifted that
        // high, takes the flange beyond the arm's reach), at least clear of every box under
        // the carried parcel: the transfer takes it on from there.
        let rim_as_high = heights.len() > 1 && heights[0] <= est.clear_rise + 1e-3;
        if est.clear_rise > p.lift_height + 1e-3 && !rim_as_high {
            heights.insert(heights.len() - 1, est.clear_rise);
        }
        let tries: Vec<(f64, f64)> = distances
            .iter()
            .flat_map(|&d| heights.iter().map(move |&h| (d, h)))
            .collect();
        // Once lifted clear of its column, the column's boxes are obstacles again (they reach
        // down to the container floor; what lies under the grasped parcel is still there) and
        // the parcel is carried at its conservative size. If the lifted parcel is not clear
        // yet at that size (a taller neighbour, a wall beside it), the size the lift took it
        // at against the walls, then that with the column cleared, are kept: never the
        // smaller flat top the lift takes among the neighbours (with it, a parcel flush
        // against the back wall met that wall on the transfer).
        let carry_options: Vec<_> = [
            (est.carry, &self.world, false),
            (est.lift_static, &self.world, false),
            (est.lift_static, &cleared, true),
        ]
        .into_iter()
        .map(|(h, w, c)| {
            (
                carrying_checker(&self.robot, w, h, p.padding),
                carrying_checker(&self.robot, w, h, 0.0),
                c,
            )
        })
        .collect();
        // Of the lift's heights, the first whose end the transfer can start from (carried,
        // with the padding): the highest may bend the wrist until the lance nears the
        // forearm (a parcel tilted 29° by the front wall, lifted clear of the rim, was
        // refused so though the lower end was clear).
        let carried_free = |line: &Vec<Joints>| {
            line.last()
                .is_some_and(|q| carry_options.iter().any(|(c, _, _)| c.is_free(q)))
        };
        let lift_away = lifting_away_checks.as_ref().and_then(|(offset, validity)| {
            let out = Translation3::from(*offset) * grasp;
            let line = self.straight(&q_grasp, &grasp, &out, validity)?;
            let q_out = *line.last()?;
            first_preferred(
                heights.iter().filter_map(|&height| {
                    let lifted = Translation3::new(0.0, 0.0, height - offset.z) * out;
                    let mut line = line.clone();
                    line.extend(self.straight(&q_out, &out, &lifted, validity)?);
                    Some(line)
                }),
                carried_free,
            )
        });
        // Beside a wall only the way away from it: straight up, the parcel as reaching the
        // wall starts in it.
        let lift_line = if lifting_away_checks.is_some() {
            lift_away.map(|line| (line, false))
        } else {
            let lines = tries.into_iter().filter_map(|(d, height)| {
                let out = grasp * Translation3::new(0.0, 0.0, -d);
                let rise = (height - (out.translation.z - grasp.translation.z)).max(0.0);
                let lifted = Translation3::new(0.0, 0.0, rise) * out;
                let mut line = if d > 0.0 {
                    self.straight(&q_grasp, &grasp, &out, &holding_static)?;
                    self.straight(&q_grasp, &grasp, &out, &lifting)?
                } else {
                    Vec::new()
                };
                let q_out = line.last().copied().unwrap_or(q_grasp);
                line.extend(self.straight(&q_out, &out, &lifted, &lifting)?);
                Some((line, d > 0.0))
            });
            first_preferred(lines, |(line, _)| carried_free(line))
        };
        let Some((lift_line, lifted_out)) = lift_line else {
            if debug {
                tracing::debug!(
                    candidate = c.id,
                    held = ?held.size,
                    g = ?(self.world.container_pose().inverse() * Point3::from(grasp.translation.vector)).coords.as_slice(),
                    own = ?own.iter().map(|&k| { let b = &self.boxes[k]; [b.min[0], b.min[1], b.max[0], b.max[1], b.max[2]] }).collect::<Vec<_>>(),
                    "no lift: {}",
                    self.explain_lift(
                        &q_grasp,
                        &grasp,
                        lifting_away.as_ref().map(|(offset, walls)| (*offset, &walls.far)),
                        heights[0],
                        &[("flat top", &holding), ("against the walls", &holding_walls)],
                        &lift_skip
                    )
                );
            }
            return Err(CandidateFailure::NoLift);
        };
        let q_lifted = *lift_line.last().expect("at least one step");

        // The first carrying option the lifted parcel is clear at (above).
        let (carrying, placing, transfer_cleared) = carry_options
            .into_iter()
            .find(|(c, _, _)| c.is_free(&q_lifted))
            .ok_or_else(|| {
                if debug {
                    let c = carrying_checker(&self.robot, &cleared, est.lift_static, p.padding);
                    tracing::debug!(
                        candidate = c_id,
                        "lifted not free: {}",
                        self.explain_at(&q_lifted, &c, &own)
                    );
                }
                CandidateFailure::NoLift
            })?;
        let carried = placing.query.held.expect("set above");

        // 4. Place pose over the drop-off: the grasp orientation turned about world z by the
        //    change of the robot's azimuth, so the wrist need not spin; other quarter turns if
        //    that one is not reachable.
        let base = self.robot.base();
        let az = |pose: &Isometry3<f64>| {
            let v = base.inverse() * Point3::from(pose.translation.vector);
            v.y.atan2(v.x)
        };
        let turn = az(&self.drop_top) - az(&grasp);
        // The cup straight down over the table: the parcel (square to the cup) is put down
        // level whatever the tilt of the face it was gripped on.
        let level =
            UnitQuaternion::rotation_between(&(grasp.rotation * Vector3::z()), &-Vector3::z())
                .unwrap_or_else(UnitQuaternion::identity)
                * grasp.rotation;
        let mut place = None;
        for extra in [
            0.0,
            std::f64::consts::FRAC_PI_2,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
        ] {
            let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn + extra) * level;
            // Lowest point of the held parcel below the TCP with this orientation.
            let parcel = Isometry3::from_parts(Translation3::identity(), rot) * carried.grip;
            let h = carried.size / 2.0;
            let mut low: f64 = 0.0;
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        let corner = parcel * Point3::new(sx * h.x, sy * h.y, sz * h.z);
                        low = low.min(corner.z);
                    }
                }
            }
            let top = self.drop_top.translation.vector;
            let place_pose = Isometry3::from_parts(
                Translation3::new(top.x, top.y, top.z - low + p.place_clearance),
                rot,
            );
            let above = Translation3::new(0.0, 0.0, p.above_drop) * place_pose;
            for q_above in self
                .ik_sorted(&above, &q_lifted)
                .into_iter()
                .take(p.ik_attempts)
            {
                if !carrying.is_free(&q_above) {
                    continue;
                }
                if let Some(down) = self.straight(&q_above, &above, &place_pose, &placing) {
                    place = Some((q_above, down, place_pose));
                    break;
                }
            }
            if place.is_some() {
                break;
            }
        }
        let (q_above, down_line, place_pose) = place.ok_or(CandidateFailure::NoPlace)?;
        let q_place = *down_line.last().expect("at least one step");
        let transfer_checker = &carrying;
        let raw_t = self.rrt(
            transfer_checker,
            &q_lifted,
            &q_above,
            PickSegment::Transfer,
            deadline,
            rng,
        )?;

        // 5. Up and back to the scan pose (the parcel left on the table).
        let up_pose = Translation3::new(0.0, 0.0, p.approach_distance) * place_pose;
        let up_line = self
            .straight(&q_place, &place_pose, &up_pose, &empty_after)
            .ok_or(CandidateFailure::NoPath(
                PickSegment::Retreat,
                RrtError::StartInCollision,
            ))?;
        let q_up = *up_line.last().expect("at least one step");
        // Out of the sensors' view from the place pose on, the pick ends at the top of the
        // straight retreat (the next one starts from there), and the next scan may be taken
        // as soon as the parcel is let go.
        let ends_out_of_view = p.sensor_view.is_some_and(|view| {
            std::iter::once(&q_place)
                .chain(&up_line)
                .all(|q| !self.robot.reaches_into(q, &view, p.padding))
        });
        let raw_r = if ends_out_of_view {
            vec![q_up]
        } else {
            self.rrt(
                &empty_after,
                &q_up,
                &p.scan_pose,
                PickSegment::Retreat,
                deadline,
                rng,
            )?
        };
        let first_solution_s = t0.elapsed().as_secs_f64();

        // Shortcutting of the free-space parts (the straight parts are kept as they are).
        let raw_length = path_length(&raw_a) + path_length(&raw_t) + path_length(&raw_r);
        let mut a = raw_a;
        let mut t = raw_t;
        let mut r = raw_r;
        for (path, checker) in [
            (&mut a, approach_checker),
            (&mut t, transfer_checker),
            (&mut r, &empty_after),
        ] {
            shortcut(
                checker,
                path,
                p.shortcut_attempts,
                p.rrt.check_step,
                rng,
                deadline,
            );
        }
        let length = path_length(&a) + path_length(&t) + path_length(&r);
        let straight_len = |from: &Joints, line: &[Joints]| {
            let mut v = vec![*from];
            v.extend_from_slice(line);
            path_length(&v)
        };
        let straight_total = straight_len(&q_pre, &approach_line)
            + straight_len(&q_grasp, &lift_line)
            + straight_len(&q_above, &down_line)
            + straight_len(&q_place, &up_line);

        // Assemble: each segment starts at its first configuration. Each part (a free-space
        // path, a straight motion) is a run of its own, blended where the generator's blended
        // trajectory through it is free, checked as in its part of the plan
        // ([`crate::execution`]), else stopping at each of its waypoints (straight joint-space
        // lines).
        // Blended, the lift is checked as it was planned: moved out along the cup's axis also
        // as the largest parcel against the walls, straight up at its estimated sizes.
        let lift_out_validity = Both(&lifting, &holding_static);
        let lift_validity: &dyn StateValidity = if let Some((_, away)) = &lifting_away_checks {
            away
        } else if lifted_out {
            &lift_out_validity
        } else {
            &lifting
        };
        // The same checks as data, for a way back onto a part later.
        let transfer_world = if transfer_cleared {
            CheckWorld::Without(own.clone())
        } else {
            CheckWorld::Snapshot
        };
        let mut lift_checks = vec![
            (CheckWorld::Without(lift_skip.clone()), holding.query),
            (CheckWorld::Static, holding_walls.query),
        ];
        if lifted_out {
            lift_checks.push((CheckWorld::Static, holding_static.query));
        }
        let part_checks = vec![
            PartCheck(vec![(CheckWorld::Snapshot, approach_checker.query)]),
            PartCheck(vec![(CheckWorld::Without(own.clone()), touching.query)]),
            PartCheck(lift_checks),
            PartCheck(vec![(transfer_world.clone(), carrying.query)]),
            PartCheck(vec![(transfer_world, placing.query)]),
            PartCheck(vec![(CheckWorld::Snapshot, empty_after.query)]),
            PartCheck(vec![(CheckWorld::Snapshot, empty_after.query)]),
        ];
        let parts: [(PickSegment, Joints, &[Joints], &dyn StateValidity); 7] = [
            (PickSegment::Approach, a[0], &a, approach_checker),
            (PickSegment::Approach, q_pre, &approach_line, &touching),
            (PickSegment::Transfer, q_grasp, &lift_line, lift_validity),
            (PickSegment::Transfer, q_lifted, &t[1..], transfer_checker),
            (PickSegment::Transfer, q_above, &down_line, &placing),
            (PickSegment::Retreat, q_place, &up_line, &empty_after),
            (PickSegment::Retreat, q_up, &r[1..], &empty_after),
        ];
        // A stream lost on the way brakes the robot off the checked motion: past the stop it
        // slows down for, or on a blended run's tangent. That braking is checked without the
        // padding of the free-space parts (a fault may use up the margin, not reach the
        // obstacle; their paths, shortcut, pass obstacles at the padding's distance, and
        // every stop past a corner would enter it).
        let braking: [&dyn StateValidity; 7] = [
            &unpadded,
            &touching,
            lift_validity,
            &placing,
            &placing,
            &unpadded,
            &unpadded,
        ];
        // A straight motion's waypoints are `cartesian_step` apart: blended through all of
        // them the generator must be able to stop within each short step, so it crawls.
        // Every `thin`-th of them (and the last) is tried first, then every half as many
        // (slower: a run refused because a stop on the way would brake into a neighbour is
        // often free a little slower).
        let thin = (p.blend_spacing / p.cartesian_step).floor().max(1.0) as usize;
        let step = p.rrt.check_step;
        let mut wps: Vec<PlanWaypoint> = Vec::new();
        let mut waypoint_parts: Vec<usize> = Vec::new();
        let (mut blended, mut runs) = (0, 0);
        let mut push =
            |wps: &mut Vec<PlanWaypoint>, part: usize, seg: PickSegment, q: &Joints, stop: bool| {
                waypoint_parts.push(part);
                wps.push(PlanWaypoint {
                    position: *q,
                    segment: seg as u32,
                    stop: u32::from(stop),
                })
            };
        // (The parts are not merged into one run per segment: measured in the cell, a
        // generator killed mid-retreat then left the robot braked near the drop-off with
        // the resent path cutting into the table, and a lift blended into the transfer swings
        // the held parcel — only an estimate from the scan — sideways while it is still in
        // the container. The transfer blended onto the table saved 0.07 s of a pick in the
        // benchmark: not worth a part of its own.)
        for (k, (seg, from, run, validity)) in parts.into_iter().enumerate() {
            if run.is_empty() {
                // No way back to the scan pose (the pick ends out of the sensors' view).
                continue;
            }
            // The grasp and the place pose open their segments as a stop where the robot is.
            if k == 2 || k == 5 {
                push(&mut wps, k, seg, &from, true);
            }
            // A straight motion (parts 1, 2, 4, 5) stays near its line however sparsely it
            // is run.
            let line: Vec<Vector3<f64>> = std::iter::once(&from)
                .chain(run)
                .map(|q| self.robot.tcp(q).translation.vector)
                .collect();
            // The lift never sinks below the grasp: its check leaves out the boxes under the
            // parcel (lifted, it moves away from them), so a blended lift that dips presses
            // the parcel into what it stands on unseen (measured: off a wall 3.5 cm sideways
            // and 1 cm up, blended into the rise, the TCP sank 6 mm and the held parcel
            // pushed the one under it down; `kiste bench unload`, seeds 13 and 14).
            let lowest = if k == 2 {
                line[0].z - LIFT_SINK
            } else {
                f64::NEG_INFINITY
            };
            let near_line = NearLine {
                inner: validity,
                robot: &self.robot,
                line,
                tolerance: p.straight_tolerance,
                lowest,
            };
            let validity: &dyn StateValidity = if matches!(k, 1 | 2 | 4 | 5) {
                &near_line
            } else {
                validity
            };
            // A straight run that leaves its line is refused before its collision checks
            // (the generator's motion alone, the TCP against the line: a sparse try that
            // fails does so cheaply).
            let on_line = Checked(|q: &Joints| near_line.on_line(q));
            let anywhere = Checked(|_: &Joints| true);
            let straight = matches!(k, 1 | 2 | 4 | 5);
            let free = |from: &Joints, wps: &[Joints]| {
                (!straight
                    || p.execution
                        .blend_free_braking(&on_line, &anywhere, from, wps, step)
                        .unwrap_or(false))
                    && p.execution
                        .blend_free_braking(validity, braking[k], from, wps, step)
                        .unwrap_or(false)
            };
            let stoppable = |from: &Joints, wps: &[Joints]| {
                p.execution
                    .stops_free(braking[k], from, wps, step)
                    .unwrap_or(false)
            };
            // Free-space paths (parts 0, 3, 6) are blended through all their waypoints.
            let every = if matches!(k, 0 | 3 | 6) { 1 } else { thin };
            let lines = |from: &Joints, wps: &[Joints]| {
                std::iter::once(from)
                    .chain(wps)
                    .zip(wps)
                    .all(|(a, b)| validity.motion_free(a, b, step))
            };
            let mut pieces = run_pieces(&from, run, every, MAX_SPLITS, &free, &lines);
            // A piece that stops at each waypoint must be safe to stop anywhere, as a
            // blended one is: the driver's ramp brakes the robot past a waypoint it was
            // slowing down for. Where one would brake past a waypoint into an obstacle, the
            // line into it is split: the robot comes slower to each stop.
            let mut piece_start = from;
            for (chosen, blend) in &mut pieces {
                if !*blend {
                    let Some(safe) = safe_stops(&piece_start, chosen, STOP_SPLITS, &stoppable)
                    else {
                        tracing::debug!(
                            candidate = c.id,
                            part = k,
                            "a stream lost on a stop-at-each run brakes into an obstacle"
                        );
                        return Err(CandidateFailure::UnsafeStop(seg));
                    };
                    *chosen = safe;
                }
                piece_start = *chosen.last().unwrap_or(&piece_start);
            }
            blended += pieces.iter().filter(|(_, blend)| *blend).count();
            runs += pieces.len();
            for (chosen, blend) in &pieces {
                tracing::debug!(
                    candidate = c.id,
                    part = k,
                    waypoints = chosen.len(),
                    of = run.len(),
                    pieces = pieces.len(),
                    blend,
                    "run assembled"
                );
                for (i, q) in chosen.iter().enumerate() {
                    push(&mut wps, k, seg, q, !blend || i + 1 == chosen.len());
                }
            }
        }
        if wps.len() > p.max_waypoints {
            return Err(CandidateFailure::TooManyWaypoints(wps.len()));
        }
        // The straight joint-space moves (from a stop to a stop) once more against the static
        // cell (the exactly known walls and rims), empty gripper, at the check step: a last
        // guard on the assembly. (A blended run was checked as the generator runs it.)
        let bare = Checker {
            robot: &self.robot,
            world: &static_world,
            query: Query {
                tool_tip_clearance: p.tip_clearance,
                ..Query::default()
            },
        };
        for (i, w) in wps.windows(2).enumerate() {
            if w[0].stop == 0 || w[1].stop == 0 {
                continue;
            }
            if !bare.motion_free(&w[0].position, &w[1].position, p.rrt.check_step) {
                tracing::error!(
                    candidate = c.id,
                    "assembled plan hits the static cell between waypoints {i} and {}: {}",
                    i + 1,
                    self.explain_at(&w[1].position, &bare, &[])
                );
                return Err(CandidateFailure::NoPath(
                    PickSegment::from_u32(w[1].segment).unwrap_or(PickSegment::Approach),
                    RrtError::GoalInCollision,
                ));
            }
        }
        Ok(PickPlan {
            waypoints: wps,
            grasp: GraspCandidate {
                pose: kiste_scene::component::pose_to_msg(&grasp),
                ..*c
            },
            rank: 0,
            tried: 0,
            first_solution_s,
            planning_s: 0.0,
            raw_length: raw_length + straight_total,
            length: length + straight_total,
            held: carried,
            grasped_boxes: own.clone(),
            lift_cleared_boxes: lift_skip.clone(),
            lift_query: holding.query,
            transfer_query: placing.query,
            transfer_cleared,
            speed_scale: p.execution.speed_scale(),
            blended_runs: (blended, runs),
            part_checks,
            waypoint_parts,
            ends_out_of_view,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::{Rectangle, blended_pieces, first_preferred, run_pieces, safe_stops, thinned};

    #[test]
    fn the_first_preferred_item_else_the_first() {
        assert_eq!(first_preferred([1, 2, 3].into_iter(), |x| *x > 1), Some(2));
        assert_eq!(first_preferred([1, 2, 3].into_iter(), |x| *x > 5), Some(1));
        assert_eq!(first_preferred(std::iter::empty::<i32>(), |_| true), None);
    }

    #[test]
    fn the_smallest_rectangle_around_a_turned_one_is_that_one() {
        // A 30 x 20 cm rectangle turned by 0.3 rad about (0.1, -0.2).
        let (sin, cos) = 0.3f64.sin_cos();
        let corners: Vec<[f64; 2]> = [[-0.15, -0.1], [0.15, -0.1], [-0.15, 0.1], [0.15, 0.1]]
            .iter()
            .map(|c| {
                [
                    0.1 + cos * c[0] - sin * c[1],
                    -0.2 + sin * c[0] + cos * c[1],
                ]
            })
            .collect();
        let anywhere = ([-1.0; 2], [1.0; 2]);
        let r = Rectangle::smallest_around(&corners, anywhere);
        assert!((r.angle - 0.3).abs() < 0.01, "{r:?}");
        assert!((r.centre[0] - 0.1).abs() < 1e-9 && (r.centre[1] + 0.2).abs() < 1e-9);
        assert!((r.half[0] - 0.15).abs() < 1e-3 && (r.half[1] - 0.1).abs() < 1e-3);
        let aligned =
            Rectangle::smallest_around(&[[0.0, 0.0], [0.3, 0.0], [0.0, 0.2], [0.3, 0.2]], anywhere);
        assert!((aligned.half[0] - 0.15).abs() < 1e-9 && aligned.angle == 0.0);
    }

    #[test]
    fn the_smallest_rectangle_stays_within_its_bounds() {
        // The turned rectangle's corners cut off by a wall at x = 0.2 (a parcel's top in the
        // container's corner): the smallest rectangle around the cut corners, turned, reaches
        // beyond the wall; the one returned does not, and still holds every point.
        let (sin, cos) = 0.3f64.sin_cos();
        let wall = 0.2;
        let points: Vec<[f64; 2]> = [[-0.15, -0.1], [0.15, -0.1], [-0.15, 0.1], [0.15, 0.1]]
            .iter()
            .map(|c| {
                [
                    (0.1 + cos * c[0] - sin * c[1]).min(wall),
                    -0.2 + sin * c[0] + cos * c[1],
                ]
            })
            .collect();
        let reach_x = |r: &Rectangle| {
            let (sin, cos) = r.angle.sin_cos();
            r.centre[0] + r.half[0] * cos + r.half[1] * sin
        };
        let unbounded = Rectangle::smallest_around(&points, ([-1.0; 2], [1.0; 2]));
        assert!(reach_x(&unbounded) > wall + 0.01, "{unbounded:?}");
        let r = Rectangle::smallest_around(&points, ([-1.0; 2], [wall, 1.0]));
        assert!(reach_x(&r) <= wall + 1e-9, "{r:?}");
        for p in &points {
            let u = r.local(*p);
            assert!(
                u[0].abs() <= r.half[0] + 1e-9 && u[1].abs() <= r.half[1] + 1e-9,
                "{p:?} outside {r:?}"
            );
        }
    }

    #[test]
    fn a_run_that_cannot_be_blended_whole_is_blended_in_pieces_from_stops() {
        let run: Vec<[f64; 6]> = (1..=16)
            .map(|i| [i as f64, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        let start = [0.0; 6];
        let flatten = |pieces: &[(Vec<[f64; 6]>, bool)]| -> Vec<[f64; 6]> {
            pieces.iter().flat_map(|(w, _)| w.clone()).collect()
        };
        // Blendable only over at most 4 waypoints: four pieces of four, each from the stop
        // that ends the one before.
        let short = |_: &[f64; 6], w: &[[f64; 6]]| w.len() <= 4;
        let pieces = blended_pieces(&start, &run, 1, 3, &short);
        assert_eq!(pieces.len(), 4);
        assert!(pieces.iter().all(|(w, blend)| *blend && w.len() == 4));
        assert_eq!(flatten(&pieces), run);
        // Thinned first: every 5th waypoint and the last, blended in one piece.
        let pieces = blended_pieces(&start, &run, 5, 3, &short);
        assert_eq!(pieces.len(), 1);
        assert_eq!(pieces[0].0, vec![run[4], run[9], run[14], run[15]]);
        // A piece may only start from a stop at waypoint 8 or later: the first half stops
        // at each waypoint once the splits are used up, the second is blended.
        let late = |from: &[f64; 6], _: &[[f64; 6]]| from[0] >= 8.0;
        let pieces = blended_pieces(&start, &run, 1, 1, &late);
        assert_eq!(
            pieces,
            vec![(run[..8].to_vec(), false), (run[8..].to_vec(), true)]
        );
        // Never free: every waypoint a stop, none left out.
        let never = |_: &[f64; 6], _: &[[f64; 6]]| false;
        let pieces = blended_pieces(&start, &run, 5, 3, &never);
        assert!(pieces.iter().all(|(_, blend)| !blend));
        assert_eq!(flatten(&pieces), run);
        // ... unless the straight lines between fewer of them are free: a line may span at
        // most 2 waypoints, so every 2nd waypoint is a stop.
        let span = |from: &[f64; 6], w: &[[f64; 6]]| {
            std::iter::once(from)
                .chain(w)
                .zip(w)
                .all(|(a, b)| b[0] - a[0] <= 2.0)
        };
        let pieces = run_pieces(&start, &run, 5, 3, &never, &span);
        assert_eq!(pieces.len(), 1);
        assert!(!pieces[0].1);
        assert_eq!(pieces[0].0, thinned(&run, 2));
        // Where some pieces blend, the others are thinned from the stop before them.
        let pieces = run_pieces(&start, &run, 4, 1, &late, &span);
        assert_eq!(
            pieces,
            vec![
                (thinned(&run[..8], 2), false),
                (thinned(&run[8..], 4), true)
            ]
        );
    }

    #[test]
    fn lines_unsafe_to_stop_on_are_halved_until_they_are() {
        // A stop on a line brakes the robot 0.1 of the line's length past its end (faster
        // on a longer line); axis 1 may not pass 1.02.
        let stoppable = |from: &[f64; 6], wps: &[[f64; 6]]| {
            let mut at = from[0];
            wps.iter().all(|b| {
                let past = b[0] + 0.1 * (b[0] - at);
                at = b[0];
                past <= 1.02
            })
        };
        let q = |a1: f64| [a1, 0.0, 0.0, 0.0, 0.0, 0.0];
        let from = q(0.0);
        // To 0.5 and on to 1.0: the second line (0.5 long) brakes to 1.05; its last half
        // (0.25) to 1.025, its last quarter to 1.0125: split twice.
        let safe = safe_stops(&from, &[q(0.5), q(1.0)], 3, &stoppable).unwrap();
        let a1: Vec<f64> = safe.iter().map(|w| w[0]).collect();
        assert_eq!(a1, [0.5, 0.75, 0.875, 1.0]);
        // Already safe: unchanged.
        assert_eq!(
            safe_stops(&from, &[q(0.9)], 3, &stoppable).unwrap(),
            [q(0.9)]
        );
        // Not safe even at an eighth of the line.
        assert!(safe_stops(&from, &[q(1.02)], 3, &stoppable).is_none());
    }

    #[test]
    fn a_rectangle_cut_away_from_a_box_keeps_its_largest_part_and_the_point() {
        // 30 x 20 cm around the origin; a box over its +x, +y corner (4 x 6 cm inside it).
        let r = Rectangle::aligned([-0.15, -0.1], [0.15, 0.1]);
        let (lo, hi) = ([0.11, 0.04], [0.2, 0.2]);
        assert!(r.overlaps(0.0, lo, hi));
        assert!(!r.overlaps(0.05, lo, hi), "shrunk by 5 cm it stays clear");
        // Cutting x leaves 26 x 20 cm, cutting y 30 x 14 cm: x is cut.
        let cut = r.cut_away(0.0, lo, hi, [0.0, 0.0], 0.02).unwrap();
        assert!((cut.half[0] - 0.13).abs() < 1e-9 && (cut.half[1] - 0.1).abs() < 1e-9);
        assert!((cut.centre[0] + 0.02).abs() < 1e-9 && cut.centre[1].abs() < 1e-9);
        assert!(!cut.overlaps(0.0, lo, hi));
        // The point at x 0.12 cannot stay on the x cut's side: y is cut.
        let cut = r.cut_away(0.0, lo, hi, [0.12, -0.05], 0.02).unwrap();
        assert!((cut.half[0] - 0.15).abs() < 1e-9 && (cut.half[1] - 0.07).abs() < 1e-9);
        // With a shrink, the cut side lies that far beyond the box, so the shrunk rectangle
        // ends at it.
        let cut = r.cut_away(0.01, lo, hi, [0.0, 0.0], 0.02).unwrap();
        assert!((cut.half[0] - 0.135).abs() < 1e-9, "{cut:?}");
        assert!(!cut.overlaps(0.01, lo, hi) && cut.overlaps(0.0, lo, hi));
        // A box around the point leaves nothing to cut.
        assert!(
            r.cut_away(0.0, [-0.01, -0.2], [0.01, 0.2], [0.0, 0.0], 0.02)
                .is_none()
        );
        // A turned rectangle is cut along its own sides.
        let t = Rectangle { angle: 0.3, ..r };
        let (lo, hi) = ([0.12, -0.01], [0.3, 0.01]);
        assert!(t.overlaps(0.0, lo, hi));
        let cut = t.cut_away(0.0, lo, hi, [0.0, 0.0], 0.02).unwrap();
        assert_eq!(cut.angle, 0.3);
        assert!(!cut.overlaps(0.0, lo, hi) && cut.half[0] < 0.15, "{cut:?}");
    }
}
