//! The planner checks every blended run against where the robot would come to rest if the
//! set-point stream ended there ([`ExecutionModel::braking_stop`]); the RSI driver is what
//! brakes it. This test holds the model to the driver: a blended motion generator run is fed
//! to the driver's set-point follower, the stream ends at a chosen cycle, and the position
//! the driver brakes to must be the model's, within the model's margin.

use kiste_interfaces::JointSetpoint;
use kiste_motion_generator::config::GeneratorConfig;
use kiste_motion_generator::follower::{MotionState, Path, PathFollower, PathMode, Setpoint};
use kiste_motion_generator::limits::JointLimits;
use kiste_motion_generator::state::JointState;
use kiste_planner::execution::ExecutionModel;
use kiste_rsi_driver::component::RsiComponentConfig;
use kiste_rsi_driver::component::follower::SetpointFollower;

const CYCLE_NS: u64 = 12_000_000;
const T0: u64 = 1_000_000_000;

/// Every set-point of a blended run through a corner, all six axes moving.
fn blended_run() -> Vec<Setpoint> {
    let start = [0.0, -1.5, 1.5, 0.0, 1.0, 0.0];
    let waypoints = [
        [0.8, -1.3, 1.2, 0.5, 0.7, 0.4],
        [1.3, -0.9, 1.4, 0.2, 1.1, 1.0],
    ];
    let config = GeneratorConfig {
        cycle_time: 0.012,
        max_waypoints: 2,
        limits: JointLimits::kr150(),
    };
    let mut f = PathFollower::new(&config, &JointState::at_rest(start)).unwrap();
    f.set_path(&Path {
        id: 1,
        waypoints: &waypoints,
        speed_scale: 1.0,
        mode: PathMode::Blend,
    })
    .unwrap();
    let mut run = vec![*f.setpoint()];
    while run.last().unwrap().state != MotionState::Done {
        run.push(*f.update());
        assert!(run.len() < 10_000, "the run does not end");
    }
    run
}

/// Where the driver brings the robot to rest when the stream ends after `run[..=last]`: the
/// robot's frames every cycle, from the run's start until the target stops moving.
fn driver_stop(run: &[Setpoint], last: usize) -> [f64; 6] {
    let mut driver = SetpointFollower::new(&RsiComponentConfig::default());
    driver.begin(run[0].position);
    let mut target = run[0].position;
    let mut still = 0;
    for m in 0..5_000u64 {
        // The generator publishes each set-point at its stamp, until the stream ends.
        if let Some(sp) = run[..=last].get(m as usize) {
            driver.offer(&JointSetpoint {
                stamp_ns: T0 + m * CYCLE_NS,
                position: sp.position,
                velocity: sp.velocity,
                acceleration: sp.acceleration,
                ..Default::default()
            });
        }
        let next = driver.target(1_000 + 12 * m, Some(12), T0 + m * CYCLE_NS, None);
        still = if next == target && m as usize > last {
            still + 1
        } else {
            0
        };
        target = next;
        if still > 10 {
            return target;
        }
    }
    panic!("the driver did not stop");
}

#[test]
fn the_planners_braking_model_stops_where_the_rsi_driver_brakes_the_robot() {
    let run = blended_run();
    let model = ExecutionModel::default();
    let mut checked = 0;
    for last in (10..run.len() - 10).step_by(9) {
        let sp = &run[last];
        let speed = sp.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        if speed < 0.05 {
            continue;
        }
        let modelled = model.braking_stop(&sp.position, &sp.velocity, &sp.acceleration);
        let braked = driver_stop(&run, last);
        // The planner checks the straight line from the set-point to the model's stop: the
        // driver's stop lies on it, not beyond its end, and the line is at most 5 % longer
        // than the driver's travel (the model's margin is 2 %: it is not so cautious that it
        // refuses blends for nothing).
        let along: Vec<f64> = (0..6).map(|i| modelled[i] - sp.position[i]).collect();
        let length2: f64 = along.iter().map(|d| d * d).sum();
        let t = (0..6)
            .map(|i| (braked[i] - sp.position[i]) * along[i])
            .sum::<f64>()
            / length2;
        let off_line = (0..6)
            .map(|i| (sp.position[i] + t.clamp(0.0, 1.0) * along[i] - braked[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            off_line <= 2e-4 && (0.95..=1.0).contains(&t),
            "stream ended at cycle {last} ({speed:.3} rad/s): the driver stopped at {braked:?}, \
             {off_line:.4} rad off the model's line to {modelled:?}, at {t:.3} of it"
        );
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} stops checked");
}
