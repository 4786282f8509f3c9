//! The `rgb-camera` component deployed as a process: its RGB8 image port carries exactly the
//! image the offline renderer (`kiste render`) makes of the same scene, with a consistent
//! header (size, stride, encoding, camera pose).

mod common;

use std::time::{Duration, Instant};

use common::{Sandbox, port_count};
use iceoryx2::prelude::*;
use kiste_deployer::rundir::RunInfo;
use kiste_interfaces::{ImageEncoding, ImageHeader};
use kiste_realtime::ports::{Ipc, SliceFrame};
use kiste_realtime::runner::domain_config;
use kiste_scene::Scene;
use kiste_sensors::{Camera, CameraConfig};

const DEPLOYMENT: &str = r#"(
    name: "cam",
    components: {
        "scene": (type: "scene", config: (scene: "configs/cells/reference-scene.ron")),
        "camera": (type: "rgb-camera", activity: Triggered(by: ["trigger"], timeout_ms: Some(300)),
                   config: (scene: "configs/cells/reference-scene.ron",
                            camera: "configs/sensors/camera.ron")),
    },
    connections: [
        (from: "scene.world", to: "camera.world", policy: Data),
    ],
)"#;

/// The first image published by `camera/image`.
fn first_image(run_dir: &std::path::Path) -> (ImageHeader, Vec<u8>) {
    let until = Instant::now() + Duration::from_secs(30);
    let info: RunInfo = loop {
        if let Ok(text) = std::fs::read_to_string(RunInfo::path(run_dir))
            && let Ok(info) = ron::from_str(&text)
        {
            break info;
        }
        assert!(Instant::now() < until, "deployment never came up");
        std::thread::sleep(Duration::from_millis(50));
    };
    let node = NodeBuilder::new()
        .name(&NodeName::new("_camera_test").unwrap())
        .config(&domain_config(&info.domain).unwrap())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .unwrap();
    let name: ServiceName = "camera/image".try_into().unwrap();
    let sub = loop {
        match node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .user_header::<SliceFrame<ImageHeader>>()
            .open()
        {
            Ok(svc) => break svc.subscriber_builder().create().unwrap(),
            Err(e) => assert!(Instant::now() < until, "open camera/image: {e:?}"),
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    loop {
        if let Ok(Some(s)) = sub.receive() {
            return (s.user_header().header, s.payload().to_vec());
        }
        assert!(Instant::now() < until, "no image");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn the_image_port_carries_the_rendered_scene() {
    let mut sb = Sandbox::new("cam");
    let file = sb.file("cam.ron", DEPLOYMENT);
    let report = sb.dir.join("cam.json");
    let d = sb.deploy_for(&file, "3s", &report);
    let (header, pixels) = first_image(&sb.run_dir("cam"));
    let out = sb.wait(d, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    assert_eq!((header.width, header.height), (640, 480));
    assert_eq!(header.stride, 3 * 640);
    assert_eq!(header.encoding, ImageEncoding::Rgb8 as u32);
    assert_eq!(pixels.len(), 3 * 640 * 480);

    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let camera =
        Camera::new(CameraConfig::load(&root.join("configs/sensors/camera.ron")).unwrap()).unwrap();
    let scene = Scene::load_file(&root.join("configs/cells/reference-scene.ron")).unwrap();
    let offline = camera.render(&scene).unwrap();
    assert!(
        offline.data() == &pixels[..],
        "the published image differs from the offline rendering"
    );
    let pose = kiste_scene::component::pose_from_msg(&header.camera_pose).unwrap();
    assert!((pose.translation.vector - camera.pose().translation.vector).norm() < 1e-12);

    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert!(port_count(&r, "camera", "image", "sent") >= 2, "{r:#}");
    assert_eq!(port_count(&r, "camera", "faults", "sent"), 0, "{r:#}");
    assert_eq!(r["components"]["camera"]["restarts"], 0);
}
