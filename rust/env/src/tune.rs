//! Tuning the fixed gains of every controller with one optimiser and one budget.
//!
//! The paper's baseline gains were lost, so each controller's gains are set by the same
//! **cross-entropy method** (CEM) with the same budget, on **training** scenarios and seeds that
//! the evaluation never uses (synthetic circle / lemniscate / helix paths under the ventilation,
//! door-draft and thermal presets, seeds 9001-9002; the evaluation flies the `EuRoC` paths with
//! their own seeds).
//!
//! Search space: 9 log-multipliers on the defaults, the same count for every controller:
//!
//! ```text
//! theta[0..3]  roll/pitch  Kp0, Ki0, Kd0        (yaw keeps its defaults)
//! theta[3..6]  thrust      Kp0, Ki0, Kd0
//! theta[6..9]  cascade-pid: outer kp, ki, kd;   MPC controllers: q_pos_xy, q_pos_z, q_vel (xy and z)
//! gain = default * exp(clamp(theta, -1.6, 1.6))
//! ```
//!
//! `se3` has no PID: its nine are the geometric law's own gains (`geometric::Se3Gains`),
//!
//! ```text
//! theta[0..4]  kx_xy, kx_z, kv_xy, kv_z      position / velocity
//! theta[4..8]  kr_rp, kw_rp, kr_yaw, kw_yaw  attitude / rate
//! theta[8]     ki                            position integral (i_max keeps its default)
//! ```
//!
//! and candidates whose integral makes the translational loop unstable (`kv kx < 1.25 ki`)
//! are refused by the loop and score as crashed, as the PID's unstable boxes do.
//!
//! `indi` (`quadgain_control::indi::IndiGains`) has no integral; its ninth is its filters:
//!
//! ```text
//! theta[0..8]  kx_xy, kx_z, kv_xy, kv_z, kr_rp, kw_rp, kr_yaw, kw_yaw   as se3's
//! theta[8]     filter_hz and accel_filter_hz (one factor: their ratio is kept)
//! ```
//!
//! `l1-se3` is the SE(3) law plus the L1 augmentation (`quadgain_control::l1::L1Config`); its
//! yaw gains keep their defaults, and the L1 filters take their place:
//!
//! ```text
//! theta[0..4]  kx_xy, kx_z, kv_xy, kv_z      theta[4..6]  kr_rp, kw_rp      theta[6]  ki
//! theta[7]     cutoff_thrust_radps           theta[8]     cutoff_moment_radps
//! ```
//!
//! (the predictor's `A_s` keeps its default: with the piecewise-constant law it barely acts).
//!
//! Candidates a layer refuses (e.g. MPC weights large enough that the paper's `gamma = 1.5`
//! becomes inadmissible for the H-infinity controllers, or PID base gains that miss the gain
//! certificate's margin, 30 deg and 6 dB over the +-25 % effectiveness family,
//! `certificate.rs`) score as crashed flights, so the tuner only ever returns gains that the
//! certificate accepts; the certified alpha box is then whatever the certificate finds for them.
//!
//! The training flights are the three scenarios above with their nominal vehicle (seeds
//! 9001-9002) **and** at the two edges of the +-25 % family (seed 9001): the weak vehicle
//! (mass and inertia x1.25, `k_f`, `k_m` x0.75: control effectiveness 0.6 in every channel) and
//! the strong one (the inverse factors: 1.667), so gains that fly the nominal vehicle well and
//! limit-cycle at an edge lose.
//!
//! CEM: `theta ~ N(mu, diag(sigma^2))`, `mu_0 = 0`, `sigma_0 = 0.4`; each iteration draws
//! `population` candidates from the seeded stream, scores them, and refits `mu, sigma` to the
//! `elite` best (with a floor on sigma). The score of a candidate is the mean over the training
//! flights of `RMSE (m) + 10 * crashed`. The best candidate ever scored is returned.
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use quadgain_control::flight::{ControllerGains, ControllerKind, FlightConfig, FlightLoop};
use quadgain_control::log::FlightLog;
use quadgain_control::metrics::Metrics;
use quadgain_control::regulator::ZeroRegulator;
use quadgain_control::{tuned, ControlError};
use quadgain_sim::Scenario;

use crate::cem;
use crate::error::EnvError;

/// Number of tuned parameters (the same for every controller).
pub const DIM: usize = 9;

/// Budget and settings of one tuning run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TuneConfig {
    /// CEM iterations
    pub iterations: usize,
    /// candidates per iteration
    pub population: usize,
    /// candidates kept to refit the distribution
    pub elite: usize,
    /// initial standard deviation of each log-multiplier
    pub sigma0: f64,
    /// floor of the standard deviation
    pub sigma_min: f64,
    /// seed of the candidate stream
    pub seed: u64,
}

impl Default for TuneConfig {
    fn default() -> Self {
        Self { iterations: 10, population: 16, elite: 4, sigma0: 0.4, sigma_min: 0.05, seed: 2026 }
    }
}

/// The tuner's result for one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneResult {
    /// controller name
    pub controller: String,
    /// best gains found
    pub gains: ControllerGains,
    /// score of the defaults (theta = 0)
    pub default_score: f64,
    /// score of the best candidate
    pub best_score: f64,
    /// best log-multipliers
    pub theta: [f64; DIM],
    /// flights flown
    pub evaluations: usize,
}

/// The training scenarios (never evaluated on).
///
/// # Errors
/// Only if the embedded definitions were broken (checked by tests).
pub fn training_scenarios() -> Result<Vec<Scenario>, EnvError> {
    const DEFS: [&str; 3] = [
        r#"{"name": "train_circle", "path": {"kind": "circle", "center": [0, 0, 1.5], "radius_m": 1.5, "speed_mps": 1.2, "duration_s": 20},
            "disturbance": {"preset": "ventilation"},
            "sensors": {"position_std_m": 0.005, "velocity_std_mps": 0.01, "attitude_std_rad": 0.002, "rate_std_radps": 0.005}}"#,
        r#"{"name": "train_lemniscate", "path": {"kind": "lemniscate", "center": [0, 0, 1.5], "half_width_m": 2.0, "period_s": 12, "duration_s": 20},
            "disturbance": {"preset": "door_drafts"},
            "sensors": {"position_std_m": 0.005, "velocity_std_mps": 0.01, "attitude_std_rad": 0.002, "rate_std_radps": 0.005}}"#,
        r#"{"name": "train_helix", "path": {"kind": "helix", "center": [0, 0, 1.0], "radius_m": 1.2, "speed_mps": 1.0, "climb_mps": 0.05, "duration_s": 20},
            "disturbance": {"preset": "thermal_convection", "intensity_scale": 0.7},
            "sensors": {"position_std_m": 0.005, "velocity_std_mps": 0.01, "attitude_std_rad": 0.002, "rate_std_radps": 0.005}}"#,
    ];
    DEFS.iter()
        .map(|d| Scenario::from_json_str(d, "training scenario").map_err(EnvError::from))
        .collect()
}

/// Training seeds (the evaluation uses the scenarios' own seeds and `seed + i`).
pub const TRAINING_SEEDS: [u64; 2] = [9001, 9002];

/// The two edges of the +-25 % family flown beside the nominal vehicle (seed 9001 only):
/// `[mass, inertia, k_f, k_m]` factors of the weak and the strong vehicle.
pub const EDGE_VEHICLES: [[f64; 4]; 2] = [[1.25, 1.25, 0.75, 0.75], [0.75, 0.75, 1.25, 1.25]];

/// The training flights: `(scenario, seed)` for every scenario with the nominal vehicle and
/// both seeds, then with each edge vehicle and the first seed.
#[must_use]
pub fn training_flights(scenarios: &[Scenario]) -> Vec<(Scenario, u64)> {
    let mut flights = Vec::new();
    for sc in scenarios {
        for &seed in &TRAINING_SEEDS {
            flights.push((sc.clone(), seed));
        }
    }
    for [mass, inertia, kf, km] in EDGE_VEHICLES {
        for sc in scenarios {
            let mut edge = sc.clone();
            edge.perturbation = quadgain_sim::Perturbation { mass_scale: mass, inertia_scale: inertia, kf_scale: kf, km_scale: km };
            flights.push((edge, TRAINING_SEEDS[0]));
        }
    }
    flights
}

/// Gains for log-multipliers `theta` around `kind`'s defaults.
#[must_use]
pub fn gains_from_theta(kind: ControllerKind, theta: &[f64; DIM]) -> ControllerGains {
    let m = |i: usize| theta[i].clamp(-1.6, 1.6).exp();
    let mut g = tuned::defaults(kind);
    if let Some(i) = g.indi.as_mut() {
        i.kx_xy *= m(0);
        i.kx_z *= m(1);
        i.kv_xy *= m(2);
        i.kv_z *= m(3);
        i.kr_rp *= m(4);
        i.kw_rp *= m(5);
        i.kr_yaw *= m(6);
        i.kw_yaw *= m(7);
        i.filter_hz *= m(8);
        i.accel_filter_hz *= m(8);
        return g;
    }
    if let (Some(s), Some(l)) = (g.se3.as_mut(), g.l1.as_mut()) {
        s.kx_xy *= m(0);
        s.kx_z *= m(1);
        s.kv_xy *= m(2);
        s.kv_z *= m(3);
        s.kr_rp *= m(4);
        s.kw_rp *= m(5);
        s.ki *= m(6);
        l.cutoff_thrust_radps *= m(7);
        l.cutoff_moment_radps *= m(8);
        return g;
    }
    if let Some(s) = g.se3.as_mut() {
        s.kx_xy *= m(0);
        s.kx_z *= m(1);
        s.kv_xy *= m(2);
        s.kv_z *= m(3);
        s.kr_rp *= m(4);
        s.kw_rp *= m(5);
        s.kr_yaw *= m(6);
        s.kw_yaw *= m(7);
        s.ki *= m(8);
        return g;
    }
    for c in 0..2 {
        g.pid.kp[c] *= m(0);
        g.pid.ki[c] *= m(1);
        g.pid.kd[c] *= m(2);
    }
    g.pid.kp[3] *= m(3);
    g.pid.ki[3] *= m(4);
    g.pid.kd[3] *= m(5);
    if let Some(c) = g.cascade.as_mut() {
        c.kp *= m(6);
        c.ki *= m(7);
        c.kd *= m(8);
    }
    if let Some(w) = g.mpc_weights.as_mut() {
        w[0] *= m(6);
        w[1] *= m(7);
        w[2] *= m(8);
        w[3] *= m(8);
    }
    g
}

/// Score gains on the training flights ([`training_flights`]): mean of `RMSE + 10 * crashed`.
///
/// # Errors
/// A configuration error of the loop.
pub fn score(kind: ControllerKind, gains: &ControllerGains, scenarios: &[Scenario]) -> Result<f64, ControlError> {
    let mut total = 0.0;
    let mut n = 0.0;
    for (sc, seed) in training_flights(scenarios) {
        {
            let sc = &sc;
            let mut config = FlightConfig::default();
            config.apply_gains(gains);
            let mut flight = match FlightLoop::new(sc, kind, config, seed) {
                Ok(f) => f,
                // gains outside a layer's admissible range (including MPC weights for which the
                // paper's gamma = 1.5 is no longer admissible, and PID gains with an unstable
                // corner of the alpha box) score as a crash
                Err(
                    ControlError::InvalidParameter { .. }
                    | ControlError::InadmissibleGamma { .. }
                    | ControlError::GainMargin { .. },
                ) => {
                    total += 20.0;
                    n += 1.0;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let mut log = FlightLog::with_capacity(flight.periods() as usize);
            let outcome = flight.run(&mut ZeroRegulator, Some(&mut log))?;
            let m = Metrics::compute(&log, &outcome, &flight.metrics_config(), None)?;
            let crashed = f64::from(u8::from(!m.success));
            total += if m.position_rmse_m.is_finite() { m.position_rmse_m } else { 10.0 } + 10.0 * crashed;
            n += 1.0;
        }
    }
    Ok(total / n)
}

/// Tune `kind` with `config`'s budget (candidates scored in parallel on the current rayon pool).
///
/// # Errors
/// A bad budget (naming the field) or a loop configuration error.
pub fn tune(kind: ControllerKind, config: &TuneConfig) -> Result<TuneResult, EnvError> {
    if config.population < 2 || config.elite == 0 || config.elite > config.population || config.iterations == 0 {
        return Err(EnvError::TuneBudget("need iterations >= 1, population >= 2 and 1 <= elite <= population"));
    }
    if kind == ControllerKind::Hybrid {
        return Err(EnvError::TuneHybrid);
    }
    let scenarios = training_scenarios()?;
    let default_score = score(kind, &tuned::defaults(kind), &scenarios)?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut mu = [0.0; DIM];
    let mut sigma = [config.sigma0; DIM];
    let mut best = ([0.0; DIM], default_score);
    let flights_per_candidate = training_flights(&scenarios).len();
    let mut evaluations = flights_per_candidate;
    for _ in 0..config.iterations {
        let candidates: Vec<[f64; DIM]> = (0..config.population).map(|_| cem::sample(&mut rng, &mu, &sigma, -1.6, 1.6)).collect();
        let scores: Vec<Result<f64, ControlError>> =
            candidates.par_iter().map(|th| score(kind, &gains_from_theta(kind, th), &scenarios)).collect();
        let mut ranked: Vec<(f64, [f64; DIM])> = Vec::with_capacity(candidates.len());
        for (s, th) in scores.into_iter().zip(candidates) {
            ranked.push((s.map_err(EnvError::from)?, th));
        }
        evaluations += ranked.len() * flights_per_candidate;
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        if ranked[0].0 < best.1 {
            best = (ranked[0].1, ranked[0].0);
        }
        cem::refit(&ranked[..config.elite], &mut mu, &mut sigma, config.sigma_min);
    }
    Ok(TuneResult {
        controller: kind.name().to_string(),
        gains: gains_from_theta(kind, &best.0),
        default_score,
        best_score: best.1,
        theta: best.0,
        evaluations,
    })
}
