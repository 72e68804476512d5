//! Stage 1, the pose auto-encoder (docs/dfn-model.md §2): PoseEnc maps a normalised frame
//! feature vector to the latent pose code z; PoseDec decodes z into unit quaternions (then
//! positions by differentiable FK) and the root values.

use crate::config::TrainConfig;
use crate::nets::{Fk, Mlp, Tensors};
use burn::module::Module;
use burn::prelude::*;

/// Stage 1: the pose auto-encoder.
#[derive(Module, Debug)]
pub struct PoseAe {
    /// PoseEnc: feature -> z.
    pub enc: Mlp,
    /// Quaternion head: z_pose -> 4J.
    pub dec_quat: Mlp,
    /// Velocity head: z_vel -> 4 (normalised root values).
    pub dec_vel: Mlp,
}

/// Constants of the data: normalisation and the FK skeleton.
#[derive(Clone, Debug)]
pub struct DataConsts {
    /// FK on the canonical skeleton.
    pub fk: Fk,
    /// Feature mean `[1, F]`.
    pub mean: Tensor<2>,
    /// Feature std `[1, F]`.
    pub std: Tensor<2>,
    /// Joints.
    pub joints: usize,
}

impl PoseAe {
    /// A new auto-encoder.
    pub fn new(c: &TrainConfig, joints: usize, device: &Device) -> PoseAe {
        let d = &c.dims;
        let h = &c.hidden;
        let feature = 3 * joints + 4;
        PoseAe {
            enc: Mlp::new(feature, &h.pose_enc, d.z_pose + d.z_vel, device),
            dec_quat: Mlp::new(d.z_pose, &h.dec_quat, 4 * joints, device),
            dec_vel: Mlp::new(d.z_vel, &h.dec_vel, 4, device),
        }
    }

    /// Decode z `[B, Z]` into unit quaternions `[B, J, 4]` and normalised features `[B, F]`
    /// (positions by FK, root values from the velocity head).
    pub fn decode(&self, z: Tensor<2>, zp: usize, k: &DataConsts) -> (Tensor<3>, Tensor<2>) {
        let [_, zd] = z.dims();
        let j = k.joints;
        let q = Fk::normalise(self.dec_quat.forward(z.clone().narrow(1, 0, zp)), j);
        let root = self.dec_vel.forward(z.narrow(1, zp, zd - zp)); // normalised
        let hs = k.std.clone().narrow(1, 3 * j + 3, 1);
        let hm = k.mean.clone().narrow(1, 3 * j + 3, 1);
        let height = root.clone().narrow(1, 3, 1) * hs + hm;
        let pos = k.fk.positions(q.clone(), height);
        let pos_n = (pos - k.mean.clone().narrow(1, 0, 3 * j)) / k.std.clone().narrow(1, 0, 3 * j);
        (q, Tensor::cat(vec![pos_n, root], 1))
    }

    /// Export as `pose_enc`, `dec_quat`, `dec_vel`.
    pub fn export(&self, out: &mut Tensors) {
        self.enc.export("pose_enc", out);
        self.dec_quat.export("dec_quat", out);
        self.dec_vel.export("dec_vel", out);
    }

    /// Import.
    pub fn import(&mut self, t: &Tensors, device: &Device) -> Result<(), String> {
        self.enc.import("pose_enc", t, device)?;
        self.dec_quat.import("dec_quat", t, device)?;
        self.dec_vel.import("dec_vel", t, device)
    }
}
