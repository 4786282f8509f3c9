//! Benchmark: rank suction grasps on the top faces of the reference scene's 40 settled
//! parcels (five per parcel: the face centre and four points halfway to its corners).
//!
//! ```text
//! cargo run --release -p kiste-strategy --example bench [-- RUNS]
//! ```
//!
//! Prints one JSON object per filter (none; the collision filter against the scene's true
//! parcels): candidates, kept, drops per reason, time per list and per candidate (median and
//! worst over the runs).

use std::path::Path;
use std::time::Instant;

use kiste_collision_model::CellGeometry;
use kiste_interfaces::picking::{GraspCandidate, GraspListHeader};
use kiste_scene::Scene;
use kiste_strategy::{
    CollisionFilter, DropReason, SnapshotCollision, Strategy, StrategyConfig, pose_from_isometry,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn main() -> Result<(), String> {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().map_err(|e| format!("RUNS: {e}")))
        .transpose()?
        .unwrap_or(20);
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let scene = Scene::load_file(Path::new(&format!(
        "{root}/configs/cells/reference-scene.ron"
    )))
    .map_err(|e| e.to_string())?;
    let mut grasps = Vec::new();
    for p in scene.parcels() {
        // The parcel axis pointing most upwards carries the top face.
        let r = p.pose.rotation;
        let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
        let (k, up) = axes
            .iter()
            .enumerate()
            .map(|(k, a)| (k, r * a))
            .max_by(|a, b| a.1.z.abs().total_cmp(&b.1.z.abs()))
            .unwrap();
        let sign = up.z.signum();
        let half = p.size / 2.0;
        let (u, v) = ((k + 1) % 3, (k + 2) % 3);
        for (du, dv) in [
            (0.0, 0.0),
            (0.5, 0.5),
            (-0.5, 0.5),
            (0.5, -0.5),
            (-0.5, -0.5),
        ] {
            let mut local = Vector3::zeros();
            local[k] = sign * half[k];
            local[u] = du * half[u];
            local[v] = dv * half[v];
            let point = p.pose * nalgebra::Point3::from(local);
            // Approach along the face's inward normal.
            let normal = sign * up;
            let rot =
                UnitQuaternion::rotation_between(&Vector3::z(), &(-normal)).unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                });
            grasps.push(GraspCandidate {
                id: grasps.len() as u32,
                pose: pose_from_isometry(&Isometry3::from_parts(
                    Translation3::from(point.coords),
                    rot,
                )),
                mse_m2: 1e-6,
                coverage: 1.0,
                ..GraspCandidate::default()
            });
        }
    }
    let config = StrategyConfig {
        max_candidates: grasps.len(),
        ..StrategyConfig::default()
    };
    // The collision filter against the scene's true parcels (what a perfect snapshot shows).
    let mut filter = SnapshotCollision::new(
        CellGeometry::from_scene(&scene).map_err(|e| e.to_string())?,
        &config.collision,
    )?;
    filter.world_mut().set_scene(&scene);
    let tilted = Strategy::new(StrategyConfig {
        approach_tilt: 0.15,
        ..config.clone()
    })?;
    let strategy = Strategy::new(config)?;
    let header = GraspListHeader {
        container_pose: pose_from_isometry(&scene.container().pose),
        candidates: grasps.len() as u32,
        ..GraspListHeader::default()
    };
    for (name, strategy, collision) in [
        ("no_collision_filter", &strategy, None),
        (
            "true_parcels",
            &strategy,
            Some(&filter as &dyn CollisionFilter),
        ),
        (
            "true_parcels_tilt_0.15",
            &tilted,
            Some(&filter as &dyn CollisionFilter),
        ),
    ] {
        let mut times = Vec::with_capacity(runs);
        let mut ranking = None;
        for _ in 0..runs.max(1) {
            let t = Instant::now();
            let r = strategy.rank(&header, &grasps, collision);
            times.push(t.elapsed().as_secs_f64());
            ranking = Some(r);
        }
        let ranking = ranking.ok_or("no run")?;
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let worst = times[times.len() - 1];
        let drops: Vec<String> = DropReason::ALL
            .iter()
            .map(|r| format!("\"{}\": {}", r.name(), ranking.dropped.get(*r)))
            .collect();
        println!(
            "{{\"filter\": \"{name}\", \"candidates\": {}, \"kept\": {}, \"dropped\": {{{}}}, \
             \"runs\": {}, \"list_ms_median\": {:.3}, \"list_ms_max\": {:.3}, \
             \"per_candidate_us_median\": {:.2}}}",
            grasps.len(),
            ranking.accepted.len(),
            drops.join(", "),
            times.len(),
            median * 1e3,
            worst * 1e3,
            median * 1e6 / grasps.len() as f64
        );
    }
    Ok(())
}
