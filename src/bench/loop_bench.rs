//! `kiste bench loop [--duration D] [--plot FILE.svg]`: the 12 ms motion loop over RSI,
//! measured beside cyclictest in the same run.
//!
//! Deploys `configs/motion-rsi.ron` (a copy built into the binary, on a free UDP port; or
//! `--config FILE`) through the same validation, plan and supervisor as `kiste deploy`, and
//! meanwhile runs `cyclictest -m -p P -i 12000 -h BINS -q -D D -a CPU` with the motion
//! generator's priority `P` and CPU. Both wake-up latency distributions go into the same
//! log-linear histogram layout, so the percentiles (p50, p99, p99.9, max) and their ratios
//! kiste/cyclictest compare like for like. The JSON also carries the loop's deadline misses,
//! the late RSI answers, the robot's limit violations and time-outs, and the driver's datagram
//! counters. Without cyclictest (package rt-tests) the comparison is skipped and the JSON says
//! why.

mod cyclictest;
mod svg;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use kiste_deployer::model::ValidDeployment;
use kiste_deployer::plan::output_service;
use kiste_deployer::report::Report;
use kiste_deployer::rundir::run_dir;
use kiste_deployer::supervise::{
    RunOptions, Supervisor, domain_for, report_has_failure, stop_requested,
};
use kiste_interfaces::{JointSetpoint, RobotEvent, RobotEventKind, RobotState};
use kiste_realtime::Activity;
use kiste_realtime::ports::{FrameHeader, Ipc};
use kiste_realtime::runner::domain_config;
use kiste_realtime::stats::{Histogram, Percentiles};
use kiste_realtime::status::{ComponentStatus, RtMode};
use kiste_rsi_driver::component::RsiLinkStatus;
use serde_json::{Value, json};

use crate::args::{Args, parse_duration};
use crate::commands::deploy::{launches, load};

/// The deployment measured by default.
const MOTION_RSI: &str = include_str!("../../configs/motion-rsi.ron");
/// The driver's UDP port in `MOTION_RSI`, replaced by a free one.
const TEMPLATE_PORT: &str = "49152";
/// Violation events listed in the JSON (for diagnosis).
const FIRST_VIOLATIONS: usize = 20;
/// cyclictest histogram bins (1 µs each): latencies up to 30 ms are binned.
const CYCLICTEST_BINS: u64 = 30_000;

const USAGE: &str = "usage: kiste bench loop [--duration D] [--plot FILE.svg] [--config FILE] [--trace FILE.csv] [--verbose]";

/// `kiste bench loop`.
pub fn run(args: &[String]) -> i32 {
    let a = match Args::parse(
        "bench loop",
        args,
        &["duration", "plot", "config", "trace"],
        &["verbose"],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}\n{USAGE}");
            return 2;
        }
    };
    if let Some(extra) = a.optional(0) {
        eprintln!("kiste bench loop: unexpected argument '{extra}'\n{USAGE}");
        return 2;
    }
    let duration = match a.value("duration").map(parse_duration).transpose() {
        Ok(d) => d.unwrap_or(Duration::from_secs(30)),
        Err(e) => {
            eprintln!("kiste bench loop: --duration: {e}");
            return 2;
        }
    };
    let options = Options {
        duration,
        plot: a.value("plot").map(PathBuf::from),
        config: a.value("config").map(PathBuf::from),
        trace: a.value("trace").map(PathBuf::from),
        verbose: a.flag("verbose"),
    };
    match bench(&options) {
        Ok((json, ok)) => {
            println!(
                "{}",
                serde_json::to_string_pretty(&json).unwrap_or_default()
            );
            if ok { 0 } else { 1 }
        }
        Err(e) => {
            eprintln!("kiste bench loop: {e}");
            1
        }
    }
}

struct Options {
    duration: Duration,
    plot: Option<PathBuf>,
    config: Option<PathBuf>,
    trace: Option<PathBuf>,
    verbose: bool,
}

/// The instances of the measured deployment by role.
struct Roles {
    generator: String,
    driver: Option<String>,
    robot: Option<String>,
    priority: u8,
    cpu: Option<usize>,
    period_us: u64,
}

fn roles(d: &ValidDeployment) -> Result<Roles, String> {
    let of_type = |t: &str| {
        d.components
            .iter()
            .find(|c| c.type_name == t)
            .map(|c| c.name.clone())
    };
    let generator = d
        .components
        .iter()
        .find(|c| c.type_name == "motion-generator")
        .ok_or("the deployment has no motion-generator component to measure")?;
    let Activity::Periodic {
        period_ms,
        priority,
        cpu,
        ..
    } = generator.activity
    else {
        return Err(format!(
            "the motion generator '{}' does not run a Periodic activity",
            generator.name
        ));
    };
    Ok(Roles {
        generator: generator.name.clone(),
        driver: of_type("rsi-driver"),
        robot: of_type("robot-sim"),
        priority,
        cpu,
        period_us: (period_ms * 1000.0).round() as u64,
    })
}

/// A free UDP port on loopback (bound and released; good enough for one run).
fn free_udp_port() -> Result<u16, String> {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("cannot find a free UDP port: {e}"))
}

/// Writes the deployment to measure into `dir` and returns its path.
fn deployment_file(options: &Options, dir: &Path) -> Result<PathBuf, String> {
    if let Some(path) = &options.config {
        return Ok(path.clone());
    }
    let port = free_udp_port()?;
    if !MOTION_RSI.contains(TEMPLATE_PORT) {
        return Err("the built-in motion-rsi deployment names no driver port".into());
    }
    let text = MOTION_RSI.replace(TEMPLATE_PORT, &port.to_string());
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let path = dir.join("motion-rsi.ron");
    std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(path)
}

/// What the benchmark observes directly on the deployment's ports while it runs.
struct Observer {
    _node: Node<Ipc>,
    robot: Option<iceoryx2::port::subscriber::Subscriber<Ipc, RobotState, FrameHeader>>,
    link: Option<iceoryx2::port::subscriber::Subscriber<Ipc, RsiLinkStatus, FrameHeader>>,
    violations: Option<iceoryx2::port::subscriber::Subscriber<Ipc, RobotEvent, FrameHeader>>,
    /// The first violation events seen, with the driver's mode then (for diagnosis; the
    /// count is in the report).
    first_violations: Vec<(RobotEvent, &'static str)>,
    last_robot: Option<RobotState>,
    last_link: Option<RsiLinkStatus>,
    robot_faults_seen: u32,
    /// `--trace`: every sample seen, as CSV lines, with the driver's state and the set-points.
    trace: Option<Trace>,
}

/// The `--trace` file and the extra subscriptions it needs.
struct Trace {
    out: std::io::BufWriter<std::fs::File>,
    driver_state: Option<iceoryx2::port::subscriber::Subscriber<Ipc, RobotState, FrameHeader>>,
    setpoints: Option<iceoryx2::port::subscriber::Subscriber<Ipc, JointSetpoint, FrameHeader>>,
}

fn joints(j: &[f64; 6]) -> String {
    j.iter()
        .map(|v| format!("{v:.6}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn state_line(source: &str, s: &RobotState) -> String {
    format!(
        "{source},{},{},{},{},{},{}\n",
        s.stamp_ns,
        s.cycle,
        s.faults,
        s.enabled,
        joints(&s.position),
        joints(&s.commanded)
    )
}

/// A subscriber to a deployment's fixed-payload output service (shared with the cell's
/// progress display).
pub(crate) fn subscriber<T: kiste_realtime::Payload>(
    node: &Node<Ipc>,
    service: &str,
) -> Option<iceoryx2::port::subscriber::Subscriber<Ipc, T, FrameHeader>> {
    let name: ServiceName = service.try_into().ok()?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .user_header::<FrameHeader>()
        .open()
        .ok()?
        .subscriber_builder()
        .create()
        .ok()
}

impl Observer {
    fn open(
        d: &ValidDeployment,
        name: &str,
        roles: &Roles,
        trace: Option<&Path>,
    ) -> Option<Observer> {
        let domain = domain_for(name, &run_dir(name));
        let config = domain_config(&domain).ok()?;
        let node = NodeBuilder::new()
            .name(&NodeName::new("_bench").ok()?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .ok()?;
        let robot = roles
            .robot
            .as_ref()
            .and_then(|r| subscriber::<RobotState>(&node, &output_service(d, r, "state").name));
        let link = roles
            .driver
            .as_ref()
            .and_then(|r| subscriber::<RsiLinkStatus>(&node, &output_service(d, r, "link").name));
        let violations = roles.robot.as_ref().and_then(|r| {
            subscriber::<RobotEvent>(&node, &output_service(d, r, "violations").name)
        });
        let trace = trace.and_then(|path| {
            let file = std::fs::File::create(path).ok()?;
            let mut out = std::io::BufWriter::new(file);
            use std::io::Write as _;
            let _ = writeln!(
                out,
                "# source,stamp_ns,cycle|state|kind,faults|axis,enabled|value,positions (6),commanded (6)"
            );
            Some(Trace {
                out,
                driver_state: roles.driver.as_ref().and_then(|r| {
                    subscriber::<RobotState>(&node, &output_service(d, r, "state").name)
                }),
                setpoints: subscriber::<JointSetpoint>(
                    &node,
                    &output_service(d, &roles.generator, "setpoint").name,
                ),
            })
        });
        Some(Observer {
            _node: node,
            trace,
            robot,
            link,
            violations,
            first_violations: Vec::new(),
            last_robot: None,
            last_link: None,
            robot_faults_seen: 0,
        })
    }

    fn poll(&mut self) {
        use std::io::Write as _;
        if let Some(sub) = &self.robot {
            while let Ok(Some(s)) = sub.receive() {
                self.robot_faults_seen |= s.payload().faults;
                self.last_robot = Some(*s.payload());
                if let Some(t) = &mut self.trace {
                    let _ = t.out.write_all(state_line("robot", s.payload()).as_bytes());
                }
            }
        }
        if let Some(t) = &mut self.trace {
            if let Some(sub) = &t.driver_state {
                while let Ok(Some(s)) = sub.receive() {
                    let _ = t
                        .out
                        .write_all(state_line("driver", s.payload()).as_bytes());
                }
            }
            if let Some(sub) = &t.setpoints {
                while let Ok(Some(s)) = sub.receive() {
                    let p = s.payload();
                    let _ = writeln!(
                        t.out,
                        "setpoint,{},{},0,0,{},{}",
                        p.stamp_ns,
                        p.state,
                        joints(&p.position),
                        joints(&p.velocity)
                    );
                }
            }
        }
        if let Some(sub) = &self.link {
            while let Ok(Some(s)) = sub.receive() {
                self.last_link = Some(*s.payload());
                if let Some(t) = &mut self.trace {
                    let l = s.payload();
                    let _ = writeln!(t.out, "link,{},{},,,", l.stamp_ns, l.mode().as_str());
                }
            }
        }
        if let Some(sub) = &self.violations {
            while let Ok(Some(s)) = sub.receive() {
                let mode = self.last_link.map_or("unknown", |l| l.mode().as_str());
                if self.first_violations.len() < FIRST_VIOLATIONS {
                    self.first_violations.push((*s.payload(), mode));
                }
                if let Some(t) = &mut self.trace {
                    let e = s.payload();
                    let _ = writeln!(
                        t.out,
                        "violation,{},{:?},{},{},{mode}",
                        e.stamp_ns,
                        RobotEventKind::from_u32(e.kind),
                        e.axis,
                        e.value
                    );
                }
            }
        }
    }
}

fn percentiles(p: &Percentiles) -> Value {
    json!({ "p50": p.p50, "p99": p.p99, "p999": p.p999, "max": p.max })
}

fn ratio(a: f64, b: f64) -> Value {
    if b > 0.0 && a.is_finite() {
        json!(a / b)
    } else {
        Value::Null
    }
}

fn port_sent(report: &Report, instance: Option<&String>, port: &str) -> Value {
    instance
        .and_then(|i| report.components.get(i))
        .and_then(|c| c.ports.get(port))
        .map_or(Value::Null, |p| json!(p.sent))
}

fn bench(options: &Options) -> Result<(Value, bool), String> {
    let name = format!("loop-{}", std::process::id());
    let scratch = std::env::temp_dir().join(format!("kiste-{name}"));
    let file = deployment_file(options, &scratch)?;
    let file_text = file.display().to_string();
    let d = load(&file_text).map_err(|_| format!("{file_text} is not a valid deployment"))?;
    let roles = roles(&d)?;
    let launches = launches(&d, &name)?;
    let run_options = RunOptions {
        // The benchmark supervises for the duration itself; `run` then stops at once.
        duration: Some(Duration::ZERO),
        log_filter: d.log.clone(),
        quiet: !options.verbose,
    };
    let mut sup = Supervisor::bring_up(&name, &file, launches, run_options)
        .map_err(|e| format!("deployment did not come up: {e}"))?;
    let settings = cyclictest::Settings {
        priority: roles.priority,
        cpu: roles.cpu,
        interval_us: roles.period_us,
        bins: CYCLICTEST_BINS,
        seconds: options.duration.as_secs_f64().ceil().max(1.0) as u64,
    };
    let cyclic = cyclictest::start(&settings);
    let mut observer = Observer::open(&d, &name, &roles, options.trace.as_deref());
    let started = Instant::now();
    let mut supervised = Instant::now();
    while started.elapsed() < options.duration && !stop_requested() {
        if supervised.elapsed() >= Duration::from_millis(20) {
            sup.supervise_once();
            supervised = Instant::now();
        }
        // Faster than the 12 ms cycle, so that incidents are seen one by one.
        if let Some(o) = &mut observer {
            o.poll();
        }
        std::thread::sleep(Duration::from_millis(4));
    }
    let ran_s = started.elapsed().as_secs_f64();
    let statuses = sup.statuses();
    // Close the benchmark's ports before the supervisor removes the domain.
    let observed = observer.map(|o| {
        (
            o.last_robot,
            o.last_link,
            o.robot_faults_seen,
            o.first_violations,
        )
    });
    let report = sup.run();
    let cyclic = cyclic.and_then(|c| c.finish(options.duration + Duration::from_secs(15)));
    let _ = std::fs::remove_dir_all(&scratch);

    let generator: Option<&ComponentStatus> = statuses.get(&roles.generator);
    let kiste_hist = generator.map(|s| s.stats.wake_latency).unwrap_or_default();
    let kiste_p = kiste_hist.summary();
    let kiste = match generator {
        Some(s) => json!({
            "component": roles.generator,
            "mode": match s.rt_mode() {
                RtMode::Realtime => "realtime",
                RtMode::Degraded => "degraded",
                RtMode::None => "none",
            },
            "samples": kiste_hist.count(),
            "cycles": s.stats.cycles,
            "deadline_misses": s.stats.deadline_misses,
            "overruns": s.stats.overruns,
            "wake_latency_us": percentiles(&kiste_p),
        }),
        None => json!({ "component": roles.generator, "error": "no status received" }),
    };
    let (cyclic_json, cyclic_hist) = match &cyclic {
        Ok(m) => (
            json!({
                "available": true,
                "command": m.command,
                "samples": m.histogram.count(),
                "overflows": m.overflows,
                "max_reported_us": m.max_us,
                "wake_latency_us": percentiles(&m.histogram.summary()),
            }),
            Some(m.histogram),
        ),
        Err(reason) => (
            json!({ "available": false, "reason": reason, "command": settings.command_line() }),
            None,
        ),
    };
    let ratios = cyclic_hist.map_or(Value::Null, |c| {
        let c = c.summary();
        json!({
            "p50": ratio(kiste_p.p50, c.p50),
            "p99": ratio(kiste_p.p99, c.p99),
            "p999": ratio(kiste_p.p999, c.p999),
            "max": ratio(kiste_p.max, c.max),
        })
    });
    let (robot_state, link, faults_seen, first_violations) =
        observed.unwrap_or((None, None, 0, Vec::new()));
    let first_violations: Vec<Value> = first_violations
        .iter()
        .map(|(e, mode)| {
            json!({
                "cycle": e.cycle,
                "kind": format!("{:?}", RobotEventKind::from_u32(e.kind)),
                "axis": e.axis,
                "value": e.value,
                "driver_mode": mode,
            })
        })
        .collect();
    let driver = roles.driver.as_ref();
    let robot = roles.robot.as_ref();
    let rsi = json!({
        "component": driver,
        "frames_answered": port_sent(&report, driver, "state"),
        "malformed": port_sent(&report, driver, "malformed"),
        "foreign": port_sent(&report, driver, "foreign"),
        "stale": port_sent(&report, driver, "stale"),
        "setpoint_faults": port_sent(&report, driver, "setpoint_faults"),
        "answer_time_us": link.map(|l| percentiles(&l.answer_time.summary())),
        "link": link.map(|l| l.summary()),
    });
    let robot_json = json!({
        "component": robot,
        "limit_violations": port_sent(&report, robot, "violations"),
        "timeouts": port_sent(&report, robot, "timeouts"),
        "late_answers": port_sent(&report, robot, "late"),
        "enabled_at_end": robot_state.map(|s| s.enabled == 1),
        "faults_seen": robot_state.map(|_| faults_seen),
        "setpoints_lost": robot_state.map(|s| s.setpoint_timeouts),
        "first_violations": first_violations,
    });
    let components: serde_json::Map<String, Value> = report
        .components
        .iter()
        .map(|(n, c)| {
            (
                n.clone(),
                json!({ "type": c.type_name, "state": c.state, "restarts": c.restarts,
                        "message": c.message }),
            )
        })
        .collect();
    if let Some(path) = &options.plot {
        let mut series = vec![svg::Series {
            name: "kiste motion generator",
            colour: "#d62728",
            histogram: &kiste_hist,
        }];
        let cyc: Histogram;
        if let Some(c) = cyclic_hist {
            cyc = c;
            series.push(svg::Series {
                name: "cyclictest",
                colour: "#1f77b4",
                histogram: &cyc,
            });
        }
        let title = format!(
            "wake-up latency, {} µs period, priority {}, {:.0} s",
            roles.period_us, roles.priority, ran_s
        );
        std::fs::write(path, svg::render(&title, &series))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    let ok = !report_has_failure(&report) && generator.is_some();
    let json = json!({
        "benchmark": "loop",
        "deployment": name,
        "file": if options.config.is_some() { file_text } else { "configs/motion-rsi.ron (built in, free port)".to_string() },
        "duration_s": ran_s,
        "period_us": roles.period_us,
        "priority": roles.priority,
        "cpu": roles.cpu,
        "kiste": kiste,
        "cyclictest": cyclic_json,
        "ratio_kiste_over_cyclictest": ratios,
        "deadline_misses": generator.map(|s| s.stats.deadline_misses),
        "late_rsi_answers": port_sent(&report, robot, "late"),
        "limit_violations": port_sent(&report, robot, "violations"),
        "rsi": rsi,
        "robot": robot_json,
        "components": components,
        "shm_left": report.shm_left,
        "plot": options.plot.as_ref().map(|p| p.display().to_string()),
    });
    Ok((json, ok))
}
