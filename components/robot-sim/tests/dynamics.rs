//! Servo tracking, limit violations and braking, set-point loss, vacuum timing.

use kiste_robot_sim::{
    JointLimits, MissingSetpoint, MotionMode, RobotConfig, RobotState, SimRobot, ViolationKind,
};
use std::f64::consts::PI;

const DT: f64 = 0.012;

/// A cosine profile from `start` by `delta` over `duration` seconds, evaluated at `t`.
fn cosine(start: f64, delta: f64, duration: f64, t: f64) -> f64 {
    let s = (t / duration).clamp(0.0, 1.0);
    start + delta * (1.0 - (PI * s).cos()) / 2.0
}

/// Checks the actual motion between two states is within the KR 150 limits (the jerk
/// estimate is the change of the per-step acceleration).
fn assert_within_limits(prev: &RobotState, next: &RobotState, what: &str) {
    let l = JointLimits::kr150();
    for i in 0..6 {
        assert!(
            next.velocity[i].abs() <= l.velocity[i] * (1.0 + 1e-6),
            "{what}: A{} velocity {}",
            i + 1,
            next.velocity[i]
        );
        assert!(
            next.acceleration[i].abs() <= l.acceleration[i] * (1.0 + 1e-9),
            "{what}: A{} acceleration {}",
            i + 1,
            next.acceleration[i]
        );
        let jerk = (next.acceleration[i] - prev.acceleration[i]) / DT;
        assert!(
            jerk.abs() <= l.jerk[i] * (1.0 + 1e-6),
            "{what}: A{} jerk {jerk}",
            i + 1
        );
        // Never jumps: the position moves at most v_max·dt per step.
        let dq = (next.position[i] - prev.position[i]).abs();
        assert!(
            dq <= l.velocity[i] * DT * (1.0 + 1e-6),
            "{what}: A{} moved {dq} in one step",
            i + 1
        );
    }
}

fn robot() -> SimRobot {
    SimRobot::new(&RobotConfig::default()).unwrap()
}

#[test]
fn step_response_lags_settles_and_never_overshoots() {
    let mut r = robot();
    let start = r.state().position;
    // The largest step A1 may take from rest: Δ/dt² within the acceleration limit.
    let delta = 0.9 * 3.0 * DT * DT;
    let mut target = start;
    target[0] += delta;
    let mut prev = *r.state();
    let mut errors = Vec::new();
    for _ in 0..60 {
        let s = *r.step(Some(&target));
        assert_within_limits(&prev, &s, "step response");
        assert!(
            s.position[0] <= target[0] + 1e-15,
            "overshoot: {}",
            s.position[0] - target[0]
        );
        assert!(s.position[0] >= prev.position[0] - 1e-15, "not monotone");
        errors.push(target[0] - s.position[0]);
        prev = s;
    }
    let c = r.state().counters;
    assert_eq!(c.violations.total(), 0);
    // A set-point step has unbounded jerk: the servo's safety net clamps the first cycles.
    assert!(
        c.servo_saturations <= 3,
        "{} saturated steps",
        c.servo_saturations
    );
    // A realistic lag: after one 12 ms cycle the robot is well short of the step ...
    assert!(
        errors[0] > 0.5 * delta,
        "moved {} of {delta} in one cycle",
        delta - errors[0]
    );
    // ... within 2 % after 15 cycles (critically damped, ω = 50 rad/s: ~0.12 s) ...
    assert!(
        errors[14] < 0.02 * delta,
        "error {} after 15 cycles",
        errors[14]
    );
    assert!(errors[4] > 0.02 * delta, "settled implausibly fast");
    // ... and exactly there after 0.7 s.
    assert!(errors[59] < 1e-9 * delta);
    assert_eq!(r.state().mode, MotionMode::Tracking);
}

#[test]
fn smooth_trajectory_is_tracked_with_velocity_proportional_lag() {
    let mut r = robot();
    let start = r.state().position;
    let (delta, duration) = (1.0, 2.0);
    let omega = RobotConfig::default().servo_bandwidth;
    let mut prev = *r.state();
    let mut max_lag: f64 = 0.0;
    let steps = (duration / DT).round() as usize;
    for k in 1..=steps + 60 {
        let mut q = start;
        q[0] = cosine(start[0], delta, duration, k as f64 * DT);
        q[3] = cosine(start[3], -0.5, duration, k as f64 * DT);
        let s = *r.step(Some(&q));
        assert_within_limits(&prev, &s, "trajectory");
        max_lag = max_lag.max(q[0] - s.position[0]);
        prev = s;
    }
    let c = r.state().counters;
    assert_eq!(c.violations.total(), 0, "{:?}", c.violations);
    assert_eq!(c.setpoints, (steps + 60) as u64);
    assert_eq!(
        c.servo_saturations, 0,
        "a smooth feasible stream is followed by the ideal servo"
    );
    // Lag of a critically damped servo at the peak speed v = πΔ/2T: about 2v/ω.
    let v_peak = PI * delta / (2.0 * duration);
    let expected = 2.0 * v_peak / omega;
    assert!(
        max_lag > 0.8 * expected && max_lag < 1.2 * expected,
        "lag {max_lag}, expected ~{expected}"
    );
    let s = r.state();
    assert!((s.position[0] - (start[0] + delta)).abs() < 1e-6);
    assert!((s.position[3] - (start[3] - 0.5)).abs() < 1e-6);
}

#[test]
fn fast_motion_on_all_axes_stays_within_limits() {
    let mut r = robot();
    let start = r.state().position;
    let l = JointLimits::kr150();
    // Per axis a cosine move with peak velocity v = πΔ/2T and acceleration a = π²Δ/2T² at
    // 90 % of the limits: T = πv/a, Δ = 2v²/a (less where the axis has no room).
    let room: [f64; 6] = [3.0, -0.8, 1.3, 5.0, -3.5, 5.0];
    let mut plan = [(0.0, 0.0); 6];
    for i in 0..6 {
        let (v, a) = (0.9 * l.velocity[i], 0.9 * l.acceleration[i]);
        let duration = PI * v / a;
        let delta = (2.0 * v * v / a).min(room[i].abs()).copysign(room[i]);
        plan[i] = (delta, duration);
    }
    let mut prev = *r.state();
    for k in 1..400 {
        let t = k as f64 * DT;
        let mut q = start;
        for i in 0..6 {
            q[i] = cosine(start[i], plan[i].0, plan[i].1, t);
        }
        let s = *r.step(Some(&q));
        assert_within_limits(&prev, &s, "fast motion");
        prev = s;
    }
    assert_eq!(
        r.state().counters.violations.total(),
        0,
        "{:?}",
        r.state().counters.violations
    );
}

/// Runs A1 up to a constant velocity `v` (cosine ramp) and returns the robot and its set-point.
fn cruising(config: &RobotConfig, v: f64) -> (SimRobot, [f64; 6], f64) {
    let mut r = SimRobot::new(config).unwrap();
    let mut q = r.state().position;
    // Ramp velocity with a cosine over 1 s: acceleration peak πv/2 < 3 rad/s² for v ≤ 1.8.
    let ramp = 1.0;
    let mut vel = 0.0;
    for k in 1..=((ramp + 0.5) / DT) as usize {
        let t = k as f64 * DT;
        vel = v * (1.0 - (PI * (t / ramp).min(1.0)).cos()) / 2.0;
        q[0] += vel * DT;
        r.step(Some(&q));
    }
    assert_eq!(r.state().counters.violations.total(), 0);
    (r, q, vel)
}

#[test]
fn a_velocity_violation_faults_and_brakes_within_limits() {
    let (mut r, mut q, v) = cruising(&RobotConfig::default(), 1.5);
    assert!((r.state().velocity[0] - v).abs() < 1e-3);
    q[0] += 0.1; // 8 rad/s implied: far beyond 1.83 rad/s
    let mut prev = *r.state();
    let s = *r.step(Some(&q));
    let viol = s.counters.violations;
    assert_eq!(viol.get(ViolationKind::Velocity, 0), 1);
    assert_eq!(viol.get(ViolationKind::Acceleration, 0), 1);
    assert_eq!(viol.total(), 2, "only A1 violated: {viol:?}");
    assert!(s.faults.violation && s.faults.any());
    assert_eq!(s.mode, MotionMode::Braking);
    assert_within_limits(&prev, &s, "violation step");
    prev = s;
    let mut steps = 0;
    while r.state().mode != MotionMode::Holding {
        q[0] += v * DT; // the stream goes on; it is ignored now
        let s = *r.step(Some(&q));
        assert_within_limits(&prev, &s, "braking");
        assert!(
            s.velocity[0] <= prev.velocity[0] + 1e-12,
            "speed must not grow while braking"
        );
        assert!(s.velocity[0] >= 0.0, "no reversal");
        prev = s;
        steps += 1;
        assert!(steps < 200, "does not come to rest");
    }
    // Jerk-limited stop from 1.5 rad/s at 3 rad/s²: about v/a + a/j = 0.6 s.
    assert!((40..=60).contains(&steps), "{steps} cycles to stop");
    let s = *r.state();
    assert!(s.counters.ignored_setpoints >= steps as u64);
    // Further set-points are ignored until the fault is acknowledged ...
    let here = s.position;
    r.step(Some(&here));
    assert_eq!(r.state().position, here);
    assert!(r.state().faults.violation);
    r.acknowledge_faults().unwrap();
    // ... then a set-point away from the actual position is a discontinuity ...
    let mut jump = here;
    jump[2] += 0.01;
    r.step(Some(&jump));
    assert_eq!(
        r.state()
            .counters
            .violations
            .get(ViolationKind::Discontinuity, 2),
        1
    );
    assert_eq!(r.state().mode, MotionMode::Holding);
    r.acknowledge_faults().unwrap();
    // ... and a continuous one resumes tracking.
    r.step(Some(&here));
    assert_eq!(r.state().mode, MotionMode::Tracking);
    assert!(!r.state().faults.any());
}

#[test]
fn acknowledging_while_braking_is_refused() {
    let (mut r, mut q, _) = cruising(&RobotConfig::default(), 1.0);
    q[0] = 99.0;
    r.step(Some(&q));
    assert_eq!(
        r.state()
            .counters
            .violations
            .get(ViolationKind::Position, 0),
        1
    );
    assert!(r.acknowledge_faults().is_err());
}

#[test]
fn crossing_a_position_limit_is_a_violation() {
    let mut config = RobotConfig::default();
    config.initial_position[0] = 3.1;
    let mut r = SimRobot::new(&config).unwrap();
    let start = r.state().position;
    let mut prev = *r.state();
    let mut violated_at = None;
    for k in 1..400 {
        let mut q = start;
        q[0] = cosine(3.1, 0.4, 3.0, k as f64 * DT); // heads to 3.5 > 3.2289
        let s = *r.step(Some(&q));
        assert_within_limits(&prev, &s, "limit approach");
        if s.faults.violation && violated_at.is_none() {
            violated_at = Some(q[0]);
        }
        prev = s;
    }
    let at = violated_at.expect("the limit crossing is detected");
    assert!(at > 3.2289 && at < 3.2289 + 0.02, "detected at {at}");
    let s = r.state();
    assert_eq!(s.counters.violations.get(ViolationKind::Position, 0), 1);
    assert_eq!(s.mode, MotionMode::Holding);
    // The actual may overrun by no more than lag + jerk-limited braking distance.
    assert!(
        s.position[0] < 3.2289 + 0.02,
        "stopped at {}",
        s.position[0]
    );
}

#[test]
fn setpoint_loss_extrapolates_then_brakes_and_reports() {
    let config = RobotConfig::default();
    let (mut r, mut q, v) = cruising(&config, 1.2);
    // A single lost set-point is bridged seamlessly.
    r.step(None);
    q[0] += 2.0 * v * DT;
    r.step(Some(&q));
    let s = *r.state();
    assert_eq!(
        (s.counters.violations.total(), s.counters.bridged_cycles),
        (0, 1)
    );
    assert!(!s.setpoint_timeout);

    // Now the stream stops.
    let mut prev = s;
    for n in 1..config.setpoint_timeout_cycles {
        let s = *r.step(None);
        assert_within_limits(&prev, &s, "bridging");
        assert!(!s.setpoint_timeout, "timeout too early at {n}");
        assert_eq!(s.mode, MotionMode::Tracking);
        prev = s;
    }
    let s = *r.step(None);
    assert!(s.setpoint_timeout);
    assert_eq!(s.mode, MotionMode::Braking);
    assert_eq!(s.counters.setpoint_timeouts, 1);
    assert!(!s.faults.any(), "set-point loss is not a fault");
    prev = s;
    while r.state().mode != MotionMode::Holding {
        let s = *r.step(None);
        assert_within_limits(&prev, &s, "timeout braking");
        assert!(s.velocity[0] >= 0.0 && s.velocity[0] <= prev.velocity[0] + 1e-12);
        prev = s;
    }
    assert!(r.state().setpoint_timeout);
    assert_eq!(r.state().counters.setpoint_timeouts, 1);
    // Holding: nothing moves without set-points.
    let here = r.state().position;
    for _ in 0..10 {
        r.step(None);
    }
    assert_eq!(r.state().position, here);
    // Set-points return, continuous with the actual state: motion resumes.
    let mut q = here;
    for k in 1..=50 {
        q[0] = cosine(here[0], -0.05, 0.5, k as f64 * DT);
        r.step(Some(&q));
    }
    let s = r.state();
    assert!(!s.setpoint_timeout && s.mode == MotionMode::Tracking);
    assert_eq!(s.counters.violations.total(), 0);
    assert_eq!(s.counters.setpoint_timeouts, 1);
}

/// After a set-point time-out the stop runs to rest: a stream that resumes mid-brake — its
/// sender never saw the robot brake, so continuing it would be a jump — is ignored, not a
/// violation; at rest, a set-point at the actual position resumes.
#[test]
fn a_timeout_stop_ignores_set_points_until_at_rest() {
    let config = RobotConfig::default();
    let (mut r, mut q, v) = cruising(&config, 1.2);
    for _ in 0..config.setpoint_timeout_cycles {
        r.step(None);
        q[0] += v * DT;
    }
    assert_eq!(r.state().mode, MotionMode::Braking);
    let mut prev = *r.state();
    let mut ignored = 0;
    while r.state().mode == MotionMode::Braking {
        q[0] += v * DT; // the stream goes on as if nothing happened
        let s = *r.step(Some(&q));
        assert_within_limits(&prev, &s, "braking with a stream");
        ignored += 1;
        prev = s;
    }
    let s = *r.state();
    assert_eq!(s.mode, MotionMode::Holding);
    assert_eq!(s.counters.violations.total(), 0);
    assert_eq!(s.counters.ignored_setpoints, ignored);
    let here = s.position;
    r.step(Some(&here));
    assert_eq!(r.state().mode, MotionMode::Tracking);
    assert_eq!(r.state().counters.violations.total(), 0);
}

#[test]
fn hold_policy_stops_the_reference_and_makes_resuming_at_speed_a_violation() {
    let config = RobotConfig {
        missing_setpoint: MissingSetpoint::Hold,
        ..RobotConfig::default()
    };
    let (mut r, mut q, v) = cruising(&config, 1.2);
    let mut prev = *r.state();
    let s = *r.step(None);
    assert_within_limits(&prev, &s, "hold");
    assert_eq!(s.commanded, q, "HOLDON keeps the last set-point");
    prev = s;
    q[0] += 2.0 * v * DT;
    let s = *r.step(Some(&q));
    assert_within_limits(&prev, &s, "resume");
    assert_eq!(s.counters.violations.get(ViolationKind::Acceleration, 0), 1);
    assert!(s.faults.violation);
}

#[test]
fn power_on_without_setpoints_reports_a_timeout_but_holds() {
    let mut r = robot();
    let here = r.state().position;
    for _ in 0..10 {
        r.step(None);
    }
    let s = r.state();
    assert!(s.setpoint_timeout);
    assert_eq!(s.counters.setpoint_timeouts, 1);
    assert_eq!((s.position, s.mode), (here, MotionMode::Holding));
}

#[test]
fn rsi_timeout_and_halt_stop_the_robot() {
    let (mut r, mut q, v) = cruising(&RobotConfig::default(), 1.0);
    r.fault_rsi_timeout();
    let mut prev = *r.state();
    while r.state().mode != MotionMode::Holding {
        q[0] += v * DT;
        let s = *r.step(Some(&q));
        assert_within_limits(&prev, &s, "rsi timeout braking");
        prev = s;
    }
    assert!(r.state().faults.rsi_timeout);
    assert_eq!(r.state().counters.faults, 1);

    let (mut r, mut q, v) = cruising(&RobotConfig::default(), 1.0);
    r.halt();
    while r.state().mode != MotionMode::Holding {
        q[0] += v * DT;
        r.step(Some(&q));
    }
    assert!(r.state().halted && !r.state().faults.any());
    r.release();
    let here = r.state().position;
    r.step(Some(&here));
    assert_eq!(r.state().mode, MotionMode::Tracking);
}

#[test]
fn vacuum_builds_up_after_the_configured_time() {
    let mut r = robot();
    r.command_vacuum(true);
    let mut steps = 0;
    while !r.step(None).vacuum.vacuum_ok {
        steps += 1;
        assert!(steps < 100);
    }
    assert_eq!(steps + 1, 25, "0.3 s build-up at 12 ms");
    r.set_sealed(false);
    assert!(!r.state().vacuum.vacuum_ok);
    r.step(None);
    assert!(!r.state().vacuum.vacuum_ok && r.state().vacuum.commanded);
    r.set_sealed(true);
    r.command_vacuum(false);
    r.step(None);
    assert!(!r.state().vacuum.vacuum_ok);
}

#[test]
fn non_finite_setpoints_are_position_violations() {
    let mut r = robot();
    let mut q = r.state().position;
    q[4] = f64::NAN;
    r.step(Some(&q));
    assert_eq!(
        r.state()
            .counters
            .violations
            .get(ViolationKind::Position, 4),
        1
    );
    assert!(r.state().position.iter().all(|p| p.is_finite()));
}
