//! Pure math of the plants this toolkit controls: the control-affine model trait, the 2-DOF
//! helicopter, reference trajectories, and an embedded Dormand–Prince 5(4) integrator.
//!
//! Nothing here knows about FMI: the FMU crates bind these types to the FMI runtime.
//!
//! Everything is plain `f64` arithmetic with the platform's libm: the original notebook's runs
//! are reproduced to a tolerance (far below 1e-9 rad over 25 s), not bit for bit.

#![warn(missing_docs)]

pub mod helicopter;
pub mod integrator;
pub mod model;
pub mod reference;

pub use helicopter::{Helicopter, HelicopterParams, HelicopterTerms};
pub use integrator::{DormandPrince, IntegratorError, IntegratorSettings, StepStats};
pub use model::ControlAffine;
pub use reference::{
    Channel, DEFAULT_OMEGA, DEFAULT_PSI_AMP, DEFAULT_THETA_AMP, Reference, SinusoidalReference,
    Wave,
};
