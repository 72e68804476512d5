//! The DFN's networks, resolved from a model file's tensor table and checked against its dims.
//!
//! Tensor naming (see `docs/model-format.md`): an MLP called `NET` has layers `NET.0`, `NET.1`,
//! ... each with `.weight` `[out, in]` and `.bias` `[out]`; a GRU cell called `NET` has
//! `NET.weight_ih` `[3H, in]`, `NET.weight_hh` `[3H, H]`, `NET.bias_ih` and `NET.bias_hh` `[3H]`.

use crate::model::{Dims, Dtype, ModelError, ModelFile};
use crate::nn::{GruCell, Linear, Mlp, Precision};
use std::ops::Range;

/// Caps on every architecture dimension (sanity limits for hostile files).
pub const MAX_DIM: usize = 4096;
/// Largest number of MLP layers accepted.
pub const MAX_LAYERS: usize = 16;

/// Every network of the model, as offsets into the parameter blob.
#[derive(Clone, Debug, PartialEq)]
pub struct Networks {
    /// PoseEnc: feature -> z.
    pub pose_enc: Mlp,
    /// PoseDec quaternion head: z_pose -> 4 * joints.
    pub dec_quat: Mlp,
    /// PoseDec velocity head: z_vel -> 4 root values (normalised).
    pub dec_vel: Mlp,
    /// Trajectory encoder GRU: input z, hidden m.
    pub traj_enc: GruCell,
    /// Dynamics GRU layers: layer 0 input s + f, the others h; hidden h.
    pub dyn_gru: Vec<GruCell>,
    /// Future prior g_f: h -> [mu_f, log_sigma_f].
    pub prior_f: Mlp,
    /// Future summary: [f, h] -> m.
    pub m_net: Mlp,
    /// Current prior g_s: [h, m] -> [mu_s, log_sigma_s].
    pub prior_s: Mlp,
    /// Pose feature: [s, h] -> z.
    pub z_net: Mlp,
    /// Posterior q(s | h, z, m): [h, z, m] -> [mu_s, log_sigma_s].
    pub post_s: Mlp,
    /// Posterior q(f | h, m): [h, m] -> [mu_f, log_sigma_f].
    pub post_f: Mlp,
    /// Feature normalisation mean.
    pub norm_mean: Range<usize>,
    /// Feature normalisation standard deviation (all > 0).
    pub norm_std: Range<usize>,
}

/// Shape, offset and storage of tensor `name`.
fn shape_of(file: &ModelFile, name: &str) -> Result<(Vec<usize>, usize, Dtype), ModelError> {
    let e = file
        .entry(name)
        .ok_or_else(|| ModelError::MissingTensor(name.to_string()))?;
    Ok((e.shape.clone(), e.offset, e.dtype))
}

/// The precision of a weight matrix stored as `dtype`.
fn precision(dtype: Dtype) -> Precision {
    match dtype {
        Dtype::F32 => Precision::F32,
        Dtype::Bf16 => Precision::Bf16,
        Dtype::I8 => Precision::I8,
    }
}

/// The offset of f32 tensor `name` of shape `expected` (only weight matrices may be bf16 or
/// int8).
pub(super) fn expect(
    file: &ModelFile,
    name: &str,
    expected: &[usize],
) -> Result<usize, ModelError> {
    let (offset, dtype) = expect_weight(file, name, expected)?;
    if dtype != Dtype::F32 {
        return Err(ModelError::Invalid(format!(
            "tensor {name} is stored as {}: only weight matrices may be, it must be f32",
            dtype.name()
        )));
    }
    Ok(offset)
}

/// The offset and storage of tensor `name` of shape `expected`.
fn expect_weight(
    file: &ModelFile,
    name: &str,
    expected: &[usize],
) -> Result<(usize, Dtype), ModelError> {
    let (shape, offset, dtype) = shape_of(file, name)?;
    if shape != expected {
        return Err(ModelError::ShapeMismatch {
            tensor: name.to_string(),
            expected: expected.to_vec(),
            found: shape,
        });
    }
    Ok((offset, dtype))
}

fn mlp(
    file: &ModelFile,
    net: &str,
    input: usize,
    output: usize,
    slope: f32,
) -> Result<Mlp, ModelError> {
    let mut layers = Vec::new();
    let mut width = input;
    while file
        .entry(&format!("{net}.{}.weight", layers.len()))
        .is_some()
    {
        let i = layers.len();
        if i >= MAX_LAYERS {
            return Err(ModelError::Dims(format!(
                "{net} has more than {MAX_LAYERS} layers"
            )));
        }
        let wname = format!("{net}.{i}.weight");
        let (shape, weight, dtype) = shape_of(file, &wname)?;
        if shape.len() != 2 || shape[1] != width || shape[0] == 0 || shape[0] > MAX_DIM {
            let out = shape.first().copied().unwrap_or(0).clamp(1, MAX_DIM);
            return Err(ModelError::ShapeMismatch {
                tensor: wname,
                expected: vec![out, width],
                found: shape,
            });
        }
        let out = shape[0];
        let bias = expect(file, &format!("{net}.{i}.bias"), &[out])?;
        layers.push(Linear {
            input: width,
            output: out,
            weight,
            bias,
            precision: precision(dtype),
        });
        width = out;
    }
    if layers.is_empty() {
        return Err(ModelError::MissingTensor(format!("{net}.0.weight")));
    }
    if width != output {
        let i = layers.len() - 1;
        return Err(ModelError::ShapeMismatch {
            tensor: format!("{net}.{i}.weight"),
            expected: vec![output, layers[i].input],
            found: vec![width, layers[i].input],
        });
    }
    Ok(Mlp { layers, slope })
}

fn gru(file: &ModelFile, net: &str, input: usize, hidden: usize) -> Result<GruCell, ModelError> {
    let (weight_ih, ih) = expect_weight(file, &format!("{net}.weight_ih"), &[3 * hidden, input])?;
    let (weight_hh, hh) = expect_weight(file, &format!("{net}.weight_hh"), &[3 * hidden, hidden])?;
    Ok(GruCell {
        input,
        hidden,
        weight_ih,
        weight_hh,
        bias_ih: expect(file, &format!("{net}.bias_ih"), &[3 * hidden])?,
        bias_hh: expect(file, &format!("{net}.bias_hh"), &[3 * hidden])?,
        precision_ih: precision(ih),
        precision_hh: precision(hh),
    })
}

/// Check the dims against each other and the caps.
pub fn check_dims(d: &Dims) -> Result<(), ModelError> {
    let named = [
        ("joints", d.joints, crate::skeleton::MAX_JOINTS),
        ("z_pose", d.z_pose, MAX_DIM),
        ("z_vel", d.z_vel, MAX_DIM),
        ("m", d.m, MAX_DIM),
        ("h", d.h, MAX_DIM),
        ("h_layers", d.h_layers, 8),
        ("s", d.s, MAX_DIM),
        ("f", d.f, MAX_DIM),
        ("horizon", d.horizon, 1024),
    ];
    for (name, v, max) in named {
        if v == 0 || v > max {
            return Err(ModelError::Dims(format!(
                "{name} = {v} is outside 1..={max}"
            )));
        }
    }
    if d.control > MAX_DIM {
        return Err(ModelError::Dims(format!(
            "control = {} is outside 0..={MAX_DIM}",
            d.control
        )));
    }
    if d.feature != 3 * d.joints + 4 {
        return Err(ModelError::Dims(format!(
            "feature = {} but 3 * joints + 4 = {}",
            d.feature,
            3 * d.joints + 4
        )));
    }
    Ok(())
}

impl Networks {
    /// Resolve and shape-check every network of the DFN.
    pub fn resolve(file: &ModelFile) -> Result<Networks, ModelError> {
        let d = file.manifest.dims;
        check_dims(&d)?;
        let slope = file.manifest.leaky_slope;
        let z = d.z();
        let mut dyn_gru = Vec::with_capacity(d.h_layers);
        for l in 0..d.h_layers {
            let input = if l == 0 { d.s + d.f } else { d.h };
            dyn_gru.push(gru(file, &format!("dyn_gru.{l}"), input, d.h)?);
        }
        let norm_mean = expect(file, "norm.mean", &[d.feature])?;
        let norm_std = expect(file, "norm.std", &[d.feature])?;
        let net = Networks {
            pose_enc: mlp(file, "pose_enc", d.feature, z, slope)?,
            dec_quat: mlp(file, "dec_quat", d.z_pose, 4 * d.joints, slope)?,
            dec_vel: mlp(file, "dec_vel", d.z_vel, 4, slope)?,
            traj_enc: gru(file, "traj_enc", z, d.m)?,
            dyn_gru,
            prior_f: mlp(file, "prior_f", d.h + d.control, 2 * d.f, slope)?,
            m_net: mlp(file, "m_net", d.f + d.h, d.m, slope)?,
            prior_s: mlp(file, "prior_s", d.h + d.m, 2 * d.s, slope)?,
            z_net: mlp(file, "z_net", d.s + d.h, z, slope)?,
            post_s: mlp(file, "post_s", d.h + z + d.m, 2 * d.s, slope)?,
            post_f: mlp(file, "post_f", d.h + d.m + d.control, 2 * d.f, slope)?,
            norm_mean: norm_mean..norm_mean + d.feature,
            norm_std: norm_std..norm_std + d.feature,
        };
        if let Some(i) = file.data[net.norm_std.clone()]
            .iter()
            .position(|&v| v <= 0.0)
        {
            return Err(ModelError::Invalid(format!(
                "norm.std[{i}] is not positive"
            )));
        }
        Ok(net)
    }

    /// The MLPs run per generation tick.
    pub fn generation_mlps(&self) -> [&Mlp; 6] {
        [
            &self.prior_f,
            &self.m_net,
            &self.prior_s,
            &self.z_net,
            &self.dec_quat,
            &self.dec_vel,
        ]
    }

    /// Every MLP of the model.
    pub fn all_mlps(&self) -> [&Mlp; 9] {
        [
            &self.pose_enc,
            &self.dec_quat,
            &self.dec_vel,
            &self.prior_f,
            &self.m_net,
            &self.prior_s,
            &self.z_net,
            &self.post_s,
            &self.post_f,
        ]
    }

    /// Floating-point operations (multiply and add counted separately) of one generation tick's
    /// dense layers and GRU update.
    pub fn flops_per_tick(&self) -> u64 {
        let lin = |l: &Linear| 2 * (l.input as u64) * (l.output as u64);
        let mlps: u64 = self
            .generation_mlps()
            .iter()
            .flat_map(|m| m.layers.iter())
            .map(lin)
            .sum();
        let grus: u64 = self
            .dyn_gru
            .iter()
            .map(|g| 2 * 3 * g.hidden as u64 * (g.input + g.hidden) as u64)
            .sum();
        mlps + grus
    }
}
