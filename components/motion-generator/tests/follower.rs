//! Path follower behaviour: stop-at-each and blend execution, commands mid-motion
//! (new path, stop, abort, resume), reset to a measured state, and refusals.

mod common;

use common::{check_step, check_values, distance, speed};
use kiste_motion_generator::config::GeneratorConfig;
use kiste_motion_generator::follower::{
    MotionState, Path, PathError, PathFollower, PathMode, Setpoint,
};
use kiste_motion_generator::limits::{AXES, JointLimits, Joints};
use kiste_motion_generator::sampling::{random_position, random_state};
use kiste_motion_generator::state::{JointState, Quantity};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use std::f64::consts::FRAC_PI_2;

/// The KR 150 home pose (0, −90°, 90°, 0, 90°, 0).
const HOME: Joints = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0];

fn config(cycle: f64) -> GeneratorConfig {
    GeneratorConfig {
        cycle_time: cycle,
        ..GeneratorConfig::kr150()
    }
}

/// A planner-like path: a sweep over the container with a few intermediate points.
fn sweep() -> Vec<Joints> {
    vec![
        [0.3, -1.4, 1.4, 0.2, 1.4, 0.5],
        [0.6, -1.2, 1.2, 0.4, 1.2, 1.0],
        [0.9, -1.1, 1.0, 0.6, 1.0, 1.5],
        [1.2, -1.0, 0.9, 0.8, 0.9, 2.0],
        [1.0, -1.3, 1.3, 0.4, 1.3, 1.0],
    ]
}

/// A path that keeps moving: some axes reverse at a waypoint, never all at once.
fn flowing() -> Vec<Joints> {
    vec![
        [0.3, -1.4, 1.4, 0.2, 1.4, 0.5],
        [0.6, -1.2, 1.2, 0.4, 1.2, 1.0],
        [0.9, -1.1, 1.0, 0.6, 1.0, 1.5],
        [1.2, -1.0, 0.9, 0.8, 0.9, 2.0],
        [1.5, -1.1, 1.1, 1.0, 1.0, 2.2],
    ]
}

/// Runs until the follower holds (Done/Idle/Aborted), checking every step; returns the
/// samples.
fn run_to_rest(f: &mut PathFollower, limits: &JointLimits, max_cycles: usize) -> Vec<Setpoint> {
    let dt = f.cycle_time();
    let mut prev = *f.setpoint();
    let mut out = Vec::new();
    for k in 0..max_cycles {
        let s = *f.update();
        check_step(&prev, &s, dt, limits).unwrap_or_else(|e| panic!("cycle {k}: {e}"));
        out.push(s);
        prev = s;
        if matches!(
            s.state,
            MotionState::Done | MotionState::Idle | MotionState::Aborted
        ) {
            return out;
        }
    }
    panic!("did not come to rest within {max_cycles} cycles");
}

/// Distance of `p` from the straight segment a–b.
fn distance_to_segment(p: &Joints, a: &Joints, b: &Joints) -> f64 {
    let ab: Vec<f64> = (0..AXES).map(|i| b[i] - a[i]).collect();
    let ap: Vec<f64> = (0..AXES).map(|i| p[i] - a[i]).collect();
    let len2: f64 = ab.iter().map(|x| x * x).sum();
    let t = if len2 > 0.0 {
        (ab.iter().zip(&ap).map(|(x, y)| x * y).sum::<f64>() / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q: Joints = core::array::from_fn(|i| a[i] + t * ab[i]);
    distance(p, &q)
}

/// The planner checks stop-at-each motions as straight joint-space lines: every random
/// rest-to-rest move, at full speed and scaled down, must stay on its line (rsruckig's own
/// phase synchronisation left it in 143 of 3000 such moves, by up to 0.25 rad).
#[test]
fn random_stop_at_each_moves_stay_on_their_line() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let limits = JointLimits::kr150();
    let cfg = config(0.012);
    for trial in 0..600 {
        let a = random_position(&mut rng, &limits);
        let b = random_position(&mut rng, &limits);
        let scale = [1.0, 0.8, 0.5, 0.25][trial % 4];
        let mut f = PathFollower::new(&cfg, &JointState::at_rest(a)).unwrap();
        let wps = [b];
        f.set_path(&Path {
            id: 1,
            waypoints: &wps,
            speed_scale: scale,
            mode: PathMode::StopAtEach,
        })
        .unwrap();
        let samples = run_to_rest(&mut f, &limits.scaled(scale), 100_000);
        assert_eq!(samples.last().unwrap().state, MotionState::Done);
        for s in &samples {
            let d = distance_to_segment(&s.position, &a, &b);
            assert!(
                d < 1e-9,
                "trial {trial} (scale {scale}): {d} rad off the line {a:?} → {b:?}"
            );
        }
    }
}

#[test]
fn stop_at_each_runs_straight_lines_and_rests_at_every_waypoint() {
    let mut f = PathFollower::new(&config(0.004), &JointState::at_rest(HOME)).unwrap();
    let wps = sweep();
    let scale = 0.7;
    f.set_path(&Path {
        id: 7,
        waypoints: &wps,
        speed_scale: scale,
        mode: PathMode::StopAtEach,
    })
    .unwrap();
    assert_eq!(f.state(), MotionState::Moving);
    let limits = JointLimits::kr150().scaled(scale);
    let samples = run_to_rest(&mut f, &limits, 100_000);
    let last = samples.last().unwrap();
    assert_eq!(last.state, MotionState::Done);
    assert_eq!(last.path_id, 7);
    assert_eq!(last.progress.overall, 1.0);
    assert!(distance(&last.position, wps.last().unwrap()) < 1e-6);
    assert_eq!(last.velocity, [0.0; AXES]);

    // Every sample lies on the straight line of its segment; the waypoint index and the
    // overall progress never decrease.
    let mut prev_overall = 0.0;
    let mut prev_wp = 0;
    for s in &samples {
        let i = s.progress.waypoint;
        let a = if i == 0 { HOME } else { wps[i - 1] };
        let d = if s.state == MotionState::Moving {
            distance_to_segment(&s.position, &a, &wps[i])
        } else {
            0.0
        };
        assert!(d < 1e-6, "sample {s:?} is {d} off its straight segment");
        assert!(s.progress.overall >= prev_overall - 1e-12);
        assert!(i >= prev_wp);
        prev_overall = s.progress.overall;
        prev_wp = i;
    }
    // Each intermediate waypoint is reached at rest: the slowest sample near it is ~0.
    for w in &wps[..wps.len() - 1] {
        let near = samples
            .iter()
            .filter(|s| distance(&s.position, w) < 1e-3)
            .map(speed)
            .fold(f64::INFINITY, f64::min);
        assert!(near < 0.02, "speed near waypoint {w:?}: {near}");
    }
}

#[test]
fn blend_passes_waypoints_without_stopping_and_is_faster() {
    let wps = flowing();
    let limits = JointLimits::kr150();
    let mut durations = Vec::new();
    for mode in [PathMode::StopAtEach, PathMode::Blend] {
        let mut f = PathFollower::new(&config(0.001), &JointState::at_rest(HOME)).unwrap();
        f.set_path(&Path {
            id: 1,
            waypoints: &wps,
            speed_scale: 1.0,
            mode,
        })
        .unwrap();
        let samples = run_to_rest(&mut f, &limits, 100_000);
        assert_eq!(samples.last().unwrap().state, MotionState::Done);
        assert!(distance(&samples.last().unwrap().position, wps.last().unwrap()) < 1e-6);
        durations.push(samples.len() as f64 * f.cycle_time());
        if mode == PathMode::Blend {
            assert_eq!(f.degraded_waypoints(), 0);
            // The path keeps moving from the first cycle to the end.
            let moving = &samples[200..samples.len() - 200];
            let slowest = moving.iter().map(speed).fold(f64::INFINITY, f64::min);
            assert!(slowest > 0.05, "blend slowed down to {slowest} rad/s");
            // It passes every intermediate waypoint (within one 1 ms step) with speed.
            for (i, w) in wps[..wps.len() - 1].iter().enumerate() {
                let (d, s) = samples
                    .iter()
                    .map(|s| (distance(&s.position, w), speed(s)))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .unwrap();
                assert!(d < 5e-3, "waypoint {i} missed by {d}");
                assert!(s > 0.1, "waypoint {i} passed at {s} rad/s");
                // The pass-through velocity planned for it is non-zero.
                assert!(f.pass_velocities()[i].iter().any(|v| v.abs() > 0.05));
            }
        }
    }
    eprintln!(
        "sweep of {} waypoints: stop-at-each {:.3} s, blend {:.3} s",
        wps.len(),
        durations[0],
        durations[1]
    );
    assert!(
        durations[1] < 0.9 * durations[0],
        "blend {} s vs stop-at-each {} s",
        durations[1],
        durations[0]
    );
}

#[test]
fn blend_with_reversals_and_a_low_speed_scale_stays_within_the_scaled_limits() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let hw = JointLimits::kr150();
    for case in 0..40 {
        let scale = rng.random_range(0.1..=1.0);
        let limits = hw.scaled(scale);
        let n = rng.random_range(2..=12);
        let wps: Vec<Joints> = (0..n).map(|_| random_position(&mut rng, &hw)).collect();
        let mut f = PathFollower::new(&config(0.012), &JointState::at_rest(HOME)).unwrap();
        f.set_path(&Path {
            id: case,
            waypoints: &wps,
            speed_scale: scale,
            mode: PathMode::Blend,
        })
        .unwrap();
        let samples = run_to_rest(&mut f, &limits, 200_000);
        let last = samples.last().unwrap();
        assert_eq!(last.state, MotionState::Done, "case {case}");
        assert!(
            distance(&last.position, wps.last().unwrap()) < 1e-6,
            "case {case}"
        );
        assert_eq!(f.last_error(), None);
    }
}

#[derive(Debug, Clone, Copy)]
enum Command {
    NewPath,
    Stop,
    Abort,
    Resume,
    Reset,
}

/// Random commands at random cycles, mid-motion: every cycle must stay continuous and
/// inside the hardware limits, and the follower must always end at rest.
#[test]
fn random_commands_mid_motion_keep_the_setpoints_continuous() {
    let hw = JointLimits::kr150();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for cycle in [0.012, 0.004] {
        let mut f = PathFollower::new(&config(cycle), &JointState::at_rest(HOME)).unwrap();
        let mut prev = *f.setpoint();
        let mut commands = 0;
        let mut k = 0usize;
        while commands < 300 {
            k += 1;
            if rng.random_bool(0.03) || f.state() != MotionState::Moving && rng.random_bool(0.2) {
                commands += 1;
                let command = match rng.random_range(0..10) {
                    0..=4 => Command::NewPath,
                    5 | 6 => Command::Stop,
                    7 => Command::Abort,
                    8 => Command::Resume,
                    _ => Command::Reset,
                };
                match command {
                    Command::NewPath => {
                        let n = rng.random_range(1..=8);
                        let wps: Vec<Joints> =
                            (0..n).map(|_| random_position(&mut rng, &hw)).collect();
                        let mode = if rng.random_bool(0.5) {
                            PathMode::Blend
                        } else {
                            PathMode::StopAtEach
                        };
                        let scale = rng.random_range(0.1..=1.0);
                        f.set_path(&Path {
                            id: k as u64,
                            waypoints: &wps,
                            speed_scale: scale,
                            mode,
                        })
                        .unwrap();
                        assert_eq!(f.state(), MotionState::Moving);
                    }
                    Command::Stop => {
                        let was = f.state();
                        f.stop().unwrap();
                        if was == MotionState::Moving {
                            assert_eq!(f.state(), MotionState::Stopping);
                        }
                    }
                    Command::Abort => {
                        f.abort().unwrap();
                        assert!(matches!(
                            f.state(),
                            MotionState::Stopping | MotionState::Aborted
                        ));
                    }
                    Command::Resume => {
                        let _ = f.resume();
                    }
                    Command::Reset => {
                        // The "measured" state equals the set-point (as after a restart
                        // of the generator with the robot following perfectly).
                        f.reset_to(&f.setpoint().joint_state()).unwrap();
                    }
                }
            }
            let s = *f.update();
            check_step(&prev, &s, cycle, &hw).unwrap_or_else(|e| {
                panic!("cycle {k} (dt {cycle}) after {commands} commands: {e}")
            });
            prev = s;
            assert!(k < 2_000_000);
        }
        f.abort().unwrap();
        let samples = run_to_rest(&mut f, &hw, 100_000);
        assert_eq!(samples.last().unwrap().state, MotionState::Aborted);
    }
}

#[test]
fn abort_stops_faster_than_stop_and_drops_the_path() {
    let hw = JointLimits::kr150();
    let wps = [[2.5, -0.5, 0.0, 3.0, -1.0, 4.0]];
    for cut in [20, 60, 100] {
        let mut cycles = Vec::new();
        for abort in [false, true] {
            let mut f = PathFollower::new(&config(0.012), &JointState::at_rest(HOME)).unwrap();
            f.set_path(&Path {
                id: 3,
                waypoints: &wps,
                speed_scale: 1.0,
                mode: PathMode::Blend,
            })
            .unwrap();
            for _ in 0..cut {
                f.update();
            }
            assert!(speed(f.setpoint()) > 0.1);
            if abort {
                f.abort().unwrap()
            } else {
                f.stop().unwrap()
            }
            assert_eq!(f.state(), MotionState::Stopping);
            let samples = run_to_rest(&mut f, &hw, 10_000);
            let last = samples.last().unwrap();
            assert_eq!(last.velocity, [0.0; AXES]);
            assert_eq!(last.path_id, 3);
            if abort {
                assert_eq!(last.state, MotionState::Aborted);
                assert_eq!(f.resume(), Err(PathError::NothingToResume));
            } else {
                assert_eq!(last.state, MotionState::Idle);
                // A stopped path can be resumed and then finishes at its goal.
                f.resume().unwrap();
                let done = run_to_rest(&mut f, &hw, 10_000);
                let end = done.last().unwrap();
                assert_eq!(end.state, MotionState::Done);
                assert!(distance(&end.position, &wps[0]) < 1e-6);
                assert!(done.first().unwrap().progress.overall >= samples[0].progress.overall);
            }
            cycles.push(samples.len());
        }
        assert!(
            cycles[1] <= cycles[0],
            "abort {} cycles vs stop {} cycles",
            cycles[1],
            cycles[0]
        );
    }
}

#[test]
fn stop_is_jerk_limited_within_the_path_limits() {
    let scale = 0.5;
    let limits = JointLimits::kr150().scaled(scale);
    let wps = [[2.5, -0.5, 0.0, 3.0, -1.0, 4.0]];
    let mut f = PathFollower::new(&config(0.004), &JointState::at_rest(HOME)).unwrap();
    f.set_path(&Path {
        id: 1,
        waypoints: &wps,
        speed_scale: scale,
        mode: PathMode::StopAtEach,
    })
    .unwrap();
    for _ in 0..300 {
        f.update();
    }
    f.stop().unwrap();
    let samples = run_to_rest(&mut f, &limits, 10_000);
    assert_eq!(samples.last().unwrap().state, MotionState::Idle);
    // The stop of a straight-line motion stays on the line.
    for s in &samples {
        assert!(distance_to_segment(&s.position, &HOME, &wps[0]) < 1e-6);
    }
}

#[test]
fn new_path_with_lower_speed_scale_mid_motion_recovers_within_hardware_limits() {
    let hw = JointLimits::kr150();
    let mut f = PathFollower::new(&config(0.012), &JointState::at_rest(HOME)).unwrap();
    let fast = [[2.5, -0.5, 0.0, 3.0, -1.0, 4.0]];
    f.set_path(&Path {
        id: 1,
        waypoints: &fast,
        speed_scale: 1.0,
        mode: PathMode::Blend,
    })
    .unwrap();
    for _ in 0..80 {
        f.update();
    }
    let slow = [[0.0, -1.0, 1.0, 0.0, 1.0, 0.0]];
    f.set_path(&Path {
        id: 2,
        waypoints: &slow,
        speed_scale: 0.1,
        mode: PathMode::StopAtEach,
    })
    .unwrap();
    let samples = run_to_rest(&mut f, &hw, 100_000);
    let last = samples.last().unwrap();
    assert_eq!((last.state, last.path_id), (MotionState::Done, 2));
    assert!(distance(&last.position, &slow[0]) < 1e-6);
    // The excess motion is shed within the hardware limits (checked above); from the first
    // cycle inside the scaled limits on, everything stays inside them.
    let scaled = hw.scaled(0.1);
    let first = samples
        .iter()
        .position(|s| check_values(s, &scaled).is_ok())
        .expect("reaches the scaled limits");
    assert!(first as f64 * 0.012 < 2.0, "shedding took {first} cycles");
    let mut prev = samples[first];
    for s in &samples[first + 1..] {
        check_step(&prev, s, 0.012, &scaled).unwrap();
        prev = *s;
    }
}

#[test]
fn reset_to_a_measured_state_holds_or_stops_from_it() {
    let hw = JointLimits::kr150();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut f = PathFollower::new(&config(0.012), &JointState::at_rest(HOME)).unwrap();
    for _ in 0..50 {
        let measured = random_state(&mut rng, &hw);
        f.reset_to(&measured).unwrap();
        assert_eq!(f.state(), MotionState::Stopping);
        assert_eq!(f.setpoint().joint_state(), measured);
        let samples = run_to_rest(&mut f, &hw, 10_000);
        assert_eq!(samples.last().unwrap().state, MotionState::Idle);
        // A path then starts from where the stop ended.
        let wps = [random_position(&mut rng, &hw)];
        f.set_path(&Path {
            id: 9,
            waypoints: &wps,
            speed_scale: 0.5,
            mode: PathMode::Blend,
        })
        .unwrap();
        let done = run_to_rest(&mut f, &hw, 100_000);
        assert!(distance(&done.last().unwrap().position, &wps[0]) < 1e-6);
    }
    let rest = JointState::at_rest(HOME);
    f.reset_to(&rest).unwrap();
    assert_eq!(f.state(), MotionState::Idle);
    assert_eq!(f.update().position, HOME);

    // A measured state outside the limits is refused and changes nothing.
    let mut bad = rest;
    bad.position[1] = 0.2;
    let e = f.reset_to(&bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "start state rejected: axis a2: position 0.2 is outside the limit {}",
            hw.axes[1].position_max
        )
    );
    let mut nan = rest;
    nan.velocity[5] = f64::NAN;
    assert!(f.reset_to(&nan).is_err());
    assert_eq!(f.update().position, HOME);
    assert_eq!(f.state(), MotionState::Idle);
}

#[test]
fn invalid_paths_are_refused_and_leave_the_motion_unchanged() {
    let cfg = GeneratorConfig {
        max_waypoints: 4,
        ..config(0.012)
    };
    let mut f = PathFollower::new(&cfg, &JointState::at_rest(HOME)).unwrap();
    let wps = [[1.0, -1.0, 1.0, 0.0, 1.0, 0.0]];
    f.set_path(&Path {
        id: 1,
        waypoints: &wps,
        speed_scale: 1.0,
        mode: PathMode::Blend,
    })
    .unwrap();
    for _ in 0..10 {
        f.update();
    }
    let before = *f.setpoint();
    let mut bad = vec![[0.0, -1.0, 1.0, 0.0, 1.0, 0.0]; 3];
    bad[2][4] = 2.5; // a5 beyond its range
    let e = f
        .set_path(&Path {
            id: 2,
            waypoints: &bad,
            speed_scale: 1.0,
            mode: PathMode::Blend,
        })
        .unwrap_err();
    match e {
        PathError::Waypoint { index, violation } => {
            assert_eq!(
                (index, violation.axis, violation.quantity),
                (2, 4, Quantity::Position)
            );
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(e.to_string().starts_with("waypoint 2: axis a5"));
    let five = [wps[0]; 5];
    assert_eq!(
        f.set_path(&Path {
            id: 2,
            waypoints: &five,
            speed_scale: 1.0,
            mode: PathMode::Blend
        }),
        Err(PathError::TooManyWaypoints { count: 5, max: 4 })
    );
    assert_eq!(
        f.set_path(&Path {
            id: 2,
            waypoints: &[],
            speed_scale: 1.0,
            mode: PathMode::Blend
        }),
        Err(PathError::Empty)
    );
    for s in [0.0, -0.5, 1.5, f64::NAN] {
        assert!(matches!(
            f.set_path(&Path {
                id: 2,
                waypoints: &wps,
                speed_scale: s,
                mode: PathMode::Blend
            }),
            Err(PathError::SpeedScale(_))
        ));
    }
    let mut nan = wps;
    nan[0][0] = f64::NAN;
    assert!(
        f.set_path(&Path {
            id: 2,
            waypoints: &nan,
            speed_scale: 1.0,
            mode: PathMode::Blend
        })
        .is_err()
    );
    // The original motion continues undisturbed.
    assert_eq!(*f.setpoint(), before);
    let s = *f.update();
    check_step(&before, &s, 0.012, &JointLimits::kr150()).unwrap();
    assert_eq!((s.path_id, s.state), (1, MotionState::Moving));
}

#[test]
fn duplicate_waypoints_and_the_current_position_as_waypoint_are_harmless() {
    let hw = JointLimits::kr150();
    let a = [0.5, -1.2, 1.2, 0.3, 1.2, 0.5];
    let wps = [HOME, a, a, a, [0.7, -1.1, 1.1, 0.4, 1.1, 0.9]];
    for mode in [PathMode::StopAtEach, PathMode::Blend] {
        let mut f = PathFollower::new(&config(0.012), &JointState::at_rest(HOME)).unwrap();
        f.set_path(&Path {
            id: 4,
            waypoints: &wps,
            speed_scale: 1.0,
            mode,
        })
        .unwrap();
        let samples = run_to_rest(&mut f, &hw, 10_000);
        let last = samples.last().unwrap();
        assert_eq!(last.state, MotionState::Done);
        assert!(distance(&last.position, &wps[4]) < 1e-6);
    }
    // A one-waypoint path to where the robot already is finishes in the first cycle.
    let mut f = PathFollower::new(&config(0.012), &JointState::at_rest(HOME)).unwrap();
    f.set_path(&Path {
        id: 5,
        waypoints: &[HOME],
        speed_scale: 1.0,
        mode: PathMode::Blend,
    })
    .unwrap();
    let s = *f.update();
    assert_eq!((s.state, s.position), (MotionState::Done, HOME));
}

#[test]
fn a_follower_created_from_a_moving_state_stops_first() {
    let hw = JointLimits::kr150();
    let mut moving = JointState::at_rest(HOME);
    moving.velocity = [0.5, -0.3, 0.2, 1.0, -0.8, 2.0];
    moving.acceleration = [1.0, 0.5, -0.5, 0.0, 2.0, -3.0];
    let mut f = PathFollower::new(&config(0.012), &moving).unwrap();
    assert_eq!(f.state(), MotionState::Stopping);
    // The first cycle continues from the given state (run_to_rest checks every step
    // against the previous set-point, starting with this one).
    assert_eq!(f.setpoint().joint_state(), moving);
    let samples = run_to_rest(&mut f, &hw, 10_000);
    assert_eq!(samples.last().unwrap().state, MotionState::Idle);
    let mut fast = moving;
    fast.velocity[0] = 5.0;
    assert!(PathFollower::new(&config(0.012), &fast).is_err());
}
