//! `quadgain step`: the position-step response (rise, settling, overshoot).
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use quadgain_env::eval;
use quadgain_control::ControllerKind;
use quadgain_sim::Scenario;

use super::common;
use crate::error::CliError;

/// Fly the built-in `step` scenario and print rise time (10-90 %), settling time (5 % band) and
/// overshoot of the stepped axis.
#[derive(Debug, Args)]
pub struct StepArgs {
    /// controller name
    #[arg(long, default_value = "hybrid-fixed")]
    pub controller: String,
    /// master seed (default: the scenario's own)
    #[arg(long)]
    pub seed: Option<u64>,
    /// exported regulator for the adaptive controllers (default: the shipped one,
    /// tuned/regulator.*, embedded in the binary): an export folder, its manifest .json,
    /// its .safetensors or their stem
    #[arg(long)]
    pub regulator: Option<PathBuf>,
    /// print one JSON object
    #[arg(long)]
    pub json: bool,
}

/// Run `step`.
///
/// # Errors
/// Bad names, regulator or output errors.
pub fn run(args: &StepArgs) -> Result<(), CliError> {
    let scenario = Scenario::builtin("step")?;
    let kind = ControllerKind::from_name(&args.controller)?;
    let regulators = common::regulators(args.regulator.as_ref())?;
    let path = Arc::new(scenario.path.build(&scenario.path_options)?);
    let factory = || regulators.make(kind);
    let (row, _) = eval::evaluate(&scenario, path, kind, args.seed.unwrap_or(scenario.seed), &factory)?;
    let mut out = std::io::stdout().lock();
    if args.json {
        let v = serde_json::json!({
            "controller": row.controller, "seed": row.seed, "success": row.success,
            "rise_time_s": row.rise_time_s, "settling_time_s": row.settling_time_s,
            "overshoot_pct": row.overshoot_pct, "rmse_m": row.rmse_m,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        let opt = |v: Option<f64>| v.map_or_else(|| "not reached".to_string(), |x| format!("{x:.3}"));
        writeln!(out, "controller   {}", row.controller)?;
        writeln!(out, "rise time    {} s", opt(row.rise_time_s))?;
        writeln!(out, "settling     {} s", opt(row.settling_time_s))?;
        writeln!(out, "overshoot    {} %", opt(row.overshoot_pct))?;
    }
    Ok(())
}
