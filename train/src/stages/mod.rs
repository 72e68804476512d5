//! The three trainable models of the DFN and their forward passes, one module per stage
//! (`docs/dfn-model.md` §2-§4): the pose auto-encoder ([`PoseAe`]), the trajectory seq2seq
//! ([`Traj`]) and the dynamics model ([`Dynamics`]). The training loops that fit them are in
//! [`crate::trainer`].

mod dynamics;
mod gaussian;
mod pose_ae;
mod traj;

pub use dynamics::Dynamics;
pub use gaussian::{gaussian, kl};
pub use pose_ae::{DataConsts, PoseAe};
pub use traj::Traj;
