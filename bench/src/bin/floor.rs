//! `floor [--steps N] [--off]`: time the in-process closed loop; prints one JSON line.

use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let mut steps = 25_000;
    let mut learning = true;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--steps" => {
                i += 1;
                steps = args
                    .get(i)
                    .ok_or_else(|| anyhow::anyhow!("--steps needs a value"))?
                    .parse()?;
            }
            "--off" => learning = false,
            other => anyhow::bail!("unknown argument {other:?} (use --steps N, --off)"),
        }
        i += 1;
    }
    let start = Instant::now();
    let run = bench::run_floor(learning, steps, 1e-3)?;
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
