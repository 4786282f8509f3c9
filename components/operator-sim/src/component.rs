//! The `operator-sim` component: [`crate::choice`] on ports.
//!
//! | port | direction | payload | |
//! |---|---|---|---|
//! | `help` | input | `HelpRequest` | the sequencer asks for a grasp |
//! | `world` | input | `SceneStateHeader` + `[ParcelPose]` | the true scene (the `scene` component) |
//! | `grasp` | output | `GraspCandidate` | the operator's grasp, to the sequencer's `operator` input |
//! | `take` | output | `HandRemoval` | with `clear_by_hand`: a parcel taken out by hand, to the scene's `take` input |
//!
//! Each help request is answered once, `response_time` after it arrived, from the newest
//! scene state then. Parcels pointed at are remembered and not offered again until the
//! scene reports one more parcel unloaded; when every parcel on offer has been tried, the
//! list starts over.
//!
//! With `lift_rehearsal`, the operator also points at a parcel another one rests on (a
//! *covered* offer, [`crate::choice`]) once no free one is left untried, if lifting it
//! straight up lets the other give way: the lift is rehearsed with the scene's own physics
//! ([`kiste_scene::Scene::rehearse_lift`]) on the true pile, as a person sees that a parcel
//! leaning on another's edge slides off when that one is taken, and that one lying on it
//! would come along. That is how the last parcels of a pile come out whose tops lean too
//! steeply for the cup: the ones they lean on are lifted from under them and they fall flat.
//!
//! With `clear_by_hand`, an operator whose pointing did not help — every parcel on offer was
//! pointed at since the last one came out, or none is on offer — takes one out by hand
//! ([`crate::choice::by_hand`]: the first one pointed at, else the highest nothing lies on),
//! tells the scene (`take`), and answers the request with a [`GraspKind::ByHand`] "grasp":
//! the sequencer scans again. A steep parcel wedged by a wall that the lance cannot reach
//! otherwise keeps a pile from ever being emptied (seed 8 of the README cell).

use kiste_interfaces::picking::{GraspCandidate, GraspKind, HandRemoval, HelpRequest};
use kiste_interfaces::{ParcelPose, SceneStateHeader};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
    SliceInput,
};
use kiste_scene::component::apply_pile_state;
use kiste_scene::{CellDescription, Contents, ParcelId, Scene};
use serde::{Deserialize, Serialize};

use crate::choice::{Criteria, Offer, by_hand, choose};

/// Configuration of the `operator-sim` component.
///
/// ```
/// let c: kiste_operator_sim::OperatorSimConfig =
///     ron::from_str("(response_time: 1.5, max_face_tilt: 0.8)").unwrap();
/// assert!(c.validate().is_ok());
/// assert_eq!(c.cup_radius, 0.03);
/// assert!(ron::from_str::<kiste_operator_sim::OperatorSimConfig>("(reaction: 1.0)").is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSimConfig {
    /// How long the operator takes to answer a help request, s.
    #[serde(default = "default_response_time")]
    pub response_time: f64,
    /// Steepest face the operator points at, radians from horizontal.
    #[serde(default = "default_max_face_tilt")]
    pub max_face_tilt: f64,
    /// Radius of the gripper's suction cup, m.
    #[serde(default = "default_cup_radius")]
    pub cup_radius: f64,
    /// Room the cup must leave to the face's edges, and how far another parcel may reach over
    /// them before it counts as lying on the parcel, m.
    #[serde(default = "default_edge_margin")]
    pub edge_margin: f64,
    /// Radius around the cup's axis, above the grasp point, that must be free of other
    /// parcels, m (default: the lance's 3.5 cm and the planner's 2 cm padding, with 5 mm to
    /// spare).
    #[serde(default = "default_clearance")]
    pub clearance: f64,
    /// Rehearse lifting a covered parcel, and point at it when the parcel on it gives way
    /// (none: covered parcels are never pointed at).
    #[serde(default)]
    pub lift_rehearsal: Option<LiftRehearsalConfig>,
    /// Take a parcel out by hand where pointing did not help (see the module docs; false:
    /// keep pointing).
    #[serde(default)]
    pub clear_by_hand: bool,
}

/// How the operator judges lifting a parcel another one rests on
/// ([`kiste_scene::Scene::rehearse_lift`]).
///
/// ```
/// let c: kiste_operator_sim::component::LiftRehearsalConfig =
///     ron::from_str(r#"(cell: "configs/cells/pedestal-cell.ron")"#).unwrap();
/// assert_eq!((c.height, c.speed, c.tolerance), (0.3, 0.4, 0.005));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftRehearsalConfig {
    /// The cell file (RON, `configs/cells/`) whose static geometry the pile rests in: the
    /// deployment's scene; relative to the working directory.
    pub cell: String,
    /// How far the parcel is lifted, m: the scene's `settle_after_lift`, after which the
    /// others settle with the parcel out of their way.
    #[serde(default = "default_rehearsal_height")]
    pub height: f64,
    /// How fast, m/s.
    #[serde(default = "default_rehearsal_speed")]
    pub speed: f64,
    /// Overlap with a neighbour forgiven, m: the simulated robot's check shrinks a held
    /// parcel by as much (`held_inflate`).
    #[serde(default = "default_rehearsal_tolerance")]
    pub tolerance: f64,
}

fn default_rehearsal_height() -> f64 {
    0.3
}
fn default_rehearsal_speed() -> f64 {
    0.4
}
fn default_rehearsal_tolerance() -> f64 {
    0.005
}

fn default_response_time() -> f64 {
    2.0
}
fn default_max_face_tilt() -> f64 {
    0.9
}
fn default_cup_radius() -> f64 {
    0.03
}
fn default_edge_margin() -> f64 {
    0.01
}
fn default_clearance() -> f64 {
    0.06
}

impl Default for OperatorSimConfig {
    fn default() -> Self {
        OperatorSimConfig {
            response_time: default_response_time(),
            max_face_tilt: default_max_face_tilt(),
            cup_radius: default_cup_radius(),
            edge_margin: default_edge_margin(),
            clearance: default_clearance(),
            lift_rehearsal: None,
            clear_by_hand: false,
        }
    }
}

impl OperatorSimConfig {
    /// Checks every field; the error names the first one at fault.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let within = |field: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(ConfigError::new(
                    field,
                    format!("{v} must lie within {lo}..={hi} {unit}"),
                ))
            }
        };
        within("response_time", self.response_time, 0.0, 600.0, "s")?;
        within(
            "max_face_tilt",
            self.max_face_tilt,
            0.0,
            std::f64::consts::FRAC_PI_2,
            "rad",
        )?;
        within("cup_radius", self.cup_radius, 1e-3, 0.5, "m")?;
        within("edge_margin", self.edge_margin, 0.0, 0.2, "m")?;
        within("clearance", self.clearance, 0.0, 0.5, "m")?;
        if let Some(r) = &self.lift_rehearsal {
            within("lift_rehearsal.height", r.height, 0.0, 2.0, "m")?;
            within("lift_rehearsal.speed", r.speed, 0.01, 5.0, "m/s")?;
            within("lift_rehearsal.tolerance", r.tolerance, 0.0, 0.05, "m")?;
        }
        Ok(())
    }

    fn criteria(&self) -> Criteria {
        Criteria {
            max_face_tilt: self.max_face_tilt,
            cup_radius: self.cup_radius,
            edge_margin: self.edge_margin,
            clearance: self.clearance,
        }
    }
}

/// A parcel that rose more than this with a rehearsed lift rode along on it, m (one leaning
/// on the lifted parcel's edge slides off and ends lower).
pub const CARRIED: f64 = 0.05;

/// The true pile, in the cell's static geometry, on which lifts are rehearsed.
struct Rehearsal {
    config: LiftRehearsalConfig,
    scene: Scene,
}

impl Rehearsal {
    fn load(config: &LiftRehearsalConfig) -> Result<Rehearsal, ComponentError> {
        let mut desc = CellDescription::load(std::path::Path::new(&config.cell))
            .map_err(|e| ComponentError::new(format!("lift_rehearsal.cell: {e}")))?;
        // The parcels come from the world port.
        desc.contents = Contents::Parcels(Vec::new());
        let scene = Scene::load(&desc)
            .map_err(|e| ComponentError::new(format!("lift_rehearsal.cell: {e}")))?;
        Ok(Rehearsal {
            config: config.clone(),
            scene,
        })
    }

    /// Whether lifting `offer`'s parcel lets every parcel on it give way.
    fn gives_way(
        &mut self,
        header: &SceneStateHeader,
        parcels: &[ParcelPose],
        offer: &Offer,
    ) -> bool {
        if let Err(e) = apply_pile_state(&mut self.scene, header, parcels) {
            tracing::warn!("operator: cannot rehearse on the world state: {e}");
            return false;
        }
        let c = &self.config;
        match self
            .scene
            .rehearse_lift(ParcelId(offer.parcel), c.height, c.speed, c.tolerance)
        {
            Ok(r) => {
                tracing::debug!(
                    parcel = offer.parcel,
                    "operator: lifting parcel {} {}",
                    offer.parcel,
                    match (r.against, r.carried_parcel) {
                        (Some(other), _) if r.deepest > 0.0 =>
                            format!("would lift into parcel {} by {:.3} m", other.0, r.deepest),
                        (_, Some(other)) if r.carried > CARRIED => format!(
                            "would carry parcel {} {:.3} m up with it",
                            other.0, r.carried
                        ),
                        _ => "lets the parcels on it give way".to_string(),
                    }
                );
                r.gives_way(CARRIED)
            }
            Err(e) => {
                tracing::warn!(
                    parcel = offer.parcel,
                    "operator: cannot rehearse the lift: {e}"
                );
                false
            }
        }
    }
}

/// The `operator-sim` component (see the module docs).
pub struct OperatorSimComponent {
    config: OperatorSimConfig,
    help: Input<HelpRequest>,
    world: SliceInput<SceneStateHeader, ParcelPose>,
    grasp: Output<GraspCandidate>,
    take: Output<HandRemoval>,
    /// The request being answered and when the answer is due (`CLOCK_MONOTONIC` ns).
    pending: Option<(HelpRequest, u64)>,
    answered: u64,
    /// Parcels pointed at since the last one was unloaded.
    tried: Vec<u32>,
    removed: u32,
    /// Whether "nothing to point at" was logged for the pending request.
    told_nothing: bool,
    answers: u64,
    /// Of `answers`, parcels taken out by hand.
    by_hand: u64,
    rehearsal: Option<Rehearsal>,
}

impl Component for OperatorSimComponent {
    const TYPE: &'static str = "operator-sim";
    const SUMMARY: &'static str = "the semi-automatic mode's operator, simulated: answers help \
                                   requests with a grasp on the highest parcel nothing rests \
                                   on, seen in the scene's ground truth";
    type Config = OperatorSimConfig;

    fn default_activity() -> Activity {
        Activity::Periodic {
            period_ms: 50.0,
            priority: 0,
            cpu: None,
            lock_memory: false,
        }
    }

    fn check_config(config: &OperatorSimConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn new(ports: &mut Ports, config: OperatorSimConfig) -> Result<Self, ComponentError> {
        let rehearsal = config
            .lift_rehearsal
            .as_ref()
            .map(Rehearsal::load)
            .transpose()?;
        Ok(OperatorSimComponent {
            rehearsal,
            help: ports.input("help")?,
            world: ports.slice_input("world")?,
            grasp: ports.output("grasp")?,
            take: ports.output("take")?,
            config,
            pending: None,
            answered: 0,
            tried: Vec::new(),
            removed: 0,
            told_nothing: false,
            answers: 0,
            by_hand: 0,
        })
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.grasp.update_connections();
        self.take.update_connections();
        Ok(())
    }

    fn update(&mut self, cx: &Context) -> Result<(), ComponentError> {
        if let Some(h) = self.help.read().new_value().copied()
            && h.request_id != self.answered
        {
            let due = cx.now_ns + (self.config.response_time * 1e9) as u64;
            self.pending = Some((h, due));
            self.told_nothing = false;
        }
        let Some((help, due)) = self.pending else {
            return Ok(());
        };
        let msg = match self.world.read() {
            Read::New(m) | Read::Old(m) => m,
            Read::NoData => return Ok(()),
        };
        if msg.header.removed > self.removed {
            self.removed = msg.header.removed;
            self.tried.clear();
        }
        if cx.now_ns < due {
            return Ok(());
        }
        let criteria = self.config.criteria();
        let header = msg.header;
        let rehearsal = &mut self.rehearsal;
        let mut gives_way = |o: &Offer| {
            rehearsal
                .as_mut()
                .is_some_and(|r| r.gives_way(header, msg.data, o))
        };
        let mut offer = choose(msg.data, &criteria, &self.tried, &mut gives_way);
        if offer.is_none() && self.config.clear_by_hand {
            // Pointing did not help, or there is nothing to point at.
            if let Some(parcel) = by_hand(msg.data, &criteria, &self.tried) {
                self.take_out(help, parcel, cx.now_ns);
                return Ok(());
            }
        }
        if offer.is_none() && !self.tried.is_empty() {
            // Everything on offer was tried: the pile may have moved since, start over.
            self.tried.clear();
            offer = choose(msg.data, &criteria, &self.tried, &mut gives_way);
        }
        let Some(offer) = offer else {
            if !self.told_nothing {
                tracing::warn!(
                    help = help.request_id,
                    "operator: no parcel to point at (every face is covered, too steep or too \
                     small)"
                );
                self.told_nothing = true;
            }
            return Ok(());
        };
        tracing::info!(
            help = help.request_id,
            parcel = offer.parcel,
            "operator points at parcel {} (its face tilted {:.0}°, centre at z {:.3} m{})",
            offer.parcel,
            offer.tilt.to_degrees(),
            offer.grasp.translation.z,
            if offer.covered {
                "; what rests on it gives way when it is lifted"
            } else {
                ""
            }
        );
        self.answer(help, offer.candidate());
        self.tried.push(offer.parcel);
        Ok(())
    }

    fn stop(&mut self, _cx: &Context) {
        tracing::info!(
            "operator-sim stopped: {} help requests answered ({} by taking a parcel out by \
             hand)",
            self.answers,
            self.by_hand
        );
    }
}

impl OperatorSimComponent {
    /// Takes `parcel` out by hand and answers `help` so ([`GraspKind::ByHand`]).
    fn take_out(&mut self, help: HelpRequest, parcel: u32, now_ns: u64) {
        tracing::info!(
            help = help.request_id,
            parcel,
            "operator takes parcel {parcel} out by hand (pointing did not help)"
        );
        // A failed write is counted by the port; the sequencer asks again after its timeout.
        let _ = self.take.write(HandRemoval {
            stamp_ns: now_ns,
            request_id: help.request_id,
            parcel,
            reserved: 0,
        });
        self.answer(
            help,
            GraspCandidate {
                id: parcel,
                kind: GraspKind::ByHand as u32,
                ..GraspCandidate::default()
            },
        );
        self.tried.clear();
        self.by_hand += 1;
    }

    /// Writes `grasp` as the answer to `help`; the request is done.
    fn answer(&mut self, help: HelpRequest, grasp: GraspCandidate) {
        // A failed write is counted by the port; the sequencer asks again after its timeout.
        let _ = self.grasp.write(grasp);
        self.answered = help.request_id;
        self.pending = None;
        self.answers += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kiste_scene::component::{GripperModel, SimWorld};
    use nalgebra::{Isometry3, UnitQuaternion, Vector3};
    use std::mem::MaybeUninit;

    const CELL: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/cells/pedestal-cell.ron"
    );

    /// The world state of `parcels` (size, centre, tilt about y) settled in the empty cell.
    fn settled(parcels: &[([f64; 3], [f64; 3], f64)]) -> (SceneStateHeader, Vec<ParcelPose>) {
        let mut desc = CellDescription::load(CELL.as_ref()).unwrap();
        desc.contents = Contents::Parcels(Vec::new());
        let mut scene = Scene::load(&desc).unwrap();
        for (size, at, tilt) in parcels {
            let pose = Isometry3::from_parts(
                Vector3::from(*at).into(),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), *tilt),
            );
            scene.add_parcel(Vector3::from(*size), 4.0, pose).unwrap();
        }
        assert!(scene.settle().at_rest);
        let world = SimWorld::new(scene, GripperModel::default(), 0.3);
        let mut out = vec![MaybeUninit::uninit(); world.scene().parcels().len()];
        world.fill_parcels(&mut out);
        let poses = out
            .into_iter()
            .map(|p| unsafe { p.assume_init() })
            .collect();
        (world.header(0), poses)
    }

    fn rehearsal() -> Rehearsal {
        Rehearsal::load(&LiftRehearsalConfig {
            cell: CELL.into(),
            height: default_rehearsal_height(),
            speed: default_rehearsal_speed(),
            tolerance: default_rehearsal_tolerance(),
        })
        .unwrap()
    }

    fn offer_on(parcels: &[ParcelPose], id: u32) -> Offer {
        let criteria = OperatorSimConfig::default().criteria();
        crate::choice::offers(parcels, &criteria)
            .into_iter()
            .find(|o| o.parcel == id)
            .expect("offered")
    }

    #[test]
    fn a_parcel_leaning_on_the_edge_gives_way_one_lying_on_top_does_not() {
        // Two parcels on the container's floor 25 cm apart, a long one leaning from the
        // floor beside the first onto its far edge.
        let (header, pile) = settled(&[
            ([0.3, 0.3, 0.2], [2.0, 0.0, 0.12], 0.0),
            ([0.12, 0.3, 0.45], [2.27, 0.0, 0.25], -0.45),
        ]);
        let low = offer_on(&pile, 0);
        assert!(
            low.covered,
            "the leaning one reaches over the first: {low:?}"
        );
        let mut r = rehearsal();
        assert!(r.gives_way(&header, &pile, &low));

        // One lying flat on the other half of another is carried along.
        let (header, pile) = settled(&[
            ([0.4, 0.3, 0.2], [2.0, 0.0, 0.12], 0.0),
            ([0.2, 0.3, 0.1], [2.08, 0.0, 0.28], 0.0),
        ]);
        let low = offer_on(&pile, 0);
        assert!(low.covered);
        assert!(!r.gives_way(&header, &pile, &low));
    }
}
