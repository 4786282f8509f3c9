//! `kiste bench vision [--seed S] [--quick] [--options FILE.ron] [--cell CELL.ron]
//! [--sensor LASER.ron] [--trial N] [--localise-voxel M] [--synthetic]`: the vision
//! benchmark, printed as JSON.
//!
//! By default the scenes come from the simulated cell (the vision issue's setting): the
//! cell file's container is filled with `parcels` parcels by the scene's physics, scanned by
//! the tilting laser of `--sensor` (its noise set to `noise`, its resolution chosen so the
//! clipped cloud has 10,000–15,000 points), and judged against the scene's ground truth:
//!
//! * suction speed: the reference's plain fits against the fast ones on one clipped scan;
//! * suction precision: accepted fast fits with ≥ 95 % of the disc on one parcel face;
//! * localisation: `localisation_trials` scans of the cell with the container (and its
//!   contents) moved by up to ±0.3 m / ±20°, localised by the `vision` component's pipeline
//!   from a guess up to `max_guess_offset` / `max_guess_yaw` off and with no guess; success
//!   = within 1 mm and 0.05°;
//! * the component's latency: the whole pipeline (localise, clip, grasps) per scan;
//! * degenerate inputs.
//!
//! `--synthetic` runs the library's synthetic benchmark instead ([`bench_vision`]).

use std::path::Path;
use std::time::Instant;

use kiste_scene::{CellDescription, Contents, PoseConfig, Scene};
use kiste_sensors::laser::{LaserTiltConfig, LaserTiltScanner};
use kiste_sensors::sensor::RangeSensorConfig;
use kiste_vision::CloudIndex;
use kiste_vision::bench::{
    BenchOptions, DegenerateCase, Localisation, LocalisationMode, SuctionPrecision, SuctionScene,
    SuctionSpeed, bench_suction_precision, bench_suction_speed, bench_vision, degenerate_cases,
};
use kiste_vision::component::VisionConfig;
use kiste_vision::pipeline::{VisionPipeline, adapt_acceptance, estimate_scan_quality};
use kiste_vision::suction::{SuctionGripper, SuctionSearch};
use kiste_vision::synthetic::Parcel;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::args::Args;

const USAGE: &str = "usage: kiste bench vision [--seed S] [--quick] [--options FILE.ron] \
                     [--cell CELL.ron] [--sensor LASER.ron] [--trial N] [--localise-voxel M] \
                     [--synthetic]";

/// Runs the benchmark; `--quick` is the smoke-test size, `--options` a RON file of
/// `BenchOptions` (missing fields take their defaults), `--seed` overrides the master seed.
pub fn run(args: &[String]) -> i32 {
    let a = match Args::parse(
        "bench vision",
        args,
        &[
            "seed",
            "options",
            "cell",
            "sensor",
            "trial",
            "localise-voxel",
        ],
        &["quick", "synthetic"],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}\n{USAGE}");
            return 2;
        }
    };
    let mut opts = match (a.value("options"), a.flag("quick")) {
        (Some(_), true) => {
            eprintln!("kiste bench vision: give --quick or --options, not both");
            return 2;
        }
        (Some(path), false) => {
            match kiste_vision::config::load_ron::<BenchOptions>(std::path::Path::new(path)) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("kiste bench vision: {e}");
                    return 1;
                }
            }
        }
        (None, true) => BenchOptions::quick(),
        (None, false) => BenchOptions::default(),
    };
    match a.number::<u64>("seed") {
        Ok(Some(s)) => opts.seed = s,
        Ok(None) => {}
        Err(e) => {
            eprintln!("{e}");
            return 2;
        }
    }
    let json = if a.flag("synthetic") {
        if a.value("cell").is_some() || a.value("sensor").is_some() {
            eprintln!("kiste bench vision: --synthetic takes no --cell or --sensor");
            return 2;
        }
        bench_vision(&opts)
            .map_err(|e| e.to_string())
            .and_then(|r| serde_json::to_string_pretty(&r).map_err(|e| e.to_string()))
    } else {
        let cell = a
            .value("cell")
            .unwrap_or("configs/cells/reference-cell.ron");
        let sensor = a
            .value("sensor")
            .unwrap_or("configs/sensors/laser-tilt.ron");
        let trial = match a.number::<usize>("trial") {
            Ok(t) => t,
            Err(e) => {
                eprintln!("{e}");
                return 2;
            }
        };
        let voxel = match a.number::<f64>("localise-voxel") {
            Ok(v) if v.is_none_or(|v| v.is_finite() && (0.0..=0.05).contains(&v)) => v,
            Ok(_) => {
                eprintln!("kiste bench vision: --localise-voxel must lie in 0..=0.05 m");
                return 2;
            }
            Err(e) => {
                eprintln!("{e}");
                return 2;
            }
        };
        bench_cell(Path::new(cell), Path::new(sensor), &opts, trial, voxel)
            .and_then(|r| serde_json::to_string_pretty(&r).map_err(|e| e.to_string()))
    };
    match json {
        Ok(json) => {
            println!("{json}");
            0
        }
        Err(e) => {
            eprintln!("kiste bench vision: {e}");
            1
        }
    }
}

/// The laser as configured for the benchmark.
#[derive(Debug, Clone, Serialize)]
pub struct ScannerInfo {
    /// The sensor file.
    pub file: String,
    /// Rays per scan.
    pub rays: usize,
    /// Beam spacing (degrees).
    pub angle_resolution_deg: f64,
    /// Scan lines.
    pub tilt_steps: usize,
    /// Range noise σ (m).
    pub noise_m: f64,
}

/// One generated scene.
#[derive(Debug, Clone, Serialize)]
pub struct SceneInfo {
    /// Generator seed.
    pub seed: u64,
    /// Parcels left in the container after settling.
    pub parcels: usize,
    /// Physics settling time (ms).
    pub generate_ms: f64,
    /// Scan points.
    pub scan_points: usize,
    /// Points inside the container at the true pose (the grasp search's cloud).
    pub clipped_points: usize,
    /// Estimated spacing / noise of the clipped cloud (mm).
    pub spacing_mm: f64,
    /// Estimated noise of the clipped cloud (mm).
    pub noise_mm: f64,
}

/// The `vision` component's pipeline per scan.
#[derive(Debug, Clone, Serialize)]
pub struct ComponentLatency {
    /// Scans processed.
    pub runs: usize,
    /// Median time of the whole pipeline (ms).
    pub median_ms: f64,
    /// Slowest (ms).
    pub max_ms: f64,
    /// Median localisation time, scan index and normals included (ms).
    pub localise_median_ms: f64,
    /// Median grasp search time, contents' index and normals included (ms).
    pub grasp_median_ms: f64,
    /// Grasp fits per scan.
    pub tries: usize,
    /// Mean candidates per scan.
    pub mean_candidates: f64,
    /// Share of candidates with ≥ 95 % of the disc on one parcel face.
    pub candidate_precision: f64,
}

/// Requirements of the vision issue, on cell scenes.
#[derive(Debug, Clone, Serialize)]
pub struct CellRequirements {
    /// The clipped clouds have 10,000–15,000 points.
    pub clipped_10k_15k: bool,
    /// Fast suction fits ≥ 10× faster than the reference method.
    pub suction_speedup_10x: bool,
    /// ≥ 98 % of accepted suction grasps on one face.
    pub suction_precision_98: bool,
    /// ≥ 99 % of localisations within 1 mm / 0.05°, with and without guess.
    pub localisation_99: bool,
    /// Every degenerate input handled.
    pub degenerate_inputs: bool,
}

/// All results of [`bench_cell`].
#[derive(Debug, Clone, Serialize)]
pub struct CellBench {
    /// "cell".
    pub source: &'static str,
    /// The cell file.
    pub cell: String,
    /// The options used.
    pub options: BenchOptions,
    /// The scanner.
    pub scanner: ScannerInfo,
    /// The component's localisation voxel used (m).
    pub localise_voxel: f64,
    /// The suction scenes.
    pub scenes: Vec<SceneInfo>,
    /// Suction speed table (first scene).
    pub suction_speed: SuctionSpeed,
    /// Suction precision (all scenes).
    pub suction_precision: SuctionPrecision,
    /// Localisation.
    pub localisation: Localisation,
    /// The component's pipeline per scan.
    pub component: ComponentLatency,
    /// Degenerate inputs.
    pub degenerate: Vec<DegenerateCase>,
    /// Summary.
    pub requirements: CellRequirements,
}

/// A small seeded generator (splitmix64) for the trial poses: deterministic for a seed,
/// independent of the `rand` crate's versions.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// The laser of `path` with the benchmark's noise and 400 scan lines (the reference laser's
/// 0.25° beams × 400 lines put 11–15k points of 20 parcels into the container, the issue's
/// 10,000–15,000).
fn bench_laser(path: &Path, noise: f64, seed: u64) -> Result<LaserTiltConfig, String> {
    let config = RangeSensorConfig::load(path).map_err(|e| e.to_string())?;
    let RangeSensorConfig::LaserTilt(mut laser) = config else {
        return Err(format!(
            "{}: the benchmark needs a LaserTilt sensor",
            path.display()
        ));
    };
    laser.range_noise_sigma = noise;
    laser.tilt_steps = 400;
    laser.seed = seed;
    laser.validate().map_err(|e| e.to_string())?;
    Ok(laser)
}

/// `desc` with the container and every parcel moved rigidly by `d` (world frame).
fn moved(desc: &CellDescription, d: &Isometry3<f64>) -> Result<CellDescription, String> {
    let mut out = desc.clone();
    let c = desc
        .container
        .pose
        .to_isometry("container.pose")
        .map_err(|e| e.to_string())?;
    out.container.pose = PoseConfig::from_isometry(&(d * c));
    if let Contents::Parcels(list) = &mut out.contents {
        for p in list.iter_mut() {
            let pose = p.pose.to_isometry("parcel").map_err(|e| e.to_string())?;
            p.pose = PoseConfig::from_isometry(&(d * pose));
        }
    }
    Ok(out)
}

/// The parcels of a scene in the vision library's ground-truth form.
fn truth_parcels(scene: &Scene) -> Vec<Parcel> {
    scene
        .parcels()
        .iter()
        .map(|p| Parcel {
            pose: p.pose,
            size: p.size,
        })
        .collect()
}

/// Runs the benchmark on scenes of the cell `cell_path` (see module docs).
///
/// `only_trial`: run just that localisation trial (its failure list then reports it either
/// way), to look at one trial of a full run again. `localise_voxel` overrides the
/// component's thinning of the localisation cloud (latency against accuracy).
pub fn bench_cell(
    cell_path: &Path,
    sensor_path: &Path,
    opts: &BenchOptions,
    only_trial: Option<usize>,
    localise_voxel: Option<f64>,
) -> Result<CellBench, String> {
    let base = CellDescription::load(cell_path).map_err(|e| e.to_string())?;
    let laser_config = bench_laser(sensor_path, opts.noise, opts.seed)?;
    let mut laser = LaserTiltScanner::new(laser_config.clone()).map_err(|e| e.to_string())?;
    let sensor_origin =
        Point3::from(laser_config.mount.xyz) + Vector3::from(laser_config.sensor_offset);
    let defaults = VisionConfig::default();
    let vision = VisionConfig {
        cell: Some(cell_path.display().to_string()),
        threads: opts.threads,
        localise_voxel: localise_voxel.unwrap_or(defaults.localise_voxel),
        ..defaults
    };
    let pipeline = vision
        .build()
        .map_err(|e| format!("{}: {}", e.field, e.message))?;
    let gripper = SuctionGripper {
        search: SuctionSearch {
            guesses: opts.suction_fits,
            threads: opts.threads,
            ..pipeline.gripper.search
        },
        ..pipeline.gripper.clone()
    };

    // Suction scenes: settled by the scene's physics, scanned, clipped at the true pose.
    let mut infos = Vec::new();
    let mut settled: Vec<CellDescription> = Vec::new();
    let mut suction_scenes: Vec<SuctionScene> = Vec::new();
    let mut scans: Vec<(Vec<Point3<f32>>, Vec<Parcel>)> = Vec::new();
    for k in 0..opts.suction_scenes.max(1) as u64 {
        let mut desc = base.clone();
        let seed = opts.seed.wrapping_mul(1000) + k;
        match &mut desc.contents {
            Contents::Generate(g) => {
                g.count = opts.parcels;
                g.seed = seed;
            }
            Contents::Parcels(_) => {
                return Err(format!(
                    "{}: the benchmark fills the container itself; give a cell with \
                     `contents: Generate(..)`",
                    cell_path.display()
                ));
            }
        }
        let t = Instant::now();
        let scene = kiste_scene::generate(&desc).map_err(|e| e.to_string())?;
        let generate_ms = ms(t);
        let cloud = laser.scan(&scene).map_err(|e| e.to_string())?;
        let truth_vision = scene.container().pose * pipeline.cell_in_vision.inverse();
        let (outcome, located) = {
            let mut p = pipeline.clone();
            p.guess = Some(truth_vision);
            p.locate(&cloud.points, Some(sensor_origin))
        };
        let located = located.ok_or_else(|| {
            format!(
                "scene {k}: the true pose did not give contents: {:?} {}",
                outcome.status,
                outcome.message.clone().unwrap_or_default()
            )
        })?;
        let content = located.content;
        let quality = CloudIndex::new(&content)
            .ok()
            .and_then(|c| estimate_scan_quality(&c, 400));
        infos.push(SceneInfo {
            seed,
            parcels: scene.parcels().len(),
            generate_ms,
            scan_points: cloud.points.len(),
            clipped_points: content.len(),
            spacing_mm: quality.map_or(0.0, |q| q.spacing * 1e3),
            noise_mm: quality.map_or(0.0, |q| q.noise * 1e3),
        });
        let parcels = truth_parcels(&scene);
        suction_scenes.push(SuctionScene {
            parcels: parcels.clone(),
            cloud: content,
            sensor_origin,
        });
        scans.push((cloud.points, parcels));
        settled.push(scene.to_description());
    }
    // The acceptance the component applies to such scans.
    let mut gripper = gripper;
    if pipeline.adapt_to_scan
        && let Some(q) = CloudIndex::new(&suction_scenes[0].cloud)
            .ok()
            .and_then(|c| estimate_scan_quality(&c, 400))
    {
        gripper.acceptance = adapt_acceptance(&gripper.acceptance, &q);
    }
    let bench_opts = BenchOptions {
        threads: opts.threads,
        ..opts.clone()
    };
    let suction_speed = bench_suction_speed(&suction_scenes[0], &gripper, &bench_opts)
        .map_err(|e| e.to_string())?;
    let suction_precision = bench_suction_precision(&suction_scenes, &gripper, &bench_opts)
        .map_err(|e| e.to_string())?;

    // The component's whole pipeline on each scan.
    let disc = kiste_vision::suction::SuctionModel::new(&gripper).full;
    let (mut total, mut loc, mut grasp) = (Vec::new(), Vec::new(), Vec::new());
    let (mut cands, mut precise) = (0usize, 0usize);
    for (k, (points, parcels)) in scans.iter().enumerate() {
        let o = pipeline.process(points, Some(sensor_origin), k as u64 + 1);
        total.push(o.compute_s * 1e3);
        loc.push(o.localise_s * 1e3);
        grasp.push(o.grasp_s * 1e3);
        cands += o.candidates.len();
        precise += o
            .candidates
            .iter()
            .filter(|c| {
                kiste_vision::bench::share_on_one_face(&c.pose, &disc, parcels, opts.face_tolerance)
                    >= 0.95
            })
            .count();
    }
    let component = ComponentLatency {
        runs: total.len(),
        max_ms: total.iter().copied().fold(0.0, f64::max),
        median_ms: median(&mut total),
        localise_median_ms: median(&mut loc),
        grasp_median_ms: median(&mut grasp),
        tries: pipeline.gripper.search.guesses,
        mean_candidates: cands as f64 / scans.len().max(1) as f64,
        candidate_precision: precise as f64 / cands.max(1) as f64,
    };

    let localisation = bench_cell_localisation(
        &settled,
        &pipeline,
        &mut laser,
        sensor_origin,
        opts,
        only_trial,
    )?;
    let degenerate = degenerate_cases();
    let requirements = CellRequirements {
        clipped_10k_15k: infos
            .iter()
            .all(|s| (10_000..=15_000).contains(&s.clipped_points)),
        suction_speedup_10x: suction_speed.speedup >= 10.0,
        suction_precision_98: suction_precision.precision >= 0.98,
        localisation_99: localisation.with_guess.success_rate >= 0.99
            && localisation.without_guess.success_rate >= 0.99,
        degenerate_inputs: degenerate.iter().all(|d| d.ok),
    };
    Ok(CellBench {
        source: "cell",
        cell: cell_path.display().to_string(),
        options: opts.clone(),
        localise_voxel: pipeline.localise_voxel,
        scanner: ScannerInfo {
            file: sensor_path.display().to_string(),
            rays: laser.ray_count(),
            angle_resolution_deg: laser_config.scan.angle_resolution.to_degrees(),
            tilt_steps: laser_config.tilt_steps,
            noise_m: laser_config.range_noise_sigma,
        },
        scenes: infos,
        suction_speed,
        suction_precision,
        localisation,
        component,
        degenerate,
        requirements,
    })
}

/// Errors (mm, degrees) of `pose` against `truth`.
fn pose_error(pose: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    (
        (pose.translation.vector - truth.translation.vector).norm() * 1e3,
        pose.rotation.angle_to(&truth.rotation).to_degrees(),
    )
}

fn summary(
    mut times: Vec<f64>,
    errors: &[(f64, f64)],
    failures: usize,
    failed: Vec<String>,
) -> LocalisationMode {
    let trials = errors.len();
    let successes = errors
        .iter()
        .filter(|(t, r)| *t <= 1.0 && *r <= 0.05)
        .count();
    let returned = || errors.iter().filter(|e| e.0.is_finite());
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    let max = times.iter().copied().fold(0.0, f64::max);
    LocalisationMode {
        trials,
        successes,
        success_rate: successes as f64 / trials.max(1) as f64,
        failures,
        mean_ms: mean,
        median_ms: median(&mut times),
        max_ms: max,
        worst_translation_mm: returned().map(|e| e.0).fold(0.0, f64::max),
        worst_rotation_deg: returned().map(|e| e.1).fold(0.0, f64::max),
        failed,
    }
}

/// Localisation trials on the settled scenes moved by up to ±0.3 m / ±20° (yaw about the
/// container's centre), each localised from a guess and without one.
fn bench_cell_localisation(
    settled: &[CellDescription],
    pipeline: &VisionPipeline,
    laser: &mut LaserTiltScanner,
    sensor_origin: Point3<f64>,
    opts: &BenchOptions,
    only: Option<usize>,
) -> Result<Localisation, String> {
    let n = opts.localisation_trials;
    let (mut tg, mut tn) = (Vec::new(), Vec::new());
    let (mut eg, mut en) = (Vec::new(), Vec::new());
    let (mut fg, mut fn_) = (0, 0);
    let (mut why_g, mut why_n) = (Vec::new(), Vec::new());
    let (mut scan_pts, mut clip_pts) = (0usize, 0usize);
    let trials: Vec<usize> = match only {
        Some(t) => vec![t],
        None => (0..n).collect(),
    };
    for &trial in &trials {
        // Each trial's poses depend only on (seed, trial): `--trial N` repeats one.
        let mut rng = SplitMix(
            (opts.seed ^ 0x10ca1)
                .wrapping_mul(0x9e37_79b9_7f4a_7c15)
                .wrapping_add(trial as u64),
        );
        let desc = &settled[trial % settled.len()];
        let nominal = desc
            .container
            .pose
            .to_isometry("container.pose")
            .map_err(|e| e.to_string())?;
        let centre = nominal * Point3::new(0.0, 0.0, desc.container.inner_size[2] / 2.0);
        let yaw = rng.range(-20.0, 20.0).to_radians();
        let shift = Vector3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 0.0);
        let d = Translation3::from(centre.coords + shift)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
            * Translation3::from(-centre.coords);
        let moved_desc = moved(desc, &d)?;
        let scene = Scene::load(&moved_desc).map_err(|e| e.to_string())?;
        let cloud = laser.scan(&scene).map_err(|e| e.to_string())?;
        scan_pts += cloud.points.len();
        let truth = scene.container().pose;
        let offset = loop {
            let v = Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            if v.norm() <= 1.0 {
                break v * opts.max_guess_offset;
            }
        };
        let yaw_err = rng.range(-opts.max_guess_yaw, opts.max_guess_yaw);
        let guess_cell = Isometry3::from_parts(
            Translation3::from(truth.translation.vector + offset),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_err) * truth.rotation,
        );
        for (with_guess, times, errors, fails, why) in [
            (true, &mut tg, &mut eg, &mut fg, &mut why_g),
            (false, &mut tn, &mut en, &mut fn_, &mut why_n),
        ] {
            let mut p = pipeline.clone();
            p.guess = with_guess.then(|| guess_cell * pipeline.cell_in_vision.inverse());
            let (o, _) = p.locate(&cloud.points, Some(sensor_origin));
            times.push(o.localise_s * 1e3);
            match o.container_pose {
                Some(pose) => {
                    let e = pose_error(&pose, &truth);
                    if with_guess {
                        clip_pts += o.clipped_total;
                    }
                    if !(e.0 <= 1.0 && e.1 <= 0.05) || only.is_some() {
                        why.push(format!(
                            "trial {trial}: off by {:.2} mm / {:.3}°, {:.1} % of the rim \
                             explained (container yaw {:.1}°, shift {:.0} mm; guess {:.0} mm / \
                             {:.1}° off)",
                            e.0,
                            e.1,
                            o.inlier_fraction * 100.0,
                            yaw.to_degrees(),
                            shift.norm() * 1e3,
                            offset.norm() * 1e3,
                            yaw_err.to_degrees()
                        ));
                    }
                    errors.push(e);
                }
                None => {
                    *fails += 1;
                    why.push(format!(
                        "trial {trial}: {:?}: {}",
                        o.status,
                        o.message.unwrap_or_default()
                    ));
                    errors.push((f64::INFINITY, f64::INFINITY));
                }
            }
        }
    }
    Ok(Localisation {
        with_guess: summary(tg, &eg, fg, why_g),
        without_guess: summary(tn, &en, fn_, why_n),
        mean_index_ms: 0.0,
        mean_scan_points: scan_pts as f64 / trials.len().max(1) as f64,
        mean_clipped_points: clip_pts as f64 / trials.len().max(1) as f64,
    })
}
