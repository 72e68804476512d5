//! Foot locking: keeps the feet that touch the ground from sliding.
//!
//! Two corrections run per tick after the pose is decoded, both allocation-free:
//!
//! 1. **Root refit.** The decoded root step (planar velocity and yaw rate) is replaced, in
//!    proportion to how firmly the feet touch the ground, by the rigid planar motion (yaw +
//!    shift, a weighted 2-D Procrustes fit) that keeps the contact points of the previous pose
//!    where they were. This phase-locks the root to the legs.
//! 2. **Leg lock.** A foot that comes into contact is pinned where it touched down; while it
//!    stays in contact, a two-bone IK on the leg (upper leg and knee; the foot keeps its world
//!    orientation) holds the ankle at the pinned ground position (height follows the
//!    animation). When the foot lifts, the offset to the animated foot decays over a few ticks
//!    instead of popping. A pin never holds the foot more than [`MAX_REACH`] from the
//!    animation; beyond that the pin is dragged along. A toe in contact is pinned the same
//!    way, by turning the foot about the ankle (at most [`MAX_TOE_REACH`] off the animation),
//!    so the toe does not swing around the pinned ankle.
//!
//! The contact test uses the ground heights of the model's [`FootContacts`].

use crate::math;
use crate::model::{FootContact, FootContacts, MAX_FEET};
use crate::skeleton::wrap_angle;
use glam::{Quat, Vec2, Vec3};

/// Height band (m) above the contact threshold over which the root refit fades out and within
/// which a pinned foot stays pinned (hysteresis).
pub const RELEASE_BAND: f32 = 0.03;
/// Farthest (m) a pinned foot is held from where the animation puts it.
pub const MAX_REACH: f32 = 0.25;
/// Per-tick factor by which a released foot's offset from the animation decays.
pub const RELEASE_DECAY: f32 = 0.6;
/// Mean squared spread (m²) of the contact points from which the refit trusts their rotation
/// fully (less spread: proportionally less).
const ROTATION_SPREAD: f32 = 0.01;
/// Sine of the knee angle below which the bend hint enters the knee's plane.
const KNEE_HINT: f32 = 0.1;
/// Farthest (m) a pinned toe is held from where the animated foot puts it.
pub const MAX_TOE_REACH: f32 = 0.15;
/// Largest change (radians) the refit makes to one tick's yaw rate.
pub const MAX_YAW_CORRECTION: f32 = 0.1;
/// Contact points per foot: ankle and toe.
pub(crate) const POINTS: usize = 2;

/// One held point (an ankle or a toe): where it is pinned and how far the displayed point is
/// from where the animation puts it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Hold {
    /// Whether the point is pinned.
    pub locked: bool,
    /// The pinned position (world x, z).
    pub target: Vec2,
    /// Displayed minus animated position (world x, z).
    pub offset: Vec2,
}

impl Hold {
    /// One tick for a point the animation puts at `here` (x, z), `depth` above its ground:
    /// within `threshold` (plus [`RELEASE_BAND`] once pinned) it is pinned where it is
    /// displayed and held there, at most `reach` from `here` (the pin is dragged beyond);
    /// above, the offset decays by [`RELEASE_DECAY`].
    pub fn update(&mut self, here: Vec2, depth: f32, threshold: f32, reach: f32) {
        let limit = threshold + if self.locked { RELEASE_BAND } else { 0.0 };
        if depth < limit {
            if !self.locked {
                self.locked = true;
                self.target = here + self.offset;
            }
            let mut o = self.target - here;
            let len = o.length();
            if len > reach {
                o *= reach / len;
                self.target = here + o;
            }
            self.offset = o;
        } else {
            self.locked = false;
            self.offset *= RELEASE_DECAY;
            if self.offset.length_squared() < 1e-8 {
                self.offset = Vec2::ZERO;
            }
        }
        if !(self.offset.is_finite() && self.target.is_finite()) {
            *self = Hold::default();
        }
    }
}

/// One foot's pins.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Pin {
    /// The ankle; its offset is what the leg IK applies.
    pub ankle: Hold,
    /// The toe, relative to the animated foot placed at the displayed ankle.
    pub toe: Hold,
}

/// Per-character foot-lock state.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct FootLock {
    /// Whether foot locking runs.
    pub enabled: bool,
    /// Whether `prev_points` and `step` describe the previous tick.
    pub has_prev: bool,
    /// Facing-frame contact points (ankle, toe per foot) of the previous decoded pose.
    pub prev_points: [Vec3; MAX_FEET * POINTS],
    /// The root step `(vx, vz, yaw rate)` decoded with the previous pose.
    pub step: [f32; 3],
    /// The pins.
    pub pins: [Pin; MAX_FEET],
}

impl FootLock {
    /// A fresh state, enabled or not.
    pub fn new(enabled: bool) -> FootLock {
        FootLock {
            enabled,
            has_prev: false,
            prev_points: [Vec3::ZERO; MAX_FEET * POINTS],
            step: [0.0; 3],
            pins: [Pin::default(); MAX_FEET],
        }
    }

    /// Forget the history (new stream), keeping `enabled`.
    pub fn clear(&mut self) {
        *self = FootLock::new(self.enabled);
    }
}

/// Ground heights of a foot's contact points (ankle, toe).
pub(crate) fn grounds(f: &FootContact) -> [f32; POINTS] {
    [f.ankle_ground, f.toe_ground]
}

/// The root step `(vx, vz, yaw rate)` that moves contact points `prev` (facing frame of the
/// previous pose) onto `next` (facing frame of the new pose) rigidly, blended with the decoded
/// `step` by contact weight. Point `i` weighs 1 while both its heights are within `threshold`
/// of `ground[i]`, fading to 0 over [`RELEASE_BAND`] above. Returns `step` unchanged when no
/// point is in contact or the fit is not finite.
pub fn refit_step(
    prev: &[Vec3],
    next: &[Vec3],
    ground: &[f32],
    threshold: f32,
    step: [f32; 3],
) -> [f32; 3] {
    let n = prev.len().min(next.len()).min(ground.len());
    let weight = |i: usize| {
        let h = prev[i].y.max(next[i].y);
        ((ground[i] + threshold + RELEASE_BAND - h) / RELEASE_BAND).clamp(0.0, 1.0)
    };
    let (mut wsum, mut ca, mut cb) = (0.0f32, Vec2::ZERO, Vec2::ZERO);
    for i in 0..n {
        let w = weight(i);
        wsum += w;
        ca += xz(prev[i]) * w;
        cb += xz(next[i]) * w;
    }
    if wsum.is_nan() || wsum <= 1e-6 {
        return step;
    }
    ca /= wsum;
    cb /= wsum;
    // Rotation about +Y by `t` maps (x, z) to (x cos t + z sin t, -x sin t + z cos t); the best
    // `t` maximises sum w a . R(t) b: t = atan2(sum w (a_x b_z - a_z b_x), sum w a . b).
    let (mut dot, mut cross, mut spread) = (0.0f32, 0.0f32, 0.0f32);
    for i in 0..n {
        let w = weight(i);
        let (a, b) = (xz(prev[i]) - ca, xz(next[i]) - cb);
        dot += w * a.dot(b);
        cross += w * (a.x * b.y - a.y * b.x);
        spread += w * b.length_squared();
    }
    let k = wsum.min(1.0);
    let mut yaw_rate = step[2];
    if spread > 1e-8 {
        let fit = math::atan2(cross, dot);
        let trust = k * (spread / wsum / ROTATION_SPREAD).min(1.0);
        yaw_rate +=
            (trust * wrap_angle(fit - yaw_rate)).clamp(-MAX_YAW_CORRECTION, MAX_YAW_CORRECTION);
    }
    // Shift so the weighted centroid stays put: v + R(yaw) cb = ca.
    let rb = math::rotate(math::rotation_y(yaw_rate), Vec3::new(cb.x, 0.0, cb.y));
    let v = Vec2::new(ca.x - rb.x, ca.y - rb.z);
    let out = [
        step[0] + k * (v.x - step[0]),
        step[1] + k * (v.y - step[1]),
        yaw_rate,
    ];
    if out.iter().all(|x| x.is_finite()) {
        out
    } else {
        step
    }
}

/// Two-bone IK: rotations that bring the end `a` of the chain `h -> k -> a` (hip, knee, ankle
/// world positions) to `target`, keeping both bone lengths. Returns `(upper, lower)` world-space
/// rotations: the upper bone's new world rotation is `upper * R_upper`, the lower bone's
/// `upper * lower * R_lower`. A target out of reach is approached as near as the chain allows.
/// `bend` is the direction the knee bends towards (used only when the chain is straight).
/// `None` when the input is degenerate or not finite.
pub fn two_bone_ik(h: Vec3, k: Vec3, a: Vec3, target: Vec3, bend: Vec3) -> Option<(Quat, Quat)> {
    let (u, l) = (k - h, a - k);
    let (l1, l2) = (u.length(), l.length());
    if !(l1 > 1e-5 && l2 > 1e-5 && target.is_finite()) {
        return None;
    }
    let reach = (target - h)
        .length()
        .clamp((l1 - l2).abs() + 1e-4, l1 + l2 - 1e-4);
    // Interior knee angle for the reach (law of cosines).
    let theta =
        math::acos(((l1 * l1 + l2 * l2 - reach * reach) / (2.0 * l1 * l2)).clamp(-1.0, 1.0));
    // The knee's plane: its normal is (k->h) x (k->a). A nearly straight knee's plane is
    // noise, so the hint's plane (normal bend x (k->h)) is mixed in, fading in as the knee's
    // sine drops below KNEE_HINT: the knee cannot flip sides between ticks, and a bent knee
    // keeps its own plane.
    let e1 = (-u) / l1;
    let normal = (-u).cross(l);
    let sine = normal.length() / (l1 * l2);
    let w = (1.0 - sine / KNEE_HINT).max(0.0) * KNEE_HINT * l1 * l2;
    let n = (normal + bend.cross(e1).normalize_or_zero() * w).try_normalize()?;
    // The lower bone's new direction: at angle theta from k->h, in the knee's plane.
    let e2 = n.cross(e1);
    let (sin, cos) = math::sin_cos(theta);
    let dir = e1 * cos + e2 * sin;
    let lower = math::rotation_arc(l / l2, dir);
    let a1 = k + math::rotate(lower, l);
    let from = (a1 - h).try_normalize()?;
    let to = (target - h).try_normalize()?;
    let upper = math::rotation_arc(from, to);
    (upper.is_finite() && lower.is_finite()).then_some((upper, lower))
}

/// The horizontal (x, z) part of a point.
fn xz(p: Vec3) -> Vec2 {
    Vec2::new(p.x, p.z)
}

/// Number of contact points of `c` (ankle and toe per foot, at most `MAX_FEET` feet).
pub(crate) fn point_count(c: &FootContacts) -> usize {
    c.feet.len().min(MAX_FEET) * POINTS
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rigid(yaw: f32, v: Vec2, p: Vec3) -> Vec3 {
        // Inverse of world = v + R(yaw) next: next = R(-yaw) (prev - v).
        Quat::from_rotation_y(-yaw) * (p - Vec3::new(v.x, 0.0, v.y))
    }

    #[test]
    fn refit_recovers_a_rigid_step_of_grounded_feet() {
        let prev = [
            Vec3::new(0.1, 0.08, 0.05),
            Vec3::new(0.12, 0.03, 0.2),
            Vec3::new(-0.1, 0.08, -0.05),
            Vec3::new(-0.08, 0.03, 0.1),
        ];
        let (yaw, v) = (0.1, Vec2::new(0.02, -0.03));
        let next: Vec<Vec3> = prev.iter().map(|&p| rigid(yaw, v, p)).collect();
        let ground = [0.08, 0.03, 0.08, 0.03];
        let out = refit_step(&prev, &next, &ground, 0.05, [0.5, 0.5, 0.05]);
        assert!((out[0] - v.x).abs() < 1e-5, "{out:?}");
        assert!((out[1] - v.y).abs() < 1e-5, "{out:?}");
        assert!((out[2] - yaw).abs() < 1e-5, "{out:?}");
    }

    #[test]
    fn refit_changes_the_yaw_rate_by_at_most_the_cap() {
        let prev = [Vec3::new(0.2, 0.08, 0.0), Vec3::new(-0.2, 0.08, 0.0)];
        let next: Vec<Vec3> = prev.iter().map(|&p| rigid(0.5, Vec2::ZERO, p)).collect();
        let out = refit_step(&prev, &next, &[0.08, 0.08], 0.05, [0.0, 0.0, 0.0]);
        assert!((out[2] - MAX_YAW_CORRECTION).abs() < 1e-6, "{out:?}");
    }

    #[test]
    fn refit_keeps_the_decoded_step_in_the_air_and_on_bad_input() {
        let prev = [Vec3::new(0.1, 0.5, 0.0), Vec3::new(0.1, 0.4, 0.1)];
        let next = [Vec3::new(0.0, 0.5, 0.0), Vec3::new(0.0, 0.4, 0.1)];
        let step = [0.1, 0.2, 0.3];
        assert_eq!(refit_step(&prev, &next, &[0.08, 0.03], 0.05, step), step);
        let nan = [Vec3::splat(f32::NAN), Vec3::splat(f32::NAN)];
        assert_eq!(refit_step(&nan, &nan, &[0.08, 0.03], 0.05, step), step);
        assert_eq!(refit_step(&[], &[], &[], 0.05, step), step);
    }

    #[test]
    fn refit_blends_by_contact_weight() {
        // Half-way up the release band: half the correction.
        let y = 0.08 + 0.05 + RELEASE_BAND / 2.0;
        let prev = [Vec3::new(0.0, y, 0.0)];
        let next = [Vec3::new(-0.1, y, 0.0)];
        let out = refit_step(&prev, &next, &[0.08], 0.05, [0.0, 0.0, 0.0]);
        assert!((out[0] - 0.05).abs() < 1e-5, "{out:?}");
    }

    #[test]
    fn a_hold_pins_drags_and_releases_smoothly() {
        let mut h = Hold::default();
        // Touch down at (1, 0): pinned there; the animation moves on, the display stays.
        h.update(Vec2::new(1.0, 0.0), 0.0, 0.05, 0.25);
        assert!(h.locked && h.offset == Vec2::ZERO);
        h.update(Vec2::new(1.1, 0.0), 0.06, 0.05, 0.25); // within the release band: held
        assert!(h.locked);
        assert!((h.offset - Vec2::new(-0.1, 0.0)).length() < 1e-6);
        // Pulled beyond the reach: dragged along at the reach.
        h.update(Vec2::new(1.5, 0.0), 0.0, 0.05, 0.25);
        assert!((h.offset.length() - 0.25).abs() < 1e-6);
        assert!((h.target - Vec2::new(1.25, 0.0)).length() < 1e-6);
        // Lifted: released, the offset decays instead of popping.
        h.update(Vec2::new(1.5, 0.0), 0.2, 0.05, 0.25);
        assert!(!h.locked);
        assert!((h.offset.length() - 0.25 * RELEASE_DECAY).abs() < 1e-6);
        // Touching down again continues from the displayed position.
        h.update(Vec2::new(1.6, 0.0), 0.0, 0.05, 0.25);
        assert!(h.locked);
        assert!((h.target - Vec2::new(1.6 - 0.25 * RELEASE_DECAY, 0.0)).length() < 1e-6);
        // Non-finite input never sticks.
        h.update(Vec2::splat(f32::NAN), 0.0, 0.05, 0.25);
        assert_eq!(h, Hold::default());
        for _ in 0..100 {
            h.update(Vec2::ZERO, 1.0, 0.05, 0.25);
        }
        assert_eq!(h.offset, Vec2::ZERO);
    }

    #[test]
    fn ik_reaches_a_reachable_target_and_keeps_bone_lengths() {
        let (h, k, a) = (
            Vec3::new(0.1, 0.9, 0.0),
            Vec3::new(0.1, 0.5, 0.05),
            Vec3::new(0.1, 0.1, 0.0),
        );
        for target in [
            Vec3::new(0.15, 0.12, 0.1),
            Vec3::new(0.0, 0.2, -0.1),
            Vec3::new(0.1, 0.3, 0.0),
        ] {
            let (up, lo) = two_bone_ik(h, k, a, target, Vec3::Z).unwrap();
            let k2 = h + up * (k - h);
            let a2 = k2 + up * lo * (a - k);
            assert!((a2 - target).length() < 1e-4, "{a2} vs {target}");
            assert!(((k2 - h).length() - (k - h).length()).abs() < 1e-5);
            assert!(((a2 - k2).length() - (a - k).length()).abs() < 1e-5);
        }
    }

    #[test]
    fn ik_to_the_current_ankle_changes_nothing() {
        let (h, k, a) = (
            Vec3::new(0.1, 0.9, 0.0),
            Vec3::new(0.12, 0.5, 0.08),
            Vec3::new(0.1, 0.1, 0.0),
        );
        let (up, lo) = two_bone_ik(h, k, a, a, Vec3::Z).unwrap();
        assert!(up.angle_between(Quat::IDENTITY) < 1e-3, "{up}");
        assert!(lo.angle_between(Quat::IDENTITY) < 1e-3, "{lo}");
    }

    #[test]
    fn ik_stretches_towards_an_unreachable_target_without_nan() {
        let (h, k, a) = (
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::ZERO,
        );
        // Straight chain, target beyond reach and target at the hip: finite, lengths kept.
        for target in [Vec3::new(0.0, -1.0, 0.5), Vec3::new(0.0, 0.9, 0.0)] {
            let (up, lo) = two_bone_ik(h, k, a, target, Vec3::Z).unwrap();
            let k2 = h + up * (k - h);
            let a2 = k2 + up * lo * (a - k);
            assert!(a2.is_finite() && k2.is_finite());
            assert!(((a2 - k2).length() - 0.5).abs() < 1e-4);
        }
        // The bend hint decides the way a straight knee folds: towards +Z.
        let (up, _) = two_bone_ik(h, k, a, Vec3::new(0.0, 0.3, 0.0), Vec3::Z).unwrap();
        assert!((h + up * (k - h)).z > 0.0);
        assert!(two_bone_ik(h, h, a, Vec3::ZERO, Vec3::Z).is_none());
        assert!(two_bone_ik(h, k, a, Vec3::splat(f32::NAN), Vec3::Z).is_none());
    }
}
