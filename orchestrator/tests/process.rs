//! The `orchestrator` process under hostile conditions (docs/design.md §15): SIGINT/SIGTERM
//! during a run, an FMU that calls `exit()` or hangs, outputs that are symbolic links, FIFOs
//! whose reader has gone, a closed standard output, a file size limit, a full device, a huge
//! variable name. Each test spawns the binary with `TMPDIR` pointed at a folder of its own, so
//! that the temporary folders left behind can be counted (there must be none).

mod common;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{fmu, root};
use orchestrator::output::partial_path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn system() -> PathBuf {
    fmu("HelicopterPlant");
    fmu("LearningController");
    root().join("systems/helicopter.ssd")
}

/// A test's folder: `tmp/` (the child's TMPDIR, empty) and `out/`.
struct Dirs {
    _root: tempfile::TempDir,
    tmp: PathBuf,
    out: PathBuf,
}

fn dirs() -> Dirs {
    let root = tempfile::tempdir().unwrap();
    let tmp = root.path().join("tmp");
    let out = root.path().join("out");
    fs::create_dir_all(&tmp).unwrap();
    fs::create_dir_all(&out).unwrap();
    Dirs {
        _root: root,
        tmp,
        out,
    }
}

fn command(d: &Dirs, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.args(args).current_dir(root()).env("TMPDIR", &d.tmp);
    c
}

fn run(d: &Dirs, args: &[&str]) -> Output {
    command(d, args).output().expect("start the orchestrator")
}

/// What is left in the child's TMPDIR.
fn left_in_tmp(d: &Dirs) -> Vec<String> {
    fs::read_dir(&d.tmp)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// Wait (at most two minutes: the machine is shared) until `path` holds at least `bytes`.
fn wait_for_bytes(child: &mut Child, path: &Path, bytes: u64) {
    let started = Instant::now();
    while fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the orchestrator ended before writing {bytes} bytes: {status}");
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "{} did not grow",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn kill(child: &Child, signal: i32) {
    // SAFETY: sending a signal to our own child, which has not been waited for.
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
}

/// Every line of a CSV has the header's number of fields and ends in a newline; the times
/// are t_k = k·h. Returns the number of rows.
fn whole_rows(path: &Path, step: f64) -> usize {
    let t = fs::read_to_string(path).unwrap();
    assert!(t.ends_with('\n'), "torn last row in {}", path.display());
    let mut lines = t.lines();
    let n = lines.next().unwrap().split(',').count();
    let mut rows = 0;
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), n, "row {k}: {line:?}");
        let time: f64 = fields[0].parse().unwrap();
        assert!(
            (time - k as f64 * step).abs() < 1e-9,
            "row {k} at t = {time}"
        );
        rows += 1;
    }
    rows
}

/// A first SIGINT or SIGTERM stops the run at a step boundary: exit code 130 or 143, a
/// message, the whole rows written so far in r.csv.partial, no r.csv, no temporary folder
/// left (before: killed with the run's two extracted FMUs left in TMPDIR, the partial file
/// under the final name).
#[test]
fn a_signal_stops_the_run_at_a_step_boundary() {
    let sys = system();
    for (signal, code, name) in [
        (libc::SIGINT, 130, "SIGINT"),
        (libc::SIGTERM, 143, "SIGTERM"),
    ] {
        let d = dirs();
        let csv = d.out.join("r.csv");
        let mut child = command(
            &d,
            &["run", s(&sys), "-o", s(&csv), "--stop-time", "100000"],
        )
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
        wait_for_bytes(&mut child, &partial_path(&csv), 200_000);
        kill(&child, signal);
        let out = child.wait_with_output().unwrap();
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{name}: {err}");
        for want in [
            "stopping at the next step boundary",
            "stopped at t =",
            &format!("interrupted by {name}"),
            "r.csv.partial",
        ] {
            assert!(err.contains(want), "{want:?} missing: {err}");
        }
        assert!(!csv.exists(), "an interrupted run left {}", csv.display());
        let rows = whole_rows(&partial_path(&csv), 1e-3);
        assert!(rows > 1000, "{rows} rows");
        assert_eq!(left_in_tmp(&d), Vec::<String>::new(), "{name}");
    }
}

/// `cc` builds tests/exit_fmu/exit_fmu.c into a zipped `.fmu` in `dir` (so that it is
/// extracted into TMPDIR like any FMU).
fn exit_fmu(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/exit_fmu");
    let lib = dir.join("ExitFmu.so");
    let status = Command::new("cc")
        .args(["-shared", "-fPIC", "-O1", "-fvisibility=hidden", "-o"])
        .arg(&lib)
        .arg(src.join("exit_fmu.c"))
        .status()
        .expect("a C compiler (cc) builds the test FMU");
    assert!(status.success());
    let path = dir.join("ExitFmu.fmu");
    let mut zip = zip::ZipWriter::new(fs::File::create(&path).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    zip.start_file("modelDescription.xml", opts).unwrap();
    zip.write_all(&fs::read(src.join("modelDescription.xml")).unwrap())
        .unwrap();
    zip.start_file(
        format!("binaries/{}/ExitFmu.so", fmi2::import::PLATFORM),
        opts,
    )
    .unwrap();
    zip.write_all(&fs::read(&lib).unwrap()).unwrap();
    zip.finish().unwrap();
    path
}

/// An FMU that calls `exit(0)` in `fmi2DoStep` is reported with exit code 1, and its
/// temporary folder is removed (before: exit code 0, an empty CSV, no word).
#[test]
fn an_fmu_calling_exit_is_reported() {
    let d = dirs();
    let fmu = exit_fmu(&d.out);
    let csv = d.out.join("e.csv");
    let out = run(&d, &["run", s(&fmu), "-o", s(&csv), "-p", "failure=1"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("an FMU called exit() during the simulation of"),
        "{err}"
    );
    assert!(err.contains("e.csv.partial"), "{err}");
    assert!(!csv.exists());
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
    // The same FMU without the failure runs to the end.
    let out = run(&d, &["run", s(&fmu), "-o", s(&csv)]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(whole_rows(&csv, 1e-3), 2001);
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// A second signal ends a run stuck inside an FMU call at once (exit code 130), removing the
/// temporary folders.
#[test]
fn a_second_signal_exits_at_once() {
    let d = dirs();
    let fmu = exit_fmu(&d.out);
    let csv = d.out.join("h.csv");
    // (The first signal raises the stop flag; the stuck call never reaches a step boundary.)
    // failure = 3: fmi2DoStep never returns.
    let mut child = command(&d, &["run", s(&fmu), "-o", s(&csv), "-p", "failure=3"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the FMU says it hangs in fmi2DoStep, then signal twice.
    let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    let mut wait_for = |what: &str| {
        while !seen.contains(what) {
            let mut line = String::new();
            let n = std::io::BufRead::read_line(&mut stderr, &mut line).unwrap();
            assert!(n > 0, "the orchestrator ended: {seen}");
            seen.push_str(&line);
        }
    };
    wait_for("hanging");
    kill(&child, libc::SIGINT);
    wait_for("stopping at the next step boundary");
    kill(&child, libc::SIGINT);
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("exiting at once"), "{err}");
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// A results FIFO whose reader goes away fails the run with a message and exit code 1
/// (before: exit code 0, silently).
#[test]
fn a_fifo_whose_reader_closes_fails_the_run() {
    let d = dirs();
    let fifo = d.out.join("results.fifo");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    // SAFETY: mkfifo on a path we own.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            use std::io::Read;
            let mut f = fs::File::open(&fifo).unwrap();
            let mut buf = [0u8; 1000];
            f.read_exact(&mut buf).unwrap();
            // Dropped: the reader has gone.
        })
    };
    let out = run(
        &d,
        &["run", s(&system()), "-o", s(&fifo), "--stop-time", "5"],
    );
    reader.join().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("Broken pipe") && err.contains("results.fifo"),
        "{err}"
    );
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// A closed standard output ends the command quietly with 141 (like a tool killed by SIGPIPE)
/// rather than with 0.
#[test]
fn a_closed_stdout_exits_141_quietly() {
    let d = dirs();
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = command(&d, &["info", s(&fmu("HelicopterPlant"))])
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(141), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr), "");
    // A full standard output is an error with a message.
    let full = fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = command(&d, &["info", s(&fmu("HelicopterPlant"))])
        .stdout(full)
        .output()
        .unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("standard output") && err.contains("space"),
        "{err}"
    );
}

/// Symbolic links planted in the output folder are not written through by `run -o` nor by
/// `sweep` (summary.csv, NAME.csv): the target keeps its content.
#[test]
fn outputs_are_never_written_through_a_symlink() {
    let d = dirs();
    let target = d.out.join("precious.txt");
    fs::write(&target, "keep me\n").unwrap();
    let link = d.out.join("r.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let out = run(
        &d,
        &["run", s(&system()), "-o", s(&link), "--stop-time", "0.1"],
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    let sweep_dir = d.out.join("sweep");
    fs::create_dir_all(&sweep_dir).unwrap();
    std::os::unix::fs::symlink(&target, sweep_dir.join("summary.csv")).unwrap();
    std::os::unix::fs::symlink(&target, sweep_dir.join("a.csv")).unwrap();
    let table = d.out.join("t.csv");
    fs::write(&table, "name,controller.learning\na,true\nb,false\n").unwrap();
    let out = run(
        &d,
        &[
            "sweep",
            s(&system()),
            "--scenarios",
            s(&table),
            "--stop-time",
            "0.1",
            "--keep-results",
            "--out",
            s(&sweep_dir),
        ],
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(fs::read_to_string(&target).unwrap(), "keep me\n");
    // b.csv, not a link, was written whole.
    whole_rows(&sweep_dir.join("b.csv"), 1e-3);
    // Devices still work: /dev/null, and /dev/stdout (a link, but a stream's).
    let out = run(
        &d,
        &["run", s(&system()), "-o", "/dev/null", "--stop-time", "0.1"],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = run(
        &d,
        &[
            "run",
            s(&system()),
            "-o",
            "/dev/stdout",
            "--stop-time",
            "0.1",
        ],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.starts_with("time,"), "{stdout}");
    assert_eq!(stdout.lines().filter(|l| l.starts_with("0.")).count(), 101);
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// Past the file size limit (RLIMIT_FSIZE, `ulimit -f`) the run fails with "File too large"
/// and the rows up to the failure are whole (before: the last row torn, and the message
/// pointed at a file that looked complete).
#[test]
fn a_file_size_limit_leaves_whole_rows() {
    let d = dirs();
    let csv = d.out.join("big.csv");
    // The extracted FMU binaries (< 1 MB) fit under the limit, the 25 s CSV (7 MB) does not.
    const LIMIT: u64 = 3_000_007;
    let mut c = command(
        &d,
        &["run", s(&system()), "-o", s(&csv), "--stop-time", "25"],
    );
    // SAFETY: only setrlimit (async-signal-safe) between fork and exec.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut c, || {
            let lim = libc::rlimit {
                rlim_cur: LIMIT,
                rlim_max: LIMIT,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
    let out = c.output().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("File too large") && err.contains("big.csv.partial"),
        "{err}"
    );
    assert!(!csv.exists());
    let partial = partial_path(&csv);
    let rows = whole_rows(&partial, 1e-3);
    let size = fs::metadata(&partial).unwrap().len();
    assert!(size <= LIMIT && size > LIMIT - 400, "{size} bytes");
    assert!(rows > 5000, "{rows}");
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// `pack-ssp -o /dev/full` reports the write error in one line (before: a Debug dump of the
/// zip writer's drop).
#[test]
fn pack_ssp_to_a_full_device_says_so() {
    let d = dirs();
    let out = run(&d, &["pack-ssp", s(&system()), "-o", "/dev/full"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!err.contains("ZipWriter") && !err.contains("Os {"), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

/// `info` on a variable name of 70,000 characters shows it bounded (before: a panic,
/// "Formatting argument out of range").
#[test]
fn info_bounds_a_huge_variable_name() {
    let d = dirs();
    // Under the reader's name length limit (4096 bytes): `info` shows a bounded prefix.
    let path = plant_with_long_name(&d, 4_000);
    let out = run(&d, &["info", s(&path)]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        stdout.contains("… (4000 characters)"),
        "{}",
        &stdout[..2000.min(stdout.len())]
    );
    assert!(stdout.len() < 20_000, "{} bytes", stdout.len());
    // Over it: refused by the reader with a message that quotes only a prefix.
    let path = plant_with_long_name(&d, 70_000);
    let out = run(&d, &["info", s(&path)]);
    let stderr = text(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("is 70000 bytes, more than the name length limit"),
        "{stderr}"
    );
    assert!(stderr.len() < 2_000, "{} bytes", stderr.len());
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// The plant FMU with its `tau_p` renamed to a name of `len` characters.
fn plant_with_long_name(d: &Dirs, len: usize) -> PathBuf {
    use std::io::Read;
    let long = "v".repeat(len);
    let mut src = zip::ZipArchive::new(fs::File::open(fmu("HelicopterPlant")).unwrap()).unwrap();
    let path = d.out.join(format!("long{len}.fmu"));
    let mut dst = zip::ZipWriter::new(fs::File::create(&path).unwrap());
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
            assert!(xml.contains("name=\"tau_p\""));
            bytes = xml
                .replace("name=\"tau_p\"", &format!("name=\"{long}\""))
                .into_bytes();
        }
        dst.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        dst.write_all(&bytes).unwrap();
    }
    dst.finish().unwrap();
    path
}

/// An interrupted sweep leaves summary.csv.partial (the scenarios that ran), no summary.csv,
/// exit code 143.
#[test]
fn an_interrupted_sweep_leaves_a_partial_summary() {
    let d = dirs();
    let table = d.out.join("t.csv");
    let mut body = String::from("name,controller.learning\n");
    for i in 0..6 {
        body.push_str(&format!("s{i},true\n"));
    }
    fs::write(&table, body).unwrap();
    let sweep_dir = d.out.join("sweep");
    let mut child = command(
        &d,
        &[
            "sweep",
            s(&system()),
            "--scenarios",
            s(&table),
            "--stop-time",
            "100000",
            "--jobs",
            "2",
            "--keep-results",
            "--out",
            s(&sweep_dir),
        ],
    )
    .stderr(Stdio::piped())
    .stdout(Stdio::null())
    .spawn()
    .unwrap();
    wait_for_bytes(&mut child, &sweep_dir.join("s0.csv.partial"), 100_000);
    kill(&child, libc::SIGTERM);
    let out = child.wait_with_output().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(err.contains("sweep stopped after"), "{err}");
    assert!(!sweep_dir.join("summary.csv").exists());
    let summary = fs::read_to_string(sweep_dir.join("summary.csv.partial")).unwrap();
    let rows: Vec<&str> = summary.lines().skip(1).collect();
    assert!(!rows.is_empty() && rows.len() <= 2, "{summary}");
    assert!(rows.iter().all(|r| r.contains(",failed,")), "{summary}");
    assert!(summary.contains("stopped at t ="), "{summary}");
    whole_rows(&sweep_dir.join("s0.csv.partial"), 1e-3);
    assert_eq!(left_in_tmp(&d), Vec::<String>::new());
}

/// Wait (at most a minute) until the child's TMPDIR is empty: the watchdog removes the session
/// folder once the orchestrator has ended.
fn wait_for_empty_tmp(d: &Dirs) -> Vec<String> {
    let started = Instant::now();
    while !left_in_tmp(d).is_empty() && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    left_in_tmp(d)
}

/// A crash inside an FMU (`abort()`) or a SIGKILL runs none of the process's guards; the
/// watchdog still removes the temporary folders (before: the extracted FMUs were left).
#[test]
fn a_crash_or_sigkill_leaves_no_temporary_folder() {
    use std::os::unix::process::ExitStatusExt;
    let d = dirs();
    let fmu = exit_fmu(&d.out);
    let out = run(
        &d,
        &[
            "run",
            s(&fmu),
            "-o",
            s(&d.out.join("a.csv")),
            "-p",
            "failure=2",
        ],
    );
    assert_eq!(out.status.signal(), Some(libc::SIGABRT), "{out:?}");
    assert_eq!(
        wait_for_empty_tmp(&d),
        Vec::<String>::new(),
        "after abort()"
    );
    let csv = d.out.join("k.csv");
    let mut child = command(
        &d,
        &["run", s(&system()), "-o", s(&csv), "--stop-time", "100000"],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    wait_for_bytes(&mut child, &partial_path(&csv), 100_000);
    assert!(
        !left_in_tmp(&d).is_empty(),
        "the FMUs are extracted in TMPDIR"
    );
    kill(&child, libc::SIGKILL);
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(libc::SIGKILL));
    assert_eq!(
        wait_for_empty_tmp(&d),
        Vec::<String>::new(),
        "after SIGKILL"
    );
}

/// An error about a name of 100,000 characters does not echo it whole (before: 200 KB of
/// message).
#[test]
fn errors_bound_a_huge_name() {
    let d = dirs();
    let param = format!("plant.{}=1", "x".repeat(100_000));
    let out = run(
        &d,
        &[
            "run",
            s(&system()),
            "-p",
            &param,
            "-o",
            s(&d.out.join("z.csv")),
        ],
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", &err[..err.len().min(500)]);
    assert!(err.len() < 10_000, "{} bytes of message", err.len());
    assert!(err.contains("characters left out"), "{}", &err[..500]);
}
