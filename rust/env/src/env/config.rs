//! What an env is built from ([`EnvConfig`], parsed from the Python constructor's JSON and
//! validated field by field), its fingerprint, and the per-reset overrides ([`ResetOptions`]).
use quadgain_control::flight::{ControllerKind, FlightConfig};
use quadgain_control::ControlError;
use quadgain_sim::{Perturbation, Scenario};
use serde::{Deserialize, Serialize};

use super::RewardConfig;
use crate::distribution::{DistributionSpec, Split};
use crate::error::EnvError;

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
    /// the MPC's hard time budget per solve, us (`None`: none, the default, so that a seeded
    /// episode is bit-identical whatever the machine's load; `MpcConfig::REAL_TIME_BUDGET_US`
    /// = 500 for real-time use). A solve that would exceed it flies the shifted previous plan
    /// (`mpc_status` `budget_exceeded`).
    pub mpc_time_budget_us: Option<f64>,
    /// draw every episode from a split of the regulator's training distribution
    /// ([`DistributionSpec`]) instead of from `scenarios`: the episode index is drawn uniformly
    /// over the split's seed range and the episode (path, perturbation, wind, fault, flight
    /// seed) is exactly the one `label.py` and `evaluate.py` fly for that index. Excludes
    /// a non-empty `scenarios`, `perturbation > 0`, a `wind_scale` other than `[1, 1]` and
    /// `scenario_json`.
    pub distribution: Option<EnvDistribution>,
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
            mpc_time_budget_us: None,
            distribution: None,
        }
    }
}

/// [`EnvConfig::distribution`]: a split of a training-distribution spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvDistribution {
    /// the spec (default: [`DistributionSpec::default`], the one `label.py` uses)
    #[serde(default)]
    pub spec: DistributionSpec,
    /// the split episodes are drawn from (`train` to learn on; `validation` / `test` to
    /// evaluate)
    pub split: Split,
}

impl EnvConfig {
    /// Parse from JSON; an unknown key or a wrong type names the key.
    ///
    /// `scenarios` defaults to one built-in name; a document that gives a `distribution` and no
    /// `scenarios` key names no scenario (the distribution draws them), so `scenarios` is empty
    /// then. A document that gives both is refused by [`validate`](Self::validate).
    ///
    /// # Errors
    /// [`EnvError::Json`] with serde's message (it names the field).
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        let mut config: Self = serde_json::from_str(text).map_err(|source| EnvError::Json { what: "env config", source })?;
        if config.distribution.is_some() {
            let names_scenarios = serde_json::from_str::<serde_json::Value>(text).is_ok_and(|v| v.get("scenarios").is_some());
            if !names_scenarios {
                config.scenarios.clear();
            }
        }
        Ok(config)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`EnvError`] naming the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !self.controller.adapts_gains() {
            return Err(EnvError::NotAdaptive(self.controller));
        }
        if self.distribution.is_some() && !self.scenarios.is_empty() {
            let reason = "the distribution draws every episode's path";
            return Err(EnvError::Conflicting { first: "scenarios", second: "distribution", reason });
        }
        if self.scenario_json.is_none() && self.scenarios.is_empty() && self.distribution.is_none() {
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
        let max = quadgain_sim::limits::MAX_INTENSITY_FACTOR;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi && hi <= max) {
            return Err(ControlError::InvalidParameter {
                name: "wind_scale",
                value: if hi > max { hi } else { lo },
                reason: format!("must be [lo, hi] with 0 <= lo <= hi <= {max} (MAX_INTENSITY_FACTOR, the CLI's --intensity cap), got [{lo}, {hi}]"),
            }
            .into());
        }
        if let Some(d) = &self.distribution {
            d.spec.validate()?;
            let conflict = if self.perturbation != 0.0 {
                Some("perturbation")
            } else if self.wind_scale != [1.0, 1.0] {
                Some("wind_scale")
            } else if self.scenario_json.is_some() {
                Some("scenario_json")
            } else {
                None
            };
            if let Some(field) = conflict {
                return Err(EnvError::Distribution(format!(
                    "{field}: the distribution draws every episode's scenario, perturbation and wind; leave {field} at its default"
                )));
            }
        }
        if self.max_episode_steps == Some(0) {
            return Err(ControlError::InvalidParameter { name: "max_episode_steps", value: 0.0, reason: "must be at least 1".into() }.into());
        }
        self.reward.validate()
    }

    /// A stable 64-bit fingerprint of the configuration: FNV-1a over its JSON serialisation
    /// (fields in declaration order, floats in shortest round-trip form), so the same
    /// configuration gives the same fingerprint on every machine and in every process.
    #[must_use]
    pub fn fingerprint(&self) -> u64 {
        // Serialising these plain structs cannot fail; should it ever, the error text is hashed,
        // which is still deterministic (and differs from every real configuration's).
        let text = serde_json::to_vec(self).unwrap_or_else(|e| e.to_string().into_bytes());
        fnv1a64(&text)
    }

    /// The loop configuration (the same builder as the CLI's flights: [`quadgain_control::config_with`]).
    pub(super) fn flight_config(&self) -> FlightConfig {
        let mut c = quadgain_control::config_with(self.controller, self.window, self.outer_hz);
        c.mpc.time_budget_us = self.mpc_time_budget_us;
        c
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

/// 64-bit FNV-1a (Fowler, Noll, Vo): a tiny, stable, non-cryptographic hash.
fn fnv1a64(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0100_0000_01b3;
    bytes.iter().fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}
