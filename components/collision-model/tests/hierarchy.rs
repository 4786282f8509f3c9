//! The contents box hierarchy: depth limit, coverage, extension to the floor, clipping,
//! NaN handling, the box budget.

mod common;

use kiste_collision_model::{ContentsBuilder, HierarchyParams, build_contents};
use kiste_interfaces::picking::CollisionBox;
use nalgebra::{Isometry3, Point3, Vector3};

fn contains(b: &CollisionBox, p: &Point3<f64>) -> bool {
    (0..3).all(|i| p[i] >= b.min[i] - 1e-12 && p[i] <= b.max[i] + 1e-12)
}

#[test]
fn leaves_cover_every_point_reach_the_floor_and_respect_the_depth() {
    let scene = common::reference_scene();
    let container = *scene.container();
    let points = common::top_down_scan(&scene, 0.01);
    assert!(points.len() > 10_000, "{} points", points.len());
    let floor = container.inner_min().z;
    let inv = container.pose.inverse();
    for max_depth in [0, 1, 3, 5] {
        let params = HierarchyParams {
            max_depth,
            max_boxes: 1 << 20,
            ..HierarchyParams::default()
        };
        let (boxes, stats) = build_contents(&points, &container, &params);
        assert!(stats.depth <= max_depth);
        assert!(!boxes.is_empty());
        assert!(
            boxes.len() <= 4usize.pow(max_depth),
            "{} boxes at depth {max_depth}",
            boxes.len()
        );
        assert_eq!(stats.input as usize, points.len());
        assert_eq!(stats.used + stats.outside + stats.non_finite, stats.input);
        assert!(
            stats.outside > 0,
            "the scan sees the rim and the floor outside"
        );
        for b in &boxes {
            assert!(
                b.min[2] <= floor,
                "every leaf reaches down to the inner floor"
            );
            assert!(
                b.min[2] >= floor - 0.011,
                "and not much further: {}",
                b.min[2]
            );
            assert!((0..3).all(|i| b.min[i] <= b.max[i]));
        }
        // Every point used lies in a leaf (container frame).
        let lo = container.inner_min();
        let hi = container.inner_max();
        let c = params.wall_clearance;
        let mut used = 0;
        for p in &points {
            let q = inv * p;
            let inside = q.x >= lo.x + c && q.x <= hi.x - c && q.y >= lo.y + c && q.y <= hi.y - c;
            if !inside || q.z < lo.z - 0.01 || q.z > hi.z + params.above_rim {
                continue;
            }
            used += 1;
            assert!(
                boxes.iter().any(|b| contains(b, &q)),
                "point {q} not covered at depth {max_depth}"
            );
        }
        assert_eq!(used as u64, stats.used);
    }
    // Finer hierarchies hug the pile: less occupied volume (the union of the leaves,
    // integrated over a 1 cm grid of the interior) above the parcels.
    let volume = |d: u32| -> f64 {
        let p = HierarchyParams {
            max_depth: d,
            max_boxes: 1 << 20,
            ..HierarchyParams::default()
        };
        let boxes = build_contents(&points, &container, &p).0;
        let (lo, hi) = (container.inner_min(), container.inner_max());
        let step = 0.01;
        let mut v = 0.0;
        let mut x = lo.x + step / 2.0;
        while x < hi.x {
            let mut y = lo.y + step / 2.0;
            while y < hi.y {
                let top = boxes
                    .iter()
                    .filter(|b| x >= b.min[0] && x <= b.max[0] && y >= b.min[1] && y <= b.max[1])
                    .map(|b| b.max[2] - floor)
                    .fold(0.0, f64::max);
                v += top * step * step;
                y += step;
            }
            x += step;
        }
        v
    };
    let (v0, v1, v5) = (volume(0), volume(1), volume(5));
    assert!(v5 <= v1 && v1 <= v0, "volumes {v0} {v1} {v5}");
    assert!(
        v5 < 0.9 * v0,
        "depth 5 volume {v5} not well below the root box's {v0}"
    );
}

#[test]
fn empty_cloud_gives_no_boxes_and_nan_points_are_counted() {
    let scene = common::reference_scene();
    let container = *scene.container();
    let (boxes, stats) = build_contents(&[], &container, &HierarchyParams::default());
    assert!(boxes.is_empty());
    assert_eq!(stats.used, 0);

    let c = container.pose * Point3::new(0.0, 0.0, 0.5);
    let mut points = vec![
        Point3::new(f64::NAN, 0.0, 0.0),
        Point3::new(0.0, f64::INFINITY, 1.0),
    ];
    points.extend((0..100).map(|i| c + Vector3::new(0.003 * i as f64, 0.0, 0.0)));
    // Outside the container: beside it, under its floor, far above the rim.
    points.push(container.pose * Point3::new(2.0, 0.0, 0.5));
    points.push(container.pose * Point3::new(0.0, 0.0, -0.3));
    points.push(container.pose * Point3::new(0.0, 0.0, 5.0));
    let (boxes, stats) = build_contents(&points, &container, &HierarchyParams::default());
    assert_eq!(stats.non_finite, 2);
    assert_eq!(stats.outside, 3);
    assert_eq!(stats.used, 100);
    assert!(!boxes.is_empty());
    for b in &boxes {
        assert!(b.max[2] <= 0.5 + 0.01 + 1e-9 && b.max[2] >= 0.5);
    }
}

#[test]
fn box_budget_coarsens_the_hierarchy_and_the_builder_reuses_buffers() {
    let scene = common::reference_scene();
    let container = *scene.container();
    let points = common::top_down_scan(&scene, 0.01);
    let fine = HierarchyParams {
        max_depth: 6,
        max_boxes: 1 << 20,
        ..HierarchyParams::default()
    };
    let (all, _) = build_contents(&points, &container, &fine);
    assert!(all.len() > 64);
    let limited = HierarchyParams {
        max_boxes: 64,
        ..fine
    };
    let mut builder = ContentsBuilder::new();
    let mut out = Vec::new();
    let world_pts = || points.iter().map(|p| [p.x, p.y, p.z]);
    let stats = builder.build(world_pts(), &container, &limited, &mut out);
    assert!(out.len() <= 64 && !out.is_empty());
    assert!(stats.depth < 6);
    // Same input, same output: the builder carries no state between builds.
    let mut again = Vec::new();
    builder.build(world_pts(), &container, &limited, &mut again);
    assert_eq!(out, again);
}

#[test]
fn boxes_follow_a_moved_container() {
    let scene = common::reference_scene();
    let mut container = *scene.container();
    let points = common::top_down_scan(&scene, 0.02);
    let (at_truth, s1) = build_contents(&points, &container, &HierarchyParams::default());
    // Shift the container model 0.3 m along +y: the points at the old -y side fall outside.
    container.pose = Isometry3::translation(0.0, 0.3, 0.0) * container.pose;
    let (shifted, s2) = build_contents(&points, &container, &HierarchyParams::default());
    assert!(s2.used < s1.used);
    assert_ne!(at_truth, shifted);
}

#[test]
fn invalid_params_name_the_field() {
    let bad = HierarchyParams {
        margin: f64::NAN,
        ..HierarchyParams::default()
    };
    let e = bad.validate("hierarchy").unwrap_err().to_string();
    assert!(e.contains("hierarchy.margin"), "{e}");
    let bad = HierarchyParams {
        min_points: 0,
        ..HierarchyParams::default()
    };
    assert!(
        bad.validate("h")
            .unwrap_err()
            .to_string()
            .contains("h.min_points")
    );
    let bad = HierarchyParams {
        max_depth: 40,
        ..HierarchyParams::default()
    };
    assert!(
        bad.validate("h")
            .unwrap_err()
            .to_string()
            .contains("h.max_depth")
    );
    assert!(HierarchyParams::default().validate("h").is_ok());
}

#[test]
fn sparse_samples_leave_no_gaps_and_unseen_quarters_keep_the_parents_height() {
    let scene = common::reference_scene();
    let container = *scene.container();
    let floor = container.inner_min().z;
    // A flat surface 0.5 m above the floor sampled every 5 cm over x, y in [-0.4, 0.4],
    // with a hole (a shadow) over x, y in [0.1, 0.4].
    let mut points = Vec::new();
    for i in 0..=16 {
        for j in 0..=16 {
            let (x, y) = (-0.4 + 0.05 * i as f64, -0.4 + 0.05 * j as f64);
            if x > 0.1 && y > 0.1 {
                continue;
            }
            points.push(container.pose * Point3::new(x, y, floor + 0.5));
        }
    }
    let params = HierarchyParams {
        max_depth: 6,
        min_points: 2,
        margin: 0.005,
        ..HierarchyParams::default()
    };
    let (boxes, stats) = build_contents(&points, &container, &params);
    assert!(stats.depth >= 3);
    // Every point of the surface's footprint, between samples and in the hole, lies under a
    // box at least as high as the surface.
    for i in 0..=80 {
        for j in 0..=80 {
            let (x, y) = (-0.4 + 0.01 * i as f64, -0.4 + 0.01 * j as f64);
            let top = boxes
                .iter()
                .filter(|b| x >= b.min[0] && x <= b.max[0] && y >= b.min[1] && y <= b.max[1])
                .map(|b| b.max[2])
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(top >= floor + 0.5, "({x:.2}, {y:.2}) only covered to {top}");
        }
    }
}
