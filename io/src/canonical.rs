//! Motion on the model's canonical skeleton to and from BVH.
//!
//! Export writes the hips with six channels (`Xposition Yposition Zposition Zrotation
//! Yrotation Xrotation`) and every other joint with `Zrotation Yrotation Xrotation`
//! (R = Rz * Ry * Rx), metres, Y up; leaf joints get an End Site 5 cm along their bone.
//! Import reads a BVH whose joint names include every canonical joint (e.g. a file this
//! module wrote) into prefix frames for [`Character::prime`](dfn::Character::prime).

use super::bvh::{Bvh, BvhJoint, Channel, quat_to_euler_deg};
use dfn::Transform;
use dfn::skeleton::Skeleton;
use glam::{Quat, Vec3};

/// One frame of canonical-skeleton motion: the root transform (ground point + yaw) and the
/// local joint transforms as [`Character::pose`](dfn::Character::pose) returns them.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Root transform in the world.
    pub root: Transform,
    /// Local joint transforms (joint 0 relative to the root).
    pub joints: Vec<Transform>,
}

const ZYX: [Channel; 3] = [Channel::Zrotation, Channel::Yrotation, Channel::Xrotation];

/// Hips world rotation and position of a frame.
pub fn hips_world(frame: &Frame) -> ([f32; 4], [f32; 3]) {
    let r = Quat::from_array(frame.root.rotation);
    let q = r * Quat::from_array(frame.joints[0].rotation);
    let p = Vec3::from_array(frame.root.translation)
        + r * Vec3::from_array(frame.joints[0].translation);
    (q.to_array(), p.to_array())
}

/// Build a BVH of `frames` on `skeleton` at `rate_hz`.
pub fn to_bvh(skeleton: &Skeleton, rate_hz: f32, frames: &[Frame]) -> Bvh {
    let n = skeleton.len();
    let mut has_child = vec![false; n];
    for j in 1..n {
        has_child[skeleton.parents[j] as usize] = true;
    }
    let joints = (0..n)
        .map(|j| {
            let o = Vec3::from_array(skeleton.offsets[j]);
            BvhJoint {
                name: skeleton.names[j].clone(),
                parent: skeleton.parent(j),
                offset: if j == 0 { [0.0; 3] } else { o.to_array() },
                channels: if j == 0 {
                    vec![
                        Channel::Xposition,
                        Channel::Yposition,
                        Channel::Zposition,
                        Channel::Zrotation,
                        Channel::Yrotation,
                        Channel::Xrotation,
                    ]
                } else {
                    ZYX.to_vec()
                },
                end_site: (!has_child[j]).then(|| (o.normalize_or(Vec3::Y) * 0.05).to_array()),
            }
        })
        .collect();
    let mut motion = Vec::with_capacity(frames.len() * (3 * n + 3));
    for f in frames {
        let (q, p) = hips_world(f);
        motion.extend_from_slice(&p);
        motion.extend_from_slice(&quat_to_euler_deg(q, ZYX));
        for t in &f.joints[1..n] {
            motion.extend_from_slice(&quat_to_euler_deg(t.rotation, ZYX));
        }
    }
    Bvh {
        joints,
        frame_time: 1.0 / rate_hz as f64,
        frames: frames.len(),
        motion,
    }
}

/// Why a BVH cannot be read as canonical-skeleton motion.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CanonicalError(pub String);

impl std::fmt::Display for CanonicalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CanonicalError {}

/// Prefix frames as [`Character::prime`](dfn::Character::prime) takes them: `frames * J`
/// local rotations and `frames` hips positions.
pub type Prefix = (Vec<[f32; 4]>, Vec<[f32; 3]>);

/// Read the canonical joints of `bvh` by name into prefix frames: `(rotations, hips)` with
/// `frames * J` local rotations (joint 0: hips world rotation) and `frames` hips positions,
/// as [`Character::prime`](dfn::Character::prime) takes them. Units are taken as metres.
pub fn prefix_from_bvh(skeleton: &Skeleton, bvh: &Bvh) -> Result<Prefix, CanonicalError> {
    let idx: Vec<usize> = skeleton
        .names
        .iter()
        .map(|n| {
            bvh.joint_index(n)
                .ok_or_else(|| CanonicalError(format!("BVH has no joint {n:?}")))
        })
        .collect::<Result<_, _>>()?;
    let mut rot = Vec::with_capacity(bvh.frames * idx.len());
    let mut hips = Vec::with_capacity(bvh.frames);
    for f in 0..bvh.frames {
        for &b in &idx {
            rot.push(bvh.local_rotation(f, b));
        }
        hips.push(bvh.local_translation(f, idx[0]));
    }
    Ok((rot, hips))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfn::skeleton::canonical;

    #[test]
    fn bvh_round_trip_of_canonical_frames() {
        let s = canonical::skeleton();
        let frames: Vec<Frame> = (0..5)
            .map(|i| {
                let mut joints: Vec<Transform> = s
                    .offsets
                    .iter()
                    .map(|o| Transform {
                        rotation: [0.0, 0.0, 0.0, 1.0],
                        translation: *o,
                    })
                    .collect();
                joints[0].translation = [0.0, 0.9, 0.0];
                joints[10].rotation = Quat::from_rotation_x(0.1 * i as f32).to_array();
                Frame {
                    root: Transform {
                        rotation: Quat::from_rotation_y(0.2 * i as f32).to_array(),
                        translation: [i as f32, 0.0, 0.5],
                    },
                    joints,
                }
            })
            .collect();
        let b = to_bvh(&s, 30.0, &frames);
        let text = b.to_string();
        let back = Bvh::parse(&text).unwrap();
        assert_eq!(back.joints.len(), 24);
        assert_eq!(back.frames, 5);
        let (rot, hips) = prefix_from_bvh(&s, &back).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let (q, p) = hips_world(f);
            assert!(Quat::from_array(rot[i * 24]).dot(Quat::from_array(q)).abs() > 0.99999);
            assert!((Vec3::from_array(hips[i]) - Vec3::from_array(p)).length() < 1e-5);
            let q10 = Quat::from_array(rot[i * 24 + 10]);
            assert!(q10.dot(Quat::from_array(f.joints[10].rotation)).abs() > 0.99999);
        }
    }
}
