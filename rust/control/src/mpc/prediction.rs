//! Stacked prediction (paper Eq. 4) and the closed-form H-infinity weight.
//!
//! All matrices here are in the yaw-aligned frame (`psi = 0`), where the DTLPV model is
//! time invariant; [`Prediction::world_frame`] rotates them to a given yaw.
use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::config::{MpcConfig, VehicleModel};
use super::model::{discrete_model, LinearModel, ND, NU};
use crate::error::ControlError;

/// The stacked prediction `X = Psi x + Phi U + O u_prev + Gamma D` over `Np` steps and the
/// weights of the QP, in the yaw-aligned frame.
///
/// `X = [x(k+1); ...; x(k+Np)]`, `U = [du(k); ...; du(k+Nc-1)]` (increments, held at zero
/// after `Nc`), `u(k+i) = u(k-1) + sum_{j <= min(i, Nc-1)} du(k+j)`, `D = [d(k); ...; d(k+Np-1)]`.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// prediction horizon `Np`, steps
    pub np: usize,
    /// control horizon `Nc`, steps
    pub nc: usize,
    /// states per step (6 or 8)
    pub nx: usize,
    /// discrete model at yaw 0
    pub model: LinearModel,
    /// free response `Psi`, `(Np nx) x nx`
    pub psi: DMatrix<f64>,
    /// response to the absolute input sequence, `(Np nx) x (Np 3)`
    pub phi_u: DMatrix<f64>,
    /// response to the increments `Phi = phi_u L`, `(Np nx) x (Nc 3)`
    pub phi: DMatrix<f64>,
    /// response to holding `u_prev`, `O = phi_u (1 (x) I_3)`, `(Np nx) x 3`
    pub offset_u: DMatrix<f64>,
    /// disturbance response `Gamma`, `(Np nx) x (Np 3)`, per m/s^2
    pub gamma_d: DMatrix<f64>,
    /// response to a disturbance held over the horizon, `Gamma (1 (x) I_3)`, `(Np nx) x 3`
    pub gamma_held: DMatrix<f64>,
    /// scaled disturbance channel `Gamma_s = d_nom Gamma` (per disturbance unit)
    pub gamma_s: DMatrix<f64>,
    /// diagonal of `Qbar` (stage weights repeated `Np` times)
    pub qbar: DVector<f64>,
    /// `Qtilde = Qbar + Qbar Gamma_s (gamma^2 I - Gamma_s^T Qbar Gamma_s)^{-1} Gamma_s^T Qbar`
    /// (equal to `Qbar` when the H-infinity term is disabled)
    pub qtilde: DMatrix<f64>,
    /// diagonal of `Rbar` (increment weights repeated `Nc` times)
    pub rbar: DVector<f64>,
    /// reduced Hessian `H = Phi^T Qtilde Phi + Rbar` (cost `U^T H U + ...`)
    pub hessian: DMatrix<f64>,
    /// the attenuation level `gamma` in use (infinite when the H-infinity term is disabled)
    pub gamma: f64,
    /// smallest admissible gamma: `sqrt(lambda_max(Gamma_s^T Qbar Gamma_s))`
    pub gamma_min: f64,
}

/// Stack a discrete model over `np` steps: `(Psi, Phi_u, Gamma)`.
#[must_use]
pub fn stack(model: &LinearModel, np: usize) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let nx = model.a.nrows();
    let mut psi = DMatrix::zeros(np * nx, nx);
    let mut phi_u = DMatrix::zeros(np * nx, np * NU);
    let mut gamma = DMatrix::zeros(np * nx, np * ND);
    // powers[k] = A^k
    let mut powers = Vec::with_capacity(np + 1);
    powers.push(DMatrix::<f64>::identity(nx, nx));
    for k in 0..np {
        let next = &model.a * &powers[k];
        powers.push(next);
    }
    let ab: Vec<DMatrix<f64>> = powers.iter().map(|p| p * &model.b).collect();
    let abd: Vec<DMatrix<f64>> = powers.iter().map(|p| p * &model.bd).collect();
    for k in 0..np {
        // row block k is x(k+1)
        psi.view_mut((k * nx, 0), (nx, nx)).copy_from(&powers[k + 1]);
        for j in 0..=k {
            phi_u.view_mut((k * nx, j * NU), (nx, NU)).copy_from(&ab[k - j]);
            gamma.view_mut((k * nx, j * ND), (nx, ND)).copy_from(&abd[k - j]);
        }
    }
    (psi, phi_u, gamma)
}

impl Prediction {
    /// Build the stacked matrices and weights; checks the H-infinity positivity condition.
    ///
    /// # Errors
    /// [`ControlError::InadmissibleGamma`] when `gamma^2 I - Gamma_s^T Qbar Gamma_s` is not
    /// positive definite (the error carries the smallest admissible gamma), and
    /// [`ControlError::NotPositiveDefinite`] if the Hessian cannot be factorised.
    pub fn new(config: &MpcConfig, vehicle: &VehicleModel) -> Result<Self, ControlError> {
        let nx = config.nx();
        let (np, nc) = (config.np, config.nc);
        let model = discrete_model(config, vehicle, 0.0);
        let (psi, phi_u, gamma_d) = stack(&model, np);

        // L: increments -> absolute input sequence (minus u_prev)
        let mut l = DMatrix::zeros(np * NU, nc * NU);
        let mut ones = DMatrix::zeros(np * NU, NU);
        for i in 0..np {
            for j in 0..=i.min(nc - 1) {
                for c in 0..NU {
                    l[(i * NU + c, j * NU + c)] = 1.0;
                }
            }
            for c in 0..NU {
                ones[(i * NU + c, c)] = 1.0;
            }
        }
        let phi = &phi_u * &l;
        let offset_u = &phi_u * &ones;
        let gamma_held = &gamma_d * &ones;
        let gamma_s = &gamma_d * config.disturbance_unit_mps2;

        let mut stage = vec![config.q_pos_xy, config.q_pos_xy, config.q_pos_z, config.q_vel_xy, config.q_vel_xy, config.q_vel_z];
        if nx == 8 {
            stage.extend([config.q_att, config.q_att]);
        }
        let qbar = DVector::from_fn(np * nx, |r, _| stage[r % nx]);
        let rbar = DVector::from_fn(nc * NU, |r, _| config.r_du[r % NU]);

        // Gamma_s^T Qbar Gamma_s and its largest eigenvalue
        let qg = DMatrix::from_fn(np * nx, np * ND, |r, c| qbar[r] * gamma_s[(r, c)]);
        let gtqg = gamma_s.transpose() * &qg;
        let eig = SymmetricEigen::new(gtqg.clone());
        let lambda_max = eig.eigenvalues.iter().copied().fold(0.0_f64, f64::max);
        let gamma_min = lambda_max.max(0.0).sqrt();

        let mut qtilde = DMatrix::from_diagonal(&qbar);
        let gamma = if config.hinf_enabled {
            let g2 = config.gamma * config.gamma;
            let mut m = -gtqg;
            for i in 0..np * ND {
                m[(i, i)] += g2;
            }
            let chol = if config.gamma > gamma_min { m.cholesky() } else { None };
            let Some(chol) = chol else {
                return Err(ControlError::InadmissibleGamma {
                    gamma: config.gamma,
                    gamma_min,
                    disturbance_unit_mps2: config.disturbance_unit_mps2,
                });
            };
            // Qtilde = Qbar + (Qbar Gamma_s) M^{-1} (Qbar Gamma_s)^T
            let minv_gtq = chol.solve(&qg.transpose());
            qtilde += &qg * minv_gtq;
            // symmetrise against round-off
            let sym = (&qtilde + qtilde.transpose()) * 0.5;
            qtilde = sym;
            config.gamma
        } else {
            f64::INFINITY
        };

        let mut hessian = phi.transpose() * &qtilde * &phi;
        for i in 0..nc * NU {
            hessian[(i, i)] += rbar[i];
        }
        let hessian = (&hessian + hessian.transpose()) * 0.5;
        if hessian.clone().cholesky().is_none() {
            return Err(ControlError::NotPositiveDefinite { what: "MPC reduced Hessian Phi^T Qtilde Phi + Rbar" });
        }

        Ok(Self {
            np,
            nc,
            nx,
            model,
            psi,
            phi_u,
            phi,
            offset_u,
            gamma_d,
            gamma_held,
            gamma_s,
            qbar,
            qtilde,
            rbar,
            hessian,
            gamma,
            gamma_min,
        })
    }

    /// Worst-case tracking cost for a predicted error `E = X(U, D_hat) - X_ref` (yaw frame):
    /// `max_Delta ||E + Gamma_s Delta||^2_Qbar - gamma^2 ||Delta||^2 = E^T Qtilde E`.
    #[must_use]
    pub fn worst_case_cost(&self, e: &DVector<f64>) -> f64 {
        (e.transpose() * &self.qtilde * e)[(0, 0)]
    }

    /// The min-max objective's tracking part for one disturbance deviation `Delta` (scaled
    /// units, `Np 3`): `||E + Gamma_s Delta||^2_Qbar - gamma^2 ||Delta||^2`.
    #[must_use]
    pub fn hinf_cost(&self, e: &DVector<f64>, delta: &DVector<f64>) -> f64 {
        let r = e + &self.gamma_s * delta;
        let tracked: f64 = r.iter().zip(self.qbar.iter()).map(|(ri, qi)| qi * ri * ri).sum();
        tracked - self.gamma * self.gamma * delta.norm_squared()
    }

    /// The worst-case deviation `Delta* = (gamma^2 I - Gamma_s^T Qbar Gamma_s)^{-1} Gamma_s^T Qbar E`
    /// (scaled units), or `None` when the H-infinity term is disabled.
    #[must_use]
    pub fn worst_case_deviation(&self, e: &DVector<f64>) -> Option<DVector<f64>> {
        if !self.gamma.is_finite() {
            return None;
        }
        let qg = DMatrix::from_fn(self.qbar.len(), self.gamma_s.ncols(), |r, c| self.qbar[r] * self.gamma_s[(r, c)]);
        let mut m = -(self.gamma_s.transpose() * &qg);
        for i in 0..m.nrows() {
            m[(i, i)] += self.gamma * self.gamma;
        }
        m.cholesky().map(|c| c.solve(&(qg.transpose() * e)))
    }

    /// `(Psi, Phi, Gamma, Qtilde)` rotated to the world frame at yaw `psi` (rad):
    /// `S Psi S^T`, `S Phi`, `S Gamma (I (x) Rot3^T)`, `S Qtilde S^T` with `S = I_Np (x) S(psi)`.
    /// For tests and analysis; allocates.
    #[must_use]
    pub fn world_frame(&self, yaw: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let n = self.np * self.nx;
        let s = stacked_rotation(self.np, self.nx, yaw);
        let r3 = stacked_rotation(self.np, ND, yaw);
        let rot1 = stacked_rotation(1, self.nx, yaw);
        debug_assert_eq!(s.nrows(), n);
        (
            &s * &self.psi * rot1.transpose(),
            &s * &self.phi,
            &s * &self.gamma_d * r3.transpose(),
            &s * &self.qtilde * s.transpose(),
        )
    }
}

/// `I_np (x) S(yaw)`: rotates the x-y pairs (indices 0-1 and 3-4 of each block of `n`;
/// a block of 3 is one vector) by `yaw`.
#[must_use]
pub fn stacked_rotation(np: usize, n: usize, yaw: f64) -> DMatrix<f64> {
    let (s, c) = yaw.sin_cos();
    let mut m = DMatrix::identity(np * n, np * n);
    for k in 0..np {
        let pairs: &[usize] = if n >= 6 { &[0, 3] } else { &[0] };
        for &p in pairs {
            let i = k * n + p;
            m[(i, i)] = c;
            m[(i, i + 1)] = -s;
            m[(i + 1, i)] = s;
            m[(i + 1, i + 1)] = c;
        }
    }
    m
}
