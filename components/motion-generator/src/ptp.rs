//! Jerk-limited, time-synchronised, time-optimal point-to-point generator for six axes.
//!
//! [`PtpGenerator`] wraps rsruckig's state-to-state solver: from any current state
//! (position, velocity, acceleration) to a target position with an optional target velocity
//! (for blending), respecting per-axis velocity, acceleration and jerk limits and the joint
//! position range. All storage (solver, input, two trajectories) is allocated in
//! [`PtpGenerator::new`]; [`PtpGenerator::plan`], [`PtpGenerator::plan_stop`] and the
//! per-cycle [`PtpGenerator::update`] do not allocate on success.
//!
//! Every accepted trajectory is verified analytically ([`crate::check`]) before it replaces
//! the running one, so a solver defect cannot reach the robot as a limit violation. The
//! joint position range is enforced by that check rather than by rsruckig's own
//! position-limit option (which, on the random test set, let some trajectories leave the
//! range and formats an error message, i.e. allocates, on every refusal).

use core::fmt;

use rsruckig::prelude::{
    ControlInterface, DataArrayOrVec, InputParameter, Ruckig, RuckigError, RuckigResult,
    Synchronization as RuckigSync, ThrowErrorHandler, Trajectory,
};

use crate::check::{LimitViolation, Tolerance, check_trajectory};
use crate::limits::{AXES, JointLimits, Joints, LimitsError};
use crate::state::{JointState, StateViolation};

/// Axes moving less than this (rad) keep their own limits on a straight line: they stay put.
const LINE_EPSILON: f64 = 1e-9;

/// How the axes of one trajectory are coordinated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Synchronization {
    /// All axes start and finish together; the duration is the time-optimal one of the
    /// slowest axis.
    Time,
    /// Like `Time`, and additionally all axes follow the same normalised profile when the
    /// start state, target and velocities are collinear (a straight line in joint space);
    /// otherwise the same as `Time`.
    Phase,
    /// Every axis runs its own time-optimal profile (used for the fastest stop).
    Independent,
}

impl Synchronization {
    fn to_ruckig(self) -> RuckigSync {
        match self {
            Synchronization::Time => RuckigSync::Time,
            Synchronization::Phase => RuckigSync::Phase,
            Synchronization::Independent => RuckigSync::None,
        }
    }
}

/// Target of a point-to-point motion: a joint position and the velocity to pass it with
/// (zero to stop there). The target acceleration is always zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Target joint positions (rad).
    pub position: Joints,
    /// Joint velocities when the target is reached (rad/s).
    pub velocity: Joints,
}

impl Target {
    /// A target to stop at.
    pub fn at_rest(position: Joints) -> Target {
        Target {
            position,
            velocity: [0.0; AXES],
        }
    }
}

/// Result of a successful plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanInfo {
    /// Duration of the new trajectory (s).
    pub duration: f64,
    /// True when the start state was outside the requested limits (for example a new path
    /// with a lower speed scale arrived mid-motion), so the trajectory was planned with the
    /// requested velocity limit but the hardware acceleration and jerk limits, which lets
    /// it shed the excess motion as quickly as the previous motion could have.
    pub recovery: bool,
}

/// What rsruckig reported when it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverFailure {
    /// rsruckig rejected its input (should not happen: inputs are validated first).
    Validation,
    /// rsruckig's calculation failed.
    Calculation,
    /// rsruckig returned this non-working result code (e.g. -102: position limits).
    Result(i32),
}

/// Why a trajectory could not be planned. Copyable and allocation-free to construct.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanError {
    /// The requested limits are invalid.
    InvalidLimits(LimitsError),
    /// The requested limits exceed the hardware limits the generator was built with.
    LimitsExceedHardware,
    /// The start state is non-finite or outside the hardware limits.
    StartState(StateViolation),
    /// The target is non-finite, outside the position range, or too fast to stop inside it.
    Target(StateViolation),
    /// The solver failed.
    Solver(SolverFailure),
    /// The time-synchronised trajectory would leave the joint position range. This happens
    /// for some targets with a pass-through velocity (an axis that has to wait for the others
    /// must overshoot); a lower pass-through velocity or a rest target resolves it.
    LeavesPositionRange(LimitViolation),
    /// The solver's trajectory exceeds a velocity, acceleration or jerk limit (a solver
    /// defect caught by the analytic check).
    Violation(LimitViolation),
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::InvalidLimits(e) => write!(f, "invalid limits: {e}"),
            PlanError::LimitsExceedHardware => {
                write!(f, "requested limits exceed the hardware limits")
            }
            PlanError::StartState(e) => write!(f, "start state rejected: {e}"),
            PlanError::Target(e) => write!(f, "target rejected: {e}"),
            PlanError::Solver(SolverFailure::Validation) => {
                write!(f, "trajectory solver rejected its input")
            }
            PlanError::Solver(SolverFailure::Calculation) => {
                write!(f, "trajectory solver calculation failed")
            }
            PlanError::Solver(SolverFailure::Result(code)) => {
                write!(f, "trajectory solver returned result code {code}")
            }
            PlanError::LeavesPositionRange(v) => write!(f, "target not reachable: {v}"),
            PlanError::Violation(v) => write!(f, "solver trajectory rejected: {v}"),
        }
    }
}

impl std::error::Error for PlanError {}

/// Kind of the trajectory currently loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Loaded {
    /// Nothing planned: the generator holds its state.
    Nothing,
    /// A position-interface trajectory toward a target.
    Target,
    /// A velocity-interface trajectory to a constant velocity (zero for a stop).
    Velocity,
}

/// Error returned by [`PtpGenerator::new`] for an invalid cycle time or invalid limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeneratorError {
    /// The cycle time is not finite and positive.
    CycleTime(f64),
    /// The hardware limits are invalid.
    Limits(LimitsError),
}

impl fmt::Display for GeneratorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GeneratorError::CycleTime(t) => {
                write!(f, "cycle_time {t} s must be finite and > 0")
            }
            GeneratorError::Limits(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for GeneratorError {}

/// Point-to-point trajectory generator for six axes (see the module documentation).
#[derive(Debug, Clone)]
pub struct PtpGenerator {
    ruckig: Ruckig<AXES, ThrowErrorHandler>,
    input: InputParameter<AXES>,
    active: Trajectory<AXES>,
    scratch: Trajectory<AXES>,
    hardware: JointLimits,
    cycle_time: f64,
    time: f64,
    duration: f64,
    loaded: Loaded,
    /// The active trajectory ends at rest: a velocity-interface stop or a move to a target
    /// at rest (its end state is set exactly at rest).
    stops: bool,
    state: JointState,
}

/// Converts a joint array to rsruckig's stack container (no allocation).
fn daov(values: &Joints) -> DataArrayOrVec<f64, AXES> {
    DataArrayOrVec::Stack(*values)
}

impl PtpGenerator {
    /// Creates a generator for the given hardware limits and control cycle (s), holding
    /// `initial` (which should be at rest; see [`plan`](Self::plan) otherwise).
    pub fn new(
        hardware: JointLimits,
        cycle_time: f64,
        initial: JointState,
    ) -> Result<PtpGenerator, GeneratorError> {
        hardware.validate().map_err(GeneratorError::Limits)?;
        if !(cycle_time.is_finite() && cycle_time > 0.0) {
            return Err(GeneratorError::CycleTime(cycle_time));
        }
        Ok(PtpGenerator {
            ruckig: Ruckig::new(None, cycle_time),
            input: InputParameter::new(None),
            active: Trajectory::new(None),
            scratch: Trajectory::new(None),
            hardware,
            cycle_time,
            time: 0.0,
            duration: 0.0,
            loaded: Loaded::Nothing,
            stops: false,
            state: initial,
        })
    }

    /// The hardware limits every trajectory is checked against.
    pub fn hardware_limits(&self) -> &JointLimits {
        &self.hardware
    }

    /// The control cycle (s) used by [`update`](Self::update).
    pub fn cycle_time(&self) -> f64 {
        self.cycle_time
    }

    /// Plans a trajectory from `from` to `target` within `limits` (which must lie within the
    /// hardware limits) and makes it the active one, starting at time 0. On error the
    /// previously active trajectory stays active and unchanged.
    ///
    /// `from` must be inside the hardware limits ([`JointState::check_within`]); if it is
    /// outside `limits` the plan is a recovery plan (see [`PlanInfo::recovery`]). The target
    /// must be inside `limits` exactly: position in range, |velocity| ≤ max velocity, and a
    /// stop from the target velocity must fit inside the position range.
    ///
    /// Targets at rest are always reachable from such a start state (10,000 random cases in
    /// the tests). With a pass-through velocity the time-synchronised trajectory can be
    /// forced outside the joint range (an axis that has to wait for the slowest one
    /// overshoots); such plans are refused with [`PlanError::LeavesPositionRange`].
    pub fn plan(
        &mut self,
        from: &JointState,
        target: &Target,
        limits: &JointLimits,
        sync: Synchronization,
    ) -> Result<PlanInfo, PlanError> {
        self.check_request(from, limits)?;
        let target_state = JointState {
            position: target.position,
            velocity: target.velocity,
            acceleration: [0.0; AXES],
        };
        target_state
            .check_within_tolerance(limits, 0.0)
            .map_err(PlanError::Target)?;
        self.input.control_interface = ControlInterface::Position;
        self.input.target_position = daov(&target.position);
        self.input.target_velocity = daov(&target.velocity);
        self.solve(from, limits, sync, Loaded::Target)
    }

    /// Plans a jerk-limited stop from `from` to rest (velocity interface) within `limits`
    /// and makes it the active trajectory. `Synchronization::Independent` gives every axis
    /// its own fastest stop; `Time`/`Phase` stop all axes together (staying close to the
    /// current direction of motion). On error the active trajectory is unchanged.
    pub fn plan_stop(
        &mut self,
        from: &JointState,
        limits: &JointLimits,
        sync: Synchronization,
    ) -> Result<PlanInfo, PlanError> {
        self.plan_velocity(from, &[0.0; AXES], limits, sync)
    }

    /// Plans a jerk-limited change from `from` to the constant joint `velocity` (zero
    /// acceleration) with the velocity interface, ignoring the target position; used to stop
    /// and to shed excess speed. `|velocity|` must not exceed the velocity limits. The
    /// trajectory must stay inside the position range (checked analytically). On error the
    /// active trajectory is unchanged.
    pub fn plan_velocity(
        &mut self,
        from: &JointState,
        velocity: &Joints,
        limits: &JointLimits,
        sync: Synchronization,
    ) -> Result<PlanInfo, PlanError> {
        self.check_request(from, limits)?;
        for (axis, (v, l)) in velocity.iter().zip(limits.axes.iter()).enumerate() {
            if v.is_nan() || v.abs() > l.max_velocity {
                return Err(PlanError::Target(StateViolation {
                    axis,
                    quantity: crate::state::Quantity::Velocity,
                    value: *v,
                    limit: l.max_velocity,
                }));
            }
        }
        self.input.control_interface = ControlInterface::Velocity;
        self.input.target_position = daov(&from.position);
        self.input.target_velocity = daov(velocity);
        self.solve(from, limits, sync, Loaded::Velocity)
    }

    fn check_request(&self, from: &JointState, limits: &JointLimits) -> Result<(), PlanError> {
        limits.validate().map_err(PlanError::InvalidLimits)?;
        if !limits.is_within(&self.hardware) {
            return Err(PlanError::LimitsExceedHardware);
        }
        from.check_within(&self.hardware)
            .map_err(PlanError::StartState)
    }

    fn solve(
        &mut self,
        from: &JointState,
        limits: &JointLimits,
        sync: Synchronization,
        kind: Loaded,
    ) -> Result<PlanInfo, PlanError> {
        let recovery = from.check_within(limits).is_err();
        let dynamics = if recovery { &self.hardware } else { limits };
        let input = &mut self.input;
        input.synchronization = sync.to_ruckig();
        input.current_position = daov(&from.position);
        input.current_velocity = daov(&from.velocity);
        input.current_acceleration = daov(&from.acceleration);
        input.target_acceleration = daov(&[0.0; AXES]);
        for axis in 0..AXES {
            input.max_velocity[axis] = limits.axes[axis].max_velocity;
            input.max_acceleration[axis] = dynamics.axes[axis].max_acceleration;
            input.max_jerk[axis] = dynamics.axes[axis].max_jerk;
        }
        // Phase-synchronised from rest to rest, every axis gets the straight line's limits
        // projected onto it: all axes then run one normalised profile, and the motion stays
        // on the line — time-optimal for it, the slowest axis in each derivative at its
        // limit. (rsruckig's own phase synchronisation copies the limiting axis's timing to
        // the others and, where that breaks another axis's limit, falls back to time
        // synchronisation without saying so: measured, 5 % of random rest-to-rest moves
        // left their line by up to 0.25 rad — the planner checks those lines.)
        let at_rest = |v: &[f64]| v.iter().all(|x| *x == 0.0);
        if sync == Synchronization::Phase
            && kind == Loaded::Target
            && at_rest(&from.velocity)
            && at_rest(&from.acceleration)
            && (0..AXES).all(|i| input.target_velocity[i] == 0.0)
        {
            let d: Joints =
                core::array::from_fn(|i| (input.target_position[i] - from.position[i]).abs());
            let along = |limit: &dyn Fn(usize) -> f64| {
                (0..AXES)
                    .filter(|&i| d[i] > LINE_EPSILON)
                    .map(|i| limit(i) / d[i])
                    .fold(f64::INFINITY, f64::min)
            };
            let v = along(&|i| input.max_velocity[i]);
            let a = along(&|i| input.max_acceleration[i]);
            let j = along(&|i| input.max_jerk[i]);
            if v.is_finite() && a.is_finite() && j.is_finite() {
                for axis in (0..AXES).filter(|&i| d[i] > LINE_EPSILON) {
                    input.max_velocity[axis] = v * d[axis];
                    input.max_acceleration[axis] = a * d[axis];
                    input.max_jerk[axis] = j * d[axis];
                }
            }
        }
        // The position range is enforced by the exact analytic check below, not by rsruckig's
        // position-limit option: on the random test set that option repaired no additional
        // case, let some trajectories leave the range silently, and formats (allocates) an
        // error message on every failure.
        input.min_position = None;
        input.max_position = None;

        match self.ruckig.calculate(&self.input, &mut self.scratch) {
            Ok(RuckigResult::Working) => {}
            Ok(other) => return Err(PlanError::Solver(SolverFailure::Result(other as i32))),
            Err(RuckigError::ValidationError(_)) => {
                return Err(PlanError::Solver(SolverFailure::Validation));
            }
            Err(RuckigError::CalculatorError(_)) => {
                return Err(PlanError::Solver(SolverFailure::Calculation));
            }
        }
        let check_limits = if recovery { &self.hardware } else { limits };
        check_trajectory(&self.scratch, check_limits, &Tolerance::DEFAULT).map_err(|v| {
            if v.quantity == "position" {
                PlanError::LeavesPositionRange(v)
            } else {
                PlanError::Violation(v)
            }
        })?;

        core::mem::swap(&mut self.active, &mut self.scratch);
        self.duration = self.active.get_duration();
        self.time = 0.0;
        self.loaded = kind;
        // A stop, or a move to a target at rest, ends exactly at rest (the next straight
        // line starts from rest).
        self.stops = self.input.target_velocity.iter().all(|v| *v == 0.0);
        self.state = *from;
        Ok(PlanInfo {
            duration: self.duration,
            recovery,
        })
    }

    /// Advances the active trajectory by one control cycle; see [`advance`](Self::advance).
    pub fn update(&mut self) -> Option<f64> {
        self.advance(self.cycle_time)
    }

    /// Advances the active trajectory by `dt` seconds and samples it into
    /// [`state`](Self::state). Returns `None` while the trajectory is still running and
    /// `Some(overshoot)` once its end has been reached, where `overshoot` is the part of `dt`
    /// beyond the end (the state is then the exact end state). With nothing planned the
    /// state is held and `Some(dt)` is returned.
    pub fn advance(&mut self, dt: f64) -> Option<f64> {
        if self.loaded == Loaded::Nothing {
            return Some(dt);
        }
        self.time += dt;
        if self.time >= self.duration {
            let overshoot = self.time - self.duration;
            self.time = self.duration;
            let mut s = self.state;
            self.sample_at(self.duration, &mut s);
            if self.stops {
                // It ends at rest by construction; remove rounding residue.
                s.velocity = [0.0; AXES];
                s.acceleration = [0.0; AXES];
            }
            self.state = s;
            return Some(overshoot);
        }
        let mut s = self.state;
        self.sample_at(self.time, &mut s);
        self.state = s;
        None
    }

    /// Samples the active trajectory at time `t` (s since its start), without changing the
    /// generator. Times beyond the end give the end state. With nothing planned it gives the
    /// held state.
    pub fn sample_at(&self, t: f64, out: &mut JointState) {
        if self.loaded == Loaded::Nothing {
            *out = self.state;
            return;
        }
        let t = t.clamp(0.0, self.duration);
        let mut p = DataArrayOrVec::Stack([0.0; AXES]);
        let mut v = DataArrayOrVec::Stack([0.0; AXES]);
        let mut a = DataArrayOrVec::Stack([0.0; AXES]);
        self.active.at_time(
            t,
            &mut Some(&mut p),
            &mut Some(&mut v),
            &mut Some(&mut a),
            &mut None,
            &mut None,
        );
        out.position.copy_from_slice(&p);
        out.velocity.copy_from_slice(&v);
        out.acceleration.copy_from_slice(&a);
    }

    /// The state at the current time of the active trajectory (or the held state).
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// Time (s) since the start of the active trajectory.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Duration (s) of the active trajectory (0 when nothing is planned).
    pub fn duration(&self) -> f64 {
        if self.loaded == Loaded::Nothing {
            0.0
        } else {
            self.duration
        }
    }

    /// True while a planned trajectory has not reached its end.
    pub fn is_running(&self) -> bool {
        self.loaded != Loaded::Nothing && self.time < self.duration
    }

    /// The active rsruckig trajectory (phase data), for analytic inspection.
    pub fn trajectory(&self) -> &Trajectory<AXES> {
        &self.active
    }

    /// Drops the active trajectory and holds `state` from now on (its velocity and
    /// acceleration should be zero: a held state is reported as is, not integrated). Only
    /// finiteness is checked.
    pub fn hold(&mut self, state: JointState) -> Result<(), PlanError> {
        state.check_finite().map_err(PlanError::StartState)?;
        self.state = state;
        self.loaded = Loaded::Nothing;
        self.time = 0.0;
        self.duration = 0.0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_to_rest_reaches_target_and_respects_limits() {
        let limits = JointLimits::kr150();
        let start = JointState::at_rest([0.0, -1.5, 1.0, 0.0, 0.5, 0.0]);
        let mut g = PtpGenerator::new(limits, 0.012, start).unwrap();
        let target = Target::at_rest([1.0, -1.0, 0.0, 2.0, -0.5, 3.0]);
        let info = g
            .plan(&start, &target, &limits, Synchronization::Time)
            .unwrap();
        assert!(!info.recovery);
        assert!(info.duration > 1.0 && info.duration < 10.0);
        let mut cycles = 0;
        while g.update().is_none() {
            cycles += 1;
            assert!(cycles < 10_000);
        }
        for axis in 0..AXES {
            assert!((g.state().position[axis] - target.position[axis]).abs() < 1e-6);
            assert!(g.state().velocity[axis].abs() < 1e-6);
        }
        assert_eq!(cycles, (info.duration / 0.012).floor() as usize);
    }

    #[test]
    fn invalid_requests_are_rejected_without_touching_the_active_trajectory() {
        let limits = JointLimits::kr150();
        let start = JointState::at_rest([0.0, -1.5, 1.0, 0.0, 0.5, 0.0]);
        let mut g = PtpGenerator::new(limits, 0.012, start).unwrap();
        let mut bad = Target::at_rest([0.0, -1.5, 1.0, 0.0, 0.5, 0.0]);
        bad.position[1] = 0.5; // above a2's upper limit
        let e = g
            .plan(&start, &bad, &limits, Synchronization::Time)
            .unwrap_err();
        assert!(matches!(e, PlanError::Target(v) if v.axis == 1));
        assert!(!g.is_running());

        let mut nan = start;
        nan.velocity[3] = f64::NAN;
        let e = g
            .plan(
                &nan,
                &Target::at_rest(start.position),
                &limits,
                Synchronization::Time,
            )
            .unwrap_err();
        assert!(matches!(e, PlanError::StartState(v) if v.axis == 3));

        let e = g
            .plan(
                &start,
                &Target::at_rest(start.position),
                &limits.scaled(1.5),
                Synchronization::Time,
            )
            .unwrap_err();
        assert_eq!(e, PlanError::LimitsExceedHardware);
        assert!(PtpGenerator::new(limits, 0.0, start).is_err());
    }
}
