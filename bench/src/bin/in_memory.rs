//! `in_memory SYSTEM [--stop-time S]`: run SYSTEM (1 ms steps, Gauss–Seidel) through the
//! orchestrator, keeping every row in memory in a `TimeSeries` — as a sweep does, and as the
//! fmpy master (a numpy array) and the notebook (`env.store`) keep theirs — instead of writing
//! a CSV. Prints one JSON line {"loop_s", "us_per_step", "steps", "rows"}.

use std::path::PathBuf;

use clap::Parser;
use orchestrator::master::Algorithm;
use orchestrator::results::TimeSeries;
use orchestrator::system::{ExperimentSettings, LoadedSystem};

/// Run a system through the orchestrator keeping every row in memory; print the loop's time.
#[derive(Parser)]
struct Args {
    /// The system (.ssd, .ssp or .fmu).
    system: PathBuf,
    /// Stop time (s).
    #[arg(long, default_value_t = 25.0)]
    stop_time: f64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario = LoadedSystem::load(&args.system)?;
    let exp = scenario.run_settings(&ExperimentSettings {
        start: None,
        stop: Some(args.stop_time),
        step: Some(1e-3),
    })?;
    let mut master = scenario.build(Algorithm::GaussSeidel, &[], false)?;
    let mut series = TimeSeries::new();
    let summary = master.run(&exp, &mut [&mut series])?;
    let loop_s = summary.loop_time.as_secs_f64();
    println!(
        "{}",
        serde_json::json!({
            "loop_s": loop_s,
            "us_per_step": loop_s * 1e6 / summary.steps as f64,
            "steps": summary.steps,
            "rows": series.len(),
        })
    );
    Ok(())
}
