//! Pose sensing (`[measurement]`): the controllers see motion-capture poses, optionally
//! with Gaussian noise, then quantised to the system's resolution (noise first, because the
//! cameras report what they saw at their resolution).
//!
//! Draws come from each run's own stream (one [`PoseSensor`] per lane), so a run's noise does
//! not depend on the lane it occupies.

use rand_chacha::ChaCha8Rng;

use crate::lane::Real;
use crate::model::kinematics::Pose;
use crate::random::standard_normal_pair;
use crate::scenario::MeasurementSpec;

/// Rounds to the nearest multiple of `step` (halves away from zero); `step = 0` means exact.
#[inline]
pub fn quantise(x: f64, step: f64) -> f64 {
    if step > 0.0 { step * (x / step).round() } else { x }
}

/// One run's pose sensor for one robot.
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

    /// The measured pose at this sample. Draws two normal pairs per call when any noise is
    /// on (three normals used), so the stream advances the same way at every sample.
    pub fn measure(&mut self, pose: [f64; 3]) -> [f64; 3] {
        let s = &self.spec;
        let mut noisy = pose;
        if s.position_noise > 0.0 || s.heading_noise > 0.0 {
            let (n0, n1) = standard_normal_pair(&mut self.rng);
            let (n2, _) = standard_normal_pair(&mut self.rng);
            noisy = [pose[0] + s.position_noise * n0, pose[1] + s.position_noise * n1, pose[2] + s.heading_noise * n2];
        }
        [
            quantise(noisy[0], s.position_resolution),
            quantise(noisy[1], s.position_resolution),
            quantise(noisy[2], s.heading_resolution),
        ]
    }
}

/// Measures one robot's pose in every lane, each with its own run's sensor.
#[inline(always)]
pub fn measure<R: Real>(sensors: &mut [PoseSensor], pose: Pose<R>) -> Pose<R> {
    let mut measured = [[0.0; 3]; crate::lane::MAX_LANES];
    for (j, sensor) in sensors.iter_mut().enumerate().take(R::LANES) {
        measured[j] = sensor.measure(pose.lane(j));
    }
    Pose::from_lanes(|j| measured[j])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::stream;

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
        let mut a = PoseSensor::new(spec.clone(), stream(7, 0));
        let mut b = PoseSensor::new(spec, stream(7, 0));
        let n = 20000;
        let (mut sx, mut sth) = (0.0, 0.0);
        for _ in 0..n {
            let p = a.measure([0.0; 3]);
            assert_eq!(p, b.measure([0.0; 3]));
            sx += p[0] * p[0];
            sth += p[2] * p[2];
        }
        let (std_x, std_th) = ((sx / n as f64).sqrt(), (sth / n as f64).sqrt());
        // 20000 draws: the sample std is within 3% of the true one with overwhelming probability
        assert!((std_x / 0.01 - 1.0).abs() < 0.03, "{std_x}");
        assert!((std_th / 0.02 - 1.0).abs() < 0.03, "{std_th}");
    }
}
