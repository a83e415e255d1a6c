//! Loading and unloading the controller's binary 1,000 times in one process leaves the heap flat
//! (each reload used to leak the model metadata, some 76 KB).

#![cfg(all(target_os = "linux", target_env = "gnu"))]

use helicopter_controller::fmi2_exports::meta;

#[test]
fn a_thousand_load_unload_cycles_keep_the_heap_flat() {
    fmi2::testing::load_cycles::assert_reloads_keep_the_heap_flat(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")),
        "helicopter_controller",
        "LearningController",
        meta().xml.to_str().unwrap(),
        meta().guid(),
    );
}
