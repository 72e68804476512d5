//! The retarget math: precomputed per-joint corrections and the allocation-free `apply`.

use super::align::{AlignFrame, Alignment, aligned_rest, world_rest};
use crate::math;
use crate::skeleton::{Skeleton, forward_kinematics};
use glam::{Quat, Vec3};

/// Why a retarget cannot be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RetargetError(pub String);

impl std::fmt::Display for RetargetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot retarget: {}", self.0)
    }
}

impl std::error::Error for RetargetError {}

/// Rest height of the root above the skeleton's lowest joint (used for root scaling).
pub fn hip_height(skeleton: &Skeleton) -> f32 {
    let p = skeleton.rest_positions();
    let min = p.iter().map(|v| v[1]).fold(f32::INFINITY, f32::min);
    p[0][1] - min
}

/// A source-to-target retarget with every correction precomputed.
#[derive(Clone, Debug)]
pub struct Retarget {
    source: Skeleton,
    target: Skeleton,
    source_of: Vec<Option<usize>>,
    correction: Vec<Quat>,
    rest_local: Vec<Quat>,
    root_scale: f32,
}

/// Scratch for [`Retarget::apply`], sized by [`Retarget::scratch`].
#[derive(Clone, Debug)]
pub struct RetargetScratch {
    src_local: Vec<Quat>,
    src_pos: Vec<Vec3>,
    src_world: Vec<Quat>,
    tgt_world: Vec<Quat>,
}

impl RetargetScratch {
    /// Source joint positions of the last [`Retarget::apply`], relative to the source root,
    /// in the root's parent frame (the world orientation).
    pub(super) fn source_positions(&self) -> &[Vec3] {
        &self.src_pos
    }

    /// Source joint world rotations of the last [`Retarget::apply`].
    pub(super) fn source_rotations(&self) -> &[Quat] {
        &self.src_world
    }

    /// Target joint world rotations of the last [`Retarget::apply`].
    pub(super) fn target_rotations(&self) -> &[Quat] {
        &self.tgt_world
    }
}

impl Retarget {
    /// Build a retarget. `map[j]` names the source joint driving target joint `j` (`None`:
    /// keeps its rest local rotation). The target root must be mapped and no source joint may
    /// drive two target joints. With `align_rest` the target's rest rotations are first turned
    /// so mapped bones point like the source's rest bones (use it when the two rest poses differ
    /// in shape): a mapped joint is turned by the shortest arc that points it at its nearest
    /// mapped descendant (through unmapped intermediates) like its source joint's bone, and a
    /// joint with several mapped descendants (hips, upper chest) by the least-squares rotation
    /// of all those directions; a direction with a zero-length side is dropped. `root_scale`
    /// overrides the hip-height ratio. A joint whose children sit level with or on the other
    /// side of it (a rig's hips) is better aligned by [`with_frames`](Self::with_frames).
    pub fn new(
        source: &Skeleton,
        target: &Skeleton,
        map: &[Option<usize>],
        align_rest: bool,
        root_scale: Option<f32>,
    ) -> Result<Retarget, RetargetError> {
        Self::with_root_alignment(source, target, map, align_rest, align_rest, root_scale)
    }

    /// Like [`new`](Self::new), choosing separately whether the root is aligned. Skeletons
    /// whose rest frames share one world orientation (every BVH: rest frames are world-aligned)
    /// must not align the root: a root whose children sit on the other side of it (the Daz
    /// `hip` lies *below* its thighs, the canonical hips above theirs) would be turned upside
    /// down by the direction fit. This is the original direction fit, kept bit for bit for the
    /// training data pipeline: a direction pair with a zero-length side is dropped. Rigs use
    /// [`with_frames`](Self::with_frames).
    pub fn with_root_alignment(
        source: &Skeleton,
        target: &Skeleton,
        map: &[Option<usize>],
        align_rest: bool,
        align_root: bool,
        root_scale: Option<f32>,
    ) -> Result<Retarget, RetargetError> {
        let how = Alignment {
            root: align_root,
            robust: false,
            frames: &[],
        };
        Self::build(source, target, map, align_rest.then_some(how), root_scale)
    }

    /// Build a retarget with the rest alignment made robust (the rig path,
    /// `docs/retarget.md`, "Corrections"): every mapped joint, the root included, is aligned;
    /// a joint named by one of `frames` is aligned by mapping its target frame (up and across
    /// axes from the frame's joints) onto the same frame of the source; the others by the
    /// direction fit of [`new`](Self::new), where a zero-length bone (a joint on its parent, in
    /// either skeleton) is looked through to the next joint at a non-zero distance instead of
    /// being dropped. A frame none of whose candidates is usable falls back to the direction
    /// fit. `root_scale` overrides the hip-height ratio. [`apply`](Self::apply) is the same.
    pub fn with_frames(
        source: &Skeleton,
        target: &Skeleton,
        map: &[Option<usize>],
        frames: &[AlignFrame],
        root_scale: Option<f32>,
    ) -> Result<Retarget, RetargetError> {
        if let Some(f) = frames.iter().find(|f| {
            std::iter::once(f.joint)
                .chain(f.up.iter().copied())
                .chain(f.across.iter().flat_map(|&(l, r)| [l, r]))
                .any(|k| k >= target.len())
        }) {
            return Err(RetargetError(format!(
                "alignment frame of joint {} names a joint out of range ({} target joints)",
                f.joint,
                target.len()
            )));
        }
        let how = Alignment {
            root: true,
            robust: true,
            frames,
        };
        Self::build(source, target, map, Some(how), root_scale)
    }

    fn build(
        source: &Skeleton,
        target: &Skeleton,
        map: &[Option<usize>],
        alignment: Option<Alignment<'_>>,
        root_scale: Option<f32>,
    ) -> Result<Retarget, RetargetError> {
        source
            .validate()
            .map_err(|e| RetargetError(format!("source: {e}")))?;
        target
            .validate()
            .map_err(|e| RetargetError(format!("target: {e}")))?;
        let n = target.len();
        if map.len() != n {
            return Err(RetargetError(format!(
                "map has {} entries for {} target joints",
                map.len(),
                n
            )));
        }
        if map[0].is_none() {
            return Err(RetargetError("the target root is not mapped".into()));
        }
        for (j, m) in map.iter().enumerate() {
            if let Some(s) = *m {
                if s >= source.len() {
                    return Err(RetargetError(format!(
                        "target joint {} maps to source joint {s}, which does not exist",
                        target.names[j]
                    )));
                }
                if map[..j].contains(&Some(s)) {
                    return Err(RetargetError(format!(
                        "source joint {} drives two target joints",
                        source.names[s]
                    )));
                }
            }
        }
        let (sp, sr) = world_rest(source);
        let (tp, tr) = world_rest(target);
        // B: target rest world rotations, optionally aligned to the source's rest pose.
        let b = match &alignment {
            Some(how) => aligned_rest(source, target, map, (&sp, &tp, &tr), how),
            None => tr,
        };
        let correction = (0..n)
            .map(|j| match map[j] {
                Some(s) => (sr[s].inverse() * b[j]).normalize(),
                None => Quat::IDENTITY,
            })
            .collect();
        let rest_local = target
            .rest_rotations
            .iter()
            .map(|q| Quat::from_array(*q))
            .collect();
        let scale = match root_scale {
            Some(s) if s.is_finite() && s > 0.0 => s,
            Some(_) => return Err(RetargetError("root scale must be finite and > 0".into())),
            None => {
                let (hs, ht) = (hip_height(source), hip_height(target));
                if !(hs > 1e-6 && ht > 1e-6) {
                    return Err(RetargetError(
                        "a skeleton has no hip height (root at its lowest joint); pass a root scale"
                            .into(),
                    ));
                }
                ht / hs
            }
        };
        Ok(Retarget {
            source: source.clone(),
            target: target.clone(),
            source_of: map.to_vec(),
            correction,
            rest_local,
            root_scale: scale,
        })
    }

    /// Scratch buffers for [`apply`](Self::apply).
    pub fn scratch(&self) -> RetargetScratch {
        let (ns, nt) = (self.source.len(), self.target.len());
        RetargetScratch {
            src_local: vec![Quat::IDENTITY; ns],
            src_pos: vec![Vec3::ZERO; ns],
            src_world: vec![Quat::IDENTITY; ns],
            tgt_world: vec![Quat::IDENTITY; nt],
        }
    }

    /// The target skeleton.
    pub fn target(&self) -> &Skeleton {
        &self.target
    }

    /// The source joint driving each target joint.
    pub(super) fn source_map(&self) -> &[Option<usize>] {
        &self.source_of
    }

    /// The source skeleton.
    pub fn source(&self) -> &Skeleton {
        &self.source
    }

    /// Root translation scale (target hip height / source hip height unless overridden).
    pub fn root_scale(&self) -> f32 {
        self.root_scale
    }

    /// Transfer one pose: `src_local` (source joint count) local rotations, `src_root` the
    /// source root translation; writes target local rotations into `out_local` (target joint
    /// count) and returns the scaled root translation. Allocation-free. Slices shorter than the
    /// joint counts are a caller error: nothing is written and `None` is returned.
    pub fn apply(
        &self,
        src_local: &[[f32; 4]],
        src_root: [f32; 3],
        sc: &mut RetargetScratch,
        out_local: &mut [[f32; 4]],
    ) -> Option<[f32; 3]> {
        let (ns, nt) = (self.source.len(), self.target.len());
        if src_local.len() < ns || out_local.len() < nt || sc.tgt_world.len() != nt {
            return None;
        }
        for (l, q) in sc.src_local.iter_mut().zip(src_local) {
            *l = Quat::from_array(*q);
        }
        forward_kinematics(
            &self.source,
            &sc.src_local,
            Vec3::ZERO,
            &mut sc.src_pos,
            &mut sc.src_world,
        );
        #[allow(clippy::needless_range_loop)]
        for j in 0..nt {
            let parent = (j > 0).then(|| sc.tgt_world[self.target.parents[j] as usize]);
            let w = match self.source_of[j] {
                Some(s) => math::quat_mul(sc.src_world[s], self.correction[j]),
                None => math::quat_mul(parent.unwrap_or(Quat::IDENTITY), self.rest_local[j]),
            };
            sc.tgt_world[j] = w;
            let local = match parent {
                Some(p) => math::quat_mul(p.inverse(), w),
                None => w,
            };
            out_local[j] = math::quat_normalize(local).to_array();
        }
        Some((Vec3::from_array(src_root) * self.root_scale).to_array())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(dirs: &[[f32; 3]], rest: &[[f32; 4]]) -> Skeleton {
        let n = dirs.len();
        Skeleton {
            names: (0..n).map(|i| format!("j{i}")).collect(),
            parents: (0..n as i32).map(|i| i - 1).collect(),
            offsets: dirs.to_vec(),
            rest_rotations: rest.to_vec(),
        }
    }

    fn world_dirs(s: &Skeleton, local: &[[f32; 4]]) -> Vec<Vec3> {
        let l: Vec<Quat> = local.iter().map(|q| Quat::from_array(*q)).collect();
        let mut p = vec![Vec3::ZERO; s.len()];
        let mut r = vec![Quat::IDENTITY; s.len()];
        forward_kinematics(s, &l, Vec3::ZERO, &mut p, &mut r);
        (1..s.len())
            .map(|k| (p[k] - p[k - 1]).normalize())
            .collect()
    }

    #[test]
    fn identical_skeletons_copy_rotations() {
        let s = chain(
            &[[0.0; 3], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0.0, 0.0, 0.0, 1.0]; 3],
        );
        let r = Retarget::new(&s, &s, &[Some(0), Some(1), Some(2)], false, Some(1.0)).unwrap();
        let mut sc = r.scratch();
        let q = Quat::from_rotation_z(0.3).to_array();
        let mut out = [[0.0; 4]; 3];
        let root = r
            .apply(&[q, q, q], [1.0, 2.0, 3.0], &mut sc, &mut out)
            .unwrap();
        for o in out {
            assert!(Quat::from_array(o).dot(Quat::from_array(q)).abs() > 0.99999);
        }
        assert_eq!(root, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn differently_posed_rest_keeps_bone_directions() {
        // Source: arm along +X with identity rest; target: arm along -Y (an A/I-pose) whose
        // rest rotations are not identity. After retargeting, world bone directions agree.
        let src = chain(
            &[[0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            &[[0.0, 0.0, 0.0, 1.0]; 3],
        );
        let rz = Quat::from_rotation_z(0.4).to_array();
        let tgt = chain(
            &[[0.0; 3], [0.0, -0.7, 0.0], [0.0, -0.5, 0.0]],
            &[rz, rz, rz],
        );
        let r = Retarget::new(&src, &tgt, &[Some(0), Some(1), Some(2)], true, Some(1.0)).unwrap();
        let mut sc = r.scratch();
        let pose = [
            Quat::from_rotation_y(0.5).to_array(),
            Quat::from_rotation_z(-0.8).to_array(),
            Quat::from_rotation_x(1.1).to_array(),
        ];
        let mut out = [[0.0; 4]; 3];
        r.apply(&pose, [0.0; 3], &mut sc, &mut out).unwrap();
        let ds = world_dirs(&src, &pose);
        let dt = world_dirs(&tgt, &out);
        for (a, b) in ds.iter().zip(&dt) {
            assert!(a.angle_between(*b) < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn intermediate_target_joint_keeps_rest_and_is_compensated() {
        // Target has an extra joint (twist/spine) between mapped ones.
        let src = chain(
            &[[0.0; 3], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0.0, 0.0, 0.0, 1.0]; 3],
        );
        let extra = Quat::from_rotation_x(0.3).to_array();
        let tgt = chain(
            &[[0.0; 3], [0.0, 0.5, 0.0], [0.0, 0.5, 0.0], [0.0, 1.0, 0.0]],
            &[
                [0.0, 0.0, 0.0, 1.0],
                [0.0, 0.0, 0.0, 1.0],
                extra,
                [0.0, 0.0, 0.0, 1.0],
            ],
        );
        let r = Retarget::new(
            &src,
            &tgt,
            &[Some(0), Some(1), None, Some(2)],
            true,
            Some(1.0),
        )
        .unwrap();
        let mut sc = r.scratch();
        let pose = [
            [0.0, 0.0, 0.0, 1.0],
            Quat::from_rotation_z(0.7).to_array(),
            Quat::from_rotation_z(0.4).to_array(),
        ];
        let mut out = [[0.0; 4]; 4];
        r.apply(&pose, [0.0; 3], &mut sc, &mut out).unwrap();
        assert!(Quat::from_array(out[2]).dot(Quat::from_array(extra)).abs() > 0.99999);
        // World rotation of the last mapped joint equals the source's (times its correction).
        let l: Vec<Quat> = out.iter().map(|q| Quat::from_array(*q)).collect();
        let w = l[0] * l[1] * l[2] * l[3];
        let ws = Quat::from_array(pose[0]) * Quat::from_array(pose[1]) * Quat::from_array(pose[2]);
        assert!((w * Vec3::Y).angle_between(ws * Vec3::Y) < 0.35);
    }

    #[test]
    fn rejects_bad_maps_and_scales_root() {
        let a = chain(&[[0.0; 3], [0.0, -1.0, 0.0]], &[[0.0, 0.0, 0.0, 1.0]; 2]);
        let b = chain(&[[0.0; 3], [0.0, -2.0, 0.0]], &[[0.0, 0.0, 0.0, 1.0]; 2]);
        assert!(Retarget::new(&a, &b, &[None, Some(1)], false, None).is_err());
        assert!(Retarget::new(&a, &b, &[Some(0), Some(0)], false, None).is_err());
        assert!(Retarget::new(&a, &b, &[Some(0), Some(7)], false, None).is_err());
        assert!(Retarget::new(&a, &b, &[Some(0)], false, None).is_err());
        let r = Retarget::new(&a, &b, &[Some(0), Some(1)], false, None).unwrap();
        assert!((r.root_scale() - 2.0).abs() < 1e-6);
        let mut sc = r.scratch();
        let mut out = [[0.0; 4]; 1];
        assert!(
            r.apply(&[[0.0, 0.0, 0.0, 1.0]; 2], [0.0; 3], &mut sc, &mut out)
                .is_none()
        );
    }
    #[test]
    fn joint_with_several_children_is_aligned_by_all_of_them() {
        // A "hips" with an up child and two side children; the target's rest is the source's
        // turned by 90 degrees about Y with a non-identity rest rotation on the root.
        let src = Skeleton {
            names: ["h", "up", "l", "r"].map(String::from).to_vec(),
            parents: vec![-1, 0, 0, 0],
            offsets: vec![
                [0.0; 3],
                [0.0, 0.3, 0.0],
                [0.1, -0.1, 0.0],
                [-0.1, -0.1, 0.0],
            ],
            rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; 4],
        };
        let turn = Quat::from_rotation_y(1.2);
        let mut tgt = src.clone();
        tgt.rest_rotations[0] = turn.to_array();
        let map = [Some(0), Some(1), Some(2), Some(3)];
        let r = Retarget::new(&src, &tgt, &map, true, Some(1.0)).unwrap();
        let mut sc = r.scratch();
        let mut out = [[0.0; 4]; 4];
        let hips = Quat::from_rotation_x(0.5);
        let id = [0.0, 0.0, 0.0, 1.0];
        r.apply(&[hips.to_array(), id, id, id], [0.0; 3], &mut sc, &mut out)
            .unwrap();
        // The target hips now turn exactly like the source's (the rest turn is undone).
        let l: Vec<Quat> = out.iter().map(|q| Quat::from_array(*q)).collect();
        for k in 1..4 {
            let dt = l[0] * Vec3::from_array(tgt.offsets[k]);
            let ds = hips * Vec3::from_array(src.offsets[k]);
            assert!(dt.angle_between(ds) < 1e-4, "{k}: {dt} vs {ds}");
        }
    }

    #[test]
    fn root_alignment_can_be_disabled() {
        // A source root below its legs' roots (like the Daz hip) and a target root above them
        // (like the canonical hips): aligning the root would flip it; unaligned it copies.
        // The target's spine joint sits on the root (zero offset, as the canonical LowerBack),
        // so only the legs inform the fit.
        let mk = |leg_y: f32, up: f32| Skeleton {
            names: ["h", "up", "l", "r"].map(String::from).to_vec(),
            parents: vec![-1, 0, 0, 0],
            offsets: vec![
                [0.0; 3],
                [0.0, up, 0.0],
                [0.1, leg_y, 0.0],
                [-0.1, leg_y, 0.0],
            ],
            rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; 4],
        };
        let (src, tgt) = (mk(0.05, 0.3), mk(-0.1, 0.0));
        let map = [Some(0), Some(1), Some(2), Some(3)];
        let id = [0.0, 0.0, 0.0, 1.0];
        let mut out = [[0.0; 4]; 4];
        let r = Retarget::with_root_alignment(&src, &tgt, &map, true, false, Some(1.0)).unwrap();
        r.apply(&[id; 4], [0.0; 3], &mut r.scratch(), &mut out)
            .unwrap();
        assert!(Quat::from_array(out[0]).dot(Quat::IDENTITY).abs() > 0.99999);
        let flipped = Retarget::new(&src, &tgt, &map, true, Some(1.0)).unwrap();
        flipped
            .apply(&[id; 4], [0.0; 3], &mut flipped.scratch(), &mut out)
            .unwrap();
        assert!(Quat::from_array(out[0]).dot(Quat::IDENTITY).abs() < 0.99);
    }
}
