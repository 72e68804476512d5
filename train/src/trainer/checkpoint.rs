//! Checkpoints and resume: each stage writes `work_dir/{ae,traj,dyn}.ckpt` (the `.dfn`
//! container, `step=N[;done]` in its notes) every `checkpoint_every` steps and at its end;
//! `--resume` skips finished stages and restarts one in progress at its last checkpoint. Also
//! the `init` model a fine-tuning run starts from (`docs/training.md`).

use super::select::Scored;
use crate::config::TrainConfig;
use crate::nets::{Tensors, file_tensors};
use std::path::{Path, PathBuf};

/// Paths of a run.
pub struct Run {
    /// Work directory.
    pub dir: PathBuf,
}

/// How a stage begins when it resumes.
pub(super) enum Resumed {
    /// The checkpoint is of the finished stage: its tensors.
    Finished(Tensors),
    /// Continue training at this step.
    At(usize),
}

impl Run {
    fn ckpt(&self, stage: &str) -> PathBuf {
        self.dir.join(format!("{stage}.ckpt"))
    }

    /// Whether a run with `resume` continues `stage` (a checkpoint of it is in the work dir).
    pub(super) fn continues(&self, stage: &str, resume: bool) -> bool {
        resume && self.ckpt(stage).exists()
    }

    /// With `resume` and a checkpoint of `stage` in the work dir: load it with `load` and say
    /// where the stage stands. `None` (nothing loaded) otherwise.
    pub(super) fn resume(
        &self,
        stage: &str,
        resume: bool,
        load: impl FnOnce(&Tensors) -> Result<(), String>,
    ) -> Result<Option<Resumed>, String> {
        if !resume {
            return Ok(None);
        }
        let Some((step, done, t)) = read_ckpt(&self.ckpt(stage)) else {
            return Ok(None);
        };
        load(&t)?;
        if done {
            eprintln!("[{stage}] done in checkpoint, skipping");
            return Ok(Some(Resumed::Finished(t)));
        }
        eprintln!("[{stage}] resuming at step {step}");
        Ok(Some(Resumed::At(step)))
    }

    /// After `step` of a stage that runs to `end`: write a mid-stage checkpoint of the
    /// `tensors` when one is due (every `checkpoint_every` steps, not at `end`, which writes
    /// its own).
    pub(super) fn checkpoint_after(
        &self,
        stage: &str,
        c: &TrainConfig,
        step: usize,
        end: usize,
        tensors: impl FnOnce() -> Tensors,
    ) {
        if (step + 1).is_multiple_of(c.checkpoint_every) && step + 1 < end {
            self.save(stage, c, &tensors(), step + 1, false);
        }
    }

    /// Write the checkpoint of `stage` at `step` (`done`: the stage is finished). A failed
    /// write leaves the previous checkpoint in place.
    pub(super) fn save(&self, stage: &str, c: &TrainConfig, t: &Tensors, step: usize, done: bool) {
        let notes = format!("step={step}{}", if done { ";done" } else { "" });
        self.write(stage, c, t, notes);
    }

    /// Write the scored checkpoint `name` (the best of a selection, `docs/training.md`).
    pub(super) fn save_scored(&self, name: &str, c: &TrainConfig, t: &Tensors, s: Scored) {
        let notes = format!("step={};score={}", s.step, s.score);
        self.write(name, c, t, notes);
    }

    /// The scored checkpoint `name`, if there is a readable one.
    pub(super) fn scored(&self, name: &str) -> Option<(Scored, Tensors)> {
        let (notes, t) = read_notes(&self.ckpt(name))?;
        let s = Scored {
            step: note_field(&notes, "step")?.parse().ok()?,
            score: note_field(&notes, "score")?.parse().ok()?,
        };
        Some((s, t))
    }

    /// Remove the checkpoint `name` (a stale one of an earlier run), if there is one.
    pub(super) fn remove(&self, name: &str) {
        let _ = std::fs::remove_file(self.ckpt(name));
    }

    fn write(&self, stage: &str, c: &TrainConfig, t: &Tensors, notes: String) {
        let path = self.ckpt(stage);
        let mut w = dfn::model::ModelWriter::new();
        for (n, s, v) in t {
            w.add(n, s, v.clone());
        }
        let dims = c.dims.dims(dfn::skeleton::canonical::NAMES.len(), 0);
        let mut man = dfn::fixture::manifest(dims, &[]);
        man.name = format!("checkpoint of {}", c.name);
        man.provenance.notes = notes;
        let tmp = path.with_extension("tmp");
        if w.write(&man, &tmp).is_ok() {
            let _ = std::fs::rename(&tmp, &path);
        }
    }
}

/// The tensors a model's `export` writes.
pub(super) fn exported(export: impl FnOnce(&mut Tensors)) -> Tensors {
    let mut t = Tensors::new();
    export(&mut t);
    t
}

/// A checkpoint's notes (`key=value` fields and flags, `;`-separated) and tensors.
fn read_notes(path: &Path) -> Option<(String, Tensors)> {
    let f = dfn::model::ModelFile::load(path).ok()?;
    let t = file_tensors(&f);
    Some((f.manifest.provenance.notes, t))
}

/// The value of the field `key` in checkpoint notes.
fn note_field<'a>(notes: &'a str, key: &str) -> Option<&'a str> {
    notes
        .split(';')
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
}

/// Where a stage's checkpoint stands: step, finished, tensors.
fn read_ckpt(path: &Path) -> Option<(usize, bool, Tensors)> {
    let (notes, t) = read_notes(path)?;
    let step = note_field(&notes, "step")?.parse().ok()?;
    let done = notes.contains("done");
    Some((step, done, t))
}

/// The tensors of the config's `init` model, if it names one.
pub(super) fn init_tensors(c: &TrainConfig) -> Result<Option<Tensors>, String> {
    let Some(path) = &c.init else {
        return Ok(None);
    };
    let f =
        dfn::model::ModelFile::load(Path::new(path)).map_err(|e| format!("init {path}: {e}"))?;
    eprintln!("init: networks from {path}");
    Ok(Some(file_tensors(&f)))
}
