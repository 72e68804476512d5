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
    assert_eq!(model.manifest().provenance.command, "smoke test");
    let mut ch = dfn::Character::new(model, 0, 1).unwrap();
    for _ in 0..300 {
        ch.tick();
    }
    assert!(ch.world_positions().iter().flatten().all(|v| v.is_finite()));
    assert_eq!(ch.fault_ticks(), 0);
    // Resume: finished stages are skipped and the export is reproduced.
    let again = dfn_train::trainer::train(&c, "smoke test", true).unwrap();
    assert!(dfn::Model::load(&again).is_ok());
    let _ = std::fs::remove_dir_all(&work);
}
