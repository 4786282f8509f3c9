//! The pick cycle's vocabulary (reference section 3.4.2 and Fig. 3.6): what vision, strategy,
//! collision model, planner and sequencer say to each other.
//!
//! The flow, one port per arrow:
//!
//! ```text
//! sensor ──PointCloud──▶ vision ──GraspList──▶ strategy ──GraspList (ranked)──▶ planner
//!    ▲                     │ clipped PointCloud                                   ▲   │
//!    │                     ▼                                                      │   │ PickPlan
//!    │               collision-model ──CollisionSnapshot────────────────────────┘   ▼
//!    └──ScanTrigger── sequencer ──PlanRequest──▶ planner            sequencer ◀──┘
//!                         │ JointPath ▶ motion generator, VacuumCommand ▶ driver
//!                         └ SequencerEvent, PickReport, HelpRequest ◀▶ operator (GraspCandidate)
//! ```
//!
//! Everything is SI and in the world frame unless a field says otherwise; every message that
//! answers another carries the id or stamp of what it answers, so a restarted component's
//! stale output is recognised and dropped.
//!
//! ```
//! use kiste_interfaces::picking::{GraspCandidate, GraspKind, GraspListHeader, VisionStatus};
//! let g = GraspCandidate { kind: GraspKind::Suction as u32, mse_m2: 2e-7, ..Default::default() };
//! assert_eq!(GraspKind::from_u32(g.kind), Some(GraspKind::Suction));
//! let h = GraspListHeader::default();
//! assert_eq!(VisionStatus::from_u32(h.status), Some(VisionStatus::Ok));
//! ```

use iceoryx2::prelude::*;

use crate::{Joints, Pose};

wire_enum! {
    /// Which gripper a [`GraspCandidate`] is for.
    pub enum GraspKind {
        /// A suction cup or plate: the pose's origin is the contact surface's centre.
        Suction = 1,
        /// A two-finger gripper: the pose's origin is between the jaws, x across the jaws.
        TwoFinger = 2,
        /// No grasp: an operator's answer to a [`HelpRequest`] saying they took parcels out
        /// of the container by hand (what neither the robot nor a pointed-at grasp could
        /// move). The pose is ignored; the sequencer scans again.
        ByHand = 3,
    }
}

wire_enum! {
    /// The outcome of one vision run ([`GraspListHeader::status`]).
    pub enum VisionStatus {
        /// Container found and clipped, grasps searched (the list may still be empty).
        Ok = 0,
        /// Too few points above the container floor after clipping: the job is done.
        EmptyContainer = 1,
        /// The container could not be localised in the cloud.
        NotLocalised = 2,
        /// The cloud was unusable (too few or non-finite points).
        BadCloud = 3,
    }
}

/// One grasp hypothesis: the gripper's pose at contact, and how well the model fitted.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::GraspCandidate")]
pub struct GraspCandidate {
    /// Index of the candidate in the vision run that found it (stable through ranking).
    pub id: u32,
    /// A [`GraspKind`] as `u32`.
    pub kind: u32,
    /// Gripper pose at contact in the world: z is the approach direction into the surface.
    pub pose: Pose,
    /// Mean squared fitting error of the contact model, m².
    pub mse_m2: f64,
    /// Share of the contact model with scan points under it, 0–1.
    pub coverage: f64,
    /// Two-finger: the object's width between the jaws, m (0 for suction).
    pub width: f64,
    /// Quality from the strategy's ranking, higher is better (0 before ranking).
    pub score: f64,
    /// Set by the strategy: an inverse-kinematics solution at the grasp pose within limits
    /// (all zero before ranking).
    pub joints: Joints,
}

impl Default for GraspCandidate {
    fn default() -> Self {
        GraspCandidate {
            id: 0,
            kind: GraspKind::Suction as u32,
            pose: Pose::IDENTITY,
            mse_m2: 0.0,
            coverage: 0.0,
            width: 0.0,
            score: 0.0,
            joints: [0.0; crate::AXES],
        }
    }
}

/// Header of a `GraspList` sample (slice payload `[GraspCandidate]`), written by vision (in
/// the order found, best fit first) and again by the strategy (filtered and ranked, best
/// first).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::GraspListHeader")]
pub struct GraspListHeader {
    /// When the list was written (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// `stamp_ns` of the cloud the grasps were found in.
    pub cloud_stamp_ns: u64,
    /// `sequence` of that cloud.
    pub cloud_sequence: u64,
    /// A [`VisionStatus`] as `u32`.
    pub status: u32,
    /// Candidates in the slice.
    pub candidates: u32,
    /// Fits tried by vision.
    pub tries: u32,
    /// Candidates vision accepted, before the strategy's filter.
    pub accepted: u32,
    /// The localised container (centre of its outer bottom face) in the world.
    pub container_pose: Pose,
    /// RMS error of the container fit, m.
    pub container_rms_m: f64,
    /// Points left inside the container after clipping.
    pub clipped_points: u64,
    /// Compute time of the stage that wrote this list, s.
    pub compute_s: f64,
}

impl Default for GraspListHeader {
    fn default() -> Self {
        GraspListHeader {
            stamp_ns: 0,
            cloud_stamp_ns: 0,
            cloud_sequence: 0,
            status: VisionStatus::Ok as u32,
            candidates: 0,
            tries: 0,
            accepted: 0,
            container_pose: Pose::IDENTITY,
            container_rms_m: 0.0,
            clipped_points: 0,
            compute_s: 0.0,
        }
    }
}

/// Header of a `CollisionSnapshot` sample (slice payload `[CollisionBox]`): the container's
/// contents as a box hierarchy's leaves (3.4.2), one versioned snapshot per scan. The static
/// cell (floor, walls, robot base, container walls at `container_pose`) is not in the slice:
/// every consumer builds it from the same cell file and places the container here.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::CollisionSnapshotHeader")]
pub struct CollisionSnapshotHeader {
    /// When the snapshot was built (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Increments by one per snapshot (never reused while the component runs).
    pub version: u64,
    /// `stamp_ns` of the cloud it was built from.
    pub cloud_stamp_ns: u64,
    /// `sequence` of that cloud.
    pub cloud_sequence: u64,
    /// The container (centre of its outer bottom face) in the world.
    pub container_pose: Pose,
    /// Boxes in the slice.
    pub boxes: u32,
    /// Deepest level of the hierarchy reached.
    pub depth: u32,
    /// Cloud points the boxes were built from.
    pub points: u64,
    /// Every box is grown by this on every side (m): a consumer that estimates a parcel from
    /// the boxes takes it off again.
    pub margin: f64,
    /// Cloud points within this of the container's inner walls were taken as the walls' and
    /// left out (m): a box ending that close to a wall may belong to a parcel up against it.
    pub wall_clearance: f64,
}

impl Default for CollisionSnapshotHeader {
    fn default() -> Self {
        CollisionSnapshotHeader {
            stamp_ns: 0,
            version: 0,
            cloud_stamp_ns: 0,
            cloud_sequence: 0,
            container_pose: Pose::IDENTITY,
            boxes: 0,
            depth: 0,
            points: 0,
            margin: 0.0,
            wall_clearance: 0.0,
        }
    }
}

/// One occupied box of a [`CollisionSnapshotHeader`] sample, axis-aligned in the container
/// frame (`container_pose`), metres.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::CollisionBox")]
pub struct CollisionBox {
    /// Lower corner in the container frame.
    pub min: [f64; 3],
    /// Upper corner in the container frame.
    pub max: [f64; 3],
}

/// The sequencer asks the planner for a pick: plan from `start` to the best reachable
/// candidate of the newest ranked grasp list, checked against the newest snapshot.
///
/// Or, with `kind` [`PlanKind::Reconnect`], for the way back onto a path the robot left: a
/// stop off the planned line (the motion generator stalled or restarted, the driver or the
/// robot braked on its own ramp) leaves it where nothing was checked. The planner then plans
/// from `start` to `goal`, a waypoint of the plan of `plan_request_id` in `segment`, with the
/// checks that waypoint's part of that plan had (held parcel, cleared columns, padding).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::PlanRequest")]
pub struct PlanRequest {
    /// When the request was made (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Non-zero, chosen by the sequencer; echoed in the [`PickPlanHeader`].
    pub request_id: u64,
    /// The robot's position to plan from (rad).
    pub start: Joints,
    /// Plan against a grasp list whose `cloud_sequence` is at least this.
    pub cloud_sequence: u64,
    /// Plan against a snapshot whose `version` is at least this (0: any).
    pub snapshot_version: u64,
    /// Planning time budget for the whole request, s.
    pub budget_s: f64,
    /// Ranked candidates to skip (already failed in this pick).
    pub skip: u32,
    /// 1: plan for `grasp` only (an operator's choice, the semi-automatic mode) instead of
    /// the ranked list; 0: use the list. In a reconnection, 1: `grasp` is the grasp of the
    /// plan being rejoined (a planner that lost the plan makes it again from it).
    pub grasp_given: u32,
    /// The grasp to plan for when `grasp_given` is 1.
    pub grasp: GraspCandidate,
    /// A [`PlanKind`] as `u32`.
    pub kind: u32,
    /// Reconnect: the [`PickSegment`] (as `u32`) the goal belongs to.
    pub segment: u32,
    /// Reconnect: the request whose plan the robot was following (0: none, a motion the
    /// sequencer made itself such as the line to the scan pose; checked with the empty
    /// gripper against the newest snapshot).
    pub plan_request_id: u64,
    /// Reconnect: the waypoint to get back to (rad).
    pub goal: Joints,
}

wire_enum! {
    /// What a [`PlanRequest`] asks for.
    pub enum PlanKind {
        /// A pick: approach, lift, transfer, place, retreat for a ranked or given grasp.
        Pick = 0,
        /// A checked way from where the robot stopped back to a waypoint of its path.
        Reconnect = 1,
    }
}

impl Default for PlanRequest {
    fn default() -> Self {
        PlanRequest {
            stamp_ns: 0,
            request_id: 0,
            start: [0.0; crate::AXES],
            cloud_sequence: 0,
            snapshot_version: 0,
            budget_s: 1.0,
            skip: 0,
            grasp_given: 0,
            grasp: GraspCandidate::default(),
            kind: PlanKind::Pick as u32,
            segment: 0,
            plan_request_id: 0,
            goal: [0.0; crate::AXES],
        }
    }
}

wire_enum! {
    /// The outcome of a [`PlanRequest`] ([`PickPlanHeader::status`]).
    pub enum PlanStatus {
        /// A pick was planned: the slice holds its waypoints.
        Ok = 0,
        /// No candidate in the list (after skipping).
        NoCandidates = 1,
        /// Candidates were tried, none had a collision-free path within the budget.
        NoPath = 2,
        /// No collision snapshot (or no grasp list) new enough arrived in time.
        NoSnapshot = 3,
        /// The request itself was unusable (start out of limits or not finite).
        BadRequest = 4,
        /// The start configuration is in collision with the snapshot.
        StartInCollision = 5,
    }
}

wire_enum! {
    /// Which part of a pick a [`PlanWaypoint`] belongs to. The sequencer sends each segment
    /// to the motion generator as one path and switches the vacuum between them.
    pub enum PickSegment {
        /// From the start over the pre-grasp pose down the approach axis to the grasp.
        Approach = 0,
        /// From the grasp up out of the container, across to the drop-off, down to the
        /// place pose (carrying the parcel).
        Transfer = 1,
        /// From the place pose back to the scan pose (empty gripper).
        Retreat = 2,
    }
}

/// The pre-grasp distances a pick tries, shortest first (metres): `first`, then `first` more
/// each time while at most `max`. The strategy (which drops a candidate without any free
/// pre-grasp) and the planner (which approaches from the first one it can reach) try the same.
///
/// A parcel in a pit of taller neighbours has its short pre-grasp between their columns, where
/// the padded free-space motion cannot end; a longer one lies above them, and the straight
/// approach goes down into the pit.
///
/// ```
/// use kiste_interfaces::picking::approach_distances;
/// let d: Vec<f64> = approach_distances(0.15, 0.45).collect();
/// assert_eq!(d.len(), 3);
/// assert!((d[2] - 0.45).abs() < 1e-12);
/// assert_eq!(approach_distances(0.15, 0.0).count(), 1);
/// ```
pub fn approach_distances(first: f64, max: f64) -> impl Iterator<Item = f64> {
    let n = if first > 0.0 && max > first {
        ((max / first) + 1e-9).floor() as usize
    } else {
        1
    };
    (1..=n.min(16)).map(move |k| first * k as f64)
}

/// One waypoint of a planned pick.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::PlanWaypoint")]
pub struct PlanWaypoint {
    /// Axis positions (rad).
    pub position: Joints,
    /// A [`PickSegment`] as `u32`.
    pub segment: u32,
    /// 1 where the motion comes to rest (from the previous waypoint on a straight joint-space
    /// line if that was a stop too); 0 to pass blended: the planner checked the motion
    /// generator's blended trajectory through this run of waypoints up to the stop that ends
    /// it.
    pub stop: u32,
}

/// Header of a `PickPlan` sample (slice payload `[PlanWaypoint]`): the planner's answer to
/// one [`PlanRequest`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("kiste::PickPlanHeader")]
pub struct PickPlanHeader {
    /// When the plan was finished (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// The answered request's id.
    pub request_id: u64,
    /// A [`PlanStatus`] as `u32`.
    pub status: u32,
    /// Waypoints in the slice.
    pub waypoints: u32,
    /// The candidate planned for (as ranked by the strategy).
    pub grasp: GraspCandidate,
    /// Rank of that candidate in the list, 0-based (after `skip`).
    pub rank: u32,
    /// Candidates tried, this one included.
    pub tried: u32,
    /// 1: from the place pose on, the robot is out of the fixed sensors' view (the planner
    /// checked every link and the gripper at the place pose and along the straight retreat
    /// against its `sensor_view`), and the plan ends at the top of that retreat: the next
    /// scan may be taken from the release on; 0: the plan ends at the scan pose.
    pub ends_out_of_view: u32,
    /// Zero.
    pub reserved: u32,
    /// `cloud_sequence` of the grasp list used.
    pub cloud_sequence: u64,
    /// `version` of the snapshot used.
    pub snapshot_version: u64,
    /// Time spent planning, s.
    pub planning_s: f64,
    /// Joint-space path length before shortcutting, rad.
    pub raw_length: f64,
    /// Joint-space path length after shortcutting, rad.
    pub length: f64,
    /// The speed scale (share of the generator's limits) the plan's blended runs were
    /// checked at: the plan must run at it.
    pub speed_scale: f64,
}

impl Default for PickPlanHeader {
    fn default() -> Self {
        PickPlanHeader {
            stamp_ns: 0,
            request_id: 0,
            status: PlanStatus::NoCandidates as u32,
            waypoints: 0,
            grasp: GraspCandidate::default(),
            rank: 0,
            tried: 0,
            ends_out_of_view: 0,
            reserved: 0,
            cloud_sequence: 0,
            snapshot_version: 0,
            planning_s: 0.0,
            raw_length: 0.0,
            length: 0.0,
            speed_scale: 1.0,
        }
    }
}

wire_enum! {
    /// The states of the unloading cycle (Fig. 3.6).
    pub enum SequencerState {
        /// Not started, or waiting for the robot to report.
        Idle = 0,
        /// Moving to the scan pose.
        ToScanPose = 1,
        /// Scan requested, waiting for the cloud and vision's grasp list.
        Scanning = 2,
        /// Waiting for the ranked list and a plan.
        Planning = 3,
        /// Executing the approach segment.
        Approaching = 4,
        /// Vacuum on at the grasp, waiting for vacuum-ok.
        Gripping = 5,
        /// Executing the transfer segment with the parcel.
        Transferring = 6,
        /// Vacuum off at the drop-off.
        Releasing = 7,
        /// Executing the retreat segment.
        Retreating = 8,
        /// Waiting for an operator's grasp (semi-automatic mode).
        WaitingForOperator = 9,
        /// The container is empty: the job is done.
        Done = 10,
        /// Stopped after an unrecoverable fault.
        Failed = 11,
    }
}

wire_enum! {
    /// Why a pick attempt failed ([`SequencerEvent::reason`], [`PickReport::failure`]).
    pub enum PickFailure {
        /// Nothing failed.
        None = 0,
        /// Vision found no grasp candidate.
        NoGrasp = 1,
        /// The strategy dropped every candidate.
        NoReachableGrasp = 2,
        /// The planner found no path for any candidate.
        NoPath = 3,
        /// The vacuum did not build up at the grasp.
        NoVacuum = 4,
        /// The vacuum was lost while carrying the parcel.
        VacuumLost = 5,
        /// The motion generator refused a path.
        PathRefused = 6,
        /// A stage did not answer in time.
        Timeout = 7,
        /// The robot reported a fault.
        RobotFault = 8,
        /// The container could not be localised.
        NotLocalised = 9,
    }
}

wire_enum! {
    /// What a [`SequencerEvent`] reports.
    pub enum SequencerEventKind {
        /// The sequencer entered `state`.
        StateEntered = 1,
        /// A pick succeeded (the parcel was released over the drop-off).
        PickDone = 2,
        /// A pick attempt failed for `reason`.
        PickFailed = 3,
        /// The operator's help was requested.
        HelpRequested = 4,
        /// The container is empty.
        JobDone = 5,
        /// The operator answered a help request by clearing parcels by hand
        /// ([`GraspKind::ByHand`]).
        ClearedByHand = 6,
    }
}

/// One event of the sequencer, written when it happens.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::SequencerEvent")]
pub struct SequencerEvent {
    /// When it happened (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// A [`SequencerEventKind`] as `u32`.
    pub kind: u32,
    /// The [`SequencerState`] after the event, as `u32`.
    pub state: u32,
    /// A [`PickFailure`] as `u32` (0 unless a failure).
    pub reason: u32,
    /// Failures in a row so far.
    pub failures_in_row: u32,
    /// Successful picks so far.
    pub picks: u64,
    /// Failed attempts so far.
    pub failed: u64,
}

/// Metrics of one finished pick attempt, written when it ends.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::PickReport")]
pub struct PickReport {
    /// When the attempt ended (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// 1-based attempt number.
    pub attempt: u64,
    /// 1 if the parcel reached the drop-off.
    pub succeeded: u32,
    /// A [`PickFailure`] as `u32`.
    pub failure: u32,
    /// 1 if the grasp was an operator's (the semi-automatic mode), 0 if the strategy's.
    pub operator: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// The grasp used.
    pub grasp: GraspCandidate,
    /// From the scan request to the first set-point of the approach, s.
    pub scan_to_motion_s: f64,
    /// Time the planner spent, s.
    pub planning_s: f64,
    /// Robot time from the start of the approach to the end of the retreat, s.
    pub execution_s: f64,
    /// Whole attempt, scan request to end, s.
    pub total_s: f64,
}

/// The sequencer asks an operator for a grasp (the semi-automatic mode, chapter 5).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::HelpRequest")]
pub struct HelpRequest {
    /// When help was requested (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// Non-zero; an operator's grasp answering it arrives on the sequencer's `operator` input.
    pub request_id: u64,
    /// The last [`PickFailure`] as `u32`.
    pub reason: u32,
    /// Failures in a row that led to the request; 0 with `reason` `NoGrasp`: the container
    /// looks empty to the sensors (is anything left that they miss?).
    pub failures: u32,
    /// `cloud_sequence` of the newest scan, for the operator's view.
    pub cloud_sequence: u64,
}

/// An operator took a parcel out of the cell by hand. A real cell's operator interface may
/// record it; in a simulated cell the `scene` removes the parcel from its world (its
/// `removed_by_hand` count), as a person reaching in would.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("kiste::HandRemoval")]
pub struct HandRemoval {
    /// When it was taken out (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// The help request it answers.
    pub request_id: u64,
    /// The parcel's id in the scene (a `ParcelPose::id`).
    pub parcel: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_enums_round_trip_and_refuse_unknown_values() {
        for s in 0..=11 {
            let state = SequencerState::from_u32(s).expect("known state");
            assert_eq!(state as u32, s);
        }
        assert_eq!(SequencerState::from_u32(12), None);
        assert_eq!(PlanStatus::from_u32(2), Some(PlanStatus::NoPath));
        assert_eq!(PlanStatus::NoPath.as_str(), "NoPath");
        assert_eq!(PickSegment::from_u32(3), None);
        assert_eq!(GraspKind::from_u32(0), None);
    }

    #[test]
    fn picking_type_names_are_stable() {
        unsafe {
            assert_eq!(
                <GraspCandidate as ZeroCopySend>::type_name(),
                "kiste::GraspCandidate"
            );
            assert_eq!(
                <CollisionSnapshotHeader as ZeroCopySend>::type_name(),
                "kiste::CollisionSnapshotHeader"
            );
            assert_eq!(
                <PickPlanHeader as ZeroCopySend>::type_name(),
                "kiste::PickPlanHeader"
            );
        }
    }
}
