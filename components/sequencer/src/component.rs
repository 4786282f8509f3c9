//! The `sequencer` component: the [`Sequencer`] on ports.
//!
//! | port | direction | payload | |
//! |---|---|---|---|
//! | `robot` | input | `RobotState` | position, vacuum-ok, faults |
//! | `setpoint` | input | `JointSetpoint` | the motion generator's progress (path id, state) |
//! | `rejected` | input, optional | `PathRejection` | paths the motion generator refused |
//! | `grasps` | input | `GraspListHeader` + `[GraspCandidate]` | vision's list (status, cloud) |
//! | `ranked` | input | `GraspListHeader` + `[GraspCandidate]` | the strategy's list |
//! | `plan` | input | `PickPlanHeader` + `[PlanWaypoint]` | the planner's answers |
//! | `operator` | input, optional | `GraspCandidate` | an operator's grasp (semi-automatic mode) |
//! | `scan` | output | `ScanTrigger` | scan requests |
//! | `plan_request` | output | `PlanRequest` | plan requests |
//! | `path` | output | `PathHeader` + `[Waypoint]` | one piece of a pick segment at a time |
//! | `vacuum` | output | `VacuumCommand` | suction on/off |
//! | `events` | output | `SequencerEvent` | state changes, picks, failures, help, job done |
//! | `picks` | output | `PickReport` | metrics per finished attempt |
//! | `help` | output | `HelpRequest` | the operator is asked for a grasp |
//!
//! Connect `events`, `picks`, `help`, `scan`, `plan_request`, `vacuum` and `path` with
//! `Buffer` policies so no message is lost; `robot` and `setpoint` are `Data`.

use kiste_interfaces::picking::{
    GraspCandidate, GraspListHeader, HelpRequest, PickPlanHeader, PickReport, PlanRequest,
    PlanWaypoint, SequencerEvent, SequencerEventKind, SequencerState,
};
use kiste_interfaces::{
    JointSetpoint, PathHeader, PathRejection, RobotState, ScanTrigger, VacuumCommand, Waypoint,
};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
    SliceInput, SliceOutput,
};

use crate::config::SequencerConfig;
use crate::machine::{Inputs, OperatorGrasp, Sequencer};

/// Ids of incarnation `n` start at `n · ID_BLOCK + 1`: a restarted sequencer never reuses a
/// scan, request, path or help id, so its peers' answers to the old one are stale.
pub const ID_BLOCK: u64 = 1 << 32;

/// The `sequencer` component (see the module documentation).
pub struct SequencerComponent {
    config: SequencerConfig,
    robot: Input<RobotState>,
    setpoint: Input<JointSetpoint>,
    rejected: Input<PathRejection>,
    grasps: SliceInput<GraspListHeader, GraspCandidate>,
    ranked: SliceInput<GraspListHeader, GraspCandidate>,
    plan: SliceInput<PickPlanHeader, PlanWaypoint>,
    operator: Input<GraspCandidate>,
    scan: Output<ScanTrigger>,
    plan_request: Output<PlanRequest>,
    path: SliceOutput<PathHeader, Waypoint>,
    vacuum: Output<VacuumCommand>,
    events: Output<SequencerEvent>,
    picks: Output<PickReport>,
    help: Output<HelpRequest>,
    machine: Option<Sequencer>,
}

impl Component for SequencerComponent {
    const TYPE: &'static str = "sequencer";
    const SUMMARY: &'static str = "the unloading cycle (scan, rank, plan, approach, grip, \
                                   transfer, release, retreat) with retries, operator help and \
                                   per-pick reports";
    type Config = SequencerConfig;

    fn default_activity() -> Activity {
        Activity::Periodic {
            period_ms: 20.0,
            priority: 0,
            cpu: None,
            lock_memory: false,
        }
    }

    fn check_config(c: &SequencerConfig) -> Result<(), ConfigError> {
        c.validate()
    }

    fn new(ports: &mut Ports, config: SequencerConfig) -> Result<Self, ComponentError> {
        Ok(SequencerComponent {
            robot: ports.input("robot")?,
            setpoint: ports.input("setpoint")?,
            rejected: ports.optional_input("rejected")?,
            grasps: ports.slice_input("grasps")?,
            ranked: ports.slice_input("ranked")?,
            plan: ports.slice_input("plan")?,
            operator: ports.optional_input("operator")?,
            scan: ports.output("scan")?,
            plan_request: ports.output("plan_request")?,
            path: ports.slice_output("path", config.max_path_waypoints.max(1))?,
            vacuum: ports.output("vacuum")?,
            events: ports.output("events")?,
            picks: ports.output("picks")?,
            help: ports.output("help")?,
            config,
            machine: None,
        })
    }

    fn configure(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let first_id = u64::from(cx.incarnation) * ID_BLOCK + 1;
        self.machine =
            Some(Sequencer::new(self.config.clone(), first_id).map_err(ComponentError::new)?);
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.scan.update_connections();
        self.plan_request.update_connections();
        self.path.update_connections();
        self.vacuum.update_connections();
        self.events.update_connections();
        self.picks.update_connections();
        self.help.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Some(machine) = &mut self.machine else {
            return Err(ComponentError::fatal("update before configure"));
        };
        let robot = self.robot.read().value().copied();
        let setpoint = self.setpoint.read().value().copied();
        let rejected = self.rejected.read().new_value().copied();
        let grasps = self.grasps.read().new_value().map(|m| *m.header);
        let ranked = self.ranked.read().new_value().map(|m| *m.header);
        let operator = self.operator.read().new_value().copied();
        let operator_ns = self.operator.last_frame().map_or(0, |f| f.stamp_ns);
        let plan = match self.plan.read() {
            Read::New(m) => Some((*m.header, m.data.to_vec())),
            _ => None,
        };
        let inputs = Inputs {
            robot: robot.as_ref(),
            setpoint: setpoint.as_ref(),
            rejected: rejected.as_ref(),
            grasps: grasps.as_ref(),
            ranked: ranked.as_ref(),
            plan: plan.as_ref().map(|(h, w)| (h, w.as_slice())),
            operator: operator.as_ref().map(|grasp| OperatorGrasp {
                grasp,
                written_ns: operator_ns,
            }),
        };
        let out = machine.step(&inputs, cx.now_ns);
        // Failed writes are counted as dropped by their ports; the cycle goes on.
        if let Some(v) = out.vacuum {
            let _ = self.vacuum.write(v);
        }
        if let Some((header, wps)) = &out.path {
            let _ = self.path.write(*header, wps);
        }
        if let Some(s) = out.scan {
            let _ = self.scan.write(s);
        }
        if let Some(r) = out.plan_request {
            let _ = self.plan_request.write(r);
        }
        if let Some(h) = out.help {
            tracing::warn!(
                request = h.request_id,
                failures = h.failures,
                "operator help requested"
            );
            let _ = self.help.write(h);
        }
        for p in &out.picks {
            tracing::info!(
                attempt = p.attempt,
                succeeded = p.succeeded,
                total_s = p.total_s,
                "pick attempt ended"
            );
            let _ = self.picks.write(*p);
        }
        for e in &out.events {
            let state = SequencerState::from_u32(e.state).map_or("?", |s| s.as_str());
            let kind = SequencerEventKind::from_u32(e.kind).map_or("?", |k| k.as_str());
            tracing::info!(
                picks = e.picks,
                failed = e.failed,
                "sequencer: {kind} ({state})"
            );
            let _ = self.events.write(*e);
        }
        Ok(())
    }

    fn stop(&mut self, _cx: &Context) {
        if let Some(m) = &self.machine {
            let c = m.counters();
            tracing::info!(
                "sequencer stopped in {}: {} picks, {} failed attempts, {} scans, {} help \
                 requests, {} paths resent, {} stale answers ignored",
                m.state().as_str(),
                c.picks,
                c.failed,
                c.scans,
                c.help_requests,
                c.resends,
                c.stale
            );
        }
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.machine = None;
    }
}
