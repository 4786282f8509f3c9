//! The generic planner core against synthetic joint-space obstacles: paths found around
//! obstacles, every edge valid, limits respected, seeded determinism, failures reported.

use std::cell::Cell;
use std::time::{Duration, Instant};

use kiste_planner::{
    Bounds, RrtError, RrtParams, StateValidity, path_free, path_length, rrt_connect, shortcut,
};
use kiste_robot_model::RobotModel;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

type Joints = [f64; 6];

/// Axis-aligned forbidden boxes in joint space (all six joints), plus a counter of checks.
struct BoxObstacles {
    boxes: Vec<(Joints, Joints)>,
    checks: Cell<usize>,
}

impl BoxObstacles {
    fn new(boxes: Vec<(Joints, Joints)>) -> Self {
        BoxObstacles {
            boxes,
            checks: Cell::new(0),
        }
    }
}

impl StateValidity for BoxObstacles {
    fn is_free(&self, q: &Joints) -> bool {
        self.checks.set(self.checks.get() + 1);
        !self
            .boxes
            .iter()
            .any(|(lo, hi)| (0..6).all(|i| q[i] >= lo[i] && q[i] <= hi[i]))
    }
}

/// A wall across joint 1 at 0 with one gap, high in joint 2: the direct motion is blocked and
/// the only way through is the gap.
fn wall_with_gap() -> BoxObstacles {
    let big = 10.0;
    BoxObstacles::new(vec![
        // joint 1 in [-0.2, 0.2], joint 2 below 0.5: blocked
        (
            [-0.2, -big, -big, -big, -big, -big],
            [0.2, 0.5, big, big, big, big],
        ),
        // joint 1 in [-0.2, 0.2], joint 2 above 0.9: blocked (gap is 0.5..0.9)
        (
            [-0.2, 0.9, -big, -big, -big, -big],
            [0.2, big, big, big, big, big],
        ),
    ])
}

fn far() -> Instant {
    Instant::now() + Duration::from_secs(30)
}

const START: Joints = [-1.0, -0.5, 0.0, 0.0, 0.0, 0.0];
const GOAL: Joints = [1.0, -0.5, 0.0, 0.0, 0.0, 0.0];

#[test]
fn finds_a_path_through_the_gap_and_every_edge_is_free() {
    let space = wall_with_gap();
    let bounds = Bounds::new([-2.0; 6], [2.0; 6]).unwrap();
    let params = RrtParams::default();
    // The straight motion is blocked: the planner has to search.
    assert!(!space.motion_free(&START, &GOAL, params.check_step));
    for seed in 0..10 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = rrt_connect(&space, &bounds, &START, &GOAL, &params, &mut rng, far())
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(p.waypoints.first(), Some(&START));
        assert_eq!(p.waypoints.last(), Some(&GOAL));
        assert!(p.iterations > 0);
        assert!(path_free(&space, &p.waypoints, params.check_step));
        // It must pass the wall through the gap: some point with |q1| < 0.2 has q2 in (0.5, 0.9).
        let dense = kiste_planner::densify(&p.waypoints, 0.005);
        assert!(
            dense
                .iter()
                .filter(|q| q[0].abs() < 0.19)
                .all(|q| q[1] > 0.5 && q[1] < 0.9)
        );
        assert!(p.waypoints.iter().all(|q| bounds.contains(q)));
        for w in p.waypoints.windows(2) {
            assert!(kiste_planner::distance(&w[0], &w[1]) <= params.extend_step + 1e-9);
        }
    }
}

#[test]
fn respects_the_robot_model_limits() {
    let model = RobotModel::kr150_r3100_2().unwrap();
    let bounds = Bounds::from_limits(model.limits());
    // An obstacle slab over all of joint 1 except a passage at the far end of joint 2's
    // range: the path has to go to the limit region but never beyond it.
    let (lo, hi) = (bounds.lower, bounds.upper);
    let mut blo = lo;
    let mut bhi = hi;
    blo[0] = -0.3;
    bhi[0] = 0.3;
    blo[1] = lo[1] + 0.4;
    let space = BoxObstacles::new(vec![(blo, bhi)]);
    let start = [-1.0, -1.2, 0.5, 0.0, 0.5, 0.0];
    let goal = [1.0, -1.2, 0.5, 0.0, 0.5, 0.0];
    let params = RrtParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p = rrt_connect(&space, &bounds, &start, &goal, &params, &mut rng, far()).unwrap();
    let dense = kiste_planner::densify(&p.waypoints, 0.01);
    assert!(dense.iter().all(|q| model.within_limits(q)));
    assert!(
        dense.iter().any(|q| q[1] < lo[1] + 0.4),
        "went through the passage"
    );
}

#[test]
fn the_same_seed_gives_the_same_path_and_another_seed_another() {
    let space = wall_with_gap();
    let bounds = Bounds::new([-2.0; 6], [2.0; 6]).unwrap();
    let params = RrtParams::default();
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut p = rrt_connect(&space, &bounds, &START, &GOAL, &params, &mut rng, far())
            .unwrap()
            .waypoints;
        shortcut(&space, &mut p, 200, params.check_step, &mut rng, far());
        p
    };
    assert_eq!(run(42), run(42));
    assert_ne!(run(42), run(43));
}

#[test]
fn failures_are_reported_not_panicked() {
    let space = wall_with_gap();
    let bounds = Bounds::new([-2.0; 6], [2.0; 6]).unwrap();
    let params = RrtParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let inside = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        rrt_connect(&space, &bounds, &inside, &GOAL, &params, &mut rng, far()),
        Err(RrtError::StartInCollision)
    );
    assert_eq!(
        rrt_connect(&space, &bounds, &START, &inside, &params, &mut rng, far()),
        Err(RrtError::GoalInCollision)
    );
    let mut nan = START;
    nan[4] = f64::NAN;
    assert_eq!(
        rrt_connect(&space, &bounds, &nan, &GOAL, &params, &mut rng, far()),
        Err(RrtError::StartOutOfBounds(4))
    );
    let mut out = GOAL;
    out[2] = 2.5;
    assert_eq!(
        rrt_connect(&space, &bounds, &START, &out, &params, &mut rng, far()),
        Err(RrtError::GoalOutOfBounds(2))
    );
    let bad = RrtParams {
        check_step: 0.0,
        ..params
    };
    assert_eq!(
        rrt_connect(&space, &bounds, &START, &GOAL, &bad, &mut rng, far()),
        Err(RrtError::BadParams("check_step"))
    );
    // A deadline in the past: no search at all.
    let past = Instant::now();
    assert!(matches!(
        rrt_connect(&space, &bounds, &START, &GOAL, &params, &mut rng, past),
        Err(RrtError::Timeout { iterations: 0 })
    ));
    // A closed wall: no path exists, the iteration cap ends the search.
    let big = 10.0;
    let closed = BoxObstacles::new(vec![(
        [-0.2, -big, -big, -big, -big, -big],
        [0.2, big, big, big, big, big],
    )]);
    let capped = RrtParams {
        max_iterations: 300,
        ..params
    };
    assert_eq!(
        rrt_connect(&closed, &bounds, &START, &GOAL, &capped, &mut rng, far()),
        Err(RrtError::IterationLimit { iterations: 300 })
    );
}

#[test]
fn a_free_direct_motion_needs_no_search() {
    let space = BoxObstacles::new(vec![]);
    let bounds = Bounds::new([-2.0; 6], [2.0; 6]).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let p = rrt_connect(
        &space,
        &bounds,
        &START,
        &GOAL,
        &RrtParams::default(),
        &mut rng,
        far(),
    )
    .unwrap();
    assert_eq!(p.waypoints, vec![START, GOAL]);
    assert_eq!(p.iterations, 0);
}

#[test]
fn shortcutting_never_lengthens_and_keeps_the_path_valid() {
    let space = wall_with_gap();
    let bounds = Bounds::new([-2.0; 6], [2.0; 6]).unwrap();
    let params = RrtParams::default();
    let mut shortened = 0;
    for seed in 0..20 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let raw = rrt_connect(&space, &bounds, &START, &GOAL, &params, &mut rng, far())
            .unwrap()
            .waypoints;
        let mut p = raw.clone();
        let stats = shortcut(&space, &mut p, 300, params.check_step, &mut rng, far());
        let (before, after) = (path_length(&raw), path_length(&p));
        assert!(after <= before + 1e-9, "seed {seed}: {before} -> {after}");
        assert_eq!(p.first(), raw.first());
        assert_eq!(p.last(), raw.last());
        assert!(path_free(&space, &p, params.check_step), "seed {seed}");
        assert!(stats.accepted <= stats.tried);
        if after < 0.9 * before {
            shortened += 1;
        }
        // Through the gap (q2 ≥ 0.5 while |q1| ≤ 0.2) the shortest way is START → (−0.2, 0.5)
        // → (0.2, 0.5) → GOAL in (q1, q2): a shortcut through the wall would beat it.
        let through_gap = 2.0 * (0.8f64.powi(2) + 1.0f64.powi(2)).sqrt() + 0.4;
        assert!(
            after >= through_gap - 1e-6,
            "seed {seed}: {after} < {through_gap}"
        );
    }
    assert!(
        shortened >= 15,
        "shortcutting shortened only {shortened} of 20 paths by 10 %"
    );
}
