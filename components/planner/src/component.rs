//! The `planner` component: [`PickPlanner`] on ports.
//!
//! - `request` (in, [`PlanRequest`], from the sequencer): wakes the component; one answer per
//!   `request_id`.
//! - `grasps` (in, [`GraspListHeader`] + `[GraspCandidate]`, the strategy's ranked list).
//! - `snapshot` (in, [`CollisionSnapshotHeader`] + `[CollisionBox]`, from the collision
//!   model): applied to the planner's own collision world as it arrives (checks run in this
//!   process, no IPC per check).
//! - `plan` (out, [`PickPlanHeader`] + `[PlanWaypoint]`): the answer, `request_id` echoed.
//!
//! A request waits (at most `wait_s`) until a grasp list with `cloud_sequence` ≥ the
//! request's and a snapshot with `version` ≥ the request's (any if 0) have arrived; then it is
//! planned inside one `update` within its `budget_s` (capped at `max_budget_s`), so the
//! component never blocks longer than that.
//!
//! A request of kind `Reconnect` asks for the way from where the robot stopped back to a
//! waypoint of a plan it was following: the handler keeps its last plans with the snapshot
//! each was made with and checks the way as that waypoint's part was checked
//! ([`PickPlanner::reconnect`]).

use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use kiste_collision_model::{Aabb, ToolConfig};
use kiste_interfaces::picking::{
    CollisionBox, CollisionSnapshotHeader, GraspCandidate, GraspListHeader, PickPlanHeader,
    PickSegment, PlanKind, PlanRequest, PlanStatus, PlanWaypoint,
};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Ports, Read, SliceInput,
    SliceOutput,
};
use kiste_robot_model::Joints;
use nalgebra::Point3;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::execution::ExecutionConfig;
use crate::path::path_length;
use crate::pick::{PickParams, PickPlan, PickPlanner, ReconnectFailure, Rejoin};
use crate::rrt::RrtParams;

/// Configuration of the `planner` component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// The cell file (static geometry, nominal container, drop-off table).
    pub cell: String,
    /// A URDF of the arm (its limits sidecar beside it); empty = the built-in KR 150.
    pub robot: String,
    /// The gripper as a collision body (TCP and cylinders), default the suction cup 60.
    pub gripper: ToolConfig,
    /// Pre-grasp distance back along the grasp's −z, and the straight retreat after placing
    /// (m).
    pub approach_distance: f64,
    /// Longest pre-grasp distance tried when the shorter ones (multiples of
    /// `approach_distance`) are blocked; 0 = only `approach_distance` (m).
    pub max_approach_distance: f64,
    /// Straight lift after gripping: the TCP ends this far above the grasp (m).
    pub lift_height: f64,
    /// Where reachable and free, the lift goes on until a parcel `parcel_height` deep below
    /// the grasp clears the container's rim by this much (m); `None`: `lift_height` only.
    pub rim_clearance: Option<f64>,
    /// First part of the lift back out along the cup's axis, then straight up (m).
    pub lift_out: f64,
    /// A box above the grasped face's plane this close to its flat top refuses the lift (m).
    pub lift_guard: f64,
    /// Only boxes at least this high above the face's plane refuse the lift (m; `None`: any
    /// above `surface_tolerance`): lower ones stand beside the parcel, none can lie on it.
    pub resting_height: Option<f64>,
    /// Neighbours reaching this far over the held parcel's edge are pushed aside by the
    /// lift, not obstacles to it (m).
    pub push_margin: f64,
    /// Height of the transfer's goal above the place pose (m).
    pub above_drop: f64,
    /// Gap between the held parcel and the drop-off table at the place pose (m).
    pub place_clearance: f64,
    /// Cartesian interpolation step of straight motions (m).
    pub cartesian_step: f64,
    /// Spacing of the waypoints a straight motion is first tried blended with (m).
    pub blend_spacing: f64,
    /// How far the TCP may leave a straight motion's line where it runs through fewer of its
    /// waypoints (m).
    pub straight_tolerance: f64,
    /// Largest joint change per Cartesian step before a straight motion is refused (rad).
    pub max_joint_jump: f64,
    /// How far the cup may press into the grasped surface (m).
    pub tip_clearance: f64,
    /// An operator's grasp is also tried with the cup's axis tilted this much where the
    /// approach along the face normal is blocked (rad; 0: not).
    pub operator_tilt: f64,
    /// Safety distance on free-space motions (m).
    pub padding: f64,
    /// Held parcel size when the snapshot shows nothing under the cup (m).
    pub default_parcel_size: [f64; 3],
    /// Largest footprint of a held-parcel estimate (m).
    pub max_parcel_footprint: [f64; 2],
    /// Smallest footprint of a held-parcel estimate around the grasp point (m).
    pub min_parcel_footprint: [f64; 2],
    /// Height of the held-parcel estimate (m).
    pub parcel_height: f64,
    /// Depth of the held parcel below the grasped face checked on the straight lift (m).
    pub lift_depth: f64,
    /// Flat-top tolerance of the footprint estimate (m).
    pub surface_tolerance: f64,
    /// Where every pick ends (rad) unless `sensor_view` lets it end earlier; the sequencer's
    /// scan pose.
    pub scan_pose: Joints,
    /// The volume the fixed sensors look through at the container, an axis-aligned box in the
    /// world frame: a pick whose straight retreat from the place pose leaves the robot out
    /// of it ends there (the header's `ends_out_of_view`), and the sequencer scans there
    /// instead of going back to the scan pose first. `None` (default): every pick ends at
    /// the scan pose, as a camera on the flange needs.
    pub sensor_view: Option<ViewBox>,
    /// RRT-Connect edge length (rad).
    pub extend_step: f64,
    /// Collision-check resolution along joint-space edges (rad, largest single joint).
    pub check_step: f64,
    /// RRT-Connect rounds per free-space segment.
    pub max_iterations: usize,
    /// Random shortcut attempts per free-space segment.
    pub shortcut_attempts: usize,
    /// IK solutions tried per pose.
    pub ik_attempts: usize,
    /// Capacity of the `plan` slice and most waypoints of a plan.
    pub max_waypoints: usize,
    /// Upper bound on a request's `budget_s` (s).
    pub max_budget_s: f64,
    /// How long a request waits for a new-enough grasp list and snapshot (s).
    pub wait_s: f64,
    /// Seed of the planner's random sampling (re-seeded per request with the request id, so
    /// a request's answer does not depend on what was planned before).
    pub seed: u64,
    /// The motion generator the plans' blended runs are checked against (its cycle time and
    /// limits) and the speed scale the plans run at ([`crate::execution`]).
    pub execution: ExecutionConfig,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        let p = PickParams::default();
        PlannerConfig {
            cell: "configs/cells/reference-cell.ron".into(),
            robot: String::new(),
            gripper: ToolConfig::default(),
            approach_distance: p.approach_distance,
            max_approach_distance: p.max_approach_distance,
            lift_height: p.lift_height,
            rim_clearance: p.rim_clearance,
            lift_out: p.lift_out,
            lift_guard: p.lift_guard,
            resting_height: p.resting_height,
            push_margin: p.push_margin,
            above_drop: p.above_drop,
            place_clearance: p.place_clearance,
            cartesian_step: p.cartesian_step,
            blend_spacing: p.blend_spacing,
            straight_tolerance: p.straight_tolerance,
            max_joint_jump: p.max_joint_jump,
            tip_clearance: p.tip_clearance,
            operator_tilt: p.operator_tilt,
            padding: p.padding,
            default_parcel_size: p.default_parcel_size,
            max_parcel_footprint: p.max_parcel_footprint,
            min_parcel_footprint: p.min_parcel_footprint,
            parcel_height: p.parcel_height,
            lift_depth: p.lift_depth,
            surface_tolerance: p.surface_tolerance,
            scan_pose: p.scan_pose,
            sensor_view: None,
            extend_step: p.rrt.extend_step,
            check_step: p.rrt.check_step,
            max_iterations: p.rrt.max_iterations,
            shortcut_attempts: p.shortcut_attempts,
            ik_attempts: p.ik_attempts,
            max_waypoints: p.max_waypoints,
            max_budget_s: 10.0,
            wait_s: 5.0,
            seed: 1,
            execution: ExecutionConfig::default(),
        }
    }
}

impl PlannerConfig {
    /// The pick planner this config describes: the cell file, the robot (the KR 150 unless
    /// `robot` names a model), the gripper and the planning parameters, checked as the
    /// component's `configure` checks them (the scan pose within the limits and out of
    /// `sensor_view`). Tools such as `kiste bench reach` build the deployed planner with it.
    pub fn planner(&self) -> Result<PickPlanner, String> {
        let desc = kiste_scene::CellDescription::load(Path::new(&self.cell))
            .map_err(|e| format!("cell: {e}"))?;
        let tool = self.gripper.build("gripper").map_err(|e| e.to_string())?;
        let params = self
            .params()
            .map_err(|e| format!("{}: {}", e.field, e.message))?;
        let planner = if self.robot.is_empty() {
            PickPlanner::for_cell(&desc, tool, params)
        } else {
            let model = kiste_robot_model::RobotModel::load(&self.robot)
                .map_err(|e| format!("robot: {e}"))?;
            PickPlanner::for_cell_with_model(&desc, model, tool, params)
        }
        .map_err(|e| format!("planner: {e}"))?;
        if !planner.within_limits(&self.scan_pose) {
            return Err("scan_pose is outside the robot's joint limits".into());
        }
        if let Some(view) = &planner.params().sensor_view
            && planner
                .robot()
                .reaches_into(&self.scan_pose, view, planner.params().padding)
        {
            return Err(
                "scan_pose: the robot reaches into sensor_view there (the scans would see it)"
                    .into(),
            );
        }
        Ok(planner)
    }

    /// The planning parameters of this config (reads the execution model's limits files, if
    /// any); the error names the field.
    pub fn params(&self) -> Result<PickParams, ConfigError> {
        let execution = self
            .execution
            .model()
            .map_err(|(field, reason)| ConfigError::new(field, reason))?;
        Ok(PickParams {
            approach_distance: self.approach_distance,
            max_approach_distance: self.max_approach_distance,
            lift_height: self.lift_height,
            rim_clearance: self.rim_clearance,
            lift_out: self.lift_out,
            lift_guard: self.lift_guard,
            resting_height: self.resting_height,
            push_margin: self.push_margin,
            above_drop: self.above_drop,
            place_clearance: self.place_clearance,
            cartesian_step: self.cartesian_step,
            blend_spacing: self.blend_spacing,
            straight_tolerance: self.straight_tolerance,
            max_joint_jump: self.max_joint_jump,
            tip_clearance: self.tip_clearance,
            operator_tilt: self.operator_tilt,
            padding: self.padding,
            default_parcel_size: self.default_parcel_size,
            max_parcel_footprint: self.max_parcel_footprint,
            min_parcel_footprint: self.min_parcel_footprint,
            parcel_height: self.parcel_height,
            lift_depth: self.lift_depth,
            surface_tolerance: self.surface_tolerance,
            // Set from every snapshot's header (the collision model's own).
            snapshot_margin: 0.0,
            wall_clearance: 0.0,
            scan_pose: self.scan_pose,
            sensor_view: self
                .sensor_view
                .map(|v| Aabb::new(Point3::from(v.min), Point3::from(v.max))),
            rrt: RrtParams {
                extend_step: self.extend_step,
                check_step: self.check_step,
                max_iterations: self.max_iterations,
            },
            shortcut_attempts: self.shortcut_attempts,
            ik_attempts: self.ik_attempts,
            max_waypoints: self.max_waypoints,
            execution,
        })
    }

    /// Checks every value; errors name the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(
                    name,
                    format!("{v} must be finite and > 0"),
                ))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(
                    name,
                    format!("{v} must be finite and >= 0"),
                ))
            }
        };
        if self.cell.is_empty() {
            return Err(ConfigError::new("cell", "a cell file is required"));
        }
        self.params()?;
        self.gripper
            .build("gripper")
            .map_err(|e| ConfigError::new("gripper", e.to_string()))?;
        positive("approach_distance", self.approach_distance)?;
        non_negative("max_approach_distance", self.max_approach_distance)?;
        positive("lift_height", self.lift_height)?;
        if let Some(c) = self.rim_clearance {
            non_negative("rim_clearance", c)?;
        }
        non_negative("lift_out", self.lift_out)?;
        non_negative("lift_guard", self.lift_guard)?;
        if let Some(h) = self.resting_height {
            positive("resting_height", h)?;
        }
        non_negative("push_margin", self.push_margin)?;
        non_negative("above_drop", self.above_drop)?;
        non_negative("place_clearance", self.place_clearance)?;
        positive("cartesian_step", self.cartesian_step)?;
        positive("blend_spacing", self.blend_spacing)?;
        positive("straight_tolerance", self.straight_tolerance)?;
        positive("max_joint_jump", self.max_joint_jump)?;
        non_negative("tip_clearance", self.tip_clearance)?;
        if !(0.0..=0.5).contains(&self.operator_tilt) {
            return Err(ConfigError::new("operator_tilt", "must be in 0..=0.5 rad"));
        }
        non_negative("padding", self.padding)?;
        for (i, v) in self.default_parcel_size.iter().enumerate() {
            positive(&format!("default_parcel_size[{i}]"), *v)?;
        }
        for (i, v) in self.max_parcel_footprint.iter().enumerate() {
            positive(&format!("max_parcel_footprint[{i}]"), *v)?;
        }
        for (i, v) in self.min_parcel_footprint.iter().enumerate() {
            non_negative(&format!("min_parcel_footprint[{i}]"), *v)?;
            if *v > self.max_parcel_footprint[i] {
                return Err(ConfigError::new(
                    format!("min_parcel_footprint[{i}]"),
                    format!("{v} exceeds max_parcel_footprint[{i}]"),
                ));
            }
        }
        positive("parcel_height", self.parcel_height)?;
        positive("lift_depth", self.lift_depth)?;
        positive("surface_tolerance", self.surface_tolerance)?;
        for (i, v) in self.scan_pose.iter().enumerate() {
            if !v.is_finite() {
                return Err(ConfigError::new(
                    format!("scan_pose[{i}]"),
                    "must be finite",
                ));
            }
        }
        if let Some(view) = &self.sensor_view {
            for i in 0..3 {
                let (lo, hi) = (view.min[i], view.max[i]);
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(ConfigError::new(
                        format!("sensor_view.max[{i}]"),
                        format!("{hi} must be finite and above min[{i}] ({lo})"),
                    ));
                }
            }
        }
        positive("extend_step", self.extend_step)?;
        positive("check_step", self.check_step)?;
        if self.check_step > self.extend_step {
            return Err(ConfigError::new(
                "check_step",
                format!(
                    "{} must not exceed extend_step ({})",
                    self.check_step, self.extend_step
                ),
            ));
        }
        if self.max_iterations == 0 {
            return Err(ConfigError::new("max_iterations", "must be > 0"));
        }
        if self.ik_attempts == 0 {
            return Err(ConfigError::new("ik_attempts", "must be > 0"));
        }
        if self.max_waypoints < 8 {
            return Err(ConfigError::new(
                "max_waypoints",
                "must be >= 8 (a pick has three segments of straight and free motions)",
            ));
        }
        positive("max_budget_s", self.max_budget_s)?;
        non_negative("wait_s", self.wait_s)?;
        Ok(())
    }
}

/// An axis-aligned box in the world frame (m), e.g. `(min: (0.9, -0.9, 0.0), max: (3.4, 0.9,
/// 3.0))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewBox {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

/// The request handling of the component without ports: the newest grasp list and snapshot,
/// and the decision for a request (wait, refuse, or plan). Tests and tools drive it directly.
pub struct RequestHandler {
    planner: PickPlanner,
    list: Option<(GraspListHeader, Vec<GraspCandidate>)>,
    snapshot_version: Option<u64>,
    /// The snapshot applied last (shared with the plans made with it).
    snapshot: Option<Arc<Snapshot>>,
    /// The last plans handed out, newest last: a way back onto one is checked as it was.
    recent: VecDeque<StoredPlan>,
    max_budget_s: f64,
    wait_s: f64,
    seed: u64,
}

/// A snapshot sample as applied.
struct Snapshot {
    header: CollisionSnapshotHeader,
    boxes: Vec<CollisionBox>,
}

/// A plan handed out, with the snapshot it was made with.
struct StoredPlan {
    request_id: u64,
    plan: PickPlan,
    snapshot: Option<Arc<Snapshot>>,
}

/// Plans kept for reconnection (the one being run and the one before it).
const KEPT_PLANS: usize = 2;

impl RequestHandler {
    /// A handler planning with `planner`; budgets capped at `max_budget_s`, requests wait at
    /// most `wait_s` for their grasp list and snapshot.
    pub fn new(planner: PickPlanner, max_budget_s: f64, wait_s: f64, seed: u64) -> Self {
        RequestHandler {
            planner,
            list: None,
            snapshot_version: None,
            snapshot: None,
            recent: VecDeque::new(),
            max_budget_s,
            wait_s,
            seed,
        }
    }

    /// The planner.
    pub fn planner(&self) -> &PickPlanner {
        &self.planner
    }

    /// Applies a received snapshot (validated; a bad one is refused and the old one kept).
    pub fn set_snapshot(
        &mut self,
        header: &CollisionSnapshotHeader,
        boxes: &[CollisionBox],
    ) -> Result<(), kiste_collision_model::CollisionError> {
        self.planner.set_snapshot(header, boxes)?;
        self.snapshot_version = Some(header.version);
        self.snapshot = Some(Arc::new(Snapshot {
            header: *header,
            boxes: boxes.to_vec(),
        }));
        Ok(())
    }

    /// Keeps a received ranked grasp list.
    pub fn set_grasps(&mut self, header: &GraspListHeader, candidates: &[GraspCandidate]) {
        self.list = Some((*header, candidates.to_vec()));
    }

    /// The answer to `req` after it waited `waited_s`: `None` to keep waiting for a grasp
    /// list or snapshot new enough, otherwise the plan header (status, `request_id` echoed)
    /// and its waypoints.
    pub fn handle(
        &mut self,
        req: &PlanRequest,
        waited_s: f64,
    ) -> Option<(PickPlanHeader, Vec<PlanWaypoint>)> {
        match PlanKind::from_u32(req.kind) {
            Some(PlanKind::Pick) => self.pick(req, waited_s),
            Some(PlanKind::Reconnect) => Some(self.reconnect(req)),
            None => Some(self.answer(
                req,
                PlanStatus::BadRequest,
                PickPlanHeader::default(),
                vec![],
            )),
        }
    }

    fn answer(
        &self,
        req: &PlanRequest,
        status: PlanStatus,
        h: PickPlanHeader,
        w: Vec<PlanWaypoint>,
    ) -> (PickPlanHeader, Vec<PlanWaypoint>) {
        (
            PickPlanHeader {
                stamp_ns: kiste_realtime::time::monotonic_ns(),
                request_id: req.request_id,
                status: status as u32,
                waypoints: w.len() as u32,
                snapshot_version: self.snapshot_version.unwrap_or(0),
                ..h
            },
            w,
        )
    }

    /// A way back onto the path of `req.plan_request_id`'s plan (see the module docs).
    fn reconnect(&mut self, req: &PlanRequest) -> (PickPlanHeader, Vec<PlanWaypoint>) {
        let t0 = Instant::now();
        let none = PickPlanHeader::default();
        let segment = PickSegment::from_u32(req.segment);
        let budget_ok = req.budget_s.is_finite() && req.budget_s > 0.0;
        let (Some(segment), true, true, true) = (
            segment,
            budget_ok,
            self.planner.within_limits(&req.start),
            self.planner.within_limits(&req.goal),
        ) else {
            return self.answer(req, PlanStatus::BadRequest, none, Vec::new());
        };
        let stored = (req.plan_request_id != 0)
            .then(|| {
                self.recent
                    .iter()
                    .position(|p| p.request_id == req.plan_request_id)
            })
            .flatten();
        let budget = req.budget_s.min(self.max_budget_s);
        let deadline = Instant::now() + Duration::from_secs_f64(budget);
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ req.request_id);
        // A plan not kept here (the planner restarted) is made again for the grasp the
        // request carries, against the newest snapshot (the one it was made with, unless the
        // cell scanned since): the held parcel is known from it again.
        let remade = if req.plan_request_id != 0 && stored.is_none() && req.grasp_given == 1 {
            let scan = self.planner.params().scan_pose;
            match self.planner.plan(&scan, &[req.grasp], deadline, &mut rng) {
                Ok(plan) => {
                    tracing::warn!(
                        request = req.request_id,
                        plan = req.plan_request_id,
                        "reconnection to a plan not kept here (the planner restarted?): made \
                         again for its grasp, checked with every check of the segment"
                    );
                    Some(plan)
                }
                Err(f) => {
                    tracing::warn!(
                        request = req.request_id,
                        plan = req.plan_request_id,
                        reasons = ?f.reasons,
                        "reconnection to a plan not kept here: not made again for its grasp"
                    );
                    None
                }
            }
        } else {
            None
        };
        if req.plan_request_id != 0 && stored.is_none() && remade.is_none() {
            tracing::warn!(
                request = req.request_id,
                plan = req.plan_request_id,
                "reconnection to a plan not kept here (the planner restarted?): checked with \
                 the empty gripper against the newest snapshot"
            );
            if segment == PickSegment::Transfer {
                // Carrying: the held parcel is only known from its plan.
                return self.answer(req, PlanStatus::NoPath, none, Vec::new());
            }
        }
        // The plan's indices refer to the snapshot it was made with.
        let current = self.snapshot.clone();
        let planned_with = stored.and_then(|i| self.recent[i].snapshot.clone());
        let swap = match (&planned_with, &current) {
            (Some(a), Some(b)) => !Arc::ptr_eq(a, b),
            (Some(_), None) => true,
            _ => false,
        };
        if swap && let Some(s) = &planned_with {
            // Applied before, so valid.
            let _ = self.planner.set_snapshot(&s.header, &s.boxes);
        }
        let rejoin = match (stored, &remade) {
            (Some(i), _) => Rejoin::Plan(&self.recent[i].plan),
            (None, Some(plan)) => Rejoin::Remade(plan),
            (None, None) => Rejoin::Nothing,
        };
        let result = self
            .planner
            .reconnect(rejoin, &req.start, &req.goal, segment, deadline, &mut rng);
        if swap && let Some(s) = &current {
            let _ = self.planner.set_snapshot(&s.header, &s.boxes);
        }
        let planning_s = t0.elapsed().as_secs_f64();
        match result {
            Ok(path) => {
                let mut full = vec![req.start];
                full.extend_from_slice(&path);
                let length = path_length(&full);
                let wps = path
                    .iter()
                    .map(|q| PlanWaypoint {
                        position: *q,
                        segment: segment as u32,
                        stop: 1,
                    })
                    .collect();
                let h = PickPlanHeader {
                    planning_s,
                    raw_length: length,
                    length,
                    speed_scale: 1.0,
                    ..none
                };
                self.answer(req, PlanStatus::Ok, h, wps)
            }
            Err(f) => {
                tracing::warn!(
                    request = req.request_id,
                    plan = req.plan_request_id,
                    "no way back onto the path: {f:?}"
                );
                let status = if f == ReconnectFailure::StartInCollision {
                    PlanStatus::StartInCollision
                } else {
                    PlanStatus::NoPath
                };
                let h = PickPlanHeader { planning_s, ..none };
                self.answer(req, status, h, Vec::new())
            }
        }
    }

    fn pick(
        &mut self,
        req: &PlanRequest,
        waited_s: f64,
    ) -> Option<(PickPlanHeader, Vec<PlanWaypoint>)> {
        let none = PickPlanHeader::default();
        let list_ok = req.grasp_given == 1
            || self
                .list
                .as_ref()
                .is_some_and(|(h, _)| h.cloud_sequence >= req.cloud_sequence);
        let snap_ok = self
            .snapshot_version
            .is_some_and(|v| v >= req.snapshot_version);
        if !(list_ok && snap_ok) {
            if waited_s < self.wait_s {
                return None;
            }
            return Some(self.answer(req, PlanStatus::NoSnapshot, none, Vec::new()));
        }
        if !(req.budget_s.is_finite() && req.budget_s > 0.0) {
            return Some(self.answer(req, PlanStatus::BadRequest, none, Vec::new()));
        }
        let budget = req.budget_s.min(self.max_budget_s);
        if !self.planner.within_limits(&req.start) {
            return Some(self.answer(req, PlanStatus::BadRequest, none, Vec::new()));
        }
        if !self.planner.start_free(&req.start) {
            return Some(self.answer(req, PlanStatus::StartInCollision, none, Vec::new()));
        }
        let (candidates, cloud_sequence): (Vec<GraspCandidate>, u64) = if req.grasp_given == 1 {
            (vec![req.grasp], req.cloud_sequence)
        } else {
            let (h, list) = self.list.as_ref()?;
            (
                list.iter().skip(req.skip as usize).copied().collect(),
                h.cloud_sequence,
            )
        };
        let base = PickPlanHeader {
            cloud_sequence,
            ..none
        };
        if candidates.is_empty() {
            return Some(self.answer(req, PlanStatus::NoCandidates, base, Vec::new()));
        }
        let deadline = Instant::now() + Duration::from_secs_f64(budget);
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ req.request_id);
        let planned = if req.grasp_given == 1 {
            self.planner
                .plan_given(&req.start, &req.grasp, deadline, &mut rng)
        } else {
            self.planner
                .plan(&req.start, &candidates, deadline, &mut rng)
        };
        match planned {
            Ok(plan) => {
                tracing::info!(
                    request = req.request_id,
                    "{} of {} runs blended, the others stop at each waypoint",
                    plan.blended_runs.0,
                    plan.blended_runs.1
                );
                let h = PickPlanHeader {
                    grasp: plan.grasp,
                    rank: plan.rank as u32,
                    tried: plan.tried as u32,
                    ends_out_of_view: u32::from(plan.ends_out_of_view),
                    planning_s: plan.planning_s,
                    raw_length: plan.raw_length,
                    length: plan.length,
                    speed_scale: plan.speed_scale,
                    ..base
                };
                let waypoints = plan.waypoints.clone();
                if self.recent.len() >= KEPT_PLANS {
                    self.recent.pop_front();
                }
                self.recent.push_back(StoredPlan {
                    request_id: req.request_id,
                    plan,
                    snapshot: self.snapshot.clone(),
                });
                Some(self.answer(req, PlanStatus::Ok, h, waypoints))
            }
            Err(f) => {
                tracing::warn!(request = req.request_id, reasons = ?f.reasons, "no pick plan");
                let h = PickPlanHeader {
                    tried: f.tried as u32,
                    planning_s: f.planning_s,
                    ..base
                };
                Some(self.answer(req, PlanStatus::NoPath, h, Vec::new()))
            }
        }
    }
}

/// The `planner` component (see the module docs).
pub struct PlannerComponent {
    config: PlannerConfig,
    request: Input<PlanRequest>,
    grasps: SliceInput<GraspListHeader, GraspCandidate>,
    snapshot: SliceInput<CollisionSnapshotHeader, CollisionBox>,
    plan: SliceOutput<PickPlanHeader, PlanWaypoint>,
    handler: Option<RequestHandler>,
    pending: Option<(PlanRequest, Instant)>,
    last_answered: u64,
}

impl Component for PlannerComponent {
    const TYPE: &'static str = "planner";
    const SUMMARY: &'static str = "plans picks (approach along the grasp normal, lift, transfer to the drop-off, return) for the ranked grasps with RRT-Connect and shortcutting against the newest collision snapshot";
    type Config = PlannerConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["request".into(), "grasps".into(), "snapshot".into()],
            timeout_ms: Some(50.0),
        }
    }

    fn check_config(config: &PlannerConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn new(ports: &mut Ports, config: PlannerConfig) -> Result<Self, ComponentError> {
        Ok(PlannerComponent {
            request: ports.input("request")?,
            grasps: ports.slice_input("grasps")?,
            snapshot: ports.slice_input("snapshot")?,
            plan: ports.slice_output("plan", config.max_waypoints.max(1))?,
            config,
            handler: None,
            pending: None,
            last_answered: 0,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let planner = self.config.planner().map_err(ComponentError::new)?;
        self.handler = Some(RequestHandler::new(
            planner,
            self.config.max_budget_s,
            self.config.wait_s,
            self.config.seed,
        ));
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.plan.update_connections();
        Ok(())
    }

    fn update(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let Some(handler) = self.handler.as_mut() else {
            return Err(ComponentError::new("planner not configured"));
        };
        if let Read::New(m) = self.snapshot.read() {
            if let Err(e) = handler.set_snapshot(m.header, m.data) {
                tracing::warn!("snapshot {} ignored: {e}", m.header.version);
            } else {
                let p = &m.header.container_pose;
                tracing::debug!(
                    version = m.header.version,
                    margin = m.header.margin,
                    wall_clearance = m.header.wall_clearance,
                    "snapshot applied, container at ({:.4}, {:.4}, {:.4}) q ({:.4}, {:.4}, {:.4}, {:.4})",
                    p.x,
                    p.y,
                    p.z,
                    p.qx,
                    p.qy,
                    p.qz,
                    p.qw
                );
            }
        }
        if let Read::New(m) = self.grasps.read() {
            handler.set_grasps(m.header, m.data);
        }
        if let Read::New(r) = self.request.read() {
            let r = *r;
            if r.request_id != 0 && r.request_id != self.last_answered {
                // A newer request replaces a waiting one.
                self.pending = Some((r, Instant::now()));
            }
        }
        let Some((req, since)) = self.pending.take() else {
            return Ok(());
        };
        match handler.handle(&req, since.elapsed().as_secs_f64()) {
            None => self.pending = Some((req, since)),
            Some((h, waypoints)) => {
                self.last_answered = req.request_id;
                tracing::info!(
                    request = req.request_id,
                    status = PlanStatus::from_u32(h.status).map(|s| s.as_str()),
                    waypoints = waypoints.len(),
                    rank = h.rank,
                    tried = h.tried,
                    planning_s = h.planning_s,
                    "plan"
                );
                self.plan.write(h, &waypoints)?;
            }
        }
        Ok(())
    }
}
