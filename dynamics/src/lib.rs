//! Pure math of the plants this toolkit controls: the control-affine model trait, the 2-DOF
//! helicopter, reference trajectories, and an embedded Dormand–Prince 5(4) integrator.
//!
//! Nothing here knows about FMI: the FMU crates bind these types to the FMI runtime.
//!
//! Parity with the original Python (c4dynamics helicopter + scipy `solve_ivp(RK45)` per
//! 1 ms step) is bit-for-bit on the reference stack; see the module docs of [`helicopter`],
//! [`reference`](mod@reference) and [`integrator`] for the operation orders this relies on.

#![warn(missing_docs)]

pub mod glibc;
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
