//! Benchmark: the same generation step in burn (the trainer's backend, flex CPU, no autodiff)
//! and in the runtime, at batch 1 and 64, on the weights of `assets/models/dfn-control.dfn`.
//!
//! Timed per batch size, interleaved in blocks in one run (so load changes hit all three):
//! - burn: `Dynamics::generate_step` (prior_f, m_net, prior_s, z_net, the GRU stack), its
//!   outputs read back to the host each step (`values`: burn has really done the work);
//! - runtime: `generator::step::generate` (batch 1) / `generator::batch::generate_batch`
//!   (batch 64): the same networks plus the pose decoders (dec_quat, dec_vel), which burn's
//!   step does not run, so this ratio understates burn's cost a little;
//! - runtime tick: `Character::tick` / `Crowd::tick` with the foot lock off: the step plus the
//!   character's bookkeeping (root integration, FK, command tracking).
//!
//! Both sides get the same seed state, noise scales (the model's sampling), log-sigma clamp
//! (the manifest's) and control vector (velocity and turn commands, no style, so the runtime
//! runs no style-guidance pass); their first z is compared. Medians of steps after a warm-up.
//!
//! `cargo run --release -p dfn-train --example burn_step` (from the repository root)

use burn::prelude::*;
use dfn::generator::batch::{AsStepRow, BatchScratch, StepRow, generate_batch};
use dfn::generator::step::{self, StepScratch};
use dfn::model::{Dims, Dtype, ModelFile, Sampling};
use dfn::{Character, CharacterOptions, Control, Crowd, Model};
use dfn_train::config::TrainConfig;
use dfn_train::nets::{file_tensors, tensor2, values};
use dfn_train::stages::Dynamics;
use rand_core::SeedableRng;
use rand_pcg::Pcg32;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Untimed steps of each subject before the timed ones.
const WARMUP: usize = 20;
/// The command of every character: walk forward at 1.2 m/s, turning slowly; no style.
const CONTROL: Control = Control {
    style: None,
    velocity: Some([0.0, 1.2]),
    turn: Some(0.3),
};

/// One runtime row: a character's step arguments without the `Character`.
struct Row {
    h: Vec<f32>,
    rng: Pcg32,
    scale: Sampling,
    control: Vec<f32>,
    sc: StepScratch,
}

impl AsStepRow for Row {
    fn step_row(&mut self) -> StepRow<'_> {
        StepRow {
            h: &mut self.h,
            rng: &mut self.rng,
            scale: self.scale,
            control: &self.control,
            sc: &mut self.sc,
        }
    }
}

/// The burn side at one batch size: GRU state, a pool of noise, the control tensor.
struct Burn<'a> {
    dy: &'a Dynamics,
    h: Vec<Tensor<2>>,
    eps: Vec<(Tensor<2>, Tensor<2>)>,
    control: Tensor<2>,
    scale: [f32; 2],
    clamp: [f32; 2],
    i: usize,
}

impl Burn<'_> {
    /// One step: z and the top GRU layer (it depends on all else) read back, so burn did it all.
    fn step(&mut self) -> Vec<f32> {
        let (ef, es) = self.eps[self.i % self.eps.len()].clone();
        self.i += 1;
        let c = Some(&self.control);
        let (h, _f, _s, z) = self
            .dy
            .generate_step(&self.h, ef, es, self.scale, self.clamp, c);
        std::hint::black_box(values(h[h.len() - 1].clone()));
        self.h = h;
        values(z)
    }
}

/// `pool` noise draws for `b` rows, f's then s's, draw `k` of row `r` from the seed `k b + r`
/// (so draw 0 is what a runtime row with RNG seed `r` draws first).
fn noise(d: &Dims, b: usize, pool: usize, device: &Device) -> Vec<(Tensor<2>, Tensor<2>)> {
    let draw = |k: usize| {
        let (mut ef, mut es, mut e) = (Vec::new(), Vec::new(), vec![0.0; d.f + d.s]);
        for r in 0..b {
            dfn::generator::fill_normal(&mut Pcg32::seed_from_u64((k * b + r) as u64), &mut e);
            ef.extend_from_slice(&e[..d.f]);
            es.extend_from_slice(&e[d.f..]);
        }
        (tensor2(ef, [b, d.f], device), tensor2(es, [b, d.s], device))
    };
    (0..pool).map(draw).collect()
}

/// One runtime step of every row: the single-row step for one row, else the batched one.
fn runtime_step(model: &Model, rows: &mut [Row], pick: &[usize], bs: &mut BatchScratch) {
    if let [r] = rows {
        step::generate(model, &mut r.h, &mut r.sc, &mut r.rng, r.scale, &r.control);
    } else {
        assert!(generate_batch(model, rows, pick, bs));
    }
}

/// Median of the per-step times (microseconds) of each subject: `WARMUP` untimed steps each,
/// then `rounds` rounds of `block` timed steps of every subject in turn (the order rotates).
fn bench(mut subjects: [&mut dyn FnMut(); 3], rounds: usize, block: usize) -> Vec<f64> {
    for s in subjects.iter_mut() {
        (0..WARMUP).for_each(|_| s());
    }
    let n = subjects.len();
    let mut times = vec![Vec::with_capacity(rounds * block); n];
    for r in 0..rounds {
        for k in 0..n {
            let i = (r + k) % n;
            for _ in 0..block {
                let t = Instant::now();
                subjects[i]();
                times[i].push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    times
        .into_iter()
        .map(|mut t| {
            t.sort_by(f64::total_cmp);
            t[t.len() / 2]
        })
        .collect()
}

fn main() -> Result<(), String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .ok_or("no root")?;
    let model_path = root.join("assets/models/dfn-control.dfn");
    let c = TrainConfig::load(&root.join("train/configs/dfn-control.ron"))?;
    let file = ModelFile::load(&model_path).map_err(|e| e.to_string())?;
    let model = Arc::new(Model::load(&model_path).map_err(|e| e.to_string())?);
    let d = *model.dims();
    let spec = model.control().ok_or("the model takes no control")?;
    if c.dims.dims(d.joints, d.control) != d {
        return Err(format!("config dims {:?} != model dims {d:?}", c.dims));
    }
    let device = Device::flex();
    let mut dy = Dynamics::new(&c, d.control, &device);
    dy.import(&file_tensors(&file), &device)?;

    // The same inputs on both sides.
    let clamp = model.manifest().log_sigma_clamp;
    let scale = model.sampling();
    let seed = model.seed_state(0).ok_or("no seed state")?.to_vec();
    let mut cv = vec![0.0; d.control];
    dfn::generator::control::encode(spec, CONTROL.style, CONTROL.velocity, CONTROL.turn, &mut cv);
    let tensors = &file.manifest.tensors;
    let (bf16, n) = (
        tensors.iter().filter(|e| e.dtype == Dtype::Bf16).count(),
        tensors.len(),
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("{}: {d:?}", model_path.display());
    println!("{bf16} of {n} tensors stored as bf16; {cores} cores (burn may use them)");
    println!("sampling {scale:?}, log-sigma clamp {clamp:?}, control {cv:?}");
    println!("burn = Dynamics::generate_step (flex CPU, no autodiff), read back each step");
    println!("runtime = step::generate / generate_batch: the same networks + the pose decoders");
    println!("tick = Character::tick / Crowd::tick, foot lock off: runtime + character upkeep");

    for (b, rounds, block) in [(1usize, 20usize, 20usize), (64, 10, 10)] {
        // Every row starts at the seed state and takes the same control.
        let mut burn = Burn {
            dy: &dy,
            h: (0..d.h_layers)
                .map(|l| tensor2(seed[l * d.h..(l + 1) * d.h].repeat(b), [b, d.h], &device))
                .collect(),
            eps: noise(&d, b, 16, &device),
            control: tensor2(cv.repeat(b), [b, d.control], &device),
            scale: [scale.future, scale.current],
            clamp,
            i: 0,
        };
        let mut rows: Vec<Row> = (0..b as u64)
            .map(|k| Row {
                h: seed.clone(),
                rng: Pcg32::seed_from_u64(k),
                scale,
                control: cv.clone(),
                sc: StepScratch::new(&model),
            })
            .collect();
        let pick: Vec<usize> = (0..b).collect();
        let mut bs = BatchScratch::new(&model, b);
        let mut chars = (0..b as u64)
            .map(|k| {
                let options = CharacterOptions {
                    rng_seed: k,
                    foot_lock: false,
                    control: CONTROL,
                    ..Default::default()
                };
                Character::new(model.clone(), &options).map_err(|e| e.to_string())
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut crowd = Crowd::new(model.clone(), b).map_err(|e| e.to_string())?;

        // Check: the first step of both sides (same weights, noise and inputs) agrees.
        let zb = burn.step();
        runtime_step(&model, &mut rows, &pick, &mut bs);
        let zr = rows.iter().flat_map(|r| r.sc.z().to_vec());
        let diff = zb
            .iter()
            .zip(zr)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        let mut runtime = || runtime_step(&model, &mut rows, &pick, &mut bs);
        let mut burn_step = || drop(std::hint::black_box(burn.step()));
        let mut runtime_tick = || {
            if b == 1 {
                chars[0].tick();
            } else {
                crowd.tick(&mut chars).expect("crowd tick");
            }
        };
        let subjects: [&mut dyn FnMut(); 3] = [&mut burn_step, &mut runtime, &mut runtime_tick];
        let t = bench(subjects, rounds, block);
        let per = |us: f64| format!("{us:.1} us/step ({:.2} us/character)", us / b as f64);
        let (pb, pr, pt, n) = (per(t[0]), per(t[1]), per(t[2]), rounds * block);
        let (r, tk) = (t[0] / t[1], t[0] / t[2]);
        println!("batch {b:2}: burn {pb}, runtime {pr}: burn/runtime {r:.1}x");
        println!("          tick {pt}: burn/tick {tk:.1}x");
        println!("          (median of {n} steps each; first-step z differs by {diff:.1e})");
    }
    Ok(())
}
