//! The 2-DOF laboratory helicopter (DESIGN §2): pitch θ, yaw ψ, two motor voltages.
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
//! # Bit-level parity with the original
//!
//! The original notebook integrates `c4dynamics.envs.environments.helicopter.dynamics`
//! (c4dynamics 2.6.0), which is `concatenate([x2, F(y) + G(y) @ u])` with `F` and `G` written
//! exactly as the formulas above, evaluated left to right by Python/numpy:
//!
//! - `beta2 = (- M * g * Lcm * cos(θ) - Dp * θ̇ - M * Lcm**2 * ψ̇**2 * sin(θ) * cos(θ))`,
//!   `gamma2 = (- Dy * ψ̇ + 2.0 * M * Lcm**2 * ψ̇ * θ̇ * sin(θ) * cos(θ))`,
//!   `gamma1 = Jy + M * Lcm**2 * cos(θ)**2`; the code below keeps that association.
//! - `x**2` is libm `pow(x, 2.0)` in both Python and numpy scalars, which is *not* always
//!   `x * x` (glibc's `pow` is not correctly rounded: about 1 in 1000 squares differ by an ulp);
//!   [`square_as_pow`] reproduces it cheaply. (In this model the squares only enter small terms,
//!   so such an ulp is almost always absorbed; matching `pow` makes sure it always is.)
//! - `G @ u` on a 2×2 matrix goes through OpenBLAS `dgemv`; with the reference stack (numpy
//!   2.4, scipy-openblas 0.3.31, AVX-512 x86-64) each row is `fma(G[i][0], u[0], G[i][1]*u[1])`
//!   (measured bit-exactly on 20 000 random cases), so [`Helicopter::derivative`] does that.
//! - `np.sin`/`np.cos` on float64 scalars agree with glibc `sin`/`cos`, which Rust's
//!   `f64::sin`/`f64::cos` call on Linux; the model uses [`crate::glibc::sin_cos`], a
//!   bit-exact port of glibc's (FMA variant) for the pitch range, inlined (no libm call).
//!
//! With these rules [`Helicopter::derivative`] equals `helicopter.dynamics` bit for bit on the
//! committed vectors (`tests/data/dynamics_vectors.csv`).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::integrator::{DormandPrince, IntegratorError, StepStats};
use crate::model::ControlAffine;

/// Physical parameters of the helicopter (DESIGN §2), in SI units.
///
/// Serialized with the DESIGN's variable names (`Jp`, `Jy`, `Dp`, `Dy`, `Kpp`, `Kpy`, `Kyp`,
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
    /// The nominal parameters of DESIGN §2 (those of the original notebook's environment and the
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
    /// The nominal parameters of DESIGN §2; same as [`Default::default`].
    pub fn nominal() -> Self {
        Self::default()
    }

    /// The values of the Quanser 2-DOF helicopter manual listed in DESIGN §2: Jp 0.0384,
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

    /// The parameters by name and value, in declaration order (names as in DESIGN §2).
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

/// `x**2` exactly as Python/numpy compute it on Linux: glibc `pow(x, 2.0)`.
///
/// glibc's `pow` has a worst-case error of about 0.52 ulp, so when `x²` lies very close to a
/// rounding midpoint it can round the other way than the correctly rounded `x * x`. This
/// function returns `x * x` when the exact square (from an FMA residual) is far enough from
/// any midpoint that any result of `pow` must be `x * x`, and computes glibc's `pow(x, 2.0)`
/// otherwise ([`crate::glibc::pow2`], a bit-exact port of glibc's FMA variant), so it matches
/// `pow(x, 2.0)` bit for bit at a fraction of its cost.
///
/// "Far enough": 0.05 ulp in general (the 0.52 ulp bound leaves 0.02 ulp before the final
/// rounding). For `1e-13 ≤ x² ≤ 1e13` — every square of the model — it is 0.02 ulp: there
/// `|2·ln|x|| < 32`, and by the error analysis in glibc's `pow.c` (exp 0.009 ulp before
/// rounding, plus `|y·ln x|·1.3·2⁻⁶⁸·2⁵³` from the log) the error before rounding is below
/// 0.0103 ulp. (Measured: over 45 million squares within 0.015 ulp of a midpoint, `pow` and
/// `x * x` differ only within 0.0088 ulp of it.) That cuts the `pow` path from about 10 % of
/// inputs to 4 %.
///
/// The common range `1e-13 ≤ x² ≤ 1e13` takes a shorter test with the same outcome (see
/// [`SQUARE_FAST_T`]); everything else the general one.
#[inline(always)]
pub fn square_as_pow(x: f64) -> f64 {
    let r = x * x;
    let bits = r.to_bits();
    // 1e-13 ≤ r ≤ 1e13 (r is never negative; NaN bit patterns lie above both ends) and r not a
    // power of two (mantissa bits not all zero).
    if bits.wrapping_sub(SQUARE_FAST_LO) <= SQUARE_FAST_HI - SQUARE_FAST_LO && bits << 12 != 0 {
        let residual = x.mul_add(x, -r); // exact: x² − r
        // SQUARE_FAST_T·ulp(r), built from r's exponent: ulp(r) = 2^(e−52) here.
        let limit = f64::from_bits((bits & EXPONENT_MASK).wrapping_add(SQUARE_FAST_T_OFFSET));
        if residual.abs() <= limit {
            return r;
        }
        return crate::glibc::pow2(x);
    }
    square_as_pow_general(x, r)
}

/// Bits of `1e-13`, the lower end of [`square_as_pow`]'s fast range.
const SQUARE_FAST_LO: u64 = 0x3d3c_25c2_6849_7682;
/// Bits of `1e13`, its upper end.
const SQUARE_FAST_HI: u64 = 0x42a2_309c_e540_0000;
/// The exponent field of an `f64`.
const EXPONENT_MASK: u64 = 0x7ff0_0000_0000_0000;

/// `RD(0.5 − 0.02)`: the largest `f64` not above `0.5 − c`, `c` the `f64` nearest 0.02
/// (it is the `f64` nearest 0.48).
///
/// Why the fast test of [`square_as_pow`] is the general one: in `[1e-13, 1e13]`, for `r` not a
/// power of two, `ulp = next_up(r) − r = 2^(e−52)` exactly and the residual `ρ` is exact with
/// `|ρ| ≤ ulp/2`, so with `s = |ρ|/ulp ∈ [0, 1/2]` the general test `|0.5·ulp − |ρ|| ≥ c·ulp`
/// reads `fl(1/2 − s) ≥ c` (scaling by a power of two is exact; the outer `abs` is of a
/// non-negative number). For `s ≥ 1/4` the subtraction is exact (Sterbenz) and the test is
/// `s ≤ 1/2 − c`; for `s < 1/4` both that and the original test hold (`fl(1/2 − s) ≥ 1/4 > c`).
/// As `s` is an `f64`, `s ≤ 1/2 − c` is `s ≤ RD(1/2 − c)`, i.e. `|ρ| ≤ SQUARE_FAST_T·ulp`.
pub const SQUARE_FAST_T: f64 = f64::from_bits(0x3fde_b851_eb85_1eb8);
/// `bits(SQUARE_FAST_T·2^(e−52)) = bits(2^e) + SQUARE_FAST_T_OFFSET` (for `e ≥ −968`): the
/// exponent of `SQUARE_FAST_T` is −2, so the offset moves it by `e − 54`.
const SQUARE_FAST_T_OFFSET: u64 = 0x3fde_b851_eb85_1eb8u64.wrapping_sub(1075 << 52);

/// The general test of [`square_as_pow`] (any `x`), given `r = x * x`.
#[inline(always)]
fn square_as_pow_general(x: f64, r: f64) -> f64 {
    // Normal, non-power-of-two results only: there the ulp is uniform around r.
    if r.is_finite() && r >= 1e-290 && (r.to_bits() & ((1u64 << 52) - 1)) != 0 {
        let residual = x.mul_add(x, -r); // exact: x² − r
        let ulp = f64::from_bits(r.to_bits() + 1) - r;
        let from_midpoint = (0.5 * ulp - residual.abs()).abs();
        let band = if (1e-13..=1e13).contains(&r) {
            0.02
        } else {
            0.05
        };
        if from_midpoint >= band * ulp {
            return r;
        }
    }
    crate::glibc::pow2(x)
}

/// The intermediate terms β1, β2, γ1, γ2 of DESIGN §2 at one state.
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

    /// β1, β2, γ1, γ2 at `x = [θ, ψ, θ̇, ψ̇]`, with the original's operation order.
    #[inline(always)]
    pub fn terms(&self, x: &[f64; 4]) -> HelicopterTerms {
        let p = &self.params;
        let [theta, _psi, dtheta, dpsi] = *x;
        let (sin, cos) = crate::glibc::sin_cos(theta);
        let lcm2 = square_as_pow(p.lcm);
        let m_lcm2 = p.m * lcm2;
        let beta1 = p.jp + m_lcm2;
        // (-M*g*Lcm*cos) - Dp*θ̇ - M*Lcm²*ψ̇²*sin*cos, each product left to right.
        let beta2 =
            -(p.m * p.g * p.lcm * cos) - p.dp * dtheta - m_lcm2 * square_as_pow(dpsi) * sin * cos;
        let gamma1 = p.jy + m_lcm2 * square_as_pow(cos);
        // (-Dy*ψ̇) + 2.0*M*Lcm²*ψ̇*θ̇*sin*cos, left to right.
        let gamma2 = -(p.dy * dpsi) + 2.0 * p.m * lcm2 * dpsi * dtheta * sin * cos;
        HelicopterTerms {
            beta1,
            beta2,
            gamma1,
            gamma2,
        }
    }

    /// Drift `F(x) = [β2/β1, γ2/γ1]`.
    #[inline(always)]
    pub fn drift_array(&self, x: &[f64; 4]) -> [f64; 2] {
        let t = self.terms(x);
        [t.beta2 / t.beta1, t.gamma2 / t.gamma1]
    }

    /// Input matrix `G(x) = [[Kpp/β1, Kpy/β1], [Kyp/γ1, Kyy/γ1]]` (row-major).
    #[inline(always)]
    pub fn input_matrix_array(&self, x: &[f64; 4]) -> [[f64; 2]; 2] {
        let t = self.terms(x);
        self.input_matrix_from(&t)
    }

    #[inline(always)]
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
    /// `G(x)·u` is evaluated per row as `fma(G[i][0], u[0], G[i][1]·u[1])`, as numpy's
    /// `G @ u` does on the reference stack (see the module docs), so with `tau = [0, 0]` the
    /// result is bit-identical to c4dynamics' `helicopter.dynamics`.
    #[inline]
    pub fn derivative(&self, x: &[f64; 4], u: &[f64; 2], tau: &[f64; 2]) -> [f64; 4] {
        let t = self.terms(x);
        let g = self.input_matrix_from(&t);
        let f = [t.beta2 / t.beta1, t.gamma2 / t.gamma1];
        let gu0 = g[0][0].mul_add(u[0], g[0][1] * u[1]);
        let gu1 = g[1][0].mul_add(u[0], g[1][1] * u[1]);
        [
            x[2],
            x[3],
            (f[0] + gu0) + tau[0] / t.beta1,
            (f[1] + gu1) + tau[1] / t.gamma1,
        ]
    }

    /// Advances the plant state `x` from `t0` to `t0 + h` with the voltages `u` and
    /// disturbance torques `tau` held constant: one scipy-`solve_ivp`-equivalent call of
    /// `integrator` on [`derivative`](Self::derivative). This is the original notebook's
    /// `solve_ivp(env.dynamics, [t, t + dt], env.X, args=(u,), method='RK45', ...)` when
    /// `t0 = k·dt`, `h = dt` and the integrator has the default settings.
    ///
    /// The right-hand side is [`derivative`](Self::derivative) with everything that depends
    /// only on the parameters, `u` and `tau` computed once per call (`Lcm²` and its products,
    /// β1, the first row of `G·u`, `τp/β1`), by the same operations, so the result is the same
    /// bits as integrating `derivative` itself (tested).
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
        #[cfg(target_arch = "x86_64")]
        if crate::integrator::has_fma() {
            // SAFETY: the CPU has FMA.
            return unsafe { self.integrate_fma(integrator, t0, x, u, tau, h) };
        }
        self.integrate_held(integrator, t0, x, u, tau, h)
    }

    /// [`integrate`](Self::integrate) on a CPU with FMA: all of it, the held inputs and the
    /// integrator's body included, compiled for FMA (each `mul_add` one instruction, not a call
    /// of libm's `fma`), with one feature check. Same operations, same bits.
    ///
    /// # Safety
    /// The CPU must support FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    unsafe fn integrate_fma(
        &self,
        integrator: &mut DormandPrince<4>,
        t0: f64,
        x: &mut [f64; 4],
        u: &[f64; 2],
        tau: &[f64; 2],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        self.integrate_held(integrator, t0, x, u, tau, h)
    }

    /// The body of [`integrate`](Self::integrate).
    ///
    /// If the integrator's memo holds the state-only terms at exactly this `x` and these
    /// parameters (the end state of its previous call, the usual case in a loop), the first
    /// evaluation `f(t0, x)` is assembled from them and the held inputs by the same operations
    /// as [`HeldInputs::derivative`], so it is the same bits without the trigonometry and the
    /// squares. The terms of the last stage of each step attempt are noted; those of the last
    /// attempt, which is at the returned state, become the memo. The memo is keyed on exact
    /// bits, so a state set from outside or new parameters simply miss it.
    ///
    /// Always inlined, so it compiles with the caller's FMA (or without it).
    #[inline(always)]
    fn integrate_held(
        &self,
        integrator: &mut DormandPrince<4>,
        t0: f64,
        x: &mut [f64; 4],
        u: &[f64; 2],
        tau: &[f64; 2],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        let held = HeldInputs::new(&self.params, u, tau);
        let key = held.key();
        let f0 = integrator
            .memo
            .terms_at(x, &key)
            .map(|t| held.derivative_from(x, t));
        let mut rhs = HeldRhs {
            held: &held,
            last: None,
        };
        // Always inlined, so compiled with the caller's FMA.
        let result = integrator.integrate_body(&mut rhs, f0, t0, x, h);
        // On success the last end-of-step evaluation was at the returned state (the FSAL stage
        // of the last step). `None` if there was none (a zero-length interval, the state is
        // unchanged): the memo then stays as it is.
        if let (Ok(_), Some(t)) = (&result, rhs.last) {
            integrator.memo = EndTerms::new(x, key, t);
        }
        result
    }
}

/// [`HeldInputs::derivative`] as the integrator's right-hand side, noting the terms at the end
/// of each step attempt.
struct HeldRhs<'a> {
    held: &'a HeldInputs,
    /// `(β2, γ1, γ2)` of the latest end-of-step evaluation.
    last: Option<(f64, f64, f64)>,
}

impl crate::integrator::Rhs<4> for &mut HeldRhs<'_> {
    #[inline(always)]
    fn eval(&mut self, _t: f64, y: &[f64; 4]) -> [f64; 4] {
        self.held.derivative(y)
    }

    #[inline(always)]
    fn eval_end(&mut self, _t: f64, y: &[f64; 4]) -> [f64; 4] {
        let t = self.held.terms(y);
        self.last = Some(t);
        self.held.derivative_from(y, t)
    }
}

/// The state-only terms `(β2, γ1, γ2)` of [`HeldInputs::derivative`] at one state, with what
/// they were computed from: the bits of the state and of the parameter combinations they use
/// ([`HeldInputs::key`]). Kept in the integrator by [`Helicopter::integrate`] between calls.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct EndTerms {
    /// Whether the fields below are set.
    valid: bool,
    /// Bits of the state.
    state: [u64; 4],
    /// [`HeldInputs::key`] of the parameters.
    key: [u64; 6],
    /// `(β2, γ1, γ2)` there.
    terms: (f64, f64, f64),
}

impl EndTerms {
    #[inline(always)]
    fn new(x: &[f64; 4], key: [u64; 6], terms: (f64, f64, f64)) -> Self {
        Self {
            valid: true,
            state: x.map(f64::to_bits),
            key,
            terms,
        }
    }

    /// The terms, if they are those at exactly `x` with parameters of key `key`.
    #[inline(always)]
    fn terms_at(&self, x: &[f64; 4], key: &[u64; 6]) -> Option<(f64, f64, f64)> {
        let same = self.valid & (self.state == x.map(f64::to_bits)) & (self.key == *key);
        same.then_some(self.terms)
    }
}

/// The parts of [`Helicopter::derivative`] that are constant while the voltages and the
/// disturbance are held, each computed as `derivative` computes it.
#[derive(Debug, Clone, Copy)]
struct HeldInputs {
    /// `−((M·g)·Lcm)`: `-(m_g_lcm * cos)` is `(−m_g_lcm) * cos` bit for bit (rounding to
    /// nearest is symmetric), one negation per call instead of one per evaluation.
    neg_m_g_lcm: f64,
    /// `M·Lcm²`.
    m_lcm2: f64,
    /// `(2·M)·Lcm²`.
    two_m_lcm2: f64,
    /// β1 = Jp + M·Lcm².
    beta1: f64,
    /// `fma(Kpp/β1, u0, (Kpy/β1)·u1)`: the first row of `G·u`.
    gu0: f64,
    /// `τp/β1`.
    tau0_beta1: f64,
    jy: f64,
    dp: f64,
    dy: f64,
    kyp: f64,
    kyy: f64,
    u: [f64; 2],
    tau1: f64,
}

impl HeldInputs {
    #[inline(always)]
    fn new(p: &HelicopterParams, u: &[f64; 2], tau: &[f64; 2]) -> Self {
        let lcm2 = square_as_pow(p.lcm);
        let m_lcm2 = p.m * lcm2;
        let beta1 = p.jp + m_lcm2;
        Self {
            neg_m_g_lcm: -(p.m * p.g * p.lcm),
            m_lcm2,
            two_m_lcm2: 2.0 * p.m * lcm2,
            beta1,
            gu0: (p.kpp / beta1).mul_add(u[0], (p.kpy / beta1) * u[1]),
            tau0_beta1: tau[0] / beta1,
            jy: p.jy,
            dp: p.dp,
            dy: p.dy,
            kyp: p.kyp,
            kyy: p.kyy,
            u: *u,
            tau1: tau[1],
        }
    }

    /// [`Helicopter::derivative`] with these inputs: the same operations on the same values.
    #[inline(always)]
    fn derivative(&self, x: &[f64; 4]) -> [f64; 4] {
        self.derivative_from(x, self.terms(x))
    }

    /// The state-only part of [`derivative`](Self::derivative): `(β2, γ1, γ2)` at `x`.
    #[inline(always)]
    fn terms(&self, x: &[f64; 4]) -> (f64, f64, f64) {
        let [theta, _psi, dtheta, dpsi] = *x;
        let (sin, cos) = crate::glibc::sin_cos(theta);
        let beta2 = self.neg_m_g_lcm * cos
            - self.dp * dtheta
            - self.m_lcm2 * square_as_pow(dpsi) * sin * cos;
        let gamma1 = self.jy + self.m_lcm2 * square_as_pow(cos);
        let gamma2 = -(self.dy * dpsi) + self.two_m_lcm2 * dpsi * dtheta * sin * cos;
        (beta2, gamma1, gamma2)
    }

    /// The rest of [`derivative`](Self::derivative), from the terms at `x`.
    #[inline(always)]
    fn derivative_from(&self, x: &[f64; 4], (beta2, gamma1, gamma2): (f64, f64, f64)) -> [f64; 4] {
        let g10 = self.kyp / gamma1;
        let g11 = self.kyy / gamma1;
        let gu1 = g10.mul_add(self.u[0], g11 * self.u[1]);
        [
            x[2],
            x[3],
            (beta2 / self.beta1 + self.gu0) + self.tau0_beta1,
            (gamma2 / gamma1 + gu1) + self.tau1 / gamma1,
        ]
    }

    /// Bits of every held value [`terms`](Self::terms) uses: equal keys, equal terms at equal
    /// states.
    #[inline(always)]
    fn key(&self) -> [u64; 6] {
        [
            self.neg_m_g_lcm,
            self.dp,
            self.m_lcm2,
            self.jy,
            self.dy,
            self.two_m_lcm2,
        ]
        .map(f64::to_bits)
    }
}

#[inline(always)]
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
    #[inline(always)]
    fn drift(&self, x: &DVector<f64>, f: &mut DVector<f64>) {
        let d = self.drift_array(&to_array4(x));
        f.copy_from_slice(&d);
    }

    /// # Panics
    /// If `x` does not have 4 components or `g` is not 2×2.
    #[inline(always)]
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
    /// [`input_matrix`](Self::input_matrix), so the same bits, with one `sin_cos` instead of two.
    ///
    /// # Panics
    /// If `x` does not have 4 components, `f` does not have 2 or `g` is not 2×2.
    #[inline(always)]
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

    /// `integrate`'s hoisted right-hand side is `derivative` bit for bit, and so is the
    /// integration (nominal and Quanser parameters, with and without disturbance).
    #[test]
    fn held_inputs_derivative_is_derivative() {
        let mut s: u64 = 0x0123_4567_89ab_cdef;
        let mut u01 = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for params in [HelicopterParams::default(), HelicopterParams::quanser()] {
            let heli = Helicopter::new(params);
            for k in 0..20_000 {
                let x = [3.0 * u01(), 5.0 * u01(), 10.0 * u01(), 10.0 * u01()];
                let u = [50.0 * u01(), 50.0 * u01()];
                let tau = if k % 2 == 0 {
                    [0.0, 0.0]
                } else {
                    [0.1 * u01(), 0.1 * u01()]
                };
                let held = HeldInputs::new(&heli.params, &u, &tau);
                let (a, b) = (held.derivative(&x), heli.derivative(&x, &u, &tau));
                assert_eq!(
                    a.map(f64::to_bits),
                    b.map(f64::to_bits),
                    "{x:?} {u:?} {tau:?}"
                );
                if k % 100 == 0 {
                    let mut dp = DormandPrince::<4>::default();
                    let (mut y1, mut y2) = (x, x);
                    heli.integrate(&mut dp, 0.25, &mut y1, &u, &tau, 1e-3)
                        .unwrap();
                    dp.integrate(|_, y| heli.derivative(y, &u, &tau), 0.25, &mut y2, 1e-3)
                        .unwrap();
                    assert_eq!(y1.map(f64::to_bits), y2.map(f64::to_bits));
                }
            }
        }
    }

    /// `integrate` with the memo (one integrator for the whole run, as in a control loop) gives
    /// the same bits and counts as a fresh integrator for every call, and as the path compiled
    /// without FMA; also when the state is set from outside, the parameters change, or a call
    /// fails.
    #[test]
    fn integrate_with_memo_is_integrate_without() {
        let mut s: u64 = 0x7f4a_7c15_9e37_79b9;
        let mut u01 = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut reused = DormandPrince::<4>::default();
        let mut baseline = DormandPrince::<4>::default();
        let mut heli = Helicopter::default();
        let (mut x, mut xb) = ([0.1, -0.2, 0.3, 0.05], [0.1, -0.2, 0.3, 0.05]);
        let mut hits = 0;
        for k in 0..6000 {
            match k % 1000 {
                // The state set from outside (as by an FMU's set_real): no memo match.
                250 => {
                    x[2] += 1e-3;
                    xb = x;
                }
                // New parameters: no memo match either.
                500 => heli.params = HelicopterParams::quanser(),
                750 => heli.params = HelicopterParams::default(),
                _ => {}
            }
            let u = [10.0 * u01(), 10.0 * u01()];
            let tau = if k % 3 == 0 {
                [0.0, 0.0]
            } else {
                [0.01 * u01(), 0.01 * u01()]
            };
            let t0 = f64::from(k) * 1e-3;
            let memo_before = reused.memo;
            hits += usize::from(
                memo_before
                    .terms_at(&x, &HeldInputs::new(&heli.params, &u, &tau).key())
                    .is_some(),
            );
            let a = heli
                .integrate(&mut reused, t0, &mut x, &u, &tau, 1e-3)
                .unwrap();
            let mut y = xb;
            let b = heli
                .integrate(&mut DormandPrince::default(), t0, &mut y, &u, &tau, 1e-3)
                .unwrap();
            // The same code compiled without FMA (a software fma for each mul_add).
            let c = heli
                .integrate_held(&mut baseline, t0, &mut xb, &u, &tau, 1e-3)
                .unwrap();
            assert_eq!((a, a), (b, c), "k = {k}");
            assert_eq!(x.map(f64::to_bits), y.map(f64::to_bits), "k = {k}");
            assert_eq!(x.map(f64::to_bits), xb.map(f64::to_bits), "k = {k}");
            // A failing call leaves state and memo usable.
            if k % 1000 == 900 {
                let mut z = x;
                let bad = [f64::NAN, 0.0];
                assert!(
                    heli.integrate(&mut reused, t0, &mut z, &bad, &tau, 1e-3)
                        .is_err()
                );
                assert_eq!(z.map(f64::to_bits), x.map(f64::to_bits));
            }
        }
        assert!(hits > 5900, "{hits}");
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

    /// The squares that the narrower 0.02-ulp band returns as `x * x` without `pow`: those
    /// 0.02–0.05 ulp from a midpoint, where `pow` must agree with `x * x` (checked against the
    /// platform's `pow`, glibc on Linux).
    #[test]
    fn square_as_pow_band_edges_match_libm_pow() {
        let mut s: u64 = 0x2545_f491_4f6c_dd1d;
        let mut in_band = 0;
        for k in 0..3_000_000u32 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = match k % 3 {
                0 => 1.0 - 0.5 * u,
                1 => 20.0 * u - 10.0,
                _ => (1.0 + u) * 2f64.powi((k % 46) as i32 - 23),
            };
            let r = x * x;
            let ulp = f64::from_bits(r.to_bits() + 1) - r;
            let fm = (0.5 * ulp - x.mul_add(x, -r).abs()).abs() / ulp;
            if (0.015..0.05).contains(&fm) {
                in_band += 1;
                let want = x.powf(std::hint::black_box(2.0));
                assert_eq!(square_as_pow(x).to_bits(), want.to_bits(), "x = {x:e}");
            }
        }
        assert!(in_band > 50_000, "{in_band}");
    }

    /// The fast test of `square_as_pow` gives the general test's answer: the constants, and
    /// both on random squares across the fast range and its edges, near the 0.48-ulp limit.
    #[test]
    fn square_as_pow_fast_test_is_the_general_one() {
        assert_eq!(SQUARE_FAST_LO, 1e-13f64.to_bits());
        assert_eq!(SQUARE_FAST_HI, 1e13f64.to_bits());
        // T ≤ 0.5 − 0.02 < next_up(T) (both subtractions from 0.5 are exact: Sterbenz).
        let t = SQUARE_FAST_T;
        assert!(0.5 - t >= 0.02 && 0.5 - f64::from_bits(t.to_bits() + 1) < 0.02);
        for e in [-44, -1, 0, 1, 43] {
            let p = 2f64.powi(e);
            let want = t * 2f64.powi(e - 52);
            let got =
                f64::from_bits((p.to_bits() & EXPONENT_MASK).wrapping_add(SQUARE_FAST_T_OFFSET));
            assert_eq!(got, want, "e = {e}");
        }
        let mut s: u64 = 0x1234_5678_9abc_def1;
        let (mut near_limit, mut pow_path) = (0, 0);
        for k in 0..4_000_000u32 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = match k % 4 {
                0 => 1.0 - 0.4 * u,
                1 => 20.0 * u - 10.0,
                2 => (1.0 + u) * 2f64.powi((k % 50) as i32 - 25),
                // Around the range ends 1e-13 and 1e13 (x near 3.16e-7 and 3.16e6).
                _ => {
                    [1e-13f64.sqrt(), 1e13f64.sqrt()][(k / 4 % 2) as usize]
                        * (1.0 + (u - 0.5) * 1e-6)
                }
            };
            let r = x * x;
            let ulp = f64::from_bits(r.to_bits() + 1) - r;
            let s_ulp = x.mul_add(x, -r).abs() / ulp;
            near_limit += usize::from((s_ulp - 0.48).abs() < 1e-3);
            pow_path += usize::from(s_ulp > 0.48);
            assert_eq!(
                square_as_pow(x).to_bits(),
                square_as_pow_general(x, r).to_bits(),
                "x = {x:e}"
            );
        }
        assert!(
            near_limit > 1000 && pow_path > 10_000,
            "{near_limit} {pow_path}"
        );
    }

    #[test]
    fn square_as_pow_matches_libm_pow() {
        // A deterministic xorshift over many magnitudes; compare with pow(x, 2.0) itself.
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut differs_from_mul = 0;
        for _ in 0..400_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let mantissa = (s >> 11) as f64 / (1u64 << 53) as f64; // [0, 1)
            let exponent = ((s & 0x3f) as i32) - 40;
            let x = (mantissa * 2.0 - 1.0) * 2f64.powi(exponent);
            let want = x.powf(std::hint::black_box(2.0));
            assert_eq!(square_as_pow(x).to_bits(), want.to_bits(), "x = {x:e}");
            differs_from_mul += usize::from(want != x * x);
        }
        // glibc's pow really does differ from x*x now and then (≈0.1 %), so this matters.
        assert!(differs_from_mul > 0);
        for x in [
            0.0,
            -0.0,
            1.0,
            2.0,
            0.5,
            1e-200,
            1e200,
            f64::MIN_POSITIVE,
            3e-162,
        ] {
            assert_eq!(
                square_as_pow(x).to_bits(),
                x.powf(std::hint::black_box(2.0)).to_bits()
            );
        }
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
