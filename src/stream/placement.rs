//! Where a character stands in the world: its frame, kept near the root so that the tick's
//! `f32` maths stays precise at any distance from the world origin (docs/reliability.md, "Far
//! from the origin").
//!
//! A character computes in its own frame: the root, the previous roots, the joint positions and
//! the pinned feet are `f32` values relative to [`Character::frame`], an `f64` point on the
//! ground. When the root strays more than [`RECENTRE_DISTANCE`] from the frame's origin, the
//! end of the tick moves the frame by a whole multiple of [`RECENTRE_STEP`] toward it and every
//! position the character holds by the opposite amount, so the `f32` values stay below about
//! 300 m, where their spacing is 30 µm or finer. The world positions the character hands out are
//! the frame plus those values, added in `f64` and rounded once to `f32`: exact to half an `f32`
//! step of the world coordinate (0.5 mm at 10 km). [`Character::world_positions_from`] gives
//! them relative to a point of the game's choosing, as precise as near the origin.
//!
//! A frame at the origin adds nothing: a character that never strays 256 m from where it
//! started computes and hands out exactly what it did before frames existed.

use super::character::Character;
use crate::Error;
use crate::skeleton::RootMotion;

/// How far (m, along x or z) the root may stray from its frame's origin before the frame
/// moves.
pub(super) const RECENTRE_DISTANCE: f32 = 256.0;

/// The frame moves by whole multiples of this (m): a power of two, so the moves are exact in
/// `f32` for every position near the root.
pub(super) const RECENTRE_STEP: f32 = 64.0;

/// The largest distance (m, along x or z) from the world origin a character may be placed at
/// ([`Character::set_position`]), a million kilometres: beyond it the world positions, which
/// are `f32`, would not keep a metre of precision.
pub const MAX_WORLD_DISTANCE: f64 = 1.0e9;

/// Position `p` of a frame at `frame` (`[x, z]`) in the world, added in `f64` (exact: `y` is
/// `p`'s).
fn in_world(frame: [f64; 2], p: [f32; 3]) -> [f64; 3] {
    [frame[0] + p[0] as f64, p[1] as f64, frame[1] + p[2] as f64]
}

impl Character {
    /// The current tick's root position in the world, exactly (`f64`; `y` is 0). Equal to
    /// [`root_transform`](Self::root_transform)'s translation before that is rounded to `f32`.
    pub fn root_position(&self) -> [f64; 3] {
        self.to_world(self.cur_root.position)
    }

    /// Move the character so that its current root stands at `(x, z)` on the ground, with its
    /// pinned feet, joint positions, previous pose and next tick: the motion goes on unchanged
    /// (the stream's bits relative to the root do not change), only where it happens. For
    /// spawning or teleporting a character; its facing is kept. A [`Steering::Toward`]
    /// target stays where it is in the world.
    ///
    /// Errors: [`Error::NonFinite`] for a NaN or infinite coordinate,
    /// [`Error::InvalidArgument`] for one beyond [`MAX_WORLD_DISTANCE`]; the character is then
    /// unchanged. Allocation-free.
    ///
    /// [`Steering::Toward`]: super::Steering::Toward
    pub fn set_position(&mut self, x: f64, z: f64) -> Result<(), Error> {
        if let Some(i) = [x, z].iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "position",
                index: i,
            });
        }
        if x.abs() > MAX_WORLD_DISTANCE || z.abs() > MAX_WORLD_DISTANCE {
            return Err(Error::InvalidArgument(
                "position must be within 1e9 m of the world origin",
            ));
        }
        let r = self.cur_root.position;
        self.frame = [x - r[0] as f64, z - r[2] as f64];
        self.publish_world();
        // The root moved: a steering's command with it.
        self.encode_control();
        Ok(())
    }

    /// World-space joint positions of the current tick relative to `origin` (`out[j] =
    /// world[j] - origin`, computed in `f64` and rounded once): as precise far from the world
    /// origin as near it when `origin` is near the character (a game with a floating origin
    /// passes its own). `out` needs [`Model::joint_count`](crate::Model::joint_count) entries
    /// (more are left alone).
    ///
    /// Errors: [`Error::BufferTooSmall`], [`Error::NonFinite`] for a NaN or infinite origin.
    /// Allocation-free.
    pub fn world_positions_from(
        &self,
        origin: [f64; 3],
        out: &mut [[f32; 3]],
    ) -> Result<(), Error> {
        if let Some(i) = origin.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "origin",
                index: i,
            });
        }
        let j = self.world.len();
        if out.len() < j {
            return Err(Error::BufferTooSmall {
                needed: j,
                got: out.len(),
            });
        }
        let d = [
            self.frame[0] - origin[0],
            -origin[1],
            self.frame[1] - origin[2],
        ];
        for (o, p) in out.iter_mut().zip(&self.world) {
            *o = std::array::from_fn(|k| (d[k] + p[k] as f64) as f32);
        }
        Ok(())
    }

    /// A position of the character's frame in the world (`f64`).
    pub(super) fn to_world(&self, p: [f32; 3]) -> [f64; 3] {
        in_world(self.frame, p)
    }

    /// A root of the character's frame in the world, rounded to `f32`.
    pub(super) fn root_in_world(&self, r: RootMotion) -> RootMotion {
        RootMotion {
            position: self.to_world(r.position).map(|v| v as f32),
            yaw: r.yaw,
        }
    }

    /// Fill the world positions handed out from the frame's.
    pub(super) fn publish_world(&mut self) {
        let f = self.frame;
        for (o, p) in self.world_out.iter_mut().zip(&self.world) {
            *o = in_world(f, *p).map(|v| v as f32);
        }
    }

    /// End of a tick: when the next tick's root has strayed more than [`RECENTRE_DISTANCE`]
    /// from the frame's origin, move the frame to the nearest multiple of [`RECENTRE_STEP`]
    /// under it, and everything the character holds in its frame by the opposite amount.
    pub(super) fn recentre(&mut self) {
        let p = self.root.position;
        let step = |v: f32| {
            if v.abs() > RECENTRE_DISTANCE {
                (v / RECENTRE_STEP).round() * RECENTRE_STEP
            } else {
                0.0
            }
        };
        let (dx, dz) = (step(p[0]), step(p[2]));
        if dx == 0.0 && dz == 0.0 {
            return;
        }
        for r in [&mut self.root, &mut self.cur_root, &mut self.prev_root] {
            r.position[0] -= dx;
            r.position[2] -= dz;
        }
        for w in self.world.iter_mut() {
            w[0] -= dx;
            w[2] -= dz;
        }
        for h in self
            .lock
            .pins
            .iter_mut()
            .flat_map(|p| [&mut p.ankle, &mut p.toe])
        {
            h.target.x -= dx;
            h.target.y -= dz;
        }
        self.frame[0] += dx as f64;
        self.frame[1] += dz as f64;
    }
}
