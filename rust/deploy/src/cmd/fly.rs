//! `quadgain fly`: one flight, with its metrics.
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use quadgain_env::eval;
use quadgain_control::ControllerKind;

use super::common::{self, RegulatorSource};
use crate::error::CliError;

/// Fly one scenario with one controller and print its metrics.
///
/// The JSON output is one comparison row (fields documented in docs/CLI.md). The DRR needs a
/// second, disturbance-free flight with the same seed, which `fly` also runs.
#[derive(Debug, Args)]
pub struct FlyArgs {
    /// built-in scenario (see `quadgain scenario list`)
    #[arg(long, default_value = "V1_02_medium")]
    pub scenario: Option<String>,
    /// a scenario JSON file instead of a built-in name
    #[arg(long)]
    pub scenario_file: Option<PathBuf>,
    /// controller: cascade-pid, mpc-pid, hybrid-fixed, hybrid, hybrid-no-smdob, hybrid-no-hinf
    #[arg(long, default_value = "hybrid-fixed")]
    pub controller: String,
    /// master seed (default: the scenario's own)
    #[arg(long)]
    pub seed: Option<u64>,
    /// fly this trajectory file (quadgain CSV, EuRoC ASL or TUM) instead of the scenario's path
    #[arg(long)]
    pub path_file: Option<PathBuf>,
    /// exported regulator (manifest .json or .safetensors of training/export.py) for hybrid
    #[arg(long)]
    pub regulator: Option<PathBuf>,
    /// print one JSON object
    #[arg(long)]
    pub json: bool,
    /// write the per-period flight log as CSV
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// Run `fly`.
///
/// # Errors
/// Bad names or files, regulator errors, output errors.
pub fn run(args: &FlyArgs) -> Result<(), CliError> {
    let scenario = common::scenario(args.scenario.as_deref(), args.scenario_file.as_ref(), args.path_file.as_ref())?;
    let kind = ControllerKind::from_name(&args.controller)?;
    let regulators = RegulatorSource::load(args.regulator.as_ref())?;
    let seed = args.seed.unwrap_or(scenario.seed);
    let path = Arc::new(scenario.path.build(&scenario.path_options)?);
    let factory = || regulators.make(kind);
    let (row, log) = eval::evaluate(&scenario, path, kind, seed, &factory)?;
    if let Some(file) = &args.log {
        let mut f = std::io::BufWriter::new(std::fs::File::create(file).map_err(|e| CliError::File(file.clone(), e))?);
        log.write_csv(&mut f).map_err(|e| CliError::File(file.clone(), e))?;
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&row)?)?;
    } else {
        let opt = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.3}"));
        writeln!(out, "scenario        {}", row.scenario)?;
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
