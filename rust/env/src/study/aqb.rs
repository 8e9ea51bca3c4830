//! The randomisation preset of `AdaptiveQuadBench` (github Dz298/AdaptiveQuadBench,
//! `config/randomization_config.py` and `experiments/experiment_runner.py`) as a study part.
//!
//! Draw `d` comes from its own `ChaCha8Rng::seed_from_u64(aqb.seed + d)` on stream
//! [`STREAM_AQB`], never from thread order, and every controller flies the same draw. In draw
//! order:
//!
//! 1. model factors on mass, inertia, `k_f`, `k_m`, each uniform in `1 +- model_range`
//!    (AQB: `uniform_model_uncertainty = 0.1`);
//! 2. rotor efficiency `e_j`, per rotor, uniform in `1 +- rotor_efficiency_range`
//!    (AQB: `rotor_efficiency += uniform(-0.3, 0.3, size=4)`, scaling each rotor's `k_eta` and
//!    `k_m`);
//! 3. payload `r` uniform in `[0, payload_max]` of the mass (AQB: `payload_mass_ratio_range =
//!    (0, 0.5)`);
//! 4. mean wind speed uniform in `[0, wind_max_mps]` (AQB: `wind_speed_range = (0, 3)`), its
//!    direction a uniform draw in `[-1, 1]^3` normalised, as AQB does (not uniform on the
//!    sphere).
//!
//! **What the flight sees.** The plant's mass is `m f_m (1 + r)`, inertia `J f_J`, and rotor
//! `j` gives `e_j f_kf k_f Omega^2` of thrust and `e_j f_km k_m Omega^2` of reaction torque.
//! The efficiencies are applied exactly: the largest, `e_max`, multiplies `k_f` and `k_m` in
//! the scenario's perturbation, and each rotor gets a motor fault of efficiency
//! `e_j / e_max <= 1` from `t = 0`. The wind is the mean vector plus Dryden turbulence of
//! MIL-F-8785C's low-altitude form at `h = 2 m` (`RotorPy`'s `DrydenWind` default):
//! `sigma_u = sigma_v = 0.2 |w|`, `sigma_w = 0.1 |w|`, `L_u = L_v = 15.4 m`, `L_w = 2 m`,
//! `V = 1 m/s`.
//!
//! **Where we differ from AQB** (docs/MODEL.md says the same): AQB runs one factor family per
//! experiment (`wind`, `uncertainty`, `rotoreff`, `payload`); the preset here draws all four
//! together in every flight. AQB perturbs the controller's model (mass, `Ixx`, `Iyy`, `Izz`,
//! arm length, drag and rotor coefficients, each its own factor); we perturb the plant
//! against the controllers' nominal model, with one factor for the three inertias and no arm
//! length or drag factor. AQB offsets the payload from the centre of mass by up to 20 % of the
//! arm length per axis; our plant has no centre-of-mass offset, so the payload only adds mass.
//! AQB's Dryden intensity is drawn in `[30, 60]` in `RotorPy`'s units; ours is tied to the mean
//! speed as above. AQB flies 5 s random motion primitives or a 2 m circle; the default base
//! scenario here is that circle (`aqb_circle`, 15 s).
use quadgain_sim::faults::{FaultConfig, MotorFault};
use quadgain_sim::wind::{ConstantWind, DisturbanceComponent, DrydenConfig};
use quadgain_sim::{DisturbanceSpec, Perturbation, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::StudyError;

/// `ChaCha8` stream id of the AQB draws.
pub const STREAM_AQB: u64 = 0x4151;
/// AQB draws of the default preset (what `make demo` flies).
pub const DEFAULT_AQB_DRAWS: u64 = 30;
/// AQB draws of the `--full` preset.
pub const FULL_AQB_DRAWS: u64 = 300;
/// Largest `aqb.wind_max_mps`, m/s.
pub const MAX_AQB_WIND_MPS: f64 = 30.0;
/// Largest `aqb.payload_max` (payload / mass).
pub const MAX_AQB_PAYLOAD: f64 = 2.0;
/// Dryden length scales of the AQB wind (MIL-F-8785C low altitude at 2 m), m.
pub const AQB_DRYDEN_LENGTH_M: [f64; 3] = [15.4, 15.4, 2.0];
/// Dryden `sigma / |w|` per axis of the AQB wind.
pub const AQB_DRYDEN_RATIO: [f64; 3] = [0.2, 0.2, 0.1];

/// The AQB randomisation part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AqbSpec {
    /// base scenario (path, sensors, geofence; its disturbance, faults and perturbation are
    /// replaced by the draw), built-in name or JSON file
    pub scenario: String,
    /// draws (flights per controller); 0 skips the part
    pub flights: u64,
    /// key of the draws (draw `d` from `ChaCha8(seed + d)`, stream [`STREAM_AQB`])
    pub seed: u64,
    /// half-width of the model factors' uniform range, in `[0, 0.5]` (AQB: 0.1)
    pub model_range: f64,
    /// half-width of each rotor's efficiency range around 1, in `[0, 0.9]` (AQB: 0.3)
    pub rotor_efficiency_range: f64,
    /// largest payload as a fraction of the mass, in `[0, 2]` (AQB: 0.5)
    pub payload_max: f64,
    /// largest mean wind speed, m/s, in `[0, 30]` (AQB: 3)
    pub wind_max_mps: f64,
}

impl Default for AqbSpec {
    fn default() -> Self {
        Self {
            scenario: "aqb_circle".into(),
            flights: DEFAULT_AQB_DRAWS,
            seed: 4200,
            model_range: 0.1,
            rotor_efficiency_range: 0.3,
            payload_max: 0.5,
            wind_max_mps: 3.0,
        }
    }
}

fn in_range(field: &str, x: f64, lo: f64, hi: f64, requirement: &'static str) -> Result<(), StudyError> {
    if x.is_finite() && (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(StudyError::invalid(field, &x, requirement))
    }
}

impl AqbSpec {
    /// Check every range (names the field).
    ///
    /// # Errors
    /// [`StudyError::Invalid`].
    pub fn validate(&self) -> Result<(), StudyError> {
        in_range("aqb.model_range", self.model_range, 0.0, 0.5, "finite, in [0, 0.5]")?;
        in_range("aqb.rotor_efficiency_range", self.rotor_efficiency_range, 0.0, 0.9, "finite, in [0, 0.9]")?;
        in_range("aqb.payload_max", self.payload_max, 0.0, MAX_AQB_PAYLOAD, "finite, in [0, 2]")?;
        in_range("aqb.wind_max_mps", self.wind_max_mps, 0.0, MAX_AQB_WIND_MPS, "finite, in [0, 30] m/s")
    }
}

/// One AQB draw: what the flight's vehicle and wind are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AqbDraw {
    /// the model factors (mass, inertia, `k_f`, `k_m`), before payload and rotor efficiency
    pub model: Perturbation,
    /// rotor efficiency per rotor (1..=4), dimensionless
    pub rotor_efficiency: [f64; 4],
    /// payload / mass
    pub payload_ratio: f64,
    /// mean wind (world frame), m/s
    pub wind_mps: [f64; 3],
}

impl AqbDraw {
    /// Draw `index` of `spec` (see the module's draw order).
    #[must_use]
    pub fn draw(spec: &AqbSpec, index: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed.wrapping_add(index));
        rng.set_stream(STREAM_AQB);
        let mut sym = |half: f64| 1.0 + half * (2.0 * rng.random::<f64>() - 1.0);
        let model = Perturbation {
            mass_scale: sym(spec.model_range),
            inertia_scale: sym(spec.model_range),
            kf_scale: sym(spec.model_range),
            km_scale: sym(spec.model_range),
        };
        let rotor_efficiency = [(); 4].map(|()| sym(spec.rotor_efficiency_range));
        let payload_ratio = spec.payload_max * rng.random::<f64>();
        let speed = spec.wind_max_mps * rng.random::<f64>();
        let dir = [(); 3].map(|()| 2.0 * rng.random::<f64>() - 1.0);
        let norm = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
        // a zero direction has probability 0; it would be a calm draw
        let wind_mps = if norm > 1e-12 { dir.map(|x| speed * x / norm) } else { [0.0; 3] };
        Self { model, rotor_efficiency, payload_ratio, wind_mps }
    }

    /// The mean wind speed, m/s.
    #[must_use]
    pub fn wind_speed_mps(&self) -> f64 {
        self.wind_mps.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    /// The largest rotor efficiency.
    #[must_use]
    pub fn max_efficiency(&self) -> f64 {
        self.rotor_efficiency.iter().copied().fold(f64::MIN, f64::max)
    }

    /// The plant's factors: mass with the payload, `k_f` and `k_m` with the largest efficiency.
    #[must_use]
    pub fn perturbation(&self) -> Perturbation {
        let e = self.max_efficiency();
        Perturbation {
            mass_scale: self.model.mass_scale * (1.0 + self.payload_ratio),
            inertia_scale: self.model.inertia_scale,
            kf_scale: self.model.kf_scale * e,
            km_scale: self.model.km_scale * e,
        }
    }

    /// Each rotor's efficiency relative to the largest, as motor faults from `t = 0`.
    #[must_use]
    pub fn faults(&self) -> FaultConfig {
        let e = self.max_efficiency();
        FaultConfig {
            motors: (0..4)
                .map(|j| MotorFault { motor: j + 1, efficiency: self.rotor_efficiency[j] / e, bias_radps: 0.0, start_s: 0.0, onset_jitter_s: 0.0 })
                .collect(),
        }
    }

    /// The wind: the mean vector plus Dryden turbulence scaled by its speed.
    #[must_use]
    pub fn disturbance(&self) -> DisturbanceSpec {
        let speed = self.wind_speed_mps();
        DisturbanceSpec {
            preset: None,
            intensity_scale: 1.0,
            components: vec![
                DisturbanceComponent::Constant(ConstantWind { velocity_mps: self.wind_mps }),
                DisturbanceComponent::Dryden(DrydenConfig {
                    sigma_mps: AQB_DRYDEN_RATIO.map(|r| r * speed),
                    length_scale_m: AQB_DRYDEN_LENGTH_M,
                    airspeed_mps: 1.0,
                }),
            ],
        }
    }

    /// `base` with this draw's perturbation, faults and wind (path, sensors, geofence kept).
    #[must_use]
    pub fn apply(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.perturbation = self.perturbation();
        s.faults = self.faults();
        s.disturbance = self.disturbance();
        s
    }
}
