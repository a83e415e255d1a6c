//! Pure math shared by every plant: the control-affine model trait, sinusoidal reference
//! trajectories, and an embedded Dormand–Prince 5(4) integrator.
//!
//! Nothing here knows about FMI or about any particular plant: the plants themselves are
//! declared in the `environments` crate.
//!
//! Everything is plain `f64` arithmetic with the platform's libm: the original notebook's runs
//! are reproduced to a tolerance (far below 1e-9 rad over 25 s), not bit for bit.

#![warn(missing_docs)]

pub mod integrator;
pub mod model;
pub mod reference;

pub use integrator::{
    DormandPrince, Integrate, IntegratorError, IntegratorSettings, StateArray, StepStats,
};
pub use model::ControlAffine;
pub use reference::{Channel, DEG_TO_RAD, Reference, SinusoidalReference, Wave};
