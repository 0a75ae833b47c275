//! `Lanes<W>`: W f64 values, one design each, operated on lane by lane.
//!
//! Every operation is the f64 operation applied to each lane, written as a
//! loop over a fixed-size array that the compiler turns into one vector
//! instruction (zmm for W = 8 under AVX-512, ymm for W = 4 under AVX2, xmm
//! for W = 2 under NEON) wherever the code is compiled with that
//! target feature — inside `crate::backends::lanes`' entry points, into which
//! the integrator is inlined. No operation mixes lanes, and none is fused,
//! so lane i of any width holds exactly what the scalar f64 instance
//! computes for that design.

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

use super::{math, pow2i_f64, Mask, Real};

/// W designs' values side by side.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const W: usize>(pub [f64; W]);

/// Zero in every lane, as for `f64`.
impl<const W: usize> Default for Lanes<W> {
    fn default() -> Self {
        Self([0.0; W])
    }
}

/// A comparison's result: all ones or all zeros per lane (the layout of a
/// vector compare, so selects are bitwise blends).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(transparent)]
pub struct LaneMask<const W: usize>(pub [u64; W]);

impl<const W: usize> Lanes<W> {
    /// Lane by lane `f(self_i)`.
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = f(*x);
        }
        Lanes(r)
    }

    /// Lane by lane `f(self_i, other_i)`.
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self.0;
        for (x, y) in r.iter_mut().zip(other.0) {
            *x = f(*x, y);
        }
        Lanes(r)
    }

    /// Lane by lane comparison.
    #[inline(always)]
    fn compare(self, other: Self, f: impl Fn(f64, f64) -> bool) -> LaneMask<W> {
        let mut m = [0u64; W];
        for ((m, x), y) in m.iter_mut().zip(self.0).zip(other.0) {
            *m = (f(x, y) as u64).wrapping_neg();
        }
        LaneMask(m)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $assign:ident, $fa:ident, $op:tt) => {
        impl<const W: usize> $tr for Lanes<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl<const W: usize> $assign for Lanes<W> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}

lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);

impl<const W: usize> Div for Lanes<W> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.zip(o, |a, b| a / b)
    }
}

impl<const W: usize> Neg for Lanes<W> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

macro_rules! mask_op {
    ($tr:ident, $f:ident, $op:tt) => {
        #[allow(clippy::assign_op_pattern)]
        impl<const W: usize> $tr for LaneMask<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for (x, y) in r.iter_mut().zip(o.0) {
                    *x = *x $op y;
                }
                LaneMask(r)
            }
        }
    };
}

mask_op!(BitAnd, bitand, &);
mask_op!(BitOr, bitor, |);

impl<const W: usize> Not for LaneMask<W> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = !*x;
        }
        LaneMask(r)
    }
}

impl<const W: usize> Mask for LaneMask<W> {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        LaneMask([(b as u64).wrapping_neg(); W])
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |a, &m| a | m) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(!0, |a, &m| a & m) != 0
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, b: bool) {
        self.0[i] = (b as u64).wrapping_neg();
    }
}

/// The instruction set a width's kernels are compiled for
/// ([`Real::vectorised`]).
pub trait Width {
    fn vectorised<T>(f: impl FnOnce() -> T) -> T;
}

/// A width compiled for `$feature`, which the CPU must have (`$detect`).
macro_rules! feature_width {
    ($w:literal, $feature:literal, $($detect:tt),+) => {
        #[cfg(target_arch = "x86_64")]
        impl Width for Lanes<$w> {
            #[inline(always)]
            fn vectorised<T>(f: impl FnOnce() -> T) -> T {
                #[target_feature(enable = $feature)]
                unsafe fn run<T>(f: impl FnOnce() -> T) -> T {
                    f()
                }
                assert!(
                    $(std::arch::is_x86_feature_detected!($detect))&&+,
                    concat!($w, " f64 lanes need ", $feature)
                );
                // SAFETY: the CPU has the features (checked above).
                unsafe { run(f) }
            }
        }
    };
}
feature_width!(8, "avx512f", "avx512f");
feature_width!(4, "avx2,fma", "avx2", "fma");

/// Widths compiled for the baseline: 2 lanes everywhere (SSE2 on x86_64,
/// NEON on aarch64), and 4 and 8 off x86_64.
macro_rules! baseline_width {
    ($($w:literal),*) => {$(
        impl Width for Lanes<$w> {
            #[inline(always)]
            fn vectorised<T>(f: impl FnOnce() -> T) -> T {
                f()
            }
        }
    )*};
}
baseline_width!(2);
#[cfg(not(target_arch = "x86_64"))]
baseline_width!(4, 8);

impl<const W: usize> Real for Lanes<W>
where
    Lanes<W>: Width,
{
    type Mask = LaneMask<W>;
    const LANES: usize = W;

    #[inline(always)]
    fn vectorised<T>(f: impl FnOnce() -> T) -> T {
        <Self as Width>::vectorised(f)
    }

    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; W])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, x: f64) {
        self.0[i] = x;
    }
    #[inline(always)]
    fn pow2i(self) -> Self {
        self.map(pow2i_f64)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        self.zip(other, f64::min)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        self.zip(other, f64::max)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        math::sin_cos(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        math::tanh(self)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> LaneMask<W> {
        self.compare(other, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, other: Self) -> LaneMask<W> {
        self.compare(other, |a, b| a <= b)
    }
    #[inline(always)]
    fn finite(self) -> LaneMask<W> {
        let mut m = [0u64; W];
        for (m, x) in m.iter_mut().zip(self.0) {
            *m = (x.is_finite() as u64).wrapping_neg();
        }
        LaneMask(m)
    }
    #[inline(always)]
    fn select(mask: LaneMask<W>, a: Self, b: Self) -> Self {
        let mut r = [0.0; W];
        for (((r, m), a), b) in r.iter_mut().zip(mask.0).zip(a.0).zip(b.0) {
            *r = f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m));
        }
        Lanes(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each lane of every operation equals the scalar instance's result,
    /// bit for bit, including NaN, infinities and signed zeros.
    #[test]
    fn every_lane_is_the_scalar_instance() {
        let xs = [
            0.3,
            -2.5,
            1e-300,
            f64::NAN,
            f64::INFINITY,
            -0.0,
            7.25e5,
            -19.5,
        ];
        let ys = [1.7, 0.0, -3.0, 2.0, 1.0, 0.0, -1e-7, 19.5];
        let (a, b) = (Lanes(xs), Lanes(ys));
        let same = |v: Lanes<8>, f: &dyn Fn(f64, f64) -> f64| {
            for i in 0..8 {
                let (got, want) = (v.0[i], f(xs[i], ys[i]));
                // A NaN's sign and payload are the hardware's, not the model's.
                let same = got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan());
                assert!(same, "lane {i}: {got:e} vs {want:e}");
            }
        };
        same(a + b, &|x, y| x + y);
        same(a - b, &|x, y| x - y);
        same(a * b, &|x, y| x * y);
        same(a / b, &|x, y| x / y);
        same(a.min(b), &|x, y| Real::min(x, y));
        same(a.max(b), &|x, y| Real::max(x, y));
        same(a.sqrt(), &|x, _| x.sqrt());
        same(a.tanh(), &|x, _| Real::tanh(x));
        same(a.sin_cos().0, &|x, _| Real::sin_cos(x).0);
        same(a.sin_cos().1, &|x, _| Real::sin_cos(x).1);
        let lt = a.lt(b);
        let chosen = Lanes::select(lt, a, b);
        same(chosen, &|x, y| if x < y { x } else { y });
        for i in 0..8 {
            assert_eq!(lt.lane(i), xs[i] < ys[i]);
            assert_eq!(a.finite().lane(i), xs[i].is_finite());
        }
        assert!(lt.any() && !lt.all() && LaneMask::<8>::splat(true).all());
        let k = Lanes([0.0, 1.0, -1.0, 10.0, -1022.0, 55.0, -3.0, 1023.0]);
        for i in 0..8 {
            assert_eq!(k.pow2i().0[i], 2f64.powi(k.0[i] as i32));
        }
    }
}
