//! `dfn_character`: one stream of generated motion.

use crate::control::{control_from_c, dfn_control};
use crate::error::{Failure, dfn_status, fail};
use crate::model::{dfn_model, dfn_transform, too_small, unknown_seed_name};
use crate::ptr::{self, arg, arg_mut, out};
use crate::run;
use dfn_rt::{Character, CharacterOptions, Error, Start};
use std::ffi::c_char;

/// One character's stream of generated motion (opaque; owns a `dfn::Character`).
///
/// Thread safety: use a character from one thread at a time (it may move between threads, e.g.
/// a job system, with the usual happens-before of a hand-off). Different characters may run on
/// different threads at once, sharing one model.
/// Lifetime: created by `dfn_character_new`, freed by `dfn_character_free`. The character keeps
/// its model alive, so freeing the model first is safe.
/// Memory: everything it needs is allocated at creation; from then on advancing, ticking,
/// reading poses, priming, resetting, control and steering, snapshot and restore allocate
/// nothing, also when they fail.
pub struct dfn_character {
    pub(crate) inner: Character,
}

fn boxed(c: Character) -> *mut dfn_character {
    Box::into_raw(Box::new(dfn_character { inner: c }))
}

/// The failure for an unknown seed-state index, or the plain conversion of other errors.
fn seed_index_error(e: Error, index: usize, count: usize) -> Failure {
    match e {
        Error::UnknownSeedState => fail(
            dfn_status::DFN_ERR_UNKNOWN_SEED_STATE,
            format_args!("unknown seed state index {index} (the model has {count} seed states)"),
        ),
        e => e.into(),
    }
}

/// Most frames a priming prefix may hold (`dfn_character_prime`, the prefix of
/// `dfn_character_options`): 65536, over 36 minutes at 30 Hz. Priming runs the model's encoders
/// once per frame, so the cap bounds the time one call takes.
pub const DFN_MAX_PREFIX_FRAMES: usize = 65_536;

const _: () = assert!(DFN_MAX_PREFIX_FRAMES == dfn_rt::MAX_PREFIX_FRAMES);

/// A prefix as the runtime takes it: rotations and hips positions.
type Prefix<'a> = (&'a [[f32; 4]], &'a [[f32; 3]]);

/// Prefix arrays as the runtime takes them: `frames * joints` quaternions and `frames` hips
/// positions. `names` are the argument names for messages: rotations, hips, frames.
///
/// # Safety
/// `rotations` must be valid for reads of `frames * joints * 4` floats and `hips` of
/// `frames * 3` floats, unchanged during `'a`.
unsafe fn prefix<'a>(
    joints: usize,
    rotations: *const f32,
    hips: *const f32,
    frames: usize,
    names: [&'static str; 3],
) -> Result<Prefix<'a>, Failure> {
    if frames > DFN_MAX_PREFIX_FRAMES {
        return Err(fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!(
                "argument '{}' is {frames}, more than DFN_MAX_PREFIX_FRAMES ({DFN_MAX_PREFIX_FRAMES})",
                names[2]
            ),
        ));
    }
    // At most DFN_MAX_PREFIX_FRAMES * MAX_JOINTS quaternions: no overflow.
    let n = frames * joints;
    // SAFETY: the caller's contract above; `[f32; 4]` and `[f32; 3]` have the layout of 4 and
    // 3 consecutive floats, and the alignment of `f32`.
    unsafe {
        Ok((
            ptr::slice(rotations.cast::<[f32; 4]>(), n, names[0])?,
            ptr::slice(hips.cast::<[f32; 3]>(), frames, names[1])?,
        ))
    }
}

/// How a character starts and runs: given once to `dfn_character_new`. Fill it with
/// `dfn_character_options_default`, then set the fields you need:
///
/// ```c
/// dfn_character_options o;
/// dfn_character_options_default(&o);
/// o.seed_state_name = "walk";
/// o.rng_seed = 42;
/// dfn_character *c;
/// dfn_status s = dfn_character_new(model, &o, &c);
/// ```
///
/// The start is the prefix when `prefix_rotations` or `prefix_hips` is non-NULL, otherwise the
/// seed state `seed_state_name` when it is non-NULL, otherwise seed state `seed_state_index`.
/// Giving both a name and a prefix is `DFN_ERR_INVALID_ARG`. The struct may gain fields in a
/// later minor version (see `DFN_ABI_VERSION`): always start from the defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct dfn_character_options {
    /// Seed of the character's random number generator (default 0). The same model, options
    /// and seed give the same stream, bit for bit.
    pub rng_seed: u64,
    /// The seed state to start from, by index (default 0; see `dfn_model_seed_state_count`).
    /// Used when `seed_state_name` is NULL and no prefix is given.
    pub seed_state_index: usize,
    /// The seed state to start from, by name: a NUL-terminated UTF-8 string, or NULL (default)
    /// to use `seed_state_index`. Read only during `dfn_character_new`.
    pub seed_state_name: *const c_char,
    /// A prefix of motion to prime from instead of a seed state (see `dfn_character_prime`
    /// for the layout): `prefix_frames * joint_count * 4` floats, or NULL (default). Read only
    /// during `dfn_character_new`.
    pub prefix_rotations: *const f32,
    /// The prefix's hips positions: `prefix_frames * 3` floats, or NULL (default).
    pub prefix_hips: *const f32,
    /// Frames of the prefix, `1..=DFN_MAX_PREFIX_FRAMES` when a prefix is given (default 0).
    pub prefix_frames: usize,
    /// Scale on the sampled noise, `0..=10` (default 1: the model's own scales, see
    /// `dfn_model_sampling`; 0: its mean path). Can be changed later with
    /// `dfn_character_set_temperature`.
    pub temperature: f32,
    /// Non-zero (default 1): lock the feet to the ground (docs/foot-lock.md) when the model has
    /// foot-contact information; a model without it streams unlocked either way. 0: off. Can
    /// be changed later with `dfn_character_set_foot_lock`.
    pub foot_lock: i32,
    /// Most ticks one `dfn_character_advance` call runs, `1..=100000` (default 30). Can be
    /// changed later with `dfn_character_set_max_ticks_per_advance`.
    pub max_ticks_per_advance: u32,
    /// The command from the first tick on (see `dfn_control`; default: none, which every model
    /// accepts; a model without control accepts only that). Can be changed later with
    /// `dfn_character_set_control`.
    pub control: dfn_control,
    /// Non-zero (default 1): command tracking, which corrects the velocity and turn commands by
    /// what the root achieves so that a steady command is met (docs/control.md). 0: the
    /// commands reach the model as given. Can be changed later with
    /// `dfn_character_set_command_tracking`.
    pub command_tracking: i32,
}

impl Default for dfn_character_options {
    fn default() -> Self {
        let d = dfn_rt::CharacterOptions::default();
        dfn_character_options {
            rng_seed: d.rng_seed,
            seed_state_index: 0,
            seed_state_name: std::ptr::null(),
            prefix_rotations: std::ptr::null(),
            prefix_hips: std::ptr::null(),
            prefix_frames: 0,
            temperature: d.temperature,
            foot_lock: d.foot_lock as i32,
            max_ticks_per_advance: d.max_ticks_per_advance,
            control: d.control.into(),
            command_tracking: d.command_tracking as i32,
        }
    }
}

/// Fill `*options` with the defaults: seed state 0, RNG seed 0, temperature 1, foot lock on,
/// 30 ticks per advance, no name, no prefix, no control, command tracking on. Overwrites every
/// field.
///
/// Errors: `DFN_ERR_NULL`.
///
/// # Safety
/// `options` must be valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_options_default(
    options: *mut dfn_character_options,
) -> dfn_status {
    run("dfn_character_options_default", || {
        // SAFETY: the caller's contract above.
        let o = unsafe { out(options, "options")? };
        o.write(dfn_character_options::default());
        Ok(())
    })
}

/// Create a character of `model` set up by `*options` (see `dfn_character_options`): it
/// starts from a seed state (the first tick has run, so a pose is available at once) or is
/// primed from a prefix (the pose is the prefix's last frame), with the options' RNG seed,
/// temperature, foot lock, tick cap and control. Allocates the character's memory (the only
/// allocation of its life). On success stores the handle in `*out` (free it with
/// `dfn_character_free`).
///
/// Errors: `DFN_ERR_NULL` (also for one prefix pointer NULL and the other not),
/// `DFN_ERR_UNKNOWN_SEED_STATE` (the message lists the model's seed states for a name),
/// `DFN_ERR_INVALID_ARG` (temperature or tick cap out of range, a name not UTF-8, both a name
/// and a prefix, `prefix_frames` 0 or more than `DFN_MAX_PREFIX_FRAMES`, a control the model
/// cannot take: see `dfn_character_set_control`), `DFN_ERR_NON_FINITE` (the prefix holds NaN,
/// infinity or a zero quaternion; the control a NaN or infinite value).
///
/// # Safety
/// `model` must be a live model handle; `options` valid for a read of a
/// `dfn_character_options` whose non-NULL pointers are valid as its fields document; `out`
/// valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_new(
    model: *const dfn_model,
    options: *const dfn_character_options,
    out: *mut *mut dfn_character,
) -> dfn_status {
    run("dfn_character_new", || {
        // SAFETY: the caller's contract above.
        let (m, o, out) = unsafe {
            (
                arg(model, "model")?,
                *arg(options, "options")?,
                ptr::out(out, "out")?,
            )
        };
        let has_prefix = !o.prefix_rotations.is_null() || !o.prefix_hips.is_null();
        if has_prefix && !o.seed_state_name.is_null() {
            return Err(fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!(
                    "invalid argument: options give both a seed state name and a prefix; \
                     give at most one"
                ),
            ));
        }
        let start = if has_prefix {
            let names = [
                "options.prefix_rotations",
                "options.prefix_hips",
                "options.prefix_frames",
            ];
            // SAFETY: the caller's contract above.
            let (rotations, hips) = unsafe {
                prefix(
                    m.inner.joint_count(),
                    o.prefix_rotations,
                    o.prefix_hips,
                    o.prefix_frames,
                    names,
                )?
            };
            Start::Prefix { rotations, hips }
        } else if !o.seed_state_name.is_null() {
            // SAFETY: the caller's contract above.
            Start::SeedStateName(unsafe {
                ptr::utf8(o.seed_state_name, "options.seed_state_name")?
            })
        } else {
            Start::SeedState(o.seed_state_index)
        };
        let options = CharacterOptions {
            start,
            rng_seed: o.rng_seed,
            temperature: o.temperature,
            foot_lock: o.foot_lock != 0,
            max_ticks_per_advance: o.max_ticks_per_advance,
            control: control_from_c(&o.control, &m.inner, "options.control")?,
            command_tracking: o.command_tracking != 0,
        };
        let c = Character::new(m.inner.clone(), &options).map_err(|e| match (e, start) {
            (Error::UnknownSeedState, Start::SeedStateName(name)) => {
                unknown_seed_name(&m.inner, name)
            }
            (e, _) => seed_index_error(e, o.seed_state_index, m.inner.seed_state_count()),
        })?;
        out.write(boxed(c));
        Ok(())
    })
}

/// Release a character handle (and its reference to the model). NULL is ignored.
///
/// # Safety
/// `character` must be NULL or a handle from `dfn_character_new` not freed before; it must not
/// be used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_free(character: *mut dfn_character) {
    // SAFETY: NULL or a live handle from its constructor (the caller's contract).
    unsafe { ptr::free_box(character) }
}

/// Restart from seed state `seed_state_index` with RNG seed `rng_seed`: GRU state from the
/// model, root at the origin facing +Z, tick counter 0, then run the first tick. Keeps the
/// temperature, the foot lock, the tick cap, the control and the steering. Allocation-free. On
/// failure the character is unchanged.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_UNKNOWN_SEED_STATE`.
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_reset(
    character: *mut dfn_character,
    seed_state_index: usize,
    rng_seed: u64,
) -> dfn_status {
    run("dfn_character_reset", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        let count = c.model().seed_state_count();
        c.reset(seed_state_index, rng_seed)
            .map_err(|e| seed_index_error(e, seed_state_index, count))
    })
}

/// Prime the stream from a prefix of `frames` frames of motion on the model's canonical
/// skeleton (frames at the model rate) and restart the RNG with `rng_seed`.
///
/// Layout: `rotations` holds `frames * joint_count` local joint rotations `[x, y, z, w]`,
/// frame-major (frame 0's joints 0..J-1, then frame 1's...), where joint 0's rotation is the
/// hips' *world* rotation; `hips` holds `frames` world hips positions `[x, y, z]` (metres,
/// Y up). The GRU state is rebuilt from the prefix (the model's posterior sees no control over
/// it); the current pose becomes the prefix's last frame and the root continues from it. The
/// control and steering are kept. Allocation-free.
///
/// Errors (the character is then unchanged): `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (`frames`
/// 0 or more than `DFN_MAX_PREFIX_FRAMES`), `DFN_ERR_NON_FINITE` (NaN, infinity or a zero
/// quaternion; the message names the first bad frame).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread; `rotations`
/// valid for reads of `frames * joint_count * 4` floats, `hips` of `frames * 3` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_prime(
    character: *mut dfn_character,
    rotations: *const f32,
    hips: *const f32,
    frames: usize,
    rng_seed: u64,
) -> dfn_status {
    run("dfn_character_prime", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        // SAFETY: the caller's contract above.
        let (rot, hips) = unsafe {
            prefix(
                c.model().joint_count(),
                rotations,
                hips,
                frames,
                ["rotations", "hips", "frames"],
            )?
        };
        Ok(c.prime(rot, hips, rng_seed)?)
    })
}

/// Add `dt` seconds of wall time and run every tick that became due, at most the tick cap
/// (`dfn_character_set_max_ticks_per_advance`, default 30; time beyond it is dropped). Stores
/// the number of ticks run in `*ticks_run`. Call once per game frame. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (`dt` negative, NaN or infinite; nothing
/// changes).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread; `ticks_run` valid
/// for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_advance(
    character: *mut dfn_character,
    dt: f64,
    ticks_run: *mut u32,
) -> dfn_status {
    run("dfn_character_advance", || {
        // SAFETY: the caller's contract above.
        let (c, n) = unsafe {
            (
                &mut arg_mut(character, "character")?.inner,
                out(ticks_run, "ticks_run")?,
            )
        };
        n.write(c.advance(dt)?);
        Ok(())
    })
}

/// Run exactly one tick now, independent of the accumulated time (e.g. for offline generation
/// or a host that keeps its own fixed-step clock). Allocation-free.
///
/// Errors: `DFN_ERR_NULL`.
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_tick(character: *mut dfn_character) -> dfn_status {
    run("dfn_character_tick", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        c.tick();
        Ok(())
    })
}

/// Store the render-time interpolation factor in `*alpha`: the time accumulated since the last
/// tick as a fraction of a tick, in `[0, 1)` (never 1: at most the largest float below 1, also
/// when the fraction rounds to 1). Pass it to `dfn_character_interpolated_pose`.
///
/// # Safety
/// `character` must be a live character handle; `alpha` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_alpha(
    character: *const dfn_character,
    alpha: *mut f32,
) -> dfn_status {
    run("dfn_character_alpha", || {
        // SAFETY: the caller's contract above.
        let (c, a) = unsafe { (&arg(character, "character")?.inner, out(alpha, "alpha")?) };
        a.write(c.alpha());
        Ok(())
    })
}

/// Store the length of one tick in seconds (1 / the model rate) in `*seconds`.
///
/// # Safety
/// `character` must be a live character handle; `seconds` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_tick_seconds(
    character: *const dfn_character,
    seconds: *mut f64,
) -> dfn_status {
    run("dfn_character_tick_seconds", || {
        // SAFETY: the caller's contract above.
        let (c, s) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(seconds, "seconds")?,
            )
        };
        s.write(c.tick_seconds());
        Ok(())
    })
}

/// Store the number of ticks run since the last creation, reset or priming in `*ticks`.
///
/// # Safety
/// `character` must be a live character handle; `ticks` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_ticks(
    character: *const dfn_character,
    ticks: *mut u64,
) -> dfn_status {
    run("dfn_character_ticks", || {
        // SAFETY: the caller's contract above.
        let (c, t) = unsafe { (&arg(character, "character")?.inner, out(ticks, "ticks")?) };
        t.write(c.ticks());
        Ok(())
    })
}

/// Store in `*ticks` the number of ticks that faulted since the last reset or priming (a
/// health counter; 0 for a sound model): a decoded rotation that was not finite (the previous
/// tick's was kept), a root step not finite or beyond any motion (the character stood still
/// that tick), or a GRU state out of its range (the character went on from the model's first
/// seed state). No call ever returns a non-finite or exploded value (docs/reliability.md).
///
/// # Safety
/// `character` must be a live character handle; `ticks` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_fault_ticks(
    character: *const dfn_character,
    ticks: *mut u64,
) -> dfn_status {
    run("dfn_character_fault_ticks", || {
        // SAFETY: the caller's contract above.
        let (c, t) = unsafe { (&arg(character, "character")?.inner, out(ticks, "ticks")?) };
        t.write(c.fault_ticks());
        Ok(())
    })
}

/// Store the joint count of the character's model in `*count` (the size of every pose buffer).
///
/// # Safety
/// `character` must be a live character handle; `count` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_joint_count(
    character: *const dfn_character,
    count: *mut usize,
) -> dfn_status {
    run("dfn_character_joint_count", || {
        // SAFETY: the caller's contract above.
        let (c, n) = unsafe { (&arg(character, "character")?.inner, out(count, "count")?) };
        n.write(c.model().joint_count());
        Ok(())
    })
}

/// Copy the current tick's pose: the local transform of every joint into `joints` (`capacity`
/// transforms, at least the joint count; canonical joint order) and the root transform into
/// `*root`.
///
/// Joint 0 (hips) is relative to the root transform; every other joint to its parent, with
/// `translation` = its bone offset. The root transform is the ground point under the hips in
/// the world, with a yaw-only rotation. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `character` must be a live character handle; `joints` valid for writes of `capacity`
/// transforms; `root` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_pose(
    character: *const dfn_character,
    joints: *mut dfn_transform,
    capacity: usize,
    root: *mut dfn_transform,
) -> dfn_status {
    run("dfn_character_pose", || {
        // SAFETY: the caller's contract above.
        let (c, buf, root) = unsafe {
            (
                &arg(character, "character")?.inner,
                ptr::slice_mut(joints, capacity, "joints")?,
                out(root, "root")?,
            )
        };
        let pose = c.pose();
        let dst = buf
            .get_mut(..pose.len())
            .ok_or_else(|| too_small("joints", "transforms", pose.len(), capacity))?;
        for (d, s) in dst.iter_mut().zip(pose) {
            *d = (*s).into();
        }
        root.write(c.root_transform().into());
        Ok(())
    })
}

/// Check an interpolation factor and clamp it to `[0, 1]` (0 and below: the previous tick's
/// pose, 1 and above: the current tick's); NaN and infinities are `DFN_ERR_INVALID_ARG`. Every
/// export taking an `alpha` uses it, so they agree at and beyond the ends.
pub(crate) fn check_alpha(alpha: f32) -> Result<f32, Failure> {
    if alpha.is_finite() {
        // Not `clamp`: it keeps -0.0, which is "below 0" too.
        Ok(if alpha <= 0.0 { 0.0 } else { alpha.min(1.0) })
    } else {
        Err(fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!("alpha must be finite (clamped to [0, 1]), got {alpha}"),
        ))
    }
}

/// Write the pose interpolated between the previous tick and the current tick into `joints`
/// (`capacity` transforms, at least the joint count) and the interpolated root transform into
/// `*root`. `alpha` is clamped to `[0, 1]`: 0 and below give the previous tick's pose and root,
/// 1 and above the current tick's (bit for bit what `dfn_character_pose` gives); NaN and
/// infinities are `DFN_ERR_INVALID_ARG`. Rendering with `alpha = dfn_character_alpha()` gives
/// smooth motion one tick behind the simulation. Rotations are blended by normalised lerp
/// along the short arc. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (`alpha` NaN or infinite),
/// `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `character` must be a live character handle; `joints` valid for writes of `capacity`
/// transforms; `root` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_interpolated_pose(
    character: *const dfn_character,
    alpha: f32,
    joints: *mut dfn_transform,
    capacity: usize,
    root: *mut dfn_transform,
) -> dfn_status {
    run("dfn_character_interpolated_pose", || {
        // SAFETY: the caller's contract above; `dfn_transform` has the layout of
        // `dfn::Transform` (asserted at compile time in model.rs), so the buffer can be handed
        // to the runtime as its own type.
        let (c, buf, root) = unsafe {
            (
                &arg(character, "character")?.inner,
                ptr::slice_mut(joints.cast::<dfn_rt::Transform>(), capacity, "joints")?,
                out(root, "root")?,
            )
        };
        root.write(c.interpolated_pose(check_alpha(alpha)?, buf)?.into());
        Ok(())
    })
}

/// Write the world-space position of every joint of the current tick into `xyz` as
/// `[x, y, z]` triples (metres, Y up; `capacity_joints` triples, i.e. `3 * capacity_joints`
/// floats, at least the joint count). Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `character` must be a live character handle; `xyz` valid for writes of
/// `3 * capacity_joints` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_world_positions(
    character: *const dfn_character,
    xyz: *mut f32,
    capacity_joints: usize,
) -> dfn_status {
    run("dfn_character_world_positions", || {
        // SAFETY: the caller's contract above; `[f32; 3]` is 3 consecutive floats with the
        // alignment of `f32`.
        let (c, buf) = unsafe {
            (
                &arg(character, "character")?.inner,
                ptr::slice_mut(xyz.cast::<[f32; 3]>(), capacity_joints, "xyz")?,
            )
        };
        let w = c.world_positions();
        buf.get_mut(..w.len())
            .ok_or_else(|| too_small("xyz", "joint positions", w.len(), capacity_joints))?
            .copy_from_slice(w);
        Ok(())
    })
}

/// Store the noise temperature (1, the default, = the model's own sampling scales, see
/// `dfn_model_sampling`; 0 = its mean path; both latents' scales are multiplied by it) in
/// `*temperature`.
///
/// # Safety
/// `character` must be a live character handle; `temperature` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_temperature(
    character: *const dfn_character,
    temperature: *mut f32,
) -> dfn_status {
    run("dfn_character_temperature", || {
        // SAFETY: the caller's contract above.
        let (c, t) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(temperature, "temperature")?,
            )
        };
        t.write(c.temperature());
        Ok(())
    })
}

/// Store the noise scales the character's next tick samples with in `*future` and
/// `*current`: the model's `dfn_model_sampling` while a velocity or turn command or a
/// steering directs it, else its `dfn_model_free_sampling`; times the temperature
/// (docs/control.md, "Sampling by mode").
///
/// # Safety
/// `character` must be a live character handle; `future` and `current` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_sampling(
    character: *const dfn_character,
    future: *mut f32,
    current: *mut f32,
) -> dfn_status {
    run("dfn_character_sampling", || {
        // SAFETY: the caller's contract above.
        let (c, f, cur) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(future, "future")?,
                out(current, "current")?,
            )
        };
        let s = c.sampling();
        f.write(s.future);
        cur.write(s.current);
        Ok(())
    })
}

/// Set the noise temperature; it must be finite and within `0..=10`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (nothing changes).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_temperature(
    character: *mut dfn_character,
    temperature: f32,
) -> dfn_status {
    run("dfn_character_set_temperature", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_temperature(temperature)?)
    })
}

/// Store whether the foot lock runs in `*enabled` (1 = on, 0 = off). It is on by default for a
/// model with foot-contact information: feet touching the ground are pinned (root refit and
/// two-bone leg IK, see docs/foot-lock.md).
///
/// # Safety
/// `character` must be a live character handle; `enabled` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_foot_lock(
    character: *const dfn_character,
    enabled: *mut i32,
) -> dfn_status {
    run("dfn_character_foot_lock", || {
        // SAFETY: the caller's contract above.
        let (c, e) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(enabled, "enabled")?,
            )
        };
        e.write(c.is_foot_lock_on() as i32);
        Ok(())
    })
}

/// Turn the foot lock on (`enabled` != 0) or off (0), from the next tick. Changing it releases
/// every pinned foot at once.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` when turning it on for a model without
/// foot-contact information (nothing changes).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_foot_lock(
    character: *mut dfn_character,
    enabled: i32,
) -> dfn_status {
    run("dfn_character_set_foot_lock", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_foot_lock(enabled != 0)?)
    })
}

/// Store in `*pinned` whether foot `foot` (0 = left, 1 = right for the bundled model) is pinned
/// to the ground this tick (1) or not (0; also when the lock is off or `foot` is out of
/// range). Useful for footstep events.
///
/// # Safety
/// `character` must be a live character handle; `pinned` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_foot_pinned(
    character: *const dfn_character,
    foot: u32,
    pinned: *mut i32,
) -> dfn_status {
    run("dfn_character_foot_pinned", || {
        // SAFETY: the caller's contract above.
        let (c, p) = unsafe { (&arg(character, "character")?.inner, out(pinned, "pinned")?) };
        p.write(c.is_foot_pinned(foot as usize) as i32);
        Ok(())
    })
}

/// Store the cap on ticks run by one `dfn_character_advance` call in `*max_ticks`.
///
/// # Safety
/// `character` must be a live character handle; `max_ticks` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_max_ticks_per_advance(
    character: *const dfn_character,
    max_ticks: *mut u32,
) -> dfn_status {
    run("dfn_character_max_ticks_per_advance", || {
        // SAFETY: the caller's contract above.
        let (c, n) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(max_ticks, "max_ticks")?,
            )
        };
        n.write(c.max_ticks_per_advance());
        Ok(())
    })
}

/// Set the cap on ticks run by one `dfn_character_advance` call (`1..=100000`; default 30).
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (nothing changes).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_max_ticks_per_advance(
    character: *mut dfn_character,
    max_ticks: u32,
) -> dfn_status {
    run("dfn_character_set_max_ticks_per_advance", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_max_ticks_per_advance(max_ticks)?)
    })
}

/// Store the size in bytes of a snapshot of this character in `*size` (fixed for a model).
///
/// # Safety
/// `character` must be a live character handle; `size` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_snapshot_size(
    character: *const dfn_character,
    size: *mut usize,
) -> dfn_status {
    run("dfn_character_snapshot_size", || {
        // SAFETY: the caller's contract above.
        let (c, s) = unsafe { (&arg(character, "character")?.inner, out(size, "size")?) };
        s.write(c.snapshot_len());
        Ok(())
    })
}

/// Copy the character's complete state (GRU state, RNG, accumulated time, counters, roots,
/// poses, settings, foot lock, control and steering) into `buf` (`len` bytes, at least
/// `dfn_character_snapshot_size`) and store the bytes written in `*written`. The bytes are
/// portable (little-endian) and carry the model's fingerprint and a checksum. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL` (nothing written).
///
/// # Safety
/// `character` must be a live character handle; `buf` valid for writes of `len` bytes;
/// `written` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_snapshot(
    character: *const dfn_character,
    buf: *mut u8,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    run("dfn_character_snapshot", || {
        // SAFETY: the caller's contract above.
        let (c, buf, written) = unsafe {
            (
                &arg(character, "character")?.inner,
                ptr::slice_mut(buf, len, "buf")?,
                out(written, "written")?,
            )
        };
        written.write(c.snapshot(buf)?);
        Ok(())
    })
}

/// Restore a state written by `dfn_character_snapshot` of a character of the same model
/// (`len` must be exactly the snapshot size). Continuing from a restored state reproduces the
/// original stream bit for bit. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_SNAPSHOT` (wrong length, magic, model, checksum or values;
/// the message gives the expected and the given length for a wrong length; the character is
/// unchanged).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread; `bytes` valid for
/// reads of `len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_restore(
    character: *mut dfn_character,
    bytes: *const u8,
    len: usize,
) -> dfn_status {
    run("dfn_character_restore", || {
        // SAFETY: the caller's contract above.
        let (c, bytes) = unsafe {
            (
                &mut arg_mut(character, "character")?.inner,
                ptr::slice(bytes, len, "bytes")?,
            )
        };
        Ok(c.restore(bytes)?)
    })
}
