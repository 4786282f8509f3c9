//! The JSON report of a deployment run (`kiste deploy --report FILE.json`).

use std::collections::BTreeMap;

use kiste_realtime::stats::Percentiles;
use kiste_realtime::status::{ComponentStatus, RtMode};
use serde::{Deserialize, Serialize};

/// Loop statistics of a periodic activity.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RtReport {
    /// Period in µs.
    pub period_us: f64,
    /// Completed cycles.
    pub cycles: u64,
    /// Cycles that ended after their deadline.
    pub deadline_misses: u64,
    /// Release times skipped after long cycles.
    pub overruns: u64,
    /// `realtime`, `degraded` or `none`.
    pub mode: String,
    /// Wake-up latency distribution.
    pub wake_latency_us: Percentiles,
    /// Compute time distribution.
    pub compute_us: Percentiles,
    /// System-allocator calls the loop made inside its real-time section (must be 0);
    /// `null` when the component process does not use kiste's `RtAllocator`.
    #[serde(default)]
    pub rt_system_allocs: Option<u64>,
}

/// Counters of one port.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct PortReport {
    /// `in` or `out`.
    pub direction: String,
    /// Samples written.
    pub sent: u64,
    /// Samples read.
    pub received: u64,
    /// Samples lost.
    pub dropped: u64,
    /// Inputs: the longest time without data between two samples (ms).
    pub max_gap_ms: f64,
}

/// One component in the report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ComponentReport {
    /// Component type.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Last known state (`running`, `stopped`, `fatal`, `failed`, ...).
    pub state: String,
    /// Restarts by the supervisor.
    pub restarts: u32,
    /// Exit code of the last process (128 + signal for signals).
    pub exit_code: Option<i32>,
    /// Loop statistics, for periodic activities.
    pub rt: Option<RtReport>,
    /// Per-port counters of the last incarnation.
    pub ports: BTreeMap<String, PortReport>,
    /// The component's last error message, if any.
    pub message: Option<String>,
    /// Resident memory over the run (sampled by the supervisor), if it was sampled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory: Option<MemoryReport>,
}

/// A component's resident memory over a run: the samples, and the growth after warm-up (the
/// first third of the run), which a soak expects to be flat.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MemoryReport {
    /// `(seconds since start, resident kB)`.
    pub samples: Vec<(f64, u64)>,
    /// Largest resident size, kB.
    pub max_kb: u64,
    /// Last sample minus the first sample after warm-up, kB (negative: it shrank).
    pub growth_after_warmup_kb: i64,
}

impl MemoryReport {
    /// The report of `samples`, or `None` without any.
    ///
    /// ```
    /// use kiste_deployer::report::MemoryReport;
    /// let m = MemoryReport::from_samples(&[(0.0, 900), (10.0, 1000), (20.0, 1000), (30.0, 1010)]).unwrap();
    /// assert_eq!((m.max_kb, m.growth_after_warmup_kb), (1010, 10));
    /// ```
    pub fn from_samples(samples: &[(f64, u64)]) -> Option<MemoryReport> {
        let last = samples.last()?;
        let warm = last.0 / 3.0;
        let after = samples.iter().find(|s| s.0 >= warm).unwrap_or(last);
        Some(MemoryReport {
            samples: samples.to_vec(),
            max_kb: samples.iter().map(|s| s.1).max().unwrap_or(0),
            growth_after_warmup_kb: last.1 as i64 - after.1 as i64,
        })
    }
}

impl ComponentReport {
    /// Builds the entry from the supervisor's knowledge and the last status.
    pub fn new(
        type_name: &str,
        state: String,
        restarts: u32,
        exit_code: Option<i32>,
        status: Option<&ComponentStatus>,
    ) -> Self {
        let rt = status.filter(|s| s.stats.period_ns > 0).map(|s| RtReport {
            period_us: s.stats.period_ns as f64 / 1000.0,
            cycles: s.stats.cycles,
            deadline_misses: s.stats.deadline_misses,
            overruns: s.stats.overruns,
            mode: match s.rt_mode() {
                RtMode::Realtime => "realtime",
                RtMode::Degraded => "degraded",
                RtMode::None => "none",
            }
            .into(),
            wake_latency_us: s.stats.wake_latency.summary(),
            compute_us: s.stats.compute.summary(),
            rt_system_allocs: s.stats.rt_system_allocs(),
        });
        let ports = status
            .map(|s| {
                s.ports()
                    .iter()
                    .map(|p| {
                        (
                            p.name.as_str().to_string(),
                            PortReport {
                                direction: match p.direction() {
                                    kiste_realtime::describe::Direction::Input => "in",
                                    kiste_realtime::describe::Direction::Output => "out",
                                }
                                .into(),
                                sent: p.sent,
                                received: p.received,
                                dropped: p.dropped,
                                max_gap_ms: p.max_gap_ns as f64 / 1e6,
                            },
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        let message = status
            .map(|s| s.message.as_str().to_string())
            .filter(|m| !m.is_empty());
        ComponentReport {
            type_name: type_name.to_string(),
            state,
            restarts,
            exit_code,
            rt,
            ports,
            message,
            memory: None,
        }
    }
}

/// The whole report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    /// Deployment name.
    pub deployment: String,
    /// The deployment file.
    pub file: String,
    /// How long it ran.
    pub duration_s: f64,
    /// Per-component entries.
    pub components: BTreeMap<String, ComponentReport>,
    /// `/dev/shm` files or iceoryx2 directories of the deployment still present after stop
    /// (empty when cleanup worked).
    pub shm_left: Vec<String>,
}

impl Report {
    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}
