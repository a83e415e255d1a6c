//! The slave runtime both of our FMUs are built on.
//!
//! A model crate implements [`Model`] (a variable table, start values, the equations) and calls
//! [`export_fmu!`](crate::export_fmu); everything else of the standard lives here: the C
//! symbols, the state machine, value-reference dispatch, logging, the panic guard, FMU state
//! save/restore and serialization, and the `modelDescription.xml` generated from the same table.
//!
//! Invariants:
//! - `fmi2Get*` never changes committed model state (see [`Model::update_outputs`]).
//! - A call refused for the current state or for a bad argument changes nothing.
//! - No panic crosses the C ABI: it becomes `fmi2Fatal` plus a log message.

pub mod abi;
pub mod describe;
pub mod dispatch;
mod export;
pub mod fmu_state;
pub mod instance;
pub mod logger;
pub mod meta_cell;
pub mod state;
pub mod variable;

pub use describe::{ModelInfo, ModelMeta};
pub use instance::Instance;
pub use logger::{Context, Environment, Experiment, Severity};
pub use meta_cell::MetaCell;
pub use state::InstanceState;
pub use variable::{Access, SetPhase, Variable};

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// A failure reported by a model hook: what went wrong and how severe it is.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError {
    /// [`Severity::Discard`], [`Severity::Error`] or [`Severity::Fatal`].
    pub severity: Severity,
    /// What went wrong, naming the variable and value where there is one.
    pub message: String,
}

impl ModelError {
    /// An error: the call returns `fmi2Error` and the instance enters the Error state.
    pub fn error(message: impl Into<String>) -> Self {
        ModelError {
            severity: Severity::Error,
            message: message.into(),
        }
    }

    /// A discarded step: `fmi2DoStep` returns `fmi2Discard`; the state stays at the last
    /// communication point.
    pub fn discard(message: impl Into<String>) -> Self {
        ModelError {
            severity: Severity::Discard,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ModelError {}

/// A co-simulation model: what an FMU crate implements.
///
/// The whole model state lives in `Self` (no globals), so several instances per process are
/// independent; `Clone` + serde give `fmi2GetFMUstate` and the serialization functions.
pub trait Model: Clone + Serialize + DeserializeOwned + Send + 'static {
    /// `modelIdentifier`: the binary's file stem in `binaries/linux64/`.
    const MODEL_IDENTIFIER: &'static str;

    /// Model metadata for the description.
    fn info() -> ModelInfo;

    /// The variable table. Order matters: a variable's value reference is its index.
    fn variables() -> Vec<Variable<Self>>;

    /// A model holding its start values. `resources` is the FMU's `resources/` folder.
    fn new(resources: Option<&Path>) -> Self;

    /// Called by `fmi2EnterInitializationMode`.
    fn enter_initialization_mode(&mut self, _ctx: &Context) -> Result<(), ModelError> {
        Ok(())
    }

    /// Called by `fmi2ExitInitializationMode`: validate parameters, build internal structures.
    fn exit_initialization_mode(&mut self, ctx: &Context) -> Result<(), ModelError>;

    /// Called when an FMU state is restored into an instance (`fmi2DeSerializeFMUstate` and
    /// `fmi2SetFMUstate`) whose saved state machine state is past initialization
    /// (StepComplete, StepFailed, Terminated): check what
    /// [`exit_initialization_mode`](Self::exit_initialization_mode) checks, with the same
    /// messages. Serialized bytes come from outside (a CRC is no signature): an error refuses
    /// the restore with `fmi2Error` and leaves the instance unchanged.
    fn check_restored(&self) -> Result<(), ModelError> {
        Ok(())
    }

    /// Called before every `fmi2Get*`: bring outputs up to date with the current inputs.
    /// Must be idempotent and must not commit anything (outputs may be computed tentatively
    /// and cached).
    fn update_outputs(&mut self, _ctx: &Context) -> Result<(), ModelError> {
        Ok(())
    }

    /// Advance from communication point `t` by `h > 0` (checked by the runtime).
    fn do_step(&mut self, t: f64, h: f64, ctx: &Context) -> Result<(), ModelError>;

    /// Called by `fmi2Terminate`.
    fn terminate(&mut self, _ctx: &Context) -> Result<(), ModelError> {
        Ok(())
    }
}
