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
//! The closest command alone has standing equilibria: a robot whose target lies beyond a
//! neighbour points at it and waits at the margin for ever (v clamped to 0, the law's omega
//! 0). The deadlock resolution: a robot the filter holds back by cut = v_law - v turns away
//! from the neighbour that sets the bound at `turn` x cut on top of the law's omega (within
//! what the wheels leave at v); omega is not in the barrier, so the condition still holds,
//! and the robot slides round the neighbour. Not while braking: a robot inside the margin
//! keeps the law's omega (turning hard there let the wheels' lag close the gap).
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
    /// the deadlock-resolution turn rate per m/s of speed the filter takes away [1/m]
    pub turn: R,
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
        // which side of the heading the neighbour setting lo (hi) is on: > 0 left
        let (mut side_lo, mut side_hi) = (R::zero(), R::zero());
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
            let side = dx * heading.sin - dy * heading.cos;
            let (raises, lowers) = (a.gt(R::zero()) & bound.gt(lo), a.lt(R::zero()) & bound.lt(hi));
            lo = R::select(raises, bound, lo);
            side_lo = R::select(raises, side, side_lo);
            hi = R::select(lowers, bound, hi);
            side_hi = R::select(lowers, side, side_hi);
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
        let side = R::select(v.lt(u[0]), side_hi, side_lo);
        let omega = R::select(inside | infeasible, u[1], self.turn_away(u[1], u[0] - v, side, v));
        Filtered { u: V2::new(v, omega), active: !inside, infeasible }
    }

    /// The deadlock-resolution turn (docs/safety.md): a robot the filter holds back from
    /// the law's speed by `cut` [m/s] turns away from the neighbour that holds it (`side`
    /// positive: on its left; 0, dead ahead, counts as left) at `turn` x `cut` [rad/s] on top of
    /// the law's `omega`, within what the wheels have left at speed `v`. The barrier does
    /// not depend on omega, so the turn never breaks the condition; it is what stops a
    /// robot whose target lies beyond a neighbour from standing at the margin for ever.
    #[inline(always)]
    fn turn_away(&self, omega: R, cut: R, side: R, v: R) -> R {
        let away = R::select(side.ge(R::zero()), -(self.turn * cut), self.turn * cut);
        // a law already turning faster than the wheels allow is the law's to bound
        let limit = ((self.rim_speed - v.abs()).max(R::zero()) / self.half_wheelbase).max(omega.abs());
        R::select(self.turn.eq_lanes(R::zero()), omega, (omega + away).clamp(-limit, limit))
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

/// What a controller's `step_shielded` passes its law's command through before the
/// integrators advance (crate::model::controllers): the command to apply and the lanes
/// where it differs from the law's, whose integrators are then held.
///
/// A trait rather than a closure so that it inlines into the loop's instruction-set copy
/// (crate::engine::dispatch): a closure is a function of its own, compiled for the
/// baseline target and called from the AVX2 loop (measured: 10% of a paper batch).
pub trait Shield<R: Real> {
    /// `u` as the robot is to apply it, and the lanes where it was changed.
    fn apply(self, u: V2<R>) -> (V2<R>, R::Mask);
}

/// No safety filter: the command as it is, nothing held.
#[derive(Debug, Clone, Copy)]
pub struct Unshielded;

impl<R: Real> Shield<R> for Unshielded {
    #[inline(always)]
    fn apply(self, u: V2<R>) -> (V2<R>, R::Mask) {
        (u, R::Mask::splat(false))
    }
}

/// A robot's safety filter (none: untouched) at one sample, see [`shield`].
pub struct Guard<'a, R: Real, I> {
    filter: Option<SafetyFilter<R>>,
    own: Pose<R>,
    heading: Heading<R>,
    others: I,
    skip: usize,
    flags: &'a mut SafetyFlags<R>,
}

impl<R: Real, I: IntoIterator<Item = Pose<R>>> Shield<R> for Guard<'_, R, I> {
    #[inline(always)]
    fn apply(self, u: V2<R>) -> (V2<R>, R::Mask) {
        match self.filter {
            None => (u, R::Mask::splat(false)),
            Some(f) => {
                let out = f.filter(self.own, self.heading, u, self.others, self.skip);
                *self.flags = (out.active, out.infeasible);
                (out.u, out.active)
            }
        }
    }
}

/// The shield a controller's `step_shielded` takes: the law's command through `filter`
/// (none: untouched) for robot `own` against `others` (`skip` is the robot itself among
/// them, if it is there); `flags` receives what it did.
#[inline(always)]
pub fn shield<R: Real, I: IntoIterator<Item = Pose<R>>>(
    filter: Option<SafetyFilter<R>>,
    own: Pose<R>,
    heading: Heading<R>,
    others: I,
    skip: usize,
    flags: &mut SafetyFlags<R>,
) -> Guard<'_, R, I> {
    Guard { filter, own, heading, others, skip, flags }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> SafetyFilter {
        SafetyFilter { distance_sq: 0.25 * 0.25, half_gamma: 1.0, rim_speed: 1.5, half_wheelbase: 0.1, turn: 0.0 }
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
    fn held_back_it_turns_away_from_the_neighbour() {
        // 0.3 m away, 0.05 m to the left of the heading: the filter cuts v, the turn is to
        // the right at turn x cut on top of the law's omega
        let turning = SafetyFilter { turn: 30.0, ..filter() };
        let (own, heading) = at(0.0, 0.0, 0.0);
        let left = Pose::new(0.3, 0.05, 0.0);
        let out = turning.filter(own, heading, V2::new(0.3, 0.2), [own, left], 0);
        let plain = filter().filter(own, heading, V2::new(0.3, 0.2), [own, left], 0);
        assert_eq!(out.u[0], plain.u[0], "the turn leaves v the closest command's");
        assert!((out.u[1] - (0.2 - 30.0 * (0.3 - out.u[0]))).abs() < 1e-12, "{:?}", out.u);
        assert!(turning.holds(own, heading, out.u, left, 1e-12));
        // mirrored: to the left; dead ahead counts as on the left
        let right = turning.filter(own, heading, V2::new(0.3, -0.2), [own, Pose::new(0.3, -0.05, 0.0)], 0);
        assert!((right.u[1] - (-0.2 + 30.0 * (0.3 - right.u[0]))).abs() < 1e-12);
        let ahead = turning.filter(own, heading, V2::new(0.1, 0.0), [own, Pose::new(0.3, 0.0, 0.0)], 0);
        assert!(ahead.u[1] < 0.0);
        // a large cut turns no faster than the wheels have left: |v| + |omega| b/2 <= r w_max
        let fast = turning.filter(own, heading, V2::new(3.0, 0.0), [own, Pose::new(0.3, 0.0, 0.0)], 0);
        assert!((fast.u[0].abs() + fast.u[1].abs() * 0.1 - 1.5).abs() < 1e-12, "{:?}", fast.u);
        // reversing into a neighbour behind on the left turns the back away from it: left
        let back = turning.filter(own, heading, V2::new(-1.0, 0.0), [own, Pose::new(-0.3, 0.05, 0.0)], 0);
        assert!(back.active && back.u[1] > 0.0, "{:?}", back.u);
    }

    #[test]
    fn braking_inside_the_margin_keeps_the_laws_turn() {
        let turning = SafetyFilter { turn: 30.0, ..filter() };
        let (own, heading) = at(0.0, 0.0, 0.0);
        let others = [own, Pose::new(0.2, 0.0, 0.0), Pose::new(-0.2, 0.0, 0.0)];
        let out = turning.filter(own, heading, V2::new(0.5, 0.1), others, 0);
        assert!(out.infeasible);
        assert_eq!(out.u, V2::new(0.0, 0.1));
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
