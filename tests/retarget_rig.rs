//! The format-neutral [`Rig`]: a rig described from arrays, as an engine fills it, retargets
//! exactly like the same rig read from a glTF skin (the glTF loader goes through the same
//! constructor): bit-identical local transforms, skinning matrices and world transforms over
//! 100 ticks, on the mannequin and on a rig with a Z-up centimetre armature node (parent
//! offsets) and a root joint above the hips. Also: joint orders that do not put parents first,
//! and an engine-style rig without inverse bind matrices or offsets.

use dfn::fixture;
use dfn::retarget::{
    BindError, GltfAsset, GltfRig, HumanBone, IDENTITY_MATRIX, Rig, RigBinding, SkinSelect, Trs,
};
use dfn::{Character, CharacterOptions, Model, Transform};
use dfn_io::rigs::{self, NameStyle, RigSpec};
use glam::{Mat4, Quat, Vec3};
use std::sync::Arc;

fn gltf_rig(bytes: &[u8]) -> GltfRig {
    GltfAsset::from_slice(bytes, None)
        .unwrap()
        .rig(SkinSelect::First)
        .unwrap()
}

/// The glTF rig's joints as plain arrays: (names, parents, rest, inverse bind, offsets).
type Arrays = (
    Vec<String>,
    Vec<Option<usize>>,
    Vec<Trs>,
    Vec<[f32; 16]>,
    Vec<[f32; 16]>,
);

fn arrays(g: &GltfRig) -> Arrays {
    let r = g.rig();
    (
        r.names(),
        r.parents(),
        r.joints().iter().map(|j| j.rest).collect(),
        r.joints().iter().map(|j| j.inverse_bind).collect(),
        r.joints().iter().map(|j| j.parent_offset).collect(),
    )
}

fn bits(x: impl IntoIterator<Item = f32>) -> Vec<u32> {
    x.into_iter().map(f32::to_bits).collect()
}

fn trs_bits(t: &[Trs]) -> Vec<u32> {
    bits(
        t.iter()
            .flat_map(|t| t.translation.into_iter().chain(t.rotation).chain(t.scale)),
    )
}

/// Everything `apply` produces over `ticks` ticks (current and interpolated poses
/// alternating): local TRS, skinning matrices, world matrices, as bits.
fn run(model: &Arc<Model>, b: &RigBinding, ticks: usize) -> Vec<u32> {
    let mut c = Character::new(
        model.clone(),
        &CharacterOptions {
            rng_seed: 17,
            ..Default::default()
        },
    )
    .unwrap();
    let mut sc = b.scratch();
    let n = b.joint_count();
    let mut out = vec![Trs::IDENTITY; n];
    let mut skin = vec![[0.0f32; 16]; n];
    let mut pose = vec![Transform::IDENTITY; model.joint_count()];
    let mut all = Vec::new();
    for t in 0..ticks {
        c.advance(0.013 * (1 + t % 5) as f64).unwrap();
        let root = if t % 2 == 0 {
            pose.copy_from_slice(c.pose());
            c.root_transform()
        } else {
            c.interpolated_pose(c.alpha(), &mut pose).unwrap()
        };
        b.apply(&root, &pose, &mut sc, &mut out, Some(&mut skin))
            .unwrap();
        all.extend(trs_bits(&out));
        all.extend(bits(skin.iter().flatten().copied()));
        for j in 0..n {
            all.extend(bits(sc.world_matrix(j).unwrap()));
        }
    }
    all
}

/// The glTF path and the array path of one rig give the same numbers, bit for bit.
fn same_numbers(bytes: &[u8], what: &str) {
    let model = Arc::new(fixture::tiny_model());
    let g = gltf_rig(bytes);
    let (names, parents, rest, ibm, off) = arrays(&g);
    let rig = Rig::with_parent_offsets(&names, &parents, &rest, Some(&ibm), Some(&off)).unwrap();
    assert_eq!(&rig, g.rig(), "{what}: the array rig equals the glTF rig");
    let via_gltf = g.bind(model.skeleton(), None).unwrap();
    let via_arrays = RigBinding::new(&rig, model.skeleton(), None).unwrap();
    assert_eq!(via_gltf.humanoid_map(), via_arrays.humanoid_map());
    assert_eq!(
        via_gltf.root_scale().to_bits(),
        via_arrays.root_scale().to_bits()
    );
    let a = run(&model, &via_gltf, 100);
    let b = run(&model, &via_arrays, 100);
    assert_eq!(a.len(), b.len());
    assert!(a == b, "{what}: the glTF and the array path differ");
    // The motion is not trivial: the outputs change over time.
    let per_tick = a.len() / 100;
    assert_ne!(a[..per_tick], a[per_tick * 99..], "{what}");
}

#[test]
fn mannequin_from_arrays_matches_the_gltf_path_bit_for_bit() {
    let bytes = rigs::mannequin_glb().unwrap();
    same_numbers(&bytes, "mannequin");
    // The mannequin has no nodes between its joints: an engine-style rig without parent
    // offsets is the same rig.
    let g = gltf_rig(&bytes);
    let (names, parents, rest, ibm, off) = arrays(&g);
    assert!(off.iter().all(|o| *o == IDENTITY_MATRIX));
    let rig = Rig::new(&names, &parents, &rest, Some(&ibm)).unwrap();
    assert_eq!(&rig, g.rig());
}

#[test]
fn z_up_armature_and_root_joint_from_arrays_match_the_gltf_path() {
    let spec = RigSpec {
        names: NameStyle::Unreal,
        z_up_armature: true,
        root_joint: true,
        extra_spine: 1,
        forearm_twist: true,
        arm_down_deg: 30.0,
        ..RigSpec::default()
    };
    let bytes = rigs::humanoid_rig_glb(&spec).unwrap();
    same_numbers(&bytes, "Z-up armature + root joint");
    // The armature node is a parent offset of the root joint; without it the rig is another
    // one (a Z-up figure lying down).
    let g = gltf_rig(&bytes);
    let (names, parents, rest, ibm, off) = arrays(&g);
    let roots: Vec<usize> = (0..names.len()).filter(|&j| parents[j].is_none()).collect();
    assert_eq!(roots.len(), 1);
    assert_ne!(off[roots[0]], IDENTITY_MATRIX);
    assert!(
        (0..names.len())
            .filter(|&j| parents[j].is_some())
            .all(|j| off[j] == IDENTITY_MATRIX)
    );
    let flat = Rig::new(&names, &parents, &rest, Some(&ibm)).unwrap();
    assert_ne!(&flat, g.rig());
}

#[test]
fn joint_order_does_not_need_parents_first() {
    // The mannequin's joints reversed (every child before its parent) and with no inverse bind
    // matrices: the same motion up to the permutation, to rounding.
    let model = Arc::new(fixture::tiny_model());
    let g = gltf_rig(&rigs::mannequin_glb().unwrap());
    let (names, parents, rest, _, _) = arrays(&g);
    let n = names.len();
    let perm: Vec<usize> = (0..n).rev().collect(); // new index k holds old joint perm[k]
    let new_of = |old: usize| n - 1 - old;
    let rnames: Vec<&str> = perm.iter().map(|&o| names[o].as_str()).collect();
    let rparents: Vec<Option<usize>> = perm.iter().map(|&o| parents[o].map(new_of)).collect();
    let rrest: Vec<Trs> = perm.iter().map(|&o| rest[o]).collect();
    let rev = Rig::new(&rnames, &rparents, &rrest, None).unwrap();
    for (k, &o) in perm.iter().enumerate() {
        let m = Mat4::from_cols_array(&rev.joints()[k].rest_world)
            * Mat4::from_cols_array(&rev.joints()[k].inverse_bind);
        assert!(m.abs_diff_eq(Mat4::IDENTITY, 1e-5));
        let a = Vec3::from_array(rev.rest_position(k).unwrap());
        let b = Vec3::from_array(g.rig().rest_position(o).unwrap());
        assert!(a.abs_diff_eq(b, 1e-6), "{}", names[o]);
    }
    let b1 = g.bind(model.skeleton(), None).unwrap();
    let b2 = RigBinding::new(&rev, model.skeleton(), None).unwrap();
    assert_eq!(b2.hips_joint(), new_of(b1.hips_joint()));
    for bone in HumanBone::ALL {
        assert_eq!(
            b2.humanoid_map().get(bone),
            b1.humanoid_map().get(bone).map(new_of)
        );
    }
    let mut c = Character::new(
        model.clone(),
        &CharacterOptions {
            rng_seed: 3,
            ..Default::default()
        },
    )
    .unwrap();
    let (mut s1, mut s2) = (b1.scratch(), b2.scratch());
    let (mut o1, mut o2) = (vec![Trs::IDENTITY; n], vec![Trs::IDENTITY; n]);
    for _ in 0..50 {
        c.tick();
        let root = c.root_transform();
        b1.apply(&root, c.pose(), &mut s1, &mut o1, None).unwrap();
        b2.apply(&root, c.pose(), &mut s2, &mut o2, None).unwrap();
        for (k, &o) in perm.iter().enumerate() {
            let (q1, q2) = (
                Quat::from_array(o1[o].rotation),
                Quat::from_array(o2[k].rotation),
            );
            assert!(q1.dot(q2).abs() > 1.0 - 1e-5, "{}", names[o]);
            let (p1, p2) = (
                Vec3::from_array(s1.world_position(o).unwrap()),
                Vec3::from_array(s2.world_position(k).unwrap()),
            );
            assert!(p1.abs_diff_eq(p2, 1e-4), "{}: {p1} vs {p2}", names[o]);
        }
    }
}

#[test]
fn a_rig_that_is_no_humanoid_is_refused() {
    let names = ["base", "arm", "hand"];
    let parents = [None, Some(0), Some(1)];
    let rest = [Trs::IDENTITY; 3];
    let rig = Rig::new(&names, &parents, &rest, None).unwrap();
    let e = RigBinding::new(&rig, fixture::tiny_model().skeleton(), None).unwrap_err();
    let BindError::MissingBones { missing, joints } = &e else {
        panic!("{e}")
    };
    assert_eq!(missing.len(), 15);
    assert_eq!(joints, &["base", "arm", "hand"]);
    let e = Rig::new(&names, &[None, Some(2), Some(1)], &rest, None).unwrap_err();
    assert!(e.to_string().starts_with("invalid rig: "), "{e}");
}
