//! The paper's whole study as data: a [`StudySpec`] expands deterministically into
//! [`FlightJob`]s, [`fly_job`] flies one job into a [`StudyRow`], and [`report`] turns rows
//! into Markdown tables and JSON.
//!
//! The study has seven parts ([`Part`]):
//!
//! | part | what flies | reported |
//! |---|---|---|
//! | `euroc` | every controller on each scenario of `euroc.scenarios` x `euroc.seeds` (with the calm twin) | RMSE, success, DRR, attitude oscillation, chattering, ratios against the paper |
//! | `sweep` | every controller on `sweep.scenario` with `intensity_scale` x each of `sweep.intensities`, `sweep.seeds` seeds | success rate and RMSE against intensity, the 95 % limit, paired seeds against `hybrid-fixed` |
//! | `monte_carlo` | every controller on draw `d`'s scenario (`monte_carlo.scenarios[d mod n]`, the five `EuRoC` scenarios at full length by default) with mass, inertia, `k_f`, `k_m` each drawn uniformly in `1 +- monte_carlo.range`, `monte_carlo.flights` draws | success (Wilson 95 %) overall and per scenario, failures by crash reason and by effectiveness region, oscillation of the successes, the paired per-draw comparison against `hybrid-fixed`, the RMSE spread |
//! | `urban_canyon` | every controller on `urban_canyon.scenario` over `urban_canyon.seeds` seeds | success rate with a Wilson 95 % interval |
//! | `step` | every controller on `step.scenario` (a position step), `step.seeds` seeds | rise, settling, overshoot |
//! | `aqb` | every controller on `aqb.scenario` with `AdaptiveQuadBench`'s randomisation drawn per flight ([`aqb`]: model +-10 %, rotor efficiency +-30 % per rotor, payload 0-50 %, wind 0-3 m/s), `aqb.flights` draws | success (Wilson 95 %), RMSE quantiles, failures by crash reason, the paired per-draw comparison |
//!
//! | `ramp` | every controller on `ramp.scenario` (the sweep's), bisecting the intensity in `[ramp.low, ramp.high]` for `ramp.steps` steps, `ramp.seeds` seeds per point ([`ramp`]; adaptive, so flown by [`ramp::fly_ramp`] after the planned jobs) | the ramp to failure: the interval in which success over the seeds drops below 95 % |
//!
//! **Determinism.** A job carries everything that defines its flight: the full scenario (with
//! the part's intensity and drawn perturbation already applied), the controller and the seed.
//! A row depends only on its job, so any split of the jobs over threads or machines gives
//! identical rows. The Monte Carlo draw of flight `i` comes from its own `ChaCha8` generator
//! ([`monte_carlo_factors`]), keyed by `monte_carlo.seed` and `i`, never by thread order; the
//! same draw is flown by every controller (paired comparison).
//!
//! **Controllers.** An empty `controllers` list means every [`ControllerKind::ALL`], so a new
//! controller kind joins the study without a change here.
pub mod analysis;
pub mod aqb;
mod fly;
pub mod ramp;
pub mod report;

use std::path::Path as FsPath;

use quadgain_control::ControllerKind;
use quadgain_sim::path::PathSpec;
use quadgain_sim::{Perturbation, Scenario, ScenarioError, SimError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use aqb::{AqbDraw, AqbSpec};
pub use ramp::{fly_ramp, RampError, RampResult, RampSpec};
pub use fly::{fly_job, fly_job_traced, fly_jobs, StudyRegulators, StudyRow, Traces};
pub use report::{wilson_interval, write_report, Report};

/// Most seeds (or Monte Carlo flights) per part.
pub const MAX_SEEDS_PER_PART: u64 = 10_000;
/// Largest study spec file read, bytes (1 MiB; the default spec is about 2 kB): a bounded
/// read, so `--spec /dev/zero` stops there.
pub const MAX_SPEC_FILE_BYTES: u64 = 1 << 20;
/// Most jobs one spec may expand into.
pub const MAX_JOBS: usize = 200_000;
/// Largest sweep intensity (a factor on the scenario's `intensity_scale`).
pub const MAX_INTENSITY: f64 = 100.0;
/// Longest Monte Carlo flight cap, s (`monte_carlo.duration_s`).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Monte Carlo draws of the default preset (what `make demo` flies; docs/CLI.md gives the
/// timing behind it).
pub const DEFAULT_MONTE_CARLO_DRAWS: u64 = 100;
/// Monte Carlo draws of the `--full` preset (DESIGN.md section 12; issue 18's goals).
pub const FULL_MONTE_CARLO_DRAWS: u64 = 1000;
/// Sweep seeds per intensity of the `--full` preset.
pub const FULL_SWEEP_SEEDS: u64 = 20;
/// `ChaCha8` stream id of the Monte Carlo parameter draws.
pub const STREAM_MONTE_CARLO: u64 = 0x4d43;

/// Why a study spec cannot be planned.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum StudyError {
    /// The spec's JSON is malformed or names an unknown field (serde's message names it).
    #[error("study spec {source_name}: {source}")]
    Json {
        /// the file (or `<string>`)
        source_name: String,
        /// serde's error, with the field and position
        #[source]
        source: serde_json::Error,
    },
    /// The spec file cannot be read.
    #[error("study spec {path}: {message}")]
    Io {
        /// the file
        path: String,
        /// the OS's message
        message: String,
    },
    /// A value of the spec is out of range (names the dotted field).
    #[error("study spec: {field} = {value}: {requirement}")]
    Invalid {
        /// dotted field name (`sweep.intensities[2]`)
        field: String,
        /// the value given
        value: String,
        /// what it must be
        requirement: &'static str,
    },
    /// Two fields that mean the same thing were both given.
    #[error("study spec: {} and {} are both given: give one", fields.0, fields.1)]
    Conflict {
        /// the two dotted field names
        fields: (&'static str, &'static str),
    },
    /// A scenario named by the spec cannot be loaded (names the field, and the scenario's error names its own).
    #[error("study spec: {field}: {source}")]
    Scenario {
        /// dotted field name (`euroc.scenarios[0]`)
        field: String,
        /// the scenario's error
        #[source]
        source: ScenarioError,
    },
    /// An override makes a scenario invalid (names the override).
    #[error("study spec: {field}: {source}")]
    Override {
        /// dotted field (`overrides.perturbation`)
        field: String,
        /// the validation error
        #[source]
        source: SimError,
    },
    /// An unknown controller name (lists the valid ones).
    #[error("study spec: controllers: {0}")]
    Controller(#[source] quadgain_control::ControlError),
}

impl StudyError {
    fn invalid(field: impl Into<String>, value: &impl ToString, requirement: &'static str) -> Self {
        Self::Invalid { field: field.into(), value: value.to_string(), requirement }
    }
}

/// The part of the study a job belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    /// the scenario table (the five `EuRoC` scenarios by default)
    Euroc,
    /// the disturbance-intensity sweep
    Sweep,
    /// the +-25 % parameter Monte Carlo
    MonteCarlo,
    /// the urban-canyon success rate
    UrbanCanyon,
    /// the position step
    Step,
    /// `AdaptiveQuadBench`'s randomisation preset
    Aqb,
    /// the ramp to failure (bisection over the sweep's intensity)
    Ramp,
}

impl Part {
    /// Every part, in report order.
    pub const ALL: [Part; 7] = [Part::Euroc, Part::Sweep, Part::MonteCarlo, Part::UrbanCanyon, Part::Step, Part::Aqb, Part::Ramp];

    /// The JSON / id name (`euroc`, `sweep`, `monte_carlo`, `urban_canyon`, `step`, `aqb`, `ramp`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Part::Euroc => "euroc",
            Part::Sweep => "sweep",
            Part::MonteCarlo => "monte_carlo",
            Part::UrbanCanyon => "urban_canyon",
            Part::Step => "step",
            Part::Aqb => "aqb",
            Part::Ramp => "ramp",
        }
    }
}

/// The scenario table: scenarios x seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EurocSpec {
    /// built-in scenario names or scenario JSON files (a name containing `/` or ending in `.json` is a file)
    pub scenarios: Vec<String>,
    /// seeds per scenario (run `i` uses the scenario's seed + `i`); 0 skips the part
    pub seeds: u64,
}

impl Default for EurocSpec {
    fn default() -> Self {
        Self { scenarios: EUROC.iter().map(ToString::to_string).collect(), seeds: 3 }
    }
}

/// The disturbance-intensity sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepSpec {
    /// built-in scenario name or scenario JSON file
    pub scenario: String,
    /// factors on the scenario's `intensity_scale`, each in `[0, 100]`
    pub intensities: Vec<f64>,
    /// seeds per intensity; 0 skips the part
    pub seeds: u64,
}

impl Default for SweepSpec {
    fn default() -> Self {
        Self { scenario: "V2_03_difficult".into(), intensities: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], seeds: 3 }
    }
}

/// The parameter Monte Carlo.
///
/// Draw `d` flies scenario `scenarios[d mod scenarios.len()]` (the five `EuRoC` scenarios by
/// default, so 1000 draws give 200 per scenario) with mass, inertia, `k_f` and `k_m` each scaled
/// by its own uniform factor in `1 +- range` ([`monte_carlo_factors`]); every controller flies
/// the same draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonteCarloSpec {
    /// built-in scenario names or scenario JSON files; draw `d` flies entry `d mod len`
    /// (absent: the five `EuRoC` scenarios, or `scenario` when that is given)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenarios: Option<Vec<String>>,
    /// the older single-scenario form (`"scenario": "V1_02_medium"` reads as
    /// `"scenarios": ["V1_02_medium"]`); refused together with `scenarios`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// draws (flights per controller); 0 skips the part
    pub flights: u64,
    /// half-width of each factor's uniform range, in `(0, 0.9]` (0.25 = the paper's +-25 %)
    pub range: f64,
    /// key of the draws (flight `i` draws from `ChaCha8(seed + i)`, stream [`STREAM_MONTE_CARLO`])
    pub seed: u64,
    /// fly each draw with the calm twin too (doubles the cost; gives the DRR)
    pub calm_twin: bool,
    /// flight length cap, s, in `(0, 3600]` (`None`, the default: each scenario's whole path,
    /// DESIGN.md section 12: the divergences start up to 110 s into a flight)
    pub duration_s: Option<f64>,
}

impl Default for MonteCarloSpec {
    fn default() -> Self {
        Self {
            scenarios: Some(EUROC.iter().map(ToString::to_string).collect()),
            scenario: None,
            flights: DEFAULT_MONTE_CARLO_DRAWS,
            range: 0.25,
            seed: 2500,
            calm_twin: false,
            duration_s: None,
        }
    }
}

impl MonteCarloSpec {
    /// The scenarios the draws cycle through: `scenarios`, else `[scenario]`, else [`EUROC`].
    ///
    /// # Errors
    /// [`StudyError::Conflict`] when both `scenarios` and `scenario` are given,
    /// [`StudyError::Invalid`] for an empty `scenarios`.
    pub fn scenario_names(&self) -> Result<Vec<String>, StudyError> {
        match (&self.scenarios, &self.scenario) {
            (Some(_), Some(_)) => Err(StudyError::Conflict { fields: ("monte_carlo.scenarios", "monte_carlo.scenario") }),
            (Some(v), None) if v.is_empty() => {
                Err(StudyError::invalid("monte_carlo.scenarios", &"[]", "at least one scenario (set flights = 0 to skip the part)"))
            }
            (Some(v), None) => Ok(v.clone()),
            (None, Some(s)) => Ok(vec![s.clone()]),
            (None, None) => Ok(EUROC.iter().map(ToString::to_string).collect()),
        }
    }

    /// Index into [`MonteCarloSpec::scenario_names`] of the scenario draw `d` flies: `d mod n`.
    #[must_use]
    pub fn scenario_index(draw: u64, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (draw % n as u64) as usize
        }
    }
}

/// A seeds-only part (urban canyon, step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedsSpec {
    /// built-in scenario name or scenario JSON file
    pub scenario: String,
    /// seeds (run `i` uses the scenario's seed + `i`); 0 skips the part
    pub seeds: u64,
}

/// What the user's trajectory and disturbances replace (applied to the `euroc`, `sweep`,
/// `ramp` and `monte_carlo` parts, the ramp as the sweep; `urban_canyon`, `step` and `aqb`
/// keep their own paths).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Overrides {
    /// trajectory file (our CSV, `EuRoC` ASL or TUM) replacing the path; flown to its end
    pub path_file: Option<String>,
    /// factor on `intensity_scale` of the `euroc` and `monte_carlo` scenarios (the sweep has its own axis)
    pub intensity: Option<f64>,
    /// parameter perturbation of the `euroc` and `sweep` scenarios (the Monte Carlo draws its own)
    pub perturbation: Option<Perturbation>,
}

/// The whole study. JSON with every field optional (defaults below); unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudySpec {
    /// controller names; empty = every [`ControllerKind::ALL`]
    pub controllers: Vec<String>,
    /// the scenario table
    pub euroc: EurocSpec,
    /// the intensity sweep
    pub sweep: SweepSpec,
    /// the parameter Monte Carlo
    pub monte_carlo: MonteCarloSpec,
    /// the urban-canyon success rate
    pub urban_canyon: SeedsSpec,
    /// the position step
    pub step: SeedsSpec,
    /// `AdaptiveQuadBench`'s randomisation preset
    pub aqb: AqbSpec,
    /// the ramp to failure
    pub ramp: RampSpec,
    /// the user's trajectory, intensity and perturbation
    pub overrides: Overrides,
    /// seed of the flight whose trace is written per controller for the figures (the
    /// `euroc` part's last scenario and the `step` part, seed index 0)
    pub trace_seed_index: u64,
}

/// The five `EuRoC` scenarios of the paper's Table 5.
pub const EUROC: [&str; 5] = ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"];

impl Default for StudySpec {
    fn default() -> Self {
        Self {
            controllers: Vec::new(),
            euroc: EurocSpec::default(),
            sweep: SweepSpec::default(),
            monte_carlo: MonteCarloSpec::default(),
            urban_canyon: SeedsSpec { scenario: "urban_canyon".into(), seeds: 200 },
            step: SeedsSpec { scenario: "step".into(), seeds: 1 },
            aqb: AqbSpec::default(),
            ramp: RampSpec::default(),
            overrides: Overrides::default(),
            trace_seed_index: 0,
        }
    }
}

/// One flight of the study: everything that defines it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightJob {
    /// stable unique id: `part/scenario/controller/...` (see [`StudySpec::plan`])
    pub id: String,
    /// the part
    pub part: Part,
    /// controller name
    pub controller: String,
    /// master seed of the flight
    pub seed: u64,
    /// the full scenario, overrides, intensity and perturbation applied
    pub scenario: Scenario,
    /// sweep coordinate: the factor on the base scenario's `intensity_scale`
    pub intensity: Option<f64>,
    /// Monte Carlo coordinate: the drawn factors
    pub perturbation: Option<Perturbation>,
    /// Monte Carlo coordinate: the draw's index
    pub draw: Option<u64>,
    /// AQB coordinate: the draw
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aqb: Option<AqbDraw>,
    /// fly the calm twin too (for the DRR)
    pub calm_twin: bool,
    /// write this flight's trace for the figures
    pub trace: bool,
}

/// Factors of Monte Carlo draw `index`: mass, inertia, `k_f` and `k_m` each uniform in
/// `[1 - range, 1 + range]`, from `ChaCha8Rng::seed_from_u64(seed + index)` on stream
/// [`STREAM_MONTE_CARLO`].
#[must_use]
pub fn monte_carlo_factors(seed: u64, index: u64, range: f64) -> Perturbation {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(index));
    rng.set_stream(STREAM_MONTE_CARLO);
    let mut draw = || 1.0 + range * (2.0 * rng.random::<f64>() - 1.0);
    Perturbation { mass_scale: draw(), inertia_scale: draw(), kf_scale: draw(), km_scale: draw() }
}

/// A scenario by built-in name or file (a name containing `/` or ending in `.json`).
fn load_scenario(field: &str, name: &str) -> Result<Scenario, StudyError> {
    let is_file = name.contains('/') || FsPath::new(name).extension().is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let r = if is_file {
        Scenario::from_file(name)
    } else {
        Scenario::builtin(name)
    };
    r.map_err(|source| StudyError::Scenario { field: field.to_string(), source })
}

impl StudySpec {
    /// A small study for CI and a first look: 1 seed per scenario, a 4-point sweep, 10
    /// full-length Monte Carlo draws (two per `EuRoC` scenario), 20 urban-canyon seeds, the step,
    /// 10 AQB draws and a ramp of 4 seeds per point, 2 bisection steps, 40 s flights.
    #[must_use]
    pub fn quick() -> Self {
        Self {
            euroc: EurocSpec { seeds: 1, ..EurocSpec::default() },
            sweep: SweepSpec { intensities: vec![0.0, 2.0, 4.0, 8.0], seeds: 1, ..SweepSpec::default() },
            monte_carlo: MonteCarloSpec { flights: 10, ..MonteCarloSpec::default() },
            urban_canyon: SeedsSpec { scenario: "urban_canyon".into(), seeds: 20 },
            aqb: AqbSpec { flights: 10, ..AqbSpec::default() },
            ramp: RampSpec { seeds: 4, steps: 2, duration_s: Some(40.0), ..RampSpec::default() },
            ..Self::default()
        }
    }

    /// The study behind issue 18's goals: [`FULL_MONTE_CARLO_DRAWS`] full-length Monte Carlo
    /// draws over the five `EuRoC` scenarios, the 9-point sweep with [`FULL_SWEEP_SEEDS`] seeds
    /// per point, [`aqb::FULL_AQB_DRAWS`] AQB draws, [`ramp::FULL_RAMP_STEPS`] ramp bisection
    /// steps (0.125x); the scenario table, urban canyon and step as the default.
    #[must_use]
    pub fn full() -> Self {
        Self {
            sweep: SweepSpec { seeds: FULL_SWEEP_SEEDS, ..SweepSpec::default() },
            monte_carlo: MonteCarloSpec { flights: FULL_MONTE_CARLO_DRAWS, ..MonteCarloSpec::default() },
            aqb: AqbSpec { flights: aqb::FULL_AQB_DRAWS, ..AqbSpec::default() },
            ramp: RampSpec { steps: ramp::FULL_RAMP_STEPS, ..RampSpec::default() },
            ..Self::default()
        }
    }

    /// Parse a spec from JSON text; `source_name` labels errors.
    ///
    /// # Errors
    /// [`StudyError::Json`] naming the field and position.
    pub fn from_json_str(text: &str, source_name: &str) -> Result<Self, StudyError> {
        serde_json::from_str(text).map_err(|source| StudyError::Json { source_name: source_name.to_string(), source })
    }

    /// Read a spec file.
    ///
    /// # Errors
    /// [`StudyError::Io`] (also for a file over [`MAX_SPEC_FILE_BYTES`]) or as
    /// [`StudySpec::from_json_str`].
    pub fn from_file(path: impl AsRef<FsPath>) -> Result<Self, StudyError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let text = quadgain_sim::limits::read_text_bounded(path, MAX_SPEC_FILE_BYTES).map_err(|e| StudyError::Io {
            path: name.clone(),
            message: match e {
                quadgain_sim::limits::BoundedReadError::Io(e) => e.to_string(),
                quadgain_sim::limits::BoundedReadError::TooLarge(n) => format!("larger than {n} bytes (MAX_SPEC_FILE_BYTES)"),
                quadgain_sim::limits::BoundedReadError::NotUtf8(e) => format!("not UTF-8 text: {e}"),
            },
        })?;
        Self::from_json_str(&text, &name)
    }

    /// The controllers flown: `controllers`, or every [`ControllerKind::ALL`] when empty.
    ///
    /// # Errors
    /// An unknown name.
    pub fn controller_kinds(&self) -> Result<Vec<ControllerKind>, StudyError> {
        if self.controllers.is_empty() {
            return Ok(ControllerKind::ALL.to_vec());
        }
        self.controllers.iter().map(|n| ControllerKind::from_name(n).map_err(StudyError::Controller)).collect()
    }

    /// Check every value (names the field).
    ///
    /// # Errors
    /// [`StudyError::Invalid`].
    pub fn validate(&self) -> Result<(), StudyError> {
        let seeds = [
            ("euroc.seeds", self.euroc.seeds),
            ("sweep.seeds", self.sweep.seeds),
            ("monte_carlo.flights", self.monte_carlo.flights),
            ("urban_canyon.seeds", self.urban_canyon.seeds),
            ("step.seeds", self.step.seeds),
            ("aqb.flights", self.aqb.flights),
            ("ramp.seeds", self.ramp.seeds),
        ];
        for (field, n) in seeds {
            if n > MAX_SEEDS_PER_PART {
                return Err(StudyError::invalid(field, &n, "at most 10000 (MAX_SEEDS_PER_PART)"));
            }
        }
        for (i, x) in self.sweep.intensities.iter().enumerate() {
            if !(x.is_finite() && (0.0..=MAX_INTENSITY).contains(x)) {
                return Err(StudyError::invalid(format!("sweep.intensities[{i}]"), &x, "finite, in [0, 100]"));
            }
        }
        let r = self.monte_carlo.range;
        if !(r.is_finite() && r > 0.0 && r <= 0.9) {
            return Err(StudyError::invalid("monte_carlo.range", &r, "in (0, 0.9]"));
        }
        if let Some(t) = self.monte_carlo.duration_s {
            if !(t.is_finite() && t > 0.0 && t <= MAX_DURATION_S) {
                return Err(StudyError::invalid("monte_carlo.duration_s", &t, "finite, in (0, 3600], or null (the whole path)"));
            }
        }
        self.monte_carlo.scenario_names()?;
        self.aqb.validate()?;
        self.ramp.validate()?;
        if let Some(x) = self.overrides.intensity {
            if !(x.is_finite() && (0.0..=MAX_INTENSITY).contains(&x)) {
                return Err(StudyError::invalid("overrides.intensity", &x, "finite, in [0, 100]"));
            }
        }
        if let Some(p) = &self.overrides.perturbation {
            p.validate().map_err(|source| StudyError::Override { field: "overrides.perturbation".into(), source })?;
        }
        self.controller_kinds()?;
        Ok(())
    }

    /// A base scenario of the `euroc`, `sweep` or `monte_carlo` parts with the path override.
    fn user_scenario(&self, field: &str, name: &str) -> Result<Scenario, StudyError> {
        let mut s = load_scenario(field, name)?;
        if let Some(p) = &self.overrides.path_file {
            s.path = PathSpec::File { path: p.clone(), format: None };
            s.duration_s = None;
        }
        Ok(s)
    }

    /// Expand into jobs (every part but the adaptive ramp, which [`ramp::fly_ramp`] flies),
    /// deterministically: parts in [`Part::ALL`] order, then scenario (or
    /// intensity, or draw), then controller, then seed. Ids:
    ///
    /// - `euroc/<scenario>/<controller>/s<i>`
    /// - `sweep/<scenario>/x<intensity>/<controller>/s<i>`
    /// - `monte_carlo/<scenario>/d<draw>/<controller>`
    /// - `urban_canyon/<scenario>/<controller>/s<i>`, `step/<scenario>/<controller>/s<i>`
    /// - `aqb/<scenario>/d<draw>/<controller>`
    ///
    /// # Errors
    /// An invalid value, an unloadable scenario, an override that makes a scenario invalid,
    /// or more than [`MAX_JOBS`] jobs.
    pub fn plan(&self) -> Result<Vec<FlightJob>, StudyError> {
        self.validate()?;
        let kinds = self.controller_kinds()?;
        let mut jobs = Vec::new();
        let count: u64 = kinds.len() as u64
            * (self.euroc.scenarios.len() as u64 * self.euroc.seeds
                + self.sweep.intensities.len() as u64 * self.sweep.seeds
                + self.monte_carlo.flights
                + self.urban_canyon.seeds
                + self.step.seeds
                + self.aqb.flights)
            + self.ramp.max_flights(kinds.len());
        if count > MAX_JOBS as u64 {
            return Err(StudyError::invalid("<spec>", &format!("{count} jobs"), "at most 200000 jobs (MAX_JOBS)"));
        }
        let push = |jobs: &mut Vec<FlightJob>, job: FlightJob| -> Result<(), StudyError> {
            job.scenario.validate().map_err(|source| StudyError::Override { field: format!("{} (job {})", "overrides", job.id), source })?;
            jobs.push(job);
            Ok(())
        };
        let trace_index = self.trace_seed_index;
        // euroc
        let last_euroc = self.euroc.scenarios.len().saturating_sub(1);
        for (si, name) in self.euroc.scenarios.iter().enumerate() {
            let mut s = self.user_scenario(&format!("euroc.scenarios[{si}]"), name)?;
            if let Some(x) = self.overrides.intensity {
                s.disturbance.intensity_scale *= x;
            }
            if let Some(p) = self.overrides.perturbation {
                s.perturbation = p;
            }
            for k in &kinds {
                for i in 0..self.euroc.seeds {
                    push(&mut jobs, FlightJob {
                        id: format!("euroc/{}/{}/s{i}", s.name, k.name()),
                        part: Part::Euroc,
                        controller: k.name().into(),
                        seed: s.seed.wrapping_add(i),
                        scenario: s.clone(),
                        intensity: None,
                        perturbation: None,
                        draw: None,
                        aqb: None,
                        calm_twin: true,
                        trace: si == last_euroc && i == trace_index,
                    })?;
                }
            }
        }
        // sweep
        if self.sweep.seeds > 0 && !self.sweep.intensities.is_empty() {
            let mut base = self.user_scenario("sweep.scenario", &self.sweep.scenario)?;
            if let Some(p) = self.overrides.perturbation {
                base.perturbation = p;
            }
            for &x in &self.sweep.intensities {
                let mut s = base.clone();
                s.disturbance.intensity_scale = base.disturbance.intensity_scale * x;
                for k in &kinds {
                    for i in 0..self.sweep.seeds {
                        push(&mut jobs, FlightJob {
                            id: format!("sweep/{}/x{x}/{}/s{i}", s.name, k.name()),
                            part: Part::Sweep,
                            controller: k.name().into(),
                            seed: s.seed.wrapping_add(i),
                            scenario: s.clone(),
                            intensity: Some(x),
                            perturbation: None,
                            draw: None,
                            aqb: None,
                            calm_twin: false,
                            trace: false,
                        })?;
                    }
                }
            }
        }
        // monte carlo: draw d flies scenario d mod n
        if self.monte_carlo.flights > 0 {
            let names = self.monte_carlo.scenario_names()?;
            let field = |i: usize| if self.monte_carlo.scenario.is_some() { "monte_carlo.scenario".to_string() } else { format!("monte_carlo.scenarios[{i}]") };
            let mut bases = Vec::with_capacity(names.len());
            for (i, name) in names.iter().enumerate() {
                let mut base = self.user_scenario(&field(i), name)?;
                if self.monte_carlo.duration_s.is_some() {
                    base.duration_s = self.monte_carlo.duration_s;
                }
                if let Some(x) = self.overrides.intensity {
                    base.disturbance.intensity_scale *= x;
                }
                bases.push(base);
            }
            for d in 0..self.monte_carlo.flights {
                let base = &bases[MonteCarloSpec::scenario_index(d, bases.len())];
                let factors = monte_carlo_factors(self.monte_carlo.seed, d, self.monte_carlo.range);
                let mut s = base.clone();
                s.perturbation = factors;
                for k in &kinds {
                    push(&mut jobs, FlightJob {
                        id: format!("monte_carlo/{}/d{d}/{}", s.name, k.name()),
                        part: Part::MonteCarlo,
                        controller: k.name().into(),
                        seed: base.seed.wrapping_add(d),
                        scenario: s.clone(),
                        intensity: None,
                        perturbation: Some(factors),
                        draw: Some(d),
                        aqb: None,
                        calm_twin: self.monte_carlo.calm_twin,
                        trace: false,
                    })?;
                }
            }
        }
        // urban canyon, step
        for (part, spec, field) in
            [(Part::UrbanCanyon, &self.urban_canyon, "urban_canyon.scenario"), (Part::Step, &self.step, "step.scenario")]
        {
            if spec.seeds == 0 {
                continue;
            }
            let s = load_scenario(field, &spec.scenario)?;
            for k in &kinds {
                for i in 0..spec.seeds {
                    push(&mut jobs, FlightJob {
                        id: format!("{}/{}/{}/s{i}", part.name(), s.name, k.name()),
                        part,
                        controller: k.name().into(),
                        seed: s.seed.wrapping_add(i),
                        scenario: s.clone(),
                        intensity: None,
                        perturbation: None,
                        draw: None,
                        aqb: None,
                        calm_twin: false,
                        trace: part == Part::Step && i == trace_index,
                    })?;
                }
            }
        }
        // AQB: draw d is flown by every controller
        if self.aqb.flights > 0 {
            let base = load_scenario("aqb.scenario", &self.aqb.scenario)?;
            for d in 0..self.aqb.flights {
                let draw = AqbDraw::draw(&self.aqb, d);
                let s = draw.apply(&base);
                for k in &kinds {
                    push(&mut jobs, FlightJob {
                        id: format!("aqb/{}/d{d}/{}", s.name, k.name()),
                        part: Part::Aqb,
                        controller: k.name().into(),
                        seed: base.seed.wrapping_add(d),
                        scenario: s.clone(),
                        intensity: None,
                        perturbation: Some(s.perturbation),
                        draw: Some(d),
                        aqb: Some(draw),
                        calm_twin: false,
                        trace: false,
                    })?;
                }
            }
        }
        Ok(jobs)
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_parts;
