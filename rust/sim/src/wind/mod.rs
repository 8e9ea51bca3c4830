//! Wind and disturbance torques: configuration, presets and the runtime sampler.
//!
//! A [`DisturbanceConfig`] is a list of components whose outputs add up, times a global
//! `scale`:
//!
//! ```text
//! v_wind(t, p) = scale * sum_k v_k(t, p)      (m/s, world frame)
//! tau_d(t)     = scale * sum_k tau_k(t)       (N m, body frame)
//! ```
//!
//! The wind enters the plant as the aerodynamic force `k_d (v_wind - v)` ([`crate::plant`]);
//! `tau_d` is added to the rotor torques. Component models and their equations:
//! [`fields`] (constant, shear, Rankine vortex, thermals), [`canyon`] (urban canyon), [`dryden`]
//! (Dryden turbulence, torque noise), [`gust`] (1-cosine gusts, door/window drafts, fans).
//!
//! [`Disturbances::sample`] is called exactly once per physics step: the stochastic
//! components advance by one `dt` at every call. Component `i` draws from its own random
//! stream ([`crate::rng::disturbance_stream`]). `sample` allocates nothing.
//!
//! Presets ([`DisturbanceConfig::preset`], names in [`PRESET_NAMES`]) map the paper's
//! Table 5 disturbance characters to components; see `docs/MODEL.md` for their values.

pub mod canyon;
pub mod dryden;
pub mod fields;
pub mod gust;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{positive, SimError};
use crate::rng;

pub use dryden::{Dryden, DrydenConfig, TorqueNoise, TorqueNoiseConfig};
pub use canyon::{Canyon, CanyonConfig, CanyonScaling, CanyonVortex, SideStreet, Wake};
pub use fields::{ConstantWind, ShearProfile, ShearWind, ThermalColumn, ThermalConfig, Thermals, VortexConfig};
pub use gust::{DraftConfig, DraftFront, Fan, FanConfig, GustConfig, Gusts, RandomGusts, ScheduledGust};

/// What the disturbances do at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WindSample {
    /// wind velocity (world frame), m/s
    pub velocity: Vector3<f64>,
    /// disturbance torque (body frame), N m
    pub torque: Vector3<f64>,
}

/// One disturbance component (JSON: externally tagged, e.g. `{"dryden": {...}}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceComponent {
    /// uniform steady wind
    Constant(ConstantWind),
    /// mean wind growing with height
    Shear(ShearWind),
    /// Dryden turbulence
    Dryden(DrydenConfig),
    /// 1-cosine gusts (scheduled and/or random)
    Gusts(GustConfig),
    /// Rankine vortex
    Vortex(VortexConfig),
    /// thermal updraft columns
    Thermals(ThermalConfig),
    /// door/window draft fronts
    DraftFronts(DraftConfig),
    /// intermittent fan jet
    Fan(FanConfig),
    /// channelled street-canyon wind with building wakes
    Canyon(CanyonConfig),
    /// Gauss-Markov disturbance torque
    TorqueNoise(TorqueNoiseConfig),
}

impl DisturbanceComponent {
    /// The JSON tag of this component, e.g. `"dryden"`.
    #[must_use]
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Constant(_) => "constant",
            Self::Shear(_) => "shear",
            Self::Dryden(_) => "dryden",
            Self::Gusts(_) => "gusts",
            Self::Vortex(_) => "vortex",
            Self::Thermals(_) => "thermals",
            Self::DraftFronts(_) => "draft_fronts",
            Self::Fan(_) => "fan",
            Self::Canyon(_) => "canyon",
            Self::TorqueNoise(_) => "torque_noise",
        }
    }

    /// Checks the component's fields.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        match self {
            Self::Constant(c) => crate::error::finite_all("velocity_mps", &c.velocity_mps),
            Self::Shear(c) => c.validate(),
            Self::Dryden(c) => c.validate(),
            Self::Gusts(c) => c.validate(),
            Self::Vortex(c) => c.validate(),
            Self::Thermals(c) => c.validate(),
            Self::DraftFronts(c) => c.validate(),
            Self::Fan(c) => c.validate(),
            Self::Canyon(c) => c.validate(),
            Self::TorqueNoise(c) => c.validate(),
        }
    }
}

/// The disturbance environment of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceConfig {
    /// components, summed
    pub components: Vec<DisturbanceComponent>,
    /// factor on every component's velocity and torque, dimensionless
    pub scale: f64,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self { components: Vec::new(), scale: 1.0 }
    }
}

/// Names accepted by [`DisturbanceConfig::preset`].
pub const PRESET_NAMES: &[&str] = &[
    "calm",
    "ventilation",
    "fan_gusts",
    "confined_vortex",
    "door_drafts",
    "thermal_convection",
    "urban_canyon",
    "urban_canyon_v1",
];

/// Rooftop reference wind `U` of the `urban_canyon` preset (version 2, the calibration of
/// issue 20), m/s: the first rung of the ladder 8, 10, 12, ... m/s (2 m/s apart) at which
/// every baseline (`cascade-pid`, `mpc-pid`, `se3`) has the upper end of its Wilson 95 %
/// interval below 99 % over 200 seeds, the other controllers not flown (`docs/MODEL.md`,
/// "Urban canyon calibration", gives every rung: 12 m/s 200/200 for all three, 14 m/s
/// 199, 185, 200 of 200, 16 m/s 148, 56, 170 of 200).
pub const URBAN_CANYON_WIND_MPS: f64 = 16.0;

/// The `urban_canyon` preset's components at rooftop wind `u` (m/s): the calibration ladder
/// flies this at each rung (`cargo run -p quadgain-sim --example canyon_ladder`);
/// `urban_canyon_components(URBAN_CANYON_WIND_MPS)` is the preset.
#[must_use]
pub fn urban_canyon_components(u: f64) -> Vec<DisturbanceComponent> {
    presets::urban_canyon(u, presets::side_streets(), Some(presets::vortex()))
}

/// Rooftop reference wind of `urban_canyon_v1`, the canyon before issue 20, m/s.
pub const URBAN_CANYON_V1_WIND_MPS: f64 = 4.0;

impl DisturbanceConfig {
    /// Checks `scale >= 0` and every component; errors are prefixed `components[i].<kind>.`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.scale.is_finite() && self.scale >= 0.0) {
            return Err(SimError::invalid("scale", self.scale, "finite and >= 0"));
        }
        for (i, c) in self.components.iter().enumerate() {
            c.validate().map_err(|e| e.within(&format!("components[{i}].{}", c.kind())))?;
        }
        Ok(())
    }

    /// A named preset (see [`PRESET_NAMES`] and `docs/MODEL.md`).
    ///
    /// # Errors
    /// [`SimError::UnknownPreset`] listing the valid names.
    pub fn preset(name: &str) -> Result<Self, SimError> {
        let components = match name {
            "calm" => vec![],
            "ventilation" => presets::ventilation(),
            "fan_gusts" => presets::fan_gusts(),
            "confined_vortex" => presets::confined_vortex(),
            "door_drafts" => presets::door_drafts(),
            "thermal_convection" => presets::thermal_convection(),
            "urban_canyon" => urban_canyon_components(URBAN_CANYON_WIND_MPS),
            "urban_canyon_v1" => presets::urban_canyon(URBAN_CANYON_V1_WIND_MPS, vec![], None),
            _ => {
                return Err(SimError::UnknownPreset { name: name.to_owned(), valid: PRESET_NAMES.join(", ") });
            }
        };
        Ok(Self { components, scale: 1.0 })
    }
}

/// Runtime state of one component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Component {
    Constant(Vector3<f64>),
    Shear(ShearWind),
    Dryden(Box<Dryden>),
    Gusts(Box<Gusts>),
    Vortex(VortexConfig),
    Thermals(Thermals),
    DraftFronts(DraftConfig),
    Fan(Box<Fan>),
    Canyon(Box<Canyon>),
    TorqueNoise(Box<TorqueNoise>),
}

impl Component {
    fn new(config: &DisturbanceComponent, dt: f64, seed: u64, index: usize) -> Result<Self, SimError> {
        let rng = rng::disturbance_stream(seed, index);
        Ok(match config {
            DisturbanceComponent::Constant(c) => Self::Constant(Vector3::from(c.velocity_mps)),
            DisturbanceComponent::Shear(c) => Self::Shear(*c),
            DisturbanceComponent::Dryden(c) => Self::Dryden(Box::new(Dryden::new(*c, dt, rng)?)),
            DisturbanceComponent::Gusts(c) => Self::Gusts(Box::new(Gusts::new(c.clone(), rng)?)),
            DisturbanceComponent::Vortex(c) => Self::Vortex(*c),
            DisturbanceComponent::Thermals(c) => Self::Thermals(Thermals::new(c.clone(), rng)?),
            DisturbanceComponent::DraftFronts(c) => Self::DraftFronts(c.clone()),
            DisturbanceComponent::Fan(c) => Self::Fan(Box::new(Fan::new(*c, dt, rng)?)),
            DisturbanceComponent::Canyon(c) => Self::Canyon(Box::new(Canyon::new(c.clone(), rng)?)),
            DisturbanceComponent::TorqueNoise(c) => Self::TorqueNoise(Box::new(TorqueNoise::new(*c, dt, rng)?)),
        })
    }
}

/// Runtime disturbances: sampled once per physics step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Disturbances {
    config: DisturbanceConfig,
    dt: f64,
    components: Vec<Component>,
    last: WindSample,
}

impl Disturbances {
    /// Disturbances for `config` at physics step `dt` (s), streams from master `seed`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] if `config` or `dt` is invalid (names the field).
    pub fn new(config: DisturbanceConfig, dt: f64, seed: u64) -> Result<Self, SimError> {
        config.validate()?;
        positive("dt", dt)?;
        let components = Self::build(&config, dt, seed)?;
        Ok(Self { config, dt, components, last: WindSample::default() })
    }

    fn build(config: &DisturbanceConfig, dt: f64, seed: u64) -> Result<Vec<Component>, SimError> {
        config
            .components
            .iter()
            .enumerate()
            .map(|(i, c)| Component::new(c, dt, seed, i).map_err(|e| e.within(&format!("components[{i}].{}", c.kind()))))
            .collect()
    }

    /// Restart every stochastic process from master `seed` (fresh stationary draws).
    ///
    /// The configuration was validated by [`Disturbances::new`], so rebuilding the components
    /// cannot fail; were it ever to, the previous components are kept (no panic).
    pub fn reset(&mut self, seed: u64) {
        if let Ok(components) = Self::build(&self.config, self.dt, seed) {
            self.components = components;
        }
        self.last = WindSample::default();
    }

    /// Replace the random streams of every stochastic component at time `t` (s) by those of
    /// master `seed`, keeping their states (filters, active gusts, fan switch): the future
    /// draws change, the present does not. Deterministic fields (thermal phases, shear,
    /// vortices) are unaffected.
    pub fn reseed(&mut self, seed: u64, t: f64) {
        for (i, c) in self.components.iter_mut().enumerate() {
            let rng = rng::disturbance_stream(seed, i);
            match c {
                Component::Dryden(d) => d.reseed(rng),
                Component::TorqueNoise(n) => n.reseed(rng),
                Component::Gusts(g) => g.reseed(rng, t),
                Component::Fan(f) => f.reseed(rng, t),
                Component::Constant(_)
                | Component::Shear(_)
                | Component::Vortex(_)
                | Component::Thermals(_)
                | Component::DraftFronts(_)
                | Component::Canyon(_) => {}
            }
        }
    }

    /// Forget every scheduled disturbance event that has not begun before time `t` (s):
    /// scheduled 1-cosine gusts ([`Gusts::forget_scheduled_after`]) and door/window openings
    /// ([`DraftConfig::forget_openings_after`]). What is under way stays, and so do the
    /// stochastic processes (their futures are redrawn by [`Disturbances::reseed`]) and the
    /// deterministic fields (shear, vortex, thermal pulsation, canyon wakes: smooth functions of
    /// time and place whose present state determines their continuation).
    pub fn forget_scheduled_after(&mut self, t: f64) {
        for c in &mut self.components {
            match c {
                Component::Gusts(g) => g.forget_scheduled_after(t),
                Component::DraftFronts(d) => d.forget_openings_after(t),
                Component::Constant(_)
                | Component::Shear(_)
                | Component::Dryden(_)
                | Component::Vortex(_)
                | Component::Thermals(_)
                | Component::Fan(_)
                | Component::Canyon(_)
                | Component::TorqueNoise(_) => {}
            }
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &DisturbanceConfig {
        &self.config
    }

    /// Wind (world, m/s) and torque (body, N m) at time `t` (s) and vehicle position `p` (m).
    /// Advances the stochastic components by one `dt`: call once per physics step with
    /// non-decreasing `t`. `_velocity` (vehicle velocity, m/s) is accepted for airspeed-
    /// dependent models; the current components depend on time and position only.
    pub fn sample(&mut self, t: f64, p: &Vector3<f64>, _velocity: &Vector3<f64>) -> WindSample {
        let mut v = Vector3::zeros();
        let mut tau = Vector3::zeros();
        for c in &mut self.components {
            match c {
                Component::Constant(w) => v += *w,
                Component::Shear(s) => v += s.sample(p),
                Component::Dryden(d) => {
                    v += d.value();
                    d.advance();
                }
                Component::Gusts(g) => v += g.sample(t),
                Component::Vortex(x) => v += x.sample(t, p),
                Component::Thermals(x) => v += x.sample(t, p),
                Component::DraftFronts(x) => v += x.sample(t, p),
                Component::Fan(f) => v += f.sample(t, p),
                Component::Canyon(x) => v += x.sample(t, p),
                Component::TorqueNoise(n) => {
                    tau += n.value();
                    n.advance();
                }
            }
        }
        self.last = WindSample { velocity: v * self.config.scale, torque: tau * self.config.scale };
        self.last
    }

    /// The sample returned by the latest [`Disturbances::sample`].
    #[must_use]
    pub fn last(&self) -> WindSample {
        self.last
    }
}

/// Preset component lists (coordinates chosen to cover the `EuRoC` sequences' flight volumes).
mod presets {
    use super::{
        CanyonConfig, CanyonVortex, DisturbanceComponent as C, DraftConfig, DraftFront, DrydenConfig, FanConfig,
        GustConfig, RandomGusts, ShearProfile, ShearWind, SideStreet, ThermalColumn, ThermalConfig, TorqueNoiseConfig,
        VortexConfig, Wake,
    };

    fn dryden(sigma: [f64; 3], length: [f64; 3], airspeed: f64) -> C {
        C::Dryden(DrydenConfig { sigma_mps: sigma, length_scale_m: length, airspeed_mps: airspeed })
    }

    fn torque(std: f64) -> C {
        C::TorqueNoise(TorqueNoiseConfig { std_nm: [std, std, 0.5 * std], correlation_s: 0.2 })
    }

    fn random_gusts(rate: f64, amp: [f64; 2], dur: [f64; 2], vertical: f64) -> C {
        C::Gusts(GustConfig {
            schedule: vec![],
            random: Some(RandomGusts { rate_hz: rate, amplitude_mps: amp, duration_s: dur, vertical_fraction: vertical, start_s: 0.0 }),
        })
    }

    /// `MH_01_easy`: ventilation airflow, moderate: steady sheared wind + light Dryden.
    pub(super) fn ventilation() -> Vec<C> {
        vec![
            C::Shear(ShearWind {
                velocity_mps: [0.8, 0.3],
                reference_height_m: 1.0,
                ground_z_m: -2.0,
                profile: ShearProfile::Linear { slope_per_m: 0.1 },
            }),
            dryden([0.3, 0.3, 0.15], [2.0, 2.0, 1.0], 1.0),
            torque(0.004),
        ]
    }

    /// `V1_01_easy`: man-made wind, low: an intermittent fan + rare weak gusts.
    pub(super) fn fan_gusts() -> Vec<C> {
        vec![
            C::Fan(FanConfig {
                position_m: [-3.0, 0.0, 1.3],
                direction: [1.0, 0.2, 0.0],
                exit_speed_mps: 4.0,
                exit_radius_m: 0.3,
                spread_rate: 0.12,
                mean_on_s: 4.0,
                mean_off_s: 6.0,
                spool_s: 0.6,
                start_on: false,
            }),
            random_gusts(0.1, [0.3, 0.8], [0.5, 1.5], 0.2),
            torque(0.003),
        ]
    }

    /// `V1_02_medium`: vortexes in a confined space, high: wandering vortex + moderate Dryden.
    pub(super) fn confined_vortex() -> Vec<C> {
        vec![
            C::Vortex(VortexConfig {
                center_m: [0.0, 0.5],
                core_radius_m: 1.2,
                max_speed_mps: 2.0,
                drift_mps: [0.0, 0.0],
                wander_radius_m: 0.6,
                wander_period_s: 25.0,
                core_updraft_mps: 0.3,
            }),
            dryden([0.6, 0.6, 0.3], [1.5, 1.5, 0.8], 1.0),
            torque(0.01),
        ]
    }

    /// `V2_02_medium`: drafts from doors and windows, moderate: two draft fronts + 1-cosine gusts.
    pub(super) fn door_drafts() -> Vec<C> {
        vec![
            C::DraftFronts(DraftConfig {
                fronts: vec![
                    DraftFront {
                        origin_m: [-4.5, 0.5, 1.2],
                        direction: [1.0, 0.0],
                        peak_speed_mps: 2.5,
                        front_speed_mps: 1.5,
                        rise_m: 1.0,
                        decay_length_m: 6.0,
                        half_width_m: 1.5,
                        open_s: 5.0,
                        open_duration_s: 8.0,
                        repeat_period_s: Some(25.0),
                    },
                    DraftFront {
                        origin_m: [0.0, 4.0, 2.0],
                        direction: [0.0, -1.0],
                        peak_speed_mps: 1.8,
                        front_speed_mps: 1.0,
                        rise_m: 0.8,
                        decay_length_m: 4.0,
                        half_width_m: 1.0,
                        open_s: 12.0,
                        open_duration_s: 6.0,
                        repeat_period_s: Some(30.0),
                    },
                ],
            }),
            random_gusts(0.08, [0.5, 1.5], [0.8, 2.0], 0.1),
            dryden([0.25, 0.25, 0.1], [2.0, 2.0, 1.0], 1.0),
            torque(0.005),
        ]
    }

    /// `V2_03_difficult`: thermal convection, extremely high: pulsating thermals + strong
    /// Dryden + frequent strong gusts.
    pub(super) fn thermal_convection() -> Vec<C> {
        let col = |x: f64, y: f64, r: f64, w: f64, period: f64| ThermalColumn {
            center_m: [x, y],
            radius_m: r,
            updraft_mps: w,
            pulsation: 0.4,
            period_s: period,
            drift_mps: [0.05, 0.02],
        };
        vec![
            C::Thermals(ThermalConfig {
                columns: vec![col(-2.0, 0.0, 0.8, 2.0, 7.0), col(1.0, 2.0, 0.6, 1.5, 9.0), col(0.0, -1.0, 0.7, 1.8, 6.0)],
            }),
            dryden([1.2, 1.2, 0.8], [1.5, 1.5, 1.0], 1.0),
            random_gusts(0.2, [1.0, 3.0], [0.4, 1.2], 0.5),
            torque(0.02),
        ]
    }

    /// Urban canyon at rooftop wind `u` (m/s): channelled wind along x between walls at
    /// y = +-5 m, two building wakes, Dryden turbulence, gusts and torque noise, every magnitude
    /// a fixed ratio of `u` ([`super::CanyonScaling`] gives the ratios and their sources),
    /// `side_streets` and `vortex`. `(4, [], None)` is the canyon before issue 20
    /// (`urban_canyon_v1`), value for value.
    pub(super) fn urban_canyon(u: f64, side_streets: Vec<SideStreet>, vortex: Option<CanyonVortex>) -> Vec<C> {
        let k = super::CanyonScaling::new(u);
        let wake = |along: f64, lateral: f64| Wake {
            along_m: along,
            lateral_m: lateral,
            diameter_m: 2.0,
            deficit: 0.5,
            strouhal: 0.2,
            lateral_amplitude_mps: k.wake_lateral_mps(),
            decay_length_m: 8.0,
        };
        vec![
            C::Canyon(CanyonConfig {
                origin_m: [0.0, 0.0],
                direction: [1.0, 0.0],
                half_width_m: 5.0,
                building_height_m: 20.0,
                ground_z_m: 0.0,
                speed_mps: u,
                height_exponent: 0.3,
                wakes: vec![wake(-9.0, 3.0), wake(-4.0, -3.0)],
                side_streets,
                vortex,
            }),
            dryden(k.turbulence_sigma_mps(), [3.0, 3.0, 1.5], u),
            random_gusts(0.15, k.gust_amplitude_mps(), [0.5, 1.5], 0.3),
            torque(k.torque_std_nm()),
        ]
    }

    /// The side streets of `urban_canyon` (version 2): 4 m wide at x = -4 m (jet entering
    /// through the wall at y = +5 m) and x = +4 m (through y = -5 m), each jet at the rooftop
    /// wind (`speed_ratio` 1), pulsing with periods of 17 s and 23 s.
    pub(super) fn side_streets() -> Vec<SideStreet> {
        vec![
            SideStreet { along_m: -4.0, width_m: 4.0, speed_ratio: 1.0, from_side: 1.0, period_s: 17.0 },
            SideStreet { along_m: 4.0, width_m: 4.0, speed_ratio: 1.0, from_side: -1.0, period_s: 23.0 },
        ]
    }

    /// The canyon vortex of `urban_canyon` (version 2): the ambient wind veers by up to
    /// `atan 0.5 = 27 deg` about the street axis over 40 s, and the vortex's downwash at the
    /// walls peaks at 0.3 of the cross wind (docs/MODEL.md gives the sources).
    pub(super) fn vortex() -> CanyonVortex {
        CanyonVortex { cross_ratio: 0.5, downwash_ratio: 0.3, period_s: 40.0 }
    }
}
