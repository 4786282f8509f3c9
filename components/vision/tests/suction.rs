//! Suction fits on a plane and on a box: correct approach axis, low error, grasps only
//! on the flat face.

use kiste_vision::CloudIndex;
use kiste_vision::VisionError;
use kiste_vision::bench::share_on_one_face;
use kiste_vision::suction::{
    Approach, FitMethod, SuctionGripper, SuctionModel, find_suction_grasps, fit_all, fit_fast,
    fit_reference,
};
use kiste_vision::synthetic::{Parcel, Scanner, Shape, gaussian};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A 0.4 m square plane through (0.5, 0.5, 0.3) with normal `n`, sampled every 6 mm
/// with 0.5 mm noise along the normal.
fn plane(n: &Unit<Vector3<f64>>) -> Vec<Point3<f32>> {
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), n).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut out = Vec::new();
    for i in 0..67 {
        for j in 0..67 {
            let l = Vector3::new(
                -0.2 + i as f64 * 0.006,
                -0.2 + j as f64 * 0.006,
                0.0005 * gaussian(&mut rng),
            );
            out.push((Point3::new(0.5, 0.5, 0.3) + rot * l).cast::<f32>());
        }
    }
    out
}

#[test]
fn fits_on_a_tilted_plane_find_its_normal() {
    let n = Unit::new_normalize(Vector3::new(0.2, -0.3, 1.0));
    let pts = plane(&n);
    let cloud =
        CloudIndex::new(&pts)
            .unwrap()
            .with_normals(12, Some(Point3::new(0.5, 0.5, 2.0)), 1);
    for gripper in [SuctionGripper::cup_60(), SuctionGripper::plate()] {
        let model = SuctionModel::new(&gripper);
        let centre = 33 * 67 + 33; // the middle of the 67 × 67 grid
        for fit in [fit_fast, fit_reference] {
            let out = fit(&cloud, &model, centre, &Approach::Down, &gripper)
                .unwrap()
                .expect("fit ran");
            let z = out.candidate.pose.rotation * Vector3::z();
            let angle = z.dot(&-n.into_inner()).clamp(-1.0, 1.0).acos().to_degrees();
            assert!(
                angle < 1.0,
                "{}: approach axis {angle}° off the plane normal",
                gripper.name
            );
            assert!(out.accepted, "{}: {:?}", gripper.name, out.candidate);
            assert!(out.candidate.plane_error < 1e-6, "{:?}", out.candidate);
            assert!(out.candidate.fitting_error < 2e-5, "{:?}", out.candidate);
            assert!(out.candidate.coverage > 0.99);
        }
    }
}

#[test]
fn grasps_on_a_scanned_box_lie_on_its_top_face() {
    let parcel = Parcel {
        pose: Isometry3::from_parts(
            Translation3::new(0.1, 0.0, 0.15),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3),
        ),
        size: Vector3::new(0.3, 0.2, 0.3),
    };
    let scanner = Scanner {
        origin: Point3::new(-0.6, -0.5, 1.4),
        target: Point3::new(0.1, 0.0, 0.15),
        horizontal_fov: 40f64.to_radians(),
        vertical_fov: 40f64.to_radians(),
        angular_step: 0.35f64.to_radians(),
        range_noise: 0.001,
        max_range: 5.0,
    };
    let scan = scanner.scan(&[parcel.shape(), Shape::Floor { height: 0.0 }], 9);
    // Drop the floor, as clipping would.
    let pts: Vec<Point3<f32>> = scan.points.iter().copied().filter(|p| p.z > 0.01).collect();
    let cloud = CloudIndex::new(&pts)
        .unwrap()
        .with_normals(12, Some(scanner.origin), 1);
    let gripper = SuctionGripper::cup_60();
    let (grasps, stats) = find_suction_grasps(&cloud, &gripper, &Approach::Down, 3).unwrap();
    assert!(stats.accepted > 50, "{stats:?}");
    assert!(!grasps.is_empty());
    let disc = SuctionModel::new(&gripper).full;
    for g in &grasps {
        let z = g.pose.rotation * Vector3::z();
        assert!(z.z < -0.999, "approach axis {z:?} is not straight down");
        assert!(
            (g.pose.translation.z - 0.3).abs() < 0.002,
            "{:?}",
            g.pose.translation
        );
        let share = share_on_one_face(&g.pose, &disc, &[parcel], 0.003);
        assert!(
            share >= 0.95,
            "only {share} of the disc on the top face: {g:?}"
        );
    }
    // Sorted by fitting error, no two within the duplicate distance.
    assert!(
        grasps
            .windows(2)
            .all(|w| w[0].fitting_error <= w[1].fitting_error)
    );
    for (i, a) in grasps.iter().enumerate() {
        for b in &grasps[i + 1..] {
            assert!(
                (a.pose.translation.vector - b.pose.translation.vector).norm()
                    >= gripper.search.min_separation
            );
        }
    }
}

#[test]
fn approaching_from_the_sensor_also_finds_the_side_faces() {
    let parcel = Parcel {
        pose: Isometry3::translation(0.0, 0.0, 0.2),
        size: Vector3::new(0.3, 0.3, 0.4),
    };
    let origin = Point3::new(0.0, -1.2, 0.9);
    let scanner = Scanner {
        origin,
        target: Point3::new(0.0, 0.0, 0.2),
        horizontal_fov: 30f64.to_radians(),
        vertical_fov: 40f64.to_radians(),
        angular_step: 0.3f64.to_radians(),
        range_noise: 0.001,
        max_range: 5.0,
    };
    let scan = scanner.scan(&[parcel.shape(), Shape::Floor { height: 0.0 }], 2);
    let pts: Vec<Point3<f32>> = scan.points.iter().copied().filter(|p| p.z > 0.01).collect();
    let cloud = CloudIndex::new(&pts)
        .unwrap()
        .with_normals(12, Some(origin), 1);
    let gripper = SuctionGripper::cup_60();
    let (grasps, _) = find_suction_grasps(
        &cloud,
        &gripper,
        &Approach::FromSensor(origin.coords.into()),
        4,
    )
    .unwrap();
    let front = grasps
        .iter()
        .filter(|g| (g.pose.rotation * Vector3::z()).y > 0.999)
        .count();
    let top = grasps
        .iter()
        .filter(|g| (g.pose.rotation * Vector3::z()).z < -0.999)
        .count();
    assert!(
        front > 0 && top > 0,
        "front {front}, top {top} of {}",
        grasps.len()
    );
    assert_eq!(front + top, grasps.len());
}

#[test]
fn a_cloud_smaller_than_the_contact_model_is_an_error() {
    let pts: Vec<Point3<f32>> = (0..100)
        .map(|i| Point3::new((i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0))
        .collect();
    let cloud = CloudIndex::new(&pts).unwrap();
    let gripper = SuctionGripper::cup_60();
    let model = SuctionModel::new(&gripper);
    let err = fit_all(
        &cloud,
        &model,
        &[0, 1],
        &Approach::Down,
        &gripper,
        FitMethod::Fast,
        1,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            VisionError::TooFewPoints {
                cloud: "scan",
                have: 100,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("100 points"));
}

#[test]
fn gripper_files_parse_and_bad_values_name_the_field() {
    let g = SuctionGripper::cup_60();
    assert_eq!(g.acceptance.max_fitting_error, 5e-5);
    let p = SuctionGripper::plate();
    assert_eq!(p.contact.semi_axes(), (0.08, 0.04));
    let bad = kiste_vision::suction::SUCTION_CUP_60_RON
        .replace("min_coverage: 0.99", "min_coverage: 1.5");
    let err = SuctionGripper::from_ron(&bad, "cup.ron").unwrap_err();
    assert!(err.to_string().contains("acceptance.min_coverage"), "{err}");
    let unknown =
        kiste_vision::suction::SUCTION_CUP_60_RON.replace("model_spacing", "model_spacin");
    assert!(matches!(
        SuctionGripper::from_ron(&unknown, "cup.ron"),
        Err(VisionError::Parse { .. })
    ));
}
