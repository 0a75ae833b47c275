//! pamsnake: design optimisation for snake robots driven by pneumatic
//! artificial muscles.
//!
//! The model of `MODEL.md` lives in [`model`] (f64, the reference), time
//! integration in [`integration`], what is measured in [`metrics`], and
//! scenario files in [`scenario`].

pub mod cli;
pub mod integration;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod report;
pub mod rng;
pub mod scenario;
