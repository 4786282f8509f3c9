//! `kiste-scene`: the simulated unloading cell.
//!
//! A [`Scene`] is the world state of a bin-picking cell in the style of the reference cell
//! (KIT dissertation, section 3.3.1): floor, cell walls, the robot's base footprint, a
//! container (open on one side, with a rim around the opening), a drop-off zone and box-shaped
//! parcels. It is described in RON ([`CellDescription`], `configs/cells/*.ron`), filled by
//! dropping parcels with rapier3d physics until they rest ([`generate`]), mutated like the real
//! cell (a parcel is attached to the gripper, follows it, is released; the rest settles again)
//! and queried by the simulated sensors through fast ray casts (a parry BVH over all objects)
//! and by tests through ground truth ([`Scene::truth`], [`Scene::project_point`]).
//!
//! While a cell runs, the `scene` component ([`component`]) owns this world state and
//! publishes it in small versioned messages that every simulated sensor applies to its own copy.
//!
//! Units are SI (metres, radians, kilograms, seconds); poses are `Isometry3<f64>` in the world
//! frame W = robot base frame, z up, floor top at z = 0.
//!
//! ```
//! use kiste_scene::{CellDescription, Contents, Ray, ReleaseMode, Scene};
//! use nalgebra::{Isometry3, Point3, Vector3};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/cells/reference-cell.ron");
//! let mut desc = CellDescription::load(path.as_ref())?;
//! desc.contents = Contents::Parcels(Vec::new());
//! let mut scene = Scene::load(&desc)?;
//! // One parcel dropped into the container, then settled by physics.
//! let id = scene.add_parcel(Vector3::new(0.4, 0.3, 0.2), 5.0,
//!                           Isometry3::translation(2.0, 0.0, 0.5))?;
//! scene.settle();
//! let top = scene.parcel(id).unwrap().pose.translation.z + 0.1;
//! assert!((top - 0.22).abs() < 0.005); // on the container's bottom (2 cm thick)
//! // A ray straight down onto it.
//! let hit = scene.cast_ray(&Ray::new(Point3::new(2.0, 0.0, 3.0), -Vector3::z(), 10.0)).unwrap();
//! assert!((hit.point.z - top).abs() < 1e-4);
//! // Pick it up and take it out.
//! let grip = Isometry3::translation(2.0, 0.0, top);
//! scene.attach(id, &grip)?;
//! scene.move_gripper(&Isometry3::translation(0.2, -1.9, 1.2))?;
//! scene.release(id, ReleaseMode::Remove)?;
//! assert!(scene.parcels().is_empty());
//! # Ok::<(), kiste_scene::SceneError>(())
//! ```

#![warn(missing_docs)]

pub mod bench;
pub mod component;
pub mod config;
mod convert;
pub mod error;
pub mod generate;
pub mod geometry;
pub mod physics;
pub mod raycast;
pub mod scene;

pub use config::{
    BoxConfig, CellDescription, ContainerConfig, Contents, DropOffConfig, FloorConfig,
    FootprintShape, GeneratorConfig, ParcelConfig, PhysicsConfig, PoseConfig, RimConfig,
    RobotBaseConfig, Side,
};
pub use error::SceneError;
pub use generate::{GenerateReport, generate, generate_file, generate_with_report};
pub use geometry::{
    ContainerGeometry, ContainerPart, ObjectKind, SceneObject, Solid, SurfaceProjection,
};
pub use physics::SettleReport;
pub use raycast::{Hit, Ray};
pub use scene::{
    LiftRehearsal, Parcel, ParcelId, ParcelState, ParcelTruth, Pushing, ReleaseMode, Scene, Truth,
};
