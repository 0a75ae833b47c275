//! The CPU backend: rayon over the f64 reference, one design per task.

use rayon::prelude::*;

use super::{BackendError, BackendKind, Evaluator, Precision, Progress};
use crate::integration::{simulate, Outcome};
use crate::scenario::Scenario;

/// rayon over [`crate::integration::simulate`].
pub struct CpuEvaluator {
    pool: rayon::ThreadPool,
}

impl CpuEvaluator {
    /// A pool of `threads` workers (all cores when None).
    pub fn new(threads: Option<usize>) -> Self {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .build()
            .expect("a rayon pool with a positive or default thread count");
        Self { pool }
    }

    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!("cpu f64 reference on {} thread(s)", self.threads())
    }

    fn kind(&self) -> BackendKind {
        BackendKind::Cpu
    }

    fn precision(&self) -> Precision {
        Precision::F64
    }

    fn device_name(&self) -> String {
        format!("CPU, {} thread(s)", self.threads())
    }

    fn evaluate(
        &mut self,
        batch: &[Scenario],
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Vec<Outcome>, BackendError> {
        // Chunks keep progress reports coming on long batches.
        let chunk = (self.threads() * 64).max(1);
        let mut out = Vec::with_capacity(batch.len());
        for part in batch.chunks(chunk) {
            let done: Vec<Outcome> = self.pool.install(|| {
                part.par_iter()
                    .map(|s| simulate(&s.model, &s.sim))
                    .collect()
            });
            out.extend(done);
            progress(Progress {
                designs_done: out.len(),
                designs_total: batch.len(),
                slice: 1,
                slices: 1,
            });
        }
        Ok(out)
    }
}
