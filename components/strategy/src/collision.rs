//! The collision filter on kiste-collision-model: the KR 150 with its gripper against the
//! static cell and the newest snapshot of the container's contents, checked in-process.
//!
//! At the pre-grasp pose the whole gripper is checked; at the grasp the gripper is shortened
//! by `tool_tip_clearance` at its tip, because the cup touches the grasped surface (whose
//! snapshot box reaches a margin above it), and with `grasp_zone` the boxes touching a small
//! zone around the cup are not obstacles for the gripper. The arm's links are always checked
//! in full.

use kiste_collision_model::{
    CellGeometry, CollisionWorld, GraspZone, Query, RobotCollider, ToolGeometry,
};
use kiste_interfaces::picking::{CollisionBox, CollisionSnapshotHeader};
use kiste_robot_model::Joints;
use nalgebra::Vector3;

use crate::config::CollisionConfig;
use crate::rank::CollisionFilter;

/// The cloud a snapshot was built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SnapshotOf {
    /// The snapshot's version.
    pub version: u64,
    /// `sequence` of its cloud.
    pub cloud_sequence: u64,
    /// `stamp_ns` of its cloud.
    pub cloud_stamp_ns: u64,
}

/// The robot, its gripper and the collision world with the newest snapshot.
#[derive(Debug, Clone)]
pub struct SnapshotCollision {
    robot: RobotCollider,
    world: CollisionWorld,
    grasp: Query,
    pre_grasp: Query,
    snapshot: Option<SnapshotOf>,
    /// Half extents of the zone around the cup at the grasp (`None`: no zone).
    zone: Option<Vector3<f64>>,
}

impl SnapshotCollision {
    /// The KR 150 with the configured gripper in `cell`; no contents until a snapshot is
    /// applied (the container at its nominal pose).
    pub fn new(cell: CellGeometry, config: &CollisionConfig) -> Result<Self, String> {
        let tool: ToolGeometry = config
            .gripper
            .build("collision.gripper")
            .map_err(|e| e.to_string())?;
        let robot = RobotCollider::kr150(tool, &cell).map_err(|e| e.to_string())?;
        let pre_grasp = Query {
            padding: config.padding,
            ..Query::default()
        };
        let grasp = Query {
            tool_tip_clearance: config.tool_tip_clearance,
            ..pre_grasp
        };
        let zone = (config.grasp_zone > 0.0).then(|| {
            let tool = robot.tool();
            let tip = tool.tip();
            let r = tool
                .parts()
                .iter()
                .filter(|p| p.to >= tip - 1e-9)
                .map(|p| p.radius)
                .fold(0.0, f64::max)
                + 0.005;
            Vector3::new(r, r, config.grasp_zone)
        });
        Ok(SnapshotCollision {
            zone,
            robot,
            world: CollisionWorld::new(cell),
            grasp,
            pre_grasp,
            snapshot: None,
        })
    }

    /// As [`Self::new`] with the cell loaded from a cell file.
    pub fn load(cell_file: &str, config: &CollisionConfig) -> Result<Self, String> {
        let cell = CellGeometry::load(cell_file).map_err(|e| format!("{cell_file}: {e}"))?;
        Self::new(cell, config)
    }

    /// Applies a received snapshot sample (validated: on error the world is unchanged).
    pub fn apply(
        &mut self,
        header: &CollisionSnapshotHeader,
        boxes: &[CollisionBox],
    ) -> Result<SnapshotOf, String> {
        self.world
            .set_snapshot_sample(header, boxes)
            .map_err(|e| e.to_string())?;
        let of = SnapshotOf {
            version: header.version,
            cloud_sequence: header.cloud_sequence,
            cloud_stamp_ns: header.cloud_stamp_ns,
        };
        self.snapshot = Some(of);
        Ok(of)
    }

    /// The snapshot applied last.
    pub fn snapshot(&self) -> Option<SnapshotOf> {
        self.snapshot
    }

    /// The collision world (to load contents directly, e.g. in tests).
    pub fn world_mut(&mut self) -> &mut CollisionWorld {
        &mut self.world
    }

    /// The robot collider.
    pub fn robot(&self) -> &RobotCollider {
        &self.robot
    }
}

impl CollisionFilter for SnapshotCollision {
    fn collision(&self, q: &Joints, at_grasp: bool) -> Option<String> {
        let mut query = if at_grasp { self.grasp } else { self.pre_grasp };
        if at_grasp && let Some(half_extents) = self.zone {
            query.grasp_zone = Some(GraspZone {
                pose: self.robot.tcp(q),
                half_extents,
            });
        }
        match self.robot.first_collision(&self.world, q, &query) {
            Ok(None) => None,
            Ok(Some(c)) => Some(self.robot.describe(&self.world, &c)),
            Err(e) => Some(format!("not checkable: {e}")),
        }
    }
}
