//! The `scene` component: the one owner of the simulated cell's world state while a cell runs.
//!
//! # Who sees the world, and how
//!
//! Every component is its own process, so the simulated sensors cannot borrow the scene. The
//! choice made here: **one owner, versioned state messages, a local copy per sensor.**
//!
//! - The `scene` component loads the cell file, follows the robot (its `robot` input, a
//!   [`kiste_interfaces::RobotState`], through the KR 150's forward kinematics and the
//!   gripper's tool transform), decides when the vacuum cup seals on a parcel's top face,
//!   attaches that parcel when the vacuum is on and built up, carries it with the gripper,
//!   lets the others settle with physics once it is lifted, and releases it when the vacuum
//!   goes off: put down over the drop-off zone it leaves the cell, anywhere else it falls and
//!   the pile settles again.
//! - Every change increments a version and is published on `world` as a
//!   [`SceneStateHeader`] plus one [`ParcelPose`] per parcel (a few kilobytes: 40 parcels are
//!   3.5 kB), and the unchanged state is republished every `republish_period` so late joiners
//!   and restarted sensors catch up.
//! - Each simulated sensor loads the same cell file for the static geometry and applies the
//!   newest state to its own copy before each acquisition ([`apply_world_state`]); the state
//!   carries sizes too, so the sensor's parcels are exactly the owner's.
//!
//! The alternative, sensors living inside the scene process, would couple every sensor's
//! timing and failures to the world owner and forbid swapping a sensor at run time; copying
//! the static geometry once and shipping only parcel poses keeps the processes independent
//! and the messages small.
//!
//! The `world` port is ground truth: it feeds simulated sensors, tests and benchmarks, never
//! the vision pipeline (which must find parcels in the clouds). [`TruthRecord`] is the same
//! truth as a RON file (`truth_file` in the config, `kiste scan --truth`).
//!
//! Besides `world`, the component writes `contact` ([`GripperContact`]) for every robot state:
//! whether the cup seals on a parcel, so the simulated robot's vacuum can build up only then.
//! On its optional `take` input ([`HandRemoval`]) an operator — the operator simulation —
//! takes a parcel out by hand: it leaves the world, counted as `removed_by_hand`.
//!
//! The logic without ports is [`SimWorld`], which tests and tools drive directly:
//!
//! ```
//! use kiste_scene::component::{GripperModel, SimWorld, WorldEvent};
//! use kiste_scene::{CellDescription, Contents, Scene};
//! use nalgebra::{Isometry3, UnitQuaternion, Vector3};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/cells/reference-cell.ron");
//! let mut desc = CellDescription::load(path.as_ref())?;
//! desc.contents = Contents::Parcels(Vec::new());
//! let mut scene = Scene::load(&desc)?;
//! let id = scene.add_parcel(Vector3::new(0.4, 0.3, 0.2), 5.0,
//!                           Isometry3::translation(2.0, 0.0, 0.12))?;
//! let mut world = SimWorld::new(scene, GripperModel::default(), 0.05);
//! // The cup (z axis pointing down) on the parcel's top face at z = 0.22, vacuum on and ok.
//! let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
//! let tcp = Isometry3::from_parts(Vector3::new(2.0, 0.0, 0.22).into(), down);
//! let step = world.update_gripper(&tcp, true, true)?;
//! assert_eq!(step.sealed_on, Some(id));
//! assert_eq!(step.events, vec![WorldEvent::Attached(id)]);
//! assert_eq!(world.held(), Some(id));
//! # Ok::<(), kiste_scene::SceneError>(())
//! ```

use std::mem::MaybeUninit;
use std::path::Path;

use kiste_interfaces::picking::HandRemoval;
use kiste_interfaces::{
    GripperContact, NO_PARCEL, ParcelPose, Pose, RobotState, SceneStateHeader, parcel_flags,
};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, SliceOutput,
};
use kiste_robot_model::RobotModel;
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{CellDescription, Contents, GeneratorConfig, PoseConfig};
use crate::error::SceneError;
use crate::geometry::Solid;
use crate::scene::{Parcel, ParcelId, ParcelState, Pushing, ReleaseMode, Scene, Truth};

// ---------------------------------------------------------------------------------------------
// Pose conversions between the wire type and nalgebra
// ---------------------------------------------------------------------------------------------

/// The wire form of an isometry.
pub fn pose_to_msg(iso: &Isometry3<f64>) -> Pose {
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

/// The isometry of a wire pose, or `None` if a value is not finite or the quaternion is not
/// close to unit length (|‖q‖ − 1| > 1e-3); a nearly unit quaternion is renormalised.
pub fn pose_from_msg(p: &Pose) -> Option<Isometry3<f64>> {
    let values = [p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw];
    if !values.iter().all(|v| v.is_finite()) {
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

fn finite_pose(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().all(|v| v.is_finite())
        && iso.rotation.coords.iter().all(|v| v.is_finite())
}

// ---------------------------------------------------------------------------------------------
// World state messages
// ---------------------------------------------------------------------------------------------

/// The wire form of one parcel.
pub fn parcel_pose(p: &Parcel) -> ParcelPose {
    ParcelPose {
        id: p.id.0,
        flags: if p.is_attached() {
            parcel_flags::ATTACHED
        } else {
            0
        },
        size: [p.size.x, p.size.y, p.size.z],
        mass: p.mass,
        pose: pose_to_msg(&p.pose),
    }
}

/// Why a received world state was not applied; names the element at fault.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldStateError {
    /// The header's parcel count disagrees with the slice length.
    CountMismatch {
        /// `header.parcels`.
        header: u32,
        /// Elements in the slice.
        slice: usize,
    },
    /// A parcel value that cannot be used.
    BadParcel {
        /// Index in the slice.
        index: usize,
        /// The parcel's id.
        id: u32,
        /// The field at fault (`pose`, `size`, `mass`).
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// Two elements carry the same id.
    DuplicateId {
        /// Index of the second occurrence.
        index: usize,
        /// The id.
        id: u32,
    },
    /// The gripper pose in the header is not a finite rigid transform.
    BadGripperPose,
}

impl std::fmt::Display for WorldStateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WorldStateError::CountMismatch { header, slice } => write!(
                f,
                "world state: header announces {header} parcels, the slice holds {slice}"
            ),
            WorldStateError::BadParcel {
                index,
                id,
                field,
                reason,
            } => write!(
                f,
                "world state: parcel [{index}] (id {id}): `{field}` {reason}"
            ),
            WorldStateError::DuplicateId { index, id } => {
                write!(f, "world state: parcel [{index}] repeats id {id}")
            }
            WorldStateError::BadGripperPose => {
                write!(
                    f,
                    "world state: gripper_pose is not a finite rigid transform"
                )
            }
        }
    }
}

impl std::error::Error for WorldStateError {}

/// Replaces the parcels of `scene` (a sensor's local copy) by those of a received world
/// state. Everything is checked before anything changes: on error the scene is untouched.
pub fn apply_world_state(
    scene: &mut Scene,
    header: &SceneStateHeader,
    parcels: &[ParcelPose],
) -> Result<(), WorldStateError> {
    if header.parcels as usize != parcels.len() {
        return Err(WorldStateError::CountMismatch {
            header: header.parcels,
            slice: parcels.len(),
        });
    }
    let gripper = pose_from_msg(&header.gripper_pose).ok_or(WorldStateError::BadGripperPose)?;
    let mut out = Vec::with_capacity(parcels.len());
    let mut ids: Vec<u32> = Vec::with_capacity(parcels.len());
    for (index, m) in parcels.iter().enumerate() {
        let bad = |field: &'static str, reason: &str| WorldStateError::BadParcel {
            index,
            id: m.id,
            field,
            reason: reason.to_string(),
        };
        let pose =
            pose_from_msg(&m.pose).ok_or_else(|| bad("pose", "is not a finite rigid transform"))?;
        if !m.size.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(bad("size", "must have three finite edge lengths > 0"));
        }
        if !(m.mass.is_finite() && m.mass > 0.0) {
            return Err(bad("mass", "must be finite and > 0"));
        }
        ids.push(m.id);
        let state = if m.flags & parcel_flags::ATTACHED != 0 {
            ParcelState::Attached {
                grip: gripper.inverse() * pose,
            }
        } else {
            ParcelState::Free
        };
        out.push(Parcel {
            id: ParcelId(m.id),
            size: Vector3::from(m.size),
            mass: m.mass,
            pose,
            state,
        });
    }
    let mut sorted = ids.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        let id = w[0];
        let index = ids.iter().rposition(|&i| i == id).unwrap_or(0);
        return Err(WorldStateError::DuplicateId { index, id });
    }
    let list = scene.parcels_mut();
    list.clear();
    list.extend(out);
    scene.rebuild();
    Ok(())
}

/// [`apply_world_state`] of the parcels lying in the pile, leaving out the one the gripper
/// holds (it hangs from the gripper, out of the pile): what a copy of the pile for a scene
/// file or a rehearsed lift takes from the `world` port.
pub fn apply_pile_state(
    scene: &mut Scene,
    header: &SceneStateHeader,
    parcels: &[ParcelPose],
) -> Result<(), WorldStateError> {
    let free: Vec<ParcelPose> = parcels
        .iter()
        .filter(|p| p.flags & parcel_flags::ATTACHED == 0)
        .copied()
        .collect();
    let header = SceneStateHeader {
        parcels: free.len() as u32,
        ..*header
    };
    apply_world_state(scene, &header, &free)
}

// ---------------------------------------------------------------------------------------------
// The robot: flange pose from joint positions
// ---------------------------------------------------------------------------------------------

/// The robot arm placed in the cell: the KR 150's kinematics and the pose of its base frame
/// in the world, to turn joint positions into the flange pose T_WE.
#[derive(Debug, Clone)]
pub struct RobotMount {
    model: RobotModel,
    base: Isometry3<f64>,
}

impl RobotMount {
    /// The KR 150 R3100-2 with its base frame at `base` in the world.
    pub fn kr150(base: Isometry3<f64>) -> Result<Self, String> {
        let model = RobotModel::kr150_r3100_2().map_err(|e| e.to_string())?;
        Ok(RobotMount { model, base })
    }

    /// The KR 150 standing where the cell puts it: the world frame is the robot base frame,
    /// moved by the cell's `robot_base.pose` (identity in the reference cell).
    pub fn for_scene(scene: &Scene) -> Result<Self, String> {
        let base = scene
            .to_description()
            .robot_base
            .pose
            .to_isometry("robot_base.pose")
            .map_err(|e| e.to_string())?;
        Self::kr150(base)
    }

    /// The flange (`tool0`) pose T_WE in the world for joint positions `q`; `None` for a
    /// non-finite joint value.
    pub fn flange_pose(&self, q: &[f64; 6]) -> Option<Isometry3<f64>> {
        if !q.iter().all(|v| v.is_finite()) {
            return None;
        }
        let pose = self.base * self.model.fk_tool0(q);
        finite_pose(&pose).then_some(pose)
    }
}

// ---------------------------------------------------------------------------------------------
// The vacuum gripper
// ---------------------------------------------------------------------------------------------

/// The vacuum gripper as the scene sees it, as written in a config.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripperConfig {
    /// The TCP (centre of the cup's contact disc, z axis pointing out of the cup) in the
    /// flange frame.
    pub tool: PoseConfig,
    /// Radius of the cup's contact disc, metres; the whole disc must lie on the face.
    pub cup_radius: f64,
    /// Largest gap (or overlap) between disc and face that still seals, metres.
    pub seal_distance: f64,
    /// Largest angle between the cup axis and the face's inward normal, radians.
    pub seal_angle: f64,
    /// Attach only once the robot reports vacuum-ok (built up); `false` attaches as soon as
    /// the vacuum is on and the cup seals.
    pub require_vacuum_ok: bool,
}

impl Default for GripperConfig {
    fn default() -> Self {
        GripperConfig {
            tool: PoseConfig::from_xyz([0.0, 0.0, 0.25]),
            cup_radius: 0.03,
            seal_distance: 0.01,
            seal_angle: 0.2,
            require_vacuum_ok: true,
        }
    }
}

impl GripperConfig {
    /// Checks the values (field names prefixed by `field`) and builds the model.
    pub fn build(&self, field: &str) -> Result<GripperModel, ConfigError> {
        let tool = self
            .tool
            .to_isometry(&format!("{field}.tool"))
            .map_err(|e| scene_config_error(e, &format!("{field}.tool")))?;
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(
                    format!("{field}.{name}"),
                    format!("{v} must be finite and > 0"),
                ))
            }
        };
        positive("cup_radius", self.cup_radius)?;
        positive("seal_distance", self.seal_distance)?;
        positive("seal_angle", self.seal_angle)?;
        if self.seal_angle >= std::f64::consts::FRAC_PI_2 {
            return Err(ConfigError::new(
                format!("{field}.seal_angle"),
                "must be below π/2",
            ));
        }
        Ok(GripperModel {
            tool,
            cup_radius: self.cup_radius,
            seal_distance: self.seal_distance,
            cos_seal_angle: self.seal_angle.cos(),
            require_vacuum_ok: self.require_vacuum_ok,
        })
    }
}

fn scene_config_error(e: SceneError, field: &str) -> ConfigError {
    match e {
        SceneError::Invalid { field, reason } => ConfigError::new(field, reason),
        other => ConfigError::new(field, other.to_string()),
    }
}

/// The checked gripper: tool transform and seal model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperModel {
    /// Flange → TCP.
    pub tool: Isometry3<f64>,
    /// Cup disc radius, metres.
    pub cup_radius: f64,
    /// Largest gap that seals, metres.
    pub seal_distance: f64,
    /// Cosine of the largest seal angle.
    pub cos_seal_angle: f64,
    /// Attach only on vacuum-ok.
    pub require_vacuum_ok: bool,
}

impl Default for GripperModel {
    fn default() -> Self {
        GripperConfig::default()
            .build("gripper")
            .expect("the default gripper config is valid")
    }
}

/// A seal of the cup on a parcel's top face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seal {
    /// The parcel.
    pub parcel: ParcelId,
    /// Signed gap from the face to the disc centre along the face normal (negative: pressed
    /// into the face), metres.
    pub gap: f64,
}

/// The face of parcel `p` whose outward normal points most against `axis` (the cup's
/// approach direction): its local axis index, the sign of that axis, and the cosine between
/// `axis` and the face's inward normal.
fn face_towards(p: &Parcel, axis: &Vector3<f64>) -> (usize, f64, f64) {
    let r = p.pose.rotation.to_rotation_matrix();
    let facing = |k: usize, sign: f64| -sign * r.matrix().column(k).dot(axis);
    let (k, sign) = (0..3)
        .flat_map(|k| [(k, 1.0), (k, -1.0)])
        .max_by(|a, b| facing(a.0, a.1).total_cmp(&facing(b.0, b.1)))
        .unwrap_or((2, 1.0));
    (k, sign, facing(k, sign))
}

impl GripperModel {
    /// The parcel whose face the cup at `tcp` seals on: of each parcel's six faces the one
    /// facing the cup most directly, if the cup axis is within the seal angle of its inward
    /// normal, the disc centre within `seal_distance` of its plane and the whole disc inside
    /// it. Any face seals, not only the one facing up: a tilted parcel's side face, seen and
    /// approached along its normal, holds as well as a real cup holds on it. Attached parcels
    /// are ignored; of several candidates the one with the smallest gap wins.
    pub fn find_seal(&self, scene: &Scene, tcp: &Isometry3<f64>) -> Option<Seal> {
        let axis = tcp.rotation * Vector3::z();
        let centre = Point3::from(tcp.translation.vector);
        let mut best: Option<Seal> = None;
        for p in scene.parcels().iter().filter(|p| !p.is_attached()) {
            let Solid::Cuboid { half_extents: h } = p.solid() else {
                continue;
            };
            let (k, sign, cos) = face_towards(p, &axis);
            if cos < self.cos_seal_angle {
                continue;
            }
            let local = p.pose.inverse_transform_point(&centre);
            let gap = sign * local[k] - h[k];
            if gap.abs() > self.seal_distance {
                continue;
            }
            let on_face = (0..3)
                .filter(|&i| i != k)
                .all(|i| local[i].abs() <= h[i] - self.cup_radius);
            if !on_face {
                continue;
            }
            if best.is_none_or(|b| gap.abs() < b.gap.abs()) {
                best = Some(Seal { parcel: p.id, gap });
            }
        }
        best
    }

    /// Why the cup at `tcp` seals on no parcel, for the parcel whose surface is nearest to the
    /// cup's centre: the angle to its most directly facing face, the gap to that face and how
    /// far the disc reaches over the face's edges. `None` if there is no free parcel.
    ///
    /// ```
    /// use kiste_scene::component::GripperModel;
    /// use kiste_scene::{CellDescription, Contents, Scene};
    /// use nalgebra::{Isometry3, UnitQuaternion, Vector3};
    ///
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/cells/reference-cell.ron");
    /// let mut desc = CellDescription::load(path.as_ref())?;
    /// desc.contents = Contents::Parcels(Vec::new());
    /// let mut scene = Scene::load(&desc)?;
    /// scene.add_parcel(Vector3::new(0.4, 0.3, 0.2), 5.0, Isometry3::translation(2.0, 0.0, 0.12))?;
    /// // The cup pointing down, 5 mm in from the parcel's +x edge: the disc overhangs by 25 mm.
    /// let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    /// let tcp = Isometry3::from_parts(Vector3::new(2.195, 0.0, 0.22).into(), down);
    /// let g = GripperModel::default();
    /// assert!(g.find_seal(&scene, &tcp).is_none());
    /// assert!(g.explain_no_seal(&scene, &tcp).unwrap().contains("over the edge by 25.0 mm"));
    /// # Ok::<(), kiste_scene::SceneError>(())
    /// ```
    pub fn explain_no_seal(&self, scene: &Scene, tcp: &Isometry3<f64>) -> Option<String> {
        let axis = tcp.rotation * Vector3::z();
        let centre = Point3::from(tcp.translation.vector);
        let mut nearest: Option<(f64, String)> = None;
        for p in scene.parcels().iter().filter(|p| !p.is_attached()) {
            let Solid::Cuboid { half_extents: h } = p.solid() else {
                continue;
            };
            let local = p.pose.inverse_transform_point(&centre);
            let outside = Vector3::from_fn(|i, _| (local[i].abs() - h[i]).max(0.0)).norm();
            if nearest.as_ref().is_some_and(|(d, _)| *d <= outside) {
                continue;
            }
            let (k, sign, cos) = face_towards(p, &axis);
            let angle = cos.clamp(-1.0, 1.0).acos();
            let r = p.pose.rotation.to_rotation_matrix();
            let gap = sign * local[k] - h[k];
            let over: Vec<String> = (0..3)
                .filter(|&i| i != k)
                .map(|i| local[i].abs() - (h[i] - self.cup_radius))
                .filter(|o| *o > 0.0)
                .map(|o| format!("{:.1} mm", o * 1e3))
                .collect();
            let face = format!(
                "{}{}",
                if sign > 0.0 { '+' } else { '-' },
                ['x', 'y', 'z'][k]
            );
            let text = format!(
                "parcel {} (face {face}, {:.0}x{:.0} mm, its up axis {:.0}° from vertical): \
                 cup {:.1}° off the face normal (max {:.1}°), gap {:.1} mm (max {:.1}), \
                 disc over the edge by {}",
                p.id.0,
                2e3 * h[(k + 1) % 3],
                2e3 * h[(k + 2) % 3],
                r.matrix()[(2, 2)].clamp(-1.0, 1.0).acos().to_degrees(),
                angle.to_degrees(),
                self.cos_seal_angle.acos().to_degrees(),
                gap * 1e3,
                self.seal_distance * 1e3,
                if over.is_empty() {
                    "nothing".to_owned()
                } else {
                    over.join(" / ")
                }
            );
            nearest = Some((outside, text));
        }
        nearest.map(|(_, t)| t)
    }
}

// ---------------------------------------------------------------------------------------------
// The world owner's logic
// ---------------------------------------------------------------------------------------------

/// Something that changed the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WorldEvent {
    /// The gripper picked this parcel up.
    Attached(ParcelId),
    /// The free parcels were settled with physics (after a lift or a drop).
    Settled {
        /// Physics steps.
        steps: usize,
        /// Whether they came to rest within the step limit.
        at_rest: bool,
    },
    /// The parcel was put down at the drop-off and left the cell.
    Removed(ParcelId),
    /// The parcel was let go outside the drop-off and fell.
    Dropped(ParcelId),
    /// An operator took the parcel out by hand ([`SimWorld::remove_by_hand`]).
    RemovedByHand(ParcelId),
}

/// What one gripper update saw and did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GripperStep {
    /// The parcel the cup seals on (the held one while holding).
    pub sealed_on: Option<ParcelId>,
    /// What changed, in order.
    pub events: Vec<WorldEvent>,
    /// Whether a held parcel moved with the gripper.
    pub moved: bool,
}

#[derive(Debug, Clone, Copy)]
struct Held {
    id: ParcelId,
    grasp_at: Point3<f64>,
    settled_after_lift: bool,
}

/// The world owner: the scene plus the gripper's grip on it and a version counter.
#[derive(Debug)]
pub struct SimWorld {
    scene: Scene,
    gripper: GripperModel,
    settle_after_lift: f64,
    version: u64,
    held: Option<Held>,
    /// The lift's physics, from the first move of a held parcel until the pile settles.
    pushing: Option<Pushing>,
    tcp: Option<Isometry3<f64>>,
    /// Stamp of the last gripper update, nanoseconds.
    stamp_ns: Option<u64>,
    /// The vacuum has been on without a seal (reported when it goes off).
    unsealed_vacuum: bool,
    /// Parcels an operator took out by hand ([`SimWorld::remove_by_hand`]).
    removed_by_hand: u32,
}

impl SimWorld {
    /// Takes over `scene`; the others settle once a held parcel rose `settle_after_lift`
    /// metres from where it was grasped.
    pub fn new(scene: Scene, gripper: GripperModel, settle_after_lift: f64) -> Self {
        SimWorld {
            scene,
            gripper,
            settle_after_lift,
            version: 1,
            held: None,
            pushing: None,
            tcp: None,
            stamp_ns: None,
            unsealed_vacuum: false,
            removed_by_hand: 0,
        }
    }

    /// The current scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The gripper model.
    pub fn gripper(&self) -> &GripperModel {
        &self.gripper
    }

    /// Increments on every change; starts at 1.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The parcel the gripper holds.
    pub fn held(&self) -> Option<ParcelId> {
        self.held.map(|h| h.id)
    }

    /// The last TCP pose given to [`SimWorld::update_gripper`].
    pub fn tcp(&self) -> Option<Isometry3<f64>> {
        self.tcp
    }

    /// Ground truth of the current state.
    pub fn truth(&self) -> Truth {
        self.scene.truth()
    }

    /// Whether no free parcel is left inside the container (and none is held).
    pub fn container_empty(&self) -> bool {
        self.held.is_none()
            && self.scene.parcels_outside_container(0.05).len() == self.scene.parcels().len()
    }

    /// An operator takes parcel `id` out by hand (the semi-automatic mode's last resort):
    /// it leaves the cell, the others settle; a new version. The held parcel, or one not in
    /// the cell, is refused.
    pub fn remove_by_hand(&mut self, id: ParcelId) -> Result<Vec<WorldEvent>, SceneError> {
        if self.held.is_some_and(|h| h.id == id) {
            return Err(SceneError::AlreadyAttached(id));
        }
        self.scene.remove(id)?;
        self.removed_by_hand += 1;
        self.version += 1;
        let r = self.scene.settle();
        Ok(vec![
            WorldEvent::RemovedByHand(id),
            WorldEvent::Settled {
                steps: r.steps,
                at_rest: r.at_rest,
            },
        ])
    }

    /// Parcels an operator took out by hand so far.
    pub fn removed_by_hand(&self) -> u32 {
        self.removed_by_hand
    }

    /// Fills the emptied container again ([`Scene::refill`]); a new version. Returns the
    /// number of parcels now in the cell.
    pub fn refill(&mut self, generator: &GeneratorConfig) -> Result<usize, SceneError> {
        self.scene.refill(generator)?;
        self.version += 1;
        Ok(self.scene.parcels().len())
    }

    /// Follows the gripper: the TCP pose in the world and the robot's vacuum signals, one
    /// physics step after the last update ([`SimWorld::update_gripper_at`] with the time).
    pub fn update_gripper(
        &mut self,
        tcp: &Isometry3<f64>,
        vacuum_on: bool,
        vacuum_ok: bool,
    ) -> Result<GripperStep, SceneError> {
        self.update_gripper_at(None, tcp, vacuum_on, vacuum_ok)
    }

    /// Follows the gripper: the TCP pose in the world at `stamp_ns` and the robot's vacuum
    /// signals.
    ///
    /// Not holding: with the vacuum on (and built up, if the model requires it) and the cup
    /// sealed on a parcel's face, that parcel is attached. Holding: the parcel moves with
    /// the TCP, pushing the free parcels it touches with physics over the time since the
    /// last update ([`Scene::move_gripper_pushing`]); once it rose `settle_after_lift` the
    /// others settle and it moves without physics; when the vacuum goes off (or loses
    /// vacuum-ok) the parcel is released, removed over the drop-off zone, dropped (and the
    /// pile settled) anywhere else.
    pub fn update_gripper_at(
        &mut self,
        stamp_ns: Option<u64>,
        tcp: &Isometry3<f64>,
        vacuum_on: bool,
        vacuum_ok: bool,
    ) -> Result<GripperStep, SceneError> {
        let dt = match (stamp_ns, self.stamp_ns) {
            (Some(now), Some(last)) if now > last => (now - last) as f64 * 1e-9,
            _ => 0.0,
        };
        if stamp_ns.is_some() {
            self.stamp_ns = stamp_ns;
        }
        if !finite_pose(tcp) {
            return Err(SceneError::Invalid {
                field: "gripper_pose".into(),
                reason: "must be a finite rigid transform".into(),
            });
        }
        let mut step = GripperStep::default();
        let moved_tcp = self.tcp.is_none_or(|old| {
            (old.translation.vector - tcp.translation.vector).norm() > 1e-7
                || old.rotation.angle_to(&tcp.rotation) > 1e-7
        });
        self.tcp = Some(*tcp);
        let vacuum = vacuum_on && (vacuum_ok || !self.gripper.require_vacuum_ok);
        match self.held {
            None => {
                let seal = self.gripper.find_seal(&self.scene, tcp);
                step.sealed_on = seal.map(|s| s.parcel);
                // A vacuum switched on and off again without ever sealing is a failed grip:
                // say why, against the true parcel, where it was switched off.
                if vacuum_on && seal.is_none() {
                    self.unsealed_vacuum = true;
                } else {
                    if !vacuum_on && self.unsealed_vacuum {
                        let axis = tcp.rotation * Vector3::z();
                        let at = tcp.translation.vector;
                        tracing::info!(
                            "vacuum off without a seal, cup at ({:.3}, {:.3}, {:.3}) axis \
                             ({:.3}, {:.3}, {:.3}): {}",
                            at.x,
                            at.y,
                            at.z,
                            axis.x,
                            axis.y,
                            axis.z,
                            self.gripper
                                .explain_no_seal(&self.scene, tcp)
                                .unwrap_or_else(|| "no parcel".into())
                        );
                    }
                    self.unsealed_vacuum = false;
                }
                if let (Some(seal), true) = (seal, vacuum) {
                    self.scene.attach(seal.parcel, tcp)?;
                    let grasp_at = self
                        .scene
                        .parcel(seal.parcel)
                        .map(|p| Point3::from(p.pose.translation.vector))
                        .unwrap_or_else(|| Point3::from(tcp.translation.vector));
                    self.held = Some(Held {
                        id: seal.parcel,
                        grasp_at,
                        settled_after_lift: false,
                    });
                    step.events.push(WorldEvent::Attached(seal.parcel));
                    self.version += 1;
                }
            }
            Some(mut held) => {
                if moved_tcp {
                    if !held.settled_after_lift && self.pushing.is_none() {
                        self.pushing = self.scene.start_pushing();
                    }
                    match self.pushing.as_mut() {
                        Some(pushing) => self.scene.move_gripper_pushing(pushing, tcp, dt)?,
                        None => self.scene.move_gripper(tcp)?,
                    }
                    step.moved = true;
                    self.version += 1;
                }
                if !vacuum {
                    let over_drop_off = self
                        .scene
                        .parcel(held.id)
                        .is_some_and(|p| self.over_drop_off(&p.pose.translation.vector));
                    let mode = if over_drop_off {
                        ReleaseMode::Remove
                    } else {
                        ReleaseMode::Drop
                    };
                    self.scene.release(held.id, mode)?;
                    self.held = None;
                    self.pushing = None;
                    self.version += 1;
                    // Removed, the parcel may leave a neighbour that leaned on it (pushed up
                    // during the lift) without support; dropped, it falls itself.
                    step.events.push(if over_drop_off {
                        WorldEvent::Removed(held.id)
                    } else {
                        WorldEvent::Dropped(held.id)
                    });
                    let r = self.scene.settle();
                    step.events.push(WorldEvent::Settled {
                        steps: r.steps,
                        at_rest: r.at_rest,
                    });
                    return Ok(step);
                }
                step.sealed_on = Some(held.id);
                let lifted = self
                    .scene
                    .parcel(held.id)
                    .map(|p| p.pose.translation.vector.z - held.grasp_at.z)
                    .unwrap_or(0.0);
                if !held.settled_after_lift && lifted >= self.settle_after_lift {
                    self.pushing = None;
                    let r = self.scene.settle();
                    held.settled_after_lift = true;
                    self.held = Some(held);
                    self.version += 1;
                    step.events.push(WorldEvent::Settled {
                        steps: r.steps,
                        at_rest: r.at_rest,
                    });
                }
            }
        }
        Ok(step)
    }

    /// Whether a point lies above the drop-off zone's footprint.
    fn over_drop_off(&self, p: &Vector3<f64>) -> bool {
        let zone = self.scene.drop_off();
        let Solid::Cuboid { half_extents: h } = zone.solid else {
            return false;
        };
        let q = zone.pose.inverse_transform_point(&Point3::from(*p));
        q.x.abs() <= h.x && q.y.abs() <= h.y && q.z >= h.z - 0.05
    }

    /// The header of the current state message.
    pub fn header(&self, stamp_ns: u64) -> SceneStateHeader {
        // The scene keeps every parcel that left the cell; those taken out by hand are
        // counted apart.
        let truth_removed = self.scene.removed().len();
        let at_drop_off = truth_removed.saturating_sub(self.removed_by_hand as usize);
        SceneStateHeader {
            stamp_ns,
            version: self.version,
            parcels: self.scene.parcels().len() as u32,
            removed: at_drop_off.min(u32::MAX as usize) as u32,
            attached: self.held.map(|h| h.id.0).unwrap_or(NO_PARCEL),
            removed_by_hand: self.removed_by_hand,
            gripper_pose: self.tcp.map(|t| pose_to_msg(&t)).unwrap_or(Pose::IDENTITY),
            container_pose: pose_to_msg(&self.scene.container().pose),
        }
    }

    /// Writes the parcels into a loaned slice of exactly `self.scene().parcels().len()`
    /// elements (extra elements, if any, get default values).
    pub fn fill_parcels(&self, out: &mut [MaybeUninit<ParcelPose>]) {
        let mut parcels = self.scene.parcels().iter();
        for slot in out.iter_mut() {
            slot.write(parcels.next().map(parcel_pose).unwrap_or_default());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Ground truth as a file
// ---------------------------------------------------------------------------------------------

/// One parcel of a [`TruthRecord`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParcelTruthRecord {
    /// Parcel id.
    pub id: u32,
    /// Pose of its centre (exact quaternion form).
    pub pose: PoseConfig,
    /// Full edge lengths, metres.
    pub size: [f64; 3],
    /// Mass, kilograms.
    pub mass: f64,
    /// Whether the gripper holds it.
    pub attached: bool,
}

/// Ground truth as RON: what `kiste scan --truth` and the scene component's `truth_file`
/// write, for tests and evaluations (never for the vision pipeline).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthRecord {
    /// The cell's name.
    pub cell: String,
    /// World-state version this truth belongs to (0 for an offline scene).
    pub version: u64,
    /// Pose of the container frame (centre of its outer bottom face).
    pub container_pose: PoseConfig,
    /// Inner size of the container, metres.
    pub container_inner_size: [f64; 3],
    /// Parcels in the cell.
    pub parcels: Vec<ParcelTruthRecord>,
    /// Parcels removed so far.
    pub removed: usize,
}

impl TruthRecord {
    /// The record of `truth` for the cell named `cell`.
    pub fn new(cell: &str, version: u64, truth: &Truth) -> Self {
        let s = truth.container_inner_size;
        TruthRecord {
            cell: cell.to_string(),
            version,
            container_pose: PoseConfig::from_isometry(&truth.container_pose),
            container_inner_size: [s.x, s.y, s.z],
            parcels: truth
                .parcels
                .iter()
                .map(|p| ParcelTruthRecord {
                    id: p.id.0,
                    pose: PoseConfig::from_isometry(&p.pose),
                    size: [p.size.x, p.size.y, p.size.z],
                    mass: p.mass,
                    attached: p.attached,
                })
                .collect(),
            removed: truth.removed,
        }
    }

    /// Pretty RON text.
    pub fn to_ron_string(&self) -> Result<String, SceneError> {
        let pretty = ron::ser::PrettyConfig::new()
            .depth_limit(3)
            .struct_names(false);
        ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .to_string_pretty(self, pretty)
            .map_err(|e| SceneError::Serialize(e.to_string()))
    }

    /// Writes the record to `path` (through a temporary file, so readers never see half).
    pub fn save(&self, path: &Path) -> Result<(), SceneError> {
        let text = self.to_ron_string()?;
        let tmp = path.with_extension("ron.tmp");
        let io = |source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        };
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads a record written by [`TruthRecord::save`].
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(&text)
            .map_err(|e| SceneError::Parse {
                path: Some(path.to_path_buf()),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
    }
}

// ---------------------------------------------------------------------------------------------
// The component
// ---------------------------------------------------------------------------------------------

/// Configuration of the `scene` component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneComponentConfig {
    /// The cell or scene file (RON, `configs/cells/`), relative to the working directory of
    /// `kiste deploy`. A `Generate` cell is filled with physics at configure time; a scene
    /// written by `kiste scene generate` loads at once.
    pub scene: String,
    /// The vacuum gripper.
    pub gripper: GripperConfig,
    /// The other parcels settle once a held parcel rose this far, metres.
    pub settle_after_lift: f64,
    /// An unchanged state is republished after this long, seconds.
    pub republish_period: f64,
    /// Parcels the `world` port is sized for at start (more make it grow, off the fast path).
    pub max_parcels: usize,
    /// If set, the ground truth ([`TruthRecord`]) is written to this file at start and after
    /// every attach, release and settle.
    pub truth_file: Option<String>,
    /// Soak tests: seconds after the container was emptied until it is filled again by the
    /// cell file's generator (seed increased by one per refill); `None`: never. The cell
    /// file's contents must be `Generate`. `kiste deploy --refill` sets it.
    pub refill: Option<f64>,
    /// Generate this many parcels (at start and on every refill) instead of the cell file's
    /// `count`; the file's contents must be `Generate`. A short soak of the whole cycle
    /// through refills (CI) takes a few parcels.
    pub parcels: Option<usize>,
}

impl Default for SceneComponentConfig {
    fn default() -> Self {
        SceneComponentConfig {
            scene: String::new(),
            gripper: GripperConfig::default(),
            settle_after_lift: 0.05,
            republish_period: 1.0,
            max_parcels: 256,
            truth_file: None,
            refill: None,
            parcels: None,
        }
    }
}

/// The `scene` component: owns the world state (see the module documentation).
pub struct SceneComponent {
    config: SceneComponentConfig,
    gripper: GripperModel,
    robot: Input<RobotState>,
    /// An operator's parcels taken out by hand (the operator simulation's `take`).
    take: Input<HandRemoval>,
    world_out: SliceOutput<SceneStateHeader, ParcelPose>,
    contact: Output<GripperContact>,
    world: Option<SimWorld>,
    mount: Option<RobotMount>,
    published_version: u64,
    last_publish_ns: u64,
    /// `refill`: the cell file's generator and the refills done so far.
    refill: Option<(GeneratorConfig, u64)>,
    /// When the container was found empty (for `refill`).
    empty_since_ns: Option<u64>,
}

impl SceneComponent {
    /// The world, once configured.
    pub fn world(&self) -> Option<&SimWorld> {
        self.world.as_ref()
    }

    fn publish_world(&mut self, now_ns: u64) -> Result<(), ComponentError> {
        let Some(world) = &self.world else {
            return Ok(());
        };
        let header = world.header(now_ns);
        let n = world.scene().parcels().len();
        self.world_out.write_with(n, |h, out| {
            *h = header;
            world.fill_parcels(out);
        })?;
        self.published_version = world.version();
        self.last_publish_ns = now_ns;
        Ok(())
    }

    /// `refill`: fills the container again once it has been empty for the configured time.
    fn refill_if_due(&mut self, now_ns: u64) {
        let (Some(delay), Some((generator, done)), Some(world)) = (
            self.config.refill,
            self.refill.as_mut(),
            self.world.as_mut(),
        ) else {
            return;
        };
        if !world.container_empty() {
            self.empty_since_ns = None;
            return;
        }
        let since = *self.empty_since_ns.get_or_insert(now_ns);
        if now_ns.saturating_sub(since) < (delay * 1e9) as u64 {
            return;
        }
        *done += 1;
        let next = GeneratorConfig {
            seed: generator.seed.wrapping_add(*done),
            ..*generator
        };
        match world.refill(&next) {
            Ok(n) => tracing::info!(
                refill = *done,
                parcels = n,
                version = world.version(),
                "container refilled"
            ),
            Err(e) => tracing::warn!("refill {done} failed: {e}"),
        }
        self.empty_since_ns = None;
        self.write_truth();
    }

    fn write_truth(&self) {
        let (Some(path), Some(world)) = (&self.config.truth_file, &self.world) else {
            return;
        };
        let record = TruthRecord::new(world.scene().name(), world.version(), &world.truth());
        if let Err(e) = record.save(Path::new(path)) {
            tracing::warn!("ground truth not written: {e}");
        }
    }
}

impl Component for SceneComponent {
    const TYPE: &'static str = "scene";
    const SUMMARY: &'static str = "owns the simulated cell: follows the robot's gripper, attaches, releases and settles parcels, publishes the world state";
    type Config = SceneComponentConfig;

    fn default_activity() -> Activity {
        Activity::Triggered {
            by: vec!["robot".into()],
            timeout_ms: Some(100.0),
        }
    }

    fn check_config(c: &SceneComponentConfig) -> Result<(), ConfigError> {
        if c.scene.trim().is_empty() {
            return Err(ConfigError::new(
                "scene",
                "name the cell or scene file (e.g. \"configs/cells/reference-scene.ron\")",
            ));
        }
        c.gripper.build("gripper")?;
        if !(c.settle_after_lift.is_finite() && c.settle_after_lift >= 0.0) {
            return Err(ConfigError::new(
                "settle_after_lift",
                "must be finite and >= 0",
            ));
        }
        if !(c.republish_period.is_finite() && c.republish_period > 0.0) {
            return Err(ConfigError::new(
                "republish_period",
                "must be finite and > 0",
            ));
        }
        if c.max_parcels == 0 || c.max_parcels > 100_000 {
            return Err(ConfigError::new("max_parcels", "must be in 1..=100000"));
        }
        if c.truth_file.as_deref().is_some_and(|p| p.trim().is_empty()) {
            return Err(ConfigError::new("truth_file", "must not be empty"));
        }
        if c.refill
            .is_some_and(|d| !(d.is_finite() && (0.0..=3600.0).contains(&d)))
        {
            return Err(ConfigError::new(
                "refill",
                "must be Some(seconds) in [0, 3600] or None",
            ));
        }
        Ok(())
    }

    fn new(ports: &mut Ports, config: SceneComponentConfig) -> Result<Self, ComponentError> {
        let gripper = config
            .gripper
            .build("gripper")
            .unwrap_or_else(|_| GripperModel::default());
        Ok(SceneComponent {
            robot: ports.optional_input("robot")?,
            take: ports.optional_input("take")?,
            world_out: ports.slice_output("world", config.max_parcels.max(1))?,
            contact: ports.output("contact")?,
            gripper,
            config,
            world: None,
            mount: None,
            published_version: 0,
            last_publish_ns: 0,
            refill: None,
            empty_since_ns: None,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let gripper = self
            .config
            .gripper
            .build("gripper")
            .map_err(|e| ComponentError::new(e.to_string()))?;
        let mut desc = CellDescription::load(Path::new(&self.config.scene))
            .map_err(|e| ComponentError::new(format!("scene: {e}")))?;
        if let Some(n) = self.config.parcels {
            match &mut desc.contents {
                Contents::Generate(g) => g.count = n,
                Contents::Parcels(_) => {
                    return Err(ComponentError::new(format!(
                        "parcels: {} lists its parcels; a parcel count needs a `Generate` cell \
                         file",
                        self.config.scene
                    )));
                }
            }
        }
        let scene = Scene::load(&desc).map_err(|e| ComponentError::new(format!("scene: {e}")))?;
        let mount = RobotMount::for_scene(&scene)
            .map_err(|e| ComponentError::new(format!("robot model: {e}")))?;
        tracing::info!(
            cell = scene.name(),
            parcels = scene.parcels().len(),
            "scene loaded from {}",
            self.config.scene
        );
        self.refill = match self.config.refill {
            None => None,
            Some(_) => match desc.contents {
                Contents::Generate(g) => Some((g, 0)),
                Contents::Parcels(_) => {
                    return Err(ComponentError::new(format!(
                        "refill: {} lists its parcels; refilling needs a `Generate` cell file",
                        self.config.scene
                    )));
                }
            },
        };
        self.gripper = gripper;
        self.world = Some(SimWorld::new(scene, gripper, self.config.settle_after_lift));
        self.mount = Some(mount);
        self.write_truth();
        Ok(())
    }

    fn start(&mut self, cx: &Context) -> Result<(), ComponentError> {
        self.world_out.update_connections();
        self.contact.update_connections();
        self.publish_world(cx.now_ns)
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        let robot = self.robot.read();
        let fresh = robot.is_new();
        if let (Some(state), true) = (robot.value().copied(), fresh)
            && let (Some(world), Some(mount)) = (self.world.as_mut(), self.mount.as_ref())
        {
            match mount.flange_pose(&state.position) {
                Some(flange) => {
                    let tcp = flange * self.gripper.tool;
                    let step = world
                        .update_gripper_at(
                            Some(state.stamp_ns),
                            &tcp,
                            state.vacuum_on != 0,
                            state.vacuum_ok != 0,
                        )
                        .map_err(|e| ComponentError::new(format!("gripper: {e}")))?;
                    let held = world.held();
                    let contact = GripperContact {
                        stamp_ns: state.stamp_ns,
                        sealed: u32::from(step.sealed_on.is_some()),
                        parcel_id: step.sealed_on.map(|p| p.0).unwrap_or(NO_PARCEL),
                        attached: u32::from(held.is_some()),
                        reserved: 0,
                        tcp_pose: pose_to_msg(&tcp),
                    };
                    for e in &step.events {
                        tracing::info!(version = world.version(), "world: {e:?}");
                    }
                    let events = !step.events.is_empty();
                    self.contact.write(contact)?;
                    if events {
                        self.write_truth();
                    }
                }
                None => tracing::warn!("robot state with non-finite joint positions ignored"),
            }
        }
        if let Some(t) = self.take.read().new_value().copied()
            && let Some(world) = self.world.as_mut()
        {
            match world.remove_by_hand(ParcelId(t.parcel)) {
                Ok(events) => {
                    for e in &events {
                        tracing::info!(version = world.version(), "world: {e:?}");
                    }
                    self.write_truth();
                }
                // An id from outside: a warning, never a panic.
                Err(e) => tracing::warn!(
                    help = t.request_id,
                    "parcel {} not taken out by hand: {e}",
                    t.parcel
                ),
            }
        }
        self.refill_if_due(cx.now_ns);
        let version = self.world.as_ref().map(SimWorld::version).unwrap_or(0);
        let period_ns = (self.config.republish_period * 1e9) as u64;
        if version != self.published_version
            || cx.now_ns.saturating_sub(self.last_publish_ns) >= period_ns
        {
            self.publish_world(cx.now_ns)?;
        }
        Ok(())
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.world = None;
        self.mount = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{CellDescription, Contents};

    fn empty_cell() -> Scene {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/cells/reference-cell.ron"
        );
        let mut desc = CellDescription::load(path.as_ref()).unwrap();
        desc.contents = Contents::Parcels(Vec::new());
        Scene::load(&desc).unwrap()
    }

    /// Adds a free parcel of `size` and `mass` centred at `at` (world frame).
    fn put(scene: &mut Scene, size: [f64; 3], mass: f64, at: [f64; 3]) -> ParcelId {
        scene
            .add_parcel(
                Vector3::from(size),
                mass,
                Isometry3::translation(at[0], at[1], at[2]),
            )
            .unwrap()
    }

    fn down_at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        )
    }

    #[test]
    fn seal_needs_the_cup_on_the_top_face_and_aligned() {
        let mut scene = empty_cell();
        let id = put(&mut scene, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        let g = GripperModel::default();
        let seal = g.find_seal(&scene, &down_at(2.1, 0.05, 0.223)).unwrap();
        assert_eq!(seal.parcel, id);
        assert!((seal.gap - 0.003).abs() < 1e-9, "{}", seal.gap);
        // Too high above the face.
        assert!(g.find_seal(&scene, &down_at(2.0, 0.0, 0.24)).is_none());
        // Disc over the edge: x half extent 0.2, cup radius 0.03.
        assert!(g.find_seal(&scene, &down_at(2.18, 0.0, 0.22)).is_none());
        // Tilted by 0.3 rad > seal angle 0.2 rad.
        let tilted =
            down_at(2.0, 0.0, 0.22) * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3);
        assert!(g.find_seal(&scene, &tilted).is_none());
        // Pointing up: never.
        assert!(
            g.find_seal(&scene, &Isometry3::translation(2.0, 0.0, 0.22))
                .is_none()
        );
    }

    #[test]
    fn a_turned_parcel_seals_on_whichever_face_is_up() {
        let mut scene = empty_cell();
        // Lying on its side: the local y axis points up, the up face is 0.4 × 0.2.
        let pose = Isometry3::from_parts(
            Translation3::new(2.0, 0.0, 0.17),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2),
        );
        let id = scene
            .add_parcel(Vector3::new(0.4, 0.3, 0.2), 5.0, pose)
            .unwrap();
        let g = GripperModel::default();
        let seal = g.find_seal(&scene, &down_at(2.0, 0.0, 0.32)).unwrap();
        assert_eq!(seal.parcel, id);
        assert!(seal.gap.abs() < 1e-9);
    }

    #[test]
    fn a_tilted_parcel_seals_on_a_side_face_approached_along_its_normal() {
        let mut scene = empty_cell();
        // Tilted by 50° about x: the top face (local +z) leans 50° from up, the side face
        // local -y leans 40°. A cup along the top face's normal seals on the top face, one
        // along the side face's normal on the side face; one pointing straight down on neither.
        let tilt = 50f64.to_radians();
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt);
        let pose = Isometry3::from_parts(Translation3::new(2.0, 0.0, 0.4), rotation);
        let half = Vector3::new(0.2, 0.15, 0.1);
        let id = scene.add_parcel(half * 2.0, 5.0, pose).unwrap();
        let g = GripperModel::default();
        // Cup pointing along -normal, centred on the face.
        let cup_on = |normal: Vector3<f64>, depth: f64| {
            let n = rotation * normal;
            let centre = pose.translation.vector + n * depth;
            let down = UnitQuaternion::rotation_between(&Vector3::z(), &-n).unwrap();
            Isometry3::from_parts(Translation3::from(centre), down)
        };
        let top = g.find_seal(&scene, &cup_on(Vector3::z(), half.z)).unwrap();
        assert_eq!(top.parcel, id);
        assert!(top.gap.abs() < 1e-9, "{}", top.gap);
        let side = g.find_seal(&scene, &cup_on(-Vector3::y(), half.y)).unwrap();
        assert_eq!(side.parcel, id);
        assert!(side.gap.abs() < 1e-9, "{}", side.gap);
        let above = pose.translation.vector + Vector3::new(0.0, 0.0, 0.25);
        assert!(
            g.find_seal(&scene, &down_at(above.x, above.y, above.z))
                .is_none()
        );
    }

    #[test]
    fn an_emptied_container_is_refilled_with_new_ids() {
        let mut scene = empty_cell();
        let stray = put(&mut scene, [0.3, 0.3, 0.2], 3.0, [0.5, 1.5, 0.1]);
        let mut world = SimWorld::new(scene, GripperModel::default(), 0.05);
        assert!(
            world.container_empty(),
            "a parcel beside the container does not count"
        );
        let v0 = world.version();
        let generator = GeneratorConfig {
            count: 5,
            size_min: [0.15, 0.12, 0.10],
            size_max: [0.40, 0.35, 0.25],
            mass_min: 1.0,
            mass_max: 12.0,
            seed: 8,
            yaw_jitter: 0.3,
            tilt_jitter: 0.05,
        };
        assert_eq!(world.refill(&generator).unwrap(), 5);
        assert!(world.version() > v0);
        assert!(!world.container_empty());
        // the stray was cleared, and no id is reused
        let ids: Vec<u32> = world.scene().parcels().iter().map(|p| p.id.0).collect();
        assert!(ids.iter().all(|id| *id > stray.0), "{ids:?}");
        assert!(world.scene().parcels_outside_container(0.01).is_empty());
        assert_eq!(world.scene().removed().len(), 1);
    }

    #[test]
    fn an_operator_takes_a_parcel_out_by_hand_but_not_the_held_one() {
        let mut scene = empty_cell();
        let bottom = put(&mut scene, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        let top = put(&mut scene, [0.3, 0.3, 0.2], 3.0, [2.0, 0.0, 0.33]);
        let beside = put(&mut scene, [0.3, 0.3, 0.2], 3.0, [2.0, -0.4, 0.12]);
        assert!(scene.settle().at_rest);
        let mut world = SimWorld::new(scene, GripperModel::default(), 0.05);
        let v0 = world.version();
        let events = world.remove_by_hand(top).unwrap();
        assert!(
            matches!(events[..], [WorldEvent::RemovedByHand(id), WorldEvent::Settled { .. }] if id == top),
            "{events:?}"
        );
        assert!(world.version() > v0);
        assert!(world.scene().parcel(top).is_none());
        let header = world.header(0);
        assert_eq!(
            (header.parcels, header.removed, header.removed_by_hand),
            (2, 0, 1),
            "not counted as put down at the drop-off"
        );
        // Gone already, or held by the gripper: refused, nothing changes.
        assert!(matches!(
            world.remove_by_hand(top),
            Err(SceneError::UnknownParcel(_))
        ));
        let top_of_bottom = world.scene().parcel(bottom).unwrap().pose.translation.z + 0.1;
        world
            .update_gripper(&down_at(2.0, 0.0, top_of_bottom), true, true)
            .unwrap();
        assert_eq!(world.held(), Some(bottom));
        let v1 = world.version();
        assert!(matches!(
            world.remove_by_hand(bottom),
            Err(SceneError::AlreadyAttached(_))
        ));
        assert_eq!(world.version(), v1);
        world.remove_by_hand(beside).unwrap();
        assert_eq!(world.header(0).removed_by_hand, 2);
    }

    #[test]
    fn pick_lift_settle_and_remove_at_the_drop_off() {
        let mut scene = empty_cell();
        let low = put(&mut scene, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        // A second parcel beside it, which stays in the container.
        let other = put(&mut scene, [0.3, 0.3, 0.2], 3.0, [2.0, -0.4, 0.12]);
        let mut world = SimWorld::new(scene, GripperModel::default(), 0.05);
        let v0 = world.version();
        // Vacuum on but not built up: no attach.
        let step = world
            .update_gripper(&down_at(2.0, 0.0, 0.22), true, false)
            .unwrap();
        assert_eq!(step.sealed_on, Some(low));
        assert!(step.events.is_empty());
        assert_eq!(world.version(), v0);
        let step = world
            .update_gripper(&down_at(2.0, 0.0, 0.22), true, true)
            .unwrap();
        assert_eq!(step.events, vec![WorldEvent::Attached(low)]);
        // Lift by 3 cm: no settling yet; by 10 cm: the others settle once.
        let step = world
            .update_gripper(&down_at(2.0, 0.0, 0.25), true, true)
            .unwrap();
        assert!(step.moved && step.events.is_empty());
        let step = world
            .update_gripper(&down_at(2.0, 0.0, 0.32), true, true)
            .unwrap();
        assert!(
            matches!(step.events[..], [WorldEvent::Settled { .. }]),
            "{step:?}"
        );
        let step = world
            .update_gripper(&down_at(2.0, 0.0, 0.6), true, true)
            .unwrap();
        assert!(step.events.is_empty(), "settles only once per lift");
        let held = world.scene().parcel(low).unwrap();
        assert!((held.pose.translation.vector.z - 0.5).abs() < 1e-9);
        // Over the drop-off table (centre (0.2, -1.9), 0.75 m high), vacuum off: removed.
        world
            .update_gripper(&down_at(0.2, -1.9, 1.1), true, true)
            .unwrap();
        let before = world.version();
        let step = world
            .update_gripper(&down_at(0.2, -1.9, 1.1), false, false)
            .unwrap();
        assert!(
            matches!(
                step.events[..],
                [WorldEvent::Removed(id), WorldEvent::Settled { at_rest: true, .. }] if id == low
            ),
            "{step:?}"
        );
        assert!(world.version() > before);
        assert_eq!(world.held(), None);
        let truth = world.truth();
        assert_eq!(truth.removed, 1);
        assert_eq!(truth.parcels.len(), 1);
        assert_eq!(truth.parcels[0].id, other);
        let header = world.header(5);
        assert_eq!((header.parcels, header.removed), (1, 1));
        assert_eq!(header.attached, NO_PARCEL);
    }

    /// Penetration depth of two parcels (m; 0 when apart or touching).
    fn penetration(a: &Parcel, b: &Parcel) -> f64 {
        crate::scene::penetration(a, b, 0.0)
    }

    #[test]
    fn a_lifted_parcel_pushes_a_neighbour_resting_on_its_edge_aside() {
        // `low` and `support` on the floor 10 cm apart; `bridge` across the gap, 5 cm over
        // `low`'s edge.
        let mut scene = empty_cell();
        let low = put(&mut scene, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        put(&mut scene, [0.3, 0.3, 0.2], 5.0, [2.0, -0.4, 0.12]);
        let bridge = put(&mut scene, [0.3, 0.2, 0.1], 2.0, [2.0, -0.2, 0.275]);
        assert!(scene.settle().at_rest);
        let before = *scene.parcel(bridge).unwrap();
        assert!(before.pose.translation.z > 0.25, "the bridge rests on both");

        // Without physics the lifted parcel passes through the bridge: what the test is
        // about can happen.
        let mut teleported = scene.clone();
        let grip = down_at(2.0, 0.05, 0.22);
        teleported.attach(low, &grip).unwrap();
        teleported.move_gripper(&down_at(2.0, 0.05, 0.27)).unwrap();
        let (l, b) = (
            teleported.parcel(low).unwrap(),
            teleported.parcel(bridge).unwrap(),
        );
        assert!(penetration(l, b) > 0.02, "{}", penetration(l, b));

        // With physics (lifted 1 cm per 12 ms cycle), the bridge is pushed up and aside.
        let mut world = SimWorld::new(scene, GripperModel::default(), 0.3);
        let mut stamp = 1_000_000_000u64;
        let step = world
            .update_gripper_at(Some(stamp), &grip, true, true)
            .unwrap();
        assert_eq!(step.events, vec![WorldEvent::Attached(low)]);
        let mut deepest: f64 = 0.0;
        for i in 1..=25 {
            stamp += 12_000_000;
            let at = down_at(2.0, 0.05, 0.22 + 0.01 * i as f64);
            world
                .update_gripper_at(Some(stamp), &at, true, true)
                .unwrap();
            let scene = world.scene();
            let (l, b) = (scene.parcel(low).unwrap(), scene.parcel(bridge).unwrap());
            deepest = deepest.max(penetration(l, b));
        }
        assert!(deepest < 0.005, "the bridge overlapped by {deepest} m");
        let after = world.scene().parcel(bridge).unwrap();
        let moved = (after.pose.translation.vector - before.pose.translation.vector).norm()
            + after.pose.rotation.angle_to(&before.pose.rotation);
        assert!(moved > 0.01, "the bridge was not pushed ({moved})");
    }

    #[test]
    fn releasing_outside_the_drop_off_drops_and_settles() {
        let mut scene = empty_cell();
        let id = put(&mut scene, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        let mut world = SimWorld::new(scene, GripperModel::default(), 0.05);
        world
            .update_gripper(&down_at(2.0, 0.0, 0.22), true, true)
            .unwrap();
        world
            .update_gripper(&down_at(2.0, 0.2, 0.62), true, true)
            .unwrap();
        let step = world
            .update_gripper(&down_at(2.0, 0.2, 0.62), false, false)
            .unwrap();
        assert_eq!(step.events[0], WorldEvent::Dropped(id));
        assert!(matches!(
            step.events[1],
            WorldEvent::Settled { at_rest: true, .. }
        ));
        let p = world.scene().parcel(id).unwrap();
        assert!(!p.is_attached());
        // Back on the container's bottom (top face of the bottom at z = 0.02).
        assert!(
            (p.pose.translation.vector.z - 0.12).abs() < 0.01,
            "{}",
            p.pose.translation.vector.z
        );
        assert!((p.pose.translation.vector.y - 0.2).abs() < 0.02);
    }

    #[test]
    fn world_state_round_trips_and_rejects_bad_messages() {
        let mut owner = empty_cell();
        let a = put(&mut owner, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        put(&mut owner, [0.2, 0.2, 0.2], 2.0, [2.3, 0.4, 0.12]);
        let mut world = SimWorld::new(owner, GripperModel::default(), 0.05);
        world
            .update_gripper(&down_at(2.0, 0.0, 0.22), true, true)
            .unwrap();
        world
            .update_gripper(&down_at(2.0, 0.0, 0.5), true, true)
            .unwrap();
        let header = world.header(42);
        let mut slots = vec![MaybeUninit::uninit(); header.parcels as usize];
        world.fill_parcels(&mut slots);
        // SAFETY: fill_parcels initialised every slot.
        let parcels: Vec<ParcelPose> = slots
            .into_iter()
            .map(|s| unsafe { s.assume_init() })
            .collect();
        assert_eq!(header.attached, a.0);
        assert_eq!(parcels[0].flags, parcel_flags::ATTACHED);

        // A sensor's copy: the empty cell, brought up to date by the message.
        let mut copy = empty_cell();
        apply_world_state(&mut copy, &header, &parcels).unwrap();
        let same = |a: &Scene| {
            let (x, y) = (a.truth(), world.truth());
            x.parcels.len() == y.parcels.len()
                && x.parcels.iter().zip(&y.parcels).all(|(p, q)| {
                    p.id == q.id
                        && p.size == q.size
                        && p.attached == q.attached
                        && (p.pose.translation.vector - q.pose.translation.vector).norm() < 1e-12
                        && p.pose.rotation.angle_to(&q.pose.rotation) < 1e-9
                })
        };
        assert!(same(&copy));
        let ray = crate::Ray::new(Point3::new(2.0, 0.0, 3.0), -Vector3::z(), 10.0);
        let hit = copy.cast_ray(&ray).unwrap();
        assert!((hit.point.z - 0.5).abs() < 1e-4, "held parcel's top face");

        let mut bad = parcels.clone();
        bad[1].pose.qw = f64::NAN;
        let e = apply_world_state(&mut copy, &header, &bad).unwrap_err();
        assert!(e.to_string().contains("parcel [1]"), "{e}");
        let mut bad = parcels.clone();
        bad[1].size[2] = -0.1;
        assert!(matches!(
            apply_world_state(&mut copy, &header, &bad),
            Err(WorldStateError::BadParcel { field: "size", .. })
        ));
        let mut bad = parcels.clone();
        bad[1].id = bad[0].id;
        assert!(matches!(
            apply_world_state(&mut copy, &header, &bad),
            Err(WorldStateError::DuplicateId { index: 1, .. })
        ));
        assert!(matches!(
            apply_world_state(&mut copy, &header, &parcels[..1]),
            Err(WorldStateError::CountMismatch { .. })
        ));
        // Rejected messages leave the copy as it was.
        assert!(same(&copy));
    }

    #[test]
    fn robot_mount_gives_the_documented_flange_pose() {
        let m = RobotMount::kr150(Isometry3::identity()).unwrap();
        let h = std::f64::consts::FRAC_PI_2;
        let f = m.flange_pose(&[0.0, -h, h, 0.0, h, 0.0]).unwrap();
        assert!((f.translation.vector - Vector3::new(1.75, 0.0, 1.895)).norm() < 1e-9);
        // tool0's z axis points down there.
        assert!(((f.rotation * Vector3::z()) + Vector3::z()).norm() < 1e-9);
        assert!(
            m.flange_pose(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
                .is_none()
        );
    }

    #[test]
    fn truth_records_round_trip_through_files() {
        let mut scene = empty_cell();
        put(&mut scene, [0.4, 0.3, 0.2], 5.0, [2.0, 0.0, 0.12]);
        let record = TruthRecord::new(scene.name(), 3, &scene.truth());
        let path = std::env::temp_dir().join(format!("kiste-truth-{}.ron", std::process::id()));
        record.save(&path).unwrap();
        let back = TruthRecord::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back, record);
        let missing = TruthRecord::load(Path::new("/nonexistent/truth.ron")).unwrap_err();
        assert!(missing.to_string().contains("/nonexistent/truth.ron"));
    }

    #[test]
    fn config_checks_name_the_field() {
        let mut c = SceneComponentConfig::default();
        assert_eq!(SceneComponent::check_config(&c).unwrap_err().field, "scene");
        c.scene = "cell.ron".into();
        assert!(SceneComponent::check_config(&c).is_ok());
        c.gripper.cup_radius = f64::NAN;
        assert_eq!(
            SceneComponent::check_config(&c).unwrap_err().field,
            "gripper.cup_radius"
        );
        c.gripper.cup_radius = 0.03;
        c.gripper.tool.quat = Some([2.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            SceneComponent::check_config(&c).unwrap_err().field,
            "gripper.tool.quat"
        );
        let d = kiste_realtime::runner::describe::<SceneComponent>();
        let names: Vec<&str> = d.ports.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["robot", "take", "world", "contact"]);
    }
}
