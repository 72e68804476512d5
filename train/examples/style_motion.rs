//! What each style's data does with its root: per class of the recorded training clips, the
//! mean speed over every full window of the horizon (0.53 s), of 2 s and of 8 s (the length of
//! the evaluation's speed commands): its median, 90th and 98th percentiles and the share of
//! windows above 0.3, 0.6 and 1 m/s, and over 2 and 8 s the share of windows that travel
//! forward, backward and sideways (by more than 0.3 m/s in the facing frame of the window's
//! first frame). docs/models.md ("Known limits") reads it: the styles
//! whose data travels back and forth have no sustained straight travel to learn.
//!
//! `DFN_DATA_DIR=... cargo run --release -p dfn-train --example style_motion -- CONFIG.ron`
//! (the config's data options: families, classes, held-out split, clips off the floor).

use dfn_train::config::TrainConfig;
use dfn_train::data;
use dfn_train::trainer::control::{root_values, speed, window_motion};
use std::collections::BTreeMap;

/// Mean velocity (facing frame, m/s) of every full window of `w` frames of every clip.
type Windows = Vec<[f32; 2]>;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [config] = args.as_slice() else {
        return Err("usage: style_motion CONFIG.ron".into());
    };
    let c = TrainConfig::load(std::path::Path::new(config))?;
    let opt = c.data_options()?;
    let ds = data::load(&data::data_dir(), &opt)?;
    let j = ds.skeleton.len();
    let rate = data::RATE_HZ as f32;
    let lengths = [c.dims.horizon, (2.0 * rate) as usize, (8.0 * rate) as usize];
    let mut per: BTreeMap<String, [Windows; 3]> = BTreeMap::new();
    for clip in ds.training_clips() {
        let root = root_values(&clip.features, j);
        let e = per.entry(clip.class.clone()).or_default();
        for (k, &w) in lengths.iter().enumerate() {
            e[k].extend(window_motion(&root, w, rate, true).into_iter().map(|f| f.0));
        }
    }
    println!(
        "style    window windows   p50   p90   p98  >0.3  >0.6   >1.0 m/s | forward backward sideways"
    );
    for (class, windows) in &per {
        for (k, v) in windows.iter().enumerate() {
            if v.is_empty() {
                continue;
            }
            let n = v.len() as f32;
            let mut s: Vec<f32> = v.iter().map(|x| speed(*x)).collect();
            s.sort_by(f32::total_cmp);
            let q = |p: f32| s[((s.len() - 1) as f32 * p).round() as usize];
            let share = |f: &dyn Fn(&[f32; 2]) -> bool| {
                100.0 * v.iter().filter(|x| f(x)).count() as f32 / n
            };
            let dirs = if k > 0 {
                format!(
                    " | {:6.1}% {:7.1}% {:7.1}%",
                    share(&|x| x[1] > 0.3),
                    share(&|x| x[1] < -0.3),
                    share(&|x| x[0].abs() > 0.3)
                )
            } else {
                String::new()
            };
            println!(
                "{class:8} {:5.2}s {:7} {:5.2} {:5.2} {:5.2} {:4.0}% {:4.0}% {:5.0}%{dirs}",
                lengths[k] as f32 / rate,
                v.len(),
                q(0.5),
                q(0.9),
                q(0.98),
                share(&|x| speed(*x) > 0.3),
                share(&|x| speed(*x) > 0.6),
                share(&|x| speed(*x) > 1.0),
            );
        }
    }
    Ok(())
}
