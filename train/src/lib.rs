//! dfn-train: the data pipeline (CMU BVH -> canonical skeleton -> features) and the DFN trainer
//! (burn, flex CPU backend), exporting `.dfn` model files read by the `dfn` runtime.
//!
//! Stages (dfn-model.md §2-§4): pose auto-encoder, trajectory seq2seq (frozen AE), dynamics
//! model (frozen AE and seq2seq). See `docs/training.md`.

pub mod config;
pub mod data;
pub mod eval;
pub mod export;
pub mod losses;
pub mod nets;
pub mod plot;
pub mod stages;
pub mod trainer;
