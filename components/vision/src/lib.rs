//! # kiste-vision
//!
//! The vision algorithms of the kiste unloading cell (reference: KIT dissertation, sections
//! 3.2 and 4.2–4.5), as a plain library: point slices (`nalgebra::Point3<f32>`) in,
//! poses (`nalgebra::Isometry3<f64>`) and scores out, and the `vision` component that runs
//! them on every cloud of a deployment. The CLI commands (`kiste locate`, `kiste grasps`)
//! build on the same pipeline.
//!
//! * [`cloud`]: validated clouds ([`CloudIndex`]) with a kiddo kd-tree and PCA normals.
//! * [`icp`]: the reference's point-to-point ICP (Fig. 4.11, closed form with the
//!   determinant fix, eqs. 4.24–4.31) and a faster variant with point-to-plane steps,
//!   distance/trimmed/normal rejection and small-step stops.
//! * [`local`]: one radius query per fit and a bucketed neighbourhood for the many small
//!   fits of the grasp search.
//! * [`container`]: container descriptions (RON), the frame model, localisation (dominant
//!   plane initialisation + ICP, with or without a guess) and the clipping volume.
//! * [`suction`]: suction-cup / suction-plate grasps by fitting a contact model (Fig. 4.15).
//! * [`two_finger`]: parallel-jaw grasps in height images (Figs. 4.18–4.22).
//! * [`synthetic`]: seeded synthetic scenes with ground truth (parcels in a container,
//!   objects on a tray), for tests and the benchmark.
//! * [`mod@bench`]: the numbers of `kiste bench vision --synthetic` ([`bench::bench_vision`]).
//! * [`pipeline`]: one scan in, one grasp list out (localise, clip, empty check, grasps with
//!   acceptance adapted to the scan's noise), without ports.
//! * [`component`]: the `vision` component on ports (`cloud` → `grasps`, `clipped`).
//!
//! All lengths are metres, angles radians; errors are [`VisionError`] values that name
//! the file, field or point at fault.
//!
//! ## Example
//!
//! Suction grasps on a flat patch, approached from above:
//!
//! ```
//! use kiste_vision::CloudIndex;
//! use kiste_vision::suction::{Approach, SuctionGripper, find_suction_grasps};
//! use nalgebra::{Point3, Vector3};
//!
//! // A 20 cm × 20 cm horizontal patch at z = 0.4 m, one point every 5 mm.
//! let patch: Vec<Point3<f32>> = (0..1600)
//!     .map(|i| Point3::new((i % 40) as f32 * 0.005, (i / 40) as f32 * 0.005, 0.4))
//!     .collect();
//! let cloud = CloudIndex::new(&patch)?.with_normals(12, Some(Point3::new(0.1, 0.1, 2.0)), 1);
//! let mut gripper = SuctionGripper::cup_60();
//! gripper.search.guesses = 50;
//! let (grasps, _stats) = find_suction_grasps(&cloud, &gripper, &Approach::Down, 7)?;
//! assert!(!grasps.is_empty());
//! for g in &grasps {
//!     // The gripper's z axis points into the surface: straight down here.
//!     assert!((g.pose.rotation * Vector3::z()).z < -0.999);
//!     assert!((g.pose.translation.z - 0.4).abs() < 1e-3);
//! }
//!
//! // Degenerate input is an error, not a panic:
//! let line: Vec<Point3<f32>> = (0..100).map(|i| Point3::new(i as f32 * 0.01, 0.0, 0.0)).collect();
//! assert!(CloudIndex::new(&line).is_err());
//! # Ok::<(), kiste_vision::VisionError>(())
//! ```

pub mod bench;
pub mod cloud;
pub mod component;
pub mod config;
pub mod container;
pub mod error;
pub mod icp;
pub mod local;
pub mod parallel;
pub mod pipeline;
pub mod suction;
pub mod synthetic;
pub mod two_finger;

pub use cloud::CloudIndex;
pub use error::VisionError;
