//! Selection (`docs/training.md`): the score a checkpoint of the dynamics stage gets, the mean
//! weighted sum of the target credits of quick `dfn eval`s of the model it makes under several
//! sets of RNG seeds, and the choice among candidates.

use super::Prepared;
use crate::config::{Favour, SELECT_SEED_OFFSET, SelectConfig, TrainConfig};
use crate::eval::datastats::{self, DataStats};
use crate::eval::report::TargetRow;
use crate::eval::{self, EvalOptions};
use crate::export;
use crate::nets::Tensors;
use dfn::model::ControlSpec;
use std::path::Path;
use std::sync::Arc;

/// A scored checkpoint: its step and score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    /// Dynamics step of the checkpoint.
    pub step: usize,
    /// Mean weighted credit over the selection's evaluations ([`score`]).
    pub score: f64,
}

impl Scored {
    /// Whether `self` is to be kept over `best` (the later of equal scores: it trained longer).
    pub fn beats(&self, best: Option<&Scored>) -> bool {
        best.is_none_or(|b| self.score >= b.score)
    }
}

/// The data statistics every score evaluates against (computed once for the whole stage).
pub fn data_stats(p: &Prepared) -> Result<DataStats, String> {
    datastats::compute(&p.data, crate::data::facing(), crate::data::RATE_HZ)
}

/// Score the networks `t` (every stage's tensors) as the model they export: quick evaluations
/// on one thread, under `sel.evaluations` seed sets, against `stats` ([`data_stats`]), in
/// `dir` (their `eval.json` is kept, the last one's). The score is the mean over the
/// evaluations of the targets' credits, each weighted by `sel.favour`. With `sel.keep`, the
/// model is written to `dir/step<step>.dfn`.
#[allow(clippy::too_many_arguments)]
pub fn score(
    step: usize,
    c: &TrainConfig,
    p: &Prepared,
    control: Option<&ControlSpec>,
    t: &Tensors,
    sel: &SelectConfig,
    stats: &DataStats,
    dir: &Path,
) -> Result<f64, String> {
    let bytes = export::seeded_bytes(c, p, control, t, "selection", 0.0)?;
    if sel.keep {
        let path = dir.join(format!("step{step}.dfn"));
        std::fs::create_dir_all(dir)
            .and_then(|()| std::fs::write(&path, &bytes))
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let model = Arc::new(dfn::Model::from_bytes(&bytes).map_err(|e| e.to_string())?);
    let data_dir = crate::data::data_dir();
    let n = sel.evaluations.max(1);
    let mut total = 0.0;
    for i in 0..n {
        let opts = EvalOptions {
            threads: 1,
            plots: false,
            seed_offset: SELECT_SEED_OFFSET + i as u64,
            ..sel.sizes.options(dir)
        };
        let rep = eval::run_with_stats(
            model.clone(),
            Path::new("selection"),
            &p.data,
            &data_dir,
            stats,
            &opts,
        )?;
        total += weighted_credit(&rep.targets, sel.favour.as_ref());
    }
    Ok(total / n as f64)
}

/// The targets' credits summed, each weighted by `favour` (once without).
pub fn weighted_credit(targets: &[TargetRow], favour: Option<&Favour>) -> f64 {
    targets
        .iter()
        .map(|t| t.credit * favour.map_or(1.0, |f| f.weight_of(&t.figure)))
        .sum()
}

/// The candidate to export: the highest score, the lowest index among equals. `None` when
/// there is no candidate.
pub fn best_candidate(scores: &[Option<Scored>]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, s) in scores.iter().enumerate() {
        let v = s.map_or(f64::NEG_INFINITY, |s| s.score);
        if best.is_none_or(|(_, b)| v > b) {
            best = Some((k, v));
        }
    }
    best.map(|(k, _)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(step: usize, score: f64) -> Option<Scored> {
        Some(Scored { step, score })
    }

    #[test]
    fn later_checkpoints_win_ties_and_earlier_candidates_win_ties() {
        assert!(s(3000, 60.0).unwrap().beats(None));
        assert!(s(3250, 60.0).unwrap().beats(s(3000, 60.0).as_ref()));
        assert!(!s(3250, 59.5).unwrap().beats(s(3000, 60.0).as_ref()));
        assert_eq!(best_candidate(&[s(5000, 61.0), s(4750, 63.0)]), Some(1));
        assert_eq!(best_candidate(&[s(5000, 63.0), s(4750, 63.0)]), Some(0));
        assert_eq!(best_candidate(&[None, s(4750, 1.0)]), Some(1));
        assert_eq!(best_candidate(&[]), None);
    }

    fn row(figure: &str, credit: f64) -> TargetRow {
        TargetRow {
            start: "control".into(),
            figure: figure.into(),
            value: String::new(),
            target: String::new(),
            pass: credit == 1.0,
            credit,
        }
    }

    #[test]
    fn favoured_figures_count_their_weight() {
        let rows = [
            row("walk: speed error", 0.5),
            row("circle:3: progress", 1.0),
            row("run: speed error", 0.25),
        ];
        assert_eq!(weighted_credit(&rows, None), 1.75);
        let f = Favour {
            figures: vec!["walk: ".into(), "circle:".into()],
            weight: 3.0,
        };
        assert_eq!(weighted_credit(&rows, Some(&f)), 1.5 + 3.0 + 0.25);
    }
}
