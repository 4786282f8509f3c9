//! The scene (which attaches the held parcel relative to its TCP) and the simulated robot's
//! collision check (which carries it at its own TCP) must compute the same TCP, or a held
//! parcel moves relative to the truth by their difference.

use kiste_collision_model::{CellGeometry, RobotCollider, ToolConfig};
use kiste_scene::component::RobotMount;
use nalgebra::{Isometry3, Translation3};

#[test]
fn the_scene_and_the_robot_check_put_the_tcp_at_the_same_place() {
    let cell = CellGeometry::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/reference-cell.ron"
    ))
    .unwrap();
    let tool: ToolConfig = ron::from_str(
        "(tcp: (xyz: (0.0, 0.0, 0.9)), parts: [(name: \"lance\", radius: 0.035, from: 0.0, to: 0.85), (name: \"suction cup\", radius: 0.03, from: 0.85, to: 0.9)])",
    )
    .unwrap();
    let robot = RobotCollider::kr150(tool.build("tool").unwrap(), &cell).unwrap();
    let mount = RobotMount::kr150(Isometry3::identity()).unwrap();
    for q in [
        [-0.416, -1.662, 1.845, 0.209, 1.294, 0.036],
        [0.3, -1.2, 1.4, -0.5, 1.1, 0.7],
        [1.47, -1.2, 1.9, 0.4, 1.6, -0.3],
    ] {
        let scene_tcp = mount.flange_pose(&q).unwrap() * Translation3::new(0.0, 0.0, 0.9);
        let check_tcp = robot.tcp(&q);
        let d = (scene_tcp.translation.vector - check_tcp.translation.vector).norm();
        let a = scene_tcp.rotation.angle_to(&check_tcp.rotation);
        assert!(d < 1e-6 && a < 1e-6, "q {q:?}: {d} m, {a} rad apart");
    }
}
