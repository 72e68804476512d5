//! Streams: a [`Character`] owns one DFN stream's state and runs it at the model rate.

mod character;
pub mod foot_lock;
mod pose;
mod snapshot;

pub use character::{Character, DEFAULT_MAX_TICKS_PER_ADVANCE};
pub use pose::{Transform, nlerp};
