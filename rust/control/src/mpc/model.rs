//! The DTLPV translational prediction model (paper Eqs. 2-3) and the nonlinear
//! translational dynamics it linearises.
//!
//! Continuous time, linearised about hover, scheduled by the yaw angle `psi`:
//!
//! ```text
//! p'   = v
//! v'   = g M(psi) [phi; theta] + e3 (T - m g)/m - (k_d/m) v + d,
//!        M(psi) = [[sin psi, cos psi], [-cos psi, sin psi]]   (x, y rows; z row is the thrust)
//! phi' = (phi_ref - phi)/tau_att,  theta' = (theta_ref - theta)/tau_att   (FirstOrder only)
//! ```
//!
//! With the `Instant` attitude model `phi = phi_ref`, `theta = theta_ref`. Inputs
//! `u = [phi_ref rad, theta_ref rad, T_ref - m g  N]`, disturbance `d` = translational
//! acceleration, m/s^2, world frame. The discrete model `x+ = A x + B u + B_d d` is the exact
//! zero-order hold over one MPC period (matrix exponential of the augmented generator).
//!
//! `M(psi) = Rot(psi) M(0)`, and `A_c` commutes with the rotation
//! `S(psi) = diag(Rot(psi), 1, Rot(psi), 1, I_2)`: `A(psi) = S A(0) S^T`, `B(psi) = S B(0)`,
//! `B_d = S B_d Rot3(psi)^T`. The MPC works in the yaw-aligned frame, where the model is LTI.
use nalgebra::{DMatrix, Matrix3, Vector3};

use super::config::{AttitudeModel, MpcConfig, VehicleModel};

/// Number of inputs `u = [phi_ref, theta_ref, T_ref - m g]`.
pub const NU: usize = 3;
/// Number of disturbance channels (translational acceleration).
pub const ND: usize = 3;

/// A continuous- or discrete-time linear model `x+ = A x + B u + B_d d`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    /// state matrix, `nx x nx` (6 or 8)
    pub a: DMatrix<f64>,
    /// input matrix, `nx x 3`; inputs rad, rad, N
    pub b: DMatrix<f64>,
    /// disturbance matrix, `nx x 3`; disturbance m/s^2
    pub bd: DMatrix<f64>,
}

/// Rotation matrix of Z-Y-X Euler angles (roll `phi`, pitch `theta`, yaw `psi`, rad):
/// `R = Rz(psi) Ry(theta) Rx(phi)`, body to world.
#[must_use]
pub fn rotation_zyx(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    Matrix3::new(
        cp * ct,
        cp * st * sf - sp * cf,
        cp * st * cf + sp * sf,
        sp * ct,
        sp * st * sf + cp * cf,
        sp * st * cf - cp * sf,
        -st,
        ct * sf,
        ct * cf,
    )
}

/// Nonlinear translational acceleration, m/s^2, world frame (z up):
/// `a = -g e3 + R(phi, theta, psi) [0, 0, T]^T / m - (k_d/m) v + d`.
///
/// `velocity` m/s, angles rad (Z-Y-X Euler), `thrust_n` N, `disturbance` m/s^2.
#[must_use]
pub fn translational_acceleration(
    vehicle: &VehicleModel,
    velocity: &Vector3<f64>,
    phi: f64,
    theta: f64,
    psi: f64,
    thrust_n: f64,
    disturbance: &Vector3<f64>,
) -> Vector3<f64> {
    let r = rotation_zyx(phi, theta, psi);
    let thrust_dir = r.column(2).into_owned();
    let m = vehicle.mass_kg;
    thrust_dir * (thrust_n / m) - Vector3::new(0.0, 0.0, vehicle.gravity_mps2)
        - velocity * (vehicle.drag_n_s_per_m / m)
        + disturbance
}

/// Continuous-time model linearised about hover at yaw `psi` (rad), world frame.
#[must_use]
pub fn continuous_model(config: &MpcConfig, vehicle: &VehicleModel, psi: f64) -> LinearModel {
    let nx = config.nx();
    let g = vehicle.gravity_mps2;
    let m = vehicle.mass_kg;
    let kd = vehicle.drag_n_s_per_m / m;
    let (s, c) = psi.sin_cos();
    let mut a = DMatrix::zeros(nx, nx);
    let mut b = DMatrix::zeros(nx, NU);
    let mut bd = DMatrix::zeros(nx, ND);
    for i in 0..3 {
        a[(i, 3 + i)] = 1.0;
        a[(3 + i, 3 + i)] = -kd;
        bd[(3 + i, i)] = 1.0;
    }
    b[(5, 2)] = 1.0 / m;
    // g M(psi) maps [phi, theta] to the horizontal acceleration
    let gm = [[g * s, g * c], [-g * c, g * s]];
    match config.attitude_model {
        AttitudeModel::Instant => {
            for r in 0..2 {
                for k in 0..2 {
                    b[(3 + r, k)] = gm[r][k];
                }
            }
        }
        AttitudeModel::FirstOrder => {
            for r in 0..2 {
                for k in 0..2 {
                    a[(3 + r, 6 + k)] = gm[r][k];
                }
            }
            let inv_tau = 1.0 / config.tau_att_s;
            a[(6, 6)] = -inv_tau;
            a[(7, 7)] = -inv_tau;
            b[(6, 0)] = inv_tau;
            b[(7, 1)] = inv_tau;
        }
    }
    LinearModel { a, b, bd }
}

/// Exact zero-order-hold discretisation of a continuous model over `dt_s` seconds:
/// `exp([[A_c, [B_c B_dc]], [0, 0]] dt) = [[A, [B B_d]], [0, I]]`.
///
/// Entries below `1e-14` times the largest magnitude are round-off of structurally zero
/// entries (the z axis and the horizontal plane are decoupled exactly) and are set to zero.
#[must_use]
pub fn discretize_zoh(model: &LinearModel, dt_s: f64) -> LinearModel {
    let nx = model.a.nrows();
    let nw = NU + ND;
    let n = nx + nw;
    let mut gen = DMatrix::zeros(n, n);
    gen.view_mut((0, 0), (nx, nx)).copy_from(&model.a);
    gen.view_mut((0, nx), (nx, NU)).copy_from(&model.b);
    gen.view_mut((0, nx + NU), (nx, ND)).copy_from(&model.bd);
    gen *= dt_s;
    let mut e = gen.exp();
    let scale = e.amax().max(1.0);
    e.iter_mut().for_each(|v| {
        if v.abs() < 1e-14 * scale {
            *v = 0.0;
        }
    });
    LinearModel {
        a: e.view((0, 0), (nx, nx)).into_owned(),
        b: e.view((0, nx), (nx, NU)).into_owned(),
        bd: e.view((0, nx + NU), (nx, ND)).into_owned(),
    }
}

/// The discrete DTLPV model at yaw `psi` (rad): [`continuous_model`] then [`discretize_zoh`]
/// at the configured MPC period.
#[must_use]
pub fn discrete_model(config: &MpcConfig, vehicle: &VehicleModel, psi: f64) -> LinearModel {
    discretize_zoh(&continuous_model(config, vehicle, psi), config.dt_s)
}
