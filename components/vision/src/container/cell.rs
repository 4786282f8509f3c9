//! The container of a cell file (`configs/cells/*.ron`, the `kiste-scene` description) as a
//! vision container, and the two container frames.
//!
//! The cell describes its container in the *cell frame* B: origin at the centre of the outer
//! bottom face, x from the front (facing the robot) to the back, y across, z up, inner size
//! (depth x, width y, height z). Vision works in the *vision frame* C of [`super`]: origin at
//! the inner floor, centred in width, on the inner face of the front wall; x to the right
//! seen from the front, y into the container, z up, inner size (width, depth, height).
//!
//! For a container open at the top or at the front the two frames differ by a fixed
//! transform `T_BC`: C's origin is B's `(−depth/2, 0, wall)` and C is B turned by −90° about
//! z (C's x is B's −y, C's y is B's x). [`CellContainer`] carries the converted
//! description, `T_BC` and the cell's nominal pose, so localisation runs in C and the pick
//! cycle gets the pose in B (what the collision model and planner build the cell from).

use std::f64::consts::FRAC_PI_2;
use std::path::Path;

use kiste_scene::{CellDescription, Side};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::{ContainerConfig, EmptyCheck, FrameProfile, OpenSide};
use crate::error::VisionError;

/// What a cell file does not say about a container but vision needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionExtras {
    /// See [`ContainerConfig::clip_margin`].
    pub clip_margin: f64,
    /// See [`ContainerConfig::model_spacing`].
    pub model_spacing: f64,
    /// See [`ContainerConfig::empty`].
    pub empty: EmptyCheck,
}

impl Default for VisionExtras {
    /// The values of `configs/containers/reference-container.ron`.
    fn default() -> Self {
        VisionExtras {
            clip_margin: 0.03,
            model_spacing: 0.01,
            empty: EmptyCheck {
                min_height: 0.02,
                min_points: 200,
            },
        }
    }
}

/// A cell's container as vision sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct CellContainer {
    /// The description in the vision frame C.
    pub config: ContainerConfig,
    /// `T_BC`: the vision frame C in the cell's container frame B.
    pub vision_in_cell: Isometry3<f64>,
    /// The cell's nominal container pose `T_WB` (centre of the outer bottom face).
    pub nominal: Isometry3<f64>,
}

/// `T_BC` for an open top or front (see the module docs).
pub fn vision_in_cell_frame(depth_x: f64, wall: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(-depth_x / 2.0, 0.0, wall),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -FRAC_PI_2),
    )
}

impl CellContainer {
    /// Converts the container of `cell`; `source` names the file in errors. Only containers
    /// open at the top or the front can be converted (the other sides would need their own
    /// frame convention); the error names `container.open_side`.
    pub fn from_cell(
        cell: &CellDescription,
        extras: &VisionExtras,
        source: &str,
    ) -> Result<Self, VisionError> {
        let c = &cell.container;
        let open_side = match c.open_side {
            Side::Top => OpenSide::Top,
            Side::Front => OpenSide::Front,
            other => {
                return Err(crate::config::invalid(
                    source,
                    "container.open_side",
                    format!("{other:?}: vision handles containers open at the Top or Front"),
                ));
            }
        };
        let nominal = c
            .pose
            .to_isometry("container.pose")
            .map_err(|e| crate::config::invalid(source, "container.pose", e.to_string()))?;
        let config = ContainerConfig {
            name: format!("{} container", cell.name),
            inner_size: [c.inner_size[1], c.inner_size[0], c.inner_size[2]],
            wall_thickness: c.wall_thickness,
            open_side,
            frame: FrameProfile {
                width: c.rim.width,
                depth: c.rim.depth,
            },
            clip_margin: extras.clip_margin,
            model_spacing: extras.model_spacing,
            empty: extras.empty,
        };
        config.validate(source)?;
        Ok(CellContainer {
            vision_in_cell: vision_in_cell_frame(c.inner_size[0], c.wall_thickness),
            config,
            nominal,
        })
    }

    /// Loads a cell file and converts its container.
    pub fn load(path: &Path, extras: &VisionExtras) -> Result<Self, VisionError> {
        let source = path.display().to_string();
        let cell = CellDescription::load(path).map_err(|e| VisionError::Io {
            path: source.clone(),
            message: e.to_string(),
        })?;
        Self::from_cell(&cell, extras, &source)
    }

    /// The nominal pose of the vision frame in the world, `T_WC = T_WB · T_BC`: the
    /// default initial guess of localisation.
    pub fn nominal_vision_pose(&self) -> Isometry3<f64> {
        self.nominal * self.vision_in_cell
    }
}

impl ContainerConfig {
    /// `T_BC` of this description: where its vision frame C lies in a cell-style frame B
    /// (centre of the outer bottom face, x from the front to the back, z up). For the
    /// description of a cell's container this is [`CellContainer::vision_in_cell`] up to the
    /// base depth of a front-open container (vision models its sill down to the frame
    /// width).
    pub fn vision_in_cell(&self) -> Isometry3<f64> {
        vision_in_cell_frame(self.depth(), self.base_depth())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn reference_cell() -> CellDescription {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/cells/reference-cell.ron"
        );
        CellDescription::load(Path::new(path)).unwrap()
    }

    #[test]
    fn reference_cell_container_converts_with_swapped_axes() {
        let c =
            CellContainer::from_cell(&reference_cell(), &VisionExtras::default(), "cell").unwrap();
        assert_eq!(c.config.open_side, OpenSide::Top);
        // Cell: 1.2 deep (x) × 1.5 wide (y); vision: width 1.5, depth 1.2.
        assert_eq!(c.config.inner_size, [1.5, 1.2, 1.2]);
        // The vision origin (inner floor, front inner face, centred) in the world.
        let o = c.nominal_vision_pose() * Point3::origin();
        assert!((o - Point3::new(1.4, 0.0, 0.02)).norm() < 1e-12, "{o}");
        // Vision's y (into the container) is the world's +x here, x (right) is −y.
        let r = c.nominal_vision_pose().rotation;
        assert!((r * Vector3::y() - Vector3::x()).norm() < 1e-12);
        assert!((r * Vector3::x() + Vector3::y()).norm() < 1e-12);
        // The description's own T_BC agrees for a top-open container.
        let t = c.config.vision_in_cell();
        assert!((t.translation.vector - c.vision_in_cell.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn side_openings_other_than_front_are_refused_naming_the_field() {
        let mut cell = reference_cell();
        cell.container.open_side = Side::Left;
        let e = CellContainer::from_cell(&cell, &VisionExtras::default(), "cell.ron").unwrap_err();
        assert!(e.to_string().contains("container.open_side"), "{e}");
    }
}
