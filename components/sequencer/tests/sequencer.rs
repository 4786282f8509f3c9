//! The sequencer's state machine driven by scripted inputs: every peer (vision, strategy,
//! planner, motion generator, robot, operator) is played by the test.

use kiste_interfaces::picking::{
    GraspCandidate, GraspKind, GraspListHeader, HelpRequest, PickFailure, PickPlanHeader,
    PickReport, PickSegment, PlanKind, PlanRequest, PlanStatus, PlanWaypoint, SequencerEvent,
    SequencerEventKind, SequencerState, VisionStatus,
};
use kiste_interfaces::{
    JointSetpoint, Joints, MotionState, PathHeader, PathMode, PathRejectReason, PathRejection,
    RobotState, Waypoint, robot_faults,
};
use kiste_sequencer::{Inputs, Motion, OperatorGrasp, Outputs, Sequencer, SequencerConfig};

const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;
const T0: u64 = 1_000 * S;

const SCAN: Joints = [0.0, -1.3, 1.6, 0.0, 1.3, 0.0];
const PRE: Joints = [0.1, -1.0, 1.4, 0.0, 1.2, 0.1];
const GRASP: Joints = [0.1, -0.9, 1.4, 0.0, 1.1, 0.1];
const LIFT: Joints = [0.1, -1.1, 1.4, 0.0, 1.3, 0.1];
const DROP: Joints = [-1.2, -1.2, 1.5, 0.0, 1.2, 0.0];
const PLACE: Joints = [-1.2, -1.0, 1.5, 0.0, 1.1, 0.0];

/// The scripted cell around one sequencer: the latest robot state and set-point, a clock,
/// and everything the sequencer sent.
struct Cell {
    seq: Sequencer,
    now: u64,
    robot: RobotState,
    setpoint: JointSetpoint,
    scans: Vec<(u64, u64)>,
    requests: Vec<PlanRequest>,
    paths: Vec<(PathHeader, Vec<Waypoint>)>,
    vacuum: Vec<u32>,
    events: Vec<SequencerEvent>,
    picks: Vec<PickReport>,
    help: Vec<HelpRequest>,
    cloud: u64,
    /// What the planner's answers say of where their plans end (`ends_out_of_view`).
    ends_out_of_view: u32,
}

impl Cell {
    fn new(config: SequencerConfig) -> Cell {
        Cell {
            seq: Sequencer::new(config, 1).unwrap(),
            now: T0,
            robot: RobotState {
                stamp_ns: T0,
                enabled: 1,
                ..RobotState::default()
            },
            setpoint: JointSetpoint::default(),
            scans: Vec::new(),
            requests: Vec::new(),
            paths: Vec::new(),
            vacuum: Vec::new(),
            events: Vec::new(),
            picks: Vec::new(),
            help: Vec::new(),
            cloud: 0,
            ends_out_of_view: 0,
        }
    }

    fn record(&mut self, out: Outputs) -> Outputs {
        if let Some(s) = out.scan {
            self.scans.push((s.request_id, s.stamp_ns));
        }
        if let Some(r) = out.plan_request {
            self.requests.push(r);
        }
        if let Some(p) = &out.path {
            self.paths.push(p.clone());
        }
        if let Some(v) = out.vacuum {
            self.vacuum.push(v.on);
        }
        self.events.extend(out.events.iter().copied());
        self.picks.extend(out.picks.iter().copied());
        if let Some(h) = out.help {
            self.help.push(h);
        }
        out
    }

    /// Advances the clock by `dt_ns` and steps with the standing robot state and set-point
    /// plus `extra`.
    fn step_with(&mut self, dt_ns: u64, extra: Inputs<'_>) -> Outputs {
        self.now += dt_ns;
        self.robot.stamp_ns = self.now;
        let robot = self.robot;
        let setpoint = self.setpoint;
        let inputs = Inputs {
            robot: Some(&robot),
            setpoint: Some(&setpoint),
            ..extra
        };
        let out = self.seq.step(&inputs, self.now);
        self.record(out)
    }

    fn step(&mut self, dt_ns: u64) -> Outputs {
        self.step_with(dt_ns, Inputs::default())
    }

    fn last_path(&self) -> (PathHeader, Vec<Waypoint>) {
        self.paths.last().cloned().expect("a path was sent")
    }

    /// The motion generator runs the last path to its end: moving, then done at its last
    /// waypoint, where the robot now stands.
    fn run_path(&mut self) {
        let (h, wps) = self.last_path();
        self.setpoint = JointSetpoint {
            stamp_ns: self.now,
            path_id: h.path_id,
            state: MotionState::Moving as u32,
            waypoint: 0,
            progress: 0.1,
            ..JointSetpoint::default()
        };
        self.step(12 * MS);
        let end = wps.last().unwrap().position;
        self.robot.position = end;
        self.setpoint = JointSetpoint {
            stamp_ns: self.now + 500 * MS,
            position: end,
            path_id: h.path_id,
            state: MotionState::Done as u32,
            waypoint: (wps.len() - 1) as u32,
            progress: 1.0,
            ..JointSetpoint::default()
        };
        self.step(500 * MS);
    }

    /// The motion generator reports the last path moving, heading for `waypoint`, for one
    /// 12 ms step; returns that path's header.
    fn moving_on_last_path(&mut self, waypoint: u32) -> PathHeader {
        let (h, _) = self.last_path();
        self.setpoint = JointSetpoint {
            path_id: h.path_id,
            state: MotionState::Moving as u32,
            waypoint,
            ..JointSetpoint::default()
        };
        self.step(12 * MS);
        h
    }

    /// Runs paths until the sequencer leaves `motion`.
    fn run_motion(&mut self, motion: Motion) -> usize {
        let mut n = 0;
        while self.seq.motion() == Some(motion) {
            self.run_path();
            n += 1;
            assert!(n < 20, "motion {motion:?} never ends");
        }
        n
    }

    /// Vision answers the last scan with `candidates` and `status`.
    fn vision(&mut self, status: VisionStatus, candidates: u32) -> GraspListHeader {
        self.cloud += 1;
        let (_, trigger) = *self.scans.last().expect("a scan was triggered");
        let list = GraspListHeader {
            stamp_ns: self.now + 200 * MS,
            cloud_stamp_ns: trigger + 100 * MS,
            cloud_sequence: self.cloud,
            status: status as u32,
            candidates,
            ..GraspListHeader::default()
        };
        self.step_with(
            200 * MS,
            Inputs {
                grasps: Some(&list),
                ..Inputs::default()
            },
        );
        list
    }

    /// The operator points at `grasp` (written now).
    fn point_at(&mut self, grasp: &GraspCandidate) {
        let written_ns = self.now;
        self.step_with(
            MS,
            Inputs {
                operator: Some(OperatorGrasp { grasp, written_ns }),
                ..Inputs::default()
            },
        );
    }

    /// The strategy answers `vision` with `candidates` ranked ones.
    fn ranked(&mut self, vision: &GraspListHeader, candidates: u32) {
        let ranked = GraspListHeader {
            candidates,
            stamp_ns: self.now + 50 * MS,
            ..*vision
        };
        self.step_with(
            50 * MS,
            Inputs {
                ranked: Some(&ranked),
                ..Inputs::default()
            },
        );
    }

    /// The planner answers the last request.
    fn plan(&mut self, status: PlanStatus, rank: u32, waypoints: &[PlanWaypoint]) {
        self.plan_at(status, rank, waypoints, 1.0);
    }

    /// The planner answers the last request with a plan checked at `speed_scale`.
    fn plan_at(
        &mut self,
        status: PlanStatus,
        rank: u32,
        waypoints: &[PlanWaypoint],
        speed_scale: f64,
    ) {
        let r = *self.requests.last().expect("a plan request");
        let header = PickPlanHeader {
            stamp_ns: self.now + 300 * MS,
            request_id: r.request_id,
            status: status as u32,
            waypoints: waypoints.len() as u32,
            grasp: GraspCandidate {
                id: 40 + rank,
                score: 2.5,
                ..GraspCandidate::default()
            },
            rank,
            tried: rank + 1,
            ends_out_of_view: self.ends_out_of_view,
            cloud_sequence: r.cloud_sequence,
            planning_s: 0.25,
            speed_scale,
            ..PickPlanHeader::default()
        };
        self.step_with(
            300 * MS,
            Inputs {
                plan: Some((&header, waypoints)),
                ..Inputs::default()
            },
        );
    }

    /// The planner answers the last request, a reconnection, with `way` (the last
    /// waypoint the goal) or `status`.
    fn reconnect(&mut self, status: PlanStatus, way: &[Joints]) {
        let r = *self.requests.last().expect("a plan request");
        assert_eq!(r.kind, PlanKind::Reconnect as u32, "{r:?}");
        let wps: Vec<PlanWaypoint> = way
            .iter()
            .map(|&q| wp(q, PickSegment::from_u32(r.segment).unwrap(), 1))
            .collect();
        let header = PickPlanHeader {
            stamp_ns: self.now + 5 * MS,
            request_id: r.request_id,
            status: status as u32,
            waypoints: wps.len() as u32,
            speed_scale: 1.0,
            ..PickPlanHeader::default()
        };
        self.step_with(
            5 * MS,
            Inputs {
                plan: Some((&header, &wps)),
                ..Inputs::default()
            },
        );
    }

    /// The planner finds the straight line to the scan pose free.
    fn line_to_scan_checked(&mut self) {
        let r = *self.requests.last().expect("a plan request");
        assert_eq!(r.goal, SCAN);
        assert_eq!(r.plan_request_id, 0, "not a plan's path");
        self.reconnect(PlanStatus::Ok, &[SCAN]);
    }

    fn states_entered(&self) -> Vec<SequencerState> {
        self.events
            .iter()
            .filter(|e| e.kind == SequencerEventKind::StateEntered as u32)
            .map(|e| SequencerState::from_u32(e.state).unwrap())
            .collect()
    }

    fn failures(&self) -> Vec<PickFailure> {
        self.events
            .iter()
            .filter(|e| e.kind == SequencerEventKind::PickFailed as u32)
            .map(|e| PickFailure::from_u32(e.reason).unwrap())
            .collect()
    }

    /// From Idle at the scan pose up to a triggered scan.
    fn reach_scan(&mut self) {
        self.robot.position = SCAN;
        self.step(MS);
        assert_eq!(self.seq.state(), SequencerState::ToScanPose);
        self.step(400 * MS); // settle_time 0.3 s
        assert_eq!(self.seq.state(), SequencerState::Scanning);
    }

    /// A scan with candidates, ranked, planned (rank 0), up to Approaching.
    fn reach_approach(&mut self) {
        let v = self.vision(VisionStatus::Ok, 5);
        assert_eq!(self.seq.state(), SequencerState::Planning);
        self.ranked(&v, 3);
        assert_eq!(
            self.requests.last().unwrap().cloud_sequence,
            v.cloud_sequence
        );
        self.plan(PlanStatus::Ok, 0, &plan_waypoints());
        assert_eq!(self.seq.state(), SequencerState::Approaching);
    }
}

fn wp(position: Joints, segment: PickSegment, stop: u32) -> PlanWaypoint {
    PlanWaypoint {
        position,
        segment: segment as u32,
        stop,
    }
}

/// Approach: scan → pre-grasp (stop) → grasp (stop); transfer: lift (stop) → above the
/// drop-off → place (stop); retreat: scan pose.
fn plan_waypoints() -> Vec<PlanWaypoint> {
    use PickSegment::*;
    vec![
        wp(SCAN, Approach, 0),
        wp(PRE, Approach, 1),
        wp(GRASP, Approach, 1),
        wp(LIFT, Transfer, 1),
        wp(DROP, Transfer, 0),
        wp(PLACE, Transfer, 1),
        wp(SCAN, Retreat, 1),
    ]
}

fn config() -> SequencerConfig {
    SequencerConfig {
        scan_pose: SCAN,
        settle_time: 0.3,
        max_failures: 3,
        ..SequencerConfig::default()
    }
}

fn positions(wps: &[Waypoint]) -> Vec<Joints> {
    wps.iter().map(|w| w.position).collect()
}

#[test]
fn happy_path_runs_every_state_of_the_cycle_and_reports_the_pick() {
    let mut c = Cell::new(config());
    // Away from the scan pose: a path there first.
    c.robot.position = [0.5, -1.0, 1.0, 0.0, 1.0, 0.0];
    c.step(MS);
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
    c.line_to_scan_checked();
    assert_eq!(positions(&c.last_path().1), [SCAN]);
    c.run_motion(Motion::ToScan);
    assert!(c.scans.is_empty(), "settles before scanning");
    c.step(200 * MS);
    assert!(c.scans.is_empty());
    c.step(200 * MS);
    assert_eq!(c.scans.len(), 1);
    let scan_ns = c.scans[0].1;

    let v = c.vision(VisionStatus::Ok, 5);
    assert_eq!(c.seq.state(), SequencerState::Planning);
    assert_eq!(c.requests.len(), 1, "waits for the ranked list");
    c.ranked(&v, 3);
    let r = *c.requests.last().unwrap();
    assert_eq!((r.skip, r.grasp_given, r.cloud_sequence), (0, 0, 1));
    assert_eq!(r.start, SCAN);
    assert!(r.request_id != 0);

    c.plan(PlanStatus::Ok, 0, &plan_waypoints());
    assert_eq!(c.seq.state(), SequencerState::Approaching);
    // The approach in two paths, split at the pre-grasp stop: the run to it blended (the
    // planner checked it so), the grasp reached stopping.
    assert_eq!(positions(&c.last_path().1), [SCAN, PRE]);
    assert_eq!(c.last_path().0.mode, PathMode::Blend as u32);
    let motion_ns = c.now;
    assert_eq!(c.run_motion(Motion::Approach), 2);
    assert_eq!(c.paths[c.paths.len() - 1].1[0].position, GRASP);
    assert_eq!(c.seq.state(), SequencerState::Gripping);
    assert_eq!(c.vacuum, [1]);
    // Vacuum builds up: lift and transfer.
    c.step(100 * MS);
    assert_eq!(c.seq.state(), SequencerState::Gripping);
    c.robot.vacuum_on = 1;
    c.robot.vacuum_ok = 1;
    c.step(100 * MS);
    assert_eq!(c.seq.state(), SequencerState::Transferring);
    assert_eq!(positions(&c.last_path().1), [LIFT]);
    assert_eq!(c.run_motion(Motion::Transfer), 2);
    assert_eq!(c.seq.state(), SequencerState::Releasing);
    assert_eq!(c.vacuum, [1, 0]);
    c.robot.vacuum_ok = 0;
    c.step(600 * MS); // release_time 0.5 s
    assert_eq!(c.seq.state(), SequencerState::Retreating);
    assert_eq!(positions(&c.last_path().1), [SCAN]);
    c.run_path();

    use SequencerState::*;
    assert_eq!(
        c.states_entered(),
        [
            ToScanPose,
            Scanning,
            Planning,
            Approaching,
            Gripping,
            Transferring,
            Releasing,
            Retreating,
            ToScanPose,
        ]
    );
    assert_eq!(c.picks.len(), 1);
    let p = c.picks[0];
    assert_eq!((p.attempt, p.succeeded, p.failure), (1, 1, 0));
    assert_eq!(p.grasp.id, 40);
    assert!((p.planning_s - 0.25).abs() < 1e-12);
    // First set-point of the approach one step (12 ms) after the plan arrived.
    assert!((p.scan_to_motion_s - (motion_ns + 12 * MS - scan_ns) as f64 * 1e-9).abs() < 1e-9);
    assert!(p.execution_s > 0.0 && p.total_s > p.execution_s);
    assert!((p.total_s - (c.now - scan_ns) as f64 * 1e-9).abs() < 1e-9);
    let done: Vec<&SequencerEvent> = c
        .events
        .iter()
        .filter(|e| e.kind == SequencerEventKind::PickDone as u32)
        .collect();
    assert_eq!(done.len(), 1);
    assert_eq!((done[0].picks, done[0].failed), (1, 0));
    // And the next cycle begins with a new scan.
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2);
    assert!(c.scans[1].0 > c.scans[0].0, "ids increase");
}

/// A plan that keeps the robot out of the sensors' view from the place pose on: the next
/// scan is taken as the parcel is let go, the next pick planned from where the retreat
/// ended, with no way back to the scan pose first — unless a flange camera's sweep needs the
/// scan pose.
#[test]
fn a_plan_that_ends_out_of_view_is_followed_by_a_scan_where_it_ends() {
    use PickSegment::*;
    // Straight up from the place pose, over the drop-off table.
    const UP: Joints = [-1.2, -1.1, 1.5, 0.0, 1.2, 0.0];
    let mut plan = plan_waypoints();
    plan.pop();
    plan.extend([wp(PLACE, Retreat, 1), wp(UP, Retreat, 1)]);
    // A pick up to the end of the transfer (the parcel over the table), then the rest.
    let transfer = |c: &mut Cell| {
        let v = c.vision(VisionStatus::Ok, 5);
        c.ranked(&v, 3);
        c.plan(PlanStatus::Ok, 0, &plan);
        c.run_motion(Motion::Approach);
        c.robot.vacuum_on = 1;
        c.robot.vacuum_ok = 1;
        c.step(100 * MS);
        c.run_motion(Motion::Transfer);
    };
    let release_and_retreat = |c: &mut Cell| {
        c.robot.vacuum_ok = 0;
        c.robot.vacuum_on = 0;
        c.step(600 * MS);
        assert_eq!(c.seq.state(), SequencerState::Retreating);
        c.run_motion(Motion::Retreat);
        assert_eq!(c.robot.position, UP);
    };
    let mut c = Cell::new(config());
    c.ends_out_of_view = 1;
    c.reach_scan();
    transfer(&mut c);
    // The next scan as the vacuum goes off, vision's answer while the robot retreats.
    assert_eq!(c.seq.state(), SequencerState::Releasing);
    assert_eq!(c.scans.len(), 2);
    let v = c.vision(VisionStatus::Ok, 5);
    release_and_retreat(&mut c);
    assert_eq!(c.picks.len(), 1);
    let (paths, requests) = (c.paths.len(), c.requests.len());
    // Back, the cycle goes on with that scan's list.
    assert_eq!(c.seq.state(), SequencerState::Planning);
    assert_eq!(c.scans.len(), 2);
    assert_eq!(
        (c.paths.len(), c.requests.len()),
        (paths, requests),
        "no way back to the scan pose"
    );
    c.ranked(&v, 3);
    let r = *c.requests.last().unwrap();
    assert_eq!(
        (r.start, r.cloud_sequence),
        (UP, v.cloud_sequence),
        "planned from there"
    );
    // Its scan-to-motion counts from the end of the last pick.
    let back_ns = c.picks[0].stamp_ns;
    c.plan(PlanStatus::Ok, 0, &plan);
    assert_eq!(c.seq.state(), SequencerState::Approaching);
    c.run_motion(Motion::Approach);
    c.robot.vacuum_on = 1;
    c.robot.vacuum_ok = 1;
    c.step(100 * MS);
    c.run_motion(Motion::Transfer);
    let last_vision = c.vision(VisionStatus::Ok, 5);
    release_and_retreat(&mut c);
    assert_eq!(c.picks.len(), 2);
    let p = c.picks[1];
    assert!(
        p.scan_to_motion_s > 0.0 && p.scan_to_motion_s < 1.0,
        "{p:?}"
    );
    assert!((p.total_s - (p.stamp_ns - back_ns) as f64 * 1e-9).abs() < 1e-9);
    // A failed plan where the retreat ended: scanned again there, after settling.
    assert_eq!(c.seq.state(), SequencerState::Planning);
    c.ranked(&last_vision, 3);
    c.plan(PlanStatus::NoPath, 0, &[]);
    let (scans, paths) = (c.scans.len(), c.paths.len());
    c.step(400 * MS);
    assert_eq!(c.scans.len(), scans + 1);
    assert_eq!(c.paths.len(), paths, "no way back to the scan pose");

    // With a flange camera's sweep the scan starts at the scan pose, whatever the plan says.
    let mut c = Cell::new(SequencerConfig {
        scan_sweep: vec![[0.2, -1.3, 1.6, 0.0, 1.3, 0.0]],
        ..config()
    });
    c.ends_out_of_view = 1;
    c.robot.position = SCAN;
    c.step(MS);
    c.step(400 * MS);
    c.reconnect(PlanStatus::Ok, &[[0.2, -1.3, 1.6, 0.0, 1.3, 0.0]]);
    c.run_motion(Motion::ToScan);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2);
    transfer(&mut c);
    assert_eq!(c.scans.len(), 2, "no scan during the release");
    release_and_retreat(&mut c);
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
    let r = *c.requests.last().unwrap();
    assert_eq!((r.kind, r.goal), (PlanKind::Reconnect as u32, SCAN));
}

#[test]
fn a_scan_sweep_takes_a_frame_at_each_pose_and_plans_from_the_last() {
    const SWEEP: [Joints; 2] = [
        [0.2, -1.3, 1.6, 0.0, 1.3, 0.0],
        [0.4, -1.3, 1.6, 0.0, 1.3, 0.0],
    ];
    let mut c = Cell::new(SequencerConfig {
        scan_sweep: SWEEP.to_vec(),
        ..config()
    });
    c.robot.position = SCAN;
    c.step(MS);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 1, "the first frame at the scan pose");
    for (k, pose) in SWEEP.iter().enumerate() {
        // On to the next pose, over a line the planner checked.
        assert_eq!(c.seq.state(), SequencerState::ToScanPose);
        let r = *c.requests.last().expect("the move is checked");
        assert_eq!(
            (r.kind, r.goal, r.plan_request_id),
            (PlanKind::Reconnect as u32, *pose, 0)
        );
        c.reconnect(PlanStatus::Ok, &[*pose]);
        assert_eq!(positions(&c.last_path().1), [*pose]);
        c.run_motion(Motion::ToScan);
        assert_eq!(c.scans.len(), k + 1, "settles before the frame");
        c.step(400 * MS);
        assert_eq!(c.scans.len(), k + 2);
    }
    assert_eq!(c.seq.state(), SequencerState::Scanning);
    // A cloud from before the last frame is not the fused one.
    let early = GraspListHeader {
        stamp_ns: c.now + 10 * MS,
        cloud_stamp_ns: c.scans[1].1 + MS,
        cloud_sequence: 9,
        status: VisionStatus::Ok as u32,
        candidates: 5,
        ..GraspListHeader::default()
    };
    c.step_with(
        20 * MS,
        Inputs {
            grasps: Some(&early),
            ..Inputs::default()
        },
    );
    assert_eq!(c.seq.state(), SequencerState::Scanning);
    let v = c.vision(VisionStatus::Ok, 5);
    c.ranked(&v, 3);
    let r = *c.requests.last().unwrap();
    assert_eq!(r.kind, PlanKind::Pick as u32);
    assert_eq!(r.start, SWEEP[1], "planned from where the sweep ended");
    c.plan(PlanStatus::Ok, 0, &plan_waypoints());
    assert_eq!(c.seq.state(), SequencerState::Approaching);
    let starts = c
        .events
        .iter()
        .filter(|e| {
            e.kind == SequencerEventKind::StateEntered as u32
                && e.state == SequencerState::Scanning as u32
        })
        .count();
    assert_eq!(starts, 1, "one scan of three frames");
}

#[test]
fn empty_container_ends_the_job() {
    let mut c = Cell::new(SequencerConfig {
        empty_confirm: 0.0,
        ..config()
    });
    c.reach_scan();
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.seq.state(), SequencerState::Done);
    assert!(c.help.is_empty(), "empty_confirm 0: nobody is asked");
    assert!(c.seq.finished());
    assert!(c.picks.is_empty(), "an empty container is no failed pick");
    assert!(
        c.events
            .iter()
            .any(|e| e.kind == SequencerEventKind::JobDone as u32)
    );
    // Nothing more happens.
    let n = c.events.len();
    c.step(60 * S);
    assert_eq!(c.events.len(), n);
    assert_eq!(c.scans.len(), 1);
    // (Without end_on_empty: the next tests.)
}

#[test]
fn an_empty_looking_container_ends_the_job_once_the_operator_had_time_to_point() {
    let mut c = Cell::new(SequencerConfig {
        empty_confirm: 10.0,
        ..config()
    });
    c.reach_scan();
    c.vision(VisionStatus::EmptyContainer, 0);
    // Asked whether anything is left, and waiting for the answer.
    assert_eq!(c.seq.state(), SequencerState::Idle);
    assert_eq!(c.help.len(), 1);
    assert_eq!(
        (c.help[0].reason, c.help[0].failures),
        (PickFailure::NoGrasp as u32, 0)
    );
    let job_done = |c: &Cell| {
        c.events
            .iter()
            .filter(|e| e.kind == SequencerEventKind::JobDone as u32)
            .count()
    };
    assert_eq!(job_done(&c), 0);
    // The operator points at a parcel the scan missed: a fresh scan, still empty, and the
    // operator's grasp is planned.
    c.step(3 * S);
    let mut grasp = GraspCandidate {
        id: 91,
        ..GraspCandidate::default()
    };
    grasp.pose.x = 1.6;
    c.point_at(&grasp);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2);
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.seq.state(), SequencerState::Planning);
    let r = *c.requests.last().unwrap();
    assert_eq!((r.grasp_given, r.grasp), (1, grasp));
    // Refused; the next empty-looking scan asks again, and nobody answering within
    // `empty_confirm` ends the job.
    c.plan(PlanStatus::NoPath, 0, &[]);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 3);
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.help.len(), 2);
    c.step(9 * S);
    assert_eq!(c.seq.state(), SequencerState::Idle);
    c.step(S + 100 * MS);
    assert_eq!(c.seq.state(), SequencerState::Done);
    assert!(c.seq.finished());
    assert_eq!(job_done(&c), 1);
    assert_eq!(c.scans.len(), 3, "no scan while waiting for the answer");
}

#[test]
fn an_empty_looking_container_asks_the_operator_once_and_plans_a_grasp_pointed_at() {
    let mut c = Cell::new(SequencerConfig {
        end_on_empty: false,
        empty_rescan_period: 5.0,
        ..config()
    });
    c.reach_scan();
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.seq.state(), SequencerState::Idle);
    // Asked whether anything is left: no grasp, no failure in a row.
    assert_eq!(c.help.len(), 1);
    let help = c.help[0];
    assert_eq!(
        (help.reason, help.failures),
        (PickFailure::NoGrasp as u32, 0)
    );
    // Unanswered, it looks again after the rescan period; still empty, it does not ask
    // again.
    c.step(4 * S);
    assert_eq!(c.scans.len(), 1);
    c.step(S);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2);
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.seq.state(), SequencerState::Idle);
    assert_eq!(c.help.len(), 1);
    // The operator points at a parcel in the sensor's shadow: a fresh scan at once, before
    // the period is up, and as that one still looks empty, the operator's grasp is planned.
    let mut grasp = GraspCandidate {
        id: 778,
        ..GraspCandidate::default()
    };
    grasp.pose.x = 1.45;
    let requests = c.requests.len();
    c.point_at(&grasp);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 3);
    assert_eq!(c.requests.len(), requests);
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.seq.state(), SequencerState::Planning);
    assert_eq!(c.requests.len(), requests + 1);
    let r = *c.requests.last().unwrap();
    assert_eq!((r.grasp_given, r.grasp), (1, grasp));
    // Refused: the next scan that looks empty asks again (an attempt came in between).
    c.plan(PlanStatus::NoPath, 0, &[]);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 4);
    c.vision(VisionStatus::EmptyContainer, 0);
    assert_eq!(c.help.len(), 2);
    assert!(c.help[1].request_id > help.request_id);
    // Answered, but the fresh scan sees a refilled container: the answer is dropped and
    // the new contents go the automatic way.
    c.point_at(&grasp);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 5);
    let v = c.vision(VisionStatus::Ok, 4);
    c.ranked(&v, 2);
    let r = *c.requests.last().unwrap();
    assert_eq!(r.grasp_given, 0, "{r:?}");
}

#[test]
fn parcels_cleared_by_hand_start_the_failures_over_with_a_fresh_scan() {
    let mut c = Cell::new(config());
    c.reach_scan();
    let fail_three_times = |c: &mut Cell| {
        for _ in 0..3 {
            let v = c.vision(VisionStatus::Ok, 4);
            c.ranked(&v, 2);
            c.plan(PlanStatus::NoPath, 0, &[]);
            if c.seq.state() == SequencerState::ToScanPose {
                c.step(400 * MS);
            }
        }
    };
    fail_three_times(&mut c);
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);
    assert_eq!(c.help.len(), 1);
    // The operator takes the parcel that blocks the pile out by hand.
    let scans = c.scans.len();
    let requests = c.requests.len();
    c.point_at(&GraspCandidate {
        id: 34,
        kind: GraspKind::ByHand as u32,
        ..GraspCandidate::default()
    });
    assert!(
        c.events
            .iter()
            .any(|e| e.kind == SequencerEventKind::ClearedByHand as u32)
    );
    c.step(400 * MS);
    assert_eq!(c.scans.len(), scans + 1, "a fresh scan");
    assert_eq!(
        c.requests.len(),
        requests,
        "nothing planned from the answer"
    );
    // Three failures again before the next request for help (not one).
    let v = c.vision(VisionStatus::Ok, 4);
    c.ranked(&v, 2);
    c.plan(PlanStatus::NoPath, 0, &[]);
    assert_ne!(c.seq.state(), SequencerState::WaitingForOperator);
    c.step(400 * MS);
    let v = c.vision(VisionStatus::Ok, 4);
    c.ranked(&v, 2);
    c.plan(PlanStatus::NoPath, 0, &[]);
    c.step(400 * MS);
    assert_eq!(c.help.len(), 1);
    let v = c.vision(VisionStatus::Ok, 4);
    c.ranked(&v, 2);
    c.plan(PlanStatus::NoPath, 0, &[]);
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);
    assert_eq!(c.help.len(), 2);
}

#[test]
fn no_path_rescans_then_asks_for_help_and_plans_the_operators_grasp() {
    let mut c = Cell::new(config());
    c.reach_scan();
    for n in 1..=3u32 {
        let v = c.vision(VisionStatus::Ok, 4);
        c.ranked(&v, 2);
        c.plan(PlanStatus::NoPath, 0, &[]);
        assert_eq!(c.failures().len(), n as usize);
        assert_eq!(*c.failures().last().unwrap(), PickFailure::NoPath);
        if n < 3 {
            // A new scan (after settling; the robot stays at the scan pose).
            assert_eq!(c.seq.state(), SequencerState::ToScanPose);
            c.step(400 * MS);
            assert_eq!(c.scans.len(), n as usize + 1);
        }
    }
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);
    assert_eq!(c.help.len(), 1);
    let help = c.help[0];
    assert_eq!(help.failures, 3);
    assert_eq!(help.reason, PickFailure::NoPath as u32);
    assert_eq!(help.cloud_sequence, 3);
    assert_eq!(c.picks.len(), 3);
    assert!(c.picks.iter().all(|p| p.succeeded == 0));
    assert_eq!(
        c.picks.iter().map(|p| p.attempt).collect::<Vec<_>>(),
        [1, 2, 3]
    );

    // It waits: no scan, no request.
    let requests = c.requests.len();
    c.step(30 * S);
    assert_eq!(c.requests.len(), requests);
    assert_eq!(c.scans.len(), 3);

    // A grasp written before the help request is stale.
    let mut grasp = GraspCandidate {
        id: 777,
        ..GraspCandidate::default()
    };
    grasp.pose.x = 2.1;
    c.step_with(
        MS,
        Inputs {
            operator: Some(OperatorGrasp {
                grasp: &grasp,
                written_ns: help.stamp_ns - 1,
            }),
            ..Inputs::default()
        },
    );
    assert_eq!(c.requests.len(), requests);
    assert_eq!(c.seq.counters().stale, 1);
    // A non-finite one is refused.
    let mut bad = grasp;
    bad.pose.qw = f64::NAN;
    c.step_with(
        MS,
        Inputs {
            operator: Some(OperatorGrasp {
                grasp: &bad,
                written_ns: c.now,
            }),
            ..Inputs::default()
        },
    );
    assert_eq!(c.requests.len(), requests);
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);
    // The operator's answer: a plan request for exactly that grasp.
    c.step_with(
        MS,
        Inputs {
            operator: Some(OperatorGrasp {
                grasp: &grasp,
                written_ns: c.now,
            }),
            ..Inputs::default()
        },
    );
    assert_eq!(c.seq.state(), SequencerState::Planning);
    let r = *c.requests.last().unwrap();
    assert_eq!(r.grasp_given, 1);
    assert_eq!(r.grasp, grasp);
    assert_eq!(r.cloud_sequence, 3);
    // Planned and picked: back to automatic, the failure count is reset.
    c.plan(PlanStatus::Ok, 0, &plan_waypoints());
    c.run_motion(Motion::Approach);
    c.robot.vacuum_ok = 1;
    c.step(100 * MS);
    c.run_motion(Motion::Transfer);
    c.step(600 * MS);
    c.run_motion(Motion::Retreat);
    let last = *c.picks.last().unwrap();
    assert_eq!(last.succeeded, 1);
    assert_eq!(c.seq.counters().failures_in_row, 0);
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
}

#[test]
fn operator_help_is_repeated_after_its_timeout() {
    let mut cfg = config();
    cfg.max_failures = 1;
    cfg.timeouts.operator = Some(10.0);
    let mut c = Cell::new(cfg);
    c.reach_scan();
    c.vision(VisionStatus::Ok, 0); // no grasp
    assert_eq!(c.failures(), [PickFailure::NoGrasp]);
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);
    c.step(9 * S);
    assert_eq!(c.help.len(), 1);
    c.step(2 * S);
    assert_eq!(c.help.len(), 2);
    assert!(c.help[1].request_id > c.help[0].request_id);
}

#[test]
fn no_vacuum_backs_out_and_plans_the_next_candidate() {
    let mut c = Cell::new(config());
    c.reach_scan();
    c.reach_approach();
    c.run_motion(Motion::Approach);
    assert_eq!(c.seq.state(), SequencerState::Gripping);
    // No vacuum-ok within vacuum_build_up (1.5 s).
    c.step(1_000 * MS);
    assert_eq!(c.seq.state(), SequencerState::Gripping);
    c.step(600 * MS);
    assert_eq!(c.failures(), [PickFailure::NoVacuum]);
    assert_eq!(c.vacuum, [1, 0]);
    assert_eq!(c.seq.state(), SequencerState::Retreating);
    // The approach in reverse, stopping at each waypoint (the blend was checked forwards
    // only): pre-grasp, then the start.
    assert_eq!(positions(&c.last_path().1), [PRE, SCAN]);
    assert_eq!(c.last_path().0.mode, PathMode::StopAtEach as u32);
    c.run_motion(Motion::BackOut);
    // The next candidate of the same list, no new scan.
    assert_eq!(c.seq.state(), SequencerState::Planning);
    assert_eq!(c.scans.len(), 1);
    let r = *c.requests.last().unwrap();
    assert_eq!(r.skip, 1);
    assert_eq!(r.start, SCAN);
    assert_eq!(c.picks.len(), 1);
    assert_eq!(c.picks[0].failure, PickFailure::NoVacuum as u32);
    // The planner answers with the candidate after it: absolute rank 1 + 1 = 2 next time.
    c.plan(PlanStatus::Ok, 1, &plan_waypoints());
    c.run_motion(Motion::Approach);
    c.step(1_600 * MS);
    c.run_motion(Motion::BackOut);
    // Three ranked candidates, ranks 0 and 2 failed: rank 3 does not exist → new scan.
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2);
    assert_eq!(c.picks.len(), 2);
}

#[test]
fn vacuum_lost_while_carrying_finishes_the_motion_and_rescans() {
    let mut c = Cell::new(config());
    c.reach_scan();
    c.reach_approach();
    c.run_motion(Motion::Approach);
    c.robot.vacuum_ok = 1;
    c.step(100 * MS);
    assert_eq!(c.seq.state(), SequencerState::Transferring);
    // One missing sample is not a loss (vacuum_loss_confirm 0.1 s).
    c.robot.vacuum_ok = 0;
    c.step(20 * MS);
    c.robot.vacuum_ok = 1;
    c.step(20 * MS);
    assert!(c.failures().is_empty());
    c.robot.vacuum_ok = 0;
    c.step(20 * MS);
    c.step(150 * MS);
    assert_eq!(c.failures(), [PickFailure::VacuumLost]);
    assert_eq!(c.picks.len(), 1);
    assert_eq!(c.picks[0].failure, PickFailure::VacuumLost as u32);
    // The planned transfer, release and retreat are finished (no unplanned motion).
    assert_eq!(c.seq.state(), SequencerState::Transferring);
    c.run_motion(Motion::Transfer);
    c.step(600 * MS);
    c.run_motion(Motion::Retreat);
    assert_eq!(c.picks.len(), 1, "no success report for a lost parcel");
    assert_eq!(c.seq.counters().picks, 0);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2, "a new scan: the scene changed");
}

#[test]
fn a_path_lost_while_carrying_is_resumed_over_the_planners_way_back() {
    let mut c = Cell::new(config());
    c.reach_scan();
    c.reach_approach();
    let pick = c.requests.last().unwrap().request_id;
    c.run_motion(Motion::Approach);
    c.robot.vacuum_ok = 1;
    c.step(100 * MS);
    assert_eq!(c.seq.state(), SequencerState::Transferring);
    assert_eq!(positions(&c.last_path().1), [LIFT]);
    c.run_path();
    // On the way to the drop-off the motion generator stalls: it aborts the path, the robot
    // brakes off the planned line and is still moving.
    assert_eq!(positions(&c.last_path().1), [DROP, PLACE]);
    let h = c.moving_on_last_path(0);
    let braked: Joints = [-0.5, -1.3, 1.45, 0.05, 1.25, 0.05];
    c.robot.position = braked;
    c.robot.velocity[0] = -0.3;
    c.setpoint.state = MotionState::Aborted as u32;
    let requests = c.requests.len();
    let paths = c.paths.len();
    c.step(12 * MS);
    c.step(12 * MS);
    assert_eq!(
        (c.requests.len(), c.paths.len()),
        (requests, paths),
        "nothing is planned or sent while the robot still moves"
    );
    assert_eq!(c.seq.state(), SequencerState::Transferring);
    c.robot.velocity[0] = 0.0;
    c.step(12 * MS);
    let r = *c.requests.last().unwrap();
    assert_eq!(
        (r.kind, r.plan_request_id, r.segment, r.start, r.goal),
        (
            PlanKind::Reconnect as u32,
            pick,
            PickSegment::Transfer as u32,
            braked,
            DROP
        ),
        "the way back to the waypoint it was heading for, checked as the transfer was"
    );
    // With the plan's grasp: a planner that lost the plan makes it again from it.
    assert_eq!((r.grasp_given, r.grasp.id), (1, 40));
    assert_eq!(c.paths.len(), paths);
    // No answer (the planner was killed with the request in hand): asked again after the
    // plan time-out, under a new id, nothing sent meanwhile.
    let asked = c.requests.len();
    c.step((config().timeouts.plan * 1e3) as u64 * MS / 2);
    assert_eq!(c.requests.len(), asked);
    c.step((config().timeouts.plan * 1e3) as u64 * MS / 2 + 12 * MS);
    c.step(12 * MS);
    let again = *c.requests.last().unwrap();
    assert_eq!(c.requests.len(), asked + 1, "asked again");
    assert!(again.request_id > r.request_id);
    assert_eq!(
        (again.kind, again.goal, again.grasp_given),
        (r.kind, r.goal, 1)
    );
    assert_eq!(c.paths.len(), paths);
    // The straight line is blocked: the planner's way has a detour.
    let detour: Joints = [-0.8, -1.4, 1.5, 0.0, 1.2, 0.0];
    c.reconnect(PlanStatus::Ok, &[detour, DROP]);
    let (h2, w2) = c.last_path();
    assert!(h2.path_id > h.path_id);
    assert_eq!(positions(&w2), [detour, DROP, PLACE]);
    assert_eq!(h2.mode, PathMode::StopAtEach as u32);
    assert_eq!(c.seq.counters().resends, 1);
    c.run_motion(Motion::Transfer);
    assert_eq!(c.seq.state(), SequencerState::Releasing);

    // No way back: the cycle stops where the robot stands (it holds no unchecked motion).
    let mut c = Cell::new(config());
    c.reach_scan();
    c.reach_approach();
    c.moving_on_last_path(1);
    c.setpoint = JointSetpoint::default();
    c.robot.position = [0.2, -1.1, 1.5, 0.0, 1.2, 0.1];
    c.step(12 * MS);
    assert_eq!(c.requests.last().unwrap().goal, PRE);
    let paths = c.paths.len();
    c.reconnect(PlanStatus::NoPath, &[]);
    assert_eq!(c.seq.state(), SequencerState::Failed);
    assert_eq!(c.paths.len(), paths);
    assert_eq!(c.failures(), [PickFailure::PathRefused]);
}

#[test]
fn stale_answers_of_restarted_peers_are_ignored() {
    let mut c = Cell::new(config());
    c.reach_scan();
    // A list of a cloud acquired before the scan trigger (vision replaying its last one).
    let (_, trigger) = c.scans[0];
    let old = GraspListHeader {
        stamp_ns: trigger - 5 * S,
        cloud_stamp_ns: trigger - 6 * S,
        cloud_sequence: 99,
        candidates: 5,
        ..GraspListHeader::default()
    };
    c.step_with(
        10 * MS,
        Inputs {
            grasps: Some(&old),
            ..Inputs::default()
        },
    );
    assert_eq!(c.seq.state(), SequencerState::Scanning);
    let v = c.vision(VisionStatus::Ok, 5);
    // A ranked list of another cloud does not count.
    let other = GraspListHeader {
        cloud_sequence: v.cloud_sequence + 7,
        candidates: 3,
        ..v
    };
    c.step_with(
        10 * MS,
        Inputs {
            ranked: Some(&other),
            ..Inputs::default()
        },
    );
    assert!(c.requests.is_empty());
    c.ranked(&v, 3);
    assert_eq!(c.requests.len(), 1);
    // A plan answering another request (a restarted planner's, or an old one) is ignored.
    let header = PickPlanHeader {
        request_id: c.requests[0].request_id + 1000,
        status: PlanStatus::Ok as u32,
        waypoints: 7,
        ..PickPlanHeader::default()
    };
    let wps = plan_waypoints();
    c.step_with(
        10 * MS,
        Inputs {
            plan: Some((&header, &wps)),
            ..Inputs::default()
        },
    );
    assert_eq!(c.seq.state(), SequencerState::Planning);
    assert_eq!(c.seq.counters().stale, 1);
    c.plan(PlanStatus::Ok, 0, &wps);
    assert_eq!(c.seq.state(), SequencerState::Approaching);

    // The motion generator restarts mid-path: its set-points show no path. The rest of the
    // path (from the waypoint it was heading for) is sent again under a new id.
    c.run_path(); // scan → pre-grasp done
    assert_eq!(positions(&c.last_path().1), [GRASP]);
    let h = c.moving_on_last_path(0);
    c.setpoint = JointSetpoint::default(); // restarted: path 0, Idle
    c.step(12 * MS);
    // The way back to the waypoint it was heading for is the planner's, checked as the
    // plan's approach was.
    let pick = c
        .requests
        .iter()
        .rev()
        .find(|r| r.kind == PlanKind::Pick as u32)
        .unwrap()
        .request_id;
    let r = *c.requests.last().unwrap();
    assert_eq!(
        (r.kind, r.plan_request_id, r.segment, r.goal, r.start),
        (
            PlanKind::Reconnect as u32,
            pick,
            PickSegment::Approach as u32,
            GRASP,
            c.robot.position
        )
    );
    c.reconnect(PlanStatus::Ok, &[GRASP]);
    let (h2, w2) = c.last_path();
    assert!(h2.path_id > h.path_id);
    assert_eq!(positions(&w2), [GRASP]);
    assert_eq!(c.seq.counters().resends, 1);
    // The old path's Done (replayed) does not complete the new one.
    c.setpoint = JointSetpoint {
        path_id: h.path_id,
        state: MotionState::Done as u32,
        ..JointSetpoint::default()
    };
    c.step(12 * MS);
    assert_eq!(c.seq.state(), SequencerState::Approaching);
    c.run_path();
    assert_eq!(c.seq.state(), SequencerState::Gripping);
}

#[test]
fn a_path_not_taken_up_is_resent_and_a_refused_approach_rescans() {
    let mut c = Cell::new(config());
    c.robot.position = [0.5, -1.0, 1.0, 0.0, 1.0, 0.0];
    c.step(MS);
    assert!(
        c.paths.is_empty(),
        "the line to the scan pose is checked first"
    );
    c.line_to_scan_checked();
    let (h, _) = c.last_path();
    // The generator is not ready yet.
    let refusal = PathRejection {
        path_id: h.path_id,
        reason: PathRejectReason::NotReady as u32,
        ..PathRejection::default()
    };
    c.step_with(
        10 * MS,
        Inputs {
            rejected: Some(&refusal),
            ..Inputs::default()
        },
    );
    assert_eq!(c.paths.len(), 1, "resent only after resend_after");
    c.step(1_100 * MS);
    c.line_to_scan_checked();
    assert_eq!(c.paths.len(), 2);
    c.run_motion(Motion::ToScan);
    c.step(400 * MS);
    c.reach_approach();
    // The generator refuses the approach (a waypoint out of range): a failed attempt and a
    // new scan.
    let (h, _) = c.last_path();
    let refusal = PathRejection {
        path_id: h.path_id,
        reason: PathRejectReason::Waypoint as u32,
        waypoint: 1,
        ..PathRejection::default()
    };
    c.step_with(
        10 * MS,
        Inputs {
            rejected: Some(&refusal),
            ..Inputs::default()
        },
    );
    assert_eq!(c.failures(), [PickFailure::PathRefused]);
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
}

#[test]
fn stage_timeouts_fail_the_attempt_and_a_motion_timeout_stops() {
    let mut c = Cell::new(config());
    c.reach_scan();
    // No list within timeouts.scan (20 s).
    c.step(19 * S);
    assert!(c.failures().is_empty());
    c.step(2 * S);
    assert_eq!(c.failures(), [PickFailure::Timeout]);
    c.step(400 * MS);
    assert_eq!(c.scans.len(), 2);
    // No ranked list within timeouts.rank (10 s).
    c.vision(VisionStatus::Ok, 3);
    c.step(11 * S);
    assert_eq!(c.failures().len(), 2);
    c.step(400 * MS);
    // No plan within timeouts.plan (15 s); the late answer is then stale.
    let v = c.vision(VisionStatus::Ok, 3);
    c.ranked(&v, 1);
    c.step(16 * S);
    assert_eq!(c.failures().len(), 3);
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);
    c.plan(PlanStatus::Ok, 0, &plan_waypoints());
    assert_eq!(c.seq.state(), SequencerState::WaitingForOperator);

    // A motion that never ends: Failed.
    let mut c = Cell::new(config());
    c.robot.position = [0.5, -1.0, 1.0, 0.0, 1.0, 0.0];
    c.step(MS);
    c.line_to_scan_checked();
    let (h, _) = c.last_path();
    c.setpoint = JointSetpoint {
        path_id: h.path_id,
        state: MotionState::Moving as u32,
        ..JointSetpoint::default()
    };
    c.step(30 * S);
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
    c.step(31 * S);
    assert_eq!(c.seq.state(), SequencerState::Failed);
}

#[test]
fn vision_and_planner_failures_are_named_and_bad_plans_refused() {
    let mut c = Cell::new(SequencerConfig {
        max_failures: 10,
        ..config()
    });
    c.reach_scan();
    c.vision(VisionStatus::NotLocalised, 0);
    c.step(400 * MS);
    c.vision(VisionStatus::BadCloud, 0);
    c.step(400 * MS);
    let v = c.vision(VisionStatus::Ok, 3);
    c.ranked(&v, 0);
    c.step(400 * MS);
    let v = c.vision(VisionStatus::Ok, 3);
    c.ranked(&v, 2);
    // A plan with a NaN waypoint, one without a retreat, one out of segment order.
    let mut nan = plan_waypoints();
    nan[2].position[3] = f64::NAN;
    c.plan(PlanStatus::Ok, 0, &nan);
    c.step(400 * MS);
    let v = c.vision(VisionStatus::Ok, 3);
    c.ranked(&v, 2);
    let short = &plan_waypoints()[..6];
    c.plan(PlanStatus::Ok, 0, short);
    c.step(400 * MS);
    let v = c.vision(VisionStatus::Ok, 3);
    c.ranked(&v, 2);
    let mut order = plan_waypoints();
    order.swap(2, 4);
    c.plan(PlanStatus::Ok, 0, &order);
    c.step(400 * MS);
    let v = c.vision(VisionStatus::Ok, 3);
    c.ranked(&v, 2);
    c.plan(PlanStatus::NoCandidates, 0, &[]);
    use PickFailure::*;
    assert_eq!(
        c.failures(),
        [
            NotLocalised,
            NoGrasp,
            NoReachableGrasp,
            NoPath,
            NoPath,
            NoPath,
            NoReachableGrasp
        ]
    );
    assert!(c.paths.is_empty(), "nothing moved");
}

#[test]
fn a_fatal_robot_fault_stops_the_cycle() {
    let mut c = Cell::new(config());
    c.reach_scan();
    c.reach_approach();
    c.robot.faults = robot_faults::SETPOINT_TIMEOUT;
    c.step(12 * MS);
    assert_eq!(
        c.seq.state(),
        SequencerState::Approaching,
        "not a fatal bit"
    );
    c.robot.faults = robot_faults::COLLISION;
    c.step(12 * MS);
    assert_eq!(c.seq.state(), SequencerState::Failed);
    assert_eq!(c.failures(), [PickFailure::RobotFault]);
    c.step(S);
    assert_eq!(c.failures().len(), 1);
}

#[test]
fn max_picks_ends_the_job() {
    let mut c = Cell::new(SequencerConfig {
        max_picks: Some(2),
        ..config()
    });
    c.reach_scan();
    for n in 1..=2u64 {
        c.reach_approach();
        c.run_motion(Motion::Approach);
        c.robot.vacuum_ok = 1;
        c.step(100 * MS);
        c.run_motion(Motion::Transfer);
        c.robot.vacuum_ok = 0;
        c.step(600 * MS);
        c.run_motion(Motion::Retreat);
        assert_eq!(c.seq.counters().picks, n);
        if n == 1 {
            c.step(400 * MS);
        }
    }
    assert_eq!(c.seq.state(), SequencerState::Done);
    assert_eq!(c.scans.len(), 2);
    assert_eq!(
        c.picks.iter().map(|p| p.attempt).collect::<Vec<_>>(),
        [1, 2]
    );
}

#[test]
fn long_segments_are_split_for_the_motion_generator() {
    let mut c = Cell::new(SequencerConfig {
        max_path_waypoints: 2,
        ..config()
    });
    c.reach_scan();
    let v = c.vision(VisionStatus::Ok, 1);
    c.ranked(&v, 1);
    use PickSegment::*;
    let mut wps = plan_waypoints();
    // Five blended waypoints before the pre-grasp.
    let mid: Vec<PlanWaypoint> = (0..5)
        .map(|i| {
            let mut q = SCAN;
            q[0] = 0.02 * f64::from(i);
            wp(q, Approach, 0)
        })
        .collect();
    wps.splice(1..1, mid);
    c.plan(PlanStatus::Ok, 0, &wps);
    let n = c.run_motion(Motion::Approach);
    // 6 blended + pre (stop) = 7 waypoints in pieces of ≤ 2, then the grasp.
    assert_eq!(n, 5);
    assert!(c.paths.iter().all(|(_, w)| w.len() <= 2));
}

#[test]
fn config_errors_name_the_field() {
    let field = |f: &dyn Fn(&mut SequencerConfig)| {
        let mut c = SequencerConfig::default();
        f(&mut c);
        c.validate().unwrap_err().field
    };
    assert_eq!(field(&|c| c.scan_pose[2] = f64::NAN), "scan_pose[2]");
    assert_eq!(
        field(&|c| c.scan_sweep = vec![[0.0; 6], [0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0]]),
        "scan_sweep[1][3]"
    );
    assert_eq!(field(&|c| c.max_failures = 0), "max_failures");
    assert_eq!(field(&|c| c.empty_confirm = -1.0), "empty_confirm");
    assert_eq!(field(&|c| c.speed_scale = 1.5), "speed_scale");
    assert_eq!(field(&|c| c.vacuum_build_up = 0.0), "vacuum_build_up");
    assert_eq!(field(&|c| c.timeouts.plan = 1.0), "timeouts.plan");
    assert_eq!(
        field(&|c| c.timeouts.operator = Some(-1.0)),
        "timeouts.operator"
    );
    assert_eq!(field(&|c| c.max_picks = Some(0)), "max_picks");
    assert!(Sequencer::new(SequencerConfig::default(), 1).is_ok());
    let d = kiste_realtime::runner::describe::<kiste_sequencer::SequencerComponent>();
    let names: Vec<&str> = d.ports.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "robot",
            "setpoint",
            "rejected",
            "grasps",
            "ranked",
            "plan",
            "operator",
            "scan",
            "plan_request",
            "path",
            "vacuum",
            "events",
            "picks",
            "help"
        ]
    );
}

#[test]
fn a_restarted_sequencer_waits_for_rest_and_never_moves_a_held_parcel() {
    // The robot still moves (a former incarnation's path): no path until it rests.
    let mut c = Cell::new(config());
    c.robot.position = [0.5, -1.0, 1.0, 0.0, 1.0, 0.0];
    c.robot.velocity[1] = 0.4;
    c.step(MS);
    assert_eq!(c.seq.state(), SequencerState::Idle);
    assert!(c.paths.is_empty());
    c.robot.velocity[1] = 0.0;
    c.step(12 * MS);
    assert_eq!(c.seq.state(), SequencerState::ToScanPose);
    c.line_to_scan_checked();
    assert_eq!(c.paths.len(), 1);

    // The vacuum is on at start: a parcel may hang at the gripper.
    let mut c = Cell::new(config());
    c.robot.vacuum_on = 1;
    c.robot.vacuum_ok = 1;
    c.step(MS);
    assert_eq!(c.seq.state(), SequencerState::Failed);
    assert!(c.paths.is_empty() && c.vacuum.is_empty());
}

#[test]
fn a_plan_runs_at_the_speed_scale_it_was_checked_at_and_a_bad_one_is_refused() {
    let mut c = Cell::new(config());
    c.reach_scan();
    let v = c.vision(VisionStatus::Ok, 5);
    c.ranked(&v, 3);
    c.plan_at(PlanStatus::Ok, 0, &plan_waypoints(), 0.5);
    assert_eq!(c.seq.state(), SequencerState::Approaching);
    assert_eq!(c.last_path().0.speed_scale, 0.5);
    c.run_motion(Motion::Approach);
    assert_eq!(c.last_path().0.speed_scale, 0.5);

    let mut c = Cell::new(config());
    c.reach_scan();
    let v = c.vision(VisionStatus::Ok, 5);
    c.ranked(&v, 3);
    c.plan_at(PlanStatus::Ok, 0, &plan_waypoints(), 0.0);
    assert_eq!(c.failures(), [PickFailure::NoPath]);
}
