//! The controller's side of KUKA RSI as a pure state machine: build `<Rob>` each cycle,
//! judge the answers, count late ones, turn `#ABSOLUTE` corrections into set-points, and
//! stop after `timeout` consecutive late answers. The socket loop is in [`crate::udp`].

use crate::config::RsiControllerConfig;
use crate::robot::{RobotState, SimRobot};
use kiste_rsi_driver::{
    ConfigError, DigitalInput, DigitalOutput, MalformedCounts, ParseError, RobFrame, RobWriter,
    SenFrame, SenParser, WriteError,
};
use std::sync::Arc;

/// Forward kinematics for the `RIst` element: joint positions (radians) to the KUKA
/// Cartesian pose `[x, y, z, a, b, c]` (metres, radians). Any `Fn` works — a plain `fn`, or a
/// closure owning a robot model (use [`kiste_rsi_driver::xyzabc_from_pose`] to adapt an
/// `Isometry3`-returning FK). Set once at configuration; calling it must not allocate.
#[derive(Clone)]
pub struct CartesianFn(Arc<FkFn>);

/// The function type behind [`CartesianFn`].
type FkFn = dyn Fn(&[f64; 6]) -> [f64; 6] + Send + Sync;

impl CartesianFn {
    /// Wraps a forward-kinematics function.
    pub fn new(fk: impl Fn(&[f64; 6]) -> [f64; 6] + Send + Sync + 'static) -> Self {
        Self(Arc::new(fk))
    }

    /// Evaluates it.
    pub fn pose(&self, q: &[f64; 6]) -> [f64; 6] {
        (self.0)(q)
    }
}

impl std::fmt::Debug for CartesianFn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CartesianFn(..)")
    }
}

/// Lifecycle of the RSI link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RsiState {
    /// Not started.
    #[default]
    Idle,
    /// Exchanging datagrams.
    Running,
    /// Ended by a `<Stop>1</Stop>` answer.
    Stopped,
    /// Ended because `timeout` consecutive answers were late.
    TimedOut,
}

/// Counters of the RSI link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RsiCounters {
    /// `<Rob>` datagrams built (cycles).
    pub cycles: u64,
    /// Cycles answered on time with the right IPOC.
    pub answered: u64,
    /// Cycles without a valid answer in time; the value sent as `Delay`.
    pub late: u64,
    /// Longest run of consecutive late cycles.
    pub max_consecutive_late: u32,
    /// Answers carrying an IPOC that was never sent.
    pub wrong_ipoc: u64,
    /// Answers to an earlier cycle (they arrived too late).
    pub stale: u64,
    /// Further answers after the cycle was already answered.
    pub duplicates: u64,
    /// Answers that arrived while no cycle was open.
    pub unexpected: u64,
    /// Answers that did not parse, by kind.
    pub malformed: MalformedCounts,
}

/// What one received answer was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnswerOutcome {
    /// The answer to the open cycle.
    Accepted,
    /// Its IPOC is newer than any sent.
    WrongIpoc {
        /// IPOC in the answer.
        ipoc: u64,
        /// IPOC of the open cycle.
        expected: u64,
    },
    /// It answers an earlier cycle.
    Stale {
        /// IPOC in the answer.
        ipoc: u64,
        /// IPOC of the open cycle.
        expected: u64,
    },
    /// The open cycle was already answered.
    Duplicate,
    /// No cycle is open.
    Unexpected,
    /// It did not parse.
    Malformed(ParseError),
}

/// How a cycle ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CycleOutcome {
    /// Answered on time.
    Answered {
        /// The commanded joint position: start position + correction, radians.
        setpoint: [f64; 6],
        /// The vacuum command from the digital output, if configured and present.
        vacuum: Option<bool>,
        /// The answer asked to stop.
        stop: bool,
    },
    /// No valid answer in time.
    Late {
        /// Consecutive late cycles so far.
        consecutive: u32,
    },
    /// This late cycle reached the timeout: RSI stopped, the robot faults.
    TimedOut,
    /// RSI is not running; nothing was exchanged.
    NotRunning,
}

/// The simulated controller's RSI object.
#[derive(Debug, Clone)]
pub struct RsiController {
    writer: RobWriter,
    /// The vacuum switch's input word in `<Rob>`, if configured.
    digital_input: Option<DigitalInput>,
    parser: SenParser,
    digital_output: Option<DigitalOutput>,
    timeout: u32,
    ipoc_start: u64,
    ipoc_step: u64,
    send_setpoint: bool,
    cartesian: Option<CartesianFn>,
    state: RsiState,
    start: [f64; 6],
    ipoc: Option<u64>,
    open: Option<u64>,
    answer: Option<SenFrame>,
    consecutive_late: u32,
    counters: RsiCounters,
}

impl RsiController {
    /// A controller for `config` (validated here).
    pub fn new(config: &RsiControllerConfig) -> Result<Self, ConfigError> {
        config.validate("rsi config")?;
        Ok(Self {
            writer: RobWriter::new(&config.rob),
            digital_input: config.rob.digital_input.clone(),
            parser: SenParser::new(&config.sen),
            digital_output: config.sen.digital_output.clone(),
            timeout: config.timeout,
            ipoc_start: config.ipoc_start,
            ipoc_step: config.ipoc_step,
            send_setpoint: config.send_setpoint,
            cartesian: None,
            state: RsiState::Idle,
            start: [0.0; 6],
            ipoc: None,
            open: None,
            answer: None,
            consecutive_late: 0,
            counters: RsiCounters::default(),
        })
    }

    /// Plugs in forward kinematics so `<Rob>` carries `RIst`; without it `RIst` is omitted.
    pub fn set_cartesian(&mut self, fk: Option<CartesianFn>) {
        self.cartesian = fk;
    }

    /// Starts RSI (`RSI_ON`): latches the commanded position as the reference of all
    /// corrections.
    pub fn start(&mut self, robot: &RobotState) {
        self.state = RsiState::Running;
        self.start = robot.commanded;
        self.consecutive_late = 0;
        self.open = None;
        self.answer = None;
    }

    /// The link state.
    pub fn state(&self) -> RsiState {
        self.state
    }

    /// The counters.
    pub fn counters(&self) -> &RsiCounters {
        &self.counters
    }

    /// The position corrections are relative to, radians.
    pub fn start_position(&self) -> [f64; 6] {
        self.start
    }

    /// The IPOC of the open cycle, if any.
    pub fn open_ipoc(&self) -> Option<u64> {
        self.open
    }

    /// Opens a cycle: writes this cycle's `<Rob>` from `robot` into `buf` and returns its
    /// length (0 if RSI is not running). A cycle left open is forgotten.
    pub fn begin_cycle(&mut self, robot: &RobotState, buf: &mut [u8]) -> Result<usize, WriteError> {
        if self.state != RsiState::Running {
            return Ok(0);
        }
        let ipoc = match self.ipoc {
            None => self.ipoc_start,
            Some(previous) => previous.wrapping_add(self.ipoc_step),
        };
        let frame = RobFrame {
            ipoc,
            actual: robot.position,
            setpoint: self.send_setpoint.then_some(robot.commanded),
            cartesian: self.cartesian.as_ref().map(|fk| fk.pose(&robot.position)),
            delay: Some(self.counters.late),
            digital_input: self
                .digital_input
                .as_ref()
                .map(|i| i.word(robot.vacuum.vacuum_ok)),
        };
        let n = self.writer.write(&frame, buf)?;
        self.ipoc = Some(ipoc);
        self.open = Some(ipoc);
        self.answer = None;
        self.counters.cycles += 1;
        Ok(n)
    }

    /// Judges one received `<Sen>` datagram against the open cycle.
    pub fn on_datagram(&mut self, datagram: &[u8]) -> AnswerOutcome {
        let sen = match self.parser.parse(datagram) {
            Ok(sen) => sen,
            Err(e) => {
                self.counters.malformed.record(e.kind);
                return AnswerOutcome::Malformed(e);
            }
        };
        let Some(expected) = self.open else {
            self.counters.unexpected += 1;
            return AnswerOutcome::Unexpected;
        };
        if sen.ipoc == expected {
            if self.answer.is_some() {
                self.counters.duplicates += 1;
                return AnswerOutcome::Duplicate;
            }
            self.answer = Some(sen);
            AnswerOutcome::Accepted
        } else if sen.ipoc < expected {
            self.counters.stale += 1;
            AnswerOutcome::Stale {
                ipoc: sen.ipoc,
                expected,
            }
        } else {
            self.counters.wrong_ipoc += 1;
            AnswerOutcome::WrongIpoc {
                ipoc: sen.ipoc,
                expected,
            }
        }
    }

    /// Whether the open cycle has its answer (the loop may stop waiting).
    pub fn answered(&self) -> bool {
        self.answer.is_some()
    }

    /// Closes the open cycle: an answer gives a set-point, no answer counts as late, and
    /// `timeout` consecutive late cycles end RSI.
    pub fn end_cycle(&mut self) -> CycleOutcome {
        if self.state != RsiState::Running || self.open.take().is_none() {
            return CycleOutcome::NotRunning;
        }
        match self.answer.take() {
            Some(sen) => {
                self.consecutive_late = 0;
                self.counters.answered += 1;
                let mut setpoint = self.start;
                for (s, c) in setpoint.iter_mut().zip(sen.correction_deg) {
                    *s += c.to_radians();
                }
                let vacuum = match (&self.digital_output, sen.digital_output) {
                    (Some(out), Some(word)) => Some(out.vacuum_on(word)),
                    _ => None,
                };
                if sen.stop {
                    self.state = RsiState::Stopped;
                }
                CycleOutcome::Answered {
                    setpoint,
                    vacuum,
                    stop: sen.stop,
                }
            }
            None => {
                self.counters.late += 1;
                self.consecutive_late += 1;
                self.counters.max_consecutive_late = self
                    .counters
                    .max_consecutive_late
                    .max(self.consecutive_late);
                if self.consecutive_late >= self.timeout {
                    self.state = RsiState::TimedOut;
                    CycleOutcome::TimedOut
                } else {
                    CycleOutcome::Late {
                        consecutive: self.consecutive_late,
                    }
                }
            }
        }
    }

    /// Feeds a cycle's outcome to the robot and steps it once. A late cycle steps the robot
    /// without a set-point: [`MissingSetpoint::Hold`](crate::MissingSetpoint::Hold) gives
    /// KUKA's HOLDON behaviour (the last correction stays), the default
    /// [`Extrapolate`](crate::MissingSetpoint::Extrapolate) bridges a lost packet smoothly.
    pub fn apply(outcome: &CycleOutcome, robot: &mut SimRobot) {
        match outcome {
            CycleOutcome::Answered {
                setpoint,
                vacuum,
                stop,
            } => {
                if let Some(on) = vacuum {
                    robot.command_vacuum(*on);
                }
                robot.step(Some(setpoint));
                if *stop {
                    robot.halt();
                }
            }
            CycleOutcome::TimedOut => {
                robot.fault_rsi_timeout();
                robot.step(None);
            }
            CycleOutcome::Late { .. } | CycleOutcome::NotRunning => {
                robot.step(None);
            }
        }
    }

    /// [`end_cycle`](Self::end_cycle), then [`apply`](Self::apply).
    pub fn finish_cycle(&mut self, robot: &mut SimRobot) -> CycleOutcome {
        let outcome = self.end_cycle();
        Self::apply(&outcome, robot);
        outcome
    }
}
