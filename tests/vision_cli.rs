//! `kiste locate` and `kiste grasps` end to end: a seeded synthetic scan of the reference
//! container with parcels (the vision library's `synthetic` module) is saved as PLY, the
//! commands run as processes, and their JSON is checked against the ground truth.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use kiste_vision::container::ContainerConfig;
use kiste_vision::synthetic::{cell_scanner, parcel_scene};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;

fn repo(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(path)
        .display()
        .to_string()
}

/// A fresh directory for one test, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let d =
            std::env::temp_dir().join(format!("kiste-vision-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
    fn file(&self, name: &str) -> String {
        self.0.join(name).display().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn kiste(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kiste"))
        .args(args)
        .output()
        .expect("run kiste")
}

fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "kiste failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn pose_of(v: &Value) -> Isometry3<f64> {
    let p: Vec<f64> = serde_json::from_value(v["position"].clone()).unwrap();
    let q: Vec<f64> = serde_json::from_value(v["orientation"].clone()).unwrap();
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

/// Writes the synthetic scan; returns the true container pose and the sensor origin.
fn write_scan(path: &str) -> (Isometry3<f64>, [f64; 3]) {
    let container = ContainerConfig::reference();
    let truth = Isometry3::from_parts(
        Translation3::new(0.12, -0.07, container.base_depth()),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 6f64.to_radians()),
    );
    let scene = parcel_scene(&container, truth, 12, &cell_scanner(&container, 0.001), 11);
    kiste_pointcloud_io::save(path, kiste_pointcloud_io::CloudRef::new(&scene.scan)).unwrap();
    let o = scene.sensor_origin;
    (truth, [o.x, o.y, o.z])
}

#[test]
fn locate_and_grasps_on_a_synthetic_scan() {
    let dir = TempDir::new("scan");
    let scan = dir.file("scan.ply");
    let (truth, o) = write_scan(&scan);
    let sensor = format!("{},{},{}", o[0], o[1], o[2]);
    let container = repo("configs/containers/reference-container.ron");
    let clip = dir.file("clipped.ply");

    // Without a guess.
    let out = kiste(&[
        "locate",
        "--cloud",
        &scan,
        "--container",
        &container,
        "--sensor",
        &sensor,
        "--json",
        "--clip-out",
        &clip,
    ]);
    let v = json_of(&out);
    let pose = pose_of(&v);
    let dt = (pose.translation.vector - truth.translation.vector).norm();
    let dr = (truth.rotation.inverse() * pose.rotation).angle();
    assert!(dt < 0.005, "position off by {dt} m: {v}");
    assert!(dr < 0.5f64.to_radians(), "orientation off by {dr} rad: {v}");
    assert!(v["rms_m"].as_f64().unwrap() < 0.01);
    assert!(v["iterations"].as_u64().unwrap() > 0);
    let clipped = kiste_pointcloud_io::load(&clip).unwrap();
    assert_eq!(clipped.len() as u64, v["clipped_points"].as_u64().unwrap());
    assert!(clipped.len() > 1000 && clipped.len() < v["points"].as_u64().unwrap() as usize);

    // The human-readable form names the cloud and the position.
    let out = kiste(&[
        "locate",
        "--cloud",
        &scan,
        "--container",
        &container,
        "--sensor",
        &sensor,
        "--init",
        "0.1,-0.1,0.5,0,0,0.1",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("container position") && text.contains("scan.ply"),
        "{text}"
    );

    // A model cloud (the container's frame model as PLY) fitted by ICP from a guess.
    let model = dir.file("frame.ply");
    let frame: Vec<nalgebra::Point3<f32>> = ContainerConfig::reference()
        .frame_model()
        .points
        .iter()
        .map(|p| p.cast())
        .collect();
    kiste_pointcloud_io::save(&model, kiste_pointcloud_io::CloudRef::new(&frame)).unwrap();
    let t = truth.translation.vector;
    let init = format!(
        "{},{},{},0,0,{}",
        t.x + 0.02,
        t.y - 0.02,
        t.z,
        5f64.to_radians()
    );
    let m = json_of(&kiste(&[
        "locate", "--cloud", &scan, "--model", &model, "--init", &init, "--sensor", &sensor,
        "--json",
    ]));
    let mp = pose_of(&m);
    let dt = (mp.translation.vector - t).norm();
    assert!(dt < 0.005, "model ICP off by {dt} m: {m}");
    assert!(
        (truth.rotation.inverse() * mp.rotation).angle() < 0.5f64.to_radians(),
        "{m}"
    );
    // --model without --init is refused.
    let out = kiste(&["locate", "--cloud", &scan, "--model", &model]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--init"));

    // Grasps on the full scan, localised and clipped first.
    let gripper = repo("configs/grippers/suction-cup-60.ron");
    let out = kiste(&[
        "grasps",
        "--cloud",
        &scan,
        "--gripper",
        &gripper,
        "--container",
        &container,
        "--sensor",
        &sensor,
        "--tries",
        "120",
        "--seed",
        "3",
        "--json",
    ]);
    let g = json_of(&out);
    assert_eq!(g["tries"].as_u64(), Some(120));
    let cands = g["candidates"].as_array().unwrap();
    assert!(!cands.is_empty(), "{g}");
    assert!(cands.len() as u64 <= g["accepted"].as_u64().unwrap());
    let errors: Vec<f64> = cands
        .iter()
        .map(|c| c["mse_m2"].as_f64().unwrap())
        .collect();
    assert!(
        errors.windows(2).all(|w| w[0] <= w[1]),
        "not sorted: {errors:?}"
    );
    for c in cands {
        let p = pose_of(c);
        // Approach from above, inside the container's footprint.
        assert!((p.rotation * Vector3::z()).z < -0.5, "{c}");
        let local = truth.inverse() * p.translation.vector;
        assert!(local.x.abs() < 1.5 && local.z > -0.1, "{c}");
        let cov = c["coverage"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&cov));
    }
    // The same seed gives the same candidates.
    let again = json_of(&kiste(&[
        "grasps",
        "--cloud",
        &scan,
        "--gripper",
        &gripper,
        "--container",
        &container,
        "--sensor",
        &sensor,
        "--tries",
        "120",
        "--seed",
        "3",
        "--json",
    ]));
    assert_eq!(again["candidates"], g["candidates"]);
}

#[test]
fn bad_inputs_are_clear_errors() {
    let dir = TempDir::new("bad");
    let corrupt = dir.file("corrupt.ply");
    std::fs::write(
        &corrupt,
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1 2\n",
    )
    .unwrap();
    let container = repo("configs/containers/reference-container.ron");
    let out = kiste(&[
        "locate",
        "--cloud",
        &corrupt,
        "--container",
        &container,
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("corrupt.ply"), "{err}");

    let missing = dir.file("missing.ply");
    let out = kiste(&[
        "grasps",
        "--cloud",
        &missing,
        "--gripper",
        &repo("configs/grippers/suction-cup-60.ron"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.ply"));

    let bad_gripper = dir.file("gripper.ron");
    std::fs::write(&bad_gripper, "(name: \"x\", nonsense: 1)").unwrap();
    let out = kiste(&["grasps", "--cloud", &corrupt, "--gripper", &bad_gripper]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("gripper.ron"));

    let out = kiste(&[
        "locate",
        "--cloud",
        &corrupt,
        "--container",
        &container,
        "--init",
        "1,2,3",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--init"));

    let out = kiste(&["locate", "--cloud", &corrupt]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--container"));
}

#[test]
fn locate_the_cell_container_in_the_recorded_coarse_scan() {
    // The 6,100-ray recording of the reference scene: the container is open at the top and
    // seen from the scanner above and in front of it.
    let scan = repo("configs/clouds/reference-scene-laser.ply");
    let cell = repo("configs/cells/reference-cell.ron");
    for extra in [None, Some("--global")] {
        let mut args = vec!["locate", "--cloud", &scan, "--cell", &cell, "--json"];
        args.extend(extra);
        let v = json_of(&kiste(&args));
        assert_eq!(v["status"], "Ok", "{v}");
        let pose = pose_of(&v["container_pose"]);
        let dt = (pose.translation.vector - Vector3::new(2.0, 0.0, 0.0)).norm();
        let dr = pose.rotation.angle().to_degrees();
        assert!(
            dt < 0.005 && dr < 0.3,
            "{extra:?}: off by {dt} m, {dr}°: {v}"
        );
        assert!(v["clipped_points"].as_u64().unwrap() > 1000, "{v}");
    }
    // A guess 0.2 m / 10° off still lands on the container.
    let v = json_of(&kiste(&[
        "locate",
        "--cloud",
        &scan,
        "--cell",
        &cell,
        "--init",
        "2.15,0.1,0,0,0,0.17",
        "--json",
    ]));
    let pose = pose_of(&v["container_pose"]);
    assert!(
        (pose.translation.vector - Vector3::new(2.0, 0.0, 0.0)).norm() < 0.005,
        "{v}"
    );
    // A cell file where a container description belongs is named as such.
    let out = kiste(&["locate", "--cloud", &scan, "--container", &cell]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--cell"), "{err}");
    // Suction grasps through the component's pipeline.
    let v = json_of(&kiste(&[
        "grasps",
        "--cloud",
        &scan,
        "--cell",
        &cell,
        "--gripper",
        &repo("configs/grippers/suction-cup-60.ron"),
        "--tries",
        "150",
        "--json",
    ]));
    assert_eq!(v["kind"], "suction");
    assert!(!v["candidates"].as_array().unwrap().is_empty(), "{v}");
    assert!(v["container_pose"]["position"].is_array(), "{v}");
}

#[test]
fn two_finger_grasps_with_debug_images() {
    use kiste_vision::synthetic::{tray_scanner, tray_scene};
    let dir = TempDir::new("tray");
    let scene = tray_scene(8, &tray_scanner(0.001), 5);
    let cloud = dir.file("tray.ply");
    kiste_pointcloud_io::save(&cloud, kiste_pointcloud_io::CloudRef::new(&scene.scan)).unwrap();
    let images = dir.file("debug");
    let gripper = repo("configs/grippers/two-finger-140.ron");
    let v = json_of(&kiste(&[
        "grasps",
        "--cloud",
        &cloud,
        "--gripper",
        &gripper,
        "--json",
        "--debug-images",
        &images,
        "--seed",
        "3",
    ]));
    assert_eq!(v["kind"], "two-finger", "{v}");
    let list = v["candidates"].as_array().unwrap();
    assert!(!list.is_empty(), "no two-finger candidates: {v}");
    for c in list {
        let w = c["width"].as_f64().unwrap();
        assert!(
            (0.01..=0.14).contains(&w),
            "width {w} outside the gripper's range: {c}"
        );
        assert!(c["approach_opening"].as_f64().unwrap() >= w);
        // Between the jaws is an object: the nearest scan point (in the tray plane) is one.
        let p: Vec<f64> = serde_json::from_value(c["position"].clone()).unwrap();
        let nearest = scene
            .scan
            .iter()
            .zip(&scene.labels)
            .min_by(|a, b| {
                let d = |q: &nalgebra::Point3<f32>| {
                    (q.x as f64 - p[0]).powi(2) + (q.y as f64 - p[1]).powi(2)
                };
                d(a.0).total_cmp(&d(b.0))
            })
            .unwrap();
        assert!(nearest.1.is_some(), "grasp over the bare tray: {c}");
    }
    for name in [
        "height.png",
        "gradient_magnitude.png",
        "gradient_direction.png",
    ] {
        let bytes = std::fs::read(Path::new(&images).join(name)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name} is not a PNG");
    }
    // The text form lists widths; a suction gripper refuses --debug-images.
    let out = kiste(&["grasps", "--cloud", &cloud, "--gripper", &gripper]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("width"));
    let out = kiste(&[
        "grasps",
        "--cloud",
        &cloud,
        "--gripper",
        &repo("configs/grippers/suction-cup-60.ron"),
        "--debug-images",
        &images,
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("two-finger"));
}
