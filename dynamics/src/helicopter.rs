//! The 2-DOF laboratory helicopter (docs/design.md §2): pitch θ, yaw ψ, two motor voltages.
//!
//! ```text
//! β1 = Jp + M·Lcm²                    γ1 = Jy + M·Lcm²·cos²θ
//! β2 = −M·g·Lcm·cosθ − Dp·θ̇ − M·Lcm²·ψ̇²·sinθ·cosθ
//! γ2 = −Dy·ψ̇ + 2·M·Lcm²·ψ̇·θ̇·sinθ·cosθ
//! F(X) = [β2/β1, γ2/γ1]
//! G(X) = [[Kpp/β1, Kpy/β1], [Kyp/γ1, Kyy/γ1]]
//! θ̈, ψ̈ = F(X) + G(X)·u + [τp/β1, τy/γ1]
//! ```
//!
//! The model is written as the equations above, in plain `f64` arithmetic with the platform's
//! `sin`/`cos`. Against the original notebook's implementation of the same equations it agrees to
//! a few ulps (`tests/scipy_parity.rs`), and closed-loop runs reproduce the reference
//! trajectories to far below 1e-9 rad.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::integrator::{DormandPrince, IntegratorError, StepStats};
use crate::model::ControlAffine;

/// Physical parameters of the helicopter (docs/design.md §2), in SI units.
///
/// Serialized with the variable names of docs/design.md §2 (`Jp`, `Jy`, `Dp`, `Dy`, `Kpp`, `Kpy`, `Kyp`,
/// `Kyy`, `Lcm`, `M`, `g`), so the `env_params` object of the reference `config.json`
/// deserializes directly; missing fields take their nominal value, unknown fields are an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HelicopterParams {
    /// Pitch-axis moment of inertia `Jp` (kg·m²).
    #[serde(rename = "Jp")]
    pub jp: f64,
    /// Yaw-axis moment of inertia `Jy` (kg·m²).
    #[serde(rename = "Jy")]
    pub jy: f64,
    /// Pitch viscous friction `Dp` (N·m·s/rad).
    #[serde(rename = "Dp")]
    pub dp: f64,
    /// Yaw viscous friction `Dy` (N·m·s/rad).
    #[serde(rename = "Dy")]
    pub dy: f64,
    /// Thrust torque gain on pitch from the pitch rotor `Kpp` (N·m/V).
    #[serde(rename = "Kpp")]
    pub kpp: f64,
    /// Thrust torque gain on pitch from the yaw rotor `Kpy` (N·m/V).
    #[serde(rename = "Kpy")]
    pub kpy: f64,
    /// Thrust torque gain on yaw from the pitch rotor `Kyp` (N·m/V); negative in the nominal
    /// convention (the pitch rotor's reaction torque turns the body against positive yaw).
    #[serde(rename = "Kyp")]
    pub kyp: f64,
    /// Thrust torque gain on yaw from the yaw rotor `Kyy` (N·m/V).
    #[serde(rename = "Kyy")]
    pub kyy: f64,
    /// Distance of the centre of mass from the pivot `Lcm` (m).
    #[serde(rename = "Lcm")]
    pub lcm: f64,
    /// Mass of the moving body `M` (kg).
    #[serde(rename = "M")]
    pub m: f64,
    /// Gravitational acceleration `g` (m/s²).
    pub g: f64,
}

impl Default for HelicopterParams {
    /// The nominal parameters of docs/design.md §2 (those of the original notebook's environment and the
    /// FMU defaults).
    fn default() -> Self {
        Self {
            jp: 0.0215,
            jy: 0.0237,
            dp: 0.0171,
            dy: 0.232,
            kpp: 0.0015,
            kpy: 0.0021,
            kyp: -0.0027,
            kyy: 0.0014,
            lcm: 0.0071,
            m: 1.075,
            g: 9.81,
        }
    }
}

impl HelicopterParams {
    /// The nominal parameters of docs/design.md §2; same as [`Default::default`].
    pub fn nominal() -> Self {
        Self::default()
    }

    /// The values of the Quanser 2-DOF helicopter manual listed in docs/design.md §2: Jp 0.0384,
    /// Jy 0.0432 kg·m², Dp (Bp) 0.800, Dy (By) 0.318 N·m·s/rad, Kpp 0.204, Kpy 0.0068,
    /// Kyp 0.0219, Kyy 0.072 N·m/V, M 1.3872 kg, Lcm 0.186 m, g 9.81 m/s².
    ///
    /// The manual gives the magnitude of Kyp; here it carries the sign of the nominal
    /// convention (`kyp = -0.0219`), where the pitch rotor's reaction torque acts against
    /// positive yaw, so that switching presets changes magnitudes only, never the direction of
    /// a coupling.
    #[allow(clippy::approx_constant)] // By = 0.318 is the manual's value, not 1/π
    pub fn quanser() -> Self {
        Self {
            jp: 0.0384,
            jy: 0.0432,
            dp: 0.800,
            dy: 0.318,
            kpp: 0.204,
            kpy: 0.0068,
            kyp: -0.0219,
            kyy: 0.072,
            lcm: 0.186,
            m: 1.3872,
            g: 9.81,
        }
    }

    /// The parameters by name and value, in declaration order (names as in docs/design.md §2).
    pub fn named(&self) -> [(&'static str, f64); 11] {
        [
            ("Jp", self.jp),
            ("Jy", self.jy),
            ("Dp", self.dp),
            ("Dy", self.dy),
            ("Kpp", self.kpp),
            ("Kpy", self.kpy),
            ("Kyp", self.kyp),
            ("Kyy", self.kyy),
            ("Lcm", self.lcm),
            ("M", self.m),
            ("g", self.g),
        ]
    }

    /// Checks that the parameters define a well-posed model: every value finite; `Jp`, `Jy`,
    /// `M` > 0 (so β1 and γ1 are positive and the divisions are safe); `Dp`, `Dy`, `Lcm`, `g`
    /// ≥ 0. The error message names the first offending parameter and its value.
    pub fn validate(&self) -> Result<(), String> {
        for (name, value) in self.named() {
            if !value.is_finite() {
                return Err(format!(
                    "helicopter parameter {name} = {value} is not finite"
                ));
            }
        }
        for (name, value) in [("Jp", self.jp), ("Jy", self.jy), ("M", self.m)] {
            if value <= 0.0 {
                return Err(format!("helicopter parameter {name} = {value} must be > 0"));
            }
        }
        for (name, value) in [
            ("Dp", self.dp),
            ("Dy", self.dy),
            ("Lcm", self.lcm),
            ("g", self.g),
        ] {
            if value < 0.0 {
                return Err(format!(
                    "helicopter parameter {name} = {value} must be >= 0"
                ));
            }
        }
        Ok(())
    }
}

/// The intermediate terms β1, β2, γ1, γ2 of docs/design.md §2 at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HelicopterTerms {
    /// β1 = Jp + M·Lcm² (effective pitch inertia).
    pub beta1: f64,
    /// β2 = −M·g·Lcm·cosθ − Dp·θ̇ − M·Lcm²·ψ̇²·sinθ·cosθ (pitch drift torque).
    pub beta2: f64,
    /// γ1 = Jy + M·Lcm²·cos²θ (effective yaw inertia).
    pub gamma1: f64,
    /// γ2 = −Dy·ψ̇ + 2·M·Lcm²·ψ̇·θ̇·sinθ·cosθ (yaw drift torque).
    pub gamma2: f64,
}

/// The 2-DOF helicopter as a [`ControlAffine`] plant: n = 2 (θ, ψ), m = 2 (Vp, Vy).
///
/// Besides the generic trait (which works on nalgebra's dynamic vectors), it has fixed-size,
/// allocation-free methods for hot loops: [`terms`](Self::terms),
/// [`drift_array`](Self::drift_array), [`input_matrix_array`](Self::input_matrix_array),
/// [`derivative`](Self::derivative) and [`integrate`](Self::integrate).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Helicopter {
    /// The physical parameters.
    pub params: HelicopterParams,
}

impl Helicopter {
    /// A helicopter with the given parameters (not validated: see
    /// [`HelicopterParams::validate`]).
    pub fn new(params: HelicopterParams) -> Self {
        Self { params }
    }

    /// β1, β2, γ1, γ2 at `x = [θ, ψ, θ̇, ψ̇]`.
    pub fn terms(&self, x: &[f64; 4]) -> HelicopterTerms {
        let p = &self.params;
        let [theta, _psi, dtheta, dpsi] = *x;
        let (sin, cos) = theta.sin_cos();
        let m_lcm2 = p.m * p.lcm * p.lcm;
        let beta1 = p.jp + m_lcm2;
        let beta2 = -(p.m * p.g * p.lcm * cos) - p.dp * dtheta - m_lcm2 * dpsi * dpsi * sin * cos;
        let gamma1 = p.jy + m_lcm2 * cos * cos;
        let gamma2 = -(p.dy * dpsi) + 2.0 * m_lcm2 * dpsi * dtheta * sin * cos;
        HelicopterTerms {
            beta1,
            beta2,
            gamma1,
            gamma2,
        }
    }

    /// Drift `F(x) = [β2/β1, γ2/γ1]`.
    pub fn drift_array(&self, x: &[f64; 4]) -> [f64; 2] {
        let t = self.terms(x);
        [t.beta2 / t.beta1, t.gamma2 / t.gamma1]
    }

    /// Input matrix `G(x) = [[Kpp/β1, Kpy/β1], [Kyp/γ1, Kyy/γ1]]` (row-major).
    pub fn input_matrix_array(&self, x: &[f64; 4]) -> [[f64; 2]; 2] {
        let t = self.terms(x);
        self.input_matrix_from(&t)
    }

    fn input_matrix_from(&self, t: &HelicopterTerms) -> [[f64; 2]; 2] {
        let p = &self.params;
        [
            [p.kpp / t.beta1, p.kpy / t.beta1],
            [p.kyp / t.gamma1, p.kyy / t.gamma1],
        ]
    }

    /// State derivative `[θ̇, ψ̇, θ̈, ψ̈]` with `[θ̈, ψ̈] = F(x) + G(x)·u + [τp/β1, τy/γ1]`,
    /// for voltages `u = [Vp, Vy]` and disturbance torques `tau = [τp, τy]` (N·m).
    ///
    pub fn derivative(&self, x: &[f64; 4], u: &[f64; 2], tau: &[f64; 2]) -> [f64; 4] {
        let t = self.terms(x);
        let g = self.input_matrix_from(&t);
        let f = [t.beta2 / t.beta1, t.gamma2 / t.gamma1];
        let gu0 = g[0][0] * u[0] + g[0][1] * u[1];
        let gu1 = g[1][0] * u[0] + g[1][1] * u[1];
        [
            x[2],
            x[3],
            (f[0] + gu0) + tau[0] / t.beta1,
            (f[1] + gu1) + tau[1] / t.gamma1,
        ]
    }

    /// Advances the plant state `x` from `t0` to `t0 + h` with the voltages `u` and
    /// disturbance torques `tau` held constant: one [`DormandPrince::integrate`] call on
    /// [`derivative`](Self::derivative). With the default integrator settings, `t0 = k·dt` and
    /// `h = dt`, this is the original notebook's plant step.
    ///
    /// # Errors
    /// As [`DormandPrince::integrate`]; `x` is unchanged on error.
    pub fn integrate(
        &self,
        integrator: &mut DormandPrince<4>,
        t0: f64,
        x: &mut [f64; 4],
        u: &[f64; 2],
        tau: &[f64; 2],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        integrator.integrate(|_, y| self.derivative(y, u, tau), t0, x, h)
    }
}

fn to_array4(x: &DVector<f64>) -> [f64; 4] {
    assert_eq!(
        x.len(),
        4,
        "helicopter state must have 4 components, got {}",
        x.len()
    );
    [x[0], x[1], x[2], x[3]]
}

impl ControlAffine for Helicopter {
    fn positions(&self) -> usize {
        2
    }

    fn inputs(&self) -> usize {
        2
    }

    fn state_names(&self) -> Vec<String> {
        ["theta", "psi", "dtheta", "dpsi"]
            .into_iter()
            .map(String::from)
            .collect()
    }

    fn input_names(&self) -> Vec<String> {
        ["Vp", "Vy"].into_iter().map(String::from).collect()
    }

    /// # Panics
    /// If `x` does not have 4 components or `f` does not have 2.
    fn drift(&self, x: &DVector<f64>, f: &mut DVector<f64>) {
        let d = self.drift_array(&to_array4(x));
        f.copy_from_slice(&d);
    }

    /// # Panics
    /// If `x` does not have 4 components or `g` is not 2×2.
    fn input_matrix(&self, x: &DVector<f64>, g: &mut DMatrix<f64>) {
        assert_eq!(g.shape(), (2, 2), "helicopter input matrix must be 2x2");
        let m = self.input_matrix_array(&to_array4(x));
        for (i, row) in m.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                g[(i, j)] = *v;
            }
        }
    }

    /// [`HelicopterTerms`] once for both: the same expressions as [`drift`](Self::drift) and
    /// [`input_matrix`](Self::input_matrix), with one `sin_cos` instead of two.
    ///
    /// # Panics
    /// If `x` does not have 4 components, `f` does not have 2 or `g` is not 2×2.
    fn drift_and_input_matrix(&self, x: &DVector<f64>, f: &mut DVector<f64>, g: &mut DMatrix<f64>) {
        assert_eq!(g.shape(), (2, 2), "helicopter input matrix must be 2x2");
        let t = self.terms(&to_array4(x));
        f.copy_from_slice(&[t.beta2 / t.beta1, t.gamma2 / t.gamma1]);
        let [[g00, g01], [g10, g11]] = self.input_matrix_from(&t);
        // Column-major storage: [G00, G10, G01, G11].
        g.as_mut_slice().copy_from_slice(&[g00, g10, g01, g11]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative closeness for the hand computations (which round differently).
    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    #[test]
    fn nominal_values_are_design_section_2() {
        let p = HelicopterParams::default();
        assert_eq!(
            p.named().map(|(_, v)| v),
            [
                0.0215, 0.0237, 0.0171, 0.232, 0.0015, 0.0021, -0.0027, 0.0014, 0.0071, 1.075, 9.81
            ]
        );
        assert_eq!(p, HelicopterParams::nominal());
        p.validate().unwrap();
        HelicopterParams::quanser().validate().unwrap();
        assert!(HelicopterParams::quanser().kyp < 0.0);
    }

    /// Hand computation at θ=0.3, ψ=-0.2, θ̇=0.5, ψ̇=-0.7 (nominal parameters):
    ///   sin 0.3 = 0.2955202067, cos 0.3 = 0.9553364891, cos² 0.3 = 0.9126678075
    ///   M·Lcm² = 1.075 · 0.0071² = 1.075 · 5.041e-5 = 5.419075e-5
    ///   β1 = 0.0215 + 5.419075e-5 = 0.02155419075
    ///   M·g·Lcm·cosθ = 1.075·9.81·0.0071·0.9553364891 = 0.074874825·0.9553364891 = 0.0715306524
    ///   M·Lcm²·ψ̇²·sinθ·cosθ = 5.419075e-5·0.49·0.2955202067·0.9553364891 = 7.4966078e-6
    ///   β2 = −0.0715306524 − 0.0171·0.5 − 7.4966078e-6 = −0.0800881490
    ///   γ1 = 0.0237 + 5.419075e-5·0.9126678075 = 0.0237 + 4.94581530e-5 = 0.0237494581530
    ///   γ2 = −0.232·(−0.7) + 2·5.419075e-5·(−0.7)·0.5·0.2955202067·0.9553364891
    ///      = 0.1624 − 1.07094397e-5 = 0.1623892906
    ///   F = [β2/β1, γ2/γ1] = [−3.715664855, 6.837599810]
    ///   G = [[0.0015/β1, 0.0021/β1], [−0.0027/γ1, 0.0014/γ1]]
    ///     = [[0.0695920351, 0.0974288492], [−0.1136868042, 0.0589487133]]
    #[test]
    fn drift_and_input_matrix_match_hand_computation() {
        let heli = Helicopter::default();
        let x = [0.3, -0.2, 0.5, -0.7];
        let t = heli.terms(&x);
        assert!(close(t.beta1, 0.02155419075, 1e-12));
        assert!(close(t.beta2, -0.0800881490, 1e-9), "{}", t.beta2);
        assert!(close(t.gamma1, 0.0237494581530, 1e-11), "{}", t.gamma1);
        assert!(close(t.gamma2, 0.1623892906, 1e-9), "{}", t.gamma2);
        let f = heli.drift_array(&x);
        assert!(close(f[0], -3.715664855, 1e-9), "{}", f[0]);
        assert!(close(f[1], 6.837599810, 1e-9), "{}", f[1]);
        let g = heli.input_matrix_array(&x);
        let want = [[0.0695920351, 0.0974288492], [-0.1136868042, 0.0589487133]];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    close(g[i][j], want[i][j], 1e-9),
                    "G[{i}][{j}] = {}",
                    g[i][j]
                );
            }
        }
        // The dynamic-vector trait gives the same numbers.
        let xv = DVector::from_column_slice(&x);
        let mut fv = DVector::zeros(2);
        let mut gv = DMatrix::zeros(2, 2);
        heli.drift(&xv, &mut fv);
        heli.input_matrix(&xv, &mut gv);
        assert_eq!(fv.as_slice(), &f);
        assert_eq!(gv[(1, 0)], g[1][0]);
        assert_eq!(gv[(0, 1)], g[0][1]);
    }

    #[test]
    fn derivative_is_f_plus_g_u_plus_disturbance() {
        let heli = Helicopter::default();
        let x = [0.3, -0.2, 0.5, -0.7];
        let u = [3.0, -7.0];
        let tau = [0.01, -0.02];
        let f = heli.drift_array(&x);
        let g = heli.input_matrix_array(&x);
        let t = heli.terms(&x);
        let d = heli.derivative(&x, &u, &tau);
        assert_eq!(&d[..2], &[0.5, -0.7]);
        for i in 0..2 {
            let want = f[i] + g[i][0] * u[0] + g[i][1] * u[1] + tau[i] / [t.beta1, t.gamma1][i];
            assert!(
                (d[2 + i] - want).abs() <= 1e-14 * want.abs(),
                "{} vs {want}",
                d[2 + i]
            );
        }
        // −3.715664855 + 0.0695920351·3 + 0.0974288492·(−7) + 0.01/0.02155419075
        //   = −3.715664855 + 0.2087761053 − 0.6820019444 + 0.4639469009 = −3.724943793
        assert!(close(d[2], -3.724943793, 1e-9), "{}", d[2]);
    }

    #[test]
    fn gravity_torque_vanishes_at_vertical_pitch() {
        let heli = Helicopter::default();
        for theta in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            let d = heli.derivative(&[theta, 0.4, 0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0]);
            assert_eq!(&d[..2], &[0.0, 0.0]);
            assert!(d[2].abs() <= 1e-15, "θ̈ = {}", d[2]);
            assert!(d[3].abs() <= 1e-15, "ψ̈ = {}", d[3]);
        }
        // ... while at θ = 0 it pulls the nose down: θ̈ = −M·g·Lcm/β1 = −3.47812...
        let d = heli.derivative(&[0.0; 4], &[0.0, 0.0], &[0.0, 0.0]);
        assert!(close(d[2], -1.075 * 9.81 * 0.0071 / 0.02155419075, 1e-14));
    }

    #[test]
    fn validate_names_parameter_and_value() {
        let p = HelicopterParams {
            jy: 0.0,
            ..HelicopterParams::default()
        };
        assert_eq!(
            p.validate().unwrap_err(),
            "helicopter parameter Jy = 0 must be > 0"
        );
        let p = HelicopterParams {
            lcm: f64::NAN,
            ..HelicopterParams::default()
        };
        assert_eq!(
            p.validate().unwrap_err(),
            "helicopter parameter Lcm = NaN is not finite"
        );
        let p = HelicopterParams {
            dy: -1.0,
            ..HelicopterParams::default()
        };
        assert!(p.validate().unwrap_err().contains("Dy = -1"));
    }

    #[test]
    fn serde_uses_design_names_and_defaults() {
        let p: HelicopterParams = serde_json::from_str(r#"{"M": 1.29, "Kyp": -0.003}"#).unwrap();
        assert_eq!(p.m, 1.29);
        assert_eq!(p.kyp, -0.003);
        assert_eq!(p.jp, 0.0215);
        let json = serde_json::to_string(&HelicopterParams::default()).unwrap();
        assert!(
            json.contains("\"Jp\":0.0215") && json.contains("\"g\":9.81"),
            "{json}"
        );
        assert!(serde_json::from_str::<HelicopterParams>(r#"{"mass": 1.0}"#).is_err());
    }

    /// The combined evaluation gives the bits of `drift` and `input_matrix` called separately.
    #[test]
    fn combined_drift_and_input_matrix_equal_separate_calls() {
        let heli = Helicopter::new(HelicopterParams::quanser());
        for k in 0..200 {
            let s = k as f64 * 0.37;
            let x = DVector::from_vec(vec![
                s.sin(),
                0.3 * s,
                2.0 * s.cos(),
                -1.5 * (0.7 * s).sin(),
            ]);
            let (mut f1, mut g1) = (DVector::zeros(2), DMatrix::zeros(2, 2));
            let (mut f2, mut g2) = (DVector::zeros(2), DMatrix::zeros(2, 2));
            heli.drift(&x, &mut f1);
            heli.input_matrix(&x, &mut g1);
            heli.drift_and_input_matrix(&x, &mut f2, &mut g2);
            let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(f1.as_slice()), bits(f2.as_slice()), "x = {x:?}");
            assert_eq!(bits(g1.as_slice()), bits(g2.as_slice()), "x = {x:?}");
        }
    }
}
