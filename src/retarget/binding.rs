//! [`RigBinding`]: a [`Rig`] bound to the model's canonical skeleton, driven per tick.

use super::BindError;
use super::align::AlignFrame;
use super::humanoid::{BoneMapFile, HumanBone, HumanoidMap, detached_ends, match_humanoid};
use super::rig::{Rig, Trs};
use super::transfer::{Retarget, RetargetScratch};
use crate::Error;
use crate::model::{FootContacts, MAX_FEET};
use crate::skeleton::Skeleton;
use crate::stream::Transform;
use crate::stream::foot_lock::{RELEASE_BAND, two_bone_ik};
use glam::{Mat4, Quat, Vec3};

/// Rise (m, source heights) of a released source foot over which its target foot's plant
/// fades out (`docs/retarget.md`, "Feet").
pub const PLANT_FADE: f32 = 0.08;
/// Fraction of a leg's length a planted goal is reached with before the hips come down.
const REACH: f32 = 0.999;
/// Farthest the hips come down for a planted foot, as a fraction of the leg's length.
const MAX_DROP: f32 = 0.5;

/// One leg of a binding with foot contacts ([`RigBinding::with_contacts`]).
#[derive(Clone, Debug)]
struct Leg {
    /// Rig joints: upper leg, lower leg, foot (ankle), toes if mapped.
    upper: usize,
    lower: usize,
    ankle: usize,
    toe: Option<usize>,
    /// Source joints: ankle and toe.
    s_ankle: usize,
    s_toe: usize,
    /// Source ground heights of the ankle and the toe (the model's contacts).
    s_ankle_ground: f32,
    s_toe_ground: f32,
    /// Target rest heights of the ankle and the toe above the rig's ground.
    ankle_ground: f32,
    toe_ground: f32,
    /// Rig joints from the upper leg down, parents first (recomputed after the IK).
    subtree: Vec<usize>,
    /// Rest length of upper + lower leg (rig's space).
    length: f32,
}

/// The feet of a binding with foot contacts: legs, leg-length ratio, the rig's ground and the
/// pelvis point (`docs/retarget.md`, "Feet").
#[derive(Clone, Debug)]
struct Feet {
    legs: Vec<Leg>,
    /// Target leg length / source leg length.
    scale: f32,
    /// Contact threshold (m, source heights).
    threshold: f32,
    /// Height of the rig's ground in the rig's space.
    ground: f32,
    /// Source upper-leg joints (their midpoint is the pelvis point).
    s_uppers: Vec<usize>,
    /// The target's pelvis point (midpoint of the upper legs) relative to the hips, in the
    /// hips' rest world frame.
    pelvis: Vec3,
}

/// A hand or foot an IK-control rig parents elsewhere (the root, the pelvis), driven in model
/// space as if it hung from its humanoid parent bone (`docs/retarget.md`, "Conventions").
#[derive(Clone, Debug)]
struct Detached {
    /// The joint it hangs from (its humanoid parent bone's joint).
    from: usize,
    /// Its rest position relative to `from`, in `from`'s rest world rotation (rig space).
    offset: Vec3,
}

/// A [`Rig`] bound to a source skeleton (the model's canonical skeleton): the humanoid map,
/// the retarget with its precomputed per-joint corrections, and the fixed transforms needed to
/// write the rig's local transforms and skinning matrices.
///
/// The retarget target is the sub-skeleton of the rig below (and including) the mapped hips,
/// in the rig's space: fixed ancestors (parent offsets such as a glTF Z-up armature node, and
/// joints above the hips, e.g. a ground-level `root`) are folded into one root-space
/// transform. Joints that are not below the hips keep their rest pose.
#[derive(Clone, Debug)]
pub struct RigBinding {
    rig: Rig,
    map: HumanoidMap,
    retarget: Retarget,
    /// Retarget (target skeleton) index to rig joint index.
    sub: Vec<usize>,
    /// Every rig joint, after its parent and (for a detached end) the joint it hangs from.
    order: Vec<usize>,
    /// Per rig joint: driven in model space (a detached hand or foot).
    detached: Vec<Option<Detached>>,
    /// Rig joint index to retarget index.
    sub_of: Vec<Option<usize>>,
    hips: usize,
    /// Inverse rotation of the hips' parent frame in the rig's space.
    hips_parent_rot_inv: Quat,
    /// Inverse of the hips' parent frame in the rig's space.
    hips_parent_inv: Mat4,
    /// `pre_rot^-1` per joint.
    pre_rot_inv: Vec<Quat>,
    ibm: Vec<Mat4>,
    pre: Vec<Mat4>,
    /// Foot contacts, when given ([`RigBinding::with_contacts`]).
    feet: Option<Feet>,
}

/// Scratch for [`RigBinding::apply`], made by [`RigBinding::scratch`]; after `apply` it holds
/// every joint's world transform (the rig's space; a glTF rig's scene).
#[derive(Clone, Debug)]
pub struct BindingScratch {
    rt: RetargetScratch,
    src_local: Vec<[f32; 4]>,
    tgt_local: Vec<[f32; 4]>,
    world: Vec<Mat4>,
    /// Per foot: planted at the previous call.
    was_planted: [bool; MAX_FEET],
    /// Per foot: the source foot's height above its ground when it was released (NaN: not
    /// fading out).
    released_at: [f32; MAX_FEET],
    /// Per foot: the plant weight of the last call.
    plant: [f32; MAX_FEET],
}

impl BindingScratch {
    /// World transform of joint `j` after the last [`RigBinding::apply`],
    /// column-major (`None` when out of range).
    pub fn world_matrix(&self, j: usize) -> Option<[f32; 16]> {
        self.world.get(j).map(|m| m.to_cols_array())
    }

    /// World position of joint `j` after the last [`RigBinding::apply`].
    pub fn world_position(&self, j: usize) -> Option<[f32; 3]> {
        self.world.get(j).map(|m| m.w_axis.truncate().to_array())
    }

    /// How firmly foot `foot` was planted by the last [`RigBinding::apply_planted`] (0: the
    /// ankle follows the source's mapped ankle, 1: the foot stands on the rig's ground);
    /// `None` when out of range. Always 0 for a binding without foot contacts.
    pub fn plant_weight(&self, foot: usize) -> Option<f32> {
        self.plant.get(foot).copied()
    }

    /// Forget the feet's plant history (a new stream; see [`RigBinding::apply_planted`]).
    pub fn reset_feet(&mut self) {
        self.was_planted = [false; MAX_FEET];
        self.released_at = [f32::NAN; MAX_FEET];
        self.plant = [0.0; MAX_FEET];
    }
}

/// Rotation of a (uniformly scaled) transform.
fn rotation_of(m: &Mat4) -> Quat {
    let (_, r, _) = m.to_scale_rotation_translation();
    r.normalize()
}

/// The rest-alignment frames of a humanoid rig's hips subtree (retarget indices; the hips are
/// joint 0), `docs/retarget.md`, "Corrections":
///
/// * the hips: up towards the neck (else the head, upper chest, chest, spine: the farthest
///   first, since the first spine joint may sit at, above or below the pelvis joint), across
///   from the right to the left upper leg, kept exactly;
/// * the joint carrying both arms (the nearest mapped joint above the shoulders, or the upper
///   arms when there are no shoulders), unless it is the hips: up along its own bone, towards
///   the next mapped joint up the chain (upper chest, neck, head: the nearest first), kept
///   exactly, across from the shoulders, else the upper arms.
fn humanoid_frames(
    map: &HumanoidMap,
    sub_of: &[Option<usize>],
    tgt: &Skeleton,
    rmap: &[Option<usize>],
) -> Vec<AlignFrame> {
    let joint = |b: HumanBone| {
        map.get(b)
            .and_then(|j| sub_of.get(j).copied().flatten())
            .filter(|&k| rmap[k].is_some())
    };
    let list = |bones: &[HumanBone]| bones.iter().filter_map(|&b| joint(b)).collect::<Vec<_>>();
    let pair = |l: HumanBone, r: HumanBone| joint(l).zip(joint(r));
    let mut frames = vec![AlignFrame {
        joint: 0,
        up: list(&[
            HumanBone::Neck,
            HumanBone::Head,
            HumanBone::UpperChest,
            HumanBone::Chest,
            HumanBone::Spine,
        ]),
        across: pair(HumanBone::LeftUpperLeg, HumanBone::RightUpperLeg)
            .into_iter()
            .collect(),
        up_is_bone: false,
    }];
    // Nearest mapped proper ancestor, and whether `a` is a proper ancestor of `d`.
    let mapped_parent = |mut k: usize| loop {
        let p = usize::try_from(tgt.parents[k]).ok()?;
        if rmap[p].is_some() {
            return Some(p);
        }
        k = p;
    };
    let above = |a: usize, mut d: usize| loop {
        match usize::try_from(tgt.parents[d]) {
            Ok(p) if p == a => return true,
            Ok(p) => d = p,
            Err(_) => return false,
        }
    };
    let side = |shoulder, upper_arm| joint(shoulder).or(joint(upper_arm));
    let carrier = side(HumanBone::LeftShoulder, HumanBone::LeftUpperArm)
        .and_then(mapped_parent)
        .filter(|&c| {
            c != 0
                && side(HumanBone::RightShoulder, HumanBone::RightUpperArm).and_then(mapped_parent)
                    == Some(c)
        });
    if let Some(c) = carrier {
        let up: Vec<usize> = list(&[HumanBone::UpperChest, HumanBone::Neck, HumanBone::Head])
            .into_iter()
            .filter(|&k| above(c, k))
            .collect();
        let across = [
            pair(HumanBone::LeftShoulder, HumanBone::RightShoulder),
            pair(HumanBone::LeftUpperArm, HumanBone::RightUpperArm),
        ]
        .into_iter()
        .flatten()
        .collect();
        frames.push(AlignFrame {
            joint: c,
            up,
            across,
            up_is_bone: true,
        });
    }
    frames
}

impl RigBinding {
    /// Bind `rig` to `source` (the model's skeleton, canonical joint names): match humanoid
    /// bones by the rig's joint names and hierarchy (see [`match_humanoid`]; `bone_map`
    /// overrides), map every humanoid bone to the source's canonical joint, and precompute the
    /// corrections with the robust rest alignment ([`Retarget::with_frames`]: the hips and the
    /// joint carrying the arms aligned by frames, up along the spine and across from left to
    /// right; zero-length bones looked through). The root (hips) translation is scaled by the
    /// ratio of the rig's to the source's hip height.
    ///
    /// For a glTF rig use `GltfRig::bind` (feature `gltf`), which also passes the file's VRM
    /// humanoid bones.
    pub fn new(
        rig: &Rig,
        source: &Skeleton,
        bone_map: Option<&BoneMapFile>,
    ) -> Result<RigBinding, BindError> {
        Self::with_hints(rig, source, bone_map, None)
    }

    /// [`new`](Self::new) with humanoid hints: (VRM bone name, joint index) pairs that the
    /// matching takes after `bone_map` and before the bundled maps, aliases and hierarchy
    /// (a glTF file's VRM extension, or an engine's own humanoid description). Unknown bone
    /// names and out-of-range joints are ignored.
    pub fn with_hints(
        rig: &Rig,
        source: &Skeleton,
        bone_map: Option<&BoneMapFile>,
        hints: Option<&[(String, usize)]>,
    ) -> Result<RigBinding, BindError> {
        let names = rig.names();
        let parents = rig.parents();
        let map = match_humanoid(&names, &parents, hints, bone_map)?;
        let Some(hips) = map.get(HumanBone::Hips) else {
            return Err(BindError::MissingBones {
                missing: vec!["hips"],
                joints: names,
            });
        };
        let joints = rig.joints();
        let n = joints.len();
        // The hierarchy the retarget sees: a detached hand or foot hangs from its parent bone.
        let mut hangs: Vec<Option<usize>> = parents.clone();
        for &(j, from) in &detached_ends(&map, &parents) {
            hangs[j] = Some(from);
        }
        let order = evaluation_order(rig.order(), &parents, &hangs).ok_or_else(|| {
            BindError::BoneMap(
                "a hand or foot parented elsewhere makes a loop in the rig's hierarchy".into(),
            )
        })?;
        let below_hips = |mut j: usize| {
            for _ in 0..=n {
                if j == hips {
                    return true;
                }
                match hangs[j] {
                    Some(p) => j = p,
                    None => return false,
                }
            }
            false
        };
        let sub: Vec<usize> = order.iter().copied().filter(|&j| below_hips(j)).collect();
        let mut sub_of = vec![None; n];
        for (k, &j) in sub.iter().enumerate() {
            sub_of[j] = Some(k);
        }
        // The hips' parent frame in the rig's space (fixed: everything above the hips keeps rest).
        let hips_parent = match joints[hips].parent {
            Some(p) => Mat4::from_cols_array(&joints[p].rest_world) * joints[hips].pre,
            None => joints[hips].pre,
        };
        if !(hips_parent.is_finite() && hips_parent.determinant().abs() > 1e-12) {
            return Err(BindError::Skin(
                "the hips' parent frame is degenerate (zero scale?)".into(),
            ));
        }
        let (_, hp_rot, _) = hips_parent.to_scale_rotation_translation();
        let hp_rot = hp_rot.normalize();
        // Scene-space (metric) skeleton of the hips' subtree.
        let mut wq = vec![Quat::IDENTITY; sub.len()];
        let mut pos = vec![Vec3::ZERO; sub.len()];
        let mut tgt = Skeleton {
            names: Vec::with_capacity(sub.len()),
            parents: Vec::with_capacity(sub.len()),
            offsets: Vec::with_capacity(sub.len()),
            rest_rotations: Vec::with_capacity(sub.len()),
        };
        let mut detached = vec![None; n];
        for (k, &j) in sub.iter().enumerate() {
            let jt = &joints[j];
            let r = Quat::from_array(jt.rest.rotation);
            let rest_world = Mat4::from_cols_array(&jt.rest_world);
            pos[k] = rest_world.w_axis.truncate();
            tgt.names.push(jt.name.clone());
            if k == 0 {
                wq[0] = (hp_rot * r).normalize();
                tgt.parents.push(-1);
                tgt.offsets.push(pos[0].to_array());
                tgt.rest_rotations.push(wq[0].to_array());
            } else {
                let pk = hangs[j].and_then(|p| sub_of[p]).ok_or_else(|| {
                    BindError::Skin(format!("joint {} has no parent below the hips", jt.name))
                })?;
                let local = if hangs[j] == jt.parent {
                    (jt.pre_rot * r).normalize()
                } else {
                    detached[j] = Some(Detached {
                        from: sub[pk],
                        offset: wq[pk].inverse() * (pos[k] - pos[pk]),
                    });
                    (wq[pk].inverse() * rotation_of(&rest_world)).normalize()
                };
                wq[k] = (wq[pk] * local).normalize();
                tgt.parents.push(pk as i32);
                tgt.offsets
                    .push((wq[pk].inverse() * (pos[k] - pos[pk])).to_array());
                tgt.rest_rotations.push(local.to_array());
            }
        }
        let rmap: Vec<Option<usize>> = sub
            .iter()
            .map(|&j| {
                map.bone_of(j)
                    .and_then(|b| source.joint_index(b.canonical_joint()))
            })
            .collect();
        let frames = humanoid_frames(&map, &sub_of, &tgt, &rmap);
        let retarget = Retarget::with_frames(source, &tgt, &rmap, &frames, None)?;
        Ok(RigBinding {
            rig: rig.clone(),
            map,
            retarget,
            sub,
            order,
            detached,
            sub_of,
            hips,
            hips_parent_rot_inv: hp_rot.inverse(),
            hips_parent_inv: hips_parent.inverse(),
            pre_rot_inv: joints.iter().map(|j| j.pre_rot.inverse()).collect(),
            ibm: joints
                .iter()
                .map(|j| Mat4::from_cols_array(&j.inverse_bind))
                .collect(),
            pre: joints.iter().map(|j| j.pre).collect(),
            feet: None,
        })
    }

    /// Plant the feet (`docs/retarget.md`, "Feet"): `contacts` are the source model's foot
    /// contacts ([`Manifest::contacts`](crate::model::Manifest): leg chains of the source
    /// skeleton and the ankle and toe ground heights). With them the hips are placed from the
    /// target's own legs (the midpoint of the upper legs goes where the source's goes, scaled
    /// by the ratio of leg lengths, upper + lower leg + ankle height above the ground), and
    /// every tick a two-bone IK on the rig's upper and lower legs puts each ankle at the
    /// source's ankle mapped into the rig's proportions (horizontal scaled by the leg ratio,
    /// the source's ground onto the rig's ground), the foot keeping its retargeted world
    /// rotation; a planted foot ([`apply_planted`](Self::apply_planted)) is put on the ground.
    /// [`root_scale`](Self::root_scale) becomes the leg ratio.
    ///
    /// Fails when a contact names a joint the source skeleton lacks or one the rig does not
    /// map, when there are more than [`MAX_FEET`] feet, or when a ground height or leg length
    /// is not usable.
    pub fn with_contacts(mut self, contacts: &FootContacts) -> Result<RigBinding, BindError> {
        let bad = |m: String| Err(BindError::BoneMap(format!("foot contacts: {m}")));
        if contacts.feet.is_empty() || contacts.feet.len() > MAX_FEET {
            return bad(format!(
                "{} feet (1 to {MAX_FEET} are supported)",
                contacts.feet.len()
            ));
        }
        if !(contacts.threshold.is_finite() && contacts.threshold >= 0.0) {
            return bad("the contact threshold must be finite and >= 0".into());
        }
        let source = self.retarget.source();
        let ns = source.len();
        // Source joint -> rig joint.
        let rmap = self.retarget.source_map();
        let rig_of = |s: usize, what: &str| -> Result<usize, BindError> {
            if s >= ns {
                return Err(BindError::BoneMap(format!(
                    "foot contacts: {what} joint {s} is out of range ({ns} source joints)"
                )));
            }
            rmap.iter()
                .position(|&m| m == Some(s))
                .map(|k| self.sub[k])
                .ok_or_else(|| {
                    BindError::BoneMap(format!(
                        "foot contacts: the rig has no joint for the source's {what} {}",
                        source.names[s]
                    ))
                })
        };
        let joints = self.rig.joints();
        let world = |j: usize| {
            Mat4::from_cols_array(&joints[j].rest_world)
                .w_axis
                .truncate()
        };
        // The rig's ground: the scene's y = 0 when the rest pose stands on it (the lowest
        // driven joint at or above it, and no higher than the ankles are above that joint:
        // a foot joint inside the foot), otherwise the lowest driven joint.
        let lowest = self
            .sub
            .iter()
            .map(|&j| world(j).y)
            .fold(f32::INFINITY, f32::min);
        let mut legs = Vec::with_capacity(contacts.feet.len());
        let (mut len_s, mut len_t, mut ankle_above) = (0.0f32, 0.0f32, f32::INFINITY);
        let mut s_uppers = Vec::with_capacity(contacts.feet.len());
        for f in &contacts.feet {
            let upper = rig_of(f.upper, "upper leg")?;
            let lower = rig_of(f.lower, "lower leg")?;
            let ankle = rig_of(f.ankle, "ankle")?;
            let toe = rig_of(f.toe, "toe").ok();
            if !(f.ankle_ground.is_finite() && f.toe_ground.is_finite()) {
                return bad("ground heights must be finite".into());
            }
            ankle_above = ankle_above.min(world(ankle).y - lowest);
            let below = |mut j: usize| {
                for _ in 0..=joints.len() {
                    if j == upper {
                        return true;
                    }
                    match self.hang(j) {
                        Some(p) => j = p,
                        None => return false,
                    }
                }
                false
            };
            let subtree: Vec<usize> = self.order.iter().copied().filter(|&j| below(j)).collect();
            len_s += Vec3::from_array(source.offsets[f.lower]).length()
                + Vec3::from_array(source.offsets[f.ankle]).length()
                + f.ankle_ground;
            s_uppers.push(f.upper);
            legs.push(Leg {
                upper,
                lower,
                ankle,
                toe,
                s_ankle: f.ankle,
                s_toe: f.toe,
                s_ankle_ground: f.ankle_ground,
                s_toe_ground: f.toe_ground,
                ankle_ground: 0.0,
                toe_ground: 0.0,
                length: (world(lower) - world(upper)).length()
                    + (world(ankle) - world(lower)).length(),
                subtree,
            });
        }
        let ground = if lowest >= 0.0 && lowest <= ankle_above {
            0.0
        } else {
            lowest
        };
        let mut mid = Vec3::ZERO;
        for leg in &mut legs {
            leg.ankle_ground = world(leg.ankle).y - ground;
            leg.toe_ground = leg.toe.map_or(leg.ankle_ground, |t| world(t).y - ground);
            len_t += (world(leg.lower) - world(leg.upper)).length()
                + (world(leg.ankle) - world(leg.lower)).length()
                + leg.ankle_ground;
            mid += world(leg.upper);
        }
        mid /= legs.len() as f32;
        let scale = len_t / len_s;
        if !(scale.is_finite() && scale > 1e-6 && len_s > 1e-6) {
            return bad(format!(
                "no usable leg length (source {len_s} m, rig {len_t} m)"
            ));
        }
        let hips_rot = Quat::from_array(self.retarget.target().rest_rotations[0]);
        let pelvis = hips_rot.inverse() * (mid - world(self.hips));
        self.feet = Some(Feet {
            legs,
            scale,
            threshold: contacts.threshold,
            ground,
            s_uppers,
            pelvis,
        });
        Ok(self)
    }

    /// The joint `j` hangs from: its parent, or for a detached hand or foot its parent bone.
    fn hang(&self, j: usize) -> Option<usize> {
        match &self.detached[j] {
            Some(d) => Some(d.from),
            None => self.rig.joints()[j].parent,
        }
    }

    /// [`with_contacts`](Self::with_contacts) with `model`'s foot contacts when its file has
    /// them ([`Manifest::contacts`](crate::model::Manifest)); otherwise the binding unchanged.
    pub fn with_model_contacts(self, model: &crate::Model) -> Result<RigBinding, BindError> {
        match &model.manifest().contacts {
            Some(c) => self.with_contacts(c),
            None => Ok(self),
        }
    }

    /// For a hand or foot that the rig parents elsewhere (an IK target under the root or the
    /// pelvis), the joint of its humanoid parent bone: the binding drives it in model space as
    /// if it hung from that joint (`docs/retarget.md`, "Conventions"). `None` for every other
    /// joint and out of range.
    pub fn hangs_from(&self, j: usize) -> Option<usize> {
        self.detached.get(j)?.as_ref().map(|d| d.from)
    }

    /// Whether the binding plants feet ([`with_contacts`](Self::with_contacts)).
    pub fn has_contacts(&self) -> bool {
        self.feet.is_some()
    }

    /// The bound rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The humanoid map (the rig's joint indices).
    pub fn humanoid_map(&self) -> &HumanoidMap {
        &self.map
    }

    /// The underlying retarget (target = the rig's hips subtree in the rig's space).
    pub fn retarget(&self) -> &Retarget {
        &self.retarget
    }

    /// Joint index of the hips.
    pub fn hips_joint(&self) -> usize {
        self.hips
    }

    /// Number of the rig's joints (the length of `apply`'s output buffers).
    pub fn joint_count(&self) -> usize {
        self.rig.joint_count()
    }

    /// The joints the retarget drives (the hips and everything below), parents first.
    pub fn driven_joints(&self) -> &[usize] {
        &self.sub
    }

    /// Root translation scale: rig hip height / source hip height, or with foot contacts
    /// ([`with_contacts`](Self::with_contacts)) rig leg length / source leg length.
    pub fn root_scale(&self) -> f32 {
        self.feet
            .as_ref()
            .map_or(self.retarget.root_scale(), |f| f.scale)
    }

    /// Scratch buffers for [`apply`](Self::apply).
    pub fn scratch(&self) -> BindingScratch {
        BindingScratch {
            rt: self.retarget.scratch(),
            src_local: vec![[0.0, 0.0, 0.0, 1.0]; self.retarget.source().len()],
            tgt_local: vec![[0.0, 0.0, 0.0, 1.0]; self.sub.len()],
            world: vec![Mat4::IDENTITY; self.rig.joint_count()],
            was_planted: [false; MAX_FEET],
            released_at: [f32::NAN; MAX_FEET],
            plant: [0.0; MAX_FEET],
        }
    }

    /// Retarget one source pose onto the rig.
    ///
    /// `root` and `joints` are a [`Character`](crate::Character)'s pose as
    /// [`pose`](crate::Character::pose)/[`root_transform`](crate::Character::root_transform) or
    /// [`interpolated_pose`](crate::Character::interpolated_pose) give it (joint 0 relative to
    /// the root, the others local). Writes, in the rig's joint order, every joint's local
    /// [`Trs`] into `out` (relative to its parent joint times its parent offset; rest
    /// translation and scale; the hips get the scaled root motion expressed in their parent
    /// frame) and, when given, the skinning matrices (`world * inverse bind`, column-major, in
    /// the rig's space; for a glTF rig the scene: a skinned mesh node's own transform is not
    /// applied, as glTF specifies) into `skin`. World transforms stay in `sc`
    /// ([`BindingScratch::world_position`]).
    ///
    /// With foot contacts ([`with_contacts`](Self::with_contacts)) this is
    /// [`apply_planted`](Self::apply_planted) with no foot planted by the source: the ankles
    /// follow the source's mapped ankles, and a foot within the contact threshold of its
    /// ground stands on the rig's ground.
    ///
    /// Allocation-free; errors (short buffers, non-finite input, a scratch of another binding)
    /// leave the outputs unspecified.
    pub fn apply(
        &self,
        root: &Transform,
        joints: &[Transform],
        sc: &mut BindingScratch,
        out: &mut [Trs],
        skin: Option<&mut [[f32; 16]]>,
    ) -> Result<(), Error> {
        self.apply_planted(root, joints, &[], sc, out, skin)
    }

    /// [`apply`](Self::apply), with `planted[f]` telling whether the source's foot `f` (an
    /// index into the contacts' feet) is planted, e.g. [`Character::is_foot_pinned`](crate::Character::is_foot_pinned);
    /// missing entries are `false`, and without foot contacts `planted` is ignored.
    ///
    /// A planted foot stands on the rig's ground (its ankle or toe, whichever is lower, at
    /// its rest height above the ground) at the source's mapped position; a foot the source
    /// lifts is let go as its source foot rises [`PLANT_FADE`] above where it was released,
    /// and a foot coming down is planted as the source foot descends through the contact
    /// band, so nothing pops. Feet never go below the ground. The plant history is kept in
    /// `sc` (one scratch per character; [`BindingScratch::reset_feet`] for a new stream).
    /// Allocation-free.
    pub fn apply_planted(
        &self,
        root: &Transform,
        joints: &[Transform],
        planted: &[bool],
        sc: &mut BindingScratch,
        out: &mut [Trs],
        skin: Option<&mut [[f32; 16]]>,
    ) -> Result<(), Error> {
        let ns = self.retarget.source().len();
        let n = self.rig.joint_count();
        if joints.len() < ns {
            return Err(Error::BufferTooSmall {
                needed: ns,
                got: joints.len(),
            });
        }
        if out.len() < n {
            return Err(Error::BufferTooSmall {
                needed: n,
                got: out.len(),
            });
        }
        if let Some(s) = &skin
            && s.len() < n
        {
            return Err(Error::BufferTooSmall {
                needed: n,
                got: s.len(),
            });
        }
        if sc.src_local.len() != ns || sc.tgt_local.len() != self.sub.len() || sc.world.len() != n {
            return Err(Error::InvalidArgument(
                "retarget scratch was made by another binding",
            ));
        }
        let unit = |q: [f32; 4]| {
            let q = Quat::from_array(q);
            let l = q.length();
            (l.is_finite() && l > 1e-6).then(|| q / l)
        };
        let rr = unit(root.rotation).ok_or(Error::NonFinite {
            what: "root rotation",
            index: 0,
        })?;
        for (k, (dst, t)) in sc.src_local.iter_mut().zip(joints).enumerate() {
            let q = unit(t.rotation).ok_or(Error::NonFinite {
                what: "joint rotations",
                index: k,
            })?;
            *dst = if k == 0 { rr * q } else { q }.to_array();
        }
        let hips =
            Vec3::from_array(root.translation) + rr * Vec3::from_array(joints[0].translation);
        if !hips.is_finite() {
            return Err(Error::NonFinite {
                what: "root or hips translation",
                index: 0,
            });
        }
        let scaled = self
            .retarget
            .apply(
                &sc.src_local,
                hips.to_array(),
                &mut sc.rt,
                &mut sc.tgt_local,
            )
            .ok_or(Error::InvalidArgument("retarget buffers do not match"))?;
        let hips_t = match &self.feet {
            Some(f) => {
                // The pelvis point (midpoint of the upper legs) maps like the feet.
                let sp = sc.rt.source_positions();
                let mut mid = Vec3::ZERO;
                for &u in &f.s_uppers {
                    mid += sp[u];
                }
                let p = f.map(hips + mid / f.s_uppers.len() as f32);
                p - sc.rt.target_rotations()[0] * f.pelvis
            }
            None => Vec3::from_array(scaled),
        };
        let rj = self.rig.joints();
        for &j in &self.order {
            let mut trs = rj[j].rest;
            if let (Some(k), Some(d)) = (self.sub_of[j], &self.detached[j]) {
                let rot = rotation_of(&sc.world[d.from]) * Quat::from_array(sc.tgt_local[k]);
                self.place_detached(j, d, rot, sc, out);
                continue;
            }
            if let Some(k) = self.sub_of[j] {
                let l = Quat::from_array(sc.tgt_local[k]);
                let r = if k == 0 {
                    trs.translation = self.hips_parent_inv.transform_point3(hips_t).to_array();
                    self.hips_parent_rot_inv * l
                } else {
                    self.pre_rot_inv[j] * l
                };
                trs.rotation = r.normalize().to_array();
            }
            let parent = match rj[j].parent {
                Some(p) => sc.world[p] * self.pre[j],
                None => self.pre[j],
            };
            sc.world[j] = parent * trs.matrix();
            out[j] = trs;
        }
        if let Some(f) = &self.feet {
            self.plant_feet(f, hips, planted, sc, out);
        }
        if let Some(s) = skin {
            for ((d, w), b) in s.iter_mut().zip(&sc.world).zip(&self.ibm) {
                *d = (*w * *b).to_cols_array();
            }
        }
        Ok(())
    }

    /// Joint `j`'s parent frame (parent world times parent offset).
    fn parent_frame(&self, sc: &BindingScratch, j: usize) -> Mat4 {
        match self.rig.joints()[j].parent {
            Some(p) => sc.world[p] * self.pre[j],
            None => self.pre[j],
        }
    }

    /// The rotation of joint `j`'s parent frame.
    fn parent_rotation(&self, sc: &BindingScratch, j: usize) -> Quat {
        rotation_of(&self.parent_frame(sc, j))
    }

    /// Put detached joint `j` where it hangs from `d.from` (its rest offset in that joint's
    /// frame) with world rotation `rot`: its local transform is what its own parent needs
    /// for that (rest scale kept).
    fn place_detached(
        &self,
        j: usize,
        d: &Detached,
        rot: Quat,
        sc: &mut BindingScratch,
        out: &mut [Trs],
    ) {
        let from = sc.world[d.from];
        let at = from.w_axis.truncate() + rotation_of(&from) * d.offset;
        let parent = self.parent_frame(sc, j);
        let (_, r, t) = (parent.inverse() * Mat4::from_rotation_translation(rot, at))
            .to_scale_rotation_translation();
        let mut trs = self.rig.joints()[j].rest;
        let r = r.normalize();
        if r.is_finite() && t.is_finite() {
            trs.rotation = r.to_array();
            trs.translation = t.to_array();
        }
        sc.world[j] = parent * trs.matrix();
        out[j] = trs;
    }

    /// The feet pass of [`apply_planted`](Self::apply_planted): goals, plant weights, leg IK,
    /// and the legs' world transforms again. `hips` is the source hips' world position.
    fn plant_feet(
        &self,
        f: &Feet,
        hips: Vec3,
        planted: &[bool],
        sc: &mut BindingScratch,
        out: &mut [Trs],
    ) {
        let forward = sc.rt.source_rotations()[0] * Vec3::Z;
        let pos = |sc: &BindingScratch, j: usize| sc.world[j].w_axis.truncate();
        let mut goals = [Vec3::ZERO; MAX_FEET];
        let mut drop = 0.0f32;
        for (i, leg) in f.legs.iter().enumerate() {
            let sp = sc.rt.source_positions();
            let (sa, st) = (hips + sp[leg.s_ankle], hips + sp[leg.s_toe]);
            let depth = (sa.y - leg.s_ankle_ground).min(st.y - leg.s_toe_ground);
            // Plant weight: 1 while planted; coming down, from 0 at the top of the contact
            // band to 1 at the threshold; released, fading out as the source foot rises.
            let approach = ((f.threshold + RELEASE_BAND - depth) / RELEASE_BAND).clamp(0.0, 1.0);
            let w = if planted.get(i).copied().unwrap_or(false) {
                sc.was_planted[i] = true;
                sc.released_at[i] = f32::NAN;
                1.0
            } else {
                if sc.was_planted[i] {
                    sc.was_planted[i] = false;
                    sc.released_at[i] = depth;
                }
                let fade = if sc.released_at[i].is_finite() {
                    (1.0 - (depth - sc.released_at[i]) / PLANT_FADE).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                if fade <= 0.0 {
                    sc.released_at[i] = f32::NAN;
                }
                approach.max(fade)
            };
            sc.plant[i] = w;
            let (h, a) = (pos(sc, leg.upper), pos(sc, leg.ankle));
            let toe_dy = leg.toe.map_or(0.0, |t| pos(sc, t).y - a.y);
            let mut goal = f.map(sa);
            goal.y = f.ground + leg.ankle_ground + (sa.y - leg.s_ankle_ground) * f.scale;
            // The target foot's depth at the goal (the foot keeps its world rotation), planted
            // by w, never below the ground.
            let d = (goal.y - f.ground - leg.ankle_ground)
                .min(goal.y + toe_dy - f.ground - leg.toe_ground);
            goal.y += ((1.0 - w) * d).max(0.0) - d;
            goals[i] = goal;
            // How far the hips must come down for the leg to reach a planted goal.
            let v = goal - h;
            let reach = leg.length * REACH;
            let side = v.x * v.x + v.z * v.z;
            let need = if side < reach * reach {
                -v.y - (reach * reach - side).sqrt()
            } else {
                -v.y
            };
            drop = drop.max(w * need.clamp(0.0, leg.length * MAX_DROP));
        }
        if drop > 0.0 && drop.is_finite() {
            for &j in &self.sub {
                sc.world[j].w_axis.y -= drop;
            }
            let t = self
                .hips_parent_inv
                .transform_vector3(Vec3::new(0.0, -drop, 0.0));
            let o = &mut out[self.hips].translation;
            *o = (Vec3::from_array(*o) + t).to_array();
            // Detached joints do not hang from the hips in the rig: solve their locals again.
            for &j in &self.sub {
                if let Some(d) = &self.detached[j] {
                    self.place_detached(j, d, rotation_of(&sc.world[j]), sc, out);
                }
            }
        }
        for (i, leg) in f.legs.iter().enumerate() {
            let goal = goals[i];
            let (h, k, a) = (pos(sc, leg.upper), pos(sc, leg.lower), pos(sc, leg.ankle));
            let Some((up, lo)) = two_bone_ik(h, k, a, goal, forward) else {
                continue;
            };
            let pu = self.parent_rotation(sc, leg.upper);
            let pk = self.parent_rotation(sc, leg.lower);
            let pa = self.parent_rotation(sc, leg.ankle);
            let turn = |j: usize, p: Quat, d: Quat, out: &mut [Trs]| {
                let q = (p.inverse() * d * p * Quat::from_array(out[j].rotation)).normalize();
                if q.is_finite() {
                    out[j].rotation = q.to_array();
                }
            };
            turn(leg.upper, pu, up, out);
            turn(leg.lower, pk, lo, out);
            if self.detached[leg.ankle].is_none() {
                turn(leg.ankle, pa, (up * lo).inverse(), out);
            }
            for &j in &leg.subtree {
                match &self.detached[j] {
                    // The foot keeps its world rotation and follows the lower leg.
                    Some(d) => self.place_detached(j, d, rotation_of(&sc.world[j]), sc, out),
                    None => sc.world[j] = self.parent_frame(sc, j) * out[j].matrix(),
                }
            }
        }
    }
}

/// Every joint after its parent and after the joint it hangs from (`hangs`; a detached hand
/// or foot hangs from its parent bone), in the rig's order otherwise; `None` for a loop.
fn evaluation_order(
    rig_order: &[usize],
    parents: &[Option<usize>],
    hangs: &[Option<usize>],
) -> Option<Vec<usize>> {
    let n = rig_order.len();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let before = order.len();
        for &j in rig_order {
            let ready = |p: Option<usize>| p.is_none_or(|p| done[p]);
            if !done[j] && ready(parents[j]) && ready(hangs[j]) {
                done[j] = true;
                order.push(j);
            }
        }
        if order.len() == before {
            return None;
        }
    }
    Some(order)
}

impl Feet {
    /// A source world point in the rig's space: scaled by the leg ratio, the source's ground
    /// (y = 0) onto the rig's.
    fn map(&self, p: Vec3) -> Vec3 {
        Vec3::new(
            p.x * self.scale,
            self.ground + p.y * self.scale,
            p.z * self.scale,
        )
    }
}
