//! Parity with the original notebook (docs/design.md §8): the learning controller with the seed-42
//! network in a closed loop with the nominal helicopter, integrated by one Dormand–Prince call
//! (scipy RK45 equivalent) per 1 ms step with the voltages held, for 25 s, learning on and off,
//! against `tests/data/reference/default_{on,off}/`.
//!
//! Row k of `trajectory.csv` (every 10 ms) holds the state and reference at `t_k`, the voltages
//! and `f̂` computed at `t_k`, and the `J_hat`, `phi`, `residual_norm` of the learning update
//! that uses `X_{k+1}` — our controller's outputs one communication step later.
//!
//! Run with `--nocapture` to see the deviations achieved.
//!
//! Besides the reference (a tolerance of 1e-9 rad, docs/design.md §8), each run is compared with
//! a golden run of this implementation (`tests/golden/golden_<scenario>.csv`, every 100 ms) at
//! 1e-12: a refactor that changes the numbers by more than rounding noise fails here. After an
//! intended change of the numerics, rewrite the golden files with
//! `GOLDEN_UPDATE=1 cargo test --release -p environments --test parity` and say why in the
//! commit.

use std::path::PathBuf;

use dynamics::{DormandPrince, IntegratorSettings, Reference};
use environments::environment::{Environment, nominal};
use environments::{Helicopter, Model, believed_model, demo_factors};
use learning_controller::{ControllerConfig, LearningController, Network};

const H: f64 = 0.001;
const STEPS: usize = 25_000;

fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/reference")
}

/// One communication point of the closed loop.
#[derive(Debug, Clone)]
struct Row {
    t: f64,
    x: [f64; 4],
    xd: [f64; 2],
    u: [f64; 2],
    fhat: [f64; 2],
    j_hat: f64,
    phi: f64,
    residual_norm: f64,
}

struct Run {
    /// Rows k = 0 … STEPS (t_0 … t_end).
    rows: Vec<Row>,
    /// ‖Wa‖_F and ‖Wc‖ after the last learning update (at t_end).
    wa_fro: f64,
    wc_norm: f64,
    internal_steps: u64,
    nfev: u64,
}

fn closed_loop(learning: bool) -> Run {
    let network = Network::from_json_file(reference_dir().join("seed42_network.json")).unwrap();
    let config = ControllerConfig {
        learning,
        ..ControllerConfig::helicopter_default()
    };
    let model =
        believed_model::<Helicopter>(&nominal::<Helicopter>(), &demo_factors::<Helicopter>())
            .unwrap();
    let mut controller = LearningController::new(model, config, network).unwrap();
    let plant = Model::<Helicopter>::new(nominal::<Helicopter>());
    let reference = Helicopter::reference();
    let mut integrator = DormandPrince::<4>::new(IntegratorSettings::default()).unwrap();

    let mut x = [0.0; 4];
    let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let mut rows = Vec::with_capacity(STEPS + 1);
    let (mut internal_steps, mut nfev) = (0, 0);
    for k in 0..=STEPS {
        let t = k as f64 * H;
        reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
        // The learning interval is the exact step (the original divides by its dt).
        let out = controller
            .compute_with_interval(t, H, &x, &xd, &dxd, &ddxd)
            .unwrap();
        let row = Row {
            t,
            x,
            xd,
            u: [out.u[0], out.u[1]],
            fhat: [out.fhat[0], out.fhat[1]],
            j_hat: out.j_hat,
            phi: out.phi,
            residual_norm: out.residual_norm,
        };
        controller.commit().unwrap();
        if k < STEPS {
            let stats = plant
                .integrate(&mut integrator, t, &mut x, &row.u, &[0.0, 0.0], H)
                .unwrap();
            internal_steps += stats.internal_steps;
            nfev += stats.nfev;
        }
        rows.push(row);
    }
    let s = controller.state();
    Run {
        rows,
        wa_fro: s.wa.norm(),
        wc_norm: s.wc.norm(),
        internal_steps,
        nfev,
    }
}

/// `trajectory.csv` as (header, rows of numbers).
fn read_trajectory(which: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = reference_dir().join(which).join("trajectory.csv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// Maximum absolute deviations per compared quantity.
#[derive(Debug, Default)]
struct Deviations {
    state: f64,
    reference: f64,
    voltage: f64,
    fhat: f64,
    j_hat: f64,
    phi: f64,
    residual_norm: f64,
}

fn compare_trajectory(which: &str, run: &Run) -> Deviations {
    let (header, rows) = read_trajectory(which);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (ct, ctheta, cthr, cvp, cf1) = (
        col("t"),
        col("theta"),
        col("theta_ref"),
        col("Vp"),
        col("fhat1"),
    );
    let (cj, cphi, crn) = (col("J_hat"), col("phi"), col("residual_norm"));
    assert_eq!(rows.len(), STEPS / 10);
    let mut d = Deviations::default();
    let up = |m: &mut f64, a: f64, b: f64| *m = m.max((a - b).abs());
    for (i, r) in rows.iter().enumerate() {
        let k = 10 * i;
        let ours = &run.rows[k];
        let next = &run.rows[k + 1];
        assert_eq!(ours.t, r[ct], "time of row {i}");
        for j in 0..4 {
            up(&mut d.state, ours.x[j], r[ctheta + j]);
        }
        for j in 0..2 {
            up(&mut d.reference, ours.xd[j], r[cthr + j]);
            up(&mut d.voltage, ours.u[j], r[cvp + j]);
            up(&mut d.fhat, ours.fhat[j], r[cf1 + j]);
        }
        up(&mut d.j_hat, next.j_hat, r[cj]);
        up(&mut d.phi, next.phi, r[cphi]);
        up(&mut d.residual_norm, next.residual_norm, r[crn]);
    }
    d
}

/// The metrics of docs/design.md §6 from every communication step.
fn metrics(run: &Run) -> Vec<(&'static str, f64)> {
    let t_end = STEPS as f64 * H;
    let r2d = 180.0 / std::f64::consts::PI;
    let applied = &run.rows[..STEPS]; // k = 0 … N−1
    let updates = &run.rows[1..]; // k = 1 … N
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let err = |rows: &[Row], j: usize| -> Vec<f64> {
        rows.iter().map(|r| (r.x[j] - r.xd[j]) * r2d).collect()
    };
    let last5: Vec<Row> = applied
        .iter()
        .filter(|r| r.t >= t_end - 5.0)
        .cloned()
        .collect();
    let volts = |j: usize| -> Vec<f64> { applied.iter().map(|r| r.u[j]).collect() };
    let rn_all: Vec<f64> = updates.iter().map(|r| r.residual_norm).collect();
    let rn_last5: Vec<f64> = updates
        .iter()
        .filter(|r| r.t > t_end - 5.0)
        .map(|r| r.residual_norm)
        .collect();
    let saturated = applied
        .iter()
        .filter(|r| r.u.iter().any(|u| u.abs() >= 50.0))
        .count() as f64
        / applied.len() as f64;
    let last = run.rows.last().unwrap();
    vec![
        ("rms_err_theta_deg", rms(&err(applied, 0))),
        ("rms_err_psi_deg", rms(&err(applied, 1))),
        ("max_abs_err_theta_deg", max_abs(&err(applied, 0))),
        ("max_abs_err_psi_deg", max_abs(&err(applied, 1))),
        ("rms_err_theta_deg_last5s", rms(&err(&last5, 0))),
        ("rms_err_psi_deg_last5s", rms(&err(&last5, 1))),
        ("max_abs_err_theta_deg_last5s", max_abs(&err(&last5, 0))),
        ("max_abs_err_psi_deg_last5s", max_abs(&err(&last5, 1))),
        ("rms_Vp", rms(&volts(0))),
        ("rms_Vy", rms(&volts(1))),
        ("max_abs_Vp", max_abs(&volts(0))),
        ("max_abs_Vy", max_abs(&volts(1))),
        ("frac_steps_u_saturated", saturated),
        ("mean_residual_norm_last5s", mean(&rn_last5)),
        ("mean_residual_norm_all", mean(&rn_all)),
        ("final_J_hat", last.j_hat),
        ("final_phi", last.phi),
        ("final_Wa_fro", run.wa_fro),
        ("final_Wc_norm", run.wc_norm),
    ]
}

fn check(which: &str, learning: bool) {
    let run = closed_loop(learning);
    let d = compare_trajectory(which, &run);
    println!("{which}: max |deviation| over the 10 ms rows: {d:#?}");

    let path = reference_dir().join(which).join("metrics.json");
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut worst = (0.0f64, "");
    for (name, ours) in metrics(&run) {
        let theirs = reference[name]
            .as_f64()
            .unwrap_or_else(|| panic!("{name} missing"));
        let rel = if theirs == 0.0 {
            ours.abs()
        } else {
            ((ours - theirs) / theirs).abs()
        };
        println!("{which}: {name:30} ours {ours:<24e} reference {theirs:<24e} rel {rel:e}");
        if rel > worst.0 {
            worst = (rel, name);
        }
        assert!(
            rel <= 1e-9,
            "{which}: metric {name}: {ours} vs {theirs} (rel {rel:e})"
        );
    }
    println!(
        "{which}: worst metric relative error {:e} ({})",
        worst.0, worst.1
    );
    let last = run.rows.last().unwrap();
    for j in 0..4 {
        let theirs = reference["final_state_at_T"][j].as_f64().unwrap();
        assert!((last.x[j] - theirs).abs() <= 1e-9, "final state {j}");
    }
    for j in 0..2 {
        let theirs = reference["final_f_hat"][j].as_f64().unwrap();
        assert!((last.fhat[j] - theirs).abs() <= 1e-6, "final f_hat {j}");
    }
    assert_eq!(
        run.internal_steps,
        reference["rk45_internal_steps_total"].as_u64().unwrap()
    );
    assert_eq!(run.nfev, reference["rk45_nfev_total"].as_u64().unwrap());

    compare_golden(which, &run);
    assert!(
        d.state <= 1e-9,
        "{which}: states deviate by {:e} rad",
        d.state
    );
    assert!(
        d.reference == 0.0,
        "{which}: reference deviates by {:e}",
        d.reference
    );
    assert!(
        d.voltage <= 1e-6,
        "{which}: voltages deviate by {:e} V",
        d.voltage
    );
    assert!(d.fhat <= 1e-6, "{which}: fhat deviates by {:e}", d.fhat);
    assert!(d.j_hat <= 1e-9, "{which}: J_hat deviates by {:e}", d.j_hat);
    assert!(d.phi <= 1e-9, "{which}: phi deviates by {:e}", d.phi);
    assert!(
        d.residual_norm <= 1e-6,
        "{which}: residual_norm deviates by {:e}",
        d.residual_norm
    );
}

/// The golden file of a scenario.
fn golden_path(which: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("tests/golden/golden_{which}.csv"))
}

/// The quantities of a row kept in the golden file, in its column order.
fn golden_values(r: &Row) -> [f64; 12] {
    [
        r.t,
        r.x[0],
        r.x[1],
        r.x[2],
        r.x[3],
        r.u[0],
        r.u[1],
        r.fhat[0],
        r.fhat[1],
        r.j_hat,
        r.phi,
        r.residual_norm,
    ]
}

/// Every 100th row against the golden run: `|ours − golden| ≤ 1e-12·max(1, |golden|)`.
fn compare_golden(which: &str, run: &Run) {
    const HEADER: &str =
        "t,theta,psi,dtheta,dpsi,Vp,Vy,fhat_theta,fhat_psi,J_hat,phi,residual_norm";
    let rows: Vec<[f64; 12]> = run.rows.iter().step_by(100).map(golden_values).collect();
    let path = golden_path(which);
    if std::env::var_os("GOLDEN_UPDATE").is_some() {
        let mut text = format!("{HEADER}\n");
        for r in &rows {
            let cells: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
            text += &(cells.join(",") + "\n");
        }
        std::fs::write(&path, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER), "{path:?}: header");
    let golden: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(golden.len(), rows.len(), "{path:?}: row count");
    let names: Vec<&str> = HEADER.split(',').collect();
    for (ours, theirs) in rows.iter().zip(&golden) {
        for ((o, g), name) in ours.iter().zip(theirs).zip(&names) {
            assert!(
                (o - g).abs() <= 1e-12 * g.abs().max(1.0),
                "{which}: {name} at t = {}: {o:e} vs golden {g:e}",
                ours[0]
            );
        }
    }
}

#[test]
fn parity_with_the_original_learning_on() {
    check("default_on", true);
}

#[test]
fn parity_with_the_original_learning_off() {
    check("default_off", false);
}
