//! Container localisation from offsets and without a guess, clipping, empty containers.

use kiste_vision::CloudIndex;
use kiste_vision::container::{
    ClipVolume, ContainerConfig, LocaliseParams, OpenSide, global_initialisation, localise,
};
use kiste_vision::synthetic::{SceneLabel, cell_scanner, parcel_scene};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn pose(x: f64, y: f64, z: f64, yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    )
}

fn error(fit: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    (
        (fit.translation.vector - truth.translation.vector).norm(),
        (truth.rotation.inverse() * fit.rotation)
            .angle()
            .to_degrees(),
    )
}

#[test]
fn localises_from_large_offsets_and_without_a_guess() {
    let c = ContainerConfig::reference();
    let truth = pose(0.12, -0.2, c.base_depth(), 8.0);
    let scene = parcel_scene(&c, truth, 20, &cell_scanner(&c, 0.001), 42);
    let scan = CloudIndex::new(&scene.scan)
        .unwrap()
        .with_normals(12, Some(scene.sensor_origin), 0);
    let model = c.frame_model();
    let params = LocaliseParams::default();
    let guesses = [
        None,
        Some(truth * pose(0.25, -0.15, 0.05, 18.0)),
        Some(truth * pose(-0.29, 0.05, -0.02, -19.0)),
    ];
    for g in guesses {
        let fit = localise(&scan, &c, &model, g.as_ref(), &params).unwrap();
        let (dt, dr) = error(&fit.pose, &truth);
        assert!(
            dt < 1e-3 && dr < 0.05,
            "guess {g:?}: {:.3} mm, {dr:.4}°",
            dt * 1e3
        );
        assert!(fit.inlier_fraction > 0.8, "{}", fit.inlier_fraction);
    }
}

#[test]
fn global_initialisation_lands_near_the_truth() {
    let c = ContainerConfig::reference();
    let truth = pose(-0.2, 0.25, c.base_depth(), -15.0);
    let scene = parcel_scene(&c, truth, 15, &cell_scanner(&c, 0.001), 7);
    let scan = CloudIndex::new(&scene.scan)
        .unwrap()
        .with_normals(12, Some(scene.sensor_origin), 0);
    let hyps = global_initialisation(
        &scan,
        &c,
        &c.frame_model(),
        None,
        &LocaliseParams::default(),
    )
    .unwrap();
    // The strongest hypothesis is coarse but close: within a few centimetres and a degree.
    let (dt, dr) = error(&hyps[0], &truth);
    assert!(dt < 0.03 && dr < 1.0, "{dt} m, {dr}°");
}

#[test]
fn clipping_keeps_the_contents_and_drops_the_container() {
    let c = ContainerConfig::reference();
    let truth = pose(0.05, 0.1, c.base_depth(), 5.0);
    let scene = parcel_scene(&c, truth, 20, &cell_scanner(&c, 0.001), 3);
    let clip = ClipVolume::new(&c, truth).clip(&scene.scan, c.empty.min_points);
    assert!(!clip.empty);
    // The clipped cloud holds only parcel points ...
    let wrong = clip
        .indices
        .iter()
        .filter(|&&i| !matches!(scene.labels[i], SceneLabel::Parcel(_)))
        .count();
    assert_eq!(wrong, 0, "{wrong} container/floor points survived clipping");
    // ... and almost all parcel points (only the margin strips near walls and floor go).
    let parcel_points = scene
        .labels
        .iter()
        .filter(|l| matches!(l, SceneLabel::Parcel(_)))
        .count();
    assert!(clip.points.len() as f64 > 0.9 * parcel_points as f64);
    assert!(
        (8_000..20_000).contains(&clip.points.len()),
        "{}",
        clip.points.len()
    );
}

#[test]
fn an_empty_container_is_reported_empty() {
    let c = ContainerConfig::reference();
    let truth = pose(0.0, 0.0, c.base_depth(), 0.0);
    let scene = parcel_scene(&c, truth, 0, &cell_scanner(&c, 0.001), 1);
    let clip = ClipVolume::new(&c, truth).clip(&scene.scan, c.empty.min_points);
    assert!(clip.empty, "{} content points", clip.content_points);
    assert_eq!(clip.content_points, 0);
    // A single small parcel is not enough to count as empty.
    let scene = parcel_scene(&c, truth, 1, &cell_scanner(&c, 0.001), 1);
    let clip = ClipVolume::new(&c, truth).clip(&scene.scan, c.empty.min_points);
    assert!(!clip.empty);
}

#[test]
fn top_open_containers_have_a_rim_model_and_an_open_clip_volume() {
    let text = kiste_vision::container::REFERENCE_CONTAINER_RON
        .replace("open_side: Front", "open_side: Top");
    let c = ContainerConfig::from_ron(&text, "top.ron").unwrap();
    assert_eq!(c.open_side, OpenSide::Top);
    let m = c.frame_model();
    let rim = m.opening_face.iter().filter(|f| **f).count();
    assert!(rim > 100);
    assert!(
        m.points
            .iter()
            .zip(&m.opening_face)
            .filter(|(_, f)| **f)
            .all(|(p, _)| (p.z - c.height()).abs() < 1e-12)
    );
    let clip = ClipVolume::new(&c, Isometry3::identity());
    assert!(clip.contains(&nalgebra::Point3::new(0.0, 0.75, c.height() - 1e-3)));
    assert!(!clip.contains(&nalgebra::Point3::new(0.0, 0.75, c.height() + 0.01)));
    assert!(!clip.contains(&nalgebra::Point3::new(0.0, 0.01, 0.5)));
}

#[test]
fn a_fixed_container_stands_at_the_guess_where_its_rim_is_not_seen() {
    use kiste_vision::pipeline::{Status, VisionPipeline};
    let c = ContainerConfig::reference();
    let truth = pose(0.0, 0.0, c.base_depth(), 0.0);
    let scene = parcel_scene(&c, truth, 20, &cell_scanner(&c, 0.001), 3);
    // What a camera looking into the container sees: its contents, no rim, no walls.
    let inside = ClipVolume::new(&c, truth).clip(&scene.scan, c.empty.min_points);
    let contents: Vec<_> = inside.indices.iter().map(|&i| scene.scan[i]).collect();
    assert!(contents.len() > 5_000);
    let mut pipeline = VisionPipeline::new(c.clone(), Some(truth));
    let localised = pipeline.process(&contents, None, 1);
    assert_eq!(
        localised.status,
        Status::NotLocalised,
        "the contents alone do not localise it"
    );
    pipeline.fixed_container = true;
    let fixed = pipeline.process(&contents, None, 1);
    assert_eq!(fixed.status, Status::Ok, "{:?}", fixed.message);
    assert_eq!(fixed.vision_pose, Some(truth));
    assert!(!fixed.candidates.is_empty());
    // Without a guess there is nowhere to stand.
    let mut no_guess = VisionPipeline::new(c, None);
    no_guess.fixed_container = true;
    let refused = no_guess.process(&contents, None, 1);
    assert_eq!(refused.status, Status::NotLocalised);
    assert!(refused.message.unwrap().contains("guess"));
}
