//! The training loop: three stages, per-stage loss CSV, checkpoints and resume, export.

use crate::config::TrainConfig;
use crate::data::{self, DataOptions, Dataset};
use crate::export;
use crate::nets::{Tensors, tensor2, values};
use crate::stages::{DataConsts, Dynamics, PoseAe, Traj, gaussian, kl};
use burn::grad_clipping::GradientClippingConfig;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand_core::Rng;
use rand_pcg::Pcg32;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Training data laid out for sampling.
pub struct Prepared {
    /// The dataset.
    pub data: Dataset,
    /// Normalised features of every frame, `[N * F]`.
    pub feats: Vec<f32>,
    /// Quaternion targets, `[N * 4J]`.
    pub quats: Vec<f32>,
    /// `(start, len, class index)` of every training clip in the frame arrays.
    pub clips: Vec<(usize, usize, usize)>,
    /// Class names.
    pub classes: Vec<String>,
    /// Class sampling weights (sqrt of frames, normalised).
    pub class_weight: Vec<f64>,
}

impl Prepared {
    /// Lay out the training clips.
    pub fn new(data: Dataset) -> Prepared {
        let j = data.skeleton.len();
        let fd = 3 * j + 4;
        let mut feats = Vec::new();
        let mut quats = Vec::new();
        let mut clips = Vec::new();
        let mut classes: Vec<String> = Vec::new();
        let mut frames_per_class: Vec<usize> = Vec::new();
        for c in data.clips.iter().filter(|c| !c.held_out) {
            let ci = match classes.iter().position(|k| k == &c.class) {
                Some(i) => i,
                None => {
                    classes.push(c.class.clone());
                    frames_per_class.push(0);
                    classes.len() - 1
                }
            };
            frames_per_class[ci] += c.frames();
            let start = feats.len() / fd;
            for row in c.features.chunks_exact(fd) {
                for (i, v) in row.iter().enumerate() {
                    feats.push((v - data.mean[i]) / data.std[i]);
                }
            }
            quats.extend(c.quats.iter().flatten());
            clips.push((start, c.frames(), ci));
        }
        let w: Vec<f64> = frames_per_class
            .iter()
            .map(|&n| (n as f64).sqrt())
            .collect();
        let tot: f64 = w.iter().sum();
        Prepared {
            data,
            feats,
            quats,
            clips,
            classes,
            class_weight: w.iter().map(|x| x / tot).collect(),
        }
    }

    /// Draw classes with probability proportional to (frames of the class)^`exponent`:
    /// 0.5 is the default of [`new`](Self::new), 0 draws every class equally often, 1 draws
    /// windows uniformly over frames.
    pub fn set_class_balance(&mut self, exponent: f64) {
        let mut frames = vec![0usize; self.classes.len()];
        for c in &self.clips {
            frames[c.2] += c.1;
        }
        let w: Vec<f64> = frames.iter().map(|&n| (n as f64).powf(exponent)).collect();
        let tot: f64 = w.iter().sum();
        self.class_weight = w.iter().map(|x| x / tot).collect();
    }

    /// Frames in all training clips.
    pub fn frames(&self) -> usize {
        self.clips.iter().map(|c| c.1).sum()
    }

    /// A class-balanced random window start of length `len` (clips shorter are skipped).
    pub fn sample(&self, rng: &mut Pcg32, len: usize) -> usize {
        self.sample_with_end(rng, len).0
    }

    /// Like [`sample`](Self::sample), also returning the end (exclusive) of the clip.
    pub fn sample_with_end(&self, rng: &mut Pcg32, len: usize) -> (usize, usize) {
        loop {
            let u = uniform(rng);
            let mut acc = 0.0;
            let mut ci = self.classes.len() - 1;
            for (i, w) in self.class_weight.iter().enumerate() {
                acc += w;
                if u < acc {
                    ci = i;
                    break;
                }
            }
            let cands: Vec<&(usize, usize, usize)> = self
                .clips
                .iter()
                .filter(|c| c.2 == ci && c.1 >= len)
                .collect();
            let total: usize = cands.iter().map(|c| c.1 - len + 1).sum();
            if total == 0 {
                continue;
            }
            let mut k = (rng.next_u64() % total as u64) as usize;
            for c in cands {
                let n = c.1 - len + 1;
                if k < n {
                    return (c.0 + k, c.0 + c.1);
                }
                k -= n;
            }
        }
    }
}

fn uniform(rng: &mut Pcg32) -> f64 {
    (rng.next_u32() >> 8) as f64 / 16_777_216.0
}

fn normals(rng: &mut Pcg32, n: usize) -> Vec<f32> {
    let mut v = vec![0.0; n];
    dfn::generator::fill_normal(rng, &mut v);
    v
}

/// A CSV loss log.
struct Log {
    file: std::fs::File,
}

impl Log {
    fn new(path: &Path, header: &str, append: bool) -> Result<Log, String> {
        let exists = path.exists();
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(append)
            .write(true)
            .truncate(!append)
            .open(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if !append || !exists {
            writeln!(file, "{header}").map_err(|e| e.to_string())?;
        }
        Ok(Log { file })
    }
    fn row(&mut self, v: &[f64]) {
        let s: Vec<String> = v.iter().map(|x| format!("{x:.6}")).collect();
        let _ = writeln!(self.file, "{}", s.join(","));
    }
}

fn progress(stage: &str, step: usize, steps: usize, t0: Instant, loss: f64) {
    let el = t0.elapsed().as_secs_f64();
    let eta = el / (step as f64 + 1.0) * (steps - step - 1) as f64;
    eprint!(
        "\r[{stage}] {:>6}/{steps} {:>5.1}% loss {loss:>10.4}  {:>6.0}s elapsed, ~{eta:>5.0}s left   ",
        step + 1,
        100.0 * (step + 1) as f64 / steps as f64,
        el
    );
    if step + 1 == steps {
        eprintln!();
    }
}

/// Every 10th step and the last one: append the row (step, loss, terms...) to the stage's log
/// and print the progress line. The row is only computed then (it reads tensors back).
fn report(
    log: &mut Log,
    stage: &str,
    step: usize,
    steps: usize,
    t0: Instant,
    row: impl FnOnce() -> Vec<f64>,
) {
    if step.is_multiple_of(10) || step + 1 == steps {
        let r = row();
        log.row(&r);
        progress(stage, step, steps, t0, r[1]);
    }
}

/// Whether a mid-stage checkpoint is due after `step` (not at `end`, which writes its own).
fn checkpoint_due(c: &TrainConfig, step: usize, end: usize) -> bool {
    (step + 1).is_multiple_of(c.checkpoint_every) && step + 1 < end
}

/// Paths of a run.
pub struct Run {
    /// Work directory.
    pub dir: PathBuf,
}

impl Run {
    fn ckpt(&self, stage: &str) -> PathBuf {
        self.dir.join(format!("{stage}.ckpt"))
    }
}

/// Where a stage's checkpoint stands.
fn read_ckpt(path: &Path) -> Option<(usize, bool, Tensors)> {
    let f = dfn::model::ModelFile::load(path).ok()?;
    let notes = &f.manifest.provenance.notes;
    let step = notes
        .strip_prefix("step=")?
        .split(';')
        .next()?
        .parse()
        .ok()?;
    let done = notes.contains("done");
    Some((step, done, file_tensors(&f)))
}

/// Every tensor of a model file, by name.
fn file_tensors(f: &dfn::model::ModelFile) -> Tensors {
    f.manifest
        .tensors
        .iter()
        .map(|e| {
            let n: usize = e.shape.iter().product();
            (
                e.name.clone(),
                e.shape.clone(),
                f.data[e.offset..e.offset + n].to_vec(),
            )
        })
        .collect()
}

/// The tensors of the config's `init` model, if it names one.
fn init_tensors(c: &TrainConfig) -> Result<Option<Tensors>, String> {
    let Some(path) = &c.init else {
        return Ok(None);
    };
    let f =
        dfn::model::ModelFile::load(Path::new(path)).map_err(|e| format!("init {path}: {e}"))?;
    eprintln!("init: networks from {path}");
    Ok(Some(file_tensors(&f)))
}

fn write_ckpt(path: &Path, c: &TrainConfig, t: &Tensors, step: usize, done: bool) {
    let mut w = dfn::model::ModelWriter::new();
    for (n, s, v) in t {
        w.add(n, s, v.clone());
    }
    let dims = c.dims.dims(dfn::skeleton::canonical::NAMES.len());
    let mut man = dfn::fixture::manifest(dims, &[]);
    man.name = format!("checkpoint of {}", c.name);
    man.provenance.notes = format!("step={step}{}", if done { ";done" } else { "" });
    let tmp = path.with_extension("tmp");
    if w.write(&man, &tmp).is_ok() {
        let _ = std::fs::rename(&tmp, path);
    }
}

/// Train all stages (resuming from checkpoints in the work dir when `resume`) and export.
pub fn train(c: &TrainConfig, command: &str, resume: bool) -> Result<PathBuf, String> {
    let t_all = Instant::now();
    let run = Run {
        dir: PathBuf::from(&c.work_dir),
    };
    std::fs::create_dir_all(&run.dir).map_err(|e| format!("{}: {e}", run.dir.display()))?;
    let opt = DataOptions {
        families: c.families.clone(),
        classes: c.classes.clone(),
        hold_out_every: c.hold_out_every,
        max_clips: c.max_clips,
    };
    let data_dir = data::data_dir();
    let t0 = Instant::now();
    let ds = data::load(&data_dir, &opt)?;
    let mut p = Prepared::new(ds);
    if let Some(e) = c.class_balance {
        if !(0.0..=1.0).contains(&e) {
            return Err(format!("class_balance {e} must be within 0..=1"));
        }
        p.set_class_balance(e);
    }
    eprintln!(
        "data: {} training clips, {} frames ({:.1} min), classes {:?}, loaded in {:.1}s",
        p.clips.len(),
        p.frames(),
        p.frames() as f64 / 30.0 / 60.0,
        p.classes,
        t0.elapsed().as_secs_f64()
    );
    let device = Device::flex();
    // Weight initialisation draws from burn's generator: seed it for reproducible runs.
    device.seed(c.seed);
    let ad = device.clone().autodiff();
    let j = p.data.skeleton.len();
    let consts = |dev: &Device| DataConsts {
        fk: crate::nets::Fk::new(&p.data.skeleton),
        mean: tensor2(p.data.mean.clone(), [1, 3 * j + 4], dev),
        std: tensor2(p.data.std.clone(), [1, 3 * j + 4], dev),
        joints: j,
    };
    let mut rng = Pcg32::new(c.seed, 0xda7a);
    let init = init_tensors(c)?;
    let init = init.as_ref();

    // ---- Stage 1: pose auto-encoder.
    let ae_t = stage_ae(c, &p, &run, &ad, &consts(&ad), &mut rng, resume, init)?;
    let mut ae = PoseAe::new(c, j, &device);
    ae.import(&ae_t, &device)?;
    // ---- Latent frames of every training frame (frozen encoder).
    let z_all = encode_all(&ae, &p, &device, c);
    // ---- Stage 2: trajectory seq2seq.
    let tr_t = stage_traj(
        c,
        &p,
        &run,
        &ad,
        &consts(&ad),
        &ae_t,
        &z_all,
        &mut rng,
        resume,
        init,
    )?;
    let mut traj = Traj::new(c, &device);
    traj.enc.import("traj_enc", &tr_t, &device)?;
    let m_all = future_all(&traj, &p, &z_all, &device, c);
    // ---- Stage 3: dynamics.
    let dy_t = stage_dyn(c, &p, &run, &ad, &z_all, &m_all, &mut rng, resume, init)?;
    let mut all = ae_t.clone();
    all.extend(tr_t.into_iter().filter(|t| t.0.starts_with("traj_enc.")));
    all.extend(dy_t);
    let out = PathBuf::from(&c.out);
    let wall = t_all.elapsed().as_secs_f64();
    export::export(c, &p, &all, command, wall, &out)?;
    eprintln!("exported {} after {:.1} min", out.display(), wall / 60.0);
    Ok(out)
}

fn ae_batch(
    p: &Prepared,
    rng: &mut Pcg32,
    b: usize,
    j: usize,
    dev: &Device,
) -> (Tensor<2>, Tensor<3>) {
    let fd = 3 * j + 4;
    let mut x = Vec::with_capacity(b * fd);
    let mut q = Vec::with_capacity(b * 4 * j);
    for _ in 0..b {
        let f = p.sample(rng, 1);
        x.extend_from_slice(&p.feats[f * fd..(f + 1) * fd]);
        q.extend_from_slice(&p.quats[f * 4 * j..(f + 1) * 4 * j]);
    }
    (
        tensor2(x, [b, fd], dev),
        Tensor::from_data(TensorData::new(q, [b, j, 4]), dev),
    )
}

#[allow(clippy::too_many_arguments)]
fn stage_ae(
    c: &TrainConfig,
    p: &Prepared,
    run: &Run,
    ad: &Device,
    k: &DataConsts,
    rng: &mut Pcg32,
    resume: bool,
    init: Option<&Tensors>,
) -> Result<Tensors, String> {
    let j = k.joints;
    let mut model = PoseAe::new(c, j, ad);
    let mut start = 0;
    if resume && let Some((step, done, t)) = read_ckpt(&run.ckpt("ae")) {
        model.import(&t, ad)?;
        if done {
            eprintln!("[ae] done in checkpoint, skipping");
            return Ok(t);
        }
        start = step;
        eprintln!("[ae] resuming at step {step}");
    } else if let Some(t) = init {
        model.import(t, ad)?;
        if c.ae.steps == 0 {
            eprintln!("[ae] 0 steps: the init model's auto-encoder");
            let mut o = Tensors::new();
            model.export(&mut o);
            return Ok(o);
        }
    }
    let mut optim = AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(c.grad_clip)))
        .init();
    let mut log = Log::new(
        &run.dir.join("loss_ae.csv"),
        "step,loss,recon,quat",
        start > 0,
    )?;
    let t0 = Instant::now();
    let zp = c.dims.z_pose;
    let steps = c.ae.steps;
    for step in start..steps {
        let (x, q) = ae_batch(p, rng, c.ae.batch, j, ad);
        let z = model.enc.forward(x.clone());
        let (qh, xh) = model.decode(z, zp, k);
        let recon = (xh - x).powi_scalar(2).mean();
        let dot = (qh * q).sum_dim(2);
        let quat = (dot.powi_scalar(2).neg() + 1.0).mean();
        let loss = recon.clone() + quat.clone() * c.quat_weight;
        let lr = cosine_lr(c.ae.lr, step, steps);
        let lv = values(loss.clone())[0] as f64;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(lr, model, grads);
        report(&mut log, "ae", step, steps, t0, || {
            vec![
                step as f64,
                lv,
                values(recon)[0] as f64,
                values(quat)[0] as f64,
            ]
        });
        if checkpoint_due(c, step, steps) {
            let mut t = Tensors::new();
            model.export(&mut t);
            write_ckpt(&run.ckpt("ae"), c, &t, step + 1, false);
        }
    }
    let mut t = Tensors::new();
    model.export(&mut t);
    write_ckpt(&run.ckpt("ae"), c, &t, steps, true);
    Ok(t)
}

fn cosine_lr(base: f64, step: usize, steps: usize) -> f64 {
    let warm = (steps / 50).max(1);
    if step < warm {
        return base * (step + 1) as f64 / warm as f64;
    }
    let t = (step - warm) as f64 / (steps - warm).max(1) as f64;
    base * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * t).cos()))
}

/// z of every training frame (frozen encoder, inference).
fn encode_all(ae: &PoseAe, p: &Prepared, dev: &Device, c: &TrainConfig) -> Vec<f32> {
    let fd = p.feats.len() / p.frames().max(1);
    let n = p.frames();
    let zd = c.dims.z_pose + c.dims.z_vel;
    let mut out = Vec::with_capacity(n * zd);
    for chunk in p.feats.chunks(4096 * fd) {
        let b = chunk.len() / fd;
        out.extend(values(ae.enc.forward(tensor2(
            chunk.to_vec(),
            [b, fd],
            dev,
        ))));
    }
    out
}

/// m_t of every training frame: the frozen trajectory encoder over z_t .. z_{min(t+H, end)},
/// exactly as the runtime's priming computes it.
fn future_all(traj: &Traj, p: &Prepared, z: &[f32], dev: &Device, c: &TrainConfig) -> Vec<f32> {
    let zd = c.dims.z_pose + c.dims.z_vel;
    let hz = c.dims.horizon;
    let mut out = vec![0.0; p.frames() * c.dims.m];
    for &(start, len, _) in &p.clips {
        let mut zs = Vec::with_capacity(hz + 1);
        let mut masks = Vec::with_capacity(hz + 1);
        for k in 0..=hz {
            let mut v = Vec::with_capacity(len * zd);
            let mut m = Vec::with_capacity(len);
            for t in 0..len {
                let f = start + (t + k).min(len - 1);
                v.extend_from_slice(&z[f * zd..(f + 1) * zd]);
                m.push(if t + k < len { 1.0 } else { 0.0 });
            }
            zs.push(tensor2(v, [len, zd], dev));
            masks.push(tensor2(m, [len, 1], dev));
        }
        let m = values(traj.encode(&zs, Some(&masks)));
        out[start * c.dims.m..(start + len) * c.dims.m].copy_from_slice(&m);
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn stage_traj(
    c: &TrainConfig,
    p: &Prepared,
    run: &Run,
    ad: &Device,
    k: &DataConsts,
    ae_t: &Tensors,
    z_all: &[f32],
    rng: &mut Pcg32,
    resume: bool,
    init: Option<&Tensors>,
) -> Result<Tensors, String> {
    let mut model = Traj::new(c, ad);
    let mut ae = PoseAe::new(c, k.joints, ad);
    ae.import(ae_t, ad)?;
    let ae = ae.no_grad();
    let mut start = 0;
    let export = |m: &Traj| {
        let mut t = Tensors::new();
        let v = m;
        v.enc.export("traj_enc", &mut t);
        v.dec.export("traj_dec", &mut t);
        let mut o = Tensors::new();
        crate::nets::Mlp {
            layers: vec![v.out.clone()],
        }
        .export("traj_out", &mut o);
        t.extend(o);
        t
    };
    if resume && let Some((step, done, t)) = read_ckpt(&run.ckpt("traj")) {
        model.enc.import("traj_enc", &t, ad)?;
        model.import_decoder(&t, ad)?;
        if done {
            eprintln!("[traj] done in checkpoint, skipping");
            return Ok(t);
        }
        start = step;
        eprintln!("[traj] resuming at step {step}");
    } else if let Some(t) = init {
        model.enc.import("traj_enc", t, ad)?;
        if c.traj.steps == 0 {
            // An exported model holds only the encoder, the one part used downstream.
            eprintln!("[traj] 0 steps: the init model's trajectory encoder");
            let mut o = Tensors::new();
            model.enc.export("traj_enc", &mut o);
            return Ok(o);
        }
        model.import_decoder(t, ad)?;
    }
    let zd = c.dims.z_pose + c.dims.z_vel;
    let (zmean, zstd) = moments(z_all, zd);
    let zstd_t = tensor2(zstd.clone(), [1, zd], ad);
    let hz = c.dims.horizon;
    let j = k.joints;
    let fd = 3 * j + 4;
    let mut optim = AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(c.grad_clip)))
        .init();
    let mut log = Log::new(
        &run.dir.join("loss_traj.csv"),
        "step,loss,latent,smooth",
        start > 0,
    )?;
    let _ = zmean;
    let t0 = Instant::now();
    let steps = c.traj.steps;
    let b = c.traj.batch;
    for step in start..steps {
        let starts: Vec<usize> = (0..b).map(|_| p.sample(rng, hz + 1)).collect();
        let zs: Vec<Tensor<2>> = (0..=hz)
            .map(|kk| {
                let v: Vec<f32> = starts
                    .iter()
                    .flat_map(|&s| z_all[(s + kk) * zd..(s + kk + 1) * zd].iter().copied())
                    .collect();
                tensor2(v, [b, zd], ad)
            })
            .collect();
        // Data positions (normalised feature units) of frames t .. t+H.
        let pos: Vec<Tensor<2>> = (0..=hz)
            .map(|kk| {
                let v: Vec<f32> = starts
                    .iter()
                    .flat_map(|&s| {
                        p.feats[(s + kk) * fd..(s + kk) * fd + 3 * j]
                            .iter()
                            .copied()
                    })
                    .collect();
                tensor2(v, [b, 3 * j], ad)
            })
            .collect();
        let m = model.encode(&zs, None);
        let dec = model.decode(zs[0].clone(), m, hz);
        let mut latent = Tensor::<1>::zeros([1], ad);
        let mut smooth = Tensor::<1>::zeros([1], ad);
        let (_, x0) = ae.decode(zs[0].clone(), c.dims.z_pose, k);
        let mut prev = x0.narrow(1, 0, 3 * j);
        for (kk, zh) in dec.iter().enumerate() {
            latent = latent
                + ((zh.clone() - zs[kk + 1].clone()) / zstd_t.clone())
                    .powi_scalar(2)
                    .mean();
            let (_, xh) = ae.decode(zh.clone(), c.dims.z_pose, k);
            let ph = xh.narrow(1, 0, 3 * j);
            let vh = ph.clone() - prev;
            let vd = pos[kk + 1].clone() - pos[kk].clone();
            smooth = smooth + (vh - vd).powi_scalar(2).mean();
            prev = ph;
        }
        let latent = latent / hz as f32;
        let smooth = smooth / hz as f32;
        let loss = latent.clone() + smooth.clone() * c.smooth_weight;
        let lv = values(loss.clone())[0] as f64;
        let lr = cosine_lr(c.traj.lr, step, steps);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(lr, model, grads);
        report(&mut log, "traj", step, steps, t0, || {
            vec![
                step as f64,
                lv,
                values(latent)[0] as f64,
                values(smooth)[0] as f64,
            ]
        });
        if checkpoint_due(c, step, steps) {
            write_ckpt(&run.ckpt("traj"), c, &export(&model), step + 1, false);
        }
    }
    let t = export(&model);
    write_ckpt(&run.ckpt("traj"), c, &t, steps, true);
    Ok(t)
}

/// Per-dimension mean and std (floored at 1e-3) of row-major data.
pub fn moments(v: &[f32], d: usize) -> (Vec<f32>, Vec<f32>) {
    let n = (v.len() / d).max(1) as f64;
    let mut s = vec![0f64; d];
    let mut q = vec![0f64; d];
    for row in v.chunks_exact(d) {
        for i in 0..d {
            s[i] += row[i] as f64;
            q[i] += (row[i] as f64).powi(2);
        }
    }
    let mean: Vec<f32> = s.iter().map(|x| (x / n) as f32).collect();
    (mean, std_of_sums(&s, &q, n, 1e-3))
}

/// Per-dimension std from sums `s` and sums of squares `q` over `n` samples, floored at `floor`.
fn std_of_sums(s: &[f64], q: &[f64], n: f64, floor: f32) -> Vec<f32> {
    q.iter()
        .zip(s)
        .map(|(q, s)| ((q / n - (s / n).powi(2)).max(0.0).sqrt() as f32).max(floor))
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn stage_dyn(
    c: &TrainConfig,
    p: &Prepared,
    run: &Run,
    ad: &Device,
    z_all: &[f32],
    m_all: &[f32],
    rng: &mut Pcg32,
    resume: bool,
    init: Option<&Tensors>,
) -> Result<Tensors, String> {
    let d = &c.dims;
    let dc = &c.dynamics;
    let mut model = Dynamics::new(c, ad);
    let mut start = 0;
    if resume && let Some((step, done, t)) = read_ckpt(&run.ckpt("dyn")) {
        model.import(&t, ad)?;
        if done {
            eprintln!("[dyn] done in checkpoint, skipping");
            return Ok(t);
        }
        start = step;
        eprintln!("[dyn] resuming at step {step}");
    } else if let Some(t) = init {
        model.import(t, ad)?;
        if dc.stage.steps == 0 {
            eprintln!("[dyn] 0 steps: the init model's dynamics");
            let mut o = Tensors::new();
            model.export(&mut o);
            return Ok(o);
        }
        eprintln!("[dyn] fine-tuning the init model's dynamics");
    }
    let zd = d.z_pose + d.z_vel;
    let (_, zstd) = moments(z_all, zd);
    let (_, mstd) = moments(m_all, d.m);
    let zw = tensor2(
        zstd.iter().map(|s| 1.0 / (s * dc.z_sigma)).collect(),
        [1, zd],
        ad,
    );
    let mw = tensor2(
        mstd.iter().map(|s| 1.0 / (s * dc.m_sigma)).collect(),
        [1, d.m],
        ad,
    );
    let dzw = dc.dz_sigma.map(|sig| {
        let dstd = delta_std(z_all, zd, &p.clips);
        tensor2(dstd.iter().map(|s| 1.0 / (s * sig)).collect(), [1, zd], ad)
    });
    let mut optim = AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(c.grad_clip)))
        .init();
    let mut log = Log::new(
        &run.dir.join("loss_dyn.csv"),
        "step,loss,nll_z,nll_m,kl_s,kl_f,td,beta,nll_dz,nll_prior,nll_rollout",
        start > 0,
    )?;
    let t0 = Instant::now();
    let steps = dc.stage.steps;
    let stop = dc.stop_after.unwrap_or(steps).min(steps);
    let b = dc.stage.batch;
    let tw = dc.window;
    let clamp = c.log_sigma_clamp;
    let fb_s = dc.free_bits * d.s as f32;
    let fb_f = dc.free_bits * d.f as f32;
    // Stateful truncated BPTT: each batch row walks through its clip window after window,
    // carrying the GRU state (detached) across windows, so the model sees the long-run state
    // distribution it meets when streaming; a row whose clip runs out restarts at a random
    // window from a zero state (the priming regime).
    // Runs are capped at 8 windows so long clips do not hold rows (class balance).
    let mut cursor: Vec<(usize, usize, usize)> = (0..b)
        .map(|_| {
            let (s0, e) = p.sample_with_end(rng, tw);
            (s0, e, 0)
        })
        .collect();
    let mut carry: Vec<Vec<f32>> = vec![vec![0.0; b * d.h]; d.h_layers];
    for step in start..stop {
        let starts: Vec<usize> = cursor.iter().map(|c| c.0).collect();
        let gather = |src: &[f32], w: usize, t: usize| -> Tensor<2> {
            let v: Vec<f32> = starts
                .iter()
                .flat_map(|&s| src[(s + t) * w..(s + t + 1) * w].iter().copied())
                .collect();
            tensor2(v, [b, w], ad)
        };
        let mut h: Vec<Tensor<2>> = carry
            .iter()
            .map(|v| tensor2(v.clone(), [b, d.h], ad))
            .collect();
        let mut nll_z = Tensor::<1>::zeros([1], ad);
        let mut nll_m = Tensor::<1>::zeros([1], ad);
        let mut nll_dz = Tensor::<1>::zeros([1], ad);
        let mut nll_p = Tensor::<1>::zeros([1], ad);
        let mut prev_z: Option<(Tensor<2>, Tensor<2>)> = None;
        let mut kl_s_sum = Tensor::<1>::zeros([1], ad);
        let mut kl_f_sum = Tensor::<1>::zeros([1], ad);
        let mut kl_s_raw = 0.0f64;
        let mut kl_f_raw = 0.0f64;
        let mut hs: Vec<Tensor<2>> = Vec::with_capacity(tw);
        let mut ss: Vec<Tensor<2>> = Vec::with_capacity(tw);
        let mut qs_stats: Vec<(Tensor<2>, Tensor<2>)> = Vec::with_capacity(tw);
        let rollout = dc
            .prior_rollout
            .filter(|&(_, k)| k > 0 && k <= tw)
            .map(|(w, k)| (w, k, (rng.next_u32() as usize) % (tw - k + 1)));
        let mut h_t0: Option<Vec<Tensor<2>>> = None;
        for t in 0..tw {
            if rollout.is_some_and(|r| r.2 == t) {
                h_t0 = Some(h.clone());
            }
            let z = gather(z_all, zd, t);
            let m = gather(m_all, d.m, t);
            let ht = h[d.h_layers - 1].clone();
            let (mpf, lpf) = gaussian(model.prior_f.forward(ht.clone()), clamp);
            let (mqf, lqf) = gaussian(
                model
                    .post_f
                    .forward(Tensor::cat(vec![ht.clone(), m.clone()], 1)),
                clamp,
            );
            let ef = tensor2(normals(rng, b * d.f), [b, d.f], ad);
            let f = mqf.clone() + lqf.clone().exp() * ef;
            let mh = model
                .m_net
                .forward(Tensor::cat(vec![f.clone(), ht.clone()], 1));
            nll_m = nll_m
                + ((mh - m.clone()) * mw.clone())
                    .powi_scalar(2)
                    .sum_dim(1)
                    .mean()
                    * 0.5;
            if dc.prior_path.is_some() {
                // The runtime's generation path from the same h, on the priors' own samples.
                let ef = tensor2(normals(rng, b * d.f), [b, d.f], ad);
                let fp = mpf.clone() + lpf.clone().exp() * ef;
                let mp = model.m_net.forward(Tensor::cat(vec![fp, ht.clone()], 1));
                let (mps, lps) = gaussian(
                    model
                        .prior_s
                        .forward(Tensor::cat(vec![ht.clone(), mp.clone()], 1)),
                    clamp,
                );
                let es = tensor2(normals(rng, b * d.s), [b, d.s], ad);
                let sp = mps + lps.exp() * es;
                let zp = model.z_net.forward(Tensor::cat(vec![sp, ht.clone()], 1));
                nll_p = nll_p
                    + ((mp - m.clone()) * mw.clone())
                        .powi_scalar(2)
                        .sum_dim(1)
                        .mean()
                        * 0.5
                    + ((zp - z.clone()) * zw.clone())
                        .powi_scalar(2)
                        .sum_dim(1)
                        .mean()
                        * 0.5;
            }
            let (mps, lps) = gaussian(
                model
                    .prior_s
                    .forward(Tensor::cat(vec![ht.clone(), m.clone()], 1)),
                clamp,
            );
            let (mqs, lqs) = gaussian(
                model
                    .post_s
                    .forward(Tensor::cat(vec![ht.clone(), z.clone(), m], 1)),
                clamp,
            );
            let es = tensor2(normals(rng, b * d.s), [b, d.s], ad);
            let s = mqs.clone() + lqs.clone().exp() * es;
            let zh = model
                .z_net
                .forward(Tensor::cat(vec![s.clone(), ht.clone()], 1));
            nll_z = nll_z
                + ((zh.clone() - z.clone()) * zw.clone())
                    .powi_scalar(2)
                    .sum_dim(1)
                    .mean()
                    * 0.5;
            if let Some(w) = &dzw {
                if let Some((zh0, z0)) = prev_z.take() {
                    let e = (zh.clone() - zh0) - (z.clone() - z0);
                    nll_dz = nll_dz + (e * w.clone()).powi_scalar(2).sum_dim(1).mean() * 0.5;
                }
                prev_z = Some((zh, z));
            }
            let ks = kl(mqs.clone(), lqs.clone(), mps, lps).mean();
            let kf = kl(mqf, lqf, mpf, lpf).mean();
            kl_s_raw += values(ks.clone())[0] as f64;
            kl_f_raw += values(kf.clone())[0] as f64;
            kl_s_sum = kl_s_sum + ks.clamp_min(fb_s);
            kl_f_sum = kl_f_sum + kf.clamp_min(fb_f);
            hs.push(ht);
            ss.push(s.clone());
            qs_stats.push((mqs, lqs));
            h = model.step_gru(&h, Tensor::cat(vec![s, f], 1));
        }
        for (l, hl) in h.iter().enumerate() {
            carry[l] = values(hl.clone());
        }
        // Prior rollout from the state at t0: the generation path on its own samples.
        let mut nll_r = Tensor::<1>::zeros([1], ad);
        if let (Some((_, k, t0)), Some(mut hr)) = (rollout, h_t0) {
            for step_k in 0..k {
                let ef = tensor2(normals(rng, b * d.f), [b, d.f], ad);
                let es = tensor2(normals(rng, b * d.s), [b, d.s], ad);
                let (h2, _, _, zr) = model.generate_step(&hr, ef, es, 1.0, clamp);
                nll_r = nll_r
                    + ((zr - gather(z_all, zd, t0 + step_k)) * zw.clone())
                        .powi_scalar(2)
                        .sum_dim(1)
                        .mean()
                        * (0.5 / k as f32);
                hr = h2;
            }
        }
        for (i, c) in cursor.iter_mut().enumerate() {
            if c.0 + 2 * tw <= c.1 && c.2 < 7 {
                c.0 += tw;
                c.2 += 1;
            } else {
                let (s0, e) = p.sample_with_end(rng, tw);
                *c = (s0, e, 0);
                for l in carry.iter_mut() {
                    l[i * d.h..(i + 1) * d.h].fill(0.0);
                }
            }
        }
        // TD terms (TD-VAE style) on pairs (t1, t1 + dt), all t1 batched together.
        let dt = 1 + (rng.next_u32() as usize) % dc.td_max_skip.max(1);
        let n = tw - dt;
        let cat_t = |v: &[Tensor<2>], off: usize| -> Tensor<2> {
            Tensor::cat((0..n).map(|t| v[t + off].clone()).collect(), 0)
        };
        let s2 = cat_t(&ss, dt);
        let (h1, h2) = (cat_t(&hs, 0), cat_t(&hs, dt));
        let (mq1, lq1) = (
            Tensor::cat((0..n).map(|t| qs_stats[t].0.clone()).collect(), 0),
            Tensor::cat((0..n).map(|t| qs_stats[t].1.clone()).collect(), 0),
        );
        let (mtd, ltd) = gaussian(
            model.td_q.forward(Tensor::cat(vec![s2.clone(), h1, h2], 1)),
            clamp,
        );
        let e = tensor2(normals(rng, n * b * d.s), [n * b, d.s], ad);
        let s1 = mtd.clone() + ltd.clone().exp() * e;
        let td_kl = kl(mtd, ltd, mq1, lq1).mean();
        let dtt = Tensor::<2>::ones([n * b, 1], ad) * (dt as f32 / dc.td_max_skip.max(1) as f32);
        let (mk, lk) = gaussian(model.td_skip.forward(Tensor::cat(vec![s1, dtt], 1)), clamp);
        let td_nll = (((s2 - mk) / lk.clone().exp()).powi_scalar(2) * 0.5 + lk)
            .sum_dim(1)
            .mean();
        let td = td_kl + td_nll;
        let beta = ((step + 1) as f32 / dc.kl_warmup.max(1) as f32).min(1.0);
        let tf = tw as f32;
        let loss = (nll_z.clone() + nll_m.clone() + nll_dz.clone()) / tf
            + (kl_s_sum + kl_f_sum) * (beta / tf)
            + td.clone() * dc.td_weight
            + nll_p.clone() * (dc.prior_path.unwrap_or(0.0) / tf)
            + nll_r.clone() * rollout.map_or(0.0, |r| r.0);
        let lv = values(loss.clone())[0] as f64;
        let lr = cosine_lr(dc.stage.lr, step, steps);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(lr, model, grads);
        report(&mut log, "dyn", step, steps, t0, || {
            vec![
                step as f64,
                lv,
                values(nll_z)[0] as f64 / tf as f64,
                values(nll_m)[0] as f64 / tf as f64,
                kl_s_raw / tf as f64,
                kl_f_raw / tf as f64,
                values(td)[0] as f64,
                beta as f64,
                values(nll_dz)[0] as f64 / tf as f64,
                values(nll_p)[0] as f64 / tf as f64,
                values(nll_r)[0] as f64,
            ]
        });
        if checkpoint_due(c, step, stop) {
            let mut t = Tensors::new();
            model.export(&mut t);
            write_ckpt(&run.ckpt("dyn"), c, &t, step + 1, false);
        }
    }
    let mut t = Tensors::new();
    model.export(&mut t);
    write_ckpt(&run.ckpt("dyn"), c, &t, stop, stop == steps);
    Ok(t)
}

/// Per-dimension std of `z_t - z_{t-1}` within the training clips (`clips` as in
/// [`Prepared::clips`]), floored at 1e-4.
pub fn delta_std(z_all: &[f32], d: usize, clips: &[(usize, usize, usize)]) -> Vec<f32> {
    let mut s = vec![0.0f64; d];
    let mut q = vec![0.0f64; d];
    let mut n = 0.0f64;
    for &(start, len, _) in clips {
        for t in start + 1..start + len {
            for i in 0..d {
                let v = (z_all[t * d + i] - z_all[(t - 1) * d + i]) as f64;
                s[i] += v;
                q[i] += v * v;
            }
            n += 1.0;
        }
    }
    std_of_sums(&s, &q, n.max(1.0), 1e-4)
}

/// First and last logged losses of a stage's CSV (for smoke tests and docs).
pub fn loss_trend(path: &Path) -> Option<(f64, f64)> {
    let t = std::fs::read_to_string(path).ok()?;
    let rows: Vec<f64> = t
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(1)?.parse().ok())
        .collect();
    let k = (rows.len() / 5).max(1);
    let first = rows.iter().take(k).sum::<f64>() / k.min(rows.len()).max(1) as f64;
    let last = rows.iter().rev().take(k).sum::<f64>() / k.min(rows.len()).max(1) as f64;
    Some((first, last))
}

#[cfg(test)]
mod tests {
    use super::delta_std;

    #[test]
    fn delta_std_stays_within_clips() {
        // Two clips of a 1-d latent: 0,1,2 (steps of 1) and 10,10,10 (no steps). The jump from
        // 2 to 10 across the clip boundary must not count.
        let z = [0.0, 1.0, 2.0, 10.0, 10.0, 10.0];
        let clips = [(0, 3, 0), (3, 3, 0)];
        // Differences 1, 1, 0, 0: mean 0.5, std 0.5.
        let s = delta_std(&z, 1, &clips);
        assert!((s[0] - 0.5).abs() < 1e-6, "{s:?}");
        // A constant latent has its std floored instead of 0 (it divides a loss weight).
        assert_eq!(delta_std(&[3.0; 4], 1, &[(0, 4, 0)]), vec![1e-4]);
    }
}
