//! The offline cell tools end to end through the `kiste` binary: `kiste scene generate` fills
//! a container with physics, `kiste scan` writes a simulated scan (binary PLY or PCD, read
//! back here by the same reader the replay uses) whose points lie on the scene's surfaces,
//! with its ground truth, and `kiste render` writes a PNG. Bad inputs fail with a message
//! naming the file.

mod common;

use std::path::Path;

use common::Sandbox;
use kiste_scene::Scene;
use kiste_scene::component::TruthRecord;
use kiste_sensors::component_offline::surface_error;
use kiste_sensors::component_replay::{ReplayItem, ReplaySource};

fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Loads a written cloud with the replay's reader.
fn load(path: &Path) -> ReplayItem {
    let mut source = ReplaySource::open(path, false, 10_000_000).unwrap();
    let mut items = source.advance();
    assert_eq!(items.len(), 1, "{items:?}");
    items.remove(0)
}

/// A copy of the reference cell with `count` generated parcels.
fn small_cell(sb: &Sandbox, count: usize) -> std::path::PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/cells/reference-cell.ron");
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("count: 40,"));
    sb.file(
        "cell.ron",
        &text.replace("count: 40,", &format!("count: {count},")),
    )
}

#[test]
fn generate_scan_and_render_a_scene() {
    let sb = Sandbox::new("cli");
    let cell = small_cell(&sb, 8);
    let scene_path = sb.dir.join("scene.ron");
    let out = sb.run(&[
        "scene",
        "generate",
        cell.to_str().unwrap(),
        "-o",
        scene_path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("8 parcels"), "{}", text(&out));
    let scene = Scene::load_file(&scene_path).unwrap();
    assert_eq!(scene.parcels().len(), 8);
    assert!(scene.parcels_outside_container(0.01).is_empty());

    // A laser scan with its ground truth.
    let ply = sb.dir.join("scan.ply");
    let truth = sb.dir.join("truth.ron");
    let out = sb.run(&[
        "scan",
        "--scene",
        scene_path.to_str().unwrap(),
        "--sensor",
        "configs/sensors/laser-coarse.ron",
        "-o",
        ply.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let ReplayItem::Cloud { cloud, .. } = load(&ply) else {
        panic!("scan.ply did not load")
    };
    assert_eq!(cloud.len(), 6100, "every coarse ray hits the cell");
    assert_eq!(cloud.stats.non_finite_dropped, 0);
    // Points lie on the scene's surfaces (range noise σ = 5 mm along the beam).
    let (mean, max) = surface_error(&scene, &cloud.points).unwrap();
    assert!(mean < 0.006, "mean distance to the surfaces {mean} m");
    assert!(max < 0.04, "largest distance {max} m");
    let record = TruthRecord::load(&truth).unwrap();
    assert_eq!(record.parcels.len(), 8);
    let first = &scene.parcels()[0];
    assert_eq!(record.parcels[0].id, first.id.0);
    assert!((record.parcels[0].pose.xyz[2] - first.pose.translation.vector.z).abs() < 1e-12);

    // A PMD frame at a robot pose (forward kinematics), written as PCD.
    let pcd = sb.dir.join("pmd.pcd");
    let out = sb.run(&[
        "scan",
        "--scene",
        scene_path.to_str().unwrap(),
        "--sensor",
        "configs/sensors/pmd-flange.ron",
        "--joints",
        "0,-1.5708,1.5708,0,1.5708,0",
        "-o",
        pcd.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let ReplayItem::Cloud { cloud, .. } = load(&pcd) else {
        panic!("pmd.pcd did not load")
    };
    assert!(cloud.len() > 2000, "{} of 3072 pixels", cloud.len());
    // Looking straight down from 1.7 m above the container's front half: mostly its inside.
    let inside = cloud
        .points
        .iter()
        .filter(|p| (p.x - 2.0).abs() < 0.62 && p.y.abs() < 0.77 && p.z < 1.3)
        .count();
    assert!(inside * 2 > cloud.len(), "{inside} of {}", cloud.len());
    let (mean, _) = surface_error(&scene, &cloud.points).unwrap();
    assert!(mean < 0.006, "{mean}");

    // A camera image.
    let png = sb.dir.join("view.png");
    let out = sb.run(&[
        "render",
        "--scene",
        scene_path.to_str().unwrap(),
        "--camera",
        "configs/sensors/camera.ron",
        "-o",
        png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let image = kiste_sensors::RgbImage::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((image.width(), image.height()), (640, 480));
    assert!(text(&out).contains("a parcel"), "{}", text(&out));
}

#[test]
fn bad_inputs_fail_naming_the_file() {
    let sb = Sandbox::new("cli-bad");
    let broken = sb.file("broken-sensor.ron", "LaserTilt((id: \"laser\", mount: ");
    let out = sb.run(&[
        "scan",
        "--scene",
        "configs/cells/reference-scene.ron",
        "--sensor",
        broken.to_str().unwrap(),
        "-o",
        sb.dir.join("x.ply").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        text(&out).contains("broken-sensor.ron:1:"),
        "{}",
        text(&out)
    );
    assert!(!sb.dir.join("x.ply").exists());

    let out = sb.run(&[
        "scene",
        "generate",
        "/nonexistent/cell.ron",
        "-o",
        sb.dir.join("s.ron").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out).contains("/nonexistent/cell.ron"),
        "{}",
        text(&out)
    );

    let bad_cell = sb.file(
        "bad-cell.ron",
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/cells/reference-cell.ron"),
        )
        .unwrap()
        .replace("wall_thickness: 0.02", "wall_thickness: -0.02"),
    );
    let out = sb.run(&[
        "render",
        "--scene",
        bad_cell.to_str().unwrap(),
        "--camera",
        "configs/sensors/camera.ron",
        "-o",
        sb.dir.join("v.png").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out).contains("container.wall_thickness"),
        "{}",
        text(&out)
    );

    // Usage errors exit 2.
    let out = sb.run(&["scan", "--scene", "configs/cells/reference-scene.ron"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let out = sb.run(&[
        "scan",
        "--scene",
        "s",
        "--sensor",
        "configs/sensors/pmd-flange.ron",
        "-o",
        "x.ply",
        "--joints",
        "1,2,3",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).contains("expected 6"), "{}", text(&out));
}

/// `kiste scene capture` writes a running cell's parcels as a scene that loads again with the
/// same parcels where the world has them; a deployment that does not run is named.
#[test]
fn scene_capture_writes_the_running_world_as_a_scene() {
    let mut sb = Sandbox::new("scene-capture");
    let file = sb.file(
        "capture.ron",
        r#"(
    name: "capture",
    components: {
        "scene": (type: "scene", config: (scene: "configs/cells/reference-scene.ron")),
    },
)"#,
    );
    let i = sb.deploy_bg(&file, &["--duration", "60s", "--quiet"]);
    sb.wait_status(
        "capture",
        std::time::Duration::from_secs(30),
        "scene running",
        |s| s["components"]["scene"]["state"] == "running",
    );
    let out_file = sb.dir.join("captured.ron");
    let out = sb.run(&[
        "scene",
        "capture",
        "capture",
        "-o",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stop = sb.run(&["stop", "capture"]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    let done = sb.wait(i, std::time::Duration::from_secs(30));
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );

    let original = Scene::load_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/cells/reference-scene.ron"),
    )
    .unwrap();
    let captured = Scene::load_file(&out_file).unwrap();
    assert_eq!(captured.parcels().len(), original.parcels().len());
    assert!(!original.parcels().is_empty());
    for (a, b) in original.parcels().iter().zip(captured.parcels()) {
        assert_eq!(a.size, b.size);
        // As loaded (the physics runs in f32).
        let moved = (a.pose.translation.vector - b.pose.translation.vector).norm();
        assert!(moved < 1e-3, "{} moved {moved} m", a.id);
    }
    assert_eq!(captured.container().pose, original.container().pose);

    let gone = sb.run(&[
        "scene",
        "capture",
        "capture",
        "-o",
        out_file.to_str().unwrap(),
    ]);
    assert_eq!(gone.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&gone.stderr).contains("no deployment 'capture' is running"),
        "{}",
        String::from_utf8_lossy(&gone.stderr)
    );
}
