//! Operators' grasps in the parcel cell (the 1.1 m lance, the KR 150 on a 0.8 m pedestal):
//! one whose approach along a tilted face's normal is blocked is tilted towards the vertical
//! first (the lance leans less towards the wall the normal leans to); one on a top the scan
//! did not see is lifted as a parcel inside the walls.

use std::f64::consts::FRAC_PI_2;
use std::path::Path;
use std::time::{Duration, Instant};

use kiste_collision_model::{HierarchyParams, ToolConfig, ToolPart};
use kiste_planner::bench::{grasp_on_face, radial_yaw};
use kiste_planner::reach::{on_the_floor, scan_lone_parcel};
use kiste_planner::{PickParams, PickPlanner};
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// The parcel cell's planner (`configs/parcel-cell.ron`): pedestal cell, 1.1 m lance, its
/// scan pose.
fn parcel_cell_planner() -> PickPlanner {
    let cell = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/pedestal-cell.ron"
    ));
    let desc = kiste_scene::CellDescription::load(cell).unwrap();
    let lance = ToolConfig {
        tcp: kiste_scene::PoseConfig::from_xyz([0.0, 0.0, 1.1]),
        parts: vec![
            ToolPart {
                name: "lance".into(),
                radius: 0.035,
                from: 0.0,
                to: 1.05,
            },
            ToolPart {
                name: "suction cup".into(),
                radius: 0.03,
                from: 1.05,
                to: 1.1,
            },
        ],
    }
    .build("tool")
    .unwrap();
    let params = PickParams {
        scan_pose: [1.47, -FRAC_PI_2, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0],
        lift_out: 0.0,
        operator_tilt: 0.15,
        ..PickParams::default()
    };
    PickPlanner::for_cell(&desc, lance, params).unwrap()
}

/// A lone parcel of `size` in the container frame at (`x`, `y`), tilted by `tilt` about the
/// container's y axis (its lowest edge on the floor), scanned into `planner`'s snapshot; the
/// operator's grasp on its top face's centre, the cup's x radially out from the robot's base
/// (as `kiste bench reach` grips).
fn lone_tilted_parcel(
    planner: &mut PickPlanner,
    size: Vector3<f64>,
    x: f64,
    y: f64,
    tilt: f64,
) -> kiste_interfaces::picking::GraspCandidate {
    let container = *planner.world().cell().container();
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt);
    let parcel = on_the_floor(&container, x, y, &size, rotation);
    let boxes = scan_lone_parcel(
        &container,
        &parcel,
        &size,
        &HierarchyParams {
            max_depth: 6,
            max_boxes: 4096,
            wall_clearance: 0.025,
            ..HierarchyParams::default()
        },
        &mut Vec::new(),
    );
    planner.set_snapshot_boxes(&boxes);
    let face = container.pose * parcel * Translation3::new(0.0, 0.0, size.z / 2.0);
    let centre = Point3::from(face.translation.vector);
    let base = planner.robot().base().translation.vector;
    grasp_on_face(&face, 0.0, 0.0, radial_yaw(&face, &centre, &base), 1)
}

/// The operator's pick of `grasp` from the scan pose.
fn plan_operator(
    planner: &PickPlanner,
    grasp: &kiste_interfaces::picking::GraspCandidate,
) -> kiste_planner::PickPlan {
    let start = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let deadline = Instant::now() + Duration::from_secs(10);
    planner
        .plan_given(&start, grasp, deadline, &mut rng)
        .expect("a plan for the tilted parcel")
}

#[test]
fn an_operators_grasp_is_tilted_towards_the_vertical_where_its_normal_is_blocked() {
    let mut planner = parcel_cell_planner();
    // 30 x 25 x 20 cm, tilted 0.65 rad (37°), its top rising towards the back wall (its
    // normal leaning to the front, over the robot), by the left wall: along the normal, or
    // tilted by `operator_tilt` towards any of the four turns, the lance meets the wall.
    let grasp = lone_tilted_parcel(
        &mut planner,
        Vector3::new(0.3, 0.25, 0.2),
        0.258,
        0.605,
        -0.65,
    );
    let plan = plan_operator(&planner, &grasp);
    let pose = kiste_scene::component::pose_from_msg(&plan.grasp.pose).unwrap();
    let off_vertical = (pose.rotation * Vector3::z()).angle(&-Vector3::z());
    assert!(
        (off_vertical - (0.65 - 0.15)).abs() < 0.01,
        "the cup goes in {off_vertical} rad off the vertical"
    );
}

#[test]
fn an_operators_grasp_on_a_top_the_scan_did_not_see_is_lifted_inside_the_walls() {
    let mut planner = parcel_cell_planner();
    // 16 x 23 x 33 cm standing on end, its top 7 mm from the front wall: in the laser's
    // shadow behind that wall, so no box of the snapshot holds it. The parcel assumed around
    // the operator's grasp ends at the wall, and the lift straight up along it is free. Beside
    // it stands a parcel 18 cm high, which the scan saw: lower than the face, the lift leaves
    // it (the last parcel of a soak leaned on one so), as it leaves the part of its own top
    // the scan saw.
    let container = *planner.world().cell().container();
    let size = Vector3::new(0.16, 0.23, 0.33);
    let x = -container.inner_size.x / 2.0 + 0.007 + size.x / 2.0;
    let parcel = on_the_floor(&container, x, 0.18, &size, UnitQuaternion::identity());
    let floor = container.wall_thickness;
    let beside = kiste_interfaces::picking::CollisionBox {
        min: [x + size.x / 2.0 - 0.02, 0.08, floor],
        max: [x + size.x / 2.0 + 0.18, 0.3, floor + 0.18],
    };
    // The back edge of its top the laser did see, a box as high as the face plus the margin.
    let top = floor + size.z;
    let edge = kiste_interfaces::picking::CollisionBox {
        min: [x + size.x / 2.0 - 0.04, 0.1, floor],
        max: [x + size.x / 2.0, 0.14, top + 0.02],
    };
    planner.set_snapshot_boxes(&[beside, edge]);
    let face = container.pose * parcel * Translation3::new(0.0, 0.0, size.z / 2.0);
    let centre = Point3::from(face.translation.vector);
    let base = planner.robot().base().translation.vector;
    let grasp = grasp_on_face(&face, 0.0, 0.0, radial_yaw(&face, &centre, &base), 1);
    let est = planner.estimate_parcel(&kiste_scene::component::pose_from_msg(&grasp.pose).unwrap());
    assert!(est.own.is_empty(), "no snapshot box holds the face");
    let plan = plan_operator(&planner, &grasp);
    assert!(plan.waypoints.len() > 2);
}
