//! Command tracking (`docs/control.md`, "Runtime"): integral feedback from the root motion a
//! character achieves to the velocity and turn commands its future prior takes, so that a
//! steady command is met even where the model, left to itself, moves slower, faster or turns
//! less than asked.

use crate::generator::control::range_scales;
use crate::model::ControlSpec;
use crate::skeleton::{RootMotion, wrap_angle};

/// Integral gain (1/s): each second of an error of 1 m/s (or 1 rad/s) between the command
/// and the achieved root motion adds this much to the correction.
pub const TRACKING_GAIN: f32 = 1.5;

/// Largest corrections `[velocity, turn]`, as fractions of the style's top speed and of its
/// widest turn rate: the corrected speed stays within 1.5 times the data's top speed, the
/// corrected turn rate within twice its widest (measured best in `docs/models.md`: a larger
/// speed margin overshoots, a smaller turn margin leaves the turns short).
pub const TRACKING_LIMIT: [f32; 2] = [0.5, 1.0];

/// The absolute bounds `[velocity (m/s), turn (rad/s)]` of the corrections for `style`.
pub(crate) fn limits(spec: &ControlSpec, style: Option<usize>) -> [f32; 2] {
    let s = range_scales(spec, style);
    [TRACKING_LIMIT[0] * s[0], TRACKING_LIMIT[1] * s[1]]
}

/// The integral state of one character: what is added to its commands.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Tracking {
    /// Added to the (clamped) velocity command, facing frame, m/s.
    pub velocity: [f32; 2],
    /// Added to the (clamped) turn command, rad/s.
    pub turn: f32,
}

/// The root's velocity (facing frame of `prev`, m/s) and turn rate (rad/s) over one tick of
/// `dt` seconds from `prev` to `cur`.
pub(crate) fn achieved(prev: &RootMotion, cur: &RootMotion, dt: f32) -> ([f32; 2], f32) {
    let dx = cur.position[0] - prev.position[0];
    let dz = cur.position[2] - prev.position[2];
    let (s, c) = crate::math::sin_cos(prev.yaw);
    let v = [(c * dx - s * dz) / dt, (s * dx + c * dz) / dt];
    (v, wrap_angle(cur.yaw - prev.yaw) / dt)
}

impl Tracking {
    /// Integrate one tick of `dt` seconds: the clamped commands (`None`: that group is not
    /// commanded, and its correction is cleared) against what the root `achieved`, the
    /// corrections bounded by `limits` (`[velocity, turn]`, absolute). Non-finite inputs (a
    /// faulted tick) leave the state unchanged.
    pub fn update(
        &mut self,
        velocity: Option<[f32; 2]>,
        turn: Option<f32>,
        achieved: ([f32; 2], f32),
        dt: f32,
        limits: [f32; 2],
    ) {
        let k = TRACKING_GAIN * dt;
        let bound = |x: f32, l: f32| x.max(-l).min(l);
        match velocity {
            Some(v) => {
                for ((c, v), a) in self.velocity.iter_mut().zip(v).zip(achieved.0) {
                    let e = v - a;
                    if e.is_finite() {
                        *c = bound(*c + k * e, limits[0]);
                    }
                }
            }
            None => self.velocity = [0.0; 2],
        }
        match turn {
            Some(w) => {
                let e = w - achieved.1;
                if e.is_finite() {
                    self.turn = bound(self.turn + k * e, limits[1]);
                }
            }
            None => self.turn = 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn achieved_motion_is_in_the_facing_frame() {
        // Facing +x (yaw pi/2): a world step along +x is forward, +z is to the right (-x).
        let prev = RootMotion {
            position: [1.0, 0.0, 2.0],
            yaw: std::f32::consts::FRAC_PI_2,
        };
        let mut cur = prev;
        cur.position[0] += 0.1;
        cur.yaw += 0.05;
        let (v, w) = achieved(&prev, &cur, 0.1);
        assert!((v[0]).abs() < 1e-5 && (v[1] - 1.0).abs() < 1e-5, "{v:?}");
        assert!((w - 0.5).abs() < 1e-4, "{w}");
    }

    #[test]
    fn integrates_bounds_and_clears() {
        let mut t = Tracking::default();
        for _ in 0..1000 {
            t.update(
                Some([0.0, 1.0]),
                Some(0.5),
                ([0.0, 0.5], 0.0),
                0.1,
                [0.8, 0.3],
            );
        }
        assert_eq!(t.velocity, [0.0, 0.8]);
        assert_eq!(t.turn, 0.3);
        t.update(
            Some([0.0, 1.0]),
            None,
            ([f32::NAN, 2.0], 0.0),
            0.1,
            [0.8, 0.3],
        );
        assert_eq!(t.velocity[0], 0.0);
        assert!(t.velocity[1] < 0.8);
        assert_eq!(t.turn, 0.0);
        t.update(None, None, ([0.0; 2], 0.0), 0.1, [0.8, 0.3]);
        assert_eq!(t, Tracking::default());
    }
}
