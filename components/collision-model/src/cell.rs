//! The static cell as collision obstacles: floor, cell walls, the robot's base footprint, the
//! drop-off table (all fixed), and the container's bottom, walls and rim, placed wherever
//! localisation found the container.

use std::fmt;
use std::path::Path;

use kiste_scene::{
    CellDescription, ContainerGeometry, ContainerPart, FootprintShape, ObjectKind, Scene, Solid,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::{Cuboid, Cylinder, Shape};

use crate::bvh::Aabb;
use crate::error::CollisionError;

/// What an obstacle is; every [`crate::Contact`] names one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObstacleKind {
    /// The floor slab (top face z = 0).
    Floor,
    /// The cell wall with this index in the cell description's `walls`.
    Wall(u32),
    /// The robot's base footprint.
    RobotBase,
    /// A part of the container.
    Container(ContainerPart),
    /// The drop-off table.
    DropOff,
    /// Box `i` of the current snapshot's contents (scanned, 3.4.2).
    Contents(u32),
    /// A true parcel of the simulated scene (by its parcel id).
    Parcel(u32),
    /// A link of the robot itself (self-collision), by index into the model's links.
    RobotLink(u32),
}

impl fmt::Display for ObstacleKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObstacleKind::Floor => write!(f, "floor"),
            ObstacleKind::Wall(i) => write!(f, "wall {i}"),
            ObstacleKind::RobotBase => write!(f, "robot base"),
            ObstacleKind::Container(ContainerPart::Bottom) => write!(f, "container bottom"),
            ObstacleKind::Container(ContainerPart::Wall(s)) => write!(f, "container wall {s:?}"),
            ObstacleKind::Container(ContainerPart::Rim(i)) => write!(f, "container rim {i}"),
            ObstacleKind::DropOff => write!(f, "drop-off"),
            ObstacleKind::Contents(i) => write!(f, "contents box {i}"),
            ObstacleKind::Parcel(id) => write!(f, "parcel {id}"),
            ObstacleKind::RobotLink(i) => write!(f, "robot link {i}"),
        }
    }
}

/// The exact shape of an obstacle, centred on its pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObstacleShape {
    /// A box with these half edge lengths along its local axes.
    Cuboid {
        /// Half edge lengths, metres.
        half_extents: Vector3<f64>,
    },
    /// An upright cylinder (axis = local z).
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Half its height, metres.
        half_height: f64,
    },
}

/// The narrow-phase form of a shape (parry works in f32: at cell scale, ≤ 10 m from the
/// origin, that is below a micrometre, far under every clearance used here).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Narrow {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
}

impl Narrow {
    #[inline]
    pub(crate) fn shape(&self) -> &dyn Shape {
        match self {
            Narrow::Cuboid(c) => c,
            Narrow::Cylinder(c) => c,
        }
    }
}

/// Parry's cylinders stand along their local y axis, URDF's and the cell's along z: the
/// rotation that takes parry's frame to ours (y → z).
pub(crate) fn y_to_z() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

/// nalgebra isometry (f64) → parry pose (f32).
#[inline]
pub(crate) fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// One obstacle: what it is, its exact shape and pose in the frame of the set that holds it,
/// and its bounding box in that frame.
#[derive(Debug, Clone, Copy)]
pub struct Obstacle {
    /// What it is.
    pub kind: ObstacleKind,
    /// Exact shape.
    pub shape: ObstacleShape,
    /// Pose of the shape's centre.
    pub pose: Isometry3<f64>,
    /// Bounding box (same frame as `pose`).
    pub aabb: Aabb,
    pub(crate) narrow: Narrow,
    pub(crate) narrow_pose: Pose,
}

impl Obstacle {
    /// An obstacle of `shape` centred at `pose`.
    pub fn new(kind: ObstacleKind, shape: ObstacleShape, pose: Isometry3<f64>) -> Self {
        let (aabb, narrow, narrow_pose) = match shape {
            ObstacleShape::Cuboid { half_extents: h } => (
                Aabb::of_cuboid(&pose, &h),
                Narrow::Cuboid(Cuboid::new(Vector::new(h.x as f32, h.y as f32, h.z as f32))),
                to_pose(&pose),
            ),
            ObstacleShape::Cylinder {
                radius,
                half_height,
            } => (
                Aabb::of_cylinder(&pose, radius, half_height, false),
                Narrow::Cylinder(Cylinder::new(half_height as f32, radius as f32)),
                to_pose(&(pose * y_to_z())),
            ),
        };
        Obstacle {
            kind,
            shape,
            pose,
            aabb,
            narrow,
            narrow_pose,
        }
    }

    /// An axis-aligned box between two corners (in the set's frame).
    pub fn aligned_box(kind: ObstacleKind, min: [f64; 3], max: [f64; 3]) -> Self {
        let (lo, hi) = (Vector3::from(min), Vector3::from(max));
        Obstacle::new(
            kind,
            ObstacleShape::Cuboid {
                half_extents: (hi - lo) / 2.0,
            },
            Isometry3::from_parts(
                Translation3::from((lo + hi) / 2.0),
                UnitQuaternion::identity(),
            ),
        )
    }

    fn from_solid(kind: ObstacleKind, solid: &Solid, pose: Isometry3<f64>) -> Self {
        let shape = match *solid {
            Solid::Cuboid { half_extents } => ObstacleShape::Cuboid { half_extents },
            Solid::Cylinder {
                radius,
                half_height,
            } => ObstacleShape::Cylinder {
                radius,
                half_height,
            },
        };
        Obstacle::new(kind, shape, pose)
    }
}

/// The static cell from a cell description: fixed obstacles plus the container, which
/// [`CellGeometry::container_obstacles`] places at any pose (the localised one).
#[derive(Debug, Clone)]
pub struct CellGeometry {
    name: String,
    fixed: Vec<Obstacle>,
    wall_names: Vec<String>,
    container: ContainerGeometry,
    /// The container's parts in the container frame (placed by `container_obstacles`).
    container_parts: Vec<Obstacle>,
    robot_base: Isometry3<f64>,
}

impl CellGeometry {
    /// Builds the cell from a description (validated here; the contents are ignored: the
    /// scanned contents come from snapshots, the true ones from [`crate::CollisionWorld::set_scene`]).
    pub fn from_cell(desc: &CellDescription) -> Result<Self, CollisionError> {
        desc.validate()
            .map_err(|e| CollisionError::Cell(e.to_string()))?;
        let cell_err = |e: kiste_scene::SceneError| CollisionError::Cell(e.to_string());
        let mut fixed = Vec::new();
        let f = &desc.floor;
        fixed.push(Obstacle::aligned_box(
            ObstacleKind::Floor,
            [f.min[0], f.min[1], -f.thickness],
            [f.max[0], f.max[1], 0.0],
        ));
        for (i, w) in desc.walls.iter().enumerate() {
            let pose = w
                .pose
                .to_isometry(&format!("walls[{i}].pose"))
                .map_err(cell_err)?;
            fixed.push(Obstacle::new(
                ObstacleKind::Wall(i as u32),
                ObstacleShape::Cuboid {
                    half_extents: Vector3::from(w.size) / 2.0,
                },
                pose,
            ));
        }
        let robot_base = desc
            .robot_base
            .pose
            .to_isometry("robot_base.pose")
            .map_err(cell_err)?;
        let (shape, height) = match desc.robot_base.shape {
            FootprintShape::Box { size } => (
                ObstacleShape::Cuboid {
                    half_extents: Vector3::from(size) / 2.0,
                },
                size[2],
            ),
            FootprintShape::Cylinder { radius, height } => (
                ObstacleShape::Cylinder {
                    radius,
                    half_height: height / 2.0,
                },
                height,
            ),
        };
        fixed.push(Obstacle::new(
            ObstacleKind::RobotBase,
            shape,
            robot_base * Translation3::new(0.0, 0.0, height / 2.0),
        ));
        let d = &desc.drop_off;
        let drop_pose = d.pose.to_isometry("drop_off.pose").map_err(cell_err)?;
        fixed.push(Obstacle::new(
            ObstacleKind::DropOff,
            ObstacleShape::Cuboid {
                half_extents: Vector3::from(d.size) / 2.0,
            },
            drop_pose * Translation3::new(0.0, 0.0, d.size[2] / 2.0),
        ));
        let container = ContainerGeometry::from_config(&desc.container).map_err(cell_err)?;
        let at_origin = ContainerGeometry {
            pose: Isometry3::identity(),
            ..container
        };
        let container_parts = at_origin
            .parts()
            .iter()
            .filter_map(|part| match part.kind {
                ObjectKind::Container(p) => Some(Obstacle::from_solid(
                    ObstacleKind::Container(p),
                    &part.solid,
                    part.pose,
                )),
                _ => None,
            })
            .collect();
        Ok(CellGeometry {
            container_parts,
            name: desc.name.clone(),
            fixed,
            wall_names: desc.walls.iter().map(|w| w.name.clone()).collect(),
            container,
            robot_base,
        })
    }

    /// Reads a cell RON file (e.g. `configs/cells/reference-cell.ron`) and builds the cell.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, CollisionError> {
        let desc = CellDescription::load(path.as_ref())
            .map_err(|e| CollisionError::Cell(e.to_string()))?;
        Self::from_cell(&desc)
    }

    /// The cell of a loaded scene (its container at the scene's true pose).
    pub fn from_scene(scene: &Scene) -> Result<Self, CollisionError> {
        let mut cell = Self::from_cell(&scene.to_description())?;
        cell.container.pose = scene.container().pose;
        Ok(cell)
    }

    /// The cell's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The container with its nominal pose from the cell file (the default placement).
    pub fn container(&self) -> &ContainerGeometry {
        &self.container
    }

    /// The robot's base frame in the world (`robot_base.pose` of the cell): the frame the
    /// robot model's kinematics are expressed in.
    pub fn robot_base(&self) -> &Isometry3<f64> {
        &self.robot_base
    }

    /// Floor, walls, robot base, drop-off (world frame).
    pub fn fixed_obstacles(&self) -> &[Obstacle] {
        &self.fixed
    }

    /// Appends the container's bottom, walls and rim bars placed at `pose` (world frame);
    /// allocation-free when `out` has room.
    pub fn container_obstacles(&self, pose: &Isometry3<f64>, out: &mut Vec<Obstacle>) {
        out.extend(
            self.container_parts
                .iter()
                .map(|o| Obstacle::new(o.kind, o.shape, pose * o.pose)),
        );
    }

    /// A readable name for an obstacle (walls by their name in the cell file).
    pub fn obstacle_name(&self, kind: ObstacleKind) -> String {
        match kind {
            ObstacleKind::Wall(i) => match self.wall_names.get(i as usize) {
                Some(n) => format!("wall \"{n}\""),
                None => kind.to_string(),
            },
            _ => kind.to_string(),
        }
    }
}
