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

/// A scan waiting for its container pose.
#[derive(Debug, Clone, Copy)]
struct Pending {
    header: PointCloudHeader,
    received_ns: u64,
}

/// The `collision-model` component (see the module documentation).
pub struct CollisionModelComponent {
    config: CollisionModelConfig,
    cell: Option<CellGeometry>,
    cloud: SliceInput<PointCloudHeader, PointXYZ>,
    container_in: SliceInput<GraspListHeader, GraspCandidate>,
    snapshot: SliceOutput<CollisionSnapshotHeader, CollisionBox>,
    builder: ContentsBuilder,
    points: Vec<[f64; 3]>,
    boxes: Vec<CollisionBox>,
    pending: Option<Pending>,
    /// Vision's newest answer: (cloud_sequence, localised pose if any).
    vision: Option<(u64, Option<Isometry3<f64>>)>,
    last_localised: Option<Isometry3<f64>>,
    version: u64,
}

impl CollisionModelComponent {
    /// The container pose to use for `pending` now, or `None` to keep waiting.
    fn container_pose(
        &self,
        pending: &Pending,
        now_ns: u64,
        nominal: &Isometry3<f64>,
    ) -> Option<Isometry3<f64>> {
        let fallback = self.last_localised.unwrap_or(*nominal);
        if self.config.container == ContainerSource::Nominal || !self.container_in.is_connected() {
            return Some(if self.config.container == ContainerSource::Nominal {
                *nominal
            } else {
                fallback
            });
        }
        match self.vision {
            Some((seq, pose)) if seq == pending.header.sequence => Some(pose.unwrap_or(fallback)),
            // Vision already answered a newer scan: this one will not be answered.
            Some((seq, _)) if seq > pending.header.sequence => Some(fallback),
            _ => {
                let waited = now_ns.saturating_sub(pending.received_ns) as f64 * 1e-9;
                (waited >= self.config.container_wait_s).then_some(fallback)
            }
        }
    }

    fn publish(
        &mut self,
        pending: Pending,
        pose: Isometry3<f64>,
        now_ns: u64,
    ) -> Result<BuildStats, ComponentError> {
        let Some(cell) = &self.cell else {
            return Err(ComponentError::new("collision-model: not configured"));
        };
        let container = ContainerGeometry {
            pose,
            ..*cell.container()
        };
        let stats = self.builder.build(
            self.points.iter().copied(),
            &container,
            &self.config.hierarchy,
            &mut self.boxes,
        );
        self.version += 1;
        let header = CollisionSnapshotHeader {
            stamp_ns: now_ns,
            version: self.version,
            cloud_stamp_ns: pending.header.stamp_ns,
            cloud_sequence: pending.header.sequence,
            container_pose: pose_to_msg(&pose),
            boxes: self.boxes.len() as u32,
            depth: stats.depth,
            points: stats.used,
        };
        self.snapshot.write(header, &self.boxes)?;
        Ok(stats)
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
            points: Vec::new(),
            boxes: Vec::new(),
            pending: None,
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
            if let Some(old) = self.pending.take() {
                tracing::warn!(
                    sequence = old.header.sequence,
                    "a newer scan replaced one still waiting for its container pose"
                );
            }
            match world_points(&header, msg.data, &mut self.points) {
                Ok(()) => {
                    self.pending = Some(Pending {
                        header,
                        received_ns: cx.now_ns,
                    })
                }
                Err(why) => tracing::warn!(sequence = header.sequence, %why, "cloud refused"),
            }
        }
        if let Some(pending) = self.pending
            && let Some(pose) = self.container_pose(&pending, cx.now_ns, &nominal)
        {
            self.pending = None;
            let stats = self.publish(pending, pose, cx.now_ns)?;
            tracing::info!(
                version = self.version,
                sequence = pending.header.sequence,
                boxes = stats.boxes,
                depth = stats.depth,
                used = stats.used,
                non_finite = stats.non_finite,
                "collision snapshot"
            );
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
