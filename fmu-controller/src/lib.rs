//! The learning controller FMU of any environment (docs/design.md §4.2, §11):
//! `<Env>LearningController` as an FMI 2.0 co-simulation FMU, generic over [`Environment`].
//! Each shipped controller FMU is one `export_fmu!(ControllerFmu<TheEnvironment>)` in a
//! `cdylib` crate of `fmus/`; the algorithm is the `learning-controller` library.
//!
//! Sampling rule: a *new sample* is pending when any input was set since the last `fmi2DoStep`
//! (or the controller has never committed). `fmi2GetReal` then returns the result computed
//! tentatively from the committed state and the current inputs (idempotent); with no new
//! sample it returns the held outputs of the last sample. Any `fmi2Set*` discards the tentative
//! result; `fmi2DoStep` commits it (computing it first if needed). Without a new sample a step
//! just holds the inputs it drives, and the next learning update spans the whole time since the
//! last committed sample.

mod variables;

use dynamics::reference::{Channel, Reference, SinusoidalReference};
use environments::environment::{Environment, ParameterValues, nominal};
use environments::model::{Model as EnvModel, believed_model};
use fmi2::model_description::DefaultExperiment;
use fmi2::slave::{Context, Model, ModelError, ModelInfo, Variable};
use learning_controller::{ControllerConfig, LearningController, Network, Outputs};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `reference` = 1: the internal sinusoidal generator.
pub const REFERENCE_INTERNAL: i32 = 1;
/// `reference` = 2: the `*_ref` inputs.
pub const REFERENCE_EXTERNAL: i32 = 2;

/// The controller FMU's whole state.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct ControllerFmu<E: Environment> {
    /// Constants of docs/design.md §3 (`learning`, gains, network sizes and centre bounds among
    /// them).
    config: ControllerConfig,
    /// `Nc`, `Na` as set (validated at initialization).
    nc: i32,
    na: i32,
    /// `seed` of the default random network.
    seed: i32,
    /// `network_file` (empty: random network from `seed`).
    network_file: String,
    /// The controller's belief of the plant parameters (`model.<p>`).
    beliefs: E::Params,
    /// `mismatch.<p>` factors applied to `beliefs`.
    mismatch: E::Params,
    /// `reference`: 1 internal, 2 external.
    reference: i32,
    /// `ref.<pos>_amp`, `ref.<pos>_offset` (per position) and `ref.omega`.
    ref_amp: Vec<f64>,
    ref_offset: Vec<f64>,
    ref_omega: f64,
    /// Measured state inputs `[positions, velocities]`.
    x: Vec<f64>,
    /// External reference inputs: positions, velocities, accelerations (`3n`).
    ext_ref: Vec<f64>,
    /// The FMU's `resources/` folder (for a relative `network_file`).
    resources: Option<PathBuf>,
    /// The controller, built from the parameters when first needed.
    controller: Option<LearningController<EnvModel<E>>>,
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
    /// The reference `(xd, ẋd, ẍd)` at the visible sample (`3n`).
    reference_used: Vec<f64>,
    /// Scratch for the reference of the sample being computed (`3n`): it becomes
    /// `reference_used` only when the sample succeeds.
    #[serde(skip)]
    reference_next: Vec<f64>,
    /// The barrier warning was logged for the current violation episode.
    barrier_warned: bool,
}

/// Outputs as the getters see them.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Visible {
    u: Vec<f64>,
    fhat: Vec<f64>,
    j_hat: f64,
    phi: f64,
    residual_norm: f64,
    valid: bool,
}

impl Visible {
    fn zeros(n: usize, m: usize) -> Self {
        Visible {
            u: vec![0.0; m],
            fhat: vec![0.0; n],
            ..Visible::default()
        }
    }

    /// Copies `o` in (no allocation: the lengths are fixed).
    fn show(&mut self, o: &Outputs) {
        self.u.copy_from_slice(o.u.as_slice());
        self.fhat.copy_from_slice(o.fhat.as_slice());
        self.j_hat = o.j_hat;
        self.phi = o.phi;
        self.residual_norm = o.residual_norm;
        self.valid = true;
    }
}

impl<E: Environment> ControllerFmu<E> {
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
        let n = E::POSITIONS.len();
        if self.network_file.is_empty() {
            let seed = u64::try_from(self.seed)
                .map_err(|_| ModelError::error(format!("seed = {} must be >= 0", self.seed)))?;
            return Network::random(
                seed,
                self.config.nc,
                self.config.na,
                &self.config.critic_bounds,
                &self.config.actor_bounds,
                n,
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

    /// The controller, built from the parameters on first use.
    #[inline]
    fn ensure_controller(&mut self) -> Result<&mut LearningController<EnvModel<E>>, ModelError> {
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
    fn validated_parameters(&self) -> Result<(ControllerConfig, EnvModel<E>), ModelError> {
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
        let named = E::POSITIONS
            .iter()
            .zip(self.ref_amp.iter().zip(&self.ref_offset));
        for (q, (amp, offset)) in named {
            for (what, v) in [("amp", amp), ("offset", offset)] {
                if !v.is_finite() {
                    return Err(ModelError::error(format!(
                        "ref.{}_{what} = {v} is not finite",
                        q.name
                    )));
                }
            }
        }
        if !self.ref_omega.is_finite() {
            return Err(ModelError::error(format!(
                "ref.omega = {} is not finite",
                self.ref_omega
            )));
        }
        let model =
            believed_model::<E>(&self.beliefs, &self.mismatch).map_err(ModelError::error)?;
        config
            .validate(E::POSITIONS.len(), E::INPUTS.len())
            .map_err(|e| err(&e))?;
        Ok((config, model))
    }

    /// The internal generator: the environment's waves with the `ref.*` amplitudes, offsets and
    /// frequency.
    fn generator(&self) -> SinusoidalReference {
        let mut r = E::reference();
        r.set_omega(self.ref_omega);
        let values = self.ref_amp.iter().zip(&self.ref_offset);
        for (ch, (&amp, &offset)) in r.channels_mut().iter_mut().zip(values) {
            *ch = Channel::new(ch.wave, amp).about(offset);
        }
        r
    }

    /// The reference `(xd, ẋd, ẍd)` at `t`, written into `reference_next`.
    #[inline]
    fn update_reference(&mut self, t: f64) {
        let n = E::POSITIONS.len();
        // Restored states do not carry the scratch.
        self.reference_next.resize(3 * n, 0.0);
        if self.reference == REFERENCE_EXTERNAL {
            self.reference_next.copy_from_slice(&self.ext_ref);
            return;
        }
        if self.generator.is_none() {
            self.generator = Some(self.generator());
        }
        let (xd, rest) = self.reference_next.split_at_mut(n);
        let (dxd, ddxd) = rest.split_at_mut(n);
        let generator = self.generator.as_ref().expect("built above");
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
        let h = self.interval;
        if self.controller.is_none() {
            self.build_controller()?;
        }
        self.update_reference(t);
        let n = E::POSITIONS.len();
        let (xd, rest) = self.reference_next.split_at(n);
        let (dxd, ddxd) = rest.split_at(n);
        let c = self.controller.as_mut().expect("built above");
        let o = c
            .compute_with_interval(t, h, &self.x, xd, dxd, ddxd)
            .map_err(|e| ModelError::error(format!("at t = {t}: {e}")))?;
        self.visible.show(o);
        std::mem::swap(&mut self.reference_used, &mut self.reference_next);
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

impl<E: Environment> Model for ControllerFmu<E> {
    const MODEL_IDENTIFIER: &'static str = E::CONTROLLER_IDENTIFIER;

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: E::CONTROLLER_IDENTIFIER,
            description: format!(
                "Backstepping + barrier Lyapunov controller with an RBF actor-critic that \
                 learns the model mismatch online ({})",
                E::DESCRIPTION
            )
            .into(),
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
        variables::table::<E>()
    }

    fn new(resources: Option<&Path>) -> Self {
        const { environments::environment::assert_shape::<E>() };
        let config = E::controller();
        let (n, m) = (E::POSITIONS.len(), E::INPUTS.len());
        let reference = E::reference();
        let mut ones = E::Params::zeros();
        ones.as_mut().fill(1.0);
        ControllerFmu {
            nc: config.nc as i32,
            na: config.na as i32,
            config,
            seed: 42,
            network_file: String::new(),
            beliefs: nominal::<E>(),
            mismatch: ones,
            reference: REFERENCE_INTERNAL,
            ref_amp: reference
                .channels()
                .iter()
                .map(Channel::amplitude)
                .collect(),
            ref_offset: reference.channels().iter().map(|c| c.offset).collect(),
            ref_omega: reference.omega(),
            x: vec![0.0; 2 * n],
            ext_ref: vec![0.0; 3 * n],
            resources: resources.map(Path::to_path_buf),
            controller: None,
            generator: None,
            new_sample: true,
            interval: 0.0,
            visible: Visible::zeros(n, m),
            reference_used: vec![0.0; 3 * n],
            reference_next: vec![0.0; 3 * n],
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
        let n = E::POSITIONS.len();
        let lengths = [
            (self.x.len(), 2 * n),
            (self.ext_ref.len(), 3 * n),
            (self.reference_used.len(), 3 * n),
            (self.ref_amp.len(), n),
            (self.ref_offset.len(), n),
            (self.visible.fhat.len(), n),
            (self.visible.u.len(), E::INPUTS.len()),
        ];
        if lengths.iter().any(|(got, want)| got != want) {
            return Err(ModelError::error(
                "the state's vectors do not have this environment's dimensions",
            ));
        }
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
            // No new sample since the last step: hold the outputs; the next learning update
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
