//! The leader's desired front-point trajectory chi*(t) [m] and its velocity chi*'(t) [m/s].

use crate::lane::Real;
use crate::model::kinematics::{Heading, V2};
use crate::scenario::ReferenceKind;

/// chi*(t) of one run per lane: `center` [m], `radius` [m], `omega` [rad/s]; the shape is
/// the same in every lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference<R = f64> {
    /// circle: center + radius (cos(omega t), sin(omega t)); figure-eight (a lemniscate of
    /// Gerono): center + radius (sin(omega t), sin(omega t) cos(omega t))
    pub kind: ReferenceKind,
    pub center: V2<R>,
    pub radius: R,
    pub omega: R,
}

impl<R: Real> Reference<R> {
    /// The angle whose sin/cos [`Self::position`] and [`Self::velocity`] take: omega t [rad].
    #[inline(always)]
    pub fn phase(&self, t: R) -> R {
        self.omega * t
    }

    /// chi*(t) [m] from sin/cos of [`Self::phase`] at t.
    #[inline(always)]
    pub fn position(&self, phase: Heading<R>) -> V2<R> {
        let (s, c) = (phase.sin, phase.cos);
        match self.kind {
            ReferenceKind::Circle => self.center + V2::new(c, s) * self.radius,
            ReferenceKind::FigureEight => self.center + V2::new(s, s * c) * self.radius,
        }
    }

    /// chi*'(t) [m/s] from sin/cos of [`Self::phase`] at t (the paper's law does not use it:
    /// it treats it as a disturbance; the feed-forward variants do).
    #[inline(always)]
    pub fn velocity(&self, phase: Heading<R>) -> V2<R> {
        let (s, c) = (phase.sin, phase.cos);
        let speed = self.radius * self.omega;
        match self.kind {
            ReferenceKind::Circle => V2::new(-s, c) * speed,
            ReferenceKind::FigureEight => V2::new(c, c * c - s * s) * speed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::kinematics::Vec2;

    fn at(r: &Reference, t: f64) -> (Vec2, Vec2) {
        let h = Heading::of(r.phase(t));
        (r.position(h), r.velocity(h))
    }

    #[test]
    fn velocity_is_the_derivative_of_position() {
        let refs = [
            Reference { kind: ReferenceKind::Circle, center: Vec2::new(0.1, -0.2), radius: 0.5, omega: 0.2 },
            Reference { kind: ReferenceKind::FigureEight, center: Vec2::new(0.0, 0.3), radius: 0.7, omega: -0.4 },
        ];
        for r in refs {
            for k in 0..20 {
                let t = 0.77 * k as f64;
                let h = 1e-5;
                let fd = (at(&r, t + h).0 - at(&r, t - h).0) / (2.0 * h);
                assert!((fd - at(&r, t).1).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn circle_stays_on_its_radius() {
        let r = Reference { kind: ReferenceKind::Circle, center: Vec2::new(1.0, 2.0), radius: 0.5, omega: 0.3 };
        for k in 0..100 {
            assert!(((at(&r, k as f64).0 - Vec2::new(1.0, 2.0)).norm() - 0.5).abs() < 1e-15);
        }
    }
}
