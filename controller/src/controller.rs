//! The sampled-data learning controller of docs/design.md §3: at each communication point it learns from
//! the last interval, then computes the control law, then stores what the next point needs.
//!
//! The API follows the FMI sampling rule of docs/design.md §3: [`LearningController::compute`] works
//! *tentatively* from the committed state (idempotent, nothing changes), and
//! [`LearningController::commit`] makes the last tentative result the committed state.

use dynamics::ControlAffine;
use nalgebra::{DMatrix, DVector};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use thiserror::Error;

use crate::actor::{actor_update, compensation};
use crate::backstepping::backstepping;
use crate::blf::{BlfControl, SingularAllocation};
use crate::config::{ConfigError, ControllerConfig};
use crate::critic::{critic_update, residual_cost};
use crate::network::Network;
use crate::rbf::rbf_basis;

/// A sample the controller cannot process; the committed state is left untouched.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControllerError {
    /// An input (state, reference or time) is NaN or infinite.
    #[error("input {name} = {value} is not finite")]
    NonFiniteInput {
        /// Name of the input as the FMU names it (`theta`, `dpsi_ref`, `time`, ...).
        name: String,
        /// The value.
        value: f64,
    },
    /// An input slice has the wrong length.
    #[error("input {input} has {got} entries, expected {expected}")]
    Dimension {
        /// Which argument (`x`, `xd`, `dxd`, `ddxd`).
        input: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The sample is not after the last committed sample (or the given interval is not
    /// positive and finite).
    #[error(
        "sample time t = {t} is not after the last committed sample t = {t_prev} (h = {h} must be > 0)"
    )]
    NonPositiveStep {
        /// Time of the new sample.
        t: f64,
        /// Time of the last committed sample.
        t_prev: f64,
        /// `t − t_prev`.
        h: f64,
    },
    /// The allocation solve failed.
    #[error("at t = {t}: {source}")]
    Allocation {
        /// Time of the sample.
        t: f64,
        /// The failure.
        source: SingularAllocation,
    },
    /// Finite inputs produced a non-finite output or learning state (extreme values).
    #[error("at t = {t}: {name} = {value} is not finite (inputs too extreme?)")]
    NonFiniteResult {
        /// Time of the sample.
        t: f64,
        /// Output or state name (`Vp`, `fhat_theta`, `phi`, `Wc`, ...).
        name: String,
        /// The value.
        value: f64,
    },
    /// [`LearningController::commit`] without a successful compute since the last commit,
    /// reset or discard.
    #[error("nothing to commit: no successful compute since the last commit, reset or discard")]
    NothingToCommit,
    /// A [`ControllerState`] given to [`LearningController::restore_state`] has other dimensions.
    #[error("controller state does not fit this controller: {0}")]
    StateShape(String),
}

/// What the controller outputs at a sample (docs/design.md §4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outputs {
    /// Voltages `u_k = clip(Gcᵀ·P⁻¹·rhs, ±u_max)` (length `m`), held until the next sample.
    pub u: DVector<f64>,
    /// Compensation `f̂_k` used in `u_k` (length `n`; 0 at the first sample and with learning
    /// off).
    pub fhat: DVector<f64>,
    /// Critic estimate `Ĵ = max(0, Wc·Hp)` of the learning update at this sample (0 at `k = 0`).
    pub j_hat: f64,
    /// TD residual `φ` of the learning update at this sample (0 at `k = 0`).
    pub phi: f64,
    /// `‖e‖` of the residual of the learning update at this sample (0 at `k = 0`).
    pub residual_norm: f64,
    /// Position error `z1 = x1 − xd` (length `n`).
    pub z1: DVector<f64>,
    /// Whether some `|z1_i| ≥ kb_i` (the barrier is reached; the BLF term is clipped there).
    pub barrier_reached: bool,
}

impl Outputs {
    fn zeros(n: usize, m: usize) -> Self {
        Self {
            u: DVector::zeros(m),
            fhat: DVector::zeros(n),
            j_hat: 0.0,
            phi: 0.0,
            residual_norm: 0.0,
            z1: DVector::zeros(n),
            barrier_reached: false,
        }
    }

    fn copy_from(&mut self, o: &Outputs) {
        self.u.copy_from(&o.u);
        self.fhat.copy_from(&o.fhat);
        self.j_hat = o.j_hat;
        self.phi = o.phi;
        self.residual_norm = o.residual_norm;
        self.z1.copy_from(&o.z1);
        self.barrier_reached = o.barrier_reached;
    }
}

/// A component at or beyond its barrier: `|z1_i| ≥ kb_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BarrierViolation {
    /// 0-based position index `i`.
    pub index: usize,
    /// `z1_i`.
    pub z1: f64,
    /// `kb_i`.
    pub kb: f64,
}

/// Everything the controller remembers between samples: what was stored at the last committed
/// sample `t_{k−1}` (docs/design.md §3 step 3) plus the learned weights. Saving and restoring it (with
/// the same model, configuration and network) reproduces the controller bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerState {
    /// Number of committed samples `k` (0: none yet, the next sample is the first).
    pub samples: u64,
    /// Time of the last committed sample (meaningless while `samples == 0`).
    pub t: f64,
    /// State `X_{k−1}` of the last committed sample (length `2n`).
    pub x: DVector<f64>,
    /// Model drift `Fc(X_{k−1})` (length `n`).
    pub fc: DVector<f64>,
    /// Model input matrix `Gc(X_{k−1})` (`n × m`).
    pub gc: DMatrix<f64>,
    /// Stored critic features `Hp` = `Hc(X_{k−1})` (all zeros until the first learning update).
    pub hp: DVector<f64>,
    /// Critic weights `Wc` (length `Nc`).
    pub wc: DVector<f64>,
    /// Actor weights `Wa` (`Na × n`).
    pub wa: DMatrix<f64>,
    /// Outputs of the last committed sample (`u_{k−1}` and `f̂_{k−1}` among them).
    pub outputs: Outputs,
}

impl ControllerState {
    fn initial(n: usize, m: usize, network: &Network) -> Self {
        Self {
            samples: 0,
            t: 0.0,
            x: DVector::zeros(2 * n),
            fc: DVector::zeros(n),
            gc: DMatrix::zeros(n, m),
            hp: DVector::zeros(network.nc()),
            wc: network.wc0.clone(),
            wa: network.wa0.clone(),
            outputs: Outputs::zeros(n, m),
        }
    }

    fn shape_mismatch(&self, other: &ControllerState) -> Option<String> {
        type Shape = (usize, usize);
        let pairs: [(&str, Shape, Shape); 9] = [
            ("x", self.x.shape(), other.x.shape()),
            ("fc", self.fc.shape(), other.fc.shape()),
            ("gc", self.gc.shape(), other.gc.shape()),
            ("hp", self.hp.shape(), other.hp.shape()),
            ("wc", self.wc.shape(), other.wc.shape()),
            ("wa", self.wa.shape(), other.wa.shape()),
            ("outputs.u", self.outputs.u.shape(), other.outputs.u.shape()),
            (
                "outputs.fhat",
                self.outputs.fhat.shape(),
                other.outputs.fhat.shape(),
            ),
            (
                "outputs.z1",
                self.outputs.z1.shape(),
                other.outputs.z1.shape(),
            ),
        ];
        pairs.iter().find(|(_, a, b)| a != b).map(|(name, a, b)| {
            format!("{name} has shape {}x{}, expected {}x{}", b.0, b.1, a.0, a.1)
        })
    }

    /// Copies `o` into `self` without allocating (shapes must agree).
    fn copy_from(&mut self, o: &ControllerState) {
        self.samples = o.samples;
        self.t = o.t;
        self.x.copy_from(&o.x);
        self.fc.copy_from(&o.fc);
        self.gc.copy_from(&o.gc);
        self.hp.copy_from(&o.hp);
        self.wc.copy_from(&o.wc);
        self.wa.copy_from(&o.wa);
        self.outputs.copy_from(&o.outputs);
    }
}

/// Preallocated per-sample buffers.
#[derive(Debug, Clone)]
struct Scratch {
    /// Residual `e` (length `n`).
    e: DVector<f64>,
    /// Actor features `Ha(X_k)` (length `Na`).
    ha: DVector<f64>,
    /// `z2` (length `n`).
    z2: DVector<f64>,
    /// `α̇` (length `n`).
    alpha_dot: DVector<f64>,
    /// Control-law workspace.
    law: BlfControl,
}

/// The learning controller of docs/design.md §3 for a control-affine model `M` with `n` positions and
/// `m` inputs (dimensions from the model). `M` is the controller's *belief* of the plant (e.g.
/// an environment's parameters times its mismatch factors), giving `Fc`, `Gc`.
///
/// All buffers are allocated in [`LearningController::new`]; [`compute`](Self::compute),
/// [`commit`](Self::commit), [`reset`](Self::reset) and [`restore_state`](Self::restore_state)
/// never allocate (except to format an error).
///
/// `Serialize`/`Deserialize` (when `M` is) carry the model, configuration, network, the
/// committed [`ControllerState`] and a pending tentative result, if any: a deserialized
/// controller is the clone of the one serialized, so [`commit`](Self::commit) works on it as on
/// the original (an FMU state taken between `fmi2GetReal` and `fmi2DoStep`). Saving only [`state`](Self::state) and restoring it with
/// [`restore_state`](Self::restore_state) is the allocation-free way.
#[derive(Debug, Clone)]
pub struct LearningController<M> {
    model: M,
    config: ControllerConfig,
    network: Network,
    n: usize,
    m: usize,
    /// Boxed, as is `tentative`: [`commit`](Self::commit) swaps two pointers instead of two
    /// structs of some 350 bytes.
    committed: Box<ControllerState>,
    tentative: Box<ControllerState>,
    tentative_valid: bool,
    scratch: Scratch,
}

impl<M: ControlAffine> LearningController<M> {
    /// A controller at `k = 0` with the network's initial weights. Checks the configuration
    /// against the model's dimensions ([`ControllerConfig::validate`]) and the network against
    /// the configuration: `critic_centers` `Nc×2n`, `actor_centers` `Na×2n`, `Wc0` `Nc`, `Wa0`
    /// `Na×n` with `Nc`, `Na` = `config.nc`, `config.na` (set those from the network when it
    /// comes from a file).
    pub fn new(model: M, config: ControllerConfig, network: Network) -> Result<Self, ConfigError> {
        let n = model.positions();
        let m = model.inputs();
        config.validate(n, m)?;
        network.check(n, config.nc, config.na)?;
        let committed = Box::new(ControllerState::initial(n, m, &network));
        let tentative = committed.clone();
        let scratch = Scratch {
            e: DVector::zeros(n),
            ha: DVector::zeros(config.na),
            z2: DVector::zeros(n),
            alpha_dot: DVector::zeros(n),
            law: BlfControl::new(n),
        };
        Ok(Self {
            model,
            config,
            network,
            n,
            m,
            committed,
            tentative,
            tentative_valid: false,
            scratch,
        })
    }

    /// Number of positions `n`.
    pub fn positions(&self) -> usize {
        self.n
    }

    /// Number of inputs `m`.
    pub fn inputs(&self) -> usize {
        self.m
    }

    /// The controller's model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The network (centres and *initial* weights).
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// The committed state (weights, stored sample).
    pub fn state(&self) -> &ControllerState {
        &self.committed
    }

    /// Number of committed samples `k`.
    pub fn samples(&self) -> u64 {
        self.committed.samples
    }

    /// Outputs of the last committed sample (all zeros before the first commit): what a
    /// sampled-data controller holds until the next sample.
    pub fn held_outputs(&self) -> &Outputs {
        &self.committed.outputs
    }

    /// Outputs of the pending tentative result, if a [`compute`](Self::compute) succeeded since
    /// the last commit, reset or discard.
    pub fn tentative_outputs(&self) -> Option<&Outputs> {
        self.tentative_valid.then_some(&self.tentative.outputs)
    }

    /// Drops a pending tentative result (the FMU does so on any `fmi2Set*`).
    pub fn discard(&mut self) {
        self.tentative_valid = false;
    }

    /// The first component with `|z1_i| ≥ kb_i` in `outputs`, if any (for a warning); `None` at
    /// once when `outputs.barrier_reached` (the sample's own result of that test) is false.
    pub fn barrier_violation(&self, outputs: &Outputs) -> Option<BarrierViolation> {
        if !outputs.barrier_reached {
            // The sample's own flag, the same test: no search in the common case.
            return None;
        }
        outputs
            .z1
            .iter()
            .zip(self.config.kb.iter())
            .enumerate()
            .find(|(_, (z, kb))| z.abs() >= **kb)
            .map(|(index, (&z1, &kb))| BarrierViolation { index, z1, kb })
    }

    /// Back to `k = 0` with the network's initial weights; drops any tentative result.
    pub fn reset(&mut self) {
        let c = &mut self.committed;
        c.samples = 0;
        c.t = 0.0;
        c.x.fill(0.0);
        c.fc.fill(0.0);
        c.gc.fill(0.0);
        c.hp.fill(0.0);
        c.wc.copy_from(&self.network.wc0);
        c.wa.copy_from(&self.network.wa0);
        let o = &mut c.outputs;
        o.u.fill(0.0);
        o.fhat.fill(0.0);
        o.j_hat = 0.0;
        o.phi = 0.0;
        o.residual_norm = 0.0;
        o.z1.fill(0.0);
        o.barrier_reached = false;
        self.tentative_valid = false;
    }

    /// Replaces the committed state by `state` (taken from [`state`](Self::state) of a
    /// controller with the same dimensions), without allocating; drops any tentative result.
    pub fn restore_state(&mut self, state: &ControllerState) -> Result<(), ControllerError> {
        if let Some(msg) = self.committed.shape_mismatch(state) {
            return Err(ControllerError::StateShape(msg));
        }
        self.committed.copy_from(state);
        self.tentative_valid = false;
        Ok(())
    }

    /// Makes `state` the pending tentative result (a deserialized controller's), checked for
    /// shape and finiteness as [`compute`](Self::compute) checks its own result.
    fn restore_tentative(&mut self, state: &ControllerState) -> Result<(), ControllerError> {
        if let Some(msg) = self.committed.shape_mismatch(state) {
            return Err(ControllerError::StateShape(format!(
                "tentative result: {msg}"
            )));
        }
        self.tentative.copy_from(state);
        if !result_is_finite(&self.tentative) {
            return Err(self.non_finite_result(state.t));
        }
        self.tentative_valid = true;
        Ok(())
    }

    /// Makes the last tentative result the committed state (a swap of the two boxed states:
    /// O(1), no allocation).
    pub fn commit(&mut self) -> Result<(), ControllerError> {
        if !self.tentative_valid {
            return Err(ControllerError::NothingToCommit);
        }
        std::mem::swap(&mut self.committed, &mut self.tentative);
        self.tentative_valid = false;
        Ok(())
    }

    /// Processes the sample `X_k = x` at time `t` with the reference `xd`, `ẋd = dxd`,
    /// `ẍd = ddxd` (docs/design.md §3), *tentatively*: the result is computed from the committed state
    /// into separate buffers and nothing committed changes, so calling it again (with the same
    /// or other inputs) recomputes from the committed state. [`commit`](Self::commit) accepts it.
    ///
    /// 1. Learn from the last interval, `h = t − t_{k−1}` (skipped at `k = 0`: `f̂_0 = 0`,
    ///    weights and `Hp` unchanged, `Ĵ = φ = ‖e‖ = 0`):
    ///    `e = (x2_k − x2_{k−1})/h − Fc(X_{k−1}) − Gc(X_{k−1})·u_{k−1} − f̂_{k−1}`, critic
    ///    ([`critic_update`] with `Hp` stored, `Hn = Hc(X_k)`, then `Hp ← Hn`), actor
    ///    ([`actor_update`] with `Ha = Ha(X_k)`), `f̂_k = clip(Waᵀ·Ha, ±fhat_max)` if learning
    ///    is on, else 0.
    /// 2. Control law at `X_k`: [`backstepping`], then
    ///    [`BlfControl::control`] with `Fc(X_k)`, `Gc(X_k)`, `f̂_k`.
    /// 3. Stores `X_k`, `u_k`, `Fc(X_k)`, `Gc(X_k)`, `f̂_k` (in the tentative state).
    ///
    /// `x` has length `2n` (positions first), the references length `n`. Errors (non-finite
    /// input, `h ≤ 0` at `k ≥ 1`, failed solve, non-finite result) leave no tentative result.
    pub fn compute(
        &mut self,
        t: f64,
        x: &[f64],
        xd: &[f64],
        dxd: &[f64],
        ddxd: &[f64],
    ) -> Result<&Outputs, ControllerError> {
        let h = t - self.committed.t;
        self.compute_with_interval(t, h, x, xd, dxd, ddxd)
    }

    /// [`compute`](Self::compute) with the learning interval `h` given by the caller instead of
    /// `t − t_{k−1}` (ignored at `k = 0`; must be `> 0` and finite otherwise).
    ///
    /// Use it when `h` is known exactly: `t_k − t_{k−1}` computed from two rounded times is off
    /// by a few ulps of `t` (e.g. `0.004 − 0.003 ≠ 0.001`), which changes the residual
    /// `(x2_k − x2_{k−1})/h` by about `1e-11` and so the learning. The original notebook divides
    /// by its exact `dt`; an FMU reproduces that by passing the sum of the communication step
    /// sizes since the last committed sample (exactly `communicationStepSize` for one step).
    #[allow(clippy::too_many_arguments)]
    pub fn compute_with_interval(
        &mut self,
        t: f64,
        h: f64,
        x: &[f64],
        xd: &[f64],
        dxd: &[f64],
        ddxd: &[f64],
    ) -> Result<&Outputs, ControllerError> {
        self.tentative_valid = false;
        self.check_inputs(t, x, xd, dxd, ddxd)?;
        #[cfg(target_arch = "x86_64")]
        let sampled = if crate::exp::has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA.
            unsafe { self.sample_avx2(t, h, x, xd, dxd, ddxd) }
        } else {
            self.sample(t, h, x, xd, dxd, ddxd)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let sampled = self.sample(t, h, x, xd, dxd, ddxd);
        sampled?;
        self.tentative_valid = true;
        Ok(&self.tentative.outputs)
    }

    /// [`sample`](Self::sample) compiled for AVX2 + FMA, so that the loops over the weights run
    /// four lanes wide. Rust never fuses `a·b + c` on its own and keeps the order of sums, so
    /// this is the same arithmetic, bit for bit, as the baseline build. Measured (callgrind,
    /// the helicopter's closed loop): about 8 400 → 5 000 instructions a controller step, 30 %
    /// of the in-process loop.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn sample_avx2(
        &mut self,
        t: f64,
        h: f64,
        x: &[f64],
        xd: &[f64],
        dxd: &[f64],
        ddxd: &[f64],
    ) -> Result<(), ControllerError> {
        self.sample(t, h, x, xd, dxd, ddxd)
    }

    /// Steps 1–3 of [`compute`](Self::compute) into the tentative state, inputs already
    /// checked. Always inlined, so that [`sample_avx2`](Self::sample_avx2) compiles it (and the
    /// building blocks it calls, also always inlined) for AVX2.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn sample(
        &mut self,
        t: f64,
        h: f64,
        x: &[f64],
        xd: &[f64],
        dxd: &[f64],
        ddxd: &[f64],
    ) -> Result<(), ControllerError> {
        let n = self.n;
        let cfg = &self.config;
        let net = &self.network;
        let c: &ControllerState = &self.committed;
        let s: &mut ControllerState = &mut self.tentative;
        let sc = &mut self.scratch;
        s.x.copy_from_slice(x);

        // 1. Learn from the last interval (not at the first point).
        if c.samples == 0 {
            s.wc.copy_from(&c.wc);
            s.wa.copy_from(&c.wa);
            s.hp.copy_from(&c.hp);
            s.outputs.fhat.fill(0.0);
            s.outputs.j_hat = 0.0;
            s.outputs.phi = 0.0;
            s.outputs.residual_norm = 0.0;
        } else {
            if !(h > 0.0 && h.is_finite()) {
                return Err(ControllerError::NonPositiveStep { t, t_prev: c.t, h });
            }
            // e = (x2_k − x2_{k−1})/h − Fc(X_{k−1}) − Gc(X_{k−1})·u_{k−1} − f̂_{k−1}
            // Column-major Gc: G_ij at gc[j·n + i].
            let (gc, u_prev) = (c.gc.as_slice(), c.outputs.u.as_slice());
            for (i, ei) in sc.e.as_mut_slice().iter_mut().enumerate() {
                let gu: f64 = u_prev
                    .iter()
                    .enumerate()
                    .map(|(j, uj)| gc[j * n + i] * uj)
                    .sum();
                let x2_dot_measured = (x[n + i] - c.x[n + i]) / h;
                *ei = x2_dot_measured - c.fc[i] - gu - c.outputs.fhat[i];
            }
            s.outputs.residual_norm = sc.e.norm();
            // Critic: Hn = Hc(X_k) goes straight into the new state's Hp.
            rbf_basis(x, &net.critic_centers, cfg.bc, &mut s.hp);
            let cost = residual_cost(&sc.e, &cfg.qe);
            let step = critic_update(
                &c.wc, &c.hp, &s.hp, cost, h, cfg.gamma, cfg.lc, cfg.wc_max, &mut s.wc,
            );
            s.outputs.j_hat = step.j_hat;
            s.outputs.phi = step.phi;
            // Actor at Ha(X_k), then the compensation.
            rbf_basis(x, &net.actor_centers, cfg.ba, &mut sc.ha);
            actor_update(
                &c.wa, &sc.ha, &sc.e, &cfg.qe, step.phi, cfg.la, cfg.kappa, cfg.sigma, h,
                cfg.wa_max, &mut s.wa,
            );
            if cfg.learning {
                compensation(&s.wa, &sc.ha, cfg.fhat_max, &mut s.outputs.fhat);
            } else {
                s.outputs.fhat.fill(0.0);
            }
        }

        // 2. Control law at X_k.
        self.model
            .drift_and_input_matrix(&s.x, &mut s.fc, &mut s.gc);
        backstepping(
            &x[..n],
            &x[n..],
            xd,
            dxd,
            ddxd,
            &cfg.k1,
            &mut s.outputs.z1,
            &mut sc.z2,
            &mut sc.alpha_dot,
        );
        sc.law
            .control(
                &s.outputs.z1,
                &sc.z2,
                &sc.alpha_dot,
                &s.fc,
                &s.outputs.fhat,
                &s.gc,
                &cfg.k2,
                &cfg.kb,
                cfg.omega,
                cfg.u_max,
                &mut s.outputs.u,
            )
            .map_err(|source| ControllerError::Allocation { t, source })?;
        s.outputs.barrier_reached = s
            .outputs
            .z1
            .iter()
            .zip(cfg.kb.iter())
            .any(|(z, kb)| z.abs() >= *kb);

        // 3. Store.
        s.t = t;
        s.samples = c.samples + 1;
        if !result_is_finite(s) {
            return Err(self.non_finite_result(t));
        }
        Ok(())
    }

    fn check_inputs(
        &self,
        t: f64,
        x: &[f64],
        xd: &[f64],
        dxd: &[f64],
        ddxd: &[f64],
    ) -> Result<(), ControllerError> {
        let n = self.n;
        for (input, v, len) in [
            ("x", x, 2 * n),
            ("xd", xd, n),
            ("dxd", dxd, n),
            ("ddxd", ddxd, n),
        ] {
            if v.len() != len {
                return Err(ControllerError::Dimension {
                    input,
                    expected: len,
                    got: v.len(),
                });
            }
        }
        if !t.is_finite() {
            return Err(ControllerError::NonFiniteInput {
                name: "time".into(),
                value: t,
            });
        }
        let bad = |v: &[f64]| v.iter().position(|a| !a.is_finite());
        if let Some(i) = bad(x) {
            return Err(ControllerError::NonFiniteInput {
                name: self.state_name(i),
                value: x[i],
            });
        }
        for (prefix, v) in [("", xd), ("d", dxd), ("dd", ddxd)] {
            if let Some(i) = bad(v) {
                return Err(ControllerError::NonFiniteInput {
                    name: format!("{prefix}{}_ref", self.state_name(i)),
                    value: v[i],
                });
            }
        }
        Ok(())
    }

    fn state_name(&self, i: usize) -> String {
        self.model
            .state_names()
            .into_iter()
            .nth(i)
            .unwrap_or_else(|| format!("x[{}]", i + 1))
    }

    /// The error for a tentative result that [`result_is_finite`] rejected: names the first
    /// non-finite output or weight.
    #[cold]
    fn non_finite_result(&self, t: f64) -> ControllerError {
        let s = &self.tentative;
        let o = &s.outputs;
        let err = |name: String, value: f64| ControllerError::NonFiniteResult { t, name, value };
        if let Some(j) = o.u.iter().position(|v| !v.is_finite()) {
            let name = self
                .model
                .input_names()
                .into_iter()
                .nth(j)
                .unwrap_or_else(|| format!("u[{}]", j + 1));
            return err(name, o.u[j]);
        }
        if let Some(i) = o.fhat.iter().position(|v| !v.is_finite()) {
            return err(format!("fhat_{}", self.state_name(i)), o.fhat[i]);
        }
        for (name, value) in [
            ("J_hat", o.j_hat),
            ("phi", o.phi),
            ("residual_norm", o.residual_norm),
        ] {
            if !value.is_finite() {
                return err(name.into(), value);
            }
        }
        if let Some(v) = s.wc.iter().find(|v| !v.is_finite()) {
            return err("Wc".into(), *v);
        }
        let v = s.wa.iter().find(|v| !v.is_finite());
        err("Wa".into(), v.copied().unwrap_or(f64::NAN))
    }
}

/// Whether a tentative result is usable: outputs, `Ĵ`, `φ`, `‖e‖` and the weights finite.
#[inline(always)]
fn result_is_finite(s: &ControllerState) -> bool {
    // Without early exit, so the test over the weights vectorises.
    let finite = |v: &[f64]| v.iter().fold(true, |ok, x| ok & x.is_finite());
    let o = &s.outputs;
    finite(o.u.as_slice())
        && finite(o.fhat.as_slice())
        && o.j_hat.is_finite()
        && o.phi.is_finite()
        && o.residual_norm.is_finite()
        && finite(s.wc.as_slice())
        && finite(s.wa.as_slice())
}

#[derive(Serialize)]
struct SnapshotRef<'a, M> {
    model: &'a M,
    config: &'a ControllerConfig,
    network: &'a Network,
    state: &'a ControllerState,
    /// The pending tentative result, `None` when there is none.
    tentative: Option<&'a ControllerState>,
}

#[derive(Deserialize)]
struct Snapshot<M> {
    model: M,
    config: ControllerConfig,
    network: Network,
    state: ControllerState,
    /// Absent in a snapshot written before it was saved (JSON): no tentative result.
    #[serde(default)]
    tentative: Option<ControllerState>,
}

impl<M: ControlAffine + Serialize> Serialize for LearningController<M> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        SnapshotRef {
            model: &self.model,
            config: &self.config,
            network: &self.network,
            state: &self.committed,
            tentative: self.tentative_valid.then_some(&*self.tentative),
        }
        .serialize(serializer)
    }
}

impl<'de, M: ControlAffine + Deserialize<'de>> Deserialize<'de> for LearningController<M> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let snap = Snapshot::<M>::deserialize(deserializer)?;
        let mut c = LearningController::new(snap.model, snap.config, snap.network)
            .map_err(D::Error::custom)?;
        c.restore_state(&snap.state).map_err(D::Error::custom)?;
        if let Some(tentative) = &snap.tentative {
            c.restore_tentative(tentative).map_err(D::Error::custom)?;
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` unit masses with damping: `F(x) = −c·x2`, `G = I` (n×n) plus a constant extra
    /// column when `m > n`.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Masses {
        n: usize,
        m: usize,
        c: f64,
    }

    impl ControlAffine for Masses {
        fn positions(&self) -> usize {
            self.n
        }
        fn inputs(&self) -> usize {
            self.m
        }
        fn state_names(&self) -> Vec<String> {
            let pos = (0..self.n).map(|i| format!("q{i}"));
            let vel = (0..self.n).map(|i| format!("dq{i}"));
            pos.chain(vel).collect()
        }
        fn input_names(&self) -> Vec<String> {
            (0..self.m).map(|j| format!("u{j}")).collect()
        }
        fn drift(&self, x: &DVector<f64>, f: &mut DVector<f64>) {
            for i in 0..self.n {
                f[i] = -self.c * x[self.n + i];
            }
        }
        fn input_matrix(&self, _x: &DVector<f64>, g: &mut DMatrix<f64>) {
            g.fill(0.0);
            for i in 0..self.n {
                g[(i, i)] = 1.0;
            }
            for j in self.n..self.m {
                g[(0, j)] = 0.5;
            }
        }
    }

    fn config(n: usize, nc: usize, na: usize) -> ControllerConfig {
        ControllerConfig {
            k1: DVector::from_element(n, 2.0),
            k2: DVector::from_element(n, 1.0),
            kb: DVector::from_element(n, 1.0),
            qe: DVector::from_element(n, 1.0),
            nc,
            na,
            critic_bounds: vec![[-1.0, 1.0]; 2 * n],
            actor_bounds: vec![[-1.0, 1.0]; 2 * n],
            ..ControllerConfig::default()
        }
    }

    fn controller(n: usize, m: usize) -> LearningController<Masses> {
        let cfg = config(n, 5, 7);
        let net = Network::random(3, 5, 7, &cfg.critic_bounds, &cfg.actor_bounds, n).unwrap();
        LearningController::new(Masses { n, m, c: 0.3 }, cfg, net).unwrap()
    }

    fn sample(k: usize, n: usize) -> (f64, Vec<f64>, Vec<f64>) {
        let t = k as f64 * 0.01;
        let x = (0..2 * n)
            .map(|i| 0.1 * ((i + 1) as f64 * t + i as f64).sin())
            .collect();
        let xd = (0..n).map(|i| 0.2 * (t + i as f64).cos()).collect();
        (t, x, xd)
    }

    fn step(c: &mut LearningController<Masses>, k: usize) -> Outputs {
        let n = c.positions();
        let (t, x, xd) = sample(k, n);
        let zeros = vec![0.0; n];
        let out = c.compute(t, &x, &xd, &zeros, &zeros).unwrap().clone();
        c.commit().unwrap();
        out
    }

    #[test]
    fn first_point_does_not_learn() {
        let mut c = controller(2, 2);
        assert_eq!(c.held_outputs().u.as_slice(), &[0.0, 0.0]);
        let x = [0.1, -0.2, 0.3, 0.4];
        let out = c
            .compute(5.0, &x, &[0.0, 0.1], &[0.5, 0.0], &[0.0, -1.0])
            .unwrap()
            .clone();
        assert_eq!(out.fhat.as_slice(), &[0.0, 0.0]);
        assert_eq!((out.j_hat, out.phi, out.residual_norm), (0.0, 0.0, 0.0));
        assert_eq!(out.z1.as_slice(), &[0.1, -0.30000000000000004]);
        // Nothing committed yet; the tentative result is the one returned.
        assert_eq!(c.samples(), 0);
        assert_eq!(c.held_outputs().u.as_slice(), &[0.0, 0.0]);
        assert_eq!(c.tentative_outputs(), Some(&out));
        c.commit().unwrap();
        assert_eq!(c.samples(), 1);
        assert_eq!(c.held_outputs(), &out);
        let s = c.state();
        assert_eq!(s.wc, c.network().wc0);
        assert_eq!(s.wa, c.network().wa0);
        assert!(s.hp.iter().all(|&h| h == 0.0));
        assert_eq!(s.t, 5.0);
        assert_eq!(s.x.as_slice(), &x);

        // The voltages by hand: G = I, F = −0.3·x2, f̂ = 0, K1 = 2·I, K2 = I, kb = 1, ω = 0.01.
        let mut u = [0.0; 2];
        let (xd, dxd, ddxd) = ([0.0, 0.1], [0.5, 0.0], [0.0, -1.0]);
        for i in 0..2 {
            let z1 = x[i] - xd[i];
            let z2 = x[2 + i] - (-2.0 * z1 + dxd[i]);
            let ad = -2.0 * (x[2 + i] - dxd[i]) + ddxd[i];
            let blf = z1 / (1.0 - z1 * z1);
            let rhs = -blf - z2 - (-0.3 * x[2 + i]) + ad;
            u[i] = rhs / 1.01;
        }
        assert!((out.u[0] - u[0]).abs() < 1e-15 && (out.u[1] - u[1]).abs() < 1e-15);
    }

    #[test]
    fn second_point_learns_by_hand() {
        // n = m = 1, one critic node at X_1 (Hc(X_1) = 1), one actor node at X_1 (Ha = 1).
        let x0 = [0.0, 0.0];
        let x1 = [0.01, 0.2];
        let h = 0.01;
        let mut cfg = config(1, 1, 1);
        cfg.lc = 2.0;
        cfg.la = 3.0;
        let net = Network {
            critic_centers: DMatrix::from_row_slice(1, 2, &x1),
            actor_centers: DMatrix::from_row_slice(1, 2, &x1),
            wc0: DVector::from_vec(vec![0.5]),
            wa0: DMatrix::from_row_slice(1, 1, &[0.25]),
        };
        let model = Masses { n: 1, m: 1, c: 0.0 };
        let mut c = LearningController::new(model, cfg.clone(), net).unwrap();
        let u0 = c.compute(0.0, &x0, &[0.0], &[0.0], &[0.0]).unwrap().u[0];
        c.commit().unwrap();
        let out = c.compute(h, &x1, &[0.0], &[0.0], &[0.0]).unwrap().clone();
        // e = (0.2 − 0)/h − F(=0) − G·u0 − f̂0(=0)
        let e = 0.2 / h - u0;
        assert_eq!(out.residual_norm, e.abs());
        // Critic: Hp = 0 → J = 0, Jn = 0.5·1, φ = e²h + γ·0.5, weights unchanged.
        let phi = e * e * h + cfg.gamma * 0.5;
        assert_eq!(out.phi, phi);
        assert_eq!(out.j_hat, 0.0);
        c.commit().unwrap();
        assert_eq!(c.state().wc[0], 0.5);
        assert_eq!(c.state().hp[0], 1.0);
        // Actor: Wa ← Wa + [la·(1 + tanh(−φ))·1·2e − σ·Wa]·h, then f̂ = Wa·1 (clipped).
        let gate = 1.0 + (-phi).tanh();
        let wa = (0.25 + (3.0 * gate * (2.0 * e) - 0.01 * 0.25) * h).clamp(-100.0, 100.0);
        assert!((c.state().wa[(0, 0)] - wa).abs() < 1e-14);
        assert!((out.fhat[0] - wa.clamp(-20.0, 20.0)).abs() < 1e-14);
    }

    #[test]
    fn compute_is_tentative_and_idempotent() {
        let mut c = controller(2, 3);
        for k in 0..5 {
            step(&mut c, k);
        }
        let before = c.state().clone();
        let (t, x, xd) = sample(5, 2);
        let z = [0.0; 2];
        let a = c.compute(t, &x, &xd, &z, &z).unwrap().clone();
        let a2 = c.compute(t, &x, &xd, &z, &z).unwrap().clone();
        assert_eq!(a, a2);
        let mut x_other = x.clone();
        x_other[3] += 0.01;
        let b = c.compute(t, &x_other, &xd, &z, &z).unwrap().clone();
        assert_ne!(a, b);
        assert_eq!(c.state(), &before);
        // The last tentative result is the one committed.
        let a3 = c.compute(t, &x, &xd, &z, &z).unwrap().clone();
        assert_eq!(a3, a);
        c.commit().unwrap();
        assert_eq!(c.held_outputs(), &a);
        assert!(matches!(c.commit(), Err(ControllerError::NothingToCommit)));
        c.compute(t + 0.01, &x, &xd, &z, &z).unwrap();
        c.discard();
        assert!(c.tentative_outputs().is_none());
        assert!(matches!(c.commit(), Err(ControllerError::NothingToCommit)));
    }

    #[test]
    fn bad_samples_are_errors_and_leave_state_untouched() {
        let mut c = controller(2, 2);
        step(&mut c, 0);
        step(&mut c, 1);
        let before = c.state().clone();
        let (t, x, xd) = sample(2, 2);
        let z = [0.0; 2];
        let e = c.compute(0.01, &x, &xd, &z, &z).unwrap_err();
        assert!(matches!(e, ControllerError::NonPositiveStep { .. }), "{e}");
        let mut bad = x.clone();
        bad[3] = f64::NAN;
        let e = c.compute(t, &bad, &xd, &z, &z).unwrap_err();
        assert_eq!(e.to_string(), "input dq1 = NaN is not finite");
        let e = c
            .compute(t, &x, &xd, &[0.0, f64::INFINITY], &z)
            .unwrap_err();
        assert_eq!(e.to_string(), "input dq1_ref = inf is not finite");
        let e = c.compute(f64::NAN, &x, &xd, &z, &z).unwrap_err();
        assert_eq!(e.to_string(), "input time = NaN is not finite");
        let e = c.compute(t, &x[..3], &xd, &z, &z).unwrap_err();
        assert_eq!(e.to_string(), "input x has 3 entries, expected 4");
        assert!(c.tentative_outputs().is_none());
        assert_eq!(c.state(), &before);
        // Extreme but finite: an error or finite outputs, never NaN.
        let huge = [1e300, -1e300, 1e300, 1e300];
        match c.compute(t, &huge, &xd, &z, &z) {
            Ok(o) => assert!(o.u.iter().all(|u| u.is_finite())),
            Err(e) => assert!(matches!(e, ControllerError::NonFiniteResult { .. }), "{e}"),
        }
        assert_eq!(c.state(), &before);
    }

    #[test]
    fn barrier_is_reported() {
        let mut c = controller(2, 2);
        let out = c
            .compute(
                0.0,
                &[0.5, -1.0, 0.0, 0.0],
                &[0.0, 0.0],
                &[0.0; 2],
                &[0.0; 2],
            )
            .unwrap()
            .clone();
        assert!(out.barrier_reached);
        let v = c.barrier_violation(&out).unwrap();
        assert_eq!((v.index, v.z1, v.kb), (1, -1.0, 1.0));
        assert!(out.u.iter().all(|u| u.is_finite()));
        let out = c
            .compute(
                0.0,
                &[0.5, -0.9, 0.0, 0.0],
                &[0.0, 0.0],
                &[0.0; 2],
                &[0.0; 2],
            )
            .unwrap()
            .clone();
        assert!(!out.barrier_reached);
        assert!(c.barrier_violation(&out).is_none());
    }

    #[test]
    fn learning_off_still_trains_but_does_not_compensate() {
        let mut on = controller(2, 2);
        let mut cfg = on.config().clone();
        cfg.learning = false;
        let mut off =
            LearningController::new(on.model().clone(), cfg, on.network().clone()).unwrap();
        for k in 0..4 {
            let a = step(&mut on, k);
            let b = step(&mut off, k);
            assert_eq!(b.fhat.as_slice(), &[0.0, 0.0]);
            if k <= 1 {
                // f̂_0 = 0 in both: the first learning step is the same.
                assert_eq!(a.phi, b.phi);
            }
            if k >= 2 {
                assert_ne!(a.fhat.as_slice(), &[0.0, 0.0]);
            }
        }
        assert_ne!(off.state().wa, off.network().wa0);
    }

    #[test]
    fn reset_returns_to_the_first_point() {
        let mut c = controller(3, 3);
        let fresh: Vec<_> = (0..4).map(|k| step(&mut c, k)).collect();
        c.reset();
        assert_eq!(c.samples(), 0);
        assert_eq!(c.state().wc, c.network().wc0);
        let again: Vec<_> = (0..4).map(|k| step(&mut c, k)).collect();
        assert_eq!(fresh, again);
    }

    #[test]
    fn state_restores_bit_exactly() {
        let mut c = controller(2, 2);
        for k in 0..10 {
            step(&mut c, k);
        }
        let saved = c.state().clone();
        let json = serde_json::to_string(&saved).unwrap();
        let whole = serde_json::to_string(&c).unwrap();
        let first: Vec<_> = (10..20).map(|k| step(&mut c, k)).collect();

        c.restore_state(&serde_json::from_str(&json).unwrap())
            .unwrap();
        assert_eq!(c.state(), &saved);
        let second: Vec<_> = (10..20).map(|k| step(&mut c, k)).collect();
        assert_eq!(first, second);

        let mut d: LearningController<Masses> = serde_json::from_str(&whole).unwrap();
        let third: Vec<_> = (10..20).map(|k| step(&mut d, k)).collect();
        assert_eq!(first, third);

        let other = controller(3, 3);
        assert!(matches!(
            c.restore_state(other.state()),
            Err(ControllerError::StateShape(_))
        ));
    }

    #[test]
    fn network_must_fit_the_configuration() {
        let cfg = config(2, 5, 7);
        let net = Network::random(3, 5, 6, &cfg.critic_bounds, &cfg.actor_bounds, 2).unwrap();
        let e = LearningController::new(Masses { n: 2, m: 2, c: 0.0 }, cfg, net).unwrap_err();
        assert_eq!(
            e.to_string(),
            "network key `actor_centers` has shape 6x4, expected 7x4"
        );
    }
}
