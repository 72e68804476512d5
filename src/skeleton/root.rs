//! Root motion: the ground-projected, facing-aligned root transform and its integration.

use glam::Vec3;

/// Wrap an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    if !a.is_finite() {
        return 0.0;
    }
    let mut w = a % TAU;
    if w > PI {
        w -= TAU;
    } else if w <= -PI {
        w += TAU;
    }
    w
}

/// The character's root transform in the world: a point on the ground plane (`y = 0`) under the
/// hips and a yaw angle about +Y (facing `(sin yaw, 0, cos yaw)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootMotion {
    /// World position on the ground plane, metres (`position[1]` is kept at 0).
    pub position: [f32; 3],
    /// Facing angle about +Y, radians, kept in `(-pi, pi]`.
    pub yaw: f32,
}

impl Default for RootMotion {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            yaw: 0.0,
        }
    }
}

impl RootMotion {
    /// The yaw as a quaternion `[x, y, z, w]`.
    pub fn rotation(&self) -> [f32; 4] {
        crate::math::rotation_y(self.yaw).to_array()
    }

    /// Advance by one frame of root velocity: `(vx, vz)` is the planar displacement in the
    /// current facing frame, `yaw_rate` the change of facing angle (both per frame).
    /// Non-finite inputs are treated as zero so the root can never become NaN.
    pub fn integrate(&mut self, vx: f32, vz: f32, yaw_rate: f32) {
        let f = |v: f32| if v.is_finite() { v } else { 0.0 };
        let d = crate::math::rotate(
            crate::math::rotation_y(self.yaw),
            Vec3::new(f(vx), 0.0, f(vz)),
        );
        self.position[0] += d.x;
        self.position[2] += d.z;
        self.yaw = wrap_angle(self.yaw + f(yaw_rate));
    }

    /// Interpolate between two root transforms (position linearly, yaw along the short way).
    /// `alpha` is clamped to `[0, 1]`: 0 and below (and NaN) give `self`, 1 and above `next`,
    /// bit for bit.
    pub fn lerp(&self, next: &RootMotion, alpha: f32) -> RootMotion {
        if alpha >= 1.0 {
            return *next;
        }
        if alpha <= 0.0 || alpha.is_nan() {
            return *self;
        }
        let a = alpha;
        let p = |i: usize| self.position[i] + (next.position[i] - self.position[i]) * a;
        RootMotion {
            position: [p(0), p(1), p(2)],
            yaw: wrap_angle(self.yaw + wrap_angle(next.yaw - self.yaw) * a),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, PI};

    #[test]
    fn wraps_angles() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-5);
        assert!((wrap_angle(-3.0 * PI / 2.0) - FRAC_PI_2).abs() < 1e-5);
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    #[test]
    fn integrates_in_facing_frame() {
        let mut r = RootMotion {
            yaw: FRAC_PI_2,
            ..Default::default()
        };
        // Facing +X at yaw pi/2: forward (z) motion goes along +X.
        r.integrate(0.0, 1.0, 0.1);
        assert!((r.position[0] - 1.0).abs() < 1e-6 && r.position[2].abs() < 1e-6);
        assert!((r.yaw - (FRAC_PI_2 + 0.1)).abs() < 1e-6);
        r.integrate(f32::NAN, f32::INFINITY, f32::NAN);
        assert!(r.position.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn lerp_takes_short_way() {
        let a = RootMotion {
            yaw: PI - 0.1,
            ..Default::default()
        };
        let b = RootMotion {
            yaw: -PI + 0.1,
            ..Default::default()
        };
        let m = a.lerp(&b, 0.5);
        assert!(m.yaw.abs() > PI - 1e-4);
    }

    #[test]
    fn lerp_is_exact_at_and_beyond_the_ends() {
        let a = RootMotion {
            position: [0.1, 0.0, -0.7],
            yaw: PI - 0.1,
        };
        let b = RootMotion {
            position: [1.0 / 3.0, 0.0, 2.9],
            yaw: -PI + 0.3,
        };
        for t in [0.0, -2.0, f32::NAN] {
            assert_eq!(a.lerp(&b, t), a, "{t}");
        }
        for t in [1.0, 7.0, f32::INFINITY] {
            assert_eq!(a.lerp(&b, t), b, "{t}");
        }
    }
}
