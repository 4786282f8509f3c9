//! Validated point clouds with a kd-tree and optional surface normals.
//!
//! [`CloudIndex`] is built once per scan and then shared (read-only, across threads) by
//! every ICP fit on that scan: the kd-tree (kiddo `ImmutableKdTree`) answers the
//! nearest-neighbour queries of the correspondence search, and the normals it estimates
//! (principal component analysis of the k nearest neighbours) drive point-to-plane steps.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Point3, Vector3};

use crate::error::VisionError;
use crate::parallel;

/// Smallest spread (metres, standard deviation along the second principal axis) a cloud
/// must have not to count as "all points on one line".
pub const MIN_SPREAD: f64 = 1e-5;

/// A nearest-neighbour hit: index into the cloud and squared distance (m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Index of the point in [`CloudIndex::points`].
    pub index: usize,
    /// Squared Euclidean distance to the query (m²).
    pub distance_squared: f64,
}

/// A scan (or any target cloud) ready for fitting: finite points, a kd-tree over them and,
/// if requested, one unit normal per point.
pub struct CloudIndex {
    points: Vec<Point3<f32>>,
    tree: ImmutableKdTree<f32, 3>,
    normals: Option<Vec<Vector3<f32>>>,
}

impl std::fmt::Debug for CloudIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CloudIndex")
            .field("points", &self.points.len())
            .field("normals", &self.normals.is_some())
            .finish()
    }
}

/// Checks that every point is finite and returns the index of the first one that is not.
pub fn first_non_finite(points: &[Point3<f32>]) -> Option<usize> {
    points
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
}

/// Copies the finite points of a raw sensor cloud and says how many were dropped.
///
/// Sensors report "no return" as NaN; call this before [`CloudIndex::new`] when such
/// points are expected rather than a fault.
pub fn finite_points(points: &[Point3<f32>]) -> (Vec<Point3<f32>>, usize) {
    let kept: Vec<Point3<f32>> = points
        .iter()
        .copied()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .collect();
    let dropped = points.len() - kept.len();
    (kept, dropped)
}

/// Centroid and covariance (f64) of a point set; `None` for an empty set.
pub fn centroid_covariance<'a, I>(points: I) -> Option<(Point3<f64>, Matrix3<f64>)>
where
    I: IntoIterator<Item = Vector3<f64>> + Clone + 'a,
{
    let mut n = 0usize;
    let mut sum = Vector3::zeros();
    for p in points.clone() {
        sum += p;
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let c = sum / n as f64;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - c;
        cov += d * d.transpose();
    }
    Some((Point3::from(c), cov / n as f64))
}

/// Eigenvalues of a symmetric 3×3 matrix sorted descending, with matching eigenvectors
/// as columns.
pub fn sorted_eigen(m: &Matrix3<f64>) -> ([f64; 3], Matrix3<f64>) {
    let eig = m.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let values = [
        eig.eigenvalues[order[0]],
        eig.eigenvalues[order[1]],
        eig.eigenvalues[order[2]],
    ];
    let vectors = Matrix3::from_columns(&[
        eig.eigenvectors.column(order[0]).into_owned(),
        eig.eigenvectors.column(order[1]).into_owned(),
        eig.eigenvectors.column(order[2]).into_owned(),
    ]);
    (values, vectors)
}

/// Eigenvalues (descending) of a symmetric positive semi-definite 3×3 matrix in closed
/// form (trigonometric method) and the unit eigenvector of the smallest one.
///
/// Falls back to nalgebra's iterative solver when the smallest eigenvalue is not
/// well separated (the cross-product construction is then ill-conditioned).
pub fn smallest_eigenvector(m: &Matrix3<f64>) -> ([f64; 3], Vector3<f64>) {
    let p1 = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
    let q = m.trace() / 3.0;
    let p2 = (m[(0, 0)] - q).powi(2) + (m[(1, 1)] - q).powi(2) + (m[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let fallback = |m: &Matrix3<f64>| {
        let (values, vectors) = sorted_eigen(m);
        (values, vectors.column(2).into_owned())
    };
    if p.is_nan() || p <= 1e-300 || !p.is_finite() {
        return fallback(m);
    }
    let b = (m - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l1 = q + 2.0 * p * phi.cos();
    let l3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l2 = 3.0 * q - l1 - l3;
    let a = m - Matrix3::identity() * l3;
    let (r0, r1, r2) = (
        a.row(0).transpose(),
        a.row(1).transpose(),
        a.row(2).transpose(),
    );
    let c = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = c
        .iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))
        .copied()
        .unwrap_or_else(Vector3::zeros);
    // Well separated if the cross product is not tiny relative to the matrix scale.
    let scale = (l1 - l3).abs().max(1e-300);
    if best.norm() < 1e-3 * scale * scale || (l2 - l3).abs() < 1e-6 * scale {
        return fallback(m);
    }
    ([l1, l2, l3], best.normalize())
}

/// Rejects point sets that do not span a plane: all points in one spot or on one line.
///
/// `cloud` names the set in the error message.
pub fn check_spread(points: &[Point3<f64>], cloud: &'static str) -> Result<(), VisionError> {
    let (_, cov) =
        centroid_covariance(points.iter().map(|p| p.coords)).ok_or(VisionError::TooFewPoints {
            cloud,
            have: 0,
            need: 3,
        })?;
    let (values, _) = sorted_eigen(&cov);
    if values[0].max(0.0).sqrt() < MIN_SPREAD {
        return Err(VisionError::Degenerate {
            cloud,
            reason: "all points coincide".into(),
        });
    }
    if values[1].max(0.0).sqrt() < MIN_SPREAD {
        return Err(VisionError::Degenerate {
            cloud,
            reason: "all points lie on one line".into(),
        });
    }
    Ok(())
}

impl CloudIndex {
    /// Validates a cloud (finite, at least 3 points, not all on one line) and builds its
    /// kd-tree. Errors name the first offending point.
    pub fn new(points: &[Point3<f32>]) -> Result<Self, VisionError> {
        Self::new_named(points, "scan")
    }

    /// Like [`CloudIndex::new`], naming the cloud `cloud` in error messages.
    pub fn new_named(points: &[Point3<f32>], cloud: &'static str) -> Result<Self, VisionError> {
        if let Some(index) = first_non_finite(points) {
            return Err(VisionError::NonFinitePoint { cloud, index });
        }
        if points.len() < 3 {
            return Err(VisionError::TooFewPoints {
                cloud,
                have: points.len(),
                need: 3,
            });
        }
        if points.len() >= u32::MAX as usize {
            return Err(VisionError::Degenerate {
                cloud,
                reason: format!("{} points exceed the kd-tree's u32 index", points.len()),
            });
        }
        let as64: Vec<Point3<f64>> = points.iter().map(|p| p.cast::<f64>()).collect();
        check_spread(&as64, cloud)?;
        let coords: Vec<[f32; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        let tree =
            ImmutableKdTree::new_from_slice(&coords).map_err(|_| VisionError::Degenerate {
                cloud,
                reason: "kd-tree construction failed".into(),
            })?;
        Ok(CloudIndex {
            points: points.to_vec(),
            tree,
            normals: None,
        })
    }

    /// Estimates a unit normal for every point from its `k` nearest neighbours (PCA) and
    /// stores them. Normals are turned to face `viewpoint` (usually the sensor origin) or,
    /// without one, to face +z. Points whose neighbourhood spans no plane get a zero normal
    /// (point-to-plane steps then treat that correspondence as point-to-point).
    ///
    /// Runs on `threads` threads (0 = all cores).
    pub fn with_normals(
        mut self,
        k: usize,
        viewpoint: Option<Point3<f64>>,
        threads: usize,
    ) -> Self {
        let k = k.clamp(3, self.points.len());
        // Tiles of TILE metres: one radius query gathers each tile plus MARGIN, and the k
        // nearest neighbours of the tile's points are found by brute force among those.
        // Exact whenever the k-th neighbour is within MARGIN; otherwise the kd-tree
        // answers that point.
        const TILE: f64 = 0.08;
        const MARGIN: f64 = 0.03;
        let mut keyed: Vec<([i64; 3], usize)> = self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let key = [
                    (p.x as f64 / TILE).floor() as i64,
                    (p.y as f64 / TILE).floor() as i64,
                    (p.z as f64 / TILE).floor() as i64,
                ];
                (key, i)
            })
            .collect();
        keyed.sort_unstable();
        let mut tiles: Vec<(usize, usize)> = Vec::new();
        let mut start = 0;
        for i in 1..=keyed.len() {
            if i == keyed.len() || keyed[i].0 != keyed[start].0 {
                tiles.push((start, i));
                start = i;
            }
        }
        let this = &self;
        let keyed = &keyed;
        let results: Vec<Vec<(usize, Vector3<f32>)>> =
            parallel::map_chunks(&tiles, threads, |chunk| {
                let mut buf: Vec<(f64, usize)> = Vec::new();
                chunk
                    .iter()
                    .map(|&(a, b)| {
                        this.tile_normals(&keyed[a..b], k, viewpoint, TILE, MARGIN, &mut buf)
                    })
                    .collect()
            });
        let mut normals = vec![Vector3::zeros(); self.points.len()];
        for tile in results {
            for (i, n) in tile {
                normals[i] = n;
            }
        }
        self.normals = Some(normals);
        self
    }

    /// Normals of the points of one tile (see [`CloudIndex::with_normals`]).
    fn tile_normals(
        &self,
        members: &[([i64; 3], usize)],
        k: usize,
        viewpoint: Option<Point3<f64>>,
        tile: f64,
        margin: f64,
        buf: &mut Vec<(f64, usize)>,
    ) -> Vec<(usize, Vector3<f32>)> {
        let key = members[0].0;
        let centre = Point3::new(
            (key[0] as f64 + 0.5) * tile,
            (key[1] as f64 + 0.5) * tile,
            (key[2] as f64 + 0.5) * tile,
        );
        let radius = tile * 3f64.sqrt() / 2.0 + margin;
        let coords: Vec<Vector3<f64>> = self
            .within(&centre, radius)
            .iter()
            .map(|h| self.points[h.index].coords.cast::<f64>())
            .collect();
        members
            .iter()
            .map(|&(_, i)| {
                let p = self.points[i].coords.cast::<f64>();
                buf.clear();
                buf.extend(
                    coords
                        .iter()
                        .enumerate()
                        .map(|(j, c)| ((c - p).norm_squared(), j)),
                );
                let n = if buf.len() >= k {
                    buf.select_nth_unstable_by(k - 1, |x, y| x.0.total_cmp(&y.0));
                    if buf[k - 1].0 <= margin * margin {
                        let nb = buf[..k].iter().map(|&(_, j)| coords[j]);
                        self.normal_from(nb, &p, viewpoint)
                    } else {
                        self.estimate_normal(&self.points[i], k, viewpoint)
                    }
                } else {
                    self.estimate_normal(&self.points[i], k, viewpoint)
                };
                (i, n)
            })
            .collect()
    }

    /// Unit normal of a neighbourhood (PCA), facing `viewpoint` or +z; zero if the
    /// neighbourhood spans no plane.
    fn normal_from<I>(
        &self,
        neighbours: I,
        p: &Vector3<f64>,
        viewpoint: Option<Point3<f64>>,
    ) -> Vector3<f32>
    where
        I: IntoIterator<Item = Vector3<f64>> + Clone,
    {
        let Some((_, cov)) = centroid_covariance(neighbours) else {
            return Vector3::zeros();
        };
        let (values, mut n) = smallest_eigenvector(&cov);
        if values[1].max(0.0).sqrt() < MIN_SPREAD {
            return Vector3::zeros();
        }
        let towards = match viewpoint {
            Some(v) => v.coords - p,
            None => Vector3::z(),
        };
        if n.dot(&towards) < 0.0 {
            n = -n;
        }
        let n = n.cast::<f32>();
        if n.iter().all(|c| c.is_finite()) {
            n
        } else {
            Vector3::zeros()
        }
    }

    fn estimate_normal(
        &self,
        p: &Point3<f32>,
        k: usize,
        viewpoint: Option<Point3<f64>>,
    ) -> Vector3<f32> {
        let Some(k) = NonZeroUsize::new(k) else {
            return Vector3::zeros();
        };
        let hits = self
            .tree
            .query(&[p.x, p.y, p.z])
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .unsorted()
            .execute();
        let neighbours: Vec<Vector3<f64>> = hits
            .iter()
            .map(|h| self.points[h.item as usize].coords.cast::<f64>())
            .collect();
        self.normal_from(
            neighbours.iter().copied(),
            &p.coords.cast::<f64>(),
            viewpoint,
        )
    }

    /// Stores caller-supplied normals, one per point (e.g. those of a larger scan this
    /// cloud was cut from: a subset's own PCA would see cut-off neighbourhoods at its
    /// border). Errors on a length mismatch or a non-finite normal.
    pub fn with_given_normals(mut self, normals: Vec<Vector3<f32>>) -> Result<Self, VisionError> {
        if normals.len() != self.points.len() {
            return Err(VisionError::Degenerate {
                cloud: "normals",
                reason: format!("{} normals for {} points", normals.len(), self.points.len()),
            });
        }
        if let Some(index) = normals
            .iter()
            .position(|n| !n.iter().all(|c| c.is_finite()))
        {
            return Err(VisionError::NonFinitePoint {
                cloud: "normals",
                index,
            });
        }
        self.normals = Some(normals);
        Ok(self)
    }

    /// The cloud's points.
    pub fn points(&self) -> &[Point3<f32>] {
        &self.points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a `CloudIndex` holds at least three points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Per-point unit normals, if [`CloudIndex::with_normals`] was called (zero vectors
    /// where the neighbourhood was degenerate).
    pub fn normals(&self) -> Option<&[Vector3<f32>]> {
        self.normals.as_deref()
    }

    /// The nearest cloud point to `q`.
    #[inline]
    pub fn nearest(&self, q: &Point3<f64>) -> Neighbour {
        let hit = self
            .tree
            .query(&[q.x as f32, q.y as f32, q.z as f32])
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        Neighbour {
            index: hit.item as usize,
            distance_squared: hit.distance as f64,
        }
    }

    /// The nearest cloud point to `q` if it lies within `max_distance` (metres).
    ///
    /// Much cheaper than [`CloudIndex::nearest`] for queries far from the cloud: the
    /// search ball is bounded, so the tree is not searched widely for a far partner that
    /// would be rejected anyway.
    #[inline]
    pub fn nearest_within(&self, q: &Point3<f64>, max_distance: f64) -> Option<Neighbour> {
        if !max_distance.is_finite() {
            return Some(self.nearest(q));
        }
        let r2 = (max_distance * max_distance) as f32;
        let hits = self
            .tree
            .query(&[q.x as f32, q.y as f32, q.z as f32])
            .nearest_n::<SquaredEuclidean<f32>>(NonZeroUsize::MIN)
            .within(r2)
            .execute();
        hits.first().map(|h| Neighbour {
            index: h.item as usize,
            distance_squared: h.distance as f64,
        })
    }

    /// The `k` nearest cloud points to `q`, nearest first.
    pub fn nearest_k(&self, q: &Point3<f64>, k: usize) -> Vec<Neighbour> {
        let Some(k) = NonZeroUsize::new(k.min(self.points.len())) else {
            return Vec::new();
        };
        self.tree
            .query(&[q.x as f32, q.y as f32, q.z as f32])
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|h| Neighbour {
                index: h.item as usize,
                distance_squared: h.distance as f64,
            })
            .collect()
    }

    /// All cloud points within `radius` (metres) of `q`, in no particular order.
    pub fn within(&self, q: &Point3<f64>, radius: f64) -> Vec<Neighbour> {
        let r2 = (radius * radius) as f32;
        self.tree
            .query(&[q.x as f32, q.y as f32, q.z as f32])
            .within::<SquaredEuclidean<f32>>(r2)
            .unsorted()
            .execute()
            .into_iter()
            .map(|h| Neighbour {
                index: h.item as usize,
                distance_squared: h.distance as f64,
            })
            .collect()
    }

    /// The point with index `i` as f64.
    #[inline]
    pub fn point(&self, i: usize) -> Point3<f64> {
        self.points[i].cast::<f64>()
    }

    /// The normal of point `i` as f64 (zero if unknown or degenerate).
    #[inline]
    pub fn normal(&self, i: usize) -> Vector3<f64> {
        match &self.normals {
            Some(n) => n[i].cast::<f64>(),
            None => Vector3::zeros(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn closed_form_eigenvector_matches_the_iterative_solver() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..500 {
            let a = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let m = a * a.transpose() + Matrix3::identity() * rng.random_range(0.0..0.01);
            let (values, v) = smallest_eigenvector(&m);
            let (expect, vectors) = sorted_eigen(&m);
            let e: Vector3<f64> = vectors.column(2).into_owned();
            assert!(v.dot(&e).abs() > 1.0 - 1e-6, "{m} {v} {e}");
            for k in 0..3 {
                assert!((values[k] - expect[k]).abs() < 1e-9 * (1.0 + expect[0]));
            }
        }
    }

    #[test]
    fn plane_normals_are_vertical_and_face_the_viewpoint() {
        let pts: Vec<Point3<f32>> = (0..400)
            .map(|i| Point3::new((i % 20) as f32 * 0.01, (i / 20) as f32 * 0.01, 0.5))
            .collect();
        let c =
            CloudIndex::new(&pts)
                .unwrap()
                .with_normals(8, Some(Point3::new(0.0, 0.0, -1.0)), 2);
        assert!(
            c.normals()
                .unwrap()
                .iter()
                .all(|n| (n.z + 1.0).abs() < 1e-5)
        );
    }

    #[test]
    fn tiled_normals_equal_kd_tree_normals() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let pts: Vec<Point3<f32>> = (0..3000)
            .map(|_| {
                let (x, y): (f32, f32) = (rng.random_range(0.0..0.6), rng.random_range(0.0..0.6));
                Point3::new(
                    x,
                    y,
                    0.1 * (x * 7.0).sin() + 0.002 * rng.random_range(-1.0f32..1.0),
                )
            })
            .collect();
        let c = CloudIndex::new(&pts).unwrap().with_normals(10, None, 2);
        for (i, n) in c.normals().unwrap().iter().enumerate() {
            let e = c.estimate_normal(&pts[i], 10, None);
            assert!((n - e).norm() < 1e-4, "point {i}: {n} vs {e}");
        }
    }

    #[test]
    fn invalid_clouds_are_refused_with_the_offending_point() {
        let mut pts: Vec<Point3<f32>> = (0..10)
            .map(|i| Point3::new(i as f32, (i * i) as f32, 0.0))
            .collect();
        pts[4].z = f32::NAN;
        assert_eq!(
            CloudIndex::new(&pts).unwrap_err(),
            VisionError::NonFinitePoint {
                cloud: "scan",
                index: 4
            }
        );
        let line: Vec<Point3<f32>> = (0..10)
            .map(|i| Point3::new(i as f32, 2.0 * i as f32, 0.0))
            .collect();
        assert!(matches!(
            CloudIndex::new(&line),
            Err(VisionError::Degenerate { .. })
        ));
        assert!(matches!(
            CloudIndex::new(&line[..2]),
            Err(VisionError::TooFewPoints { .. })
        ));
        let (kept, dropped) = finite_points(&pts);
        assert_eq!((kept.len(), dropped), (9, 1));
    }
}
