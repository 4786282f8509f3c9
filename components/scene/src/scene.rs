//! The world state: static cell, container and parcels; mutation (attach, release, settle) and
//! queries (ray casts, ground truth, nearest surface).

use std::fmt;

use nalgebra::{Isometry3, Point3, Vector3};

use crate::config::{CellDescription, Contents, ParcelConfig, PhysicsConfig, PoseConfig, vec3};
use crate::error::{SceneError, invalid};
use crate::geometry::{
    ContainerGeometry, ObjectKind, SceneObject, Solid, SurfaceProjection, static_objects,
};
use crate::physics::{self, SettleReport};
use crate::raycast::{Hit, Ray, RayCaster, default_threads};

/// A stable parcel identifier (unique within one scene, never reused).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParcelId(pub u32);

impl fmt::Display for ParcelId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "parcel {}", self.0)
    }
}

/// Whether a parcel lies free (subject to physics) or hangs on the gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParcelState {
    /// Lying in the scene; `settle` moves it.
    Free,
    /// Held by the gripper: its pose is `gripper_pose * grip`.
    Attached {
        /// Pose of the parcel relative to the gripper frame.
        grip: Isometry3<f64>,
    },
}

/// What lifting a parcel straight up would do to the others ([`Scene::rehearse_lift`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftRehearsal {
    /// The deepest overlap of the lifted parcel with another one during the lift, metres (0:
    /// none).
    pub deepest: f64,
    /// The parcel it overlapped deepest, if any.
    pub against: Option<ParcelId>,
    /// How far the parcel that rose most rose, metres, once the others settled under the
    /// lifted one: one lying on it rides along, one leaning on its edge slides off.
    pub carried: f64,
    /// That parcel, if any rose.
    pub carried_parcel: Option<ParcelId>,
}

impl LiftRehearsal {
    /// Whether every other parcel gave way: none overlapped the lifted one, none rose more
    /// than `rise` with it.
    pub fn gives_way(&self, rise: f64) -> bool {
        self.deepest == 0.0 && self.carried <= rise
    }
}

/// How deep parcel `a`, shrunk by `shrink` on every side, overlaps parcel `b`, metres (0 when
/// apart or touching).
pub(crate) fn penetration(a: &Parcel, b: &Parcel, shrink: f64) -> f64 {
    use crate::convert::{to_pose, to_vector};
    let half = (a.size / 2.0).map(|h| (h - shrink).max(1e-4));
    let ca = parry3d::shape::Cuboid::new(to_vector(&half));
    let cb = parry3d::shape::Cuboid::new(to_vector(&(b.size / 2.0)));
    parry3d::query::contact(&to_pose(&a.pose), &ca, &to_pose(&b.pose), &cb, 0.0)
        .ok()
        .flatten()
        .map(|c| (-c.dist as f64).max(0.0))
        .unwrap_or(0.0)
}

/// A box-shaped parcel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parcel {
    /// Its identifier.
    pub id: ParcelId,
    /// Full edge lengths (x, y, z) in metres.
    pub size: Vector3<f64>,
    /// Mass in kilograms.
    pub mass: f64,
    /// Pose of the parcel's centre in the world frame.
    pub pose: Isometry3<f64>,
    /// Free or attached.
    pub state: ParcelState,
}

impl Parcel {
    /// The parcel's solid (centred at its pose).
    pub fn solid(&self) -> Solid {
        Solid::Cuboid {
            half_extents: self.size / 2.0,
        }
    }

    /// The eight corners in the world frame.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let h = self.size / 2.0;
        let mut out = [Point3::origin(); 8];
        for (i, c) in out.iter_mut().enumerate() {
            let sx = if i & 1 == 0 { -1.0 } else { 1.0 };
            let sy = if i & 2 == 0 { -1.0 } else { 1.0 };
            let sz = if i & 4 == 0 { -1.0 } else { 1.0 };
            *c = self.pose * Point3::new(sx * h.x, sy * h.y, sz * h.z);
        }
        out
    }

    /// Whether the gripper holds it.
    pub fn is_attached(&self) -> bool {
        matches!(self.state, ParcelState::Attached { .. })
    }
}

/// What `release` does with a parcel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReleaseMode {
    /// Take it out of the scene (put down at the drop-off and carried away).
    Remove,
    /// Let go where it is: it becomes free and the next `settle` lets it fall.
    Drop,
}

/// Ground truth of one parcel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParcelTruth {
    /// Its identifier.
    pub id: ParcelId,
    /// Pose of its centre in the world frame.
    pub pose: Isometry3<f64>,
    /// Full edge lengths in metres.
    pub size: Vector3<f64>,
    /// Mass in kilograms.
    pub mass: f64,
    /// Whether the gripper holds it.
    pub attached: bool,
}

/// A snapshot of everything a perception pipeline should find: for tests and evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Pose of the container frame (centre of the outer bottom face).
    pub container_pose: Isometry3<f64>,
    /// Inner size of the container (x, y, z) in metres.
    pub container_inner_size: Vector3<f64>,
    /// All parcels still in the scene.
    pub parcels: Vec<ParcelTruth>,
    /// How many parcels were removed so far.
    pub removed: usize,
}

/// Most physics steps one [`Scene::move_gripper_pushing`] takes (a longer gap between two
/// gripper poses is covered in this many steps).
const MAX_PUSH_STEPS: usize = 10;

/// The physics of a lift in progress ([`Scene::start_pushing`]): the held parcel as a
/// kinematic body, the free parcels as dynamic ones.
pub struct Pushing {
    sim: physics::Simulation,
    held: (ParcelId, physics::BodyRef),
    free: Vec<(ParcelId, physics::BodyRef)>,
}

impl fmt::Debug for Pushing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Pushing")
            .field("held", &self.held.0)
            .field("free", &self.free.len())
            .finish()
    }
}

/// The simulated cell.
///
/// A plain value (`Clone`); a physics world exists only during `settle`/`generate` and, held
/// by the caller, during a lift ([`Pushing`]), so a scene can be copied, compared and
/// serialised back to a [`CellDescription`].
#[derive(Debug, Clone)]
pub struct Scene {
    desc: CellDescription,
    container: ContainerGeometry,
    statics: Vec<SceneObject>,
    parcels: Vec<Parcel>,
    removed: Vec<Parcel>,
    next_id: u32,
    gripper: Option<Isometry3<f64>>,
    caster: RayCaster,
}

impl Scene {
    /// Builds a scene from a description: explicit parcels are placed as given (no physics);
    /// generator contents are dropped into the container with physics (see
    /// [`crate::generate`]).
    pub fn load(desc: &CellDescription) -> Result<Scene, SceneError> {
        desc.validate()?;
        let mut scene = Scene::empty(desc)?;
        match &desc.contents {
            Contents::Parcels(list) => {
                for (i, p) in list.iter().enumerate() {
                    let pose = p.pose.to_isometry(&format!("contents.parcels[{i}].pose"))?;
                    scene.push_parcel(vec3(p.size), p.mass, pose);
                }
                scene.rebuild();
            }
            Contents::Generate(g) => {
                crate::generate::fill(&mut scene, g)?;
            }
        }
        Ok(scene)
    }

    /// Fills an empty container again with generated parcels, settled with physics, their ids
    /// continuing after every id used so far (soak tests that keep a cell busy). Parcels still
    /// in the scene are removed first — after unloading only strays dropped beside the
    /// container can be left, which an operator would clear.
    pub fn refill(
        &mut self,
        generator: &crate::config::GeneratorConfig,
    ) -> Result<crate::generate::GenerateReport, SceneError> {
        if self.parcels.iter().any(Parcel::is_attached) {
            return Err(SceneError::Invalid {
                field: "refill".into(),
                reason: "the gripper holds a parcel".into(),
            });
        }
        let strays: Vec<ParcelId> = self.parcels.iter().map(|p| p.id).collect();
        for id in strays {
            self.remove(id)?;
        }
        crate::generate::fill(self, generator)
    }

    /// Loads a RON cell file (see [`Scene::load`]).
    pub fn load_file(path: &std::path::Path) -> Result<Scene, SceneError> {
        Scene::load(&CellDescription::load(path)?)
    }

    /// The static cell without parcels; `desc` must be validated.
    pub(crate) fn empty(desc: &CellDescription) -> Result<Scene, SceneError> {
        let container = ContainerGeometry::from_config(&desc.container)?;
        let statics = static_objects(desc, &container)?;
        let mut stored = desc.clone();
        stored.contents = Contents::Parcels(Vec::new());
        let caster = RayCaster::new(statics.iter());
        Ok(Scene {
            desc: stored,
            container,
            statics,
            parcels: Vec::new(),
            removed: Vec::new(),
            next_id: 0,
            gripper: None,
            caster,
        })
    }

    pub(crate) fn push_parcel(
        &mut self,
        size: Vector3<f64>,
        mass: f64,
        pose: Isometry3<f64>,
    ) -> ParcelId {
        let id = ParcelId(self.next_id);
        self.next_id += 1;
        self.parcels.push(Parcel {
            id,
            size,
            mass,
            pose,
            state: ParcelState::Free,
        });
        id
    }

    /// Rebuilds the ray-casting structure after parcels moved.
    pub(crate) fn rebuild(&mut self) {
        let parcel_objects: Vec<SceneObject> = self.parcels.iter().map(parcel_object).collect();
        self.caster = RayCaster::new(self.statics.iter().chain(parcel_objects.iter()));
    }

    pub(crate) fn parcels_mut(&mut self) -> &mut Vec<Parcel> {
        &mut self.parcels
    }

    /// Adds a free parcel at `pose` (centre, world frame) and returns its id.
    pub fn add_parcel(
        &mut self,
        size: Vector3<f64>,
        mass: f64,
        pose: Isometry3<f64>,
    ) -> Result<ParcelId, SceneError> {
        if !size.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(invalid(
                "parcel.size",
                "all edge lengths must be finite and > 0",
            ));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(invalid("parcel.mass", "must be finite and > 0"));
        }
        check_pose("parcel.pose", &pose)?;
        let id = self.push_parcel(size, mass, pose);
        self.rebuild();
        Ok(id)
    }

    /// The description of this scene with its parcels as explicit, exact poses (what
    /// `kiste scene generate` writes). Attached parcels are written where they hang.
    pub fn to_description(&self) -> CellDescription {
        let mut d = self.desc.clone();
        d.contents = Contents::Parcels(
            self.parcels
                .iter()
                .map(|p| ParcelConfig {
                    pose: PoseConfig::from_isometry(&p.pose),
                    size: [p.size.x, p.size.y, p.size.z],
                    mass: p.mass,
                })
                .collect(),
        );
        d
    }

    /// The cell's name.
    pub fn name(&self) -> &str {
        &self.desc.name
    }

    /// Physics parameters used by [`Scene::settle`].
    pub fn physics(&self) -> &PhysicsConfig {
        &self.desc.physics
    }

    /// The container.
    pub fn container(&self) -> &ContainerGeometry {
        &self.container
    }

    /// All parcels still in the scene, in id order.
    pub fn parcels(&self) -> &[Parcel] {
        &self.parcels
    }

    /// One parcel by id.
    pub fn parcel(&self, id: ParcelId) -> Option<&Parcel> {
        self.parcels.iter().find(|p| p.id == id)
    }

    /// Parcels removed so far, in removal order.
    pub fn removed(&self) -> &[Parcel] {
        &self.removed
    }

    /// Static objects: floor, walls, robot base, container parts, drop-off zone.
    pub fn static_objects(&self) -> &[SceneObject] {
        &self.statics
    }

    /// Every solid of the scene: static objects, then parcels.
    pub fn objects(&self) -> impl Iterator<Item = SceneObject> + '_ {
        self.statics
            .iter()
            .copied()
            .chain(self.parcels.iter().map(parcel_object))
    }

    /// The drop-off zone's box (centre pose and solid).
    pub fn drop_off(&self) -> SceneObject {
        *self
            .statics
            .iter()
            .find(|o| o.kind == ObjectKind::DropOff)
            .expect("static_objects always adds the drop-off zone")
    }

    /// Ground truth: container pose and size, parcel poses.
    pub fn truth(&self) -> Truth {
        Truth {
            container_pose: self.container.pose,
            container_inner_size: self.container.inner_size,
            parcels: self
                .parcels
                .iter()
                .map(|p| ParcelTruth {
                    id: p.id,
                    pose: p.pose,
                    size: p.size,
                    mass: p.mass,
                    attached: p.is_attached(),
                })
                .collect(),
            removed: self.removed.len(),
        }
    }

    /// Free parcels with a corner farther than `tolerance` outside the container's inner box.
    pub fn parcels_outside_container(&self, tolerance: f64) -> Vec<ParcelId> {
        self.parcels
            .iter()
            .filter(|p| !p.is_attached())
            .filter(|p| {
                !p.corners()
                    .iter()
                    .all(|c| self.container.inner_contains(c, tolerance))
            })
            .map(|p| p.id)
            .collect()
    }

    /// The current gripper pose, if a parcel was ever attached.
    pub fn gripper_pose(&self) -> Option<Isometry3<f64>> {
        self.gripper
    }

    /// Attaches a free parcel to the gripper at `gripper_pose` (world frame). From now on the
    /// parcel keeps its pose relative to the gripper; move it with [`Scene::move_gripper`].
    pub fn attach(
        &mut self,
        id: ParcelId,
        gripper_pose: &Isometry3<f64>,
    ) -> Result<(), SceneError> {
        check_pose("gripper_pose", gripper_pose)?;
        let parcel = self
            .parcels
            .iter_mut()
            .find(|p| p.id == id)
            .ok_or(SceneError::UnknownParcel(id))?;
        if parcel.is_attached() {
            return Err(SceneError::AlreadyAttached(id));
        }
        parcel.state = ParcelState::Attached {
            grip: gripper_pose.inverse() * parcel.pose,
        };
        self.gripper = Some(*gripper_pose);
        Ok(())
    }

    /// Moves the gripper: every attached parcel follows. A non-finite pose is rejected and
    /// changes nothing.
    pub fn move_gripper(&mut self, gripper_pose: &Isometry3<f64>) -> Result<(), SceneError> {
        check_pose("gripper_pose", gripper_pose)?;
        self.gripper = Some(*gripper_pose);
        let mut moved = false;
        for p in &mut self.parcels {
            if let ParcelState::Attached { grip } = p.state {
                p.pose = gripper_pose * grip;
                moved = true;
            }
        }
        if moved {
            self.rebuild();
        }
        Ok(())
    }

    /// Lets go of an attached parcel: removed from the scene (returned) or dropped in place.
    pub fn release(
        &mut self,
        id: ParcelId,
        mode: ReleaseMode,
    ) -> Result<Option<Parcel>, SceneError> {
        let index = self
            .parcels
            .iter()
            .position(|p| p.id == id)
            .ok_or(SceneError::UnknownParcel(id))?;
        if !self.parcels[index].is_attached() {
            return Err(SceneError::NotAttached(id));
        }
        let out = match mode {
            ReleaseMode::Remove => {
                let mut p = self.parcels.remove(index);
                p.state = ParcelState::Free;
                self.removed.push(p);
                Some(p)
            }
            ReleaseMode::Drop => {
                self.parcels[index].state = ParcelState::Free;
                None
            }
        };
        self.rebuild();
        Ok(out)
    }

    /// Removes a parcel directly (e.g. an operator takes it out by hand).
    pub fn remove(&mut self, id: ParcelId) -> Result<Parcel, SceneError> {
        let index = self
            .parcels
            .iter()
            .position(|p| p.id == id)
            .ok_or(SceneError::UnknownParcel(id))?;
        let mut p = self.parcels.remove(index);
        p.state = ParcelState::Free;
        self.removed.push(p);
        self.rebuild();
        Ok(p)
    }

    /// Starts physics for lifting the attached parcel out of the pile: it becomes a kinematic
    /// body that pushes the free parcels it touches ([`Scene::move_gripper_pushing`]). `None`
    /// while nothing is attached.
    ///
    /// A parcel in a settled pile touches its neighbours, and one may rest on its edge where no
    /// scan sees it; lifted as a teleported box it would pass through them. Real parcels are
    /// pushed aside; a neighbour that cannot give way (wedged against a wall) still overlaps
    /// the lifted parcel, and that is what the simulated robot counts as a collision.
    pub fn start_pushing(&self) -> Option<Pushing> {
        let held = self.parcels.iter().find(|p| p.is_attached())?;
        let mut sim = physics::Simulation::new(&self.statics, &self.desc.physics);
        let held_ref = sim.add_kinematic_parcel(held);
        let free = self
            .parcels
            .iter()
            .filter(|p| !p.is_attached())
            .map(|p| (p.id, sim.add_parcel(p)))
            .collect();
        Some(Pushing {
            sim,
            held: (held.id, held_ref),
            free,
        })
    }

    /// Moves the gripper as [`Scene::move_gripper`] does, with physics over `dt` seconds (at
    /// least one physics step): the attached parcel moves as a kinematic body of `pushing`
    /// and the free parcels take the poses the physics gives them. A `pushing` started for a
    /// parcel that is no longer attached moves nothing but the gripper.
    pub fn move_gripper_pushing(
        &mut self,
        pushing: &mut Pushing,
        gripper_pose: &Isometry3<f64>,
        dt: f64,
    ) -> Result<(), SceneError> {
        check_pose("gripper_pose", gripper_pose)?;
        self.gripper = Some(*gripper_pose);
        let (held_id, held_ref) = pushing.held;
        let Some(held) = self
            .parcels
            .iter_mut()
            .find(|p| p.id == held_id && p.is_attached())
        else {
            return Ok(());
        };
        let ParcelState::Attached { grip } = held.state else {
            return Ok(());
        };
        held.pose = gripper_pose * grip;
        let target = held.pose;
        let step = pushing.sim.time_step();
        let steps = if dt.is_finite() && dt > 0.0 {
            ((dt / step).round() as usize).clamp(1, MAX_PUSH_STEPS)
        } else {
            1
        };
        pushing.sim.move_kinematic(held_ref, &target, steps);
        for &(id, r) in &pushing.free {
            if let Some(p) = self
                .parcels
                .iter_mut()
                .find(|p| p.id == id && !p.is_attached())
            {
                p.pose = pushing.sim.pose(r);
            }
        }
        self.rebuild();
        Ok(())
    }

    /// Rehearses lifting parcel `id` straight up by `height` at `speed` (m/s), on a copy:
    /// the scene itself is unchanged. The lift runs the physics of a real one
    /// ([`Scene::start_pushing`]) in 12 ms steps: a neighbour resting on the parcel's edge is
    /// pushed aside, one that cannot give way (wedged against a wall, or held down by another)
    /// keeps overlapping it, which is what the simulated robot counts as a collision; one
    /// lying on it rides along. At the top the others settle, as the scene component lets
    /// them once a lift rose `settle_after_lift`. `tolerance` shrinks the lifted parcel on
    /// every side for the overlap (a parcel lifted out of a settled pile touches its
    /// neighbours by millimetres).
    ///
    /// ```
    /// use kiste_scene::{CellDescription, Contents, Scene};
    /// use nalgebra::{Isometry3, Vector3};
    ///
    /// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/cells/reference-cell.ron");
    /// let mut desc = CellDescription::load(path.as_ref())?;
    /// desc.contents = Contents::Parcels(Vec::new());
    /// let mut scene = Scene::load(&desc)?;
    /// let low = scene.add_parcel(Vector3::new(0.4, 0.3, 0.2), 5.0, Isometry3::translation(2.0, 0.0, 0.1))?;
    /// let top = scene.add_parcel(Vector3::new(0.3, 0.2, 0.1), 2.0, Isometry3::translation(2.0, 0.0, 0.25))?;
    /// assert!(scene.settle().at_rest);
    /// // Lifting the top parcel disturbs nothing; lifted, the one under it carries it along.
    /// assert!(scene.rehearse_lift(top, 0.3, 0.4, 0.005)?.gives_way(0.05));
    /// let under = scene.rehearse_lift(low, 0.3, 0.4, 0.005)?;
    /// assert_eq!(under.carried_parcel, Some(top));
    /// assert!(under.carried > 0.25 && !under.gives_way(0.05));
    /// # Ok::<(), kiste_scene::SceneError>(())
    /// ```
    pub fn rehearse_lift(
        &self,
        id: ParcelId,
        height: f64,
        speed: f64,
        tolerance: f64,
    ) -> Result<LiftRehearsal, SceneError> {
        const CYCLE: f64 = 0.012;
        if !(height.is_finite() && height >= 0.0) {
            return Err(invalid("height", "must be finite and >= 0"));
        }
        if !(speed.is_finite() && speed > 0.0) {
            return Err(invalid("speed", "must be finite and > 0"));
        }
        let start = self.parcel(id).ok_or(SceneError::UnknownParcel(id))?.pose;
        let mut copy = self.clone();
        copy.attach(id, &start)?;
        let mut pushing = copy.start_pushing().ok_or(SceneError::UnknownParcel(id))?;
        let steps = ((height / (speed * CYCLE)).ceil() as usize).max(1);
        let dt = height / speed / steps as f64;
        let mut out = LiftRehearsal {
            deepest: 0.0,
            against: None,
            carried: 0.0,
            carried_parcel: None,
        };
        for k in 1..=steps {
            let up = Vector3::z() * (height * k as f64 / steps as f64);
            let at = Isometry3::from_parts((start.translation.vector + up).into(), start.rotation);
            copy.move_gripper_pushing(&mut pushing, &at, dt)?;
            let Some(held) = copy.parcel(id) else { break };
            for other in copy.parcels.iter().filter(|p| p.id != id) {
                let depth = penetration(held, other, tolerance);
                if depth > out.deepest {
                    out.deepest = depth;
                    out.against = Some(other.id);
                }
            }
        }
        drop(pushing);
        copy.settle();
        for p in copy.parcels.iter().filter(|p| p.id != id) {
            let before = self
                .parcel(p.id)
                .map_or(p.pose.translation.z, |b| b.pose.translation.z);
            let rise = p.pose.translation.z - before;
            if rise > out.carried {
                out.carried = rise;
                out.carried_parcel = Some(p.id);
            }
        }
        Ok(out)
    }

    /// Lets the free parcels settle with physics until at rest (or the step limit); attached
    /// parcels stay fixed where the gripper holds them.
    pub fn settle(&mut self) -> SettleReport {
        let physics = self.desc.physics;
        let mut sim = physics::Simulation::new(&self.statics, &physics);
        let handles: Vec<_> = self.parcels.iter().map(|p| sim.add_parcel(p)).collect();
        let report = sim.run_until_rest();
        for (p, h) in self.parcels.iter_mut().zip(handles) {
            if !p.is_attached() {
                p.pose = sim.pose(h);
            }
        }
        self.rebuild();
        report
    }

    /// The first hit of a ray.
    pub fn cast_ray(&self, ray: &Ray) -> Option<Hit> {
        self.caster.cast(ray)
    }

    /// Casts many rays; `out[i]` receives the hit of `rays[i]`. Uses all cores for large
    /// batches.
    pub fn cast_rays(&self, rays: &[Ray], out: &mut [Option<Hit>]) -> Result<(), SceneError> {
        self.cast_rays_with_threads(rays, out, default_threads())
    }

    /// As [`Scene::cast_rays`] with an explicit upper bound on threads (1 = calling thread).
    pub fn cast_rays_with_threads(
        &self,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        threads: usize,
    ) -> Result<(), SceneError> {
        if rays.len() != out.len() {
            return Err(SceneError::LengthMismatch {
                expected: rays.len(),
                actual: out.len(),
            });
        }
        self.caster.cast_many(rays, out, threads);
        Ok(())
    }

    /// The nearest surface of any object to `p` (exact, f64): ground truth for measuring how
    /// far sensor points lie from the real surfaces.
    pub fn project_point(&self, p: &Point3<f64>) -> Option<(ObjectKind, SurfaceProjection)> {
        self.objects()
            .map(|o| (o.kind, o.solid.project(&o.pose, p)))
            .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance))
    }

    /// The AABB top (max z, world) over all free parcels, or `None` without parcels.
    pub fn pile_top(&self) -> Option<f64> {
        self.parcels
            .iter()
            .filter(|p| !p.is_attached())
            .flat_map(|p| p.corners())
            .map(|c| c.z)
            .max_by(f64::total_cmp)
    }
}

/// Rejects poses with NaN or infinite components (they would poison physics and the BVH).
fn check_pose(field: &str, pose: &Isometry3<f64>) -> Result<(), SceneError> {
    let finite = pose.translation.vector.iter().all(|v| v.is_finite())
        && pose.rotation.coords.iter().all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err(invalid(field, "must be a finite rigid transform"))
    }
}

/// The scene object of a parcel.
pub(crate) fn parcel_object(p: &Parcel) -> SceneObject {
    SceneObject {
        kind: ObjectKind::Parcel(p.id),
        solid: p.solid(),
        pose: p.pose,
    }
}
