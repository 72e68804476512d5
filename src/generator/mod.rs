//! The Dynamic Future Net: the frozen model, its networks, the per-tick generation step and
//! priming from a prefix.

pub mod batch;
pub mod control;
pub mod features;
mod gaussian;
mod model;
pub mod net;
pub mod step;

#[cfg_attr(not(feature = "internals"), allow(unused_imports))]
pub use gaussian::fill_normal;
pub use model::Model;
