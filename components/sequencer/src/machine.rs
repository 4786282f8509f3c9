//! The cycle of Fig. 3.6 as a pure, deterministic state machine: [`Sequencer::step`] takes
//! what arrived ([`Inputs`]) and the time, and says what to send ([`Outputs`]). No ports, no
//! clock of its own: tests script every input and every timeout.
//!
//! ```text
//! Idle ─robot seen─▶ ToScanPose ─done, settled─▶ Scanning ─grasp list─▶ Planning
//!   (ranked list → plan request → plan) ─Ok─▶ Approaching ─done─▶ Gripping (vacuum on)
//!   ─vacuum ok─▶ Transferring ─done─▶ Releasing (vacuum off) ─▶ Retreating ─done─▶ Scanning …
//! a plan out of the sensors' view from the place pose on: the next scan is triggered with the
//!   vacuum off, and the retreat ends in Scanning, where the robot stands (no way back)
//! with `scan_sweep`: a frame at the scan pose, then ─▶ ToScanPose (next sweep pose) ─settled─▶
//!   a frame there …, Scanning after the last (the plan starts where the sweep ended)
//! EmptyContainer ─▶ Idle (help asked once) ─operator grasp─▶ new scan, still empty ─▶
//!   Planning …; unanswered: ─empty_confirm─▶ Done (end_on_empty; at once if it is 0), or
//!   a rescan every empty_rescan_period (without end_on_empty)
//! no grasp / no path / timeout ─▶ new scan
//! no vacuum at the grasp ─▶ back out (Retreating) ─▶ plan the next candidate
//! vacuum lost while carrying ─▶ finish the transfer, release, retreat ─▶ new scan
//! max_failures in a row ─▶ WaitingForOperator (help) ─operator grasp─▶ Planning …
//!   ─cleared by hand (GraspKind::ByHand)─▶ new scan (failures in a row start over)
//! fatal robot fault / motion time-out ─▶ Failed
//! ```
//!
//! Every answer is matched to its question: vision's list by a cloud acquired after the
//! scan trigger, the ranked list by the same cloud, the plan by its `request_id`, set-points
//! by `path_id`, an operator's grasp by being written after the help request. Anything else
//! (a restarted peer's replay, a late answer after a time-out) is ignored.

use kiste_interfaces::picking::{
    GraspCandidate, GraspKind, GraspListHeader, HelpRequest, PickFailure, PickPlanHeader,
    PickReport, PickSegment, PlanKind, PlanRequest, PlanStatus, PlanWaypoint, SequencerEvent,
    SequencerEventKind, SequencerState, VisionStatus,
};
use kiste_interfaces::{
    JointSetpoint, Joints, MotionState, PathHeader, PathMode, PathRejectReason, PathRejection,
    RobotState, ScanTrigger, VacuumCommand, Waypoint,
};

use crate::config::SequencerConfig;

/// An operator's grasp and when it was written (`CLOCK_MONOTONIC` ns): only grasps written
/// after the help request answer it.
#[derive(Debug, Clone, Copy)]
pub struct OperatorGrasp<'a> {
    /// The grasp.
    pub grasp: &'a GraspCandidate,
    /// When it was written.
    pub written_ns: u64,
}

/// What arrived since the last step. `robot` and `setpoint` are the newest values (new or
/// not); the others only when new.
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs<'a> {
    /// The robot's newest state.
    pub robot: Option<&'a RobotState>,
    /// The motion generator's newest set-point.
    pub setpoint: Option<&'a JointSetpoint>,
    /// A path or command the motion generator refused.
    pub rejected: Option<&'a PathRejection>,
    /// Vision's grasp list header (for its status and cloud).
    pub grasps: Option<&'a GraspListHeader>,
    /// The strategy's ranked list header.
    pub ranked: Option<&'a GraspListHeader>,
    /// The planner's answer.
    pub plan: Option<(&'a PickPlanHeader, &'a [PlanWaypoint])>,
    /// An operator's grasp.
    pub operator: Option<OperatorGrasp<'a>>,
}

/// What to send after a step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outputs {
    /// Trigger a scan.
    pub scan: Option<ScanTrigger>,
    /// Ask the planner.
    pub plan_request: Option<PlanRequest>,
    /// Send this path to the motion generator.
    pub path: Option<(PathHeader, Vec<Waypoint>)>,
    /// Switch the vacuum.
    pub vacuum: Option<VacuumCommand>,
    /// Events, in order.
    pub events: Vec<SequencerEvent>,
    /// Reports of attempts that ended.
    pub picks: Vec<PickReport>,
    /// Ask the operator for a grasp.
    pub help: Option<HelpRequest>,
}

/// Counters over the whole run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Successful picks.
    pub picks: u64,
    /// Failed attempts.
    pub failed: u64,
    /// Failed attempts since the last success.
    pub failures_in_row: u32,
    /// Attempts started.
    pub attempts: u64,
    /// Scans triggered.
    pub scans: u64,
    /// Help requests sent.
    pub help_requests: u64,
    /// Paths sent again (lost by the generator or not taken up).
    pub resends: u64,
    /// Answers ignored as stale (wrong request id, wrong cloud, early operator grasp).
    pub stale: u64,
}

/// The motions of a pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// To the scan pose (a joint-space line: the robot must start where that is free).
    ToScan,
    /// The plan's approach segment.
    Approach,
    /// The plan's transfer segment.
    Transfer,
    /// The plan's retreat segment.
    Retreat,
    /// The approach in reverse, after the vacuum did not build up.
    BackOut,
}

#[derive(Debug, Clone)]
struct PathRun {
    motion: Motion,
    /// The motion as the paths the generator runs, one after the other.
    pieces: Vec<Piece>,
    piece: usize,
    /// The speed scale of its paths.
    speed_scale: f64,
    /// The waypoints of the path out (the piece, or its rest after a resend).
    sent: Vec<Joints>,
    /// How the path out runs them (a resend from where the robot stopped never blends: the
    /// planner checked the blended trajectory from the piece's start only).
    mode: PathMode,
    id: u64,
    sent_ns: u64,
    seen: bool,
    refused: bool,
    waypoint: usize,
    resends: u32,
}

#[derive(Debug, Clone)]
enum Phase {
    Idle,
    Moving(PathRun),
    /// The robot left (or never was on) the checked line of `run`: once it is at rest, the
    /// planner plans the way from there back to waypoint `from` of the path out.
    Reconnecting {
        run: PathRun,
        from: usize,
        request: Option<PlanRequest>,
        since_ns: u64,
    },
    Settling {
        until_ns: u64,
    },
    Scanning {
        trigger_ns: u64,
    },
    WaitRanked {
        since_ns: u64,
    },
    WaitPlan {
        request: PlanRequest,
        since_ns: u64,
    },
    Gripping {
        since_ns: u64,
    },
    Releasing {
        until_ns: u64,
    },
    WaitingForOperator {
        help: HelpRequest,
        since_ns: u64,
    },
    /// The container looked empty and the operator was asked whether anything is left
    /// (`Sequencer::empty_help`): at `until_ns` the job ends (`end_on_empty`) or the container
    /// is scanned again.
    EmptyWait {
        until_ns: u64,
    },
    Done,
    Failed,
}

impl Phase {
    fn wire(&self) -> SequencerState {
        match self {
            Phase::Idle | Phase::EmptyWait { .. } => SequencerState::Idle,
            Phase::Moving(r) | Phase::Reconnecting { run: r, .. } => match r.motion {
                Motion::ToScan => SequencerState::ToScanPose,
                Motion::Approach => SequencerState::Approaching,
                Motion::Transfer => SequencerState::Transferring,
                Motion::Retreat | Motion::BackOut => SequencerState::Retreating,
            },
            Phase::Settling { .. } => SequencerState::ToScanPose,
            Phase::Scanning { .. } => SequencerState::Scanning,
            Phase::WaitRanked { .. } | Phase::WaitPlan { .. } => SequencerState::Planning,
            Phase::Gripping { .. } => SequencerState::Gripping,
            Phase::Releasing { .. } => SequencerState::Releasing,
            Phase::WaitingForOperator { .. } => SequencerState::WaitingForOperator,
            Phase::Done => SequencerState::Done,
            Phase::Failed => SequencerState::Failed,
        }
    }
}

/// One pick attempt, from its scan (or operator grasp) to its report.
#[derive(Debug, Clone, Copy)]
struct Attempt {
    number: u64,
    scan_ns: u64,
    grasp: GraspCandidate,
    planning_s: f64,
    motion_ns: Option<u64>,
    robot_start_ns: Option<u64>,
    robot_end_ns: u64,
    /// Ranked candidates skipped in the plan request.
    skip: u32,
    /// Absolute rank of the planned candidate in the list.
    rank: u32,
    operator: bool,
    /// Set once the attempt failed (and was reported).
    failure: Option<PickFailure>,
}

/// The plan being executed.
#[derive(Debug, Clone, Default)]
struct Segments {
    approach: Vec<PlanWaypoint>,
    transfer: Vec<PlanWaypoint>,
    retreat: Vec<PlanWaypoint>,
}

/// One path of a motion: waypoints and how the generator runs them.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// `Blend` for a run the planner checked blended, else `StopAtEach`.
    pub mode: PathMode,
    /// The waypoints; the last one is reached at rest.
    pub waypoints: Vec<Joints>,
}

/// Splits plan waypoints into the paths the generator runs. A run of blend waypoints
/// (`stop` 0) with the stop that ends it is one `Blend` path: the planner checked the
/// generator's blended trajectory through exactly these waypoints, from rest at the one
/// before. Consecutive stop waypoints form `StopAtEach` paths: straight joint-space lines
/// from rest to rest. A path holds at most `max` waypoints; a blend run longer than that, or
/// one without its closing stop, runs stopping at each waypoint (cut short, the blend would
/// not be the one checked).
///
/// ```
/// use kiste_interfaces::PathMode;
/// use kiste_interfaces::picking::PlanWaypoint;
/// use kiste_sequencer::machine::pieces;
///
/// let w = |x: f64, stop: u32| PlanWaypoint { position: [x, 0.0, 0.0, 0.0, 0.0, 0.0], segment: 0, stop };
/// let p = pieces(&[w(0.0, 1), w(1.0, 1), w(2.0, 0), w(3.0, 0), w(4.0, 1), w(5.0, 1)], 64);
/// let modes: Vec<_> = p.iter().map(|p| (p.mode, p.waypoints.len())).collect();
/// assert_eq!(modes, [(PathMode::StopAtEach, 2), (PathMode::Blend, 3), (PathMode::StopAtEach, 1)]);
/// ```
pub fn pieces(wps: &[PlanWaypoint], max: usize) -> Vec<Piece> {
    let max = max.max(1);
    let mut out = Vec::new();
    let mut stops: Vec<Joints> = Vec::new();
    let mut blend: Vec<Joints> = Vec::new();
    let stopping = |run: &[Joints], out: &mut Vec<Piece>| {
        out.extend(run.chunks(max).map(|c| Piece {
            mode: PathMode::StopAtEach,
            waypoints: c.to_vec(),
        }));
    };
    for w in wps {
        if w.stop == 0 {
            stopping(&stops, &mut out);
            stops.clear();
            blend.push(w.position);
        } else if blend.is_empty() {
            stops.push(w.position);
        } else {
            blend.push(w.position);
            if blend.len() <= max {
                out.push(Piece {
                    mode: PathMode::Blend,
                    waypoints: std::mem::take(&mut blend),
                });
            } else {
                stopping(&blend, &mut out);
                blend.clear();
            }
        }
    }
    stopping(&stops, &mut out);
    stopping(&blend, &mut out);
    out
}

/// Checks a plan and splits it into its segments; the error says what is wrong.
fn split_plan(wps: &[PlanWaypoint]) -> Result<Segments, String> {
    let mut s = Segments::default();
    let mut last = 0u32;
    for (i, w) in wps.iter().enumerate() {
        if !w.position.iter().all(|v| v.is_finite()) {
            return Err(format!("waypoint {i} is not finite"));
        }
        let seg = PickSegment::from_u32(w.segment)
            .ok_or_else(|| format!("waypoint {i}: unknown segment {}", w.segment))?;
        if (seg as u32) < last {
            return Err(format!(
                "waypoint {i}: segment {} out of order",
                seg.as_str()
            ));
        }
        last = seg as u32;
        match seg {
            PickSegment::Approach => s.approach.push(*w),
            PickSegment::Transfer => s.transfer.push(*w),
            PickSegment::Retreat => s.retreat.push(*w),
        }
    }
    for (name, v) in [
        ("approach", &s.approach),
        ("transfer", &s.transfer),
        ("retreat", &s.retreat),
    ] {
        if v.is_empty() {
            return Err(format!("the {name} segment is empty"));
        }
    }
    Ok(s)
}

fn secs(from_ns: u64, to_ns: u64) -> f64 {
    to_ns.saturating_sub(from_ns) as f64 * 1e-9
}

/// Whether every coordinate of `g`'s pose is finite (an operator's grasp comes from outside).
fn finite_pose(g: &GraspCandidate) -> bool {
    let p = &g.pose;
    [p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw]
        .iter()
        .all(|v| v.is_finite())
}

/// The unloading cycle (see the module documentation).
#[derive(Debug, Clone)]
pub struct Sequencer {
    config: SequencerConfig,
    fatal_mask: u32,
    phase: Phase,
    next_id: u64,
    counters: Counters,
    robot: Option<RobotState>,
    setpoint: Option<JointSetpoint>,
    /// Vision's newest list, and whether it still waits to be judged by `Scanning`.
    vision: Option<GraspListHeader>,
    /// The list of the current scan (the one the plan requests refer to).
    scan_list: Option<GraspListHeader>,
    /// The strategy's newest list.
    ranked: Option<GraspListHeader>,
    /// The ranked list of the current scan.
    scan_ranked: Option<GraspListHeader>,
    plan: Option<(PickPlanHeader, Vec<PlanWaypoint>)>,
    operator: Option<GraspCandidate>,
    /// The request that asked the operator about the empty-looking container, until a scan
    /// sees something or the operator points (asked once per empty spell, not at every
    /// rescan; an answer to it is taken during the whole spell).
    empty_help: Option<HelpRequest>,
    /// The operator's answer to `empty_help`, planned once a fresh scan still looks empty.
    empty_answer: Option<(HelpRequest, GraspCandidate)>,
    segments: Segments,
    /// The speed scale of the plan being executed (its header's).
    plan_speed_scale: f64,
    /// The request id of the plan being executed (a way back onto it is checked as it was).
    plan_request: u64,
    attempt: Option<Attempt>,
    last_failure: PickFailure,
    vacuum_on_ns: u64,
    vacuum_missing_since: Option<u64>,
    /// The frame of the scan taken next: 0 at the scan pose, then one per `scan_sweep` pose.
    scan_frame: usize,
    /// Where a plan ended out of the fixed sensors' view (its header's `ends_out_of_view`,
    /// the end of its retreat): a scan is taken there as at the scan pose.
    out_of_view: Option<Joints>,
    /// Whether the plan being executed keeps the robot out of the sensors' view from the
    /// place pose on: the next scan is triggered as the parcel is let go.
    plan_out_of_view: bool,
    /// The trigger time of a scan taken during the release and retreat, for the next pick.
    early_scan: Option<u64>,
    out: Outputs,
}

impl Sequencer {
    /// A sequencer for a validated `config`; its ids (scans, plan requests, paths, help
    /// requests) start at `first_id` (give every incarnation its own range).
    pub fn new(config: SequencerConfig, first_id: u64) -> Result<Self, String> {
        config.validate().map_err(|e| e.to_string())?;
        Ok(Sequencer {
            fatal_mask: config.fatal_mask(),
            config,
            phase: Phase::Idle,
            next_id: first_id.max(1),
            counters: Counters::default(),
            robot: None,
            setpoint: None,
            vision: None,
            scan_list: None,
            ranked: None,
            scan_ranked: None,
            plan: None,
            operator: None,
            empty_help: None,
            empty_answer: None,
            segments: Segments::default(),
            plan_speed_scale: 1.0,
            plan_request: 0,
            attempt: None,
            last_failure: PickFailure::None,
            vacuum_on_ns: 0,
            vacuum_missing_since: None,
            scan_frame: 0,
            out_of_view: None,
            plan_out_of_view: false,
            early_scan: None,
            out: Outputs::default(),
        })
    }

    /// The state as on the wire.
    pub fn state(&self) -> SequencerState {
        self.phase.wire()
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The configuration.
    pub fn config(&self) -> &SequencerConfig {
        &self.config
    }

    /// The motion being executed (or being reconnected to), if any.
    pub fn motion(&self) -> Option<Motion> {
        match &self.phase {
            Phase::Moving(r) | Phase::Reconnecting { run: r, .. } => Some(r.motion),
            _ => None,
        }
    }

    /// Id of the path out to the motion generator, if any.
    pub fn current_path(&self) -> Option<u64> {
        match &self.phase {
            Phase::Moving(r) => Some(r.id),
            _ => None,
        }
    }

    /// Whether the job is over (Done or Failed).
    pub fn finished(&self) -> bool {
        matches!(self.phase, Phase::Done | Phase::Failed)
    }

    fn id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    fn event(&mut self, kind: SequencerEventKind, reason: PickFailure, now: u64) {
        let e = SequencerEvent {
            stamp_ns: now,
            kind: kind as u32,
            state: self.phase.wire() as u32,
            reason: reason as u32,
            failures_in_row: self.counters.failures_in_row,
            picks: self.counters.picks,
            failed: self.counters.failed,
        };
        self.out.events.push(e);
    }

    fn set_phase(&mut self, phase: Phase, now: u64) {
        let before = self.phase.wire();
        self.phase = phase;
        let after = self.phase.wire();
        if before != after {
            tracing::debug!("sequencer: {} -> {}", before.as_str(), after.as_str());
            self.event(SequencerEventKind::StateEntered, PickFailure::None, now);
        }
    }

    /// Whether the robot is where a scan may be taken: at the scan pose, or where a plan
    /// ended out of the sensors' view.
    fn at_scan_position(&self) -> bool {
        let near = |pose: &Joints| {
            self.robot.is_some_and(|r| {
                r.position
                    .iter()
                    .zip(pose)
                    .all(|(a, b)| (a - b).abs() <= self.config.scan_pose_tolerance)
            })
        };
        near(&self.config.scan_pose) || self.out_of_view.as_ref().is_some_and(near)
    }

    fn report(&mut self, succeeded: bool, failure: PickFailure, now: u64) {
        let Some(a) = self.attempt else { return };
        let report = PickReport {
            stamp_ns: now,
            attempt: a.number,
            succeeded: u32::from(succeeded),
            failure: failure as u32,
            operator: u32::from(a.operator),
            reserved: 0,
            grasp: a.grasp,
            scan_to_motion_s: a.motion_ns.map_or(0.0, |m| secs(a.scan_ns, m)),
            planning_s: a.planning_s,
            execution_s: a.robot_start_ns.map_or(0.0, |s| secs(s, a.robot_end_ns)),
            total_s: secs(a.scan_ns, now),
        };
        self.out.picks.push(report);
    }

    /// Records a failed attempt (once per attempt) and reports it.
    fn fail(&mut self, reason: PickFailure, now: u64) {
        if self.attempt.is_some_and(|a| a.failure.is_some()) {
            return;
        }
        tracing::info!("sequencer: pick attempt failed: {}", reason.as_str());
        self.counters.failed += 1;
        self.counters.failures_in_row += 1;
        self.last_failure = reason;
        self.report(false, reason, now);
        if let Some(a) = &mut self.attempt {
            a.failure = Some(reason);
        }
        self.event(SequencerEventKind::PickFailed, reason, now);
    }

    fn new_attempt(&mut self, scan_ns: u64, operator: bool, skip: u32) {
        self.counters.attempts += 1;
        self.attempt = Some(Attempt {
            number: self.counters.attempts,
            scan_ns,
            grasp: GraspCandidate::default(),
            planning_s: 0.0,
            motion_ns: None,
            robot_start_ns: None,
            robot_end_ns: 0,
            skip,
            rank: 0,
            operator,
            failure: None,
        });
    }

    fn send_path(&mut self, run: &mut PathRun, now: u64) {
        run.id = self.id();
        run.sent_ns = now;
        run.seen = false;
        run.refused = false;
        run.waypoint = 0;
        let header = PathHeader {
            path_id: run.id,
            speed_scale: run.speed_scale,
            mode: run.mode as u32,
            reserved: 0,
        };
        let wps = run
            .sent
            .iter()
            .map(|&position| Waypoint { position })
            .collect();
        self.out.path = Some((header, wps));
    }

    fn start_motion(&mut self, motion: Motion, pieces: Vec<Piece>, now: u64) {
        let first = pieces.first();
        let mut run = PathRun {
            motion,
            sent: first.map(|p| p.waypoints.clone()).unwrap_or_default(),
            mode: first.map_or(PathMode::StopAtEach, |p| p.mode),
            speed_scale: if motion == Motion::ToScan {
                self.config.speed_scale
            } else {
                self.plan_speed_scale
            },
            pieces,
            piece: 0,
            id: 0,
            sent_ns: now,
            seen: false,
            refused: false,
            waypoint: 0,
            resends: 0,
        };
        if motion == Motion::ToScan {
            // A line from wherever the robot is (after a failure, a backing out, a restart of
            // the sequencer): checked by the planner first.
            self.set_phase(
                Phase::Reconnecting {
                    run,
                    from: 0,
                    request: None,
                    since_ns: now,
                },
                now,
            );
            return;
        }
        self.send_path(&mut run, now);
        self.set_phase(Phase::Moving(run), now);
    }

    /// To the scan pose, or straight to settling when already there.
    fn go_scan(&mut self, now: u64) {
        self.scan_frame = 0;
        self.early_scan = None;
        if self.at_scan_position() {
            let until_ns = now + (self.config.settle_time * 1e9) as u64;
            self.set_phase(Phase::Settling { until_ns }, now);
        } else {
            let to_scan = Piece {
                mode: PathMode::StopAtEach,
                waypoints: vec![self.config.scan_pose],
            };
            self.start_motion(Motion::ToScan, vec![to_scan], now);
        }
    }

    /// A new attempt with a new scan, from `now`: the lists of the last scan are forgotten.
    fn begin_scan_attempt(&mut self, now: u64) {
        self.counters.scans += 1;
        self.new_attempt(now, false, 0);
        self.scan_list = None;
        self.scan_ranked = None;
    }

    /// Triggers frame `scan_frame` of the scan: at the scan pose the first (a new attempt
    /// begins), then one at each pose of `scan_sweep`, moving on after each; after the last
    /// the sequencer waits for vision's answer to the (fused) cloud.
    fn trigger_scan(&mut self, now: u64) {
        let id = self.id();
        let frame = self.scan_frame;
        if frame == 0 {
            self.begin_scan_attempt(now);
        }
        self.out.scan = Some(ScanTrigger {
            stamp_ns: now,
            request_id: id,
        });
        if let Some(&next) = self.config.scan_sweep.get(frame) {
            self.scan_frame = frame + 1;
            let to_next = Piece {
                mode: PathMode::StopAtEach,
                waypoints: vec![next],
            };
            self.start_motion(Motion::ToScan, vec![to_next], now);
        } else {
            self.set_phase(Phase::Scanning { trigger_ns: now }, now);
        }
    }

    fn request_plan(&mut self, now: u64, grasp: Option<GraspCandidate>) {
        let skip = self.attempt.map_or(0, |a| a.skip);
        let request = PlanRequest {
            stamp_ns: now,
            request_id: self.id(),
            start: self.robot.map_or(self.config.scan_pose, |r| r.position),
            cloud_sequence: self.scan_list.map_or(0, |l| l.cloud_sequence),
            snapshot_version: 0,
            budget_s: self.config.plan_budget,
            skip,
            grasp_given: u32::from(grasp.is_some()),
            grasp: grasp.unwrap_or_default(),
            ..PlanRequest::default()
        };
        self.out.plan_request = Some(request);
        self.plan = None;
        self.set_phase(
            Phase::WaitPlan {
                request,
                since_ns: now,
            },
            now,
        );
    }

    /// After a failure, with the robot out of the container: the next candidate of the same
    /// scan (after a vacuum that did not build up), help after too many failures, or a new
    /// scan.
    fn next_attempt(&mut self, now: u64) {
        if self.counters.failures_in_row >= self.config.max_failures {
            self.ask_for_help(now);
            return;
        }
        if let (PickFailure::NoVacuum, Some(a), Some(r)) =
            (self.last_failure, self.attempt, self.scan_ranked)
        {
            let next = a.rank + 1;
            if !a.operator && next < r.candidates {
                self.new_attempt(a.scan_ns, false, next);
                self.request_plan(now, None);
                return;
            }
        }
        self.go_scan(now);
    }

    /// Sends a help request for `reason` after `failures` failures in a row (the caller
    /// reports it as an event once in its new phase).
    fn send_help(&mut self, reason: PickFailure, failures: u32, now: u64) -> HelpRequest {
        let help = HelpRequest {
            stamp_ns: now,
            request_id: self.id(),
            reason: reason as u32,
            failures,
            cloud_sequence: self.scan_list.map_or(0, |l| l.cloud_sequence),
        };
        self.counters.help_requests += 1;
        self.out.help = Some(help);
        self.operator = None;
        help
    }

    fn ask_for_help(&mut self, now: u64) {
        let help = self.send_help(self.last_failure, self.counters.failures_in_row, now);
        self.set_phase(
            Phase::WaitingForOperator {
                help,
                since_ns: now,
            },
            now,
        );
        self.event(SequencerEventKind::HelpRequested, self.last_failure, now);
    }

    /// Starts the operator's attempt on `g` (answering `help`; its pose checked finite).
    fn take_operator_grasp(&mut self, help: &HelpRequest, g: GraspCandidate, now: u64) {
        tracing::info!(help = help.request_id, "operator grasp received");
        self.empty_help = None;
        self.new_attempt(now, true, 0);
        if let Some(a) = &mut self.attempt {
            a.grasp = g;
        }
        self.request_plan(now, Some(g));
    }

    /// The operator answered `help` by taking parcels out by hand: the failures in a row
    /// start over, and a fresh scan shows what is left.
    fn cleared_by_hand(&mut self, help: &HelpRequest, now: u64) {
        tracing::info!(help = help.request_id, "operator cleared parcels by hand");
        self.counters.failures_in_row = 0;
        self.empty_help = None;
        self.empty_answer = None;
        self.event(SequencerEventKind::ClearedByHand, PickFailure::None, now);
        self.go_scan(now);
    }

    fn job_done(&mut self, now: u64) {
        self.set_phase(Phase::Done, now);
        self.event(SequencerEventKind::JobDone, PickFailure::None, now);
    }

    fn enter_failed(&mut self, reason: PickFailure, now: u64) {
        self.fail(reason, now);
        self.set_phase(Phase::Failed, now);
    }

    /// Takes in what arrived and remembers what later states need.
    fn absorb(&mut self, inputs: &Inputs<'_>) {
        if let Some(r) = inputs.robot {
            self.robot = Some(*r);
        }
        if let Some(s) = inputs.setpoint {
            self.setpoint = Some(*s);
        }
        if let Some(g) = inputs.grasps {
            self.vision = Some(*g);
        }
        if let Some(r) = inputs.ranked {
            self.ranked = Some(*r);
        }
        if let Some((h, wps)) = inputs.plan {
            let wanted = match &self.phase {
                Phase::WaitPlan { request, .. }
                | Phase::Reconnecting {
                    request: Some(request),
                    ..
                } => request.request_id == h.request_id,
                _ => false,
            };
            if wanted {
                self.plan = Some((*h, wps.to_vec()));
            } else {
                tracing::debug!(request = h.request_id, "stale plan ignored");
                self.counters.stale += 1;
            }
        }
        if let Some(op) = inputs.operator {
            match &self.phase {
                Phase::WaitingForOperator { help, .. } if op.written_ns >= help.stamp_ns => {
                    self.operator = Some(*op.grasp);
                }
                Phase::EmptyWait { .. }
                    if self
                        .empty_help
                        .is_some_and(|help| op.written_ns >= help.stamp_ns) =>
                {
                    self.operator = Some(*op.grasp);
                }
                _ => {
                    tracing::debug!("operator grasp outside a help request ignored");
                    self.counters.stale += 1;
                }
            }
        }
    }

    /// One step at `now` (`CLOCK_MONOTONIC` ns): consumes `inputs`, advances the cycle as
    /// far as it can, and returns what to send.
    pub fn step(&mut self, inputs: &Inputs<'_>, now: u64) -> Outputs {
        self.out = Outputs::default();
        self.absorb(inputs);
        if let Some(r) = inputs.rejected {
            self.on_rejected(r, now);
        }
        if !self.finished()
            && let Some(r) = self.robot
            && r.faults & self.fatal_mask != 0
        {
            tracing::warn!(faults = r.faults, "robot fault: the cycle stops");
            self.enter_failed(PickFailure::RobotFault, now);
        }
        // Several transitions may be due at once (e.g. already at the scan pose).
        for _ in 0..8 {
            let before = std::mem::discriminant(&self.phase);
            let wire = self.phase.wire();
            self.advance(now);
            if std::mem::discriminant(&self.phase) == before && self.phase.wire() == wire {
                break;
            }
        }
        std::mem::take(&mut self.out)
    }

    fn on_rejected(&mut self, r: &PathRejection, now: u64) {
        let Phase::Moving(run) = &mut self.phase else {
            return;
        };
        if r.path_id != run.id {
            return;
        }
        match PathRejectReason::from_u32(r.reason) {
            Some(PathRejectReason::NotReady | PathRejectReason::Stale) => {
                // Not following the robot yet: sent again after `resend_after`.
                run.refused = true;
            }
            other => {
                tracing::warn!(
                    path = r.path_id,
                    "motion generator refused the path: {other:?} (waypoint {}, axis {})",
                    r.waypoint,
                    r.axis
                );
                let motion = run.motion;
                if motion == Motion::Approach {
                    // The robot has not left the start: try again from a new scan.
                    self.fail(PickFailure::PathRefused, now);
                    self.next_attempt(now);
                } else {
                    self.enter_failed(PickFailure::PathRefused, now);
                }
            }
        }
    }

    fn advance(&mut self, now: u64) {
        let cfg_ns = |s: f64| (s * 1e9) as u64;
        match self.phase.clone() {
            Phase::Idle => {
                let Some(r) = self.robot else { return };
                if r.vacuum_on != 0 || r.vacuum_ok != 0 {
                    // Started (or restarted) with the vacuum on: a parcel may hang at the
                    // gripper, and no planned path knows it. Stop; a person clears it.
                    tracing::warn!(
                        "the robot reports the vacuum on at start: a parcel may be held; \
                         not moving (clear the gripper, then restart the sequencer)"
                    );
                    self.enter_failed(PickFailure::RobotFault, now);
                } else if r.velocity.iter().all(|v| v.abs() < 1e-3) {
                    // At rest: a path left by a former incarnation is finished.
                    self.go_scan(now);
                }
            }
            Phase::Moving(run) => self.advance_motion(run, now),
            Phase::Reconnecting {
                run,
                from,
                request,
                since_ns,
            } => self.advance_reconnection(run, from, request, since_ns, now),
            Phase::Settling { until_ns } => {
                if now >= until_ns {
                    self.trigger_scan(now);
                }
            }
            Phase::Scanning { trigger_ns } => {
                let fresh = self
                    .vision
                    .filter(|v| v.cloud_stamp_ns >= trigger_ns && v.stamp_ns >= trigger_ns);
                match fresh {
                    Some(list) => {
                        self.vision = None;
                        self.on_vision(list, now);
                    }
                    None if now.saturating_sub(trigger_ns) > cfg_ns(self.config.timeouts.scan) => {
                        self.fail(PickFailure::Timeout, now);
                        self.next_attempt(now);
                    }
                    None => {}
                }
            }
            Phase::WaitRanked { since_ns } => {
                let Some(scan) = self.scan_list else {
                    self.go_scan(now);
                    return;
                };
                let ranked = self.ranked.filter(|r| {
                    r.cloud_sequence == scan.cloud_sequence
                        && r.cloud_stamp_ns == scan.cloud_stamp_ns
                });
                match ranked {
                    Some(r) => {
                        self.scan_ranked = Some(r);
                        if r.candidates == 0 {
                            self.fail(PickFailure::NoReachableGrasp, now);
                            self.next_attempt(now);
                        } else {
                            self.request_plan(now, None);
                        }
                    }
                    None if now.saturating_sub(since_ns) > cfg_ns(self.config.timeouts.rank) => {
                        self.fail(PickFailure::Timeout, now);
                        self.next_attempt(now);
                    }
                    None => {}
                }
            }
            Phase::WaitPlan { request, since_ns } => {
                if let Some((header, wps)) = self.plan.take() {
                    self.on_plan(&request, &header, &wps, now);
                } else if now.saturating_sub(since_ns) > cfg_ns(self.config.timeouts.plan) {
                    self.fail(PickFailure::Timeout, now);
                    self.next_attempt(now);
                }
            }
            Phase::Gripping { since_ns } => {
                let ok = self
                    .robot
                    .is_some_and(|r| r.vacuum_ok != 0 && r.stamp_ns >= self.vacuum_on_ns);
                if ok {
                    self.vacuum_missing_since = None;
                    let p = pieces(&self.segments.transfer, self.config.max_path_waypoints);
                    self.start_motion(Motion::Transfer, p, now);
                } else if now.saturating_sub(since_ns) > cfg_ns(self.config.vacuum_build_up) {
                    self.out.vacuum = Some(VacuumCommand { on: 0 });
                    if let Some(a) = &self.attempt {
                        let g = a.grasp.pose;
                        // The cup axis (the pose's z) in the world, for comparison with what
                        // the robot reached and the surface really there.
                        let (x, y, z, w) = (g.qx, g.qy, g.qz, g.qw);
                        let axis = [
                            2.0 * (x * z + w * y),
                            2.0 * (y * z - w * x),
                            1.0 - 2.0 * (x * x + y * y),
                        ];
                        tracing::info!(
                            candidate = a.grasp.id,
                            "no vacuum at the grasp planned at ({:.3}, {:.3}, {:.3}), cup axis \
                             ({:.3}, {:.3}, {:.3}), fit error {:.2e} m², coverage {:.2}",
                            g.x,
                            g.y,
                            g.z,
                            axis[0],
                            axis[1],
                            axis[2],
                            a.grasp.mse_m2,
                            a.grasp.coverage
                        );
                        // Where the robot is against where the approach ends (joints).
                        if let (Some(r), Some(end)) = (self.robot, self.segments.approach.last()) {
                            tracing::info!(
                                "robot at {:.3?}, the approach ends at {:.3?}",
                                r.position,
                                end.position
                            );
                        }
                    }
                    self.fail(PickFailure::NoVacuum, now);
                    // Back out along the approach, in reverse, to where it started.
                    // Stopping at each waypoint: the blends were checked forwards only.
                    let mut back: Vec<PlanWaypoint> = self
                        .segments
                        .approach
                        .iter()
                        .rev()
                        .map(|w| PlanWaypoint { stop: 1, ..*w })
                        .collect();
                    back.remove(0);
                    if back.is_empty() {
                        self.next_attempt(now);
                    } else {
                        self.start_motion(
                            Motion::BackOut,
                            pieces(&back, self.config.max_path_waypoints),
                            now,
                        );
                    }
                }
            }
            Phase::Releasing { until_ns } => {
                if now >= until_ns {
                    let p = pieces(&self.segments.retreat, self.config.max_path_waypoints);
                    self.start_motion(Motion::Retreat, p, now);
                }
            }
            Phase::WaitingForOperator { help, since_ns } => {
                if let Some(g) = self.operator.take() {
                    if g.kind == GraspKind::ByHand as u32 {
                        self.cleared_by_hand(&help, now);
                    } else if finite_pose(&g) {
                        self.take_operator_grasp(&help, g, now);
                    } else {
                        tracing::warn!("operator grasp with a non-finite pose ignored");
                    }
                } else if let Some(t) = self.config.timeouts.operator
                    && now.saturating_sub(since_ns) > cfg_ns(t)
                {
                    self.ask_for_help(now);
                }
            }
            Phase::EmptyWait { until_ns } => {
                // An answer is planned against a fresh scan, not the one that looked empty
                // (a refill may have come in meanwhile: then the new contents are unloaded
                // as usual and the answer is dropped).
                let answered = match (self.operator.take(), self.empty_help) {
                    (Some(g), Some(help)) if g.kind == GraspKind::ByHand as u32 => {
                        // What the sensors missed is out: look again (and ask again if
                        // the container still looks empty).
                        self.cleared_by_hand(&help, now);
                        return;
                    }
                    (Some(g), Some(help)) if finite_pose(&g) => {
                        self.empty_answer = Some((help, g));
                        true
                    }
                    (Some(_), _) => {
                        tracing::warn!("operator grasp with a non-finite pose ignored");
                        false
                    }
                    (None, _) => false,
                };
                if answered || (now >= until_ns && !self.config.end_on_empty) {
                    self.go_scan(now);
                } else if now >= until_ns {
                    // Nobody pointed at anything: the container is empty.
                    self.job_done(now);
                }
            }
            Phase::Done | Phase::Failed => {}
        }
    }

    fn on_vision(&mut self, list: GraspListHeader, now: u64) {
        let status = VisionStatus::from_u32(list.status);
        if status != Some(VisionStatus::EmptyContainer) {
            self.empty_help = None;
            self.empty_answer = None;
        }
        match status {
            Some(VisionStatus::EmptyContainer) => {
                // Not a failed pick: the attempt never started.
                self.attempt = None;
                self.counters.attempts -= 1;
                // The sensors may miss a parcel (in a wall's shadow a laser sees none of
                // it: the soak of session 14 waited by such a container for half an hour,
                // and the README cell with seed 8 ended "empty" with one parcel left): the
                // operator, who sees into the container, is asked once while it looks
                // empty — `NoGrasp` with no failures in a row — and may point at what is
                // left. Unanswered, the job ends (`end_on_empty`, after `empty_confirm`) or
                // the container is scanned again (after `empty_rescan_period`).
                let ask = self.empty_help.is_none()
                    && (!self.config.end_on_empty || self.config.empty_confirm > 0.0);
                if let Some((help, g)) = self.empty_answer.take() {
                    // Still looks empty: the operator's grasp, with this scan.
                    self.take_operator_grasp(&help, g, now);
                } else if self.config.end_on_empty && !ask {
                    self.job_done(now);
                } else {
                    let wait = if self.config.end_on_empty {
                        self.config.empty_confirm
                    } else {
                        // Each empty spell ends a job of its own (a refill starts the next).
                        self.event(SequencerEventKind::JobDone, PickFailure::None, now);
                        self.config.empty_rescan_period
                    };
                    if ask {
                        self.empty_help = Some(self.send_help(PickFailure::NoGrasp, 0, now));
                    }
                    let until_ns = now + (wait * 1e9) as u64;
                    self.set_phase(Phase::EmptyWait { until_ns }, now);
                    if ask {
                        self.event(SequencerEventKind::HelpRequested, PickFailure::NoGrasp, now);
                    }
                }
            }
            Some(VisionStatus::Ok) if list.candidates > 0 => {
                self.scan_list = Some(list);
                self.set_phase(Phase::WaitRanked { since_ns: now }, now);
            }
            Some(VisionStatus::Ok) => {
                self.scan_list = Some(list);
                self.fail(PickFailure::NoGrasp, now);
                self.next_attempt(now);
            }
            Some(VisionStatus::NotLocalised) => {
                self.fail(PickFailure::NotLocalised, now);
                self.next_attempt(now);
            }
            Some(VisionStatus::BadCloud) | None => {
                self.fail(PickFailure::NoGrasp, now);
                self.next_attempt(now);
            }
        }
    }

    fn on_plan(
        &mut self,
        request: &PlanRequest,
        header: &PickPlanHeader,
        wps: &[PlanWaypoint],
        now: u64,
    ) {
        if let Some(a) = &mut self.attempt {
            a.planning_s = if header.planning_s.is_finite() {
                header.planning_s
            } else {
                0.0
            };
        }
        let status = PlanStatus::from_u32(header.status);
        if status != Some(PlanStatus::Ok) {
            let reason = match status {
                Some(PlanStatus::NoCandidates) => PickFailure::NoReachableGrasp,
                Some(PlanStatus::NoSnapshot) => PickFailure::Timeout,
                _ => PickFailure::NoPath,
            };
            tracing::info!(
                "planner: {}",
                status.map_or("unknown status", |s| s.as_str())
            );
            self.fail(reason, now);
            self.next_attempt(now);
            return;
        }
        let n = (header.waypoints as usize).min(wps.len());
        let plan = if header.speed_scale > 0.0 && header.speed_scale <= 1.0 {
            split_plan(&wps[..n])
        } else {
            Err(format!(
                "speed scale {} is not in (0, 1]",
                header.speed_scale
            ))
        };
        match plan {
            Ok(segments) => {
                self.plan_speed_scale = header.speed_scale;
                self.plan_request = request.request_id;
                if let Some(a) = &mut self.attempt {
                    a.grasp = header.grasp;
                    a.rank = request.skip.saturating_add(header.rank);
                }
                // A flange camera's sweep begins at the scan pose, whatever the plan says.
                self.plan_out_of_view =
                    header.ends_out_of_view == 1 && self.config.scan_sweep.is_empty();
                if self.plan_out_of_view {
                    self.out_of_view = segments
                        .retreat
                        .last()
                        .map(|w| w.position)
                        .or(self.out_of_view);
                }
                let p = pieces(&segments.approach, self.config.max_path_waypoints);
                self.segments = segments;
                self.start_motion(Motion::Approach, p, now);
            }
            Err(e) => {
                tracing::warn!("unusable plan: {e}");
                self.fail(PickFailure::NoPath, now);
                self.next_attempt(now);
            }
        }
    }

    fn advance_motion(&mut self, mut run: PathRun, now: u64) {
        if now.saturating_sub(run.sent_ns) > (self.config.timeouts.motion * 1e9) as u64 {
            tracing::warn!(path = run.id, "motion {:?} timed out", run.motion);
            self.enter_failed(PickFailure::Timeout, now);
            return;
        }
        // Carrying: watch the vacuum.
        if run.motion == Motion::Transfer
            && let Some(r) = self.robot
        {
            if r.vacuum_ok == 0 {
                let since = *self.vacuum_missing_since.get_or_insert(now);
                if now.saturating_sub(since) >= (self.config.vacuum_loss_confirm * 1e9) as u64 {
                    self.fail(PickFailure::VacuumLost, now);
                }
            } else {
                self.vacuum_missing_since = None;
            }
        }
        let mut lost = false;
        let mut done = false;
        if let Some(sp) = self.setpoint {
            if sp.path_id == run.id {
                run.seen = true;
                run.waypoint = sp.waypoint as usize;
                if let Some(a) = &mut self.attempt
                    && run.motion == Motion::Approach
                {
                    a.motion_ns.get_or_insert(now);
                    a.robot_start_ns.get_or_insert(sp.stamp_ns);
                }
                match MotionState::from_u32(sp.state) {
                    Some(MotionState::Done) => {
                        done = true;
                        if let Some(a) = &mut self.attempt {
                            a.robot_end_ns = sp.stamp_ns;
                        }
                    }
                    Some(MotionState::Aborted | MotionState::Idle) => lost = true,
                    _ => {}
                }
            } else if run.seen
                || now.saturating_sub(run.sent_ns) > (self.config.resend_after * 1e9) as u64
            {
                lost = true;
            }
        } else if run.refused
            || now.saturating_sub(run.sent_ns) > (self.config.resend_after * 1e9) as u64
        {
            lost = true;
        }
        if lost {
            if run.resends >= self.config.max_resends {
                tracing::warn!(path = run.id, "path lost {} times", run.resends + 1);
                self.enter_failed(PickFailure::PathRefused, now);
                return;
            }
            run.resends += 1;
            self.counters.resends += 1;
            // Continue from the waypoint it was heading for, over a way back the planner
            // checked: the robot braked off the planned line.
            let from = run.waypoint.min(run.sent.len().saturating_sub(1));
            tracing::info!(
                path = run.id,
                "path lost; once the robot is at rest, the way back to waypoint {from} is planned"
            );
            self.phase = Phase::Reconnecting {
                run,
                from,
                request: None,
                since_ns: now,
            };
            return;
        }
        if !done {
            self.phase = Phase::Moving(run);
            return;
        }
        if run.piece + 1 < run.pieces.len() {
            run.piece += 1;
            run.sent = run.pieces[run.piece].waypoints.clone();
            run.mode = run.pieces[run.piece].mode;
            run.resends = 0;
            self.send_path(&mut run, now);
            self.phase = Phase::Moving(run);
            return;
        }
        self.motion_done(run.motion, now);
    }

    /// Waits for the robot to stop, asks the planner for the way back to waypoint `from` of
    /// `run`'s path out, and sends that way and the rest of the path (stopping at each
    /// waypoint: the planner checked the blended trajectory from the piece's start only).
    fn advance_reconnection(
        &mut self,
        mut run: PathRun,
        from: usize,
        request: Option<PlanRequest>,
        since_ns: u64,
        now: u64,
    ) {
        if now.saturating_sub(since_ns) > (self.config.timeouts.motion * 1e9) as u64 {
            tracing::warn!("no way back onto the path of {:?} in time", run.motion);
            self.enter_failed(PickFailure::Timeout, now);
            return;
        }
        let keep = |request| Phase::Reconnecting {
            run: run.clone(),
            from,
            request,
            since_ns,
        };
        let Some(request) = request else {
            let Some(robot) = self
                .robot
                .filter(|r| r.velocity.iter().all(|v| v.abs() < 1e-3))
            else {
                self.phase = keep(None);
                return;
            };
            let Some(&goal) = run.sent.get(from) else {
                self.enter_failed(PickFailure::PathRefused, now);
                return;
            };
            let (segment, plan_request_id) = match run.motion {
                Motion::ToScan => (PickSegment::Retreat, 0),
                Motion::Approach | Motion::BackOut => (PickSegment::Approach, self.plan_request),
                Motion::Transfer => (PickSegment::Transfer, self.plan_request),
                Motion::Retreat => (PickSegment::Retreat, self.plan_request),
            };
            // The plan's grasp goes with the request: a planner that restarted since, and
            // lost the plan, makes it again from the grasp (it needs the held parcel).
            let grasp = (plan_request_id != 0)
                .then(|| self.attempt.map(|a| a.grasp))
                .flatten();
            let request = PlanRequest {
                stamp_ns: now,
                request_id: self.id(),
                start: robot.position,
                budget_s: self.config.plan_budget,
                kind: PlanKind::Reconnect as u32,
                segment: segment as u32,
                plan_request_id,
                goal,
                grasp_given: u32::from(grasp.is_some()),
                grasp: grasp.unwrap_or_default(),
                ..PlanRequest::default()
            };
            self.out.plan_request = Some(request);
            self.plan = None;
            self.phase = keep(Some(request));
            return;
        };
        let Some((header, wps)) = self.plan.take() else {
            // No answer: a planner killed with the request in hand never gives one (its
            // restarted process did not see it). Asked again after `timeouts.plan`, until the
            // motion's time-out.
            if now.saturating_sub(request.stamp_ns) > (self.config.timeouts.plan * 1e9) as u64 {
                tracing::info!(
                    request = request.request_id,
                    "no answer about the way back in time: asked again"
                );
                self.phase = keep(None);
            } else {
                self.phase = keep(Some(request));
            }
            return;
        };
        if PlanStatus::from_u32(header.status) != Some(PlanStatus::Ok) || header.waypoints == 0 {
            tracing::warn!(
                "planner: no way back onto the path of {:?} ({})",
                run.motion,
                PlanStatus::from_u32(header.status).map_or("unknown status", |s| s.as_str())
            );
            self.enter_failed(PickFailure::PathRefused, now);
            return;
        }
        let n = (header.waypoints as usize).min(wps.len());
        let mut sent: Vec<Joints> = wps[..n].iter().map(|w| w.position).collect();
        sent.extend_from_slice(&run.sent[from + 1..]);
        if from > 0 || run.resends > 0 {
            tracing::info!(
                "back onto the path of {:?} at waypoint {from} over {n} checked waypoints",
                run.motion
            );
        }
        run.sent = sent;
        run.mode = PathMode::StopAtEach;
        self.send_path(&mut run, now);
        self.phase = Phase::Moving(run);
    }

    fn motion_done(&mut self, motion: Motion, now: u64) {
        match motion {
            Motion::ToScan => {
                let until_ns = now + (self.config.settle_time * 1e9) as u64;
                self.set_phase(Phase::Settling { until_ns }, now);
            }
            Motion::Approach => {
                self.out.vacuum = Some(VacuumCommand { on: 1 });
                self.vacuum_on_ns = now;
                self.set_phase(Phase::Gripping { since_ns: now }, now);
            }
            Motion::Transfer => {
                self.out.vacuum = Some(VacuumCommand { on: 0 });
                // Out of the sensors' view from here on: the next scan is taken now, while the
                // parcel is let go and the robot retreats (not after a lost parcel: the cycle
                // scans anew once it is back).
                let more = self
                    .config
                    .max_picks
                    .is_none_or(|m| self.counters.picks + 1 < m);
                if self.plan_out_of_view
                    && more
                    && self.attempt.is_some_and(|a| a.failure.is_none())
                {
                    self.out.scan = Some(ScanTrigger {
                        stamp_ns: now,
                        request_id: self.id(),
                    });
                    self.early_scan = Some(now);
                }
                let until_ns = now + (self.config.release_time * 1e9) as u64;
                self.set_phase(Phase::Releasing { until_ns }, now);
            }
            Motion::Retreat => {
                if self.attempt.is_some_and(|a| a.failure.is_some()) {
                    self.next_attempt(now);
                    return;
                }
                self.counters.picks += 1;
                self.counters.failures_in_row = 0;
                self.last_failure = PickFailure::None;
                self.report(true, PickFailure::None, now);
                self.event(SequencerEventKind::PickDone, PickFailure::None, now);
                self.attempt = None;
                if self
                    .config
                    .max_picks
                    .is_some_and(|m| self.counters.picks >= m)
                {
                    self.job_done(now);
                } else if let Some(trigger_ns) = self.early_scan.take() {
                    // The scan taken during the release: the next attempt begins now (its
                    // scan-to-motion is the wait for perception and planning from here).
                    self.begin_scan_attempt(now);
                    self.set_phase(Phase::Scanning { trigger_ns }, now);
                } else {
                    self.go_scan(now);
                }
            }
            Motion::BackOut => self.next_attempt(now),
        }
    }
}
