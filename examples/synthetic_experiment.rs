//! Writes `sweeps/fit/experiment.csv`: the robot of `sweeps/fit/truth.toml`
//! as a tracker would record it at 25 Hz (joint angle, centre of mass,
//! forward speed) with Gaussian noise, a `;`/decimal-comma layout, a units
//! row and a gap of three frames in the angle.
//!
//! `cargo run --release --example synthetic_experiment [OUT.csv] [SEED]`

use pamsnake::fit::synthetic::{experiment_csv, Noise};
use pamsnake::scenario::Scenario;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .unwrap_or_else(|| "sweeps/fit/experiment.csv".into());
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(7);
    let truth = Scenario::load(Some("sweeps/fit/truth.toml".as_ref()), &[])?.scenario;
    let noise = Noise {
        angle_deg: 0.3,
        com_mm: 0.05,
        vt_mm_s: 0.3,
    };
    let csv = experiment_csv(&truth, 0.04, noise, seed, 40..43)
        .ok_or_else(|| anyhow::anyhow!("the true robot does not simulate"))?;
    std::fs::write(&out, csv)?;
    println!("wrote {out}");
    Ok(())
}
