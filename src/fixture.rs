//! **Test fixtures**: models with seeded *random* weights, written through the real model
//! writer. They exercise the runtime (shapes, timing, determinism, failure handling); they do
//! not produce natural motion. Never ship one as a trained model: their provenance says
//! `FIXTURE`.

use crate::model::{
    ControlSpec, Dims, FacingJoints, FootContacts, Manifest, ModelWriter, Provenance,
    SeedStateEntry, StyleInfo,
};
use crate::skeleton::canonical;
use rand_core::Rng;
use rand_pcg::Pcg32;

/// Hidden-layer widths of every network (input and output sizes follow from [`Dims`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Hidden {
    /// PoseEnc hidden widths.
    pub pose_enc: Vec<usize>,
    /// Quaternion decoder hidden widths.
    pub dec_quat: Vec<usize>,
    /// Velocity decoder hidden widths.
    pub dec_vel: Vec<usize>,
    /// Future prior g_f.
    pub prior_f: Vec<usize>,
    /// Future summary MLP.
    pub m_net: Vec<usize>,
    /// Current prior g_s.
    pub prior_s: Vec<usize>,
    /// Pose feature MLP.
    pub z_net: Vec<usize>,
    /// Posterior q(s | h, z, m).
    pub post_s: Vec<usize>,
    /// Posterior q(f | h, m).
    pub post_f: Vec<usize>,
}

impl Hidden {
    /// The sizes of docs/dfn-model.md (§2-§4).
    pub fn dfn_default() -> Hidden {
        Hidden {
            pose_enc: vec![256, 256],
            dec_quat: vec![256, 256],
            dec_vel: vec![64],
            prior_f: vec![256, 256],
            m_net: vec![128, 128, 128],
            prior_s: vec![128],
            z_net: vec![128, 128, 128],
            post_s: vec![32, 32],
            post_f: vec![512, 512],
        }
    }

    /// Small widths for fast unit tests.
    pub fn tiny() -> Hidden {
        Hidden {
            pose_enc: vec![16],
            dec_quat: vec![16],
            dec_vel: vec![8],
            prior_f: vec![16],
            m_net: vec![16],
            prior_s: vec![16],
            z_net: vec![16],
            post_s: vec![8],
            post_f: vec![16],
        }
    }
}

/// The dims of docs/dfn-model.md on the canonical 24-joint skeleton.
pub fn dfn_default_dims() -> Dims {
    Dims {
        joints: 24,
        feature: 76,
        z_pose: 24,
        z_vel: 8,
        m: 64,
        h: 128,
        h_layers: 2,
        s: 16,
        f: 32,
        horizon: 16,
        control: 0,
    }
}

/// Small dims (still the canonical 24-joint skeleton) for fast tests.
pub fn tiny_dims() -> Dims {
    Dims {
        joints: 24,
        feature: 76,
        z_pose: 6,
        z_vel: 2,
        m: 8,
        h: 12,
        h_layers: 2,
        s: 4,
        f: 5,
        horizon: 4,
        control: 0,
    }
}

fn uniform(rng: &mut Pcg32, bound: f32) -> f32 {
    ((rng.next_u32() >> 8) as f32 / 16_777_216.0 * 2.0 - 1.0) * bound
}

fn add_mlp(
    w: &mut ModelWriter,
    rng: &mut Pcg32,
    name: &str,
    input: usize,
    hidden: &[usize],
    output: usize,
) {
    let mut width = input;
    for (i, &out) in hidden.iter().chain(std::iter::once(&output)).enumerate() {
        let b = 1.0 / (width as f32).sqrt();
        let wv = (0..out * width).map(|_| uniform(rng, b)).collect();
        let bv = (0..out).map(|_| uniform(rng, b)).collect();
        w.add(&format!("{name}.{i}.weight"), &[out, width], wv);
        w.add(&format!("{name}.{i}.bias"), &[out], bv);
        width = out;
    }
}

fn add_gru(w: &mut ModelWriter, rng: &mut Pcg32, name: &str, input: usize, hidden: usize) {
    let b = 1.0 / (hidden as f32).sqrt();
    let mut t = |n: usize| -> Vec<f32> { (0..n).map(|_| uniform(rng, b)).collect() };
    let (wi, wh, bi, bh) = (
        t(3 * hidden * input),
        t(3 * hidden * hidden),
        t(3 * hidden),
        t(3 * hidden),
    );
    w.add(&format!("{name}.weight_ih"), &[3 * hidden, input], wi);
    w.add(&format!("{name}.weight_hh"), &[3 * hidden, hidden], wh);
    w.add(&format!("{name}.bias_ih"), &[3 * hidden], bi);
    w.add(&format!("{name}.bias_hh"), &[3 * hidden], bh);
}

/// A fixture manifest (tensor table empty; the writer fills it).
pub fn manifest(dims: Dims, seed_names: &[&str]) -> Manifest {
    Manifest {
        name: "FIXTURE (random weights)".into(),
        rate_hz: 30.0,
        dims,
        leaky_slope: crate::nn::LEAKY_SLOPE,
        log_sigma_clamp: [-7.0, 2.0],
        skeleton: canonical::skeleton(),
        facing: FacingJoints {
            left_hip: canonical::LEFT_HIP,
            right_hip: canonical::RIGHT_HIP,
            left_shoulder: canonical::LEFT_SHOULDER,
            right_shoulder: canonical::RIGHT_SHOULDER,
        },
        seed_states: seed_names
            .iter()
            .map(|n| SeedStateEntry {
                name: n.to_string(),
                class: n.to_string(),
                tensor: format!("seed.{n}"),
                source: "FIXTURE: random".into(),
            })
            .collect(),
        // Random weights put the feet far above a real ground: this ankle height lies inside
        // the DFN-sized fixture's foot heights (about 0.70-0.92 m), so the foot lock engages and
        // releases in tests; the toe ground is out of reach.
        contacts: Some(FootContacts::canonical(
            |j| {
                if canonical::LEGS.iter().any(|l| l.2 == j) {
                    0.8
                } else {
                    0.0
                }
            },
            0.05,
        )),
        sampling: None,
        control: None,
        provenance: Provenance {
            command: "dfn::fixture::model_bytes".into(),
            data: vec![],
            date: String::new(),
            notes: "FIXTURE: seeded random weights for tests and benchmarks; not a trained model"
                .into(),
        },
        tensors: vec![],
    }
}

/// Fill a writer with every tensor of a DFN with seeded random weights.
pub fn writer(dims: Dims, hidden: &Hidden, seed_names: &[&str], seed: u64) -> ModelWriter {
    let mut rng = Pcg32::new(seed, 0x5eed);
    let d = dims;
    let z = d.z();
    let mut w = ModelWriter::new();
    add_mlp(&mut w, &mut rng, "pose_enc", d.feature, &hidden.pose_enc, z);
    add_mlp(
        &mut w,
        &mut rng,
        "dec_quat",
        d.z_pose,
        &hidden.dec_quat,
        4 * d.joints,
    );
    add_mlp(&mut w, &mut rng, "dec_vel", d.z_vel, &hidden.dec_vel, 4);
    add_gru(&mut w, &mut rng, "traj_enc", z, d.m);
    for l in 0..d.h_layers {
        let input = if l == 0 { d.s + d.f } else { d.h };
        add_gru(&mut w, &mut rng, &format!("dyn_gru.{l}"), input, d.h);
    }
    add_mlp(
        &mut w,
        &mut rng,
        "prior_f",
        d.h + d.control,
        &hidden.prior_f,
        2 * d.f,
    );
    add_mlp(&mut w, &mut rng, "m_net", d.f + d.h, &hidden.m_net, d.m);
    add_mlp(
        &mut w,
        &mut rng,
        "prior_s",
        d.h + d.m,
        &hidden.prior_s,
        2 * d.s,
    );
    add_mlp(&mut w, &mut rng, "z_net", d.s + d.h, &hidden.z_net, z);
    add_mlp(
        &mut w,
        &mut rng,
        "post_s",
        d.h + z + d.m,
        &hidden.post_s,
        2 * d.s,
    );
    add_mlp(
        &mut w,
        &mut rng,
        "post_f",
        d.h + d.m + d.control,
        &hidden.post_f,
        2 * d.f,
    );
    // Normalisation around the canonical rest pose.
    let rest = canonical::skeleton().rest_positions();
    let hip_h = -rest[19][1] + 0.02;
    let mut mean = Vec::with_capacity(d.feature);
    for p in rest.iter().take(d.joints) {
        mean.extend_from_slice(&[p[0], p[1] + hip_h, p[2]]);
    }
    mean.resize(3 * d.joints, 0.0);
    mean.extend_from_slice(&[0.0, 0.02, 0.0, hip_h]);
    let mut std = vec![0.1; 3 * d.joints];
    std.extend_from_slice(&[0.01, 0.02, 0.01, 0.03]);
    w.add("norm.mean", &[d.feature], mean);
    w.add("norm.std", &[d.feature], std);
    for n in seed_names {
        let v = (0..d.h_layers * d.h)
            .map(|_| uniform(&mut rng, 0.5))
            .collect();
        w.add(&format!("seed.{n}"), &[d.h_layers, d.h], v);
    }
    w
}

/// Bytes of a complete fixture model file.
pub fn model_bytes(dims: Dims, hidden: &Hidden, seed_names: &[&str], seed: u64) -> Vec<u8> {
    writer(dims, hidden, seed_names, seed).to_bytes(&manifest(dims, seed_names))
}

/// A small fixture model (tiny dims, seed states `idle` and `walk`) for unit tests.
pub fn tiny_model() -> crate::Model {
    idle_walk_model(tiny_dims(), &Hidden::tiny())
}

/// The control of the controllable fixtures: styles `idle` (no locomotion) and `walk`.
pub fn control_spec() -> ControlSpec {
    ControlSpec {
        styles: vec![
            StyleInfo {
                name: "idle".into(),
                speed: [0.0, 0.2],
                turn: [-0.5, 0.5],
                minutes: 1.0,
            },
            StyleInfo {
                name: "walk".into(),
                speed: [0.3, 1.8],
                turn: [-1.5, 1.5],
                minutes: 2.0,
            },
        ],
        velocity_scale: 2.0,
        turn_scale: 1.0,
        dropout: 0.25,
        style_guidance: 0.0,
        free_sampling: None,
    }
}

/// Bytes of a controllable fixture model ([`control_spec`]) with the given dims.
pub fn control_model_bytes(dims: Dims, hidden: &Hidden, seed: u64) -> Vec<u8> {
    let spec = control_spec();
    let dims = Dims {
        control: spec.len(),
        ..dims
    };
    let names = ["idle", "walk"];
    let mut m = manifest(dims, &names);
    m.control = Some(spec);
    writer(dims, hidden, &names, seed).to_bytes(&m)
}

/// A small controllable fixture (tiny dims, styles and seed states `idle` and `walk`).
pub fn tiny_control_model() -> crate::Model {
    crate::Model::from_bytes(&control_model_bytes(tiny_dims(), &Hidden::tiny(), 1))
        .expect("fixture model is valid")
}

/// A controllable fixture at the real DFN sizes, for benchmarks.
pub fn dfn_sized_control_model() -> crate::Model {
    crate::Model::from_bytes(&control_model_bytes(
        dfn_default_dims(),
        &Hidden::dfn_default(),
        1,
    ))
    .expect("fixture model is valid")
}

/// A fixture at the real DFN sizes (docs/dfn-model.md defaults) for benchmarks.
pub fn dfn_sized_model() -> crate::Model {
    idle_walk_model(dfn_default_dims(), &Hidden::dfn_default())
}

/// A fixture model of these sizes with seed states `idle` and `walk`, weight seed 1.
fn idle_walk_model(dims: Dims, hidden: &Hidden) -> crate::Model {
    crate::Model::from_bytes(&model_bytes(dims, hidden, &["idle", "walk"], 1))
        .expect("fixture model is valid")
}

/// Bytes of the tiny fixture (seed states `idle` and `walk`) with its root decoder's output
/// bias set to 1e30, so that every decoded root step is beyond any motion: a broken model for
/// the self-healing tests (docs/reliability.md).
pub fn exploding_root_model_bytes() -> Vec<u8> {
    let bytes = model_bytes(tiny_dims(), &Hidden::tiny(), &["idle", "walk"], 1);
    let mut f = crate::model::ModelFile::from_bytes(&bytes).expect("fixture model is valid");
    let name = (0..)
        .map(|i| format!("dec_vel.{i}.bias"))
        .take_while(|n| f.entry(n).is_some())
        .last()
        .expect("the root decoder has layers");
    let e = f.entry(&name).expect("the tensor exists").clone();
    f.data[e.offset..e.offset + e.numel()].fill(1e30);
    let manifest = f.manifest.clone();
    f.to_bytes_with(&manifest)
}
