//! Error types of the RSI codec: what went wrong in a datagram, and where.

use std::fmt;

/// The kind of defect found in a received datagram.
///
/// Kinds are deliberately few so that a driver can keep one counter per kind
/// ([`MalformedCounts`]) without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ParseErrorKind {
    /// The datagram ends before the document is complete (this includes an empty datagram).
    Truncated,
    /// The datagram is not valid UTF-8.
    NotUtf8,
    /// Malformed markup: bad tag, bad attribute, mismatched end tag, trailing content.
    Syntax,
    /// The root element is not the expected one (`Rob` or `Sen`).
    WrongRoot,
    /// The `Type` attribute of `<Sen>` is absent or differs from the configured SENTYPE.
    WrongType,
    /// Elements are nested deeper than the parser's fixed stack allows.
    TooDeep,
    /// An element or attribute that is read appears twice.
    Duplicate,
    /// A required element is absent (e.g. the actual-axis element or the correction).
    MissingElement,
    /// The `IPOC` element is absent.
    MissingIpoc,
    /// A required attribute (A1..A6, X..C, D) is absent.
    MissingAttribute,
    /// A value is not a number of the expected type.
    BadNumber,
    /// A value parsed as NaN or infinity.
    NotFinite,
    /// A value is finite but physically absurd (see the `MAX_*` constants).
    OutOfRange,
}

impl ParseErrorKind {
    /// Number of kinds; the length of [`MalformedCounts`].
    pub const COUNT: usize = 13;

    /// Every kind, in [`index`](Self::index) order.
    pub const ALL: [ParseErrorKind; Self::COUNT] = [
        Self::Truncated,
        Self::NotUtf8,
        Self::Syntax,
        Self::WrongRoot,
        Self::WrongType,
        Self::TooDeep,
        Self::Duplicate,
        Self::MissingElement,
        Self::MissingIpoc,
        Self::MissingAttribute,
        Self::BadNumber,
        Self::NotFinite,
        Self::OutOfRange,
    ];

    /// A dense index in `0..COUNT`, used to address per-kind counters.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// A short stable name for reports (`"truncated"`, `"not_utf8"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Truncated => "truncated",
            Self::NotUtf8 => "not_utf8",
            Self::Syntax => "syntax",
            Self::WrongRoot => "wrong_root",
            Self::WrongType => "wrong_type",
            Self::TooDeep => "too_deep",
            Self::Duplicate => "duplicate",
            Self::MissingElement => "missing_element",
            Self::MissingIpoc => "missing_ipoc",
            Self::MissingAttribute => "missing_attribute",
            Self::BadNumber => "bad_number",
            Self::NotFinite => "not_finite",
            Self::OutOfRange => "out_of_range",
        }
    }
}

/// The role of an element in the protocol, used to say where an error is.
///
/// Element *names* are configurable (`AK` vs `AKorr`, ...); errors name the role so that
/// they stay `Copy` and allocation-free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Element {
    /// The document root (`<Rob>` or `<Sen>`).
    Root,
    /// Actual axis positions (`AIPos`).
    ActualAxis,
    /// Set-point axis positions (`ASPos`).
    SetpointAxis,
    /// Actual Cartesian pose (`RIst`).
    Cartesian,
    /// Late-packet counter (`Delay`).
    Delay,
    /// Interpolation-cycle counter (`IPOC`).
    Ipoc,
    /// Axis correction in a `<Sen>` (`AK`, `AKorr`, ...).
    Correction,
    /// Digital output word in a `<Sen>` (`DiO`, ...).
    DigitalOutput,
    /// Digital input word in a `<Rob>` (`DiI`, ...).
    DigitalInput,
    /// `<Stop>` in a `<Sen>`.
    Stop,
}

impl Element {
    /// A human description for error messages.
    pub const fn describe(self) -> &'static str {
        match self {
            Self::Root => "root element",
            Self::ActualAxis => "actual-axis element",
            Self::SetpointAxis => "set-point-axis element",
            Self::Cartesian => "Cartesian element",
            Self::Delay => "Delay element",
            Self::Ipoc => "IPOC element",
            Self::Correction => "correction element",
            Self::DigitalOutput => "digital-output element",
            Self::DigitalInput => "digital-input element",
            Self::Stop => "Stop element",
        }
    }
}

/// A defect in a received datagram: what, in which element/attribute, at which byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParseError {
    /// What is wrong.
    pub kind: ParseErrorKind,
    /// The element concerned, when known.
    pub element: Option<Element>,
    /// The attribute concerned (`"A3"`, `"X"`, `"D"`, `"Type"`), when known.
    pub attribute: Option<&'static str>,
    /// Byte offset in the datagram where the problem was detected.
    pub offset: usize,
}

impl ParseError {
    /// An error of `kind` at byte `offset`, not tied to an element.
    pub const fn at(kind: ParseErrorKind, offset: usize) -> Self {
        Self {
            kind,
            element: None,
            attribute: None,
            offset,
        }
    }

    /// The same error, attributed to `element`.
    pub const fn in_element(mut self, element: Element) -> Self {
        self.element = Some(element);
        self
    }

    /// The same error, attributed to `attribute`.
    pub const fn in_attribute(mut self, attribute: &'static str) -> Self {
        self.attribute = Some(attribute);
        self
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.kind {
            ParseErrorKind::Truncated => "datagram is truncated",
            ParseErrorKind::NotUtf8 => "datagram is not valid UTF-8",
            ParseErrorKind::Syntax => "malformed XML",
            ParseErrorKind::WrongRoot => "unexpected root element",
            ParseErrorKind::WrongType => "Type attribute differs from the configured SENTYPE",
            ParseErrorKind::TooDeep => "elements nested too deeply",
            ParseErrorKind::Duplicate => "duplicate",
            ParseErrorKind::MissingElement => "missing required element",
            ParseErrorKind::MissingIpoc => "missing IPOC element",
            ParseErrorKind::MissingAttribute => "missing attribute",
            ParseErrorKind::BadNumber => "not a number",
            ParseErrorKind::NotFinite => "value is not finite",
            ParseErrorKind::OutOfRange => "value out of the plausible range",
        };
        write!(f, "RSI datagram byte {}: {what}", self.offset)?;
        if let Some(attribute) = self.attribute {
            write!(f, " (attribute {attribute}")?;
            if let Some(element) = self.element {
                write!(f, " of the {}", element.describe())?;
            }
            f.write_str(")")?;
        } else if let Some(element) = self.element {
            write!(f, " ({})", element.describe())?;
        }
        Ok(())
    }
}

impl std::error::Error for ParseError {}

/// One counter per [`ParseErrorKind`], fixed size, allocation-free.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MalformedCounts(pub [u64; ParseErrorKind::COUNT]);

impl MalformedCounts {
    /// Counts one more error of `kind`.
    pub fn record(&mut self, kind: ParseErrorKind) {
        self.0[kind.index()] += 1;
    }

    /// The count for `kind`.
    pub fn get(&self, kind: ParseErrorKind) -> u64 {
        self.0[kind.index()]
    }

    /// The sum over all kinds.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
}

/// Why a datagram could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteError {
    /// The output buffer is too small for the datagram.
    BufferTooSmall {
        /// Capacity of the buffer in bytes.
        capacity: usize,
    },
    /// A value to be written is NaN, infinite or beyond the plausible range.
    BadValue {
        /// The element the value belongs to.
        element: Element,
        /// The attribute (`"A1"`..), when the value is an attribute.
        attribute: Option<&'static str>,
    },
}

impl fmt::Display for WriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BufferTooSmall { capacity } => {
                write!(f, "RSI datagram does not fit in {capacity} bytes")
            }
            Self::BadValue { element, attribute } => {
                write!(
                    f,
                    "cannot write a non-finite or absurd value to the {}",
                    element.describe()
                )?;
                if let Some(a) = attribute {
                    write!(f, " attribute {a}")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for WriteError {}
