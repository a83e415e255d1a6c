//! Compiles the importer's C shim (`csrc/logger.c`): the variadic `fmi2CallbackLogger`, which
//! stable Rust cannot define. Plain C with the `cc` crate; no bindgen, no libclang.

fn main() {
    println!("cargo:rerun-if-changed=csrc/logger.c");
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_IMPORT").is_none() {
        return; // only the importer (feature `import`) calls the shim
    }
    cc::Build::new()
        .file("csrc/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("fmi2_import_logger");
}
