//! The RSI driver's set-point follower between the real motion generator (path follower) and
//! the simulated KR 150, on two unsynchronised 12 ms schedules with seeded jitter, in
//! simulated time (no processes, no sleeping): at every phase between the two clocks, with
//! late generator cycles, late frames and a robot that skips cycles now and then (its IPOC
//! falls behind the wall clock, as a simulated controller's does after a stall), the robot
//! sees no limit violation and the driver never refuses, loses or restarts anything.

use kiste_interfaces::JointSetpoint;
use kiste_motion_generator::config::GeneratorConfig;
use kiste_motion_generator::follower::{MotionState, Path, PathFollower, PathMode};
use kiste_motion_generator::state::JointState;
use kiste_robot_sim::{RobotConfig, SimRobot};
use kiste_rsi_driver::component::RsiComponentConfig;
use kiste_rsi_driver::component::follower::SetpointFollower;
use kiste_rsi_driver::component::shaper::Feedback;

const PERIOD_NS: u64 = 12_000_000;

/// SplitMix64.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A latency: 20..100 µs, with probability `p` a spike of up to `spike_ns` more.
    fn latency(&mut self, p: f64, spike_ns: f64) -> u64 {
        let base = 20_000.0 + 80_000.0 * self.unit();
        let spike = if self.unit() < p {
            spike_ns * self.unit()
        } else {
            0.0
        };
        (base + spike) as u64
    }
}

struct Outcome {
    violations: u64,
    paths: u64,
    tracking: u64,
    refused: u64,
    lost: u64,
    not_following: u64,
    restarts: u64,
}

/// `seconds` of blended three-waypoint paths at full speed; the robot's clock is `phase_ns`
/// after the generator's and skips a cycle every `skip_every` cycles (0: never); every
/// `stall_every` generator cycles (0: never) the generator stalls for 150 ms (its set-points
/// of that time arrive at once afterwards).
fn simulate(
    config: &RsiComponentConfig,
    phase_ns: u64,
    skip_every: u64,
    stall_every: u64,
    seconds: u64,
    seed: u64,
) -> Outcome {
    use std::f64::consts::FRAC_PI_2;
    let home = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0];
    let mut robot = SimRobot::new(&RobotConfig::default()).unwrap();
    let mut generator =
        PathFollower::new(&GeneratorConfig::kr150(), &JointState::at_rest(home)).unwrap();
    let mut driver = SetpointFollower::new(config);
    driver.begin(home);
    let mut rng = Rng(seed ^ phase_ns);
    let g0 = 1_000_000_000u64;
    let mut robot_clock = g0 + phase_ns;
    let (mut k, mut paths) = (0u64, 0u64);
    // Set-points written but not yet visible to the driver: (visible at, sample).
    let mut in_flight: Vec<(u64, JointSetpoint)> = Vec::new();
    let mut waypoints = [[0.0; 6]; 3];
    for m in 0..seconds * 1000 / 12 {
        if skip_every > 0 && m % skip_every == skip_every / 2 {
            robot_clock += PERIOD_NS; // a stall: the robot's cycle starts a period late
        }
        // The frame of robot cycle m reaches the driver a latency later (1 %: up to 3 ms).
        let arrival = robot_clock + rng.latency(0.01, 3e6);
        robot_clock += PERIOD_NS;
        while g0 + k * PERIOD_NS <= arrival {
            if matches!(
                generator.setpoint().state,
                MotionState::Idle | MotionState::Done
            ) {
                paths += 1;
                for w in &mut waypoints {
                    for (i, q) in w.iter_mut().enumerate() {
                        *q = home[i] + 0.5 * (2.0 * rng.unit() - 1.0);
                    }
                }
                generator
                    .set_path(&Path {
                        id: paths,
                        waypoints: &waypoints,
                        speed_scale: 1.0,
                        mode: PathMode::Blend,
                    })
                    .unwrap();
            }
            let s = *generator.update();
            let stamp = g0 + k * PERIOD_NS;
            // Written a latency after its cycle's time (1 %: up to 8 ms late).
            let mut visible = stamp + rng.latency(0.01, 8e6);
            if stall_every > 0 && k % stall_every < 13 && k > stall_every {
                visible = visible.max(g0 + (k - k % stall_every) * PERIOD_NS + 150_000_000);
            }
            in_flight.push((
                visible,
                JointSetpoint {
                    stamp_ns: stamp,
                    position: s.position,
                    velocity: s.velocity,
                    acceleration: s.acceleration,
                    ..JointSetpoint::default()
                },
            ));
            k += 1;
        }
        // A `Data` connection: the driver sees the newest visible sample.
        if let Some(i) = in_flight.iter().rposition(|(t, _)| *t <= arrival) {
            driver.offer(&in_flight[i].1);
            in_flight.drain(..=i);
        }
        // The frame carries the robot's state at the start of its cycle.
        let feedback = Feedback {
            actual: robot.state().position,
            commanded: Some(robot.state().commanded),
            late: None,
        };
        let target = driver.target(1_000_000 + 12 * m, Some(12), arrival, Some(&feedback));
        robot.step(Some(&target));
    }
    let c = driver.shaper().counters();
    Outcome {
        violations: robot.state().counters.violations.total(),
        paths,
        tracking: c.tracking,
        refused: c.rejected,
        lost: c.losses,
        not_following: c.not_following,
        restarts: driver.timebase().reanchors(),
    }
}

#[test]
fn default_evaluation_gives_the_robot_no_violation_at_any_clock_phase() {
    let config = RsiComponentConfig::default();
    let cases = [
        (0.02, 0),
        (0.1, 0),
        (3.0, 0),
        (6.0, 800),
        (9.0, 300),
        (11.9, 1500),
    ];
    for (i, (phase_ms, skip_every)) in cases.into_iter().enumerate() {
        let o = simulate(
            &config,
            (phase_ms * 1e6) as u64,
            skip_every,
            0,
            120,
            17 + i as u64,
        );
        let case = format!("phase {phase_ms} ms, a skipped robot cycle every {skip_every}");
        assert_eq!(o.violations, 0, "{case}");
        assert_eq!(
            (o.refused, o.lost, o.not_following, o.restarts),
            (0, 0, 0, 0),
            "{case}: refused, lost, not following, schedule restarts"
        );
        assert!(o.paths > 20, "{case}: only {} paths", o.paths);
        assert!(
            o.tracking as f64 > 0.99 * (120_000.0 / 12.0),
            "{case}: tracked {} cycles",
            o.tracking
        );
    }
}

#[test]
fn a_stalled_generator_makes_the_driver_brake_within_the_robots_limits() {
    let config = RsiComponentConfig::default();
    for (i, phase_ms) in [0.5, 7.0].iter().enumerate() {
        // The generator stalls for 150 ms every 6 s; the open-loop path follower then goes on
        // where it was, which the driver refuses (a real generator resynchronises).
        let o = simulate(&config, (phase_ms * 1e6) as u64, 0, 500, 60, 3 + i as u64);
        assert_eq!(o.violations, 0, "phase {phase_ms} ms");
        assert!(
            o.lost >= 1,
            "phase {phase_ms} ms: the stall was not noticed"
        );
    }
}
