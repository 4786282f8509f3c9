//! # kiste-rsi-driver — KUKA RSI, the external computer's side
//!
//! KUKA's Robot Sensor Interface exchanges one XML datagram pair per interpolation cycle
//! (12 ms, 4 ms in fast mode): the controller sends `<Rob>` with the actual axis positions
//! and an IPOC counter, the external computer must answer `<Sen>` with axis corrections and
//! the same IPOC before the cycle ends. This crate provides
//!
//! * [`RobParser`] / [`SenWriter`]: the driver's zero-allocation codec (a tiny tokenizer,
//!   elements and attributes looked up by name in any order, unknown ones ignored, every
//!   defect a [`ParseError`] — never a panic);
//! * [`RobWriter`] / [`SenParser`]: the controller's side of the same codec, used by the
//!   simulated robot (`kiste-robot-sim`) and by round-trip tests;
//! * [`RsiDriver`]: the socket-free driver state machine (sender check, short first frame,
//!   stale IPOCs, counters, `#ABSOLUTE` corrections relative to the start position);
//! * [`DriverSocket`]: a thin blocking UDP loop with preallocated buffers;
//! * [`component::RsiDriverComponent`]: the `rsi-driver` kiste component that puts all of it
//!   on ports (set-points in, robot state and link counters out).
//!
//! The gripper travels on the controller's digital I/O, as on a real cell: a digital output
//! word in `<Sen>` (`sen.digital_output`, e.g. `<DiO>1</DiO>`) switches the vacuum, a digital
//! input word in `<Rob>` (`rob.digital_input`, e.g. `<DiI>1</DiI>`) reports the vacuum switch,
//! which the driver publishes as `RobotState::vacuum_ok`.
//!
//! Units: radians and metres in the API; degrees and millimetres only on the wire.
//!
//! ```
//! use kiste_rsi_driver::{DriverConfig, RsiDriver, DatagramOutcome, SenParser};
//!
//! let config = DriverConfig::from_ron_str(r#"(robot_address: "192.168.1.2")"#, "doc.ron")?;
//! let mut driver = RsiDriver::new(&config)?;
//! let robot = "192.168.1.2:6008".parse()?;
//! let rob = br#"<Rob Type="KUKA"><AIPos A1="0" A2="-90" A3="90" A4="0" A5="90" A6="0"/>
//!               <Delay D="0"/><IPOC>4208236</IPOC></Rob>"#;
//! let outcome = driver.handle_datagram(robot, rob);
//! assert_eq!(outcome, DatagramOutcome::Frame { ipoc: 4208236, ipoc_jump: false });
//!
//! // Move A1 by 0.01 rad: the next answer carries AK A1 = 0.5730 degrees.
//! let mut target = driver.latest_frame().unwrap().actual;
//! target[0] += 0.01;
//! driver.set_target(&target)?;
//! let reply = driver.compose_reply()?;
//! let sen = SenParser::new(&config.sen).parse(reply)?;
//! assert_eq!(sen.ipoc, 4208236);
//! assert!((sen.correction_deg[0] - 0.5730).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod component;
pub mod config;
pub mod driver;
pub mod error;
pub mod rob;
pub mod sen;
pub mod socket;
pub mod units;
mod write;
mod xml;

pub use config::{
    ConfigError, DigitalInput, DigitalOutput, DriverConfig, RobElements, SenElements,
};
pub use driver::{
    DATAGRAM_CAPACITY, DatagramOutcome, DriverCounters, ReplyError, RsiDriver, TargetError,
};
pub use error::{Element, MalformedCounts, ParseError, ParseErrorKind, WriteError};
pub use rob::{ROB_ROOT, RobFrame, RobParser, RobWriter};
pub use sen::{SEN_ROOT, SenFrame, SenParser, SenWriter};
pub use socket::{DriverSocket, RECEIVE_CAPACITY, Received, SocketCounters};
pub use units::{pose_from_xyzabc, xyzabc_from_pose};
pub use write::DECIMALS;
