//! The FMI 2.0 co-simulation state machine (standard §4.2.4): which function may be called in
//! which state. One table, consulted by every exported function before it does anything.

use serde::{Deserialize, Serialize};
use std::fmt;

/// States of a co-simulation slave. (`stepInProgress` and `stepCanceled` never occur: our steps
/// are synchronous.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum InstanceState {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Initialized; the last step (if any) succeeded.
    StepComplete,
    /// The last `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    /// After `fmi2Terminate`.
    Terminated,
    /// A function returned `fmi2Error`.
    Error,
    /// A function returned `fmi2Fatal` (e.g. a caught panic).
    Fatal,
}

impl InstanceState {
    /// Every state, in declaration order.
    pub const ALL: [InstanceState; 7] = [
        InstanceState::Instantiated,
        InstanceState::InitializationMode,
        InstanceState::StepComplete,
        InstanceState::StepFailed,
        InstanceState::Terminated,
        InstanceState::Error,
        InstanceState::Fatal,
    ];
}

impl fmt::Display for InstanceState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            InstanceState::Instantiated => "Instantiated",
            InstanceState::InitializationMode => "InitializationMode",
            InstanceState::StepComplete => "StepComplete",
            InstanceState::StepFailed => "StepFailed",
            InstanceState::Terminated => "Terminated",
            InstanceState::Error => "Error",
            InstanceState::Fatal => "Fatal",
        })
    }
}

/// The exported functions, grouped by their row of the state table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    /// `fmi2SetDebugLogging`.
    SetDebugLogging,
    /// `fmi2SetupExperiment`.
    SetupExperiment,
    /// `fmi2EnterInitializationMode`.
    EnterInitializationMode,
    /// `fmi2ExitInitializationMode`.
    ExitInitializationMode,
    /// `fmi2Terminate`.
    Terminate,
    /// `fmi2Reset`.
    Reset,
    /// `fmi2GetReal` and the other getters.
    Get,
    /// `fmi2SetReal` and the other setters.
    Set,
    /// `fmi2GetFMUstate`, `fmi2SetFMUstate`, `fmi2FreeFMUstate` and the serialization functions.
    FmuState,
    /// `fmi2DoStep`.
    DoStep,
    /// `fmi2GetStatus` and its typed variants.
    GetStatus,
    /// Functions this FMU does not provide (directional derivatives, input derivatives, cancel).
    Unsupported,
}

impl InstanceState {
    /// Whether `call` is allowed in this state.
    pub fn allows(self, call: Call) -> bool {
        use InstanceState::*;
        match call {
            // Reset is our recovery path from any state (docs/design.md §4), Fatal included: it
            // rebuilds the model from its start values.
            Call::Reset => true,
            Call::SetDebugLogging => self != Fatal,
            Call::SetupExperiment | Call::EnterInitializationMode => self == Instantiated,
            Call::ExitInitializationMode => self == InitializationMode,
            Call::Terminate => matches!(self, StepComplete | StepFailed),
            Call::Get => matches!(
                self,
                InitializationMode | StepComplete | StepFailed | Terminated | Error
            ),
            Call::Set => matches!(self, Instantiated | InitializationMode | StepComplete),
            Call::FmuState => !matches!(self, Fatal),
            Call::DoStep => self == StepComplete,
            Call::GetStatus => matches!(self, StepComplete | StepFailed | Terminated),
            Call::Unsupported => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn do_step_only_after_initialization() {
        assert!(!InstanceState::Instantiated.allows(Call::DoStep));
        assert!(!InstanceState::InitializationMode.allows(Call::DoStep));
        assert!(InstanceState::StepComplete.allows(Call::DoStep));
        assert!(!InstanceState::Terminated.allows(Call::DoStep));
        assert!(!InstanceState::Error.allows(Call::DoStep));
    }

    #[test]
    fn reset_is_always_allowed_and_get_is_not_before_initialization() {
        for s in InstanceState::ALL {
            assert!(s.allows(Call::Reset), "{s}");
        }
        assert!(!InstanceState::Instantiated.allows(Call::Get));
        assert!(!InstanceState::Fatal.allows(Call::Get));
    }
}
