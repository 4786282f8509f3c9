//! The simulated cell's offline tools: `kiste scene generate`, `kiste scene capture`,
//! `kiste scan`, `kiste render`.
//!
//! They use the same cell, sensor and camera files as the `scene`, sensor and `rgb-camera`
//! components, so what a deployment would see can be looked at (and kept as a recording for
//! `cloud-replay`) without starting anything. `kiste scene capture` goes the other way: it
//! writes a running cell's world as a scene file, so a pile a run got stuck on can be deployed
//! again, scanned or planned on offline.

use std::path::Path;
use std::time::{Duration, Instant};

use kiste_sensors::component_offline::{Flange, render_to_file, scan_to_file};

use crate::args::Args;

/// `-o FILE` is accepted as a short form of `--output FILE`.
fn expand_short_output(args: &[String]) -> Vec<String> {
    args.iter()
        .map(|a| {
            if a == "-o" {
                "--output".to_string()
            } else {
                a.clone()
            }
        })
        .collect()
}

fn fail(command: &str, e: impl std::fmt::Display) -> i32 {
    eprintln!("kiste {command}: {e}");
    1
}

fn usage(text: &str) -> i32 {
    eprintln!("usage: {text}");
    2
}

const SCENE_USAGE: &str = "kiste scene generate CELL.ron -o SCENE.ron\n       \
                           kiste scene capture DEPLOYMENT -o SCENE.ron [--component NAME] \
                           [--timeout D]";
const SCAN_USAGE: &str = "kiste scan --scene SCENE --sensor CONFIG -o OUT.ply [--truth TRUTH.ron] \
                          [--flange x,y,z,roll,pitch,yaw | --joints a1,...,a6]";
const RENDER_USAGE: &str = "kiste render --scene SCENE --camera CONFIG -o VIEW.png";

/// `kiste scene generate CELL.ron -o SCENE.ron`: drops the cell's parcels into the container
/// with physics until they rest and writes the scene with explicit, settled parcel poses.
/// `kiste scene capture DEPLOYMENT -o SCENE.ron`: see [`capture`].
pub fn scene(args: &[String]) -> i32 {
    let args = expand_short_output(args);
    let a = match Args::parse("scene", &args, &["output", "component", "timeout"], &[]) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return usage(SCENE_USAGE);
        }
    };
    match a.optional(0) {
        Some("generate") if a.value("component").is_none() && a.value("timeout").is_none() => {}
        Some("capture") => return capture(&a),
        _ => return usage(SCENE_USAGE),
    }
    let (Ok(input), Some(output)) = (a.required(1, "CELL.ron"), a.value("output")) else {
        return usage(SCENE_USAGE);
    };
    if a.optional(2).is_some() {
        return usage(SCENE_USAGE);
    }
    match kiste_scene::generate_file(Path::new(input), Path::new(output)) {
        Ok(r) => {
            println!(
                "{output}: {} parcels in {} waves, {} physics steps, at rest: {}",
                r.parcels, r.waves, r.steps, r.at_rest
            );
            if r.at_rest { 0 } else { 1 }
        }
        Err(e) => fail("scene generate", e),
    }
}

/// `kiste scene capture DEPLOYMENT -o SCENE.ron [--component NAME] [--timeout D]`: the
/// world of a running deployment's `scene` component (the one of that type, or the one
/// `--component` names) written as a scene file: its cell with the parcels where they are now.
/// A parcel the gripper holds is left out (it would float). Waits up to `--timeout` (default
/// 10 s) for a world state; the scene republishes an unchanged one every second.
fn capture(a: &Args) -> i32 {
    let (Ok(name), Some(output)) = (a.required(1, "DEPLOYMENT"), a.value("output")) else {
        return usage(SCENE_USAGE);
    };
    if a.optional(2).is_some() {
        return usage(SCENE_USAGE);
    }
    let timeout = match a.value("timeout").map(crate::args::parse_duration) {
        None => Duration::from_secs(10),
        Some(Ok(d)) => d,
        Some(Err(e)) => {
            eprintln!("kiste scene capture: --timeout: {e}");
            return 2;
        }
    };
    match capture_world(name, a.value("component"), timeout) {
        Ok(scene) => match scene.to_description().save(Path::new(output)) {
            Ok(()) => {
                println!(
                    "{output}: {} parcels of deployment '{name}'",
                    scene.parcels().len()
                );
                0
            }
            Err(e) => fail("scene capture", e),
        },
        Err(e) => fail("scene capture", e),
    }
}

/// The running deployment's world, on its scene component's cell.
fn capture_world(
    name: &str,
    component: Option<&str>,
    timeout: Duration,
) -> Result<kiste_scene::Scene, String> {
    use iceoryx2::prelude::*;
    use kiste_interfaces::{ParcelPose, SceneStateHeader};
    use kiste_realtime::ports::SliceFrame;

    let info = kiste_deployer::rundir::RunInfo::load(name)?;
    let file = info.file.display().to_string();
    let deployment = crate::commands::deploy::load(&file)
        .map_err(|_| format!("{file}: the deployment file no longer validates"))?;
    let scene_component = match component {
        Some(c) => deployment.component(c),
        None => deployment
            .components
            .iter()
            .find(|c| c.type_name == "scene"),
    }
    .ok_or_else(|| {
        format!(
            "{file}: no {} component",
            component.map_or("scene".to_string(), |c| format!("'{c}'"))
        )
    })?;
    let config: kiste_scene::component::SceneComponentConfig =
        ron::from_str(&scene_component.config)
            .map_err(|e| format!("{file}: component '{}': config: {e}", scene_component.name))?;
    let mut desc = kiste_scene::CellDescription::load(std::path::Path::new(&config.scene))
        .map_err(|e| format!("component '{}': scene: {e}", scene_component.name))?;
    // The parcels come from the running world, not from the cell's generator.
    desc.contents = kiste_scene::Contents::Parcels(Vec::new());
    let mut scene = kiste_scene::Scene::load(&desc).map_err(|e| e.to_string())?;

    let node = crate::commands::inspect::observer_node(&info)?;
    let service = format!("{}/world", scene_component.name);
    let service_name: ServiceName = service.as_str().try_into().map_err(|e| format!("{e:?}"))?;
    let port = node
        .service_builder(&service_name)
        .publish_subscribe::<[ParcelPose]>()
        .user_header::<SliceFrame<SceneStateHeader>>()
        .open()
        .map_err(|e| format!("cannot open '{service}': {e:?}"))?;
    let subscriber = port
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| format!("cannot subscribe to '{service}': {e:?}"))?;
    let start = Instant::now();
    loop {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                kiste_scene::component::apply_pile_state(
                    &mut scene,
                    &sample.user_header().header,
                    sample.payload(),
                )
                .map_err(|e| format!("'{service}': {e}"))?;
                return Ok(scene);
            }
            Ok(None) if start.elapsed() < timeout => std::thread::sleep(Duration::from_millis(5)),
            Ok(None) => {
                return Err(format!(
                    "no world state on '{service}' within {:.1} s",
                    timeout.as_secs_f64()
                ));
            }
            Err(e) => return Err(format!("'{service}': {e:?}")),
        }
    }
}

/// `kiste scan`: one simulated acquisition written to PLY or PCD (world frame), optionally
/// with the ground truth as RON.
pub fn scan(args: &[String]) -> i32 {
    let args = expand_short_output(args);
    let a = match Args::parse(
        "scan",
        &args,
        &["scene", "sensor", "output", "truth", "flange", "joints"],
        &[],
    ) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return usage(SCAN_USAGE);
        }
    };
    let (Some(scene), Some(sensor), Some(output)) =
        (a.value("scene"), a.value("sensor"), a.value("output"))
    else {
        return usage(SCAN_USAGE);
    };
    if a.optional(0).is_some() {
        return usage(SCAN_USAGE);
    }
    let flange = match (a.value("flange"), a.value("joints")) {
        (Some(_), Some(_)) => return fail("scan", "give --flange or --joints, not both"),
        (Some(f), None) => match Flange::parse_pose(f) {
            Ok(f) => Some(f),
            Err(e) => return fail("scan", e),
        },
        (None, Some(j)) => match Flange::parse_joints(j) {
            Ok(f) => Some(f),
            Err(e) => return fail("scan", e),
        },
        (None, None) => None,
    };
    let truth = a.value("truth").map(Path::new);
    match scan_to_file(
        Path::new(scene),
        Path::new(sensor),
        flange,
        Path::new(output),
        truth,
    ) {
        Ok(r) => {
            println!(
                "{output}: {} points from {} rays of sensor '{}' ({} parcels, {:.1} ms)",
                r.points,
                r.rays,
                r.sensor_id,
                r.parcels,
                r.seconds * 1e3
            );
            if let Some(t) = truth {
                println!("{}: ground truth", t.display());
            }
            0
        }
        Err(e) => fail("scan", e),
    }
}

/// `kiste render`: one simulated colour image written as PNG.
pub fn render(args: &[String]) -> i32 {
    let args = expand_short_output(args);
    let a = match Args::parse("render", &args, &["scene", "camera", "output"], &[]) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return usage(RENDER_USAGE);
        }
    };
    let (Some(scene), Some(camera), Some(output)) =
        (a.value("scene"), a.value("camera"), a.value("output"))
    else {
        return usage(RENDER_USAGE);
    };
    if a.optional(0).is_some() {
        return usage(RENDER_USAGE);
    }
    match render_to_file(Path::new(scene), Path::new(camera), Path::new(output)) {
        Ok(r) => {
            println!(
                "{output}: {} x {} pixels, {} show the cell, {} a parcel ({:.1} ms)",
                r.width,
                r.height,
                r.object_pixels,
                r.parcel_pixels,
                r.seconds * 1e3
            );
            0
        }
        Err(e) => fail("render", e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_output_is_expanded() {
        let args: Vec<String> = ["a", "-o", "x.ply"].iter().map(|s| s.to_string()).collect();
        assert_eq!(expand_short_output(&args), ["a", "--output", "x.ply"]);
    }
}
