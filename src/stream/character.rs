//! [`Character`]: one stream of generated motion.

use super::foot_lock::{self, FootLock, POINTS};
use super::options::{CharacterOptions, MAX_PREFIX_FRAMES, Start};
use super::pose::Transform;
use crate::Error;
use crate::generator::Model;
use crate::generator::features::{facing_relative, facing_yaw, frame_features};
use crate::generator::step::{self, StepScratch};
use crate::math;
use crate::model::Sampling;
use crate::skeleton::{RootMotion, forward_kinematics};
use glam::{Quat, Vec3};
use rand_core::SeedableRng;
use rand_pcg::Pcg32;
use std::sync::Arc;

/// Default cap on ticks run by one [`Character::advance`] call (one second at 30 Hz). Time
/// beyond it is dropped, so a long hitch cannot make the game spiral.
pub const DEFAULT_MAX_TICKS_PER_ADVANCE: u32 = 30;

/// Contact points of the most feet a model may name.
const MAX_POINTS: usize = crate::model::MAX_FEET * POINTS;

/// The largest `f32` below 1: [`Character::alpha`] never reaches 1.
const ALPHA_MAX: f32 = 1.0 - f32::EPSILON / 2.0;

/// Largest magnitude of a GRU state value a sound tick gives (a GRU's state stays within ±1;
/// the margin is for rounding) and a restore takes.
pub(super) const MAX_STATE: f32 = 1.5;
/// Largest root speed (m/s) a sound tick gives: a decoded step beyond it has exploded.
const MAX_ROOT_SPEED: f32 = 20.0;
/// Largest root turn rate (rad/s) a sound tick gives.
const MAX_TURN_RATE: f32 = 30.0;
/// Range of the hips' height (m) a sound tick gives.
const HIPS_HEIGHT: [f32; 2] = [-1.0, 5.0];

/// Whether a root step `(vx, vz, yaw rate)` of one tick of `dt` seconds is within any motion
/// ([`MAX_ROOT_SPEED`], [`MAX_TURN_RATE`]; not when a value is NaN).
pub(super) fn sound_step(s: [f32; 3], dt: f32) -> bool {
    (s[0] * s[0] + s[1] * s[1]).sqrt() <= MAX_ROOT_SPEED * dt && s[2].abs() <= MAX_TURN_RATE * dt
}

/// A temperature must be finite and within `0..=10`.
fn check_temperature(t: f32) -> Result<(), Error> {
    if t.is_finite() && (0.0..=10.0).contains(&t) {
        Ok(())
    } else {
        Err(Error::InvalidArgument(
            "temperature must be finite and within 0..=10",
        ))
    }
}

/// A tick cap must be within `1..=100000`.
fn check_max_ticks(n: u32) -> Result<(), Error> {
    if (1..=100_000).contains(&n) {
        Ok(())
    } else {
        Err(Error::InvalidArgument(
            "max ticks per advance must be within 1..=100000",
        ))
    }
}

/// One character's stream of generated motion.
///
/// Owns all of its state and scratch memory, sized at creation; shares the immutable [`Model`].
/// Created once with its [`CharacterOptions`] by [`Character::new`]; after that every method
/// except [`clone`](Clone::clone) runs without allocating. A character is `Send` but used by
/// one thread at a time (`&mut self`).
///
/// Time model: the stream runs whole ticks at the model rate ([`Model::rate_hz`]).
/// [`advance`](Self::advance) accumulates wall time and runs the ticks that became due. The
/// *current* pose is the latest tick's; [`interpolated_pose`](Self::interpolated_pose) blends
/// from the previous tick's pose to the current one, so rendering with
/// `alpha = `[`alpha()`](Self::alpha) shows a smooth pose one tick behind.
#[derive(Clone, Debug)]
pub struct Character {
    pub(super) model: Arc<Model>,
    pub(super) h: Vec<f32>,
    pub(super) rng: Pcg32,
    sc: StepScratch,
    pub(super) temperature: f32,
    pub(super) max_ticks: u32,
    pub(super) accumulator: f64,
    tick_dt: f64,
    pub(super) ticks: u64,
    pub(super) faults: u64,
    /// Root transform at which the next tick's pose will stand.
    pub(super) root: RootMotion,
    pub(super) cur_root: RootMotion,
    pub(super) prev_root: RootMotion,
    pub(super) cur: Vec<Transform>,
    pub(super) prev: Vec<Transform>,
    /// Joint positions of the current pose in the character's frame.
    pub(super) world: Vec<[f32; 3]>,
    /// Where the character's frame is in the world, `[x, z]` (`stream::placement`).
    pub(super) frame: [f64; 2],
    /// The joint positions in the world, handed out by [`world_positions`](Self::world_positions).
    pub(super) world_out: Vec<[f32; 3]>,
    local: Vec<Quat>,
    fk_pos: Vec<Vec3>,
    fk_rot: Vec<Quat>,
    prime_pos: Vec<[f32; 3]>,
    feat: Vec<f32>,
    zring: Vec<f32>,
    m_buf: Vec<f32>,
    /// The encoded control vector (`dims.control` values, docs/control.md).
    pub(super) control_vec: Vec<f32>,
    /// The game's command.
    pub(super) control: super::Control,
    /// The game's steering goal.
    pub(super) steering: super::Steering,
    /// The clamped commands the control vector encodes (before tracking's corrections).
    pub(super) command: (Option<[f32; 2]>, Option<f32>),
    /// Whether command tracking runs, and its corrections (`docs/control.md`).
    pub(super) track: bool,
    pub(super) tracking: super::tracking::Tracking,
    pub(super) lock: FootLock,
}

impl<C: std::borrow::BorrowMut<Character>> crate::generator::batch::AsStepRow for C {
    fn step_row(&mut self) -> crate::generator::batch::StepRow<'_> {
        let c = self.borrow_mut();
        let scale = c.sampling();
        crate::generator::batch::StepRow {
            h: &mut c.h,
            rng: &mut c.rng,
            scale,
            control: &c.control_vec,
            sc: &mut c.sc,
        }
    }
}

impl Character {
    /// A character of `model` set up by `options`: it starts where
    /// [`options.start`](CharacterOptions::start) says (a seed state: the first tick has run,
    /// so [`pose`](Self::pose) is a generated pose from the start; a prefix: the pose is the
    /// prefix's last frame, see [`prime`](Self::prime)), with the options' RNG seed,
    /// temperature, foot lock and tick cap. Allocates all of the character's memory (the only
    /// allocation of its life).
    ///
    /// Errors: [`Error::UnknownSeedState`], [`Error::InvalidArgument`] (temperature or tick cap
    /// out of range, a bad prefix, a control the model cannot take: see
    /// [`set_control`](Self::set_control)), [`Error::NonFinite`] (a bad prefix or control) and
    /// [`Error::PrefixTooLong`].
    pub fn new(model: Arc<Model>, options: &CharacterOptions<'_>) -> Result<Character, Error> {
        check_temperature(options.temperature)?;
        check_max_ticks(options.max_ticks_per_advance)?;
        let mut c = Self::blank(model);
        c.temperature = options.temperature;
        c.max_ticks = options.max_ticks_per_advance;
        c.lock.enabled = options.foot_lock && c.model.manifest().contacts.is_some();
        c.track = options.command_tracking;
        c.set_control(options.control)?;
        let seed = options.rng_seed;
        match options.start {
            Start::SeedState(i) => c.reset(i, seed)?,
            Start::SeedStateName(name) => {
                let i = c
                    .model
                    .seed_state_index(name)
                    .ok_or(Error::UnknownSeedState)?;
                c.reset(i, seed)?;
            }
            Start::Prefix { rotations, hips } => c.prime(rotations, hips, seed)?,
        }
        Ok(c)
    }

    fn blank(model: Arc<Model>) -> Character {
        let d = *model.dims();
        let j = d.joints;
        let sc = StepScratch::new(&model);
        let tick_dt = 1.0 / model.rate_hz() as f64;
        let mut cur = vec![Transform::IDENTITY; j];
        for (k, t) in cur.iter_mut().enumerate() {
            t.translation = model.skeleton().offsets[k];
        }
        Character {
            h: vec![0.0; d.h_layers * d.h],
            rng: Pcg32::seed_from_u64(0),
            sc,
            temperature: 1.0,
            max_ticks: DEFAULT_MAX_TICKS_PER_ADVANCE,
            accumulator: 0.0,
            tick_dt,
            ticks: 0,
            faults: 0,
            root: RootMotion::default(),
            cur_root: RootMotion::default(),
            prev_root: RootMotion::default(),
            prev: cur.clone(),
            cur,
            world: vec![[0.0; 3]; j],
            frame: [0.0; 2],
            world_out: vec![[0.0; 3]; j],
            local: vec![Quat::IDENTITY; j],
            fk_pos: vec![Vec3::ZERO; j],
            fk_rot: vec![Quat::IDENTITY; j],
            prime_pos: vec![[0.0; 3]; 2 * j],
            feat: vec![0.0; d.feature],
            zring: vec![0.0; (d.horizon + 1) * d.z()],
            m_buf: vec![0.0; d.m],
            control_vec: vec![0.0; d.control],
            control: super::Control::NONE,
            steering: super::Steering::Off,
            command: (None, None),
            track: true,
            tracking: Default::default(),
            lock: FootLock::new(model.manifest().contacts.is_some()),
            model,
        }
    }

    /// Restart from seed state `seed_state` with RNG seed `rng_seed`: GRU state from the model,
    /// root at the origin facing +Z, tick counter 0, then run the first tick. Keeps the
    /// settings (temperature, foot lock, tick cap) and the [`control`](Self::control) and
    /// [`steering`](Self::steering). Allocation-free.
    pub fn reset(&mut self, seed_state: usize, rng_seed: u64) -> Result<(), Error> {
        let seed = self
            .model
            .seed_state(seed_state)
            .ok_or(Error::UnknownSeedState)?;
        self.h.copy_from_slice(seed);
        self.restart(RootMotion::default(), rng_seed);
        self.tick();
        self.prev.copy_from_slice(&self.cur);
        self.prev_root = self.cur_root;
        Ok(())
    }

    fn restart(&mut self, root: RootMotion, rng_seed: u64) {
        self.rng = Pcg32::seed_from_u64(rng_seed);
        self.frame = [0.0; 2];
        self.root = root;
        self.cur_root = root;
        self.prev_root = root;
        self.accumulator = 0.0;
        self.ticks = 0;
        self.faults = 0;
        self.lock.clear();
        self.tracking = Default::default();
        // The root moved: a steering's command with it.
        self.encode_control();
    }

    /// The shared model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Scale on the sampled noise: 1 (the default) samples with the model's own scales
    /// ([`Model::sampling`]), 0 follows the mean path; both latents' scales are multiplied by it.
    pub fn temperature(&self) -> f32 {
        self.temperature
    }

    /// The noise scales this character's next tick samples with: [`Model::sampling`] while it
    /// is directed (a velocity or turn command, or a steering, reaches its control vector),
    /// else [`Model::free_sampling`]; times the [`temperature`](Self::temperature).
    pub fn sampling(&self) -> Sampling {
        let s = if self.is_directed() {
            self.model.sampling()
        } else {
            self.model.free_sampling()
        };
        Sampling {
            future: s.future * self.temperature,
            current: s.current * self.temperature,
        }
    }

    /// Change the temperature mid-stream, from the next tick (it is set at creation by
    /// [`CharacterOptions::temperature`]); must be finite and within `0..=10`.
    pub fn set_temperature(&mut self, t: f32) -> Result<(), Error> {
        check_temperature(t)?;
        self.temperature = t;
        Ok(())
    }

    /// Whether foot locking runs (`docs/foot-lock.md`): as [`CharacterOptions::foot_lock`] set
    /// it (on by default for a model with foot-contact information,
    /// [`Manifest::contacts`](crate::model::Manifest)) or [`set_foot_lock`](Self::set_foot_lock)
    /// changed it.
    pub fn is_foot_lock_on(&self) -> bool {
        self.lock.enabled
    }

    /// Turn foot locking on or off mid-stream, from the next tick. Turning it on fails with
    /// [`Error::InvalidArgument`] for a model without foot-contact information. Changing the
    /// setting releases every pinned foot at once (a pinned foot snaps to the animation).
    pub fn set_foot_lock(&mut self, on: bool) -> Result<(), Error> {
        if on && self.model.manifest().contacts.is_none() {
            return Err(Error::InvalidArgument(
                "foot lock needs a model with foot-contact information",
            ));
        }
        if on != self.lock.enabled {
            self.lock.enabled = on;
            self.lock.clear();
        }
        Ok(())
    }

    /// Whether foot `foot` (an index into the model's
    /// [`FootContacts::feet`](crate::model::FootContacts), left then right for the bundled
    /// model) is pinned to the ground by the foot lock this tick; `false` when the lock is off
    /// or the index is out of range. Useful for footstep events.
    pub fn is_foot_pinned(&self, foot: usize) -> bool {
        self.lock.enabled && self.lock.pins.get(foot).is_some_and(|p| p.ankle.locked)
    }

    /// Most ticks one [`advance`](Self::advance) call runs.
    pub fn max_ticks_per_advance(&self) -> u32 {
        self.max_ticks
    }

    /// Change the tick cap of [`advance`](Self::advance) (`1..=100000`; it is set at creation
    /// by [`CharacterOptions::max_ticks_per_advance`]).
    pub fn set_max_ticks_per_advance(&mut self, n: u32) -> Result<(), Error> {
        check_max_ticks(n)?;
        self.max_ticks = n;
        Ok(())
    }

    /// Seconds per tick (1 / model rate).
    pub fn tick_seconds(&self) -> f64 {
        self.tick_dt
    }

    /// Add `dt` seconds of wall time and run every tick that became due (at most
    /// [`max_ticks_per_advance`](Self::max_ticks_per_advance); time beyond the cap is dropped,
    /// keeping the fractional part). Returns the number of ticks run. `dt` must be finite and
    /// `>= 0`. Allocation-free.
    pub fn advance(&mut self, dt: f64) -> Result<u32, Error> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(Error::InvalidArgument("dt must be finite and >= 0"));
        }
        self.accumulator += dt;
        let mut n = 0;
        while self.is_due(n) {
            self.tick();
            self.spend_tick();
            n += 1;
        }
        self.settle_time();
        Ok(n)
    }

    /// Whether a tick is due after `ran` ticks of this advance (time for one more, and under
    /// the cap).
    pub(super) fn is_due(&self, ran: u32) -> bool {
        self.accumulator >= self.tick_dt && ran < self.max_ticks
    }

    /// Take one tick's time off the accumulator.
    pub(super) fn spend_tick(&mut self) {
        self.accumulator -= self.tick_dt;
    }

    /// Drop the owed time beyond `max_lag` ticks (keeping the fractional part); the number of
    /// ticks dropped.
    pub(super) fn limit_lag(&mut self, max_lag: u32) -> u32 {
        let owed = (self.accumulator / self.tick_dt).floor();
        if owed > max_lag as f64 {
            let drop = owed - max_lag as f64;
            self.accumulator -= drop * self.tick_dt;
            // Rounding must not leave more than the lag (or a negative remainder).
            self.accumulator = self
                .accumulator
                .clamp(0.0, (max_lag as f64 + 1.0) * self.tick_dt);
            return drop.min(u32::MAX as f64) as u32;
        }
        0
    }

    /// Whole ticks of time owed.
    pub(super) fn owed_ticks(&self) -> f64 {
        (self.accumulator / self.tick_dt).floor()
    }

    /// Drop the time beyond the tick cap (keeping the fractional part).
    pub(super) fn settle_time(&mut self) {
        if self.accumulator >= self.tick_dt {
            self.accumulator %= self.tick_dt;
        }
    }

    /// Run exactly one tick now (independent of the accumulator). Allocation-free.
    pub fn tick(&mut self) {
        let scale = self.sampling();
        let model = &*self.model;
        step::generate(
            model,
            &mut self.h,
            &mut self.sc,
            &mut self.rng,
            scale,
            &self.control_vec,
        );
        self.finish_tick();
    }

    /// The rest of a tick once the generation step has run (its results in `self.sc`): the
    /// new pose and root, faults, foot lock, tracking and steering. [`Crowd`](super::Crowd)
    /// runs the generation step of many characters at once, then this for each.
    pub(super) fn finish_tick(&mut self) {
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.prev_root = self.cur_root;
        self.cur_root = self.root;
        let mut fault = false;
        for (j, q) in self.sc.quat.chunks_exact(4).enumerate() {
            self.cur[j].rotation = if q[3].is_finite() {
                [q[0], q[1], q[2], q[3]]
            } else {
                fault = true;
                self.prev[j].rotation
            };
        }
        let mut r = self.sc.root;
        let dt = self.tick_dt as f32;
        let sound =
            sound_step([r[0], r[1], r[2]], dt) && (HIPS_HEIGHT[0]..=HIPS_HEIGHT[1]).contains(&r[3]);
        if !sound {
            fault = true;
            r = [0.0, 0.0, 0.0, self.prev[0].translation[1]];
        }
        self.cur[0].translation = [0.0, r[3], 0.0];
        // A state that left the GRU's range (a bad model, or extreme inputs) would fault every
        // tick from now on: the character goes on from the model's first seed state instead,
        // standing where it stands (docs/reliability.md, "Self-healing streams").
        if !self.h.iter().all(|v| v.abs() <= MAX_STATE) {
            fault = true;
            if let Some(seed) = self.model.seed_state(0) {
                self.h.copy_from_slice(seed);
            }
        }
        self.faults += fault as u64;
        if self.lock.enabled {
            self.refit_root();
            self.lock.step = [r[0], r[1], r[2]];
        }
        self.update_world();
        if self.lock.enabled {
            self.lock_legs();
        }
        self.root = self.cur_root;
        self.root.integrate(r[0], r[1], r[2]);
        self.recentre();
        self.publish_world();
        self.ticks += 1;
        // (The first tick after a restart starts where the previous one stood: nothing to measure.)
        let tracked = self.track && self.ticks > 1 && self.is_directed();
        if tracked {
            self.track_commands();
        }
        if tracked || self.steering != super::Steering::Off {
            // Steering is evaluated from the root the next tick starts at.
            self.encode_control();
        }
    }

    /// Whether `self` runs `model` (the same loaded model, not an equal copy).
    pub(super) fn runs(&self, model: &Arc<Model>) -> bool {
        Arc::ptr_eq(&self.model, model)
    }

    /// Foot lock, part 1: replace the previous tick's root step by one fitted to the contact
    /// points of the previous and the new pose, and place the new pose with it.
    fn refit_root(&mut self) {
        let model = self.model.clone();
        let Some(c) = model.manifest().contacts.as_ref() else {
            return;
        };
        // FK of the new pose in its facing frame (hips at (0, height, 0), no yaw).
        self.pose_fk(RootMotion::default());
        let n = foot_lock::point_count(c);
        let mut next = [Vec3::ZERO; MAX_POINTS];
        let mut ground = [0.0f32; MAX_POINTS];
        for (i, f) in c.feet.iter().take(n / POINTS).enumerate() {
            next[POINTS * i] = self.fk_pos[f.ankle];
            next[POINTS * i + 1] = self.fk_pos[f.toe];
            ground[POINTS * i..POINTS * (i + 1)].copy_from_slice(&foot_lock::grounds(f));
        }
        if self.lock.has_prev {
            let s = foot_lock::refit_step(
                &self.lock.prev_points[..n],
                &next[..n],
                &ground[..n],
                c.threshold,
                self.lock.step,
            );
            // A fit beyond any motion (wild poses, e.g. at a high temperature) is not used: the
            // decoded step, which was checked, stands.
            let s = if sound_step(s, self.tick_dt as f32) {
                s
            } else {
                self.lock.step
            };
            self.cur_root = self.prev_root;
            self.cur_root.integrate(s[0], s[1], s[2]);
        }
        self.lock.prev_points[..n].copy_from_slice(&next[..n]);
        self.lock.has_prev = true;
    }

    /// Foot lock, part 2: pin feet in contact and bend the legs (two-bone IK) to hold them;
    /// release lifted feet smoothly. Updates `cur` and the world positions.
    fn lock_legs(&mut self) {
        let model = self.model.clone();
        let Some(c) = model.manifest().contacts.as_ref() else {
            return;
        };
        let yaw = math::rotation_y(self.cur_root.yaw);
        let mut changed = false;
        for (f, pin) in c.feet.iter().zip(self.lock.pins.iter_mut()) {
            let a = self.fk_pos[f.ankle];
            let t = self.fk_pos[f.toe];
            let depth = (a.y - f.ankle_ground).min(t.y - f.toe_ground);
            pin.ankle.update(
                glam::Vec2::new(a.x, a.z),
                depth,
                c.threshold,
                foot_lock::MAX_REACH,
            );
            // The toe, where the animated foot would put it at the displayed ankle.
            let d = t - a;
            let shift = pin.ankle.offset;
            pin.toe.update(
                glam::Vec2::new(t.x + shift.x, t.z + shift.y),
                t.y - f.toe_ground,
                c.threshold,
                foot_lock::MAX_TOE_REACH,
            );
            let toe_offset = pin.toe.offset;
            if shift == glam::Vec2::ZERO && toe_offset == glam::Vec2::ZERO {
                continue;
            }
            let goal = a + Vec3::new(shift.x, 0.0, shift.y);
            let (h, k) = (self.fk_pos[f.upper], self.fk_pos[f.lower]);
            let (up, lo) = if shift == glam::Vec2::ZERO {
                (Quat::IDENTITY, Quat::IDENTITY)
            } else {
                foot_lock::two_bone_ik(h, k, a, goal, math::rotate(yaw, Vec3::Z))
                    .unwrap_or((Quat::IDENTITY, Quat::IDENTITY))
            };
            let parent = model.skeleton().parents[f.upper].max(0) as usize;
            let r_parent = self.fk_rot[parent];
            let r_upper = math::quat_mul(up, self.fk_rot[f.upper]);
            let r_lower = math::quat_mul(math::quat_mul(up, lo), self.fk_rot[f.lower]);
            // Turn the foot about the ankle so the toe reaches its pin: the pinned x, z at the
            // foot's length from the ankle (toe below the ankle as in the animation).
            let reach = glam::Vec2::new(d.x + toe_offset.x, d.z + toe_offset.y);
            let (len2, r2) = (d.length_squared(), reach.length_squared());
            let aim = if r2 < len2 {
                Vec3::new(reach.x, (len2 - r2).sqrt().copysign(d.y), reach.y)
            } else {
                d + Vec3::new(toe_offset.x, 0.0, toe_offset.y)
            };
            let turn = match (d.try_normalize(), aim.try_normalize()) {
                (Some(from), Some(to)) => math::rotation_arc(from, to),
                _ => Quat::IDENTITY,
            };
            let r_ankle = math::quat_mul(turn, self.fk_rot[f.ankle]);
            let locals = [
                (f.upper, math::quat_mul(r_parent.inverse(), r_upper)),
                (f.lower, math::quat_mul(r_upper.inverse(), r_lower)),
                (f.ankle, math::quat_mul(r_lower.inverse(), r_ankle)),
            ];
            if locals.iter().all(|(_, q)| q.is_finite()) {
                for (j, q) in locals {
                    self.cur[j].rotation = math::quat_normalize(q).to_array();
                }
                changed = true;
            }
        }
        if changed {
            self.update_world();
        }
    }

    /// FK of the current pose `cur` standing at `root` into `fk_pos` / `fk_rot`.
    fn pose_fk(&mut self, root: RootMotion) {
        for (l, t) in self.local.iter_mut().zip(&self.cur) {
            *l = Quat::from_array(t.rotation);
        }
        self.local[0] = math::quat_mul(math::rotation_y(root.yaw), self.local[0]);
        let hips = Vec3::from_array(root.position) + Vec3::from_array(self.cur[0].translation);
        forward_kinematics(
            self.model.skeleton(),
            &self.local,
            hips,
            &mut self.fk_pos,
            &mut self.fk_rot,
        );
    }

    /// World joint positions of the current pose from `cur` and `cur_root`.
    fn update_world(&mut self) {
        self.pose_fk(self.cur_root);
        for (w, p) in self.world.iter_mut().zip(&self.fk_pos) {
            *w = p.to_array();
        }
    }

    /// Ticks run since the last reset or priming.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Ticks that faulted since the last reset or priming (a health counter; 0 for a sound
    /// model): a decoded rotation that was not finite (the previous tick's was kept), a root
    /// step that was not finite or beyond any motion (faster than 20 m/s, turning faster than
    /// 30 rad/s, hips outside -1..5 m: the character stood still that tick), or a GRU state
    /// that left its range (the character went on from the model's first seed state). The
    /// caller never receives a non-finite or exploded value (docs/reliability.md).
    pub fn fault_ticks(&self) -> u64 {
        self.faults
    }

    /// Sets the GRU state to NaN, as a bad model or a hardware fault could (feature
    /// `internals`, for the self-healing tests): the next tick faults and recovers.
    #[cfg(feature = "internals")]
    #[doc(hidden)]
    pub fn corrupt_state_for_tests(&mut self) {
        self.h.fill(f32::NAN);
    }

    /// Render-time interpolation factor: the accumulated time since the last tick as a fraction
    /// of a tick, in `[0, 1)`: never 1, also when the fraction rounds to 1 in `f32` (at most the
    /// largest `f32` below 1).
    pub fn alpha(&self) -> f32 {
        ((self.accumulator / self.tick_dt) as f32).clamp(0.0, ALPHA_MAX)
    }

    /// The current tick's local joint transforms (canonical joint order). Joint 0 (hips) is
    /// relative to [`root_transform`](Self::root_transform); every other joint to its parent
    /// (translation = bone offset).
    pub fn pose(&self) -> &[Transform] {
        &self.cur
    }

    /// The previous tick's local joint transforms.
    pub fn previous_pose(&self) -> &[Transform] {
        &self.prev
    }

    /// The current tick's root transform in the world (ground point under the hips, yaw only;
    /// the translation rounded to `f32`: [`root_position`](Self::root_position) is exact).
    pub fn root_transform(&self) -> Transform {
        Transform {
            rotation: self.cur_root.rotation(),
            translation: self.root_in_world(self.cur_root).position,
        }
    }

    /// The current tick's root motion state (its position in the world, rounded to `f32`).
    pub fn current_root(&self) -> RootMotion {
        self.root_in_world(self.cur_root)
    }

    /// World-space joint positions of the current tick (each rounded once to `f32`: half an
    /// `f32` step of the coordinate, 0.5 mm at 10 km from the world origin;
    /// [`world_positions_from`](Self::world_positions_from) is as precise anywhere).
    pub fn world_positions(&self) -> &[[f32; 3]] {
        &self.world_out
    }

    /// Write the pose interpolated between the previous and current tick into `out` (at least
    /// [`Model::joint_count`] entries) and return the interpolated root transform.
    /// `alpha` is clamped to `[0, 1]`: 0 and below give the previous tick's pose and root, 1
    /// and above the current tick's, bit for bit ([`previous_pose`](Self::previous_pose),
    /// [`pose`](Self::pose), [`root_transform`](Self::root_transform)); NaN and infinities are
    /// [`Error::InvalidArgument`]. Rotations are blended by normalised lerp along the short
    /// arc. Allocation-free.
    pub fn interpolated_pose(&self, alpha: f32, out: &mut [Transform]) -> Result<Transform, Error> {
        if !alpha.is_finite() {
            return Err(Error::InvalidArgument("alpha must be finite"));
        }
        let j = self.cur.len();
        if out.len() < j {
            return Err(Error::BufferTooSmall {
                needed: j,
                got: out.len(),
            });
        }
        for ((o, a), b) in out.iter_mut().zip(&self.prev).zip(&self.cur) {
            *o = a.lerp(b, alpha);
        }
        let r = self.root_in_world(self.prev_root.lerp(&self.cur_root, alpha));
        Ok(Transform {
            rotation: r.rotation(),
            translation: r.position,
        })
    }

    /// Prime the stream from a prefix of `T` frames of motion on the model's canonical skeleton
    /// and restart the RNG with `rng_seed`.
    ///
    /// `rotations` holds `T * joint_count` local joint rotations `[x, y, z, w]` (frame-major;
    /// joint 0's is the hips' *world* rotation), `hips` the `T` world hips positions (metres,
    /// Y up). Frames are at the model rate. The GRU state is rebuilt from zero by running the
    /// inference path over the prefix (PoseEnc, trajectory encoder, posterior means); the
    /// current pose becomes the prefix's last frame and the root continues from it. The
    /// posterior sees no control over the prefix (the primed state depends on the prefix
    /// alone); the [`control`](Self::control) and [`steering`](Self::steering) are kept and
    /// apply from the next tick.
    ///
    /// Rejected without changing the character: an empty prefix, one of more than
    /// [`MAX_PREFIX_FRAMES`] frames ([`Error::PrefixTooLong`]), mismatched lengths, and NaN,
    /// infinite or zero-length quaternions or positions. Allocation-free.
    pub fn prime(
        &mut self,
        rotations: &[[f32; 4]],
        hips: &[[f32; 3]],
        rng_seed: u64,
    ) -> Result<(), Error> {
        let model = self.model.clone();
        let d = *model.dims();
        let j = d.joints;
        let t_len = hips.len();
        if t_len == 0 {
            return Err(Error::InvalidArgument(
                "prefix must hold at least one frame",
            ));
        }
        if t_len > MAX_PREFIX_FRAMES {
            return Err(Error::PrefixTooLong {
                frames: t_len,
                max: MAX_PREFIX_FRAMES,
            });
        }
        if rotations.len() != t_len * j {
            return Err(Error::InvalidArgument(
                "prefix rotations must hold joint_count quaternions per hips position",
            ));
        }
        if let Some(i) = hips.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(Error::NonFinite {
                what: "prefix hips positions",
                index: i,
            });
        }
        if let Some(i) = rotations.iter().position(|q| {
            let n2: f32 = q.iter().map(|v| v * v).sum();
            !(n2.is_finite() && n2 > 1e-12)
        }) {
            return Err(Error::NonFinite {
                what: "prefix rotations",
                index: i / j,
            });
        }
        self.h.fill(0.0);
        self.restart(RootMotion::default(), rng_seed);
        // The posterior sees no control over the prefix (every group dropped, a case the
        // trainer's dropout covers; docs/control.md): the primed state depends on the prefix
        // alone. The control is encoded again below, for the first generated tick.
        self.control_vec.fill(0.0);
        let mut yaw = [0.0f32; 2];
        let mut done = 0;
        for i in 0..t_len {
            let yaw_i = self.prime_fk(i, rotations, hips);
            yaw[i % 2] = yaw_i;
            if i >= 1 {
                let k = i - 1;
                self.prime_encode(k, (k, i), yaw);
                while i - done > d.horizon {
                    self.prime_posterior(done, i);
                    done += 1;
                }
            }
        }
        let last = t_len - 1;
        let from = last.saturating_sub(1);
        let root_vel = self.prime_encode(last, (from, last), yaw);
        // A prefix whose last frames jump would carry the jump into the next tick.
        let root_vel = if sound_step(root_vel, self.tick_dt as f32) {
            root_vel
        } else {
            [0.0; 3]
        };
        while done < t_len {
            self.prime_posterior(done, t_len);
            done += 1;
        }
        // The current pose is the prefix's last frame.
        let yl = yaw[last % 2];
        let hp = hips[last];
        for k in 0..j {
            let q = math::quat_normalize(Quat::from_array(rotations[last * j + k])).to_array();
            self.cur[k].rotation = if k == 0 { facing_relative(q, yl) } else { q };
            self.cur[k].translation = model.skeleton().offsets[k];
        }
        self.cur[0].translation = [0.0, hp[1], 0.0];
        self.cur_root = RootMotion {
            position: [hp[0], 0.0, hp[2]],
            yaw: crate::skeleton::wrap_angle(yl),
        };
        self.prev_root = self.cur_root;
        self.root = self.cur_root;
        self.root.integrate(root_vel[0], root_vel[1], root_vel[2]);
        self.prev.copy_from_slice(&self.cur);
        self.update_world();
        self.recentre();
        self.publish_world();
        self.encode_control();
        Ok(())
    }

    /// FK of prefix frame `i` into `prime_pos[(i % 2) * J ..]`; returns its facing yaw.
    fn prime_fk(&mut self, i: usize, rotations: &[[f32; 4]], hips: &[[f32; 3]]) -> f32 {
        let j = self.cur.len();
        for (l, q) in self.local.iter_mut().zip(&rotations[i * j..(i + 1) * j]) {
            *l = math::quat_normalize(Quat::from_array(*q));
        }
        forward_kinematics(
            self.model.skeleton(),
            &self.local,
            Vec3::from_array(hips[i]),
            &mut self.fk_pos,
            &mut self.fk_rot,
        );
        let slot = &mut self.prime_pos[(i % 2) * j..(i % 2 + 1) * j];
        for (s, p) in slot.iter_mut().zip(&self.fk_pos) {
            *s = p.to_array();
        }
        facing_yaw(slot, &self.model.manifest().facing)
    }

    /// Features of prefix frame `k` (positions from slot `k % 2`, velocity from frame `vel.0`
    /// to `vel.1`), normalised and encoded into the z ring. Returns the frame's raw root
    /// velocity `(vx, vz, yaw rate)`.
    fn prime_encode(&mut self, k: usize, vel: (usize, usize), yaw: [f32; 2]) -> [f32; 3] {
        let model = self.model.clone();
        let j = self.cur.len();
        let zd = model.dims().z();
        let win = model.dims().horizon + 1;
        let slot = |f: usize| (f % 2) * j..(f % 2 + 1) * j;
        frame_features(
            &self.prime_pos[slot(k)],
            yaw[k % 2],
            (&self.prime_pos[slot(vel.0)], yaw[vel.0 % 2]),
            (&self.prime_pos[slot(vel.1)], yaw[vel.1 % 2]),
            &mut self.feat,
        );
        let root_vel = [self.feat[3 * j], self.feat[3 * j + 1], self.feat[3 * j + 2]];
        step::normalise(&model, &mut self.feat);
        let r = (k % win) * zd;
        step::encode_pose(&model, &self.feat, &mut self.zring[r..r + zd], &mut self.sc);
        root_vel
    }

    /// Posterior step for prefix frame `k`, with the future window `k .. min(k + H, encoded - 1)`.
    fn prime_posterior(&mut self, k: usize, encoded: usize) {
        let model = self.model.clone();
        let d = *model.dims();
        let zd = d.z();
        let win = d.horizon + 1;
        let end = (k + d.horizon).min(encoded - 1);
        let ring = &self.zring;
        step::encode_future(
            &model,
            (k..=end).map(|t| &ring[(t % win) * zd..(t % win + 1) * zd]),
            &mut self.m_buf,
            &mut self.sc,
        );
        let r = (k % win) * zd;
        step::posterior_step(
            &model,
            &mut self.h,
            &ring[r..r + zd],
            &self.m_buf,
            &self.control_vec,
            &mut self.sc,
        );
    }

    /// The dynamics GRU state (`h_layers * h`, layer-major; feature `internals`).
    #[cfg(feature = "internals")]
    pub fn gru_state(&self) -> &[f32] {
        &self.h
    }

    /// The latent pose feature z of the last step (feature `internals`).
    #[cfg(feature = "internals")]
    pub fn latent_z(&self) -> &[f32] {
        self.sc.z()
    }

    /// The current latent s of the last step (feature `internals`).
    #[cfg(feature = "internals")]
    pub fn latent_s(&self) -> &[f32] {
        self.sc.s()
    }

    /// The root transform the next tick's pose will stand at (steering is evaluated from it;
    /// feature `internals`).
    #[cfg(feature = "internals")]
    pub fn next_root(&self) -> RootMotion {
        self.root_in_world(self.root)
    }
}
