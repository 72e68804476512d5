//! What the game asks of a character (`docs/control.md`): a [`Control`] (style, facing-frame
//! velocity, turn rate; each optional) and a [`Steering`] that turns a world-space goal into
//! velocity and turn commands every tick.

use super::character::Character;
use crate::Error;
use crate::generator::control::{clamp_turn, clamp_velocity, encode};
use crate::skeleton::wrap_angle;

/// A command for a controllable model. Every group is optional; `Control::default()` asks for
/// nothing (the model's free, unconditioned motion).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Control {
    /// The style (an index into the model's styles, [`Model::style_index`](crate::Model)).
    pub style: Option<usize>,
    /// Root velocity in the character's facing frame, metres per second: `[x, z]`, +z forward,
    /// +x to the character's left. Clamped to the style's speed range.
    pub velocity: Option<[f32; 2]>,
    /// Turn rate about +Y in radians per second (+ = turning left, seen from above). Clamped to
    /// the style's range.
    pub turn: Option<f32>,
}

impl Control {
    /// No command.
    pub const NONE: Control = Control {
        style: None,
        velocity: None,
        turn: None,
    };
}

/// A world-space goal the character steers toward every tick: the runtime turns it into the
/// velocity and turn of the character's [`Control`] (its style is kept).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Steering {
    /// No steering: the control's velocity and turn are used as given.
    #[default]
    Off,
    /// Walk toward the ground point `[x, z]` at `speed` m/s, slowing down within
    /// [`Steering::ARRIVE_RADIUS`] of it and stopping on it.
    Toward {
        /// World position on the ground, `[x, z]`.
        target: [f32; 2],
        /// Speed in m/s.
        speed: f32,
    },
    /// Move along the world direction `[x, z]` (any length but zero) at `speed` m/s.
    Along {
        /// World direction on the ground, `[x, z]`.
        direction: [f32; 2],
        /// Speed in m/s.
        speed: f32,
    },
}

impl Steering {
    /// Within this distance (m) of a [`Steering::Toward`] target the speed falls linearly to 0.
    pub const ARRIVE_RADIUS: f32 = 0.5;
    /// Seconds over which steering plans to remove a heading error (the turn command is the
    /// error divided by this, clamped to the style's range).
    pub const TURN_TIME: f32 = 0.5;
    /// Largest speed a steering command may ask for (m/s).
    pub const MAX_SPEED: f32 = 20.0;
}

fn finite2(v: [f32; 2]) -> bool {
    v[0].is_finite() && v[1].is_finite()
}

impl Character {
    /// The current command.
    pub fn control(&self) -> Control {
        self.control
    }

    /// The current steering.
    pub fn steering(&self) -> Steering {
        self.steering
    }

    /// Ask for `control` from the next tick on. Errors (the control is then unchanged): the
    /// model takes no control, an unknown style index, a non-finite value. Allocation-free.
    pub fn set_control(&mut self, control: Control) -> Result<(), Error> {
        let Some(spec) = self.model.control() else {
            return Err(Error::InvalidArgument("this model takes no control"));
        };
        if control.style.is_some_and(|s| s >= spec.styles.len()) {
            return Err(Error::InvalidArgument("unknown style index"));
        }
        if control.velocity.is_some_and(|v| !finite2(v)) {
            return Err(Error::NonFinite {
                what: "control velocity",
                index: 0,
            });
        }
        if control.turn.is_some_and(|w| !w.is_finite()) {
            return Err(Error::NonFinite {
                what: "control turn",
                index: 0,
            });
        }
        self.control = control;
        self.encode_control();
        Ok(())
    }

    /// Steer toward a goal from the next tick on (its velocity and turn replace the control's
    /// each tick; [`Steering::Off`] returns to the control as given). Errors (steering
    /// unchanged): the model takes no control, non-finite values, a zero direction, a speed
    /// outside `0..=`[`Steering::MAX_SPEED`]. Allocation-free.
    pub fn set_steering(&mut self, steering: Steering) -> Result<(), Error> {
        if self.model.control().is_none() {
            return Err(Error::InvalidArgument("this model takes no control"));
        }
        let speed_ok = |s: f32| s.is_finite() && (0.0..=Steering::MAX_SPEED).contains(&s);
        match steering {
            Steering::Off => {}
            Steering::Toward { target, speed } => {
                if !finite2(target) {
                    return Err(Error::NonFinite {
                        what: "steering target",
                        index: 0,
                    });
                }
                if !speed_ok(speed) {
                    return Err(Error::InvalidArgument(
                        "steering speed must be finite and within 0..=20 m/s",
                    ));
                }
            }
            Steering::Along { direction, speed } => {
                if !finite2(direction) {
                    return Err(Error::NonFinite {
                        what: "steering direction",
                        index: 0,
                    });
                }
                if direction[0] * direction[0] + direction[1] * direction[1] < 1e-12 {
                    return Err(Error::InvalidArgument(
                        "steering direction must not be zero",
                    ));
                }
                if !speed_ok(speed) {
                    return Err(Error::InvalidArgument(
                        "steering speed must be finite and within 0..=20 m/s",
                    ));
                }
            }
        }
        self.steering = steering;
        self.encode_control();
        Ok(())
    }

    /// The velocity and turn a steering asks for from the root the next tick starts at.
    fn steer(&self, steering: Steering) -> Option<([f32; 2], f32)> {
        let root = self.root;
        let (dir, speed) = match steering {
            Steering::Off => return None,
            Steering::Toward { target, speed } => {
                let d = [target[0] - root.position[0], target[1] - root.position[2]];
                let dist = (d[0] * d[0] + d[1] * d[1]).sqrt();
                if dist < 1e-4 {
                    return Some(([0.0, 0.0], 0.0));
                }
                let k = (dist / Steering::ARRIVE_RADIUS).min(1.0);
                ([d[0] / dist, d[1] / dist], speed * k)
            }
            Steering::Along { direction, speed } => {
                let n = (direction[0] * direction[0] + direction[1] * direction[1]).sqrt();
                ([direction[0] / n, direction[1] / n], speed)
            }
        };
        // Facing (sin yaw, cos yaw); the command in the facing frame is R(-yaw) v.
        let (s, c) = root.yaw.sin_cos();
        let (wx, wz) = (dir[0] * speed, dir[1] * speed);
        let velocity = [c * wx - s * wz, s * wx + c * wz];
        let heading = dir[0].atan2(dir[1]);
        let turn = wrap_angle(heading - root.yaw) / Steering::TURN_TIME;
        Some((velocity, turn))
    }

    /// Write the control vector the next tick's prior takes (no-op for a model without
    /// control). Called when the control or steering changes and before every tick.
    pub(super) fn encode_control(&mut self) {
        let Some(spec) = self.model.control() else {
            return;
        };
        let c = self.control;
        let (velocity, turn) = match self.steer(self.steering) {
            Some((v, w)) => (
                Some(clamp_velocity(spec, c.style, v)),
                Some(clamp_turn(spec, c.style, w)),
            ),
            None => (c.velocity, c.turn),
        };
        encode(spec, c.style, velocity, turn, &mut self.control_vec);
    }
}
