//! End-to-end tests of the `orchestrator` binary on the real packaged FMUs
//! (`target/fmu/*.fmu`, built on demand by `common::fmu_dir`) and the reference runs of
//! docs/design.md §8.

mod common;

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{fmu, root};

fn reference(case: &str) -> PathBuf {
    let p = root().join("tests/data/reference").join(case);
    assert!(p.is_dir(), "reference data {} is missing", p.display());
    p
}

fn system() -> PathBuf {
    // Make sure the FMUs the .ssd points at exist (clear message otherwise).
    fmu("HelicopterPlant");
    fmu("LearningController");
    root().join("systems/helicopter.ssd")
}

fn orchestrator(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("start the orchestrator binary");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code().is_some(),
        "killed by a signal: {args:?}\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "panic: {args:?}\n{stderr}");
    out
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Expect failure with `code`, stderr containing every one of `wants`; returns stderr.
fn fails(args: &[&str], code: i32, wants: &[&str]) -> String {
    let out = orchestrator(args);
    let err = text(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(code),
        "exit code of {args:?}\nstdout: {}\nstderr: {err}",
        text(&out.stdout)
    );
    for w in wants {
        assert!(
            err.contains(w),
            "{w:?} missing from the message of {args:?}:\n{err}"
        );
    }
    err
}

fn succeeds(args: &[&str]) -> String {
    let out = orchestrator(args);
    assert!(
        out.status.success(),
        "{args:?} failed:\n{}\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

/// (header, rows) of a CSV.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let t = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = t.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|f| f.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// Run the helicopter system for 25 s and compare every 10 ms reference row.
fn parity(case: &str, learning: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.csv");
    succeeds(&[
        "run",
        system().to_str().unwrap(),
        "--stop-time",
        "25",
        "--step-size",
        "0.001",
        "--param",
        &format!("controller.learning={learning}"),
        "--output",
        out.to_str().unwrap(),
        "-q",
    ]);
    let (oh, ours) = csv(&out);
    let (rh, refs) = csv(&reference(case).join("trajectory.csv"));
    assert_eq!(ours.len(), 25_001, "rows k = 0 … N");
    assert_eq!(ours.last().unwrap()[0], 25.0, "final row at t_end");
    // (reference column, our column, shift in steps, tolerance)
    let pairs: &[(&str, &str, usize, f64)] = &[
        ("theta", "plant.theta", 0, 1e-9),
        ("psi", "plant.psi", 0, 1e-9),
        ("dtheta", "plant.dtheta", 0, 1e-9),
        ("dpsi", "plant.dpsi", 0, 1e-9),
        ("theta_ref", "controller.theta_d", 0, 1e-12),
        ("psi_ref", "controller.psi_d", 0, 1e-12),
        ("Vp", "controller.Vp", 0, 1e-6),
        ("Vy", "controller.Vy", 0, 1e-6),
        ("fhat1", "controller.fhat_theta", 0, 1e-6),
        ("fhat2", "controller.fhat_psi", 0, 1e-6),
        // docs/design.md §8: the reference's learning signals of row k are ours at t_k + h.
        ("J_hat", "controller.J_hat", 1, 1e-8),
        ("phi", "controller.phi", 1, 1e-8),
        ("residual_norm", "controller.residual_norm", 1, 1e-8),
    ];
    let mut report = Vec::new();
    for &(r, o, shift, tol) in pairs {
        let (ri, oi) = (col(&rh, r), col(&oh, o));
        let mut max = 0.0f64;
        for (j, row) in refs.iter().enumerate() {
            let k = 10 * j;
            assert!((ours[k][0] - row[0]).abs() < 1e-9, "time of row {k}");
            max = max.max((ours[k + shift][oi] - row[ri]).abs());
        }
        report.push(format!("{r} {max:.2e}"));
        assert!(max <= tol, "{case}: {r} deviates by {max:e} > {tol:e}");
    }
    eprintln!("{case}: max |ours − reference|: {}", report.join(", "));
}

#[test]
fn run_reproduces_the_reference_with_learning_on() {
    parity("default_on", "true");
}

#[test]
fn run_reproduces_the_reference_with_learning_off() {
    parity("default_off", "false");
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn compare_writes_csvs_metrics_plots_and_reproduces_the_reference_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("results");
    let stdout = succeeds(&[
        "compare",
        system().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    for w in [
        "metric",
        "learning off",
        "learning on",
        "rms_err_theta_deg",
        "final_J_hat",
    ] {
        assert!(
            stdout.contains(w),
            "{w:?} missing from the table:\n{stdout}"
        );
    }
    eprintln!("{stdout}");
    for f in ["learning_on.csv", "learning_off.csv", "metrics.json"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    for f in ["states.png", "inputs.png", "critic.png", "rbf_centres.png"] {
        let bytes = fs::read(out.join(f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{f} is a PNG");
        assert!(
            bytes.len() > 20_000,
            "{f} has content ({} bytes)",
            bytes.len()
        );
    }
    let ours = json(&out.join("metrics.json"));
    for (case, key) in [
        ("default_on", "learning_on"),
        ("default_off", "learning_off"),
    ] {
        let reference = json(&reference(case).join("metrics.json"));
        let mine = &ours[key];
        let mut compared = 0;
        let mut worst = (0.0f64, String::new());
        for (k, v) in reference.as_object().unwrap() {
            if k.starts_with("wall_s") || mine.get(k).is_none() {
                continue;
            }
            let pairs: Vec<(f64, f64)> = match (v, &mine[k]) {
                (serde_json::Value::Number(a), serde_json::Value::Number(b)) => {
                    vec![(a.as_f64().unwrap(), b.as_f64().unwrap())]
                }
                (serde_json::Value::Array(a), serde_json::Value::Array(b)) => a
                    .iter()
                    .zip(b)
                    .map(|(a, b)| (a.as_f64().unwrap(), b.as_f64().unwrap()))
                    .collect(),
                _ => continue,
            };
            for (a, b) in pairs {
                let rel = if a == 0.0 {
                    b.abs()
                } else {
                    ((a - b) / a).abs()
                };
                assert!(
                    rel <= 1e-3,
                    "{case} {k}: reference {a}, ours {b} (relative {rel:e})"
                );
                if rel > worst.0 {
                    worst = (rel, k.clone());
                }
            }
            compared += 1;
        }
        assert!(compared >= 20, "{case}: only {compared} metrics compared");
        eprintln!(
            "{case}: {compared} metrics, worst relative deviation {:.2e} ({})",
            worst.0, worst.1
        );
    }
}

/// compare finds the plant and the controller by their variables, not by their names: the
/// helicopter system with its components renamed gives the same metric keys, and a system
/// without a learning controller is refused with a message saying what is missing.
#[test]
fn compare_discovers_renamed_components_and_refuses_a_system_without_a_controller() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fmus = common::fmu_dir();
    let ssd = fs::read_to_string(system())
        .unwrap()
        .replace("../target/fmu/", &format!("{}/", fmus.display()))
        .replace("\"plant\"", "\"heli\"")
        .replace("\"controller\"", "\"ctl\"");
    let renamed = d.join("renamed.ssd");
    fs::write(&renamed, ssd).unwrap();
    let out = d.join("out");
    let stdout = succeeds(&[
        "compare",
        renamed.to_str().unwrap(),
        "--stop-time",
        "1",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(stdout.contains("rms_err_psi_deg"), "{stdout}");
    let m = json(&out.join("metrics.json"));
    let mut keys: Vec<&str> = m["learning_on"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort();
    let mut want = vec![
        "n_steps",
        "dt",
        "T",
        "rms_err_theta_deg",
        "rms_err_psi_deg",
        "max_abs_err_theta_deg",
        "max_abs_err_psi_deg",
        "rms_err_theta_deg_last5s",
        "rms_err_psi_deg_last5s",
        "max_abs_err_theta_deg_last5s",
        "max_abs_err_psi_deg_last5s",
        "rms_Vp",
        "rms_Vy",
        "max_abs_Vp",
        "max_abs_Vy",
        "frac_steps_u_saturated",
        "frac_steps_constraint_violated",
        "mean_residual_norm_last5s",
        "mean_residual_norm_all",
        "final_J_hat",
        "final_phi",
        "final_state_at_T",
        "final_f_hat",
        "wall_s",
        "wall_s_per_step",
    ];
    want.sort();
    assert_eq!(keys, want);
    assert_eq!(m["learning_off"]["n_steps"], serde_json::json!(1000));
    assert_eq!(
        m["learning_on"]["final_state_at_T"]
            .as_array()
            .unwrap()
            .len(),
        4
    );

    let plant = fmu("HelicopterPlant");
    fails(
        &[
            "compare",
            plant.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        2,
        &[
            "compare needs a plant and a learning controller: no component has outputs J_hat, \
           phi, residual_norm",
        ],
    );
    fails(
        &["compare", renamed.to_str().unwrap(), "--controller", "heli"],
        2,
        &["\"heli\" does not have the outputs J_hat, phi, residual_norm"],
    );
    // SYSTEM is required: no environment is assumed.
    fails(&["compare"], 2, &["SYSTEM"]);
}

/// pack-ssp writes target/ssp/<the .ssd's stem>.ssp by default.
#[test]
fn pack_ssp_names_its_default_output_after_the_system() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .args(["pack-ssp", system().to_str().unwrap()])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(dir.path().join("target/ssp/helicopter.ssp").is_file());
}

#[test]
fn info_shows_model_capabilities_and_variables() {
    let out = succeeds(&["info", fmu("LearningController").to_str().unwrap()]);
    for w in [
        "LearningController",
        "canGetAndSetFMUstate",
        "network_file",
        "mismatch.Kyy",
        "depends on",
        "String",
    ] {
        assert!(out.contains(w), "{w:?} missing:\n{out}");
    }
    // Vp depends directly on the state inputs.
    let vp = out
        .lines()
        .find(|l| l.trim_start().starts_with("Vp "))
        .unwrap();
    assert!(vp.contains("theta") && vp.contains("dpsi"), "{vp}");
    let out = succeeds(&["info", fmu("HelicopterPlant").to_str().unwrap()]);
    let theta = out
        .lines()
        .find(|l| l.trim_start().starts_with("theta "))
        .unwrap();
    assert!(theta.ends_with("none"), "no feedthrough: {theta}");
}

#[test]
fn validate_finds_no_problem_in_our_fmus_and_systems() {
    for p in [fmu("HelicopterPlant"), fmu("LearningController"), system()] {
        let out = succeeds(&["validate", p.to_str().unwrap()]);
        assert!(out.contains("no problems found"), "{out}");
    }
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("h.ssp");
    succeeds(&[
        "pack-ssp",
        system().to_str().unwrap(),
        "--out",
        ssp.to_str().unwrap(),
    ]);
    let out = succeeds(&["validate", ssp.to_str().unwrap()]);
    assert!(out.contains("no problems found"), "{out}");
}

/// A copy of a real FMU with entries changed: `edit(name, bytes)` returns the new entry (or
/// None to drop it); `extra` entries are added.
fn modified_fmu(
    dir: &Path,
    model: &str,
    file: &str,
    edit: impl Fn(&str, Vec<u8>) -> Option<(String, Vec<u8>)>,
    extra: &[(&str, &[u8])],
) -> PathBuf {
    let mut src = zip::ZipArchive::new(fs::File::open(fmu(model)).unwrap()).unwrap();
    let out = dir.join(file);
    let mut dst = zip::ZipWriter::new(fs::File::create(&out).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    for i in 0..src.len() {
        let mut e = src.by_index(i).unwrap();
        let name = e.name().to_owned();
        if e.is_dir() {
            continue;
        }
        let mut bytes = Vec::new();
        e.read_to_end(&mut bytes).unwrap();
        if let Some((n, b)) = edit(&name, bytes) {
            dst.start_file(n, opts).unwrap();
            dst.write_all(&b).unwrap();
        }
    }
    for (n, b) in extra {
        dst.start_file(*n, opts).unwrap();
        dst.write_all(b).unwrap();
    }
    dst.finish().unwrap();
    out
}

fn edit_xml(f: impl Fn(String) -> String) -> impl Fn(&str, Vec<u8>) -> Option<(String, Vec<u8>)> {
    move |name, bytes| {
        if name == "modelDescription.xml" {
            Some((
                name.to_owned(),
                f(String::from_utf8(bytes).unwrap()).into_bytes(),
            ))
        } else {
            Some((name.to_owned(), bytes))
        }
    }
}

#[test]
fn validate_lists_every_problem_of_a_broken_fmu() {
    let dir = tempfile::tempdir().unwrap();
    // Two inputs sharing a value reference, and an input without a start value.
    let broken = modified_fmu(
        dir.path(),
        "HelicopterPlant",
        "broken.fmu",
        edit_xml(|x| {
            x.replacen(r#"valueReference="1""#, r#"valueReference="0""#, 1)
                .replacen(
                    r#"<Real unit="N.m" start="0"/>"#,
                    r#"<Real unit="N.m"/>"#,
                    1,
                )
        }),
        &[],
    );
    let out = orchestrator(&["validate", broken.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let problems: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("problem:"))
        .collect();
    assert!(problems.len() >= 2, "every problem listed:\n{stdout}");
    assert!(text(&out.stderr).contains("problems found"));
}

#[test]
fn bad_fmu_files_fail_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let out_csv = s(&d.join("out.csv"));
    let run = |p: &Path, wants: &[&str]| {
        fails(
            &["run", &s(p), "-o", &out_csv, "--stop-time", "0.01"],
            1,
            wants,
        );
        // validate reports it too, and exits non-zero
        let v = orchestrator(&["validate", &s(p)]);
        assert_eq!(v.status.code(), Some(1), "validate {}", p.display());
    };
    // Missing file.
    run(&d.join("missing.fmu"), &["missing.fmu", "no such file"]);
    // Not a zip.
    let not_zip = d.join("text.fmu");
    fs::write(&not_zip, "hello").unwrap();
    run(&not_zip, &["text.fmu", "not a zip"]);
    // A zip without modelDescription.xml.
    let no_md = modified_fmu(
        d,
        "HelicopterPlant",
        "nomd.fmu",
        |n, b| (n != "modelDescription.xml").then(|| (n.to_owned(), b)),
        &[],
    );
    run(&no_md, &["modelDescription.xml"]);
    // Malformed XML.
    let bad_xml = modified_fmu(
        d,
        "HelicopterPlant",
        "badxml.fmu",
        edit_xml(|x| x.replace("</ModelVariables>", "")),
        &[],
    );
    run(&bad_xml, &["modelDescription.xml", "line"]);
    // Missing binary.
    let no_bin = modified_fmu(
        d,
        "HelicopterPlant",
        "nobin.fmu",
        |n, b| (!n.starts_with("binaries/")).then(|| (n.to_owned(), b)),
        &[],
    );
    run(&no_bin, &["binaries/linux64/HelicopterPlant.so"]);
    // GUID mismatch: the FMU refuses to instantiate.
    let guid = modified_fmu(
        d,
        "HelicopterPlant",
        "guid.fmu",
        edit_xml(|x| {
            let start = x.find("guid=\"").unwrap() + 6;
            let end = start + x[start..].find('"').unwrap();
            format!(
                "{}{{00000000-0000-0000-0000-000000000000}}{}",
                &x[..start],
                &x[end..]
            )
        }),
        &[],
    );
    run(&guid, &["fmi2Instantiate"]);
    // A `../` entry: refused, nothing written outside the temporary directory.
    let sentinel = std::env::temp_dir().join("orchestrator-escape-test.txt");
    let _ = fs::remove_file(&sentinel);
    let escape = modified_fmu(
        d,
        "HelicopterPlant",
        "escape.fmu",
        |n, b| Some((n.to_owned(), b)),
        &[(
            "../../../../../../../../tmp/orchestrator-escape-test.txt",
            b"escaped",
        )],
    );
    run(&escape, &["escape.fmu"]);
    assert!(
        !sentinel.exists(),
        "an entry escaped the extraction directory"
    );
    assert!(!d.join("orchestrator-escape-test.txt").exists());
}

fn write_ssd(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(
        &p,
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="t"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="t">
{body}
  </ssd:System>
</ssd:SystemStructureDescription>
"#
        ),
    )
    .unwrap();
    p
}

#[test]
fn bad_systems_and_arguments_fail_with_a_clear_message_and_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plant = fmu("HelicopterPlant");
    let ctrl = fmu("LearningController");
    let out_csv = d.join("out.csv");
    let o = out_csv.to_str().unwrap();
    // A connection to an unknown variable.
    let unknown = write_ssd(
        d,
        "unknown.ssd",
        &format!(
            r#"    <ssd:Elements>
      <ssd:Component name="plant" source="{}"/>
      <ssd:Component name="controller" source="{}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="thetaa" endElement="controller" endConnector="theta"/>
    </ssd:Connections>"#,
            plant.display(),
            ctrl.display()
        ),
    );
    let u = unknown.to_str().unwrap();
    fails(
        &["run", u, "-o", o],
        1,
        &[
            "unknown.ssd:",
            "plant.thetaa → controller.theta",
            "\"thetaa\"",
            "did you mean \"theta\"",
        ],
    );
    let v = orchestrator(&["validate", u]);
    assert_eq!(v.status.code(), Some(1));
    assert!(text(&v.stdout).contains("thetaa"), "{}", text(&v.stdout));
    // An algebraic loop: two controllers feeding each other (Vp depends directly on theta).
    let looped = write_ssd(
        d,
        "loop.ssd",
        &format!(
            r#"    <ssd:Elements>
      <ssd:Component name="c1" source="{0}"/>
      <ssd:Component name="c2" source="{0}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="c1" startConnector="Vp" endElement="c2" endConnector="theta"/>
      <ssd:Connection startElement="c2" startConnector="Vp" endElement="c1" endConnector="theta"/>
    </ssd:Connections>"#,
            ctrl.display()
        ),
    );
    let l = looped.to_str().unwrap();
    fails(
        &["run", l, "-o", o],
        1,
        &["algebraic loop", "c1.Vp", "c2.theta", "c2.Vp", "c1.theta"],
    );
    let v = orchestrator(&["validate", l]);
    assert_eq!(v.status.code(), Some(1));
    assert!(text(&v.stdout).contains("algebraic loop"));
    // … which Jacobi accepts (the loop is broken by its one-step delay).
    succeeds(&[
        "run",
        l,
        "-o",
        o,
        "--stop-time",
        "0.01",
        "--algorithm",
        "jacobi",
        "-q",
    ]);

    // --param problems are usage errors (exit code 2).
    let s = system();
    let s = s.to_str().unwrap();
    fails(
        &["run", s, "-o", o, "-p", "controller.nope=1"],
        2,
        &["controller.nope", "has no variable"],
    );
    fails(
        &["run", s, "-o", o, "-p", "nobody.theta=1"],
        2,
        &["no component \"nobody\""],
    );
    fails(
        &["run", s, "-o", o, "-p", "controller.mismatch.M=heavy"],
        2,
        &["Real", "\"heavy\""],
    );
    fails(
        &["run", s, "-o", o, "-p", "controller.Nc=3.5"],
        2,
        &["Integer"],
    );
    fails(
        &["run", s, "-o", o, "-p", "controller.learning=yes"],
        2,
        &["Boolean", "true or false"],
    );
    fails(
        &["run", s, "-o", o, "-p", "controller.Vp=1"],
        2,
        &["cannot be set"],
    );
    fails(
        &["run", s, "-o", o, "-p", "no_equals_sign"],
        2,
        &["component.variable=value"],
    );
    fails(
        &["run", s, "-o", o, "--output-interval", "0.0015"],
        2,
        &["multiple of the step size"],
    );
    fails(
        &["run", s, "-o", o, "--stop-time", "1.0005"],
        2,
        &["whole number of steps"],
    );
    fails(&["run"], 2, &["Usage"]);
    fails(&["frobnicate"], 2, &["frobnicate"]);
}

#[test]
fn an_fmu_failure_stops_the_run_and_keeps_the_rows_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let err = fails(
        &[
            "run",
            system().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--step-size",
            "0.002",
            "-p",
            "plant.max_internal_steps=1",
        ],
        1,
        &[
            "component \"plant\"",
            "fmi2DoStep",
            "fmi2Discard",
            "t = 0.0",
            "max_internal_steps",
            "last log messages",
        ],
    );
    // The run did not complete: its rows are in out.csv.partial (named), out.csv is absent.
    let partial = orchestrator::output::partial_path(&out);
    assert!(
        err.contains(partial.to_str().unwrap()),
        "names the results file: {err}"
    );
    assert!(!out.exists());
    let (header, rows) = csv(&partial);
    assert_eq!(header[0], "time");
    assert_eq!(
        rows.len(),
        1,
        "row t = 0 was written before the failing step"
    );
}

/// `--timing-json` writes the run's timing: the loop, the finishing of the results after it,
/// initialization and the whole command, each a part of the next; the CSV is complete.
#[test]
fn timing_json_splits_the_run_into_its_parts() {
    let dir = tempfile::tempdir().unwrap();
    let (out, timing) = (dir.path().join("r.csv"), dir.path().join("t.json"));
    succeeds(&[
        "-q",
        "run",
        system().to_str().unwrap(),
        "--stop-time",
        "2",
        "-o",
        out.to_str().unwrap(),
        "--timing-json",
        timing.to_str().unwrap(),
    ]);
    let t = json(&timing);
    let get = |k: &str| t[k].as_f64().unwrap_or_else(|| panic!("no {k} in {t}"));
    assert_eq!(t["steps"], 2000);
    let (loop_s, finish_s, init_s, total_s) = (
        get("loop_s"),
        get("finish_s"),
        get("init_s"),
        get("total_s"),
    );
    assert!(loop_s > 0.0 && finish_s >= 0.0 && init_s > 0.0, "{t}");
    assert!(loop_s + finish_s + init_s <= total_s, "{t}");
    assert!(
        (get("us_per_step") - loop_s * 1e6 / 2000.0).abs() < 1e-9,
        "{t}"
    );
    let (_, rows) = csv(&out);
    assert_eq!(
        rows.len(),
        2001,
        "every row written once the command returns"
    );
}

#[test]
fn a_single_fmu_runs_alone_with_its_default_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plant.csv");
    succeeds(&[
        "run",
        fmu("HelicopterPlant").to_str().unwrap(),
        "--stop-time",
        "1",
        "-p",
        "Vp=2",
        "-p",
        "HelicopterPlant.Vy=-1.5",
        "-p",
        "theta_0=0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    let (h, rows) = csv(&out);
    assert_eq!(
        &h[..3],
        ["time", "HelicopterPlant.theta", "HelicopterPlant.psi"]
    );
    assert_eq!(rows.len(), 1001, "step 1 ms from the DefaultExperiment");
    assert_eq!(rows[0][1], 0.1, "start value override");
    assert!(rows[1000][2] != 0.0, "inputs applied");
    // --output-interval thins the rows.
    succeeds(&[
        "run",
        fmu("HelicopterPlant").to_str().unwrap(),
        "--stop-time",
        "1",
        "--output-interval",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    let (_, rows) = csv(&out);
    assert_eq!(rows.len(), 11);
    assert_eq!(rows[10][0], 1.0);
}

#[test]
fn a_packed_ssp_runs_like_its_ssd_and_jacobi_differs_from_gauss_seidel() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ssp = d.join("helicopter.ssp");
    let out = succeeds(&[
        "pack-ssp",
        system().to_str().unwrap(),
        "--out",
        ssp.to_str().unwrap(),
    ]);
    assert!(out.contains("resources/HelicopterPlant.fmu"), "{out}");
    let run = |src: &Path, csv_name: &str, extra: &[&str]| -> PathBuf {
        let p = d.join(csv_name);
        let mut args = vec![
            "run",
            src.to_str().unwrap(),
            "--stop-time",
            "2",
            "-o",
            p.to_str().unwrap(),
            "-q",
        ];
        args.extend_from_slice(extra);
        succeeds(&args);
        p
    };
    let a = run(&system(), "ssd.csv", &[]);
    let b = run(&ssp, "ssp.csv", &[]);
    assert_eq!(
        fs::read(&a).unwrap(),
        fs::read(&b).unwrap(),
        "the .ssp and the .ssd give identical results"
    );
    let j = run(&system(), "jacobi.csv", &["--algorithm", "jacobi"]);
    let (h, gs) = csv(&a);
    let (_, jac) = csv(&j);
    let th = col(&h, "plant.theta");
    let max = gs
        .iter()
        .zip(&jac)
        .map(|(x, y)| (x[th] - y[th]).abs())
        .fold(0.0, f64::max);
    eprintln!("Jacobi vs Gauss–Seidel over 2 s: max |Δθ| = {max:.3e} rad");
    assert!(max > 1e-6, "a one-step delay changes the trajectory");
    assert!(max < 0.1, "but only slightly at h = 1 ms ({max})");
    // Row 0: under Jacobi the plant's inputs at t_0 come from the controller's initialization
    // outputs, which equal the Gauss–Seidel ones at t_0.
    assert_eq!(gs[0], jac[0]);
}

/// Standard output closed before the summary line: no panic, no message, exit code 141 (as a
/// tool killed by SIGPIPE; it was 0 before, which hid every broken pipe), the results complete.
#[test]
fn output_into_a_closed_pipe_ends_quietly_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let out_csv = dir.path().join("out.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .arg("run")
        .arg(system())
        .args(["--stop-time", "0.05", "--output"])
        .arg(&out_csv)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end before the run prints its summary line: that write gets EPIPE.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
    assert_eq!(stderr, "");
    assert_eq!(csv(&out_csv).1.len(), 51, "the results are complete");
}
