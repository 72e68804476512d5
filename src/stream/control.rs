//! What the game asks of a character (`docs/control.md`): a [`Control`] (style, facing-frame
//! velocity, turn rate; each optional) and a [`Steering`] that turns a world-space goal into
//! velocity and turn commands every tick.

use super::character::Character;
use super::tracking::{achieved, limits};
use crate::Error;
use crate::generator::control::{clamped, write};
use crate::math;
use crate::model::ControlSpec;
use crate::skeleton::RootMotion;

/// A command for a controllable model ([`Model::control`](crate::Model::control) is `Some`).
/// Every group is optional; [`Control::NONE`] (the default) asks for nothing: the model's free,
/// unconditioned motion.
///
/// Conventions (`docs/control.md`): the facing frame has +z forward and +x to the character's
/// left (right-handed, Y up); yaw turns about +Y, + is a turn to the left seen from above.
///
/// ```
/// # use std::sync::Arc;
/// # let model = Arc::new(dfn::fixture::tiny_control_model());
/// # let mut character = dfn::Character::new(model.clone(), &Default::default())?;
/// character.set_control(dfn::Control {
///     style: model.style_index("walk"),
///     velocity: Some([0.0, 1.2]), // forward at 1.2 m/s
///     turn: Some(0.3),            // turning left at 0.3 rad/s
/// })?;
/// # Ok::<(), dfn::Error>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Control {
    /// The style: an index into the model's styles ([`Model::style_index`](crate::Model),
    /// [`Model::style_name`](crate::Model); [`Character::set_style_by_name`] sets it by name).
    pub style: Option<usize>,
    /// Root velocity in the character's facing frame, metres per second: `[x, z]`, +z forward,
    /// +x to the character's left. Its speed is scaled down to the style's speed range
    /// ([`StyleInfo::speed`](crate::model::StyleInfo)); a style without locomotion in the data
    /// ignores it.
    pub velocity: Option<[f32; 2]>,
    /// Turn rate about +Y in radians per second (+ = turning left, seen from above). Clamped to
    /// the style's range ([`StyleInfo::turn`](crate::model::StyleInfo)).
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

/// A world-space goal the character steers toward: every tick the runtime turns it into the
/// velocity and turn of the character's [`Control`] (the control's style is kept, its velocity
/// and turn are replaced) from where the character's root is.
///
/// The velocity is the goal's direction at the speed, expressed in the facing frame (so the
/// character moves toward the goal whichever way it faces: sideways and backwards while it
/// turns); the turn rate turns the facing toward that direction within
/// [`Steering::TURN_TIME`]. Both are clamped to the style's ranges like a [`Control`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Steering {
    /// No steering: the control's velocity and turn are used as given.
    #[default]
    Off,
    /// Go to the ground point `target = [x, z]` at `speed` m/s, slowing down within
    /// [`Steering::ARRIVE_RADIUS`] of it (speed and turn fall linearly to 0) and standing on it.
    Toward {
        /// World position on the ground, `[x, z]` (metres).
        target: [f32; 2],
        /// Speed in m/s, `0..=`[`Steering::MAX_SPEED`].
        speed: f32,
    },
    /// Move along the world direction `direction = [x, z]` (any length but zero) at `speed`
    /// m/s, facing it. Speed 0 turns on the spot to face it.
    Along {
        /// World direction on the ground, `[x, z]`.
        direction: [f32; 2],
        /// Speed in m/s, `0..=`[`Steering::MAX_SPEED`].
        speed: f32,
    },
}

impl Steering {
    /// Within this distance (m) of a [`Steering::Toward`] target the speed and the turn rate
    /// fall linearly to 0.
    pub const ARRIVE_RADIUS: f32 = 0.5;
    /// Seconds over which steering plans to remove a heading error (the turn command is the
    /// error divided by this, clamped to the style's range).
    pub const TURN_TIME: f32 = 0.5;
    /// Largest speed a steering command may ask for (m/s); the style's range then clamps it.
    pub const MAX_SPEED: f32 = 20.0;
}

const NO_CONTROL: &str = "this model takes no control (its file has no control section)";

/// Index of the first non-finite component.
fn non_finite(v: &[f32]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

/// Check a control against the model's spec (`None`: a model without control, which takes
/// only [`Control::NONE`]).
pub(super) fn check_control(spec: Option<&ControlSpec>, c: &Control) -> Result<(), Error> {
    let Some(spec) = spec else {
        return if *c == Control::NONE {
            Ok(())
        } else {
            Err(Error::InvalidArgument(NO_CONTROL))
        };
    };
    if c.style.is_some_and(|s| s >= spec.styles.len()) {
        return Err(Error::InvalidArgument(
            "unknown style index (see Model::style_count)",
        ));
    }
    if let Some(i) = c.velocity.and_then(|v| non_finite(&v)) {
        return Err(Error::NonFinite {
            what: "control velocity",
            index: i,
        });
    }
    if c.turn.is_some_and(|w| !w.is_finite()) {
        return Err(Error::NonFinite {
            what: "control turn",
            index: 0,
        });
    }
    Ok(())
}

/// Check a steering (`spec` as for [`check_control`]: a model without control takes only
/// [`Steering::Off`]).
pub(super) fn check_steering(spec: Option<&ControlSpec>, s: &Steering) -> Result<(), Error> {
    let (v, speed, what) = match *s {
        Steering::Off => return Ok(()),
        Steering::Toward { target, speed } => (target, speed, "steering target"),
        Steering::Along { direction, speed } => (direction, speed, "steering direction"),
    };
    if spec.is_none() {
        return Err(Error::InvalidArgument(NO_CONTROL));
    }
    if let Some(i) = non_finite(&v) {
        return Err(Error::NonFinite { what, index: i });
    }
    if matches!(s, Steering::Along { .. }) && v == [0.0, 0.0] {
        return Err(Error::InvalidArgument(
            "steering direction must not be zero",
        ));
    }
    if !(speed.is_finite() && (0.0..=Steering::MAX_SPEED).contains(&speed)) {
        return Err(Error::InvalidArgument(
            "steering speed must be finite and within 0..=20 m/s",
        ));
    }
    Ok(())
}

/// The facing-frame velocity (m/s) and turn rate (rad/s) that `steering` asks of a character
/// whose next tick starts at `root` of its frame at `frame` (`stream::placement`), before
/// clamping to the style's ranges; `None` for
/// [`Steering::Off`]. `steering` must have passed [`check_steering`].
///
/// The world velocity `w = speed * unit(direction)` in the facing frame is `R(-yaw) w` (the
/// frame in which the trainer measures the data's velocity, `docs/control.md`); the turn rate
/// is the heading error `wrap(atan2(dx, dz) - yaw)` (facing is `(sin yaw, cos yaw)`) divided
/// by [`Steering::TURN_TIME`]. Computed in `f64`, so no distance overflows.
pub(super) fn steer(
    steering: Steering,
    root: &RootMotion,
    frame: [f64; 2],
) -> Option<([f32; 2], f32)> {
    use std::f64::consts::{PI, TAU};
    let (d, speed, fade) = match steering {
        Steering::Off => return None,
        Steering::Toward { target, speed } => {
            let d = [
                target[0] as f64 - (frame[0] + root.position[0] as f64),
                target[1] as f64 - (frame[1] + root.position[2] as f64),
            ];
            let dist = math::hypot_f64(d[0], d[1]);
            if dist == 0.0 {
                return Some(([0.0, 0.0], 0.0));
            }
            let k = (dist / Steering::ARRIVE_RADIUS as f64).min(1.0);
            (d, speed as f64 * k, k)
        }
        Steering::Along { direction, speed } => (
            [direction[0] as f64, direction[1] as f64],
            speed as f64,
            1.0,
        ),
    };
    let n = math::hypot_f64(d[0], d[1]);
    if !(n > 0.0 && n.is_finite()) {
        return Some(([0.0, 0.0], 0.0));
    }
    let dir = [d[0] / n, d[1] / n];
    let yaw = root.yaw as f64;
    let (s, c) = math::sin_cos_f64(yaw);
    let (wx, wz) = (dir[0] * speed, dir[1] * speed);
    let velocity = [(c * wx - s * wz) as f32, (s * wx + c * wz) as f32];
    let mut error = (math::atan2_f64(dir[0], dir[1]) - yaw) % TAU;
    if error > PI {
        error -= TAU;
    } else if error <= -PI {
        error += TAU;
    }
    let turn = error / Steering::TURN_TIME as f64 * fade;
    Some((velocity, turn as f32))
}

impl Character {
    /// The current command ([`Control::NONE`] unless set).
    pub fn control(&self) -> Control {
        self.control
    }

    /// The current steering ([`Steering::Off`] unless set).
    pub fn steering(&self) -> Steering {
        self.steering
    }

    /// Whether the character is directed: a velocity or turn command (its own, or a
    /// steering's) reaches its control vector after clamping (a style without locomotion
    /// drops velocity). A style alone is not directing: it is free motion of that style. The
    /// mode chooses the noise scales ([`Character::sampling`]).
    pub fn is_directed(&self) -> bool {
        self.command.0.is_some() || self.command.1.is_some()
    }

    /// Ask for `control` from the next tick on (it is set at creation by
    /// [`CharacterOptions::control`](super::CharacterOptions::control)). While a
    /// [`Steering`] is on, its velocity and turn replace the control's; the style is the
    /// control's. Allocation-free.
    ///
    /// Errors (the control is then unchanged): [`Error::InvalidArgument`] for a model without
    /// control (it takes only [`Control::NONE`]) or a style index out of range,
    /// [`Error::NonFinite`] for a NaN or infinite velocity or turn.
    pub fn set_control(&mut self, control: Control) -> Result<(), Error> {
        check_control(self.model.control(), &control)?;
        if control.style != self.control.style {
            // The corrections belong to a style's motion.
            self.tracking = Default::default();
        }
        self.control = control;
        self.encode_control();
        Ok(())
    }

    /// Set the control's style to the model's style called `name` (keeping its velocity and
    /// turn), from the next tick. Allocation-free.
    ///
    /// Errors (the control is then unchanged): [`Error::InvalidArgument`] for a model without
    /// control or a name that is none of the model's styles ([`Model::style_name`](crate::Model)).
    pub fn set_style_by_name(&mut self, name: &str) -> Result<(), Error> {
        if self.model.control().is_none() {
            return Err(Error::InvalidArgument(NO_CONTROL));
        }
        let i = self.model.style_index(name).ok_or(Error::InvalidArgument(
            "unknown style name (see Model::style_name)",
        ))?;
        self.set_control(Control {
            style: Some(i),
            ..self.control
        })
    }

    /// Steer toward a goal from the next tick on: every tick, from where the root is, its
    /// velocity and turn replace the control's ([`Steering`]); [`Steering::Off`] returns to the
    /// control as given. Allocation-free.
    ///
    /// Errors (the steering is then unchanged): [`Error::InvalidArgument`] for a model without
    /// control (it takes only [`Steering::Off`]), a zero direction, or a speed that is not
    /// within `0..=`[`Steering::MAX_SPEED`]; [`Error::NonFinite`] for a NaN or infinite target
    /// or direction.
    pub fn set_steering(&mut self, steering: Steering) -> Result<(), Error> {
        check_steering(self.model.control(), &steering)?;
        self.steering = steering;
        self.encode_control();
        Ok(())
    }

    /// Whether command tracking runs (`docs/control.md`; set by
    /// [`CharacterOptions::command_tracking`](super::CharacterOptions::command_tracking), on by
    /// default).
    pub fn is_command_tracking_on(&self) -> bool {
        self.track
    }

    /// Turn command tracking on or off from the next tick (turning it off clears its
    /// corrections; the commands then reach the model as given). Allocation-free.
    pub fn set_command_tracking(&mut self, on: bool) {
        self.track = on;
        if !on {
            self.tracking = Default::default();
        }
        self.encode_control();
    }

    /// The control vector the next tick's future prior takes (`docs/control.md`; empty for a
    /// model without control; feature `internals`).
    #[cfg(feature = "internals")]
    pub fn control_vector(&self) -> &[f32] {
        &self.control_vec
    }

    /// Write the control vector the next tick's prior takes (no-op for a model without
    /// control) from the control, the steering and the root the next tick starts at: called
    /// whenever one of them changes (the setters, restarting, priming, restoring, and the end
    /// of every tick while steering), so the vector always belongs to the current state.
    pub(super) fn encode_control(&mut self) {
        let Some(spec) = self.model.control() else {
            return;
        };
        let c = self.control;
        let (velocity, turn) = match steer(self.steering, &self.root, self.frame) {
            Some((v, w)) => (Some(v), Some(w)),
            None => (c.velocity, c.turn),
        };
        self.command = clamped(spec, c.style, velocity, turn);
        let (mut velocity, mut turn) = self.command;
        if self.track {
            let t = self.tracking;
            velocity = velocity.map(|v| [v[0] + t.velocity[0], v[1] + t.velocity[1]]);
            turn = turn.map(|w| w + t.turn);
        }
        write(spec, c.style, velocity, turn, &mut self.control_vec);
    }

    /// Command tracking, once per tick: integrate the error between the commands of the tick
    /// that just ran and the root motion it achieved (`docs/control.md`).
    pub(super) fn track_commands(&mut self) {
        let Some(spec) = self.model.control() else {
            return;
        };
        let dt = self.tick_seconds() as f32;
        let got = achieved(&self.prev_root, &self.cur_root, dt);
        let limits = limits(spec, self.control.style);
        let (v, w) = self.command;
        // A steering's turn command is already feedback on the heading error: integrating
        // its rate error too would overshoot, so under steering only the velocity is tracked.
        let w = w.filter(|_| self.steering == super::Steering::Off);
        self.tracking.update(v, w, got, dt, limits);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`steer`] of a character whose frame is at the world origin.
    fn steer_here(s: Steering, root: &RootMotion) -> Option<([f32; 2], f32)> {
        steer(s, root, [0.0; 2])
    }
    use glam::{Quat, Vec3};
    use std::f32::consts::{FRAC_PI_2, PI};

    fn root(x: f32, z: f32, yaw: f32) -> RootMotion {
        RootMotion {
            position: [x, 0.0, z],
            yaw,
        }
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn velocity_is_the_world_command_in_the_facing_frame() {
        // Facing +x (yaw pi/2): world +x is forward, world +z is to the right (-x in the
        // facing frame, whose +x is left).
        let r = root(0.0, 0.0, FRAC_PI_2);
        let along = |d: [f32; 2]| {
            steer_here(
                Steering::Along {
                    direction: d,
                    speed: 2.0,
                },
                &r,
            )
            .unwrap()
        };
        let (v, w) = along([1.0, 0.0]);
        assert!(close(v[0], 0.0) && close(v[1], 2.0), "{v:?}");
        assert!(close(w, 0.0));
        let (v, w) = along([0.0, 1.0]);
        assert!(close(v[0], -2.0) && close(v[1], 0.0), "{v:?}");
        // +z is 90 degrees to the right of +x: turn right (negative) by pi/2 over TURN_TIME.
        assert!(close(w, -FRAC_PI_2 / Steering::TURN_TIME), "{w}");
        // Any length but zero: the speed is the command's.
        let (v, _) = along([1e-30, 0.0]);
        assert!(close(v[1], 2.0));
        let (v, _) = along([f32::MAX, f32::MAX]);
        assert!(close(v[0].hypot(v[1]), 2.0), "{v:?}");
    }

    #[test]
    fn velocity_matches_the_trainers_frame() {
        // The trainer measures R(-yaw_t) (p_{t+H} - p_t) / secs with glam
        // (train/src/trainer/control.rs); steering along d must give that frame's velocity.
        for yaw in [-3.0f32, -1.2, 0.0, 0.4, 2.9, PI] {
            for d in [[1.0f32, 0.0], [0.3, -0.8], [-2.0, 5.0]] {
                let speed = 1.5;
                let (v, _) = steer_here(
                    Steering::Along {
                        direction: d,
                        speed,
                    },
                    &root(3.0, -4.0, yaw),
                )
                .unwrap();
                let n = d[0].hypot(d[1]);
                let world = Vec3::new(d[0] / n * speed, 0.0, d[1] / n * speed);
                let local = Quat::from_rotation_y(-yaw) * world;
                assert!(close(v[0], local.x) && close(v[1], local.z), "{yaw} {d:?}");
                // And the runtime's root integration moves along d with it.
                let mut r = root(3.0, -4.0, yaw);
                r.integrate(v[0], v[1], 0.0);
                assert!(close(r.position[0] - 3.0, world.x), "{yaw} {d:?}");
                assert!(close(r.position[2] + 4.0, world.z), "{yaw} {d:?}");
            }
        }
    }

    #[test]
    fn turn_takes_the_short_way_toward_the_direction_of_travel() {
        // Facing just left of -z (yaw pi - 0.1); the target is just right of -z.
        let r = root(0.0, 0.0, PI - 0.1);
        let target = [(-PI + 0.1f32).sin() * 10.0, (-PI + 0.1f32).cos() * 10.0];
        let (_, w) = steer_here(Steering::Toward { target, speed: 1.0 }, &r).unwrap();
        assert!(close(w, 0.2 / Steering::TURN_TIME), "{w}");
        // Facing +z, the target to the left (+x): a positive (left) turn.
        let (_, w) = steer_here(
            Steering::Toward {
                target: [5.0, 0.0],
                speed: 1.0,
            },
            &root(0.0, 0.0, 0.0),
        )
        .unwrap();
        assert!(close(w, FRAC_PI_2 / Steering::TURN_TIME), "{w}");
    }

    #[test]
    fn toward_slows_down_on_arrival() {
        let r = root(1.0, 1.0, 0.0);
        let at = |x: f32| {
            steer_here(
                Steering::Toward {
                    target: [x, 1.0],
                    speed: 2.0,
                },
                &r,
            )
            .unwrap()
        };
        let (far, _) = at(11.0);
        assert!(close(far[0], 2.0) && close(far[1], 0.0), "{far:?}");
        let (half, w) = at(1.0 + Steering::ARRIVE_RADIUS / 2.0);
        assert!(close(half[0], 1.0), "{half:?}");
        assert!(close(w, FRAC_PI_2 / Steering::TURN_TIME / 2.0), "{w}");
        assert_eq!(at(1.0), ([0.0, 0.0], 0.0));
        // Far targets do not overflow.
        let (v, _) = steer_here(
            Steering::Toward {
                target: [f32::MAX, 0.0],
                speed: 2.0,
            },
            &root(-f32::MAX, 0.0, 0.0),
        )
        .unwrap();
        assert!(close(v[0], 2.0), "{v:?}");
    }

    #[test]
    fn a_root_that_follows_the_commands_reaches_the_target_facing_it() {
        // Integrate the commands exactly (what a perfectly obedient model would do), at 30 Hz.
        let mut r = root(0.0, 0.0, 2.5);
        let target = [4.0, -3.0];
        for _ in 0..30 * 20 {
            let (v, w) = steer_here(Steering::Toward { target, speed: 1.2 }, &r).unwrap();
            r.integrate(v[0] / 30.0, v[1] / 30.0, w / 30.0);
        }
        let d = (r.position[0] - target[0]).hypot(r.position[2] - target[1]);
        assert!(d < 0.05, "{d} m from the target");
        // Along a direction: the facing converges to it.
        let mut r = root(0.0, 0.0, -2.0);
        for _ in 0..30 * 5 {
            let (v, w) = steer_here(
                Steering::Along {
                    direction: [-1.0, 1.0],
                    speed: 1.0,
                },
                &r,
            )
            .unwrap();
            r.integrate(v[0] / 30.0, v[1] / 30.0, w / 30.0);
        }
        let heading = (-1.0f32).atan2(1.0);
        assert!((r.yaw - heading).abs() < 1e-3, "{} vs {heading}", r.yaw);
    }

    #[test]
    fn checks() {
        let spec = crate::fixture::control_spec();
        let s = Some(&spec);
        assert!(check_control(s, &Control::NONE).is_ok());
        assert!(check_control(None, &Control::NONE).is_ok());
        let walk = Control {
            style: Some(1),
            ..Control::NONE
        };
        assert!(check_control(s, &walk).is_ok());
        assert!(matches!(
            check_control(None, &walk),
            Err(Error::InvalidArgument(_))
        ));
        let bad = Control {
            style: Some(2),
            ..Control::NONE
        };
        assert!(matches!(
            check_control(s, &bad),
            Err(Error::InvalidArgument(_))
        ));
        let bad = Control {
            velocity: Some([0.0, f32::NAN]),
            ..Control::NONE
        };
        assert_eq!(
            check_control(s, &bad),
            Err(Error::NonFinite {
                what: "control velocity",
                index: 1
            })
        );
        let bad = Control {
            turn: Some(f32::INFINITY),
            ..Control::NONE
        };
        assert!(matches!(
            check_control(s, &bad),
            Err(Error::NonFinite { .. })
        ));
        assert!(check_steering(None, &Steering::Off).is_ok());
        for (st, ok) in [
            (
                Steering::Along {
                    direction: [0.0, -0.0],
                    speed: 1.0,
                },
                false,
            ),
            (
                Steering::Toward {
                    target: [0.0, 0.0],
                    speed: 0.0,
                },
                true,
            ),
            (
                Steering::Toward {
                    target: [0.0, 0.0],
                    speed: 20.5,
                },
                false,
            ),
            (
                Steering::Toward {
                    target: [f32::NAN, 0.0],
                    speed: 1.0,
                },
                false,
            ),
            (
                Steering::Along {
                    direction: [1.0, 0.0],
                    speed: f32::NAN,
                },
                false,
            ),
            (
                Steering::Along {
                    direction: [1.0, 0.0],
                    speed: -0.1,
                },
                false,
            ),
        ] {
            assert_eq!(check_steering(s, &st).is_ok(), ok, "{st:?}");
            assert!(check_steering(None, &st).is_err(), "{st:?}");
        }
    }
}
