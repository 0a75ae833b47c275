//! How long simulating a scenario many times is expected to take.

use super::Scenario;
use crate::integration::StepRule;

impl Scenario {
    /// A warning when simulating `designs` designs like this one on the CPU
    /// is estimated to take over an hour (about 10⁶ design-steps per second per
    /// core for two links, growing with the square of the link count).
    pub fn long_run_warning(&self, designs: f64) -> Option<String> {
        let step = match self.sim.dt {
            StepRule::Fixed(dt) => dt,
            StepRule::Auto => self.sim.max_dt,
        };
        let links = self.model.robot.links as f64;
        let design_steps = designs * self.sim.duration / step * (links * links / 4.0).max(1.0);
        let seconds = design_steps / (1e6 * crate::limits::cores() as f64);
        (seconds > 3600.0).then(|| {
            format!(
                "this run simulates about {design_steps:.2e} design-steps: roughly {:.1} hours on the CPU's {} cores (a GPU is faster); Ctrl-C stops it resumably",
                seconds / 3600.0,
                crate::limits::cores()
            )
        })
    }
}
