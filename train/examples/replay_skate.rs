//! Diagnosis: foot skating of data clips replayed through the runtime's root integration and
//! FK, from (a) the data's own features and rotations and (b) the pose auto-encoder's
//! reconstruction of every frame, against the skating of the data's world positions.
//!
//! `cargo run --release -p dfn-train --example replay_skate -- MODEL.dfn`

use dfn::Model;
use dfn::generator::step::{StepScratch, decode_latent, encode_pose, normalise};
use dfn::skeleton::{RootMotion, forward_kinematics};
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::datastats::{CONTACT_THRESHOLD, FOOT_JOINTS, compute};
use dfn_train::eval::metrics::FootSkate;
use glam::{Quat, Vec3};

fn main() -> Result<(), String> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "assets/models/cmu-mixed.dfn".into());
    let model = Model::load(&path).map_err(|e| e.to_string())?;
    let d = *model.dims();
    let j = d.joints;
    let fd = 3 * j + 4;
    let data = load(&data_dir(), &DataOptions::default())?;
    let stats = compute(&data, model.manifest().facing, model.rate_hz() as f64)?;
    let skel = model.skeleton();
    let feet: Vec<usize> = FOOT_JOINTS
        .iter()
        .map(|n| skel.joint_index(n).unwrap())
        .collect();
    let rate = model.rate_hz();
    let mut sc = StepScratch::new(&model);
    let mut classes: Vec<String> = data.clips.iter().map(|c| c.class.clone()).collect();
    classes.sort();
    classes.dedup();
    for class in &classes {
        let mk = || {
            FootSkate::new(
                feet.clone(),
                stats.foot_ground.clone(),
                CONTACT_THRESHOLD,
                rate as f64,
            )
        };
        let (mut sk_data, mut sk_replay, mut sk_ae) = (mk(), mk(), mk());
        let mut root_speed = [0.0f64; 2];
        let mut n = 0.0;
        for c in data.clips.iter().filter(|c| &c.class == class) {
            sk_data.restart();
            sk_replay.restart();
            sk_ae.restart();
            let mut r_replay = RootMotion::default();
            let mut r_ae = RootMotion::default();
            let mut pos = vec![Vec3::ZERO; j];
            let mut rot = vec![Quat::IDENTITY; j];
            for t in 0..c.frames() {
                let x = &c.features[t * fd..(t + 1) * fd];
                sk_data.push(&c.world[t * j..(t + 1) * j]);
                // (a) the data's rotations and root values through the runtime's integration.
                let mut local: Vec<Quat> = (0..j)
                    .map(|k| Quat::from_array(c.quats[t * j + k]))
                    .collect();
                local[0] = Quat::from_rotation_y(r_replay.yaw) * local[0];
                let hips = Vec3::from_array(r_replay.position) + Vec3::new(0.0, x[3 * j + 3], 0.0);
                forward_kinematics(skel, &local, hips, &mut pos, &mut rot);
                let w: Vec<[f32; 3]> = pos.iter().map(|v| v.to_array()).collect();
                sk_replay.push(&w);
                r_replay.integrate(x[3 * j], x[3 * j + 1], x[3 * j + 2]);
                // (b) the auto-encoder's reconstruction.
                let mut xn = x.to_vec();
                normalise(&model, &mut xn);
                let mut z = vec![0.0f32; d.z()];
                encode_pose(&model, &xn, &mut z, &mut sc);
                decode_latent(&model, &z, &mut sc);
                let root = sc.root;
                let mut local: Vec<Quat> = sc
                    .quat
                    .chunks_exact(4)
                    .map(|v| Quat::from_xyzw(v[0], v[1], v[2], v[3]))
                    .collect();
                local[0] = Quat::from_rotation_y(r_ae.yaw) * local[0];
                let hips = Vec3::from_array(r_ae.position) + Vec3::new(0.0, root[3], 0.0);
                forward_kinematics(skel, &local, hips, &mut pos, &mut rot);
                let w: Vec<[f32; 3]> = pos.iter().map(|v| v.to_array()).collect();
                sk_ae.push(&w);
                r_ae.integrate(root[0], root[1], root[2]);
                root_speed[0] += (x[3 * j].hypot(x[3 * j + 1]) * rate) as f64;
                root_speed[1] += (root[0].hypot(root[1]) * rate) as f64;
                n += 1.0;
            }
        }
        let (a, b, e) = (sk_data.result(), sk_replay.result(), sk_ae.result());
        println!(
            "{class:8} skating data {:.3} (contact {:.2})  replay {:.3} ({:.2})  ae {:.3} ({:.2})  root speed data {:.3} ae {:.3}",
            a.mean_contact_speed,
            a.contact_fraction,
            b.mean_contact_speed,
            b.contact_fraction,
            e.mean_contact_speed,
            e.contact_fraction,
            root_speed[0] / n,
            root_speed[1] / n
        );
    }
    Ok(())
}
