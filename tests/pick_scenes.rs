//! Captured cell states where a pick went wrong, replayed offline through the deployed
//! sensor, collision model and planner of `configs/parcel-cell.ron`: the scene file is
//! scanned by the tilting laser, the collision model builds its snapshot from that cloud, and
//! the planner estimates the parcel a grasp would lift. No process is started.
//!
//! A scene here is a pile `kiste scene capture` wrote while a cell ran; its comment says what
//! went wrong with it.

use std::path::Path;
use std::time::{Duration, Instant};

use kiste_collision_model::component::CollisionModelConfig;
use kiste_collision_model::{CellGeometry, build_contents};
use kiste_deployer::diagnostic::{Report, SourceText};
use kiste_interfaces::picking::{CollisionSnapshotHeader, GraspCandidate, GraspKind};
use kiste_planner::bench::true_scene_contact_in;
use kiste_planner::component::PlannerConfig;
use kiste_planner::pick::PickPlanner;
use kiste_scene::component::pose_to_msg;
use kiste_scene::{ContainerGeometry, Scene};
use kiste_sensors::RangeSensorConfig;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

const DEPLOYMENT: &str = "configs/parcel-cell.ron";

/// The config text of the deployment's component `name`.
fn component_config(name: &str) -> String {
    let text = std::fs::read_to_string(DEPLOYMENT).unwrap();
    let source = SourceText::new(DEPLOYMENT, text);
    let mut report = Report::new(&source);
    let parsed = kiste_deployer::parse::parse(&mut report).expect(DEPLOYMENT);
    let c = parsed
        .components
        .iter()
        .find(|c| c.name.value == name)
        .unwrap_or_else(|| panic!("{DEPLOYMENT}: no component '{name}'"));
    c.config.given().expect("a config").value.to_string()
}

/// The deployed planner with the snapshot the deployed collision model builds from one scan
/// of `scene_file` by the deployed laser (the container at its nominal pose).
fn planner_on(
    scene_file: &str,
) -> (
    PickPlanner,
    Scene,
    Vec<kiste_interfaces::picking::CollisionBox>,
) {
    let scene = Scene::load_file(Path::new(scene_file)).unwrap();
    let laser: serde_ron_sensor::Config = ron::from_str(&component_config("laser")).unwrap();
    let mut sensor = RangeSensorConfig::load(Path::new(&laser.sensor))
        .unwrap()
        .build()
        .unwrap();
    let cloud = sensor.capture(&scene, None).unwrap();
    let points: Vec<Point3<f64>> = cloud.points.iter().map(|p| p.cast()).collect();
    let collision: CollisionModelConfig = ron::from_str(&component_config("collision")).unwrap();
    let container: ContainerGeometry = *scene.container();
    let (boxes, stats) = build_contents(&points, &container, &collision.hierarchy);
    let header = CollisionSnapshotHeader {
        container_pose: pose_to_msg(&container.pose),
        boxes: boxes.len() as u32,
        depth: stats.depth,
        points: stats.used,
        margin: collision.hierarchy.margin,
        wall_clearance: collision.hierarchy.wall_clearance,
        ..CollisionSnapshotHeader::default()
    };
    let config: PlannerConfig = ron::from_str(&component_config("planner")).unwrap();
    let mut planner = config.planner().unwrap();
    planner.set_snapshot(&header, &boxes).unwrap();
    (planner, scene, boxes)
}

/// The laser component's config, as far as this test needs it.
mod serde_ron_sensor {
    #[derive(serde::Deserialize)]
    pub struct Config {
        #[allow(dead_code)]
        pub scene: String,
        pub sensor: String,
    }
}

#[test]
fn a_parcel_another_leans_on_is_not_lifted_from_anywhere_on_its_top() {
    let scene_file = "configs/scenes/seed8-leaning-on-far-edge.ron";
    let (planner, scene, boxes) = planner_on(scene_file);
    // [4]: [17] leans on its far edge. Wherever on its visible top it is gripped (the
    // part under [17]'s overhang aside), the lift is refused.
    let mut refused = 0;
    let grasps = grasps_on_upward_face(&scene, 4, 0.06, 0.0);
    for g in &grasps {
        // The overhang: [17] reaches 4 cm over the edge towards the front wall (-x).
        if g.translation.x < 1.92 {
            continue;
        }
        let estimate = planner.estimate_parcel(g);
        assert!(
            !estimate.above.is_empty(),
            "{scene_file}: a grasp at {:.3?} lifts parcel [4] with [17] on it",
            g.translation.vector
        );
        refused += 1;
    }
    assert!(refused >= 15, "{refused} grasps checked");
    // [0] beside it (3 cm away, 4 cm lower), nothing on it or higher beside it: lifted from
    // every grasp point.
    for g in &grasps_on_upward_face(&scene, 0, 0.06, 0.0) {
        let estimate = planner.estimate_parcel(g);
        assert!(
            estimate.above.is_empty(),
            "{scene_file}: a grasp at {:.3?} on parcel [0] refused: boxes {:?}",
            g.translation.vector,
            estimate.above.iter().map(|&i| boxes[i]).collect::<Vec<_>>()
        );
    }
}

/// Suction grasps on a grid over the most upward face of parcel `index`, at least `inset`
/// inside its edges, the cup's axis tilted by `tilt` (rad) from that face's inward normal
/// towards world +x (vision's fit of a narrow face can be off by degrees).
fn grasps_on_upward_face(
    scene: &Scene,
    index: usize,
    inset: f64,
    tilt: f64,
) -> Vec<Isometry3<f64>> {
    let parcel = &scene.parcels()[index];
    let r = parcel.pose.rotation;
    let up = (0..3)
        .max_by(|&a, &b| {
            (r * Vector3::ith(a, 1.0))
                .z
                .abs()
                .total_cmp(&(r * Vector3::ith(b, 1.0)).z.abs())
        })
        .unwrap();
    let sign = (r * Vector3::ith(up, 1.0)).z.signum();
    let (u, v) = ((up + 1) % 3, (up + 2) % 3);
    let half = parcel.size / 2.0;
    let axis = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let mut out = Vec::new();
    for i in -2..=2 {
        for j in -2..=2 {
            let mut local = Vector3::zeros();
            local[up] = sign * half[up];
            local[u] = (half[u] - inset) * i as f64 / 2.0;
            local[v] = (half[v] - inset) * j as f64 / 2.0;
            let p = parcel.pose * Point3::from(local);
            out.push(Isometry3::from_parts(Translation3::from(p.coords), axis));
        }
    }
    out
}

#[test]
fn a_parcel_flush_against_a_wall_gripped_off_its_centre_is_lifted_off_the_wall() {
    let scene_file = "configs/scenes/seed11-flush-against-the-back-wall.ron";
    let (planner, scene, _) = planner_on(scene_file);
    // [1] stands on its side, its top 13 cm wide, flush against the back wall at x 2.6.
    let far = scene.parcels()[1]
        .corners()
        .iter()
        .map(|c| c.x)
        .fold(f64::MIN, f64::max);
    assert!(far > 2.59, "{scene_file}: [1] reaches x {far:.3}");
    let truth = CellGeometry::from_scene(&scene).unwrap();
    // The grasp vision and the strategy gave it (9 cm off its centre, the axis 6° off the
    // face's normal), and grasps over its top with the axis on the normal or 6° off: each
    // pick planned replays free against the true scene (the true parcel held at the cup).
    let seen = Isometry3::from_parts(
        Translation3::new(2.300, -0.461, 0.367),
        UnitQuaternion::rotation_between(&Vector3::z(), &Vector3::new(0.104, 0.035, -0.994))
            .unwrap(),
    );
    let mut grasps = vec![seen];
    for tilt in [0.0, 0.105] {
        grasps.extend(
            grasps_on_upward_face(&scene, 1, 0.04, tilt)
                .into_iter()
                .step_by(6),
        );
    }
    let scan = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut planned = 0;
    for (k, g) in grasps.iter().enumerate() {
        let candidate = GraspCandidate {
            id: k as u32,
            kind: GraspKind::Suction as u32,
            pose: pose_to_msg(g),
            coverage: 1.0,
            ..GraspCandidate::default()
        };
        let deadline = Instant::now() + Duration::from_secs(5);
        let Ok(plan) = planner.plan(&scan, &[candidate], deadline, &mut rng) else {
            continue;
        };
        planned += 1;
        let contact = true_scene_contact_in(&planner, &scene, &truth, 1, &plan);
        assert!(
            contact.is_none(),
            "{scene_file}: gripped at {:.3?}: {}",
            g.translation.vector,
            contact.unwrap_or_default()
        );
    }
    assert!(planned >= 3, "{planned} of {} grasps planned", grasps.len());
}

#[test]
fn a_parcel_in_the_front_walls_shadow_pointed_at_by_the_operator_may_reach_the_wall() {
    let scene_file = "configs/scenes/seed11-in-the-front-walls-shadow.ron";
    let (planner, scene, _) = planner_on(scene_file);
    let truth = CellGeometry::from_scene(&scene).unwrap();
    let centre = Point3::new(1.577, 0.562, 0.283);
    let (index, parcel) = scene
        .parcels()
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (a.1.pose.translation.vector - centre.coords)
                .norm()
                .total_cmp(&(b.1.pose.translation.vector - centre.coords).norm())
        })
        .unwrap();
    let near = parcel
        .corners()
        .iter()
        .map(|c| c.x)
        .fold(f64::MAX, f64::min);
    assert!(
        near < 1.41,
        "{scene_file}: the parcel's front at x {near:.3}"
    );
    // The operator's grasp: the top's centre, the cup straight down.
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let grasp = GraspCandidate {
        id: parcel.id.0,
        kind: GraspKind::Suction as u32,
        pose: pose_to_msg(&Isometry3::from_parts(
            Translation3::new(1.577, 0.562, 0.383),
            down,
        )),
        coverage: 1.0,
        ..GraspCandidate::default()
    };
    // The planner takes the parcel to possibly reach the front wall (its top seen only from
    // 14 cm off the wall on, nothing at all seen in between): the lift moves it off the
    // wall first, or is refused.
    let collision: CollisionModelConfig = ron::from_str(&component_config("collision")).unwrap();
    let g = kiste_scene::component::pose_from_msg(&grasp.pose).unwrap();
    let reach = planner.estimate_parcel(&g).wall_reach;
    let (c, half) = (g * reach.grip, reach.half_extents());
    let front = (0..8)
        .map(|k| {
            let s = Vector3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            );
            (c * Point3::from(half.component_mul(&s))).x
        })
        .fold(f64::MAX, f64::min);
    let wall = scene.container().pose.translation.x - scene.container().inner_size.x / 2.0;
    assert!(
        front < wall + collision.hierarchy.wall_clearance + 0.01,
        "{scene_file}: the parcel is estimated to end at x {front:.3}, the wall at {wall:.3}"
    );
    // Any pick planned for it replays free against the true scene.
    let scan = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let deadline = Instant::now() + Duration::from_secs(10);
    if let Ok(plan) = planner.plan_given(&scan, &grasp, deadline, &mut rng) {
        let contact = true_scene_contact_in(&planner, &scene, &truth, index, &plan);
        assert!(
            contact.is_none(),
            "{scene_file}: {}",
            contact.unwrap_or_default()
        );
    }
}
