//! Selection (`docs/training.md`): the score a checkpoint of the dynamics stage gets, the mean
//! weighted sum of the target credits of quick `dfn eval`s of the model it makes under several
//! sets of RNG seeds, and the choice among candidates.

use super::Prepared;
use crate::config::{FINAL_SEED_OFFSET, Favour, SELECT_SEED_OFFSET, SelectConfig, TrainConfig};
use crate::eval::datastats::{self, DataStats};
use crate::eval::report::TargetRow;
use crate::eval::{self, EvalOptions};
use crate::export;
use crate::nets::Tensors;
use dfn::model::ControlSpec;
use std::path::{Path, PathBuf};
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
    let kept = dir.join(format!("step{step}.dfn"));
    if sel.keep {
        std::fs::create_dir_all(dir)
            .and_then(|()| std::fs::write(&kept, &bytes))
            .map_err(|e| format!("{}: {e}", kept.display()))?;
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
    let score = total / n as f64;
    if sel.keep {
        let path = kept.with_extension("score");
        std::fs::write(&path, format!("{score}\n"))
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(score)
}

/// A kept checkpoint (`select/<candidate>/step<N>.dfn` and its `.score`).
#[derive(Clone, Debug, PartialEq)]
pub struct Kept {
    /// The candidate's name (`dyn`, `dyn1`, ...).
    pub candidate: String,
    /// Its score.
    pub scored: Scored,
    /// The model file.
    pub path: PathBuf,
}

/// Every kept checkpoint of the candidates `names` under `root` (the work directory's
/// `select/`) that has a score, best score first (ties: the later step, then the earlier
/// candidate). Files of an earlier run are not there: a candidate that starts afresh empties
/// its directory, and a resumed one rewrites each step it scores.
pub fn kept(root: &Path, names: &[String]) -> Vec<Kept> {
    let mut all = Vec::new();
    for name in names {
        let Ok(entries) = std::fs::read_dir(root.join(name)) else {
            continue;
        };
        for e in entries.flatten() {
            let path = e.path();
            let Some(step) = path
                .file_name()
                .and_then(|f| f.to_str())
                .and_then(|f| f.strip_prefix("step")?.strip_suffix(".dfn"))
                .and_then(|n| n.parse::<usize>().ok())
            else {
                continue;
            };
            let Some(score) = std::fs::read_to_string(path.with_extension("score"))
                .ok()
                .and_then(|s| s.trim().parse::<f64>().ok())
            else {
                continue;
            };
            all.push(Kept {
                candidate: name.clone(),
                scored: Scored { step, score },
                path,
            });
        }
    }
    let rank = |k: &Kept| names.iter().position(|n| *n == k.candidate);
    all.sort_by(|a, b| {
        b.scored
            .score
            .total_cmp(&a.scored.score)
            .then(b.scored.step.cmp(&a.scored.step))
            .then(rank(a).cmp(&rank(b)))
    });
    all
}

/// A finalist's full evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Final {
    /// The checkpoint.
    pub kept: Kept,
    /// Targets met.
    pub passed: usize,
    /// Their weighted credit ([`weighted_credit`]).
    pub credit: f64,
}

/// Evaluate the `sel.finalists` best of `kept` ([`kept`]) at `dfn eval`'s full sizes under
/// the seed set [`FINAL_SEED_OFFSET`] on `threads` threads, each into `root/final/`, and return
/// them with the index of the one to export: the most targets met, ties the higher weighted
/// credit, then the earlier (better-scored) finalist. A summary is written to
/// `root/final/finalists.tsv`.
pub fn finalists(
    p: &Prepared,
    stats: &DataStats,
    sel: &SelectConfig,
    kept: &[Kept],
    root: &Path,
    threads: usize,
) -> Result<(Vec<Final>, usize), String> {
    let data_dir = crate::data::data_dir();
    let mut out = Vec::new();
    for k in kept.iter().take(sel.finalists) {
        let model = dfn::Model::load(&k.path).map_err(|e| format!("{}: {e}", k.path.display()))?;
        let dir = root
            .join("final")
            .join(format!("{}-step{}", k.candidate, k.scored.step));
        let opts = EvalOptions {
            threads: threads.max(1),
            plots: false,
            seed_offset: FINAL_SEED_OFFSET,
            ..EvalOptions::full(&dir)
        };
        let rep = eval::run_with_stats(Arc::new(model), &k.path, &p.data, &data_dir, stats, &opts)?;
        let f = Final {
            kept: k.clone(),
            passed: rep.targets.iter().filter(|t| t.pass).count(),
            credit: weighted_credit(&rep.targets, sel.favour.as_ref()),
        };
        eprintln!(
            "[select] finalist {} step {} (score {:.2}): {} of {} targets met, credit {:.2}",
            k.candidate,
            k.scored.step,
            k.scored.score,
            f.passed,
            rep.targets.len(),
            f.credit
        );
        out.push(f);
    }
    let Some(best) = best_final(&out) else {
        return Err("no kept checkpoint with a score to take finalists from".into());
    };
    let mut tsv = String::from("candidate\tstep\tscore\tpassed\tcredit\texported\n");
    for (i, f) in out.iter().enumerate() {
        tsv.push_str(&format!(
            "{}\t{}\t{}\t{}\t{}\t{}\n",
            f.kept.candidate,
            f.kept.scored.step,
            f.kept.scored.score,
            f.passed,
            f.credit,
            i == best
        ));
    }
    let path = root.join("final").join("finalists.tsv");
    std::fs::create_dir_all(root.join("final"))
        .and_then(|()| std::fs::write(&path, tsv))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((out, best))
}

/// The finalist to export: the most targets met, ties the higher credit, then the earlier one.
pub fn best_final(finals: &[Final]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, f) in finals.iter().enumerate() {
        let better = best.is_none_or(|b| {
            let b = &finals[b];
            (f.passed, f.credit) > (b.passed, b.credit)
        });
        if better {
            best = Some(i);
        }
    }
    best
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

    #[test]
    fn kept_checkpoints_rank_by_score_and_need_one() {
        let root = std::env::temp_dir().join(format!("dfn-kept-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let put = |cand: &str, step: usize, score: Option<&str>| {
            let d = root.join(cand);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join(format!("step{step}.dfn")), b"").unwrap();
            if let Some(s) = score {
                std::fs::write(d.join(format!("step{step}.score")), s).unwrap();
            }
        };
        put("dyn", 3000, Some("110.5\n"));
        put("dyn", 3250, Some("121\n"));
        put("dyn1", 3250, Some("121\n"));
        put("dyn1", 3500, Some("121"));
        put("dyn1", 3750, None);
        put("dyn1", 4000, Some("not a number"));
        std::fs::write(root.join("dyn").join("eval.json"), b"{}").unwrap();
        let names = ["dyn".to_string(), "dyn1".to_string(), "dyn2".to_string()];
        let got: Vec<(String, usize, f64)> = kept(&root, &names)
            .into_iter()
            .map(|k| (k.candidate, k.scored.step, k.scored.score))
            .collect();
        let _ = std::fs::remove_dir_all(&root);
        let want = [
            ("dyn1", 3500, 121.0),
            ("dyn", 3250, 121.0),
            ("dyn1", 3250, 121.0),
            ("dyn", 3000, 110.5),
        ];
        let want: Vec<(String, usize, f64)> = want
            .iter()
            .map(|&(c, s, v)| (c.to_string(), s, v))
            .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn the_finalist_meeting_most_targets_wins_then_credit_then_order() {
        let f = |passed: usize, credit: f64| Final {
            kept: Kept {
                candidate: "dyn".into(),
                scored: Scored {
                    step: 0,
                    score: 0.0,
                },
                path: PathBuf::new(),
            },
            passed,
            credit,
        };
        assert_eq!(
            best_final(&[f(60, 120.0), f(61, 110.0), f(59, 130.0)]),
            Some(1)
        );
        assert_eq!(best_final(&[f(60, 120.0), f(60, 121.0)]), Some(1));
        assert_eq!(best_final(&[f(60, 121.0), f(60, 121.0)]), Some(0));
        assert_eq!(best_final(&[]), None);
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
