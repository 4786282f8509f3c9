//! The driver's diagnostics payload, published on the component's `link` output.

use std::fmt::Write as _;

use iceoryx2::prelude::*;
use kiste_realtime::stats::Histogram;

use crate::driver::DriverCounters;
use crate::error::ParseErrorKind;
use crate::socket::SocketCounters;

use super::shaper::{ShaperCounters, ShaperMode};

/// Number of malformed-datagram kinds counted separately (see [`ParseErrorKind`]).
pub const MALFORMED_KINDS: usize = ParseErrorKind::COUNT;

/// Counters of the RSI link as the `rsi-driver` component sees it, published about every
/// 100 ms on its `link` port (and once more when it stops), so that deployments, benchmarks
/// and tests can tell how the link went without touching the real-time loop.
///
/// Every datagram received is counted in exactly one of `frames`, `dropped_foreign`,
/// `skipped_short_first`, `ignored_stale` and `malformed` (`datagrams` is their sum).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("kiste::RsiLinkStatus")]
pub struct RsiLinkStatus {
    /// `CLOCK_MONOTONIC` time of this status (ns).
    pub stamp_ns: u64,
    /// Datagrams received on the socket.
    pub datagrams: u64,
    /// Valid new `<Rob>` frames (each one answered unless `reply_errors`/`send_errors`).
    pub frames: u64,
    /// Datagrams from an address other than the configured robot (dropped).
    pub dropped_foreign: u64,
    /// Short first frames skipped (RSI 2.3 and older).
    pub skipped_short_first: u64,
    /// Well-formed frames whose IPOC was not newer than the last one (not answered).
    pub ignored_stale: u64,
    /// Malformed datagrams, all kinds.
    pub malformed: u64,
    /// Malformed datagrams by kind, indexed by [`ParseErrorKind::index`].
    pub malformed_by_kind: [u64; MALFORMED_KINDS],
    /// Valid frames whose IPOC did not advance by the usual step (the robot skipped cycles).
    pub ipoc_jumps: u64,
    /// Answers that could not be composed.
    pub reply_errors: u64,
    /// Answers sent.
    pub replies_sent: u64,
    /// Answers the kernel refused to send.
    pub send_errors: u64,
    /// Receive calls that timed out (no datagram within the receive timeout).
    pub receive_timeouts: u64,
    /// Receive calls that failed otherwise.
    pub receive_errors: u64,
    /// The robot's count of late answers (`Delay` of the latest frame).
    pub late_answers: u64,
    /// RSI sessions seen (a session ends after `session_timeout` without frames).
    pub sessions: u64,
    /// Cycles answered from the set-point stream.
    pub tracking_cycles: u64,
    /// Cycles holding a position (no set-point yet, or at rest after braking).
    pub holding_cycles: u64,
    /// Cycles on the driver's own braking ramp.
    pub braking_cycles: u64,
    /// Times the set-point stream was lost while tracking.
    pub setpoint_losses: u64,
    /// Cycles whose set-point was refused as a jump.
    pub rejected_setpoints: u64,
    /// Times the robot stopped taking the set-points (faulted or halted on its side).
    pub robot_not_following: u64,
    /// Cycles yielding to a robot that does not follow.
    pub yielding_cycles: u64,
    /// Frames whose target was taken over from the robot's commanded motion (after a missed
    /// answer, or stopped where the robot stopped on its own).
    pub reanchored: u64,
    /// Of those, frames whose set-point could be rejoined without braking.
    pub rejoined: u64,
    /// Times the robot's schedule estimate was restarted.
    pub schedule_restarts: u64,
    /// IPOC of the latest frame.
    pub last_ipoc: u64,
    /// The shaper's [`ShaperMode`] as `u32`.
    pub mode: u32,
    /// 1 while an RSI session is active.
    pub session_active: u32,
    /// Time from a datagram's arrival to its answer having been sent.
    pub answer_time: Histogram,
}

impl Default for RsiLinkStatus {
    fn default() -> Self {
        RsiLinkStatus {
            stamp_ns: 0,
            datagrams: 0,
            frames: 0,
            dropped_foreign: 0,
            skipped_short_first: 0,
            ignored_stale: 0,
            malformed: 0,
            malformed_by_kind: [0; MALFORMED_KINDS],
            ipoc_jumps: 0,
            reply_errors: 0,
            replies_sent: 0,
            send_errors: 0,
            receive_timeouts: 0,
            receive_errors: 0,
            late_answers: 0,
            sessions: 0,
            tracking_cycles: 0,
            holding_cycles: 0,
            braking_cycles: 0,
            setpoint_losses: 0,
            rejected_setpoints: 0,
            robot_not_following: 0,
            yielding_cycles: 0,
            reanchored: 0,
            rejoined: 0,
            schedule_restarts: 0,
            last_ipoc: 0,
            mode: ShaperMode::Idle as u32,
            session_active: 0,
            answer_time: Histogram::new(),
        }
    }
}

impl RsiLinkStatus {
    /// Copies the library's counters in (no allocation).
    pub fn absorb(
        &mut self,
        driver: &DriverCounters,
        socket: &SocketCounters,
        shaper: &ShaperCounters,
    ) {
        self.datagrams = driver.datagrams;
        self.frames = driver.frames;
        self.dropped_foreign = driver.dropped_foreign;
        self.skipped_short_first = driver.skipped_short_first;
        self.ignored_stale = driver.ignored_stale;
        self.malformed = driver.malformed.total();
        self.malformed_by_kind = driver.malformed.0;
        self.ipoc_jumps = driver.ipoc_jumps;
        self.reply_errors = driver.reply_errors;
        self.replies_sent = socket.replies_sent;
        self.send_errors = socket.send_errors;
        self.receive_timeouts = socket.timeouts;
        self.tracking_cycles = shaper.tracking;
        self.holding_cycles = shaper.holding;
        self.braking_cycles = shaper.braking;
        self.setpoint_losses = shaper.losses;
        self.rejected_setpoints = shaper.rejected;
        self.robot_not_following = shaper.not_following;
        self.yielding_cycles = shaper.yielding;
        self.reanchored = shaper.reanchored;
        self.rejoined = shaper.rejoined;
    }

    /// The shaper mode as the enum.
    pub fn mode(&self) -> ShaperMode {
        match self.mode {
            1 => ShaperMode::Holding,
            2 => ShaperMode::Tracking,
            3 => ShaperMode::Braking,
            4 => ShaperMode::Stopped,
            5 => ShaperMode::Yielding,
            _ => ShaperMode::Idle,
        }
    }

    /// Non-zero malformed counts with their kind names (`"truncated"`, ...).
    pub fn malformed_named(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        ParseErrorKind::ALL
            .iter()
            .map(|k| (k.name(), self.malformed_by_kind[k.index()]))
            .filter(|(_, n)| *n > 0)
    }

    /// One line for logs and reports (allocates: not for the real-time loop).
    pub fn summary(&self) -> String {
        let mut s = format!(
            "datagrams {} frames {} answered {} foreign {} stale {} short-first {} malformed {}",
            self.datagrams,
            self.frames,
            self.replies_sent,
            self.dropped_foreign,
            self.ignored_stale,
            self.skipped_short_first,
            self.malformed
        );
        if self.malformed > 0 {
            s.push_str(" (");
            for (i, (name, n)) in self.malformed_named().enumerate() {
                let sep = if i == 0 { "" } else { ", " };
                let _ = write!(s, "{sep}{name} {n}");
            }
            s.push(')');
        }
        let answer = self.answer_time.summary();
        let _ = write!(
            s,
            "; late answers (robot) {} ipoc jumps {} sessions {}; cycles tracking {} holding {} \
             braking {} yielding {}, set-point losses {} refused {}, robot not following {}, \
             re-anchored {} (rejoined {}); schedule restarts {}; answer p50/p99/max \
             {:.0}/{:.0}/{:.0} µs",
            self.late_answers,
            self.ipoc_jumps,
            self.sessions,
            self.tracking_cycles,
            self.holding_cycles,
            self.braking_cycles,
            self.yielding_cycles,
            self.setpoint_losses,
            self.rejected_setpoints,
            self.robot_not_following,
            self.reanchored,
            self.rejoined,
            self.schedule_restarts,
            answer.p50,
            answer.p99,
            answer.max
        );
        s
    }
}

/// What an [`RsiIncident`] reports.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IncidentKind {
    /// A datagram that did not parse; `detail` is the [`ParseErrorKind::index`].
    Malformed = 1,
    /// A datagram from an address other than the robot; `detail` is its source port.
    Foreign = 2,
    /// A frame whose IPOC was not newer than the last one; `detail` is 0.
    Stale = 3,
    /// The set-point stream was lost while tracking; the driver brakes. `detail` is 0.
    SetpointLost = 4,
    /// A set-point was refused as a jump; `detail` is 0.
    SetpointRefused = 5,
    /// The robot stopped taking the set-points; `detail` is 0.
    NotFollowing = 6,
}

/// One incident of the RSI link, written on the component's incident ports (`malformed`,
/// `foreign`, `stale`, `setpoint_faults` — lost or refused set-points and a robot that stopped
/// following), one sample each, so that the deployer's report
/// counts them as those ports' `sent`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("kiste::RsiIncident")]
pub struct RsiIncident {
    /// `CLOCK_MONOTONIC` time the datagram arrived (ns).
    pub stamp_ns: u64,
    /// An [`IncidentKind`] as `u32`.
    pub kind: u32,
    /// Kind-specific detail (see [`IncidentKind`]).
    pub detail: u32,
    /// Incidents of this kind so far, this one included.
    pub total: u64,
    /// IPOC of the latest valid frame at the time.
    pub ipoc: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absorbs_counters_and_names_malformed_kinds() {
        let mut d = DriverCounters {
            datagrams: 10,
            frames: 6,
            dropped_foreign: 1,
            ..DriverCounters::default()
        };
        d.malformed.record(ParseErrorKind::Truncated);
        d.malformed.record(ParseErrorKind::Truncated);
        d.malformed.record(ParseErrorKind::NotFinite);
        let socket = SocketCounters {
            replies_sent: 6,
            ..SocketCounters::default()
        };
        let mut st = RsiLinkStatus::default();
        st.absorb(&d, &socket, &ShaperCounters::default());
        assert_eq!((st.frames, st.malformed, st.replies_sent), (6, 3, 6));
        let named: Vec<_> = st.malformed_named().collect();
        assert_eq!(named, vec![("truncated", 2), ("not_finite", 1)]);
        let line = st.summary();
        assert!(
            line.contains("malformed 3 (truncated 2, not_finite 1)"),
            "{line}"
        );
        unsafe {
            assert_eq!(
                <RsiLinkStatus as ZeroCopySend>::type_name(),
                "kiste::RsiLinkStatus"
            );
        }
    }
}
