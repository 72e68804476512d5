//! Where a character stands in the world: its exact root position, placing it, and its joint
//! positions relative to a point of the game's choosing (docs/reliability.md, "Far from the
//! origin").

use crate::character::dfn_character;
use crate::error::dfn_status;
use crate::model::too_small;
use crate::ptr::{self, arg, arg_mut};
use crate::run;

/// The largest distance (metres, along x or z) from the world origin a character may be
/// placed at (`dfn_character_set_position`): a million kilometres.
pub const DFN_MAX_WORLD_DISTANCE: f64 = 1.0e9;

const _: () = assert!(DFN_MAX_WORLD_DISTANCE == dfn_rt::MAX_WORLD_DISTANCE);

/// Write the current tick's root position in the world, exactly, into `xyz` (3 doubles:
/// x, y = 0, z; metres). `dfn_character_pose`'s root translation is the same rounded to
/// `float`. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`.
///
/// # Safety
/// `character` must be a live character handle; `xyz` valid for writes of 3 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_root_position(
    character: *const dfn_character,
    xyz: *mut f64,
) -> dfn_status {
    run("dfn_character_root_position", || {
        // SAFETY: the caller's contract above.
        let (c, buf) = unsafe {
            (
                &arg(character, "character")?.inner,
                ptr::slice_mut(xyz, 3, "xyz")?,
            )
        };
        buf.copy_from_slice(&c.root_position());
        Ok(())
    })
}

/// Move the character so that its current root stands at `(x, z)` on the ground (metres,
/// within `DFN_MAX_WORLD_DISTANCE` of the world origin), with its pinned feet and its next
/// tick: the motion goes on unchanged, only where it happens (spawning, teleporting). The
/// facing is kept; a steering target stays where it is in the world. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_NON_FINITE` (NaN or infinite), `DFN_ERR_INVALID_ARG`
/// (beyond `DFN_MAX_WORLD_DISTANCE`); nothing changes then.
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_position(
    character: *mut dfn_character,
    x: f64,
    z: f64,
) -> dfn_status {
    run("dfn_character_set_position", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_position(x, z)?)
    })
}

/// Write the world-space position of every joint of the current tick relative to `origin`
/// (3 doubles) into `xyz`, as `dfn_character_world_positions` does (`capacity_joints`
/// triples): each `world - origin`, computed in double precision and rounded once, so as
/// precise far from the world origin as near it when `origin` is near the character (a game
/// with a floating origin passes its own). Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_NON_FINITE` (`origin`), `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `character` must be a live character handle; `origin` valid for reads of 3 doubles; `xyz`
/// valid for writes of `3 * capacity_joints` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_world_positions_from(
    character: *const dfn_character,
    origin: *const f64,
    xyz: *mut f32,
    capacity_joints: usize,
) -> dfn_status {
    run("dfn_character_world_positions_from", || {
        // SAFETY: the caller's contract above; `[f32; 3]` is 3 consecutive floats with the
        // alignment of `f32`.
        let (c, o, buf) = unsafe {
            (
                &arg(character, "character")?.inner,
                ptr::slice(origin, 3, "origin")?,
                ptr::slice_mut(xyz.cast::<[f32; 3]>(), capacity_joints, "xyz")?,
            )
        };
        let j = c.world_positions().len();
        if buf.len() < j {
            return Err(too_small("xyz", "joint positions", j, capacity_joints));
        }
        Ok(c.world_positions_from([o[0], o[1], o[2]], buf)?)
    })
}
