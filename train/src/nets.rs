//! The DFN's networks in burn: MLP, GRU cell (PyTorch gate order, same formulas as the
//! runtime's `nn::GruCell`), differentiable FK, and weight export/import in the runtime layout.

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{leaky_relu, sigmoid, tanh};

/// Named tensors in the runtime layout (row-major; linear weights `[out, in]`).
pub type Tensors = Vec<(String, Vec<usize>, Vec<f32>)>;

/// Every tensor of a model file, by name, as f32 (bf16 weights widened exactly).
pub fn file_tensors(f: &dfn::model::ModelFile) -> Tensors {
    f.manifest
        .tensors
        .iter()
        .map(|e| {
            let v = f.values(&e.name).unwrap_or_default();
            (e.name.clone(), e.shape.clone(), v)
        })
        .collect()
}

/// Values of a tensor as f32.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 tensor data")
}

/// A 2-D tensor from row-major values.
pub fn tensor2(v: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

fn linear_export(l: &Linear, name: &str, out: &mut Tensors) {
    let w = l.weight.val(); // [in, out]
    let [i, o] = w.dims();
    let wt = values(w.transpose());
    out.push((format!("{name}.weight"), vec![o, i], wt));
    let b = l
        .bias
        .as_ref()
        .map(|b| values(b.val()))
        .unwrap_or_else(|| vec![0.0; o]);
    out.push((format!("{name}.bias"), vec![o], b));
}

fn linear_import(l: &mut Linear, name: &str, t: &Tensors, device: &Device) -> Result<(), String> {
    let find = |n: &str| {
        t.iter()
            .find(|(k, _, _)| k == n)
            .ok_or_else(|| format!("checkpoint has no tensor {n}"))
    };
    let (_, shape, w) = find(&format!("{name}.weight"))?;
    let (o, i) = (shape[0], shape[1]);
    let wt = tensor2(w.clone(), [o, i], device).transpose();
    l.weight = Param::from_tensor(wt);
    let (_, _, b) = find(&format!("{name}.bias"))?;
    l.bias = Some(Param::from_tensor(Tensor::from_data(
        TensorData::new(b.clone(), [o]),
        device,
    )));
    Ok(())
}

/// LeakyReLU MLP: Linear -> LeakyReLU -> ... -> Linear.
#[derive(Module, Debug)]
pub struct Mlp {
    /// Layers.
    pub layers: Vec<Linear>,
}

/// The LeakyReLU slope (matches the runtime's `nn::LEAKY_SLOPE`).
pub const SLOPE: f64 = dfn::nn::LEAKY_SLOPE as f64;

impl Mlp {
    /// `input -> hidden... -> output`.
    pub fn new(input: usize, hidden: &[usize], output: usize, device: &Device) -> Mlp {
        let mut layers = Vec::new();
        let mut w = input;
        for &h in hidden.iter().chain(std::iter::once(&output)) {
            layers.push(LinearConfig::new(w, h).init(device));
            w = h;
        }
        Mlp { layers }
    }

    /// Forward pass on `[B, input]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let n = self.layers.len();
        let mut x = x;
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(x);
            if i + 1 < n {
                x = leaky_relu(x, SLOPE);
            }
        }
        x
    }

    /// Append this MLP's tensors as `name.i.weight/bias`.
    pub fn export(&self, name: &str, out: &mut Tensors) {
        for (i, l) in self.layers.iter().enumerate() {
            linear_export(l, &format!("{name}.{i}"), out);
        }
    }

    /// Load weights exported by [`export`](Self::export).
    pub fn import(&mut self, name: &str, t: &Tensors, device: &Device) -> Result<(), String> {
        for (i, l) in self.layers.iter_mut().enumerate() {
            linear_import(l, &format!("{name}.{i}"), t, device)?;
        }
        Ok(())
    }
}

/// GRU cell, PyTorch formulas and gate order (r, z, n).
#[derive(Module, Debug)]
pub struct Gru {
    /// Input projection (`W_ih`, `b_ih`), output `3H`.
    pub ih: Linear,
    /// Hidden projection (`W_hh`, `b_hh`), output `3H`.
    pub hh: Linear,
}

impl Gru {
    /// A cell with `input` inputs and `hidden` units (PyTorch init: U(-1/sqrt(H), 1/sqrt(H))).
    pub fn new(input: usize, hidden: usize, device: &Device) -> Gru {
        let k = 1.0 / (hidden as f64).sqrt();
        let init = burn::nn::Initializer::Uniform { min: -k, max: k };
        Gru {
            ih: LinearConfig::new(input, 3 * hidden)
                .with_initializer(init.clone())
                .init(device),
            hh: LinearConfig::new(hidden, 3 * hidden)
                .with_initializer(init)
                .init(device),
        }
    }

    /// Hidden size.
    pub fn hidden(&self) -> usize {
        self.hh.weight.val().dims()[0]
    }

    /// One step: `x [B, in]`, `h [B, H]` -> `h' [B, H]`.
    pub fn forward(&self, x: Tensor<2>, h: Tensor<2>) -> Tensor<2> {
        let hs = self.hidden();
        let gi = self.ih.forward(x);
        let gh = self.hh.forward(h.clone());
        let r = sigmoid(gi.clone().narrow(1, 0, hs) + gh.clone().narrow(1, 0, hs));
        let z = sigmoid(gi.clone().narrow(1, hs, hs) + gh.clone().narrow(1, hs, hs));
        let n = tanh(gi.narrow(1, 2 * hs, hs) + r * gh.narrow(1, 2 * hs, hs));
        n.clone() + z * (h - n)
    }

    /// Append as `name.weight_ih`, `.weight_hh`, `.bias_ih`, `.bias_hh`.
    pub fn export(&self, name: &str, out: &mut Tensors) {
        let mut tmp = Tensors::new();
        linear_export(&self.ih, "ih", &mut tmp);
        linear_export(&self.hh, "hh", &mut tmp);
        let [wi, bi, wh, bh] = <[_; 4]>::try_from(tmp).expect("four tensors");
        out.push((format!("{name}.weight_ih"), wi.1, wi.2));
        out.push((format!("{name}.weight_hh"), wh.1, wh.2));
        out.push((format!("{name}.bias_ih"), bi.1, bi.2));
        out.push((format!("{name}.bias_hh"), bh.1, bh.2));
    }

    /// Load weights exported by [`export`](Self::export).
    pub fn import(&mut self, name: &str, t: &Tensors, device: &Device) -> Result<(), String> {
        let rename = |from: &str, to: &str| -> Result<(String, Vec<usize>, Vec<f32>), String> {
            t.iter()
                .find(|(k, _, _)| k == &format!("{name}.{from}"))
                .map(|(_, s, v)| (to.to_string(), s.clone(), v.clone()))
                .ok_or_else(|| format!("checkpoint has no tensor {name}.{from}"))
        };
        let tmp = vec![
            rename("weight_ih", "ih.weight")?,
            rename("bias_ih", "ih.bias")?,
            rename("weight_hh", "hh.weight")?,
            rename("bias_hh", "hh.bias")?,
        ];
        linear_import(&mut self.ih, "ih", &tmp, device)?;
        linear_import(&mut self.hh, "hh", &tmp, device)
    }
}

/// Differentiable forward kinematics on a fixed skeleton.
#[derive(Clone, Debug)]
pub struct Fk {
    parents: Vec<usize>,
    offsets: Vec<[f32; 3]>,
}

impl Fk {
    /// FK for a skeleton.
    pub fn new(s: &dfn::skeleton::Skeleton) -> Fk {
        Fk {
            parents: s.parents.iter().map(|&p| p.max(0) as usize).collect(),
            offsets: s.offsets.clone(),
        }
    }

    /// Joint count.
    pub fn joints(&self) -> usize {
        self.parents.len()
    }

    /// Normalise raw quaternions `[B, 4J]` -> `[B, J, 4]` unit quaternions.
    pub fn normalise(q: Tensor<2>, j: usize) -> Tensor<3> {
        let [b, _] = q.dims();
        let q = q.reshape([b, j, 4]);
        let n = (q.clone().powi_scalar(2).sum_dim(2) + 1e-8).sqrt();
        q / n
    }

    /// Positions `[B, 3J]` from unit quaternions `[B, J, 4]` (xyzw) and hips heights `[B, 1]`;
    /// the hips sit at `(0, height, 0)`.
    pub fn positions(&self, q: Tensor<3>, height: Tensor<2>) -> Tensor<2> {
        let [b, j, _] = q.dims();
        let device = q.device();
        let c = |k: usize| q.clone().narrow(2, k, 1);
        let (x, y, z, w) = (c(0), c(1), c(2), c(3));
        let two = 2.0;
        let m = Tensor::cat(
            vec![
                -(y.clone().powi_scalar(2) + z.clone().powi_scalar(2)) * two + 1.0,
                (x.clone() * y.clone() - z.clone() * w.clone()) * two,
                (x.clone() * z.clone() + y.clone() * w.clone()) * two,
                (x.clone() * y.clone() + z.clone() * w.clone()) * two,
                -(x.clone().powi_scalar(2) + z.clone().powi_scalar(2)) * two + 1.0,
                (y.clone() * z.clone() - x.clone() * w.clone()) * two,
                (x.clone() * z.clone() - y.clone() * w.clone()) * two,
                (y.clone() * z.clone() + x.clone() * w.clone()) * two,
                -(x.powi_scalar(2) + y.powi_scalar(2)) * two + 1.0,
            ],
            2,
        ); // [B, J, 9]
        let local: Vec<Tensor<3>> = (0..j)
            .map(|k| m.clone().narrow(1, k, 1).reshape([b, 3, 3]))
            .collect();
        let zeros = Tensor::<2>::zeros([b, 1], &device);
        let hips = Tensor::cat(vec![zeros.clone(), height, zeros], 1);
        let mut rot: Vec<Tensor<3>> = Vec::with_capacity(j);
        let mut pos: Vec<Tensor<2>> = Vec::with_capacity(j);
        rot.push(local[0].clone());
        pos.push(hips);
        for (k, lk) in local.iter().enumerate().skip(1) {
            let p = self.parents[k];
            let off = Tensor::<3>::from_data(
                TensorData::new(self.offsets[k].to_vec(), [1, 1, 3]),
                &device,
            );
            let d = (rot[p].clone() * off).sum_dim(2).reshape([b, 3]);
            pos.push(pos[p].clone() + d);
            rot.push(rot[p].clone().matmul(lk.clone()));
        }
        Tensor::cat(pos, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfn::skeleton::canonical;

    #[test]
    fn gru_and_mlp_match_the_runtime_kernels() {
        let device = Device::flex();
        let gru = Gru::new(5, 7, &device);
        let mlp = Mlp::new(5, &[9, 6], 4, &device);
        let mut t = Tensors::new();
        gru.export("g", &mut t);
        mlp.export("m", &mut t);
        // Lay the tensors out in one parameter vector as the runtime does.
        let mut params = Vec::new();
        let mut off = std::collections::HashMap::new();
        for (n, _, v) in &t {
            off.insert(n.clone(), params.len());
            params.extend_from_slice(v);
        }
        let cell = dfn::nn::GruCell {
            input: 5,
            hidden: 7,
            weight_ih: off["g.weight_ih"],
            weight_hh: off["g.weight_hh"],
            bias_ih: off["g.bias_ih"],
            bias_hh: off["g.bias_hh"],
            precision_ih: dfn::nn::Precision::F32,
            precision_hh: dfn::nn::Precision::F32,
        };
        let layers = (0..3)
            .map(|i| dfn::nn::Linear {
                input: [5, 9, 6][i],
                output: [9, 6, 4][i],
                weight: off[&format!("m.{i}.weight")],
                bias: off[&format!("m.{i}.bias")],
                precision: dfn::nn::Precision::F32,
            })
            .collect();
        let rmlp = dfn::nn::Mlp {
            layers,
            slope: dfn::nn::LEAKY_SLOPE,
        };
        let x: Vec<f32> = (0..5).map(|i| (i as f32 * 0.37).sin()).collect();
        let h: Vec<f32> = (0..7).map(|i| (i as f32 * 0.71).cos() * 0.5).collect();
        let mut ho = vec![0.0; 7];
        let mut sc = vec![0.0; cell.scratch_len(1)];
        cell.forward(&params, &x, &h, &mut ho, &mut sc);
        let bo = values(gru.forward(
            tensor2(x.clone(), [1, 5], &device),
            tensor2(h.clone(), [1, 7], &device),
        ));
        for (a, b) in ho.iter().zip(&bo) {
            assert!((a - b).abs() < 1e-5, "{ho:?} vs {bo:?}");
        }
        let mut y = vec![0.0; 4];
        let mut sc = vec![0.0; rmlp.scratch_len(1)];
        rmlp.forward(&params, &x, &mut y, &mut sc);
        let by = values(mlp.forward(tensor2(x, [1, 5], &device)));
        for (a, b) in y.iter().zip(&by) {
            assert!((a - b).abs() < 1e-5, "{y:?} vs {by:?}");
        }
    }

    #[test]
    fn fk_matches_the_runtime_fk() {
        use glam::{Quat, Vec3};
        let device = Device::flex();
        let s = canonical::skeleton();
        let j = s.len();
        let q: Vec<Quat> = (0..j)
            .map(|k| Quat::from_euler(glam::EulerRot::ZYX, 0.1 * k as f32, -0.05 * k as f32, 0.3))
            .collect();
        let mut p = vec![Vec3::ZERO; j];
        let mut r = vec![Quat::IDENTITY; j];
        dfn::skeleton::forward_kinematics(&s, &q, Vec3::new(0.0, 0.9, 0.0), &mut p, &mut r);
        let raw: Vec<f32> = q.iter().flat_map(|q| q.to_array()).collect();
        let fk = Fk::new(&s);
        let qt = Fk::normalise(tensor2(raw, [1, 4 * j], &device), j);
        let out = values(fk.positions(qt, tensor2(vec![0.9], [1, 1], &device)));
        for k in 0..j {
            for c in 0..3 {
                assert!((out[3 * k + c] - p[k][c]).abs() < 1e-5, "joint {k}");
            }
        }
    }
}
