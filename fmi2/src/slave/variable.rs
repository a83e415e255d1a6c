//! The declarative variable table of a model: one entry per FMI variable, with its metadata and
//! accessor functions. The runtime dispatches `fmi2Get*`/`fmi2Set*` through it and generates
//! `modelDescription.xml` from it, so the code and the XML can never drift.
//!
//! Value references are not written anywhere: a variable's value reference is its index in the
//! table (so they are unique across all types, which FMI requires only per type).

use crate::model_description::{BaseType, Causality, Initial, Variability};
use std::borrow::Cow;
use std::sync::Arc;

/// Reads one variable of model `M` as a `T`. A closure (not a `fn` pointer) so a generic model
/// can make one accessor per element of a per-dimension array (`x[k]` for `k` in `0..2n`).
pub type Getter<M, T> = Arc<dyn Fn(&M) -> T + Send + Sync>;
/// Writes one variable of model `M` from a `T` (see [`Getter`]).
pub type Setter<M, T> = Arc<dyn for<'a> Fn(&mut M, T) + Send + Sync>;
/// Writes a String variable (the value is borrowed from the caller's C string).
pub type StrSetter<M> = Arc<dyn for<'a> Fn(&mut M, &'a str) + Send + Sync>;

/// How the runtime reads and writes one variable of model `M`.
///
/// Getters take `&M`: reading never changes a model (outputs that need work are prepared by
/// [`super::Model::update_outputs`] before a get). Setters are absent for variables the
/// environment may never set (calculated outputs).
pub enum Access<M> {
    /// An `fmi2Real`.
    Real(Getter<M, f64>, Option<Setter<M, f64>>),
    /// An `fmi2Integer`.
    Integer(Getter<M, i32>, Option<Setter<M, i32>>),
    /// An `fmi2Boolean`.
    Boolean(Getter<M, bool>, Option<Setter<M, bool>>),
    /// An `fmi2String`.
    String(Getter<M, String>, Option<StrSetter<M>>),
}

impl<M> Access<M> {
    /// The FMI base type of this accessor.
    pub fn base_type(&self) -> BaseType {
        match self {
            Access::Real(..) => BaseType::Real,
            Access::Integer(..) => BaseType::Integer,
            Access::Boolean(..) => BaseType::Boolean,
            Access::String(..) => BaseType::String,
        }
    }

    fn has_setter(&self) -> bool {
        match self {
            Access::Real(_, s) => s.is_some(),
            Access::Integer(_, s) => s.is_some(),
            Access::Boolean(_, s) => s.is_some(),
            Access::String(_, s) => s.is_some(),
        }
    }
}

/// One FMI variable of model `M`.
pub struct Variable<M> {
    /// Unique name (e.g. `theta`, `K1[1]`, `model.Jp`).
    pub name: Cow<'static, str>,
    /// One-line description for the XML and the HTML documentation.
    pub description: Cow<'static, str>,
    /// FMI causality.
    pub causality: Causality,
    /// FMI variability.
    pub variability: Variability,
    /// Explicit `initial` attribute, if any.
    pub initial: Option<Initial>,
    /// Unit name (Real only), declared in UnitDefinitions.
    pub unit: Option<Cow<'static, str>>,
    /// Names of the inputs an output depends on directly: `None` = may depend on all (attribute
    /// absent), `Some(&[])` = no direct feedthrough (`dependencies=""`).
    pub depends_on: Option<Vec<Cow<'static, str>>>,
    /// Accessors.
    pub access: Access<M>,
}

impl<M> Variable<M> {
    fn new(
        name: impl Into<Cow<'static, str>>,
        causality: Causality,
        variability: Variability,
        access: Access<M>,
    ) -> Self {
        Variable {
            name: name.into(),
            description: Cow::Borrowed(""),
            causality,
            variability,
            initial: None,
            unit: None,
            depends_on: None,
            access,
        }
    }

    /// A continuous Real input.
    pub fn real_input(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> f64 + Send + Sync + 'static,
        set: impl Fn(&mut M, f64) + Send + Sync + 'static,
    ) -> Self {
        Self::new(
            name,
            Causality::Input,
            Variability::Continuous,
            Access::Real(Arc::new(get), Some(Arc::new(set))),
        )
    }

    /// A Real parameter (fixed unless made [`tunable`](Self::tunable)).
    pub fn real_parameter(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> f64 + Send + Sync + 'static,
        set: impl Fn(&mut M, f64) + Send + Sync + 'static,
    ) -> Self {
        Self::new(
            name,
            Causality::Parameter,
            Variability::Fixed,
            Access::Real(Arc::new(get), Some(Arc::new(set))),
        )
    }

    /// An Integer parameter (fixed).
    pub fn integer_parameter(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> i32 + Send + Sync + 'static,
        set: impl Fn(&mut M, i32) + Send + Sync + 'static,
    ) -> Self {
        Self::new(
            name,
            Causality::Parameter,
            Variability::Fixed,
            Access::Integer(Arc::new(get), Some(Arc::new(set))),
        )
    }

    /// A Boolean parameter (fixed).
    pub fn boolean_parameter(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> bool + Send + Sync + 'static,
        set: impl Fn(&mut M, bool) + Send + Sync + 'static,
    ) -> Self {
        Self::new(
            name,
            Causality::Parameter,
            Variability::Fixed,
            Access::Boolean(Arc::new(get), Some(Arc::new(set))),
        )
    }

    /// A String parameter (fixed).
    pub fn string_parameter(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> String + Send + Sync + 'static,
        set: impl Fn(&mut M, &str) + Send + Sync + 'static,
    ) -> Self {
        Self::new(
            name,
            Causality::Parameter,
            Variability::Fixed,
            Access::String(Arc::new(get), Some(Arc::new(set))),
        )
    }

    /// A continuous Real output computed by the model (`initial="calculated"`, no start value).
    pub fn real_output(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> f64 + Send + Sync + 'static,
    ) -> Self {
        Self::new(
            name,
            Causality::Output,
            Variability::Continuous,
            Access::Real(Arc::new(get), None),
        )
    }

    /// A continuous Real output whose start value is its initial value (`initial="exact"`); the
    /// environment may set it before initialization ends (e.g. a plant's initial state).
    pub fn real_output_exact(
        name: impl Into<Cow<'static, str>>,
        get: impl Fn(&M) -> f64 + Send + Sync + 'static,
        set: impl Fn(&mut M, f64) + Send + Sync + 'static,
    ) -> Self {
        let mut v = Self::new(
            name,
            Causality::Output,
            Variability::Continuous,
            Access::Real(Arc::new(get), Some(Arc::new(set))),
        );
        v.initial = Some(Initial::Exact);
        v
    }

    /// Set the description.
    pub fn describe(mut self, description: impl Into<Cow<'static, str>>) -> Self {
        self.description = description.into();
        self
    }

    /// Set the unit.
    pub fn unit(mut self, unit: impl Into<Cow<'static, str>>) -> Self {
        self.unit = Some(unit.into());
        self
    }

    /// Make a parameter tunable (settable at communication points).
    pub fn tunable(mut self) -> Self {
        self.variability = Variability::Tunable;
        self
    }

    /// Declare the inputs this output depends on directly (empty = no direct feedthrough).
    pub fn depends_on<I, S>(mut self, inputs: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<Cow<'static, str>>,
    {
        self.depends_on = Some(inputs.into_iter().map(Into::into).collect());
        self
    }

    /// The effective `initial` (explicit, else the standard's default for the causality and
    /// variability).
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        match (self.causality, self.variability) {
            (Causality::Input | Causality::Independent, _) => None,
            (_, Variability::Constant) | (Causality::Parameter, _) => Some(Initial::Exact),
            (Causality::CalculatedParameter | Causality::Output | Causality::Local, _) => {
                Some(Initial::Calculated)
            }
        }
    }

    /// Whether the variable carries a start value in the XML.
    pub fn has_start(&self) -> bool {
        self.causality == Causality::Input
            || matches!(
                self.effective_initial(),
                Some(Initial::Exact | Initial::Approx)
            )
    }

    /// Whether the environment may set this variable in the given phase.
    ///
    /// FMI 2.0 §2.2.7: before and during initialization, variables with a start value (and
    /// inputs); afterwards only inputs and tunable parameters.
    pub fn settable(&self, phase: SetPhase) -> bool {
        if !self.access.has_setter() || self.variability == Variability::Constant {
            return false;
        }
        match phase {
            SetPhase::Instantiated | SetPhase::Initialization => self.has_start(),
            SetPhase::Stepping => {
                self.causality == Causality::Input
                    || (self.causality == Causality::Parameter
                        && self.variability == Variability::Tunable)
            }
        }
    }
}

/// The phases that decide which variables may be set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetPhase {
    /// After `fmi2Instantiate`, before `fmi2EnterInitializationMode`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    Initialization,
    /// After initialization (step complete).
    Stepping,
}
