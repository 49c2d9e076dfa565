//! Delays of whole samples (docs/model.md, "Latency and links"): the measurement latency
//! (`measurement.latency`: a law at sample k works from the measurement of sample k - n, of
//! sample 0 before) and the input delay (`robot.input_delay`: the command of sample k drives
//! the robot from sample k + n on, a zero command before).
//!
//! A [`DelayLine`] is one robot's ring of the last values, sized at setup for the longest
//! delay of its lanes, so no sample allocates. Lanes of a lock-step group may have different
//! delays: each lane reads its own.

use crate::lane::{MAX_LANES, Real};
use crate::model::kinematics::{Pose, V2};

/// A value that can be put together lane by lane: lane j of the result is lane j of `f(j)`.
pub trait LaneWise: Copy {
    fn gather(f: impl Fn(usize) -> Self) -> Self;
}

impl<R: Real> LaneWise for Pose<R> {
    #[inline(always)]
    fn gather(f: impl Fn(usize) -> Self) -> Self {
        Pose::from_lanes(|j| f(j).lane(j))
    }
}

impl<R: Real> LaneWise for V2<R> {
    #[inline(always)]
    fn gather(f: impl Fn(usize) -> Self) -> Self {
        V2::new(R::from_lanes(|j| f(j)[0].lane(j)), R::from_lanes(|j| f(j)[1].lane(j)))
    }
}

/// The last `max delay + 1` values of one robot, every lane its own delay in samples.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine<T> {
    ring: Vec<T>,
    /// each lane's delay [samples]
    delays: [u64; MAX_LANES],
    /// whether every lane has the same delay (then a read is one copy)
    uniform: bool,
}

impl<T: LaneWise> DelayLine<T> {
    /// A line for lanes with these delays [samples] (`lanes` of them), every slot `fill`.
    pub fn new(delays: &[u64], fill: T) -> Self {
        let mut d = [0; MAX_LANES];
        d[..delays.len()].copy_from_slice(delays);
        let longest = delays.iter().copied().max().unwrap_or(0);
        DelayLine { ring: vec![fill; longest as usize + 1], delays: d, uniform: delays.iter().all(|&n| n == delays[0]) }
    }

    /// Stores the value of sample k (called once a sample, k = 0, 1, ...).
    #[inline(always)]
    pub fn push(&mut self, k: u64, x: T) {
        let slot = (k % self.ring.len() as u64) as usize;
        self.ring[slot] = x;
    }

    /// The value of sample `k_j = k - n_j` in every lane, the value of sample 0 where k < n_j
    /// (the measurement latency's rule). Samples `k - longest ..= k` are in the ring.
    #[inline(always)]
    pub fn held(&self, k: u64) -> T {
        let at = |j: usize| self.ring[(k.saturating_sub(self.delays[j]) % self.ring.len() as u64) as usize];
        if self.uniform { at(0) } else { T::gather(at) }
    }

    /// The value of sample k - n_j in every lane, `zero` where k < n_j (the input delay's rule).
    #[inline(always)]
    pub fn delayed(&self, k: u64, zero: T) -> T {
        let at = |j: usize| {
            let n = self.delays[j];
            if k < n { zero } else { self.ring[((k - n) % self.ring.len() as u64) as usize] }
        };
        if self.uniform { at(0) } else { T::gather(at) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lane::F64x4;

    #[test]
    fn a_line_gives_the_value_of_n_samples_ago_in_each_lane() {
        let delays = [0, 1, 3, 7];
        let mut line = DelayLine::new(&delays, V2::<F64x4>::zeros());
        for k in 0..40u64 {
            let x = V2::new(F64x4::splat(k as f64), F64x4::splat(-(k as f64)));
            line.push(k, x);
            let (held, delayed) = (line.held(k), line.delayed(k, V2::zeros()));
            for (j, &n) in delays.iter().enumerate() {
                let source = k.saturating_sub(n) as f64;
                assert_eq!(held[0].lane(j), source, "held, lane {j}, k {k}");
                assert_eq!(held[1].lane(j), -source);
                let expected = if k < n { 0.0 } else { (k - n) as f64 };
                assert_eq!(delayed[0].lane(j), expected, "delayed, lane {j}, k {k}");
            }
        }
    }

    #[test]
    fn a_zero_delay_is_the_value_itself() {
        let mut line = DelayLine::new(&[0], Pose::new(0.0, 0.0, 0.0));
        for k in 0..5u64 {
            let p = Pose::new(k as f64, 0.5, -1.0);
            line.push(k, p);
            assert_eq!(line.held(k), p);
            assert_eq!(line.delayed(k, Pose::new(0.0, 0.0, 0.0)), p);
        }
    }
}
