//! The Dynamic Future Net: the frozen model, its networks, the per-tick generation step and
//! priming from a prefix.

pub mod features;
pub mod fixture;
mod gaussian;
mod model;
pub mod net;
pub mod step;

pub use gaussian::fill_normal;
pub use model::Model;
