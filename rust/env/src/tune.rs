//! Tuning the fixed gains of every controller with one optimiser, one budget and one objective.
//!
//! The paper's baseline gains were lost, so each controller's gains are set by the same
//! **cross-entropy method** (CEM) with the same budget, against the same objective, on a
//! **tuning set** of its own ([`tuning_paths`], [`TUNING_SEEDS`]): three synthetic paths under
//! the ventilation, door-draft and thermal presets, seeds 700001-700002. The set is disjoint
//! from every split of the regulator's distribution (`crate::distribution`: no tuning path is a
//! train, validation or test path, and no tuning seed lies in a split's seed range) and from the
//! study's seeds (every built-in scenario's `seed .. seed + MAX_SEEDS_PER_PART` and the Monte
//! Carlo's keys); [`check_disjoint`] checks it and [`tune`] refuses to run otherwise.
//!
//! | tuning path | preset | closest split paths (for contrast) |
//! |---|---|---|
//! | circle r 1.8 m at 1.1 m/s | ventilation | train r 1.5 at 0.8 / 1.5; validation r 1.5 at 1.2; test r 1.2 at 1.8 |
//! | lemniscate half-width 1.6 m, period 11 s | door drafts | train 2.0 m at 10 / 14 s; validation 2.0 / 12; test 1.8 / 9 |
//! | helix r 1.4 m at 1.1 m/s, climb 0.05 m/s | thermal convection x0.7 | train r 1.2 at 0.8 / 1.3; validation 1.2 / 1.0; test 1.0 / 1.6 |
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
//! The tuning flights ([`tuning_flights`]) are the three paths with their nominal vehicle
//! (both seeds) **and** at the two edges of the +-25 % family (the first seed): the weak vehicle
//! (mass and inertia x1.25, `k_f`, `k_m` x0.75: control effectiveness 0.6 in every channel) and
//! the strong one (the inverse factors: 1.667), so gains that fly the nominal vehicle well and
//! limit-cycle at an edge lose. 12 flights of 20 s per candidate.
//!
//! # The objective (the same for every controller)
//!
//! ```text
//! score = mean over the tuning flights of  RMSE_m + w_e * C / C_ref + 10 * crashed
//! C     = (TV(M_x) + TV(M_y) + TV(M_z)) / 3 / flown time           (N m/s)
//! ```
//!
//! `RMSE_m` is the position RMSE in metres (10 if not finite), `crashed` 1 for a crash or a
//! geofence breach. `C` is the study's **chattering** (`EvalRow::chattering`,
//! [`crate::eval::torque_chattering`]): the total variation per second of the commanded
//! roll, pitch and yaw torques, accumulated at the inner rate (500 Hz,
//! `metrics::InnerRateStats`), averaged over the three axes. For the PID controllers these are
//! the PID's torque outputs; for `se3`, `indi` and `l1-se3` the law's commanded moments (the
//! quantities the PID's torques stand for, `flight` module docs), so one definition covers all.
//! `C_ref` ([`CHATTERING_REF_NMS`]) is the chattering of `mpc-pid` **at its default gains**,
//! the mean over the six nominal-vehicle tuning flights, measured once and pinned by a test; so
//! `C / C_ref` is the chattering in units of the reference controller's, and the effort weight
//! `w_e` ([`TuneConfig::effort_weight`]) is dimensionless in the sense that it prices one
//! reference level of chattering in metres of RMSE (`w_e = 0.01`: chattering like the
//! reference's costs as much as 1 cm of RMSE). `w_e = 0` is the earlier tracking-only score.
//! The shipped `w_e` ([`SHIPPED_EFFORT_WEIGHT`], 0.005) was chosen on the tuning set by the
//! knee rule of [`crate::pareto`] (the lower median over the tuned controllers of the `w_e` at
//! the knee of each one's tuning-set front; `tuned/pareto.json`); benchmarks/RESULTS.md
//! ("Issue 20: a fair Pareto") has the numbers.
//!
//! CEM: `theta ~ N(mu, diag(sigma^2))`, `mu_0 = 0`, `sigma_0 = 0.4`; each iteration draws
//! `population` candidates from the seeded stream, scores them, and refits `mu, sigma` to the
//! `elite` best (with a floor on sigma). The best candidate ever scored is returned.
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
use crate::distribution::{DistributionSpec, PathEntry};
use crate::error::EnvError;
use crate::eval::torque_chattering;

/// Number of tuned parameters (the same for every controller).
pub const DIM: usize = 9;

/// The effort weight `w_e` of the shipped gains (module docs; chosen by the knee rule of
/// [`crate::pareto`] on the tuning set).
pub const SHIPPED_EFFORT_WEIGHT: f64 = 0.005;

/// `C_ref`: chattering of `mpc-pid` at its default gains, mean over the nominal-vehicle tuning
/// flights, N m/s (re-measured by the test `chattering_reference_is_mpc_pid_at_its_defaults`).
pub const CHATTERING_REF_NMS: f64 = 2.122;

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
    /// effort weight `w_e` of the objective (module docs): part of the config, so that one
    /// gains file holds controllers tuned against one objective
    pub effort_weight: f64,
}

impl Default for TuneConfig {
    fn default() -> Self {
        Self { iterations: 10, population: 16, elite: 4, sigma0: 0.4, sigma_min: 0.05, seed: 2026, effort_weight: SHIPPED_EFFORT_WEIGHT }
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
    /// the best candidate's terms on the tuning flights
    pub best_terms: ScoreTerms,
    /// best log-multipliers
    pub theta: [f64; DIM],
    /// flights flown
    pub evaluations: usize,
}

/// Flight length of the tuning set, s.
pub const TUNING_DURATION_S: f64 = 20.0;

/// One path of the tuning set: a synthetic path of the distribution's kinds, its preset and a
/// factor on the preset's intensity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuningPath {
    /// the reference path (the distribution's path type, so that disjointness is checked by
    /// the same equality the splits use)
    pub path: PathEntry,
    /// disturbance preset
    pub preset: &'static str,
    /// factor on the preset's `intensity_scale`
    pub intensity_scale: f64,
}

/// The tuning set's paths (module docs); none is a path of any split of the distribution.
#[must_use]
pub fn tuning_paths() -> Vec<TuningPath> {
    vec![
        TuningPath { path: PathEntry::Circle { radius_m: 1.8, speed_mps: 1.1 }, preset: "ventilation", intensity_scale: 1.0 },
        TuningPath { path: PathEntry::Lemniscate { half_width_m: 1.6, period_s: 11.0 }, preset: "door_drafts", intensity_scale: 1.0 },
        TuningPath {
            path: PathEntry::Helix { radius_m: 1.4, speed_mps: 1.1, climb_mps: 0.05 },
            preset: "thermal_convection",
            intensity_scale: 0.7,
        },
    ]
}

/// Seeds of the tuning flights: outside every split's seed range and every evaluation seed.
pub const TUNING_SEEDS: [u64; 2] = [700_001, 700_002];

/// The tuning set's scenarios (`tune_<path>`, [`TUNING_DURATION_S`] long; never evaluated on).
///
/// # Errors
/// Only if the definitions were broken (checked by tests).
pub fn tuning_scenarios() -> Result<Vec<Scenario>, EnvError> {
    tuning_paths()
        .iter()
        .map(|t| {
            let mut s = t.path.scenario(TUNING_DURATION_S, t.preset)?;
            s.name = format!("tune_{}", t.path.name());
            s.disturbance.intensity_scale *= t.intensity_scale;
            Ok(s)
        })
        .collect()
}

/// Check that the tuning set shares no path and no seed with `spec`'s splits, and no seed
/// with the study (every built-in scenario's `seed .. seed + MAX_SEEDS_PER_PART`, the Monte
/// Carlo's keys `seed .. seed + MAX_SEEDS_PER_PART`).
///
/// # Errors
/// [`EnvError::TuningSet`] naming the split (or scenario) and the path or seed.
pub fn check_disjoint(spec: &DistributionSpec) -> Result<(), EnvError> {
    let paths = tuning_paths();
    for (name, split) in [("train", &spec.train), ("validation", &spec.validation), ("test", &spec.test)] {
        if let Some(t) = paths.iter().find(|t| split.paths.contains(&t.path)) {
            return Err(EnvError::TuningSet(format!("path `{}` is also a {name} path", t.path.name())));
        }
        let [lo, hi] = split.seeds;
        if let Some(seed) = TUNING_SEEDS.iter().find(|s| (lo..hi).contains(*s)) {
            return Err(EnvError::TuningSet(format!("seed {seed} lies in {name}.seeds [{lo}, {hi})")));
        }
    }
    let span = crate::study::MAX_SEEDS_PER_PART;
    let mut ranges: Vec<(String, u64)> = Vec::new();
    for name in Scenario::builtin_names() {
        ranges.push(((*name).to_string(), Scenario::builtin(name)?.seed));
    }
    ranges.push(("the study's Monte Carlo".into(), crate::study::StudySpec::default().monte_carlo.seed));
    for (name, lo) in ranges {
        if let Some(seed) = TUNING_SEEDS.iter().find(|s| (lo..lo.saturating_add(span)).contains(*s)) {
            return Err(EnvError::TuningSet(format!("seed {seed} lies in {name}'s evaluation seeds [{lo}, {})", lo + span)));
        }
    }
    Ok(())
}

/// The two edges of the +-25 % family flown beside the nominal vehicle (first seed only):
/// `[mass, inertia, k_f, k_m]` factors of the weak and the strong vehicle.
pub const EDGE_VEHICLES: [[f64; 4]; 2] = [[1.25, 1.25, 0.75, 0.75], [0.75, 0.75, 1.25, 1.25]];

/// The tuning flights: `(scenario, seed)` for every scenario with the nominal vehicle and
/// both seeds, then with each edge vehicle and the first seed.
#[must_use]
pub fn tuning_flights(scenarios: &[Scenario]) -> Vec<(Scenario, u64)> {
    let mut flights = Vec::new();
    for sc in scenarios {
        for &seed in &TUNING_SEEDS {
            flights.push((sc.clone(), seed));
        }
    }
    for [mass, inertia, kf, km] in EDGE_VEHICLES {
        for sc in scenarios {
            let mut edge = sc.clone();
            edge.perturbation = quadgain_sim::Perturbation { mass_scale: mass, inertia_scale: inertia, kf_scale: kf, km_scale: km };
            flights.push((edge, TUNING_SEEDS[0]));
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

/// One flight's terms of the objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlightTerms {
    /// position RMSE, m (10 if not finite)
    pub rmse_m: f64,
    /// chattering `C / C_ref`, dimensionless
    pub chattering: f64,
    /// crash or geofence breach (or gains a layer refused)
    pub crashed: bool,
}

impl FlightTerms {
    /// The terms of a flown flight's metrics (inner-rate chattering: `FlightLoop::metrics`).
    #[must_use]
    pub fn of(m: &Metrics) -> Self {
        let rmse_m = if m.position_rmse_m.is_finite() { m.position_rmse_m } else { 10.0 };
        let c = torque_chattering(m);
        Self { rmse_m, chattering: if c.is_finite() { c / CHATTERING_REF_NMS } else { 0.0 }, crashed: !m.success }
    }

    /// The terms of gains a layer refused (scored as the old `20` per flight: a crash with a
    /// 10 m error, no effort).
    #[must_use]
    pub fn refused() -> Self {
        Self { rmse_m: 10.0, chattering: 0.0, crashed: true }
    }

    /// `RMSE_m + w_e C / C_ref + 10 crashed`.
    #[must_use]
    pub fn score(&self, effort_weight: f64) -> f64 {
        self.rmse_m + effort_weight * self.chattering + 10.0 * f64::from(u8::from(self.crashed))
    }
}

/// Means of the objective's terms over a set of flights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoreTerms {
    /// mean position RMSE, m (crashed flights included)
    pub rmse_m: f64,
    /// mean chattering `C / C_ref`
    pub chattering: f64,
    /// crashed (or refused) flights
    pub crashes: usize,
    /// flights
    pub flights: usize,
}

impl ScoreTerms {
    /// Means of `flights`' terms.
    #[must_use]
    pub fn mean(flights: &[FlightTerms]) -> Self {
        let n = flights.len().max(1) as f64;
        Self {
            rmse_m: flights.iter().map(|f| f.rmse_m).sum::<f64>() / n,
            chattering: flights.iter().map(|f| f.chattering).sum::<f64>() / n,
            crashes: flights.iter().filter(|f| f.crashed).count(),
            flights: flights.len(),
        }
    }

    /// The objective: the mean of the flights' scores (it is linear in the terms).
    #[must_use]
    pub fn score(&self, effort_weight: f64) -> f64 {
        self.rmse_m + effort_weight * self.chattering + 10.0 * self.crashes as f64 / self.flights.max(1) as f64
    }
}

/// Fly `gains` on every flight of [`tuning_flights`]`(scenarios)` and return each one's terms.
///
/// # Errors
/// A configuration error of the loop other than a refusal of the gains.
pub fn flight_terms(kind: ControllerKind, gains: &ControllerGains, scenarios: &[Scenario]) -> Result<Vec<FlightTerms>, ControlError> {
    tuning_flights(scenarios).iter().map(|(sc, seed)| fly_terms(kind, gains, sc, *seed)).collect()
}

fn fly_terms(kind: ControllerKind, gains: &ControllerGains, sc: &Scenario, seed: u64) -> Result<FlightTerms, ControlError> {
    let mut config = FlightConfig::default();
    config.apply_gains(gains);
    let mut flight = match FlightLoop::new(sc, kind, config, seed) {
        Ok(f) => f,
        // gains outside a layer's admissible range (including MPC weights for which the
        // paper's gamma = 1.5 is no longer admissible, and PID gains with an unstable corner of
        // the alpha box) score as a crash
        Err(ControlError::InvalidParameter { .. } | ControlError::InadmissibleGamma { .. } | ControlError::GainMargin { .. }) => {
            return Ok(FlightTerms::refused());
        }
        Err(e) => return Err(e),
    };
    let mut log = FlightLog::with_capacity(flight.periods() as usize);
    flight.run(&mut ZeroRegulator, Some(&mut log))?;
    Ok(FlightTerms::of(&flight.metrics(&log, None)?))
}

/// Score gains on the tuning flights: the mean of `RMSE + w_e C / C_ref + 10 * crashed`.
///
/// # Errors
/// A configuration error of the loop.
pub fn score(kind: ControllerKind, gains: &ControllerGains, scenarios: &[Scenario], effort_weight: f64) -> Result<f64, ControlError> {
    Ok(ScoreTerms::mean(&flight_terms(kind, gains, scenarios)?).score(effort_weight))
}

/// Tune `kind` with `config`'s budget and objective (candidates scored in parallel on the
/// current rayon pool).
///
/// # Errors
/// A bad budget or effort weight (naming the field), a tuning set that overlaps the
/// distribution ([`check_disjoint`]), or a loop configuration error.
pub fn tune(kind: ControllerKind, config: &TuneConfig) -> Result<TuneResult, EnvError> {
    if config.population < 2 || config.elite == 0 || config.elite > config.population || config.iterations == 0 {
        return Err(EnvError::TuneBudget("need iterations >= 1, population >= 2 and 1 <= elite <= population"));
    }
    if !(config.effort_weight.is_finite() && config.effort_weight >= 0.0) {
        return Err(EnvError::TuneBudget("effort_weight must be finite and >= 0"));
    }
    if kind == ControllerKind::Hybrid {
        return Err(EnvError::TuneHybrid);
    }
    check_disjoint(&DistributionSpec::default())?;
    let w = config.effort_weight;
    let scenarios = tuning_scenarios()?;
    let default_terms = ScoreTerms::mean(&flight_terms(kind, &tuned::defaults(kind), &scenarios)?);
    let default_score = default_terms.score(w);
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut mu = [0.0; DIM];
    let mut sigma = [config.sigma0; DIM];
    let mut best = ([0.0; DIM], default_score, default_terms);
    let flights_per_candidate = tuning_flights(&scenarios).len();
    let mut evaluations = flights_per_candidate;
    for _ in 0..config.iterations {
        let candidates: Vec<[f64; DIM]> = (0..config.population).map(|_| cem::sample(&mut rng, &mu, &sigma, -1.6, 1.6)).collect();
        let terms: Vec<Result<Vec<FlightTerms>, ControlError>> =
            candidates.par_iter().map(|th| flight_terms(kind, &gains_from_theta(kind, th), &scenarios)).collect();
        let mut ranked: Vec<(f64, [f64; DIM], ScoreTerms)> = Vec::with_capacity(candidates.len());
        for (t, th) in terms.into_iter().zip(candidates) {
            let t = ScoreTerms::mean(&t.map_err(EnvError::from)?);
            ranked.push((t.score(w), th, t));
        }
        evaluations += ranked.len() * flights_per_candidate;
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        if ranked[0].0 < best.1 {
            best = (ranked[0].1, ranked[0].0, ranked[0].2);
        }
        let elite: Vec<(f64, [f64; DIM])> = ranked[..config.elite].iter().map(|(s, th, _)| (*s, *th)).collect();
        cem::refit(&elite, &mut mu, &mut sigma, config.sigma_min);
    }
    Ok(TuneResult {
        controller: kind.name().to_string(),
        gains: gains_from_theta(kind, &best.0),
        default_score,
        best_score: best.1,
        best_terms: best.2,
        theta: best.0,
        evaluations,
    })
}
