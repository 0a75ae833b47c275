// Precision prelude for the f64 kernels. On Vulkan, WGSL's f64 sin, cos,
// tanh and exp compile but return garbage (gfx-rs/wgpu#6087: the SPIR-V
// GLSL.std.450 transcendentals are 16/32-bit only; lavapipe gives sin = 0,
// cos = 1), so they are written here from +, *, /, round and ldexp, which are
// exact or correctly rounded in f64. Tested against Rust's f64 functions
// (tests/gpu_math.rs).

alias Real = f64;

const REAL_BIG: Real = 1e300;

// PIO2_1..3 (π/2 in three parts for Cody–Waite reduction: k·P1 and k·P2
// are exact for |k| < 2^20), TWO_OVER_PI, LN2_HI, LN2_LO, INV_LN2 and
// TANH_SATURATES are generated from src/real/math.rs, whose functions are the
// twins of these (same formulas, same order of operations).

// sin r and cos r on |r| ≤ π/4 by their Taylor series (the first omitted
// terms are below 1e-19 there).
fn sin_kernel(r: f64) -> f64 {
    let z = r * r;
    let p = 1.0 / 39916800.0 + z * (-1.0 / 6227020800.0 + z * (1.0 / 1307674368000.0 + z * (-1.0 / 355687428096000.0 + z * (1.0 / 121645100408832000.0))));
    return r + r * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362880.0 + z * (-p)))));
}

fn cos_kernel(r: f64) -> f64 {
    let z = r * r;
    let p = 1.0 / 3628800.0 + z * (-1.0 / 479001600.0 + z * (1.0 / 87178291200.0 + z * (-1.0 / 20922789888000.0 + z * (1.0 / 6402373705728000.0 + z * (-1.0 / 2432902008176640000.0)))));
    return 1.0 + z * (-0.5 + z * (1.0 / 24.0 + z * (-1.0 / 720.0 + z * (1.0 / 40320.0 + z * (-p)))));
}

// x = k·π/2 + r with |r| ≤ π/4; returns (r, k mod 4).
fn reduce_half_pi(x: f64) -> vec2<f64> {
    let k = round(x * TWO_OVER_PI);
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let q = k - 4.0 * floor(k * 0.25);
    return vec2<f64>(r, q);
}

fn r_sin(x: f64) -> f64 {
    let rq = reduce_half_pi(x);
    let q = u32(rq.y);
    if (q == 0u) { return sin_kernel(rq.x); }
    if (q == 1u) { return cos_kernel(rq.x); }
    if (q == 2u) { return -sin_kernel(rq.x); }
    return -cos_kernel(rq.x);
}

fn r_cos(x: f64) -> f64 {
    let rq = reduce_half_pi(x);
    let q = u32(rq.y);
    if (q == 0u) { return cos_kernel(rq.x); }
    if (q == 1u) { return -sin_kernel(rq.x); }
    if (q == 2u) { return -cos_kernel(rq.x); }
    return sin_kernel(rq.x);
}

// exp(y) − 1 for |y| ≤ 2·TANH_SATURATES, to full relative precision near 0:
// y = k ln2 + r, |r| ≤ ln2/2, expm1 r = r + r²·(1/2 + r/6 + …), and
// 2^k (1 + p) − 1 = 2^k p + (2^k − 1), both terms exact. Twin: `expm1`.
fn expm1(y: f64) -> f64 {
    let k = round(y * INV_LN2);
    let r = (y - k * LN2_HI) - k * LN2_LO;
    let q = 1.0 / 2.0 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0 + r * (1.0 / 40320.0 + r * (1.0 / 362880.0 + r * (1.0 / 3628800.0 + r * (1.0 / 39916800.0 + r * (1.0 / 479001600.0 + r * (1.0 / 6227020800.0 + r * (1.0 / 87178291200.0))))))))))));
    let p = r + r * r * q;
    let one: f64 = 1.0;
    let s = ldexp(one, i32(k));
    return s * p + (s - 1.0);
}

// tanh as fdlibm splits it: −e/(e + 2), e = expm1(−2|x|), below |x| = 1;
// 1 − 2/(e + 2), e = expm1(2|x|), above; ±1 beyond TANH_SATURATES. Twin: `tanh`.
fn r_tanh(x: f64) -> f64 {
    let a = abs(x);
    let one: f64 = 1.0;
    if (a > TANH_SATURATES) { return select(-one, one, x >= 0.0); }
    var t: f64;
    if (a < 1.0) {
        let e = expm1(-2.0 * a);
        t = -e / (e + 2.0);
    } else {
        let e = expm1(2.0 * a);
        t = 1.0 - 2.0 / (e + 2.0);
    }
    return select(-t, t, x >= 0.0);
}
