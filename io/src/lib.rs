//! dfn-io: the offline file formats of dfn, outside what a shipped game runs.
//!
//! - [`bvh`]: Biovision hierarchy (`.bvh`) motion capture files (reader and exact writer).
//! - [`canonical`]: motion on the model's canonical skeleton as BVH, and BVH back into prefix
//!   frames for `Character::prime`.
//! - [`export`]: retargeted motion written as a glTF animation into a rig's GLB.
//! - [`rigs`]: procedural humanoid rigs (the bundled mannequin and the test rigs).
//!
//! The runtime crate `dfn` reads model files and glTF rigs; everything here is for tools, the
//! trainer and tests (see `docs/architecture.md`).
#![warn(missing_docs)]

pub mod bvh;
pub mod canonical;
pub mod export;
mod glb;
pub mod rigs;

pub use glb::ExportError;
