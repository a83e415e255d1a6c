//! The metrics of docs/design.md §6, computed from full-resolution results (every communication step).
//!
//! Windows, with N steps, t_k = t_start + k·h and t_end = t_N:
//! - tracking errors, voltages, saturation and constraint violation: rows k = 0 … N−1 (the
//!   samples at which voltages were computed and applied; the row at t_end is not counted);
//!   "last 5 s" = t_k ≥ t_end − 5;
//! - learning signals (residual norm): rows k = 1 … N, i.e. the learning updates (the update at
//!   t_k uses the interval [t_{k−1}, t_k]); "last 5 s" = t_end − 5 < t_k ≤ t_end;
//! - final values: the row at t_end (`final_J_hat`, `final_phi`, `final_state_at_T`,
//!   `final_f_hat`).
//!
//! Key names are those of the reference's `metrics.json` where they exist.

use serde::{Deserialize, Serialize};

use crate::master::whole_steps;
use crate::results::TimeSeries;
use crate::slave::Value;
use crate::system::{LoadedSystem, ParamOverride};

/// Where the signals are and the controller constants the metrics need.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsSpec {
    /// Plant component name (outputs `theta`, `psi`, `dtheta`, `dpsi`).
    pub plant: String,
    /// Controller component name (outputs `Vp`, `Vy`, `theta_d`, `psi_d`, `J_hat`, `phi`,
    /// `residual_norm`, `fhat_theta`, `fhat_psi`).
    pub controller: String,
    /// Voltage limit u_max (V): a step is saturated if |Vp| ≥ u_max or |Vy| ≥ u_max.
    pub u_max: f64,
    /// Barrier bounds kb (rad): a step violates the constraint if |θ − θd| ≥ kb₁ or
    /// |ψ − ψd| ≥ kb₂.
    pub kb: [f64; 2],
    /// Length of the final window (s), 5 in docs/design.md §6.
    pub last_window: f64,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        MetricsSpec {
            plant: "plant".into(),
            controller: "controller".into(),
            u_max: 50.0,
            kb: [0.5, 1.6],
            last_window: 5.0,
        }
    }
}

impl MetricsSpec {
    /// The spec for the helicopter system `scenario` run with `overrides`: components `plant`
    /// and `controller`, and the controller's `u_max`, `kb[1]`, `kb[2]` as they will be at
    /// initialization (override, else binding, else start value; the defaults above if the
    /// controller has no such Real variable).
    pub fn for_scenario(
        scenario: &LoadedSystem,
        overrides: &[ParamOverride],
        plant: &str,
        controller: &str,
    ) -> MetricsSpec {
        let param = |name: &str, default: f64| match scenario
            .effective_value(overrides, controller, name)
        {
            Some(Value::Real(x)) => x,
            _ => default,
        };
        let d = MetricsSpec::default();
        MetricsSpec {
            plant: plant.to_owned(),
            controller: controller.to_owned(),
            u_max: param("u_max", d.u_max),
            kb: [param("kb[1]", d.kb[0]), param("kb[2]", d.kb[1])],
            last_window: d.last_window,
        }
    }
}

/// The metrics of one run.
#[allow(missing_docs)] // each field is documented by its key name in docs/design.md §6
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// N, the number of communication steps.
    pub n_steps: u64,
    /// Communication step size h (s).
    pub dt: f64,
    /// t_end − t_start (s).
    #[serde(rename = "T")]
    pub t: f64,
    pub rms_err_theta_deg: f64,
    pub rms_err_psi_deg: f64,
    pub max_abs_err_theta_deg: f64,
    pub max_abs_err_psi_deg: f64,
    pub rms_err_theta_deg_last5s: f64,
    pub rms_err_psi_deg_last5s: f64,
    pub max_abs_err_theta_deg_last5s: f64,
    pub max_abs_err_psi_deg_last5s: f64,
    #[serde(rename = "rms_Vp")]
    pub rms_vp: f64,
    #[serde(rename = "rms_Vy")]
    pub rms_vy: f64,
    #[serde(rename = "max_abs_Vp")]
    pub max_abs_vp: f64,
    #[serde(rename = "max_abs_Vy")]
    pub max_abs_vy: f64,
    /// Fraction of steps k = 0 … N−1 with |Vp| ≥ u_max or |Vy| ≥ u_max.
    pub frac_steps_u_saturated: f64,
    /// Fraction of steps k = 0 … N−1 with |θ − θd| ≥ kb₁ or |ψ − ψd| ≥ kb₂.
    pub frac_steps_constraint_violated: f64,
    pub mean_residual_norm_last5s: f64,
    pub mean_residual_norm_all: f64,
    #[serde(rename = "final_J_hat")]
    pub final_j_hat: f64,
    pub final_phi: f64,
    #[serde(rename = "final_state_at_T")]
    pub final_state_at_t: [f64; 4],
    pub final_f_hat: [f64; 2],
    /// Wall time of the run (s), if measured.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub wall_s: Option<f64>,
    /// Wall time per step (s), if measured.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub wall_s_per_step: Option<f64>,
}

/// Metrics could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("metrics: {0}")]
pub struct MetricsError(pub String);

/// (label, value) rows for printing, in a fixed order.
impl Metrics {
    /// The scalar metrics as `(key, value)` in display order.
    pub fn rows(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("rms_err_theta_deg", self.rms_err_theta_deg),
            ("rms_err_psi_deg", self.rms_err_psi_deg),
            ("max_abs_err_theta_deg", self.max_abs_err_theta_deg),
            ("max_abs_err_psi_deg", self.max_abs_err_psi_deg),
            ("rms_err_theta_deg_last5s", self.rms_err_theta_deg_last5s),
            ("rms_err_psi_deg_last5s", self.rms_err_psi_deg_last5s),
            (
                "max_abs_err_theta_deg_last5s",
                self.max_abs_err_theta_deg_last5s,
            ),
            (
                "max_abs_err_psi_deg_last5s",
                self.max_abs_err_psi_deg_last5s,
            ),
            ("rms_Vp", self.rms_vp),
            ("rms_Vy", self.rms_vy),
            ("max_abs_Vp", self.max_abs_vp),
            ("max_abs_Vy", self.max_abs_vy),
            ("frac_steps_u_saturated", self.frac_steps_u_saturated),
            (
                "frac_steps_constraint_violated",
                self.frac_steps_constraint_violated,
            ),
            ("mean_residual_norm_last5s", self.mean_residual_norm_last5s),
            ("mean_residual_norm_all", self.mean_residual_norm_all),
            ("final_J_hat", self.final_j_hat),
            ("final_phi", self.final_phi),
        ]
    }
}

impl Metrics {
    /// Names of [`columns`](Self::columns), in order (the metric columns of a sweep's summary).
    pub const COLUMNS: [&'static str; 27] = [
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
        "final_theta",
        "final_psi",
        "final_dtheta",
        "final_dpsi",
        "final_fhat_theta",
        "final_fhat_psi",
    ];

    /// Every metric of docs/design.md §6 as `(name, value)`, named as in [`COLUMNS`](Self::COLUMNS):
    /// `n_steps`, `dt`, `T`, then [`rows`](Self::rows), then the final state (`final_theta`,
    /// `final_psi`, `final_dtheta`, `final_dpsi`: the elements of `final_state_at_T`) and the
    /// final f̂ (`final_fhat_theta`, `final_fhat_psi`: of `final_f_hat`). No timing.
    pub fn columns(&self) -> Vec<(&'static str, f64)> {
        let mut values = vec![self.n_steps as f64, self.dt, self.t];
        values.extend(self.rows().into_iter().map(|(_, v)| v));
        values.extend(self.final_state_at_t);
        values.extend(self.final_f_hat);
        debug_assert_eq!(values.len(), Self::COLUMNS.len());
        Self::COLUMNS.into_iter().zip(values).collect()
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
    let col = |comp: &str, var: &str| -> Result<Vec<f64>, MetricsError> {
        let label = format!("{comp}.{var}");
        series
            .column(&label)
            .ok_or_else(|| MetricsError(format!("no column {label:?} in the results")))
    };
    let (p, c) = (spec.plant.as_str(), spec.controller.as_str());
    let theta = col(p, "theta")?;
    let psi = col(p, "psi")?;
    let dtheta = col(p, "dtheta")?;
    let dpsi = col(p, "dpsi")?;
    let vp = col(c, "Vp")?;
    let vy = col(c, "Vy")?;
    let theta_d = col(c, "theta_d")?;
    let psi_d = col(c, "psi_d")?;
    let j_hat = col(c, "J_hat")?;
    let phi = col(c, "phi")?;
    let residual = col(c, "residual_norm")?;
    let fhat_theta = col(c, "fhat_theta")?;
    let fhat_psi = col(c, "fhat_psi")?;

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
    let e_theta: Vec<f64> = applied
        .clone()
        .map(|k| (theta[k] - theta_d[k]).to_degrees())
        .collect();
    let e_psi: Vec<f64> = applied
        .clone()
        .map(|k| (psi[k] - psi_d[k]).to_degrees())
        .collect();
    let last: Vec<usize> = applied.clone().filter(|&k| in_last(k)).collect();
    let saturated = applied
        .clone()
        .filter(|&k| vp[k].abs() >= spec.u_max || vy[k].abs() >= spec.u_max)
        .count();
    let violated = applied
        .clone()
        .filter(|&k| {
            (theta[k] - theta_d[k]).abs() >= spec.kb[0] || (psi[k] - psi_d[k]).abs() >= spec.kb[1]
        })
        .count();
    let updates = 1..=n; // k = 1 … N
    Ok(Metrics {
        n_steps: n as u64,
        dt: h,
        t: t_end - t[0],
        rms_err_theta_deg: rms(e_theta.iter().copied()),
        rms_err_psi_deg: rms(e_psi.iter().copied()),
        max_abs_err_theta_deg: max_abs(e_theta.iter().copied()),
        max_abs_err_psi_deg: max_abs(e_psi.iter().copied()),
        rms_err_theta_deg_last5s: rms(last.iter().map(|&k| e_theta[k])),
        rms_err_psi_deg_last5s: rms(last.iter().map(|&k| e_psi[k])),
        max_abs_err_theta_deg_last5s: max_abs(last.iter().map(|&k| e_theta[k])),
        max_abs_err_psi_deg_last5s: max_abs(last.iter().map(|&k| e_psi[k])),
        rms_vp: rms(applied.clone().map(|k| vp[k])),
        rms_vy: rms(applied.clone().map(|k| vy[k])),
        max_abs_vp: max_abs(applied.clone().map(|k| vp[k])),
        max_abs_vy: max_abs(applied.clone().map(|k| vy[k])),
        frac_steps_u_saturated: saturated as f64 / n as f64,
        frac_steps_constraint_violated: violated as f64 / n as f64,
        mean_residual_norm_last5s: mean(
            updates
                .clone()
                .filter(|&k| in_last_update(k))
                .map(|k| residual[k]),
        ),
        mean_residual_norm_all: mean(updates.map(|k| residual[k])),
        final_j_hat: j_hat[n],
        final_phi: phi[n],
        final_state_at_t: [theta[n], psi[n], dtheta[n], dpsi[n]],
        final_f_hat: [fhat_theta[n], fhat_psi[n]],
        wall_s: None,
        wall_s_per_step: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let m = compute(&series(), &MetricsSpec::default()).unwrap();
        let deg = |x: f64| x.to_degrees();
        assert_eq!(m.n_steps, 8);
        let e: Vec<f64> = (0..8).map(|k| deg(0.01 * k as f64)).collect();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        assert!((m.rms_err_theta_deg - rms(&e)).abs() < 1e-12);
        assert_eq!(m.max_abs_err_theta_deg, e[7]);
        assert!((m.rms_err_theta_deg_last5s - rms(&e[3..8])).abs() < 1e-12);
        assert_eq!(m.max_abs_err_theta_deg_last5s, e[7]);
        assert_eq!(m.max_abs_err_psi_deg, deg(2.0));
        assert_eq!(m.max_abs_err_psi_deg_last5s, 0.0);
        assert_eq!(m.max_abs_vp, 70.0); // the row at t_end (99 V) is not counted
        assert_eq!(m.frac_steps_u_saturated, 3.0 / 8.0);
        assert_eq!(m.frac_steps_constraint_violated, 1.0 / 8.0);
        assert_eq!(m.rms_vy, 1.0);
        // residual_norm = k: mean over k = 1…8 and over k = 4…8.
        assert_eq!(m.mean_residual_norm_all, 4.5);
        assert_eq!(m.mean_residual_norm_last5s, 6.0);
        assert_eq!(m.final_j_hat, 8.0);
        assert_eq!(m.final_phi, -8.0);
        assert_eq!(m.final_state_at_t, [0.08, 0.0, 0.1, 0.2]);
        assert_eq!(m.final_f_hat, [0.5, -0.5]);
        let json = serde_json::to_value(&m).unwrap();
        for key in [
            "final_J_hat",
            "rms_Vp",
            "max_abs_Vy",
            "final_state_at_T",
            "T",
        ] {
            assert!(json.get(key).is_some(), "{key}");
        }
    }

    #[test]
    fn columns_name_every_metric_in_order() {
        let m = compute(&series(), &MetricsSpec::default()).unwrap();
        let cols = m.columns();
        let names: Vec<&str> = cols.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, Metrics::COLUMNS);
        let rows = m.rows();
        assert_eq!(&cols[3..3 + rows.len()], rows.as_slice());
        assert_eq!(cols[0], ("n_steps", 8.0));
        assert_eq!(cols[2], ("T", 8.0));
        let tail: Vec<f64> = cols[cols.len() - 6..].iter().map(|(_, v)| *v).collect();
        assert_eq!(tail, [0.08, 0.0, 0.1, 0.2, 0.5, -0.5]);
    }

    #[test]
    fn thinned_results_and_missing_columns_are_refused() {
        let mut ts = series();
        ts.steps[3] = 30;
        assert!(compute(&ts, &MetricsSpec::default()).is_err());
        let spec = MetricsSpec {
            controller: "ctrl".into(),
            ..Default::default()
        };
        let e = compute(&series(), &spec).unwrap_err();
        assert!(e.to_string().contains("ctrl.Vp"), "{e}");
    }
}
