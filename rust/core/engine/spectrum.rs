//! The spectral metric of docs/metrics.md: the fraction of a signal's power above a cutoff
//! frequency, computed from its discrete Fourier transform over the whole window (as
//! `numpy.fft.rfft` would give it), by the project's own FFT: radix 2 for powers of two,
//! Bluestein's chirp-z transform for every other length, twiddles from
//! [`crate::math::sin_cos`], so the result is the same bits on every machine.

use std::f64::consts::PI;

use crate::math::sin_cos;

/// A complex number (re, im).
type C = (f64, f64);

fn mul((a, b): C, (c, d): C) -> C {
    (a * c - b * d, a * d + b * c)
}

/// exp(-2 pi i k / n) for k = 0 .. n/2 (the twiddles of a size-n radix-2 transform).
fn twiddles(n: usize) -> Vec<C> {
    (0..n / 2)
        .map(|k| {
            let (s, c) = sin_cos(-2.0 * PI * k as f64 / n as f64);
            (c, s)
        })
        .collect()
}

/// In-place iterative radix-2 FFT of a power-of-two length (forward: exp(-i ...); inverse:
/// conjugated twiddles, no 1/n).
fn fft_pow2(x: &mut [C], inverse: bool) {
    let n = x.len();
    debug_assert!(n.is_power_of_two());
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            x.swap(i, j);
        }
    }
    let w = twiddles(n);
    let mut len = 2;
    while len <= n {
        let step = n / len;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (wr, wi) = w[k * step];
                let tw = if inverse { (wr, -wi) } else { (wr, wi) };
                let a = x[start + k];
                let b = mul(x[start + k + len / 2], tw);
                x[start + k] = (a.0 + b.0, a.1 + b.1);
                x[start + k + len / 2] = (a.0 - b.0, a.1 - b.1);
            }
        }
        len <<= 1;
    }
}

/// The DFT X_j = sum_k x_k exp(-2 pi i j k / n) of any length n >= 1.
pub fn dft(x: &[C]) -> Vec<C> {
    let n = x.len();
    if n.is_power_of_two() {
        let mut y = x.to_vec();
        fft_pow2(&mut y, false);
        return y;
    }
    // Bluestein: j k = (j^2 + k^2 - (j - k)^2) / 2, so X_j = conj(c_j) sum_k (x_k conj(c_k))
    // c_{j-k} with the chirp c_k = exp(i pi k^2 / n): a convolution, done by power-of-two
    // FFTs. k^2 is reduced mod 2n in integers so the chirp's angle stays small and exact.
    let chirp: Vec<C> = (0..n)
        .map(|k| {
            let k2 = (k as u128 * k as u128 % (2 * n as u128)) as f64;
            let (s, c) = sin_cos(PI * k2 / n as f64);
            (c, s)
        })
        .collect();
    let m = (2 * n - 1).next_power_of_two();
    let mut a = vec![(0.0, 0.0); m];
    for k in 0..n {
        a[k] = mul(x[k], (chirp[k].0, -chirp[k].1));
    }
    let mut b = vec![(0.0, 0.0); m];
    b[0] = chirp[0];
    for k in 1..n {
        b[k] = chirp[k];
        b[m - k] = chirp[k];
    }
    fft_pow2(&mut a, false);
    fft_pow2(&mut b, false);
    for (p, q) in a.iter_mut().zip(&b) {
        *p = mul(*p, *q);
    }
    fft_pow2(&mut a, true);
    let scale = 1.0 / m as f64;
    (0..n).map(|j| mul((a[j].0 * scale, a[j].1 * scale), (chirp[j].0, -chirp[j].1))).collect()
}

/// The fraction of the power of `x` (sampled every `ts` [s], its mean removed) at
/// frequencies above `cutoff` [Hz], from its one-sided spectrum: the rfft bins j = 0 ..
/// floor(n/2) at f_j = j / (n ts), each |X_j|^2 counted twice except j = 0 and (n even) j =
/// n/2. For several signals (`channels`), their powers are added before dividing. 0 for a
/// constant signal, NaN for a window of fewer than two samples.
pub fn high_frequency_fraction(channels: &[&[f64]], ts: f64, cutoff: f64) -> f64 {
    let n = channels.first().map_or(0, |c| c.len());
    if n < 2 || channels.iter().any(|c| c.len() != n) {
        return f64::NAN;
    }
    let (mut above, mut total) = (0.0, 0.0);
    // two real channels go through one complex transform: z = x + i y, then
    // X_j = (Z_j + conj Z_{n-j}) / 2, Y_j = (Z_j - conj Z_{n-j}) / (2i)
    for pair in channels.chunks(2) {
        let mean = |c: &[f64]| c.iter().sum::<f64>() / n as f64;
        let (mx, my) = (mean(pair[0]), pair.get(1).map_or(0.0, |c| mean(c)));
        let z: Vec<C> = (0..n).map(|k| (pair[0][k] - mx, pair.get(1).map_or(0.0, |c| c[k] - my))).collect();
        let spectrum = dft(&z);
        for j in 0..=n / 2 {
            let (zj, zc) = (spectrum[j], spectrum[(n - j) % n]);
            let x = (0.5 * (zj.0 + zc.0), 0.5 * (zj.1 - zc.1));
            let y = (0.5 * (zj.1 + zc.1), -0.5 * (zj.0 - zc.0));
            let weight = if j == 0 || 2 * j == n { 1.0 } else { 2.0 };
            let power = weight * (x.0 * x.0 + x.1 * x.1 + y.0 * y.0 + y.1 * y.1);
            total += power;
            if j as f64 / (n as f64 * ts) > cutoff {
                above += power;
            }
        }
    }
    if total > 0.0 { above / total } else { 0.0 }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    fn naive(x: &[C]) -> Vec<C> {
        let n = x.len();
        (0..n)
            .map(|j| {
                x.iter().enumerate().fold((0.0, 0.0), |acc, (k, &v)| {
                    let angle = -2.0 * PI * ((j * k) % n) as f64 / n as f64;
                    let w = mul(v, (angle.cos(), angle.sin()));
                    (acc.0 + w.0, acc.1 + w.1)
                })
            })
            .collect()
    }

    #[test]
    fn the_transform_is_the_dft_for_every_length() {
        for n in [1, 2, 3, 7, 8, 12, 64, 97, 100, 257, 3001] {
            let x: Vec<C> = (0..n).map(|k| ((k as f64 * 0.37).sin(), (k as f64 * 1.3).cos() - 0.2)).collect();
            let (fast, slow) = (dft(&x), naive(&x));
            let scale = x.iter().map(|v| v.0.abs() + v.1.abs()).sum::<f64>();
            let worst =
                fast.iter().zip(&slow).map(|(a, b)| (a.0 - b.0).abs().max((a.1 - b.1).abs())).fold(0.0, f64::max);
            assert!(worst < 1e-12 * scale, "n = {n}: {worst}");
        }
    }

    #[test]
    fn the_fraction_of_a_tone_mix_is_its_power_above_the_cutoff() {
        // 3 Hz with amplitude 1 and 40 Hz with amplitude 0.5 over whole periods at 200 Hz:
        // powers 1/2 and 1/8, so 20% of it above 20 Hz
        let (ts, n) = (0.005, 1000);
        let x: Vec<f64> = (0..n)
            .map(|k| (2.0 * PI * 3.0 * k as f64 * ts).sin() + 0.5 * (2.0 * PI * 40.0 * k as f64 * ts).cos())
            .collect();
        let f = high_frequency_fraction(&[&x], ts, 20.0);
        assert!((f - 0.2).abs() < 1e-12, "{f}");
        // two channels add their powers; a constant has none; too short is undefined
        let slow: Vec<f64> = (0..n).map(|k| (2.0 * PI * 2.0 * k as f64 * ts).sin()).collect();
        let both = high_frequency_fraction(&[&x, &slow], ts, 20.0);
        assert!((both - 0.125 / (0.625 + 0.5)).abs() < 1e-12, "{both}");
        assert_eq!(high_frequency_fraction(&[&[2.0; 50]], ts, 20.0), 0.0);
        assert!(high_frequency_fraction(&[&[1.0]], ts, 20.0).is_nan());
    }
}
