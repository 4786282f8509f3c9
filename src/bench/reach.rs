//! `kiste bench reach DEPLOYMENT.ron [--planner NAME] [--grid NXxNY] [--heights H,H,…]
//! [--tilts T,T,…] [--operator] [--budget S] [--seed S]`: the reach map of a cell
//! ([`kiste_planner::reach`]). Builds the deployment's pick planner from its own
//! configuration (the component of type `planner`, or the one `--planner` names), and asks
//! it for a pick of a lone parcel at every spot of a grid over the container's floor, for
//! parcel tops `--heights` metres above the floor, lying flat or tilted by `--tilts` radians
//! (each towards the four walls), as an automatic grasp or, with `--operator`, as an
//! operator's. The parcel's snapshot is built with the hierarchy of the deployment's
//! `collision-model` component. Prints JSON: picked/total, a character map per layer,
//! failures by reason. With `RUST_LOG` set (e.g. `kiste_planner=debug`), the planner's log
//! lines go to stderr: why each spot failed.

use crate::args::Args;
use crate::commands::deploy::load;

/// Runs the map and prints its JSON; exit code 1 when a spot could not be picked.
pub fn run(args: &[String]) -> i32 {
    let a = match Args::parse(
        "bench reach",
        args,
        &["planner", "grid", "heights", "tilts", "budget", "seed"],
        &["operator"],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let file = match a.required(0, "DEPLOYMENT.ron") {
        Ok(f) => f.to_string(),
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let mut options = match options(&a) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("kiste bench reach: {e}");
            return 2;
        }
    };
    let deployment = match load(&file) {
        Ok(d) => d,
        Err(code) => return code,
    };
    let component = match a.value("planner") {
        Some(name) => deployment.component(name),
        None => deployment
            .components
            .iter()
            .find(|c| c.type_name == "planner"),
    };
    let Some(component) = component else {
        eprintln!(
            "kiste bench reach: {file}: no {} component",
            a.value("planner")
                .map_or("planner".to_string(), |n| format!("'{n}'"))
        );
        return 2;
    };
    if let Some(c) = deployment
        .components
        .iter()
        .find(|c| c.type_name == "collision-model")
    {
        match ron::from_str::<kiste_collision_model::component::CollisionModelConfig>(&c.config) {
            Ok(config) => options.hierarchy = config.hierarchy,
            Err(e) => {
                eprintln!(
                    "kiste bench reach: {file}: component '{}': config: {e}",
                    c.name
                );
                return 1;
            }
        }
    }
    let built = ron::from_str::<kiste_planner::component::PlannerConfig>(&component.config)
        .map_err(|e| format!("config: {e}"))
        .and_then(|config| config.planner().map(|p| (p, config.scan_pose)));
    let (mut planner, start) = match built {
        Ok(v) => v,
        Err(e) => {
            eprintln!(
                "kiste bench reach: {file}: component '{}': {e}",
                component.name
            );
            return 1;
        }
    };
    // The planner's own log lines (`RUST_LOG=kiste_planner=debug` says why each spot failed).
    if std::env::var_os("RUST_LOG").is_some() {
        kiste_realtime::runner::init_stderr_logging();
    }
    let report = kiste_planner::reach::reach_map(&mut planner, &start, &options);
    match serde_json::to_string_pretty(&report) {
        Ok(json) => {
            println!("{json}");
            if report.picked == report.total { 0 } else { 1 }
        }
        Err(e) => {
            eprintln!("kiste bench reach: {e}");
            1
        }
    }
}

fn options(a: &Args) -> Result<kiste_planner::reach::ReachOptions, String> {
    let mut o = kiste_planner::reach::ReachOptions::default();
    if let Some(g) = a.value("grid") {
        let parsed: Option<Vec<usize>> = g.split('x').map(|n| n.trim().parse().ok()).collect();
        match parsed.as_deref() {
            Some([nx, ny]) if *nx > 0 && *ny > 0 => o.grid = [*nx, *ny],
            _ => return Err(format!("--grid {g}: expected NXxNY, e.g. 6x7")),
        }
    }
    if let Some(h) = a.value("heights") {
        let parsed: Option<Vec<f64>> = h.split(',').map(|n| n.trim().parse().ok()).collect();
        match parsed {
            Some(v) if !v.is_empty() && v.iter().all(|h| h.is_finite() && *h > 0.0) => {
                o.heights = v
            }
            _ => {
                return Err(format!(
                    "--heights {h}: expected positive metres separated by commas, e.g. 0.15,0.45"
                ));
            }
        }
    }
    if let Some(t) = a.value("tilts") {
        let parsed: Option<Vec<f64>> = t.split(',').map(|n| n.trim().parse().ok()).collect();
        match parsed {
            Some(v)
                if !v.is_empty() && v.iter().all(|t| t.is_finite() && (0.0..1.5).contains(t)) =>
            {
                o.tilts = v
            }
            _ => {
                return Err(format!(
                    "--tilts {t}: expected radians in [0, 1.5) separated by commas, e.g. 0,0.5"
                ));
            }
        }
    }
    o.operator = a.flag("operator");
    if let Some(b) = a.number::<f64>("budget")? {
        if !(b.is_finite() && b > 0.0) {
            return Err(format!(
                "--budget {b}: must be a positive number of seconds"
            ));
        }
        o.budget_s = b;
    }
    if let Some(s) = a.number::<u64>("seed")? {
        o.seed = s;
    }
    Ok(o)
}
