//! The `operator-sim` component: [`crate::choice`] on ports.
//!
//! | port | direction | payload | |
//! |---|---|---|---|
//! | `help` | input | `HelpRequest` | the sequencer asks for a grasp |
//! | `world` | input | `SceneStateHeader` + `[ParcelPose]` | the true scene (the `scene` component) |
//! | `grasp` | output | `GraspCandidate` | the operator's grasp, to the sequencer's `operator` input |
//!
//! Each help request is answered once, `response_time` after it arrived, from the newest
//! scene state then. Parcels pointed at are remembered and not offered again until the
//! scene reports one more parcel unloaded; when every parcel on offer has been tried, the
//! list starts over.

use kiste_interfaces::picking::{GraspCandidate, GraspKind, HelpRequest};
use kiste_interfaces::{ParcelPose, SceneStateHeader};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
    SliceInput,
};
use kiste_scene::component::pose_to_msg;
use serde::{Deserialize, Serialize};

use crate::choice::{Criteria, choose};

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

impl Default for OperatorSimConfig {
    fn default() -> Self {
        OperatorSimConfig {
            response_time: default_response_time(),
            max_face_tilt: default_max_face_tilt(),
            cup_radius: default_cup_radius(),
            edge_margin: default_edge_margin(),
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
        within("edge_margin", self.edge_margin, 0.0, 0.2, "m")
    }

    fn criteria(&self) -> Criteria {
        Criteria {
            max_face_tilt: self.max_face_tilt,
            cup_radius: self.cup_radius,
            edge_margin: self.edge_margin,
        }
    }
}

/// The `operator-sim` component (see the module docs).
pub struct OperatorSimComponent {
    config: OperatorSimConfig,
    help: Input<HelpRequest>,
    world: SliceInput<SceneStateHeader, ParcelPose>,
    grasp: Output<GraspCandidate>,
    /// The request being answered and when the answer is due (`CLOCK_MONOTONIC` ns).
    pending: Option<(HelpRequest, u64)>,
    answered: u64,
    /// Parcels pointed at since the last one was unloaded.
    tried: Vec<u32>,
    removed: u32,
    /// Whether "nothing to point at" was logged for the pending request.
    told_nothing: bool,
    answers: u64,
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
        Ok(OperatorSimComponent {
            help: ports.input("help")?,
            world: ports.slice_input("world")?,
            grasp: ports.output("grasp")?,
            config,
            pending: None,
            answered: 0,
            tried: Vec::new(),
            removed: 0,
            told_nothing: false,
            answers: 0,
        })
    }

    fn start(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.grasp.update_connections();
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
        let mut offer = choose(msg.data, &criteria, &self.tried);
        if offer.is_none() && !self.tried.is_empty() {
            // Everything on offer was tried: the pile may have moved since, start over.
            self.tried.clear();
            offer = choose(msg.data, &criteria, &self.tried);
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
            "operator points at parcel {} (its face tilted {:.0}°, centre at z {:.3} m)",
            offer.parcel,
            offer.tilt.to_degrees(),
            offer.grasp.translation.z
        );
        let grasp = GraspCandidate {
            id: offer.parcel,
            kind: GraspKind::Suction as u32,
            pose: pose_to_msg(&offer.grasp),
            coverage: 1.0,
            ..GraspCandidate::default()
        };
        // A failed write is counted by the port; the sequencer asks again after its timeout.
        let _ = self.grasp.write(grasp);
        self.tried.push(offer.parcel);
        self.answered = help.request_id;
        self.pending = None;
        self.answers += 1;
        Ok(())
    }

    fn stop(&mut self, _cx: &Context) {
        tracing::info!(
            "operator-sim stopped: {} help requests answered",
            self.answers
        );
    }
}
