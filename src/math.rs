//! Elementary functions and quaternion products of the tick path, computed from `+ - * /`,
//! `sqrt` and exact bit operations only, in one order of operations, so that their bits are the same on every IEEE-754 target and with every
//! libm (glibc, musl, MSVC and Apple's differ in the last bits of `exp`, `sin`, `atan2`...;
//! docs/reliability.md, "The same stream on every platform").
//!
//! Each function works in f64 (whose basic operations are correctly rounded on every target
//! Rust supports; Rust never contracts them into fused multiply-adds) and rounds once to f32 at
//! the end: the results are within one or two f32 ulps of the exact values (the tests check
//! against std's f64 functions). Non-finite inputs give what std gives, except where a
//! function's docs say otherwise. `nn::activation` holds the networks' tanh and sigmoid, built
//! the same way.

use glam::{Quat, Vec3};

const LN2: f64 = std::f64::consts::LN_2;
const FRAC_PI_2: f64 = std::f64::consts::FRAC_PI_2;
const FRAC_PI_4: f64 = std::f64::consts::FRAC_PI_4;
const PI: f64 = std::f64::consts::PI;

/// `x` rounded to the nearest integer (halves away from zero), for `|x| < 2^62`: a truncating
/// conversion, which is exact on every target (`f64::round` may call libm).
#[inline]
fn round_to_int(x: f64) -> i64 {
    (x + if x >= 0.0 { 0.5 } else { -0.5 }) as i64
}

/// `Σ c[i] x^i` by Horner's rule, `c` from the highest power down.
#[inline]
fn horner(x: f64, c: &[f64]) -> f64 {
    c.iter().fold(0.0, |acc, &k| acc * x + k)
}

/// `e^x`. `+∞` above 88.73, `0` below -104 (the f32 range), NaN for NaN.
pub fn exp(x: f32) -> f32 {
    if x.is_nan() {
        return x;
    }
    if x > 88.73 {
        return f32::INFINITY;
    }
    if x < -104.0 {
        return 0.0;
    }
    let x = x as f64;
    let k = round_to_int(x / LN2);
    // |r| <= ln 2 / 2 (plus rounding): the Taylor series to r^12 is exact to 1e-16.
    let r = x - k as f64 * LN2;
    const C: [f64; 13] = [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    // 2^k is a normal f64 for every k here (-151 <= k <= 128).
    let scale = f64::from_bits(((k + 1023) as u64) << 52);
    (horner(r, &C) * scale) as f32
}

/// The natural logarithm. `-∞` for `±0`, NaN below zero and for NaN, `+∞` for `+∞`.
pub fn ln(x: f32) -> f32 {
    if x.is_nan() || x < 0.0 {
        return f32::NAN;
    }
    if x == 0.0 {
        return f32::NEG_INFINITY;
    }
    if x == f32::INFINITY {
        return x;
    }
    // Every positive f32, subnormals included, is a normal f64: x = m 2^e, 1 <= m < 2.
    let bits = (x as f64).to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2 atanh(s), s = (m - 1) / (m + 1), |s| <= 0.172: the odd series to s^21.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    const C: [f64; 11] = [
        1.0 / 21.0,
        1.0 / 19.0,
        1.0 / 17.0,
        1.0 / 15.0,
        1.0 / 13.0,
        1.0 / 11.0,
        1.0 / 9.0,
        1.0 / 7.0,
        1.0 / 5.0,
        1.0 / 3.0,
        1.0,
    ];
    (e as f64 * LN2 + 2.0 * s * horner(s2, &C)) as f32
}

/// `(sin x, cos x)` in f64 (the core of [`sin_cos`]; NaN for a non-finite `x`).
pub(crate) fn sin_cos_f64(x: f64) -> (f64, f64) {
    // x = k π/2 + r, |r| <= π/4, with π/2 in two parts (fdlibm's): HI has 33 significant
    // bits, so k HI is exact for |k| < 2^20 and r keeps its precision.
    const HI: f64 = f64::from_bits(0x3ff9_21fb_5440_0000); // 1.57079632673412561417
    const LO: f64 = f64::from_bits(0x3dd0_b461_1a62_6331); // 6.07710050650619224932e-11
    // Beyond that the reduction would leave a huge r (and the series infinities): bring x
    // within one turn first. The remainder is exact (IEEE fmod rounds nothing, so every libm
    // gives its bits); it is a turn of f64's 2π, not of 2π itself, so such an x keeps no
    // digits of its true sine, but the result is a sine and cosine of something, on every
    // platform the same. Below the bound nothing changes.
    let x = if x.abs() < 1.0e6 {
        x
    } else {
        x % std::f64::consts::TAU
    };
    let k = round_to_int(x / FRAC_PI_2);
    let r = (x - k as f64 * HI) - k as f64 * LO;
    let r2 = r * r;
    // Taylor series to r^17 (sine) and r^16 (cosine): exact to 1e-16 for |r| <= π/4.
    const S: [f64; 9] = [
        1.0 / 355_687_428_096_000.0,
        -1.0 / 1_307_674_368_000.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 39_916_800.0,
        1.0 / 362_880.0,
        -1.0 / 5_040.0,
        1.0 / 120.0,
        -1.0 / 6.0,
        1.0,
    ];
    const C: [f64; 9] = [
        1.0 / 20_922_789_888_000.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 479_001_600.0,
        -1.0 / 3_628_800.0,
        1.0 / 40_320.0,
        -1.0 / 720.0,
        1.0 / 24.0,
        -0.5,
        1.0,
    ];
    let (s, c) = (r * horner(r2, &S), horner(r2, &C));
    match k.rem_euclid(4) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `(sin x, cos x)`. NaN for a non-finite `x`. Accurate for `|x|` below `1e6`; beyond, `x` is
/// first reduced modulo f64's 2π (exact, so still the same bits everywhere, but the digits of
/// the true sine are lost): always within `[-1, 1]`.
pub fn sin_cos(x: f32) -> (f32, f32) {
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    let (s, c) = sin_cos_f64(x as f64);
    (s as f32, c as f32)
}

/// `atan t` for `0 <= t <= 1`.
fn atan_unit(t: f64) -> f64 {
    // Above tan(π/8): atan t = π/4 + atan((t - 1) / (t + 1)); then halve the argument once
    // (atan u = 2 atan(u / (1 + sqrt(1 + u²)))): |u| <= 0.2, the odd series to u^23.
    let (base, u) = if t > 0.414_213_562_373_095_1 {
        (FRAC_PI_4, (t - 1.0) / (t + 1.0))
    } else {
        (0.0, t)
    };
    let v = u / (1.0 + (1.0 + u * u).sqrt());
    let v2 = v * v;
    const C: [f64; 12] = [
        -1.0 / 23.0,
        1.0 / 21.0,
        -1.0 / 19.0,
        1.0 / 17.0,
        -1.0 / 15.0,
        1.0 / 13.0,
        -1.0 / 11.0,
        1.0 / 9.0,
        -1.0 / 7.0,
        1.0 / 5.0,
        -1.0 / 3.0,
        1.0,
    ];
    base + 2.0 * v * horner(v2, &C)
}

/// `atan2(y, x)` in f64 (the core of [`atan2`]), with std's results for zeros and
/// infinities.
pub(crate) fn atan2_f64(y: f64, x: f64) -> f64 {
    if y.is_nan() || x.is_nan() {
        return f64::NAN;
    }
    let (ay, ax) = (y.abs(), x.abs());
    let a = if ay == ax && ay.is_infinite() {
        FRAC_PI_4
    } else if ay <= ax {
        // ay == ax == 0 gives 0, as std.
        if ax == 0.0 { 0.0 } else { atan_unit(ay / ax) }
    } else {
        FRAC_PI_2 - atan_unit(ax / ay)
    };
    // Mirror into x's half-plane (x = -0 counts as negative, as std), then take y's sign.
    let a = if x.is_sign_negative() { PI - a } else { a };
    a.copysign(y)
}

/// The angle of the point `(x, y)`, in `[-π, π]`: std's `atan2(y, x)`, its zeros' and
/// infinities' cases included.
pub fn atan2(y: f32, x: f32) -> f32 {
    atan2_f64(y as f64, x as f64) as f32
}

/// The arc cosine, in `[0, π]`. NaN outside `[-1, 1]` and for NaN.
pub fn acos(x: f32) -> f32 {
    if x.is_nan() || x.abs() > 1.0 {
        return f32::NAN;
    }
    let x = x as f64;
    atan2_f64(((1.0 - x) * (1.0 + x)).sqrt(), x) as f32
}

/// `sqrt(x² + y²)` in f64, for arguments below `1e150` (no overflow). NaN if either is NaN
/// (std's `hypot` gives `+∞` for an infinite and a NaN argument).
pub(crate) fn hypot_f64(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// The Hamilton product `a b` (rotate by `b`, then by `a`), in one order of operations on every
/// target: glam's own product has other roundings on SSE2, NEON and without SIMD.
#[inline]
pub fn quat_mul(a: Quat, b: Quat) -> Quat {
    Quat::from_xyzw(
        a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
        a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
        a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
        a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
    )
}

/// `v` rotated by the unit quaternion `q` (glam's `q * v`, in one order of operations):
/// `v + w t + u × t` with `u` the vector part and `t = 2 u × v`.
#[inline]
pub fn rotate(q: Quat, v: Vec3) -> Vec3 {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let t = [
        2.0 * (y * v.z - z * v.y),
        2.0 * (z * v.x - x * v.z),
        2.0 * (x * v.y - y * v.x),
    ];
    Vec3::new(
        v.x + w * t[0] + (y * t[2] - z * t[1]),
        v.y + w * t[1] + (z * t[0] - x * t[2]),
        v.z + w * t[2] + (x * t[1] - y * t[0]),
    )
}

/// The 4-D dot product `((ax bx + ay by) + az bz) + aw bw`.
#[inline]
pub fn quat_dot(a: Quat, b: Quat) -> f32 {
    a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w
}

/// `q / |q|` ([`quat_dot`] for the length). Non-finite for a zero or non-finite `q`, as glam's.
#[inline]
pub fn quat_normalize(q: Quat) -> Quat {
    let inv = 1.0 / quat_dot(q, q).sqrt();
    Quat::from_xyzw(q.x * inv, q.y * inv, q.z * inv, q.w * inv)
}

/// A rotation of `angle` radians about +Y: glam's `Quat::from_rotation_y` with [`sin_cos`].
pub fn rotation_y(angle: f32) -> Quat {
    let (s, c) = sin_cos(angle * 0.5);
    Quat::from_xyzw(0.0, s, 0.0, c)
}

/// The shortest rotation from the unit vector `from` to the unit vector `to`: glam's
/// `Quat::from_rotation_arc`, whose opposite-vectors case would call libm.
pub fn rotation_arc(from: Vec3, to: Vec3) -> Quat {
    const ONE_MINUS_EPS: f32 = 1.0 - 2.0 * f32::EPSILON;
    let dot = from.dot(to);
    if dot > ONE_MINUS_EPS {
        Quat::IDENTITY
    } else if dot < -ONE_MINUS_EPS {
        // Half a turn about any axis at right angles to `from`.
        let axis = from.any_orthonormal_vector();
        Quat::from_xyzw(axis.x, axis.y, axis.z, 0.0)
    } else {
        let c = from.cross(to);
        quat_normalize(Quat::from_xyzw(c.x, c.y, c.z, 1.0 + dot))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` f32 values spread over `[lo, hi]`, with the ends.
    fn sweep(lo: f32, hi: f32, n: usize) -> impl Iterator<Item = f32> {
        (0..=n).map(move |i| lo + (hi - lo) * (i as f32 / n as f32))
    }

    /// Distance in f32 ulps between `got` and the f64 `want`, rounded to f32.
    fn ulps(got: f32, want: f64) -> u32 {
        let w = want as f32;
        if got == w {
            return 0;
        }
        let key = |v: f32| {
            let b = v.to_bits() as i64;
            if b < 0x8000_0000 { b } else { 0x8000_0000 - b }
        };
        (key(got) - key(w)).unsigned_abs() as u32
    }

    #[test]
    fn exp_is_within_one_ulp() {
        for x in sweep(-103.0, 88.7, 400_000) {
            let u = ulps(exp(x), (x as f64).exp());
            assert!(u <= 1, "exp({x}): {u} ulps");
        }
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(f32::INFINITY), f32::INFINITY);
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp(100.0), f32::INFINITY);
        assert!(exp(f32::NAN).is_nan());
    }

    #[test]
    fn ln_is_within_one_ulp() {
        let tiny = sweep(1e-45, 1e-30, 20_000);
        for x in sweep(1e-6, 10.0, 400_000)
            .chain(sweep(10.0, 3e38, 100_000))
            .chain(tiny)
        {
            let u = ulps(ln(x), (x as f64).ln());
            assert!(u <= 1, "ln({x}): {u} ulps");
        }
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f32::NEG_INFINITY);
        assert_eq!(ln(f32::INFINITY), f32::INFINITY);
        assert!(ln(-1.0).is_nan() && ln(f32::NAN).is_nan());
    }

    #[test]
    fn sin_cos_is_within_one_ulp_or_1e_9() {
        for x in sweep(-1000.0, 1000.0, 800_000).chain(sweep(-7.0, 7.0, 200_000)) {
            let (s, c) = sin_cos(x);
            let (ws, wc) = (x as f64).sin_cos();
            for (got, want) in [(s, ws), (c, wc)] {
                // Near a zero of sin or cos, an absolute bound (f32's ulps shrink there).
                let ok = ulps(got, want) <= 1 || (got as f64 - want).abs() < 1e-9;
                assert!(ok, "sin_cos({x}): {got} vs {want}");
            }
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(f32::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }

    /// Found by fuzzing (a restored root yaw of about 1e38 turned into an infinite rotation):
    /// a huge finite argument still gives a sine and a cosine, accurate up to 1.6e6.
    #[test]
    fn sin_cos_of_huge_arguments_stays_a_sine_and_cosine() {
        for x in [
            1.0e6f32,
            -1.5e6,
            1.0e7,
            3.3e9,
            -1.0e20,
            1.0e38,
            f32::MAX,
            f32::MIN,
        ] {
            let (s, c) = sin_cos(x);
            assert!(
                s.abs() <= 1.0 && c.abs() <= 1.0,
                "sin_cos({x}) = ({s}, {c})"
            );
            assert!(
                (s * s + c * c - 1.0).abs() < 1e-6,
                "sin_cos({x}) = ({s}, {c})"
            );
            let q = rotation_y(x);
            assert!(
                q.is_finite() && q.is_normalized(),
                "rotation_y({x}) = {q:?}"
            );
        }
        for x in sweep(1.0e6, 1.6e6, 10_000) {
            let (s, c) = sin_cos(x);
            let (ws, wc) = (x as f64).sin_cos();
            assert!(
                (s as f64 - ws).abs() < 1e-6 && (c as f64 - wc).abs() < 1e-6,
                "{x}"
            );
        }
    }

    #[test]
    fn atan2_is_within_one_ulp_and_has_std_special_cases() {
        let v: Vec<f32> = sweep(-50.0, 50.0, 700)
            .chain(sweep(-1.0, 1.0, 300))
            .collect();
        for &y in &v {
            for &x in &v {
                let u = ulps(atan2(y, x), (y as f64).atan2(x as f64));
                assert!(u <= 1, "atan2({y}, {x}): {u} ulps");
            }
        }
        let special = [0.0, -0.0, 1.0, -1.0, f32::INFINITY, f32::NEG_INFINITY];
        for &y in &special {
            for &x in &special {
                let (got, want) = (atan2(y, x), y.atan2(x));
                assert!(
                    ulps(got, want as f64) <= 1,
                    "atan2({y}, {x}): {got} vs {want}"
                );
                assert_eq!(
                    got.is_sign_negative(),
                    want.is_sign_negative(),
                    "({y}, {x})"
                );
            }
        }
        assert!(atan2(f32::NAN, 1.0).is_nan() && atan2(1.0, f32::NAN).is_nan());
    }

    #[test]
    fn acos_is_within_one_ulp() {
        for x in sweep(-1.0, 1.0, 400_000) {
            let u = ulps(acos(x), (x as f64).acos());
            assert!(u <= 1, "acos({x}): {u} ulps");
        }
        assert_eq!(acos(1.0), 0.0);
        assert!(acos(1.0001).is_nan() && acos(f32::NAN).is_nan());
    }

    #[test]
    fn hypot_is_exact_to_rounding() {
        for x in sweep(-100.0, 100.0, 300) {
            for y in sweep(-3.0, 3.0, 300) {
                let (x, y) = (x as f64, y as f64);
                assert!(ulps(hypot_f64(x, y) as f32, x.hypot(y)) <= 1);
            }
        }
        assert_eq!(hypot_f64(3e38, 3e38) as f32, f32::INFINITY);
        assert_eq!(hypot_f64(3.0, 4.0), 5.0);
    }

    #[test]
    fn quaternion_products_match_glam() {
        let q = |a: f32, b: f32, c: f32| {
            rotation_y(a) * Quat::from_rotation_x(b) * Quat::from_rotation_z(c)
        };
        let mut worst = 0.0f32;
        for i in 0..2000 {
            let t = i as f32 * 0.37;
            let (a, b) = (q(t, 0.5 * t, -0.3 * t), q(-0.7 * t, 1.3 + t, 0.2 * t));
            let v = Vec3::new(t.sin(), 1.0 - 0.01 * t, 0.5 * t.cos());
            worst = worst.max((quat_mul(a, b) - a * b).length());
            worst = worst.max((rotate(a, v) - a * v).length());
            worst = worst.max((quat_dot(a, b) - a.dot(b)).abs());
            let s = Quat::from_xyzw(a.x * 3.0, a.y * 3.0, a.z * 3.0, a.w * 3.0);
            worst = worst.max((quat_normalize(s) - s.normalize()).length());
        }
        assert!(worst < 1e-5, "{worst}");
        assert!(!quat_normalize(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)).is_finite());
    }

    #[test]
    fn rotations_match_glam() {
        for a in sweep(-10.0, 10.0, 10_000) {
            let (ours, glam) = (rotation_y(a), Quat::from_rotation_y(a));
            assert!(ours.abs_diff_eq(glam, 1e-6), "{a}: {ours} vs {glam}");
        }
        let dirs = [
            Vec3::X,
            Vec3::Y,
            Vec3::NEG_Z,
            Vec3::new(0.3, -0.5, 0.8).normalize(),
            Vec3::new(-0.6, 0.1, 0.2).normalize(),
        ];
        for &f in &dirs {
            for &t in dirs.iter().chain([-f].iter()) {
                let q = rotation_arc(f, t);
                assert!((q * f).abs_diff_eq(t, 1e-5), "{f} -> {t}: {q}");
                assert!((q.length() - 1.0).abs() < 1e-6);
            }
        }
    }
}
