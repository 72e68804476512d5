//! File formats: reading and writing motion data outside the per-frame hot path.
//!
//! - [`bvh`]: Biovision hierarchy (`.bvh`) motion capture files (reader and exact writer).

pub mod bvh;
pub mod canonical;
