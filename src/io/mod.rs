//! File formats: reading and writing motion data outside the per-frame hot path.
//!
//! - [`bvh`]: Biovision hierarchy (`.bvh`) motion capture files (reader and exact writer).
//! - [`gltf_export`]: retargeted motion as a glTF animation in a rig's GLB; procedural
//!   humanoid rigs (the bundled mannequin).

pub mod bvh;
pub mod canonical;
pub mod gltf_export;
