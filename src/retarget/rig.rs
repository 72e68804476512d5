//! [`Rig`]: a format-neutral description of a target skeleton (joint names, parents, rest
//! local transforms, inverse bind matrices), validated once. An engine fills it from its own
//! skeleton; the glTF loader (`GltfRig`, feature `gltf`) builds one from a skin through the
//! same constructor. See `docs/retarget.md`.

use super::BindError;
use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Quat, Vec3, Vec4};

/// Largest magnitude of a rest world transform's or an inverse bind matrix's entry a rig may
/// have: with poses anywhere within `MAX_WORLD_DISTANCE` of the origin, the skinning matrices'
/// products stay far inside `f32` (a rig in metres or centimetres is below 1e5).
const MAX_MAGNITUDE: f32 = 1.0e12;
/// A joint's local transform as glTF stores it: translation, rotation `[x, y, z, w]`, scale
/// (40 bytes, no padding).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Trs {
    /// Translation in the parent node's frame.
    pub translation: [f32; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
    /// Scale.
    pub scale: [f32; 3],
}

impl Trs {
    /// No translation or rotation, unit scale.
    pub const IDENTITY: Trs = Trs {
        translation: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        scale: [1.0; 3],
    };

    pub(crate) fn matrix(&self) -> Mat4 {
        Mat4::from_scale_rotation_translation(
            Vec3::from_array(self.scale),
            Quat::from_array(self.rotation),
            Vec3::from_array(self.translation),
        )
    }
}

/// Column-major identity matrix, for [`Rig::with_parent_offsets`] and inverse bind matrices.
pub const IDENTITY_MATRIX: [f32; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

/// One joint of a [`Rig`] (read-only: made by the rig's constructor).
#[derive(Clone, Debug, PartialEq)]
pub struct RigJoint {
    /// Unique, non-empty name.
    pub name: String,
    /// Parent joint, `None` for a root joint (a rig may have several).
    pub parent: Option<usize>,
    /// Rest local transform, relative to the parent joint's frame times
    /// [`parent_offset`](Self::parent_offset). The rotation is a unit quaternion.
    pub rest: Trs,
    /// Inverse bind matrix, column-major: as given, or the inverse of
    /// [`rest_world`](Self::rest_world) when none were given.
    pub inverse_bind: [f32; 16],
    /// Rest transform in the rig's space (every ancestor and offset applied), column-major.
    pub rest_world: [f32; 16],
    /// Fixed transform from the parent joint's frame (the rig's space, for a root joint) to
    /// the frame the joint's local transform is relative to, column-major. Identity for a rig
    /// filled from an engine skeleton; the glTF loader puts the non-joint nodes between a
    /// joint and its parent joint here (e.g. a Z-up `Armature` node above the root joint).
    pub parent_offset: [f32; 16],
    /// `parent_offset` as a matrix.
    pub(crate) pre: Mat4,
    /// Rotation part of `pre`.
    pub(crate) pre_rot: Quat,
}

/// A target skeleton for retargeting, independent of any file format: joints with names,
/// parents, rest local transforms and inverse bind matrices, in the caller's joint order
/// (which need not put parents first). Validated by [`Rig::new`] /
/// [`Rig::with_parent_offsets`]; bind it with [`RigBinding::new`](super::RigBinding::new).
#[derive(Clone, Debug, PartialEq)]
pub struct Rig {
    joints: Vec<RigJoint>,
    order: Vec<usize>,
}

fn rig_err(m: String) -> BindError {
    BindError::Rig(m)
}

/// Squared-length window in which a rest rotation is kept exactly as given (a unit quaternion
/// rounded to `f32`, or one already normalised here, so normalising is idempotent).
const KEEP_LEN2: f32 = 1e-6;
/// A rest rotation whose length is further than this from 1 is refused, not normalised.
const UNIT_TOLERANCE: f32 = 1e-2;

fn finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Rig {
    /// Most joints a rig may have.
    pub const MAX_JOINTS: usize = 4096;

    /// Describe a rig from per-joint arrays (all of the same length, the joint count):
    ///
    /// - `names`: unique, non-empty joint names (the humanoid bone matching reads them).
    /// - `parents`: the parent joint of each joint, `None` for a root. Several roots are
    ///   allowed; parents need not come before their children, but they must form a forest
    ///   (no joint is its own ancestor).
    /// - `rest`: each joint's rest local transform relative to its parent joint (a root's
    ///   relative to the rig's space, e.g. the engine's model space; the motion comes out Y up
    ///   in that space, so a Z-up engine gives its axis change as the root's parent offset,
    ///   see [`with_parent_offsets`](Self::with_parent_offsets)). Values must be finite;
    ///   rotations must be unit quaternions within 1 % (they are normalised; one whose squared
    ///   length is within 1e-6 of 1 is kept exactly as given).
    /// - `inverse_bind`: column-major inverse bind matrices, or `None` to use the inverse of
    ///   each joint's rest world transform (the mesh was bound in the rest pose).
    ///
    /// Every joint's local transform is relative to its parent joint; see
    /// [`with_parent_offsets`](Self::with_parent_offsets) for fixed transforms in between.
    pub fn new<S: AsRef<str>>(
        names: &[S],
        parents: &[Option<usize>],
        rest: &[Trs],
        inverse_bind: Option<&[[f32; 16]]>,
    ) -> Result<Rig, BindError> {
        Self::with_parent_offsets(names, parents, rest, inverse_bind, None)
    }

    /// [`new`](Self::new) with a fixed transform per joint between its parent joint's frame
    /// (the rig's space, for a root) and the frame its local transform is relative to
    /// (`parent_offsets`, column-major, affine, invertible; `None` = identity for every joint):
    /// joint `j`'s rest world transform is `world(parent) * parent_offsets[j] * rest[j]`. This
    /// is how non-joint nodes of a glTF hierarchy (an `Armature` node, a Z-up or centimetre
    /// conversion) are kept: [`RigBinding::apply`](super::RigBinding::apply) still writes
    /// local transforms relative to the joint's real parent node.
    pub fn with_parent_offsets<S: AsRef<str>>(
        names: &[S],
        parents: &[Option<usize>],
        rest: &[Trs],
        inverse_bind: Option<&[[f32; 16]]>,
        parent_offsets: Option<&[[f32; 16]]>,
    ) -> Result<Rig, BindError> {
        let n = names.len();
        if n == 0 {
            return Err(rig_err("a rig needs at least one joint".into()));
        }
        if n > Self::MAX_JOINTS {
            return Err(rig_err(format!(
                "{n} joints; at most {} are supported",
                Self::MAX_JOINTS
            )));
        }
        let lengths = [
            ("parents", Some(parents.len())),
            ("rest transforms", Some(rest.len())),
            ("inverse bind matrices", inverse_bind.map(<[_]>::len)),
            ("parent offsets", parent_offsets.map(<[_]>::len)),
        ];
        for (what, len) in lengths {
            if let Some(len) = len
                && len != n
            {
                return Err(rig_err(format!("{len} {what} for {n} joints")));
            }
        }
        // Names: non-empty and unique.
        let mut seen = std::collections::HashMap::with_capacity(n);
        for (j, name) in names.iter().enumerate() {
            let name = name.as_ref();
            if name.is_empty() {
                return Err(rig_err(format!("joint {j} has an empty name")));
            }
            if let Some(k) = seen.insert(name, j) {
                return Err(rig_err(format!(
                    "joints {k} and {j} are both named {name:?} (names must be unique)"
                )));
            }
        }
        let name = |j: usize| names[j].as_ref();
        // Parents: in range, and a forest. Depth by walking up, at most n steps.
        for (j, p) in parents.iter().enumerate() {
            if let Some(p) = *p {
                if p >= n {
                    return Err(rig_err(format!(
                        "joint {j} ({:?}): parent {p} is out of range ({n} joints)",
                        name(j)
                    )));
                }
                if p == j {
                    return Err(rig_err(format!(
                        "joint {j} ({:?}) is its own parent",
                        name(j)
                    )));
                }
            }
        }
        let mut depth = vec![0usize; n];
        for (j, d) in depth.iter_mut().enumerate() {
            let mut p = parents[j];
            while let Some(q) = p {
                *d += 1;
                if *d > n {
                    return Err(rig_err(format!(
                        "the parents form a cycle through joint {j} ({:?})",
                        name(j)
                    )));
                }
                p = parents[q];
            }
        }
        // Parents-first order: by number of ancestors, then joint index.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&j| (depth[j], j));

        // Values.
        let mut joints: Vec<RigJoint> = Vec::with_capacity(n);
        for j in 0..n {
            let r = rest[j];
            let what = |m: &str| rig_err(format!("joint {j} ({:?}): {m}", name(j)));
            if !(finite(&r.translation) && finite(&r.rotation) && finite(&r.scale)) {
                return Err(what("the rest transform is not finite"));
            }
            let q = Quat::from_array(r.rotation);
            let len2 = q.length_squared();
            let rotation = if (len2 - 1.0).abs() <= KEEP_LEN2 {
                r.rotation
            } else if (len2.sqrt() - 1.0).abs() <= UNIT_TOLERANCE {
                q.normalize().to_array()
            } else {
                return Err(what(&format!(
                    "the rest rotation {:?} is not a unit quaternion (length {})",
                    r.rotation,
                    len2.sqrt()
                )));
            };
            let ibm = match inverse_bind {
                Some(m) if !finite(&m[j]) => {
                    return Err(what("the inverse bind matrix is not finite"));
                }
                Some(m) => m[j],
                None => IDENTITY_MATRIX, // filled below, once the world transforms are known
            };
            let offset = parent_offsets.map_or(IDENTITY_MATRIX, |o| o[j]);
            let pre = Mat4::from_cols_array(&offset);
            let pre_rot = if parent_offsets.is_some() {
                if !finite(&offset) {
                    return Err(what("the parent offset is not finite"));
                }
                let row = pre.row(3);
                if !row.abs_diff_eq(Vec4::W, 1e-6) {
                    return Err(what("the parent offset is not affine (last row 0 0 0 1)"));
                }
                let det = pre.determinant();
                if !(det.is_finite() && det.abs() > 1e-12) {
                    return Err(what("the parent offset is singular (zero scale?)"));
                }
                let (_, q, _) = pre.to_scale_rotation_translation();
                let q = q.normalize();
                if !q.is_finite() {
                    return Err(what("the parent offset has no rotation part"));
                }
                q
            } else {
                Quat::IDENTITY
            };
            joints.push(RigJoint {
                name: name(j).to_string(),
                parent: parents[j],
                rest: Trs { rotation, ..r },
                inverse_bind: ibm,
                rest_world: IDENTITY_MATRIX,
                parent_offset: offset,
                pre,
                pre_rot,
            });
        }
        for &j in &order {
            let parent = joints[j].parent.map_or(Mat4::IDENTITY, |p| {
                Mat4::from_cols_array(&joints[p].rest_world)
            });
            let world = parent * joints[j].pre * joints[j].rest.matrix();
            let huge = |m: &[f32; 16]| m.iter().any(|v| v.is_nan() || v.abs() > MAX_MAGNITUDE);
            if huge(&world.to_cols_array()) || huge(&joints[j].inverse_bind) {
                return Err(rig_err(format!(
                    "joint {j} ({:?}): its rest world transform or inverse bind matrix holds a \
                     value beyond {MAX_MAGNITUDE:e} (a posed skinning matrix would overflow)",
                    name(j)
                )));
            }
            if !world.is_finite() {
                return Err(rig_err(format!(
                    "joint {j} ({:?}): the rest world transform overflows",
                    name(j)
                )));
            }
            joints[j].rest_world = world.to_cols_array();
            if inverse_bind.is_none() {
                let det = world.determinant();
                let inv = world.inverse();
                if !(det.is_finite() && det.abs() > 1e-12 && inv.is_finite()) {
                    return Err(rig_err(format!(
                        "joint {j} ({:?}): the rest world transform is singular (zero scale?), \
                         so it has no inverse to bind with; give inverse bind matrices",
                        name(j)
                    )));
                }
                if huge(&inv.to_cols_array()) {
                    return Err(rig_err(format!(
                        "joint {j} ({:?}): the inverse of its rest world transform holds a value \
                         beyond {MAX_MAGNITUDE:e} (a tiny scale?)",
                        name(j)
                    )));
                }
                joints[j].inverse_bind = inv.to_cols_array();
            }
        }
        Ok(Rig { joints, order })
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// The joints, in the rig's joint order.
    pub fn joints(&self) -> &[RigJoint] {
        &self.joints
    }

    /// Joint names, the rig's joint order.
    pub fn names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Parent joint of every joint, the rig's joint order.
    pub fn parents(&self) -> Vec<Option<usize>> {
        self.joints.iter().map(|j| j.parent).collect()
    }

    /// Joint indices with parents before children (by depth, then index).
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// The index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Rest position of joint `j` in the rig's space (`None` when out of range).
    pub fn rest_position(&self, j: usize) -> Option<[f32; 3]> {
        self.joints.get(j).map(|jt| {
            Mat4::from_cols_array(&jt.rest_world)
                .w_axis
                .truncate()
                .to_array()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(x: f32, y: f32, z: f32) -> Trs {
        Trs {
            translation: [x, y, z],
            ..Trs::IDENTITY
        }
    }

    fn msg(r: Result<Rig, BindError>) -> String {
        match r {
            Err(BindError::Rig(m)) => m,
            Err(e) => panic!("expected BindError::Rig, got {e}"),
            Ok(_) => panic!("expected an error"),
        }
    }

    #[test]
    fn children_before_parents_and_default_inverse_bind() {
        // Joint 0 is a child of joint 2, which is a child of joint 1 (the root).
        let names = ["hand", "shoulder", "elbow"];
        let parents = [Some(2), None, Some(1)];
        let rest = [t(0.0, 0.3, 0.0), t(0.0, 1.5, 0.0), t(0.0, 0.25, 0.0)];
        let rig = Rig::new(&names, &parents, &rest, None).unwrap();
        assert_eq!(rig.order(), &[1, 2, 0]);
        let p = rig.rest_position(0).unwrap();
        assert!((p[1] - 2.05).abs() < 1e-6, "{p:?}");
        for j in rig.joints() {
            let m = Mat4::from_cols_array(&j.rest_world) * Mat4::from_cols_array(&j.inverse_bind);
            assert!(m.abs_diff_eq(Mat4::IDENTITY, 1e-6), "{}", j.name);
            assert_eq!(j.parent_offset, IDENTITY_MATRIX);
        }
        assert_eq!(rig.joint_index("elbow"), Some(2));
        assert_eq!(rig.rest_position(3), None);
    }

    #[test]
    fn rotations_are_normalised_idempotently() {
        let mut r = Trs::IDENTITY;
        r.rotation = [0.0, 0.0, 0.0, 1.005];
        let rig = Rig::new(&["a"], &[None], &[r], None).unwrap();
        let q = rig.joints()[0].rest.rotation;
        assert!((Quat::from_array(q).length() - 1.0).abs() < 1e-6);
        let again = Rig::new(&["a"], &[None], &[rig.joints()[0].rest], None).unwrap();
        assert_eq!(again, rig);
        r.rotation = [0.0, 0.0, 0.0, 1.0 + 3e-7];
        let rig = Rig::new(&["a"], &[None], &[r], None).unwrap();
        assert_eq!(rig.joints()[0].rest.rotation, r.rotation, "kept as given");
    }

    #[test]
    fn parent_offsets_sit_between_parent_and_child() {
        // A Z-up, centimetre armature above the root joint.
        let arm = Mat4::from_scale_rotation_translation(
            Vec3::splat(0.01),
            Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2),
            Vec3::ZERO,
        );
        let rest = [t(0.0, 0.0, 100.0)];
        let rig = Rig::with_parent_offsets(
            &["hips"],
            &[None],
            &rest,
            None,
            Some(&[arm.to_cols_array()]),
        )
        .unwrap();
        let p = rig.rest_position(0).unwrap();
        assert!(Vec3::from_array(p).abs_diff_eq(Vec3::Y, 1e-5), "{p:?}");
    }

    #[test]
    fn bad_rigs_are_refused_with_their_reason() {
        let id = [Trs::IDENTITY; 3];
        let e = |names: &[&str], parents: &[Option<usize>]| {
            msg(Rig::new(names, parents, &id[..names.len()], None))
        };
        assert!(msg(Rig::new::<&str>(&[], &[], &[], None)).contains("at least one joint"));
        assert!(e(&["a", "b"], &[None]).contains("1 parents for 2 joints"));
        assert!(e(&["a", ""], &[None, Some(0)]).contains("joint 1 has an empty name"));
        assert!(e(&["a", "a"], &[None, Some(0)]).contains("both named \"a\""));
        assert!(e(&["a", "b"], &[None, Some(2)]).contains("parent 2 is out of range"));
        assert!(e(&["a", "b"], &[None, Some(1)]).contains("its own parent"));
        assert!(e(&["a", "b", "c"], &[Some(2), Some(0), Some(1)]).contains("cycle"));
        assert!(e(&["a", "b", "c"], &[None, Some(2), Some(1)]).contains("cycle through joint 1"));
        let mut bad = Trs::IDENTITY;
        bad.translation[1] = f32::NAN;
        assert!(msg(Rig::new(&["a"], &[None], &[bad], None)).contains("not finite"));
        bad = Trs::IDENTITY;
        bad.rotation = [0.0; 4];
        assert!(msg(Rig::new(&["a"], &[None], &[bad], None)).contains("not a unit quaternion"));
        bad.rotation = [0.0, 0.0, 0.0, 1.1];
        assert!(msg(Rig::new(&["a"], &[None], &[bad], None)).contains("not a unit quaternion"));
        let mut ibm = IDENTITY_MATRIX;
        ibm[5] = f32::INFINITY;
        let e = msg(Rig::new(&["a"], &[None], &[Trs::IDENTITY], Some(&[ibm])));
        assert!(e.contains("inverse bind matrix is not finite"), "{e}");
        let e = msg(Rig::new(&["a"], &[None], &[Trs::IDENTITY], Some(&[])));
        assert!(e.contains("0 inverse bind matrices for 1 joints"), "{e}");
        // A zero scale without inverse bind matrices has nothing to invert.
        bad = Trs::IDENTITY;
        bad.scale = [0.0; 3];
        assert!(msg(Rig::new(&["a"], &[None], &[bad], None)).contains("singular"));
        assert!(Rig::new(&["a"], &[None], &[bad], Some(&[IDENTITY_MATRIX])).is_ok());
        // Parent offsets: affine and invertible.
        let mut off = IDENTITY_MATRIX;
        off[3] = 0.5;
        let e = msg(Rig::with_parent_offsets(
            &["a"],
            &[None],
            &[Trs::IDENTITY],
            None,
            Some(&[off]),
        ));
        assert!(e.contains("not affine"), "{e}");
        let e = msg(Rig::with_parent_offsets(
            &["a"],
            &[None],
            &[Trs::IDENTITY],
            None,
            Some(&[[0.0; 16]]),
        ));
        assert!(e.contains("not affine") || e.contains("singular"), "{e}");
        let names: Vec<String> = (0..=Rig::MAX_JOINTS).map(|i| format!("j{i}")).collect();
        let parents = vec![None; names.len()];
        let rest = vec![Trs::IDENTITY; names.len()];
        assert!(msg(Rig::new(&names, &parents, &rest, None)).contains("at most"));
    }
}
