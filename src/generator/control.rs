//! The control vector `c` the future prior and posterior take (`docs/control.md`): the style
//! one-hot and flag, the facing-frame velocity and flag, the turn rate and flag, with commands
//! clamped to the ranges the model's data supports.

use crate::model::ControlSpec;

/// Below this `hi` speed (m/s) a style has no locomotion in the data: it ignores velocity.
pub const MIN_LOCOMOTION_SPEED: f32 = 0.3;

/// The speed and turn ranges a command is clamped to: the style's, or the widest over all
/// styles when no style is given.
fn ranges(spec: &ControlSpec, style: Option<usize>) -> ([f32; 2], [f32; 2]) {
    match style.and_then(|i| spec.styles.get(i)) {
        Some(s) => (s.speed, s.turn),
        None => spec
            .styles
            .iter()
            .fold(([f32::INFINITY, 0.0], [0.0f32, 0.0f32]), |(sp, tu), s| {
                (
                    [sp[0].min(s.speed[0]), sp[1].max(s.speed[1])],
                    [tu[0].min(s.turn[0]), tu[1].max(s.turn[1])],
                )
            }),
    }
}

/// `velocity` (facing frame, m/s) with its speed scaled down to at most the range's `hi`
/// (its direction kept; also for speeds whose square overflows `f32`).
pub fn clamp_velocity(spec: &ControlSpec, style: Option<usize>, velocity: [f32; 2]) -> [f32; 2] {
    let hi = ranges(spec, style).0[1];
    // Scaled by the larger component first, so no square overflows: speed = m * n.
    let m = velocity[0].abs().max(velocity[1].abs());
    if !(m > 0.0 && m.is_finite()) {
        return velocity;
    }
    let (x, z) = (velocity[0] / m, velocity[1] / m);
    let n = (x * x + z * z).sqrt();
    if m > hi / n {
        let k = hi / n;
        [x * k, z * k]
    } else {
        velocity
    }
}

/// `turn` (rad/s) clamped to the range (by `max` and `min`: never panics, unlike
/// `f32::clamp`).
pub fn clamp_turn(spec: &ControlSpec, style: Option<usize>, turn: f32) -> f32 {
    let r = ranges(spec, style).1;
    turn.max(r[0]).min(r[1])
}

/// Whether `style` (or, with none, any style) has locomotion in the data.
pub fn has_locomotion(spec: &ControlSpec, style: Option<usize>) -> bool {
    ranges(spec, style).0[1] >= MIN_LOCOMOTION_SPEED
}

/// The commands the control vector encodes: `velocity` scaled down to the style's speed range
/// (dropped for a style without locomotion), `turn` clamped to its turn range.
pub fn clamped(
    spec: &ControlSpec,
    style: Option<usize>,
    velocity: Option<[f32; 2]>,
    turn: Option<f32>,
) -> (Option<[f32; 2]>, Option<f32>) {
    (
        velocity
            .filter(|_| has_locomotion(spec, style))
            .map(|v| clamp_velocity(spec, style, v)),
        turn.map(|w| clamp_turn(spec, style, w)),
    )
}

/// The style's top speed (m/s) and its widest turn rate (rad/s, by magnitude): the scales of
/// the runtime's command tracking (`docs/control.md`).
pub fn range_scales(spec: &ControlSpec, style: Option<usize>) -> [f32; 2] {
    let (speed, turn) = ranges(spec, style);
    [speed[1], turn[0].abs().max(turn[1].abs())]
}

/// Write the control vector for the given groups into `out` (length `spec.len()`). Values
/// must be finite and `style < spec.styles.len()` (the caller validates); commands are
/// clamped to the data's ranges ([`clamped`]). Allocation-free.
pub fn encode(
    spec: &ControlSpec,
    style: Option<usize>,
    velocity: Option<[f32; 2]>,
    turn: Option<f32>,
    out: &mut [f32],
) {
    let (velocity, turn) = clamped(spec, style, velocity, turn);
    write(spec, style, velocity, turn, out);
}

/// Write the control vector for commands taken as they are (no clamping: [`encode`] clamps
/// first). Values must be finite and `style < spec.styles.len()`. Allocation-free.
pub fn write(
    spec: &ControlSpec,
    style: Option<usize>,
    velocity: Option<[f32; 2]>,
    turn: Option<f32>,
    out: &mut [f32],
) {
    let k = spec.styles.len();
    out.fill(0.0);
    if let Some(i) = style.filter(|&i| i < k) {
        out[i] = 1.0;
        out[k] = 1.0;
    }
    if let Some(v) = velocity {
        out[k + 1] = v[0] / spec.velocity_scale;
        out[k + 2] = v[1] / spec.velocity_scale;
        out[k + 3] = 1.0;
    }
    if let Some(w) = turn {
        out[k + 4] = w / spec.turn_scale;
        out[k + 5] = 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_flags_and_clamping() {
        let spec = crate::fixture::control_spec();
        let mut c = vec![9.0; spec.len()];
        encode(&spec, None, None, None, &mut c);
        assert!(c.iter().all(|&v| v == 0.0));
        encode(&spec, Some(1), Some([0.0, 4.0]), Some(3.0), &mut c);
        // walk: speed clamped to 1.8 m/s, turn to 1.5 rad/s.
        assert_eq!(c, vec![0.0, 1.0, 1.0, 0.0, 0.9, 1.0, 1.5, 1.0]);
        // idle has no locomotion: velocity is ignored, turn is clamped to its range.
        encode(&spec, Some(0), Some([1.0, 1.0]), Some(-2.0), &mut c);
        assert_eq!(c, vec![1.0, 0.0, 1.0, 0.0, 0.0, 0.0, -0.5, 1.0]);
        // No style: the widest ranges.
        encode(&spec, None, Some([-1.0, 0.0]), None, &mut c);
        assert_eq!(c, vec![0.0, 0.0, 0.0, -0.5, 0.0, 1.0, 0.0, 0.0]);
    }
}
