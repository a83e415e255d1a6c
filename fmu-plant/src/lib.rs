//! The plant FMU of any environment (docs/design.md §4.1, §11): `<Env>Plant` as an FMI 2.0
//! co-simulation FMU, generic over [`Environment`]. Each shipped plant FMU is one
//! `export_fmu!(PlantFmu<TheEnvironment>)` in a `cdylib` crate of `fmus/`.
//!
//! Variables, in value-reference order: the `m` inputs and the disturbance inputs; the `2n`
//! states as outputs; the environment's parameters; the integrator settings (`max_step`,
//! `rtol`, `atol`, `max_internal_steps`); the initial state `<state>_0`.
//!
//! Inputs are held constant over a communication step; `fmi2DoStep` integrates
//! `x1' = x2, x2' = F(x) + G(x)·u + Gd(x)·d` with the embedded Dormand–Prince 5(4) method,
//! adaptive within the step and never longer than `max_step`. No input reaches an output
//! without a step (no direct feedthrough).

use dynamics::IntegratorSettings;
use dynamics::integrator::{Integrate, StateArray};
use environments::environment::{Environment, check_parameters, nominal, state_names, state_units};
use environments::model::Model as PlantModel;
use fmi2::model_description::DefaultExperiment;
use fmi2::slave::{Context, Model, ModelError, ModelInfo, Variable};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The plant's whole state: everything an FMU state save must capture (the cached stepper is
/// derived from the parameters).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct PlantFmu<E: Environment> {
    /// The state `[positions, velocities]`.
    x: E::State,
    /// The initial state (`<state>_0`), copied into `x` while it is set.
    x0: E::State,
    /// The inputs `u` (length `m`).
    u: Vec<f64>,
    /// The disturbance inputs `d`.
    d: Vec<f64>,
    /// Physical parameters.
    params: E::Params,
    /// Integrator tolerances and step limits.
    settings: Settings,
    /// The model and integrator, built from `params` and `settings` on the first step (both
    /// are fixed afterwards); not serialized (rebuilt after a restore).
    #[serde(skip)]
    stepper: Option<Stepper<E>>,
}

#[derive(Debug, Clone)]
struct Stepper<E: Environment> {
    model: PlantModel<E>,
    integrator: <E::State as StateArray>::Integrator,
}

/// The integrator settings as FMU parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Settings {
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_internal_steps: i32,
}

impl Settings {
    fn integrator(&self) -> IntegratorSettings {
        IntegratorSettings {
            rtol: self.rtol,
            atol: self.atol,
            max_step: self.max_step,
            max_internal_steps: self.max_internal_steps.max(0) as u64,
        }
    }
}

impl Default for Settings {
    fn default() -> Self {
        let d = IntegratorSettings::default();
        Settings {
            rtol: d.rtol,
            atol: d.atol,
            max_step: d.max_step,
            max_internal_steps: d.max_internal_steps.min(i32::MAX as u64) as i32,
        }
    }
}

/// The smallest relative tolerance the integrator uses (scipy's RK45 floor, `100·ε`).
const RTOL_FLOOR: f64 = 100.0 * f64::EPSILON;

impl<E: Environment> PlantFmu<E> {
    /// Inputs must be finite: a NaN would otherwise propagate silently through the state.
    /// One sum tests all of them (NaN or ±inf in any term makes it non-finite).
    #[inline]
    fn check_finite(&self) -> Result<(), ModelError> {
        let sum: f64 = self.u.iter().chain(&self.d).sum();
        if sum.is_finite() {
            return Ok(());
        }
        self.non_finite_input()
    }

    #[cold]
    fn non_finite_input(&self) -> Result<(), ModelError> {
        let names = E::INPUTS.iter().chain(E::DISTURBANCES);
        for (q, v) in names.zip(self.u.iter().chain(&self.d)) {
            if !v.is_finite() {
                return Err(ModelError::error(format!(
                    "input {} = {v} is not finite; the state is left at the last \
                     communication point",
                    q.name
                )));
            }
        }
        // Finite terms whose sum overflows: not an error of any one input.
        Ok(())
    }

    fn stepper(&mut self) -> Result<&mut Stepper<E>, ModelError> {
        if self.stepper.is_none() {
            let integrator =
                <E::State as StateArray>::Integrator::with_settings(self.settings.integrator())
                    .map_err(|e| ModelError::error(e.to_string()))?;
            self.stepper = Some(Stepper {
                model: PlantModel::new(self.params),
                integrator,
            });
        }
        Ok(self.stepper.as_mut().expect("built above"))
    }

    /// The checks of `fmi2ExitInitializationMode`: parameters, integrator settings and a finite
    /// state (`what` names it in the message: the initial state, or a restored one).
    fn validate(&self, what: &str) -> Result<(), ModelError> {
        check_parameters::<E>(&self.params, "").map_err(ModelError::error)?;
        if self.settings.max_internal_steps < 1 {
            return Err(ModelError::error(format!(
                "max_internal_steps = {} must be >= 1",
                self.settings.max_internal_steps
            )));
        }
        self.settings
            .integrator()
            .validate()
            .map_err(|e| ModelError::error(e.to_string()))?;
        for (name, v) in state_names::<E>().iter().zip(self.x.as_ref()) {
            if !v.is_finite() {
                return Err(ModelError::error(format!(
                    "{what} {name} = {v} is not finite"
                )));
            }
        }
        Ok(())
    }
}

/// A Real parameter of the plant that invalidates the cached stepper when set.
fn parameter<E: Environment>(
    name: impl Into<std::borrow::Cow<'static, str>>,
    get: impl Fn(&PlantFmu<E>) -> f64 + Send + Sync + 'static,
    set: impl Fn(&mut PlantFmu<E>, f64) + Send + Sync + 'static,
) -> Variable<PlantFmu<E>> {
    Variable::real_parameter(name, get, move |m, v| {
        set(m, v);
        m.stepper = None;
    })
}

impl<E: Environment> Model for PlantFmu<E> {
    const MODEL_IDENTIFIER: &'static str = E::PLANT_IDENTIFIER;

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: E::PLANT_IDENTIFIER,
            description: E::DESCRIPTION.into(),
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
        const { environments::environment::assert_shape::<E>() };
        let n = E::POSITIONS.len();
        let none: [&str; 0] = [];
        let mut v = Vec::new();
        for (k, q) in E::INPUTS.iter().enumerate() {
            v.push(
                Variable::real_input(q.name, move |m: &Self| m.u[k], move |m, x| m.u[k] = x)
                    .unit(q.unit)
                    .describe(capitalised(q.description)),
            );
        }
        for (k, q) in E::DISTURBANCES.iter().enumerate() {
            v.push(
                Variable::real_input(q.name, move |m: &Self| m.d[k], move |m, x| m.d[k] = x)
                    .unit(q.unit)
                    .describe(format!("External {}", q.description)),
            );
        }
        let (names, units) = (state_names::<E>(), state_units::<E>());
        let describe_state = |k: usize| {
            let q = &E::POSITIONS[k % n];
            if k < n {
                capitalised(q.description)
            } else {
                format!("Rate of the {}", q.description)
            }
        };
        for (k, (name, unit)) in names.iter().zip(&units).enumerate() {
            v.push(
                Variable::real_output(name.clone(), move |m: &Self| m.x.as_ref()[k])
                    .unit(unit.clone())
                    .describe(describe_state(k))
                    .depends_on(none),
            );
        }
        for (k, p) in E::PARAMETERS.iter().enumerate() {
            v.push(
                parameter(
                    p.name,
                    move |m: &Self| m.params.as_ref()[k],
                    move |m, x| m.params.as_mut()[k] = x,
                )
                .unit(p.unit)
                .describe(capitalised(p.description)),
            );
        }
        v.extend([
            parameter(
                "max_step",
                |m: &Self| m.settings.max_step,
                |m, x| m.settings.max_step = x,
            )
            .unit("s")
            .describe("Longest internal integration step"),
            parameter(
                "rtol",
                |m: &Self| m.settings.rtol,
                |m, x| m.settings.rtol = x,
            )
            .describe("Relative tolerance of the integrator"),
            parameter(
                "atol",
                |m: &Self| m.settings.atol,
                |m, x| m.settings.atol = x,
            )
            .describe("Absolute tolerance of the integrator"),
            Variable::integer_parameter(
                "max_internal_steps",
                |m: &Self| m.settings.max_internal_steps,
                |m, x| {
                    m.settings.max_internal_steps = x;
                    m.stepper = None;
                },
            )
            .describe(
                "Most internal steps one fmi2DoStep may take; a longer step is discarded \
                 with a message instead of hanging",
            ),
        ]);
        for (k, (name, unit)) in names.iter().zip(units).enumerate() {
            v.push(
                Variable::real_parameter(
                    format!("{name}_0"),
                    move |m: &Self| m.x0.as_ref()[k],
                    move |m, x| {
                        m.x0.as_mut()[k] = x;
                        m.x.as_mut()[k] = x;
                    },
                )
                .unit(unit)
                .describe(format!("Initial value of {name}")),
            );
        }
        v
    }

    fn new(_resources: Option<&Path>) -> Self {
        let x0 = E::initial_state();
        PlantFmu {
            x: x0,
            x0,
            u: vec![0.0; E::INPUTS.len()],
            d: vec![0.0; E::DISTURBANCES.len()],
            params: nominal::<E>(),
            settings: Settings::default(),
            stepper: None,
        }
    }

    fn exit_initialization_mode(&mut self, ctx: &Context) -> Result<(), ModelError> {
        self.validate("initial state")?;
        if self.settings.rtol < RTOL_FLOOR {
            ctx.warning(&format!(
                "rtol = {} is below 100 eps; the integrator uses {RTOL_FLOOR} (as scipy's RK45)",
                self.settings.rtol
            ));
        }
        Ok(())
    }

    fn check_restored(&self) -> Result<(), ModelError> {
        self.validate("state")
    }

    fn do_step(&mut self, t: f64, h: f64, _ctx: &Context) -> Result<(), ModelError> {
        self.check_finite()?;
        self.stepper()?;
        // Fields borrowed one by one: the integrator works on the state in place (it leaves
        // `x` unchanged on error) and reads the inputs where they are, no copies.
        let Some(Stepper { model, integrator }) = &mut self.stepper else {
            unreachable!("built by stepper()")
        };
        model
            .integrate(integrator, t, &mut self.x, &self.u, &self.d, h)
            .map_err(|e| ModelError::discard(format!("step from t = {t} by {h} s: {e}")))?;
        Ok(())
    }
}

/// `pitch angle` → `Pitch angle` (descriptions in the tables are written lower-case so they
/// also read inside a sentence).
fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(first) => first.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}
