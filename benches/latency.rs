//! Tick latency percentiles, crowd costs, a frame budget, per-character memory and this
//! machine's limits, on the bundled model's real weights (`docs/performance.md`).
//!
//! `cargo bench --bench latency` (portable build; about 3 minutes). Every figure is the median
//! of `RUNS` runs, each run measuring every variant in turn, so that the variants of one table
//! are side by side. Times come from `Instant` around each measured call; a criterion bench
//! (`benches/tick.rs`) gives the means with their intervals.

use dfn::model::Dtype;
use dfn::{Budget, Character, CharacterOptions, Crowd, Start};
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Runs per figure (the median is reported).
const RUNS: usize = 5;

/// Counts the bytes allocated, to measure a character's memory.
struct Bytes;
static ALLOCATED: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only adds a counter.
unsafe impl GlobalAlloc for Bytes {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCATED.fetch_add(l.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Bytes = Bytes;

#[path = "../tests/common/mod.rs"]
mod common;
use common::bundled;

fn character(model: &Arc<dfn::Model>, i: usize) -> Character {
    let options = CharacterOptions {
        start: Start::SeedState(i % model.seed_state_count()),
        rng_seed: 7 + i as u64,
        ..Default::default()
    };
    Character::new(model.clone(), &options).unwrap()
}

/// The `q` quantile (0..=1) of sorted `v`.
fn quantile(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    quantile(&v, 0.5)
}

/// p50, p99, p99.9 and max of one tick in µs over `n` ticks; `evict` reads a buffer larger
/// than the caches between ticks (the rest of a game's frame).
fn tick_percentiles(c: &mut Character, n: usize, evict: Option<&[f32]>) -> [f64; 4] {
    let mut t = Vec::with_capacity(n);
    for _ in 0..n {
        if let Some(buf) = evict {
            black_box(buf.iter().step_by(16).sum::<f32>());
        }
        let t0 = Instant::now();
        c.tick();
        black_box(c.pose());
        t.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    t.sort_by(f64::total_cmp);
    [
        quantile(&t, 0.5),
        quantile(&t, 0.99),
        quantile(&t, 0.999),
        t[n - 1],
    ]
}

fn single_tick(models: &[(Dtype, Arc<dfn::Model>)]) {
    println!(
        "\n## One tick (µs), bundled model, kernels {:?}",
        dfn::nn::isa::active()
    );
    println!("| weights | cache | p50 | p99 | p99.9 | max |");
    println!("|---|---|---|---|---|---|");
    let evict = vec![1.0f32; 64 << 18]; // 64 MiB: twice the L3.
    let mut rows: Vec<(String, Vec<[f64; 4]>)> = Vec::new();
    for run in 0..RUNS {
        for (k, (dtype, m)) in models.iter().enumerate() {
            let mut c = character(m, 0);
            for _ in 0..200 {
                c.tick();
            }
            for (j, ev) in [None, Some(&evict[..])].into_iter().enumerate() {
                let n = if ev.is_some() { 1500 } else { 10_000 };
                let p = tick_percentiles(&mut c, n, ev);
                let idx = k * 2 + j;
                if run == 0 {
                    let cache = if ev.is_some() { "evicted" } else { "warm" };
                    rows.push((format!("{} | {cache}", dtype.name()), Vec::new()));
                }
                rows[idx].1.push(p);
            }
        }
    }
    for (name, runs) in rows {
        let m: Vec<f64> = (0..4)
            .map(|q| median(runs.iter().map(|r| r[q]).collect()))
            .collect();
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |",
            m[0], m[1], m[2], m[3]
        );
    }
}

/// Per-character cost (µs) of `Crowd::tick` for `n` characters: the median of `reps` calls.
fn crowd_cost(model: &Arc<dfn::Model>, n: usize, reps: usize) -> f64 {
    let mut chars: Vec<Character> = (0..n).map(|i| character(model, i)).collect();
    let mut crowd = Crowd::new(model.clone(), n).unwrap();
    for _ in 0..3 {
        crowd.tick(&mut chars).unwrap();
    }
    let t: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            crowd.tick(&mut chars).unwrap();
            t0.elapsed().as_secs_f64() * 1e6 / n as f64
        })
        .collect();
    median(t)
}

fn crowds(models: &[(Dtype, Arc<dfn::Model>)]) -> f64 {
    println!("\n## Crowd::tick, µs per character");
    println!("| weights | N = 1 | 8 | 64 | 256 |");
    println!("|---|---|---|---|---|");
    let sizes = [1usize, 8, 64, 256];
    let mut figs = vec![vec![Vec::new(); sizes.len()]; models.len()];
    for _ in 0..RUNS {
        for (k, (_, m)) in models.iter().enumerate() {
            for (j, &n) in sizes.iter().enumerate() {
                let reps = (2000 / n).clamp(8, 400);
                figs[k][j].push(crowd_cost(m, n, reps));
            }
        }
    }
    let mut at_256 = f64::MAX;
    for (k, (dtype, _)) in models.iter().enumerate() {
        let m: Vec<f64> = figs[k].iter().map(|v| median(v.clone())).collect();
        at_256 = at_256.min(m[3]);
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} |",
            dtype.name(),
            m[0],
            m[1],
            m[2],
            m[3]
        );
    }
    at_256
}

/// The game's margin on the tick cost when it counts the ticks that still fit: a tick in a
/// frame's last small batch costs more than the median of a batch of 256 (a lone character
/// about 1.6 times as much with the AVX2 tile, docs/performance.md; and a tick's p99 is about
/// twice its median).
const CLOCK_MARGIN: f64 = 1.6;

/// How [`frame_budget`] bounds a frame.
#[derive(Clone, Copy, PartialEq)]
enum Bound {
    /// `advance_within` with the ticks of 1 ms at the measured cost.
    Ticks,
    /// `advance_until` with the same budget and the game's clock: ticks that still fit are the
    /// time left to the 1 ms deadline over [`CLOCK_MARGIN`] times the measured cost.
    Clock,
}

/// 256 characters at 60 fps under a 1 ms budget of ticks at `cost` µs each: how many tick at
/// the full 30 Hz, the frame times, and how many frames overran the budget by more than one
/// tick's cost.
fn frame_budget(model: &Arc<dfn::Model>, dtype: Dtype, cost: f64, bound: Bound) {
    let n = 256;
    let limit = 1e-3;
    let budget = Budget::from_seconds(limit, cost * 1e-6);
    let mut chars: Vec<Character> = (0..n).map(|i| character(model, i)).collect();
    let mut crowd = Crowd::new(model.clone(), n).unwrap();
    // Priority: the negated distance to a camera at character 0.
    let p: Vec<f32> = (0..n).map(|i| -(i as f32)).collect();
    let frames = 600;
    let start: Vec<u64> = chars.iter().map(|c| c.ticks()).collect();
    let mut t = Vec::with_capacity(frames);
    for _ in 0..frames {
        let t0 = Instant::now();
        match bound {
            Bound::Ticks => {
                crowd
                    .advance_within(&mut chars, &p, 1.0 / 60.0, &budget)
                    .unwrap();
            }
            Bound::Clock => {
                let mut left = || {
                    let rest = limit - t0.elapsed().as_secs_f64();
                    (rest / (CLOCK_MARGIN * cost * 1e-6)).max(0.0) as u32
                };
                crowd
                    .advance_until(&mut chars, &p, 1.0 / 60.0, &budget, &mut left)
                    .unwrap();
            }
        }
        t.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let ticks: Vec<u64> = chars
        .iter()
        .zip(&start)
        .map(|(c, s)| c.ticks() - s)
        .collect();
    // Full rate: 30 Hz over 10 s, give or take one tick.
    let full = ticks.iter().filter(|&&k| k + 1 >= 300).count();
    let slowest = ticks.iter().min().unwrap();
    let over = t
        .iter()
        .filter(|&&ms| ms > limit * 1e3 + cost * 1e-3)
        .count();
    t.sort_by(f64::total_cmp);
    println!(
        "| {} | {} | {:.1} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {} |",
        dtype.name(),
        match bound {
            Bound::Ticks => "ticks (advance_within)",
            Bound::Clock => "clock (advance_until)",
        },
        cost,
        budget.ticks,
        full,
        slowest,
        quantile(&t, 0.5),
        quantile(&t, 0.99),
        t[frames - 1],
        over
    );
}

fn memory(model: &Arc<dfn::Model>) {
    let before = ALLOCATED.load(Ordering::Relaxed);
    let c = character(model, 0);
    let heap = ALLOCATED.load(Ordering::Relaxed) - before;
    let before = ALLOCATED.load(Ordering::Relaxed);
    let crowd = Crowd::new(model.clone(), 256).unwrap();
    let crowd_heap = ALLOCATED.load(Ordering::Relaxed) - before;
    println!("\n## Memory");
    println!(
        "one character: {} B (struct {} B + heap {} B); its snapshot {} B; a Crowd of capacity \
         256: {} B ({} B per character)",
        std::mem::size_of::<Character>() + heap,
        std::mem::size_of::<Character>(),
        heap,
        c.snapshot_len(),
        crowd_heap,
        crowd_heap / 256
    );
    black_box((c, crowd));
}

/// Read bandwidth (GB/s) of summing a buffer of `bytes`, repeatedly.
fn read_bandwidth(bytes: usize) -> f64 {
    let buf = vec![1.0f32; bytes / 4];
    let passes = (1usize << 30) / bytes.max(1);
    let mut t = Vec::new();
    for _ in 0..RUNS {
        let t0 = Instant::now();
        for _ in 0..passes.max(1) {
            black_box(sum16(black_box(&buf)));
        }
        t.push(bytes as f64 * passes.max(1) as f64 / t0.elapsed().as_secs_f64() / 1e9);
    }
    median(t)
}

/// Sum with 16 independent lanes (vectorised by the compiler; order irrelevant here).
fn sum16(v: &[f32]) -> f32 {
    let (chunks, _) = v.as_chunks::<16>();
    let mut acc = [0.0f32; 16];
    for c in chunks {
        for i in 0..16 {
            acc[i] += c[i];
        }
    }
    acc.iter().sum()
}

/// Peak multiply-add rate of one core (G multiply-adds per second) with AVX2 multiplies and
/// adds on registers (no memory), and with FMA.
#[cfg(target_arch = "x86_64")]
fn peak_mac() -> (f64, f64) {
    use std::arch::x86_64::*;
    /// `n` rounds of 10 independent 8-wide multiply-adds: separate multiply and add, or FMA.
    #[target_feature(enable = "avx2,fma")]
    fn run(n: usize, fused: bool) -> f32 {
        let mut a = [_mm256_set1_ps(0.0); 10];
        let x = _mm256_set1_ps(1.000_001);
        let y = _mm256_set1_ps(0.999_999);
        for _ in 0..n {
            for acc in a.iter_mut() {
                *acc = if fused {
                    _mm256_fmadd_ps(x, y, *acc)
                } else {
                    _mm256_add_ps(*acc, _mm256_mul_ps(x, y))
                };
            }
        }
        let mut s = [0.0f32; 8];
        // SAFETY: `s` holds 8 floats.
        unsafe { _mm256_storeu_ps(s.as_mut_ptr(), a[0]) };
        s[0]
    }
    if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
        return (0.0, 0.0);
    }
    let n = 20_000_000;
    let rate = |f: &dyn Fn() -> f32| {
        let t: Vec<f64> = (0..RUNS)
            .map(|_| {
                let t0 = Instant::now();
                black_box(f());
                (n * 10 * 8) as f64 / t0.elapsed().as_secs_f64() / 1e9
            })
            .collect();
        median(t)
    };
    // SAFETY: AVX2 and FMA are present (checked above).
    let m = rate(&|| unsafe { run(black_box(n), false) });
    // SAFETY: as above.
    let f = rate(&|| unsafe { run(black_box(n), true) });
    (m, f)
}

#[cfg(not(target_arch = "x86_64"))]
fn peak_mac() -> (f64, f64) {
    (0.0, 0.0)
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is not supported.
    let models = [
        (Dtype::F32, bundled(Dtype::F32)),
        (Dtype::Bf16, bundled(Dtype::Bf16)),
        (Dtype::I8, bundled(Dtype::I8)),
    ];
    println!(
        "# Latency, bundled model ({} parameters, {} FLOPs per tick), {RUNS} runs per figure",
        models[0].1.parameter_count(),
        models[0].1.flops_per_tick()
    );
    println!("\n## This machine");
    println!("| read bandwidth | 256 KiB | 1 MiB | 8 MiB | 256 MiB |");
    println!("|---|---|---|---|---|");
    let bw: Vec<String> = [256usize << 10, 1 << 20, 8 << 20, 256 << 20]
        .iter()
        .map(|&b| format!("{:.0} GB/s", read_bandwidth(b)))
        .collect();
    println!("| summing f32 | {} |", bw.join(" | "));
    let (mac, fma) = peak_mac();
    println!(
        "peak of one core: {mac:.1} G multiply-adds/s (AVX2 multiply + add), {fma:.1} G/s (FMA)"
    );
    single_tick(&models);
    crowds(&models);
    println!("\n## 256 characters at 60 fps inside 1 ms per frame");
    println!(
        "| weights | bound | tick cost used (µs) | budget (ticks/frame) | at full rate | fewest ticks in 10 s | frame p50 (ms) | p99 | max | frames over 1 ms + 1 tick (of 600) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (dtype, m) in &models {
        let cost = median((0..RUNS).map(|_| crowd_cost(m, 256, 8)).collect());
        frame_budget(m, *dtype, cost, Bound::Ticks);
        frame_budget(m, *dtype, cost, Bound::Clock);
    }
    memory(&models[0].1);
}
