//! # kiste-collision-model
//!
//! The collision model of the unloading cell (reference section 3.4.2): the data base the
//! path planner, the strategy and the simulated robot check motions against.
//!
//! - [`CellGeometry`]: the static cell from the cell RON — floor, walls, robot base, drop-off
//!   table, and the container's bottom, walls and rim placed at any (localised) pose.
//! - [`ContentsBuilder`] / [`build_contents`]: the scanned contents as a hierarchy of boxes.
//!   The cloud's box is quartered while it holds enough points, down to a maximum depth;
//!   every leaf reaches down to the container floor (away from the sensor), so unseen space
//!   below a surface counts as occupied.
//! - [`Snapshot`]: one versioned set of leaves per scan, published by the `collision-model`
//!   component as a [`CollisionSnapshotHeader`] plus a `[CollisionBox]` slice; consumers
//!   apply it to their own [`CollisionWorld`] ([`CollisionWorld::set_snapshot_sample`]) and
//!   check in-process — no IPC round trip per check.
//! - [`RobotCollider`]: the arm's link primitives (from `kiste-robot-model`), the gripper
//!   body ([`ToolGeometry`]) and optionally a [`HeldParcel`], checked at a configuration or
//!   along a joint-space segment. A [`Query`] says what to include: the tool shortened at its
//!   tip for the final centimetres of an approach, a [`GraspZone`] in which contents boxes
//!   are ignored for the gripper and the held parcel, a safety padding.
//! - The same world holds the true parcels of a simulated scene ([`CollisionWorld::set_scene`],
//!   [`CollisionWorld::set_parcel_poses`]) for the simulated robot's independent check.
//!
//! Geometry is f64 (nalgebra) throughout; the exact narrow phase runs in parry3d (f32, sub-
//! micrometre at cell scale) behind an f64 bounding-box hierarchy. A check allocates nothing.
//!
//! ```
//! use std::f64::consts::FRAC_PI_2;
//! use kiste_collision_model::{
//!     CellGeometry, CollisionWorld, HierarchyParams, Query, RobotCollider, ToolGeometry,
//!     build_contents,
//! };
//! use nalgebra::Point3;
//!
//! let cell = CellGeometry::load(concat!(env!("CARGO_MANIFEST_DIR"),
//!     "/../../configs/cells/reference-cell.ron"))?;
//! let robot = RobotCollider::kr150(ToolGeometry::suction_cup_60(), &cell)?;
//! let mut world = CollisionWorld::new(cell.clone());
//!
//! // A 30 cm high pile in the middle of the container (world points from a scan).
//! let c = cell.container().pose.translation.vector;
//! let points: Vec<Point3<f64>> = (0..400)
//!     .map(|i| Point3::new(c.x - 0.2 + 0.02 * (i % 20) as f64, c.y - 0.2 + 0.02 * (i / 20) as f64, 0.32))
//!     .collect();
//! let (boxes, stats) = build_contents(&points, cell.container(), &HierarchyParams::default());
//! assert_eq!(stats.used, 400);
//! world.set_contents_boxes(&boxes);
//!
//! let home = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0];
//! assert!(robot.is_free(&world, &home, &Query::default()));
//! # Ok::<(), kiste_collision_model::CollisionError>(())
//! ```
//!
//! [`CollisionSnapshotHeader`]: kiste_interfaces::picking::CollisionSnapshotHeader
//! [`CollisionBox`]: kiste_interfaces::picking::CollisionBox

#![warn(missing_docs)]

pub mod bench;
pub mod bvh;
pub mod cell;
pub mod component;
pub mod contents;
pub mod error;
pub mod robot;
pub mod snapshot;
pub mod world;

pub use bvh::Aabb;
pub use cell::{CellGeometry, Obstacle, ObstacleKind, ObstacleShape};
pub use contents::{BuildStats, ContentsBuilder, HierarchyParams, build_contents};
pub use error::CollisionError;
pub use robot::{
    Contact, GraspZone, HeldParcel, MAX_LINK_SHAPES, Query, RobotCollider, RobotPart, ToolConfig,
    ToolGeometry, ToolPart,
};
pub use snapshot::{MAX_COORDINATE, Snapshot, validate_sample};
pub use world::CollisionWorld;
