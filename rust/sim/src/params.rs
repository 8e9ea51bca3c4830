//! Physical parameters of the quadrotor (paper Table 4) and their perturbation.
//!
//! Hover: every rotor carries a quarter of the weight, `k_f Omega_h^2 = m g / 4`, so
//! `Omega_h = sqrt(m g / (4 k_f))` (about 731 rad/s with the defaults) and the
//! thrust-to-weight ratio is `4 k_f Omega_max^2 / (m g)` (about 2.7).
//!
//! A [`Perturbation`] scales mass, inertia and the rotor coefficients (the paper tests
//! +-25 %) so that a controller designed on the nominal parameters flies a mismatched plant.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, SimError};

/// Physical parameters of the X-layout quadrotor.
///
/// Defaults: paper Table 4 for `mass`, `ixx`, `iyy`, `izz`, `arm_length`, `k_f`, `k_m`,
/// `gravity`, `omega_max`; `motor_tau`, `k_d` and `j_r` are not in the paper and are our
/// choices (documented per field).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadParams {
    /// mass, kg (Table 4: 1.2)
    pub mass: f64,
    /// moment of inertia about body x, kg m^2 (Table 4: 0.015)
    pub ixx: f64,
    /// moment of inertia about body y, kg m^2 (Table 4: 0.015)
    pub iyy: f64,
    /// moment of inertia about body z, kg m^2 (Table 4: 0.028)
    pub izz: f64,
    /// arm length, centre of mass to rotor hub, m (Table 4: 0.2)
    pub arm_length: f64,
    /// rotor thrust coefficient, N/(rad/s)^2 (Table 4: 5.5e-6)
    pub k_f: f64,
    /// rotor drag-torque coefficient, N m/(rad/s)^2 (Table 4: 1.2e-7)
    pub k_m: f64,
    /// gravitational acceleration, m/s^2 (Table 4: 9.81)
    pub gravity: f64,
    /// maximum rotor speed, rad/s (Table 4: 1200)
    pub omega_max: f64,
    /// motor first-order time constant, s (our choice: 0.025, within DESIGN's 20-30 ms;
    /// 0 disables the lag so rotors follow the command instantly)
    pub motor_tau: f64,
    /// linear aerodynamic drag coefficient in `F_d = k_d (v_wind - v)`, N s/m (our choice:
    /// 0.25, i.e. 1.25 N of drag at 5 m/s airspeed, typical of a 1 kg class airframe)
    pub k_d: f64,
    /// inertia of one rotor (propeller plus motor bell) about its spin axis, kg m^2 (our
    /// guess: 6e-5, for a 10-inch propeller)
    pub j_r: f64,
}

impl Default for QuadParams {
    fn default() -> Self {
        Self {
            mass: 1.2,
            ixx: 0.015,
            iyy: 0.015,
            izz: 0.028,
            arm_length: 0.2,
            k_f: 5.5e-6,
            k_m: 1.2e-7,
            gravity: 9.81,
            omega_max: 1200.0,
            motor_tau: 0.025,
            k_d: 0.25,
            j_r: 6e-5,
        }
    }
}

impl QuadParams {
    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] if a field is not finite, not positive (mass, inertias,
    /// arm, coefficients, gravity, `omega_max`) or negative (`motor_tau`, `k_d`, `j_r`), or if
    /// the rotors cannot lift the vehicle (`4 k_f omega_max^2 <= m g`, reported on `omega_max`).
    pub fn validate(&self) -> Result<(), SimError> {
        positive("mass", self.mass)?;
        positive("ixx", self.ixx)?;
        positive("iyy", self.iyy)?;
        positive("izz", self.izz)?;
        positive("arm_length", self.arm_length)?;
        positive("k_f", self.k_f)?;
        positive("k_m", self.k_m)?;
        positive("gravity", self.gravity)?;
        positive("omega_max", self.omega_max)?;
        non_negative("motor_tau", self.motor_tau)?;
        non_negative("k_d", self.k_d)?;
        non_negative("j_r", self.j_r)?;
        if self.max_thrust() <= self.hover_thrust() {
            return Err(SimError::invalid(
                "omega_max",
                self.omega_max,
                "large enough that 4 k_f omega_max^2 exceeds the weight m g",
            ));
        }
        Ok(())
    }

    /// Diagonal inertia matrix `diag(ixx, iyy, izz)`, kg m^2.
    #[must_use]
    pub fn inertia(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&nalgebra::Vector3::new(self.ixx, self.iyy, self.izz))
    }

    /// Thrust that balances gravity, `m g`, N.
    #[must_use]
    pub fn hover_thrust(&self) -> f64 {
        self.mass * self.gravity
    }

    /// Rotor speed at which the four rotors together balance gravity, `sqrt(m g / (4 k_f))`, rad/s.
    #[must_use]
    pub fn hover_rotor_speed(&self) -> f64 {
        (self.hover_thrust() / (4.0 * self.k_f)).sqrt()
    }

    /// Total thrust with every rotor at `omega_max`, `4 k_f omega_max^2`, N.
    #[must_use]
    pub fn max_thrust(&self) -> f64 {
        4.0 * self.k_f * self.omega_max * self.omega_max
    }

    /// These parameters with mass, inertia and rotor coefficients scaled by `p`.
    #[must_use]
    pub fn perturbed(&self, p: &Perturbation) -> QuadParams {
        QuadParams {
            mass: self.mass * p.mass_scale,
            ixx: self.ixx * p.inertia_scale,
            iyy: self.iyy * p.inertia_scale,
            izz: self.izz * p.inertia_scale,
            k_f: self.k_f * p.kf_scale,
            k_m: self.k_m * p.km_scale,
            ..*self
        }
    }
}

/// Multiplicative scaling of the physical parameters (1.0 = nominal), dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Perturbation {
    /// factor on `mass`, dimensionless
    pub mass_scale: f64,
    /// factor on `ixx`, `iyy`, `izz`, dimensionless
    pub inertia_scale: f64,
    /// factor on `k_f`, dimensionless
    pub kf_scale: f64,
    /// factor on `k_m`, dimensionless
    pub km_scale: f64,
}

impl Default for Perturbation {
    fn default() -> Self {
        Self { mass_scale: 1.0, inertia_scale: 1.0, kf_scale: 1.0, km_scale: 1.0 }
    }
}

impl Perturbation {
    /// Checks every factor is finite and positive.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the first bad factor.
    pub fn validate(&self) -> Result<(), SimError> {
        positive("mass_scale", self.mass_scale)?;
        positive("inertia_scale", self.inertia_scale)?;
        positive("kf_scale", self.kf_scale)?;
        positive("km_scale", self.km_scale)
    }
}
