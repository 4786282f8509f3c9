//! An external kiste component: a square-wave source built as its own executable.
//!
//! A deployment runs it with `executable: "path/to/kiste-example-ticker"` instead of a built-in
//! type; the deployer asks it for `--describe` and `--check-config` and runs it with `--spec`,
//! exactly as it runs built-in components. Everything here is what a third party writes: a
//! `Component` impl and a one-line `main`.

use kiste_interfaces::Tick;
use kiste_realtime::{Activity, Component, ComponentError, ConfigError, Context, Output, Ports};
use serde::{Deserialize, Serialize};

/// Configuration of the square wave.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct SquareConfig {
    /// High level of the wave.
    high: f64,
    /// Samples per half period (≥ 1).
    half_period: u64,
}

impl Default for SquareConfig {
    fn default() -> Self {
        SquareConfig {
            high: 1.0,
            half_period: 10,
        }
    }
}

/// Emits a numbered square wave, one sample per cycle.
struct SquareWave {
    out: Output<Tick>,
    config: SquareConfig,
    seq: u64,
}

impl Component for SquareWave {
    const TYPE: &'static str = "square-wave";
    const SUMMARY: &'static str = "emits a numbered square wave (external executable example)";
    type Config = SquareConfig;

    fn default_activity() -> Activity {
        Activity::Periodic {
            period_ms: 10.0,
            priority: 0,
            cpu: None,
            lock_memory: false,
        }
    }

    fn check_config(c: &SquareConfig) -> Result<(), ConfigError> {
        if !c.high.is_finite() {
            return Err(ConfigError::new("high", "must be finite"));
        }
        if c.half_period == 0 {
            return Err(ConfigError::new("half_period", "must be at least 1"));
        }
        Ok(())
    }

    fn new(ports: &mut Ports, config: SquareConfig) -> Result<Self, ComponentError> {
        Ok(SquareWave {
            out: ports.output("tick")?,
            config,
            seq: 0,
        })
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        self.seq += 1;
        let high = (self.seq / self.config.half_period).is_multiple_of(2);
        self.out.write(Tick {
            seq: self.seq,
            stamp_ns: cx.now_ns,
            value: if high { self.config.high } else { 0.0 },
        })?;
        Ok(())
    }
}

fn main() {
    kiste_realtime::runner::main_for::<SquareWave>()
}
