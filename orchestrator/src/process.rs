//! The `orchestrator` process (not the library): what it does on SIGINT and SIGTERM, when an
//! FMU calls `exit()`, and where FMUs are extracted.
//!
//! - Every temporary folder of the process (each extracted `.fmu`, an extracted `.ssp`) is
//!   created inside one session folder, `$TMPDIR/orchestrator-XXXXXX`, removed by the
//!   [`Session`] guard when `main` returns or unwinds from a panic, and by every exit path below.
//!   The FMUs run in-process, so an FMU can crash the process (SIGSEGV, `abort()`) or it can be
//!   killed (SIGKILL) before any of that runs: a small watchdog process, forked at start-up,
//!   waits for the end of a pipe that only the orchestrator holds and removes the session
//!   folder when the pipe closes, however the orchestrator ended.
//! - A first SIGINT or SIGTERM during `run`, `compare` or `sweep` raises the [`StopFlag`]: the
//!   run stops at the next communication-step boundary, its whole rows are written, the FMUs
//!   are terminated and freed, the folders removed, and the process exits with 128 + the signal
//!   number (130, 143) and a message. A second signal (or the first, for the other commands)
//!   removes the session folder and exits at once with the same code.
//! - An FMU that calls `exit()` while a command runs (which would end the process with the
//!   FMU's status, often 0, and no word) is caught by an `atexit` handler: it says so, removes
//!   the session folder and exits with code 1; rows written so far are in `NAME.partial`.
//! - SIGXFSZ is ignored, so that writing past the file size limit is an error (`File too
//!   large`) reported like any other instead of a silent kill. SIGPIPE is ignored by the Rust
//!   runtime: writing to a closed pipe is an error too (see `main.rs`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Mutex, OnceLock};

use crate::stop::StopFlag;

/// The process's session: its temporary folder and stop flag.
struct SessionState {
    dir: Option<PathBuf>,
    stop: StopFlag,
}

static SESSION: OnceLock<SessionState> = OnceLock::new();
/// The signal that raised the stop flag (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// What the process is doing, for the message of an FMU's `exit()` (None: nothing to report,
/// e.g. `main` has returned).
static ACTIVITY: Mutex<Option<String>> = Mutex::new(None);
static ACTIVE: AtomicBool = AtomicBool::new(false);

/// The guard of the session folder: removes it on drop. Made by [`install`].
#[derive(Debug)]
pub struct Session {
    _private: (),
}

impl Drop for Session {
    fn drop(&mut self) {
        ACTIVE.store(false, Ordering::SeqCst);
        remove_session_dir();
    }
}

/// The error of a command that stopped because of a signal (exit code 128 + `signal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted by {}", signal_name(*signal))]
pub struct Interrupted {
    /// The signal number (SIGINT 2, SIGTERM 15).
    pub signal: i32,
}

impl Interrupted {
    /// 128 + the signal number, the shell's convention.
    pub fn exit_code(&self) -> u8 {
        u8::try_from(128 + self.signal).unwrap_or(1)
    }
}

/// `SIGINT`, `SIGTERM`, or `signal N`.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// Set the process up (once, from `main`): the session folder as the default temporary
/// folder, SIGXFSZ ignored, the SIGINT/SIGTERM thread (`graceful`: the first signal stops the
/// run at a step boundary; otherwise it exits at once), the `exit()` handler. On an error
/// (no session folder, no signal thread) the caller goes on without them; the folder made
/// so far is removed.
pub fn install(graceful: bool) -> std::io::Result<Session> {
    let dir = tempfile::Builder::new()
        .prefix("orchestrator-")
        .tempdir()?
        .keep();
    // Every tempfile::tempdir() after this (FMU and SSP extraction) goes inside the session.
    let dir = match tempfile::env::override_temp_dir(&dir) {
        Ok(()) => Some(dir),
        Err(_) => {
            let _ = std::fs::remove_dir(&dir);
            None
        }
    };
    let session = Session { _private: () };
    if let Some(dir) = dir.as_deref()
        && !under_valgrind()
    {
        spawn_watchdog(dir);
    }
    let state = SESSION.get_or_init(|| SessionState {
        dir: dir.clone(),
        stop: StopFlag::new(),
    });
    // SAFETY: setting a signal's disposition to "ignore" and registering an atexit handler
    // (a plain `extern "C" fn`) at start-up.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
        libc::atexit(on_exit);
    }
    let mut signals = signal_hook::iterator::Signals::new([libc::SIGINT, libc::SIGTERM])?;
    let stop = state.stop.clone();
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for (n, signal) in signals.forever().enumerate() {
                let name = signal_name(signal);
                if n == 0 && graceful {
                    SIGNAL.store(signal, Ordering::SeqCst);
                    stop.request();
                    eprintln!(
                        "orchestrator: {name}: stopping at the next step boundary (again to \
                         exit at once)"
                    );
                } else {
                    eprintln!("orchestrator: {name}: exiting at once");
                    exit_now(128 + signal);
                }
            }
        })?;
    ACTIVE.store(true, Ordering::SeqCst);
    Ok(session)
}

/// The process's stop flag (a flag nothing raises when [`install`] was not called, as in
/// tests calling the library).
pub fn stop_flag() -> StopFlag {
    SESSION.get().map_or_else(StopFlag::new, |s| s.stop.clone())
}

/// The signal that asked the process to stop, if one did.
pub fn stop_signal() -> Option<Interrupted> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        signal => Some(Interrupted { signal }),
    }
}

/// The session folder, if there is one.
pub fn session_dir() -> Option<&'static Path> {
    SESSION.get().and_then(|s| s.dir.as_deref())
}

/// Say what the process is doing ("the simulation of X (rows so far in Y)"), for the message
/// if an FMU calls `exit()` during it.
pub fn set_activity(what: impl Into<String>) {
    let mut a = ACTIVITY.lock().unwrap_or_else(|e| e.into_inner());
    *a = Some(what.into());
}

/// Whether the process runs under valgrind (its preload library is in `LD_PRELOAD`). There
/// the watchdog is not forked: valgrind would follow it, and its tool output (a callgrind
/// profile written when it exits, after the orchestrator) would replace the orchestrator's.
fn under_valgrind() -> bool {
    std::env::var_os("LD_PRELOAD").is_some_and(|p| p.to_string_lossy().contains("vgpreload"))
}

/// Fork the watchdog that removes `dir` once the orchestrator has ended, however it ended (see
/// the module documentation). Called from `main` before any thread starts, so the child may
/// allocate. Without it (fork failed) only the in-process guards remain.
fn spawn_watchdog(dir: &Path) {
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: pipe2 fills the two descriptors; O_CLOEXEC keeps them out of processes the FMUs
    // might start.
    if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        return;
    }
    let [read_end, write_end] = fds;
    // SAFETY: fork in a process with one thread; the child only makes plain system calls and
    // removes a folder, then _exits.
    match unsafe { libc::fork() } {
        -1 => unsafe {
            libc::close(read_end);
            libc::close(write_end);
        },
        0 => unsafe {
            libc::close(write_end);
            // Out of the terminal's process group (Ctrl-C is the orchestrator's) and deaf to
            // the signals meant for it; standard streams to /dev/null, every other descriptor
            // closed (a pipe the child held open would keep its reader waiting).
            libc::setsid();
            for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT] {
                libc::signal(signal, libc::SIG_IGN);
            }
            let null = libc::open(c"/dev/null".as_ptr(), libc::O_RDWR);
            if null >= 0 {
                for fd in 0..3 {
                    libc::dup2(null, fd);
                }
            }
            for fd in 3..4096 {
                if fd != read_end {
                    libc::close(fd);
                }
            }
            let mut byte = 0u8;
            loop {
                let n = libc::read(read_end, (&raw mut byte).cast(), 1);
                let interrupted =
                    n < 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR);
                if n == 0 || (n < 0 && !interrupted) {
                    break;
                }
            }
            let _ = std::fs::remove_dir_all(dir);
            libc::_exit(0);
        },
        _ => unsafe {
            // The write end stays open (never written) until the process ends.
            libc::close(read_end);
        },
    }
}

fn remove_session_dir() {
    if let Some(dir) = session_dir() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Remove the session folder and end the process with `code` at once (no unwinding, no atexit
/// handlers: the thread that runs the FMUs may be stuck in one).
fn exit_now(code: i32) -> ! {
    remove_session_dir();
    // SAFETY: _exit ends the process; nothing runs after it.
    unsafe { libc::_exit(code) }
}

/// The `atexit` handler: runs when something calls `exit()`, which the orchestrator itself
/// never does while a command runs (`main` returns, and [`Session`]'s drop clears `ACTIVE`
/// first), so it was an FMU.
extern "C" fn on_exit() {
    if !ACTIVE.load(Ordering::SeqCst) {
        return;
    }
    let what = match ACTIVITY.try_lock() {
        Ok(a) => a.clone().unwrap_or_else(|| "the command".into()),
        Err(_) => "the command".into(),
    };
    eprintln!("error: an FMU called exit() during {what}; the results are incomplete");
    exit_now(1);
}
