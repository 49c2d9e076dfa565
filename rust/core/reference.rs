//! The leader's desired front-point trajectory chi*(t) [m].

use crate::kinematics::Vec2;

/// Shapes of chi*(t); `radius` [m], `center` [m], `omega` [rad/s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// chi*(t) = center + radius (cos(omega t), sin(omega t))
    Circle { center: Vec2, radius: f64, omega: f64 },
    /// A lemniscate of Gerono: chi*(t) = center + radius (sin(omega t), sin(omega t) cos(omega t))
    FigureEight { center: Vec2, radius: f64, omega: f64 },
}

impl Reference {
    /// The angle whose sin/cos [`Self::position_sc`] takes: omega t [rad].
    #[inline]
    pub fn phase(&self, t: f64) -> f64 {
        match *self {
            Reference::Circle { omega, .. } | Reference::FigureEight { omega, .. } => omega * t,
        }
    }

    /// chi*(t) [m].
    #[inline]
    pub fn position(&self, t: f64) -> Vec2 {
        let (s, c) = self.phase(t).sin_cos();
        self.position_sc(s, c)
    }

    /// chi*(t) [m] from sin/cos of [`Self::phase`] at t.
    #[inline]
    pub fn position_sc(&self, s: f64, c: f64) -> Vec2 {
        match *self {
            Reference::Circle { center, radius, .. } => center + radius * Vec2::new(c, s),
            Reference::FigureEight { center, radius, .. } => center + radius * Vec2::new(s, s * c),
        }
    }

    /// chi*'(t) [m/s] (not used by the paper's law, which treats it as a disturbance).
    pub fn velocity(&self, t: f64) -> Vec2 {
        match *self {
            Reference::Circle { radius, omega, .. } => {
                let (s, c) = (omega * t).sin_cos();
                radius * omega * Vec2::new(-s, c)
            }
            Reference::FigureEight { radius, omega, .. } => {
                let (s, c) = (omega * t).sin_cos();
                radius * omega * Vec2::new(c, c * c - s * s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_is_the_derivative_of_position() {
        let refs = [
            Reference::Circle { center: Vec2::new(0.1, -0.2), radius: 0.5, omega: 0.2 },
            Reference::FigureEight { center: Vec2::new(0.0, 0.3), radius: 0.7, omega: -0.4 },
        ];
        for r in refs {
            for k in 0..20 {
                let t = 0.77 * k as f64;
                let h = 1e-5;
                let fd = (r.position(t + h) - r.position(t - h)) / (2.0 * h);
                assert!((fd - r.velocity(t)).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn circle_stays_on_its_radius() {
        let r = Reference::Circle { center: Vec2::new(1.0, 2.0), radius: 0.5, omega: 0.3 };
        for k in 0..100 {
            assert!(((r.position(k as f64) - Vec2::new(1.0, 2.0)).norm() - 0.5).abs() < 1e-15);
        }
    }
}
