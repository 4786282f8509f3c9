//! Errors of the collision model: every one names what was wrong, so a bad cell file or a
//! corrupt snapshot sample is diagnosed without a debugger.

use std::fmt;

/// What went wrong while building a model or reading a snapshot.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionError {
    /// The cell description could not be read or is invalid (message from kiste-scene).
    Cell(String),
    /// A value is not usable: `field` names it, `reason` says why.
    Invalid {
        /// The offending field, e.g. `snapshot.boxes[3].min`.
        field: String,
        /// Why it was refused.
        reason: String,
    },
    /// A snapshot sample's header and slice disagree or hold unusable numbers.
    BadSnapshot(String),
}

impl CollisionError {
    /// An [`CollisionError::Invalid`] for `field`.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        CollisionError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for CollisionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CollisionError::Cell(m) => write!(f, "cell: {m}"),
            CollisionError::Invalid { field, reason } => write!(f, "{field}: {reason}"),
            CollisionError::BadSnapshot(m) => write!(f, "bad collision snapshot: {m}"),
        }
    }
}

impl std::error::Error for CollisionError {}
