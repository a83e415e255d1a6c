//! [`FmuSlave`]: the [`Slave`] trait over an FMI 2.0 co-simulation instance of
//! [`fmi2::import`].

use fmi2::import::{ErrorStatus, FmiError, Fmu, FmuInstance, FmuState, ImportError};

use crate::slave::{FailStatus, Slave, SlaveDescription, SlaveError, SlaveResult};

/// How many of the FMU's most recent log messages an error quotes.
pub const ERROR_LOG_LINES: usize = 8;

/// One instance of an FMU, driven as a [`Slave`].
pub struct FmuSlave {
    instance: FmuInstance,
    info: SlaveDescription,
    states: Vec<Option<FmuState>>,
}

impl FmuSlave {
    /// Instantiate `fmu` as `instance_name` (`fmi2Instantiate`, co-simulation). With
    /// `debug_logging` the FMU is asked to log everything (to the `log` crate, target `fmu`);
    /// errors are logged either way.
    pub fn new(fmu: &Fmu, instance_name: &str, debug_logging: bool) -> Result<Self, ImportError> {
        let instance = fmu.instantiate(instance_name, debug_logging)?;
        Ok(FmuSlave {
            info: SlaveDescription::from_description(fmu.model_description()),
            instance,
            states: Vec::new(),
        })
    }

    /// The underlying instance.
    pub fn instance(&mut self) -> &mut FmuInstance {
        &mut self.instance
    }
}

/// Convert an importer error into the master's form (function, status, detail, last log lines).
pub fn slave_error(e: FmiError) -> SlaveError {
    let status = match e.status {
        ErrorStatus::Discard => FailStatus::Discard,
        ErrorStatus::Error => FailStatus::Error,
        ErrorStatus::Fatal => FailStatus::Fatal,
        ErrorStatus::Pending | ErrorStatus::Invalid(_) => FailStatus::Other,
    };
    let skip = e.log.len().saturating_sub(ERROR_LOG_LINES);
    SlaveError {
        function: e.function,
        status,
        message: e.detail.unwrap_or_default(),
        log: e.log[skip..].iter().map(ToString::to_string).collect(),
    }
}

fn ok<T>(r: Result<T, FmiError>) -> SlaveResult {
    r.map(|_| ()).map_err(slave_error)
}

impl Slave for FmuSlave {
    fn description(&self) -> &SlaveDescription {
        &self.info
    }

    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult {
        ok(self.instance.setup_experiment(tolerance, start, stop))
    }

    fn enter_initialization_mode(&mut self) -> SlaveResult {
        ok(self.instance.enter_initialization_mode())
    }

    fn exit_initialization_mode(&mut self) -> SlaveResult {
        ok(self.instance.exit_initialization_mode())
    }

    #[inline]
    fn do_step(&mut self, t: f64, h: f64) -> SlaveResult {
        ok(self.instance.do_step(t, h, true))
    }

    fn terminate(&mut self) -> SlaveResult {
        ok(self.instance.terminate())
    }

    fn reset(&mut self) -> SlaveResult {
        ok(self.instance.reset())
    }

    #[inline]
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> SlaveResult {
        ok(self.instance.get_real(vrs, values))
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> SlaveResult {
        ok(self.instance.get_integer(vrs, values))
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> SlaveResult {
        ok(self.instance.get_boolean(vrs, values))
    }

    fn get_string(&mut self, vrs: &[u32], values: &mut [String]) -> SlaveResult {
        let got = self.instance.get_string(vrs).map_err(slave_error)?;
        for (slot, v) in values.iter_mut().zip(got) {
            *slot = v;
        }
        Ok(())
    }

    #[inline]
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult {
        ok(self.instance.set_real(vrs, values))
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult {
        ok(self.instance.set_integer(vrs, values))
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult {
        ok(self.instance.set_boolean(vrs, values))
    }

    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult {
        ok(self.instance.set_string(vrs, values))
    }

    fn save_state(&mut self) -> SlaveResult<usize> {
        let s = self.instance.get_fmu_state().map_err(slave_error)?;
        self.states.push(Some(s));
        Ok(self.states.len() - 1)
    }

    fn restore_state(&mut self, state: usize) -> SlaveResult {
        match self.states.get(state) {
            Some(Some(s)) => ok(self.instance.set_fmu_state(s)),
            _ => Err(SlaveError::new(
                "fmi2SetFMUstate",
                FailStatus::NotCalled,
                format!("no saved state {state}"),
            )),
        }
    }

    fn release_state(&mut self, state: usize) -> SlaveResult {
        match self.states.get_mut(state).and_then(Option::take) {
            Some(s) => ok(self.instance.free_fmu_state(s)),
            None => Ok(()),
        }
    }
}
