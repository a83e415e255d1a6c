//! `modelDescription.xml` as typed Rust structures.
//!
//! One set of types serves both sides: the slave runtime builds a [`ModelDescription`] from an
//! FMU's variable table and [`write`](mod@write)s it; the importer [`read`](mod@read)s an FMU's XML into the same types.

pub mod limits;
pub mod read;
pub mod write;

pub use read::{ReadError, parse};
pub use write::to_xml;

/// The root `fmiModelDescription` element.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// `fmiVersion`, always `"2.0"` for FMUs this crate writes.
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`: the instantiation token the FMU checks in `fmi2Instantiate`.
    pub guid: String,
    /// `description`.
    pub description: Option<String>,
    /// `author`.
    pub author: Option<String>,
    /// `version` of the model.
    pub version: Option<String>,
    /// `copyright`.
    pub copyright: Option<String>,
    /// `license`.
    pub license: Option<String>,
    /// `generationTool`.
    pub generation_tool: Option<String>,
    /// `generationDateAndTime`.
    pub generation_date_and_time: Option<String>,
    /// `variableNamingConvention` (`flat` or `structured`).
    pub variable_naming_convention: Option<String>,
    /// `numberOfEventIndicators`.
    pub number_of_event_indicators: Option<u32>,
    /// The `CoSimulation` element, if the FMU supports co-simulation.
    pub co_simulation: Option<CoSimulation>,
    /// `ModelExchange` model identifier, if the FMU supports model exchange (not used by us).
    pub model_exchange_identifier: Option<String>,
    /// Unit names declared in `UnitDefinitions`.
    pub units: Vec<String>,
    /// `LogCategories`.
    pub log_categories: Vec<LogCategory>,
    /// `DefaultExperiment`.
    pub default_experiment: Option<DefaultExperiment>,
    /// `ModelVariables`, in document order (ModelStructure indices are 1-based into this list).
    pub model_variables: Vec<ScalarVariable>,
    /// `ModelStructure`.
    pub model_structure: ModelStructure,
}

/// The `CoSimulation` element and its capability flags.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoSimulation {
    /// `modelIdentifier`: the shared library's file stem and the C symbol prefix.
    pub model_identifier: String,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `canInterpolateInputs`.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`.
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (sic, as spelled by the standard).
    pub can_run_asynchronuously: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`.
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`.
    pub provides_directional_derivative: bool,
}

/// One `Category` of `LogCategories`.
#[derive(Debug, Clone, PartialEq)]
pub struct LogCategory {
    /// Category name, e.g. `logStatusError`.
    pub name: String,
    /// Human-readable description.
    pub description: Option<String>,
}

/// The `DefaultExperiment` element.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DefaultExperiment {
    /// `startTime` in seconds.
    pub start_time: Option<f64>,
    /// `stopTime` in seconds.
    pub stop_time: Option<f64>,
    /// `tolerance`.
    pub tolerance: Option<f64>,
    /// `stepSize` in seconds.
    pub step_size: Option<f64>,
}

/// `causality` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    /// `parameter`: set by the environment, constant during a run (unless tunable).
    Parameter,
    /// `calculatedParameter`: computed from parameters during initialization.
    CalculatedParameter,
    /// `input`: set by the environment at every communication point.
    Input,
    /// `output`: read by the environment.
    Output,
    /// `local`: internal, visible for inspection only (the default).
    Local,
    /// `independent`: the independent variable (time).
    Independent,
}

/// `variability` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    /// `constant`: never changes.
    Constant,
    /// `fixed`: fixed after initialization.
    Fixed,
    /// `tunable`: may change at communication points.
    Tunable,
    /// `discrete`: changes only at events/communication points.
    Discrete,
    /// `continuous`: may change at any time (the default, Real only).
    Continuous,
}

/// `initial` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    /// `exact`: initialized with its start value.
    Exact,
    /// `approx`: start value is an iteration guess.
    Approx,
    /// `calculated`: computed by the FMU from other variables; has no start value.
    Calculated,
}

/// The type element of a `ScalarVariable` and its start value.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableType {
    /// `<Real>`.
    Real {
        /// `start`.
        start: Option<f64>,
        /// `unit`.
        unit: Option<String>,
        /// `declaredType`.
        declared_type: Option<String>,
        /// `min`.
        min: Option<f64>,
        /// `max`.
        max: Option<f64>,
        /// `nominal`.
        nominal: Option<f64>,
        /// `derivative`: 1-based index of the state this is the derivative of.
        derivative: Option<u32>,
    },
    /// `<Integer>`.
    Integer {
        /// `start`.
        start: Option<i32>,
        /// `declaredType`.
        declared_type: Option<String>,
        /// `min`.
        min: Option<i32>,
        /// `max`.
        max: Option<i32>,
    },
    /// `<Boolean>`.
    Boolean {
        /// `start`.
        start: Option<bool>,
        /// `declaredType`.
        declared_type: Option<String>,
    },
    /// `<String>`.
    String {
        /// `start`.
        start: Option<String>,
        /// `declaredType`.
        declared_type: Option<String>,
    },
    /// `<Enumeration>` (read only; never written by our FMUs).
    Enumeration {
        /// `start`.
        start: Option<i32>,
        /// `declaredType` (required for enumerations).
        declared_type: Option<String>,
    },
}

/// The four FMI 2.0 base types used for value references and get/set functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaseType {
    /// `fmi2Real` (f64).
    Real,
    /// `fmi2Integer` (i32); enumerations are accessed as integers.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`.
    String,
}

impl VariableType {
    /// The base type through which this variable is read and written.
    pub fn base_type(&self) -> BaseType {
        match self {
            VariableType::Real { .. } => BaseType::Real,
            VariableType::Integer { .. } | VariableType::Enumeration { .. } => BaseType::Integer,
            VariableType::Boolean { .. } => BaseType::Boolean,
            VariableType::String { .. } => BaseType::String,
        }
    }

    /// Whether a `start` attribute is present.
    pub fn has_start(&self) -> bool {
        match self {
            VariableType::Real { start, .. } => start.is_some(),
            VariableType::Integer { start, .. } | VariableType::Enumeration { start, .. } => {
                start.is_some()
            }
            VariableType::Boolean { start, .. } => start.is_some(),
            VariableType::String { start, .. } => start.is_some(),
        }
    }
}

/// One `ScalarVariable`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    /// `name`, unique within the model.
    pub name: String,
    /// `valueReference`, unique per base type.
    pub value_reference: u32,
    /// `description`.
    pub description: Option<String>,
    /// `causality` (default `local`).
    pub causality: Causality,
    /// `variability` (default `continuous`).
    pub variability: Variability,
    /// `initial`, if given explicitly.
    pub initial: Option<Initial>,
    /// The type element with its start value.
    pub kind: VariableType,
}

/// One `Unknown` of `ModelStructure`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    /// 1-based index into `ModelVariables`.
    pub index: usize,
    /// `dependencies`: `None` when the attribute is absent (may depend on all knowns),
    /// `Some(vec![])` when it is present and empty (depends on no known).
    pub dependencies: Option<Vec<usize>>,
    /// `dependenciesKind`, as written (one per dependency), when present.
    pub dependencies_kind: Option<Vec<String>>,
}

/// The `ModelStructure` element.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelStructure {
    /// `Outputs`.
    pub outputs: Vec<Unknown>,
    /// `Derivatives`.
    pub derivatives: Vec<Unknown>,
    /// `InitialUnknowns`.
    pub initial_unknowns: Vec<Unknown>,
}

impl ModelDescription {
    /// The variable with this name, if any.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.iter().find(|v| v.name == name)
    }

    /// The 1-based ModelVariables index of the variable with this name, if any.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.model_variables
            .iter()
            .position(|v| v.name == name)
            .map(|i| i + 1)
    }
}
