//! Rigid-body quadrotor dynamics (paper Eqs. 18-19) integrated with RK4.
//!
//! With `R = R(Theta)` body -> world, `e3 = (0, 0, 1)`, thrust `F` and body torque `tau` from
//! the mixer ([`crate::mixer`]) evaluated on the *actual* rotor speeds:
//!
//! ```text
//! p'     = v
//! m v'   = -m g e3 + R [0, 0, F]^T + k_d (v_wind - v)
//! Theta' = W(Theta) omega
//! J omega' = tau + tau_ext - omega x (J omega) + omega x [0, 0, J_r Omega_r]
//! Omega_i' = (sat(Omega_cmd,i) - Omega_i) / tau_m,   sat = clip to [0, Omega_max]
//! Omega_r  = Omega1 - Omega2 + Omega3 - Omega4
//! ```
//!
//! The gyroscopic term is `-omega x h_r` with the rotors' angular momentum
//! `h_r = J_r sum s_i Omega_i z_B`; with the spin directions of [`crate::mixer`] (rotors 1, 3
//! clockwise, which Eq. 20's yaw sign implies) `h_r = -J_r Omega_r z_B`, hence the `+` above.
//! The reaction torque of rotor *acceleration* (`J_r Omega_r'`) is neglected.
//! Drag and wind enter as one isotropic linear force `k_d (v_wind - v)` in the world frame;
//! `tau_ext` is the disturbance torque (body frame). There is no ground contact.
//! With `motor_tau = 0` the rotors follow the saturated command instantly (`Omega_i' = 0` and
//! forces use the command).
//!
//! Integration: classical RK4 over one step `dt` with the rotor command, wind velocity and
//! external torque held constant during the step (zero-order hold); global error `O(dt^4)`.

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::error::{positive, SimError};
use crate::mixer::Mixer;
use crate::params::QuadParams;
use crate::state::{body_z_and_euler_rates, State};

/// Integration settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// physics step, s (default 0.001, i.e. 1 kHz)
    pub dt: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self { dt: 1e-3 }
    }
}

/// Largest accepted physics step, s.
pub const MAX_DT: f64 = 0.05;

impl PlantConfig {
    /// Checks `dt` is in `(0, 0.05]` s and, when the motor lag is on, `dt <= 2 motor_tau`
    /// (RK4 on the lag is stable up to about `2.78 motor_tau`; beyond `2 motor_tau` it is
    /// inaccurate).
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] on `dt`.
    pub fn validate(&self, params: &QuadParams) -> Result<(), SimError> {
        positive("dt", self.dt)?;
        if self.dt > MAX_DT {
            return Err(SimError::invalid("dt", self.dt, "<= 0.05 s"));
        }
        if params.motor_tau > 0.0 && self.dt > 2.0 * params.motor_tau {
            return Err(SimError::invalid("dt", self.dt, "<= 2 * motor_tau (RK4 accuracy on the motor lag)"));
        }
        Ok(())
    }
}

/// Time derivative of `state` for healthy rotors (see the module docs).
///
/// `rotor_cmd` rad/s (saturated to `[0, omega_max]` here), `wind_velocity` m/s world frame,
/// `ext_torque` N m body frame. Usable for finite-difference linearisation.
#[must_use]
pub fn derivative(
    params: &QuadParams,
    state: &State,
    rotor_cmd: &Vector4<f64>,
    wind_velocity: &Vector3<f64>,
    ext_torque: &Vector3<f64>,
) -> State {
    derivative_with_efficiency(params, state, rotor_cmd, wind_velocity, ext_torque, &Vector4::repeat(1.0))
}

/// As [`derivative`] with per-rotor efficiency (dimensionless, 1 = healthy) scaling each
/// rotor's thrust and reaction torque.
#[must_use]
pub fn derivative_with_efficiency(
    params: &QuadParams,
    state: &State,
    rotor_cmd: &Vector4<f64>,
    wind_velocity: &Vector3<f64>,
    ext_torque: &Vector3<f64>,
    efficiency: &Vector4<f64>,
) -> State {
    let cmd = saturate(rotor_cmd, params.omega_max);
    let (speeds, rotor_dot) = if params.motor_tau > 0.0 {
        (state.rotor, (cmd - state.rotor) / params.motor_tau)
    } else {
        (cmd, Vector4::zeros())
    };
    let mixer = Mixer::new(params);
    let (thrust, torque) = mixer.forward_with_efficiency(&speeds, efficiency);
    let (body_z, rates) = body_z_and_euler_rates(&state.euler);
    let force = body_z * thrust + (wind_velocity - state.v) * params.k_d;
    let accel = force / params.mass - Vector3::new(0.0, 0.0, params.gravity);
    let w = state.omega;
    let jw = Vector3::new(params.ixx * w.x, params.iyy * w.y, params.izz * w.z);
    let omega_r = speeds[0] - speeds[1] + speeds[2] - speeds[3];
    let gyro = w.cross(&Vector3::new(0.0, 0.0, params.j_r * omega_r));
    let net = torque + ext_torque - w.cross(&jw) + gyro;
    let omega_dot = Vector3::new(net.x / params.ixx, net.y / params.iyy, net.z / params.izz);
    State {
        p: state.v,
        v: accel,
        euler: rates * w,
        omega: omega_dot,
        rotor: rotor_dot,
    }
}

/// Clip each command to `[0, omega_max]` (NaN -> 0).
fn saturate(cmd: &Vector4<f64>, omega_max: f64) -> Vector4<f64> {
    cmd.map(|x| if x.is_nan() { 0.0 } else { x.clamp(0.0, omega_max) })
}

/// The integrated plant: parameters, state, time and rotor health.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plant {
    params: QuadParams,
    config: PlantConfig,
    state: State,
    /// time of step 0, s
    time_origin: f64,
    /// steps taken since `time_origin` (time = origin + steps dt, no drift from summation)
    steps: u64,
    efficiency: Vector4<f64>,
}

impl Plant {
    /// A plant at rest at the origin, level, rotors at the hover speed.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] if `params` or `config` is invalid (names the field).
    pub fn new(params: QuadParams, config: PlantConfig) -> Result<Self, SimError> {
        params.validate()?;
        config.validate(&params)?;
        Ok(Self {
            state: State::hover(Vector3::zeros(), 0.0, &params),
            params,
            config,
            time_origin: 0.0,
            steps: 0,
            efficiency: Vector4::repeat(1.0),
        })
    }

    /// Advance one step `dt` with RK4 (inputs held over the step).
    ///
    /// `rotor_cmd` rad/s (saturated to `[0, omega_max]`, NaN -> 0), `wind_velocity` m/s world,
    /// `ext_torque` N m body. Allocation-free.
    pub fn step(&mut self, rotor_cmd: &Vector4<f64>, wind_velocity: &Vector3<f64>, ext_torque: &Vector3<f64>) {
        let h = self.config.dt;
        let f = |s: &State| {
            derivative_with_efficiency(&self.params, s, rotor_cmd, wind_velocity, ext_torque, &self.efficiency)
        };
        let x = self.state;
        let k1 = f(&x);
        let k2 = f(&x.add_scaled(0.5 * h, &k1));
        let k3 = f(&x.add_scaled(0.5 * h, &k2));
        let k4 = f(&x.add_scaled(h, &k3));
        let mut next = State {
            p: x.p + (k1.p + (k2.p + k3.p) * 2.0 + k4.p) * (h / 6.0),
            v: x.v + (k1.v + (k2.v + k3.v) * 2.0 + k4.v) * (h / 6.0),
            euler: x.euler + (k1.euler + (k2.euler + k3.euler) * 2.0 + k4.euler) * (h / 6.0),
            omega: x.omega + (k1.omega + (k2.omega + k3.omega) * 2.0 + k4.omega) * (h / 6.0),
            rotor: x.rotor + (k1.rotor + (k2.rotor + k3.rotor) * 2.0 + k4.rotor) * (h / 6.0),
        };
        next.rotor = if self.params.motor_tau > 0.0 {
            saturate(&next.rotor, self.params.omega_max)
        } else {
            saturate(rotor_cmd, self.params.omega_max)
        };
        self.state = next;
        self.steps += 1;
    }

    /// Time derivative at the current state with this plant's rotor efficiency.
    #[must_use]
    pub fn derivative(&self, rotor_cmd: &Vector4<f64>, wind_velocity: &Vector3<f64>, ext_torque: &Vector3<f64>) -> State {
        derivative_with_efficiency(&self.params, &self.state, rotor_cmd, wind_velocity, ext_torque, &self.efficiency)
    }

    /// Current state.
    #[must_use]
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Overwrite the state (time unchanged).
    pub fn set_state(&mut self, state: State) {
        self.state = state;
    }

    /// Simulated time, s.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.time_origin + self.steps as f64 * self.config.dt
    }

    /// Set the simulated time, s.
    pub fn set_time(&mut self, t: f64) {
        self.time_origin = t;
        self.steps = 0;
    }

    /// Physics step, s.
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.config.dt
    }

    /// Physical parameters.
    #[must_use]
    pub fn params(&self) -> &QuadParams {
        &self.params
    }

    /// Per-rotor efficiency (dimensionless, 1 = healthy).
    #[must_use]
    pub fn rotor_efficiency(&self) -> &Vector4<f64> {
        &self.efficiency
    }

    /// Set per-rotor efficiency; each value is clipped to `[0, 1]` (NaN -> 1, healthy).
    pub fn set_rotor_efficiency(&mut self, efficiency: &Vector4<f64>) {
        self.efficiency = efficiency.map(|e| if e.is_nan() { 1.0 } else { e.clamp(0.0, 1.0) });
    }
}
