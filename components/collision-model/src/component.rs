//! The `collision-model` component: every scan on `cloud` becomes one versioned snapshot of
//! the container's contents on `snapshot` (reference 3.4.2), with the container placed where
//! vision localised it in that same scan.
//!
//! | port | direction | type |
//! |---|---|---|
//! | `cloud` | input | `PointCloudHeader` + `[PointXYZ]` (raw scan or vision's clipped cloud; world or sensor frame) |
//! | `container` | optional input | `GraspListHeader` + `[GraspCandidate]` from vision: only the header's `container_pose` for the cloud with the same `cloud_sequence` is used |
//! | `snapshot` | output | `CollisionSnapshotHeader` + `[CollisionBox]` (container frame), at most `hierarchy.max_boxes` |
//!
//! With `container: Vision` a cloud waits for vision's answer to the same scan (at most
//! `container_wait_s`); if vision could not localise the container, or does not answer in
//! time, or the input is not connected, the last localised pose is used (the cell's nominal
//! pose before the first one). With `container: Nominal` the cell's pose is always used.
//!
//! ```
//! use kiste_collision_model::component::{CollisionModelComponent, CollisionModelConfig};
//! use kiste_realtime::Component;
//! let mut c = CollisionModelConfig::default();
//! assert!(CollisionModelComponent::check_config(&c).is_ok());
//! c.hierarchy.margin = -1.0;
//! assert_eq!(CollisionModelComponent::check_config(&c).unwrap_err().field, "hierarchy.margin");
//! ```

use kiste_interfaces::picking::{
    CollisionBox, CollisionSnapshotHeader, GraspCandidate, GraspListHeader, VisionStatus,
};
use kiste_interfaces::{Frame, PointCloudHeader, PointXYZ};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Ports, Read, SliceInput, SliceOutput,
};
use kiste_scene::ContainerGeometry;
use kiste_scene::component::{pose_from_msg, pose_to_msg};
use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use crate::cell::CellGeometry;
use crate::contents::{BuildStats, ContentsBuilder, HierarchyParams};
use crate::error::CollisionError;

/// Where the container pose of a snapshot comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContainerSource {
    /// Vision's localisation of the same scan (the `container` input), falling back to the
    /// last localised pose, then the cell's nominal pose.
    Vision,
    /// Always the cell file's nominal container pose.
    Nominal,
}

/// Configuration of the `collision-model` component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollisionModelConfig {
    /// The cell file (`configs/cells/*.ron`): container size and nominal pose.
    pub cell: String,
    /// The box hierarchy (its `max_boxes` is also the `snapshot` port's slice size).
    pub hierarchy: HierarchyParams,
    /// Where the container pose comes from.
    pub container: ContainerSource,
    /// How long a cloud waits for vision's container pose, seconds.
    pub container_wait_s: f64,
}

impl Default for CollisionModelConfig {
    fn default() -> Self {
        CollisionModelConfig {
            cell: "configs/cells/reference-cell.ron".into(),
            hierarchy: HierarchyParams::default(),
            container: ContainerSource::Vision,
            container_wait_s: 5.0,
        }
    }
}

fn config_error(e: CollisionError, default_field: &str) -> ConfigError {
    match e {
        CollisionError::Invalid { field, reason } => ConfigError::new(field, reason),
        other => ConfigError::new(default_field, other.to_string()),
    }
}

fn check_values(c: &CollisionModelConfig) -> Result<(), ConfigError> {
    if c.cell.trim().is_empty() {
        return Err(ConfigError::new("cell", "empty path"));
    }
    c.hierarchy
        .validate("hierarchy")
        .map_err(|e| config_error(e, "hierarchy"))?;
    if c.hierarchy.max_boxes > 1 << 20 {
        return Err(ConfigError::new(
            "hierarchy.max_boxes",
            "at most 1048576 (the port reserves shared memory for all of them)",
        ));
    }
    if !(c.container_wait_s.is_finite() && c.container_wait_s >= 0.0) {
        return Err(ConfigError::new(
            "container_wait_s",
            "must be finite and ≥ 0",
        ));
    }
    Ok(())
}

/// The world-frame points of a cloud sample as f64 triples, or why not (unknown frame, a
/// sensor-frame cloud without a valid sensor pose). Non-finite points are passed on (the
/// builder counts them).
pub fn world_points(
    header: &PointCloudHeader,
    data: &[PointXYZ],
    out: &mut Vec<[f64; 3]>,
) -> Result<(), String> {
    out.clear();
    let to_world: Option<Isometry3<f64>> = if header.frame == Frame::World as u32 {
        None
    } else if header.frame == Frame::Sensor as u32 {
        Some(
            pose_from_msg(&header.sensor_pose)
                .ok_or_else(|| "sensor-frame cloud with an invalid sensor pose".to_string())?,
        )
    } else {
        return Err(format!("unknown frame {}", header.frame));
    };
    out.extend(data.iter().map(|p| {
        let q = Point3::new(p.x as f64, p.y as f64, p.z as f64);
        let w = match &to_world {
            Some(t) => t * q,
            None => q,
        };
        [w.x, w.y, w.z]
    }));
    Ok(())
}

/// Scans kept while waiting for vision's container pose: vision is slower than a sensor
/// that scans back to back, so its answer usually names a scan older than the newest.
pub const MAX_PENDING: usize = 4;

/// A scan waiting for its container pose, with its world points.
#[derive(Debug, Clone)]
struct Pending {
    header: PointCloudHeader,
    received_ns: u64,
    points: Vec<[f64; 3]>,
}

/// The `collision-model` component (see the module documentation).
pub struct CollisionModelComponent {
    config: CollisionModelConfig,
    cell: Option<CellGeometry>,
    cloud: SliceInput<PointCloudHeader, PointXYZ>,
    container_in: SliceInput<GraspListHeader, GraspCandidate>,
    snapshot: SliceOutput<CollisionSnapshotHeader, CollisionBox>,
    builder: ContentsBuilder,
    boxes: Vec<CollisionBox>,
    /// Oldest first.
    pending: Vec<Pending>,
    /// Point buffers of published or dropped scans, reused.
    spare: Vec<Vec<[f64; 3]>>,
    /// Vision's newest answer: (cloud_sequence, localised pose if any), not yet used.
    vision: Option<(u64, Option<Isometry3<f64>>)>,
    last_localised: Option<Isometry3<f64>>,
    version: u64,
}

impl CollisionModelComponent {
    /// Which pending scan to publish now and with which container pose; scans older than the
    /// chosen one are superseded.
    fn choose(&mut self, now_ns: u64, nominal: &Isometry3<f64>) -> Option<(usize, Isometry3<f64>)> {
        if self.pending.is_empty() {
            return None;
        }
        let newest = self.pending.len() - 1;
        if self.config.container == ContainerSource::Nominal {
            return Some((newest, *nominal));
        }
        let fallback = self.last_localised.unwrap_or(*nominal);
        if !self.container_in.is_connected() {
            return Some((newest, fallback));
        }
        if let Some((seq, pose)) = self.vision
            && let Some(i) = self.pending.iter().rposition(|p| p.header.sequence == seq)
        {
            self.vision = None;
            return Some((i, pose.unwrap_or(fallback)));
        }
        // Vision answered a newer scan (the pending ones will not be answered), or the
        // newest that waited too long: the last localised pose.
        if let Some((seq, _)) = self.vision
            && let Some(i) = self.pending.iter().rposition(|p| p.header.sequence < seq)
        {
            return Some((i, fallback));
        }
        let wait_ns = (self.config.container_wait_s * 1e9) as u64;
        self.pending
            .iter()
            .rposition(|p| now_ns.saturating_sub(p.received_ns) >= wait_ns)
            .map(|i| (i, fallback))
    }

    fn publish(
        &mut self,
        index: usize,
        pose: Isometry3<f64>,
        now_ns: u64,
    ) -> Result<(), ComponentError> {
        let Some(cell) = &self.cell else {
            return Err(ComponentError::new("collision-model: not configured"));
        };
        let container = ContainerGeometry {
            pose,
            ..*cell.container()
        };
        // Older scans are superseded by this one.
        for old in self.pending.drain(..index) {
            tracing::warn!(
                sequence = old.header.sequence,
                "scan superseded before its container pose arrived"
            );
            self.spare.push(old.points);
        }
        let scan = self.pending.remove(0);
        let stats: BuildStats = self.builder.build(
            scan.points.iter().copied(),
            &container,
            &self.config.hierarchy,
            &mut self.boxes,
        );
        self.version += 1;
        let header = CollisionSnapshotHeader {
            stamp_ns: now_ns,
            version: self.version,
            cloud_stamp_ns: scan.header.stamp_ns,
            cloud_sequence: scan.header.sequence,
            container_pose: pose_to_msg(&pose),
            boxes: self.boxes.len() as u32,
            depth: stats.depth,
            points: stats.used,
            margin: self.config.hierarchy.margin,
            wall_clearance: self.config.hierarchy.wall_clearance,
        };
        self.spare.push(scan.points);
        self.snapshot.write(header, &self.boxes)?;
        tracing::info!(
            version = self.version,
            sequence = header.cloud_sequence,
            boxes = stats.boxes,
            depth = stats.depth,
            used = stats.used,
            non_finite = stats.non_finite,
            "collision snapshot"
        );
        Ok(())
    }
}

impl Component for CollisionModelComponent {
    const TYPE: &'static str = "collision-model";
    const SUMMARY: &'static str = "turns every scan into a versioned collision snapshot: the container's contents as a box hierarchy (3.4.2) at the localised container pose";
    type Config = CollisionModelConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["cloud".into(), "container".into()],
            timeout_ms: Some(200.0),
        }
    }

    fn check_config(c: &CollisionModelConfig) -> Result<(), ConfigError> {
        check_values(c)
    }

    fn new(ports: &mut Ports, config: CollisionModelConfig) -> Result<Self, ComponentError> {
        Ok(CollisionModelComponent {
            cloud: ports.slice_input("cloud")?,
            container_in: ports.optional_slice_input("container")?,
            snapshot: ports.slice_output("snapshot", config.hierarchy.max_boxes as usize)?,
            config,
            cell: None,
            builder: ContentsBuilder::new(),
            boxes: Vec::new(),
            pending: Vec::with_capacity(MAX_PENDING + 1),
            spare: Vec::new(),
            vision: None,
            last_localised: None,
            version: 0,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        check_values(&self.config).map_err(|e| ComponentError::new(e.to_string()))?;
        let cell = CellGeometry::load(&self.config.cell)
            .map_err(|e| ComponentError::new(format!("cell `{}`: {e}", self.config.cell)))?;
        tracing::info!(cell = %cell.name(), source = ?self.config.container, "collision model configured");
        self.cell = Some(cell);
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.snapshot.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let Some(nominal) = self.cell.as_ref().map(|c| c.container().pose) else {
            return Err(ComponentError::new("collision-model: not configured"));
        };
        if let Read::New(msg) = self.container_in.read() {
            let h = *msg.header;
            let localised = matches!(
                VisionStatus::from_u32(h.status),
                Some(VisionStatus::Ok | VisionStatus::EmptyContainer)
            );
            let pose = if localised {
                pose_from_msg(&h.container_pose)
            } else {
                None
            };
            if let Some(p) = pose {
                self.last_localised = Some(p);
            } else {
                tracing::warn!(
                    sequence = h.cloud_sequence,
                    status = h.status,
                    "vision gave no container pose; using the last one"
                );
            }
            self.vision = Some((h.cloud_sequence, pose));
        }
        if let Read::New(msg) = self.cloud.read() {
            let header = *msg.header;
            let mut points = self.spare.pop().unwrap_or_default();
            match world_points(&header, msg.data, &mut points) {
                Ok(()) => {
                    if self.pending.len() == MAX_PENDING {
                        let old = self.pending.remove(0);
                        tracing::warn!(
                            sequence = old.header.sequence,
                            "scan dropped: too many waiting for a container pose"
                        );
                        self.spare.push(old.points);
                    }
                    self.pending.push(Pending {
                        header,
                        received_ns: cx.now_ns,
                        points,
                    });
                }
                Err(why) => {
                    tracing::warn!(sequence = header.sequence, %why, "cloud refused");
                    self.spare.push(points);
                }
            }
        }
        while let Some((index, pose)) = self.choose(cx.now_ns, &nominal) {
            self.publish(index, pose, cx.now_ns)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_checks_name_the_field() {
        let ok = CollisionModelConfig::default();
        assert!(CollisionModelComponent::check_config(&ok).is_ok());
        let field =
            |c: &CollisionModelConfig| CollisionModelComponent::check_config(c).unwrap_err().field;
        let mut c = ok.clone();
        c.cell = " ".into();
        assert_eq!(field(&c), "cell");
        let mut c = ok.clone();
        c.hierarchy.min_points = 0;
        assert_eq!(field(&c), "hierarchy.min_points");
        let mut c = ok.clone();
        c.hierarchy.max_boxes = 0;
        assert_eq!(field(&c), "hierarchy.max_boxes");
        let mut c = ok.clone();
        c.container_wait_s = f64::NAN;
        assert_eq!(field(&c), "container_wait_s");
    }

    #[test]
    fn config_parses_strictly_from_ron() {
        let c: CollisionModelConfig =
            ron::from_str("(cell: \"x.ron\", hierarchy: (max_depth: 4), container: Nominal)")
                .unwrap();
        assert_eq!(c.hierarchy.max_depth, 4);
        assert_eq!(
            c.hierarchy.min_points,
            HierarchyParams::default().min_points
        );
        assert_eq!(c.container, ContainerSource::Nominal);
        assert!(ron::from_str::<CollisionModelConfig>("(celll: \"x\")").is_err());
        assert!(ron::from_str::<CollisionModelConfig>("(hierarchy: (depth: 3))").is_err());
    }

    #[test]
    fn sensor_frame_clouds_are_moved_to_the_world() {
        let mut h = PointCloudHeader {
            frame: Frame::Sensor as u32,
            sensor_pose: pose_to_msg(&Isometry3::translation(1.0, 2.0, 3.0)),
            ..PointCloudHeader::default()
        };
        let mut out = Vec::new();
        world_points(&h, &[PointXYZ::new(0.5, 0.0, -1.0)], &mut out).unwrap();
        assert_eq!(out, vec![[1.5, 2.0, 2.0]]);
        h.sensor_pose.qw = f64::NAN;
        assert!(world_points(&h, &[PointXYZ::new(0.0, 0.0, 0.0)], &mut out).is_err());
        h.frame = 7;
        assert!(world_points(&h, &[], &mut out).is_err());
    }
}
