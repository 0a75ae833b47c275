//! Why the f32 kernel serves ε ≥ 0.01 mm/s only, shown on the CPU: the same
//! generic stiff integrator in f32 and f64 on 0.4 s of the paper's module.
//! At ε = 1 µm/s f32 roundoff in the link velocities (sums of terms far
//! larger than ε) makes the friction force noisy, Newton stalls and the
//! step count explodes; at 10 µm/s f32 takes the f64 steps.
//! `cargo run --release --example f32_friction_limit [EPS_M_S] [TOL]`
use pamsnake::integration::stiff::{Control, Stiff};
use pamsnake::integration::SimSettings;
use pamsnake::model::{Model, Params};
use pamsnake::real::Real;

fn run<R: Real>(m: &Model, sim: &SimSettings, p: Params<R>) -> String {
    let mut stiff = Stiff::<R>::new(p, m.robot.links, Control::<R>::splat(sim));
    let f = stiff.run(false, |_, _, _, _| {});
    format!(
        "steps {:?}, rejected {:?}, right-hand sides {:?}",
        f.steps, f.rejected, f.rhs
    )
}

fn main() {
    let arg = |i: usize, default: f64| {
        std::env::args()
            .nth(i)
            .map_or(default, |s| s.parse().expect("a number"))
    };
    let (eps, tol) = (arg(1, 1e-6), arg(2, 1e-5));
    let mut m = Model::default();
    m.ground.eps = eps;
    let sim = SimSettings {
        duration: 0.4,
        settle: 0.1,
        rtol: tol,
        atol: tol,
        ..Default::default()
    };
    println!("ε = {eps} m/s, rtol = atol = {tol}");
    println!("  f64: {}", run(&m, &sim, Params::of(&m)));
    println!("  f32: {}", run(&m, &sim, Params::of(&m).map(|x| x as f32)));
}
