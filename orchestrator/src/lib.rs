//! An FMI 2.0 co-simulation master: library and the `orchestrator` command line.
//!
//! The parts, in the spirit of libcosim:
//!
//! | module | role |
//! |---|---|
//! | [`slave`] | the abstract [`Slave`](slave::Slave) the master drives: batched get/set by value reference, initialization, `do_step`, state save/restore; [`SlaveDescription`](slave::SlaveDescription) describes its variables and direct-feedthrough dependencies |
//! | [`fmu_slave`] | [`FmuSlave`](fmu_slave::FmuSlave): a `Slave` over an FMU instance of [`fmi2::import`] |
//! | [`mock`] | in-process slaves given by closures, for tests |
//! | [`master`] | the fixed-step master of docs/design.md §5: [`build`](master::build) a system ([`SystemBuilder`](master::SystemBuilder)), [`schedule`](master::schedule) its stages (Gauss–Seidel ordered by feedthrough, algebraic loops reported; or Jacobi), [`run`](master::run) it ([`Master`](master::Master)); integer-step time |
//! | [`observer`] | what watches a run ([`Observer`](observer::Observer)) |
//! | [`results`] | the CSV writer and the in-memory [`TimeSeries`](results::TimeSeries) |
//! | [`output`] | output files written as `NAME.partial` and renamed when complete, whole records only, never through a planted symbolic link |
//! | [`stop`] | the flag that stops a run at its next step boundary |
//! | [`process`] | the `orchestrator` process: SIGINT/SIGTERM, an FMU calling `exit()`, its temporary folders |
//! | [`ssp`] | SSP 1.0 systems: read a `.ssp`/`.ssd`, [`pack_ssp`](ssp::pack_ssp) |
//! | [`system`] | from a file (`.ssp`, `.ssd`, `.fmu`) to a [`Master`](master::Master): FMUs opened, bindings and `--param` overrides applied, experiment settled |
//! | [`environment`] | the shape of a plant under a learning controller, discovered from the model descriptions: components, positions, states, actuator inputs, units |
//! | [`metrics`] | docs/design.md §6 metrics from full-resolution results, named after the discovered positions and inputs |
//! | [`plots`] | PNG plots of a learning on/off comparison, panels per position and input |
//! | [`sweep`] | many scenarios from a CSV table, in parallel (rayon; one instance set per worker, reset between scenarios), one metrics row each; shards for cluster job arrays and their merge; the Monte Carlo table generator |
//! | [`cli`] | the subcommands `run`, `info`, `validate`, `compare`, `pack-ssp`, `sweep`, `merge`, `montecarlo` |
//!
//! Data flows one way: a [`LoadedSystem`](system::LoadedSystem) builds a `Master`; the master steps the
//! slaves and hands rows to observers; metrics and plots are computed from the recorded series,
//! outside the loop.
//!
//! ```no_run
//! use orchestrator::master::Algorithm;
//! use orchestrator::results::{CsvWriter, TimeSeries};
//! use orchestrator::system::{ExperimentSettings, ParamOverride, LoadedSystem};
//! use orchestrator::environment::Environment;
//! use orchestrator::metrics::{self, MetricsSpec};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // For example the helicopter system of this repository.
//! let scenario = LoadedSystem::load("systems/helicopter.ssd".as_ref())?;
//! let env = Environment::of_system(&scenario, None, None)?; // plant, controller, positions
//! let experiment = scenario.run_settings(&ExperimentSettings::default())?; // 25 s, h = 1 ms
//! let off = ParamOverride::parse("controller.learning=false")?;
//! let mut master = scenario.build(Algorithm::GaussSeidel, std::slice::from_ref(&off), false)?;
//! let mut csv = CsvWriter::create("results/learning_off.csv".as_ref(), 10)?; // every 10 ms
//! let mut series = TimeSeries::new(); // every step, for the metrics
//! master.run(&experiment, &mut [&mut csv, &mut series])?;
//! let spec = MetricsSpec::for_scenario(&scenario, &[off], &env);
//! let m = metrics::compute(&series, &spec)?;
//! for (key, value) in m.rows() {
//!     println!("{key} {value:.3}");
//! }
//! # Ok(()) }
//! ```
//!
//! Invariants of the stepping loop: t_k = t_start + k·h from the integer k; no name lookup and
//! no heap allocation per step (value references resolved and buffers allocated by
//! [`SystemBuilder::build`](master::SystemBuilder::build); `tests/alloc.rs` counts); one
//! batched get or set per component and type and stage, and one get per component and type for
//! a recorded row; every call through the [`Slave`](slave::Slave) trait; observers are finished
//! (flushed) on failure too, so results written before an error are kept. A
//! [`Master`](master::Master) can be [`reset`](master::Master::reset) (`fmi2Reset`) and run
//! again, which is how a [`sweep`] reuses one instance set per worker.

#![warn(missing_docs)]

pub mod cli;
pub mod environment;
pub mod fmu_slave;
pub mod master;
pub mod metrics;
pub mod mock;
pub mod observer;
pub mod output;
pub mod plots;
pub mod process;
pub mod results;
pub mod slave;
pub mod ssp;
pub mod stop;
pub mod sweep;
pub mod system;
