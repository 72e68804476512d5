//! End to end: `--quick` evaluation of the fixture model and the data check, on the real data
//! (skipped when the data directory is absent).

use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::{EvalOptions, datacheck, report, run};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The data of `families` (every family of the data directory when empty).
fn data(families: &[&str]) -> Option<dfn_train::data::Dataset> {
    let dir = data_dir();
    if !dir.join("cmu").join("index.tsv").exists() {
        eprintln!("skipping: DFN data not found at {}", dir.display());
        return None;
    }
    let opt = DataOptions {
        families: families.iter().map(|f| f.to_string()).collect(),
        ..DataOptions::default()
    };
    Some(load(&dir, &opt).expect("the data loads"))
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dfn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn assert_png(p: &Path) {
    let b = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(
        b.len() > 100 && &b[..8] == b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        p.display()
    );
}

#[test]
fn quick_eval_of_the_fixture_writes_json_and_pngs() {
    // The CMU families: they have no idle class, so the fixture's idle seed is evaluated
    // against all classes (with ACCAD's idle clips it would be evaluated against those).
    let Some(ds) = data(&["cmu", "cmu_daz"]) else {
        return;
    };
    let model = Arc::new(dfn::fixture::dfn_sized_model());
    let dir = out_dir("eval-quick");
    let opts = EvalOptions::quick(&dir);
    let t = std::time::Instant::now();
    let rep = run(model, Path::new("fixture"), &ds, &data_dir(), &opts).expect("eval runs");
    eprintln!("quick eval in {:.1} s", t.elapsed().as_secs_f64());
    // Valid JSON with the schema, one start per seed state, every figure present.
    let text = std::fs::read_to_string(dir.join("eval.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).expect("eval.json is valid JSON");
    assert_eq!(v["schema"], report::SCHEMA);
    assert_eq!(v["model"]["fixture"], true);
    let starts = v["starts"].as_array().unwrap();
    assert_eq!(starts.len(), 2);
    for s in starts {
        for k in [
            "stability",
            "diversity",
            "realism",
            "foot_skating",
            "transitions",
            "fig9",
        ] {
            assert!(s.get(k).is_some(), "start {} has no {k}", s["name"]);
        }
        assert_eq!(s["stability"]["total"]["ticks"], 2 * 600);
        assert!(s["diversity"]["apd_1s"].as_f64().is_some());
        assert!(s["realism"]["fd_floor"].as_f64().unwrap() >= 0.0);
        assert!(
            s["realism"]["fd_ceiling"].as_f64().unwrap()
                > s["realism"]["fd_floor"].as_f64().unwrap()
        );
    }
    assert_eq!(starts[1]["data_class"], "walk");
    assert_eq!(
        starts[0]["data_class"], "all",
        "the fixture's idle has no data class"
    );
    assert_eq!(v["targets"].as_array().unwrap().len(), rep.targets.len());
    assert!(
        !rep.all_pass,
        "a random-weight fixture should not pass every target"
    );
    // Every listed plot exists and is a PNG.
    assert!(rep.plots.len() >= 10, "{:?}", rep.plots);
    for p in &rep.plots {
        assert_png(&dir.join(p));
    }
    assert!(report::targets_table(&rep).contains("FAIL"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn data_check_summarises_and_renders() {
    let Some(ds) = data(&[]) else { return };
    let (classes, families) = datacheck::summarize(&ds);
    let clips: usize = classes.iter().map(|c| c.clips).sum();
    assert_eq!(clips, ds.clips.len());
    assert!(families.iter().any(|f| f.family == "cmu"));
    let text = datacheck::table(&classes, &families);
    assert!(text.contains("walk") && text.contains("total"));
    let dir = out_dir("data-check");
    let files = datacheck::render(&ds, &dir).unwrap();
    let pngs: Vec<_> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .collect();
    // data-check.png and one class strip per family.
    assert_eq!(pngs.len(), 1 + families.iter().filter(|f| f.mapped).count());
    for f in pngs {
        assert_png(f);
    }
    let json = std::fs::read_to_string(dir.join("data-check.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["classes"].as_array().is_some_and(|c| !c.is_empty()));
    let md = std::fs::read_to_string(dir.join("data-check.md")).unwrap();
    assert!(md.contains("| walk |") && md.contains("**total**"));
    let _ = std::fs::remove_dir_all(&dir);
}
