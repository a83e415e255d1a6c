//! The fixed-step co-simulation master of docs/design.md §5, in three parts:
//!
//! - [`build`]: assembling a system — components (any [`Slave`](crate::slave::Slave)),
//!   connections, start values, what to record — into a [`Master`], every name resolved to a
//!   value reference and every buffer allocated;
//! - [`schedule`]: ordering the connections into Gauss–Seidel stages by the declared
//!   direct-feedthrough dependencies, or reporting the algebraic loop that prevents it;
//! - [`exchange`]: one communication step — transfer stage by stage, record, step — and the
//!   loop over them with the final exchange at t_end;
//! - [`run`]: running it — setup, start values, initialization, the loop, termination, reset.
//!
//! One run:
//! 1. `fmi2SetupExperiment` on every slave; start values and overrides set (Instantiated state).
//! 2. `fmi2EnterInitializationMode`; connected values propagated stage by stage;
//!    `fmi2ExitInitializationMode`.
//! 3. For k = 0 … N−1 with t_k = t_start + k·h (an integer step count, never accumulated):
//!    - Gauss–Seidel: per stage, get the connected outputs and set the inputs they feed (e.g.
//!      plant outputs → controller inputs, then controller outputs → plant inputs); record row
//!      k; `fmi2DoStep(t_k, h)` on every slave;
//!    - Jacobi: get every connected output, record row k, set every input, step every slave.
//! 4. At t_N = t_end: the same exchange once more (no step) and the final row.

pub mod build;
pub mod exchange;
pub mod run;
pub mod schedule;

use std::fmt;

use crate::observer::Grid;
use crate::slave::SlaveError;

pub use build::SystemBuilder;
pub use run::{Master, RunSummary};

/// Order in which the master exchanges values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Algorithm {
    /// Outputs are read and inputs set stage by stage in dependency order, so a slave with
    /// direct feedthrough sees its inputs at t_k before its outputs at t_k are read (default).
    #[default]
    GaussSeidel,
    /// All connected outputs are read before any input is set: every slave sees the others'
    /// outputs of the previous communication point.
    Jacobi,
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Algorithm::GaussSeidel => "gauss-seidel",
            Algorithm::Jacobi => "jacobi",
        })
    }
}

/// The settings of one run: start time, stop time, communication step size, tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    /// t_start (s).
    pub start: f64,
    /// t_end (s); `stop − start` must be a whole number of steps.
    pub stop: f64,
    /// h (s), > 0.
    pub step: f64,
    /// Relative tolerance passed to `fmi2SetupExperiment`, if any.
    pub tolerance: Option<f64>,
}

/// Relative tolerance when deciding whether a duration is a whole number of steps.
const GRID_TOLERANCE: f64 = 1e-6;

/// How many whole steps of `step` fit in `duration`, if it is (within 1e-6 of a step) a whole
/// number of them.
pub fn whole_steps(duration: f64, step: f64) -> Option<u64> {
    if !(step > 0.0 && step.is_finite() && duration.is_finite() && duration >= 0.0) {
        return None;
    }
    let n = (duration / step).round();
    ((duration / step - n).abs() <= GRID_TOLERANCE && n <= u64::MAX as f64).then_some(n as u64)
}

impl RunSettings {
    /// The communication grid, or an error if the times are not finite, the step is not
    /// positive, or `stop − start` is not a whole number of steps.
    pub fn grid(&self) -> Result<Grid, MasterError> {
        let bad = |m: String| Err(MasterError::Experiment(m));
        if !(self.start.is_finite() && self.stop.is_finite()) {
            return bad(format!(
                "start time {} and stop time {} must be finite",
                self.start, self.stop
            ));
        }
        if !(self.step > 0.0 && self.step.is_finite()) {
            return bad(format!(
                "step size {} must be positive and finite",
                self.step
            ));
        }
        if self.stop < self.start {
            return bad(format!(
                "stop time {} is before start time {}",
                self.stop, self.start
            ));
        }
        match whole_steps(self.stop - self.start, self.step) {
            Some(steps) => Ok(Grid {
                start: self.start,
                step: self.step,
                steps,
            }),
            None => bad(format!(
                "stop time − start time = {} is not a whole number of steps of {} s",
                self.stop - self.start,
                self.step
            )),
        }
    }
}

/// Why a system could not be built or a run failed.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    /// Two components with one name.
    #[error("duplicate component name {0:?}")]
    DuplicateComponent(String),
    /// A name that is not a component of the system.
    #[error("unknown component {name:?} (components: {known})")]
    UnknownComponent {
        /// The name given.
        name: String,
        /// The components there are, comma-separated.
        known: String,
    },
    /// A name that is not a variable of the component.
    #[error("component {component:?} ({model}) has no variable {variable:?}")]
    UnknownVariable {
        /// Component.
        component: String,
        /// Its model name.
        model: String,
        /// The name given.
        variable: String,
    },
    /// A connection that cannot be made (types, causalities, an input connected twice).
    #[error("connection {from} → {to}: {reason}")]
    BadConnection {
        /// `component.variable` of the source.
        from: String,
        /// `component.variable` of the target.
        to: String,
        /// What is wrong.
        reason: String,
    },
    /// A start value or override that cannot be applied.
    #[error("cannot set {target} = {value}: {reason}")]
    BadStartValue {
        /// `component.variable`.
        target: String,
        /// The value.
        value: String,
        /// Why.
        reason: String,
    },
    /// A cycle of connections through direct feedthrough (Gauss–Seidel cannot order it).
    #[error(
        "algebraic loop: {} (each output depends directly on the input before it; break the \
         loop, or use the Jacobi algorithm, which delays every connection by one step)",
        cycle.join(" → ")
    )]
    AlgebraicLoop {
        /// The variables around the loop, `component.variable`, starting and ending at the same
        /// output.
        cycle: Vec<String>,
    },
    /// Bad experiment settings.
    #[error("experiment: {0}")]
    Experiment(String),
    /// A slave call failed during the run.
    #[error("component {component:?}: {error} (at t = {time:?} s)")]
    Slave {
        /// Component name.
        component: String,
        /// Simulation time of the failure.
        time: f64,
        /// The failed call.
        error: SlaveError,
    },
    /// An observer could not write. (Not a `source`: the message already holds it, and a
    /// chain would print it twice.)
    #[error("writing results: {0}")]
    Observer(std::io::Error),
    /// The run was asked to stop (a [`StopFlag`](crate::stop::StopFlag) raised, e.g. by
    /// SIGINT) and stopped before the step from `time`; the slaves were terminated.
    #[error("stopped at t = {time:?} s before the end of the run")]
    Stopped {
        /// The communication point the run stopped at (rows before it were recorded).
        time: f64,
    },
    /// [`Master::run`] was called again without [`Master::reset`] in between.
    #[error("this system has already run: reset it (fmi2Reset) before running it again")]
    AlreadyRun,
}

impl From<std::io::Error> for MasterError {
    fn from(e: std::io::Error) -> Self {
        MasterError::Observer(e)
    }
}

/// A variable of a component, resolved to indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VarRef {
    /// Index of the component in the system.
    pub component: usize,
    /// Index of the variable in the component's [`SlaveDescription::variables`](crate::slave::SlaveDescription::variables).
    pub variable: usize,
}

/// A connection from an output to an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Connection {
    /// The output.
    pub from: VarRef,
    /// The input.
    pub to: VarRef,
}
