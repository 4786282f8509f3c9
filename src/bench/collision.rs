//! `kiste bench collision [--points N] [--checks N] [--seed S] [--depth D] [--cell FILE]`:
//! the collision model's benchmark: time to build a snapshot (box hierarchy) from an
//! N-point scan of the reference scene, and checks per second for the KR 150 with its
//! suction gripper against that snapshot and against the true scene (random configurations
//! within the joint limits, and reachable poses over the container). Prints JSON.

use std::path::PathBuf;

use crate::args::Args;

const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/configs/cells/reference-scene.ron"
);

/// Runs the benchmark and prints its JSON.
pub fn run(args: &[String]) -> i32 {
    let a = match Args::parse(
        "bench collision",
        args,
        &["points", "checks", "seed", "depth", "cell"],
        &[],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let parsed = (|| -> Result<(usize, usize, u64, u32, PathBuf), String> {
        let points = a.number::<usize>("points")?.unwrap_or(100_000).max(1);
        let checks = a.number::<usize>("checks")?.unwrap_or(20_000).max(1);
        let seed = a.number::<u64>("seed")?.unwrap_or(1);
        let depth = a.number::<u32>("depth")?.unwrap_or(5);
        Ok((
            points,
            checks,
            seed,
            depth,
            PathBuf::from(a.value("cell").unwrap_or(SCENE)),
        ))
    })();
    let (points, checks, seed, depth, cell) = match parsed {
        Ok(v) => v,
        Err(e) => {
            eprintln!("kiste bench collision: {e}");
            return 2;
        }
    };
    let params = kiste_collision_model::HierarchyParams {
        max_depth: depth,
        ..Default::default()
    };
    if let Err(e) = params.validate("--depth") {
        eprintln!("kiste bench collision: {e}");
        return 2;
    }
    let scene = match kiste_scene::Scene::load_file(&cell) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("kiste bench collision: {e}");
            return 1;
        }
    };
    match kiste_collision_model::bench::run(&scene, points, checks, seed, &params) {
        Ok(report) => match serde_json::to_string_pretty(&report) {
            Ok(json) => {
                println!("{json}");
                0
            }
            Err(e) => {
                eprintln!("kiste bench collision: {e}");
                1
            }
        },
        Err(e) => {
            eprintln!("kiste bench collision: {e}");
            1
        }
    }
}
