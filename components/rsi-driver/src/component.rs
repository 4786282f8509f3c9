//! The `rsi-driver` kiste component: KUKA RSI on kiste ports.
//!
//! | port | direction | payload | |
//! |---|---|---|---|
//! | `setpoint` | input (optional, `Data`) | `kiste::JointSetpoint` | the motion generator's stream |
//! | `vacuum` | input (optional) | `kiste::VacuumCommand` | written to the digital output |
//! | `state` | output | `kiste::RobotState` | one per `<Rob>` frame |
//! | `link` | output | [`RsiLinkStatus`] | driver counters, about every 100 ms |
//! | `malformed` | output | [`RsiIncident`] | one per malformed datagram |
//! | `foreign` | output | [`RsiIncident`] | one per datagram from another host |
//! | `stale` | output | [`RsiIncident`] | one per frame with an old IPOC |
//! | `setpoint_faults` | output | [`RsiIncident`] | one per lost stream, refused set-point, or robot that stopped following |
//!
//! The incident ports make the deployer's report show the counts as those ports' `sent`;
//! `state.sent` is the number of frames answered. The `link` status has everything, malformed
//! datagrams by kind included, and its summary is logged when the component stops.
//!
//! Activity: `FreeRunning` with SCHED_FIFO. `update` blocks in the socket receive for at most
//! the receive timeout (capped at 50 ms so that lifecycle commands are served). For each valid
//! `<Rob>` it
//!
//! 1. places the frame on the robot's schedule ([`timebase::TimeBase`]: IPOC × cycle, not the
//!    jittery arrival time),
//! 2. evaluates the set-point stream at that time plus `lookahead` ([`shaper::SetpointRing`]):
//!    by default two cycles *earlier* (a jitter buffer), where the set-points before and after
//!    are known and are interpolated (quintic Hermite on position, velocity, acceleration);
//!    a positive lookahead extrapolates the newest set-point ahead by its Taylor expansion
//!    instead (see [`RsiComponentConfig::lookahead`] for why that is not the default),
//! 3. shapes it into the target ([`shaper::Shaper`]: a lost stream becomes a braking ramp, a
//!    jump is refused, a robot whose commanded position (`ASPos`) stops matching what it was
//!    sent — it faulted or halted on its side — is sent its actual position until it is at
//!    rest and following again, and reported with the `NOT_FOLLOWING` fault bit),
//! 4. answers `<Sen>` with the correction relative to the start position in degrees and the
//!    echoed IPOC to the datagram's sender,
//! 5. publishes the robot's state (actual axes, IPOC as `cycle`, `Delay` as `late_answers`).
//!
//! Without a `setpoint` connection the driver holds the position RSI started at and only
//! reports the robot's state (a monitoring deployment).
//!
//! Datagrams from other hosts, malformed and stale ones are counted by kind and never
//! answered. Nothing in `update` allocates, logs or touches files (the `state` and `link`
//! writes go through iceoryx2's loan, see `docs/realtime.md`).
//!
//! ```
//! use kiste_realtime::{Component, Ports};
//! use kiste_rsi_driver::component::{RsiComponentConfig, RsiDriverComponent};
//!
//! let config: RsiComponentConfig = ron::from_str(
//!     r#"(rsi: (listen_address: "127.0.0.1", listen_port: 49152, robot_address: "127.0.0.1",
//!               sen: (correction: "AK")), lookahead: 0.006)"#,
//! )?;
//! RsiDriverComponent::check_config(&config)?;
//! let mut ports = Ports::describe();
//! let _driver = RsiDriverComponent::new(&mut ports, config)?;
//! let names: Vec<&str> = ports.declared().iter().map(|p| p.name.as_str()).collect();
//! assert_eq!(
//!     names,
//!     ["setpoint", "vacuum", "state", "link", "malformed", "foreign", "stale", "setpoint_faults"]
//! );
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod follower;
pub mod link_status;
pub mod shaper;
pub mod timebase;

use std::net::UdpSocket;
use std::time::Duration;

use kiste_interfaces::{AXES, JointSetpoint, Joints, RobotState, VacuumCommand};
use kiste_realtime::time::{monotonic_ns, sleep_until_ns};
use kiste_realtime::{
    Activity, Component, ComponentError, ConfigError, Context, Input, Output, Ports, Read,
};
use serde::{Deserialize, Serialize};

use crate::config::{self as driver_config, DriverConfig};
use crate::driver::{DatagramOutcome, RsiDriver};
use crate::rob::RobFrame;
use crate::socket::{DriverSocket, Received};

use follower::SetpointFollower;
pub use link_status::{IncidentKind, RsiIncident, RsiLinkStatus};
use shaper::{Feedback, ShaperLimits};

/// Longest receive timeout the component uses, seconds: `update` must return promptly.
pub const MAX_RECEIVE_TIMEOUT: f64 = 0.05;

/// How often the `link` status is published, nanoseconds.
const LINK_INTERVAL_NS: u64 = 100_000_000;

/// KUKA KR 150 R3100-2 axis velocity limits, rad/s (A1..A6).
const KR150_VELOCITY: Joints = [1.8326, 1.8675, 1.9897, 3.3161, std::f64::consts::PI, 4.5379];

/// Configuration of the `rsi-driver` component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RsiComponentConfig {
    /// The protocol side (the library's [`DriverConfig`]): listen address and port, robot
    /// address, SENTYPE, correction and digital-output element names, receive timeout
    /// (capped at [`MAX_RECEIVE_TIMEOUT`] here).
    pub rsi: DriverConfig,
    /// The robot's interpolation cycle, seconds (0.012 in IPO mode, 0.004 in IPO_FAST).
    #[serde(default = "default_cycle")]
    pub cycle: f64,
    /// Where, relative to the start of the robot's cycle, the set-point stream is evaluated,
    /// seconds, in [−8, 4] cycles.
    ///
    /// Positive values extrapolate the newest set-point ahead (half a cycle would match the
    /// robot applying the correction during its cycle). But the newest set-point is then up to
    /// 1.5 cycles old, and where a time-optimal trajectory switches its jerk at full
    /// acceleration, the extrapolation error alone reaches ≈ 0.4 rad/s² in the robot's finite
    /// differences — more than the 5 % a robot tolerates (seen with +6 ms: the simulated robot
    /// faulted on an acceleration 13 % over its limit in one of three 30 s runs, and the
    /// `rsi_schedule` simulation test fails). The default −0.024 s (two cycles) keeps the two
    /// set-points around the evaluation time in hand, interpolates between them (error a few
    /// µrad) and tolerates a generator up to a cycle late, at the price of 24 ms of delay.
    #[serde(default = "default_lookahead")]
    pub lookahead: f64,
    /// A set-point older than this counts as lost, seconds; the driver then brakes on its own
    /// ramp instead of extrapolating.
    #[serde(default = "default_setpoint_timeout")]
    pub setpoint_timeout: f64,
    /// Without frames for this long the RSI session counts as ended, seconds; the next frame
    /// starts a new one (new start position).
    #[serde(default = "default_session_timeout")]
    pub session_timeout: f64,
    /// Largest velocity one set-point step may imply, rad/s per axis; a larger step is a jump
    /// and is refused. Above the robot's limits (the robot enforces those itself); the default
    /// is 110 % of the KR 150's.
    #[serde(default = "default_max_velocity")]
    pub max_velocity: Joints,
    /// Deceleration of the braking ramp after a lost or refused set-point, rad/s² per axis:
    /// the robot's acceleration limits (default: the KR 150's). A generator that keeps its
    /// paths inside the joint range at these limits can always be stopped inside the range;
    /// the ramp brakes up to 5 % harder where that is needed.
    #[serde(default = "default_brake_deceleration")]
    pub brake_deceleration: Joints,
    /// Jerk of the braking ramp, rad/s³ per axis (default: the KR 150's, 10 × its
    /// acceleration limit, at which the motion generator runs its own stops). The ramp is
    /// jerk-limited: a robot servo given an acceleration step may ring (the simulated KR 150
    /// does, by ±0.7 rad). At half the robot's jerk, a stream lost while the robot
    /// accelerated hard kept accelerating for 0.2 s and braked ~1 rad of A1 from 1.3 rad/s,
    /// and one lost while it decelerated onto a waypoint overshot it by v·D/2J.
    #[serde(default = "default_brake_jerk")]
    pub brake_jerk: Joints,
    /// Largest distance, radians, between the held position and a set-point that resumes
    /// tracking from rest.
    #[serde(default = "default_resume_tolerance")]
    pub resume_tolerance: f64,
    /// Lower joint limits, radians (default: the KR 150 R3100-2's). The driver sends no
    /// target outside the range: such a set-point is refused, and its braking ramp stops
    /// inside it.
    #[serde(default = "default_joint_lower")]
    pub joint_lower: Joints,
    /// Upper joint limits, radians (default: the KR 150 R3100-2's).
    #[serde(default = "default_joint_upper")]
    pub joint_upper: Joints,
}

fn default_cycle() -> f64 {
    0.012
}
fn default_lookahead() -> f64 {
    -0.024
}
fn default_setpoint_timeout() -> f64 {
    0.1
}
fn default_session_timeout() -> f64 {
    1.0
}
fn default_max_velocity() -> Joints {
    KR150_VELOCITY.map(|v| 1.1 * v)
}
fn default_brake_deceleration() -> Joints {
    // The KR 150 R3100-2's acceleration limits: a stream that respects them can always be
    // stopped inside the joint range at this deceleration.
    [3.0, 3.0, 3.5, 6.0, 6.0, 8.0]
}
fn default_brake_jerk() -> Joints {
    default_brake_deceleration().map(|a| 10.0 * a)
}
fn default_resume_tolerance() -> f64 {
    2e-4
}
fn default_joint_lower() -> Joints {
    [-3.2289, -2.4435, -2.0944, -6.1087, -2.1817, -6.1087]
}
fn default_joint_upper() -> Joints {
    [3.2289, -0.0873, 2.9322, 6.1087, 2.1817, 6.1087]
}

impl Default for RsiComponentConfig {
    fn default() -> Self {
        let mut rsi = DriverConfig::new(std::net::Ipv4Addr::LOCALHOST.into());
        rsi.listen_address = std::net::Ipv4Addr::LOCALHOST.into();
        rsi.receive_timeout = 0.02;
        RsiComponentConfig {
            rsi,
            cycle: default_cycle(),
            lookahead: default_lookahead(),
            setpoint_timeout: default_setpoint_timeout(),
            session_timeout: default_session_timeout(),
            max_velocity: default_max_velocity(),
            brake_deceleration: default_brake_deceleration(),
            brake_jerk: default_brake_jerk(),
            resume_tolerance: default_resume_tolerance(),
            joint_lower: default_joint_lower(),
            joint_upper: default_joint_upper(),
        }
    }
}

impl RsiComponentConfig {
    /// Checks every value; errors name the field (`rsi.sen.correction`, `lookahead`, ...).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.rsi.validate("config").map_err(|e| match e {
            driver_config::ConfigError::Invalid { field, message, .. } => {
                ConfigError::new(format!("rsi.{field}"), message)
            }
            other => ConfigError::new("rsi", other.to_string()),
        })?;
        let seconds = |field: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(ConfigError::new(
                    field,
                    format!("{v} s must be in [{lo}, {hi}] s"),
                ))
            }
        };
        seconds("cycle", self.cycle, 0.001, 1.0)?;
        if self.cycle <= 0.0 {
            return Err(ConfigError::new("cycle", "must be positive"));
        }
        seconds(
            "lookahead",
            self.lookahead,
            -8.0 * self.cycle,
            4.0 * self.cycle,
        )?;
        seconds("setpoint_timeout", self.setpoint_timeout, self.cycle, 10.0)?;
        seconds(
            "session_timeout",
            self.session_timeout,
            self.setpoint_timeout,
            60.0,
        )?;
        for (name, values) in [
            ("max_velocity", &self.max_velocity),
            ("brake_deceleration", &self.brake_deceleration),
            ("brake_jerk", &self.brake_jerk),
        ] {
            for (i, v) in values.iter().enumerate() {
                if !(v.is_finite() && *v > 0.0) {
                    return Err(ConfigError::new(
                        format!("{name}[{i}]"),
                        format!("axis A{}: {v} must be positive and finite", i + 1),
                    ));
                }
            }
        }
        for i in 0..AXES {
            let (lo, hi) = (self.joint_lower[i], self.joint_upper[i]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ConfigError::new(
                    format!("joint_lower[{i}]"),
                    format!("axis A{}: need finite joint_lower < joint_upper", i + 1),
                ));
            }
        }
        if !(self.resume_tolerance.is_finite() && self.resume_tolerance >= 0.0) {
            return Err(ConfigError::new(
                "resume_tolerance",
                format!("{} rad must be >= 0", self.resume_tolerance),
            ));
        }
        Ok(())
    }

    /// The receive timeout the component uses: the configured one, at most 50 ms.
    pub fn receive_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.rsi.receive_timeout.min(MAX_RECEIVE_TIMEOUT))
    }

    /// The bounds of the shaper.
    pub fn shaper_limits(&self) -> ShaperLimits {
        ShaperLimits {
            cycle: self.cycle,
            max_velocity: self.max_velocity,
            deceleration: self.brake_deceleration,
            jerk: self.brake_jerk,
            resume_tolerance: self.resume_tolerance,
            lower: self.joint_lower,
            upper: self.joint_upper,
        }
    }
}

/// The socket and protocol state machine, created in `configure`.
struct Link {
    driver: RsiDriver,
    socket: DriverSocket,
}

/// What the component remembers of the previous frame, for velocity estimates.
#[derive(Debug, Clone, Copy)]
struct Previous {
    position: Joints,
    velocity: Joints,
}

/// The incident outputs.
struct Incidents {
    malformed: Output<RsiIncident>,
    foreign: Output<RsiIncident>,
    stale: Output<RsiIncident>,
    setpoint_faults: Output<RsiIncident>,
    setpoint_total: u64,
}

impl Incidents {
    fn update_connections(&self) {
        self.malformed.update_connections();
        self.foreign.update_connections();
        self.stale.update_connections();
        self.setpoint_faults.update_connections();
    }

    /// Writes one incident of `kind`; a failed write is counted by the port.
    fn emit(&mut self, kind: IncidentKind, detail: u32, total: u64, ipoc: u64, stamp_ns: u64) {
        let out = match kind {
            IncidentKind::Malformed => &mut self.malformed,
            IncidentKind::Foreign => &mut self.foreign,
            IncidentKind::Stale => &mut self.stale,
            IncidentKind::SetpointLost
            | IncidentKind::SetpointRefused
            | IncidentKind::NotFollowing => &mut self.setpoint_faults,
        };
        let _ = out.write(RsiIncident {
            stamp_ns,
            kind: kind as u32,
            detail,
            total,
            ipoc,
        });
    }
}

/// The `rsi-driver` component (see the module documentation).
pub struct RsiDriverComponent {
    config: RsiComponentConfig,
    setpoint: Input<JointSetpoint>,
    vacuum: Input<VacuumCommand>,
    state: Output<RobotState>,
    link_out: Output<RsiLinkStatus>,
    incidents: Incidents,
    link: Option<Link>,
    follower: SetpointFollower,
    status: RsiLinkStatus,
    previous: Option<Previous>,
    last_frame_ns: u64,
    last_link_ns: u64,
    vacuum_on: bool,
    /// Targets the wire format could not carry (beyond ±720°), refused by the library.
    wire_rejected: u64,
}

impl RsiDriverComponent {
    /// The counters as last collected (updated with every datagram and timeout).
    pub fn link_status(&self) -> &RsiLinkStatus {
        &self.status
    }

    /// Adds a set-point to the stream as if it had arrived on the `setpoint` port (for
    /// embedding the driver without ports, and for tests). Does not allocate.
    pub fn offer_setpoint(&mut self, setpoint: &JointSetpoint) {
        self.follower.offer(setpoint);
    }

    /// Commands the vacuum as if a `VacuumCommand` had arrived on the `vacuum` port (for
    /// embedding without ports, and for tests); written to the configured digital output.
    pub fn command_vacuum(&mut self, on: bool) {
        self.vacuum_on = on;
    }

    /// The local address the socket is bound to (after `configure`).
    pub fn local_addr(&self) -> Option<std::net::SocketAddr> {
        self.link.as_ref().and_then(|l| l.socket.local_addr().ok())
    }

    fn collect(&mut self) {
        if let Some(link) = &self.link {
            self.status.absorb(
                link.driver.counters(),
                link.socket.counters(),
                self.follower.shaper().counters(),
            );
        }
        let shaper = self.follower.shaper();
        self.status.rejected_setpoints = shaper.counters().rejected + self.wire_rejected;
        self.status.mode = shaper.mode() as u32;
        self.status.session_active = u32::from(self.follower.active());
        self.status.schedule_restarts = self.follower.timebase().reanchors();
    }

    fn publish_link(&mut self, now_ns: u64) {
        self.collect();
        self.status.stamp_ns = now_ns;
        self.last_link_ns = now_ns;
        // A full or missing reader is counted by the port; the loop goes on.
        let _ = self.link_out.write(self.status);
    }

    fn end_session(&mut self) {
        if let Some(link) = &mut self.link {
            link.driver.reset();
        }
        self.follower.end();
        self.previous = None;
    }

    /// Reads the inputs: new set-points into the ring, the vacuum command into the driver.
    fn read_inputs(&mut self) {
        // `Data` connections give the newest sample once, `Buffer` ones every sample in turn.
        while let Read::New(sp) = self.setpoint.read() {
            self.follower.offer(sp);
        }
        if let Read::New(v) = self.vacuum.read() {
            self.vacuum_on = v.on != 0;
        }
    }

    /// Handles one valid frame: target, answer, state. Returns nothing; failures are counted.
    fn on_frame(&mut self, from: std::net::SocketAddr, ipoc: u64, arrival_ns: u64) {
        self.read_inputs();
        let Some(link) = self.link.as_mut() else {
            return;
        };
        let Some(frame) = link.driver.latest_frame().copied() else {
            return;
        };
        if !self.follower.active() {
            self.status.sessions += 1;
            if let Some(start) = link.driver.start_position() {
                self.follower.begin(start);
            }
        }
        let step = link.driver.ipoc_step();
        let before = *self.follower.shaper().counters();
        let feedback = Feedback {
            actual: frame.actual,
            commanded: frame.setpoint,
            late: frame.delay,
        };
        let target = self
            .follower
            .target(ipoc, step, arrival_ns, Some(&feedback));
        let frames = self.follower.frames();
        let after = self.follower.shaper().counters();
        for (kind, moved) in [
            (IncidentKind::SetpointLost, after.losses > before.losses),
            (
                IncidentKind::SetpointRefused,
                after.rejected > before.rejected,
            ),
            (
                IncidentKind::NotFollowing,
                after.not_following > before.not_following,
            ),
        ] {
            if moved {
                self.incidents.setpoint_total += 1;
                let total = self.incidents.setpoint_total;
                self.incidents.emit(kind, 0, total, ipoc, arrival_ns);
            }
        }
        if link.driver.set_target(&target).is_err() {
            // Beyond what the wire can carry: the previous target stays; counted as refused.
            self.wire_rejected += 1;
        }
        link.driver.set_vacuum(self.vacuum_on);
        link.socket.send_reply(&mut link.driver, from);
        let answered_ns = monotonic_ns();
        self.status
            .answer_time
            .record_ns(answered_ns.saturating_sub(arrival_ns));
        self.status.late_answers = frame.delay.unwrap_or(self.status.late_answers);
        self.status.last_ipoc = ipoc;
        self.last_frame_ns = arrival_ns;
        let state = self.robot_state(&frame, &target, frames, arrival_ns);
        let _ = self.state.write(state);
    }

    fn robot_state(
        &mut self,
        frame: &RobFrame,
        target: &Joints,
        frames: u32,
        stamp_ns: u64,
    ) -> RobotState {
        let dt = self.config.cycle * f64::from(frames.max(1));
        let (velocity, acceleration) = match &self.previous {
            Some(p) => {
                let mut v = [0.0; AXES];
                let mut a = [0.0; AXES];
                for i in 0..AXES {
                    v[i] = (frame.actual[i] - p.position[i]) / dt;
                    a[i] = (v[i] - p.velocity[i]) / dt;
                }
                (v, a)
            }
            None => ([0.0; AXES], [0.0; AXES]),
        };
        self.previous = Some(Previous {
            position: frame.actual,
            velocity,
        });
        let shaper = self.follower.shaper();
        let counters = shaper.counters();
        RobotState {
            stamp_ns,
            cycle: frame.ipoc,
            position: frame.actual,
            velocity,
            acceleration,
            commanded: frame.setpoint.unwrap_or(*target),
            faults: shaper.faults(),
            vacuum_on: u32::from(self.vacuum_on),
            vacuum_ok: match (&self.config.rsi.rob.digital_input, frame.digital_input) {
                (Some(input), Some(word)) => u32::from(input.vacuum_ok(word)),
                _ => 0,
            },
            enabled: u32::from(self.follower.active() && shaper.faults() == 0),
            limit_violations: counters.rejected,
            setpoint_timeouts: counters.losses,
            late_answers: frame.delay.unwrap_or(0),
            collisions: 0,
        }
    }
}

impl Component for RsiDriverComponent {
    const TYPE: &'static str = "rsi-driver";
    const SUMMARY: &'static str = "KUKA RSI driver: answers every <Rob> frame with the set-point \
                                   stream's correction and publishes the robot's state";
    type Config = RsiComponentConfig;

    fn default_activity() -> Activity {
        Activity::FreeRunning {
            priority: 0,
            cpu: None,
            lock_memory: false,
        }
    }

    fn check_config(config: &RsiComponentConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn new(ports: &mut Ports, config: RsiComponentConfig) -> Result<Self, ComponentError> {
        let follower = SetpointFollower::new(&config);
        Ok(RsiDriverComponent {
            setpoint: ports.optional_input("setpoint")?,
            vacuum: ports.optional_input("vacuum")?,
            state: ports.output("state")?,
            link_out: ports.output("link")?,
            incidents: Incidents {
                malformed: ports.output("malformed")?,
                foreign: ports.output("foreign")?,
                stale: ports.output("stale")?,
                setpoint_faults: ports.output("setpoint_faults")?,
                setpoint_total: 0,
            },
            config,
            link: None,
            follower,
            status: RsiLinkStatus::default(),
            previous: None,
            last_frame_ns: 0,
            last_link_ns: 0,
            vacuum_on: false,
            wire_rejected: 0,
        })
    }

    fn configure(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        self.config
            .validate()
            .map_err(|e| ComponentError::new(format!("configuration: {e}")))?;
        let driver = RsiDriver::new(&self.config.rsi)
            .map_err(|e| ComponentError::new(format!("configuration: {e}")))?;
        let listen = self.config.rsi.listen();
        let socket = UdpSocket::bind(listen)
            .and_then(|s| DriverSocket::from_socket(s, self.config.receive_timeout()))
            .map_err(|e| ComponentError::new(format!("cannot listen on {listen}: {e}")))?;
        tracing::info!(
            "RSI driver listening on {} for robot {} (SENTYPE {}, correction <{}>)",
            socket.local_addr().map_or(listen, |a| a),
            self.config.rsi.robot_address,
            self.config.rsi.sen.sen_type,
            self.config.rsi.sen.correction
        );
        self.link = Some(Link { driver, socket });
        Ok(())
    }

    fn start(&mut self, cx: &Context) -> Result<(), ComponentError> {
        self.end_session();
        self.follower.clear();
        self.state.update_connections();
        self.link_out.update_connections();
        self.incidents.update_connections();
        self.publish_link(cx.now_ns);
        Ok(())
    }

    fn update(&mut self, _cx: &Context) -> Result<(), ComponentError> {
        let Some(link) = self.link.as_mut() else {
            return Err(ComponentError::fatal("update before configure"));
        };
        let received = link.socket.receive(&mut link.driver);
        let now = monotonic_ns();
        match received {
            Ok(Received::Datagram {
                from,
                outcome: DatagramOutcome::Frame { ipoc, .. },
            }) => self.on_frame(from, ipoc, now),
            // Counted by the driver; also reported on the incident ports.
            Ok(Received::Datagram { from, outcome }) => {
                let c = link.driver.counters();
                let ipoc = self.status.last_ipoc;
                match outcome {
                    DatagramOutcome::Malformed(e) => self.incidents.emit(
                        IncidentKind::Malformed,
                        e.kind.index() as u32,
                        c.malformed.total(),
                        ipoc,
                        now,
                    ),
                    DatagramOutcome::DroppedForeign => self.incidents.emit(
                        IncidentKind::Foreign,
                        u32::from(from.port()),
                        c.dropped_foreign,
                        ipoc,
                        now,
                    ),
                    DatagramOutcome::IgnoredStale { .. } => {
                        self.incidents
                            .emit(IncidentKind::Stale, 0, c.ignored_stale, ipoc, now)
                    }
                    DatagramOutcome::SkippedShortFirst | DatagramOutcome::Frame { .. } => {}
                }
            }
            Ok(Received::Timeout) => {}
            Err(_) => {
                // A socket error is not a reason to stop serving; do not spin on it.
                self.status.receive_errors += 1;
                sleep_until_ns(now + 1_000_000);
            }
        }
        let session_timeout_ns = (self.config.session_timeout * 1e9) as u64;
        if self.follower.active() && now.saturating_sub(self.last_frame_ns) > session_timeout_ns {
            self.end_session();
        }
        if now.saturating_sub(self.last_link_ns) >= LINK_INTERVAL_NS {
            self.publish_link(now);
        } else {
            self.collect();
        }
        Ok(())
    }

    fn stop(&mut self, cx: &Context) {
        self.publish_link(cx.now_ns);
        tracing::info!("RSI link: {}", self.status.summary());
    }

    fn cleanup(&mut self, _cx: &Context) {
        self.link = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid_and_describes() {
        let c = RsiComponentConfig::default();
        c.validate().unwrap();
        assert_eq!(c.receive_timeout(), Duration::from_millis(20));
        let d = kiste_realtime::runner::describe::<RsiDriverComponent>();
        assert_eq!(d.type_name, "rsi-driver");
        assert!(
            d.ports.iter().all(|p| !p.required),
            "every input is optional"
        );
        assert!(matches!(d.default_activity, Activity::FreeRunning { .. }));
        // the default configuration round-trips through RON
        let parsed =
            kiste_realtime::runner::parse_config::<RsiDriverComponent>(&d.default_config).unwrap();
        assert_eq!(parsed, c);
    }

    #[test]
    fn invalid_values_name_their_field() {
        let cases = [
            (
                r#"(rsi: (robot_address: "127.0.0.1", sen: (correction: "A K")))"#,
                "rsi.sen.correction",
            ),
            (
                r#"(rsi: (robot_address: "127.0.0.1"), lookahead: -0.2)"#,
                "lookahead",
            ),
            (
                r#"(rsi: (robot_address: "127.0.0.1"), setpoint_timeout: 0.001)"#,
                "setpoint_timeout",
            ),
            (
                r#"(rsi: (robot_address: "127.0.0.1"), brake_deceleration: (1, 1, 0, 1, 1, 1))"#,
                "brake_deceleration[2]",
            ),
            (
                r#"(rsi: (robot_address: "127.0.0.1"), cycle: 0.0)"#,
                "cycle",
            ),
        ];
        for (text, field) in cases {
            match kiste_realtime::runner::parse_config::<RsiDriverComponent>(text) {
                Err(kiste_realtime::runner::ConfigCheckError::Invalid { field: f, .. }) => {
                    assert_eq!(f, field, "{text}")
                }
                other => panic!("{text}: expected Invalid({field}), got {other:?}"),
            }
        }
        // unknown fields are parse errors with a position
        let e = kiste_realtime::runner::parse_config::<RsiDriverComponent>(
            "(rsi: (robot_address: \"127.0.0.1\"),\n colour: 1)",
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                kiste_realtime::runner::ConfigCheckError::Parse { line: 2, .. }
            ),
            "{e}"
        );
    }

    #[test]
    fn receive_timeout_is_capped() {
        let mut c = RsiComponentConfig::default();
        c.rsi.receive_timeout = 0.1;
        assert_eq!(c.receive_timeout(), Duration::from_millis(50));
    }
}
