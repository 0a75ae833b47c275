//! The planar N-link snake of docs/model.md §1–§4: parameters, kinematics,
//! muscle–spring chains, control, friction, the equations of motion, and the
//! pneumatic actuation of §10.
//!
//! Everything here is SI and f64; this is the reference every other backend
//! is checked against.

pub mod chain;
pub mod control;
pub mod dynamics;
pub mod fourier;
pub mod friction;
pub mod kinematics;
pub mod linearisation;
pub mod params;
pub mod pneumatic;
pub mod recorded;

pub use chain::{ChainSide, ChainState};
pub use dynamics::{Dynamics, Linearisation, Probe};
pub use params::{Actuator, Control, Gait, Ground, Model, Params, Pneumatic, Robot};
