//! The outer position loop of the cascade-PID baseline.
//!
//! A PID on the horizontal position error with the reference acceleration fed forward gives a
//! commanded horizontal acceleration, which the small-angle inverse of the hover model turns
//! into roll and pitch references (the same model the MPC predicts with):
//!
//! ```text
//! a_c   = a_ref + Kp (p_ref - p) + Ki int(p_ref - p) + Kd (v_ref - v)      (x, y only)
//! theta_ref = ( a_cx cos psi + a_cy sin psi) / g
//! phi_ref   = ( a_cx sin psi - a_cy cos psi) / g        both clipped to +-tilt_max
//! T_ref     = m (g + a_ref,z) / (cos phi cos theta)
//! ```
//!
//! Altitude is closed by the inner PID's thrust channel against the reference altitude, so the
//! cascade has no vertical outer loop. The integral is clamped to `+-i_max` and frozen while
//! the tilt command saturates (anti-windup).
use quadgain_sim::path::Reference;
use quadgain_sim::{QuadParams, State};
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// Gains of the cascade's outer position loop (x and y share them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CascadeGains {
    /// proportional gain, 1/s^2
    pub kp: f64,
    /// integral gain, 1/s^3
    pub ki: f64,
    /// derivative (velocity-error) gain, 1/s
    pub kd: f64,
    /// integral clamp, m s
    pub i_max: f64,
}

impl Default for CascadeGains {
    /// Pole placement on the double integrator, `(s + 0.5)(s^2 + 2 0.8 2 s + 2^2)`, rounded.
    fn default() -> Self {
        Self { kp: 5.6, ki: 2.0, kd: 3.7, i_max: 2.0 }
    }
}

impl CascadeGains {
    /// Check every gain is finite and non-negative (`kp`, `kd` positive).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, v, strict) in [
            ("cascade.kp", self.kp, true),
            ("cascade.kd", self.kd, true),
            ("cascade.ki", self.ki, false),
            ("cascade.i_max", self.i_max, false),
        ] {
            if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
                return Err(ControlError::InvalidParameter {
                    name,
                    value: v,
                    reason: if strict { "must be positive and finite".into() } else { "must be non-negative and finite".into() },
                });
            }
        }
        Ok(())
    }
}

/// State of the outer loop (the position-error integral).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CascadeOuter {
    integral: [f64; 2],
}

impl CascadeOuter {
    /// One outer step: `(phi_ref rad, theta_ref rad, T_ref N)` from the measurement `y` and the
    /// reference `r` over a period of `dt` s.
    pub fn update(&mut self, g: &CascadeGains, y: &State, r: &Reference, nominal: &QuadParams, tilt_max: f64, dt: f64) -> (f64, f64, f64) {
        let grav = nominal.gravity;
        let e = [r.p.x - y.p.x, r.p.y - y.p.y];
        let ev = [r.v.x - y.v.x, r.v.y - y.v.y];
        let mut a = [0.0; 2];
        for i in 0..2 {
            a[i] = r.a[i] + g.kp * e[i] + g.ki * self.integral[i] + g.kd * ev[i];
        }
        let (s, c) = y.euler.z.sin_cos();
        let theta_raw = (a[0] * c + a[1] * s) / grav;
        let phi_raw = (a[0] * s - a[1] * c) / grav;
        let theta = theta_raw.clamp(-tilt_max, tilt_max);
        let phi = phi_raw.clamp(-tilt_max, tilt_max);
        let saturated = theta != theta_raw || phi != phi_raw;
        if !saturated {
            for (integral, e) in self.integral.iter_mut().zip(&e[..2]) {
                *integral = (*integral + e * dt).clamp(-g.i_max, g.i_max);
            }
        }
        let tilt = (y.euler.x.cos() * y.euler.y.cos()).max(0.5);
        let thrust = nominal.mass * (grav + r.a.z) / tilt;
        (phi, theta, thrust)
    }
}
