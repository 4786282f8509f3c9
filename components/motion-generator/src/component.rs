//! The `motion-generator` component: the [`PathFollower`] on kiste ports, one set-point per
//! 12 ms cycle.
//!
//! Ports:
//!
//! | port | direction | payload | |
//! |---|---|---|---|
//! | `path` | input | `PathHeader` + `[Waypoint]` | paths to follow; a `Buffer` connection keeps every one |
//! | `commands` | input, optional | `MotionCommand` | stop, abort, resume |
//! | `state` | input, optional | `RobotState` | the robot's actual state |
//! | `setpoint` | output | `JointSetpoint` | every cycle while following the robot |
//! | `rejected` | output | `PathRejection` | one per refused path or command |
//!
//! With `state` connected the generator starts by waiting for the robot: once the robot
//! reports itself at rest and free of faults, the follower is reset to the robot's *actual*
//! position and set-points start from there, so a (re)started generator never makes the
//! robot jump. While following, a robot that reports a fault, a set-point time-out (its
//! stream was lost: it brakes on its own) or a restart (its cycle counter went back) makes
//! the generator drop its path and wait for the robot again. Without `state` it starts at
//! the configured `initial_position`.
//!
//! Every set-point is stamped with its cycle's time on the generator's own schedule
//! ([`CycleClock`]), not the wake-up time, so consumers on other clocks can evaluate it
//! exactly at their own time ([`JointSetpoint::position_at`]); cycles the scheduler skipped
//! are caught up (one set-point each), so the trajectory keeps pace with the wall clock.
//!
//! A path that does not fit (too many waypoints, NaN, outside the limits, not plannable,
//! written before this incarnation started) is refused without touching the motion and
//! reported on `rejected` (so the deployer's report counts refusals as that port's `sent`).
//! Nothing in `update` allocates: waypoints are copied into a buffer allocated at configure.
//!
//! ```
//! use kiste_motion_generator::component::{LimitsSource, MotionGeneratorConfig};
//! let c: MotionGeneratorConfig = ron::from_str("(max_waypoints: 16, limits: Kr150)")?;
//! assert_eq!(c.cycle_time, 0.012);
//! assert_eq!(c.limits, LimitsSource::Kr150);
//! assert!(c.validate().is_ok());
//! # Ok::<(), ron::error::SpannedError>(())
//! ```

use std::path::PathBuf;

use kiste_interfaces::{
    self as ifc, JointSetpoint, MotionCommand, MotionCommandKind, PathHeader, PathRejectReason,
    PathRejection, RobotState, Waypoint, robot_faults,
};
use kiste_realtime::clock::{CycleClock, Ticks};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
    SliceInput,
};
use serde::{Deserialize, Serialize};

use crate::config::{
    DEFAULT_MAX_WAYPOINTS, GeneratorConfig, KUKA_IPO_CYCLE, MAX_WAYPOINT_CAPACITY,
};
use crate::follower::{MotionState, Path, PathError, PathFollower, PathMode, Setpoint};
use crate::limits::{AXES, AxisLimits, JointLimits, Joints};
use crate::state::JointState;

/// Where the joint limits come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum LimitsSource {
    /// The built-in KUKA KR 150 R3100-2 limits ([`JointLimits::kr150`]).
    #[default]
    Kr150,
    /// A robot model: URDF (position and velocity limits) plus its RON sidecar with the
    /// acceleration and jerk limits (`<stem>.limits.ron` next to the URDF unless given).
    /// Relative paths are relative to the working directory of the deployment.
    Model {
        /// The URDF file.
        urdf: PathBuf,
        /// The limits sidecar; `None` for `<stem>.limits.ron` next to the URDF.
        #[serde(default)]
        limits: Option<PathBuf>,
    },
    /// Limits written out in the configuration.
    Explicit(JointLimits),
}

impl LimitsSource {
    /// The limits (reads the model files for [`LimitsSource::Model`]); the error names the
    /// file and what is wrong.
    pub fn load(&self) -> Result<JointLimits, String> {
        match self {
            LimitsSource::Kr150 => Ok(JointLimits::kr150()),
            LimitsSource::Explicit(l) => Ok(*l),
            LimitsSource::Model { urdf, limits } => {
                let model = match limits {
                    Some(l) => kiste_robot_model::RobotModel::load_with_limits(urdf, l),
                    None => kiste_robot_model::RobotModel::load(urdf),
                }
                .map_err(|e| e.to_string())?;
                let j = &model.limits().joints;
                Ok(JointLimits {
                    axes: core::array::from_fn(|i| AxisLimits {
                        position_min: j[i].lower,
                        position_max: j[i].upper,
                        max_velocity: j[i].max_velocity,
                        max_acceleration: j[i].max_acceleration,
                        max_jerk: j[i].max_jerk,
                    }),
                })
            }
        }
    }
}

/// The KR 150's transport position (the simulated robot's power-on position).
pub const HOME: Joints = [
    0.0,
    -core::f64::consts::FRAC_PI_2,
    core::f64::consts::FRAC_PI_2,
    0.0,
    core::f64::consts::FRAC_PI_2,
    0.0,
];

fn default_cycle_time() -> f64 {
    KUKA_IPO_CYCLE
}
fn default_max_waypoints() -> usize {
    DEFAULT_MAX_WAYPOINTS
}
fn default_initial_position() -> Joints {
    HOME
}
fn default_rest_velocity() -> f64 {
    1e-3
}
fn default_resync_grace() -> f64 {
    0.1
}

/// Configuration of the `motion-generator` component (RON, strict).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionGeneratorConfig {
    /// Control cycle (s); must equal the activity's period.
    #[serde(default = "default_cycle_time")]
    pub cycle_time: f64,
    /// Most waypoints of one path (the preallocated buffer).
    #[serde(default = "default_max_waypoints")]
    pub max_waypoints: usize,
    /// The joint limits.
    #[serde(default)]
    pub limits: LimitsSource,
    /// Start position (rad) when the `state` input is not connected.
    #[serde(default = "default_initial_position")]
    pub initial_position: Joints,
    /// The robot counts as at rest when no axis moves faster than this (rad/s).
    #[serde(default = "default_rest_velocity")]
    pub rest_velocity: f64,
    /// After set-points (re)start, a set-point time-out the robot still reports for this long
    /// (s) is the old one, not a new loss.
    #[serde(default = "default_resync_grace")]
    pub resync_grace: f64,
}

impl Default for MotionGeneratorConfig {
    fn default() -> Self {
        MotionGeneratorConfig {
            cycle_time: default_cycle_time(),
            max_waypoints: default_max_waypoints(),
            limits: LimitsSource::Kr150,
            initial_position: HOME,
            rest_velocity: default_rest_velocity(),
            resync_grace: default_resync_grace(),
        }
    }
}

impl MotionGeneratorConfig {
    /// The follower configuration (loads the limits).
    pub fn generator_config(&self) -> Result<GeneratorConfig, ConfigError> {
        let limits = self
            .limits
            .load()
            .map_err(|e| ConfigError::new("limits", e))?;
        Ok(GeneratorConfig {
            cycle_time: self.cycle_time,
            max_waypoints: self.max_waypoints,
            limits,
        })
    }

    /// Checks every value (and loads the limits); errors name the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.cycle_time.is_finite() && self.cycle_time > 0.0 && self.cycle_time <= 1.0) {
            return Err(ConfigError::new(
                "cycle_time",
                format!("{} s must be finite, > 0 s and ≤ 1 s", self.cycle_time),
            ));
        }
        if self.max_waypoints == 0 || self.max_waypoints > MAX_WAYPOINT_CAPACITY {
            return Err(ConfigError::new(
                "max_waypoints",
                format!(
                    "{} must be between 1 and {MAX_WAYPOINT_CAPACITY}",
                    self.max_waypoints
                ),
            ));
        }
        let g = self.generator_config()?;
        if let Err(e) = g.limits.validate() {
            let field = match &self.limits {
                LimitsSource::Explicit(_) => format!("limits.axes[{}].{}", e.axis, e.field.name()),
                _ => "limits".to_string(),
            };
            return Err(ConfigError::new(field, e.to_string()));
        }
        if let Err(v) = JointState::at_rest(self.initial_position).check_within(&g.limits) {
            return Err(ConfigError::new(
                format!("initial_position[{}]", v.axis),
                v.to_string(),
            ));
        }
        if !(self.rest_velocity.is_finite() && self.rest_velocity > 0.0) {
            return Err(ConfigError::new(
                "rest_velocity",
                format!("{} rad/s must be finite and > 0", self.rest_velocity),
            ));
        }
        if !(self.resync_grace.is_finite() && (0.0..=10.0).contains(&self.resync_grace)) {
            return Err(ConfigError::new(
                "resync_grace",
                format!("{} s must be in [0, 10] s", self.resync_grace),
            ));
        }
        Ok(())
    }
}

/// Whether the generator is producing set-points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Waiting for the robot to report itself at rest and free of faults.
    WaitingForRobot,
    /// Producing one set-point per cycle.
    Following,
}

/// Counters of the generator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GeneratorCounters {
    /// Paths accepted.
    pub paths: u64,
    /// Paths and commands refused.
    pub rejections: u64,
    /// Commands applied.
    pub commands: u64,
    /// Times the generator dropped its motion to wait for the robot again.
    pub resyncs: u64,
    /// Set-points produced.
    pub setpoints: u64,
}

/// Maps the follower's state to the wire value.
pub fn wire_state(s: MotionState) -> ifc::MotionState {
    match s {
        MotionState::Idle => ifc::MotionState::Idle,
        MotionState::Moving => ifc::MotionState::Moving,
        MotionState::Stopping => ifc::MotionState::Stopping,
        MotionState::Done => ifc::MotionState::Done,
        MotionState::Aborted => ifc::MotionState::Aborted,
    }
}

/// The port payload of one follower set-point that holds at `stamp_ns`.
pub fn setpoint_message(s: &Setpoint, stamp_ns: u64) -> JointSetpoint {
    JointSetpoint {
        stamp_ns,
        position: s.position,
        velocity: s.velocity,
        acceleration: s.acceleration,
        path_id: s.path_id,
        waypoint: s.progress.waypoint as u32,
        state: wire_state(s.state) as u32,
        progress: s.progress.overall,
    }
}

fn rejection(path_id: u64, reason: PathRejectReason) -> PathRejection {
    PathRejection {
        path_id,
        reason: reason as u32,
        waypoint: u32::MAX,
        axis: u32::MAX,
        ..PathRejection::default()
    }
}

fn path_rejection(path_id: u64, e: &PathError) -> PathRejection {
    match e {
        PathError::Empty => rejection(path_id, PathRejectReason::Empty),
        PathError::TooManyWaypoints { count, .. } => PathRejection {
            value: *count as f64,
            ..rejection(path_id, PathRejectReason::TooManyWaypoints)
        },
        PathError::SpeedScale(s) => PathRejection {
            value: *s,
            ..rejection(path_id, PathRejectReason::SpeedScale)
        },
        PathError::Waypoint { index, violation } => PathRejection {
            waypoint: *index as u32,
            axis: violation.axis as u32,
            value: violation.value,
            ..rejection(path_id, PathRejectReason::Waypoint)
        },
        PathError::NothingToResume => rejection(path_id, PathRejectReason::NothingToResume),
        PathError::Plan(_) => rejection(path_id, PathRejectReason::Plan),
    }
}

/// The generator without ports: robot states, paths and commands in, set-points out.
/// Allocation-free after [`new`](Self::new); the component is a thin wrapper around it.
#[derive(Debug, Clone)]
pub struct GeneratorCore {
    follower: PathFollower,
    buffer: Vec<Joints>,
    clock: CycleClock,
    phase: Phase,
    initial: Joints,
    rest_velocity: f64,
    grace_ns: u64,
    start_ns: u64,
    following_since_ns: u64,
    robot_cycle: Option<u64>,
    counters: GeneratorCounters,
}

impl GeneratorCore {
    /// A generator for `config` (validated) running every `period_ns`.
    pub fn new(config: &MotionGeneratorConfig, period_ns: u64) -> Result<Self, ComponentError> {
        let g = config
            .generator_config()
            .map_err(|e| ComponentError::new(e.to_string()))?;
        let follower = PathFollower::new(&g, &JointState::at_rest(config.initial_position))
            .map_err(|e| ComponentError::new(e.to_string()))?;
        Ok(GeneratorCore {
            follower,
            buffer: Vec::with_capacity(g.max_waypoints),
            clock: CycleClock::new(period_ns),
            phase: Phase::WaitingForRobot,
            initial: config.initial_position,
            rest_velocity: config.rest_velocity,
            grace_ns: (config.resync_grace * 1e9) as u64,
            start_ns: 0,
            following_since_ns: 0,
            robot_cycle: None,
            counters: GeneratorCounters::default(),
        })
    }

    /// (Re)starts at `now_ns`: waits for the robot when `robot_connected`, else follows at
    /// once from the initial position. Paths and commands written before `now_ns` are stale.
    pub fn start(&mut self, now_ns: u64, robot_connected: bool) {
        self.start_ns = now_ns;
        self.clock.reset();
        self.robot_cycle = None;
        self.phase = Phase::WaitingForRobot;
        if !robot_connected {
            let initial = JointState::at_rest(self.initial);
            if self.follower.reset_to(&initial).is_ok() {
                self.phase = Phase::Following;
                self.following_since_ns = now_ns;
            }
        }
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The follower.
    pub fn follower(&self) -> &PathFollower {
        &self.follower
    }

    /// The counters.
    pub fn counters(&self) -> &GeneratorCounters {
        &self.counters
    }

    /// Times the schedule was re-anchored after a stall.
    pub fn clock_slips(&self) -> u64 {
        self.clock.slips()
    }

    fn robot_at_rest(&self, s: &RobotState) -> bool {
        s.position.iter().all(|x| x.is_finite())
            && s.velocity.iter().all(|v| v.abs() <= self.rest_velocity)
    }

    /// Takes a new robot state into account (see the module documentation); returns the
    /// phase afterwards.
    pub fn on_robot_state(&mut self, s: &RobotState, now_ns: u64) -> Phase {
        let restarted = self.robot_cycle.is_some_and(|c| s.cycle < c);
        self.robot_cycle = Some(s.cycle);
        let hard_faults = s.faults & !robot_faults::SETPOINT_TIMEOUT;
        match self.phase {
            Phase::WaitingForRobot => {
                if hard_faults == 0 && self.robot_at_rest(s) {
                    let actual = JointState::at_rest(s.position);
                    if self.follower.reset_to(&actual).is_ok() {
                        self.phase = Phase::Following;
                        self.following_since_ns = now_ns;
                    }
                }
            }
            Phase::Following => {
                let lost = s.faults & robot_faults::SETPOINT_TIMEOUT != 0
                    && now_ns.saturating_sub(self.following_since_ns) > self.grace_ns;
                if restarted || hard_faults != 0 || lost {
                    self.phase = Phase::WaitingForRobot;
                    self.counters.resyncs += 1;
                }
            }
        }
        self.phase
    }

    fn refuse(&mut self, mut r: PathRejection, now_ns: u64) -> PathRejection {
        self.counters.rejections += 1;
        r.stamp_ns = now_ns;
        r.total = self.counters.rejections;
        r
    }

    /// A path written at `written_ns`: starts it from the current set-point, or refuses it
    /// (motion unchanged).
    pub fn on_path(
        &mut self,
        header: &PathHeader,
        waypoints: &[Waypoint],
        written_ns: u64,
        now_ns: u64,
    ) -> Result<(), PathRejection> {
        let id = header.path_id;
        let refusal = if written_ns < self.start_ns {
            Some(rejection(id, PathRejectReason::Stale))
        } else if self.phase != Phase::Following {
            Some(rejection(id, PathRejectReason::NotReady))
        } else if waypoints.len() > self.follower.max_waypoints() {
            Some(path_rejection(
                id,
                &PathError::TooManyWaypoints {
                    count: waypoints.len(),
                    max: self.follower.max_waypoints(),
                },
            ))
        } else {
            None
        };
        if let Some(r) = refusal {
            return Err(self.refuse(r, now_ns));
        }
        let mode = match header.mode {
            m if m == ifc::PathMode::StopAtEach as u32 => PathMode::StopAtEach,
            m if m == ifc::PathMode::Blend as u32 => PathMode::Blend,
            m => {
                let r = PathRejection {
                    value: f64::from(m),
                    ..rejection(id, PathRejectReason::Mode)
                };
                return Err(self.refuse(r, now_ns));
            }
        };
        let speed_scale = if header.speed_scale == 0.0 {
            1.0
        } else {
            header.speed_scale
        };
        self.buffer.clear();
        self.buffer.extend(waypoints.iter().map(|w| w.position));
        let path = Path {
            id,
            waypoints: &self.buffer,
            speed_scale,
            mode,
        };
        match self.follower.set_path(&path) {
            Ok(()) => {
                self.counters.paths += 1;
                Ok(())
            }
            Err(e) => {
                let r = path_rejection(id, &e);
                Err(self.refuse(r, now_ns))
            }
        }
    }

    /// A command written at `written_ns`: applies it or refuses it.
    pub fn on_command(
        &mut self,
        command: &MotionCommand,
        written_ns: u64,
        now_ns: u64,
    ) -> Result<(), PathRejection> {
        let id = self.follower.setpoint().path_id;
        if written_ns < self.start_ns {
            return Err(self.refuse(rejection(0, PathRejectReason::Stale), now_ns));
        }
        if self.phase != Phase::Following {
            return Err(self.refuse(rejection(0, PathRejectReason::NotReady), now_ns));
        }
        let result = match command.kind {
            k if k == MotionCommandKind::Stop as u32 => self.follower.stop(),
            k if k == MotionCommandKind::Abort as u32 => self.follower.abort(),
            k if k == MotionCommandKind::Resume as u32 => self.follower.resume(),
            k => {
                let r = PathRejection {
                    value: f64::from(k),
                    ..rejection(0, PathRejectReason::UnknownCommand)
                };
                return Err(self.refuse(r, now_ns));
            }
        };
        match result {
            Ok(()) => {
                self.counters.commands += 1;
                Ok(())
            }
            Err(e) => {
                let r = path_rejection(id, &e);
                Err(self.refuse(r, now_ns))
            }
        }
    }

    /// Runs the cycles due at `now_ns` and hands each set-point to `emit` (none while
    /// waiting for the robot). Returns the number of set-points.
    pub fn cycle(&mut self, now_ns: u64, mut emit: impl FnMut(&JointSetpoint)) -> u64 {
        let sp = self.follower.setpoint();
        let resting = self.phase == Phase::WaitingForRobot
            || (sp.velocity == [0.0; AXES] && sp.acceleration == [0.0; AXES]);
        let Ticks { first, count } = self.clock.advance(now_ns, resting);
        if self.phase != Phase::Following {
            return 0;
        }
        for k in first..first + count {
            let stamp = self.clock.time_of(k);
            let s = self.follower.update();
            emit(&setpoint_message(s, stamp));
        }
        self.counters.setpoints += count;
        count
    }
}

/// The `motion-generator` component (see the module documentation).
pub struct MotionGeneratorComponent {
    config: MotionGeneratorConfig,
    path: SliceInput<PathHeader, Waypoint>,
    commands: Input<MotionCommand>,
    state: Input<RobotState>,
    setpoint: Output<JointSetpoint>,
    rejected: Output<PathRejection>,
    core: Option<GeneratorCore>,
}

impl Component for MotionGeneratorComponent {
    const TYPE: &'static str = "motion-generator";
    const SUMMARY: &'static str = "jerk-limited path follower: one set-point per cycle from the \
                                   robot's actual state through the waypoints of each path";
    type Config = MotionGeneratorConfig;

    fn default_activity() -> Activity {
        Activity::Periodic {
            period_ms: 12.0,
            priority: 0,
            cpu: None,
            lock_memory: false,
        }
    }

    fn check_config(config: &MotionGeneratorConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn new(ports: &mut Ports, config: MotionGeneratorConfig) -> Result<Self, ComponentError> {
        Ok(MotionGeneratorComponent {
            path: ports.slice_input("path")?,
            commands: ports.optional_input("commands")?,
            state: ports.optional_input("state")?,
            setpoint: ports.output("setpoint")?,
            rejected: ports.output("rejected")?,
            config,
            core: None,
        })
    }

    fn configure(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Some(period) = cx.period else {
            return Err(ComponentError::new(
                "motion-generator needs a Periodic activity (its period is the control cycle)",
            ));
        };
        if (period.as_secs_f64() - self.config.cycle_time).abs() > 1e-9 {
            return Err(ComponentError::new(format!(
                "the activity period {} ms differs from cycle_time {} ms; they must be equal",
                period.as_secs_f64() * 1e3,
                self.config.cycle_time * 1e3
            )));
        }
        self.core = Some(GeneratorCore::new(&self.config, period.as_nanos() as u64)?);
        Ok(())
    }

    fn start(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Some(core) = &mut self.core else {
            return Err(ComponentError::new("start before configure"));
        };
        core.start(cx.now_ns, self.state.is_connected());
        self.setpoint.update_connections();
        self.rejected.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Some(core) = &mut self.core else {
            return Err(ComponentError::fatal("update before configure"));
        };
        let now = cx.now_ns;
        if let Read::New(s) = self.state.read() {
            core.on_robot_state(s, now);
        }
        while let Read::New(c) = self.commands.read() {
            let c = *c;
            let written = self.commands.last_frame().map_or(0, |f| f.stamp_ns);
            if let Err(r) = core.on_command(&c, written, now) {
                let _ = self.rejected.write(r);
            }
        }
        while let Read::New(msg) = self.path.read() {
            if let Err(r) = core.on_path(msg.header, msg.data, msg.frame.stamp_ns, now) {
                let _ = self.rejected.write(r);
            }
        }
        let out = &mut self.setpoint;
        core.cycle(now, |s| {
            // A failed write is counted as dropped by the port; the loop goes on.
            let _ = out.write(*s);
        });
        Ok(())
    }

    fn stop(&mut self, _cx: &Context) {
        if let Some(core) = &self.core {
            let c = core.counters();
            tracing::info!(
                "motion-generator stopped: {} set-points, {} paths, {} refused, {} commands, \
                 {} resyncs with the robot, {} schedule slips",
                c.setpoints,
                c.paths,
                c.rejections,
                c.commands,
                c.resyncs,
                core.clock_slips()
            );
        }
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.core = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 12_000_000;
    const T0: u64 = 100_000_000_000;

    fn robot_at(position: Joints, cycle: u64) -> RobotState {
        RobotState {
            stamp_ns: T0,
            cycle,
            position,
            commanded: position,
            ..RobotState::default()
        }
    }

    fn core() -> GeneratorCore {
        GeneratorCore::new(&MotionGeneratorConfig::default(), P).unwrap()
    }

    fn header(id: u64) -> PathHeader {
        PathHeader {
            path_id: id,
            speed_scale: 1.0,
            mode: ifc::PathMode::Blend as u32,
            reserved: 0,
        }
    }

    fn run(core: &mut GeneratorCore, from: u64, cycles: u64, out: &mut Vec<JointSetpoint>) {
        for k in from..from + cycles {
            core.cycle(T0 + k * P + 20_000, |s| out.push(*s));
        }
    }

    #[test]
    fn waits_for_the_robot_and_starts_at_its_actual_position() {
        let mut g = core();
        g.start(T0, true);
        let mut out = Vec::new();
        run(&mut g, 0, 5, &mut out);
        assert!(out.is_empty(), "no set-point before the robot is known");
        // a moving robot is not taken over
        let mut moving = robot_at([0.3, -1.2, 1.0, 0.1, 0.5, -0.2], 10);
        moving.velocity[2] = 0.2;
        assert_eq!(g.on_robot_state(&moving, T0), Phase::WaitingForRobot);
        // a faulted one neither
        let mut faulted = robot_at(moving.position, 11);
        faulted.faults = robot_faults::VELOCITY_LIMIT;
        assert_eq!(g.on_robot_state(&faulted, T0), Phase::WaitingForRobot);
        // at rest, with only the old set-point time-out: follow from there
        let mut rest = robot_at(moving.position, 12);
        rest.faults = robot_faults::SETPOINT_TIMEOUT;
        assert_eq!(g.on_robot_state(&rest, T0 + 5 * P), Phase::Following);
        run(&mut g, 5, 3, &mut out);
        assert_eq!(out.len(), 3);
        for (i, s) in out.iter().enumerate() {
            assert_eq!(s.position, rest.position);
            assert_eq!(s.state, ifc::MotionState::Idle as u32);
            assert_eq!(
                s.stamp_ns,
                T0 + 20_000 + (5 + i as u64) * P,
                "schedule stamps"
            );
        }
        // the old time-out is still reported within the grace period: no resync
        assert_eq!(g.on_robot_state(&rest, T0 + 6 * P), Phase::Following);
        // a new one later is a loss: wait for the robot again
        assert_eq!(g.on_robot_state(&rest, T0 + 60 * P), Phase::WaitingForRobot);
        assert_eq!(g.counters().resyncs, 1);
    }

    #[test]
    fn a_robot_restart_makes_the_generator_wait_again() {
        let mut g = core();
        g.start(T0, true);
        g.on_robot_state(&robot_at(HOME, 100), T0);
        assert_eq!(g.phase(), Phase::Following);
        assert_eq!(
            g.on_robot_state(&robot_at(HOME, 101), T0 + P),
            Phase::Following
        );
        assert_eq!(
            g.on_robot_state(&robot_at(HOME, 3), T0 + 2 * P),
            Phase::WaitingForRobot
        );
        assert_eq!(
            g.on_robot_state(&robot_at(HOME, 4), T0 + 3 * P),
            Phase::Following
        );
    }

    #[test]
    fn paths_run_to_done_and_bad_paths_are_refused_and_counted() {
        let mut g = core();
        g.start(T0, false);
        let mut out = Vec::new();
        run(&mut g, 0, 2, &mut out);
        let w = |p: Joints| Waypoint { position: p };
        let good = [
            w([0.4, -1.4, 1.4, 0.2, 1.4, 0.5]),
            w([0.8, -1.2, 1.2, 0.4, 1.2, 1.0]),
        ];
        // stale: written before the start
        let e = g.on_path(&header(1), &good, T0 - 1, T0).unwrap_err();
        assert_eq!(e.reason, PathRejectReason::Stale as u32);
        let mut nan = good;
        nan[1].position[3] = f64::NAN;
        let e = g.on_path(&header(2), &nan, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(
            (e.reason, e.waypoint, e.axis),
            (PathRejectReason::Waypoint as u32, 1, 3)
        );
        let mut outside = good;
        outside[0].position[1] = 0.5; // a2 must be ≤ -0.0873
        let e = g.on_path(&header(3), &outside, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!((e.reason, e.axis), (PathRejectReason::Waypoint as u32, 1));
        let many = vec![good[0]; 65];
        let e = g.on_path(&header(4), &many, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(
            (e.reason, e.value),
            (PathRejectReason::TooManyWaypoints as u32, 65.0)
        );
        let e = g.on_path(&header(5), &[], T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(e.reason, PathRejectReason::Empty as u32);
        let mut bad_mode = header(6);
        bad_mode.mode = 7;
        let e = g.on_path(&bad_mode, &good, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(e.reason, PathRejectReason::Mode as u32);
        let mut bad_speed = header(7);
        bad_speed.speed_scale = 1.5;
        let e = g.on_path(&bad_speed, &good, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(e.reason, PathRejectReason::SpeedScale as u32);
        assert_eq!(e.total, 7);
        assert_eq!(g.counters().rejections, 7);
        // nothing moved
        assert_eq!(g.follower().setpoint().state, MotionState::Idle);
        g.on_path(&header(8), &good, T0 + 1, T0 + 2).unwrap();
        out.clear();
        let mut k = 2;
        while out
            .last()
            .is_none_or(|s| s.state != ifc::MotionState::Done as u32)
        {
            run(&mut g, k, 1, &mut out);
            k += 1;
            assert!(k < 2000, "path never finished");
        }
        let end = out.last().unwrap();
        assert_eq!(end.path_id, 8);
        assert!((end.position[5] - 1.0).abs() < 1e-6);
        assert_eq!(end.progress, 1.0);
        // consecutive stamps are one period apart
        assert!(out.windows(2).all(|w| w[1].stamp_ns - w[0].stamp_ns == P));
        // a resume without a stopped path is refused
        let resume = MotionCommand {
            kind: MotionCommandKind::Resume as u32,
            reserved: 0,
        };
        let e = g.on_command(&resume, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(e.reason, PathRejectReason::NothingToResume as u32);
        let unknown = MotionCommand {
            kind: 99,
            reserved: 0,
        };
        let e = g.on_command(&unknown, T0 + 1, T0 + 2).unwrap_err();
        assert_eq!(e.reason, PathRejectReason::UnknownCommand as u32);
    }

    #[test]
    fn skipped_cycles_are_caught_up_with_one_setpoint_each() {
        let mut g = core();
        g.start(T0, false);
        let mut out = Vec::new();
        g.cycle(T0, |s| out.push(*s));
        g.cycle(T0 + P + 30_000, |s| out.push(*s));
        // the next two releases were skipped
        g.cycle(T0 + 4 * P + 10_000, |s| out.push(*s));
        assert_eq!(out.len(), 5);
        assert!(out.windows(2).all(|w| w[1].stamp_ns - w[0].stamp_ns == P));
    }

    #[test]
    fn config_validation_names_fields() {
        let mut c = MotionGeneratorConfig::default();
        c.validate().unwrap();
        c.cycle_time = f64::NAN;
        assert_eq!(c.validate().unwrap_err().field, "cycle_time");
        let mut c = MotionGeneratorConfig::default();
        c.initial_position[1] = 1.0;
        assert_eq!(c.validate().unwrap_err().field, "initial_position[1]");
        let mut l = JointLimits::kr150();
        l.axes[2].max_jerk = -1.0;
        let c = MotionGeneratorConfig {
            limits: LimitsSource::Explicit(l),
            ..MotionGeneratorConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "limits.axes[2].max_jerk");
        let c = MotionGeneratorConfig {
            limits: LimitsSource::Model {
                urdf: "/nonexistent/robot.urdf".into(),
                limits: None,
            },
            ..MotionGeneratorConfig::default()
        };
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "limits");
        assert!(e.message.contains("/nonexistent"), "{e}");
        let m = MotionGeneratorConfig {
            limits: LimitsSource::Model {
                urdf: concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/../../configs/robots/kr150-r3100-2.urdf"
                )
                .into(),
                limits: None,
            },
            ..MotionGeneratorConfig::default()
        };
        let loaded = m.limits.load().unwrap();
        assert_eq!(loaded.axes[5].max_jerk, 80.0);
        assert!((loaded.axes[0].max_velocity - 1.8326).abs() < 1e-12);
        assert!(ron::from_str::<MotionGeneratorConfig>("(cycle: 0.012)").is_err());
    }
}
