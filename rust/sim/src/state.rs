//! The plant state and its attitude helpers.
//!
//! Frames: world `W` is z-up (x, y horizontal, gravity along `-z`); body `B` is
//! x-forward, y-left, z-up (FLU), z along the rotor thrust.
//! Attitude: Z-Y-X Euler angles `Theta = (phi, theta, psi)` (roll, pitch, yaw),
//! `R = Rz(psi) Ry(theta) Rx(phi)` maps body vectors to world vectors.
//! Euler-rate kinematics: `Theta' = W(Theta) omega`, with
//!
//! ```text
//!          [ 1   sin(phi) tan(theta)   cos(phi) tan(theta) ]
//! W(Theta) = [ 0   cos(phi)             -sin(phi)            ]
//!          [ 0   sin(phi)/cos(theta)   cos(phi)/cos(theta) ]
//! ```
//!
//! singular at `theta = +-pi/2` (the plant never wraps or re-parameterises the angles; yaw is
//! continuous, not wrapped to `(-pi, pi]`).

use nalgebra::{Matrix3, Rotation3, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::params::QuadParams;

/// Full plant state (also used for its time derivative, field by field).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct State {
    /// position in the world frame, m
    pub p: Vector3<f64>,
    /// velocity in the world frame, m/s
    pub v: Vector3<f64>,
    /// Z-Y-X Euler angles (phi roll, theta pitch, psi yaw), rad
    pub euler: Vector3<f64>,
    /// body angular rates (p, q, r) about body x, y, z, rad/s
    pub omega: Vector3<f64>,
    /// actual rotor speeds (motors 1..4, see [`crate::mixer`]), rad/s
    pub rotor: Vector4<f64>,
}

/// Number of scalar entries in a [`State`] (`3 + 3 + 3 + 3 + 4`).
pub const STATE_DIM: usize = 16;

impl State {
    /// At rest at `position`, level, yaw `psi` (rad), every rotor at the hover speed of `params`.
    #[must_use]
    pub fn hover(position: Vector3<f64>, psi: f64, params: &QuadParams) -> Self {
        let h = params.hover_rotor_speed();
        Self {
            p: position,
            v: Vector3::zeros(),
            euler: Vector3::new(0.0, 0.0, psi),
            omega: Vector3::zeros(),
            rotor: Vector4::new(h, h, h, h),
        }
    }

    /// Rotation matrix body -> world, `Rz(psi) Ry(theta) Rx(phi)`.
    #[must_use]
    pub fn rotation(&self) -> Matrix3<f64> {
        rotation(&self.euler)
    }

    /// Euler-rate matrix `W(Theta)` with `Theta' = W omega`.
    #[must_use]
    pub fn euler_rate_matrix(&self) -> Matrix3<f64> {
        euler_rate_matrix(&self.euler)
    }

    /// All entries finite?
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.as_array().iter().all(|x| x.is_finite())
    }

    /// The state as a flat array `[p, v, euler, omega, rotor]` (for finite differences).
    #[must_use]
    pub fn as_array(&self) -> [f64; STATE_DIM] {
        let mut a = [0.0; STATE_DIM];
        a[0..3].copy_from_slice(self.p.as_slice());
        a[3..6].copy_from_slice(self.v.as_slice());
        a[6..9].copy_from_slice(self.euler.as_slice());
        a[9..12].copy_from_slice(self.omega.as_slice());
        a[12..16].copy_from_slice(self.rotor.as_slice());
        a
    }

    /// Inverse of [`State::as_array`].
    #[must_use]
    pub fn from_array(a: &[f64; STATE_DIM]) -> Self {
        Self {
            p: Vector3::new(a[0], a[1], a[2]),
            v: Vector3::new(a[3], a[4], a[5]),
            euler: Vector3::new(a[6], a[7], a[8]),
            omega: Vector3::new(a[9], a[10], a[11]),
            rotor: Vector4::new(a[12], a[13], a[14], a[15]),
        }
    }

    /// `self + h * d`, field by field (one RK4 stage).
    #[must_use]
    pub fn add_scaled(&self, h: f64, d: &State) -> State {
        State {
            p: self.p + d.p * h,
            v: self.v + d.v * h,
            euler: self.euler + d.euler * h,
            omega: self.omega + d.omega * h,
            rotor: self.rotor + d.rotor * h,
        }
    }
}

/// Rotation body -> world for Z-Y-X Euler angles `(phi, theta, psi)`, rad.
#[must_use]
pub fn rotation(euler: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::from_euler_angles(euler.x, euler.y, euler.z).into_inner()
}

/// The body z axis in the world frame (the third column of [`rotation`]) and the Euler-rate
/// matrix [`euler_rate_matrix`], from one sine and cosine per angle: the plant's derivative
/// needs both at every integrator stage, and computing them apart takes five `sin_cos` instead
/// of three. The same products in the same order as nalgebra's `from_euler_angles` and as
/// [`euler_rate_matrix`], so the same bits (tested).
#[must_use]
pub fn body_z_and_euler_rates(euler: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let (sr, cr) = euler.x.sin_cos();
    let (sp, cp) = euler.y.sin_cos();
    let (sy, cy) = euler.z.sin_cos();
    let z = Vector3::new(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr);
    (z, rate_matrix(sr, cr, sp, cp))
}

/// `W(Theta)` from the roll's (`s_phi`, `c_phi`) and the pitch's (`s_theta`, `c_theta`) sine
/// and cosine.
fn rate_matrix(s_phi: f64, c_phi: f64, s_theta: f64, c_theta: f64) -> Matrix3<f64> {
    let t_theta = s_theta / c_theta;
    Matrix3::new(
        1.0,
        s_phi * t_theta,
        c_phi * t_theta,
        0.0,
        c_phi,
        -s_phi,
        0.0,
        s_phi / c_theta,
        c_phi / c_theta,
    )
}

/// Euler-rate matrix `W(Theta)` (see the module docs), dimensionless.
#[must_use]
pub fn euler_rate_matrix(euler: &Vector3<f64>) -> Matrix3<f64> {
    let (sp, cp) = euler.x.sin_cos();
    let (st, ct) = euler.y.sin_cos();
    rate_matrix(sp, cp, st, ct)
}

#[cfg(test)]
mod tests {
    use super::{body_z_and_euler_rates, euler_rate_matrix, rotation};
    use nalgebra::Vector3;
    use std::f64::consts::FRAC_PI_2;

    /// The shared-trig path gives the bits of `rotation(..).column(2)` and
    /// `euler_rate_matrix(..)`, over a grid of angles up to a pitch near +-90 degrees.
    #[test]
    fn body_z_and_rates_match_the_separate_functions_bit_for_bit() {
        let angles = [-3.1, -FRAC_PI_2 + 1e-3, -0.9, -0.2, -1e-9, 0.0, 1e-9, 0.3, 0.7, 1.5, FRAC_PI_2 - 1e-4, 2.4, 3.1];
        for &r in &angles {
            for &p in &angles {
                for &y in &angles {
                    let e = Vector3::new(r, p, y);
                    let (z, w) = body_z_and_euler_rates(&e);
                    let (z0, w0) = (rotation(&e).column(2).into_owned(), euler_rate_matrix(&e));
                    assert!(z.iter().zip(z0.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "{e:?}: {z:?} vs {z0:?}");
                    assert!(w.iter().zip(w0.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "{e:?}");
                }
            }
        }
    }
}
