//! Open-loop checks of the plant against the original run's data in `tests/data/reference/`.
//!
//! The full closed-loop parity test belongs to the controller; here: the reference trajectory
//! columns, the nominal parameters of `config.json`, and the very first plant call (from rest,
//! with row 0's voltages), whose internal step count `metrics.json` records.

mod common;

use common::{Csv, reference_path};
use dynamics::{DormandPrince, IntegratorSettings, Reference};
use environments::environment::{Environment, nominal};
use environments::{Helicopter, Model};

/// Row-0 voltages of both reference runs (the controller's output at t = 0, from rest).
const U0: [f64; 2] = [3.7621429348197957, 31.84125793910562];

fn json(rel: &str) -> serde_json::Value {
    let path = reference_path(rel);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn reference_columns_match_trajectory_csv() {
    let reference = Helicopter::reference();
    for run in ["default_on", "default_off"] {
        let csv = Csv::read(&reference_path(&format!("{run}/trajectory.csv")));
        assert_eq!(csv.rows.len(), 2500);
        let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        let mut worst: f64 = 0.0;
        let mut exact = 0;
        for row in 0..csv.rows.len() {
            let t = csv.f64(row, "t");
            assert_eq!(t, (10 * row) as f64 * 0.001, "t of row {row}");
            reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
            let want = csv.f64s(row, ["theta_ref", "psi_ref"]);
            for i in 0..2 {
                worst = worst.max((xd[i] - want[i]).abs());
            }
            exact += usize::from(xd == want);
        }
        assert!(worst <= 1e-15, "{run}: worst reference error {worst:e}");
        // c4dynamics' (10·sin t)·(π/180) order is reproduced, so in fact every row is exact.
        assert_eq!(exact, csv.rows.len(), "{run}: rows not bit-identical");
        assert_eq!(csv.f64s(0, ["Vp", "Vy"]), U0);
    }
}

#[test]
fn config_env_params_are_the_nominal_parameters() {
    for run in ["default_on", "default_off"] {
        let config = json(&format!("{run}/config.json"));
        // Every parameter of the table, by name, at its nominal value, and nothing else.
        let given = config["env_params"].as_object().unwrap();
        assert_eq!(given.len(), Helicopter::PARAMETERS.len(), "{run}");
        for p in Helicopter::PARAMETERS {
            assert_eq!(given[p.name].as_f64(), Some(p.default), "{run}: {}", p.name);
        }
        let ivp = &config["solve_ivp"];
        let s = IntegratorSettings::default();
        assert_eq!(ivp["method"], "RK45");
        assert_eq!(ivp["rtol"].as_f64(), Some(s.rtol));
        assert_eq!(ivp["atol"].as_f64(), Some(s.atol));
        assert_eq!(config["args"]["dt"].as_f64(), Some(s.max_step));
    }
}

/// From rest with row 0's voltages over the first 1 ms: the same 2 internal steps (14
/// evaluations) as the reference's first call, and the reference solver's result to 1e-15
/// relative (value from `environments/tests/data/rk45_vectors.csv`, first row).
#[test]
fn first_call_from_rest_takes_two_internal_steps() {
    let heli = Model::<Helicopter>::new(nominal::<Helicopter>());
    let mut dp = DormandPrince::<4>::default();
    let mut x = [0.0; 4];
    let stats = heli
        .integrate(&mut dp, 0.0, &mut x, &U0, &[0.0, 0.0], 0.001)
        .unwrap();
    assert_eq!(stats.internal_steps, 2);
    assert_eq!(stats.rejected, 0);
    assert_eq!(stats.nfev, 14);
    let metrics = json("default_on/metrics.json");
    assert_eq!(
        metrics["rk45_internal_steps_per_call_first10"][0].as_u64(),
        Some(stats.internal_steps)
    );
    assert!(x.iter().all(|v| v.is_finite()));
    let want = [
        -5.484649508982046e-08,
        7.22150296054698e-07,
        -0.00010967848795633598,
        0.0014419534086653628,
    ];
    for (got, want) in x.iter().zip(want) {
        assert!(
            (got - want).abs() <= 1e-15 * want.abs(),
            "{x:?} vs {want:?}"
        );
    }
}

/// Self-consistency at t = 0: the integrated trajectory's slope equals F + G·u (and the
/// velocities) — a Richardson-extrapolated forward difference over 10 µs / 5 µs, whose
/// truncation error is O(h²) ≈ 1e-9.
#[test]
fn integrated_slope_at_start_matches_f_plus_g_u() {
    let heli = Model::<Helicopter>::new(nominal::<Helicopter>());
    let x0 = [0.0; 4];
    let end = |h: f64| {
        let mut x = x0;
        heli.integrate(
            &mut DormandPrince::default(),
            0.0,
            &mut x,
            &U0,
            &[0.0, 0.0],
            h,
        )
        .unwrap();
        x
    };
    let h = 1e-5;
    let (xh, xh2) = (end(h), end(h / 2.0));
    let (mut f, mut g, mut gd) = ([0.0; 2], [0.0; 4], [0.0; 4]);
    Helicopter::dynamics(heli.params(), &x0, &mut f, &mut g, &mut gd);
    let want = [
        0.0,
        0.0,
        f[0] + g[0] * U0[0] + g[1] * U0[1],
        f[1] + g[2] * U0[0] + g[3] * U0[1],
    ];
    for i in 0..4 {
        let d1 = (xh[i] - x0[i]) / h;
        let d2 = (xh2[i] - x0[i]) / (h / 2.0);
        let slope = 2.0 * d2 - d1;
        assert!(
            (slope - want[i]).abs() <= 1e-6,
            "component {i}: slope {slope} vs F+Gu {}",
            want[i]
        );
    }
    // The 1 ms result itself is finite and moved in the direction of F + G·u.
    let x1 = end(1e-3);
    assert!(x1.iter().all(|v| v.is_finite()));
    assert!(x1[2] * want[2] > 0.0 && x1[3] * want[3] > 0.0);
}
