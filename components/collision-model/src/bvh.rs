//! Axis-aligned bounding boxes in f64 and a small bounding-volume hierarchy over them: the
//! broad phase of every check (a shape is tested exactly only against obstacles whose box
//! its box overlaps), traversed without allocation.

use nalgebra::{Isometry3, Point3, Vector3};

/// An axis-aligned box, `min <= max` on every axis for a non-empty one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Point3<f64>,
    /// Upper corner.
    pub max: Point3<f64>,
}

impl Aabb {
    /// The empty box (the identity of [`Aabb::merge`]).
    pub const EMPTY: Aabb = Aabb {
        min: Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        max: Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
    };

    /// A box from its corners.
    pub fn new(min: Point3<f64>, max: Point3<f64>) -> Self {
        Aabb { min, max }
    }

    /// The box of an oriented box with half extents `half` placed at `pose`.
    pub fn of_cuboid(pose: &Isometry3<f64>, half: &Vector3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let m = r.matrix();
        let e = Vector3::from_fn(|i, _| {
            m[(i, 0)].abs() * half.x + m[(i, 1)].abs() * half.y + m[(i, 2)].abs() * half.z
        });
        Self::around(&Point3::from(pose.translation.vector), &e)
    }

    /// The box of a cylinder (axis = local z, `half_height` half its length) at `pose`; with
    /// `rounded` the ends are hemispheres (a capsule) and reach `radius` farther.
    pub fn of_cylinder(
        pose: &Isometry3<f64>,
        radius: f64,
        half_height: f64,
        rounded: bool,
    ) -> Self {
        let axis = pose.rotation * Vector3::z();
        let e = if rounded {
            axis.abs() * half_height + Vector3::repeat(radius)
        } else {
            Vector3::from_fn(|i, _| {
                axis[i].abs() * half_height + radius * (1.0 - axis[i] * axis[i]).max(0.0).sqrt()
            })
        };
        Self::around(&Point3::from(pose.translation.vector), &e)
    }

    /// A box of half extents `e` around `c`.
    pub fn around(c: &Point3<f64>, e: &Vector3<f64>) -> Self {
        Aabb {
            min: c - e,
            max: c + e,
        }
    }

    /// Whether the two boxes overlap or touch.
    #[inline]
    pub fn intersects(&self, other: &Aabb) -> bool {
        self.min.x <= other.max.x
            && other.min.x <= self.max.x
            && self.min.y <= other.max.y
            && other.min.y <= self.max.y
            && self.min.z <= other.max.z
            && other.min.z <= self.max.z
    }

    /// The smallest box containing both.
    pub fn merge(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    /// The box grown by `d` on every side.
    pub fn grown(&self, d: f64) -> Aabb {
        let v = Vector3::repeat(d);
        Aabb {
            min: self.min - v,
            max: self.max + v,
        }
    }

    /// Centre point.
    pub fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }

    /// Half edge lengths.
    pub fn half_extents(&self) -> Vector3<f64> {
        (self.max - self.min) / 2.0
    }

    /// Whether `p` lies inside or on the box.
    pub fn contains_point(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// The box of this box (given in frame A) expressed in frame B, where `b_from_a` maps A
    /// to B.
    pub fn transformed(&self, b_from_a: &Isometry3<f64>) -> Aabb {
        Self::of_cuboid(
            &(b_from_a * nalgebra::Translation3::from(self.center().coords)),
            &self.half_extents(),
        )
    }
}

/// Largest tree depth the traversal stack holds; a median-split tree over `n` leaves is
/// `ceil(log2 n) + 1` deep, so this covers any realistic obstacle count (2^40).
const STACK: usize = 48;

#[derive(Debug, Clone, Copy)]
struct Node {
    aabb: Aabb,
    /// Leaf: index into `order` of the first item (the left child of an inner node is the
    /// node right after it).
    first: u32,
    /// Leaf: item count; inner: 0.
    count: u32,
    /// Inner: index of the right child.
    right: u32,
}

/// A bounding-volume hierarchy over item boxes, built by median splits on the longest axis.
/// Rebuilding reuses the allocations, so a world can swap snapshots without allocating once
/// it has seen the largest one.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
    centers: Vec<Point3<f64>>,
    boxes: Vec<Aabb>,
}

/// Items per leaf: small leaves keep the exact tests few.
const LEAF_SIZE: usize = 2;

impl Bvh {
    /// Rebuilds the tree over `boxes` (item `i` has box `boxes[i]`).
    pub fn rebuild(&mut self, boxes: &[Aabb]) {
        self.nodes.clear();
        self.order.clear();
        self.centers.clear();
        self.boxes.clear();
        self.boxes.extend_from_slice(boxes);
        if boxes.is_empty() {
            return;
        }
        self.order.extend(0..boxes.len() as u32);
        self.centers.extend(boxes.iter().map(Aabb::center));
        self.build(boxes, 0, boxes.len(), 0);
    }

    fn build(&mut self, boxes: &[Aabb], lo: usize, hi: usize, depth: usize) -> u32 {
        let aabb = self.order[lo..hi]
            .iter()
            .fold(Aabb::EMPTY, |a, &i| a.merge(&boxes[i as usize]));
        let index = self.nodes.len() as u32;
        self.nodes.push(Node {
            aabb,
            first: lo as u32,
            count: (hi - lo) as u32,
            right: 0,
        });
        if hi - lo <= LEAF_SIZE || depth + 2 >= STACK {
            return index;
        }
        // Split the centres at the median of the longest axis of their spread.
        let spread = self.order[lo..hi].iter().fold(Aabb::EMPTY, |a, &i| {
            let c = self.centers[i as usize];
            a.merge(&Aabb::new(c, c))
        });
        let d = spread.max - spread.min;
        let axis = if d.x >= d.y && d.x >= d.z {
            0
        } else if d.y >= d.z {
            1
        } else {
            2
        };
        let mid = lo + (hi - lo) / 2;
        let centers = &self.centers;
        self.order[lo..hi].select_nth_unstable_by(mid - lo, |&a, &b| {
            centers[a as usize][axis].total_cmp(&centers[b as usize][axis])
        });
        self.build(boxes, lo, mid, depth + 1);
        let right = self.build(boxes, mid, hi, depth + 1);
        let node = &mut self.nodes[index as usize];
        node.count = 0;
        node.right = right;
        index
    }

    /// Whether the tree holds no item.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The box around all items (`None` when empty).
    pub fn bounds(&self) -> Option<Aabb> {
        self.nodes.first().map(|n| n.aabb)
    }

    /// Calls `visit` with every item whose box overlaps `query`, descending only into nodes
    /// whose box overlaps it (3.4.2: a box is split only while the test against it is
    /// positive); stops early and returns `Some` as soon as `visit` does.
    pub fn find<T>(&self, query: &Aabb, mut visit: impl FnMut(usize) -> Option<T>) -> Option<T> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut stack = [0u32; STACK];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let index = stack[top];
            let node = &self.nodes[index as usize];
            if !node.aabb.intersects(query) {
                continue;
            }
            if node.count > 0 {
                let first = node.first as usize;
                for &item in &self.order[first..first + node.count as usize] {
                    if !self.boxes[item as usize].intersects(query) {
                        continue;
                    }
                    if let Some(found) = visit(item as usize) {
                        return Some(found);
                    }
                }
            } else {
                // The left child was pushed right after its parent.
                stack[top] = node.right;
                stack[top + 1] = index + 1;
                top += 2;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box(x: f64, y: f64, z: f64) -> Aabb {
        Aabb::around(&Point3::new(x, y, z), &Vector3::repeat(0.5))
    }

    #[test]
    fn finds_exactly_the_overlapping_items() {
        let boxes: Vec<Aabb> = (0..50)
            .map(|i| unit_box(2.0 * (i % 10) as f64, 2.0 * (i / 10) as f64, 0.0))
            .collect();
        let mut bvh = Bvh::default();
        bvh.rebuild(&boxes);
        for q in [
            unit_box(0.0, 0.0, 0.0),
            unit_box(3.0, 3.0, 0.0),
            Aabb::new(Point3::new(-1.0, -1.0, -1.0), Point3::new(9.0, 0.2, 1.0)),
            unit_box(100.0, 0.0, 0.0),
        ] {
            let mut found = Vec::new();
            bvh.find(&q, |i| {
                found.push(i);
                None::<()>
            });
            found.sort_unstable();
            let expected: Vec<usize> = (0..boxes.len())
                .filter(|&i| boxes[i].intersects(&q))
                .collect();
            assert_eq!(found, expected);
        }
    }

    #[test]
    fn rotated_cuboid_box_contains_its_corners() {
        let pose = Isometry3::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(0.3, -0.7, 1.1));
        let half = Vector3::new(0.4, 0.1, 0.25);
        let b = Aabb::of_cuboid(&pose, &half);
        for i in 0..8 {
            let s = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
            let c = pose * Point3::new(s(1) * half.x, s(2) * half.y, s(4) * half.z);
            assert!(b.grown(1e-12).contains_point(&c));
        }
        let cyl = Aabb::of_cylinder(&pose, 0.2, 0.5, false);
        let axis = pose.rotation * Vector3::z();
        let end = pose * Point3::new(0.0, 0.0, 0.5);
        assert!(cyl.grown(1e-12).contains_point(&end));
        assert!(cyl.max.z >= end.z + 0.2 * (1.0 - axis.z * axis.z).sqrt() - 1e-12);
    }
}
