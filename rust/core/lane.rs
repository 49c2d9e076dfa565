//! The lane types the model is written against: [`Real`] is one `f64` (one run), four of
//! them, [`F64x4`] (four runs advanced in lock-step), or eight, [`F64x8`] (for 512-bit
//! registers).
//!
//! Every equation of the model is written once, generic over [`Real`], in the spirit of
//! simba's `SimdRealField`: arithmetic, comparisons that give a [`Mask`], `select` instead of
//! a branch on a lane's value. The four-lane type does, lane by lane, exactly the IEEE
//! operations the one-lane type does, so a run computed in a lane is bit-identical to the
//! same run computed alone. Only correctly rounded operations appear here (+, -, *, /,
//! sqrt, comparisons, min/max, abs): no fused multiply-add and no library transcendental
//! (those differ between CPUs and builds); sin, cos, atan2 and ln are polynomials in
//! `rust/core/math.rs`, written against this trait too (this module depends on nothing of
//! the crate).

use std::fmt::Debug;
use std::ops::{Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign};

use num_traits::{One, Zero};

/// The most lanes of any [`Real`] (sizes of per-lane scratch arrays).
pub const MAX_LANES: usize = 8;

/// A lane-wise boolean: `bool` for one lane, [`M64x4`] for four, [`M64x8`] for eight.
pub trait Mask:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + BitXor<Output = Self>
    + Not<Output = Self>
{
    /// Every lane `b`.
    fn splat(b: bool) -> Self;
    /// Lane j is `f(j)`.
    fn from_lanes(f: impl FnMut(usize) -> bool) -> Self;
    /// Lane j.
    fn lane(self, j: usize) -> bool;
    /// Whether some lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
}

/// A real number per lane. `f64` is the one-lane instance, [`F64x4`] and [`F64x8`] the
/// four- and eight-lane ones.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Zero
    + One
{
    /// The lane-wise boolean of comparisons.
    type Mask: Mask;
    /// The number of lanes.
    const LANES: usize;

    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Lane j is `f(j)`.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane j.
    fn lane(self, j: usize) -> f64;

    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn gt(self, other: Self) -> Self::Mask;
    fn ge(self, other: Self) -> Self::Mask;
    fn eq_lanes(self, other: Self) -> Self::Mask;
    /// NaN lanes.
    fn is_nan(self) -> Self::Mask;
    /// Lanes that are neither NaN nor infinite.
    fn is_finite(self) -> Self::Mask;
    /// Lanes whose sign bit is set (-0.0 included).
    fn is_sign_negative(self) -> Self::Mask;
    /// Lanes where the bit pattern has a bit of `bits` set (`to_bits() & bits != 0`).
    fn has_bits(self, bits: u64) -> Self::Mask;

    /// Lane j is `yes`'s where `mask` is set, else `no`'s.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;

    fn abs(self) -> Self;
    /// The correctly rounded square root.
    fn sqrt(self) -> Self;
    /// The smaller per lane; a NaN operand gives the other one, equal operands (+0 and -0)
    /// give `self` (`f64::min` leaves that choice open, so it is not used).
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        Self::select(other.lt(self) | self.is_nan(), other, self)
    }

    /// The larger per lane; a NaN operand gives the other one, equal operands give `self`.
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Self::select(self.lt(other) | self.is_nan(), other, self)
    }

    /// `f64::clamp` per lane: `lo` below, `hi` above, NaN stays NaN.
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        Self::select(self.lt(lo), lo, Self::select(self.gt(hi), hi, self))
    }

    /// Lane j of `self` where `mask` is set, else 0.
    #[inline(always)]
    fn keep(self, mask: Self::Mask) -> Self {
        Self::select(mask, self, Self::zero())
    }
}

impl Mask for bool {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> bool) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _j: usize) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _j: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn eq_lanes(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn is_sign_negative(self) -> bool {
        f64::is_sign_negative(self)
    }
    #[inline(always)]
    fn has_bits(self, bits: u64) -> bool {
        self.to_bits() & bits != 0
    }
    #[inline(always)]
    fn select(mask: bool, yes: Self, no: Self) -> Self {
        if mask { yes } else { no }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

#[inline(always)]
fn bits(b: bool) -> u64 {
    if b { u64::MAX } else { 0 }
}

/// An N-lane type: N f64 lanes ($F) and their masks ($M); every operation is the f64
/// operation lane by lane (the compiler maps the loops to SSE2, AVX or AVX-512 registers,
/// whichever the dispatched kernel was built for: [`crate::engine::dispatch`]).
macro_rules! lanes {
    ($F:ident, $M:ident, $N:literal, $align:literal, $what:literal) => {
        #[doc = concat!($what, " f64 lanes; every operation is the f64 operation lane by lane.")]
        #[derive(Clone, Copy, Debug, PartialEq, Default)]
        #[repr(C, align($align))]
        pub struct $F(pub [f64; $N]);

        #[doc = concat!($what, " lane-wise booleans, all ones or all zeros per lane (the form SIMD compares produce).")]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
        #[repr(C, align($align))]
        pub struct $M(pub [u64; $N]);

        lanes!(@binary $F, Add, add, AddAssign, add_assign, +);
        lanes!(@binary $F, Sub, sub, SubAssign, sub_assign, -);
        lanes!(@binary $F, Mul, mul, MulAssign, mul_assign, *);
        lanes!(@binary $F, Div, div, DivAssign, div_assign, /);
        lanes!(@mask $M, BitAnd, bitand, &);
        lanes!(@mask $M, BitOr, bitor, |);
        lanes!(@mask $M, BitXor, bitxor, ^);

        impl Neg for $F {
            type Output = $F;
            #[inline(always)]
            fn neg(self) -> $F {
                $F(self.0.map(|a| -a))
            }
        }

        impl Zero for $F {
            #[inline(always)]
            fn zero() -> Self {
                $F([0.0; $N])
            }
            fn is_zero(&self) -> bool {
                self.0.iter().all(|a| *a == 0.0)
            }
        }

        impl One for $F {
            #[inline(always)]
            fn one() -> Self {
                $F([1.0; $N])
            }
        }

        impl Not for $M {
            type Output = $M;
            #[inline(always)]
            fn not(self) -> $M {
                $M(self.0.map(|a| !a))
            }
        }

        impl Mask for $M {
            #[inline(always)]
            fn splat(b: bool) -> Self {
                $M([bits(b); $N])
            }
            #[inline(always)]
            fn from_lanes(mut f: impl FnMut(usize) -> bool) -> Self {
                $M(std::array::from_fn(|j| bits(f(j))))
            }
            #[inline(always)]
            fn lane(self, j: usize) -> bool {
                self.0[j] != 0
            }
            #[inline(always)]
            fn any(self) -> bool {
                self.0.iter().fold(0, |a, b| a | b) != 0
            }
            #[inline(always)]
            fn all(self) -> bool {
                self.0.iter().fold(u64::MAX, |a, b| a & b) != 0
            }
        }

        impl Real for $F {
            type Mask = $M;
            const LANES: usize = $N;

            #[inline(always)]
            fn splat(x: f64) -> Self {
                $F([x; $N])
            }
            #[inline(always)]
            fn from_lanes(f: impl FnMut(usize) -> f64) -> Self {
                $F(std::array::from_fn(f))
            }
            #[inline(always)]
            fn lane(self, j: usize) -> f64 {
                self.0[j]
            }
            lanes!(@compare $M, lt, <);
            lanes!(@compare $M, le, <=);
            lanes!(@compare $M, gt, >);
            lanes!(@compare $M, ge, >=);
            lanes!(@compare $M, eq_lanes, ==);
            #[inline(always)]
            fn is_nan(self) -> $M {
                $M(self.0.map(|a| bits(a.is_nan())))
            }
            #[inline(always)]
            fn is_finite(self) -> $M {
                $M(self.0.map(|a| bits(a.is_finite())))
            }
            #[inline(always)]
            fn is_sign_negative(self) -> $M {
                $M(self.0.map(|a| bits(a.is_sign_negative())))
            }
            #[inline(always)]
            fn has_bits(self, mask: u64) -> $M {
                $M(self.0.map(|a| bits(a.to_bits() & mask != 0)))
            }
            #[inline(always)]
            fn select(mask: $M, yes: Self, no: Self) -> Self {
                // a mask lane is all ones or all zeros, so its sign bit decides (one blend)
                let (m, y, n) = (mask.0, yes.0, no.0);
                $F(std::array::from_fn(|j| if (m[j] as i64) < 0 { y[j] } else { n[j] }))
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $F(self.0.map(f64::abs))
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $F(self.0.map(f64::sqrt))
            }
        }
    };
    (@binary $F:ident, $Trait:ident, $method:ident, $TraitAssign:ident, $method_assign:ident, $op:tt) => {
        impl $Trait for $F {
            type Output = $F;
            #[inline(always)]
            fn $method(self, o: $F) -> $F {
                let (a, b) = (self.0, o.0);
                $F(std::array::from_fn(|j| a[j] $op b[j]))
            }
        }
        impl $TraitAssign for $F {
            #[inline(always)]
            fn $method_assign(&mut self, o: $F) {
                *self = *self $op o;
            }
        }
    };
    (@mask $M:ident, $Trait:ident, $method:ident, $op:tt) => {
        impl $Trait for $M {
            type Output = $M;
            #[inline(always)]
            fn $method(self, o: $M) -> $M {
                let (a, b) = (self.0, o.0);
                $M(std::array::from_fn(|j| a[j] $op b[j]))
            }
        }
    };
    (@compare $M:ident, $method:ident, $op:tt) => {
        #[inline(always)]
        fn $method(self, o: Self) -> $M {
            let (a, b) = (self.0, o.0);
            $M(std::array::from_fn(|j| bits(a[j] $op b[j])))
        }
    };
}

lanes!(F64x4, M64x4, 4, 32, "Four");
lanes!(F64x8, M64x8, 8, 64, "Eight");

#[cfg(test)]
mod tests {
    use super::*;

    /// The same bits, or both NaN (Rust leaves a NaN's payload unspecified).
    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn four_lanes_are_four_scalars() {
        let a = F64x4([1.5, -0.0, f64::NAN, 3.0]);
        let b = F64x4([0.5, 0.0, 2.0, f64::INFINITY]);
        for j in 0..4 {
            let (x, y) = (a.0[j], b.0[j]);
            assert!(same((a + b).0[j], x + y));
            assert!(same((a * b).0[j], x * y));
            assert!(same((a / b).0[j], x / y));
            assert!(same(a.min(b).0[j], Real::min(x, y)));
            assert!(same(a.max(b).0[j], Real::max(x, y)));
            if !(x == 0.0 && y == 0.0) {
                assert!(same(Real::max(x, y), x.max(y)) && same(Real::min(x, y), x.min(y)));
            }
            assert_eq!(a.lt(b).lane(j), x < y);
            assert_eq!(a.is_sign_negative().lane(j), x.is_sign_negative());
            assert!(same(a.clamp(F64x4::splat(0.0), F64x4::splat(2.0)).0[j], Real::clamp(x, 0.0, 2.0)));
        }
        let m = M64x4::from_lanes(|j| j % 2 == 0);
        assert_eq!(F64x4::select(m, a, b).0.map(f64::to_bits), [1.5, 0.0, a.0[2], f64::INFINITY].map(f64::to_bits));
        assert!(m.any() && !m.all() && (m | !m).all() && !(m & !m).any());
    }

    #[test]
    fn eight_lanes_are_two_fours() {
        let a = F64x8([1.5, -0.0, f64::NAN, 3.0, -2.0, 1e-300, f64::NEG_INFINITY, 0.1]);
        let b = F64x8([0.5, 0.0, 2.0, f64::INFINITY, -2.0, 3e-10, 1.0, 0.3]);
        let four = |v: F64x8, h: usize| F64x4(std::array::from_fn(|j| v.0[4 * h + j]));
        for h in 0..2 {
            let (x, y) = (four(a, h), four(b, h));
            let ops: [(F64x8, F64x4); 7] = [
                (a + b, x + y),
                (a - b, x - y),
                (a * b, x * y),
                (a / b, x / y),
                (a.min(b), x.min(y)),
                (a.sqrt(), x.sqrt()),
                (F64x8::select(a.lt(b), a, b), F64x4::select(x.lt(y), x, y)),
            ];
            for (eight, fours) in ops {
                for j in 0..4 {
                    assert!(same(eight.0[4 * h + j], fours.0[j]));
                }
            }
            for j in 0..4 {
                assert_eq!(a.has_bits(1 << 63).lane(4 * h + j), x.has_bits(1 << 63).lane(j));
            }
        }
        let m = M64x8::from_lanes(|j| j == 7);
        assert!(m.any() && !m.all() && (m | !m).all() && !(m & !m).any() && !M64x8::splat(false).any());
    }

    #[test]
    fn min_and_max_keep_self_on_ties() {
        assert!(Real::max(-0.0f64, 0.0).is_sign_negative() && !Real::max(0.0f64, -0.0).is_sign_negative());
        assert!(Real::min(-0.0f64, 0.0).is_sign_negative());
        assert_eq!(Real::max(f64::NAN, 1.0), 1.0);
        assert_eq!(Real::max(1.0, f64::NAN), 1.0);
        assert_eq!(Real::min(f64::NAN, 1.0), 1.0);
    }

    #[test]
    fn scalar_clamp_is_std_clamp() {
        for x in [-3.0, -1.0, 0.0, 0.5, 1.0, 7.0, f64::NAN, f64::INFINITY] {
            assert_eq!(Real::clamp(x, -1.0, 1.0).to_bits(), x.clamp(-1.0, 1.0).to_bits());
        }
    }
}
