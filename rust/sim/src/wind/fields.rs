//! Spatial wind fields: constant wind, shear, Rankine vortex and thermal columns (the urban
//! canyon is in [`super::canyon`]).
//!
//! **Shear** (mean wind `U_ref` at height `h_ref` above `ground_z_m`, `h = max(z - ground, 0)`):
//! power law `U(h) = U_ref (h / h_ref)^alpha`, or linear `U(h) = U_ref max(0, 1 + k (h - h_ref))`.
//!
//! **Rankine vortex** (vertical axis through `c(t) = c0 + drift t + wander (cos, sin)(2 pi t / T_w)`,
//! core radius `R`, peak tangential speed `V` at `r = R`, `V > 0` counter-clockwise from above):
//! `v_theta(r) = V r / R` for `r < R`, `V R / r` outside; plus an optional core updraft
//! `w = W exp(-(r/R)^2)`.
//!
//! **Thermal column** (centre `c(t) = c0 + drift t`, radius `R`, peak updraft `W`):
//! `w(r, t) = W (1 + a sin(2 pi t / T + phi)) (1 - (r/R)^2) exp(-(r/R)^2)`: an updraft core
//! with a sinking ring beyond `r = R` whose net vertical flux is zero; `a` is the pulsation
//! fraction and the phase `phi` is drawn uniformly from the component's stream at reset.
//!
use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{finite, finite_all, non_negative, positive, SimError};

/// A uniform, steady wind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantWind {
    /// wind velocity (world frame), m/s
    pub velocity_mps: [f64; 3],
}

/// How the mean wind grows with height.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ShearProfile {
    /// `U(h) = U_ref (h / h_ref)^exponent`
    PowerLaw {
        /// Hellmann exponent, dimensionless (about 1/7 over open ground, 0.3-0.4 in cities)
        exponent: f64,
    },
    /// `U(h) = U_ref max(0, 1 + slope (h - h_ref))`
    Linear {
        /// fractional change of the wind speed per metre of height, 1/m
        slope_per_m: f64,
    },
}

/// Mean wind with vertical shear.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearWind {
    /// horizontal wind velocity `(x, y)` at the reference height, m/s
    pub velocity_mps: [f64; 2],
    /// reference height above `ground_z_m`, m
    pub reference_height_m: f64,
    /// world z of the ground, m
    #[serde(default)]
    pub ground_z_m: f64,
    /// height profile
    pub profile: ShearProfile,
}

impl ShearWind {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        finite_all("velocity_mps", &self.velocity_mps)?;
        positive("reference_height_m", self.reference_height_m)?;
        finite("ground_z_m", self.ground_z_m)?;
        match self.profile {
            ShearProfile::PowerLaw { exponent } => non_negative("profile.power_law.exponent", exponent),
            ShearProfile::Linear { slope_per_m } => finite("profile.linear.slope_per_m", slope_per_m),
        }
    }

    /// Wind at position `p` (m), m/s.
    #[must_use]
    pub fn sample(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let h = (p.z - self.ground_z_m).max(0.0);
        let f = match self.profile {
            ShearProfile::PowerLaw { exponent } => (h / self.reference_height_m).powf(exponent),
            ShearProfile::Linear { slope_per_m } => (1.0 + slope_per_m * (h - self.reference_height_m)).max(0.0),
        };
        Vector3::new(self.velocity_mps[0] * f, self.velocity_mps[1] * f, 0.0)
    }
}

/// A Rankine vortex with a vertical axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VortexConfig {
    /// axis position `(x, y)` at t = 0, m
    pub center_m: [f64; 2],
    /// core radius `R`, m
    pub core_radius_m: f64,
    /// tangential speed at `r = R`, m/s (positive: counter-clockwise seen from above)
    pub max_speed_mps: f64,
    /// constant drift of the axis, m/s
    #[serde(default)]
    pub drift_mps: [f64; 2],
    /// radius of the axis' circular wander, m
    #[serde(default)]
    pub wander_radius_m: f64,
    /// period of the wander, s
    #[serde(default = "default_wander_period")]
    pub wander_period_s: f64,
    /// vertical speed on the axis, m/s
    #[serde(default)]
    pub core_updraft_mps: f64,
}

fn default_wander_period() -> f64 {
    20.0
}

impl VortexConfig {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        finite_all("center_m", &self.center_m)?;
        positive("core_radius_m", self.core_radius_m)?;
        finite("max_speed_mps", self.max_speed_mps)?;
        finite_all("drift_mps", &self.drift_mps)?;
        non_negative("wander_radius_m", self.wander_radius_m)?;
        positive("wander_period_s", self.wander_period_s)?;
        finite("core_updraft_mps", self.core_updraft_mps)
    }

    /// Axis position at time `t` (s), m.
    #[must_use]
    pub fn center(&self, t: f64) -> Vector2<f64> {
        let phase = std::f64::consts::TAU * t / self.wander_period_s;
        Vector2::from(self.center_m)
            + Vector2::from(self.drift_mps) * t
            + Vector2::new(phase.cos(), phase.sin()) * self.wander_radius_m
    }

    /// Vortex wind at time `t` (s) and position `p` (m), m/s.
    #[must_use]
    pub fn sample(&self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        let c = self.center(t);
        let dx = p.x - c.x;
        let dy = p.y - c.y;
        let r = dx.hypot(dy);
        let big_r = self.core_radius_m;
        let w = self.core_updraft_mps * (-(r * r) / (big_r * big_r)).exp();
        if r < 1e-12 {
            return Vector3::new(0.0, 0.0, w);
        }
        let vt = if r < big_r { self.max_speed_mps * r / big_r } else { self.max_speed_mps * big_r / r };
        Vector3::new(-dy / r * vt, dx / r * vt, w)
    }
}

/// One thermal updraft column.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalColumn {
    /// column axis `(x, y)` at t = 0, m
    pub center_m: [f64; 2],
    /// core radius `R`, m
    pub radius_m: f64,
    /// peak updraft on the axis, m/s
    pub updraft_mps: f64,
    /// pulsation fraction `a` in `[0, 1]`, dimensionless
    #[serde(default)]
    pub pulsation: f64,
    /// pulsation period, s
    #[serde(default = "default_thermal_period")]
    pub period_s: f64,
    /// drift of the column, m/s
    #[serde(default)]
    pub drift_mps: [f64; 2],
}

fn default_thermal_period() -> f64 {
    8.0
}

/// Thermal convection columns.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalConfig {
    /// the columns
    pub columns: Vec<ThermalColumn>,
}

impl ThermalConfig {
    /// Checks every column.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field (e.g. `columns[1].radius_m`).
    pub fn validate(&self) -> Result<(), SimError> {
        for (k, c) in self.columns.iter().enumerate() {
            let at = |n: &str| format!("columns[{k}].{n}");
            finite_all(&at("center_m"), &c.center_m)?;
            positive(&at("radius_m"), c.radius_m)?;
            finite(&at("updraft_mps"), c.updraft_mps)?;
            if !(c.pulsation.is_finite() && (0.0..=1.0).contains(&c.pulsation)) {
                return Err(SimError::invalid(at("pulsation"), c.pulsation, "in [0, 1]"));
            }
            positive(&at("period_s"), c.period_s)?;
            finite_all(&at("drift_mps"), &c.drift_mps)?;
        }
        Ok(())
    }
}

/// Runtime thermals: the columns plus their random pulsation phases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Thermals {
    config: ThermalConfig,
    phases: Vec<f64>,
}

impl Thermals {
    /// Thermals for `config`, phases drawn uniformly in `[0, 2 pi)` from `rng`.
    ///
    /// # Errors
    /// As [`ThermalConfig::validate`].
    pub fn new(config: ThermalConfig, mut rng: ChaCha8Rng) -> Result<Self, SimError> {
        config.validate()?;
        let phases = config
            .columns
            .iter()
            .map(|_| std::f64::consts::TAU * rng.random::<f64>())
            .collect();
        Ok(Self { config, phases })
    }

    /// Vertical wind at time `t` (s) and position `p` (m), m/s.
    #[must_use]
    pub fn sample(&self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        let mut w = 0.0;
        for (c, phase) in self.config.columns.iter().zip(&self.phases) {
            let dx = p.x - (c.center_m[0] + c.drift_mps[0] * t);
            let dy = p.y - (c.center_m[1] + c.drift_mps[1] * t);
            let q = (dx * dx + dy * dy) / (c.radius_m * c.radius_m);
            let pulse = 1.0 + c.pulsation * (std::f64::consts::TAU * t / c.period_s + phase).sin();
            w += c.updraft_mps * pulse * (1.0 - q) * (-q).exp();
        }
        Vector3::new(0.0, 0.0, w)
    }
}
