//! Retargeting: moving motion from one skeleton to another by rest-pose-corrected rotation
//! transfer.
//!
//! With `A` the source's and `B` the target's rest *world* rotations, a mapped target joint `j`
//! with source joint `s(j)` gets the world rotation `W'_j = W_s(j) A_s(j)^-1 B_j`, which for a
//! directly mapped parent chain is the local rule `L'_j = (B_p^-1 A_p) L_j (A_j^-1 B_j)`. Joints
//! between mapped ones keep their rest local rotation (the world form accounts for them), and
//! the root translation is scaled by the ratio of the two skeletons' hip heights.
//!
//! Where the two rest poses differ in shape (an A-pose source and a T-pose target, or a BVH
//! whose rest frames are all world-aligned), `B` is first *aligned*: every target joint with a
//! single mapped child chain is turned so its bone points like the source's rest bone.

mod transfer;

pub use transfer::{Retarget, RetargetError, RetargetScratch, hip_height};
