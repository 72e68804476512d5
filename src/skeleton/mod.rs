//! Joint hierarchy, rest pose, forward kinematics and root-motion integration.
//!
//! Conventions (used everywhere in the runtime): right-handed, **Y up**, metres, quaternions
//! stored `[x, y, z, w]`. A character faces **+Z** at yaw 0; yaw is the rotation about +Y, so
//! the facing direction at yaw `a` is `(sin a, 0, cos a)`. Joint 0 is the root (the hips); every
//! joint's parent has a smaller index.
//!
//! Local rotations produced by the model are *full* local rotations (parent frame to joint
//! frame), not deltas from the rest rotation; a joint's translation relative to its parent is its
//! bone offset. The hips' local transform is expressed relative to the *root transform* (the
//! hips' projection on the ground, rotated to the facing direction), see [`RootMotion`].

pub mod canonical;
mod fk;
mod root;

// Forward kinematics takes glam types: public only for the trainer and the tests.
#[cfg(feature = "internals")]
pub use fk::forward_kinematics;
#[cfg(not(feature = "internals"))]
pub(crate) use fk::forward_kinematics;
pub use root::{RootMotion, wrap_angle};

use serde::{Deserialize, Serialize};

/// Largest joint count a skeleton may have (a sanity cap applied when validating model files).
pub const MAX_JOINTS: usize = 256;

/// A joint hierarchy with its rest pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// Joint names, unique and non-empty.
    pub names: Vec<String>,
    /// Parent index per joint; `-1` for the root (joint 0 only). `parents[j] < j`.
    pub parents: Vec<i32>,
    /// Bone offset of each joint in its parent's frame, metres (the root's is ignored by FK).
    pub offsets: Vec<[f32; 3]>,
    /// Rest local rotation of each joint, unit quaternion `[x, y, z, w]`.
    pub rest_rotations: Vec<[f32; 4]>,
}

/// Why a [`Skeleton`] is not valid.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SkeletonError(pub String);

impl std::fmt::Display for SkeletonError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid skeleton: {}", self.0)
    }
}

impl std::error::Error for SkeletonError {}

impl Skeleton {
    /// Number of joints.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when the skeleton has no joints (never true for a validated skeleton).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Parent of joint `j`, `None` for the root.
    pub fn parent(&self, j: usize) -> Option<usize> {
        usize::try_from(self.parents[j]).ok()
    }

    /// Check every structural invariant: equal lengths, 1..=[`MAX_JOINTS`] joints, joint 0 is
    /// the only root, parents precede children, unique non-empty names, finite offsets and unit
    /// rest rotations.
    pub fn validate(&self) -> Result<(), SkeletonError> {
        let n = self.names.len();
        if n == 0 || n > MAX_JOINTS {
            return Err(SkeletonError(format!(
                "joint count {n} is outside 1..={MAX_JOINTS}"
            )));
        }
        if self.parents.len() != n || self.offsets.len() != n || self.rest_rotations.len() != n {
            return Err(SkeletonError(format!(
                "{} names but {} parents, {} offsets, {} rest rotations",
                n,
                self.parents.len(),
                self.offsets.len(),
                self.rest_rotations.len()
            )));
        }
        for (j, &p) in self.parents.iter().enumerate() {
            let ok = if j == 0 {
                p == -1
            } else {
                p >= 0 && (p as usize) < j
            };
            if !ok {
                return Err(SkeletonError(format!(
                    "joint {j} ({}) has parent {p}; joint 0 must be the only root and parents must precede children",
                    self.names[j]
                )));
            }
        }
        for (j, name) in self.names.iter().enumerate() {
            if name.is_empty() {
                return Err(SkeletonError(format!("joint {j} has an empty name")));
            }
            if self.names[..j].contains(name) {
                return Err(SkeletonError(format!("joint name {name:?} is used twice")));
            }
        }
        for (j, o) in self.offsets.iter().enumerate() {
            if o.iter().any(|v| !v.is_finite()) {
                return Err(SkeletonError(format!(
                    "joint {j} ({}) has a non-finite offset",
                    self.names[j]
                )));
            }
        }
        for (j, q) in self.rest_rotations.iter().enumerate() {
            let n2: f32 = q.iter().map(|v| v * v).sum();
            if !n2.is_finite() || (n2 - 1.0).abs() > 1e-3 {
                return Err(SkeletonError(format!(
                    "joint {j} ({}) rest rotation is not a unit quaternion",
                    self.names[j]
                )));
            }
        }
        Ok(())
    }

    /// Rest-pose model-space joint positions (root at the origin).
    pub fn rest_positions(&self) -> Vec<[f32; 3]> {
        let n = self.len();
        let mut pos = vec![glam::Vec3::ZERO; n];
        let mut rot = vec![glam::Quat::IDENTITY; n];
        let local: Vec<glam::Quat> = self
            .rest_rotations
            .iter()
            .map(|q| glam::Quat::from_array(*q))
            .collect();
        forward_kinematics(self, &local, glam::Vec3::ZERO, &mut pos, &mut rot);
        pos.iter().map(|p| p.to_array()).collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small 5-joint test skeleton: hips, spine, head, left leg, right leg.
    pub(crate) fn tiny() -> Skeleton {
        Skeleton {
            names: ["Hips", "Spine", "Head", "LeftUpLeg", "RightUpLeg"]
                .map(String::from)
                .to_vec(),
            parents: vec![-1, 0, 1, 0, 0],
            offsets: vec![
                [0.0, 0.0, 0.0],
                [0.0, 0.3, 0.0],
                [0.0, 0.4, 0.0],
                [0.1, -0.05, 0.0],
                [-0.1, -0.05, 0.0],
            ],
            rest_rotations: vec![[0.0, 0.0, 0.0, 1.0]; 5],
        }
    }

    #[test]
    fn validates_good_skeleton() {
        tiny().validate().unwrap();
    }

    #[test]
    fn rejects_bad_parents_names_and_values() {
        let mut s = tiny();
        s.parents[2] = 3;
        assert!(s.validate().unwrap_err().0.contains("parent"));
        let mut s = tiny();
        s.names[3] = "Spine".into();
        assert!(s.validate().unwrap_err().0.contains("twice"));
        let mut s = tiny();
        s.offsets[1][0] = f32::NAN;
        assert!(s.validate().unwrap_err().0.contains("non-finite"));
        let mut s = tiny();
        s.rest_rotations[1] = [0.0, 0.0, 0.0, 2.0];
        assert!(s.validate().unwrap_err().0.contains("unit"));
        let mut s = tiny();
        s.parents.pop();
        assert!(s.validate().is_err());
    }

    #[test]
    fn rest_positions_follow_offsets() {
        let p = tiny().rest_positions();
        assert!((p[2][1] - 0.7).abs() < 1e-6 && p[2][0] == 0.0);
        assert_eq!(p[3], [0.1, -0.05, 0.0]);
    }
}
