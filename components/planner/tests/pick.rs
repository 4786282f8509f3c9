//! Pick planning in the reference cell against the snapshot of a simulated top-down scan:
//! the benchmark's small version (JSON fields, every query solved) and the plans' geometry
//! checked independently of the planner (limits, collision-free edges with the query of each
//! part, the grasp reached exactly, the parcel over the drop-off).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use kiste_collision_model::{Query, ToolGeometry};
use kiste_interfaces::picking::{GraspCandidate, PickSegment};
use kiste_planner::bench::{bench_world, random_candidates, run_bench};
use kiste_planner::{PickParams, distance, max_abs_diff};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// The cell's suction lance (`configs/parcel-cell.ron`): the wrist stays above the container.
fn lance() -> ToolGeometry {
    kiste_collision_model::ToolConfig {
        tcp: kiste_scene::PoseConfig::from_xyz([0.0, 0.0, 0.9]),
        parts: vec![
            kiste_collision_model::ToolPart {
                name: "lance".to_owned(),
                radius: 0.035,
                from: 0.0,
                to: 0.85,
            },
            kiste_collision_model::ToolPart {
                name: "suction cup".to_owned(),
                radius: 0.03,
                from: 0.85,
                to: 0.9,
            },
        ],
    }
    .build("tool")
    .unwrap()
}

fn scene_file() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/reference-scene.ron"
    ))
}

/// A planner for the reference cell with the suction cup and an empty snapshot.
fn cell_planner(params: PickParams) -> kiste_planner::PickPlanner {
    let cell = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/reference-cell.ron"
    ));
    let desc = kiste_scene::CellDescription::load(&cell).unwrap();
    kiste_planner::PickPlanner::for_cell(&desc, ToolGeometry::suction_cup_60(), params).unwrap()
}

/// A candidate on every visible face of the bench scene, so a planner has to find the
/// feasible ones.
fn face_candidates(
    world: &kiste_planner::bench::BenchWorld,
    rng: &mut ChaCha8Rng,
) -> Vec<GraspCandidate> {
    world
        .faces
        .iter()
        .flat_map(|(_, f, h)| random_candidates(f, *h, 1, rng))
        .collect()
}

#[test]
fn small_benchmark_solves_every_query_and_reports_its_fields() {
    let (report, plans) = run_bench(&scene_file(), 5, 1, 5.0).unwrap();
    let json = serde_json::to_value(&report).unwrap();
    println!("{}", serde_json::to_string_pretty(&json).unwrap());
    for field in [
        "total",
        "solved",
        "time_to_first_solution_s",
        "planning_s",
        "length_before_shortcut_rad",
        "length_after_shortcut_rad",
        "shortcut_reduction_percent",
        "snapshot_boxes",
        "robot_time_s",
        "robot_time_by_segment_s",
        "robot_time_by_part_s",
    ] {
        assert!(json.get(field).is_some(), "field {field} missing");
    }
    for stat in ["median", "p99"] {
        assert!(json["time_to_first_solution_s"][stat].as_f64().unwrap() > 0.0);
    }
    // Every segment moves the robot; together they are the pick's robot time.
    let t = &report.robot_time_by_segment_s;
    for s in [t.approach, t.transfer, t.retreat] {
        assert!(s.median > 0.1, "{t:?}");
    }
    let sum = t.approach.mean + t.transfer.mean + t.retreat.mean;
    assert!((report.robot_time_s.mean - sum).abs() < 1e-6);
    // So are the seven parts; the lift and the transfer always move it.
    let p = &report.robot_time_by_part_s;
    let parts = [
        p.approach,
        p.straight_approach,
        p.lift,
        p.transfer,
        p.place,
        p.retreat_up,
        p.back,
    ];
    let sum: f64 = parts.iter().map(|s| s.mean).sum();
    assert!((report.robot_time_s.mean - sum).abs() < 1e-6, "{p:?}");
    assert!(p.lift.median > 0.1 && p.transfer.median > 0.1, "{p:?}");
    assert_eq!(report.total, 5);
    assert_eq!(report.solved, report.total, "{:?}", report.failures);
    // Replayed against the true scene (true parcels, the true grasped parcel at the cup),
    // no plan touches anything.
    assert_eq!(
        report.true_scene_contacts, 0,
        "{:?}",
        report.true_scene_contact_list
    );
    assert_eq!(plans.len(), 5);
    assert!(report.snapshot_boxes > 0 && report.visible_parcels > 0);
    for p in &plans {
        assert!(p.length <= p.raw_length + 1e-9);
        assert!(p.first_solution_s <= p.planning_s);
    }
}

#[test]
fn plans_are_collision_free_reach_the_grasp_and_place_over_the_drop_off() {
    let world = bench_world(&scene_file(), PickParams::default()).unwrap();
    let planner = &world.planner;
    let robot = planner.robot();
    let scan = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut planned = 0;
    // A list over all visible faces, so the planner has to find the feasible ones.
    let candidates = face_candidates(&world, &mut rng);
    for skip in 0..3 {
        let deadline = Instant::now() + Duration::from_secs(10);
        let plan = planner
            .plan(&scan, &candidates[skip * 2..], deadline, &mut rng)
            .unwrap_or_else(|f| panic!("no plan: {:?}", f.reasons));
        planned += 1;
        let wps = &plan.waypoints;
        assert!(wps.len() <= planner.params().max_waypoints);
        assert!(wps.iter().all(|w| planner.within_limits(&w.position)));
        assert_eq!(wps[0].position, scan, "starts at the start");
        assert_eq!(wps.last().unwrap().position, scan, "ends at the scan pose");
        // Segments in order, each starting where the previous ended, ending with a stop.
        let seg: Vec<u32> = wps.iter().map(|w| w.segment).collect();
        assert!(seg.windows(2).all(|s| s[0] <= s[1]));
        for s in [
            PickSegment::Approach,
            PickSegment::Transfer,
            PickSegment::Retreat,
        ] {
            let idx: Vec<usize> = (0..wps.len()).filter(|&i| seg[i] == s as u32).collect();
            assert!(idx.len() >= 2, "{s:?} has waypoints");
            assert_eq!(wps[*idx.last().unwrap()].stop, 1, "{s:?} ends at rest");
        }
        let approach_end = seg.iter().rposition(|&s| s == 0).unwrap();
        let q_grasp = wps[approach_end].position;
        assert_eq!(
            wps[approach_end + 1].position,
            q_grasp,
            "transfer starts at the grasp"
        );
        // The grasp is reached exactly, with the cup axis along the grasp's z.
        let g = kiste_scene::component::pose_from_msg(&plan.grasp.pose).unwrap();
        let tcp = robot.tcp(&q_grasp);
        assert!((tcp.translation.vector - g.translation.vector).norm() < 1e-6);
        assert!(tcp.rotation.angle_to(&g.rotation) < 1e-6);
        // The place pose: the TCP over the drop-off table, the held parcel above its top.
        let transfer_end = seg.iter().rposition(|&s| s == 1).unwrap();
        let place = robot.tcp(&wps[transfer_end].position);
        let (tx, ty) = (place.translation.x, place.translation.y);
        assert!(
            (tx - 0.2).abs() < 0.4 && (ty + 1.9).abs() < 0.5,
            "over the table: {tx} {ty}"
        );
        assert!(place.translation.z > 0.75);
        // Every motion is free for the robot with its gripper (the straight approach with the
        // cup on the surface excepted: checked with the grasp zone), the transfer also with
        // the held parcel.
        // The final approach and the lift were checked without the grasped parcel's own
        // boxes; every other box (taller neighbours included) stays an obstacle.
        let cleared = planner.world_without(&plan.grasped_boxes);
        // The lift is checked without the lower boxes beside the parcel too.
        assert!(
            plan.grasped_boxes
                .iter()
                .all(|b| plan.lift_cleared_boxes.contains(b))
        );
        let lift_world = planner.world_without(&plan.lift_cleared_boxes);
        assert!(!plan.grasped_boxes.is_empty());
        let approach_q = Query::default();
        let touching = Query {
            tool_tip_clearance: planner.params().tip_clearance,
            ..Query::default()
        };
        let holding = plan.lift_query;
        let transfer_q = plan.transfer_query;
        let (lh, th) = (holding.held.unwrap(), transfer_q.held.unwrap());
        assert!(th.size.x >= lh.size.x - 1e-9 && th.size.y >= lh.size.y - 1e-9);
        let transfer_world = if plan.transfer_cleared {
            &cleared
        } else {
            planner.world()
        };
        let after = Query::default();
        // The lift: from the grasp until the TCP is `lift_height` above it.
        let lift_end = (approach_end + 2..wps.len())
            .find(|&i| {
                robot.tcp(&wps[i].position).translation.z
                    >= g.translation.z + planner.params().lift_height - 1e-6
            })
            .unwrap();
        // The straight lift goes on until the largest assumed parcel below the cup clears
        // the container's rim, so that the transfer starts above the walls.
        let container = planner.world().cell().container();
        let rim = (planner.world().container_pose()
            * nalgebra::Point3::new(0.0, 0.0, container.wall_thickness + container.inner_size.z))
        .z;
        let params = planner.params();
        let clear = rim + params.parcel_height + params.rim_clearance.unwrap();
        let lift_top = (approach_end + 1..wps.len())
            .take_while(|&i| {
                let t = robot.tcp(&wps[i].position).translation;
                (t.x - g.translation.x).hypot(t.y - g.translation.y) < 1e-3
            })
            .map(|i| robot.tcp(&wps[i].position).translation.z)
            .fold(f64::MIN, f64::max);
        assert!(
            lift_top >= clear - 1e-6,
            "lifted to {lift_top:.3} m, the parcel clears the rim from {clear:.3} m"
        );
        let step = planner.params().rrt.check_step;
        // The straight approach: the waypoints before the grasp with the TCP on its axis.
        let on_axis = |q: &[f64; 6]| {
            let p = g.inverse() * robot.tcp(q);
            p.translation.x.hypot(p.translation.y) < 1e-6
        };
        let pre_index = (0..approach_end)
            .rev()
            .take_while(|&i| on_axis(&wps[i].position))
            .last()
            .unwrap();
        let part = |i: usize| match seg[i + 1] {
            0 if i >= pre_index => (&cleared, &touching),
            0 => (planner.world(), &approach_q),
            1 if i < lift_end => (&lift_world, &holding),
            1 => (transfer_world, &transfer_q),
            _ => (planner.world(), &after),
        };
        // Straight joint-space moves (stop to stop) are checked as lines; blended runs below.
        for i in 0..wps.len() - 1 {
            if wps[i].stop == 0 || wps[i + 1].stop == 0 {
                continue;
            }
            let (a, b) = (&wps[i].position, &wps[i + 1].position);
            let (w, q) = part(i);
            assert!(
                robot.segment_free(w, a, b, step, q).unwrap(),
                "edge {i} ({:?}) collides: {:?}",
                seg[i + 1],
                robot
                    .first_collision_on_segment(w, a, b, step, q)
                    .unwrap()
                    .map(|(t, c)| (t, robot.describe(w, &c)))
            );
        }
        // A stream lost on a stop-to-stop edge brakes the robot along it, past its end if it
        // was slowing down for it: free there too.
        let model = &planner.params().execution;
        for i in 0..wps.len() - 1 {
            if wps[i].stop == 0 || wps[i + 1].stop == 0 {
                continue;
            }
            let (w, q) = part(i);
            let check = kiste_planner::Checker {
                robot,
                world: w,
                query: *q,
            };
            let (a, b) = (&wps[i].position, &wps[i + 1].position);
            assert!(
                model.stops_free(&check, a, &[*b], step).unwrap(),
                "a stop on edge {i} ({:?}) brakes into an obstacle",
                seg[i + 1]
            );
        }
        // Every blended run (waypoints with stop 0 up to the stop that ends it), as the
        // motion generator's own follower runs it from rest at the waypoint before, is free
        // with the query of its part: the robot's real motion, not only the polyline.
        // (A run at the very start begins at the robot's own position, its first waypoint.)
        let mut blended = 0;
        let mut i = 0;
        while i + 1 < wps.len() {
            let first = if i == 0 && wps[0].stop == 0 { 0 } else { i + 1 };
            if wps[first].stop == 1 {
                i += 1;
                continue;
            }
            let end = (first..wps.len()).find(|&k| wps[k].stop == 1).unwrap();
            let run: Vec<[f64; 6]> = wps[first..=end].iter().map(|w| w.position).collect();
            let config = kiste_motion_generator::config::GeneratorConfig {
                cycle_time: 0.012,
                max_waypoints: run.len(),
                limits: kiste_motion_generator::limits::JointLimits::kr150(),
            };
            let at_rest = kiste_motion_generator::state::JointState::at_rest(wps[i].position);
            let mut f =
                kiste_motion_generator::follower::PathFollower::new(&config, &at_rest).unwrap();
            f.set_path(&kiste_motion_generator::follower::Path {
                id: 1,
                waypoints: &run,
                speed_scale: plan.speed_scale,
                mode: kiste_motion_generator::follower::PathMode::Blend,
            })
            .unwrap();
            // A straight part's run (the approach onto the face, the place, the retreat up:
            // straight lines in Cartesian space) keeps its TCP within the tolerance of its
            // line, however few of its waypoints it runs through.
            let straight = matches!(plan.waypoint_parts[end], 1 | 4 | 5);
            let (line_a, line_b) = (
                robot.tcp(&wps[i].position).translation.vector,
                robot.tcp(&wps[end].position).translation.vector,
            );
            let off_line = |q: &[f64; 6]| {
                let p = robot.tcp(q).translation.vector;
                let ab = line_b - line_a;
                let t = ((p - line_a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                (line_a + ab * t - p).norm()
            };
            // Heading for waypoint `first + h`, the robot is on the edge into it.
            let mut last = wps[i].position;
            let mut heading = first;
            loop {
                let sp = *f.update();
                if straight {
                    let off = off_line(&sp.position);
                    assert!(
                        off <= planner.params().straight_tolerance + 1e-6,
                        "straight run {first}..={end} ({:?}) leaves its line by {off} m",
                        seg[end]
                    );
                }
                let now = first + sp.progress.waypoint.min(run.len() - 1);
                for h in [heading, now] {
                    let (w, q) = part(h.max(1) - 1);
                    assert!(
                        robot.segment_free(w, &last, &sp.position, step, q).unwrap(),
                        "blended run {first}..={end} collides heading for {h} ({:?})",
                        seg[h]
                    );
                }
                last = sp.position;
                heading = now;
                if sp.state == kiste_motion_generator::follower::MotionState::Done {
                    break;
                }
            }
            assert!(max_abs_diff(&last, &wps[end].position) < 1e-9);
            blended += 1;
            i = end;
        }
        assert_eq!(blended, plan.blended_runs.0);
        // Straight parts are straight in Cartesian space: the approach's TCP stays on the
        // grasp's z axis.
        for w in &wps[pre_index..=approach_end] {
            let p = g.inverse() * robot.tcp(&w.position);
            assert!(p.translation.x.hypot(p.translation.y) < 1e-6);
            assert!(
                p.translation.z <= 1e-9
                    && p.translation.z >= -planner.params().approach_distance - 1e-6
            );
        }
        assert!(
            wps.windows(2)
                .all(|w| max_abs_diff(&w[0].position, &w[1].position) <= 3.5)
        );
        assert!(plan.length > 0.0 && plan.length >= distance(&scan, &q_grasp));
    }
    assert_eq!(planned, 3);
    // The gripper the bench uses is the configured default.
    assert_eq!(robot.tool(), &ToolGeometry::suction_cup_60());
}

#[test]
fn no_candidate_and_infeasible_candidates_are_reported() {
    let world = bench_world(&scene_file(), PickParams::default()).unwrap();
    let planner = &world.planner;
    let scan = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let deadline = Instant::now() + Duration::from_secs(2);
    let empty = planner.plan(&scan, &[], deadline, &mut rng).unwrap_err();
    assert_eq!(empty.tried, 0);
    // A grasp under the container floor and one with a NaN pose.
    let mut below = random_candidates(&world.faces[0].1, world.faces[0].2, 1, &mut rng)[0];
    below.pose.z = -0.5;
    let mut nan = below;
    nan.pose.qw = f64::NAN;
    let f = planner
        .plan(&scan, &[below, nan], deadline, &mut rng)
        .unwrap_err();
    assert_eq!(f.tried, 2);
    assert_eq!(f.reasons[1].1, kiste_planner::CandidateFailure::BadPose);
}

/// With `sensor_view` a pick ends where its straight retreat from the place pose leaves the
/// robot out of that volume (the next scan is taken there, the next pick starts there); a
/// volume the retreat's end reaches into sends the robot back to the scan pose.
#[test]
fn a_pick_ends_out_of_the_sensors_view_where_its_retreat_does() {
    use kiste_collision_model::Aabb;
    use nalgebra::Point3;
    // Over the container (x 1.4..2.6 m inside, rim included), up to the laser above its
    // front edge (1.0, 0, 2.9).
    let over_container = Aabb::new(Point3::new(0.9, -0.9, 0.0), Point3::new(2.8, 0.9, 3.0));
    let params = PickParams {
        sensor_view: Some(over_container),
        ..PickParams::default()
    };
    let world = bench_world(&scene_file(), params.clone()).unwrap();
    let planner = &world.planner;
    let robot = planner.robot();
    let scan = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let candidates = face_candidates(&world, &mut rng);
    let deadline = || Instant::now() + Duration::from_secs(10);
    let plan = planner
        .plan(&scan, &candidates, deadline(), &mut rng)
        .unwrap_or_else(|f| panic!("no plan: {:?}", f.reasons));
    assert!(plan.ends_out_of_view);
    let wps = &plan.waypoints;
    let end = wps.last().unwrap();
    assert_ne!(end.position, scan, "no way back to the scan pose");
    assert_eq!(
        (end.segment, end.stop),
        (PickSegment::Retreat as u32, 1),
        "ends the retreat at rest"
    );
    assert!(!robot.reaches_into(&end.position, &over_container, params.padding));
    // The retreat is the straight line up from the place pose and nothing else: the TCP
    // ends `approach_distance` above where it let go, the cup's axis unchanged.
    let place = wps
        .iter()
        .position(|w| w.segment == PickSegment::Retreat as u32)
        .unwrap();
    let (at_place, at_end) = (robot.tcp(&wps[place].position), robot.tcp(&end.position));
    let rise = at_end.translation.vector - at_place.translation.vector;
    assert!((rise - nalgebra::Vector3::z() * params.approach_distance).norm() < 1e-6);
    assert!(at_end.rotation.angle_to(&at_place.rotation) < 1e-6);
    // The next pick starts there.
    let next = planner
        .plan(&end.position, &candidates, deadline(), &mut rng)
        .unwrap_or_else(|f| panic!("no second plan: {:?}", f.reasons));
    assert_eq!(next.waypoints[0].position, end.position);
    // A view that takes in the drop-off table too: back to the scan pose, as without one.
    let with_table = Aabb::new(Point3::new(-1.0, -3.0, 0.0), Point3::new(2.8, 0.9, 3.0));
    let world = bench_world(
        &scene_file(),
        PickParams {
            sensor_view: Some(with_table),
            ..PickParams::default()
        },
    )
    .unwrap();
    let plan = world
        .planner
        .plan(&scan, &candidates, deadline(), &mut rng)
        .unwrap_or_else(|f| panic!("no plan: {:?}", f.reasons));
    assert!(!plan.ends_out_of_view);
    assert_eq!(plan.waypoints.last().unwrap().position, scan);
}

#[test]
fn picks_are_deterministic_with_a_seed_and_the_budget_is_kept() {
    let world = bench_world(&scene_file(), PickParams::default()).unwrap();
    let planner = &world.planner;
    let scan = planner.params().scan_pose;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let candidates = face_candidates(&world, &mut rng);
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let deadline = Instant::now() + Duration::from_secs(30);
        planner
            .plan(&scan, &candidates, deadline, &mut rng)
            .unwrap()
    };
    let (a, b) = (run(4), run(4));
    assert_eq!(a.waypoints, b.waypoints);
    assert_eq!(
        (a.rank, a.raw_length, a.length),
        (b.rank, b.raw_length, b.length)
    );
    // A budget that has already run out: no candidate is planned, the failure says so.
    let f = planner
        .plan(&scan, &candidates, Instant::now(), &mut rng)
        .unwrap_err();
    assert_eq!(f.tried, 0, "{:?}", f.reasons);
}

/// A parcel whose top is tilted by about 11° (boxes of 5 cm whose tops rise 1 cm each) and
/// a lower neighbour beside it: every box of the tilted top is the grasped parcel's own
/// (a flat tolerance of 3 cm around the box under the cup would stop after two boxes), the
/// neighbour's box is below the face's plane (no obstacle on the straight lift).
#[test]
fn a_tilted_top_is_followed_to_its_low_edge_and_lower_neighbours_are_below_it() {
    use kiste_interfaces::picking::CollisionBox;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let mut planner = cell_planner(PickParams::default());
    let slope = 0.2;
    let mut boxes: Vec<CollisionBox> = (0..6)
        .map(|i| {
            let x0 = -0.15 + 0.05 * i as f64;
            CollisionBox {
                min: [x0, -0.1, 0.02],
                max: [x0 + 0.05, 0.1, 0.6 + slope * (x0 + 0.05) + 0.01],
            }
        })
        .collect();
    // The neighbour: 10 cm lower, beside the low edge.
    boxes.push(CollisionBox {
        min: [-0.2, -0.1, 0.02],
        max: [-0.15, 0.1, 0.5],
    });
    planner.set_snapshot_boxes(&boxes);
    let container = *planner.world().container_pose();
    // The grasp at the face's centre, the cup along the face's inward normal.
    let normal = Vector3::new(-slope, 0.0, 1.0).normalize();
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &-normal).unwrap();
    let grasp = container * Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.6), rot);
    let est = planner.estimate_parcel(&grasp);
    let mut own = est.own.clone();
    own.sort_unstable();
    assert_eq!(own, vec![0, 1, 2, 3, 4, 5], "the whole tilted top");
    assert_eq!(est.below, vec![6], "the lower neighbour");
    // The same top taken as level (the grasp straight down) stops at the tolerance.
    let level = container
        * Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.6),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
    assert!(planner.estimate_parcel(&level).own.len() < 6);
}

#[test]
fn the_flat_top_gives_up_its_side_facing_a_taller_neighbour_unless_that_may_rest_on_it() {
    use kiste_interfaces::picking::CollisionBox;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    // A 30 x 20 cm flat top at 0.6 m with a taller neighbour in a 4 x 4 cm notch at its
    // corner: the rectangle around the flat top reaches over the neighbour's column.
    let boxes = [
        CollisionBox {
            min: [-0.15, -0.1, 0.02],
            max: [0.11, 0.1, 0.6],
        },
        CollisionBox {
            min: [0.11, -0.1, 0.02],
            max: [0.15, 0.06, 0.6],
        },
        CollisionBox {
            min: [0.11, 0.06, 0.02],
            max: [0.15, 0.1, 0.75],
        },
    ];
    let plan_with = |lift_guard: f64| {
        let mut planner = cell_planner(PickParams {
            lift_guard,
            ..PickParams::default()
        });
        planner.set_snapshot_boxes(&boxes);
        let container = *planner.world().container_pose();
        let grasp = container
            * Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.6),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            );
        // The lift holds the parcel as the flat top less its +x strip beside the neighbour
        // (cutting +x keeps 26 x 20 cm, cutting +y 30 x 16 cm), the boxes being grown by the
        // snapshot margin: 2 margins less on each side, and on the cut side ending at the
        // neighbour's box.
        let est = planner.estimate_parcel(&grasp);
        let margin = planner.params().snapshot_margin;
        assert!(
            (est.lift.size.x - (0.26 - 2.0 * margin)).abs() < 1e-6
                && (est.lift.size.y - (0.2 - 4.0 * margin)).abs() < 1e-6,
            "{:?}",
            est.lift.size
        );
        // Lifted straight up, the carried parcel (40 cm deep under the grasp) clears the
        // neighbour's top by the padding and 5 mm after 0.75 - (0.6 - 0.4) m and those.
        let padding = planner.params().padding;
        assert!(
            (est.clear_rise - (0.75 + padding + 0.005 - 0.2)).abs() < 1e-9,
            "{}",
            est.clear_rise
        );
        let candidate = GraspCandidate {
            pose: kiste_scene::component::pose_to_msg(&grasp),
            ..GraspCandidate::default()
        };
        let scan = planner.params().scan_pose;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        planner.plan(
            &scan,
            &[candidate],
            Instant::now() + Duration::from_secs(20),
            &mut rng,
        )
    };
    plan_with(0.0)
        .unwrap_or_else(|f| panic!("beside the neighbour, the pick plans: {:?}", f.reasons));
    // Within the lift guard of the flat top, the neighbour may lie on the parcel's hidden
    // edge: the strategy's grasp is refused.
    let refused = plan_with(0.01).expect_err("the neighbour may rest on the parcel");
    assert!(
        matches!(
            refused.reasons[..],
            [(0, kiste_planner::CandidateFailure::NoLift)]
        ),
        "{:?}",
        refused.reasons
    );
}

#[test]
fn a_parcel_beside_a_wall_is_lifted_at_its_body_and_a_low_one_over_the_rim() {
    use kiste_interfaces::picking::CollisionBox;
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
    let lance = lance();
    let desc = kiste_scene::CellDescription::load(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/reference-cell.ron"
    )))
    .unwrap();
    // A 14 cm wide top at 0.45 m against the container's +x wall (inner x up to 0.6 m), 30 cm
    // long: narrower than the smallest footprint a carried parcel is estimated with. Tilted,
    // it rises towards the wall.
    let plan_tilted = |tilt: f64, top: f64, x: f64| {
        let mut planner =
            kiste_planner::PickPlanner::for_cell(&desc, lance.clone(), PickParams::default())
                .unwrap();
        let rise = tilt.tan() * 0.14;
        let boxes: Vec<CollisionBox> = (0..7)
            .map(|i| {
                let x0 = x - 0.07 + 0.02 * i as f64;
                CollisionBox {
                    min: [x0, -0.15, 0.02],
                    max: [x0 + 0.02, 0.15, top + rise * (i as f64 + 1.0) / 7.0],
                }
            })
            .collect();
        planner.set_snapshot_boxes(&boxes);
        let container = *planner.world().container_pose();
        // The cup along the face's normal, at the top's middle.
        let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI - tilt);
        let grasp =
            container * Isometry3::from_parts(Translation3::new(x, 0.0, top + rise / 2.0), rot);
        let candidate = GraspCandidate {
            pose: kiste_scene::component::pose_to_msg(&grasp),
            ..GraspCandidate::default()
        };
        let scan = planner.params().scan_pose;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let plan = planner.plan(
            &scan,
            &[candidate],
            Instant::now() + Duration::from_secs(20),
            &mut rng,
        );
        (plan, grasp, container, planner)
    };
    // Level, the box stands on its top's footprint: lifted along the wall, and carried at
    // least as its whole top (the flat top, up to 2 cm from the wall, is the parcel's).
    let (plan, grasp, container, _) = plan_tilted(0.0, 0.45, 0.51);
    let plan = plan.unwrap_or_else(|f| panic!("the level parcel lifts: {:?}", f.reasons));
    let held = grasp * plan.held.grip;
    let wall_side = held.inverse_transform_point(&(container * Point3::new(0.57, 0.0, 0.4)));
    let h = plan.held.half_extents();
    assert!(
        (0..3).all(|k| wall_side[k].abs() <= h[k]),
        "the carried parcel ends short of its top's wall side: {:?}",
        plan.held
    );
    // Tilted 35°, rising towards the wall, the box under the face would reach into the wall
    // (its depth times the sine of the tilt beyond the top's edge by it). It lies in the
    // container, so it reaches the wall at most: moved off the wall first, then lifted.
    let (plan, grasp, container, planner) = plan_tilted(0.6, 0.45, 0.51);
    let plan = plan.unwrap_or_else(|f| panic!("the steep parcel lifts: {:?}", f.reasons));
    let g = container.inverse() * Point3::from(grasp.translation.vector);
    let robot = planner.robot();
    let early: Vec<Point3<f64>> = plan
        .waypoints
        .iter()
        .filter(|w| w.segment == kiste_interfaces::picking::PickSegment::Transfer as u32)
        .map(|w| container.inverse() * Point3::from(robot.tcp(&w.position).translation.vector))
        .take_while(|t| t.z < g.z + 0.3)
        .collect();
    assert!(
        early.iter().any(|t| t.x < g.x - 0.01),
        "off the wall before it rises: {early:?}"
    );
    // In the middle, 13 cm above the container floor, the parcel is no deeper than that: the
    // lift ends with
    // it 5 cm above the rim (the transfer starts outside the container), not `parcel_height`
    // (0.4 m) above it, which was out of reach.
    let (plan, grasp, _, planner) = plan_tilted(0.0, 0.15, 0.0);
    let plan = plan.unwrap_or_else(|f| panic!("the low parcel lifts: {:?}", f.reasons));
    let robot = planner.robot();
    let lifted = plan
        .waypoints
        .iter()
        .filter(|w| w.segment == kiste_interfaces::picking::PickSegment::Transfer as u32)
        .map(|w| robot.tcp(&w.position).translation.vector)
        .take_while(|t| (t.xy() - grasp.translation.vector.xy()).norm() < 0.01)
        .map(|t| t.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let rim = 1.22;
    let depth = grasp.translation.z - 0.02;
    assert!(
        lifted - depth >= rim + 0.05 - 1e-3,
        "the lift ends at {lifted:.3} m: the parcel's bottom {:.3} m",
        lifted - depth
    );
}

#[test]
fn a_parcel_seen_within_the_wall_clearance_is_moved_off_the_wall_before_it_is_lifted() {
    use kiste_interfaces::picking::{CollisionBox, PickSegment};
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
    let desc = kiste_scene::CellDescription::load(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/reference-cell.ron"
    )))
    .unwrap();
    // A 14 x 30 cm flat top at 0.45 m whose points end 1 cm from the container's +x wall
    // (inner x up to 0.6 m): with 2.5 cm of wall clearance the parcel may reach the wall.
    // A top rising by `slope` towards the wall is gripped along its normal.
    // `n` boxes 2 cm wide, gripped `inset` from the top's edge at the wall.
    let tilted_at = |x_max: f64, n: usize, inset: f64, slope: f64, params: PickParams| {
        let mut planner = kiste_planner::PickPlanner::for_cell(&desc, lance(), params).unwrap();
        let x = x_max - inset;
        let mut boxes: Vec<CollisionBox> = (0..n)
            .map(|i| {
                let x0 = x_max - 0.02 * n as f64 + 0.02 * i as f64;
                let high = if slope > 0.0 { x0 + 0.02 } else { x0 };
                CollisionBox {
                    min: [x0, -0.15, 0.02],
                    max: [x0 + 0.02, 0.15, 0.45 + slope * (high - x)],
                }
            })
            .collect();
        // The floor between the top and the wall, seen (where nothing at all is seen, the
        // top may go on to the wall unseen).
        boxes.push(CollisionBox {
            min: [x_max, -0.15, 0.02],
            max: [0.6, 0.15, 0.035],
        });
        planner.set_snapshot_boxes(&boxes);
        let container = *planner.world().container_pose();
        let normal = Vector3::new(-slope, 0.0, 1.0).normalize();
        let down = UnitQuaternion::rotation_between(&Vector3::z(), &-normal).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
        });
        let grasp = container * Isometry3::from_parts(Translation3::new(x, 0.0, 0.45), down);
        let candidate = GraspCandidate {
            pose: kiste_scene::component::pose_to_msg(&grasp),
            ..GraspCandidate::default()
        };
        let scan = planner.params().scan_pose;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let plan = planner.plan(
            &scan,
            &[candidate],
            Instant::now() + Duration::from_secs(20),
            &mut rng,
        );
        let plan = plan.unwrap_or_else(|f| panic!("the parcel lifts: {:?}", f.reasons));
        // The TCP of the lift's waypoints, in the container frame.
        let robot = planner.robot();
        let lift: Vec<Point3<f64>> = plan
            .waypoints
            .iter()
            .filter(|w| w.segment == PickSegment::Transfer as u32)
            .map(|w| container.inverse() * Point3::from(robot.tcp(&w.position).translation.vector))
            .take_while(|t| t.z < 1.0)
            .collect();
        (lift, x)
    };
    let plan_at = |x_max: f64, params: PickParams| tilted_at(x_max, 7, 0.07, 0.0, params);
    let clearance = PickParams {
        wall_clearance: 0.025,
        ..PickParams::default()
    };
    let (lift, x) = plan_at(0.59, clearance.clone());
    // Off the wall first — by the clearance less the gap seen (1 cm, the estimate 5 mm in),
    // and 1 cm more — and straight up from there.
    let off = x - lift.last().unwrap().x;
    assert!(
        off > 0.025 - 0.015 + 0.01 - 1e-3,
        "moved {off:.4} m off the wall: {lift:?}"
    );
    let rising: Vec<&Point3<f64>> = lift.iter().filter(|t| t.z > 0.5).collect();
    assert!(rising.len() >= 2, "{lift:?}");
    assert!(
        rising.iter().all(|t| (t.x - rising[0].x).abs() < 1e-3),
        "straight up once off the wall: {lift:?}"
    );
    // 4 cm from the wall the parcel is lifted straight up at once.
    let (lift, x) = plan_at(0.56, clearance.clone());
    assert!(lift.iter().all(|t| (t.x - x).abs() < 1e-3), "{lift:?}");
    // A 20 cm top 5 cm from the wall, gripped 15 cm from that edge, lifts straight up as a
    // level top...
    let (lift, x) = tilted_at(0.55, 10, 0.15, 0.0, clearance.clone());
    assert!(lift.iter().all(|t| (t.x - x).abs() < 1e-3), "{lift:?}");
    // ... but tilted by 14° (rising towards the wall), the body under it may reach the wall,
    // though the carried size (30 cm around the grasp) does not: off the wall first, by the
    // clearance less the gap of the body (cut to the container's inside: 5 mm, less the
    // estimate's 5 mm tolerance) and 1 cm.
    let (lift, x) = tilted_at(0.55, 10, 0.15, 0.25, clearance);
    let off = x - lift.last().unwrap().x;
    assert!(
        off > 0.025 - 0.01 + 0.01 - 1e-3,
        "moved {off:.4} m off the wall: {lift:?}"
    );
    // Without a clearance (no points near the wall taken for the wall's), a top seen to 1 cm
    // from the wall — more than the centimetre a seen top may end short of the parcel's
    // edge — goes straight up too.
    let (lift, x) = plan_at(
        0.59,
        PickParams {
            wall_clearance: 0.0,
            ..PickParams::default()
        },
    );
    assert!(lift.iter().all(|t| (t.x - x).abs() < 1e-3), "{lift:?}");
}

#[test]
fn an_operators_grasp_is_planned_without_the_lift_guard_but_with_every_collision_check() {
    use kiste_interfaces::picking::CollisionBox;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    // A 30 x 20 cm flat top at 0.6 m; 5 mm beside it a neighbour 15 cm taller, which may
    // rest on the parcel's hidden edge as far as the scan can tell.
    let top = CollisionBox {
        min: [-0.15, -0.1, 0.02],
        max: [0.15, 0.1, 0.6],
    };
    let neighbour = CollisionBox {
        min: [-0.15, 0.105, 0.02],
        max: [0.15, 0.3, 0.75],
    };
    let mut planner = cell_planner(PickParams {
        lift_guard: 0.01,
        ..PickParams::default()
    });
    planner.set_snapshot_boxes(&[top, neighbour]);
    let container = *planner.world().container_pose();
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let grasp_at = |z: f64| GraspCandidate {
        pose: kiste_scene::component::pose_to_msg(
            &(container * Isometry3::from_parts(Translation3::new(0.0, 0.0, z), down)),
        ),
        ..GraspCandidate::default()
    };
    let scan = planner.params().scan_pose;
    let deadline = || Instant::now() + Duration::from_secs(20);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let ranked = planner
        .plan(&scan, &[grasp_at(0.6)], deadline(), &mut rng)
        .expect_err("the guard refuses the ranked grasp");
    assert!(
        matches!(
            ranked.reasons[..],
            [(0, kiste_planner::CandidateFailure::NoLift)]
        ),
        "{:?}",
        ranked.reasons
    );
    // The operator has seen that nothing rests on the parcel: the same grasp is planned.
    let plan = planner
        .plan_given(&scan, &grasp_at(0.6), deadline(), &mut rng)
        .unwrap_or_else(|f| panic!("the operator's grasp plans: {:?}", f.reasons));
    assert!(plan.waypoints.len() > 2);
    // Still checked: a grasp 10 cm inside the top is a cup driven into the parcel.
    let into = planner
        .plan_given(&scan, &grasp_at(0.5), deadline(), &mut rng)
        .expect_err("the cup cannot go into the parcel");
    assert!(
        matches!(
            into.reasons[..],
            [(0, kiste_planner::CandidateFailure::NoApproach)]
        ),
        "{:?}",
        into.reasons
    );
}

#[test]
fn a_way_back_onto_a_plan_is_checked_as_the_part_it_rejoins() {
    use kiste_planner::pick::ReconnectFailure;
    let world = bench_world(&scene_file(), PickParams::default()).unwrap();
    let planner = &world.planner;
    let robot = planner.robot();
    let scan = planner.params().scan_pose;
    let step = planner.params().rrt.check_step;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let candidates = face_candidates(&world, &mut rng);
    let deadline = || Instant::now() + Duration::from_secs(5);
    let plan = planner
        .plan(&scan, &candidates, deadline(), &mut rng)
        .unwrap_or_else(|f| panic!("no plan: {:?}", f.reasons));
    let wps = &plan.waypoints;
    assert_eq!(plan.waypoint_parts.len(), wps.len());
    let free_with = |w: &kiste_collision_model::CollisionWorld, q: &Query, path: &[[f64; 6]]| {
        path.windows(2)
            .all(|e| robot.segment_free(w, &e[0], &e[1], step, q).unwrap())
    };

    // Braked off the transfer between two of its free-space waypoints, carrying the parcel:
    // back onto the waypoint it was heading for, every edge free with the held parcel.
    let k = (1..wps.len())
        .find(|&k| plan.waypoint_parts[k] == 3 && plan.waypoint_parts[k - 1] == 3)
        .expect("a free-space transfer edge");
    let (a, b) = (wps[k - 1].position, wps[k].position);
    let mut braked = kiste_planner::lerp(&a, &b, 0.5);
    braked[1] -= 0.04;
    braked[2] += 0.03;
    let way = planner
        .reconnect(
            kiste_planner::Rejoin::Plan(&plan),
            &braked,
            &b,
            PickSegment::Transfer,
            deadline(),
            &mut rng,
        )
        .unwrap();
    assert_eq!(*way.last().unwrap(), b);
    let mut path = vec![braked];
    path.extend_from_slice(&way);
    let transfer_world = if plan.transfer_cleared {
        planner.world_without(&plan.grasped_boxes)
    } else {
        planner.world().clone()
    };
    assert!(free_with(&transfer_world, &plan.transfer_query, &path));
    // The plan lost (the planner restarted) and made again for its grasp: its free-space
    // paths may differ, and the way back is checked with every check of the transfer, the
    // held parcel among them.
    let remade = planner
        .plan(&scan, &[plan.grasp], deadline(), &mut rng)
        .unwrap_or_else(|f| panic!("not made again: {:?}", f.reasons));
    let way = planner
        .reconnect(
            kiste_planner::Rejoin::Remade(&remade),
            &braked,
            &b,
            PickSegment::Transfer,
            deadline(),
            &mut rng,
        )
        .unwrap();
    assert_eq!(*way.last().unwrap(), b);
    let mut path = vec![braked];
    path.extend_from_slice(&way);
    assert!(free_with(&transfer_world, &remade.transfer_query, &path));
    assert_eq!(remade.transfer_query, plan.transfer_query);

    // From over the drop-off back down into the container to the grasp's final approach: the
    // straight joint-space line sweeps the lance through the container, so the way goes
    // around; checked as the approach was (the grasped column cleared, the cup touching).
    let approach_end = wps.iter().rposition(|w| w.segment == 0).unwrap();
    let goal = wps[approach_end - 1].position;
    assert_eq!(
        plan.waypoint_parts[approach_end - 1],
        1,
        "on the straight approach"
    );
    let touching = Query {
        tool_tip_clearance: planner.params().tip_clearance,
        ..Query::default()
    };
    let cleared = planner.world_without(&plan.grasped_boxes);
    let over_drop = wps[wps.iter().rposition(|w| w.segment == 1).unwrap()].position;
    assert!(
        !robot
            .segment_free(&cleared, &over_drop, &goal, step, &touching)
            .unwrap(),
        "the straight line is blocked (else this case checks nothing)"
    );
    let way = planner
        .reconnect(
            kiste_planner::Rejoin::Plan(&plan),
            &over_drop,
            &goal,
            PickSegment::Approach,
            deadline(),
            &mut rng,
        )
        .unwrap();
    assert!(way.len() > 1, "a detour");
    let mut path = vec![over_drop];
    path.extend_from_slice(&way);
    assert!(free_with(&cleared, &touching, &path));
    assert!(path.iter().all(|q| planner.within_limits(q)));

    // A goal that is not the plan's, and a stop in the grasped parcel's column for a part
    // that keeps the column (the retreat): refused.
    let retreat_goal = wps.last().unwrap().position;
    assert_eq!(
        planner.reconnect(
            kiste_planner::Rejoin::Plan(&plan),
            &braked,
            &retreat_goal,
            PickSegment::Transfer,
            deadline(),
            &mut rng
        ),
        Err(ReconnectFailure::UnknownGoal)
    );
    let q_grasp = wps[approach_end].position;
    assert_eq!(
        planner.reconnect(
            kiste_planner::Rejoin::Plan(&plan),
            &q_grasp,
            &retreat_goal,
            PickSegment::Retreat,
            deadline(),
            &mut rng
        ),
        Err(ReconnectFailure::StartInCollision)
    );
    // Without a plan (a line the sequencer made itself): the empty gripper against the
    // snapshot, padded.
    let way = planner
        .reconnect(
            kiste_planner::Rejoin::Nothing,
            &over_drop,
            &scan,
            PickSegment::Retreat,
            deadline(),
            &mut rng,
        )
        .unwrap();
    let mut path = vec![over_drop];
    path.extend_from_slice(&way);
    let padded = Query {
        padding: planner.params().padding,
        ..Query::default()
    };
    assert!(free_with(planner.world(), &padded, &path));
}

#[test]
fn only_a_neighbour_that_can_lie_on_the_parcel_refuses_the_lift() {
    use kiste_interfaces::picking::CollisionBox;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    // A top tilted 35° along x (its boxes rise 3.5 cm per 5 cm), seen up to 12.5 cm beyond
    // the largest footprint around the grasp (those boxes are not the parcel's as far as
    // the estimate goes, but they lie on the face's plane, each rising from the one before
    // by more than the tolerance); beside it a neighbour `step` above the top.
    let slope = 0.7;
    let face = |x0: f64| 0.6 + slope * (x0 + 0.05);
    let boxes_with = |step: f64| {
        let mut boxes: Vec<CollisionBox> = (0..10)
            .map(|i| {
                let x0 = -0.15 + 0.05 * i as f64;
                CollisionBox {
                    min: [x0, -0.1, 0.02],
                    max: [x0 + 0.05, 0.1, face(x0) + 0.01],
                }
            })
            .collect();
        boxes.push(CollisionBox {
            min: [-0.15, 0.1, 0.02],
            max: [0.15, 0.15, face(0.1) + step],
        });
        boxes
    };
    let estimate_on = |params: PickParams, boxes: &[CollisionBox]| {
        let mut planner = cell_planner(params);
        planner.set_snapshot_boxes(boxes);
        let container = *planner.world().container_pose();
        let normal = Vector3::new(-slope, 0.0, 1.0).normalize();
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &-normal).unwrap();
        let grasp = container * Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.6), rot);
        planner.estimate_parcel(&grasp)
    };
    let estimate = |params: PickParams, step: f64| estimate_on(params, &boxes_with(step));
    let guarded = PickParams {
        lift_guard: 0.01,
        ..PickParams::default()
    };
    // Judged against the face's plane: a neighbour level with the face is no step up. But
    // the tilted top goes on beyond the largest footprint around the
    // grasp (boxes 8 and 9, on its plane): the parcel is larger than the estimate holds.
    let est = estimate(guarded.clone(), 0.01);
    assert!(
        !est.own.contains(&8) && !est.own.contains(&9),
        "beyond the footprint"
    );
    assert_eq!(est.above, vec![8], "{:?}", est.above);
    // Seen only within the footprint, that top is the whole parcel's (and the level
    // neighbour part of it); 6 cm above it, a neighbour may lean on the hidden edge.
    let within = |params: PickParams, step: f64| {
        let mut boxes = boxes_with(step);
        boxes.drain(8..10);
        estimate_on(params, &boxes)
    };
    assert!(within(guarded.clone(), 0.01).above.is_empty());
    assert_eq!(within(guarded.clone(), 0.06).above, vec![8]);
    // With resting_height 9 cm (thinner than any parcel), a neighbour 6 cm higher stands
    // beside the parcel; one 15 cm higher may lie on its edge.
    let resting = PickParams {
        lift_guard: 0.1,
        resting_height: Some(0.09),
        ..PickParams::default()
    };
    assert!(within(resting.clone(), 0.06).above.is_empty());
    assert_eq!(within(resting, 0.15).above, vec![8]);

    // A level top going on beyond the footprint is rather a level neighbour the estimate ran
    // into: no refusal.
    let mut planner = cell_planner(guarded);
    let level: Vec<CollisionBox> = (0..10)
        .map(|i| {
            let x0 = -0.15 + 0.05 * i as f64;
            CollisionBox {
                min: [x0, -0.1, 0.02],
                max: [x0 + 0.05, 0.1, 0.6],
            }
        })
        .collect();
    planner.set_snapshot_boxes(&level);
    let container = *planner.world().container_pose();
    let down = container
        * Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.6),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
    let est = planner.estimate_parcel(&down);
    assert!(!est.own.contains(&9));
    assert!(est.above.is_empty(), "{:?}", est.above);
}

#[test]
fn a_neighbour_on_the_far_edge_of_a_face_gripped_near_its_near_edge_refuses_the_lift() {
    use kiste_interfaces::picking::CollisionBox;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    // A level top 40 cm long (x -0.17..0.23, container frame), gripped 15 cm off its centre;
    // beyond its far edge a neighbour 6 cm higher, which may rest on that edge (seed 8 of
    // the README cell: a parcel leaning over the far edge was lifted with it). Its far part
    // lies beyond the estimate's largest footprint around the grasp.
    let top = 0.25;
    let mut boxes: Vec<CollisionBox> = (0..8)
        .map(|i| {
            let x0 = -0.17 + 0.05 * i as f64;
            CollisionBox {
                min: [x0, -0.1, 0.02],
                max: [x0 + 0.05, 0.1, top + 0.01],
            }
        })
        .collect();
    let neighbour = boxes.len();
    boxes.push(CollisionBox {
        min: [-0.22, -0.1, 0.02],
        max: [-0.175, 0.1, top + 0.07],
    });
    let mut planner = cell_planner(PickParams {
        lift_guard: 0.01,
        ..PickParams::default()
    });
    planner.set_snapshot_boxes(&boxes);
    let container = *planner.world().container_pose();
    let at = |x: f64| {
        container
            * Isometry3::from_parts(
                Translation3::new(x, 0.0, top),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            )
    };
    let off_centre = planner.estimate_parcel(&at(0.15));
    assert!(
        !off_centre.own.contains(&0),
        "beyond the footprint around the grasp"
    );
    assert_eq!(off_centre.above, vec![neighbour]);
    // Gripped at the centre, the same neighbour refuses it too: the refusal is the face's,
    // not the grasp point's.
    assert_eq!(planner.estimate_parcel(&at(0.03)).above, vec![neighbour]);
    // Without the neighbour, nothing does.
    boxes.pop();
    planner.set_snapshot_boxes(&boxes);
    assert!(planner.estimate_parcel(&at(0.15)).above.is_empty());
}
