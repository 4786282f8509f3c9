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
//! // Blended through the corner, the trajectory strays about 30 mrad from the polyline.
//! let path = [start, corner, goal];
//! assert!(!model.blend_free(&Tube(path, 0.01), &start, &[corner, goal], 0.005).unwrap());
//! assert!(model.blend_free(&Tube(path, 0.05), &start, &[corner, goal], 0.005).unwrap());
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

/// Every this many cycles of a blended run, the straight line from the set-point to the
/// waypoint it heads for (how a lost path is resent) is checked too.
const RESUME_CHECK_EVERY: usize = 4;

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
}

impl Default for ExecutionConfig {
    fn default() -> Self {
        ExecutionConfig {
            cycle_time: 0.012,
            limits: LimitsSource::Kr150,
            speed_scale: 1.0,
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
        ExecutionModel::new(self.cycle_time, limits, self.speed_scale)
    }
}

/// The motion generator's path follower as a checker of blended runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutionModel {
    cycle_time: f64,
    limits: JointLimits,
    speed_scale: f64,
}

impl Default for ExecutionModel {
    /// The KR 150 at 12 ms and full speed.
    fn default() -> Self {
        ExecutionModel {
            cycle_time: 0.012,
            limits: JointLimits::kr150(),
            speed_scale: 1.0,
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
        })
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
                mode: PathMode::Blend,
            })
            .map_err(|e| format!("{e:?}"))?;
        let mut last = *start;
        let cycles = (MAX_RUN_S / self.cycle_time) as usize;
        for cycle in 1..=cycles {
            let sp = *follower.update();
            let heading = sp.progress.waypoint.min(waypoints.len() - 1);
            if !motion_free(&last, &sp.position) {
                return Ok(false);
            }
            // A path lost here (the generator restarted, the robot braked) is sent again
            // from where the robot stands to the waypoint it was heading for, stopping at
            // each: that straight line must be free too.
            if cycle.is_multiple_of(RESUME_CHECK_EVERY)
                && sp.state == MotionState::Moving
                && !motion_free(&sp.position, &waypoints[heading])
            {
                return Ok(false);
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
    fn the_check_covers_the_whole_run_up_to_the_goal() {
        // The goal itself lies beyond the ceiling: the run cannot be free.
        let m = ExecutionModel::default();
        let start = [0.0, -1.5, 0.0, 0.0, 0.0, 0.0];
        let wps = [
            [0.5, -1.5, 0.0, 0.0, 0.0, 0.0],
            [1.0, -1.5, 0.0, 0.0, 0.0, 0.0],
        ];
        assert!(!m.blend_free(&Ceiling(0.9), &start, &wps, 0.005).unwrap());
        assert!(m.blend_free(&Ceiling(1.0), &start, &wps, 0.005).unwrap());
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
