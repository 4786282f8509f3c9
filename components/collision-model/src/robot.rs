//! The robot side of a check: the arm's link primitives (from the robot model), the gripper
//! body from the flange to the TCP, and optionally a held parcel, tested against a
//! [`CollisionWorld`] and against the arm's own upper links.

use std::fmt;

use kiste_robot_model::{DOF, Joints, Primitive, RobotModel};
use kiste_scene::PoseConfig;
use nalgebra::{Isometry3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::bvh::Aabb;
use crate::cell::{CellGeometry, ObstacleKind};
use crate::error::CollisionError;
use crate::world::{CollisionWorld, Prim};

/// Most link primitives a model may have (the KR 150 has 10): the self-collision pass keeps
/// the placed primitives in a fixed array so a check never allocates.
pub const MAX_LINK_SHAPES: usize = 32;

/// One cylinder of the gripper body along the flange's z axis (`tool0` frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolPart {
    /// A name for contacts and reports.
    pub name: String,
    /// Radius, metres.
    pub radius: f64,
    /// Start along the flange z axis, metres (0 = the flange face).
    pub from: f64,
    /// End along the flange z axis, metres.
    pub to: f64,
}

/// The gripper as a collision body, as written in a config: the TCP and the cylinders from
/// the flange to it. The default is the suction cup 60 gripper (`configs/grippers/
/// suction-cup-60.ron`: a 60 mm cup) on the scene's default tool, TCP 0.25 m out of the
/// flange: a 120 mm adapter/vacuum body up to 0.20 m and the cup (radius 30 mm) to the TCP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ToolConfig {
    /// The TCP in the flange (`tool0`) frame, z out of the cup.
    pub tcp: PoseConfig,
    /// The body's cylinders; the part reaching farthest is the tip that
    /// [`Query::tool_tip_clearance`] shortens.
    pub parts: Vec<ToolPart>,
}

impl Default for ToolConfig {
    fn default() -> Self {
        ToolConfig {
            tcp: PoseConfig::from_xyz([0.0, 0.0, 0.25]),
            parts: vec![
                ToolPart {
                    name: "gripper body".to_owned(),
                    radius: 0.06,
                    from: 0.0,
                    to: 0.20,
                },
                ToolPart {
                    name: "suction cup".to_owned(),
                    radius: 0.03,
                    from: 0.20,
                    to: 0.25,
                },
            ],
        }
    }
}

impl ToolConfig {
    /// Checks the values (errors name `prefix.parts[i].radius`, ...) and builds the geometry.
    pub fn build(&self, prefix: &str) -> Result<ToolGeometry, CollisionError> {
        let tcp = self
            .tcp
            .to_isometry(&format!("{prefix}.tcp"))
            .map_err(|e| CollisionError::invalid(format!("{prefix}.tcp"), e.to_string()))?;
        if self.parts.len() > 16 {
            return Err(CollisionError::invalid(
                format!("{prefix}.parts"),
                format!("{} parts, at most 16", self.parts.len()),
            ));
        }
        for (i, p) in self.parts.iter().enumerate() {
            let f = |name: &str| format!("{prefix}.parts[{i}].{name}");
            if !(p.radius.is_finite() && p.radius > 0.0) {
                return Err(CollisionError::invalid(
                    f("radius"),
                    format!("{} must be finite and > 0", p.radius),
                ));
            }
            if !(p.from.is_finite() && p.to.is_finite()) {
                return Err(CollisionError::invalid(
                    f("from"),
                    "from and to must be finite",
                ));
            }
            if p.to <= p.from {
                return Err(CollisionError::invalid(
                    f("to"),
                    format!("{} must be beyond from ({})", p.to, p.from),
                ));
            }
        }
        Ok(ToolGeometry {
            tcp,
            parts: self.parts.clone(),
        })
    }
}

/// The checked gripper geometry (see [`ToolConfig`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolGeometry {
    tcp: Isometry3<f64>,
    parts: Vec<ToolPart>,
}

impl Default for ToolGeometry {
    fn default() -> Self {
        Self::suction_cup_60()
    }
}

impl ToolGeometry {
    /// The suction cup 60 gripper ([`ToolConfig::default`]).
    pub fn suction_cup_60() -> Self {
        ToolConfig::default()
            .build("tool")
            .expect("the default tool config is valid")
    }

    /// No gripper body at all, the TCP at the flange (for tests and bare-arm checks).
    pub fn none() -> Self {
        ToolGeometry {
            tcp: Isometry3::identity(),
            parts: Vec::new(),
        }
    }

    /// The TCP in the flange (`tool0`) frame.
    pub fn tcp(&self) -> &Isometry3<f64> {
        &self.tcp
    }

    /// The body's cylinders.
    pub fn parts(&self) -> &[ToolPart] {
        &self.parts
    }

    /// How far the body reaches along the flange z axis (the tip), metres.
    pub fn tip(&self) -> f64 {
        self.parts.iter().map(|p| p.to).fold(0.0, f64::max)
    }
}

/// A parcel hanging at the TCP: a box of `size` whose centre is at `grip` in the TCP frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldParcel {
    /// Full edge lengths, metres.
    pub size: Vector3<f64>,
    /// Pose of the parcel's centre in the TCP frame.
    pub grip: Isometry3<f64>,
    /// Added on every side of the box, metres: > 0 for a safety distance, < 0 to tolerate
    /// the millimetre contacts of a parcel lifted out of a settled pile (true-scene checks).
    pub inflate: f64,
}

impl HeldParcel {
    /// A parcel gripped on a face by a suction cup: its centre `depth / 2` along the TCP's z
    /// axis (into the parcel), edges along the TCP axes (`size.z` = depth).
    pub fn under_cup(size: Vector3<f64>) -> Self {
        HeldParcel {
            size,
            grip: Isometry3::translation(0.0, 0.0, size.z / 2.0),
            inflate: 0.0,
        }
    }

    /// Half edge lengths with `inflate` added (never below a micrometre).
    pub fn half_extents(&self) -> Vector3<f64> {
        (self.size / 2.0).map(|v| (v + self.inflate).max(1e-6))
    }

    /// From the TCP and parcel poses at the moment of the grasp (both world frame).
    pub fn from_poses(tcp: &Isometry3<f64>, parcel: &Isometry3<f64>, size: Vector3<f64>) -> Self {
        HeldParcel {
            size,
            grip: tcp.inverse() * parcel,
            inflate: 0.0,
        }
    }
}

/// An oriented box in the world (usually the grasped parcel as vision saw it, slightly
/// grown): contents boxes touching it are not checked against the gripper and the held
/// parcel, so the cup may touch the grasped surface and the parcel may leave the box it
/// was scanned in. The arm's links are still checked against them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspZone {
    /// Centre pose in the world.
    pub pose: Isometry3<f64>,
    /// Half edge lengths, metres.
    pub half_extents: Vector3<f64>,
}

/// What a check includes beyond the bare arm and gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Query {
    /// The gripper body is shortened by this much at its tip, metres: the last centimetres
    /// of an approach (cup onto the surface) are checked with the cup ending this far
    /// before the TCP. 0 = the full gripper.
    pub tool_tip_clearance: f64,
    /// A parcel held at the TCP, checked like a part of the robot.
    pub held: Option<HeldParcel>,
    /// Contents boxes touching this zone are ignored for the gripper and the held parcel.
    pub grasp_zone: Option<GraspZone>,
    /// Every link, gripper and held-parcel primitive is grown by this, metres (a safety
    /// distance; 0 = exact primitives).
    pub padding: f64,
    /// Also check the gripper and the held parcel against the arm's base, carousel, rocker
    /// and forearm (links on bodies 0–3; the held parcel also against the wrist housing).
    pub self_collision: bool,
    /// Check the held parcel against the world's true-scene parcels (`false`: only against
    /// the rest). A true-scene check whose parcels are pushed by the held one with physics
    /// checks that pair where the physics had both ([`CollisionWorld::first_parcel_hit`]),
    /// not where the robot's newer position puts the held one.
    ///
    /// [`CollisionWorld::first_parcel_hit`]: crate::CollisionWorld::first_parcel_hit
    pub held_vs_parcels: bool,
}

impl Default for Query {
    fn default() -> Self {
        Query {
            tool_tip_clearance: 0.0,
            held: None,
            grasp_zone: None,
            padding: 0.0,
            self_collision: true,
            held_vs_parcels: true,
        }
    }
}

impl Query {
    /// The default query carrying `held`.
    pub fn holding(held: HeldParcel) -> Self {
        Query {
            held: Some(held),
            ..Query::default()
        }
    }
}

/// A part of the robot in a [`Contact`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotPart {
    /// A chain link, by index into [`RobotModel::links`].
    Link(u32),
    /// A gripper part, by index into [`ToolGeometry::parts`].
    Tool(u32),
    /// The held parcel.
    Held,
}

/// A collision found by a check: which robot part hit which obstacle (for self-collisions
/// the obstacle is [`ObstacleKind::RobotLink`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Contact {
    /// The robot's part.
    pub part: RobotPart,
    /// What it hit.
    pub obstacle: ObstacleKind,
}

impl fmt::Display for Contact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?} hits {}", self.part, self.obstacle)
    }
}

/// One link primitive relative to its body, with what it must not be checked against.
#[derive(Debug, Clone, Copy)]
struct LinkPart {
    link: usize,
    body: usize,
    local: Isometry3<f64>,
    prim: Prim,
}

fn prim_of(p: &Primitive) -> Prim {
    match *p {
        Primitive::Box { size } => Prim::Cuboid { half: size / 2.0 },
        Primitive::Cylinder { radius, length } => Prim::Cylinder {
            radius,
            half_height: length / 2.0,
        },
        Primitive::Sphere { radius } => Prim::Ball { radius },
        Primitive::Capsule { radius, length } => Prim::Capsule {
            radius,
            half_height: length / 2.0,
        },
    }
}

/// The arm with its gripper, placed in the cell: checks joint configurations and joint-space
/// segments against a [`CollisionWorld`]. Immutable and allocation-free per check, so one
/// collider serves a 12 ms loop or several planner threads.
#[derive(Debug, Clone)]
pub struct RobotCollider {
    model: RobotModel,
    base: Isometry3<f64>,
    parts: Vec<LinkPart>,
    tool: ToolGeometry,
}

/// Bodies whose links the gripper is checked against (base, carousel, rocker, forearm).
const TOOL_SELF_BODIES: usize = 3;
/// Bodies whose links the held parcel is checked against (plus the wrist housing).
const HELD_SELF_BODIES: usize = 4;

impl RobotCollider {
    /// The arm of `model` with `tool`, its base frame at the world origin.
    pub fn new(model: RobotModel, tool: ToolGeometry) -> Result<Self, CollisionError> {
        let shapes = model.body_shapes();
        if shapes.len() > MAX_LINK_SHAPES {
            return Err(CollisionError::invalid(
                "robot model",
                format!(
                    "{} link primitives, at most {MAX_LINK_SHAPES}",
                    shapes.len()
                ),
            ));
        }
        let parts = shapes
            .iter()
            .map(|s| LinkPart {
                link: s.link,
                body: s.body,
                local: s.local,
                prim: prim_of(&s.primitive),
            })
            .collect();
        Ok(RobotCollider {
            model,
            base: Isometry3::identity(),
            parts,
            tool,
        })
    }

    /// The arm standing where `cell` puts it (`robot_base.pose`).
    pub fn for_cell(
        model: RobotModel,
        tool: ToolGeometry,
        cell: &CellGeometry,
    ) -> Result<Self, CollisionError> {
        let mut c = Self::new(model, tool)?;
        c.base = *cell.robot_base();
        Ok(c)
    }

    /// The KR 150 R3100-2 with `tool`, standing where `cell` puts it.
    pub fn kr150(tool: ToolGeometry, cell: &CellGeometry) -> Result<Self, CollisionError> {
        let model = RobotModel::kr150_r3100_2()
            .map_err(|e| CollisionError::invalid("robot model", e.to_string()))?;
        Self::for_cell(model, tool, cell)
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The gripper geometry.
    pub fn tool(&self) -> &ToolGeometry {
        &self.tool
    }

    /// The robot base frame in the world.
    pub fn base(&self) -> &Isometry3<f64> {
        &self.base
    }

    /// The TCP of the gripper in the world at `q`.
    pub fn tcp(&self, q: &Joints) -> Isometry3<f64> {
        self.base * self.model.fk_tool0(q) * self.tool.tcp
    }

    /// The inverse kinematics for a TCP pose in the world, nearest to `seed` (`None`: not
    /// reachable within the joint limits).
    pub fn ik_tcp(&self, tcp: &Isometry3<f64>, seed: &Joints) -> Option<Joints> {
        let tool0 = self.base.inverse() * tcp * self.tool.tcp.inverse();
        self.model.ik_nearest(&tool0, seed)
    }

    /// The first collision at `q`, or `None` when free. Order: links against the world, the
    /// gripper, the held parcel. A non-finite `q` is an error (data from outside).
    pub fn first_collision(
        &self,
        world: &CollisionWorld,
        q: &Joints,
        query: &Query,
    ) -> Result<Option<Contact>, CollisionError> {
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(CollisionError::invalid(
                format!("q[{i}]"),
                format!("{} is not finite", q[i]),
            ));
        }
        check_query(query)?;
        let bodies = self.model.fk_links(q);
        let mut placed = [(
            Prim::Ball { radius: 0.0 },
            Isometry3::identity(),
            0usize,
            0usize,
        ); MAX_LINK_SHAPES];
        let mut n = 0;
        let pad = query.padding;
        for part in &self.parts {
            let pose = self.base * bodies[part.body] * part.local;
            let prim = part.prim.padded(pad);
            placed[n] = (prim, pose, part.link, part.body);
            n += 1;
            if part.body == 0 {
                // The robot's own base stands inside the cell's base footprint: static.
                continue;
            }
            // Carousel and the rocker's joint housing sit on the base footprint by design
            // (the housing is symmetric about A2, so its 5 mm overlap with the cell's base
            // does not depend on the configuration; the rocker's tube cannot reach down to
            // the base within the A2 limits).
            let skip = |k: ObstacleKind| part.body <= 2 && k == ObstacleKind::RobotBase;
            if let Some(obstacle) = world.first_hit(&prim, &pose, &skip, None) {
                return Ok(Some(Contact {
                    part: RobotPart::Link(part.link as u32),
                    obstacle,
                }));
            }
        }
        let placed = &placed[..n];
        let zone = query
            .grasp_zone
            .map(|z| world.zone(&z.pose, &z.half_extents));
        let no_skip = |_: ObstacleKind| false;
        let tool0 = self.base * self.model.fk_tool0(q);
        let tip = self.tool.tip() - query.tool_tip_clearance.max(0.0);
        for (i, prim, pose) in self.tool_parts(&tool0, tip, pad) {
            let part = RobotPart::Tool(i as u32);
            if let Some(obstacle) = world.first_hit(&prim, &pose, &no_skip, zone.as_ref()) {
                return Ok(Some(Contact { part, obstacle }));
            }
            if query.self_collision
                && let Some(link) = self_hit(&prim, &pose, placed, TOOL_SELF_BODIES)
            {
                return Ok(Some(Contact {
                    part,
                    obstacle: ObstacleKind::RobotLink(link as u32),
                }));
            }
        }
        if let Some(held) = &query.held {
            let prim = Prim::Cuboid {
                half: held.half_extents(),
            }
            .padded(pad);
            let pose = tool0 * self.tool.tcp * held.grip;
            let parcels = |k: ObstacleKind| matches!(k, ObstacleKind::Parcel(_));
            let skip: &dyn Fn(ObstacleKind) -> bool = if query.held_vs_parcels {
                &no_skip
            } else {
                &parcels
            };
            if let Some(obstacle) = world.first_hit(&prim, &pose, skip, zone.as_ref()) {
                return Ok(Some(Contact {
                    part: RobotPart::Held,
                    obstacle,
                }));
            }
            if query.self_collision
                && let Some(link) = self_hit(&prim, &pose, placed, HELD_SELF_BODIES)
            {
                return Ok(Some(Contact {
                    part: RobotPart::Held,
                    obstacle: ObstacleKind::RobotLink(link as u32),
                }));
            }
        }
        Ok(None)
    }

    /// Whether `q` is collision-free (`false` also for a non-finite `q` or a bad query).
    pub fn is_free(&self, world: &CollisionWorld, q: &Joints, query: &Query) -> bool {
        matches!(self.first_collision(world, q, query), Ok(None))
    }

    /// Whether any link (the base's own footprint aside) or gripper part at `q`, grown by
    /// `padding`, may reach into `region`: its bounding box overlaps it. Conservative (a
    /// link's box is larger than the link), which is the safe side for the question it
    /// answers — is the arm out of a volume a fixed sensor looks through? A non-finite `q`
    /// reaches everywhere.
    ///
    /// ```
    /// use kiste_collision_model::{Aabb, CellGeometry, RobotCollider, ToolGeometry};
    /// use nalgebra::Point3;
    /// let cell = CellGeometry::load("../../configs/cells/reference-cell.ron").unwrap();
    /// let robot = RobotCollider::kr150(ToolGeometry::suction_cup_60(), &cell).unwrap();
    /// // Over the container, 2 m in front of the robot: the arm stretched out reaches it.
    /// let over_container = Aabb::new(Point3::new(1.5, -0.5, 0.0), Point3::new(2.5, 0.5, 3.0));
    /// assert!(robot.reaches_into(&[0.0, -0.6, 0.6, 0.0, 1.5, 0.0], &over_container, 0.0));
    /// // Turned to its side (axis 1 at 90°), it does not.
    /// assert!(!robot.reaches_into(&[1.57, -1.57, 1.57, 0.0, 1.57, 0.0], &over_container, 0.0));
    /// ```
    pub fn reaches_into(&self, q: &Joints, region: &Aabb, padding: f64) -> bool {
        if q.iter().any(|v| !v.is_finite()) {
            return true;
        }
        let bodies = self.model.fk_links(q);
        let links = self.parts.iter().filter(|part| part.body != 0).map(|part| {
            let pose = self.base * bodies[part.body] * part.local;
            part.prim.padded(padding).aabb(&pose)
        });
        let tool0 = self.base * self.model.fk_tool0(q);
        let tool = self
            .tool_parts(&tool0, self.tool.tip(), padding)
            .map(|(_, prim, pose)| prim.aabb(&pose));
        links.chain(tool).any(|b| b.intersects(region))
    }

    /// The gripper's parts with the flange at `tool0`, each cut at `tip` along the tool axis
    /// and grown by `padding`: index, primitive, pose (parts wholly beyond `tip` left out).
    fn tool_parts<'a>(
        &'a self,
        tool0: &'a Isometry3<f64>,
        tip: f64,
        padding: f64,
    ) -> impl Iterator<Item = (usize, Prim, Isometry3<f64>)> + 'a {
        self.tool
            .parts
            .iter()
            .enumerate()
            .filter_map(move |(i, tp)| {
                let to = tp.to.min(tip);
                (to > tp.from).then(|| {
                    let half = (to - tp.from) / 2.0;
                    let prim = Prim::Cylinder {
                        radius: tp.radius,
                        half_height: half,
                    }
                    .padded(padding);
                    (i, prim, tool0 * Translation3::new(0.0, 0.0, tp.from + half))
                })
            })
    }

    /// Whether the straight joint-space segment `a → b` is free at every sample no more than
    /// `max_step_rad` apart on any axis (both ends included). Samples are visited coarse to
    /// fine (bisection order), so a blocked segment is usually refused after a few checks.
    /// Choose the step so that reach × step stays below the clearance you rely on (3 m ×
    /// 0.005 rad ≈ 15 mm).
    pub fn segment_free(
        &self,
        world: &CollisionWorld,
        a: &Joints,
        b: &Joints,
        max_step_rad: f64,
        query: &Query,
    ) -> Result<bool, CollisionError> {
        let n = segment_steps(a, b, max_step_rad)?;
        for t in [0, n] {
            if self
                .first_collision(world, &lerp(a, b, t as f64 / n as f64), query)?
                .is_some()
            {
                return Ok(false);
            }
        }
        // Bisection order: with p the power of two ≥ n, stride s = p/2, p/4, …, 1 visits
        // k = s, 3s, 5s, … < n; every interior sample has exactly one such stride.
        let mut stride = n.next_power_of_two() / 2;
        while stride >= 1 {
            let mut k = stride;
            while k < n {
                let q = lerp(a, b, k as f64 / n as f64);
                if self.first_collision(world, &q, query)?.is_some() {
                    return Ok(false);
                }
                k += 2 * stride;
            }
            stride /= 2;
        }
        Ok(true)
    }

    /// The first collision along `a → b` sampled as in [`Self::segment_free`] but in order
    /// from `a`: the segment parameter `t` (0 at `a`, 1 at `b`) and the contact.
    pub fn first_collision_on_segment(
        &self,
        world: &CollisionWorld,
        a: &Joints,
        b: &Joints,
        max_step_rad: f64,
        query: &Query,
    ) -> Result<Option<(f64, Contact)>, CollisionError> {
        let n = segment_steps(a, b, max_step_rad)?;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            if let Some(c) = self.first_collision(world, &lerp(a, b, t), query)? {
                return Ok(Some((t, c)));
            }
        }
        Ok(None)
    }

    /// A readable name for a robot part (`link_3`, `suction cup`, `held parcel`).
    pub fn part_name(&self, part: RobotPart) -> &str {
        match part {
            RobotPart::Link(i) => self
                .model
                .links()
                .get(i as usize)
                .map(|l| l.name.as_str())
                .unwrap_or("unknown link"),
            RobotPart::Tool(i) => self
                .tool
                .parts
                .get(i as usize)
                .map(|p| p.name.as_str())
                .unwrap_or("unknown tool part"),
            RobotPart::Held => "held parcel",
        }
    }

    /// A readable sentence for a contact: `link_3 hits wall "back fence"`.
    pub fn describe(&self, world: &CollisionWorld, contact: &Contact) -> String {
        let other = match contact.obstacle {
            ObstacleKind::RobotLink(i) => self.part_name(RobotPart::Link(i)).to_owned(),
            k => world.cell().obstacle_name(k),
        };
        format!("{} hits {other}", self.part_name(contact.part))
    }
}

/// The first placed link primitive on a body `<= max_body` that `prim` intersects.
fn self_hit(
    prim: &Prim,
    pose: &Isometry3<f64>,
    placed: &[(Prim, Isometry3<f64>, usize, usize)],
    max_body: usize,
) -> Option<usize> {
    placed
        .iter()
        .find(|(p, pp, _, body)| *body <= max_body && prim.intersects(pose, p, pp))
        .map(|&(_, _, link, _)| link)
}

fn check_query(q: &Query) -> Result<(), CollisionError> {
    for (name, v) in [
        ("query.tool_tip_clearance", q.tool_tip_clearance),
        ("query.padding", q.padding),
    ] {
        if !v.is_finite() {
            return Err(CollisionError::invalid(name, format!("{v} is not finite")));
        }
    }
    if let Some(h) = &q.held {
        let finite = h.size.iter().all(|v| v.is_finite() && *v > 0.0)
            && h.inflate.is_finite()
            && h.grip.translation.vector.iter().all(|v| v.is_finite())
            && h.grip.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(CollisionError::invalid(
                "query.held",
                "size must be > 0, all values finite",
            ));
        }
    }
    if let Some(z) = &q.grasp_zone {
        let finite = z.half_extents.iter().all(|v| v.is_finite())
            && z.pose.translation.vector.iter().all(|v| v.is_finite())
            && z.pose.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(CollisionError::invalid(
                "query.grasp_zone",
                "values must be finite",
            ));
        }
    }
    Ok(())
}

fn segment_steps(a: &Joints, b: &Joints, max_step_rad: f64) -> Result<usize, CollisionError> {
    if !(max_step_rad.is_finite() && max_step_rad > 0.0) {
        return Err(CollisionError::invalid(
            "max_step_rad",
            format!("{max_step_rad} must be finite and > 0"),
        ));
    }
    let mut span: f64 = 0.0;
    for i in 0..DOF {
        let d = (b[i] - a[i]).abs();
        if !d.is_finite() {
            return Err(CollisionError::invalid(
                format!("segment axis {i}"),
                "not finite",
            ));
        }
        span = span.max(d);
    }
    let n = (span / max_step_rad).ceil();
    if n > 1.0e6 {
        return Err(CollisionError::invalid(
            "max_step_rad",
            format!("{n} samples is too many"),
        ));
    }
    Ok((n as usize).max(1))
}

fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}
