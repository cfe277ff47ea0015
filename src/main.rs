//! `bellows`: the command-line front end. It parses arguments and config, then calls
//! the library crates; nothing here knows CAN, MCAP or numerics.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    // The demo and import print their own progress and result; the recorder they run
    // underneath would add its per-file start/stop lines (17 recordings in the demo,
    // a staging path in an import), so there it only speaks up for warnings.
    let default = match (&args.command, args.quiet) {
        (_, true) => "warn",
        (cli::Command::Demo { .. } | cli::Command::Import { .. } | cli::Command::Drive(_), false) => "info,daq=warn",
        _ => "info",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("BELLOWS_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    match cli::run(args) {
        Ok(code) => code,
        Err(e) if broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", message(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes (see [`recording::chain_text`]).
fn message(e: &anyhow::Error) -> String {
    recording::chain_text(e.as_ref())
}

/// `bellows dump ... | head` closes our stdout early; that is not an error.
fn broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe))
}
