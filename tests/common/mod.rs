//! Helpers shared by the GPU tests.

use pamsnake::backends::gpu::GpuEvaluator;
use pamsnake::backends::{BackendError, Precision};

/// A GPU evaluator on any adapter (lavapipe included), or None — with a
/// visible note — when the machine has none. With `PAMSNAKE_REQUIRE_GPU=1`
/// (set by `.ci/run`) a missing adapter fails the test instead.
pub fn gpu_or_skip(precision: Precision, test: &str) -> Option<GpuEvaluator> {
    match GpuEvaluator::new(precision, false) {
        Ok(e) => Some(e),
        Err(err) => {
            let required = std::env::var("PAMSNAKE_REQUIRE_GPU").is_ok_and(|v| v == "1");
            if required || !matches!(err, BackendError::NoAdapter(_) | BackendError::NoF64 { .. }) {
                panic!("{test}: GPU required but unavailable: {err}");
            }
            eprintln!("SKIPPED {test}: {err}");
            None
        }
    }
}
