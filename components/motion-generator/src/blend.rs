//! Pass-through velocities for blending through intermediate waypoints.
//!
//! The planner delivers sparse joint-space waypoints; in `Blend` mode the generator passes
//! the intermediate ones without stopping. The velocity at each intermediate waypoint is
//! chosen per axis from the two adjacent segments (a monotone, Fritsch–Carlson-like rule):
//!
//! 1. every segment gets an estimated duration `T`: the time-optimal rest-to-rest time of its
//!    slowest axis under the (speed-scaled) limits;
//! 2. every axis gets the segment's mean slope `s = Δq / T` on both sides of the waypoint;
//! 3. when both slopes have the same sign the axis passes with `BLEND_GAIN` times their
//!    harmonic mean, otherwise (the axis reverses, or one side does not move it) with zero;
//! 4. the result is capped by the velocity limit, by the velocity from which a stop fits
//!    into either adjacent segment (no overshoot of short segments), and by the velocity from
//!    which a stop still fits inside the joint range.
//!
//! Because all axes of a segment share `T`, the velocity vector at a waypoint points along a
//! blend of the two segment directions, so the joint-space path turns smoothly. The last
//! waypoint is always reached at rest.
//!
//! Dense waypoints make the motion crawl (a stop must fit into each short segment), and better
//! pass-through states do not help. Tried and dropped (2026-12-23): passing every waypoint with the
//! velocity *and acceleration* of one jerk-limited profile along the whole run. Between
//! waypoints 3 cm apart at 0.6 rad/s a segment lasts about 45 ms, and a jerk-limited motion
//! of that duration between fixed end states (position, velocity, acceleration) has almost
//! no freedom left (about `j·T³/12`, 7 µrad on A2): end states sampled from a profile along a
//! polyline are never that consistent, and rsruckig found each segment only as a detour of
//! about a second (a 20-waypoint lift took 21 s instead of 1 s). Dense runs need one
//! trajectory through the whole path (a time-parametrised spline), not point-to-point
//! segments; until then the planner runs straight motions through few of their waypoints,
//! held near their line (its `straight_tolerance`).

use rsruckig::brake::velocity_cap_third_order;

use crate::limits::{AXES, AxisLimits, JointLimits, Joints};

/// Factor on the harmonic mean of the adjacent mean slopes (a rest-to-rest segment's mean
/// velocity is well below its peak, so passing at the plain mean would slow down at every
/// waypoint).
pub const BLEND_GAIN: f64 = 1.5;

/// Safety factor on the stop-distance caps so that rounding can never make a target
/// velocity fail rsruckig's exact "stop fits inside the range" validation.
const CAP_MARGIN: f64 = 1.0 - 1e-6;

/// Time-optimal duration (s) of a jerk-limited rest-to-rest motion of one axis over
/// `distance` (rad, sign ignored) under `limits` (velocity, acceleration, jerk).
pub fn rest_to_rest_time(distance: f64, limits: &AxisLimits) -> f64 {
    let d = distance.abs();
    if d == 0.0 {
        return 0.0;
    }
    let (vm, am, jm) = (
        limits.max_velocity,
        limits.max_acceleration,
        limits.max_jerk,
    );
    // Time to go from rest to velocity v (and, by symmetry, back to rest).
    let ramp_time = |v: f64| {
        if v * jm >= am * am {
            v / am + am / jm
        } else {
            2.0 * (v / jm).sqrt()
        }
    };
    // Distance of accelerating to v and immediately braking back to rest: 2 * (v * t / 2).
    let peak_distance = |v: f64| v * ramp_time(v);
    if peak_distance(vm) <= d {
        return 2.0 * ramp_time(vm) + (d - peak_distance(vm)) / vm;
    }
    let v_triangle = am * am / jm; // peak velocity below which the acceleration is triangular
    let vp = if peak_distance(v_triangle) >= d {
        // v * 2 sqrt(v / j) = d
        (d * jm.sqrt() / 2.0).powf(2.0 / 3.0)
    } else {
        // v² / a + v a / j = d
        let k = am / jm;
        am / 2.0 * (-k + (k * k + 4.0 * d / am).sqrt())
    };
    2.0 * ramp_time(vp)
}

/// Estimated duration (s) of a rest-to-rest segment: the slowest axis' optimal time.
pub fn segment_time(from: &Joints, to: &Joints, limits: &JointLimits) -> f64 {
    (0..AXES)
        .map(|i| rest_to_rest_time(to[i] - from[i], &limits.axes[i]))
        .fold(0.0, f64::max)
}

/// Writes the pass-through velocity of every waypoint into `out[..waypoints.len()]`, the
/// motion starting at `start` (see the module documentation). The last waypoint gets zero.
/// `out` must be at least as long as `waypoints`.
pub fn blend_velocities(
    start: &Joints,
    waypoints: &[Joints],
    limits: &JointLimits,
    out: &mut [Joints],
) {
    let n = waypoints.len();
    if n == 0 {
        return;
    }
    let mut prev_point = *start;
    let mut prev_time = segment_time(start, &waypoints[0], limits);
    for i in 0..n - 1 {
        let here = &waypoints[i];
        let next = &waypoints[i + 1];
        let next_time = segment_time(here, next, limits);
        for axis in 0..AXES {
            let l = &limits.axes[axis];
            let d_prev = here[axis] - prev_point[axis];
            let d_next = next[axis] - here[axis];
            let s1 = if prev_time > 0.0 {
                d_prev / prev_time
            } else {
                0.0
            };
            let s2 = if next_time > 0.0 {
                d_next / next_time
            } else {
                0.0
            };
            out[i][axis] = if s1 * s2 > 0.0 {
                let mut v = (BLEND_GAIN * 2.0 * s1 * s2 / (s1 + s2)).abs();
                v = v.min(l.max_velocity);
                v = v.min(
                    CAP_MARGIN
                        * velocity_cap_third_order(d_prev.abs(), l.max_acceleration, l.max_jerk),
                );
                v = v.min(
                    CAP_MARGIN
                        * velocity_cap_third_order(d_next.abs(), l.max_acceleration, l.max_jerk),
                );
                let room = if s2 > 0.0 {
                    l.position_max - here[axis]
                } else {
                    here[axis] - l.position_min
                };
                v = v.min(
                    CAP_MARGIN * velocity_cap_third_order(room, l.max_acceleration, l.max_jerk),
                );
                v.copysign(s2)
            } else {
                0.0
            };
        }
        prev_point = *here;
        prev_time = next_time;
    }
    out[n - 1] = [0.0; AXES];
}

#[cfg(test)]
mod tests {
    use super::*;
    use rsruckig::prelude::*;

    fn ruckig_time(d: f64, l: &AxisLimits) -> f64 {
        let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 0.001);
        let mut input = InputParameter::new(None);
        let mut traj = Trajectory::new(None);
        input.target_position[0] = d;
        input.max_velocity[0] = l.max_velocity;
        input.max_acceleration[0] = l.max_acceleration;
        input.max_jerk[0] = l.max_jerk;
        otg.calculate(&input, &mut traj).unwrap();
        traj.get_duration()
    }

    #[test]
    fn rest_to_rest_time_matches_the_solver_in_all_three_regimes() {
        let l = JointLimits::kr150().axes[0];
        // Tiny (triangular acceleration), medium (no cruise), long (cruise).
        for d in [1e-4, 0.01, 0.3, 1.0, 2.0, 5.0] {
            let ours = rest_to_rest_time(d, &l);
            let theirs = ruckig_time(d, &l);
            assert!((ours - theirs).abs() < 1e-9, "d {d}: {ours} vs {theirs}");
            assert_eq!(rest_to_rest_time(-d, &l), ours);
        }
        assert_eq!(rest_to_rest_time(0.0, &l), 0.0);
    }

    #[test]
    fn collinear_waypoints_pass_with_velocity_and_reversals_stop() {
        let limits = JointLimits::kr150();
        let start = [0.0, -1.5, 0.0, 0.0, 0.0, 0.0];
        let wps = [
            [0.5, -1.5, 0.3, 0.0, 0.0, 0.0],
            [1.0, -1.5, 0.6, 0.0, 0.0, 0.0],
            [1.5, -1.5, 0.0, 0.0, 0.0, 0.0],
        ];
        let mut out = [[9.0; AXES]; 3];
        blend_velocities(&start, &wps, &limits, &mut out);
        assert!(out[0][0] > 0.3 && out[1][0] > 0.3, "{out:?}");
        assert!(
            out[0][2] > 0.0,
            "a3 keeps moving up through the first waypoint"
        );
        assert_eq!(out[1][2], 0.0, "a3 reverses at the second waypoint");
        assert_eq!(out[0][1], 0.0, "a2 does not move");
        assert_eq!(out[2], [0.0; AXES], "the last waypoint is reached at rest");
        for v in out.iter().flatten().zip(limits.axes.iter().cycle()) {
            assert!(v.0.abs() <= v.1.max_velocity);
        }
    }

    #[test]
    fn pass_velocity_near_a_joint_limit_allows_a_stop_inside_the_range() {
        let limits = JointLimits::kr150();
        let top = limits.axes[0].position_max;
        let start = [top - 2.0, -1.5, 0.0, 0.0, 0.0, 0.0];
        let wps = [
            [top - 1e-3, -1.5, 0.0, 0.0, 0.0, 0.0],
            [top, -1.5, 0.0, 0.0, 0.0, 0.0],
        ];
        let mut out = [[0.0; AXES]; 2];
        blend_velocities(&start, &wps, &limits, &mut out);
        let l = &limits.axes[0];
        let stop = rsruckig::brake::stop_distance_third_order(
            out[0][0],
            0.0,
            -l.max_acceleration,
            l.max_jerk,
        );
        assert!(out[0][0] > 0.0);
        assert!(stop <= 1e-3, "stop distance {stop}");
    }
}
