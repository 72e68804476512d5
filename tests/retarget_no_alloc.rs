//! Proof that [`RigBinding::apply`] allocates nothing: a counting global allocator wraps the
//! system allocator; after the binding and its scratch are created, thousands of ticks of
//! retargeting (local TRS and skinning matrices, current and interpolated poses) and the error
//! paths must allocate zero times, also with foot contacts (`apply_planted`: leg IK, plant
//! blend). Runs on a procedural rig with extra bones and a Z-up
//! armature (no shared assets needed), the same rig described from arrays, and, when present,
//! on CesiumMan.

use dfn::fixture;
use dfn::retarget::{GltfAsset, Rig, RigBinding, SkinSelect, Trs};
use dfn::{Character, Transform};
use dfn_io::rigs::{self, NameStyle, RigSpec};
use std::path::PathBuf;
use std::sync::Arc;

mod common;

use common::{counted, seeded};

#[global_allocator]
static GLOBAL: common::Counting = common::Counting;

fn check(asset: &GltfAsset, what: &str) {
    // The model size does not matter to the binding (24 canonical joints either way).
    let model = fixture::tiny_model();
    let rig = asset.rig(SkinSelect::First).unwrap();
    check_binding(&rig.bind(model.skeleton(), None).unwrap(), what);
}

fn check_binding(b: &RigBinding, what: &str) {
    let model = Arc::new(fixture::tiny_model());
    let n = b.joint_count();
    let mut c = Character::new(model.clone(), &seeded(0, 21)).unwrap();
    let mut sc = b.scratch();
    let mut out = vec![Trs::IDENTITY; n];
    let mut skin = vec![[0.0f32; 16]; n];
    let mut pose = vec![Transform::IDENTITY; model.joint_count()];
    let mut bad = pose.clone();
    bad[3].rotation = [f32::NAN, 0.0, 0.0, 1.0];
    // The fixture's skeleton is canonical, so the bundled contacts' joints fit it.
    let contacts = dfn::model::FootContacts::canonical(|_| 0.05, 0.05);
    let fb = b.clone().with_contacts(&contacts).unwrap();
    let root0 = c.root_transform();
    let mut fsc = fb.scratch();

    let ((), allocs) = counted(|| {
        for i in 0..3000 {
            c.advance(1.0 / 50.0).unwrap();
            b.apply(
                &c.root_transform(),
                c.pose(),
                &mut sc,
                &mut out,
                Some(&mut skin),
            )
            .unwrap();
            let root = c.interpolated_pose(c.alpha(), &mut pose).unwrap();
            b.apply(
                &root,
                &pose,
                &mut sc,
                &mut out,
                (i % 2 == 0).then_some(&mut skin[..]),
            )
            .unwrap();
            let _ = sc.world_position(i % n);
        }
        // With the model's foot contacts: the feet pass (leg IK, plant blend, hips drop).
        {
            for i in 0..3000 {
                c.advance(1.0 / 50.0).unwrap();
                let planted = [i % 7 < 4, i % 5 < 2];
                fb.apply_planted(
                    &c.root_transform(),
                    c.pose(),
                    &planted,
                    &mut fsc,
                    &mut out,
                    Some(&mut skin),
                )
                .unwrap();
                let root = c.interpolated_pose(c.alpha(), &mut pose).unwrap();
                fb.apply(&root, &pose, &mut fsc, &mut out, None).unwrap();
                let _ = fsc.plant_weight(i % 2);
            }
            fsc.reset_feet();
            assert!(
                fb.apply_planted(&root0, &bad, &[true], &mut fsc, &mut out, None)
                    .is_err()
            );
        }
        // Error paths allocate nothing either.
        let root = c.root_transform();
        assert!(b.apply(&root, &pose[..3], &mut sc, &mut out, None).is_err());
        assert!(b.apply(&root, &pose, &mut sc, &mut out[..1], None).is_err());
        assert!(
            b.apply(&root, &pose, &mut sc, &mut out, Some(&mut skin[..1]))
                .is_err()
        );
        assert!(b.apply(&root, &bad, &mut sc, &mut out, None).is_err());
    });
    assert_eq!(
        allocs, 0,
        "{what}: RigBinding::apply allocated {allocs} times"
    );
}

#[test]
fn apply_allocates_nothing() {
    let spec = RigSpec {
        names: NameStyle::Unreal,
        extra_spine: 2,
        forearm_twist: true,
        z_up_armature: true,
        root_joint: true,
        arm_down_deg: 40.0,
        ..RigSpec::default()
    };
    let asset = GltfAsset::from_slice(&rigs::humanoid_rig_glb(&spec).unwrap(), None).unwrap();
    check(&asset, "procedural rig");
    // Feet as IK targets under the root (driven in model space), facing -Z.
    let ik = RigSpec {
        names: NameStyle::Rigify,
        ik_feet: true,
        facing_back: true,
        ..RigSpec::default()
    };
    check(
        &GltfAsset::from_slice(&rigs::humanoid_rig_glb(&ik).unwrap(), None).unwrap(),
        "IK-feet rig",
    );
    // A rig described from arrays (no inverse bind matrices: the inverse rest world ones).
    let g = asset.rig(SkinSelect::First).unwrap();
    let r = g.rig();
    let rest: Vec<Trs> = r.joints().iter().map(|j| j.rest).collect();
    let offsets: Vec<[f32; 16]> = r.joints().iter().map(|j| j.parent_offset).collect();
    let arrays =
        Rig::with_parent_offsets(&r.names(), &r.parents(), &rest, None, Some(&offsets)).unwrap();
    let model = fixture::tiny_model();
    check_binding(
        &RigBinding::new(&arrays, model.skeleton(), None).unwrap(),
        "array rig",
    );
    let dir = std::env::var_os("DFN_ASSETS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/assets"));
    let p = dir.join("gltf/CesiumMan/CesiumMan.glb");
    if p.is_file() {
        check(&GltfAsset::load(&p).unwrap(), "CesiumMan");
    } else {
        eprintln!(
            "SKIPPED CesiumMan part: {} not found (set DFN_ASSETS_DIR)",
            p.display()
        );
    }
}
