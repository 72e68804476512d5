//! # dfn — a real-time streaming runtime for the Dynamic Future Net
//!
//! `dfn` streams one pose per fixed-timestep tick from a frozen *Dynamic Future Net* (DFN), a
//! stochastic generative motion model (Chen et al., ACM MM 2020). The model is loaded once
//! ([`Model`]), is immutable and `Send + Sync`, and is shared by any number of characters
//! ([`Character`]), each of which owns all of its state and scratch memory. A character is
//! created once with its [`CharacterOptions`] (where it starts, RNG seed, temperature, foot
//! lock, tick cap, control) and streams from there. A model trained with control
//! (`docs/control.md`) is directed per character by a [`Control`] (style, facing-frame
//! velocity, turn rate) and a [`Steering`] (toward a world point or along a world direction).
//!
//! ```
//! use std::sync::Arc;
//! # let model = Arc::new(dfn::fixture::tiny_model());
//! // let model = Arc::new(dfn::Model::load("assets/models/cmu-mixed.dfn")?);
//! let options = dfn::CharacterOptions {
//!     start: dfn::Start::SeedStateName("walk"),
//!     rng_seed: 42,
//!     ..Default::default()
//! };
//! let mut c = dfn::Character::new(model.clone(), &options)?;
//! let mut pose = vec![dfn::Transform::IDENTITY; model.joint_count()];
//! for _ in 0..10 {
//!     c.advance(1.0 / 60.0)?;                         // game frame
//!     let root = c.interpolated_pose(c.alpha(), &mut pose)?; // render
//! #   let _ = root;
//! }
//! # Ok::<(), dfn::Error>(())
//! ```
//!
//! The tick path ([`Character::advance`], pose reads, snapshot/restore, priming, control and
//! steering) allocates nothing, locks nothing and never panics.
//!
//! The public surface: [`Model`], [`Character`] with [`CharacterOptions`] and [`Start`],
//! [`Control`] and [`Steering`], [`Transform`] (the pose type at the boundary: plain arrays, `#[repr(C)]`), [`Error`], the
//! model-file types in [`model`] (including [`model::Sampling`]), the skeleton data in
//! [`skeleton`] and the rig retargeting in [`retarget`]. No glam type appears in it.
//!
//! Layering (no module imports upward): [`skeleton`] is a leaf; [`model`] (the file container)
//! and `nn` (kernels) know nothing about streams; `generator` (the networks and the
//! generation step) uses `nn` and `model`; `stream` uses `generator` and `skeleton`;
//! [`retarget`] uses `skeleton`. File formats other than the model file (BVH, glTF export)
//! live in the offline crate `dfn-io`; see `docs/architecture.md`.
//!
//! Features: `gltf` (default) loads glTF rigs for retargeting; `write` adds the model writer;
//! `fixtures` adds models with seeded random weights (tests and benchmarks); `internals`
//! makes the kernels, the generation step, forward kinematics, the foot-lock maths and the
//! model's networks and the character's latent state public for the trainer, the parity test
//! and the benches (no stability promise; they take glam types).
#![deny(unsafe_code)]
#![warn(missing_docs)]

mod error;
#[cfg(any(test, feature = "fixtures"))]
pub mod fixture;
#[cfg(feature = "internals")]
pub mod generator;
#[cfg(not(feature = "internals"))]
#[allow(dead_code)]
mod generator;
mod math;
pub mod model;
#[cfg(feature = "internals")]
pub mod nn;
#[cfg(not(feature = "internals"))]
#[allow(dead_code)]
mod nn;
pub mod retarget;
pub mod skeleton;
mod stream;

pub use crate::generator::Model;
pub use error::Error;
#[cfg(feature = "internals")]
pub use stream::foot_lock;
pub use stream::{
    Budget, BudgetReport, Character, CharacterOptions, Control, Crowd,
    DEFAULT_MAX_TICKS_PER_ADVANCE, MAX_CROWD, MAX_GATED_BATCH, MAX_PREFIX_FRAMES,
    MAX_WORLD_DISTANCE, Start, Steering, TRACKING_GAIN, TRACKING_LIMIT, Transform,
};
