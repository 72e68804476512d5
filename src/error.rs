//! The crate's error type.
//!
//! Errors raised on the tick path ([`Error::InvalidArgument`], [`Error::BufferTooSmall`],
//! [`Error::NonFinite`], [`Error::PrefixTooLong`], [`Error::Snapshot`],
//! [`Error::SnapshotLength`]) carry only static text and numbers, so returning them allocates
//! nothing.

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
    /// A priming prefix holds more frames than [`MAX_PREFIX_FRAMES`](crate::MAX_PREFIX_FRAMES).
    PrefixTooLong {
        /// Frames given.
        frames: usize,
        /// The limit, [`MAX_PREFIX_FRAMES`](crate::MAX_PREFIX_FRAMES).
        max: usize,
    },
    /// Snapshot bytes are not a snapshot of a character of this model.
    Snapshot(&'static str),
    /// Snapshot bytes are not as long as this character's snapshots
    /// ([`Character::snapshot_len`](crate::Character::snapshot_len)).
    SnapshotLength {
        /// This character's snapshot length in bytes.
        expected: usize,
        /// Bytes given.
        got: usize,
    },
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
            Error::PrefixTooLong { frames, max } => write!(
                f,
                "invalid argument: the prefix holds {frames} frames, more than the limit of \
                 {max} (MAX_PREFIX_FRAMES)"
            ),
            Error::Snapshot(m) => write!(f, "invalid snapshot: {m}"),
            Error::SnapshotLength { expected, got } => write!(
                f,
                "invalid snapshot: {got} bytes, this character's snapshots are {expected} bytes"
            ),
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
