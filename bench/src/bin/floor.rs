//! `floor [--environment NAME] [--steps N] [--off]`: time the in-process closed loop of one
//! environment's demo scenario; prints one JSON line.

use std::time::Instant;

use clap::Parser;
use environments::{Arm2, Attitude, Helicopter};

/// Time the in-process closed loop (controller and plant called directly, no FMI) and print
/// one JSON line {"wall_s", "us_per_step", "steps", "final_state"}.
#[derive(Parser)]
struct Args {
    /// Communication steps of 1 ms.
    #[arg(long, default_value_t = 25_000)]
    steps: usize,
    /// Learning off.
    #[arg(long)]
    off: bool,
    /// The environment (its name as in `environments`, any case): Helicopter (with the
    /// original's seed-42 network), Arm2, Attitude (with the FMU's default network, seed 42).
    #[arg(long, default_value = "Helicopter")]
    environment: String,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let start = Instant::now();
    let (on, steps, h) = (!args.off, args.steps, 1e-3);
    let net = bench::seed42_network_path();
    let run = match args.environment.to_ascii_lowercase().as_str() {
        "helicopter" => bench::run_floor::<Helicopter>(on, Some(&net), steps, h)?,
        "arm2" => bench::run_floor::<Arm2>(on, None, steps, h)?,
        "attitude" => bench::run_floor::<Attitude>(on, None, steps, h)?,
        other => anyhow::bail!("unknown environment {other:?} (Helicopter, Arm2, Attitude)"),
    };
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{}",
        serde_json::json!({
            "wall_s": wall,
            "us_per_step": wall * 1e6 / run.steps as f64,
            "steps": run.steps,
            "final_state": run.final_state,
        })
    );
    Ok(())
}
