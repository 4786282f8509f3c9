//! Which parcel the simulated operator points at, from the scene's ground truth.
//!
//! A parcel is offered if its most upward face is tilted at most `max_face_tilt` and holds the
//! cup with `edge_margin` to spare on every side. An offer is *covered* when another parcel
//! reaches into the space the parcel sweeps when lifted straight up (its box shrunk by the
//! margin, raised): a parcel lying on it or leaning on an upward-facing side would be lifted
//! with it. Uncovered offers come first, ordered by the height of the face's centre, highest
//! first, as a person takes the top of the pile first; covered ones follow, and
//! [`choose`] takes one only where the caller's judgement says the parcel on it gives way
//! (the component rehearses the lift with the scene's physics: a parcel leaning on another's
//! edge slides off, one lying on it does not).
//!
//! The grasp point is the face's centre, or, where another parcel reaches over it (within
//! `clearance` of the cup's axis, anywhere above the face), the point of the face nearest
//! the centre with nothing over it: a person points at the part of a face they can see from
//! above, not under the parcel leaning over it.

use kiste_interfaces::picking::{GraspCandidate, GraspKind};
use kiste_interfaces::{ParcelPose, parcel_flags};
use kiste_scene::component::{pose_from_msg, pose_to_msg};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};

/// How high the space that must be free reaches above the parcel, m (anything higher than
/// the container counts).
const LOOK_HEIGHT: f64 = 3.0;

/// What makes a face acceptable to the operator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Criteria {
    /// Steepest face pointed at, radians from horizontal.
    pub max_face_tilt: f64,
    /// Radius of the suction cup's disc, m.
    pub cup_radius: f64,
    /// Room the cup's disc must leave to every edge of the face, m; also how far inside the
    /// face's edges another parcel may reach above it before it counts as lying on it.
    pub edge_margin: f64,
    /// Radius around the cup's axis, above the grasp point, that must be free of other
    /// parcels, m: the gripper comes down along that axis.
    pub clearance: f64,
}

/// A parcel the operator could point at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offer {
    /// The parcel's id in the scene.
    pub parcel: u32,
    /// The cup's pose at contact in the world: at the centre of the face, z along the face's
    /// inward normal (the convention of [`kiste_interfaces::picking::GraspCandidate::pose`]).
    pub grasp: Isometry3<f64>,
    /// The face's tilt from horizontal, radians.
    pub tilt: f64,
    /// Whether another parcel reaches into the space it sweeps when lifted straight up.
    pub covered: bool,
}

impl Offer {
    /// The grasp the operator answers with: a suction grasp at [`Offer::grasp`], its id the
    /// parcel's (the operator has no candidate list to number it in).
    pub fn candidate(&self) -> GraspCandidate {
        GraspCandidate {
            id: self.parcel,
            kind: GraspKind::Suction as u32,
            pose: pose_to_msg(&self.grasp),
            coverage: 1.0,
            ..GraspCandidate::default()
        }
    }
}

/// One parcel as a box.
#[derive(Debug, Clone, Copy)]
struct Solid {
    id: u32,
    pose: Isometry3<f64>,
    half: Vector3<f64>,
}

impl Solid {
    fn from_msg(p: &ParcelPose) -> Option<Solid> {
        let pose = pose_from_msg(&p.pose)?;
        let half = Vector3::from(p.size) / 2.0;
        half.iter()
            .all(|h| h.is_finite() && *h > 0.0)
            .then_some(Solid {
                id: p.id,
                pose,
                half,
            })
    }

    fn axis(&self, k: usize) -> Vector3<f64> {
        self.pose.rotation * Vector3::ith(k, 1.0)
    }

    /// The interval of the box projected on `axis`.
    fn project(&self, axis: &Vector3<f64>) -> (f64, f64) {
        let c = self.pose.translation.vector.dot(axis);
        let r: f64 = (0..3)
            .map(|k| self.half[k] * self.axis(k).dot(axis).abs())
            .sum();
        (c - r, c + r)
    }
}

/// The face whose outward normal points most upwards.
#[derive(Debug, Clone, Copy)]
struct Face {
    centre: Point3<f64>,
    normal: Vector3<f64>,
    /// One edge direction (the grasp's x axis), and the half lengths along it and the other.
    u: Vector3<f64>,
    a: f64,
    b: f64,
}

fn upward_face(s: &Solid) -> Face {
    let (k, sign) = (0..3)
        .flat_map(|k| [(k, 1.0), (k, -1.0)])
        .max_by(|x, y| (x.1 * s.axis(x.0).z).total_cmp(&(y.1 * s.axis(y.0).z)))
        .unwrap_or((2, 1.0));
    let normal = sign * s.axis(k);
    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
    Face {
        centre: Point3::from(s.pose.translation.vector + normal * s.half[k]),
        normal,
        u: s.axis(i),
        a: s.half[i],
        b: s.half[j],
    }
}

/// Whether `other` reaches into the space `s` sweeps when lifted straight up, `s` shrunk by
/// `margin` on every side: something lying on it or leaning on an upward-facing side. A
/// parcel flush beside it, or one it rests on, does not. Separating axis test of `other`'s
/// box against the convex hull of the shrunk box and its copy raised by [`LOOK_HEIGHT`].
fn lies_above(s: &Solid, margin: f64, other: &Solid) -> bool {
    let half = s.half.map(|h| h - margin);
    if half.iter().any(|h| *h <= 0.0) {
        return false;
    }
    let up = Vector3::z();
    let mut corners = [Point3::origin(); 16];
    for (n, c) in corners.iter_mut().enumerate() {
        let sign = |bit: usize| if n & (1 << bit) == 0 { -1.0 } else { 1.0 };
        let local = Vector3::new(sign(0) * half.x, sign(1) * half.y, sign(2) * half.z);
        let raise = if n & 8 == 0 { 0.0 } else { LOOK_HEIGHT };
        *c = Point3::from(s.pose * local + s.pose.translation.vector) + up * raise;
    }
    let edges = [s.axis(0), s.axis(1), s.axis(2), up];
    let mut axes: Vec<Vector3<f64>> = edges[..3].to_vec();
    axes.extend(edges[..3].iter().map(|e| e.cross(&up)));
    for k in 0..3 {
        let f = other.axis(k);
        axes.push(f);
        axes.extend(edges.iter().map(|e| e.cross(&f)));
    }
    for axis in axes {
        let Some(axis) = axis.try_normalize(1e-9) else {
            continue;
        };
        let (lo, hi) = corners
            .iter()
            .map(|c| c.coords.dot(&axis))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x), h.max(x))
            });
        let (olo, ohi) = other.project(&axis);
        if ohi < lo || olo > hi {
            return false;
        }
    }
    true
}

/// The cup's pose at contact on `face` at `point`: z into the face.
fn grasp_at(face: &Face, point: &Point3<f64>) -> Isometry3<f64> {
    let z = -face.normal;
    let x = face.u;
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        point.coords.into(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Whether two boxes overlap (separating axis test).
fn boxes_overlap(a: &Solid, b: &Solid) -> bool {
    let mut axes: Vec<Vector3<f64>> = Vec::with_capacity(15);
    for i in 0..3 {
        axes.push(a.axis(i));
        axes.push(b.axis(i));
        for j in 0..3 {
            axes.push(a.axis(i).cross(&b.axis(j)));
        }
    }
    axes.iter().all(|axis| {
        let Some(axis) = axis.try_normalize(1e-9) else {
            return true;
        };
        let (alo, ahi) = a.project(&axis);
        let (blo, bhi) = b.project(&axis);
        ahi >= blo && bhi >= alo
    })
}

/// The point of `face` (of parcel `own`) nearest its centre, on a grid of ninths of the room
/// the cup's disc has, with no other parcel within `clearance` of the cup's axis above it.
fn clear_point(
    face: &Face,
    own: u32,
    solids: &[Solid],
    criteria: &Criteria,
) -> Option<Point3<f64>> {
    const STEPS: i32 = 4;
    let room = criteria.cup_radius + criteria.edge_margin;
    let (ra, rb) = ((face.a - room).max(0.0), (face.b - room).max(0.0));
    let v = face.normal.cross(&face.u);
    let mut points: Vec<Point3<f64>> = (-STEPS..=STEPS)
        .flat_map(|i| (-STEPS..=STEPS).map(move |j| (i, j)))
        .map(|(i, j)| {
            let (s, t) = (i as f64 / STEPS as f64, j as f64 / STEPS as f64);
            face.centre + face.u * (s * ra) + v * (t * rb)
        })
        .collect();
    points.sort_by(|p, q| {
        (p - face.centre)
            .norm_squared()
            .total_cmp(&(q - face.centre).norm_squared())
    });
    // A prism along the normal from just above the face to LOOK_HEIGHT over it.
    let lift = 0.005;
    let half = Vector3::new(criteria.clearance, criteria.clearance, LOOK_HEIGHT / 2.0);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[face.u, v, face.normal]),
    ));
    points.into_iter().find(|p| {
        let column = Solid {
            id: own,
            pose: Isometry3::from_parts(
                (p.coords + face.normal * (lift + half.z)).into(),
                rotation,
            ),
            half,
        };
        solids
            .iter()
            .filter(|o| o.id != own)
            .all(|o| !boxes_overlap(&column, o))
    })
}

/// Every parcel the operator could point at: the uncovered ones, highest face first, then
/// the covered ones, highest face first. Parcels held by the gripper and parcels with a
/// non-finite or unnormalised pose are left out.
///
/// ```
/// use kiste_interfaces::{ParcelPose, Pose};
/// use kiste_operator_sim::{Criteria, offers};
///
/// let parcel = |id, x, z| ParcelPose {
///     id,
///     flags: 0,
///     size: [0.3, 0.3, 0.2],
///     mass: 2.0,
///     pose: Pose { x, z, ..Pose::IDENTITY },
/// };
/// // Parcel 1 lies on the +x half of parcel 0: 1 comes first; 0 is covered, its grasp point
/// // moved out from under 1.
/// let criteria = Criteria { max_face_tilt: 0.9, cup_radius: 0.03, edge_margin: 0.01, clearance: 0.05 };
/// let o = offers(&[parcel(0, 0.0, 0.1), parcel(1, 0.15, 0.3)], &criteria);
/// assert_eq!(o.iter().map(|o| (o.parcel, o.covered)).collect::<Vec<_>>(), [(1, false), (0, true)]);
/// assert!((o[0].grasp.translation.z - 0.4).abs() < 1e-9);
/// assert!(o[1].grasp.translation.x < -0.05);
/// ```
pub fn offers(parcels: &[ParcelPose], criteria: &Criteria) -> Vec<Offer> {
    let solids: Vec<Solid> = parcels
        .iter()
        .filter(|p| p.flags & parcel_flags::ATTACHED == 0)
        .filter_map(Solid::from_msg)
        .collect();
    let mut out: Vec<Offer> = solids
        .iter()
        .filter_map(|s| {
            let face = upward_face(s);
            let tilt = face.normal.z.clamp(-1.0, 1.0).acos();
            let room = criteria.cup_radius + criteria.edge_margin;
            let fits = face.a >= room && face.b >= room;
            let covered = solids
                .iter()
                .filter(|o| o.id != s.id)
                .any(|o| lies_above(s, criteria.edge_margin, o));
            if !(tilt <= criteria.max_face_tilt && fits) {
                return None;
            }
            let point = clear_point(&face, s.id, &solids, criteria)?;
            Some(Offer {
                parcel: s.id,
                grasp: grasp_at(&face, &point),
                tilt,
                covered,
            })
        })
        .collect();
    out.sort_by(|a, b| {
        a.covered
            .cmp(&b.covered)
            .then(b.grasp.translation.z.total_cmp(&a.grasp.translation.z))
    });
    out
}

/// The parcel the operator points at: the first of [`offers`] not in `tried` that is not
/// covered, or whose cover `gives_way` when it is lifted (asked only for covered offers, in
/// their order, until one does).
pub fn choose(
    parcels: &[ParcelPose],
    criteria: &Criteria,
    tried: &[u32],
    mut gives_way: impl FnMut(&Offer) -> bool,
) -> Option<Offer> {
    offers(parcels, criteria)
        .into_iter()
        .filter(|o| !tried.contains(&o.parcel))
        .find(|o| !o.covered || gives_way(o))
}

/// The parcel a person takes out by hand once pointing did not help: of the parcels nothing
/// lies on (judged as for a covered offer, whatever their faces' tilt), the first one of
/// `tried` — pointed at, and still there — else the highest. `None` for an empty cell.
pub fn by_hand(parcels: &[ParcelPose], criteria: &Criteria, tried: &[u32]) -> Option<u32> {
    let solids: Vec<Solid> = parcels
        .iter()
        .filter(|p| p.flags & parcel_flags::ATTACHED == 0)
        .filter_map(Solid::from_msg)
        .collect();
    let free: Vec<&Solid> = solids
        .iter()
        .filter(|s| {
            !solids
                .iter()
                .any(|o| o.id != s.id && lies_above(s, criteria.edge_margin, o))
        })
        .collect();
    tried
        .iter()
        .copied()
        .find(|id| free.iter().any(|s| s.id == *id))
        .or_else(|| {
            free.iter()
                .max_by(|a, b| a.pose.translation.z.total_cmp(&b.pose.translation.z))
                .map(|s| s.id)
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use kiste_interfaces::Pose;
    use kiste_scene::component::pose_to_msg;

    const CRITERIA: Criteria = Criteria {
        max_face_tilt: 0.9,
        cup_radius: 0.03,
        edge_margin: 0.01,
        clearance: 0.05,
    };

    fn parcel(id: u32, size: [f64; 3], pose: Isometry3<f64>) -> ParcelPose {
        ParcelPose {
            id,
            flags: 0,
            size,
            mass: 2.0,
            pose: pose_to_msg(&pose),
        }
    }

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    #[test]
    fn the_highest_free_face_comes_first_and_a_covered_one_only_where_its_cover_gives_way() {
        let pile = [
            // 0 on the floor, 1 on 0's left half, 2 alone and lower than 1.
            parcel(0, [0.4, 0.3, 0.2], at(0.0, 0.0, 0.1)),
            parcel(1, [0.2, 0.2, 0.1], at(-0.1, 0.0, 0.25)),
            parcel(2, [0.3, 0.3, 0.15], at(1.0, 0.0, 0.075)),
        ];
        let o = offers(&pile, &CRITERIA);
        let ids: Vec<(u32, bool)> = o.iter().map(|o| (o.parcel, o.covered)).collect();
        assert_eq!(ids, vec![(1, false), (2, false), (0, true)]);
        // The cup points down onto the face's centre.
        let z = o[0].grasp.rotation * Vector3::z();
        assert!((z - -Vector3::z()).norm() < 1e-9);
        assert!((o[0].grasp.translation.vector - Vector3::new(-0.1, 0.0, 0.3)).norm() < 1e-9);
        let never = |_: &Offer| false;
        assert_eq!(
            choose(&pile, &CRITERIA, &[1], never).map(|o| o.parcel),
            Some(2)
        );
        assert_eq!(choose(&pile, &CRITERIA, &[1, 2], never), None);
        // The covered one only where its cover gives way, and only asked about it.
        let mut asked = Vec::new();
        let o = choose(&pile, &CRITERIA, &[1, 2], |o: &Offer| {
            asked.push(o.parcel);
            true
        });
        assert_eq!((o.map(|o| o.parcel), asked), (Some(0), vec![0]));
    }

    #[test]
    fn by_hand_the_first_parcel_pointed_at_else_the_highest_nothing_lies_on_whatever_its_tilt() {
        // Faces up to 20° are pointed at; parcel 2 is tilted 34°.
        let criteria = Criteria {
            max_face_tilt: 0.35,
            ..CRITERIA
        };
        let steep = Isometry3::from_parts(
            Vector3::new(1.0, 0.0, 0.3).into(),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.6),
        );
        let pile = [
            // 0 on the floor, 1 on it; 2 alone, standing steeply (never offered).
            parcel(0, [0.4, 0.3, 0.2], at(0.0, 0.0, 0.1)),
            parcel(1, [0.2, 0.2, 0.1], at(-0.1, 0.0, 0.25)),
            parcel(2, [0.3, 0.3, 0.15], steep),
        ];
        assert!(offers(&pile, &criteria).iter().all(|o| o.parcel != 2));
        // Nothing pointed at: the highest free one, steep or not.
        assert_eq!(by_hand(&pile, &criteria, &[]), Some(2));
        // Pointed at 1 first: that one (0 is covered, and gone 9 is skipped).
        assert_eq!(by_hand(&pile, &criteria, &[9, 1, 2]), Some(1));
        assert_eq!(by_hand(&pile, &criteria, &[0]), Some(2));
        assert_eq!(by_hand(&[], &criteria, &[1]), None);
    }

    #[test]
    fn a_neighbour_beside_the_parcel_does_not_cover_it_but_one_over_its_top_or_raised_side_does() {
        let base = parcel(0, [0.3, 0.3, 0.2], at(0.0, 0.0, 0.1));
        // Flush beside it and taller: not on it.
        let beside = parcel(1, [0.3, 0.3, 0.4], at(0.3, 0.0, 0.2));
        let uncovered = |pile: &[ParcelPose], id: u32| {
            offers(pile, &CRITERIA)
                .iter()
                .any(|o| o.parcel == id && !o.covered)
        };
        assert!(uncovered(&[base, beside], 0));
        // Tilted 30° about y, its low end reaching 4 cm over the base's +x edge above the face.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
        let leaning = parcel(
            2,
            [0.3, 0.3, 0.1],
            Isometry3::from_parts(Vector3::new(0.24, 0.0, 0.3).into(), tilt),
        );
        assert!(!uncovered(&[base, leaning], 0));
        // A tilted parcel with another above its raised side face (beside its top face): it
        // would be lifted with it.
        let tilted = parcel(
            0,
            [0.3, 0.3, 0.1],
            Isometry3::from_parts(Vector3::new(0.0, 0.0, 0.2).into(), tilt),
        );
        let over_side = parcel(1, [0.1, 0.3, 0.1], at(-0.17, 0.0, 0.4));
        assert!(uncovered(&[tilted], 0));
        assert!(!uncovered(&[tilted, over_side], 0));
    }

    #[test]
    fn the_grasp_point_moves_out_from_under_a_parcel_leaning_over_the_face() {
        // A 40 x 30 cm top at z 0.2; a parcel leaning over its +x half, 10 cm up and more.
        let base = parcel(0, [0.4, 0.3, 0.2], at(0.0, 0.0, 0.1));
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.7);
        let over = parcel(
            1,
            [0.1, 0.3, 0.3],
            Isometry3::from_parts(Vector3::new(0.1, 0.0, 0.45).into(), tilt),
        );
        let o = offers(&[base, over], &CRITERIA);
        let base_offer = o.iter().find(|o| o.parcel == 0).expect("offered");
        assert!(base_offer.covered);
        let g = base_offer.grasp.translation.vector;
        // Away from the centre towards −x, the cup still on the face with its room.
        assert!(g.x < -0.01 && g.x >= -0.2 + 0.04 - 1e-9, "{g}");
        assert!((g.z - 0.2).abs() < 1e-9);
        // The column over it is clear of the leaning parcel; over the centre it is not.
        let leaning = Solid::from_msg(&over).unwrap();
        let column = |x: f64| Solid {
            id: 9,
            pose: Isometry3::translation(x, 0.0, 0.2 + 0.005 + LOOK_HEIGHT / 2.0),
            half: Vector3::new(CRITERIA.clearance, CRITERIA.clearance, LOOK_HEIGHT / 2.0),
        };
        assert!(boxes_overlap(&column(0.0), &leaning));
        assert!(!boxes_overlap(&column(g.x), &leaning));
        // A face with no clear point at all is not offered.
        let roof = parcel(2, [0.6, 0.5, 0.05], at(0.0, 0.0, 0.6));
        let o = offers(&[base, roof], &CRITERIA);
        assert!(!o.iter().any(|o| o.parcel == 0), "{o:?}");
    }

    #[test]
    fn steep_faces_small_faces_held_and_broken_parcels_are_not_offered() {
        let steep = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.785);
        let pile = [
            // tilted 45° about x: its most upward face is 45° steep
            parcel(
                0,
                [0.3, 0.3, 0.3],
                Isometry3::from_parts(Vector3::new(0.0, 0.0, 0.2).into(), steep),
            ),
            // a face of 7 x 30 cm: too narrow for a 6 cm disc with 1 cm to spare
            parcel(1, [0.07, 0.3, 0.2], at(1.0, 0.0, 0.1)),
            // held by the gripper
            ParcelPose {
                flags: parcel_flags::ATTACHED,
                ..parcel(2, [0.3, 0.3, 0.2], at(2.0, 0.0, 1.0))
            },
            // not a pose
            ParcelPose {
                pose: Pose {
                    qw: f64::NAN,
                    ..Pose::IDENTITY
                },
                ..parcel(3, [0.3, 0.3, 0.2], at(3.0, 0.0, 0.1))
            },
            // no size
            parcel(4, [0.3, 0.0, 0.2], at(4.0, 0.0, 0.1)),
        ];
        let strict = Criteria {
            max_face_tilt: 0.7,
            ..CRITERIA
        };
        assert_eq!(offers(&pile, &strict), Vec::new());
        // Allowed steeper, the tilted one is offered, along its face's normal.
        let o = offers(&pile, &CRITERIA);
        assert_eq!(o.len(), 1);
        let approach = o[0].grasp.rotation * Vector3::z();
        assert!((approach.z + 0.785f64.cos()).abs() < 1e-6, "{approach}");
    }
}
