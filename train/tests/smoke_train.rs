//! CI smoke training: a few dozen steps of every stage on a small slice of the data; the losses
//! must fall, and the exported model must load and stream finite poses.

use dfn_train::config::TrainConfig;
use std::sync::Arc;

#[test]
fn smoke_training_losses_fall_and_model_streams() {
    let dir = dfn_train::data::data_dir();
    if !dir.join("cmu/index.tsv").exists() {
        eprintln!(
            "skipping: DFN data not found at {} (set DFN_DATA_DIR)",
            dir.display()
        );
        return;
    }
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/smoke.ron")).unwrap();
    let mut c = TrainConfig::from_ron(&text).unwrap();
    let work = std::env::temp_dir().join(format!("dfn-smoke-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    c.work_dir = work.display().to_string();
    c.out = work.join("smoke.dfn").display().to_string();
    let out = dfn_train::trainer::train(&c, "smoke test", false).unwrap();
    for stage in ["ae", "traj", "dyn"] {
        let (first, last) =
            dfn_train::trainer::loss_trend(&work.join(format!("loss_{stage}.csv"))).unwrap();
        eprintln!("{stage}: {first:.4} -> {last:.4}");
        assert!(last < first, "{stage} loss did not fall: {first} -> {last}");
    }
    let model = Arc::new(dfn::Model::load(&out).unwrap());
    assert!(model.seed_state_count() >= 2);
    // The smoke config trains with control: one style per class, ranges from the data.
    let ctl = model.control().expect("the smoke model has control");
    assert_eq!(ctl.styles.len(), model.seed_state_count());
    assert_eq!(model.dims().control, ctl.styles.len() + 6);
    assert!(
        ctl.styles
            .iter()
            .all(|s| s.speed[0] <= s.speed[1] && s.minutes > 0.0)
    );
    assert_eq!(model.manifest().provenance.command, "smoke test");
    let options = dfn::CharacterOptions {
        rng_seed: 1,
        ..Default::default()
    };
    let mut ch = dfn::Character::new(model, &options).unwrap();
    for _ in 0..300 {
        ch.tick();
    }
    assert!(ch.world_positions().iter().flatten().all(|v| v.is_finite()));
    assert_eq!(ch.fault_ticks(), 0);
    // Resume: finished stages are skipped and the export is reproduced.
    let again = dfn_train::trainer::train(&c, "smoke test", true).unwrap();
    assert!(dfn::Model::load(&again).is_ok());
    fine_tune_keeps_frozen_stages(&c, &out, &work);
    selection_exports_the_best_scored_candidate(&c, &work);
    let _ = std::fs::remove_dir_all(&work);
}

/// `init` from the exported model with the AE and seq2seq at 0 steps and a few dynamics steps
/// with the prior-path and prior-rollout terms: the frozen networks come out bit-identical, the
/// dynamics change, both losses are logged, and the config's sampling lands in the manifest.
fn fine_tune_keeps_frozen_stages(
    base: &TrainConfig,
    init: &std::path::Path,
    work: &std::path::Path,
) {
    let mut c = base.clone();
    let dir = work.join("fine");
    c.work_dir = dir.display().to_string();
    c.out = dir.join("fine.dfn").display().to_string();
    c.init = Some(init.display().to_string());
    c.ae.steps = 0;
    c.traj.steps = 0;
    c.dynamics.stage.steps = 10;
    c.dynamics.prior_path = Some(0.1);
    c.dynamics.prior_rollout = Some((0.05, 4));
    let sampling = dfn::model::Sampling {
        future: 0.8,
        current: 0.0,
    };
    c.sampling = Some(sampling);
    let out = dfn_train::trainer::train(&c, "fine-tune test", false).unwrap();
    let (a, b) = (
        dfn::model::ModelFile::load(init).unwrap(),
        dfn::model::ModelFile::load(&out).unwrap(),
    );
    let frozen = ["pose_enc.", "dec_quat.", "dec_vel.", "traj_enc."];
    let mut changed = 0;
    for e in &a.manifest.tensors {
        if e.name.starts_with("seed.") {
            continue;
        }
        let (x, y) = (a.tensor(&e.name).unwrap(), b.tensor(&e.name).unwrap());
        if frozen.iter().any(|p| e.name.starts_with(p)) {
            assert_eq!(x, y, "{} changed", e.name);
        } else if x != y {
            changed += 1;
        }
    }
    assert!(changed > 0, "fine-tuning changed no dynamics tensor");
    assert_eq!(b.manifest.sampling, Some(sampling));
    let log = std::fs::read_to_string(dir.join("loss_dyn.csv")).unwrap();
    let head: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    for name in ["nll_prior", "nll_rollout"] {
        let col = head.iter().position(|h| *h == name).unwrap();
        let last = log.lines().last().unwrap().split(',').nth(col).unwrap();
        let last: f64 = last.parse().unwrap();
        assert!(last.is_finite() && last > 0.0, "{name} {last}");
    }
}

/// Selection: two candidates side by side, scored at steps 20 and 30 by one quick evaluation
/// each; the model carries the dynamics of the best-scored checkpoint, a resumed run exports
/// the same, and a second run from scratch gives the same tensors (the threads' timing does
/// not enter). Then the same run resumed with two finalists exports the kept file of the
/// finalist that met the most targets.
fn selection_exports_the_best_scored_candidate(base: &TrainConfig, work: &std::path::Path) {
    let run = |dir: &std::path::Path, resume: bool| run_selection(base, dir, resume, 0);
    let dir = work.join("select");
    let model = run(&dir, false);
    let best = |name: &str| {
        let f = dfn::model::ModelFile::load(&dir.join(format!("{name}.ckpt"))).unwrap();
        let notes = f.manifest.provenance.notes.clone();
        let score: f64 = notes.split("score=").nth(1).unwrap().parse().unwrap();
        (score, f)
    };
    let (s0, f0) = best("dyn-best");
    let (s1, f1) = best("dyn1-best");
    eprintln!("selection scores: {s0} {s1}");
    let chosen = if s1 > s0 { &f1 } else { &f0 };
    // Every scored checkpoint's model is kept; the chosen one's is the exported model.
    let notes = &chosen.manifest.provenance.notes;
    let best_step: usize = notes[5..].split(';').next().unwrap().parse().unwrap();
    let candidate = if s1 > s0 { "dyn1" } else { "dyn" };
    for k in ["dyn", "dyn1"] {
        for step in [20, 30] {
            let p = dir.join("select").join(k).join(format!("step{step}.dfn"));
            let kept = dfn::model::ModelFile::load(&p).unwrap();
            if k == candidate && step == best_step {
                for e in &model.manifest.tensors {
                    assert_eq!(
                        kept.tensor(&e.name).unwrap(),
                        model.tensor(&e.name).unwrap()
                    );
                }
            }
        }
    }
    let other = if s1 > s0 { &f0 } else { &f1 };
    let mut differs = false;
    for e in &chosen.manifest.tensors {
        let x = chosen.tensor(&e.name).unwrap();
        assert_eq!(model.tensor(&e.name).unwrap(), x, "{}", e.name);
        differs |= other.tensor(&e.name).unwrap() != x;
    }
    assert!(differs, "the two candidates trained the same weights");
    let same_tensors = |a: &dfn::model::ModelFile, b: &dfn::model::ModelFile| {
        a.manifest
            .tensors
            .iter()
            .all(|e| a.tensor(&e.name).unwrap() == b.tensor(&e.name).unwrap())
    };
    assert!(
        same_tensors(&model, &run(&dir, true)),
        "resume exported other tensors"
    );
    assert!(
        same_tensors(&model, &run(&work.join("select-again"), false)),
        "a second run from scratch differs"
    );
    // Two finalists of the four kept checkpoints, evaluated at full size.
    let finalist = run_selection(base, &dir, true, 2);
    let tsv = std::fs::read_to_string(dir.join("select/final/finalists.tsv")).unwrap();
    let rows: Vec<Vec<&str>> = tsv
        .lines()
        .skip(1)
        .map(|l| l.split('\t').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{tsv}");
    let won = rows
        .iter()
        .find(|r| r[5] == "true")
        .expect("an exported finalist");
    let most = rows.iter().map(|r| r[3].parse::<usize>().unwrap()).max();
    assert_eq!(won[3].parse::<usize>().ok(), most, "{tsv}");
    let kept = dir
        .join("select")
        .join(won[0])
        .join(format!("step{}.dfn", won[1]));
    let kept = dfn::model::ModelFile::load(&kept).unwrap();
    assert!(same_tensors(&finalist, &kept), "not the finalist's tensors");
    let prov = &finalist.manifest.provenance;
    assert_eq!(prov.command, "selection test");
    assert!(prov.notes.contains("the finalist"), "{}", prov.notes);
}

/// The selection run of [`selection_exports_the_best_scored_candidate`] in `dir`, with
/// `finalists`.
fn run_selection(
    base: &TrainConfig,
    dir: &std::path::Path,
    resume: bool,
    finalists: usize,
) -> dfn::model::ModelFile {
    let mut c = base.clone();
    c.work_dir = dir.display().to_string();
    c.out = dir.join("select.dfn").display().to_string();
    c.dynamics.select = Some(dfn_train::config::SelectConfig {
        candidates: 2,
        from_step: 20,
        evaluations: 1,
        favour: Some(dfn_train::config::Favour {
            figures: vec!["walk: ".into()],
            weight: 3.0,
        }),
        sizes: dfn_train::eval::EvalSizes::Quick,
        keep: true,
        finalists,
    });
    let out = dfn_train::trainer::train(&c, "selection test", resume).unwrap();
    dfn::model::ModelFile::load(&out).unwrap()
}
