//! Retargeting generated motion onto glTF rigs: the shared test rigs (CesiumMan, the Fox, which
//! must be refused), the project's mannequin, and procedural rigs with an A-pose, extra spine and
//! twist bones, a Z-up centimetre armature and a root joint above the hips.
//!
//! The motion comes from random-weight fixture models, so poses are arbitrary rotations: every
//! mapped bone must still point like its source bone (within 10 degrees) at every tick, and the
//! feet must follow the source's foot heights scaled by the hip-height ratio.

use dfn::fixture;
use dfn::retarget::{BindError, BindingScratch, GltfAsset, HumanBone, RigBinding, SkinSelect, Trs};
use dfn::{Character, Model, Transform};
use dfn_io::rigs::{self, NameStyle, RigSpec};
use glam::Vec3;
use std::sync::Arc;

mod shared_assets;
use shared_assets::{assets_dir, source_child_towards, source_world, unreal_extras_spec};

mod common;
use common::seeded;

fn shared_rig(name: &str) -> Option<GltfAsset> {
    let p = assets_dir()?.join(format!("gltf/{name}/{name}.glb"));
    Some(GltfAsset::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
}

fn bind(asset: &GltfAsset, model: &Model) -> RigBinding {
    let rig = asset.rig(SkinSelect::First).unwrap();
    rig.bind(model.skeleton(), None)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The bones whose direction is checked: (bone, its bone's end is the next mapped joint).
const CHECKED: [HumanBone; 10] = [
    HumanBone::Spine,
    HumanBone::Neck,
    HumanBone::LeftUpperArm,
    HumanBone::RightUpperArm,
    HumanBone::LeftLowerArm,
    HumanBone::RightLowerArm,
    HumanBone::LeftUpperLeg,
    HumanBone::RightUpperLeg,
    HumanBone::LeftLowerLeg,
    HumanBone::RightLowerLeg,
];

/// Nearest mapped glTF joint below `j` on the way to a mapped bone (the bone's end).
fn bone_end(b: &RigBinding, j: usize) -> Option<(usize, HumanBone)> {
    let joints = b.rig().joints();
    let map = b.humanoid_map();
    // Breadth-first over descendants; the first mapped joint whose path has no mapped joint.
    let mut best: Option<(usize, usize, HumanBone)> = None;
    for k in 0..joints.len() {
        let Some(bk) = map.bone_of(k) else { continue };
        let mut d = 0;
        let mut p = joints[k].parent;
        let mut ok = false;
        while let Some(q) = p {
            d += 1;
            if q == j {
                ok = true;
                break;
            }
            if map.bone_of(q).is_some() {
                break;
            }
            p = joints[q].parent;
        }
        // Prefer the bone continuing the chain (neck over shoulders for the chest, etc.).
        if ok && best.is_none_or(|(bd, _, _)| d < bd) {
            best = Some((d, k, bk));
        }
    }
    best.map(|(_, k, bk)| (k, bk))
}

/// Foot-height tolerance: the rig's leg segments differ from the scaled source's, so its foot
/// can sit higher or lower by at most the summed length differences of hips-to-thigh, thigh
/// and shin (the bone directions agree); 1 cm is added for the hips' alignment.
fn foot_tolerance(b: &RigBinding, model: &Model) -> f32 {
    let map = b.humanoid_map();
    let rig = b.rig();
    let src = model.skeleton().rest_positions();
    let sidx = |bone: HumanBone| {
        model
            .skeleton()
            .joint_index(bone.canonical_joint())
            .unwrap()
    };
    let r = b.root_scale();
    let mut worst = 0.0f32;
    for (u, l, f) in [
        (
            HumanBone::LeftUpperLeg,
            HumanBone::LeftLowerLeg,
            HumanBone::LeftFoot,
        ),
        (
            HumanBone::RightUpperLeg,
            HumanBone::RightLowerLeg,
            HumanBone::RightFoot,
        ),
    ] {
        let chain = [HumanBone::Hips, u, l, f];
        let mut sum = 0.0;
        for w in chain.windows(2) {
            let t = |bone: HumanBone| {
                Vec3::from_array(rig.rest_position(map.get(bone).unwrap()).unwrap())
            };
            let s = |bone: HumanBone| Vec3::from_array(src[sidx(bone)]);
            let lt = (t(w[1]) - t(w[0])).length();
            let ls = (s(w[1]) - s(w[0])).length() * r;
            sum += (lt - ls).abs();
        }
        worst = worst.max(sum);
    }
    worst + 0.01
}

#[derive(Debug, Default)]
struct Stats {
    max_angle_deg: f32,
    worst: String,
    max_foot_err: f32,
    ticks: usize,
}

/// Stream `ticks` poses from a fixture model through the binding; measure bone directions and
/// foot heights against the source.
fn run(model: Arc<Model>, b: &RigBinding, ticks: usize, seed: u64) -> Stats {
    let mut c = Character::new(model.clone(), &seeded(0, seed)).unwrap();
    let n = b.joint_count();
    let mut sc: BindingScratch = b.scratch();
    let mut out = vec![Trs::IDENTITY; n];
    let mut skin = vec![[0.0f32; 16]; n];
    let mut pose = vec![Transform::IDENTITY; model.joint_count()];
    let map = b.humanoid_map();
    let src_idx = |bone: HumanBone| {
        model
            .skeleton()
            .joint_index(bone.canonical_joint())
            .unwrap()
    };
    let mut st = Stats::default();
    let ratio = b.root_scale();
    for t in 0..ticks {
        // Alternate current and interpolated poses.
        let (root, joints): (Transform, &[Transform]) = if t % 2 == 0 {
            (c.root_transform(), c.pose())
        } else {
            let r = c.interpolated_pose(0.5, &mut pose).unwrap();
            (r, &pose)
        };
        // Source world positions of this (possibly interpolated) pose.
        let src = source_world(model.skeleton(), &root, joints).0;
        b.apply(&root, joints, &mut sc, &mut out, Some(&mut skin))
            .unwrap();
        let pos = |j: usize| Vec3::from_array(sc.world_position(j).unwrap());
        for bone in CHECKED {
            let Some(j) = map.get(bone) else { continue };
            let Some((k, bk)) = bone_end(b, j) else {
                continue;
            };
            let s = src_idx(bone);
            let sc_end = source_child_towards(model.skeleton(), s, src_idx(bk));
            let dt = pos(k) - pos(j);
            let ds = src[sc_end] - src[s];
            let a = dt.angle_between(ds).to_degrees();
            if a > st.max_angle_deg {
                st.max_angle_deg = a;
                st.worst = format!("{bone:?} at tick {t}");
            }
        }
        // The hips carry the source's root motion scaled by the hip-height ratio.
        let hips = pos(b.hips_joint());
        assert!(
            (hips - ratio * src[0]).length() < 1e-3,
            "hips {hips} vs {}",
            ratio * src[0]
        );
        for foot in [HumanBone::LeftFoot, HumanBone::RightFoot] {
            let j = map.get(foot).unwrap();
            let e = (pos(j).y - ratio * src[src_idx(foot)].y).abs();
            st.max_foot_err = st.max_foot_err.max(e);
        }
        // Skinning matrices are world * inverse bind.
        for (j, (m, joint)) in skin.iter().zip(b.rig().joints()).enumerate() {
            let w = glam::Mat4::from_cols_array(&sc.world_matrix(j).unwrap());
            let ibm = glam::Mat4::from_cols_array(&joint.inverse_bind);
            assert!(glam::Mat4::from_cols_array(m).abs_diff_eq(w * ibm, 1e-4));
        }
        if t % 2 == 1 {
            c.tick();
        }
        st.ticks += 1;
    }
    st
}

fn tiny() -> Arc<Model> {
    Arc::new(fixture::tiny_model())
}

#[test]
fn cesium_man_follows_the_source() {
    let Some(asset) = shared_rig("CesiumMan") else {
        return;
    };
    let model = tiny();
    let b = bind(&asset, &model);
    assert_eq!(b.joint_count(), 19);
    let st = run(model.clone(), &b, 400, 3);
    let tol = foot_tolerance(&b, &model);
    eprintln!(
        "CesiumMan: {st:?} root scale {} foot tolerance {tol}",
        b.root_scale()
    );
    assert!(st.max_angle_deg < 10.0, "{st:?}");
    assert!(st.max_foot_err < tol, "{st:?} tolerance {tol}");
}

#[test]
fn mannequin_follows_the_source() {
    let bytes = rigs::mannequin_glb().unwrap();
    let asset = GltfAsset::from_slice(&bytes, None).unwrap();
    let model = tiny();
    let b = bind(&asset, &model);
    let st = run(model.clone(), &b, 400, 5);
    let tol = foot_tolerance(&b, &model);
    eprintln!(
        "mannequin: {st:?} root scale {} foot tolerance {tol}",
        b.root_scale()
    );
    assert!(st.max_angle_deg < 10.0, "{st:?}");
    assert!(st.max_foot_err < tol, "{st:?} tolerance {tol}");
}

#[test]
fn a_pose_and_extra_bones_follow_the_source() {
    let model = tiny();
    for spec in [
        RigSpec {
            names: NameStyle::Mixamo,
            arm_down_deg: 45.0,
            bone_frames: false,
            ..RigSpec::default()
        },
        unreal_extras_spec(),
        RigSpec {
            names: NameStyle::Rigify,
            extra_spine: 1,
            forearm_twist: true,
            ..RigSpec::default()
        },
    ] {
        let bytes = rigs::humanoid_rig_glb(&spec).unwrap();
        let asset = GltfAsset::from_slice(&bytes, None).unwrap();
        let b = bind(&asset, &model);
        let st = run(model.clone(), &b, 300, 9);
        let tol = foot_tolerance(&b, &model);
        eprintln!(
            "{:?}: {st:?} root scale {} foot tolerance {tol}",
            spec.names,
            b.root_scale()
        );
        assert!(st.max_angle_deg < 10.0, "{spec:?}: {st:?}");
        assert!(st.max_foot_err < tol, "{spec:?}: {st:?} tolerance {tol}");
    }
}

#[test]
fn fox_is_refused_with_the_missing_bones() {
    let Some(asset) = shared_rig("Fox") else {
        return;
    };
    let rig = asset.rig(SkinSelect::First).unwrap();
    let model = tiny();
    let e = rig.bind(model.skeleton(), None).unwrap_err();
    eprintln!("Fox: {e}");
    let BindError::MissingBones { missing, .. } = &e else {
        panic!("expected missing bones, got {e}")
    };
    assert!(missing.contains(&"hips") && missing.contains(&"leftUpperLeg"));
    assert!(e.to_string().contains("leftUpperLeg"));
}

/// Found by fuzzing (`fuzz/seeds/gltf_rig/regress-mesh-accessor-oob.gltf`): a primitive whose
/// POSITION refers to an accessor that does not exist made the gltf crate's validation panic.
#[test]
fn a_primitive_with_a_missing_accessor_is_an_error() {
    let json =
        br#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}]}"#;
    match dfn::retarget::GltfAsset::from_slice(json, None) {
        Err(e) => assert!(e.to_string().contains("accessor 0 of 0"), "{e}"),
        Ok(_) => panic!("accepted a primitive without its accessor"),
    }
}

/// Found by fuzzing (`fuzz/seeds/gltf_rig/regress-glb-short-length.glb`): a GLB header that
/// declares fewer bytes than the header itself made the gltf crate's length arithmetic
/// overflow (a panic in a build with overflow checks, as a game's debug build has).
#[test]
fn a_glb_shorter_than_its_header_is_an_error() {
    for declared in [0u32, 2, 11] {
        let mut glb = b"glTF".to_vec();
        glb.extend_from_slice(&2u32.to_le_bytes());
        glb.extend_from_slice(&declared.to_le_bytes());
        glb.extend_from_slice(b"\x10\0\0\0JSON{\"asset\":{}}   ");
        match dfn::retarget::GltfAsset::from_slice(&glb, None) {
            Err(e) => assert!(e.to_string().contains("less than its own 12"), "{e}"),
            Ok(_) => panic!("accepted a GLB declaring {declared} bytes"),
        }
    }
}

/// Found by fuzzing (`fuzz/seeds/gltf_rig/regress-huge-skin.glb`): a rig whose inverse bind
/// matrices or rest transforms hold values near `f32::MAX` bound, and its posed skinning
/// matrices overflowed to infinity. Such a rig is refused when it is read.
#[test]
fn a_rig_with_huge_transforms_is_refused() {
    let bytes = include_bytes!("../fuzz/seeds/gltf_rig/regress-huge-skin.glb");
    let asset = dfn::retarget::GltfAsset::from_slice(bytes, None).expect("the file parses");
    match asset.humanoid_rig(None) {
        Err(e) => assert!(e.to_string().contains("beyond 1e12"), "{e}"),
        Ok(_) => panic!("accepted a rig with huge transforms"),
    }
}

/// Found by fuzzing: the gltf crate's accessor reader trusts the accessor, and an inverse bind
/// matrix accessor of another type, of no elements, with a stride shorter than a matrix or with
/// an empty sparse block tripped its assertions or overflowed its arithmetic. Each is refused
/// with the reason; the untouched document still reads.
#[test]
fn malformed_inverse_bind_matrix_accessors_are_refused() {
    let base = include_str!("../fuzz/seeds/gltf_rig/minimal-skin.gltf");
    let accessor = "\"count\": 6,\n   \"type\": \"MAT4\"";
    let view = "\"buffer\": 0,\n   \"byteLength\": 384";
    assert!(base.contains(accessor) && base.contains(view));
    let plain = GltfAsset::from_slice(base.as_bytes(), None).unwrap();
    let ibm = inverse_binds(&plain);
    // The accessor with a sparse block of `n` u8 indices read from the start of buffer view 0
    // and values read from byte `values_at` of it.
    let sparse = |n: usize, values_at: usize| {
        format!(
            "\"count\": 6, \"type\": \"MAT4\", \"sparse\": {{\"count\": {n}, \
             \"indices\": {{\"bufferView\": 0, \"componentType\": 5121}}, \
             \"values\": {{\"bufferView\": 0, \"byteOffset\": {values_at}}}}}"
        )
    };
    for (edit, from, to, expect) in [
        (
            "VEC3",
            accessor,
            "\"count\": 6, \"type\": \"VEC3\"",
            "MAT4 of FLOAT",
        ),
        (
            "no matrices",
            accessor,
            "\"count\": 0, \"type\": \"MAT4\"",
            "0 matrices for 6",
        ),
        (
            "too few",
            accessor,
            "\"count\": 5, \"type\": \"MAT4\"",
            "5 matrices for 6",
        ),
        (
            "short stride",
            view,
            "\"buffer\": 0, \"byteLength\": 384, \"byteStride\": 16",
            "byte stride 16",
        ),
        (
            "offset past the view",
            accessor,
            "\"count\": 6, \"type\": \"MAT4\", \"byteOffset\": 4",
            "exceed its buffer view",
        ),
        (
            "empty sparse block",
            accessor,
            &sparse(0, 0),
            "0 sparse entries",
        ),
        // Both u8 indices read 0 (the view starts with 1.0f32 = 00 00 80 3f).
        (
            "sparse indices out of order",
            accessor,
            &sparse(2, 0),
            "out of order",
        ),
    ] {
        let doc = base.replacen(from, to, 1);
        // The gltf crate's own validation may refuse some edits already; either way, an error.
        let refused = match GltfAsset::from_slice(doc.as_bytes(), None) {
            Err(e) => e.to_string(),
            Ok(asset) => match asset.rig(SkinSelect::First) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{edit}: accepted"),
            },
        };
        assert!(refused.contains(expect), "{edit}: {refused}");
    }
    // A valid sparse block: the first matrix replaced by the view's second one (its bytes
    // start with 1.0f32 = 00 00 80 3f, so index byte 0 is 0x00).
    let doc = base.replacen(accessor, &sparse(1, 64), 1);
    let asset = GltfAsset::from_slice(doc.as_bytes(), None).unwrap();
    let got = inverse_binds(&asset);
    assert_eq!(got[0], ibm[1]);
    assert_eq!(got[1..], ibm[1..]);
}

fn inverse_binds(asset: &GltfAsset) -> Vec<[f32; 16]> {
    let rig = asset.rig(SkinSelect::First).unwrap();
    rig.rig().joints().iter().map(|j| j.inverse_bind).collect()
}
