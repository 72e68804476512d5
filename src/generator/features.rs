//! The frame feature vector X_t (docs/dfn-model.md §1) and the facing frame.
//!
//! For a skeleton of J joints, X_t has `3 J + 4` values: the J joint positions relative to the
//! ground-projected root, in the facing frame (yaw removed), then the root's planar velocity
//! `(vx, vz)` in the facing frame, the yaw rate, and the root (hips) height. Velocities are per
//! frame (forward difference from frame t to t+1; the last frame of a sequence repeats the
//! backward difference). The trainer and the runtime's priming both use these functions, so the
//! two agree by construction.

use crate::math;
use crate::model::FacingJoints;
use crate::skeleton::wrap_angle;
use glam::{Quat, Vec3};

/// Facing yaw (radians about +Y; 0 faces +Z) from model/world joint positions, after Holden et
/// al. 2016: `forward = cross(across, up)`, `across = (l_hip - r_hip) + (l_shoulder - r_shoulder)`.
/// Returns 0 when the across vector is degenerate (vertical or zero).
pub fn facing_yaw(world_pos: &[[f32; 3]], facing: &FacingJoints) -> f32 {
    let p = |j: usize| Vec3::from_array(world_pos[j]);
    let across = (p(facing.left_hip) - p(facing.right_hip))
        + (p(facing.left_shoulder) - p(facing.right_shoulder));
    let fwd = across.cross(Vec3::Y);
    if fwd.x * fwd.x + fwd.z * fwd.z < 1e-12 || !fwd.is_finite() {
        return 0.0;
    }
    math::atan2(fwd.x, fwd.z)
}

/// The root (hips, joint 0) rotation relative to the facing frame: `Ry(-yaw) * q_world`.
pub fn facing_relative(q_world: [f32; 4], yaw: f32) -> [f32; 4] {
    math::quat_mul(math::rotation_y(-yaw), Quat::from_array(q_world)).to_array()
}

/// Write the `3 J + 4` features of one frame.
///
/// `pos` and `yaw` describe frame t; `(vel_from, vel_to)` are the two frames whose ground-projected
/// root displacement and yaw change define the velocity (normally `(t, t+1)`; `(t-1, t)` for the
/// last frame), expressed in frame t's facing frame. `out.len()` must be `3 J + 4`.
pub fn frame_features(
    pos: &[[f32; 3]],
    yaw: f32,
    vel_from: (&[[f32; 3]], f32),
    vel_to: (&[[f32; 3]], f32),
    out: &mut [f32],
) {
    let j = pos.len();
    let inv = math::rotation_y(-yaw);
    let root = Vec3::new(pos[0][0], 0.0, pos[0][2]);
    for (k, p) in pos.iter().enumerate() {
        let r = math::rotate(inv, Vec3::from_array(*p) - root);
        out[3 * k..3 * k + 3].copy_from_slice(&r.to_array());
    }
    let a = Vec3::new(vel_from.0[0][0], 0.0, vel_from.0[0][2]);
    let b = Vec3::new(vel_to.0[0][0], 0.0, vel_to.0[0][2]);
    let v = math::rotate(inv, b - a);
    out[3 * j] = v.x;
    out[3 * j + 1] = v.z;
    out[3 * j + 2] = wrap_angle(vel_to.1 - vel_from.1);
    out[3 * j + 3] = pos[0][1];
}

#[cfg(test)]
mod tests {
    use super::*;

    const FACING: FacingJoints = FacingJoints {
        left_hip: 1,
        right_hip: 2,
        left_shoulder: 3,
        right_shoulder: 4,
    };

    fn body(yaw: f32, at: Vec3) -> Vec<[f32; 3]> {
        let r = Quat::from_rotation_y(yaw);
        [
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.1, 0.9, 0.0),
            Vec3::new(-0.1, 0.9, 0.0),
            Vec3::new(0.2, 1.5, 0.0),
            Vec3::new(-0.2, 1.5, 0.0),
        ]
        .map(|p| (r * p + at).to_array())
        .to_vec()
    }

    #[test]
    fn facing_of_left_to_plus_x_is_plus_z() {
        assert!(facing_yaw(&body(0.0, Vec3::ZERO), &FACING).abs() < 1e-6);
        let y = facing_yaw(&body(1.0, Vec3::ZERO), &FACING);
        assert!((y - 1.0).abs() < 1e-5, "{y}");
    }

    #[test]
    fn features_are_yaw_and_position_invariant() {
        let mut a = vec![0.0; 19];
        let mut b = vec![0.0; 19];
        let (p0, p1) = (body(0.0, Vec3::ZERO), body(0.1, Vec3::new(0.0, 0.0, 0.05)));
        frame_features(&p0, 0.0, (&p0, 0.0), (&p1, 0.1), &mut a);
        let off = Vec3::new(3.0, 0.0, -2.0);
        let r = Quat::from_rotation_y(2.0);
        let t = |p: &Vec<[f32; 3]>| -> Vec<[f32; 3]> {
            p.iter()
                .map(|x| (r * Vec3::from_array(*x) + off).to_array())
                .collect()
        };
        let (q0, q1) = (t(&p0), t(&p1));
        frame_features(&q0, 2.0, (&q0, 2.0), (&q1, 2.1), &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5, "{a:?} vs {b:?}");
        }
        assert!((a[16] - 0.05).abs() < 1e-6 && (a[17] - 0.1).abs() < 1e-6);
        assert!((a[18] - 1.0).abs() < 1e-6);
    }
}
