//! Where rollouts start: the model's seed states and an optional primed prefix, each paired
//! with the data class its figures are compared against.

use super::EvalOptions;
use super::datastats::{ALL, DataStats};
use super::prefix::LoadedPrefix;
use dfn::{Character, Model};
use std::sync::Arc;

/// Where a rollout starts.
#[derive(Clone, Debug)]
pub enum StartKind {
    /// A named seed state of the model (index).
    SeedState(usize),
    /// A prefix primed with `dfn::Start::Prefix`.
    Prefix(Arc<LoadedPrefix>),
}

/// One starting point of rollouts.
#[derive(Clone, Debug)]
pub struct Start {
    /// Name (seed-state name, or `prefix`).
    pub name: String,
    /// How to start.
    pub kind: StartKind,
    /// The class the model's manifest gives (`seed_states[i].class`; `-` for a prefix).
    pub model_class: String,
    /// The data class compared against (the model class when the data has it, else `all`).
    pub data_class: String,
}

impl Start {
    /// A character at this start with `rng_seed`, the options' temperature and foot lock
    /// (the lock only when the model has foot contacts), having generated at least one tick
    /// (the first tick after the start runs with these settings).
    pub fn character(
        &self,
        model: &Arc<Model>,
        rng_seed: u64,
        opts: &EvalOptions,
    ) -> Result<Character, String> {
        self.character_with(model, rng_seed, opts, dfn::Control::NONE)
    }

    /// [`character`](Self::character) with `control` from the first tick on
    /// (`CharacterOptions::control`; the default asks for nothing).
    pub fn character_with(
        &self,
        model: &Arc<Model>,
        rng_seed: u64,
        opts: &EvalOptions,
        control: dfn::Control,
    ) -> Result<Character, String> {
        let start = match &self.kind {
            StartKind::SeedState(i) => dfn::Start::SeedState(*i),
            StartKind::Prefix(p) => dfn::Start::Prefix {
                rotations: &p.rotations,
                hips: &p.hips,
            },
        };
        let options = dfn::CharacterOptions {
            start,
            // Offset 0 keeps the standard seeds; any other moves every rollout to its own.
            rng_seed: rng_seed ^ opts.seed_offset.wrapping_mul(0x9e37_79b9_7f4a_7c15),
            temperature: opts.temperature,
            foot_lock: opts.foot_lock,
            control,
            command_tracking: opts.command_tracking,
            ..Default::default()
        };
        let mut c = Character::new(model.clone(), &options)
            .map_err(|e| format!("start {}: {e}", self.name))?;
        if c.ticks() == 0 {
            c.tick();
        }
        Ok(c)
    }
}

/// The starts of a model: every seed state, plus the prefix when given.
pub fn starts(model: &Model, stats: &DataStats, prefix: Option<Arc<LoadedPrefix>>) -> Vec<Start> {
    let mut v: Vec<Start> = model
        .manifest()
        .seed_states
        .iter()
        .enumerate()
        .map(|(i, s)| Start {
            name: s.name.clone(),
            kind: StartKind::SeedState(i),
            model_class: s.class.clone(),
            data_class: if stats.classes.contains_key(&s.class) {
                s.class.clone()
            } else {
                ALL.to_string()
            },
        })
        .collect();
    if let Some(p) = prefix {
        v.push(Start {
            name: "prefix".into(),
            kind: StartKind::Prefix(p),
            model_class: "-".into(),
            data_class: ALL.into(),
        });
    }
    v
}
