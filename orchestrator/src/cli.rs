//! The `orchestrator` command line: `run`, `info`, `validate`, `compare`, `pack-ssp`, `sweep`,
//! `merge`, `montecarlo`.
//!
//! Every subcommand is a library function taking its parsed arguments, so tests and `cargo
//! xtask` can call them without a process. Errors are `anyhow` here (the CLI edge); an error
//! whose root is a [`UsageError`] (or a usage-kind [`LoadError`]) exits with code 2.

/// `println!` that returns the write error instead of panicking: output into a closed pipe
/// (`orchestrator … | head`) ends the command quietly with [`StdoutClosed`] (see `main.rs`),
/// any other error with a message; never with a panic.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*).map_err($crate::cli::stdout_error)
    }};
}

/// `print!` counterpart of [`say!`].
macro_rules! say_raw {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout(), $($arg)*).map_err($crate::cli::stdout_error)
    }};
}

use std::fmt;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use fmi2::import::Fmu;
use fmi2::model_description::Causality;

use crate::environment::Environment;
use crate::master::Algorithm;
use crate::metrics::{self, Metrics, MetricsSpec};
use crate::observer::{Column, Grid, Observer};
use crate::output;
use crate::plots;
use crate::process::{self, Interrupted};
use crate::results::{CsvWriter, TimeSeries};
use crate::slave::{SlaveDescription, Value, base_type_name, causality_name};
use crate::ssp;
use crate::sweep::{self, Outcome, Shard, SweepError, SweepOptions};
use crate::system::{
    ExperimentSettings, LoadError, LoadedSystem, ParamOverride, SourceKind, output_every,
};

const EXIT_CODES: &str = "\
Exit codes:
  0  success (validate: no problem found; sweep: every scenario ok)
  1  the simulation or validation failed (bad FMU or system file, FMU error, problems found;
     sweep: at least one scenario failed, see the summary; merge: summaries that do not fit)
  2  usage error (bad flag or argument, unknown --param name, unparsable --param value,
     output interval not a multiple of the step size, malformed scenario table or a column
     that is not a settable variable, bad --shard or --jobs)
  130, 143  interrupted by SIGINT (Ctrl-C) or SIGTERM: run, compare and sweep stop at the next
     step boundary, keep the whole rows written so far in NAME.partial, terminate the FMUs
     and remove their temporary folders (a second signal exits at once); other commands exit
     at once
  141  standard output was closed (e.g. `orchestrator info x.fmu | head`), no message
Any error writing an output (a full disk, a FIFO whose reader has gone) is reported and exits
with 1. An FMU that calls exit() is reported (exit code 1).

Logging: -v shows progress information, -vv debug messages (including every FMU log message,
with FMU debug logging switched on), -q only errors. RUST_LOG overrides both.";

const SWEEP_HELP: &str = "\
Summary (one row per scenario, in table order):
  index,name,status,error,<the table's parameter columns>,<docs/design.md §6 metrics>,wall_s
  (the metrics named after the positions and inputs the FMUs declare: rms_err_<pos>_deg for an
  angle, rms_err_<pos>_<unit> otherwise, rms_<input>, max_abs_<input>, …)
  index: the scenario's 0-based row in the table; status: ok or failed; error: one line, empty
  when ok; metrics empty for a failed scenario; wall_s: the scenario's wall time (the only
  column that differs between two runs of the same sweep).

Exit codes: 0 every scenario ok; 1 at least one failed (the summary is written; a failing
scenario does not stop the others), or a file could not be read; 2 usage error (bad flag, a
malformed table, a column that is not a settable variable), found before anything runs;
130/143 interrupted by SIGINT/SIGTERM: running scenarios stop at their next step boundary
(failed, \"stopped at t = …\"), no other starts, and the summary of those run is left as
DIR/summary.csv.partial (never DIR/summary.csv). Every output (summary.csv, NAME.csv) is
written as NAME.partial and renamed when complete; a symbolic link at its name is refused.

Clusters: run shard K of N per job (Slurm: --shard $SLURM_ARRAY_TASK_ID/N with
#SBATCH --array=1-N; Kubernetes indexed Job: --shard $((JOB_COMPLETION_INDEX + 1))/N), then
orchestrator merge DIR/summary.shard-*-of-N.csv --scenarios TABLE --out DIR/summary.csv";

/// FMI 2.0 co-simulation master: run FMUs and SSP systems, inspect and validate FMUs, and
/// compare the learning controller with learning on and off.
#[derive(Debug, Parser)]
#[command(name = "orchestrator", version, after_help = EXIT_CODES, propagate_version = true)]
pub struct Cli {
    /// More log output (repeat for more: -v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Only log errors.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a system (.ssp or .ssd) or a single FMU and write the results as CSV.
    Run(RunArgs),
    /// Show an FMU's model information, capabilities and variables.
    Info(InfoArgs),
    /// Check an FMU or a system (.ssp/.ssd) and list every problem found.
    Validate(ValidateArgs),
    /// Run a system of a plant and a learning controller with learning on and off: CSVs,
    /// metrics.json, plots and a table.
    Compare(CompareArgs),
    /// Pack a .ssd and its FMUs into a self-contained .ssp archive.
    PackSsp(PackArgs),
    /// Run many scenarios (rows of a CSV table of parameter values) in parallel and write one
    /// metrics row per scenario to DIR/summary.csv.
    #[command(after_help = SWEEP_HELP)]
    Sweep(SweepArgs),
    /// Join the summaries of the shards of a sweep (--shard K/N) into one, in scenario order.
    Merge(MergeArgs),
    /// Write a reproducible Monte Carlo scenario table over the mismatch factors the system's
    /// learning controller declares, around the values the system binds.
    Montecarlo(MonteCarloArgs),
}

/// Master algorithm choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum AlgorithmArg {
    /// Exchange values in dependency order (outputs feeding direct-feedthrough inputs first),
    /// then step every FMU.
    #[default]
    GaussSeidel,
    /// Read every connected output, then set every input, then step (one-step delay on every
    /// connection).
    Jacobi,
}

impl From<AlgorithmArg> for Algorithm {
    fn from(a: AlgorithmArg) -> Algorithm {
        match a {
            AlgorithmArg::GaussSeidel => Algorithm::GaussSeidel,
            AlgorithmArg::Jacobi => Algorithm::Jacobi,
        }
    }
}

/// Experiment flags shared by `run` and `compare`.
#[derive(Debug, Clone, Args, Default)]
pub struct ExperimentArgs {
    /// Start time in seconds [default: from the system file, else the FMU's DefaultExperiment,
    /// else 0].
    #[arg(long, value_name = "S")]
    pub start_time: Option<f64>,
    /// Stop time in seconds [default: from the system file, else the FMU's DefaultExperiment,
    /// else 1].
    #[arg(long, value_name = "S")]
    pub stop_time: Option<f64>,
    /// Communication step size in seconds; stop − start must be a whole number of steps
    /// [default: from the system file, else the FMU's DefaultExperiment, else 1/500 of the run].
    #[arg(long, value_name = "H")]
    pub step_size: Option<f64>,
    /// Write a CSV row every D seconds (and always at the stop time); D must be a multiple of
    /// the step size [default: every step].
    #[arg(long, value_name = "D")]
    pub output_interval: Option<f64>,
    /// Set a parameter, input or start value before initialization: component.variable=value
    /// (for a single FMU, the component name may be left out). The value is parsed by the
    /// variable's declared type: Real (e.g. 1.2, 3e-4), Integer (e.g. 42), Boolean (true or
    /// false), String (the text as is). Overrides the system's parameter bindings. Repeatable.
    #[arg(long = "param", short = 'p', value_name = "COMPONENT.VARIABLE=VALUE")]
    pub params: Vec<String>,
    /// Master algorithm.
    #[arg(long, value_enum, default_value = "gauss-seidel")]
    pub algorithm: AlgorithmArg,
}

/// `orchestrator run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// The system (.ssp archive or bare .ssd, whose FMU sources are relative to it) or a single
    /// .fmu to simulate.
    pub path: PathBuf,
    /// Experiment settings and overrides.
    #[command(flatten)]
    pub experiment: ExperimentArgs,
    /// CSV results file (header time,COMPONENT.VARIABLE,…; every output of every
    /// component). Written as FILE.partial and renamed to FILE when the run has reached its
    /// stop time: a failed or interrupted run leaves FILE.partial (whole rows only) and no FILE.
    /// A file already at FILE is removed first; a symbolic link there is refused (not written
    /// through); a device or FIFO (/dev/null, /dev/stdout, a named pipe) is written directly.
    #[arg(long, short = 'o', value_name = "FILE", default_value = "results.csv")]
    pub output: PathBuf,
    /// Also write the run's timing as JSON: {"steps", "loop_s" (the stepping loop alone),
    /// "finish_s" (after fmi2Terminate: flushing the CSV), "init_s" (setup, initialization and
    /// fmi2Terminate), "total_s" (the whole command: loading and extracting the FMUs,
    /// instantiating, running, flushing the CSV), "us_per_step" (of the loop)}.
    #[arg(long, value_name = "FILE")]
    pub timing_json: Option<PathBuf>,
}

/// `orchestrator info`.
#[derive(Debug, Clone, Args)]
pub struct InfoArgs {
    /// The .fmu (or an extracted FMU directory).
    pub fmu: PathBuf,
}

/// `orchestrator validate`.
#[derive(Debug, Clone, Args)]
pub struct ValidateArgs {
    /// A .fmu, or a system (.ssp/.ssd): the system file, every FMU it names, the connections,
    /// the parameter bindings and the ordering (algebraic loops) are checked.
    pub path: PathBuf,
}

/// `orchestrator compare`.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// The system (.ssp or .ssd) with a plant and a learning controller.
    pub system: PathBuf,
    /// Output folder: learning_on.csv, learning_off.csv, metrics.json and the PNG plots.
    #[arg(long, value_name = "DIR", default_value = "results")]
    pub out: PathBuf,
    /// Name of the plant component [default: the one whose outputs feed the controller's
    /// position inputs].
    #[arg(long)]
    pub plant: Option<String>,
    /// Name of the controller component, whose `learning` parameter is switched [default: the
    /// one with outputs J_hat, phi, residual_norm].
    #[arg(long)]
    pub controller: Option<String>,
    /// Skip the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Experiment settings and overrides (applied to both runs).
    #[command(flatten)]
    pub experiment: ExperimentArgs,
}

/// `orchestrator pack-ssp`.
#[derive(Debug, Clone, Args)]
pub struct PackArgs {
    /// The .ssd to pack (component sources relative to it).
    pub ssd: PathBuf,
    /// The .ssp to write [default: target/ssp/<the .ssd's file stem>.ssp].
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Use this FMU instead of a component source with the same file name (repeatable).
    #[arg(long = "fmu", value_name = "FILE")]
    pub fmus: Vec<PathBuf>,
}

/// `orchestrator sweep`.
#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// The system (.ssp or .ssd) whose scenarios to run.
    pub system: PathBuf,
    /// The scenario table: a CSV file with a `name` column (unique, used as a file name) and
    /// one column per parameter, `component.variable`; each row is one scenario. Cells are
    /// parsed by the variable's declared type like --param; an empty cell leaves the parameter
    /// as the system (and --param) set it. Lines starting with # are comments.
    #[arg(long, value_name = "CSV")]
    pub scenarios: PathBuf,
    /// Worker threads, each with its own instances of the FMUs [default: all cores].
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// Output folder: summary.csv (or summary.shard-K-of-N.csv with --shard) and, with
    /// --keep-results, one results CSV per scenario (NAME.csv).
    #[arg(long, value_name = "DIR", default_value = "sweep")]
    pub out: PathBuf,
    /// Also write every scenario's results to DIR/NAME.csv, NAME from the name column (every --output-interval).
    #[arg(long)]
    pub keep_results: bool,
    /// Run only the K-th of N interleaved slices (1-based K; scenarios whose 0-based index
    /// ≡ K−1 mod N) and write DIR/summary.shard-K-of-N.csv; join the shards with `merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Count the scenarios whose last-5-s RMS tracking error is above LIMIT, in the position's
    /// reported unit (degrees for an angle): `POS=LIMIT` for one position, a bare `LIMIT` for
    /// every position without its own; repeatable. The count, and how many crossed the barrier,
    /// are printed after the summary line (for example `--max-rms-last5s theta=1
    /// --max-rms-last5s psi=2` for the helicopter's 1° pitch / 2° yaw).
    #[arg(long = "max-rms-last5s", value_name = "[POS=]LIMIT")]
    pub max_rms_last5s: Vec<String>,
    /// Name of the plant component, for the metrics [default: discovered, as for compare].
    #[arg(long)]
    pub plant: Option<String>,
    /// Name of the controller component, for the metrics [default: discovered, as for
    /// compare].
    #[arg(long)]
    pub controller: Option<String>,
    /// Experiment settings and overrides (--param applies to every scenario; the table's
    /// values win).
    #[command(flatten)]
    pub experiment: ExperimentArgs,
}

/// `orchestrator merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The shards' summaries (summary.shard-K-of-N.csv), in any order.
    #[arg(required = true, value_name = "SUMMARY")]
    pub summaries: Vec<PathBuf>,
    /// The merged summary to write.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: PathBuf,
    /// The sweep's scenario table: also check that every one of its scenarios is there, under
    /// its name.
    #[arg(long, value_name = "CSV")]
    pub scenarios: Option<PathBuf>,
}

/// `orchestrator montecarlo`.
#[derive(Debug, Clone, Args)]
pub struct MonteCarloArgs {
    /// The system (.ssp or .ssd): its learning controller's `mismatch.*` parameters are the
    /// factors, the values it binds (else the FMU's start values) their nominal values.
    pub system: PathBuf,
    /// Number of scenarios.
    #[arg(long, default_value_t = 200)]
    pub n: usize,
    /// Seed of the random generator (ChaCha8): the same seed gives the same table.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Each factor is its nominal value × U(1 − spread, 1 + spread).
    #[arg(long, default_value_t = 0.5)]
    pub spread: f64,
    /// The controller's `learning` in every scenario.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set, value_name = "BOOL")]
    pub learning: bool,
    /// Name of the controller component [default: the one with outputs J_hat, phi,
    /// residual_norm].
    #[arg(long)]
    pub controller: Option<String>,
    /// Where to write the table [default: standard output].
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// A mistake in the command-line arguments (exit code 2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Standard output was closed by its reader (`orchestrator info x.fmu | head`): the command
/// ends quietly with exit code 141, like a tool killed by SIGPIPE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("standard output closed")]
pub struct StdoutClosed;

/// A failed write to standard output as an error: [`StdoutClosed`] for a closed pipe.
pub fn stdout_error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        StdoutClosed.into()
    } else {
        anyhow::Error::new(e).context("cannot write to standard output")
    }
}

/// Write `bytes` to standard output and flush it.
fn to_stdout(bytes: &[u8]) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

/// The exit code for an error: 141 when standard output was closed, 128 + the signal for an
/// interruption, 2 for usage errors, 1 otherwise.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if cause.downcast_ref::<StdoutClosed>().is_some() {
            return 141;
        }
        if let Some(i) = cause.downcast_ref::<Interrupted>() {
            return i.exit_code();
        }
    }
    for cause in e.chain() {
        if cause.downcast_ref::<UsageError>().is_some() {
            return 2;
        }
        if let Some(l) = cause.downcast_ref::<LoadError>()
            && l.is_usage()
        {
            return 2;
        }
        if let Some(s) = cause.downcast_ref::<SweepError>()
            && s.is_usage()
        {
            return 2;
        }
    }
    1
}

/// Run a parsed command line.
pub fn execute(cli: &Cli) -> Result<()> {
    execute_command(cli)?;
    std::io::stdout().flush().map_err(stdout_error)
}

fn execute_command(cli: &Cli) -> Result<()> {
    match &cli.command {
        Command::Run(a) => run(a).map(|_| ()),
        Command::Info(a) => {
            let mut text = Vec::new();
            info(a, &mut text)?;
            to_stdout(&text)
        }
        Command::Validate(a) => {
            let problems = validate(&a.path);
            let mut text = String::new();
            if problems.is_empty() {
                text.push_str(&format!("{}: no problems found\n", a.path.display()));
                to_stdout(text.as_bytes())
            } else {
                for p in &problems {
                    text.push_str(&format!("problem: {p}\n"));
                }
                to_stdout(text.as_bytes())?;
                bail!(
                    "{}: {} problem{} found",
                    a.path.display(),
                    problems.len(),
                    if problems.len() == 1 { "" } else { "s" }
                )
            }
        }
        Command::Compare(a) => compare(a).map(|_| ()),
        Command::PackSsp(a) => {
            let out = a.out.clone().unwrap_or_else(|| default_ssp_path(&a.ssd));
            let r = ssp::pack_ssp(&a.ssd, &a.fmus, &out)?;
            say!("wrote {}", r.output.display())?;
            for (c, f, e) in &r.fmus {
                say!("  {c}: {} → {e}", f.display())?;
            }
            Ok(())
        }
        Command::Sweep(a) => sweep(a).map(|_| ()),
        Command::Merge(a) => merge(a).map(|_| ()),
        Command::Montecarlo(a) => montecarlo(a),
    }
}

/// `target/ssp/<stem>.ssp` for the system file `ssd`, where `pack-ssp` writes by default.
pub fn default_ssp_path(ssd: &Path) -> PathBuf {
    let stem = ssd
        .file_stem()
        .map_or_else(|| "system".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("target/ssp").join(format!("{stem}.ssp"))
}

/// The loop's shape of `system`, a usage error when it has none.
fn environment(
    system: &LoadedSystem,
    plant: Option<&str>,
    controller: Option<&str>,
) -> Result<Environment> {
    Environment::of_system(system, plant, controller).map_err(|e| {
        UsageError(format!(
            "{}: {e} (use --plant/--controller to name the components)",
            system.path.display()
        ))
        .into()
    })
}

fn parse_params(args: &[String]) -> Result<Vec<ParamOverride>> {
    args.iter()
        .map(|a| ParamOverride::parse(a).map_err(|m| UsageError(format!("--param {m}")).into()))
        .collect()
}

fn settings(a: &ExperimentArgs) -> ExperimentSettings {
    ExperimentSettings {
        start: a.start_time,
        stop: a.stop_time,
        step: a.step_size,
    }
}

/// A progress bar on stderr for runs longer than about a second, only when stdout is a
/// terminal (and not with `-q`).
pub struct Progress {
    bar: indicatif::ProgressBar,
    enabled: bool,
    shown: bool,
    started: Instant,
    label: String,
}

impl Progress {
    /// A progress reporter labelled `label` (shown only if `enabled`).
    pub fn new(label: &str, enabled: bool) -> Self {
        Progress {
            bar: indicatif::ProgressBar::hidden(),
            enabled,
            shown: false,
            started: Instant::now(),
            label: label.to_owned(),
        }
    }
}

impl Observer for Progress {
    fn start(&mut self, _columns: &[Column], grid: &Grid) -> std::io::Result<()> {
        self.bar.set_length(grid.steps);
        self.started = Instant::now();
        Ok(())
    }

    fn wants(&self, _k: u64) -> bool {
        false
    }

    fn record(&mut self, _k: u64, _t: f64, _v: &[f64]) -> std::io::Result<()> {
        Ok(())
    }

    fn step_done(&mut self, k: u64) {
        if !k.is_multiple_of(512) {
            return;
        }
        if !self.shown && self.enabled && self.started.elapsed() > Duration::from_secs(1) {
            self.shown = true;
            self.bar
                .set_draw_target(indicatif::ProgressDrawTarget::stderr());
            self.bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:40}] {pos}/{len} steps ({eta} left)",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            self.bar.set_message(self.label.clone());
        }
        self.bar.set_position(k);
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.bar.finish_and_clear();
        Ok(())
    }
}

fn progress_enabled() -> bool {
    std::io::stdout().is_terminal() && log::max_level() >= log::LevelFilter::Warn
}

/// What `run` did.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The CSV written.
    pub output: PathBuf,
    /// Steps taken.
    pub steps: u64,
    /// Wall time of initialization and stepping.
    pub wall_time: Duration,
    /// Wall time of the stepping loop alone.
    pub loop_time: Duration,
    /// Wall time of the whole command (loading the system included).
    pub total_time: Duration,
}

/// `orchestrator run`.
pub fn run(a: &RunArgs) -> Result<RunReport> {
    let started = Instant::now();
    let overrides = parse_params(&a.experiment.params)?;
    let scenario = LoadedSystem::load(&a.path)?;
    let exp = scenario.run_settings(&settings(&a.experiment))?;
    let every = output_every(a.experiment.output_interval, exp.step)?;
    let mut master = scenario.build(a.experiment.algorithm.into(), &overrides, debug_logging())?;
    master.set_stop_flag(process::stop_flag());
    let mut csv = CsvWriter::create(&a.output, every)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    let rows_at = csv.path().to_owned();
    process::set_activity(format!(
        "the simulation of {} (rows so far in {})",
        a.path.display(),
        rows_at.display()
    ));
    let show_progress = progress_enabled();
    let mut progress = Progress::new("run", show_progress);
    log::info!(
        "{}: t = {} … {} s, h = {} s, {} algorithm",
        a.path.display(),
        exp.start,
        exp.stop,
        exp.step,
        master.algorithm()
    );
    // Without a bar, no observer that would only be asked every step whether to draw one.
    let result = if show_progress {
        master.run(&exp, &mut [&mut csv, &mut progress])
    } else {
        master.run(&exp, &mut [&mut csv])
    };
    drop(csv);
    match result {
        Ok(summary) => {
            let total_time = started.elapsed();
            let loop_s = summary.loop_time.as_secs_f64();
            let finish_s = summary.finish_time.as_secs_f64();
            let init_s = summary
                .wall_time
                .saturating_sub(summary.loop_time + summary.finish_time)
                .as_secs_f64();
            log::info!(
                "simulated {} steps in {loop_s:.4} s ({:.3} µs/step); results finished {finish_s:.4} s \
                 later; initialization {init_s:.4} s, whole command {:.4} s",
                summary.steps,
                loop_s * 1e6 / summary.steps.max(1) as f64,
                total_time.as_secs_f64()
            );
            say!(
                "{}: {} steps in {:.3} s → {}",
                a.path.display(),
                summary.steps,
                summary.wall_time.as_secs_f64(),
                a.output.display()
            )?;
            if let Some(path) = &a.timing_json {
                let json = serde_json::json!({
                    "steps": summary.steps,
                    "loop_s": loop_s,
                    "finish_s": finish_s,
                    "init_s": init_s,
                    "total_s": total_time.as_secs_f64(),
                    "us_per_step": loop_s * 1e6 / summary.steps.max(1) as f64,
                });
                output::write_file(
                    path,
                    (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
                )?;
            }
            Ok(RunReport {
                output: a.output.clone(),
                steps: summary.steps,
                wall_time: summary.wall_time,
                loop_time: summary.loop_time,
                total_time,
            })
        }
        Err(e) => Err(run_error(e, &a.path.display().to_string(), &rows_at)),
    }
}

/// The error of a failed or stopped run of `what` whose rows are in `rows_at`.
fn run_error(e: crate::master::MasterError, what: &str, rows_at: &Path) -> anyhow::Error {
    if let crate::master::MasterError::Stopped { time } = e {
        let signal = process::stop_signal().unwrap_or(Interrupted {
            signal: libc::SIGINT,
        });
        return anyhow::Error::new(signal).context(format!(
            "simulation of {what} stopped at t = {time} s; the rows up to then are in {}",
            rows_at.display()
        ));
    }
    anyhow::Error::new(e).context(format!(
        "simulation of {what} failed (results up to the failure are in {})",
        rows_at.display()
    ))
}

fn debug_logging() -> bool {
    log::max_level() >= log::LevelFilter::Debug
}

/// `orchestrator info`: writes the model information to `out`.
pub fn info(a: &InfoArgs, out: &mut dyn Write) -> Result<()> {
    let fmu = Fmu::open(&a.fmu)?;
    let md = fmu.model_description();
    writeln!(out, "Model            {}", md.model_name)?;
    if let Some(d) = &md.description {
        writeln!(out, "Description      {d}")?;
    }
    writeln!(out, "FMI version      {}", md.fmi_version)?;
    writeln!(out, "GUID             {}", md.guid)?;
    for (k, v) in [
        ("Author", &md.author),
        ("Version", &md.version),
        ("Generation tool", &md.generation_tool),
        ("Generated", &md.generation_date_and_time),
    ] {
        if let Some(v) = v {
            writeln!(out, "{k:<16} {v}")?;
        }
    }
    writeln!(out, "File             {}", a.fmu.display())?;
    if let Some(cs) = &md.co_simulation {
        writeln!(
            out,
            "\nCo-simulation    modelIdentifier {}",
            cs.model_identifier
        )?;
        for (k, v) in [
            (
                "canHandleVariableCommunicationStepSize",
                cs.can_handle_variable_communication_step_size,
            ),
            ("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state),
            ("canSerializeFMUstate", cs.can_serialize_fmu_state),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                cs.can_be_instantiated_only_once_per_process,
            ),
            ("needsExecutionTool", cs.needs_execution_tool),
            ("canInterpolateInputs", cs.can_interpolate_inputs),
            ("canRunAsynchronuously", cs.can_run_asynchronuously),
            (
                "canNotUseMemoryManagementFunctions",
                cs.can_not_use_memory_management_functions,
            ),
            (
                "providesDirectionalDerivative",
                cs.provides_directional_derivative,
            ),
        ] {
            writeln!(out, "  {k:<40} {v}")?;
        }
        writeln!(
            out,
            "  {:<40} {}",
            "maxOutputDerivativeOrder", cs.max_output_derivative_order
        )?;
    }
    if md.model_exchange_identifier.is_some() {
        writeln!(out, "Model exchange   yes (not used by this tool)")?;
    }
    if let Some(de) = &md.default_experiment {
        let f = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v}"));
        writeln!(
            out,
            "\nDefault experiment  start {}  stop {}  step {}  tolerance {}",
            f(de.start_time),
            f(de.stop_time),
            f(de.step_size),
            f(de.tolerance)
        )?;
    }
    let info = SlaveDescription::from_description(md);
    writeln!(out, "\nVariables ({})", info.variables.len())?;
    let rows: Vec<[String; 8]> = info
        .variables
        .iter()
        .map(|v| {
            let deps = if v.causality == Causality::Output {
                match &v.dependencies {
                    None => "all inputs".to_owned(),
                    Some(d) if d.is_empty() => "none".to_owned(),
                    Some(d) => d
                        .iter()
                        .map(|&i| bounded(&info.variables[i].name))
                        .collect::<Vec<_>>()
                        .join(" "),
                }
            } else {
                String::new()
            };
            [
                bounded(&v.name),
                v.value_reference.to_string(),
                base_type_name(v.base_type).to_owned(),
                causality_name(v.causality).to_owned(),
                format!("{:?}", v.variability).to_lowercase(),
                bounded(&v.start.as_ref().map(Value::to_string).unwrap_or_default()),
                bounded(&v.unit.clone().unwrap_or_default()),
                deps,
            ]
        })
        .collect();
    let header = [
        "name",
        "vr",
        "type",
        "causality",
        "variability",
        "start",
        "unit",
        "depends on",
    ];
    let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in &rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[&str], out: &mut dyn Write| -> std::io::Result<()> {
        let mut s = String::new();
        for (i, (c, w)) in cells.iter().zip(&widths).enumerate() {
            s.push_str(c);
            if i + 1 < cells.len() {
                // Padded by hand: a width argument is limited to u16::MAX (and a width taken
                // from the data panicked with "Formatting argument out of range").
                let pad = w.saturating_sub(c.chars().count()) + 2;
                s.extend(std::iter::repeat_n(' ', pad));
            }
        }
        writeln!(out, "  {}", s.trim_end())
    };
    line(&header, out)?;
    for r in &rows {
        let cells: Vec<&str> = r.iter().map(String::as_str).collect();
        line(&cells, out)?;
    }
    Ok(())
}

/// Longest text of a name (or start value, unit) that `info` shows whole.
pub const SHOWN_NAME_CHARS: usize = 200;

/// `name` itself if it has at most [`SHOWN_NAME_CHARS`] characters, else its beginning, `…`
/// and its length: a 4 MB variable name is not echoed whole.
pub fn bounded(name: &str) -> String {
    let n = name.chars().count();
    if n <= SHOWN_NAME_CHARS {
        return name.to_owned();
    }
    let head: String = name.chars().take(SHOWN_NAME_CHARS - 40).collect();
    format!("{head}… ({n} characters)")
}

/// Problems of one FMU: opening, the description (`fmi2::model_description::read::validate`),
/// the binary (every FMI 2.0 function exported) and instantiation.
fn validate_fmu(path: &Path, prefix: &str) -> Vec<String> {
    let mut problems = Vec::new();
    let fmu = match Fmu::open(path) {
        Ok(f) => f,
        Err(e) => {
            problems.push(format!("{prefix}{e}"));
            return problems;
        }
    };
    let md_path = fmu.dir().join("modelDescription.xml");
    match std::fs::read_to_string(&md_path) {
        Ok(xml) => match fmi2::model_description::read::validate(&xml) {
            Ok(ps) => problems.extend(
                ps.into_iter()
                    .map(|p| format!("{prefix}modelDescription.xml: {p}")),
            ),
            Err(e) => problems.push(format!("{prefix}{e}")),
        },
        Err(e) => problems.push(format!("{prefix}{}: {e}", md_path.display())),
    }
    if fmu.model_description().co_simulation.is_none() {
        problems.push(format!(
            "{prefix}no CoSimulation element: not a co-simulation FMU"
        ));
        return problems;
    }
    match fmu.instantiate("validate", false) {
        Ok(instance) => drop(instance),
        Err(e) => problems.push(format!("{prefix}{e}")),
    }
    problems
}

/// `orchestrator validate`: every problem found in an FMU or a system (empty: none).
pub fn validate(path: &Path) -> Vec<String> {
    if !path.exists() {
        return vec![format!("{}: no such file or directory", path.display())];
    }
    if path.is_dir()
        || path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("fmu"))
    {
        return validate_fmu(path, "");
    }
    let desc = match ssp::SystemDescription::read(path) {
        Ok(d) => d,
        Err(e) => return vec![e.to_string()],
    };
    let mut problems = Vec::new();
    // Each distinct FMU file once (a system of many instances of one FMU would otherwise extract,
    // load and instantiate it once per component), named after its components.
    let mut by_path: Vec<(&Path, Vec<&str>)> = Vec::new();
    let mut index: std::collections::HashMap<&Path, usize> = std::collections::HashMap::new();
    for c in &desc.components {
        let i = *index.entry(c.path.as_path()).or_insert_with(|| {
            by_path.push((c.path.as_path(), Vec::new()));
            by_path.len() - 1
        });
        by_path[i].1.push(&c.name);
    }
    for (fmu_path, names) in &by_path {
        let prefix = match names.as_slice() {
            [one] => format!("component {one:?}: "),
            [first, rest @ ..] => format!(
                "component {first:?} (and {} more of the same FMU): ",
                rest.len()
            ),
            [] => String::new(),
        };
        problems.extend(validate_fmu(fmu_path, &prefix));
    }
    if !problems.is_empty() {
        return problems;
    }
    drop(desc);
    match LoadedSystem::load(path) {
        Ok(s) => match s.build(Algorithm::GaussSeidel, &[], false) {
            Ok(_) => {}
            Err(e) => problems.push(e.to_string()),
        },
        Err(e) => {
            // Load stops at the first mismatch; list them all.
            match e {
                LoadError::Mismatch { .. } => {
                    problems.push(e.to_string());
                    if let Ok(all) = all_mismatches(path) {
                        problems = all;
                    }
                }
                other => problems.push(other.to_string()),
            }
        }
    }
    problems
}

fn all_mismatches(path: &Path) -> Result<Vec<String>> {
    let desc = ssp::SystemDescription::read(path)?;
    let mut components = Vec::new();
    for c in &desc.components {
        let fmu = Fmu::open(&c.path)?;
        components.push(crate::system::SystemComponent {
            name: c.name.clone(),
            info: SlaveDescription::from_description(fmu.model_description()),
            fmu,
            bindings: c.parameters.clone(),
        });
    }
    let scenario = LoadedSystem {
        kind: SourceKind::Ssd,
        path: path.to_owned(),
        components,
        connections: desc.connections.clone(),
        system_experiment: ExperimentSettings::default(),
        description: Some(desc),
    };
    Ok(scenario
        .problems()
        .iter()
        .map(ToString::to_string)
        .collect())
}

/// The value `component.variable` will have at initialization: the last override, else the
/// last binding, else the declared start value (see [`LoadedSystem::effective_value`]).
pub fn effective_value(
    scenario: &LoadedSystem,
    overrides: &[ParamOverride],
    component: &str,
    variable: &str,
) -> Option<Value> {
    scenario.effective_value(overrides, component, variable)
}

/// One run of `compare`.
#[derive(Debug, Clone)]
pub struct CompareRun {
    /// `learning_on` or `learning_off`.
    pub label: &'static str,
    /// Full-resolution results.
    pub series: TimeSeries,
    /// Its metrics.
    pub metrics: Metrics,
}

/// What `compare` produced.
#[derive(Debug, Clone)]
pub struct CompareReport {
    /// Learning off, then on.
    pub runs: Vec<CompareRun>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The printed table.
    pub table: String,
    /// Wall time of the whole command.
    pub wall_time: Duration,
}

/// `orchestrator compare`.
pub fn compare(a: &CompareArgs) -> Result<CompareReport> {
    let started = Instant::now();
    let user = parse_params(&a.experiment.params)?;
    let scenario = LoadedSystem::load(&a.system)?;
    let env = environment(&scenario, a.plant.as_deref(), a.controller.as_deref())?;
    let exp = scenario.run_settings(&settings(&a.experiment))?;
    let every = output_every(a.experiment.output_interval, exp.step)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    // The two runs are independent: run them on two threads (each builds its own instances).
    let one_run = |label: &'static str, on: bool| -> Result<(CompareRun, PathBuf)> {
        let mut overrides = vec![ParamOverride {
            given: format!("{}.learning={on}", env.controller),
            name: format!("{}.learning", env.controller),
            value: on.to_string(),
        }];
        overrides.extend(user.iter().cloned());
        let spec = MetricsSpec::for_scenario(&scenario, &overrides, &env);
        let mut master =
            scenario.build(a.experiment.algorithm.into(), &overrides, debug_logging())?;
        master.set_stop_flag(process::stop_flag());
        let csv_path = a.out.join(format!("{label}.csv"));
        let mut csv = CsvWriter::create(&csv_path, every)
            .with_context(|| format!("cannot write {}", csv_path.display()))?;
        let rows_at = csv.path().to_owned();
        let mut series = TimeSeries::new();
        let mut progress = Progress::new(label, progress_enabled() && on);
        let summary = master
            .run(&exp, &mut [&mut csv, &mut series, &mut progress])
            .map_err(|e| run_error(e, &format!("{} ({label})", a.system.display()), &rows_at))?;
        let mut m = metrics::compute(&series, &spec)?;
        m.wall_s = Some(summary.wall_time.as_secs_f64());
        m.wall_s_per_step = Some(summary.wall_time.as_secs_f64() / summary.steps.max(1) as f64);
        Ok((
            CompareRun {
                label,
                series,
                metrics: m,
            },
            csv_path,
        ))
    };
    let (off, on) = std::thread::scope(|scope| {
        let off = scope.spawn(|| one_run("learning_off", false));
        let on = one_run("learning_on", true);
        let off = off
            .join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("the learning-off run panicked")));
        (off, on)
    });
    let (off, on) = (off?, on?);
    let mut files = vec![off.1, on.1];
    let runs = vec![off.0, on.0];
    let json = serde_json::json!({
        "system": a.system.display().to_string(),
        "learning_off": runs[0].metrics,
        "learning_on": runs[1].metrics,
    });
    let metrics_path = a.out.join("metrics.json");
    output::write_file(
        &metrics_path,
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    files.push(metrics_path);
    if !a.no_plots {
        let centres =
            network_file(&scenario, &user, &env.controller).and_then(
                |p| match plots::read_network(&p) {
                    Ok(n) => Some(n),
                    Err(e) => {
                        log::warn!("RBF centres not plotted: {e}");
                        None
                    }
                },
            );
        files.extend(plots::compare_plots(
            &a.out,
            &env,
            &runs[0].series,
            &runs[1].series,
            centres.as_ref(),
        )?);
    }
    let table = metrics_table(&runs[0].metrics, &runs[1].metrics);
    say_raw!("{table}")?;
    say!("\nwrote:")?;
    for f in &files {
        say!("  {}", f.display())?;
    }
    let wall_time = started.elapsed();
    say!("compare took {:.2} s", wall_time.as_secs_f64())?;
    Ok(CompareReport {
        runs,
        files,
        table,
        wall_time,
    })
}

/// The controller's network file, resolved against its FMU's `resources/` (None: the random
/// network of the `seed` parameter, whose centres are not known outside the FMU).
fn network_file(
    scenario: &LoadedSystem,
    user: &[ParamOverride],
    controller: &str,
) -> Option<PathBuf> {
    let Some(Value::String(name)) = effective_value(scenario, user, controller, "network_file")
    else {
        return None;
    };
    if name.is_empty() {
        return None;
    }
    let p = PathBuf::from(&name);
    if p.is_absolute() {
        Some(p)
    } else {
        Some(scenario.component(controller)?.fmu.resources_dir().join(p))
    }
}

/// The side-by-side table `metric | learning off | learning on`.
pub fn metrics_table(off: &Metrics, on: &Metrics) -> String {
    let mut s = String::new();
    let w = 32;
    s.push_str(&format!(
        "{:<w$} {:>16} {:>16}\n",
        "metric", "learning off", "learning on"
    ));
    s.push_str(&format!("{:-<w$} {:->16} {:->16}\n", "", "", ""));
    for ((k, a), (_, b)) in off.rows().into_iter().zip(on.rows()) {
        s.push_str(&format!("{k:<w$} {:>16} {:>16}\n", fmt_num(a), fmt_num(b)));
    }
    let wall = |m: &Metrics| m.wall_s.map_or("-".into(), |w| format!("{w:.3}"));
    s.push_str(&format!(
        "{:<w$} {:>16} {:>16}\n",
        "wall_s",
        wall(off),
        wall(on)
    ));
    s
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.6e}")
    }
}

/// What `sweep` did.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// The summary written.
    pub summary: PathBuf,
    /// The scenarios run (this shard's), in table order.
    pub outcomes: Vec<Outcome>,
    /// Wall time of the whole command.
    pub wall_time: Duration,
}

/// `orchestrator sweep`: fails (exit code 1) after writing the summary if a scenario failed.
pub fn sweep(a: &SweepArgs) -> Result<SweepReport> {
    let started = Instant::now();
    let shard = a
        .shard
        .as_deref()
        .map(|s| {
            s.parse::<Shard>()
                .map_err(|m| UsageError(format!("--shard {m}")))
        })
        .transpose()?;
    let jobs = match a.jobs {
        Some(0) => return Err(UsageError("--jobs must be at least 1".into()).into()),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let overrides = parse_params(&a.experiment.params)?;
    let table = sweep::ScenarioTable::read(&a.scenarios)?;
    let scenario = LoadedSystem::load(&a.system)?;
    let exp = scenario.run_settings(&settings(&a.experiment))?;
    let every = output_every(a.experiment.output_interval, exp.step)?;
    let summary = a.out.join(match shard {
        Some(s) => s.summary_file(),
        None => sweep::SUMMARY_FILE.to_owned(),
    });
    if a.keep_results
        && let Some(row) = table
            .scenarios
            .iter()
            .find(|r| a.out.join(format!("{}.csv", r.name)) == summary)
    {
        return Err(UsageError(format!(
            "scenario {:?} (line {}) would overwrite the summary with its results; rename it",
            row.name, row.line
        ))
        .into());
    }
    let env = environment(&scenario, a.plant.as_deref(), a.controller.as_deref())?;
    let metric_columns = metrics::column_names(&env);
    let limits = a
        .max_rms_last5s
        .iter()
        .map(|l| l.parse::<sweep::RmsLimit>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|m| UsageError(format!("--max-rms-last5s {m}")))?;
    // Checked before the sweep runs: a misspelt position is a usage error, not a late one.
    sweep::tally(&[], &env, &limits).map_err(|e| UsageError(e.to_string()))?;
    let opts = SweepOptions {
        algorithm: a.experiment.algorithm.into(),
        experiment: exp,
        overrides,
        jobs,
        shard,
        keep_results: a.keep_results.then(|| (a.out.clone(), every)),
        env,
        debug_logging: debug_logging(),
        progress: progress_enabled(),
        stop: process::stop_flag(),
    };
    let selected = table
        .scenarios
        .iter()
        .filter(|r| shard.is_none_or(|s| s.contains(r.index)))
        .count();
    let workers = sweep::worker_count(&scenario, jobs, selected);
    log::info!(
        "{}: {selected} of {} scenarios{} on {} worker(s), t = {} … {} s, h = {} s",
        a.scenarios.display(),
        table.scenarios.len(),
        shard.map_or(String::new(), |s| format!(" (shard {s})")),
        workers,
        exp.start,
        exp.stop,
        exp.step
    );
    let run_started = Instant::now();
    let outcomes = sweep::run_sweep(&scenario, &table, &opts)?;
    let run_time = run_started.elapsed();
    if opts.stop.is_requested() {
        let partial =
            sweep::write_incomplete_summary(&summary, &table.columns, &metric_columns, &outcomes)?;
        let signal = process::stop_signal().unwrap_or(Interrupted {
            signal: libc::SIGINT,
        });
        return Err(anyhow::Error::new(signal).context(format!(
            "sweep stopped after {} of {selected} scenario(s) (those stopped are failed); their \
             summary is in {}",
            outcomes.len(),
            partial.display()
        )));
    }
    sweep::write_summary(&summary, &table.columns, &metric_columns, &outcomes)?;
    let failed = outcomes.iter().filter(|o| o.result.is_err()).count();
    let tally = (!limits.is_empty())
        .then(|| sweep::tally(&outcomes, &opts.env, &limits))
        .transpose()?;
    say!(
        "{}: {} scenario(s){} in {:.2} s ({:.2} runs/s on {} worker(s)): {} ok, {failed} failed \
         → {}",
        a.scenarios.display(),
        outcomes.len(),
        shard.map_or(String::new(), |s| format!(" of shard {s}")),
        run_time.as_secs_f64(),
        outcomes.len() as f64 / run_time.as_secs_f64().max(1e-9),
        workers,
        outcomes.len() - failed,
        summary.display()
    )?;
    if let Some(t) = &tally {
        let limits: Vec<String> = t.limits.iter().map(|(k, l)| format!("{k} > {l}")).collect();
        say!(
            "{} of {} scenario(s) above the limits ({}); {} crossed the barrier",
            t.above,
            t.ok,
            limits.join(", "),
            t.crossed
        )?;
    }
    if failed > 0 {
        for o in outcomes.iter().filter(|o| o.result.is_err()).take(5) {
            if let Err(e) = &o.result {
                eprintln!("failed: {} ({}): {e}", o.index, o.name);
            }
        }
        bail!(
            "{failed} of {} scenario(s) failed (errors in {})",
            outcomes.len(),
            summary.display()
        );
    }
    Ok(SweepReport {
        summary,
        outcomes,
        wall_time: started.elapsed(),
    })
}

/// `orchestrator merge`.
pub fn merge(a: &MergeArgs) -> Result<sweep::MergeReport> {
    let expected = a
        .scenarios
        .as_deref()
        .map(sweep::ScenarioTable::read)
        .transpose()?;
    let r = sweep::merge(&a.summaries, &a.out, expected.as_ref())?;
    say!(
        "merged {} summaries: {} scenario(s), {} failed → {}",
        a.summaries.len(),
        r.scenarios,
        r.failed,
        a.out.display()
    )?;
    Ok(r)
}

/// `orchestrator montecarlo`.
pub fn montecarlo(a: &MonteCarloArgs) -> Result<()> {
    let system = LoadedSystem::load(&a.system)?;
    let controller = match &a.controller {
        Some(c) => c.clone(),
        None => environment(&system, None, None)?.controller,
    };
    let factors = sweep::mismatch_factors(&system, &controller)?;
    let text = sweep::montecarlo_table(&sweep::MonteCarlo {
        n: a.n,
        seed: a.seed,
        spread: a.spread,
        learning: a.learning,
        controller,
        factors,
        system: a.system.display().to_string(),
    })?;
    match &a.out {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create {}", dir.display()))?;
            }
            output::write_file(path, text.as_bytes())?;
            say!("wrote {} scenarios to {}", a.n, path.display())?;
        }
        None => {
            say_raw!("{text}")?;
        }
    }
    Ok(())
}
