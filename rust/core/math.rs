//! The elementary functions of the model, written once against [`Real`]: rounding, sin/cos,
//! atan2, the angle wrap, sign, and (scalar) ln for the noise generator.
//!
//! They are polynomials evaluated with the correctly rounded operations of [`Real`] only (no
//! fused multiply-add, no call into the platform's libm, whose results differ between CPUs
//! and library versions), so their results are the same bits on every x86-64 CPU and build,
//! and the same in a lane as alone. sin/cos, atan2 and ln follow the Cephes algorithms as
//! Agner Fog's vector class library lays them out; all within about 1 ulp, tested against
//! the standard library below.

// the coefficients are written as their sources publish them (they round to the same f64)
#![allow(clippy::excessive_precision)]

use std::f64::consts::{FRAC_2_PI, FRAC_PI_2, FRAC_PI_4, PI, TAU};

use crate::lane::{F64x4, Mask, Real};

/// 2^52: from here on every f64 is an integer.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// Rounds to the nearest integer, ties to even (adding and removing 2^52 leaves no
/// fractional bits); exact for every finite x.
#[inline(always)]
pub fn round_ne<R: Real>(x: R) -> R {
    let c = R::select(x.is_sign_negative(), R::splat(-TWO_52), R::splat(TWO_52));
    let r = (x + c) - c;
    R::select(x.abs().lt(R::splat(TWO_52)), r, x)
}

/// The largest integer <= x, exact.
#[inline(always)]
pub fn floor<R: Real>(x: R) -> R {
    let r = round_ne(x);
    r - R::one().keep(r.gt(x))
}

/// The smallest integer >= x, exact.
#[inline(always)]
pub fn ceil<R: Real>(x: R) -> R {
    -floor(-x)
}

/// c[0] + c[1] x + ... + c[5] x^5 (Estrin's scheme: independent halves).
#[inline(always)]
fn poly5<R: Real>(x: R, c: [f64; 6]) -> R {
    let (x2, s) = (x * x, R::splat);
    let x4 = x2 * x2;
    (s(c[5]) * x + s(c[4])) * x4 + ((s(c[3]) * x + s(c[2])) * x2 + (s(c[1]) * x + s(c[0])))
}

/// c[0] + c[1] x + ... + c[4] x^4.
#[inline(always)]
fn poly4<R: Real>(x: R, c: [f64; 5]) -> R {
    let (x2, s) = (x * x, R::splat);
    let x4 = x2 * x2;
    s(c[4]) * x4 + ((s(c[3]) * x + s(c[2])) * x2 + (s(c[1]) * x + s(c[0])))
}

/// c[0] + c[1] x + ... + c[4] x^4 + x^5.
#[inline(always)]
fn poly5_monic<R: Real>(x: R, c: [f64; 5]) -> R {
    let (x2, s) = (x * x, R::splat);
    let x4 = x2 * x2;
    (x + s(c[4])) * x4 + ((s(c[3]) * x + s(c[2])) * x2 + (s(c[1]) * x + s(c[0])))
}

const SIN: [f64; 6] = [
    -1.666_666_666_666_663_072_95E-1,
    8.333_333_333_322_118_588_78E-3,
    -1.984_126_982_958_953_859_96E-4,
    2.755_731_362_138_572_452_13E-6,
    -2.505_074_776_285_780_728_66E-8,
    1.589_623_015_765_465_680_60E-10,
];
const COS: [f64; 6] = [
    4.166_666_666_666_659_292_18E-2,
    -1.388_888_888_887_305_641_16E-3,
    2.480_158_728_885_170_453_48E-5,
    -2.755_731_417_929_673_881_12E-7,
    2.087_570_084_197_473_167_78E-9,
    -1.135_853_652_138_768_173_00E-11,
];

/// (sin x, cos x) [x in rad].
///
/// Cephes' method, as Agner Fog's vector class library lays it out: x is reduced by the
/// nearest multiple n of pi/2 in three steps whose products with n are exact (Cody-Waite:
/// pi/2 split into a 25-bit, a 52-bit and a last piece), then degree-13/12 minimax
/// polynomials of sin and cos on [-pi/4, pi/4]. Within 1 ulp (tested against the standard
/// library) for |x| up to about 1e8 rad; finite if meaningless beyond 2^51 pi/2; NaN and
/// infinities give NaN.
#[inline(always)]
pub fn sin_cos<R: Real>(x: R) -> (R, R) {
    const DP1: f64 = 7.853_981_554_508_209_228_515_625E-1 * 2.0;
    const DP2: f64 = 7.946_627_356_147_928_367_14E-9 * 2.0;
    const DP3: f64 = 3.061_616_997_868_382_943_07E-17 * 2.0;
    // adding 1.5 * 2^52 rounds to an integer (ties to even) and leaves n's two's-complement
    // low bits in the mantissa: n mod 4 is read from them, not computed
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let s = R::splat;
    let xa = x.abs(); // sin is odd: its sign is x's, flipped below (so sin(-0) = -0)
    let shifted = xa * s(FRAC_2_PI) + s(ROUND);
    let n = shifted - s(ROUND);
    let r = ((xa - n * s(DP1)) - n * s(DP2)) - n * s(DP3); // in [-pi/4, pi/4]
    let (sin_r, cos_r) = sin_cos_small(r);
    let (odd, high) = (shifted.has_bits(1), shifted.has_bits(2));
    let sin_a = R::select(odd, cos_r, sin_r);
    let cos_a = R::select(odd, sin_r, cos_r);
    (R::select(high ^ x.is_sign_negative(), -sin_a, sin_a), R::select(odd ^ high, -cos_a, cos_a))
}

/// (sin x, cos x) for |x| <= pi/4: the polynomials of [`sin_cos`] alone, no reduction (the
/// small angles of an RK4 step's stage headings). Outside that range the result is
/// meaningless.
#[inline(always)]
pub fn sin_cos_small<R: Real>(x: R) -> (R, R) {
    let x2 = x * x;
    let sin = x + (x * x2) * poly5(x2, SIN);
    let cos = (R::one() - x2 * R::splat(0.5)) + (x2 * x2) * poly5(x2, COS);
    (sin, cos)
}

/// (sin, cos) of several independent values, `out[i]` of `x[i]`. Lanes of four or eight
/// evaluate them one by one; one-lane values are packed four at a time into [`F64x4`],
/// which evaluates the same polynomial lane by lane: the same bits, for about the cost of
/// one. (`R::LANES` is a constant: the choice is made when the code is compiled.)
#[inline(always)]
pub fn sin_cos_many<R: Real>(x: &[R], out: &mut [(R, R)]) {
    if R::LANES > 1 {
        for (o, &v) in out.iter_mut().zip(x) {
            *o = sin_cos(v);
        }
        return;
    }
    for (xs, os) in x.chunks(4).zip(out.chunks_mut(4)) {
        let packed = F64x4::from_lanes(|j| xs.get(j).map_or(0.0, |v| v.lane(0)));
        let (s, c) = sin_cos(packed);
        for (j, o) in os.iter_mut().enumerate() {
            *o = (R::splat(s.0[j]), R::splat(c.0[j]));
        }
    }
}

/// sin x.
#[inline(always)]
pub fn sin<R: Real>(x: R) -> R {
    sin_cos(x).0
}

/// cos x.
#[inline(always)]
pub fn cos<R: Real>(x: R) -> R {
    sin_cos(x).1
}

const ATAN_P: [f64; 5] = [
    -6.485_021_904_942_025_371_773E1,
    -1.228_866_684_490_136_173_410E2,
    -7.500_855_792_314_704_667_340E1,
    -1.615_753_718_733_365_076_637E1,
    -8.750_608_600_031_904_122_785E-1,
];
const ATAN_Q: [f64; 5] = [
    1.945_506_571_482_613_964_425E2,
    4.853_903_996_359_136_964_868E2,
    4.328_810_604_912_902_668_951E2,
    1.650_270_098_316_988_542_046E2,
    2.485_846_490_142_306_297_962E1,
];

/// atan2(y, x) [rad] in [-pi, pi], with the IEEE conventions for zeros and infinities.
#[inline(always)]
pub fn atan2<R: Real>(y: R, x: R) -> R {
    const MOREBITS: f64 = 6.123_233_995_736_765_886_130E-17;
    const T3PO8: f64 = std::f64::consts::SQRT_2 + 1.0;
    let s = R::splat;
    let (x1, y1) = (x.abs(), y.abs());
    let swap = y1.gt(x1);
    let mut x2 = R::select(swap, y1, x1);
    let mut y2 = R::select(swap, x1, y1);
    let infinite = |v: R| !v.is_finite() & !v.is_nan();
    let both_infinite = infinite(x) & infinite(y);
    if both_infinite.any() {
        x2 = R::select(both_infinite, R::one(), x2);
        y2 = R::select(both_infinite, R::one(), y2);
    }
    let t = y2 / x2; // in [0, 1]; 0/0 is NaN and is replaced below
    let not_big = t.le(s(T3PO8));
    let not_small = t.ge(s(0.66));
    let offset = R::select(not_big, s(FRAC_PI_4), s(FRAC_PI_2)).keep(not_small);
    let more = R::select(not_big, s(0.5 * MOREBITS), s(MOREBITS)).keep(not_small);
    let a = t.keep(not_big);
    let a = R::select(not_small, a - R::one(), a);
    let b = R::one().keep(not_big);
    let b = R::select(not_small, b + t, b);
    let z = a / b;
    let zz = z * z;
    let re = (poly4(zz, ATAN_P) / poly5_monic(zz, ATAN_Q)) * (z * zz) + z;
    let re = re + (offset + more);
    let re = R::select(swap, s(FRAC_PI_2) - re, re);
    let re = R::select(x.eq_lanes(R::zero()) & y.eq_lanes(R::zero()), R::zero(), re);
    let re = R::select(x.is_sign_negative(), s(PI) - re, re);
    R::select(y.is_sign_negative(), -re, re)
}

/// Wraps an angle to (-pi, pi]. Angles already in range come back unchanged, bit for bit;
/// others are reduced by a whole number of turns.
#[inline(always)]
pub fn wrap_angle<R: Real>(a: R) -> R {
    let (pi, tau) = (R::splat(PI), R::splat(TAU));
    let in_range = a.gt(-pi) & a.le(pi);
    if in_range.all() {
        return a;
    }
    let r = a - tau * floor((a + pi) / tau); // [-pi, pi) up to round-off
    let r = R::select(r.le(-pi), r + tau, R::select(r.gt(pi), r - tau, r));
    R::select(in_range, a, r)
}

/// sign(x) with sign(0) = 0 (`f64::signum` gives 1 for +0); NaN gives 0.
#[inline(always)]
pub fn sign<R: Real>(x: R) -> R {
    let one = R::one();
    R::select(x.gt(R::zero()), one, R::select(x.lt(R::zero()), -one, R::zero()))
}

/// clip(x, -1, 1): the saturation of a boundary layer.
#[inline(always)]
pub fn sat<R: Real>(x: R) -> R {
    x.clamp(-R::one(), R::one())
}

/// ln x for finite x > 0 (Cephes' rational approximation on [sqrt(1/2), sqrt 2) after
/// taking the exponent from the bits); ln 0 = -inf, NaN for x < 0 or NaN.
pub fn ln(x: f64) -> f64 {
    const P: [f64; 6] = [
        7.708_387_337_558_853_916_66E0,
        1.793_686_785_078_198_163_13E1,
        1.449_892_253_416_109_308_46E1,
        4.705_791_198_788_817_258_54E0,
        4.974_949_949_767_470_014_25E-1,
        1.018_756_638_045_809_317_96E-4,
    ];
    const Q: [f64; 5] = [
        2.312_516_201_267_653_405_83E1,
        7.115_447_506_185_638_944_66E1,
        8.298_752_669_127_766_032_11E1,
        4.522_791_458_375_322_211_05E1,
        1.128_735_871_891_674_505_90E1,
    ];
    const LN2_HI: f64 = 0.693_359_375;
    const LN2_LO: f64 = -2.121_944_400_546_905_827_679E-4;
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x == f64::INFINITY {
        return x;
    }
    // subnormals: scale into the normal range first (exact)
    let (x, shift) = if x < f64::MIN_POSITIVE { (x * TWO_52, -52.0) } else { (x, 0.0) };
    let bits = x.to_bits();
    let exponent = ((bits >> 52) & 0x7ff) as i64 - 1022; // x = m 2^exponent, m in [0.5, 1)
    let m = f64::from_bits((bits & !(0x7ff << 52)) | (1022 << 52));
    let (m, e) =
        if m > std::f64::consts::FRAC_1_SQRT_2 { (m, exponent as f64) } else { (m + m, (exponent - 1) as f64) };
    let e = e + shift;
    let f = m - 1.0;
    let f2 = f * f;
    let r = poly5(f, P) * (f * f2) / poly5_monic(f, Q);
    ((e * LN2_LO + r) + (f - 0.5 * f2)) + e * LN2_HI
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // the standard library's functions are the reference here
mod tests {
    use super::*;

    #[test]
    fn rounding_is_exact() {
        for x in [-2.5, -1.5, -0.5, 0.5, 1.5, 2.5, 3.7, -3.7, 1e15 + 0.5, -1e300, 7.0, -0.3] {
            assert_eq!(round_ne(x), x.round_ties_even(), "{x}");
            assert_eq!(floor(x), x.floor(), "{x}");
            assert_eq!(ceil(x), x.ceil(), "{x}");
        }
        assert!(floor(f64::NAN).is_nan());
        assert_eq!(floor(f64::INFINITY), f64::INFINITY);
    }

    #[test]
    fn sin_cos_agree_with_the_standard_library_to_round_off() {
        let mut worst: f64 = 0.0;
        for k in 0..200_000 {
            let x = -200.0 + 0.002 * k as f64;
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-16, "worst difference {worst:e}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert!(sin_cos(-0.0).0.is_sign_negative());
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
        // the quadrants' signs, exactly at and near multiples of pi/2
        for k in -8..8 {
            let x = k as f64 * FRAC_PI_2;
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < 1e-15 && (c - x.cos()).abs() < 1e-15, "{k}");
        }
        let mut worst: f64 = 0.0;
        for k in 0..10_000 {
            let x = -FRAC_PI_4 + k as f64 * FRAC_PI_2 / 10_000.0;
            let (s, c) = sin_cos_small(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 2.3e-16, "small angles: {worst:e}");
    }

    #[test]
    fn atan2_agrees_with_the_standard_library_in_every_quadrant() {
        let mut worst: f64 = 0.0;
        for i in 0..400 {
            for j in 0..400 {
                let (y, x) = (-2.0 + 0.01 * i as f64, -2.0 + 0.01 * j as f64 + 0.001);
                worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 1e-15, "worst difference {worst:e}");
        let specials = [0.0, -0.0, 1.0, -1.0, f64::INFINITY, f64::NEG_INFINITY, 1e-300, -1e300];
        for y in specials {
            for x in specials {
                let (a, b) = (atan2(y, x), y.atan2(x));
                assert!(
                    (a - b).abs() < 1e-15 && a.is_sign_negative() == b.is_sign_negative(),
                    "atan2({y}, {x}) = {a}, std {b}"
                );
            }
        }
        assert!(atan2(f64::NAN, 1.0).is_nan());
    }

    #[test]
    fn ln_agrees_with_the_standard_library() {
        let mut worst: f64 = 0.0;
        for k in 1..100_000 {
            let x = k as f64 * 1e-5;
            worst = worst.max((ln(x) - x.ln()).abs() / x.ln().abs().max(1.0));
        }
        for x in [1e-300, 5e-324, 1e300, std::f64::consts::FRAC_1_SQRT_2, 1.0, 2.0] {
            worst = worst.max((ln(x) - x.ln()).abs() / x.ln().abs().max(1.0));
        }
        assert!(worst < 4e-16, "worst relative difference {worst:e}");
        assert_eq!(ln(1.0), 0.0);
        assert!(ln(-1.0).is_nan() && ln(0.0) == f64::NEG_INFINITY);
    }

    #[test]
    fn wrap_and_sign() {
        for k in -2000..2000 {
            let a = k as f64 * 0.0173;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9);
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(3.0 * PI), PI);
        assert_eq!(wrap_angle(0.3), 0.3);
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-0.0), 0.0);
        assert_eq!(sign(-1e-300), -1.0);
        assert_eq!(sign(f64::NAN), 0.0);
    }

    #[test]
    fn lanes_compute_the_scalar_bits() {
        let xs = [0.3, -7.1, 1e5 + 0.25, -0.0];
        let ys = [1.0, -2.0, 0.0, -3.0];
        let (s, c) = sin_cos(F64x4(xs));
        let a = atan2(F64x4(ys), F64x4(xs));
        let w = wrap_angle(F64x4([4.0, -9.0, 0.1, 100.0]));
        for j in 0..4 {
            assert_eq!(s.0[j].to_bits(), sin_cos(xs[j]).0.to_bits());
            assert_eq!(c.0[j].to_bits(), sin_cos(xs[j]).1.to_bits());
            assert_eq!(a.0[j].to_bits(), atan2(ys[j], xs[j]).to_bits());
            assert_eq!(w.0[j].to_bits(), wrap_angle([4.0, -9.0, 0.1, 100.0][j]).to_bits());
        }
        let angles = [0.1, -2.2, 30.3, 0.4, 5.5];
        let mut out = [(0.0, 0.0); 5];
        sin_cos_many(&angles, &mut out);
        for (x, o) in angles.iter().zip(out) {
            let (s, c) = sin_cos(*x);
            assert_eq!((o.0.to_bits(), o.1.to_bits()), (s.to_bits(), c.to_bits()), "{x}");
        }
    }
}
