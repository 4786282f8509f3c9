//! The vision commands: `kiste locate` (container pose in a scan) and `kiste grasps`
//! (suction or two-finger grasp candidates), thin wrappers over the `kiste-vision` library
//! that read PLY/PCD clouds with `kiste-pointcloud-io` and print text or JSON.
//!
//! With `--cell FILE` both run the `vision` component's pipeline
//! ([`kiste_vision::pipeline::VisionPipeline`]) on the cell's container: localisation from the
//! cell's nominal pose (or `--init`, or `--global`), clipping, the empty check, and for
//! `grasps` the search on the contents with acceptance adapted to the scan's noise.

use std::path::Path;
use std::time::Instant;

use kiste_vision::CloudIndex;
use kiste_vision::component::{InitialGuess, VisionConfig};
use kiste_vision::container::{
    CellContainer, ClipVolume, ContainerConfig, LocaliseParams, VisionExtras, localise,
};
use kiste_vision::pipeline::{Status, VisionPipeline};
use kiste_vision::suction::{Approach, SuctionCandidate, SuctionGripper, find_suction_grasps};
use kiste_vision::two_finger::{TwoFingerGripper, TwoFingerResult, find_two_finger_grasps};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use serde_json::{Value, json};

use crate::args::Args;

const LOCATE_USAGE: &str = "kiste locate --cloud SCAN.ply (--cell CELL.ron [--global] | --container FILE.ron \
     | --model FRAME.ply) [--init x,y,z,roll,pitch,yaw] [--sensor x,y,z] [--json] [--clip-out FILE.ply]";
const GRASPS_USAGE: &str = "kiste grasps --cloud CLOUD.ply --gripper FILE.ron [--tries N] [--seed S] \
     [--json] [--cell CELL.ron [--global] | --container FILE.ron] [--init x,y,z,roll,pitch,yaw] \
     [--sensor x,y,z] [--debug-images DIR]";

/// Neighbours used for the PCA normals of a loaded cloud.
const NORMAL_NEIGHBOURS: usize = 12;

fn usage(text: &str) -> i32 {
    eprintln!("usage: {text}");
    2
}

/// Parses `n` comma-separated finite numbers; `what` names the option in errors.
fn parse_numbers(text: &str, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!(
            "{what}: expected {n} comma-separated numbers, got {} in '{text}'",
            parts.len()
        ));
    }
    parts
        .iter()
        .enumerate()
        .map(|(i, p)| match p.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!(
                "{what}: element {} '{p}' is not a finite number",
                i + 1
            )),
        })
        .collect()
}

/// Parses `x,y,z,roll,pitch,yaw` (metres, radians; fixed-axis roll-pitch-yaw).
pub fn parse_pose(text: &str, what: &str) -> Result<Isometry3<f64>, String> {
    let v = parse_numbers(text, 6, what)?;
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_euler_angles(v[3], v[4], v[5]),
    ))
}

/// A pose as JSON: position (m) and quaternion `[x, y, z, w]`.
fn pose_json(pose: &Isometry3<f64>) -> (Value, Value) {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    (json!([t.x, t.y, t.z]), json!([q.x, q.y, q.z, q.w]))
}

/// Loads a PLY/PCD cloud; the error names the file.
fn load_points(path: &str) -> Result<Vec<Point3<f32>>, String> {
    let cloud = kiste_pointcloud_io::load(path).map_err(|e| e.to_string())?;
    if cloud.is_empty() {
        return Err(format!("{path}: the cloud has no finite points"));
    }
    Ok(cloud.points)
}

/// The optional `--sensor x,y,z` viewpoint that orients normals (default: cloud origin).
fn sensor_of(a: &Args) -> Result<Point3<f64>, String> {
    match a.value("sensor") {
        None => Ok(Point3::origin()),
        Some(s) => {
            let v = parse_numbers(s, 3, "--sensor")?;
            Ok(Point3::new(v[0], v[1], v[2]))
        }
    }
}

/// Builds the kd-tree index with normals; errors name the cloud file.
fn index_of(points: &[Point3<f32>], path: &str, sensor: Point3<f64>) -> Result<CloudIndex, String> {
    CloudIndex::new(points)
        .map(|c| c.with_normals(NORMAL_NEIGHBOURS, Some(sensor), 0))
        .map_err(|e| format!("{path}: {e}"))
}

/// Result of a localisation, whichever model was used.
struct Located {
    pose: Isometry3<f64>,
    rms: f64,
    iterations: usize,
    inlier_fraction: Option<f64>,
}

/// Loads a container description; a cell file given by mistake gets a hint to `--cell`.
fn load_container(path: &str) -> Result<ContainerConfig, String> {
    ContainerConfig::load(Path::new(path)).map_err(|e| {
        if CellContainer::load(Path::new(path), &VisionExtras::default()).is_ok() {
            format!("{path} is a cell file, not a container description: give it as --cell {path}")
        } else {
            e.to_string()
        }
    })
}

/// The `vision` component's pipeline for the container of `cell`: guess from `--init`
/// (container pose, cell convention), none with `--global`, else the cell's nominal pose.
fn cell_pipeline(a: &Args, cell: &str, gripper: Option<&str>) -> Result<VisionPipeline, String> {
    let initial_guess = match (a.value("init"), a.flag("global")) {
        (Some(_), true) => return Err("give --init or --global, not both".into()),
        (Some(text), false) => {
            let v = parse_numbers(text, 6, "--init")?;
            InitialGuess::Pose(kiste_scene::PoseConfig {
                xyz: [v[0], v[1], v[2]],
                rpy: Some([v[3], v[4], v[5]]),
                quat: None,
            })
        }
        (None, true) => InitialGuess::Global,
        (None, false) => InitialGuess::CellPose,
    };
    let mut config = VisionConfig {
        cell: Some(cell.to_string()),
        initial_guess,
        ..VisionConfig::default()
    };
    if let Some(g) = gripper {
        config.gripper = g.to_string();
    }
    config.tries = a.number::<usize>("tries")?;
    if config.tries == Some(0) {
        return Err("--tries must be at least 1".into());
    }
    config
        .build()
        .map_err(|e| format!("{}: {}", e.field, e.message))
}

/// The scan's points in the container above its floor, localised by the cell pipeline; a
/// failed stage is an error naming the status.
fn cell_contents(
    pipeline: &VisionPipeline,
    scan: &[Point3<f32>],
    sensor: Option<Point3<f64>>,
    cloud_path: &str,
) -> Result<
    (
        kiste_vision::pipeline::VisionOutcome,
        kiste_vision::pipeline::LocatedScan,
    ),
    String,
> {
    let (outcome, located) = pipeline.locate(scan, sensor);
    match located {
        Some(l) => Ok((outcome, l)),
        None => Err(format!(
            "{cloud_path}: {}: {}",
            status_name(outcome.status),
            outcome.message.unwrap_or_default()
        )),
    }
}

/// The wire name of a pipeline status.
fn status_name(s: Status) -> &'static str {
    kiste_vision::component::wire_status(s).as_str()
}

/// Localises the container of `container_path` in `index` (optionally from `guess`).
fn locate_container(
    index: &CloudIndex,
    container_path: &str,
    guess: Option<&Isometry3<f64>>,
) -> Result<(ContainerConfig, Located), String> {
    let config = load_container(container_path)?;
    let fit = localise(
        index,
        &config,
        &config.frame_model(),
        guess,
        &LocaliseParams::default(),
    )
    .map_err(|e| format!("localisation failed: {e}"))?;
    Ok((
        config,
        Located {
            pose: fit.pose,
            rms: fit.rms,
            iterations: fit.iterations,
            inlier_fraction: Some(fit.inlier_fraction),
        },
    ))
}

/// `kiste locate`: the container pose in a scan, from a container description (global
/// initialisation + ICP, `--init` optional) or a model cloud (ICP from `--init`).
pub fn locate(args: &[String]) -> i32 {
    let a = match Args::parse(
        "locate",
        args,
        &[
            "cloud",
            "cell",
            "container",
            "model",
            "init",
            "sensor",
            "clip-out",
        ],
        &["json", "global"],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return usage(LOCATE_USAGE);
        }
    };
    let Some(cloud_path) = a.value("cloud") else {
        return usage(LOCATE_USAGE);
    };
    if a.optional(0).is_some() {
        return usage(LOCATE_USAGE);
    }
    match run_locate(&a, cloud_path) {
        Ok((text, json)) => {
            if a.flag("json") {
                println!("{json:#}");
            } else {
                print!("{text}");
            }
            0
        }
        Err(e) => {
            eprintln!("kiste locate: {e}");
            1
        }
    }
}

fn run_locate(a: &Args, cloud_path: &str) -> Result<(String, Value), String> {
    if let Some(cell) = a.value("cell") {
        if a.value("container").is_some() || a.value("model").is_some() {
            return Err("give one of --cell, --container or --model".into());
        }
        return run_locate_cell(a, cloud_path, cell);
    }
    if a.flag("global") {
        return Err("--global needs --cell (with --container, leave out --init)".into());
    }
    let guess = a
        .value("init")
        .map(|s| parse_pose(s, "--init"))
        .transpose()?;
    let sensor = sensor_of(a)?;
    let (container, model) = (a.value("container"), a.value("model"));
    if container.is_some() == model.is_some() {
        return Err(
            "give exactly one of --cell CELL.ron, --container FILE.ron or --model FRAME.ply".into(),
        );
    }
    if model.is_some() && a.value("clip-out").is_some() {
        return Err("--clip-out needs --container (the clipping volume comes from it)".into());
    }
    let points = load_points(cloud_path)?;
    let t0 = Instant::now();
    let index = index_of(&points, cloud_path, sensor)?;
    let (located, config) = if let Some(c) = container {
        let (config, l) = locate_container(&index, c, guess.as_ref())?;
        (l, Some(config))
    } else {
        let model_path = model.unwrap_or_default();
        let Some(init) = guess else {
            return Err("--model needs --init x,y,z,roll,pitch,yaw (ICP starts there)".into());
        };
        let model_points: Vec<Point3<f64>> =
            load_points(model_path)?.iter().map(|p| p.cast()).collect();
        let r = kiste_vision::icp::icp_staged(
            &model_points,
            None,
            &index,
            init,
            &LocaliseParams::default().stages,
        )
        .map_err(|e| format!("ICP of {model_path} failed: {e}"))?;
        (
            Located {
                pose: r.pose,
                rms: r.error.sqrt(),
                iterations: r.iterations,
                inlier_fraction: None,
            },
            None,
        )
    };
    let seconds = t0.elapsed().as_secs_f64();
    let mut clipped_points = None;
    if let (Some(out), Some(config)) = (a.value("clip-out"), &config) {
        let clipped = ClipVolume::new(config, located.pose).clip(&points, config.empty.min_points);
        kiste_pointcloud_io::save(out, kiste_pointcloud_io::CloudRef::new(&clipped.points))
            .map_err(|e| e.to_string())?;
        clipped_points = Some(clipped.points.len());
    }
    let (position, orientation) = pose_json(&located.pose);
    let container_pose = config.as_ref().map(|c| {
        let (p, o) = pose_json(&(located.pose * c.vision_in_cell().inverse()));
        json!({"position": p, "orientation": o})
    });
    let json = json!({
        "cloud": cloud_path,
        "points": points.len(),
        "position": position,
        "orientation": orientation,
        "container_pose": container_pose,
        "rms_m": located.rms,
        "inlier_fraction": located.inlier_fraction,
        "iterations": located.iterations,
        "time_ms": seconds * 1e3,
        "clipped_points": clipped_points,
    });
    let t = located.pose.translation.vector;
    let (roll, pitch, yaw) = located.pose.rotation.euler_angles();
    let q = located.pose.rotation.coords;
    let mut text = format!(
        "{cloud_path}: {} points\ncontainer position  {:.4} {:.4} {:.4} m\n\
         orientation         quaternion x y z w {:.5} {:.5} {:.5} {:.5} \
         (roll {:.3}°, pitch {:.3}°, yaw {:.3}°)\n\
         rms error           {:.2} mm after {} ICP iterations ({:.1} ms)\n",
        points.len(),
        t.x,
        t.y,
        t.z,
        q.x,
        q.y,
        q.z,
        q.w,
        roll.to_degrees(),
        pitch.to_degrees(),
        yaw.to_degrees(),
        located.rms * 1e3,
        located.iterations,
        seconds * 1e3
    );
    if let Some(f) = located.inlier_fraction {
        text += &format!("model explained     {:.1} %\n", f * 100.0);
    }
    if let (Some(n), Some(out)) = (clipped_points, a.value("clip-out")) {
        text += &format!("{out}: {n} points inside the container\n");
    }
    Ok((text, json))
}

/// `kiste locate --cell`: the component's localisation; prints the vision-frame pose
/// (`position`, `orientation`, as with `--container`) and the cell-convention container pose
/// (`container_pose`: centre of the outer bottom face, what the pick cycle uses).
fn run_locate_cell(a: &Args, cloud_path: &str, cell: &str) -> Result<(String, Value), String> {
    let pipeline = cell_pipeline(a, cell, None)?;
    let sensor = a.value("sensor").map(|_| sensor_of(a)).transpose()?;
    let points = load_points(cloud_path)?;
    let (outcome, _) = pipeline.locate(&points, sensor);
    let (Some(vision), Some(container)) = (outcome.vision_pose, outcome.container_pose) else {
        return Err(format!(
            "localisation failed: {}: {}",
            status_name(outcome.status),
            outcome.message.unwrap_or_default()
        ));
    };
    if let Some(out) = a.value("clip-out") {
        kiste_pointcloud_io::save(out, kiste_pointcloud_io::CloudRef::new(&outcome.clipped))
            .map_err(|e| e.to_string())?;
    }
    let (position, orientation) = pose_json(&vision);
    let (cp, co) = pose_json(&container);
    let json = json!({
        "cloud": cloud_path,
        "cell": cell,
        "points": outcome.points,
        "status": status_name(outcome.status),
        "message": outcome.message,
        "position": position,
        "orientation": orientation,
        "container_pose": {"position": cp, "orientation": co},
        "rms_m": outcome.rms,
        "inlier_fraction": outcome.inlier_fraction,
        "time_ms": outcome.localise_s * 1e3,
        "clipped_points": outcome.clipped_total,
        "content_points": outcome.content_points,
    });
    let t = container.translation.vector;
    let (roll, pitch, yaw) = container.rotation.euler_angles();
    let mut text = format!(
        "{cloud_path}: {} points, container of {cell}: {}\n\
         container pose      {:.4} {:.4} {:.4} m (roll {:.3}°, pitch {:.3}°, yaw {:.3}°), \
         centre of the outer bottom face\n\
         rms error           {:.2} mm ({:.1} ms)\n\
         model explained     {:.1} %\n\
         inside              {} points, {} above the floor\n",
        outcome.points,
        status_name(outcome.status),
        t.x,
        t.y,
        t.z,
        roll.to_degrees(),
        pitch.to_degrees(),
        yaw.to_degrees(),
        outcome.rms * 1e3,
        outcome.localise_s * 1e3,
        outcome.inlier_fraction * 100.0,
        outcome.clipped_total,
        outcome.content_points
    );
    if let Some(out) = a.value("clip-out") {
        text += &format!(
            "{out}: {} points inside the container\n",
            outcome.clipped.len()
        );
    }
    Ok((text, json))
}

/// `kiste grasps`: suction or two-finger grasp candidates (the gripper file decides) in a
/// cloud (the container contents, or with `--cell` / `--container` a full scan that is
/// localised and clipped first), best first.
pub fn grasps(args: &[String]) -> i32 {
    let a = match Args::parse(
        "grasps",
        args,
        &[
            "cloud",
            "gripper",
            "tries",
            "seed",
            "cell",
            "container",
            "init",
            "sensor",
            "debug-images",
        ],
        &["json", "global"],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return usage(GRASPS_USAGE);
        }
    };
    let (Some(cloud_path), Some(gripper_path)) = (a.value("cloud"), a.value("gripper")) else {
        return usage(GRASPS_USAGE);
    };
    if a.optional(0).is_some() {
        return usage(GRASPS_USAGE);
    }
    match run_grasps(&a, cloud_path, gripper_path) {
        Ok((text, json)) => {
            if a.flag("json") {
                println!("{json:#}");
            } else {
                print!("{text}");
            }
            0
        }
        Err(e) => {
            eprintln!("kiste grasps: {e}");
            1
        }
    }
}

/// A gripper file: suction or two-finger.
enum Gripper {
    Suction(SuctionGripper),
    TwoFinger(TwoFingerGripper),
}

/// Loads a gripper file as a suction gripper, else as a two-finger gripper; if it is
/// neither, both errors are reported.
fn load_gripper(path: &str) -> Result<Gripper, String> {
    match SuctionGripper::load(Path::new(path)) {
        Ok(g) => Ok(Gripper::Suction(g)),
        Err(suction) => match TwoFingerGripper::load(Path::new(path)) {
            Ok(g) => Ok(Gripper::TwoFinger(g)),
            Err(two) => Err(format!(
                "{path}: neither a suction gripper ({suction}) nor a two-finger gripper ({two})"
            )),
        },
    }
}

/// The cloud a grasp search runs on, with the container it was cut from.
struct GraspInput {
    points: Vec<Point3<f32>>,
    /// `T_WC` (vision frame) of the localised container.
    vision_pose: Option<Isometry3<f64>>,
    /// `T_WB` (cell convention) of the localised container.
    container_pose: Option<Isometry3<f64>>,
    viewpoint: Point3<f64>,
    pipeline: Option<VisionPipeline>,
}

fn grasp_input(a: &Args, cloud_path: &str, gripper_path: &str) -> Result<GraspInput, String> {
    let sensor = sensor_of(a)?;
    let scan = load_points(cloud_path)?;
    if let Some(cell) = a.value("cell") {
        if a.value("container").is_some() {
            return Err("give --cell or --container, not both".into());
        }
        // The pipeline's gripper must be a suction one; a two-finger search uses only the
        // localised contents.
        let suction = matches!(load_gripper(gripper_path)?, Gripper::Suction(_));
        let pipeline = cell_pipeline(a, cell, suction.then_some(gripper_path))?;
        let given = a.value("sensor").map(|_| sensor);
        let (outcome, located) = cell_contents(&pipeline, &scan, given, cloud_path)?;
        return Ok(GraspInput {
            points: located.content,
            vision_pose: Some(located.pose),
            container_pose: outcome.container_pose,
            viewpoint: located.viewpoint,
            pipeline: Some(pipeline),
        });
    }
    if a.flag("global") {
        return Err("--global needs --cell".into());
    }
    let guess = a
        .value("init")
        .map(|s| parse_pose(s, "--init"))
        .transpose()?;
    let Some(c) = a.value("container") else {
        if guess.is_some() {
            return Err("--init needs --container or --cell".into());
        }
        return Ok(GraspInput {
            points: scan,
            vision_pose: None,
            container_pose: None,
            viewpoint: sensor,
            pipeline: None,
        });
    };
    let index = index_of(&scan, cloud_path, sensor)?;
    let (config, located) = locate_container(&index, c, guess.as_ref())?;
    let clipped = ClipVolume::new(&config, located.pose).clip(&scan, config.empty.min_points);
    if clipped.empty {
        return Err(format!(
            "{cloud_path}: the container is empty ({} points inside)",
            clipped.points.len()
        ));
    }
    Ok(GraspInput {
        points: clipped.points,
        vision_pose: Some(located.pose),
        container_pose: Some(located.pose * config.vision_in_cell().inverse()),
        viewpoint: sensor,
        pipeline: None,
    })
}

fn run_grasps(a: &Args, cloud_path: &str, gripper_path: &str) -> Result<(String, Value), String> {
    let gripper = load_gripper(gripper_path)?;
    let seed = a.number::<u64>("seed")?.unwrap_or(1);
    let tries = a.number::<usize>("tries")?;
    if tries == Some(0) {
        return Err("--tries must be at least 1".into());
    }
    if a.value("debug-images").is_some() && matches!(gripper, Gripper::Suction(_)) {
        return Err(
            "--debug-images draws height images of a two-finger search: give a \
                    two-finger gripper"
                .into(),
        );
    }
    let t0 = Instant::now();
    let input = grasp_input(a, cloud_path, gripper_path)?;
    let container_json = input.container_pose.map(|p| {
        let (position, orientation) = pose_json(&p);
        json!({"position": position, "orientation": orientation})
    });
    match gripper {
        Gripper::Suction(mut g) => {
            if let Some(n) = tries {
                g.search.guesses = n;
            }
            let (candidates, fits, accepted) = match (&input.pipeline, &input.vision_pose) {
                (Some(p), Some(pose)) => p
                    .search_grasps(&input.points, input.viewpoint, pose, seed)
                    .map_err(|e| format!("{cloud_path}: grasp search failed: {e}"))?,
                _ => {
                    let index = index_of(&input.points, cloud_path, input.viewpoint)?;
                    let (c, stats) = find_suction_grasps(&index, &g, &Approach::Down, seed)
                        .map_err(|e| format!("{cloud_path}: grasp search failed: {e}"))?;
                    (c, stats.fits, stats.accepted)
                }
            };
            let seconds = t0.elapsed().as_secs_f64();
            Ok(suction_report(
                cloud_path,
                &g.name,
                &input,
                container_json,
                &candidates,
                fits,
                accepted,
                seconds,
            ))
        }
        Gripper::TwoFinger(mut g) => {
            if let Some(n) = tries {
                g.search.starts = n;
            }
            // Heights above the container floor (or above world z = 0 without one).
            let plane = input.vision_pose.unwrap_or_else(Isometry3::identity);
            let result = find_two_finger_grasps(&input.points, &plane, &g, seed, 0)
                .map_err(|e| format!("{cloud_path}: two-finger search failed: {e}"))?;
            let seconds = t0.elapsed().as_secs_f64();
            if let Some(dir) = a.value("debug-images") {
                result
                    .debug_images(Path::new(dir))
                    .map_err(|e| e.to_string())?;
            }
            Ok(two_finger_report(
                cloud_path,
                &g.name,
                &input,
                container_json,
                &result,
                seconds,
                a.value("debug-images"),
            ))
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn suction_report(
    cloud_path: &str,
    name: &str,
    input: &GraspInput,
    container_json: Option<Value>,
    candidates: &[SuctionCandidate],
    fits: usize,
    accepted: usize,
    seconds: f64,
) -> (String, Value) {
    let list: Vec<Value> = candidates
        .iter()
        .map(|c| {
            let (position, orientation) = pose_json(&c.pose);
            json!({
                "position": position,
                "orientation": orientation,
                "mse_m2": c.fitting_error,
                "coverage": c.coverage,
            })
        })
        .collect();
    let json = json!({
        "cloud": cloud_path,
        "gripper": name,
        "kind": "suction",
        "points": input.points.len(),
        "container_pose": container_json,
        "tries": fits,
        "accepted": accepted,
        "time_ms": seconds * 1e3,
        "candidates": list,
    });
    let mut text = format!(
        "{cloud_path}: {} points, gripper '{name}': {fits} tries, {accepted} accepted, {} \
         candidates ({:.1} ms)\n",
        input.points.len(),
        candidates.len(),
        seconds * 1e3
    );
    for (i, c) in candidates.iter().enumerate() {
        let t = c.pose.translation.vector;
        text += &format!(
            "{:4}  at {:.4} {:.4} {:.4} m  rms {:.2} mm  coverage {:.1} %\n",
            i + 1,
            t.x,
            t.y,
            t.z,
            c.fitting_error.sqrt() * 1e3,
            c.coverage * 100.0
        );
    }
    (text, json)
}

fn two_finger_report(
    cloud_path: &str,
    name: &str,
    input: &GraspInput,
    container_json: Option<Value>,
    result: &TwoFingerResult,
    seconds: f64,
    debug_dir: Option<&str>,
) -> (String, Value) {
    let list: Vec<Value> = result
        .candidates
        .iter()
        .map(|c| {
            let (position, orientation) = pose_json(&c.pose);
            json!({
                "position": position,
                "orientation": orientation,
                "width": c.width,
                "approach_opening": c.approach_opening,
                "rms_m": c.rms,
                "matched": [c.matched.0, c.matched.1],
                "grasp_height": c.grasp_height,
            })
        })
        .collect();
    let json = json!({
        "cloud": cloud_path,
        "gripper": name,
        "kind": "two-finger",
        "points": input.points.len(),
        "container_pose": container_json,
        "image": [result.image.width, result.image.height],
        "edges": result.edges.len(),
        "tries": result.starts,
        "accepted": result.accepted,
        "time_ms": seconds * 1e3,
        "debug_images": debug_dir,
        "candidates": list,
    });
    let mut text = format!(
        "{cloud_path}: {} points, gripper '{name}': {}x{} height image, {} edge points, {} \
         tries, {} accepted, {} candidates ({:.1} ms)\n",
        input.points.len(),
        result.image.width,
        result.image.height,
        result.edges.len(),
        result.starts,
        result.accepted,
        result.candidates.len(),
        seconds * 1e3
    );
    for (i, c) in result.candidates.iter().enumerate() {
        let t = c.pose.translation.vector;
        text += &format!(
            "{:4}  at {:.4} {:.4} {:.4} m  width {:.1} mm  opening {:.1} mm  rms {:.2} mm\n",
            i + 1,
            t.x,
            t.y,
            t.z,
            c.width * 1e3,
            c.approach_opening * 1e3,
            c.rms * 1e3
        );
    }
    if let Some(dir) = debug_dir {
        text += &format!("{dir}: height.png, gradient_magnitude.png, gradient_direction.png\n");
    }
    (text, json)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_parse_strictly() {
        let p = parse_pose("1,2,3,0,0,1.5707963267948966", "--init").unwrap();
        assert!((p.translation.vector.x - 1.0).abs() < 1e-12);
        assert!((p.rotation.euler_angles().2 - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(parse_pose("1,2,3", "--init").unwrap_err().contains("6"));
        let e = parse_pose("1,2,x,0,0,0", "--init").unwrap_err();
        assert!(e.contains("element 3"), "{e}");
        assert!(parse_pose("1,2,3,0,0,NaN", "--init").is_err());
    }
}
