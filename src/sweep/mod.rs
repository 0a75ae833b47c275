//! Overnight sweeps: a sampler maps each index to a design without
//! state, chunks of designs go to the evaluator, rows are appended and
//! fsynced, and an atomically replaced checkpoint records what is done, so
//! a run survives Ctrl-C, `kill -9` or a power cut and resumes without
//! duplicated or missing rows. Shards take every N-th index.

pub mod checkpoint;
pub mod heatmap;
pub mod merge;
pub mod page;
pub mod runner;
pub mod sampler;
pub mod sensitivity;
pub mod spec;
