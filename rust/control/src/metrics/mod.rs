//! Figures of merit computed from a [`FlightLog`] (DESIGN section 9, the paper's Figs. 4-8).
//!
//! With records `k = 0..n` at times `t_k`, position error `e_k = p_k - p_ref_k` (m, 3-D):
//!
//! * **position RMSE** `sqrt(mean_k |e_k|^2)` (m; sample mean, the control period is uniform),
//!   and as a percentage of the reference path length `L = sum_k |p_ref_{k+1} - p_ref_k|`;
//!   **max error** `max_k |e_k|` (m).
//! * **step response** on one axis ([`step_metrics`]), normalised `r = (y - y0) / (y1 - y0)`
//!   after the step time: rise time from the first crossing of `r = 0.1` to the first crossing
//!   of `r = 0.9` (s); settling time from the step to the last exit of the band `|r - 1| <= 0.05`
//!   (s; `None` if the run ends outside the band); overshoot `100 max(0, max r - 1)` (%).
//!   Crossing times are linearly interpolated between samples.
//! * **attitude oscillation**: body rates through a first-order high-pass filter with cut-off
//!   `f_c` (default 1 Hz: the attitude motion needed to follow the paths flown lies mostly below
//!   0.3 Hz and is attenuated at least threefold, while oscillations of the 10-15 rad/s attitude
//!   loop, 1.6-2.4 Hz, and sensor noise pass with gain above 0.85),
//!   `h_k = a_k (h_{k-1} + w_k - w_{k-1})`, `a_k = tau / (tau + dt_k)`, `tau = 1 / (2 pi f_c)`,
//!   `h_0 = 0`; reported as `sqrt(mean_k |h_k|^2)` (rad/s).
//! * **control chattering**: total variation per second, `sum_k |u_{k+1} - u_k| / (t_n - t_0)`, of
//!   each MPC command, each PID output and (averaged over the four) the rotor commands.
//! * **success**: no crash and no geofence breach, as reported by the closed loop.
//! * **MPC solve time**: p50, p99 (nearest rank) and max over the periods where it ran (s).
//!
//! # Disturbance rejection ratio (DRR)
//!
//! Defined once, from a pair of runs with the same seed, path, controller and duration: the
//! disturbed run and its *calm twin* with every disturbance switched off. With the error
//! difference `De_k = e_k^dist - e_k^calm` (paired by step) and the disturbance acceleration
//! `a_d` recorded along the disturbed run,
//!
//! ```text
//! D_ref = RMS_k |a_d,k| / omega_ref^2          (m; omega_ref = 2 rad/s by default)
//! DRR   = 1 - min(1, RMS_k |De_k| / D_ref)      in [0, 1]
//! ```
//!
//! `D_ref` is the displacement the disturbance would cause through a loop of bandwidth
//! `omega_ref` (the quasi-static deflection `a / omega^2`), so DRR measures the fraction of
//! that deflection the controller removes. Subtracting the calm twin removes the controller's
//! own tracking error, so DRR isolates the disturbance's effect; the same `omega_ref` is used for
//! every controller. DRR is 1 when the disturbed and calm errors coincide and 0 when the error
//! difference reaches `D_ref`. It is `None` when `a_d` is zero throughout (nothing to reject).
//! If one run ended early (crash), the common prefix is used; the crash is reported by `success`.
//!
//! **The scale `omega_ref`.** `D_ref` must be of the order of the error differences the
//! controllers leave, or the DRR saturates. With `omega_ref = 1 rad/s`, `D_ref` (about 0.5 m for
//! the presets' 0.5 m/s^2) was some 20 times every controller's error difference: every DRR sat
//! within 0.1 of 1. With 4 rad/s (3 cm) the controllers without the observer clipped at 0. The
//! default, 2 rad/s (`D_ref` about 12 cm for 0.5 m/s^2), lies below the position loops'
//! bandwidths (about 2.6-3.5 rad/s from the step's 10-90 % rise times, `2.2 / t_r`), so `D_ref`
//! is the deflection of a loop somewhat slower than any flown, and on the `EuRoC` table no
//! controller clips at either end (benchmarks/RESULTS.md).
//!
//! **The calm twin** (`quadgain_env::eval::calm_twin`) switches off wind, gusts, turbulence and
//! disturbance torques and removes motor faults; sensor noise stays (same draws).
mod inner_rate;

use serde::{Deserialize, Serialize};

pub use inner_rate::{InnerRateStats, InnerSample};

use crate::error::ControlError;
use crate::log::FlightLog;

/// Default DRR reference bandwidth `omega_ref`, rad/s (module docs).
pub const DRR_OMEGA_REF: f64 = 2.0;

/// Band of the settling time, fraction of the step.
pub const SETTLING_BAND: f64 = 0.05;

/// A position step to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepSpec {
    /// axis of the step: 0 = x, 1 = y, 2 = z
    pub axis: usize,
    /// time of the step, s
    pub t_step: f64,
    /// position before the step, m
    pub from: f64,
    /// commanded position after the step, m
    pub to: f64,
}

/// Step-response figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// 10-90 % rise time, s (`None` if 90 % is never reached)
    pub rise_time_s: Option<f64>,
    /// time from the step into the 5 % band for good, s (`None` if not settled at the end)
    pub settling_time_s: Option<f64>,
    /// overshoot beyond the final value, % of the step
    pub overshoot_pct: f64,
}

/// Statistics of the MPC solve time over the periods where it ran.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveTimeStats {
    /// number of solves
    pub count: usize,
    /// median, s
    pub p50_s: f64,
    /// 99th percentile (nearest rank), s
    pub p99_s: f64,
    /// maximum, s
    pub max_s: f64,
}

/// How the run ended, as reported by the closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RunOutcome {
    /// the vehicle crashed (ground contact at speed, excessive tilt, divergence)
    pub crashed: bool,
    /// a geofence wall was crossed
    pub geofence_breach: bool,
}

/// Options of [`Metrics::compute`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsConfig {
    /// position step to evaluate, if the path is one
    pub step: Option<StepSpec>,
    /// attitude-oscillation high-pass cut-off `f_c`, Hz
    pub hp_cutoff_hz: f64,
    /// DRR reference bandwidth `omega_ref`, rad/s
    pub drr_omega_ref: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            step: None,
            hp_cutoff_hz: 1.0,
            drr_omega_ref: DRR_OMEGA_REF,
        }
    }
}

/// Every figure of merit of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// number of records
    pub samples: usize,
    /// `t_n - t_0`, s
    pub duration_s: f64,
    /// position RMSE, m
    pub position_rmse_m: f64,
    /// reference path length, m
    pub path_length_m: f64,
    /// position RMSE as % of the path length (`None` for a zero-length path, e.g. hover)
    pub position_rmse_pct_path: Option<f64>,
    /// largest position error, m
    pub max_position_error_m: f64,
    /// step-response figures, when a step was specified
    pub step: Option<StepMetrics>,
    /// RMS of the high-pass filtered body rates, rad/s
    pub attitude_oscillation_rad_s: f64,
    /// cut-off used for the attitude oscillation, Hz
    pub attitude_hp_cutoff_hz: f64,
    /// total variation per second of `[phi_ref, theta_ref, psi_ref]` (rad/s) and `T_ref` (N/s)
    pub chattering_u_ref: [f64; 4],
    /// total variation per second of the PID torques (N m/s) and thrust correction (N/s)
    pub chattering_pid: [f64; 4],
    /// mean over rotors of the total variation per second of the speed commands, rad/s^2
    pub chattering_rotor: f64,
    /// the loop reported a crash
    pub crashed: bool,
    /// the loop reported a geofence breach
    pub geofence_breach: bool,
    /// no crash and no geofence breach
    pub success: bool,
    /// MPC solve-time statistics (`None` if it never ran)
    pub mpc_solve_time: Option<SolveTimeStats>,
    /// disturbance rejection ratio (`None` without a calm twin or without disturbance)
    pub drr: Option<f64>,
}

fn norm3(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn sub3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Check that the fields the metrics use are finite and time increases.
fn record_is_finite(rec: &crate::log::FlightRecord) -> bool {
    [&rec.p[..], &rec.p_ref[..], &rec.omega[..], &rec.u_ref[..], &rec.pid[..], &rec.rotor[..], &rec.disturbance_accel[..]]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
        && rec.t.is_finite()
}

fn check_log(log: &FlightLog, name_t: &'static str) -> Result<(), ControlError> {
    let r = log.records();
    for (k, rec) in r.iter().enumerate() {
        let fields: [(&'static str, &[f64]); 9] = [
            (name_t, std::slice::from_ref(&rec.t)),
            ("p", &rec.p),
            ("p_ref", &rec.p_ref),
            ("omega", &rec.omega),
            ("u_ref", &rec.u_ref),
            ("pid", &rec.pid),
            ("rotor", &rec.rotor),
            ("disturbance_accel", &rec.disturbance_accel),
            ("mpc_solve_time", rec.mpc_solve_time.as_slice()),
        ];
        for (name, values) in fields {
            if let Some(&v) = values.iter().find(|v| !v.is_finite()) {
                return Err(ControlError::NonFinite {
                    name,
                    index: k,
                    value: v,
                });
            }
        }
        if k > 0 && rec.t <= r[k - 1].t {
            return Err(ControlError::InvalidParameter {
                name: name_t,
                value: rec.t,
                reason: format!(
                    "record {k}: time must increase strictly (previous {})",
                    r[k - 1].t
                ),
            });
        }
    }
    Ok(())
}

/// Time at which the segment `(t0, x0) -> (t1, x1)` crosses `level` (linear interpolation).
fn crossing(t0: f64, x0: f64, t1: f64, x1: f64, level: f64) -> f64 {
    if x1 == x0 {
        t1
    } else {
        t0 + (t1 - t0) * ((level - x0) / (x1 - x0)).clamp(0.0, 1.0)
    }
}

/// Rise (10-90 %), settling (5 % band) and overshoot of a sampled step response `y(t)`
/// for a step at `t_step` from `from` to `to` (module docs give the definitions).
///
/// # Errors
/// [`ControlError::DimensionMismatch`] if `t` and `y` differ in length,
/// [`ControlError::InvalidParameter`] for `from == to` or non-finite data,
/// [`ControlError::InsufficientData`] with fewer than 2 samples at or after `t_step`.
pub fn step_metrics(
    t: &[f64],
    y: &[f64],
    t_step: f64,
    from: f64,
    to: f64,
) -> Result<StepMetrics, ControlError> {
    if t.len() != y.len() {
        return Err(ControlError::DimensionMismatch {
            what: "step response y",
            expected: t.len(),
            got: y.len(),
        });
    }
    let amplitude = to - from;
    if !(amplitude.is_finite() && amplitude != 0.0 && t_step.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "step",
            value: amplitude,
            reason: "step amplitude `to - from` and `t_step` must be finite, amplitude non-zero"
                .into(),
        });
    }
    for (k, (&tk, &yk)) in t.iter().zip(y).enumerate() {
        if !(tk.is_finite() && yk.is_finite()) {
            return Err(ControlError::NonFinite {
                name: "step response",
                index: k,
                value: if tk.is_finite() { yk } else { tk },
            });
        }
    }
    let start = t.iter().position(|&tk| tk >= t_step).unwrap_or(t.len());
    let n = t.len() - start;
    if n < 2 {
        return Err(ControlError::InsufficientData {
            what: "step response after t_step",
            needed: 2,
            got: n,
        });
    }
    let ts = &t[start..];
    let r: Vec<f64> = y[start..].iter().map(|&v| (v - from) / amplitude).collect();
    let first_crossing = |level: f64| -> Option<f64> {
        if r[0] >= level {
            return Some(ts[0]);
        }
        (1..r.len())
            .find(|&k| r[k] >= level)
            .map(|k| crossing(ts[k - 1], r[k - 1], ts[k], r[k], level))
    };
    let rise_time_s = match (first_crossing(0.1), first_crossing(0.9)) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let outside = |k: usize| (r[k] - 1.0).abs() > SETTLING_BAND;
    let settling_time_s = match (0..r.len()).rev().find(|&k| outside(k)) {
        None => Some(ts[0] - t_step),
        Some(k) if k == r.len() - 1 => None,
        Some(k) => {
            let level = if r[k] > 1.0 {
                1.0 + SETTLING_BAND
            } else {
                1.0 - SETTLING_BAND
            };
            Some(crossing(ts[k], r[k], ts[k + 1], r[k + 1], level) - t_step)
        }
    };
    let peak = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok(StepMetrics {
        rise_time_s,
        settling_time_s,
        overshoot_pct: 100.0 * (peak - 1.0).max(0.0),
    })
}

/// RMS of a first-order high-pass filter (cut-off `cutoff_hz`) of the 3-vector signal `w(t)`,
/// `h_0 = 0` (module docs).
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a non-positive cut-off or non-increasing time,
/// [`ControlError::InsufficientData`] for an empty signal, [`ControlError::DimensionMismatch`]
/// if the lengths differ.
pub fn high_pass_rms(t: &[f64], w: &[[f64; 3]], cutoff_hz: f64) -> Result<f64, ControlError> {
    if t.len() != w.len() {
        return Err(ControlError::DimensionMismatch {
            what: "high-pass signal",
            expected: t.len(),
            got: w.len(),
        });
    }
    if t.is_empty() {
        return Err(ControlError::InsufficientData {
            what: "high-pass RMS",
            needed: 1,
            got: 0,
        });
    }
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "hp_cutoff_hz",
            value: cutoff_hz,
            reason: "must be finite and > 0 Hz".into(),
        });
    }
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    let mut h = [0.0; 3];
    let mut sum = 0.0;
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        if dt.is_nan() || dt <= 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "t",
                value: t[k],
                reason: format!("sample {k}: time must increase strictly"),
            });
        }
        let a = tau / (tau + dt);
        for i in 0..3 {
            h[i] = a * (h[i] + w[k][i] - w[k - 1][i]);
        }
        sum += h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
    }
    Ok((sum / t.len() as f64).sqrt())
}

/// Disturbance rejection ratio of a disturbed run against its calm twin (module docs).
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a bad `omega_ref` or records whose times differ,
/// [`ControlError::InsufficientData`] if either log is empty, [`ControlError::NonFinite`] for
/// non-finite log data.
pub fn disturbance_rejection_ratio(
    disturbed: &FlightLog,
    calm: &FlightLog,
    omega_ref: f64,
) -> Result<Option<f64>, ControlError> {
    if !(omega_ref.is_finite() && omega_ref > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "drr_omega_ref",
            value: omega_ref,
            reason: "must be finite and > 0 rad/s".into(),
        });
    }
    check_log(disturbed, "t")?;
    check_log(calm, "calm.t")?;
    let n = disturbed.len().min(calm.len());
    if n == 0 {
        return Err(ControlError::InsufficientData {
            what: "DRR paired records",
            needed: 1,
            got: 0,
        });
    }
    let mut sum_de = 0.0;
    let mut sum_ad = 0.0;
    for (k, (d, c)) in disturbed
        .records()
        .iter()
        .zip(calm.records())
        .take(n)
        .enumerate()
    {
        if (d.t - c.t).abs() > 1e-9 * (1.0 + d.t.abs()) {
            return Err(ControlError::InvalidParameter {
                name: "calm.t",
                value: c.t,
                reason: format!(
                    "record {k}: calm twin time differs from the disturbed run's {}",
                    d.t
                ),
            });
        }
        let de = sub3(&sub3(&d.p, &d.p_ref), &sub3(&c.p, &c.p_ref));
        sum_de += de[0] * de[0] + de[1] * de[1] + de[2] * de[2];
        let a = &d.disturbance_accel;
        sum_ad += a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    }
    let nf = n as f64;
    let d_ref = (sum_ad / nf).sqrt() / (omega_ref * omega_ref);
    if d_ref == 0.0 {
        return Ok(None);
    }
    let rms_de = (sum_de / nf).sqrt();
    Ok(Some(1.0 - (rms_de / d_ref).min(1.0)))
}

fn total_variation_rate(values: impl Iterator<Item = f64>, duration: f64) -> f64 {
    if duration <= 0.0 {
        return 0.0;
    }
    let mut prev: Option<f64> = None;
    let mut tv = 0.0;
    for v in values {
        if let Some(p) = prev {
            tv += (v - p).abs();
        }
        prev = Some(v);
    }
    tv / duration
}

fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl Metrics {
    /// The figures of a run that crashed before any finite record: NaN errors, no rates.
    fn crashed_at_start(outcome: RunOutcome, config: &MetricsConfig) -> Self {
        Self {
            samples: 0,
            duration_s: 0.0,
            position_rmse_m: f64::NAN,
            path_length_m: 0.0,
            position_rmse_pct_path: None,
            max_position_error_m: f64::NAN,
            step: None,
            attitude_oscillation_rad_s: f64::NAN,
            attitude_hp_cutoff_hz: config.hp_cutoff_hz,
            chattering_u_ref: [0.0; 4],
            chattering_pid: [0.0; 4],
            chattering_rotor: 0.0,
            crashed: outcome.crashed,
            geofence_breach: outcome.geofence_breach,
            success: false,
            mpc_solve_time: None,
            drr: None,
        }
    }

    /// Replace the attitude oscillation and the PID / rotor chattering, which [`compute`]
    /// takes from the log's records (one per outer period: they alias the inner loop), by the
    /// same figures accumulated at the inner rate by the closed loop
    /// ([`InnerRateStats`]). `FlightLoop::metrics` always does this.
    ///
    /// [`compute`]: Self::compute
    pub fn use_inner_rate(&mut self, stats: &InnerRateStats) {
        if let Some(a) = stats.attitude_oscillation() {
            self.attitude_oscillation_rad_s = a;
        }
        if let Some(c) = stats.chattering_pid() {
            self.chattering_pid = c;
        }
        if let Some(c) = stats.chattering_rotor() {
            self.chattering_rotor = c;
        }
    }

    /// Compute every metric of `log`; with `calm` (the calm twin run) also the DRR.
    ///
    /// # Errors
    /// [`ControlError::InsufficientData`] with fewer than 2 records,
    /// [`ControlError::NonFinite`] / [`ControlError::InvalidParameter`] for bad log data or
    /// options (the error names the field and the record index).
    pub fn compute(
        log: &FlightLog,
        outcome: &RunOutcome,
        config: &MetricsConfig,
        calm: Option<&FlightLog>,
    ) -> Result<Self, ControlError> {
        let all = log.records();
        if all.is_empty() {
            return Err(ControlError::InsufficientData {
                what: "flight log records",
                needed: 1,
                got: 0,
            });
        }
        // a run that crashed on a non-finite state logged that state last: its figures are
        // those of the finite records before it (`success` reports the crash); one that ended
        // in its first period has one record (or none finite: NaN figures, success false)
        let r = if outcome.crashed { &all[..all.iter().position(|x| !record_is_finite(x)).unwrap_or(all.len())] } else { all };
        if r.is_empty() {
            return Ok(Self::crashed_at_start(*outcome, config));
        }
        let finite_log;
        let log = if r.len() == all.len() {
            log
        } else {
            finite_log = FlightLog::from_records(r.to_vec());
            &finite_log
        };
        check_log(log, "t")?;
        let n = r.len();
        let duration_s = r[n - 1].t - r[0].t;
        let mut sum_sq = 0.0;
        let mut max_err: f64 = 0.0;
        let mut path_length_m = 0.0;
        for (k, rec) in r.iter().enumerate() {
            let e = norm3(&sub3(&rec.p, &rec.p_ref));
            sum_sq += e * e;
            max_err = max_err.max(e);
            if k > 0 {
                path_length_m += norm3(&sub3(&rec.p_ref, &r[k - 1].p_ref));
            }
        }
        let position_rmse_m = (sum_sq / n as f64).sqrt();
        let position_rmse_pct_path =
            (path_length_m > 0.0).then(|| 100.0 * position_rmse_m / path_length_m);
        let t: Vec<f64> = r.iter().map(|x| x.t).collect();
        let step = match config.step {
            None => None,
            Some(spec) => {
                if spec.axis > 2 {
                    return Err(ControlError::InvalidParameter {
                        name: "step.axis",
                        value: spec.axis as f64,
                        reason: "must be 0 (x), 1 (y) or 2 (z)".into(),
                    });
                }
                let y: Vec<f64> = r.iter().map(|x| x.p[spec.axis]).collect();
                match step_metrics(&t, &y, spec.t_step, spec.from, spec.to) {
                    Ok(m) => Some(m),
                    // a run that ended (crashed) before the step has no step response
                    Err(ControlError::InsufficientData { .. }) if outcome.crashed || outcome.geofence_breach => None,
                    Err(e) => return Err(e),
                }
            }
        };
        let omega: Vec<[f64; 3]> = r.iter().map(|x| x.omega).collect();
        let attitude_oscillation_rad_s = high_pass_rms(&t, &omega, config.hp_cutoff_hz)?;
        let chattering_u_ref =
            [0, 1, 2, 3].map(|i| total_variation_rate(r.iter().map(|x| x.u_ref[i]), duration_s));
        let chattering_pid =
            [0, 1, 2, 3].map(|i| total_variation_rate(r.iter().map(|x| x.pid[i]), duration_s));
        let chattering_rotor = (0..4)
            .map(|i| total_variation_rate(r.iter().map(|x| x.rotor[i]), duration_s))
            .sum::<f64>()
            / 4.0;
        let mut solve: Vec<f64> = r.iter().filter_map(|x| x.mpc_solve_time).collect();
        solve.sort_by(f64::total_cmp);
        let mpc_solve_time = (!solve.is_empty()).then(|| SolveTimeStats {
            count: solve.len(),
            p50_s: percentile_sorted(&solve, 0.5),
            p99_s: percentile_sorted(&solve, 0.99),
            max_s: solve[solve.len() - 1],
        });
        let drr = match calm {
            Some(c) => disturbance_rejection_ratio(log, c, config.drr_omega_ref)?,
            None => None,
        };
        Ok(Self {
            samples: n,
            duration_s,
            position_rmse_m,
            path_length_m,
            position_rmse_pct_path,
            max_position_error_m: max_err,
            step,
            attitude_oscillation_rad_s,
            attitude_hp_cutoff_hz: config.hp_cutoff_hz,
            chattering_u_ref,
            chattering_pid,
            chattering_rotor,
            crashed: outcome.crashed,
            geofence_breach: outcome.geofence_breach,
            success: !outcome.crashed && !outcome.geofence_breach,
            mpc_solve_time,
            drr,
        })
    }
}
