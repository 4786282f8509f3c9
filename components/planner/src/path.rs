//! Joint path post-processing: length, random shortcutting, removal of redundant waypoints,
//! densification. A raw RRT path zig-zags; shortcutting replaces sub-paths by straight checked
//! motions, which by the triangle inequality can only make the path shorter.

use std::time::Instant;

use kiste_robot_model::Joints;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::space::{StateValidity, distance, intervals, lerp};

/// Joint-space length of a path (sum of Euclidean segment lengths, rad).
pub fn path_length(path: &[Joints]) -> f64 {
    path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
}

/// The configuration at arc length `s` along `path` (clamped to the ends) and the index of
/// the segment it lies on.
fn point_at(path: &[Joints], cumulative: &[f64], s: f64) -> (usize, Joints) {
    let last = path.len() - 1;
    if s <= 0.0 {
        return (0, path[0]);
    }
    for i in 0..last {
        if s <= cumulative[i + 1] {
            let seg = cumulative[i + 1] - cumulative[i];
            let t = if seg > 0.0 {
                (s - cumulative[i]) / seg
            } else {
                0.0
            };
            return (i, lerp(&path[i], &path[i + 1], t));
        }
    }
    (last.saturating_sub(1), path[last])
}

fn cumulative_lengths(path: &[Joints], out: &mut Vec<f64>) {
    out.clear();
    out.push(0.0);
    let mut s = 0.0;
    for w in path.windows(2) {
        s += distance(&w[0], &w[1]);
        out.push(s);
    }
}

/// Statistics of one shortcutting run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShortcutStats {
    /// Shortcuts tried.
    pub tried: usize,
    /// Shortcuts accepted.
    pub accepted: usize,
    /// Waypoints removed by the final redundancy pass.
    pub removed: usize,
}

/// Random shortcutting: `attempts` times pick two points at random arc lengths (anywhere on
/// the path, not only at waypoints), and if the straight motion between them is free, replace
/// the sub-path between them. Stops early at `deadline`. Then
/// [`remove_redundant`] drops waypoints whose neighbours see each other. The path keeps its
/// end points, every new edge is checked at `check_step`, and it never gets longer.
pub fn shortcut<V: StateValidity + ?Sized>(
    validity: &V,
    path: &mut Vec<Joints>,
    attempts: usize,
    check_step: f64,
    rng: &mut ChaCha8Rng,
    deadline: Instant,
) -> ShortcutStats {
    let mut stats = ShortcutStats::default();
    let mut cum = Vec::with_capacity(path.len() + 2);
    for _ in 0..attempts {
        if path.len() < 3 || Instant::now() >= deadline {
            break;
        }
        cumulative_lengths(path, &mut cum);
        let total = *cum.last().unwrap_or(&0.0);
        if total <= 0.0 {
            break;
        }
        let mut s1 = rng.random_range(0.0..total);
        let mut s2 = rng.random_range(0.0..total);
        if s1 > s2 {
            std::mem::swap(&mut s1, &mut s2);
        }
        let (i, a) = point_at(path, &cum, s1);
        let (j, b) = point_at(path, &cum, s2);
        if j <= i {
            // Both points on one segment: nothing to gain.
            continue;
        }
        stats.tried += 1;
        // Only worth it if the detour is measurably longer than the straight line.
        let detour = s2 - s1;
        if detour - distance(&a, &b) <= 1e-9 {
            continue;
        }
        // The pieces kept from the cut segments are re-checked too: a discretely checked
        // edge is not the same sample set as its sub-edges, and the result must pass
        // [`path_free`] at the same resolution.
        if !(validity.is_free(&a)
            && validity.motion_free(&a, &b, check_step)
            && validity.motion_free(&path[i], &a, check_step)
            && validity.motion_free(&b, &path[j + 1], check_step))
        {
            continue;
        }
        // path[..=i], a, b, path[j+1..]
        let mut next = Vec::with_capacity(path.len() + 2);
        next.extend_from_slice(&path[..=i]);
        if distance(&a, &path[i]) > 1e-12 {
            next.push(a);
        }
        if distance(&b, &path[j + 1]) > 1e-12 {
            next.push(b);
        }
        next.extend_from_slice(&path[j + 1..]);
        *path = next;
        stats.accepted += 1;
    }
    stats.removed = remove_redundant(validity, path, check_step);
    stats
}

/// Greedy pass from the start: from each kept waypoint jump to the farthest later waypoint
/// reachable by a free straight motion. Returns the number of waypoints removed. End points
/// stay; the result is never longer (each jump replaces a sub-path by a straight line).
pub fn remove_redundant<V: StateValidity + ?Sized>(
    validity: &V,
    path: &mut Vec<Joints>,
    check_step: f64,
) -> usize {
    if path.len() < 3 {
        return 0;
    }
    let before = path.len();
    let mut out = Vec::with_capacity(path.len());
    let mut i = 0;
    out.push(path[0]);
    while i < path.len() - 1 {
        let mut next = i + 1;
        // Farthest first: long jumps are what we are after.
        for j in (i + 2..path.len()).rev() {
            if validity.motion_free(&path[i], &path[j], check_step) {
                next = j;
                break;
            }
        }
        out.push(path[next]);
        i = next;
    }
    *path = out;
    before - path.len()
}

/// Inserts interpolated waypoints so that no joint moves more than `max_step` between
/// consecutive waypoints (for consumers that want a dense path). End points and the original
/// waypoints are kept.
pub fn densify(path: &[Joints], max_step: f64) -> Vec<Joints> {
    let mut out = Vec::with_capacity(path.len());
    if let Some(first) = path.first() {
        out.push(*first);
    }
    for w in path.windows(2) {
        let n = intervals(&w[0], &w[1], max_step);
        for k in 1..=n {
            out.push(lerp(&w[0], &w[1], k as f64 / n as f64));
        }
    }
    out
}

/// Removes waypoints that lie on the straight line between their neighbours (within `tol` rad
/// of it) and exact duplicates, without any collision check: the motion is unchanged up to
/// `tol`.
pub fn simplify_collinear(path: &[Joints], tol: f64) -> Vec<Joints> {
    let mut out: Vec<Joints> = Vec::with_capacity(path.len());
    for q in path {
        if let Some(last) = out.last()
            && distance(last, q) <= 1e-12
        {
            continue;
        }
        out.push(*q);
        while out.len() >= 3 {
            let n = out.len();
            let (a, m, b) = (out[n - 3], out[n - 2], out[n - 1]);
            if distance_to_segment(&m, &a, &b) <= tol {
                out.remove(n - 2);
            } else {
                break;
            }
        }
    }
    out
}

fn distance_to_segment(p: &Joints, a: &Joints, b: &Joints) -> f64 {
    let mut ab2 = 0.0;
    let mut ap_ab = 0.0;
    for i in 0..a.len() {
        let ab = b[i] - a[i];
        ab2 += ab * ab;
        ap_ab += (p[i] - a[i]) * ab;
    }
    let t = if ab2 > 0.0 {
        (ap_ab / ab2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    distance(p, &lerp(a, b, t))
}

/// `true` if every edge of `path` passes [`StateValidity::motion_free`] and its first point is
/// free: the check a consumer (or a test) runs on a finished path.
pub fn path_free<V: StateValidity + ?Sized>(
    validity: &V,
    path: &[Joints],
    check_step: f64,
) -> bool {
    match path.first() {
        None => false,
        Some(first) => {
            validity.is_free(first)
                && path
                    .windows(2)
                    .all(|w| validity.motion_free(&w[0], &w[1], check_step))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::DOF;

    struct Free;
    impl StateValidity for Free {
        fn is_free(&self, _: &Joints) -> bool {
            true
        }
    }

    fn q(x: f64, y: f64) -> Joints {
        let mut q = [0.0; DOF];
        q[0] = x;
        q[1] = y;
        q
    }

    #[test]
    fn length_densify_and_collinear_simplification() {
        let p = vec![q(0.0, 0.0), q(3.0, 0.0), q(3.0, 4.0)];
        assert!((path_length(&p) - 7.0).abs() < 1e-12);
        let d = densify(&p, 0.5);
        assert_eq!(d.len(), 1 + 6 + 8);
        assert!((path_length(&d) - 7.0).abs() < 1e-9);
        assert!(
            d.windows(2)
                .all(|w| crate::space::max_abs_diff(&w[0], &w[1]) <= 0.5 + 1e-12)
        );
        let s = simplify_collinear(&d, 1e-9);
        assert_eq!(s, p);
    }

    #[test]
    fn redundant_waypoints_go_in_free_space() {
        let mut p = vec![
            q(0.0, 0.0),
            q(1.0, 1.0),
            q(2.0, 0.0),
            q(3.0, 1.0),
            q(4.0, 0.0),
        ];
        let removed = remove_redundant(&Free, &mut p, 0.01);
        assert_eq!(removed, 3);
        assert_eq!(p, vec![q(0.0, 0.0), q(4.0, 0.0)]);
    }
}
