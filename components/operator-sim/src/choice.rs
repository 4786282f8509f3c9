//! Which parcel the simulated operator points at, from the scene's ground truth.
//!
//! A parcel is offered if its most upward face is tilted at most `max_face_tilt`, holds the
//! cup with `edge_margin` to spare on every side, and no other parcel reaches into the space
//! the parcel sweeps when lifted straight up (its box shrunk by the margin, raised): a parcel
//! lying on it or leaning on an upward-facing side would be lifted with it. Offers are
//! ordered by the height of the face's centre, highest first, as a person takes the top of
//! the pile first.

use kiste_interfaces::{ParcelPose, parcel_flags};
use kiste_scene::component::pose_from_msg;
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

/// The cup's pose at contact on `face`: at its centre, z into it.
fn grasp_on(face: &Face) -> Isometry3<f64> {
    let z = -face.normal;
    let x = face.u;
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        face.centre.coords.into(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Every parcel the operator could point at, highest face first. Parcels held by the
/// gripper and parcels with a non-finite or unnormalised pose are left out.
///
/// ```
/// use kiste_interfaces::{ParcelPose, Pose};
/// use kiste_operator_sim::{Criteria, offers};
///
/// let parcel = |id, z| ParcelPose {
///     id,
///     flags: 0,
///     size: [0.3, 0.3, 0.2],
///     mass: 2.0,
///     pose: Pose { z, ..Pose::IDENTITY },
/// };
/// // Parcel 1 lies on parcel 0: only 1 is offered.
/// let criteria = Criteria { max_face_tilt: 0.9, cup_radius: 0.03, edge_margin: 0.01 };
/// let o = offers(&[parcel(0, 0.1), parcel(1, 0.3)], &criteria);
/// assert_eq!(o.len(), 1);
/// assert_eq!(o[0].parcel, 1);
/// assert!((o[0].grasp.translation.z - 0.4).abs() < 1e-9);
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
            (tilt <= criteria.max_face_tilt && fits && !covered).then(|| Offer {
                parcel: s.id,
                grasp: grasp_on(&face),
                tilt,
            })
        })
        .collect();
    out.sort_by(|a, b| b.grasp.translation.z.total_cmp(&a.grasp.translation.z));
    out
}

/// The parcel the operator points at: the first of [`offers`] not in `tried`.
pub fn choose(parcels: &[ParcelPose], criteria: &Criteria, tried: &[u32]) -> Option<Offer> {
    offers(parcels, criteria)
        .into_iter()
        .find(|o| !tried.contains(&o.parcel))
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
    fn the_highest_free_face_comes_first_and_a_covered_one_is_not_offered() {
        let pile = [
            // 0 on the floor, 1 on 0's left half, 2 alone and lower than 1.
            parcel(0, [0.4, 0.3, 0.2], at(0.0, 0.0, 0.1)),
            parcel(1, [0.2, 0.2, 0.1], at(-0.1, 0.0, 0.25)),
            parcel(2, [0.3, 0.3, 0.15], at(1.0, 0.0, 0.075)),
        ];
        let o = offers(&pile, &CRITERIA);
        let ids: Vec<u32> = o.iter().map(|o| o.parcel).collect();
        assert_eq!(ids, vec![1, 2]);
        // The cup points down onto the face's centre.
        let z = o[0].grasp.rotation * Vector3::z();
        assert!((z - -Vector3::z()).norm() < 1e-9);
        assert!((o[0].grasp.translation.vector - Vector3::new(-0.1, 0.0, 0.3)).norm() < 1e-9);
        assert_eq!(choose(&pile, &CRITERIA, &[1]).map(|o| o.parcel), Some(2));
        assert_eq!(choose(&pile, &CRITERIA, &[1, 2]), None);
    }

    #[test]
    fn a_neighbour_beside_the_parcel_does_not_cover_it_but_one_over_its_top_or_raised_side_does() {
        let base = parcel(0, [0.3, 0.3, 0.2], at(0.0, 0.0, 0.1));
        // Flush beside it and taller: not on it.
        let beside = parcel(1, [0.3, 0.3, 0.4], at(0.3, 0.0, 0.2));
        let o = offers(&[base, beside], &CRITERIA);
        assert!(o.iter().any(|o| o.parcel == 0), "{o:?}");
        // Tilted 30° about y, its low end reaching 4 cm over the base's +x edge above the face.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
        let leaning = parcel(
            2,
            [0.3, 0.3, 0.1],
            Isometry3::from_parts(Vector3::new(0.24, 0.0, 0.3).into(), tilt),
        );
        let o = offers(&[base, leaning], &CRITERIA);
        assert!(!o.iter().any(|o| o.parcel == 0), "{o:?}");
        // A tilted parcel with another above its raised side face (beside its top face): it
        // would be lifted with it.
        let tilted = parcel(
            0,
            [0.3, 0.3, 0.1],
            Isometry3::from_parts(Vector3::new(0.0, 0.0, 0.2).into(), tilt),
        );
        let over_side = parcel(1, [0.1, 0.3, 0.1], at(-0.17, 0.0, 0.4));
        assert!(offers(&[tilted], &CRITERIA).iter().any(|o| o.parcel == 0));
        let o = offers(&[tilted, over_side], &CRITERIA);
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
