//! One communication step: transfer the connected values stage by stage, record a row for the
//! observers that want it, step every slave (`Exchange::steps`).
//!
//! Everything here was resolved and allocated by
//! [`SystemBuilder::build`](super::SystemBuilder::build): a `Stage` is a list of batched gets
//! (one per component and type: a precomputed value-reference list into a slice of
//! `Buffers`), the copies from outputs to the inputs they feed, and the batched sets. No name
//! lookup and no heap allocation per step (`tests/alloc.rs` counts). Every call goes through
//! the [`Slave`] trait.
//!
//! `#[inline(always)]` on the small per-batch functions: without it the loop costs 6403 instead
//! of 6185 instructions per step of the run measured (for example the repository's helicopter
//! system; callgrind, no per-step output; the in-process floor is 4908), i.e. 1.30× instead of
//! 1.26× the floor.

use fmi2::model_description::BaseType;

use super::MasterError;
use super::build::Component;
use crate::observer::{Grid, Observer};
use crate::slave::{Slave, SlaveError, SlaveResult};
use crate::stop::StopFlag;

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

/// Where a recorded value is: its type and index in the exchange's buffers, or in the recorder's.
#[derive(Debug, Clone, Copy)]
pub(super) enum Source {
    /// An output the exchange read at this communication point.
    Exchange(BaseType, usize),
    /// Read by the recorder's own gets.
    Recorder(BaseType, usize),
}

/// The recorded variables: the outputs the exchange read are taken from its buffers, the others
/// read at the record point (one batched get per component and type) into the recorder's own;
/// then laid out as a row in column order.
#[derive(Debug)]
pub(super) struct Recorder {
    pub(super) gets: Batches,
    pub(super) buffers: Buffers,
    /// Per column, where its value is.
    pub(super) columns: Vec<Source>,
    pub(super) row: Vec<f64>,
}

impl Recorder {
    /// Read the recorded variables at t_k and hand row k to the observers that want it.
    fn record(
        &mut self,
        cs: &mut [Component],
        exchanged: &Buffers,
        k: u64,
        t: f64,
        observers: &mut [&mut dyn Observer],
    ) -> Result<(), MasterError> {
        self.gets.get_all(cs, &mut self.buffers, t)?;
        for (value, column) in self.row.iter_mut().zip(&self.columns) {
            *value = match *column {
                Source::Exchange(ty, i) => exchanged.number(ty, i),
                Source::Recorder(ty, i) => self.buffers.number(ty, i),
            };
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
    pub(super) fn initialize(&mut self, cs: &mut [Component], t: f64) -> Result<(), MasterError> {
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
                    self.recorder.record(cs, &self.buffers, k, t, observers)?;
                }
            }
            Some(all) => {
                all.get(cs, &mut self.buffers, t)?;
                if recording {
                    self.recorder.record(cs, &self.buffers, k, t, observers)?;
                }
                all.set(cs, &self.buffers, t)?;
            }
        }
        Ok(())
    }

    /// The N communication steps, then the exchange and the final row at t_end.
    pub(super) fn steps(
        &mut self,
        cs: &mut [Component],
        grid: &Grid,
        observers: &mut [&mut dyn Observer],
        stop: &StopFlag,
    ) -> Result<(), MasterError> {
        for k in 0..grid.steps {
            let t = grid.time(k);
            if stop.is_requested() {
                return Err(MasterError::Stopped { time: t });
            }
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

/// `map_err` for a failed call of component `c` at time `t`.
pub(super) fn fail(
    cs: &[Component],
    c: usize,
    time: f64,
) -> impl FnOnce(SlaveError) -> MasterError + '_ {
    move |error| MasterError::Slave {
        component: cs[c].name.clone(),
        time,
        error,
    }
}
