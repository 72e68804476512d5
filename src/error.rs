//! The crate's error type.
//!
//! Errors raised on the tick path ([`Error::InvalidArgument`], [`Error::BufferTooSmall`],
//! [`Error::NonFinite`], [`Error::Snapshot`]) carry only static text and numbers, so returning
//! them allocates nothing.

use crate::model::ModelError;
use std::fmt;

/// Everything that can go wrong in the runtime.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// A model file is invalid (load time only).
    Model(ModelError),
    /// An argument is out of its documented range.
    InvalidArgument(&'static str),
    /// A caller buffer is too small.
    BufferTooSmall {
        /// Elements (or bytes, for snapshots) needed.
        needed: usize,
        /// Elements (or bytes) provided.
        got: usize,
    },
    /// No seed state with that name or index.
    UnknownSeedState,
    /// Caller data holds NaN or infinity (or a zero quaternion).
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Index of the first bad element (frame for prefixes).
        index: usize,
    },
    /// Snapshot bytes are not a snapshot of a character of this model.
    Snapshot(&'static str),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Model(e) => e.fmt(f),
            Error::InvalidArgument(m) => write!(f, "invalid argument: {m}"),
            Error::BufferTooSmall { needed, got } => {
                write!(f, "buffer too small: needs {needed}, got {got}")
            }
            Error::UnknownSeedState => write!(f, "unknown seed state"),
            Error::NonFinite { what, index } => {
                write!(
                    f,
                    "{what} holds a non-finite or degenerate value at index {index}"
                )
            }
            Error::Snapshot(m) => write!(f, "invalid snapshot: {m}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Model(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ModelError> for Error {
    fn from(e: ModelError) -> Self {
        Error::Model(e)
    }
}
