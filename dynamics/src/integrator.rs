//! Embedded Dormand–Prince 5(4) integration of `y' = f(t, y)` over one communication step.
//!
//! One [`DormandPrince::integrate`] call integrates from `t0` to exactly `t0 + h` with an
//! adaptive step, starting afresh (no memory of earlier calls), the way the original notebook
//! calls its solver once per 1 ms step. The method and its controls are the textbook ones
//! (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4), with the constants
//! the reference solver uses, so that both take the same internal steps:
//!
//! - the 7-stage Dormand–Prince tableau; the fifth-order solution is propagated and the last
//!   stage is the first of the next step (FSAL);
//! - error norm: the RMS over components of `err_i / (atol + rtol·max(|y_i|, |y_new,i|))`,
//!   `err = h·Σ_j E_j·K_j` (fifth minus fourth order);
//! - a step is accepted when the norm is below 1; the next step is scaled by
//!   `min(10, 0.9·norm^(−1/5))` (10 when the norm is 0), at most 1 right after a rejection;
//!   a rejected step shrinks by `max(0.2, 0.9·norm^(−1/5))`;
//! - no internal step is longer than `max_step`; the last one is cut to end on `t0 + h`;
//! - the first step of each call from the standard starting-step estimate (HNW §II.4): with
//!   `d0 = ‖y0‖`, `d1 = ‖f0‖`, `h0 = 0.01·d0/d1` (1e-6 if either is below 1e-5), one Euler
//!   step to evaluate `d2 = ‖f1 − f0‖/h0`, then `h1 = (0.01/max(d1, d2))^(1/5)` and
//!   `min(100·h0, h1)` (norms weighted by `atol + rtol·|y0|`);
//! - `rtol` below `100·ε` acts as `100·ε`.
//!
//! Failure cases: a non-finite state, derivative or error estimate is an error at once
//! ([`IntegratorError::NonFiniteState`]); the number of step attempts is bounded by
//! [`IntegratorSettings::max_internal_steps`] (checked in advance from `h / max_step`, and
//! counted while integrating); a step below `10·ulp(t)` is [`IntegratorError::StepSizeUnderflow`].
//! On any error the caller's state is left untouched.

use thiserror::Error;

/// Safety factor of the step-size control.
const SAFETY: f64 = 0.9;
/// Smallest factor a rejected step shrinks by.
const MIN_FACTOR: f64 = 0.2;
/// Largest factor a step grows by.
const MAX_FACTOR: f64 = 10.0;
/// `−1/(q + 1)` for the order `q = 4` of the embedded error estimate.
const ERROR_EXPONENT: f64 = -1.0 / 5.0;
/// Smallest effective relative tolerance.
const MIN_RTOL: f64 = 100.0 * f64::EPSILON;

/// Number of stages (the FSAL stage is one more row of `K`).
const N_STAGES: usize = 6;

/// Nodes `c`.
const C: [f64; N_STAGES] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];

/// Coupling coefficients `a` (row `s` uses its first `s` entries).
const A: [[f64; 5]; N_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
];

/// Fifth-order weights `b`.
const B: [f64; N_STAGES] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];

/// Error weights (fifth minus fourth order) over the 7 rows of `K`.
const E: [f64; N_STAGES + 1] = [
    -71.0 / 57600.0,
    0.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
];

/// Tolerances and limits of [`DormandPrince`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Relative tolerance (> 0; values below `100·ε` act as `100·ε`).
    pub rtol: f64,
    /// Absolute tolerance (> 0).
    pub atol: f64,
    /// Longest internal step (> 0; `f64::INFINITY` means unbounded).
    pub max_step: f64,
    /// Most internal step attempts (accepted plus rejected) one [`DormandPrince::integrate`]
    /// call may take before it returns [`IntegratorError::TooManySteps`] (≥ 1).
    pub max_internal_steps: u64,
}

impl Default for IntegratorSettings {
    /// The original notebook's settings: rtol 1e-6, atol 1e-9, max_step 1 ms, and a bound of
    /// 10 000 000 internal steps per call.
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-9,
            max_step: 0.001,
            max_internal_steps: 10_000_000,
        }
    }
}

impl IntegratorSettings {
    /// Checks the settings: `rtol`, `atol` finite and > 0, `max_step` > 0 (may be +∞),
    /// `max_internal_steps` ≥ 1.
    pub fn validate(&self) -> Result<(), IntegratorError> {
        let invalid = |name, value, requirement| {
            Err(IntegratorError::InvalidSettings {
                name,
                value,
                requirement,
            })
        };
        if !(self.rtol.is_finite() && self.rtol > 0.0) {
            return invalid("rtol", self.rtol, "must be finite and > 0");
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return invalid("atol", self.atol, "must be finite and > 0");
        }
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return invalid("max_step", self.max_step, "must be > 0");
        }
        if self.max_internal_steps == 0 {
            return invalid("max_internal_steps", 0.0, "must be >= 1");
        }
        Ok(())
    }
}

/// Work done by one [`DormandPrince::integrate`] call.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepStats {
    /// Accepted internal steps.
    pub internal_steps: u64,
    /// Rejected step attempts.
    pub rejected: u64,
    /// Evaluations of the right-hand side (2 + 6 per step attempt).
    pub nfev: u64,
}

/// Why an integration failed. The caller's state is unchanged whenever one is returned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IntegratorError {
    /// An [`IntegratorSettings`] field is out of range.
    #[error("integrator setting {name} = {value} is invalid: it {requirement}")]
    InvalidSettings {
        /// Field name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// What the value must satisfy.
        requirement: &'static str,
    },
    /// The requested step `h` is not finite and positive (or `t0 + h` overflows).
    #[error("integration step h = {h} from t0 = {t0} is invalid: it must be finite and > 0")]
    InvalidStepSize {
        /// Start time.
        t0: f64,
        /// Requested step.
        h: f64,
    },
    /// The start time is not finite.
    #[error("integration start time t0 = {t0} is not finite")]
    InvalidTime {
        /// Start time.
        t0: f64,
    },
    /// The step needs (or took) more internal steps than
    /// [`IntegratorSettings::max_internal_steps`].
    #[error(
        "integrating over [{t0}, {t0} + {h}] {}: use a shorter step, a larger max_step or a \
         higher limit",
        steps_taken(*.steps, *.limit, *.estimated)
    )]
    TooManySteps {
        /// Start time.
        t0: f64,
        /// Requested step.
        h: f64,
        /// Steps needed (a lower bound, `ceil(h / max_step)`, when `estimated`) or taken.
        steps: u64,
        /// The limit.
        limit: u64,
        /// Whether `steps` is the estimate made before integrating.
        estimated: bool,
    },
    /// The state, its derivative or the error estimate is NaN or infinite.
    #[error("{what} is not finite at t = {t}")]
    NonFiniteState {
        /// Time of the offending value.
        t: f64,
        /// Which value (`"initial state"`, `"derivative"`, `"solution"`, `"error estimate"`).
        what: &'static str,
    },
    /// The step size fell below the smallest usable step `10·ulp(t)`.
    #[error(
        "step size underflow at t = {t}: step {h} is below the smallest usable step {min_step} \
         (the system may be stiff or singular there)"
    )]
    StepSizeUnderflow {
        /// Time where the step failed.
        t: f64,
        /// The step size reached.
        h: f64,
        /// `10·ulp(t)`.
        min_step: f64,
    },
}

fn steps_taken(steps: u64, limit: u64, estimated: bool) -> String {
    if estimated {
        format!(
            "would take at least {steps} internal steps, more than max_internal_steps = {limit}"
        )
    } else {
        format!("was not finished after {steps} internal steps (max_internal_steps = {limit})")
    }
}

/// Embedded Dormand–Prince 5(4) integrator for a `D`-dimensional state. Holds its settings and
/// the stage scratch (`7 × D` numbers); it allocates nothing and knows no model.
#[derive(Debug, Clone)]
pub struct DormandPrince<const D: usize> {
    settings: IntegratorSettings,
    k: [[f64; D]; N_STAGES + 1],
}

impl<const D: usize> Default for DormandPrince<D> {
    /// An integrator with [`IntegratorSettings::default`].
    fn default() -> Self {
        Self {
            settings: IntegratorSettings::default(),
            k: [[0.0; D]; N_STAGES + 1],
        }
    }
}

/// A state the integrator can advance: a fixed-size `[f64; D]`. Lets code generic over a plant
/// name its state type (`[f64; 4]`) and get the matching [`DormandPrince<D>`] from it, since
/// stable Rust cannot write `DormandPrince<{ 2 * n }>`.
pub trait StateArray:
    Copy + PartialEq + std::fmt::Debug + AsRef<[f64]> + AsMut<[f64]> + Send + Sync + 'static
{
    /// Number of components `D`.
    const DIM: usize;
    /// The integrator for this state.
    type Integrator: Integrate<Self> + Clone + std::fmt::Debug + Send + Sync;
    /// The zero state.
    fn zeros() -> Self;
}

/// What [`StateArray::Integrator`] offers: [`DormandPrince::new`] and
/// [`DormandPrince::integrate`] for the state type `S`.
pub trait Integrate<S>: Sized {
    /// An integrator with the given settings, validated.
    fn with_settings(settings: IntegratorSettings) -> Result<Self, IntegratorError>;
    /// Integrates `y' = f(t, y)` over `[t0, t0 + h]` (see [`DormandPrince::integrate`]).
    fn advance(
        &mut self,
        f: impl FnMut(f64, &S) -> S,
        t0: f64,
        y: &mut S,
        h: f64,
    ) -> Result<StepStats, IntegratorError>;
}

impl<const D: usize> StateArray for [f64; D] {
    const DIM: usize = D;
    type Integrator = DormandPrince<D>;
    fn zeros() -> Self {
        [0.0; D]
    }
}

impl<const D: usize> Integrate<[f64; D]> for DormandPrince<D> {
    fn with_settings(settings: IntegratorSettings) -> Result<Self, IntegratorError> {
        Self::new(settings)
    }

    #[inline]
    fn advance(
        &mut self,
        f: impl FnMut(f64, &[f64; D]) -> [f64; D],
        t0: f64,
        y: &mut [f64; D],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        self.integrate(f, t0, y, h)
    }
}

/// Whether every component is finite.
fn all_finite<const D: usize>(x: &[f64; D]) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// RMS of the components: `‖x‖ / √D`.
fn rms_norm<const D: usize>(x: &[f64; D]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / D as f64).sqrt()
}

/// `y + h·Σ_j coef_j·K_j` over the first `S` stages. `S` a constant, so the sum unrolls
/// (with the stage count known only at run time it cost about 600 instructions a 1 ms
/// helicopter step, 15 % of the plant's integration).
fn combine<const D: usize, const S: usize>(
    y: &[f64; D],
    k: &[[f64; D]; N_STAGES + 1],
    coef: &[f64; S],
    h: f64,
) -> [f64; D] {
    let mut out = *y;
    for (i, o) in out.iter_mut().enumerate() {
        let mut dy = 0.0;
        for j in 0..S {
            dy += k[j][i] * coef[j];
        }
        *o += dy * h;
    }
    out
}

/// Row `S` of `A`: its first `S` entries.
const fn a_row<const S: usize>() -> [f64; S] {
    let mut row = [0.0; S];
    let mut j = 0;
    while j < S {
        row[j] = A[S][j];
        j += 1;
    }
    row
}

impl<const D: usize> DormandPrince<D> {
    /// An integrator with the given settings, validated.
    pub fn new(settings: IntegratorSettings) -> Result<Self, IntegratorError> {
        settings.validate()?;
        Ok(Self {
            settings,
            ..Self::default()
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    /// Replaces the settings after validating them (on error the old ones stay).
    pub fn set_settings(&mut self, settings: IntegratorSettings) -> Result<(), IntegratorError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// Integrates `y' = f(t, y)` over `[t0, t0 + h]`, replacing `y` by the solution at
    /// `t0 + h` (see the module docs for the method).
    ///
    /// # Errors
    /// See [`IntegratorError`]; `y` is left unchanged on error.
    pub fn integrate(
        &mut self,
        mut f: impl FnMut(f64, &[f64; D]) -> [f64; D],
        t0: f64,
        y: &mut [f64; D],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        let settings = self.settings;
        if !t0.is_finite() {
            return Err(IntegratorError::InvalidTime { t0 });
        }
        let t_end = t0 + h;
        if !(h > 0.0 && h.is_finite() && t_end.is_finite()) {
            return Err(IntegratorError::InvalidStepSize { t0, h });
        }
        let non_finite = |t, what| Err(IntegratorError::NonFiniteState { t, what });
        if !all_finite(y) {
            return non_finite(t0, "initial state");
        }
        let limit = settings.max_internal_steps;
        // No internal step is longer than max_step, so ceil(h / max_step) steps are needed at
        // least: refuse at once rather than grind through them.
        let needed = (h / settings.max_step).ceil();
        if needed > limit as f64 {
            return Err(IntegratorError::TooManySteps {
                t0,
                h,
                steps: needed as u64, // saturating
                limit,
                estimated: true,
            });
        }
        let mut stats = StepStats::default();
        if D == 0 {
            return Ok(stats);
        }
        let rtol = settings.rtol.max(MIN_RTOL);
        let (atol, max_step) = (settings.atol, settings.max_step);

        let mut t = t0;
        let mut yc = *y;
        let mut fc = f(t0, &yc);
        stats.nfev += 1;
        if !all_finite(&fc) {
            return non_finite(t0, "derivative");
        }
        let mut h_abs = initial_step(&mut f, t0, &yc, &fc, h, max_step, rtol, atol)?;
        stats.nfev += 1;

        while t < t_end {
            // Smallest usable step: ten units in the last place of t.
            let min_step = 10.0 * (t.next_up() - t);
            let mut h_try = if h_abs > max_step {
                max_step
            } else {
                h_abs.max(min_step)
            };
            let mut rejected = false;
            loop {
                if h_try < min_step {
                    return Err(IntegratorError::StepSizeUnderflow {
                        t,
                        h: h_try,
                        min_step,
                    });
                }
                let attempts = stats.internal_steps + stats.rejected;
                if attempts >= limit {
                    return Err(IntegratorError::TooManySteps {
                        t0,
                        h,
                        steps: attempts,
                        limit,
                        estimated: false,
                    });
                }
                let t_new = (t + h_try).min(t_end);
                let step = t_new - t;
                h_try = step;
                let y_new = self.rk_step(&mut f, t, &yc, &fc, step);
                stats.nfev += N_STAGES as u64;
                if !all_finite(&y_new) {
                    return non_finite(t_new, "solution");
                }
                if !all_finite(&self.k[N_STAGES]) {
                    return non_finite(t_new, "derivative");
                }
                let err = combine(&[0.0; D], &self.k, &E, step);
                let mut ratio = [0.0; D];
                for i in 0..D {
                    ratio[i] = err[i] / (atol + yc[i].abs().max(y_new[i].abs()) * rtol);
                }
                let norm = rms_norm(&ratio);
                if norm.is_nan() {
                    return non_finite(t_new, "error estimate");
                }
                if norm < 1.0 {
                    // The grown step matters only if another step follows: skipping the `powf`
                    // at the end of the call saves about 250 instructions a 1 ms step.
                    if t_new < t_end {
                        let mut factor = if norm == 0.0 {
                            MAX_FACTOR
                        } else {
                            MAX_FACTOR.min(SAFETY * norm.powf(ERROR_EXPONENT))
                        };
                        if rejected {
                            factor = factor.min(1.0);
                        }
                        h_abs = h_try * factor;
                    }
                    stats.internal_steps += 1;
                    t = t_new;
                    yc = y_new;
                    fc = self.k[N_STAGES];
                    break;
                }
                h_try *= MIN_FACTOR.max(SAFETY * norm.powf(ERROR_EXPONENT));
                rejected = true;
                stats.rejected += 1;
            }
        }
        *y = yc;
        Ok(stats)
    }

    /// One Dormand–Prince step of size `h` from `(t, y)` with `f(t, y) = f0`: fills the stages
    /// `K[0..=6]` (the last is `f(t + h, y_new)`, the first stage of the next step) and returns
    /// the fifth-order solution `y_new`.
    fn rk_step(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; D]) -> [f64; D],
        t: f64,
        y: &[f64; D],
        f0: &[f64; D],
        h: f64,
    ) -> [f64; D] {
        let k = &mut self.k;
        k[0] = *f0;
        k[1] = f(t + C[1] * h, &combine(y, k, &a_row::<1>(), h));
        k[2] = f(t + C[2] * h, &combine(y, k, &a_row::<2>(), h));
        k[3] = f(t + C[3] * h, &combine(y, k, &a_row::<3>(), h));
        k[4] = f(t + C[4] * h, &combine(y, k, &a_row::<4>(), h));
        k[5] = f(t + C[5] * h, &combine(y, k, &a_row::<5>(), h));
        let y_new = combine(y, k, &B, h);
        self.k[N_STAGES] = f(t + h, &y_new);
        y_new
    }
}

/// The starting step of one call (HNW §II.4, see the module docs); one evaluation of `f`.
#[allow(clippy::too_many_arguments)]
fn initial_step<const D: usize>(
    f: &mut impl FnMut(f64, &[f64; D]) -> [f64; D],
    t0: f64,
    y0: &[f64; D],
    f0: &[f64; D],
    interval: f64,
    max_step: f64,
    rtol: f64,
    atol: f64,
) -> Result<f64, IntegratorError> {
    let scale = y0.map(|v| atol + v.abs() * rtol);
    let weighted = |v: &[f64; D]| rms_norm::<D>(&std::array::from_fn(|i| v[i] / scale[i]));
    let (d0, d1) = (weighted(y0), weighted(f0));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
    .min(interval);
    let y1: [f64; D] = std::array::from_fn(|i| y0[i] + h0 * f0[i]);
    let f1 = f(t0 + h0, &y1);
    if !all_finite(&f1) {
        return Err(IntegratorError::NonFiniteState {
            t: t0 + h0,
            what: "derivative",
        });
    }
    let diff: [f64; D] = std::array::from_fn(|i| f1[i] - f0[i]);
    let d2 = weighted(&diff) / h0;
    let bound = (100.0 * h0).min(interval).min(max_step);
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        1e-6_f64.max(h0 * 1e-3)
    } else {
        let q = 0.01 / d1.max(d2);
        // h1 = q^(1/5) only matters when it is below the other bounds. When q exceeds their
        // fifth power by 0.1 % (far more than the rounding of `powf` and of bound⁵), h1 is above
        // them and the `powf` can be skipped: the usual case for a 1 ms step (q ≈ 1e-8 against
        // bound⁵ ≤ 1e-15), about 250 instructions a step.
        let bound5 = bound * bound * bound * bound * bound;
        if bound >= 1e-60 && bound.is_finite() && q.is_finite() && q >= 1.001 * bound5 {
            return Ok(bound);
        }
        q.powf(1.0 / 5.0)
    };
    Ok(bound.min(h1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(rtol: f64, atol: f64, max_step: f64) -> IntegratorSettings {
        IntegratorSettings {
            rtol,
            atol,
            max_step,
            ..IntegratorSettings::default()
        }
    }

    #[test]
    fn defaults_are_the_originals() {
        let s = IntegratorSettings::default();
        assert_eq!((s.rtol, s.atol, s.max_step), (1e-6, 1e-9, 0.001));
        assert_eq!(s.max_internal_steps, 10_000_000);
        s.validate().unwrap();
    }

    #[test]
    fn tableau_is_consistent() {
        // Row sums of A equal C, B and the 4th-order weights (B − E[..6]) each sum to 1.
        for s in 0..N_STAGES {
            let sum: f64 = A[s].iter().sum();
            assert!((sum - C[s]).abs() < 1e-15, "row {s}");
        }
        assert!((B.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!(E.iter().sum::<f64>().abs() < 1e-16);
    }

    /// y'' = −y, y(0) = 1, y'(0) = 0 → y = cos t, y' = −sin t, over 10 s in 1 ms calls.
    #[test]
    fn linear_oscillator_matches_analytic_solution() {
        let mut dp = DormandPrince::<2>::default();
        let mut y = [1.0, 0.0];
        let dt = 0.001;
        let mut total = StepStats::default();
        for k in 0..10_000u32 {
            let stats = dp
                .integrate(|_, y| [y[1], -y[0]], f64::from(k) * dt, &mut y, dt)
                .unwrap();
            total.internal_steps += stats.internal_steps;
            total.nfev += stats.nfev;
        }
        let t = 10.0_f64;
        // Each call's local error is far below atol + rtol·|y|; over 10 000 calls the global
        // error stays within 1e-9 (measured ≈ 1e-13).
        assert!((y[0] - t.cos()).abs() < 1e-9, "{} vs {}", y[0], t.cos());
        assert!((y[1] + t.sin()).abs() < 1e-9, "{} vs {}", y[1], -t.sin());
        // With max_step = dt every call needs at least one step; the first ones need more.
        assert!(total.internal_steps >= 10_000);
        assert!(total.internal_steps < 10_100);
    }

    /// One long call with unbounded max_step: the step-size controller alone keeps the error
    /// in line with the tolerances.
    #[test]
    fn oscillator_in_one_adaptive_call() {
        let mut dp = DormandPrince::<2>::new(settings(1e-8, 1e-10, f64::INFINITY)).unwrap();
        let mut y = [1.0, 0.0];
        let stats = dp
            .integrate(|_, y| [y[1], -y[0]], 0.0, &mut y, 20.0)
            .unwrap();
        assert!((y[0] - 20f64.cos()).abs() < 1e-6, "{}", y[0]);
        assert!((y[1] + 20f64.sin()).abs() < 1e-6, "{}", y[1]);
        assert!(
            stats.internal_steps > 20 && stats.internal_steps < 2000,
            "{stats:?}"
        );
        assert_eq!(stats.nfev, 2 + 6 * (stats.internal_steps + stats.rejected));
    }

    #[test]
    fn exponential_decay() {
        let mut dp = DormandPrince::<1>::new(settings(1e-6, 1e-9, 0.5)).unwrap();
        let mut y = [2.0];
        let stats = dp
            .integrate(|_, y| [-3.0 * y[0]], 0.0, &mut y, 2.0)
            .unwrap();
        let want = 2.0 * (-6.0f64).exp();
        assert!(
            (y[0] - want).abs() < 1e-6 * want + 1e-8,
            "{} vs {want}",
            y[0]
        );
        assert!(stats.internal_steps >= 4); // 2 s at max_step 0.5
    }

    #[test]
    fn constant_derivative_is_exact() {
        // y' = 1: every stage is 1, error 0, growth factor 10 each step.
        let mut dp = DormandPrince::<1>::default();
        let mut y = [0.0];
        let stats = dp.integrate(|_, _| [1.0], 0.0, &mut y, 0.001).unwrap();
        // 1e-4 + 9e-4 in floating point (the B weights do not sum to exactly 1 either).
        assert!(
            (y[0] - 0.001).abs() <= 2.0 * f64::EPSILON * 0.001,
            "{}",
            y[0]
        );
        // select_initial_step: d0 = 0 → h0 = 1e-6; d1 > 0, d2 = 0 → h1 = (0.01/d1)^(1/5);
        // first step min(100·h0, h1, 1 ms) = 1e-4, then ×10 → clipped to 9e-4: 2 steps.
        assert_eq!(stats.internal_steps, 2);
        assert_eq!(stats.nfev, 14);
    }

    #[test]
    fn too_many_steps_is_refused_quickly() {
        let mut dp = DormandPrince::<1>::new(IntegratorSettings {
            max_internal_steps: 1000,
            ..IntegratorSettings::default()
        })
        .unwrap();
        let mut y = [1.0];
        let err = dp.integrate(|_, y| [-y[0]], 0.0, &mut y, 1e6).unwrap_err();
        assert_eq!(
            err,
            IntegratorError::TooManySteps {
                t0: 0.0,
                h: 1e6,
                steps: 1_000_000_000,
                limit: 1000,
                estimated: true
            }
        );
        let msg = err.to_string();
        assert!(msg.contains("1000000000") && msg.contains("1000"), "{msg}");
        assert_eq!(y, [1.0]);

        // Counted while integrating: a stiff problem forces many more steps than h/max_step.
        let mut dp = DormandPrince::<1>::new(IntegratorSettings {
            max_internal_steps: 50,
            max_step: f64::INFINITY,
            ..IntegratorSettings::default()
        })
        .unwrap();
        let mut y = [1.0];
        let err = dp
            .integrate(|_, y| [-1e6 * (y[0] - 1.0) - 1.0], 0.0, &mut y, 1.0)
            .unwrap_err();
        assert!(
            matches!(
                err,
                IntegratorError::TooManySteps {
                    steps: 50,
                    limit: 50,
                    estimated: false,
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(
            err.to_string()
                .contains("was not finished after 50 internal steps (max_internal_steps = 50)"),
            "{err}"
        );
        assert_eq!(y, [1.0]);
    }

    #[test]
    fn non_finite_inputs_are_errors() {
        let mut dp = DormandPrince::<2>::default();
        let rhs = |_: f64, y: &[f64; 2]| [y[1], -y[0]];
        let mut y = [1.0, 0.0];
        for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                dp.integrate(rhs, 0.0, &mut y, h),
                Err(IntegratorError::InvalidStepSize { .. })
            ));
        }
        assert!(matches!(
            dp.integrate(rhs, f64::NAN, &mut y, 1e-3),
            Err(IntegratorError::InvalidTime { .. })
        ));
        let mut bad = [f64::NAN, 0.0];
        assert_eq!(
            dp.integrate(rhs, 0.0, &mut bad, 1e-3),
            Err(IntegratorError::NonFiniteState {
                t: 0.0,
                what: "initial state"
            })
        );
        // A right-hand side that blows up mid-step.
        let mut y = [1.0, 0.0];
        let err = dp
            .integrate(
                |_, y: &[f64; 2]| {
                    if y[0] > 1.0 {
                        [f64::INFINITY, 0.0]
                    } else {
                        [1.0, 0.0]
                    }
                },
                0.0,
                &mut y,
                1e-3,
            )
            .unwrap_err();
        assert!(
            matches!(err, IntegratorError::NonFiniteState { .. }),
            "{err:?}"
        );
        assert_eq!(y, [1.0, 0.0]);
    }

    #[test]
    fn settings_are_validated() {
        let bad = [
            (settings(0.0, 1e-9, 1e-3), "rtol"),
            (settings(f64::NAN, 1e-9, 1e-3), "rtol"),
            (settings(1e-6, -1.0, 1e-3), "atol"),
            (settings(1e-6, f64::INFINITY, 1e-3), "atol"),
            (settings(1e-6, 1e-9, 0.0), "max_step"),
            (settings(1e-6, 1e-9, f64::NAN), "max_step"),
        ];
        for (s, name) in bad {
            let err = DormandPrince::<1>::new(s).unwrap_err();
            assert!(
                matches!(err, IntegratorError::InvalidSettings { name: n, .. } if n == name),
                "{err:?}"
            );
            assert!(err.to_string().contains(name));
        }
        let mut dp = DormandPrince::<1>::default();
        assert!(dp.set_settings(settings(1e-6, 0.0, 1e-3)).is_err());
        assert_eq!(dp.settings(), &IntegratorSettings::default());
        DormandPrince::<1>::new(settings(1e-6, 1e-9, f64::INFINITY)).unwrap();
    }

    #[test]
    fn step_size_underflow_far_from_origin() {
        // At t0 = 1e20 an ulp is 16384 s, so no step of at most max_step = 1 can advance t.
        let mut dp = DormandPrince::<1>::new(settings(1e-6, 1e-9, 1.0)).unwrap();
        let mut y = [1.0];
        let err = dp.integrate(|_, y| [-y[0]], 1e20, &mut y, 1e5).unwrap_err();
        assert!(
            matches!(err, IntegratorError::StepSizeUnderflow { .. }),
            "{err:?}"
        );
    }
}
