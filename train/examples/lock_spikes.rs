//! Diagnosis: joint-speed spikes the foot lock adds. Runs every seed state with the lock on and
//! off on the same RNG seeds (the latent streams are identical; only legs and root differ) and
//! prints each tick where the locked stream exceeds the evaluation's joint-speed limit and the
//! raw one does not: the joint, its speed, and the feet's pin states around it.
//!
//! `cargo run --release -p dfn-train --example lock_spikes -- [MODEL.dfn] [TICKS]`

use dfn::Model;
use dfn::stream::Character;
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::datastats::compute;
use std::sync::Arc;

fn speeds(a: &[[f32; 3]], b: &[[f32; 3]], rate: f64) -> (usize, f64) {
    let mut best = (0, 0.0);
    for (k, (p, q)) in a.iter().zip(b).enumerate() {
        let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
        let v = d as f64 * rate;
        if v > best.1 {
            best = (k, v);
        }
    }
    best
}

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "assets/models/cmu-mixed.dfn".into());
    let ticks: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(30_000);
    let model = Arc::new(Model::load(&path).map_err(|e| e.to_string())?);
    let rate = model.rate_hz() as f64;
    let data = load(&data_dir(), &DataOptions::default())?;
    let stats = compute(&data, model.manifest().facing, rate)?;
    let limit = stats.limits.max_joint_speed;
    println!("joint-speed limit {limit:.2} m/s");
    let names = &model.skeleton().names;
    for si in 0..model.seed_state_count() {
        for seed in 0..4u64 {
            let mut on =
                Character::new(model.clone(), si, 1000 + seed).map_err(|e| e.to_string())?;
            let mut off = on.clone();
            off.set_foot_lock(false).map_err(|e| e.to_string())?;
            let mut w_on = on.world_positions().to_vec();
            let mut w_off = off.world_positions().to_vec();
            let mut pins_prev = [on.foot_pinned(0), on.foot_pinned(1)];
            for t in 0..ticks {
                on.tick();
                off.tick();
                let (k_on, v_on) = speeds(&w_on, on.world_positions(), rate);
                let (_, v_off) = speeds(&w_off, off.world_positions(), rate);
                let pins = [on.foot_pinned(0), on.foot_pinned(1)];
                if v_on > limit && v_off <= limit {
                    println!(
                        "seed state {si} rng {seed} tick {t}: {} {v_on:.2} m/s (raw max {v_off:.2}); pins {pins_prev:?} -> {pins:?}",
                        names[k_on]
                    );
                }
                pins_prev = pins;
                w_on.copy_from_slice(on.world_positions());
                w_off.copy_from_slice(off.world_positions());
            }
        }
    }
    Ok(())
}
