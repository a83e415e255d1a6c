//! `floor [--steps N] [--off]`: time the in-process closed loop; prints one JSON line.

use std::time::Instant;

use clap::Parser;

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
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let start = Instant::now();
    let run = bench::run_floor(!args.off, args.steps, 1e-3)?;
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
