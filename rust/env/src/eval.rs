//! Evaluation: fly a (scenario, controller, seed) triple with its calm twin and report a row.
//!
//! The **calm twin** ([`calm_twin`]) is the same run (same scenario, controller, seed, so the
//! same sensor-noise draws) with every disturbance off: wind and disturbance torques scaled to
//! zero and motor faults removed; the DRR compares the two (see
//! `quadgain_control::metrics`). Every controller is evaluated by this one function, so every figure is
//! computed identically.
use std::sync::Arc;

use quadgain_sim::path::Path;
use quadgain_sim::Scenario;
use serde::{Deserialize, Serialize};

use quadgain_control::flight::{ControllerKind, CrashReason, FlightConfig, FlightLoop, FlightStatus};
use quadgain_control::log::FlightLog;
use quadgain_control::mpc::MpcCounters;
use quadgain_control::metrics::Metrics;
use quadgain_control::regulator::Regulator;
use quadgain_control::{config_for, ControlError};

/// One row of a comparison (JSON field names are part of the CLI's documented output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// scenario name
    pub scenario: String,
    /// controller name
    pub controller: String,
    /// master seed
    pub seed: u64,
    /// what supplied `alpha` (`zero` = the fixed base gains)
    pub regulator: String,
    /// no crash and no geofence breach
    pub success: bool,
    /// why the run ended early, if it did
    pub crash_reason: Option<String>,
    /// the same reason as a typed value (`tilt`, `floor`, `lost_track`, `non_finite_state`,
    /// `geofence`; `null` when the whole duration was flown)
    #[serde(default)]
    pub crash: Option<CrashReason>,
    /// seconds flown
    pub flown_s: f64,
    /// position RMSE, m
    pub rmse_m: f64,
    /// position RMSE as % of the reference path length flown
    pub rmse_pct_path: Option<f64>,
    /// largest position error, m
    pub max_err_m: f64,
    /// RMS of the high-pass filtered body rates, rad/s
    pub attitude_osc: f64,
    /// total variation per second of the PID torques, N m/s (mean of roll, pitch, yaw)
    pub chattering: f64,
    /// disturbance rejection ratio in [0, 1] (`None` for a scenario without disturbance)
    pub drr: Option<f64>,
    /// position-step rise time (10-90 %), s (step scenario only)
    pub rise_time_s: Option<f64>,
    /// position-step settling time (5 % band), s (step scenario only)
    pub settling_time_s: Option<f64>,
    /// position-step overshoot, % (step scenario only)
    pub overshoot_pct: Option<f64>,
    /// MPC solve time median, us
    pub mpc_p50_us: Option<f64>,
    /// MPC solve time 99th percentile, us
    pub mpc_p99_us: Option<f64>,
    /// MPC solve time maximum, us
    pub mpc_max_us: Option<f64>,
    /// MPC steps that used the fallback command (budget exceeded, infeasible, iteration limit,
    /// numerical error)
    pub mpc_fallbacks: usize,
    /// the MPC's time budget per solve, us (`None`: no budget, the default)
    pub mpc_time_budget_us: Option<f64>,
    /// MPC steps by the tier that solved them, and fallbacks by cause (`None` for the cascade)
    pub mpc_counters: Option<MpcCounters>,
}

/// A factory of fresh regulators (one per run; the calm twin gets its own).
pub type RegulatorFactory<'a> = &'a (dyn Fn() -> Result<Box<dyn Regulator>, ControlError> + Sync);

/// Fly one run to the end; returns the loop (for its metrics config) and the log.
///
/// # Errors
/// Loop construction or regulator errors.
pub fn fly(
    scenario: &Scenario,
    path: Arc<Path>,
    kind: ControllerKind,
    config: &FlightConfig,
    seed: u64,
    regulator: &mut dyn Regulator,
) -> Result<(FlightLoop, FlightLog), ControlError> {
    let mut flight = FlightLoop::with_path(scenario, path, kind, config.clone(), seed)?;
    let mut log = FlightLog::with_capacity(flight.periods() as usize + 1);
    flight.run(regulator, Some(&mut log))?;
    Ok((flight, log))
}

/// Evaluate one triple (and its calm twin).
///
/// # Errors
/// Loop construction, regulator or metrics errors.
pub fn evaluate(
    scenario: &Scenario,
    path: Arc<Path>,
    kind: ControllerKind,
    seed: u64,
    regulators: RegulatorFactory<'_>,
) -> Result<(EvalRow, FlightLog), ControlError> {
    evaluate_with(scenario, path, kind, seed, regulators, true)
}

/// Evaluate one triple, with its calm twin only when `with_calm_twin` (without it the row's
/// `drr` is `None` and the run costs one flight instead of two).
///
/// # Errors
/// Loop construction, regulator or metrics errors.
pub fn evaluate_with(
    scenario: &Scenario,
    path: Arc<Path>,
    kind: ControllerKind,
    seed: u64,
    regulators: RegulatorFactory<'_>,
    with_calm_twin: bool,
) -> Result<(EvalRow, FlightLog), ControlError> {
    evaluate_config(scenario, path, kind, &config_for(kind), seed, regulators, with_calm_twin)
}

/// [`evaluate_with`] with an explicit loop configuration (e.g. gains other than the tuned
/// ones: the Pareto sweep, `crate::pareto`).
///
/// # Errors
/// Loop construction, regulator or metrics errors.
pub fn evaluate_config(
    scenario: &Scenario,
    path: Arc<Path>,
    kind: ControllerKind,
    config: &FlightConfig,
    seed: u64,
    regulators: RegulatorFactory<'_>,
    with_calm_twin: bool,
) -> Result<(EvalRow, FlightLog), ControlError> {
    let mut regulator = regulators()?;
    let regulator_name = regulator.name().to_string();
    let (flight, log) = fly(scenario, Arc::clone(&path), kind, config, seed, regulator.as_mut())?;
    let calm_log = if with_calm_twin {
        let calm = calm_twin(scenario);
        Some(fly(&calm, path, kind, config, seed, regulators()?.as_mut())?.1)
    } else {
        None
    };
    let m = flight.metrics(&log, calm_log.as_ref())?;
    let mut r = row(scenario, kind, seed, &flight, &m, &log);
    r.regulator = regulator_name;
    Ok((r, log))
}

/// The calm twin of `scenario`: every disturbance off (wind, gusts, turbulence and disturbance
/// torques through `intensity_scale = 0`, and every motor fault removed); sensor noise stays
/// (it is measurement, not a disturbance to reject, and its draws are the same for the same
/// seed), and so do the parameter perturbation and the path.
#[must_use]
pub fn calm_twin(scenario: &Scenario) -> Scenario {
    let mut calm = scenario.clone();
    calm.disturbance.intensity_scale = 0.0;
    calm.faults = quadgain_sim::FaultConfig::default();
    calm
}

/// The study's **chattering**, N m/s: the total variation per second of the commanded roll,
/// pitch and yaw torques (`Metrics::chattering_pid[0..3]`, inner-rate when the metrics come from
/// `FlightLoop::metrics`), averaged over the three axes. The gain tuner's effort term
/// (`crate::tune`) uses this same function.
#[must_use]
pub fn torque_chattering(m: &Metrics) -> f64 {
    (m.chattering_pid[0] + m.chattering_pid[1] + m.chattering_pid[2]) / 3.0
}

fn row(scenario: &Scenario, kind: ControllerKind, seed: u64, flight: &FlightLoop, m: &Metrics, log: &FlightLog) -> EvalRow {
    let crash = match flight.status() {
        FlightStatus::Crashed(r) => Some(r),
        _ => None,
    };
    let fallbacks = log.records().iter().filter(|r| r.mpc_status.is_fallback()).count();
    EvalRow {
        scenario: scenario.name.clone(),
        controller: kind.name().to_string(),
        seed,
        regulator: String::new(),
        success: m.success,
        crash_reason: crash.map(|r| r.describe().to_string()),
        crash,
        flown_s: flight.time(),
        rmse_m: m.position_rmse_m,
        rmse_pct_path: m.position_rmse_pct_path,
        max_err_m: m.max_position_error_m,
        attitude_osc: m.attitude_oscillation_rad_s,
        chattering: torque_chattering(m),
        drr: m.drr,
        rise_time_s: m.step.as_ref().and_then(|s| s.rise_time_s),
        settling_time_s: m.step.as_ref().and_then(|s| s.settling_time_s),
        overshoot_pct: m.step.as_ref().map(|s| s.overshoot_pct),
        mpc_p50_us: m.mpc_solve_time.as_ref().map(|s| s.p50_s * 1e6),
        mpc_p99_us: m.mpc_solve_time.as_ref().map(|s| s.p99_s * 1e6),
        mpc_max_us: m.mpc_solve_time.as_ref().map(|s| s.max_s * 1e6),
        mpc_fallbacks: fallbacks,
        mpc_time_budget_us: flight.mpc().and_then(|m| m.config().time_budget_us),
        mpc_counters: flight.mpc().map(quadgain_control::mpc::Mpc::counters),
    }
}
