//! Parameter sweeps: many scenarios of one system, run in parallel, one metrics row each.
//!
//! A scenario table ([`ScenarioTable`], a CSV file) has a `name` column and one column per
//! parameter, `component.variable`; each row is one scenario, its cells parsed by the variable's
//! declared type like `--param` (an empty cell leaves the parameter as the system sets it).
//! [`run_sweep`] runs the scenarios on a rayon thread pool: the FMUs are opened (extracted and
//! loaded) once per sweep by [`LoadedSystem::load`]; each worker instantiates one set of instances
//! the first time it needs them and resets them (`fmi2Reset`) between its scenarios. Every
//! scenario's results are kept in memory at full resolution and reduced to the docs/design.md §6
//! metrics; a scenario that fails (a value that does not parse or that the FMU refuses, an FMU
//! error during the run) is reported with its error and does not stop the others.
//!
//! [`write_summary`] writes one row per scenario, in scenario order:
//! `index,name,status,error,<the table's parameter columns>,<the metric columns>,wall_s`, where
//! `index` is the scenario's 0-based position in the table, `status` is `ok` or `failed`,
//! `error` is empty when ok, the parameter cells are as given, the metrics are empty for a
//! failed scenario, and `wall_s` (the only timing column) is the scenario's wall time.
//!
//! A [`Shard`] `K/N` selects the scenarios whose index ≡ K−1 (mod N), so a cluster scheduler
//! can spread a sweep over machines; [`merge`] joins the shards' summaries back into scenario
//! order, checking that they have the same columns and that every index appears exactly once.
//! The merged file equals the unsharded summary byte for byte except the `wall_s` column.
//!
//! [`montecarlo_table`] writes a reproducible Monte Carlo table over the mismatch factors the
//! controller declares ([`mismatch_factors`]), around the values the system binds.

use std::collections::HashMap;
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use fmi2::model_description::BaseType;

use crate::environment::Environment;
use crate::master::{Algorithm, Master, RunSettings};
use crate::metrics::{self, Metrics, MetricsSpec};
use crate::observer::Observer;
use crate::output::OutputFile;
use crate::results::{CsvWriter, TimeSeries, write_f64};
use crate::slave::Value;
use crate::stop::StopFlag;
use crate::system::{LoadedSystem, ParamOverride};

/// The column of the scenario table that names each scenario.
pub const NAME_COLUMN: &str = "name";
/// The summary's timing column (the only column that differs between two runs of a sweep).
pub const TIMING_COLUMN: &str = "wall_s";
/// The summary's leading columns, before the parameter columns.
pub const LEADING_COLUMNS: [&str; 4] = ["index", "name", "status", "error"];
/// File name of an unsharded summary in the output folder.
pub const SUMMARY_FILE: &str = "summary.csv";

/// Why a sweep or a merge could not be done (a failing scenario is not an error: it is a row of
/// the summary).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The scenario table is malformed or does not fit the system (a usage error).
    #[error("{}:{line}: {message}", path.display())]
    Table {
        /// The table.
        path: PathBuf,
        /// 1-based line (0: the file as a whole).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// Bad sweep settings (a usage error): `--shard`, `--jobs`, components.
    #[error("{0}")]
    Settings(String),
    /// Summaries that cannot be merged.
    #[error("merge: {0}")]
    Merge(String),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The thread pool could not be started.
    #[error("cannot start the thread pool: {0}")]
    Pool(String),
}

impl SweepError {
    /// Whether this is a mistake in the arguments or the scenario table (exit code 2).
    pub fn is_usage(&self) -> bool {
        matches!(self, SweepError::Table { .. } | SweepError::Settings(_))
    }
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_owned(),
        source,
    }
}

fn csv_io(path: &Path, e: csv::Error) -> SweepError {
    let line = e.position().map_or(0, |p| p.line());
    let message = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(source) => SweepError::Io {
            path: path.to_owned(),
            source,
        },
        _ => SweepError::Table {
            path: path.to_owned(),
            line,
            message,
        },
    }
}

/// One scenario of a table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioRow {
    /// 0-based position in the table (the summary's `index`).
    pub index: usize,
    /// The `name` cell: unique, usable as a file name.
    pub name: String,
    /// One cell per parameter column (trimmed; empty = not overridden).
    pub values: Vec<String>,
    /// 1-based line in the file.
    pub line: u64,
}

/// A scenario table: a CSV file with a `name` column and `component.variable` columns.
///
/// Fields are trimmed; lines starting with `#` are comments; quoting follows RFC 4180.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioTable {
    /// Where it was read from (for messages).
    pub path: PathBuf,
    /// The parameter columns (`component.variable`), in file order, without `name`.
    pub columns: Vec<String>,
    /// The scenarios, in file order.
    pub scenarios: Vec<ScenarioRow>,
}

/// Whether `name` can be a file name `<name>.csv` in the output folder.
fn name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty")
    } else if name.starts_with('.') {
        Some("starts with a dot")
    } else if name.contains(['/', '\\']) {
        Some("contains a path separator")
    } else if name.chars().any(char::is_control) {
        Some("contains a control character")
    } else {
        None
    }
}

impl ScenarioTable {
    /// Read and check a table: a `name` column, no duplicate or empty column names, every row
    /// with a unique, file-name-safe name.
    pub fn read(path: &Path) -> Result<ScenarioTable, SweepError> {
        let text = std::fs::read(path).map_err(io_error(path))?;
        ScenarioTable::parse(&text, path)
    }

    /// [`read`](Self::read) from bytes; `path` is only used in messages.
    pub fn parse(text: &[u8], path: &Path) -> Result<ScenarioTable, SweepError> {
        let table_err = |line: u64, message: String| SweepError::Table {
            path: path.to_owned(),
            line,
            message,
        };
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(text);
        let header = reader.headers().map_err(|e| csv_io(path, e))?.clone();
        let header_line = header.position().map_or(1, |p| p.line());
        let mut name_at = None;
        let mut columns = Vec::new();
        let mut column_at = Vec::new();
        for (i, h) in header.iter().enumerate() {
            if h == NAME_COLUMN {
                if name_at.is_some() {
                    return Err(table_err(header_line, "two name columns".into()));
                }
                name_at = Some(i);
            } else if h.is_empty() {
                return Err(table_err(
                    header_line,
                    format!("column {} has no name", i + 1),
                ));
            } else if columns.iter().any(|c| c == h) {
                return Err(table_err(
                    header_line,
                    format!("column {h:?} appears twice"),
                ));
            } else {
                columns.push(h.to_owned());
                column_at.push(i);
            }
        }
        let Some(name_at) = name_at else {
            return Err(table_err(
                header_line,
                format!(
                    "no {NAME_COLUMN:?} column (the header must be name,component.variable,…; \
                     got {:?})",
                    header.iter().collect::<Vec<_>>().join(",")
                ),
            ));
        };
        let mut scenarios: Vec<ScenarioRow> = Vec::new();
        let mut seen: HashMap<String, u64> = HashMap::new();
        for record in reader.records() {
            let record = record.map_err(|e| csv_io(path, e))?;
            let line = record.position().map_or(0, |p| p.line());
            let name = record.get(name_at).unwrap_or("").to_owned();
            if let Some(problem) = name_problem(&name) {
                return Err(table_err(
                    line,
                    format!("scenario name {name:?} {problem} (names are used as file names)"),
                ));
            }
            if let Some(first) = seen.insert(name.clone(), line) {
                return Err(table_err(
                    line,
                    format!("scenario name {name:?} is used twice (first on line {first})"),
                ));
            }
            scenarios.push(ScenarioRow {
                index: scenarios.len(),
                name,
                values: column_at
                    .iter()
                    .map(|&i| record.get(i).unwrap_or("").to_owned())
                    .collect(),
                line,
            });
        }
        Ok(ScenarioTable {
            path: path.to_owned(),
            columns,
            scenarios,
        })
    }
}

/// One of N interleaved slices of a sweep: scenarios whose index ≡ K−1 (mod N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, 1-based.
    pub k: usize,
    /// N ≥ 1.
    pub n: usize,
}

impl Shard {
    /// Whether the scenario with 0-based `index` belongs to this shard.
    pub fn contains(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }

    /// The summary's file name: `summary.shard-K-of-N.csv`.
    pub fn summary_file(&self) -> String {
        format!("summary.shard-{}-of-{}.csv", self.k, self.n)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// `K/N` with 1 ≤ K ≤ N.
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("{s:?} is not a shard K/N with 1 ≤ K ≤ N (e.g. 3/8)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Master algorithm.
    pub algorithm: Algorithm,
    /// The experiment, the same for every scenario.
    pub experiment: RunSettings,
    /// Overrides applied to every scenario, before the table's values (which win).
    pub overrides: Vec<ParamOverride>,
    /// Worker threads (each with its own FMU instances), ≥ 1.
    pub jobs: usize,
    /// Run only this slice of the table.
    pub shard: Option<Shard>,
    /// Write each scenario's results to `<folder>/<name>.csv`, a row every so many steps.
    pub keep_results: Option<(PathBuf, u64)>,
    /// The loop's shape, for the metrics ([`Environment::of_system`]).
    pub env: Environment,
    /// Ask the FMUs to log everything.
    pub debug_logging: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// When raised, running scenarios stop at their next step boundary (failed, "stopped at
    /// t = …") and no further scenario starts; [`run_sweep`] returns the outcomes of those that
    /// ran.
    pub stop: StopFlag,
}

/// What became of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The scenario's 0-based index in the table.
    pub index: usize,
    /// Its name.
    pub name: String,
    /// Its parameter cells, as given.
    pub values: Vec<String>,
    /// Its metrics, or why it failed (one line).
    pub result: Result<Metrics, String>,
    /// Its wall time on its worker (instantiation or reset, initialization, run, metrics).
    pub wall_time: Duration,
}

/// A parameter column resolved against the system.
#[derive(Debug, Clone)]
struct ResolvedColumn {
    label: String,
    component: String,
    variable: String,
    base_type: BaseType,
}

/// Check `table`'s columns against `scenario`: each must name a variable the master may set.
fn resolve_columns(
    scenario: &LoadedSystem,
    table: &ScenarioTable,
) -> Result<Vec<ResolvedColumn>, SweepError> {
    table
        .columns
        .iter()
        .map(|label| {
            let (i, variable) =
                scenario
                    .resolve_settable(label)
                    .map_err(|message| SweepError::Table {
                        path: table.path.clone(),
                        line: 1,
                        message: format!("column {label:?}: {message}"),
                    })?;
            let c = &scenario.components[i];
            let base_type = c.info.variable(&variable).expect("resolved").base_type;
            Ok(ResolvedColumn {
                label: label.clone(),
                component: c.name.clone(),
                variable,
                base_type,
            })
        })
        .collect()
}

/// An error as one line: its lines trimmed and joined with ` | `.
fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" | ")
}

/// Run one scenario on this worker's `master` (built on first use, reset when it has run).
fn run_one(
    scenario: &LoadedSystem,
    opts: &SweepOptions,
    columns: &[ResolvedColumn],
    row: &ScenarioRow,
    master: &mut Option<Master>,
) -> Result<Metrics, String> {
    let mut values = Vec::new();
    let mut overrides = opts.overrides.clone();
    for (col, cell) in columns.iter().zip(&row.values) {
        if cell.is_empty() {
            continue;
        }
        let value = Value::parse(col.base_type, cell).map_err(|m| format!("{}: {m}", col.label))?;
        values.push((col, value));
        overrides.push(ParamOverride {
            given: format!("{}={cell}", col.label),
            name: col.label.clone(),
            value: cell.clone(),
        });
    }
    if let Some(m) = master.as_mut()
        && m.has_run()
        && let Err(e) = m.reset()
    {
        log::info!("{}: reset failed ({e}); instantiating again", row.name);
        *master = None;
    }
    if master.is_none() {
        *master = Some(
            scenario
                .build(opts.algorithm, &opts.overrides, opts.debug_logging)
                .map_err(|e| e.to_string())?,
        );
    }
    let m = master.as_mut().expect("built above");
    m.set_stop_flag(opts.stop.clone());
    m.clear_run_start_values(); // a scenario that failed before its run may have left some
    for (col, value) in values {
        m.set_start(&col.component, &col.variable, value)
            .map_err(|e| e.to_string())?;
    }
    let mut series = TimeSeries::new();
    let mut csv = match &opts.keep_results {
        Some((dir, every)) => {
            let path = dir.join(format!("{}.csv", row.name));
            Some(
                CsvWriter::create(&path, *every)
                    .map_err(|e| format!("cannot write {}: {e}", path.display()))?,
            )
        }
        None => None,
    };
    let mut observers: Vec<&mut dyn Observer> = vec![&mut series];
    if let Some(c) = csv.as_mut() {
        observers.push(c);
    }
    m.run(&opts.experiment, &mut observers)
        .map_err(|e| e.to_string())?;
    let spec = MetricsSpec::for_scenario(scenario, &overrides, &opts.env);
    metrics::compute(&series, &spec).map_err(|e| e.to_string())
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// The first component whose FMU can be instantiated only once per process, if any.
pub fn once_per_process(scenario: &LoadedSystem) -> Option<&str> {
    scenario
        .components
        .iter()
        .find(|c| {
            c.fmu
                .model_description()
                .co_simulation
                .as_ref()
                .is_some_and(|cs| cs.can_be_instantiated_only_once_per_process)
        })
        .map(|c| c.name.as_str())
}

/// How many workers a sweep of `scenarios` scenarios with `--jobs jobs` uses: no more than
/// there are scenarios (at least one), and one if an FMU of the system can be instantiated only
/// once per process (shards, i.e. processes, spread such a sweep).
pub fn worker_count(scenario: &LoadedSystem, jobs: usize, scenarios: usize) -> usize {
    let workers = jobs.min(scenarios).max(1);
    if once_per_process(scenario).is_some() {
        1
    } else {
        workers
    }
}

/// Run the scenarios of `table` (those of `opts.shard`, if set) on `opts.jobs` workers.
/// Returns their outcomes in table order. Fails only on a table that does not fit the system
/// or bad settings; failing scenarios are outcomes with an error.
pub fn run_sweep(
    scenario: &LoadedSystem,
    table: &ScenarioTable,
    opts: &SweepOptions,
) -> Result<Vec<Outcome>, SweepError> {
    if opts.jobs == 0 {
        return Err(SweepError::Settings("--jobs must be at least 1".into()));
    }
    for (role, name) in [
        ("plant", &opts.env.plant),
        ("controller", &opts.env.controller),
    ] {
        if scenario.component(name).is_none() {
            return Err(SweepError::Settings(format!(
                "{} has no {role} component {name:?}; the metrics need it",
                scenario.path.display(),
            )));
        }
    }
    let columns = resolve_columns(scenario, table)?;
    // The shared overrides must apply (unknown names and bad values are usage errors).
    for p in &opts.overrides {
        scenario
            .resolve_param(p)
            .map_err(|e| SweepError::Settings(e.to_string()))?;
    }
    let selected: Vec<&ScenarioRow> = table
        .scenarios
        .iter()
        .filter(|r| opts.shard.is_none_or(|s| s.contains(r.index)))
        .collect();
    if let Some((dir, _)) = &opts.keep_results {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    }
    let workers = worker_count(scenario, opts.jobs, selected.len());
    if let Some(c) = once_per_process(scenario)
        && opts.jobs.min(selected.len()) > 1
    {
        log::warn!(
            "component {c:?} can be instantiated only once per process: the sweep runs on one \
             worker (use --shard to spread it over processes)"
        );
    }
    let bar = if opts.progress && !selected.is_empty() {
        let bar = indicatif::ProgressBar::new(selected.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:40}] {pos}/{len} scenarios ({eta} left)",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_message("sweep");
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .thread_name(|i| format!("sweep-{i}"))
        .build()
        .map_err(|e| SweepError::Pool(e.to_string()))?;
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Outcome>>> = selected.iter().map(|_| Mutex::new(None)).collect();
    // Every worker of the pool takes the next scenario until none is left, on its own instances.
    pool.broadcast(|_| {
        let mut master: Option<Master> = None;
        loop {
            if opts.stop.is_requested() {
                break;
            }
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(row) = selected.get(i) else { break };
            let started = Instant::now();
            let result = catch_unwind(AssertUnwindSafe(|| {
                run_one(scenario, opts, &columns, row, &mut master)
            }))
            .unwrap_or_else(|p| {
                master = None;
                Err(format!("internal error: {}", panic_message(&*p)))
            });
            let wall_time = started.elapsed();
            match &result {
                Ok(_) => log::info!(
                    "scenario {} ({}): ok in {:.3} s",
                    row.index,
                    row.name,
                    wall_time.as_secs_f64()
                ),
                Err(e) => log::warn!("scenario {} ({}) failed: {e}", row.index, row.name),
            }
            let outcome = Outcome {
                index: row.index,
                name: row.name.clone(),
                values: row.values.clone(),
                result: result.map_err(|e| one_line(&e)),
                wall_time,
            };
            *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(outcome);
            bar.inc(1);
        }
    });
    bar.finish_and_clear();
    let outcomes: Vec<Outcome> = slots
        .into_iter()
        .filter_map(|s| s.into_inner().unwrap_or_else(|e| e.into_inner()))
        .collect();
    assert!(
        outcomes.len() == selected.len() || opts.stop.is_requested(),
        "every selected scenario was run"
    );
    Ok(outcomes)
}

/// The summary header for a table with these parameter `columns` and these metric columns
/// ([`metrics::column_names`]).
pub fn summary_header(columns: &[String], metric_columns: &[String]) -> Vec<String> {
    LEADING_COLUMNS
        .iter()
        .map(|s| (*s).to_owned())
        .chain(columns.iter().cloned())
        .chain(metric_columns.iter().cloned())
        .chain([TIMING_COLUMN.to_owned()])
        .collect()
}

fn number(x: f64) -> String {
    let mut b = Vec::with_capacity(24);
    write_f64(&mut b, x);
    String::from_utf8(b).expect("ASCII")
}

/// The summary row of an outcome (see the module documentation), with `metric_columns`
/// empty cells for a failed scenario.
pub fn summary_record(o: &Outcome, metric_columns: usize) -> Vec<String> {
    let mut r = vec![o.index.to_string(), o.name.clone()];
    match &o.result {
        Ok(_) => r.extend(["ok".to_owned(), String::new()]),
        Err(e) => r.extend(["failed".to_owned(), e.clone()]),
    }
    r.extend(o.values.iter().cloned());
    match &o.result {
        Ok(m) => r.extend(m.columns().into_iter().map(|(name, v)| {
            if name == "n_steps" {
                m.n_steps.to_string()
            } else {
                number(v)
            }
        })),
        Err(_) => r.extend((0..metric_columns).map(|_| String::new())),
    }
    r.push(format!("{:.6}", o.wall_time.as_secs_f64()));
    r
}

/// Write the summary of `outcomes` (in their order) for a table with these parameter
/// `columns` and these `metric_columns` ([`metrics::column_names`]) to `path`, creating its
/// folder (see [`crate::output`]: never through a symbolic link).
pub fn write_summary(
    path: &Path,
    columns: &[String],
    metric_columns: &[String],
    outcomes: &[Outcome],
) -> Result<(), SweepError> {
    write_summary_file(path, columns, metric_columns, outcomes, true).map(|_| ())
}

/// [`write_summary`] for a sweep that did not run every scenario: left as `path.partial`
/// (returned), so that it is not mistaken for the whole sweep's summary.
pub fn write_incomplete_summary(
    path: &Path,
    columns: &[String],
    metric_columns: &[String],
    outcomes: &[Outcome],
) -> Result<PathBuf, SweepError> {
    write_summary_file(path, columns, metric_columns, outcomes, false)
}

fn write_summary_file(
    path: &Path,
    columns: &[String],
    metric_columns: &[String],
    outcomes: &[Outcome],
    complete: bool,
) -> Result<PathBuf, SweepError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(summary_header(columns, metric_columns))
        .map_err(|e| csv_io(path, e))?;
    for o in outcomes {
        w.write_record(summary_record(o, metric_columns.len()))
            .map_err(|e| csv_io(path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| SweepError::Io {
        path: path.to_owned(),
        source: std::io::Error::other(e.to_string()),
    })?;
    write_output(path, &bytes, complete)
}

/// Write `bytes` to the output `path`, committed (renamed to `path`) if `complete`.
fn write_output(path: &Path, bytes: &[u8], complete: bool) -> Result<PathBuf, SweepError> {
    let mut out = OutputFile::create(path).map_err(io_error(path))?;
    out.write_records(bytes).map_err(io_error(path))?;
    if complete {
        out.commit().map_err(io_error(path))
    } else {
        Ok(out.path().to_owned())
    }
}

/// What [`merge`] joined.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MergeReport {
    /// Scenarios in the merged summary.
    pub scenarios: usize,
    /// Of which failed.
    pub failed: usize,
}

/// Join shard summaries (`inputs`, any order) into one summary in scenario order at `out`.
///
/// Checks: every input has the same header, with an `index` column; every index is a number
/// that appears exactly once; together they are 0 … n−1. With `expected`, also that n is the
/// table's number of scenarios and each index has the table's name.
pub fn merge(
    inputs: &[PathBuf],
    out: &Path,
    expected: Option<&ScenarioTable>,
) -> Result<MergeReport, SweepError> {
    let bad = |m: String| SweepError::Merge(m);
    let Some(first) = inputs.first() else {
        return Err(bad("no summary to merge".into()));
    };
    let mut header: Option<csv::StringRecord> = None;
    let mut rows: Vec<(usize, csv::StringRecord)> = Vec::new();
    let mut seen: HashMap<usize, (PathBuf, u64)> = HashMap::new();
    for path in inputs {
        let mut reader = csv::ReaderBuilder::new()
            .from_path(path)
            .map_err(|e| csv_io(path, e))?;
        let h = reader.headers().map_err(|e| csv_io(path, e))?.clone();
        match &header {
            None => {
                for (i, want) in LEADING_COLUMNS.iter().enumerate() {
                    if h.get(i) != Some(want) {
                        return Err(bad(format!(
                            "{} is not a sweep summary: column {} is {:?}, expected {want:?} \
                             (header {:?})",
                            path.display(),
                            i + 1,
                            h.get(i).unwrap_or(""),
                            h.iter().collect::<Vec<_>>().join(",")
                        )));
                    }
                }
                header = Some(h);
            }
            Some(h0) if *h0 != h => {
                let at = h0
                    .iter()
                    .zip(h.iter())
                    .position(|(a, b)| a != b)
                    .unwrap_or(h0.len().min(h.len()));
                return Err(bad(format!(
                    "{} and {} have different columns: column {} is {:?} in the first and {:?} \
                     in the second ({} and {} columns); merge only shards of one sweep",
                    first.display(),
                    path.display(),
                    at + 1,
                    h0.get(at).unwrap_or("(none)"),
                    h.get(at).unwrap_or("(none)"),
                    h0.len(),
                    h.len()
                )));
            }
            Some(_) => {}
        }
        for record in reader.records() {
            let record = record.map_err(|e| csv_io(path, e))?;
            let line = record.position().map_or(0, |p| p.line());
            let index: usize = record.get(0).unwrap_or("").parse().map_err(|_| {
                bad(format!(
                    "{}:{line}: index {:?} is not a number",
                    path.display(),
                    record.get(0).unwrap_or("")
                ))
            })?;
            if let Some((p0, l0)) = seen.insert(index, (path.clone(), line)) {
                return Err(bad(format!(
                    "scenario index {index} ({}) appears twice: {}:{l0} and {}:{line} (a shard \
                     given twice, or shards of different --shard N?)",
                    record.get(1).unwrap_or(""),
                    p0.display(),
                    path.display()
                )));
            }
            rows.push((index, record));
        }
    }
    rows.sort_by_key(|(i, _)| *i);
    let missing: Vec<usize> = {
        let mut m = Vec::new();
        let mut want = 0;
        for (i, _) in &rows {
            while want < *i {
                m.push(want);
                want += 1;
            }
            want = i + 1;
        }
        if let Some(t) = expected {
            m.extend(want..t.scenarios.len());
        }
        m
    };
    if !missing.is_empty() {
        let shown: Vec<String> = missing.iter().take(10).map(ToString::to_string).collect();
        return Err(bad(format!(
            "{} scenario index(es) missing: {}{} (is a shard missing?)",
            missing.len(),
            shown.join(", "),
            if missing.len() > 10 { ", …" } else { "" }
        )));
    }
    if let Some(t) = expected {
        if rows.len() != t.scenarios.len() {
            return Err(bad(format!(
                "{} scenarios in the summaries, {} in {}",
                rows.len(),
                t.scenarios.len(),
                t.path.display()
            )));
        }
        for ((i, r), s) in rows.iter().zip(&t.scenarios) {
            if r.get(1) != Some(s.name.as_str()) {
                return Err(bad(format!(
                    "scenario {i} is {:?} in the summaries but {:?} in {}",
                    r.get(1).unwrap_or(""),
                    s.name,
                    t.path.display()
                )));
            }
        }
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header.as_ref().expect("one input read"))
        .map_err(|e| csv_io(out, e))?;
    let mut failed = 0;
    for (_, r) in &rows {
        if r.get(2) != Some("ok") {
            failed += 1;
        }
        w.write_record(r).map_err(|e| csv_io(out, e))?;
    }
    let bytes = w.into_inner().map_err(|e| SweepError::Io {
        path: out.to_owned(),
        source: std::io::Error::other(e.to_string()),
    })?;
    write_output(out, &bytes, true)?;
    Ok(MergeReport {
        scenarios: rows.len(),
        failed,
    })
}

/// A limit on the last-5-s RMS tracking error of one position, or of every position without a
/// limit of its own (`--max-rms-last5s [POS=]LIMIT`), in the position's reported unit (degrees
/// for an angle).
#[derive(Debug, Clone, PartialEq)]
pub struct RmsLimit {
    /// The position it applies to; `None`: every position without a limit of its own.
    pub position: Option<String>,
    /// The limit.
    pub limit: f64,
}

impl FromStr for RmsLimit {
    type Err = String;

    fn from_str(s: &str) -> Result<RmsLimit, String> {
        let (position, value) = match s.split_once('=') {
            Some((p, v)) if !p.trim().is_empty() => (Some(p.trim().to_owned()), v),
            Some(_) => return Err(format!("{s:?}: a position name before '='")),
            None => (None, s),
        };
        let limit: f64 = value
            .trim()
            .parse()
            .map_err(|_| format!("{s:?}: the limit {value:?} is not a number"))?;
        if !(limit.is_finite() && limit >= 0.0) {
            return Err(format!("{s:?}: the limit must be finite and ≥ 0"));
        }
        Ok(RmsLimit { position, limit })
    }
}

/// How many scenarios of a sweep broke the limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Tally {
    /// The limits applied: `(metric key, limit)`, e.g. `("rms_err_q1_deg_last5s", 1.0)`.
    pub limits: Vec<(String, f64)>,
    /// Scenarios that ran (status ok).
    pub ok: usize,
    /// Of those, the ones with some position above its limit.
    pub above: usize,
    /// Of those that ran, the ones that crossed the barrier at some step
    /// (`frac_steps_constraint_violated` > 0).
    pub crossed: usize,
}

/// Count the `outcomes` above `limits` (a named limit wins over the unnamed one for its
/// position; a position with neither is not checked) and those that crossed the barrier. A
/// limit naming no position of `env` is a settings error.
pub fn tally(
    outcomes: &[Outcome],
    env: &Environment,
    limits: &[RmsLimit],
) -> Result<Tally, SweepError> {
    for l in limits {
        if let Some(p) = &l.position
            && !env.positions.iter().any(|q| &q.name == p)
        {
            return Err(SweepError::Settings(format!(
                "--max-rms-last5s {p}=…: no position {p:?} (positions: {})",
                env.positions
                    .iter()
                    .map(|q| q.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let applied: Vec<(String, f64)> = env
        .positions
        .iter()
        .filter_map(|p| {
            let own = limits
                .iter()
                .rev()
                .find(|l| l.position.as_ref() == Some(&p.name));
            let any = limits.iter().rev().find(|l| l.position.is_none());
            let limit = own.or(any)?.limit;
            Some((
                format!("rms_err_{}{}_last5s", p.name, p.metric_suffix()),
                limit,
            ))
        })
        .collect();
    let ran: Vec<&Metrics> = outcomes
        .iter()
        .filter_map(|o| o.result.as_ref().ok())
        .collect();
    let above = ran
        .iter()
        .filter(|m| {
            applied
                .iter()
                .any(|(key, limit)| m.get(key).is_some_and(|v| v > *limit || v.is_nan()))
        })
        .count();
    let crossed = ran
        .iter()
        .filter(|m| {
            m.get("frac_steps_constraint_violated")
                .is_some_and(|f| f > 0.0)
        })
        .count();
    Ok(Tally {
        limits: applied,
        ok: ran.len(),
        above,
        crossed,
    })
}

/// The prefix of the controller's mismatch factors (docs/design.md §11: `mismatch.<p>`).
pub const MISMATCH_PREFIX: &str = "mismatch.";

/// The mismatch factors of `controller` a Monte Carlo varies, with their nominal values: those
/// the system file binds, in its order (its scenario's mismatch; the rest stay at the FMU's
/// value), or every Real parameter `mismatch.*` the controller declares, in declaration order
/// and at its start value, when the system binds none.
pub fn mismatch_factors(
    system: &LoadedSystem,
    controller: &str,
) -> Result<Vec<(String, f64)>, SweepError> {
    let c = system.component(controller).ok_or_else(|| {
        SweepError::Settings(format!(
            "{} has no component {controller:?}",
            system.path.display()
        ))
    })?;
    let declared: Vec<&str> = c
        .info
        .variables
        .iter()
        .filter(|v| {
            v.name.starts_with(MISMATCH_PREFIX)
                && v.base_type == BaseType::Real
                && v.causality == fmi2::model_description::Causality::Parameter
        })
        .map(|v| v.name.as_str())
        .collect();
    // The bound ones in the system file's order (the scenario's own listing), each once.
    let mut names: Vec<&str> = Vec::new();
    for b in &c.bindings {
        if declared.contains(&b.name.as_str()) && !names.contains(&b.name.as_str()) {
            names.push(&b.name);
        }
    }
    if names.is_empty() {
        names = declared;
    }
    let factors: Vec<(String, f64)> = names
        .into_iter()
        .filter_map(|name| match system.effective_value(&[], controller, name) {
            Some(Value::Real(x)) => Some((name.to_string(), x)),
            _ => None,
        })
        .collect();
    if factors.is_empty() {
        return Err(SweepError::Settings(format!(
            "component {controller:?} of {} declares no Real parameter {MISMATCH_PREFIX}*",
            system.path.display()
        )));
    }
    Ok(factors)
}

/// Settings of [`montecarlo_table`].
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    /// Number of scenarios.
    pub n: usize,
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// Each factor is nominal × U(1 − spread, 1 + spread).
    pub spread: f64,
    /// The `learning` value of every scenario.
    pub learning: bool,
    /// The controller component.
    pub controller: String,
    /// The factors `(variable, nominal)` in draw order ([`mismatch_factors`]).
    pub factors: Vec<(String, f64)>,
    /// The system file as given on the command line (quoted in the table's comment).
    pub system: String,
}

/// `five` for 5: the count in words up to twelve, else in digits.
fn count_in_words(n: usize) -> String {
    const WORDS: [&str; 13] = [
        "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
        "eleven", "twelve",
    ];
    WORDS
        .get(n)
        .map_or_else(|| n.to_string(), |w| (*w).to_owned())
}

/// A Monte Carlo scenario table over the mismatch factors: scenario `mc<i>` (zero-padded)
/// draws, in the order of [`MonteCarlo::factors`], one number u per factor from a ChaCha8
/// generator seeded with `seed` (uniform in [0, 1), `rand` 0.9) and sets factor = nominal × (1 −
/// spread + 2·spread·u), printed with 6 decimals; every scenario also sets `learning`. The same
/// settings give the same file on every platform.
pub fn montecarlo_table(mc: &MonteCarlo) -> Result<String, SweepError> {
    use rand::{Rng, SeedableRng};
    if !(mc.spread.is_finite() && (0.0..1.0).contains(&mc.spread)) {
        return Err(SweepError::Settings(format!(
            "--spread {} must be in [0, 1) (factors stay positive)",
            mc.spread
        )));
    }
    if mc.factors.is_empty() {
        return Err(SweepError::Settings("no mismatch factor to draw".into()));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mc.seed);
    let width = mc.n.saturating_sub(1).to_string().len().max(3);
    let c = &mc.controller;
    let nominal = mc
        .factors
        .iter()
        .map(|(v, x)| format!("{} {x}", v.strip_prefix(MISMATCH_PREFIX).unwrap_or(v)))
        .collect::<Vec<_>>()
        .join(", ");
    let mut s = format!(
        "# {n}-scenario Monte Carlo over the {count} mismatch factor{plural} of the {c:?} \
         component, learning {on}.\n# Each factor = nominal × U({lo}, {hi}) (nominal: as {system} binds \
         them, {nominal}),\n# drawn by a ChaCha8 generator: orchestrator montecarlo {system} --n \
         {n} --seed {seed} --spread {spread}{learning_flag}\n",
        n = mc.n,
        count = count_in_words(mc.factors.len()),
        plural = if mc.factors.len() == 1 { "" } else { "s" },
        on = if mc.learning { "on" } else { "off" },
        lo = 1.0 - mc.spread,
        hi = 1.0 + mc.spread,
        system = mc.system,
        seed = mc.seed,
        spread = mc.spread,
        learning_flag = if mc.learning { "" } else { " --learning false" },
    );
    s.push_str(NAME_COLUMN);
    for (var, _) in &mc.factors {
        s.push_str(&format!(",{c}.{var}"));
    }
    s.push_str(&format!(",{c}.learning\n"));
    for i in 0..mc.n {
        s.push_str(&format!("mc{i:0width$}"));
        for (_, nominal) in &mc.factors {
            let u: f64 = rng.random();
            let f = nominal * (1.0 - mc.spread + 2.0 * mc.spread * u);
            s.push_str(&format!(",{f:.6}"));
        }
        s.push_str(&format!(",{}\n", mc.learning));
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ScenarioTable, SweepError> {
        ScenarioTable::parse(text.as_bytes(), Path::new("t.csv"))
    }

    #[test]
    fn tables_are_read_and_checked() {
        let t = parse(
            "# comment\nname, controller.mismatch.M ,controller.learning\na,1.2,true\n\"b\",,false\n",
        )
        .unwrap();
        assert_eq!(t.columns, ["controller.mismatch.M", "controller.learning"]);
        assert_eq!(t.scenarios.len(), 2);
        assert_eq!(t.scenarios[1].name, "b");
        assert_eq!(t.scenarios[1].values, ["", "false"]);
        assert_eq!(t.scenarios[1].index, 1);
        assert_eq!(t.scenarios[1].line, 4);
        let e = parse("x,y\n1,2\n").unwrap_err();
        assert!(e.to_string().contains("no \"name\" column"), "{e}");
        assert!(e.is_usage());
        let e = parse("name,a.b\nx,1\nx,2\n").unwrap_err().to_string();
        assert!(e.contains("t.csv:3") && e.contains("used twice"), "{e}");
        let e = parse("name,a.b\n../x,1\n").unwrap_err().to_string();
        assert!(e.contains("path separator") || e.contains("dot"), "{e}");
        let e = parse("name,a.b,a.b\nx,1,2\n").unwrap_err().to_string();
        assert!(e.contains("twice"), "{e}");
        let e = parse("name,a.b\nx,1,2\n").unwrap_err().to_string();
        assert!(e.contains("t.csv:2"), "{e}");
        let e = parse("name,a.b\n,1\n").unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
    }

    #[test]
    fn shards_interleave() {
        let s: Shard = "2/3".parse().unwrap();
        assert_eq!(s, Shard { k: 2, n: 3 });
        let picked: Vec<usize> = (0..10).filter(|&i| s.contains(i)).collect();
        assert_eq!(picked, [1, 4, 7]);
        assert_eq!(s.summary_file(), "summary.shard-2-of-3.csv");
        for bad in ["0/3", "4/3", "1/0", "x/2", "3", "1/2/3", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let all: Vec<usize> = (1..=4)
            .flat_map(|k| (0..11).filter(move |&i| Shard { k, n: 4 }.contains(i)))
            .collect();
        let mut sorted = all.clone();
        sorted.sort();
        assert_eq!(sorted, (0..11).collect::<Vec<_>>());
    }

    /// For example the helicopter's original scenario.
    fn example_factors() -> Vec<(String, f64)> {
        [
            ("mismatch.M", 1.2),
            ("mismatch.Jp", 0.1),
            ("mismatch.Jy", 0.2),
            ("mismatch.Kpy", 1.35),
            ("mismatch.Kyy", 0.4),
        ]
        .map(|(n, x)| (n.to_owned(), x))
        .to_vec()
    }

    #[test]
    fn montecarlo_is_reproducible_and_in_range() {
        let mc = MonteCarlo {
            n: 50,
            seed: 1,
            spread: 0.5,
            learning: true,
            controller: "controller".into(),
            factors: example_factors(),
            system: "s.ssd".into(),
        };
        let a = montecarlo_table(&mc).unwrap();
        assert_eq!(a, montecarlo_table(&mc).unwrap());
        assert!(
            a.contains("over the five mismatch factors")
                && a.contains("M 1.2, Jp 0.1, Jy 0.2, Kpy 1.35, Kyy 0.4")
                && a.contains("orchestrator montecarlo s.ssd --n 50 --seed 1 --spread 0.5\n"),
            "{a}"
        );
        let other = montecarlo_table(&MonteCarlo {
            seed: 2,
            ..mc.clone()
        })
        .unwrap();
        assert_ne!(a, other);
        let t = parse(&a).unwrap();
        assert_eq!(t.scenarios.len(), 50);
        assert_eq!(t.scenarios[7].name, "mc007");
        assert_eq!(t.columns.len(), 6);
        for s in &t.scenarios {
            for ((_, nominal), v) in mc.factors.iter().zip(&s.values) {
                let f: f64 = v.parse().unwrap();
                assert!(
                    f >= nominal * 0.5 - 1e-6 && f <= nominal * 1.5 + 1e-6,
                    "{f}"
                );
            }
            assert_eq!(s.values[5], "true");
        }
        // One factor, for example a pendulum's mass: one column.
        let one = montecarlo_table(&MonteCarlo {
            factors: vec![("mismatch.m".into(), 2.0)],
            ..mc.clone()
        })
        .unwrap();
        assert!(one.contains("over the one mismatch factor of"), "{one}");
        assert_eq!(
            parse(&one).unwrap().columns,
            ["controller.mismatch.m", "controller.learning"]
        );
        assert!(
            montecarlo_table(&MonteCarlo {
                spread: 1.0,
                ..mc.clone()
            })
            .is_err()
        );
        assert!(
            montecarlo_table(&MonteCarlo {
                factors: vec![],
                ..mc
            })
            .is_err()
        );
    }

    #[test]
    fn limits_are_per_position_with_a_default() {
        use crate::environment::fixtures::{controller, plant, wiring};
        // For example an arm with two joints q1, q2 (rad) and a slider s (m).
        let pos = [("q1", "rad"), ("q2", "rad"), ("s", "m")];
        let ins = ["tau1", "tau2", "f"];
        let (p, c) = (plant(&pos, &ins), controller(&pos, &ins.map(|i| (i, "N"))));
        let env = Environment::discover(
            &[("plant", &p), ("controller", &c)],
            &wiring(&pos, &ins),
            None,
            None,
        )
        .unwrap();
        let outcome = |q1: f64, q2: f64, s: f64, crossed: f64| Outcome {
            index: 0,
            name: "x".into(),
            values: vec![],
            result: Ok(Metrics {
                n_steps: 1,
                dt: 1.0,
                t: 1.0,
                scalars: vec![
                    ("rms_err_q1_deg_last5s".into(), q1),
                    ("rms_err_q2_deg_last5s".into(), q2),
                    ("rms_err_s_m_last5s".into(), s),
                    ("frac_steps_constraint_violated".into(), crossed),
                ],
                final_state: vec![],
                final_f_hat: vec![],
                wall_s: None,
                wall_s_per_step: None,
            }),
            wall_time: Duration::ZERO,
        };
        let failed = Outcome {
            result: Err("bad".into()),
            ..outcome(9.0, 9.0, 9.0, 1.0)
        };
        let outcomes = [
            outcome(0.5, 1.5, 0.0, 0.0),      // within q1 ≤ 1, q2 ≤ 2
            outcome(1.01, 0.0, 0.0, 0.0),     // q1 above
            outcome(0.0, 2.5, 0.0, 0.01),     // q2 above, crossed
            outcome(0.0, 0.0, 0.2, 0.0),      // s above the default 0.1
            outcome(f64::NAN, 0.0, 0.0, 0.0), // NaN counts as above
            failed,
        ];
        let limits: Vec<RmsLimit> = ["0.1", "q1=1", "q2=2"]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        let t = tally(&outcomes, &env, &limits).unwrap();
        assert_eq!(
            t.limits,
            [
                ("rms_err_q1_deg_last5s".to_owned(), 1.0),
                ("rms_err_q2_deg_last5s".to_owned(), 2.0),
                ("rms_err_s_m_last5s".to_owned(), 0.1)
            ]
        );
        assert_eq!((t.ok, t.above, t.crossed), (5, 4, 1));
        // Only named limits: s is not checked.
        let t = tally(&outcomes, &env, &limits[1..]).unwrap();
        assert_eq!((t.limits.len(), t.above), (2, 3));
        assert!(tally(&outcomes, &env, &["theta=1".parse().unwrap()]).is_err());
        for bad in ["x", "=1", "q1=-1", "q1=inf"] {
            assert!(bad.parse::<RmsLimit>().is_err(), "{bad}");
        }
    }

    #[test]
    fn errors_become_one_line() {
        assert_eq!(
            one_line("a failed\n  last log messages of the FMU:\n    [x] bad\n"),
            "a failed | last log messages of the FMU: | [x] bad"
        );
    }
}
