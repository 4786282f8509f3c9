//! What `kiste deploy` shows and reports for a cell with a `sequencer`: live progress
//! (parcels unloaded, the sequencer's state, the motion loop's health), the end of the job,
//! and per-pick metrics for the summary and the JSON report.
//!
//! The observer is an ordinary subscriber in the deployment's iceoryx2 domain, like
//! `kiste echo`: it reads the sequencer's `events` and `picks` outputs and never touches a
//! real-time process. A deployment without a sequencer has no observer. In a simulated
//! cell it also reads the `scene`'s ground truth (`world`), so the summary says how many
//! parcels were really left in the cell — the sequencer only knows what the sensors saw.

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write as _};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use kiste_deployer::model::ValidDeployment;
use kiste_deployer::plan::output_service;
use kiste_deployer::report::Report;
use kiste_deployer::rundir::run_dir;
use kiste_deployer::supervise::domain_for;
use kiste_interfaces::picking::{
    PickFailure, PickReport, SequencerEvent, SequencerEventKind, SequencerState,
};
use kiste_interfaces::{ParcelPose, SceneStateHeader};
use kiste_realtime::ports::{FrameHeader, Ipc, SliceFrame};
use kiste_realtime::runner::domain_config;

use crate::bench::loop_bench::subscriber;
use kiste_realtime::status::ComponentStatus;
use serde_json::{Value, json};

type Sub<T> = iceoryx2::port::subscriber::Subscriber<Ipc, T, FrameHeader>;
type WorldSub =
    iceoryx2::port::subscriber::Subscriber<Ipc, [ParcelPose], SliceFrame<SceneStateHeader>>;

/// Follows one sequencer (see the module documentation).
pub struct CellObserver {
    sequencer: String,
    generator: Option<String>,
    /// `None` once [`close`](Self::close)d.
    node: Option<Node<Ipc>>,
    service_events: String,
    service_picks: String,
    events: Option<Sub<SequencerEvent>>,
    picks: Option<Sub<PickReport>>,
    /// The `scene` component's `world` service, in a simulated cell.
    service_world: Option<String>,
    world: Option<WorldSub>,
    /// Parcels still in the cell (not put down at the drop-off) in the last world state.
    parcels_left: Option<u32>,
    /// Parcels an operator took out by hand, in the last world state.
    removed_by_hand: Option<u32>,
    state: SequencerState,
    succeeded: u64,
    /// Of `succeeded`, the picks of an operator's grasp.
    by_operator: u64,
    failures: BTreeMap<&'static str, u64>,
    reports: Vec<PickReport>,
    job_done: Option<Instant>,
    failed_at: Option<Instant>,
    help_requests: u64,
    started: Instant,
    last_line: Option<Instant>,
    terminal: bool,
}

impl CellObserver {
    /// An observer for the deployment's sequencer, or `None` when it has none. Subscribing
    /// is retried by [`poll`](Self::poll) until the sequencer's services exist.
    pub fn open(d: &ValidDeployment, name: &str) -> Option<CellObserver> {
        let sequencer = d
            .components
            .iter()
            .find(|c| c.type_name == "sequencer")?
            .name
            .clone();
        let generator = d
            .components
            .iter()
            .find(|c| c.type_name == "motion-generator")
            .map(|c| c.name.clone());
        let service_world = d
            .components
            .iter()
            .find(|c| c.type_name == "scene")
            .map(|c| output_service(d, &c.name, "world").name);
        let domain = domain_for(name, &run_dir(name));
        let config = domain_config(&domain).ok()?;
        let node = NodeBuilder::new()
            .name(&NodeName::new("_progress").ok()?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .ok()?;
        Some(CellObserver {
            service_events: output_service(d, &sequencer, "events").name,
            service_picks: output_service(d, &sequencer, "picks").name,
            sequencer,
            generator,
            node: Some(node),
            events: None,
            picks: None,
            service_world,
            world: None,
            parcels_left: None,
            removed_by_hand: None,
            state: SequencerState::Idle,
            succeeded: 0,
            by_operator: 0,
            failures: BTreeMap::new(),
            reports: Vec::new(),
            job_done: None,
            failed_at: None,
            help_requests: 0,
            started: Instant::now(),
            last_line: None,
            terminal: std::io::stdout().is_terminal(),
        })
    }

    /// Drops the observer's subscribers and node, keeping what it counted. Called before
    /// the deployment's domain is removed: closed afterwards, iceoryx2 finds its files gone
    /// and warns of a corrupted system.
    pub fn close(&mut self) {
        self.events = None;
        self.picks = None;
        self.world = None;
        self.node = None;
    }

    /// Reads what arrived (nothing once closed).
    pub fn poll(&mut self) {
        let Some(node) = &self.node else {
            return;
        };
        if self.events.is_none() {
            self.events = subscriber(node, &self.service_events);
        }
        if self.picks.is_none() {
            self.picks = subscriber(node, &self.service_picks);
        }
        if self.world.is_none()
            && let Some(service) = &self.service_world
        {
            self.world = world_subscriber(node, service);
        }
        if let Some(sub) = &self.world {
            while let Ok(Some(s)) = sub.receive() {
                let h = s.user_header().header;
                self.parcels_left = Some(h.parcels);
                self.removed_by_hand = Some(h.removed_by_hand);
            }
        }
        if let Some(sub) = &self.events {
            while let Ok(Some(s)) = sub.receive() {
                let e = *s.payload();
                if let Some(state) = SequencerState::from_u32(e.state) {
                    self.state = state;
                    if state == SequencerState::Failed {
                        self.failed_at.get_or_insert_with(Instant::now);
                    }
                }
                match SequencerEventKind::from_u32(e.kind) {
                    Some(SequencerEventKind::JobDone) => {
                        self.job_done.get_or_insert_with(Instant::now);
                    }
                    Some(SequencerEventKind::HelpRequested) => self.help_requests += 1,
                    _ => {}
                }
            }
        }
        if let Some(sub) = &self.picks {
            while let Ok(Some(s)) = sub.receive() {
                let p = *s.payload();
                if p.succeeded == 1 {
                    self.succeeded += 1;
                    self.by_operator += u64::from(p.operator == 1);
                } else {
                    let why = PickFailure::from_u32(p.failure).map_or("unknown", |f| f.as_str());
                    *self.failures.entry(why).or_default() += 1;
                }
                self.reports.push(p);
            }
        }
    }

    /// How long ago the sequencer finished — the job done (the container empty) or the cycle
    /// stopped for good (`Failed`) — if it did.
    pub fn done_for(&self) -> Option<Duration> {
        self.job_done.or(self.failed_at).map(|t| t.elapsed())
    }

    /// Whether a progress line is due: on a terminal twice a second (rewritten in place),
    /// otherwise every 10 s.
    pub fn line_due(&self) -> bool {
        let every = if self.terminal {
            Duration::from_millis(500)
        } else {
            Duration::from_secs(10)
        };
        self.last_line.is_none_or(|t| t.elapsed() >= every)
    }

    /// Prints a progress line (call when [`line_due`](Self::line_due)).
    pub fn show(&mut self, statuses: &BTreeMap<String, ComponentStatus>) {
        self.last_line = Some(Instant::now());
        let health = self
            .generator
            .as_ref()
            .and_then(|g| statuses.get(g))
            .map(|s| {
                format!(
                    "loop: {} cycles, {} deadline misses, wake p99 {:.0} µs",
                    s.stats.cycles,
                    s.stats.deadline_misses,
                    s.stats.wake_latency.percentile_us(0.99)
                )
            })
            .unwrap_or_default();
        let line = format!(
            "[{:>6.1} s] parcels unloaded {}, failed attempts {}, {} — {health}",
            self.started.elapsed().as_secs_f64(),
            self.succeeded,
            self.failures.values().sum::<u64>(),
            self.state.as_str(),
        );
        if self.terminal {
            print!("\r\x1b[2K{line}");
        } else {
            println!("{line}");
        }
        let _ = std::io::stdout().flush();
    }

    /// The cell's part of the report: per pick and totals.
    pub fn report(&self, report: &Report) -> Value {
        let successful: Vec<&PickReport> =
            self.reports.iter().filter(|p| p.succeeded == 1).collect();
        let stats = |f: &dyn Fn(&PickReport) -> f64| -> Value {
            let mut v: Vec<f64> = successful.iter().map(|p| f(p)).collect();
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                return Value::Null;
            }
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
            json!({"mean": v.iter().sum::<f64>() / v.len() as f64, "p50": at(0.5), "max": at(1.0)})
        };
        let picks: Vec<Value> = self
            .reports
            .iter()
            .map(|p| {
                json!({
                    "attempt": p.attempt,
                    "succeeded": p.succeeded == 1,
                    "operator": p.operator == 1,
                    "failure": PickFailure::from_u32(p.failure).map_or("unknown", |f| f.as_str()),
                    "scan_to_first_setpoint_s": p.scan_to_motion_s,
                    "planning_s": p.planning_s,
                    "execution_s": p.execution_s,
                    "total_s": p.total_s,
                })
            })
            .collect();
        let port = |type_name: &str, port: &str, field: &str| -> u64 {
            report
                .components
                .values()
                .filter(|c| c.type_name == type_name)
                .filter_map(|c| c.ports.get(port))
                .map(|p| match field {
                    "sent" => p.sent,
                    _ => p.dropped,
                })
                .sum()
        };
        let lost: u64 = report
            .components
            .values()
            .flat_map(|c| c.ports.values())
            .filter(|p| p.direction == "in")
            .map(|p| p.dropped)
            .sum();
        let misses: u64 = report
            .components
            .values()
            .filter_map(|c| c.rt.as_ref())
            .map(|r| r.deadline_misses)
            .sum();
        json!({
            "sequencer": self.sequencer,
            "final_state": self.state.as_str(),
            "job_done": self.job_done.is_some(),
            "parcels_unloaded": self.succeeded,
            "parcels_unloaded_with_operator": self.by_operator,
            "parcels_left": self.parcels_left,
            "parcels_removed_by_hand": self.removed_by_hand,
            "failed_attempts": self.failures.values().sum::<u64>(),
            "failures": self.failures,
            "help_requests": self.help_requests,
            "time_per_pick_s": stats(&|p| p.total_s),
            "scan_to_first_setpoint_s": stats(&|p| p.scan_to_motion_s),
            "planning_s": stats(&|p| p.planning_s),
            "execution_s": stats(&|p| p.execution_s),
            "collisions": port("robot-sim", "collisions", "sent"),
            "limit_violations": port("robot-sim", "violations", "sent"),
            "deadline_misses": misses,
            "lost_messages": lost,
            "picks": picks,
        })
    }

    /// Prints the cell's summary lines.
    pub fn print_summary(&self, cell: &Value) {
        if self.terminal {
            println!();
        }
        let mean = |k: &str| {
            cell[k]["mean"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.2} s"))
        };
        println!(
            "cell: {} parcels unloaded{}{}{}, {} failed attempts {}, time per pick {}, scan to \
             first set-point {}, planning {}",
            self.succeeded,
            if self.by_operator > 0 {
                format!(" ({} pointed at by the operator)", self.by_operator)
            } else {
                String::new()
            },
            match self.removed_by_hand {
                Some(n) if n > 0 => format!(", {n} taken out by hand"),
                _ => String::new(),
            },
            match (self.job_done.is_some(), self.parcels_left) {
                (true, Some(0) | None) => " (container empty)".to_string(),
                (true, Some(n)) =>
                    format!(" (the container looked empty, but {n} parcels are left in the scene)"),
                (false, Some(n)) => format!(" ({n} parcels left in the scene)"),
                (false, None) => String::new(),
            },
            cell["failed_attempts"],
            cell["failures"],
            mean("time_per_pick_s"),
            mean("scan_to_first_setpoint_s"),
            mean("planning_s"),
        );
        println!(
            "cell: collisions {}, limit violations {}, deadline misses {}, lost messages {}",
            cell["collisions"],
            cell["limit_violations"],
            cell["deadline_misses"],
            cell["lost_messages"]
        );
    }
}

/// A subscriber to a scene's `world` service (slice samples), or `None` while it does not
/// exist yet.
fn world_subscriber(node: &Node<Ipc>, service: &str) -> Option<WorldSub> {
    let name: ServiceName = service.try_into().ok()?;
    node.service_builder(&name)
        .publish_subscribe::<[ParcelPose]>()
        .user_header::<SliceFrame<SceneStateHeader>>()
        .open()
        .ok()?
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .ok()
}
