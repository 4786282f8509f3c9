//! Container localisation: a coarse global initialisation from the dominant planes of the
//! scan, then ICP of the frame model (reference section 4.2, Table 4.5).
//!
//! The reference fits the frame model by ICP from an initial guess and reports local
//! minima already for guesses 50 mm / 5° off. Here the guess only narrows the search:
//!
//! 1. Yaw: the azimuths of the scan's near-horizontal normals, folded modulo 90°, peak at
//!    the container's wall directions (the walls are vertical; the container stands
//!    upright, so only yaw is searched globally — ICP refines all six degrees of freedom).
//! 2. Opening plane: for each of the four yaw candidates, the scan points whose normals
//!    match the opening's outward normal are histogrammed along it; each peak is a
//!    candidate opening plane.
//! 3. In-plane position: the points in that plane are histogrammed along the two in-plane
//!    axes and correlated with the same projections of the model's opening face.
//! 4. Every hypothesis (plus the guess itself, if any) is refined by coarse-to-fine
//!    point-to-plane ICP with distance, trimming and normal rejection; the one that
//!    explains the most model points wins.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{ContainerConfig, ContainerModel, OpenSide};
use crate::cloud::CloudIndex;
use crate::error::VisionError;
use crate::icp::{IcpParams, IcpResult, Metric, Rejection, icp_staged};

/// Parameters of [`localise`]; `Default` is tuned for scans with ~1 mm noise and
/// ~10 mm point spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocaliseParams {
    /// The fine ICP stages use every `model_step`-th model point.
    pub model_step: usize,
    /// The coarse stages use every `coarse_model_step`-th model point.
    pub coarse_model_step: usize,
    /// Coarse-to-fine ICP stages.
    pub stages: Vec<IcpParams>,
    /// The first `coarse_stages` stages run on every hypothesis; only the
    /// `refine_best` best of them (by explained model points) run the rest.
    pub coarse_stages: usize,
    /// How many hypotheses survive the coarse stages.
    pub refine_best: usize,
    /// Before any ICP, hypotheses are pre-scored (explained coarse-model points with
    /// `prescore_distance`); only the best `icp_hypotheses` (and the guess) run ICP.
    pub icp_hypotheses: usize,
    /// Distance for the pre-score (m); the plane tolerance is half of it.
    pub prescore_distance: f64,
    /// Points whose normal is within this angle of a direction vote for it (radians).
    pub normal_tolerance: f64,
    /// Half thickness of the band around a candidate opening plane (m).
    pub plane_band: f64,
    /// Histogram bin size for plane and in-plane searches (m).
    pub bin: f64,
    /// Opening-plane peaks tried per yaw candidate.
    pub plane_candidates: usize,
    /// In-plane correlation maxima kept per axis (hypotheses per plane: its square).
    pub shift_candidates: usize,
    /// With a guess: only scan points within this distance of the guessed container
    /// are used by the initialisation, and hypotheses farther than this are dropped (m).
    pub guess_radius: f64,
    /// With a guess: hypotheses whose yaw differs more than this are dropped (radians).
    pub guess_max_yaw_error: f64,
    /// A model point is explained if a scan point lies within this distance (m) ...
    pub inlier_distance: f64,
    /// ... and within this distance of the point's tangent plane (m).
    pub inlier_plane_distance: f64,
    /// Fail if the best hypothesis explains fewer model points than this share.
    pub min_inlier_fraction: f64,
    /// Coarse scans: the inlier distance, the pre-score distance and every ICP stage's
    /// rejection distance are raised to at least this multiple of the scan's point
    /// spacing (median nearest-neighbour distance), and the plane tolerance to a third of
    /// the raised inlier distance; 0 keeps the configured values whatever the scan.
    pub spacing_factor: f64,
    /// Threads for evaluating hypotheses (0 = all cores).
    pub threads: usize,
}

impl Default for LocaliseParams {
    fn default() -> Self {
        let stage = |max_distance: f64, keep_fraction: f64, max_iterations: usize| IcpParams {
            max_iterations,
            epsilon: 0.0,
            min_translation_step: 2e-6,
            min_rotation_step: 2e-6,
            metric: Metric::PointToPlane { point_weight: 0.05 },
            rejection: Rejection {
                max_distance,
                keep_fraction,
            },
            min_correspondences: 30,
            max_normal_angle: 35f64.to_radians(),
        };
        LocaliseParams {
            model_step: 2,
            coarse_model_step: 6,
            coarse_stages: 2,
            refine_best: 2,
            icp_hypotheses: 3,
            prescore_distance: 0.03,
            stages: vec![
                stage(0.15, 0.8, 12),
                stage(0.05, 0.85, 12),
                stage(0.02, 0.9, 15),
                stage(0.008, 0.95, 30),
            ],
            normal_tolerance: 20f64.to_radians(),
            plane_band: 0.015,
            bin: 0.01,
            plane_candidates: 3,
            shift_candidates: 2,
            guess_radius: 0.45,
            guess_max_yaw_error: 30f64.to_radians(),
            inlier_distance: 0.012,
            inlier_plane_distance: 0.004,
            min_inlier_fraction: 0.3,
            spacing_factor: 1.5,
            threads: 0,
        }
    }
}

/// A localised container.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContainerFit {
    /// World pose of the container frame.
    pub pose: Isometry3<f64>,
    /// Root mean square distance of the used correspondences in the last ICP stage (m).
    pub rms: f64,
    /// Share of (all) model points explained by the scan at `pose`.
    pub inlier_fraction: f64,
    /// ICP iterations of the winning hypothesis (all stages).
    pub iterations: usize,
    /// Number of hypotheses refined.
    pub hypotheses: usize,
}

/// Yaw (rotation about world z) of a pose's x axis.
pub(crate) fn yaw_of(pose: &Isometry3<f64>) -> f64 {
    let x = pose.rotation * Vector3::x();
    x.y.atan2(x.x)
}

fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = a % two_pi;
    if a > std::f64::consts::PI {
        a -= two_pi;
    } else if a < -std::f64::consts::PI {
        a += two_pi;
    }
    a
}

/// Dominant wall direction (radians, in [0, π/2)) from the near-horizontal normals.
fn dominant_yaw(scan: &CloudIndex, use_point: &[bool], tolerance: f64) -> Option<f64> {
    const BINS: usize = 90;
    let mut hist = [0.0f64; BINS];
    let normals = scan.normals()?;
    let max_nz = tolerance.sin();
    for (i, n) in normals.iter().enumerate() {
        if !use_point[i] || n.norm_squared() < 0.5 || n.z.abs() > max_nz as f32 {
            continue;
        }
        let phi = (n.y as f64)
            .atan2(n.x as f64)
            .rem_euclid(std::f64::consts::FRAC_PI_2);
        let b = ((phi / std::f64::consts::FRAC_PI_2) * BINS as f64) as usize % BINS;
        hist[b] += 1.0;
    }
    let smooth: Vec<f64> = (0..BINS)
        .map(|b| hist[(b + BINS - 1) % BINS] + 2.0 * hist[b] + hist[(b + 1) % BINS])
        .collect();
    let (best, &peak) = smooth
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    if peak <= 0.0 {
        return None;
    }
    // Parabolic interpolation around the peak.
    let l = smooth[(best + BINS - 1) % BINS];
    let r = smooth[(best + 1) % BINS];
    let denom = l - 2.0 * peak + r;
    let offset = if denom.abs() > 1e-12 {
        (0.5 * (l - r) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some(((best as f64 + 0.5 + offset) / BINS as f64) * std::f64::consts::FRAC_PI_2)
}

/// Peaks of a histogram (local maxima), strongest first, at most `n`, separated by at
/// least `min_gap` bins.
fn histogram_peaks(hist: &[f64], n: usize, min_gap: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..hist.len())
        .filter(|&i| {
            hist[i] > 0.0
                && (i == 0 || hist[i] >= hist[i - 1])
                && (i + 1 == hist.len() || hist[i] >= hist[i + 1])
        })
        .collect();
    idx.sort_by(|&a, &b| hist[b].total_cmp(&hist[a]));
    let mut out: Vec<usize> = Vec::new();
    for i in idx {
        if out.iter().all(|&o| o.abs_diff(i) >= min_gap) {
            out.push(i);
            if out.len() == n {
                break;
            }
        }
    }
    out
}

/// The `n` best shifts `d` (local maxima of Σ H(x) T(x − d), best first, at least a
/// tenth of the template apart), for values projected on one axis: the scan values `scan`
/// and the template values `template` (model frame). Returns the shifts (m).
fn correlate_1d(scan: &[f64], template: &[f64], bin: f64, n: usize) -> Vec<f64> {
    correlate_1d_scores(scan, template, bin, n).unwrap_or_default()
}

fn correlate_1d_scores(scan: &[f64], template: &[f64], bin: f64, n: usize) -> Option<Vec<f64>> {
    let (smin, smax) = min_max(scan)?;
    let (tmin, tmax) = min_max(template)?;
    let nh = ((smax - smin) / bin).ceil() as usize + 1;
    let nt = ((tmax - tmin) / bin).ceil() as usize + 1;
    if nh > 100_000 || nt > 100_000 {
        return None;
    }
    let mut h = vec![0.0f64; nh];
    for v in scan {
        h[((v - smin) / bin) as usize] += 1.0;
    }
    let mut t = vec![0.0f64; nt];
    for v in template {
        t[((v - tmin) / bin) as usize] += 1.0;
    }
    // Zero-mean template: scan points where the model has nothing cost score.
    let mean = t.iter().sum::<f64>() / nt as f64;
    for v in &mut t {
        *v -= mean;
    }
    // Shift k places template bin 0 at scan bin k (k may be negative); outside the
    // scan's range the histogram is zero.
    let lo = -(nt as isize) + 1;
    let hi = nh as isize - 1;
    let scores: Vec<f64> = (lo..=hi)
        .map(|k| {
            t.iter()
                .enumerate()
                .filter_map(|(j, tv)| {
                    let i = k + j as isize;
                    (i >= 0 && (i as usize) < nh).then(|| h[i as usize] * tv)
                })
                .sum()
        })
        .collect();
    let gap = (nt / 10).max(1);
    // template value x maps to scan value x + d: smin + k·bin = tmin + d
    Some(
        histogram_peaks(
            &scores.iter().map(|v| v.max(0.0)).collect::<Vec<_>>(),
            n,
            gap,
        )
        .into_iter()
        .map(|idx| smin + (lo + idx as isize) as f64 * bin - tmin)
        .collect(),
    )
}

fn min_max(v: &[f64]) -> Option<(f64, f64)> {
    let mut it = v.iter().copied().filter(|x| x.is_finite());
    let first = it.next()?;
    Some(it.fold((first, first), |(a, b), x| (a.min(x), b.max(x))))
}

/// Container pose with the given yaw (rotation about world z) and origin.
fn pose_from(yaw: f64, origin: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)),
    )
}

/// Coarse container pose hypotheses from the dominant planes of `scan` (see module docs),
/// best first. `guess` restricts the points used and the hypotheses kept.
///
/// The scan needs normals ([`CloudIndex::with_normals`]).
pub fn global_initialisation(
    scan: &CloudIndex,
    container: &ContainerConfig,
    model: &ContainerModel,
    guess: Option<&Isometry3<f64>>,
    params: &LocaliseParams,
) -> Result<Vec<Isometry3<f64>>, VisionError> {
    let normals = scan.normals().ok_or(VisionError::Degenerate {
        cloud: "scan",
        reason: "no normals (build the index with CloudIndex::with_normals)".into(),
    })?;
    let centre_local = Point3::new(0.0, container.depth() / 2.0, container.height() / 2.0);
    let reach = 0.5
        * (container.width().powi(2) + container.depth().powi(2) + container.height().powi(2))
            .sqrt()
        + container.frame.width
        + params.guess_radius;
    let use_point: Vec<bool> = match guess {
        Some(g) => {
            let c = g * centre_local;
            scan.points()
                .iter()
                .map(|p| (p.cast::<f64>() - c).norm() <= reach)
                .collect()
        }
        None => vec![true; scan.len()],
    };
    let Some(base_yaw) = dominant_yaw(scan, &use_point, params.normal_tolerance) else {
        return Ok(Vec::new());
    };
    let cos_tol = params.normal_tolerance.cos();
    // Model projections of the opening face on the in-plane axes and its plane offset.
    let (axis1_local, axis2_local) = match container.open_side {
        OpenSide::Front => (Vector3::x(), Vector3::z()),
        OpenSide::Top => (Vector3::x(), Vector3::y()),
    };
    let face: Vec<Point3<f64>> = model
        .points
        .iter()
        .zip(&model.opening_face)
        .filter(|(_, f)| **f)
        .map(|(p, _)| *p)
        .collect();
    if face.is_empty() {
        return Err(VisionError::Degenerate {
            cloud: "model",
            reason: "no points on the opening face".into(),
        });
    }
    let t1: Vec<f64> = face.iter().map(|p| p.coords.dot(&axis1_local)).collect();
    let t2: Vec<f64> = face.iter().map(|p| p.coords.dot(&axis2_local)).collect();
    let plane_offset = face
        .iter()
        .map(|p| p.coords.dot(&model.opening_normal))
        .sum::<f64>()
        / face.len() as f64;

    let mut scored: Vec<(f64, Isometry3<f64>)> = Vec::new();
    for k in 0..4 {
        let yaw = wrap_angle(base_yaw + k as f64 * std::f64::consts::FRAC_PI_2);
        if let Some(g) = guess
            && wrap_angle(yaw - yaw_of(g)).abs() > params.guess_max_yaw_error
        {
            continue;
        }
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let n_open = rot * model.opening_normal;
        let a1 = rot * axis1_local;
        let a2 = rot * axis2_local;
        // Points facing like the opening.
        let facing: Vec<usize> = (0..scan.len())
            .filter(|&i| use_point[i] && normals[i].cast::<f64>().dot(&n_open) >= cos_tol)
            .collect();
        if facing.len() < 10 {
            continue;
        }
        let s: Vec<f64> = facing
            .iter()
            .map(|&i| scan.point(i).coords.dot(&n_open))
            .collect();
        let Some((smin, smax)) = min_max(&s) else {
            continue;
        };
        let nb = ((smax - smin) / params.bin).ceil() as usize + 1;
        if nb > 1_000_000 {
            continue;
        }
        let mut hist = vec![0.0; nb];
        for v in &s {
            hist[((v - smin) / params.bin) as usize] += 1.0;
        }
        let gap = ((0.1 / params.bin).ceil() as usize).max(1);
        for peak in histogram_peaks(&hist, params.plane_candidates, gap) {
            // Refine the plane position as the mean of the band.
            let centre = smin + (peak as f64 + 0.5) * params.bin;
            let band: Vec<usize> = facing
                .iter()
                .zip(&s)
                .filter(|(_, v)| (**v - centre).abs() <= params.plane_band)
                .map(|(i, _)| *i)
                .collect();
            if band.len() < 10 {
                continue;
            }
            let plane = band
                .iter()
                .map(|&i| scan.point(i).coords.dot(&n_open))
                .sum::<f64>()
                / band.len() as f64;
            let h1: Vec<f64> = band
                .iter()
                .map(|&i| scan.point(i).coords.dot(&a1))
                .collect();
            let h2: Vec<f64> = band
                .iter()
                .map(|&i| scan.point(i).coords.dot(&a2))
                .collect();
            let shifts1 = correlate_1d(&h1, &t1, params.bin, params.shift_candidates);
            let shifts2 = correlate_1d(&h2, &t2, params.bin, params.shift_candidates);
            for (r1, d1) in shifts1.iter().enumerate() {
                for (r2, d2) in shifts2.iter().enumerate() {
                    let origin = n_open * (plane - plane_offset) + a1 * *d1 + a2 * *d2;
                    let pose = pose_from(yaw, origin);
                    if let Some(g) = guess
                        && (pose.translation.vector - g.translation.vector).norm()
                            > params.guess_radius
                    {
                        continue;
                    }
                    // Ranked by plane support, best shifts first.
                    scored.push((band.len() as f64 / (1 + r1 + r2) as f64, pose));
                }
            }
        }
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    Ok(scored.into_iter().map(|(_, p)| p).collect())
}

/// Share of model points explained by the scan at `pose`.
fn inlier_fraction(
    scan: &CloudIndex,
    model: &ContainerModel,
    pose: &Isometry3<f64>,
    params: &LocaliseParams,
) -> f64 {
    let d2 = params.inlier_distance * params.inlier_distance;
    let hits = model
        .points
        .iter()
        .zip(&model.normals)
        .filter(|(p, n)| {
            let q = pose * *p;
            let Some(nn) = scan.nearest_within(&q, params.inlier_distance) else {
                return false;
            };
            if nn.distance_squared > d2 {
                return false;
            }
            let normal = pose.rotation * *n;
            (scan.point(nn.index) - q).dot(&normal).abs() <= params.inlier_plane_distance
        })
        .count();
    hits as f64 / model.points.len().max(1) as f64
}

/// Median nearest-neighbour distance of (up to 2,000 evenly spread) scan points: the
/// scan's point spacing (m); `None` for fewer than two points.
pub fn scan_spacing(scan: &CloudIndex) -> Option<f64> {
    if scan.len() < 2 {
        return None;
    }
    let step = scan.len().div_ceil(2000).max(1);
    let mut d: Vec<f64> = (0..scan.len())
        .step_by(step)
        .filter_map(|i| {
            scan.nearest_k(&scan.point(i), 2)
                .get(1)
                .map(|n| n.distance_squared.sqrt())
        })
        .filter(|v| v.is_finite())
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    d.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    Some(d[mid])
}

/// `params` with the distances raised for a scan of point spacing `spacing` (see
/// [`LocaliseParams::spacing_factor`]).
pub fn adapted_to_spacing(params: &LocaliseParams, spacing: f64) -> LocaliseParams {
    let mut p = params.clone();
    if !(params.spacing_factor > 0.0 && spacing.is_finite()) {
        return p;
    }
    let d = params.spacing_factor * spacing;
    if d > p.inlier_distance {
        p.inlier_distance = d;
        p.inlier_plane_distance = p.inlier_plane_distance.max(d / 3.0);
    }
    p.prescore_distance = p.prescore_distance.max(2.0 * d);
    for s in &mut p.stages {
        s.rejection.max_distance = s.rejection.max_distance.max(d);
    }
    p
}

/// Localises `container` in `scan`: global initialisation (restricted by `guess`, if
/// given), ICP refinement of every hypothesis, best by explained model points.
///
/// `scan` needs normals. Errors if no hypothesis explains at least
/// `params.min_inlier_fraction` of the model.
pub fn localise(
    scan: &CloudIndex,
    container: &ContainerConfig,
    model: &ContainerModel,
    guess: Option<&Isometry3<f64>>,
    params: &LocaliseParams,
) -> Result<ContainerFit, VisionError> {
    if model.points.len() < 10 {
        return Err(VisionError::TooFewPoints {
            cloud: "model",
            have: model.points.len(),
            need: 10,
        });
    }
    if scan.len() < model.points.len().min(100) {
        return Err(VisionError::TooFewPoints {
            cloud: "scan",
            have: scan.len(),
            need: model.points.len().min(100),
        });
    }
    let adapted = scan_spacing(scan).map(|sp| adapted_to_spacing(params, sp));
    let params = adapted.as_ref().unwrap_or(params);
    let coarse_model = model.subsampled(params.coarse_model_step);
    let mut hypotheses = global_initialisation(scan, container, model, guess, params)?;
    if hypotheses.len() > params.icp_hypotheses {
        let loose = LocaliseParams {
            inlier_distance: params.prescore_distance,
            inlier_plane_distance: params.prescore_distance / 2.0,
            ..params.clone()
        };
        let mut pre: Vec<(f64, Isometry3<f64>)> = hypotheses
            .iter()
            .map(|h| (inlier_fraction(scan, &coarse_model, h, &loose), *h))
            .collect();
        pre.sort_by(|a, b| b.0.total_cmp(&a.0));
        hypotheses = pre
            .into_iter()
            .take(params.icp_hypotheses.max(1))
            .map(|(_, h)| h)
            .collect();
    }
    if let Some(g) = guess {
        hypotheses.push(*g);
    }
    if hypotheses.is_empty() {
        return Err(VisionError::NotFound {
            what: "container",
            reason: "the scan has no dominant planes matching the container".into(),
        });
    }
    let fit_model = model.subsampled(params.model_step);
    let split = params.coarse_stages.min(params.stages.len());
    let (coarse, fine) = params.stages.split_at(split);
    // Coarse stages on every hypothesis, scored on the coarse model.
    let mut coarse_results: Vec<(f64, IcpResult)> =
        crate::parallel::map_chunks(&hypotheses, params.threads, |chunk| {
            chunk
                .iter()
                .filter_map(|h| {
                    let r = icp_staged(
                        &coarse_model.points,
                        Some(&coarse_model.normals),
                        scan,
                        *h,
                        coarse,
                    )
                    .ok()?;
                    Some((inlier_fraction(scan, &coarse_model, &r.pose, params), r))
                })
                .collect()
        });
    coarse_results.sort_by(|a, b| b.0.total_cmp(&a.0));
    coarse_results.truncate(params.refine_best.max(1));
    let results: Vec<(f64, IcpResult)> =
        crate::parallel::map_chunks(&coarse_results, params.threads, |chunk| {
            chunk
                .iter()
                .filter_map(|(_, c)| {
                    let r = icp_staged(
                        &fit_model.points,
                        Some(&fit_model.normals),
                        scan,
                        c.pose,
                        fine,
                    )
                    .ok()?;
                    let r = IcpResult {
                        iterations: r.iterations + c.iterations,
                        ..r
                    };
                    Some((inlier_fraction(scan, model, &r.pose, params), r))
                })
                .collect()
        });
    let n = hypotheses.len();
    let best = results
        .into_iter()
        .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.error.total_cmp(&a.1.error)));
    match best {
        Some((f, r)) if f >= params.min_inlier_fraction => Ok(ContainerFit {
            pose: r.pose,
            rms: r.error.sqrt(),
            inlier_fraction: f,
            iterations: r.iterations,
            hypotheses: n,
        }),
        Some((f, _)) => Err(VisionError::NotFound {
            what: "container",
            reason: format!(
                "best fit explains {:.1} % of the model, {:.1} % needed",
                100.0 * f,
                100.0 * params.min_inlier_fraction
            ),
        }),
        None => Err(VisionError::NotFound {
            what: "container",
            reason: format!("ICP failed from all {n} hypotheses"),
        }),
    }
}
