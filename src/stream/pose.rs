//! Pose types at the runtime's boundary (plain arrays, `#[repr(C)]`, bytemuck `Pod`).

use bytemuck::{Pod, Zeroable};
use glam::{Quat, Vec3};

/// A rigid transform: unit quaternion `[x, y, z, w]` then translation `[x, y, z]` in metres
/// (28 bytes, no padding; the same layout as `dfn_transform` in the C header).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Transform {
    /// Rotation, unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
    /// Translation, metres.
    pub translation: [f32; 3],
}

impl Transform {
    /// No rotation, no translation.
    pub const IDENTITY: Transform = Transform {
        rotation: [0.0, 0.0, 0.0, 1.0],
        translation: [0.0; 3],
    };

    /// Interpolate: rotations by normalised lerp along the short arc, translations linearly.
    /// `alpha` is clamped to `[0, 1]`: 0 and below (and NaN) give `self`, 1 and above `next`,
    /// bit for bit.
    pub fn lerp(&self, next: &Transform, alpha: f32) -> Transform {
        if alpha >= 1.0 {
            return *next;
        }
        if alpha <= 0.0 || alpha.is_nan() {
            return *self;
        }
        let a = alpha;
        Transform {
            rotation: nlerp(self.rotation, next.rotation, a),
            translation: Vec3::from_array(self.translation)
                .lerp(Vec3::from_array(next.translation), a)
                .to_array(),
        }
    }
}

/// Normalised lerp of unit quaternions along the short arc.
fn nlerp(a: [f32; 4], b: [f32; 4], t: f32) -> [f32; 4] {
    let qa = Quat::from_array(a);
    let mut qb = Quat::from_array(b);
    if crate::math::quat_dot(qa, qb) < 0.0 {
        qb = -qb;
    }
    let q = qa * (1.0 - t) + qb * t;
    let n = crate::math::quat_dot(q, q).sqrt();
    if n > 1e-12 && n.is_finite() {
        (q / n).to_array()
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_28_bytes() {
        assert_eq!(std::mem::size_of::<Transform>(), 28);
        assert_eq!(std::mem::align_of::<Transform>(), 4);
    }

    #[test]
    fn lerp_endpoints_and_short_arc() {
        let a = Transform::IDENTITY;
        let q = Quat::from_rotation_y(1.0);
        let b = Transform {
            rotation: (-q).to_array(),
            translation: [1.0, 2.0, 3.0],
        };
        let m = a.lerp(&b, 1.0);
        assert!(Quat::from_array(m.rotation).dot(q).abs() > 0.99999);
        assert_eq!(m.translation, [1.0, 2.0, 3.0]);
        let h = a.lerp(&b, 0.5);
        let ang = Quat::from_array(h.rotation).angle_between(Quat::IDENTITY);
        assert!((ang - 0.5).abs() < 1e-3, "{ang}");
    }

    #[test]
    fn lerp_is_exact_at_and_beyond_the_ends() {
        // Not quite unit length and across the short arc: a blend would renormalise and flip.
        let a = Transform {
            rotation: [0.1, 0.2, 0.3, 0.9],
            translation: [0.1, 0.7, -0.3],
        };
        let b = Transform {
            rotation: [0.3, -0.1, 0.2, -0.9],
            translation: [1.0 / 3.0, 2.0, 3.0],
        };
        for t in [0.0, -0.0, -1.0, f32::NEG_INFINITY, f32::NAN] {
            assert_eq!(bits(a.lerp(&b, t)), bits(a), "{t}");
        }
        for t in [1.0, 1.5, f32::INFINITY] {
            assert_eq!(bits(a.lerp(&b, t)), bits(b), "{t}");
        }
    }

    fn bits(t: Transform) -> [u32; 7] {
        let r = t.rotation.map(f32::to_bits);
        let p = t.translation.map(f32::to_bits);
        [r[0], r[1], r[2], r[3], p[0], p[1], p[2]]
    }
}
