//! RRT-Connect (Kuffner & LaValle 2000) in joint space: two trees, one rooted at the start and
//! one at the goal, grown towards random samples in turn; after every extension the other tree
//! tries to connect greedily to the new node. Sampling is seeded (`rand_chacha`), so a query
//! with the same seed and checker returns the same path; every query has an iteration cap and
//! a deadline, and failure is an error value, never a panic.

use std::time::Instant;

use kiste_robot_model::Joints;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::space::{Bounds, DOF, StateValidity, distance, is_finite, lerp};

/// Parameters of one RRT-Connect query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RrtParams {
    /// Longest tree edge (Euclidean joint distance, rad).
    pub extend_step: f64,
    /// Collision-check resolution along edges (largest single-joint step, rad).
    pub check_step: f64,
    /// Sampling rounds before giving up.
    pub max_iterations: usize,
}

impl Default for RrtParams {
    fn default() -> Self {
        RrtParams {
            extend_step: 0.3,
            check_step: 0.02,
            max_iterations: 20_000,
        }
    }
}

/// Why a query produced no path. Every variant is a normal outcome the caller handles (try
/// the next candidate, report `NoPath`), not a bug.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RrtError {
    /// The start is not finite or outside the bounds (first offending joint).
    StartOutOfBounds(usize),
    /// The goal is not finite or outside the bounds (first offending joint).
    GoalOutOfBounds(usize),
    /// The start configuration is in collision.
    StartInCollision,
    /// The goal configuration is in collision.
    GoalInCollision,
    /// The deadline passed first.
    Timeout {
        /// Rounds completed.
        iterations: usize,
    },
    /// `max_iterations` rounds without a connection.
    IterationLimit {
        /// Rounds completed.
        iterations: usize,
    },
    /// A parameter is unusable (non-positive or non-finite step).
    BadParams(&'static str),
}

impl std::fmt::Display for RrtError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RrtError::StartOutOfBounds(j) => write!(f, "start: joint {} outside the bounds", j + 1),
            RrtError::GoalOutOfBounds(j) => write!(f, "goal: joint {} outside the bounds", j + 1),
            RrtError::StartInCollision => write!(f, "start configuration in collision"),
            RrtError::GoalInCollision => write!(f, "goal configuration in collision"),
            RrtError::Timeout { iterations } => {
                write!(f, "time budget exhausted after {iterations} iterations")
            }
            RrtError::IterationLimit { iterations } => {
                write!(f, "no connection after {iterations} iterations")
            }
            RrtError::BadParams(field) => {
                write!(f, "planner parameter `{field}` must be finite and > 0")
            }
        }
    }
}

impl std::error::Error for RrtError {}

/// A found path and what finding it cost.
#[derive(Debug, Clone, PartialEq)]
pub struct RrtPath {
    /// Waypoints from start to goal, both included; consecutive waypoints are connected by
    /// checked straight joint-space motions.
    pub waypoints: Vec<Joints>,
    /// Sampling rounds used (0 when the direct connection was free).
    pub iterations: usize,
    /// Nodes in both trees together.
    pub nodes: usize,
}

struct Tree {
    nodes: Vec<Joints>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: Joints) -> Self {
        Tree {
            nodes: vec![root],
            parent: vec![usize::MAX],
        }
    }

    fn nearest(&self, q: &Joints) -> usize {
        let mut best = 0;
        let mut best_d = f64::INFINITY;
        for (i, n) in self.nodes.iter().enumerate() {
            let mut d = 0.0;
            for j in 0..DOF {
                let e = n[j] - q[j];
                d += e * e;
                if d >= best_d {
                    break;
                }
            }
            if d < best_d {
                best_d = d;
                best = i;
            }
        }
        best
    }

    fn add(&mut self, q: Joints, parent: usize) -> usize {
        self.nodes.push(q);
        self.parent.push(parent);
        self.nodes.len() - 1
    }

    /// Root → `i`.
    fn branch(&self, mut i: usize) -> Vec<Joints> {
        let mut out = Vec::new();
        while i != usize::MAX {
            out.push(self.nodes[i]);
            i = self.parent[i];
        }
        out.reverse();
        out
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn extend<V: StateValidity + ?Sized>(
    tree: &mut Tree,
    target: &Joints,
    validity: &V,
    params: &RrtParams,
) -> Extend {
    let near = tree.nearest(target);
    let from = tree.nodes[near];
    let d = distance(&from, target);
    let (new, reached) = if d <= params.extend_step {
        (*target, true)
    } else {
        (lerp(&from, target, params.extend_step / d), false)
    };
    if !validity.motion_free(&from, &new, params.check_step) {
        return Extend::Trapped;
    }
    let i = tree.add(new, near);
    if reached {
        Extend::Reached(i)
    } else {
        Extend::Advanced(i)
    }
}

/// Plans a collision-free joint path from `start` to `goal` inside `bounds`.
///
/// The direct motion is tried first; otherwise RRT-Connect runs until the trees meet, the
/// `deadline` passes or `max_iterations` rounds are done. Every edge of the returned path was
/// checked with [`StateValidity::motion_free`] at `check_step`.
pub fn rrt_connect<V: StateValidity + ?Sized>(
    validity: &V,
    bounds: &Bounds,
    start: &Joints,
    goal: &Joints,
    params: &RrtParams,
    rng: &mut ChaCha8Rng,
    deadline: Instant,
) -> Result<RrtPath, RrtError> {
    if !(params.extend_step.is_finite() && params.extend_step > 0.0) {
        return Err(RrtError::BadParams("extend_step"));
    }
    if !(params.check_step.is_finite() && params.check_step > 0.0) {
        return Err(RrtError::BadParams("check_step"));
    }
    if let Some(j) = bounds.first_violation(start) {
        return Err(RrtError::StartOutOfBounds(j));
    }
    if let Some(j) = bounds.first_violation(goal) {
        return Err(RrtError::GoalOutOfBounds(j));
    }
    debug_assert!(is_finite(start) && is_finite(goal));
    if !validity.is_free(start) {
        return Err(RrtError::StartInCollision);
    }
    if !validity.is_free(goal) {
        return Err(RrtError::GoalInCollision);
    }
    if validity.motion_free(start, goal, params.check_step) {
        return Ok(RrtPath {
            waypoints: vec![*start, *goal],
            iterations: 0,
            nodes: 2,
        });
    }

    let mut a = Tree::new(*start);
    let mut b = Tree::new(*goal);
    // `a_is_start` tracks which tree is rooted at the start after the swaps.
    let mut a_is_start = true;
    let mut iterations = 0;
    while iterations < params.max_iterations {
        if Instant::now() >= deadline {
            return Err(RrtError::Timeout { iterations });
        }
        iterations += 1;
        let mut sample = [0.0; DOF];
        for (j, s) in sample.iter_mut().enumerate() {
            *s = if bounds.upper[j] > bounds.lower[j] {
                rng.random_range(bounds.lower[j]..=bounds.upper[j])
            } else {
                bounds.lower[j]
            };
        }
        let new = match extend(&mut a, &sample, validity, params) {
            Extend::Trapped => None,
            Extend::Advanced(i) | Extend::Reached(i) => Some(i),
        };
        if let Some(ia) = new {
            let target = a.nodes[ia];
            // Connect: extend `b` towards the new node until reached or trapped.
            loop {
                match extend(&mut b, &target, validity, params) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(ib) => {
                        let mut pa = a.branch(ia);
                        let mut pb = b.branch(ib);
                        pb.pop(); // the meeting node is in both branches
                        pb.reverse();
                        pa.extend(pb);
                        if !a_is_start {
                            pa.reverse();
                        }
                        return Ok(RrtPath {
                            waypoints: pa,
                            iterations,
                            nodes: a.nodes.len() + b.nodes.len(),
                        });
                    }
                }
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    Err(RrtError::IterationLimit { iterations })
}
