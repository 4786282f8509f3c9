//! The strategy itself (reference 3.4.2, "Strategie"): drop every candidate outside the
//! workspace, without an inverse-kinematics solution within the limits, too steep, or in
//! collision at the grasp or pre-grasp pose; rank the rest by the quality function.

use std::f64::consts::TAU;

use kiste_interfaces::Pose;
use kiste_interfaces::picking::{GraspCandidate, GraspKind, GraspListHeader, approach_distances};
use kiste_robot_model::{Joints, RobotModel};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

use crate::config::{ContainerShape, StrategyConfig, Term};

/// At most this many (rotation, IK branch) options are checked per candidate and tilt,
/// nearest to the reference configuration first: bounds the collision checks a candidate
/// can cost.
pub const MAX_OPTIONS: usize = 24;

/// The collision filter the strategy asks (implemented on the collision model's snapshot).
pub trait CollisionFilter {
    /// Why the robot at `q` is in collision (an obstacle's name), `None` if it is free.
    /// `at_grasp`: the configuration touches the grasped surface (the cup may touch it).
    fn collision(&self, q: &Joints, at_grasp: bool) -> Option<String>;
}

/// Why a candidate was dropped, in the order the checks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DropReason {
    /// A pose value is not finite or the quaternion is not of unit length.
    BadPose,
    /// `kind` is not a known [`GraspKind`].
    UnknownKind,
    /// The grasp lies outside the configured workspace.
    Workspace,
    /// The approach axis is too far from the preferred direction.
    ApproachAngle,
    /// No inverse-kinematics solution within the joint limits at the grasp.
    NoIk,
    /// No pre-grasp solution on the grasp's branch (none, or too far in joint space).
    PreGrasp,
    /// Every option collides at the pre-grasp pose.
    CollisionPreGrasp,
    /// Every option collides at the grasp pose.
    CollisionGrasp,
}

impl DropReason {
    /// Every reason, in check order.
    pub const ALL: [DropReason; 8] = [
        DropReason::BadPose,
        DropReason::UnknownKind,
        DropReason::Workspace,
        DropReason::ApproachAngle,
        DropReason::NoIk,
        DropReason::PreGrasp,
        DropReason::CollisionPreGrasp,
        DropReason::CollisionGrasp,
    ];

    /// A short name for logs and reports.
    pub fn name(self) -> &'static str {
        match self {
            DropReason::BadPose => "bad_pose",
            DropReason::UnknownKind => "unknown_kind",
            DropReason::Workspace => "workspace",
            DropReason::ApproachAngle => "approach_angle",
            DropReason::NoIk => "no_ik",
            DropReason::PreGrasp => "pre_grasp",
            DropReason::CollisionPreGrasp => "collision_pre_grasp",
            DropReason::CollisionGrasp => "collision_grasp",
        }
    }
}

/// How many candidates each check dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounts {
    counts: [u32; DropReason::ALL.len()],
    /// Candidates that passed but did not fit under `max_candidates`.
    pub over_limit: u32,
}

impl DropCounts {
    /// Candidates dropped for `reason`.
    pub fn get(&self, reason: DropReason) -> u32 {
        self.counts[reason as usize]
    }

    fn add(&mut self, reason: DropReason) {
        self.counts[reason as usize] += 1;
    }

    /// All candidates dropped by a check (not counting `over_limit`).
    pub fn total(&self) -> u32 {
        self.counts.iter().sum()
    }
}

impl std::fmt::Display for DropCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut first = true;
        for r in DropReason::ALL {
            let n = self.get(r);
            if n > 0 {
                write!(f, "{}{}: {n}", if first { "" } else { ", " }, r.name())?;
                first = false;
            }
        }
        if self.over_limit > 0 {
            write!(
                f,
                "{}over_limit: {}",
                if first { "" } else { ", " },
                self.over_limit
            )?;
            first = false;
        }
        if first {
            f.write_str("none")?;
        }
        Ok(())
    }
}

/// One candidate that passed every filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accepted {
    /// The candidate as published: `pose` possibly rotated about its approach axis (a
    /// symmetric gripper), `joints` the grasp configuration, `score` the quality.
    pub candidate: GraspCandidate,
    /// The pre-grasp configuration (on the grasp's branch).
    pub pre_grasp: Joints,
    /// The value of each quality term, in the configuration's order.
    pub terms: [f64; MAX_TERMS],
}

/// Quality terms evaluated per candidate (the config may list at most this many).
pub const MAX_TERMS: usize = 16;

/// The outcome of ranking one grasp list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ranking {
    /// Accepted candidates, best first (at most `max_candidates`).
    pub accepted: Vec<Accepted>,
    /// What was dropped and why.
    pub dropped: DropCounts,
    /// The list's container pose was unusable: the position terms were 0 for all.
    pub bad_container_pose: bool,
}

impl Ranking {
    /// The ranked candidates as published.
    pub fn candidates(&self) -> impl Iterator<Item = GraspCandidate> + '_ {
        self.accepted.iter().map(|a| a.candidate)
    }
}

/// The wire pose as an isometry, `None` if not finite or not a unit quaternion (±1e-3;
/// a nearly unit one is renormalised).
pub fn isometry_from_pose(p: &Pose) -> Option<Isometry3<f64>> {
    let v = [p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw];
    if !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    let q = Quaternion::new(p.qw, p.qx, p.qy, p.qz);
    if (q.norm() - 1.0).abs() > 1e-3 {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(p.x, p.y, p.z),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// The wire form of an isometry.
pub fn pose_from_isometry(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose {
        x: t.x,
        y: t.y,
        z: t.z,
        qx: q.i,
        qy: q.j,
        qz: q.k,
        qw: q.w,
    }
}

fn joint_distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Distances of a point (container frame) to the inner faces of the container.
struct ContainerMetrics {
    /// Above the inner floor over the inner height, clamped to [0, 1].
    height: f64,
    /// To the nearest side wall (not the open side or its opposite), m, ≥ 0.
    wall: f64,
    /// To the opening plane, m, ≥ 0.
    opening: f64,
}

fn container_metrics(shape: &ContainerShape, p: &Point3<f64>) -> ContainerMetrics {
    use kiste_scene::Side;
    let [sx, sy, sz] = shape.inner_size;
    let (hx, hy) = (sx / 2.0, sy / 2.0);
    let floor = shape.wall_thickness;
    // Inner distance to each face: −x, +x, −y, +y, −z (floor), +z.
    let faces = [
        p.x + hx,
        hx - p.x,
        p.y + hy,
        hy - p.y,
        p.z - floor,
        floor + sz - p.z,
    ];
    let (open, opposite) = match shape.open_side {
        Side::Front => (0, 1),
        Side::Back => (1, 0),
        Side::Right => (2, 3),
        Side::Left => (3, 2),
        Side::Top => (5, 4),
    };
    let wall = faces
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != open && *i != opposite)
        .map(|(_, d)| *d)
        .fold(f64::INFINITY, f64::min)
        .max(0.0);
    ContainerMetrics {
        height: ((p.z - floor) / sz).clamp(0.0, 1.0),
        wall,
        opening: faces[open].max(0.0),
    }
}

/// The strategy: the robot model with the gripper's tool and the validated configuration.
#[derive(Debug, Clone)]
pub struct Strategy {
    model: RobotModel,
    config: StrategyConfig,
    container: ContainerShape,
    approach: Unit<Vector3<f64>>,
    /// The robot's base frame in the world: grasps arrive in the world frame, the model's
    /// kinematics are in the base frame.
    base: Isometry3<f64>,
}

/// An option for one candidate: the rotated grasp pose and one IK solution.
#[derive(Debug, Clone, Copy)]
struct GraspOption {
    pose: Isometry3<f64>,
    joints: Joints,
    distance: f64,
    /// 0 untilted, 1 tilted by `approach_tilt`.
    level: usize,
}

impl Strategy {
    /// A strategy for the KR 150 with `config` (validated here; the error names the field).
    pub fn new(config: StrategyConfig) -> Result<Self, String> {
        let model = RobotModel::kr150_r3100_2().map_err(|e| e.to_string())?;
        Self::with_model(model, config)
    }

    /// A strategy for any robot `model` (its tool is replaced by `config.tool`).
    pub fn with_model(mut model: RobotModel, config: StrategyConfig) -> Result<Self, String> {
        config.validate().map_err(|e| e.to_string())?;
        if config.quality.len() > MAX_TERMS {
            return Err(format!(
                "field 'quality': at most {MAX_TERMS} terms, not {}",
                config.quality.len()
            ));
        }
        let tool = config
            .tool
            .to_isometry("tool")
            .map_err(|e| format!("field 'tool': {e}"))?;
        model.set_tool(tool).map_err(|e| e.to_string())?;
        let approach = Unit::new_normalize(Vector3::from(config.approach_direction));
        Ok(Strategy {
            model,
            container: config.container,
            approach,
            base: Isometry3::identity(),
            config,
        })
    }

    /// Replaces the container's shape (e.g. by the one from a cell file).
    pub fn set_container(&mut self, shape: ContainerShape) {
        self.container = shape;
    }

    /// Places the robot: its base frame in the world (a cell's `robot_base.pose`; identity
    /// until set). The workspace's reach is measured from the base's vertical axis.
    ///
    /// ```
    /// use kiste_strategy::{Strategy, StrategyConfig};
    /// use nalgebra::{Isometry3, Vector3};
    ///
    /// let mut strategy = Strategy::new(StrategyConfig::default())?;
    /// strategy.set_base(Isometry3::translation(0.0, 0.0, 0.8));
    /// assert_eq!(strategy.base().translation.vector, Vector3::new(0.0, 0.0, 0.8));
    /// # Ok::<(), String>(())
    /// ```
    pub fn set_base(&mut self, base: Isometry3<f64>) {
        self.base = base;
    }

    /// The robot's base frame in the world.
    pub fn base(&self) -> &Isometry3<f64> {
        &self.base
    }

    /// The robot model with the tool set (fk gives the TCP in the base frame).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &StrategyConfig {
        &self.config
    }

    /// The grasp pose's rotations to try: a round suction cup is symmetric about its axis,
    /// a two-finger gripper under a half turn; an operator's "cleared by hand" is no grasp.
    fn rotations(&self, kind: GraspKind) -> impl Iterator<Item = UnitQuaternion<f64>> {
        let n = match kind {
            GraspKind::Suction => self.config.suction_yaw_samples,
            GraspKind::TwoFinger => 2,
            GraspKind::ByHand => 0,
        };
        (0..n).map(move |k| {
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), TAU * f64::from(k) / f64::from(n))
        })
    }

    /// The pre-grasp poses tried for a grasp pose, nearest first: `pre_grasp_distance` back
    /// along its z axis, then further up to `max_pre_grasp_distance`.
    pub fn pre_grasp_poses(
        &self,
        grasp: &Isometry3<f64>,
    ) -> impl Iterator<Item = Isometry3<f64>> + '_ {
        let grasp = *grasp;
        approach_distances(
            self.config.pre_grasp_distance,
            self.config.max_pre_grasp_distance,
        )
        .map(move |d| grasp * Translation3::new(0.0, 0.0, -d))
    }

    /// Runs every filter on one candidate and scores it. `container` is the localised
    /// container (`None`: position terms are 0).
    pub fn evaluate(
        &self,
        c: &GraspCandidate,
        container: Option<&Isometry3<f64>>,
        collision: Option<&dyn CollisionFilter>,
    ) -> Result<Accepted, DropReason> {
        let pose = isometry_from_pose(&c.pose).ok_or(DropReason::BadPose)?;
        if ![c.mse_m2, c.coverage, c.width]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(DropReason::BadPose);
        }
        let kind = GraspKind::from_u32(c.kind).ok_or(DropReason::UnknownKind)?;
        let p = pose.translation.vector;
        let w = &self.config.workspace;
        let axis_at = self.base.translation.vector;
        let reach = (p.x - axis_at.x).hypot(p.y - axis_at.y);
        if reach < w.min_reach || reach > w.max_reach || p.z < w.min_z || p.z > w.max_z {
            return Err(DropReason::Workspace);
        }
        let axis = pose.rotation * Vector3::z();
        let angle = axis.dot(&self.approach).clamp(-1.0, 1.0).acos();
        if angle > self.config.max_approach_angle {
            return Err(DropReason::ApproachAngle);
        }

        // Every (tilt, rotation, branch) option: untilted first, then the tilted ones
        // (the cup's axis tilted by `approach_tilt` towards every rotation's x axis), each
        // group nearest to the reference first and at most MAX_OPTIONS long.
        let reference = self.config.reference_joints;
        let mut options: Vec<GraspOption> = Vec::new();
        let tilt = self.config.approach_tilt;
        let levels: &[f64] = if tilt > 0.0 { &[0.0, tilt] } else { &[0.0] };
        for (level, t) in levels.iter().enumerate() {
            for r in self.rotations(kind) {
                let rot =
                    pose.rotation * r * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), *t);
                let rotated = Isometry3::from_parts(pose.translation, rot);
                for q in self.model.ik(&(self.base.inverse() * rotated)).iter() {
                    options.push(GraspOption {
                        pose: rotated,
                        joints: *q,
                        distance: joint_distance(q, &reference),
                        level,
                    });
                }
            }
        }
        if options.is_empty() {
            return Err(DropReason::NoIk);
        }
        options.sort_by(|a, b| {
            a.level
                .cmp(&b.level)
                .then(a.distance.total_cmp(&b.distance))
        });
        let mut furthest = DropReason::PreGrasp;
        let mut chosen = None;
        let mut per_level = [0usize; 2];
        for o in &options {
            if per_level[o.level] >= MAX_OPTIONS {
                continue;
            }
            per_level[o.level] += 1;
            // The nearest pre-grasp that is reachable without a branch change and free.
            let pre = self.pre_grasp_poses(&o.pose).find_map(|pre_pose| {
                let pre = self
                    .model
                    .ik_nearest(&(self.base.inverse() * pre_pose), &o.joints)?;
                let step = pre
                    .iter()
                    .zip(&o.joints)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if step > self.config.max_approach_joint_step {
                    return None;
                }
                if let Some(what) = collision.and_then(|f| f.collision(&pre, false)) {
                    tracing::trace!(id = c.id, "pre-grasp collides with {what}");
                    furthest = furthest.max(DropReason::CollisionPreGrasp);
                    return None;
                }
                Some(pre)
            });
            let Some(pre) = pre else {
                continue;
            };
            if let Some(filter) = collision
                && let Some(what) = filter.collision(&o.joints, true)
            {
                tracing::trace!(id = c.id, "grasp collides with {what}");
                furthest = DropReason::CollisionGrasp;
                continue;
            }
            chosen = Some((*o, pre));
            break;
        }
        let (option, pre) = chosen.ok_or(furthest)?;

        let metrics = container.map(|cp| {
            let local = cp.inverse_transform_point(&Point3::from(p));
            container_metrics(&self.container, &local)
        });
        let mut terms = [0.0; MAX_TERMS];
        let mut score = 0.0;
        for (i, qt) in self.config.quality.iter().enumerate() {
            let v = match qt.term {
                Term::Height => metrics.as_ref().map_or(0.0, |m| m.height),
                Term::WallDistance { saturation } => metrics
                    .as_ref()
                    .map_or(0.0, |m| (m.wall / saturation).min(1.0)),
                Term::OpeningDistance { saturation } => metrics
                    .as_ref()
                    .map_or(0.0, |m| 1.0 - (m.opening / saturation).min(1.0)),
                Term::FittingError { max } => 1.0 - (c.mse_m2.max(0.0) / max).min(1.0),
                Term::ApproachAngle => 1.0 - angle / self.config.max_approach_angle,
                Term::Coverage => c.coverage.clamp(0.0, 1.0),
                Term::JointDistance { saturation } => 1.0 - (option.distance / saturation).min(1.0),
            };
            terms[i] = v;
            score += qt.weight * v;
        }
        let mut candidate = *c;
        candidate.pose = pose_from_isometry(&option.pose);
        candidate.joints = option.joints;
        candidate.score = score;
        Ok(Accepted {
            candidate,
            pre_grasp: pre,
            terms,
        })
    }

    /// Filters and ranks one grasp list: best first, ties by candidate id; at most
    /// `max_candidates`. Never panics on bad data: unusable candidates are dropped and
    /// counted.
    pub fn rank(
        &self,
        header: &GraspListHeader,
        candidates: &[GraspCandidate],
        collision: Option<&dyn CollisionFilter>,
    ) -> Ranking {
        let container = isometry_from_pose(&header.container_pose);
        let mut ranking = Ranking {
            bad_container_pose: container.is_none(),
            ..Ranking::default()
        };
        for c in candidates {
            match self.evaluate(c, container.as_ref(), collision) {
                Ok(a) => ranking.accepted.push(a),
                Err(r) => ranking.dropped.add(r),
            }
        }
        ranking.accepted.sort_by(|a, b| {
            b.candidate
                .score
                .total_cmp(&a.candidate.score)
                .then(a.candidate.id.cmp(&b.candidate.id))
        });
        let max = self.config.max_candidates;
        if ranking.accepted.len() > max {
            ranking.dropped.over_limit = (ranking.accepted.len() - max) as u32;
            ranking.accepted.truncate(max);
        }
        ranking
    }
}
