//! The strategy's configuration as written in RON (`configs/strategy/default.ron`): which
//! candidates to drop, and the quality function's terms and weights.
//!
//! Every value is checked by [`StrategyConfig::validate`], whose errors name the field.

use kiste_collision_model::ToolConfig;
use kiste_realtime::ConfigError;
use kiste_scene::{PoseConfig, Side};
use serde::{Deserialize, Serialize};

/// Everything the strategy needs besides the grasp list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrategyConfig {
    /// The gripper's TCP (contact point, z axis out of the cup into the surface) in the
    /// flange (`tool0`) frame. The default is the scene's suction gripper: 25 cm along z.
    pub tool: PoseConfig,
    /// The configuration the IK solution is chosen nearest to (rad), typically the scan
    /// pose the robot starts every pick from.
    pub reference_joints: [f64; 6],
    /// Where the robot may grasp at all.
    pub workspace: WorkspaceConfig,
    /// Largest angle between a grasp's approach axis (its z) and `approach_direction`,
    /// radians; steeper grasps are dropped.
    pub max_approach_angle: f64,
    /// The preferred approach direction in the world (normalised on use); straight down by
    /// default, for a container open at the top.
    pub approach_direction: [f64; 3],
    /// The pre-grasp pose lies this far back along the approach axis (−z of the grasp), m.
    pub pre_grasp_distance: f64,
    /// Longest pre-grasp distance tried when the shorter ones (multiples of
    /// `pre_grasp_distance`, [`kiste_interfaces::picking::approach_distances`]) collide; 0 =
    /// only `pre_grasp_distance`. Match the planner's `max_approach_distance`. m.
    pub max_pre_grasp_distance: f64,
    /// Largest change of any joint between the pre-grasp and the grasp solution, radians:
    /// a larger one means the straight approach would cross a branch (a wrist flip).
    pub max_approach_joint_step: f64,
    /// Rotations about the approach axis tried for rotationally symmetric grippers (a
    /// suction cup: that many evenly spaced angles; a two-finger gripper: 0 and π only).
    /// The ranked candidate carries the rotated pose its `joints` reach.
    pub suction_yaw_samples: u32,
    /// When no untilted option passes, options with the gripper's axis tilted by this much
    /// (rad) from the grasp's approach axis are tried, in every rotation (0: never). A
    /// suction cup seals up to a few degrees off the face normal; the tilt lets the arm
    /// reach past a container wall. The approach-angle filter and term use the grasp's own
    /// axis.
    pub approach_tilt: f64,
    /// The container, for the position terms of the quality function. Replaced by the
    /// cell file's container when `cell` is given.
    pub container: ContainerShape,
    /// A cell file (`configs/cells/*.ron`) to take the container's shape from; its pose
    /// comes from each grasp list (the localised container).
    pub cell: Option<String>,
    /// The quality function: a weighted sum of terms, each in [0, 1] (1 = best).
    pub quality: Vec<QualityTerm>,
    /// At most this many candidates are published (the best ones).
    pub max_candidates: usize,
    /// Check candidates against the collision snapshot (when one is connected and new
    /// enough).
    pub collision: CollisionConfig,
}

impl Default for StrategyConfig {
    fn default() -> Self {
        StrategyConfig {
            tool: PoseConfig::from_xyz([0.0, 0.0, 0.25]),
            reference_joints: [0.0, -1.3, 1.6, 0.0, 1.3, 0.0],
            workspace: WorkspaceConfig::default(),
            max_approach_angle: 0.7,
            approach_direction: [0.0, 0.0, -1.0],
            pre_grasp_distance: 0.15,
            max_pre_grasp_distance: 0.0,
            max_approach_joint_step: 0.8,
            suction_yaw_samples: 12,
            approach_tilt: 0.0,
            container: ContainerShape::default(),
            cell: None,
            quality: default_quality(),
            max_candidates: 64,
            collision: CollisionConfig::default(),
        }
    }
}

/// The default quality function: top layers first, away from the walls, good fits.
pub fn default_quality() -> Vec<QualityTerm> {
    vec![
        QualityTerm {
            term: Term::Height,
            weight: 3.0,
        },
        QualityTerm {
            term: Term::WallDistance { saturation: 0.25 },
            weight: 1.0,
        },
        QualityTerm {
            term: Term::FittingError { max: 5.0e-5 },
            weight: 1.0,
        },
        QualityTerm {
            term: Term::ApproachAngle,
            weight: 0.5,
        },
        QualityTerm {
            term: Term::JointDistance { saturation: 3.0 },
            weight: 0.3,
        },
    ]
}

/// The reachable region: horizontal distances from the robot base's vertical axis (where the
/// cell's `robot_base.pose` puts it), heights in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorkspaceConfig {
    /// Smallest horizontal distance of the grasp from the base's z axis, m.
    pub min_reach: f64,
    /// Largest horizontal distance of the grasp from the base's z axis, m.
    pub max_reach: f64,
    /// Lowest grasp height, m.
    pub min_z: f64,
    /// Highest grasp height, m.
    pub max_z: f64,
}

impl Default for WorkspaceConfig {
    fn default() -> Self {
        WorkspaceConfig {
            min_reach: 0.6,
            max_reach: 3.0,
            min_z: -0.2,
            max_z: 2.5,
        }
    }
}

/// The container's shape (its pose arrives with every grasp list).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContainerShape {
    /// Inner size (x depth, y width, z height), m.
    pub inner_size: [f64; 3],
    /// Thickness of walls and bottom, m (the container frame is at the outer bottom face).
    pub wall_thickness: f64,
    /// The open side.
    pub open_side: Side,
}

impl Default for ContainerShape {
    fn default() -> Self {
        ContainerShape {
            inner_size: [1.2, 1.5, 1.2],
            wall_thickness: 0.02,
            open_side: Side::Top,
        }
    }
}

/// One term of the quality function and its weight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QualityTerm {
    /// What is measured.
    pub term: Term,
    /// Its weight (any finite value; negative weights penalise the term).
    pub weight: f64,
}

/// The measurable qualities of a grasp, each mapped to [0, 1] with 1 the preferred end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Term {
    /// Height of the grasp above the container's inner floor over the inner height:
    /// the top of the pile first.
    Height,
    /// Distance from the nearest side wall (not the open side nor the face opposite it),
    /// `min(d / saturation, 1)`: grasps away from the walls leave room for the gripper.
    WallDistance {
        /// Distance (m) from which on the term is 1.
        saturation: f64,
    },
    /// `1 − min(mse / max, 1)` of vision's fitting error (m²).
    FittingError {
        /// Error (m²) at which the term reaches 0.
        max: f64,
    },
    /// `1 − angle / max_approach_angle` between the approach axis and the preferred
    /// direction.
    ApproachAngle,
    /// `1 − min(d / saturation, 1)` of the distance to the container's opening plane:
    /// grasps near the opening are quick and safe to leave by.
    OpeningDistance {
        /// Distance (m) at which the term reaches 0.
        saturation: f64,
    },
    /// Vision's coverage (share of the contact model over scan points).
    Coverage,
    /// `1 − min(‖q − reference‖ / saturation, 1)`: short moves from the reference
    /// configuration.
    JointDistance {
        /// Joint-space distance (rad) at which the term reaches 0.
        saturation: f64,
    },
}

impl Term {
    /// A short name for logs and reports.
    pub fn name(&self) -> &'static str {
        match self {
            Term::Height => "height",
            Term::WallDistance { .. } => "wall_distance",
            Term::FittingError { .. } => "fitting_error",
            Term::ApproachAngle => "approach_angle",
            Term::OpeningDistance { .. } => "opening_distance",
            Term::Coverage => "coverage",
            Term::JointDistance { .. } => "joint_distance",
        }
    }
}

/// The collision filter's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollisionConfig {
    /// Drop candidates whose grasp or pre-grasp configuration collides (needs `cell` and a
    /// connected `snapshot`).
    pub enabled: bool,
    /// The cup may touch the grasped surface: at the grasp, the gripper is shortened by
    /// this much at its tip for the check, m (more than the snapshot boxes' margin).
    pub tool_tip_clearance: f64,
    /// Every robot and gripper primitive is grown by this for the checks, m.
    pub padding: f64,
    /// At the grasp, contents boxes touching a zone around the cup (the cup's radius plus
    /// 5 mm sideways, this far above and below the TCP) are no obstacle for the gripper: the
    /// grasped surface's own snapshot boxes reach above it on a tilted face and by the scan
    /// noise plus the box margin; m, 0 = no zone. The planner checks the approach with every
    /// box that is not the grasped parcel's own.
    pub grasp_zone: f64,
    /// The gripper body checked (kiste-collision-model's `ToolConfig`); its `tcp` must be
    /// `tool`.
    pub gripper: ToolConfig,
    /// How long to wait for a snapshot of the grasp list's cloud before ranking without
    /// the collision filter, s.
    pub snapshot_wait: f64,
}

impl Default for CollisionConfig {
    fn default() -> Self {
        CollisionConfig {
            enabled: true,
            tool_tip_clearance: 0.03,
            padding: 0.0,
            grasp_zone: 0.0,
            gripper: ToolConfig::default(),
            snapshot_wait: 2.0,
        }
    }
}

fn finite(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ConfigError::new(field, format!("must be finite, not {v}")))
    }
}

fn positive(field: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::new(
            field,
            format!("must be finite and > 0, not {v}"),
        ))
    }
}

impl StrategyConfig {
    /// Checks every value; the error names the field (`workspace.max_reach`,
    /// `quality[2].term.saturation`, ...).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.tool
            .to_isometry("tool")
            .map_err(|e| ConfigError::new("tool", e.to_string()))?;
        for (i, v) in self.reference_joints.iter().enumerate() {
            finite(&format!("reference_joints[{i}]"), *v)?;
        }
        let w = &self.workspace;
        finite("workspace.min_reach", w.min_reach)?;
        positive("workspace.max_reach", w.max_reach)?;
        if w.min_reach < 0.0 || w.min_reach >= w.max_reach {
            return Err(ConfigError::new(
                "workspace.min_reach",
                "must be >= 0 and below workspace.max_reach",
            ));
        }
        finite("workspace.min_z", w.min_z)?;
        finite("workspace.max_z", w.max_z)?;
        if w.min_z >= w.max_z {
            return Err(ConfigError::new(
                "workspace.min_z",
                "must be below workspace.max_z",
            ));
        }
        let a = positive("max_approach_angle", self.max_approach_angle)?;
        if a > std::f64::consts::PI {
            return Err(ConfigError::new("max_approach_angle", "must be <= π"));
        }
        let d = self.approach_direction;
        for (i, v) in d.iter().enumerate() {
            finite(&format!("approach_direction[{i}]"), *v)?;
        }
        if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < 1e-9 {
            return Err(ConfigError::new(
                "approach_direction",
                "must not be the zero vector",
            ));
        }
        finite("pre_grasp_distance", self.pre_grasp_distance)?;
        if self.pre_grasp_distance < 0.0 {
            return Err(ConfigError::new("pre_grasp_distance", "must be >= 0"));
        }
        finite("max_pre_grasp_distance", self.max_pre_grasp_distance)?;
        if self.max_pre_grasp_distance < 0.0 {
            return Err(ConfigError::new("max_pre_grasp_distance", "must be >= 0"));
        }
        positive("max_approach_joint_step", self.max_approach_joint_step)?;
        finite("approach_tilt", self.approach_tilt)?;
        if !(0.0..=0.5).contains(&self.approach_tilt) {
            return Err(ConfigError::new("approach_tilt", "must be in 0..=0.5 rad"));
        }
        if !(1..=360).contains(&self.suction_yaw_samples) {
            return Err(ConfigError::new(
                "suction_yaw_samples",
                "must be in 1..=360",
            ));
        }
        let c = &self.container;
        for (i, v) in c.inner_size.iter().enumerate() {
            positive(&format!("container.inner_size[{i}]"), *v)?;
        }
        finite("container.wall_thickness", c.wall_thickness)?;
        if c.wall_thickness < 0.0 {
            return Err(ConfigError::new("container.wall_thickness", "must be >= 0"));
        }
        if self.cell.as_deref().is_some_and(|p| p.trim().is_empty()) {
            return Err(ConfigError::new("cell", "must name a cell file"));
        }
        if self.quality.is_empty() {
            return Err(ConfigError::new(
                "quality",
                "give at least one term (e.g. (term: Height, weight: 1.0))",
            ));
        }
        for (i, q) in self.quality.iter().enumerate() {
            finite(&format!("quality[{i}].weight"), q.weight)?;
            let field = format!("quality[{i}].term");
            match q.term {
                Term::WallDistance { saturation }
                | Term::OpeningDistance { saturation }
                | Term::JointDistance { saturation } => {
                    positive(&format!("{field}.saturation"), saturation)?;
                }
                Term::FittingError { max } => {
                    positive(&format!("{field}.max"), max)?;
                }
                Term::Height | Term::ApproachAngle | Term::Coverage => {}
            }
        }
        if self.quality.iter().all(|q| q.weight == 0.0) {
            return Err(ConfigError::new(
                "quality",
                "every weight is 0: the ranking would be arbitrary",
            ));
        }
        if !(1..=100_000).contains(&self.max_candidates) {
            return Err(ConfigError::new("max_candidates", "must be in 1..=100000"));
        }
        let k = &self.collision;
        finite("collision.tool_tip_clearance", k.tool_tip_clearance)?;
        if k.tool_tip_clearance < 0.0 {
            return Err(ConfigError::new(
                "collision.tool_tip_clearance",
                "must be >= 0",
            ));
        }
        finite("collision.grasp_zone", k.grasp_zone)?;
        if k.grasp_zone < 0.0 {
            return Err(ConfigError::new("collision.grasp_zone", "must be >= 0"));
        }
        finite("collision.padding", k.padding)?;
        if k.padding < 0.0 {
            return Err(ConfigError::new("collision.padding", "must be >= 0"));
        }
        let gripper = k
            .gripper
            .build("collision.gripper")
            .map_err(|e| ConfigError::new("collision.gripper", e.to_string()))?;
        let tool = self
            .tool
            .to_isometry("tool")
            .map_err(|e| ConfigError::new("tool", e.to_string()))?;
        let tcp = gripper.tcp();
        if (tcp.translation.vector - tool.translation.vector).norm() > 1e-9
            || tcp.rotation.angle_to(&tool.rotation) > 1e-9
        {
            return Err(ConfigError::new(
                "collision.gripper.tcp",
                "must equal `tool` (the TCP the grasps are solved for)",
            ));
        }
        finite("collision.snapshot_wait", k.snapshot_wait)?;
        if k.snapshot_wait < 0.0 {
            return Err(ConfigError::new("collision.snapshot_wait", "must be >= 0"));
        }
        Ok(())
    }

    /// Parses a RON text (strict: unknown fields are errors) and validates it.
    pub fn from_ron_str(text: &str) -> Result<Self, String> {
        let c: StrategyConfig = ron::from_str(text).map_err(|e| e.to_string())?;
        c.validate().map_err(|e| e.to_string())?;
        Ok(c)
    }
}
