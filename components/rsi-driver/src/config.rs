//! Driver configuration (serde + RON) and its validation.
//!
//! Every name that appears in a datagram is configurable because the robot controller's RSI
//! configuration decides it (SEND/RECEIVE sections): `AK` vs `AKorr`, `DiO` vs `Digout`, ...

use serde::{Deserialize, Serialize};
use std::fmt;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};

/// Names of the elements read from (driver side) or written into (robot side) a `<Rob>`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobElements {
    /// Actual axis positions, attributes A1..A6 in degrees (`AIPos`).
    pub actual_axis: String,
    /// Commanded axis positions, attributes A1..A6 in degrees (`ASPos`); optional in frames.
    pub setpoint_axis: String,
    /// Actual Cartesian pose, attributes X Y Z (mm) A B C (degrees) (`RIst`); optional.
    pub cartesian: String,
    /// Late-answer counter, attribute `D` (`Delay`); optional.
    pub delay: String,
    /// Interpolation-cycle counter as text content (`IPOC`); required.
    pub ipoc: String,
    /// Digital input word carrying the vacuum switch (vacuum-ok); `None`: not sent, and the
    /// driver reports `vacuum_ok = 0`.
    pub digital_input: Option<DigitalInput>,
}

impl Default for RobElements {
    fn default() -> Self {
        Self {
            actual_axis: "AIPos".into(),
            setpoint_axis: "ASPos".into(),
            cartesian: "RIst".into(),
            delay: "Delay".into(),
            ipoc: "IPOC".into(),
            digital_input: None,
        }
    }
}

/// A digital input word carried in `<Rob>` (the controller's inputs, e.g. `DiI`), and which
/// bit of it is the vacuum switch: on a real cell the gripper's vacuum sensor is wired to a
/// controller input, and RSI's SEND section forwards it.
///
/// ```
/// use kiste_rsi_driver::config::DigitalInput;
/// let input = DigitalInput { element: "DiI".into(), vacuum_ok_bit: 2 };
/// assert_eq!(input.word(true), 4);
/// assert!(input.vacuum_ok(5) && !input.vacuum_ok(3));
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DigitalInput {
    /// Element name, e.g. `DiI`; its text content is the input word in decimal.
    pub element: String,
    /// Bit of the word that is set while the vacuum has built up (0..=63).
    #[serde(default)]
    pub vacuum_ok_bit: u8,
}

impl DigitalInput {
    /// The input word for a vacuum switch state.
    pub fn word(&self, vacuum_ok: bool) -> u64 {
        if vacuum_ok {
            1u64 << self.vacuum_ok_bit
        } else {
            0
        }
    }

    /// Whether `word` reports the vacuum built up.
    pub fn vacuum_ok(&self, word: u64) -> bool {
        word & (1u64 << self.vacuum_ok_bit) != 0
    }
}

/// A digital output word carried in `<Sen>`, and which bit of it drives the vacuum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DigitalOutput {
    /// Element name, e.g. `DiO`; its text content is the output word in decimal.
    pub element: String,
    /// Bit of the word that switches the vacuum (0..=63).
    #[serde(default)]
    pub vacuum_bit: u8,
}

impl DigitalOutput {
    /// The output word for a vacuum command.
    pub fn word(&self, vacuum_on: bool) -> u64 {
        if vacuum_on {
            1u64 << self.vacuum_bit
        } else {
            0
        }
    }

    /// Whether `word` commands the vacuum on.
    pub fn vacuum_on(&self, word: u64) -> bool {
        word & (1u64 << self.vacuum_bit) != 0
    }
}

/// Names used in `<Sen>`: root `Type`, the correction element and the digital output.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SenElements {
    /// Must equal the controller's SENTYPE (`ImFree`).
    pub sen_type: String,
    /// Axis-correction element from the controller's RECEIVE section (`AK`, `AKorr`, ...).
    pub correction: String,
    /// Digital output element for the vacuum; `None` writes no digital output.
    pub digital_output: Option<DigitalOutput>,
}

impl Default for SenElements {
    fn default() -> Self {
        Self {
            sen_type: "ImFree".into(),
            correction: "AK".into(),
            digital_output: None,
        }
    }
}

/// Configuration of the external-computer side of RSI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverConfig {
    /// Local address to listen on.
    #[serde(default = "default_listen_address")]
    pub listen_address: IpAddr,
    /// Local UDP port (the controller's configured destination port; 0 = ephemeral).
    #[serde(default = "default_listen_port")]
    pub listen_port: u16,
    /// The robot controller's address; datagrams from any other host are dropped and counted.
    pub robot_address: IpAddr,
    /// The controller's source port, if fixed; `None` accepts any port of `robot_address`
    /// (KUKA controllers use an ephemeral source port).
    #[serde(default)]
    pub robot_port: Option<u16>,
    /// Names written into `<Sen>`.
    #[serde(default)]
    pub sen: SenElements,
    /// Names read from `<Rob>`.
    #[serde(default)]
    pub rob: RobElements,
    /// The very first datagram is skipped if shorter than this many bytes (RSI 2.3 and older
    /// send a short first frame).
    #[serde(default = "default_short_frame_threshold")]
    pub short_frame_threshold: usize,
    /// Blocking receive timeout of the socket loop, seconds.
    #[serde(default = "default_receive_timeout")]
    pub receive_timeout: f64,
    /// Expected IPOC increment per frame; `None` learns it from the first two frames.
    #[serde(default)]
    pub ipoc_step: Option<u64>,
}

fn default_listen_address() -> IpAddr {
    IpAddr::V4(Ipv4Addr::UNSPECIFIED)
}
fn default_listen_port() -> u16 {
    59152
}
fn default_short_frame_threshold() -> usize {
    100
}
fn default_receive_timeout() -> f64 {
    0.1
}

impl DriverConfig {
    /// A configuration with every default, for a robot at `robot_address`.
    pub fn new(robot_address: IpAddr) -> Self {
        Self {
            listen_address: default_listen_address(),
            listen_port: default_listen_port(),
            robot_address,
            robot_port: None,
            sen: SenElements::default(),
            rob: RobElements::default(),
            short_frame_threshold: default_short_frame_threshold(),
            receive_timeout: default_receive_timeout(),
            ipoc_step: None,
        }
    }

    /// The socket address to bind.
    pub fn listen(&self) -> SocketAddr {
        SocketAddr::new(self.listen_address, self.listen_port)
    }

    /// Parses and validates a RON text; `origin` (a file name) appears in errors.
    pub fn from_ron_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: Self = parse_ron(text, origin)?;
        config.validate(origin)?;
        Ok(config)
    }

    /// Reads, parses and validates a RON file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = read_file(path)?;
        Self::from_ron_str(&text, &path.display().to_string())
    }

    /// Checks values serde cannot: names are XML names, timeouts are positive, ...
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        self.sen.validate(origin, "sen")?;
        self.rob.validate(origin, "rob")?;
        check_seconds(origin, "receive_timeout", self.receive_timeout)?;
        if self.ipoc_step == Some(0) {
            return Err(ConfigError::invalid(
                origin,
                "ipoc_step",
                "must be at least 1",
            ));
        }
        if self.short_frame_threshold > 65_535 {
            return Err(ConfigError::invalid(
                origin,
                "short_frame_threshold",
                "must not exceed the largest UDP datagram (65535 bytes)",
            ));
        }
        Ok(())
    }
}

impl RobElements {
    /// Checks that every name is a valid, distinct XML name; `prefix` names the section.
    pub fn validate(&self, origin: &str, prefix: &str) -> Result<(), ConfigError> {
        let fields = [
            ("actual_axis", &self.actual_axis),
            ("setpoint_axis", &self.setpoint_axis),
            ("cartesian", &self.cartesian),
            ("delay", &self.delay),
            ("ipoc", &self.ipoc),
        ];
        for (i, (field, name)) in fields.iter().enumerate() {
            check_name(origin, prefix, field, name)?;
            if fields[..i].iter().any(|(_, other)| other == name) {
                return Err(ConfigError::invalid(
                    origin,
                    &format!("{prefix}.{field}"),
                    &format!("element name {name:?} is used twice"),
                ));
            }
        }
        if let Some(input) = &self.digital_input {
            check_name(origin, prefix, "digital_input.element", &input.element)?;
            if fields.iter().any(|(_, other)| **other == input.element) {
                return Err(ConfigError::invalid(
                    origin,
                    &format!("{prefix}.digital_input.element"),
                    &format!("element name {:?} is used twice", input.element),
                ));
            }
            if input.vacuum_ok_bit > 63 {
                return Err(ConfigError::invalid(
                    origin,
                    &format!("{prefix}.digital_input.vacuum_ok_bit"),
                    "must be in 0..=63",
                ));
            }
        }
        Ok(())
    }
}

impl SenElements {
    /// Checks that the names are valid, distinct XML names and the bit index fits.
    pub fn validate(&self, origin: &str, prefix: &str) -> Result<(), ConfigError> {
        check_name(origin, prefix, "sen_type", &self.sen_type)?;
        check_name(origin, prefix, "correction", &self.correction)?;
        if let Some(out) = &self.digital_output {
            check_name(origin, prefix, "digital_output.element", &out.element)?;
            if out.element == self.correction || out.element == "IPOC" || out.element == "Stop" {
                return Err(ConfigError::invalid(
                    origin,
                    &format!("{prefix}.digital_output.element"),
                    "must differ from the correction, IPOC and Stop elements",
                ));
            }
            if out.vacuum_bit > 63 {
                return Err(ConfigError::invalid(
                    origin,
                    &format!("{prefix}.digital_output.vacuum_bit"),
                    "must be in 0..=63",
                ));
            }
        }
        if self.correction == "IPOC" || self.correction == "Stop" {
            return Err(ConfigError::invalid(
                origin,
                &format!("{prefix}.correction"),
                "must differ from IPOC and Stop",
            ));
        }
        Ok(())
    }
}

/// Whether `name` is an XML name as the tokenizer accepts it (ASCII subset).
pub fn is_xml_name(name: &str) -> bool {
    let mut bytes = name.bytes();
    matches!(bytes.next(), Some(b) if b.is_ascii_alphabetic() || b == b'_')
        && bytes.all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

fn check_name(origin: &str, prefix: &str, field: &str, name: &str) -> Result<(), ConfigError> {
    if is_xml_name(name) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            origin,
            &format!("{prefix}.{field}"),
            &format!("{name:?} is not an XML element name (letters, digits, _ - .)"),
        ))
    }
}

/// Checks a duration in seconds: finite, positive, at most an hour.
pub fn check_seconds(origin: &str, field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 && value <= 3600.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            origin,
            field,
            &format!("{value} s must be positive and at most 3600 s"),
        ))
    }
}

/// Parses RON into `T`, turning errors into a [`ConfigError`] with line and column.
pub fn parse_ron<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    ron::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })
}

/// Reads a config file to a string.
pub fn read_file(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A configuration that could not be read, parsed or validated.
#[derive(Debug)]
pub enum ConfigError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The text is not valid RON for this configuration (unknown field, wrong type, ...).
    Parse {
        /// File name or other origin of the text.
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the RON parser reported.
        message: String,
    },
    /// A field has a value the component cannot use.
    Invalid {
        /// File name or other origin of the text.
        origin: String,
        /// Dotted field path, e.g. `sen.correction`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

impl ConfigError {
    /// An [`Invalid`](Self::Invalid) error.
    pub fn invalid(origin: &str, field: &str, message: &str) -> Self {
        Self::Invalid {
            origin: origin.to_string(),
            field: field.to_string(),
            message: message.to_string(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: cannot read: {source}", path.display()),
            Self::Parse {
                origin,
                line,
                column,
                message,
            } => write!(f, "{origin}:{line}:{column}: {message}"),
            Self::Invalid {
                origin,
                field,
                message,
            } => write!(f, "{origin}: field `{field}`: {message}"),
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_config_gets_defaults() {
        let c = DriverConfig::from_ron_str("(robot_address: \"192.168.1.2\")", "t.ron").unwrap();
        assert_eq!(c.listen(), "0.0.0.0:59152".parse().unwrap());
        assert_eq!(c.sen.sen_type, "ImFree");
        assert_eq!(c.sen.correction, "AK");
        assert_eq!(c.rob.actual_axis, "AIPos");
        assert_eq!(c.short_frame_threshold, 100);
        assert_eq!(c, DriverConfig::new("192.168.1.2".parse().unwrap()));
    }

    #[test]
    fn full_config_parses() {
        let text = r#"(
            listen_address: "127.0.0.1",
            listen_port: 49152,
            robot_address: "10.0.0.2",
            robot_port: Some(6008),
            sen: (sen_type: "ImFree", correction: "AKorr",
                  digital_output: Some((element: "DiO", vacuum_bit: 3))),
            rob: (actual_axis: "AIPos", setpoint_axis: "ASPos", cartesian: "RIst",
                  delay: "Delay", ipoc: "IPOC"),
            short_frame_threshold: 90,
            receive_timeout: 0.05,
            ipoc_step: Some(12),
        )"#;
        let c = DriverConfig::from_ron_str(text, "t.ron").unwrap();
        assert_eq!(c.sen.correction, "AKorr");
        let out = c.sen.digital_output.as_ref().unwrap();
        assert_eq!(out.word(true), 8);
        assert!(out.vacuum_on(9) && !out.vacuum_on(7));
        assert_eq!(c.robot_port, Some(6008));
    }

    #[test]
    fn unknown_field_reports_line() {
        let err = DriverConfig::from_ron_str(
            "(\n robot_address: \"1.2.3.4\",\n colour: 3,\n)",
            "cell.ron",
        )
        .unwrap_err();
        let ConfigError::Parse { line, origin, .. } = &err else {
            panic!("expected a parse error, got {err}");
        };
        assert_eq!((*line, origin.as_str()), (3, "cell.ron"));
        assert!(err.to_string().contains("colour"), "{err}");
    }

    #[test]
    fn invalid_values_name_the_field() {
        let cases = [
            (
                "(robot_address: \"1.2.3.4\", sen: (correction: \"A K\"))",
                "sen.correction",
            ),
            (
                "(robot_address: \"1.2.3.4\", rob: (ipoc: \"AIPos\"))",
                "rob.ipoc",
            ),
            (
                "(robot_address: \"1.2.3.4\", receive_timeout: 0.0)",
                "receive_timeout",
            ),
            (
                "(robot_address: \"1.2.3.4\", ipoc_step: Some(0))",
                "ipoc_step",
            ),
            (
                "(robot_address: \"1.2.3.4\", sen: (digital_output: Some((element: \"DiO\", vacuum_bit: 64))))",
                "sen.digital_output.vacuum_bit",
            ),
        ];
        for (text, field) in cases {
            match DriverConfig::from_ron_str(text, "t.ron") {
                Err(ConfigError::Invalid { field: f, .. }) => assert_eq!(f, field, "{text}"),
                other => panic!("{text}: expected Invalid({field}), got {other:?}"),
            }
        }
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let err = DriverConfig::from_file(Path::new("/nonexistent/rsi.ron")).unwrap_err();
        assert!(matches!(err, ConfigError::Io { .. }));
        assert!(err.to_string().contains("/nonexistent/rsi.ron"));
    }
}
