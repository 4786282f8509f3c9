//! `operator-sim`: the operator of the semi-automatic mode (reference chapter 5), simulated.
//!
//! When the automatic cycle fails `max_failures` times in a row the sequencer asks for help on
//! its `help` port and waits for a grasp on its `operator` input. In a real cell a person
//! answers: they look into the container, see which parcel can come out and point at it. This
//! component stands in for that person in simulated cells and soak tests, so a cell that needs
//! help keeps going instead of waiting for ever. It sees what a person sees, the *true* scene
//! (the `scene` component's `world` port), never the scans: it is part of the simulated world,
//! like the scene and the simulated robot, and a real cell replaces it by the operator's user
//! interface on the same two ports.
//!
//! Its choice ([`choose`]) is the parcel a careful person would take: the one whose most
//! upward face is highest, of those nothing lies on (no other parcel reaches into the space
//! straight above the face) and whose face holds the cup. The grasp is that face's centre,
//! approached along its normal. The sequencer plans it like any grasp; the planner skips only
//! its lift guard for it, since the operator has seen that nothing rests on the parcel. If
//! the plan or the pick fails the sequencer asks again, and the operator points at the next
//! parcel; parcels tried are not offered again until one has been unloaded.

pub mod choice;
pub mod component;

pub use choice::{Criteria, Offer, choose, offers};
pub use component::{OperatorSimComponent, OperatorSimConfig};
