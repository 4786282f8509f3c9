//! `kiste validate` and `kiste deploy`.

use std::path::Path;
use std::time::{Duration, Instant};

use kiste_deployer::model::ValidDeployment;
use kiste_deployer::plan::plan;
use kiste_deployer::rundir::run_dir;
use kiste_deployer::supervise::{
    Launch, RunOptions, Supervisor, Swapper, domain_for, report_has_failure, stop_requested,
};
use kiste_deployer::validate::validate as validate_file;

use crate::args::{Args, parse_duration};
use crate::commands::chaos::Chaos;
use crate::commands::progress::CellObserver;
use crate::registry::catalog;

/// Validates a deployment file, printing every diagnostic; `Err` is the exit code.
/// Shared with `kiste bench loop`.
pub(crate) fn load(file: &str) -> Result<ValidDeployment, i32> {
    validate_file(Path::new(file), &catalog()).map_err(|diagnostics| {
        for d in &diagnostics {
            eprintln!("{d}");
        }
        eprintln!(
            "{file}: {} error{}; nothing was started",
            diagnostics.len(),
            if diagnostics.len() == 1 { "" } else { "s" }
        );
        1
    })
}

/// `kiste validate FILE`.
pub fn validate(args: &[String]) -> i32 {
    let a = match Args::parse("validate", args, &[], &[]) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let file = match a.required(0, "FILE") {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    match load(file) {
        Ok(d) => {
            println!(
                "{file}: deployment '{}' is valid: {} components, {} connections",
                d.name,
                d.components.len(),
                d.connections.len()
            );
            0
        }
        Err(code) => code,
    }
}

/// Turns a validated deployment into launch instructions for the supervisor (shared with
/// `kiste bench loop`).
pub(crate) fn launches(d: &ValidDeployment, name: &str) -> Result<Vec<Launch>, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the kiste binary: {e}"))?;
    let domain = domain_for(name, &run_dir(name));
    let specs = plan(d, &domain);
    let mut out = Vec::new();
    for mut spec in specs {
        spec.deployment = name.to_string();
        let c = d.component(&spec.instance).ok_or_else(|| {
            format!(
                "planned instance '{}' is not in the deployment",
                spec.instance
            )
        })?;
        let (program, args) = match &c.executable {
            Some(path) => (path.clone(), Vec::new()),
            None => (
                exe.clone(),
                vec!["component".to_string(), c.type_name.clone()],
            ),
        };
        out.push(Launch {
            ports: c.description.ports.clone(),
            spec,
            program,
            args,
            restart: c.restart,
            backoff: c.backoff,
        });
    }
    Ok(out)
}

/// `kiste deploy FILE [--duration D] [--report FILE.json] [--name NAME] [--chaos SPEC]
/// [--refill] [--quiet]`.
pub fn deploy(args: &[String]) -> i32 {
    let a = match Args::parse(
        "deploy",
        args,
        &["duration", "report", "name", "chaos"],
        &["quiet", "refill"],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let file = match a.required(0, "FILE") {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    };
    let duration = match a.value("duration").map(parse_duration).transpose() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("kiste deploy: --duration: {e}");
            return 2;
        }
    };
    let mut deployment = match load(file) {
        Ok(d) => d,
        Err(code) => return code,
    };
    if a.flag("refill")
        && let Err(e) = enable_refill(&mut deployment)
    {
        eprintln!("kiste deploy --refill: {e}");
        return 2;
    }
    let name = a.value("name").unwrap_or(&deployment.name).to_string();
    if name.is_empty()
        || name.len() > 32
        || name.starts_with('_')
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
    {
        eprintln!("kiste deploy: --name '{name}': use 1-32 characters of [a-z0-9_-]");
        return 2;
    }
    let launches = match launches(&deployment, &name) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("kiste deploy: {e}");
            return 1;
        }
    };
    let quiet = a.flag("quiet");
    let mut chaos = match a.value("chaos").map(|spec| Chaos::parse(spec, &deployment)) {
        Some(Ok(c)) => Some(c),
        Some(Err(e)) => {
            eprintln!("kiste deploy: {e}");
            return 2;
        }
        None => None,
    };
    let has_sequencer = deployment
        .components
        .iter()
        .any(|c| c.type_name == "sequencer");
    let follow = has_sequencer || chaos.is_some();
    let options = RunOptions {
        // A cell (to follow its sequencer) or a chaos run is supervised here; `run` then only
        // stops it.
        duration: if follow {
            Some(Duration::ZERO)
        } else {
            duration
        },
        log_filter: deployment.log.clone(),
        quiet,
    };
    let mut cell = None;
    let (report, failed) = match Supervisor::bring_up(&name, Path::new(file), launches, options) {
        Ok(mut sup) => {
            if let Ok(program) = std::env::current_exe() {
                sup.enable_swap(Swapper {
                    catalog: Box::new(catalog()),
                    builtin_program: program,
                });
            }
            let mut observer = if has_sequencer {
                CellObserver::open(&deployment, &name)
            } else {
                None
            };
            if follow {
                follow_cell(&mut sup, observer.as_mut(), chaos.as_mut(), duration, quiet);
            }
            // The observer's ports close before the supervisor removes the domain.
            if let Some(o) = observer.as_mut() {
                o.close();
            }
            let report = sup.run();
            let failed = report_has_failure(&report);
            if let Some(o) = &observer {
                let value = o.report(&report);
                o.print_summary(&value);
                cell = Some(value);
            }
            (report, failed)
        }
        Err(e) => {
            eprintln!("kiste deploy: {e}");
            if let (Some(path), Some(report)) = (a.value("report"), &e.report) {
                let _ = std::fs::write(path, report.to_json());
            }
            return 1;
        }
    };
    print_summary(&report);
    let json = if cell.is_some() || chaos.is_some() {
        let mut v = serde_json::to_value(&report).unwrap_or_default();
        if let Some(cell) = cell {
            v["cell"] = cell;
        }
        if let Some(chaos) = &chaos {
            v["chaos"] = chaos.report();
        }
        serde_json::to_string_pretty(&v).unwrap_or_else(|_| report.to_json())
    } else {
        report.to_json()
    };
    if let Some(path) = a.value("report")
        && let Err(e) = std::fs::write(path, json)
    {
        eprintln!("kiste deploy: cannot write report {path}: {e}");
        return 1;
    }
    if failed { 1 } else { 0 }
}

/// Seconds an emptied container stays empty under `--refill` before it is filled again.
const REFILL_DELAY_S: f64 = 3.0;

/// `--refill` (soak tests): every `scene` refills its emptied container from its cell file's
/// generator, and every `sequencer` keeps scanning an empty container instead of ending the
/// job. Both are ordinary config fields (`refill`, `end_on_empty`), set here on the validated
/// deployment; a file that already sets them is refused rather than overridden silently.
fn enable_refill(d: &mut ValidDeployment) -> Result<(), String> {
    let mut scenes = 0;
    for c in &mut d.components {
        let field = match c.type_name.as_str() {
            "scene" => format!("refill: Some({REFILL_DELAY_S:.1})"),
            "sequencer" => "end_on_empty: false".to_string(),
            _ => continue,
        };
        let name = field.split(':').next().unwrap_or_default();
        if c.config.contains(&format!("{name}:")) {
            return Err(format!(
                "component '{}' sets `{name}` itself; remove it from the file to use --refill",
                c.name
            ));
        }
        let text = c.config.trim();
        let body = text
            .strip_prefix('(')
            .and_then(|t| t.strip_suffix(')'))
            .ok_or_else(|| {
                format!(
                    "component '{}': its config is not a `( ... )` struct",
                    c.name
                )
            })?;
        c.config = if body.trim().is_empty() {
            format!("({field})")
        } else {
            format!("({field}, {body})")
        };
        scenes += usize::from(c.type_name == "scene");
    }
    if scenes == 0 {
        return Err("the deployment has no scene component to refill".into());
    }
    Ok(())
}

/// After the sequencer reports the container empty, the cell runs this much longer (the
/// robot finishes its retreat, the last reports arrive) before it is stopped.
const DONE_GRACE: Duration = Duration::from_secs(2);

/// Supervises a cell (or a chaos run) until the duration ends, Ctrl-C arrives, or the job is
/// done; shows the progress and injects the planned faults meanwhile.
fn follow_cell(
    sup: &mut Supervisor,
    mut observer: Option<&mut CellObserver>,
    mut chaos: Option<&mut Chaos>,
    duration: Option<Duration>,
    quiet: bool,
) {
    let started = Instant::now();
    while !stop_requested() && duration.is_none_or(|d| started.elapsed() < d) {
        if let Some(c) = chaos.as_deref_mut() {
            c.apply(started.elapsed(), sup);
        }
        sup.supervise_once();
        if let Some(o) = observer.as_deref_mut() {
            o.poll();
            if !quiet && o.line_due() {
                o.show(&sup.statuses());
            }
            if o.done_for().is_some_and(|d| d >= DONE_GRACE) {
                break;
            }
        }
        if sup.all_ended() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn print_summary(report: &kiste_deployer::report::Report) {
    println!(
        "deployment '{}' ran {:.1} s",
        report.deployment, report.duration_s
    );
    for (name, c) in &report.components {
        let rt =
            c.rt.as_ref()
                .map(|r| {
                    format!(
                        " cycles {} misses {} wake p50/p99/max {:.0}/{:.0}/{:.0} µs ({})",
                        r.cycles,
                        r.deadline_misses,
                        r.wake_latency_us.p50,
                        r.wake_latency_us.p99,
                        r.wake_latency_us.max,
                        r.mode
                    )
                })
                .unwrap_or_default();
        let ports: Vec<String> = c
            .ports
            .iter()
            .map(|(p, s)| {
                if s.direction == "out" {
                    format!("{p} sent {}", s.sent)
                } else {
                    format!("{p} recv {} lost {}", s.received, s.dropped)
                }
            })
            .collect();
        let memory = c
            .memory
            .as_ref()
            .map(|m| {
                format!(
                    " rss max {:.1} MB ({:+} kB after warm-up)",
                    m.max_kb as f64 / 1024.0,
                    m.growth_after_warmup_kb
                )
            })
            .unwrap_or_default();
        println!(
            "  {name:<16} {:<14} {:<8} restarts {}{rt}{memory}  [{}]",
            c.type_name,
            c.state,
            c.restarts,
            ports.join(", ")
        );
    }
    if !report.shm_left.is_empty() {
        println!("  left behind: {}", report.shm_left.join(", "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo(path: &str) -> String {
        format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))
    }

    #[test]
    fn refill_sets_the_scene_and_sequencer_fields_and_the_result_validates() {
        let mut d = load(&repo("configs/parcel-cell.ron")).expect("valid");
        enable_refill(&mut d).unwrap();
        let scene = d.component("scene").unwrap();
        assert!(
            scene.config.starts_with("(refill: Some(3.0), "),
            "{}",
            scene.config
        );
        let seq = d.component("sequencer").unwrap();
        assert!(seq.config.contains("end_on_empty: false"), "{}", seq.config);
        // the patched configs are still accepted by the components
        for name in ["scene", "sequencer"] {
            let c = d.component(name).unwrap();
            let t = crate::registry::builtin(&c.type_name).unwrap();
            (t.check_config)(&c.config).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        // twice is refused: the fields are set now
        assert!(enable_refill(&mut d).unwrap_err().contains("sets `refill`"));
        // a deployment without a scene has nothing to refill
        let mut demo = load(&repo("configs/demo.ron")).expect("valid");
        assert!(enable_refill(&mut demo).is_err());
    }
}
