//! The robots' controllers as discrete-time objects: one `step` per sample maps a
//! measurement to an input, in the sample order of docs/model.md (the input from the
//! integrators' values at k, then the integrators advance by Ts).
//!
//! Both robots compute a *virtual input* w from their error s (the leader: e_L = chi_L -
//! chi*; a follower: e = (d - d*, wrap(alpha - alpha*))) and map it through their
//! decoupling matrix: u_L = -A_l^-1 w (eq. 32), u_F = B^-1 w under the singularity policy
//! (eq. 23). The paper's second-order sliding mode is one [`ControllerKind`]; the others of
//! the comparison (docs/comparison.md) share everything around it.
//!
//! The law variants of docs/robustness.md act *around* the controller, never inside it: an
//! [`InputLimit`] bounds the computed u_k by one scale factor and/or holds the integrators
//! (conditional integration), a [`Governor`] replaces the follower's target (d*, alpha*) by
//! a governed one, and the crossing term ([`crate::model::crossing`]) adds the producible
//! part of the virtual input inside the singularity band. With none of them (law = "paper")
//! the code path is the paper's; each acts only in the lanes where its condition holds.

use crate::lane::{Mask, Real};
use crate::math::{sat, sign, wrap_angle};
use crate::model::crossing::{producible_projection, range_term};
use crate::model::governor::{DIRECT, Governor};
use crate::model::kinematics::{Heading, M2, Pose, V2, a_l_inv_times, front_point, mul, select2};
use crate::model::relative_state::RelativeState;
use crate::model::safety::{Shield, Unshielded};
use crate::model::singularity::damped_b_inverse;
pub use crate::scenario::ControllerKind;

/// Diagonal gains of one controller, each entry per channel; a family uses its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains<R = f64> {
    /// paper: integral gains beta [1/s], > 0
    pub beta: V2<R>,
    /// paper: proportional gains Lambda [1/s], > 0
    pub lambda: V2<R>,
    /// paper: sliding-mode gains M (units of the channel per s^2), >= 0
    pub m: V2<R>,
    /// super-twisting: the gain of |s|^(1/2) sign(s)
    pub k1: V2<R>,
    /// super-twisting: the gain of the integrated sign(s)
    pub k2: V2<R>,
    /// first-order SMC and proportional: the linear gain [1/s]
    pub k: V2<R>,
    /// first-order SMC: the switching gain (units of the channel per s)
    pub k_sw: V2<R>,
    /// first-order SMC: the width of the boundary layer (units of the channel), > 0
    pub boundary_layer: V2<R>,
}

impl<R: Real> Gains<R> {
    /// The paper's gains (beta, Lambda, M); the other families' gains at 1 (unused).
    pub fn paper(beta: V2<R>, lambda: V2<R>, m: V2<R>) -> Self {
        let one = V2::new(R::one(), R::one());
        Gains { beta, lambda, m, k1: one, k2: one, k: one, k_sw: one, boundary_layer: one }
    }
}

/// A controller's gains and integrators: z (the integral of e) and nu (the paper's nu, the
/// super-twisting's v). The families without integrators keep both at zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingSurface<R = f64> {
    pub kind: ControllerKind,
    pub gains: Gains<R>,
    /// z_k
    pub z: V2<R>,
    /// nu_k
    pub nu: V2<R>,
}

/// Per-component product.
#[inline(always)]
fn cmul<R: Real>(a: V2<R>, b: V2<R>) -> V2<R> {
    V2::new(a[0] * b[0], a[1] * b[1])
}

/// Per-component map.
#[inline(always)]
fn map2<R: Real>(a: V2<R>, f: impl Fn(R) -> R) -> V2<R> {
    V2::new(f(a[0]), f(a[1]))
}

impl<R: Real> SlidingSurface<R> {
    pub fn new(kind: ControllerKind, gains: Gains<R>) -> Self {
        SlidingSurface { kind, gains, z: V2::zeros(), nu: V2::zeros() }
    }

    /// The sliding variable: sigma_k = e_k + beta z_k (eqs. 19 / 28) for the paper's law,
    /// s = e for the others.
    #[inline(always)]
    pub fn sigma(&self, e: V2<R>) -> V2<R> {
        match self.kind {
            ControllerKind::Paper => e + cmul(self.gains.beta, self.z),
            _ => e,
        }
    }

    /// The virtual input w of the sliding variable, from the integrators' values at k.
    #[inline(always)]
    pub fn virtual_input(&self, sigma: V2<R>) -> V2<R> {
        let g = &self.gains;
        match self.kind {
            ControllerKind::Paper => cmul(g.lambda, sigma) + self.nu,
            ControllerKind::SuperTwisting => cmul(g.k1, map2(sigma, |s| s.abs().sqrt() * sign(s))) + self.nu,
            ControllerKind::FirstOrderSmc => {
                cmul(g.k, sigma)
                    + cmul(g.k_sw, V2::new(sat(sigma[0] / g.boundary_layer[0]), sat(sigma[1] / g.boundary_layer[1])))
            }
            ControllerKind::Proportional => cmul(g.k, sigma),
        }
    }

    /// The rates of (z, nu) at this sample: (e, M sign(sigma)) for the paper's law (eqs. 24,
    /// 33), (0, k2 sign(s)) for the super-twisting, zero for the others.
    #[inline(always)]
    fn rates(&self, e: V2<R>, sigma: V2<R>) -> (V2<R>, V2<R>) {
        let signs = map2(sigma, sign);
        match self.kind {
            ControllerKind::Paper => (e, cmul(self.gains.m, signs)),
            ControllerKind::SuperTwisting => (V2::zeros(), cmul(self.gains.k2, signs)),
            ControllerKind::FirstOrderSmc | ControllerKind::Proportional => (V2::zeros(), V2::zeros()),
        }
    }

    /// docs/model.md's step 3: z_{k+1} = z_k + Ts e_k; nu_{k+1} = nu_k + Ts M sign(sigma_k)
    /// (and the other families' updates), with the anti-windup of docs/robustness.md in the
    /// lanes of `held`: there a component of z or nu moves only if its step makes the
    /// virtual input's component |w_i| smaller (conditional integration: only where it
    /// unwinds). In the lanes of `projected` (the "robust" follower inside the singularity
    /// band, crate::model::crossing) z and nu advance by `projection` times their step.
    #[inline(always)]
    pub fn advance(
        &mut self,
        e: V2<R>,
        sigma: V2<R>,
        w: V2<R>,
        ts: R,
        held: R::Mask,
        projected: Option<(R::Mask, M2<R>)>,
    ) {
        if matches!(self.kind, ControllerKind::FirstOrderSmc | ControllerKind::Proportional) {
            return;
        }
        let (dz, dnu) = self.rates(e, sigma);
        let mut z = self.z + dz * ts;
        let mut nu = self.nu + dnu * ts;
        if held.any() {
            for i in 0..2 {
                let z_moves = !held | (dz[i] * w[i]).lt(R::zero());
                let nu_moves = !held | (dnu[i] * w[i]).lt(R::zero());
                z[i] = R::select(z_moves, z[i], self.z[i]);
                nu[i] = R::select(nu_moves, nu[i], self.nu[i]);
            }
        }
        if let Some((mask, p)) = projected.filter(|(mask, _)| mask.any()) {
            z = select2(mask, self.z + mul(p, dz) * ts, z);
            nu = select2(mask, self.nu + mul(p, dnu) * ts, nu);
        }
        self.z = z;
        self.nu = nu;
    }
}

/// The wheels' limit on a commanded u = (v, omega) (docs/robustness.md): a wheel's rim speed
/// is v +- omega b/2, so u is feasible iff |v| + |omega| b/2 <= r w_max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputLimit<R = f64> {
    /// r w_max, the largest rim speed a wheel is asked for [m/s], > 0
    pub rim_speed: R,
    /// b / 2 [m]
    pub half_wheelbase: R,
    /// scale u into the limit (the "limit" variant)
    pub bound: bool,
    /// conditional integration of z and nu at samples where u (as the law computed it) is
    /// over the limit, or the law is short of its virtual input (the "anti-windup" variant)
    pub anti_windup: bool,
}

impl<R: Real> InputLimit<R> {
    /// s = min(1, r w_max / (|v| + |omega| b/2)), in (0, 1]; exactly 1 inside the limit.
    #[inline(always)]
    pub fn scale(&self, u: V2<R>) -> R {
        let need = u[0].abs() + u[1].abs() * self.half_wheelbase;
        R::select(need.gt(self.rim_speed), self.rim_speed / need, R::one())
    }

    /// The input to apply and the lanes whose integrators are held at this sample. `short`
    /// says the law already delivers less than it asks for (the follower's damped inverse
    /// is engaged). Inside the limit and not short: (u, false), u untouched.
    #[inline(always)]
    pub fn apply(&self, u: V2<R>, short: R::Mask) -> (V2<R>, R::Mask) {
        let s = self.scale(u);
        let over = s.lt(R::one());
        let u = if self.bound { select2(over, u * s, u) } else { u };
        let held = if self.anti_windup { over | short } else { R::Mask::splat(false) };
        (u, held)
    }
}

/// Applies an optional limit: the paper's law has none (u untouched, integrators advance).
#[inline(always)]
fn limited<R: Real>(limit: &Option<InputLimit<R>>, u: V2<R>, short: R::Mask) -> (V2<R>, R::Mask) {
    match limit {
        None => (u, R::Mask::splat(false)),
        Some(limit) => limit.apply(u, short),
    }
}

/// A builder method of a controller: `$name(self, $field)` is the same controller with
/// `$field` set (the law variants of docs/robustness.md are switched on this way).
macro_rules! with {
    ($(#[doc = $doc:literal])* $name:ident, $field:ident: $ty:ty) => {
        $(#[doc = $doc])*
        pub fn $name(mut self, $field: $ty) -> Self {
            self.$field = $field;
            self
        }
    };
}

/// What a controller computed at one sample (nu is nu_k, the value used at k). (Its shape is
/// that of [`Gains`]: 2-vectors per channel, which is all the two share.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStep<R = f64> {
    pub e: V2<R>,
    pub sigma: V2<R>,
    pub nu: V2<R>,
    /// u_k = (v [m/s], omega [rad/s]), held over [t_k, t_k+1)
    pub u: V2<R>,
}

/// The leader's law (eq. 32): u_L = -A_l(theta_L)^-1 w, on e_L = chi_L - chi*; with
/// feed-forward, u_L += A_l^-1 chi*'(t_k) (the paper does not feed the reference velocity
/// forward: it is part of the disturbance its integrators absorb).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeaderController<R = f64> {
    pub surface: SlidingSurface<R>,
    /// front-point distance l [m]
    pub l: R,
    /// the wheels' limit of the "limit", "anti-windup" and "robust" laws (None: the paper's)
    pub limit: Option<InputLimit<R>>,
    /// add A_l^-1 chi*' to u
    pub feedforward: bool,
}

impl<R: Real> LeaderController<R> {
    pub fn new(surface: SlidingSurface<R>, l: R) -> Self {
        LeaderController { surface, l, limit: None, feedforward: false }
    }

    with!(
        /// The same controller with an input limit (docs/robustness.md).
        with_limit, limit: Option<InputLimit<R>>
    );
    with!(
        /// The same controller with the reference velocity fed forward, or not.
        with_feedforward, feedforward: bool
    );

    /// One sample: from the measured pose (its heading's sin/cos at hand), chi*(t_k) [m] and
    /// chi*'(t_k) [m/s] to u_k; the integrators then advance by `ts` [s].
    #[inline(always)]
    pub fn step(
        &mut self,
        measured: Pose<R>,
        heading: Heading<R>,
        chi_star: V2<R>,
        chi_star_rate: V2<R>,
        ts: R,
    ) -> ControlStep<R> {
        self.step_shielded(measured, heading, chi_star, chi_star_rate, ts, Unshielded)
    }

    /// [`Self::step`] with the law's command passed through `shield` (the safety filter,
    /// crate::model::safety) before the integrators advance: `shield` returns the command
    /// to apply and the lanes where it changed it, whose integrators are then held as under
    /// the wheels' limit (conditional integration, docs/safety.md).
    #[inline(always)]
    pub fn step_shielded(
        &mut self,
        measured: Pose<R>,
        heading: Heading<R>,
        chi_star: V2<R>,
        chi_star_rate: V2<R>,
        ts: R,
        shield: impl Shield<R>,
    ) -> ControlStep<R> {
        let e = front_point(measured, self.l, heading) - chi_star;
        let sigma = self.surface.sigma(e);
        let nu = self.surface.nu;
        let w = self.surface.virtual_input(sigma);
        let mut u = -a_l_inv_times(self.l, heading, w);
        if self.feedforward {
            u += a_l_inv_times(self.l, heading, chi_star_rate);
        }
        let (u, held) = limited(&self.limit, u, R::Mask::splat(false));
        let (u, shielded) = shield.apply(u);
        self.surface.advance(e, sigma, w, ts, held | shielded, None);
        ControlStep { e, sigma, nu, u }
    }
}

/// The follower's step also reports what the singularity policy saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerStep<R: Real = f64> {
    pub control: ControlStep<R>,
    /// det B at this sample
    pub det_b: R,
    /// lanes where the damped inverse replaced B^-1 (|det B| < threshold)
    pub singular: R::Mask,
}

/// The follower's law (eq. 23): u_F = B(alpha, d)^-1 w, on e = (d - d*, wrap(alpha -
/// alpha*)), with B^-1 under the singularity policy; with feed-forward, w += A(phi, d) u_L
/// (the leader's input of the same sample, communicated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerController<R = f64> {
    pub surface: SlidingSurface<R>,
    /// front-point distance l [m]
    pub l: R,
    /// desired distance d* [m]
    pub d_star: R,
    /// desired heading angle alpha* [rad]
    pub alpha_star: R,
    /// |det B| threshold of the singularity policy, in (0, 1)
    pub singular_threshold: R,
    /// the wheels' limit of the "limit", "anti-windup" and "robust" laws (None: the paper's)
    pub limit: Option<InputLimit<R>>,
    /// the reference governor of the "governor" and "robust" laws (None: the paper's)
    pub governor: Option<Governor<R>>,
    /// inside the singularity band, deliver the producible part of the virtual input in
    /// full (crate::model::crossing; the "crossing" and "robust" laws)
    pub crossing: bool,
    /// add A(phi, d) u_L to w
    pub feedforward: bool,
}

impl<R: Real> FollowerController<R> {
    pub fn new(surface: SlidingSurface<R>, l: R, d_star: R, alpha_star: R, singular_threshold: R) -> Self {
        FollowerController {
            surface,
            l,
            d_star,
            alpha_star,
            singular_threshold,
            limit: None,
            governor: None,
            crossing: false,
            feedforward: false,
        }
    }

    with!(
        /// The same controller with the crossing strategy on or off (docs/robustness.md).
        with_crossing, crossing: bool
    );
    with!(
        /// The same controller with a reference governor (docs/robustness.md).
        with_governor, governor: Option<Governor<R>>
    );
    with!(
        /// The same controller with an input limit (docs/robustness.md).
        with_limit, limit: Option<InputLimit<R>>
    );
    with!(
        /// The same controller with the leader's input fed forward, or not.
        with_feedforward, feedforward: bool
    );

    /// The formation error e_eta = (d - d*, wrap(alpha - alpha*)).
    #[inline(always)]
    pub fn error(&self, rel: RelativeState<R>) -> V2<R> {
        V2::new(rel.d - self.d_star, wrap_angle(rel.alpha - self.alpha_star))
    }

    /// One sample: from the measured (d, alpha) (and, with feed-forward, A(phi, d) u_L: the
    /// leader's input of this sample seen through eq. 13) to u_k; the integrators then
    /// advance by `ts` [s].
    #[inline(always)]
    pub fn step(&mut self, rel: RelativeState<R>, leader_term: V2<R>, ts: R) -> FollowerStep<R> {
        self.step_shielded(rel, leader_term, ts, Unshielded)
    }

    /// [`Self::step`] with the law's command passed through `shield`, as
    /// [`LeaderController::step_shielded`].
    #[inline(always)]
    pub fn step_shielded(
        &mut self,
        rel: RelativeState<R>,
        leader_term: V2<R>,
        ts: R,
        shield: impl Shield<R>,
    ) -> FollowerStep<R> {
        // e against the governed target; in Direct mode the paper's error, as the paper computes it
        let e = match self.governor.as_mut().map(|g| g.target(rel)) {
            Some(t) => {
                let direct = t.mode.eq_lanes(R::splat(DIRECT));
                select2(direct, self.error(rel), V2::new(rel.d - t.d, wrap_angle(rel.alpha - t.alpha)))
            }
            None => self.error(rel),
        };
        let sigma = self.surface.sigma(e);
        let nu = self.surface.nu;
        let inv = damped_b_inverse(rel.sin_alpha, rel.cos_alpha, rel.d, self.l, self.singular_threshold);
        let w = self.surface.virtual_input(sigma);
        let delivered = if self.feedforward { w + leader_term } else { w };
        let mut u = mul(inv.matrix, delivered);
        let crossing = if self.crossing { inv.engaged } else { R::Mask::splat(false) };
        if crossing.any() {
            let extra = range_term(rel, self.l, inv.det_b, self.singular_threshold, delivered);
            u = select2(crossing, u + extra, u);
        }
        // anti-windup in the band: without the crossing term the law delivers only kappa w,
        // so the integrators are held as under the wheels' limit; with it, the producible
        // part of w is delivered whole, so z and nu advance by that part of their step
        let (u, held) = limited(&self.limit, u, inv.engaged & !crossing);
        let (u, shielded) = shield.apply(u);
        let held = held | shielded;
        let anti_windup = self.limit.is_some_and(|limit| limit.anti_windup);
        let projected = (anti_windup && crossing.any()).then(|| (crossing & !held, producible_projection(rel, self.l)));
        self.surface.advance(e, sigma, w, ts, held, projected);
        FollowerStep { control: ControlStep { e, sigma, nu, u }, det_b: inv.det_b, singular: inv.engaged }
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use crate::model::kinematics::Vec2;
    use crate::model::plant::{StageScratch, advance_unicycles};

    fn gains() -> Gains {
        Gains::paper(Vec2::new(2.0, 3.0), Vec2::new(2.0, 3.0), Vec2::new(0.01, 0.02))
    }

    fn surface() -> SlidingSurface {
        SlidingSurface::new(ControllerKind::Paper, gains())
    }

    #[test]
    fn surface_follows_the_sample_order() {
        let mut s = surface();
        let ts = 0.005;
        let e0 = Vec2::new(0.1, -0.2);
        let sigma0 = s.sigma(e0);
        assert_eq!(sigma0, e0); // z_0 = 0
        let w0 = s.virtual_input(sigma0);
        assert_eq!(w0, gains().lambda.component_mul(&e0)); // nu_0 = 0
        s.advance(e0, sigma0, w0, ts, false, None);
        assert_eq!(s.z, ts * e0);
        assert_eq!(s.nu, Vec2::new(ts * 0.01, -ts * 0.02));
        assert_eq!(s.sigma(Vec2::zeros()), gains().beta.component_mul(&(ts * e0)));
    }

    #[test]
    fn leader_law_drives_front_point_along_minus_lambda_sigma() {
        // chi' = A_l u = -(Lambda sigma + nu): the closed-loop front-point velocity (eq. 4, 32).
        let mut c = LeaderController::new(surface(), 0.11);
        let pose = Pose::new(0.3, -0.4, 2.2);
        let h = Heading::of(pose.theta);
        let step = c.step(pose, h, Vec2::new(0.5, 0.0), Vec2::zeros(), 0.005);
        let chi_dot = mul(crate::model::kinematics::a_l(0.11, h), step.u);
        let expected = -(gains().lambda.component_mul(&step.sigma));
        assert!((chi_dot - expected).norm() < 1e-14);
        // with feed-forward the front point also moves with the reference: chi' = -w + chi*'
        let mut f = LeaderController::new(surface(), 0.11).with_feedforward(true);
        let rate = Vec2::new(-0.03, 0.1);
        let step = f.step(pose, h, Vec2::new(0.5, 0.0), rate, 0.005);
        let chi_dot = mul(crate::model::kinematics::a_l(0.11, h), step.u);
        assert!((chi_dot - (expected + rate)).norm() < 1e-14);
    }

    #[test]
    fn follower_law_makes_b_u_equal_the_virtual_input() {
        let mut c = FollowerController::new(surface(), 0.11, 0.3, std::f64::consts::FRAC_PI_2, 0.05);
        let rel = RelativeState::new(0.45, 0.7);
        let step = c.step(rel, Vec2::zeros(), 0.005);
        assert!(!step.singular);
        let b = crate::model::relative_state::b_matrix(rel.sin_alpha, rel.cos_alpha, rel.d, 0.11);
        let v = gains().lambda.component_mul(&step.control.sigma);
        assert!((b * step.control.u - v).norm() < 1e-13);
        // feed-forward: B u = w + A u_L
        let mut f =
            FollowerController::new(surface(), 0.11, 0.3, std::f64::consts::FRAC_PI_2, 0.05).with_feedforward(true);
        let leader_term = Vec2::new(0.05, -0.2);
        let step = f.step(rel, leader_term, 0.005);
        assert!((b * step.control.u - (v + leader_term)).norm() < 1e-13);
    }

    #[test]
    fn every_family_computes_its_formula() {
        let e = Vec2::new(0.04, -0.3);
        let g = Gains {
            k1: Vec2::new(1.5, 0.5),
            k2: Vec2::new(0.2, 0.4),
            k: Vec2::new(2.0, 3.0),
            k_sw: Vec2::new(0.1, 0.2),
            boundary_layer: Vec2::new(0.05, 0.1),
            ..gains()
        };
        let mut st = SlidingSurface::new(ControllerKind::SuperTwisting, g);
        st.nu = Vec2::new(0.01, -0.02);
        let w = st.virtual_input(st.sigma(e));
        assert_eq!(w, Vec2::new(1.5 * 0.04f64.sqrt() + 0.01, -(0.5 * 0.3f64.sqrt()) - 0.02));
        st.advance(e, e, w, 0.01, false, None);
        assert_eq!((st.z, st.nu), (Vec2::zeros(), Vec2::new(0.01 + 0.01 * 0.2, -0.02 - 0.01 * 0.4)));
        let fo = SlidingSurface::new(ControllerKind::FirstOrderSmc, g);
        assert_eq!(fo.virtual_input(e), Vec2::new(2.0 * 0.04 + 0.1 * (0.04 / 0.05), 3.0 * -0.3 - 0.2));
        let p = SlidingSurface::new(ControllerKind::Proportional, g);
        assert_eq!(p.virtual_input(e), Vec2::new(2.0 * 0.04, 3.0 * -0.3));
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
        let mut s = surface();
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
        s.advance(e, sigma, w, ts, true, None);
        assert_eq!(s.z[0], before.z[0]);
        assert_eq!(s.z[1], before.z[1] + ts * e[1]);
        // nu_i moves by M sign(sigma_i): channel 0 would grow |w_0| (held), channel 1's
        // sigma < 0 pushes nu down, w_1 < 0: also growing |w_1| (held)
        assert_eq!(s.nu, before.nu);
        // a sigma of the other sign than w: nu unwinds
        let mut t = surface();
        t.nu = Vec2::new(1.0, 0.0);
        let e = Vec2::new(-0.01, 0.0); // sigma_0 = -0.01, w_0 = 2 * -0.01 + 1 > 0
        let sigma = t.sigma(e);
        let w = t.virtual_input(sigma);
        t.advance(e, sigma, w, ts, true, None);
        assert_eq!(t.nu[0], 1.0 - ts * 0.01);
        assert_eq!(t.z[0], ts * e[0]);
    }

    #[test]
    fn variants_with_nothing_active_are_the_paper_law_bit_for_bit() {
        let (l, d_star, a_star) = (0.11, 0.3, std::f64::consts::FRAC_PI_2);
        let mut paper = FollowerController::new(surface(), l, d_star, a_star, 0.05);
        let mut robust = FollowerController::new(surface(), l, d_star, a_star, 0.05)
            .with_limit(Some(limit(true, true)))
            .with_governor(Some(Governor::new(l, d_star, a_star, 0.05, 1.0)))
            .with_crossing(true);
        let mut leader_paper = LeaderController::new(surface(), l);
        let mut leader_robust = LeaderController::new(surface(), l).with_limit(Some(limit(true, true)));
        // a slow walk near the formation: inside the limit, |det B| > 0.3, no detour
        for k in 0..2000 {
            let t = k as f64 * 0.005;
            let rel = RelativeState::new(0.3 + 0.02 * (1.3 * t).sin(), a_star + 0.05 * (2.0 * t).sin());
            let (a, b) = (paper.step(rel, Vec2::zeros(), 0.005), robust.step(rel, Vec2::zeros(), 0.005));
            assert!(!a.singular && limit(true, true).scale(a.control.u) == 1.0);
            assert_eq!(a, b, "sample {k}");
            // the leader a few cm off its reference circle
            let chi = Vec2::new(0.5 * (0.2 * t).cos(), 0.5 * (0.2 * t).sin());
            let theta = 0.2 * t + a_star + 0.1 * t.sin();
            let pose = Pose::new(chi[0] - l * theta.cos() + 0.02 * t.sin(), chi[1] - l * theta.sin(), theta);
            let h = Heading::of(theta);
            let (a, b) = (
                leader_paper.step(pose, h, chi, Vec2::zeros(), 0.005),
                leader_robust.step(pose, h, chi, Vec2::zeros(), 0.005),
            );
            assert!(limit(true, true).scale(a.u) == 1.0);
            assert_eq!(a, b, "leader, sample {k}");
        }
        assert_eq!(paper.surface, robust.surface);
    }

    /// A leader 25 m from its reference on a unicycle whose wheels give at most r w_max:
    /// (the largest |z| over the run, whether it ends within 0.02 m of its reference, and the
    /// last time its error was over 0.01 m [s]).
    fn far_start(limit: Option<InputLimit>) -> (f64, bool, f64) {
        let gains = Gains::paper(Vec2::new(4.0, 3.0), Vec2::new(4.0, 3.0), Vec2::new(0.01, 0.01));
        let mut c = LeaderController::new(SlidingSurface::new(ControllerKind::Paper, gains), 0.11).with_limit(limit);
        let mut pose = Pose::new(20.0, -15.0, 0.0);
        let wheels = self::limit(true, false);
        let ts = 0.005;
        let (mut z_max, mut last_out) = (0.0f64, 0.0);
        for k in 0..24_000 {
            let t = k as f64 * ts;
            let chi_star = Vec2::new(0.5 * (0.2 * t).cos(), 0.5 * (0.2 * t).sin());
            let step = c.step(pose, Heading::of(pose.theta), chi_star, Vec2::zeros(), ts);
            // the robot cannot go faster than its wheels, whatever the law asks
            let u = step.u * wheels.scale(step.u);
            let mut one = [pose];
            advance_unicycles(&mut one, &[u], ts, 1, &mut [Heading::of(pose.theta)], &mut StageScratch::default());
            pose = one[0];
            z_max = z_max.max(c.surface.z.norm());
            if step.e.norm() > 0.01 {
                last_out = t;
            }
        }
        let e_final = front_point(pose, 0.11, Heading::of(pose.theta))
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
