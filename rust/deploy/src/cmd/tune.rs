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
    /// effort weight w_e of the objective: score = mean of RMSE + w_e C / C_ref + 10 crashed
    /// (docs/CONTROL.md, "The tuner's objective")
    #[arg(long, default_value_t = tune::SHIPPED_EFFORT_WEIGHT, value_parser = parse_weight)]
    pub effort_weight: f64,
    /// output file: its folder must exist (checked before tuning); written atomically
    #[arg(long, default_value = "tuned/gains.json")]
    pub out: PathBuf,
    /// write the Pareto sweep here instead of a gains file: each controller tuned at each of
    /// --effort-weights (same budget and seed), its gains flown on the study's nominal EuRoC
    /// flights as the study flies them (tuned/pareto.json; docs/CONTROL.md)
    #[arg(long, conflicts_with = "effort_weight")]
    pub pareto: Option<PathBuf>,
    /// the sweep's effort weights (comma list, strictly increasing, each >= 0); with --pareto
    #[arg(long, value_delimiter = ',', requires = "pareto", value_parser = parse_weight)]
    pub effort_weights: Vec<f64>,
}

/// A clap parser of an effort weight (finite, >= 0).
fn parse_weight(text: &str) -> Result<f64, String> {
    let w: f64 = text.trim().parse().map_err(|e| format!("`{text}`: {e} (a number >= 0)"))?;
    if w.is_finite() && w >= 0.0 {
        Ok(w)
    } else {
        Err(format!("{w} is not a finite number >= 0"))
    }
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
    if let Some(p) = &args.pareto {
        return pareto(args, p);
    }
    // opened before the (long) tuning run, so that a missing folder fails now
    let out = AtomicFile::create(&args.out, &[] as &[&Path])?;
    let config = TuneConfig {
        iterations: args.iterations,
        population: args.population,
        elite: args.elite,
        seed: args.seed,
        effort_weight: args.effort_weight,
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
            "{:<16} default score {:.4} -> tuned {:.4} (RMSE {:.4} m, chattering {:.2} C_ref, {} crashed; {} flights, {:.1} s)",
            kind.name(),
            r.default_score,
            r.best_score,
            r.best_terms.rmse_m,
            r.best_terms.chattering,
            r.best_terms.crashes,
            r.evaluations,
            started.elapsed().as_secs_f64()
        )?;
        report.insert(
            kind.name().to_string(),
            serde_json::json!({"default_score": r.default_score, "best_score": r.best_score, "best_terms": r.best_terms, "theta": r.theta, "flights": r.evaluations}),
        );
        controllers.insert(kind.name().to_string(), r.gains);
    }
    let command = format!(
        "quadgain tune --controllers {} --iterations {} --population {} --elite {} --seed {} --effort-weight {} --out {}",
        args.controllers,
        args.iterations,
        args.population,
        args.elite,
        args.seed,
        args.effort_weight,
        args.out.display()
    );
    let objective = objective(config.effort_weight)?;
    let file = match kept {
        None => TunedGains {
            command,
            report: serde_json::json!({"budget": config, "score": SCORE, "objective": objective, "controllers": report}),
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
            old.report = serde_json::json!({"budget": config, "score": SCORE, "objective": objective, "controllers": old_report});
            old
        }
    };
    let text = serde_json::to_string_pretty(&file)? + "\n";
    out.commit(|w| w.write_all(text.as_bytes()))?;
    writeln!(err, "wrote {} (rebuild to embed it)", args.out.display())?;
    Ok(())
}

/// What the score of a candidate is (written into the report).
const SCORE: &str = "mean over the tuning flights of RMSE [m] + w_e * C / C_ref + 10 * crashed \
                     (C: the study's torque chattering, N m/s; C_ref: mpc-pid's at its defaults)";

/// The objective and the tuning set, for the gains file's provenance.
fn objective(effort_weight: f64) -> Result<serde_json::Value, CliError> {
    Ok(serde_json::json!({
        "effort_weight": effort_weight,
        "chattering_ref_nms": tune::CHATTERING_REF_NMS,
        "tuning_set": quadgain_env::pareto::TuningSetInfo::current()?,
    }))
}

/// `tune --pareto FILE`: the sweep of the effort weight (`quadgain_env::pareto`).
fn pareto(args: &TuneArgs, path: &Path) -> Result<(), CliError> {
    use quadgain_env::pareto::{self, ParetoFile, TuningSetInfo, PARETO_SCHEMA};
    let out = AtomicFile::create(path, &[] as &[&Path])?;
    pareto::check_weights(&args.effort_weights)?;
    let budget = TuneConfig {
        iterations: args.iterations,
        population: args.population,
        elite: args.elite,
        seed: args.seed,
        ..TuneConfig::default()
    };
    let kinds = common::controllers(&args.controllers)?;
    let part = quadgain_env::study::EurocSpec::default();
    let source = quadgain_control::regulators::RegulatorSource::shipped()?;
    let mut err = std::io::stderr().lock();
    let mut tuned: std::collections::BTreeMap<&'static str, Vec<pareto::Tuned>> = std::collections::BTreeMap::new();
    let mut fronts = Vec::new();
    for kind in kinds {
        let gains_of = if kind == ControllerKind::Hybrid { ControllerKind::HybridFixed } else { kind };
        if !tuned.contains_key(gains_of.name()) {
            let started = std::time::Instant::now();
            let t = pareto::tune_weights(gains_of, &args.effort_weights, &budget)?;
            for p in &t {
                writeln!(
                    err,
                    "{:<16} w_e {:<8} score {:.4}: RMSE {:.4} m, chattering {:.2} C_ref, {} crashed",
                    gains_of.name(),
                    p.effort_weight,
                    p.result.best_score,
                    p.result.best_terms.rmse_m,
                    p.result.best_terms.chattering,
                    p.result.best_terms.crashes
                )?;
            }
            writeln!(err, "{:<16} tuned at {} weights in {:.1} s", gains_of.name(), t.len(), started.elapsed().as_secs_f64())?;
            tuned.insert(gains_of.name(), t);
        }
        let factory = || source.make(kind);
        let f = pareto::front(kind, gains_of, &tuned[gains_of.name()], &part, &factory, &source.label(kind))?;
        for p in &f.points {
            writeln!(
                err,
                "{:<16} w_e {:<8} EuRoC: RMSE median {:.4} m, chattering median {:.3} N m/s, {}/{} flown",
                kind.name(),
                p.effort_weight,
                p.evaluation.rmse_m_median,
                p.evaluation.chattering_median,
                p.evaluation.successes,
                p.evaluation.flights
            )?;
        }
        fronts.push(f);
    }
    let rule = pareto::rule(&fronts);
    let weights: Vec<String> = args.effort_weights.iter().map(ToString::to_string).collect();
    let command = format!(
        "quadgain tune --controllers {} --iterations {} --population {} --elite {} --seed {} --pareto {} --effort-weights {}",
        args.controllers,
        args.iterations,
        args.population,
        args.elite,
        args.seed,
        path.display(),
        weights.join(",")
    );
    writeln!(err, "knees {:?}: the rule picks w_e = {:?}", rule.knees, rule.chosen_effort_weight)?;
    let file = ParetoFile {
        schema: PARETO_SCHEMA,
        command,
        budget,
        chattering_ref_nms: tune::CHATTERING_REF_NMS,
        tuning_set: TuningSetInfo::current()?,
        evaluation: part,
        effort_weights: args.effort_weights.clone(),
        rule,
        fronts,
    };
    let text = serde_json::to_string_pretty(&file)? + "\n";
    out.commit(|w| w.write_all(text.as_bytes()))?;
    writeln!(err, "wrote {}", path.display())?;
    Ok(())
}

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
