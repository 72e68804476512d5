//! Pelvis orientation and bone directions on real and procedural rigs, driven by the bundled
//! trained model (`assets/models/dfn-control.dfn`, 10 s = 300 ticks from every seed state).
//!
//! Per rig (docs/retarget.md, "Checks and measured results"):
//!
//! * **pelvis**: the angle between the target hips' frame and the source hips' frame, both
//!   defined the same robust way in each skeleton's rest pose (up = hips to neck, or head when
//!   there is no neck; across = left upper leg minus right upper leg) and carried by the hips'
//!   world rotation at every tick. Target: within 5 degrees on every rig.
//! * **torso**: the same frame built from the current joint positions (hips, neck, upper legs)
//!   of each pose; it also moves with the spine, so it is reported, not checked.
//! * **bones**: the angle between each mapped target bone (from its joint to the next mapped
//!   joint below it) and its source bone, over every tick: median <= 5 degrees, p95 <= 15.
//!
//! The shared rigs come from `$DFN_ASSETS_DIR` (default `../shared/assets`), skipped with a
//! `SKIPPED:` line when absent. The procedural rigs (`dfn_io::rigs`) include the failure modes
//! of a thighs-only pelvis alignment: thighs level with or above the pelvis joint, a pelvis
//! joint above the first spine joint, and zero-length bones.

use dfn::retarget::{BindError, GltfAsset, HumanBone, RigBinding, SkinSelect, Trs};
use dfn::{Model, Transform};
use dfn_io::rigs::{NameStyle, RigSpec};
use glam::{Mat3, Mat4, Quat, Vec3};

mod shared_assets;
use shared_assets::{
    RigUnderTest, SourceTick, assets_dir, bundled_model, convention_rigs, procedural, shared_rigs,
    source_child_towards, source_clips, source_world, unreal_extras_spec,
};

/// Ticks per seed state (10 s at 30 Hz).
const TICKS: usize = 300;
/// Pelvis target, degrees.
const PELVIS_MAX_DEG: f32 = 5.0;
/// Bone direction targets, degrees.
const BONE_MEDIAN_DEG: f32 = 5.0;
const BONE_P95_DEG: f32 = 15.0;

/// An orthonormal frame (columns: across, up, forward) from an across and an up vector; the
/// across axis is kept, up is made orthogonal to it.
fn frame(across: Vec3, up: Vec3) -> Mat3 {
    let x = across.normalize();
    let y = (up - x * up.dot(x)).normalize();
    Mat3::from_cols(x, y, x.cross(y))
}

/// Angle in degrees of the rotation between two frames.
fn frame_angle(a: Mat3, b: Mat3) -> f32 {
    Quat::from_mat3(&(a * b.transpose()))
        .normalize()
        .angle_between(Quat::IDENTITY)
        .to_degrees()
}

/// Rotation part of a (possibly scaled) world matrix.
fn rotation_of(m: Mat4) -> Quat {
    let (_, r, _) = m.to_scale_rotation_translation();
    r.normalize()
}

/// The joint whose direction from the hips is "up": the neck, else the head.
fn up_bone(b: &RigBinding) -> HumanBone {
    if b.humanoid_map().get(HumanBone::Neck).is_some() {
        HumanBone::Neck
    } else {
        HumanBone::Head
    }
}

/// The end of the bone of rig joint `j`: the nearest mapped joint below it (fewest joints in
/// between, no mapped joint on the way), a centre-line bone before a left or right one (the
/// chest's bone runs to the neck, not to a shoulder).
fn bone_end(b: &RigBinding, j: usize) -> Option<(usize, HumanBone)> {
    let joints = b.rig().joints();
    let map = b.humanoid_map();
    let sided = |bone: HumanBone| {
        let n = bone.vrm_name();
        n.starts_with("left") || n.starts_with("right")
    };
    let mut best: Option<((usize, bool), usize, HumanBone)> = None;
    for k in 0..joints.len() {
        let Some(bk) = map.bone_of(k) else { continue };
        let (mut d, mut p, mut ok) = (0, joints[k].parent, false);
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
        let key = (d, sided(bk));
        if ok && best.is_none_or(|(bkey, _, _)| key < bkey) {
            best = Some((key, k, bk));
        }
    }
    best.map(|(_, k, bk)| (k, bk))
}

#[derive(Debug, Default)]
struct Figures {
    pelvis_max: f32,
    pelvis_p95: f32,
    torso_p95: f32,
    torso_max: f32,
    bone_median: f32,
    bone_p95: f32,
    bone_max: f32,
    worst: String,
    root_scale: f32,
}

fn percentile(sorted: &[f32], q: f32) -> f32 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f32 * q).round() as usize]
}

/// Drive `b` with every clip and measure the pelvis and bone figures.
fn measure(model: &Model, b: &RigBinding, clips: &[Vec<SourceTick>]) -> Figures {
    let src = model.skeleton();
    let sidx = |bone: HumanBone| src.joint_index(bone.canonical_joint()).unwrap();
    let map = b.humanoid_map();
    let rig = b.rig();
    let tj = |bone: HumanBone| map.get(bone).unwrap();
    let (hips, up, lu, ru) = (
        tj(HumanBone::Hips),
        tj(up_bone(b)),
        tj(HumanBone::LeftUpperLeg),
        tj(HumanBone::RightUpperLeg),
    );
    let (s_hips, s_up, s_lu, s_ru) = (
        sidx(HumanBone::Hips),
        sidx(up_bone(b)),
        sidx(HumanBone::LeftUpperLeg),
        sidx(HumanBone::RightUpperLeg),
    );
    // Rest frames, in each hips' rest frame.
    let rest_pos = |j: usize| Vec3::from_array(rig.rest_position(j).unwrap());
    let t_rest_rot = rotation_of(Mat4::from_cols_array(&rig.joints()[hips].rest_world));
    let t_frame = Mat3::from_quat(t_rest_rot.inverse())
        * frame(rest_pos(lu) - rest_pos(ru), rest_pos(up) - rest_pos(hips));
    let (sp, sr) = {
        let id = Transform::IDENTITY;
        let rest: Vec<Transform> = src
            .rest_rotations
            .iter()
            .map(|q| Transform { rotation: *q, ..id })
            .collect();
        source_world(src, &id, &rest)
    };
    let s_frame =
        Mat3::from_quat(sr[s_hips].inverse()) * frame(sp[s_lu] - sp[s_ru], sp[s_up] - sp[s_hips]);
    // Checked bones: every mapped bone with a mapped joint below it and a non-zero length in
    // both rest poses.
    let bones: Vec<(HumanBone, usize, usize, usize, usize)> = HumanBone::ALL
        .iter()
        .filter(|&&bone| bone != HumanBone::Hips)
        .filter_map(|&bone| {
            let j = map.get(bone)?;
            let (k, bk) = bone_end(b, j)?;
            let s = sidx(bone);
            let c = source_child_towards(src, s, sidx(bk));
            let ok = (rest_pos(k) - rest_pos(j)).length() > 1e-4 && (sp[c] - sp[s]).length() > 1e-4;
            ok.then_some((bone, j, k, s, c))
        })
        .collect();
    let mut sc = b.scratch();
    let mut out = vec![Trs::IDENTITY; b.joint_count()];
    let (mut pelvis, mut torso, mut angles) = (Vec::new(), Vec::new(), Vec::new());
    let mut worst = (0.0f32, String::new());
    for (ci, clip) in clips.iter().enumerate() {
        for (t, f) in clip.iter().enumerate() {
            let (p, r) = source_world(src, &f.root, &f.joints);
            b.apply(&f.root, &f.joints, &mut sc, &mut out, None)
                .unwrap();
            let pos = |j: usize| Vec3::from_array(sc.world_position(j).unwrap());
            let wrot = |j: usize| rotation_of(Mat4::from_cols_array(&sc.world_matrix(j).unwrap()));
            let ft = Mat3::from_quat(wrot(hips)) * t_frame;
            let fs = Mat3::from_quat(r[s_hips]) * s_frame;
            pelvis.push(frame_angle(ft, fs));
            let lt = frame(pos(lu) - pos(ru), pos(up) - pos(hips));
            let ls = frame(p[s_lu] - p[s_ru], p[s_up] - p[s_hips]);
            torso.push(frame_angle(lt, ls));
            for &(bone, j, k, s, c) in &bones {
                let a = (pos(k) - pos(j)).angle_between(p[c] - p[s]).to_degrees();
                angles.push(a);
                if a > worst.0 {
                    worst = (a, format!("{bone:?}, seed state {ci}, tick {t}"));
                }
            }
        }
    }
    for v in [&mut pelvis, &mut torso, &mut angles] {
        v.sort_by(f32::total_cmp);
    }
    Figures {
        pelvis_max: *pelvis.last().unwrap(),
        pelvis_p95: percentile(&pelvis, 0.95),
        torso_p95: percentile(&torso, 0.95),
        torso_max: *torso.last().unwrap(),
        bone_median: percentile(&angles, 0.5),
        bone_p95: percentile(&angles, 0.95),
        bone_max: worst.0,
        worst: worst.1,
        root_scale: b.root_scale(),
    }
}

/// The rigs: shared files (when present) and procedural conventions and failure modes.
fn rigs_under_test() -> Vec<RigUnderTest> {
    let mut v = shared_rigs();
    v.extend(convention_rigs());
    let s = RigSpec::default;
    v.push(procedural("mannequin", s()));
    for (label, names) in [
        ("Mixamo A-pose", NameStyle::Mixamo),
        ("Rigify A-pose", NameStyle::Rigify),
        ("Daz A-pose", NameStyle::Daz),
        ("VRM A-pose", NameStyle::Vrm),
    ] {
        v.push(procedural(
            label,
            RigSpec {
                names,
                arm_down_deg: 45.0,
                bone_frames: names != NameStyle::Vrm,
                ..s()
            },
        ));
    }
    v.push(procedural(
        "Unreal + extras, Z-up cm, root",
        unreal_extras_spec(),
    ));
    // Failure modes of a pelvis aligned from the thighs alone.
    v.push(procedural(
        "thighs level with the pelvis",
        RigSpec {
            names: NameStyle::Mixamo,
            hips_raise: -0.06,
            ..s()
        },
    ));
    v.push(procedural(
        "thighs above the pelvis (Unreal-like)",
        RigSpec {
            names: NameStyle::Unreal,
            hips_raise: -0.12,
            extra_spine: 2,
            z_up_armature: true,
            root_joint: true,
            ..s()
        },
    ));
    v.push(procedural(
        "pelvis above the spine (RPM-like)",
        RigSpec {
            names: NameStyle::Mixamo,
            arm_down_deg: 40.0,
            hips_raise: 0.16,
            ..s()
        },
    ));
    v.push(procedural(
        "zero-length spine, upper chest, clavicles",
        RigSpec {
            names: NameStyle::Vrm,
            coincident: ["LowerBack", "Spine1", "LeftShoulder", "RightShoulder"]
                .map(String::from)
                .to_vec(),
            ..s()
        },
    ));
    v.push(procedural(
        "zero-length spine, thighs above the pelvis, A-pose",
        RigSpec {
            names: NameStyle::Canonical,
            coincident: vec!["LowerBack".into()],
            hips_raise: -0.1,
            arm_down_deg: 45.0,
            ..s()
        },
    ));
    v
}

#[test]
fn pelvis_and_bones_follow_the_bundled_model_on_every_rig() {
    let model = bundled_model();
    let clips = source_clips(&model, TICKS);
    let mut failures = Vec::new();
    let mut table = vec![
        format!(
            "{} seed states x {TICKS} ticks of {}",
            clips.len(),
            "assets/models/dfn-control.dfn"
        ),
        "| rig | pelvis max (p95) | torso p95 (max) | bone median | bone p95 | bone max (where) | root scale |"
            .into(),
        "|---|---|---|---|---|---|---|".into(),
    ];
    for (label, asset) in rigs_under_test() {
        let bound = asset.and_then(|a| {
            a.rig(SkinSelect::Humanoid)
                .and_then(|r| r.bind(model.skeleton(), None))
                .map_err(|e| e.to_string())
        });
        let b = match bound {
            Ok(b) => b,
            Err(e) => {
                let short: String = e.chars().take(160).collect();
                table.push(format!("| {label} | refused: {short}... | | | | | |"));
                failures.push(format!("{label}: refused: {e}"));
                continue;
            }
        };
        let f = measure(&model, &b, &clips);
        table.push(format!(
            "| {label} | {:.2}° ({:.2}°) | {:.1}° ({:.1}°) | {:.2}° | {:.2}° | {:.1}° ({}) | {:.3} |",
            f.pelvis_max,
            f.pelvis_p95,
            f.torso_p95,
            f.torso_max,
            f.bone_median,
            f.bone_p95,
            f.bone_max,
            f.worst,
            f.root_scale
        ));
        if f.pelvis_max > PELVIS_MAX_DEG {
            failures.push(format!("{label}: pelvis {:.2}°", f.pelvis_max));
        }
        if f.bone_median > BONE_MEDIAN_DEG || f.bone_p95 > BONE_P95_DEG {
            failures.push(format!(
                "{label}: bone median {:.2}°, p95 {:.2}°",
                f.bone_median, f.bone_p95
            ));
        }
    }
    eprintln!("{}", table.join("\n"));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_fox_is_refused() {
    let Some(d) = assets_dir() else { return };
    let p = d.join("gltf/Fox/Fox.glb");
    let a = GltfAsset::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let model = bundled_model();
    let e = a
        .rig(SkinSelect::First)
        .unwrap()
        .bind(model.skeleton(), None)
        .unwrap_err();
    assert!(matches!(e, BindError::MissingBones { .. }), "{e}");
}
