//! End-to-end tests of `orchestrator sweep` and `orchestrator merge` on the real packaged FMUs
//! (`target/fmu/*.fmu`, built on demand by `common::fmu_dir`): parity with `run` + the metrics code,
//! independence of `--jobs` and of sharding, failing scenarios, and merge's checks.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use orchestrator::environment::Environment;
use orchestrator::metrics::{self, MetricsSpec};
use orchestrator::results::TimeSeries;
use orchestrator::sweep::{self, MonteCarlo};
use orchestrator::system::{LoadedSystem, ParamOverride};

mod common;
use common::root;

fn system() -> PathBuf {
    common::helicopter_system()
}

/// The summary's metric columns of the helicopter system, exactly those it had before the
/// orchestrator discovered them from the FMUs.
const HELICOPTER_COLUMNS: [&str; 27] = [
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
    "final_theta",
    "final_psi",
    "final_dtheta",
    "final_dpsi",
    "final_fhat_theta",
    "final_fhat_psi",
];

/// The helicopter system's discovered shape.
fn environment(scenario: &LoadedSystem) -> Environment {
    Environment::of_system(scenario, None, None).unwrap()
}

#[test]
fn the_helicopter_shape_is_discovered_from_its_fmus() {
    let scenario = LoadedSystem::load(&system()).unwrap();
    let env = environment(&scenario);
    assert_eq!(
        (env.plant.as_str(), env.controller.as_str()),
        ("plant", "controller")
    );
    let names = |v: &[orchestrator::environment::Signal]| {
        v.iter().map(|s| s.name.clone()).collect::<Vec<_>>()
    };
    assert_eq!(names(&env.positions), ["theta", "psi"]);
    assert_eq!(names(&env.states), ["theta", "psi", "dtheta", "dpsi"]);
    assert_eq!(names(&env.inputs), ["Vp", "Vy"]);
    assert_eq!(env.estimates, ["theta", "psi"]);
    assert_eq!(metrics::column_names(&env), HELICOPTER_COLUMNS);
    let spec = MetricsSpec::for_scenario(&scenario, &[], &env);
    assert_eq!(
        (spec.u_max, spec.kb.as_slice()),
        (50.0, [0.5, 1.6].as_slice())
    );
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

fn expect_code(args: &[&str], code: i32) -> (String, String) {
    let out = orchestrator(args);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert_eq!(
        out.status.code(),
        Some(code),
        "exit code of {args:?}\nstdout: {stdout}\nstderr: {stderr}"
    );
    (stdout, stderr)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A summary as (header, rows of cells), parsed with the csv crate.
fn read_summary(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

/// The summary's text with the timing column (`wall_s`, the last one) cut off every line.
fn without_timing(path: &Path) -> String {
    let (header, _) = read_summary(path);
    assert_eq!(
        header.last().map(String::as_str),
        Some(sweep::TIMING_COLUMN)
    );
    let mut r = csv::Reader::from_path(path).unwrap();
    let mut w = csv::Writer::from_writer(Vec::new());
    let h = r.headers().unwrap().clone();
    w.write_record(h.iter().take(h.len() - 1)).unwrap();
    for rec in r.records() {
        let rec = rec.unwrap();
        w.write_record(rec.iter().take(rec.len() - 1)).unwrap();
    }
    String::from_utf8(w.into_inner().unwrap()).unwrap()
}

/// Raw bytes of a file with the last field of every line removed (the raw form of
/// `without_timing`, for byte-for-byte comparisons; valid as long as no field holds a newline).
fn raw_without_last_field(path: &Path) -> String {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| &l[..l.rfind(',').unwrap()])
        .collect::<Vec<_>>()
        .join("\n")
}

fn cell<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    &row[i]
}

const TABLE: &str = "\
# a few scenarios around the original one
name,controller.mismatch.M,controller.mismatch.Jp,controller.mismatch.Kyy,controller.learning
nominal,,,,
off,,,,false
heavy,1.5,0.15,,true
light,0.9,,0.6,false
";

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, body).unwrap();
    p
}

/// Every scenario of a sweep gets exactly (bit for bit) the metrics of `run` with the same
/// parameters followed by the metrics code: on one worker, so instances are reset between
/// scenarios, and the kept results equal `run`'s CSV byte for byte.
#[test]
fn a_sweep_gives_exactly_the_metrics_of_run_for_each_scenario() {
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let table = write(dir.path(), "scenarios.csv", TABLE);
    let out = dir.path().join("sweep");
    let (stdout, _) = expect_code(
        &[
            "sweep",
            s(&sys),
            "--scenarios",
            s(&table),
            "--jobs",
            "1",
            "--stop-time",
            "1",
            "--keep-results",
            "--out",
            s(&out),
        ],
        0,
    );
    assert!(stdout.contains("4 ok, 0 failed"), "{stdout}");
    let (header, rows) = read_summary(&out.join("summary.csv"));
    let expected_header: Vec<String> = sweep::summary_header(
        &TABLE
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .skip(1)
            .map(str::to_owned)
            .collect::<Vec<_>>(),
        &HELICOPTER_COLUMNS.map(str::to_owned),
    );
    assert_eq!(header, expected_header);
    assert_eq!(rows.len(), 4);
    let scenario = LoadedSystem::load(&sys).unwrap();
    let params = &header[4..8];
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(cell(&header, row, "index"), i.to_string());
        assert_eq!(cell(&header, row, "status"), "ok", "{row:?}");
        assert_eq!(cell(&header, row, "error"), "");
        let name = cell(&header, row, "name");
        let mut args = vec![
            "run".to_owned(),
            s(&sys).to_owned(),
            "--stop-time".into(),
            "1".into(),
            "-q".into(),
        ];
        let mut overrides = Vec::new();
        for (p, v) in params.iter().zip(&row[4..8]) {
            if !v.is_empty() {
                args.push("--param".into());
                args.push(format!("{p}={v}"));
                overrides.push(ParamOverride::parse(&format!("{p}={v}")).unwrap());
            }
        }
        let csv = dir.path().join(format!("run-{name}.csv"));
        args.push("-o".into());
        args.push(s(&csv).into());
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        expect_code(&argv, 0);
        assert_eq!(
            fs::read(&csv).unwrap(),
            fs::read(out.join(format!("{name}.csv"))).unwrap(),
            "{name}: the sweep's kept results differ from run's"
        );
        let series = TimeSeries::read_csv(&csv).unwrap();
        let spec = MetricsSpec::for_scenario(&scenario, &overrides, &environment(&scenario));
        let m = metrics::compute(&series, &spec).unwrap();
        for (key, value) in m.columns() {
            let got: f64 = cell(&header, row, &key).parse().unwrap();
            assert_eq!(
                got.to_bits(),
                value.to_bits(),
                "{name}: {key} = {got:e} in the summary, {value:e} from run + metrics"
            );
        }
        assert!(cell(&header, row, "wall_s").parse::<f64>().unwrap() > 0.0);
    }
    // Learning makes a difference, and the overrides were applied.
    let rms = |r: usize| {
        cell(&header, &rows[r], "rms_err_theta_deg")
            .parse::<f64>()
            .unwrap()
    };
    assert!(rms(0) != rms(1) && rms(0) != rms(2));
}

/// The summary does not depend on the number of workers, and three shards merged equal the
/// unsharded summary byte for byte apart from the timing column.
#[test]
fn results_do_not_depend_on_jobs_or_sharding() {
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let mut body =
        String::from("name,controller.mismatch.M,controller.mismatch.Jy,controller.learning\n");
    for i in 0..7 {
        body.push_str(&format!(
            "s{i},{},{},{}\n",
            1.0 + 0.05 * i as f64,
            0.2 + 0.02 * i as f64,
            i % 3 != 0
        ));
    }
    // A failing scenario (an unparsable value) is part of the summary like any other.
    body.push_str("broken,fast,,true\n");
    let table = write(dir.path(), "scenarios.csv", &body);
    // The broken scenario (index 7) fails its sweep: exit code 1 where it runs.
    let run = |jobs: &str, shard: Option<&str>, out: &Path| {
        let code = if shard.is_none_or(|s| s == "2/3") {
            1
        } else {
            0
        };
        let mut args = vec![
            "-q",
            "sweep",
            s(&sys),
            "--scenarios",
            s(&table),
            "--jobs",
            jobs,
            "--stop-time",
            "0.5",
            "--out",
            s(out),
        ];
        if let Some(sh) = shard {
            args.extend(["--shard", sh]);
        }
        expect_code(&args, code)
    };
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    run("1", None, &one);
    run("2", None, &two);
    let unsharded = one.join("summary.csv");
    assert_eq!(
        raw_without_last_field(&unsharded),
        raw_without_last_field(&two.join("summary.csv")),
        "--jobs 1 and --jobs 2 differ"
    );
    let shards = dir.path().join("shards");
    let mut files = Vec::new();
    for k in 1..=3 {
        let sh = format!("{k}/3");
        run(if k == 2 { "1" } else { "2" }, Some(&sh), &shards);
        let f = shards.join(format!("summary.shard-{k}-of-3.csv"));
        let (_, rows) = read_summary(&f);
        let idx: Vec<usize> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
        assert!(idx.iter().all(|i| i % 3 == k - 1), "shard {k}: {idx:?}");
        files.push(f);
    }
    assert!(!shards.join("summary.csv").exists());
    let merged = dir.path().join("merged.csv");
    // Shards in any order.
    let (stdout, _) = expect_code(
        &[
            "merge",
            s(&files[2]),
            s(&files[0]),
            s(&files[1]),
            "--out",
            s(&merged),
            "--scenarios",
            s(&table),
        ],
        0,
    );
    assert!(stdout.contains("8 scenario(s), 1 failed"), "{stdout}");
    assert_eq!(
        raw_without_last_field(&merged),
        raw_without_last_field(&unsharded),
        "merged shards differ from the unsharded summary"
    );
    assert_eq!(without_timing(&merged), without_timing(&unsharded));
    let (header, rows) = read_summary(&merged);
    assert_eq!(cell(&header, &rows[7], "status"), "failed");
    assert!(cell(&header, &rows[7], "error").contains("controller.mismatch.M"));
}

/// A negative RBF width is refused by the controller: that scenario is reported as failed with
/// an error naming `bc`, an unparsable value likewise, and the others complete.
#[test]
fn a_bad_value_fails_its_scenario_only() {
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let table = write(
        dir.path(),
        "scenarios.csv",
        "name,controller.bc,controller.learning,controller.mismatch.M\n\
         first,,true,\n\
         negative_width,-1,true,\n\
         middle,,false,1.1\n\
         not_a_bool,,maybe,\n\
         last,,true,1.3\n",
    );
    let out = dir.path().join("out");
    let (stdout, stderr) = expect_code(
        &[
            "sweep",
            s(&sys),
            "--scenarios",
            s(&table),
            "--jobs",
            "1",
            "--stop-time",
            "0.2",
            "--out",
            s(&out),
        ],
        1,
    );
    assert!(stdout.contains("3 ok, 2 failed"), "{stdout}");
    assert!(stderr.contains("2 of 5 scenario(s) failed"), "{stderr}");
    let (header, rows) = read_summary(&out.join("summary.csv"));
    let status: Vec<&str> = rows.iter().map(|r| cell(&header, r, "status")).collect();
    assert_eq!(status, ["ok", "failed", "ok", "failed", "ok"]);
    let e = cell(&header, &rows[1], "error");
    assert!(e.contains("bc") && e.contains("-1"), "{e}");
    assert!(!e.contains('\n'), "one line: {e}");
    let e = cell(&header, &rows[3], "error");
    assert!(
        e.contains("controller.learning") && e.contains("maybe"),
        "{e}"
    );
    for r in [0, 2, 4] {
        assert_eq!(cell(&header, &rows[r], "error"), "");
        assert_eq!(cell(&header, &rows[r], "n_steps"), "200");
        assert!(
            cell(&header, &rows[r], "rms_err_theta_deg")
                .parse::<f64>()
                .is_ok()
        );
    }
    assert_eq!(cell(&header, &rows[1], "rms_err_theta_deg"), "");
    assert_eq!(cell(&header, &rows[1], "controller.bc"), "-1");
    // The scenario after a failed one (same worker, reset instances) is unaffected.
    let one = dir.path().join("one.csv");
    fs::write(
        &one,
        "name,controller.mismatch.M,controller.learning\nlast,1.3,true\n",
    )
    .unwrap();
    let alone = dir.path().join("alone");
    expect_code(
        &[
            "sweep",
            s(&sys),
            "--scenarios",
            s(&one),
            "--stop-time",
            "0.2",
            "--out",
            s(&alone),
        ],
        0,
    );
    let (h2, r2) = read_summary(&alone.join("summary.csv"));
    for key in HELICOPTER_COLUMNS {
        assert_eq!(
            cell(&h2, &r2[0], key),
            cell(&header, &rows[4], key),
            "{key}"
        );
    }
}

/// Mistakes in the table or the flags stop the sweep before anything runs, with exit code 2.
#[test]
fn bad_tables_and_flags_are_usage_errors() {
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let good = write(dir.path(), "good.csv", "name,controller.learning\na,true\n");
    let out = dir.path().join("out");
    let cases: &[(&str, &[&str], &[&str])] = &[
        (
            "name,controller.nope\na,1\n",
            &[],
            &["controller.nope", "no variable"],
        ),
        (
            "name,controller.Vp\na,1\n",
            &[],
            &["controller.Vp", "cannot be set"],
        ),
        ("x,controller.bc\na,1\n", &[], &["no \"name\" column"]),
        (
            "name,controller.bc\na,1\na,2\n",
            &[],
            &["\"a\" is used twice"],
        ),
        (
            "name,controller.bc\na,1\n",
            &["--shard", "4/3"],
            &["--shard", "4/3"],
        ),
        ("name,controller.bc\na,1\n", &["--jobs", "0"], &["--jobs"]),
        (
            "name,controller.bc\na,1\n",
            &["--param", "controller.bc=x"],
            &["controller.bc"],
        ),
    ];
    for (i, (body, extra, wants)) in cases.iter().enumerate() {
        let t = write(dir.path(), &format!("t{i}.csv"), body);
        let mut args = vec![
            "sweep",
            s(&sys),
            "--scenarios",
            s(&t),
            "--stop-time",
            "0.1",
            "--out",
            s(&out),
        ];
        args.extend(extra.iter());
        let (_, stderr) = expect_code(&args, 2);
        for w in *wants {
            assert!(
                stderr.contains(w),
                "case {i}: {w:?} missing from:\n{stderr}"
            );
        }
        assert!(
            !out.join("summary.csv").exists(),
            "case {i} wrote a summary"
        );
    }
    // A missing table is an error of the files (exit code 1).
    expect_code(
        &[
            "sweep",
            s(&sys),
            "--scenarios",
            "/nonexistent.csv",
            "--out",
            s(&out),
        ],
        1,
    );
    let _ = good;
}

fn summary_text(columns: &[&str], rows: &[(usize, &str)]) -> String {
    let cols: Vec<String> = columns.iter().map(|c| (*c).to_owned()).collect();
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(sweep::summary_header(
        &cols,
        &HELICOPTER_COLUMNS.map(str::to_owned),
    ))
    .unwrap();
    for (i, name) in rows {
        let mut r = vec![
            i.to_string(),
            (*name).to_owned(),
            "ok".into(),
            String::new(),
        ];
        r.extend(cols.iter().map(|_| "1".to_owned()));
        r.extend(HELICOPTER_COLUMNS.iter().map(|_| "0.5".to_owned()));
        r.push("0.01".into());
        w.write_record(r).unwrap();
    }
    String::from_utf8(w.into_inner().unwrap()).unwrap()
}

/// merge refuses summaries with different columns, a scenario twice, a missing scenario, and a
/// file that is not a summary, each with a message saying what is wrong (exit code 1).
#[test]
fn merge_rejects_mismatched_columns_duplicates_and_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = write(
        d,
        "a.csv",
        &summary_text(&["controller.bc"], &[(0, "x"), (2, "z")]),
    );
    let b = write(d, "b.csv", &summary_text(&["controller.bc"], &[(1, "y")]));
    let other = write(
        d,
        "other.csv",
        &summary_text(&["controller.Kb"], &[(1, "y")]),
    );
    let dup = write(
        d,
        "dup.csv",
        &summary_text(&["controller.bc"], &[(1, "y"), (2, "z")]),
    );
    let gap = write(d, "gap.csv", &summary_text(&["controller.bc"], &[(3, "w")]));
    let junk = write(d, "junk.csv", "time,plant.theta\n0.0,1.0\n");
    let out = d.join("merged.csv");
    let o = s(&out);
    let (stdout, _) = expect_code(&["merge", s(&b), s(&a), "-o", o], 0);
    assert!(stdout.contains("3 scenario(s), 0 failed"), "{stdout}");
    let merged = fs::read_to_string(&out).unwrap();
    let names: Vec<&str> = merged
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(names, ["x", "y", "z"]);
    let cases: &[(&[&Path], &[&str])] = &[
        (
            &[&a, &other],
            &["different columns", "controller.bc", "controller.Kb"],
        ),
        (&[&a, &dup], &["index 2", "appears twice"]),
        (&[&a, &b, &b], &["index 1", "appears twice"]),
        (&[&a], &["missing: 1"]),
        (&[&a, &b, &gap], &[]),
        (&[&junk], &["not a sweep summary"]),
    ];
    for (files, wants) in cases {
        let mut args = vec!["merge"];
        args.extend(files.iter().map(|p| s(p)));
        args.extend(["-o", o]);
        if wants.is_empty() {
            expect_code(&args, 0); // 0, 1, 2, 3: complete
            continue;
        }
        let (_, stderr) = expect_code(&args, 1);
        for w in *wants {
            assert!(
                stderr.contains(w),
                "{files:?}: {w:?} missing from:\n{stderr}"
            );
        }
    }
    // With the scenario table, a missing tail and a wrong name are found too.
    let table = write(d, "t.csv", "name,controller.bc\nx,1\ny,1\nz,1\nw,1\n");
    let (_, stderr) = expect_code(
        &["merge", s(&a), s(&b), "-o", o, "--scenarios", s(&table)],
        1,
    );
    assert!(stderr.contains("missing: 3"), "{stderr}");
    let renamed = write(d, "t2.csv", "name,controller.bc\nx,1\nq,1\nz,1\n");
    let (_, stderr) = expect_code(
        &["merge", s(&a), s(&b), "-o", o, "--scenarios", s(&renamed)],
        1,
    );
    assert!(
        stderr.contains("\"y\"") && stderr.contains("\"q\""),
        "{stderr}"
    );
}

/// The shipped Monte Carlo table is what the generator makes with the documented settings, and
/// every row fits the system.
#[test]
fn the_shipped_monte_carlo_table_is_reproducible() {
    let shipped = root().join("systems/montecarlo_200.csv");
    system(); // the FMUs it names, built
    let (stdout, _) = expect_code(
        &[
            "montecarlo",
            "systems/helicopter.ssd",
            "--n",
            "200",
            "--seed",
            "1",
        ],
        0,
    );
    assert_eq!(stdout, fs::read_to_string(&shipped).unwrap());
    let scenario = LoadedSystem::load(&system()).unwrap();
    let factors = sweep::mismatch_factors(&scenario, "controller").unwrap();
    let nominal: Vec<(&str, f64)> = factors.iter().map(|(n, x)| (n.as_str(), *x)).collect();
    assert_eq!(
        nominal,
        [
            ("mismatch.M", 1.2),
            ("mismatch.Jp", 0.1),
            ("mismatch.Jy", 0.2),
            ("mismatch.Kpy", 1.35),
            ("mismatch.Kyy", 0.4)
        ]
    );
    assert_eq!(
        stdout,
        sweep::montecarlo_table(&MonteCarlo {
            n: 200,
            seed: 1,
            spread: 0.5,
            learning: true,
            controller: "controller".into(),
            factors,
            system: "systems/helicopter.ssd".into(),
        })
        .unwrap()
    );
    let t = sweep::ScenarioTable::read(&shipped).unwrap();
    assert_eq!(t.scenarios.len(), 200);
    assert_eq!(
        t.columns,
        [
            "controller.mismatch.M",
            "controller.mismatch.Jp",
            "controller.mismatch.Jy",
            "controller.mismatch.Kpy",
            "controller.mismatch.Kyy",
            "controller.learning"
        ]
    );
    // A few of its scenarios run (short horizon) as a shard of 50.
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let (stdout, _) = expect_code(
        &[
            "sweep",
            s(&sys),
            "--scenarios",
            s(&shipped),
            "--shard",
            "50/50",
            "--stop-time",
            "0.1",
            "--out",
            s(dir.path()),
        ],
        0,
    );
    assert!(stdout.contains("4 ok, 0 failed"), "{stdout}");
}

/// An FMU that can be instantiated only once per process caps the sweep at one worker (with a
/// warning) instead of failing every scenario of the other workers.
#[test]
fn an_fmu_instantiable_once_per_process_runs_on_one_worker() {
    use std::io::{Read, Write};
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fmus = common::fmu_dir().to_path_buf();
    fs::copy(
        fmus.join("HelicopterPlant.fmu"),
        d.join("HelicopterPlant.fmu"),
    )
    .unwrap();
    let mut src =
        zip::ZipArchive::new(fs::File::open(fmus.join("LearningController.fmu")).unwrap()).unwrap();
    let mut dst = zip::ZipWriter::new(fs::File::create(d.join("LearningController.fmu")).unwrap());
    for i in 0..src.len() {
        let mut e = src.by_index(i).unwrap();
        if e.is_dir() {
            continue;
        }
        let name = e.name().to_owned();
        let mut bytes = Vec::new();
        e.read_to_end(&mut bytes).unwrap();
        if name == "modelDescription.xml" {
            let xml = String::from_utf8(bytes).unwrap();
            let once = xml.replace(
                "canBeInstantiatedOnlyOncePerProcess=\"false\"",
                "canBeInstantiatedOnlyOncePerProcess=\"true\"",
            );
            assert_ne!(once, xml, "the controller declares the flag");
            bytes = once.into_bytes();
        }
        dst.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        dst.write_all(&bytes).unwrap();
    }
    dst.finish().unwrap();
    let ssd = fs::read_to_string(&sys)
        .unwrap()
        .replace("../target/fmu/", "");
    let ssd_path = write(d, "once.ssd", &ssd);
    let table = write(
        d,
        "t.csv",
        "name,controller.mismatch.M\na,1.0\nb,1.1\nc,1.2\n",
    );
    let (stdout, stderr) = expect_code(
        &[
            "sweep",
            s(&ssd_path),
            "--scenarios",
            s(&table),
            "--jobs",
            "2",
            "--stop-time",
            "0.1",
            "--out",
            s(&d.join("out")),
        ],
        0,
    );
    assert!(
        stdout.contains("3 ok, 0 failed") && stdout.contains("1 worker"),
        "{stdout}"
    );
    assert!(stderr.contains("only once per process"), "{stderr}");
}

/// `--max-rms-last5s` counts the scenarios above per-position limits and those that crossed the
/// barrier; a limit for a position the system does not have is a usage error.
#[test]
fn sweep_counts_scenarios_above_per_position_limits() {
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let table = write(dir.path(), "scenarios.csv", TABLE);
    let out = dir.path().join("sweep");
    let args = |limits: &[&'static str]| {
        let mut a = vec![
            "sweep".to_owned(),
            s(&sys).to_owned(),
            "--scenarios".into(),
            s(&table).to_owned(),
            "--stop-time".into(),
            "1".into(),
            "--out".into(),
            s(&out).to_owned(),
        ];
        for l in limits {
            a.push("--max-rms-last5s".into());
            a.push((*l).into());
        }
        a
    };
    let run = |limits: &[&'static str], code: i32| {
        let a = args(limits);
        let argv: Vec<&str> = a.iter().map(String::as_str).collect();
        expect_code(&argv, code)
    };
    // Over the first second every scenario is off by more than 0° in pitch; none by 1e6°.
    let (stdout, _) = run(&["theta=0", "psi=1e6"], 0);
    assert!(
        stdout.contains(
            "4 of 4 scenario(s) above the limits (rms_err_theta_deg_last5s > 0, \
             rms_err_psi_deg_last5s > 1000000)"
        ),
        "{stdout}"
    );
    let (stdout, _) = run(&["1e6"], 0);
    assert!(stdout.contains("0 of 4 scenario(s) above"), "{stdout}");
    let (_, stderr) = run(&["pitch=1"], 2);
    assert!(
        stderr.contains("no position \"pitch\" (positions: theta, psi)"),
        "{stderr}"
    );
    let (_, stderr) = run(&["theta=x"], 2);
    assert!(stderr.contains("not a number"), "{stderr}");
}

/// docs/design.md §13: on the shipped Monte Carlo table the defaults leave 97 of 200 scenarios
/// above 1° pitch / 2° yaw last-5-s RMS and 13 crossing the barrier.
#[test]
#[ignore = "long: 200 runs of 25 s"]
fn the_monte_carlo_failure_counts_of_the_design_are_reproduced() {
    let sys = system();
    let dir = tempfile::tempdir().unwrap();
    let (stdout, _) = expect_code(
        &[
            "sweep",
            s(&sys),
            "--scenarios",
            s(&root().join("systems/montecarlo_200.csv")),
            "--out",
            s(dir.path()),
            "--max-rms-last5s",
            "theta=1",
            "--max-rms-last5s",
            "psi=2",
        ],
        0,
    );
    assert!(
        stdout.contains("97 of 200 scenario(s) above the limits") && stdout.contains("13 crossed"),
        "{stdout}"
    );
}
