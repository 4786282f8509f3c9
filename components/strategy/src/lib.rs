//! # kiste-strategy
//!
//! The grasp strategy (reference 3.4.2, "Strategie"): vision's grasp candidates in, the
//! candidates the robot can actually take out, best first.
//!
//! 1. Drop what cannot be grasped ([`DropReason`]): non-finite poses, unknown gripper kinds,
//!    grasps outside the workspace (reach and height from the robot base), approach axes too
//!    far from the preferred direction, grasps without an inverse-kinematics solution within
//!    the joint limits, pre-grasp poses (back along the approach axis) not reachable on the
//!    same branch, and — with a collision filter — configurations in collision at the
//!    pre-grasp or grasp pose.
//! 2. Rank the rest by a quality function whose terms and weights come from RON
//!    ([`config::Term`]): height in the container, distance to the walls, fitting error,
//!    approach angle, distance to the opening, coverage, joint distance from the reference
//!    configuration. Each term is mapped to [0, 1] (1 = preferred); the score is the weighted
//!    sum.
//! 3. Every published candidate carries `joints`, the IK solution nearest the reference
//!    configuration (trying rotations about the approach axis for symmetric grippers, the
//!    published `pose` is the rotated one those joints reach), and its `score`.
//!
//! [`SnapshotCollision`] is the collision filter on kiste-collision-model (the KR 150 and its
//! gripper against the cell and the newest contents snapshot); the [`component`] module puts
//! it all on ports (`grasps` and `snapshot` in, `ranked` out).
//!
//! ```
//! use kiste_interfaces::picking::{GraspCandidate, GraspListHeader};
//! use kiste_strategy::{Strategy, StrategyConfig, pose_from_isometry};
//! use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
//!
//! let strategy = Strategy::new(StrategyConfig::default())?;
//! // Two suction grasps pointing straight down in the reference container (at x = 2 m):
//! // one on the top of the pile, one deep down.
//! let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
//! let at = |id, z| GraspCandidate {
//!     id,
//!     pose: pose_from_isometry(&Isometry3::from_parts(Translation3::new(2.0, 0.1, z), down)),
//!     mse_m2: 1e-6,
//!     coverage: 1.0,
//!     ..Default::default()
//! };
//! let header = GraspListHeader {
//!     container_pose: pose_from_isometry(&Isometry3::translation(2.0, 0.0, 0.0)),
//!     ..Default::default()
//! };
//! let ranking = strategy.rank(&header, &[at(0, 0.2), at(1, 0.8)], None);
//! let ids: Vec<u32> = ranking.candidates().map(|c| c.id).collect();
//! assert_eq!(ids, [1, 0], "the top of the pile first");
//! let best = ranking.accepted[0].candidate;
//! let tcp = strategy.model().fk(&best.joints);
//! assert!((tcp.translation.vector - Vector3::new(2.0, 0.1, 0.8)).norm() < 1e-6);
//! # Ok::<(), String>(())
//! ```

#![warn(missing_docs)]

pub mod collision;
pub mod component;
pub mod config;
pub mod rank;

pub use collision::{SnapshotCollision, SnapshotOf};
pub use component::{SnapshotDecision, StrategyComponent, snapshot_decision};
pub use config::{
    CollisionConfig, ContainerShape, QualityTerm, StrategyConfig, Term, WorkspaceConfig,
};
pub use rank::{
    Accepted, CollisionFilter, DropCounts, DropReason, MAX_OPTIONS, MAX_TERMS, Ranking, Strategy,
    isometry_from_pose, pose_from_isometry,
};
