//! The strategy's filters and ranking on synthetic candidates in the reference cell.

use std::f64::consts::PI;

use kiste_interfaces::Pose;
use kiste_interfaces::picking::{GraspCandidate, GraspKind, GraspListHeader};
use kiste_robot_model::Joints;
use kiste_strategy::{
    CollisionFilter, DropReason, QualityTerm, Strategy, StrategyConfig, Term, isometry_from_pose,
    pose_from_isometry,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Pointing down (z axis = −z of the world), tilted by `tilt` about the world y axis.
fn grasp(id: u32, x: f64, y: f64, z: f64, tilt: f64) -> GraspCandidate {
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    GraspCandidate {
        id,
        pose: pose_from_isometry(&Isometry3::from_parts(Translation3::new(x, y, z), down)),
        mse_m2: 1e-6,
        coverage: 1.0,
        ..Default::default()
    }
}

fn header() -> GraspListHeader {
    GraspListHeader {
        container_pose: pose_from_isometry(&Isometry3::translation(2.0, 0.0, 0.0)),
        cloud_sequence: 7,
        ..Default::default()
    }
}

fn strategy(config: StrategyConfig) -> Strategy {
    Strategy::new(config).expect("valid config")
}

fn only(term: Term, weight: f64) -> StrategyConfig {
    StrategyConfig {
        quality: vec![QualityTerm { term, weight }],
        ..StrategyConfig::default()
    }
}

fn verdict(s: &Strategy, c: &GraspCandidate) -> Result<(), DropReason> {
    let h = header();
    let container = isometry_from_pose(&h.container_pose).unwrap();
    s.evaluate(c, Some(&container), None).map(|_| ())
}

#[test]
fn workspace_filter_drops_what_is_out_of_reach_or_height() {
    let s = strategy(StrategyConfig::default());
    assert_eq!(verdict(&s, &grasp(0, 2.0, 0.0, 0.5, 0.0)), Ok(()));
    // Beyond max_reach 3.0 m.
    assert_eq!(
        verdict(&s, &grasp(1, 3.1, 0.0, 0.5, 0.0)),
        Err(DropReason::Workspace)
    );
    // Closer than min_reach 0.6 m to the base axis.
    assert_eq!(
        verdict(&s, &grasp(2, 0.3, 0.3, 0.5, 0.0)),
        Err(DropReason::Workspace)
    );
    // Above max_z 2.5 m and below min_z −0.2 m.
    assert_eq!(
        verdict(&s, &grasp(3, 1.5, 0.0, 2.6, 0.0)),
        Err(DropReason::Workspace)
    );
    assert_eq!(
        verdict(&s, &grasp(4, 1.5, 0.0, -0.3, 0.0)),
        Err(DropReason::Workspace)
    );
}

#[test]
fn ik_filter_drops_unreachable_grasps_inside_a_wide_workspace() {
    let mut c = StrategyConfig::default();
    c.workspace.max_reach = 10.0;
    let s = strategy(c);
    // 3.6 m away: the arm (1.35 + 1.42 + 0.215 m plus the tool) cannot reach it.
    assert_eq!(
        verdict(&s, &grasp(0, 3.6, 0.0, 0.5, 0.0)),
        Err(DropReason::NoIk)
    );
    assert_eq!(verdict(&s, &grasp(1, 2.4, 0.0, 0.5, 0.0)), Ok(()));
}

#[test]
fn approach_angle_filter_uses_the_configured_limit() {
    let s = strategy(StrategyConfig::default()); // 0.7 rad
    assert_eq!(verdict(&s, &grasp(0, 2.0, 0.0, 0.5, 0.5)), Ok(()));
    assert_eq!(
        verdict(&s, &grasp(1, 2.0, 0.0, 0.5, 0.8)),
        Err(DropReason::ApproachAngle)
    );
    // Pointing up (approaching from below).
    let mut up = grasp(2, 2.0, 0.0, 0.5, 0.0);
    up.pose = pose_from_isometry(&Isometry3::translation(2.0, 0.0, 0.5));
    assert_eq!(verdict(&s, &up), Err(DropReason::ApproachAngle));
}

#[test]
fn unreachable_pre_grasp_is_dropped() {
    // 2.5 m back up along the approach axis: far out of reach.
    let s = strategy(StrategyConfig {
        pre_grasp_distance: 2.5,
        ..StrategyConfig::default()
    });
    assert_eq!(
        verdict(&s, &grasp(0, 2.4, 0.0, 0.3, 0.0)),
        Err(DropReason::PreGrasp)
    );
}

#[test]
fn non_finite_and_malformed_candidates_are_dropped_not_panicked_on() {
    let s = strategy(StrategyConfig::default());
    let good = grasp(0, 2.0, 0.0, 0.5, 0.0);
    let mut nan = good;
    nan.pose.x = f64::NAN;
    assert_eq!(verdict(&s, &nan), Err(DropReason::BadPose));
    let mut inf = good;
    inf.pose.qw = f64::INFINITY;
    assert_eq!(verdict(&s, &inf), Err(DropReason::BadPose));
    let mut not_unit = good;
    not_unit.pose.qw = 0.5;
    not_unit.pose.qx = 0.5;
    assert_eq!(verdict(&s, &not_unit), Err(DropReason::BadPose));
    let mut zero = good;
    zero.pose = Pose {
        qw: 0.0,
        ..Pose::IDENTITY
    };
    assert_eq!(verdict(&s, &zero), Err(DropReason::BadPose));
    let mut bad_mse = good;
    bad_mse.mse_m2 = f64::NAN;
    assert_eq!(verdict(&s, &bad_mse), Err(DropReason::BadPose));
    let mut kind = good;
    kind.kind = 99;
    assert_eq!(verdict(&s, &kind), Err(DropReason::UnknownKind));

    // A list of garbage: every candidate accounted for, none kept, no panic.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let specials = [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300, -0.0];
        if state.is_multiple_of(4) {
            specials[(state >> 8) as usize % specials.len()]
        } else {
            (state >> 11) as f64 / (1u64 << 53) as f64 * 8.0 - 4.0
        }
    };
    let garbage: Vec<GraspCandidate> = (0..300)
        .map(|i| GraspCandidate {
            id: i,
            kind: (i % 4),
            pose: Pose {
                x: next(),
                y: next(),
                z: next(),
                qx: next(),
                qy: next(),
                qz: next(),
                qw: next(),
            },
            mse_m2: next(),
            coverage: next(),
            width: next(),
            score: next(),
            joints: [next(); 6],
        })
        .collect();
    let mut h = header();
    h.container_pose.qw = f64::NAN;
    let r = s.rank(&h, &garbage, None);
    assert!(r.bad_container_pose);
    assert_eq!(r.accepted.len() as u32 + r.dropped.total(), 300);
    assert!(r.accepted.iter().all(|a| a.candidate.score.is_finite()));
    // An empty list is an empty ranking.
    let r = s.rank(&header(), &[], None);
    assert!(r.accepted.is_empty() && r.dropped.total() == 0);
}

/// Collides wherever the predicate says so.
struct Blocks<F: Fn(&Joints, bool) -> bool>(F);

impl<F: Fn(&Joints, bool) -> bool> CollisionFilter for Blocks<F> {
    fn collision(&self, q: &Joints, at_grasp: bool) -> Option<String> {
        (self.0)(q, at_grasp).then(|| "test obstacle".to_string())
    }
}

#[test]
fn collision_filter_drops_grasp_and_pre_grasp_collisions_and_tries_other_options() {
    let s = strategy(StrategyConfig::default());
    let h = header();
    let container = isometry_from_pose(&h.container_pose).unwrap();
    let c = grasp(0, 2.0, 0.2, 0.5, 0.0);
    let at_grasp = Blocks(|_: &Joints, g: bool| g);
    assert_eq!(
        s.evaluate(&c, Some(&container), Some(&at_grasp))
            .map(|_| ()),
        Err(DropReason::CollisionGrasp)
    );
    let at_pre = Blocks(|_: &Joints, g: bool| !g);
    assert_eq!(
        s.evaluate(&c, Some(&container), Some(&at_pre)).map(|_| ()),
        Err(DropReason::CollisionPreGrasp)
    );
    // Without obstacles the nearest option has a6 near the reference's 0; block every
    // configuration with |a6| < 1 rad: another rotation about the cup axis is taken.
    let free = s.evaluate(&c, Some(&container), None).unwrap();
    assert!(
        free.candidate.joints[5].abs() < 1.0,
        "{:?}",
        free.candidate.joints
    );
    let wrist = Blocks(|q: &Joints, _| q[5].abs() < 1.0);
    let other = s.evaluate(&c, Some(&container), Some(&wrist)).unwrap();
    assert!(other.candidate.joints[5].abs() >= 1.0);
    assert!(other.pre_grasp[5].abs() >= 1.0);
    // Still the same grasp: same point, same approach axis, fk reaches the published pose.
    let pose = isometry_from_pose(&other.candidate.pose).unwrap();
    let tcp = s.model().fk(&other.candidate.joints);
    assert!((tcp.translation.vector - Vector3::new(2.0, 0.2, 0.5)).norm() < 1e-6);
    assert!(tcp.rotation.angle_to(&pose.rotation) < 1e-6);
    assert!(((pose.rotation * Vector3::z()) + Vector3::z()).norm() < 1e-9);
    // The pre-grasp is 15 cm back up the approach axis.
    let pre = s.model().fk(&other.pre_grasp);
    assert!((pre.translation.vector - Vector3::new(2.0, 0.2, 0.65)).norm() < 1e-6);
}

#[test]
fn a_blocked_pre_grasp_is_tried_further_back_up_to_the_configured_distance() {
    // A grasp at 0.5 m in a pit: every pre-grasp below 0.9 m collides.
    let config = StrategyConfig {
        max_pre_grasp_distance: 0.45,
        ..StrategyConfig::default()
    };
    let s = strategy(config.clone());
    let h = header();
    let container = isometry_from_pose(&h.container_pose).unwrap();
    let c = grasp(0, 2.0, 0.2, 0.5, 0.0);
    let model = s.model().clone();
    let low = move |q: &Joints, at_grasp: bool| !at_grasp && model.fk(q).translation.z < 0.9;
    let a = s
        .evaluate(&c, Some(&container), Some(&Blocks(low.clone())))
        .unwrap();
    // 0.15 and 0.3 m back are blocked, 0.45 m is taken.
    let pre = s.model().fk(&a.pre_grasp);
    assert!(
        (pre.translation.vector - Vector3::new(2.0, 0.2, 0.95)).norm() < 1e-6,
        "{:?}",
        pre.translation
    );
    // Only the first distance without `max_pre_grasp_distance`: dropped.
    let short = strategy(StrategyConfig {
        max_pre_grasp_distance: 0.0,
        ..config
    });
    assert_eq!(
        short
            .evaluate(&c, Some(&container), Some(&Blocks(low)))
            .map(|_| ()),
        Err(DropReason::CollisionPreGrasp)
    );
}

#[test]
fn joints_are_the_solution_nearest_the_reference() {
    let s = strategy(StrategyConfig::default());
    let c = grasp(3, 1.8, -0.3, 0.6, 0.2);
    let h = header();
    let a = s
        .evaluate(&c, isometry_from_pose(&h.container_pose).as_ref(), None)
        .unwrap();
    let reference = s.config().reference_joints;
    let d = |q: &Joints| {
        q.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let chosen = d(&a.candidate.joints);
    // No solution of the unrotated pose is nearer.
    let pose = isometry_from_pose(&c.pose).unwrap();
    for q in s.model().ik(&pose).iter() {
        assert!(chosen <= d(q) + 1e-12);
    }
    assert!(s.model().within_limits(&a.candidate.joints));
    assert_eq!(a.candidate.id, 3);
    assert_eq!(a.candidate.kind, GraspKind::Suction as u32);
}

#[test]
fn a_raised_robot_gets_the_joints_of_the_grasp_raised_with_it() {
    // On a 0.8 m pedestal the robot reaches a grasp 0.8 m higher with the same joints as
    // the one on the floor; a grasp the floor robot cannot reach (too far below its base)
    // becomes reachable, and the reach is measured from the moved base's axis.
    let floor = strategy(StrategyConfig::default());
    let mut raised = strategy(StrategyConfig::default());
    raised.set_base(Isometry3::translation(0.0, 0.0, 0.8));
    let h = header();
    let container = isometry_from_pose(&h.container_pose);
    let low = grasp(1, 1.8, -0.3, 0.6, 0.0);
    let high = grasp(1, 1.8, -0.3, 1.4, 0.0);
    let on_floor = floor.evaluate(&low, container.as_ref(), None).unwrap();
    let on_pedestal = raised.evaluate(&high, container.as_ref(), None).unwrap();
    for (a, b) in on_floor
        .candidate
        .joints
        .iter()
        .zip(&on_pedestal.candidate.joints)
    {
        assert!((a - b).abs() < 1e-9, "{on_floor:?} vs {on_pedestal:?}");
    }
    // Out of the floor robot's reach (no IK solution), not of the raised one's.
    let mut wide = StrategyConfig::default();
    wide.workspace.max_z = 5.0;
    let deep = grasp(2, 2.0, 0.0, 2.8, 0.0);
    assert_eq!(
        verdict(&strategy(wide.clone()), &deep),
        Err(DropReason::NoIk)
    );
    let mut raised_wide = strategy(wide);
    raised_wide.set_base(Isometry3::translation(0.0, 0.0, 0.8));
    assert_eq!(verdict(&raised_wide, &deep), Ok(()));
    // The reach is horizontal from the base's axis: moved 2 m away, 1.8 m is 0.2 m.
    raised.set_base(Isometry3::translation(2.0, -0.3, 0.8));
    assert_eq!(verdict(&raised, &high), Err(DropReason::Workspace));
}

#[test]
fn ranking_order_follows_the_weights() {
    // a: high up but 5 cm from the +y wall; b: low, in the middle; c: middle height, 0.3 m
    // from the walls, bad fit.
    let mut a = grasp(10, 2.0, 0.70, 1.0, 0.0);
    a.mse_m2 = 1e-5;
    let mut b = grasp(11, 2.0, 0.0, 0.3, 0.0);
    b.mse_m2 = 2e-5;
    let mut c = grasp(12, 2.1, 0.3, 0.6, 0.0);
    c.mse_m2 = 4e-5;
    let list = [a, b, c];
    let order = |config: StrategyConfig| -> Vec<u32> {
        strategy(config)
            .rank(&header(), &list, None)
            .candidates()
            .map(|c| c.id)
            .collect()
    };
    assert_eq!(order(only(Term::Height, 1.0)), [10, 12, 11]);
    assert_eq!(order(only(Term::Height, -1.0)), [11, 12, 10]);
    assert_eq!(
        order(only(Term::WallDistance { saturation: 1.0 }, 1.0)),
        [11, 12, 10]
    );
    assert_eq!(
        order(only(Term::FittingError { max: 5e-5 }, 1.0)),
        [10, 11, 12]
    );
    assert_eq!(
        order(only(Term::OpeningDistance { saturation: 1.5 }, 1.0)),
        [10, 12, 11]
    );
    // Height (a ≫ b) against the walls (b ≫ a): the heavier weight wins.
    let mix = |wh: f64, ww: f64| StrategyConfig {
        quality: vec![
            QualityTerm {
                term: Term::Height,
                weight: wh,
            },
            QualityTerm {
                term: Term::WallDistance { saturation: 1.0 },
                weight: ww,
            },
        ],
        ..StrategyConfig::default()
    };
    assert_eq!(order(mix(3.0, 1.0))[0], 10);
    assert_eq!(order(mix(0.2, 1.0))[0], 11);
    // Scores are the weighted sums of the terms reported.
    let r = strategy(mix(3.0, 1.0)).rank(&header(), &list, None);
    for acc in &r.accepted {
        let expect = 3.0 * acc.terms[0] + acc.terms[1];
        assert!((acc.candidate.score - expect).abs() < 1e-12);
        assert!(acc.terms[..2].iter().all(|t| (0.0..=1.0).contains(t)));
    }
    // Height term: (z − floor) / inner height = (1.0 − 0.02) / 1.2 for a.
    assert!((r.accepted[0].terms[0] - 0.98 / 1.2).abs() < 1e-9);
}

#[test]
fn equal_scores_keep_id_order_and_max_candidates_truncates() {
    let mut config = only(Term::Coverage, 1.0);
    config.max_candidates = 3;
    let s = strategy(config);
    let list: Vec<GraspCandidate> = (0..6)
        .rev()
        .map(|i| grasp(i, 1.9 + 0.05 * f64::from(i), 0.0, 0.5, 0.0))
        .collect();
    let r = s.rank(&header(), &list, None);
    let ids: Vec<u32> = r.candidates().map(|c| c.id).collect();
    assert_eq!(ids, [0, 1, 2]);
    assert_eq!(r.dropped.over_limit, 3);
}

#[test]
fn config_errors_name_the_field_and_the_default_file_is_valid() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/strategy/default.ron"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let c = StrategyConfig::from_ron_str(&text).unwrap();
    assert_eq!(c.quality.len(), 5);
    let field = |f: &dyn Fn(&mut StrategyConfig)| {
        let mut c = StrategyConfig::default();
        f(&mut c);
        c.validate().unwrap_err().field
    };
    assert_eq!(
        field(&|c| c.workspace.max_reach = f64::NAN),
        "workspace.max_reach"
    );
    assert_eq!(field(&|c| c.workspace.min_z = 3.0), "workspace.min_z");
    assert_eq!(field(&|c| c.max_approach_angle = 0.0), "max_approach_angle");
    assert_eq!(
        field(&|c| c.approach_direction = [0.0; 3]),
        "approach_direction"
    );
    assert_eq!(field(&|c| c.quality.clear()), "quality");
    assert_eq!(
        field(&|c| c.quality[1].term = Term::WallDistance { saturation: 0.0 }),
        "quality[1].term.saturation"
    );
    assert_eq!(
        field(&|c| c.quality[0].weight = f64::INFINITY),
        "quality[0].weight"
    );
    assert_eq!(
        field(&|c| c.reference_joints[4] = f64::NAN),
        "reference_joints[4]"
    );
    assert_eq!(field(&|c| c.tool.xyz[0] = f64::NAN), "tool");
    assert_eq!(field(&|c| c.max_candidates = 0), "max_candidates");
    // Unknown fields are refused.
    assert!(StrategyConfig::from_ron_str("(speed: 1.0)").is_err());
}

#[test]
fn the_component_declares_its_ports() {
    let d = kiste_realtime::runner::describe::<kiste_strategy::StrategyComponent>();
    let names: Vec<&str> = d.ports.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["grasps", "snapshot", "ranked"]);
}

#[test]
fn a_tilted_cup_is_tried_when_every_untilted_option_collides() {
    let model = kiste_robot_model::RobotModel::kr150_r3100_2().unwrap();
    let mut tcp_model = model.clone();
    tcp_model
        .set_tool(Isometry3::translation(0.0, 0.0, 0.25))
        .unwrap();
    // Blocks every configuration whose cup axis points straight down.
    let straight = Blocks(move |q: &Joints, _| {
        let axis = tcp_model.fk(q).rotation * Vector3::z();
        (axis + Vector3::z()).norm() < 1e-6
    });
    let c = grasp(0, 2.0, 0.1, 0.8, 0.0);
    let container = Isometry3::translation(2.0, 0.0, 0.0);
    let plain = strategy(StrategyConfig::default());
    assert!(
        plain
            .evaluate(&c, Some(&container), Some(&straight))
            .is_err()
    );
    let tilted = strategy(StrategyConfig {
        approach_tilt: 0.1,
        ..StrategyConfig::default()
    });
    let a = tilted
        .evaluate(&c, Some(&container), Some(&straight))
        .unwrap();
    let pose = isometry_from_pose(&a.candidate.pose).unwrap();
    let axis = pose.rotation * Vector3::z();
    assert!((axis.dot(&-Vector3::z()).acos() - 0.1).abs() < 1e-9);
    // Same contact point; the joints reach the tilted pose.
    assert!((pose.translation.vector - Vector3::new(2.0, 0.1, 0.8)).norm() < 1e-12);
    let tcp = tilted.model().fk(&a.candidate.joints);
    assert!((tcp.translation.vector - pose.translation.vector).norm() < 1e-6);
    // Without obstacles the untilted option is taken.
    let free = tilted.evaluate(&c, Some(&container), None).unwrap();
    let axis = isometry_from_pose(&free.candidate.pose).unwrap().rotation * Vector3::z();
    assert!((axis + Vector3::z()).norm() < 1e-9);
    assert_eq!(
        StrategyConfig {
            approach_tilt: 0.7,
            ..StrategyConfig::default()
        }
        .validate()
        .unwrap_err()
        .field,
        "approach_tilt"
    );
}
