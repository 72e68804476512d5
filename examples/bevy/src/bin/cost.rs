//! What the plugin costs per character per frame: N characters (default 24) on the mannequin
//! in the headless app, 60 frames per second of game time, the plugin's own timing
//! (`DfnStats`) per frame. Prints the median, 90th and 99th percentile of the frame's DFN time
//! (ticks, retargeting and writing the joints) over frames 120..(120 + FRAMES): of all frames,
//! of the frames on which the characters ticked and of those on which they only interpolated.
//!
//! `cargo run --release --no-default-features --bin cost -- [N] [FRAMES]` in `examples/bevy`.

use bevy::gltf::GltfAssetLabel;
use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;
use dfn_bevy::dfn_plugin::{DfnCharacter, DfnStats};
use dfn_bevy::headless::{app, repo};
use std::sync::Arc;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(24);
    let frames: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1200);
    let mut app = app(&repo().display().to_string(), 1.0 / 60.0);
    let model = Arc::new(
        dfn::Model::load(repo().join("assets/models/dfn-control.dfn")).expect("the bundled model"),
    );
    let walk = model.style_index("walk");
    for i in 0..n {
        let scene = app
            .world()
            .resource::<AssetServer>()
            .load(GltfAssetLabel::Scene(0).from_asset("assets/mannequin.glb"));
        app.world_mut().spawn((
            DfnCharacter {
                model: model.clone(),
                seed_state: None,
                rng_seed: i as u64,
                control: dfn::Control {
                    style: walk,
                    velocity: Some([0.0, 0.8 + 0.02 * (i % 20) as f32]),
                    turn: None,
                },
            },
            WorldAssetRoot(scene),
            Transform::from_xyz((i % 10) as f32 * 2.0, 0.0, (i / 10) as f32 * 2.0),
        ));
    }
    // (milliseconds, ticks) per frame.
    let mut frame = Vec::with_capacity(frames);
    for f in 0..120 + frames {
        app.update();
        let s = app.world().resource::<DfnStats>();
        if f >= 120 {
            frame.push((s.frame_seconds * 1e3, s.ticks));
        }
    }
    let ticks: u64 = frame.iter().map(|f| f.1 as u64).sum();
    println!(
        "{n} characters, {frames} frames at 60 fps, {:.2} ticks per frame (DFN time per frame, ms)",
        ticks as f64 / frames as f64
    );
    for (label, keep) in [
        ("all frames", None),
        ("frames with ticks", Some(true)),
        ("frames without", Some(false)),
    ] {
        let mut ms: Vec<f64> = frame
            .iter()
            .filter(|f| keep.is_none_or(|k| (f.1 > 0) == k))
            .map(|f| f.0)
            .collect();
        if ms.is_empty() {
            continue;
        }
        ms.sort_by(f64::total_cmp);
        let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
        println!(
            "  {label:18} {:5} frames: median {:.3}, p90 {:.3}, p99 {:.3}; per character median {:.1} us",
            ms.len(),
            q(0.5),
            q(0.9),
            q(0.99),
            q(0.5) * 1e3 / n as f64,
        );
    }
}
