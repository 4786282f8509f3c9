//! The simulated 3D sensors as components: `laser-scanner` ([`LaserScannerComponent`]) and
//! `pmd-camera` ([`PmdCameraComponent`]); with `cloud-replay`
//! ([`crate::component_replay::CloudReplayComponent`]) they form a family that a deployment
//! swaps by changing one line.
//!
//! # One port set for every 3D sensor
//!
//! All three declare exactly the same ports ([`SensorPorts`]), so one can replace another in
//! a deployment (or at run time) without touching a connection:
//!
//! | port | direction | payload | use |
//! |---|---|---|---|
//! | `trigger` | input, optional | [`ScanTrigger`] | if connected, acquire only on request |
//! | `world` | input, optional | [`SceneStateHeader`] + `[ParcelPose]` | the `scene` component's world state |
//! | `robot` | input, optional | [`RobotState`] | the flange pose for flange-mounted sensors |
//! | `cloud` | output | [`PointCloudHeader`] + `[PointXYZ]` | the cloud, world frame |
//! | `faults` | output | [`SensorFault`] | one sample per skipped acquisition |
//!
//! A sensor acquires on every `update` when `trigger` is unconnected (the activity sets the
//! rate: by default `Triggered(by: ["trigger"], timeout_ms: ...)`, i.e. periodically), and only
//! on a new trigger sample when it is connected.
//!
//! # Seeing the current world
//!
//! The world state has one owner, the `scene` component (see [`kiste_scene::component`]).
//! A simulated sensor loads the same cell file for the static geometry and, before each
//! acquisition, applies the newest `world` sample to its own copy; unconnected, it sees the
//! cell as the file describes it. An inconsistent state message is reported on `faults` and
//! the previous state is kept.
//!
//! # The PMD camera on the flange
//!
//! The flange pose T_WE comes from the `robot` input through the KR 150's forward kinematics
//! (`RobotModel::kr150_r3100_2()` placed at the cell's robot base), or from the fixed `flange`
//! pose of the config when `robot` is unconnected. With `fuse_frames: n > 1` it takes one
//! frame per update at the then current flange pose (a robot motion spreads them) and
//! publishes the n frames fused into one cloud.
//!
//! ```
//! use kiste_sensors::component::{LaserScannerComponent, PmdCameraComponent};
//! use kiste_realtime::runner::describe;
//! let laser = describe::<LaserScannerComponent>();
//! let pmd = describe::<PmdCameraComponent>();
//! assert_eq!(laser.ports, pmd.ports); // same names, directions and payload types
//! ```

use std::path::Path;

use kiste_interfaces::{
    Frame, ParcelPose, PointCloudHeader, PointXYZ, RobotState, ScanTrigger, SceneStateHeader,
    SensorFault, SensorFaultKind,
};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
    SliceInput, SliceOutput,
};
use kiste_scene::component::{RobotMount, apply_world_state, pose_to_msg};
use kiste_scene::{PoseConfig, Scene};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::cloud::Cloud;
use crate::laser::LaserTiltScanner;
use crate::pmd::PmdCamera;
use crate::sensor::RangeSensorConfig;

/// A 32-bit sensor id from a name (FNV-1a), for [`PointCloudHeader::sensor_id`].
///
/// ```
/// assert_eq!(kiste_sensors::component::sensor_id_hash("laser"),
///            kiste_sensors::component::sensor_id_hash("laser"));
/// assert_ne!(kiste_sensors::component::sensor_id_hash("laser"),
///            kiste_sensors::component::sensor_id_hash("pmd"));
/// ```
pub fn sensor_id_hash(name: &str) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for b in name.bytes() {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

/// The port set shared by every 3D sensor component (see the module documentation).
pub struct SensorPorts {
    /// Acquisition requests (optional).
    pub trigger: Input<ScanTrigger>,
    /// The world state of the `scene` component (optional).
    pub world: SliceInput<SceneStateHeader, ParcelPose>,
    /// The robot state, for flange-mounted sensors (optional).
    pub robot: Input<RobotState>,
    /// The clouds.
    pub cloud: SliceOutput<PointCloudHeader, PointXYZ>,
    /// Skipped acquisitions.
    pub faults: Output<SensorFault>,
    sequence: u64,
    fault_total: u64,
}

impl SensorPorts {
    /// Declares the ports; `max_points` sizes the `cloud` port at start.
    pub fn declare(ports: &mut Ports, max_points: usize) -> Result<Self, ComponentError> {
        Ok(SensorPorts {
            trigger: ports.optional_input("trigger")?,
            world: ports.optional_slice_input("world")?,
            robot: ports.optional_input("robot")?,
            cloud: ports.slice_output("cloud", max_points.max(1))?,
            faults: ports.output("faults")?,
            sequence: 0,
            fault_total: 0,
        })
    }

    /// Whether an acquisition is due: a new trigger sample if `trigger` is connected,
    /// otherwise always.
    pub fn due(&mut self) -> bool {
        if self.trigger.is_connected() {
            self.trigger.read().is_new()
        } else {
            true
        }
    }

    /// Publishes a cloud (world frame) with its sensor pose; `dropped` counts the points left
    /// out (misses, out-of-range returns, non-finite values). Returns its sequence number.
    pub fn publish(
        &mut self,
        sensor_id: u32,
        cloud: &Cloud,
        dropped: u64,
        stamp_ns: u64,
    ) -> Result<u64, ComponentError> {
        self.sequence += 1;
        let header = PointCloudHeader {
            stamp_ns,
            sequence: self.sequence,
            sensor_id,
            frame: Frame::World as u32,
            sensor_pose: pose_to_msg(&cloud.sensor_pose),
            dropped_points: dropped,
        };
        self.cloud.write_with(cloud.points.len(), |h, out| {
            *h = header;
            for (dst, p) in out.iter_mut().zip(&cloud.points) {
                dst.write(PointXYZ::new(p.x, p.y, p.z));
            }
        })?;
        Ok(self.sequence)
    }

    /// Reports a skipped acquisition on `faults` and in the log.
    pub fn fault(&mut self, kind: SensorFaultKind, index: u32, text: &str, stamp_ns: u64) {
        self.fault_total += 1;
        tracing::warn!("{text}");
        let mut f = SensorFault::new(kind, index, text);
        f.stamp_ns = stamp_ns;
        f.total = self.fault_total;
        if let Err(e) = self.faults.write(f) {
            tracing::warn!("fault not published: {e}");
        }
    }

    /// Faults reported so far.
    pub fn fault_total(&self) -> u64 {
        self.fault_total
    }

    /// Establishes output connections before the activity starts.
    pub fn update_connections(&self) {
        self.cloud.update_connections();
        self.faults.update_connections();
    }
}

/// A sensor's own copy of the cell, kept up to date from the `world` input.
#[derive(Debug, Clone)]
pub struct WorldCopy {
    scene: Scene,
    version: Option<u64>,
}

impl WorldCopy {
    /// Loads the cell file (static geometry and the parcels as written).
    pub fn load(path: &str) -> Result<Self, ComponentError> {
        let scene = Scene::load_file(Path::new(path))
            .map_err(|e| ComponentError::new(format!("scene: {e}")))?;
        Ok(WorldCopy {
            scene,
            version: None,
        })
    }

    /// The scene as last updated.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The version of the last applied world state (`None`: the file's state).
    pub fn version(&self) -> Option<u64> {
        self.version
    }

    /// Applies a new `world` sample, if one arrived; a bad one is reported and ignored.
    pub fn refresh(&mut self, ports: &mut SensorPorts, stamp_ns: u64) {
        let result = match ports.world.read() {
            Read::New(msg) => {
                let version = msg.header.version;
                apply_world_state(&mut self.scene, msg.header, msg.data).map(|()| version)
            }
            _ => return,
        };
        match result {
            Ok(v) => self.version = Some(v),
            Err(e) => ports.fault(
                SensorFaultKind::BadWorldState,
                u32::MAX,
                &e.to_string(),
                stamp_ns,
            ),
        }
    }
}

/// Reads a [`RangeSensorConfig`] file; used by `new` to size the `cloud` port and by
/// `configure` to build the sensor.
fn load_range_config(path: &str) -> Result<RangeSensorConfig, String> {
    RangeSensorConfig::load(Path::new(path)).map_err(|e| e.to_string())
}

fn check_paths(scene: &str, sensor: &str) -> Result<(), ConfigError> {
    if scene.trim().is_empty() {
        return Err(ConfigError::new(
            "scene",
            "name the cell or scene file (e.g. \"configs/cells/reference-scene.ron\")",
        ));
    }
    if sensor.trim().is_empty() {
        return Err(ConfigError::new(
            "sensor",
            "name the sensor file (e.g. \"configs/sensors/laser-tilt.ron\")",
        ));
    }
    Ok(())
}

/// Points the `cloud` port is sized for when the sensor file cannot be read in `new`.
const FALLBACK_MAX_POINTS: usize = 150_000;

// ---------------------------------------------------------------------------------------------
// Laser scanner
// ---------------------------------------------------------------------------------------------

/// Configuration of `laser-scanner`. Paths are relative to the working directory of
/// `kiste deploy`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaserScannerConfig {
    /// The cell or scene file (`configs/cells/`).
    pub scene: String,
    /// The scanner file, a `LaserTilt(...)` [`RangeSensorConfig`] (`configs/sensors/`).
    pub sensor: String,
}

/// The `laser-scanner` component: a line scanner on a tilt unit; one full scan (all tilt
/// steps) per acquisition, published as one cloud.
pub struct LaserScannerComponent {
    config: LaserScannerConfig,
    ports: SensorPorts,
    scanner: Option<LaserTiltScanner>,
    world: Option<WorldCopy>,
    sensor_id: u32,
}

impl LaserScannerComponent {
    fn build(config: &LaserScannerConfig) -> Result<LaserTiltScanner, String> {
        match load_range_config(&config.sensor)? {
            RangeSensorConfig::LaserTilt(c) => {
                LaserTiltScanner::new(c).map_err(|e| format!("{}: {e}", config.sensor))
            }
            RangeSensorConfig::Pmd(_) => Err(format!(
                "{} describes a PMD camera; laser-scanner needs a LaserTilt(...) file",
                config.sensor
            )),
        }
    }
}

impl Component for LaserScannerComponent {
    const TYPE: &'static str = "laser-scanner";
    const SUMMARY: &'static str = "simulated laser scanner on a tilt unit: one full scan of the current world per acquisition";
    type Config = LaserScannerConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["trigger".into()],
            timeout_ms: Some(1000.0),
        }
    }

    fn check_config(c: &LaserScannerConfig) -> Result<(), ConfigError> {
        check_paths(&c.scene, &c.sensor)
    }

    fn new(ports: &mut Ports, config: LaserScannerConfig) -> Result<Self, ComponentError> {
        let max_points = Self::build(&config)
            .map(|s| s.ray_count())
            .unwrap_or(FALLBACK_MAX_POINTS);
        Ok(LaserScannerComponent {
            ports: SensorPorts::declare(ports, max_points)?,
            config,
            scanner: None,
            world: None,
            sensor_id: 0,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let scanner = Self::build(&self.config).map_err(ComponentError::new)?;
        self.world = Some(WorldCopy::load(&self.config.scene)?);
        self.sensor_id = sensor_id_hash(&scanner.config().id);
        tracing::info!(
            rays = scanner.ray_count(),
            "laser scanner '{}' ready",
            scanner.config().id
        );
        self.scanner = Some(scanner);
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.ports.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        if !self.ports.due() {
            return Ok(());
        }
        let (Some(scanner), Some(world)) = (self.scanner.as_mut(), self.world.as_mut()) else {
            return Err(ComponentError::new("update before configure"));
        };
        world.refresh(&mut self.ports, cx.now_ns);
        match scanner.scan(world.scene()) {
            Ok(cloud) => {
                let dropped = scanner.ray_count().saturating_sub(cloud.len()) as u64;
                self.ports.publish(
                    self.sensor_id,
                    &cloud,
                    dropped,
                    kiste_realtime::time::monotonic_ns(),
                )?;
            }
            Err(e) => self.ports.fault(
                SensorFaultKind::AcquisitionFailed,
                u32::MAX,
                &format!("laser scan failed: {e}"),
                cx.now_ns,
            ),
        }
        Ok(())
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.scanner = None;
        self.world = None;
    }
}

// ---------------------------------------------------------------------------------------------
// PMD camera
// ---------------------------------------------------------------------------------------------

/// Configuration of `pmd-camera`. Paths are relative to the working directory of
/// `kiste deploy`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PmdCameraConfig {
    /// The cell or scene file (`configs/cells/`).
    pub scene: String,
    /// The camera file, a `Pmd(...)` [`RangeSensorConfig`] (`configs/sensors/`).
    pub sensor: String,
    /// The flange pose T_WE used while `robot` is unconnected (required then).
    pub flange: Option<PoseConfig>,
    /// Frames fused into one published cloud, one per update (1..=64).
    pub fuse_frames: usize,
}

impl Default for PmdCameraConfig {
    fn default() -> Self {
        PmdCameraConfig {
            scene: String::new(),
            sensor: String::new(),
            flange: None,
            fuse_frames: 1,
        }
    }
}

/// The `pmd-camera` component: a time-of-flight camera at T_ES on the robot flange.
pub struct PmdCameraComponent {
    config: PmdCameraConfig,
    ports: SensorPorts,
    camera: Option<PmdCamera>,
    world: Option<WorldCopy>,
    mount: Option<RobotMount>,
    fixed_flange: Option<Isometry3<f64>>,
    pending: Vec<Cloud>,
    pending_dropped: u64,
    sensor_id: u32,
}

impl PmdCameraComponent {
    fn build(config: &PmdCameraConfig) -> Result<PmdCamera, String> {
        match load_range_config(&config.sensor)? {
            RangeSensorConfig::Pmd(c) => {
                PmdCamera::new(c).map_err(|e| format!("{}: {e}", config.sensor))
            }
            RangeSensorConfig::LaserTilt(_) => Err(format!(
                "{} describes a laser scanner; pmd-camera needs a Pmd(...) file",
                config.sensor
            )),
        }
    }

    /// The flange pose now: from the newest robot state, or the configured fixed pose;
    /// `Ok(None)` while a connected robot has not sent its first state (a start-up wait, not a
    /// fault).
    fn flange(&mut self) -> Result<Option<Isometry3<f64>>, String> {
        if self.ports.robot.is_connected() {
            let Some(state) = self.ports.robot.read().value().copied() else {
                return Ok(None);
            };
            let mount = self.mount.as_ref().ok_or("not configured")?;
            mount
                .flange_pose(&state.position)
                .map(Some)
                .ok_or_else(|| "robot state with non-finite joint positions".to_string())
        } else {
            self.fixed_flange
                .map(Some)
                .ok_or_else(|| "`robot` is unconnected and no `flange` pose is configured".into())
        }
    }
}

impl Component for PmdCameraComponent {
    const TYPE: &'static str = "pmd-camera";
    const SUMMARY: &'static str = "simulated PMD time-of-flight camera on the robot flange, frames optionally fused along a motion";
    type Config = PmdCameraConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["trigger".into()],
            timeout_ms: Some(200.0),
        }
    }

    fn check_config(c: &PmdCameraConfig) -> Result<(), ConfigError> {
        check_paths(&c.scene, &c.sensor)?;
        if let Some(f) = &c.flange {
            f.to_isometry("flange").map_err(|e| match e {
                kiste_scene::SceneError::Invalid { field, reason } => {
                    ConfigError::new(field, reason)
                }
                other => ConfigError::new("flange", other.to_string()),
            })?;
        }
        if c.fuse_frames == 0 || c.fuse_frames > 64 {
            return Err(ConfigError::new("fuse_frames", "must be in 1..=64"));
        }
        Ok(())
    }

    fn new(ports: &mut Ports, config: PmdCameraConfig) -> Result<Self, ComponentError> {
        let frames = config.fuse_frames.clamp(1, 64);
        let max_points = Self::build(&config)
            .map(|c| (c.config().width * c.config().height) as usize * frames)
            .unwrap_or(FALLBACK_MAX_POINTS);
        Ok(PmdCameraComponent {
            ports: SensorPorts::declare(ports, max_points)?,
            config,
            camera: None,
            world: None,
            mount: None,
            fixed_flange: None,
            pending: Vec::new(),
            pending_dropped: 0,
            sensor_id: 0,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let camera = Self::build(&self.config).map_err(ComponentError::new)?;
        let world = WorldCopy::load(&self.config.scene)?;
        self.fixed_flange = match &self.config.flange {
            Some(f) => Some(
                f.to_isometry("flange")
                    .map_err(|e| ComponentError::new(e.to_string()))?,
            ),
            None => None,
        };
        if !self.ports.robot.is_connected() && self.fixed_flange.is_none() {
            return Err(ComponentError::new(
                "pmd-camera: connect `robot` or configure a fixed `flange` pose",
            ));
        }
        self.mount = Some(RobotMount::for_scene(world.scene()).map_err(ComponentError::new)?);
        self.sensor_id = sensor_id_hash(&camera.config().id);
        self.pending = Vec::with_capacity(self.config.fuse_frames);
        self.camera = Some(camera);
        self.world = Some(world);
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.ports.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        // A fused series, once started, takes one frame per update until complete. Every
        // trigger is taken, the ones within a series too (one frame per trigger when only
        // triggers wake the camera; left in the queue, a series' trigger started the next).
        let due = self.ports.due();
        if self.pending.is_empty() && !due {
            return Ok(());
        }
        let flange = match self.flange() {
            Ok(Some(f)) => f,
            Ok(None) => {
                tracing::debug!("pmd frame deferred: no robot state yet");
                return Ok(());
            }
            Err(e) => {
                self.pending.clear();
                self.pending_dropped = 0;
                self.ports.fault(
                    SensorFaultKind::AcquisitionFailed,
                    u32::MAX,
                    &format!("pmd frame skipped: {e}"),
                    cx.now_ns,
                );
                return Ok(());
            }
        };
        let (Some(camera), Some(world)) = (self.camera.as_mut(), self.world.as_mut()) else {
            return Err(ComponentError::new("update before configure"));
        };
        world.refresh(&mut self.ports, cx.now_ns);
        let frame_index = self.pending.len() as u32;
        match camera.capture_cloud(world.scene(), &flange) {
            Ok(cloud) => {
                let pixels = (camera.config().width * camera.config().height) as usize;
                self.pending_dropped += pixels.saturating_sub(cloud.len()) as u64;
                self.pending.push(cloud);
            }
            Err(e) => {
                self.pending.clear();
                self.pending_dropped = 0;
                self.ports.fault(
                    SensorFaultKind::AcquisitionFailed,
                    frame_index,
                    &format!("pmd frame failed: {e}"),
                    cx.now_ns,
                );
                return Ok(());
            }
        }
        if self.pending.len() >= self.config.fuse_frames {
            let dropped = std::mem::take(&mut self.pending_dropped);
            if let Some(fused) = crate::cloud::fuse(self.pending.drain(..)) {
                self.ports.publish(
                    self.sensor_id,
                    &fused,
                    dropped,
                    kiste_realtime::time::monotonic_ns(),
                )?;
            }
        }
        Ok(())
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.camera = None;
        self.world = None;
        self.pending.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kiste_realtime::runner::describe;

    #[test]
    fn configs_are_checked_with_field_names() {
        let mut c = LaserScannerConfig::default();
        assert_eq!(
            LaserScannerComponent::check_config(&c).unwrap_err().field,
            "scene"
        );
        c.scene = "cell.ron".into();
        assert_eq!(
            LaserScannerComponent::check_config(&c).unwrap_err().field,
            "sensor"
        );
        let mut p = PmdCameraConfig {
            scene: "cell.ron".into(),
            sensor: "pmd.ron".into(),
            ..PmdCameraConfig::default()
        };
        assert!(PmdCameraComponent::check_config(&p).is_ok());
        p.fuse_frames = 0;
        assert_eq!(
            PmdCameraComponent::check_config(&p).unwrap_err().field,
            "fuse_frames"
        );
        p.fuse_frames = 2;
        p.flange = Some(PoseConfig {
            xyz: [f64::NAN, 0.0, 0.0],
            rpy: None,
            quat: None,
        });
        assert_eq!(
            PmdCameraComponent::check_config(&p).unwrap_err().field,
            "flange.xyz"
        );
    }

    #[test]
    fn both_sensors_describe_without_files_and_share_ports() {
        let l = describe::<LaserScannerComponent>();
        let p = describe::<PmdCameraComponent>();
        assert!(!l.summary.contains("describe failed"), "{}", l.summary);
        let names: Vec<&str> = l.ports.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["trigger", "world", "robot", "cloud", "faults"]);
        assert_eq!(l.ports, p.ports);
        assert!(
            l.ports
                .iter()
                .all(|p| p.name == "cloud" || p.name == "faults" || !p.required)
        );
    }
}
