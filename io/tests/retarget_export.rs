//! glTF export and rig loading paths: a `.gltf` with an external buffer exported as GLB (the
//! original data preserved, the animation's keys equal to what `apply` wrote), a rig mapped
//! through its own VRM humanoid extension, an explicit RON bone map and skin selection on
//! CesiumMan, and SimpleSkin (2 joints) refused without a crash.

use dfn::fixture;
use dfn::retarget::{
    BindError, BoneMapFile, GltfAsset, HumanBone, MatchKind, RigBinding, SkinSelect, Trs,
};
use dfn::{Character, Transform};
use dfn_io::export::{self, Clip};
use gltf::json::Value;
use std::path::PathBuf;
use std::sync::Arc;

#[path = "../../tests/shared_assets/mod.rs"]
mod shared_assets;
use shared_assets::assets_dir;

/// Split GLB bytes into (JSON tree, binary chunk).
fn split_glb(bytes: &[u8]) -> (Value, Vec<u8>) {
    let g = gltf::Glb::from_slice(bytes).unwrap();
    let json = gltf::json::deserialize::from_slice(&g.json).unwrap();
    (json, g.bin.unwrap().into_owned())
}

fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    gltf::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: gltf::json::serialize::to_vec(json).unwrap().into(),
        bin: Some(bin.to_vec().into()),
    }
    .to_vec()
    .unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dfn-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Stream `frames` ticks through a binding; returns the frame-major TRS.
fn stream(b: &RigBinding, frames: usize) -> Vec<Trs> {
    let model = Arc::new(fixture::tiny_model());
    let mut c = Character::new(model, &seeded(1, 4)).unwrap();
    let mut sc = b.scratch();
    let mut out = vec![Trs::IDENTITY; b.joint_count()];
    let mut all = Vec::new();
    for i in 0..frames {
        if i > 0 {
            c.tick();
        }
        b.apply(&c.root_transform(), c.pose(), &mut sc, &mut out, None)
            .unwrap();
        all.extend_from_slice(&out);
    }
    all
}

#[test]
fn gltf_with_external_buffer_exports_a_valid_animated_glb() {
    // The mannequin as .gltf + .bin in a directory with a space in its file name.
    let (mut json, bin) = split_glb(&dfn_io::rigs::mannequin_glb().unwrap());
    json["buffers"][0]["uri"] = Value::from("mannequin%20data.bin");
    let dir = temp_dir("export");
    std::fs::write(dir.join("mannequin data.bin"), &bin).unwrap();
    let path = dir.join("mannequin.gltf");
    std::fs::write(&path, gltf::json::serialize::to_vec_pretty(&json).unwrap()).unwrap();

    let asset = GltfAsset::load(&path).unwrap();
    let model = fixture::tiny_model();
    let rig = asset.rig(SkinSelect::Index(0)).unwrap();
    let b = rig.bind(model.skeleton(), None).unwrap();
    let frames = 12;
    let trs = stream(&b, frames);
    let bytes = export::animated_glb(
        &asset,
        &rig,
        &b,
        &Clip {
            name: "dfn",
            rate_hz: 30.0,
            trs: &trs,
        },
    )
    .unwrap();
    std::fs::remove_dir_all(&dir).ok();

    // Read the result back with the gltf crate (validating) and compare.
    let g = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = g.blob.clone().unwrap();
    assert_eq!(g.buffers().count(), 1);
    let anim = g.animations().next().unwrap();
    assert_eq!(anim.name(), Some("dfn"));
    let nj = rig.joint_count();
    assert_eq!(anim.channels().count(), nj + 1);
    let node_to_joint = |n: usize| rig.nodes().iter().position(|&j| j == n).unwrap();
    for ch in anim.channels() {
        let j = node_to_joint(ch.target().node().index());
        let r = ch.reader(|_| Some(&blob[..]));
        let times: Vec<f32> = r.read_inputs().unwrap().collect();
        assert_eq!(times.len(), frames);
        assert!((times[frames - 1] - (frames - 1) as f32 / 30.0).abs() < 1e-6);
        match r.read_outputs().unwrap() {
            gltf::animation::util::ReadOutputs::Rotations(q) => {
                for (f, q) in q.into_f32().enumerate() {
                    let want = glam::Quat::from_array(trs[f * nj + j].rotation);
                    assert!(glam::Quat::from_array(q).dot(want).abs() > 0.99999);
                }
            }
            gltf::animation::util::ReadOutputs::Translations(t) => {
                assert_eq!(j, b.hips_joint());
                for (f, t) in t.enumerate() {
                    let want = glam::Vec3::from_array(trs[f * nj + j].translation);
                    assert!((glam::Vec3::from_array(t) - want).length() < 1e-6);
                }
            }
            _ => panic!("unexpected channel"),
        }
    }
    // The mesh data is preserved.
    let orig = gltf::Gltf::from_slice(&dfn_io::rigs::mannequin_glb().unwrap()).unwrap();
    let positions = |doc: &gltf::Gltf, blob: &[u8]| -> Vec<[f32; 3]> {
        let m = doc.meshes().next().unwrap();
        let p = m.primitives().next().unwrap();
        p.reader(|_| Some(blob)).read_positions().unwrap().collect()
    };
    assert_eq!(
        positions(&orig, orig.blob.as_deref().unwrap()),
        positions(&g, &blob)
    );
    // Errors: a binding of another rig, a clip that is not whole frames.
    let spec = dfn_io::rigs::RigSpec {
        forearm_twist: true,
        ..Default::default()
    };
    let other = GltfAsset::from_slice(&dfn_io::rigs::humanoid_rig_glb(&spec).unwrap(), None)
        .unwrap()
        .rig(SkinSelect::First)
        .unwrap();
    let b_other = other.bind(model.skeleton(), None).unwrap();
    let clip = Clip {
        name: "x",
        rate_hz: 30.0,
        trs: &trs,
    };
    let e = export::animated_glb(&asset, &rig, &b_other, &clip).unwrap_err();
    assert!(e.to_string().contains("not made from this glTF rig"), "{e}");
    let e = export::animated_glb(&asset, &other, &b_other, &clip).unwrap_err();
    assert!(e.to_string().contains("not nodes of this document"), "{e}");
    // Errors: a clip that is not whole frames.
    assert!(
        export::animated_glb(
            &asset,
            &rig,
            &b,
            &Clip {
                name: "x",
                rate_hz: 30.0,
                trs: &trs[..5],
            }
        )
        .is_err()
    );
}

#[test]
fn vrm_humanoid_extension_maps_unnamed_bones() {
    // Rename every joint to bone_<i> and describe the humanoid in VRMC_vrm instead.
    let (mut json, bin) = split_glb(&dfn_io::rigs::mannequin_glb().unwrap());
    let names: Vec<String> = json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["name"].as_str().unwrap_or("").to_string())
        .collect();
    let mut bones = Value::Object(Default::default());
    for (i, n) in names.iter().enumerate() {
        if let Some(b) = HumanBone::from_canonical_joint(n) {
            bones[b.vrm_name()] =
                Value::Object([("node".to_string(), Value::from(i))].into_iter().collect());
        }
        json["nodes"][i]["name"] = Value::from(format!("bone_{i}"));
    }
    let mut humanoid = Value::Object(Default::default());
    humanoid["humanBones"] = bones;
    let mut vrm = Value::Object(Default::default());
    vrm["specVersion"] = Value::from("1.0");
    vrm["humanoid"] = humanoid;
    let mut ext = Value::Object(Default::default());
    ext["VRMC_vrm"] = vrm;
    json["extensions"] = ext;
    json["extensionsUsed"] = Value::Array(vec![Value::from("VRMC_vrm")]);
    let asset = GltfAsset::from_slice(&glb(&json, &bin), None).unwrap();
    let rig = asset.rig(SkinSelect::First).unwrap();
    assert!(rig.vrm_humanoid().is_some_and(|v| v.len() == 22));
    let model = fixture::tiny_model();
    let b = rig.bind(model.skeleton(), None).unwrap();
    for bone in HumanBone::ALL {
        assert_eq!(
            b.humanoid_map().kind(bone),
            Some(MatchKind::Vrm),
            "{bone:?}"
        );
    }
    // Without the extension the renamed rig is refused.
    json.as_object_mut().unwrap().remove("extensions");
    let asset = GltfAsset::from_slice(&glb(&json, &bin), None).unwrap();
    let rig = asset.rig(SkinSelect::First).unwrap();
    let e = rig.bind(model.skeleton(), None).unwrap_err();
    assert!(matches!(e, BindError::MissingBones { .. }), "{e}");
}

#[test]
fn cesium_man_skin_selection_and_explicit_map() {
    let Some(dir) = assets_dir() else { return };
    let asset = GltfAsset::load(&dir.join("gltf/CesiumMan/CesiumMan.glb")).unwrap();
    assert!(asset.rig(SkinSelect::Name("Armature")).is_ok());
    assert!(matches!(
        asset.rig(SkinSelect::Name("nope")),
        Err(BindError::Skin(_))
    ));
    assert!(asset.rig(SkinSelect::Index(3)).is_err());
    let rig = asset.rig(SkinSelect::parse("0")).unwrap();
    let model = fixture::tiny_model();
    let b = rig.bind(model.skeleton(), None).unwrap();
    assert_eq!(
        b.humanoid_map().kind(HumanBone::Hips),
        Some(MatchKind::Bundled("cesium_man"))
    );
    // An explicit map wins: drop the chest, take the toes away.
    let map = BoneMapFile::from_ron(
        r#"(name: "test", bones: { "chest": "", "leftToes": "", "rightToes": "" })"#,
    )
    .unwrap();
    let b = rig.bind(model.skeleton(), Some(&map)).unwrap();
    assert_eq!(b.humanoid_map().get(HumanBone::Chest), None);
    assert_eq!(b.humanoid_map().get(HumanBone::LeftToes), None);
    assert_eq!(
        b.humanoid_map().kind(HumanBone::Spine),
        Some(MatchKind::Bundled("cesium_man"))
    );
    let _ = stream(&b, 5);
    // A map naming a joint the skin does not have.
    let bad = BoneMapFile::from_ron(r#"(bones: { "head": "Head" })"#).unwrap();
    let e = rig.bind(model.skeleton(), Some(&bad)).unwrap_err();
    assert!(e.to_string().contains("Head"), "{e}");
}

#[test]
fn simple_skin_is_refused_without_a_crash() {
    let Some(dir) = assets_dir() else { return };
    let asset = GltfAsset::load(&dir.join("gltf/SimpleSkin/SimpleSkin.gltf")).unwrap();
    let rig = asset.rig(SkinSelect::First).unwrap();
    assert_eq!(rig.joint_count(), 2);
    let e = rig
        .bind(fixture::tiny_model().skeleton(), None)
        .unwrap_err();
    let BindError::MissingBones { missing, .. } = &e else {
        panic!("{e}")
    };
    assert_eq!(missing.len(), 15);
}

#[test]
fn apply_rejects_bad_input() {
    let asset = GltfAsset::from_slice(&dfn_io::rigs::mannequin_glb().unwrap(), None).unwrap();
    let model = fixture::tiny_model();
    let rig = asset.rig(SkinSelect::First).unwrap();
    let b = rig.bind(model.skeleton(), None).unwrap();
    let mut sc = b.scratch();
    let mut out = vec![Trs::IDENTITY; b.joint_count()];
    let mut pose = vec![Transform::IDENTITY; model.joint_count()];
    let root = Transform::IDENTITY;
    b.apply(&root, &pose, &mut sc, &mut out, None).unwrap();
    pose[0].translation = [f32::INFINITY, 0.0, 0.0];
    assert!(b.apply(&root, &pose, &mut sc, &mut out, None).is_err());
    pose[0].translation = [0.0; 3];
    pose[2].rotation = [0.0; 4];
    assert!(b.apply(&root, &pose, &mut sc, &mut out, None).is_err());
    // A scratch of another binding is refused, not a panic.
    let spec = dfn_io::rigs::RigSpec {
        forearm_twist: true,
        ..Default::default()
    };
    let other = GltfAsset::from_slice(&dfn_io::rigs::humanoid_rig_glb(&spec).unwrap(), None)
        .unwrap()
        .rig(SkinSelect::First)
        .unwrap();
    let b2 = other.bind(model.skeleton(), None).unwrap();
    let mut sc2 = b2.scratch();
    pose[2].rotation = [0.0, 0.0, 0.0, 1.0];
    assert!(b.apply(&root, &pose, &mut sc2, &mut out, None).is_err());
}

#[test]
fn extra_root_joints_keep_their_rest_pose() {
    // A second root joint (a prop at the scene root) in the skin, and no inverse bind matrices
    // (identity by default).
    let (mut json, bin) = split_glb(&dfn_io::rigs::mannequin_glb().unwrap());
    let nodes = json["nodes"].as_array_mut().unwrap();
    nodes.push(Value::Object(
        [
            ("name".to_string(), Value::from("prop")),
            (
                "translation".to_string(),
                Value::Array(vec![Value::from(0.5), Value::from(1.0), Value::from(0.0)]),
            ),
        ]
        .into_iter()
        .collect(),
    ));
    let prop = nodes.len() - 1;
    json["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(Value::from(prop));
    json["skins"][0]
        .as_object_mut()
        .unwrap()
        .remove("inverseBindMatrices");
    json["skins"][0]["joints"]
        .as_array_mut()
        .unwrap()
        .insert(0, Value::from(prop));
    let asset = GltfAsset::from_slice(&glb(&json, &bin), None).unwrap();
    let rig = asset.rig(SkinSelect::First).unwrap();
    assert_eq!(rig.joint_count(), 25);
    let b = rig.bind(fixture::tiny_model().skeleton(), None).unwrap();
    assert_eq!(b.driven_joints().len(), 24);
    assert_eq!(b.hips_joint(), 1);
    let trs = stream(&b, 6);
    for f in 0..6 {
        assert_eq!(trs[f * 25].translation, [0.5, 1.0, 0.0]);
        assert_eq!(trs[f * 25].rotation, [0.0, 0.0, 0.0, 1.0]);
    }
}

/// Default options starting from seed state `seed_state` with RNG seed `rng_seed`.
fn seeded(seed_state: usize, rng_seed: u64) -> dfn::CharacterOptions<'static> {
    dfn::CharacterOptions {
        start: dfn::Start::SeedState(seed_state),
        rng_seed,
        ..Default::default()
    }
}
