//! The `robot-sim` component: the simulated KR 150 on kiste ports.
//!
//! Two modes, chosen in the configuration:
//!
//! * [`SimMode::Ports`]: the robot takes [`JointSetpoint`]s on its `setpoint` input. Its
//!   periodic activity runs on its own 12 ms clock, unsynchronised with the motion generator:
//!   every robot cycle evaluates the set-point stream at the cycle's time (the newest
//!   sample stamped at or before it, by the Taylor expansion the set-point carries), so two
//!   independent 12 ms clocks never alias into jumps. The evaluation runs `setpoint_delay`
//!   (36 ms) behind the cycle's time, a jitter buffer that keeps the expansion within one
//!   cycle even when generator cycles come late or are skipped (a non-real-time machine). The cycle's time is a point of the
//!   robot's own schedule ([`CycleClock`]), not the jittery wake-up time; a cycle the
//!   scheduler skipped is caught up, so the simulated time keeps pace with the wall clock.
//!   Before the first usable set-point the robot holds its position (no time-out is counted);
//!   afterwards a set-point older than `setpoint_max_age` counts as missing and the robot's
//!   own loss handling (bridge, then brake within its limits, `setpoint_timeout`) takes over.
//! * [`SimMode::Rsi`]: the component plays the KUKA controller: every cycle it sends `<Rob>`
//!   over UDP to the configured driver and waits for `<Sen>` within the reply window
//!   ([`RsiEndpoint`]); late answers are counted and, at the configured timeout, RSI stops
//!   the robot. Set-points come only through RSI; `state` is still published for observers.
//!
//! Outputs: `state` ([`kiste_interfaces::RobotState`], every cycle, with the counters), and
//! one [`RobotEvent`] per incident on `violations` (limit violations), `timeouts`
//! (set-point and RSI time-outs) and `late` (late RSI answers), so that the deployer's report
//! shows their counts as port counters. Inputs: `setpoint` (Ports mode), `vacuum`
//! (optional, both modes), `contact` (optional, the scene's [`GripperContact`]: while it
//! is connected the vacuum builds up only when the cup seals on a parcel) and `world`
//! (optional, the scene's state: with `collision` configured, every cycle checks the robot,
//! its gripper and the held parcel against the true scene — [`crate::collision`] — and
//! writes one [`RobotEvent`] per collision on `collisions`; `RobotState::collisions` counts
//! them and the `COLLISION` fault bit is set while one lasts).
//!
//! A configuration in a deployment, for the Ports mode:
//!
//! ```
//! use kiste_robot_sim::component::{RobotSimConfig, SimMode};
//! let config: RobotSimConfig = ron::from_str(
//!     "(mode: Ports, setpoint_max_age: 0.03, robot: (servo_bandwidth: 40.0))",
//! )?;
//! assert_eq!(config.mode, SimMode::Ports);
//! assert_eq!(config.robot.servo_bandwidth, 40.0);
//! # Ok::<(), ron::error::SpannedError>(())
//! ```

use std::time::Instant;

use kiste_interfaces::{
    self as ifc, GripperContact, JointSetpoint, ParcelPose, RobotEvent, RobotEventKind,
    SceneStateHeader, VacuumCommand, robot_faults,
};
use kiste_realtime::SliceInput;
use kiste_realtime::clock::{CycleClock, Ticks};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
};
use serde::{Deserialize, Serialize};

use crate::collision::{CollisionCheckConfig, CollisionMonitor};
use crate::config::{RobotConfig, RsiControllerConfig};
use crate::robot::{MotionMode, RobotState, SimRobot, ViolationCounts, ViolationKind};
use crate::rsi::{CartesianFn, CycleOutcome, RsiController, RsiState};
use crate::udp::RsiEndpoint;

/// How the simulated robot receives its set-points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum SimMode {
    /// From the `setpoint` port, on the robot's own periodic clock.
    #[default]
    Ports,
    /// Over KUKA RSI (UDP) from a driver; the robot is the clock.
    Rsi(Box<RsiControllerConfig>),
}

fn default_max_age() -> f64 {
    0.030
}

fn default_delay() -> f64 {
    0.036
}

fn default_acknowledge_after() -> Option<f64> {
    Some(1.0)
}

/// Configuration of the `robot-sim` component (RON, strict).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSimConfig {
    /// The simulated robot (limits, servo, loss handling, vacuum); `step` must equal the
    /// activity's period.
    #[serde(default)]
    pub robot: RobotConfig,
    /// Where set-points come from.
    #[serde(default)]
    pub mode: SimMode,
    /// Ports mode: the set-point stream is evaluated this long (s) before the cycle's time —
    /// a jitter buffer. With the default of three 12 ms cycles the sample that holds at the
    /// evaluation time has arrived even when the generator woke up to about 24 ms late (or
    /// skipped two releases), so the Taylor expansion spans at most one cycle; extrapolating
    /// a jerk-limited motion over 36 ms instead errs by up to j·t³/6 ≈ 0.5 mrad, several
    /// rad/s² in the robot's acceleration check. The robot follows the stream this much
    /// later. 0 evaluates the newest sample at the cycle's time itself.
    #[serde(default = "default_delay")]
    pub setpoint_delay: f64,
    /// Ports mode: a set-point sample further than this from the evaluation time (s) is not
    /// used; the cycle counts as one without a set-point.
    #[serde(default = "default_max_age")]
    pub setpoint_max_age: f64,
    /// Seconds at rest after a fault (limit violation, RSI time-out) after which the faults
    /// are acknowledged automatically, so that a continuous set-point stream can resume;
    /// `None` keeps the robot faulted until the component restarts.
    #[serde(default = "default_acknowledge_after")]
    pub acknowledge_after: Option<f64>,
    /// RSI mode: restart RSI (a new `RSI_ON`, corrections relative to the position then)
    /// when the faults of an RSI time-out are acknowledged.
    #[serde(default)]
    pub rsi_restart: bool,
    /// RSI mode: send the Cartesian pose `RIst` computed with the built-in KR 150 R3100-2
    /// model.
    #[serde(default)]
    pub cartesian: bool,
    /// The independent collision check against the true scene (the static cell from this
    /// file, the parcels from the `world` input); `None`: no check.
    #[serde(default)]
    pub collision: Option<CollisionCheckConfig>,
}

impl Default for RobotSimConfig {
    fn default() -> Self {
        RobotSimConfig {
            robot: RobotConfig::default(),
            mode: SimMode::Ports,
            setpoint_delay: default_delay(),
            setpoint_max_age: default_max_age(),
            acknowledge_after: default_acknowledge_after(),
            rsi_restart: false,
            cartesian: false,
            collision: None,
        }
    }
}

/// Turns a robot-sim configuration error into a deployment field error (`prefix` + field).
fn field_error(e: kiste_rsi_driver::ConfigError, map: impl Fn(&str) -> String) -> ConfigError {
    match e {
        kiste_rsi_driver::ConfigError::Invalid { field, message, .. } => {
            ConfigError::new(map(&field), message)
        }
        other => ConfigError::new("", other.to_string()),
    }
}

impl RobotSimConfig {
    /// Checks every value; errors name the field as written in a deployment.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(c) = &self.collision {
            c.validate("collision")?;
        }
        self.robot
            .validate("robot-sim")
            .map_err(|e| field_error(e, |f| format!("robot.{f}")))?;
        if let SimMode::Rsi(rsi) = &self.mode {
            rsi.validate("robot-sim").map_err(|e| {
                field_error(e, |f| {
                    format!("mode.{}", f.strip_prefix("rsi.").unwrap_or(f))
                })
            })?;
        }
        if !(self.setpoint_max_age.is_finite()
            && self.setpoint_max_age > 0.0
            && self.setpoint_max_age <= 1.0)
        {
            return Err(ConfigError::new(
                "setpoint_max_age",
                format!("{} s must be in (0, 1] s", self.setpoint_max_age),
            ));
        }
        if !(self.setpoint_delay.is_finite() && (0.0..=1.0).contains(&self.setpoint_delay)) {
            return Err(ConfigError::new(
                "setpoint_delay",
                format!("{} s must be in [0, 1] s", self.setpoint_delay),
            ));
        }
        if let Some(t) = self.acknowledge_after
            && !(t.is_finite() && (0.0..=3600.0).contains(&t))
        {
            return Err(ConfigError::new(
                "acknowledge_after",
                format!("{t} s must be in [0, 3600] s"),
            ));
        }
        Ok(())
    }
}

/// Number of set-point samples the robot keeps to evaluate each cycle from the nearest one.
pub const SETPOINT_HISTORY: usize = 8;

/// The last few set-point samples, in arrival order, for choosing the one that holds at a
/// cycle's time (with a `Buffer` connection several samples can arrive per robot cycle).
#[derive(Debug, Clone)]
pub struct SetpointRing {
    samples: [JointSetpoint; SETPOINT_HISTORY],
    len: usize,
    head: usize,
}

impl Default for SetpointRing {
    fn default() -> Self {
        SetpointRing {
            samples: [JointSetpoint::default(); SETPOINT_HISTORY],
            len: 0,
            head: 0,
        }
    }
}

impl SetpointRing {
    /// Adds a sample; a sample not newer than the newest one (a restarted source on another
    /// time base) clears the history first.
    pub fn push(&mut self, s: &JointSetpoint) {
        if let Some(newest) = self.newest()
            && s.stamp_ns <= newest.stamp_ns
        {
            self.len = 0;
        }
        self.head = (self.head + 1) % SETPOINT_HISTORY;
        self.samples[self.head] = *s;
        self.len = (self.len + 1).min(SETPOINT_HISTORY);
    }

    /// The newest sample, if any.
    pub fn newest(&self) -> Option<&JointSetpoint> {
        (self.len > 0).then(|| &self.samples[self.head])
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    fn iter(&self) -> impl Iterator<Item = &JointSetpoint> {
        (0..self.len)
            .map(move |i| &self.samples[(self.head + SETPOINT_HISTORY - i) % SETPOINT_HISTORY])
    }

    /// The sample to evaluate at `t_ns`: the newest one stamped at or before `t_ns` if it is
    /// at most `max_age_ns` old, else the earliest one stamped after `t_ns` if it is at most
    /// `max_age_ns` ahead; `None` if neither exists.
    pub fn select(&self, t_ns: u64, max_age_ns: u64) -> Option<&JointSetpoint> {
        let before = self
            .iter()
            .filter(|s| s.stamp_ns <= t_ns)
            .max_by_key(|s| s.stamp_ns);
        if let Some(s) = before
            && t_ns - s.stamp_ns <= max_age_ns
        {
            return Some(s);
        }
        self.iter()
            .filter(|s| s.stamp_ns > t_ns && s.stamp_ns - t_ns <= max_age_ns)
            .min_by_key(|s| s.stamp_ns)
    }
}

/// Position of `s` at `t_ns` by its Taylor expansion, forward ([`JointSetpoint::position_at`])
/// or backward when `t_ns` is before the stamp.
pub fn evaluate(s: &JointSetpoint, t_ns: u64) -> ifc::Joints {
    if t_ns >= s.stamp_ns {
        return s.position_at(t_ns);
    }
    let dt = -((s.stamp_ns - t_ns) as f64 * 1e-9);
    let mut p = s.position;
    for (i, v) in p.iter_mut().enumerate() {
        *v += s.velocity[i] * dt + 0.5 * s.acceleration[i] * dt * dt;
    }
    p
}

fn at_rest(v: &[f64; 6], a: &[f64; 6]) -> bool {
    v.iter().all(|x| x.abs() < 1e-9) && a.iter().all(|x| x.abs() < 1e-7)
}

/// Watches the robot across steps: turns counter changes into [`RobotEvent`]s, latches the
/// kinds of the active violation fault, and acknowledges faults once the robot has rested
/// long enough.
#[derive(Debug, Clone)]
pub struct Monitor {
    acknowledged: ViolationCounts,
    rest_steps: u64,
    acknowledge_steps: Option<u64>,
    acknowledgements: u64,
}

/// Which output an event goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventPort {
    /// `violations`
    Violations,
    /// `timeouts`
    Timeouts,
    /// `late`
    Late,
}

impl Monitor {
    /// A monitor that acknowledges faults after `acknowledge_after` seconds at rest (steps
    /// of `step` seconds).
    pub fn new(acknowledge_after: Option<f64>, step: f64) -> Self {
        Monitor {
            acknowledged: ViolationCounts::default(),
            rest_steps: 0,
            acknowledge_steps: acknowledge_after.map(|t| (t / step).ceil().max(0.0) as u64),
            acknowledgements: 0,
        }
    }

    /// Times faults were acknowledged automatically.
    pub fn acknowledgements(&self) -> u64 {
        self.acknowledgements
    }

    /// Compares the state before and after one step (with the set-point `q` it was given)
    /// and reports every new incident to `emit`.
    pub fn after_step(
        &mut self,
        before: &RobotState,
        after: &RobotState,
        q: Option<&[f64; 6]>,
        step: f64,
        stamp_ns: u64,
        mut emit: impl FnMut(EventPort, RobotEvent),
    ) {
        let cycle = after.counters.cycles;
        let total = after.counters.violations.total();
        if total != before.counters.violations.total() {
            for kind in ViolationKind::ALL {
                for axis in 0..6 {
                    if after.counters.violations.get(kind, axis)
                        == before.counters.violations.get(kind, axis)
                    {
                        continue;
                    }
                    let target = q.map_or(0.0, |q| q[axis]);
                    let v = (target - before.commanded[axis]) / step;
                    let value = match kind {
                        ViolationKind::Position | ViolationKind::Discontinuity => target,
                        ViolationKind::Velocity => v,
                        ViolationKind::Acceleration => (v - before.commanded_velocity[axis]) / step,
                    };
                    let kind = match kind {
                        ViolationKind::Position => RobotEventKind::PositionViolation,
                        ViolationKind::Velocity => RobotEventKind::VelocityViolation,
                        ViolationKind::Acceleration => RobotEventKind::AccelerationViolation,
                        ViolationKind::Discontinuity => RobotEventKind::Discontinuity,
                    };
                    emit(
                        EventPort::Violations,
                        RobotEvent {
                            stamp_ns,
                            cycle,
                            kind: kind as u32,
                            axis: axis as u32,
                            total,
                            value,
                        },
                    );
                }
            }
        }
        if after.counters.setpoint_timeouts != before.counters.setpoint_timeouts {
            emit(
                EventPort::Timeouts,
                RobotEvent {
                    stamp_ns,
                    cycle,
                    kind: RobotEventKind::SetpointTimeout as u32,
                    axis: u32::MAX,
                    total: after.counters.setpoint_timeouts,
                    value: 0.0,
                },
            );
        }
        if after.faults.position_limit && !before.faults.position_limit {
            emit(
                EventPort::Violations,
                RobotEvent {
                    stamp_ns,
                    cycle,
                    kind: RobotEventKind::PositionLimit as u32,
                    axis: u32::MAX,
                    total,
                    value: 0.0,
                },
            );
        }
    }

    /// Acknowledges the robot's faults once it has been at rest for the configured time;
    /// returns `true` when it did.
    pub fn maybe_acknowledge(&mut self, robot: &mut SimRobot) -> bool {
        let s = robot.state();
        if !s.faults.any() || s.mode != MotionMode::Holding {
            self.rest_steps = 0;
            return false;
        }
        self.rest_steps += 1;
        match self.acknowledge_steps {
            Some(n) if self.rest_steps >= n.max(1) => {
                if robot.acknowledge_faults().is_ok() {
                    self.acknowledged = robot.state().counters.violations;
                    self.rest_steps = 0;
                    self.acknowledgements += 1;
                    return true;
                }
                false
            }
            _ => false,
        }
    }

    /// The [`robot_faults`] bits of `s`: the violation kinds counted since the last
    /// acknowledgement while the violation fault is active, plus time-outs and limits.
    pub fn fault_bits(&self, s: &RobotState) -> u32 {
        let mut bits = 0;
        if s.faults.violation {
            for (kind, bit) in [
                (ViolationKind::Position, robot_faults::POSITION_LIMIT),
                (ViolationKind::Velocity, robot_faults::VELOCITY_LIMIT),
                (
                    ViolationKind::Acceleration,
                    robot_faults::ACCELERATION_LIMIT,
                ),
                (ViolationKind::Discontinuity, robot_faults::DISCONTINUITY),
            ] {
                if s.counters.violations.of_kind(kind) > self.acknowledged.of_kind(kind) {
                    bits |= bit;
                }
            }
        }
        if s.faults.position_limit {
            bits |= robot_faults::POSITION_LIMIT;
        }
        if s.setpoint_timeout {
            bits |= robot_faults::SETPOINT_TIMEOUT;
        }
        if s.faults.rsi_timeout {
            bits |= robot_faults::RSI_TIMEOUT;
        }
        bits
    }
}

/// The port payload for a robot state.
pub fn state_message(
    s: &RobotState,
    fault_bits: u32,
    stamp_ns: u64,
    cycle: u64,
    enabled: bool,
    late_answers: u64,
) -> ifc::RobotState {
    ifc::RobotState {
        stamp_ns,
        cycle,
        position: s.position,
        velocity: s.velocity,
        acceleration: s.acceleration,
        commanded: s.commanded,
        faults: fault_bits,
        vacuum_on: u32::from(s.vacuum.commanded),
        vacuum_ok: u32::from(s.vacuum.vacuum_ok),
        enabled: u32::from(enabled),
        limit_violations: s.counters.violations.total(),
        setpoint_timeouts: s.counters.setpoint_timeouts,
        late_answers,
        collisions: 0,
    }
}

/// The Ports-mode robot without ports: feed it set-point samples, advance it at wake-up
/// times, read its state. Pure and allocation-free; the component is a thin wrapper.
#[derive(Debug, Clone)]
pub struct PortsRobot {
    robot: SimRobot,
    clock: CycleClock,
    ring: SetpointRing,
    monitor: Monitor,
    max_age_ns: u64,
    delay_ns: u64,
    engaged: bool,
    last_tick_ns: u64,
    steps: u64,
}

impl PortsRobot {
    /// A robot for `config` stepping every `period_ns` (which must equal `config.robot.step`).
    pub fn new(config: &RobotSimConfig, period_ns: u64) -> Result<Self, ComponentError> {
        let robot = SimRobot::new(&config.robot).map_err(|e| ComponentError::new(e.to_string()))?;
        Ok(PortsRobot {
            monitor: Monitor::new(config.acknowledge_after, config.robot.step),
            robot,
            clock: CycleClock::new(period_ns),
            ring: SetpointRing::default(),
            max_age_ns: (config.setpoint_max_age * 1e9) as u64,
            delay_ns: (config.setpoint_delay * 1e9) as u64,
            engaged: false,
            last_tick_ns: 0,
            steps: 0,
        })
    }

    /// Starts a new schedule at the next [`advance`](Self::advance) (after a stop/start).
    pub fn restart_clock(&mut self) {
        self.clock.reset();
    }

    /// Adds a set-point sample.
    pub fn push_setpoint(&mut self, s: &JointSetpoint) {
        self.ring.push(s);
    }

    /// Switches the vacuum.
    pub fn command_vacuum(&mut self, on: bool) {
        self.robot.command_vacuum(on);
    }

    /// Whether the suction cup seals on something (the scene's [`GripperContact`]).
    pub fn set_sealed(&mut self, sealed: bool) {
        self.robot.set_sealed(sealed);
    }

    /// Runs the cycles due at `now_ns`; incidents go to `emit`. Returns the cycles run.
    pub fn advance(&mut self, now_ns: u64, mut emit: impl FnMut(EventPort, RobotEvent)) -> u64 {
        let ticks = self.due(now_ns);
        for k in ticks.first..ticks.first + ticks.count {
            self.run_tick(k, &mut emit);
        }
        ticks.count
    }

    /// The cycles of the robot's schedule due at `now_ns` (run each with
    /// [`run_tick`](Self::run_tick)).
    pub fn due(&mut self, now_ns: u64) -> Ticks {
        let s = self.robot.state();
        let resting = at_rest(&s.velocity, &s.acceleration)
            && self
                .ring
                .newest()
                .is_none_or(|n| at_rest(&n.velocity, &n.acceleration));
        self.clock.advance(now_ns, resting)
    }

    /// Runs cycle `k` of the schedule; incidents go to `emit`.
    pub fn run_tick(&mut self, k: u64, mut emit: impl FnMut(EventPort, RobotEvent)) {
        let t = self.clock.time_of(k);
        self.step_at(t, &mut emit);
    }

    fn step_at(&mut self, t_ns: u64, emit: &mut impl FnMut(EventPort, RobotEvent)) {
        let at = t_ns.saturating_sub(self.delay_ns);
        let q = match self.ring.select(at, self.max_age_ns) {
            Some(sp) => {
                self.engaged = true;
                Some(evaluate(sp, at))
            }
            // Before external control starts the controller holds where it is.
            None if !self.engaged => Some(self.robot.state().commanded),
            None => None,
        };
        let before = *self.robot.state();
        let step = self.robot.step_time();
        self.robot.step(q.as_ref());
        self.monitor
            .after_step(&before, self.robot.state(), q.as_ref(), step, t_ns, emit);
        self.monitor.maybe_acknowledge(&mut self.robot);
        self.last_tick_ns = t_ns;
        self.steps += 1;
    }

    /// The simulated robot.
    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }

    /// Whether external set-points have been followed at least once.
    pub fn engaged(&self) -> bool {
        self.engaged
    }

    /// Times the schedule was re-anchored after a stall longer than [`kiste_realtime::clock::MAX_CATCH_UP`] cycles.
    pub fn clock_slips(&self) -> u64 {
        self.clock.slips()
    }

    /// The monitor (acknowledgements, fault bits).
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    /// The state for the `state` port, stamped with the time of the last cycle run.
    pub fn message(&self) -> ifc::RobotState {
        let s = self.robot.state();
        let enabled = self.engaged && !s.faults.any() && !s.halted && !s.setpoint_timeout;
        state_message(
            s,
            self.monitor.fault_bits(s),
            self.last_tick_ns,
            s.counters.cycles,
            enabled,
            0,
        )
    }
}

/// The RSI-mode robot: the controller state machine, its UDP endpoint and the robot.
#[derive(Debug)]
pub struct RsiRobot {
    robot: SimRobot,
    controller: RsiController,
    endpoint: RsiEndpoint,
    monitor: Monitor,
    ipoc_start: u64,
    ipoc_step: u64,
    restart: bool,
    restarts: u64,
    last_stamp_ns: u64,
    /// The controller's own cycle schedule. A real controller never misses a cycle; when the
    /// simulated one was not scheduled (a stalled machine), the cycles it missed are run at
    /// the next wake-up, so that its IPOC, its motion and the wall clock keep pace — the
    /// driver evaluates the set-point stream at the time the IPOC names.
    clock: CycleClock,
}

impl RsiRobot {
    /// Binds the endpoint and builds controller and robot (the configuration's mode must be
    /// [`SimMode::Rsi`]).
    pub fn new(config: &RobotSimConfig) -> Result<Self, ComponentError> {
        let SimMode::Rsi(rsi) = &config.mode else {
            return Err(ComponentError::new("the configuration is not in RSI mode"));
        };
        let robot = SimRobot::new(&config.robot).map_err(|e| ComponentError::new(e.to_string()))?;
        let mut controller =
            RsiController::new(rsi).map_err(|e| ComponentError::new(e.to_string()))?;
        if config.cartesian {
            let model = kiste_robot_model::RobotModel::kr150_r3100_2()
                .map_err(|e| ComponentError::new(format!("robot model: {e}")))?;
            controller.set_cartesian(Some(CartesianFn::new(move |q| {
                kiste_rsi_driver::xyzabc_from_pose(&model.fk(q))
            })));
        }
        let endpoint = RsiEndpoint::bind(rsi).map_err(|e| {
            ComponentError::new(format!(
                "cannot bind the RSI socket {}: {e}",
                rsi.bind_address
            ))
        })?;
        Ok(RsiRobot {
            monitor: Monitor::new(config.acknowledge_after, config.robot.step),
            robot,
            controller,
            endpoint,
            ipoc_start: rsi.ipoc_start,
            ipoc_step: rsi.ipoc_step,
            restart: config.rsi_restart,
            restarts: 0,
            last_stamp_ns: 0,
            clock: CycleClock::new((config.robot.step * 1e9).round() as u64),
        })
    }

    /// Times the controller's schedule was re-anchored after a stall longer than
    /// [`kiste_realtime::clock::MAX_CATCH_UP`] cycles.
    pub fn clock_slips(&self) -> u64 {
        self.clock.slips()
    }

    /// `RSI_ON`: corrections are relative to the robot's commanded position from now on; the
    /// controller's schedule starts at the next [`due`](Self::due).
    pub fn start(&mut self) {
        self.controller.start(self.robot.state());
        self.clock.reset();
    }

    /// The cycles of the controller's schedule due at `now_ns` — one normally, the missed
    /// ones too after a stall — to run each with [`run_tick`](Self::run_tick).
    pub fn due(&mut self, now_ns: u64) -> Ticks {
        self.clock.advance(now_ns, false)
    }

    /// Runs cycle `k` of the schedule: a full RSI exchange with its own reply window, starting
    /// now; incidents go to `emit`.
    pub fn run_tick(
        &mut self,
        k: u64,
        emit: impl FnMut(EventPort, RobotEvent),
    ) -> std::io::Result<CycleOutcome> {
        let stamp_ns = self.clock.time_of(k);
        self.cycle(Instant::now(), stamp_ns, emit)
    }

    /// The local address of the controller's socket.
    pub fn local_addr(&self) -> std::io::Result<std::net::SocketAddr> {
        self.endpoint.local_addr()
    }

    /// Switches the vacuum.
    pub fn command_vacuum(&mut self, on: bool) {
        self.robot.command_vacuum(on);
    }

    /// Whether the suction cup seals on something (the scene's [`GripperContact`]).
    pub fn set_sealed(&mut self, sealed: bool) {
        self.robot.set_sealed(sealed);
    }

    /// One RSI cycle started at `cycle_start` (`stamp_ns` on `CLOCK_MONOTONIC`): send
    /// `<Rob>`, wait for `<Sen>` within the reply window, step the robot.
    pub fn cycle(
        &mut self,
        cycle_start: Instant,
        stamp_ns: u64,
        mut emit: impl FnMut(EventPort, RobotEvent),
    ) -> std::io::Result<CycleOutcome> {
        let before = *self.robot.state();
        let outcome =
            self.endpoint
                .run_cycle(&mut self.controller, &mut self.robot, cycle_start)?;
        let q = match &outcome {
            CycleOutcome::Answered { setpoint, .. } => Some(setpoint),
            _ => None,
        };
        let step = self.robot.step_time();
        self.monitor
            .after_step(&before, self.robot.state(), q, step, stamp_ns, &mut emit);
        let cycle = self.ipoc();
        let late = self.controller.counters().late;
        match outcome {
            CycleOutcome::Late { .. } | CycleOutcome::TimedOut => emit(
                EventPort::Late,
                RobotEvent {
                    stamp_ns,
                    cycle,
                    kind: RobotEventKind::RsiLate as u32,
                    axis: u32::MAX,
                    total: late,
                    value: 0.0,
                },
            ),
            _ => {}
        }
        if outcome == CycleOutcome::TimedOut {
            emit(
                EventPort::Timeouts,
                RobotEvent {
                    stamp_ns,
                    cycle,
                    kind: RobotEventKind::RsiTimeout as u32,
                    axis: u32::MAX,
                    total: self.robot.state().counters.faults,
                    value: 0.0,
                },
            );
        }
        let timed_out = self.controller.state() == RsiState::TimedOut;
        if self.monitor.maybe_acknowledge(&mut self.robot) && timed_out && self.restart {
            self.controller.start(self.robot.state());
            self.restarts += 1;
        }
        self.last_stamp_ns = stamp_ns;
        Ok(outcome)
    }

    /// The IPOC of the last cycle.
    pub fn ipoc(&self) -> u64 {
        let cycles = self.controller.counters().cycles;
        self.ipoc_start
            .wrapping_add(cycles.saturating_sub(1).wrapping_mul(self.ipoc_step))
    }

    /// The controller (link state and counters).
    pub fn controller(&self) -> &RsiController {
        &self.controller
    }

    /// The endpoint (socket counters).
    pub fn endpoint(&self) -> &RsiEndpoint {
        &self.endpoint
    }

    /// The simulated robot.
    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }

    /// Times RSI was restarted after a time-out.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// The state for the `state` port.
    pub fn message(&self) -> ifc::RobotState {
        let s = self.robot.state();
        let enabled = self.controller.state() == RsiState::Running && !s.faults.any() && !s.halted;
        state_message(
            s,
            self.monitor.fault_bits(s),
            self.last_stamp_ns,
            self.ipoc(),
            enabled,
            self.controller.counters().late,
        )
    }
}

/// The running simulation of either mode.
#[derive(Debug)]
enum Sim {
    Ports(Box<PortsRobot>),
    Rsi(Box<RsiRobot>),
}

/// The `robot-sim` component (see the module documentation).
pub struct RobotSimComponent {
    config: RobotSimConfig,
    setpoint: Input<JointSetpoint>,
    vacuum: Input<VacuumCommand>,
    contact: Input<GripperContact>,
    world: SliceInput<SceneStateHeader, ParcelPose>,
    state: Output<ifc::RobotState>,
    collisions: Output<RobotEvent>,
    monitor: Option<CollisionMonitor>,
    violations: Output<RobotEvent>,
    timeouts: Output<RobotEvent>,
    late: Output<RobotEvent>,
    sim: Option<Sim>,
}

impl RobotSimComponent {
    fn emit(
        violations: &mut Output<RobotEvent>,
        timeouts: &mut Output<RobotEvent>,
        late: &mut Output<RobotEvent>,
        port: EventPort,
        event: RobotEvent,
    ) {
        // A failed write is counted as dropped by the port; the loop goes on.
        let _ = match port {
            EventPort::Violations => violations.write(event),
            EventPort::Timeouts => timeouts.write(event),
            EventPort::Late => late.write(event),
        };
    }

    /// Checks one cycle's state against the true scene (if configured) and publishes it.
    fn publish(
        mut message: ifc::RobotState,
        monitor: Option<&mut CollisionMonitor>,
        collisions: &mut Output<RobotEvent>,
        state: &mut Output<ifc::RobotState>,
    ) {
        if let Some(monitor) = monitor {
            if monitor
                .check_following(&message.position, &message.commanded)
                .is_some()
            {
                let _ = collisions.write(RobotEvent {
                    stamp_ns: message.stamp_ns,
                    cycle: message.cycle,
                    kind: RobotEventKind::Collision as u32,
                    axis: u32::MAX,
                    total: monitor.collisions(),
                    value: 0.0,
                });
            }
            message.collisions = monitor.collisions();
            if monitor.in_collision() {
                message.faults |= robot_faults::COLLISION;
            }
        }
        let _ = state.write(message);
    }
}

impl Component for RobotSimComponent {
    const TYPE: &'static str = "robot-sim";
    const SUMMARY: &'static str = "simulated KUKA KR 150: follows set-points from a port or plays \
                                   the RSI controller over UDP; publishes its state and incidents";
    type Config = RobotSimConfig;

    fn default_activity() -> Activity {
        Activity::Periodic {
            period_ms: 12.0,
            priority: 0,
            cpu: None,
            lock_memory: false,
        }
    }

    fn check_config(config: &RobotSimConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn new(ports: &mut Ports, config: RobotSimConfig) -> Result<Self, ComponentError> {
        Ok(RobotSimComponent {
            setpoint: ports.optional_input("setpoint")?,
            vacuum: ports.optional_input("vacuum")?,
            contact: ports.optional_input("contact")?,
            world: ports.optional_slice_input("world")?,
            state: ports.output("state")?,
            collisions: ports.output("collisions")?,
            monitor: None,
            violations: ports.output("violations")?,
            timeouts: ports.output("timeouts")?,
            late: ports.output("late")?,
            config,
            sim: None,
        })
    }

    fn configure(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Some(period) = cx.period else {
            return Err(ComponentError::new(
                "robot-sim needs a Periodic activity (its period is the robot's cycle)",
            ));
        };
        if (period.as_secs_f64() - self.config.robot.step).abs() > 1e-9 {
            return Err(ComponentError::new(format!(
                "the activity period {} ms differs from robot.step {} ms; they must be equal",
                period.as_secs_f64() * 1e3,
                self.config.robot.step * 1e3
            )));
        }
        let sim = match &self.config.mode {
            SimMode::Ports => {
                if !self.setpoint.is_connected() {
                    return Err(ComponentError::new(
                        "Ports mode needs its 'setpoint' input connected",
                    ));
                }
                Sim::Ports(Box::new(PortsRobot::new(
                    &self.config,
                    period.as_nanos() as u64,
                )?))
            }
            SimMode::Rsi(_) => {
                if self.setpoint.is_connected() {
                    return Err(ComponentError::new(
                        "RSI mode takes set-points only over RSI; leave 'setpoint' unconnected",
                    ));
                }
                Sim::Rsi(Box::new(RsiRobot::new(&self.config)?))
            }
        };
        self.monitor = match &self.config.collision {
            Some(c) => {
                if !self.world.is_connected() {
                    return Err(ComponentError::new(
                        "the collision check needs the scene's state on the 'world' input",
                    ));
                }
                Some(
                    CollisionMonitor::new(c, "collision")
                        .map_err(|e| ComponentError::new(e.to_string()))?,
                )
            }
            None => None,
        };
        let mut sim = sim;
        if self.contact.is_connected() {
            // The scene decides: nothing is sealed until its first contact sample says so.
            match &mut sim {
                Sim::Ports(p) => p.set_sealed(false),
                Sim::Rsi(r) => r.set_sealed(false),
            }
        }
        self.sim = Some(sim);
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        match &mut self.sim {
            Some(Sim::Ports(p)) => p.restart_clock(),
            Some(Sim::Rsi(r)) => {
                r.start();
                tracing::info!(
                    "RSI controller on {} sending to the driver",
                    r.local_addr()
                        .map(|a| a.to_string())
                        .unwrap_or_else(|e| e.to_string())
                );
            }
            None => return Err(ComponentError::new("start before configure")),
        }
        self.state.update_connections();
        self.collisions.update_connections();
        self.violations.update_connections();
        self.timeouts.update_connections();
        self.late.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Self {
            sim,
            setpoint,
            vacuum,
            contact,
            world,
            state,
            collisions,
            monitor,
            violations,
            timeouts,
            late,
            ..
        } = self;
        let Some(sim) = sim else {
            return Err(ComponentError::fatal("update before configure"));
        };
        let vacuum = vacuum.read().new_value().map(|v| v.on != 0);
        let sealed = contact.read().new_value().map(|c| c.sealed != 0);
        if let Some(monitor) = monitor.as_mut()
            && let Read::New(w) = world.read()
        {
            // A refused sample keeps the previous world; it is counted (and reported when the
            // component stops: no logging in the loop).
            let _ = monitor.apply_world(w.header, w.data);
        }
        let mut emit = |port, e| Self::emit(violations, timeouts, late, port, e);
        // Every cycle due — several after a stall — is checked and published on its own, so
        // that observers and the collision check see the motion cycle by cycle.
        match sim {
            Sim::Ports(p) => {
                if let Some(on) = vacuum {
                    p.command_vacuum(on);
                }
                if let Some(sealed) = sealed {
                    p.set_sealed(sealed);
                }
                while let Read::New(s) = setpoint.read() {
                    p.push_setpoint(s);
                }
                let ticks = p.due(cx.now_ns);
                for k in ticks.first..ticks.first + ticks.count {
                    p.run_tick(k, &mut emit);
                    Self::publish(p.message(), monitor.as_mut(), collisions, state);
                }
            }
            Sim::Rsi(r) => {
                if let Some(on) = vacuum {
                    r.command_vacuum(on);
                }
                if let Some(sealed) = sealed {
                    r.set_sealed(sealed);
                }
                let ticks = r.due(cx.now_ns);
                for k in ticks.first..ticks.first + ticks.count {
                    if let Err(e) = r.run_tick(k, &mut emit) {
                        return Err(ComponentError::new(format!("RSI socket: {e}")));
                    }
                    Self::publish(r.message(), monitor.as_mut(), collisions, state);
                }
            }
        }
        Ok(())
    }

    fn recover(&mut self, cx: &Context) -> Result<(), ComponentError> {
        self.update(cx)
    }

    fn stop(&mut self, _cx: &Context) {
        match &self.sim {
            Some(Sim::Ports(p)) => {
                let c = &p.robot().state().counters;
                tracing::info!(
                    "robot-sim stopped: {} cycles, {} limit violations ({}), {} set-point \
                     timeouts, {} faults, {} acknowledged, {} schedule slips",
                    c.cycles,
                    c.violations.total(),
                    c.violations,
                    c.setpoint_timeouts,
                    c.faults,
                    p.monitor().acknowledgements(),
                    p.clock_slips()
                );
            }
            Some(Sim::Rsi(r)) => {
                let c = &r.robot().state().counters;
                let l = r.controller().counters();
                tracing::info!(
                    "robot-sim (RSI) stopped: {} cycles, {} answered, {} late, {} limit \
                     violations ({}), {} faults, {} RSI restarts, {} schedule slips",
                    l.cycles,
                    l.answered,
                    l.late,
                    c.violations.total(),
                    c.violations,
                    c.faults,
                    r.restarts(),
                    r.clock_slips()
                );
            }
            None => {}
        }
        if let Some(m) = &self.monitor {
            tracing::info!(
                "collision check: {} collisions ({} cycles in collision), {} scene states refused",
                m.collisions(),
                m.colliding_cycles(),
                m.refused_samples()
            );
            for (i, c) in m.first_contacts().iter().enumerate() {
                tracing::warn!("collision {}: {c}", i + 1);
            }
        }
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.sim = None;
        self.monitor = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kiste_interfaces::MotionState;

    const P: u64 = 12_000_000;

    fn sample(stamp_ns: u64, p: f64, v: f64, a: f64) -> JointSetpoint {
        let mut s = JointSetpoint {
            stamp_ns,
            state: MotionState::Moving as u32,
            ..JointSetpoint::default()
        };
        s.position[0] = p;
        s.velocity[0] = v;
        s.acceleration[0] = a;
        s
    }

    #[test]
    fn ring_selects_the_sample_that_holds_and_respects_the_age_limit() {
        let mut r = SetpointRing::default();
        assert!(r.select(100, 10).is_none());
        for k in 1..=10u64 {
            r.push(&sample(k * 100, k as f64, 0.0, 0.0));
        }
        assert_eq!(r.select(550, 1000).unwrap().stamp_ns, 500);
        assert_eq!(r.select(500, 1000).unwrap().stamp_ns, 500);
        // older than the history (8 samples: 300..=1000): the earliest kept one, ahead
        assert_eq!(r.select(250, 1000).unwrap().stamp_ns, 300);
        assert!(r.select(250, 40).is_none(), "50 ns ahead, limit 40");
        assert!(
            r.select(1100, 50).is_none(),
            "newest is 100 ns old, limit 50"
        );
        assert_eq!(r.select(1100, 100).unwrap().stamp_ns, 1000);
        // a restarted source on an earlier time base replaces the history
        r.push(&sample(150, 0.0, 0.0, 0.0));
        assert_eq!(r.newest().unwrap().stamp_ns, 150);
        assert_eq!(r.select(1000, 10_000).unwrap().stamp_ns, 150);
    }

    #[test]
    fn evaluation_is_the_same_polynomial_both_ways() {
        let s = sample(1_000_000_000, 0.5, 1.2, -2.0);
        for dt_ms in [-12.0f64, -3.0, 0.0, 5.0, 12.0] {
            let t = (1_000_000_000.0 + dt_ms * 1e6) as u64;
            let dt = dt_ms * 1e-3;
            let want = 0.5 + 1.2 * dt - 1.0 * dt * dt;
            assert!((evaluate(&s, t)[0] - want).abs() < 1e-12, "{dt_ms} ms");
        }
    }

    /// A jerk-limited-looking motion of axis 1: p(t) = A (1 - cos ωt), written by a
    /// "generator" on its own 12 ms grid with phase `phase_ns`.
    fn generator_sample(t_ns: u64, start_ns: u64, base: [f64; 6]) -> JointSetpoint {
        let a = 0.4;
        let w = 1.5;
        let t = (t_ns - start_ns) as f64 * 1e-9;
        let mut s = JointSetpoint {
            stamp_ns: t_ns,
            position: base,
            state: MotionState::Moving as u32,
            ..JointSetpoint::default()
        };
        s.position[0] += a * (1.0 - (w * t).cos());
        s.velocity[0] = a * w * (w * t).sin();
        s.acceleration[0] = a * w * w * (w * t).cos();
        s
    }

    #[test]
    fn unsynchronised_clocks_and_jitter_cause_no_violation() {
        let config = RobotSimConfig::default();
        let base = config.robot.initial_position;
        let mut robot = PortsRobot::new(&config, P).unwrap();
        let start = 10_000_000_000u64;
        let phase = 7_300_000; // the generator's grid is 7.3 ms after the robot's
        let mut events = Vec::new();
        let mut next_gen = start + phase;
        for k in 0..1500u64 {
            let wake = start + k * P + (k * 7919 % 13) * 30_000; // up to 0.4 ms jitter
            while next_gen <= wake {
                robot.push_setpoint(&generator_sample(next_gen, start + phase, base));
                next_gen += P;
            }
            // every 200 cycles the robot misses two releases
            if k % 200 == 199 {
                continue;
            }
            robot.advance(wake, |p, e| events.push((p, e)));
        }
        let s = robot.robot().state();
        assert!(events.is_empty(), "{events:?}");
        assert_eq!(s.counters.violations.total(), 0);
        assert_eq!(s.counters.setpoint_timeouts, 0);
        assert!(
            s.counters.cycles >= 1499,
            "caught up: {}",
            s.counters.cycles
        );
        assert!(robot.engaged());
        let m = robot.message();
        assert_eq!(m.enabled, 1);
        assert_eq!(m.faults, 0);
        assert!((m.position[0] - s.position[0]).abs() < 1e-15);
    }

    #[test]
    fn losing_the_stream_brakes_within_limits_and_resumes_continuously() {
        let config = RobotSimConfig::default();
        let base = config.robot.initial_position;
        let mut robot = PortsRobot::new(&config, P).unwrap();
        let start = 10_000_000_000u64;
        let mut events = Vec::new();
        // 1 s of motion, then the generator dies
        for k in 0..80u64 {
            let t = start + k * P;
            robot.push_setpoint(&generator_sample(t + 3_000_000, start, base));
            robot.advance(t + 4_000_000, |p, e| events.push((p, e)));
        }
        assert!(robot.robot().state().velocity[0].abs() > 0.1, "moving");
        let mut k = 80;
        while robot.robot().state().mode != MotionMode::Holding {
            robot.advance(start + k * P + 4_000_000, |p, e| events.push((p, e)));
            k += 1;
            assert!(k < 400, "never came to rest");
        }
        let s = *robot.robot().state();
        assert_eq!(s.counters.violations.total(), 0);
        assert_eq!(s.counters.setpoint_timeouts, 1);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].0, EventPort::Timeouts);
        assert_eq!(events[0].1.kind, RobotEventKind::SetpointTimeout as u32);
        let m = robot.message();
        assert_ne!(m.faults & robot_faults::SETPOINT_TIMEOUT, 0);
        assert_eq!(m.enabled, 0);
        // a restarted generator starts at the actual position, at rest
        let resume = JointSetpoint {
            stamp_ns: start + k * P,
            position: s.position,
            state: MotionState::Idle as u32,
            ..JointSetpoint::default()
        };
        for j in 0..10 {
            let mut sp = resume;
            sp.stamp_ns += j * P;
            robot.push_setpoint(&sp);
            robot.advance(start + (k + j) * P + 4_000_000, |p, e| events.push((p, e)));
        }
        assert_eq!(robot.robot().state().counters.violations.total(), 0);
        assert_eq!(robot.robot().state().mode, MotionMode::Tracking);
        assert_eq!(robot.message().faults, 0);
        assert_eq!(robot.message().enabled, 1);
    }

    #[test]
    fn a_jump_is_a_violation_reported_once_per_axis_and_acknowledged_at_rest() {
        let config = RobotSimConfig {
            acknowledge_after: Some(0.1),
            setpoint_delay: 0.0,
            ..RobotSimConfig::default()
        };
        let base = config.robot.initial_position;
        let mut robot = PortsRobot::new(&config, P).unwrap();
        let start = 10_000_000_000u64;
        let mut events = Vec::new();
        let mut sp = JointSetpoint {
            stamp_ns: start,
            position: base,
            ..JointSetpoint::default()
        };
        robot.push_setpoint(&sp);
        robot.advance(start, |p, e| events.push((p, e)));
        sp.stamp_ns += P;
        sp.position[1] += 0.1; // 8 rad/s in one cycle
        robot.push_setpoint(&sp);
        robot.advance(start + P, |p, e| events.push((p, e)));
        assert!(!events.is_empty());
        assert!(
            events
                .iter()
                .all(|(p, e)| *p == EventPort::Violations && e.axis == 1)
        );
        assert!(
            events
                .iter()
                .any(|(_, e)| e.kind == RobotEventKind::VelocityViolation as u32
                    && (e.value - 0.1 / 0.012).abs() < 1e-6)
        );
        let m = robot.message();
        assert_ne!(m.faults & robot_faults::VELOCITY_LIMIT, 0);
        assert!(m.limit_violations >= 1);
        // the robot was at rest: it holds, and after 0.1 s the fault is acknowledged
        for j in 2..20 {
            sp.stamp_ns = start + j * P;
            sp.position = base;
            robot.push_setpoint(&sp);
            robot.advance(start + j * P, |p, e| events.push((p, e)));
        }
        assert_eq!(robot.monitor().acknowledgements(), 1);
        assert_eq!(robot.message().faults, 0);
    }

    #[test]
    fn config_errors_name_the_deployment_field() {
        let mut c = RobotSimConfig::default();
        c.validate().unwrap();
        c.robot.step = 0.0;
        assert_eq!(c.validate().unwrap_err().field, "robot.step");
        let mut c = RobotSimConfig {
            setpoint_max_age: f64::NAN,
            ..RobotSimConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "setpoint_max_age");
        c.setpoint_max_age = 0.03;
        let mut rsi = RsiControllerConfig::new("127.0.0.1:1".parse().unwrap());
        rsi.timeout = 0;
        c.mode = SimMode::Rsi(Box::new(rsi));
        assert_eq!(c.validate().unwrap_err().field, "mode.timeout");
        let text =
            "(mode: Rsi((driver_address: \"127.0.0.1:59152\", timeout: 50)), rsi_restart: true)";
        let parsed: RobotSimConfig = ron::from_str(text).unwrap();
        assert!(matches!(&parsed.mode, SimMode::Rsi(r) if r.timeout == 50));
        assert!(ron::from_str::<RobotSimConfig>("(modes: Ports)").is_err());
    }

    #[test]
    fn rsi_mode_follows_the_driver_counts_late_answers_and_restarts_after_a_timeout() {
        use kiste_rsi_driver::{DriverConfig, DriverSocket, RsiDriver};
        use std::net::UdpSocket;
        use std::sync::atomic::{AtomicBool, Ordering};
        use std::time::Duration;

        let driver_udp = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut rsi = RsiControllerConfig::new(driver_udp.local_addr().unwrap());
        rsi.bind_address = "127.0.0.1:0".parse().unwrap();
        rsi.reply_window = 0.05;
        rsi.timeout = 5;
        let config = RobotSimConfig {
            mode: SimMode::Rsi(Box::new(rsi)),
            acknowledge_after: Some(0.05),
            rsi_restart: true,
            cartesian: true,
            ..RobotSimConfig::default()
        };
        config.validate().unwrap();
        let mut robot = RsiRobot::new(&config).unwrap();
        let robot_addr = robot.local_addr().unwrap();
        let mut driver_config = DriverConfig::new(robot_addr.ip());
        driver_config.robot_port = Some(robot_addr.port());
        let mut driver = RsiDriver::new(&driver_config).unwrap();
        let mut socket = DriverSocket::from_socket(driver_udp, Duration::from_millis(5)).unwrap();
        robot.start();
        let stop = AtomicBool::new(false);
        let mut events: Vec<(EventPort, RobotEvent)> = Vec::new();
        let mut answered = 0u64;
        std::thread::scope(|s| {
            s.spawn(|| {
                let _ = socket.serve(&mut driver, &stop, |d| {
                    // A1 moves 0.05 rad on a cosine over 1 s from the start position.
                    let start = d.start_position().unwrap();
                    let k = d.counters().frames as f64;
                    let blend = (1.0 - (std::f64::consts::PI * (k / 80.0).min(1.0)).cos()) / 2.0;
                    let mut t = start;
                    t[0] += 0.05 * blend;
                    let _ = d.set_target(&t);
                });
            });
            for k in 0..120u64 {
                let outcome = robot
                    .cycle(Instant::now(), k * P, |p, e| events.push((p, e)))
                    .unwrap();
                if matches!(outcome, CycleOutcome::Answered { .. }) {
                    answered += 1;
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            stop.store(true, Ordering::Relaxed);
        });
        let m = robot.message();
        assert!(answered > 60, "{answered} of 120 answered");
        assert_eq!(m.limit_violations, 0, "{events:?}");
        assert_eq!(m.late_answers, robot.controller().counters().late);
        assert_eq!(
            events.iter().filter(|(p, _)| *p == EventPort::Late).count() as u64,
            m.late_answers
        );
        assert_eq!(m.cycle, 1_000_000 + 119 * 12, "the IPOC");
        let a1 = robot.robot().state().commanded[0];
        assert!(
            a1 > 0.02 && a1 < 0.05 + 1e-5,
            "A1 followed the corrections: {a1}"
        );
        // the driver is gone: five late cycles stop RSI, the robot brakes and, once at rest
        // for 50 ms, its faults are acknowledged and RSI restarts
        let mut k = 120;
        while robot.restarts() == 0 {
            robot
                .cycle(Instant::now(), k * P, |p, e| events.push((p, e)))
                .unwrap();
            k += 1;
            assert!(k < 200, "RSI never restarted: {:?}", robot.message());
        }
        assert!(
            events
                .iter()
                .any(|(p, e)| *p == EventPort::Timeouts
                    && e.kind == RobotEventKind::RsiTimeout as u32)
        );
        assert_eq!(robot.controller().state(), RsiState::Running);
        assert_eq!(robot.robot().state().counters.violations.total(), 0);
        assert_eq!(robot.message().faults & robot_faults::RSI_TIMEOUT, 0);
    }
}
