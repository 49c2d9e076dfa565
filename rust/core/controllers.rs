//! The second-order sliding-mode controllers of the leader (eqs. 28-33) and the follower
//! (eqs. 19-24) as discrete-time objects: one `step` per sample maps a measurement to an
//! input, in MODEL.md's sample order (sigma from z_k, u_k from sigma_k and nu_k, then
//! z_{k+1} = z_k + Ts e_k and nu_{k+1} = nu_k + Ts M sign(sigma_k)).

use crate::kinematics::{Pose, Vec2, a_l_inv_sc, front_point_sc};
use crate::relative_state::{RelativeState, wrap_angle};
use crate::singularity::damped_b_inverse;

/// Diagonal gains of one controller (eq. 25 / eq. 34), each entry per channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmcGains {
    /// integral gains beta [1/s], > 0
    pub beta: Vec2,
    /// proportional gains Lambda [1/s], > 0
    pub lambda: Vec2,
    /// sliding-mode gains M (units of the channel per s^2), >= 0
    pub m: Vec2,
}

/// sign with sign(0) = 0 (MODEL.md step 3; `f64::signum` gives 1 for +0).
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The state shared by both laws: z = integral of e, and nu.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingSurface {
    pub gains: SmcGains,
    /// z_k, the discrete integral of the error
    pub z: Vec2,
    /// nu_k, the integral of M sign(sigma)
    pub nu: Vec2,
}

impl SlidingSurface {
    pub fn new(gains: SmcGains) -> Self {
        SlidingSurface {
            gains,
            z: Vec2::zeros(),
            nu: Vec2::zeros(),
        }
    }

    /// Eqs. (19) / (28): sigma_k = e_k + beta z_k.
    #[inline]
    pub fn sigma(&self, e: Vec2) -> Vec2 {
        e + self.gains.beta.component_mul(&self.z)
    }

    /// Lambda sigma_k + nu_k, the term both laws map through their decoupling matrix.
    #[inline]
    pub fn virtual_input(&self, sigma: Vec2) -> Vec2 {
        self.gains.lambda.component_mul(&sigma) + self.nu
    }

    /// MODEL.md step 3: z_{k+1} = z_k + Ts e_k; nu_{k+1} = nu_k + Ts M sign(sigma_k) (eqs. 24, 33).
    #[inline]
    pub fn advance(&mut self, e: Vec2, sigma: Vec2, ts: f64) {
        self.z += ts * e;
        self.nu += ts
            * self
                .gains
                .m
                .component_mul(&Vec2::new(sign(sigma[0]), sign(sigma[1])));
    }
}

/// What a controller computed at one sample (nu is nu_k, the value used at k).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStep {
    pub e: Vec2,
    pub sigma: Vec2,
    pub nu: Vec2,
    /// u_k = (v [m/s], omega [rad/s]), held over [t_k, t_k+1)
    pub u: Vec2,
}

/// The leader's law (eq. 32): u_L = -A_l(theta_L)^-1 (Lambda_L sigma_L + nu_L), on
/// e_L = chi_L - chi* (the reference velocity is not fed forward, as in the paper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeaderController {
    pub surface: SlidingSurface,
    /// front-point distance l [m]
    pub l: f64,
}

impl LeaderController {
    pub fn new(gains: SmcGains, l: f64) -> Self {
        LeaderController {
            surface: SlidingSurface::new(gains),
            l,
        }
    }

    /// One sample: from the measured pose and chi*(t_k) [m] to u_k.
    #[inline]
    pub fn step(&mut self, measured: Pose, chi_star: Vec2, ts: f64) -> ControlStep {
        let (s, c) = measured.theta.sin_cos();
        self.step_sc(measured, s, c, chi_star, ts)
    }

    /// [`Self::step`] with sin/cos of the measured heading at hand.
    #[inline]
    pub fn step_sc(&mut self, measured: Pose, s: f64, c: f64, chi_star: Vec2, ts: f64) -> ControlStep {
        let e = front_point_sc(measured, self.l, s, c) - chi_star;
        let sigma = self.surface.sigma(e);
        let nu = self.surface.nu;
        let u = -(a_l_inv_sc(self.l, s, c) * self.surface.virtual_input(sigma));
        self.surface.advance(e, sigma, ts);
        ControlStep { e, sigma, nu, u }
    }
}

/// The follower's step also reports what the singularity policy saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerStep {
    pub control: ControlStep,
    /// det B at this sample
    pub det_b: f64,
    /// true where the damped inverse replaced B^-1 (|det B| < threshold)
    pub singular: bool,
}

/// The follower's law (eq. 23): u_F = B(alpha, d)^-1 (Lambda_F sigma_F + nu_F), on
/// e = (d - d*, wrap(alpha - alpha*)), with B^-1 under the singularity policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerController {
    pub surface: SlidingSurface,
    /// front-point distance l [m]
    pub l: f64,
    /// desired distance d* [m]
    pub d_star: f64,
    /// desired heading angle alpha* [rad]
    pub alpha_star: f64,
    /// |det B| threshold of the singularity policy, in (0, 1)
    pub singular_threshold: f64,
}

impl FollowerController {
    pub fn new(
        gains: SmcGains,
        l: f64,
        d_star: f64,
        alpha_star: f64,
        singular_threshold: f64,
    ) -> Self {
        FollowerController {
            surface: SlidingSurface::new(gains),
            l,
            d_star,
            alpha_star,
            singular_threshold,
        }
    }

    /// The formation error e_eta = (d - d*, wrap(alpha - alpha*)).
    #[inline]
    pub fn error(&self, rel: RelativeState) -> Vec2 {
        Vec2::new(rel.d - self.d_star, wrap_angle(rel.alpha - self.alpha_star))
    }

    /// One sample: from the measured (d, alpha) to u_k.
    #[inline]
    pub fn step(&mut self, rel: RelativeState, ts: f64) -> FollowerStep {
        let e = self.error(rel);
        let sigma = self.surface.sigma(e);
        let nu = self.surface.nu;
        let inv = damped_b_inverse(rel.sin_alpha, rel.cos_alpha, rel.d, self.l, self.singular_threshold);
        let u = inv.matrix * self.surface.virtual_input(sigma);
        self.surface.advance(e, sigma, ts);
        FollowerStep {
            control: ControlStep { e, sigma, nu, u },
            det_b: inv.det_b,
            singular: inv.engaged,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> SmcGains {
        SmcGains {
            beta: Vec2::new(2.0, 3.0),
            lambda: Vec2::new(2.0, 3.0),
            m: Vec2::new(0.01, 0.02),
        }
    }

    #[test]
    fn sign_of_zero_is_zero() {
        assert_eq!(sign(0.0), 0.0);
        assert_eq!(sign(-0.0), 0.0);
        assert_eq!(sign(2.0), 1.0);
        assert_eq!(sign(-1e-300), -1.0);
    }

    #[test]
    fn surface_follows_the_sample_order() {
        let mut s = SlidingSurface::new(gains());
        let ts = 0.005;
        let e0 = Vec2::new(0.1, -0.2);
        let sigma0 = s.sigma(e0);
        assert_eq!(sigma0, e0); // z_0 = 0
        assert_eq!(s.virtual_input(sigma0), gains().lambda.component_mul(&e0)); // nu_0 = 0
        s.advance(e0, sigma0, ts);
        assert_eq!(s.z, ts * e0);
        assert_eq!(s.nu, Vec2::new(ts * 0.01, -ts * 0.02));
        let e1 = Vec2::new(0.0, 0.0);
        assert_eq!(s.sigma(e1), gains().beta.component_mul(&(ts * e0)));
    }

    #[test]
    fn leader_law_drives_front_point_along_minus_lambda_sigma() {
        // chi' = A_l u = -(Lambda sigma + nu): the closed-loop front-point velocity (eq. 4, 32).
        let mut c = LeaderController::new(gains(), 0.11);
        let pose = Pose::new(0.3, -0.4, 2.2);
        let step = c.step(pose, Vec2::new(0.5, 0.0), 0.005);
        let chi_dot = crate::kinematics::a_l(pose.theta, 0.11) * step.u;
        let expected = -(gains().lambda.component_mul(&step.sigma));
        assert!((chi_dot - expected).norm() < 1e-14);
    }

    #[test]
    fn follower_law_makes_b_u_equal_the_virtual_input() {
        let mut c = FollowerController::new(gains(), 0.11, 0.3, std::f64::consts::FRAC_PI_2, 0.05);
        let rel = RelativeState::new(0.45, 0.7);
        let step = c.step(rel, 0.005);
        assert!(!step.singular);
        let b = crate::relative_state::b_matrix(rel.alpha, rel.d, 0.11);
        let v = gains().lambda.component_mul(&step.control.sigma);
        assert!((b * step.control.u - v).norm() < 1e-13);
    }
}
