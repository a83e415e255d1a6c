//! No heap allocation per communication step inside the FMU, through its exported C functions
//! (this test binary links the FMU crate, so a counting global allocator sees the FMU's code).

use fmi2::ffi::*;
use fmi2::testing::{CountingAllocator, allocations_on_this_thread};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

use helicopter_controller::fmi2_exports::*;

fn vr(name: &str) -> u32 {
    meta()
        .description
        .model_variables
        .iter()
        .find(|v| v.name == name)
        .unwrap()
        .value_reference
}

#[test]
fn a_sampled_step_allocates_nothing() {
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let guid = std::ffi::CString::new(meta().guid()).unwrap();
    let inputs = ["theta", "psi", "dtheta", "dpsi"].map(vr);
    let outputs = ["Vp", "Vy", "fhat_theta", "J_hat"].map(vr);
    let mut out = [0.0; 4];
    // SAFETY: valid arguments; the instance is freed at the end.
    unsafe {
        let c = fmi2Instantiate(
            c"c".as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2EnterInitializationMode(c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2Status::fmi2OK);
        let mut step = |k: usize| {
            let x = [0.01 * (k as f64).sin(), 0.02, 0.1, -0.1];
            assert_eq!(
                fmi2SetReal(c, inputs.as_ptr(), 4, x.as_ptr()),
                fmi2Status::fmi2OK
            );
            assert_eq!(
                fmi2GetReal(c, outputs.as_ptr(), 4, out.as_mut_ptr()),
                fmi2Status::fmi2OK
            );
            assert_eq!(fmi2DoStep(c, k as f64 * 1e-3, 1e-3, 1), fmi2Status::fmi2OK);
        };
        for k in 0..10 {
            step(k);
        }
        let before = allocations_on_this_thread();
        for k in 10..2010 {
            step(k);
        }
        let during = allocations_on_this_thread() - before;
        fmi2FreeInstance(c);
        assert_eq!(during, 0, "allocations in 2000 steps");
    }
    assert!(out.iter().all(|v| v.is_finite()));
}
