//! Vectorised elementary functions for the simulator's hot loop.
//!
//! One sample needs sin/cos of several independent angles (both headings and the reference
//! phase; both robots' RK4 stage headings). Evaluating four at once with `wide`'s f64x4
//! polynomial (Agner Fog's vector class library algorithm, about 1 ulp) costs about what one
//! scalar sin_cos does. Every run, single or in a batch, goes through the same calls, so a
//! batch's runs are bit-identical to the same runs done one by one.

use wide::f64x4;

/// (sin x_i, cos x_i) for four angles [rad].
#[inline]
pub fn sin_cos4(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let (s, c) = f64x4::from(x).sin_cos();
    (s.to_array(), c.to_array())
}

/// atan2(y, x) [rad] by `wide`'s vectorised algorithm (one lane used): about half the cost
/// of the C library's atan2, which the simulator calls once a sample for alpha (eq. 8).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    f64x4::splat(y).atan2(f64x4::splat(x)).to_array()[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_the_standard_library_to_round_off() {
        let mut worst: f64 = 0.0;
        for k in 0..100_000 {
            let x = -200.0 + 0.004 * k as f64;
            let (s, c) = sin_cos4([x, -x, 0.5 * x, x + 1e-3]);
            for (i, xi) in [x, -x, 0.5 * x, x + 1e-3].into_iter().enumerate() {
                worst = worst.max((s[i] - xi.sin()).abs()).max((c[i] - xi.cos()).abs());
            }
        }
        assert!(worst < 4e-16, "worst difference {worst:e}");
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
        assert_eq!(atan2(0.0, 1.0), 0.0);
        assert!((atan2(1.0, 0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-16);
        assert!((atan2(0.0, -1.0) - std::f64::consts::PI).abs() < 1e-15);
    }
}
