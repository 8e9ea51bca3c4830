//! The observer banks: [`AttitudeObserver`] (the PID channels' four disturbances) and
//! [`TranslationalObserver`] (the MPC's world-frame acceleration disturbance), each a set of
//! [`SmdobChannel`]s fed with the model's drift.
use serde::{Deserialize, Serialize};

use super::channel::{check_dt, check_finite, check_non_negative, check_positive};
use super::{SmdobChannel, SmdobChannelConfig};
use crate::error::ControlError;

/// Configuration of the 4-channel [`AttitudeObserver`]: Table 3 gains and the Table 4 vehicle.
///
/// Channel order: roll rate, pitch rate, yaw rate (rad/s^2), vertical velocity (m/s^2).
/// Table 3's `Kff` is applied where the estimate is used, in `PidConfig::kff`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttitudeObserverConfig {
    /// sliding-surface gains `Lambda`, 1/s
    pub lambda: [f64; 4],
    /// reaching-law gains `K`: rad/s^2 (attitude), m/s^2 (vertical)
    pub k: [f64; 4],
    /// boundary-layer thickness `Phi`: rad/s (rates), m/s (vertical velocity)
    pub phi: f64,
    /// estimate low-pass cut-off `wc`, rad/s
    pub wc: f64,
    /// estimate saturation `d_max`: rad/s^2 (attitude), m/s^2 (vertical)
    pub d_max: [f64; 4],
    /// principal inertia `[Ixx, Iyy, Izz]`, kg m^2
    pub inertia: [f64; 3],
    /// vehicle mass, kg
    pub mass: f64,
    /// gravitational acceleration, m/s^2
    pub gravity: f64,
    /// the vehicle's own linear drag `k_d`, N s/m: modelled (`-k_d v_z / m`), so the vertical
    /// estimate holds only what the MPC's prediction model does not (wind force, mismatch)
    pub drag: f64,
}

impl Default for AttitudeObserverConfig {
    fn default() -> Self {
        Self {
            lambda: [4.2, 4.2, 5.0, 3.8],
            k: [1.5, 1.5, 2.0, 1.2],
            phi: 0.05,
            wc: 15.0,
            d_max: [3.0, 3.0, 4.0, 2.5],
            inertia: [0.015, 0.015, 0.028],
            mass: 1.2,
            gravity: 9.81,
            drag: 0.25,
        }
    }
}

impl AttitudeObserverConfig {
    fn channel(&self, i: usize) -> SmdobChannelConfig {
        SmdobChannelConfig {
            lambda: self.lambda[i],
            k: self.k[i],
            phi: self.phi,
            wc: self.wc,
            d_max: self.d_max[i],
        }
    }

    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad gain, inertia, mass or gravity.
    pub fn validate(&self) -> Result<(), ControlError> {
        for i in 0..4 {
            self.channel(i).validate()?;
        }
        for &j in &self.inertia {
            check_positive("inertia", j)?;
        }
        check_positive("mass", self.mass)?;
        check_non_negative("drag", self.drag)?;
        check_positive("gravity", self.gravity)
    }
}

/// Measurements and applied inputs for one [`AttitudeObserver`] step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AttitudeObserverInput {
    /// body rates `[p, q, r]` at the end of the step, rad/s
    pub omega: [f64; 3],
    /// Z-Y-X Euler angles `[phi, theta, psi]` at the end of the step, rad
    pub euler: [f64; 3],
    /// world-frame vertical velocity at the end of the step, m/s (up positive)
    pub v_z: f64,
    /// body torque that acted over the step just ended, N m (from the rotor speeds, not the
    /// commands: the motors lag their commands)
    pub torque: [f64; 3],
    /// collective thrust that acted over the step just ended, N (from the rotor speeds)
    pub thrust: f64,
    /// rotor angular momentum `J_r Omega_r` about body z (gyroscopic term), N m s
    pub rotor_momentum: f64,
}

/// SMDOB bank for the four PID channels.
///
/// Models (DESIGN section 2): `J omega' = -omega x (J omega) - omega x [0, 0, h_r] + tau + tau_d`
/// gives `f_p = ((Iyy - Izz) q r - q h_r) / Ixx`, `f_q = ((Izz - Ixx) p r + p h_r) / Iyy`,
/// `f_r = (Ixx - Iyy) p q / Izz`, `b = 1 / J_ii`;
/// `m v_z' = -m g + cos(phi) cos(theta) T - k_d v_z + F_dz` gives `f = -g - (k_d / m) v_z`,
/// `b u = cos(phi) cos(theta) T / m`: the vehicle's own drag is modelled (the MPC models it
/// too), so `d_z` is what neither model holds. The drift over a step is the trapezoidal
/// mean of the state-dependent parts at both ends with the input held. `update` allocates nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttitudeObserver {
    config: AttitudeObserverConfig,
    channels: [SmdobChannel; 4],
    /// state-dependent drift parts at the previous step: `[f_p, f_q, f_r, cos(phi)cos(theta)]`
    prev_state_terms: Option<[f64; 4]>,
    /// vertical velocity at the previous step (drag's trapezoid), m/s
    prev_v_z: Option<f64>,
}

impl AttitudeObserver {
    /// Build the bank at rest.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the bad field.
    pub fn new(config: AttitudeObserverConfig) -> Result<Self, ControlError> {
        config.validate()?;
        let channels = [
            SmdobChannel::new(config.channel(0))?,
            SmdobChannel::new(config.channel(1))?,
            SmdobChannel::new(config.channel(2))?,
            SmdobChannel::new(config.channel(3))?,
        ];
        Ok(Self {
            config,
            channels,
            prev_state_terms: None,
            prev_v_z: None,
        })
    }

    /// The bank's configuration.
    #[must_use]
    pub fn config(&self) -> &AttitudeObserverConfig {
        &self.config
    }

    /// The four channels (roll rate, pitch rate, yaw rate, vertical velocity).
    #[must_use]
    pub fn channels(&self) -> &[SmdobChannel; 4] {
        &self.channels
    }

    /// Current estimates `[d_p, d_q, d_r (rad/s^2), d_z (m/s^2)]`.
    #[must_use]
    pub fn estimate(&self) -> [f64; 4] {
        [0, 1, 2, 3].map(|i| self.channels[i].estimate())
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        for c in &mut self.channels {
            c.reset();
        }
        self.prev_state_terms = None;
        self.prev_v_z = None;
    }

    fn state_terms(&self, input: &AttitudeObserverInput) -> [f64; 4] {
        let [ixx, iyy, izz] = self.config.inertia;
        let [p, q, r] = input.omega;
        let h = input.rotor_momentum;
        [
            ((iyy - izz) * q * r - q * h) / ixx,
            ((izz - ixx) * p * r + p * h) / iyy,
            (ixx - iyy) * p * q / izz,
            input.euler[0].cos() * input.euler[1].cos(),
        ]
    }

    /// Advance all four channels by `dt` (s) and return the estimates
    /// `[d_p, d_q, d_r (rad/s^2), d_z (m/s^2)]`. On error nothing changes.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] naming the non-finite input field,
    /// [`ControlError::InvalidParameter`] for a bad `dt`.
    pub fn update(
        &mut self,
        input: &AttitudeObserverInput,
        dt: f64,
    ) -> Result<[f64; 4], ControlError> {
        check_dt(dt)?;
        for (i, &x) in input.omega.iter().enumerate() {
            check_finite("omega", i, x)?;
        }
        for (i, &x) in input.euler.iter().enumerate() {
            check_finite("euler", i, x)?;
        }
        check_finite("v_z", 0, input.v_z)?;
        for (i, &x) in input.torque.iter().enumerate() {
            check_finite("torque", i, x)?;
        }
        check_finite("thrust", 0, input.thrust)?;
        check_finite("rotor_momentum", 0, input.rotor_momentum)?;
        let now = self.state_terms(input);
        let prev = self.prev_state_terms.unwrap_or(now);
        let j = self.config.inertia;
        let ys = [input.omega[0], input.omega[1], input.omega[2], input.v_z];
        let mut drift = [0.0; 4];
        for i in 0..3 {
            drift[i] = 0.5 * (prev[i] + now[i]) + input.torque[i] / j[i];
        }
        let v_z_mean = 0.5 * (self.prev_v_z.unwrap_or(input.v_z) + input.v_z);
        drift[3] = -self.config.gravity - self.config.drag / self.config.mass * v_z_mean
            + 0.5 * (prev[3] + now[3]) * input.thrust / self.config.mass;
        // inputs are validated, so channel updates cannot fail; keep a copy to stay atomic anyway
        let saved = self.channels.clone();
        for i in 0..4 {
            if let Err(e) = self.channels[i].update(ys[i], drift[i], dt) {
                self.channels = saved;
                return Err(e);
            }
        }
        self.prev_state_terms = Some(now);
        self.prev_v_z = Some(input.v_z);
        Ok(self.estimate())
    }
}

/// Configuration of the [`TranslationalObserver`] (world-frame x, y, z accelerations).
///
/// Not in the paper's tables (the paper only says the estimate is fed to the MPC): chosen here.
/// `Lambda = 6 /s`, `K = 1.5 m/s^2`, `Phi = 0.05 m/s` put the layer edge at 1.8 m/s^2
/// (inner pole 36 rad/s, outer pole 6 rad/s); `wc = 8 rad/s` is slower than the attitude bank
/// because the MPC (about 50 Hz) holds the estimate over its horizon and wants it smooth;
/// `d_max = [5, 5, 4] m/s^2` covers strong gusts (about 0.4 g horizontally). Predicted 5 %
/// convergence: 0.41 s for 1 m/s^2 and 0.58 s for 3 m/s^2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TranslationalObserverConfig {
    /// sliding-surface gains `Lambda`, 1/s
    pub lambda: [f64; 3],
    /// reaching-law gains `K`, m/s^2
    pub k: [f64; 3],
    /// boundary-layer thickness `Phi`, m/s
    pub phi: f64,
    /// estimate low-pass cut-off `wc`, rad/s
    pub wc: f64,
    /// estimate saturation `d_max`, m/s^2
    pub d_max: [f64; 3],
    /// vehicle mass, kg
    pub mass: f64,
    /// gravitational acceleration, m/s^2
    pub gravity: f64,
    /// the vehicle's own linear drag `k_d`, N s/m: modelled (`-k_d v / m`), as in the MPC's
    /// prediction model, so `a_d_hat` holds only what the MPC does not model
    pub drag: f64,
}

impl Default for TranslationalObserverConfig {
    fn default() -> Self {
        Self {
            lambda: [6.0; 3],
            k: [1.5; 3],
            phi: 0.05,
            wc: 8.0,
            d_max: [5.0, 5.0, 4.0],
            mass: 1.2,
            gravity: 9.81,
            drag: 0.25,
        }
    }
}

impl TranslationalObserverConfig {
    fn channel(&self, i: usize) -> SmdobChannelConfig {
        SmdobChannelConfig {
            lambda: self.lambda[i],
            k: self.k[i],
            phi: self.phi,
            wc: self.wc,
            d_max: self.d_max[i],
        }
    }

    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad gain, mass, drag or gravity.
    pub fn validate(&self) -> Result<(), ControlError> {
        for i in 0..3 {
            self.channel(i).validate()?;
        }
        check_positive("mass", self.mass)?;
        check_non_negative("drag", self.drag)?;
        check_positive("gravity", self.gravity)
    }
}

/// Thrust direction `R(Theta) e3` for Z-Y-X Euler angles `[phi, theta, psi]` (rad).
#[must_use]
pub fn thrust_direction(euler: &[f64; 3]) -> [f64; 3] {
    let (sf, cf) = euler[0].sin_cos();
    let (st, ct) = euler[1].sin_cos();
    let (sp, cp) = euler[2].sin_cos();
    [cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf]
}

/// SMDOB bank for the translational acceleration disturbance `a_d` (m/s^2, world frame).
///
/// Model: `v' = -g e3 + R(Theta) e3 T / m - (k_d / m) v + a_d`, so `y = v_i`,
/// `f = -g e3 - (k_d / m) v`, `b u = R e3 T / m` (trapezoidal means of `R e3` and `v` over the
/// step, the acting thrust held). The drag term is the MPC's own (`mpc::model`), so `a_d` is
/// exactly the part of the acceleration the MPC's prediction lacks. `update` allocates nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TranslationalObserver {
    config: TranslationalObserverConfig,
    channels: [SmdobChannel; 3],
    prev_direction: Option<[f64; 3]>,
    prev_velocity: Option<[f64; 3]>,
}

impl TranslationalObserver {
    /// Build the bank at rest.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the bad field.
    pub fn new(config: TranslationalObserverConfig) -> Result<Self, ControlError> {
        config.validate()?;
        let channels = [
            SmdobChannel::new(config.channel(0))?,
            SmdobChannel::new(config.channel(1))?,
            SmdobChannel::new(config.channel(2))?,
        ];
        Ok(Self {
            config,
            channels,
            prev_direction: None,
            prev_velocity: None,
        })
    }

    /// The bank's configuration.
    #[must_use]
    pub fn config(&self) -> &TranslationalObserverConfig {
        &self.config
    }

    /// The three channels (x, y, z).
    #[must_use]
    pub fn channels(&self) -> &[SmdobChannel; 3] {
        &self.channels
    }

    /// Current estimate `a_d_hat`, m/s^2 (world frame).
    #[must_use]
    pub fn estimate(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.channels[i].estimate())
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        for c in &mut self.channels {
            c.reset();
        }
        self.prev_direction = None;
        self.prev_velocity = None;
    }

    /// Advance by `dt` (s) with the world velocity `v` (m/s) and Euler angles `euler` (rad) at
    /// the end of the step and the collective `thrust` (N) that acted over it (from the rotor
    /// speeds); returns `a_d_hat`.
    /// On error nothing changes.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] naming the input, [`ControlError::InvalidParameter`] for `dt`.
    pub fn update(
        &mut self,
        v: &[f64; 3],
        euler: &[f64; 3],
        thrust: f64,
        dt: f64,
    ) -> Result<[f64; 3], ControlError> {
        check_dt(dt)?;
        for (i, &x) in v.iter().enumerate() {
            check_finite("v", i, x)?;
        }
        for (i, &x) in euler.iter().enumerate() {
            check_finite("euler", i, x)?;
        }
        check_finite("thrust", 0, thrust)?;
        let now = thrust_direction(euler);
        let prev = self.prev_direction.unwrap_or(now);
        let v_prev = self.prev_velocity.unwrap_or(*v);
        let saved = self.channels.clone();
        for i in 0..3 {
            let gravity = if i == 2 { self.config.gravity } else { 0.0 };
            let drag = self.config.drag / self.config.mass * 0.5 * (v_prev[i] + v[i]);
            let drift = -gravity - drag + 0.5 * (prev[i] + now[i]) * thrust / self.config.mass;
            if let Err(e) = self.channels[i].update(v[i], drift, dt) {
                self.channels = saved;
                return Err(e);
            }
        }
        self.prev_direction = Some(now);
        self.prev_velocity = Some(*v);
        Ok(self.estimate())
    }
}
