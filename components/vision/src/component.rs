//! The `vision` component: every new cloud on `cloud` becomes one grasp list on `grasps`
//! and the container's contents on `clipped` (reference section 3.4.2, the first stage of
//! the pick cycle; see `kiste_interfaces::picking`).
//!
//! The work is [`VisionPipeline::process`]: localise the container (from the cell's nominal
//! pose, a configured pose, or globally), clip, check for an empty container, search suction
//! grasps in the contents. The header of the grasp list always says what happened
//! (`status` Ok / EmptyContainer / NotLocalised / BadCloud), so a bad cloud is answered
//! like a good one, with a status and no candidates, never with a panic or silence.
//!
//! Ports:
//!
//! | port | direction | type |
//! |---|---|---|
//! | `cloud` | input | `PointCloudHeader` + `[PointXYZ]` (world or sensor frame) |
//! | `grasps` | output | `GraspListHeader` + `[GraspCandidate]`, best first |
//! | `clipped` | output | `PointCloudHeader` + `[PointXYZ]` (world frame), the contents |
//!
//! ```
//! use kiste_vision::component::{VisionComponent, VisionConfig};
//! use kiste_realtime::Component;
//! let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
//! let mut c = VisionConfig {
//!     cell: Some(format!("{root}/configs/cells/reference-cell.ron")),
//!     gripper: format!("{root}/configs/grippers/suction-cup-60.ron"),
//!     ..VisionConfig::default()
//! };
//! assert!(VisionComponent::check_config(&c).is_ok());
//! c.max_candidates = 0;
//! assert_eq!(VisionComponent::check_config(&c).unwrap_err().field, "max_candidates");
//! // The files are read too: a wrong path names its field.
//! c.max_candidates = 50;
//! c.gripper = "no/such/gripper.ron".into();
//! assert_eq!(VisionComponent::check_config(&c).unwrap_err().field, "gripper");
//! ```

use std::path::Path;

use kiste_interfaces::picking::{GraspCandidate, GraspKind, GraspListHeader, VisionStatus};
use kiste_interfaces::{Frame, PointCloudHeader, PointXYZ, Pose};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Ports, Read, SliceInput, SliceOutput,
};
use kiste_scene::PoseConfig;
use kiste_scene::component::{pose_from_msg, pose_to_msg};
use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use crate::container::{CellContainer, ContainerConfig, LocaliseParams, VisionExtras};
use crate::error::VisionError;
use crate::pipeline::{Status, VisionOutcome, VisionPipeline};
use crate::suction::SuctionGripper;

/// Where localisation starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum InitialGuess {
    /// The cell file's nominal container pose (needs `cell`).
    CellPose,
    /// This container pose (cell convention: centre of the outer bottom face, x from the
    /// front to the back, z up).
    Pose(PoseConfig),
    /// No guess: global initialisation from the scan's dominant planes alone.
    Global,
}

/// Configuration of the `vision` component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionConfig {
    /// A cell file (`configs/cells/*.ron`): its container is localised. Exactly one of
    /// `cell` and `container`.
    pub cell: Option<String>,
    /// A container description (`configs/containers/*.ron`, vision frame). Exactly one of
    /// `cell` and `container`.
    pub container: Option<String>,
    /// Where localisation starts.
    pub initial_guess: InitialGuess,
    /// The suction gripper (`configs/grippers/suction-*.ron`).
    pub gripper: String,
    /// Grasp fits per scan (overrides the gripper's `search.guesses`).
    pub tries: Option<usize>,
    /// Seed of the grasp search; each cloud uses `seed + cloud sequence`.
    pub seed: u64,
    /// A container with fewer clipped points above its floor is empty (overrides the
    /// container's `empty.min_points`; with `cell`, default 200).
    pub empty_min_points: Option<usize>,
    /// At most this many candidates per grasp list.
    pub max_candidates: usize,
    /// The `clipped` cloud is thinned to at most this many points.
    pub max_clipped_points: usize,
    /// Fewer finite points make a `BadCloud`.
    pub min_points: usize,
    /// Neighbours of the PCA normals.
    pub normal_neighbours: usize,
    /// Normals face this world point; `None`: the cloud's sensor position (or, if the
    /// header carries the identity, a point above the container).
    pub viewpoint: Option<[f64; 3]>,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// The localisation cloud is thinned to one centroid per cube of this edge (m); 0
    /// keeps every point.
    pub localise_voxel: f64,
    /// A fit from the guess explaining less than this share of the rim model is retried
    /// without the guess (the better one is kept); 0 never retries.
    pub global_retry_below: f64,
    /// The container is not localised in the clouds but stands at `initial_guess` (a
    /// `CellPose` or `Pose`): for a sensor that does not see the container's rim, such as
    /// the PMD camera on the flange looking into it, where a fit to the inner walls alone
    /// is ambiguous (measured: a fit explaining 13 % of the model put the reference
    /// container 0.8 m off). The clouds are clipped and searched there.
    pub fixed_container: bool,
    /// Localisation parameters. The default is the library's with one refined hypothesis,
    /// every third model point in the fine stages and two hypotheses into ICP: about half
    /// the time, the same accuracy on the reference cell's scans from the nominal pose.
    pub localise: LocaliseParams,
}

/// The component's default localisation parameters (see [`VisionConfig::localise`]).
pub fn fast_localise_params() -> LocaliseParams {
    LocaliseParams {
        refine_best: 1,
        model_step: 3,
        icp_hypotheses: 2,
        ..LocaliseParams::default()
    }
}

impl Default for VisionConfig {
    /// The reference cell with the 60 mm suction cup.
    fn default() -> Self {
        VisionConfig {
            cell: Some("configs/cells/reference-cell.ron".into()),
            container: None,
            initial_guess: InitialGuess::CellPose,
            gripper: "configs/grippers/suction-cup-60.ron".into(),
            tries: Some(300),
            seed: 1,
            empty_min_points: None,
            max_candidates: 50,
            max_clipped_points: 200_000,
            min_points: 500,
            normal_neighbours: 12,
            viewpoint: None,
            threads: 0,
            localise_voxel: 0.012,
            global_retry_below: 0.6,
            fixed_container: false,
            localise: fast_localise_params(),
        }
    }
}

/// Field-level checks of a config (no files read).
fn check_values(c: &VisionConfig) -> Result<(), ConfigError> {
    match (&c.cell, &c.container) {
        (Some(_), Some(_)) => {
            return Err(ConfigError::new(
                "container",
                "give either `cell` or `container`, not both",
            ));
        }
        (None, None) => {
            return Err(ConfigError::new(
                "cell",
                "give a cell file (`cell`) or a container description (`container`)",
            ));
        }
        (Some(p), None) if p.trim().is_empty() => {
            return Err(ConfigError::new("cell", "empty path"));
        }
        (None, Some(p)) if p.trim().is_empty() => {
            return Err(ConfigError::new("container", "empty path"));
        }
        _ => {}
    }
    match &c.initial_guess {
        InitialGuess::CellPose if c.cell.is_none() => {
            return Err(ConfigError::new(
                "initial_guess",
                "CellPose needs `cell`; give Pose((xyz: ..)) or Global with `container`",
            ));
        }
        InitialGuess::Pose(p) => {
            p.to_isometry("initial_guess")
                .map_err(|e| ConfigError::new("initial_guess", e.to_string()))?;
        }
        _ => {}
    }
    if c.gripper.trim().is_empty() {
        return Err(ConfigError::new("gripper", "empty path"));
    }
    if c.tries == Some(0) {
        return Err(ConfigError::new("tries", "must be at least 1"));
    }
    if c.max_candidates == 0 {
        return Err(ConfigError::new("max_candidates", "must be at least 1"));
    }
    if c.max_clipped_points == 0 {
        return Err(ConfigError::new("max_clipped_points", "must be at least 1"));
    }
    if c.min_points < 10 {
        return Err(ConfigError::new("min_points", "must be at least 10"));
    }
    if !(3..=100).contains(&c.normal_neighbours) {
        return Err(ConfigError::new("normal_neighbours", "must lie in 3..=100"));
    }
    if !(c.localise_voxel.is_finite() && (0.0..=0.05).contains(&c.localise_voxel)) {
        return Err(ConfigError::new("localise_voxel", "must lie in 0..=0.05 m"));
    }
    if !(0.0..=1.0).contains(&c.global_retry_below) {
        return Err(ConfigError::new("global_retry_below", "must lie in 0..=1"));
    }
    if c.fixed_container && c.initial_guess == InitialGuess::Global {
        return Err(ConfigError::new(
            "fixed_container",
            "needs an initial_guess to stand at (CellPose or Pose), not Global",
        ));
    }
    if let Some(v) = c.viewpoint
        && let Some(i) = v.iter().position(|x| !x.is_finite())
    {
        return Err(ConfigError::new(
            "viewpoint",
            format!("element {i} is not a finite number"),
        ));
    }
    check_localise(&c.localise)
}

fn check_localise(p: &LocaliseParams) -> Result<(), ConfigError> {
    let bad = |field: &str, why: &str| Err(ConfigError::new(format!("localise.{field}"), why));
    if p.stages.is_empty() {
        return bad("stages", "needs at least one ICP stage");
    }
    for (name, v) in [
        ("prescore_distance", p.prescore_distance),
        ("normal_tolerance", p.normal_tolerance),
        ("plane_band", p.plane_band),
        ("bin", p.bin),
        ("guess_radius", p.guess_radius),
        ("guess_max_yaw_error", p.guess_max_yaw_error),
        ("inlier_distance", p.inlier_distance),
        ("inlier_plane_distance", p.inlier_plane_distance),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return bad(name, "must be finite and > 0");
        }
    }
    if p.bin < 1e-3 {
        return bad("bin", "must be at least 1 mm");
    }
    if !(0.0..=1.0).contains(&p.min_inlier_fraction) {
        return bad("min_inlier_fraction", "must lie in 0..=1");
    }
    for (i, s) in p.stages.iter().enumerate() {
        let r = &s.rejection;
        if !(r.max_distance.is_finite() && r.max_distance > 0.0) {
            return Err(ConfigError::new(
                format!("localise.stages[{i}].rejection.max_distance"),
                "must be finite and > 0",
            ));
        }
        if !(r.keep_fraction > 0.0 && r.keep_fraction <= 1.0) {
            return Err(ConfigError::new(
                format!("localise.stages[{i}].rejection.keep_fraction"),
                "must lie in (0, 1]",
            ));
        }
    }
    Ok(())
}

fn vision_error(field: &str, e: VisionError) -> ConfigError {
    match e {
        VisionError::InvalidConfig {
            source,
            field: f,
            reason,
        } => ConfigError::new(field.to_string(), format!("{source}: `{f}`: {reason}")),
        other => ConfigError::new(field, other.to_string()),
    }
}

impl VisionConfig {
    /// Reads the files the config names and builds the pipeline; errors name the field
    /// whose file is at fault.
    pub fn build(&self) -> Result<VisionPipeline, ConfigError> {
        check_values(self)?;
        let mut gripper = SuctionGripper::load(Path::new(&self.gripper))
            .map_err(|e| vision_error("gripper", e))?;
        if let Some(n) = self.tries {
            gripper.search.guesses = n;
        }
        let (container, vision_in_cell, nominal): (ContainerConfig, _, _) =
            match (&self.cell, &self.container) {
                (Some(cell), _) => {
                    let mut extras = VisionExtras::default();
                    if let Some(n) = self.empty_min_points {
                        extras.empty.min_points = n;
                    }
                    let c = CellContainer::load(Path::new(cell), &extras)
                        .map_err(|e| vision_error("cell", e))?;
                    (c.config.clone(), Some(c.vision_in_cell), Some(c.nominal))
                }
                (None, Some(path)) => {
                    let mut c = ContainerConfig::load(Path::new(path))
                        .map_err(|e| vision_error("container", e))?;
                    if let Some(n) = self.empty_min_points {
                        c.empty.min_points = n;
                    }
                    (c, None, None)
                }
                (None, None) => unreachable!("check_values refuses this"),
            };
        let vision_in_cell = vision_in_cell.unwrap_or_else(|| container.vision_in_cell());
        let guess = match &self.initial_guess {
            InitialGuess::CellPose => nominal.map(|n| n * vision_in_cell),
            InitialGuess::Pose(p) => Some(
                p.to_isometry("initial_guess")
                    .map_err(|e| ConfigError::new("initial_guess", e.to_string()))?
                    * vision_in_cell,
            ),
            InitialGuess::Global => None,
        };
        let mut pipeline = VisionPipeline::new(container, guess).with_cell_frame(vision_in_cell);
        pipeline.localise = self.localise.clone();
        pipeline.localise.threads = self.threads;
        pipeline.gripper = gripper;
        pipeline.min_points = self.min_points;
        pipeline.normal_neighbours = self.normal_neighbours;
        pipeline.max_candidates = self.max_candidates;
        pipeline.max_clipped_points = self.max_clipped_points;
        pipeline.viewpoint = self.viewpoint.map(Point3::from);
        pipeline.threads = self.threads;
        pipeline.localise_voxel = self.localise_voxel;
        pipeline.global_retry_below = self.global_retry_below;
        pipeline.fixed_container = self.fixed_container;
        Ok(pipeline)
    }
}

/// The wire status of a pipeline status.
pub fn wire_status(s: Status) -> VisionStatus {
    match s {
        Status::Ok => VisionStatus::Ok,
        Status::EmptyContainer => VisionStatus::EmptyContainer,
        Status::NotLocalised => VisionStatus::NotLocalised,
        Status::BadCloud => VisionStatus::BadCloud,
    }
}

/// The grasp list header and candidates of an outcome, for the cloud `cloud`.
pub fn grasp_list(
    outcome: &VisionOutcome,
    cloud: &PointCloudHeader,
    now_ns: u64,
) -> (GraspListHeader, Vec<GraspCandidate>) {
    let candidates: Vec<GraspCandidate> = outcome
        .candidates
        .iter()
        .enumerate()
        .map(|(i, c)| GraspCandidate {
            id: i as u32,
            kind: GraspKind::Suction as u32,
            pose: pose_to_msg(&c.pose),
            mse_m2: c.fitting_error,
            coverage: c.coverage,
            ..GraspCandidate::default()
        })
        .collect();
    let header = GraspListHeader {
        stamp_ns: now_ns,
        cloud_stamp_ns: cloud.stamp_ns,
        cloud_sequence: cloud.sequence,
        status: wire_status(outcome.status) as u32,
        candidates: candidates.len() as u32,
        tries: outcome.tries as u32,
        accepted: outcome.accepted as u32,
        container_pose: outcome
            .container_pose
            .map(|p| pose_to_msg(&p))
            .unwrap_or(Pose::IDENTITY),
        container_rms_m: outcome.rms,
        clipped_points: outcome.clipped_total as u64,
        compute_s: outcome.compute_s,
    };
    (header, candidates)
}

/// A cloud in the world frame and the position of the sensor that took it (if known).
pub type WorldCloud = (Vec<Point3<f32>>, Option<Point3<f64>>);

/// The world-frame points of a cloud sample and the sensor position, or why not.
pub fn world_points(header: &PointCloudHeader, data: &[PointXYZ]) -> Result<WorldCloud, String> {
    let sensor_pose = pose_from_msg(&header.sensor_pose);
    let to_world: Option<Isometry3<f64>> = if header.frame == Frame::World as u32 {
        None
    } else if header.frame == Frame::Sensor as u32 {
        Some(
            sensor_pose
                .ok_or_else(|| "sensor-frame cloud with an invalid sensor pose".to_string())?,
        )
    } else {
        return Err(format!("unknown frame {}", header.frame));
    };
    let points = data
        .iter()
        .map(|p| {
            let q = Point3::new(p.x, p.y, p.z);
            match &to_world {
                Some(t) if q.iter().all(|v| v.is_finite()) => (t * q.cast::<f64>()).cast(),
                _ => q,
            }
        })
        .collect();
    // The identity is what sources without a known sensor (replays) send.
    let sensor = sensor_pose
        .filter(|p| *p != Isometry3::identity())
        .map(|p| Point3::from(p.translation.vector));
    Ok((points, sensor))
}

/// The `vision` component (see the module documentation).
pub struct VisionComponent {
    config: VisionConfig,
    pipeline: Option<VisionPipeline>,
    cloud: SliceInput<PointCloudHeader, PointXYZ>,
    grasps: SliceOutput<GraspListHeader, GraspCandidate>,
    clipped: SliceOutput<PointCloudHeader, PointXYZ>,
}

impl Component for VisionComponent {
    const TYPE: &'static str = "vision";
    const SUMMARY: &'static str = "localises the container in every cloud, clips its contents and finds suction grasps (grasp list with status, clipped cloud)";
    type Config = VisionConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["cloud".into()],
            timeout_ms: None,
        }
    }

    /// Checks the values and reads the files the config names (cell or container, gripper),
    /// so a wrong path or a broken file is reported by `kiste validate`, naming the field.
    fn check_config(c: &VisionConfig) -> Result<(), ConfigError> {
        c.build().map(|_| ())
    }

    fn new(ports: &mut Ports, config: VisionConfig) -> Result<Self, ComponentError> {
        Ok(VisionComponent {
            cloud: ports.slice_input("cloud")?,
            grasps: ports.slice_output("grasps", config.max_candidates)?,
            clipped: ports.slice_output("clipped", config.max_clipped_points.min(300_000))?,
            config,
            pipeline: None,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let pipeline = self
            .config
            .build()
            .map_err(|e| ComponentError::new(e.to_string()))?;
        tracing::info!(
            container = %pipeline.container.name,
            guess = pipeline.guess.is_some(),
            gripper = %pipeline.gripper.name,
            tries = pipeline.gripper.search.guesses,
            "vision configured"
        );
        self.pipeline = Some(pipeline);
        Ok(())
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.grasps.update_connections();
        self.clipped.update_connections();
        Ok(())
    }

    /// Answers every cloud that arrived (on a `Buffer` connection several may wait; at
    /// most [`MAX_CLOUDS_PER_UPDATE`] per call, the rest on the next wake-up).
    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        for _ in 0..MAX_CLOUDS_PER_UPDATE {
            if !self.answer_next(cx)? {
                break;
            }
        }
        Ok(())
    }
}

/// Clouds answered per `update` call at most, so commands are served between bursts.
pub const MAX_CLOUDS_PER_UPDATE: usize = 4;

impl VisionComponent {
    /// Processes the next unread cloud, if any, and writes its grasp list (and clipped
    /// cloud); `Ok(false)` when there was none.
    fn answer_next(&mut self, cx: &Context) -> Result<bool, ComponentError> {
        let VisionComponent {
            config,
            pipeline,
            cloud,
            grasps,
            clipped,
        } = self;
        let Some(pipeline) = pipeline else {
            return Err(ComponentError::new("vision: not configured"));
        };
        let Read::New(msg) = cloud.read() else {
            return Ok(false);
        };
        let header = *msg.header;
        let outcome = match world_points(&header, msg.data) {
            Ok((points, sensor)) => {
                pipeline.process(&points, sensor, config.seed.wrapping_add(header.sequence))
            }
            Err(why) => {
                let mut o = pipeline.process(&[], None, 0);
                o.message = Some(why);
                o
            }
        };
        match outcome.status {
            Status::Ok => tracing::info!(
                sequence = header.sequence,
                candidates = outcome.candidates.len(),
                clipped = outcome.clipped_total,
                rms_mm = outcome.rms * 1e3,
                ms = outcome.compute_s * 1e3,
                "grasps found"
            ),
            other => tracing::warn!(
                sequence = header.sequence,
                status = ?other,
                reason = outcome.message.as_deref().unwrap_or(""),
                "no grasps"
            ),
        }
        let (list, candidates) = grasp_list(&outcome, &header, cx.now_ns);
        grasps.write(list, &candidates)?;
        if outcome.container_pose.is_some() {
            let clipped_header = PointCloudHeader {
                stamp_ns: header.stamp_ns,
                sequence: header.sequence,
                sensor_id: header.sensor_id,
                frame: Frame::World as u32,
                sensor_pose: header.sensor_pose,
                dropped_points: (outcome.clipped_total - outcome.clipped.len()) as u64,
            };
            clipped.write_with(outcome.clipped.len(), |h, out| {
                *h = clipped_header;
                for (dst, p) in out.iter_mut().zip(&outcome.clipped) {
                    dst.write(PointXYZ::new(p.x, p.y, p.z));
                }
            })?;
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_checks_name_the_field() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        let ok = VisionConfig {
            cell: Some(format!("{root}/configs/cells/reference-cell.ron")),
            gripper: format!("{root}/configs/grippers/suction-cup-60.ron"),
            ..VisionConfig::default()
        };
        assert!(VisionComponent::check_config(&ok).is_ok());
        let field = |c: &VisionConfig| VisionComponent::check_config(c).unwrap_err().field;
        let mut c = ok.clone();
        c.container = Some(format!("{root}/configs/containers/reference-container.ron"));
        assert_eq!(field(&c), "container");
        c.cell = None;
        assert_eq!(field(&c), "initial_guess", "CellPose without a cell");
        c.initial_guess = InitialGuess::Global;
        assert!(VisionComponent::check_config(&c).is_ok());
        let mut c = ok.clone();
        c.fixed_container = true;
        assert!(VisionComponent::check_config(&c).is_ok());
        c.initial_guess = InitialGuess::Global;
        assert_eq!(field(&c), "fixed_container");
        let mut c = ok.clone();
        c.tries = Some(0);
        assert_eq!(field(&c), "tries");
        let mut c = ok.clone();
        c.viewpoint = Some([0.0, f64::NAN, 0.0]);
        assert_eq!(field(&c), "viewpoint");
        let mut c = ok.clone();
        c.localise.inlier_distance = -1.0;
        assert_eq!(field(&c), "localise.inlier_distance");
        let mut c = ok.clone();
        c.localise.stages[1].rejection.keep_fraction = 0.0;
        assert_eq!(field(&c), "localise.stages[1].rejection.keep_fraction");
        let mut c = ok.clone();
        c.cell = Some(format!("{root}/configs/grippers/suction-cup-60.ron"));
        assert_eq!(field(&c), "cell", "not a cell file");
        let mut c = ok.clone();
        c.gripper = format!("{root}/configs/grippers/two-finger-140.ron");
        assert_eq!(
            field(&c),
            "gripper",
            "the component searches suction grasps"
        );
        let mut c = ok;
        c.initial_guess = InitialGuess::Pose(PoseConfig {
            xyz: [2.0, 0.0, f64::INFINITY],
            rpy: None,
            quat: None,
        });
        assert_eq!(field(&c), "initial_guess");
    }

    #[test]
    fn ports_are_declared() {
        let d = kiste_realtime::runner::describe::<VisionComponent>();
        let names: Vec<&str> = d.ports.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["cloud", "grasps", "clipped"]);
    }

    #[test]
    fn sensor_frame_clouds_move_to_the_world() {
        let mut h = PointCloudHeader {
            frame: Frame::Sensor as u32,
            sensor_pose: pose_to_msg(&Isometry3::translation(1.0, 0.0, 2.9)),
            ..PointCloudHeader::default()
        };
        let data = [
            PointXYZ::new(0.0, 0.0, -1.0),
            PointXYZ::new(f32::NAN, 0.0, 0.0),
        ];
        let (p, sensor) = world_points(&h, &data).unwrap();
        assert!((p[0].z - 1.9).abs() < 1e-6 && (p[0].x - 1.0).abs() < 1e-6);
        assert!(p[1].x.is_nan(), "NaN stays NaN (dropped later)");
        assert_eq!(sensor, Some(Point3::new(1.0, 0.0, 2.9)));
        h.sensor_pose.qw = f64::NAN;
        assert!(world_points(&h, &data).is_err());
        h.frame = 7;
        assert!(world_points(&h, &data).unwrap_err().contains("frame 7"));
    }
}
