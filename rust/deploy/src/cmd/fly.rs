//! `quadgain fly`: one flight, with its metrics.
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::Args;
use quadgain_env::eval;
use quadgain_control::ControllerKind;

use super::common;
use crate::error::CliError;
use quadgain_env::output::AtomicFile;

/// Fly one scenario with one controller and print its metrics.
///
/// The JSON output is one comparison row (fields documented in docs/CLI.md). The DRR needs a
/// second, disturbance-free flight with the same seed, which `fly` also runs.
#[derive(Debug, Args)]
pub struct FlyArgs {
    /// built-in scenario (see `quadgain scenario list`)
    #[arg(long, default_value = "V1_02_medium")]
    pub scenario: Option<String>,
    /// a scenario JSON file instead of a built-in name (conflicts with --scenario)
    #[arg(long, conflicts_with = "scenario")]
    pub scenario_file: Option<PathBuf>,
    /// controller: cascade-pid, mpc-pid, hybrid-fixed, hybrid, hybrid-no-smdob, hybrid-no-hinf, se3, indi, l1-se3
    #[arg(long, default_value = "hybrid-fixed")]
    pub controller: String,
    /// master seed (default: the scenario's own)
    #[arg(long)]
    pub seed: Option<u64>,
    /// fly this trajectory file (quadgain CSV, EuRoC ASL or TUM) instead of the scenario's
    /// path, to its end (the scenario's duration_s is dropped unless --duration is given)
    #[arg(long)]
    pub path_file: Option<PathBuf>,
    /// flight length, s, at most 3600 (default: the scenario's duration_s, else the path's)
    #[arg(long, value_name = "S", value_parser = common::parse_duration)]
    pub duration: Option<f64>,
    /// exported regulator for the adaptive controllers (default: the shipped one,
    /// tuned/regulator.*, embedded in the binary): an export folder, its manifest .json,
    /// its .safetensors or their stem
    #[arg(long)]
    pub regulator: Option<PathBuf>,
    /// print one JSON object
    #[arg(long)]
    pub json: bool,
    /// write the per-period flight log as CSV (columns in docs/CLI.md); its folder must
    /// exist, it must not be an input (nor a link to one), nor a FIFO or device; it is
    /// written atomically (a symbolic link to a regular file is written through)
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// Run `fly`.
///
/// # Errors
/// Bad names or files, regulator errors, output errors.
pub fn run(args: &FlyArgs) -> Result<(), CliError> {
    let scenario = common::scenario(
        args.scenario.as_deref(),
        args.scenario_file.as_ref(),
        args.path_file.as_ref(),
        args.duration,
    )?;
    let path_file = common::path_file(&scenario).map(str::to_owned);
    let kind = ControllerKind::from_name(&args.controller)?;
    // the regulator is loaded (quickly) first, so the files it read are known as inputs
    let regulators = common::regulators(args.regulator.as_ref())?;
    // the log file is opened (as a temporary file beside it) before flying, so a bad folder,
    // a FIFO or device, or an input named as the log (any file read: scenario, path,
    // regulator manifest or weights, through links) fails now, not after the flight
    let log_file = match &args.log {
        Some(target) => {
            let mut inputs: Vec<&Path> = [&args.scenario_file, &args.path_file, &args.regulator]
                .into_iter()
                .flatten()
                .map(PathBuf::as_path)
                .collect();
            if let Some(p) = &path_file {
                inputs.push(Path::new(p));
            }
            inputs.extend(regulators.files().iter().map(PathBuf::as_path));
            Some(AtomicFile::create(target, &inputs)?)
        }
        None => None,
    };
    let seed = args.seed.unwrap_or(scenario.seed);
    let path = Arc::new(scenario.path.build(&scenario.path_options)?);
    let factory = || regulators.make(kind);
    let (mut row, log) = eval::evaluate(&scenario, path, kind, seed, &factory)?;
    row.regulator = regulators.label(kind);
    if let Some(file) = log_file {
        file.commit(|mut w| log.write_csv(&mut w))?;
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        let mut value = serde_json::to_value(&row)?;
        if let serde_json::Value::Object(map) = &mut value {
            map.insert("path_file".into(), path_file.into());
        }
        writeln!(out, "{}", serde_json::to_string_pretty(&value)?)?;
    } else {
        let opt = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.3}"));
        writeln!(out, "scenario        {}", row.scenario)?;
        if let Some(p) = &path_file {
            writeln!(out, "path file       {p}")?;
        }
        writeln!(out, "controller      {} (regulator: {})", row.controller, row.regulator)?;
        writeln!(out, "seed            {}", row.seed)?;
        writeln!(
            out,
            "outcome         {}",
            if row.success { "completed".to_string() } else { format!("FAILED: {}", row.crash_reason.clone().unwrap_or_default()) }
        )?;
        writeln!(out, "flown           {:.2} s", row.flown_s)?;
        writeln!(out, "position RMSE   {:.4} m ({} % of path)", row.rmse_m, opt(row.rmse_pct_path))?;
        writeln!(out, "max error       {:.4} m", row.max_err_m)?;
        writeln!(out, "attitude osc.   {:.4} rad/s", row.attitude_osc)?;
        writeln!(out, "DRR             {}", opt(row.drr))?;
        writeln!(out, "MPC solve       p50 {} us, p99 {} us, max {} us, fallbacks {}", opt(row.mpc_p50_us), opt(row.mpc_p99_us), opt(row.mpc_max_us), row.mpc_fallbacks)?;
    }
    Ok(())
}
