//! The CPU backend: the lane engine ([`pack`]) at the width of the machine
//! ([`isa`]), rayon spreading packs over the cores: designs run in lanes,
//! a pack per integrator, link count and gait record.

pub mod isa;
pub mod pack;

use rayon::prelude::*;

pub use isa::Isa;

use super::{BackendError, BackendKind, Evaluator, Precision, Progress};
use crate::integration::{Integrator, Outcome};
use crate::scenario::Scenario;

/// rayon over lane packs.
pub struct CpuEvaluator {
    pool: rayon::ThreadPool,
    isa: Isa,
    /// The last batch's lane work: (needed by its designs, computed).
    lane_work: (u64, u64),
}

/// Packs' worth of designs one task takes from a batch (more: less of each
/// task's tail runs masked; fewer: the cores share the work more evenly).
const PACKS_PER_TASK: usize = 4;

impl CpuEvaluator {
    /// A pool of `threads` workers (all cores when None) running `isa`'s lanes.
    pub fn new(threads: Option<usize>, isa: Isa) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .build()
            .expect("a rayon pool with a positive or default thread count");
        Self {
            pool,
            isa,
            lane_work: (0, 0),
        }
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// The outcomes of `part`, in order, and the lane evaluations its packs
    /// computed.
    fn run(&self, part: &[Scenario]) -> (Vec<Outcome>, u64) {
        // Tasks: runs of designs that can share a pack, at most
        // PACKS_PER_TASK packs each but enough tasks for every thread.
        let lanes = self.isa.lanes();
        let per_task = part
            .len()
            .div_ceil(self.threads())
            .clamp(lanes, lanes * PACKS_PER_TASK);
        // A pack's designs share their integrator, their link count,
        // their gait's record (a recorded target is one series for the
        // whole pack)
        // and their actuator (a pneumatic pack's state holds pressures).
        type Key = (bool, usize, usize, crate::model::Actuator);
        let mut packs: std::collections::BTreeMap<Key, Vec<usize>> = Default::default();
        let mut tasks: Vec<Vec<usize>> = Vec::new();
        for (i, s) in part.iter().enumerate() {
            let record = s
                .model
                .gait
                .recorded
                .map_or(0, |r| std::ptr::from_ref(r) as usize);
            let rk4 = s.sim.integrator == Integrator::Rk4;
            packs
                .entry((rk4, s.model.robot.links, record, s.model.actuator))
                .or_default()
                .push(i);
        }
        for group in packs.values() {
            tasks.extend(group.chunks(per_task).map(<[usize]>::to_vec));
        }
        let isa = self.isa;
        let done: Vec<(Vec<usize>, pack::Ran)> = self.pool.install(|| {
            tasks
                .into_par_iter()
                .map(|task| {
                    let designs: Vec<&Scenario> = task.iter().map(|&i| &part[i]).collect();
                    let ran = pack::run(isa, &designs);
                    (task, ran)
                })
                .collect()
        });
        let mut out: Vec<Option<Outcome>> = vec![None; part.len()];
        let mut computed = 0;
        for (task, ran) in done {
            computed += ran.lane_evaluations;
            for (i, o) in task.into_iter().zip(ran.outcomes) {
                out[i] = Some(o);
            }
        }
        let out = out
            .into_iter()
            .map(|o| o.expect("every design belongs to one task"))
            .collect();
        (out, computed)
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!("cpu f64 on {} thread(s), {}", self.threads(), self.isa)
    }

    fn kind(&self) -> BackendKind {
        BackendKind::Cpu
    }

    fn precision(&self) -> Precision {
        Precision::F64
    }

    fn device_name(&self) -> String {
        format!("CPU, {} thread(s), {}", self.threads(), self.isa)
    }

    fn evaluate(
        &mut self,
        batch: &[Scenario],
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Vec<Outcome>, BackendError> {
        // Chunks keep progress reports coming on long batches.
        let chunk = (self.threads() * self.isa.lanes() * 32).max(1);
        let mut out = Vec::with_capacity(batch.len());
        let mut computed = 0;
        for part in batch.chunks(chunk) {
            let (outcomes, lanes) = self.run(part);
            out.extend(outcomes);
            computed += lanes;
            progress(Progress {
                designs_done: out.len(),
                designs_total: batch.len(),
                slice: 1,
                slices: 1,
            });
        }
        let needed = out.iter().map(|o| o.stats.rhs_evaluations).sum();
        self.lane_work = (needed, computed);
        Ok(out)
    }

    fn lane_use(&self) -> Option<f64> {
        let (needed, computed) = self.lane_work;
        (computed > 0).then(|| needed as f64 / computed as f64)
    }
}
