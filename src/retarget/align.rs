//! Rest-pose alignment: the target's rest world rotations turned so that its bones point like
//! the source's rest bones (docs/retarget.md, "Corrections"), computed once when a
//! [`Retarget`](super::Retarget) is built.
//!
//! Two kinds of joint alignment:
//!
//! * **Direction fit** (every other mapped joint): the rotation that points the joint at its nearest
//!   mapped descendants like its source joint's bone (shortest arc for one, least squares for
//!   several, [`fit_rotation`]).
//! * **Frame** ([`AlignFrame`], the hips and the joint carrying the arms of a rig): an
//!   orthonormal frame built from an *across* axis (left minus right: the thighs, the
//!   shoulders) and an *up* axis (towards a joint up the chain: the neck), in both skeletons;
//!   the rotation maps the target's frame onto the source's. A direction fit of a joint whose
//!   children sit on the other side of it (thighs level with or above the pelvis joint) or
//!   whose one central child is at zero distance (the CMU `LowerBack` on the hips) is ill
//!   posed; the frame is not.
//!
//! In the robust mode (rigs) zero-length segments never break the alignment: a source bone is
//! taken to the first joint along it at a non-zero distance, and a pair whose source or target
//! vector is still zero is replaced by pairs to the next mapped joints below.

use crate::skeleton::Skeleton;
use glam::{Mat3, Quat, Vec3};

/// A robust rest frame for one target joint: its rest alignment maps the target's frame onto
/// the source's, both built from the same mapped joints (each target joint given here must be
/// mapped; its source joint gives the source frame). Used for joints whose bone directions
/// alone are ill posed, like a rig's hips (the thighs may sit level with or above the pelvis
/// joint, the first spine joint at or below it).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AlignFrame {
    /// The target joint to align.
    pub joint: usize,
    /// Target joints giving the *up* axis (the direction from `joint` to them), in order of
    /// preference: the first that is mapped and at a non-zero distance from `joint` in both
    /// rest poses is used (e.g. for the hips: neck, head, upper chest, chest, spine).
    pub up: Vec<usize>,
    /// Target joint pairs giving the *across* axis (left minus right), in order of preference:
    /// the first pair that is mapped and apart in both rest poses is used (e.g. the upper legs;
    /// for the chest the shoulders, then the upper arms).
    pub across: Vec<(usize, usize)>,
    /// Whether the up axis is the joint's own bone (a chest: towards the next mapped joint up
    /// the chain). `true`: on the source side it is the source joint's own bone towards the
    /// candidate's source joint (through zero-length segments), as in the direction fit, and it
    /// is kept exactly, the across axis made orthogonal to it (the bone then points like the
    /// source's). `false` (the hips, whose source bones up the chain start at zero length):
    /// it is the line to the candidate's source joint, and the across axis is kept exactly
    /// (the thighs sit on the pelvis; the up line comes from the spine above it).
    pub up_is_bone: bool,
}

/// How [`aligned_rest`] aligns.
pub(crate) struct Alignment<'a> {
    /// Align the target root too.
    pub root: bool,
    /// Look through zero-length segments and use `frames` (the rig path); `false` is the
    /// original direction fit, kept bit for bit for the training data pipeline.
    pub robust: bool,
    /// Frames for the joints they name (robust mode only); other joints use the direction fit,
    /// and so does a frame joint when no candidate of its frame is usable.
    pub frames: &'a [AlignFrame],
}

/// Rest positions and world rotations of a skeleton (FK of its rest rotations).
pub(crate) fn world_rest(s: &Skeleton) -> (Vec<Vec3>, Vec<Quat>) {
    let n = s.len();
    let local: Vec<Quat> = s
        .rest_rotations
        .iter()
        .map(|q| Quat::from_array(*q))
        .collect();
    let mut p = vec![Vec3::ZERO; n];
    let mut r = vec![Quat::IDENTITY; n];
    crate::skeleton::forward_kinematics(s, &local, Vec3::ZERO, &mut p, &mut r);
    (p, r)
}

/// The target rest world rotations aligned to the source's rest pose (`B'`): `tp`, `tr` are the
/// target's rest positions and world rotations, `sp` the source's rest positions.
pub(crate) fn aligned_rest(
    source: &Skeleton,
    target: &Skeleton,
    map: &[Option<usize>],
    (sp, tp, tr): (&[Vec3], &[Vec3], &[Quat]),
    how: &Alignment<'_>,
) -> Vec<Quat> {
    let mut b = tr.to_vec();
    let geo = Geometry {
        source,
        target,
        map,
        sp,
        tp,
        eps_s: length_eps(sp),
        eps_t: length_eps(tp),
    };
    for j in usize::from(!how.root)..target.len() {
        let Some(s) = map[j] else { continue };
        let q = if how.robust {
            how.frames
                .iter()
                .find(|f| f.joint == j)
                .and_then(|f| geo.frame_rotation(f))
                .or_else(|| fit_rotation(&geo.robust_pairs(j, s)))
        } else {
            fit_rotation(&legacy_pairs(&geo, j, s))
        };
        if let Some(q) = q {
            b[j] = (q * tr[j]).normalize();
        }
    }
    b
}

/// A length below which a segment counts as zero: 1e-4 of the skeleton's extent from its root
/// (about 0.1 mm on a human), at least 1e-6 (scene units).
fn length_eps(p: &[Vec3]) -> f32 {
    let extent = p
        .iter()
        .map(|v| (*v - p[0]).length())
        .fold(0.0f32, f32::max);
    (extent * 1e-4).max(1e-6)
}

/// Both skeletons' rest geometry and the map, for the pair and frame builders.
struct Geometry<'a> {
    source: &'a Skeleton,
    target: &'a Skeleton,
    map: &'a [Option<usize>],
    sp: &'a [Vec3],
    tp: &'a [Vec3],
    eps_s: f32,
    eps_t: f32,
}

impl Geometry<'_> {
    /// Source vector of `s`'s bone towards `d`: to the first joint on the way down to `d`
    /// that is at a non-zero distance from `s` (its own bone, looking through zero-length
    /// segments); `None` when every joint on the way coincides with `s`.
    fn source_bone(&self, s: usize, d: usize) -> Option<Vec3> {
        let mut c = child_towards(self.source, s, d).unwrap_or(d);
        loop {
            let v = self.sp[c] - self.sp[s];
            if v.length() > self.eps_s {
                return Some(v);
            }
            if c == d {
                return None;
            }
            c = child_towards(self.source, c, d)?;
        }
    }

    /// Direction pairs (target rest, source rest) of mapped target joint `j` (source `s`): one
    /// per nearest mapped descendant `k` (target: the vector to `k`; source: `s`'s bone towards
    /// `k`'s source joint). A pair with a zero vector on either side is replaced by pairs to
    /// the nearest mapped descendants of `k` (vectors between the mapped joints themselves),
    /// recursively.
    fn robust_pairs(&self, j: usize, s: usize) -> Vec<(Vec3, Vec3)> {
        let mut pairs = Vec::new();
        for k in mapped_descendants(self.target, self.map, j) {
            let Some(sk) = self.map[k] else { continue };
            let dt = self.tp[k] - self.tp[j];
            match self.source_bone(s, sk) {
                Some(ds) if dt.length() > self.eps_t => {
                    pairs.push((dt.normalize(), ds.normalize()));
                }
                _ => self.look_through(j, s, k, &mut pairs),
            }
        }
        pairs
    }

    /// Pairs from `j` (source `s`) to the nearest mapped descendants of `k`, looking further
    /// down where those coincide with `j` or `s` too.
    fn look_through(&self, j: usize, s: usize, k: usize, pairs: &mut Vec<(Vec3, Vec3)>) {
        for k2 in mapped_descendants(self.target, self.map, k) {
            let Some(sk2) = self.map[k2] else { continue };
            let (dt, ds) = (self.tp[k2] - self.tp[j], self.sp[sk2] - self.sp[s]);
            if dt.length() > self.eps_t && ds.length() > self.eps_s {
                pairs.push((dt.normalize(), ds.normalize()));
            } else {
                self.look_through(j, s, k2, pairs);
            }
        }
    }

    /// The rotation taking `f`'s target frame onto its source frame, `None` when no candidate
    /// pair of axes is usable in both skeletons (or up and across are nearly parallel).
    fn frame_rotation(&self, f: &AlignFrame) -> Option<Quat> {
        let j = f.joint;
        let s = self.map.get(j).copied().flatten()?;
        let src = |k: usize| self.map.get(k).copied().flatten();
        let up = f.up.iter().find_map(|&k| {
            let sk = src(k)?;
            let t = self.tp[k] - self.tp[j];
            let v = if f.up_is_bone {
                self.source_bone(s, sk)?
            } else {
                self.sp[sk] - self.sp[s]
            };
            (t.length() > self.eps_t && v.length() > self.eps_s).then_some((t, v))
        })?;
        let across = f.across.iter().find_map(|&(l, r)| {
            let (sl, sr) = (src(l)?, src(r)?);
            let (t, v) = (self.tp[l] - self.tp[r], self.sp[sl] - self.sp[sr]);
            (t.length() > self.eps_t && v.length() > self.eps_s).then_some((t, v))
        })?;
        let ft = frame(across.0, up.0, f.up_is_bone)?;
        let fs = frame(across.1, up.1, f.up_is_bone)?;
        let q = Quat::from_mat3(&(fs * ft.transpose()));
        let len = q.length();
        (len.is_finite() && len > 1e-6).then(|| q / len)
    }
}

/// An orthonormal frame with columns (across, up, forward): the kept axis (`up` when
/// `keep_up`, else `across`) as given, the other made orthogonal to it. `None` when they are
/// (nearly, within about 11 degrees) parallel.
fn frame(across: Vec3, up: Vec3, keep_up: bool) -> Option<Mat3> {
    let (a, u) = (across.try_normalize()?, up.try_normalize()?);
    let (kept, other) = if keep_up { (u, a) } else { (a, u) };
    let o = other - kept * other.dot(kept);
    if o.length() < 0.2 {
        return None;
    }
    let o = o.normalize();
    let (x, y) = if keep_up { (o, kept) } else { (kept, o) };
    Some(Mat3::from_cols(x, y, x.cross(y)))
}

/// The original pairs (kept bit for bit for the training pipeline's BVH retargeting): one per
/// nearest mapped descendant, the source direction `s`'s own bone; a pair with a zero-length
/// vector is dropped.
fn legacy_pairs(g: &Geometry<'_>, j: usize, s: usize) -> Vec<(Vec3, Vec3)> {
    // Pairs (target rest direction, source rest direction) to every nearest mapped descendant
    // (unmapped intermediates such as twist or extra spine bones keep their rest local
    // rotation, so the vector to that descendant is fixed in j's frame). The source direction
    // is s's own bone: towards its child on the way to the descendant's source joint, because
    // only s's world rotation drives j.
    mapped_descendants(g.target, g.map, j)
        .into_iter()
        .filter_map(|k| {
            let sk = g.map[k]?;
            let c = child_towards(g.source, s, sk).unwrap_or(sk);
            let (dt, ds) = (g.tp[k] - g.tp[j], g.sp[c] - g.sp[s]);
            (dt.length() > 1e-6 && ds.length() > 1e-6).then(|| (dt.normalize(), ds.normalize()))
        })
        .collect()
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
        return Some(crate::math::rotation_arc(a, b));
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

#[cfg(test)]
mod tests {
    use super::*;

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

    /// A hips with a spine child and two thighs: `spine` its offset, `thigh_y` the thighs'
    /// height relative to the hips joint.
    fn pelvis(spine: [f32; 3], thigh_y: f32) -> Skeleton {
        Skeleton {
            names: ["h", "spine", "neck", "l", "r"].map(String::from).to_vec(),
            parents: vec![-1, 0, 1, 0, 0],
            offsets: vec![
                [0.0; 3],
                spine,
                [0.0, 0.4, 0.0],
                [0.1, thigh_y, 0.0],
                [-0.1, thigh_y, 0.0],
            ],
            rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; 5],
        }
    }

    fn hips_alignment(src: &Skeleton, tgt: &Skeleton, frames: &[AlignFrame], robust: bool) -> Quat {
        let map: Vec<Option<usize>> = (0..5).map(Some).collect();
        let (sp, _) = world_rest(src);
        let (tp, tr) = world_rest(tgt);
        let how = Alignment {
            root: true,
            robust,
            frames,
        };
        aligned_rest(src, tgt, &map, (&sp, &tp, &tr), &how)[0]
    }

    #[test]
    fn the_hips_frame_ignores_where_the_thighs_and_the_first_spine_joint_sit() {
        // The source: a spine joint on the hips (zero length), thighs below. The targets:
        // thighs level with and above the pelvis joint, the first spine joint below it; all
        // the same pelvis, so the alignment must stay the identity.
        let src = pelvis([0.0; 3], -0.1);
        let frames = [AlignFrame {
            joint: 0,
            up: vec![2, 1],
            across: vec![(3, 4)],
            up_is_bone: false,
        }];
        for (spine, thigh_y) in [
            ([0.0, 0.1, 0.0], 0.0),
            ([0.0, 0.1, 0.0], 0.08),
            ([0.0, -0.05, 0.0], -0.1),
            ([0.0; 3], 0.05),
        ] {
            let tgt = pelvis(spine, thigh_y);
            let q = hips_alignment(&src, &tgt, &frames, true);
            assert!(
                q.dot(Quat::IDENTITY).abs() > 0.99999,
                "{spine:?} {thigh_y}: {q}"
            );
            // The original fit (the thighs alone) turns the thighs-above case upside down.
            if thigh_y > 0.05 {
                let q = hips_alignment(&src, &tgt, &frames, false);
                assert!(q.angle_between(Quat::IDENTITY) > 1.0, "{q}");
            }
        }
        // A target turned as a whole (its hips' rest rotation) comes back to the source's frame.
        let turn = Quat::from_rotation_y(2.5) * Quat::from_rotation_x(0.3);
        let mut tgt = pelvis([0.0, -0.05, 0.0], 0.08);
        tgt.rest_rotations[0] = turn.to_array();
        let b = hips_alignment(&src, &tgt, &frames, true);
        assert!(b.dot(Quat::IDENTITY).abs() > 0.99999, "{b}");
    }

    #[test]
    fn the_kept_axis_matches_exactly() {
        // A chest with a neck and two upper arms; the source's shoulder line is tilted by
        // about 7 degrees, the target's is level. Keeping up, the neck direction matches
        // exactly; keeping across, the shoulder line does.
        let chest = |ry: f32| Skeleton {
            names: ["c", "n", "l", "r"].map(String::from).to_vec(),
            parents: vec![-1, 0, 0, 0],
            offsets: vec![[0.0; 3], [0.0, 0.1, 0.0], [0.2, 0.05, 0.0], [-0.2, ry, 0.0]],
            rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; 4],
        };
        let (src, tgt) = (chest(0.0), chest(0.05));
        let map: Vec<Option<usize>> = (0..4).map(Some).collect();
        let (sp, _) = world_rest(&src);
        let (tp, tr) = world_rest(&tgt);
        for keep_up in [true, false] {
            let frames = [AlignFrame {
                joint: 0,
                up: vec![1],
                across: vec![(2, 3)],
                up_is_bone: keep_up,
            }];
            let how = Alignment {
                root: true,
                robust: true,
                frames: &frames,
            };
            let q = aligned_rest(&src, &tgt, &map, (&sp, &tp, &tr), &how)[0];
            let up = (q * (tp[1] - tp[0])).angle_between(sp[1] - sp[0]);
            let across = (q * (tp[2] - tp[3])).angle_between(sp[2] - sp[3]);
            let (kept, other) = if keep_up { (up, across) } else { (across, up) };
            assert!(kept < 1e-5 && other > 0.1, "{keep_up}: {kept} {other}");
        }
    }

    #[test]
    fn zero_length_segments_are_looked_through() {
        // A chain hips - spine - chest - neck where the target's spine sits on the hips and the
        // source's chest on its spine; the target is the source bent by 0.5 rad at rest.
        let chain = |offsets: [[f32; 3]; 4]| Skeleton {
            names: ["h", "s", "c", "n"].map(String::from).to_vec(),
            parents: vec![-1, 0, 1, 2],
            offsets: offsets.to_vec(),
            rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; 4],
        };
        let src = chain([[0.0; 3], [0.0, 0.1, 0.0], [0.0; 3], [0.0, 0.2, 0.0]]);
        let r = Quat::from_rotation_z(0.5);
        let tgt = chain([
            [0.0; 3],
            [0.0; 3],
            (r * Vec3::new(0.0, 0.1, 0.0)).to_array(),
            (r * Vec3::new(0.0, 0.2, 0.0)).to_array(),
        ]);
        let map: Vec<Option<usize>> = (0..4).map(Some).collect();
        let (sp, _) = world_rest(&src);
        let (tp, tr) = world_rest(&tgt);
        let how = |robust| Alignment {
            root: true,
            robust,
            frames: &[],
        };
        let b = aligned_rest(&src, &tgt, &map, (&sp, &tp, &tr), &how(true));
        // Hips (through the target's zero-length spine) and chest (through the source's
        // zero-length chest) are turned back by 0.5 rad; so is the spine.
        for (j, q) in b.iter().enumerate().take(3) {
            assert!(
                (q.angle_between(Quat::IDENTITY) - 0.5).abs() < 1e-4,
                "{j}: {q}"
            );
        }
        // The original fit drops both pairs and leaves hips and spine unaligned.
        let old = aligned_rest(&src, &tgt, &map, (&sp, &tp, &tr), &how(false));
        assert!(old[0].angle_between(Quat::IDENTITY) < 1e-6);
        assert!(old[1].angle_between(Quat::IDENTITY) < 1e-6);
    }
}
