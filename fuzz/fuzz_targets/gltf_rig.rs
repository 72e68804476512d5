//! glTF rig loading and binding on arbitrary bytes (`.glb` or `.gltf` JSON):
//! `GltfAsset::from_slice`, `humanoid_rig`, `bind` to the bundled model's skeleton (with and
//! without its foot contacts), `scratch` and one `apply` of a character's pose. Errors are
//! expected; a panic is a finding. Outputs of a successful `apply` must be finite.
#![no_main]

mod common;

use dfn::retarget::{GltfAsset, RigBinding, SkinSelect, Trs};
use dfn::{Character, CharacterOptions};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fuzz_target!(|data: &[u8]| {
    let Ok(asset) = GltfAsset::from_slice(data, None) else {
        return;
    };
    let _ = (asset.skin_count(), asset.node_count());
    // Every way of choosing a skin must fail cleanly or give a rig.
    for select in [
        SkinSelect::First,
        SkinSelect::Index(1),
        SkinSelect::Name("Armature"),
    ] {
        let _ = asset.rig(select);
    }
    let Ok(rig) = asset.humanoid_rig(None) else {
        return;
    };
    let model = common::bundled_model();
    let Ok(binding) = rig.bind(model.skeleton(), None) else {
        return;
    };
    apply(&binding, "without contacts");
    if let Ok(with_feet) = binding.with_model_contacts(model) {
        apply(&with_feet, "with contacts");
    }
});

/// A character of the bundled model, ticked a few times (the same pose every run).
fn character() -> &'static Character {
    static C: OnceLock<Character> = OnceLock::new();
    C.get_or_init(|| {
        let mut c = Character::new(
            common::bundled_model().clone(),
            &CharacterOptions::default(),
        )
        .expect("bundled model streams");
        for _ in 0..4 {
            c.tick();
        }
        c
    })
}

fn apply(binding: &RigBinding, how: &str) {
    let c = character();
    let n = binding.joint_count();
    let mut sc = binding.scratch();
    let mut out = vec![Trs::IDENTITY; n];
    let mut skin = vec![[0.0f32; 16]; n];
    let planted = [c.is_foot_pinned(0), c.is_foot_pinned(1)];
    let r = binding.apply_planted(
        &c.root_transform(),
        c.pose(),
        &planted,
        &mut sc,
        &mut out,
        Some(&mut skin),
    );
    if r.is_ok() {
        for (j, t) in out.iter().enumerate() {
            let v = t.translation.iter().chain(&t.rotation).chain(&t.scale);
            assert!(
                v.into_iter().all(|x| x.is_finite()),
                "{how}: local TRS of joint {j} not finite: {t:?}"
            );
        }
        for (j, m) in skin.iter().enumerate() {
            assert!(
                m.iter().all(|x| x.is_finite()),
                "{how}: skinning matrix {j} not finite: {m:?}"
            );
        }
    }
}
