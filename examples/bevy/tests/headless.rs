//! The plugin without a window or GPU: a character on the mannequin for 300 frames.

use bevy::gltf::GltfAssetLabel;
use bevy::prelude::*;
use bevy::world_serialization::WorldAssetRoot;
use dfn_bevy::dfn_plugin::{DfnCharacter, DfnError, DfnState, DfnSteering};
use dfn_bevy::headless::repo;
use std::sync::Arc;

const FRAME: f64 = 1.0 / 60.0;

fn app() -> App {
    app_at(&repo().display().to_string())
}

fn app_at(assets: &str) -> App {
    dfn_bevy::headless::app(assets, FRAME)
}

fn model() -> Arc<dfn::Model> {
    Arc::new(dfn::Model::load(repo().join("assets/models/dfn-control.dfn")).unwrap())
}

fn spawn(app: &mut App, rig: &str, seed: u64) -> Entity {
    let scene = app
        .world()
        .resource::<AssetServer>()
        .load(GltfAssetLabel::Scene(0).from_asset(rig.to_string()));
    let m = model();
    let control = walk(&m);
    app.world_mut()
        .spawn((
            DfnCharacter {
                model: m,
                seed_state: None,
                rng_seed: seed,
                control,
            },
            WorldAssetRoot(scene),
            Transform::default(),
        ))
        .id()
}

/// The control every test character gets: walk at 1.2 m/s.
fn walk(m: &dfn::Model) -> dfn::Control {
    dfn::Control {
        style: m.style_index("walk"),
        velocity: Some([0.0, 1.2]),
        turn: None,
    }
}

#[test]
fn mannequin_walks_with_the_runtime_pose() {
    let mut app = app();
    let e = spawn(&mut app, "assets/mannequin.glb", 7);
    // The same character and rig through the runtime alone: its own glTF loader, the same
    // start, seed, control and frame times.
    let m = model();
    let options = dfn::CharacterOptions {
        start: dfn::Start::SeedStateName("walk"),
        rng_seed: 7,
        control: walk(&m),
        ..Default::default()
    };
    let mut reference = dfn::Character::new(m.clone(), &options).unwrap();
    let glb = dfn::retarget::GltfAsset::load(&repo().join("assets/mannequin.glb")).unwrap();
    let binding = glb
        .humanoid_rig(None)
        .unwrap()
        .bind(m.skeleton(), None)
        .unwrap()
        .with_model_contacts(&m)
        .unwrap();
    let mut scratch = binding.scratch();
    // The same again about the character's own root: the world pose that the entity's root
    // motion and Bevy's transform propagation must reproduce.
    let mut world_scratch = binding.scratch();
    let mut world_out = vec![dfn::retarget::Trs::IDENTITY; binding.joint_count()];
    let mut pose = vec![dfn::Transform::IDENTITY; m.skeleton().len()];
    let mut want = vec![dfn::retarget::Trs::IDENTITY; binding.joint_count()];
    let feet = m.manifest().contacts.as_ref().map_or(0, |k| k.feet.len());
    let mut first: Option<Vec<Transform>> = None;
    let (mut changed, mut compared) = (false, 0);
    for frame in 0..300 {
        app.update();
        let w = app.world();
        let Some(st) = w.get::<DfnState>(e) else {
            continue;
        };
        reference
            .advance(w.resource::<Time>().delta_secs_f64())
            .unwrap();
        assert_eq!(reference.ticks(), st.character.ticks(), "frame {frame}");
        let Some((joints, _)) = st.rig_pose() else {
            continue;
        };
        let root = reference
            .interpolated_pose(reference.alpha(), &mut pose)
            .unwrap();
        let planted: Vec<bool> = (0..feet).map(|f| reference.is_foot_pinned(f)).collect();
        binding
            .apply_planted(
                &dfn::Transform::IDENTITY,
                &pose,
                &planted,
                &mut scratch,
                &mut want,
                None,
            )
            .unwrap();
        let now: Vec<Transform> = joints
            .iter()
            .map(|&j| *w.get::<Transform>(j).unwrap())
            .collect();
        for (k, (t, trs)) in now.iter().zip(&want).enumerate() {
            let d = (t.translation - Vec3::from_array(trs.translation))
                .abs()
                .max_element()
                .max(
                    (Vec4::from(t.rotation) - Vec4::from_array(trs.rotation))
                        .abs()
                        .max_element(),
                );
            assert!(
                d < 1e-5,
                "frame {frame}, joint {k}: {d} from the runtime's retargeted pose"
            );
        }
        binding
            .apply_planted(
                &root,
                &pose,
                &planted,
                &mut world_scratch,
                &mut world_out,
                None,
            )
            .unwrap();
        for &k in binding.driven_joints() {
            let got = w.get::<GlobalTransform>(joints[k]).unwrap().translation();
            let want = Vec3::from_array(world_scratch.world_position(k).unwrap());
            // Within 1 mm: the two-bone leg IK of the foot planting is solved in the world
            // frame, and near full extension its angles amplify f32 rounding (the largest gap
            // measured is 0.7 mm, in 15 of ~17,000 joint-frames above 0.02 mm).
            assert!(
                (got - want).length() < 1e-3,
                "frame {frame}, joint {k}: at {got}, the runtime's world pose has {want}"
            );
        }
        compared += 1;
        match &first {
            None => first = Some(now),
            Some(f) => {
                changed |= f
                    .iter()
                    .zip(&now)
                    .any(|(a, b)| a.rotation.dot(b.rotation).abs() < 0.9999)
            }
        }
    }
    assert!(
        compared > 250,
        "the rig was bound for {compared} of 300 frames"
    );
    assert!(changed, "the joints did not move");
    let w = app.world();
    let st = w.get::<DfnState>(e).expect("the character started");
    assert!(
        st.character.ticks() >= 140,
        "ticks {}",
        st.character.ticks()
    );
    let root = w.get::<Transform>(e).unwrap().translation;
    assert!(root.length() > 2.0, "the root moved only to {root}");
    let joints: Vec<Entity> = st.rig_pose().unwrap().0.to_vec();
    app.world_mut().entity_mut(e).despawn();
    app.update();
    assert!(app.world().get_entity(e).is_err());
    assert!(
        joints.iter().all(|&j| app.world().get_entity(j).is_err()),
        "the rig's joints outlived the character"
    );
}

#[test]
fn a_rig_that_is_not_humanoid_reports_an_error() {
    let assets = std::env::var_os("DFN_ASSETS_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared/assets"));
    if !assets.join("gltf/Fox/Fox.glb").is_file() {
        eprintln!(
            "SKIPPED: the Fox rig not found under {} (set DFN_ASSETS_DIR)",
            assets.display()
        );
        return;
    }
    let mut app = app_at(&assets.display().to_string());
    let e = spawn(&mut app, "gltf/Fox/Fox.glb", 1);
    one_error(&mut app, e, 300, "cannot be driven");
    let st = app
        .world()
        .get::<DfnState>(e)
        .expect("the character still exists");
    assert!(st.rig_pose().is_none());
}

#[test]
fn a_scene_that_fails_to_load_reports_an_error() {
    let mut app = app();
    let e = spawn(&mut app, "assets/no-such-rig.glb", 1);
    one_error(&mut app, e, 120, "failed to load");
}

/// Run `frames` updates and check that exactly one `DfnError` came, for `e`, saying `what`.
fn one_error(app: &mut App, e: Entity, frames: usize, what: &str) {
    let mut cursor = app.world().resource::<Messages<DfnError>>().get_cursor();
    let mut got = Vec::new();
    for _ in 0..frames {
        app.update();
        let msgs = app.world().resource::<Messages<DfnError>>();
        got.extend(cursor.read(msgs).cloned());
    }
    assert_eq!(got.len(), 1, "one error, once: {got:?}");
    assert_eq!(got[0].entity, e);
    assert!(got[0].message.contains(what), "{}", got[0].message);
}

#[test]
fn steering_takes_a_character_to_a_world_point() {
    let mut app = app();
    let e = spawn(&mut app, "assets/mannequin.glb", 3);
    // Spawned away from the origin and turned: the target is in Bevy's world space.
    let start = Transform::from_xyz(5.0, 0.0, -2.0).with_rotation(Quat::from_rotation_y(2.0));
    let target = Vec3::new(2.0, 0.0, 1.0);
    app.world_mut().entity_mut(e).insert((
        start,
        DfnSteering(dfn::Steering::Toward {
            target: [target.x, target.z],
            speed: 1.0,
        }),
    ));
    let mut closest = f32::INFINITY;
    for _ in 0..60 * 12 {
        app.update();
        let p = app.world().get::<Transform>(e).unwrap().translation;
        closest = closest.min((p - target).with_y(0.0).length());
    }
    let end = app.world().get::<Transform>(e).unwrap().translation;
    assert!(
        closest < 0.6,
        "from {} toward {target}: came within {closest} m (ended at {end})",
        start.translation
    );
}
