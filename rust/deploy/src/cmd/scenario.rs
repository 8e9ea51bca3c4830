//! `quadgain scenario list|show`: the built-in scenarios.
use std::io::Write;

use clap::Subcommand;
use quadgain_sim::Scenario;

use crate::error::CliError;

/// Scenario subcommands.
#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// List the built-in scenarios (name and description).
    List {
        /// print a JSON list of {name, description, path}
        #[arg(long)]
        json: bool,
    },
    /// Print a built-in scenario as JSON (a starting point for your own --scenario-file).
    Show {
        /// built-in scenario name
        name: String,
    },
}

/// Run a scenario subcommand.
///
/// # Errors
/// Unknown name, or output errors.
pub fn run(cmd: &ScenarioCommand) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    match cmd {
        ScenarioCommand::List { json } => {
            let all: Vec<Scenario> =
                Scenario::builtin_names().iter().map(|n| Scenario::builtin(n)).collect::<Result<_, _>>()?;
            if *json {
                let rows: Vec<serde_json::Value> = all
                    .iter()
                    .map(|s| serde_json::json!({"name": s.name, "description": s.description, "path": s.path}))
                    .collect();
                writeln!(out, "{}", serde_json::to_string_pretty(&rows)?)?;
            } else {
                for s in &all {
                    writeln!(out, "{:<16} {}", s.name, s.description)?;
                }
            }
        }
        ScenarioCommand::Show { name } => {
            let s = Scenario::builtin(name)?;
            writeln!(out, "{}", serde_json::to_string_pretty(&s)?)?;
        }
    }
    Ok(())
}
