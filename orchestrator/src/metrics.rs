//! The metrics of docs/design.md §6, computed from full-resolution results (every communication step).
//!
//! Windows, with N steps, t_k = t_start + k·h and t_end = t_N:
//! - tracking errors, actuator inputs, saturation and constraint violation: rows k = 0 … N−1
//!   (the samples at which inputs were computed and applied; the row at t_end is not counted);
//!   "last 5 s" = t_k ≥ t_end − 5;
//! - learning signals (residual norm): rows k = 1 … N, i.e. the learning updates (the update at
//!   t_k uses the interval [t_{k−1}, t_k]); "last 5 s" = t_end − 5 < t_k ≤ t_end;
//! - final values: the row at t_end (`final_J_hat`, `final_phi`, `final_state_at_T`,
//!   `final_f_hat`).
//!
//! Key names follow the discovered [`Environment`]; for the helicopter they are those of the
//! reference's `metrics.json`.

use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::environment::Environment;
use crate::master::whole_steps;
use crate::results::TimeSeries;
use crate::slave::Value;
use crate::system::{LoadedSystem, ParamOverride};

/// Where the signals are and the controller constants the metrics need.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsSpec {
    /// The loop's shape: components, positions, states and actuator inputs.
    pub env: Environment,
    /// Input limit u_max: a step is saturated if any |input| ≥ u_max (∞: never).
    pub u_max: f64,
    /// Barrier bounds kb, one per position (declared unit): a step violates the constraint if
    /// any |pos − pos_d| ≥ kb_i (∞: never).
    pub kb: Vec<f64>,
    /// Length of the final window (s), 5 in docs/design.md §6.
    pub last_window: f64,
}

impl MetricsSpec {
    /// The spec for `env` with no input limit and no barrier (∞) and the 5 s final window.
    pub fn new(env: Environment) -> MetricsSpec {
        let n = env.positions.len();
        MetricsSpec {
            env,
            u_max: f64::INFINITY,
            kb: vec![f64::INFINITY; n],
            last_window: 5.0,
        }
    }

    /// The spec for `env` in `scenario` run with `overrides`: the controller's `u_max` and
    /// `kb[1]` … `kb[n]` as they will be at initialization (override, else binding, else start
    /// value; ∞ if the controller has no such Real variable).
    pub fn for_scenario(
        scenario: &LoadedSystem,
        overrides: &[ParamOverride],
        env: &Environment,
    ) -> MetricsSpec {
        let param = |name: &str| match scenario.effective_value(overrides, &env.controller, name) {
            Some(Value::Real(x)) => x,
            _ => f64::INFINITY,
        };
        MetricsSpec {
            u_max: param("u_max"),
            kb: (1..=env.positions.len())
                .map(|i| param(&format!("kb[{i}]")))
                .collect(),
            ..MetricsSpec::new(env.clone())
        }
    }
}

/// The metrics of one run: the run's size, then the named scalars in display order
/// ([`row_names`]), the final states and the final compensation estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// N, the number of communication steps.
    pub n_steps: u64,
    /// Communication step size h (s).
    pub dt: f64,
    /// t_end − t_start (s), key `T`.
    pub t: f64,
    /// The scalar metrics `(key, value)` in display order: per position the tracking errors,
    /// per input its RMS and max, then saturation, constraint violation, residual norms,
    /// `final_J_hat`, `final_phi`.
    pub scalars: Vec<(String, f64)>,
    /// The plant states at t_end `(state, value)` (key `final_state_at_T`, an array).
    pub final_state: Vec<(String, f64)>,
    /// The controller's `fhat_<pos>` at t_end `(pos, value)` (key `final_f_hat`, an array).
    pub final_f_hat: Vec<(String, f64)>,
    /// Wall time of the run (s), if measured.
    pub wall_s: Option<f64>,
    /// Wall time per step (s), if measured.
    pub wall_s_per_step: Option<f64>,
}

/// As `metrics.json`: `n_steps`, `dt`, `T`, the scalars, `final_state_at_T`, `final_f_hat`,
/// then `wall_s` and `wall_s_per_step` when measured.
impl Serialize for Metrics {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("n_steps", &self.n_steps)?;
        m.serialize_entry("dt", &self.dt)?;
        m.serialize_entry("T", &self.t)?;
        for (k, v) in &self.scalars {
            m.serialize_entry(k, v)?;
        }
        let values = |v: &[(String, f64)]| v.iter().map(|(_, x)| *x).collect::<Vec<f64>>();
        m.serialize_entry("final_state_at_T", &values(&self.final_state))?;
        m.serialize_entry("final_f_hat", &values(&self.final_f_hat))?;
        if let Some(w) = self.wall_s {
            m.serialize_entry("wall_s", &w)?;
        }
        if let Some(w) = self.wall_s_per_step {
            m.serialize_entry("wall_s_per_step", &w)?;
        }
        m.end()
    }
}

/// Metrics could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("metrics: {0}")]
pub struct MetricsError(pub String);

/// The scalar metric keys of `env` in display order (the keys of [`Metrics::scalars`]): for
/// each statistic `rms_err`, `max_abs_err`, then the same over the last 5 s, one key per
/// position `<stat>_<pos><unit>[_last5s]` (unit `_deg` for radians, e.g.
/// `rms_err_theta_deg`, `max_abs_err_x_m_last5s`); then `rms_<input>` per input,
/// `max_abs_<input>` per input; then the loop-wide metrics.
pub fn row_names(env: &Environment) -> Vec<String> {
    let mut names = Vec::new();
    for (stat, window) in [
        ("rms_err", ""),
        ("max_abs_err", ""),
        ("rms_err", "_last5s"),
        ("max_abs_err", "_last5s"),
    ] {
        for p in &env.positions {
            names.push(format!("{stat}_{}{}{window}", p.name, p.metric_suffix()));
        }
    }
    for stat in ["rms", "max_abs"] {
        for u in &env.inputs {
            names.push(format!("{stat}_{}", u.name));
        }
    }
    names.extend(
        [
            "frac_steps_u_saturated",
            "frac_steps_constraint_violated",
            "mean_residual_norm_last5s",
            "mean_residual_norm_all",
            "final_J_hat",
            "final_phi",
        ]
        .map(str::to_owned),
    );
    names
}

/// The names of [`Metrics::columns`] for `env` (the metric columns of a sweep's summary):
/// `n_steps`, `dt`, `T`, [`row_names`], `final_<state>` per state, `final_fhat_<pos>` per
/// estimate.
pub fn column_names(env: &Environment) -> Vec<String> {
    let mut names: Vec<String> = ["n_steps", "dt", "T"].map(str::to_owned).to_vec();
    names.extend(row_names(env));
    names.extend(env.states.iter().map(|s| format!("final_{}", s.name)));
    names.extend(env.estimates.iter().map(|p| format!("final_fhat_{p}")));
    names
}

impl Metrics {
    /// The scalar metrics as `(key, value)` in display order.
    pub fn rows(&self) -> Vec<(&str, f64)> {
        self.scalars.iter().map(|(k, v)| (k.as_str(), *v)).collect()
    }

    /// The scalar metric `key`, if there is one.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.scalars.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }

    /// Every metric of docs/design.md §6 as `(name, value)`, named as in [`column_names`]:
    /// `n_steps`, `dt`, `T`, then [`rows`](Self::rows), then the final state (`final_<state>`:
    /// the elements of `final_state_at_T`) and the final f̂ (`final_fhat_<pos>`: of
    /// `final_f_hat`). No timing.
    pub fn columns(&self) -> Vec<(String, f64)> {
        let mut c = vec![
            ("n_steps".to_owned(), self.n_steps as f64),
            ("dt".to_owned(), self.dt),
            ("T".to_owned(), self.t),
        ];
        c.extend(self.scalars.iter().cloned());
        c.extend(
            self.final_state
                .iter()
                .map(|(s, v)| (format!("final_{s}"), *v)),
        );
        c.extend(
            self.final_f_hat
                .iter()
                .map(|(p, v)| (format!("final_fhat_{p}"), *v)),
        );
        c
    }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.map(f64::abs).fold(f64::NAN, f64::max)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x;
        n += 1;
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Compute the metrics of `series`, which must hold every communication step k = 0 … N (as
/// recorded by a [`TimeSeries::new`] observer).
pub fn compute(series: &TimeSeries, spec: &MetricsSpec) -> Result<Metrics, MetricsError> {
    let rows = series.len();
    if rows < 2 {
        return Err(MetricsError(format!(
            "need at least two rows (t_start and t_end), got {rows}"
        )));
    }
    if series.steps.iter().enumerate().any(|(i, &k)| k != i as u64) {
        return Err(MetricsError(
            "the results do not hold every communication step (record every step for metrics)"
                .into(),
        ));
    }
    let col = |label: String| -> Result<Vec<f64>, MetricsError> {
        series
            .column(&label)
            .ok_or_else(|| MetricsError(format!("no column {label:?} in the results")))
    };
    let env = &spec.env;
    let cols = |names: Vec<String>| names.into_iter().map(col).collect::<Result<Vec<_>, _>>();
    let positions = cols(
        env.positions
            .iter()
            .map(|p| env.plant_column(&p.name))
            .collect(),
    )?;
    let references = cols(
        env.positions
            .iter()
            .map(|p| env.controller_column(&format!("{}_d", p.name)))
            .collect(),
    )?;
    let states = cols(
        env.states
            .iter()
            .map(|s| env.plant_column(&s.name))
            .collect(),
    )?;
    let inputs = cols(
        env.inputs
            .iter()
            .map(|u| env.controller_column(&u.name))
            .collect(),
    )?;
    let estimates = cols(
        env.estimates
            .iter()
            .map(|p| env.controller_column(&format!("fhat_{p}")))
            .collect(),
    )?;
    let j_hat = col(env.controller_column("J_hat"))?;
    let phi = col(env.controller_column("phi"))?;
    let residual = col(env.controller_column("residual_norm"))?;

    let n = rows - 1; // N steps; rows 0 … N
    let t = &series.times;
    let t_end = t[n];
    let h = series
        .grid
        .map(|g| g.step)
        .unwrap_or_else(|| (t_end - t[0]) / n as f64);
    // The final window as a whole number of steps when it is one (exact), else by time.
    let window_steps = whole_steps(spec.last_window, h);
    let in_last = |k: usize| match window_steps {
        Some(w) => k as u64 + w >= n as u64,
        None => t[k] >= t_end - spec.last_window,
    };
    let in_last_update = |k: usize| match window_steps {
        Some(w) => k as u64 + w > n as u64,
        None => t[k] > t_end - spec.last_window,
    };

    let applied = 0..n; // k = 0 … N−1
    // Tracking errors in the declared unit (for the barrier) and the reported one.
    let errors: Vec<Vec<f64>> = positions
        .iter()
        .zip(&references)
        .map(|(x, r)| applied.clone().map(|k| x[k] - r[k]).collect())
        .collect();
    let reported: Vec<Vec<f64>> = errors
        .iter()
        .zip(&env.positions)
        .map(|(e, p)| {
            if p.in_radians() {
                e.iter().map(|x| x.to_degrees()).collect()
            } else {
                e.iter().map(|x| x * p.scale()).collect()
            }
        })
        .collect();
    let last: Vec<usize> = applied.clone().filter(|&k| in_last(k)).collect();
    let saturated = applied
        .clone()
        .filter(|&k| inputs.iter().any(|u| u[k].abs() >= spec.u_max))
        .count();
    let kb = |i: usize| spec.kb.get(i).copied().unwrap_or(f64::INFINITY);
    let violated = applied
        .clone()
        .filter(|&k| errors.iter().enumerate().any(|(i, e)| e[k].abs() >= kb(i)))
        .count();
    let mut values: Vec<f64> = Vec::new();
    values.extend(reported.iter().map(|e| rms(e.iter().copied())));
    values.extend(reported.iter().map(|e| max_abs(e.iter().copied())));
    values.extend(reported.iter().map(|e| rms(last.iter().map(|&k| e[k]))));
    values.extend(reported.iter().map(|e| max_abs(last.iter().map(|&k| e[k]))));
    values.extend(inputs.iter().map(|u| rms(applied.clone().map(|k| u[k]))));
    values.extend(
        inputs
            .iter()
            .map(|u| max_abs(applied.clone().map(|k| u[k]))),
    );
    let updates = 1..=n; // k = 1 … N
    values.extend([
        saturated as f64 / n as f64,
        violated as f64 / n as f64,
        mean(
            updates
                .clone()
                .filter(|&k| in_last_update(k))
                .map(|k| residual[k]),
        ),
        mean(updates.map(|k| residual[k])),
        j_hat[n],
        phi[n],
    ]);
    let names = row_names(env);
    debug_assert_eq!(names.len(), values.len());
    Ok(Metrics {
        n_steps: n as u64,
        dt: h,
        t: t_end - t[0],
        scalars: names.into_iter().zip(values).collect(),
        final_state: env
            .states
            .iter()
            .zip(&states)
            .map(|(s, x)| (s.name.clone(), x[n]))
            .collect(),
        final_f_hat: env
            .estimates
            .iter()
            .zip(&estimates)
            .map(|(p, x)| (p.clone(), x[n]))
            .collect(),
        wall_s: None,
        wall_s_per_step: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::fixtures::{controller, plant, wiring};

    /// For example the helicopter's shape: pitch θ and yaw ψ (rad), voltages Vp, Vy.
    fn helicopter_like() -> Environment {
        let pos = [("theta", "rad"), ("psi", "rad")];
        let ins = ["Vp", "Vy"];
        let (p, c) = (plant(&pos, &ins), controller(&pos, &ins.map(|i| (i, "V"))));
        Environment::discover(
            &[("plant", &p), ("controller", &c)],
            &wiring(&pos, &ins),
            None,
            None,
        )
        .unwrap()
    }

    fn spec() -> MetricsSpec {
        MetricsSpec {
            u_max: 50.0,
            kb: vec![0.5, 1.6],
            ..MetricsSpec::new(helicopter_like())
        }
    }

    const LABELS: [&str; 13] = [
        "plant.theta",
        "plant.psi",
        "plant.dtheta",
        "plant.dpsi",
        "controller.Vp",
        "controller.Vy",
        "controller.theta_d",
        "controller.psi_d",
        "controller.J_hat",
        "controller.phi",
        "controller.residual_norm",
        "controller.fhat_theta",
        "controller.fhat_psi",
    ];

    /// h = 1 s, N = 8 steps, window 5 s: errors over k = 0…7 (last window k = 3…7), updates over
    /// k = 1…8 (last window k = 4…8).
    fn series() -> TimeSeries {
        let mut ts = TimeSeries::new();
        ts.labels = LABELS.iter().map(|s| s.to_string()).collect();
        for k in 0..=8u64 {
            let kf = k as f64;
            let theta = 0.01 * kf; // error θ − θd = 0.01·k rad
            let psi = if k == 2 { 2.0 } else { 0.0 }; // one violation of kb₂ = 1.6 at k = 2
            let vp = if k == 8 { 99.0 } else { 10.0 * kf }; // |Vp| ≥ 50 at k = 5, 6, 7 (8 excluded)
            ts.push_row(
                k,
                kf,
                &[
                    theta, psi, 0.1, 0.2, vp, -1.0, 0.0, 0.0, kf, -kf, kf, 0.5, -0.5,
                ],
            );
        }
        ts
    }

    #[test]
    fn windows_follow_design_section_6() {
        let m = compute(&series(), &spec()).unwrap();
        let deg = |x: f64| x.to_degrees();
        let get = |k: &str| m.get(k).unwrap_or_else(|| panic!("{k}"));
        assert_eq!(m.n_steps, 8);
        let e: Vec<f64> = (0..8).map(|k| deg(0.01 * k as f64)).collect();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        assert!((get("rms_err_theta_deg") - rms(&e)).abs() < 1e-12);
        assert_eq!(get("max_abs_err_theta_deg"), e[7]);
        assert!((get("rms_err_theta_deg_last5s") - rms(&e[3..8])).abs() < 1e-12);
        assert_eq!(get("max_abs_err_theta_deg_last5s"), e[7]);
        assert_eq!(get("max_abs_err_psi_deg"), deg(2.0));
        assert_eq!(get("max_abs_err_psi_deg_last5s"), 0.0);
        assert_eq!(get("max_abs_Vp"), 70.0); // the row at t_end (99 V) is not counted
        assert_eq!(get("frac_steps_u_saturated"), 3.0 / 8.0);
        assert_eq!(get("frac_steps_constraint_violated"), 1.0 / 8.0);
        assert_eq!(get("rms_Vy"), 1.0);
        // residual_norm = k: mean over k = 1…8 and over k = 4…8.
        assert_eq!(get("mean_residual_norm_all"), 4.5);
        assert_eq!(get("mean_residual_norm_last5s"), 6.0);
        assert_eq!(get("final_J_hat"), 8.0);
        assert_eq!(get("final_phi"), -8.0);
        let values = |v: &[(String, f64)]| v.iter().map(|(_, x)| *x).collect::<Vec<_>>();
        assert_eq!(values(&m.final_state), [0.08, 0.0, 0.1, 0.2]);
        assert_eq!(values(&m.final_f_hat), [0.5, -0.5]);
    }

    #[test]
    fn json_keeps_the_reference_keys_in_their_order() {
        let mut m = compute(&series(), &spec()).unwrap();
        m.wall_s = Some(1.5);
        let json = serde_json::to_string(&m).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let keys = [
            "n_steps",
            "dt",
            "T",
            "rms_err_theta_deg",
            "rms_err_psi_deg",
            "max_abs_err_theta_deg",
            "max_abs_err_psi_deg",
            "rms_err_theta_deg_last5s",
            "rms_err_psi_deg_last5s",
            "max_abs_err_theta_deg_last5s",
            "max_abs_err_psi_deg_last5s",
            "rms_Vp",
            "rms_Vy",
            "max_abs_Vp",
            "max_abs_Vy",
            "frac_steps_u_saturated",
            "frac_steps_constraint_violated",
            "mean_residual_norm_last5s",
            "mean_residual_norm_all",
            "final_J_hat",
            "final_phi",
            "final_state_at_T",
            "final_f_hat",
            "wall_s",
        ];
        // Keys in the text in this order (serde_json's map would sort them).
        let mut at = 0;
        for k in keys {
            let quoted = format!("\"{k}\":");
            let i = json[at..]
                .find(&quoted)
                .unwrap_or_else(|| panic!("{k} after {at}"));
            at += i + quoted.len();
        }
        assert_eq!(v.as_object().unwrap().len(), keys.len());
        assert_eq!(v["n_steps"], serde_json::json!(8));
        assert_eq!(
            v["final_state_at_T"],
            serde_json::json!([0.08, 0.0, 0.1, 0.2])
        );
        assert!(v.get("wall_s_per_step").is_none());
    }

    #[test]
    fn columns_name_every_metric_in_order() {
        let m = compute(&series(), &spec()).unwrap();
        let cols = m.columns();
        let names: Vec<String> = cols.iter().map(|(n, _)| n.clone()).collect();
        assert_eq!(names, column_names(&spec().env));
        assert_eq!(names.len(), 27);
        assert_eq!(
            names[names.len() - 6..],
            [
                "final_theta",
                "final_psi",
                "final_dtheta",
                "final_dpsi",
                "final_fhat_theta",
                "final_fhat_psi"
            ]
        );
        let rows = m.rows();
        for (c, r) in cols[3..3 + rows.len()].iter().zip(&rows) {
            assert_eq!((c.0.as_str(), c.1), *r);
        }
        assert_eq!(cols[0], ("n_steps".to_owned(), 8.0));
        assert_eq!(cols[2], ("T".to_owned(), 8.0));
        let tail: Vec<f64> = cols[cols.len() - 6..].iter().map(|(_, v)| *v).collect();
        assert_eq!(tail, [0.08, 0.0, 0.1, 0.2, 0.5, -0.5]);
    }

    #[test]
    fn one_length_coordinate_is_reported_in_its_unit() {
        // For example a cart: x in metres, force F; error x − x_d = 0.1·k m, F = k N.
        let pos = [("x", "m")];
        let (p, c) = (plant(&pos, &["F"]), controller(&pos, &[("F", "N")]));
        let env = Environment::discover(
            &[("plant", &p), ("controller", &c)],
            &wiring(&pos, &["F"]),
            None,
            None,
        )
        .unwrap();
        let spec = MetricsSpec {
            u_max: 3.0,
            kb: vec![0.45],
            ..MetricsSpec::new(env.clone())
        };
        let mut ts = TimeSeries::new();
        ts.labels = [
            "plant.x",
            "plant.dx",
            "controller.F",
            "controller.x_d",
            "controller.J_hat",
            "controller.phi",
            "controller.residual_norm",
            "controller.fhat_x",
        ]
        .map(str::to_owned)
        .to_vec();
        for k in 0..=8u64 {
            let kf = k as f64;
            ts.push_row(k, kf, &[1.0 + 0.1 * kf, 0.5, kf, 1.0, 2.0, 3.0, 1.0, 7.0]);
        }
        let m = compute(&ts, &spec).unwrap();
        let names: Vec<&str> = m.rows().into_iter().map(|(k, _)| k).collect();
        assert_eq!(
            names,
            [
                "rms_err_x_m",
                "max_abs_err_x_m",
                "rms_err_x_m_last5s",
                "max_abs_err_x_m_last5s",
                "rms_F",
                "max_abs_F",
                "frac_steps_u_saturated",
                "frac_steps_constraint_violated",
                "mean_residual_norm_last5s",
                "mean_residual_norm_all",
                "final_J_hat",
                "final_phi"
            ]
        );
        let e: Vec<f64> = (0..8).map(|k| (1.0 + 0.1 * k as f64) - 1.0).collect();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let get = |k: &str| m.get(k).unwrap();
        assert!((get("rms_err_x_m") - rms(&e)).abs() < 1e-15);
        assert!((get("rms_err_x_m_last5s") - rms(&e[3..])).abs() < 1e-15);
        assert_eq!(get("max_abs_err_x_m"), e[7]);
        assert_eq!(get("max_abs_F"), 7.0);
        assert!((get("rms_F") - (140.0f64 / 8.0).sqrt()).abs() < 1e-14);
        assert_eq!(get("frac_steps_u_saturated"), 5.0 / 8.0); // F = 3 … 7
        assert_eq!(get("frac_steps_constraint_violated"), 3.0 / 8.0); // e ≥ 0.45: k = 5, 6, 7
        assert_eq!(
            column_names(&env)[3 + names.len()..],
            ["final_x", "final_dx", "final_fhat_x"]
        );
        assert_eq!(
            m.columns()[3 + names.len()..]
                .iter()
                .map(|(_, v)| *v)
                .collect::<Vec<_>>(),
            [1.0 + 0.1 * 8.0, 0.5, 7.0]
        );
    }

    #[test]
    fn three_angles_give_one_key_per_axis() {
        let pos = [("roll", "rad"), ("pitch", "rad"), ("yaw", "rad")];
        let ins = ["tau_x", "tau_y", "tau_z"];
        let (p, c) = (
            plant(&pos, &ins),
            controller(&pos, &ins.map(|i| (i, "N.m"))),
        );
        let env = Environment::discover(
            &[("plant", &p), ("controller", &c)],
            &wiring(&pos, &ins),
            None,
            None,
        )
        .unwrap();
        let names = row_names(&env);
        assert_eq!(
            names[..4],
            [
                "rms_err_roll_deg",
                "rms_err_pitch_deg",
                "rms_err_yaw_deg",
                "max_abs_err_roll_deg"
            ]
        );
        assert_eq!(names[9], "max_abs_err_roll_deg_last5s");
        assert_eq!(
            names[12..18],
            [
                "rms_tau_x",
                "rms_tau_y",
                "rms_tau_z",
                "max_abs_tau_x",
                "max_abs_tau_y",
                "max_abs_tau_z"
            ]
        );
        assert_eq!(column_names(&env).len(), 3 + names.len() + 6 + 3);
        // Errors of 1°, 2°, 3° (as radians) on every row.
        let mut ts = TimeSeries::new();
        let mut labels: Vec<String> = Vec::new();
        let mut row: Vec<f64> = Vec::new();
        for (i, (p, _)) in pos.iter().enumerate() {
            labels.push(format!("plant.{p}"));
            row.push(((i + 1) as f64).to_radians());
            labels.push(format!("controller.{p}_d"));
            row.push(0.0);
            labels.push(format!("plant.d{p}"));
            row.push(0.0);
        }
        for i in ins {
            labels.push(format!("controller.{i}"));
            row.push(-2.0);
        }
        for v in ["J_hat", "phi", "residual_norm"] {
            labels.push(format!("controller.{v}"));
            row.push(0.0);
        }
        for (p, _) in pos {
            labels.push(format!("controller.fhat_{p}"));
            row.push(0.0);
        }
        ts.labels = labels;
        for k in 0..=4u64 {
            ts.push_row(k, k as f64, &row);
        }
        let m = compute(&ts, &MetricsSpec::new(env)).unwrap();
        for (i, axis) in ["roll", "pitch", "yaw"].iter().enumerate() {
            let v = m.get(&format!("rms_err_{axis}_deg")).unwrap();
            assert!((v - (i + 1) as f64).abs() < 1e-12, "{axis}: {v}");
        }
        assert_eq!(m.get("max_abs_tau_z"), Some(2.0));
        assert_eq!(m.get("frac_steps_u_saturated"), Some(0.0)); // no u_max: never
    }

    #[test]
    fn thinned_results_and_missing_columns_are_refused() {
        let mut ts = series();
        ts.steps[3] = 30;
        assert!(compute(&ts, &spec()).is_err());
        let mut spec = spec();
        spec.env.controller = "ctrl".into();
        let e = compute(&series(), &spec).unwrap_err();
        assert!(e.to_string().contains("ctrl.theta_d"), "{e}");
    }
}
