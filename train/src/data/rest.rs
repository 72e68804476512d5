//! Source rest poses derived from the motion itself ([`Rest::Motion`](super::Rest::Motion)).
//!
//! The retarget (`docs/retarget.md`) gives canonical joint `j`, driven by source joint `s`, the
//! world rotation `W'_j = W_s C_j` with a constant correction `C_j` (canonical local frame ->
//! source local frame). For a BVH whose zero pose is a world-aligned T-pose, `C_j` comes from
//! the zero pose. When the zero pose is not an anatomical pose (offsets in joint-local frames,
//! e.g. MotionBuilder exports), `C_j` is derived here from the forward kinematics of the
//! motion, which is correct whatever the joint frames:
//!
//! 1. **Directions.** For each mapped canonical joint, pairs (canonical rest direction to a
//!    nearest mapped descendant, in j's rest frame; the mean over all frames of the source
//!    direction to the corresponding source joint, in s's local frame). Zero-length canonical
//!    bones (LowerBack on the hips) are looked through; when all of a joint's nearest
//!    descendants lie in one direction (Spine1's neck and collars start at one point) the next
//!    level (head, upper arms) is added. Pairs spread over more than 10 degrees on both sides fix
//!    `C_j` completely (least squares, Horn's method): the hips, the upper chest.
//! 2. **Twist.** A joint with one direction (a limb or spine segment) gets the shortest arc
//!    between its two directions, then the twist about its bone that makes the mean twist of its
//!    retargeted local rotation (relative to the already corrected parent) zero over the frames:
//!    on average, a segment is not turned about its own axis relative to its parent, as in the
//!    canonical T-pose (on the reference family `cmu` the mean twists of the spine, neck, collar
//!    and toe joints are within a few degrees of zero; those of the hands scatter by +-20 degrees
//!    between subjects, around zero). A canonical leaf (hand, toe) takes its rest direction
//!    (the hands continue the forearm, the toes point flat forward) against the direction to
//!    its source children; a joint without any direction (an End Site) is given the correction
//!    that makes its mean local rotation the identity.
//! 3. **Hinges.** Elbows, knees and ankles add their hinge axis to both adjacent segments'
//!    pairs (the normal of the plane of the three joints, in each segment's frame, weighted by
//!    the bend), so upper arms, forearms, thighs, shins and feet get fully fixed by least squares
//!    instead of by the twist prior. The canonical axes are the reference family's conventions.
//!
//! Joints are processed parents first, so each twist is measured against corrected parents.
//! The result is returned as the source skeleton with rest rotations whose world rotations are
//! `B_j C_j^-1` (`B_j` the canonical rest world rotation), so the runtime's [`Retarget`] built
//! without alignment applies exactly `C_j`, and the source hip height (root scale) is that of
//! the derived rest pose.
//!
//! [`Retarget`]: dfn::retarget::Retarget

use dfn::skeleton::{Skeleton, forward_kinematics};
use dfn_io::bvh::Bvh;
use glam::{DVec3, Quat, Vec3};

/// Sine of the smallest angle between two directions for them to count as spread (10 degrees).
const SPREAD: f32 = 0.17;

/// The hinges of the canonical skeleton: (upper joint, lower joint, end joint, the direction the
/// lower segment bends towards in the canonical rest pose). The hinge axis `upper bone x bend`
/// is a direction of both segments' frames that the motion shows (the normal of the plane the
/// three joints span, weighted by how much the hinge bends), so it fixes the twist of limbs.
/// The bend directions are the conventions of the reference family `cmu` (its Zero-rest
/// retarget defines the canonical joint frames), measured on its clips: for every subject the
/// mean elbow and knee axes in both segments' canonical frames, and the ankle axis in the
/// foot's, are within 2 degrees of these (`train/tests/data_families.rs` checks that this rest
/// reproduces the cmu family's own retarget). Knees bend
/// backward, ankles lift the foot forward, and elbows bend forward and 30 degrees up (the CMU
/// T-pose's upper arms are turned about their axis by that much).
const HINGES: [(&str, &str, &str, [f32; 3]); 6] = [
    (
        "LeftArm",
        "LeftForeArm",
        "LeftHand",
        [0.0, 0.5, 0.866_025_4],
    ),
    (
        "RightArm",
        "RightForeArm",
        "RightHand",
        [0.0, 0.5, 0.866_025_4],
    ),
    ("LeftUpLeg", "LeftLeg", "LeftFoot", [0.0, 0.0, -1.0]),
    ("RightUpLeg", "RightLeg", "RightFoot", [0.0, 0.0, -1.0]),
    ("LeftLeg", "LeftFoot", "LeftToeBase", [0.0, 0.0, 1.0]),
    ("RightLeg", "RightFoot", "RightToeBase", [0.0, 0.0, 1.0]),
];

/// Rest directions of canonical leaf segments that do not continue their parent bone, in the
/// reference family's convention: the CMU toes point flat forward (their End Sites) while the
/// foot bone points down to the toe joint. Other leaves (the hands) continue their parent bone.
const LEAF_DIRS: [(&str, [f32; 3]); 2] = [
    ("LeftToeBase", [0.0, 0.0, 1.0]),
    ("RightToeBase", [0.0, 0.0, 1.0]),
];

/// How [`motion_rest`] obtained one canonical joint's correction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RestFit {
    /// The canonical joint is not mapped.
    Unmapped,
    /// Least squares over this many spread directions (bones and hinge axes).
    Directions(usize),
    /// Shortest arc of one direction, then the zero-mean twist (degrees of twist applied).
    Twist(f32),
    /// No direction: the mean local rotation is made the identity.
    MeanLocal,
}

/// A rest pose derived from motion.
#[derive(Clone, Debug)]
pub struct MotionRest {
    /// The source skeleton with the derived rest rotations.
    pub skeleton: Skeleton,
    /// Per canonical joint: the correction `C_j` (identity when unmapped).
    pub corrections: Vec<Quat>,
    /// Per canonical joint: how the correction was obtained.
    pub fits: Vec<RestFit>,
    /// Frames the derivation used.
    pub frames: usize,
}

/// The least-squares rotation `R` with `R a ≈ b` over unit-vector pairs `(a, b)` (Horn's
/// quaternion method, the top eigenvector found by power iteration).
pub fn fit_rotation(pairs: &[(Vec3, Vec3)]) -> Quat {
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
    let mut n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    // The eigenvalues of N lie in [-n, n] for n unit pairs: shifting by n makes the wanted
    // (largest) one the largest in magnitude.
    for (i, r) in n.iter_mut().enumerate() {
        r[i] += pairs.len() as f64;
    }
    // Start from the shortest arc of the summed directions (w, x, y, z).
    let a: Vec3 = pairs.iter().map(|p| p.0).sum();
    let b: Vec3 = pairs.iter().map(|p| p.1).sum();
    let q0 = Quat::from_rotation_arc(a.normalize_or(Vec3::X), b.normalize_or(Vec3::X));
    let mut v = [q0.w as f64, q0.x as f64, q0.y as f64, q0.z as f64];
    for _ in 0..2000 {
        let mut w = [0.0f64; 4];
        for (wi, r) in w.iter_mut().zip(&n) {
            *wi = r.iter().zip(&v).map(|(x, y)| x * y).sum();
        }
        let len = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(len.is_finite() && len > 0.0) {
            break;
        }
        v = w.map(|x| x / len);
    }
    Quat::from_xyzw(v[1] as f32, v[2] as f32, v[3] as f32, v[0] as f32).normalize()
}

/// Twist angle (radians) of `q` about the unit axis `e` (swing-twist, twist applied first).
fn twist_angle(q: Quat, e: Vec3) -> f32 {
    2.0 * e.dot(Vec3::new(q.x, q.y, q.z)).atan2(q.w)
}

/// Nearest mapped descendants of canonical joint `j` at a non-zero rest distance from it:
/// unmapped joints and mapped joints on top of `j` are looked through.
fn targets(canon: &Skeleton, map: &[Option<usize>], tp: &[Vec3], j: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack: Vec<usize> = (0..canon.len())
        .filter(|&k| canon.parents[k] == j as i32)
        .collect();
    while let Some(c) = stack.pop() {
        if map[c].is_some() && (tp[c] - tp[j]).length() > 1e-6 {
            out.push(c);
        } else {
            stack.extend((0..canon.len()).filter(|&k| canon.parents[k] == c as i32));
        }
    }
    out.sort_unstable();
    out
}

/// Whether some two of `dirs` are more than 10 degrees apart.
fn spread(dirs: impl Iterator<Item = Vec3> + Clone) -> bool {
    dirs.clone()
        .any(|a| dirs.clone().any(|b| a.cross(b).length() > SPREAD))
}

/// Derive the rest pose of the source skeleton `src` (a [`bvh_skeleton`](super::bvh_skeleton))
/// from the motion of `clips` (all on the hierarchy `src`), for retargeting onto `canon` with
/// `map` (canonical joint -> source joint). See the module documentation.
pub fn motion_rest(
    src: &Skeleton,
    map: &[Option<usize>],
    canon: &Skeleton,
    clips: &[&Bvh],
) -> Result<MotionRest, String> {
    let (ns, nt) = (src.len(), canon.len());
    if map.len() != nt {
        return Err(format!(
            "map has {} entries for {nt} canonical joints",
            map.len()
        ));
    }
    if map.iter().flatten().any(|&s| s >= ns) {
        return Err("map names a joint the source skeleton does not have".into());
    }
    // Source forward kinematics of every frame (root at the origin).
    let (mut ws, mut ps) = (Vec::new(), Vec::new());
    let mut local = vec![Quat::IDENTITY; ns];
    let (mut p, mut r) = (vec![Vec3::ZERO; ns], vec![Quat::IDENTITY; ns]);
    for b in clips {
        for f in 0..b.frames {
            for (k, l) in local.iter_mut().enumerate() {
                *l = if k < b.joints.len() {
                    Quat::from_array(b.local_rotation(f, k))
                } else {
                    Quat::IDENTITY
                };
            }
            forward_kinematics(src, &local, Vec3::ZERO, &mut p, &mut r);
            ws.extend_from_slice(&r);
            ps.extend_from_slice(&p);
        }
    }
    let nf = ws.len() / ns.max(1);
    if nf == 0 {
        return Err("no frames to derive a rest pose from".into());
    }
    // Mean direction from source joint `a` to `b` in a's local frame.
    let mean_dir = |a: usize, b: usize| -> Option<Vec3> {
        let mut acc = DVec3::ZERO;
        for f in 0..nf {
            let d = ws[f * ns + a].inverse() * (ps[f * ns + b] - ps[f * ns + a]);
            acc += d.normalize_or_zero().as_dvec3();
        }
        acc.try_normalize().map(|v| v.as_vec3())
    };
    let tl: Vec<Quat> = canon
        .rest_rotations
        .iter()
        .map(|q| Quat::from_array(*q))
        .collect();
    let (mut tp, mut tr) = (vec![Vec3::ZERO; nt], vec![Quat::IDENTITY; nt]);
    forward_kinematics(canon, &tl, Vec3::ZERO, &mut tp, &mut tr);
    let mut corr = vec![Quat::IDENTITY; nt];
    let mut fits = vec![RestFit::Unmapped; nt];
    // Retargeted world rotations, frame-major, filled joint by joint.
    let mut wt = vec![Quat::IDENTITY; nf * nt];
    for j in 0..nt {
        let parent = (canon.parents[j] >= 0).then(|| canon.parents[j] as usize);
        let pw = |wt: &[Quat], f: usize| parent.map(|p| wt[f * nt + p]).unwrap_or(Quat::IDENTITY);
        let Some(s) = map[j] else {
            for f in 0..nf {
                wt[f * nt + j] = pw(&wt, f) * tl[j];
            }
            continue;
        };
        let canon_dir = |k: usize| (tr[j].inverse() * (tp[k] - tp[j])).try_normalize();
        let mut tg = targets(canon, map, &tp, j);
        if tg.len() >= 2 && !spread(tg.iter().filter_map(|&k| canon_dir(k))) {
            let next: Vec<usize> = tg
                .iter()
                .flat_map(|&k| targets(canon, map, &tp, k))
                .collect();
            tg.extend(next);
        }
        let mut pairs: Vec<(Vec3, Vec3)> = tg
            .iter()
            .filter_map(|&k| Some((canon_dir(k)?, mean_dir(s, map[k]?)?)))
            .collect();
        // Hinge axes through this joint's segment.
        for (a, b, c, bend) in HINGES {
            let idx = |n: &str| canon.joint_index(n);
            let (Some(a), Some(b), Some(c)) = (idx(a), idx(b), idx(c)) else {
                continue;
            };
            if j != a && j != b {
                continue;
            }
            let (Some(sa), Some(sb), Some(sc)) = (map[a], map[b], map[c]) else {
                continue;
            };
            let nc =
                (tr[j].inverse() * (tp[b] - tp[a]).cross(Vec3::from_array(bend))).try_normalize();
            let mut acc = DVec3::ZERO;
            for f in 0..nf {
                let (pa, pb, pc) = (ps[f * ns + sa], ps[f * ns + sb], ps[f * ns + sc]);
                acc += (ws[f * ns + s].inverse() * (pb - pa).cross(pc - pb)).as_dvec3();
            }
            if let (Some(nc), Some(ns_)) = (nc, acc.try_normalize()) {
                pairs.push((nc, ns_.as_vec3()));
            }
        }
        let (c, fit) = if spread(pairs.iter().map(|p| p.0)) && spread(pairs.iter().map(|p| p.1)) {
            (fit_rotation(&pairs), RestFit::Directions(pairs.len()))
        } else {
            // One direction: the bone's own, or for a canonical leaf its parent bone's
            // canonical direction against the source joint's direction to its children.
            let one = if pairs.is_empty() {
                let e = match LEAF_DIRS.iter().find(|l| canon.names[j] == l.0) {
                    Some(l) => Some(Vec3::from_array(l.1)),
                    None => {
                        parent.and_then(|p| (tr[j].inverse() * (tp[j] - tp[p])).try_normalize())
                    }
                };
                let kids: Vec<usize> = (0..ns).filter(|&k| src.parents[k] == s as i32).collect();
                let u: Vec3 = kids.iter().filter_map(|&k| mean_dir(s, k)).sum();
                e.zip(u.try_normalize())
            } else {
                let e: Vec3 = pairs.iter().map(|p| p.0).sum();
                let u: Vec3 = pairs.iter().map(|p| p.1).sum();
                e.try_normalize().zip(u.try_normalize())
            };
            match one {
                Some((e, u)) => {
                    let c0 = Quat::from_rotation_arc(e, u);
                    let (mut sn, mut cs) = (0.0f64, 0.0f64);
                    for f in 0..nf {
                        let m = pw(&wt, f).inverse() * ws[f * ns + s] * c0;
                        let a = twist_angle(m, e) as f64;
                        sn += a.sin();
                        cs += a.cos();
                    }
                    let th = sn.atan2(cs) as f32;
                    (
                        (c0 * Quat::from_axis_angle(e, -th)).normalize(),
                        RestFit::Twist(th.to_degrees()),
                    )
                }
                None => {
                    let mut acc = glam::Vec4::ZERO;
                    let first = ws[s].inverse() * pw(&wt, 0);
                    for f in 0..nf {
                        let q = ws[f * ns + s].inverse() * pw(&wt, f);
                        let q = if q.dot(first) < 0.0 { -q } else { q };
                        acc += glam::Vec4::from(q);
                    }
                    (Quat::from_vec4(acc).normalize(), RestFit::MeanLocal)
                }
            }
        };
        corr[j] = c;
        fits[j] = fit;
        for f in 0..nf {
            wt[f * nt + j] = ws[f * ns + s] * c;
        }
    }
    // Source rest world rotations: B_j C_j^-1 for mapped joints, the parent's for the others.
    let mut aw: Vec<Option<Quat>> = vec![None; ns];
    for (j, m) in map.iter().enumerate() {
        if let Some(s) = *m {
            aw[s] = Some((tr[j] * corr[j].inverse()).normalize());
        }
    }
    let mut skeleton = src.clone();
    let mut world = vec![Quat::IDENTITY; ns];
    for s in 0..ns {
        let pw = if src.parents[s] >= 0 {
            world[src.parents[s] as usize]
        } else {
            Quat::IDENTITY
        };
        world[s] = aw[s].unwrap_or(pw);
        skeleton.rest_rotations[s] = (pw.inverse() * world[s]).normalize().to_array();
    }
    Ok(MotionRest {
        skeleton,
        corrections: corr,
        fits,
        frames: nf,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_rotation() {
        let q = Quat::from_euler(glam::EulerRot::YXZ, 0.7, -0.4, 1.9);
        let from = [Vec3::Y, Vec3::new(1.0, -0.5, 0.2).normalize(), -Vec3::X];
        let pairs: Vec<(Vec3, Vec3)> = from.iter().map(|&a| (a, q * a)).collect();
        assert!(fit_rotation(&pairs).dot(q).abs() > 0.99999);
        assert!(fit_rotation(&pairs[..2]).dot(q).abs() > 0.99999);
    }

    #[test]
    fn twist_of_a_pure_twist_and_a_swing() {
        let e = Vec3::new(1.0, 2.0, -0.5).normalize();
        assert!((twist_angle(Quat::from_axis_angle(e, 0.8), e) - 0.8).abs() < 1e-5);
        let swing = Quat::from_rotation_arc(e, Vec3::Z);
        let q = swing * Quat::from_axis_angle(e, -1.1);
        assert!((twist_angle(q, e) + 1.1).abs() < 1e-4);
    }
}
