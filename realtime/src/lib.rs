//! # kiste-realtime
//!
//! The runtime every kiste component is built on:
//!
//! - [`Component`]: OROCOS-style lifecycle hooks (configure, start, update, stop, cleanup,
//!   recover), each a no-op by default; configure and start may refuse.
//! - [`ports`]: typed zero-copy iceoryx2 ports — fixed-size payloads and header + slice
//!   payloads — whose reads tell [`Read::NoData`], [`Read::Old`] and [`Read::New`] apart.
//! - [`spec`]: what the deployer hands a component process (wiring, policies, activity).
//! - [`runner`]: the process side of the deployer↔component protocol and the activities
//!   (periodic on an absolute clock with SCHED_FIFO, triggered by input events, free-running).
//! - [`stats`]: allocation-free loop statistics published with the [`status`].
//! - [`alloc`]: [`alloc::RtAllocator`], a global allocator that serves the real-time loops from
//!   a pre-allocated TLSF pool, with counters proving nothing in a loop reached the system
//!   allocator.
//!
//! See `docs/protocol.md` in the repository for the protocol and `docs/realtime.md` for the
//! real-time rules.

pub mod alloc;
pub mod alloc_count;
pub mod clock;
pub mod component;
pub mod describe;
pub mod ports;
pub mod rt;
pub mod runner;
pub mod spec;
pub mod stats;
pub mod status;
pub mod time;

pub use component::{Component, ComponentError, ConfigError, Context, Severity, State};
pub use ports::{
    FrameHeader, Input, Output, Payload, Ports, Read, SliceInput, SliceMsg, SliceOutput,
};
pub use spec::{Activity, ConnectionPolicy};

/// Re-exported so component crates derive payloads with the same iceoryx2 version.
pub use iceoryx2;
