//! The retarget math: precomputed per-joint corrections and the allocation-free `apply`.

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

fn world_rest(s: &Skeleton) -> (Vec<Vec3>, Vec<Quat>) {
    let n = s.len();
    let local: Vec<Quat> = s
        .rest_rotations
        .iter()
        .map(|q| Quat::from_array(*q))
        .collect();
    let mut p = vec![Vec3::ZERO; n];
    let mut r = vec![Quat::IDENTITY; n];
    forward_kinematics(s, &local, Vec3::ZERO, &mut p, &mut r);
    (p, r)
}

/// Nearest mapped descendants of target joint `j`: mapped joints below `j` with no mapped joint
/// between them and `j`.
fn mapped_descendants(target: &Skeleton, map: &[Option<usize>], j: usize) -> Vec<usize> {
    (j + 1..target.len())
        .filter(|&k| {
            if map[k].is_none() {
                return false;
            }
            let mut p = target.parents[k];
            while p >= 0 {
                let pu = p as usize;
                if pu == j {
                    return true;
                }
                if map[pu].is_some() {
                    return false;
                }
                p = target.parents[pu];
            }
            false
        })
        .collect()
}

/// The child of `s` on the path down to `d` (`None` if `d` is not a proper descendant of `s`).
fn child_towards(source: &Skeleton, s: usize, d: usize) -> Option<usize> {
    let mut k = d;
    while k > 0 {
        let p = source.parents[k];
        if p < 0 {
            return None;
        }
        if p as usize == s {
            return Some(k);
        }
        k = p as usize;
    }
    None
}

/// The rotation that best turns each `from` unit vector onto its `to` unit vector (least
/// squares; Horn's quaternion method). One pair, or pairs whose vectors are all parallel, give
/// the shortest arc of the (summed) direction. `None` for no pairs.
pub(crate) fn fit_rotation(pairs: &[(Vec3, Vec3)]) -> Option<Quat> {
    let (a0, b0) = *pairs.first()?;
    let spread = |f: fn(&(Vec3, Vec3)) -> Vec3| {
        let v0 = f(&pairs[0]);
        pairs.iter().any(|p| f(p).cross(v0).length() > 1e-3)
    };
    if pairs.len() == 1 || !(spread(|p| p.0) && spread(|p| p.1)) {
        let a: Vec3 = pairs.iter().map(|p| p.0).sum();
        let b: Vec3 = pairs.iter().map(|p| p.1).sum();
        let (a, b) = (
            a.try_normalize().unwrap_or(a0),
            b.try_normalize().unwrap_or(b0),
        );
        return Some(Quat::from_rotation_arc(a, b));
    }
    // S = sum a b^T; the best rotation is the eigenvector of Horn's N(S) with the largest
    // eigenvalue.
    let mut s = [[0.0f64; 3]; 3];
    for (a, b) in pairs {
        let (a, b) = (a.as_dvec3().to_array(), b.as_dvec3().to_array());
        for (r, ar) in s.iter_mut().zip(a) {
            for (c, bc) in r.iter_mut().zip(b) {
                *c += ar * bc;
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (vals, vecs) = jacobi_eigen4(n);
    let best = (0..4).max_by(|&i, &k| vals[i].total_cmp(&vals[k]))?;
    let v = [vecs[0][best], vecs[1][best], vecs[2][best], vecs[3][best]];
    // Horn's quaternion is (w, x, y, z).
    let q = Quat::from_xyzw(v[1] as f32, v[2] as f32, v[3] as f32, v[0] as f32);
    let len = q.length();
    (len.is_finite() && len > 1e-6).then(|| q / len)
}

/// Eigen decomposition of a symmetric 4x4 matrix by cyclic Jacobi rotations: eigenvalues and
/// the eigenvectors as the columns of the second result.
fn jacobi_eigen4(mut a: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    let mut v = [[0.0f64; 4]; 4];
    for (i, r) in v.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    for _sweep in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|p| (p + 1..4).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        if off < 1e-24 {
            break;
        }
        for p in 0..4 {
            for q in p + 1..4 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (rp, rq) = (a[p], a[q]);
                for k in 0..4 {
                    a[p][k] = c * rp[k] - s * rq[k];
                    a[q][k] = s * rp[k] + c * rq[k];
                }
                for r in v.iter_mut() {
                    let (vp, vq) = (r[p], r[q]);
                    r[p] = c * vp - s * vq;
                    r[q] = s * vp + c * vq;
                }
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2], a[3][3]], v)
}

impl Retarget {
    /// Build a retarget. `map[j]` names the source joint driving target joint `j` (`None`:
    /// keeps its rest local rotation). The target root must be mapped and no source joint may
    /// drive two target joints. With `align_rest` the target's rest rotations are first turned
    /// so mapped bones point like the source's rest bones (use it when the two rest poses differ
    /// in shape): a mapped joint is turned by the shortest arc that points it at its nearest
    /// mapped descendant (through unmapped intermediates) like its source joint's bone, and a
    /// joint with several mapped descendants (hips, upper chest) by the least-squares rotation
    /// of all those directions. `root_scale` overrides the hip-height ratio.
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
    /// down by the direction fit.
    pub fn with_root_alignment(
        source: &Skeleton,
        target: &Skeleton,
        map: &[Option<usize>],
        align_rest: bool,
        align_root: bool,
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
        // B: target rest world rotations, optionally aligned to the source's bone directions.
        let mut b = tr.clone();
        if align_rest {
            for j in usize::from(!align_root)..n {
                let Some(s) = map[j] else { continue };
                // Pairs (target rest direction, source rest direction) to every nearest mapped
                // descendant (unmapped intermediates such as twist or extra spine bones keep
                // their rest local rotation, so the vector to that descendant is fixed in j's
                // frame). The source direction is s's own bone: towards its child on the way
                // to the descendant's source joint, because only s's world rotation drives j.
                let pairs: Vec<(Vec3, Vec3)> = mapped_descendants(target, map, j)
                    .into_iter()
                    .filter_map(|k| {
                        let sk = map[k]?;
                        let c = child_towards(source, s, sk).unwrap_or(sk);
                        let (dt, ds) = (tp[k] - tp[j], sp[c] - sp[s]);
                        (dt.length() > 1e-6 && ds.length() > 1e-6)
                            .then(|| (dt.normalize(), ds.normalize()))
                    })
                    .collect();
                if let Some(q) = fit_rotation(&pairs) {
                    b[j] = (q * tr[j]).normalize();
                }
            }
        }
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
                Some(s) => sc.src_world[s] * self.correction[j],
                None => parent.unwrap_or(Quat::IDENTITY) * self.rest_local[j],
            };
            sc.tgt_world[j] = w;
            let local = match parent {
                Some(p) => p.inverse() * w,
                None => w,
            };
            out_local[j] = local.normalize().to_array();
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
    fn fit_rotation_recovers_a_rotation_from_two_directions() {
        let q = Quat::from_euler(glam::EulerRot::YXZ, 0.7, -0.4, 1.9);
        let from = [Vec3::Y, Vec3::new(1.0, -0.5, 0.2).normalize(), -Vec3::X];
        let pairs: Vec<(Vec3, Vec3)> = from.iter().map(|&a| (a, q * a)).collect();
        let fit = fit_rotation(&pairs).unwrap();
        assert!(fit.dot(q).abs() > 0.99999, "{fit} vs {q}");
        let fit2 = fit_rotation(&pairs[..2]).unwrap();
        assert!(fit2.dot(q).abs() > 0.99999);
        // One pair or parallel pairs: the shortest arc.
        let one = fit_rotation(&[(Vec3::X, Vec3::Y), (Vec3::X, Vec3::Y)]).unwrap();
        assert!((one * Vec3::X - Vec3::Y).length() < 1e-5);
        assert!(fit_rotation(&[]).is_none());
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
