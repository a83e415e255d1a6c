//! How the master's loop reaches its components: [`Ports`], with two implementations.
//!
//! - [`TraitPorts`]: every call through the [`Slave`] trait (any component: FMUs, mocks, …).
//! - [`DirectPorts`]: when every component is an FMU, the per-step calls go straight to the
//!   FMUs' C entry points ([`StepCalls`]). The trait path converts every status into a large
//!   `Result` in three layers (master, [`FmuSlave`](crate::fmu_slave::FmuSlave), importer), about
//!   80 instructions per call on top of the FMU's own work, measured with callgrind; a step of
//!   the helicopter makes six calls. A failure is a two-word [`StepFailure`] that the master
//!   turns into the full [`SlaveError`] (with the FMU's log) after leaving the loop.
//!
//! The master's exchange code is generic over [`Ports`], so both paths run the same logic.

use fmi2::import::{StepCalls, StepFailure};
use fmi2::model_description::BaseType;

use crate::slave::{Slave, SlaveError};

/// Typed scratch buffers of the exchange: one region per batch of values.
#[derive(Default)]
pub(crate) struct Buffers {
    pub(crate) real: Vec<f64>,
    pub(crate) integer: Vec<i32>,
    pub(crate) boolean: Vec<bool>,
}

impl Buffers {
    /// Reserve `n` slots of type `ty`; returns the offset of the first.
    pub(crate) fn alloc(&mut self, ty: BaseType, n: usize) -> usize {
        fn grow<T: Clone>(v: &mut Vec<T>, n: usize, zero: T) -> usize {
            let at = v.len();
            v.resize(at + n, zero);
            at
        }
        match ty {
            BaseType::Real => grow(&mut self.real, n, 0.0),
            BaseType::Integer => grow(&mut self.integer, n, 0),
            BaseType::Boolean => grow(&mut self.boolean, n, false),
            BaseType::String => unreachable!("String connections are refused by connect"),
        }
    }

    /// Copy `n` slots of type `ty` from offset `from` to offset `to`.
    pub(crate) fn copy_within(&mut self, ty: BaseType, from: usize, n: usize, to: usize) {
        match ty {
            BaseType::Real => self.real.copy_within(from..from + n, to),
            BaseType::Integer => self.integer.copy_within(from..from + n, to),
            BaseType::Boolean => self.boolean.copy_within(from..from + n, to),
            BaseType::String => {}
        }
    }
}

/// The calls the master's loop makes, on component `c` (an index into the master's
/// components). Values are read into and taken from `buffers` at `offset`, `vrs.len()` of them.
pub(crate) trait Ports {
    /// A failed call, turned into a [`SlaveError`] by the master after the loop.
    type Error;

    /// `fmi2Get*` of type `ty`.
    fn get(
        &mut self,
        c: usize,
        ty: BaseType,
        vrs: &[u32],
        buffers: &mut Buffers,
        offset: usize,
    ) -> Result<(), Self::Error>;

    /// `fmi2Set*` of type `ty`.
    fn set(
        &mut self,
        c: usize,
        ty: BaseType,
        vrs: &[u32],
        buffers: &Buffers,
        offset: usize,
    ) -> Result<(), Self::Error>;

    /// `fmi2GetReal` (the common case, without the type dispatch of [`get`](Self::get)).
    fn get_real(&mut self, c: usize, vrs: &[u32], out: &mut [f64]) -> Result<(), Self::Error>;

    /// `fmi2SetReal`.
    fn set_real(&mut self, c: usize, vrs: &[u32], values: &[f64]) -> Result<(), Self::Error>;

    /// `fmi2DoStep(t, h)`.
    fn do_step(&mut self, c: usize, t: f64, h: f64) -> Result<(), Self::Error>;

    /// How many components there are.
    fn count(&self) -> usize;
}

/// Every call through the [`Slave`] trait.
pub(crate) struct TraitPorts<'a, S: AsMut<dyn Slave + 'static>>(pub(crate) &'a mut [S]);

impl<S: AsMut<dyn Slave + 'static>> Ports for TraitPorts<'_, S> {
    type Error = SlaveError;

    fn get(
        &mut self,
        c: usize,
        ty: BaseType,
        vrs: &[u32],
        buffers: &mut Buffers,
        offset: usize,
    ) -> Result<(), SlaveError> {
        let s = self.0[c].as_mut();
        let n = vrs.len();
        match ty {
            BaseType::Real => s.get_real(vrs, &mut buffers.real[offset..offset + n]),
            BaseType::Integer => s.get_integer(vrs, &mut buffers.integer[offset..offset + n]),
            BaseType::Boolean => s.get_boolean(vrs, &mut buffers.boolean[offset..offset + n]),
            BaseType::String => Ok(()),
        }
    }

    fn set(
        &mut self,
        c: usize,
        ty: BaseType,
        vrs: &[u32],
        buffers: &Buffers,
        offset: usize,
    ) -> Result<(), SlaveError> {
        let s = self.0[c].as_mut();
        let n = vrs.len();
        match ty {
            BaseType::Real => s.set_real(vrs, &buffers.real[offset..offset + n]),
            BaseType::Integer => s.set_integer(vrs, &buffers.integer[offset..offset + n]),
            BaseType::Boolean => s.set_boolean(vrs, &buffers.boolean[offset..offset + n]),
            BaseType::String => Ok(()),
        }
    }

    fn get_real(&mut self, c: usize, vrs: &[u32], out: &mut [f64]) -> Result<(), SlaveError> {
        self.0[c].as_mut().get_real(vrs, out)
    }

    fn set_real(&mut self, c: usize, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        self.0[c].as_mut().set_real(vrs, values)
    }

    fn do_step(&mut self, c: usize, t: f64, h: f64) -> Result<(), SlaveError> {
        self.0[c].as_mut().do_step(t, h)
    }

    fn count(&self) -> usize {
        self.0.len()
    }
}

/// The FMUs' C entry points, one [`StepCalls`] per component.
pub(crate) struct DirectPorts<'a>(pub(crate) Vec<StepCalls<'a>>);

impl Ports for DirectPorts<'_> {
    type Error = StepFailure;

    #[inline(always)]
    fn get(
        &mut self,
        c: usize,
        ty: BaseType,
        vrs: &[u32],
        buffers: &mut Buffers,
        offset: usize,
    ) -> Result<(), StepFailure> {
        let s = &self.0[c];
        let n = vrs.len();
        match ty {
            BaseType::Real => s.get_real(vrs, &mut buffers.real[offset..offset + n]),
            BaseType::Integer => s.get_integer(vrs, &mut buffers.integer[offset..offset + n]),
            BaseType::Boolean => s.get_boolean(vrs, &mut buffers.boolean[offset..offset + n]),
            BaseType::String => Ok(()),
        }
    }

    #[inline(always)]
    fn set(
        &mut self,
        c: usize,
        ty: BaseType,
        vrs: &[u32],
        buffers: &Buffers,
        offset: usize,
    ) -> Result<(), StepFailure> {
        let s = &self.0[c];
        let n = vrs.len();
        match ty {
            BaseType::Real => s.set_real(vrs, &buffers.real[offset..offset + n]),
            BaseType::Integer => s.set_integer(vrs, &buffers.integer[offset..offset + n]),
            BaseType::Boolean => s.set_boolean(vrs, &buffers.boolean[offset..offset + n]),
            BaseType::String => Ok(()),
        }
    }

    #[inline(always)]
    fn get_real(&mut self, c: usize, vrs: &[u32], out: &mut [f64]) -> Result<(), StepFailure> {
        self.0[c].get_real(vrs, out)
    }

    #[inline(always)]
    fn set_real(&mut self, c: usize, vrs: &[u32], values: &[f64]) -> Result<(), StepFailure> {
        self.0[c].set_real(vrs, values)
    }

    #[inline(always)]
    fn do_step(&mut self, c: usize, t: f64, h: f64) -> Result<(), StepFailure> {
        self.0[c].do_step(t, h)
    }

    fn count(&self) -> usize {
        self.0.len()
    }
}
