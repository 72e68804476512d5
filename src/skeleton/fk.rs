//! Forward kinematics: local joint rotations to model-space transforms.

use super::Skeleton;
use crate::math;
use glam::{Quat, Vec3};

/// Compose local rotations down the hierarchy (with the products of `math`, the same bits on
/// every platform).
///
/// `local[j]` is joint `j`'s rotation relative to its parent; joint `j` sits at its bone offset in
/// its parent's frame, except the root, which sits at `root_translation`. Writes the model-space
/// position and rotation of every joint. All slices must have the skeleton's joint count
/// (validated skeletons guarantee `parents[j] < j`, so one forward pass suffices).
/// Allocation-free.
pub fn forward_kinematics(
    skeleton: &Skeleton,
    local: &[Quat],
    root_translation: Vec3,
    world_pos: &mut [Vec3],
    world_rot: &mut [Quat],
) {
    let n = skeleton
        .len()
        .min(local.len())
        .min(world_pos.len())
        .min(world_rot.len());
    if n == 0 {
        return;
    }
    world_pos[0] = root_translation;
    world_rot[0] = local[0];
    for j in 1..n {
        let p = skeleton.parents[j] as usize;
        let pr = world_rot[p];
        world_pos[j] = world_pos[p] + math::rotate(pr, Vec3::from_array(skeleton.offsets[j]));
        world_rot[j] = math::quat_mul(pr, local[j]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::tests::tiny;

    #[test]
    fn rotating_the_root_rotates_children() {
        let s = tiny();
        let mut local = vec![Quat::IDENTITY; 5];
        local[0] = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
        let mut p = vec![Vec3::ZERO; 5];
        let mut r = vec![Quat::IDENTITY; 5];
        forward_kinematics(&s, &local, Vec3::new(0.0, 1.0, 0.0), &mut p, &mut r);
        // Spine offset (0, .3, 0) rotated +90 deg about Z points along -X.
        assert!((p[1] - Vec3::new(-0.3, 1.0, 0.0)).length() < 1e-6);
        assert!((p[2] - Vec3::new(-0.7, 1.0, 0.0)).length() < 1e-6);
        assert!((r[2].dot(local[0])).abs() > 0.999_999);
    }
}
