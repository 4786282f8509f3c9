//! Containers: the RON description, the point model of the front frame, localisation by
//! ICP (reference section 4.2) and the clipping volume that cuts a scan down to the
//! container's contents.
//!
//! Container frame C (all configs and models use it): origin at the inner floor level,
//! centred in width, on the inner face of the front wall / the opening plane; x to the
//! right (seen from the front), y into the container (depth), z up. The inside spans
//! x ∈ [−w/2, w/2], y ∈ [0, d], z ∈ [0, h] for `inner_size` (w, d, h).

mod cell;
mod clip;
mod geometry;
mod localise;

pub use cell::{CellContainer, VisionExtras, vision_in_cell_frame};
pub use clip::{ClipVolume, Clipped};
pub use geometry::{ContainerModel, Cuboid};
pub use localise::{
    ContainerFit, LocaliseParams, adapted_to_spacing, global_initialisation, localise, scan_spacing,
};

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{self, in_range, positive};
use crate::error::VisionError;

/// Which side of the container is open (and carries the frame that is localised).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum OpenSide {
    /// The face y = 0 is open (a container unloaded from the front, as in the reference
    /// cell); the frame is a rectangular ring around the opening facing −y.
    Front,
    /// The face z = h is open (a bin); the frame is the rim, facing +z.
    Top,
}

/// Cross-section of the frame around the opening.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameProfile {
    /// Width of the frame ring in the opening plane (m).
    pub width: f64,
    /// Depth of the frame perpendicular to the opening plane (m).
    pub depth: f64,
}

/// When a clipped scan counts as an empty container.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmptyCheck {
    /// Points must lie at least this high above the inner floor to count as contents (m).
    pub min_height: f64,
    /// Fewer content points than this means the container is empty.
    pub min_points: usize,
}

/// A container description, read from RON (`configs/containers/*.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerConfig {
    /// Human-readable name.
    pub name: String,
    /// Inner width, depth and height (x, y, z) in metres.
    pub inner_size: [f64; 3],
    /// Thickness of walls, floor and roof (m).
    pub wall_thickness: f64,
    /// The open side.
    pub open_side: OpenSide,
    /// The frame around the opening.
    pub frame: FrameProfile,
    /// The clipping volume is the inside shrunk by this much on every closed side (m).
    pub clip_margin: f64,
    /// Spacing of the generated frame model points (m).
    pub model_spacing: f64,
    /// Empty-container rule.
    pub empty: EmptyCheck,
}

/// The text of `configs/containers/reference-container.ron`, built in.
pub const REFERENCE_CONTAINER_RON: &str =
    include_str!("../../../../configs/containers/reference-container.ron");

impl ContainerConfig {
    /// The reference cell's container (`configs/containers/reference-container.ron`).
    pub fn reference() -> Self {
        // The built-in file is checked by a unit test; a failure here is a build defect.
        Self::from_ron(REFERENCE_CONTAINER_RON, "reference-container.ron")
            .expect("built-in reference-container.ron is valid")
    }

    /// Parses and validates a container description; `source` names it in errors.
    pub fn from_ron(text: &str, source: &str) -> Result<Self, VisionError> {
        let c: ContainerConfig = config::from_ron_str(text, source)?;
        c.validate(source)?;
        Ok(c)
    }

    /// Loads and validates a container description file.
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let c: ContainerConfig = config::load_ron(path)?;
        c.validate(&path.display().to_string())?;
        Ok(c)
    }

    /// Checks every value's range.
    pub fn validate(&self, source: &str) -> Result<(), VisionError> {
        for (i, axis) in [
            "inner_size.0 (width)",
            "inner_size.1 (depth)",
            "inner_size.2 (height)",
        ]
        .iter()
        .enumerate()
        {
            in_range(source, axis, self.inner_size[i], 0.05, 50.0)?;
        }
        positive(source, "wall_thickness", self.wall_thickness)?;
        positive(source, "frame.width", self.frame.width)?;
        positive(source, "frame.depth", self.frame.depth)?;
        let smallest = self
            .inner_size
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        in_range(source, "clip_margin", self.clip_margin, 0.0, smallest / 4.0)?;
        in_range(source, "model_spacing", self.model_spacing, 1e-3, 0.2)?;
        config::non_negative(source, "empty.min_height", self.empty.min_height)?;
        Ok(())
    }

    /// Inner width (x).
    pub fn width(&self) -> f64 {
        self.inner_size[0]
    }

    /// Inner depth (y).
    pub fn depth(&self) -> f64 {
        self.inner_size[1]
    }

    /// Inner height (z).
    pub fn height(&self) -> f64 {
        self.inner_size[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const REFERENCE: &str = REFERENCE_CONTAINER_RON;

    #[test]
    fn reference_container_parses_with_reference_size() {
        let c = ContainerConfig::from_ron(REFERENCE, "reference-container.ron").unwrap();
        assert_eq!(c.inner_size, [1.2, 1.5, 1.2]);
        assert_eq!(c.open_side, OpenSide::Front);
    }

    #[test]
    fn unknown_field_is_rejected_with_position() {
        let text = REFERENCE.replacen("wall_thickness", "wall_thicknes", 1);
        let err = ContainerConfig::from_ron(&text, "x.ron").unwrap_err();
        match err {
            VisionError::Parse { line, .. } => assert!(line > 0),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn negative_size_is_rejected_naming_the_field() {
        let text = REFERENCE.replacen("inner_size: (1.2,", "inner_size: (-1.2,", 1);
        let err = ContainerConfig::from_ron(&text, "x.ron").unwrap_err();
        assert!(err.to_string().contains("inner_size.0"), "{err}");
    }
}
