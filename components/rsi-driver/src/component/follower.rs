//! The socket-free core of the component: from the set-point stream and the timing of the
//! robot's frames to the target of each answer (robot schedule, evaluation, shaping).

use kiste_interfaces::{JointSetpoint, Joints};

use super::RsiComponentConfig;
use super::shaper::{Feedback, SetpointRing, Shaper, ShaperMode};
use super::timebase::TimeBase;

/// Set-points further apart than this many cycles are not interpolated between: a longer gap
/// means the generator stopped and started again (interpolating across it made the robot
/// leave its joint range), while a `Data` connection skips samples only when the generator
/// catches up after a stall.
pub const MAX_GAP_CYCLES: f64 = 5.0;
/// The newest set-point is extrapolated at most this many cycles past its stamp; later, the
/// stream counts as lost and the shaper brakes. (Extrapolating a set-point that accelerates
/// toward a waypoint near a joint limit for longer left the robot too little room to stop.)
pub const MAX_AHEAD_CYCLES: f64 = 2.0;
/// An arrival this far off the estimated schedule restarts it, ns (less than the set-point
/// history, [`super::shaper::RING_LEN`] cycles).
pub const SCHEDULE_RESTART_NS: u64 = 300_000_000;

/// Follows the set-point stream on the robot's schedule; one [`target`](Self::target) per
/// frame. Used by [`super::RsiDriverComponent`], and usable on its own (simulations, tests).
///
/// ```
/// use kiste_interfaces::JointSetpoint;
/// use kiste_rsi_driver::component::RsiComponentConfig;
/// use kiste_rsi_driver::component::follower::SetpointFollower;
///
/// let mut f = SetpointFollower::new(&RsiComponentConfig::default());
/// let start = [0.0, -1.5, 1.5, 0.0, 1.5, 0.0];
/// f.begin(start);
/// // The generator's stream: at rest at the start, then moving A1 at 0.5 rad/s.
/// let t0 = 1_000_000_000u64;
/// for k in 0..10u64 {
///     let mut sp = JointSetpoint { stamp_ns: t0 + k * 12_000_000, position: start, ..Default::default() };
///     if k >= 5 {
///         sp.velocity[0] = 0.5;
///         sp.position[0] = 0.5 * (k - 5) as f64 * 0.012;
///     }
///     f.offer(&sp);
/// }
/// // Frames of the robot every 12 ms from t0 + 60 ms: each is evaluated 24 ms earlier.
/// let mut q = [0.0; 6];
/// for m in 0..5u64 {
///     q = f.target(5000 + 12 * m, Some(12), t0 + 60_000_000 + m * 12_000_000, None);
/// }
/// // The last one at t0 + 108 ms is evaluated at 84 ms, where the stream is at 0.012 rad.
/// assert!((q[0] - 0.012).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct SetpointFollower {
    ring: SetpointRing,
    shaper: Shaper,
    timebase: TimeBase,
    lookahead_ns: i64,
    timeout_ns: u64,
    max_gap_ns: u64,
    max_ahead_ns: u64,
    previous_ipoc: Option<u64>,
    frames: u32,
}

impl SetpointFollower {
    /// A follower with the timing and limits of `config` (validate it first).
    pub fn new(config: &RsiComponentConfig) -> Self {
        SetpointFollower {
            ring: SetpointRing::new(),
            shaper: Shaper::new(config.shaper_limits()),
            timebase: TimeBase::new(config.cycle, SCHEDULE_RESTART_NS),
            lookahead_ns: (config.lookahead * 1e9).round() as i64,
            timeout_ns: (config.setpoint_timeout * 1e9).round() as u64,
            max_gap_ns: (MAX_GAP_CYCLES * config.cycle * 1e9).round() as u64,
            max_ahead_ns: (MAX_AHEAD_CYCLES * config.cycle * 1e9).round() as u64,
            previous_ipoc: None,
            frames: 1,
        }
    }

    /// Adds a set-point of the stream.
    pub fn offer(&mut self, setpoint: &JointSetpoint) {
        self.ring.push(*setpoint);
    }

    /// Forgets the stream (a new generator, a restart).
    pub fn clear(&mut self) {
        self.ring.clear();
    }

    /// Starts an RSI session at `start`, the robot's position when RSI started.
    pub fn begin(&mut self, start: Joints) {
        self.shaper.begin(start);
        self.timebase.reset();
        self.previous_ipoc = None;
        self.frames = 1;
    }

    /// Ends the session.
    pub fn end(&mut self) {
        self.shaper.end();
        self.timebase.reset();
        self.previous_ipoc = None;
    }

    /// Whether a session is active.
    pub fn active(&self) -> bool {
        self.shaper.mode() != ShaperMode::Idle
    }

    /// The target for the frame `ipoc` (IPOC increment per cycle `ipoc_step`, once known)
    /// that arrived at `arrival_ns` reporting `feedback`: the stream evaluated on the robot's
    /// schedule plus the lookahead if it is fresh, shaped (braking ramp when lost, jumps
    /// refused, a robot that does not follow yielded to).
    pub fn target(
        &mut self,
        ipoc: u64,
        ipoc_step: Option<u64>,
        arrival_ns: u64,
        feedback: Option<&Feedback>,
    ) -> Joints {
        self.frames = match (self.previous_ipoc, ipoc_step) {
            (Some(p), Some(s)) if s > 0 => (ipoc.saturating_sub(p) / s).clamp(1, 1000) as u32,
            _ => 1,
        };
        self.previous_ipoc = Some(ipoc);
        let robot_time = self.timebase.observe(ipoc, ipoc_step, arrival_ns);
        let eval_ns = (i128::from(robot_time) + i128::from(self.lookahead_ns)).max(0) as u64;
        let fresh = self
            .ring
            .latest()
            .is_some_and(|s| arrival_ns.saturating_sub(s.stamp_ns) <= self.timeout_ns);
        let candidate = if fresh {
            self.ring
                .position_at(eval_ns, self.max_gap_ns, self.max_ahead_ns)
        } else {
            None
        };
        *self.shaper.step(candidate, self.frames, feedback)
    }

    /// Robot cycles between the last two frames (1 unless the robot skipped cycles).
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// The shaper (mode, faults, counters).
    pub fn shaper(&self) -> &Shaper {
        &self.shaper
    }

    /// The robot-schedule estimate.
    pub fn timebase(&self) -> &TimeBase {
        &self.timebase
    }

    /// The set-points held.
    pub fn ring(&self) -> &SetpointRing {
        &self.ring
    }
}
