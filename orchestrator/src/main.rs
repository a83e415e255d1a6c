//! The `orchestrator` command-line tool (see `orchestrator --help`).

use std::process::ExitCode;

use clap::Parser;
use orchestrator::cli::{Cli, Command, execute, exit_code};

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
    match execute(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS, // e.g. `orchestrator info x.fmu | head`
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
