//! Packaging one built `cdylib` into a `.fmu` (a zip with the FMI 2.0 layout).

use crate::{FmuCrate, root};
use anyhow::{Context, Result, bail};
use std::ffi::{CStr, c_char};
use std::io::Write;
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;

/// Call one of the binary's text exports (`fmi2rsModelDescription`, `fmi2rsDocumentation`).
fn exported_text(lib: &libloading::Library, symbol: &str, so: &Path) -> Result<String> {
    // SAFETY: the symbol is one of our own exports, `extern "C" fn() -> *const c_char`, which
    // returns a pointer into a process-lifetime static (or NULL on failure).
    unsafe {
        let f: libloading::Symbol<unsafe extern "C" fn() -> *const c_char> = lib
            .get(symbol.as_bytes())
            .with_context(|| format!("{} does not export {symbol}", so.display()))?;
        let p = f();
        if p.is_null() {
            bail!("{symbol} of {} returned NULL", so.display());
        }
        Ok(CStr::from_ptr(p).to_str()?.to_owned())
    }
}

/// The bytes to ship: the library without its debug line tables (the release profile keeps
/// them for profiling; they triple the size and every importer extracts the binary on load).
/// Falls back to the library as built when binutils' `strip` is not installed.
fn shipped_binary(so: &Path, out_dir: &Path) -> Result<Vec<u8>> {
    let stripped = out_dir.join(format!(
        "{}.stripped",
        so.file_name()
            .context("library path without a file name")?
            .to_string_lossy()
    ));
    let ok = std::process::Command::new("strip")
        .arg("--strip-debug")
        .arg("-o")
        .arg(&stripped)
        .arg(so)
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    let path = if ok { stripped.as_path() } else { so };
    if !ok {
        eprintln!(
            "note: `strip` not available, packaging {} with its debug info",
            so.display()
        );
    }
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let _ = std::fs::remove_file(&stripped);
    Ok(bytes)
}

/// Write `<out_dir>/<modelIdentifier>.fmu` from the built library `so`.
pub fn package_fmu(fmu: &FmuCrate, so: &Path, out_dir: &Path) -> Result<PathBuf> {
    // SAFETY: loading our own freshly built FMU library; its initializers are Rust statics
    // only (no code runs at load time).
    let lib = unsafe { libloading::Library::new(so) }
        .with_context(|| format!("cannot load {}", so.display()))?;
    let xml = exported_text(&lib, "fmi2rsModelDescription", so)?;
    let html = exported_text(&lib, "fmi2rsDocumentation", so)?;
    let needle = format!("modelIdentifier=\"{}\"", fmu.model_identifier);
    if !xml.contains(&needle) {
        bail!(
            "{}: modelDescription.xml does not declare {needle}",
            so.display()
        );
    }
    let binary = shipped_binary(so, out_dir)?;

    let path = out_dir.join(format!("{}.fmu", fmu.model_identifier));
    let tmp = path.with_extension("fmu.partial");
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    zip.start_file("modelDescription.xml", opts)?;
    zip.write_all(xml.as_bytes())?;
    zip.add_directory("binaries/", opts)?;
    zip.add_directory("binaries/linux64/", opts)?;
    zip.start_file(
        format!("binaries/linux64/{}.so", fmu.model_identifier),
        opts.unix_permissions(0o755),
    )?;
    zip.write_all(&binary)?;
    zip.add_directory("documentation/", opts)?;
    zip.start_file("documentation/index.html", opts)?;
    zip.write_all(html.as_bytes())?;
    zip.add_directory("resources/", opts)?;
    for r in &fmu.resources {
        let src = root().join(r);
        let name = Path::new(r)
            .file_name()
            .context("resource without a file name")?
            .to_string_lossy();
        let data = std::fs::read(&src).with_context(|| format!("reading {}", src.display()))?;
        zip.start_file(format!("resources/{name}"), opts)?;
        zip.write_all(&data)?;
    }
    zip.finish()?;
    std::fs::rename(&tmp, &path)?;
    Ok(path)
}
