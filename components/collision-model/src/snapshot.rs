//! Versioned snapshots of the contents: what the `collision-model` component publishes per
//! scan (a [`CollisionSnapshotHeader`] plus a `[CollisionBox]` slice) and every consumer
//! checks against in its own process.

use std::mem::MaybeUninit;

use kiste_interfaces::picking::{CollisionBox, CollisionSnapshotHeader};
use kiste_scene::component::{pose_from_msg, pose_to_msg};
use nalgebra::Isometry3;

use crate::error::CollisionError;

/// Largest absolute coordinate accepted in a snapshot, metres (a cell is a few metres; a
/// larger number is corrupt data).
pub const MAX_COORDINATE: f64 = 1.0e4;

/// One snapshot: the contents' boxes (container frame) and where the container is.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Increments by one per snapshot of a running component.
    pub version: u64,
    /// When the snapshot was built (`CLOCK_MONOTONIC` ns).
    pub stamp_ns: u64,
    /// `stamp_ns` of the cloud it was built from.
    pub cloud_stamp_ns: u64,
    /// `sequence` of that cloud.
    pub cloud_sequence: u64,
    /// The container (centre of its outer bottom face) in the world.
    pub container_pose: Isometry3<f64>,
    /// Deepest level of the hierarchy reached.
    pub depth: u32,
    /// Cloud points the boxes were built from.
    pub points: u64,
    /// The margin every box is grown by (`HierarchyParams::margin`), m.
    pub margin: f64,
    /// The wall clearance the cloud was cut with (`HierarchyParams::wall_clearance`), m.
    pub wall_clearance: f64,
    /// The leaves, axis-aligned in the container frame.
    pub boxes: Vec<CollisionBox>,
}

impl Snapshot {
    /// The wire header for this snapshot.
    pub fn header(&self) -> CollisionSnapshotHeader {
        CollisionSnapshotHeader {
            stamp_ns: self.stamp_ns,
            version: self.version,
            cloud_stamp_ns: self.cloud_stamp_ns,
            cloud_sequence: self.cloud_sequence,
            container_pose: pose_to_msg(&self.container_pose),
            boxes: self.boxes.len() as u32,
            depth: self.depth,
            points: self.points,
            margin: self.margin,
            wall_clearance: self.wall_clearance,
        }
    }

    /// Writes the boxes into a loaned slice; `out` must hold exactly `boxes.len()` elements
    /// (an error otherwise, nothing written).
    pub fn write_slice(&self, out: &mut [MaybeUninit<CollisionBox>]) -> Result<(), CollisionError> {
        if out.len() != self.boxes.len() {
            return Err(CollisionError::BadSnapshot(format!(
                "slice holds {} boxes, snapshot {}",
                out.len(),
                self.boxes.len()
            )));
        }
        for (slot, b) in out.iter_mut().zip(&self.boxes) {
            slot.write(*b);
        }
        Ok(())
    }

    /// Reads a received sample, validating it (see [`validate_sample`]).
    pub fn from_sample(
        header: &CollisionSnapshotHeader,
        boxes: &[CollisionBox],
    ) -> Result<Snapshot, CollisionError> {
        let container_pose = validate_sample(header, boxes)?;
        Ok(Snapshot {
            version: header.version,
            stamp_ns: header.stamp_ns,
            cloud_stamp_ns: header.cloud_stamp_ns,
            cloud_sequence: header.cloud_sequence,
            container_pose,
            depth: header.depth,
            points: header.points,
            margin: header.margin,
            wall_clearance: header.wall_clearance,
            boxes: boxes.to_vec(),
        })
    }
}

/// Checks a received sample: the header's box count matches the slice, the container pose is
/// finite with a unit quaternion, margin and wall clearance are finite and within 0..=1 m,
/// every box is finite, within [`MAX_COORDINATE`] and has `min <= max`. Returns the container
/// pose. Never panics on bad data.
pub fn validate_sample(
    header: &CollisionSnapshotHeader,
    boxes: &[CollisionBox],
) -> Result<Isometry3<f64>, CollisionError> {
    if header.boxes as usize != boxes.len() {
        return Err(CollisionError::BadSnapshot(format!(
            "header says {} boxes, slice holds {}",
            header.boxes,
            boxes.len()
        )));
    }
    let pose = pose_from_msg(&header.container_pose).ok_or_else(|| {
        CollisionError::BadSnapshot(format!(
            "container_pose {:?} is not finite or not a unit quaternion",
            header.container_pose
        ))
    })?;
    for (name, v) in [
        ("margin", header.margin),
        ("wall_clearance", header.wall_clearance),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(CollisionError::BadSnapshot(format!(
                "{name} {v} m is not within 0..=1 m"
            )));
        }
    }
    if pose.translation.vector.amax() > MAX_COORDINATE {
        return Err(CollisionError::BadSnapshot(format!(
            "container_pose is {} m from the origin",
            pose.translation.vector.norm()
        )));
    }
    for (i, b) in boxes.iter().enumerate() {
        for axis in 0..3 {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(CollisionError::BadSnapshot(format!(
                    "boxes[{i}] is not finite: min {:?} max {:?}",
                    b.min, b.max
                )));
            }
            if lo > hi {
                return Err(CollisionError::BadSnapshot(format!(
                    "boxes[{i}]: min {:?} is above max {:?}",
                    b.min, b.max
                )));
            }
            if lo.abs() > MAX_COORDINATE || hi.abs() > MAX_COORDINATE {
                return Err(CollisionError::BadSnapshot(format!(
                    "boxes[{i}] reaches beyond {MAX_COORDINATE} m"
                )));
            }
        }
    }
    Ok(pose)
}
