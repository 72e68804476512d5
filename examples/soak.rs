//! Soak (docs/reliability.md, "Soak"): characters of the bundled model run for a long time
//! under a random script of commands, steering, temperatures, foot-lock switches, teleports,
//! rollbacks (snapshot, run, restore, run again: the same bits) and corrupted snapshots, and
//! every tick is checked: finite, no explosion (joints within 8 m of the root, the root within
//! 20 m/s: the runtime's bounds), no allocation on the tick path, flat memory (resident set sampled). The whole soak
//! runs twice at once on two threads from the same seeds; the two runs' stream hashes must be
//! equal.
//!
//! ```text
//! cargo run --release --example soak -- [--characters 8] [--ticks 1000000] [--seed 1]
//!     [--model assets/models/dfn-control.dfn]
//! ```
//!
//! Prints a report and exits non-zero when any check failed.

use dfn::{Character, CharacterOptions, Control, Model, Start, Steering};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg32;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

#[path = "../tests/common/alloc.rs"]
mod alloc;

#[global_allocator]
static GLOBAL: alloc::Counting = alloc::Counting;

struct Args {
    characters: usize,
    ticks: u64,
    seed: u64,
    model: PathBuf,
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        characters: 8,
        ticks: 1_000_000,
        seed: 1,
        model: PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/models/dfn-control.dfn"
        )),
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().ok_or(format!("{k} needs a value"))?;
        let num = |v: &str| v.parse::<u64>().map_err(|e| format!("{k} {v}: {e}"));
        match k.as_str() {
            "--characters" => a.characters = num(&v)? as usize,
            "--ticks" => a.ticks = num(&v)?,
            "--seed" => a.seed = num(&v)?,
            "--model" => a.model = PathBuf::from(v),
            _ => return Err(format!("unknown option {k}")),
        }
    }
    if a.characters == 0 || a.ticks == 0 {
        return Err("--characters and --ticks must be at least 1".into());
    }
    Ok(a)
}

/// What one run saw.
#[derive(Default, Debug)]
struct Report {
    hash: u64,
    ticks: u64,
    bad_values: u64,
    explosions: u64,
    fault_ticks: u64,
    allocations: usize,
    commands: u64,
    teleports: u64,
    rollbacks: u64,
    rollback_mismatches: u64,
    corrupt_rejected: u64,
    corrupt_accepted: u64,
    corrupt_changed_state: u64,
    /// The first explosion: the character's tick, its farthest joint from the root along an
    /// axis (m), its root step (m), and ticks since it last took a corrupted snapshot.
    first_explosion: Option<(u64, f32, f64, u64)>,
    rss_kb: Vec<u64>,
}

/// The process's resident set (kB), from `/proc/self/status` (Linux; 0 elsewhere).
fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn fnv(h: &mut u64, bits: u32) {
    for b in bits.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

/// A uniform draw in `[lo, hi)`.
fn uniform(r: &mut Pcg32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (r.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

/// One character with its script's RNG and the buffers of its checks.
struct Soaked {
    c: Character,
    script: Pcg32,
    last_root: [f64; 3],
    snap: Vec<u8>,
    snap2: Vec<u8>,
    snap3: Vec<u8>,
    world: Vec<[f32; 3]>,
    /// Ticks since the last accepted corrupted snapshot (`u64::MAX`: none yet).
    since_corrupt: u64,
}

/// Apply this tick's random events to `s` (deterministic in its script RNG). Returns whether
/// it was teleported.
fn script(s: &mut Soaked, model: &Model, rep: &mut Report) -> bool {
    let r = &mut s.script;
    let roll = r.next_u32() % 100_000;
    let c = &mut s.c;
    let styles = model.style_count();
    if roll < 420 {
        rep.commands += 1;
        let style = (styles > 0).then(|| (r.next_u32() as usize) % styles);
        let (speed, turn) = style
            .and_then(|i| model.control()?.styles.get(i))
            .map_or(([0.0, 2.0], [-1.0, 1.0]), |s| (s.speed, s.turn));
        match r.next_u32() % 6 {
            0 => c.set_control(Control::NONE).unwrap(),
            1 => c
                .set_control(Control {
                    style,
                    ..Control::NONE
                })
                .unwrap(),
            2 => {
                let v = uniform(r, speed[0], speed[1]);
                let a = uniform(r, -3.2, 3.2);
                c.set_control(Control {
                    style,
                    velocity: Some([v * a.sin(), v * a.cos()]),
                    turn: Some(uniform(r, turn[0], turn[1])),
                })
                .unwrap()
            }
            3 => {
                let p = c.root_position();
                let target = [
                    (p[0] + uniform(r, -30.0, 30.0) as f64) as f32,
                    (p[2] + uniform(r, -30.0, 30.0) as f64) as f32,
                ];
                let speed = uniform(r, 0.0, 6.0);
                c.set_steering(Steering::Toward { target, speed }).unwrap()
            }
            4 => {
                let a = uniform(r, -3.2, 3.2);
                let speed = uniform(r, 0.0, 6.0);
                c.set_steering(Steering::Along {
                    direction: [a.sin(), a.cos()],
                    speed,
                })
                .unwrap()
            }
            _ => c.set_steering(Steering::Off).unwrap(),
        }
    } else if roll < 590 {
        const T: [f32; 6] = [0.0, 0.5, 1.0, 1.5, 3.0, 10.0];
        c.set_temperature(T[(r.next_u32() % 6) as usize]).unwrap();
    } else if roll < 625 && model.manifest().contacts.is_some() {
        c.set_foot_lock(!c.is_foot_lock_on()).unwrap();
    } else if roll < 660 {
        c.set_command_tracking(!c.is_command_tracking_on());
    } else if roll < 680 {
        rep.teleports += 1;
        let x = uniform(r, -1.0e6, 1.0e6) as f64;
        let z = uniform(r, -1.0e6, 1.0e6) as f64;
        c.set_position(x, z).unwrap();
        return true;
    }
    false
}

/// Tick `s` once and check what it hands out; fold it into `hash`.
fn tick_checked(s: &mut Soaked, teleported: bool, hash: &mut u64, rep: &mut Report) {
    let faults = s.c.fault_ticks();
    s.c.tick();
    rep.ticks += 1;
    // (A restored snapshot brings its own counter: count what this tick added.)
    rep.fault_ticks += s.c.fault_ticks().saturating_sub(faults);
    let r = s.c.root_position();
    s.c.world_positions_from(r, &mut s.world).unwrap();
    let finite = s.world.iter().flatten().all(|v| v.is_finite())
        && s.c.pose().iter().all(|t| {
            t.rotation
                .iter()
                .chain(&t.translation)
                .all(|v| v.is_finite())
        })
        && r.iter().all(|v| v.is_finite());
    if !finite {
        rep.bad_values += 1;
    }
    let step = ((r[0] - s.last_root[0]).powi(2) + (r[2] - s.last_root[2]).powi(2)).sqrt();
    // The runtime's bounds (docs/reliability.md, "Self-healing streams"): hips within -1..5 m
    // of the ground, so every joint within 8 m of the root.
    let reach = s.world.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
    let near = reach < REACH;
    if !near || (!teleported && step > 20.0 * s.c.tick_seconds()) {
        rep.explosions += 1;
        rep.first_explosion
            .get_or_insert((s.c.ticks(), reach, step, s.since_corrupt));
    }
    s.since_corrupt = s.since_corrupt.saturating_add(1);
    s.last_root = r;
    for p in s.c.world_positions() {
        for v in p {
            fnv(hash, v.to_bits());
        }
    }
    for v in r {
        fnv(hash, v.to_bits() as u32);
        fnv(hash, (v.to_bits() >> 32) as u32);
    }
}

/// How far (m, along an axis) a joint may be from the root.
const REACH: f32 = 8.0;

/// Ticks of a rollback's window.
const WINDOW: u64 = 30;

/// A rollback: snapshot, `WINDOW` scripted ticks, restore, the same ticks again: the same
/// hashes and the same final state.
fn rollback(s: &mut Soaked, model: &Model, rep: &mut Report, hash: &mut u64) {
    rep.rollbacks += 1;
    s.c.snapshot(&mut s.snap).unwrap();
    let (script0, root0) = (s.script.clone(), s.last_root);
    let mut first = *hash;
    for _ in 0..WINDOW {
        let t = script(s, model, rep);
        tick_checked(s, t, &mut first, rep);
    }
    s.c.snapshot(&mut s.snap2).unwrap();
    s.c.restore(&s.snap).unwrap();
    (s.script, s.last_root) = (script0, root0);
    let mut again = *hash;
    let mut scratch = Report::default();
    for _ in 0..WINDOW {
        let t = script(s, model, &mut scratch);
        tick_checked(s, t, &mut again, &mut scratch);
    }
    s.c.snapshot(&mut s.snap).unwrap();
    if again != first || s.snap != s.snap2 {
        rep.rollback_mismatches += 1;
    }
    *hash = again;
}

/// A restore of the current snapshot with one byte changed (and its checksum fixed half the
/// time): refused without a change, or accepted and then checked like any tick.
fn corrupt_restore(s: &mut Soaked, rep: &mut Report) {
    s.c.snapshot(&mut s.snap).unwrap();
    s.snap2.copy_from_slice(&s.snap);
    let n = s.snap2.len();
    let at = (s.script.next_u32() as usize) % (n - 8);
    s.snap2[at] ^= 1 << (s.script.next_u32() % 8);
    if s.script.next_u32().is_multiple_of(2) {
        let sum = dfn::model::checksum(&s.snap2[..n - 8]);
        s.snap2[n - 8..].copy_from_slice(&sum.to_le_bytes());
    }
    match s.c.restore(&s.snap2) {
        Ok(()) => {
            rep.corrupt_accepted += 1;
            s.since_corrupt = 0;
        }
        Err(_) => {
            rep.corrupt_rejected += 1;
            s.c.snapshot(&mut s.snap3).unwrap();
            if s.snap3 != s.snap {
                rep.corrupt_changed_state += 1;
            }
        }
    }
    // The restored state may stand anywhere: the next step check starts from it.
    s.last_root = s.c.root_position();
}

fn soak(model: Arc<Model>, a: &Args, sample_rss: bool) -> Report {
    let mut rep = Report::default();
    let mut chars: Vec<Soaked> = (0..a.characters)
        .map(|i| {
            let options = CharacterOptions {
                start: Start::SeedState(i % model.seed_state_count()),
                rng_seed: a.seed.wrapping_mul(1000).wrapping_add(i as u64),
                ..Default::default()
            };
            let c = Character::new(model.clone(), &options).expect("a character of the model");
            let n = c.snapshot_len();
            Soaked {
                last_root: c.root_position(),
                script: Pcg32::seed_from_u64(a.seed ^ (0x9e37_79b9 * (i as u64 + 1))),
                snap: vec![0; n],
                snap2: vec![0; n],
                snap3: vec![0; n],
                world: vec![[0.0; 3]; model.joint_count()],
                since_corrupt: u64::MAX,
                c,
            }
        })
        .collect();
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let samples = 100u64;
    let per = a.ticks.div_ceil(samples);
    let mut done = 0;
    while done < a.ticks {
        let n = per.min(a.ticks - done);
        let ((), allocs) = alloc::counted(|| {
            for _ in 0..n {
                for s in chars.iter_mut() {
                    let roll = s.script.next_u32() % 100_000;
                    if roll < 100 {
                        rollback(s, &model, &mut rep, &mut hash);
                    } else if roll < 120 {
                        corrupt_restore(s, &mut rep);
                    } else {
                        let t = script(s, &model, &mut rep);
                        tick_checked(s, t, &mut hash, &mut rep);
                    }
                }
            }
        });
        rep.allocations += allocs;
        done += n;
        if sample_rss {
            rep.rss_kb.push(rss_kb());
        }
    }
    rep.hash = hash;
    rep
}

fn main() {
    let a = match args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("soak: {e}");
            std::process::exit(2);
        }
    };
    let model = match std::fs::read(&a.model)
        .map_err(|e| e.to_string())
        .and_then(|b| Model::from_bytes(&b).map_err(|e| e.to_string()))
    {
        Ok(m) => Arc::new(m),
        Err(e) => {
            eprintln!("soak: {}: {e}", a.model.display());
            std::process::exit(2);
        }
    };
    println!(
        "soak: {} characters x {} ticks ({:.1} h of game time at {} Hz), seed {}, two runs on \
         two threads, model {}",
        a.characters,
        a.ticks,
        a.ticks as f64 / model.rate_hz() as f64 / 3600.0,
        model.rate_hz(),
        a.seed,
        a.model.display()
    );
    let t0 = Instant::now();
    let (r1, r2) = std::thread::scope(|s| {
        let h1 = s.spawn(|| soak(model.clone(), &a, true));
        let h2 = s.spawn(|| soak(model.clone(), &a, false));
        (h1.join().unwrap(), h2.join().unwrap())
    });
    let wall = t0.elapsed().as_secs_f64();
    // Memory: the resident set after the first sample (warm-up) against the last.
    let rss = &r1.rss_kb;
    let (first, last) = (
        rss.first().copied().unwrap_or(0),
        rss.last().copied().unwrap_or(0),
    );
    let (lo, hi) = (
        rss.iter().copied().min().unwrap_or(0),
        rss.iter().copied().max().unwrap_or(0),
    );
    println!(
        "wall time {wall:.1} s ({:.1} µs per character-tick per thread)",
        wall * 1e6 / r1.ticks as f64
    );
    println!(
        "ticks per run {} (of them {} in rollback windows, run twice)",
        r1.ticks,
        r1.rollbacks * WINDOW
    );
    println!(
        "non-finite values {}, explosions {}, fault ticks {} (caught by the runtime)",
        r1.bad_values + r2.bad_values,
        r1.explosions + r2.explosions,
        r1.fault_ticks
    );
    println!(
        "commands {}, teleports {}, rollbacks {} (mismatches {}), corrupted snapshots: {} \
         refused ({} changed the state), {} accepted",
        r1.commands,
        r1.teleports,
        r1.rollbacks,
        r1.rollback_mismatches + r2.rollback_mismatches,
        r1.corrupt_rejected,
        r1.corrupt_changed_state + r2.corrupt_changed_state,
        r1.corrupt_accepted
    );
    println!(
        "allocations in the tick loops {}; resident set {first} kB after 1 % of the ticks, \
         {last} kB at the end (min {lo}, max {hi} kB over {} samples)",
        r1.allocations + r2.allocations,
        rss.len()
    );
    for (i, r) in [&r1, &r2].into_iter().enumerate() {
        if let Some((tick, reach, step, since)) = r.first_explosion {
            println!(
                "run {}: first explosion at a character's tick {tick}: a joint {reach:.2} m \
                 from the root, root step {step:.3} m, {since} ticks after a corrupted snapshot",
                i + 1
            );
        }
    }
    println!(
        "stream hash: run 1 {:016x}, run 2 {:016x} ({})",
        r1.hash,
        r2.hash,
        if r1.hash == r2.hash {
            "equal"
        } else {
            "DIFFERENT"
        }
    );
    let failed = r1.bad_values + r2.bad_values + r1.explosions + r2.explosions > 0
        || r1.rollback_mismatches + r2.rollback_mismatches > 0
        || r1.corrupt_changed_state + r2.corrupt_changed_state > 0
        || r1.allocations + r2.allocations > 0
        || r1.hash != r2.hash
        || hi > first + 1024;
    if failed {
        println!("soak: FAILED");
        std::process::exit(1);
    }
    println!("soak: passed");
}
