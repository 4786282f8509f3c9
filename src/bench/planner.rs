//! `kiste bench planner [--queries N] [--seed S] [--budget SECONDS] [--cell FILE]
//! [--gripper TOOL.ron]`: pick
//! planning in the reference cell (the planner's library benchmark): grasp queries on the
//! visible top faces of the settled parcels, checked against a snapshot of a simulated scan;
//! prints solved/total, time to first solution and path lengths before/after shortcutting.
//! `--gripper` takes a `kiste_collision_model::ToolConfig` (TCP and body cylinders).

use std::path::PathBuf;

use crate::args::Args;

const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/configs/cells/reference-scene.ron"
);

/// Runs the benchmark and prints its JSON; exit code 1 if a query stayed unsolved.
pub fn run(args: &[String]) -> i32 {
    let a = match Args::parse(
        "bench planner",
        args,
        &["queries", "seed", "budget", "cell", "gripper"],
        &[],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let parsed = (|| -> Result<(usize, u64, f64, PathBuf), String> {
        let queries = a.number::<usize>("queries")?.unwrap_or(100).max(1);
        let seed = a.number::<u64>("seed")?.unwrap_or(1);
        let budget = a.number::<f64>("budget")?.unwrap_or(5.0);
        if !(budget.is_finite() && budget > 0.0) {
            return Err(format!(
                "--budget {budget}: must be a positive number of seconds"
            ));
        }
        let cell = PathBuf::from(a.value("cell").unwrap_or(SCENE));
        Ok((queries, seed, budget, cell))
    })();
    let (queries, seed, budget, cell) = match parsed {
        Ok(v) => v,
        Err(e) => {
            eprintln!("kiste bench planner: {e}");
            return 2;
        }
    };
    let tool = match a.value("gripper") {
        None => Ok(kiste_collision_model::ToolGeometry::suction_cup_60()),
        Some(f) => std::fs::read_to_string(f)
            .map_err(|e| format!("{f}: {e}"))
            .and_then(|t| {
                ron::from_str::<kiste_collision_model::ToolConfig>(&t)
                    .map_err(|e| format!("{f}: {e}"))
            })
            .and_then(|c| c.build("gripper").map_err(|e| format!("{f}: {e}"))),
    };
    let tool = match tool {
        Ok(t) => t,
        Err(e) => {
            eprintln!("kiste bench planner: --gripper {e}");
            return 2;
        }
    };
    let desc = match kiste_scene::CellDescription::load(&cell) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("kiste bench planner: {e}");
            return 1;
        }
    };
    match kiste_planner::bench::run_bench_in(&desc, tool, queries, seed, budget) {
        Ok((report, _)) => match serde_json::to_string_pretty(&report) {
            Ok(json) => {
                println!("{json}");
                if report.solved == report.total { 0 } else { 1 }
            }
            Err(e) => {
                eprintln!("kiste bench planner: {e}");
                1
            }
        },
        Err(e) => {
            eprintln!("kiste bench planner: {}: {e}", cell.display());
            1
        }
    }
}
