//! `dfn_rig` and `dfn_rig_scratch`: a rig (a glTF skin, or joint arrays from the host's own
//! skeleton: `dfn::retarget::Rig`) bound to a model's canonical skeleton (the runtime's
//! `dfn::retarget::RigBinding`), and driving it from a character per tick
//! (`RigBinding::apply` with a `BindingScratch`).

use crate::character::{check_alpha, dfn_character};
use crate::error::{Failure, dfn_status, fail};
use crate::model::{dfn_model, too_small};
use crate::ptr::{self, arg, arg_mut, out};
use crate::{copy_string_out, run};
use dfn_rt::Transform;
use dfn_rt::model::MAX_FEET;
use dfn_rt::retarget::{
    BindError, BindingScratch, BoneMapFile, GltfAsset, Rig, RigBinding, SkinSelect, Trs,
};
use std::ffi::{CStr, c_char};
use std::path::Path;
use std::sync::Arc;

/// A rig bound to a model's canonical skeleton (opaque; internally an
/// `Arc<dfn::retarget::RigBinding>`): the rig's joints, the humanoid bone map and the
/// precomputed retarget corrections. The rig comes from a glTF skin (`dfn_rig_load_file`,
/// `dfn_rig_load_bytes`) or from the host's own skeleton (`dfn_rig_new`).
///
/// Thread safety: immutable; a rig may be used from any number of threads at once (every
/// function taking a `const dfn_rig*` only reads it). The per-tick state of `dfn_rig_apply`
/// lives in a `dfn_rig_scratch` (one per thread or per character).
/// Lifetime: created by `dfn_rig_load_file` / `dfn_rig_load_bytes` / `dfn_rig_new`, freed by
/// `dfn_rig_free`.
/// It does not keep the model it was bound to: it holds its own copy of the skeleton, so the
/// model may be freed first. Each scratch holds a reference to its rig, so a rig and its
/// scratches may be freed in any order (`dfn_rig_apply` needs both alive).
pub struct dfn_rig {
    inner: Arc<RigBinding>,
    /// The glTF skin it was bound from (`None` for `dfn_rig_new`).
    skin: Option<usize>,
}

/// Working memory for `dfn_rig_apply` (opaque; a `dfn::retarget::BindingScratch` and a pose
/// buffer), made for one rig by `dfn_rig_scratch_new`.
///
/// Thread safety: use a scratch from one thread at a time; give each thread (or each
/// character) its own. Lifetime: freed by `dfn_rig_scratch_free`; it keeps its rig alive.
pub struct dfn_rig_scratch {
    rig: Arc<RigBinding>,
    sc: BindingScratch,
    /// The interpolated source pose (the source skeleton's joint count).
    pose: Vec<Transform>,
}

/// A joint's local transform as glTF stores it, 40 bytes, no padding; the layout of
/// `dfn::retarget::Trs`.
///
/// `translation` is in the parent's frame (the rig's units), `rotation` a unit quaternion
/// `[x, y, z, w]`, `scale` the joint's scale.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct dfn_trs {
    /// Translation in the parent node's frame.
    pub translation: [f32; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
    /// Scale.
    pub scale: [f32; 3],
}

// `dfn_trs` and `dfn::retarget::Trs` must be interchangeable (the exports cast pointers).
const _: () = {
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<dfn_trs>() == 40);
    assert!(size_of::<dfn_trs>() == size_of::<Trs>());
    assert!(align_of::<dfn_trs>() == align_of::<Trs>());
    assert!(offset_of!(dfn_trs, translation) == offset_of!(Trs, translation));
    assert!(offset_of!(dfn_trs, rotation) == offset_of!(Trs, rotation));
    assert!(offset_of!(dfn_trs, scale) == offset_of!(Trs, scale));
};

/// The status and message of a binding error.
fn bind_failure(e: BindError) -> Failure {
    let status = match &e {
        BindError::Io { .. } => dfn_status::DFN_ERR_IO,
        BindError::MissingBones { .. } => dfn_status::DFN_ERR_NOT_HUMANOID,
        _ => dfn_status::DFN_ERR_FORMAT,
    };
    fail(status, format_args!("{e}"))
}

fn index_out_of_range(index: usize, count: usize) -> Failure {
    fail(
        dfn_status::DFN_ERR_INVALID_ARG,
        format_args!("joint index {index} is out of range (the rig has {count})"),
    )
}

/// The optional arguments of the load functions, checked before any I/O.
struct LoadArgs<'a> {
    model: &'a dfn_model,
    skin: Option<&'a str>,
    bone_map: Option<&'a Path>,
    out: ptr::Out<*mut dfn_rig>,
}

/// # Safety
/// As for `dfn_rig_load_file`'s `model`, `skin_name`, `bone_map_path` and `out`.
unsafe fn load_args<'a>(
    model: *const dfn_model,
    skin_name: *const c_char,
    bone_map_path: *const c_char,
    out: *mut *mut dfn_rig,
) -> Result<LoadArgs<'a>, Failure> {
    // SAFETY: forwarded contract.
    unsafe {
        Ok(LoadArgs {
            model: arg(model, "model")?,
            skin: if skin_name.is_null() {
                None
            } else {
                Some(ptr::utf8(skin_name, "skin_name")?)
            },
            bone_map: if bone_map_path.is_null() {
                None
            } else {
                Some(ptr::path(bone_map_path, "bone_map_path")?)
            },
            out: ptr::out(out, "out")?,
        })
    }
}

/// Read the bone map file, if any.
fn bone_map(path: Option<&Path>) -> Result<Option<BoneMapFile>, Failure> {
    path.map(|p| BoneMapFile::load(p).map_err(bind_failure))
        .transpose()
}

/// Store a new handle for a binding (of glTF skin `skin`, if any).
fn store(out: ptr::Out<*mut dfn_rig>, b: RigBinding, skin: Option<usize>) {
    out.write(Box::into_raw(Box::new(dfn_rig {
        inner: Arc::new(b),
        skin,
    })));
}

/// Choose the skin, read the bone map, bind (with the file's VRM humanoid bones), and store
/// the new handle.
fn bind(asset: GltfAsset, a: LoadArgs<'_>) -> Result<(), Failure> {
    let map = bone_map(a.bone_map)?;
    let rig = match a.skin {
        Some(name) => asset.rig(SkinSelect::Name(name)),
        None => asset.humanoid_rig(map.as_ref()),
    }
    .map_err(bind_failure)?;
    let b = rig
        .bind(a.model.inner.skeleton(), map.as_ref())
        .map_err(bind_failure)?;
    store(a.out, with_feet(b, a.model)?, Some(rig.skin));
    Ok(())
}

/// The binding with the model's foot contacts, when it has them (docs/retarget.md, "Feet"):
/// hips from the rig's own legs, ankles by two-bone IK, planted feet on the ground.
fn with_feet(b: RigBinding, model: &dfn_model) -> Result<RigBinding, Failure> {
    b.with_model_contacts(&model.inner).map_err(bind_failure)
}

/// Load a glTF 2.0 rig (`.glb`, or `.gltf` with external buffers read relative to it or
/// `data:` URIs) and bind one of its skins to `model`'s canonical skeleton. On success stores a
/// new handle in `*out` (free it with `dfn_rig_free`).
///
/// - `skin_name`: NULL binds the humanoid skin (in a document with several skins, the one
///   whose joints match a humanoid, the largest of those; else the first skin); otherwise the
///   first skin with this name (NUL-terminated UTF-8).
/// - `bone_map_path`: NULL matches the humanoid bones automatically (the rig's VRM extension,
///   the bundled maps, name aliases, the hierarchy; see docs/retarget.md); otherwise a RON
///   bone map file whose entries override (`auto: false`: replace) the automatic matching.
///
/// Errors: `DFN_ERR_NULL` (`path`, `model` or `out`), `DFN_ERR_INVALID_ARG` (`skin_name` not
/// UTF-8; on Windows a path not UTF-8), `DFN_ERR_IO` (cannot read the file, an external buffer
/// or the bone map), `DFN_ERR_FORMAT` (not valid glTF, no such skin, an unusable skin, a
/// malformed bone map or one naming unknown joints, bones not nested like a humanoid's),
/// `DFN_ERR_NOT_HUMANOID` (required humanoid bones are missing, e.g. a quadruped; the message
/// lists them, then the skin's joints).
///
/// # Safety
/// `path` must be a NUL-terminated string; `model` a live model handle; `skin_name` and
/// `bone_map_path` NULL or NUL-terminated strings; `out` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_load_file(
    path: *const c_char,
    model: *const dfn_model,
    skin_name: *const c_char,
    bone_map_path: *const c_char,
    out: *mut *mut dfn_rig,
) -> dfn_status {
    run("dfn_rig_load_file", || {
        // SAFETY: the caller's contract above.
        let (path, a) = unsafe {
            (
                ptr::path(path, "path")?,
                load_args(model, skin_name, bone_map_path, out)?,
            )
        };
        bind(GltfAsset::load(path).map_err(bind_failure)?, a)
    })
}

/// Like `dfn_rig_load_file`, from `len` bytes of a `.glb` (or a self-contained `.gltf` whose
/// buffers are `data:` URIs) held in memory. The bytes are only read during the call. A
/// `.gltf` with external buffer files fails with `DFN_ERR_FORMAT`: load it with
/// `dfn_rig_load_file`.
///
/// Errors: as for `dfn_rig_load_file` (`DFN_ERR_IO` only for the bone map).
///
/// # Safety
/// `bytes` must be valid for reads of `len` bytes; the other arguments as for
/// `dfn_rig_load_file`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_load_bytes(
    bytes: *const u8,
    len: usize,
    model: *const dfn_model,
    skin_name: *const c_char,
    bone_map_path: *const c_char,
    out: *mut *mut dfn_rig,
) -> dfn_status {
    run("dfn_rig_load_bytes", || {
        // SAFETY: the caller's contract above.
        let (bytes, a) = unsafe {
            (
                ptr::slice(bytes, len, "bytes")?,
                load_args(model, skin_name, bone_map_path, out)?,
            )
        };
        bind(GltfAsset::from_slice(bytes, None).map_err(bind_failure)?, a)
    })
}

/// An optional float array argument: NULL, or `len` floats that must all be finite.
///
/// # Safety
/// When non-NULL, `p` must point at `len` initialised floats not mutated during `'a`.
unsafe fn floats<'a>(
    p: *const f32,
    len: usize,
    name: &'static str,
) -> Result<Option<&'a [f32]>, Failure> {
    if p.is_null() {
        return Ok(None);
    }
    // SAFETY: forwarded contract.
    let v = unsafe { ptr::slice(p, len, name)? };
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(fail(
            dfn_status::DFN_ERR_NON_FINITE,
            format_args!("{name}[{i}] is {} (values must be finite)", v[i]),
        ));
    }
    Ok(Some(v))
}

/// A required float array argument (see [`floats`]).
///
/// # Safety
/// As for [`floats`].
unsafe fn required_floats<'a>(
    p: *const f32,
    len: usize,
    name: &'static str,
) -> Result<&'a [f32], Failure> {
    // SAFETY: forwarded contract.
    unsafe {
        ptr::slice(p, len, name)?;
        Ok(floats(p, len, name)?.unwrap_or_default())
    }
}

fn matrices(m: &[f32]) -> Vec<[f32; 16]> {
    m.chunks_exact(16)
        .map(|c| {
            let mut a = [0.0; 16];
            a.copy_from_slice(c);
            a
        })
        .collect()
}

/// Describe a rig from the host's own skeleton and bind it to `model`'s canonical skeleton,
/// like a glTF skin (`dfn_rig_load_file`) but from arrays. On success stores a new handle in
/// `*out` (free it with `dfn_rig_free`); every query and `dfn_rig_apply` then work in this
/// joint order. The arrays are only read during the call.
///
/// - `joint_count`: `1..=4096`.
/// - `names`: `joint_count` NUL-terminated UTF-8 joint names, unique and non-empty (the
///   humanoid bones are matched by name and hierarchy, see docs/retarget.md).
/// - `parents`: `joint_count` parent indices, `-1` for a root joint (several are allowed).
///   Parents need not come before their children, but no joint may be its own ancestor.
/// - `rest_translations` (`3 * joint_count` floats), `rest_rotations` (`4 * joint_count`,
///   unit quaternions `[x, y, z, w]`, normalised; more than 1 % off unit length is refused),
///   `rest_scales` (`3 * joint_count`, or NULL for unit scale): each joint's rest local
///   transform relative to its parent joint (a root's relative to the rig's space, e.g. the
///   engine's model space). The motion comes out Y up in the rig's space (a Z-up engine
///   passes its axis change as the root's parent offset); any unit works (the root motion is
///   scaled by the hips' height).
/// - `inverse_bind_matrices`: `16 * joint_count` floats, column-major per joint, or NULL to
///   use the inverse of each joint's rest world transform (the mesh bound in the rest pose).
/// - `parent_offsets`: `16 * joint_count` floats, column-major affine transforms from each
///   joint's parent joint frame (the rig's space, for a root) to the frame its local
///   transform is relative to, or NULL for identity (the usual case; a glTF rig's non-joint
///   nodes such as a Z-up armature go here).
/// - `bone_map_path`: NULL, or a RON bone map file, as for `dfn_rig_load_file`.
///
/// Errors: `DFN_ERR_NULL` (`names`, any `names[i]`, `parents`, `rest_translations`,
/// `rest_rotations`, `model` or `out`), `DFN_ERR_INVALID_ARG` (`joint_count` out of range,
/// a name not UTF-8, empty or repeated, a parent out of range or below -1, a cycle, a rotation
/// that is not a unit quaternion, a zero scale without inverse bind matrices, a parent offset
/// that is not affine and invertible), `DFN_ERR_NON_FINITE` (NaN or infinity in any float
/// array), `DFN_ERR_IO` (cannot read the bone map), `DFN_ERR_FORMAT` (a malformed bone map,
/// bones not nested like a humanoid's), `DFN_ERR_NOT_HUMANOID` (required humanoid bones are
/// missing; the message lists them and the joints).
///
/// # Safety
/// `names` must be valid for reads of `joint_count` pointers, each NULL or a NUL-terminated
/// string; `parents` valid for reads of `joint_count` values; each float array NULL (where
/// allowed) or valid for reads of the number of floats given above; `model` a live model
/// handle; `bone_map_path` NULL or a NUL-terminated string; `out` valid for a write.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dfn_rig_new(
    joint_count: usize,
    names: *const *const c_char,
    parents: *const i32,
    rest_translations: *const f32,
    rest_rotations: *const f32,
    rest_scales: *const f32,
    inverse_bind_matrices: *const f32,
    parent_offsets: *const f32,
    model: *const dfn_model,
    bone_map_path: *const c_char,
    out: *mut *mut dfn_rig,
) -> dfn_status {
    run("dfn_rig_new", || {
        let n = joint_count;
        // SAFETY: the caller's contract above.
        let a = unsafe { load_args(model, std::ptr::null(), bone_map_path, out)? };
        if n == 0 || n > Rig::MAX_JOINTS {
            return Err(fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!("joint_count {n} is outside 1..={}", Rig::MAX_JOINTS),
            ));
        }
        // SAFETY: the caller's contract above (n <= 4096, so the lengths cannot overflow).
        let (name_ptrs, parents, t, r, sc, ibm, off) = unsafe {
            (
                ptr::slice(names, n, "names")?,
                ptr::slice(parents, n, "parents")?,
                required_floats(rest_translations, 3 * n, "rest_translations")?,
                required_floats(rest_rotations, 4 * n, "rest_rotations")?,
                floats(rest_scales, 3 * n, "rest_scales")?,
                floats(inverse_bind_matrices, 16 * n, "inverse_bind_matrices")?,
                floats(parent_offsets, 16 * n, "parent_offsets")?,
            )
        };
        let mut joint_names = Vec::with_capacity(n);
        for (i, &p) in name_ptrs.iter().enumerate() {
            if p.is_null() {
                return Err(fail(
                    dfn_status::DFN_ERR_NULL,
                    format_args!("argument 'names': names[{i}] is NULL"),
                ));
            }
            // SAFETY: non-NULL, and NUL-terminated by the caller's contract above.
            let c = unsafe { CStr::from_ptr(p) };
            let name = c.to_str().map_err(|e| {
                fail(
                    dfn_status::DFN_ERR_INVALID_ARG,
                    format_args!(
                        "names[{i}] is not valid UTF-8 (at byte {})",
                        e.valid_up_to()
                    ),
                )
            })?;
            joint_names.push(name);
        }
        let mut parent_of = Vec::with_capacity(n);
        for (i, &p) in parents.iter().enumerate() {
            parent_of.push(match p {
                -1 => None,
                p if p >= 0 => Some(p as usize),
                p => {
                    return Err(fail(
                        dfn_status::DFN_ERR_INVALID_ARG,
                        format_args!("parents[{i}] is {p}: -1 for a root, otherwise 0..{n}"),
                    ));
                }
            });
        }
        let rest: Vec<Trs> = (0..n)
            .map(|j| {
                let v3 = |a: &[f32]| [a[3 * j], a[3 * j + 1], a[3 * j + 2]];
                Trs {
                    translation: v3(t),
                    rotation: [r[4 * j], r[4 * j + 1], r[4 * j + 2], r[4 * j + 3]],
                    scale: sc.map_or([1.0; 3], v3),
                }
            })
            .collect();
        let ibm = ibm.map(matrices);
        let off = off.map(matrices);
        let rig = Rig::with_parent_offsets(
            &joint_names,
            &parent_of,
            &rest,
            ibm.as_deref(),
            off.as_deref(),
        )
        .map_err(|e| match e {
            BindError::Rig(_) => fail(dfn_status::DFN_ERR_INVALID_ARG, format_args!("{e}")),
            e => bind_failure(e),
        })?;
        let map = bone_map(a.bone_map)?;
        let b =
            RigBinding::new(&rig, a.model.inner.skeleton(), map.as_ref()).map_err(bind_failure)?;
        store(a.out, with_feet(b, a.model)?, None);
        Ok(())
    })
}

/// Release a rig handle. NULL is ignored. Scratches made from the rig may still be freed
/// afterwards (they keep the binding's memory until then).
///
/// # Safety
/// `rig` must be NULL or a handle from `dfn_rig_load_*` or `dfn_rig_new` not freed before; it
/// must not be used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_free(rig: *mut dfn_rig) {
    // SAFETY: NULL or a live handle from its constructor (the caller's contract).
    unsafe { ptr::free_box(rig) }
}

/// Store the number of joints of the rig in `*count` (the length of every per-joint buffer of
/// the rig functions, in the rig's joint order: for a glTF rig the order of the skin's
/// `joints`, for `dfn_rig_new` the order of its arrays).
///
/// # Safety
/// `rig` must be a live rig handle; `count` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_joint_count(rig: *const dfn_rig, count: *mut usize) -> dfn_status {
    run("dfn_rig_joint_count", || {
        // SAFETY: the caller's contract above.
        let (r, count) = unsafe { (arg(rig, "rig")?, out(count, "count")?) };
        count.write(r.inner.joint_count());
        Ok(())
    })
}

/// Copy the name of joint `index` (for a glTF rig its node's name, made unique and
/// non-empty: `joint<i>` when unnamed, `name#<i>` when repeated) into `buf` (`len` bytes),
/// under the string-copy rules of `dfn_last_error_message`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (index out of range),
/// `DFN_ERR_BUFFER_TOO_SMALL` (`*written` = size needed).
///
/// # Safety
/// `rig` must be a live rig handle; `buf` valid for writes of `len` bytes (or NULL with `len`
/// 0); `written` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_joint_name(
    rig: *const dfn_rig,
    index: usize,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    run("dfn_rig_joint_name", || {
        // SAFETY: the caller's contract above.
        let (r, written) = unsafe { (arg(rig, "rig")?, out(written, "written")?) };
        let joints = r.inner.rig().joints();
        let j = joints
            .get(index)
            .ok_or_else(|| index_out_of_range(index, joints.len()))?;
        // SAFETY: the caller's contract above.
        unsafe { copy_string_out(&j.name, buf, len, written, "joint name") }
    })
}

/// Write the parent of every joint into `parents` (`capacity` entries, at least the joint
/// count): the index of its parent joint (for a glTF rig its nearest ancestor that is a joint
/// of the skin), or `-1` for a root joint (a rig may have several). Unlike the model's
/// skeleton, the rig's joint order need not put parents first: a parent may have a larger
/// index.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `rig` must be a live rig handle; `parents` valid for writes of `capacity` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_joint_parents(
    rig: *const dfn_rig,
    parents: *mut i32,
    capacity: usize,
) -> dfn_status {
    run("dfn_rig_joint_parents", || {
        // SAFETY: the caller's contract above.
        let (r, buf) = unsafe {
            (
                arg(rig, "rig")?,
                ptr::slice_mut(parents, capacity, "parents")?,
            )
        };
        let joints = r.inner.rig().joints();
        let dst = buf
            .get_mut(..joints.len())
            .ok_or_else(|| too_small("parents", "entries", joints.len(), capacity))?;
        for (d, j) in dst.iter_mut().zip(joints) {
            // At most `Rig::MAX_JOINTS` joints, so the index fits.
            *d = j.parent.map_or(-1, |p| p as i32);
        }
        Ok(())
    })
}

/// Write the rest local transform of every joint (for a glTF rig its node's TRS in the file;
/// rotations normalised) into `joints` (`capacity` transforms, at least the joint count).
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `rig` must be a live rig handle; `joints` valid for writes of `capacity` transforms.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_rest_pose(
    rig: *const dfn_rig,
    joints: *mut dfn_trs,
    capacity: usize,
) -> dfn_status {
    run("dfn_rig_rest_pose", || {
        // SAFETY: the caller's contract above; `dfn_trs` has the layout of `Trs` (asserted at
        // compile time above).
        let (r, buf) = unsafe {
            (
                arg(rig, "rig")?,
                ptr::slice_mut(joints.cast::<Trs>(), capacity, "joints")?,
            )
        };
        let src = r.inner.rig().joints();
        let dst = buf
            .get_mut(..src.len())
            .ok_or_else(|| too_small("joints", "transforms", src.len(), capacity))?;
        for (d, j) in dst.iter_mut().zip(src) {
            *d = j.rest;
        }
        Ok(())
    })
}

/// Copy the VRM humanoid bone name that joint `index` is mapped to (`"hips"`,
/// `"leftUpperArm"`, ...; see docs/retarget.md), or an empty string for a joint that is not
/// mapped, into `buf` (`len` bytes), under the string-copy rules of `dfn_last_error_message`.
///
/// Mapped joints are the ones `dfn_rig_apply` turns to follow the model's joints. The other
/// joints below the hips (extra spine or twist bones, fingers) keep their rest local rotation
/// and move with their parents; joints not below the hips keep their rest pose.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (index out of range),
/// `DFN_ERR_BUFFER_TOO_SMALL` (`*written` = size needed).
///
/// # Safety
/// `rig` must be a live rig handle; `buf` valid for writes of `len` bytes (or NULL with `len`
/// 0); `written` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_joint_bone(
    rig: *const dfn_rig,
    index: usize,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    run("dfn_rig_joint_bone", || {
        // SAFETY: the caller's contract above.
        let (r, written) = unsafe { (arg(rig, "rig")?, out(written, "written")?) };
        let n = r.inner.joint_count();
        if index >= n {
            return Err(index_out_of_range(index, n));
        }
        let name = r
            .inner
            .humanoid_map()
            .bone_of(index)
            .map_or("", |b| b.vrm_name());
        // SAFETY: the caller's contract above.
        unsafe { copy_string_out(name, buf, len, written, "bone name") }
    })
}

/// Store the joint index of the hips (the root of the joints `dfn_rig_apply` drives) in
/// `*index`.
///
/// # Safety
/// `rig` must be a live rig handle; `index` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_hips_joint(rig: *const dfn_rig, index: *mut usize) -> dfn_status {
    run("dfn_rig_hips_joint", || {
        // SAFETY: the caller's contract above.
        let (r, index) = unsafe { (arg(rig, "rig")?, out(index, "index")?) };
        index.write(r.inner.hips_joint());
        Ok(())
    })
}

/// Store the root-motion scale in `*scale`: the rig's leg length over the model skeleton's
/// when the model has foot contacts (docs/retarget.md, "Feet"), else the rig's hip height
/// over the model skeleton's. `dfn_rig_apply` multiplies the model's root motion by it.
///
/// # Safety
/// `rig` must be a live rig handle; `scale` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_root_scale(rig: *const dfn_rig, scale: *mut f32) -> dfn_status {
    run("dfn_rig_root_scale", || {
        // SAFETY: the caller's contract above.
        let (r, scale) = unsafe { (arg(rig, "rig")?, out(scale, "scale")?) };
        scale.write(r.inner.root_scale());
        Ok(())
    })
}

/// Store in `*index` the index of the glTF skin the rig was bound from (the humanoid one when
/// `dfn_rig_load_*` got a NULL `skin_name`; docs/retarget.md, "Conventions"), or `SIZE_MAX`
/// for a rig made by `dfn_rig_new`.
///
/// # Safety
/// `rig` must be a live rig handle; `index` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_skin(rig: *const dfn_rig, index: *mut usize) -> dfn_status {
    run("dfn_rig_skin", || {
        // SAFETY: the caller's contract above.
        let (r, index) = unsafe { (arg(rig, "rig")?, out(index, "index")?) };
        index.write(r.skin.unwrap_or(usize::MAX));
        Ok(())
    })
}

/// Create working memory for `dfn_rig_apply` on `rig` (one per thread or per character; the
/// only allocation of driving a rig). On success stores the handle in `*out`.
///
/// Errors: `DFN_ERR_NULL`.
///
/// # Safety
/// `rig` must be a live rig handle; `out` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_scratch_new(
    rig: *const dfn_rig,
    out: *mut *mut dfn_rig_scratch,
) -> dfn_status {
    run("dfn_rig_scratch_new", || {
        // SAFETY: the caller's contract above.
        let (r, out) = unsafe { (arg(rig, "rig")?, ptr::out(out, "out")?) };
        let b = &r.inner;
        out.write(Box::into_raw(Box::new(dfn_rig_scratch {
            rig: b.clone(),
            sc: b.scratch(),
            pose: vec![Transform::IDENTITY; b.retarget().source().len()],
        })));
        Ok(())
    })
}

/// Release a scratch handle (and its reference to the rig). NULL is ignored.
///
/// # Safety
/// `scratch` must be NULL or a handle from `dfn_rig_scratch_new` not freed before; it must not
/// be used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_rig_scratch_free(scratch: *mut dfn_rig_scratch) {
    // SAFETY: NULL or a live handle from its constructor (the caller's contract).
    unsafe { ptr::free_box(scratch) }
}

/// Retarget the character's pose onto the rig: write every joint's local transform into
/// `out_local` (`capacity` transforms, at least `dfn_rig_joint_count`; the rig's joint order)
/// and, when `out_skinning` is not NULL, its skinning matrix into `out_skinning`
/// (`skinning_capacity` matrices of 16 floats, at least the joint count).
///
/// - `alpha`: the pose interpolated between the previous tick (`alpha` 0) and the current
///   tick (`alpha` 1), exactly as `dfn_character_interpolated_pose` gives it (pass
///   `dfn_character_alpha`). It is clamped to `[0, 1]`: 0 and below give the previous tick's
///   pose, 1 and above the current tick's.
/// - Local transforms: mapped joints are turned so their bones point like the model's; the
///   hips also get the root motion (scaled by `dfn_rig_root_scale`) in their parent's frame;
///   every joint keeps its rest translation and scale (except the hips' translation); joints
///   not below the hips keep their rest transform. Set them as the joints' (glTF: nodes')
///   local TRS. For a model with foot contacts (the bundled models) the rig was bound with
///   them: the hips are placed from the rig's own legs, each ankle follows the model's by a
///   two-bone leg IK, and the feet the character's foot lock pins are put on the rig's ground
///   (docs/retarget.md, "Feet").
/// - Skinning matrices: `joint world * inverse bind matrix`, column-major, in the rig's space
///   (for a glTF rig the scene space of the file: a skinned mesh node's own transform is not
///   applied, as glTF specifies), so the root motion is in them: upload them as the skin's
///   joint matrices.
///
/// `scratch` must have been made for this `rig`; the character's model must have the
/// skeleton of the model the rig was bound to. Allocation-free, also when it fails.
///
/// Errors (nothing is written): `DFN_ERR_NULL` (`rig`, `scratch`, `character` or `out_local`),
/// `DFN_ERR_INVALID_ARG` (`alpha` NaN or infinite, a scratch of another rig, a character of
/// a model with another skeleton), `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `rig`, `scratch` and `character` must be live handles, `scratch` not in use by another
/// thread and `character` not being changed by another thread during the call; `out_local`
/// valid for writes of `capacity` transforms; `out_skinning` NULL or valid for writes of
/// `16 * skinning_capacity` floats. The output buffers must not overlap.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn dfn_rig_apply(
    rig: *const dfn_rig,
    scratch: *mut dfn_rig_scratch,
    character: *const dfn_character,
    alpha: f32,
    out_local: *mut dfn_trs,
    capacity: usize,
    out_skinning: *mut f32,
    skinning_capacity: usize,
) -> dfn_status {
    run("dfn_rig_apply", || {
        // SAFETY: the caller's contract above; `dfn_trs` has the layout of `Trs` (asserted at
        // compile time above), and `[f32; 16]` is 16 consecutive floats with the alignment of
        // `f32`.
        let (r, s, c, local, skin) = unsafe {
            (
                &arg(rig, "rig")?.inner,
                arg_mut(scratch, "scratch")?,
                &arg(character, "character")?.inner,
                ptr::slice_mut(out_local.cast::<Trs>(), capacity, "out_local")?,
                if out_skinning.is_null() {
                    None
                } else {
                    Some(ptr::slice_mut(
                        out_skinning.cast::<[f32; 16]>(),
                        skinning_capacity,
                        "out_skinning",
                    )?)
                },
            )
        };
        let alpha = check_alpha(alpha)?;
        if !Arc::ptr_eq(&s.rig, r) {
            return Err(fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!("'scratch' was made for another rig"),
            ));
        }
        if c.model().skeleton() != r.retarget().source() {
            return Err(fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!(
                    "the character's model has another skeleton than the model the rig was \
                     bound to"
                ),
            ));
        }
        // Checked here so that nothing is written on failure (`RigBinding::apply` checks the
        // sizes too, and writes only after every check has passed).
        let n = r.joint_count();
        if capacity < n {
            return Err(too_small("out_local", "transforms", n, capacity));
        }
        if let Some(sk) = &skin
            && sk.len() < n
        {
            return Err(too_small("out_skinning", "matrices", n, sk.len()));
        }
        let dfn_rig_scratch { sc, pose, .. } = s;
        let root = c.interpolated_pose(alpha, pose)?;
        // The character's pinned feet are planted on the rig's ground (a binding without
        // contacts ignores them).
        let mut planted = [false; MAX_FEET];
        for (i, p) in planted.iter_mut().enumerate() {
            *p = c.is_foot_pinned(i);
        }
        r.apply_planted(&root, pose, &planted, sc, local, skin)?;
        Ok(())
    })
}
