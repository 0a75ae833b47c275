//! Writes the shipped synthetic experiments:
//! - `sweeps/fit/experiment.csv`: the PD robot of `sweeps/fit/truth.toml` as
//!   a tracker would record it at 25 Hz (joint angle, centre of mass,
//!   forward speed) with Gaussian noise, a `;`/decimal-comma layout, a
//!   units row and a gap of three frames in the angle;
//! - `sweeps/fit/pneumatic/experiment.csv`: the pneumatic module of
//!   `sweeps/fit/pneumatic/truth.toml` at 100 Hz (joint angle, muscle and
//!   spring lengths per side as a tracker following the junction points
//!   gives them, and the muscles' gauge pressures), with Gaussian noise, the
//!   recording started 0.12 s after the valves (its clock reads 0 there).
//!
//! `cargo run --release --example synthetic_experiment [pd|pneumatic [OUT.csv [SEED]]]`
//! (no argument: both, seed 7).

use pamsnake::fit::synthetic::{experiment_csv, muscle_csv, MuscleNoise, Noise};
use pamsnake::scenario::Scenario;

/// The pneumatic record's start in simulated time (s): the offset a fit of
/// it should find.
const PNEUMATIC_START_S: f64 = 0.12;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let which = args.next();
    let out = args.next();
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(7);
    let (pd, pneumatic) = match which.as_deref() {
        None => (true, true),
        Some("pd") => (true, false),
        Some("pneumatic") => (false, true),
        Some(other) => anyhow::bail!("`{other}`: write `pd` or `pneumatic` (or nothing: both)"),
    };
    if pd {
        let out = out
            .clone()
            .unwrap_or_else(|| "sweeps/fit/experiment.csv".into());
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
    }
    if pneumatic {
        let out = out.unwrap_or_else(|| "sweeps/fit/pneumatic/experiment.csv".into());
        let truth = Scenario::load(Some("sweeps/fit/pneumatic/truth.toml".as_ref()), &[])?.scenario;
        let noise = MuscleNoise {
            angle_deg: 0.3,
            length_mm: 0.3,
            pressure_kpa: 2.0,
        };
        let csv = muscle_csv(&truth, 0.01, noise, seed, PNEUMATIC_START_S)
            .ok_or_else(|| anyhow::anyhow!("the true module does not simulate"))?;
        std::fs::write(&out, csv)?;
        println!("wrote {out}");
    }
    Ok(())
}
