//! The `quadgain` command-line tool.
//!
//! Each subcommand lives in its own module under `cmd/` and exposes an `Args` struct (clap
//! derive) and a `run(&Args) -> Result<(), CliError>`; `main` only dispatches. Exit status:
//! 0 on success, and also when standard output is a pipe its reader closed early
//! (`quadgain fly --json | head`: the rest of the output is dropped quietly); 2 on any error,
//! printed as `error: ...` on stderr (clap's own usage errors, bad flag values included, also
//! exit 2); 130 after SIGINT or SIGTERM, with the temporary files of unfinished outputs
//! removed and every target left as it was.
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
    /// Built-in scenarios: list them, print one as JSON.
    #[command(subcommand)]
    Scenario(cmd::scenario::ScenarioCommand),
    /// Fly one scenario with one controller and print its metrics.
    Fly(cmd::fly::FlyArgs),
    /// Compare controllers on scenarios over several seeds (JSON rows or Markdown tables).
    Compare(cmd::compare::CompareArgs),
    /// The paper's whole study: scenario table, intensity sweep, Monte Carlo, urban canyon, step.
    Evaluate(cmd::evaluate::EvaluateArgs),
    /// Position-step response of a controller: rise time, settling time, overshoot.
    Step(cmd::step::StepArgs),
    /// Tune the controllers' fixed gains (one optimiser, one budget) on the training scenarios.
    Tune(cmd::tune::TuneArgs),
    /// The gain certificate: margins over the +-25 % family and the certified alpha box.
    Certify(cmd::certify::CertifyArgs),
    /// Benchmarks: closed-loop real-time factor, regulator and control-period latency.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
}

fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Path(c) => cmd::path::run(c),
        Command::Scenario(c) => cmd::scenario::run(c),
        Command::Fly(a) => cmd::fly::run(a),
        Command::Compare(a) => cmd::compare::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
        Command::Step(a) => cmd::step::run(a),
        Command::Tune(a) => cmd::tune::run(a),
        Command::Certify(a) => cmd::certify::run(a),
        Command::Bench(c) => cmd::bench::run(c),
    }
}

/// Exit status after SIGINT or SIGTERM (128 + SIGINT, as a shell reports it).
const INTERRUPTED: i32 = 130;

fn main() -> ExitCode {
    // Ctrl-C (or a kill) during a flight or tuning run: every output is still a temporary
    // file beside its target; remove them (the targets stay as they were) and exit. A
    // handler that cannot be installed (one already is) leaves the default behaviour.
    let _ = ctrlc::set_handler(|| {
        let _removed = quadgain_env::output::remove_pending_temp_files();
        eprintln!("error: interrupted; the unfinished outputs were removed");
        std::process::exit(INTERRUPTED);
    });
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_broken_pipe() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
