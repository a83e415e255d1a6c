//! The stepping loop makes no heap allocation per step (docs/design.md §5): a
//! counting global allocator sees the same number of allocations for a short and a four times
//! longer run of the real helicopter system, for both algorithms, with the in-memory series and the
//! CSV writer as observers. (The FMUs' own allocations go through their own allocators and
//! are not counted: what is measured is the master, the importer and the observers.)

mod common;

use fmi2::testing::{CountingAllocator, allocations_on_this_thread};

use orchestrator::master::{Algorithm, RunSettings};
use orchestrator::results::{CsvWriter, TimeSeries};
use orchestrator::system::LoadedSystem;

/// Counts the allocations of the loop's thread.
#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Allocations made by the loop's thread in one run of `stop` seconds (h = 1 ms).
fn allocations(scenario: &LoadedSystem, algorithm: Algorithm, stop: f64) -> usize {
    let mut master = scenario.build(algorithm, &[], false).unwrap();
    let exp = RunSettings {
        start: 0.0,
        stop,
        step: 1e-3,
        tolerance: None,
    };
    let mut series = TimeSeries::new();
    let mut csv = CsvWriter::new(std::io::sink(), 1);
    let dir = tempfile::tempdir().unwrap();
    let mut file = CsvWriter::create(&dir.path().join("r.csv"), 1).unwrap();
    let before = allocations_on_this_thread();
    let r = master.run(&exp, &mut [&mut series, &mut csv, &mut file]);
    let during = allocations_on_this_thread() - before;
    r.unwrap();
    assert_eq!(series.len() as f64, stop * 1e3 + 1.0);
    during as usize
}

#[test]
fn a_step_allocates_nothing() {
    let scenario = LoadedSystem::load(&common::helicopter_system()).unwrap();
    for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let short = allocations(&scenario, algorithm, 0.5);
        let long = allocations(&scenario, algorithm, 2.0);
        assert_eq!(
            short, long,
            "{algorithm}: {short} allocations in 500 steps, {long} in 2000: the loop allocates"
        );
        eprintln!("{algorithm}: {short} allocations per run, none per step");
    }
}
