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
use quadgain_control::features::FEATURES_PER_STEP;
use quadgain_control::flight::{ControllerKind, FlightConfig, FlightLoop, FlightSnapshot, FlightStatus, StepInfo};
use quadgain_control::ControlError;
use quadgain_sim::{Perturbation, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::cache;
use crate::error::EnvError;

/// Stream id of the env's randomisation generator (the flight itself uses the world's streams).
pub(crate) const STREAM_RANDOMISATION: u64 = 0x5eed_0001;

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
    fn validate(&self) -> Result<(), EnvError> {
        for (name, v) in [
            ("reward.error_scale_m", self.error_scale_m),
            ("reward.increment_scale", self.increment_scale),
            ("reward.chattering_scale", self.chattering_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be positive and finite".into() }.into());
            }
        }
        for (name, v) in [
            ("reward.increment_weight", self.increment_weight),
            ("reward.chattering_weight", self.chattering_weight),
            ("reward.crash_penalty", self.crash_penalty),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be non-negative and finite".into() }.into());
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
            window: quadgain_control::features::DEFAULT_WINDOW,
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
    /// [`EnvError::Json`] with serde's message (it names the field).
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        serde_json::from_str(text).map_err(|source| EnvError::Json { what: "env config", source })
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`EnvError`] naming the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !self.controller.adapts_gains() {
            return Err(EnvError::NotAdaptive(self.controller));
        }
        if self.scenario_json.is_none() && self.scenarios.is_empty() {
            return Err(EnvError::NoScenario);
        }
        for name in &self.scenarios {
            Scenario::builtin(name)?;
        }
        if !(self.perturbation.is_finite() && (0.0..=0.5).contains(&self.perturbation)) {
            return Err(ControlError::InvalidParameter {
                name: "perturbation",
                value: self.perturbation,
                reason: "must be in [0, 0.5]".into(),
            }
            .into());
        }
        let [lo, hi] = self.wind_scale;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) {
            return Err(ControlError::InvalidParameter {
                name: "wind_scale",
                value: lo,
                reason: format!("must be [lo, hi] with 0 <= lo <= hi, got [{lo}, {hi}]"),
            }
            .into());
        }
        if self.max_episode_steps == Some(0) {
            return Err(ControlError::InvalidParameter { name: "max_episode_steps", value: 0.0, reason: "must be at least 1".into() }.into());
        }
        self.reward.validate()
    }

    /// The loop configuration (the same builder as the CLI's flights: [`quadgain_control::config_with`]).
    fn flight_config(&self) -> FlightConfig {
        quadgain_control::config_with(self.controller, self.window, self.outer_hz)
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
    /// [`EnvError::Json`].
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        serde_json::from_str(text).map_err(|source| EnvError::Json { what: "reset options", source })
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
    /// A bad configuration ([`EnvError`] naming the field), or a scenario whose path
    /// cannot be built.
    pub fn new(config: EnvConfig, seed: u64) -> Result<Self, EnvError> {
        config.validate()?;
        let flight_config = config.flight_config();
        let bases = match &config.scenario_json {
            Some(s) => vec![s.clone()],
            None => config
                .scenarios
                .iter()
                .map(|n| Scenario::builtin(n))
                .collect::<Result<Vec<_>, _>>()?,
        };
        let scenario = bases[0].clone();
        let path = cache::path(&scenario)?;
        let flight =
            FlightLoop::with_shared_mpc(&scenario, path, config.controller, flight_config.clone(), seed, &cache::mpc)?;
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

    /// Start a new episode: draw the scenario, perturbation and wind scale from the stream
    /// seeded by `seed` (unless `options` pins them) and fly from the path's start.
    ///
    /// # Errors
    /// An unknown scenario name in `options`, or invalid pinned values.
    pub fn reset(&mut self, seed: u64, options: &ResetOptions) -> Result<(), EnvError> {
        self.rng = randomisation_rng(seed);
        let mut scenario = if let Some(name) = &options.scenario {
            match self.bases.iter().find(|s| &s.name == name) {
                Some(s) => s.clone(),
                None => Scenario::builtin(name)?,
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
        perturbation.validate().map_err(EnvError::Perturbation)?;
        let wind = options.wind_scale.unwrap_or(wind);
        if !(wind.is_finite() && wind >= 0.0) {
            return Err(ControlError::InvalidParameter { name: "options.wind_scale", value: wind, reason: "must be finite and >= 0".into() }.into());
        }
        scenario.perturbation = compose(&scenario.perturbation, &perturbation);
        scenario.disturbance.intensity_scale *= wind;
        if scenario == self.scenario {
            self.flight.reset(seed)?;
        } else {
            let path = cache::path(&scenario)?;
            self.flight = FlightLoop::with_shared_mpc(
                &scenario,
                path,
                self.config.controller,
                self.flight_config.clone(),
                seed,
                &cache::mpc,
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
    pub fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        if snapshot.scenario != self.scenario {
            let path = cache::path(&snapshot.scenario)?;
            self.flight = FlightLoop::with_shared_mpc(
                &snapshot.scenario,
                path,
                self.config.controller,
                self.flight_config.clone(),
                0,
                &cache::mpc,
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

