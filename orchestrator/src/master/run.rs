//! Running a built system: [`Master::run`] sets up and initializes the slaves (start values,
//! propagation of the connections), runs the communication steps of
//! [`exchange`](super::exchange) and terminates the slaves; [`Master::reset`] makes it ready for
//! another run with the same instances.

use std::fmt;
use std::time::{Duration, Instant};

use super::build::{Component, check_start};
use super::exchange::{Exchange, fail};
use super::{Algorithm, MasterError, RunSettings};
use crate::observer::{Column, Grid, Observer};
use crate::slave::Value;
use crate::stop::StopFlag;

/// What a finished run reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Communication steps taken (N).
    pub steps: u64,
    /// The grid.
    pub grid: Grid,
    /// Wall time of initialization, stepping and finishing the observers.
    pub wall_time: Duration,
    /// Wall time of the stepping loop alone: the N communication steps (exchange, record,
    /// `fmi2DoStep`) and the final exchange at t_end; initialization not included.
    pub loop_time: Duration,
    /// Wall time of finishing the observers after `fmi2Terminate` (flushing the CSV).
    /// `loop_time + finish_time` is how long the results took to be complete after
    /// initialization.
    pub finish_time: Duration,
}

/// A built system, ready to run.
///
/// A master runs once; [`reset`](Self::reset) (`fmi2Reset` on every slave) makes it ready for
/// another run with the same instances, e.g. the next scenario of a sweep. Start values given
/// with [`set_start`](Self::set_start) apply to the next run only.
pub struct Master {
    pub(super) algorithm: Algorithm,
    pub(super) components: Vec<Component>,
    pub(super) start_values: Vec<(usize, u32, Value)>,
    pub(super) exchange: Exchange,
    pub(super) columns: Vec<Column>,
    pub(super) connection_labels: Vec<(String, String)>,
    /// Start values for the next run only, applied after `start_values`.
    pub(super) run_start_values: Vec<(usize, u32, Value)>,
    /// Whether the slaves have been initialized since they were built or reset.
    pub(super) ran: bool,
    /// The time the slaves were last at (for an error of `reset`).
    pub(super) last_time: f64,
    /// Checked once per communication step (see [`Master::set_stop_flag`]).
    pub(super) stop: StopFlag,
}

impl fmt::Debug for Master {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Master")
            .field("algorithm", &self.algorithm)
            .field(
                "components",
                &self.components.iter().map(|c| &c.name).collect::<Vec<_>>(),
            )
            .field("connections", &self.connection_labels)
            .field("columns", &self.columns)
            .finish()
    }
}

impl Master {
    /// The recorded columns, in row order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The algorithm chosen at build time.
    pub fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// Names of the components, in order.
    pub fn component_names(&self) -> Vec<&str> {
        self.components.iter().map(|c| c.name.as_str()).collect()
    }

    /// The connections as `(from, to)` labels, in declaration order.
    pub fn connections(&self) -> &[(String, String)] {
        &self.connection_labels
    }

    /// Number of Gauss–Seidel stages (connections exchanged together).
    pub fn stage_count(&self) -> usize {
        self.exchange.stages.len()
    }

    /// The index of the component named `name`.
    pub fn component_index(&self, name: &str) -> Option<usize> {
        self.components.iter().position(|c| c.name == name)
    }

    /// Set `component.variable` to `value` for the next run only, after (and winning over) the
    /// start values given to the [`SystemBuilder`](super::SystemBuilder); a later call for the same variable replaces
    /// an earlier one. Checked like [`SystemBuilder::set_start`](super::SystemBuilder::set_start). Cleared by
    /// [`reset`](Self::reset).
    pub fn set_start(
        &mut self,
        component: &str,
        variable: &str,
        value: Value,
    ) -> Result<(), MasterError> {
        let c = self
            .component_index(component)
            .ok_or_else(|| MasterError::UnknownComponent {
                name: component.to_owned(),
                known: self.component_names().join(", "),
            })?;
        let info = self.components[c].slave.description();
        let v = info
            .variable(variable)
            .ok_or_else(|| MasterError::UnknownVariable {
                component: component.to_owned(),
                model: info.model_name.clone(),
                variable: variable.to_owned(),
            })?;
        check_start(&format!("{component}.{variable}"), v, &value)?;
        let vr = v.value_reference;
        let ty = v.base_type;
        self.run_start_values
            .retain(|(rc, rvr, rv)| !(*rc == c && *rvr == vr && rv.base_type() == ty));
        self.run_start_values.push((c, vr, value));
        Ok(())
    }

    /// Drop the start values given with [`set_start`](Self::set_start) since the last reset.
    pub fn clear_run_start_values(&mut self) {
        self.run_start_values.clear();
    }

    /// Watch `flag` during runs: when it is raised, the run stops at the next communication
    /// step boundary (rows before it recorded and finished), terminates the slaves and returns
    /// [`MasterError::Stopped`].
    pub fn set_stop_flag(&mut self, flag: StopFlag) {
        self.stop = flag;
    }

    /// Whether the master has run (initialized its slaves) since it was built or reset.
    pub fn has_run(&self) -> bool {
        self.ran
    }

    /// `fmi2Reset` on every slave: back to the Instantiated state with the FMUs' start values,
    /// ready for another [`run`](Self::run) with the same instances. The start values given
    /// to the builder are applied again by that run; those of [`set_start`](Self::set_start)
    /// are dropped.
    pub fn reset(&mut self) -> Result<(), MasterError> {
        self.run_start_values.clear();
        for c in 0..self.components.len() {
            self.components[c]
                .slave
                .reset()
                .map_err(fail(&self.components, c, self.last_time))?;
        }
        self.ran = false;
        Ok(())
    }
    /// Run the experiment, reporting rows to `observers`. On failure the observers are finished
    /// (flushed) before the error is returned.
    pub fn run(
        &mut self,
        settings: &RunSettings,
        observers: &mut [&mut dyn Observer],
    ) -> Result<RunSummary, MasterError> {
        let grid = settings.grid()?;
        if self.ran {
            return Err(MasterError::AlreadyRun);
        }
        let started = Instant::now();
        for o in observers.iter_mut() {
            o.start(&self.columns, &grid)?;
        }
        self.ran = true;
        self.last_time = grid.start;
        let result = self.initialize_and_step(settings, &grid, observers);
        let finishing = Instant::now();
        let mut finish_error = None;
        for o in observers.iter_mut() {
            if let Err(e) = o.finish() {
                finish_error.get_or_insert(e);
            }
        }
        let finish_time = finishing.elapsed();
        let loop_time = result?;
        if let Some(e) = finish_error {
            return Err(e.into());
        }
        Ok(RunSummary {
            steps: grid.steps,
            grid,
            wall_time: started.elapsed(),
            loop_time,
            finish_time,
        })
    }

    /// The run after the observers started: initialization, the stepping loop,
    /// `fmi2Terminate`. Returns the loop's wall time.
    fn initialize_and_step(
        &mut self,
        settings: &RunSettings,
        grid: &Grid,
        observers: &mut [&mut dyn Observer],
    ) -> Result<Duration, MasterError> {
        let (t0, t_end) = (grid.start, grid.end());
        let cs = &mut self.components;
        for c in 0..cs.len() {
            let setup = cs[c]
                .slave
                .setup_experiment(t0, Some(t_end), settings.tolerance);
            setup.map_err(fail(cs, c, t0))?;
        }
        // The builder's start values, except those replaced for this run, then this run's.
        let replaced = |c: usize, vr: u32, v: &Value| {
            self.run_start_values
                .iter()
                .any(|(rc, rvr, rv)| (*rc, *rvr) == (c, vr) && rv.base_type() == v.base_type())
        };
        let builder_values = self
            .start_values
            .iter()
            .filter(|(c, vr, v)| !replaced(*c, *vr, v));
        for (c, vr, value) in builder_values.chain(&self.run_start_values) {
            cs[*c]
                .slave
                .set_value(*vr, value)
                .map_err(fail(cs, *c, t0))?;
        }
        for c in 0..cs.len() {
            cs[c]
                .slave
                .enter_initialization_mode()
                .map_err(fail(cs, c, t0))?;
        }
        self.exchange.initialize(cs, t0)?;
        for c in 0..cs.len() {
            cs[c]
                .slave
                .exit_initialization_mode()
                .map_err(fail(cs, c, t0))?;
        }
        let loop_started = Instant::now();
        if let Err(e) = self.exchange.steps(cs, grid, observers, &self.stop) {
            if let MasterError::Stopped { time } = e {
                // Asked to stop: leave the slaves terminated, as after a whole run.
                self.last_time = time;
                for c in cs.iter_mut() {
                    let _ = c.slave.terminate();
                }
            }
            return Err(e);
        }
        let loop_time = loop_started.elapsed();
        self.last_time = t_end;
        for c in 0..cs.len() {
            cs[c].slave.terminate().map_err(fail(cs, c, t_end))?;
        }
        Ok(loop_time)
    }
}
