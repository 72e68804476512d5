//! Every committed training config parses, and the bundled model's config names the sampling
//! scales the bundled model file states (so retraining reproduces the shipped defaults).

use dfn_train::config::TrainConfig;

#[test]
fn every_config_parses() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/configs");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "ron") {
            TrainConfig::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 3, "only {n} configs found in {dir}");
}

/// A committed config and the model file it made (both relative to this crate).
fn config_and_model(config: &str, model: &str) -> (TrainConfig, dfn::Model) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let c = TrainConfig::load(&dir.join("configs").join(config)).unwrap();
    let m = dfn::Model::load(dir.join("../assets/models").join(model)).unwrap();
    (c, m)
}

#[test]
fn bundled_config_states_the_bundled_sampling() {
    let (c, model) = config_and_model("cmu-mixed.ron", "cmu-mixed.dfn");
    assert_eq!(c.sampling, model.manifest().sampling);
    assert!(c.sampling.is_some());
}

#[test]
fn controllable_config_states_the_shipped_inference_settings() {
    let (c, model) = config_and_model("dfn-control.ron", "dfn-control.dfn");
    assert_eq!(c.sampling, model.manifest().sampling);
    let (cc, mc) = (c.control.unwrap(), model.control().unwrap());
    assert_eq!(cc.style_guidance.unwrap_or(0.0), mc.style_guidance);
    assert_eq!(cc.free_sampling, mc.free_sampling);
    assert!(mc.free_sampling.is_some());
}
