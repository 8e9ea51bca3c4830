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
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use quadgain_sim::path::Path;
use quadgain_sim::{Perturbation, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::features::FEATURES_PER_STEP;
use crate::flight::{ControllerKind, FlightConfig, FlightLoop, FlightSnapshot, FlightStatus, StepInfo};
use crate::mpc::{MpcConfig, MpcShared, VehicleModel};

/// Stream id of the env's randomisation generator (the flight itself uses the world's streams).
const STREAM_RANDOMISATION: u64 = 0x5eed_0001;

/// Reward weights and scales (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// position-error scale `e0`, m
    pub error_scale_m: f64,
    /// weight `w_i` of the control-increment term
    pub increment_weight: f64,
    /// increment scale `du0` (normalised PID output units)
    pub increment_scale: f64,
    /// weight `w_c` of the chattering term
    pub chattering_weight: f64,
    /// chattering scale `c0` (normalised PID output units per inner step)
    pub chattering_scale: f64,
    /// reward of the period in which the vehicle crashes (negated)
    pub crash_penalty: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            error_scale_m: 0.3,
            increment_weight: 0.1,
            increment_scale: 0.5,
            chattering_weight: 0.1,
            chattering_scale: 0.05,
            crash_penalty: 10.0,
        }
    }
}

impl RewardConfig {
    fn validate(&self) -> Result<(), ControlError> {
        for (name, v) in [
            ("reward.error_scale_m", self.error_scale_m),
            ("reward.increment_scale", self.increment_scale),
            ("reward.chattering_scale", self.chattering_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be positive and finite".into() });
            }
        }
        for (name, v) in [
            ("reward.increment_weight", self.increment_weight),
            ("reward.chattering_weight", self.chattering_weight),
            ("reward.crash_penalty", self.crash_penalty),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be non-negative and finite".into() });
            }
        }
        Ok(())
    }

    /// The reward of one period.
    #[must_use]
    pub fn reward(&self, info: &StepInfo) -> f64 {
        if matches!(info.status, FlightStatus::Crashed(_)) {
            return -self.crash_penalty;
        }
        1.0 - (info.position_error_m / self.error_scale_m).tanh()
            - self.increment_weight * (info.control_increment / self.increment_scale).tanh()
            - self.chattering_weight * (info.chattering / self.chattering_scale).tanh()
    }
}

/// Everything the env is built from (the Python constructor kwargs, as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// built-in scenario names drawn from at each reset (uniformly); one name = no choice
    pub scenarios: Vec<String>,
    /// a full scenario (JSON object) instead of built-in names
    pub scenario_json: Option<Scenario>,
    /// controller whose PID the action adapts: `hybrid`, `hybrid-no-smdob` or `hybrid-no-hinf`
    pub controller: ControllerKind,
    /// observation window W, outer periods
    pub window: usize,
    /// MPC + regulator rate, Hz (the env's step period is `1 / outer_hz`)
    pub outer_hz: u32,
    /// truncate after this many steps (`None`: when the scenario's duration is flown)
    pub max_episode_steps: Option<u64>,
    /// half-width `p` of the parameter perturbation, fraction (0 = nominal; paper: up to 0.25)
    pub perturbation: f64,
    /// range of the disturbance intensity factor drawn at reset
    pub wind_scale: [f64; 2],
    /// reward weights
    pub reward: RewardConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            scenarios: vec!["V1_02_medium".into()],
            scenario_json: None,
            controller: ControllerKind::Hybrid,
            window: crate::features::DEFAULT_WINDOW,
            outer_hz: 20,
            max_episode_steps: None,
            perturbation: 0.0,
            wind_scale: [1.0, 1.0],
            reward: RewardConfig::default(),
        }
    }
}

impl EnvConfig {
    /// Parse from JSON; an unknown key or a wrong type names the key.
    ///
    /// # Errors
    /// [`ControlError::Config`] with serde's message (it names the field).
    pub fn from_json(text: &str) -> Result<Self, ControlError> {
        serde_json::from_str(text).map_err(|e| ControlError::Config(format!("env config: {e}")))
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`ControlError`] naming the field.
    pub fn validate(&self) -> Result<(), ControlError> {
        if !self.controller.adapts_gains() {
            return Err(ControlError::Config(format!(
                "controller `{}` does not adapt its gains, so the action would be ignored; use hybrid, hybrid-no-smdob or hybrid-no-hinf",
                self.controller
            )));
        }
        if self.scenario_json.is_none() && self.scenarios.is_empty() {
            return Err(ControlError::Config("scenarios: name at least one scenario".into()));
        }
        for name in &self.scenarios {
            Scenario::builtin(name).map_err(|e| ControlError::Config(e.to_string()))?;
        }
        if !(self.perturbation.is_finite() && (0.0..=0.5).contains(&self.perturbation)) {
            return Err(ControlError::InvalidParameter {
                name: "perturbation",
                value: self.perturbation,
                reason: "must be in [0, 0.5]".into(),
            });
        }
        let [lo, hi] = self.wind_scale;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) {
            return Err(ControlError::InvalidParameter {
                name: "wind_scale",
                value: lo,
                reason: format!("must be [lo, hi] with 0 <= lo <= hi, got [{lo}, {hi}]"),
            });
        }
        if self.max_episode_steps == Some(0) {
            return Err(ControlError::InvalidParameter { name: "max_episode_steps", value: 0.0, reason: "must be at least 1".into() });
        }
        self.reward.validate()
    }

    /// The loop configuration (the same builder as the CLI's flights: [`crate::eval::config_with`]).
    fn flight_config(&self) -> FlightConfig {
        crate::eval::config_with(self.controller, self.window, self.outer_hz)
    }
}

/// Per-reset overrides of the randomisation (the Python `reset(options=...)`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetOptions {
    /// fly this built-in scenario (must be one of the env's `scenarios`, or any built-in)
    pub scenario: Option<String>,
    /// use these perturbation factors instead of drawing them
    pub perturbation: Option<Perturbation>,
    /// use this disturbance intensity factor instead of drawing it
    pub wind_scale: Option<f64>,
}

impl ResetOptions {
    /// Parse from JSON; an unknown key names it.
    ///
    /// # Errors
    /// [`ControlError::Config`].
    pub fn from_json(text: &str) -> Result<Self, ControlError> {
        serde_json::from_str(text).map_err(|e| ControlError::Config(format!("reset options: {e}")))
    }
}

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

/// Everything that evolves in an env (serialised by [`Env::snapshot`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    scenario: Scenario,
    flight: FlightSnapshot,
    rng: ChaCha8Rng,
    steps: u64,
    done: bool,
}

/// One environment: a flight loop plus randomisation, reward and episode bookkeeping.
pub struct Env {
    config: EnvConfig,
    /// the scenarios drawn from at reset, parsed once (before randomisation)
    bases: Vec<Scenario>,
    flight_config: FlightConfig,
    scenario: Scenario,
    flight: FlightLoop,
    rng: ChaCha8Rng,
    steps: u64,
    done: bool,
}

impl Env {
    /// Build the env and reset it with `seed`.
    ///
    /// # Errors
    /// A bad configuration ([`ControlError`] naming the field), or a scenario whose path
    /// cannot be built.
    pub fn new(config: EnvConfig, seed: u64) -> Result<Self, ControlError> {
        config.validate()?;
        let flight_config = config.flight_config();
        let bases = match &config.scenario_json {
            Some(s) => vec![s.clone()],
            None => config
                .scenarios
                .iter()
                .map(|n| Scenario::builtin(n).map_err(|e| ControlError::Config(e.to_string())))
                .collect::<Result<Vec<_>, _>>()?,
        };
        let scenario = bases[0].clone();
        let path = Self::cached_path(&scenario)?;
        let flight =
            FlightLoop::with_shared_mpc(&scenario, path, config.controller, flight_config.clone(), seed, &Self::cached_mpc)?;
        let mut env = Self {
            config,
            bases,
            flight_config,
            scenario,
            flight,
            rng: randomisation_rng(seed),
            steps: 0,
            done: false,
        };
        env.reset(seed, &ResetOptions::default())?;
        Ok(env)
    }

    /// The built path of `scenario`, shared process-wide: every env (of every batch) flying the
    /// same path and path options holds one `Arc` of it, so 1024 envs cost one path's memory.
    fn cached_path(scenario: &Scenario) -> Result<Arc<Path>, ControlError> {
        static CACHE: OnceLock<Mutex<HashMap<String, Arc<Path>>>> = OnceLock::new();
        let key = serde_json::to_string(&(&scenario.path, &scenario.path_options)).map_err(|e| ControlError::Config(e.to_string()))?;
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        if let Some(p) = cache.lock().map_err(|_| ControlError::Config("path cache poisoned".into()))?.get(&key) {
            return Ok(Arc::clone(p));
        }
        let p = Arc::new(scenario.path.build(&scenario.path_options).map_err(|e| ControlError::Scenario(e.to_string()))?);
        cache.lock().map_err(|_| ControlError::Config("path cache poisoned".into()))?.insert(key, Arc::clone(&p));
        Ok(p)
    }

    /// The immutable part of the MPC (prediction, factorised QP, Clarabel solver; about 0.9 MB)
    /// for `config` and `vehicle`, shared process-wide like the paths: every env whose loop
    /// flies the same MPC configuration and nominal vehicle holds one `Arc` of it, so a batch
    /// builds it once and re-creating a loop on a scenario change reuses it. The key is the
    /// exact serialised pair (floats round-trip), so a shared part is only ever used for the
    /// configuration it was built for. Entries live as long as the process, like the paths.
    fn cached_mpc(config: &MpcConfig, vehicle: &VehicleModel) -> Result<Arc<MpcShared>, ControlError> {
        static CACHE: OnceLock<Mutex<HashMap<String, Arc<MpcShared>>>> = OnceLock::new();
        let key = serde_json::to_string(&(config, vehicle)).map_err(|e| ControlError::Config(e.to_string()))?;
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        // held while building, so concurrent resets of a batch build one part, not several
        let mut cache = cache.lock().map_err(|_| ControlError::Config("MPC cache poisoned".into()))?;
        if let Some(m) = cache.get(&key) {
            return Ok(Arc::clone(m));
        }
        let m = Arc::new(MpcShared::new(config.clone(), *vehicle)?);
        cache.insert(key, Arc::clone(&m));
        Ok(m)
    }

    /// Start a new episode: draw the scenario, perturbation and wind scale from the stream
    /// seeded by `seed` (unless `options` pins them) and fly from the path's start.
    ///
    /// # Errors
    /// An unknown scenario name in `options`, or invalid pinned values.
    pub fn reset(&mut self, seed: u64, options: &ResetOptions) -> Result<(), ControlError> {
        self.rng = randomisation_rng(seed);
        let mut scenario = if let Some(name) = &options.scenario {
            match self.bases.iter().find(|s| &s.name == name) {
                Some(s) => s.clone(),
                None => Scenario::builtin(name).map_err(|e| ControlError::Config(e.to_string()))?,
            }
        } else {
            let i = if self.bases.len() > 1 { self.rng.random_range(0..self.bases.len()) } else { 0 };
            self.bases[i].clone()
        };
        let p = self.config.perturbation;
        let draw = |rng: &mut ChaCha8Rng| if p > 0.0 { rng.random_range(1.0 - p..=1.0 + p) } else { 1.0 };
        let drawn = Perturbation {
            mass_scale: draw(&mut self.rng),
            inertia_scale: draw(&mut self.rng),
            kf_scale: draw(&mut self.rng),
            km_scale: draw(&mut self.rng),
        };
        let [lo, hi] = self.config.wind_scale;
        let wind = if hi > lo { self.rng.random_range(lo..=hi) } else { lo };
        let perturbation = options.perturbation.unwrap_or(drawn);
        perturbation.validate().map_err(|e| ControlError::Config(format!("options.perturbation: {e}")))?;
        let wind = options.wind_scale.unwrap_or(wind);
        if !(wind.is_finite() && wind >= 0.0) {
            return Err(ControlError::InvalidParameter { name: "options.wind_scale", value: wind, reason: "must be finite and >= 0".into() });
        }
        scenario.perturbation = compose(&scenario.perturbation, &perturbation);
        scenario.disturbance.intensity_scale *= wind;
        if scenario == self.scenario {
            self.flight.reset(seed)?;
        } else {
            let path = Self::cached_path(&scenario)?;
            self.flight = FlightLoop::with_shared_mpc(
                &scenario,
                path,
                self.config.controller,
                self.flight_config.clone(),
                seed,
                &Self::cached_mpc,
            )?;
            self.scenario = scenario;
        }
        self.steps = 0;
        self.done = false;
        Ok(())
    }

    /// Advance one period with action `alpha` (clipped to `[-1, 1]`).
    ///
    /// # Errors
    /// A NaN or infinite action entry (naming its index), or a step after the episode ended.
    pub fn step(&mut self, action: &[f64; 12]) -> Result<Transition, ControlError> {
        if self.done {
            return Err(ControlError::Finished);
        }
        for (i, a) in action.iter().enumerate() {
            if !a.is_finite() {
                return Err(ControlError::NonFiniteAction { index: i, value: *a });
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
    pub fn write_observation(&self, out: &mut [f32]) -> Result<(), ControlError> {
        self.flight.features().as_slice_ordered(out)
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

    /// Capture the evolving state; [`restore`](Self::restore) continues bit-identically.
    #[must_use]
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            scenario: self.scenario.clone(),
            flight: self.flight.snapshot(),
            rng: self.rng.clone(),
            steps: self.steps,
            done: self.done,
        }
    }

    /// Continue from a snapshot of an env with the same configuration.
    ///
    /// # Errors
    /// A snapshot that does not fit (other window or controller), or whose scenario cannot be
    /// built.
    pub fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), ControlError> {
        if snapshot.scenario != self.scenario {
            let path = Self::cached_path(&snapshot.scenario)?;
            self.flight = FlightLoop::with_shared_mpc(
                &snapshot.scenario,
                path,
                self.config.controller,
                self.flight_config.clone(),
                0,
                &Self::cached_mpc,
            )?;
            self.scenario = snapshot.scenario.clone();
        }
        self.flight.restore(&snapshot.flight)?;
        self.rng = snapshot.rng.clone();
        self.steps = snapshot.steps;
        self.done = snapshot.done;
        Ok(())
    }
}

fn randomisation_rng(seed: u64) -> ChaCha8Rng {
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

/// How a batch restarts finished envs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutoReset {
    /// Gymnasium's `NEXT_STEP`: the step after an episode ends resets that env (its action is
    /// ignored; reward 0, not terminated, not truncated) and returns the first observation.
    NextStep,
    /// stable-baselines3's convention: an env whose episode ends in this step is reset in the
    /// same step; the returned observation is the new episode's first, and the final one is
    /// written to the terminal-observation buffer.
    SameStep,
}

/// The outputs of a batch step, in caller-owned buffers (length `N` or `N * W * 20`).
pub struct BatchOutput<'a> {
    /// observations, `N * W * 20`
    pub obs: &'a mut [f32],
    /// rewards, `N`
    pub rewards: &'a mut [f64],
    /// terminated flags, `N`
    pub terminated: &'a mut [bool],
    /// truncated flags, `N`
    pub truncated: &'a mut [bool],
    /// per-env step information, `N` (`None` where the env was reset instead of stepped)
    pub infos: &'a mut [Option<StepInfo>],
}

/// `N` environments stepped together, in parallel on a fixed thread pool.
pub struct BatchEnv {
    envs: Vec<Env>,
    pool: rayon::ThreadPool,
    next_seeds: Vec<ChaCha8Rng>,
    needs_reset: Vec<bool>,
    terminal: Vec<f32>,
    obs_len: usize,
}

impl BatchEnv {
    /// `num_envs` envs of one configuration; env `i` is first reset with seed `seed + i`.
    ///
    /// # Errors
    /// A bad configuration, `num_envs == 0` or `num_threads == 0`.
    pub fn new(config: &EnvConfig, num_envs: usize, num_threads: usize, seed: u64) -> Result<Self, ControlError> {
        if num_envs == 0 {
            return Err(ControlError::InvalidParameter { name: "num_envs", value: 0.0, reason: "must be at least 1".into() });
        }
        if num_threads == 0 {
            return Err(ControlError::InvalidParameter { name: "num_threads", value: 0.0, reason: "must be at least 1".into() });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(num_threads)
            .build()
            .map_err(|e| ControlError::Config(format!("thread pool: {e}")))?;
        let first = Env::new(config.clone(), seed)?;
        let obs_len = first.observation_len();
        let mut envs = Vec::with_capacity(num_envs);
        envs.push(first);
        for i in 1..num_envs {
            envs.push(Env::new(config.clone(), seed.wrapping_add(i as u64))?);
        }
        let next_seeds = (0..num_envs).map(|i| seed_stream(seed.wrapping_add(i as u64))).collect();
        Ok(Self { envs, pool, next_seeds, needs_reset: vec![false; num_envs], terminal: vec![0.0; num_envs * obs_len], obs_len })
    }

    /// Number of envs.
    #[must_use]
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always `false` (a batch has at least one env).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Threads stepping the batch.
    #[must_use]
    pub fn num_threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Length of one env's observation.
    #[must_use]
    pub fn observation_len(&self) -> usize {
        self.obs_len
    }

    /// Final observations (`N * W * 20`) of the episodes that ended in the last
    /// [`AutoReset::SameStep`] step; rows of envs that did not end hold stale data.
    #[must_use]
    pub fn terminal_observations(&self) -> &[f32] {
        &self.terminal
    }

    /// The envs (read-only).
    #[must_use]
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// Reset every env; env `i` with `seeds[i]`, or (no seeds) with the next seed of its own
    /// stream. Writes the first observations.
    ///
    /// # Errors
    /// Wrong buffer or seed-list lengths, or an env's reset error.
    pub fn reset(&mut self, seeds: Option<&[u64]>, options: &ResetOptions, obs: &mut [f32]) -> Result<(), ControlError> {
        let n = self.envs.len();
        check_len("obs", obs.len(), n * self.obs_len)?;
        if let Some(s) = seeds {
            check_len("seeds", s.len(), n)?;
            for (i, &seed) in s.iter().enumerate() {
                self.next_seeds[i] = seed_stream(seed);
            }
        }
        for i in 0..n {
            let seed = match seeds {
                Some(s) => s[i],
                None => self.next_seeds[i].random(),
            };
            self.envs[i].reset(seed, options)?;
            self.envs[i].write_observation(&mut obs[i * self.obs_len..(i + 1) * self.obs_len])?;
            self.needs_reset[i] = false;
        }
        Ok(())
    }

    /// Step every env with its row of `actions` (`N * 12`), in parallel.
    ///
    /// # Errors
    /// Wrong buffer lengths or a non-finite action (naming env and index); on error no env has
    /// been stepped.
    #[allow(clippy::needless_pass_by_value)] // `out` is a bundle of `&mut` slices, moved in by design
    pub fn step(&mut self, actions: &[f64], mode: AutoReset, out: BatchOutput<'_>) -> Result<(), ControlError> {
        let n = self.envs.len();
        let ol = self.obs_len;
        check_len("actions", actions.len(), n * 12)?;
        check_len("obs", out.obs.len(), n * ol)?;
        check_len("rewards", out.rewards.len(), n)?;
        check_len("terminated", out.terminated.len(), n)?;
        check_len("truncated", out.truncated.len(), n)?;
        check_len("infos", out.infos.len(), n)?;
        for (k, a) in actions.iter().enumerate() {
            if !a.is_finite() {
                return Err(ControlError::NonFiniteBatchAction { env: k / 12, index: k % 12, value: *a });
            }
        }
        let same_step = mode == AutoReset::SameStep;
        let results: Vec<Result<(), ControlError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.next_seeds.par_iter_mut())
                .zip(self.needs_reset.par_iter_mut())
                .zip(actions.par_chunks(12))
                .zip(out.obs.par_chunks_mut(ol))
                .zip(out.rewards.par_iter_mut())
                .zip(out.terminated.par_iter_mut())
                .zip(out.truncated.par_iter_mut())
                .zip(out.infos.par_iter_mut())
                .zip(self.terminal.par_chunks_mut(ol))
                .map(|(((((((((env, seeds), needs_reset), action), obs), reward), term), trunc), info), terminal)| {
                    if *needs_reset {
                        env.reset(seeds.random(), &ResetOptions::default())?;
                        *needs_reset = false;
                        *reward = 0.0;
                        *term = false;
                        *trunc = false;
                        *info = None;
                        return env.write_observation(obs);
                    }
                    let mut a = [0.0; 12];
                    a.copy_from_slice(action);
                    let tr = env.step(&a)?;
                    *reward = tr.reward;
                    *term = tr.terminated;
                    *trunc = tr.truncated;
                    *info = Some(tr.info);
                    if tr.terminated || tr.truncated {
                        if same_step {
                            env.write_observation(terminal)?;
                            env.reset(seeds.random(), &ResetOptions::default())?;
                        } else {
                            *needs_reset = true;
                        }
                    }
                    env.write_observation(obs)
                })
                .collect()
        });
        for r in results {
            r?;
        }
        Ok(())
    }
}

fn seed_stream(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_RANDOMISATION + 1);
    rng
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), ControlError> {
    if got == expected {
        Ok(())
    } else {
        Err(ControlError::DimensionMismatch { what, expected, got })
    }
}
