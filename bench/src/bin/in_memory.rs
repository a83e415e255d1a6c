//! `in_memory SYSTEM [--stop-time S]`: run SYSTEM (1 ms steps, Gauss–Seidel) through the
//! orchestrator, keeping every row in memory in a `TimeSeries` — as a sweep does, and as the
//! fmpy master (a numpy array) and the notebook (`env.store`) keep theirs — instead of writing
//! a CSV. Prints one JSON line {"loop_s", "us_per_step", "steps", "rows"}.

use std::path::PathBuf;

use orchestrator::algorithm::Algorithm;
use orchestrator::results::TimeSeries;
use orchestrator::system::{ExperimentSettings, Scenario};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let mut system = None;
    let mut stop = 25.0;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--stop-time" => {
                i += 1;
                stop = args
                    .get(i)
                    .ok_or_else(|| anyhow::anyhow!("--stop-time needs a value"))?
                    .parse()?;
            }
            other if system.is_none() && !other.starts_with('-') => {
                system = Some(PathBuf::from(other));
            }
            other => anyhow::bail!("unknown argument {other:?} (use SYSTEM [--stop-time S])"),
        }
        i += 1;
    }
    let system =
        system.ok_or_else(|| anyhow::anyhow!("usage: in_memory SYSTEM [--stop-time S]"))?;
    let scenario = Scenario::load(&system)?;
    let exp = scenario.experiment(&ExperimentSettings {
        start: None,
        stop: Some(stop),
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
