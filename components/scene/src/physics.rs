//! Settling parcels with rapier3d: a temporary physics world built from the scene, stepped
//! until every parcel is at rest, then read back.
//!
//! Runs single-threaded with a fixed insertion order, so the same scene and parameters always
//! give bit-identical poses on the same machine.

use nalgebra::Isometry3;
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, Vector,
};

use crate::config::PhysicsConfig;
use crate::convert::{to_isometry, to_pose};
use crate::geometry::{SceneObject, Solid};
use crate::scene::Parcel;

/// How a settling run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettleReport {
    /// Physics steps taken.
    pub steps: usize,
    /// Simulated time in seconds.
    pub simulated_time: f64,
    /// Whether all parcels came to rest before the step limit.
    pub at_rest: bool,
    /// Largest parcel speed at the end, m/s.
    pub max_linear_speed: f64,
    /// Largest parcel angular speed at the end, rad/s.
    pub max_angular_speed: f64,
}

impl SettleReport {
    /// Combines two consecutive runs.
    pub(crate) fn then(self, next: SettleReport) -> SettleReport {
        SettleReport {
            steps: self.steps + next.steps,
            simulated_time: self.simulated_time + next.simulated_time,
            at_rest: next.at_rest,
            max_linear_speed: next.max_linear_speed,
            max_angular_speed: next.max_angular_speed,
        }
    }
}

/// A handle to a parcel inside a [`Simulation`].
#[derive(Debug, Clone, Copy)]
pub(crate) enum BodyRef {
    Dynamic(RigidBodyHandle),
    Fixed(ColliderHandle),
    /// A body moved by the caller ([`Simulation::move_kinematic`]) that pushes the dynamic
    /// ones out of its way.
    Kinematic(RigidBodyHandle),
}

/// A rapier world holding the static cell and some parcels.
pub(crate) struct Simulation {
    world: PhysicsWorld,
    config: PhysicsConfig,
    dynamic: Vec<RigidBodyHandle>,
}

impl Simulation {
    /// A world with the static objects as fixed colliders.
    pub(crate) fn new(statics: &[SceneObject], config: &PhysicsConfig) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = config.time_step as f32;
        world.integration_parameters.num_solver_iterations = config.solver_iterations;
        // Stiffer contacts than rapier's default (30 Hz): heavy parcels on parcels otherwise
        // rest with several millimetres of interpenetration.
        let f = config.contact_frequency as f32;
        world
            .integration_parameters
            .contact_softness
            .natural_frequency = f;
        world
            .integration_parameters
            .static_contact_softness
            .natural_frequency = 2.0 * f;
        // Recycled (stale) contacts let slowly sinking parcels wedge into each other.
        world.integration_parameters.contact_recycling = false;
        for o in statics {
            let builder = match o.solid {
                Solid::Cuboid { half_extents: h } => {
                    ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                        .position(to_pose(&o.pose))
                }
                Solid::Cylinder {
                    radius,
                    half_height,
                } => {
                    // rapier's cylinder axis is y; ours is z.
                    let y_to_z =
                        Isometry3::rotation(nalgebra::Vector3::x() * std::f64::consts::FRAC_PI_2);
                    ColliderBuilder::cylinder(half_height as f32, radius as f32)
                        .position(to_pose(&(o.pose * y_to_z)))
                }
            };
            world.colliders.insert(
                builder
                    .friction(config.friction as f32)
                    .restitution(config.restitution as f32),
            );
        }
        Simulation {
            world,
            config: *config,
            dynamic: Vec::new(),
        }
    }

    /// A parcel's box with the configured contact material.
    fn parcel_collider(&self, p: &Parcel) -> ColliderBuilder {
        let h = p.size / 2.0;
        ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
            .friction(self.config.friction as f32)
            .restitution(self.config.restitution as f32)
    }

    /// Adds a parcel: dynamic if free, a fixed collider if attached to the gripper.
    pub(crate) fn add_parcel(&mut self, p: &Parcel) -> BodyRef {
        let collider = self.parcel_collider(p);
        if p.is_attached() {
            BodyRef::Fixed(
                self.world
                    .colliders
                    .insert(collider.position(to_pose(&p.pose))),
            )
        } else {
            let body = RigidBodyBuilder::dynamic()
                .pose(to_pose(&p.pose))
                .linear_damping(0.05)
                .angular_damping(0.2);
            let (handle, _) = self.world.insert(body, collider.mass(p.mass as f32));
            self.dynamic.push(handle);
            BodyRef::Dynamic(handle)
        }
    }

    /// Adds an attached parcel as a kinematic body: moved with [`Simulation::move_kinematic`],
    /// it pushes the free parcels it touches (a parcel lifted out of the pile).
    pub(crate) fn add_kinematic_parcel(&mut self, p: &Parcel) -> BodyRef {
        let collider = self.parcel_collider(p);
        let body = RigidBodyBuilder::kinematic_position_based().pose(to_pose(&p.pose));
        let (handle, _) = self.world.insert(body, collider);
        BodyRef::Kinematic(handle)
    }

    /// Moves a kinematic body from where it is to `to` over `steps` physics steps (at least
    /// one), interpolated, so the bodies it pushes see a velocity rather than a jump.
    pub(crate) fn move_kinematic(&mut self, r: BodyRef, to: &Isometry3<f64>, steps: usize) {
        let BodyRef::Kinematic(h) = r else {
            return;
        };
        let from = to_isometry(self.world.bodies[h].position());
        let steps = steps.max(1);
        for i in 1..=steps {
            let t = i as f64 / steps as f64;
            // A half turn in one update has no unique interpolation: jump then.
            let pose = from.try_lerp_slerp(to, t, 1e-9).unwrap_or(*to);
            self.world.bodies[h].set_next_kinematic_position(to_pose(&pose));
            self.world.step();
        }
    }

    /// The physics time step, seconds.
    pub(crate) fn time_step(&self) -> f64 {
        self.config.time_step
    }

    /// The current pose of a parcel.
    pub(crate) fn pose(&self, r: BodyRef) -> Isometry3<f64> {
        match r {
            BodyRef::Dynamic(h) | BodyRef::Kinematic(h) => {
                to_isometry(self.world.bodies[h].position())
            }
            BodyRef::Fixed(h) => to_isometry(self.world.colliders[h].position()),
        }
    }

    fn max_speeds(&self) -> (f64, f64) {
        let mut lin: f64 = 0.0;
        let mut ang: f64 = 0.0;
        for &h in &self.dynamic {
            let b = &self.world.bodies[h];
            lin = lin.max(b.linvel().length() as f64);
            ang = ang.max(b.angvel().length() as f64);
        }
        (lin, ang)
    }

    /// Steps until all dynamic parcels stayed below the rest speeds for `rest_steps`
    /// consecutive steps, or `max_steps` were taken.
    pub(crate) fn run_until_rest(&mut self) -> SettleReport {
        let c = self.config;
        if self.dynamic.is_empty() {
            return SettleReport {
                steps: 0,
                simulated_time: 0.0,
                at_rest: true,
                max_linear_speed: 0.0,
                max_angular_speed: 0.0,
            };
        }
        let mut calm = 0;
        let mut steps = 0;
        let (mut lin, mut ang) = self.max_speeds();
        while steps < c.max_steps {
            self.world.step();
            steps += 1;
            (lin, ang) = self.max_speeds();
            if lin < c.rest_linear_speed && ang < c.rest_angular_speed {
                calm += 1;
                if calm >= c.rest_steps {
                    break;
                }
            } else {
                calm = 0;
            }
        }
        SettleReport {
            steps,
            simulated_time: steps as f64 * c.time_step,
            at_rest: calm >= c.rest_steps,
            max_linear_speed: lin,
            max_angular_speed: ang,
        }
    }
}
