//! `cargo xtask bench`: the benchmarks of docs/design.md §10, measured side by side in one run, printed
//! as one table and written to `target/bench/bench.json`.
//!
//! - B1, one scenario (the default 25 s run, learning on): the in-process floor (no FMI), the
//!   orchestrator with both FMUs (a CSV row every step, only the final row, every row kept in
//!   memory as the Python baselines keep theirs), an fmpy master loop on the same FMUs, and the
//!   original Python:
//!   the notebook's loop on c4dynamics (`bench/python/notebook.py`) and its plain numpy/scipy
//!   replica (`bench/python/original.py`). Wall time per run, µs per step, ratio to the floor;
//!   median and spread over the repetitions; then the docs/design.md §10 targets, met or not.
//! - B2, where a step's time goes: the criterion micro-benchmarks of `bench/benches/step.rs`.
//! - B3, many scenarios: `orchestrator sweep` over N mismatch scenarios on 1 and on all cores.
//! - B4, every environment: each shipped environment's demo scenario, the in-process floor
//!   and the orchestrator with its two FMUs (no per-step output), µs per step side by side.
//!
//! Timing is reported, never asserted. `--quick` (used by the test suite) runs a short horizon
//! with one repetition so the command cannot rot.

use crate::{root, run};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Settings of one bench run.
pub struct BenchOptions {
    /// Short horizon, one repetition, short criterion runs.
    pub quick: bool,
    /// Repetitions of each B1 measurement.
    pub repetitions: usize,
}

struct Sample {
    name: &'static str,
    note: &'static str,
    walls: Vec<f64>,
    steps: usize,
    /// For a run timed fewer times than the others (the original Python): the orchestrated
    /// loop (CSV every step) timed right after each of its runs, so that its speed-up is a
    /// median of paired ratios too.
    paired: Vec<f64>,
    /// The same for the orchestrated loop keeping its rows in memory.
    paired_in_memory: Vec<f64>,
}

impl Sample {
    /// A row of the B1 table, not yet timed.
    fn new(name: &'static str, note: &'static str, steps: usize) -> Sample {
        Sample {
            name,
            note,
            walls: Vec::new(),
            steps,
            paired: Vec::new(),
            paired_in_memory: Vec::new(),
        }
    }
}

/// The orchestrated run's speed-up over `slow`: paired with the orchestrated runs made right
/// after `slow`'s own when there are such (`paired`, one of `slow`'s pairings), else through
/// [`ratio`].
fn speed_up(slow: &Sample, paired: &[f64], orchestrated: &Sample) -> f64 {
    if paired.len() == slow.walls.len() && !paired.is_empty() {
        let r: Vec<f64> = slow.walls.iter().zip(paired).map(|(s, o)| s / o).collect();
        median(&r)
    } else {
        ratio(slow, orchestrated)
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The ratio of `a`'s time to `b`'s: the median of the per-repetition ratios when both ran in
/// the same repetitions (each repetition runs every measurement back to back, so a slow
/// stretch of a shared machine slows both sides of a ratio), else the ratio of the medians.
fn ratio(a: &Sample, b: &Sample) -> f64 {
    if a.walls.len() == b.walls.len() && a.walls.len() > 1 {
        let r: Vec<f64> = a.walls.iter().zip(&b.walls).map(|(x, y)| x / y).collect();
        median(&r)
    } else {
        median(&a.walls) / median(&b.walls)
    }
}

fn spread(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// Run a command, returning its stdout; fails with its stderr.
fn output(cmd: &mut Command) -> Result<String> {
    let shown = format!("{cmd:?}");
    let out = cmd
        .output()
        .with_context(|| format!("cannot start {shown}"))?;
    if !out.status.success() {
        bail!(
            "{shown} failed with {}:\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

fn timed(cmd: &mut Command) -> Result<(f64, String)> {
    let start = Instant::now();
    let out = output(cmd)?;
    Ok((start.elapsed().as_secs_f64(), out))
}

/// The floor reports its own loop time (JSON `wall_s`); the helicopter's demo by default.
fn floor_wall(bin: &Path, steps: usize) -> Result<f64> {
    floor_wall_of(bin, "Helicopter", steps)
}

/// [`floor_wall`] of one environment's demo scenario.
fn floor_wall_of(bin: &Path, environment: &str, steps: usize) -> Result<f64> {
    let out = output(Command::new(bin).args([
        "--steps",
        &steps.to_string(),
        "--environment",
        environment,
    ]))?;
    let v: serde_json::Value = serde_json::from_str(out.trim())
        .with_context(|| format!("floor printed {out:?}, expected one JSON line"))?;
    v["wall_s"].as_f64().context("floor JSON has no wall_s")
}

fn criterion(quick: bool) -> Result<Vec<(String, f64)>> {
    let (warm, measure) = if quick { ("0.2", "0.5") } else { ("1", "3") };
    let out = output(
        Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
            .current_dir(root())
            .args(["bench", "-p", "bench", "--bench", "step", "--"])
            .args([
                "--warm-up-time",
                warm,
                "--measurement-time",
                measure,
                "--noplot",
            ]),
    )?;
    // Lines: "<name>\n    time:   [lo unit mid unit hi unit]" (criterion's plain output).
    let mut rows = Vec::new();
    let mut last_name = String::new();
    for line in out.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("time:") {
            let parts: Vec<&str> = rest
                .trim()
                .trim_matches(['[', ']'])
                .split_whitespace()
                .collect();
            if parts.len() >= 4 {
                let value: f64 = parts[2].parse().unwrap_or(f64::NAN);
                let scale = match parts[3] {
                    "ps" => 1e-6,
                    "ns" => 1e-3,
                    "µs" | "us" => 1.0,
                    "ms" => 1e3,
                    "s" => 1e6,
                    _ => f64::NAN,
                };
                rows.push((last_name.clone(), value * scale));
            }
        } else if !t.is_empty() && !t.starts_with("Found") && !line.starts_with(' ') {
            last_name = t.split("  ").next().unwrap_or(t).trim().to_string();
        }
    }
    Ok(rows)
}

/// Run one of the original-Python timers (`bench/python/*.py`, one JSON line with `wall_s`);
/// `None` when the script reports (exit status 3) or shows (ImportError) missing packages.
fn python_wall(python: &Path, script: &Path, stop_time: f64) -> Result<Option<f64>> {
    let out = Command::new(python)
        .arg(script)
        .args(["--stop-time", &stop_time.to_string()])
        .output()
        .with_context(|| format!("cannot start {}", python.display()))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(3) || stderr.contains("ModuleNotFoundError") {
        return Ok(None);
    }
    if !out.status.success() {
        bail!("{} failed with {}:\n{stderr}", script.display(), out.status);
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(text.trim()).with_context(|| {
        format!(
            "{} printed {text:?}, expected one JSON line",
            script.display()
        )
    })?;
    Ok(Some(v["wall_s"].as_f64().with_context(|| {
        format!("{} printed no wall_s", script.display())
    })?))
}

/// The speed targets of docs/design.md §10, each as one line: measured ratio, target, met or not.
/// The in-process floor's µs per step the design's targets refer to (docs/design.md §10).
const FLOOR_BEFORE_US: f64 = 0.83;

/// The speed-up over the original notebook an earlier version of the design asked for; kept as a
/// reference line (docs/design.md §10 no longer sets it).
const NOTEBOOK_SPEED_UP: f64 = 400.0;

fn targets(b1: &[Sample]) -> Vec<String> {
    let find = |prefix: &str| b1.iter().find(|s| s.name.starts_with(prefix));
    let Some(orchestrated) = find("orchestrator, both") else {
        return Vec::new();
    };
    let mut lines = Vec::new();
    let mut floor_line = None;
    let mut line = |what: &str, ratio: f64, target: f64, faster: bool| {
        let met = if faster {
            ratio >= target
        } else {
            ratio <= target
        };
        lines.push(format!(
            "target: orchestrated {what}: {ratio:.2}× (docs/design.md §10: {} {target}×) {}",
            if faster { "≥" } else { "≤" },
            if met { "met" } else { "NOT met" }
        ));
    };
    if let Some(floor) = find("in-process floor") {
        line("time / floor", ratio(orchestrated, floor), 1.3, false);
        if let Some(silent) = find("orchestrator, no per-step") {
            line(
                "(no per-step output) time / floor",
                ratio(silent, floor),
                1.3,
                false,
            );
        }
        // docs/design.md §10: the floor within 1.15× of the 0.83 µs a step measured when the
        // glibc-derived kernels were removed.
        let us = median(&floor.walls) / floor.steps as f64 * 1e6;
        let met = us <= 1.15 * FLOOR_BEFORE_US;
        floor_line = Some(format!(
            "target: in-process floor {us:.3} µs/step = {:.2}× the {FLOOR_BEFORE_US} µs before \
             (docs/design.md §10: ≤ 1.15×) {}",
            us / FLOOR_BEFORE_US,
            if met { "met" } else { "NOT met" }
        ));
    }
    // The fmpy master and the notebook keep every row in memory: their speed-ups are given
    // against the CSV run (the default `run`, which does more) and against the run keeping its
    // rows in memory too (the same work).
    let in_memory = find("orchestrator, rows in memory");
    if let Some(fmpy) = find("fmpy master") {
        line(
            "(CSV every step) speed-up over the fmpy master",
            ratio(fmpy, orchestrated),
            10.0,
            true,
        );
        if let Some(m) = in_memory {
            line(
                "(rows in memory, like fmpy's) speed-up over the fmpy master",
                ratio(fmpy, m),
                10.0,
                true,
            );
        }
    }
    if let Some(original) = find("original notebook") {
        line(
            "(CSV every step) speed-up over the original notebook",
            speed_up(original, &original.paired, orchestrated),
            NOTEBOOK_SPEED_UP,
            true,
        );
        if let Some(m) = in_memory {
            line(
                "(rows in memory, like the notebook's) speed-up over the original notebook",
                speed_up(original, &original.paired_in_memory, m),
                NOTEBOOK_SPEED_UP,
                true,
            );
        }
    }
    lines.extend(floor_line);
    lines
}

/// Instructions per communication step of `function` (callgrind counting only inside it),
/// marginal between a `short` and a `long` run so that setup and the last step cancel out;
/// `None` when valgrind is not installed.
fn instructions_per_step(
    command: &dyn Fn(usize) -> Command,
    function: &str,
    short: usize,
    long: usize,
) -> Result<Option<f64>> {
    let have = Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        return Ok(None);
    }
    let count = |n: usize| -> Result<f64> {
        let inner = command(n);
        let out_file =
            std::env::temp_dir().join(format!("bench-callgrind-{}.out", std::process::id()));
        let mut c = Command::new("valgrind");
        c.arg("--tool=callgrind")
            .arg(format!("--toggle-collect={function}"))
            .arg(format!("--callgrind-out-file={}", out_file.display()))
            .arg(inner.get_program())
            .args(inner.get_args());
        let out = c.output().context("cannot start valgrind")?;
        let _ = std::fs::remove_file(&out_file);
        if !out.status.success() {
            bail!(
                "callgrind of {:?} failed: {}",
                inner.get_program(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        // "==PID== I   refs:      7,378,043"
        let stderr = String::from_utf8_lossy(&out.stderr);
        let refs = stderr
            .lines()
            .find_map(|l| {
                l.split_once("I   refs:")
                    .map(|(_, r)| r.trim().replace(',', ""))
            })
            .context("callgrind printed no instruction count")?;
        Ok(refs.parse::<f64>()?)
    };
    Ok(Some((count(long)? - count(short)?) / (long - short) as f64))
}

/// From the file `orchestrator run --timing-json` wrote: the wall time of the stepping loop
/// (`loop_s`), plus with `until_written` that of finishing the results after it (`finish_s`:
/// flushing the CSV), so that a run writing every step is timed until its results are
/// complete. The run without per-step output is timed without it: it measures the
/// co-simulation itself.
fn loop_seconds(timing: &Path, until_written: bool) -> Result<f64> {
    let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(timing)?)?;
    let loop_s = t["loop_s"].as_f64().context("timing JSON has no loop_s")?;
    if !until_written {
        return Ok(loop_s);
    }
    let finish_s = t["finish_s"]
        .as_f64()
        .context("timing JSON has no finish_s")?;
    Ok(loop_s + finish_s)
}

/// `orchestrator -q run SYSTEM` for `stop_time` s in 1 ms steps, writing a CSV row every step
/// or only the final one.
fn orchestrator_run(
    bin: &Path,
    system: &Path,
    stop_time: f64,
    every_step: bool,
    csv: &Path,
) -> Command {
    let stop = stop_time.to_string();
    let mut c = Command::new(bin);
    c.arg("-q").arg("run").arg(system);
    c.args(["--stop-time", &stop, "--step-size", "0.001"]);
    if !every_step {
        c.args(["--output-interval", &stop]);
    }
    c.arg("--output").arg(csv);
    c
}

/// Run the benchmarks and print the table.
pub fn bench(opts: &BenchOptions) -> Result<()> {
    let quick = opts.quick;
    let reps = if quick { 1 } else { opts.repetitions.max(1) };
    let stop_time = if quick { 2.0 } else { 25.0 };
    let steps = (stop_time / 1e-3_f64).round() as usize;
    let r = root();
    let out_dir = r.join("target/bench");
    std::fs::create_dir_all(&out_dir)?;
    crate::build_fmus()?;
    crate::pack_ssp()?;
    run(crate::cargo().args(["build", "--release", "-p", "bench", "-p", "orchestrator"]))?;
    let floor_bin = r.join("target/release/floor");
    let in_memory_bin = r.join("target/release/in_memory");
    let orch_bin = r.join("target/release/orchestrator");
    let python = crate::python::venv_python()?;
    let plant = r.join("target/fmu/HelicopterPlant.fmu");
    let controller = r.join("target/fmu/LearningController.fmu");
    let system = r.join("systems/helicopter.ssd");

    let mut b1 = vec![
        Sample::new("in-process floor (no FMI)", "loop only", steps),
        Sample::new(
            "orchestrator, both FMUs",
            "loop + CSV finished (--timing-json), a row every step",
            steps,
        ),
        Sample::new(
            "orchestrator, no per-step output",
            "loop only (--timing-json), one CSV row at the stop time",
            steps,
        ),
        Sample::new(
            "orchestrator, rows in memory",
            "loop only (target/release/in_memory): every row kept, as fmpy and the notebook",
            steps,
        ),
        Sample::new(
            "orchestrator CLI, end to end",
            "process: unzip, load, init, loop, CSV",
            steps,
        ),
        Sample::new(
            "fmpy master loop, same FMUs",
            "master_loop.run(): load, init, loop",
            steps,
        ),
    ];
    let csv = out_dir.join("orchestrator.csv");
    let timing = out_dir.join("orchestrator-timing.json");
    let fmpy_timer = format!(
        "import sys, time, json; sys.path.insert(0, {tests:?}); import master_loop; \
         t = time.perf_counter(); master_loop.run({plant:?}, {controller:?}, stop_time={stop_time}, \
         step=0.001, learning=True); print(json.dumps({{'wall_s': time.perf_counter() - t}}))",
        tests = r.join("tests/python").display().to_string(),
        plant = plant.display().to_string(),
        controller = controller.display().to_string(),
    );
    let in_memory_loop = || -> Result<f64> {
        let out = output(
            Command::new(&in_memory_bin)
                .arg(&system)
                .args(["--stop-time", &stop_time.to_string()]),
        )?;
        let v: serde_json::Value = serde_json::from_str(out.trim())?;
        v["loop_s"].as_f64().context("in_memory printed no loop_s")
    };
    for _ in 0..reps {
        b1[0].walls.push(floor_wall(&floor_bin, steps)?);
        let (w, _) = timed(
            orchestrator_run(&orch_bin, &system, stop_time, true, &csv)
                .arg("--timing-json")
                .arg(&timing),
        )?;
        b1[1].walls.push(loop_seconds(&timing, true)?);
        b1[4].walls.push(w);
        // The same run recording only the final row: the co-simulation without result output.
        output(
            orchestrator_run(
                &orch_bin,
                &system,
                stop_time,
                false,
                &out_dir.join("orchestrator-final-row.csv"),
            )
            .arg("--timing-json")
            .arg(&timing),
        )?;
        b1[2].walls.push(loop_seconds(&timing, false)?);
        b1[3].walls.push(in_memory_loop()?);
        let out = output(Command::new(&python).args(["-c", &fmpy_timer]))?;
        let v: serde_json::Value = serde_json::from_str(out.trim())?;
        b1[5].walls.push(
            v["wall_s"]
                .as_f64()
                .context("fmpy timer printed no wall_s")?,
        );
    }
    // The original Python is slow (7–11 s per 25 s run on this machine): three repetitions
    // (one with --quick), each followed at once by an orchestrated run, so that its speed-up is
    // a median of paired ratios like the others (a shared machine's slow stretch lasting
    // seconds would otherwise land on one side only). The notebook itself (its loop on
    // c4dynamics, `notebook.py`) is the baseline of docs/design.md §10; the replica (`original.py`,
    // the same maths on plain numpy) shows what c4dynamics' state machinery costs.
    let python_reps = if quick { 1 } else { 3 };
    let orchestrated_loop = || -> Result<f64> {
        output(
            orchestrator_run(&orch_bin, &system, stop_time, true, &csv)
                .arg("--timing-json")
                .arg(&timing),
        )?;
        loop_seconds(&timing, true)
    };
    let mut original_notes = Vec::new();
    for (name, script, note) in [
        (
            "original notebook (c4dynamics)",
            "bench/python/notebook.py",
            "loop only: notebook run_controller",
        ),
        (
            "notebook replica (numpy/scipy)",
            "bench/python/original.py",
            "loop only: same maths, no c4dynamics",
        ),
    ] {
        let mut sample = Sample::new(name, note, steps);
        for _ in 0..python_reps {
            match python_wall(&python, &r.join(script), stop_time)? {
                Some(wall) => {
                    sample.walls.push(wall);
                    sample.paired.push(orchestrated_loop()?);
                    sample.paired_in_memory.push(in_memory_loop()?);
                }
                None => break,
            }
        }
        if sample.walls.is_empty() {
            original_notes.push(format!(
                "{name} skipped: {script} cannot import its packages (c4dynamics, numpy, \
                 scipy) in .venv"
            ));
        } else {
            b1.push(sample);
        }
    }
    let original_note = original_notes.join("; ");

    println!(
        "\nB1: one scenario, {stop_time} s = {steps} steps of 1 ms, learning on, {reps} repetition(s)"
    );
    println!(
        "{:<32} {:>10} {:>18} {:>10} {:>9}  what is timed",
        "run", "wall [s]", "spread [s]", "µs/step", "× floor"
    );
    let mut json_b1 = Vec::new();
    for s in &b1 {
        let m = median(&s.walls);
        let (lo, hi) = spread(&s.walls);
        let us = m * 1e6 / s.steps as f64;
        println!(
            "{:<32} {:>10.4} {:>8.4}..{:<8.4} {:>10.3} {:>9.2}  {}",
            s.name,
            m,
            lo,
            hi,
            us,
            ratio(s, &b1[0]),
            s.note
        );
        json_b1.push(serde_json::json!({
            "name": s.name, "what": s.note, "wall_s_median": m, "wall_s_min": lo,
            "wall_s_max": hi, "us_per_step": us, "ratio_to_floor": ratio(s, &b1[0]),
            "repetitions": s.walls.len(),
        }));
    }
    if !original_note.is_empty() {
        println!("({original_note})");
    }
    let targets = targets(&b1);
    for t in &targets {
        println!("{t}");
    }
    if quick {
        println!("(--quick: a 2 s horizon, one repetition; the ratios are not representative)");
    }

    // B1 in instructions: deterministic where wall time on a shared machine is not.
    let (short, long) = if quick { (200, 600) } else { (1000, 3000) };
    let floor_cmd = |n: usize| {
        let mut c = Command::new(&floor_bin);
        c.args(["--steps", &n.to_string()]);
        c
    };
    let orch_cmd = |n: usize, every_step: bool| {
        let csv = out_dir.join("callgrind.csv");
        orchestrator_run(&orch_bin, &system, n as f64 * 1e-3, every_step, &csv)
    };
    let counted = [
        (
            "in-process floor (no FMI)",
            instructions_per_step(&|n| floor_cmd(n), "bench::run_floor", short, long)?,
        ),
        (
            "orchestrator, both FMUs, CSV every step",
            instructions_per_step(
                &|n| orch_cmd(n, true),
                "orchestrator::master::run::Master::run",
                short,
                long,
            )?,
        ),
        (
            "orchestrator, no per-step output",
            instructions_per_step(
                &|n| orch_cmd(n, false),
                "orchestrator::master::run::Master::run",
                short,
                long,
            )?,
        ),
        (
            "orchestrator, rows in memory",
            instructions_per_step(
                &|n| {
                    let mut c = Command::new(&in_memory_bin);
                    c.arg(&system)
                        .args(["--stop-time", &(n as f64 * 1e-3).to_string()]);
                    c
                },
                "orchestrator::master::run::Master::run",
                short,
                long,
            )?,
        ),
    ];
    let mut json_instr = Vec::new();
    match counted[0].1 {
        None => println!("\n(instructions per step skipped: valgrind is not installed)"),
        Some(floor) => {
            println!(
                "\nB1, instructions per step (callgrind inside the loop function, marginal \
                 between {short} and {long} steps)"
            );
            for (name, n) in &counted {
                if let Some(n) = n {
                    println!("{name:<55} {n:>8.0} {:>6.2}× floor", n / floor);
                    json_instr.push(serde_json::json!({"name": name, "instructions_per_step": n,
                        "ratio_to_floor": n / floor}));
                }
            }
        }
    }

    println!("\nB2: where a step's time goes (criterion, median)");
    let b2 = criterion(quick)?;
    for (name, us) in &b2 {
        println!("{name:<55} {us:>9.3} µs");
    }

    println!(
        "\nB3: sweep throughput (whole `orchestrator sweep` process, median of the repetitions)"
    );
    let b3 = sweep(&orch_bin, &system, &out_dir, quick)?;
    for row in &b3 {
        let wall = median(&row.walls);
        let (lo, hi) = spread(&row.walls);
        println!(
            "{} job(s): {} scenarios in {wall:.2} s ({lo:.2}..{hi:.2}, {} repetition(s)) = {:.2} runs/s",
            row.jobs,
            row.scenarios,
            row.walls.len(),
            row.scenarios as f64 / wall
        );
    }
    let scaling = (b3.len() == 2).then(|| {
        let r: Vec<f64> = b3[0]
            .walls
            .iter()
            .zip(&b3[1].walls)
            .map(|(a, b)| a / b)
            .collect();
        median(&r)
    });
    if let Some(x) = scaling {
        println!(
            "scaling {} → {} jobs: {x:.2}× (median of the per-repetition ratios)",
            b3[0].jobs, b3[1].jobs
        );
    }

    let b4 = every_environment(&floor_bin, &orch_bin, &out_dir, stop_time, reps)?;
    println!(
        "\nB4 every environment, demo scenario, learning on ({stop_time} s, median of {reps})"
    );
    println!(
        "{:<12} {:>16} {:>22} {:>9}",
        "environment", "floor µs/step", "orchestrator µs/step", "× floor"
    );
    for row in &b4 {
        println!(
            "{:<12} {:>16.3} {:>22.3} {:>8.2}×",
            row.environment,
            row.floor_us,
            row.orchestrator_us,
            row.orchestrator_us / row.floor_us
        );
    }

    let json = serde_json::json!({
        "quick": quick,
        "b4": b4.iter().map(|r| serde_json::json!({"environment": r.environment, "floor_us_per_step": r.floor_us, "orchestrator_us_per_step": r.orchestrator_us})).collect::<Vec<_>>(),
        "stop_time": stop_time,
        "b1": json_b1,
        "b2": b2.iter().map(|(n, us)| serde_json::json!({"name": n, "us": us})).collect::<Vec<_>>(),
        "b1_instructions": json_instr,
        "b3": b3.iter().map(|r| serde_json::json!({"jobs": r.jobs, "scenarios": r.scenarios, "wall_s": median(&r.walls), "walls_s": r.walls, "runs_per_s": r.scenarios as f64 / median(&r.walls)})).collect::<Vec<_>>(),
        "b3_scaling": scaling,
        "note": original_note,
        "targets": targets,
    });
    let path = out_dir.join("bench.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)?)?;
    println!("\nwritten {}", path.display());
    Ok(())
}

/// B4 for one environment: median µs per step of the floor and of the orchestrated run.
struct EnvironmentRow {
    environment: &'static str,
    floor_us: f64,
    orchestrator_us: f64,
}

/// B4: every shipped environment's demo, its floor and its orchestrated run (no per-step
/// output: the co-simulation itself), each `reps` times, alternating.
fn every_environment(
    floor_bin: &Path,
    orch_bin: &Path,
    out_dir: &Path,
    stop_time: f64,
    reps: usize,
) -> Result<Vec<EnvironmentRow>> {
    let steps = (stop_time / 1e-3_f64).round() as usize;
    let timing = out_dir.join("environment-timing.json");
    let csv = out_dir.join("environment-final-row.csv");
    let mut rows = Vec::new();
    for (environment, system) in [
        ("Helicopter", "systems/helicopter.ssd"),
        ("Arm2", "systems/arm2.ssd"),
        ("Attitude", "systems/attitude.ssd"),
    ] {
        let system = root().join(system);
        let (mut floor, mut orchestrated) = (Vec::new(), Vec::new());
        for _ in 0..reps {
            floor.push(floor_wall_of(floor_bin, environment, steps)?);
            output(
                orchestrator_run(orch_bin, &system, stop_time, false, &csv)
                    .arg("--timing-json")
                    .arg(&timing),
            )?;
            orchestrated.push(loop_seconds(&timing, false)?);
        }
        let us = |walls: &[f64]| median(walls) / steps as f64 * 1e6;
        rows.push(EnvironmentRow {
            environment,
            floor_us: us(&floor),
            orchestrator_us: us(&orchestrated),
        });
    }
    Ok(rows)
}

/// B3 for one number of jobs: the wall time of each repetition.
struct SweepRow {
    jobs: usize,
    scenarios: usize,
    walls: Vec<f64>,
}

/// B3: `orchestrator sweep` over generated mismatch scenarios, with 1 job and with all cores;
/// `reps` repetitions, each running both back to back (so that their ratio, the scaling, is
/// taken within one repetition, like the B1 ratios).
fn sweep(orch: &Path, system: &Path, out_dir: &Path, quick: bool) -> Result<Vec<SweepRow>> {
    // 60 scenarios of 25 s: about 1 s of simulation a sweep on one core, so that the process's
    // own start (extracting and loading the FMUs, ~35 ms) weighs little in the scaling.
    let n = if quick { 4 } else { 60 };
    let stop = if quick { "1" } else { "25" };
    let reps = if quick { 1 } else { 5 };
    let scenarios = out_dir.join("scenarios.csv");
    let mut text =
        String::from("name,controller.mismatch.M,controller.mismatch.Jy,controller.learning\n");
    for i in 0..n {
        // Mass factors 1.0 … 1.4 and yaw-inertia factors 0.2 … 0.4, learning on and off.
        let x = i as f64 / n as f64;
        text.push_str(&format!(
            "s{i},{},{},{}\n",
            1.0 + 0.4 * x,
            0.2 + 0.2 * x,
            i % 2 == 0
        ));
    }
    std::fs::write(&scenarios, text)?;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut rows: Vec<SweepRow> = [1, cores]
        .into_iter()
        .enumerate()
        .filter(|&(i, jobs)| i == 0 || jobs != 1)
        .map(|(_, jobs)| SweepRow {
            jobs,
            scenarios: n,
            walls: Vec::new(),
        })
        .collect();
    for _ in 0..reps {
        for row in &mut rows {
            let dir: PathBuf = out_dir.join(format!("sweep-{}", row.jobs));
            let (w, _) = timed(
                Command::new(orch)
                    .arg("-q")
                    .arg("sweep")
                    .arg(system)
                    .arg("--scenarios")
                    .arg(&scenarios)
                    .args(["--jobs", &row.jobs.to_string(), "--stop-time", stop])
                    .arg("--out")
                    .arg(&dir),
            )?;
            row.walls.push(w);
        }
    }
    Ok(rows)
}
