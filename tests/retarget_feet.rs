//! Feet on the ground: the bundled trained model (`assets/models/dfn-control.dfn`, foot lock
//! on, 10 s = 300 ticks from every seed state) retargeted with its foot contacts
//! (`RigBinding::with_contacts`, `apply_planted` with `Character::is_foot_pinned`) onto shared
//! and procedural rigs, including different leg proportions and sizes
//! (docs/retarget.md, "Feet" and "Checks and measured results").
//!
//! Per rig, with the rig's ground found from its rest pose (the scene's y = 0 when the rest
//! pose stands on it, else its lowest joint) and a foot's *sole height* the lower of its ankle
//! and toe heights above their rest heights over that ground (the source's: above the model's
//! contact ground heights):
//!
//! * **planted**: max |sole height| of a target foot while the source foot is pinned, <= 1 cm;
//! * **floating**: the median over ticks of the lower foot's sole height, <= 1 cm above the
//!   source's (scaled);
//! * **sinking**: the lowest sole height over all ticks, >= -1 cm;
//! * **skating**: mean horizontal ankle speed of a target foot while the source foot stays
//!   pinned, no worse than the source's times the root scale (+ 5 %, + 2 mm/s).
//!
//! Lengths are at human size: a rig drawn 100 times larger (a centimetre armature read as
//! metres) gets 100 times the tolerances, i.e. every tolerance is multiplied by the root scale
//! (the leg-length ratio). The table prints the rig's own units as centimetres.
//!
//! `DFN_FEET_BASELINE=1` measures the binding without foot contacts (the previous behaviour)
//! and reports without failing. Shared rigs come from `$DFN_ASSETS_DIR` (default
//! `../shared/assets`), skipped with a `SKIPPED:` line when absent.

use dfn::Model;
use dfn::model::FootContacts;
use dfn::retarget::{GltfAsset, HumanBone, RigBinding, SkinSelect, Trs};
use dfn_io::rigs::{self, NameStyle, RigSpec};
use glam::Vec3;

mod shared_assets;
use shared_assets::{
    RigUnderTest, SourceTick, bundled_model, convention_rigs, procedural, shared_rigs,
    source_clips, source_world, unreal_extras_spec,
};

/// Ticks per seed state (10 s at 30 Hz).
const TICKS: usize = 300;
/// Planted-foot height target (m).
const PLANTED_MAX: f32 = 0.01;
/// Floating (median lower-foot height above the source's) and sinking targets (m).
const FLOAT_MAX: f32 = 0.01;
const SINK_MAX: f32 = 0.01;

#[derive(Debug, Default)]
struct Figures {
    planted_max: f32,
    planted_src_max: f32,
    float_median: f32,
    float_src_median: f32,
    lowest: f32,
    skate: f32,
    skate_src: f32,
    scale: f32,
}

fn median(v: &mut [f32]) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

fn measure(
    model: &Model,
    contacts: &FootContacts,
    b: &RigBinding,
    clips: &[Vec<SourceTick>],
    with_feet: bool,
) -> Figures {
    let src = model.skeleton();
    let map = b.humanoid_map();
    let rig = b.rig();
    let foot_joints = [
        (HumanBone::LeftFoot, HumanBone::LeftToes),
        (HumanBone::RightFoot, HumanBone::RightToes),
    ]
    .map(|(f, t)| {
        let f = map.get(f).unwrap();
        (f, map.get(t).unwrap_or(f))
    });
    // The rig's ground, from its rest pose (independently of the binding's code).
    let rest_y = |j: usize| rig.rest_position(j).unwrap()[1];
    let driven = b.driven_joints();
    let lowest = driven
        .iter()
        .map(|&j| rest_y(j))
        .fold(f32::INFINITY, f32::min);
    let ankle_above = foot_joints
        .iter()
        .map(|&(a, _)| rest_y(a) - lowest)
        .fold(f32::INFINITY, f32::min);
    let ground = if (0.0..=ankle_above).contains(&lowest) {
        0.0
    } else {
        lowest
    };
    let scale = b.root_scale();
    let mut sc = b.scratch();
    let mut out = vec![Trs::IDENTITY; b.joint_count()];
    let mut f = Figures {
        scale,
        lowest: f32::INFINITY,
        ..Default::default()
    };
    let (mut lows, mut src_lows) = (Vec::new(), Vec::new());
    let (mut skate, mut skate_src, mut skate_n) = (0.0f32, 0.0f32, 0usize);
    for clip in clips {
        sc.reset_feet();
        let mut prev: Option<([Vec3; 2], [Vec3; 2], [bool; 2])> = None;
        for t in clip {
            if with_feet {
                b.apply_planted(&t.root, &t.joints, &t.pinned, &mut sc, &mut out, None)
                    .unwrap();
            } else {
                b.apply(&t.root, &t.joints, &mut sc, &mut out, None)
                    .unwrap();
            }
            let sp = source_world(src, &t.root, &t.joints).0;
            let pos = |j: usize| Vec3::from_array(sc.world_position(j).unwrap());
            let (mut low, mut src_low) = (f32::INFINITY, f32::INFINITY);
            let mut ankles = [Vec3::ZERO; 2];
            let mut src_ankles = [Vec3::ZERO; 2];
            for (i, &(a, toe)) in foot_joints.iter().enumerate() {
                // Over the rig's ground: (y - ground) - (rest y - ground).
                let sole = (pos(a).y - ground - (rest_y(a) - ground))
                    .min(pos(toe).y - ground - (rest_y(toe) - ground));
                let c = &contacts.feet[i];
                let src_sole = (sp[c.ankle].y - c.ankle_ground).min(sp[c.toe].y - c.toe_ground);
                if t.pinned[i] {
                    f.planted_max = f.planted_max.max(sole.abs());
                    f.planted_src_max = f.planted_src_max.max(src_sole.abs());
                }
                low = low.min(sole);
                src_low = src_low.min(src_sole);
                ankles[i] = pos(a);
                src_ankles[i] = sp[c.ankle];
            }
            lows.push(low);
            src_lows.push(src_low);
            f.lowest = f.lowest.min(low);
            if let Some((pa, ps, pp)) = prev {
                for i in 0..2 {
                    if t.pinned[i] && pp[i] {
                        let h = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
                        skate += (h(ankles[i]) - h(pa[i])).length();
                        skate_src += (h(src_ankles[i]) - h(ps[i])).length();
                        skate_n += 1;
                    }
                }
            }
            prev = Some((ankles, src_ankles, t.pinned));
        }
    }
    let hz = model.manifest().rate_hz;
    f.skate = skate / skate_n.max(1) as f32 * hz;
    f.skate_src = skate_src / skate_n.max(1) as f32 * hz;
    f.float_median = median(&mut lows);
    f.float_src_median = median(&mut src_lows);
    f
}

fn rigs_under_test() -> Vec<RigUnderTest> {
    let mut v = shared_rigs();
    v.extend(convention_rigs());
    let s = RigSpec::default;
    v.push(procedural("mannequin", s()));
    v.push(procedural(
        "Mixamo A-pose",
        RigSpec {
            names: NameStyle::Mixamo,
            arm_down_deg: 45.0,
            ..s()
        },
    ));
    v.push(procedural(
        "Unreal + extras, Z-up cm, root, 1.15x",
        unreal_extras_spec(),
    ));
    v.push(procedural(
        "long legs (1.25x)",
        RigSpec {
            names: NameStyle::Mixamo,
            leg_scale: 1.25,
            ..s()
        },
    ));
    v.push(procedural(
        "short legs (0.75x)",
        RigSpec {
            names: NameStyle::Vrm,
            leg_scale: 0.75,
            ..s()
        },
    ));
    v.push(procedural(
        "long legs, small (0.6x), Z-up cm",
        RigSpec {
            names: NameStyle::Unreal,
            leg_scale: 1.15,
            height_scale: 0.6,
            z_up_armature: true,
            ..s()
        },
    ));
    v.push(procedural(
        "short legs, big (1.3x), thighs above the pelvis",
        RigSpec {
            names: NameStyle::Unreal,
            leg_scale: 0.85,
            height_scale: 1.3,
            hips_raise: -0.12,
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
    v
}

#[test]
fn planted_feet_stand_on_the_ground_of_every_rig() {
    let baseline = std::env::var_os("DFN_FEET_BASELINE").is_some();
    let model = bundled_model();
    let contacts = model.manifest().contacts.clone().expect("foot contacts");
    let clips = source_clips(&model, TICKS);
    let mut failures = Vec::new();
    let mut table = vec![
        format!(
            "{} seed states x {TICKS} ticks of assets/models/dfn-control.dfn{}",
            clips.len(),
            if baseline {
                " (baseline: no foot contacts)"
            } else {
                ""
            }
        ),
        "| rig | planted max (source) | floating median (source x scale) | lowest | skating m/s (source x scale) | root scale |".into(),
        "|---|---|---|---|---|---|".into(),
    ];
    for (label, asset) in rigs_under_test() {
        let bound = asset.and_then(|a| {
            a.rig(SkinSelect::Humanoid)
                .and_then(|r| r.bind(model.skeleton(), None))
                .map_err(|e| e.to_string())
        });
        let b = match bound {
            Ok(b) if baseline => b,
            Ok(b) => b.with_contacts(&contacts).unwrap(),
            Err(e) => {
                failures.push(format!("{label}: refused: {e}"));
                continue;
            }
        };
        let f = measure(&model, &contacts, &b, &clips, !baseline);
        let src_float = f.float_src_median * f.scale;
        let src_skate = f.skate_src * f.scale;
        table.push(format!(
            "| {label} | {:.2} cm ({:.2} cm) | {:.2} cm ({:.2} cm) | {:.2} cm | {:.3} ({:.3}) | {:.3} |",
            f.planted_max * 100.0,
            f.planted_src_max * 100.0,
            f.float_median * 100.0,
            src_float * 100.0,
            f.lowest * 100.0,
            f.skate,
            src_skate,
            f.scale
        ));
        // The targets hold at human size: in the rig's units, times the root scale.
        let tol = f.scale;
        if f.planted_max > PLANTED_MAX * tol {
            failures.push(format!(
                "{label}: planted foot {:.2} cm",
                f.planted_max * 100.0
            ));
        }
        if f.float_median > src_float.max(0.0) + FLOAT_MAX * tol {
            failures.push(format!(
                "{label}: floating {:.2} cm",
                f.float_median * 100.0
            ));
        }
        if f.lowest < -SINK_MAX * tol {
            failures.push(format!("{label}: sinking {:.2} cm", f.lowest * 100.0));
        }
        if f.skate > src_skate * 1.05 + 0.002 * tol {
            failures.push(format!(
                "{label}: skating {:.3} m/s (source x scale {:.3})",
                f.skate, src_skate
            ));
        }
    }
    eprintln!("{}", table.join("\n"));
    if !baseline {
        assert!(failures.is_empty(), "{}", failures.join("\n"));
    }
}

#[test]
fn contacts_are_checked() {
    let model = bundled_model();
    let mut c = model.manifest().contacts.clone().unwrap();
    let bytes = rigs::humanoid_rig_glb(&RigSpec::default()).unwrap();
    let a = GltfAsset::from_slice(&bytes, None).unwrap();
    let bind = || {
        a.rig(SkinSelect::First)
            .unwrap()
            .bind(model.skeleton(), None)
            .unwrap()
    };
    assert!(bind().with_contacts(&c).unwrap().has_contacts());
    c.feet[0].ankle = 999;
    assert!(bind().with_contacts(&c).is_err());
    c.feet.clear();
    assert!(bind().with_contacts(&c).is_err());
}

/// The local TRS `apply_planted` writes (what the exported animation and an engine use)
/// compose, through the rig's own hierarchy, to the world transforms it reports: also for
/// the IK-target feet it solves against their real parent, on every rig under test.
#[test]
fn written_locals_compose_to_the_reported_world() {
    use glam::{Mat4, Quat};
    let model = bundled_model();
    let clips = source_clips(&model, 120);
    for (label, asset) in rigs_under_test() {
        let Ok(a) = asset else { continue };
        let b = a
            .rig(SkinSelect::Humanoid)
            .and_then(|r| r.bind(model.skeleton(), None))
            .and_then(|b| b.with_model_contacts(&model))
            .unwrap_or_else(|e| panic!("{label}: {e}"));
        let joints = b.rig().joints();
        let mut sc = b.scratch();
        let mut out = vec![Trs::IDENTITY; b.joint_count()];
        let mut world = vec![Mat4::IDENTITY; b.joint_count()];
        let mut worst = 0.0f32;
        for t in clips.iter().flatten() {
            b.apply_planted(&t.root, &t.joints, &t.pinned, &mut sc, &mut out, None)
                .unwrap();
            for &j in b.rig().order() {
                let o = &out[j];
                let local = Mat4::from_scale_rotation_translation(
                    Vec3::from_array(o.scale),
                    Quat::from_array(o.rotation),
                    Vec3::from_array(o.translation),
                );
                let pre = Mat4::from_cols_array(&joints[j].parent_offset);
                world[j] = joints[j].parent.map_or(pre, |p| world[p] * pre) * local;
                let got = Vec3::from_array(sc.world_position(j).unwrap());
                worst = worst.max((world[j].w_axis.truncate() - got).length() / b.root_scale());
            }
        }
        assert!(
            worst < 1e-4,
            "{label}: locals and world differ by {worst} m (human size)"
        );
    }
}
