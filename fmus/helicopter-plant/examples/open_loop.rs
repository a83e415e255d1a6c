//! Open-loop run of the helicopter, integrated in-process exactly as the `HelicopterPlant` FMU's
//! `fmi2DoStep` does it: constant inputs and disturbance torques, one integrator call per
//! communication step of length `h`, starting at `t_k = k·h` (an integer step count times `h`,
//! never accumulated).
//!
//! With no arguments it prints a short human summary of a 5 s run with the nominal parameters,
//! zero voltages and the helicopter at rest at θ = ψ = 0: the README demo.
//!
//! With arguments it prints CSV `time,theta,psi,dtheta,dpsi`, one row per communication point
//! (k = 0 … N, the initial state first), every number with full round-trip precision. The
//! cross-tool tests compare this with the FMU run under fmpy.
//!
//! ```text
//! cargo run --release -p helicopter-plant --example open_loop -- \
//!     --Dp 0.02 --M 1.1 --theta_0 0.1 --dpsi_0 -0.2 --Vp 2.5 --Vy -1.5 --step 0.001 --stop-time 2
//! ```
//!
//! Options (all optional; names are the FMU's variable names, read from the environment's
//! tables): its parameters (`--Jp … --g`, default nominal), the integrator's `--max_step --rtol
//! --atol --max_internal_steps` (default as the FMU), the initial state `--theta_0 …
//! --dpsi_0` (default 0), the inputs and disturbances `--Vp --Vy --tau_p --tau_y` (default 0,
//! held constant), `--step H` (default 0.001 s), `--stop-time T` (default 5 s), and
//! `--summary` for the human summary instead of the CSV.

use dynamics::IntegratorSettings;
use dynamics::integrator::{Integrate, StateArray};
use environments::environment::{Environment, check_parameters, nominal, state_names};
use environments::{Helicopter, Model};
use std::io::{BufWriter, Write};
use std::process::ExitCode;
use std::time::Instant;

type E = Helicopter;

const USAGE: &str = "usage: open_loop [--<parameter> VALUE]... [--<state>_0 X0]... \
[--<input> U]... [--step H] [--stop-time T] [--summary]";

/// Everything one open-loop run needs.
struct Run {
    params: <E as Environment>::Params,
    settings: IntegratorSettings,
    x0: <E as Environment>::State,
    /// Inputs, then disturbances.
    u: Vec<f64>,
    d: Vec<f64>,
    step: f64,
    stop_time: f64,
    summary: bool,
}

/// The slot of the option `name`, if it names a parameter, an initial state or an input.
fn slot<'a>(run: &'a mut Run, name: &str) -> Option<&'a mut f64> {
    if let Some(i) = E::PARAMETERS.iter().position(|p| p.name == name) {
        return Some(&mut run.params[i]);
    }
    if let Some(i) = state_names::<E>()
        .iter()
        .position(|s| format!("{s}_0") == name)
    {
        return Some(&mut run.x0[i]);
    }
    if let Some(i) = E::INPUTS.iter().position(|q| q.name == name) {
        return Some(&mut run.u[i]);
    }
    if let Some(i) = E::DISTURBANCES.iter().position(|q| q.name == name) {
        return Some(&mut run.d[i]);
    }
    match name {
        "max_step" => Some(&mut run.settings.max_step),
        "rtol" => Some(&mut run.settings.rtol),
        "atol" => Some(&mut run.settings.atol),
        "step" => Some(&mut run.step),
        "stop-time" | "stop_time" => Some(&mut run.stop_time),
        _ => None,
    }
}

fn parse_args(args: &[String]) -> Result<Run, String> {
    let mut run = Run {
        params: nominal::<E>(),
        settings: IntegratorSettings::default(),
        x0: E::initial_state(),
        u: vec![0.0; E::INPUTS.len()],
        d: vec![0.0; E::DISTURBANCES.len()],
        step: 0.001,
        stop_time: 5.0,
        summary: args.is_empty(),
    };
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        if flag == "--summary" {
            run.summary = true;
            continue;
        }
        if flag == "-h" || flag == "--help" {
            return Err(USAGE.to_string());
        }
        let name = flag
            .strip_prefix("--")
            .ok_or_else(|| format!("unexpected argument {flag:?}\n{USAGE}"))?;
        let text = it
            .next()
            .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))?;
        if name == "max_internal_steps" {
            run.settings.max_internal_steps =
                text.parse().map_err(|e| format!("{flag} {text:?}: {e}"))?;
            continue;
        }
        let v: f64 = text.parse().map_err(|e| format!("{flag} {text:?}: {e}"))?;
        *slot(&mut run, name).ok_or_else(|| format!("unknown option {flag}\n{USAGE}"))? = v;
    }
    check_parameters::<E>(&run.params, "")?;
    run.settings.validate().map_err(|e| e.to_string())?;
    if !(run.step.is_finite() && run.step > 0.0) {
        return Err(format!("--step must be > 0, got {}", run.step));
    }
    if !(run.stop_time.is_finite() && run.stop_time >= 0.0) {
        return Err(format!("--stop-time must be >= 0, got {}", run.stop_time));
    }
    Ok(run)
}

/// Integrates the run; calls `row(t_k, x_k)` for k = 0 … N.
fn simulate(run: &Run, mut row: impl FnMut(f64, &[f64; 4])) -> Result<usize, String> {
    let plant = Model::<E>::new(run.params);
    let h = run.step;
    let n = (run.stop_time / h).round() as usize;
    let mut x = run.x0;
    row(0.0, &x);
    for k in 0..n {
        let t = k as f64 * h;
        let mut integrator =
            <<E as Environment>::State as StateArray>::Integrator::with_settings(run.settings)
                .map_err(|e| e.to_string())?;
        plant
            .integrate(&mut integrator, t, &mut x, &run.u, &run.d, h)
            .map_err(|e| format!("step from t = {t} by {h} s: {e}"))?;
        row((k + 1) as f64 * h, &x);
    }
    Ok(n)
}

fn print_csv(run: &Run) -> Result<(), String> {
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let mut io_result = writeln!(out, "time,{}", state_names::<E>().join(","));
    simulate(run, |t, x| {
        if io_result.is_ok() {
            io_result = writeln!(out, "{t:?},{:?},{:?},{:?},{:?}", x[0], x[1], x[2], x[3]);
        }
    })?;
    io_result
        .and_then(|()| out.flush())
        .map_err(|e| format!("writing CSV: {e}"))
}

fn print_summary(run: &Run) -> Result<(), String> {
    let deg = 180.0 / std::f64::consts::PI;
    let mut last = (0.0, run.x0);
    let (mut min_theta, mut max_theta) = (f64::INFINITY, f64::NEG_INFINITY);
    let started = Instant::now();
    let n = simulate(run, |t, x| {
        min_theta = min_theta.min(x[0]);
        max_theta = max_theta.max(x[0]);
        last = (t, *x);
    })?;
    let wall = started.elapsed().as_secs_f64();
    let (t, x) = last;
    let named = |names: Vec<&str>, values: &[f64]| {
        names
            .iter()
            .zip(values)
            .map(|(n, v)| format!("{n} {v}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("HelicopterPlant open loop (same integration as the FMU's fmi2DoStep)");
    let params: Vec<&str> = E::PARAMETERS.iter().map(|p| p.name).collect();
    println!("  parameters: {}", named(params, &run.params));
    let inputs: Vec<&str> = E::INPUTS
        .iter()
        .chain(E::DISTURBANCES)
        .map(|q| q.name)
        .collect();
    let values: Vec<f64> = run.u.iter().chain(&run.d).copied().collect();
    println!("  inputs held constant: {}", named(inputs, &values));
    println!(
        "  initial state: theta {:.4} deg, psi {:.4} deg, dtheta {:.4} rad/s, dpsi {:.4} rad/s",
        run.x0[0] * deg,
        run.x0[1] * deg,
        run.x0[2],
        run.x0[3]
    );
    println!(
        "  {n} steps of {} s to t = {t} s: theta {:.4} deg, psi {:.4} deg, dtheta {:.4} rad/s, \
         dpsi {:.4} rad/s",
        run.step,
        x[0] * deg,
        x[1] * deg,
        x[2],
        x[3]
    );
    println!(
        "  pitch range over the run: [{:.4}, {:.4}] deg (it settles where gravity and the motors \
         balance; from rest with no voltage it swings down towards -90 deg)",
        min_theta * deg,
        max_theta * deg
    );
    println!(
        "  wall time {:.3} ms ({:.3} us per step)",
        wall * 1e3,
        wall * 1e6 / n.max(1) as f64
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = parse_args(&args).and_then(|run| {
        if run.summary {
            print_summary(&run)
        } else {
            print_csv(&run)
        }
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("open_loop: {e}");
            ExitCode::FAILURE
        }
    }
}
