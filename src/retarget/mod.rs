//! Retargeting: moving motion from one skeleton to another by rest-pose-corrected rotation
//! transfer, and binding glTF skins to the model's canonical skeleton.
//!
//! With `A` the source's and `B` the target's rest *world* rotations, a mapped target joint `j`
//! with source joint `s(j)` gets the world rotation `W'_j = W_s(j) A_s(j)^-1 B_j`, which for a
//! directly mapped parent chain is the local rule `L'_j = (B_p^-1 A_p) L_j (A_j^-1 B_j)`. Joints
//! between mapped ones keep their rest local rotation (the world form accounts for them), and
//! the root translation is scaled by the ratio of the two skeletons' hip heights.
//!
//! Where the two rest poses differ in shape (an A-pose source and a T-pose target, or a BVH
//! whose rest frames are all world-aligned), `B` is first *aligned*: every mapped target joint is
//! turned so its bone points at its nearest mapped descendant like the source's rest bone
//! (several descendants: the least-squares rotation of all those directions). For rigs the
//! hips and the joint carrying the arms are aligned by a frame instead (up along the spine,
//! across from left to right, [`AlignFrame`]), and zero-length bones are looked through.
//!
//! A target rig is a [`Rig`] (joint names, parents, rest local transforms, inverse bind
//! matrices), filled by an engine from its own skeleton or read from a glTF skin
//! (`GltfAsset` → `GltfRig`, feature `gltf`). [`RigBinding`] matches its bones by VRM
//! humanoid names ([`humanoid`]), the target is the rig below the hips in the rig's space,
//! and [`RigBinding::apply`] writes local TRS and skinning matrices in the rig's joint order
//! per tick without allocating. See `docs/retarget.md`.

#[cfg(feature = "gltf")]
mod accessor;
mod align;
mod binding;
#[cfg(feature = "gltf")]
mod gltf;
pub mod humanoid;
mod rig;
mod transfer;

pub use align::AlignFrame;
pub use binding::{BindingScratch, PLANT_FADE, RigBinding};
#[cfg(feature = "gltf")]
pub use gltf::{GltfAsset, GltfRig, SkinSelect};
pub use humanoid::{BoneMapFile, HumanBone, HumanoidMap, MatchKind, match_humanoid};
pub use rig::{IDENTITY_MATRIX, Rig, RigJoint, Trs};
pub use transfer::{Retarget, RetargetError, RetargetScratch, hip_height};

/// Why a rig cannot be described, loaded or bound.
#[derive(Clone, Debug, PartialEq)]
pub enum BindError {
    /// A file could not be read.
    Io {
        /// What the file is (`"glTF file"`, `"glTF resource"`, `"bone map"`).
        what: &'static str,
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The rig description is invalid: array lengths, names, a parent out of range or a
    /// cycle, non-finite values, rotations that are not unit quaternions, too many joints
    /// ([`Rig::new`]).
    Rig(String),
    /// The document is not valid glTF 2.0 (or uses something this loader cannot read). Only
    /// the glTF loader (feature `gltf`) returns it.
    Gltf(String),
    /// The skin cannot be used (none, out of range, bad joints or inverse bind matrices, a
    /// degenerate hierarchy).
    Skin(String),
    /// A bone map is malformed or inconsistent with the skin.
    BoneMap(String),
    /// The rig lacks required humanoid bones: it is not a humanoid (a quadruped, a prop) or its
    /// names are unknown (pass an explicit bone map). The message ends with the joint list.
    MissingBones {
        /// VRM names of the required bones that were not found.
        missing: Vec<&'static str>,
        /// The rig's joint names.
        joints: Vec<String>,
    },
    /// The retarget could not be built.
    Retarget(RetargetError),
}

impl BindError {
    /// Prefix a message with the file it concerns.
    pub fn in_file(self, file: &str) -> BindError {
        match self {
            BindError::Gltf(m) => BindError::Gltf(format!("{file}: {m}")),
            BindError::Skin(m) => BindError::Skin(format!("{file}: {m}")),
            BindError::Rig(m) => BindError::Rig(format!("{file}: {m}")),
            e => e,
        }
    }
}

impl std::fmt::Display for BindError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BindError::Io {
                what,
                path,
                message,
            } => write!(f, "{what} {path}: {message}"),
            BindError::Rig(m) => write!(f, "invalid rig: {m}"),
            BindError::Gltf(m) => write!(f, "invalid glTF: {m}"),
            BindError::Skin(m) => write!(f, "unusable skin: {m}"),
            BindError::BoneMap(m) => write!(f, "bone map: {m}"),
            BindError::MissingBones { missing, joints } => write!(
                f,
                "cannot retarget: the rig is not a humanoid this runtime can drive; missing \
                 required humanoid bones (VRM names): {}. Give an explicit RON bone map if this \
                 is a humanoid with unusual names. The rig's {} joints are: {}",
                missing.join(", "),
                joints.len(),
                joints.join(", ")
            ),
            BindError::Retarget(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for BindError {}

impl From<RetargetError> for BindError {
    fn from(e: RetargetError) -> Self {
        BindError::Retarget(e)
    }
}
