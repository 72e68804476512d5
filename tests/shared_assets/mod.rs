//! Shared support of the retarget tests: where the third-party glTF test rigs are, the
//! bundled model, its streams recorded per seed state, and their world pose.
#![allow(dead_code)]

use dfn::skeleton::Skeleton;
use dfn::{Character, CharacterOptions, Model, Start, Transform};
use glam::{Quat, Vec3};
use std::path::PathBuf;
use std::sync::Arc;

/// The shared assets directory (`$DFN_ASSETS_DIR`, default `../shared/assets` beside the
/// repository), or `None` with a SKIPPED message when its `gltf/` folder is absent.
pub fn assets_dir() -> Option<PathBuf> {
    let d = std::env::var_os("DFN_ASSETS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared/assets"));
    if d.join("gltf").is_dir() {
        Some(d)
    } else {
        eprintln!(
            "SKIPPED: shared test rigs not found at {} (set DFN_ASSETS_DIR)",
            d.display()
        );
        None
    }
}

/// The workspace root (the directory holding `Cargo.lock`), whichever crate's test this is.
pub fn repo_root() -> PathBuf {
    let mut d = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    while !d.join("Cargo.lock").is_file() && d.pop() {}
    d
}

/// The bundled controllable model (`assets/models/dfn-control.dfn`).
pub fn bundled_model() -> Arc<Model> {
    let p = repo_root().join("assets/models/dfn-control.dfn");
    Arc::new(Model::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
}

/// One tick of a source stream: the root transform, the local joint transforms and which
/// feet the foot lock pins.
pub struct SourceTick {
    pub root: Transform,
    pub joints: Vec<Transform>,
    pub pinned: [bool; 2],
}

/// `ticks` ticks from every seed state of `model` (RNG seed 7, the default options: foot lock
/// on).
pub fn source_clips(model: &Arc<Model>, ticks: usize) -> Vec<Vec<SourceTick>> {
    (0..model.seed_state_count())
        .map(|i| {
            let mut c = Character::new(
                model.clone(),
                &CharacterOptions {
                    start: Start::SeedState(i),
                    rng_seed: 7,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(c.is_foot_lock_on());
            (0..ticks)
                .map(|_| {
                    c.tick();
                    SourceTick {
                        root: c.root_transform(),
                        joints: c.pose().to_vec(),
                        pinned: [c.is_foot_pinned(0), c.is_foot_pinned(1)],
                    }
                })
                .collect()
        })
        .collect()
}

/// World positions and rotations of skeleton `s` in a pose (root transform and local joint
/// transforms, as `Character::root_transform` and `pose` give them).
pub fn source_world(
    s: &Skeleton,
    root: &Transform,
    joints: &[Transform],
) -> (Vec<Vec3>, Vec<Quat>) {
    let rr = Quat::from_array(root.rotation);
    let mut local: Vec<Quat> = joints
        .iter()
        .map(|t| Quat::from_array(t.rotation))
        .collect();
    local[0] = rr * local[0];
    let hips = Vec3::from_array(root.translation) + rr * Vec3::from_array(joints[0].translation);
    let mut p = vec![Vec3::ZERO; s.len()];
    let mut r = vec![Quat::IDENTITY; s.len()];
    dfn::skeleton::forward_kinematics(s, &local, hips, &mut p, &mut r);
    (p, r)
}

/// The child of joint `from` of `s` on the way down to `d` (`d` itself when it is not below):
/// the end of `from`'s bone towards `d`.
pub fn source_child_towards(s: &Skeleton, from: usize, d: usize) -> usize {
    let mut k = d;
    while let Some(p) = s.parent(k) {
        if p == from {
            return k;
        }
        k = p;
    }
    d
}

/// A labelled rig under test: the file, or why it could not be read.
pub type RigUnderTest = (String, Result<dfn::retarget::GltfAsset, String>);

/// A procedural rig ([`dfn_io::rigs::humanoid_rig_glb`]).
pub fn procedural(label: &str, spec: dfn_io::rigs::RigSpec) -> RigUnderTest {
    let bytes = dfn_io::rigs::humanoid_rig_glb(&spec).unwrap();
    (
        label.to_string(),
        dfn::retarget::GltfAsset::from_slice(&bytes, None).map_err(|e| e.to_string()),
    )
}

/// Every humanoid rig among the shared assets (none when they are absent).
pub fn shared_rigs() -> Vec<RigUnderTest> {
    let Some(d) = assets_dir() else {
        return Vec::new();
    };
    [
        ("CesiumMan", "gltf/CesiumMan/CesiumMan.glb"),
        (
            "Mesh2Motion human-male",
            "gltf/Mesh2MotionHumanMale/human-male.glb",
        ),
        ("KayKit Knight", "gltf/KayKitKnight/Knight.glb"),
    ]
    .into_iter()
    .map(|(label, file)| {
        let p = d.join(file);
        (
            label.to_string(),
            dfn::retarget::GltfAsset::load(&p).map_err(|e| format!("{}: {e}", p.display())),
        )
    })
    .collect()
}

/// The procedural conventions beyond naming (docs/retarget.md, "Conventions"): a VRM 0.x
/// figure facing -Z, IK-control feet under a root, a prop skin before the humanoid one.
pub fn convention_rigs() -> Vec<RigUnderTest> {
    use dfn_io::rigs::{NameStyle, RigSpec};
    let s = RigSpec::default;
    vec![
        procedural(
            "VRM 0.x: faces -Z",
            RigSpec {
                names: NameStyle::Vrm,
                facing_back: true,
                bone_frames: false,
                ..s()
            },
        ),
        procedural(
            "VRM 0.x faces -Z, Z-up cm, A-pose",
            RigSpec {
                names: NameStyle::Vrm,
                facing_back: true,
                z_up_armature: true,
                arm_down_deg: 40.0,
                ..s()
            },
        ),
        procedural(
            "IK-control feet (Rigify names)",
            RigSpec {
                names: NameStyle::Rigify,
                ik_feet: true,
                ..s()
            },
        ),
        procedural(
            "IK feet, Z-up cm, facing -Z, Unreal names",
            RigSpec {
                names: NameStyle::Unreal,
                ik_feet: true,
                z_up_armature: true,
                facing_back: true,
                hips_raise: -0.12,
                ..s()
            },
        ),
        procedural(
            "prop skin first (Mixamo)",
            RigSpec {
                names: NameStyle::Mixamo,
                prop_skin: true,
                ..s()
            },
        ),
    ]
}

/// The Unreal-named test rig with every extra: A-pose, two extra spine joints, forearm twist
/// joints, a Z-up centimetre armature, a ground root joint, 1.15x size.
pub fn unreal_extras_spec() -> dfn_io::rigs::RigSpec {
    dfn_io::rigs::RigSpec {
        names: dfn_io::rigs::NameStyle::Unreal,
        arm_down_deg: 45.0,
        extra_spine: 2,
        forearm_twist: true,
        z_up_armature: true,
        root_joint: true,
        height_scale: 1.15,
        ..Default::default()
    }
}
