//! Open-loop run of the helicopter, integrated in-process exactly as the `HelicopterPlant` FMU's
//! `fmi2DoStep` does it: constant voltages and disturbance torques, one
//! `DormandPrince::<4>::integrate` call per communication step of length `h`, starting at
//! `t_k = k·h` (an integer step count times `h`, never accumulated).
//!
//! With no arguments it prints a short human summary of a 5 s run with the default (nominal)
//! parameters, zero voltages and the helicopter at rest at θ = ψ = 0: the README demo.
//!
//! With arguments it prints CSV `time,theta,psi,dtheta,dpsi`, one row per communication point
//! (k = 0 … N, the initial state first), every number with full round-trip precision. The
//! cross-tool tests compare this with the FMU run under fmpy.
//!
//! ```text
//! cargo run --release -p fmu-plant --example open_loop -- \
//!     --Dp 0.02 --M 1.1 --theta 0.1 --dpsi -0.2 --Vp 2.5 --Vy -1.5 --step 0.001 --stop-time 2
//! ```
//!
//! Options (all optional; names are the FMU's variable names):
//! - parameters `--Jp --Jy --Dp --Dy --Kpp --Kpy --Kyp --Kyy --Lcm --M --g` (default nominal),
//!   integrator `--max_step --rtol --atol --max_internal_steps` (default as the FMU);
//! - initial state `--theta --psi --dtheta --dpsi` (default 0);
//! - inputs `--Vp --Vy --tau_p --tau_y` (default 0, held constant);
//! - `--step H` communication step (default 0.001 s), `--stop-time T` (default 5 s);
//! - `--summary` prints the human summary instead of the CSV.

use dynamics::{DormandPrince, Helicopter, HelicopterParams, IntegratorSettings};
use std::io::{BufWriter, Write};
use std::process::ExitCode;
use std::time::Instant;

const USAGE: &str = "usage: open_loop [--<parameter> VALUE]... [--theta|--psi|--dtheta|--dpsi X0] \
[--Vp|--Vy|--tau_p|--tau_y U] [--step H] [--stop-time T] [--summary]";

/// Everything one open-loop run needs.
struct Run {
    params: HelicopterParams,
    settings: IntegratorSettings,
    x0: [f64; 4],
    u: [f64; 2],
    tau: [f64; 2],
    step: f64,
    stop_time: f64,
    summary: bool,
}

fn parse_args(args: &[String]) -> Result<Run, String> {
    let mut run = Run {
        params: HelicopterParams::default(),
        settings: IntegratorSettings::default(),
        x0: [0.0; 4],
        u: [0.0; 2],
        tau: [0.0; 2],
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
        let p = &mut run.params;
        let slot: &mut f64 = match name {
            "Jp" => &mut p.jp,
            "Jy" => &mut p.jy,
            "Dp" => &mut p.dp,
            "Dy" => &mut p.dy,
            "Kpp" => &mut p.kpp,
            "Kpy" => &mut p.kpy,
            "Kyp" => &mut p.kyp,
            "Kyy" => &mut p.kyy,
            "Lcm" => &mut p.lcm,
            "M" => &mut p.m,
            "g" => &mut p.g,
            "max_step" => &mut run.settings.max_step,
            "rtol" => &mut run.settings.rtol,
            "atol" => &mut run.settings.atol,
            "theta" => &mut run.x0[0],
            "psi" => &mut run.x0[1],
            "dtheta" => &mut run.x0[2],
            "dpsi" => &mut run.x0[3],
            "Vp" => &mut run.u[0],
            "Vy" => &mut run.u[1],
            "tau_p" => &mut run.tau[0],
            "tau_y" => &mut run.tau[1],
            "step" => &mut run.step,
            "stop-time" | "stop_time" => &mut run.stop_time,
            _ => return Err(format!("unknown option {flag}\n{USAGE}")),
        };
        *slot = v;
    }
    run.params.validate()?;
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
    let plant = Helicopter { params: run.params };
    let (h, u, tau) = (run.step, run.u, run.tau);
    let n = (run.stop_time / h).round() as usize;
    let mut x = run.x0;
    row(0.0, &x);
    for k in 0..n {
        let t = k as f64 * h;
        DormandPrince::<4>::new(run.settings)
            .map_err(|e| e.to_string())?
            .integrate(|_, x| plant.derivative(x, &u, &tau), t, &mut x, h)
            .map_err(|e| format!("step from t = {t} by {h} s: {e}"))?;
        row((k + 1) as f64 * h, &x);
    }
    Ok(n)
}

fn print_csv(run: &Run) -> Result<(), String> {
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let mut io_result = writeln!(out, "time,theta,psi,dtheta,dpsi");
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
    println!("HelicopterPlant open loop (same integration as the FMU's fmi2DoStep)");
    println!(
        "  parameters: Jp {} Jy {} Dp {} Dy {} Kpp {} Kpy {} Kyp {} Kyy {} Lcm {} M {} g {}",
        run.params.jp,
        run.params.jy,
        run.params.dp,
        run.params.dy,
        run.params.kpp,
        run.params.kpy,
        run.params.kyp,
        run.params.kyy,
        run.params.lcm,
        run.params.m,
        run.params.g
    );
    println!(
        "  inputs held constant: Vp = {} V, Vy = {} V, tau_p = {} N.m, tau_y = {} N.m",
        run.u[0], run.u[1], run.tau[0], run.tau[1]
    );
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
