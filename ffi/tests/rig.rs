//! The rig functions of the C ABI (`dfn_rig_*`): glTF rigs bound to a model's skeleton and
//! driven from a character, compared bit for bit with the Rust API
//! (`dfn::retarget::{GltfAsset, RigBinding}`), on the project's mannequin and, when the shared
//! test rigs are present (`$DFN_ASSETS_DIR`, default `<repo>/../shared/assets`), CesiumMan; and
//! their failures: NULL arguments, small buffers, bad bytes, bad bone maps, a quadruped (the
//! Fox), a scratch of another rig, bad `alpha`. Rigs from arrays (`dfn_rig_new`) filled from
//! a glTF rig's joints match the glTF rig bit for bit; bad arrays are refused; long messages
//! are cut with `...`; `alpha` is clamped alike everywhere.

mod common;

use common::*;
use dfn::*;
use dfn_rt::retarget::{BindingScratch, BoneMapFile, GltfAsset, Rig, RigBinding, SkinSelect, Trs};
use dfn_rt::{Character, Model, Transform};
use dfn_status::*;
use std::ffi::{CString, c_char};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};
use std::sync::Arc;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn mannequin() -> PathBuf {
    repo().join("assets/mannequin.glb")
}

/// A shared test rig (`gltf/<name>/<name>.<ext>`), or `None` with a message when the shared
/// assets are absent.
fn shared(name: &str, ext: &str) -> Option<PathBuf> {
    let d = std::env::var_os("DFN_ASSETS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared/assets"));
    let p = d.join(format!("gltf/{name}/{name}.{ext}"));
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED: {} not found (set DFN_ASSETS_DIR to the shared assets)",
            p.display()
        );
        None
    }
}

fn cstr(p: &Path) -> CString {
    CString::new(p.to_str().unwrap()).unwrap()
}

/// Load a rig from a file through the C ABI, panicking with the message on failure.
fn rig_file(path: &Path, m: *const dfn_model, bone_map: Option<&Path>) -> *mut dfn_rig {
    let p = cstr(path);
    let bm = bone_map.map(cstr);
    let mut r = null_mut();
    // SAFETY: NUL-terminated strings (or NULL), a live model, a valid out pointer.
    let s = unsafe {
        dfn_rig_load_file(
            p.as_ptr(),
            m,
            null(),
            bm.as_ref().map_or(null(), |b| b.as_ptr()),
            &mut r,
        )
    };
    assert_eq!(s, DFN_OK, "{}", last_error());
    assert!(!r.is_null());
    r
}

/// Load a rig from bytes through the C ABI.
fn rig_bytes(bytes: &[u8], m: *const dfn_model) -> *mut dfn_rig {
    let mut r = null_mut();
    // SAFETY: a valid slice, a live model, a valid out pointer.
    let s = unsafe { dfn_rig_load_bytes(bytes.as_ptr(), bytes.len(), m, null(), null(), &mut r) };
    assert_eq!(s, DFN_OK, "{}", last_error());
    r
}

fn scratch(r: *const dfn_rig) -> *mut dfn_rig_scratch {
    let mut s = null_mut();
    // SAFETY: a live rig and a valid out pointer.
    let st = unsafe { dfn_rig_scratch_new(r, &mut s) };
    assert_eq!(st, DFN_OK, "{}", last_error());
    s
}

type StrFn =
    unsafe extern "C" fn(*const dfn_rig, usize, *mut c_char, usize, *mut usize) -> dfn_status;

fn string_of(f: StrFn, r: *const dfn_rig, i: usize) -> String {
    let mut buf = [0u8; 128];
    let mut n = 0;
    // SAFETY: live rig, 128-byte buffer, writable length.
    let s = unsafe { f(r, i, buf.as_mut_ptr().cast(), buf.len(), &mut n) };
    assert_eq!(s, DFN_OK, "{}", last_error());
    String::from_utf8(buf[..n].to_vec()).unwrap()
}

fn bits_trs(t: &[Trs]) -> Vec<u32> {
    t.iter()
        .flat_map(|t| {
            t.translation
                .iter()
                .chain(&t.rotation)
                .chain(&t.scale)
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        })
        .collect()
}

fn bits_ctrs(t: &[dfn_trs]) -> Vec<u32> {
    t.iter()
        .flat_map(|t| {
            t.translation
                .iter()
                .chain(&t.rotation)
                .chain(&t.scale)
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The Rust binding as the C ABI makes it: with the model's foot contacts when it has them.
fn with_feet(b: RigBinding, model: &Model) -> RigBinding {
    b.with_model_contacts(model).unwrap()
}

/// What `dfn_rig_apply` does, through the Rust API: the pose at `alpha` retargeted with the
/// feet the character's foot lock pins.
fn rust_apply(
    bind: &RigBinding,
    sc: &mut BindingScratch,
    c: &Character,
    alpha: f32,
    pose: &mut [Transform],
    out: &mut [Trs],
    skin: &mut [[f32; 16]],
) {
    let root = c.interpolated_pose(alpha, pose).unwrap();
    let pinned: [bool; dfn_rt::model::MAX_FEET] = std::array::from_fn(|i| c.is_foot_pinned(i));
    bind.apply_planted(&root, pose, &pinned, sc, out, Some(skin))
        .unwrap();
}

fn bits(x: &[f32]) -> Vec<u32> {
    x.iter().map(|v| v.to_bits()).collect()
}

const TRS_SENTINEL: dfn_trs = dfn_trs {
    translation: [7.0; 3],
    rotation: [7.0; 4],
    scale: [7.0; 3],
};

/// The rig queries equal the Rust binding's.
fn check_queries(r: *const dfn_rig, b: &RigBinding) {
    let n = b.joint_count();
    // SAFETY: for the whole block: a live rig; every buffer is as large as the length passed.
    unsafe {
        let mut k = 0usize;
        assert_eq!(dfn_rig_joint_count(r, &mut k), DFN_OK);
        assert_eq!(k, n);
        for (j, joint) in b.rig().joints().iter().enumerate() {
            assert_eq!(string_of(dfn_rig_joint_name, r, j), joint.name);
            let bone = b.humanoid_map().bone_of(j).map_or("", |h| h.vrm_name());
            assert_eq!(string_of(dfn_rig_joint_bone, r, j), bone);
        }
        let mut parents = vec![99i32; n + 1];
        assert_eq!(
            dfn_rig_joint_parents(r, parents.as_mut_ptr(), n + 1),
            DFN_OK
        );
        let want: Vec<i32> = b
            .rig()
            .parents()
            .iter()
            .map(|p| p.map_or(-1, |p| p as i32))
            .collect();
        assert_eq!(&parents[..n], &want[..]);
        assert_eq!(parents[n], 99, "nothing written past the joint count");
        let mut rest = vec![TRS_SENTINEL; n];
        assert_eq!(dfn_rig_rest_pose(r, rest.as_mut_ptr(), n), DFN_OK);
        let want: Vec<Trs> = b.rig().joints().iter().map(|j| j.rest).collect();
        assert_eq!(bits_ctrs(&rest), bits_trs(&want));
        assert_eq!(dfn_rig_hips_joint(r, &mut k), DFN_OK);
        assert_eq!(k, b.hips_joint());
        assert_eq!(string_of(dfn_rig_joint_bone, r, k), "hips");
        let mut scale = 0.0f32;
        assert_eq!(dfn_rig_root_scale(r, &mut scale), DFN_OK);
        assert_eq!(scale.to_bits(), b.root_scale().to_bits());
    }
}

/// Stream a C character and a Rust character of the same model and seed for 3 s at a variable
/// frame rate; at every frame apply the rig through the C ABI (the character's alpha, 0, 1,
/// and the clamped -1 and 2) and the Rust API, and compare bit for bit.
fn compare_with_rust(path: &Path) {
    let bytes = tiny_bytes();
    let model = Arc::new(Model::from_bytes(&bytes).unwrap());
    let asset = GltfAsset::load(path).unwrap();
    let bind = with_feet(
        asset
            .rig(SkinSelect::First)
            .unwrap()
            .bind(model.skeleton(), None)
            .unwrap(),
        &model,
    );
    let mut sc = bind.scratch();
    let n = bind.joint_count();
    let mut rc = Character::new(model.clone(), &seeded(0, 5)).unwrap();

    let m = load(&bytes);
    let c = character(m, 5);
    let from_file = rig_file(path, m, None);
    let from_bytes = rig_bytes(&std::fs::read(path).unwrap(), m);
    // The rigs hold their own copy of the skeleton.
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
    check_queries(from_file, &bind);
    check_queries(from_bytes, &bind);
    let (s1, s2) = (scratch(from_file), scratch(from_bytes));

    let mut pose = vec![Transform::IDENTITY; model.joint_count()];
    let mut want = vec![Trs::IDENTITY; n];
    let mut want_skin = vec![[0.0f32; 16]; n];
    let mut got = vec![TRS_SENTINEL; n + 2];
    let mut got_skin = vec![7.0f32; 16 * (n + 2)];
    let mut got_nos = vec![TRS_SENTINEL; n];
    let mut dt = 0.005;
    let mut t = 0.0;
    let mut applied = 0;
    while t < 3.0 {
        dt = if dt > 0.045 { 0.004 } else { dt * 1.3 };
        t += dt;
        let mut ran = 0;
        // SAFETY: live character and out pointer.
        assert_eq!(unsafe { dfn_character_advance(c, dt, &mut ran) }, DFN_OK);
        assert_eq!(rc.advance(dt).unwrap(), ran);
        let mut a = 0.0f32;
        // SAFETY: as above.
        assert_eq!(unsafe { dfn_character_alpha(c, &mut a) }, DFN_OK);
        assert_eq!(a.to_bits(), rc.alpha().to_bits());
        // Out-of-range alphas are clamped: -1 is the previous tick's pose, 2 the current one's.
        for alpha in [-1.0, a, 0.0, 1.0, 2.0] {
            rust_apply(
                &bind,
                &mut sc,
                &rc,
                alpha.clamp(0.0, 1.0),
                &mut pose,
                &mut want,
                &mut want_skin,
            );
            let want_skin: Vec<f32> = want_skin.iter().flatten().copied().collect();
            for (r, s) in [(from_file, s1), (from_bytes, s2)] {
                // SAFETY: live handles; buffers of n + 2 transforms and matrices.
                let st = unsafe {
                    dfn_rig_apply(
                        r,
                        s,
                        c,
                        alpha,
                        got.as_mut_ptr(),
                        n + 2,
                        got_skin.as_mut_ptr(),
                        n + 2,
                    )
                };
                assert_eq!(st, DFN_OK, "{}", last_error());
                assert_eq!(bits_ctrs(&got[..n]), bits_trs(&want), "alpha {alpha}");
                assert_eq!(bits(&got_skin[..16 * n]), bits(&want_skin));
                assert_eq!(got[n], TRS_SENTINEL, "nothing written past the joint count");
                assert!(got_skin[16 * n..].iter().all(|&x| x == 7.0));
            }
            // Without skinning matrices.
            // SAFETY: live handles; a buffer of n transforms.
            let st = unsafe {
                dfn_rig_apply(
                    from_file,
                    s1,
                    c,
                    alpha,
                    got_nos.as_mut_ptr(),
                    n,
                    null_mut(),
                    0,
                )
            };
            assert_eq!(st, DFN_OK, "{}", last_error());
            assert_eq!(bits_ctrs(&got_nos), bits_trs(&want));
            applied += 1;
        }
    }
    assert!(applied > 300);
    // The hips move with the root motion; a mapped arm bone is turned away from its rest.
    let mut rest = vec![TRS_SENTINEL; n];
    // SAFETY: live rig, buffer of n transforms; then every handle freed once (the rigs before
    // their scratches: the scratches keep them alive).
    unsafe {
        assert_eq!(dfn_rig_rest_pose(from_file, rest.as_mut_ptr(), n), DFN_OK);
        dfn_rig_free(from_file);
        dfn_rig_free(from_bytes);
        dfn_rig_scratch_free(s1);
        dfn_rig_scratch_free(s2);
        dfn_character_free(c);
    }
    let hips = bind.hips_joint();
    assert_ne!(got_nos[hips].translation, rest[hips].translation);
    let arm = bind
        .humanoid_map()
        .get(dfn_rt::retarget::HumanBone::LeftUpperArm)
        .unwrap();
    assert_ne!(got_nos[arm].rotation, rest[arm].rotation);
}

#[test]
fn trs_layout_matches_the_runtime_and_the_header() {
    use std::mem::{align_of, offset_of, size_of};
    const HEADER: &str = include_str!("../../include/dfn.h");
    assert_eq!(size_of::<dfn_trs>(), 40);
    assert_eq!(align_of::<dfn_trs>(), 4);
    assert_eq!(offset_of!(dfn_trs, translation), 0);
    assert_eq!(offset_of!(dfn_trs, rotation), 12);
    assert_eq!(offset_of!(dfn_trs, scale), 28);
    assert_eq!(size_of::<Trs>(), 40);
    assert_eq!(align_of::<Trs>(), 4);
    assert_eq!(offset_of!(Trs, translation), 0);
    assert_eq!(offset_of!(Trs, rotation), 12);
    assert_eq!(offset_of!(Trs, scale), 28);
    assert!(HEADER.contains(
        "typedef struct dfn_trs {\n    // Translation in the parent node's frame.\n    float translation[3];"
    ));
    assert!(
        HEADER.contains("    float rotation[4];\n    // Scale.\n    float scale[3];\n} dfn_trs;")
    );
}

#[test]
fn mannequin_matches_the_rust_api() {
    compare_with_rust(&mannequin());
}

#[test]
fn cesium_man_matches_the_rust_api() {
    if let Some(p) = shared("CesiumMan", "glb") {
        compare_with_rust(&p);
    }
}

#[test]
fn the_humanoid_skin_of_several_is_bound_and_named() {
    let spec = dfn_io::rigs::RigSpec {
        prop_skin: true,
        ..Default::default()
    };
    let glb = dfn_io::rigs::humanoid_rig_glb(&spec).unwrap();
    let bytes = tiny_bytes();
    let model = Model::from_bytes(&bytes).unwrap();
    let asset = GltfAsset::from_slice(&glb, None).unwrap();
    assert_eq!(asset.skin_count(), 2);
    let g = asset.rig(SkinSelect::Humanoid).unwrap();
    assert_eq!(g.skin, 1, "the prop's skin comes first");
    let bind = with_feet(g.bind(model.skeleton(), None).unwrap(), &model);
    let m = load(&bytes);
    let r = rig_bytes(&glb, m);
    check_queries(r, &bind);
    let mut k = 0usize;
    // SAFETY: live handles and valid out pointers; each handle freed once.
    unsafe {
        assert_eq!(dfn_rig_skin(r, &mut k), DFN_OK);
        assert_eq!(k, 1);
        // A skin by name is taken as asked: the prop is no humanoid.
        let mut r2 = null_mut();
        let name = CString::new("Staff").unwrap();
        assert_eq!(
            dfn_rig_load_bytes(glb.as_ptr(), glb.len(), m, name.as_ptr(), null(), &mut r2),
            DFN_ERR_NOT_HUMANOID
        );
        assert!(r2.is_null());
        assert!(
            last_error().contains("missing required humanoid bones"),
            "{}",
            last_error()
        );
        dfn_rig_free(r);
        dfn_model_free(m);
    }
}

#[test]
fn a_bone_map_file_is_used() {
    let bytes = tiny_bytes();
    let model = Model::from_bytes(&bytes).unwrap();
    let dir = std::env::temp_dir().join(format!("dfn-ffi-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Leave the chest unmapped: the binding differs from the automatic one.
    let map_path = dir.join("map.ron");
    std::fs::write(&map_path, r#"(name: "test", bones: { "chest": "" })"#).unwrap();
    let map = BoneMapFile::load(&map_path).unwrap();
    let asset = GltfAsset::load(&mannequin()).unwrap();
    let rig = asset.rig(SkinSelect::First).unwrap();
    let bind = with_feet(rig.bind(model.skeleton(), Some(&map)).unwrap(), &model);
    let auto = with_feet(rig.bind(model.skeleton(), None).unwrap(), &model);
    assert_ne!(bind.humanoid_map(), auto.humanoid_map());
    let m = load(&bytes);
    let r = rig_file(&mannequin(), m, Some(&map_path));
    check_queries(r, &bind);
    // A skin chosen by name.
    let name = CString::new(
        rig.skin_name
            .clone()
            .expect("the mannequin's skin has a name"),
    )
    .unwrap();
    let p = cstr(&mannequin());
    let mut r2 = null_mut();
    // SAFETY: NUL-terminated strings, a live model, a valid out pointer; handles freed once.
    unsafe {
        assert_eq!(
            dfn_rig_load_file(p.as_ptr(), m, name.as_ptr(), null(), &mut r2),
            DFN_OK,
            "{}",
            last_error()
        );
        check_queries(r2, &auto);
        dfn_rig_free(r);
        dfn_rig_free(r2);
        dfn_model_free(m);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rigs_are_shared_across_threads() {
    let bytes = tiny_bytes();
    let m = load(&bytes);
    let r = rig_file(&mannequin(), m, None);
    let mut n = 0;
    // SAFETY: live rig, valid out pointer.
    unsafe { dfn_rig_joint_count(r, &mut n) };
    // Pointers as integers: the rig is immutable and may be used from several threads.
    let (ra, ma) = (r as usize, m as usize);
    let run = move || -> Vec<dfn_trs> {
        let (r, m) = (ra as *const dfn_rig, ma as *const dfn_model);
        let c = character(m, 3);
        let s = scratch(r);
        let mut out = vec![TRS_SENTINEL; n];
        // SAFETY: live handles owned by this thread (the rig and model shared read-only).
        unsafe {
            for _ in 0..40 {
                assert_eq!(dfn_character_tick(c), DFN_OK);
                assert_eq!(
                    dfn_rig_apply(r, s, c, 0.5, out.as_mut_ptr(), n, null_mut(), 0),
                    DFN_OK
                );
            }
            dfn_rig_scratch_free(s);
            dfn_character_free(c);
        }
        out
    };
    let here = run();
    let there: Vec<Vec<dfn_trs>> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..3).map(|_| sc.spawn(run)).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for t in there {
        assert_eq!(bits_ctrs(&t), bits_ctrs(&here));
    }
    // SAFETY: live handles, freed once.
    unsafe {
        dfn_rig_free(r);
        dfn_model_free(m);
    }
}

// ---------------------------------------------------------------------------------------------
// Failures.

fn null_arg(status: dfn_status, function: &str, arg: &str) {
    let msg = expect_err(status, DFN_ERR_NULL, &[]);
    assert!(msg.starts_with(&format!("{function}: ")), "{msg:?}");
    assert!(
        msg.contains(&format!("argument '{arg}' is NULL")),
        "{msg:?}"
    );
}

#[test]
fn null_for_every_pointer_argument() {
    let bytes = tiny_bytes();
    let m = load(&bytes);
    let path = cstr(&mannequin());
    let glb = std::fs::read(mannequin()).unwrap();
    let r = rig_file(&mannequin(), m, None);
    let s = scratch(r);
    let c = character(m, 1);
    let mut out = vec![TRS_SENTINEL; 64];
    let mut skin = vec![7.0f32; 16 * 64];
    let mut rp = null_mut();
    let mut sp = null_mut();
    let (mut z, mut f) = (0usize, 0.0f32);
    let mut parents = [0i32; 64];
    let mut buf = [0u8; 64];
    let b = buf.as_mut_ptr().cast::<c_char>();
    // SAFETY: for the whole block: every non-NULL pointer is valid; the NULL ones are rejected.
    unsafe {
        null_arg(
            dfn_rig_load_file(null(), m, null(), null(), &mut rp),
            "dfn_rig_load_file",
            "path",
        );
        null_arg(
            dfn_rig_load_file(path.as_ptr(), null(), null(), null(), &mut rp),
            "dfn_rig_load_file",
            "model",
        );
        null_arg(
            dfn_rig_load_file(path.as_ptr(), m, null(), null(), null_mut()),
            "dfn_rig_load_file",
            "out",
        );
        null_arg(
            dfn_rig_load_bytes(null(), 10, m, null(), null(), &mut rp),
            "dfn_rig_load_bytes",
            "bytes",
        );
        null_arg(
            dfn_rig_load_bytes(glb.as_ptr(), glb.len(), null(), null(), null(), &mut rp),
            "dfn_rig_load_bytes",
            "model",
        );
        null_arg(
            dfn_rig_load_bytes(glb.as_ptr(), glb.len(), m, null(), null(), null_mut()),
            "dfn_rig_load_bytes",
            "out",
        );
        assert!(rp.is_null(), "failed loads store nothing");
        null_arg(
            dfn_rig_joint_count(null(), &mut z),
            "dfn_rig_joint_count",
            "rig",
        );
        null_arg(
            dfn_rig_joint_count(r, null_mut()),
            "dfn_rig_joint_count",
            "count",
        );
        null_arg(
            dfn_rig_joint_name(null(), 0, b, 64, &mut z),
            "dfn_rig_joint_name",
            "rig",
        );
        null_arg(
            dfn_rig_joint_name(r, 0, b, 64, null_mut()),
            "dfn_rig_joint_name",
            "written",
        );
        let st = dfn_rig_joint_name(r, 0, null_mut(), 64, &mut z);
        expect_err(
            st,
            DFN_ERR_NULL,
            &["argument 'buf' is NULL but its length is 64"],
        );
        null_arg(
            dfn_rig_joint_bone(null(), 0, b, 64, &mut z),
            "dfn_rig_joint_bone",
            "rig",
        );
        null_arg(
            dfn_rig_joint_bone(r, 0, b, 64, null_mut()),
            "dfn_rig_joint_bone",
            "written",
        );
        null_arg(
            dfn_rig_joint_parents(null(), parents.as_mut_ptr(), 64),
            "dfn_rig_joint_parents",
            "rig",
        );
        null_arg(
            dfn_rig_joint_parents(r, null_mut(), 64),
            "dfn_rig_joint_parents",
            "parents",
        );
        null_arg(
            dfn_rig_rest_pose(null(), out.as_mut_ptr(), 64),
            "dfn_rig_rest_pose",
            "rig",
        );
        null_arg(
            dfn_rig_rest_pose(r, null_mut(), 64),
            "dfn_rig_rest_pose",
            "joints",
        );
        null_arg(
            dfn_rig_hips_joint(null(), &mut z),
            "dfn_rig_hips_joint",
            "rig",
        );
        null_arg(
            dfn_rig_hips_joint(r, null_mut()),
            "dfn_rig_hips_joint",
            "index",
        );
        null_arg(
            dfn_rig_root_scale(null(), &mut f),
            "dfn_rig_root_scale",
            "rig",
        );
        null_arg(
            dfn_rig_root_scale(r, null_mut()),
            "dfn_rig_root_scale",
            "scale",
        );
        null_arg(dfn_rig_skin(null(), &mut z), "dfn_rig_skin", "rig");
        null_arg(dfn_rig_skin(r, null_mut()), "dfn_rig_skin", "index");
        null_arg(
            dfn_rig_scratch_new(null(), &mut sp),
            "dfn_rig_scratch_new",
            "rig",
        );
        null_arg(
            dfn_rig_scratch_new(r, null_mut()),
            "dfn_rig_scratch_new",
            "out",
        );
        assert!(sp.is_null());
        let o = out.as_mut_ptr();
        let k = skin.as_mut_ptr();
        null_arg(
            dfn_rig_apply(null(), s, c, 0.5, o, 64, k, 64),
            "dfn_rig_apply",
            "rig",
        );
        null_arg(
            dfn_rig_apply(r, null_mut(), c, 0.5, o, 64, k, 64),
            "dfn_rig_apply",
            "scratch",
        );
        null_arg(
            dfn_rig_apply(r, s, null(), 0.5, o, 64, k, 64),
            "dfn_rig_apply",
            "character",
        );
        null_arg(
            dfn_rig_apply(r, s, c, 0.5, null_mut(), 64, k, 64),
            "dfn_rig_apply",
            "out_local",
        );
        assert!(out.iter().all(|t| *t == TRS_SENTINEL));
        assert!(skin.iter().all(|&x| x == 7.0));
        // The free functions accept NULL.
        dfn_rig_free(null_mut());
        dfn_rig_scratch_free(null_mut());
        dfn_rig_scratch_free(s);
        dfn_rig_free(r);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

/// Try to load `bytes` as a rig; the status, the message, and that nothing was stored.
fn bytes_fail(bytes: &[u8], m: *const dfn_model, want: dfn_status, needles: &[&str]) -> String {
    let mut r = null_mut();
    // SAFETY: a valid slice, a live model, a valid out pointer.
    let s = unsafe { dfn_rig_load_bytes(bytes.as_ptr(), bytes.len(), m, null(), null(), &mut r) };
    let msg = expect_err(s, want, needles);
    assert!(msg.starts_with("dfn_rig_load_bytes: "), "{msg}");
    assert!(r.is_null());
    msg
}

fn file_fail(
    path: &Path,
    m: *const dfn_model,
    skin: Option<&str>,
    bone_map: Option<&Path>,
    want: dfn_status,
    needles: &[&str],
) -> String {
    let p = cstr(path);
    let sk = skin.map(|s| CString::new(s).unwrap());
    let bm = bone_map.map(cstr);
    let mut r = null_mut();
    // SAFETY: NUL-terminated strings or NULL, a live model, a valid out pointer.
    let s = unsafe {
        dfn_rig_load_file(
            p.as_ptr(),
            m,
            sk.as_ref().map_or(null(), |s| s.as_ptr()),
            bm.as_ref().map_or(null(), |b| b.as_ptr()),
            &mut r,
        )
    };
    let msg = expect_err(s, want, needles);
    assert!(msg.starts_with("dfn_rig_load_file: "), "{msg}");
    assert!(r.is_null());
    msg
}

#[test]
fn bad_rigs_are_rejected_with_their_reason() {
    let m = load(&tiny_bytes());
    let glb = std::fs::read(mannequin()).unwrap();
    bytes_fail(b"", m, DFN_ERR_FORMAT, &["invalid glTF: JSON"]);
    bytes_fail(
        b"not a glTF at all",
        m,
        DFN_ERR_FORMAT,
        &["invalid glTF: JSON"],
    );
    bytes_fail(
        &glb[..glb.len() / 2],
        m,
        DFN_ERR_FORMAT,
        &["invalid glTF: GLB"],
    );
    let mut bad = glb.clone();
    bad[4] = 9; // GLB version 9
    bytes_fail(&bad, m, DFN_ERR_FORMAT, &["invalid glTF"]);
    // A .gltf with an external buffer needs its file.
    let gltf = br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"x.bin","byteLength":4}]}"#;
    bytes_fail(gltf, m, DFN_ERR_FORMAT, &["not loaded from a file"]);
    // No skin.
    let noskin = br#"{"asset":{"version":"2.0"},"nodes":[{"name":"a"}],"scenes":[{"nodes":[0]}]}"#;
    bytes_fail(
        noskin,
        m,
        DFN_ERR_FORMAT,
        &["unusable skin: the document has no skin"],
    );

    let dir = std::env::temp_dir().join(format!("dfn-ffi-rig-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    file_fail(
        &dir.join("missing.glb"),
        m,
        None,
        None,
        DFN_ERR_IO,
        &["missing.glb"],
    );
    file_fail(
        &mannequin(),
        m,
        Some("no such skin"),
        None,
        DFN_ERR_FORMAT,
        &["no skin named \"no such skin\""],
    );
    file_fail(
        &mannequin(),
        m,
        None,
        Some(&dir.join("nomap.ron")),
        DFN_ERR_IO,
        &[&format!(
            "dfn_rig_load_file: bone map {}: ",
            dir.join("nomap.ron").display()
        )],
    );
    let bad_ron = dir.join("bad.ron");
    std::fs::write(&bad_ron, "(bones: {").unwrap();
    file_fail(
        &mannequin(),
        m,
        None,
        Some(&bad_ron),
        DFN_ERR_FORMAT,
        &["bad RON bone map"],
    );
    let bad_bone = dir.join("bad_bone.ron");
    std::fs::write(&bad_bone, r#"(bones: { "tail": "Hips" })"#).unwrap();
    file_fail(
        &mannequin(),
        m,
        None,
        Some(&bad_bone),
        DFN_ERR_FORMAT,
        &["\"tail\" is not a humanoid bone name"],
    );
    let bad_joint = dir.join("bad_joint.ron");
    std::fs::write(&bad_joint, r#"(bones: { "hips": "no_such_joint" })"#).unwrap();
    file_fail(
        &mannequin(),
        m,
        None,
        Some(&bad_joint),
        DFN_ERR_FORMAT,
        &["no_such_joint"],
    );
    // Not UTF-8.
    let p = cstr(&mannequin());
    let mut r = null_mut();
    // SAFETY: NUL-terminated strings, a live model, a valid out pointer.
    let s = unsafe { dfn_rig_load_file(p.as_ptr(), m, c"\xff".as_ptr(), null(), &mut r) };
    expect_err(
        s,
        DFN_ERR_INVALID_ARG,
        &["argument 'skin_name' is not valid UTF-8"],
    );
    assert!(r.is_null());
    let _ = std::fs::remove_dir_all(&dir);
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

#[test]
fn the_fox_is_not_a_humanoid() {
    let Some(fox) = shared("Fox", "glb") else {
        return;
    };
    let m = load(&tiny_bytes());
    let needles = [
        "cannot retarget: the rig is not a humanoid",
        "missing required humanoid bones (VRM names): hips, spine, head, leftUpperArm",
        "b_Hip_01",
    ];
    let msg = file_fail(&fox, m, None, None, DFN_ERR_NOT_HUMANOID, &needles);
    eprintln!("Fox ({} bytes): {msg}", msg.len());
    assert!(msg.len() < DFN_ERROR_MESSAGE_MAX);
    // The joint list does not fit: the message is cut and says so.
    assert!(msg.ends_with("..."), "{msg}");
    bytes_fail(
        &std::fs::read(&fox).unwrap(),
        m,
        DFN_ERR_NOT_HUMANOID,
        &needles,
    );
    // A .gltf with data: buffers loads from bytes too, and a two-bone skin is no humanoid.
    if let Some(simple) = shared("SimpleSkin", "gltf") {
        bytes_fail(
            &std::fs::read(&simple).unwrap(),
            m,
            DFN_ERR_NOT_HUMANOID,
            &["missing required humanoid bones"],
        );
    }
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

#[test]
fn bad_apply_arguments_write_nothing() {
    let m = load(&tiny_bytes());
    let r = rig_file(&mannequin(), m, None);
    let other = rig_file(&mannequin(), m, None);
    let s = scratch(r);
    let s_other = scratch(other);
    let c = character(m, 1);
    let mut n = 0;
    // SAFETY: live rig, valid out pointer.
    unsafe { dfn_rig_joint_count(r, &mut n) };
    let mut out = vec![TRS_SENTINEL; n];
    let mut skin = vec![7.0f32; 16 * n];
    let untouched = |out: &[dfn_trs], skin: &[f32]| {
        assert!(out.iter().all(|t| *t == TRS_SENTINEL));
        assert!(skin.iter().all(|&x| x == 7.0));
    };
    let (o, k) = (out.as_mut_ptr(), skin.as_mut_ptr());
    // SAFETY: for the whole block: live handles; buffers of n elements (smaller lengths are
    // passed on purpose).
    unsafe {
        let st = dfn_rig_apply(r, s, c, 0.5, o, n - 1, k, n);
        expect_err(
            st,
            DFN_ERR_BUFFER_TOO_SMALL,
            &[&format!(
                "dfn_rig_apply: buffer too small: 'out_local' holds {} transforms, needs {n}",
                n - 1
            )],
        );
        let st = dfn_rig_apply(r, s, c, 0.5, o, n, k, 3);
        expect_err(
            st,
            DFN_ERR_BUFFER_TOO_SMALL,
            &[&format!("'out_skinning' holds 3 matrices, needs {n}")],
        );
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let st = dfn_rig_apply(r, s, c, bad, o, n, k, n);
            expect_err(st, DFN_ERR_INVALID_ARG, &["alpha must be finite"]);
        }
        let st = dfn_rig_apply(r, s_other, c, 0.5, o, n, k, n);
        expect_err(
            st,
            DFN_ERR_INVALID_ARG,
            &["'scratch' was made for another rig"],
        );
        let st = dfn_rig_apply(r, s, c, 0.5, o.cast::<u8>().add(1).cast(), n, k, n);
        expect_err(st, DFN_ERR_INVALID_ARG, &["'out_local' is not aligned"]);
        let st = dfn_rig_apply(r, s, c, 0.5, o, n, k.cast::<u8>().add(2).cast(), n);
        expect_err(st, DFN_ERR_INVALID_ARG, &["'out_skinning' is not aligned"]);
        untouched(&out, &skin);
        // Query errors.
        let mut z = 0usize;
        let mut buf = [0u8; 4];
        let st = dfn_rig_joint_name(r, n, buf.as_mut_ptr().cast(), 4, &mut z);
        expect_err(
            st,
            DFN_ERR_INVALID_ARG,
            &[&format!(
                "joint index {n} is out of range (the rig has {n})"
            )],
        );
        let st = dfn_rig_joint_bone(r, n + 5, buf.as_mut_ptr().cast(), 4, &mut z);
        expect_err(st, DFN_ERR_INVALID_ARG, &["out of range"]);
        let mut hips = 0;
        dfn_rig_hips_joint(r, &mut hips);
        let st = dfn_rig_joint_bone(r, hips, buf.as_mut_ptr().cast(), 4, &mut z);
        expect_err(
            st,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["the bone name needs 5 bytes, got 4"],
        );
        assert_eq!(z, 5);
        assert_eq!(&buf, b"hip\0");
        let st = dfn_rig_joint_bone(r, hips, null_mut(), 0, &mut z);
        assert_eq!(st, DFN_ERR_BUFFER_TOO_SMALL);
        assert_eq!(z, 5, "a size query");
        let mut parents = vec![99i32; n];
        let st = dfn_rig_joint_parents(r, parents.as_mut_ptr(), n - 1);
        expect_err(st, DFN_ERR_BUFFER_TOO_SMALL, &["'parents' holds"]);
        assert!(parents.iter().all(|&p| p == 99));
        let st = dfn_rig_rest_pose(r, o, 1);
        expect_err(
            st,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["'joints' holds 1 transforms"],
        );
        untouched(&out, &skin);
        // And after all that, it works.
        assert_eq!(dfn_rig_apply(r, s, c, -1.0, o, n, k, n), DFN_OK);
        assert!(out.iter().all(|t| *t != TRS_SENTINEL));
        dfn_rig_scratch_free(s);
        dfn_rig_scratch_free(s_other);
        dfn_rig_free(r);
        dfn_rig_free(other);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

// ---------------------------------------------------------------------------------------------
// Rigs from arrays (`dfn_rig_new`).

/// A rig's joints as the C arrays of `dfn_rig_new`.
struct CArrays {
    names: Vec<CString>,
    parents: Vec<i32>,
    t: Vec<f32>,
    r: Vec<f32>,
    s: Vec<f32>,
    ibm: Vec<f32>,
    off: Vec<f32>,
}

impl CArrays {
    fn of(rig: &Rig) -> CArrays {
        let j = rig.joints();
        CArrays {
            names: j
                .iter()
                .map(|j| CString::new(j.name.clone()).unwrap())
                .collect(),
            parents: j
                .iter()
                .map(|j| j.parent.map_or(-1, |p| p as i32))
                .collect(),
            t: j.iter().flat_map(|j| j.rest.translation).collect(),
            r: j.iter().flat_map(|j| j.rest.rotation).collect(),
            s: j.iter().flat_map(|j| j.rest.scale).collect(),
            ibm: j.iter().flat_map(|j| j.inverse_bind).collect(),
            off: j.iter().flat_map(|j| j.parent_offset).collect(),
        }
    }

    fn len(&self) -> usize {
        self.names.len()
    }

    fn name_ptrs(&self) -> Vec<*const c_char> {
        self.names.iter().map(|n| n.as_ptr()).collect()
    }

    /// Call `dfn_rig_new` with these arrays (`with_bind_and_offsets`: pass the inverse bind
    /// matrices and parent offsets, otherwise NULL for both).
    fn new_rig(
        &self,
        m: *const dfn_model,
        with_bind_and_offsets: bool,
        out: &mut *mut dfn_rig,
    ) -> dfn_status {
        let names = self.name_ptrs();
        let opt = |v: &Vec<f32>| {
            if with_bind_and_offsets {
                v.as_ptr()
            } else {
                null()
            }
        };
        // SAFETY: arrays of the lengths dfn_rig_new reads, a live model, a valid out pointer.
        unsafe {
            dfn_rig_new(
                self.len(),
                names.as_ptr(),
                self.parents.as_ptr(),
                self.t.as_ptr(),
                self.r.as_ptr(),
                self.s.as_ptr(),
                opt(&self.ibm),
                opt(&self.off),
                m,
                null(),
                out,
            )
        }
    }
}

fn rig_new(a: &CArrays, m: *const dfn_model, with_bind_and_offsets: bool) -> *mut dfn_rig {
    let mut r = null_mut();
    let s = a.new_rig(m, with_bind_and_offsets, &mut r);
    assert_eq!(s, DFN_OK, "{}", last_error());
    assert!(!r.is_null());
    let mut k = 0usize;
    // SAFETY: a live rig and a valid out pointer.
    assert_eq!(unsafe { dfn_rig_skin(r, &mut k) }, DFN_OK);
    assert_eq!(k, usize::MAX, "an array rig has no glTF skin");
    r
}

/// `dfn_rig_apply` output (local TRS and skinning matrices) as bits.
fn c_apply(
    r: *const dfn_rig,
    s: *mut dfn_rig_scratch,
    c: *const dfn_character,
    alpha: f32,
) -> Vec<u32> {
    let mut n = 0;
    // SAFETY: a live rig and a valid out pointer.
    unsafe { dfn_rig_joint_count(r, &mut n) };
    let mut local = vec![TRS_SENTINEL; n];
    let mut skin = vec![7.0f32; 16 * n];
    // SAFETY: live handles; buffers of n transforms and n matrices.
    let st = unsafe { dfn_rig_apply(r, s, c, alpha, local.as_mut_ptr(), n, skin.as_mut_ptr(), n) };
    assert_eq!(st, DFN_OK, "{}", last_error());
    let mut v = bits_ctrs(&local);
    v.extend(bits(&skin));
    v
}

/// The glTF rig in `glb` and the same rig from arrays through `dfn_rig_new`: equal queries, and
/// bit-identical `dfn_rig_apply` output over 100 ticks (and equal to the Rust array rig).
fn arrays_match_gltf(glb: &[u8], what: &str) {
    let bytes = tiny_bytes();
    let model = Model::from_bytes(&bytes).unwrap();
    let g = GltfAsset::from_slice(glb, None)
        .unwrap()
        .rig(SkinSelect::First)
        .unwrap();
    let a = CArrays::of(g.rig());
    let rust_arrays = {
        let j = g.rig().joints();
        let rest: Vec<Trs> = j.iter().map(|j| j.rest).collect();
        let ibm: Vec<[f32; 16]> = j.iter().map(|j| j.inverse_bind).collect();
        let off: Vec<[f32; 16]> = j.iter().map(|j| j.parent_offset).collect();
        Rig::with_parent_offsets(
            &g.rig().names(),
            &g.rig().parents(),
            &rest,
            Some(&ibm),
            Some(&off),
        )
        .unwrap()
    };
    assert_eq!(&rust_arrays, g.rig());
    let bind = with_feet(
        RigBinding::new(&rust_arrays, model.skeleton(), None).unwrap(),
        &model,
    );

    let m = load(&bytes);
    let from_gltf = rig_bytes(glb, m);
    let from_arrays = rig_new(&a, m, true);
    check_queries(from_gltf, &bind);
    check_queries(from_arrays, &bind);
    let (s1, s2) = (scratch(from_gltf), scratch(from_arrays));
    let c = character(m, 11);
    let mut rc = Character::new(Arc::new(model), &seeded(0, 11)).unwrap();
    let mut sc = bind.scratch();
    let n = bind.joint_count();
    let mut pose = vec![Transform::IDENTITY; rc.model().joint_count()];
    let (mut want, mut want_skin) = (vec![Trs::IDENTITY; n], vec![[0.0f32; 16]; n]);
    for t in 0..100 {
        let dt = 0.011 * (1 + t % 6) as f64;
        let mut ran = 0;
        // SAFETY: a live character and out pointer.
        assert_eq!(unsafe { dfn_character_advance(c, dt, &mut ran) }, DFN_OK);
        rc.advance(dt).unwrap();
        for alpha in [rc.alpha(), 1.0] {
            let x = c_apply(from_gltf, s1, c, alpha);
            let y = c_apply(from_arrays, s2, c, alpha);
            assert!(
                x == y,
                "{what}: tick {t}, alpha {alpha}: the array rig differs"
            );
            rust_apply(
                &bind,
                &mut sc,
                &rc,
                alpha,
                &mut pose,
                &mut want,
                &mut want_skin,
            );
            let mut w = bits_trs(&want);
            w.extend(bits(want_skin.as_flattened()));
            assert!(x == w, "{what}: tick {t}: C differs from Rust");
        }
    }
    // SAFETY: live handles, each freed once.
    unsafe {
        dfn_rig_scratch_free(s1);
        dfn_rig_scratch_free(s2);
        dfn_rig_free(from_gltf);
        dfn_rig_free(from_arrays);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn array_rigs_match_gltf_rigs_bit_for_bit() {
    arrays_match_gltf(&std::fs::read(mannequin()).unwrap(), "mannequin");
    let spec = dfn_io::rigs::RigSpec {
        names: dfn_io::rigs::NameStyle::Mixamo,
        z_up_armature: true,
        root_joint: true,
        forearm_twist: true,
        ..Default::default()
    };
    arrays_match_gltf(
        &dfn_io::rigs::humanoid_rig_glb(&spec).unwrap(),
        "Z-up armature + root joint",
    );
}

#[test]
fn an_engine_rig_needs_no_inverse_bind_matrices() {
    // The mannequin's joints without inverse bind matrices or offsets: the local transforms
    // are the glTF rig's (its nodes have no parents other than joints), the skinning
    // matrices are world * inverse(rest world), identity at rest.
    let m = load(&tiny_bytes());
    let glb = std::fs::read(mannequin()).unwrap();
    let g = GltfAsset::from_slice(&glb, None)
        .unwrap()
        .rig(SkinSelect::First)
        .unwrap();
    let a = CArrays::of(g.rig());
    let r1 = rig_bytes(&glb, m);
    let r2 = rig_new(&a, m, false);
    let (s1, s2) = (scratch(r1), scratch(r2));
    let c = character(m, 2);
    let n = a.len();
    for _ in 0..20 {
        // SAFETY: a live character.
        assert_eq!(unsafe { dfn_character_tick(c) }, DFN_OK);
        let x = c_apply(r1, s1, c, 1.0);
        let y = c_apply(r2, s2, c, 1.0);
        assert_eq!(x[..10 * n], y[..10 * n], "local transforms");
        for (u, v) in x[10 * n..].iter().zip(&y[10 * n..]) {
            assert!((f32::from_bits(*u) - f32::from_bits(*v)).abs() < 1e-4);
        }
    }
    // SAFETY: live handles, each freed once.
    unsafe {
        dfn_rig_scratch_free(s1);
        dfn_rig_scratch_free(s2);
        dfn_rig_free(r1);
        dfn_rig_free(r2);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

/// The mannequin's arrays, and a `dfn_rig_new` call on (possibly modified) copies of them.
struct NewCall {
    a: CArrays,
    names: Vec<*const c_char>,
}

impl NewCall {
    fn mannequin() -> NewCall {
        let g = GltfAsset::load(&mannequin())
            .unwrap()
            .rig(SkinSelect::First)
            .unwrap();
        let a = CArrays::of(g.rig());
        let names = a.name_ptrs();
        NewCall { a, names }
    }

    /// Call with everything given, expecting `want` with the needles; nothing is stored.
    #[track_caller]
    fn fails(&self, m: *const dfn_model, want: dfn_status, needles: &[&str]) -> String {
        let mut r = null_mut();
        // SAFETY: arrays of the lengths dfn_rig_new reads, a live model, a valid out pointer.
        let s = unsafe {
            dfn_rig_new(
                self.a.len(),
                self.names.as_ptr(),
                self.a.parents.as_ptr(),
                self.a.t.as_ptr(),
                self.a.r.as_ptr(),
                self.a.s.as_ptr(),
                self.a.ibm.as_ptr(),
                self.a.off.as_ptr(),
                m,
                null(),
                &mut r,
            )
        };
        let msg = expect_err(s, want, needles);
        assert!(msg.starts_with("dfn_rig_new: "), "{msg}");
        assert!(r.is_null());
        msg
    }
}

#[test]
fn rig_new_rejects_null_and_bad_arrays() {
    let m = load(&tiny_bytes());
    let base = NewCall::mannequin();
    let a = &base.a;
    let n = a.len();
    let names = base.names.clone();
    let mut r = null_mut();
    // NULL for every required pointer argument; NULL optional arrays are fine.
    // SAFETY: for the whole block: every non-NULL pointer is valid for the lengths read.
    unsafe {
        let call = |names: *const *const c_char,
                    parents: *const i32,
                    t: *const f32,
                    rot: *const f32,
                    model: *const dfn_model,
                    out: *mut *mut dfn_rig| {
            dfn_rig_new(
                n,
                names,
                parents,
                t,
                rot,
                null(),
                null(),
                null(),
                model,
                null(),
                out,
            )
        };
        let (p, t, q) = (a.parents.as_ptr(), a.t.as_ptr(), a.r.as_ptr());
        let np = names.as_ptr();
        null_arg(call(null(), p, t, q, m, &mut r), "dfn_rig_new", "names");
        null_arg(call(np, null(), t, q, m, &mut r), "dfn_rig_new", "parents");
        null_arg(
            call(np, p, null(), q, m, &mut r),
            "dfn_rig_new",
            "rest_translations",
        );
        null_arg(
            call(np, p, t, null(), m, &mut r),
            "dfn_rig_new",
            "rest_rotations",
        );
        null_arg(call(np, p, t, q, null(), &mut r), "dfn_rig_new", "model");
        null_arg(call(np, p, t, q, m, null_mut()), "dfn_rig_new", "out");
        assert!(r.is_null());
        // Misaligned arrays.
        let st = call(np, p.cast::<u8>().add(1).cast(), t, q, m, &mut r);
        expect_err(st, DFN_ERR_INVALID_ARG, &["'parents' is not aligned"]);
        // Joint counts.
        for bad in [0, 4097] {
            let st = dfn_rig_new(bad, np, p, t, q, null(), null(), null(), m, null(), &mut r);
            expect_err(
                st,
                DFN_ERR_INVALID_ARG,
                &[&format!("joint_count {bad} is outside 1..=4096")],
            );
        }
        assert!(r.is_null());
        // A bone map file that does not exist: the message says it is the bone map.
        let dir = std::env::temp_dir().join(format!("dfn-ffi-rig-new-{}", std::process::id()));
        let missing = cstr(&dir.join("nomap.ron"));
        let st = dfn_rig_new(
            n,
            np,
            p,
            t,
            q,
            null(),
            null(),
            null(),
            m,
            missing.as_ptr(),
            &mut r,
        );
        expect_err(
            st,
            DFN_ERR_IO,
            &[&format!(
                "dfn_rig_new: bone map {}: ",
                dir.join("nomap.ron").display()
            )],
        );
        assert!(r.is_null());
        // And with everything right it works (NULL scales, bind matrices and offsets).
        assert_eq!(call(np, p, t, q, m, &mut r), DFN_OK, "{}", last_error());
        dfn_rig_free(r);
    }

    // Bad names.
    let mut c = NewCall::mannequin();
    c.names[3] = null();
    c.fails(m, DFN_ERR_NULL, &["argument 'names': names[3] is NULL"]);
    let mut c = NewCall::mannequin();
    c.names[2] = c"\xff\xfe".as_ptr();
    c.fails(m, DFN_ERR_INVALID_ARG, &["names[2] is not valid UTF-8"]);
    let mut c = NewCall::mannequin();
    c.names[4] = c"".as_ptr();
    c.fails(
        m,
        DFN_ERR_INVALID_ARG,
        &["invalid rig: joint 4 has an empty name"],
    );
    let mut c = NewCall::mannequin();
    c.names[5] = c.names[1];
    c.fails(m, DFN_ERR_INVALID_ARG, &["joints 1 and 5 are both named"]);
    // Bad parents.
    let mut c = NewCall::mannequin();
    c.a.parents[3] = -2;
    c.fails(m, DFN_ERR_INVALID_ARG, &["parents[3] is -2: -1 for a root"]);
    let mut c = NewCall::mannequin();
    c.a.parents[3] = n as i32;
    c.fails(
        m,
        DFN_ERR_INVALID_ARG,
        &[&format!("parent {n} is out of range")],
    );
    let mut c = NewCall::mannequin();
    c.a.parents[0] = 3; // the hips below a spine joint that is below the hips
    c.fails(m, DFN_ERR_INVALID_ARG, &["the parents form a cycle"]);
    // Non-finite values in every float array.
    for (what, k) in [
        ("rest_translations", 0),
        ("rest_rotations", 1),
        ("rest_scales", 2),
        ("inverse_bind_matrices", 3),
        ("parent_offsets", 4),
    ] {
        let mut c = NewCall::mannequin();
        let v = match k {
            0 => &mut c.a.t,
            1 => &mut c.a.r,
            2 => &mut c.a.s,
            3 => &mut c.a.ibm,
            _ => &mut c.a.off,
        };
        v[7] = if k % 2 == 0 {
            f32::NAN
        } else {
            f32::NEG_INFINITY
        };
        let msg = c.fails(m, DFN_ERR_NON_FINITE, &[&format!("{what}[7] is ")]);
        assert!(msg.contains("values must be finite"), "{msg}");
    }
    // Rotations that are not unit quaternions; a parent offset that is not affine.
    let mut c = NewCall::mannequin();
    c.a.r[4 * 2..4 * 3].copy_from_slice(&[0.0; 4]);
    c.fails(
        m,
        DFN_ERR_INVALID_ARG,
        &["joint 2 (\"Spine\")", "not a unit quaternion"],
    );
    let mut c = NewCall::mannequin();
    c.a.off[16 * 6 + 3] = 1.0;
    c.fails(m, DFN_ERR_INVALID_ARG, &["parent offset is not affine"]);
    // Not a humanoid: the mannequin without legs.
    let mut c = NewCall::mannequin();
    for (j, name) in c.a.names.iter().enumerate() {
        if name.to_str().unwrap().contains("Leg") {
            c.a.parents[j] = -1;
        }
    }
    let names: Vec<String> =
        c.a.names
            .iter()
            .map(|s| s.to_str().unwrap().replace("Leg", "Paw"))
            .collect();
    c.a.names = names
        .iter()
        .map(|s| CString::new(s.as_str()).unwrap())
        .collect();
    c.names = c.a.name_ptrs();
    c.fails(m, DFN_ERR_NOT_HUMANOID, &["leftUpperLeg", "LeftUpPaw"]);
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

#[test]
fn long_messages_end_with_an_ellipsis() {
    // A rig of 80 joints with long, non-ASCII names is no humanoid: the message lists every
    // joint, far more than fits; it is cut at a character boundary and ends with "...".
    let m = load(&tiny_bytes());
    let names: Vec<CString> = (0..80)
        .map(|i| CString::new(format!("関節_{i:02}_ñandú")).unwrap())
        .collect();
    let ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
    let parents: Vec<i32> = (0..80).map(|i| i - 1).collect();
    let t: Vec<f32> = (0..80).flat_map(|_| [0.0, 0.1, 0.0]).collect();
    let r: Vec<f32> = (0..80).flat_map(|_| [0.0, 0.0, 0.0, 1.0]).collect();
    let mut out = null_mut();
    // SAFETY: arrays of 80 joints, a live model, a valid out pointer.
    let st = unsafe {
        dfn_rig_new(
            80,
            ptrs.as_ptr(),
            parents.as_ptr(),
            t.as_ptr(),
            r.as_ptr(),
            null(),
            null(),
            null(),
            m,
            null(),
            &mut out,
        )
    };
    let msg = expect_err(st, DFN_ERR_NOT_HUMANOID, &["dfn_rig_new: cannot retarget"]);
    assert!(msg.len() < DFN_ERROR_MESSAGE_MAX && msg.len() >= DFN_ERROR_MESSAGE_MAX - 4);
    let body = msg
        .strip_suffix("...")
        .expect("a cut message ends with ...");
    assert!(body.contains("関節_00_ñandú, 関節_01_ñandú"), "{msg}");
    // A size query reports the cut message's size.
    let mut need = 0;
    // SAFETY: a size query (NULL buffer, length 0) and a valid out pointer.
    let s = unsafe { dfn_last_error_message(null_mut(), 0, &mut need) };
    assert_eq!(s, DFN_ERR_BUFFER_TOO_SMALL);
    assert_eq!(need, msg.len() + 1);
    // A short message has no ellipsis.
    // SAFETY: a live model, out NULL on purpose.
    let st = unsafe {
        dfn_rig_new(
            1,
            ptrs.as_ptr(),
            parents.as_ptr(),
            t.as_ptr(),
            r.as_ptr(),
            null(),
            null(),
            null(),
            m,
            null(),
            null_mut(),
        )
    };
    let msg = expect_err(st, DFN_ERR_NULL, &["argument 'out' is NULL"]);
    assert!(!msg.ends_with("..."));
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

#[test]
fn alpha_is_clamped_the_same_everywhere() {
    // 0 and below: the previous tick's pose; 1 and above: the current tick's; in
    // dfn_character_interpolated_pose and dfn_rig_apply alike.
    let m = load(&tiny_bytes());
    let r = rig_file(&mannequin(), m, None);
    let s = scratch(r);
    let c = character(m, 8);
    let pose_at = |alpha: f32| {
        let mut p = vec![SENTINEL; 24];
        let mut root = SENTINEL;
        // SAFETY: a live character, 24 transforms, a valid out pointer.
        let st =
            unsafe { dfn_character_interpolated_pose(c, alpha, p.as_mut_ptr(), 24, &mut root) };
        assert_eq!(st, DFN_OK, "{}", last_error());
        p.push(root);
        p.iter()
            .flat_map(|t| t.rotation.into_iter().chain(t.translation))
            .map(f32::to_bits)
            .collect::<Vec<_>>()
    };
    for _ in 0..5 {
        // SAFETY: a live character.
        assert_eq!(unsafe { dfn_character_tick(c) }, DFN_OK);
    }
    assert_ne!(pose_at(0.0), pose_at(1.0), "the last two ticks differ");
    for below in [-0.0, -1e-9, -0.5, -1.0, -1e30] {
        assert_eq!(pose_at(below), pose_at(0.0), "alpha {below}");
        assert_eq!(
            c_apply(r, s, c, below),
            c_apply(r, s, c, 0.0),
            "alpha {below}"
        );
    }
    for above in [1.0 + 1e-7, 1.5, 2.0, 1e30] {
        assert_eq!(pose_at(above), pose_at(1.0), "alpha {above}");
        assert_eq!(
            c_apply(r, s, c, above),
            c_apply(r, s, c, 1.0),
            "alpha {above}"
        );
    }
    // SAFETY: live handles, each freed once.
    unsafe {
        dfn_rig_scratch_free(s);
        dfn_rig_free(r);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}
