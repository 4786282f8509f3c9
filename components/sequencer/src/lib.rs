//! # kiste-sequencer
//!
//! The unloading cycle (reference 3.5, Fig. 3.6) as an explicit state machine: scan →
//! localise and clip → grasps → rank → collision snapshot → plan → approach → vacuum on →
//! vacuum check → lift and transfer → vacuum off → retreat → next scan. An empty container
//! ends the job; no grasp, no path or a lost vacuum retries with the next candidate or a new
//! scan; after `max_failures` failures in a row the operator is asked for a grasp (the
//! semi-automatic mode of chapter 5).
//!
//! - [`Sequencer`] ([`machine`]): the pure state machine, `step(inputs, now) -> outputs`,
//!   deterministic, no ports, no clock.
//! - [`SequencerComponent`] ([`component`]): the thin component on ports.
//! - [`SequencerConfig`] ([`config`]): scan pose, time-outs, failures before help, vacuum
//!   build-up, settle time, max picks, end on empty.
//!
//! ```
//! use kiste_interfaces::{RobotState, picking::SequencerState};
//! use kiste_sequencer::{Inputs, Sequencer, SequencerConfig};
//!
//! let config = SequencerConfig::default();
//! let mut seq = Sequencer::new(config.clone(), 1)?;
//! assert_eq!(seq.state(), SequencerState::Idle);
//! // The robot reports, away from the scan pose: the sequencer moves it there.
//! let robot = RobotState::default();
//! let out = seq.step(&Inputs { robot: Some(&robot), ..Inputs::default() }, 1_000);
//! assert_eq!(seq.state(), SequencerState::ToScanPose);
//! // The way there is the planner's to check first: a request, no path yet.
//! let out = if out.plan_request.is_some() { out } else {
//!     seq.step(&Inputs { robot: Some(&robot), ..Inputs::default() }, 2_000)
//! };
//! let request = out.plan_request.expect("the way to the scan pose, to be checked");
//! assert!(out.path.is_none());
//! assert_eq!(request.goal, config.scan_pose);
//! # Ok::<(), String>(())
//! ```

#![warn(missing_docs)]

pub mod component;
pub mod config;
pub mod machine;

pub use component::SequencerComponent;
pub use config::{FaultBit, SequencerConfig, Timeouts};
pub use machine::{Counters, Inputs, Motion, OperatorGrasp, Outputs, Sequencer};
