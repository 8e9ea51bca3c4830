//! `quadgain tune`: tune every fixed-gain controller with one optimiser and one budget.
use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use quadgain_env::tune::{self, TuneConfig};
use quadgain_control::tuned::TunedGains;
use quadgain_control::ControllerKind;

use super::common;
use crate::error::CliError;
use crate::output::AtomicFile;

/// Tune the controllers' fixed gains (CEM, same budget for each) on the training scenarios
/// and seeds, and write the gains file that the build embeds (tuned/gains.json).
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// controllers to tune (comma list or `all`; `hybrid` flies hybrid-fixed's gains)
    #[arg(long, default_value = "all")]
    pub controllers: String,
    /// CEM iterations
    #[arg(long, default_value_t = TuneConfig::default().iterations)]
    pub iterations: usize,
    /// candidates per iteration
    #[arg(long, default_value_t = TuneConfig::default().population)]
    pub population: usize,
    /// elite size
    #[arg(long, default_value_t = TuneConfig::default().elite)]
    pub elite: usize,
    /// seed of the candidate stream
    #[arg(long, default_value_t = TuneConfig::default().seed)]
    pub seed: u64,
    /// output file: its folder must exist (checked before tuning); written atomically
    #[arg(long, default_value = "tuned/gains.json")]
    pub out: PathBuf,
}

/// Run `tune`.
///
/// # Errors
/// Bad names or budget, output errors.
pub fn run(args: &TuneArgs) -> Result<(), CliError> {
    // opened before the (long) tuning run, so that a missing folder fails now
    let out = AtomicFile::create(&args.out, &[])?;
    let config = TuneConfig {
        iterations: args.iterations,
        population: args.population,
        elite: args.elite,
        seed: args.seed,
        ..TuneConfig::default()
    };
    let kinds: Vec<ControllerKind> =
        common::controllers(&args.controllers)?.into_iter().filter(|k| *k != ControllerKind::Hybrid).collect();
    let mut controllers = std::collections::BTreeMap::new();
    let mut report = serde_json::Map::new();
    let mut err = std::io::stderr().lock();
    for kind in kinds {
        let started = std::time::Instant::now();
        let r = tune::tune(kind, &config)?;
        writeln!(
            err,
            "{:<16} default score {:.4} -> tuned {:.4}  ({} flights, {:.1} s)",
            kind.name(),
            r.default_score,
            r.best_score,
            r.evaluations,
            started.elapsed().as_secs_f64()
        )?;
        report.insert(
            kind.name().to_string(),
            serde_json::json!({"default_score": r.default_score, "best_score": r.best_score, "theta": r.theta, "flights": r.evaluations}),
        );
        controllers.insert(kind.name().to_string(), r.gains);
    }
    let command = format!(
        "quadgain tune --controllers {} --iterations {} --population {} --elite {} --seed {} --out {}",
        args.controllers,
        args.iterations,
        args.population,
        args.elite,
        args.seed,
        args.out.display()
    );
    let file = TunedGains {
        command,
        report: serde_json::json!({"budget": config, "score": "mean over training flights of RMSE [m] + 10 * crashed", "controllers": report}),
        controllers,
    };
    let text = serde_json::to_string_pretty(&file)? + "\n";
    out.commit(|w| w.write_all(text.as_bytes()))?;
    writeln!(err, "wrote {} (rebuild to embed it)", args.out.display())?;
    Ok(())
}
