//! The error type of model loading and validation.

use std::fmt;

/// What is wrong with a model file. Every check of [`ModelFile::from_bytes`](super::ModelFile::from_bytes)
/// and of the network resolution has its own variant, so callers (and tests) can tell a truncated
/// download from a corrupted one from a file written for another version.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelError {
    /// The file could not be read.
    Io(String),
    /// The file is shorter than the fixed header, or than its header says it must be (with a
    /// checksum that does not match: a cut file, or damaged size fields).
    Truncated {
        /// Bytes the header requires.
        needed: u64,
        /// Bytes present.
        got: u64,
    },
    /// The first 8 bytes are not `DFNMODEL`.
    BadMagic,
    /// The format version is not one this runtime reads (in a file whose checksum matches).
    UnsupportedVersion {
        /// Version found in the file.
        found: u32,
        /// The newest version this runtime reads (it reads every version from 1 on).
        supported: u32,
    },
    /// The stored checksum does not match the content (corruption).
    ChecksumMismatch {
        /// Checksum stored in the file.
        stored: u64,
        /// Checksum computed over the content.
        computed: u64,
    },
    /// Header sizes or the tensor table are inconsistent (overlap, out of range, misalignment).
    Layout(String),
    /// The RON manifest could not be parsed.
    Manifest(String),
    /// Architecture dimensions are out of range or inconsistent with each other.
    Dims(String),
    /// The canonical skeleton is invalid.
    Skeleton(String),
    /// A tensor the architecture needs is absent.
    MissingTensor(String),
    /// A tensor's shape does not match the architecture.
    ShapeMismatch {
        /// Tensor name.
        tensor: String,
        /// Shape required by the architecture dims.
        expected: Vec<usize>,
        /// Shape stored in the file.
        found: Vec<usize>,
    },
    /// A tensor holds NaN or infinity.
    NonFinite {
        /// Tensor name.
        tensor: String,
        /// Index of the first bad value.
        index: usize,
    },
    /// A value in the manifest is invalid (rate, clamps, normalisation, seed states...).
    Invalid(String),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Io(e) => write!(f, "cannot read model file: {e}"),
            ModelError::Truncated { needed, got } => {
                write!(
                    f,
                    "model file truncated or corrupted: needs {needed} bytes, has {got}"
                )
            }
            ModelError::BadMagic => write!(f, "not a dfn model file (bad magic)"),
            ModelError::UnsupportedVersion { found, supported } => write!(
                f,
                "model format version {found} is not supported (this runtime reads versions 1 to {supported})"
            ),
            ModelError::ChecksumMismatch { stored, computed } => write!(
                f,
                "model file corrupted: checksum {computed:#018x} does not match stored {stored:#018x}"
            ),
            ModelError::Layout(m) => write!(f, "model file layout invalid: {m}"),
            ModelError::Manifest(m) => write!(f, "model manifest invalid: {m}"),
            ModelError::Dims(m) => write!(f, "model dimensions invalid: {m}"),
            ModelError::Skeleton(m) => write!(f, "model skeleton invalid: {m}"),
            ModelError::MissingTensor(t) => write!(f, "model is missing tensor {t:?}"),
            ModelError::ShapeMismatch {
                tensor,
                expected,
                found,
            } => write!(
                f,
                "tensor {tensor:?} has shape {found:?}, the architecture needs {expected:?}"
            ),
            ModelError::NonFinite { tensor, index } => {
                write!(
                    f,
                    "tensor {tensor:?} holds a non-finite value at index {index}"
                )
            }
            ModelError::Invalid(m) => write!(f, "model invalid: {m}"),
        }
    }
}

impl std::error::Error for ModelError {}
