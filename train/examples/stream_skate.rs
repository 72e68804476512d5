//! Diagnosis: where the foot skating of generated streams comes from. For every seed state,
//! streams at temperatures 0 and 1: root planar speed, |yaw rate|, and the horizontal speed of
//! feet in contact split into the root-translation part and the pose part (foot motion in the
//! facing frame, including the yaw turn), against the same figures on data; then the same
//! streams with the runtime's root refit alone (`fixed`) and with the whole foot lock (`lock`).
//!
//! `cargo run --release -p dfn-train --example stream_skate -- [MODEL.dfn] [TICKS]`

use dfn::Character;
use dfn::Model;
use dfn::foot_lock::refit_step;
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::datastats::{CONTACT_THRESHOLD, FOOT_JOINTS, compute};
use glam::{Quat, Vec3};
use std::sync::Arc;

#[derive(Default)]
struct Acc {
    root_speed: f64,
    yaw_rate: f64,
    frames: f64,
    contact: f64,
    foot_total: f64,
    foot_root: f64,
    foot_pose: f64,
    foot_samples: f64,
}

impl Acc {
    /// Frame t -> t+1 with root (P, yaw), root step (v in facing frame, yaw rate) and facing-
    /// frame foot positions at t and t+1.
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        v: [f32; 2],
        w: f32,
        yaw: f32,
        feet0: &[Vec3],
        feet1: &[Vec3],
        world0: &[Vec3],
        world1: &[Vec3],
        ground: &[f64],
        rate: f64,
    ) {
        self.root_speed += (v[0].hypot(v[1]) as f64) * rate;
        self.yaw_rate += (w.abs() as f64) * rate;
        self.frames += 1.0;
        for i in 0..feet0.len() {
            self.foot_samples += 1.0;
            let lim = ground[i] + CONTACT_THRESHOLD;
            if (world0[i].y as f64) < lim && (world1[i].y as f64) < lim {
                self.contact += 1.0;
                let d = world1[i] - world0[i];
                self.foot_total += (d.x.hypot(d.z) as f64) * rate;
                self.foot_root += (v[0].hypot(v[1]) as f64) * rate;
                let p = Quat::from_rotation_y(w) * feet1[i] - feet0[i];
                let _ = yaw;
                self.foot_pose += (p.x.hypot(p.z) as f64) * rate;
            }
        }
    }
    fn print(&self, name: &str) {
        let c = self.contact.max(1.0);
        println!(
            "{name:18} root {:.3} m/s  |yaw| {:.2} rad/s  contact {:.2}  foot {:.3} = root part {:.3} / pose part {:.3}",
            self.root_speed / self.frames.max(1.0),
            self.yaw_rate / self.frames.max(1.0),
            self.contact / self.foot_samples.max(1.0),
            self.foot_total / c,
            self.foot_root / c,
            self.foot_pose / c,
        );
    }
}

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "assets/models/cmu-mixed.dfn".into());
    let ticks: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(3000);
    let model = Arc::new(Model::load(&path).map_err(|e| e.to_string())?);
    let d = *model.dims();
    let j = d.joints;
    let fd = 3 * j + 4;
    let rate = model.rate_hz() as f64;
    let data = load(&data_dir(), &DataOptions::default())?;
    let stats = compute(&data, model.manifest().facing, rate)?;
    let skel = model.skeleton();
    let feet: Vec<usize> = FOOT_JOINTS
        .iter()
        .map(|n| skel.joint_index(n).unwrap())
        .collect();
    let g = &stats.foot_ground;
    let mut classes: Vec<String> = data.clips.iter().map(|c| c.class.clone()).collect();
    classes.sort();
    classes.dedup();
    for class in &classes {
        let mut a = Acc::default();
        for c in data.clips.iter().filter(|c| &c.class == class) {
            for t in 0..c.frames().saturating_sub(1) {
                let x0 = &c.features[t * fd..(t + 1) * fd];
                let x1 = &c.features[(t + 1) * fd..(t + 2) * fd];
                let f0: Vec<Vec3> = feet
                    .iter()
                    .map(|&k| Vec3::from_slice(&x0[3 * k..]))
                    .collect();
                let f1: Vec<Vec3> = feet
                    .iter()
                    .map(|&k| Vec3::from_slice(&x1[3 * k..]))
                    .collect();
                let w0: Vec<Vec3> = feet
                    .iter()
                    .map(|&k| Vec3::from_array(c.world[t * j + k]))
                    .collect();
                let w1: Vec<Vec3> = feet
                    .iter()
                    .map(|&k| Vec3::from_array(c.world[(t + 1) * j + k]))
                    .collect();
                a.push(
                    [x0[3 * j], x0[3 * j + 1]],
                    x0[3 * j + 2],
                    0.0,
                    &f0,
                    &f1,
                    &w0,
                    &w1,
                    g,
                    rate,
                );
            }
        }
        a.print(&format!("data {class}"));
    }
    for (si, s) in model.manifest().seed_states.iter().enumerate() {
        for temp in [0.0f32, 1.0] {
            let mut a = Acc::default();
            let mut fixed = Acc::default();
            for r in 0..4u64 {
                let options = dfn::CharacterOptions {
                    start: dfn::Start::SeedState(si),
                    rng_seed: 77 + r,
                    temperature: temp,
                    foot_lock: false,
                    ..Default::default()
                };
                let mut ch = Character::new(model.clone(), &options).map_err(|e| e.to_string())?;
                let local = |ch: &Character| -> (Vec<Vec3>, Vec<Vec3>) {
                    let root = ch.current_root();
                    let inv = Quat::from_rotation_y(-root.yaw);
                    let p = Vec3::from_array(root.position);
                    let w: Vec<Vec3> = feet
                        .iter()
                        .map(|&k| Vec3::from_array(ch.world_positions()[k]))
                        .collect();
                    (w.iter().map(|x| inv * (*x - p)).collect(), w)
                };
                ch.tick();
                let (mut f0, mut w0) = local(&ch);
                // Root re-integrated from foot contacts.
                let mut pc = Vec3::ZERO;
                let mut yc = ch.current_root().yaw;
                let mut wc0: Vec<Vec3> = f0
                    .iter()
                    .map(|f| Quat::from_rotation_y(ch.current_root().yaw) * *f)
                    .collect();
                for _ in 0..ticks {
                    let r0 = ch.current_root();
                    ch.tick();
                    let r1 = ch.current_root();
                    let dp = Vec3::from_array(r1.position) - Vec3::from_array(r0.position);
                    let v = Quat::from_rotation_y(-r0.yaw) * dp;
                    let dw = dfn::skeleton::wrap_angle(r1.yaw - r0.yaw);
                    let (f1, w1) = local(&ch);
                    a.push([v.x, v.z], dw, r0.yaw, &f0, &f1, &w0, &w1, g, rate);
                    // The runtime foot lock's root refit alone (no leg pins).
                    let ground: Vec<f32> = g.iter().map(|&x| x as f32).collect();
                    let [vx, vz, wc] =
                        refit_step(&f0, &f1, &ground, CONTACT_THRESHOLD as f32, [v.x, v.z, dw]);
                    let vc = Vec3::new(vx, 0.0, vz);
                    pc += Quat::from_rotation_y(yc) * vc;
                    yc += wc;
                    let wc1: Vec<Vec3> = f1
                        .iter()
                        .map(|f| pc + Quat::from_rotation_y(yc) * *f)
                        .collect();
                    fixed.push([vc.x, vc.z], wc, yc, &f0, &f1, &wc0, &wc1, g, rate);
                    wc0 = wc1;
                    f0 = f1;
                    w0 = w1;
                }
            }
            a.print(&format!("{} T={temp}", s.name));
            // The runtime's foot lock: skating of ankles and toes, pinned or not.
            let mut sums = [[0.0f64; 2]; 4];
            for r in 0..4u64 {
                let options = dfn::CharacterOptions {
                    start: dfn::Start::SeedState(si),
                    rng_seed: 77 + r,
                    temperature: temp,
                    ..Default::default()
                };
                let mut ch = Character::new(model.clone(), &options).map_err(|e| e.to_string())?;
                let mut w0: Vec<[f32; 3]> = ch.world_positions().to_vec();
                for _ in 0..ticks {
                    ch.tick();
                    let w1 = ch.world_positions();
                    for (i, &k) in feet.iter().enumerate() {
                        let lim = (g[i] + CONTACT_THRESHOLD) as f32;
                        if w0[k][1] < lim && w1[k][1] < lim {
                            let v =
                                ((w1[k][0] - w0[k][0]).hypot(w1[k][2] - w0[k][2]) as f64) * rate;
                            let pinned = ch.is_foot_pinned(i / 2) as usize;
                            sums[(i % 2) * 2 + pinned][0] += v;
                            sums[(i % 2) * 2 + pinned][1] += 1.0;
                        }
                    }
                    w0.copy_from_slice(w1);
                }
            }
            let all: f64 = sums.iter().map(|x| x[1]).sum();
            let tot: f64 = sums.iter().map(|x| x[0]).sum();
            println!(
                "  lock T={temp}: skating {:.3}; ankle free {:.3} ({:.0}%) pinned {:.3} ({:.0}%); toe free {:.3} ({:.0}%) pinned {:.3} ({:.0}%)",
                tot / all.max(1.0),
                sums[0][0] / sums[0][1].max(1.0),
                100.0 * sums[0][1] / all,
                sums[1][0] / sums[1][1].max(1.0),
                100.0 * sums[1][1] / all,
                sums[2][0] / sums[2][1].max(1.0),
                100.0 * sums[2][1] / all,
                sums[3][0] / sums[3][1].max(1.0),
                100.0 * sums[3][1] / all,
            );
            fixed.print(&format!("  fixed T={temp}"));
        }
    }
    Ok(())
}
