//! dfn-train: the data pipeline (motion-capture BVH -> canonical skeleton -> features), the
//! evaluation of frozen models and its plots, and — with the feature `train` (default) — the
//! DFN trainer (burn, flex CPU backend), exporting `.dfn` model files read by the `dfn`
//! runtime.
//!
//! Stages (`docs/dfn-model.md`): pose auto-encoder, trajectory seq2seq (frozen AE), dynamics
//! model (frozen AE and seq2seq). See `docs/training.md`.

pub mod config;
pub mod data;
pub mod eval;
#[cfg(feature = "train")]
pub mod export;
#[cfg(feature = "train")]
pub mod losses;
#[cfg(feature = "train")]
pub mod nets;
pub mod plot;
#[cfg(feature = "train")]
pub mod stages;
#[cfg(feature = "train")]
pub mod trainer;
