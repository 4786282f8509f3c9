//! Shared fixtures: the reference cell and scene, a synthetic top-down scan, IK helpers.

#![allow(dead_code)]

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;

use kiste_collision_model::{CellGeometry, RobotCollider, ToolGeometry};
use kiste_scene::{ObjectKind, Ray, Scene};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// The robot's scan/home pose: tool0 at (1.75, 0, 1.895) pointing down.
pub const HOME: [f64; 6] = [0.0, -FRAC_PI_2, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0];

pub fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

pub fn reference_scene() -> Scene {
    Scene::load_file(&configs().join("cells/reference-scene.ron")).expect("reference scene loads")
}

pub fn reference_cell() -> CellGeometry {
    CellGeometry::load(configs().join("cells/reference-cell.ron")).expect("reference cell loads")
}

pub fn robot(cell: &CellGeometry) -> RobotCollider {
    RobotCollider::kr150(ToolGeometry::suction_cup_60(), cell).expect("KR 150 collider")
}

/// A TCP pose at `p` with the cup pointing straight down (TCP z = world −z).
pub fn down_at(p: Point3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(p.coords),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    )
}

/// IK for a TCP pose near the home configuration; panics (test fixture) if unreachable.
pub fn ik(robot: &RobotCollider, tcp: &Isometry3<f64>) -> [f64; 6] {
    robot
        .ik_tcp(tcp, &HOME)
        .unwrap_or_else(|| panic!("TCP {tcp} not reachable"))
}

/// A top-down scan of the scene's container: vertical rays on a `pitch` grid over the
/// container's footprint (grown by 10 cm), hit points in the world frame.
pub fn top_down_scan(scene: &Scene, pitch: f64) -> Vec<Point3<f64>> {
    let c = scene.container();
    let s = c.inner_size;
    let mut out = Vec::new();
    let nx = ((s.x + 0.2) / pitch) as i32;
    let ny = ((s.y + 0.2) / pitch) as i32;
    for i in 0..=nx {
        for j in 0..=ny {
            let local = Point3::new(
                -s.x / 2.0 - 0.1 + i as f64 * pitch,
                -s.y / 2.0 - 0.1 + j as f64 * pitch,
                3.0,
            );
            let origin = c.pose * local;
            let ray = Ray::new(origin, -Vector3::z(), 5.0);
            if let Some(hit) = scene.cast_ray(&ray) {
                out.push(hit.point);
            }
        }
    }
    out
}

/// Whether a scene object kind is a parcel.
pub fn is_parcel(k: ObjectKind) -> bool {
    matches!(k, ObjectKind::Parcel(_))
}
