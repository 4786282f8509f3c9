//! The container's scanned contents as a hierarchy of boxes (reference 3.4.2, Fig. 3.5).
//!
//! The points inside the container are bounded by one box; a box holding at least
//! `min_points` points is split into four equal quarters of its footprint (the sensor looks
//! down into a top-open container, so the hierarchy is a quadtree over the floor), down to
//! `max_depth`. The quarters tile their parent, so no space between sample points falls
//! through. Each leaf is its cell grown by `margin` sideways (choose it ≥ the point spacing
//! plus noise), reaching from the container's inner floor (away from the sensor: what the
//! sensor cannot see below a surface counts as occupied) up to its highest point plus
//! `margin`; a quarter without any point was not seen and keeps its parent's height. The
//! leaves are what a snapshot carries; [`crate::CollisionWorld`] rebuilds a box hierarchy over them and a check
//! descends only into boxes its shape touches.

use kiste_interfaces::picking::CollisionBox;
use kiste_scene::ContainerGeometry;
use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use crate::error::CollisionError;

/// Parameters of the box hierarchy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HierarchyParams {
    /// Largest number of splits (leaves at most `4^max_depth`); 0 = one box.
    pub max_depth: u32,
    /// A box is split only if it holds at least this many points (≥ 1).
    pub min_points: u32,
    /// Every leaf is grown by this much sideways and above its highest point, metres: at
    /// least the scan's point spacing plus its noise (a parcel edge between two sample points
    /// must stay inside), plus any safety distance.
    pub margin: f64,
    /// Points closer than this to the inner wall faces belong to the wall (already modelled)
    /// and are ignored, metres.
    pub wall_clearance: f64,
    /// Points up to this far above the container's opening still count as contents (parcels
    /// piled above the rim), metres; points higher up are ignored.
    pub above_rim: f64,
    /// Largest number of leaves: a finer hierarchy than that is rebuilt one level coarser
    /// until it fits (coarser is still conservative).
    pub max_boxes: u32,
}

impl Default for HierarchyParams {
    fn default() -> Self {
        HierarchyParams {
            max_depth: 5,
            min_points: 8,
            margin: 0.01,
            wall_clearance: 0.01,
            above_rim: 0.6,
            max_boxes: 1024,
        }
    }
}

impl HierarchyParams {
    /// Checks every value; errors name the field (`prefix.max_depth`, ...).
    pub fn validate(&self, prefix: &str) -> Result<(), CollisionError> {
        let field = |name: &str| {
            if prefix.is_empty() {
                name.to_owned()
            } else {
                format!("{prefix}.{name}")
            }
        };
        if self.max_depth > 12 {
            return Err(CollisionError::invalid(
                field("max_depth"),
                format!("{} is more than 12 levels (16.7 M leaves)", self.max_depth),
            ));
        }
        if self.min_points == 0 {
            return Err(CollisionError::invalid(field("min_points"), "must be ≥ 1"));
        }
        for (name, v) in [
            ("margin", self.margin),
            ("wall_clearance", self.wall_clearance),
            ("above_rim", self.above_rim),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(CollisionError::invalid(
                    field(name),
                    format!("{v} must be finite and ≥ 0"),
                ));
            }
        }
        if self.max_boxes == 0 {
            return Err(CollisionError::invalid(field("max_boxes"), "must be ≥ 1"));
        }
        Ok(())
    }
}

/// What one build did with its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BuildStats {
    /// Points given.
    pub input: u64,
    /// Points the boxes were built from (inside the container).
    pub used: u64,
    /// Points skipped because a coordinate was NaN or infinite.
    pub non_finite: u64,
    /// Finite points outside the container's interior (or too close to its walls).
    pub outside: u64,
    /// Deepest level reached (0 = the root box only).
    pub depth: u32,
    /// Leaves written.
    pub boxes: u32,
}

/// Builds box hierarchies; keeps its scratch buffers between scans so a running component
/// allocates only while the clouds grow.
#[derive(Debug, Clone, Default)]
pub struct ContentsBuilder {
    points: Vec<[f64; 3]>,
}

/// One node waiting to be processed: a range of the point buffer, its depth, its cell
/// (x min, x max, y min, y max) and the highest point its parent saw.
struct Pending {
    lo: usize,
    hi: usize,
    depth: u32,
    cell: [f64; 4],
    top: f64,
}

impl ContentsBuilder {
    /// A builder with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds the leaves for world points `points_world` with the container at `container`
    /// (its pose and inner size), writing them to `out` (cleared first) in the container
    /// frame. Non-finite points are skipped and counted; an empty or fully clipped cloud
    /// gives no boxes. `params` must be valid ([`HierarchyParams::validate`]).
    pub fn build(
        &mut self,
        points_world: impl IntoIterator<Item = [f64; 3]>,
        container: &ContainerGeometry,
        params: &HierarchyParams,
        out: &mut Vec<CollisionBox>,
    ) -> BuildStats {
        out.clear();
        let mut stats = BuildStats::default();
        let inv: Isometry3<f64> = container.pose.inverse();
        let (lo, hi) = (container.inner_min(), container.inner_max());
        let c = params.wall_clearance;
        let (xmin, xmax, ymin, ymax) = (lo.x + c, hi.x - c, lo.y + c, hi.y - c);
        // A little below the inner floor still counts (noise on the floor's own points).
        let (zmin, zmax) = (lo.z - params.margin.max(0.01), hi.z + params.above_rim);
        self.points.clear();
        for p in points_world {
            stats.input += 1;
            if !p.iter().all(|v| v.is_finite()) {
                stats.non_finite += 1;
                continue;
            }
            let q = inv * Point3::from(p);
            if q.x < xmin || q.x > xmax || q.y < ymin || q.y > ymax || q.z < zmin || q.z > zmax {
                stats.outside += 1;
                continue;
            }
            self.points.push([q.x, q.y, q.z]);
        }
        stats.used = self.points.len() as u64;
        if self.points.is_empty() {
            return stats;
        }
        let floor = lo.z;
        let interior = [
            xmin.min(xmax),
            xmax.max(xmin),
            ymin.min(ymax),
            ymax.max(ymin),
        ];
        let mut depth_limit = params.max_depth;
        loop {
            out.clear();
            let depth = self.leaves(params, depth_limit, floor, interior, out);
            if out.len() <= params.max_boxes as usize || depth_limit == 0 {
                stats.depth = depth;
                break;
            }
            depth_limit -= 1;
        }
        if out.len() > params.max_boxes as usize {
            // Even the root box alone exceeds nothing: max_boxes ≥ 1, so this cannot happen;
            // keep the guarantee explicit for readers.
            out.truncate(params.max_boxes as usize);
        }
        stats.boxes = out.len() as u32;
        stats
    }

    /// Splits the buffered points (container frame) into leaves; returns the deepest level.
    fn leaves(
        &mut self,
        params: &HierarchyParams,
        max_depth: u32,
        floor: f64,
        interior: [f64; 4],
        out: &mut Vec<CollisionBox>,
    ) -> u32 {
        let mut deepest = 0;
        let (rmin, rmax) = bounds(&self.points);
        // The root: the points' footprint (within the interior); below it quarters of the
        // parent's cell, so the leaves tile the root without gaps between sample points.
        let root = [
            rmin[0].max(interior[0]),
            rmax[0].min(interior[1]),
            rmin[1].max(interior[2]),
            rmax[1].min(interior[3]),
        ];
        let mut stack = vec![Pending {
            lo: 0,
            hi: self.points.len(),
            depth: 0,
            cell: root,
            top: rmax[2],
        }];
        let m = params.margin;
        let leaf = |cell: [f64; 4], bottom: f64, top: f64, out: &mut Vec<CollisionBox>| {
            out.push(CollisionBox {
                min: [
                    (cell[0] - m).max(interior[0]),
                    (cell[2] - m).max(interior[2]),
                    // Down to the floor, or to a noisy floor point just below it.
                    floor.min(bottom),
                ],
                max: [
                    (cell[1] + m).min(interior[1]),
                    (cell[3] + m).min(interior[3]),
                    (top + m).max(floor),
                ],
            });
        };
        while let Some(node) = stack.pop() {
            deepest = deepest.max(node.depth);
            if node.hi == node.lo {
                // A quarter without any point: unseen, so as high as its parent saw.
                leaf(node.cell, floor, node.top, out);
                continue;
            }
            let pts = &mut self.points[node.lo..node.hi];
            let (bmin, bmax) = bounds(pts);
            let n = pts.len();
            let c = node.cell;
            let tiny = c[1] - c[0] < 1e-3 && c[3] - c[2] < 1e-3;
            if node.depth >= max_depth || n < params.min_points as usize || tiny {
                leaf(c, bmin[2], bmax[2], out);
                continue;
            }
            // Quarter the cell at its centre: x first, then y in each half.
            let cx = 0.5 * (c[0] + c[1]);
            let cy = 0.5 * (c[2] + c[3]);
            let mid = partition(pts, |p| p[0] < cx);
            let (left, right) = pts.split_at_mut(mid);
            let q1 = partition(left, |p| p[1] < cy);
            let q2 = partition(right, |p| p[1] < cy);
            let children = [
                (node.lo, node.lo + q1, [c[0], cx, c[2], cy]),
                (node.lo + q1, node.lo + mid, [c[0], cx, cy, c[3]]),
                (node.lo + mid, node.lo + mid + q2, [cx, c[1], c[2], cy]),
                (node.lo + mid + q2, node.hi, [cx, c[1], cy, c[3]]),
            ];
            for (lo, hi, cell) in children {
                stack.push(Pending {
                    lo,
                    hi,
                    depth: node.depth + 1,
                    cell,
                    top: bmax[2],
                });
            }
        }
        deepest
    }
}

/// Tight bounds of a non-empty point set.
fn bounds(pts: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    (lo, hi)
}

/// Moves the points satisfying `pred` to the front; returns how many there are.
fn partition(pts: &mut [[f64; 3]], pred: impl Fn(&[f64; 3]) -> bool) -> usize {
    let mut k = 0;
    for i in 0..pts.len() {
        if pred(&pts[i]) {
            pts.swap(i, k);
            k += 1;
        }
    }
    k
}

/// One-shot convenience: the leaves for `points_world` (see [`ContentsBuilder::build`]).
pub fn build_contents(
    points_world: &[Point3<f64>],
    container: &ContainerGeometry,
    params: &HierarchyParams,
) -> (Vec<CollisionBox>, BuildStats) {
    let mut out = Vec::new();
    let stats = ContentsBuilder::new().build(
        points_world.iter().map(|p| [p.x, p.y, p.z]),
        container,
        params,
        &mut out,
    );
    (out, stats)
}
