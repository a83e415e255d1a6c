//! The `orchestrator` command-line tool (see `orchestrator --help`).

use std::process::ExitCode;

use clap::Parser;
use orchestrator::cli::{Cli, Command, execute, exit_code};
use orchestrator::process;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let level = if cli.quiet {
        log::LevelFilter::Error
    } else {
        match cli.verbose {
            0 => log::LevelFilter::Warn,
            1 => log::LevelFilter::Info,
            2 => log::LevelFilter::Debug,
            _ => log::LevelFilter::Trace,
        }
    };
    let mut logger = env_logger::Builder::new();
    logger.filter_level(level);
    // A sweep runs hundreds of scenarios: the FMUs' warnings (e.g. the controller's barrier
    // warnings) would drown the output; show them with -v. Errors are in the summary.
    if matches!(cli.command, Command::Sweep(_)) && cli.verbose == 0 && !cli.quiet {
        logger.filter_module("fmu", log::LevelFilter::Error);
    }
    logger.parse_env("RUST_LOG").format_timestamp(None).init();
    // Commands with a stepping loop stop at a step boundary on the first signal.
    let graceful = matches!(
        cli.command,
        Command::Run(_) | Command::Compare(_) | Command::Sweep(_)
    );
    let session = match process::install(graceful) {
        Ok(s) => Some(s),
        Err(e) => {
            log::warn!("no signal handling or session folder: {e}");
            None
        }
    };
    process::set_activity("this command");
    let result = execute(&cli);
    // Removes the session folder (FMUs extracted by the command are already gone with it).
    drop(session);
    match result {
        Ok(()) => match process::stop_signal() {
            // The signal came after the last step: the results are complete, but the run was
            // asked to stop, and says so.
            Some(i) => {
                eprintln!("orchestrator: {i} after the command had completed");
                ExitCode::from(i.exit_code())
            }
            None => ExitCode::SUCCESS,
        },
        Err(e) => {
            let code = exit_code(&e);
            if code != 141 {
                // 141: standard output closed (`orchestrator info x.fmu | head`): quietly.
                eprintln!("error: {}", message(&e));
            }
            ExitCode::from(code)
        }
    }
}

/// Longest text of one cause that an error message shows whole.
const SHOWN_CAUSE_CHARS: usize = 4000;

/// The error and its causes, `: `-separated like `{:#}`, without a cause whose text the message
/// already holds (many errors print their source in their own message), each cause bounded
/// (a name of megabytes from a hostile file is not echoed whole).
fn message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = bounded(cause.to_string());
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// `text` if it has at most [`SHOWN_CAUSE_CHARS`] characters, else its beginning and end around
/// a note of how much was left out.
fn bounded(text: String) -> String {
    let n = text.chars().count();
    if n <= SHOWN_CAUSE_CHARS {
        return text;
    }
    let keep = SHOWN_CAUSE_CHARS / 2;
    let head: String = text.chars().take(keep).collect();
    let tail: String = text.chars().skip(n - keep).collect();
    format!("{head} … ({} characters left out) … {tail}", n - 2 * keep)
}
