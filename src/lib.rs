//! # dfn — a real-time streaming runtime for the Dynamic Future Net
//!
//! `dfn` streams one pose per fixed-timestep tick from a frozen *Dynamic Future Net* (DFN), a
//! stochastic generative motion model (Chen et al., ACM MM 2020). The model is loaded once
//! ([`Model`]), is immutable and `Send + Sync`, and is shared by any number of characters
//! ([`Character`]), each of which owns all of its state and scratch memory.
//!
//! ```
//! use std::sync::Arc;
//! # let model = Arc::new(dfn::dfn::fixture::tiny_model());
//! // let model = Arc::new(dfn::Model::load("assets/models/cmu-mixed.dfn")?);
//! let mut c = dfn::Character::new(model.clone(), 0, 42)?;
//! let mut pose = vec![dfn::Transform::IDENTITY; model.joint_count()];
//! for _ in 0..10 {
//!     c.advance(1.0 / 60.0)?;                         // game frame
//!     let root = c.interpolated_pose(c.alpha(), &mut pose)?; // render
//! #   let _ = root;
//! }
//! # Ok::<(), dfn::Error>(())
//! ```
//!
//! The tick path ([`Character::advance`], pose reads, snapshot/restore, priming) allocates
//! nothing, locks nothing and never panics.
//!
//! Layering (no module imports upward): [`skeleton`] is a leaf; [`model`] (the file container)
//! and [`nn`] (kernels) know nothing about streams; [`dfn`](crate::dfn) uses `nn` and `model`;
//! [`stream`] uses `dfn` and `skeleton`; [`retarget`] uses `skeleton`; [`io`] sits on top.
#![warn(missing_docs)]

pub mod dfn;
mod error;
pub mod io;
pub mod model;
pub mod nn;
pub mod retarget;
pub mod skeleton;
pub mod stream;

pub use crate::dfn::Model;
pub use error::Error;
pub use stream::{Character, Transform};
