//! pamsnake: design optimisation for snake robots driven by pneumatic
//! artificial muscles.
//!
//! The layout follows the data: the model of docs/model.md ([`model`], f64, the
//! reference), its time integration ([`integration`]), what is measured
//! ([`metrics`]), scenario files ([`scenario`]), outputs people read
//! ([`report`]) and the command line ([`cli`]). Modules form layers that
//! point one way (`tests/layers.rs` holds the order): [`store`] (durable run
//! folders) and [`space`] (design spaces) serve both [`search`] and
//! [`sweep`]; the search reports through an observer that [`report`] implements.

// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

// First, so that its macros (`outln!`, `errln!`) serve every module below.
#[macro_use]
pub mod console;

pub mod backends;
pub mod cli;
pub mod fit;
pub mod integration;
pub mod limits;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod real;
pub mod report;
pub mod rng;
pub mod scenario;
pub mod search;
pub mod space;
pub mod store;
pub mod sweep;
