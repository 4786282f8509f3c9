//! From the motion generator's set-point stream to one target per robot cycle.
//!
//! * [`SetpointRing`] keeps the last set-points read, so that a robot cycle is evaluated from
//!   the newest set-point that holds at or before its time (the motion generator and the robot
//!   run on different schedules).
//! * [`Shaper`] turns the evaluated set-point into the target of the answer and guards the
//!   robot: a set-point stream that stops (the generator died or stalls) is replaced by a
//!   braking ramp within the configured deceleration, a set-point that jumps (faster than
//!   the velocity bound, or away from the robot when resuming) is refused, and a robot that
//!   stopped taking the set-points (faulted or halted on its own side) is followed to rest
//!   instead of being commanded. A robot that missed an answer (it came late: the robot's
//!   late counter grew) moved on its own for that cycle; the shaper continues from what the
//!   robot was commanded, not from what it sent, so the next target is a step the robot can
//!   take. Nothing allocates.

use kiste_interfaces::{AXES, JointSetpoint, Joints, robot_faults};

/// Largest difference, radians, between the robot's commanded position and the target sent
/// the cycle before for the robot to count as following (wire rounding is ≈ 2 µrad).
pub const FOLLOW_TOLERANCE: f64 = 1e-4;
/// Consecutive frames off the sent target after which the robot is not following (a single
/// late answer makes the robot extrapolate for one cycle).
pub const NOT_FOLLOWING_FRAMES: u32 = 3;
/// Frames the robot must follow at rest before the shaper stops yielding.
pub const SETTLED_FRAMES: u32 = 10;
/// Largest change of the actual position between frames, radians, for the robot to be at
/// rest.
pub const REST_STEP: f64 = 1e-5;
/// Without `ASPos` in the frames: at rest, a held target this far from the actual position
/// (radians) is moved to it after [`SETTLED_FRAMES`] frames (the robot stopped elsewhere).
pub const REBASE_DISTANCE: f64 = 2e-3;

/// What the robot reported in the frame being answered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Actual axis positions, radians.
    pub actual: Joints,
    /// The robot's commanded axis positions (`ASPos`), if the frames carry them.
    pub commanded: Option<Joints>,
    /// The robot's count of late answers (`Delay`), if the frames carry it: when it grew, the
    /// robot did not take the last answer.
    pub late: Option<u64>,
}

/// Velocity and acceleration margin, relative to the limits, of a set-point that rejoins the
/// stream after the robot missed an answer.
pub const REJOIN_MARGIN: f64 = 0.9;

/// Set-points kept for evaluation (32 × 12 ms ≈ 380 ms of history).
pub const RING_LEN: usize = 32;

/// The last [`RING_LEN`] set-points, ordered by their stamps.
#[derive(Debug, Clone)]
pub struct SetpointRing {
    buf: [JointSetpoint; RING_LEN],
    len: usize,
    /// Index of the oldest entry.
    head: usize,
}

impl Default for SetpointRing {
    fn default() -> Self {
        Self::new()
    }
}

impl SetpointRing {
    /// An empty ring.
    pub fn new() -> Self {
        SetpointRing {
            buf: [JointSetpoint::default(); RING_LEN],
            len: 0,
            head: 0,
        }
    }

    /// Forgets every set-point.
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// Number of set-points held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the ring is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn get(&self, i: usize) -> &JointSetpoint {
        &self.buf[(self.head + i) % RING_LEN]
    }

    /// Adds a set-point. One with the newest stamp again replaces it; an older stamp means
    /// the generator restarted on a new schedule, so the history is dropped first.
    pub fn push(&mut self, sp: JointSetpoint) {
        if let Some(newest) = self.latest() {
            if sp.stamp_ns == newest.stamp_ns {
                let i = (self.head + self.len - 1) % RING_LEN;
                self.buf[i] = sp;
                return;
            }
            if sp.stamp_ns < newest.stamp_ns {
                self.clear();
            }
        }
        if self.len == RING_LEN {
            self.buf[self.head] = sp;
            self.head = (self.head + 1) % RING_LEN;
        } else {
            let i = (self.head + self.len) % RING_LEN;
            self.buf[i] = sp;
            self.len += 1;
        }
    }

    /// The newest set-point.
    pub fn latest(&self) -> Option<&JointSetpoint> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// The newest set-point whose stamp is not after `t_ns`, else the oldest one.
    pub fn at(&self, t_ns: u64) -> Option<&JointSetpoint> {
        (0..self.len)
            .rev()
            .map(|i| self.get(i))
            .find(|s| s.stamp_ns <= t_ns)
            .or_else(|| (self.len > 0).then(|| self.get(0)))
    }

    /// The position the stream commands at `t_ns`: between two held set-points at most
    /// `max_gap_ns` apart, the quintic Hermite interpolation of their positions, velocities
    /// and accelerations (exact for the piecewise-cubic trajectories of a jerk-limited
    /// generator up to a jerk switch inside the interval, where the error is a few µrad);
    /// up to `max_ahead_ns` after the newest one, its Taylor extrapolation
    /// ([`JointSetpoint::position_at`]). Anywhere else — before the oldest, in a gap of the
    /// stream (the generator stopped and started again), too far after the newest — the
    /// stream says nothing: `None`.
    pub fn position_at(&self, t_ns: u64, max_gap_ns: u64, max_ahead_ns: u64) -> Option<Joints> {
        let newest = self.latest()?;
        if t_ns >= newest.stamp_ns {
            return (t_ns - newest.stamp_ns <= max_ahead_ns).then(|| newest.position_at(t_ns));
        }
        let (i, b) = (0..self.len)
            .map(|i| (i, self.get(i)))
            .find(|(_, s)| s.stamp_ns > t_ns)?;
        if i == 0 {
            return None;
        }
        let a = self.get(i - 1);
        (b.stamp_ns - a.stamp_ns <= max_gap_ns).then(|| hermite(a, b, t_ns))
    }

    /// Whether `t_ns` lies between two held set-points (interpolated, not extrapolated).
    pub fn brackets(&self, t_ns: u64) -> bool {
        self.len >= 2 && self.get(0).stamp_ns <= t_ns && t_ns < self.get(self.len - 1).stamp_ns
    }
}

/// Quintic Hermite interpolation between set-points `a` and `b` (`a.stamp_ns <= t_ns <=
/// b.stamp_ns`, `a.stamp_ns < b.stamp_ns`).
pub fn hermite(a: &JointSetpoint, b: &JointSetpoint, t_ns: u64) -> Joints {
    let span = (b.stamp_ns - a.stamp_ns) as f64 * 1e-9;
    let s = ((t_ns.saturating_sub(a.stamp_ns)) as f64 * 1e-9 / span).clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5);
    let h3 = 0.5 * (s3 - 2.0 * s4 + s5);
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let t2 = span * span;
    let mut p = [0.0; AXES];
    for (i, q) in p.iter_mut().enumerate() {
        *q = h0 * a.position[i]
            + h1 * a.velocity[i] * span
            + h2 * a.acceleration[i] * t2
            + h3 * b.acceleration[i] * t2
            + h4 * b.velocity[i] * span
            + h5 * b.position[i];
    }
    p
}

/// What the shaper is doing.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ShaperMode {
    /// No RSI session: nothing to shape.
    #[default]
    Idle = 0,
    /// Holding the session's start position until a set-point continuous with it arrives.
    Holding = 1,
    /// Following the set-point stream.
    Tracking = 2,
    /// The stream stopped or jumped: decelerating to rest on its own ramp.
    Braking = 3,
    /// At rest after braking; resumes when a set-point continuous with it arrives.
    Stopped = 4,
    /// The robot does not take the set-points (it stopped on its own): its actual position is
    /// sent until it is at rest and following again, then `Stopped`.
    Yielding = 5,
}

impl ShaperMode {
    /// Lower-case name for reports.
    pub fn as_str(self) -> &'static str {
        match self {
            ShaperMode::Idle => "idle",
            ShaperMode::Holding => "holding",
            ShaperMode::Tracking => "tracking",
            ShaperMode::Braking => "braking",
            ShaperMode::Stopped => "stopped",
            ShaperMode::Yielding => "yielding",
        }
    }
}

/// Bounds of the shaper (all validated by the component's configuration check).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaperLimits {
    /// Robot cycle, seconds.
    pub cycle: f64,
    /// Largest velocity a set-point step may imply, rad/s per axis (above the robot's limits:
    /// this catches jumps; the robot enforces its limits itself).
    pub max_velocity: Joints,
    /// Deceleration of the braking ramp, rad/s² per axis.
    pub deceleration: Joints,
    /// Jerk of the braking ramp, rad/s³ per axis: the ramp's acceleration changes at most by
    /// this rate (a robot's servo follows a jerk-limited stop; an acceleration step can make
    /// one ring).
    pub jerk: Joints,
    /// Largest distance, radians, between a held position and the first set-point that
    /// resumes tracking (resuming from rest needs a set-point at rest there).
    pub resume_tolerance: f64,
    /// Lower joint limits, radians: no target below them is sent.
    pub lower: Joints,
    /// Upper joint limits, radians: no target above them is sent.
    pub upper: Joints,
}

/// Cycle counters of the shaper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ShaperCounters {
    /// Cycles whose target came from the set-point stream.
    pub tracking: u64,
    /// Cycles holding (start position or at rest after braking).
    pub holding: u64,
    /// Cycles on the braking ramp.
    pub braking: u64,
    /// Times the stream stopped while tracking (each starts a braking ramp).
    pub losses: u64,
    /// Cycles whose set-point was refused as a jump.
    pub rejected: u64,
    /// Times the robot stopped taking the set-points (each starts a yielding phase).
    pub not_following: u64,
    /// Cycles yielding to a robot that does not follow.
    pub yielding: u64,
    /// Frames whose target was taken over from the robot's commanded motion: after a missed
    /// answer, or stopped where the robot stopped on its own.
    pub reanchored: u64,
    /// Of those, frames whose set-point could be rejoined (the rest started a braking ramp).
    pub rejoined: u64,
}

/// Turns evaluated set-points into targets, one per robot cycle.
///
/// ```
/// use kiste_rsi_driver::component::shaper::{Shaper, ShaperLimits, ShaperMode};
/// let limits = ShaperLimits {
///     cycle: 0.012,
///     max_velocity: [2.0; 6],
///     deceleration: [2.0; 6],
///     jerk: [20.0; 6],
///     resume_tolerance: 1e-4,
///     lower: [-3.0; 6],
///     upper: [3.0; 6],
/// };
/// let mut s = Shaper::new(limits);
/// s.begin([0.0; 6]);
/// let mut q = [0.0; 6];
/// s.step(Some(q), 1, None); // the stream starts where the robot is: tracking
/// for _ in 0..10 {
///     q[0] += 0.012; // 1 rad/s
///     s.step(Some(q), 1, None);
/// }
/// assert_eq!(s.mode(), ShaperMode::Tracking);
/// s.step(None, 1, None); // the stream stopped: brake from 1 rad/s at 2 rad/s²
/// assert_eq!(s.mode(), ShaperMode::Braking);
/// while s.mode() == ShaperMode::Braking { s.step(None, 1, None); }
/// // v²/2D, plus v·D/2J for building up and releasing the deceleration at the jerk limit.
/// assert!((s.target()[0] - (0.12 + 0.25 + 0.05)).abs() < 0.02, "{:?}", s.target());
/// ```
#[derive(Debug, Clone)]
pub struct Shaper {
    limits: ShaperLimits,
    mode: ShaperMode,
    target: Joints,
    velocity: Joints,
    acceleration: Joints,
    /// Why the current braking ramp started (a [`robot_faults`] bit).
    brake_reason: u32,
    /// Whether this cycle's set-point was refused.
    refused: bool,
    /// Consecutive frames the robot's commanded position was off the sent target.
    off_target: u32,
    /// Consecutive frames the robot followed at rest (yielding) or sat away from the held
    /// target (rebase without `ASPos`).
    settled: u32,
    previous_actual: Option<Joints>,
    /// The robot's commanded position and late count in the previous frame.
    previous_commanded: Option<Joints>,
    previous_late: Option<u64>,
    counters: ShaperCounters,
}

impl Shaper {
    /// An idle shaper.
    pub fn new(limits: ShaperLimits) -> Self {
        Shaper {
            limits,
            mode: ShaperMode::Idle,
            target: [0.0; AXES],
            velocity: [0.0; AXES],
            acceleration: [0.0; AXES],
            brake_reason: 0,
            refused: false,
            off_target: 0,
            settled: 0,
            previous_actual: None,
            previous_commanded: None,
            previous_late: None,
            counters: ShaperCounters::default(),
        }
    }

    /// Starts a session at `start` (the robot's position at RSI start): hold it.
    pub fn begin(&mut self, start: Joints) {
        self.mode = ShaperMode::Holding;
        self.target = start;
        self.velocity = [0.0; AXES];
        self.acceleration = [0.0; AXES];
        self.brake_reason = 0;
        self.refused = false;
        self.off_target = 0;
        self.settled = 0;
        self.previous_actual = None;
        self.previous_commanded = None;
        self.previous_late = None;
    }

    /// Ends the session.
    pub fn end(&mut self) {
        self.mode = ShaperMode::Idle;
        self.velocity = [0.0; AXES];
        self.brake_reason = 0;
        self.refused = false;
    }

    /// The mode.
    pub fn mode(&self) -> ShaperMode {
        self.mode
    }

    /// The target of the last cycle, radians.
    pub fn target(&self) -> &Joints {
        &self.target
    }

    /// The velocity implied by the last two targets, rad/s.
    pub fn velocity(&self) -> &Joints {
        &self.velocity
    }

    /// [`robot_faults`] bits of the last cycle: while braking, why the ramp started
    /// (`SETPOINT_TIMEOUT`: the stream was lost, `DISCONTINUITY`: a set-point jumped,
    /// `POSITION_LIMIT`: a set-point left the joint range); at rest,
    /// `DISCONTINUITY` in a cycle whose set-point was refused. A shaper at rest without a
    /// refused set-point reports none, so that a generator waiting for a fault-free robot at
    /// rest can re-synchronise.
    pub fn faults(&self) -> u32 {
        match self.mode {
            ShaperMode::Braking => self.brake_reason,
            ShaperMode::Yielding => robot_faults::NOT_FOLLOWING,
            _ if self.refused => robot_faults::DISCONTINUITY,
            _ => 0,
        }
    }

    /// The counters.
    pub fn counters(&self) -> &ShaperCounters {
        &self.counters
    }

    /// One robot cycle, `frames` cycles after the previous one (≥ 1); `candidate` is the
    /// fresh set-point evaluated for this cycle, `None` when the stream is lost or never
    /// started; `feedback` is what the robot reported in this frame. Returns the target to
    /// send.
    pub fn step(
        &mut self,
        candidate: Option<Joints>,
        frames: u32,
        feedback: Option<&Feedback>,
    ) -> &Joints {
        let dt = self.limits.cycle * f64::from(frames.max(1));
        let candidate = candidate.filter(|q| q.iter().all(|v| v.is_finite()));
        self.refused = false;
        let missed = self.missed_answer(feedback, dt);
        let at_rest = self.observe_robot(feedback);
        let mut rejoin = false;
        if let Some((commanded, velocity)) = missed {
            rejoin = self.reanchor(commanded, velocity);
        } else if let Some(commanded) = feedback.and_then(|fb| fb.commanded)
            && self.mode == ShaperMode::Stopped
            && !within(&commanded, &self.target, &[FOLLOW_TOLERANCE; AXES])
        {
            // Stopped, the robot commands where it stopped (on its own, away from the held
            // target): hold that, anything else would be a jump. (Holding at the start of a
            // session holds the robot's own start position.)
            self.reanchor(commanded, [0.0; AXES]);
        }
        if self.off_target >= NOT_FOLLOWING_FRAMES
            && !matches!(self.mode, ShaperMode::Idle | ShaperMode::Yielding)
        {
            self.mode = ShaperMode::Yielding;
            self.counters.not_following += 1;
            self.settled = 0;
        }
        match (self.mode, candidate) {
            (ShaperMode::Idle, _) => {}
            (ShaperMode::Yielding, _) => {
                self.counters.yielding += 1;
                self.velocity = [0.0; AXES];
                self.acceleration = [0.0; AXES];
                if let Some(fb) = feedback {
                    // The robot is where it is: command exactly that until it follows.
                    self.target = fb.actual;
                }
                self.settled = if at_rest && self.off_target == 0 {
                    self.settled + 1
                } else {
                    0
                };
                if self.settled >= SETTLED_FRAMES {
                    self.mode = ShaperMode::Stopped;
                    self.settled = 0;
                }
            }
            (ShaperMode::Tracking, Some(q)) => {
                let bound = self.limits.max_velocity.map(|v| v * dt);
                if !self.in_range(&q) {
                    self.counters.rejected += 1;
                    self.refused = true;
                    self.start_braking(robot_faults::POSITION_LIMIT, dt);
                } else if rejoin && !self.can_rejoin(&q, dt) {
                    // The robot moved on its own: the stream is no longer a step away.
                    self.start_braking(robot_faults::NOT_FOLLOWING, dt);
                } else if within(&q, &self.target, &bound) {
                    if rejoin {
                        self.counters.rejoined += 1;
                    }
                    self.follow(q, dt);
                } else {
                    self.counters.rejected += 1;
                    self.refused = true;
                    self.start_braking(robot_faults::DISCONTINUITY, dt);
                }
            }
            (ShaperMode::Tracking, None) => {
                self.counters.losses += 1;
                self.start_braking(robot_faults::SETPOINT_TIMEOUT, dt);
            }
            (ShaperMode::Braking, _) => {
                self.counters.braking += 1;
                self.brake(dt);
            }
            (ShaperMode::Holding | ShaperMode::Stopped, Some(q)) => {
                let bound = [self.limits.resume_tolerance; AXES];
                if within(&q, &self.target, &bound) && self.in_range(&q) {
                    self.follow(q, dt);
                } else {
                    self.counters.rejected += 1;
                    self.counters.holding += 1;
                    self.refused = true;
                    self.velocity = [0.0; AXES];
                    self.acceleration = [0.0; AXES];
                    self.rebase(feedback, at_rest);
                }
            }
            (ShaperMode::Holding | ShaperMode::Stopped, None) => {
                self.counters.holding += 1;
                self.velocity = [0.0; AXES];
                self.acceleration = [0.0; AXES];
                self.rebase(feedback, at_rest);
            }
        }
        &self.target
    }

    /// The robot's commanded position and velocity if this frame shows it missed the last
    /// answer: its late count grew and its commanded position is not the target sent.
    fn missed_answer(&mut self, feedback: Option<&Feedback>, dt: f64) -> Option<(Joints, Joints)> {
        let fb = feedback?;
        let previous_late = std::mem::replace(&mut self.previous_late, fb.late);
        let previous = std::mem::replace(&mut self.previous_commanded, fb.commanded);
        let commanded = fb.commanded?;
        let grew = matches!((previous_late, fb.late), (Some(a), Some(b)) if b > a);
        if !grew || within(&commanded, &self.target, &[FOLLOW_TOLERANCE; AXES]) {
            return None;
        }
        let mut velocity = [0.0; AXES];
        if let Some(p) = previous {
            for i in 0..AXES {
                velocity[i] = (commanded[i] - p[i]) / dt;
            }
        }
        Some((commanded, velocity))
    }

    /// Continues from the robot's commanded motion after a missed answer; returns whether the
    /// stream may be rejoined this cycle (the shaper was tracking).
    fn reanchor(&mut self, commanded: Joints, velocity: Joints) -> bool {
        let moving = match self.mode {
            ShaperMode::Tracking | ShaperMode::Braking => true,
            ShaperMode::Holding | ShaperMode::Stopped => false,
            ShaperMode::Idle | ShaperMode::Yielding => return false,
        };
        self.counters.reanchored += 1;
        self.target = commanded;
        self.velocity = if moving { velocity } else { [0.0; AXES] };
        self.acceleration = [0.0; AXES];
        // What the robot reports is now what was sent: not a sign of not following.
        self.off_target = 0;
        self.mode == ShaperMode::Tracking
    }

    /// Whether `q` is a step the robot can take from the re-anchored target and velocity:
    /// velocity and acceleration within [`REJOIN_MARGIN`] of the limits.
    fn can_rejoin(&self, q: &Joints, dt: f64) -> bool {
        (0..AXES).all(|i| {
            let v = (q[i] - self.target[i]) / dt;
            let a = (v - self.velocity[i]) / dt;
            v.abs() <= REJOIN_MARGIN * self.limits.max_velocity[i]
                && a.abs() <= REJOIN_MARGIN * self.limits.deceleration[i]
        })
    }

    /// Takes in the robot's report: counts frames whose commanded position is off the target
    /// sent last cycle, and returns whether the robot is at rest.
    fn observe_robot(&mut self, feedback: Option<&Feedback>) -> bool {
        let Some(fb) = feedback else {
            return false;
        };
        let at_rest = self
            .previous_actual
            .is_some_and(|p| within(&fb.actual, &p, &[REST_STEP; AXES]));
        self.previous_actual = Some(fb.actual);
        if let Some(commanded) = &fb.commanded {
            if within(commanded, &self.target, &[FOLLOW_TOLERANCE; AXES]) {
                self.off_target = 0;
            } else {
                self.off_target = self.off_target.saturating_add(1);
            }
        }
        at_rest
    }

    /// Without `ASPos`, a robot at rest away from the held target stopped elsewhere (on its
    /// own): after [`SETTLED_FRAMES`] such frames the target moves to it.
    fn rebase(&mut self, feedback: Option<&Feedback>, at_rest: bool) {
        let Some(fb) = feedback.filter(|fb| fb.commanded.is_none()) else {
            return;
        };
        if at_rest && !within(&fb.actual, &self.target, &[REBASE_DISTANCE; AXES]) {
            self.settled += 1;
            if self.settled >= SETTLED_FRAMES {
                self.target = fb.actual;
                self.settled = 0;
            }
        } else {
            self.settled = 0;
        }
    }

    fn follow(&mut self, q: Joints, dt: f64) {
        for (((acceleration, velocity), target), q) in self
            .acceleration
            .iter_mut()
            .zip(&mut self.velocity)
            .zip(&self.target)
            .zip(&q)
        {
            let v = (q - target) / dt;
            *acceleration = (v - *velocity) / dt;
            *velocity = v;
        }
        self.target = q;
        self.mode = ShaperMode::Tracking;
        self.counters.tracking += 1;
    }

    fn start_braking(&mut self, reason: u32, dt: f64) {
        self.mode = ShaperMode::Braking;
        self.brake_reason = reason;
        self.counters.braking += 1;
        self.brake(dt);
    }

    /// Whether `q` is inside the joint limits.
    fn in_range(&self, q: &Joints) -> bool {
        (0..AXES).all(|i| q[i] >= self.limits.lower[i] && q[i] <= self.limits.upper[i])
    }

    /// One step of the ramp, a jerk-limited stop along the path: the axes keep the
    /// proportions of their velocities (the robot stays on the line it was moving along, as
    /// a path-maintaining stop of a robot controller does; axes braked each on its own would
    /// curve away from the planned path, into what it was checked to avoid). On that line the
    /// deceleration moves toward the most every axis allows, `min(deceleration_i / |d_i|)`
    /// for the direction `d` (up to 5 % more where that is needed to stop before a joint
    /// limit), at the jerk every axis allows, and back to zero in time for the speed to reach
    /// zero with it (the last cycle may end a residual acceleration of about `2·jerk·dt`, and a
    /// stream lost while already decelerating hard at low speed ends with a step). The part
    /// of the acceleration across the line ends at once. The target moves by the new
    /// velocity, so the finite differences the robot sees are exactly the ramp; it never
    /// leaves the joint range.
    fn brake(&mut self, dt: f64) {
        let speed = self.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        if speed == 0.0 || !speed.is_finite() {
            self.velocity = [0.0; AXES];
            self.acceleration = [0.0; AXES];
            self.mode = ShaperMode::Stopped;
            return;
        }
        let d = self.velocity.map(|v| v / speed);
        let along: f64 = (0..AXES).map(|i| self.acceleration[i] * d[i]).sum();
        // The line's limits: the tightest axis.
        let (mut configured, mut jerk, mut room) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        for (i, &di) in d.iter().enumerate() {
            let share = di.abs();
            if share < 1e-12 {
                continue;
            }
            configured = configured.min(self.limits.deceleration[i] / share);
            jerk = jerk.min(self.limits.jerk[i] / share);
            let to_limit = if di > 0.0 {
                self.limits.upper[i] - self.target[i]
            } else {
                self.target[i] - self.limits.lower[i]
            };
            room = room.min(to_limit.max(0.0) / share);
        }
        // Harder than configured only as far as needed to stop inside the range, and by at
        // most 5 % (the configured values are meant to be the robot's own limits).
        let needed = speed * speed / (2.0 * room.max(1e-9));
        let deceleration = needed.clamp(configured, 1.05 * configured);
        // The strongest deceleration that can still be released to zero at the jerk limit
        // by the time the speed is zero (a²/2j = speed), and not more than allowed; the
        // acceleration moves toward it at most by the jerk limit per second.
        // The projection of the acceleration on the line can exceed what a single axis
        // allows (it sums every axis' share): the line's own bounds cap it.
        let along = along.clamp(-deceleration, configured);
        let ideal = -(2.0 * jerk * speed).sqrt();
        let wanted = ideal.max(-deceleration);
        let next = wanted.clamp(along - jerk * dt, along + jerk * dt);
        let slower = speed + next * dt;
        let moving = slower > 0.5 * jerk * dt * dt;
        for (i, &di) in d.iter().enumerate() {
            if moving {
                self.velocity[i] = slower * di;
                self.acceleration[i] = next * di;
            } else {
                self.velocity[i] = 0.0;
                self.acceleration[i] = 0.0;
            }
            self.target[i] = (self.target[i] + self.velocity[i] * dt)
                .clamp(self.limits.lower[i], self.limits.upper[i]);
        }
        if !moving {
            self.mode = ShaperMode::Stopped;
        }
    }
}

fn within(q: &Joints, reference: &Joints, bound: &Joints) -> bool {
    (0..AXES).all(|i| (q[i] - reference[i]).abs() <= bound[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> ShaperLimits {
        ShaperLimits {
            cycle: 0.012,
            max_velocity: [2.0; AXES],
            deceleration: [2.0, 2.0, 2.0, 4.0, 4.0, 4.0],
            jerk: [20.0; AXES],
            resume_tolerance: 1e-4,
            lower: [-3.0; AXES],
            upper: [3.0; AXES],
        }
    }

    fn sp(stamp_ns: u64, p0: f64, v0: f64) -> JointSetpoint {
        let mut s = JointSetpoint {
            stamp_ns,
            ..JointSetpoint::default()
        };
        s.position[0] = p0;
        s.velocity[0] = v0;
        s
    }

    #[test]
    fn ring_picks_the_set_point_holding_at_a_time() {
        let mut r = SetpointRing::new();
        assert!(r.position_at(5, u64::MAX, u64::MAX).is_none());
        for k in 0..40u64 {
            r.push(sp(1_000 + k * 12_000_000, k as f64, 0.0));
        }
        assert_eq!(r.len(), RING_LEN);
        // stamps 8..=39 are held; a time between 10 and 11 picks 10
        let t = 1_000 + 10 * 12_000_000 + 5;
        assert_eq!(r.at(t).unwrap().position[0], 10.0);
        // before every held stamp: the oldest
        assert_eq!(r.at(0).unwrap().position[0], 8.0);
        // the same stamp again replaces, an older one restarts the history
        r.push(sp(1_000 + 39 * 12_000_000, 99.0, 0.0));
        assert_eq!((r.len(), r.latest().unwrap().position[0]), (RING_LEN, 99.0));
        r.push(sp(7, 1.0, 0.0));
        assert_eq!(r.len(), 1);
        // Taylor evaluation past the newest stamp
        r.push(sp(1_000_000_000, 0.5, 2.0));
        let p = r
            .position_at(1_006_000_000, 12_000_000, 12_000_000)
            .unwrap();
        assert!((p[0] - 0.512).abs() < 1e-12);
    }

    /// A quintic polynomial and its derivatives at `t` seconds.
    fn quintic(t: f64) -> (f64, f64, f64) {
        let c = [0.3, -1.0, 2.0, 5.0, -40.0, 90.0];
        let p = (0..6).map(|k| c[k] * t.powi(k as i32)).sum();
        let v = (1..6).map(|k| k as f64 * c[k] * t.powi(k as i32 - 1)).sum();
        let a = (2..6)
            .map(|k| (k * (k - 1)) as f64 * c[k] * t.powi(k as i32 - 2))
            .sum();
        (p, v, a)
    }

    #[test]
    fn interpolation_is_exact_for_quintics_and_brackets_only_inside() {
        let mut r = SetpointRing::new();
        let base = 2_000_000_000u64;
        for k in 0..4u64 {
            let t = k as f64 * 0.012;
            let (p, v, a) = quintic(t);
            let mut s = sp(base + k * 12_000_000, p, v);
            s.acceleration[0] = a;
            r.push(s);
        }
        for step in 0..=36u64 {
            let t_ns = base + step * 1_000_000;
            assert!(r.brackets(t_ns) || step == 36);
            let expected = quintic(step as f64 * 1e-3).0;
            let got = r.position_at(t_ns, 12_000_000, 12_000_000).unwrap()[0];
            assert!(
                (got - expected).abs() < 1e-12,
                "t {step} ms: {got} vs {expected}"
            );
        }
        assert!(!r.brackets(base + 40_000_000) && !r.brackets(base - 1));
        // before the oldest: nothing; after the newest: its Taylor extrapolation, not too far
        assert!(r.position_at(base - 5, 12_000_000, 12_000_000).is_none());
        let (p, v, a) = quintic(0.036);
        let dt = 0.004;
        let got = r
            .position_at(base + 40_000_000, 12_000_000, 12_000_000)
            .unwrap()[0];
        assert!((got - (p + v * dt + 0.5 * a * dt * dt)).abs() < 1e-12);
        assert!(
            r.position_at(base + 49_000_000, 12_000_000, 12_000_000)
                .is_none()
        );
        // a gap in the stream is not interpolated across
        let (p, v, a) = quintic(0.5);
        let mut late = sp(base + 500_000_000, p, v);
        late.acceleration[0] = a;
        r.push(late);
        assert!(
            r.position_at(base + 100_000_000, 12_000_000, 12_000_000)
                .is_none()
        );
        assert!(r.position_at(base + 100_000_000, u64::MAX, 0).is_some());
    }

    /// A shaper that tracked a stream starting at rest at 0 with velocity `v` changing by
    /// `a` per second, for `cycles` cycles.
    fn tracking(mut v: Joints, a: Joints, cycles: usize) -> Shaper {
        let mut s = Shaper::new(limits());
        s.begin([0.0; AXES]);
        let mut q = [0.0; AXES];
        s.step(Some(q), 1, None);
        for _ in 0..cycles {
            for i in 0..AXES {
                v[i] += a[i] * 0.012;
                q[i] += v[i] * 0.012;
            }
            s.step(Some(q), 1, None);
        }
        s
    }

    /// Loses the stream and brakes to rest; every cycle of the ramp keeps every axis within
    /// its deceleration. Returns the braking cycles.
    fn brake_to_rest(s: &mut Shaper) -> usize {
        let mut previous_v = *s.velocity();
        s.step(None, 1, None);
        let mut cycles = 1;
        loop {
            let vel = *s.velocity();
            for i in 0..AXES {
                let a = (vel[i] - previous_v[i]) / 0.012;
                assert!(
                    a.abs() <= limits().deceleration[i] + 1e-9,
                    "axis {i}: a {a}"
                );
            }
            previous_v = vel;
            if s.mode() != ShaperMode::Braking {
                break;
            }
            s.step(None, 1, None);
            cycles += 1;
            assert!(cycles < 200);
        }
        assert_eq!(s.mode(), ShaperMode::Stopped);
        cycles
    }

    #[test]
    fn braking_keeps_the_robot_on_the_line_it_was_moving_along() {
        // Three axes at different speeds, on a curve (accelerating across the line) when the
        // stream stops.
        let mut s = tracking(
            [1.2, 0.5, -0.3, 0.0, 0.0, 0.0],
            [0.0, 0.4, 0.0, 0.0, 0.0, 0.0],
            40,
        );
        let at_loss = *s.target();
        let v0 = *s.velocity();
        let speed = v0.iter().map(|x| x * x).sum::<f64>().sqrt();
        let d = v0.map(|x| x / speed);
        let cycles = brake_to_rest(&mut s);
        // Where it stopped lies on the line through the loss along the velocity then.
        let held = *s.target();
        let off: Joints = std::array::from_fn(|i| held[i] - at_loss[i]);
        let along: f64 = (0..AXES).map(|i| off[i] * d[i]).sum();
        let across = (0..AXES)
            .map(|i| (off[i] - along * d[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(along > 0.2, "it braked forwards: {along}");
        assert!(across < 1e-9, "{across} rad off the line");
        // The axis with the least deceleration for its share of the speed sets the time:
        // axis 0 at 1.2 rad/s of 2 rad/s² (its share of the line's limit) takes ≥ 0.6 s.
        assert!(cycles as f64 * 0.012 >= 1.2 / 2.0, "{cycles}");

        // Lost while two axes accelerate at their limit: the acceleration's projection on
        // the line (2.5 rad/s² here) is more than either axis may take; no axis exceeds its
        // limit on the ramp.
        let mut s = tracking(
            [0.15, 0.475, 0.0, 0.0, 0.0, 0.0],
            [2.0, 2.0, 0.0, 0.0, 0.0, 0.0],
            10,
        );
        brake_to_rest(&mut s);
    }

    #[test]
    fn braking_ramp_respects_the_deceleration_and_stops() {
        let mut s = Shaper::new(limits());
        s.begin([0.0; AXES]);
        let mut q = [0.0; AXES];
        s.step(Some(q), 1, None);
        for _ in 0..50 {
            q[0] += 1.5 * 0.012;
            q[3] -= 0.5 * 0.012;
            s.step(Some(q), 1, None);
        }
        assert_eq!(s.counters().tracking, 51);
        let mut previous_v = *s.velocity();
        let mut previous_a = [0.0; AXES];
        let mut cycles = 0;
        s.step(None, 1, None);
        assert_eq!(s.faults(), robot_faults::SETPOINT_TIMEOUT);
        loop {
            // What the robot sees: finite differences of the targets.
            let v = *s.velocity();
            for i in 0..AXES {
                let a = (v[i] - previous_v[i]) / 0.012;
                let jerk = (a - previous_a[i]) / 0.012;
                assert!(
                    a.abs() <= limits().deceleration[i] + 1e-9,
                    "axis {i}: a {a}"
                );
                // The cycle that comes to rest may end a residual acceleration of about
                // 2·jerk·dt at once (see `brake`).
                let allowed = if v[i] == 0.0 { 3.0 } else { 1.0 } * limits().jerk[i];
                assert!(jerk.abs() <= allowed + 1e-6, "axis {i}: jerk {jerk}");
                assert!(v[i] * previous_v[i] >= 0.0, "no reversal");
                previous_a[i] = a;
            }
            previous_v = v;
            if s.mode() != ShaperMode::Braking {
                break;
            }
            s.step(None, 1, None);
            cycles += 1;
            assert!(cycles < 100);
        }
        assert_eq!(s.mode(), ShaperMode::Stopped);
        assert_eq!(s.faults(), 0, "at rest the robot reports no fault");
        assert_eq!(*s.velocity(), [0.0; AXES]);
        // 1.5 rad/s at 2 rad/s² takes 0.75 s, plus 0.1 s to build the deceleration up and
        // release it at 20 rad/s³: ≈ 71 cycles
        assert!((64..=76).contains(&cycles), "{cycles}");
        // 0.9 rad, plus 1.5²/4 rad of constant deceleration, plus ≈ v·d/(2j) for the jerk
        let held = *s.target();
        assert!(
            (held[0] - (0.9 + 1.5 * 1.5 / 4.0 + 1.5 * 2.0 / 40.0)).abs() < 0.03,
            "{held:?}"
        );
        assert_eq!(s.counters().losses, 1);
        // a set-point away from the held position is refused, one at it resumes
        let mut far = held;
        far[0] += 0.01;
        s.step(Some(far), 1, None);
        assert_eq!(s.mode(), ShaperMode::Stopped);
        assert_eq!(s.counters().rejected, 1);
        assert_eq!(s.faults(), robot_faults::DISCONTINUITY);
        s.step(None, 1, None);
        assert_eq!(s.faults(), 0);
        s.step(Some(held), 1, None);
        assert_eq!((s.mode(), s.faults()), (ShaperMode::Tracking, 0));
    }

    #[test]
    fn jumps_and_non_finite_set_points_are_refused() {
        let mut s = Shaper::new(limits());
        s.begin([0.1; AXES]);
        // far from the start position: held
        s.step(Some([0.2; AXES]), 1, None);
        assert_eq!(s.mode(), ShaperMode::Holding);
        assert_eq!(*s.target(), [0.1; AXES]);
        s.step(Some([0.1; AXES]), 1, None);
        assert_eq!(s.mode(), ShaperMode::Tracking);
        // 0.03 rad in one cycle is 2.5 rad/s > 2 rad/s: refused, braking from rest is immediate
        let mut q = [0.1; AXES];
        q[2] += 0.03;
        s.step(Some(q), 1, None);
        assert_eq!(s.mode(), ShaperMode::Stopped);
        assert_eq!(*s.target(), [0.1; AXES]);
        // two frames elapsed allow twice the step
        s.step(Some([0.1; AXES]), 1, None);
        s.step(Some(q), 2, None);
        assert_eq!(s.mode(), ShaperMode::Tracking);
        let mut nan = q;
        nan[4] = f64::NAN;
        s.step(Some(nan), 1, None);
        assert_eq!(
            s.mode(),
            ShaperMode::Braking,
            "NaN counts as a lost set-point"
        );
        assert!(s.target().iter().all(|v| v.is_finite()));
        assert_eq!(s.counters().rejected, 2);
        assert_eq!(s.counters().losses, 1);
    }

    #[test]
    fn a_robot_that_stops_following_is_yielded_to_until_it_settles() {
        let mut s = Shaper::new(limits());
        let start = [0.2; AXES];
        s.begin(start);
        let mut fb = Feedback {
            actual: start,
            commanded: Some(start),
            late: None,
        };
        let mut q = start;
        s.step(Some(q), 1, Some(&fb));
        for _ in 0..20 {
            fb.commanded = Some(*s.target()); // the robot takes what it was sent
            q[0] += 0.012;
            fb.actual[0] = q[0] - 0.01;
            s.step(Some(q), 1, Some(&fb));
        }
        assert_eq!(s.mode(), ShaperMode::Tracking);
        // The robot faults: its commanded position stays, it brakes on its own.
        let frozen = *s.target();
        // (its first report still matches what was sent before the fault)
        for k in 0..=NOT_FOLLOWING_FRAMES {
            fb.commanded = Some(frozen);
            fb.actual[0] += 0.005;
            q[0] += 0.012;
            s.step(Some(q), 1, Some(&fb));
            if k < NOT_FOLLOWING_FRAMES {
                assert_eq!(s.mode(), ShaperMode::Tracking, "frame {k}");
            }
        }
        assert_eq!(s.mode(), ShaperMode::Yielding);
        assert_eq!(s.faults(), robot_faults::NOT_FOLLOWING);
        assert_eq!(
            *s.target(),
            fb.actual,
            "the robot's actual position is sent"
        );
        // At rest and accepting the target again: settled after SETTLED_FRAMES frames.
        for _ in 0..SETTLED_FRAMES {
            fb.commanded = Some(*s.target());
            s.step(None, 1, Some(&fb));
        }
        assert_eq!(s.mode(), ShaperMode::Stopped);
        assert_eq!(s.faults(), 0);
        assert_eq!(*s.target(), fb.actual);
        assert_eq!(s.counters().not_following, 1);
        // A stream restarting at the actual position resumes.
        fb.commanded = Some(*s.target());
        s.step(Some(fb.actual), 1, Some(&fb));
        assert_eq!(s.mode(), ShaperMode::Tracking);
    }

    /// Tracks a 1 rad/s ramp on axis 0 that the robot takes exactly; returns the stream
    /// position and the feedback of the last frame.
    fn tracking_at_speed(s: &mut Shaper) -> (Joints, Feedback) {
        let start = [0.2; AXES];
        s.begin(start);
        let mut fb = Feedback {
            actual: start,
            commanded: Some(start),
            late: Some(0),
        };
        let mut q = start;
        s.step(Some(q), 1, Some(&fb));
        for _ in 0..20 {
            fb.commanded = Some(*s.target());
            q[0] += 0.012;
            s.step(Some(q), 1, Some(&fb));
        }
        fb.commanded = Some(*s.target());
        (q, fb)
    }

    #[test]
    fn after_a_missed_answer_the_next_target_continues_the_robots_own_motion() {
        // The robot missed two answers and extrapolated its last commanded velocity; the
        // stream meanwhile accelerated. Continuing from what the driver sent would jump
        // (the robot would see an acceleration far beyond its limits); the driver continues
        // from the robot's commanded motion: rejoining where the step is feasible, braking
        // otherwise.
        for stream_acceleration in [0.0, 0.3, 40.0] {
            let mut s = Shaper::new(limits());
            let (mut q, mut fb) = tracking_at_speed(&mut s);
            let sent = *s.target();
            let mut commanded = fb.commanded.unwrap();
            let v_robot = 1.0;
            let mut v_stream = 1.0;
            for _ in 0..2 {
                // answers that came late: the driver sent them, the robot did not take them
                v_stream += stream_acceleration * 0.012;
                q[0] += v_stream * 0.012;
                s.step(Some(q), 1, Some(&fb));
                commanded[0] += v_robot * 0.012;
                fb.commanded = Some(commanded);
                fb.late = fb.late.map(|n| n + 1);
            }
            assert_ne!(*s.target(), sent);
            let before = commanded[0];
            v_stream += stream_acceleration * 0.012;
            q[0] += v_stream * 0.012;
            let target = s.step(Some(q), 1, Some(&fb))[0];
            let v = (target - before) / 0.012;
            let a = (v - v_robot) / 0.012;
            let case = format!("stream accelerating at {stream_acceleration} rad/s²");
            assert!(
                a.abs() <= limits().deceleration[0],
                "{case}: {a} rad/s² seen by the robot"
            );
            let c = *s.counters();
            if stream_acceleration == 0.0 {
                // The robot's extrapolation is what was sent: nothing to continue from.
                assert_eq!((c.reanchored, target), (0, q[0]), "{case}");
            } else if stream_acceleration < 10.0 {
                assert!(c.reanchored >= 1, "{case}");
                assert_eq!(s.mode(), ShaperMode::Tracking, "{case}");
                assert_eq!((target, c.rejoined), (q[0], 1), "{case}");
            } else {
                assert!(c.reanchored >= 1, "{case}");
                assert_eq!(s.mode(), ShaperMode::Braking, "{case}");
                assert_eq!(s.faults(), robot_faults::NOT_FOLLOWING, "{case}");
            }
            // The robot follows again: no further re-anchoring, not "not following".
            fb.commanded = Some(*s.target());
            s.step(Some(q), 1, Some(&fb));
            assert_eq!(s.counters().reanchored, c.reanchored, "{case}");
            assert_eq!(s.counters().not_following, 0, "{case}");
        }
    }

    #[test]
    fn stopped_where_the_robot_stopped_on_its_own_is_held() {
        let mut s = Shaper::new(limits());
        let (_, mut fb) = tracking_at_speed(&mut s);
        // The stream ends: the driver brakes to rest, the robot following.
        while s.mode() != ShaperMode::Stopped {
            s.step(None, 1, Some(&fb));
            fb.commanded = Some(*s.target());
        }
        let held = *s.target();
        // The robot stopped elsewhere on its own (it braked after missing answers and now
        // commands where it stands): the driver holds that, not its own old target.
        let mut elsewhere = held;
        elsewhere[0] += 0.05;
        fb.actual = elsewhere;
        fb.commanded = Some(elsewhere);
        assert_eq!(*s.step(None, 1, Some(&fb)), elsewhere);
        assert_eq!(s.mode(), ShaperMode::Stopped);
        assert_eq!(s.counters().not_following, 0);
    }

    #[test]
    fn without_commanded_positions_a_robot_at_rest_elsewhere_is_rebased_to() {
        let mut s = Shaper::new(limits());
        s.begin([0.0; AXES]);
        let fb = Feedback {
            actual: [0.01; AXES],
            commanded: None,
            late: None,
        };
        for _ in 0..SETTLED_FRAMES {
            s.step(None, 1, Some(&fb));
            assert_eq!(*s.target(), [0.0; AXES]);
        }
        s.step(None, 1, Some(&fb));
        assert_eq!(*s.target(), [0.01; AXES]);
        assert_eq!(s.mode(), ShaperMode::Holding);
    }

    #[test]
    fn targets_stay_inside_the_joint_range() {
        let mut l = limits();
        l.upper[0] = 0.5;
        let mut s = Shaper::new(l);
        s.begin([0.0; AXES]);
        let mut q = [0.0; AXES];
        s.step(Some(q), 1, None);
        // 1.8 rad/s toward the limit 0.5 rad: the stream stops at 0.3 rad, where 2 rad/s²
        // would need 0.81 rad to stop — the ramp brakes 5 % harder and the target is held at
        // the limit, never beyond.
        while q[0] < 0.3 {
            q[0] += 1.8 * 0.012;
            s.step(Some(q), 1, None);
        }
        s.step(None, 1, None);
        while s.mode() == ShaperMode::Braking {
            assert!(s.target()[0] <= 0.5);
            s.step(None, 1, None);
        }
        assert!(
            s.target()[0] <= 0.5 && s.target()[0] > 0.45,
            "{:?}",
            s.target()
        );
        // a set-point beyond the range is refused, even at the held position's side
        let mut out = *s.target();
        out[0] = 0.50001;
        s.step(Some(out), 1, None);
        assert_eq!(s.mode(), ShaperMode::Stopped);
        assert_eq!(s.faults(), robot_faults::DISCONTINUITY);
    }
}
