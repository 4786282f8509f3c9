//! Per-axis motion laws: the tracking servo and the jerk-limited brake.
//!
//! The servo is a critically damped second-order system `q'' = ω²(r − q) − 2ω q'` whose
//! reference `r` ramps linearly from the previous to the new set-point over one step; it is
//! integrated exactly, so any step size is stable. Its step response never overshoots and its
//! impulse response is positive, so a set-point stream within the velocity and acceleration
//! limits yields an actual motion (essentially) within them; a safety net clamps the rare
//! remainder. The brake decelerates with bounded acceleration and jerk to rest without
//! reversing.

/// Position, velocity and acceleration of one axis (radians, rad/s, rad/s²).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisState {
    /// Position, radians.
    pub q: f64,
    /// Velocity, rad/s.
    pub v: f64,
    /// Acceleration during the last step, rad/s².
    pub a: f64,
}

/// Dynamic limits of one axis (all positive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisDynamics {
    /// Maximum |velocity|, rad/s.
    pub velocity: f64,
    /// Maximum |acceleration|, rad/s².
    pub acceleration: f64,
    /// Maximum |jerk|, rad/s³.
    pub jerk: f64,
}

/// Relative slack before a computed servo step counts as exceeding a limit (rounding).
const SLACK: f64 = 1e-9;
/// Relative velocity overshoot (rounding of the planner) tolerated before the velocity is
/// cut at the expense of the jerk limit.
const HARD_SLACK: f64 = 1e-6;

/// Result of one servo step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoStep {
    /// The new state.
    pub state: AxisState,
    /// Whether the ideal response exceeded a limit and was clamped.
    pub saturated: bool,
}

/// One exact step of the critically damped servo with bandwidth `omega` (rad/s) over `dt`,
/// the reference moving from `r0` with constant velocity `u`; clamped to `limits`.
///
/// `after_saturation` says the previous step was clamped: the ideal response then takes over
/// again only once its step is within the limits on average too, not just at its ends (from
/// a state the safety net left, the exact response can accelerate far harder inside the
/// step than at its ends, and kick the axis into a cycle between the two laws).
pub fn track(
    s: AxisState,
    r0: f64,
    u: f64,
    omega: f64,
    dt: f64,
    limits: &AxisDynamics,
    after_saturation: bool,
) -> ServoStep {
    // Error e = q − r obeys e'' + 2ωe' + ω²e = −2ωu; with f = e + 2u/ω the homogeneous
    // solution is f(t) = (f0 + k t)·e^(−ωt), k = f0' + ω f0.
    let f0 = s.q - r0 + 2.0 * u / omega;
    let g0 = s.v - u;
    let k = g0 + omega * f0;
    let decay = (-omega * dt).exp();
    let f = (f0 + k * dt) * decay;
    let fp = (g0 - omega * k * dt) * decay;
    let fpp = (-omega * (2.0 * g0 + omega * f0) + omega * omega * k * dt) * decay;
    let ideal = AxisState {
        q: r0 + u * dt - 2.0 * u / omega + f,
        v: u + fp,
        a: fpp,
    };
    // Accept the ideal step if it is within the limits (after saturation also on average over
    // the step) and its acceleration can still be ramped to zero at the jerk limit without
    // passing the velocity limit.
    let d = limits.jerk * dt;
    let within = (ideal.v + ramp_gain(ideal.a, d, dt)).abs() <= limits.velocity * (1.0 + SLACK)
        && ideal.v.abs() <= limits.velocity * (1.0 + SLACK)
        && ideal.a.abs() <= limits.acceleration * (1.0 + SLACK)
        && (!after_saturation || (ideal.v - s.v).abs() <= limits.acceleration * dt * (1.0 + SLACK))
        && (ideal.a - s.a).abs() <= d * (1.0 + SLACK);
    if within {
        return ServoStep {
            state: ideal,
            saturated: false,
        };
    }
    // Safety net: a constant-acceleration step toward a goal velocity within all limits,
    // reducing acceleration early enough (at the jerk limit) not to overshoot the velocity
    // limit. Velocity and acceleration limits are hard; jerk yields only if they conflict.
    //
    // The goal is the ideal velocity, but never faster toward the reference than the speed
    // from which the axis can still stop on it (relative to the reference's own motion): far
    // from the reference the ideal response asks for ω·error, which the limits cannot brake
    // in time, and chasing it overshoots by more on every pass. Both bounds are continuous
    // in the error, so the hand-over to the ideal response near the reference has no seam.
    // The error to where the servo settles behind a reference moving at `u` (a critically
    // damped servo lags a ramp by 2u/ω).
    let e = r0 + u * dt - 2.0 * u / omega - (s.q + s.v * dt);
    let reach = stopping_speed(e.abs(), BRAKE_SHARE * limits.acceleration, limits.jerk);
    let relative = ideal.v - u;
    let toward = if relative * e > 0.0 {
        relative.signum() * relative.abs().min(reach)
    } else {
        relative
    };
    let v_goal = (u + toward).clamp(-limits.velocity, limits.velocity);
    let (lo, hi) = jerk_band(s.a, d, limits.acceleration);
    let v_cap = limits.velocity * (1.0 + SLACK);
    // Approaching the reference, the velocity after ramping the acceleration back to zero
    // must not exceed the stopping speed either (the jerk limit makes acceleration lag).
    let x_hi = largest_with(lo, hi, |x| {
        s.v + ramp_gain(x, d, dt) <= v_cap
            && (e <= 0.0 || {
                let (gain, travel) = ramp(s.v, x, d, dt);
                s.v + gain
                    <= u + stopping_speed(
                        (e - travel + u * ramp_time(x, d, dt)).max(0.0),
                        BRAKE_SHARE * limits.acceleration,
                        limits.jerk,
                    )
            })
    });
    let x_lo = smallest_with(lo, hi, |x| {
        s.v + ramp_gain(x, d, dt) >= -v_cap
            && (e >= 0.0 || {
                let (gain, travel) = ramp(s.v, x, d, dt);
                s.v + gain
                    >= u - stopping_speed(
                        (travel - u * ramp_time(x, d, dt) - e).max(0.0),
                        BRAKE_SHARE * limits.acceleration,
                        limits.jerk,
                    )
            })
    });
    let wanted = (v_goal - s.v) / dt;
    let a = match (x_lo, x_hi) {
        (Some(l), Some(h)) if l <= h => wanted.clamp(l, h),
        (Some(l), Some(h)) => 0.5 * (l + h),
        // Too fast upward: decelerate as hard as the jerk allows (and vice versa).
        (_, None) => lo,
        (None, Some(_)) => hi,
    };
    ServoStep {
        state: integrate(s, a, dt, limits),
        saturated: true,
    }
}

/// Share of the acceleration limit the safety net plans to brake with when it approaches a
/// far reference (the rest absorbs the discretisation and the reference's own changes).
const BRAKE_SHARE: f64 = 0.8;

/// The largest speed from which an axis starting at zero acceleration can stop within
/// `distance` at deceleration `a` and jerk `j`: the inverse of `v²/2a + v·a/2j` (which
/// overestimates the distance of the short, triangular stops, so it errs on the safe side).
fn stopping_speed(distance: f64, a: f64, j: f64) -> f64 {
    let lag = a / (2.0 * j);
    a * (-lag + (lag * lag + 2.0 * distance / a).sqrt())
}

/// Accelerations reachable from `a` in one step: within `±d` (jerk) and `±a_max`.
fn jerk_band(a: f64, d: f64, a_max: f64) -> (f64, f64) {
    let (lo, hi) = ((a - d).max(-a_max), (a + d).min(a_max));
    if lo <= hi {
        (lo, hi)
    } else {
        let c = a.clamp(-a_max, a_max);
        (c, c)
    }
}

/// Velocity gained by applying acceleration `x` for one step and then ramping it to zero
/// at `d` per step (the jerk limit). Odd and increasing in `x`.
fn ramp_gain(x: f64, d: f64, dt: f64) -> f64 {
    let m = x.abs();
    let n = ((m / d).ceil() - 1.0).max(0.0);
    let gain = dt * (m * (n + 1.0) - d * n * (n + 1.0) / 2.0);
    gain.copysign(x)
}

/// Velocity gained and distance travelled, starting at velocity `v`, while applying `x` for
/// one step and then ramping it to zero at `d` per step (the jerk limit).
fn ramp(v: f64, x: f64, d: f64, dt: f64) -> (f64, f64) {
    let (mut vel, mut a, mut travel) = (v, x, 0.0);
    let sign = x.signum();
    loop {
        travel += vel * dt + 0.5 * a * dt * dt;
        vel += a * dt;
        if a == 0.0 {
            break;
        }
        let m = (a.abs() - d).max(0.0);
        a = sign * m;
        if m == 0.0 {
            break;
        }
    }
    (vel - v, travel)
}

/// Time of [`ramp`].
fn ramp_time(x: f64, d: f64, dt: f64) -> f64 {
    let n = ((x.abs() / d).ceil()).max(1.0);
    n * dt
}

/// Largest `x` in `[lo, hi]` with `ok(x)`, for `ok` true below some threshold.
fn largest_with(lo: f64, hi: f64, ok: impl Fn(f64) -> bool) -> Option<f64> {
    if ok(hi) {
        return Some(hi);
    }
    if !ok(lo) {
        return None;
    }
    let (mut a, mut b) = (lo, hi);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if ok(m) { a = m } else { b = m }
    }
    Some(a)
}

/// Smallest `x` in `[lo, hi]` with `ok(x)`, for `ok` true above some threshold.
fn smallest_with(lo: f64, hi: f64, ok: impl Fn(f64) -> bool) -> Option<f64> {
    largest_with(-hi, -lo, |x| ok(-x)).map(|x| -x)
}

/// Constant acceleration `a` over `dt`; if |v| would still exceed the velocity limit the
/// acceleration is cut (the velocity limit is hard).
fn integrate(s: AxisState, mut a: f64, dt: f64, limits: &AxisDynamics) -> AxisState {
    let v_max = limits.velocity;
    let v_end = s.v + a * dt;
    if v_end.abs() > v_max * (1.0 + HARD_SLACK) && v_end.abs() > s.v.abs() {
        a = ((v_max.copysign(v_end) - s.v) / dt).clamp(-limits.acceleration, limits.acceleration);
    }
    AxisState {
        q: s.q + s.v * dt + 0.5 * a * dt * dt,
        v: s.v + a * dt,
        a,
    }
}

/// Below this speed (rad/s) a braking axis counts as stopped.
const REST_SPEED: f64 = 1e-9;

/// Whether the axis is at rest (zero velocity and acceleration).
pub fn at_rest(s: &AxisState) -> bool {
    s.v == 0.0 && s.a == 0.0
}

/// One step of the jerk-limited brake: the strongest deceleration from which the axis can
/// still ramp its acceleration back to zero (at the jerk limit) without reversing.
pub fn brake(s: AxisState, limits: &AxisDynamics, dt: f64) -> AxisState {
    let d = limits.jerk * dt;
    if s.v.abs() <= REST_SPEED && s.a.abs() <= d {
        return AxisState {
            q: s.q,
            v: 0.0,
            a: 0.0,
        };
    }
    // Normalise so the axis moves in +: u = sign·v ≥ 0, b = sign·a.
    let sign = if s.v != 0.0 {
        s.v.signum()
    } else {
        -s.a.signum()
    };
    let u = sign * s.v;
    let (lo, hi) = jerk_band(sign * s.a, d, limits.acceleration);
    // The strongest deceleration from which the speed still ends at or above zero; if none
    // exists (already decelerating too hard) reduce the deceleration as fast as allowed.
    let x = smallest_with(lo, hi, |x| u + ramp_gain(x, d, dt) >= 0.0).unwrap_or(hi);
    let a = sign * x;
    let mut next = AxisState {
        q: s.q + s.v * dt + 0.5 * a * dt * dt,
        v: s.v + a * dt,
        a,
    };
    if next.v.abs() <= REST_SPEED {
        next.v = 0.0;
    }
    next
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: AxisDynamics = AxisDynamics {
        velocity: 1.8326,
        acceleration: 3.0,
        jerk: 30.0,
    };
    const DT: f64 = 0.012;

    #[test]
    fn exact_step_matches_fine_integration() {
        // Compare one 12 ms exact step against 12,000 tiny explicit steps.
        let s0 = AxisState {
            q: 0.1,
            v: -0.2,
            a: 0.0,
        };
        let (r0, u, omega) = (0.15, 0.3, 50.0);
        let exact = track(
            s0,
            r0,
            u,
            omega,
            DT,
            &AxisDynamics {
                velocity: 1e9,
                acceleration: 1e9,
                jerk: 1e12,
            },
            false,
        );
        assert!(!exact.saturated);
        let (mut q, mut v) = (s0.q, s0.v);
        let h = DT / 12_000.0;
        let mut a = 0.0;
        for i in 0..12_000 {
            let r = r0 + u * (i as f64 + 0.5) * h;
            a = omega * omega * (r - q) - 2.0 * omega * v;
            v += a * h;
            q += v * h;
        }
        assert!((exact.state.q - q).abs() < 1e-6, "{} vs {q}", exact.state.q);
        assert!((exact.state.v - v).abs() < 1e-4, "{} vs {v}", exact.state.v);
        assert!((exact.state.a - a).abs() < 1e-2, "{} vs {a}", exact.state.a);
    }

    /// Steps toward a far reference, at rest or moving, from rest and from speed: the axis
    /// reaches it within the limits and settles on it, without the growing swing of a net
    /// that chases ω·error (which a 0.7 rad step once overshot to 1.3 rad).
    #[test]
    fn far_references_are_reached_without_a_swing() {
        // (start position, start velocity, reference at t = 0, reference velocity)
        for (q0, v0, r_start, u) in [
            (0.0, 0.0, 0.7, 0.0),
            (0.0, 0.0, -1.3, 0.0),
            (0.0, 1.5, -0.2, 0.0),
            (0.3, -1.8, 0.35, 0.0),
            (0.0, 0.0, 0.01, 0.0),
            (0.0, 0.0, 0.3, 1.0),
            (0.0, 1.0, -0.4, -0.5),
            (0.5, 0.0, 0.0, 0.8),
        ] {
            let mut s = AxisState {
                q: q0,
                v: v0,
                a: 0.0,
            };
            let mut r = r_start;
            let mut overshoot: f64 = 0.0;
            let side = (r_start - q0).signum();
            let mut saturated = false;
            for k in 0..1000 {
                let step = track(s, r, u, 50.0, DT, &LIM, saturated);
                saturated = step.saturated;
                let next = step.state;
                assert!(next.v.abs() <= LIM.velocity * (1.0 + 1e-6), "{k}: {next:?}");
                assert!(
                    next.a.abs() <= LIM.acceleration * (1.0 + 1e-9),
                    "{k}: {next:?}"
                );
                r += u * DT;
                s = next;
                if (r_start - q0).abs() > 0.05 {
                    overshoot = overshoot.max((s.q - (r - 2.0 * u / 50.0)) * side);
                }
            }
            let case = format!("from {q0} at {v0} to {r_start} moving at {u}");
            // Behind a moving reference the servo settles at its ramp lag 2u/ω.
            let r = r - 2.0 * u / 50.0;
            assert!(
                (s.q - r).abs() < 1e-6 && (s.v - u).abs() < 1e-6,
                "{case}: ends at {s:?}, reference {r}"
            );
            assert!(overshoot < 0.01, "{case}: overshoot {overshoot}");
        }
    }

    #[test]
    fn saturated_steps_respect_all_limits() {
        let mut s = AxisState::default();
        for _ in 0..200 {
            let next = track(s, 1.0, 0.0, 50.0, DT, &LIM, true).state;
            assert!(next.v.abs() <= LIM.velocity * (1.0 + 1e-6));
            assert!(next.a.abs() <= LIM.acceleration * (1.0 + 1e-9));
            assert!(
                (next.a - s.a).abs() <= LIM.jerk * DT * (1.0 + 1e-9) + 1e-12,
                "{s:?} -> {next:?}"
            );
            s = next;
        }
    }

    #[test]
    fn brake_stops_without_reversing_within_limits() {
        for (v0, a0) in [
            (1.8, 0.0),
            (-1.8, 2.0),
            (0.5, 3.0),
            (0.2, -3.0),
            (0.01, -3.0),
            (1e-4, 0.0),
            (0.0, 2.5),
        ] {
            let mut s = AxisState {
                q: 0.0,
                v: v0,
                a: a0,
            };
            let mut steps = 0;
            while !at_rest(&s) {
                let next = brake(s, &LIM, DT);
                assert!(
                    next.a.abs() <= LIM.acceleration + 1e-12,
                    "{v0},{a0}: {next:?}"
                );
                assert!(
                    (next.a - s.a).abs() <= LIM.jerk * DT + 1e-9,
                    "{v0},{a0}: {s:?} -> {next:?}"
                );
                // Speed can only grow while a positive acceleration is ramped down.
                let bound = v0.abs() + a0 * a0 / (2.0 * LIM.jerk) + 1e-9;
                assert!(
                    next.v.abs() <= bound,
                    "{v0},{a0}: speed {} above {bound}",
                    next.v
                );
                // Reversal is unavoidable only when already decelerating too hard to stop
                // in time (|v| < a²/2J with a opposing v).
                let feasible = v0 * a0 >= 0.0 || v0.abs() >= a0 * a0 / (2.0 * LIM.jerk);
                if v0 != 0.0 && feasible {
                    assert!(next.v * v0 >= -1e-9, "{v0},{a0}: reversed to {}", next.v);
                }
                s = next;
                steps += 1;
                assert!(steps < 500, "{v0},{a0}: does not stop");
            }
        }
    }

    #[test]
    fn brake_from_full_speed_is_near_time_optimal() {
        let mut s = AxisState {
            q: 0.0,
            v: LIM.velocity,
            a: 0.0,
        };
        let mut t = 0.0;
        while !at_rest(&s) {
            s = brake(s, &LIM, DT);
            t += DT;
        }
        // Continuous optimum: v/A + A/J = 0.611 + 0.1 s.
        let optimum = LIM.velocity / LIM.acceleration + LIM.acceleration / LIM.jerk;
        assert!(
            t >= optimum - DT && t <= optimum + 4.0 * DT,
            "braking took {t} s, optimum {optimum} s"
        );
        // Distance close to v²/(2A) + v·A/(2J).
        let d = LIM.velocity.powi(2) / (2.0 * LIM.acceleration)
            + LIM.velocity * LIM.acceleration / (2.0 * LIM.jerk);
        assert!((s.q - d).abs() < 0.05 * d, "{} vs {d}", s.q);
    }
}
