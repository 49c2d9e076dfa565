//! The safety filter (docs/safety.md): a robot's command from its law is replaced by the
//! closest one that keeps a control-barrier-function condition on its distance to every
//! other robot, within the wheels' limit.
//!
//! For robots i and j with axle midpoints p_i, p_j (the points the bodies are centred on),
//! the barrier is h_ij = |p_i - p_j|^2 - D^2, D = 2 body_radius + margin. A unicycle moves
//! its axle midpoint along its heading e_i = (cos theta_i, sin theta_i) only, p_i' = v_i e_i,
//! so h_ij' = 2 (p_i - p_j) . (v_i e_i - v_j e_j): the turn rate omega does not enter it.
//! Each robot takes its half of the condition h_ij' >= -gamma h_ij, whatever the other does
//! (the responsibility is split, so no command is communicated):
//!
//! ```text
//! a_ij v_i >= b_ij,   a_ij = 2 (p_i - p_j) . e_i,   b_ij = -gamma h_ij / 2.
//! ```
//!
//! Every constraint bounds v_i alone: from below where a_ij > 0 (moving along e_i opens the
//! gap), from above where a_ij < 0. Their intersection with the wheels' limit |v| <=
//! r w_max - |omega| b/2 is an interval [lo, hi], and the least-squares closest command (in
//! (v, omega), any weights: omega is not constrained) is v = clamp(v_law, lo, hi) with the
//! law's omega: a closed form for any number of neighbours, no solver, no allocation. (The
//! wheels' limit bounds only a command the filter changes: a law's own command over the
//! limit, which the filter does not need to change, is the law's to bound.) Where
//! the interval is empty (a robot already inside D cannot back out within the limit) the
//! fallback is to brake, v = 0, keeping omega: with every h_ij >= 0 braking meets every
//! constraint (b_ij <= 0), so the fallback only ever happens inside the margin.
//!
//! With no constraint active the law's command passes through untouched, bit for bit.

use crate::lane::{Mask, Real};
use crate::model::kinematics::{Heading, Pose, V2};

/// One robot's safety filter, one set of parameters per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyFilter<R = f64> {
    /// D^2 = (2 body_radius + margin)^2 [m^2]
    pub distance_sq: R,
    /// gamma / 2 [1/s]: each robot's half of the decay rate of h
    pub half_gamma: R,
    /// r w_max, the largest rim speed a wheel is asked for [m/s]
    pub rim_speed: R,
    /// b / 2 [m]
    pub half_wheelbase: R,
}

/// The filtered command and what the filter did, per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered<R: Real> {
    pub u: V2<R>,
    /// lanes where the command differs from the law's
    pub active: R::Mask,
    /// lanes where no command met every constraint within the limit: the robot brakes
    pub infeasible: R::Mask,
}

impl<R: Real> SafetyFilter<R> {
    /// Robot `own`'s command `u` from its law (at its measured pose and heading), against
    /// the measured poses of every robot (`others`; index `skip` is the robot itself).
    #[inline(always)]
    pub fn filter(
        &self,
        own: Pose<R>,
        heading: Heading<R>,
        u: V2<R>,
        others: impl IntoIterator<Item = Pose<R>>,
        skip: usize,
    ) -> Filtered<R> {
        let infinity = R::splat(f64::INFINITY);
        let (mut lo, mut hi) = (-infinity, infinity);
        let mut stuck = R::Mask::splat(false);
        for (j, other) in others.into_iter().enumerate() {
            if j == skip {
                continue;
            }
            let (dx, dy) = (own.x - other.x, own.y - other.y);
            let h = dx * dx + dy * dy - self.distance_sq;
            let a = (dx * heading.cos + dy * heading.sin) * R::splat(2.0);
            let b = -(self.half_gamma * h);
            let bound = b / a;
            lo = R::select(a.gt(R::zero()), lo.max(bound), lo);
            hi = R::select(a.lt(R::zero()), hi.min(bound), hi);
            // moving along e_i cannot change the gap: a constraint only inside the margin
            stuck = stuck | (a.eq_lanes(R::zero()) & b.gt(R::zero()));
        }
        // within the constraints already: the law's command, untouched (even over the limit:
        // bounding it is the law's business, docs/robustness.md)
        let inside = u[0].ge(lo) & u[0].le(hi) & !stuck;
        let reach = (self.rim_speed - u[1].abs() * self.half_wheelbase).max(R::zero());
        let (lo, hi) = (lo.max(-reach), hi.min(reach));
        let infeasible = !inside & (stuck | lo.gt(hi));
        let v = R::select(inside, u[0], R::select(infeasible, R::zero(), u[0].clamp(lo, hi)));
        Filtered { u: V2::new(v, u[1]), active: !inside, infeasible }
    }

    /// Whether the barrier condition of robot `own` against robot `other` holds for the
    /// command `u` (for tests): a_ij v >= b_ij, to a relative `tolerance`.
    pub fn holds(&self, own: Pose<R>, heading: Heading<R>, u: V2<R>, other: Pose<R>, tolerance: f64) -> R::Mask {
        let (dx, dy) = (own.x - other.x, own.y - other.y);
        let h = dx * dx + dy * dy - self.distance_sq;
        let lhs = (dx * heading.cos + dy * heading.sin) * R::splat(2.0) * u[0];
        let rhs = -(self.half_gamma * h);
        (lhs - rhs).ge(-(rhs.abs() + lhs.abs() + R::one()) * R::splat(tolerance))
    }
}

/// What a robot's filter did at a sample: (changed the command, braked), per lane.
pub type SafetyFlags<R> = (<R as Real>::Mask, <R as Real>::Mask);

/// The shield a controller's `step_shielded` takes (crate::model::controllers): the law's
/// command through `filter` (none: untouched) for robot `own` against `others` (`skip` is
/// the robot itself among them, if it is there), the lanes it changed, and in `flags` what
/// it did.
#[inline(always)]
pub fn shield<'a, R: Real>(
    filter: Option<SafetyFilter<R>>,
    own: Pose<R>,
    heading: Heading<R>,
    others: impl IntoIterator<Item = Pose<R>> + 'a,
    skip: usize,
    flags: &'a mut SafetyFlags<R>,
) -> impl FnOnce(V2<R>) -> (V2<R>, R::Mask) + 'a {
    move |u| match filter {
        None => (u, R::Mask::splat(false)),
        Some(f) => {
            let out = f.filter(own, heading, u, others, skip);
            *flags = (out.active, out.infeasible);
            (out.u, out.active)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> SafetyFilter {
        SafetyFilter { distance_sq: 0.25 * 0.25, half_gamma: 1.0, rim_speed: 1.5, half_wheelbase: 0.1 }
    }

    fn at(x: f64, y: f64, theta: f64) -> (Pose, Heading) {
        (Pose::new(x, y, theta), Heading::of(theta))
    }

    #[test]
    fn far_apart_the_command_is_the_laws() {
        let (own, heading) = at(0.0, 0.0, 0.0);
        let u = V2::new(0.7, -0.3);
        let out = filter().filter(own, heading, u, [own, Pose::new(3.0, 0.1, 1.0)], 0);
        assert_eq!(out.u, u);
        assert!(!out.active && !out.infeasible);
    }

    #[test]
    fn heading_at_a_neighbour_it_slows_to_the_barrier() {
        // 0.3 m away, heading at it: a = -0.6, h = 0.0275, v <= -b / -a = 0.0458
        let (own, heading) = at(0.0, 0.0, 0.0);
        let out = filter().filter(own, heading, V2::new(1.0, 0.2), [own, Pose::new(0.3, 0.0, 0.0)], 0);
        let h: f64 = 0.3 * 0.3 - 0.0625;
        assert!((out.u[0] - h / 0.6).abs() < 1e-15, "{}", out.u[0]);
        assert_eq!(out.u[1], 0.2);
        assert!(out.active && !out.infeasible);
        assert!(filter().holds(own, heading, out.u, Pose::new(0.3, 0.0, 0.0), 1e-12));
        // backing away is left alone
        let back = filter().filter(own, heading, V2::new(-0.4, 0.0), [own, Pose::new(0.3, 0.0, 0.0)], 0);
        assert_eq!(back.u[0], -0.4);
        assert!(!back.active);
    }

    #[test]
    fn squeezed_inside_the_margin_it_brakes() {
        // inside D between two robots ahead and behind: no v meets both
        let (own, heading) = at(0.0, 0.0, 0.0);
        let others = [own, Pose::new(0.2, 0.0, 0.0), Pose::new(-0.2, 0.0, 0.0)];
        let out = filter().filter(own, heading, V2::new(0.5, 0.1), others, 0);
        assert!(out.infeasible && out.active);
        assert_eq!(out.u, V2::new(0.0, 0.1));
    }
}
