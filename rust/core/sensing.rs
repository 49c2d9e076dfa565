//! Pose sensing (`[measurement]`): the controllers see motion-capture poses, optionally
//! with Gaussian noise, then quantised to the system's resolution (noise first, because the
//! cameras report what they saw at their resolution).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::kinematics::Pose;
use crate::scenario::MeasurementSpec;

/// Rounds to the nearest multiple of `step`; `step = 0` means exact.
#[inline]
pub fn quantise(x: f64, step: f64) -> f64 {
    if step > 0.0 { step * (x / step).round() } else { x }
}

/// One robot's pose sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSensor {
    spec: MeasurementSpec,
    rng: ChaCha8Rng,
}

impl PoseSensor {
    pub fn new(spec: MeasurementSpec, rng: ChaCha8Rng) -> Self {
        PoseSensor { spec, rng }
    }

    /// True when the sensor returns the true pose unchanged (then the simulator reuses it).
    pub fn is_exact(spec: &MeasurementSpec) -> bool {
        spec.position_resolution == 0.0
            && spec.heading_resolution == 0.0
            && spec.position_noise == 0.0
            && spec.heading_noise == 0.0
    }

    /// The measured pose at this sample. Draws three normals per call when any noise is on,
    /// so the stream advances the same way at every sample.
    pub fn measure(&mut self, pose: Pose) -> Pose {
        let s = &self.spec;
        let mut noisy = pose;
        if s.position_noise > 0.0 || s.heading_noise > 0.0 {
            let n: [f64; 3] =
                [self.rng.sample(StandardNormal), self.rng.sample(StandardNormal), self.rng.sample(StandardNormal)];
            noisy = Pose::new(
                pose.x + s.position_noise * n[0],
                pose.y + s.position_noise * n[1],
                pose.theta + s.heading_noise * n[2],
            );
        }
        Pose::new(
            quantise(noisy.x, s.position_resolution),
            quantise(noisy.y, s.position_resolution),
            quantise(noisy.theta, s.heading_resolution),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::{Stream, stream};

    #[test]
    fn quantisation_is_within_half_a_step_and_idempotent() {
        for k in 0..1000 {
            let x = -1.3 + 0.00271 * k as f64;
            let q = quantise(x, 0.0005);
            assert!((q - x).abs() <= 0.00025 + 1e-15);
            assert_eq!(quantise(q, 0.0005), q);
            assert!(((q / 0.0005) - (q / 0.0005).round()).abs() < 1e-9);
        }
        assert_eq!(quantise(0.123456, 0.0), 0.123456);
    }

    #[test]
    fn noise_has_the_requested_spread_and_is_reproducible() {
        let spec = MeasurementSpec { position_noise: 0.01, heading_noise: 0.02, ..Default::default() };
        let mut a = PoseSensor::new(spec.clone(), stream(7, Stream::LeaderSensing));
        let mut b = PoseSensor::new(spec, stream(7, Stream::LeaderSensing));
        let n = 20000;
        let (mut sx, mut sth) = (0.0, 0.0);
        for _ in 0..n {
            let p = a.measure(Pose::default());
            assert_eq!(p, b.measure(Pose::default()));
            sx += p.x * p.x;
            sth += p.theta * p.theta;
        }
        let (std_x, std_th) = ((sx / n as f64).sqrt(), (sth / n as f64).sqrt());
        // 20000 draws: the sample std is within 3% of the true one with overwhelming probability
        assert!((std_x / 0.01 - 1.0).abs() < 0.03, "{std_x}");
        assert!((std_th / 0.02 - 1.0).abs() < 0.03, "{std_th}");
    }
}
