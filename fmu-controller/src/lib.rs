//! `LearningController`: a backstepping + barrier Lyapunov function (BLF) controller with an RBF
//! actor-critic that learns the plant's unmodelled dynamics online (docs/design.md §3), generic over any
//! control-affine model ([`dynamics::ControlAffine`]), and its FMI 2.0 co-simulation binding.
//!
//! The library part is pure math on nalgebra and allocates only at construction:
//! - [`config`]: the constants ([`ControllerConfig`]) and their validation;
//! - [`network`]: RBF centres and initial weights ([`Network`]), from a JSON file or a seed;
//! - [`mismatch`]: the controller's own helicopter model with mismatch factors;
//! - [`rbf`], [`critic`], [`actor`], [`backstepping`], [`blf`]: the building blocks;
//! - [`controller`]: the sampled-data [`LearningController`] (compute tentatively, commit).

pub mod actor;
pub mod backstepping;
pub mod blf;
pub mod config;
pub mod controller;
pub mod critic;
pub mod exp;
pub mod fmu;
pub mod mismatch;
pub mod network;
pub mod rbf;

pub use config::{ConfigError, ControllerConfig};
pub use controller::{
    BarrierViolation, ControllerError, ControllerState, LearningController, Outputs,
};
pub use mismatch::{MismatchFactors, controller_model};
pub use network::{Network, NetworkError};
