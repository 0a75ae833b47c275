// Precision prelude for the f64 kernels. On Vulkan, WGSL's f64 sin, cos,
// tanh and exp compile but return garbage (gfx-rs/wgpu#6087: the SPIR-V
// GLSL.std.450 transcendentals are 16/32-bit only; lavapipe gives sin = 0,
// cos = 1), so they are written here from +, *, /, round and ldexp, which are
// exact or correctly rounded in f64. Tested against Rust's f64 functions
// (tests/gpu_math.rs).

alias Real = f64;

const REAL_BIG: Real = 1e300;

// π/2 split in three parts for Cody–Waite reduction (fdlibm's pio2_1,
// pio2_2, pio2_3): k·P1 and k·P2 are exact for |k| < 2^20.
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_3: f64 = 2.02226624879595063154e-21;
const TWO_OVER_PI: f64 = 6.36619772367581382433e-01;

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

const LN2_HI: f64 = 6.93147180369123816490e-01;
const LN2_LO: f64 = 1.90821492927058770002e-10;
const INV_LN2: f64 = 1.44269504088896338700e+00;

// exp(y) − 1 for 0 ≤ y ≤ 40, to full relative precision near 0:
// y = k ln2 + r, |r| ≤ ln2/2, expm1(r) by its Taylor series (the polynomial
// never forms 1 + r, so small y keep their digits).
fn expm1_pos(y: f64) -> f64 {
    let k = round(y * INV_LN2);
    let r = (y - k * LN2_HI) - k * LN2_LO;
    let p = r * (1.0 + r * (1.0 / 2.0 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0 + r * (1.0 / 40320.0 + r * (1.0 / 362880.0 + r * (1.0 / 3628800.0 + r * (1.0 / 39916800.0 + r * (1.0 / 479001600.0 + r * (1.0 / 6227020800.0 + r * (1.0 / 87178291200.0))))))))))))));
    if (k == 0.0) { return p; }
    // exp(y) − 1 = 2^k (p + 1) − 1.
    return ldexp(p + 1.0, i32(k)) - 1.0;
}

// tanh x = sign(x) · e / (e + 2), e = expm1(2|x|); |x| > 19 rounds to ±1.
fn r_tanh(x: f64) -> f64 {
    let a = abs(x);
    let one: f64 = 1.0;
    if (a > 19.0) { return select(-one, one, x > 0.0); }
    let e = expm1_pos(2.0 * a);
    let t = e / (e + 2.0);
    return select(-t, t, x >= 0.0);
}
