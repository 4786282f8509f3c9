//! `kiste bench ...`: benchmark programs that print JSON.

mod cell;
mod collision;
mod ipc;
pub(crate) mod loop_bench;
mod planner;
mod reach;
mod trajectory;
mod unload;
mod vision;

/// Dispatches `kiste bench SUBCOMMAND`.
pub fn run(args: &[String]) -> i32 {
    match args.first().map(String::as_str) {
        Some("ipc") => ipc::run(&args[1..]),
        Some("ipc-receiver") => ipc::receiver(&args[1..]),
        Some("cell") => cell::run(&args[1..]),
        Some("collision") => collision::run(&args[1..]),
        Some("loop") => loop_bench::run(&args[1..]),
        Some("vision") => vision::run(&args[1..]),
        Some("trajectory") => trajectory::run(&args[1..]),
        Some("planner") => planner::run(&args[1..]),
        Some("reach") => reach::run(&args[1..]),
        Some("unload") => unload::run(&args[1..]),
        _ => {
            eprintln!(
                "usage: kiste bench (ipc | loop | trajectory | vision | cell | planner | reach | collision | unload) [OPTIONS]"
            );
            2
        }
    }
}
