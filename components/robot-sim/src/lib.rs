//! # kiste-robot-sim — a KUKA KR 150 controller stand-in
//!
//! A simulated robot controller for running the whole kiste stack without hardware:
//!
//! * [`SimRobot`]: six axes following set-points through a critically damped servo
//!   (configurable bandwidth, exact integration at the configured step, 12 ms default) within
//!   the KR 150's position, velocity, acceleration and jerk limits. A set-point that would
//!   need more is a *violation*: counted by kind and axis, the robot faults and brakes to rest
//!   within its limits — it never jumps. Set-point loss is bridged for a few cycles, then the
//!   robot brakes and reports `setpoint_timeout`; motion resumes with a set-point that is
//!   continuous with the actual state.
//! * [`Vacuum`]: on/off, seal flag (the scene decides), vacuum-ok after a build-up time.
//! * [`RsiController`] / [`RsiEndpoint`]: the controller's side of KUKA RSI — sends `<Rob>`
//!   every cycle, waits for the `<Sen>` with the same IPOC until the reply window closes,
//!   counts late answers (`Delay`), applies `#ABSOLUTE` axis corrections and stops the robot
//!   (fault `rsi_timeout`) after `timeout` consecutive late answers.
//!
//! ```
//! use kiste_robot_sim::{MotionMode, RobotConfig, SimRobot};
//!
//! let mut robot = SimRobot::new(&RobotConfig::default())?;
//! let start = robot.state().position;
//! // Move A1 by 0.1 rad along a smooth 1 s cosine profile, then hold the target.
//! let steps = (1.0 / robot.step_time()).round() as usize;
//! for k in 1..=steps + 50 {
//!     let s = (k.min(steps) as f64) / steps as f64;
//!     let mut q = start;
//!     q[0] += 0.1 * (1.0 - (std::f64::consts::PI * s).cos()) / 2.0;
//!     robot.step(Some(&q));
//! }
//! let state = robot.state();
//! assert_eq!(state.counters.violations.total(), 0);
//! assert!((state.position[0] - (start[0] + 0.1)).abs() < 1e-4);
//! assert_eq!(state.mode, MotionMode::Tracking);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod collision;
pub mod component;
pub mod config;
pub mod robot;
pub mod rsi;
pub mod servo;
pub mod udp;
pub mod vacuum;

pub use config::{JointLimits, MissingSetpoint, RobotConfig, RsiControllerConfig, SimConfig};
pub use robot::{
    Faults, MotionMode, RobotCounters, RobotState, SimRobot, StillMoving, ViolationCounts,
    ViolationKind,
};
pub use rsi::{AnswerOutcome, CartesianFn, CycleOutcome, RsiController, RsiCounters, RsiState};
pub use udp::{EndpointCounters, RsiEndpoint};
pub use vacuum::{Vacuum, VacuumConfig, VacuumState};
