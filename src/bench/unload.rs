//! `kiste bench unload [--deployment FILE] [--seed S] [--containers K] [--budget SECONDS]
//! [--capture DIR] [--scene FILE]`: a cell's picking pipeline run offline, pick after pick, on generated
//! containers, every pick executed in the simulated world and checked as the simulated
//! robot checks it.
//!
//! The components of the deployment file (default `configs/parcel-cell.ron`) are built from
//! their configs exactly as deployed — the scene with its gripper model, the laser scanner,
//! vision, the collision model, the strategy with its collision filter, the planner, the
//! sequencer's failure limit, the simulated operator's criteria and the simulated robot's
//! collision check — and called in one process, without ports, processes or real-time loop:
//! scan → vision → snapshot → ranking → plan → execution. A plan is executed by moving the
//! robot along its waypoints (joint steps of at most 5 mrad, each taking its share of the
//! edge's time at the cell's limits) through the scene's [`SimWorld`]: the vacuum goes on at
//! the grasp (no seal: a failed attempt), the held parcel pushes its neighbours with physics
//! on the lift, and it is let go at the place pose. Every step the robot-sim's
//! [`CollisionMonitor`] checks the arm, the gripper and the held parcel against the true
//! scene. After `max_failures` failed attempts in a row the operator points at a parcel (the
//! operator-sim's choice, a covered one where its lift rehearsed on the true pile lets the
//! cover give way), and where that fails too the parcel is taken out by hand.
//!
//! What it is for: the cell's rare collisions (a held parcel larger than the scan showed it
//! meeting a wall) need hours of the real-time cell to show; this runs a container's picks
//! in under a minute, so a fix can be checked on many containers. It leaves out what only the
//! running cell has — the blended trajectory between waypoints, the servo's lag, timing — so
//! it complements the soak, never replaces it. Prints JSON; with `--capture DIR` the scene
//! before every pick that collided is written as a scene file (`seedS-pickN.ron`) for a test
//! to replay; `--scene FILE` unloads such a file's pile instead of generated containers (the
//! seed then only seeds the planner). Exit code 1 when a pick collided.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use kiste_collision_model::build_contents;
use kiste_collision_model::component::CollisionModelConfig;
use kiste_interfaces::ParcelPose;
use kiste_interfaces::picking::PickSegment;
use kiste_interfaces::picking::{CollisionSnapshotHeader, GraspCandidate};
use kiste_motion_generator::follower::PathMode;
use kiste_operator_sim::choice::{Criteria, by_hand, choose};
use kiste_operator_sim::component::{CARRIED, LiftRehearsalConfig, OperatorSimConfig};
use kiste_planner::bench::PART_NAMES;
use kiste_planner::component::PlannerConfig;
use kiste_planner::pick::{PickPlan, PickPlanner};
use kiste_robot_sim::collision::{CollisionCheckConfig, CollisionMonitor};
use kiste_robot_sim::component::RobotSimConfig;
use kiste_scene::component::{
    GripperModel, RobotMount, SceneComponentConfig, SimWorld, WorldEvent, parcel_pose, pose_to_msg,
};
use kiste_scene::{CellDescription, Contents, ParcelId, Scene};
use kiste_sensors::component::LaserScannerConfig;
use kiste_sensors::{RangeSensor, RangeSensorConfig};
use kiste_sequencer::config::SequencerConfig;
use kiste_strategy::collision::SnapshotCollision;
use kiste_strategy::component::container_from_cell;
use kiste_strategy::config::StrategyConfig;
use kiste_strategy::rank::Strategy;
use kiste_vision::component::{VisionConfig, grasp_list};
use kiste_vision::pipeline::{Status, VisionPipeline};
use nalgebra::{Isometry3, Point3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::Serialize;

use crate::args::Args;

const DEPLOYMENT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/parcel-cell.ron");

/// Who chose the grasp of a pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum Source {
    /// The automatic cycle: vision's candidates, ranked by the strategy.
    Automatic,
    /// The simulated operator's pointed grasp.
    Operator,
}

/// A pick that collided in the true scene.
#[derive(Debug, Clone, Serialize)]
struct Contact {
    /// Pick number in the container (0-based, by-hand removals not counted).
    pick: usize,
    /// The grasped parcel's id in the generated scene.
    parcel: u32,
    source: Source,
    /// What touched what, and where along the plan: one entry per collision (a run of
    /// colliding steps).
    contacts: Vec<String>,
    /// The grasp and the parcel as planned and as it was: the cup's position and axis, the
    /// true parcel's centre and size, and the held parcel the lift and the transfer were
    /// checked with (centre at the grasp, size).
    detail: String,
    /// The scene file written before the pick (`--capture`).
    captured: Option<String>,
}

/// One container's run.
#[derive(Debug, Default, Serialize)]
struct Container {
    seed: u64,
    parcels: usize,
    /// Picks by the automatic cycle.
    automatic: usize,
    /// Picks of a parcel the operator pointed at.
    operator: usize,
    /// Parcels taken out by hand.
    by_hand: usize,
    /// Failed attempts by cause: no plan for any candidate, no seal at the planned grasp,
    /// no candidate from vision.
    no_plan: usize,
    no_seal: usize,
    no_candidates: usize,
    /// Held parcels let go outside the drop-off (they fell back).
    dropped: usize,
    /// Parcels left when the run stopped (vision saw an empty container, nothing was left
    /// to try, or the attempts ran out).
    left: usize,
    /// Scans taken: at most 20 per parcel (the cell would go on; a container that needs more
    /// is reported as left).
    attempts: usize,
    /// Picks that collided in the true scene.
    contacts: Vec<Contact>,
    seconds: f64,
}

#[derive(Serialize)]
struct Report {
    bench: &'static str,
    deployment: String,
    budget_s: f64,
    containers: Vec<Container>,
    picks: usize,
    contacts: usize,
}

/// The pipeline as deployed.
struct Cell {
    scene_desc: CellDescription,
    gripper: GripperModel,
    laser: Box<dyn RangeSensor>,
    vision: VisionPipeline,
    vision_seed: u64,
    collision: CollisionModelConfig,
    strategy: Strategy,
    filter: Option<SnapshotCollision>,
    planner: PickPlanner,
    check: CollisionCheckConfig,
    settle_after_lift: f64,
    max_failures: u32,
    criteria: Criteria,
    /// The operator's rehearsal of a covered parcel's lift (`None`: covered parcels are not
    /// pointed at).
    rehearsal: Option<LiftRehearsalConfig>,
    clear_by_hand: bool,
}

fn config_of<T: serde::de::DeserializeOwned>(
    deployment: &kiste_deployer::model::ValidDeployment,
    type_name: &str,
) -> Result<T, String> {
    let file = deployment.file.display();
    let c = deployment
        .components
        .iter()
        .find(|c| c.type_name == type_name)
        .ok_or_else(|| format!("{file}: no component of type '{type_name}'"))?;
    ron::from_str(&c.config).map_err(|e| format!("{file}: component '{}': config: {e}", c.name))
}

impl Cell {
    fn load(file: &str) -> Result<Cell, String> {
        let deployment = crate::commands::deploy::load(file)
            .map_err(|_| format!("{file}: the deployment file does not validate"))?;
        let scene: SceneComponentConfig = config_of(&deployment, "scene")?;
        let mut scene_desc = CellDescription::load(Path::new(&scene.scene))
            .map_err(|e| format!("scene: {}: {e}", scene.scene))?;
        if let (Some(n), Contents::Generate(g)) = (scene.parcels, &mut scene_desc.contents) {
            g.count = n;
        }
        let gripper = scene
            .gripper
            .build("gripper")
            .map_err(|e| format!("scene: {e}"))?;
        let laser: LaserScannerConfig = config_of(&deployment, "laser-scanner")?;
        let laser = RangeSensorConfig::load(Path::new(&laser.sensor))
            .and_then(|c| c.build())
            .map_err(|e| format!("laser: {}: {e}", laser.sensor))?;
        let vision: VisionConfig = config_of(&deployment, "vision")?;
        let vision_seed = vision.seed;
        let vision = vision.build().map_err(|e| format!("vision: {e}"))?;
        let collision: CollisionModelConfig = config_of(&deployment, "collision-model")?;
        let strategy_config: StrategyConfig = config_of(&deployment, "strategy")?;
        let mut strategy =
            Strategy::new(strategy_config.clone()).map_err(|e| format!("strategy: {e}"))?;
        let mut filter = None;
        if let Some(cell_file) = &strategy_config.cell {
            let (container, base) = container_from_cell(cell_file)?;
            strategy.set_container(container);
            strategy.set_base(base);
            if strategy_config.collision.enabled {
                filter = Some(SnapshotCollision::load(
                    cell_file,
                    &strategy_config.collision,
                )?);
            }
        }
        let planner: PlannerConfig = config_of(&deployment, "planner")?;
        let planner = planner.planner().map_err(|e| format!("planner: {e}"))?;
        let sequencer: SequencerConfig = config_of(&deployment, "sequencer")?;
        let operator: OperatorSimConfig = config_of(&deployment, "operator-sim")?;
        let robot: RobotSimConfig = config_of(&deployment, "robot-sim")?;
        let check = robot
            .collision
            .ok_or("robot-sim: no `collision` check configured: nothing to count collisions")?;
        Ok(Cell {
            scene_desc,
            gripper,
            laser,
            vision,
            vision_seed,
            collision,
            strategy,
            filter,
            planner,
            check,
            settle_after_lift: scene.settle_after_lift,
            max_failures: sequencer.max_failures,
            criteria: Criteria {
                max_face_tilt: operator.max_face_tilt,
                cup_radius: operator.cup_radius,
                edge_margin: operator.edge_margin,
                clearance: operator.clearance,
            },
            rehearsal: operator.lift_rehearsal,
            clear_by_hand: operator.clear_by_hand,
        })
    }

    /// Scans `scene` and answers as the cell's vision, collision model and strategy would:
    /// the ranked candidates (empty: none), or `None` for an empty container. The planner
    /// and the filter get the scan's snapshot.
    fn look(
        &mut self,
        scene: &Scene,
        sequence: u64,
    ) -> Result<Option<Vec<GraspCandidate>>, String> {
        let cloud = self
            .laser
            .capture(scene, None)
            .map_err(|e| format!("laser: {e}"))?;
        let sensor = Point3::from(cloud.sensor_pose.translation.vector);
        let outcome = self.vision.process(
            &cloud.points,
            Some(sensor),
            self.vision_seed.wrapping_add(sequence),
        );
        match outcome.status {
            Status::EmptyContainer => return Ok(None),
            Status::Ok => {}
            other => return Err(format!("vision: {other:?}: {:?}", outcome.message)),
        }
        let pose = outcome
            .container_pose
            .ok_or("vision: no container pose with status Ok")?;
        let container = kiste_scene::ContainerGeometry {
            pose,
            ..*scene.container()
        };
        let points: Vec<Point3<f64>> = cloud.points.iter().map(|p| p.cast()).collect();
        let (boxes, stats) = build_contents(&points, &container, &self.collision.hierarchy);
        let header = CollisionSnapshotHeader {
            version: sequence + 1,
            cloud_sequence: sequence,
            container_pose: pose_to_msg(&pose),
            boxes: boxes.len() as u32,
            depth: stats.depth,
            points: stats.used,
            margin: self.collision.hierarchy.margin,
            wall_clearance: self.collision.hierarchy.wall_clearance,
            ..CollisionSnapshotHeader::default()
        };
        self.planner
            .set_snapshot(&header, &boxes)
            .map_err(|e| format!("planner: snapshot: {e}"))?;
        if let Some(f) = &mut self.filter {
            f.apply(&header, &boxes)?;
        }
        // The list as the vision component writes it.
        let cloud_header = kiste_interfaces::PointCloudHeader {
            sequence,
            ..kiste_interfaces::PointCloudHeader::default()
        };
        let (list, candidates) = grasp_list(&outcome, &cloud_header, 0);
        let filter = self
            .filter
            .as_ref()
            .map(|f| f as &dyn kiste_strategy::rank::CollisionFilter);
        Ok(Some(
            self.strategy
                .rank(&list, &candidates, filter)
                .candidates()
                .collect(),
        ))
    }
}

/// How a pick went in the simulated world.
#[derive(Debug, Default)]
struct Executed {
    /// The parcel the vacuum held (`None`: no seal at the grasp).
    held: Option<ParcelId>,
    /// It was put down on the drop-off and left the cell.
    removed: bool,
    /// Collisions the robot's check counted, described.
    contacts: Vec<String>,
}

/// The simulated robot in the world: where its TCP is, and the independent collision check.
struct Robot {
    mount: RobotMount,
    monitor: CollisionMonitor,
    /// The world version the monitor has.
    seen: u64,
    /// Simulated time, ns.
    clock_ns: u64,
}

impl Robot {
    fn new(scene: &Scene, check: &CollisionCheckConfig) -> Result<Robot, String> {
        Ok(Robot {
            mount: RobotMount::for_scene(scene)?,
            monitor: CollisionMonitor::new(check, "robot-sim.collision")
                .map_err(|e| e.to_string())?,
            seen: 0,
            clock_ns: 0,
        })
    }

    /// Moves to `q` over `dt` seconds with the vacuum as given: the world follows the TCP,
    /// the check looks at the new world. The contact if a collision starts here.
    fn step(
        &mut self,
        world: &mut SimWorld,
        q: &[f64; 6],
        dt: f64,
        vacuum: bool,
    ) -> Result<(Vec<WorldEvent>, Option<String>), String> {
        self.clock_ns += (dt * 1e9) as u64;
        let flange = self
            .mount
            .flange_pose(q)
            .ok_or("non-finite joint position")?;
        let tcp: Isometry3<f64> = flange * world.gripper().tool;
        let step = world
            .update_gripper_at(Some(self.clock_ns), &tcp, vacuum, vacuum)
            .map_err(|e| format!("gripper: {e}"))?;
        if world.version() != self.seen {
            let header = world.header(self.clock_ns);
            let parcels: Vec<ParcelPose> =
                world.scene().parcels().iter().map(parcel_pose).collect();
            self.monitor
                .apply_world(&header, &parcels)
                .map_err(|e| format!("world state: {e}"))?;
            self.seen = world.version();
        }
        let contact = self.monitor.check(q).map(|c| self.monitor.describe(&c));
        Ok((step.events, contact))
    }
}

/// Runs `plan` from its first waypoint in `world`, as the sequencer has the cell run it:
/// each run of blended waypoints up to the stop that ends it through the motion generator's
/// own follower (blended where the plan says so), one set-point per cycle; the approach with
/// the vacuum off, on at the grasp, the transfer holding, off at the place pose, the retreat.
/// Stops at the grasp when the cup did not seal.
fn execute(
    robot: &mut Robot,
    world: &mut SimWorld,
    planner: &PickPlanner,
    plan: &PickPlan,
) -> Result<Executed, String> {
    let model = &planner.params().execution;
    let cycle = model.cycle_time();
    let wps = &plan.waypoints;
    let mut out = Executed::default();
    let Some(first) = wps.first() else {
        return Ok(out);
    };
    let grasp_z =
        kiste_scene::component::pose_from_msg(&plan.grasp.pose).map_or(0.0, |g| g.translation.z);
    let mut at = first.position;
    let mut vacuum = false;
    robot.step(world, &at, 0.0, vacuum)?;
    let mut run: Vec<[f64; 6]> = Vec::new();
    for (i, w) in wps.iter().enumerate().skip(1) {
        let holding = w.segment == PickSegment::Transfer as u32;
        if holding != vacuum {
            // At the grasp: vacuum on, and the sequencer's vacuum check. At the place pose:
            // let go.
            vacuum = holding;
            let (events, _) = robot.step(world, &at, cycle, vacuum)?;
            if vacuum {
                out.held = events.iter().find_map(|e| match e {
                    WorldEvent::Attached(id) => Some(*id),
                    _ => None,
                });
                if out.held.is_none() {
                    robot.step(world, &at, cycle, false)?;
                    return Ok(out);
                }
            } else {
                out.removed = events.iter().any(|e| matches!(e, WorldEvent::Removed(_)));
            }
        }
        run.push(w.position);
        if w.stop == 0 && i + 1 < wps.len() {
            continue;
        }
        let mode = if run.len() > 1 {
            PathMode::Blend
        } else {
            PathMode::StopAtEach
        };
        let part = plan
            .waypoint_parts
            .get(i)
            .and_then(|&p| PART_NAMES.get(p))
            .unwrap_or(&"?");
        for q in model.setpoints(&at, &run, mode)? {
            let (_, contact) = robot.step(world, &q, cycle, vacuum)?;
            if let Some(c) = contact {
                let rise = robot
                    .mount
                    .flange_pose(&q)
                    .map_or(0.0, |f| (f * world.gripper().tool).translation.z - grasp_z);
                out.contacts
                    .push(format!("{part}, the TCP {rise:+.2} m above the grasp: {c}"));
            }
        }
        at = w.position;
        run.clear();
    }
    if vacuum {
        // A plan that ends holding (none does): let go where it ended.
        let (events, _) = robot.step(world, &at, cycle, false)?;
        out.removed = events.iter().any(|e| matches!(e, WorldEvent::Removed(_)));
    }
    Ok(out)
}

/// [`Contact::detail`] of `plan` for the true parcel (id, pose, size) it lifted.
fn describe(
    planner: &PickPlanner,
    plan: &PickPlan,
    truth: Option<&(ParcelId, Isometry3<f64>, nalgebra::Vector3<f64>)>,
) -> String {
    let Some(grasp) = kiste_scene::component::pose_from_msg(&plan.grasp.pose) else {
        return "grasp pose not finite".into();
    };
    let v = |p: &nalgebra::Vector3<f64>| format!("({:.3}, {:.3}, {:.3})", p.x, p.y, p.z);
    let axis = grasp.rotation * nalgebra::Vector3::z();
    let held = |h: &kiste_collision_model::HeldParcel| {
        let c = grasp * h.grip;
        let yaw = (c.rotation * nalgebra::Vector3::x())
            .y
            .atan2((c.rotation * nalgebra::Vector3::x()).x);
        format!(
            "centre {} size {} yaw {:.1}°",
            v(&c.translation.vector),
            v(&h.size),
            yaw.to_degrees()
        )
    };
    let lift = plan.lift_query.held.as_ref().map_or("none".into(), held);
    let truth = truth.map_or("?".into(), |(_, pose, size)| {
        let x = pose.rotation * nalgebra::Vector3::x();
        let z = pose.rotation * nalgebra::Vector3::z();
        format!(
            "centre {} size {} x axis {} z axis {}",
            v(&pose.translation.vector),
            v(size),
            v(&x),
            v(&z)
        )
    });
    let estimate = planner.estimate_parcel(&grasp);
    format!(
        "cup at {} axis {}; true parcel: {truth}; lifted among the boxes as {lift}, against \
         the walls as {}, reaching {}; carried as {}; transfer_cleared {}",
        v(&grasp.translation.vector),
        v(&axis),
        held(&estimate.lift_static),
        held(&estimate.wall_reach),
        held(&plan.held),
        plan.transfer_cleared
    )
}

/// Unloads one container generated with `seed`.
fn unload(
    cell: &mut Cell,
    seed: u64,
    budget: f64,
    capture: Option<&Path>,
) -> Result<Container, String> {
    let t0 = Instant::now();
    let mut desc = cell.scene_desc.clone();
    if let Contents::Generate(g) = &mut desc.contents {
        g.seed = seed;
    }
    let scene = Scene::load(&desc).map_err(|e| format!("scene: {e}"))?;
    let mut robot = Robot::new(&scene, &cell.check)?;
    let mut world = SimWorld::new(scene, cell.gripper, cell.settle_after_lift);
    let mut out = Container {
        seed,
        parcels: world.scene().parcels().len(),
        ..Container::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let scan_pose = cell.planner.params().scan_pose;
    let mut start = scan_pose;
    let (mut failures, mut sequence, mut tried) = (0u32, 0u64, Vec::<u32>::new());
    // Enough for every parcel to fail max_failures times and be pointed at many times.
    let max_attempts = out.parcels * 20 + 10;
    for _ in 0..max_attempts {
        out.attempts += 1;
        if world.container_empty() {
            break;
        }
        sequence += 1;
        let Some(ranked) = cell.look(world.scene(), sequence)? else {
            break;
        };
        let deadline = Instant::now() + Duration::from_secs_f64(budget);
        let (plan, source) = if failures < cell.max_failures {
            if ranked.is_empty() {
                out.no_candidates += 1;
                failures += 1;
                continue;
            }
            match cell.planner.plan(&start, &ranked, deadline, &mut rng) {
                Ok(p) => (p, Source::Automatic),
                Err(_) => {
                    out.no_plan += 1;
                    failures += 1;
                    continue;
                }
            }
        } else {
            let poses: Vec<_> = world.scene().parcels().iter().map(parcel_pose).collect();
            // As the operator-sim: a covered parcel is pointed at if its cover gives way
            // when it is lifted (rehearsed on the true pile).
            let gives_way = |o: &kiste_operator_sim::choice::Offer| {
                cell.rehearsal.as_ref().is_some_and(|c| {
                    world
                        .scene()
                        .rehearse_lift(ParcelId(o.parcel), c.height, c.speed, c.tolerance)
                        .is_ok_and(|r| r.gives_way(CARRIED))
                })
            };
            let mut offer = choose(&poses, &cell.criteria, &tried, gives_way);
            if offer.is_none() && !cell.clear_by_hand && !tried.is_empty() {
                tried.clear();
                offer = choose(&poses, &cell.criteria, &tried, gives_way);
            }
            let Some(offer) = offer else {
                let hand = cell
                    .clear_by_hand
                    .then(|| by_hand(&poses, &cell.criteria, &tried))
                    .flatten();
                let Some(id) = hand else {
                    break;
                };
                world
                    .remove_by_hand(ParcelId(id))
                    .map_err(|e| format!("by hand: {e}"))?;
                out.by_hand += 1;
                (failures, start) = (0, scan_pose);
                tried.clear();
                continue;
            };
            tried.push(offer.parcel);
            match cell
                .planner
                .plan_given(&start, &offer.candidate(), deadline, &mut rng)
            {
                Ok(p) => (p, Source::Operator),
                Err(_) => {
                    out.no_plan += 1;
                    continue;
                }
            }
        };
        let before = capture.map(|_| world.scene().to_description());
        let before_parcels: Vec<(ParcelId, Isometry3<f64>, nalgebra::Vector3<f64>)> = world
            .scene()
            .parcels()
            .iter()
            .map(|p| (p.id, p.pose, p.size))
            .collect();
        let pick = out.automatic + out.operator;
        let done = execute(&mut robot, &mut world, &cell.planner, &plan)?;
        let Some(parcel) = done.held else {
            out.no_seal += 1;
            failures += 1;
            start = scan_pose;
            continue;
        };
        if !done.contacts.is_empty() {
            let before_parcel = before_parcels.iter().find(|p| p.0 == parcel).copied();
            let captured = match (capture, before) {
                (Some(dir), Some(desc)) => {
                    let path = dir.join(format!("seed{seed}-pick{pick}.ron"));
                    desc.save(&path)
                        .map_err(|e| format!("{}: {e}", path.display()))?;
                    Some(path.display().to_string())
                }
                _ => None,
            };
            out.contacts.push(Contact {
                detail: describe(&cell.planner, &plan, before_parcel.as_ref()),
                pick,
                parcel: parcel.0,
                source,
                contacts: done.contacts,
                captured,
            });
        }
        if !done.removed {
            out.dropped += 1;
        }
        match source {
            Source::Automatic => out.automatic += 1,
            Source::Operator => out.operator += 1,
        }
        failures = 0;
        tried.clear();
        start = match plan.waypoints.last() {
            Some(w) if plan.ends_out_of_view => w.position,
            _ => scan_pose,
        };
    }
    out.left = world.scene().parcels().len() - world.scene().parcels_outside_container(0.05).len();
    out.seconds = t0.elapsed().as_secs_f64();
    Ok(out)
}

/// Runs the benchmark and prints its JSON; exit code 1 if a pick collided.
pub fn run(args: &[String]) -> i32 {
    let a = match Args::parse(
        "bench unload",
        args,
        &[
            "deployment",
            "seed",
            "containers",
            "budget",
            "capture",
            "scene",
        ],
        &[],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let parsed = (|| -> Result<(u64, u64, f64, Option<PathBuf>), String> {
        let seed = a.number::<u64>("seed")?.unwrap_or(7);
        let containers = a.number::<u64>("containers")?.unwrap_or(1).max(1);
        let budget = a.number::<f64>("budget")?.unwrap_or(5.0);
        if !(budget.is_finite() && budget > 0.0) {
            return Err(format!(
                "--budget {budget}: must be a positive number of seconds"
            ));
        }
        Ok((
            seed,
            containers,
            budget,
            a.value("capture").map(PathBuf::from),
        ))
    })();
    let (seed, containers, budget, capture) = match parsed {
        Ok(v) => v,
        Err(e) => {
            eprintln!("kiste bench unload: {e}");
            return 2;
        }
    };
    if let Some(dir) = &capture
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("kiste bench unload: --capture {}: {e}", dir.display());
        return 2;
    }
    let file = a.value("deployment").unwrap_or(DEPLOYMENT).to_string();
    let mut cell = match Cell::load(&file) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("kiste bench unload: {e}");
            return 2;
        }
    };
    if let Some(scene) = a.value("scene") {
        // A pile written by `--capture` or `kiste scene capture`: unloaded as it lies.
        match CellDescription::load(Path::new(scene)) {
            Ok(d) => cell.scene_desc = d,
            Err(e) => {
                eprintln!("kiste bench unload: --scene {scene}: {e}");
                return 2;
            }
        }
    }
    let mut report = Report {
        bench: "unload",
        deployment: file,
        budget_s: budget,
        containers: Vec::new(),
        picks: 0,
        contacts: 0,
    };
    for s in seed..seed + containers {
        match unload(&mut cell, s, budget, capture.as_deref()) {
            Ok(c) => {
                eprintln!(
                    "seed {s}: {} automatic, {} operator, {} by hand, {} left, {} contacts, {:.0} s",
                    c.automatic,
                    c.operator,
                    c.by_hand,
                    c.left,
                    c.contacts.len(),
                    c.seconds
                );
                report.picks += c.automatic + c.operator;
                report.contacts += c.contacts.len();
                report.containers.push(c);
            }
            Err(e) => {
                eprintln!("kiste bench unload: seed {s}: {e}");
                return 1;
            }
        }
    }
    match serde_json::to_string_pretty(&report) {
        Ok(json) => println!("{json}"),
        Err(e) => {
            eprintln!("kiste bench unload: {e}");
            return 1;
        }
    }
    i32::from(report.contacts > 0)
}
