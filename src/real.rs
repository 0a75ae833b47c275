//! The arithmetic type the model and the integrators are written over.
//!
//! The right-hand side, its Jacobian and both integrators are generic over
//! [`Real`], so that one implementation serves the f64 reference (width 1,
//! `f64` itself) and, later, SIMD lanes where one value holds several
//! designs side by side. Code over `Real` never branches on a value: a
//! comparison gives a [`Mask`], and [`Real::select`] picks per lane. Control
//! flow asks a mask whether `any` or `all` of its lanes are set.

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// The result of a comparison, one flag per lane.
pub trait Mask:
    Copy + std::fmt::Debug + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self>
{
    /// Every lane set to `b`.
    fn splat(b: bool) -> Self;
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
}

impl Mask for bool {
    fn splat(b: bool) -> Self {
        b
    }
    fn any(self) -> bool {
        self
    }
    fn all(self) -> bool {
        self
    }
}

/// A real number, or a pack of them evaluated lane by lane.
pub trait Real:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    type Mask: Mask;

    /// Every lane set to `x`.
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn min(self, other: Self) -> Self;
    fn max(self, other: Self) -> Self;
    /// `(sin x, cos x)`.
    fn sin_cos(self) -> (Self, Self);
    fn tanh(self) -> Self;
    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    /// Whether the value is finite (neither infinite nor NaN).
    fn finite(self) -> Self::Mask;
    /// `a` where `mask` is set, `b` elsewhere.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;

    fn zero() -> Self {
        Self::splat(0.0)
    }
    fn gt(self, other: Self) -> Self::Mask {
        other.lt(self)
    }
    fn ge(self, other: Self) -> Self::Mask {
        other.le(self)
    }
}

/// A plain float is one lane: comparisons are `bool`s.
macro_rules! scalar_real {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;

            fn splat(x: f64) -> Self {
                x as $t
            }
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            fn sin_cos(self) -> (Self, Self) {
                <$t>::sin_cos(self)
            }
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            fn lt(self, other: Self) -> bool {
                self < other
            }
            fn le(self, other: Self) -> bool {
                self <= other
            }
            fn finite(self) -> bool {
                self.is_finite()
            }
            fn select(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
        }
    };
}

// f64 is the reference; f32 runs the same code for the f32 kernel's
// diagnostics (`examples/f32_friction_limit.rs`).
scalar_real!(f64);
scalar_real!(f32);
