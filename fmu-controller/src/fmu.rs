//! `LearningController` as an FMI 2.0 co-simulation FMU (docs/design.md §4.2): the variable table and the
//! FMI sampling rule of docs/design.md §3 around [`LearningController`].
//!
//! Sampling rule: a *new sample* is pending when any input was set since the last `fmi2DoStep`
//! (or the controller has never committed). `fmi2GetReal` then returns the result computed
//! tentatively from the committed state and the current inputs (idempotent); with no new
//! sample it returns the held outputs of the last sample. Any `fmi2Set*` discards the tentative
//! result; `fmi2DoStep` commits it (computing it first if needed). Without a new sample a step
//! just holds the voltages, and the next learning update spans the whole time since the last
//! committed sample.

use crate::config::ControllerConfig;
use crate::controller::{LearningController, Outputs};
use crate::mismatch::{MismatchFactors, controller_model};
use crate::network::Network;
use dynamics::reference::{Reference, SinusoidalReference};
use dynamics::{Helicopter, HelicopterParams};
use fmi2::model_description::DefaultExperiment;
use fmi2::slave::{Context, Model, ModelError, ModelInfo, Variable};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Names of the measured-state inputs, in state order.
const STATE_INPUTS: [&str; 4] = ["theta", "psi", "dtheta", "dpsi"];
/// Names of the external-reference inputs: positions, velocities, accelerations.
const REFERENCE_INPUTS: [&str; 6] = [
    "theta_ref",
    "psi_ref",
    "dtheta_ref",
    "dpsi_ref",
    "ddtheta_ref",
    "ddpsi_ref",
];

/// `reference` = 1: the internal sinusoidal generator.
pub const REFERENCE_INTERNAL: i32 = 1;
/// `reference` = 2: the `*_ref` inputs.
pub const REFERENCE_EXTERNAL: i32 = 2;

/// The controller FMU's whole state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ControllerFmu {
    /// Constants of docs/design.md §3 (`learning`, gains, network sizes and centre bounds among them).
    config: ControllerConfig,
    /// `Nc`, `Na` as set (validated at initialization).
    nc: i32,
    na: i32,
    /// `seed` of the default random network.
    seed: i32,
    /// `network_file` (empty: random network from `seed`).
    network_file: String,
    /// The controller's belief of the plant parameters (`model.*`).
    model_params: HelicopterParams,
    /// `mismatch.*` factors applied to `model_params`.
    mismatch: MismatchFactors,
    /// `reference`: 1 internal, 2 external.
    reference: i32,
    /// `ref.theta_amp`, `ref.psi_amp`, `ref.omega`.
    ref_theta_amp: f64,
    ref_psi_amp: f64,
    ref_omega: f64,
    /// Measured state inputs `[theta, psi, dtheta, dpsi]`.
    x: [f64; 4],
    /// External reference inputs (see [`REFERENCE_INPUTS`]).
    ext_ref: [f64; 6],
    /// The FMU's `resources/` folder (for a relative `network_file`).
    resources: Option<PathBuf>,
    /// The controller, built from the parameters when first needed.
    controller: Option<LearningController<Helicopter>>,
    /// The internal reference generator, built from `ref.*` when first needed (it holds a
    /// `Vec`: building it per sample would allocate on every step).
    #[serde(skip)]
    generator: Option<SinusoidalReference>,
    /// Inputs were set since the last step (or nothing was committed yet).
    new_sample: bool,
    /// Time since the last committed sample, as the sum of the communication step sizes since
    /// then: the learning interval `h` of the next sample. (`t_k − t_{k−1}` from two rounded
    /// times is off by ulps, e.g. `0.004 − 0.003 ≠ 0.001`, and the residual divides by it.)
    interval: f64,
    /// The outputs the getters read (tentative or held).
    visible: Visible,
    /// The reference at the visible sample.
    reference_used: [f64; 2],
    /// The barrier warning was logged for the current violation episode.
    barrier_warned: bool,
}

/// Outputs as the getters see them.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Visible {
    u: [f64; 2],
    fhat: [f64; 2],
    j_hat: f64,
    phi: f64,
    residual_norm: f64,
    valid: bool,
}

impl Visible {
    fn from(o: &Outputs) -> Self {
        // Two length tests on the helicopter's two inputs and positions instead of four
        // bounds checks; anything else indexes (and panics below two, as ever).
        let (u, fhat) = match (o.u.as_slice(), o.fhat.as_slice()) {
            (&[u0, u1], &[f0, f1]) => ([u0, u1], [f0, f1]),
            _ => ([o.u[0], o.u[1]], [o.fhat[0], o.fhat[1]]),
        };
        Visible {
            u,
            fhat,
            j_hat: o.j_hat,
            phi: o.phi,
            residual_norm: o.residual_norm,
            valid: true,
        }
    }
}

impl ControllerFmu {
    /// An input changed: a new sample is pending and any tentative result is stale.
    ///
    /// The controller's own tentative result is not dropped here (every input setter runs
    /// this, several times per step): with `visible.valid` false nothing reads it, and the
    /// next [`compute_pending`](Self::compute_pending), which `fmi2DoStep` runs before it
    /// commits, replaces it.
    #[inline]
    fn input_changed(&mut self) {
        self.new_sample = true;
        self.visible.valid = false;
    }

    /// A parameter changed (only possible before initialization ends): rebuild the controller.
    fn parameter_changed(&mut self) {
        self.controller = None;
        self.generator = None;
        self.input_changed();
    }

    fn network(&self) -> Result<Network, ModelError> {
        if self.network_file.is_empty() {
            let seed = u64::try_from(self.seed)
                .map_err(|_| ModelError::error(format!("seed = {} must be >= 0", self.seed)))?;
            return Network::random(
                seed,
                self.config.nc,
                self.config.na,
                &self.config.critic_bounds,
                &self.config.actor_bounds,
                2,
            )
            .map_err(|e| ModelError::error(format!("random network (seed = {seed}): {e}")));
        }
        let given = Path::new(&self.network_file);
        let path = match (&self.resources, given.is_absolute()) {
            (Some(res), false) => res.join(given),
            _ => given.to_path_buf(),
        };
        let net = Network::from_json_file(&path).map_err(|e| {
            ModelError::error(format!(
                "network_file = {:?} (resolved to {}): {e}",
                self.network_file,
                path.display()
            ))
        })?;
        for (name, want, got) in [("Nc", self.nc, net.nc()), ("Na", self.na, net.na())] {
            if usize::try_from(want).ok() != Some(got) {
                return Err(ModelError::error(format!(
                    "{name} = {want} does not match network_file = {:?}, which has {got} nodes",
                    self.network_file
                )));
            }
        }
        Ok(net)
    }

    /// The controller, built from the parameters on first use (every step after the first
    /// takes the inlined fast path; the build is out of line).
    #[inline]
    fn ensure_controller(&mut self) -> Result<&mut LearningController<Helicopter>, ModelError> {
        if self.controller.is_none() {
            self.build_controller()?;
        }
        Ok(self.controller.as_mut().expect("built above"))
    }

    /// Validate the parameters and build the controller (and its network).
    #[cold]
    #[inline(never)]
    fn build_controller(&mut self) -> Result<(), ModelError> {
        let (config, model) = self.validated_parameters()?;
        self.config = config;
        let network = self.network()?;
        let c = LearningController::new(model, self.config.clone(), network)
            .map_err(|e| ModelError::error(e.to_string()))?;
        self.controller = Some(c);
        Ok(())
    }

    /// The parameter checks of initialization, without the network: the configuration with
    /// `Nc`, `Na` applied and the controller's model of the plant.
    fn validated_parameters(&self) -> Result<(ControllerConfig, Helicopter), ModelError> {
        let err = |e: &dyn std::fmt::Display| ModelError::error(e.to_string());
        let mut config = self.config.clone();
        config.nc = ControllerConfig::count_from_int("Nc", self.nc.into()).map_err(|e| err(&e))?;
        config.na = ControllerConfig::count_from_int("Na", self.na.into()).map_err(|e| err(&e))?;
        if ![REFERENCE_INTERNAL, REFERENCE_EXTERNAL].contains(&self.reference) {
            return Err(ModelError::error(format!(
                "reference = {} must be 1 (internal generator) or 2 (external inputs)",
                self.reference
            )));
        }
        for (name, v) in [
            ("ref.theta_amp", self.ref_theta_amp),
            ("ref.psi_amp", self.ref_psi_amp),
            ("ref.omega", self.ref_omega),
        ] {
            if !v.is_finite() {
                return Err(ModelError::error(format!("{name} = {v} is not finite")));
            }
        }
        let model = controller_model(&self.model_params, &self.mismatch).map_err(|e| err(&e))?;
        config.validate(2, 2).map_err(|e| err(&e))?;
        Ok((config, model))
    }

    /// The reference `(xd, ẋd, ẍd)` at `t`, written into the three arrays.
    #[inline]
    fn reference_at(&mut self, t: f64, xd: &mut [f64; 2], dxd: &mut [f64; 2], ddxd: &mut [f64; 2]) {
        if self.reference == REFERENCE_EXTERNAL {
            let r = self.ext_ref;
            (*xd, *dxd, *ddxd) = ([r[0], r[1]], [r[2], r[3]], [r[4], r[5]]);
            return;
        }
        let (amp_theta, amp_psi, omega) = (self.ref_theta_amp, self.ref_psi_amp, self.ref_omega);
        let generator = self
            .generator
            .get_or_insert_with(|| SinusoidalReference::helicopter(amp_theta, amp_psi, omega));
        generator.sample(t, xd, dxd, ddxd);
    }

    /// Compute the tentative result for the pending sample at `t` (if not already valid).
    /// The test is inlined: `fmi2DoStep` usually finds the result `fmi2GetReal` computed.
    #[inline]
    fn compute_pending(&mut self, t: f64) -> Result<(), ModelError> {
        if self.visible.valid {
            return Ok(());
        }
        self.compute_sample(t)
    }

    /// The work of [`compute_pending`](Self::compute_pending) (out of line, once per sample).
    #[inline(never)]
    fn compute_sample(&mut self, t: f64) -> Result<(), ModelError> {
        let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        self.reference_at(t, &mut xd, &mut dxd, &mut ddxd);
        let h = self.interval;
        if self.controller.is_none() {
            self.build_controller()?;
        }
        // Fields borrowed one by one (not through `ensure_controller`): the state inputs are
        // read in place instead of copied first.
        let c = self.controller.as_mut().expect("built above");
        let o = c
            .compute_with_interval(t, h, &self.x, &xd, &dxd, &ddxd)
            .map_err(|e| ModelError::error(format!("at t = {t}: {e}")))?;
        self.visible = Visible::from(o);
        self.reference_used = xd;
        Ok(())
    }

    fn warn_barrier(&mut self, ctx: &Context) {
        let Some(c) = &self.controller else { return };
        match c.barrier_violation(c.held_outputs()) {
            Some(v) if !self.barrier_warned => {
                self.barrier_warned = true;
                ctx.warning(&format!(
                    "t = {}: tracking error z1[{}] = {} reached the barrier kb[{}] = {} \
                     (constraint violated; warned once per episode)",
                    ctx.time,
                    v.index + 1,
                    v.z1,
                    v.index + 1,
                    v.kb
                ));
            }
            Some(_) => {}
            None => self.barrier_warned = false,
        }
    }
}

macro_rules! real_param {
    ($name:expr, $($path:tt)+) => {
        Variable::real_parameter(
            $name,
            |m: &ControllerFmu| m.$($path)+,
            |m, v| {
                m.$($path)+ = v;
                m.parameter_changed();
            },
        )
    };
}

impl Model for ControllerFmu {
    const MODEL_IDENTIFIER: &'static str = "LearningController";

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "LearningController",
            description: "Backstepping + barrier Lyapunov controller with an RBF actor-critic \
                          that learns the model mismatch online (2-DOF helicopter)",
            author: "neural learning controllers as FMUs",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: Some(DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(25.0),
                tolerance: None,
                step_size: Some(0.001),
            }),
        }
    }

    fn variables() -> Vec<Variable<Self>> {
        let all_inputs: Vec<&'static str> = STATE_INPUTS
            .iter()
            .chain(REFERENCE_INPUTS.iter())
            .copied()
            .collect();
        let mut v = vec![
            Variable::real_input(
                "theta",
                |m: &Self| m.x[0],
                |m, v| {
                    m.x[0] = v;
                    m.input_changed()
                },
            )
            .unit("rad")
            .describe("Measured pitch angle"),
            Variable::real_input(
                "psi",
                |m: &Self| m.x[1],
                |m, v| {
                    m.x[1] = v;
                    m.input_changed()
                },
            )
            .unit("rad")
            .describe("Measured yaw angle"),
            Variable::real_input(
                "dtheta",
                |m: &Self| m.x[2],
                |m, v| {
                    m.x[2] = v;
                    m.input_changed()
                },
            )
            .unit("rad/s")
            .describe("Measured pitch rate"),
            Variable::real_input(
                "dpsi",
                |m: &Self| m.x[3],
                |m, v| {
                    m.x[3] = v;
                    m.input_changed()
                },
            )
            .unit("rad/s")
            .describe("Measured yaw rate"),
            Variable::real_input(
                "theta_ref",
                |m: &Self| m.ext_ref[0],
                |m, v| {
                    m.ext_ref[0] = v;
                    m.input_changed()
                },
            )
            .unit("rad")
            .describe("External pitch reference (reference = 2)"),
            Variable::real_input(
                "psi_ref",
                |m: &Self| m.ext_ref[1],
                |m, v| {
                    m.ext_ref[1] = v;
                    m.input_changed()
                },
            )
            .unit("rad")
            .describe("External yaw reference (reference = 2)"),
            Variable::real_input(
                "dtheta_ref",
                |m: &Self| m.ext_ref[2],
                |m, v| {
                    m.ext_ref[2] = v;
                    m.input_changed()
                },
            )
            .unit("rad/s")
            .describe("External pitch reference rate (reference = 2)"),
            Variable::real_input(
                "dpsi_ref",
                |m: &Self| m.ext_ref[3],
                |m, v| {
                    m.ext_ref[3] = v;
                    m.input_changed()
                },
            )
            .unit("rad/s")
            .describe("External yaw reference rate (reference = 2)"),
            Variable::real_input(
                "ddtheta_ref",
                |m: &Self| m.ext_ref[4],
                |m, v| {
                    m.ext_ref[4] = v;
                    m.input_changed()
                },
            )
            .unit("rad/s2")
            .describe("External pitch reference acceleration (reference = 2)"),
            Variable::real_input(
                "ddpsi_ref",
                |m: &Self| m.ext_ref[5],
                |m, v| {
                    m.ext_ref[5] = v;
                    m.input_changed()
                },
            )
            .unit("rad/s2")
            .describe("External yaw reference acceleration (reference = 2)"),
            Variable::real_output("Vp", |m: &Self| m.visible.u[0])
                .unit("V")
                .describe("Pitch motor voltage u_k, held until the next sample")
                .depends_on(all_inputs.clone()),
            Variable::real_output("Vy", |m: &Self| m.visible.u[1])
                .unit("V")
                .describe("Yaw motor voltage u_k, held until the next sample")
                .depends_on(all_inputs.clone()),
            Variable::real_output("fhat_theta", |m: &Self| m.visible.fhat[0])
                .unit("rad/s2")
                .describe("Learned compensation f_hat (pitch) used in u_k")
                .depends_on(STATE_INPUTS),
            Variable::real_output("fhat_psi", |m: &Self| m.visible.fhat[1])
                .unit("rad/s2")
                .describe("Learned compensation f_hat (yaw) used in u_k")
                .depends_on(STATE_INPUTS),
            Variable::real_output("J_hat", |m: &Self| m.visible.j_hat)
                .describe("Critic estimate J_hat = max(0, Wc.Hp) of the last learning update")
                .depends_on(STATE_INPUTS),
            Variable::real_output("phi", |m: &Self| m.visible.phi)
                .describe("TD residual phi of the last learning update")
                .depends_on(STATE_INPUTS),
            Variable::real_output("residual_norm", |m: &Self| m.visible.residual_norm)
                .unit("rad/s2")
                .describe("Norm of the model residual e of the last learning update")
                .depends_on(STATE_INPUTS),
            Variable::real_output("theta_d", |m: &Self| m.reference_used[0])
                .unit("rad")
                .describe("Pitch reference used at this sample")
                .depends_on(REFERENCE_INPUTS),
            Variable::real_output("psi_d", |m: &Self| m.reference_used[1])
                .unit("rad")
                .describe("Yaw reference used at this sample")
                .depends_on(REFERENCE_INPUTS),
            Variable::boolean_parameter(
                "learning",
                |m: &Self| m.config.learning,
                |m, v| {
                    m.config.learning = v;
                    m.parameter_changed();
                },
            )
            .describe("Apply the learned compensation f_hat (the networks learn either way)"),
        ];
        v.extend([
            real_param!("K1[1]", config.k1[0])
                .unit("1/s")
                .describe("Backstepping gain on the pitch position error z1"),
            real_param!("K1[2]", config.k1[1])
                .unit("1/s")
                .describe("Backstepping gain on the yaw position error z1"),
        ]);
        v.extend([
            real_param!("K2[1]", config.k2[0])
                .describe("Backstepping gain on the pitch velocity error z2"),
            real_param!("K2[2]", config.k2[1])
                .describe("Backstepping gain on the yaw velocity error z2"),
            real_param!("kb[1]", config.kb[0])
                .unit("rad")
                .describe("Barrier bound on the pitch error"),
            real_param!("kb[2]", config.kb[1])
                .unit("rad")
                .describe("Barrier bound on the yaw error"),
            real_param!("Qe[1]", config.qe[0]).describe("Residual cost weight (pitch)"),
            real_param!("Qe[2]", config.qe[1]).describe("Residual cost weight (yaw)"),
            real_param!("omega", config.omega).describe("Regularisation of P = Gc.Gc' + omega.I"),
            real_param!("lc", config.lc).describe("Critic learning rate"),
            real_param!("la", config.la).describe("Actor learning rate"),
            real_param!("bc", config.bc).describe("Critic RBF width"),
            real_param!("ba", config.ba).describe("Actor RBF width"),
            real_param!("gamma", config.gamma).describe("TD discount factor"),
            real_param!("kappa", config.kappa).describe("Critic modulation gain on the actor"),
            real_param!("sigma", config.sigma).describe("Actor weight decay"),
            real_param!("Wc_max", config.wc_max).describe("Critic weight clip"),
            real_param!("Wa_max", config.wa_max).describe("Actor weight clip"),
            real_param!("u_max", config.u_max)
                .unit("V")
                .describe("Voltage clip"),
            real_param!("fhat_max", config.fhat_max)
                .unit("rad/s2")
                .describe("Compensation clip"),
        ]);
        v.extend([
            Variable::integer_parameter(
                "Nc",
                |m: &Self| m.nc,
                |m, v| {
                    m.nc = v;
                    m.parameter_changed()
                },
            )
            .describe("Number of critic RBF nodes"),
            Variable::integer_parameter(
                "Na",
                |m: &Self| m.na,
                |m, v| {
                    m.na = v;
                    m.parameter_changed()
                },
            )
            .describe("Number of actor RBF nodes"),
            Variable::integer_parameter(
                "seed",
                |m: &Self| m.seed,
                |m, v| {
                    m.seed = v;
                    m.parameter_changed()
                },
            )
            .describe("Seed of the default random network (ChaCha8; not numpy's stream)"),
            Variable::string_parameter(
                "network_file",
                |m: &Self| m.network_file.clone(),
                |m, v| {
                    m.network_file = v.to_string();
                    m.parameter_changed()
                },
            )
            .describe(
                "JSON network (centres, initial weights); relative paths resolve against \
                       resources/, e.g. seed42_network.json (the original notebook's network)",
            ),
        ]);
        for (k, state) in STATE_INPUTS.iter().enumerate() {
            let (cb, ab) = (
                format!("critic_bound[{}]", k + 1),
                format!("actor_bound[{}]", k + 1),
            );
            let (cd, ad) = (
                format!("Half-width of the critic centre box along {state}"),
                format!("Half-width of the actor centre box along {state}"),
            );
            v.push(
                match k {
                    0 => real_param!(cb, config.critic_bounds[0][1]),
                    1 => real_param!(cb, config.critic_bounds[1][1]),
                    2 => real_param!(cb, config.critic_bounds[2][1]),
                    _ => real_param!(cb, config.critic_bounds[3][1]),
                }
                .describe(cd),
            );
            v.push(
                match k {
                    0 => real_param!(ab, config.actor_bounds[0][1]),
                    1 => real_param!(ab, config.actor_bounds[1][1]),
                    2 => real_param!(ab, config.actor_bounds[2][1]),
                    _ => real_param!(ab, config.actor_bounds[3][1]),
                }
                .describe(ad),
            );
        }
        v.extend([
            real_param!("model.Jp", model_params.jp)
                .unit("kg.m2")
                .describe("Controller's belief: pitch inertia"),
            real_param!("model.Jy", model_params.jy)
                .unit("kg.m2")
                .describe("Controller's belief: yaw inertia"),
            real_param!("model.Dp", model_params.dp)
                .unit("N.m.s/rad")
                .describe("Controller's belief: pitch friction"),
            real_param!("model.Dy", model_params.dy)
                .unit("N.m.s/rad")
                .describe("Controller's belief: yaw friction"),
            real_param!("model.Kpp", model_params.kpp)
                .unit("N.m/V")
                .describe("Controller's belief: Kpp"),
            real_param!("model.Kpy", model_params.kpy)
                .unit("N.m/V")
                .describe("Controller's belief: Kpy"),
            real_param!("model.Kyp", model_params.kyp)
                .unit("N.m/V")
                .describe("Controller's belief: Kyp"),
            real_param!("model.Kyy", model_params.kyy)
                .unit("N.m/V")
                .describe("Controller's belief: Kyy"),
            real_param!("model.Lcm", model_params.lcm)
                .unit("m")
                .describe("Controller's belief: centre-of-mass distance"),
            real_param!("model.M", model_params.m)
                .unit("kg")
                .describe("Controller's belief: mass"),
            real_param!("model.g", model_params.g)
                .unit("m/s2")
                .describe("Controller's belief: gravity"),
            real_param!("mismatch.M", mismatch.m).describe("Factor on model.M"),
            real_param!("mismatch.Jp", mismatch.jp).describe("Factor on model.Jp"),
            real_param!("mismatch.Jy", mismatch.jy).describe("Factor on model.Jy"),
            real_param!("mismatch.Kpy", mismatch.kpy).describe("Factor on model.Kpy"),
            real_param!("mismatch.Kyy", mismatch.kyy).describe("Factor on model.Kyy"),
            Variable::integer_parameter(
                "reference",
                |m: &Self| m.reference,
                |m, v| {
                    m.reference = v;
                    m.parameter_changed()
                },
            )
            .describe("1: internal sinusoidal reference; 2: the *_ref inputs"),
            real_param!("ref.theta_amp", ref_theta_amp)
                .unit("rad")
                .describe("Internal reference: pitch amplitude (theta_d = A sin(Omega t))"),
            real_param!("ref.psi_amp", ref_psi_amp)
                .unit("rad")
                .describe("Internal reference: yaw amplitude (psi_d = A cos(Omega t))"),
            real_param!("ref.omega", ref_omega)
                .unit("rad/s")
                .describe("Internal reference: angular frequency Omega"),
        ]);
        v
    }

    fn new(resources: Option<&Path>) -> Self {
        let config = ControllerConfig::helicopter_default();
        ControllerFmu {
            nc: config.nc as i32,
            na: config.na as i32,
            config,
            seed: 42,
            network_file: String::new(),
            model_params: HelicopterParams::default(),
            mismatch: MismatchFactors::default(),
            reference: REFERENCE_INTERNAL,
            ref_theta_amp: dynamics::reference::DEFAULT_THETA_AMP,
            ref_psi_amp: dynamics::reference::DEFAULT_PSI_AMP,
            ref_omega: dynamics::reference::DEFAULT_OMEGA,
            x: [0.0; 4],
            ext_ref: [0.0; 6],
            resources: resources.map(Path::to_path_buf),
            controller: None,
            generator: None,
            new_sample: true,
            interval: 0.0,
            visible: Visible::default(),
            reference_used: [0.0; 2],
            barrier_warned: false,
        }
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), ModelError> {
        self.ensure_controller()?;
        Ok(())
    }

    fn check_restored(&self) -> Result<(), ModelError> {
        // The network is not read again (the state carries the one built at initialization;
        // the file may have changed since): the parameters are checked as initialization
        // checks them, and the controller must be the one they describe.
        let (config, model) = self.validated_parameters()?;
        let Some(c) = &self.controller else {
            return Ok(()); // built from the parameters (and the network file) at first use
        };
        if c.config() != &config || c.model() != &model {
            return Err(ModelError::error(
                "the controller in the state does not match its parameters (Nc, Na, gains, \
                 model.*, mismatch.*)",
            ));
        }
        Ok(())
    }

    fn update_outputs(&mut self, ctx: &Context) -> Result<(), ModelError> {
        if self.new_sample {
            self.compute_pending(ctx.time)?;
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, ctx: &Context) -> Result<(), ModelError> {
        if !self.new_sample {
            // No new sample since the last step: hold the voltages; the next learning update
            // spans this step too.
            self.interval += h;
            return Ok(());
        }
        self.compute_pending(t)?;
        self.ensure_controller()?
            .commit()
            .map_err(|e| ModelError::error(e.to_string()))?;
        self.new_sample = false;
        self.interval = h;
        self.warn_barrier(ctx);
        Ok(())
    }
}

fmi2::export_fmu!(ControllerFmu);
