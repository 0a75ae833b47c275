//! The project's own sin, cos and tanh, written once over [`Real`] from
//! `+`, `−`, `×`, `÷`, comparisons and selects, so every width computes the
//! same bits in every lane and no result depends on the platform's libm.
//! Measured against glibc over 200 000 arguments (tests below): sin and
//! cos within 1 ulp, tanh within 3 (glibc's own error is about 1 ulp;
//! tanh's quotient turns expm1's last-bit error into up to 2 ulps of a
//! result half its size). Twin: `r_sin`, `r_cos`, `r_tanh` in
//! shaders/real_f64.wgsl, the same formulas with the same constants (the
//! constants are written into that prelude from here, see
//! [`wgsl_constants`]).
//!
//! sin/cos: Cody–Waite reduction `x = kπ/2 + r`, |r| ≤ π/4, with π/2 in
//! three parts (fdlibm's pio2_1..3: k·P1 and k·P2 are exact for |k| < 2^20),
//! then Taylor series on |r| ≤ π/4 (the first omitted terms are below 1e-19).
//! tanh, as fdlibm splits it: `−e/(e + 2)` with `e = expm1(−2|x|)` below
//! |x| = 1, `1 − 2/(e + 2)` with `e = expm1(2|x|)` above, the sign of x, and
//! ±1 beyond |x| = 19; expm1 by `y = k ln2 + r` and a Taylor series that
//! never forms `1 + r`.
//! No fused multiply-add anywhere: every instance rounds the same way.

use super::Real;

/// π/2 = PIO2_1 + PIO2_2 + PIO2_3 (fdlibm's pio2_1, pio2_2, pio2_3).
pub const PIO2_1: f64 = 1.570_796_326_734_125_6e0;
pub const PIO2_2: f64 = 6.077_100_506_303_966e-11;
pub const PIO2_3: f64 = 2.022_266_248_795_950_6e-21;
pub const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
/// ln 2 = LN2_HI + LN2_LO (fdlibm's ln2_hi, ln2_lo).
pub const LN2_HI: f64 = 6.931_471_803_691_238e-1;
pub const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
pub const INV_LN2: f64 = std::f64::consts::LOG2_E;
/// Beyond this |x|, tanh x rounds to ±1 in f64.
pub const TANH_SATURATES: f64 = 19.0;
/// Adding and subtracting 1.5·2^52 rounds to the nearest integer, ties to
/// even (for |x| < 2^51), as WGSL's `round` does.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// The constants above as WGSL declarations, for the f64 prelude.
pub fn wgsl_constants() -> String {
    [
        ("PIO2_1", PIO2_1),
        ("PIO2_2", PIO2_2),
        ("PIO2_3", PIO2_3),
        ("TWO_OVER_PI", TWO_OVER_PI),
        ("LN2_HI", LN2_HI),
        ("LN2_LO", LN2_LO),
        ("INV_LN2", INV_LN2),
        ("TANH_SATURATES", TANH_SATURATES),
    ]
    .iter()
    .map(|(name, x)| format!("const {name}: f64 = {x:e};\n"))
    .collect()
}

/// 1/(k+2)! for k = 0…12: expm1's series after `r`, divided by r².
const EXPM1_TAIL: [f64; 13] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
    1.0 / 87_178_291_200.0,
];

/// `a[0] + x·(a[1] + x·(… + x·a[n−1]))`, innermost first (the order of the
/// nested WGSL expressions).
#[inline(always)]
fn horner<R: Real>(x: R, a: &[f64]) -> R {
    // An index loop, not an iterator fold: it inlines into every caller
    // (the lanes' target-feature entry points included).
    let mut i = a.len() - 1;
    let mut acc = R::splat(a[i]);
    while i > 0 {
        i -= 1;
        acc = R::splat(a[i]) + x * acc;
    }
    acc
}

/// x rounded to the nearest integer, ties to even (|x| < 2^51).
#[inline(always)]
pub fn round_even<R: Real>(x: R) -> R {
    let c = R::splat(ROUNDER);
    (x + c) - c
}

/// sin r on |r| ≤ π/4. Twin: `sin_kernel`.
#[inline(always)]
fn sin_kernel<R: Real>(r: R) -> R {
    let c = R::splat;
    let z = r * r;
    let p = c(1.0 / 39_916_800.0)
        + z * (c(-1.0 / 6_227_020_800.0)
            + z * (c(1.0 / 1_307_674_368_000.0)
                + z * (c(-1.0 / 355_687_428_096_000.0) + z * c(1.0 / 121_645_100_408_832_000.0))));
    r + r
        * z
        * (c(-1.0 / 6.0)
            + z * (c(1.0 / 120.0) + z * (c(-1.0 / 5040.0) + z * (c(1.0 / 362_880.0) + z * -p))))
}

/// cos r on |r| ≤ π/4. Twin: `cos_kernel`.
#[inline(always)]
fn cos_kernel<R: Real>(r: R) -> R {
    let c = R::splat;
    let z = r * r;
    let p = c(1.0 / 3_628_800.0)
        + z * (c(-1.0 / 479_001_600.0)
            + z * (c(1.0 / 87_178_291_200.0)
                + z * (c(-1.0 / 20_922_789_888_000.0)
                    + z * (c(1.0 / 6_402_373_705_728_000.0)
                        + z * c(-1.0 / 2_432_902_008_176_640_000.0)))));
    c(1.0)
        + z * (c(-0.5)
            + z * (c(1.0 / 24.0) + z * (c(-1.0 / 720.0) + z * (c(1.0 / 40_320.0) + z * -p))))
}

/// `(sin x, cos x)`. Twin: `r_sin`, `r_cos` (which share `reduce_half_pi`).
#[inline(always)]
pub fn sin_cos<R: Real>(x: R) -> (R, R) {
    let c = R::splat;
    let k = round_even(x * c(TWO_OVER_PI));
    let r = ((x - k * c(PIO2_1)) - k * c(PIO2_2)) - k * c(PIO2_3);
    // The quadrant k mod 4 in 0..=3: floor(k/4) from the rounded k/4.
    let quarter = k * c(0.25);
    let near = round_even(quarter);
    let floor = R::select(near.gt(quarter), near - c(1.0), near);
    let q = k - c(4.0) * floor;
    let (s, co) = (sin_kernel(r), cos_kernel(r));
    // q = 1 or 3 swaps (sin, cos) → (cos, −sin); q = 2 or 3 negates both.
    let upper = q.ge(c(2.0));
    let odd = (q - R::select(upper, c(2.0), R::zero())).ge(c(1.0));
    let sin = R::select(odd, co, s);
    let cos = R::select(odd, -s, co);
    (R::select(upper, -sin, sin), R::select(upper, -cos, cos))
}

/// exp(y) − 1 for |y| ≤ 2·[`TANH_SATURATES`], to full relative precision
/// near 0. Twin: `expm1`.
#[inline(always)]
pub fn expm1<R: Real>(y: R) -> R {
    let c = R::splat;
    let k = round_even(y * c(INV_LN2));
    let r = (y - k * c(LN2_HI)) - k * c(LN2_LO);
    // expm1 r = r + r²·(1/2 + r/6 + …): the correction is small next to r,
    // so the sum rounds about once.
    let q = horner(r, &EXPM1_TAIL);
    let p = r + r * r * q;
    // exp(y) − 1 = 2^k (1 + p) − 1 = 2^k p + (2^k − 1): both terms exact, one
    // rounding in the sum (and k = 0 gives p itself).
    let s = k.pow2i();
    s * p + (s - c(1.0))
}

/// tanh x. NaN stays NaN. Twin: `r_tanh`.
#[inline(always)]
pub fn tanh<R: Real>(x: R) -> R {
    let c = R::splat;
    let a = x.abs();
    let big = a.gt(c(TANH_SATURATES));
    let small = a.lt(c(1.0));
    let y = c(2.0) * R::select(big, c(TANH_SATURATES), a);
    let e = expm1(R::select(small, -y, y));
    // −e/(e + 2) below 1, 1 − 2/(e + 2) above: one division for both.
    let q = R::select(small, -e, c(2.0)) / (e + c(2.0));
    let t = R::select(small, q, c(1.0) - q);
    let t = R::select(big, c(1.0), t);
    R::select(x.ge(R::zero()), t, -t)
}

/// Distance between two f64 in units in the last place (0 for equal
/// values, ±0 and two NaNs included): how the functions above are measured.
pub fn ulps(a: f64, b: f64) -> u64 {
    if a == b || (a.is_nan() && b.is_nan()) {
        return 0;
    }
    let key = |x: f64| {
        let i = x.to_bits() as i64;
        if i < 0 {
            i64::MIN - i
        } else {
            i
        }
    };
    key(a).abs_diff(key(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> impl Iterator<Item = f64> {
        let mut rng = crate::rng::Rng::new(7);
        (0..200_000).map(move |i| {
            let scale = [1e-9, 1e-3, 0.5, 3.0, 30.0, 3e3][i % 6];
            rng.range(-scale, scale)
        })
    }

    #[test]
    fn sin_and_cos_are_within_one_ulp_of_libm() {
        let mut worst = 0;
        for x in samples() {
            let (s, c) = sin_cos(x);
            // Near a zero of sin or cos the relative error grows; compare
            // against the larger of the two there.
            let floor = 1e-16;
            for (ours, libm) in [(s, x.sin()), (c, x.cos())] {
                if libm.abs() > floor {
                    worst = worst.max(ulps(ours, libm));
                } else {
                    assert!((ours - libm).abs() < 1e-16, "{x}: {ours} vs {libm}");
                }
            }
        }
        eprintln!("sin, cos: {worst} ulps from glibc at worst");
        assert!(worst <= 1, "{worst} ulps");
    }

    #[test]
    fn tanh_is_within_three_ulps_of_libm_and_keeps_nan() {
        let mut worst = 0;
        for x in samples().chain([0.0, -0.0, 0.999, 1.0, 1.001, 18.99, 19.01, -40.0, 700.0]) {
            worst = worst.max(ulps(tanh(x), x.tanh()));
        }
        eprintln!("tanh: {worst} ulps from glibc at worst");
        assert!(worst <= 3, "{worst} ulps");
        assert!(tanh(f64::NAN).is_nan());
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
    }

    #[test]
    fn rounding_is_ties_to_even() {
        for (x, r) in [
            (0.5, 0.0),
            (1.5, 2.0),
            (2.5, 2.0),
            (-0.5, -0.0),
            (-1.5, -2.0),
            (3.7, 4.0),
        ] {
            assert_eq!(round_even(x), r, "{x}");
        }
    }
}
