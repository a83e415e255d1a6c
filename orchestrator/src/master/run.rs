//! Running a built system: [`Master::run`] initializes the slaves, then per communication step
//! transfers the connected values stage by stage, records a row for the observers that want
//! it and steps every slave; a last exchange and row at t_end close the run.
//!
//! Everything the loop touches was resolved and allocated by
//! [`SystemBuilder::build`](super::SystemBuilder::build): each stage is a list of batched gets
//! (one per component and type, a precomputed value-reference list into a slice of
//! `Buffers`), the copies from outputs to inputs, and the batched sets. No name lookup and no
//! heap allocation per step (`tests/alloc.rs` counts). Every call goes through the
//! [`Slave`] trait.

use std::fmt;
use std::time::{Duration, Instant};

use fmi2::model_description::BaseType;

use super::build::{Component, check_start};
use super::{Algorithm, MasterError, RunSettings};
use crate::observer::{Column, Grid, Observer};
use crate::slave::{Slave, SlaveError, SlaveResult, Value};

/// The typed values of a communication point, one region per batch.
#[derive(Debug, Default)]
pub(super) struct Buffers {
    real: Vec<f64>,
    integer: Vec<i32>,
    boolean: Vec<bool>,
}

impl Buffers {
    /// Reserve `n` slots of type `ty`; returns the offset of the first.
    fn alloc(&mut self, ty: BaseType, n: usize) -> usize {
        fn grow<T: Clone>(v: &mut Vec<T>, n: usize, zero: T) -> usize {
            v.resize(v.len() + n, zero);
            v.len() - n
        }
        match ty {
            BaseType::Real => grow(&mut self.real, n, 0.0),
            BaseType::Integer => grow(&mut self.integer, n, 0),
            BaseType::Boolean => grow(&mut self.boolean, n, false),
            BaseType::String => unreachable!("String variables are neither connected nor recorded"),
        }
    }

    /// Slot `i` of type `ty`, as a number of the results (Booleans as 0 and 1).
    fn number(&self, ty: BaseType, i: usize) -> f64 {
        match ty {
            BaseType::Real => self.real[i],
            BaseType::Integer => f64::from(self.integer[i]),
            BaseType::Boolean => f64::from(u8::from(self.boolean[i])),
            BaseType::String => f64::NAN,
        }
    }
}

/// One batched get or set: variables of one component and type, and their region of
/// [`Buffers`].
#[derive(Debug)]
struct Batch {
    component: usize,
    ty: BaseType,
    vrs: Vec<u32>,
    offset: usize,
}

impl Batch {
    /// `fmi2Get*` of the batch into its region of `b`.
    #[inline(always)]
    fn get(&self, slave: &mut dyn Slave, b: &mut Buffers) -> SlaveResult {
        let r = self.offset..self.offset + self.vrs.len();
        match self.ty {
            BaseType::Real => slave.get_real(&self.vrs, &mut b.real[r]),
            BaseType::Integer => slave.get_integer(&self.vrs, &mut b.integer[r]),
            BaseType::Boolean => slave.get_boolean(&self.vrs, &mut b.boolean[r]),
            BaseType::String => Ok(()),
        }
    }

    /// `fmi2Set*` of the batch from its region of `b`.
    #[inline(always)]
    fn set(&self, slave: &mut dyn Slave, b: &Buffers) -> SlaveResult {
        let r = self.offset..self.offset + self.vrs.len();
        match self.ty {
            BaseType::Real => slave.set_real(&self.vrs, &b.real[r]),
            BaseType::Integer => slave.set_integer(&self.vrs, &b.integer[r]),
            BaseType::Boolean => slave.set_boolean(&self.vrs, &b.boolean[r]),
            BaseType::String => Ok(()),
        }
    }
}

/// Batches grouped by (component, type) in first-seen order, laid out in [`Buffers`] by
/// [`finish`](Self::finish).
#[derive(Debug, Default)]
pub(super) struct Batches(Vec<Batch>);

impl Batches {
    /// Add `vr` to the batch of (`component`, `ty`); returns (batch, position in it).
    pub(super) fn add(&mut self, component: usize, ty: BaseType, vr: u32) -> (usize, usize) {
        let b = match self
            .0
            .iter()
            .position(|b| b.component == component && b.ty == ty)
        {
            Some(b) => b,
            None => {
                self.0.push(Batch {
                    component,
                    ty,
                    vrs: Vec::new(),
                    offset: 0,
                });
                self.0.len() - 1
            }
        };
        self.0[b].vrs.push(vr);
        (b, self.0[b].vrs.len() - 1)
    }

    /// Allocate each batch's region in `buffers`.
    pub(super) fn finish(&mut self, buffers: &mut Buffers) {
        for b in &mut self.0 {
            b.offset = buffers.alloc(b.ty, b.vrs.len());
        }
    }

    /// Type and buffer index of position `i` of batch `b` (after [`finish`](Self::finish)).
    pub(super) fn slot(&self, (b, i): (usize, usize)) -> (BaseType, usize) {
        (self.0[b].ty, self.0[b].offset + i)
    }

    /// Get every batch, stopping at the first failure (at simulation time `t`).
    #[inline(always)]
    fn get_all(&self, cs: &mut [Component], b: &mut Buffers, t: f64) -> Result<(), MasterError> {
        for g in &self.0 {
            g.get(cs[g.component].slave.as_mut(), b)
                .map_err(fail(cs, g.component, t))?;
        }
        Ok(())
    }

    /// Set every batch, stopping at the first failure.
    #[inline(always)]
    fn set_all(&self, cs: &mut [Component], b: &Buffers, t: f64) -> Result<(), MasterError> {
        for s in &self.0 {
            s.set(cs[s.component].slave.as_mut(), b)
                .map_err(fail(cs, s.component, t))?;
        }
        Ok(())
    }
}

/// Connections transferred together: every get, the copies from each output's slot to the
/// slots of the inputs it feeds, then every set.
#[derive(Debug)]
pub(super) struct Stage {
    pub(super) gets: Batches,
    /// (type, from, to) indices into the buffers.
    pub(super) copies: Vec<(BaseType, usize, usize)>,
    pub(super) sets: Batches,
}

impl Stage {
    /// Get the outputs and copy them to the inputs' slots.
    #[inline(always)]
    fn get(&self, cs: &mut [Component], b: &mut Buffers, t: f64) -> Result<(), MasterError> {
        self.gets.get_all(cs, b, t)?;
        for &(ty, from, to) in &self.copies {
            match ty {
                BaseType::Real => b.real[to] = b.real[from],
                BaseType::Integer => b.integer[to] = b.integer[from],
                BaseType::Boolean => b.boolean[to] = b.boolean[from],
                BaseType::String => {}
            }
        }
        Ok(())
    }

    /// Set the inputs.
    #[inline(always)]
    fn set(&self, cs: &mut [Component], b: &Buffers, t: f64) -> Result<(), MasterError> {
        self.sets.set_all(cs, b, t)
    }
}

/// The recorded variables: read at the record point (one batched get per component and type)
/// into their own buffers, then laid out as a row in column order.
#[derive(Debug)]
pub(super) struct Recorder {
    pub(super) gets: Batches,
    pub(super) buffers: Buffers,
    /// Per column: type and index into `buffers`.
    pub(super) columns: Vec<(BaseType, usize)>,
    pub(super) row: Vec<f64>,
}

impl Recorder {
    /// Read the recorded variables at t_k and hand row k to the observers that want it.
    fn record(
        &mut self,
        cs: &mut [Component],
        k: u64,
        t: f64,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), MasterError> {
        self.gets.get_all(cs, &mut self.buffers, t)?;
        for (value, &(ty, i)) in self.row.iter_mut().zip(&self.columns) {
            *value = self.buffers.number(ty, i);
        }
        for o in observers.iter_mut() {
            if o.wants(k) {
                o.record(k, t, &self.row)?;
            }
        }
        Ok(())
    }
}

/// The exchange of a built system: stages, buffers and the recorder.
#[derive(Debug)]
pub(super) struct Exchange {
    /// Gauss–Seidel stages in dependency order (used at initialization by both algorithms; a
    /// single stage of every connection if Jacobi found a loop).
    pub(super) stages: Vec<Stage>,
    /// With Jacobi: every connection in one stage, recorded between its gets and its sets.
    pub(super) jacobi: Option<Stage>,
    pub(super) buffers: Buffers,
    pub(super) recorder: Recorder,
}

impl Exchange {
    /// Initialization: propagate the connections stage by stage (no row).
    fn initialize(&mut self, cs: &mut [Component], t: f64) -> Result<(), MasterError> {
        for stage in &self.stages {
            stage.get(cs, &mut self.buffers, t)?;
            stage.set(cs, &self.buffers, t)?;
        }
        Ok(())
    }

    /// Communication point k at t: transfer the connections and record row k if an observer
    /// wants it.
    fn communicate(
        &mut self,
        cs: &mut [Component],
        k: u64,
        t: f64,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), MasterError> {
        let recording = observers.iter().any(|o| o.wants(k));
        match &self.jacobi {
            None => {
                for stage in &self.stages {
                    stage.get(cs, &mut self.buffers, t)?;
                    stage.set(cs, &self.buffers, t)?;
                }
                if recording {
                    self.recorder.record(cs, k, t, observers)?;
                }
            }
            Some(all) => {
                all.get(cs, &mut self.buffers, t)?;
                if recording {
                    self.recorder.record(cs, k, t, observers)?;
                }
                all.set(cs, &self.buffers, t)?;
            }
        }
        Ok(())
    }

    /// The N communication steps, then the exchange and the final row at t_end.
    fn steps(
        &mut self,
        cs: &mut [Component],
        grid: &Grid,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), MasterError> {
        for k in 0..grid.steps {
            let t = grid.time(k);
            self.communicate(cs, k, t, observers)?;
            for c in 0..cs.len() {
                cs[c].slave.do_step(t, grid.step).map_err(fail(cs, c, t))?;
            }
            for o in observers.iter_mut() {
                o.step_done(k);
            }
        }
        self.communicate(cs, grid.steps, grid.end(), observers)
    }
}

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

/// `map_err` for a failed call of component `c` at time `t`.
fn fail(cs: &[Component], c: usize, time: f64) -> impl FnOnce(SlaveError) -> MasterError + '_ {
    move |error| MasterError::Slave {
        component: cs[c].name.clone(),
        time,
        error,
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
        self.exchange.steps(cs, grid, observers)?;
        let loop_time = loop_started.elapsed();
        self.last_time = t_end;
        for c in 0..cs.len() {
            cs[c].slave.terminate().map_err(fail(cs, c, t_end))?;
        }
        Ok(loop_time)
    }
}
