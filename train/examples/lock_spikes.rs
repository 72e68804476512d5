//! Diagnosis: joint-speed spikes the foot lock adds. Runs every seed state with the lock on and
//! off on the same RNG seeds (the latent streams are identical; only legs and root differ) and
//! prints each tick where the locked stream exceeds the evaluation's joint-speed limit and the
//! raw one does not: the joint, its speed, and the feet's pin states around it.
//!
//! `cargo run --release -p dfn-train --example lock_spikes -- [MODEL.dfn] [TICKS]`

use dfn::Character;
use dfn::Model;
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::datastats::compute;
use dfn_train::eval::metrics::max_joint_speed;
use std::sync::Arc;

/// The joint moving fastest from `a` to `b`.
fn fastest(a: &[[f32; 3]], b: &[[f32; 3]]) -> usize {
    let d2 = |(p, q): (&[f32; 3], &[f32; 3])| (0..3).map(|i| (q[i] - p[i]).powi(2)).sum::<f32>();
    (0..a.len())
        .max_by(|&i, &j| d2((&a[i], &b[i])).total_cmp(&d2((&a[j], &b[j]))))
        .unwrap_or(0)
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
            let options = dfn::CharacterOptions {
                start: dfn::Start::SeedState(si),
                rng_seed: 1000 + seed,
                ..Default::default()
            };
            // `off` shares `on`'s first tick, then streams without the lock.
            let mut on = Character::new(model.clone(), &options).map_err(|e| e.to_string())?;
            let mut off = on.clone();
            off.set_foot_lock(false).map_err(|e| e.to_string())?;
            let mut w_on = on.world_positions().to_vec();
            let mut w_off = off.world_positions().to_vec();
            let mut pins_prev = [on.is_foot_pinned(0), on.is_foot_pinned(1)];
            for t in 0..ticks {
                on.tick();
                off.tick();
                // The evaluation's own measure of the explosion detector.
                let v_on = max_joint_speed(&w_on, on.world_positions(), rate);
                let v_off = max_joint_speed(&w_off, off.world_positions(), rate);
                let pins = [on.is_foot_pinned(0), on.is_foot_pinned(1)];
                if v_on > limit && v_off <= limit {
                    println!(
                        "seed state {si} rng {seed} tick {t}: {} {v_on:.2} m/s (raw max {v_off:.2}); pins {pins_prev:?} -> {pins:?}",
                        names[fastest(&w_on, on.world_positions())]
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
