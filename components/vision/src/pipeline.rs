//! One scan in, one grasp list out: the vision stage of the pick cycle without ports, so the
//! `vision` component, the CLI and the benchmark run the same code.
//!
//! [`VisionPipeline::process`] takes a raw scan (world frame, NaN for no return):
//!
//! 1. drops non-finite points; too few left, or all on one line → [`Status::BadCloud`];
//! 2. with a guess, drops the points far from the guessed container; thins the rest to one
//!    centroid per `localise_voxel` cube and builds kd-tree and PCA normals on that
//!    (oriented toward the sensor): localisation needs the shape, not every point;
//! 3. localises the container ([`crate::container::localise`], from the initial guess or
//!    globally) → [`Status::NotLocalised`] if no pose explains enough of the frame model
//!    (with `fixed_container`, the container stands at the guess: for a sensor that does
//!    not see its rim);
//! 4. clips the scan to the container's inside → [`Status::EmptyContainer`] if too few
//!    points stand above the floor;
//! 5. estimates the contents' point spacing and noise ([`ScanQuality`]) and, where the scan
//!    is coarser or noisier than the gripper's acceptance thresholds assume, relaxes them
//!    ([`adapt_acceptance`]: a 5 mm-noise laser cannot show a 2 mm step);
//! 6. searches suction grasps in the content points (those above the floor) and keeps the
//!    best `max_candidates`, sorted by fitting error, best first.
//!
//! Every failure is a status with a message, never a panic.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Vector3};

use crate::cloud::{CloudIndex, finite_points};
use crate::container::{
    ClipVolume, ContainerConfig, ContainerFit, ContainerModel, LocaliseParams, OpenSide,
};
use crate::error::VisionError;
use crate::suction::{
    Approach, SuctionAcceptance, SuctionCandidate, SuctionGripper, find_suction_grasps,
};

/// The outcome class of one run (mirrors `kiste_interfaces::picking::VisionStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Container found and clipped, grasps searched (the list may still be empty).
    Ok,
    /// Too few points above the container floor after clipping.
    EmptyContainer,
    /// The container could not be localised.
    NotLocalised,
    /// The cloud was unusable (too few finite points, or degenerate).
    BadCloud,
}

/// Everything fixed for a run of scans.
#[derive(Debug, Clone)]
pub struct VisionPipeline {
    /// The container description (vision frame C).
    pub container: ContainerConfig,
    /// Its frame model (computed once).
    pub model: ContainerModel,
    /// `T_CB`: the cell-style container frame B (centre of the outer bottom face, x front
    /// to back) in C; reported poses are `T_WC · T_CB`.
    pub cell_in_vision: Isometry3<f64>,
    /// Initial guess `T_WC` of localisation; `None` = global initialisation only.
    pub guess: Option<Isometry3<f64>>,
    /// Localisation parameters.
    pub localise: LocaliseParams,
    /// The suction gripper (its `search.guesses` are the tries).
    pub gripper: SuctionGripper,
    /// Fewer finite points than this make a bad cloud.
    pub min_points: usize,
    /// Neighbours for the PCA normals.
    pub normal_neighbours: usize,
    /// At most this many candidates are reported.
    pub max_candidates: usize,
    /// The clipped cloud is thinned (every k-th point) to at most this many points.
    pub max_clipped_points: usize,
    /// Normals face this point; `None`: the scan's sensor position, or above the container.
    pub viewpoint: Option<Point3<f64>>,
    /// Edge of the voxels the localisation cloud is thinned with (m); 0 keeps every point.
    pub localise_voxel: f64,
    /// With a guess: a fit explaining less than this share of the frame model (or no fit)
    /// is retried without the guess, and the better of the two kept; 0 never retries.
    pub global_retry_below: f64,
    /// The container is not localised: it stands at `guess` (which must be given). For a
    /// sensor that does not see the container's rim (a camera on the flange looking into
    /// it), where a fit to the inner walls alone is ambiguous.
    pub fixed_container: bool,
    /// Relax the gripper's acceptance for coarse or noisy scans ([`adapt_acceptance`]).
    pub adapt_to_scan: bool,
    /// Worker threads (0 = all cores).
    pub threads: usize,
}

/// What a grasp search needs from a localised scan.
#[derive(Debug, Clone, PartialEq)]
pub struct LocatedScan {
    /// Scan points inside the container above its floor (full resolution, world frame).
    pub content: Vec<Point3<f32>>,
    /// The point normals face.
    pub viewpoint: Point3<f64>,
    /// The localised vision frame `T_WC`.
    pub pose: Isometry3<f64>,
}

/// Point spacing and noise of a cloud, estimated from a sample of its points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanQuality {
    /// Median distance to the nearest neighbour (m): the finer spacing of a scan grid.
    pub spacing: f64,
    /// Median distance to the 4th nearest neighbour (m): about the coarser spacing.
    pub spacing_far: f64,
    /// Median out-of-plane deviation of 16-point neighbourhoods (m), corrected for the
    /// fitted plane's degrees of freedom: the range noise seen on flat faces.
    pub noise: f64,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some(v[mid])
}

/// Estimates [`ScanQuality`] from up to `samples` evenly spread points of `cloud`; `None`
/// for clouds of fewer than 16 points.
pub fn estimate_scan_quality(cloud: &CloudIndex, samples: usize) -> Option<ScanQuality> {
    const K: usize = 16;
    if cloud.len() < K {
        return None;
    }
    let step = cloud.len().div_ceil(samples.max(1)).max(1);
    let (mut near, mut far, mut noise) = (Vec::new(), Vec::new(), Vec::new());
    for i in (0..cloud.len()).step_by(step) {
        let nn = cloud.nearest_k(&cloud.point(i), K);
        if nn.len() < K {
            continue;
        }
        near.push(nn[1].distance_squared.sqrt());
        far.push(nn[4].distance_squared.sqrt());
        let pts = nn.iter().map(|n| cloud.point(n.index).coords);
        if let Some((_, cov)) = crate::cloud::centroid_covariance(pts) {
            let (values, _) = crate::cloud::smallest_eigenvector(&cov);
            let var = values[2].max(0.0) * K as f64 / (K - 3) as f64;
            noise.push(var.sqrt());
        }
    }
    Some(ScanQuality {
        spacing: median(near)?,
        spacing_far: median(far)?,
        noise: median(noise)?,
    })
}

/// The gripper's acceptance thresholds, relaxed (never tightened) for a scan of quality
/// `q`:
///
/// * flatness: `max_plane_error ≥ (1.5 σ)²` (σ = noise), the plane error of a flat face;
/// * coverage: a scan point within `coverage_plane_distance ≥ 2.5 σ` of the plane and
///   `coverage_distance ≥ 0.6 × spacing_far` (about half the diagonal of the scan grid)
///   covers a contact point, and the margin the coverage is checked on grows by as much as
///   the coverage distance (a covered point may lie that far beyond the face: with the
///   margin left, a disc could hang over the edge of the face it was accepted on);
/// * fitting error: `max_fitting_error ≥ 1.5 × ((spacing² + spacing_far²) / 12 + σ²)`, the
///   mean squared distance of a dense model to the nearest points of such a grid.
pub fn adapt_acceptance(acc: &SuctionAcceptance, q: &ScanQuality) -> SuctionAcceptance {
    let mut a = *acc;
    let s = q.noise;
    a.max_plane_error = a.max_plane_error.max((1.5 * s).powi(2));
    a.coverage_plane_distance = a.coverage_plane_distance.max(2.5 * s);
    a.coverage_distance = a.coverage_distance.max(0.6 * q.spacing_far);
    a.edge_margin += a.coverage_distance - acc.coverage_distance;
    let grid = (q.spacing.powi(2) + q.spacing_far.powi(2)) / 12.0;
    a.max_fitting_error = a.max_fitting_error.max(1.5 * (grid + s * s));
    a
}

/// The result of [`VisionPipeline::process`].
#[derive(Debug, Clone, PartialEq)]
pub struct VisionOutcome {
    /// What happened.
    pub status: Status,
    /// Why, for anything but [`Status::Ok`].
    pub message: Option<String>,
    /// Finite points of the scan.
    pub points: usize,
    /// Non-finite points dropped.
    pub dropped: usize,
    /// The localised vision frame `T_WC`.
    pub vision_pose: Option<Isometry3<f64>>,
    /// The localised container `T_WB` (centre of its outer bottom face).
    pub container_pose: Option<Isometry3<f64>>,
    /// RMS error of the container fit (m).
    pub rms: f64,
    /// Share of the frame model explained at the pose.
    pub inlier_fraction: f64,
    /// The scan points inside the container (thinned to `max_clipped_points`).
    pub clipped: Vec<Point3<f32>>,
    /// Points inside the container before thinning.
    pub clipped_total: usize,
    /// Points above the floor (the grasp search's cloud).
    pub content_points: usize,
    /// Candidates, best first.
    pub candidates: Vec<SuctionCandidate>,
    /// Fits tried.
    pub tries: usize,
    /// Fits accepted (before duplicate removal and truncation).
    pub accepted: usize,
    /// Seconds spent in localisation.
    pub localise_s: f64,
    /// Seconds spent in the grasp search.
    pub grasp_s: f64,
    /// Seconds for the whole run.
    pub compute_s: f64,
}

impl VisionOutcome {
    fn new(status: Status) -> Self {
        VisionOutcome {
            status,
            message: None,
            points: 0,
            dropped: 0,
            vision_pose: None,
            container_pose: None,
            rms: 0.0,
            inlier_fraction: 0.0,
            clipped: Vec::new(),
            clipped_total: 0,
            content_points: 0,
            candidates: Vec::new(),
            tries: 0,
            accepted: 0,
            localise_s: 0.0,
            grasp_s: 0.0,
            compute_s: 0.0,
        }
    }

    fn fail(mut self, status: Status, message: impl Into<String>, t0: Instant) -> Self {
        self.status = status;
        self.message = Some(message.into());
        self.compute_s = t0.elapsed().as_secs_f64();
        self
    }
}

/// One point per occupied cube of edge `voxel`: the centroid of the points in it (which
/// also averages their noise). Order: by cube. `voxel <= 0` returns the points unchanged.
pub fn voxel_centroids(points: &[Point3<f32>], voxel: f64) -> Vec<Point3<f32>> {
    if !(voxel > 0.0 && voxel.is_finite()) {
        return points.to_vec();
    }
    let mut keyed: Vec<([i64; 3], Point3<f32>)> = points
        .iter()
        .map(|p| {
            let k = [
                (p.x as f64 / voxel).floor() as i64,
                (p.y as f64 / voxel).floor() as i64,
                (p.z as f64 / voxel).floor() as i64,
            ];
            (k, *p)
        })
        .collect();
    keyed.sort_unstable_by_key(|a| a.0);
    let mut out = Vec::new();
    let mut i = 0;
    while i < keyed.len() {
        let mut j = i;
        let mut sum = Vector3::<f64>::zeros();
        while j < keyed.len() && keyed[j].0 == keyed[i].0 {
            sum += keyed[j].1.coords.cast::<f64>();
            j += 1;
        }
        out.push(Point3::from(sum / (j - i) as f64).cast::<f32>());
        i = j;
    }
    out
}

/// Every `k`-th point so that at most `max` remain (all of them if they fit).
pub fn thin(points: &[Point3<f32>], max: usize) -> Vec<Point3<f32>> {
    if points.len() <= max {
        return points.to_vec();
    }
    let step = points.len().div_ceil(max.max(1));
    points.iter().step_by(step).copied().collect()
}

impl VisionPipeline {
    /// A pipeline for `container` with the default parameters (guess given or global,
    /// the 60 mm suction cup, up to 50 candidates).
    pub fn new(container: ContainerConfig, guess: Option<Isometry3<f64>>) -> Self {
        let model = container.frame_model();
        let cell_in_vision = container.vision_in_cell().inverse();
        VisionPipeline {
            container,
            model,
            cell_in_vision,
            guess,
            localise: LocaliseParams::default(),
            gripper: SuctionGripper::cup_60(),
            min_points: 500,
            normal_neighbours: 12,
            max_candidates: 50,
            max_clipped_points: 200_000,
            viewpoint: None,
            localise_voxel: 0.012,
            global_retry_below: 0.6,
            fixed_container: false,
            adapt_to_scan: true,
            threads: 0,
        }
    }

    /// Sets `T_CB` from a cell's `T_BC` (see [`crate::container::CellContainer`]).
    pub fn with_cell_frame(mut self, vision_in_cell: Isometry3<f64>) -> Self {
        self.cell_in_vision = vision_in_cell.inverse();
        self
    }

    /// The world point normals face for a scan from `sensor` (if known).
    fn viewpoint_for(&self, sensor: Option<Point3<f64>>, points: &[Point3<f32>]) -> Point3<f64> {
        if let Some(v) = self.viewpoint {
            return v;
        }
        if let Some(s) = sensor {
            return s;
        }
        // Above the opening of the guessed container, else above the scan's centroid.
        let (w, d, h) = (
            self.container.width(),
            self.container.depth(),
            self.container.height(),
        );
        if let Some(g) = &self.guess {
            let (centre, out) = match self.container.open_side {
                OpenSide::Top => (Point3::new(0.0, d / 2.0, h), Vector3::z()),
                OpenSide::Front => (Point3::new(0.0, 0.0, h / 2.0), -Vector3::y()),
            };
            return g * (centre + out * 2.5 + Vector3::z() * 0.5 * w.max(d));
        }
        let n = points.len().max(1) as f64;
        let c = points
            .iter()
            .fold(Vector3::zeros(), |a, p| a + p.coords.cast::<f64>())
            / n;
        Point3::from(c) + Vector3::z() * 2.5
    }

    /// Runs the stages of the module docs on one scan (world frame). `sensor` is the
    /// sensor's position (orients normals); `seed` seeds the grasp search.
    pub fn process(
        &self,
        scan: &[Point3<f32>],
        sensor: Option<Point3<f64>>,
        seed: u64,
    ) -> VisionOutcome {
        let t0 = Instant::now();
        let (mut out, located) = self.locate(scan, sensor);
        let Some(located) = located else {
            return out;
        };
        let t1 = Instant::now();
        match self.search_grasps(&located.content, located.viewpoint, &located.pose, seed) {
            Ok((candidates, tries, accepted)) => {
                out.candidates = candidates;
                out.tries = tries;
                out.accepted = accepted;
            }
            Err(e) => {
                // Contents too small for the contact model: no candidates, not a failure
                // of the scan.
                out.message = Some(format!("grasp search: {e}"));
            }
        }
        out.grasp_s = t1.elapsed().as_secs_f64();
        out.compute_s = t0.elapsed().as_secs_f64();
        out
    }

    /// Stage 3: the container localised in `points` (world frame; normals face
    /// `viewpoint`), from the guess (if any, with a global retry below
    /// `global_retry_below`), or why not.
    fn localise_scan(
        &self,
        points: &[Point3<f32>],
        viewpoint: Point3<f64>,
    ) -> Result<ContainerFit, (Status, String)> {
        let near: Vec<Point3<f32>> = match &self.guess {
            Some(g) => points
                .iter()
                .copied()
                .filter(|p| self.near_guess(g, p))
                .collect(),
            None => points.to_vec(),
        };
        let thinned = voxel_centroids(&near, self.localise_voxel);
        let index = match CloudIndex::new(&thinned) {
            Ok(i) => i.with_normals(self.normal_neighbours, Some(viewpoint), self.threads),
            Err(e) if self.guess.is_some() && near.len() < points.len() => {
                // Nothing usable near the guess: the container is not where it should be.
                return Err((
                    Status::NotLocalised,
                    format!("{} points near the expected container: {e}", near.len()),
                ));
            }
            Err(e) => return Err((Status::BadCloud, e.to_string())),
        };
        let run = |guess: Option<&Isometry3<f64>>| {
            crate::container::localise(&index, &self.container, &self.model, guess, &self.localise)
        };
        let mut result = run(self.guess.as_ref());
        if self.guess.is_some()
            && result
                .as_ref()
                .map_or(true, |f| f.inlier_fraction < self.global_retry_below)
        {
            // A guess far off can hold ICP in a shifted minimum: try without it.
            let global = run(None);
            tracing::debug!(
                with_guess = ?result.as_ref().map(|f| f.inlier_fraction).ok(),
                without = ?global.as_ref().map(|f| f.inlier_fraction).ok(),
                "localisation retried without the guess"
            );
            result = match (result, global) {
                (Ok(a), Ok(b)) => Ok(if b.inlier_fraction > a.inlier_fraction {
                    b
                } else {
                    a
                }),
                (Err(_), Ok(b)) => Ok(b),
                (a, Err(_)) => a,
            };
        }
        result.map_err(|e| (Status::NotLocalised, e.to_string()))
    }

    /// Stages 1–4 of the module docs: the outcome without candidates and, if the status
    /// is [`Status::Ok`], the contents for a grasp search.
    pub fn locate(
        &self,
        scan: &[Point3<f32>],
        sensor: Option<Point3<f64>>,
    ) -> (VisionOutcome, Option<LocatedScan>) {
        let t0 = Instant::now();
        let mut out = VisionOutcome::new(Status::Ok);
        let fail =
            |out: VisionOutcome, status, message: String| (out.fail(status, message, t0), None);
        let (points, dropped) = finite_points(scan);
        out.points = points.len();
        out.dropped = dropped;
        if points.len() < self.min_points.max(3) {
            return fail(
                out,
                Status::BadCloud,
                format!(
                    "{} finite points ({} non-finite dropped), at least {} needed",
                    points.len(),
                    dropped,
                    self.min_points.max(3)
                ),
            );
        }
        let viewpoint = self.viewpoint_for(sensor, &points);
        let fit = if self.fixed_container {
            match self.guess {
                Some(pose) => ContainerFit {
                    pose,
                    rms: 0.0,
                    inlier_fraction: 0.0,
                    iterations: 0,
                    hypotheses: 0,
                },
                None => {
                    return fail(
                        out,
                        Status::NotLocalised,
                        "a fixed container needs a guess to stand at".to_string(),
                    );
                }
            }
        } else {
            match self.localise_scan(&points, viewpoint) {
                Ok(f) => f,
                Err((status, message)) => {
                    out.localise_s = t0.elapsed().as_secs_f64();
                    return fail(out, status, message);
                }
            }
        };
        let mut fit = fit;
        // The front faces the sensor; unknown sensor: the robot at the world origin (the
        // cell convention: the container's front faces the robot).
        let front_reference = sensor.or(self.viewpoint).unwrap_or_else(Point3::origin);
        fit.pose = self.resolve_symmetry(&fit.pose, front_reference);
        out.localise_s = t0.elapsed().as_secs_f64();
        out.vision_pose = Some(fit.pose);
        out.container_pose = Some(fit.pose * self.cell_in_vision);
        out.rms = fit.rms;
        out.inlier_fraction = fit.inlier_fraction;
        let volume = ClipVolume::new(&self.container, fit.pose);
        let clipped = volume.clip(&points, self.container.empty.min_points);
        out.clipped_total = clipped.points.len();
        out.content_points = clipped.content_points;
        out.clipped = thin(&clipped.points, self.max_clipped_points);
        if clipped.empty {
            return fail(
                out,
                Status::EmptyContainer,
                format!(
                    "{} points above the floor inside the container, {} needed",
                    clipped.content_points, self.container.empty.min_points
                ),
            );
        }
        // The grasp search sees only the contents: no grasps on the container floor.
        let content: Vec<Point3<f32>> = clipped
            .indices
            .iter()
            .map(|&i| points[i])
            .filter(|p| {
                let l = fit.pose.inverse_transform_point(&p.cast::<f64>());
                l.z >= volume.content_height
            })
            .collect();
        out.compute_s = t0.elapsed().as_secs_f64();
        (
            out,
            Some(LocatedScan {
                content,
                viewpoint,
                pose: fit.pose,
            }),
        )
    }

    /// A top-open container looks the same turned by 180° about the vertical through its
    /// centre: the scan cannot tell its front from its back. Of the two poses this picks
    /// the one nearest to the guess in yaw, or without a guess the one whose front faces
    /// `front_reference` (the sensor, which sees the container from the robot's side as in
    /// the reference cell, or the robot itself). Front-open containers are returned
    /// unchanged.
    pub fn resolve_symmetry(
        &self,
        pose: &Isometry3<f64>,
        front_reference: Point3<f64>,
    ) -> Isometry3<f64> {
        if self.container.open_side != OpenSide::Top {
            return *pose;
        }
        let flip = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, self.container.depth(), 0.0),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        );
        let flipped = pose * flip;
        let depth_axis = |p: &Isometry3<f64>| {
            let y = p.rotation * Vector3::y();
            Vector3::new(y.x, y.y, 0.0)
        };
        let keep = match &self.guess {
            Some(g) => {
                depth_axis(pose).dot(&depth_axis(g)) >= depth_axis(&flipped).dot(&depth_axis(g))
            }
            None => {
                // Into the container (front to back) should point away from the viewpoint.
                let centre = pose * Point3::new(0.0, self.container.depth() / 2.0, 0.0);
                let away = centre - front_reference;
                depth_axis(pose).dot(&Vector3::new(away.x, away.y, 0.0)) >= 0.0
            }
        };
        if keep { *pose } else { flipped }
    }

    /// True if the world point `p` lies within `guess_radius` of the container's outer
    /// box at the guessed pose `g`.
    fn near_guess(&self, g: &Isometry3<f64>, p: &Point3<f32>) -> bool {
        let c = &self.container;
        let r = self.localise.guess_radius + c.frame.width.max(c.wall_thickness);
        let l = g.inverse_transform_point(&p.cast::<f64>());
        let (w2, d, h) = (c.width() / 2.0, c.depth(), c.height());
        let (y0, y1) = match c.open_side {
            OpenSide::Top => (-r, d + r),
            OpenSide::Front => (-c.frame.depth - r, d + r),
        };
        l.x.abs() <= w2 + r
            && l.y >= y0
            && l.y <= y1
            && l.z >= -c.base_depth() - r
            && l.z <= h + c.frame.width + r
    }

    /// The suction search on the content points (full resolution, their own normals) of a
    /// container localised at `pose`; returns candidates (best first, at most
    /// `max_candidates`), fits tried and fits accepted.
    pub fn search_grasps(
        &self,
        content: &[Point3<f32>],
        viewpoint: Point3<f64>,
        pose: &Isometry3<f64>,
        seed: u64,
    ) -> Result<(Vec<SuctionCandidate>, usize, usize), VisionError> {
        let cloud = CloudIndex::new_named(content, "contents")?.with_normals(
            self.normal_neighbours,
            Some(viewpoint),
            self.threads,
        );
        let approach = match self.container.open_side {
            OpenSide::Top => Approach::Direction((pose.rotation * -Vector3::z()).into()),
            OpenSide::Front => Approach::Direction((pose.rotation * Vector3::y()).into()),
        };
        let mut gripper = self.gripper.clone();
        gripper.search.threads = self.threads;
        if self.adapt_to_scan
            && let Some(q) = estimate_scan_quality(&cloud, 400)
        {
            gripper.acceptance = adapt_acceptance(&gripper.acceptance, &q);
            tracing::debug!(
                spacing_mm = q.spacing * 1e3,
                spacing_far_mm = q.spacing_far * 1e3,
                noise_mm = q.noise * 1e3,
                "scan quality"
            );
        }
        let (mut candidates, stats) = find_suction_grasps(&cloud, &gripper, &approach, seed)?;
        candidates.truncate(self.max_candidates);
        Ok((candidates, stats.fits, stats.accepted))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::container::{CellContainer, VisionExtras};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn reference_pipeline() -> VisionPipeline {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/cells/reference-cell.ron"
        );
        let cell =
            CellContainer::load(std::path::Path::new(path), &VisionExtras::default()).unwrap();
        VisionPipeline::new(cell.config.clone(), Some(cell.nominal_vision_pose()))
            .with_cell_frame(cell.vision_in_cell)
    }

    /// A horizontal grid with `spacing` and Gaussian-ish noise `sigma` along z.
    fn noisy_plane(spacing: f64, sigma: f64, n: usize) -> Vec<Point3<f32>> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        (0..n * n)
            .map(|i| {
                // Sum of 12 uniforms - 6: unit variance.
                let g: f64 = (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0;
                Point3::new(
                    (i % n) as f64 * spacing,
                    (i / n) as f64 * spacing,
                    0.5 + sigma * g,
                )
                .cast()
            })
            .collect()
    }

    #[test]
    fn voxel_centroids_average_each_cube_and_thin_keeps_the_limit() {
        let pts = [
            Point3::new(0.001f32, 0.001, 0.001),
            Point3::new(0.003, 0.003, 0.003),
            Point3::new(0.021, 0.0, 0.0),
        ];
        let v = voxel_centroids(&pts, 0.01);
        assert_eq!(v.len(), 2);
        assert!((v[0] - Point3::new(0.002, 0.002, 0.002)).norm() < 1e-6);
        assert_eq!(voxel_centroids(&pts, 0.0).len(), 3);
        let many: Vec<Point3<f32>> = (0..1001).map(|i| Point3::new(i as f32, 0.0, 0.0)).collect();
        let t = thin(&many, 100);
        assert!(t.len() <= 100 && t.len() >= 90, "{}", t.len());
        assert_eq!(thin(&many, 5000).len(), 1001);
    }

    #[test]
    fn scan_quality_measures_spacing_and_noise() {
        let cloud = CloudIndex::new(&noisy_plane(0.005, 0.001, 80)).unwrap();
        let q = estimate_scan_quality(&cloud, 400).unwrap();
        assert!((q.spacing - 0.005).abs() < 1e-4, "{q:?}");
        // A square grid: the 4th neighbour is as near as the 1st.
        assert!((q.spacing_far - 0.005).abs() < 1e-3, "{q:?}");
        assert!((q.noise - 0.001).abs() < 0.0003, "{q:?}");
        // A 4 mm × 9 mm grid (beams × scan lines): the coarser spacing shows.
        let grid: Vec<Point3<f32>> = (0..4000)
            .map(|i| Point3::new((i % 50) as f32 * 0.004, (i / 50) as f32 * 0.009, 0.0))
            .collect();
        let q = estimate_scan_quality(&CloudIndex::new(&grid).unwrap(), 400).unwrap();
        assert!((q.spacing - 0.004).abs() < 1e-4, "{q:?}");
        assert!((q.spacing_far - 0.009).abs() < 1e-3, "{q:?}");
        assert!(q.noise < 1e-6, "{q:?}");
    }

    #[test]
    fn acceptance_is_only_ever_relaxed() {
        let acc = SuctionGripper::cup_60().acceptance;
        let clean = ScanQuality {
            spacing: 0.002,
            spacing_far: 0.004,
            noise: 0.0002,
        };
        assert_eq!(
            adapt_acceptance(&acc, &clean),
            acc,
            "a clean dense scan changes nothing"
        );
        let noisy = ScanQuality {
            spacing: 0.004,
            spacing_far: 0.009,
            noise: 0.005,
        };
        let a = adapt_acceptance(&acc, &noisy);
        assert!((a.max_plane_error - (1.5f64 * 0.005).powi(2)).abs() < 1e-12);
        assert!((a.coverage_plane_distance - 0.0125).abs() < 1e-12);
        assert!(a.max_fitting_error >= acc.max_fitting_error);
        assert_eq!(a.min_coverage, acc.min_coverage);
        // A coarse scan: the coverage distance grows, and the margin with it.
        let coarse = ScanQuality {
            spacing_far: 0.025,
            ..noisy
        };
        let a = adapt_acceptance(&acc, &coarse);
        assert!((a.coverage_distance - 0.015).abs() < 1e-12);
        let grown = a.coverage_distance - acc.coverage_distance;
        assert!((a.edge_margin - (acc.edge_margin + grown)).abs() < 1e-12);
    }

    #[test]
    fn bad_clouds_are_statuses_not_panics() {
        let p = reference_pipeline();
        assert_eq!(p.process(&[], None, 1).status, Status::BadCloud);
        let nan = vec![Point3::new(f32::NAN, 0.0, 0.0); 1000];
        let o = p.process(&nan, None, 1);
        assert_eq!(o.status, Status::BadCloud);
        assert_eq!(o.dropped, 1000);
        let line: Vec<Point3<f32>> = (0..1000)
            .map(|i| Point3::new(1.5 + i as f32 * 1e-3, 0.0, 0.5))
            .collect();
        let o = p.process(&line, None, 1);
        assert_eq!(o.status, Status::BadCloud, "{:?}", o.message);
        assert!(o.message.unwrap().contains("line") || o.candidates.is_empty());
        // A bare floor: points, but no container.
        let floor: Vec<Point3<f32>> = noisy_plane(0.02, 0.001, 100)
            .iter()
            .map(|q| Point3::new(q.x + 1.0, q.y - 1.0, 0.0))
            .collect();
        let o = p.process(&floor, None, 1);
        assert_eq!(o.status, Status::NotLocalised, "{:?}", o.message);
        assert!(o.container_pose.is_none() && o.candidates.is_empty());
    }

    #[test]
    fn the_180_degree_twin_of_a_top_open_container_is_resolved() {
        let mut p = reference_pipeline();
        let nominal = p.guess.unwrap();
        let flip = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, p.container.depth(), 0.0),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        );
        let twin = nominal * flip;
        // The twin describes the same box: its origin is the far inner wall.
        let far = nominal * Point3::new(0.0, p.container.depth(), 0.0);
        assert!((twin * Point3::origin() - far).norm() < 1e-9);
        let sensor = Point3::new(1.0, 0.0, 2.9);
        let back = p.resolve_symmetry(&twin, sensor);
        assert!(back.rotation.angle_to(&nominal.rotation) < 1e-9);
        assert!((back.translation.vector - nominal.translation.vector).norm() < 1e-9);
        // Without a guess: the front faces the sensor.
        p.guess = None;
        let back = p.resolve_symmetry(&twin, sensor);
        assert!(back.rotation.angle_to(&nominal.rotation) < 1e-9);
        assert_eq!(p.resolve_symmetry(&nominal, sensor), nominal);
    }
}
