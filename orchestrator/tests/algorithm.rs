//! The master algorithm (docs/design.md §5) on in-process mock slaves.

use std::cell::RefCell;
use std::rc::Rc;

use orchestrator::master::{Algorithm, MasterError, RunSettings, SystemBuilder};
use orchestrator::mock::{CallLog, MockSlave};
use orchestrator::results::{CsvWriter, TimeSeries};
use orchestrator::slave::Value;

const K: f64 = 2.0;

/// x' = u, no direct feedthrough, x(0) = 1. Real vrs: 0 = u, 1 = x.
fn plant(log: &CallLog, name: &str) -> MockSlave {
    MockSlave::builder(name)
        .input("u", 0.0)
        .typed_output("x", Value::Real(1.0))
        .build(log, |_| {}, |r, _t, h| r[1] += h * r[0])
}

/// u = −gain·x_in, direct feedthrough. Real vrs: 0 = x_in, 1 = u, 2 = gain.
fn controller(log: &CallLog, name: &str, deps: Option<&[&str]>) -> MockSlave {
    MockSlave::builder(name)
        .input("x_in", 0.0)
        .output("u", deps)
        .parameter("gain", Value::Real(K))
        .build(log, |r| r[1] = -r[2] * r[0], |_, _, _| {})
}

fn loop_system(log: &CallLog) -> SystemBuilder {
    let mut b = SystemBuilder::new();
    b.add_component("plant", Box::new(plant(log, "plant")))
        .unwrap();
    b.add_component("ctrl", Box::new(controller(log, "ctrl", Some(&["x_in"]))))
        .unwrap();
    b.connect("plant", "x", "ctrl", "x_in").unwrap();
    b.connect("ctrl", "u", "plant", "u").unwrap();
    b
}

fn experiment(stop: f64, step: f64) -> RunSettings {
    RunSettings {
        start: 0.0,
        stop,
        step,
        tolerance: None,
    }
}

fn new_log() -> CallLog {
    Rc::new(RefCell::new(Vec::new()))
}

fn run_series(b: SystemBuilder, alg: Algorithm, exp: &RunSettings) -> TimeSeries {
    let mut master = b.build(alg).unwrap();
    let mut ts = TimeSeries::new();
    master.run(exp, &mut [&mut ts]).unwrap();
    ts
}

#[test]
fn gauss_seidel_orders_by_feedthrough_and_steps_after_exchange() {
    let log = new_log();
    let mut b = SystemBuilder::new();
    // Declare the controller first and connect in "wrong" order: the master must still read the
    // plant before the controller.
    b.add_component("ctrl", Box::new(controller(&log, "ctrl", Some(&["x_in"]))))
        .unwrap();
    b.add_component("plant", Box::new(plant(&log, "plant")))
        .unwrap();
    b.connect("ctrl", "u", "plant", "u").unwrap();
    b.connect("plant", "x", "ctrl", "x_in").unwrap();
    let mut master = b.build(Algorithm::GaussSeidel).unwrap();
    assert_eq!(master.stage_count(), 2);
    let mut ts = TimeSeries::new();
    master.run(&experiment(0.2, 0.1), &mut [&mut ts]).unwrap();
    let calls = log.borrow();
    let step0 = calls
        .iter()
        .position(|c| c == "ctrl:fmi2DoStep(0.0,0.1)")
        .unwrap();
    let step1 = calls
        .iter()
        .position(|c| c == "ctrl:fmi2DoStep(0.1,0.1)")
        .unwrap();
    let between: Vec<&str> = calls[step0 + 1..step1].iter().map(String::as_str).collect();
    assert_eq!(
        between,
        [
            "plant:fmi2DoStep(0.0,0.1)",
            "plant:fmi2GetReal(x)",
            "ctrl:fmi2SetReal(x_in)",
            "ctrl:fmi2GetReal(u)",
            "plant:fmi2SetReal(u)",
            // the row: both recorded outputs were read by the exchange, so no get of its own
        ]
    );
    assert_eq!(ts.labels, ["ctrl.u", "plant.x"]);
    assert_eq!(ts.row(1), [-K * 0.8, 0.8]); // x₁ = 1 − h·K·x₀, u₁ = −K·x₁
    // Initialization: setup, start values, enter, propagate, exit.
    let enter = calls
        .iter()
        .position(|c| c == "plant:fmi2EnterInitializationMode")
        .unwrap();
    let exit = calls
        .iter()
        .position(|c| c == "ctrl:fmi2ExitInitializationMode")
        .unwrap();
    assert!(
        calls[..enter]
            .iter()
            .any(|c| c == "ctrl:fmi2SetupExperiment")
    );
    assert!(
        calls[enter..exit]
            .iter()
            .any(|c| c == "ctrl:fmi2SetReal(x_in)")
    );
    assert!(
        calls[enter..exit]
            .iter()
            .any(|c| c == "plant:fmi2SetReal(u)")
    );
    assert!(calls.last().unwrap().ends_with("fmi2Terminate"));
}

#[test]
fn gauss_seidel_and_jacobi_give_their_exact_recurrences() {
    let (h, n) = (0.1, 20u64);
    let exp = experiment(n as f64 * h, h);
    let gs = run_series(loop_system(&new_log()), Algorithm::GaussSeidel, &exp);
    let jac = run_series(loop_system(&new_log()), Algorithm::Jacobi, &exp);
    assert_eq!(gs.len(), n as usize + 1);
    assert_eq!(jac.len(), n as usize + 1);
    let gx = gs.column("plant.x").unwrap();
    let gu = gs.column("ctrl.u").unwrap();
    let jx = jac.column("plant.x").unwrap();
    let ju = jac.column("ctrl.u").unwrap();
    // Gauss–Seidel: u_k = −K x_k, x_{k+1} = x_k + h u_k.
    let mut x = 1.0;
    for k in 0..=n as usize {
        assert_eq!(gx[k], x, "GS x at k = {k}");
        assert_eq!(gu[k], -K * x, "GS u at k = {k}");
        x += h * (-K * x);
    }
    // Jacobi: the controller's output is read before its input is updated:
    // u_k = −K x_{k−1} (u_0 from the initialization, = −K x_0), x_{k+1} = x_k + h u_k.
    let (mut x_prev, mut x) = (1.0, 1.0);
    for k in 0..=n as usize {
        assert_eq!(jx[k], x, "Jacobi x at k = {k}");
        assert_eq!(ju[k], -K * x_prev, "Jacobi u at k = {k}");
        let next = x + h * (-K * x_prev);
        x_prev = x;
        x = next;
    }
    let max_diff = gx
        .iter()
        .zip(&jx)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        max_diff > 1e-3,
        "Jacobi and Gauss–Seidel must differ, got {max_diff}"
    );
}

#[test]
fn time_is_an_integer_step_count_and_the_final_row_is_at_t_end() {
    let log = new_log();
    let exp = experiment(1.0, 0.1);
    let ts = run_series(loop_system(&log), Algorithm::GaussSeidel, &exp);
    assert_eq!(ts.len(), 11);
    for (k, &t) in ts.times.iter().enumerate() {
        assert_eq!(t, k as f64 * 0.1);
    }
    assert_eq!(*ts.times.last().unwrap(), 1.0); // accumulated t += 0.1 would give 0.9999999999999999
    let steps: Vec<String> = log
        .borrow()
        .iter()
        .filter(|c| c.starts_with("plant:fmi2DoStep"))
        .cloned()
        .collect();
    assert_eq!(steps.len(), 10, "no fmi2DoStep at t_end");
    assert_eq!(steps[3], format!("plant:fmi2DoStep({:?},0.1)", 3.0 * 0.1));
    assert_eq!(steps[9], format!("plant:fmi2DoStep({:?},0.1)", 9.0 * 0.1));
    // Final row: the connections were propagated at t_end (u_N = −K x_N).
    let x = ts.column("plant.x").unwrap();
    let u = ts.column("ctrl.u").unwrap();
    assert_eq!(u[10], -K * x[10]);
}

#[test]
fn algebraic_loop_is_reported_with_its_variables() {
    let log = new_log();
    let mut b = SystemBuilder::new();
    b.add_component("c1", Box::new(controller(&log, "c1", Some(&["x_in"]))))
        .unwrap();
    b.add_component("c2", Box::new(controller(&log, "c2", Some(&["x_in"]))))
        .unwrap();
    b.connect("c1", "u", "c2", "x_in").unwrap();
    b.connect("c2", "u", "c1", "x_in").unwrap();
    let err = b.build(Algorithm::GaussSeidel).unwrap_err();
    let MasterError::AlgebraicLoop { cycle } = &err else {
        panic!("expected an algebraic loop, got {err}");
    };
    for v in ["c1.u", "c2.x_in", "c2.u", "c1.x_in"] {
        assert!(cycle.iter().any(|c| c == v), "{v} missing from {cycle:?}");
    }
    assert_eq!(cycle.first(), cycle.last());
    let msg = err.to_string();
    assert!(msg.contains("algebraic loop"), "{msg}");
    assert!(msg.contains("c1.u → c2.x_in"), "{msg}");
}

#[test]
fn absent_dependencies_mean_feedthrough_from_every_input_and_empty_means_none() {
    let log = new_log();
    // Absent: may depend on every input → a loop.
    let mut b = SystemBuilder::new();
    b.add_component("c1", Box::new(controller(&log, "c1", None)))
        .unwrap();
    b.add_component("c2", Box::new(controller(&log, "c2", None)))
        .unwrap();
    b.connect("c1", "u", "c2", "x_in").unwrap();
    b.connect("c2", "u", "c1", "x_in").unwrap();
    assert!(matches!(
        b.build(Algorithm::GaussSeidel),
        Err(MasterError::AlgebraicLoop { .. })
    ));
    // Empty on one side: no loop.
    let mut b = SystemBuilder::new();
    b.add_component("c1", Box::new(controller(&log, "c1", Some(&[]))))
        .unwrap();
    b.add_component("c2", Box::new(controller(&log, "c2", None)))
        .unwrap();
    b.connect("c1", "u", "c2", "x_in").unwrap();
    b.connect("c2", "u", "c1", "x_in").unwrap();
    let master = b.build(Algorithm::GaussSeidel).unwrap();
    assert_eq!(master.stage_count(), 2);
    // Jacobi accepts a loop (the one-step delay breaks it).
    let mut b = SystemBuilder::new();
    b.add_component("c1", Box::new(controller(&log, "c1", None)))
        .unwrap();
    b.add_component("c2", Box::new(controller(&log, "c2", None)))
        .unwrap();
    b.connect("c1", "u", "c2", "x_in").unwrap();
    b.connect("c2", "u", "c1", "x_in").unwrap();
    assert!(b.build(Algorithm::Jacobi).is_ok());
}

#[test]
fn a_failure_mid_run_names_component_function_time_status_and_keeps_rows() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let log = new_log();
    let mut b = SystemBuilder::new();
    b.add_component(
        "plant",
        Box::new(plant(&log, "plant").fail_at("fmi2DoStep", 0.5)),
    )
    .unwrap();
    b.add_component("ctrl", Box::new(controller(&log, "ctrl", Some(&["x_in"]))))
        .unwrap();
    b.connect("plant", "x", "ctrl", "x_in").unwrap();
    b.connect("ctrl", "u", "plant", "u").unwrap();
    let mut master = b.build(Algorithm::GaussSeidel).unwrap();
    let mut writer = CsvWriter::create(&csv, 1).unwrap();
    let err = master
        .run(&experiment(1.0, 0.1), &mut [&mut writer])
        .unwrap_err();
    let msg = err.to_string();
    for want in [
        "\"plant\"",
        "fmi2DoStep",
        "fmi2Error",
        "t = 0.5",
        "mock failure",
    ] {
        assert!(msg.contains(want), "{want:?} missing from {msg}");
    }
    match &err {
        MasterError::Slave {
            component,
            time,
            error,
        } => {
            assert_eq!(component, "plant");
            assert_eq!(*time, 0.5);
            assert_eq!(error.function, "fmi2DoStep");
        }
        other => panic!("unexpected {other}"),
    }
    drop(writer);
    // The run did not complete: the rows are in out.csv.partial, and no out.csv.
    assert!(!csv.exists());
    let text = std::fs::read_to_string(orchestrator::output::partial_path(&csv)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time,plant.x,ctrl.u");
    // Rows k = 0..=5 were recorded (row 5 before the failing step at t = 0.5).
    assert_eq!(lines.len(), 1 + 6, "{text}");
    assert!(lines[6].starts_with("0.5,"));
}

#[test]
fn csv_has_full_precision_rows_at_the_output_interval_and_at_t_end() {
    let mut out = Vec::new();
    {
        let mut master = loop_system(&new_log())
            .build(Algorithm::GaussSeidel)
            .unwrap();
        let mut writer = CsvWriter::new(&mut out, 3);
        master
            .run(&experiment(1.0, 0.1), &mut [&mut writer])
            .unwrap();
    }
    let text = String::from_utf8(out).unwrap();
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(times, [0.0, 3.0 * 0.1, 6.0 * 0.1, 9.0 * 0.1, 1.0]);
    // Round trip: the printed numbers parse back to the exact values.
    let row: Vec<f64> = text
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    let mut x: f64 = 1.0;
    for _ in 0..3 {
        x += 0.1 * (-K * x);
    }
    assert_eq!(row[1], x);
}

#[test]
fn start_values_and_overrides_are_checked_and_applied_before_initialization() {
    let log = new_log();
    let mut b = loop_system(&log);
    b.set_start("ctrl", "gain", Value::Real(3.0)).unwrap();
    b.set_start("plant", "u", Value::Real(0.5)).unwrap();
    let e = b.set_start("ctrl", "gain", Value::Integer(3)).unwrap_err();
    assert!(e.to_string().contains("Real"), "{e}");
    let e = b.set_start("ctrl", "u", Value::Real(1.0)).unwrap_err();
    assert!(e.to_string().contains("output"), "{e}");
    let e = b.set_start("ctrl", "nope", Value::Real(1.0)).unwrap_err();
    assert!(matches!(e, MasterError::UnknownVariable { .. }), "{e}");
    let ts = run_series(b, Algorithm::GaussSeidel, &experiment(0.1, 0.1));
    assert_eq!(ts.column("ctrl.u").unwrap()[0], -3.0);
    let calls = log.borrow();
    let set = calls
        .iter()
        .position(|c| c == "ctrl:fmi2SetReal(gain)")
        .unwrap();
    let setup = calls
        .iter()
        .position(|c| c == "ctrl:fmi2SetupExperiment")
        .unwrap();
    let enter = calls
        .iter()
        .position(|c| c == "ctrl:fmi2EnterInitializationMode")
        .unwrap();
    assert!(setup < set && set < enter);
}

#[test]
fn bad_connections_and_experiments_are_refused_with_names() {
    let log = new_log();
    let mut b = SystemBuilder::new();
    b.add_component("plant", Box::new(plant(&log, "plant")))
        .unwrap();
    b.add_component("ctrl", Box::new(controller(&log, "ctrl", None)))
        .unwrap();
    let e = b.connect("plant", "xx", "ctrl", "x_in").unwrap_err();
    assert!(e.to_string().contains("\"xx\""), "{e}");
    let e = b.connect("plant", "x", "nobody", "x_in").unwrap_err();
    assert!(e.to_string().contains("nobody"), "{e}");
    let e = b.connect("ctrl", "x_in", "plant", "u").unwrap_err();
    assert!(e.to_string().contains("not an output"), "{e}");
    b.connect("plant", "x", "ctrl", "x_in").unwrap();
    let e = b.connect("ctrl", "u", "ctrl", "x_in").unwrap_err();
    assert!(e.to_string().contains("ctrl.x_in"), "{e}");
    assert!(
        b.add_component("ctrl", Box::new(plant(&log, "p2")))
            .is_err()
    );
    let mut master = b.build(Algorithm::GaussSeidel).unwrap();
    let e = master.run(&experiment(1.05, 0.1), &mut []).unwrap_err();
    assert!(e.to_string().contains("whole number of steps"), "{e}");
    let e = master.run(&experiment(1.0, 0.0), &mut []).unwrap_err();
    assert!(e.to_string().contains("step size"), "{e}");
}

#[test]
fn integer_and_boolean_connections_are_exchanged() {
    let log = new_log();
    let mut b = SystemBuilder::new();
    b.add_component(
        "src",
        Box::new(
            MockSlave::builder("src")
                .typed_output("n", Value::Integer(7))
                .typed_output("flag", Value::Boolean(true))
                .build(&log, |_| {}, |_, _, _| {}),
        ),
    )
    .unwrap();
    b.add_component(
        "dst",
        Box::new(
            MockSlave::builder("dst")
                .typed_input("n_in", Value::Integer(0))
                .typed_input("flag_in", Value::Boolean(false))
                .build(&log, |_| {}, |_, _, _| {}),
        ),
    )
    .unwrap();
    b.connect("src", "n", "dst", "n_in").unwrap();
    b.connect("src", "flag", "dst", "flag_in").unwrap();
    let e = b.connect("src", "n", "dst", "flag_in").unwrap_err();
    assert!(e.to_string().contains("type mismatch"), "{e}");
    b.record(&[("dst", "n_in"), ("dst", "flag_in"), ("src", "n")])
        .unwrap();
    let ts = run_series(b, Algorithm::GaussSeidel, &experiment(0.2, 0.1));
    assert_eq!(ts.row(0), [7.0, 1.0, 7.0]);
}

/// A master runs once; after `reset` (fmi2Reset on every slave) it runs again from the start
/// values, and `set_start` values apply to the next run only.
#[test]
fn reset_runs_again_with_per_run_start_values() {
    let log = new_log();
    let mut b = loop_system(&log);
    b.set_start("ctrl", "gain", Value::Real(1.0)).unwrap();
    let mut master = b.build(Algorithm::GaussSeidel).unwrap();
    let exp = experiment(0.3, 0.1);
    let run = |master: &mut orchestrator::master::Master| {
        let mut ts = TimeSeries::new();
        master.run(&exp, &mut [&mut ts]).unwrap();
        ts
    };
    let first = run(&mut master);
    assert!(master.has_run());
    assert!(matches!(
        master.run(&exp, &mut []).unwrap_err(),
        MasterError::AlreadyRun
    ));
    master.reset().unwrap();
    assert!(!master.has_run());
    assert!(log.borrow().iter().any(|c| c == "plant:fmi2Reset"));
    assert_eq!(run(&mut master), first, "a reset run repeats the first");
    // A per-run value wins over the builder's, for one run.
    master.reset().unwrap();
    master.set_start("ctrl", "gain", Value::Real(3.0)).unwrap();
    master.set_start("ctrl", "gain", Value::Real(4.0)).unwrap();
    let faster = run(&mut master);
    let x = |ts: &TimeSeries| ts.column("plant.x").unwrap();
    // x_{k+1} = x_k (1 − gain·h): gain 4 (the last set_start), not 1.
    assert!((x(&faster)[1] - 0.6).abs() < 1e-12, "{:?}", x(&faster));
    assert!((x(&first)[1] - 0.9).abs() < 1e-12, "{:?}", x(&first));
    master.reset().unwrap();
    assert_eq!(run(&mut master), first, "reset drops the per-run value");
    // Per-run values are checked like the builder's.
    master.reset().unwrap();
    let e = master
        .set_start("ctrl", "gain", Value::Integer(1))
        .unwrap_err();
    assert!(e.to_string().contains("ctrl.gain"), "{e}");
    let e = master.set_start("ctrl", "u", Value::Real(1.0)).unwrap_err();
    assert!(e.to_string().contains("computed by the FMU"), "{e}");
    let e = master.set_start("nope", "u", Value::Real(1.0)).unwrap_err();
    assert!(matches!(e, MasterError::UnknownComponent { .. }), "{e}");
}

/// The CSV writer keeps the rows written before a failing step, and its write error comes back
/// from the run.
#[test]
fn the_csv_writer_keeps_the_rows_before_a_failure_and_reports_write_errors() {
    let dir = tempfile::tempdir().unwrap();
    let exp = experiment(10.0, 0.001);
    // A failing step: the rows up to the failure are there once run returns.
    let log = new_log();
    let mut b = SystemBuilder::new();
    b.add_component(
        "plant",
        Box::new(plant(&log, "plant").fail_at("fmi2DoStep", 2.5)),
    )
    .unwrap();
    b.add_component("ctrl", Box::new(controller(&log, "ctrl", Some(&["x_in"]))))
        .unwrap();
    b.connect("plant", "x", "ctrl", "x_in").unwrap();
    b.connect("ctrl", "u", "plant", "u").unwrap();
    let csv = dir.path().join("failed.csv");
    let mut w = CsvWriter::create(&csv, 1).unwrap();
    let e = b
        .build(Algorithm::GaussSeidel)
        .unwrap()
        .run(&exp, &mut [&mut w])
        .unwrap_err();
    assert!(e.to_string().contains("fmi2DoStep"), "{e}");
    assert!(
        !csv.exists(),
        "an incomplete run is not under the final name"
    );
    let text = std::fs::read_to_string(orchestrator::output::partial_path(&csv)).unwrap();
    assert_eq!(text.lines().count(), 1 + 2501, "rows k = 0 … 2500");
    assert!(text.lines().last().unwrap().starts_with("2.5,"));
    // A device that is full: the write error comes back from the run.
    if std::path::Path::new("/dev/full").exists() {
        let mut w = CsvWriter::create("/dev/full".as_ref(), 1).unwrap();
        let e = loop_system(&new_log())
            .build(Algorithm::GaussSeidel)
            .unwrap()
            .run(&exp, &mut [&mut w])
            .unwrap_err();
        assert!(matches!(e, MasterError::Observer(_)), "{e}");
        assert!(e.to_string().to_lowercase().contains("space"), "{e}");
    }
}

/// The controller with a recorded-only output `y = 3·x_in` (not connected anywhere).
fn controller_with_monitor(log: &CallLog) -> MockSlave {
    MockSlave::builder("ctrl")
        .input("x_in", 0.0)
        .output("u", Some(&["x_in"]))
        .output("y", Some(&["x_in"]))
        .parameter("gain", Value::Real(K))
        .build(
            log,
            |r| {
                r[1] = -r[3] * r[0];
                r[2] = 3.0 * r[0];
            },
            |_, _, _| {},
        )
}

/// The FMI calls of each communication point k ≥ 1 (between two controller steps).
fn calls_between_steps(log: &CallLog, h: f64, n: u64) -> Vec<Vec<String>> {
    let calls = log.borrow();
    let step = |k: u64| {
        let label = format!("ctrl:fmi2DoStep({:?},{h:?})", k as f64 * h);
        calls.iter().position(|c| *c == label).unwrap()
    };
    (1..n)
        .map(|k| calls[step(k - 1) + 1..step(k)].to_vec())
        .collect()
}

#[test]
fn a_row_reads_only_what_the_exchange_did_not() {
    for alg in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        for interval in [1u64, 3] {
            let log = new_log();
            let mut b = SystemBuilder::new();
            b.add_component("plant", Box::new(plant(&log, "plant")))
                .unwrap();
            b.add_component("ctrl", Box::new(controller_with_monitor(&log)))
                .unwrap();
            b.connect("plant", "x", "ctrl", "x_in").unwrap();
            b.connect("ctrl", "u", "plant", "u").unwrap();
            let mut master = b.build(alg).unwrap();
            let mut ts = TimeSeries::every(interval);
            let (h, n) = (0.1, 7u64);
            master
                .run(&experiment(h * n as f64, h), &mut [&mut ts])
                .unwrap();
            assert_eq!(ts.labels, ["plant.x", "ctrl.u", "ctrl.y"]);
            for (i, calls) in calls_between_steps(&log, h, n).iter().enumerate() {
                let k = i as u64 + 1;
                let ctrl_gets: Vec<&String> = calls
                    .iter()
                    .filter(|c| c.starts_with("ctrl:fmi2GetReal"))
                    .collect();
                // The exchange's get of u, and where a row is recorded the row's get of y (u
                // is taken from the exchange).
                let want: &[&str] = if k.is_multiple_of(interval) {
                    &["ctrl:fmi2GetReal(u)", "ctrl:fmi2GetReal(y)"]
                } else {
                    &["ctrl:fmi2GetReal(u)"]
                };
                assert_eq!(
                    ctrl_gets, want,
                    "{alg:?}, every {interval}, k = {k}: {calls:?}"
                );
            }
            // The recorded y is the one valid at the point: 3·x_in with x_in = plant.x (GS)
            // or the plant's x one step earlier (Jacobi's delay).
            for r in 0..ts.len() {
                let row = ts.row(r);
                let x_in = match alg {
                    Algorithm::GaussSeidel => row[0],
                    Algorithm::Jacobi => -row[1] / K,
                };
                assert_eq!(
                    row[2],
                    3.0 * x_in,
                    "{alg:?}, every {interval}, row {r}: {row:?}"
                );
            }
        }
    }
}

#[test]
fn crossed_and_fanned_out_connections_deliver_every_value_to_its_input() {
    // src outputs a = 1 + t, b = 10 + t (vrs 0, 1); dst inputs p, q, r (vrs 0, 1, 2) and
    // output y = p + 100 q + 10000 r (vr 3), recorded. Wiring: a → q, b → p (crossed) and
    // a → r (fanned out): y = b + 100 a + 10000 a.
    for alg in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let log = new_log();
        let src = MockSlave::builder("src")
            .typed_output("a", Value::Real(1.0))
            .typed_output("b", Value::Real(10.0))
            .build(
                &log,
                |_| {},
                |r, _t, h| {
                    r[0] += h;
                    r[1] += h;
                },
            );
        let dst = MockSlave::builder("dst")
            .input("p", 0.0)
            .input("q", 0.0)
            .input("r", 0.0)
            .output("y", Some(&["p", "q", "r"]))
            .build(
                &log,
                |r| r[3] = r[0] + 100.0 * r[1] + 10000.0 * r[2],
                |_, _, _| {},
            );
        let mut b = SystemBuilder::new();
        b.add_component("src", Box::new(src)).unwrap();
        b.add_component("dst", Box::new(dst)).unwrap();
        b.connect("src", "b", "dst", "p").unwrap();
        b.connect("src", "a", "dst", "q").unwrap();
        b.connect("src", "a", "dst", "r").unwrap();
        let ts = run_series(b, alg, &experiment(0.5, 0.25));
        assert_eq!(ts.labels, ["src.a", "src.b", "dst.y"]);
        for r in 0..ts.len() {
            let row = ts.row(r);
            // Jacobi records between its gets and sets: dst's inputs still hold the last step's
            // values, i.e. src's outputs one step earlier (a − h, b − h), except at t = 0.
            let back = if alg == Algorithm::Jacobi && r > 0 {
                0.25
            } else {
                0.0
            };
            let (a, b) = (row[0] - back, row[1] - back);
            assert_eq!(
                row[2],
                b + 100.0 * a + 10000.0 * a,
                "{alg:?} row {r}: {row:?}"
            );
        }
    }
}

/// A recorded-only output riding on a get whose values a set batch of another component reads
/// in place together with another get's (the set's run straddles the two): the get cannot move
/// to its extended region, so its values are copied back after the extended get, and every
/// value still arrives where it should.
#[test]
fn a_recorded_output_rides_on_a_get_that_a_set_reads_in_place_across_two_gets() {
    for alg in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let log = new_log();
        let mut b = SystemBuilder::new();
        // a = 1 + t. Real vrs: 0 = a.
        let a = MockSlave::builder("a")
            .typed_output("a", Value::Real(1.0))
            .build(&log, |_| {}, |r, _t, h| r[0] += h);
        // b = 2·t, y = 5·b (recorded, connected nowhere). Real vrs: 0 = b, 1 = y.
        let src = MockSlave::builder("b")
            .typed_output("b", Value::Real(0.0))
            .output("y", Some(&[]))
            .build(&log, |r| r[1] = 5.0 * r[0], |r, _t, h| r[0] += 2.0 * h);
        // z = p + 10·q. Real vrs: 0 = p, 1 = q, 2 = z.
        let sink = MockSlave::builder("c")
            .input("p", 0.0)
            .input("q", 0.0)
            .output("z", Some(&["p", "q"]))
            .build(&log, |r| r[2] = r[0] + 10.0 * r[1], |_, _, _| {});
        b.add_component("a", Box::new(a)).unwrap();
        b.add_component("b", Box::new(src)).unwrap();
        b.add_component("c", Box::new(sink)).unwrap();
        b.connect("a", "a", "c", "p").unwrap();
        b.connect("b", "b", "c", "q").unwrap();
        let (h, n) = (0.125, 8u64);
        let ts = run_series(b, alg, &experiment(h * n as f64, h));
        assert_eq!(ts.labels, ["a.a", "b.b", "b.y", "c.z"], "{alg:?}");
        assert_eq!(ts.len() as u64, n + 1);
        for r in 0..ts.len() {
            let t = r as f64 * h;
            let row = ts.row(r);
            assert_eq!(&row[..3], &[1.0 + t, 2.0 * t, 10.0 * t], "{alg:?}, row {r}");
            // Gauss–Seidel records after the sets; Jacobi between the gets and the sets, so
            // c still holds the inputs of the point before (at t = 0 those initialization set).
            let set_at = match alg {
                Algorithm::GaussSeidel => t,
                Algorithm::Jacobi => (t - h).max(0.0),
            };
            let (p, q) = (1.0 + set_at, 2.0 * set_at);
            assert_eq!(row[3], p + 10.0 * q, "{alg:?}, row {r}: {row:?}");
        }
    }
}
