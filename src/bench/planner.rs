//! `kiste bench planner [--queries N] [--seed S] [--budget SECONDS] [--cell FILE]`: pick
//! planning in the reference cell (the planner's library benchmark): grasp queries on the
//! visible top faces of the settled parcels, checked against a snapshot of a simulated scan;
//! prints solved/total, time to first solution and path lengths before/after shortcutting.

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
        &["queries", "seed", "budget", "cell"],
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
    match kiste_planner::bench::run_bench(&cell, queries, seed, budget) {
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
