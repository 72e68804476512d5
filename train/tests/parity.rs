//! Parity: the trainer's generation path and the runtime's, on the same exported weights and
//! the same noise, agree within 1e-4 per output over 100 ticks.

use burn::prelude::*;
use dfn::fixture;
use dfn_train::config::TrainConfig;
use dfn_train::nets::{Fk, Tensors, tensor2, values};
use dfn_train::stages::{Dynamics, PoseAe, Traj};
use rand_core::SeedableRng;
use std::sync::Arc;

fn config() -> TrainConfig {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/smoke.ron")).unwrap();
    let mut c = TrainConfig::from_ron(&text).unwrap();
    // Small widths keep the test fast; the code path is the same at full size.
    c.dims.h = 24;
    c.dims.m = 12;
    c.hidden.post_f = vec![32];
    c.hidden.pose_enc = vec![32];
    c.hidden.dec_quat = vec![32];
    c
}

#[test]
fn trainer_and_runtime_agree_over_100_ticks() {
    let c = config();
    let device = Device::flex();
    device.seed(7);
    let j = 24;
    let ae = PoseAe::new(&c, j, &device);
    let traj = Traj::new(&c, &device);
    let dy = Dynamics::new(&c, 0, &device);
    let mut t = Tensors::new();
    ae.export(&mut t);
    traj.enc.export("traj_enc", &mut t);
    dy.export(&mut t);
    // Normalisation and seed state: any finite values.
    let d = &c.dims;
    let dims = d.dims(j, 0);
    let mut w = dfn::model::ModelWriter::new();
    for (n, s, v) in &t {
        w.add(n, s, v.clone());
    }
    let mean: Vec<f32> = (0..3 * j + 4)
        .map(|i| (i as f32 * 0.1).sin() * 0.3)
        .collect();
    let std: Vec<f32> = (0..3 * j + 4)
        .map(|i| 0.05 + (i % 7) as f32 * 0.01)
        .collect();
    w.add("norm.mean", &[3 * j + 4], mean.clone());
    w.add("norm.std", &[3 * j + 4], std.clone());
    let seed: Vec<f32> = (0..d.h_layers * d.h)
        .map(|i| (i as f32 * 0.37).cos() * 0.4)
        .collect();
    w.add("seed.walk", &[d.h_layers, d.h], seed.clone());
    let mut man = fixture::manifest(dims, &["walk"]);
    man.log_sigma_clamp = c.log_sigma_clamp;
    let model = Arc::new(dfn::Model::from_bytes(&w.to_bytes(&man)).unwrap());

    let rng_seed = 99;
    // The parity is the networks': the foot lock (a post-process that bends the legs of the
    // displayed pose) stays off.
    let options = dfn::CharacterOptions {
        rng_seed,
        foot_lock: false,
        ..Default::default()
    };
    let mut ch = dfn::Character::new(model.clone(), &options).unwrap();
    let mut rng = rand_pcg::Pcg32::seed_from_u64(rng_seed);
    let mut h: Vec<Tensor<2>> = (0..d.h_layers)
        .map(|l| tensor2(seed[l * d.h..(l + 1) * d.h].to_vec(), [1, d.h], &device))
        .collect();
    let _ = Fk::new(model.skeleton());
    let mut worst = 0.0f32;
    for tick in 0..100 {
        if tick > 0 {
            ch.tick();
        }
        let mut eps = vec![0.0; d.f + d.s];
        dfn::generator::fill_normal(&mut rng, &mut eps);
        let (h2, _f, _s, z) = dy.generate_step(
            &h,
            tensor2(eps[..d.f].to_vec(), [1, d.f], &device),
            tensor2(eps[d.f..].to_vec(), [1, d.s], &device),
            [1.0, 1.0],
            c.log_sigma_clamp,
            None,
        );
        h = h2;
        let zv = values(z.clone());
        let q = values(Fk::normalise(
            ae.dec_quat.forward(z.clone().narrow(1, 0, d.z_pose)),
            j,
        ));
        let root = values(ae.dec_vel.forward(z.narrow(1, d.z_pose, d.z_vel)));
        let height = root[3] * std[3 * j + 3] + mean[3 * j + 3];
        for (a, b) in zv.iter().zip(ch.latent_z()) {
            worst = worst.max((a - b).abs());
        }
        for (k, tr) in ch.pose().iter().enumerate() {
            for i in 0..4 {
                worst = worst.max((tr.rotation[i] - q[4 * k + i]).abs());
            }
        }
        worst = worst.max((ch.pose()[0].translation[1] - height).abs());
        let hv: Vec<f32> = h.iter().flat_map(|x| values(x.clone())).collect();
        for (a, b) in hv.iter().zip(ch.gru_state()) {
            worst = worst.max((a - b).abs());
        }
        assert!(worst < 1e-4, "tick {tick}: max difference {worst}");
    }
    eprintln!("parity: max abs difference over 100 ticks = {worst:e}");
}

/// The conditioned path (docs/control.md): the future prior takes `[h, c]`; the runtime's
/// generation step and the trainer's agree for a control vector with every group given, one
/// with some groups dropped, and none.
#[test]
fn conditioned_generation_agrees_over_100_ticks() {
    let c = config();
    let device = Device::flex();
    device.seed(11);
    let j = 24;
    let spec = fixture::control_spec();
    let nc = spec.len();
    let ae = PoseAe::new(&c, j, &device);
    let traj = Traj::new(&c, &device);
    let dy = Dynamics::new(&c, nc, &device);
    let mut t = Tensors::new();
    ae.export(&mut t);
    traj.enc.export("traj_enc", &mut t);
    dy.export(&mut t);
    let d = &c.dims;
    let mut w = dfn::model::ModelWriter::new();
    for (n, s, v) in &t {
        w.add(n, s, v.clone());
    }
    w.add("norm.mean", &[3 * j + 4], vec![0.0; 3 * j + 4]);
    w.add("norm.std", &[3 * j + 4], vec![0.1; 3 * j + 4]);
    let seed: Vec<f32> = (0..d.h_layers * d.h)
        .map(|i| (i as f32 * 0.23).sin() * 0.4)
        .collect();
    w.add("seed.walk", &[d.h_layers, d.h], seed.clone());
    let mut man = fixture::manifest(d.dims(j, nc), &["walk"]);
    man.control = Some(spec.clone());
    man.log_sigma_clamp = c.log_sigma_clamp;
    let model = dfn::Model::from_bytes(&w.to_bytes(&man)).unwrap();
    let commands = [
        dfn::Control {
            style: Some(1),
            velocity: Some([0.2, 1.3]),
            turn: Some(-0.4),
        },
        dfn::Control {
            velocity: Some([0.0, 0.9]),
            ..Default::default()
        },
        dfn::Control::NONE,
    ];
    for dfn::Control {
        style,
        velocity,
        turn,
    } in commands
    {
        let mut cv = vec![0.0; nc];
        dfn::generator::control::encode(&spec, style, velocity, turn, &mut cv);
        let ct = tensor2(cv.clone(), [1, nc], &device);
        let mut sc = dfn::generator::step::StepScratch::new(&model);
        let mut hr = seed.clone();
        let mut rng = rand_pcg::Pcg32::seed_from_u64(5);
        let mut rng_t = rand_pcg::Pcg32::seed_from_u64(5);
        let mut h: Vec<Tensor<2>> = (0..d.h_layers)
            .map(|l| tensor2(seed[l * d.h..(l + 1) * d.h].to_vec(), [1, d.h], &device))
            .collect();
        let mut worst = 0.0f32;
        for tick in 0..100 {
            dfn::generator::step::generate(
                &model,
                &mut hr,
                &mut sc,
                &mut rng,
                dfn::model::Sampling::PRIOR,
                &cv,
            );
            let mut eps = vec![0.0; d.f + d.s];
            dfn::generator::fill_normal(&mut rng_t, &mut eps);
            let (h2, _f, _s, z) = dy.generate_step(
                &h,
                tensor2(eps[..d.f].to_vec(), [1, d.f], &device),
                tensor2(eps[d.f..].to_vec(), [1, d.s], &device),
                [1.0, 1.0],
                c.log_sigma_clamp,
                Some(&ct),
            );
            h = h2;
            for (a, b) in values(z).iter().zip(sc.z()) {
                worst = worst.max((a - b).abs());
            }
            let hv: Vec<f32> = h.iter().flat_map(|x| values(x.clone())).collect();
            for (a, b) in hv.iter().zip(&hr) {
                worst = worst.max((a - b).abs());
            }
            assert!(
                worst < 1e-4,
                "{style:?} {velocity:?} {turn:?} tick {tick}: {worst}"
            );
        }
        eprintln!(
            "conditioned parity {style:?} {velocity:?} {turn:?}: max abs difference {worst:e}"
        );
    }
}
