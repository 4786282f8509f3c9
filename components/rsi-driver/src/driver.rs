//! The external-computer side of RSI as a pure, socket-free state machine.
//!
//! Per received datagram: validate the sender, skip a short first frame, parse, reject stale
//! IPOCs, update the robot feedback, and compose the `<Sen>` answer from the latest target
//! (radians → degrees, relative to the actual position latched at the first valid frame, as
//! `#ABSOLUTE` corrections require). Nothing here allocates after construction.

use crate::config::{ConfigError, DigitalOutput, DriverConfig};
use crate::error::{MalformedCounts, ParseError, WriteError};
use crate::rob::{RobFrame, RobParser};
use crate::sen::{SenFrame, SenWriter};
use crate::units::MAX_AXIS_DEG;
use std::fmt;
use std::net::{IpAddr, SocketAddr};

/// Capacity of the buffers datagrams are written into; RSI datagrams are a few hundred bytes.
pub const DATAGRAM_CAPACITY: usize = 1024;

/// What became of one received datagram. Every datagram gets exactly one outcome, and each
/// outcome has exactly one counter in [`DriverCounters`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DatagramOutcome {
    /// A valid, new frame; it should be answered.
    Frame {
        /// Its IPOC.
        ipoc: u64,
        /// Whether its IPOC is not the previous one plus the expected step.
        ipoc_jump: bool,
    },
    /// The sender is not the configured robot.
    DroppedForeign,
    /// The first datagram was shorter than the short-frame threshold and was skipped.
    SkippedShortFirst,
    /// A well-formed frame whose IPOC is not newer than the last one (duplicate, reordered or
    /// late); not answered.
    IgnoredStale {
        /// The frame's IPOC.
        ipoc: u64,
        /// The newest IPOC seen before.
        newest: u64,
    },
    /// The datagram could not be parsed.
    Malformed(ParseError),
}

/// Counters of the driver; `datagrams == accounted()` always holds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DriverCounters {
    /// Datagrams handed to [`RsiDriver::receive`].
    pub datagrams: u64,
    /// Valid new frames.
    pub frames: u64,
    /// Datagrams from a sender other than the robot.
    pub dropped_foreign: u64,
    /// Short first frames skipped.
    pub skipped_short_first: u64,
    /// Frames ignored because their IPOC was not newer (late or duplicate).
    pub ignored_stale: u64,
    /// Malformed datagrams by kind.
    pub malformed: MalformedCounts,
    /// Valid frames whose IPOC did not advance by the expected step (a subset of `frames`).
    pub ipoc_jumps: u64,
    /// Answers that could not be composed (a subset of `frames`).
    pub reply_errors: u64,
}

impl DriverCounters {
    /// Sum of the mutually exclusive outcome counters; equals `datagrams`.
    pub fn accounted(&self) -> u64 {
        self.frames
            + self.dropped_foreign
            + self.skipped_short_first
            + self.ignored_stale
            + self.malformed.total()
    }
}

/// A target that cannot be sent to the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetError {
    /// Axis index 0..6 (A1 = 0).
    pub axis: usize,
    /// The offending value, radians.
    pub value: f64,
}

impl fmt::Display for TargetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "target for axis A{} is {} rad: not finite or beyond ±{MAX_AXIS_DEG}°",
            self.axis + 1,
            self.value
        )
    }
}

impl std::error::Error for TargetError {}

/// Why no answer could be composed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplyError {
    /// No valid frame has been received since the last reset.
    NoFrame,
    /// The answer could not be written.
    Write(WriteError),
}

impl fmt::Display for ReplyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoFrame => f.write_str("no RSI frame received yet: nothing to answer"),
            Self::Write(e) => write!(f, "cannot compose the RSI answer: {e}"),
        }
    }
}

impl std::error::Error for ReplyError {}

/// The RSI driver state machine. Build it once from a validated configuration; then call
/// [`receive`](Self::receive) per datagram and [`compose_reply`](Self::compose_reply) (or
/// both at once with [`handle_datagram`](Self::handle_datagram)).
#[derive(Debug, Clone)]
pub struct RsiDriver {
    robot_address: IpAddr,
    robot_port: Option<u16>,
    parser: RobParser,
    writer: SenWriter,
    digital_output: Option<DigitalOutput>,
    short_frame_threshold: usize,
    configured_ipoc_step: Option<u64>,
    seen_robot: bool,
    latest: Option<RobFrame>,
    start_deg: Option<[f64; 6]>,
    ipoc_step: Option<u64>,
    target: Option<[f64; 6]>,
    vacuum: bool,
    stop: bool,
    counters: DriverCounters,
    reply: [u8; DATAGRAM_CAPACITY],
    reply_len: usize,
}

impl RsiDriver {
    /// A driver for `config` (validated here).
    pub fn new(config: &DriverConfig) -> Result<Self, ConfigError> {
        config.validate("driver config")?;
        Ok(Self {
            robot_address: config.robot_address,
            robot_port: config.robot_port,
            parser: RobParser::new(&config.rob),
            writer: SenWriter::new(&config.sen),
            digital_output: config.sen.digital_output.clone(),
            short_frame_threshold: config.short_frame_threshold,
            configured_ipoc_step: config.ipoc_step,
            seen_robot: false,
            latest: None,
            start_deg: None,
            ipoc_step: config.ipoc_step,
            target: None,
            vacuum: false,
            stop: false,
            counters: DriverCounters::default(),
            reply: [0; DATAGRAM_CAPACITY],
            reply_len: 0,
        })
    }

    /// Forgets the session (start position, IPOC history, target, stop request) but keeps
    /// the counters: call it when RSI is restarted on the controller.
    pub fn reset(&mut self) {
        self.seen_robot = false;
        self.latest = None;
        self.start_deg = None;
        self.ipoc_step = self.configured_ipoc_step;
        self.target = None;
        self.stop = false;
        self.reply_len = 0;
    }

    /// Whether `from` is the configured robot.
    pub fn is_robot(&self, from: SocketAddr) -> bool {
        from.ip() == self.robot_address && self.robot_port.is_none_or(|p| p == from.port())
    }

    /// Classifies and absorbs one datagram from `from`; see [`DatagramOutcome`].
    pub fn receive(&mut self, from: SocketAddr, datagram: &[u8]) -> DatagramOutcome {
        self.counters.datagrams += 1;
        self.reply_len = 0;
        if !self.is_robot(from) {
            self.counters.dropped_foreign += 1;
            return DatagramOutcome::DroppedForeign;
        }
        let first = !self.seen_robot;
        self.seen_robot = true;
        if first && datagram.len() < self.short_frame_threshold {
            self.counters.skipped_short_first += 1;
            return DatagramOutcome::SkippedShortFirst;
        }
        let frame = match self.parser.parse(datagram) {
            Ok(frame) => frame,
            Err(e) => {
                self.counters.malformed.record(e.kind);
                return DatagramOutcome::Malformed(e);
            }
        };
        let mut ipoc_jump = false;
        if let Some(previous) = &self.latest {
            if frame.ipoc <= previous.ipoc {
                self.counters.ignored_stale += 1;
                return DatagramOutcome::IgnoredStale {
                    ipoc: frame.ipoc,
                    newest: previous.ipoc,
                };
            }
            let step = frame.ipoc - previous.ipoc;
            match self.ipoc_step {
                Some(expected) => ipoc_jump = step != expected,
                None => self.ipoc_step = Some(step),
            }
        }
        if self.start_deg.is_none() {
            self.start_deg = Some(frame.actual.map(f64::to_degrees));
        }
        if ipoc_jump {
            self.counters.ipoc_jumps += 1;
        }
        self.counters.frames += 1;
        self.latest = Some(frame);
        DatagramOutcome::Frame {
            ipoc: frame.ipoc,
            ipoc_jump,
        }
    }

    /// Writes the answer to the latest valid frame from the current target, vacuum and stop
    /// request, and returns it.
    pub fn compose_reply(&mut self) -> Result<&[u8], ReplyError> {
        self.reply_len = 0;
        let (Some(frame), Some(start)) = (&self.latest, &self.start_deg) else {
            return Err(ReplyError::NoFrame);
        };
        let mut correction_deg = [0.0; 6];
        if let Some(target) = &self.target {
            for i in 0..6 {
                correction_deg[i] = target[i].to_degrees() - start[i];
            }
        }
        let sen = SenFrame {
            ipoc: frame.ipoc,
            correction_deg,
            digital_output: self.digital_output.as_ref().map(|o| o.word(self.vacuum)),
            stop: self.stop,
        };
        match self.writer.write(&sen, &mut self.reply) {
            Ok(n) => {
                self.reply_len = n;
                Ok(&self.reply[..n])
            }
            Err(e) => {
                self.counters.reply_errors += 1;
                Err(ReplyError::Write(e))
            }
        }
    }

    /// [`receive`](Self::receive), then [`compose_reply`](Self::compose_reply) for a valid
    /// frame; the answer is then available from [`reply`](Self::reply).
    pub fn handle_datagram(&mut self, from: SocketAddr, datagram: &[u8]) -> DatagramOutcome {
        let outcome = self.receive(from, datagram);
        if matches!(outcome, DatagramOutcome::Frame { .. }) {
            // A failure is counted in `reply_errors` and leaves `reply()` empty.
            let _ = self.compose_reply();
        }
        outcome
    }

    /// The answer composed for the latest frame, if any (cleared by the next datagram).
    pub fn reply(&self) -> Option<&[u8]> {
        (self.reply_len > 0).then(|| &self.reply[..self.reply_len])
    }

    /// Sets the absolute joint target, radians, sent from the next answer on.
    pub fn set_target(&mut self, target: &[f64; 6]) -> Result<(), TargetError> {
        for (axis, &value) in target.iter().enumerate() {
            if !value.is_finite() || value.to_degrees().abs() > MAX_AXIS_DEG {
                return Err(TargetError { axis, value });
            }
        }
        self.target = Some(*target);
        Ok(())
    }

    /// Drops the target: answers then carry zero corrections (hold the start position).
    pub fn clear_target(&mut self) {
        self.target = None;
    }

    /// The current target, radians.
    pub fn target(&self) -> Option<&[f64; 6]> {
        self.target.as_ref()
    }

    /// Commands the vacuum (written to the configured digital output, if any).
    pub fn set_vacuum(&mut self, on: bool) {
        self.vacuum = on;
    }

    /// Requests `<Stop>1</Stop>` in the answers (ends the RSI motion on the controller).
    pub fn set_stop(&mut self, stop: bool) {
        self.stop = stop;
    }

    /// The latest valid frame: actual/commanded axes in radians, Cartesian pose, Delay, IPOC.
    pub fn latest_frame(&self) -> Option<&RobFrame> {
        self.latest.as_ref()
    }

    /// The actual axis position latched at the first valid frame, radians; corrections are
    /// relative to it.
    pub fn start_position(&self) -> Option<[f64; 6]> {
        self.start_deg.map(|d| d.map(f64::to_radians))
    }

    /// The IPOC increment per frame, configured or learned.
    pub fn ipoc_step(&self) -> Option<u64> {
        self.ipoc_step
    }

    /// The counters.
    pub fn counters(&self) -> &DriverCounters {
        &self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SenElements;
    use crate::error::ParseErrorKind;
    use crate::rob::RobWriter;
    use crate::sen::SenParser;

    fn robot() -> SocketAddr {
        "10.0.0.2:6008".parse().unwrap()
    }

    fn driver() -> RsiDriver {
        RsiDriver::new(&DriverConfig::new(robot().ip())).unwrap()
    }

    fn rob(ipoc: u64, actual: [f64; 6]) -> Vec<u8> {
        let mut buf = [0u8; DATAGRAM_CAPACITY];
        let frame = RobFrame {
            ipoc,
            actual,
            setpoint: Some(actual),
            cartesian: None,
            delay: Some(0),
            digital_input: None,
        };
        let n = RobWriter::new(&Default::default())
            .write(&frame, &mut buf)
            .unwrap();
        buf[..n].to_vec()
    }

    #[test]
    fn answers_with_corrections_relative_to_the_start() {
        let mut d = driver();
        let start = [0.1, -1.5, 1.4, 0.0, 1.2, 0.3];
        let out = d.handle_datagram(robot(), &rob(100, start));
        assert_eq!(
            out,
            DatagramOutcome::Frame {
                ipoc: 100,
                ipoc_jump: false
            }
        );
        let sen = SenParser::new(&SenElements::default())
            .parse(d.reply().unwrap())
            .unwrap();
        assert_eq!((sen.ipoc, sen.correction_deg), (100, [0.0; 6]));

        let mut target = start;
        target[0] += 0.01;
        target[5] -= 0.02;
        d.set_target(&target).unwrap();
        d.handle_datagram(robot(), &rob(112, start));
        let sen = SenParser::new(&SenElements::default())
            .parse(d.reply().unwrap())
            .unwrap();
        assert_eq!(sen.ipoc, 112);
        assert!((sen.correction_deg[0] - 0.01f64.to_degrees()).abs() < 1e-4);
        assert!((sen.correction_deg[5] + 0.02f64.to_degrees()).abs() < 1e-4);
        assert_eq!(d.ipoc_step(), Some(12));
    }

    #[test]
    fn stale_and_jumping_ipocs() {
        let mut d = driver();
        for ipoc in [10, 22, 34] {
            assert!(matches!(
                d.receive(robot(), &rob(ipoc, [0.0; 6])),
                DatagramOutcome::Frame {
                    ipoc_jump: false,
                    ..
                }
            ));
        }
        assert_eq!(
            d.receive(robot(), &rob(34, [0.0; 6])),
            DatagramOutcome::IgnoredStale {
                ipoc: 34,
                newest: 34
            }
        );
        assert_eq!(
            d.receive(robot(), &rob(70, [0.0; 6])),
            DatagramOutcome::Frame {
                ipoc: 70,
                ipoc_jump: true
            }
        );
        let c = d.counters();
        assert_eq!(
            (c.frames, c.ignored_stale, c.ipoc_jumps, c.datagrams),
            (4, 1, 1, 5)
        );
        assert_eq!(c.accounted(), c.datagrams);
    }

    #[test]
    fn foreign_senders_and_ports() {
        let mut config = DriverConfig::new(robot().ip());
        config.robot_port = Some(6008);
        let mut d = RsiDriver::new(&config).unwrap();
        let datagram = rob(1, [0.0; 6]);
        assert_eq!(
            d.receive("10.0.0.3:6008".parse().unwrap(), &datagram),
            DatagramOutcome::DroppedForeign
        );
        assert_eq!(
            d.receive("10.0.0.2:6009".parse().unwrap(), &datagram),
            DatagramOutcome::DroppedForeign
        );
        assert!(matches!(
            d.receive(robot(), &datagram),
            DatagramOutcome::Frame { .. }
        ));
        assert_eq!(d.counters().dropped_foreign, 2);
    }

    #[test]
    fn short_first_frame_is_skipped_once() {
        let mut d = driver();
        let short = b"<Rob><IPOC>1</IPOC></Rob>";
        assert_eq!(
            d.receive(robot(), short),
            DatagramOutcome::SkippedShortFirst
        );
        assert!(matches!(
            d.receive(robot(), short),
            DatagramOutcome::Malformed(ParseError {
                kind: ParseErrorKind::MissingElement,
                ..
            })
        ));
        assert!(matches!(
            d.receive(robot(), &rob(2, [0.0; 6])),
            DatagramOutcome::Frame { .. }
        ));
        let c = d.counters();
        assert_eq!(
            (c.skipped_short_first, c.malformed.total(), c.frames),
            (1, 1, 1)
        );
    }

    #[test]
    fn targets_are_validated_and_vacuum_and_stop_are_written() {
        let mut config = DriverConfig::new(robot().ip());
        config.sen.digital_output = Some(DigitalOutput {
            element: "DiO".into(),
            vacuum_bit: 2,
        });
        let mut d = RsiDriver::new(&config).unwrap();
        assert_eq!(d.compose_reply(), Err(ReplyError::NoFrame));
        let e = d
            .set_target(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
            .unwrap_err();
        assert!(e.axis == 1 && e.value.is_nan(), "{e}");
        assert!(d.set_target(&[0.0, 0.0, 100.0, 0.0, 0.0, 0.0]).is_err());
        d.set_vacuum(true);
        d.set_stop(true);
        d.handle_datagram(robot(), &rob(5, [0.0; 6]));
        let text = core::str::from_utf8(d.reply().unwrap()).unwrap();
        assert!(
            text.contains("<DiO>4</DiO>") && text.contains("<Stop>1</Stop>"),
            "{text}"
        );
        d.reset();
        assert_eq!(d.compose_reply(), Err(ReplyError::NoFrame));
        assert!(d.reply().is_none());
    }
}
