//! The `quadgain` command-line tool.
//!
//! Each subcommand lives in its own module under `cmd/` and exposes an `Args` struct (clap
//! derive) and a `run(&Args) -> Result<(), CliError>`; `main` only dispatches. Errors are
//! printed as `error: ...` on stderr with exit status 2 (clap's own usage errors also exit 2).
#![deny(missing_docs)]
// Doc comments on the clap types double as `--help` text, where backticks would show literally.
#![allow(clippy::doc_markdown)]

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod error;

use error::CliError;

/// quadgain: quadrotor flight control (hybrid H-infinity MPC + adaptive PID + SMDOB).
#[derive(Debug, Parser)]
#[command(name = "quadgain", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Reference paths: list the shipped EuRoC sequences, summarise a path as it will be flown.
    #[command(subcommand)]
    Path(cmd::path::PathCommand),
}

fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Path(c) => cmd::path::run(c),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
