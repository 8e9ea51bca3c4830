//! The simulated world: plant + disturbances + sensors + faults + random streams + time.
//!
//! One [`World::step`] is one physics step `dt`:
//!
//! ```text
//! w       = disturbances.sample(t, p, v)          (wind m/s world, torque N m body)
//! (e, b)  = faults.at(t)                          (efficiency, speed bias rad/s)
//! plant.step(Omega_cmd + b, w.velocity, w.torque)  with rotor efficiency e, RK4
//! t      += dt
//! ```
//!
//! The disturbance acceleration reported for rejection metrics is the wind's share of the
//! aerodynamic force per unit mass, `a_d = k_d v_wind / m` (world frame, m/s^2); the full
//! aerodynamic acceleration including the vehicle's own drag is `k_d (v_wind - v) / m`.
//!
//! Everything (random generators included) is `Clone + Serialize + Deserialize`: a
//! restored snapshot continues bit-identically. `step` allocates nothing.

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::faults::{FaultConfig, Faults};
use crate::params::QuadParams;
use crate::plant::{Plant, PlantConfig};
use crate::sensors::{SensorConfig, Sensors};
use crate::state::State;
use crate::wind::{DisturbanceConfig, Disturbances, WindSample};

/// Everything a world needs besides the physical parameters and the seed.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// integration settings
    pub plant: PlantConfig,
    /// wind and disturbance torques
    pub disturbance: DisturbanceConfig,
    /// measurement noise
    pub sensors: SensorConfig,
    /// actuator faults
    pub faults: FaultConfig,
}

/// The simulated world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct World {
    plant: Plant,
    disturbances: Disturbances,
    sensors: Sensors,
    faults: Faults,
    seed: u64,
    last_wind: WindSample,
}

impl World {
    /// A world with the vehicle hovering at the origin (level, rotors at hover speed), time 0,
    /// random streams from master `seed` ([`crate::rng`]).
    ///
    /// # Errors
    /// [`SimError`] naming the bad field (prefixed `plant.`, `disturbance.`, `sensors.`,
    /// `faults.`; parameter fields unprefixed).
    pub fn new(params: QuadParams, config: WorldConfig, seed: u64) -> Result<Self, SimError> {
        let plant = Plant::new(params, config.plant).map_err(|e| match e {
            SimError::InvalidParameter { ref field, .. } if field == "dt" => e.within("plant"),
            other => other,
        })?;
        let disturbances =
            Disturbances::new(config.disturbance, config.plant.dt, seed).map_err(|e| e.within("disturbance"))?;
        let sensors = Sensors::new(config.sensors, seed).map_err(|e| e.within("sensors"))?;
        let faults = Faults::new(config.faults, seed).map_err(|e| e.within("faults"))?;
        Ok(Self { plant, disturbances, sensors, faults, seed, last_wind: WindSample::default() })
    }

    /// Restart from `state` at time 0 with every random stream re-seeded from `seed`.
    pub fn reset(&mut self, state: &State, seed: u64) {
        self.plant.set_state(*state);
        self.plant.set_time(0.0);
        self.plant.set_rotor_efficiency(&Vector4::repeat(1.0));
        self.disturbances.reset(seed);
        self.sensors.reset(seed);
        self.faults.reset(seed);
        self.seed = seed;
        self.last_wind = WindSample::default();
    }

    /// Replace the sensor-noise and disturbance random streams by those of master `seed`,
    /// keeping every state (plant, time, filters, active gusts, fault onsets): a fork of a
    /// snapshot reseeded this way flies the same present into a different noise future. Used by
    /// the non-clairvoyant oracle (`quadgain-env`'s `oracle`) together with
    /// [`World::forget_scheduled_events`]; deterministic in `seed`.
    pub fn reseed_streams(&mut self, seed: u64) {
        let t = self.plant.time();
        self.disturbances.reseed(seed, t);
        self.sensors.reset(seed);
    }

    /// Forget every scheduled event that has not begun by the current time `t`: motor faults
    /// whose realised onset is at or after `t` ([`Faults::forget_after`]), scheduled gusts and
    /// door/window openings that begin at or after `t`
    /// ([`Disturbances::forget_scheduled_after`]). Faults in effect and disturbances under way
    /// stay. With [`World::reseed_streams`] this makes a fork of a snapshot a future that knows
    /// the present (plant, parameters, active faults and gusts) but neither the real noise nor
    /// when a scheduled event will strike: the non-clairvoyant oracle's futures.
    pub fn forget_scheduled_events(&mut self) {
        let t = self.plant.time();
        self.faults.forget_after(t);
        self.disturbances.forget_scheduled_after(t);
    }

    /// One physics step with rotor speed commands `rotor_cmd` (rad/s, saturated to
    /// `[0, omega_max]`). Allocation-free.
    pub fn step(&mut self, rotor_cmd: &Vector4<f64>) {
        let t = self.plant.time();
        let s = *self.plant.state();
        let wind = self.disturbances.sample(t, &s.p, &s.v);
        let (efficiency, bias) = self.faults.at(t);
        self.plant.set_rotor_efficiency(&efficiency);
        self.plant.step(&(rotor_cmd + bias), &wind.velocity, &wind.torque);
        self.last_wind = wind;
    }

    /// The true state.
    #[must_use]
    pub fn true_state(&self) -> &State {
        self.plant.state()
    }

    /// Overwrite the true state (time and random streams unchanged).
    pub fn set_true_state(&mut self, state: &State) {
        self.plant.set_state(*state);
    }

    /// A noisy measurement of the true state (advances the sensor stream).
    pub fn measure(&mut self) -> State {
        let truth = *self.plant.state();
        self.sensors.measure(&truth)
    }

    /// The disturbance sample applied during the latest step.
    #[must_use]
    pub fn last_wind(&self) -> WindSample {
        self.last_wind
    }

    /// Wind force per unit mass during the latest step, `k_d v_wind / m`, m/s^2 (world frame).
    #[must_use]
    pub fn disturbance_accel(&self) -> Vector3<f64> {
        let p = self.plant.params();
        self.last_wind.velocity * (p.k_d / p.mass)
    }

    /// Aerodynamic force per unit mass at the current state with the latest wind,
    /// `k_d (v_wind - v) / m`, m/s^2 (world frame).
    #[must_use]
    pub fn aero_accel(&self) -> Vector3<f64> {
        let p = self.plant.params();
        (self.last_wind.velocity - self.plant.state().v) * (p.k_d / p.mass)
    }

    /// Simulated time, s.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.plant.time()
    }

    /// Physics step, s.
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.plant.dt()
    }

    /// The master seed of the current run.
    #[must_use]
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Physical parameters of the (possibly perturbed) plant.
    #[must_use]
    pub fn params(&self) -> &QuadParams {
        self.plant.params()
    }

    /// The plant.
    #[must_use]
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The disturbances.
    #[must_use]
    pub fn disturbances(&self) -> &Disturbances {
        &self.disturbances
    }

    /// Per-motor efficiency (dimensionless) and speed bias (rad/s) active at time `t` (s).
    #[must_use]
    pub fn faults_at(&self, t: f64) -> (Vector4<f64>, Vector4<f64>) {
        self.faults.at(t)
    }
}
