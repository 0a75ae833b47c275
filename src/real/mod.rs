//! The arithmetic type the model and the integrators are written over.
//!
//! The right-hand side, its Jacobian and both integrators are generic over
//! [`Real`], so that one implementation serves the f64 reference (width 1,
//! `f64` itself) and, later, SIMD lanes where one value holds several
//! designs side by side. Code over `Real` never branches on a value: a
//! comparison gives a [`Mask`], and [`Real::select`] picks per lane. Control
//! flow asks a mask whether `any` or `all` of its lanes are set.
//!
//! Instances: `f64` (the reference, width 1), [`Lanes`]`<W>` (W designs in
//! one value, vectorised by the compiler inside the `#[target_feature]`
//! entry points of `crate::backends::lanes`) and `f32` (diagnostics only).
//! `f64` and `Lanes` share the project's own transcendentals ([`math`]), so
//! every lane of every width computes the same bits.

pub mod lanes;
pub mod math;

pub use lanes::{LaneMask, Lanes, Width};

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
    /// Lane `i`'s flag.
    fn lane(self, i: usize) -> bool;
    /// Sets lane `i`'s flag to `b`.
    fn set_lane(&mut self, i: usize, b: bool);
}

impl Mask for bool {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn lane(self, _: usize) -> bool {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _: usize, b: bool) {
        *self = b;
    }
}

/// A real number, or a pack of them evaluated lane by lane.
pub trait Real:
    Copy
    + Default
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
    /// Designs side by side in one value.
    const LANES: usize;

    /// Every lane set to `x`.
    fn splat(x: f64) -> Self;
    /// Lane `i`'s value.
    fn lane(self, i: usize) -> f64;
    /// Sets lane `i` to `x`.
    fn set_lane(&mut self, i: usize, x: f64);
    /// `2^k` for whole numbers `−1022 ≤ k ≤ 1023` (exact).
    fn pow2i(self) -> Self;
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

    /// Runs `f` compiled for this width's instruction set: AVX-512F for 8
    /// lanes and AVX2 + FMA for 4 on x86_64 (a CPU without them panics),
    /// the baseline otherwise. A large kernel called through it — the
    /// dynamics' evaluation — is compiled once per width instead of being
    /// inlined at each of the integrators' call sites.
    #[inline(always)]
    fn vectorised<T>(f: impl FnOnce() -> T) -> T {
        f()
    }

    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> Self::Mask {
        other.lt(self)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> Self::Mask {
        other.le(self)
    }
}

/// `2^k` for whole `−1022 ≤ k ≤ 1023`: the biased exponent k + 1023 is the
/// low mantissa bits of `k + 1023 + 2^52`, shifted into place. Adds, a
/// shift and bit casts only, so it vectorises everywhere.
#[inline(always)]
pub(crate) fn pow2i_f64(k: f64) -> f64 {
    f64::from_bits((k + (1023.0 + 4_503_599_627_370_496.0)).to_bits() << 52)
}

/// A plain float is one lane: comparisons are `bool`s. `$sin_cos` and
/// `$tanh` are the transcendentals.
macro_rules! scalar_real {
    ($t:ty, $sin_cos:expr, $tanh:expr, $pow2i:expr) => {
        impl Real for $t {
            type Mask = bool;
            const LANES: usize = 1;

            #[inline(always)]
            fn splat(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn lane(self, _: usize) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn set_lane(&mut self, _: usize, x: f64) {
                *self = x as $t;
            }
            #[inline(always)]
            fn pow2i(self) -> Self {
                $pow2i(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                $sin_cos(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                $tanh(self)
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
            fn finite(self) -> bool {
                self.is_finite()
            }
            #[inline(always)]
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

// f64 is the reference, with the project's transcendentals (as every
// `Lanes` width has them); f32 runs the same code with libm's for the f32
// kernel's diagnostics (`examples/f32_friction_limit.rs`).
scalar_real!(f64, math::sin_cos, math::tanh, pow2i_f64);
scalar_real!(f32, f32::sin_cos, f32::tanh, |k: f32| pow2i_f64(k as f64)
    as f32);
