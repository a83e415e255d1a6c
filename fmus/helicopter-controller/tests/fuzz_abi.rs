//! Randomized FMI call sequences, FMU state round trips and corrupted states through the C ABI
//! of the controller's binary (docs/design.md §4, robustness contract; issue 15). Bounded here (a
//! fixed seed, a few thousand calls); the `#[ignore]`d long runs take other seeds and many
//! more calls: `cargo xtask test --long` (or `cargo test -p helicopter-controller --test fuzz_abi --
//! --ignored`).

use fmi2::testing::call_fuzz::{
    Report, Target, call_sequences, corrupted_states, state_round_trips,
};
use helicopter_controller::fmi2_exports::meta;
use std::path::{Path, PathBuf};

/// The cdylib of this test build, checked to be fresh.
fn library() -> PathBuf {
    let xml = meta().xml.to_str().unwrap();
    drop(
        fmi2::testing::fmu_from_cdylib(
            Path::new(env!("CARGO_MANIFEST_DIR")),
            "helicopter_controller",
            "LearningController",
            xml,
            &[],
        )
        .unwrap(),
    );
    fmi2::testing::profile_dir().join("libhelicopter_controller.so")
}

fn run(seed: u64, sequences: usize, calls: usize, trials: usize) -> Report {
    let lib = library();
    let target = Target {
        library: &lib,
        description: &meta().description,
        resource_uri: None,
        fixed: &[],
    };
    let mut r = call_sequences(&target, seed, sequences, calls);
    r += state_round_trips(&target, seed, trials, &[]);
    r += corrupted_states(&target, seed, 10 * trials, &[]);
    eprintln!("LearningController, seed {seed}: {r:?}");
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
