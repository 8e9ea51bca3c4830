//! Non-clairvoyant, regularised oracle labels `alpha*` for imitation (DESIGN.md section 8).
//!
//! Every `every` (K) periods of a flight the oracle searches the 12 gain factors held for the
//! next `horizon` (H) periods, by a small cross-entropy method (CEM) whose candidates are scored
//! by rolling a copy of the loop forward from a snapshot of the present:
//!
//! ```text
//! J(alpha) = 1/M sum_m MSE_m(alpha)  +  lambda_du |alpha - alpha_prev|^2  +  lambda_a |alpha|^2
//! MSE_m(alpha) = mean over the H periods of |p - p_ref|^2 (m^2), future m; a crash adds
//!                crash_cost_m2 for each period left in the horizon
//! ```
//!
//! * **Non-clairvoyant**: the snapshot carries the world's random generators and its schedule
//!   of events, so a plain rollout would see the very noise and gusts the flight will meet and
//!   a motor fault before it strikes. Each of the M futures is the snapshot restored, reseeded
//!   ([`FlightLoop::reseed_streams`]) from its own seed, and stripped of every scheduled event
//!   that has not begun ([`FlightLoop::forget_scheduled_events`]): a motor fault whose onset is
//!   later than the snapshot is absent from the lookahead, and so are scheduled 1-cosine gusts
//!   and door/window openings that begin later; random gust onsets, gust shapes, the fan's
//!   switching and the turbulence are drawn afresh from the snapshot on (the Poisson and
//!   exponential clocks are memoryless, so the futures keep the distribution's law). The score
//!   is an average over futures the regulator could not know. The future seeds depend on the
//!   episode and the decision only (not on the search seed), and every candidate of a decision
//!   (and `alpha = 0`) is scored on the same M futures. Invariants (tested below): a label
//!   taken before a scheduled fault or gust equals that of the same episode without it, and a
//!   label does not depend on the real flight's random draws after the snapshot.
//! * **Privileged teacher** (teacher-student, as in RMA, Kumar et al., RSS 2021): the futures
//!   start from the *true* present -- true state, the true perturbed mass, inertia and rotor
//!   constants, faults already in effect, the wind field's present state (active gusts with
//!   their remaining course, the fan's switch, the Dryden filters, the thermals' pulsation
//!   phase, the vortex's position) and the controller's internal state. The student (the
//!   learned regulator) sees none of it: only its window of the last `W` feature steps
//!   (`quadgain_control::features`: per channel the error, its integral and rate, the SMDOB's
//!   `d_hat` and the PID output), from which it must infer how effective the plant is and what
//!   disturbs it. `training/README.md` says what that window can and cannot tell.
//! * **Regularised**: directions along which the cost is flat (yaw, integral gains over half
//!   a second) are pulled to 0 by `lambda_a`, and `lambda_du` keeps successive labels close.
//!   `alpha = 0` is always scored (it is `cost_zero`) and competes, so a label differs from 0
//!   only where some candidate beats fixed gains by more than its penalty.
//! * **CEM**: `mu_0 = alpha_prev`, `sigma_0`; each iteration draws `population` candidates
//!   `clamp(mu + sigma z, -1, 1)` from the search stream (the first candidate of the first
//!   iteration is `alpha_prev` itself), refits `mu, sigma` to the `elite` best (sigma floored
//!   at `sigma_min`); the best candidate ever scored, `alpha = 0` included, is kept.
//! * **Pruning**: the kept candidate with each channel's `(Kp, Ki, Kd)` factors zeroed in turn
//!   (roll, pitch, yaw, thrust; 4 more scores) replaces it when the cost does not rise, so a
//!   channel the lookahead cannot see carries exactly 0 rather than the CEM's last draw.
//!
//! The flight itself is flown by a [`Behaviour`]: the oracle's own `alpha*` (held for K
//! periods; the receding-horizon expert), fixed gains, or a learner regulator (`DAgger`: the
//! learner flies, the oracle labels the states it visits). Episodes run in parallel on a fixed
//! rayon pool, each sequentially from its own seeds, so the labels are bit-identical whatever
//! the thread count.
use quadgain_control::features::FEATURES_PER_STEP;
use quadgain_control::flight::{ControllerKind, FlightLoop, FlightStatus};
use quadgain_control::ControlError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cache;
use crate::cem;
use crate::distribution::Episode;
use crate::error::EnvError;
use crate::eval::RegulatorFactory;

/// Stream id of the CEM's candidate draws.
pub const STREAM_SEARCH: u64 = 0x5eed_0c3e;
/// Stream id of the seeds of the lookahead's noise futures.
pub const STREAM_FUTURES: u64 = 0x5eed_0f07;

/// Settings of the oracle (recorded in every dataset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OracleSettings {
    /// decision interval K, outer periods
    pub every: u64,
    /// lookahead H, outer periods
    pub horizon: u64,
    /// CEM candidates per iteration
    pub population: usize,
    /// CEM iterations
    pub iterations: usize,
    /// candidates kept to refit the CEM distribution
    pub elite: usize,
    /// initial standard deviation of each factor
    pub sigma0: f64,
    /// floor of the standard deviation
    pub sigma_min: f64,
    /// number M of reseeded noise futures the lookahead cost is averaged over
    pub futures: usize,
    /// weight of `|alpha - alpha_prev|^2`, m^2
    pub lambda_du: f64,
    /// weight of `|alpha|^2`, m^2
    pub lambda_a: f64,
    /// cost of each lookahead period after a crash, m^2
    pub crash_cost_m2: f64,
    /// seed of the search (CEM draws)
    pub seed: u64,
    /// the adaptive controller flown
    pub controller: ControllerKind,
}

impl Default for OracleSettings {
    fn default() -> Self {
        Self {
            every: 5,
            horizon: 10,
            population: 12,
            iterations: 3,
            elite: 3,
            sigma0: 0.5,
            sigma_min: 0.05,
            futures: 3,
            lambda_du: 5e-5,
            lambda_a: 5e-5,
            crash_cost_m2: 1.0,
            seed: 0,
            controller: ControllerKind::Hybrid,
        }
    }
}

impl OracleSettings {
    /// Parse from JSON (missing keys take the defaults); an unknown key names it.
    ///
    /// # Errors
    /// [`EnvError::Json`] or a validation error.
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        let s: Self = serde_json::from_str(text).map_err(|source| EnvError::Json { what: "oracle settings", source })?;
        s.validate()?;
        Ok(s)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`EnvError::OracleSettings`] or [`EnvError::NotAdaptive`] naming the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |m: &str| Err(EnvError::OracleSettings(m.into()));
        if self.every == 0 || self.horizon == 0 {
            return bad("every and horizon must be at least 1");
        }
        if self.population < 2 || self.iterations == 0 || self.elite == 0 || self.elite > self.population {
            return bad("need population >= 2, iterations >= 1 and 1 <= elite <= population");
        }
        if self.futures == 0 {
            return bad("futures must be at least 1");
        }
        for (name, v) in [
            ("sigma0", self.sigma0),
            ("sigma_min", self.sigma_min),
            ("lambda_du", self.lambda_du),
            ("lambda_a", self.lambda_a),
            ("crash_cost_m2", self.crash_cost_m2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EnvError::OracleSettings(format!("{name} must be finite and >= 0, got {v}")));
            }
        }
        if !self.controller.adapts_gains() {
            return Err(EnvError::NotAdaptive(self.controller));
        }
        Ok(())
    }
}

/// Who flies the episode while the oracle labels it.
pub enum Behaviour<'a> {
    /// the oracle's own `alpha*`, held for K periods (receding horizon)
    Oracle,
    /// fixed gains (`alpha = 0`)
    Zero,
    /// a regulator called every period (`DAgger`: the learner's states are labelled)
    Learner(RegulatorFactory<'a>),
}

/// One oracle decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// outer period at which the decision was taken
    pub period: u64,
    /// the regulator's input window at that period (`W * 20`, oldest first)
    pub window: Vec<f32>,
    /// `alpha` applied in the period before (the CEM's start and the increment's reference)
    pub alpha_prev: [f64; 12],
    /// the label
    pub alpha_star: [f64; 12],
    /// `J(alpha*)`
    pub cost_star: f64,
    /// `J(0)` on the same futures
    pub cost_zero: f64,
    /// lookahead MSE of `alpha*` (futures mean), m^2
    pub mse_star: f64,
    /// lookahead MSE of `alpha = 0`, m^2
    pub mse_zero: f64,
}

/// One episode's labels and how the behaviour flew it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// the decisions (empty when not labelling)
    pub labels: Vec<Label>,
    /// position RMSE of the periods flown (true position at each period's end), m
    pub rmse_m: f64,
    /// the flight crashed
    pub crashed: bool,
    /// periods flown
    pub periods: u64,
}

/// Run `episodes` (in parallel on `num_threads` threads), each flown by `behaviour`, labelled
/// at every K-th period when `label` (the oracle behaviour always searches: it flies its labels).
///
/// # Errors
/// Bad settings or thread count, a loop or regulator error (the first, in episode order).
pub fn run_episodes(
    episodes: &[Episode],
    settings: &OracleSettings,
    behaviour: &Behaviour<'_>,
    label: bool,
    num_threads: usize,
) -> Result<Vec<EpisodeResult>, EnvError> {
    settings.validate()?;
    if num_threads == 0 {
        return Err(ControlError::InvalidParameter { name: "num_threads", value: 0.0, reason: "must be at least 1".into() }.into());
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(num_threads).build()?;
    pool.install(|| episodes.par_iter().map(|e| run_episode(e, settings, behaviour, label)).collect())
}

/// Fly one episode (see [`run_episodes`]).
///
/// # Errors
/// As [`run_episodes`].
pub fn run_episode(episode: &Episode, settings: &OracleSettings, behaviour: &Behaviour<'_>, label: bool) -> Result<EpisodeResult, EnvError> {
    let kind = settings.controller;
    let config = quadgain_control::config_for(kind);
    let path = cache::path(&episode.scenario)?;
    let mut flight = FlightLoop::with_shared_mpc(&episode.scenario, path, kind, config.clone(), episode.seed, &cache::mpc)?;
    let mut work = flight.fork(kind, config, episode.seed)?;
    let mut regulator = match behaviour {
        Behaviour::Learner(factory) => Some(factory()?),
        _ => None,
    };
    if let Some(r) = regulator.as_mut() {
        r.reset();
    }
    let search = matches!(behaviour, Behaviour::Oracle) || label;
    let mut search_rng = stream(settings.seed ^ episode.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15), STREAM_SEARCH);
    let mut futures_rng = stream(episode.seed, STREAM_FUTURES);
    let mut alpha = [0.0; 12];
    let mut labels = Vec::new();
    let mut window = vec![0.0_f32; flight.features().window() * FEATURES_PER_STEP];
    let (mut sq, mut periods) = (0.0, 0_u64);
    while flight.status() == FlightStatus::Running {
        if search && flight.period() % settings.every == 0 {
            let futures: Vec<u64> = (0..settings.futures).map(|_| futures_rng.random()).collect();
            let mut d = decide(&flight, &mut work, &alpha, &futures, settings, &mut search_rng)?;
            if matches!(behaviour, Behaviour::Oracle) {
                alpha = d.alpha_star;
            }
            if label {
                flight.features().as_slice_ordered(&mut window)?;
                d.window.clone_from(&window);
                labels.push(d);
            }
        }
        if let Some(r) = regulator.as_mut() {
            r.alpha(flight.features(), &mut alpha)?;
        }
        let info = flight.step(&alpha)?;
        sq += info.position_error_m * info.position_error_m;
        periods += 1;
    }
    Ok(EpisodeResult {
        labels,
        rmse_m: (sq / periods.max(1) as f64).sqrt(),
        crashed: matches!(flight.status(), FlightStatus::Crashed(_)),
        periods,
    })
}

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

fn sq_norm(a: &[f64; 12]) -> f64 {
    a.iter().map(|x| x * x).sum()
}

fn sq_dist(a: &[f64; 12], b: &[f64; 12]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Lookahead MSE of holding `alpha` for H periods from `snap`, averaged over the futures.
fn lookahead_mse(
    work: &mut FlightLoop,
    snap: &quadgain_control::flight::FlightSnapshot,
    alpha: &[f64; 12],
    futures: &[u64],
    settings: &OracleSettings,
) -> Result<f64, ControlError> {
    let h = settings.horizon;
    let mut mean = 0.0;
    for &seed in futures {
        work.restore(snap)?;
        work.reseed_streams(seed);
        work.forget_scheduled_events();
        let (mut total, mut k) = (0.0, 0_u64);
        while k < h && work.status() == FlightStatus::Running {
            let info = work.step(alpha)?;
            k += 1;
            total += info.position_error_m * info.position_error_m;
            if matches!(info.status, FlightStatus::Crashed(_)) {
                total += settings.crash_cost_m2 * (h - k + 1) as f64;
                k = h;
            }
        }
        mean += if k > 0 { total / k as f64 } else { 0.0 };
    }
    Ok(mean / futures.len() as f64)
}

/// One CEM search from the present of `flight` (see the module docs).
fn decide(
    flight: &FlightLoop,
    work: &mut FlightLoop,
    alpha_prev: &[f64; 12],
    futures: &[u64],
    settings: &OracleSettings,
    rng: &mut ChaCha8Rng,
) -> Result<Label, EnvError> {
    let snap = flight.snapshot();
    let penalty = |a: &[f64; 12]| settings.lambda_du * sq_dist(a, alpha_prev) + settings.lambda_a * sq_norm(a);
    let zero = [0.0; 12];
    let mse_zero = lookahead_mse(work, &snap, &zero, futures, settings)?;
    let cost_zero = mse_zero + penalty(&zero);
    let mut best = (cost_zero, zero, mse_zero);
    let mut mu = *alpha_prev;
    let mut sigma = [settings.sigma0; 12];
    let mut ranked: Vec<(f64, [f64; 12])> = Vec::with_capacity(settings.population);
    for it in 0..settings.iterations {
        ranked.clear();
        for j in 0..settings.population {
            let cand = if it == 0 && j == 0 { *alpha_prev } else { cem::sample(rng, &mu, &sigma, -1.0, 1.0) };
            let mse = lookahead_mse(work, &snap, &cand, futures, settings)?;
            let cost = mse + penalty(&cand);
            if cost < best.0 {
                best = (cost, cand, mse);
            }
            ranked.push((cost, cand));
        }
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        cem::refit(&ranked[..settings.elite], &mut mu, &mut sigma, settings.sigma_min);
    }
    // prune: zero each channel's (Kp, Ki, Kd) factors in turn and keep the change when the
    // cost does not rise; a channel the lookahead cannot see (yaw) then carries exactly 0
    // instead of whatever the CEM's last draw left in it
    for c in 0..4 {
        let mut cand = best.1;
        if [c, c + 4, c + 8].iter().all(|&i| cand[i] == 0.0) {
            continue;
        }
        for i in [c, c + 4, c + 8] {
            cand[i] = 0.0;
        }
        let mse = lookahead_mse(work, &snap, &cand, futures, settings)?;
        let cost = mse + penalty(&cand);
        if cost <= best.0 {
            best = (cost, cand, mse);
        }
    }
    Ok(Label {
        period: flight.period(),
        window: Vec::new(),
        alpha_prev: *alpha_prev,
        alpha_star: best.1,
        cost_star: best.0,
        cost_zero,
        mse_star: best.2,
        mse_zero,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::{DistributionSpec, Split};
    use quadgain_sim::wind::{DisturbanceComponent, GustConfig, ScheduledGust};
    use quadgain_sim::MotorFault;

    fn tiny() -> (Vec<Episode>, OracleSettings) {
        let spec = DistributionSpec { duration_s: 1.0, ..DistributionSpec::default() };
        let episodes = (0..3).map(|i| spec.episode(Split::Train, i).unwrap()).collect();
        let settings = OracleSettings { population: 4, iterations: 2, elite: 2, futures: 2, horizon: 4, ..OracleSettings::default() };
        (episodes, settings)
    }

    #[test]
    fn labels_are_identical_across_thread_counts() {
        let (episodes, settings) = tiny();
        let one = run_episodes(&episodes, &settings, &Behaviour::Oracle, true, 1).unwrap();
        let two = run_episodes(&episodes, &settings, &Behaviour::Oracle, true, 2).unwrap();
        assert_eq!(one, two, "labels depend on the thread count");
        assert!(one.iter().all(|e| !e.labels.is_empty()), "every episode is labelled");
        for l in one.iter().flat_map(|e| &e.labels) {
            assert!(l.cost_star <= l.cost_zero, "alpha = 0 competes: {} > {}", l.cost_star, l.cost_zero);
            assert!(l.alpha_star.iter().all(|a| (-1.0..=1.0).contains(a)));
        }
    }

    #[test]
    fn regularisation_keeps_zero_when_nothing_helps() {
        // a penalty on |alpha| larger than any lookahead MSE difference: 0 must win everywhere
        let (episodes, settings) = tiny();
        let settings = OracleSettings { lambda_a: 10.0, ..settings };
        let out = run_episodes(&episodes[..1], &settings, &Behaviour::Oracle, true, 1).unwrap();
        for l in &out[0].labels {
            assert_eq!(l.alpha_star, [0.0; 12], "period {}", l.period);
            assert_eq!(l.cost_star, l.cost_zero);
        }
    }

    #[test]
    fn reseeded_futures_differ_and_are_deterministic() {
        let (episodes, _) = tiny();
        let e = &episodes[0];
        let kind = ControllerKind::Hybrid;
        let config = quadgain_control::config_for(kind);
        let mut flight = FlightLoop::new(&e.scenario, kind, config.clone(), e.seed).unwrap();
        for _ in 0..5 {
            flight.step(&[0.0; 12]).unwrap();
        }
        let flight = flight;
        let snap = flight.snapshot();
        let fly = |reseed: Option<u64>| {
            let mut f = flight.fork(kind, config.clone(), e.seed).unwrap();
            f.restore(&snap).unwrap();
            if let Some(s) = reseed {
                f.reseed_streams(s);
            }
            (0..6).map(|_| f.step(&[0.0; 12]).unwrap().p).collect::<Vec<_>>()
        };
        let mut truth = flight.fork(kind, config.clone(), e.seed).unwrap();
        truth.restore(&snap).unwrap();
        let real: Vec<_> = (0..6).map(|_| truth.step(&[0.0; 12]).unwrap().p).collect();
        assert_eq!(fly(None), real, "a plain restore replays the real future (clairvoyant)");
        let a = fly(Some(11));
        assert_eq!(a, fly(Some(11)), "same reseed, same future");
        assert_ne!(a, real, "a reseeded future differs from the real one");
        assert_ne!(a, fly(Some(12)), "different reseeds, different futures");
    }

    /// A training episode `duration_s` long with one fault (or none) of our choosing.
    fn with_fault(duration_s: f64, fault: Option<(f64, f64)>) -> Episode {
        let spec = DistributionSpec { duration_s, fault_probability: 0.0, ..DistributionSpec::default() };
        let mut e = spec.episode(Split::Train, 4).unwrap();
        e.scenario.faults.motors.clear();
        if let Some((start_s, onset_jitter_s)) = fault {
            e.scenario.faults.motors.push(MotorFault { motor: 2, efficiency: 0.6, bias_radps: 0.0, start_s, onset_jitter_s });
        }
        e
    }

    fn small() -> OracleSettings {
        OracleSettings { population: 4, iterations: 2, elite: 2, futures: 2, ..OracleSettings::default() }
    }

    fn decision_time(l: &Label) -> f64 {
        l.period as f64 / f64::from(quadgain_control::config_for(ControllerKind::Hybrid).outer_hz)
    }

    #[test]
    fn a_label_before_a_scheduled_fault_is_the_label_without_it() {
        // the fault strikes at 1.1 s; the 0.5 s lookahead of the decisions at 0.75 and 1.0 s
        // reaches past it, so a clairvoyant oracle would label them differently
        let settings = small();
        let onset = 1.1;
        let faulty = run_episode(&with_fault(2.0, Some((onset, 0.0))), &settings, &Behaviour::Oracle, true).unwrap();
        let healthy = run_episode(&with_fault(2.0, None), &settings, &Behaviour::Oracle, true).unwrap();
        let horizon_s = settings.horizon as f64 / 20.0;
        let (mut before, mut within_horizon, mut after_differ) = (0, 0, 0);
        for (f, h) in faulty.labels.iter().zip(&healthy.labels) {
            let t = decision_time(f);
            if t < onset {
                assert_eq!(f, h, "decision at {t} s, before the fault's onset at {onset} s");
                before += 1;
                within_horizon += usize::from(t + horizon_s > onset);
            } else if f.alpha_star != h.alpha_star || f.mse_zero != h.mse_zero {
                after_differ += 1;
            }
        }
        assert!(before >= 4 && within_horizon >= 2, "{before} decisions before, {within_horizon} within a horizon of the onset");
        assert!(after_differ > 0, "the fault is seen once it is in effect");
    }

    #[test]
    fn a_jittered_fault_onset_does_not_reach_the_labels_before_it() {
        // the same window [0.9, 1.5] s, two realised onsets (from two flight seeds): the labels
        // before the earlier onset are those of the healthy episode of the same seed
        let settings = small();
        for seed in [3_u64, 4] {
            let mut faulty = with_fault(2.0, Some((0.9, 0.6)));
            let mut healthy = with_fault(2.0, None);
            faulty.seed = seed;
            healthy.seed = seed;
            let onset = quadgain_sim::Faults::new(faulty.scenario.faults.clone(), seed).unwrap().onsets()[0];
            let a = run_episode(&faulty, &settings, &Behaviour::Oracle, true).unwrap();
            let b = run_episode(&healthy, &settings, &Behaviour::Oracle, true).unwrap();
            let n = a.labels.iter().take_while(|l| decision_time(l) < onset).count();
            assert!(n >= 3, "seed {seed}: onset {onset}");
            assert_eq!(a.labels[..n], b.labels[..n], "seed {seed}: labels before the onset at {onset} s");
        }
    }

    #[test]
    fn a_plain_reseed_foresees_the_fault_and_forgetting_does_not() {
        // sign-pinning: the old lookahead (reseed only) saw the future fault; the oracle's
        // futures (reseed + forget) fly exactly as the healthy world does
        let kind = ControllerKind::Hybrid;
        let config = quadgain_control::config_for(kind);
        let (faulty, healthy) = (with_fault(2.0, Some((1.1, 0.0))), with_fault(2.0, None));
        let snap_at = |e: &Episode| {
            let mut f = FlightLoop::new(&e.scenario, kind, config.clone(), e.seed).unwrap();
            for _ in 0..18 {
                f.step(&[0.0; 12]).unwrap();
            }
            f
        };
        let (ff, fh) = (snap_at(&faulty), snap_at(&healthy));
        let future = |f: &FlightLoop, forget: bool| {
            let mut w = f.fork(kind, config.clone(), f.world().seed()).unwrap();
            w.restore(&f.snapshot()).unwrap();
            w.reseed_streams(77);
            if forget {
                w.forget_scheduled_events();
            }
            (0..10).map(|_| w.step(&[0.0; 12]).unwrap().p).collect::<Vec<_>>()
        };
        assert_ne!(future(&ff, false), future(&fh, false), "a reseeded rollout alone meets the fault at 1.1 s");
        assert_eq!(future(&ff, true), future(&fh, true), "with the schedule forgotten it does not");
        assert_eq!(future(&fh, true), future(&fh, false), "forgetting changes nothing where nothing is scheduled");
    }

    #[test]
    fn a_scheduled_gust_after_the_decision_does_not_reach_its_label() {
        let settings = small();
        let gust = |onset_s: f64| {
            let mut e = with_fault(2.0, None);
            e.scenario.disturbance.components.push(DisturbanceComponent::Gusts(GustConfig {
                schedule: vec![ScheduledGust { onset_s, duration_s: 0.6, amplitude_mps: [4.0, 0.0, 0.0] }],
                random: None,
            }));
            e
        };
        let a = run_episode(&gust(1.1), &settings, &Behaviour::Oracle, true).unwrap();
        let b = run_episode(&gust(100.0), &settings, &Behaviour::Oracle, true).unwrap();
        let n = a.labels.iter().take_while(|l| decision_time(l) < 1.1).count();
        assert!(n >= 4);
        assert_eq!(a.labels[..n], b.labels[..n], "labels before the gust's onset");
        assert_ne!(a.labels[n..], b.labels[n..], "the gust is seen once it blows");
    }

    #[test]
    fn the_real_futures_draws_do_not_reach_the_label() {
        // two flights with the same present and different random streams from now on (the
        // real future's gusts, turbulence and noise differ): the same label
        let (episodes, settings) = tiny();
        let e = &episodes[0];
        let kind = ControllerKind::Hybrid;
        let config = quadgain_control::config_for(kind);
        let mut flight = FlightLoop::new(&e.scenario, kind, config.clone(), e.seed).unwrap();
        for _ in 0..10 {
            flight.step(&[0.0; 12]).unwrap();
        }
        let mut other = flight.fork(kind, config.clone(), e.seed).unwrap();
        other.restore(&flight.snapshot()).unwrap();
        other.reseed_streams(0xdead_beef);
        let label = |f: &FlightLoop| {
            let mut work = f.fork(kind, config.clone(), e.seed).unwrap();
            decide(f, &mut work, &[0.1; 12], &[5, 6], &settings, &mut stream(9, STREAM_SEARCH)).unwrap()
        };
        let (a, b) = (label(&flight), label(&other));
        assert_eq!(a, b, "the label depends on the present only");
        // while the real futures do differ
        let mut fa = flight.fork(kind, config.clone(), e.seed).unwrap();
        fa.restore(&flight.snapshot()).unwrap();
        let pa: Vec<_> = (0..6).map(|_| fa.step(&[0.0; 12]).unwrap().p).collect();
        let pb: Vec<_> = (0..6).map(|_| other.step(&[0.0; 12]).unwrap().p).collect();
        assert_ne!(pa, pb);
    }

    #[test]
    fn bad_settings_are_named() {
        let e = OracleSettings::from_json(r#"{"population": 1}"#).unwrap_err();
        assert!(matches!(e, EnvError::OracleSettings(_)), "{e}");
        let e = OracleSettings::from_json(r#"{"horizn": 3}"#).unwrap_err();
        assert!(e.to_string().contains("horizn"), "{e}");
    }
}
