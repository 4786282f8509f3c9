//! The motion the robot really runs, checked before the plan leaves the planner.
//!
//! A planned path is a polyline in joint space, and the planner checks that polyline. The
//! motion generator, asked to stop at every waypoint, runs exactly on it (phase-synchronised
//! straight segments) — but stopping at every corner of a free-space path costs most of a
//! pick's time. Asked to blend, it passes the intermediate waypoints with velocity
//! ([`kiste_motion_generator::blend`]) and cuts the corners, so the robot leaves the polyline
//! between the waypoints.
//!
//! [`ExecutionModel`] removes the guesswork: it runs the motion generator's own
//! [`PathFollower`] over the waypoints, cycle by cycle as the generator will, and checks the
//! motion between consecutive set-points. Only a run whose blended trajectory is free is
//! marked for blending; every other one is run stopping at each waypoint. The check is exact
//! for the generator it models: the same code, cycle time, limits and speed scale (the
//! planner's `execution` configuration must match the `motion-generator`'s; the plan carries
//! the speed scale to the sequencer, which runs the plan at it).
//!
//! A blended run must also be safe to *stop* anywhere. When the set-point stream ends (the
//! generator died, a link broke), the driver continues the last set-point for a few cycles
//! and then brakes on the straight joint-space line the robot was moving along
//! ([`BrakeConfig`]). On a phase-synchronised segment that line is the segment itself; on a
//! blended one, which curves, the line leaves the checked trajectory, by centimetres at the
//! tool when the robot is fast — measured in the cell: a generator killed while the lance went
//! down beside the container's wall braked it into the wall. So every few cycles the line to
//! where the robot would come to rest is checked too, besides the straight line from the
//! set-point to the waypoint the run was heading for (how the sequencer resends a lost path,
//! planned around whatever blocks it).
//!
//! ```
//! use kiste_planner::StateValidity;
//! use kiste_planner::execution::ExecutionModel;
//!
//! /// Free only within `.1` rad of the polyline start → corner → goal.
//! struct Tube([[f64; 6]; 3], f64);
//! impl StateValidity for Tube {
//!     fn is_free(&self, q: &[f64; 6]) -> bool {
//!         self.0.windows(2).any(|w| {
//!             let d: Vec<f64> = (0..6).map(|i| w[1][i] - w[0][i]).collect();
//!             let len2: f64 = d.iter().map(|x| x * x).sum();
//!             let t = ((0..6).map(|i| (q[i] - w[0][i]) * d[i]).sum::<f64>() / len2).clamp(0.0, 1.0);
//!             (0..6).map(|i| (q[i] - w[0][i] - t * d[i]).powi(2)).sum::<f64>().sqrt() < self.1
//!         })
//!     }
//! }
//! let model = ExecutionModel::default();
//! let start = [0.0, -1.5, 0.0, 0.0, 0.0, 0.0];
//! let corner = [1.0, -1.3, 0.0, 0.0, 0.0, 0.0];
//! let goal = [1.2, -0.3, 0.0, 0.0, 0.0, 0.0];
//! // Blended through the corner, the trajectory strays about 30 mrad from the polyline; a
//! // stream lost on the way brakes on the tangent, further off it.
//! let path = [start, corner, goal];
//! assert!(!model.blend_free(&Tube(path, 0.01), &start, &[corner, goal], 0.005).unwrap());
//! assert!(!model.blend_free(&Tube(path, 0.05), &start, &[corner, goal], 0.005).unwrap());
//! assert!(model.blend_free(&Tube(path, 0.1), &start, &[corner, goal], 0.005).unwrap());
//! ```

use kiste_motion_generator::component::LimitsSource;
use kiste_motion_generator::config::GeneratorConfig;
use kiste_motion_generator::follower::{MotionState, Path, PathFollower, PathMode};
use kiste_motion_generator::limits::JointLimits;
use kiste_motion_generator::state::JointState;
use kiste_robot_model::Joints;
use serde::{Deserialize, Serialize};

use crate::space::StateValidity;

/// Longest blended run simulated (s); a run that does not finish in it counts as not free.
const MAX_RUN_S: f64 = 120.0;

/// Every this many cycles of a blended run, the braking line from the set-point and the
/// straight line from the set-point to the waypoint it heads for (how a lost path is resent)
/// are checked too.
const RESUME_CHECK_EVERY: usize = 4;

/// The braking distance checked is this much longer than the model's (the model steps the
/// driver's ramp on the generator's cycle, the driver on the robot's frames).
const BRAKE_MARGIN: f64 = 1.02;

/// How the robot stops when the set-point stream ends: the driver's braking ramp (the RSI
/// driver's `brake_deceleration` and `brake_jerk`, and how long it extrapolates the last
/// set-point first). The defaults are the RSI driver's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BrakeConfig {
    /// How long the last set-point is continued before the ramp starts (s): the RSI driver
    /// extrapolates it two cycles.
    pub delay: f64,
    /// The ramp's deceleration as a share of the limits' accelerations (the RSI driver's
    /// default `brake_deceleration` is the KR 150's acceleration limits: 1).
    pub deceleration_share: f64,
    /// The ramp's jerk as a share of the limits' jerks (the RSI driver's default
    /// `brake_jerk` is the KR 150's: 1).
    pub jerk_share: f64,
}

impl Default for BrakeConfig {
    fn default() -> Self {
        BrakeConfig {
            delay: 0.024,
            deceleration_share: 1.0,
            jerk_share: 1.0,
        }
    }
}

/// The motion generator the plans are checked against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExecutionConfig {
    /// The generator's cycle (s): its `cycle_time`.
    pub cycle_time: f64,
    /// The generator's joint limits: its `limits`.
    pub limits: LimitsSource,
    /// The share of the limits the plan's motions run at (0 < s ≤ 1); the plan carries it to
    /// the sequencer.
    pub speed_scale: f64,
    /// How the driver stops the robot when the set-point stream ends.
    pub brake: BrakeConfig,
}

impl Default for ExecutionConfig {
    fn default() -> Self {
        ExecutionConfig {
            cycle_time: 0.012,
            limits: LimitsSource::Kr150,
            speed_scale: 1.0,
            brake: BrakeConfig::default(),
        }
    }
}

impl ExecutionConfig {
    /// Loads the limits and checks the values; the error is `(field, reason)`.
    pub fn model(&self) -> Result<ExecutionModel, (String, String)> {
        let limits = self
            .limits
            .load()
            .map_err(|e| ("execution.limits".to_owned(), e))?;
        ExecutionModel::new(self.cycle_time, limits, self.speed_scale)?.with_brake(self.brake)
    }
}

/// The motion generator's path follower as a checker of blended runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutionModel {
    cycle_time: f64,
    limits: JointLimits,
    speed_scale: f64,
    brake: BrakeConfig,
}

impl Default for ExecutionModel {
    /// The KR 150 at 12 ms and full speed.
    fn default() -> Self {
        ExecutionModel {
            cycle_time: 0.012,
            limits: JointLimits::kr150(),
            speed_scale: 1.0,
            brake: BrakeConfig::default(),
        }
    }
}

impl ExecutionModel {
    /// A model of the generator with this cycle (s), these limits and speed scale; the error
    /// is `(field, reason)`.
    pub fn new(
        cycle_time: f64,
        limits: JointLimits,
        speed_scale: f64,
    ) -> Result<Self, (String, String)> {
        if !(speed_scale > 0.0 && speed_scale <= 1.0) {
            return Err((
                "execution.speed_scale".into(),
                format!("must be in (0, 1], is {speed_scale}"),
            ));
        }
        GeneratorConfig {
            cycle_time,
            max_waypoints: 1,
            limits,
        }
        .validate()
        .map_err(|e| ("execution.cycle_time".to_owned(), e.to_string()))?;
        Ok(ExecutionModel {
            cycle_time,
            limits,
            speed_scale,
            brake: BrakeConfig::default(),
        })
    }

    /// The same model with the driver braking as `brake` says; the error is `(field,
    /// reason)`.
    pub fn with_brake(mut self, brake: BrakeConfig) -> Result<Self, (String, String)> {
        let checks = [
            ("delay", brake.delay, 0.0, 1.0),
            ("deceleration_share", brake.deceleration_share, 0.01, 2.0),
            ("jerk_share", brake.jerk_share, 0.01, 2.0),
        ];
        for (field, value, min, max) in checks {
            if !(min..=max).contains(&value) {
                return Err((
                    format!("execution.brake.{field}"),
                    format!("must be in [{min}, {max}], is {value}"),
                ));
            }
        }
        self.brake = brake;
        Ok(self)
    }

    /// Where the robot comes to rest when the set-point stream ends at set-point `(position,
    /// velocity, acceleration)`: continued for the brake's delay, then braked on the straight
    /// joint-space line along its velocity, jerk-limited, at the tightest axis' share of the
    /// limits (the RSI driver's ramp), lengthened by [`BRAKE_MARGIN`] and kept inside the
    /// joint range.
    ///
    /// ```
    /// use kiste_planner::execution::ExecutionModel;
    ///
    /// let m = ExecutionModel::default();
    /// let q = [0.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// // A1 at 1 rad/s brakes at 3 rad/s²: about 1²/(2·3) ≈ 0.17 rad, plus the delay and the
    /// // jerk-limited ends of the ramp.
    /// let stop = m.braking_stop(&q, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0; 6]);
    /// assert!(stop[0] > 0.2 && stop[0] < 0.35, "{stop:?}");
    /// assert_eq!(&stop[1..], &q[1..]);
    /// // At rest it stays.
    /// assert_eq!(m.braking_stop(&q, &[0.0; 6], &[0.0; 6]), q);
    /// ```
    pub fn braking_stop(
        &self,
        position: &Joints,
        velocity: &Joints,
        acceleration: &Joints,
    ) -> Joints {
        // The driver tracks its own targets: its velocity is their last difference, the
        // extrapolation's half a cycle before the ramp starts.
        let t = self.brake.delay;
        let dt = self.cycle_time;
        let mut start = *position;
        let mut v = *velocity;
        for i in 0..6 {
            start[i] += velocity[i] * t + 0.5 * acceleration[i] * t * t;
            v[i] += acceleration[i] * (t - 0.5 * dt).max(0.0);
        }
        let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if speed.is_nan() || speed <= 1e-9 {
            return self.clamped(start);
        }
        let d = v.map(|x| x / speed);
        let (mut dec, mut jerk) = (f64::INFINITY, f64::INFINITY);
        for (axis, di) in self.limits.axes.iter().zip(d) {
            if di.abs() > 1e-12 {
                dec = dec.min(self.brake.deceleration_share * axis.max_acceleration / di.abs());
                jerk = jerk.min(self.brake.jerk_share * axis.max_jerk / di.abs());
            }
        }
        let along: f64 = (0..6).map(|i| acceleration[i] * d[i]).sum();
        let (mut a, mut s, mut distance) = (along.clamp(-dec, dec), speed, 0.0);
        // The driver's ramp, cycle by cycle: toward the strongest deceleration that can still
        // be released to zero by the time the speed is zero, at most by the jerk per cycle.
        for _ in 0..100_000 {
            let wanted = (-(2.0 * jerk * s).sqrt()).max(-dec);
            a = wanted.clamp(a - jerk * dt, a + jerk * dt);
            s += a * dt;
            if s <= 0.5 * jerk * dt * dt {
                break;
            }
            distance += s * dt;
        }
        let mut stop = start;
        for i in 0..6 {
            stop[i] += d[i] * distance * BRAKE_MARGIN;
        }
        self.clamped(stop)
    }

    fn clamped(&self, mut q: Joints) -> Joints {
        for (v, axis) in q.iter_mut().zip(&self.limits.axes) {
            *v = v.clamp(axis.position_min, axis.position_max);
        }
        q
    }

    /// The generator's cycle, s.
    pub fn cycle_time(&self) -> f64 {
        self.cycle_time
    }

    /// The speed scale the runs are checked at.
    pub fn speed_scale(&self) -> f64 {
        self.speed_scale
    }

    /// Whether the generator, at rest at `start` and given `waypoints` to blend through,
    /// moves only through free space: every cycle's motion from the last set-point to the new
    /// one is checked with [`StateValidity::motion_free`] at `check_step`. A path lost
    /// mid-run (the generator restarted after the robot braked) is resent from where the
    /// robot stands, stopping at each remaining waypoint, so every few cycles the straight
    /// line from the set-point to the waypoint it heads for is checked too, and so are the
    /// lines between the waypoints. `Err` if the follower refuses the path (a waypoint
    /// outside the limits, say).
    pub fn blend_free<V: StateValidity + ?Sized>(
        &self,
        validity: &V,
        start: &Joints,
        waypoints: &[Joints],
        check_step: f64,
    ) -> Result<bool, String> {
        self.blend_free_braking(validity, validity, start, waypoints, check_step)
    }

    /// Whether the generator, at rest at `start` and stopping at each of `waypoints`, may
    /// lose its stream anywhere on the way: the robot runs on the straight lines between
    /// them, but the driver's ramp (after its delay) stops it later than the generator's own
    /// profile would, so a stream lost as the robot slows down for a waypoint brakes it past
    /// that waypoint, along the line. Every cycle, the stretch past the waypoint the robot
    /// heads for up to where it would come to rest, if it reaches past it, is checked with
    /// `validity` (a blended run's braking lines are checked the same way,
    /// [`ExecutionModel::blend_free`]); the lines between the waypoints are the caller's to
    /// check (a lost stream is a fault: its braking may use up a padding the lines keep, so
    /// `validity` may be the unpadded check).
    ///
    /// ```
    /// use kiste_planner::StateValidity;
    /// use kiste_planner::execution::ExecutionModel;
    ///
    /// /// Axis 1 may not go beyond the value.
    /// struct Ceiling(f64);
    /// impl StateValidity for Ceiling {
    ///     fn is_free(&self, q: &[f64; 6]) -> bool {
    ///         q[0] <= self.0
    ///     }
    /// }
    /// let model = ExecutionModel::default();
    /// let start = [0.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// let goal = [1.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// // The line ends 1 cm before the obstacle, but a stream lost on the way to the goal
    /// // brakes the robot beyond it, into the obstacle.
    /// assert!(!model.stops_free(&Ceiling(1.01), &start, &[goal], 0.005).unwrap());
    /// assert!(model.stops_free(&Ceiling(1.1), &start, &[goal], 0.005).unwrap());
    /// ```
    pub fn stops_free<V: StateValidity + ?Sized>(
        &self,
        validity: &V,
        start: &Joints,
        waypoints: &[Joints],
        check_step: f64,
    ) -> Result<bool, String> {
        if waypoints.is_empty() {
            return Ok(true);
        }
        let mut follower = self.follower(start, waypoints, PathMode::StopAtEach)?;
        let cycles = (MAX_RUN_S / self.cycle_time) as usize;
        for cycle in 1..=cycles {
            let sp = *follower.update();
            match sp.state {
                MotionState::Done => return Ok(true),
                MotionState::Moving => {}
                MotionState::Stopping | MotionState::Aborted | MotionState::Idle => {
                    return Ok(false);
                }
            }
            // On the straight line into the waypoint the robot brakes along that line: only
            // where it would come to rest past the waypoint is new.
            let heading = sp.progress.waypoint.min(waypoints.len() - 1);
            let stop = self.braking_stop(&sp.position, &sp.velocity, &sp.acceleration);
            let to = &waypoints[heading];
            let from = if heading == 0 {
                start
            } else {
                &waypoints[heading - 1]
            };
            let past: f64 = (0..6).map(|i| (stop[i] - to[i]) * (to[i] - from[i])).sum();
            if past > 0.0 && !validity.motion_free(to, &stop, check_step) {
                tracing::debug!(cycle, heading, "a stop here brakes past the waypoint");
                return Ok(false);
            }
        }
        Ok(false)
    }

    /// How long the generator takes from rest at `start` through `waypoints` in `mode` to
    /// rest at the last one (s): the robot time of one path as the sequencer sends it. `Err`
    /// if the follower refuses the path, or it does not end within two minutes.
    ///
    /// ```
    /// use kiste_motion_generator::follower::PathMode;
    /// use kiste_planner::execution::ExecutionModel;
    ///
    /// let model = ExecutionModel::default();
    /// let start = [0.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// let mid = [0.5, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// let goal = [1.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// let stopping = model.run_time(&start, &[mid, goal], PathMode::StopAtEach).unwrap();
    /// let blended = model.run_time(&start, &[mid, goal], PathMode::Blend).unwrap();
    /// // Axis 1 turns 1 rad at up to 3 rad/s² and 30 rad/s³: about 1.4 s, longer with a
    /// // stop halfway.
    /// assert!(blended > 1.2 && blended < 1.6, "{blended}");
    /// assert!(stopping > blended + 0.2, "{stopping} vs {blended}");
    /// ```
    pub fn run_time(
        &self,
        start: &Joints,
        waypoints: &[Joints],
        mode: PathMode,
    ) -> Result<f64, String> {
        if waypoints.is_empty() {
            return Ok(0.0);
        }
        let mut follower = self.follower(start, waypoints, mode)?;
        let cycles = (MAX_RUN_S / self.cycle_time) as usize;
        for cycle in 1..=cycles {
            match follower.update().state {
                MotionState::Done => return Ok(cycle as f64 * self.cycle_time),
                MotionState::Moving => {}
                s => return Err(format!("the follower stopped on its own ({s:?})")),
            }
        }
        Err(format!("not done within {MAX_RUN_S} s"))
    }

    /// The positions the generator commands, one per cycle, from rest at `start` through
    /// `waypoints` in `mode` to rest at the last one: the motion the robot is asked to run
    /// (an offline replay checks it against the true scene, `kiste bench unload`). `Err` as
    /// [`Self::run_time`].
    ///
    /// ```
    /// use kiste_motion_generator::follower::PathMode;
    /// use kiste_planner::execution::ExecutionModel;
    ///
    /// let model = ExecutionModel::default();
    /// let start = [0.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// let goal = [1.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    /// let q = model.setpoints(&start, &[goal], PathMode::StopAtEach).unwrap();
    /// let t = model.run_time(&start, &[goal], PathMode::StopAtEach).unwrap();
    /// assert_eq!(q.len(), (t / 0.012).round() as usize);
    /// assert!((q[q.len() - 1][0] - 1.0).abs() < 1e-9);
    /// ```
    pub fn setpoints(
        &self,
        start: &Joints,
        waypoints: &[Joints],
        mode: PathMode,
    ) -> Result<Vec<Joints>, String> {
        let mut out = Vec::new();
        if waypoints.is_empty() {
            return Ok(out);
        }
        let mut follower = self.follower(start, waypoints, mode)?;
        let cycles = (MAX_RUN_S / self.cycle_time) as usize;
        for _ in 1..=cycles {
            let sp = *follower.update();
            out.push(sp.position);
            match sp.state {
                MotionState::Done => return Ok(out),
                MotionState::Moving => {}
                s => return Err(format!("the follower stopped on its own ({s:?})")),
            }
        }
        Err(format!("not done within {MAX_RUN_S} s"))
    }

    /// [`ExecutionModel::blend_free`] with a lost stream's braking lines checked with
    /// `braking` instead of `validity`: the same check without the padding of the normal
    /// motion, as a stop-at-each run's ([`ExecutionModel::stops_free`]) — a lost stream is a
    /// fault that may use up the margin, not reach the obstacle.
    pub fn blend_free_braking<V: StateValidity + ?Sized, B: StateValidity + ?Sized>(
        &self,
        validity: &V,
        braking: &B,
        start: &Joints,
        waypoints: &[Joints],
        check_step: f64,
    ) -> Result<bool, String> {
        let motion_free = |a: &Joints, b: &Joints| validity.motion_free(a, b, check_step);
        if waypoints.is_empty() {
            return Ok(true);
        }
        // The resent rest of a lost path runs on the straight lines between the waypoints.
        for i in 1..waypoints.len() {
            if !motion_free(&waypoints[i - 1], &waypoints[i]) {
                return Ok(false);
            }
        }
        let mut follower = self.follower(start, waypoints, PathMode::Blend)?;
        let mut last = *start;
        let cycles = (MAX_RUN_S / self.cycle_time) as usize;
        for cycle in 1..=cycles {
            let sp = *follower.update();
            let heading = sp.progress.waypoint.min(waypoints.len() - 1);
            if !motion_free(&last, &sp.position) {
                return Ok(false);
            }
            // A stream lost here brakes the robot on the straight line it is moving along:
            // that line must be free. The path is then sent again from where the robot
            // stopped to the waypoint it was heading for (planned around what blocks the
            // straight line): the straight line from the set-point there is checked, so a way
            // back exists where the robot is still slow.
            if cycle.is_multiple_of(RESUME_CHECK_EVERY) && sp.state == MotionState::Moving {
                let stop = self.braking_stop(&sp.position, &sp.velocity, &sp.acceleration);
                if !braking.motion_free(&sp.position, &stop, check_step) {
                    tracing::debug!(cycle, heading, "a stop here brakes into an obstacle");
                    return Ok(false);
                }
                if !motion_free(&sp.position, &waypoints[heading]) {
                    return Ok(false);
                }
            }
            last = sp.position;
            match sp.state {
                MotionState::Done => return Ok(true),
                MotionState::Moving => {}
                // A stop or abort the follower started itself (a planning fault): not the run
                // that was asked for.
                MotionState::Stopping | MotionState::Aborted | MotionState::Idle => {
                    return Ok(false);
                }
            }
        }
        Ok(false)
    }

    /// The generator's follower at rest at `start`, given `waypoints` in `mode` (`Err` if it
    /// refuses them).
    fn follower(
        &self,
        start: &Joints,
        waypoints: &[Joints],
        mode: PathMode,
    ) -> Result<PathFollower, String> {
        let config = GeneratorConfig {
            cycle_time: self.cycle_time,
            max_waypoints: waypoints.len(),
            limits: self.limits,
        };
        let mut follower = PathFollower::new(&config, &JointState::at_rest(*start))
            .map_err(|e| format!("start {start:?}: {e}"))?;
        follower
            .set_path(&Path {
                id: 1,
                waypoints,
                speed_scale: self.speed_scale,
                mode,
            })
            .map_err(|e| format!("{e:?}"))?;
        Ok(follower)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Free;
    impl StateValidity for Free {
        fn is_free(&self, _: &Joints) -> bool {
            true
        }
    }

    /// Joint 1 may not exceed the value.
    struct Ceiling(f64);
    impl StateValidity for Ceiling {
        fn is_free(&self, q: &Joints) -> bool {
            q[0] <= self.0
        }
    }

    #[test]
    fn a_free_run_ends_at_its_last_waypoint() {
        let m = ExecutionModel::default();
        let start = [0.0, -1.5, 0.0, 0.0, 0.0, 0.0];
        let wps = [
            [0.5, -1.3, 0.0, 0.0, 0.0, 0.0],
            [1.0, -1.3, 0.3, 0.0, 0.0, 0.0],
        ];
        assert!(m.blend_free(&Free, &start, &wps, 0.005).unwrap());
    }

    #[test]
    fn the_check_covers_the_whole_run_up_to_the_goal_and_its_stops() {
        let m = ExecutionModel::default();
        let start = [0.0, -1.5, 0.0, 0.0, 0.0, 0.0];
        let wps = [
            [0.5, -1.5, 0.0, 0.0, 0.0, 0.0],
            [1.0, -1.5, 0.0, 0.0, 0.0, 0.0],
        ];
        // The goal itself lies beyond the ceiling: the run cannot be free.
        assert!(!m.blend_free(&Ceiling(0.9), &start, &wps, 0.005).unwrap());
        // A stream lost while the run still accelerates toward the goal (after passing the
        // first waypoint) is continued for the driver's two cycles and braked from there: it
        // stops beyond the goal, so a ceiling right at the goal refuses the run.
        assert!(!m.blend_free(&Ceiling(1.0), &start, &wps, 0.005).unwrap());
        let stops = |m: &ExecutionModel| {
            let config = GeneratorConfig {
                cycle_time: 0.012,
                max_waypoints: 2,
                limits: JointLimits::kr150(),
            };
            let mut f = PathFollower::new(&config, &JointState::at_rest(start)).unwrap();
            let path = Path {
                id: 1,
                waypoints: &wps,
                speed_scale: 1.0,
                mode: PathMode::Blend,
            };
            f.set_path(&path).unwrap();
            let mut furthest = f64::NEG_INFINITY;
            while f.update().state == MotionState::Moving {
                let sp = f.setpoint();
                let stop = m.braking_stop(&sp.position, &sp.velocity, &sp.acceleration);
                furthest = furthest.max(stop[0]);
            }
            furthest
        };
        let furthest = stops(&m);
        assert!(furthest > 1.0 && furthest < 1.1, "{furthest}");
        assert!(
            m.blend_free(&Ceiling(furthest + 0.01), &start, &wps, 0.005)
                .unwrap()
        );
        // Without the delay the driver's ramp stops no later than the generator would.
        let prompt = m
            .with_brake(BrakeConfig {
                delay: 0.0,
                ..BrakeConfig::default()
            })
            .unwrap();
        let furthest = stops(&prompt);
        assert!(furthest < 1.0 + 0.02 * 0.6, "{furthest}");
    }

    #[test]
    fn a_run_whose_stops_brake_into_an_obstacle_is_not_blended() {
        // Free within 0.06 rad of the polyline start → corner → goal: the blended
        // trajectory (30 mrad off at the corner) fits, the braking lines along its tangent
        // leave it.
        struct Tube([Joints; 3], f64);
        impl StateValidity for Tube {
            fn is_free(&self, q: &Joints) -> bool {
                self.0.windows(2).any(|w| {
                    let d: Vec<f64> = (0..6).map(|i| w[1][i] - w[0][i]).collect();
                    let len2: f64 = d.iter().map(|x| x * x).sum();
                    let t = ((0..6).map(|i| (q[i] - w[0][i]) * d[i]).sum::<f64>() / len2)
                        .clamp(0.0, 1.0);
                    (0..6)
                        .map(|i| (q[i] - w[0][i] - t * d[i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                        < self.1
                })
            }
        }
        let start = [0.0, -1.5, 0.0, 0.0, 0.0, 0.0];
        let corner = [1.0, -1.3, 0.0, 0.0, 0.0, 0.0];
        let goal = [1.2, -0.3, 0.0, 0.0, 0.0, 0.0];
        let tube = Tube([start, corner, goal], 0.06);
        let m = ExecutionModel::default();
        assert!(!m.blend_free(&tube, &start, &[corner, goal], 0.005).unwrap());
        // With the braking lines checked in a wider tube (the check without the padding),
        // the run blends; the trajectory itself is still held to the narrow one.
        let wide = Tube([start, corner, goal], 0.1);
        assert!(
            m.blend_free_braking(&tube, &wide, &start, &[corner, goal], 0.005)
                .unwrap()
        );
        let narrow = Tube([start, corner, goal], 0.01);
        assert!(
            !m.blend_free_braking(&narrow, &wide, &start, &[corner, goal], 0.005)
                .unwrap()
        );
        // The same check with a driver that stops on the spot: the trajectory alone is free.
        let instant = m
            .with_brake(BrakeConfig {
                delay: 0.0,
                deceleration_share: 2.0,
                jerk_share: 2.0,
            })
            .unwrap();
        assert!(
            instant
                .blend_free(&tube, &start, &[corner, goal], 0.005)
                .unwrap()
        );
        let e = m
            .with_brake(BrakeConfig {
                jerk_share: 0.0,
                ..BrakeConfig::default()
            })
            .unwrap_err();
        assert_eq!(e.0, "execution.brake.jerk_share");
    }

    #[test]
    fn a_path_the_follower_refuses_is_an_error_and_bad_settings_name_their_field() {
        let m = ExecutionModel::default();
        let beyond = [[10.0, -1.5, 0.0, 0.0, 0.0, 0.0]];
        assert!(
            m.blend_free(&Free, &[0.0, -1.5, 0.0, 0.0, 0.0, 0.0], &beyond, 0.005)
                .is_err()
        );
        let e = ExecutionModel::new(0.012, JointLimits::kr150(), 1.5).unwrap_err();
        assert_eq!(e.0, "execution.speed_scale");
        let e = ExecutionModel::new(-1.0, JointLimits::kr150(), 1.0).unwrap_err();
        assert_eq!(e.0, "execution.cycle_time");
    }
}
