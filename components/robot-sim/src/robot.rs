//! The simulated robot: six servo axes with limits, set-point checks, set-point-loss
//! handling, faults, braking and the vacuum gripper. Pure and allocation-free per step.

use crate::config::{MissingSetpoint, RobotConfig};
use crate::servo::{self, AxisDynamics, AxisState};
use crate::vacuum::{Vacuum, VacuumState};
use kiste_rsi_driver::ConfigError;
use std::fmt;

/// What the axes are doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MotionMode {
    /// At rest, holding position.
    #[default]
    Holding,
    /// Following set-points.
    Tracking,
    /// Decelerating to rest within the limits (after a fault, a stop or set-point loss).
    Braking,
}

/// The kinds of set-point violation, counted per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ViolationKind {
    /// The set-point is outside the position limits (or not finite).
    Position,
    /// Following it would exceed the velocity limit.
    Velocity,
    /// Following it would exceed the acceleration limit.
    Acceleration,
    /// After motion stopped, the first set-point is not at the actual position.
    Discontinuity,
}

impl ViolationKind {
    /// Number of kinds.
    pub const COUNT: usize = 4;
    /// All kinds, in index order.
    pub const ALL: [ViolationKind; 4] = [
        Self::Position,
        Self::Velocity,
        Self::Acceleration,
        Self::Discontinuity,
    ];

    /// Dense index.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// A short stable name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Acceleration => "acceleration",
            Self::Discontinuity => "discontinuity",
        }
    }
}

/// Violation counters by kind and axis.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViolationCounts(pub [[u64; 6]; ViolationKind::COUNT]);

impl ViolationCounts {
    /// The count for `kind` on axis `axis` (0 = A1).
    pub fn get(&self, kind: ViolationKind, axis: usize) -> u64 {
        self.0[kind.index()][axis]
    }

    /// The count for `kind` over all axes.
    pub fn of_kind(&self, kind: ViolationKind) -> u64 {
        self.0[kind.index()].iter().sum()
    }

    /// All violations.
    pub fn total(&self) -> u64 {
        self.0.iter().flatten().sum()
    }
}

/// The non-zero counts by kind and axis, e.g. `velocity A1 ×2, acceleration A3 ×1`, or
/// `none`.
///
/// ```
/// use kiste_robot_sim::robot::{ViolationCounts, ViolationKind};
/// let mut c = ViolationCounts::default();
/// c.0[ViolationKind::Velocity.index()][0] = 2;
/// assert_eq!(c.to_string(), "velocity A1 ×2");
/// assert_eq!(ViolationCounts::default().to_string(), "none");
/// ```
impl std::fmt::Display for ViolationCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut first = true;
        for kind in ViolationKind::ALL {
            for axis in 0..6 {
                let n = self.get(kind, axis);
                if n > 0 {
                    if !first {
                        f.write_str(", ")?;
                    }
                    first = false;
                    write!(f, "{} A{} ×{n}", kind.name(), axis + 1)?;
                }
            }
        }
        if first {
            f.write_str("none")?;
        }
        Ok(())
    }
}

/// Fault flags; any fault stops the robot until [`SimRobot::acknowledge_faults`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Faults {
    /// A set-point violated a limit.
    pub violation: bool,
    /// The RSI link timed out (too many late answers).
    pub rsi_timeout: bool,
    /// An axis left its position limits (only possible while braking).
    pub position_limit: bool,
}

impl Faults {
    /// Whether any fault is set.
    pub fn any(&self) -> bool {
        self.violation || self.rsi_timeout || self.position_limit
    }
}

/// Counters of the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RobotCounters {
    /// Steps taken.
    pub cycles: u64,
    /// Set-points accepted.
    pub setpoints: u64,
    /// Set-points refused because the robot was faulted or halted.
    pub ignored_setpoints: u64,
    /// Violations by kind and axis.
    pub violations: ViolationCounts,
    /// Transitions into `setpoint_timeout`.
    pub setpoint_timeouts: u64,
    /// Cycles without a set-point bridged by extrapolation or hold (before the timeout).
    pub bridged_cycles: u64,
    /// Axis-steps where the servo's ideal response was clamped to the limits.
    pub servo_saturations: u64,
    /// Faults raised (violation, RSI timeout, position limit).
    pub faults: u64,
}

/// Everything observable about the robot after a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RobotState {
    /// Simulated time since power-on, seconds.
    pub time: f64,
    /// Actual joint positions, radians.
    pub position: [f64; 6],
    /// Actual joint velocities, rad/s.
    pub velocity: [f64; 6],
    /// Actual joint accelerations, rad/s².
    pub acceleration: [f64; 6],
    /// The commanded position the servo follows, radians.
    pub commanded: [f64; 6],
    /// The commanded velocity (finite difference of set-points), rad/s.
    pub commanded_velocity: [f64; 6],
    /// What the axes are doing.
    pub mode: MotionMode,
    /// Fault flags.
    pub faults: Faults,
    /// Stopped on request (RSI `<Stop>`), not a fault.
    pub halted: bool,
    /// No set-point for `setpoint_timeout_cycles` cycles; cleared by the next accepted one.
    pub setpoint_timeout: bool,
    /// Counters.
    pub counters: RobotCounters,
    /// The gripper.
    pub vacuum: VacuumState,
}

/// Faults cannot be acknowledged while the robot still moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StillMoving;

impl fmt::Display for StillMoving {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("the robot is still braking; acknowledge faults once it is at rest")
    }
}

impl std::error::Error for StillMoving {}

/// The simulated KR 150. Call [`step`](Self::step) once per cycle with the new set-point
/// (or `None` if none arrived).
#[derive(Debug, Clone)]
pub struct SimRobot {
    dt: f64,
    omega: f64,
    lower: [f64; 6],
    upper: [f64; 6],
    dynamics: [AxisDynamics; 6],
    tolerance: f64,
    continuity: f64,
    timeout_cycles: u32,
    missing_policy: MissingSetpoint,
    missing: u32,
    /// Whether each axis's last servo step was clamped by the safety net.
    saturated: [bool; 6],
    vacuum: Vacuum,
    state: RobotState,
}

impl SimRobot {
    /// A robot at rest at `config.initial_position` (validated here).
    pub fn new(config: &RobotConfig) -> Result<Self, ConfigError> {
        config.validate("robot config")?;
        let l = &config.limits;
        let dynamics = std::array::from_fn(|i| AxisDynamics {
            velocity: l.velocity[i],
            acceleration: l.acceleration[i],
            jerk: l.jerk[i],
        });
        let vacuum = Vacuum::new(&config.vacuum, config.step);
        let state = RobotState {
            position: config.initial_position,
            commanded: config.initial_position,
            vacuum: vacuum.state(),
            ..RobotState::default()
        };
        Ok(Self {
            dt: config.step,
            omega: config.servo_bandwidth,
            lower: l.lower,
            upper: l.upper,
            dynamics,
            tolerance: config.limit_tolerance,
            continuity: config.continuity_tolerance,
            timeout_cycles: config.setpoint_timeout_cycles,
            missing_policy: config.missing_setpoint,
            missing: 0,
            saturated: [false; 6],
            vacuum,
            state,
        })
    }

    /// The state after the last step.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// The step, seconds.
    pub fn step_time(&self) -> f64 {
        self.dt
    }

    /// Switches the vacuum.
    pub fn command_vacuum(&mut self, on: bool) {
        self.vacuum.command(on);
        self.state.vacuum = self.vacuum.state();
    }

    /// The scene's hook: whether the suction cup seals on something.
    pub fn set_sealed(&mut self, sealed: bool) {
        self.vacuum.set_sealed(sealed);
        self.state.vacuum = self.vacuum.state();
    }

    /// Raises the RSI-timeout fault: the robot brakes and ignores set-points until
    /// acknowledged.
    pub fn fault_rsi_timeout(&mut self) {
        if !self.state.faults.rsi_timeout {
            self.state.faults.rsi_timeout = true;
            self.raise();
        }
    }

    /// Stops on request (RSI `<Stop>`): brake, hold, ignore set-points until
    /// [`release`](Self::release).
    pub fn halt(&mut self) {
        self.state.halted = true;
        self.enter_braking();
    }

    /// Lifts a [`halt`](Self::halt); the next set-point must start at the actual position.
    pub fn release(&mut self) {
        self.state.halted = false;
    }

    /// Clears all faults once the robot is at rest; the next set-point must start at the
    /// actual position.
    pub fn acknowledge_faults(&mut self) -> Result<(), StillMoving> {
        if self.state.mode != MotionMode::Holding {
            return Err(StillMoving);
        }
        self.state.faults = Faults::default();
        Ok(())
    }

    fn raise(&mut self) {
        self.state.counters.faults += 1;
        self.enter_braking();
    }

    fn enter_braking(&mut self) {
        if self.state.mode != MotionMode::Holding {
            self.state.mode = MotionMode::Braking;
        }
    }

    /// Advances one step. `setpoint` is the new commanded joint position (radians) or `None`
    /// if none arrived this cycle.
    pub fn step(&mut self, setpoint: Option<&[f64; 6]>) -> &RobotState {
        let dt = self.dt;
        self.state.counters.cycles += 1;
        self.state.time += dt;
        // A stop runs to rest: after a fault, a halt or a set-point time-out the robot takes
        // no set-point until it stands still (a set-point stream resuming mid-brake would
        // have to match a motion its sender never saw).
        let blocked =
            self.state.faults.any() || self.state.halted || self.state.mode == MotionMode::Braking;
        // The reference the servo follows this step: from `r0` at velocity `u`.
        let mut r0 = self.state.commanded;
        let mut u = [0.0; 6];
        match setpoint {
            Some(_) if blocked => {
                self.missing = 0;
                self.state.counters.ignored_setpoints += 1;
            }
            Some(q) => {
                self.missing = 0;
                if let Some(start) = self.accept(q) {
                    r0 = start;
                    u = self.state.commanded_velocity;
                }
            }
            None => {
                self.missing = self.missing.saturating_add(1);
                let timed_out = self.missing >= self.timeout_cycles;
                if self.state.mode == MotionMode::Tracking && !blocked {
                    if timed_out {
                        self.enter_timeout();
                    } else {
                        self.state.counters.bridged_cycles += 1;
                        match self.missing_policy {
                            MissingSetpoint::Extrapolate => {
                                let mut next = self.state.commanded;
                                for (q, v) in next.iter_mut().zip(self.state.commanded_velocity) {
                                    *q += v * dt;
                                }
                                if (0..6)
                                    .all(|i| next[i] >= self.lower[i] && next[i] <= self.upper[i])
                                {
                                    u = self.state.commanded_velocity;
                                    self.state.commanded = next;
                                } else {
                                    // Extrapolating would leave the limits: treat as loss now.
                                    self.enter_timeout();
                                }
                            }
                            MissingSetpoint::Hold => self.state.commanded_velocity = [0.0; 6],
                        }
                    }
                } else if timed_out && !self.state.setpoint_timeout && !blocked {
                    self.state.setpoint_timeout = true;
                    self.state.counters.setpoint_timeouts += 1;
                }
            }
        }
        self.move_axes(r0, u);
        self.vacuum.step();
        self.state.vacuum = self.vacuum.state();
        &self.state
    }

    fn enter_timeout(&mut self) {
        if !self.state.setpoint_timeout {
            self.state.setpoint_timeout = true;
            self.state.counters.setpoint_timeouts += 1;
        }
        self.state.mode = MotionMode::Braking;
        self.state.commanded_velocity = [0.0; 6];
    }

    /// Checks `q` against the limits; on success makes it the commanded position and returns
    /// where the reference ramp starts. On violation counts, faults and returns `None`.
    fn accept(&mut self, q: &[f64; 6]) -> Option<[f64; 6]> {
        let dt = self.dt;
        let resume = self.state.mode != MotionMode::Tracking;
        let (ref_q, ref_v) = if resume {
            (self.state.position, self.state.velocity)
        } else {
            (self.state.commanded, self.state.commanded_velocity)
        };
        let slack = 1.0 + self.tolerance;
        let mut v_cmd = [0.0; 6];
        let mut violated = false;
        for i in 0..6 {
            let counts = &mut self.state.counters.violations.0;
            let mut flag = |kind: ViolationKind| {
                counts[kind.index()][i] += 1;
                violated = true;
            };
            if !(q[i].is_finite() && q[i] >= self.lower[i] && q[i] <= self.upper[i]) {
                flag(ViolationKind::Position);
                continue;
            }
            if resume && (q[i] - self.state.position[i]).abs() > self.continuity {
                flag(ViolationKind::Discontinuity);
                continue;
            }
            v_cmd[i] = (q[i] - ref_q[i]) / dt;
            if v_cmd[i].abs() > self.dynamics[i].velocity * slack {
                flag(ViolationKind::Velocity);
            }
            if ((v_cmd[i] - ref_v[i]) / dt).abs() > self.dynamics[i].acceleration * slack {
                flag(ViolationKind::Acceleration);
            }
        }
        if violated {
            self.state.faults.violation = true;
            self.raise();
            return None;
        }
        self.state.counters.setpoints += 1;
        self.state.setpoint_timeout = false;
        self.state.mode = MotionMode::Tracking;
        self.state.commanded = *q;
        self.state.commanded_velocity = v_cmd;
        Some(ref_q)
    }

    fn axis(&self, i: usize) -> AxisState {
        AxisState {
            q: self.state.position[i],
            v: self.state.velocity[i],
            a: self.state.acceleration[i],
        }
    }

    fn move_axes(&mut self, r0: [f64; 6], u: [f64; 6]) {
        let dt = self.dt;
        match self.state.mode {
            MotionMode::Holding => {
                self.state.velocity = [0.0; 6];
                self.state.acceleration = [0.0; 6];
                return;
            }
            MotionMode::Tracking => {
                for i in 0..6 {
                    let step = servo::track(
                        self.axis(i),
                        r0[i],
                        u[i],
                        self.omega,
                        dt,
                        &self.dynamics[i],
                        self.saturated[i],
                    );
                    self.saturated[i] = step.saturated;
                    if step.saturated {
                        self.state.counters.servo_saturations += 1;
                    }
                    self.set_axis(i, step.state);
                }
            }
            MotionMode::Braking => {
                let mut all_rest = true;
                for i in 0..6 {
                    let next = servo::brake(self.axis(i), &self.dynamics[i], dt);
                    all_rest &= servo::at_rest(&next);
                    self.set_axis(i, next);
                }
                if all_rest {
                    self.state.mode = MotionMode::Holding;
                    // Holding means commanding where we are.
                    self.state.commanded = self.state.position;
                    self.state.commanded_velocity = [0.0; 6];
                }
            }
        }
        let outside = (0..6).any(|i| {
            self.state.position[i] < self.lower[i] || self.state.position[i] > self.upper[i]
        });
        if outside && !self.state.faults.position_limit {
            self.state.faults.position_limit = true;
            self.raise();
        }
    }

    fn set_axis(&mut self, i: usize, s: AxisState) {
        self.state.position[i] = s.q;
        self.state.velocity[i] = s.v;
        self.state.acceleration[i] = s.a;
    }
}
