//! `DfnPlugin`: DFN characters on glTF rigs in a Bevy app (`docs/bevy.md`). One module, to copy
//! into a game.
//!
//! Give an entity a [`DfnCharacter`] and a glTF scene below it (`WorldAssetRoot` on the same
//! entity or a child). The plugin creates the runtime's `dfn::Character`, finds the rig of
//! the first `SkinnedMesh` below the entity, binds it with the runtime's retargeting, and every
//! frame (in `PostUpdate`, after Bevy's animation systems and before transform propagation)
//! advances the character's own fixed-timestep clock by the frame's time, writes the
//! interpolated retargeted pose into the joints' `Transform`s and the root motion into the
//! entity's `Transform`. Bevy's `Time<Fixed>` is not touched. Problems (a rig that is not
//! humanoid, a scene that fails to load, a bad control value) are sent as [`DfnError`]
//! messages and logged; they never panic.

use bevy::app::AnimationSystems;
use bevy::asset::LoadState;
use bevy::ecs::message::{Message, MessageWriter};
use bevy::mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy::prelude::*;
use bevy::transform::TransformSystems;
use bevy::world_serialization::WorldAssetRoot;
use dfn::retarget::{BindingScratch, Rig, RigBinding, Trs};
use std::sync::Arc;
use std::time::Instant;

/// Adds the DFN systems and the [`DfnError`] message.
pub struct DfnPlugin;

impl Plugin for DfnPlugin {
    fn build(&self, app: &mut App) {
        app.add_message::<DfnError>()
            .init_resource::<DfnStats>()
            .add_systems(
                PostUpdate,
                (start_characters, bind_rigs, drive_characters)
                    .chain()
                    .after(AnimationSystems)
                    .before(TransformSystems::Propagate),
            );
    }
}

/// A DFN character: what the stream starts from and what it is asked to do. Changing
/// `control` takes effect from the character's next tick.
#[derive(Component, Clone)]
pub struct DfnCharacter {
    /// The model (shared by every character of it).
    pub model: Arc<dfn::Model>,
    /// The seed state to start from, by name (`None`: the style's own, else the first).
    pub seed_state: Option<String>,
    /// Seed of the character's random numbers: the same seed, start and controls give the
    /// same motion.
    pub rng_seed: u64,
    /// What the character is asked to do (style, velocity, turn; `Control::NONE` lets it
    /// move freely). A model without control takes only `Control::NONE`; anything else is
    /// reported as a [`DfnError`].
    pub control: dfn::Control,
}

/// Steer a [`DfnCharacter`] in Bevy's world space: toward a ground point or along a
/// direction (`dfn::Steering`, with `target` and `direction` as world `[x, z]` and `speed` in
/// the model's m/s, like `Control::velocity`). While it is on, its velocity and turn replace
/// the control's; the style stays the control's. Remove the component (or set
/// `dfn::Steering::Off`) to steer with the control again.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct DfnSteering(pub dfn::Steering);

/// What went wrong with an entity's character (also logged as a warning).
#[derive(Message, Clone, Debug)]
pub struct DfnError {
    /// The entity with the [`DfnCharacter`].
    pub entity: Entity,
    /// What happened.
    pub message: String,
}

/// The runtime's side of a character, added by the plugin.
#[derive(Component)]
pub struct DfnState {
    /// The runtime character.
    pub character: dfn::Character,
    control: dfn::Control,
    /// The steering last given to the character, in its own frame.
    steering: dfn::Steering,
    /// The entity's `Transform` when the character started: the root motion is applied on it.
    origin: Transform,
    rig: RigState,
    pose: Vec<dfn::Transform>,
}

enum RigState {
    /// No skinned mesh below the entity yet (the scene is still loading).
    Waiting,
    /// Bound: the joints' entities in the rig's order and the buffers of `apply`.
    Bound(Box<Bound>),
    /// The rig cannot be driven (reported once).
    Failed,
}

struct Bound {
    binding: RigBinding,
    scratch: BindingScratch,
    joints: Vec<Entity>,
    out: Vec<Trs>,
    planted: Vec<bool>,
}

impl DfnState {
    /// The rig's joint entities and their latest local transforms, once bound.
    pub fn rig_pose(&self) -> Option<(&[Entity], &[Trs])> {
        match &self.rig {
            RigState::Bound(b) => Some((&b.joints, &b.out)),
            _ => None,
        }
    }
}

/// Per-frame figures: the DFN time of the last frame and the ticks run in it.
#[derive(Resource, Default, Debug, Clone, Copy)]
pub struct DfnStats {
    /// Seconds spent in the runtime (ticks and retargeting) in the last frame.
    pub frame_seconds: f64,
    /// Character ticks run in the last frame.
    pub ticks: u32,
    /// Character ticks since the start.
    pub total_ticks: u64,
}

fn report(errors: &mut MessageWriter<DfnError>, entity: Entity, message: String) {
    warn!("dfn: {entity}: {message}");
    errors.write(DfnError { entity, message });
}

/// Make the runtime character of every new [`DfnCharacter`].
fn start_characters(
    mut commands: Commands,
    new: Query<(Entity, &DfnCharacter, Option<&Transform>), Without<DfnState>>,
    mut errors: MessageWriter<DfnError>,
) {
    for (e, spec, placed) in &new {
        let model = &spec.model;
        let style_state = spec
            .control
            .style
            .and_then(|s| model.control().and_then(|c| c.styles.get(s)))
            .and_then(|s| model.seed_state_index(&s.name));
        let start = match &spec.seed_state {
            Some(name) => match model.seed_state_index(name) {
                Some(i) => i,
                None => {
                    report(&mut errors, e, format!("unknown seed state {name:?}"));
                    commands.entity(e).remove::<DfnCharacter>();
                    continue;
                }
            },
            None => style_state.unwrap_or(0),
        };
        let options = dfn::CharacterOptions {
            start: dfn::Start::SeedState(start),
            rng_seed: spec.rng_seed,
            control: spec.control,
            ..Default::default()
        };
        match dfn::Character::new(model.clone(), &options) {
            Ok(character) => {
                let n = model.skeleton().len();
                commands.entity(e).insert(DfnState {
                    character,
                    control: spec.control,
                    steering: dfn::Steering::Off,
                    origin: placed.copied().unwrap_or_default(),
                    rig: RigState::Waiting,
                    pose: vec![dfn::Transform::IDENTITY; n],
                });
            }
            Err(err) => {
                report(&mut errors, e, format!("cannot start the character: {err}"));
                commands.entity(e).remove::<DfnCharacter>();
            }
        }
    }
}

/// Bind the rig of the first skinned mesh below each waiting character (or report the
/// character's scene that failed to load).
#[allow(clippy::too_many_arguments)]
fn bind_rigs(
    mut states: Query<(Entity, &mut DfnState, Option<&WorldAssetRoot>)>,
    server: Res<AssetServer>,
    children: Query<&Children>,
    skinned: Query<&SkinnedMesh>,
    nodes: Query<(&Transform, Option<&Name>, Option<&ChildOf>)>,
    bindposes: Res<Assets<SkinnedMeshInverseBindposes>>,
    mut errors: MessageWriter<DfnError>,
) {
    for (e, mut st, scene) in &mut states {
        if !matches!(st.rig, RigState::Waiting) {
            continue;
        }
        let Some(skin) = children
            .iter_descendants(e)
            .find_map(|d| skinned.get(d).ok())
        else {
            if let Some(scene) = scene
                && let LoadState::Failed(err) = server.load_state(&scene.0)
            {
                report(&mut errors, e, format!("the scene failed to load: {err}"));
                st.rig = RigState::Failed;
            }
            continue;
        };
        let Some(ibm) = bindposes.get(&skin.inverse_bindposes) else {
            continue;
        };
        match rig_of(e, skin, ibm, &nodes).and_then(|rig| {
            let model = st.character.model().clone();
            RigBinding::new(&rig, model.skeleton(), None)
                .and_then(|b| {
                    if model.manifest().contacts.is_some() {
                        b.with_model_contacts(&model)
                    } else {
                        Ok(b)
                    }
                })
                .map_err(|err| err.to_string())
        }) {
            Ok(binding) => {
                let n = binding.joint_count();
                let feet = model_feet(&st.character);
                st.rig = RigState::Bound(Box::new(Bound {
                    scratch: binding.scratch(),
                    binding,
                    joints: skin.joints.clone(),
                    out: vec![Trs::IDENTITY; n],
                    planted: vec![false; feet],
                }));
            }
            Err(message) => {
                report(
                    &mut errors,
                    e,
                    format!("the rig cannot be driven: {message}"),
                );
                st.rig = RigState::Failed;
            }
        }
    }
}

fn model_feet(c: &dfn::Character) -> usize {
    c.model()
        .manifest()
        .contacts
        .as_ref()
        .map_or(0, |k| k.feet.len())
}

/// The runtime's [`Rig`] of `skin`: its joints' names, parents (the nearest joint above each,
/// with the nodes in between as its parent offset) and rest transforms (their `Transform`s as
/// spawned), in the space of `root` (the character's entity).
fn rig_of(
    root: Entity,
    skin: &SkinnedMesh,
    ibm: &SkinnedMeshInverseBindposes,
    nodes: &Query<(&Transform, Option<&Name>, Option<&ChildOf>)>,
) -> Result<Rig, String> {
    let n = skin.joints.len();
    let mut names = Vec::with_capacity(n);
    let mut parents = Vec::with_capacity(n);
    let mut rest = Vec::with_capacity(n);
    let mut offsets = Vec::with_capacity(n);
    for (k, &j) in skin.joints.iter().enumerate() {
        let (t, name, parent) = nodes
            .get(j)
            .map_err(|_| format!("joint {k} is not a node"))?;
        names.push(name.map_or_else(|| format!("joint{k}"), |n| n.as_str().to_string()));
        rest.push(Trs {
            translation: t.translation.to_array(),
            rotation: t.rotation.to_array(),
            scale: t.scale.to_array(),
        });
        // Walk up to the nearest joint (or the character's entity), collecting the nodes
        // in between.
        let mut offset = Mat4::IDENTITY;
        let mut up = parent.map(|p| p.parent());
        let mut found = None;
        while let Some(p) = up {
            if p == root {
                break;
            }
            if let Some(i) = skin.joints.iter().position(|&x| x == p) {
                found = Some(i);
                break;
            }
            let (pt, _, pp) = nodes
                .get(p)
                .map_err(|_| "a joint's ancestor is not a node")?;
            offset = pt.to_matrix() * offset;
            up = pp.map(|q| q.parent());
        }
        parents.push(found);
        offsets.push(offset.to_cols_array());
    }
    let inverse: Vec<[f32; 16]> = ibm.iter().map(|m| m.to_cols_array()).collect();
    let inverse = (inverse.len() == n).then_some(&inverse[..]);
    Rig::with_parent_offsets(&names, &parents, &rest, inverse, Some(&offsets))
        .map_err(|e| e.to_string())
}

/// `steering` (Bevy's world space) in the character's own frame: the entity's position is its
/// spawn `Transform` applied to the character's root position times the root scale.
fn own_frame(steering: dfn::Steering, st: &DfnState) -> dfn::Steering {
    let scale = match &st.rig {
        RigState::Bound(b) => b.binding.root_scale(),
        _ => 1.0,
    };
    match steering {
        dfn::Steering::Off => dfn::Steering::Off,
        dfn::Steering::Toward { target, speed } => {
            let p = st
                .origin
                .to_matrix()
                .inverse()
                .transform_point3(Vec3::new(target[0], 0.0, target[1]))
                / scale;
            dfn::Steering::Toward {
                target: [p.x, p.z],
                speed,
            }
        }
        dfn::Steering::Along { direction, speed } => {
            let d = st.origin.rotation.inverse() * Vec3::new(direction[0], 0.0, direction[1]);
            dfn::Steering::Along {
                direction: [d.x, d.z],
                speed,
            }
        }
    }
}

/// Advance every character by the frame's time and pose its rig.
fn drive_characters(
    time: Res<Time>,
    mut stats: ResMut<DfnStats>,
    mut chars: Query<(
        Entity,
        &DfnCharacter,
        Option<&DfnSteering>,
        &mut DfnState,
        &mut Transform,
    )>,
    mut joints: Query<&mut Transform, Without<DfnState>>,
    mut errors: MessageWriter<DfnError>,
) {
    let t0 = Instant::now();
    let dt = time.delta_secs_f64();
    let mut ticks = 0;
    for (e, spec, steer, mut st, mut root_t) in &mut chars {
        let st = &mut *st;
        let steering = own_frame(steer.map_or(dfn::Steering::Off, |s| s.0), st);
        if steering != st.steering {
            if let Err(err) = st.character.set_steering(steering) {
                report(&mut errors, e, format!("steering refused: {err}"));
            }
            st.steering = steering; // reported once; the character keeps its own
        }
        if spec.control != st.control {
            match st.character.set_control(spec.control) {
                Ok(()) => st.control = spec.control,
                Err(err) => {
                    report(&mut errors, e, format!("control refused: {err}"));
                    st.control = spec.control; // reported once; the character keeps its own
                }
            }
        }
        let before = st.character.ticks();
        if let Err(err) = st.character.advance(dt) {
            report(&mut errors, e, format!("advance: {err}"));
            continue;
        }
        ticks += (st.character.ticks() - before) as u32;
        let alpha = st.character.alpha();
        let Ok(root) = st.character.interpolated_pose(alpha, &mut st.pose) else {
            continue;
        };
        let RigState::Bound(b) = &mut st.rig else {
            continue;
        };
        for (f, p) in b.planted.iter_mut().enumerate() {
            *p = st.character.is_foot_pinned(f);
        }
        // The pose about the character's root; the root itself moves the entity.
        let here = dfn::Transform::IDENTITY;
        if let Err(err) = b.binding.apply_planted(
            &here,
            &st.pose,
            &b.planted,
            &mut b.scratch,
            &mut b.out,
            None,
        ) {
            report(&mut errors, e, format!("retarget: {err}"));
            continue;
        }
        // The hips and the joints below them; the rest of the skeleton (a root bone, props)
        // is left to whoever else animates it.
        for &k in b.binding.driven_joints() {
            let (Some(&j), Some(trs)) = (b.joints.get(k), b.out.get(k)) else {
                continue;
            };
            if let Ok(mut t) = joints.get_mut(j) {
                t.translation = Vec3::from_array(trs.translation);
                t.rotation = Quat::from_array(trs.rotation);
                t.scale = Vec3::from_array(trs.scale);
            }
        }
        let s = b.binding.root_scale();
        let motion = Transform {
            translation: Vec3::from_array(root.translation) * s,
            rotation: Quat::from_array(root.rotation),
            scale: Vec3::ONE,
        };
        *root_t = st.origin.mul_transform(motion);
    }
    stats.frame_seconds = t0.elapsed().as_secs_f64();
    stats.ticks = ticks;
    stats.total_ticks += ticks as u64;
}
