//! Randomized FMI call sequences, FMU state round trips and corrupted states through the C ABI
//! of the plant's binary (docs/design.md §4, robustness contract; issue 15). Bounded here (a
//! fixed seed, a few thousand calls); the `#[ignore]`d long runs take other seeds and many
//! more calls: `cargo xtask test --long` (or `cargo test -p helicopter-plant --test fuzz_abi --
//! --ignored`).

use fmi2::testing::call_fuzz::{
    Param, Report, Target, call_sequences, corrupted_states, state_round_trips,
};
use helicopter_plant::fmi2_exports::meta;
use std::path::{Path, PathBuf};

/// The cdylib of this test build, checked to be fresh.
fn library() -> PathBuf {
    let xml = meta().xml.to_str().unwrap();
    drop(
        fmi2::testing::fmu_from_cdylib(
            Path::new(env!("CARGO_MANIFEST_DIR")),
            "helicopter_plant",
            "HelicopterPlant",
            xml,
            &[],
        )
        .unwrap(),
    );
    fmi2::testing::profile_dir().join("libhelicopter_plant.so")
}

fn vr(name: &str) -> u32 {
    meta()
        .description
        .model_variables
        .iter()
        .find(|v| v.name == name)
        .unwrap()
        .value_reference
}

fn run(seed: u64, sequences: usize, calls: usize, trials: usize) -> Report {
    let lib = library();
    let target = Target {
        library: &lib,
        description: &meta().description,
        resource_uri: None,
        // A step may spend its whole budget of internal steps (an atol of 5e-324 at a zero
        // state makes the integrator take the smallest steps): 10,000,000 by default, seconds
        // each in a debug build; 20,000 keeps a sequence short and still tests the budget.
        fixed: &[Param::Integer(vr("max_internal_steps"), 20_000)],
    };
    let mut r = call_sequences(&target, seed, sequences, calls);
    r += state_round_trips(&target, seed, trials, &[]);
    r += corrupted_states(&target, seed, 10 * trials, &[]);
    eprintln!("HelicopterPlant, seed {seed}: {r:?}");
    r
}

#[test]
fn random_call_sequences_keep_the_contract() {
    let r = run(0x15a, 12, 150, 30);
    assert!(
        r.calls > 3000 && r.refused > 100 && r.round_trips == 60,
        "{r:?}"
    );
    assert_eq!(r.corrupted_refused, 300);
}

#[test]
#[ignore = "long: 400 sequences of 500 calls, 1,000 round trips, 10,000 corrupted states"]
fn random_call_sequences_keep_the_contract_long() {
    for seed in 1..=4 {
        run(seed, 100, 500, 250);
    }
}
