//! The second-order sliding-mode controllers of the leader (eqs. 28-33) and the follower
//! (eqs. 19-24) as discrete-time objects: one `step` per sample maps a measurement to an
//! input, in MODEL.md's sample order (sigma from z_k, u_k from sigma_k and nu_k, then
//! z_{k+1} = z_k + Ts e_k and nu_{k+1} = nu_k + Ts M sign(sigma_k)).
//!
//! The law variants of docs/robustness.md act *around* the paper's law, never inside it:
//! an [`InputLimit`] bounds the computed u_k by one scale factor and/or holds the
//! integrators (conditional integration), a [`crate::governor::Governor`] replaces the
//! follower's target (d*, alpha*) by a governed one, and the crossing term
//! ([`crate::crossing`]) adds the producible part of the virtual input inside the
//! singularity band. With none of them (law = "paper") the code path is the paper's,
//! unchanged; each acts only at the samples where its condition holds.

use crate::crossing::{producible_projection, range_term};
use crate::governor::{Governor, Mode};
use crate::kinematics::{Mat2, Pose, Vec2, a_l_inv_sc, front_point_sc};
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
        SlidingSurface { gains, z: Vec2::zeros(), nu: Vec2::zeros() }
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
        self.nu += ts * self.gains.m.component_mul(&Vec2::new(sign(sigma[0]), sign(sigma[1])));
    }

    /// Conditional integration (docs/robustness.md), at a sample where the input is
    /// limited: each component of z and nu advances as in [`Self::advance`] only if its step
    /// makes the virtual input's component |w_i| = |Lambda_i sigma_i + nu_i| smaller
    /// (z_i: e_i w_i < 0; nu_i: sign(sigma_i) w_i < 0), i.e. only where it unwinds.
    #[inline]
    pub fn advance_unwinding(&mut self, e: Vec2, sigma: Vec2, w: Vec2, ts: f64) {
        for i in 0..2 {
            if e[i] * w[i] < 0.0 {
                self.z[i] += ts * e[i];
            }
            let step = self.gains.m[i] * sign(sigma[i]);
            if step * w[i] < 0.0 {
                self.nu[i] += ts * step;
            }
        }
    }

    /// The anti-windup of the "robust" follower inside the singularity band: z and nu
    /// advance by `projection` times their step of [`Self::advance`] (crate::crossing's Pi).
    #[inline]
    pub fn advance_projected(&mut self, e: Vec2, sigma: Vec2, projection: Mat2, ts: f64) {
        self.z += ts * (projection * e);
        self.nu += ts * (projection * self.gains.m.component_mul(&Vec2::new(sign(sigma[0]), sign(sigma[1]))));
    }

    /// Step 3 under an optional anti-windup: the paper's update unless `held`.
    #[inline]
    fn update(&mut self, e: Vec2, sigma: Vec2, w: Vec2, ts: f64, held: bool) {
        if held {
            self.advance_unwinding(e, sigma, w, ts);
        } else {
            self.advance(e, sigma, ts);
        }
    }
}

/// The wheels' limit on a commanded u = (v, omega) (docs/robustness.md): a wheel's rim speed
/// is v +- omega b/2, so u is feasible iff |v| + |omega| b/2 <= r w_max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimit {
    /// r w_max, the largest rim speed a wheel is asked for [m/s], > 0
    pub rim_speed: f64,
    /// b / 2 [m]
    pub half_wheelbase: f64,
    /// scale u into the limit (the "limit" variant)
    pub bound: bool,
    /// conditional integration of z and nu at samples where u (as the law computed it) is
    /// over the limit, or the law is short of its virtual input (the "anti-windup" variant)
    pub anti_windup: bool,
}

impl InputLimit {
    /// s = min(1, r w_max / (|v| + |omega| b/2)), in (0, 1]; exactly 1 inside the limit.
    #[inline]
    pub fn scale(&self, u: Vec2) -> f64 {
        let need = u[0].abs() + u[1].abs() * self.half_wheelbase;
        if need > self.rim_speed { self.rim_speed / need } else { 1.0 }
    }

    /// The input to apply and whether the integrators are held at this sample. `short`
    /// says the law already delivers less than it asks for (the follower's damped inverse
    /// is engaged). Inside the limit and not short: (u, false), u untouched.
    #[inline]
    pub fn apply(&self, u: Vec2, short: bool) -> (Vec2, bool) {
        let s = self.scale(u);
        let u = if self.bound && s < 1.0 { s * u } else { u };
        (u, self.anti_windup && (s < 1.0 || short))
    }
}

/// Applies an optional limit: the paper's law has none (u untouched, integrators advance).
#[inline]
fn limited(limit: &Option<InputLimit>, u: Vec2, short: bool) -> (Vec2, bool) {
    match limit {
        None => (u, false),
        Some(limit) => limit.apply(u, short),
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
    /// the wheels' limit of the "limit", "anti-windup" and "robust" laws (None: the paper's)
    pub limit: Option<InputLimit>,
}

impl LeaderController {
    pub fn new(gains: SmcGains, l: f64) -> Self {
        LeaderController { surface: SlidingSurface::new(gains), l, limit: None }
    }

    /// The same controller with an input limit (docs/robustness.md).
    pub fn with_limit(mut self, limit: Option<InputLimit>) -> Self {
        self.limit = limit;
        self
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
        let w = self.surface.virtual_input(sigma);
        let u = -(a_l_inv_sc(self.l, s, c) * w);
        let (u, held) = limited(&self.limit, u, false);
        self.surface.update(e, sigma, w, ts, held);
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
    /// the wheels' limit of the "limit", "anti-windup" and "robust" laws (None: the paper's)
    pub limit: Option<InputLimit>,
    /// the reference governor of the "governor" and "robust" laws (None: the paper's)
    pub governor: Option<Governor>,
    /// inside the singularity band, deliver the producible part of the virtual input in
    /// full (crate::crossing; the "crossing" and "robust" laws)
    pub crossing: bool,
}

impl FollowerController {
    pub fn new(gains: SmcGains, l: f64, d_star: f64, alpha_star: f64, singular_threshold: f64) -> Self {
        FollowerController {
            surface: SlidingSurface::new(gains),
            l,
            d_star,
            alpha_star,
            singular_threshold,
            limit: None,
            governor: None,
            crossing: false,
        }
    }

    /// The same controller with the crossing strategy on or off (docs/robustness.md).
    pub fn with_crossing(mut self, crossing: bool) -> Self {
        self.crossing = crossing;
        self
    }

    /// The same controller with a reference governor (docs/robustness.md).
    pub fn with_governor(mut self, governor: Option<Governor>) -> Self {
        self.governor = governor;
        self
    }

    /// The same controller with an input limit (docs/robustness.md).
    pub fn with_limit(mut self, limit: Option<InputLimit>) -> Self {
        self.limit = limit;
        self
    }

    /// The formation error e_eta = (d - d*, wrap(alpha - alpha*)).
    #[inline]
    pub fn error(&self, rel: RelativeState) -> Vec2 {
        Vec2::new(rel.d - self.d_star, wrap_angle(rel.alpha - self.alpha_star))
    }

    /// One sample: from the measured (d, alpha) to u_k.
    #[inline]
    pub fn step(&mut self, rel: RelativeState, ts: f64) -> FollowerStep {
        // e against the governed target; in Direct mode the paper's error, as the paper computes it
        let e = match self.governor.as_mut().map(|g| g.target(rel)) {
            Some(t) if t.mode != Mode::Direct => Vec2::new(rel.d - t.d, wrap_angle(rel.alpha - t.alpha)),
            _ => self.error(rel),
        };
        let sigma = self.surface.sigma(e);
        let nu = self.surface.nu;
        let inv = damped_b_inverse(rel.sin_alpha, rel.cos_alpha, rel.d, self.l, self.singular_threshold);
        let w = self.surface.virtual_input(sigma);
        let mut u = inv.matrix * w;
        if self.crossing && inv.engaged {
            u += range_term(rel, self.l, inv.det_b, self.singular_threshold, w);
        }
        // anti-windup in the band: without the crossing term the law delivers only kappa w,
        // so the integrators are held as under the wheels' limit; with it, the producible
        // part of w is delivered whole, so z and nu advance by that part of their step
        let (u, held) = limited(&self.limit, u, inv.engaged && !self.crossing);
        if self.crossing && inv.engaged && !held && self.limit.is_some_and(|lim| lim.anti_windup) {
            self.surface.advance_projected(e, sigma, producible_projection(rel, self.l), ts);
        } else {
            self.surface.update(e, sigma, w, ts, held);
        }
        FollowerStep { control: ControlStep { e, sigma, nu, u }, det_b: inv.det_b, singular: inv.engaged }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> SmcGains {
        SmcGains { beta: Vec2::new(2.0, 3.0), lambda: Vec2::new(2.0, 3.0), m: Vec2::new(0.01, 0.02) }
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

    fn limit(bound: bool, anti_windup: bool) -> InputLimit {
        InputLimit { rim_speed: 0.9 * 55.5 * 0.03, half_wheelbase: 0.1, bound, anti_windup }
    }

    #[test]
    fn the_limit_scales_both_inputs_by_one_factor() {
        let lim = limit(true, false);
        // inside: untouched, the integrators advance
        assert_eq!(lim.apply(Vec2::new(0.5, -3.0), false), (Vec2::new(0.5, -3.0), false));
        // outside: one factor, so the curvature omega/v and the direction stay
        let u = Vec2::new(-12.0, 40.0);
        let (b, held) = lim.apply(u, false);
        assert!(!held);
        assert!((b[0].abs() + 0.1 * b[1].abs() - lim.rim_speed).abs() < 1e-12);
        assert!((b[1] / b[0] - u[1] / u[0]).abs() < 1e-12);
        assert!(b.dot(&u) > 0.0 && (b.normalize() - u.normalize()).norm() < 1e-12);
        // the wheel speeds it implies are within r w_max, and one of them is at it
        let (right, left) = (b[0] + 0.1 * b[1], b[0] - 0.1 * b[1]);
        assert!((right.abs().max(left.abs()) - lim.rim_speed).abs() < 1e-12);
        // anti-windup alone leaves u alone but holds the integrators
        assert_eq!(limit(false, true).apply(u, false), (u, true));
        assert_eq!(limit(false, true).apply(Vec2::new(0.1, 0.0), true), (Vec2::new(0.1, 0.0), true));
        assert_eq!(limit(true, false).apply(Vec2::new(0.1, 0.0), true), (Vec2::new(0.1, 0.0), false));
    }

    #[test]
    fn conditional_integration_only_unwinds() {
        let mut s = SlidingSurface::new(gains());
        s.z = Vec2::new(0.5, -0.5);
        s.nu = Vec2::new(0.2, 0.2);
        let ts = 0.01;
        // channel 0: e pushes z further the way w already points -> held;
        // channel 1: e unwinds (e w < 0) -> z advances
        let e = Vec2::new(0.1, 0.1);
        let sigma = s.sigma(e);
        let w = s.virtual_input(sigma);
        assert!(w[0] > 0.0 && w[1] < 0.0);
        let before = s;
        s.advance_unwinding(e, sigma, w, ts);
        assert_eq!(s.z[0], before.z[0]);
        assert_eq!(s.z[1], before.z[1] + ts * e[1]);
        // nu_i moves by M sign(sigma_i): channel 0 would grow |w_0| (held), channel 1's
        // sigma < 0 pushes nu down, w_1 < 0: also growing |w_1| (held)
        assert_eq!(s.nu, before.nu);
        // a sigma of the other sign than w: nu unwinds
        let mut t = SlidingSurface::new(gains());
        t.nu = Vec2::new(1.0, 0.0);
        let e = Vec2::new(-0.01, 0.0); // sigma_0 = -0.01, w_0 = 2 * -0.01 + 1 > 0
        let sigma = t.sigma(e);
        let w = t.virtual_input(sigma);
        t.advance_unwinding(e, sigma, w, ts);
        assert_eq!(t.nu[0], 1.0 - ts * 0.01);
        assert_eq!(t.z[0], ts * e[0]);
    }

    #[test]
    fn variants_with_nothing_active_are_the_paper_law_bit_for_bit() {
        use crate::governor::Governor;
        let (l, d_star, a_star) = (0.11, 0.3, std::f64::consts::FRAC_PI_2);
        let mut paper = FollowerController::new(gains(), l, d_star, a_star, 0.05);
        let mut robust = FollowerController::new(gains(), l, d_star, a_star, 0.05)
            .with_limit(Some(limit(true, true)))
            .with_governor(Some(Governor::new(l, d_star, a_star, 0.05, 1.0)))
            .with_crossing(true);
        let mut leader_paper = LeaderController::new(gains(), l);
        let mut leader_robust = LeaderController::new(gains(), l).with_limit(Some(limit(true, true)));
        // a slow walk near the formation: inside the limit, |det B| > 0.3, no detour
        for k in 0..2000 {
            let t = k as f64 * 0.005;
            let rel = RelativeState::new(0.3 + 0.02 * (1.3 * t).sin(), a_star + 0.05 * (2.0 * t).sin());
            let (a, b) = (paper.step(rel, 0.005), robust.step(rel, 0.005));
            assert!(!a.singular && limit(true, true).scale(a.control.u) == 1.0);
            assert_eq!(a, b, "sample {k}");
            // the leader a few cm off its reference circle
            let chi = Vec2::new(0.5 * (0.2 * t).cos(), 0.5 * (0.2 * t).sin());
            let theta = 0.2 * t + a_star + 0.1 * t.sin();
            let pose = Pose::new(chi[0] - l * theta.cos() + 0.02 * t.sin(), chi[1] - l * theta.sin(), theta);
            let (a, b) = (leader_paper.step(pose, chi, 0.005), leader_robust.step(pose, chi, 0.005));
            assert!(limit(true, true).scale(a.u) == 1.0);
            assert_eq!(a, b, "leader, sample {k}");
        }
        assert_eq!(paper.surface, robust.surface);
    }

    /// A leader 25 m from its reference on a unicycle whose wheels give at most r w_max:
    /// (the largest |z| over the run, whether it ends within 0.02 m of its reference, and the
    /// last time its error was over 0.01 m [s]).
    fn far_start(limit: Option<InputLimit>) -> (f64, bool, f64) {
        let mut c = LeaderController::new(
            SmcGains { beta: Vec2::new(4.0, 3.0), lambda: Vec2::new(4.0, 3.0), m: Vec2::new(0.01, 0.01) },
            0.11,
        )
        .with_limit(limit);
        let mut pose = Pose::new(20.0, -15.0, 0.0);
        let wheels = self::limit(true, false);
        let ts = 0.005;
        let (mut z_max, mut last_out) = (0.0f64, 0.0);
        for k in 0..24_000 {
            let t = k as f64 * ts;
            let chi_star = Vec2::new(0.5 * (0.2 * t).cos(), 0.5 * (0.2 * t).sin());
            let step = c.step(pose, chi_star, ts);
            // the robot cannot go faster than its wheels, whatever the law asks
            let u = wheels.scale(step.u) * step.u;
            pose = crate::plant::advance_unicycle(pose, u, ts, 1);
            z_max = z_max.max(c.surface.z.norm());
            if step.e.norm() > 0.01 {
                last_out = t;
            }
        }
        let e_final = front_point_sc(pose, 0.11, pose.theta.sin(), pose.theta.cos())
            - Vec2::new(0.5 * (0.2 * 120.0f64).cos(), 0.5 * (0.2 * 120.0f64).sin());
        (z_max, e_final.norm() < 0.02, last_out)
    }

    #[test]
    fn anti_windup_keeps_the_integrators_bounded_through_a_long_saturation() {
        // 25 m at 1.5 m/s: about 17 s of saturated input
        let (z_paper, _, _) = far_start(None);
        let (z_aw, settled, t_settle) = far_start(Some(limit(true, true)));
        // the paper's integrator grows with the error's integral (tens of m s); conditional
        // integration holds it at what the first unsaturated samples add
        assert!(z_paper > 100.0, "paper's z reached only {z_paper}");
        assert!(z_aw < 1.0, "z wound up to {z_aw} under anti-windup");
        assert!(settled, "the loop did not recover");
        assert!(t_settle < 40.0, "still outside the band at {t_settle} s");
    }
}
