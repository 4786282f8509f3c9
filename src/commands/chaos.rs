//! `kiste deploy --chaos SPEC`: fault injection. Components are killed with SIGKILL — as a
//! crash would end them — at chosen or random times, and their restart policies bring them
//! back; the report lists every kill.
//!
//! `SPEC` is a comma-separated list of events:
//! - `NAME@TIME`: kill component `NAME` once, `TIME` after the deployment came up
//!   (`vision@20s`, `planner@1m`);
//! - `random@PERIOD`: every `PERIOD`, kill one component chosen at random (seeded, so a run
//!   repeats) among those with a restart policy that are not a motion generator, an RSI
//!   driver or a simulated robot — killing those is a different experiment (the robot
//!   brakes), so name them explicitly; a component without a restart policy (the simulated
//!   world, `scene`) ends the deployment when it ends, which is no fault to recover from.
//!
//! ```text
//! kiste deploy configs/parcel-cell.ron --chaos vision@20s,planner@45s,random@60s
//! ```

use std::time::Duration;

use kiste_deployer::model::{RestartPolicy, ValidDeployment};
use kiste_deployer::supervise::Supervisor;
use serde_json::{Value, json};

use crate::args::parse_duration;

/// Component types `random@` never picks.
const SPARED_TYPES: [&str; 3] = ["motion-generator", "rsi-driver", "robot-sim"];

/// The parsed plan and what was done.
#[derive(Debug)]
pub struct Chaos {
    /// One-off kills, sorted by time.
    planned: Vec<(Duration, String)>,
    /// `random@PERIOD`: the period, the candidates and the next time.
    random: Option<(Duration, Vec<String>, Duration)>,
    rng: u64,
    done: Vec<Value>,
}

impl Chaos {
    /// Parses `spec` against the deployment (names must exist). Errors name the event.
    pub fn parse(spec: &str, d: &ValidDeployment) -> Result<Chaos, String> {
        let mut planned = Vec::new();
        let mut random = None;
        for event in spec.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let (name, time) = event
                .split_once('@')
                .ok_or_else(|| format!("--chaos '{event}': expected NAME@TIME or random@PERIOD"))?;
            let at = parse_duration(time).map_err(|e| format!("--chaos '{event}': {e}"))?;
            if name == "random" {
                if at.is_zero() {
                    return Err(format!("--chaos '{event}': the period must be > 0"));
                }
                let candidates: Vec<String> = d
                    .components
                    .iter()
                    .filter(|c| {
                        !SPARED_TYPES.contains(&c.type_name.as_str())
                            && c.restart != RestartPolicy::Never
                    })
                    .map(|c| c.name.clone())
                    .collect();
                if candidates.is_empty() {
                    return Err(format!(
                        "--chaos '{event}': no component to pick from (none with a restart \
                         policy but the motion generator, the RSI driver and the robot)"
                    ));
                }
                random = Some((at, candidates, at));
            } else if d.component(name).is_some() {
                planned.push((at, name.to_string()));
            } else {
                return Err(format!(
                    "--chaos '{event}': the deployment has no component '{name}'"
                ));
            }
        }
        if planned.is_empty() && random.is_none() {
            return Err("--chaos: no event given".into());
        }
        planned.sort();
        Ok(Chaos {
            planned,
            random,
            rng: 0x9E37_79B9_7F4A_7C15,
            done: Vec::new(),
        })
    }

    /// Kills what is due at `elapsed` (time since the deployment came up).
    pub fn apply(&mut self, elapsed: Duration, sup: &mut Supervisor) {
        while self.planned.first().is_some_and(|(at, _)| *at <= elapsed) {
            let (_, name) = self.planned.remove(0);
            self.kill(&name, elapsed, sup);
        }
        let pick = match &mut self.random {
            Some((period, candidates, next)) if *next <= elapsed => {
                *next += *period;
                // xorshift64*: deterministic, no dependency.
                self.rng ^= self.rng >> 12;
                self.rng ^= self.rng << 25;
                self.rng ^= self.rng >> 27;
                let r = self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D);
                Some(candidates[(r % candidates.len() as u64) as usize].clone())
            }
            _ => None,
        };
        if let Some(name) = pick {
            self.kill(&name, elapsed, sup);
        }
    }

    fn kill(&mut self, name: &str, elapsed: Duration, sup: &mut Supervisor) {
        let pid = sup.kill_member(name);
        self.done.push(json!({
            "t_s": elapsed.as_secs_f64(),
            "component": name,
            "pid": pid,
            "killed": pid.is_some(),
        }));
    }

    /// Every kill so far, for the report.
    pub fn report(&self) -> Value {
        Value::Array(self.done.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deployment of a ticker (no restart policy), a relay that restarts and a sink that
    /// always does, validated as `kiste deploy` validates it.
    fn deployment() -> ValidDeployment {
        let dir = std::env::temp_dir().join(format!("kiste-chaos-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("chaos.ron");
        std::fs::write(
            &file,
            r#"(
    name: "chaos-unit",
    components: {
        "source": (type: "ticker"),
        "relay": (type: "relay", restart: OnFailure(max: 3)),
        "sink": (type: "tick-sink", restart: Always),
    },
    connections: [
        (from: "source.tick", to: "relay.input", policy: Buffer(8)),
        (from: "relay.output", to: "sink.input", policy: Buffer(8)),
    ],
)"#,
        )
        .unwrap();
        let d = crate::commands::deploy::load(file.to_str().unwrap()).expect("valid");
        let _ = std::fs::remove_dir_all(&dir);
        d
    }

    #[test]
    fn random_kills_pick_only_components_that_restart() {
        let d = deployment();
        let chaos = Chaos::parse("random@10s", &d).unwrap();
        let (_, candidates, _) = chaos.random.expect("a random plan");
        assert_eq!(candidates, ["relay", "sink"]);
        // Named, a component without a restart policy can still be killed.
        let named = Chaos::parse("source@1s", &d).unwrap();
        assert_eq!(
            named.planned,
            [(Duration::from_secs(1), "source".to_string())]
        );
    }
}
