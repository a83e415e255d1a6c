//! Loading and unloading the plant's binary 1,000 times in one process leaves the heap flat
//! (issue 15 item 7: each reload used to leak the model metadata, some 26 KB).

#![cfg(all(target_os = "linux", target_env = "gnu"))]

use fmi2::testing::load_cycles::load_unload_cycles;
use helicopter_plant::fmi2_exports::meta;

/// Allowed heap growth over the 1,000 measured cycles: 131 bytes a cycle, 200 times less than
/// the metadata table that used to leak per cycle (26 KB), and above the one-off growth of the
/// allocator's and the dynamic loader's own bookkeeping, which settles during the warm-up
/// (measured for the controller: 94 KB after 5 warm-up cycles, 17 KB after 50, 2 KB after 200,
/// the same after 1,000 or 3,000 measured cycles: not a leak).
const BOUND: i64 = 128 * 1024;
/// Cycles before the measurement starts.
const WARM_UP: usize = 50;

#[test]
fn a_thousand_load_unload_cycles_keep_the_heap_flat() {
    // The freshness check of the cdylib lives in `fmu_from_cdylib`; open it once for that.
    let lib = fmi2::testing::profile_dir().join("libhelicopter_plant.so");
    let xml = meta().xml.to_str().unwrap();
    let fmu = fmi2::testing::fmu_from_cdylib(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")),
        "helicopter_plant",
        "HelicopterPlant",
        xml,
        &[],
    )
    .unwrap();
    drop(fmu);
    let report = load_unload_cycles(&lib, meta().guid(), WARM_UP, 1000).unwrap();
    eprintln!(
        "HelicopterPlant: {} cycles, heap {} -> {} bytes ({:+} bytes, {:.1} per cycle)",
        report.cycles,
        report.heap_before,
        report.heap_after,
        report.growth(),
        report.growth() as f64 / report.cycles as f64
    );
    assert!(
        report.growth() < BOUND,
        "heap grew by {} bytes over {} cycles",
        report.growth(),
        report.cycles
    );
}
