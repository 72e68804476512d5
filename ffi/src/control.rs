//! Control (docs/control.md): a model's styles, a character's `dfn_control` (style, velocity,
//! turn; each optional) and its steering toward a point or along a direction. The Rust API's
//! `dfn::Control`, `dfn::Steering`, `Character::set_control` / `set_style_by_name` /
//! `set_steering` and `Model::style_*`, one to one.

use crate::character::dfn_character;
use crate::error::{Failure, dfn_status, fail};
use crate::model::dfn_model;
use crate::ptr::{self, arg, arg_mut, out};
use crate::{copy_string_out, run};
use dfn_rt::{Control, Model, Steering};
use std::ffi::c_char;

/// The `style` of a `dfn_control` that asks for no style.
pub const DFN_STYLE_NONE: i32 = -1;

/// `dfn_steering.kind`: no steering (the control's velocity and turn are used as given).
pub const DFN_STEERING_OFF: u32 = 0;
/// `dfn_steering.kind`: go to the ground point `xz` (`dfn_character_steer_toward`).
pub const DFN_STEERING_TOWARD: u32 = 1;
/// `dfn_steering.kind`: move along the direction `xz` (`dfn_character_steer_along`).
pub const DFN_STEERING_ALONG: u32 = 2;

/// Largest steering speed (m/s) `dfn_character_steer_toward` and `_steer_along` accept; the
/// style's speed range then clamps it.
pub const DFN_STEERING_MAX_SPEED: f32 = 20.0;

const _: () = assert!(DFN_STEERING_MAX_SPEED == Steering::MAX_SPEED);

/// What the game asks of a character of a controllable model (`dfn_model_style_count` > 0):
/// the Rust API's `dfn::Control`. Every group is optional; the default (`style` =
/// `DFN_STYLE_NONE`, both flags 0) asks for nothing, the model's free motion.
///
/// Conventions (docs/control.md): the facing frame has +z forward and +x to the character's
/// left (right-handed, Y up); turning is about +Y, positive = to the left seen from above.
/// 24 bytes, no padding.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct dfn_control {
    /// The style: an index into the model's styles (`dfn_model_style_index`,
    /// `dfn_model_style_name`), or `DFN_STYLE_NONE` (-1) for none.
    pub style: i32,
    /// Non-zero: `velocity` is a command; 0: no velocity command (`velocity` is ignored).
    pub has_velocity: i32,
    /// Root velocity in the character's facing frame, m/s: `[x, z]`, +z forward, +x to the
    /// character's left. Its speed is scaled down to the style's range
    /// (`dfn_model_style_ranges`); a style without locomotion in the data ignores it.
    pub velocity: [f32; 2],
    /// Non-zero: `turn` is a command; 0: no turn command (`turn` is ignored).
    pub has_turn: i32,
    /// Turn rate about +Y, rad/s (+ = turning left). Clamped to the style's range.
    pub turn: f32,
}

impl Default for dfn_control {
    fn default() -> Self {
        Control::NONE.into()
    }
}

impl From<Control> for dfn_control {
    fn from(c: Control) -> Self {
        dfn_control {
            // Style indices are below the model's style count (at most 64).
            style: c.style.map_or(DFN_STYLE_NONE, |i| i as i32),
            has_velocity: c.velocity.is_some() as i32,
            velocity: c.velocity.unwrap_or([0.0; 2]),
            has_turn: c.turn.is_some() as i32,
            turn: c.turn.unwrap_or(0.0),
        }
    }
}

/// A `dfn_control` as the runtime takes it, with the style index checked (`what` names the
/// argument in messages). NaN and range checks are the runtime's.
pub(crate) fn control_from_c(
    c: &dfn_control,
    model: &Model,
    what: &'static str,
) -> Result<Control, Failure> {
    let style = match c.style {
        DFN_STYLE_NONE => None,
        s if s < 0 => {
            return Err(fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!(
                    "invalid argument: {what}.style is {s}: neither a style index nor \
                     DFN_STYLE_NONE (-1)"
                ),
            ));
        }
        s => {
            let n = model.style_count();
            // A model without control reports that instead (from the runtime).
            if n > 0 && s as usize >= n {
                return Err(fail(
                    dfn_status::DFN_ERR_INVALID_ARG,
                    format_args!(
                        "invalid argument: unknown style index {s} in {what}.style (the model \
                         has {n} styles)"
                    ),
                ));
            }
            Some(s as usize)
        }
    };
    Ok(Control {
        style,
        velocity: (c.has_velocity != 0).then_some(c.velocity),
        turn: (c.has_turn != 0).then_some(c.turn),
    })
}

/// A character's steering as `dfn_character_steering` reports it: the Rust API's
/// `dfn::Steering`. 16 bytes, no padding.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct dfn_steering {
    /// `DFN_STEERING_OFF`, `DFN_STEERING_TOWARD` or `DFN_STEERING_ALONG`.
    pub kind: u32,
    /// TOWARD: the target point on the ground, world `[x, z]` (metres); ALONG: the world
    /// direction `[x, z]`; OFF: zero.
    pub xz: [f32; 2],
    /// Speed, m/s (OFF: 0).
    pub speed: f32,
}

impl From<Steering> for dfn_steering {
    fn from(s: Steering) -> Self {
        let (kind, xz, speed) = match s {
            Steering::Off => (DFN_STEERING_OFF, [0.0; 2], 0.0),
            Steering::Toward { target, speed } => (DFN_STEERING_TOWARD, target, speed),
            Steering::Along { direction, speed } => (DFN_STEERING_ALONG, direction, speed),
        };
        dfn_steering { kind, xz, speed }
    }
}

// The layouts the header promises.
const _: () = {
    use std::mem::size_of;
    assert!(size_of::<dfn_control>() == 24);
    assert!(size_of::<dfn_steering>() == 16);
};

/// The failure for an unknown style name, listing the model's styles.
pub(crate) fn unknown_style_name(m: &Model, name: &str) -> Failure {
    struct Names<'a>(&'a Model);
    impl std::fmt::Display for Names<'_> {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            for i in 0..self.0.style_count() {
                if i > 0 {
                    f.write_str(", ")?;
                }
                write!(f, "{:?}", self.0.style_name(i).unwrap_or(""))?;
            }
            Ok(())
        }
    }
    if m.style_count() == 0 {
        return fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!(
                "invalid argument: unknown style {name:?}: this model takes no control (it has \
                 no styles)"
            ),
        );
    }
    fail(
        dfn_status::DFN_ERR_INVALID_ARG,
        format_args!(
            "invalid argument: unknown style {name:?}; the model has: {}",
            Names(m)
        ),
    )
}

/// Store the number of styles of the model in `*count`: 0 for a model without control (such a
/// model takes no `dfn_control` other than the default and no steering).
///
/// # Safety
/// `model` must be a live model handle; `count` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_style_count(
    model: *const dfn_model,
    count: *mut usize,
) -> dfn_status {
    run("dfn_model_style_count", || {
        // SAFETY: the caller's contract above.
        let (m, count) = unsafe { (arg(model, "model")?, out(count, "count")?) };
        count.write(m.inner.style_count());
        Ok(())
    })
}

/// Copy the name of style `index` into `buf` (`len` bytes), under the string-copy rules of
/// `dfn_last_error_message`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (index out of range),
/// `DFN_ERR_BUFFER_TOO_SMALL` (`*written` = size needed).
///
/// # Safety
/// `model` must be a live model handle; `buf` valid for writes of `len` bytes (or NULL with
/// `len` 0); `written` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_style_name(
    model: *const dfn_model,
    index: usize,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    run("dfn_model_style_name", || {
        // SAFETY: the caller's contract above.
        let (m, written) = unsafe { (arg(model, "model")?, out(written, "written")?) };
        let name = m.inner.style_name(index).ok_or_else(|| {
            fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!(
                    "style index {index} is out of range (the model has {})",
                    m.inner.style_count()
                ),
            )
        })?;
        // SAFETY: the caller's contract above.
        unsafe { copy_string_out(name, buf, len, written, "style name") }
    })
}

/// Store the index of the style called `name` (NUL-terminated UTF-8) in `*index`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (not UTF-8, or no such style: the message
/// lists the model's styles).
///
/// # Safety
/// `model` must be a live model handle; `name` a NUL-terminated string; `index` valid for a
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_style_index(
    model: *const dfn_model,
    name: *const c_char,
    index: *mut usize,
) -> dfn_status {
    run("dfn_model_style_index", || {
        // SAFETY: the caller's contract above.
        let (m, name, index) = unsafe {
            (
                arg(model, "model")?,
                ptr::utf8(name, "name")?,
                out(index, "index")?,
            )
        };
        let i = m
            .inner
            .style_index(name)
            .ok_or_else(|| unknown_style_name(&m.inner, name))?;
        index.write(i);
        Ok(())
    })
}

/// Store what the model's data supports for style `index`: its speed range `[lo, hi]` (m/s) in
/// `speed[0..2]` and its turn-rate range `[lo, hi]` (rad/s, + = left) in `turn[0..2]`. Commands
/// are clamped to them (a speed above `hi` is scaled down to `hi`); a style whose `hi` speed is
/// below 0.3 m/s has no locomotion and ignores velocity commands.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (index out of range).
///
/// # Safety
/// `model` must be a live model handle; `speed` and `turn` valid for writes of 2 floats each.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_style_ranges(
    model: *const dfn_model,
    index: usize,
    speed: *mut f32,
    turn: *mut f32,
) -> dfn_status {
    run("dfn_model_style_ranges", || {
        // SAFETY: the caller's contract above.
        let (m, speed, turn) = unsafe {
            (
                arg(model, "model")?,
                ptr::slice_mut(speed, 2, "speed")?,
                ptr::slice_mut(turn, 2, "turn")?,
            )
        };
        let style = m
            .inner
            .control()
            .and_then(|c| c.styles.get(index))
            .ok_or_else(|| {
                fail(
                    dfn_status::DFN_ERR_INVALID_ARG,
                    format_args!(
                        "style index {index} is out of range (the model has {})",
                        m.inner.style_count()
                    ),
                )
            })?;
        speed.copy_from_slice(&style.speed);
        turn.copy_from_slice(&style.turn);
        Ok(())
    })
}

/// Store the model's style guidance in `*guidance` (docs/control.md: with a style given, the
/// future prior is pushed away from its style-free prediction by this factor; 0 = off, also
/// for a model without control). A property of the model file.
///
/// # Safety
/// `model` must be a live model handle; `guidance` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_style_guidance(
    model: *const dfn_model,
    guidance: *mut f32,
) -> dfn_status {
    run("dfn_model_style_guidance", || {
        // SAFETY: the caller's contract above.
        let (m, g) = unsafe { (arg(model, "model")?, out(guidance, "guidance")?) };
        g.write(m.inner.control().map_or(0.0, |c| c.style_guidance));
        Ok(())
    })
}

/// Ask for `*control` from the next tick on (see `dfn_control`; it is set at creation by
/// `dfn_character_options.control`). While steering, the steering's velocity and turn replace
/// the control's; the style is the control's. Allocation-free.
///
/// Errors (the character is then unchanged): `DFN_ERR_NULL`; `DFN_ERR_INVALID_ARG` for a model
/// without control (it takes only the default `dfn_control`) or a `style` that is neither a
/// style index nor `DFN_STYLE_NONE`; `DFN_ERR_NON_FINITE` for a NaN or infinite `velocity` or
/// `turn` whose flag is set.
///
/// # Safety
/// `character` must be a live character handle not in use by another thread; `control` valid
/// for a read.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_control(
    character: *mut dfn_character,
    control: *const dfn_control,
) -> dfn_status {
    run("dfn_character_set_control", || {
        // SAFETY: the caller's contract above.
        let (c, k) = unsafe {
            (
                &mut arg_mut(character, "character")?.inner,
                *arg(control, "control")?,
            )
        };
        let k = control_from_c(&k, c.model(), "control")?;
        Ok(c.set_control(k)?)
    })
}

/// Store the character's current control in `*control` (flags 0 and values 0 for absent
/// groups, `style` = `DFN_STYLE_NONE` for none).
///
/// # Safety
/// `character` must be a live character handle; `control` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_control(
    character: *const dfn_character,
    control: *mut dfn_control,
) -> dfn_status {
    run("dfn_character_control", || {
        // SAFETY: the caller's contract above.
        let (c, o) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(control, "control")?,
            )
        };
        o.write(c.control().into());
        Ok(())
    })
}

/// Set the control's style to the model's style called `name` (NUL-terminated UTF-8), keeping
/// its velocity and turn, from the next tick. Allocation-free.
///
/// Errors (the character is then unchanged): `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (a model
/// without control, a name not UTF-8 or none of the model's styles: the message lists them).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread; `name` a
/// NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_style_by_name(
    character: *mut dfn_character,
    name: *const c_char,
) -> dfn_status {
    run("dfn_character_set_style_by_name", || {
        // SAFETY: the caller's contract above.
        let (c, name) = unsafe {
            (
                &mut arg_mut(character, "character")?.inner,
                ptr::utf8(name, "name")?,
            )
        };
        if c.model().style_count() > 0 && c.model().style_index(name).is_none() {
            return Err(unknown_style_name(c.model(), name));
        }
        Ok(c.set_style_by_name(name)?)
    })
}

/// Steer toward the ground point `(x, z)` (world, metres) at `speed` m/s from the next tick on:
/// every tick, from where the character's root is, the direction to the point at the speed
/// (slowing down within 0.5 m of it, standing on it) becomes the velocity command in the
/// facing frame, and a turn toward it the turn command, both clamped to the style's ranges.
/// The control's style is kept. Allocation-free.
///
/// Errors (the steering is then unchanged): `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (a model
/// without control; `speed` NaN or outside `0..=DFN_STEERING_MAX_SPEED`),
/// `DFN_ERR_NON_FINITE` (`x` or `z` NaN or infinite).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_steer_toward(
    character: *mut dfn_character,
    x: f32,
    z: f32,
    speed: f32,
) -> dfn_status {
    run("dfn_character_steer_toward", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_steering(Steering::Toward {
            target: [x, z],
            speed,
        })?)
    })
}

/// Steer along the world direction `(dx, dz)` (any length but zero) at `speed` m/s from the
/// next tick on: the velocity command is the direction at the speed in the facing frame, the
/// turn command turns the facing toward it (speed 0 turns on the spot). The control's style is
/// kept. Allocation-free.
///
/// Errors (the steering is then unchanged): `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (a model
/// without control, a zero direction, `speed` NaN or outside `0..=DFN_STEERING_MAX_SPEED`),
/// `DFN_ERR_NON_FINITE` (`dx` or `dz` NaN or infinite).
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_steer_along(
    character: *mut dfn_character,
    dx: f32,
    dz: f32,
    speed: f32,
) -> dfn_status {
    run("dfn_character_steer_along", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_steering(Steering::Along {
            direction: [dx, dz],
            speed,
        })?)
    })
}

/// Stop steering: from the next tick the control's velocity and turn are used as given. Any
/// model accepts it. Allocation-free.
///
/// Errors: `DFN_ERR_NULL`.
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_steer_off(character: *mut dfn_character) -> dfn_status {
    run("dfn_character_steer_off", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        Ok(c.set_steering(Steering::Off)?)
    })
}

/// Store the character's current steering in `*steering` (see `dfn_steering`).
///
/// # Safety
/// `character` must be a live character handle; `steering` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_steering(
    character: *const dfn_character,
    steering: *mut dfn_steering,
) -> dfn_status {
    run("dfn_character_steering", || {
        // SAFETY: the caller's contract above.
        let (c, o) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(steering, "steering")?,
            )
        };
        o.write(c.steering().into());
        Ok(())
    })
}

/// Store whether command tracking runs in `*enabled` (1 = on, the default; 0 = off). Command
/// tracking corrects the velocity and turn commands by what the root achieves, so that a
/// steady command is met (docs/control.md).
///
/// # Safety
/// `character` must be a live character handle; `enabled` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_command_tracking(
    character: *const dfn_character,
    enabled: *mut i32,
) -> dfn_status {
    run("dfn_character_command_tracking", || {
        // SAFETY: the caller's contract above.
        let (c, e) = unsafe {
            (
                &arg(character, "character")?.inner,
                out(enabled, "enabled")?,
            )
        };
        e.write(c.is_command_tracking_on() as i32);
        Ok(())
    })
}

/// Turn command tracking on (`enabled` != 0) or off (0), from the next tick; turning it off
/// clears its corrections. Any model accepts it (a model without control has no commands to
/// track). Allocation-free.
///
/// Errors: `DFN_ERR_NULL`.
///
/// # Safety
/// `character` must be a live character handle not in use by another thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_character_set_command_tracking(
    character: *mut dfn_character,
    enabled: i32,
) -> dfn_status {
    run("dfn_character_set_command_tracking", || {
        // SAFETY: the caller's contract above.
        let c = unsafe { &mut arg_mut(character, "character")?.inner };
        c.set_command_tracking(enabled != 0);
        Ok(())
    })
}
