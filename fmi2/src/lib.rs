//! FMI 2.0 co-simulation in Rust.
//!
//! - [`ffi`]: the C ABI types of the standard, shared by both sides.
//! - [`model_description`]: `modelDescription.xml` as typed structures, written by the slave side
//!   and read by the importer.
//! - [`slave`]: the runtime both of our FMUs are built on: a variable table, the FMI state
//!   machine, value-reference dispatch, logging, the panic guard, FMU state save/restore, and the
//!   [`export_fmu!`] macro that emits every `fmi2*` C symbol.
//! - [`import`]: the master side: open a `.fmu`, parse its description, load its binary and drive
//!   instances through a safe API.
//! - [`testing`]: open the `cdylib` of a test build as an FMU (for FMU crates' tests).
//!
//! [`import`] and [`testing`] need the feature `import` (zip, libloading, tempfile): an FMU
//! built on this crate links none of the importer.

pub mod ffi;
#[cfg(feature = "import")]
pub mod import;
pub mod model_description;
pub mod slave;
#[cfg(feature = "import")]
pub mod testing;
