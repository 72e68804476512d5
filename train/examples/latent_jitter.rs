//! Diagnosis: frame-to-frame change of the latent pose code z in data vs generated streams.
//!
//! `cargo run --release -p dfn-train --example latent_jitter -- MODEL.dfn`
//!
//! Prints, per dimension group (pose code, velocity code), the RMS of z_t - z_{t-1} in units of
//! the data's per-dimension z standard deviation, for the data (PoseEnc of every training frame)
//! and for 600-tick streams from every seed state at temperatures 1, 0.5 and 0.

use dfn::generator::step::{StepScratch, encode_pose, normalise};
use dfn::{Character, Model};
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::trainer::moments;
use std::sync::Arc;

fn rms_delta(zs: &[Vec<f32>], std: &[f64], range: std::ops::Range<usize>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for w in zs.windows(2) {
        for i in range.clone() {
            let d = (w[1][i] - w[0][i]) as f64 / std[i];
            s += d * d;
            n += 1;
        }
    }
    (s / n.max(1) as f64).sqrt()
}

fn main() -> Result<(), String> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "assets/models/cmu-mixed.dfn".into());
    let model = Arc::new(Model::load(&path).map_err(|e| e.to_string())?);
    let d = *model.dims();
    let zd = d.z();
    let data = load(&data_dir(), &DataOptions::default())?;
    let mut sc = StepScratch::new(&model);
    let mut clips_z: Vec<Vec<Vec<f32>>> = Vec::new();
    let fd = 3 * d.joints + 4;
    for c in data.clips.iter().filter(|c| !c.held_out) {
        let mut zs = Vec::new();
        for row in c.features.chunks_exact(fd) {
            let mut x = row.to_vec();
            normalise(&model, &mut x);
            let mut z = vec![0.0; zd];
            encode_pose(&model, &x, &mut z, &mut sc);
            zs.push(z);
        }
        clips_z.push(zs);
    }
    let flat: Vec<f32> = clips_z.iter().flatten().flatten().copied().collect();
    let std: Vec<f64> = moments(&flat, zd).1.iter().map(|&s| s as f64).collect();
    let pose = 0..d.z_pose;
    let vel = d.z_pose..zd;
    let (mut sp, mut sv, mut k) = (0.0, 0.0, 0.0);
    for zs in &clips_z {
        let w = (zs.len() - 1) as f64;
        sp += rms_delta(zs, &std, pose.clone()).powi(2) * w;
        sv += rms_delta(zs, &std, vel.clone()).powi(2) * w;
        k += w;
    }
    println!(
        "data       : dz/std pose {:.4}  vel {:.4}",
        (sp / k).sqrt(),
        (sv / k).sqrt()
    );
    for t in [1.0f32, 0.5, 0.0] {
        for (i, name) in model.seed_state_names().enumerate() {
            let options = dfn::CharacterOptions {
                start: dfn::Start::SeedState(i),
                rng_seed: 7,
                temperature: t,
                ..Default::default()
            };
            let mut c = Character::new(model.clone(), &options).map_err(|e| e.to_string())?;
            let mut zs = Vec::new();
            for _ in 0..600 {
                c.tick();
                zs.push(c.latent_z().to_vec());
            }
            println!(
                "T={t:.1} {name:8}: dz/std pose {:.4}  vel {:.4}",
                rms_delta(&zs, &std, pose.clone()),
                rms_delta(&zs, &std, vel.clone())
            );
        }
    }
    Ok(())
}
