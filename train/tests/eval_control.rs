//! End to end: the `--quick` evaluation of the tiny controllable fixture (random weights, so
//! its figures exercise the code paths, not the targets) on the ACCAD family of the real data
//! (it has both fixture styles, idle and walk, as classes; skipped when the data is absent).

use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::{EvalOptions, report, run};
use std::path::Path;
use std::sync::Arc;

#[test]
fn quick_eval_of_the_control_fixture_measures_every_control_figure() {
    let dir = data_dir();
    if !dir.join("accad").join("index.tsv").exists() {
        eprintln!("skipping: ACCAD data not found at {}", dir.display());
        return;
    }
    let opt = DataOptions {
        families: vec!["accad".into()],
        ..DataOptions::default()
    };
    let ds = load(&dir, &opt).expect("the data loads");
    let model = Arc::new(dfn::fixture::tiny_control_model());
    let out = std::env::temp_dir().join(format!("dfn-eval-control-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = EvalOptions::quick(&out);
    let t = std::time::Instant::now();
    let rep = run(model, Path::new("fixture"), &ds, &dir, &opts).expect("eval runs");
    eprintln!("quick control eval in {:.1} s", t.elapsed().as_secs_f64());
    let text = std::fs::read_to_string(out.join("eval.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let c = &v["control"];
    for k in [
        "seeds",
        "settle_s",
        "styles",
        "walk_style",
        "speed_tracking",
        "turning",
        "responsiveness",
        "paths",
        "style_adherence",
        "quality",
    ] {
        assert!(c.get(k).is_some(), "control has no {k}: {c}");
    }
    assert_eq!(c["seeds"], 2);
    assert_eq!(c["walk_style"], "walk");
    let finite = |x: &serde_json::Value, what: &str| {
        assert!(x.as_f64().is_some_and(f64::is_finite), "{what}: {x}");
    };
    // Speed tracking: only walk has locomotion (idle's top speed is 0.2 m/s).
    let sp = c["speed_tracking"].as_array().unwrap();
    assert_eq!(sp.len(), 1);
    assert_eq!(sp[0]["style"], "walk");
    assert_eq!(sp[0]["commands"].as_array().unwrap().len(), 2);
    finite(&sp[0]["mean_error"], "speed error");
    for cmd in sp[0]["commands"].as_array().unwrap() {
        assert_eq!(cmd["achieved"].as_array().unwrap().len(), 2);
        finite(&cmd["mean_achieved"], "achieved speed");
    }
    // Turning: walk moving and in place (its data starts at 0.3 m/s: no standing), idle in
    // place.
    let modes: Vec<(String, String)> = c["turning"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            finite(&t["mean_error_deg_s"], "turn error");
            (
                t["style"].as_str().unwrap().into(),
                t["mode"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(
        modes,
        vec![
            ("idle".to_string(), "in_place".to_string()),
            ("walk".to_string(), "moving".to_string()),
        ]
    );
    let r = &c["responsiveness"];
    finite(&r["mean_ticks_90"], "ticks 90");
    finite(&r["mean_ticks_180"], "ticks 180");
    assert_eq!(r["changes"].as_array().unwrap().len(), 3);
    let paths = c["paths"].as_array().unwrap();
    assert_eq!(paths.len(), 2);
    assert_eq!(paths[0]["path"], "circle:3");
    assert_eq!(paths[1]["path"], "eight:3");
    for p in paths {
        finite(&p["mean_distance"], "path mean");
        finite(&p["max_distance"], "path max");
        finite(&p["progress_ratio"], "path progress");
        assert!(p["max_distance"].as_f64() >= p["mean_distance"].as_f64());
    }
    let sa = &c["style_adherence"];
    let shares = sa["styles"].as_array().unwrap();
    assert_eq!(shares.len(), 2);
    for s in shares {
        assert!(s["data_class"].is_string(), "{s}");
        finite(&s["share"], "style share");
        assert!(s["windows"].as_u64().unwrap() >= 2);
        // The classifier's share of the held-out data's own windows of the style's class
        // (both styles have held-out clips in the data).
        let d = s["data_share"].as_f64().unwrap_or(f64::NAN);
        assert!((0.0..=1.0).contains(&d), "{s}");
        let w = &v["data"]["nn_held_out_windows"][s["style"].as_str().unwrap()];
        let (n, hit) = (w[0].as_u64().unwrap(), w[1].as_u64().unwrap());
        assert!(
            n > 0 && hit <= n && (hit as f64 / n as f64 - d).abs() < 1e-12,
            "{w}"
        );
    }
    // Quick: each style changed into once.
    assert_eq!(sa["changes"].as_array().unwrap().len(), 2);
    assert_eq!(sa["latency"].as_array().unwrap().len(), 2);
    for l in sa["latency"].as_array().unwrap() {
        finite(&l["mean_s"], "latency");
    }
    let held = sa["held_out"].as_array().unwrap();
    assert!(!held.is_empty());
    for h in held {
        finite(&h["share"], "held-out share");
    }
    let q = c["quality"].as_array().unwrap();
    assert_eq!(q.len(), 1);
    finite(&q[0]["accel"]["ratio"], "accel ratio");
    // The targets table has the control rows.
    let rows: Vec<&report::TargetRow> = rep
        .targets
        .iter()
        .filter(|t| t.start == "control")
        .collect();
    for f in [
        "walk: speed error",
        "walk: turn error moving",
        "idle: turn error in place",
        "walk: 90 deg redirect",
        "walk: 180 deg redirect",
        "circle:3: mean path distance",
        "eight:3: max path distance",
        "eight:3: progress",
        "idle: style share",
        "walk: style change latency",
        "walk: skating with control",
        "walk: accel with control",
    ] {
        assert!(rows.iter().any(|t| t.figure == f), "no row {f}: {rows:?}");
    }
    assert!(report::targets_table(&rep).contains("control"));
    for p in [
        "control_path_circle_3.png",
        "control_path_eight_3.png",
        "control_redirect.png",
        "control_speed.png",
        "control_turn.png",
    ] {
        assert!(rep.plots.iter().any(|f| f == p), "no {p}: {:?}", rep.plots);
        let b = std::fs::read(out.join(p)).unwrap();
        assert_eq!(&b[1..4], b"PNG");
    }
    if std::env::var_os("DFN_KEEP_EVAL").is_none() {
        let _ = std::fs::remove_dir_all(&out);
    }
}
