//! Streams: a [`Character`] owns one DFN stream's state and runs it at the model rate.

mod budget;
mod character;
mod control;
mod crowd;
// The foot-lock maths works on glam types: the crate root re-exports it only with the feature
// `internals` (this module is private).
pub mod foot_lock;
mod options;
mod placement;
mod pose;
mod snapshot;
mod tracking;

pub use budget::{Budget, BudgetReport};
pub use character::{Character, DEFAULT_MAX_TICKS_PER_ADVANCE};
pub use control::{Control, Steering};
pub use crowd::{Crowd, MAX_CROWD, MAX_GATED_BATCH};
pub use options::{CharacterOptions, MAX_PREFIX_FRAMES, Start};
pub use placement::MAX_WORLD_DISTANCE;
pub use pose::Transform;
pub use tracking::{TRACKING_GAIN, TRACKING_LIMIT};
