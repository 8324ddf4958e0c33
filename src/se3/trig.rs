//! `sin` and `cos` of one angle together, for the joint displacements and
//! rotations of the kinematics' inner loops.
//!
//! The platform's libm (glibc's `sincos`) takes about 110 instructions a
//! call and the closure of a parallel robot calls it for every revolute
//! joint at every Newton step. This is the classic fdlibm / musl method
//! instead, about a third of that: the argument reduced by `π/2` in two or
//! three parts (Cody-Waite, exact for `|x| < 2^20 π/2`), then the minimax
//! polynomials of `sin` and `cos` on `[-π/4, π/4]`. Both results are within
//! one unit in the last place of the true values (musl's bound), and the
//! same bits on every processor (no fused multiply-add, no table). Outside
//! `|x| < 1e5`, or for a value that is not finite, it is `f64::sin_cos`.
//!
//! The polynomial coefficients and the three-part split of `π/2` are
//! fdlibm's, whose notice reads: "Copyright (C) 1993 by Sun Microsystems,
//! Inc. All rights reserved. Developed at SunSoft, a Sun Microsystems, Inc.
//! business. Permission to use, copy, modify, and distribute this software
//! is freely granted, provided that this notice is preserved."

/// `(sin x, cos x)`; see the module documentation.
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return (kernel_sin(x, 0.0), kernel_cos(x, 0.0));
    }
    if !x.is_finite() || x.abs() >= 1e5 {
        return x.sin_cos();
    }
    let (n, y0, y1) = reduce_pi_2(x);
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

// fdlibm's constants, digit for digit as published
#[allow(clippy::excessive_precision)]
/// `x = n π/2 + (y0 + y1)` with `|y0 + y1| ≤ π/4` (about), `y1` the low part
/// (musl's `__rem_pio2`, its medium-size path).
fn reduce_pi_2(x: f64) -> (i64, f64, f64) {
    const TO_INT: f64 = 1.5 / f64::EPSILON;
    const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0; // first 33 bits of π/2
    const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11; // π/2 - PIO2_1
    const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11; // second 33 bits
    const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
    const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21; // third 33 bits
    const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;
    let exponent = |v: f64| ((v.to_bits() >> 52) & 0x7ff) as i64;
    // nearest integer to x 2/π (rounding by the magic constant)
    let f = x * std::f64::consts::FRAC_2_PI + TO_INT - TO_INT;
    let n = f as i64;
    let mut r = x - f * PIO2_1;
    let mut w = f * PIO2_1T;
    let mut y0 = r - w;
    let ex = exponent(x);
    // cancellation (y0 far below x): a second part of π/2, then a third
    for (part, tail, bits) in [(PIO2_2, PIO2_2T, 16), (PIO2_3, PIO2_3T, 49)] {
        if ex - exponent(y0) <= bits {
            break;
        }
        let t = r;
        w = f * part;
        r = t - w;
        w = f * tail - ((t - r) - w);
        y0 = r - w;
    }
    let y1 = (r - y0) - w;
    (n, y0, y1)
}

#[allow(clippy::excessive_precision)]
/// `sin(x + y)` for `|x| ≤ π/4`, `y` a tail below an ulp of `x` (fdlibm's `__kernel_sin`).
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

#[allow(clippy::excessive_precision)]
/// `cos(x + y)` for `|x| ≤ π/4`, `y` a tail below an ulp of `x` (fdlibm's `__kernel_cos`).
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units in the last place between `a` and the reference `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        let ulp = f64::from_bits(b.abs().to_bits() + 1) - b.abs();
        (a - b).abs() / ulp.max(f64::MIN_POSITIVE)
    }

    /// Against the platform's `sin_cos` (an independent implementation):
    /// within one ulp over the joint range, the multiples of π/2 where the
    /// reduction cancels, tiny, large and non-finite arguments; and
    /// sin² + cos² = 1 to rounding.
    #[test]
    fn sin_cos_is_within_an_ulp_of_the_platform_s() {
        let mut r = crate::linalg::rng::Rng::new(11);
        let mut xs: Vec<f64> = (0..200_000).map(|_| (r.uniform() - 0.5) * 20.0).collect();
        xs.extend((0..20_000).map(|_| (r.uniform() - 0.5) * 2e5));
        for k in -2000i32..=2000 {
            let c = f64::from(k) * std::f64::consts::FRAC_PI_2;
            xs.extend([
                c,
                f64::from_bits(c.to_bits() + 1),
                f64::from_bits(c.to_bits().max(1) - 1),
            ]);
        }
        xs.extend([0.0, -0.0, 1e-300, -1e-20, 1e-8, std::f64::consts::FRAC_PI_4]);
        let mut worst = 0.0f64;
        for &x in &xs {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max(ulps(s, s0)).max(ulps(c, c0));
            assert!(
                ulps(s, s0) <= 1.0 && ulps(c, c0) <= 1.0,
                "{x}: {s} {s0}, {c} {c0}"
            );
            assert!((s * s + c * c - 1.0).abs() < 4.0 * f64::EPSILON, "{x}");
        }
        assert!(
            worst > 0.0,
            "a different implementation, not the platform's"
        );
        for x in [1e6, -3e7, f64::INFINITY, f64::NAN] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(s.to_bits() == s0.to_bits() || (s.is_nan() && s0.is_nan()));
            assert!(c.to_bits() == c0.to_bits() || (c.is_nan() && c0.is_nan()));
        }
    }
}
