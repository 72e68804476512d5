//! [`RigBinding`]: a [`Rig`] bound to the model's canonical skeleton, driven per tick.

use super::BindError;
use super::align::AlignFrame;
use super::humanoid::{BoneMapFile, HumanBone, HumanoidMap, match_humanoid};
use super::rig::{Rig, Trs};
use super::transfer::{Retarget, RetargetScratch};
use crate::Error;
use crate::skeleton::Skeleton;
use crate::stream::Transform;
use glam::{Mat4, Quat, Vec3};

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
}

/// Scratch for [`RigBinding::apply`], made by [`RigBinding::scratch`]; after `apply` it holds
/// every joint's world transform (the rig's space; a glTF rig's scene).
#[derive(Clone, Debug)]
pub struct BindingScratch {
    rt: RetargetScratch,
    src_local: Vec<[f32; 4]>,
    tgt_local: Vec<[f32; 4]>,
    world: Vec<Mat4>,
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
        let below_hips = |mut j: usize| loop {
            if j == hips {
                return true;
            }
            match joints[j].parent {
                Some(p) => j = p,
                None => return false,
            }
        };
        let sub: Vec<usize> = rig
            .order()
            .iter()
            .copied()
            .filter(|&j| below_hips(j))
            .collect();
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
        for (k, &j) in sub.iter().enumerate() {
            let jt = &joints[j];
            let r = Quat::from_array(jt.rest.rotation);
            pos[k] = Mat4::from_cols_array(&jt.rest_world).w_axis.truncate();
            tgt.names.push(jt.name.clone());
            if k == 0 {
                wq[0] = (hp_rot * r).normalize();
                tgt.parents.push(-1);
                tgt.offsets.push(pos[0].to_array());
                tgt.rest_rotations.push(wq[0].to_array());
            } else {
                let pk = jt.parent.and_then(|p| sub_of[p]).ok_or_else(|| {
                    BindError::Skin(format!("joint {} has no parent below the hips", jt.name))
                })?;
                let local = (jt.pre_rot * r).normalize();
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
        })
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

    /// Root translation scale (rig hip height / source hip height).
    pub fn root_scale(&self) -> f32 {
        self.retarget.root_scale()
    }

    /// Scratch buffers for [`apply`](Self::apply).
    pub fn scratch(&self) -> BindingScratch {
        BindingScratch {
            rt: self.retarget.scratch(),
            src_local: vec![[0.0, 0.0, 0.0, 1.0]; self.retarget.source().len()],
            tgt_local: vec![[0.0, 0.0, 0.0, 1.0]; self.sub.len()],
            world: vec![Mat4::IDENTITY; self.rig.joint_count()],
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
        let rj = self.rig.joints();
        for &j in self.rig.order() {
            let mut trs = rj[j].rest;
            if let Some(k) = self.sub_of[j] {
                let l = Quat::from_array(sc.tgt_local[k]);
                let r = if k == 0 {
                    trs.translation = self
                        .hips_parent_inv
                        .transform_point3(Vec3::from_array(scaled))
                        .to_array();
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
        if let Some(s) = skin {
            for ((d, w), b) in s.iter_mut().zip(&sc.world).zip(&self.ibm) {
                *d = (*w * *b).to_cols_array();
            }
        }
        Ok(())
    }
}
