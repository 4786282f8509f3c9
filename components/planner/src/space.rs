//! The configuration space the planner searches: joint bounds, the state-validity question
//! and the straight-line motion check every planner edge goes through.

use kiste_robot_model::{Joints, Limits};

/// Number of joints (re-exported from the robot model so callers need one import).
pub use kiste_robot_model::DOF;

/// Answers "is this configuration collision-free?". The planner knows nothing about geometry:
/// the collision model (or a synthetic checker in tests) implements this trait, so the same
/// RRT-Connect and shortcutting code runs against a snapshot, the true scene or a toy space.
pub trait StateValidity {
    /// `true` if the robot at `q` touches nothing. Called only with finite `q` inside the
    /// planner's bounds.
    fn is_free(&self, q: &Joints) -> bool;

    /// `true` if the straight joint-space motion `a → b` is free, checked at configurations at
    /// most `max_step` apart in every joint (`b` included, `a` assumed checked). The default
    /// samples in bisection order, so a blocked edge is usually found after few checks.
    /// Implementations with a cheaper swept test may override it.
    fn motion_free(&self, a: &Joints, b: &Joints, max_step: f64) -> bool {
        motion_free_by_sampling(self, a, b, max_step)
    }
}

impl<T: StateValidity + ?Sized> StateValidity for &T {
    fn is_free(&self, q: &Joints) -> bool {
        (**self).is_free(q)
    }
    fn motion_free(&self, a: &Joints, b: &Joints, max_step: f64) -> bool {
        (**self).motion_free(a, b, max_step)
    }
}

/// Number of equal intervals the motion `a → b` is split into so that no joint moves more than
/// `max_step` per interval (at least 1). A non-positive or non-finite `max_step` counts as
/// 1e-3 rad, a guard against endless loops on bad configuration.
pub fn intervals(a: &Joints, b: &Joints, max_step: f64) -> usize {
    let step = if max_step.is_finite() && max_step > 0.0 {
        max_step
    } else {
        1e-3
    };
    let d = max_abs_diff(a, b);
    if !d.is_finite() {
        return 1;
    }
    ((d / step).ceil() as usize).max(1)
}

/// The sampled motion check behind [`StateValidity::motion_free`]: `b` first, then the interior
/// points in bisection order (midpoint, quarters, ...). `a` is not checked.
pub fn motion_free_by_sampling<V: StateValidity + ?Sized>(
    validity: &V,
    a: &Joints,
    b: &Joints,
    max_step: f64,
) -> bool {
    if !validity.is_free(b) {
        return false;
    }
    let n = intervals(a, b, max_step);
    if n <= 1 {
        return true;
    }
    // Interior indices 1..n in bisection order, without allocating: visit strides n/2, n/4 ...
    // by iterating levels of a binary subdivision over [0, n].
    let mut stride = n.next_power_of_two();
    while stride > 1 {
        let half = stride / 2;
        let mut i = half;
        while i < n {
            // Each index appears at the first level where it is an odd multiple of `half`.
            if (i / half) % 2 == 1 && !validity.is_free(&lerp(a, b, i as f64 / n as f64)) {
                return false;
            }
            i += stride;
        }
        stride = half;
    }
    true
}

/// Componentwise linear interpolation `a + t (b − a)`.
pub fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    let mut q = *a;
    for i in 0..DOF {
        q[i] = a[i] + t * (b[i] - a[i]);
    }
    q
}

/// Euclidean joint-space distance (rad): the planner's metric and the path length unit.
pub fn distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Largest single-joint difference (rad), the measure collision-check steps are given in.
pub fn max_abs_diff(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// `true` if every joint value is finite.
pub fn is_finite(q: &Joints) -> bool {
    q.iter().all(|v| v.is_finite())
}

/// Joint bounds the planner samples in: the robot's limits, optionally narrowed (a planner
/// should not lead axis 4 or 6 through several turns just because the limits allow it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower bound per joint (rad).
    pub lower: Joints,
    /// Upper bound per joint (rad).
    pub upper: Joints,
}

impl Bounds {
    /// Bounds `lower..=upper`; `None` if a value is not finite or a lower bound exceeds its
    /// upper bound.
    pub fn new(lower: Joints, upper: Joints) -> Option<Self> {
        let ok =
            (0..DOF).all(|i| lower[i].is_finite() && upper[i].is_finite() && lower[i] <= upper[i]);
        ok.then_some(Bounds { lower, upper })
    }

    /// The robot model's joint limits.
    pub fn from_limits(limits: &Limits) -> Self {
        Bounds {
            lower: limits.lower(),
            upper: limits.upper(),
        }
    }

    /// The intersection with `[centre − half_width, centre + half_width]` per joint where
    /// `half_width` is finite (infinite entries keep the bounds). If the window misses the
    /// bounds on a joint, that joint keeps the full bounds.
    pub fn narrowed(&self, centre: &Joints, half_width: &Joints) -> Self {
        let mut b = *self;
        for i in 0..DOF {
            if !(half_width[i].is_finite() && centre[i].is_finite()) {
                continue;
            }
            let lo = self.lower[i].max(centre[i] - half_width[i]);
            let hi = self.upper[i].min(centre[i] + half_width[i]);
            if lo <= hi {
                b.lower[i] = lo;
                b.upper[i] = hi;
            }
        }
        b
    }

    /// `true` if `q` is finite and inside the bounds.
    pub fn contains(&self, q: &Joints) -> bool {
        (0..DOF).all(|i| q[i].is_finite() && q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }

    /// Index of the first joint outside the bounds (or not finite).
    pub fn first_violation(&self, q: &Joints) -> Option<usize> {
        (0..DOF).find(|&i| !(q[i].is_finite() && q[i] >= self.lower[i] && q[i] <= self.upper[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;

    struct Recorder(RefCell<Vec<Joints>>);
    impl StateValidity for Recorder {
        fn is_free(&self, q: &Joints) -> bool {
            self.0.borrow_mut().push(*q);
            true
        }
    }

    #[test]
    fn sampled_motion_check_visits_every_interval_point_once() {
        for n in [1usize, 2, 3, 5, 8, 13, 64, 100] {
            let r = Recorder(RefCell::new(Vec::new()));
            let a = [0.0; DOF];
            let mut b = [0.0; DOF];
            b[2] = n as f64 * 0.01;
            assert!(r.motion_free(&a, &b, 0.01 + 1e-12));
            let mut seen: Vec<i64> =
                r.0.borrow()
                    .iter()
                    .map(|q| (q[2] / 0.01).round() as i64)
                    .collect();
            assert_eq!(seen[0], n as i64, "the end point is checked first");
            seen.sort_unstable();
            let expect: Vec<i64> = (1..=n as i64).collect();
            assert_eq!(seen, expect, "n = {n}");
        }
    }

    #[test]
    fn bounds_reject_bad_values_and_narrow_inside_limits() {
        assert!(Bounds::new([0.0; DOF], [-1.0; DOF]).is_none());
        assert!(Bounds::new([f64::NAN; DOF], [1.0; DOF]).is_none());
        let b = Bounds::new([-3.0; DOF], [3.0; DOF]).unwrap();
        let mut hw = [f64::INFINITY; DOF];
        hw[3] = 1.0;
        let n = b.narrowed(&[2.5; DOF], &hw);
        assert_eq!(n.lower[3], 1.5);
        assert_eq!(n.upper[3], 3.0);
        assert_eq!(n.lower[0], -3.0);
        assert_eq!(b.first_violation(&[0.0, 0.0, 4.0, 0.0, 0.0, 0.0]), Some(2));
        assert!(!b.contains(&[f64::NAN; DOF]));
    }
}
