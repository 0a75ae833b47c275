// Precision prelude for the f32 kernels: the hardware's own functions.
// Prepended to simulate.wgsl by src/backends/gpu/shader.rs.

alias Real = f32;

// Largest magnitude a state component may reach before the design counts as
// diverged (also catches inf; NaN fails every ordered comparison).
const REAL_BIG: Real = 1e30;

fn r_sin(x: Real) -> Real { return sin(x); }
fn r_cos(x: Real) -> Real { return cos(x); }
fn r_tanh(x: Real) -> Real { return tanh(x); }
