//! Export trained weights to a `.dfn` model file with named seed states.

use crate::config::TrainConfig;
use crate::data;
use crate::eval::datastats::{CONTACT_THRESHOLD, ground_height};
use crate::nets::Tensors;
use crate::trainer::Prepared;
use dfn::model::{ControlSpec, FootContacts, Manifest, ModelWriter, Provenance, SeedStateEntry};
use std::path::Path;
use std::sync::Arc;

/// The manifest of a trained model (seed states and tensors filled in by [`export`]).
pub fn manifest(
    c: &TrainConfig,
    p: &Prepared,
    control: Option<&ControlSpec>,
    command: &str,
    wall_s: f64,
) -> Manifest {
    let j = p.data.skeleton.len();
    let data_list: Vec<String> = p
        .data
        .clips
        .iter()
        .map(|k| {
            format!(
                "{}/{}/{} ({} frames{}{})",
                k.family,
                k.class,
                k.name,
                k.frames(),
                if k.trimmed > 0 {
                    format!(", {} T-pose frames trimmed", k.trimmed)
                } else {
                    String::new()
                },
                if k.held_out { ", held out" } else { "" }
            )
        })
        .collect();
    Manifest {
        name: c.name.clone(),
        rate_hz: data::RATE_HZ as f32,
        dims: c.dims.dims(j, control.map_or(0, |k| k.len())),
        leaky_slope: dfn::nn::LEAKY_SLOPE,
        log_sigma_clamp: c.log_sigma_clamp,
        skeleton: p.data.skeleton.clone(),
        facing: data::facing(),
        seed_states: vec![],
        contacts: Some(foot_contacts(&p.data)),
        sampling: c.sampling,
        control: control.cloned(),
        provenance: Provenance {
            command: command.to_string(),
            data: data_list,
            date: today(),
            notes: format!(
                "trained by dfn-train (burn flex CPU) in {:.1} min; config: {}",
                wall_s / 60.0,
                ron::to_string(c).unwrap_or_default()
            ),
        },
        tensors: vec![],
    }
}

/// The foot contacts of a model trained on `data`: the canonical legs, each foot joint's ground
/// height the [`GROUND_QUANTILE`](crate::eval::datastats::GROUND_QUANTILE) of its world height over every frame of the data (the height
/// the evaluation's foot-skating measure uses), threshold [`CONTACT_THRESHOLD`].
pub fn foot_contacts(data: &data::Dataset) -> FootContacts {
    FootContacts::canonical(
        |joint| ground_height(data, joint) as f32,
        CONTACT_THRESHOLD as f32,
    )
}

fn today() -> String {
    // Days since 1970-01-01 to a civil date (Howard Hinnant's algorithm).
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

fn writer(t: &Tensors, p: &Prepared) -> ModelWriter {
    let mut w = ModelWriter::new();
    for (n, s, v) in t {
        w.add(n, s, v.clone());
    }
    let f = p.data.mean.len();
    w.add("norm.mean", &[f], p.data.mean.clone());
    w.add("norm.std", &[f], p.data.std.clone());
    w
}

/// The model of tensors `t` without seed states (for checks while training).
pub fn unseeded_model(
    c: &TrainConfig,
    p: &Prepared,
    control: Option<&ControlSpec>,
    t: &Tensors,
) -> Result<dfn::Model, String> {
    let man = manifest(c, p, control, "", 0.0);
    dfn::Model::from_bytes(&writer(t, p).to_bytes(&man)).map_err(|e| e.to_string())
}

/// The model file's bytes: tensors + normalisation, then one seed state per class, primed by
/// the runtime itself on the first `seed_prefix_frames` frames of the longest training clip of
/// that class (so seed states are exactly what `Character::prime` produces).
pub fn seeded_bytes(
    c: &TrainConfig,
    p: &Prepared,
    control: Option<&ControlSpec>,
    t: &Tensors,
    command: &str,
    wall_s: f64,
) -> Result<Vec<u8>, String> {
    let man = manifest(c, p, control, command, wall_s);
    let bytes = writer(t, p).to_bytes(&man);
    let model = Arc::new(dfn::Model::from_bytes(&bytes).map_err(|e| e.to_string())?);
    let mut w = writer(t, p);
    let mut seeds = Vec::new();
    for (class, clip) in p.seed_clips() {
        let n = c.seed_prefix_frames.min(clip.frames());
        let j = p.data.skeleton.len();
        let start = dfn::Start::Prefix {
            rotations: &clip.rotations[..n * j],
            hips: &clip.hips[..n],
        };
        let options = dfn::CharacterOptions {
            start,
            ..Default::default()
        };
        let ch = dfn::Character::new(model.clone(), &options).map_err(|e| e.to_string())?;
        let tensor = format!("seed.{class}");
        w.add(
            &tensor,
            &[c.dims.h_layers, c.dims.h],
            ch.gru_state().to_vec(),
        );
        seeds.push(SeedStateEntry {
            name: class.to_string(),
            class: class.to_string(),
            tensor,
            source: format!("{}/{} frames 0..{n}", clip.family, clip.name),
        });
    }
    let mut man = man;
    man.seed_states = seeds;
    Ok(w.to_bytes(&man))
}

/// Write the model ([`seeded_bytes`]) to `out` and check that it loads.
pub fn export(
    c: &TrainConfig,
    p: &Prepared,
    control: Option<&ControlSpec>,
    t: &Tensors,
    command: &str,
    wall_s: f64,
    out: &Path,
) -> Result<(), String> {
    write_model(&seeded_bytes(c, p, control, t, command, wall_s)?, out)
}

/// Write a model file's `bytes` to `out` (its directory made) and check that it loads.
fn write_model(bytes: &[u8], out: &Path) -> Result<(), String> {
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    std::fs::write(out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    dfn::Model::load(out).map_err(|e| e.to_string())?;
    Ok(())
}

/// Write the kept checkpoint's model file `kept` (its tensors and seed states, made by
/// [`seeded_bytes`] during selection) to `out` with the provenance of this run: `command`,
/// `wall_s` and `note` appended to the notes. Checks that it loads.
#[allow(clippy::too_many_arguments)]
pub fn export_kept(
    c: &TrainConfig,
    p: &Prepared,
    control: Option<&ControlSpec>,
    kept: &Path,
    command: &str,
    wall_s: f64,
    note: &str,
    out: &Path,
) -> Result<(), String> {
    let f = dfn::model::ModelFile::load(kept).map_err(|e| format!("{}: {e}", kept.display()))?;
    let mut man = f.manifest.clone();
    man.provenance = manifest(c, p, control, command, wall_s).provenance;
    man.provenance.notes.push_str(note);
    write_model(&f.to_bytes_with(&man), out)
}
