//! BVH motion onto the canonical skeleton with the runtime's [`Retarget`] (rest-pose-corrected
//! rotation transfer, `docs/retarget.md`), configured by a family's [`JointMap`].

use super::family::{JointMap, Rest, RootPosition, RootScale};
use dfn::retarget::{Retarget, hip_height};
use dfn::skeleton::Skeleton;
use dfn_io::bvh::Bvh;

/// A clip retargeted onto the canonical skeleton, at the file's rate.
#[derive(Clone, Debug)]
pub struct Retargeted {
    /// Local rotations, `frames * J` (joint 0: hips world rotation).
    pub rotations: Vec<[f32; 4]>,
    /// Hips positions (metres, before any ground shift).
    pub hips: Vec<[f32; 3]>,
    /// Source rest hip height in file units (from the rest pose the retarget used).
    pub source_hip_height: f32,
    /// Root translation scale applied (canonical metres per file unit).
    pub root_scale: f32,
}

/// Retarget every frame of `b` (whose hierarchy is `src`, see
/// [`bvh_skeleton`](super::bvh_skeleton)) onto the canonical skeleton `skel` with the joint map
/// `map` (canonical joint -> source joint) as the zero-pose families do: local rotations
/// (`frames * J`, joint 0 = hips world rotation) and hips positions in metres (hip-height
/// ratio), at the file's rate.
pub fn retarget_bvh(
    b: &Bvh,
    src: &Skeleton,
    map: &[Option<usize>],
    skel: &Skeleton,
) -> Result<dfn_io::canonical::Prefix, String> {
    let r = retarget_with(b, src, map, skel, Rest::Zero, RootPosition::Absolute, None)?;
    Ok((r.rotations, r.hips))
}

/// Retarget `b` as its family's map says: `src` is the source skeleton whose rest pose the
/// map's [`Rest`] selects (the zero pose of [`bvh_skeleton`](super::bvh_skeleton), or the
/// rest rotations of [`motion_rest`](super::motion_rest)), root channels and scale per
/// [`JointMap::root_position`] and [`JointMap::root_scale`].
pub fn retarget_clip(
    b: &Bvh,
    src: &Skeleton,
    map: &[Option<usize>],
    skel: &Skeleton,
    family: &JointMap,
) -> Result<Retargeted, String> {
    let scale = match family.root_scale {
        RootScale::HipHeight => None,
        RootScale::Unit => Some(family.unit),
    };
    retarget_with(b, src, map, skel, family.rest, family.root_position, scale)
}

fn retarget_with(
    b: &Bvh,
    src: &Skeleton,
    map: &[Option<usize>],
    skel: &Skeleton,
    rest: Rest,
    root_position: RootPosition,
    root_scale: Option<f32>,
) -> Result<Retargeted, String> {
    let rt = match rest {
        // Rest directions aligned per bone, but not at the root: every BVH rest frame is
        // world-aligned already, and the Daz hip sits below its thighs (aligning it flips it).
        Rest::Zero => Retarget::with_root_alignment(src, skel, map, true, false, root_scale),
        // The motion-derived rest rotations already put every mapped source joint in the
        // canonical rest frame: the corrections are their inverses, nothing to align.
        Rest::Motion => Retarget::with_root_alignment(src, skel, map, false, false, root_scale),
    }
    .map_err(|e| e.to_string())?;
    let j = skel.len();
    let mut sc = rt.scratch();
    let mut q = vec![[0.0, 0.0, 0.0, 1.0]; src.len()];
    let mut out = vec![[0.0; 4]; j];
    let mut rot = Vec::with_capacity(b.frames * j);
    let mut hips = Vec::with_capacity(b.frames);
    let root_joint = b.joints.first();
    for f in 0..b.frames {
        for (k, r) in q.iter_mut().enumerate().take(b.joints.len()) {
            *r = b.local_rotation(f, k);
        }
        let mut t = b.local_translation(f, 0);
        if let (RootPosition::AddOffset, Some(r)) = (root_position, root_joint) {
            for c in r.channels.iter().filter(|c| c.is_position()) {
                t[c.axis()] += r.offset[c.axis()];
            }
        }
        let root = rt
            .apply(&q, t, &mut sc, &mut out)
            .ok_or("retarget buffers")?;
        rot.extend_from_slice(&out);
        hips.push(root);
    }
    Ok(Retargeted {
        rotations: rot,
        hips,
        source_hip_height: hip_height(src),
        root_scale: rt.root_scale(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{bvh_skeleton, canonical_skeleton};

    const BVH: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 1 2 3\n CHANNELS 6 Xposition Yposition \
        Zposition Zrotation Xrotation Yrotation\n JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 \
        Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\n\
        Frames: 1\nFrame Time: 0.0333333\n10 20 30 0 0 0 0 0 0\n";

    #[test]
    fn root_channels_are_absolute_or_relative_to_the_offset() {
        let b = Bvh::parse(BVH).unwrap();
        let src = bvh_skeleton(&b);
        let skel = canonical_skeleton();
        let mut map = vec![None; skel.len()];
        map[0] = Some(0);
        let mut fam: JointMap =
            ron::from_str("(family: \"t\", unit: 0.5, root_scale: Unit, rest: Zero, joints: {})")
                .unwrap();
        let r = retarget_clip(&b, &src, &map, &skel, &fam).unwrap();
        assert_eq!(r.hips, vec![[5.0, 10.0, 15.0]]);
        fam.root_position = RootPosition::AddOffset;
        let r = retarget_clip(&b, &src, &map, &skel, &fam).unwrap();
        assert_eq!(r.hips, vec![[5.5, 11.0, 16.5]]);
        assert_eq!(r.root_scale, 0.5);
    }
}
