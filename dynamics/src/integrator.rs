//! Embedded Dormand–Prince 5(4): a faithful port of one call of scipy's
//! `solve_ivp(fun, [t0, t0 + h], y0, method='RK45', max_step=…, rtol=…, atol=…)`.
//!
//! The original notebook calls `solve_ivp` afresh for every 1 ms communication step, so each
//! call starts from scratch: `f0 = fun(t0, y0)`, an initial step from scipy's
//! `select_initial_step` (one more evaluation), then adaptive steps until `t0 + h` is hit
//! exactly. [`DormandPrince::integrate`] does the same, step for step, so it takes the same
//! number of internal steps (the first two calls of the reference run take 2 each, all later
//! ones 1) and — on the reference stack — produces the same bits. Ported from scipy 1.17
//! `scipy/integrate/_ivp/rk.py` (`RungeKutta._step_impl`, `rk_step`, `RK45` tableau) and
//! `common.py` (`select_initial_step`, `norm`), `base.py` (`OdeSolver.step`):
//!
//! - error norm: RMS of `err / (atol + rtol·max(|y|, |y_new|))`, `err = h·Σ Eᵢ·Kᵢ`;
//! - accept if the norm is < 1; step factor `min(10, 0.9·norm^(−1/5))` (10 when the norm is
//!   0), capped at 1 right after a rejection; on rejection `max(0.2, 0.9·norm^(−1/5))`;
//! - each attempt starts from `min(h_abs, max_step)` (or scipy's `min_step = 10·ulp(t)` if
//!   smaller), and is clipped so `t + h` never passes `t0 + h`;
//! - FSAL: the last stage of an accepted step is the first of the next;
//! - `rtol` below `100·ε` is raised to `100·ε`, as scipy does (scipy also warns).
//!
//! # Summation order
//!
//! scipy forms the stage combinations with `np.dot(K[:s].T, a[:s])`, which numpy hands to
//! OpenBLAS `dgemv`. For a 4-component state the reference stack (numpy 2.4, scipy-openblas
//! 0.3.31 on AVX-512 x86-64) sums each component as, per block of four stages,
//! `t = K₁a₁; t = fma(K₀,a₀,t); t = fma(K₂,a₂,t); t = fma(K₃,a₃,t); y += t`, then a remaining
//! pair as `y += fma(K₀,a₀,K₁a₁)` and a remaining single stage as `y += K₀a₀` (measured
//! bit-exactly for every length 1–7). The RMS norm's `x·x` is a sequential FMA chain, as
//! OpenBLAS `ddot` does for short vectors. The private `combine` and `rms_norm` reproduce those
//! orders, so the helicopter's 4-state integration matches scipy bit for bit (checked against
//! `tests/data/rk45_vectors.csv`). Other state sizes use the same order for every component,
//! which is just as accurate but not claimed to match scipy's bits.
//!
//! # Differences from scipy (failure cases only)
//!
//! - A non-finite state, derivative or error estimate is an error at once
//!   ([`IntegratorError::NonFiniteState`]) instead of shrinking the step until it underflows.
//! - The number of internal step attempts is bounded by
//!   [`IntegratorSettings::max_internal_steps`]: a step that needs more (known in advance from
//!   `h / max_step`, or counted while integrating) returns [`IntegratorError::TooManySteps`].
//! - On any error the caller's state is left untouched.

use thiserror::Error;

/// Multiply steps computed from the asymptotic behaviour of errors by this (scipy `SAFETY`).
const SAFETY: f64 = 0.9;
/// Minimum allowed decrease in a step size (scipy `MIN_FACTOR`).
const MIN_FACTOR: f64 = 0.2;
/// Maximum allowed increase in a step size (scipy `MAX_FACTOR`).
const MAX_FACTOR: f64 = 10.0;
/// Order of the embedded error estimator of RK45.
const ERROR_ESTIMATOR_ORDER: f64 = 4.0;
/// `-1 / (error_estimator_order + 1)`.
const ERROR_EXPONENT: f64 = -1.0 / (ERROR_ESTIMATOR_ORDER + 1.0);
/// scipy's `validate_tol` raises `rtol` to at least this.
const MIN_RTOL: f64 = 100.0 * f64::EPSILON;

/// Number of stages of RK45 (the FSAL stage is an extra row of `K`).
const N_STAGES: usize = 6;

/// Dormand–Prince nodes `C` (scipy `RK45.C`).
const C: [f64; N_STAGES] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];

/// Dormand–Prince coefficients `A` (scipy `RK45.A`; row `s` uses its first `s` entries).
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

/// Fifth-order weights `B` (scipy `RK45.B`).
const B: [f64; N_STAGES] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];

/// Error weights `E` (fifth minus fourth order; scipy `RK45.E`), over the 7 rows of `K`.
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
    /// Relative tolerance (> 0; values below `100·ε` act as `100·ε`, as in scipy).
    pub rtol: f64,
    /// Absolute tolerance (> 0).
    pub atol: f64,
    /// Longest internal step (> 0; `f64::INFINITY` means unbounded, scipy's default).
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
    /// Evaluations of the right-hand side (scipy's `nfev`: 2 + 6 per attempt).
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
    /// The step size fell below scipy's smallest step `10·ulp(t)` (scipy's "Required step
    /// size is less than spacing between numbers").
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

/// `Σ_j coef[j]·k[j]` for every component, in the summation order of OpenBLAS `dgemv_n` for
/// 4-row matrices on the reference stack (see the module docs).
///
/// The number of stages `S` is a constant, so the blocking below is resolved at compile time
/// and every component runs the same straight-line code (which the compiler turns into packed
/// operations across the `D` components: lane-wise the same IEEE operations, so the same bits
/// as one component at a time).
#[inline(always)]
fn combine<const D: usize, const S: usize>(
    k: &[[f64; D]; N_STAGES + 1],
    coef: &[f64; S],
) -> [f64; D] {
    let mut y = [0.0; D];
    let mut j = 0;
    while j + 4 <= S {
        for i in 0..D {
            let mut t = k[j + 1][i] * coef[j + 1];
            t = k[j][i].mul_add(coef[j], t);
            t = k[j + 2][i].mul_add(coef[j + 2], t);
            t = k[j + 3][i].mul_add(coef[j + 3], t);
            y[i] += t;
        }
        j += 4;
    }
    if (S - j) & 2 != 0 {
        for i in 0..D {
            y[i] += k[j][i].mul_add(coef[j], k[j + 1][i] * coef[j + 1]);
        }
        j += 2;
    }
    if (S - j) & 1 != 0 {
        for i in 0..D {
            y[i] += k[j][i] * coef[j];
        }
    }
    y
}

/// Row `s` of `A`, its first `s` entries, as an array of constant length.
const fn a_row<const S: usize>() -> [f64; S] {
    let mut row = [0.0; S];
    let mut j = 0;
    while j < S {
        row[j] = A[S][j];
        j += 1;
    }
    row
}

/// scipy's `norm`: `np.linalg.norm(x) / x.size ** 0.5`, with the dot product as a sequential
/// FMA chain (OpenBLAS `ddot` on short vectors).
#[inline(always)]
fn rms_norm<const D: usize>(x: &[f64; D]) -> f64 {
    let mut sum = 0.0;
    for v in x {
        sum = v.mul_add(*v, sum);
    }
    sum.sqrt() / (D as f64).sqrt()
}

/// `a.max(b)` for operands that are not NaN (one compare-select; `f64::max` must also handle
/// NaN). Equal to `f64::max` whenever neither is NaN and they are not zeros of opposite signs.
#[inline(always)]
fn max_not_nan(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// `a.min(b)` for operands that are not NaN, like [`max_not_nan`].
#[inline(always)]
fn min_not_nan(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// Whether the CPU has FMA (cached by the standard library after the first call).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_fma() -> bool {
    std::arch::is_x86_feature_detected!("fma")
}

/// The next representable number above `t` (`np.nextafter(t, inf)` for finite `t`).
#[inline(always)]
fn next_up(t: f64) -> f64 {
    if t == 0.0 {
        f64::from_bits(1)
    } else if t > 0.0 {
        f64::from_bits(t.to_bits() + 1)
    } else {
        f64::from_bits(t.to_bits() - 1)
    }
}

/// `x.is_finite()` as `x − x == 0` (the difference is NaN exactly for ±∞ and NaN): one
/// subtraction and one compare, where `is_finite` next to other tests on the same number tends
/// to compile into a long chain of integer bit tests.
#[inline(always)]
#[allow(clippy::eq_op)] // x − x is the point: 0 for finite x, NaN otherwise
fn finite(x: f64) -> bool {
    x - x == 0.0
}

/// Whether every component is finite; without early exit, so the test is branch-free (and
/// can be packed) instead of one branch per component.
#[inline(always)]
fn all_finite<const D: usize>(x: &[f64; D]) -> bool {
    x.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// The right-hand side as the integrator calls it.
pub(crate) trait Rhs<const D: usize> {
    /// `f(t, y)`.
    fn eval(&mut self, t: f64, y: &[f64; D]) -> [f64; D];

    /// `f(t, y)` for the last stage of a step attempt (the FSAL stage, at the attempt's
    /// solution); a model may note something about that state here.
    #[inline(always)]
    fn eval_end(&mut self, t: f64, y: &[f64; D]) -> [f64; D] {
        self.eval(t, y)
    }
}

/// A closure as a [`Rhs`].
pub(crate) struct Plain<F>(pub(crate) F);

impl<const D: usize, F: FnMut(f64, &[f64; D]) -> [f64; D]> Rhs<D> for Plain<F> {
    #[inline(always)]
    fn eval(&mut self, t: f64, y: &[f64; D]) -> [f64; D] {
        (self.0)(t, y)
    }
}

/// Embedded Dormand–Prince 5(4) integrator for a `D`-dimensional state, one scipy `solve_ivp`
/// call per [`integrate`](Self::integrate). Holds only its settings, the stage scratch
/// (`7 × D` numbers) and a few numbers [`crate::Helicopter::integrate`] carries from one call to
/// the next; it allocates nothing.
#[derive(Debug, Clone)]
pub struct DormandPrince<const D: usize> {
    settings: IntegratorSettings,
    k: [[f64; D]; N_STAGES + 1],
    /// The helicopter's state-only terms at the end state of its last call (see
    /// [`crate::helicopter::EndTerms`]); unused by the integrator itself.
    pub(crate) memo: crate::helicopter::EndTerms,
    /// The scaled error estimate of the latest step attempt. Stored, not kept in registers:
    /// writing it out as one array lets the compiler pack its computation across components.
    ratio: [f64; D],
    /// Scratch of `select_initial_step`, stored for the same reason.
    init: [[f64; D]; 5],
}

impl<const D: usize> Default for DormandPrince<D> {
    /// An integrator with [`IntegratorSettings::default`].
    fn default() -> Self {
        Self {
            settings: IntegratorSettings::default(),
            k: [[0.0; D]; N_STAGES + 1],
            memo: crate::helicopter::EndTerms::default(),
            ratio: [0.0; D],
            init: [[0.0; D]; 5],
        }
    }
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

    /// Integrates `y' = f(t, y)` from `t0` over `[t0, t0 + h]`, replacing `y` by the solution
    /// at `t0 + h` (computed as `t0 + h`, as scipy's `t_bound`).
    ///
    /// Equivalent to `solve_ivp(f, [t0, t0 + h], y, method='RK45', max_step, rtol, atol)
    /// .y[:, -1]`. For the original's plant step, pass `t0 = k·dt`, `h = dt` and a closure
    /// that holds the voltages fixed (see [`crate::Helicopter::integrate`]).
    ///
    /// On x86-64 CPUs with FMA the whole call, `f` included when it inlines, is compiled for
    /// FMA (each `mul_add` one instruction instead of a call into the software `fma`); the
    /// operations and their order are the same, and an FMA is exact-then-rounded either way, so
    /// the result is the same bits.
    ///
    /// # Errors
    /// See [`IntegratorError`]; `y` is left unchanged on error.
    pub fn integrate(
        &mut self,
        f: impl FnMut(f64, &[f64; D]) -> [f64; D],
        t0: f64,
        y: &mut [f64; D],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        #[cfg(target_arch = "x86_64")]
        if has_fma() {
            // SAFETY: the CPU has FMA (and so AVX).
            return unsafe { self.integrate_fma(Plain(f), None, t0, y, h) };
        }
        self.integrate_body(Plain(f), None, t0, y, h)
    }

    /// [`integrate_body`](Self::integrate_body) compiled for FMA.
    ///
    /// # Safety
    /// The CPU must support FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    pub(crate) unsafe fn integrate_fma(
        &mut self,
        f: impl Rhs<D>,
        f0: Option<[f64; D]>,
        t0: f64,
        y: &mut [f64; D],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        self.integrate_body(f, f0, t0, y, h)
    }

    /// [`integrate`](Self::integrate), optionally with `f0 = f(t0, y)` already known (it must
    /// be exactly what `f` returns there; it still counts in `nfev`, as in scipy).
    #[inline(always)]
    pub(crate) fn integrate_body(
        &mut self,
        mut f: impl Rhs<D>,
        f0: Option<[f64; D]>,
        t0: f64,
        y: &mut [f64; D],
        h: f64,
    ) -> Result<StepStats, IntegratorError> {
        let settings = self.settings;
        if !finite(t0) {
            return Err(IntegratorError::InvalidTime { t0 });
        }
        let t_bound = t0 + h;
        if !((h > 0.0) & finite(h) & finite(t_bound)) {
            return Err(IntegratorError::InvalidStepSize { t0, h });
        }
        if !all_finite(y) {
            return Err(IntegratorError::NonFiniteState {
                t: t0,
                what: "initial state",
            });
        }
        let limit = settings.max_internal_steps;
        // Every internal step is at most max_step long, so ceil(h / max_step) is a lower bound
        // on the steps needed: refuse at once rather than grind through them.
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
        let atol = settings.atol;
        let max_step = settings.max_step;

        let mut t = t0;
        let mut yc = *y;
        let mut fc = match f0 {
            Some(f0) => f0,
            None => f.eval(t0, &yc),
        };
        stats.nfev += 1;
        if !all_finite(&fc) {
            return Err(IntegratorError::NonFiniteState {
                t: t0,
                what: "derivative",
            });
        }
        let mut h_abs = select_initial_step(
            &mut f,
            t0,
            &yc,
            &fc,
            t_bound,
            max_step,
            rtol,
            atol,
            &mut stats,
            &mut self.init,
        )?;

        // OdeSolver.step loop: until t reaches t_bound.
        while t != t_bound {
            // RungeKutta._step_impl
            let min_step = 10.0 * (next_up(t) - t).abs();
            let mut h_try = if h_abs > max_step {
                max_step
            } else if h_abs < min_step {
                min_step
            } else {
                h_abs
            };
            let mut rejected = false;
            let (t_new, y_new) = loop {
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
                let mut t_new = t + h_try;
                if t_new - t_bound > 0.0 {
                    t_new = t_bound;
                }
                let step = t_new - t;
                h_try = step.abs();

                let y_new = self.rk_step(&mut f, t, &yc, &fc, step);
                stats.nfev += N_STAGES as u64;
                if !all_finite(&y_new) {
                    return Err(IntegratorError::NonFiniteState {
                        t: t_new,
                        what: "solution",
                    });
                }
                if !all_finite(&self.k[N_STAGES]) {
                    return Err(IntegratorError::NonFiniteState {
                        t: t_new,
                        what: "derivative",
                    });
                }
                let e = combine(&self.k, &E);
                for i in 0..D {
                    // Both finite (checked), so the NaN-free maximum is `max`.
                    let scale = atol + max_not_nan(yc[i].abs(), y_new[i].abs()) * rtol;
                    self.ratio[i] = (e[i] * step) / scale;
                }
                let error_norm = rms_norm(&self.ratio);
                if error_norm.is_nan() {
                    return Err(IntegratorError::NonFiniteState {
                        t: t_new,
                        what: "error estimate",
                    });
                }
                if error_norm < 1.0 {
                    // The grown step only matters if another step follows (t_new < t_bound,
                    // see the end of the outer loop); skipping the `powf` otherwise changes
                    // nothing observable.
                    if t_new - t_bound < 0.0 {
                        let mut factor = if error_norm == 0.0 {
                            MAX_FACTOR
                        } else {
                            MAX_FACTOR.min(SAFETY * error_norm.powf(ERROR_EXPONENT))
                        };
                        if rejected {
                            factor = factor.min(1.0);
                        }
                        h_try *= factor;
                    }
                    break (t_new, y_new);
                }
                h_try *= MIN_FACTOR.max(SAFETY * error_norm.powf(ERROR_EXPONENT));
                rejected = true;
                stats.rejected += 1;
            };
            stats.internal_steps += 1;
            t = t_new;
            yc = y_new;
            fc = self.k[N_STAGES];
            h_abs = h_try;
            if t - t_bound >= 0.0 {
                break;
            }
        }
        *y = yc;
        Ok(stats)
    }

    /// scipy `rk_step`: one Dormand–Prince step of size `h` from `(t, y)` with `f(t, y) = f0`.
    /// Fills the stages `K[0..=6]` (the last is `f(t + h, y_new)`) and returns `y_new`.
    #[inline(always)]
    fn rk_step(
        &mut self,
        f: &mut impl Rhs<D>,
        t: f64,
        y: &[f64; D],
        f0: &[f64; D],
        h: f64,
    ) -> [f64; D] {
        let k = &mut self.k;
        k[0] = *f0;
        // The five intermediate stages written out, so each combination has a constant number
        // of terms (no loop over `s`, no blocking decided at run time).
        k[1] = f.eval(t + C[1] * h, &stage_state(k, &a_row::<1>(), y, h));
        k[2] = f.eval(t + C[2] * h, &stage_state(k, &a_row::<2>(), y, h));
        k[3] = f.eval(t + C[3] * h, &stage_state(k, &a_row::<3>(), y, h));
        k[4] = f.eval(t + C[4] * h, &stage_state(k, &a_row::<4>(), y, h));
        k[5] = f.eval(t + C[5] * h, &stage_state(k, &a_row::<5>(), y, h));
        let b = combine(k, &B);
        let mut y_new = [0.0; D];
        for i in 0..D {
            y_new[i] = y[i] + h * b[i];
        }
        k[N_STAGES] = f.eval_end(t + h, &y_new);
        y_new
    }
}

/// The state of an intermediate stage, `y + (Σ_j a[j]·K[j])·h` as scipy's `y + dy` with
/// `dy = np.dot(K[:s].T, a[:s]) * h`.
#[inline(always)]
fn stage_state<const D: usize, const S: usize>(
    k: &[[f64; D]; N_STAGES + 1],
    a: &[f64; S],
    y: &[f64; D],
    h: f64,
) -> [f64; D] {
    let c = combine(k, a);
    let mut ys = [0.0; D];
    for i in 0..D {
        ys[i] = y[i] + c[i] * h;
    }
    ys
}

/// scipy `select_initial_step` (Hairer, Nørsett & Wanner, Sec. II.4) for the forward direction.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn select_initial_step<const D: usize>(
    f: &mut impl Rhs<D>,
    t0: f64,
    y0: &[f64; D],
    f0: &[f64; D],
    t_bound: f64,
    max_step: f64,
    rtol: f64,
    atol: f64,
    stats: &mut StepStats,
    scratch: &mut [[f64; D]; 5],
) -> Result<f64, IntegratorError> {
    let interval_length = (t_bound - t0).abs();
    if interval_length == 0.0 {
        return Ok(0.0);
    }
    // The arrays live in the integrator's scratch: stored, their computation is packed.
    let [scale, a, b, y1, c] = scratch;
    for i in 0..D {
        scale[i] = atol + y0[i].abs() * rtol;
        a[i] = y0[i] / scale[i];
        b[i] = f0[i] / scale[i];
    }
    let d0 = rms_norm(a);
    let d1 = rms_norm(b);
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    // Don't step past t_bound.
    // h0 and the interval are positive numbers: the NaN-free minimum is `min`.
    h0 = min_not_nan(h0, interval_length);
    for i in 0..D {
        y1[i] = y0[i] + h0 * f0[i];
    }
    let f1 = f.eval(t0 + h0, y1);
    stats.nfev += 1;
    if !all_finite(&f1) {
        return Err(IntegratorError::NonFiniteState {
            t: t0 + h0,
            what: "derivative",
        });
    }
    for i in 0..D {
        c[i] = (f1[i] - f0[i]) / scale[i];
    }
    let d2 = rms_norm(c) / h0;
    if d1 <= 1e-15 && d2 <= 1e-15 {
        let h1 = 1e-6_f64.max(h0 * 1e-3);
        return Ok((100.0 * h0).min(h1).min(interval_length).min(max_step));
    }
    // d1, d2 ≥ 0 are not NaN (finite f0, f1; an overflowing difference gives ∞, not NaN).
    let q = 0.01 / max_not_nan(d1, d2);
    // The step is min(100·h0, h1, interval, max_step) with h1 = q^(1/5). When q is clearly
    // above the fifth power of the other three's minimum m0, h1 > m0 whatever the rounding of
    // `powf` (< 1 ulp) and of m0⁵ (a few ulps, against a 0.1 % margin), so the result is m0 and
    // the `powf` can be skipped: the usual case for a 1 ms step (q ≈ 1e-8, m0⁵ ≤ 1e-15).
    // All positive, none NaN (max_step may be +∞).
    let m0 = min_not_nan(min_not_nan(100.0 * h0, interval_length), max_step);
    let m0_5 = m0 * m0 * m0 * m0 * m0;
    if (m0 >= 1e-60) & finite(m0) & finite(q) & (q >= 1.001 * m0_5) {
        return Ok(m0);
    }
    let h1 = q.powf(1.0 / (ERROR_ESTIMATOR_ORDER + 1.0));
    Ok((100.0 * h0).min(h1).min(interval_length).min(max_step))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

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
        let start = Instant::now();
        let err = dp.integrate(|_, y| [-y[0]], 0.0, &mut y, 1e6).unwrap_err();
        assert!(start.elapsed().as_millis() < 100);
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

    /// The FMA-compiled integration and the baseline one give the same bits.
    #[test]
    fn fma_and_baseline_paths_agree() {
        let rhs = |t: f64, y: &[f64; 4]| {
            [
                y[2],
                y[3],
                -y[0].sin() * (1.0 + 0.1 * t) + 0.3f64.mul_add(y[3], -0.2 * y[2]),
                y[1].cos() * y[2] - y[0].mul_add(y[1], 0.5),
            ]
        };
        let mut a = DormandPrince::<4>::default();
        let mut b = DormandPrince::<4>::default();
        let (mut ya, mut yb) = ([0.3, -0.2, 1.0, 0.5], [0.3, -0.2, 1.0, 0.5]);
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let sa = a.integrate(rhs, t, &mut ya, 1e-3).unwrap();
            let sb = b
                .integrate_body(Plain(rhs), None, t, &mut yb, 1e-3)
                .unwrap();
            assert_eq!(sa, sb);
            assert_eq!(ya.map(f64::to_bits), yb.map(f64::to_bits), "k = {k}");
        }
        // One long adaptive call (several steps, the step-growth path).
        let mut c = DormandPrince::<4>::new(settings(1e-8, 1e-10, f64::INFINITY)).unwrap();
        let (mut ya, mut yb) = ([0.3, -0.2, 1.0, 0.5], [0.3, -0.2, 1.0, 0.5]);
        let sa = c.integrate(rhs, 0.0, &mut ya, 5.0).unwrap();
        let sb = c
            .integrate_body(Plain(rhs), None, 0.0, &mut yb, 5.0)
            .unwrap();
        assert!(sa.internal_steps > 10, "{sa:?}");
        assert_eq!(sa, sb);
        assert_eq!(ya.map(f64::to_bits), yb.map(f64::to_bits));
    }

    /// The shortcut that skips `powf` in `select_initial_step` never changes the step: checked
    /// against scipy's formula over states, derivatives and intervals of many magnitudes.
    #[test]
    fn initial_step_shortcut_is_exact() {
        let mut s: u64 = 0x5851_f42d_4c95_7f2d;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let (rtol, atol) = (1e-6, 1e-9);
        let mut shortcut_taken = 0;
        for k in 0..200_000 {
            let mag = |r: u64| 10f64.powi((r % 24) as i32 - 12);
            let unit = |r: u64| (r >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let y0 = [0, 1].map(|_| unit(next()) * mag(next()));
            let slope = [0, 1].map(|_| unit(next()) * mag(next()));
            let (interval, max_step) = (mag(next()) * 10.0, [1e-3, f64::INFINITY][k % 2]);
            let f = |_: f64, y: &[f64; 2]| [slope[0] + y[1], slope[1] - 0.5 * y[0]];
            let f0 = f(0.0, &y0);
            let mut stats = StepStats::default();
            let got = select_initial_step(
                &mut Plain(f),
                0.0,
                &y0,
                &f0,
                interval,
                max_step,
                rtol,
                atol,
                &mut stats,
                &mut [[0.0; 2]; 5],
            )
            .unwrap();
            // scipy's formula, always through powf.
            let scale = [0, 1].map(|i| atol + y0[i].abs() * rtol);
            let d0 = rms_norm(&[0, 1].map(|i| y0[i] / scale[i]));
            let d1 = rms_norm(&[0, 1].map(|i| f0[i] / scale[i]));
            let h0 = if d0 < 1e-5 || d1 < 1e-5 {
                1e-6
            } else {
                0.01 * d0 / d1
            }
            .min(interval);
            let y1 = [0, 1].map(|i| y0[i] + h0 * f0[i]);
            let f1 = f(h0, &y1);
            let d2 = rms_norm(&[0, 1].map(|i| (f1[i] - f0[i]) / scale[i])) / h0;
            let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
                1e-6_f64.max(h0 * 1e-3)
            } else {
                (0.01 / d1.max(d2)).powf(1.0 / 5.0)
            };
            let want = (100.0 * h0).min(h1).min(interval).min(max_step);
            assert_eq!(got.to_bits(), want.to_bits(), "{y0:?} {slope:?} {interval}");
            shortcut_taken += usize::from(h1 > (100.0 * h0).min(interval).min(max_step));
        }
        assert!(shortcut_taken > 1000, "{shortcut_taken}");
    }

    #[test]
    fn finite_is_is_finite() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1e308,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ] {
            assert_eq!(finite(x), x.is_finite(), "{x}");
        }
    }

    #[test]
    fn combine_and_norm_orders() {
        let mut k = [[0.0; 4]; 7];
        for (j, row) in k.iter_mut().enumerate() {
            for (i, v) in row.iter_mut().enumerate() {
                *v = (j * 4 + i) as f64 + 0.5;
            }
        }
        // Exact small integers: any order gives the plain dot product.
        fn check<const S: usize>(k: &[[f64; 4]; 7]) {
            let coef: [f64; S] = std::array::from_fn(|j| (j + 1) as f64);
            let got = combine(k, &coef);
            for (i, g) in got.iter().enumerate() {
                let want: f64 = (0..S).map(|j| k[j][i] * coef[j]).sum();
                assert_eq!(*g, want, "S = {S}, i = {i}");
            }
        }
        check::<1>(&k);
        check::<2>(&k);
        check::<3>(&k);
        check::<4>(&k);
        check::<5>(&k);
        check::<6>(&k);
        check::<7>(&k);
        assert_eq!(a_row::<3>(), [A[3][0], A[3][1], A[3][2]]);
        assert_eq!(rms_norm(&[3.0, 4.0, 0.0, 0.0]), 2.5);
        assert_eq!(next_up(1.0), 1.0 + f64::EPSILON);
        assert_eq!(next_up(0.0), f64::from_bits(1));
        assert!(next_up(-1.0) > -1.0);
    }
}
