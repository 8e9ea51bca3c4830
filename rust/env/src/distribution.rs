//! The regulator's training distribution: one seeded, serialisable spec of the episodes that
//! labelling, imitation and evaluation fly, split by **path and seed** (never by sample).
//!
//! An episode is `(split, index)`. Its master seed is `seeds[0] + index` of the split (the seed
//! ranges of the three splits are disjoint), and from that seed alone (`ChaCha8`, stream
//! [`STREAM_DISTRIBUTION`]) it draws, in this order:
//!
//! ```text
//! path       uniform over the split's paths
//! mass, inertia, k_f, k_m scale   each U(1 - p, 1 + p)           p = perturbation (0.25)
//! wind       log-uniform in [wind_scale[0], wind_scale[1]]       x the path's preset intensity
//! preset     uniform over synthetic_presets                       (synthetic paths only)
//! fault      with probability fault_probability: motor U{1..4}, efficiency U(fault_efficiency),
//!            onset window start s0 ~ U(0, duration_s / 2)
//! ```
//!
//! The fault's realised onset is drawn by the world at reset, uniformly in
//! `[s0, s0 + fault_onset_jitter_s]`, from the scenario seed's fault stream
//! (`quadgain_sim::faults`): the scenario names only the window, not the instant, and the
//! oracle's lookahead treats a fault that has not begun as absent (`crate::oracle`).
//!
//! `EuRoC` paths keep their own disturbance preset and sensor noise; synthetic paths (circle,
//! lemniscate, helix at several speeds) fly the drawn preset with the `EuRoC` sensor noise.
//! Every episode is `duration_s` long (or a scenario's own `duration_s`, if shorter); with
//! `euroc_whole_path` an `EuRoC` path flies its whole sequence (84-182 s) instead, which is
//! how evaluation flies "full length" ([`DistributionSpec::at_length`]: synthetic paths
//! `duration_s`, at least 60 s, `EuRoC` paths whole). The default spec
//! ([`DistributionSpec::default`], also `quadgain._core.default_distribution()`) holds out one
//! `EuRoC` path and three synthetic speeds for validation and another `EuRoC` path and three
//! speeds for test; `training/README.md` tabulates it.
//!
//! The **nominal** episodes ([`DistributionSpec::nominal_episode`]) are the `EuRoC` scenarios
//! of `nominal` as shipped (no perturbation, preset intensity, no fault, the scenario's own
//! seed), cut to `duration_s` (whole with `euroc_whole_path`): the "never worse than fixed
//! gains" check that selection may look at. `nominal` must not name a test path
//! ([`DistributionSpec::validate`] refuses it): the default is the four `EuRoC` scenarios other
//! than the test split's `V2_03_difficult`. The test split's own `EuRoC` paths flown nominally
//! ([`DistributionSpec::nominal_test_episode`]) belong to the test report, flown once at the
//! end with the test split.
//!
//! The fixed gains (what alpha = 0 flies) are tuned on a set of their own, disjoint from all
//! three splits' paths and seed ranges (`crate::tune::check_disjoint`, checked by a test).
use quadgain_control::ControlError;
use quadgain_sim::{MotorFault, Perturbation, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// Stream id of an episode's draws (path, perturbation, wind, fault).
pub const STREAM_DISTRIBUTION: u64 = 0x5eed_0d15;

/// The five `EuRoC` scenarios (the nominal table).
pub const EUROC: [&str; 5] = ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"];

/// Sensor noise of the synthetic paths (that of the `EuRoC` scenarios).
const SYNTHETIC_SENSORS: &str =
    r#"{"position_std_m": 0.005, "velocity_std_mps": 0.01, "attitude_std_rad": 0.002, "rate_std_radps": 0.005}"#;

/// One reference path of a split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathEntry {
    /// a built-in `EuRoC` scenario (its path, preset and sensor noise)
    Euroc {
        /// built-in scenario name, one of [`EUROC`]
        name: String,
    },
    /// a horizontal circle around `(0, 0, 1.5)` m
    Circle {
        /// radius, m
        radius_m: f64,
        /// tangential speed, m/s
        speed_mps: f64,
    },
    /// a figure-eight around `(0, 0, 1.5)` m
    Lemniscate {
        /// half width, m
        half_width_m: f64,
        /// period of one figure, s
        period_s: f64,
    },
    /// a climbing circle from `(0, 0, 1.0)` m
    Helix {
        /// radius, m
        radius_m: f64,
        /// tangential speed, m/s
        speed_mps: f64,
        /// climb rate, m/s
        climb_mps: f64,
    },
}

impl PathEntry {
    /// A short stable name (`circle_r1.5_v1.2`, or the `EuRoC` name).
    #[must_use]
    pub fn name(&self) -> String {
        match self {
            Self::Euroc { name } => name.clone(),
            Self::Circle { radius_m, speed_mps } => format!("circle_r{radius_m}_v{speed_mps}"),
            Self::Lemniscate { half_width_m, period_s } => format!("lemniscate_w{half_width_m}_T{period_s}"),
            Self::Helix { radius_m, speed_mps, climb_mps } => format!("helix_r{radius_m}_v{speed_mps}_c{climb_mps}"),
        }
    }

    /// The scenario of this path (before randomisation), `duration_s` long, with `preset` for
    /// a synthetic path (the gain tuner builds its own paths with it, `crate::tune`).
    pub(crate) fn scenario(&self, duration_s: f64, preset: &str) -> Result<Scenario, EnvError> {
        let synthetic = |path: String| -> Result<Scenario, EnvError> {
            let text = format!(
                r#"{{"name": "{}", "path": {path}, "disturbance": {{"preset": "{preset}"}}, "sensors": {SYNTHETIC_SENSORS}}}"#,
                self.name()
            );
            Ok(Scenario::from_json_str(&text, "training distribution")?)
        };
        let mut s = match self {
            Self::Euroc { name } => Scenario::builtin(name)?,
            Self::Circle { radius_m, speed_mps } => synthetic(format!(
                r#"{{"kind": "circle", "center": [0, 0, 1.5], "radius_m": {radius_m}, "speed_mps": {speed_mps}, "duration_s": {duration_s}}}"#
            ))?,
            Self::Lemniscate { half_width_m, period_s } => synthetic(format!(
                r#"{{"kind": "lemniscate", "center": [0, 0, 1.5], "half_width_m": {half_width_m}, "period_s": {period_s}, "duration_s": {duration_s}}}"#
            ))?,
            Self::Helix { radius_m, speed_mps, climb_mps } => synthetic(format!(
                r#"{{"kind": "helix", "center": [0, 0, 1.0], "radius_m": {radius_m}, "speed_mps": {speed_mps}, "climb_mps": {climb_mps}, "duration_s": {duration_s}}}"#
            ))?,
        };
        s.duration_s = Some(s.duration_s.map_or(duration_s, |d| d.min(duration_s)));
        Ok(s)
    }
}

/// The paths and seed range of one split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitSpec {
    /// the split's reference paths
    pub paths: Vec<PathEntry>,
    /// master seeds `[lo, hi)`: episode `i` has seed `lo + i`
    pub seeds: [u64; 2],
}

/// Which split an episode belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// labelled and imitated
    Train,
    /// model selection and early stopping
    Validation,
    /// the reported figures only
    Test,
}

impl Split {
    /// Parse `train`, `validation` (or `val`), `test`.
    ///
    /// # Errors
    /// [`EnvError::UnknownSplit`].
    pub fn parse(name: &str) -> Result<Self, EnvError> {
        match name {
            "train" => Ok(Self::Train),
            "validation" | "val" => Ok(Self::Validation),
            "test" => Ok(Self::Test),
            _ => Err(EnvError::UnknownSplit(name.to_owned())),
        }
    }
}

/// The training distribution (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistributionSpec {
    /// bumped on any change of the draws; recorded in datasets
    pub version: u32,
    /// episode length, s
    pub duration_s: f64,
    /// half-width `p` of the parameter perturbation, fraction
    pub perturbation: f64,
    /// range of the disturbance intensity factor (log-uniform)
    pub wind_scale: [f64; 2],
    /// disturbance presets drawn for the synthetic paths
    pub synthetic_presets: Vec<String>,
    /// probability of one motor-efficiency fault per episode
    pub fault_probability: f64,
    /// range of the faulty motor's efficiency, dimensionless
    pub fault_efficiency: [f64; 2],
    /// width of the window the realised fault onset is drawn in, s (after its start
    /// `U(0, duration_s / 2)`)
    #[serde(default = "default_onset_jitter")]
    pub fault_onset_jitter_s: f64,
    /// `EuRoC` paths fly their whole sequence rather than `duration_s` (full-length evaluation)
    #[serde(default)]
    pub euroc_whole_path: bool,
    /// the `EuRoC` scenarios of the nominal check (none may be a test path)
    #[serde(default = "default_nominal")]
    pub nominal: Vec<String>,
    /// training split
    pub train: SplitSpec,
    /// validation split
    pub validation: SplitSpec,
    /// test split
    pub test: SplitSpec,
}

/// Default width of the fault-onset window, s.
pub const FAULT_ONSET_JITTER_S: f64 = 3.0;

/// Length of a synthetic path's flight at full length, s (the issue's "at least 60 s").
pub const FULL_LENGTH_S: f64 = 60.0;

fn default_onset_jitter() -> f64 {
    FAULT_ONSET_JITTER_S
}

fn default_nominal() -> Vec<String> {
    ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium"].map(String::from).to_vec()
}

/// How long the episodes of a spec fly ([`DistributionSpec::at_length`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Length {
    /// every path `duration_s` long (the `EuRoC` paths cut to it)
    Seconds(f64),
    /// synthetic paths [`FULL_LENGTH_S`], `EuRoC` paths their whole sequence
    Full,
}

impl Default for DistributionSpec {
    fn default() -> Self {
        let euroc = |name: &str| PathEntry::Euroc { name: name.into() };
        let circle = |radius_m, speed_mps| PathEntry::Circle { radius_m, speed_mps };
        let lemniscate = |half_width_m, period_s| PathEntry::Lemniscate { half_width_m, period_s };
        let helix = |radius_m, speed_mps| PathEntry::Helix { radius_m, speed_mps, climb_mps: 0.05 };
        Self {
            version: 2,
            duration_s: 12.0,
            perturbation: 0.25,
            wind_scale: [0.5, 4.0],
            synthetic_presets: ["ventilation", "fan_gusts", "confined_vortex", "door_drafts", "thermal_convection"]
                .map(String::from)
                .to_vec(),
            fault_probability: 0.3,
            fault_efficiency: [0.7, 0.95],
            fault_onset_jitter_s: FAULT_ONSET_JITTER_S,
            euroc_whole_path: false,
            nominal: default_nominal(),
            train: SplitSpec {
                paths: vec![
                    euroc("MH_01_easy"),
                    euroc("V1_02_medium"),
                    euroc("V2_02_medium"),
                    circle(1.5, 0.8),
                    circle(1.5, 1.5),
                    lemniscate(2.0, 10.0),
                    lemniscate(2.0, 14.0),
                    helix(1.2, 0.8),
                    helix(1.2, 1.3),
                ],
                seeds: [1_000, 200_000],
            },
            validation: SplitSpec {
                paths: vec![euroc("V1_01_easy"), circle(1.5, 1.2), lemniscate(2.0, 12.0), helix(1.2, 1.0)],
                seeds: [300_000, 400_000],
            },
            test: SplitSpec {
                paths: vec![euroc("V2_03_difficult"), circle(1.2, 1.8), lemniscate(1.8, 9.0), helix(1.0, 1.6)],
                seeds: [500_000, 600_000],
            },
        }
    }
}

/// One episode of the distribution, as flown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    /// index of the path in its split's list (the nominal episodes: index into `nominal`, or
    /// into the test split's `EuRoC` paths)
    pub scenario_id: usize,
    /// master seed of the flight
    pub seed: u64,
    /// the drawn parameter factors
    pub perturbation: Perturbation,
    /// the drawn disturbance intensity factor
    pub wind_scale: f64,
    /// efficiency of the faulty motor (1 = no fault)
    pub fault_efficiency: f64,
    /// the scenario flown (randomisation applied)
    pub scenario: Scenario,
}

fn invalid(name: &'static str, value: f64, reason: &str) -> EnvError {
    ControlError::InvalidParameter { name, value, reason: reason.into() }.into()
}

impl DistributionSpec {
    /// Parse and validate a JSON spec; an unknown key or wrong type names the key.
    ///
    /// # Errors
    /// [`EnvError::Json`] or a validation error.
    pub fn from_json(text: &str) -> Result<Self, EnvError> {
        let spec: Self = serde_json::from_str(text).map_err(|source| EnvError::Json { what: "distribution spec", source })?;
        spec.validate()?;
        Ok(spec)
    }

    /// Check ranges, non-empty splits, disjoint seed ranges, that no validation or test path is
    /// a training path, that validation and test share no path, and that the nominal set names
    /// `EuRoC` scenarios (each once) none of which is a test path.
    ///
    /// # Errors
    /// [`EnvError`] naming the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(invalid("duration_s", self.duration_s, "must be positive and finite"));
        }
        if !(self.perturbation.is_finite() && (0.0..0.5).contains(&self.perturbation)) {
            return Err(invalid("perturbation", self.perturbation, "must be in [0, 0.5)"));
        }
        let [lo, hi] = self.wind_scale;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(invalid("wind_scale", lo, "must be [lo, hi] with 0 < lo <= hi"));
        }
        if !(0.0..=1.0).contains(&self.fault_probability) {
            return Err(invalid("fault_probability", self.fault_probability, "must be in [0, 1]"));
        }
        let [elo, ehi] = self.fault_efficiency;
        if !(elo.is_finite() && ehi.is_finite() && 0.0 < elo && elo <= ehi && ehi <= 1.0) {
            return Err(invalid("fault_efficiency", elo, "must be [lo, hi] with 0 < lo <= hi <= 1"));
        }
        if !(self.fault_onset_jitter_s.is_finite() && self.fault_onset_jitter_s >= 0.0) {
            return Err(invalid("fault_onset_jitter_s", self.fault_onset_jitter_s, "must be finite and >= 0"));
        }
        if self.synthetic_presets.is_empty() {
            return Err(EnvError::Distribution("synthetic_presets: name at least one preset".into()));
        }
        for p in &self.synthetic_presets {
            quadgain_sim::DisturbanceConfig::preset(p).map_err(|e| EnvError::Distribution(format!("synthetic_presets: {e}")))?;
        }
        let splits = [("train", &self.train), ("validation", &self.validation), ("test", &self.test)];
        for (name, s) in splits {
            if s.paths.is_empty() {
                return Err(EnvError::Distribution(format!("{name}.paths: name at least one path")));
            }
            if s.seeds[0] >= s.seeds[1] {
                return Err(EnvError::Distribution(format!("{name}.seeds: [{}, {}) is empty", s.seeds[0], s.seeds[1])));
            }
            for p in &s.paths {
                if let PathEntry::Euroc { name: n } = p {
                    if !EUROC.contains(&n.as_str()) {
                        return Err(EnvError::Distribution(format!("{name}.paths: `{n}` is not an EuRoC scenario ({})", EUROC.join(", "))));
                    }
                }
            }
        }
        for (i, (a, sa)) in splits.iter().enumerate() {
            for (b, sb) in &splits[i + 1..] {
                if sa.seeds[0] < sb.seeds[1] && sb.seeds[0] < sa.seeds[1] {
                    return Err(EnvError::Distribution(format!("{a}.seeds and {b}.seeds overlap")));
                }
            }
        }
        for (name, s) in &splits[1..] {
            if let Some(p) = s.paths.iter().find(|p| self.train.paths.contains(p)) {
                return Err(EnvError::Distribution(format!("{name}.paths: `{}` is also a training path", p.name())));
            }
        }
        if let Some(p) = self.test.paths.iter().find(|p| self.validation.paths.contains(p)) {
            return Err(EnvError::Distribution(format!("test.paths: `{}` is also a validation path", p.name())));
        }
        for (k, n) in self.nominal.iter().enumerate() {
            if !EUROC.contains(&n.as_str()) {
                return Err(EnvError::Distribution(format!("nominal[{k}]: `{n}` is not an EuRoC scenario ({})", EUROC.join(", "))));
            }
            if self.nominal[..k].contains(n) {
                return Err(EnvError::Distribution(format!("nominal[{k}]: `{n}` is named twice")));
            }
            if self.test.paths.contains(&PathEntry::Euroc { name: n.clone() }) {
                return Err(EnvError::Distribution(format!(
                    "nominal[{k}]: `{n}` is a test path (the nominal check is seen by selection; the test split's paths are flown once, at the end)"
                )));
            }
        }
        Ok(())
    }

    /// This spec with its episodes flying `length` (the draws are unchanged: the same path,
    /// perturbation, wind, fault motor and efficiency; the fault window scales with
    /// `duration_s`).
    #[must_use]
    pub fn at_length(&self, length: Length) -> Self {
        let mut spec = self.clone();
        match length {
            Length::Seconds(d) => {
                spec.duration_s = d;
                spec.euroc_whole_path = false;
            }
            Length::Full => {
                spec.duration_s = FULL_LENGTH_S;
                spec.euroc_whole_path = true;
            }
        }
        spec
    }

    /// The scenario of path `p` at this spec's length.
    fn path_scenario(&self, p: &PathEntry, preset: &str) -> Result<Scenario, EnvError> {
        let mut s = p.scenario(self.duration_s, preset)?;
        if self.euroc_whole_path && matches!(p, PathEntry::Euroc { .. }) {
            s.duration_s = None;
        }
        Ok(s)
    }

    /// The spec of `split`.
    #[must_use]
    pub fn split(&self, split: Split) -> &SplitSpec {
        match split {
            Split::Train => &self.train,
            Split::Validation => &self.validation,
            Split::Test => &self.test,
        }
    }

    /// Episode `index` of `split` (see the module docs for the draws).
    ///
    /// # Errors
    /// [`EnvError::EpisodeIndex`] past the split's seed range, or a scenario that cannot be built.
    pub fn episode(&self, split: Split, index: u64) -> Result<Episode, EnvError> {
        let s = self.split(split);
        let available = s.seeds[1] - s.seeds[0];
        if index >= available {
            return Err(EnvError::EpisodeIndex { index, available });
        }
        let seed = s.seeds[0] + index;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(STREAM_DISTRIBUTION);
        let scenario_id = rng.random_range(0..s.paths.len());
        let p = self.perturbation;
        let mut factor = || if p > 0.0 { rng.random_range(1.0 - p..=1.0 + p) } else { 1.0 };
        let perturbation =
            Perturbation { mass_scale: factor(), inertia_scale: factor(), kf_scale: factor(), km_scale: factor() };
        let [lo, hi] = self.wind_scale;
        let wind_scale = (lo.ln() + rng.random::<f64>() * (hi.ln() - lo.ln())).exp();
        let preset = &self.synthetic_presets[rng.random_range(0..self.synthetic_presets.len())];
        let mut scenario = self.path_scenario(&s.paths[scenario_id], preset)?;
        let mut fault_efficiency = 1.0;
        if rng.random::<f64>() < self.fault_probability {
            let motor = rng.random_range(1..=4);
            let [elo, ehi] = self.fault_efficiency;
            fault_efficiency = elo + rng.random::<f64>() * (ehi - elo);
            let start_s = rng.random::<f64>() * 0.5 * self.duration_s;
            scenario.faults.motors.push(MotorFault {
                motor,
                efficiency: fault_efficiency,
                bias_radps: 0.0,
                start_s,
                onset_jitter_s: self.fault_onset_jitter_s,
            });
        }
        let base = scenario.perturbation;
        scenario.perturbation = Perturbation {
            mass_scale: base.mass_scale * perturbation.mass_scale,
            inertia_scale: base.inertia_scale * perturbation.inertia_scale,
            kf_scale: base.kf_scale * perturbation.kf_scale,
            km_scale: base.km_scale * perturbation.km_scale,
        };
        scenario.disturbance.intensity_scale *= wind_scale;
        scenario.seed = seed;
        Ok(Episode { scenario_id, seed, perturbation, wind_scale, fault_efficiency, scenario })
    }

    /// Nominal episode `index` (into `nominal`): the scenario as shipped, cut to `duration_s`
    /// (whole with `euroc_whole_path`).
    ///
    /// # Errors
    /// [`EnvError::EpisodeIndex`] for `index >= nominal.len()`.
    pub fn nominal_episode(&self, index: u64) -> Result<Episode, EnvError> {
        let name = self.nominal.get(index as usize).ok_or(EnvError::EpisodeIndex { index, available: self.nominal.len() as u64 })?;
        self.nominal_flight(name, index)
    }

    /// The test split's `EuRoC` paths, in order: the nominal flights of the test report.
    #[must_use]
    pub fn nominal_test_names(&self) -> Vec<String> {
        self.test.paths.iter().filter_map(|p| if let PathEntry::Euroc { name } = p { Some(name.clone()) } else { None }).collect()
    }

    /// Nominal flight `index` of the test split's `EuRoC` paths ([`Self::nominal_test_names`]),
    /// as [`Self::nominal_episode`] flies the nominal set's: for the test report only.
    ///
    /// # Errors
    /// [`EnvError::EpisodeIndex`] past the test split's `EuRoC` paths.
    pub fn nominal_test_episode(&self, index: u64) -> Result<Episode, EnvError> {
        let names = self.nominal_test_names();
        let name = names.get(index as usize).ok_or(EnvError::EpisodeIndex { index, available: names.len() as u64 })?;
        self.nominal_flight(name, index)
    }

    fn nominal_flight(&self, name: &str, index: u64) -> Result<Episode, EnvError> {
        let scenario = self.path_scenario(&PathEntry::Euroc { name: name.into() }, "calm")?;
        Ok(Episode {
            scenario_id: index as usize,
            seed: scenario.seed,
            perturbation: Perturbation::default(),
            wind_scale: 1.0,
            fault_efficiency: 1.0,
            scenario,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_spec_is_valid_and_round_trips() {
        let spec = DistributionSpec::default();
        spec.validate().unwrap();
        let text = serde_json::to_string(&spec).unwrap();
        assert_eq!(DistributionSpec::from_json(&text).unwrap(), spec);
    }

    #[test]
    fn episodes_are_seeded_and_in_range() {
        let spec = DistributionSpec::default();
        for i in 0..40 {
            let a = spec.episode(Split::Train, i).unwrap();
            assert_eq!(a, spec.episode(Split::Train, i).unwrap(), "same index, same episode");
            assert_eq!(a.seed, spec.train.seeds[0] + i);
            for f in [a.perturbation.mass_scale, a.perturbation.inertia_scale, a.perturbation.kf_scale, a.perturbation.km_scale] {
                assert!((0.75..=1.25).contains(&f), "perturbation factor {f}");
            }
            assert!((0.5..=4.0).contains(&a.wind_scale), "wind scale {}", a.wind_scale);
            assert!(a.scenario.duration_s.unwrap() <= spec.duration_s);
        }
        assert!(matches!(spec.episode(Split::Test, 100_000), Err(EnvError::EpisodeIndex { .. })));
        assert_eq!(spec.nominal_episode(2).unwrap().scenario.name, "V1_02_medium");
    }

    #[test]
    fn overlapping_splits_are_refused() {
        let mut spec = DistributionSpec::default();
        spec.test.seeds = [150_000, 160_000];
        assert!(matches!(spec.validate(), Err(EnvError::Distribution(m)) if m.contains("overlap")));
        let mut spec = DistributionSpec::default();
        spec.test.paths.push(PathEntry::Euroc { name: "MH_01_easy".into() });
        assert!(matches!(spec.validate(), Err(EnvError::Distribution(m)) if m.contains("training path")));
        let mut spec = DistributionSpec::default();
        spec.test.paths.push(spec.validation.paths[1].clone());
        assert!(matches!(spec.validate(), Err(EnvError::Distribution(m)) if m.contains("validation path")));
    }

    #[test]
    fn the_nominal_set_holds_no_test_path() {
        let spec = DistributionSpec::default();
        assert!(!spec.nominal.iter().any(|n| n == "V2_03_difficult"), "{:?}", spec.nominal);
        assert_eq!(spec.nominal_test_names(), vec!["V2_03_difficult".to_string()]);
        assert_eq!(spec.nominal_test_episode(0).unwrap().scenario.name, "V2_03_difficult");
        assert!(matches!(spec.nominal_episode(4), Err(EnvError::EpisodeIndex { available: 4, .. })));
        let mut bad = spec.clone();
        bad.nominal.push("V2_03_difficult".into());
        let e = bad.validate().unwrap_err();
        assert!(matches!(&e, EnvError::Distribution(m) if m.contains("nominal[4]") && m.contains("test path")), "{e}");
        let mut bad = spec.clone();
        bad.nominal.push("MH_01_easy".into());
        assert!(matches!(bad.validate(), Err(EnvError::Distribution(m)) if m.contains("twice")));
        let mut bad = spec;
        bad.nominal[0] = "MH_09".into();
        assert!(matches!(bad.validate(), Err(EnvError::Distribution(m)) if m.contains("nominal[0]")));
        // a spec without the new keys (version 1's JSON) takes their defaults
        let mut old: serde_json::Value = serde_json::to_value(DistributionSpec::default()).unwrap();
        for k in ["nominal", "fault_onset_jitter_s", "euroc_whole_path"] {
            old.as_object_mut().unwrap().remove(k);
        }
        assert_eq!(DistributionSpec::from_json(&old.to_string()).unwrap(), DistributionSpec::default());
    }

    #[test]
    fn full_length_keeps_the_draws() {
        let short = DistributionSpec::default();
        let full = short.at_length(Length::Full);
        full.validate().unwrap();
        let (mut euroc, mut synthetic) = (0, 0);
        for i in 0..24 {
            let (a, b) = (short.episode(Split::Validation, i).unwrap(), full.episode(Split::Validation, i).unwrap());
            assert_eq!((a.scenario_id, a.perturbation, a.wind_scale, a.fault_efficiency), (b.scenario_id, b.perturbation, b.wind_scale, b.fault_efficiency));
            if matches!(short.validation.paths[a.scenario_id], PathEntry::Euroc { .. }) {
                euroc += 1;
                assert_eq!(b.scenario.duration_s, None, "an EuRoC path flies whole");
            } else {
                synthetic += 1;
                assert_eq!(b.scenario.duration_s, Some(FULL_LENGTH_S));
            }
            assert_eq!(a.scenario.duration_s, Some(12.0));
        }
        assert!(euroc > 0 && synthetic > 0, "both kinds drawn ({euroc}, {synthetic})");
        assert_eq!(full.at_length(Length::Seconds(12.0)), short);
    }

    #[test]
    fn fault_onsets_are_jittered_by_the_world() {
        let spec = DistributionSpec::default();
        let mut seen = 0;
        for i in 0..60 {
            let e = spec.episode(Split::Train, i).unwrap();
            let Some(f) = e.scenario.faults.motors.first() else { continue };
            seen += 1;
            assert_eq!(f.onset_jitter_s, FAULT_ONSET_JITTER_S);
            assert!((0.0..=0.5 * spec.duration_s).contains(&f.start_s), "window start {}", f.start_s);
            // the realised onset comes from the scenario seed's fault stream, inside the window,
            // and another seed draws another instant for the same scenario
            let onset = |seed| quadgain_sim::faults::Faults::new(e.scenario.faults.clone(), seed).unwrap().onsets()[0];
            let (a, b) = (onset(e.seed), onset(e.seed + 1));
            assert!((f.start_s..=f.start_s + f.onset_jitter_s).contains(&a), "onset {a}, window start {}", f.start_s);
            assert_ne!(a, b, "the onset is drawn, not fixed by the scenario");
        }
        assert!(seen >= 10, "faults drawn in {seen} of 60 episodes");
    }
}
