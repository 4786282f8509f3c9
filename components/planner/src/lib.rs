//! # kiste-planner
//!
//! The pick planner of the unloading cell (reference section 3.4.2, "Bahnplaner"): joint-space
//! RRT-Connect with path shortcutting, checked against the newest collision snapshot; for a
//! ranked list of grasp candidates it tries each in order and plans approach (along the grasp
//! normal), lift, transfer to the drop-off, and return, within a time budget per request.
//!
//! - [`space`], [`rrt`], [`path`]: the generic core — the [`StateValidity`] question, seeded
//!   RRT-Connect with a deadline and an iteration cap, shortcutting. It knows no geometry:
//!   anything implementing [`StateValidity`] can be planned in (example below).
//! - [`pick`]: [`PickPlanner`] plans whole picks against a `kiste-collision-model` world
//!   (snapshot applied with [`PickPlanner::set_snapshot`]), candidates in rank order.
//! - [`component`]: the `planner` component ([`PlannerComponent`], config [`PlannerConfig`])
//!   and its port-free logic [`component::RequestHandler`].
//! - [`execution`]: runs the motion generator's own path follower over a plan's free runs, so
//!   only runs whose blended trajectory is free are blended (the rest stop at each waypoint).
//! - [`mod@bench`]: the reference-cell benchmark behind `kiste bench planner`.
//!
//! ```
//! use std::time::{Duration, Instant};
//! use kiste_planner::{Bounds, RrtParams, StateValidity, path_free, path_length, rrt_connect, shortcut};
//! use rand_chacha::{ChaCha8Rng, rand_core::SeedableRng};
//!
//! /// Joint 1 and 2 may not both be near zero: a "pillar" in the middle of the space.
//! struct Pillar;
//! impl StateValidity for Pillar {
//!     fn is_free(&self, q: &[f64; 6]) -> bool {
//!         q[0].abs() > 0.3 || q[1].abs() > 0.3
//!     }
//! }
//! let bounds = Bounds::new([-2.0; 6], [2.0; 6]).unwrap();
//! let start = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
//! let goal = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
//! let mut rng = ChaCha8Rng::seed_from_u64(1);
//! let deadline = Instant::now() + Duration::from_secs(5);
//! let params = RrtParams::default();
//! let mut path = rrt_connect(&Pillar, &bounds, &start, &goal, &params, &mut rng, deadline)?.waypoints;
//! let raw = path_length(&path);
//! shortcut(&Pillar, &mut path, 100, params.check_step, &mut rng, deadline);
//! assert!(path_length(&path) <= raw + 1e-9);
//! assert!(path_free(&Pillar, &path, params.check_step));
//! # Ok::<(), kiste_planner::RrtError>(())
//! ```

#![warn(missing_docs)]

pub mod bench;
pub mod component;
pub mod execution;
pub mod path;
pub mod pick;
pub mod reach;
pub mod rrt;
pub mod space;

pub use component::{PlannerComponent, PlannerConfig, ViewBox};
pub use path::{
    ShortcutStats, densify, path_free, path_length, remove_redundant, shortcut, simplify_collinear,
};
pub use pick::{CandidateFailure, Checker, PickFailure, PickParams, PickPlan, PickPlanner, Rejoin};
pub use rrt::{RrtError, RrtParams, RrtPath, rrt_connect};
pub use space::{
    Bounds, DOF, StateValidity, distance, intervals, lerp, max_abs_diff, motion_free_by_sampling,
};
