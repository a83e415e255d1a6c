//! Observers of the stepping loop (libcosim's "observer" role).
//!
//! The [`Master`](crate::master::Master) hands every observer the values of the recorded
//! variables at the communication points the observer [`wants`](Observer::wants); observers
//! write files, keep series in memory or drive a progress bar, and never influence the
//! simulation. [`crate::results`] holds the CSV writer and the in-memory series.

use std::io;

use fmi2::model_description::BaseType;

/// One recorded variable: a column of the results.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Component (instance) name.
    pub component: String,
    /// Variable name within the component.
    pub variable: String,
    /// Base type (Integer and Boolean values are reported as `f64`, `true` = 1).
    pub base_type: BaseType,
}

impl Column {
    /// `<component>.<variable>`, the CSV header label.
    pub fn label(&self) -> String {
        format!("{}.{}", self.component, self.variable)
    }
}

/// The communication grid of a run: t_k = `start` + k·`step`, k = 0 … `steps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// t_start.
    pub start: f64,
    /// h, the communication step size.
    pub step: f64,
    /// N, the number of steps; the last row is at k = N (t_end).
    pub steps: u64,
}

impl Grid {
    /// t_k = t_start + k·h (computed from the integer, never accumulated).
    pub fn time(&self, k: u64) -> f64 {
        self.start + k as f64 * self.step
    }

    /// t_end = t_N.
    pub fn end(&self) -> f64 {
        self.time(self.steps)
    }
}

/// Whether row k is one of those kept every `interval` steps (k = 0, interval, …) or the final
/// one (k = `last`, the grid's N): what an observer recording every `interval` steps wants.
#[inline]
pub fn wanted_every(k: u64, interval: u64, last: u64) -> bool {
    // `interval == 1` first: the common case, and the division costs more than the rest.
    interval == 1 || k.is_multiple_of(interval) || k == last
}

/// Something that watches a run.
pub trait Observer {
    /// Called once before the first row, with the recorded columns and the time grid.
    fn start(&mut self, columns: &[Column], grid: &Grid) -> io::Result<()>;

    /// Whether this observer wants the values at step `k` (k = `grid.steps` is the final row).
    fn wants(&self, k: u64) -> bool;

    /// The values of the columns (in [`start`](Self::start)'s order) at t_k; only called when
    /// [`wants`](Self::wants) said yes.
    fn record(&mut self, k: u64, time: f64, values: &[f64]) -> io::Result<()>;

    /// Called after every completed communication step k → k+1 (progress reporting).
    fn step_done(&mut self, _k: u64) {}

    /// Called once at the end, also when the run failed: flush and close.
    fn finish(&mut self) -> io::Result<()>;
}
