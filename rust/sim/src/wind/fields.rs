//! Spatial wind fields: constant wind, shear, Rankine vortex, thermal columns and the
//! channelled urban-canyon wind with building wakes.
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
//! **Urban canyon** (street axis through `origin` along unit `d`, lateral unit `n = (-d_y, d_x)`,
//! along/lateral coordinates `(a, y)`, height `h` above ground, walls at `|y| = W`, rooftops
//! at `H`): below the rooftops the wind is channelled along the street,
//! `u = U (h/H)^alpha max(0, 1 - (|y|/W)^4)`, above them `u = U`. Each building wake (an
//! obstacle of width `D` at `(a_k, y_k)`) acts for `s = a - a_k > 0` with envelope
//! `g = exp(-s/L_k) exp(-((y - y_k)/b)^2)`, `b = D/2 + 0.1 s`: it multiplies `u` by
//! `1 - delta g` (velocity deficit) and adds a lateral Karman-street oscillation
//! `A g sin(2 pi f (t - s/U))` along `n`, shedding frequency `f = St U / D`.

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

/// A building wake in the canyon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wake {
    /// along-street position of the obstacle, m
    pub along_m: f64,
    /// lateral position of the obstacle, m
    pub lateral_m: f64,
    /// obstacle width `D`, m
    pub diameter_m: f64,
    /// velocity deficit `delta` at the obstacle, dimensionless in `[0, 1]`
    pub deficit: f64,
    /// Strouhal number `St`, dimensionless (about 0.2 for bluff bodies)
    #[serde(default = "default_strouhal")]
    pub strouhal: f64,
    /// amplitude `A` of the lateral oscillation, m/s
    pub lateral_amplitude_mps: f64,
    /// e-folding decay length `L_k` of the wake, m
    pub decay_length_m: f64,
}

fn default_strouhal() -> f64 {
    0.2
}

/// Channelled wind in a street canyon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanyonConfig {
    /// a point on the street centreline `(x, y)`, m
    pub origin_m: [f64; 2],
    /// street direction (the wind blows along it; normalised internally), dimensionless
    pub direction: [f64; 2],
    /// distance from the centreline to each wall `W`, m
    pub half_width_m: f64,
    /// rooftop height `H` above the ground, m
    pub building_height_m: f64,
    /// world z of the ground, m
    #[serde(default)]
    pub ground_z_m: f64,
    /// channelled wind speed at rooftop height `U`, m/s
    pub speed_mps: f64,
    /// height exponent `alpha`, dimensionless
    #[serde(default = "default_canyon_exponent")]
    pub height_exponent: f64,
    /// building wakes
    #[serde(default)]
    pub wakes: Vec<Wake>,
}

fn default_canyon_exponent() -> f64 {
    0.3
}

impl CanyonConfig {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        finite_all("origin_m", &self.origin_m)?;
        finite_all("direction", &self.direction)?;
        if Vector2::from(self.direction).norm() < 1e-9 {
            return Err(SimError::invalid("direction[0]", self.direction[0], "part of a non-zero direction vector"));
        }
        positive("half_width_m", self.half_width_m)?;
        positive("building_height_m", self.building_height_m)?;
        finite("ground_z_m", self.ground_z_m)?;
        non_negative("speed_mps", self.speed_mps)?;
        non_negative("height_exponent", self.height_exponent)?;
        for (k, w) in self.wakes.iter().enumerate() {
            let at = |n: &str| format!("wakes[{k}].{n}");
            finite(&at("along_m"), w.along_m)?;
            finite(&at("lateral_m"), w.lateral_m)?;
            positive(&at("diameter_m"), w.diameter_m)?;
            if !(w.deficit.is_finite() && (0.0..=1.0).contains(&w.deficit)) {
                return Err(SimError::invalid(at("deficit"), w.deficit, "in [0, 1]"));
            }
            positive(&at("strouhal"), w.strouhal)?;
            finite(&at("lateral_amplitude_mps"), w.lateral_amplitude_mps)?;
            positive(&at("decay_length_m"), w.decay_length_m)?;
        }
        Ok(())
    }

    /// Canyon wind at time `t` (s) and position `p` (m), m/s.
    #[must_use]
    pub fn sample(&self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        let d = Vector2::from(self.direction).normalize();
        let n = Vector2::new(-d.y, d.x);
        let rel = Vector2::new(p.x - self.origin_m[0], p.y - self.origin_m[1]);
        let a = rel.dot(&d);
        let y = rel.dot(&n);
        let h = p.z - self.ground_z_m;
        let big_h = self.building_height_m;
        let mut u = if h <= 0.0 {
            0.0
        } else if h < big_h {
            let q = (y.abs() / self.half_width_m).min(1.0);
            self.speed_mps * (h / big_h).powf(self.height_exponent) * (1.0 - q.powi(4))
        } else {
            self.speed_mps
        };
        let mut lateral = 0.0;
        if h > 0.0 && h < big_h {
            for w in &self.wakes {
                let s = a - w.along_m;
                if s <= 0.0 {
                    continue;
                }
                let b = 0.5 * w.diameter_m + 0.1 * s;
                let dy = (y - w.lateral_m) / b;
                let g = (-s / w.decay_length_m).exp() * (-dy * dy).exp();
                u *= 1.0 - w.deficit * g;
                let f = w.strouhal * self.speed_mps / w.diameter_m;
                let delay = if self.speed_mps > 0.0 { s / self.speed_mps } else { 0.0 };
                lateral += w.lateral_amplitude_mps * g * (std::f64::consts::TAU * f * (t - delay)).sin();
            }
        }
        let v = d * u + n * lateral;
        Vector3::new(v.x, v.y, 0.0)
    }
}
