//! `HelicopterPlant`: the 2-DOF laboratory helicopter (docs/design.md §2, §4.1) as an FMI 2.0
//! co-simulation FMU.
//!
//! Inputs (motor voltages, disturbance torques) are held constant over a communication step;
//! `fmi2DoStep` integrates the equations of motion with the embedded Dormand–Prince 5(4)
//! method, adaptive within the step and never longer than `max_step`. The outputs are the
//! state, which is also the initial state (start values, `initial="exact"`): no input reaches
//! an output without a step, so there is no direct feedthrough.

use dynamics::{DormandPrince, Helicopter, HelicopterParams, IntegratorSettings};
use fmi2::model_description::DefaultExperiment;
use fmi2::slave::{Context, Model, ModelError, ModelInfo, Variable};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The plant's whole state: everything an FMU state save must capture (the cached stepper is
/// derived from the parameters).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plant {
    /// `[theta, psi, dtheta, dpsi]` in rad, rad/s.
    x: [f64; 4],
    /// `[Vp, Vy]` in V.
    u: [f64; 2],
    /// `[tau_p, tau_y]` in N·m.
    tau: [f64; 2],
    /// Physical parameters.
    params: HelicopterParams,
    /// Integrator tolerances and step limits.
    settings: Settings,
    /// The model and integrator, built from `params` and `settings` on the first step (both
    /// are fixed after initialization; their setters drop it) instead of on every step. Not
    /// part of a serialized FMU state: a deserialized instance rebuilds it.
    #[serde(skip)]
    stepper: Option<Stepper>,
}

/// What a step needs besides the state: the model and the integrator with its stage scratch.
#[derive(Debug, Clone)]
struct Stepper {
    plant: Helicopter,
    integrator: DormandPrince<4>,
}

/// The integrator parameters as FMU variables (a serializable mirror of
/// [`IntegratorSettings`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Settings {
    rtol: f64,
    atol: f64,
    max_step: f64,
    /// As set (an FMI Integer); validated at initialization.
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

/// scipy's RK45 (which the integrator mirrors) raises an rtol below this to this value.
const RTOL_FLOOR: f64 = 100.0 * f64::EPSILON;

const STATE: [&str; 4] = ["theta", "psi", "dtheta", "dpsi"];

impl Plant {
    /// Refuse a step with a non-finite input. One branch on the hot path; the message is
    /// built out of line.
    #[inline]
    fn check_finite(&self) -> Result<(), ModelError> {
        let [vp, vy] = self.u;
        let [tp, ty] = self.tau;
        if (vp + vy + tp + ty).is_finite() {
            // A sum of finite numbers can overflow to ±inf, so this is only a fast accept;
            // the per-input check below decides when it fails.
            return Ok(());
        }
        self.non_finite_input()
    }

    #[cold]
    fn non_finite_input(&self) -> Result<(), ModelError> {
        let named = [("Vp", self.u[0]), ("Vy", self.u[1])]
            .into_iter()
            .chain([("tau_p", self.tau[0]), ("tau_y", self.tau[1])]);
        for (name, v) in named {
            if !v.is_finite() {
                return Err(ModelError::error(format!(
                    "input {name} = {v} is not finite; the state is left at the last \
                     communication point"
                )));
            }
        }
        Ok(())
    }

    /// The cached model and integrator, built on first use.
    fn stepper(&mut self) -> Result<&mut Stepper, ModelError> {
        if self.stepper.is_none() {
            let integrator = DormandPrince::<4>::new(self.settings.integrator())
                .map_err(|e| ModelError::error(e.to_string()))?;
            self.stepper = Some(Stepper {
                plant: Helicopter::new(self.params),
                integrator,
            });
        }
        Ok(self.stepper.as_mut().expect("built above"))
    }
}

macro_rules! param {
    ($name:literal, $field:ident, $unit:literal, $desc:literal) => {
        Variable::real_parameter(
            $name,
            |m: &Plant| m.params.$field,
            |m, v| {
                m.params.$field = v;
                m.stepper = None;
            },
        )
        .unit($unit)
        .describe($desc)
    };
}

impl Model for Plant {
    const MODEL_IDENTIFIER: &'static str = "HelicopterPlant";

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "HelicopterPlant",
            description: "2-DOF laboratory helicopter (pitch, yaw) driven by two motor voltages",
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
        let none: [&str; 0] = [];
        vec![
            Variable::real_input("Vp", |m: &Plant| m.u[0], |m, v| m.u[0] = v)
                .unit("V")
                .describe("Pitch motor voltage"),
            Variable::real_input("Vy", |m: &Plant| m.u[1], |m, v| m.u[1] = v)
                .unit("V")
                .describe("Yaw motor voltage"),
            Variable::real_input("tau_p", |m: &Plant| m.tau[0], |m, v| m.tau[0] = v)
                .unit("N.m")
                .describe("External disturbance torque on the pitch axis"),
            Variable::real_input("tau_y", |m: &Plant| m.tau[1], |m, v| m.tau[1] = v)
                .unit("N.m")
                .describe("External disturbance torque on the yaw axis"),
            Variable::real_output_exact(STATE[0], |m: &Plant| m.x[0], |m, v| m.x[0] = v)
                .unit("rad")
                .describe("Pitch angle theta (start value = initial state)")
                .depends_on(none),
            Variable::real_output_exact(STATE[1], |m: &Plant| m.x[1], |m, v| m.x[1] = v)
                .unit("rad")
                .describe("Yaw angle psi (start value = initial state)")
                .depends_on(none),
            Variable::real_output_exact(STATE[2], |m: &Plant| m.x[2], |m, v| m.x[2] = v)
                .unit("rad/s")
                .describe("Pitch rate (start value = initial state)")
                .depends_on(none),
            Variable::real_output_exact(STATE[3], |m: &Plant| m.x[3], |m, v| m.x[3] = v)
                .unit("rad/s")
                .describe("Yaw rate (start value = initial state)")
                .depends_on(none),
            param!("Jp", jp, "kg.m2", "Pitch-axis moment of inertia"),
            param!("Jy", jy, "kg.m2", "Yaw-axis moment of inertia"),
            param!("Dp", dp, "N.m.s/rad", "Pitch viscous friction"),
            param!("Dy", dy, "N.m.s/rad", "Yaw viscous friction"),
            param!("Kpp", kpp, "N.m/V", "Pitch torque from the pitch motor"),
            param!("Kpy", kpy, "N.m/V", "Pitch torque from the yaw motor"),
            param!("Kyp", kyp, "N.m/V", "Yaw torque from the pitch motor"),
            param!("Kyy", kyy, "N.m/V", "Yaw torque from the yaw motor"),
            param!(
                "Lcm",
                lcm,
                "m",
                "Distance of the centre of mass from the pivot"
            ),
            param!("M", m, "kg", "Mass"),
            param!("g", g, "m/s2", "Gravitational acceleration"),
            Variable::real_parameter(
                "max_step",
                |m: &Plant| m.settings.max_step,
                |m, v| {
                    m.settings.max_step = v;
                    m.stepper = None;
                },
            )
            .unit("s")
            .describe("Longest internal integration step"),
            Variable::real_parameter(
                "rtol",
                |m: &Plant| m.settings.rtol,
                |m, v| {
                    m.settings.rtol = v;
                    m.stepper = None;
                },
            )
            .describe("Relative tolerance of the integrator"),
            Variable::real_parameter(
                "atol",
                |m: &Plant| m.settings.atol,
                |m, v| {
                    m.settings.atol = v;
                    m.stepper = None;
                },
            )
            .describe("Absolute tolerance of the integrator"),
            Variable::integer_parameter(
                "max_internal_steps",
                |m: &Plant| m.settings.max_internal_steps,
                |m, v| {
                    m.settings.max_internal_steps = v;
                    m.stepper = None;
                },
            )
            .describe(
                "Most internal steps one fmi2DoStep may take; a longer step is discarded \
                 with a message instead of hanging",
            ),
        ]
    }

    fn new(_resources: Option<&Path>) -> Self {
        Plant {
            x: [0.0; 4],
            u: [0.0; 2],
            tau: [0.0; 2],
            params: HelicopterParams::default(),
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
        let Some(Stepper { plant, integrator }) = &mut self.stepper else {
            unreachable!("built by stepper()")
        };
        plant
            .integrate(integrator, t, &mut self.x, &self.u, &self.tau, h)
            .map_err(|e| ModelError::discard(format!("step from t = {t} by {h} s: {e}")))?;
        Ok(())
    }
}

impl Plant {
    /// The checks of `fmi2ExitInitializationMode`: parameters, integrator settings and a finite
    /// state (`what` names it in the message: the initial state, or a restored one).
    fn validate(&self, what: &str) -> Result<(), ModelError> {
        self.params.validate().map_err(ModelError::error)?;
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
        for (name, v) in STATE.iter().zip(self.x) {
            if !v.is_finite() {
                return Err(ModelError::error(format!(
                    "{what} {name} = {v} is not finite"
                )));
            }
        }
        Ok(())
    }
}

fmi2::export_fmu!(Plant);
