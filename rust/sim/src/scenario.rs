//! Scenarios: a path, a disturbance environment, sensor noise, faults and a parameter
//! perturbation, read from JSON (serde, unknown fields rejected).
//!
//! ```json
//! {
//!   "name": "V2_03_difficult",
//!   "description": "...",
//!   "path": {"kind": "euroc", "sequence": "V2_03_difficult"},
//!   "disturbance": {"preset": "thermal_convection", "intensity_scale": 1.0,
//!                   "components": [{"constant": {"velocity_mps": [0.5, 0, 0]}}]},
//!   "sensors": {"position_std_m": 0.005},
//!   "faults": {"motors": [{"motor": 2, "efficiency": 0.8, "start_s": 10}]},
//!   "perturbation": {"mass_scale": 1.25},
//!   "geofence": {"min": [-5, -5, 0], "max": [5, 5, 4]},
//!   "seed": 7,
//!   "duration_s": 60
//! }
//! ```
//!
//! The disturbance is the preset's components (none without a preset) followed by the extra
//! `components`, all scaled by `intensity_scale`; without a preset, `components` is a full
//! custom configuration. Built-in scenarios are the files in `scenarios/` at the repository
//! root, embedded in the binary. A parse error names the source, the line and column and
//! the dotted path of the field at the error position (reconstructed from the text, since
//! `serde_json` reports positions only); a validation error names the field. `duration_s`
//! and every synthetic path are bounded by [`MAX_DURATION_S`] (as flown), and
//! [`Scenario::from_file`] reads at most [`MAX_SCENARIO_FILE_BYTES`] and resolves a relative
//! trajectory `path` against the scenario file's folder (see [`crate::limits`]).

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{ScenarioError, SimError};
use crate::limits::{read_text_bounded, BoundedReadError, MAX_DURATION_S, MAX_SCENARIO_FILE_BYTES};
use crate::faults::FaultConfig;
use crate::params::{Perturbation, QuadParams};
use crate::path::{PathError, PathOptions, PathSpec};
use crate::plant::PlantConfig;
use crate::sensors::SensorConfig;
use crate::wind::{DisturbanceComponent, DisturbanceConfig};
use crate::world::WorldConfig;

/// Which disturbances a scenario uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// preset name ([`crate::wind::PRESET_NAMES`]); `None` = start from no disturbance
    pub preset: Option<String>,
    /// factor on all disturbance velocities and torques, dimensionless
    pub intensity_scale: f64,
    /// components added after the preset's
    pub components: Vec<DisturbanceComponent>,
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        Self { preset: None, intensity_scale: 1.0, components: Vec::new() }
    }
}

impl DisturbanceSpec {
    /// The resolved configuration.
    ///
    /// # Errors
    /// [`SimError::UnknownPreset`], or [`SimError::InvalidParameter`] naming the field.
    pub fn resolve(&self) -> Result<DisturbanceConfig, SimError> {
        let mut config = match &self.preset {
            Some(name) => DisturbanceConfig::preset(name)?,
            None => DisturbanceConfig::default(),
        };
        config.components.extend(self.components.iter().cloned());
        config.scale = self.intensity_scale;
        config.validate().map_err(|e| match e {
            SimError::InvalidParameter { ref field, .. } if field == "scale" => {
                SimError::invalid("intensity_scale", self.intensity_scale, "finite and >= 0")
            }
            other => other,
        })?;
        Ok(config)
    }
}

/// An axis-aligned box the vehicle must stay inside (a state constraint for the MPC and a
/// failure criterion), world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geofence {
    /// lower corner, m
    pub min: [f64; 3],
    /// upper corner, m
    pub max: [f64; 3],
}

impl Geofence {
    /// Checks the corners are finite and `min < max` per axis.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] on the first bad `max[i]` (or `min[i]`).
    pub fn validate(&self) -> Result<(), SimError> {
        for i in 0..3 {
            crate::error::finite(&format!("min[{i}]"), self.min[i])?;
            if !(self.max[i].is_finite() && self.max[i] > self.min[i]) {
                return Err(SimError::invalid(format!("max[{i}]"), self.max[i], "finite and > min"));
            }
        }
        Ok(())
    }

    /// Whether `p` (m) is inside (boundary included).
    #[must_use]
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// short identifier
    pub name: String,
    /// one or two sentences for humans
    #[serde(default)]
    pub description: String,
    /// reference path
    pub path: PathSpec,
    /// how recorded paths are turned into references
    #[serde(default)]
    pub path_options: PathOptions,
    /// disturbances
    #[serde(default)]
    pub disturbance: DisturbanceSpec,
    /// measurement noise
    #[serde(default)]
    pub sensors: SensorConfig,
    /// actuator faults
    #[serde(default)]
    pub faults: FaultConfig,
    /// parameter perturbation applied to the nominal parameters
    #[serde(default)]
    pub perturbation: Perturbation,
    /// integration settings
    #[serde(default)]
    pub plant: PlantConfig,
    /// box the vehicle must stay in, m
    #[serde(default)]
    pub geofence: Option<Geofence>,
    /// default master seed
    #[serde(default)]
    pub seed: u64,
    /// run length, s (`None`: the path's duration)
    #[serde(default)]
    pub duration_s: Option<f64>,
}

/// Names and texts of the built-in scenarios.
const BUILTINS: &[(&str, &str)] = &[
    ("MH_01_easy", include_str!("../../../scenarios/MH_01_easy.json")),
    ("V1_01_easy", include_str!("../../../scenarios/V1_01_easy.json")),
    ("V1_02_medium", include_str!("../../../scenarios/V1_02_medium.json")),
    ("V2_02_medium", include_str!("../../../scenarios/V2_02_medium.json")),
    ("V2_03_difficult", include_str!("../../../scenarios/V2_03_difficult.json")),
    ("urban_canyon", include_str!("../../../scenarios/urban_canyon.json")),
    ("urban_canyon_v1", include_str!("../../../scenarios/urban_canyon_v1.json")),
    ("hover", include_str!("../../../scenarios/hover.json")),
    ("step", include_str!("../../../scenarios/step.json")),
    ("aqb_circle", include_str!("../../../scenarios/aqb_circle.json")),
];

const BUILTIN_NAMES: &[&str] = &[
    "MH_01_easy",
    "V1_01_easy",
    "V1_02_medium",
    "V2_02_medium",
    "V2_03_difficult",
    "urban_canyon",
    "urban_canyon_v1",
    "hover",
    "step",
    "aqb_circle",
];

impl Scenario {
    /// Names of the built-in scenarios.
    #[must_use]
    pub fn builtin_names() -> &'static [&'static str] {
        BUILTIN_NAMES
    }

    /// A built-in scenario by name.
    ///
    /// # Errors
    /// [`ScenarioError::UnknownBuiltin`] listing the valid names.
    pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
        let (_, text) = BUILTINS.iter().find(|(n, _)| *n == name).ok_or_else(|| ScenarioError::UnknownBuiltin {
            name: name.to_owned(),
            valid: BUILTIN_NAMES.join(", "),
        })?;
        Self::from_json_str(text, &format!("scenarios/{name}.json"))
    }

    /// Parse and validate a scenario; `source_name` (e.g. the file name) labels errors.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] (malformed JSON, unknown field, wrong type, missing field)
    /// or [`ScenarioError::Invalid`] (a value out of range), each naming the field.
    pub fn from_json_str(text: &str, source_name: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = serde_json::from_str(text).map_err(|e| {
            let (line, column) = (e.line(), e.column());
            ScenarioError::Parse {
                source_name: source_name.to_owned(),
                field: json_path_at(text, line, column),
                line,
                column,
                message: e.to_string(),
            }
        })?;
        scenario
            .validate()
            .map_err(|source| ScenarioError::Invalid { source_name: source_name.to_owned(), source })?;
        Ok(scenario)
    }

    /// Read, parse and validate a scenario file (at most [`MAX_SCENARIO_FILE_BYTES`]).
    ///
    /// A relative trajectory `path` (`"kind": "file"`) is resolved against the folder of the
    /// scenario file, not the current directory, so a scenario and its trajectory can be
    /// moved together.
    ///
    /// # Errors
    /// [`ScenarioError::Io`] if unreadable, [`ScenarioError::TooLarge`], else as
    /// [`Scenario::from_json_str`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let text = read_text_bounded(path, MAX_SCENARIO_FILE_BYTES).map_err(|e| match e {
            BoundedReadError::Io(e) => ScenarioError::Io { path: name.clone(), message: e.to_string() },
            BoundedReadError::NotUtf8(e) => ScenarioError::Io { path: name.clone(), message: e.to_string() },
            BoundedReadError::TooLarge(limit_bytes) => ScenarioError::TooLarge { path: name.clone(), limit_bytes },
        })?;
        let mut scenario = Self::from_json_str(&text, &name)?;
        if let PathSpec::File { path: file, .. } = &mut scenario.path {
            let relative = Path::new(file.as_str());
            if relative.is_relative() {
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    *file = dir.join(relative).display().to_string();
                }
            }
        }
        Ok(scenario)
    }

    /// Checks every part; the error names the field (e.g. `sensors.position_std_m`).
    ///
    /// # Errors
    /// [`SimError`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.disturbance.resolve().map_err(|e| e.within("disturbance"))?;
        self.sensors.validate().map_err(|e| e.within("sensors"))?;
        self.faults.validate().map_err(|e| e.within("faults"))?;
        self.perturbation.validate().map_err(|e| e.within("perturbation"))?;
        self.params(&QuadParams::default()).validate().map_err(|e| e.within("perturbation (perturbed parameters)"))?;
        self.plant.validate(&self.params(&QuadParams::default())).map_err(|e| e.within("plant"))?;
        if let Some(g) = &self.geofence {
            g.validate().map_err(|e| e.within("geofence"))?;
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
                return Err(SimError::invalid("duration_s", d, "finite, > 0 and at most 3600 s (MAX_DURATION_S)"));
            }
        }
        self.path.validate(&self.path_options).map_err(|e| match e {
            PathError::InvalidOption { field, value, reason } => {
                SimError::invalid(format!("path_options.{field}"), value, requirement(reason))
            }
            PathError::InvalidSpec { field, value, reason, .. } => {
                SimError::invalid(format!("path.{field}"), value, requirement(reason))
            }
            // `validate` reads no file and returns only the two variants above
            other => SimError::invalid(format!("path ({other})"), f64::NAN, "valid"),
        })

    }

    /// `nominal` with this scenario's perturbation applied.
    #[must_use]
    pub fn params(&self, nominal: &QuadParams) -> QuadParams {
        nominal.perturbed(&self.perturbation)
    }

    /// The resolved disturbance configuration.
    ///
    /// # Errors
    /// As [`DisturbanceSpec::resolve`].
    pub fn disturbance_config(&self) -> Result<DisturbanceConfig, SimError> {
        self.disturbance.resolve()
    }

    /// The world configuration of this scenario (feed to [`crate::World::new`] with
    /// [`Scenario::params`] and [`Scenario::seed`]).
    ///
    /// # Errors
    /// As [`DisturbanceSpec::resolve`] (field prefixed `disturbance.`).
    pub fn world_config(&self) -> Result<WorldConfig, SimError> {
        Ok(WorldConfig {
            plant: self.plant,
            disturbance: self.disturbance.resolve().map_err(|e| e.within("disturbance"))?,
            sensors: self.sensors,
            faults: self.faults.clone(),
        })
    }

    /// Pretty JSON text of this scenario.
    ///
    /// # Errors
    /// Never for these types in practice; `serde_json`'s error is passed through.
    pub fn to_json_string(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

/// A path error's `reason` ("must be ...") as a [`SimError`] requirement (which its message
/// prefixes with "must be").
fn requirement(reason: &'static str) -> &'static str {
    reason.strip_prefix("must be ").unwrap_or(reason)
}

/// One level of the JSON nesting while scanning.
enum Frame {
    Object { key: Option<String>, expecting_key: bool },
    Array { index: usize },
}

/// Dotted path (`disturbance.components[1].dryden.sigma_mps`) of the innermost field
/// enclosing 1-based `line`, `column` in `text`; `<root>` outside every field.
fn json_path_at(text: &str, line: usize, column: usize) -> String {
    let mut offset = 0usize;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            offset += column.min(l.len());
            break;
        }
        offset += l.len();
    }
    let bytes = text.as_bytes();
    let end = offset.min(bytes.len());
    let mut stack: Vec<Frame> = Vec::new();
    let mut i = 0;
    while i < end {
        match bytes[i] {
            b'"' => {
                let start = i + 1;
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    if bytes[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                let s = text.get(start..i.min(bytes.len())).unwrap_or("").to_owned();
                if let Some(Frame::Object { key, expecting_key }) = stack.last_mut() {
                    if *expecting_key {
                        *key = Some(s);
                        *expecting_key = false;
                    }
                }
            }
            b'{' => stack.push(Frame::Object { key: None, expecting_key: true }),
            b'[' => stack.push(Frame::Array { index: 0 }),
            b'}' | b']' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some(Frame::Object { key, expecting_key }) => {
                    *key = None;
                    *expecting_key = true;
                }
                Some(Frame::Array { index }) => *index += 1,
                None => {}
            },
            _ => {}
        }
        i += 1;
    }
    let mut path = String::new();
    for frame in &stack {
        match frame {
            Frame::Object { key: Some(k), .. } => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
            }
            Frame::Object { key: None, .. } => {}
            Frame::Array { index } => {
                path.push('[');
                path.push_str(&index.to_string());
                path.push(']');
            }
        }
    }
    if path.is_empty() {
        "<root>".to_owned()
    } else {
        path
    }
}
