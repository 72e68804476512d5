//! The project's canonical 24-joint humanoid skeleton (docs/dfn-model.md §1).
//!
//! A reduction of the CMU 31-joint BVH hierarchy: the zero-rotation hip connectors
//! (`LHipJoint`, `RHipJoint`) and the fingers are dropped; the head's end site is kept as the
//! leaf `HeadEnd`, so that the head's orientation is visible in the joint positions (a leaf joint's
//! own rotation moves no joint). Topology and names are fixed here; bone offsets are data: the
//! trainer replaces [`default_offsets`] by the mean bone lengths of its training set and stores
//! the result in the model file.

use super::Skeleton;

/// Canonical joint names, parents before children.
pub const NAMES: [&str; 24] = [
    "Hips",
    "LowerBack",
    "Spine",
    "Spine1",
    "Neck",
    "Neck1",
    "Head",
    "HeadEnd",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftToeBase",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightToeBase",
];

/// Parent of each canonical joint (`-1` for the hips).
pub const PARENTS: [i32; 24] = [
    -1, 0, 1, 2, 3, 4, 5, 6, 3, 8, 9, 10, 3, 12, 13, 14, 0, 16, 17, 18, 0, 20, 21, 22,
];

/// Index of the left upper leg (hip joint), used for the facing direction.
pub const LEFT_HIP: usize = 16;
/// Index of the right upper leg.
pub const RIGHT_HIP: usize = 20;
/// Index of the left upper arm (shoulder joint).
pub const LEFT_SHOULDER: usize = 9;
/// Index of the right upper arm.
pub const RIGHT_SHOULDER: usize = 13;

/// The legs as `(upper leg, lower leg, foot, toe)` joint indices: left, then right.
pub const LEGS: [(usize, usize, usize, usize); 2] = [(16, 17, 18, 19), (20, 21, 22, 23)];

/// Plausible adult proportions in metres (T-pose, arms along +-X, facing +Z, left = +X), used by
/// fixtures and as the trainer's starting point.
pub fn default_offsets() -> Vec<[f32; 3]> {
    let mut o = vec![
        [0.0, 0.0, 0.0],
        [0.0, 0.10, -0.01],
        [0.0, 0.11, 0.0],
        [0.0, 0.11, 0.0],
        [0.0, 0.10, 0.01],
        [0.0, 0.08, 0.01],
        [0.0, 0.08, 0.0],
        [0.0, 0.16, 0.02],
        [0.03, 0.07, 0.0],
        [0.15, 0.0, 0.0],
        [0.28, 0.0, 0.0],
        [0.25, 0.0, 0.0],
    ];
    let mirror: Vec<[f32; 3]> = o[8..12].iter().map(|p| [-p[0], p[1], p[2]]).collect();
    o.extend(mirror);
    let leg = [
        [0.09, -0.06, 0.0],
        [0.0, -0.42, 0.0],
        [0.0, -0.41, 0.0],
        [0.0, -0.06, 0.13],
    ];
    o.extend(leg);
    o.extend(leg.iter().map(|p| [-p[0], p[1], p[2]]));
    o
}

/// The canonical skeleton with [`default_offsets`] and identity rest rotations.
pub fn skeleton() -> Skeleton {
    Skeleton {
        names: NAMES.iter().map(|s| s.to_string()).collect(),
        parents: PARENTS.to_vec(),
        offsets: default_offsets(),
        rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; NAMES.len()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_skeleton_is_valid_and_symmetric() {
        let s = skeleton();
        s.validate().unwrap();
        assert_eq!(s.len(), 24);
        let p = s.rest_positions();
        assert!(p[LEFT_HIP][0] > 0.0 && p[RIGHT_HIP][0] < 0.0);
        assert!(p[LEFT_SHOULDER][0] > 0.0 && p[RIGHT_SHOULDER][0] < 0.0);
        // Toes near the ground, about 0.95 m below the hips.
        assert!((p[19][1] + 0.95).abs() < 0.01);
    }
}
