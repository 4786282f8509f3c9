//! [`CollisionWorld`]: everything the robot can hit — the static cell with the container at
//! its (localised) pose, the scanned contents of the newest snapshot, and, for the simulated
//! robot, the true parcels of the scene — with the broad phase that keeps a check cheap.

use kiste_interfaces::picking::{CollisionBox, CollisionSnapshotHeader};
use kiste_interfaces::{ParcelPose, parcel_flags};
use kiste_scene::Scene;
use kiste_scene::component::pose_from_msg;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::math::Pose;
use parry3d::query::intersection_test;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, Shape};

use crate::bvh::{Aabb, Bvh};
use crate::cell::{CellGeometry, Obstacle, ObstacleKind, ObstacleShape, to_pose, y_to_z};
use crate::error::CollisionError;
use crate::snapshot::{MAX_COORDINATE, Snapshot, validate_sample};

/// The obstacles of one check, in one place. Mutated only between checks (new snapshot, new
/// scene state); every check borrows it immutably, so planner threads can share one.
#[derive(Debug, Clone)]
pub struct CollisionWorld {
    cell: CellGeometry,
    container_pose: Isometry3<f64>,
    container_inv: Isometry3<f64>,
    /// Fixed obstacles and container parts, world frame.
    statics: Vec<Obstacle>,
    /// Snapshot boxes, container frame.
    contents: Vec<Obstacle>,
    contents_aabbs: Vec<Aabb>,
    contents_bvh: Bvh,
    /// True parcels, world frame.
    parcels: Vec<Obstacle>,
    parcel_aabbs: Vec<Aabb>,
    parcels_bvh: Bvh,
    snapshot_version: Option<u64>,
}

impl CollisionWorld {
    /// The static cell with the container at its nominal pose, no contents.
    pub fn new(cell: CellGeometry) -> Self {
        let pose = cell.container().pose;
        let mut world = CollisionWorld {
            cell,
            container_pose: pose,
            container_inv: pose.inverse(),
            statics: Vec::new(),
            contents: Vec::new(),
            contents_aabbs: Vec::new(),
            contents_bvh: Bvh::default(),
            parcels: Vec::new(),
            parcel_aabbs: Vec::new(),
            parcels_bvh: Bvh::default(),
            snapshot_version: None,
        };
        world.set_container_pose(&pose);
        world
    }

    /// The cell this world was built from.
    pub fn cell(&self) -> &CellGeometry {
        &self.cell
    }

    /// Where the container currently is (world frame).
    pub fn container_pose(&self) -> &Isometry3<f64> {
        &self.container_pose
    }

    /// Moves the container (its walls and rim, and the frame the contents boxes live in).
    pub fn set_container_pose(&mut self, pose: &Isometry3<f64>) {
        self.container_pose = *pose;
        self.container_inv = pose.inverse();
        self.statics.clear();
        self.statics.extend_from_slice(self.cell.fixed_obstacles());
        self.cell.container_obstacles(pose, &mut self.statics);
    }

    /// Version of the snapshot the contents come from (`None`: no snapshot applied).
    pub fn snapshot_version(&self) -> Option<u64> {
        self.snapshot_version
    }

    /// Static obstacles (world frame): floor, walls, robot base, drop-off, container parts.
    pub fn static_obstacles(&self) -> &[Obstacle] {
        &self.statics
    }

    /// Contents boxes of the current snapshot (container frame).
    pub fn contents(&self) -> &[Obstacle] {
        &self.contents
    }

    /// True parcels (world frame).
    pub fn parcels(&self) -> &[Obstacle] {
        &self.parcels
    }

    /// Applies a snapshot: container pose and contents boxes.
    pub fn set_snapshot(&mut self, snapshot: &Snapshot) {
        self.set_container_pose(&snapshot.container_pose);
        self.set_contents_boxes(&snapshot.boxes);
        self.snapshot_version = Some(snapshot.version);
    }

    /// Applies a received sample directly (validated first: on error nothing changes).
    /// Allocation-free once the world has held a snapshot this large.
    pub fn set_snapshot_sample(
        &mut self,
        header: &CollisionSnapshotHeader,
        boxes: &[CollisionBox],
    ) -> Result<(), CollisionError> {
        let pose = validate_sample(header, boxes)?;
        self.set_container_pose(&pose);
        self.set_contents_boxes(boxes);
        self.snapshot_version = Some(header.version);
        Ok(())
    }

    /// Replaces the contents with boxes in the container frame (trusted, e.g. built locally).
    pub fn set_contents_boxes(&mut self, boxes: &[CollisionBox]) {
        self.contents.clear();
        self.contents.extend(
            boxes.iter().enumerate().map(|(i, b)| {
                Obstacle::aligned_box(ObstacleKind::Contents(i as u32), b.min, b.max)
            }),
        );
        self.contents_aabbs.clear();
        self.contents_aabbs
            .extend(self.contents.iter().map(|o| o.aabb));
        self.contents_bvh.rebuild(&self.contents_aabbs);
    }

    /// Removes the contents (and forgets the snapshot version).
    pub fn clear_contents(&mut self) {
        self.set_contents_boxes(&[]);
        self.snapshot_version = None;
    }

    /// Replaces the true parcels: `(id, centre pose in the world, full edge lengths)`.
    pub fn set_parcels(
        &mut self,
        parcels: impl IntoIterator<Item = (u32, Isometry3<f64>, Vector3<f64>)>,
    ) {
        self.parcels.clear();
        self.parcels
            .extend(parcels.into_iter().map(|(id, pose, size)| {
                Obstacle::new(
                    ObstacleKind::Parcel(id),
                    ObstacleShape::Cuboid {
                        half_extents: size / 2.0,
                    },
                    pose,
                )
            }));
        self.parcel_aabbs.clear();
        self.parcel_aabbs
            .extend(self.parcels.iter().map(|o| o.aabb));
        self.parcels_bvh.rebuild(&self.parcel_aabbs);
    }

    /// The true state of a simulated scene: container at its true pose, every parcel not held
    /// by the gripper as an obstacle (the held one is checked as part of the robot, see
    /// [`crate::HeldParcel`]).
    pub fn set_scene(&mut self, scene: &Scene) {
        let pose = scene.container().pose;
        if pose != self.container_pose {
            self.set_container_pose(&pose);
        }
        self.set_parcels(
            scene
                .parcels()
                .iter()
                .filter(|p| !p.is_attached())
                .map(|p| (p.id.0, p.pose, p.size)),
        );
    }

    /// The true parcels from a `SceneState` sample (parcels flagged attached are skipped).
    /// Validated first: a non-finite pose or size, or a size ≤ 0, is an error naming the
    /// parcel and nothing changes.
    pub fn set_parcel_poses(&mut self, parcels: &[ParcelPose]) -> Result<(), CollisionError> {
        for (i, p) in parcels.iter().enumerate() {
            let pose = pose_from_msg(&p.pose).ok_or_else(|| {
                CollisionError::invalid(
                    format!("parcels[{i}].pose"),
                    "not finite or not a unit quaternion",
                )
            })?;
            if pose.translation.vector.amax() > MAX_COORDINATE {
                return Err(CollisionError::invalid(
                    format!("parcels[{i}].pose"),
                    "too far away",
                ));
            }
            if !p
                .size
                .iter()
                .all(|s| s.is_finite() && *s > 0.0 && *s < MAX_COORDINATE)
            {
                return Err(CollisionError::invalid(
                    format!("parcels[{i}].size"),
                    format!("{:?} must be finite and > 0", p.size),
                ));
            }
        }
        self.set_parcels(
            parcels
                .iter()
                .filter(|p| p.flags & parcel_flags::ATTACHED == 0)
                .filter_map(|p| Some((p.id, pose_from_msg(&p.pose)?, Vector3::from(p.size)))),
        );
        Ok(())
    }

    /// The first obstacle `prim` at `pose` (world frame) intersects, skipping obstacles for
    /// which `skip` says so, and contents boxes overlapping `zone` (if any).
    pub(crate) fn first_hit(
        &self,
        prim: &Prim,
        pose: &Isometry3<f64>,
        skip: &dyn Fn(ObstacleKind) -> bool,
        zone: Option<&Zone>,
    ) -> Option<ObstacleKind> {
        let aabb = prim.aabb(pose);
        let narrow = prim.narrow();
        let mut narrow_pose: Option<Pose> = None;
        for o in &self.statics {
            if o.aabb.intersects(&aabb) && !skip(o.kind) {
                let p = *narrow_pose.get_or_insert_with(|| prim.narrow_pose(pose));
                if intersects(&p, narrow.shape(), o) {
                    return Some(o.kind);
                }
            }
        }
        if !self.parcels.is_empty() {
            let found = self.parcels_bvh.find(&aabb, |i| {
                let o = &self.parcels[i];
                if skip(o.kind) {
                    return None;
                }
                let p = *narrow_pose.get_or_insert_with(|| prim.narrow_pose(pose));
                intersects(&p, narrow.shape(), o).then_some(o.kind)
            });
            if found.is_some() {
                return found;
            }
        }
        if !self.contents.is_empty() {
            // Contents live in the container frame: test there (axis-aligned boxes, small
            // coordinates).
            let local = self.container_inv * pose;
            let local_aabb = prim.aabb(&local);
            let local_pose = prim.narrow_pose(&local);
            return self.contents_bvh.find(&local_aabb, |i| {
                let o = &self.contents[i];
                if skip(o.kind) {
                    return None;
                }
                if let Some(z) = zone
                    && intersects(&z.pose_in_container, &z.cuboid, o)
                {
                    return None;
                }
                intersects(&local_pose, narrow.shape(), o).then_some(o.kind)
            });
        }
        None
    }

    /// The first true-scene parcel ([`CollisionWorld::set_parcels`]) an oriented box of
    /// `half_extents` at `pose` overlaps, if any. Allocation-free.
    ///
    /// ```
    /// use kiste_collision_model::{CellGeometry, CollisionWorld, ObstacleKind};
    /// use kiste_interfaces::{ParcelPose, Pose};
    /// use nalgebra::{Isometry3, Vector3};
    /// let cell = CellGeometry::load("../../configs/cells/reference-cell.ron").unwrap();
    /// let mut world = CollisionWorld::new(cell);
    /// let parcel = ParcelPose {
    ///     id: 7,
    ///     pose: Pose { x: 2.0, z: 0.2, ..Pose::IDENTITY },
    ///     size: [0.3, 0.2, 0.2],
    ///     mass: 1.0,
    ///     ..ParcelPose::default()
    /// };
    /// world.set_parcel_poses(&[parcel]).unwrap();
    /// let half = Vector3::new(0.1, 0.1, 0.1);
    /// let beside = Isometry3::translation(2.0, 0.3, 0.2);
    /// assert_eq!(world.first_parcel_hit(&beside, &half), None);
    /// let overlapping = Isometry3::translation(2.0, 0.15, 0.2);
    /// assert_eq!(world.first_parcel_hit(&overlapping, &half), Some(ObstacleKind::Parcel(7)));
    /// ```
    pub fn first_parcel_hit(
        &self,
        pose: &Isometry3<f64>,
        half_extents: &Vector3<f64>,
    ) -> Option<ObstacleKind> {
        let prim = Prim::Cuboid {
            half: half_extents.map(|v| v.max(MIN_SIZE)),
        };
        let others = |k: ObstacleKind| !matches!(k, ObstacleKind::Parcel(_));
        self.first_hit(&prim, pose, &others, None)
    }

    /// A zone (oriented box in the world) converted for contents tests.
    pub(crate) fn zone(&self, pose: &Isometry3<f64>, half_extents: &Vector3<f64>) -> Zone {
        let h = half_extents.map(|v| v.max(0.0) as f32);
        Zone {
            pose_in_container: to_pose(&(self.container_inv * pose)),
            cuboid: Cuboid::new(parry3d::math::Vector::new(h.x, h.y, h.z)),
        }
    }
}

/// An exclusion zone for contents boxes, in the container frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Zone {
    pose_in_container: Pose,
    cuboid: Cuboid,
}

#[inline]
fn intersects(pose: &Pose, shape: &dyn Shape, o: &Obstacle) -> bool {
    // An unsupported pair cannot occur among these convex shapes; count it as a collision
    // rather than miss one.
    intersection_test(pose, shape, &o.narrow_pose, o.narrow.shape())
        .map(|r| r.intersecting)
        .unwrap_or(true)
}

/// A robot-side convex primitive (link, tool part or held parcel), f64 sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Prim {
    Cuboid { half: Vector3<f64> },
    Cylinder { radius: f64, half_height: f64 },
    Ball { radius: f64 },
    Capsule { radius: f64, half_height: f64 },
}

/// The smallest size a padded primitive keeps (a negative padding never inverts a shape).
const MIN_SIZE: f64 = 1e-6;

#[derive(Debug, Clone, Copy)]
pub(crate) enum RNarrow {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Ball(Ball),
    Capsule(Capsule),
}

impl RNarrow {
    #[inline]
    fn shape(&self) -> &dyn Shape {
        match self {
            RNarrow::Cuboid(s) => s,
            RNarrow::Cylinder(s) => s,
            RNarrow::Ball(s) => s,
            RNarrow::Capsule(s) => s,
        }
    }
}

impl Prim {
    /// The primitive grown by `pad` on every side (shrunk when negative).
    pub(crate) fn padded(&self, pad: f64) -> Prim {
        if pad == 0.0 {
            return *self;
        }
        let g = |v: f64| (v + pad).max(MIN_SIZE);
        match *self {
            Prim::Cuboid { half } => Prim::Cuboid { half: half.map(g) },
            Prim::Cylinder {
                radius,
                half_height,
            } => Prim::Cylinder {
                radius: g(radius),
                half_height: g(half_height),
            },
            Prim::Ball { radius } => Prim::Ball { radius: g(radius) },
            Prim::Capsule {
                radius,
                half_height,
            } => Prim::Capsule {
                radius: g(radius),
                half_height,
            },
        }
    }

    pub(crate) fn aabb(&self, pose: &Isometry3<f64>) -> Aabb {
        match *self {
            Prim::Cuboid { half } => Aabb::of_cuboid(pose, &half),
            Prim::Cylinder {
                radius,
                half_height,
            } => Aabb::of_cylinder(pose, radius, half_height, false),
            Prim::Ball { radius } => Aabb::around(
                &nalgebra::Point3::from(pose.translation.vector),
                &Vector3::repeat(radius),
            ),
            Prim::Capsule {
                radius,
                half_height,
            } => Aabb::of_cylinder(pose, radius, half_height, true),
        }
    }

    fn narrow(&self) -> RNarrow {
        match *self {
            Prim::Cuboid { half } => RNarrow::Cuboid(Cuboid::new(parry3d::math::Vector::new(
                half.x as f32,
                half.y as f32,
                half.z as f32,
            ))),
            Prim::Cylinder {
                radius,
                half_height,
            } => RNarrow::Cylinder(Cylinder::new(half_height as f32, radius as f32)),
            Prim::Ball { radius } => RNarrow::Ball(Ball::new(radius as f32)),
            Prim::Capsule {
                radius,
                half_height,
            } => RNarrow::Capsule(Capsule::new_z(half_height as f32, radius as f32)),
        }
    }

    fn narrow_pose(&self, pose: &Isometry3<f64>) -> Pose {
        match self {
            Prim::Cylinder { .. } => to_pose(&(pose * rot_y_to_z())),
            _ => to_pose(pose),
        }
    }

    /// Whether two placed primitives intersect (robot self-collision).
    pub(crate) fn intersects(
        &self,
        pose: &Isometry3<f64>,
        other: &Prim,
        other_pose: &Isometry3<f64>,
    ) -> bool {
        if !self.aabb(pose).intersects(&other.aabb(other_pose)) {
            return false;
        }
        let (a, b) = (self.narrow(), other.narrow());
        intersection_test(
            &self.narrow_pose(pose),
            a.shape(),
            &other.narrow_pose(other_pose),
            b.shape(),
        )
        .map(|r| r.intersecting)
        .unwrap_or(true)
    }
}

#[inline]
fn rot_y_to_z() -> UnitQuaternion<f64> {
    y_to_z()
}
