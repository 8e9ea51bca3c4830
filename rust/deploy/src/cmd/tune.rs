//! `quadgain tune`: tune every fixed-gain controller with one optimiser and one budget.
use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;
use quadgain_env::tune::{self, TuneConfig};
use quadgain_control::tuned::TunedGains;
use quadgain_control::ControllerKind;

use super::common;
use crate::error::CliError;
use quadgain_env::output::AtomicFile;

/// Tune the controllers' fixed gains (CEM, same budget for each) on the training scenarios
/// and seeds, and write the gains file that the build embeds (tuned/gains.json).
///
/// Tuning some controllers into an existing file (`--controllers se3`) keeps the other
/// controllers' entries as they are; this needs the file's budget to be the one asked for (the
/// same budget for every controller), and the new entries record their command under
/// `report.controllers.<name>.command`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// controllers to tune (comma list or `all`; `hybrid` flies hybrid-fixed's gains)
    #[arg(long, default_value = "all")]
    pub controllers: String,
    /// CEM iterations, 1 to 1000 (MAX_ITERATIONS)
    #[arg(long, default_value_t = TuneConfig::default().iterations, value_parser = bounded(1, MAX_ITERATIONS))]
    pub iterations: usize,
    /// candidates per iteration, 2 to 1000 (MAX_POPULATION)
    #[arg(long, default_value_t = TuneConfig::default().population, value_parser = bounded(2, MAX_POPULATION))]
    pub population: usize,
    /// elite size, 1 to the population
    #[arg(long, default_value_t = TuneConfig::default().elite, value_parser = bounded(1, MAX_POPULATION))]
    pub elite: usize,
    /// seed of the candidate stream
    #[arg(long, default_value_t = TuneConfig::default().seed)]
    pub seed: u64,
    /// output file: its folder must exist (checked before tuning); written atomically
    #[arg(long, default_value = "tuned/gains.json")]
    pub out: PathBuf,
}

/// Most CEM iterations `tune` accepts (the default is 10).
pub const MAX_ITERATIONS: usize = 1000;
/// Most candidates per iteration `tune` accepts (the default is 16): with [`MAX_ITERATIONS`],
/// at most a million candidates, each a handful of training flights.
pub const MAX_POPULATION: usize = 1000;
/// Largest existing gains file `tune --out` reads to keep its other entries (1 MiB; the
/// shipped one is about 10 kB).
pub const MAX_GAINS_FILE_BYTES: u64 = 1 << 20;

/// A clap parser of an integer in `lo..=hi` (the message names the range; clap adds the flag).
fn bounded(lo: usize, hi: usize) -> impl Fn(&str) -> Result<usize, String> + Clone {
    move |text: &str| {
        let n: usize = text.trim().parse().map_err(|e| format!("`{text}`: {e} (a whole number in {lo}..={hi})"))?;
        if (lo..=hi).contains(&n) {
            Ok(n)
        } else {
            Err(format!("{n} is not in {lo}..={hi}"))
        }
    }
}

/// Run `tune`.
///
/// # Errors
/// Bad names or budget, output errors.
pub fn run(args: &TuneArgs) -> Result<(), CliError> {
    // opened before the (long) tuning run, so that a missing folder fails now
    let out = AtomicFile::create(&args.out, &[] as &[&Path])?;
    let config = TuneConfig {
        iterations: args.iterations,
        population: args.population,
        elite: args.elite,
        seed: args.seed,
        ..TuneConfig::default()
    };
    let kinds: Vec<ControllerKind> =
        common::controllers(&args.controllers)?.into_iter().filter(|k| *k != ControllerKind::Hybrid).collect();
    let kept = kept_entries(&args.out, &config, &kinds)?;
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
    let file = match kept {
        None => TunedGains {
            command,
            report: serde_json::json!({"budget": config, "score": SCORE, "controllers": report}),
            controllers,
        },
        Some(mut old) => {
            let mut old_report = old.report.get("controllers").and_then(serde_json::Value::as_object).cloned().unwrap_or_default();
            for (name, mut entry) in report {
                if let Some(e) = entry.as_object_mut() {
                    e.insert("command".into(), serde_json::Value::String(command.clone()));
                }
                old_report.insert(name, entry);
            }
            old.controllers.extend(controllers);
            old.report = serde_json::json!({"budget": config, "score": SCORE, "controllers": old_report});
            old
        }
    };
    let text = serde_json::to_string_pretty(&file)? + "\n";
    out.commit(|w| w.write_all(text.as_bytes()))?;
    writeln!(err, "wrote {} (rebuild to embed it)", args.out.display())?;
    Ok(())
}

/// What the score of a candidate is (written into the report).
const SCORE: &str = "mean over training flights of RMSE [m] + 10 * crashed";

/// The existing gains file at `out` when tuning `kinds` leaves some of its entries in place
/// (`None` when there is no file or every entry is retuned).
///
/// # Errors
/// The file cannot be read or parsed, or it was tuned with another budget than `config`
/// ([`CliError::TuneBudgetMismatch`]: every controller is tuned with the same budget).
fn kept_entries(out: &Path, config: &TuneConfig, kinds: &[ControllerKind]) -> Result<Option<TunedGains>, CliError> {
    if !out.exists() {
        return Ok(None);
    }
    let text = quadgain_sim::limits::read_text_bounded(out, MAX_GAINS_FILE_BYTES).map_err(|e| {
        CliError::File(
            out.to_path_buf(),
            match e {
                quadgain_sim::limits::BoundedReadError::Io(e) => e,
                quadgain_sim::limits::BoundedReadError::TooLarge(n) => {
                    std::io::Error::other(format!("larger than {n} bytes (MAX_GAINS_FILE_BYTES)"))
                }
                quadgain_sim::limits::BoundedReadError::NotUtf8(e) => std::io::Error::new(std::io::ErrorKind::InvalidData, e),
            },
        )
    })?;
    let old = TunedGains::from_json(&text, &out.display().to_string())?;
    if old.controllers.keys().all(|name| kinds.iter().any(|k| k.name() == name)) {
        return Ok(None);
    }
    let budget = serde_json::to_value(config)?;
    let file_budget = old.report.get("budget").cloned().unwrap_or(serde_json::Value::Null);
    if file_budget != budget {
        return Err(CliError::TuneBudgetMismatch { path: out.to_path_buf(), file_budget: file_budget.to_string(), budget: budget.to_string() });
    }
    Ok(Some(old))
}
