//! The learning controller of docs/design.md §3: backstepping with a barrier Lyapunov function
//! (BLF) and an RBF actor-critic that learns the plant's unmodelled dynamics online, for any
//! control-affine model ([`dynamics::ControlAffine`]) with `n` positions and `m` inputs.
//!
//! Pure math on nalgebra, no FMI (the `fmu-controller` crate binds it to an FMU), allocating
//! only at construction:
//! - [`config`]: the constants ([`ControllerConfig`]) and their validation;
//! - [`network`]: RBF centres and initial weights ([`Network`]), from a JSON file or a seed;
//! - [`rbf`] (with its [`exp`] kernel), [`critic`], [`actor`], [`backstepping`], [`blf`]: the
//!   building blocks;
//! - [`controller`]: the sampled-data [`LearningController`] (compute tentatively, commit).

pub mod actor;
pub mod backstepping;
pub mod blf;
pub mod config;
pub mod controller;
pub mod critic;
pub mod exp;
pub mod network;
pub mod rbf;

pub use config::{ConfigError, ControllerConfig};
pub use controller::{
    BarrierViolation, ControllerError, ControllerState, LearningController, Outputs,
};
pub use network::{Network, NetworkError};
