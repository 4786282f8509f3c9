//! The simulated robot's own collision check: every cycle, independently of the planner, the
//! robot's links, its gripper and the parcel it holds against the *true* scene — the static
//! cell from the cell file and the parcels as the `scene` component owns them.
//!
//! The planner checks against what the sensors saw (a box hierarchy of a scan); this check
//! uses ground truth, so a collision the perception or the planner missed is still counted.
//! It is what makes "zero collisions" in a soak report mean something.
//!
//! Two tolerances keep grasping itself from counting as a collision, both configurable:
//! the last `tool_tip_clearance` of the gripper is not checked (the cup must touch the parcel
//! it seals on), and the held parcel is shrunk by `held_inflate` (a parcel lifted out of a
//! settled pile touches its neighbours by millimetres).
//!
//! ```
//! use kiste_robot_sim::collision::{CollisionCheckConfig, CollisionMonitor};
//! let config = CollisionCheckConfig {
//!     cell: "../../configs/cells/reference-cell.ron".into(),
//!     ..CollisionCheckConfig::default()
//! };
//! let mut monitor = CollisionMonitor::new(&config, "collision").unwrap();
//! // the KR 150 upright in its empty cell is free
//! let q = std::f64::consts::FRAC_PI_2;
//! assert!(monitor.check(&[0.0, -q, q, 0.0, 0.0, 0.0]).is_none());
//! assert_eq!(monitor.collisions(), 0);
//! ```

use kiste_collision_model::{
    CellGeometry, CollisionWorld, Contact, HeldParcel, Query, RobotCollider, RobotPart, ToolConfig,
};
use kiste_interfaces::{Joints, NO_PARCEL, ParcelPose, SceneStateHeader};
use kiste_realtime::ConfigError;
use kiste_scene::component::pose_from_msg as pose;
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

/// Configuration of the independent collision check (`collision` in the robot-sim config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionCheckConfig {
    /// The cell file (RON, `configs/cells/`) whose floor, walls, robot base, container and
    /// drop-off are the static obstacles; relative to the working directory.
    pub cell: String,
    /// The gripper's collision geometry (default: the 60 mm suction cup, TCP 0.25 m out of
    /// the flange, as the scene's gripper).
    #[serde(default)]
    pub tool: ToolConfig,
    /// The last this-many metres of the gripper are not checked: the cup touches the parcel
    /// it seals on.
    #[serde(default = "default_tip_clearance")]
    pub tool_tip_clearance: f64,
    /// Grows (> 0) or shrinks (< 0) the held parcel, metres.
    #[serde(default = "default_held_inflate")]
    pub held_inflate: f64,
}

fn default_tip_clearance() -> f64 {
    0.01
}

fn default_held_inflate() -> f64 {
    -0.005
}

impl Default for CollisionCheckConfig {
    fn default() -> Self {
        CollisionCheckConfig {
            cell: "configs/cells/reference-cell.ron".into(),
            tool: ToolConfig::default(),
            tool_tip_clearance: default_tip_clearance(),
            held_inflate: default_held_inflate(),
        }
    }
}

impl CollisionCheckConfig {
    /// Checks the values; `field` is the config section's name for errors.
    pub fn validate(&self, field: &str) -> Result<(), ConfigError> {
        if !(self.tool_tip_clearance.is_finite() && (0.0..=0.2).contains(&self.tool_tip_clearance))
        {
            return Err(ConfigError::new(
                format!("{field}.tool_tip_clearance"),
                format!("{} m must be in [0, 0.2] m", self.tool_tip_clearance),
            ));
        }
        if !(self.held_inflate.is_finite() && (-0.05..=0.05).contains(&self.held_inflate)) {
            return Err(ConfigError::new(
                format!("{field}.held_inflate"),
                format!("{} m must be in [-0.05, 0.05] m", self.held_inflate),
            ));
        }
        self.tool
            .build(&format!("{field}.tool"))
            .map_err(|e| ConfigError::new(format!("{field}.tool"), e.to_string()))?;
        Ok(())
    }
}

/// The check itself: the true world, the robot, and the counters.
#[derive(Debug, Clone)]
pub struct CollisionMonitor {
    world: CollisionWorld,
    robot: RobotCollider,
    query: Query,
    held_inflate: f64,
    /// The held parcel where the sample has it (pose, inflated half extents): checked there
    /// against the other parcels, which the scene pushes with physics from that pose.
    held_in_sample: Option<(Isometry3<f64>, Vector3<f64>)>,
    collisions: u64,
    colliding_cycles: u64,
    contact: Option<Contact>,
    version: Option<u64>,
    refused: u64,
    /// The held parcel's id and the TCP height when the scene first reported it held.
    held_since: Option<(u32, f64)>,
    /// The first collisions, for the stop report.
    first: [Option<FirstContact>; FIRST_CONTACTS],
}

/// A collision kept for the stop report: the contact, the robot's position, the position it
/// was commanded to then, the held parcel (its id and how far it had been lifted) if it was
/// the held parcel that hit, and when it began (wall clock, ns since the Unix epoch: the
/// components' logs carry the same clock).
type FirstContact = (Contact, Joints, Joints, Option<(u32, f64)>, u64);

/// `ns` since the Unix epoch as a UTC time of day, `hh:mm:ss.mmm`.
fn time_of_day(ns: u64) -> String {
    let ms = ns / 1_000_000;
    let s = ms / 1000;
    format!(
        "{:02}:{:02}:{:02}.{:03}",
        (s / 3600) % 24,
        (s / 60) % 60,
        s % 60,
        ms % 1000
    )
}

/// Collisions whose contact is kept for [`CollisionMonitor::first_contacts`].
pub const FIRST_CONTACTS: usize = 8;

impl CollisionMonitor {
    /// Loads the cell and builds the robot; errors name `field` (the config section).
    pub fn new(config: &CollisionCheckConfig, field: &str) -> Result<Self, ConfigError> {
        config.validate(field)?;
        let cell = CellGeometry::load(&config.cell)
            .map_err(|e| ConfigError::new(format!("{field}.cell"), e.to_string()))?;
        let tool = config
            .tool
            .build(&format!("{field}.tool"))
            .map_err(|e| ConfigError::new(format!("{field}.tool"), e.to_string()))?;
        let robot = RobotCollider::kr150(tool, &cell)
            .map_err(|e| ConfigError::new(format!("{field}.tool"), e.to_string()))?;
        Ok(CollisionMonitor {
            world: CollisionWorld::new(cell),
            robot,
            query: Query {
                tool_tip_clearance: config.tool_tip_clearance,
                held_vs_parcels: false,
                ..Query::default()
            },
            held_inflate: config.held_inflate,
            held_in_sample: None,
            collisions: 0,
            colliding_cycles: 0,
            contact: None,
            version: None,
            refused: 0,
            held_since: None,
            first: [None; FIRST_CONTACTS],
        })
    }

    /// Takes a `SceneState` sample: the container's true pose, every parcel not held, and the
    /// held one as part of the robot. A sample whose version was applied already is skipped;
    /// an invalid one is an error and the previous world stays. Runs in the robot's cycle:
    /// nothing here allocates once the world is sized, not even the error.
    pub fn apply_world(
        &mut self,
        header: &SceneStateHeader,
        parcels: &[ParcelPose],
    ) -> Result<(), &'static str> {
        if self.version == Some(header.version) {
            return Ok(());
        }
        let result = self.apply_new_world(header, parcels);
        if result.is_err() {
            self.refused += 1;
        }
        result
    }

    fn apply_new_world(
        &mut self,
        header: &SceneStateHeader,
        parcels: &[ParcelPose],
    ) -> Result<(), &'static str> {
        let container = pose(&header.container_pose).ok_or("container_pose is not finite")?;
        self.world
            .set_parcel_poses(parcels)
            .map_err(|_| "a parcel's pose or size is invalid")?;
        if container != *self.world.container_pose() {
            self.world.set_container_pose(&container);
        }
        self.query.held = None;
        self.held_in_sample = None;
        if header.attached == NO_PARCEL {
            self.held_since = None;
        } else {
            let tcp = pose(&header.gripper_pose).ok_or("gripper_pose is not finite")?;
            if self.held_since.is_none_or(|(id, _)| id != header.attached) {
                self.held_since = Some((header.attached, tcp.translation.z));
            }
            if let Some(p) = parcels.iter().find(|p| p.id == header.attached) {
                let at = pose(&p.pose).ok_or("the held parcel's pose is not finite")?;
                let mut held = HeldParcel::from_poses(&tcp, &at, Vector3::from(p.size));
                held.inflate = self.held_inflate;
                self.query.held = Some(held);
                self.held_in_sample = Some((at, held.half_extents()));
            }
        }
        self.version = Some(header.version);
        Ok(())
    }

    /// Checks the robot at `q`; returns the contact when a collision *starts* (the first
    /// colliding cycle after a free one), and counts it.
    pub fn check(&mut self, q: &Joints) -> Option<Contact> {
        self.check_following(q, q)
    }

    /// [`CollisionMonitor::check`] of the robot at `q` while it was commanded to `commanded`
    /// (the set-point it follows): the stop report then says whether the commanded position
    /// collided too (the path did) or only the actual one (the servo's lag cut a corner).
    pub fn check_following(&mut self, q: &Joints, commanded: &Joints) -> Option<Contact> {
        // A non-finite position is the limit check's business, not a collision.
        // The robot and the held parcel at `q` against everything but the parcels; the held
        // parcel against the parcels where the scene's physics had both (the parcels it
        // pushes follow the sample, not the robot's newer position).
        let contact = self
            .robot
            .first_collision(&self.world, q, &self.query)
            .ok()
            .flatten()
            .or_else(|| {
                let (at, half) = self.held_in_sample?;
                let obstacle = self.world.first_parcel_hit(&at, &half)?;
                Some(Contact {
                    part: RobotPart::Held,
                    obstacle,
                })
            });
        let started = contact.is_some() && self.contact.is_none();
        if contact.is_some() {
            self.colliding_cycles += 1;
        }
        if started {
            if let (Some(c), Some(slot)) = (contact, self.first.get_mut(self.collisions as usize)) {
                let held = (c.part == RobotPart::Held)
                    .then_some(self.held_since)
                    .flatten()
                    .map(|(id, z)| (id, self.robot.tcp(q).translation.z - z));
                // (A vDSO clock read: no allocation, no lock, no system call.)
                let now = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64);
                *slot = Some((c, *q, *commanded, held, now));
            }
            self.collisions += 1;
        }
        self.contact = contact;
        if started { contact } else { None }
    }

    /// Scene-state samples refused as invalid so far.
    pub fn refused_samples(&self) -> u64 {
        self.refused
    }

    /// Collisions so far (episodes: runs of colliding cycles).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Cycles spent in collision so far.
    pub fn colliding_cycles(&self) -> u64 {
        self.colliding_cycles
    }

    /// Whether the last checked position collided.
    pub fn in_collision(&self) -> bool {
        self.contact.is_some()
    }

    /// The first [`FIRST_CONTACTS`] collisions, described, with the robot's position then
    /// (for a report after the loop; allocates).
    pub fn first_contacts(&self) -> Vec<String> {
        self.first
            .iter()
            .flatten()
            .map(|(c, q, commanded, held, at)| {
                let t = self.robot.tcp(q).translation;
                let held = held
                    .map(|(id, lift)| format!("; parcel {id}, lifted {lift:.3} m"))
                    .unwrap_or_default();
                let following = if commanded == q {
                    String::new()
                } else {
                    let tc = self.robot.tcp(commanded).translation;
                    let there = match self.robot.first_collision(&self.world, commanded, &self.query)
                    {
                        Ok(Some(other)) => format!("collides too: {}", self.describe(&other)),
                        Ok(None) => "is free".to_string(),
                        Err(e) => format!("cannot be checked: {e}"),
                    };
                    format!(
                        "; commanded q = {commanded:.3?} (TCP {:.1} mm away), which {there}",
                        (tc.vector - t.vector).norm() * 1e3
                    )
                };
                format!(
                    "{} at q = {q:.3?} (TCP at ({:.3}, {:.3}, {:.3}){held}){following}, from {} UTC",
                    self.describe(c),
                    t.x,
                    t.y,
                    t.z,
                    time_of_day(*at)
                )
            })
            .collect()
    }

    /// A human description of a contact ("suction cup hits wall \"back fence\"").
    pub fn describe(&self, contact: &Contact) -> String {
        self.robot.describe(&self.world, contact)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kiste_interfaces::{Pose, parcel_flags};
    use nalgebra::Isometry3;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn a_contact_is_told_with_its_time_of_day() {
        let day = 86_400_000_000_000u64;
        let at = 20_000 * day + ((6 * 3600 + 43 * 60 + 32) * 1000 + 339) * 1_000_000 + 7;
        assert_eq!(time_of_day(at), "06:43:32.339");
        assert_eq!(time_of_day(0), "00:00:00.000");
    }

    fn monitor() -> CollisionMonitor {
        let config = CollisionCheckConfig {
            cell: concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../configs/cells/reference-cell.ron"
            )
            .into(),
            ..CollisionCheckConfig::default()
        };
        CollisionMonitor::new(&config, "collision").unwrap()
    }

    fn msg(p: &Isometry3<f64>) -> Pose {
        let q = p.rotation.quaternion();
        Pose {
            x: p.translation.x,
            y: p.translation.y,
            z: p.translation.z,
            qx: q.i,
            qy: q.j,
            qz: q.k,
            qw: q.w,
        }
    }

    fn header(version: u64, attached: u32) -> SceneStateHeader {
        SceneStateHeader {
            version,
            attached,
            container_pose: Pose {
                x: 2.0,
                ..Pose::IDENTITY
            },
            ..SceneStateHeader::default()
        }
    }

    /// Parcel 7 of `size`, centred at the TCP `tcp`.
    fn parcel_at(tcp: &Isometry3<f64>, size: [f64; 3]) -> ParcelPose {
        ParcelPose {
            id: 7,
            flags: 0,
            size,
            mass: 1.0,
            pose: Pose {
                x: tcp.translation.x,
                y: tcp.translation.y,
                z: tcp.translation.z,
                ..Pose::IDENTITY
            },
        }
    }

    #[test]
    fn the_stop_report_says_whether_the_commanded_position_collided_too() {
        let mut m = monitor();
        let upright = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0];
        let tcp = m.robot.tcp(&upright);
        let parcel = parcel_at(&tcp, [0.2, 0.2, 0.2]);
        m.apply_world(&header(1, NO_PARCEL), &[parcel]).unwrap();
        // Commanded a quarter turn of axis 1 away, clear of the parcel: only the lagging
        // actual position hit it.
        let away = [FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0];
        assert!(m.check_following(&upright, &away).is_some());
        assert!(m.check_following(&away, &away).is_none());
        // Commanded into it as well.
        assert!(m.check_following(&upright, &upright).is_some());
        let report = m.first_contacts();
        assert_eq!(report.len(), 2, "{report:?}");
        assert!(
            report[0].contains("commanded q") && report[0].contains("which is free"),
            "{}",
            report[0]
        );
        assert!(!report[1].contains("commanded q"), "{}", report[1]);
    }

    #[test]
    fn a_parcel_in_the_arms_way_is_a_collision_counted_once_per_episode() {
        let mut m = monitor();
        let upright = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0];
        assert!(m.check(&upright).is_none());
        // A parcel right at the gripper's TCP.
        let tcp = m.robot.tcp(&upright);
        let parcel = parcel_at(&tcp, [0.3, 0.3, 0.3]);
        m.apply_world(&header(1, NO_PARCEL), &[parcel]).unwrap();
        let c = m.check(&upright).expect("collision starts");
        assert!(m.describe(&c).contains("parcel"), "{}", m.describe(&c));
        assert!(m.check(&upright).is_none(), "the same episode");
        assert_eq!((m.collisions(), m.colliding_cycles()), (1, 2));
        // Held under the cup (its top face at the TCP), the parcel is part of the robot, not
        // an obstacle: no collision.
        let z = tcp.translation.vector - tcp.rotation * Vector3::z() * 0.15;
        let held = ParcelPose {
            flags: parcel_flags::ATTACHED,
            pose: Pose {
                x: z.x,
                y: z.y,
                z: z.z,
                ..parcel.pose
            },
            ..parcel
        };
        m.apply_world(&header_holding(2, &tcp), &[held]).unwrap();
        let c = m.check(&upright);
        assert!(!m.in_collision(), "{:?}", c.map(|c| m.describe(&c)));
        assert_eq!(m.collisions(), 1);
    }

    #[test]
    fn the_held_parcel_meets_the_other_parcels_where_the_sample_has_it() {
        let mut m = monitor();
        let upright = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, 0.0, 0.0];
        let tcp = m.robot.tcp(&upright);
        // Held in front of the cup (the tool points along +x here), and a neighbour 2 mm
        // below it in the same sample.
        let centre = tcp.translation.vector + tcp.rotation * Vector3::z() * 0.15;
        let at = |z: f64, flags: u32, id: u32| ParcelPose {
            id,
            flags,
            size: [0.3, 0.3, 0.3],
            mass: 1.0,
            pose: Pose {
                x: centre.x,
                y: centre.y,
                z,
                ..Pose::IDENTITY
            },
        };
        let held = at(centre.z, parcel_flags::ATTACHED, 7);
        m.apply_world(
            &header_holding(1, &tcp),
            &[held, at(centre.z - 0.302, 0, 8)],
        )
        .unwrap();
        // The robot moved on since the sample, 4 cm down towards the neighbour: the scene
        // pushes the neighbour from where the sample has the held parcel, so that is where
        // the pair is checked, and they do not overlap.
        let on = [0.0, -FRAC_PI_2 + 0.02, FRAC_PI_2, 0.0, 0.0, 0.0];
        assert!(tcp.translation.z - m.robot.tcp(&on).translation.z > 0.03);
        let c = m.check(&on);
        assert!(c.is_none(), "{:?}", c.map(|c| m.describe(&c)));
        // Overlapping by 2 cm in the sample itself: a collision of the held parcel.
        m.apply_world(&header_holding(2, &tcp), &[held, at(centre.z - 0.28, 0, 8)])
            .unwrap();
        let c = m.check(&on).expect("the sample's parcels overlap");
        assert_eq!(c.part, RobotPart::Held);
        assert!(m.describe(&c).contains("parcel 8"), "{}", m.describe(&c));
    }

    fn header_holding(version: u64, tcp: &Isometry3<f64>) -> SceneStateHeader {
        let mut h = header(version, 7);
        h.gripper_pose = msg(tcp);
        h
    }

    #[test]
    fn invalid_world_samples_are_refused_and_keep_the_previous_world() {
        let mut m = monitor();
        let mut bad = header(1, NO_PARCEL);
        bad.container_pose.x = f64::NAN;
        assert!(m.apply_world(&bad, &[]).is_err());
        let parcel = ParcelPose {
            id: 1,
            size: [f64::INFINITY, 0.1, 0.1],
            pose: Pose::IDENTITY,
            ..ParcelPose::default()
        };
        assert!(m.apply_world(&header(2, NO_PARCEL), &[parcel]).is_err());
        assert!(m.check(&[f64::NAN; 6]).is_none());
        assert_eq!(m.refused_samples(), 2);
    }

    #[test]
    fn config_errors_name_the_field() {
        let config = CollisionCheckConfig {
            tool_tip_clearance: -1.0,
            ..CollisionCheckConfig::default()
        };
        let e = config.validate("collision").unwrap_err().to_string();
        assert!(e.contains("collision.tool_tip_clearance"), "{e}");
        let config = CollisionCheckConfig {
            cell: "no/such/cell.ron".into(),
            ..CollisionCheckConfig::default()
        };
        let e = CollisionMonitor::new(&config, "collision")
            .unwrap_err()
            .to_string();
        assert!(e.contains("collision.cell"), "{e}");
    }
}
