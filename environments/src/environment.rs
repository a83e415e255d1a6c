//! What an environment declares (docs/design.md §11): the [`Environment`] trait and the tables
//! it is made of ([`Quantity`], [`Parameter`]).
//!
//! An environment is one plant of control-affine form,
//!
//! ```text
//! x = [x1, x2] ∈ R^{2n},   x1' = x2,   x2' = F(x) + G(x)·u + Gd(x)·d,
//! ```
//!
//! with `n` position coordinates, `m` inputs `u` and `nd` disturbance inputs `d`. Everything
//! the two FMUs, the docs and the tools need is read from this one declaration: the plant FMU's
//! variables and equations, the controller FMU's inputs, outputs, beliefs `model.<p>` and
//! mismatch factors `mismatch.<p>`, and the defaults of both.

use dynamics::SinusoidalReference;
use dynamics::integrator::StateArray;
use learning_controller::ControllerConfig;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fmt::Debug;

/// A named quantity of an environment: a position coordinate, an input or a disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quantity {
    /// Variable name (a plain identifier: `theta`, `q1`, `tau_x`).
    pub name: &'static str,
    /// FMI unit string (`rad`, `m`, `V`, `N.m`).
    pub unit: &'static str,
    /// What it is, in a few words (`pitch angle`, `shoulder torque`).
    pub description: &'static str,
}

impl Quantity {
    /// A quantity `name` in `unit`, described as `description`.
    pub const fn new(name: &'static str, unit: &'static str, description: &'static str) -> Self {
        Self {
            name,
            unit,
            description,
        }
    }
}

/// The lower end of a parameter's range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lower {
    /// Any finite value.
    None,
    /// `value ≥ bound`.
    Inclusive(f64),
    /// `value > bound` (an inertia, a mass: the model divides by it).
    Exclusive(f64),
}

/// One physical parameter of an environment: the plant's parameter `<name>`, the controller's
/// belief `model.<name>` and its mismatch factor `mismatch.<name>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameter {
    /// Variable name (`Jp`, `m1`).
    pub name: &'static str,
    /// FMI unit string (`kg.m2`, `N.m.s/rad`; empty for a pure number).
    pub unit: &'static str,
    /// Nominal value (the plant's default and the controller's default belief).
    pub default: f64,
    /// Lower end of the range.
    pub lower: Lower,
    /// Upper end of the range (inclusive), if any.
    pub upper: Option<f64>,
    /// What it is, in a few words.
    pub description: &'static str,
}

impl Parameter {
    /// A parameter that may take any finite value.
    pub const fn new(
        name: &'static str,
        unit: &'static str,
        default: f64,
        description: &'static str,
    ) -> Self {
        Self {
            name,
            unit,
            default,
            lower: Lower::None,
            upper: None,
            description,
        }
    }

    /// Require `value > 0`.
    pub const fn positive(mut self) -> Self {
        self.lower = Lower::Exclusive(0.0);
        self
    }

    /// Require `value ≥ 0`.
    pub const fn non_negative(mut self) -> Self {
        self.lower = Lower::Inclusive(0.0);
        self
    }

    /// Require `value ≤ upper`.
    pub const fn at_most(mut self, upper: f64) -> Self {
        self.upper = Some(upper);
        self
    }

    /// The smallest allowed value, as an FMI `min` (an exclusive bound is declared as its
    /// value; the check is strict).
    pub fn min(&self) -> Option<f64> {
        match self.lower {
            Lower::None => None,
            Lower::Inclusive(b) | Lower::Exclusive(b) => Some(b),
        }
    }

    /// Checks `value` against the range; the message names the variable as `shown` (e.g.
    /// `Jp`, `model.Jp`) with its value and the rule it breaks.
    pub fn check(&self, shown: &str, value: f64) -> Result<(), String> {
        if !value.is_finite() {
            return Err(format!("{shown} = {value} must be finite"));
        }
        match self.lower {
            Lower::Exclusive(b) if value <= b => {
                return Err(format!("{shown} = {value} must be > {b}"));
            }
            Lower::Inclusive(b) if value < b => {
                return Err(format!("{shown} = {value} must be >= {b}"));
            }
            _ => {}
        }
        match self.upper {
            Some(u) if value > u => Err(format!("{shown} = {value} must be <= {u}")),
            _ => Ok(()),
        }
    }
}

/// The parameter values of an environment, in the order of [`Environment::PARAMETERS`]: a
/// `[f64; P]`, so the equations can destructure them by name (`let [m1, m2, ..] = *p;`).
pub trait ParameterValues:
    Copy + PartialEq + Debug + AsRef<[f64]> + AsMut<[f64]> + Send + Sync + 'static
{
    /// Number of values.
    const LEN: usize;
    /// Every value `0.0` (to be filled from a table).
    fn zeros() -> Self;
}

impl<const P: usize> ParameterValues for [f64; P] {
    const LEN: usize = P;
    fn zeros() -> Self {
        [0.0; P]
    }
}

/// One plant of control-affine form, declared once (see the module docs).
///
/// Implement it on a unit struct; the definitions in this crate are the examples, and
/// `cargo xtask new-environment <Name>` writes a template.
pub trait Environment: Copy + Default + Debug + PartialEq + Send + Sync + 'static {
    /// Name of the environment (`Helicopter`, `Arm2`), the stem of its FMUs' names.
    const NAME: &'static str;
    /// One line on what the plant is, for the FMUs' descriptions and docs.
    const DESCRIPTION: &'static str;
    /// `modelIdentifier` of the plant FMU (`<NAME>Plant`).
    const PLANT_IDENTIFIER: &'static str;
    /// `modelIdentifier` of the controller FMU (`<NAME>LearningController`).
    const CONTROLLER_IDENTIFIER: &'static str;
    /// The `n` position coordinates; velocities are named `d<name>`, in `<unit>/s`.
    const POSITIONS: &'static [Quantity];
    /// The `m` inputs.
    const INPUTS: &'static [Quantity];
    /// The disturbance inputs of the plant (entering through `Gd(x)`); may be empty.
    const DISTURBANCES: &'static [Quantity];
    /// The physical parameters, in the order of [`Params`](Self::Params).
    const PARAMETERS: &'static [Parameter];

    /// The parameter values: `[f64; PARAMETERS.len()]`.
    type Params: ParameterValues + Serialize + DeserializeOwned;
    /// The state `[x1, x2]`: `[f64; 2n]` (the integrator works on fixed-size arrays).
    type State: StateArray + Serialize + DeserializeOwned;

    /// Writes `F(x)` into `f` (length `n`), `G(x)` into `g` (`n × m`, row-major) and `Gd(x)`
    /// into `gd` (`n × nd`, row-major), for `x = [positions, velocities]` (length `2n`).
    fn dynamics(p: &Self::Params, x: &[f64], f: &mut [f64], g: &mut [f64], gd: &mut [f64]);

    /// The default reference trajectory (one channel per position).
    fn reference() -> SinusoidalReference;

    /// The controller's defaults for this plant: gains, barrier bounds, clips, network sizes
    /// and centre bounds (`2n` pairs each).
    fn controller() -> ControllerConfig;

    /// The plant's default initial state (length `2n`); zero unless overridden.
    fn initial_state() -> Self::State {
        Self::State::zeros()
    }

    /// The demo's mismatch scenario: `(parameter name, factor)` pairs for the controller's
    /// `mismatch.<name>` (the other factors stay 1).
    fn demo_mismatch() -> &'static [(&'static str, f64)];

    /// Checks across parameters that the per-parameter ranges cannot express (e.g. a
    /// geometric constraint); `Ok` unless overridden. `prefix` is prepended to names in
    /// messages (`""` for the plant, `"model."` for the controller's belief).
    fn check_parameters(_p: &Self::Params, _prefix: &str) -> Result<(), String> {
        Ok(())
    }
}

/// `n`, the number of position coordinates of `E`.
pub const fn positions<E: Environment>() -> usize {
    E::POSITIONS.len()
}

/// The nominal parameter values of `E` (the table's defaults).
pub fn nominal<E: Environment>() -> E::Params {
    let mut p = E::Params::zeros();
    for (v, spec) in p.as_mut().iter_mut().zip(E::PARAMETERS) {
        *v = spec.default;
    }
    p
}

/// Checks every value of `p` against its range, then [`Environment::check_parameters`];
/// names in messages get `prefix` (`"model."` for the controller's belief).
pub fn check_parameters<E: Environment>(p: &E::Params, prefix: &str) -> Result<(), String> {
    for (spec, &value) in E::PARAMETERS.iter().zip(p.as_ref()) {
        spec.check(&format!("{prefix}{}", spec.name), value)?;
    }
    E::check_parameters(p, prefix)
}

/// The names of the `2n` states: the positions, then `d<position>` for each.
pub fn state_names<E: Environment>() -> Vec<String> {
    let pos = E::POSITIONS.iter().map(|q| q.name.to_string());
    let vel = E::POSITIONS.iter().map(|q| format!("d{}", q.name));
    pos.chain(vel).collect()
}

/// The units of the `2n` states: `<unit>` for a position, `<unit>/s` for its velocity.
pub fn state_units<E: Environment>() -> Vec<String> {
    let pos = E::POSITIONS.iter().map(|q| q.unit.to_string());
    let vel = E::POSITIONS.iter().map(|q| format!("{}/s", q.unit));
    pos.chain(vel).collect()
}

/// Compile-time shape checks of an environment, evaluated where a generic binding is
/// instantiated: a state of `2n` components, one value per parameter, `n, m ≥ 1`.
pub const fn assert_shape<E: Environment>() {
    assert!(
        E::State::DIM == 2 * E::POSITIONS.len(),
        "Environment::State must have 2n components"
    );
    assert!(
        E::Params::LEN == E::PARAMETERS.len(),
        "Environment::Params must have one value per parameter"
    );
    assert!(
        !E::POSITIONS.is_empty() && !E::INPUTS.is_empty(),
        "an environment needs n >= 1 positions and m >= 1 inputs"
    );
}
