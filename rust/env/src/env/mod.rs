//! The learning environment's logic, shared by the Python Gymnasium env, the vector env and
//! the stable-baselines3 adapter (the binding crate only translates).
//!
//! * **Action**: the 12 gain-adjustment factors `alpha in [-1, 1]^12` for one outer period
//!   (`1 / outer_hz` s, default 50 ms); out-of-range entries are clipped, NaN/inf refused.
//! * **Observation**: the regulator's window, `W x 20` f32 (Eq. 9 features of the last `W`
//!   periods, oldest first; see [`crate::features`]).
//! * **Reward** per period, in `[-(w_i + w_c), 1]` while flying:
//!   `r = 1 - tanh(e / e0) - w_i tanh(du / du0) - w_c tanh(c / c0)` with `e` the position error
//!   (m) at the end of the period, `du` the period's change of the normalised PID outputs, `c`
//!   their mean per-step total variation (chattering); a crash gives `-crash_penalty` and ends
//!   the episode (`terminated`).
//! * **Truncation**: the scenario's duration is flown, or `max_episode_steps` periods (when set).
//! * **Domain randomisation** at every reset, from the env's own seeded stream: scenario drawn
//!   from `scenarios`, mass, inertia, `k_f` and `k_m` scaled independently by `U(1 - p, 1 + p)` with
//!   `p = perturbation` (the paper tests up to 0.25), the disturbance intensity scaled by
//!   `U(wind_scale[0], wind_scale[1])`. [`ResetOptions`] can pin any of them.
//! * **Seeding** (one rule for the single env, the vector env and the SB3 adapter): an env
//!   seeded `s` owns an *episode stream*, `ChaCha8(s)` on its own stream id; each episode's core
//!   seed is the stream's next draw ([`Env::reset_seeded`] with `Some(s)` restarts the stream,
//!   `None` continues it). Env `i` of a batch seeded `s` is seeded `s + i` (wrapping), so it flies
//!   exactly like a single env seeded `s + i`, episode after episode, auto-resets included.
//! * **Snapshots** ([`EnvSnapshot`]) carry a format version ([`EnvSnapshot::VERSION`]) and the
//!   fingerprint of the [`EnvConfig`] they were taken under ([`EnvConfig::fingerprint`]);
//!   restoring into an env of another configuration, of another version, with unknown keys or
//!   with a step counter beyond the episode is refused ([`SnapshotError`]).
//!
//! Files: `config.rs` (the configuration, its validation and fingerprint, the reset options),
//! `reward.rs`, `snapshot.rs` (the snapshot schema); this file holds the env itself.
mod config;
mod reward;
mod snapshot;

use quadgain_control::features::FEATURES_PER_STEP;
use quadgain_control::flight::{FlightConfig, FlightLoop, FlightStatus, StepInfo};
use quadgain_control::ControlError;
use quadgain_sim::{Perturbation, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use config::{EnvConfig, EnvDistribution, ResetOptions};
pub use reward::RewardConfig;
pub use snapshot::EnvSnapshot;

use crate::cache;
use crate::error::{EnvError, SnapshotError};

/// Stream id of the env's randomisation generator (the flight itself uses the world's streams).
pub(crate) const STREAM_RANDOMISATION: u64 = 0x5eed_0001;
/// Stream id of the episode stream (the core seed of each episode; see the module docs).
pub(crate) const STREAM_EPISODES: u64 = STREAM_RANDOMISATION + 1;

/// The result of one env step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Transition {
    /// reward of the period
    pub reward: f64,
    /// crash or geofence breach
    pub terminated: bool,
    /// duration flown or `max_episode_steps` reached
    pub truncated: bool,
    /// what the period did
    pub info: StepInfo,
}

/// One environment: a flight loop plus randomisation, reward and episode bookkeeping.
pub struct Env {
    config: EnvConfig,
    /// [`EnvConfig::fingerprint`] of `config`, stamped on snapshots
    fingerprint: u64,
    /// the scenarios drawn from at reset, parsed once (before randomisation)
    bases: Vec<Scenario>,
    flight_config: FlightConfig,
    scenario: Scenario,
    flight: FlightLoop,
    rng: ChaCha8Rng,
    /// the episode stream: each episode's core seed is its next draw
    episodes: ChaCha8Rng,
    /// the core seed of the current episode
    episode_seed: u64,
    distribution_episode: Option<u64>,
    steps: u64,
    done: bool,
}

impl Env {
    /// Build the env seeded `seed` (the module's seeding rule: its episode stream starts from
    /// `seed`) and start its first episode with the stream's first draw.
    ///
    /// # Errors
    /// A bad configuration ([`EnvError`] naming the field), or a scenario whose path
    /// cannot be built.
    pub fn new(config: EnvConfig, seed: u64) -> Result<Self, EnvError> {
        config.validate()?;
        let flight_config = config.flight_config();
        let bases = match (&config.scenario_json, &config.distribution) {
            (Some(s), _) => vec![s.clone()],
            (None, Some(d)) => vec![d.spec.episode(d.split, 0)?.scenario],
            (None, None) => config
                .scenarios
                .iter()
                .map(|n| Scenario::builtin(n))
                .collect::<Result<Vec<_>, _>>()?,
        };
        let field = if config.scenario_json.is_some() { "scenario_json.plant.dt" } else { "plant.dt" };
        for base in &bases {
            check_plant_dt(base, &flight_config, field)?;
        }
        let scenario = bases[0].clone();
        let path = cache::path(&scenario)?;
        let flight =
            FlightLoop::with_shared_mpc(&scenario, path, config.controller, flight_config.clone(), seed, &cache::mpc)?;
        let fingerprint = config.fingerprint();
        let mut env = Self {
            config,
            fingerprint,
            bases,
            flight_config,
            scenario,
            flight,
            rng: randomisation_rng(seed),
            episodes: episode_stream(seed),
            episode_seed: seed,
            distribution_episode: None,
            steps: 0,
            done: false,
        };
        env.reset_seeded(Some(seed), &ResetOptions::default())?;
        Ok(env)
    }

    /// Start a new episode under the seeding rule: `Some(s)` restarts the episode stream from
    /// `s`, `None` continues it; the episode's core seed is the stream's next draw (returned).
    /// On error the stream is left as it was.
    ///
    /// # Errors
    /// As [`reset`](Self::reset).
    pub fn reset_seeded(&mut self, seed: Option<u64>, options: &ResetOptions) -> Result<u64, EnvError> {
        let mut episodes = seed.map_or_else(|| self.episodes.clone(), episode_stream);
        let core_seed = episodes.random();
        self.reset(core_seed, options)?;
        self.episodes = episodes;
        Ok(core_seed)
    }

    /// Start a new episode with the core seed `seed`: draw the scenario, perturbation and wind
    /// scale from the randomisation stream seeded by `seed` (unless `options` pins them) and
    /// fly from the path's start. (The seeding rule's entry point is
    /// [`reset_seeded`](Self::reset_seeded).)
    ///
    /// # Errors
    /// An unknown scenario name in `options`, or invalid pinned values.
    pub fn reset(&mut self, seed: u64, options: &ResetOptions) -> Result<(), EnvError> {
        let mut rng = randomisation_rng(seed);
        let mut flight_seed = seed;
        let mut distribution_episode = None;
        let mut scenario = if let Some(name) = &options.scenario {
            match self.bases.iter().find(|s| &s.name == name) {
                Some(s) => s.clone(),
                None => Scenario::builtin(name)?,
            }
        } else if let Some(d) = &self.config.distribution {
            let [lo, hi] = d.spec.split(d.split).seeds;
            let index = rng.random_range(0..hi - lo);
            let episode = d.spec.episode(d.split, index)?;
            flight_seed = episode.seed;
            distribution_episode = Some(index);
            episode.scenario
        } else {
            let i = if self.bases.len() > 1 { rng.random_range(0..self.bases.len()) } else { 0 };
            self.bases[i].clone()
        };
        let p = self.config.perturbation;
        let draw = |rng: &mut ChaCha8Rng| if p > 0.0 { rng.random_range(1.0 - p..=1.0 + p) } else { 1.0 };
        let drawn = Perturbation {
            mass_scale: draw(&mut rng),
            inertia_scale: draw(&mut rng),
            kf_scale: draw(&mut rng),
            km_scale: draw(&mut rng),
        };
        let [lo, hi] = self.config.wind_scale;
        let wind = if hi > lo { rng.random_range(lo..=hi) } else { lo };
        let perturbation = options.perturbation.unwrap_or(drawn);
        perturbation.validate().map_err(EnvError::Perturbation)?;
        // (a pinned options.wind_scale is not capped: the divergence tests fly 1e6 on purpose
        // to show a blow-up ends as a crash; the config's range is capped in validate)
        let wind = options.wind_scale.unwrap_or(wind);
        if !(wind.is_finite() && wind >= 0.0) {
            return Err(ControlError::InvalidParameter { name: "options.wind_scale", value: wind, reason: "must be finite and >= 0".into() }.into());
        }
        scenario.perturbation = compose(&scenario.perturbation, &perturbation);
        scenario.disturbance.intensity_scale *= wind;
        if scenario == self.scenario {
            self.flight.reset(flight_seed)?;
        } else {
            let path = cache::path(&scenario)?;
            self.flight = FlightLoop::with_shared_mpc(
                &scenario,
                path,
                self.config.controller,
                self.flight_config.clone(),
                flight_seed,
                &cache::mpc,
            )?;
            self.scenario = scenario;
        }
        self.rng = rng;
        self.episode_seed = seed;
        self.distribution_episode = distribution_episode;
        self.steps = 0;
        self.done = false;
        Ok(())
    }

    /// Advance one period with action `alpha` (clipped to `[-1, 1]`).
    ///
    /// # Errors
    /// A NaN or infinite action entry (naming its index), or a step after the episode ended.
    pub fn step(&mut self, action: &[f64; 12]) -> Result<Transition, EnvError> {
        if self.done {
            return Err(ControlError::Finished.into());
        }
        for (i, a) in action.iter().enumerate() {
            if !a.is_finite() {
                return Err(ControlError::NonFiniteAction { index: i, value: *a }.into());
            }
        }
        let alpha = action.map(|a| a.clamp(-1.0, 1.0));
        let info = self.flight.step(&alpha)?;
        self.steps += 1;
        let terminated = matches!(info.status, FlightStatus::Crashed(_));
        let truncated = !terminated
            && (info.status == FlightStatus::Finished || self.config.max_episode_steps.is_some_and(|m| self.steps >= m));
        self.done = terminated || truncated;
        Ok(Transition { reward: self.config.reward.reward(&info), terminated, truncated, info })
    }

    /// Write the observation (`W x 20` f32, oldest period first) into `out`.
    ///
    /// # Errors
    /// `out` of the wrong length.
    pub fn write_observation(&self, out: &mut [f32]) -> Result<(), EnvError> {
        Ok(self.flight.features().as_slice_ordered(out)?)
    }

    /// Length of one observation (`W * 20`).
    #[must_use]
    pub fn observation_len(&self) -> usize {
        self.config.window * FEATURES_PER_STEP
    }

    /// The env's configuration.
    #[must_use]
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The current episode's scenario (after randomisation).
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The flight loop (world, path, PID) for rendering and inspection.
    #[must_use]
    pub fn flight(&self) -> &FlightLoop {
        &self.flight
    }

    /// Whether the episode has ended (a further `step` is an error until `reset`).
    #[must_use]
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Steps taken in this episode.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The core seed of the current episode (the `seed` of the Python reset info).
    #[must_use]
    pub fn episode_seed(&self) -> u64 {
        self.episode_seed
    }

    /// The index in its split of the distribution episode being flown (`None` without
    /// [`EnvConfig::distribution`], or when `reset` options named a scenario).
    #[must_use]
    pub fn distribution_episode(&self) -> Option<u64> {
        self.distribution_episode
    }

    /// The episode's step limit: the scenario's periods, or `max_episode_steps` if fewer.
    #[must_use]
    pub fn step_limit(&self) -> u64 {
        let periods = self.flight.periods();
        self.config.max_episode_steps.map_or(periods, |m| m.min(periods))
    }

    /// Capture the evolving state; [`restore`](Self::restore) continues bit-identically.
    #[must_use]
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            version: EnvSnapshot::VERSION,
            config_fingerprint: self.fingerprint,
            scenario: self.scenario.clone(),
            distribution_episode: self.distribution_episode,
            flight: self.flight.snapshot(),
            rng: self.rng.clone(),
            episodes: self.episodes.clone(),
            episode_seed: self.episode_seed,
            steps: self.steps,
            done: self.done,
        }
    }

    /// Continue from a snapshot of an env with the same configuration.
    ///
    /// The version, the configuration fingerprint and the step counter (at most the episode's
    /// limit) are checked before anything changes. Should the flight state itself then not
    /// fit (its period count disagreeing with `steps`), the env is left finished: `step` is
    /// refused until `reset`.
    ///
    /// # Errors
    /// [`SnapshotError`] (version, configuration, step counter), a flight state that does not
    /// fit (other window or controller), or a scenario whose path cannot be built.
    pub fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        if snapshot.version != EnvSnapshot::VERSION {
            return Err(SnapshotError::Version { found: snapshot.version.to_string(), expected: EnvSnapshot::VERSION }.into());
        }
        if snapshot.config_fingerprint != self.fingerprint {
            return Err(SnapshotError::ConfigMismatch { found: snapshot.config_fingerprint, expected: self.fingerprint }.into());
        }
        let rebuilt = if snapshot.scenario == self.scenario {
            None
        } else {
            check_plant_dt(&snapshot.scenario, &self.flight_config, "snapshot scenario.plant.dt")?;
            let path = cache::path(&snapshot.scenario)?;
            Some(FlightLoop::with_shared_mpc(
                &snapshot.scenario,
                path,
                self.config.controller,
                self.flight_config.clone(),
                0,
                &cache::mpc,
            )?)
        };
        let periods = rebuilt.as_ref().unwrap_or(&self.flight).periods();
        let limit = self.config.max_episode_steps.map_or(periods, |m| m.min(periods));
        if snapshot.steps > limit {
            return Err(SnapshotError::Steps {
                steps: snapshot.steps,
                reason: format!("is beyond the episode's limit of {limit} steps"),
            }
            .into());
        }
        if let Some(flight) = rebuilt {
            self.flight = flight;
            self.scenario = snapshot.scenario.clone();
        }
        self.flight.restore(&snapshot.flight)?;
        self.rng = snapshot.rng.clone();
        self.episodes = snapshot.episodes.clone();
        self.episode_seed = snapshot.episode_seed;
        self.distribution_episode = snapshot.distribution_episode;
        self.steps = snapshot.steps;
        self.done = snapshot.done;
        if self.flight.period() != snapshot.steps {
            self.done = true;
            return Err(SnapshotError::Steps {
                steps: snapshot.steps,
                reason: format!("disagrees with the flight's {} periods (the env is left finished; reset it)", self.flight.period()),
            }
            .into());
        }
        Ok(())
    }
}

/// A scenario's physics step must be the loop's (`1 / physics_hz`); `field` names where it is.
fn check_plant_dt(scenario: &Scenario, config: &FlightConfig, field: &str) -> Result<(), EnvError> {
    let hz = config.physics_hz;
    let expected = 1.0 / f64::from(hz);
    let dt = scenario.plant.dt;
    if (dt * f64::from(hz) - 1.0).abs() > 1e-9 {
        return Err(EnvError::PlantDt { field: format!("{field} (scenario `{}`)", scenario.name), value: dt, expected, physics_hz: hz });
    }
    Ok(())
}

pub(crate) fn episode_stream(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_EPISODES);
    rng
}

pub(crate) fn randomisation_rng(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_RANDOMISATION);
    rng
}

fn compose(a: &Perturbation, b: &Perturbation) -> Perturbation {
    Perturbation {
        mass_scale: a.mass_scale * b.mass_scale,
        inertia_scale: a.inertia_scale * b.inertia_scale,
        kf_scale: a.kf_scale * b.kf_scale,
        km_scale: a.km_scale * b.km_scale,
    }
}

