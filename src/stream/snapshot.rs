//! Snapshot and restore of a character's complete state into caller bytes.
//!
//! Layout (little-endian): magic `DFNSNAP5`, the model fingerprint (`u64`), joint count and GRU
//! state size (`u32` each), RNG state and stream (`u64`), tick and fault counters (`u64`),
//! accumulator (`f64`), temperature (`f32`), tick cap (`u32`), three root transforms (next,
//! current, previous: x, y, z, yaw as `f32`), the GRU state, the current and previous poses
//! (7 `f32` per joint), the world positions (3 `f32` per joint), the foot-lock state (enabled and
//! has-history flags as `u32`, the last decoded root step (3 `f32`), the previous contact points
//! (`MAX_FEET * 2 * 3` `f32`), and per foot a pin: locked flag, target x/z, offset x/z, toe
//! locked flag, toe target x/z, toe offset x/z, as `f32`), the control (`docs/control.md`:
//! style as `u32`, `u32::MAX` for none; velocity flag `u32` and x, z `f32`; turn flag `u32` and
//! turn `f32`; steering kind `u32`, 0 off, 1 toward, 2 along, its x, z and speed `f32`; values
//! of absent groups are 0; command tracking: on flag `u32`, the velocity x, z and turn
//! corrections `f32`), the character's frame in the world (x, z as `f64`,
//! `stream::placement`), then an FNV-1a 64 checksum of everything before it. Restoring checks
//! all of it (the GRU state within ±1.5, unit rotations, the bone offsets of the model, the
//! hips above the root within 1 km, the roots
//! at most a tick's motion apart, their yaws within ±π and their positions near the frame's
//! origin, the joint positions within 10 m of the current root along x
//! and z, the foot lock's decoded step, contact points and pin offsets within their limits; the
//! control and steering as [`Character::set_control`] and
//! [`Character::set_steering`] do, the corrections against the tracking limits, the frame within
//! `MAX_WORLD_DISTANCE`) before changing the character. `DFNSNAP4` (before the frame),
//! `DFNSNAP3` (before command tracking), `DFNSNAP2` (before the control) and `DFNSNAP1` (before
//! the foot lock) snapshots are rejected.

use super::character::Character;
use super::control::{Control, Steering, check_control, check_steering};
use super::foot_lock::{self, FootLock, Hold, POINTS};
use super::placement::{MAX_WORLD_DISTANCE, RECENTRE_DISTANCE, RECENTRE_STEP};
use super::pose::Transform;
use super::tracking::{Tracking, limits};
use crate::Error;
use crate::model::MAX_FEET;
use crate::skeleton::RootMotion;
use glam::{Vec2, Vec3};
use rand_pcg::Pcg32;

const MAGIC: [u8; 8] = *b"DFNSNAP5";
const FIXED: usize = 8 + 8 + 4 + 4 + 8 + 8 + 8 + 8 + 8 + 4 + 4 + 3 * 16;
/// Foot-lock floats: step, previous contact points, pins.
const LOCK_F32S: usize = 3 + MAX_FEET * POINTS * 3 + MAX_FEET * PIN_F32S;
/// Floats per pin.
const PIN_F32S: usize = 10;
/// Foot-lock bytes: two `u32` flags and the floats.
const LOCK: usize = 8 + 4 * LOCK_F32S;
/// Control bytes: style, velocity flag and 2 floats, turn flag and 1 float, steering kind and
/// 3 floats, tracking flag and 3 floats.
const CONTROL: usize = 4 + 4 + 8 + 4 + 4 + 4 + 12 + 4 + 12;
/// Frame bytes: x and z as `f64`.
const FRAME: usize = 16;
use super::character::{MAX_STATE, sound_step};
/// Largest magnitude (m) of a joint's translation a restore takes.
const MAX_OFFSET: f32 = 1000.0;
/// Largest distance (m, along x or z) of a joint from the current root a restore takes (and,
/// added to [`MAX_OFFSET`], its largest height: the hips may stand that high).
const MAX_REACH: f32 = 10.0;
/// The style `u32` of "no style".
const NO_STYLE: u32 = u32::MAX;

/// Whether root `b` is within one tick (`dt` s) of any motion from `a` (`character`'s
/// limits of a sound step, with a margin for the foot lock's rounding).
fn within_a_tick(a: &RootMotion, b: &RootMotion, dt: f32) -> bool {
    let (dx, dz) = (b.position[0] - a.position[0], b.position[2] - a.position[2]);
    let turn = crate::skeleton::wrap_angle(b.yaw - a.yaw);
    sound_step([dx, dz, turn], 1.01 * dt) && a.position[1] == 0.0 && b.position[1] == 0.0
}

/// Whether root `r` is one a stream holds: its yaw wrapped to `[-π, π]` (every tick wraps
/// it) and its position near its frame's origin (the frame follows the root,
/// `stream::placement`; a step of the frame's grid of margin).
fn in_frame(r: &RootMotion) -> bool {
    let near = |v: f32| v.abs() <= RECENTRE_DISTANCE + RECENTRE_STEP;
    r.yaw.abs() <= std::f32::consts::PI && near(r.position[0]) && near(r.position[2])
}

struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.put(&x.to_le_bytes());
        }
    }
    fn root(&mut self, r: &RootMotion) {
        self.f32s(&r.position);
        self.f32s(&[r.yaw]);
    }
    fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }
    fn control(&mut self, c: &Control, s: &Steering, track: bool, t: &Tracking) {
        // A style index is below MAX_STYLES (checked by set_control).
        self.u32(c.style.map_or(NO_STYLE, |i| i as u32));
        self.u32(c.velocity.is_some() as u32);
        self.f32s(&c.velocity.unwrap_or([0.0; 2]));
        self.u32(c.turn.is_some() as u32);
        self.f32s(&[c.turn.unwrap_or(0.0)]);
        let (kind, v, speed) = match *s {
            Steering::Off => (0, [0.0; 2], 0.0),
            Steering::Toward { target, speed } => (1, target, speed),
            Steering::Along { direction, speed } => (2, direction, speed),
        };
        self.u32(kind);
        self.f32s(&[v[0], v[1], speed]);
        self.u32(track as u32);
        self.f32s(&[t.velocity[0], t.velocity[1], t.turn]);
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.buf[self.at..self.at + N]);
        self.at += N;
        a
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f32s(&mut self, out: &mut [f32]) {
        for x in out {
            *x = self.f32();
        }
    }
    fn root(&mut self) -> RootMotion {
        RootMotion {
            position: [self.f32(), self.f32(), self.f32()],
            yaw: self.f32(),
        }
    }
    /// The foot-lock state, or `None` when a flag is neither 0 nor 1.
    fn lock(&mut self) -> Option<FootLock> {
        let flag = |v: u32| (v <= 1).then_some(v == 1);
        let mut l = FootLock::new(flag(self.u32())?);
        l.has_prev = flag(self.u32())?;
        self.f32s(&mut l.step);
        for p in l.prev_points.iter_mut() {
            *p = Vec3::new(self.f32(), self.f32(), self.f32());
        }
        for p in l.pins.iter_mut() {
            for h in [&mut p.ankle, &mut p.toe] {
                let locked = self.f32();
                if locked != 0.0 && locked != 1.0 {
                    return None;
                }
                *h = Hold {
                    locked: locked == 1.0,
                    target: Vec2::new(self.f32(), self.f32()),
                    offset: Vec2::new(self.f32(), self.f32()),
                };
            }
        }
        Some(l)
    }
    /// The control, steering and command tracking, or `None` when a flag or kind is out of
    /// range or a value is not finite (whether the model takes them is checked by the caller).
    fn control(&mut self) -> Option<(Control, Steering, bool, Tracking)> {
        let flag = |v: u32| (v <= 1).then_some(v == 1);
        let style = match self.u32() {
            NO_STYLE => None,
            i => Some(i as usize),
        };
        let has_velocity = flag(self.u32())?;
        let v = [self.f32(), self.f32()];
        let has_turn = flag(self.u32())?;
        let turn = self.f32();
        let kind = self.u32();
        let (x, z, speed) = (self.f32(), self.f32(), self.f32());
        let track = flag(self.u32())?;
        let t = Tracking {
            velocity: [self.f32(), self.f32()],
            turn: self.f32(),
        };
        if ![
            v[0],
            v[1],
            turn,
            x,
            z,
            speed,
            t.velocity[0],
            t.velocity[1],
            t.turn,
        ]
        .iter()
        .all(|f| f.is_finite())
        {
            return None;
        }
        let steering = match kind {
            0 => Steering::Off,
            1 => Steering::Toward {
                target: [x, z],
                speed,
            },
            2 => Steering::Along {
                direction: [x, z],
                speed,
            },
            _ => return None,
        };
        let control = Control {
            style,
            velocity: has_velocity.then_some(v),
            turn: has_turn.then_some(turn),
        };
        Some((control, steering, track, t))
    }
    fn pose(&mut self, out: &mut [Transform]) {
        for t in out {
            self.f32s(&mut t.rotation);
            self.f32s(&mut t.translation);
        }
    }
}

impl Character {
    /// Bytes needed by [`snapshot`](Self::snapshot) (fixed for a model).
    pub fn snapshot_len(&self) -> usize {
        let j = self.cur.len();
        FIXED + 4 * (self.h.len() + 2 * 7 * j + 3 * j) + LOCK + CONTROL + FRAME + 8
    }

    /// Copy the complete state (GRU state, RNG, accumulator, counters, roots, poses, settings,
    /// foot lock, control and steering, frame) into `out`, returning the bytes written
    /// ([`snapshot_len`](Self::snapshot_len)). Allocation-free.
    pub fn snapshot(&self, out: &mut [u8]) -> Result<usize, Error> {
        let n = self.snapshot_len();
        if out.len() < n {
            return Err(Error::BufferTooSmall {
                needed: n,
                got: out.len(),
            });
        }
        let mut w = Writer { buf: out, at: 0 };
        w.put(&MAGIC);
        w.put(&self.model.fingerprint().to_le_bytes());
        w.put(&(self.cur.len() as u32).to_le_bytes());
        w.put(&(self.h.len() as u32).to_le_bytes());
        w.put(&self.rng.state().to_le_bytes());
        w.put(&self.rng.stream().to_le_bytes());
        w.put(&self.ticks.to_le_bytes());
        w.put(&self.faults.to_le_bytes());
        w.put(&self.accumulator.to_le_bytes());
        w.put(&self.temperature.to_le_bytes());
        w.put(&self.max_ticks.to_le_bytes());
        w.root(&self.root);
        w.root(&self.cur_root);
        w.root(&self.prev_root);
        w.f32s(&self.h);
        for t in self.cur.iter().chain(&self.prev) {
            w.f32s(&t.rotation);
            w.f32s(&t.translation);
        }
        for p in &self.world {
            w.f32s(p);
        }
        let l = &self.lock;
        w.put(&(l.enabled as u32).to_le_bytes());
        w.put(&(l.has_prev as u32).to_le_bytes());
        w.f32s(&l.step);
        for p in &l.prev_points {
            w.f32s(&p.to_array());
        }
        for h in l.pins.iter().flat_map(|p| [&p.ankle, &p.toe]) {
            w.f32s(&[h.locked as u32 as f32, h.target.x, h.target.y]);
            w.f32s(&[h.offset.x, h.offset.y]);
        }
        w.control(&self.control, &self.steering, self.track, &self.tracking);
        for v in self.frame {
            w.put(&v.to_le_bytes());
        }
        let c = crate::model::checksum(&w.buf[..w.at]);
        w.put(&c.to_le_bytes());
        Ok(n)
    }

    /// Restore a state written by [`snapshot`](Self::snapshot) of a character of the same model.
    /// The character is unchanged when the bytes are rejected: [`Error::SnapshotLength`] for a
    /// length other than [`snapshot_len`](Self::snapshot_len), [`Error::Snapshot`] for a wrong
    /// magic, model, checksum, or out-of-range values. Allocation-free.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), Error> {
        let n = self.snapshot_len();
        if bytes.len() != n {
            return Err(Error::SnapshotLength {
                expected: n,
                got: bytes.len(),
            });
        }
        if bytes[..8] != MAGIC {
            return Err(Error::Snapshot("not a dfn character snapshot (bad magic)"));
        }
        let stored = u64::from_le_bytes(bytes[n - 8..].try_into().unwrap_or([0; 8]));
        if crate::model::checksum(&bytes[..n - 8]) != stored {
            return Err(Error::Snapshot("checksum mismatch (corrupted snapshot)"));
        }
        let mut r = Reader { buf: bytes, at: 8 };
        if r.u64() != self.model.fingerprint() {
            return Err(Error::Snapshot("taken from a character of another model"));
        }
        if r.u32() as usize != self.cur.len() || r.u32() as usize != self.h.len() {
            return Err(Error::Snapshot("dimensions do not match this model"));
        }
        let (state, stream) = (r.u64(), r.u64());
        let (ticks, faults) = (r.u64(), r.u64());
        let acc = f64::from_le_bytes(r.take());
        let temperature = r.f32();
        let max_ticks = r.u32();
        let ok = acc.is_finite()
            && (0.0..self.tick_seconds()).contains(&acc)
            && temperature.is_finite()
            && (0.0..=10.0).contains(&temperature)
            && (1..=100_000).contains(&max_ticks);
        if !ok {
            return Err(Error::Snapshot("settings or accumulator out of range"));
        }
        // Check all floats are finite and the flags valid before touching the character.
        let start = r.at;
        let frame_at = n - 8 - FRAME;
        let control_at = frame_at - CONTROL;
        let lock_at = control_at - LOCK;
        let finite = |b: &[u8]| {
            b.chunks_exact(4)
                .all(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
        };
        if !finite(&bytes[start..lock_at]) || !finite(&bytes[lock_at + 8..control_at]) {
            return Err(Error::Snapshot("holds non-finite values"));
        }
        // Magnitudes a stream can reach: the GRU state within ±1 (tanh outputs mixed by a
        // convex gate; `MAX_STATE` leaves room for rounding), unit rotations, the model's bone
        // offsets, the hips within `MAX_OFFSET` above the root. Anything else would tick into
        // non-finite poses, or keep a joint far from the body for the rest of the stream.
        let mut v = Reader {
            buf: bytes,
            at: start + 3 * 16,
        };
        let state_ok = (0..self.h.len()).all(|_| v.f32().abs() <= MAX_STATE);
        // Every joint but the hips keeps its bone offset for the whole stream; the hips stand
        // above the root.
        let offsets = &self.model.skeleton().offsets;
        let j = self.cur.len();
        let poses_ok = (0..2 * j).all(|k| {
            let q = [v.f32(), v.f32(), v.f32(), v.f32()];
            let t = [v.f32(), v.f32(), v.f32()];
            let n2: f32 = q.iter().map(|x| x * x).sum();
            let t_ok = match k % j {
                0 => t[0] == 0.0 && t[2] == 0.0 && t[1].abs() <= MAX_OFFSET,
                b => t.map(f32::to_bits) == offsets[b].map(f32::to_bits),
            };
            (n2 - 1.0).abs() <= 1e-2 && t_ok
        });
        if !(state_ok && poses_ok) {
            return Err(Error::Snapshot(
                "GRU state, rotations or joint offsets out of range",
            ));
        }
        // The roots one tick apart at most, the joints near the current root: what a stream
        // holds. Otherwise the next tick, or a read of the world positions, would jump.
        let mut rr = Reader {
            buf: bytes,
            at: start,
        };
        let (next, cur, prev) = (rr.root(), rr.root(), rr.root());
        let dt = self.tick_seconds() as f32;
        if !(within_a_tick(&prev, &cur, dt) && within_a_tick(&cur, &next, dt)) {
            return Err(Error::Snapshot("roots further apart than a tick's motion"));
        }
        if ![next, cur, prev].iter().all(in_frame) {
            return Err(Error::Snapshot(
                "a root's yaw beyond ±π or its position beyond its frame",
            ));
        }
        let near = (0..self.world.len()).all(|_| {
            let p = [v.f32(), v.f32(), v.f32()];
            (p[0] - cur.position[0]).abs() <= MAX_REACH
                && (p[2] - cur.position[2]).abs() <= MAX_REACH
                && p[1].abs() <= MAX_OFFSET + MAX_REACH
        });
        if !near {
            return Err(Error::Snapshot("joint positions far from the root"));
        }
        let lock = Reader {
            buf: bytes,
            at: lock_at,
        }
        .lock()
        .ok_or(Error::Snapshot("foot-lock flags out of range"))?;
        if lock.enabled && self.model.manifest().contacts.is_none() {
            return Err(Error::Snapshot("foot lock on for a model without contacts"));
        }
        // What the foot lock holds stays within its limits: the last decoded root step within
        // a tick's motion (the root refit falls back on it), the contact points near the
        // root, the pins' offsets within their reach.
        let step_ok = sound_step(lock.step, 1.01 * dt);
        let points_ok = lock.prev_points.iter().all(|p| {
            p.x.abs() <= MAX_REACH && p.z.abs() <= MAX_REACH && p.y.abs() <= MAX_OFFSET + MAX_REACH
        });
        let reach_ok = lock.pins.iter().all(|p| {
            p.ankle.offset.length() <= 1.01 * foot_lock::MAX_REACH
                && p.toe.offset.length() <= 1.01 * foot_lock::MAX_TOE_REACH
        });
        if !(step_ok && points_ok && reach_ok) {
            return Err(Error::Snapshot("foot-lock state out of range"));
        }
        let (control, steering, track, tracking) = Reader {
            buf: bytes,
            at: control_at,
        }
        .control()
        .ok_or(Error::Snapshot("control flags or values out of range"))?;
        let spec = self.model.control();
        if check_control(spec, &control).is_err() || check_steering(spec, &steering).is_err() {
            return Err(Error::Snapshot(
                "a control or steering this model does not take",
            ));
        }
        let mut fr = Reader {
            buf: bytes,
            at: frame_at,
        };
        let frame = [f64::from_le_bytes(fr.take()), f64::from_le_bytes(fr.take())];
        if !frame
            .iter()
            .all(|v| v.is_finite() && v.abs() <= MAX_WORLD_DISTANCE)
        {
            return Err(Error::Snapshot("frame not finite or too far"));
        }
        let limits = spec.map_or([0.0; 2], |spec| limits(spec, control.style));
        let within = |x: f32, l: f32| x.abs() <= l;
        if !(within(tracking.velocity[0], limits[0])
            && within(tracking.velocity[1], limits[0])
            && within(tracking.turn, limits[1]))
        {
            return Err(Error::Snapshot("command-tracking corrections out of range"));
        }
        self.rng = Pcg32::from_state(state, stream);
        self.ticks = ticks;
        self.faults = faults;
        self.accumulator = acc;
        self.temperature = temperature;
        self.max_ticks = max_ticks;
        self.root = r.root();
        self.cur_root = r.root();
        self.prev_root = r.root();
        r.f32s(&mut self.h);
        r.pose(&mut self.cur);
        r.pose(&mut self.prev);
        for p in self.world.iter_mut() {
            r.f32s(p);
        }
        self.lock = lock;
        self.control = control;
        self.steering = steering;
        self.track = track;
        self.tracking = tracking;
        self.frame = frame;
        self.publish_world();
        self.encode_control();
        Ok(())
    }
}
