//! The QP's assembly: once per configuration and vehicle, the constant structure
//! ([`MpcShared::new`]: Hessian factor, cost map, `P`, the pattern and yaw decomposition of `A`,
//! the dense hard rows, the dual tier's data, the Clarabel setup); once per step, the vectors
//! `q` and `b` and `A`'s values at the step's yaw ([`Mpc::update_qp`]). The derivation and the
//! row order are in the [module documentation](super#the-qp).
use std::sync::Mutex;

use nalgebra::{DMatrix, Vector2, Vector3, Vector6};

use super::dual::{DualData, DualSetup};
use super::fallback::SolverSlot;
use super::model::NU;
use super::qp::{assemble, CscData, Entry, QpData, QpStructure};
use super::{Mpc, MpcConfig, MpcShared, Prediction, VehicleModel};
use crate::error::ControlError;

#[derive(Debug, Clone, Copy)]
pub(super) struct SoftRow {
    /// state index within a stage (0..6)
    pub(super) state: usize,
    pub(super) step: usize,
    pub(super) sign: f64,
    pub(super) bound: f64,
}

/// `A`'s values at yaw 0 (`a_const + a_cos`), the values Clarabel is set up with.
pub(super) fn yaw_zero_values(a_const: &[f64], a_cos: &[f64]) -> Vec<f64> {
    a_const.iter().zip(a_cos).map(|(a0, ac)| a0 + ac).collect()
}

/// The per-step QP vectors in the workspace (see [`Mpc::qp_vectors`]).
#[derive(Debug, Clone, Copy)]
pub struct QpVectors<'a> {
    /// yaw the QP was built for, rad
    pub yaw: f64,
    /// linear cost `q`
    pub q: &'a [f64],
    /// constraint right-hand side `b`
    pub b: &'a [f64],
    /// the decision vector `z = [U; eps]` of the last successful solve
    pub z: &'a [f64],
}

impl MpcShared {
    /// Build the prediction, check the H-infinity condition, assemble and factorise the QP,
    /// and set up Clarabel.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming a bad config or vehicle field,
    /// [`ControlError::InadmissibleGamma`] with the smallest admissible gamma,
    /// [`ControlError::NotPositiveDefinite`] or [`ControlError::SolverSetup`] if the QP cannot
    /// be set up.
    pub fn new(config: MpcConfig, vehicle: VehicleModel) -> Result<Self, ControlError> {
        config.validate_with(&vehicle)?;
        let prediction = Prediction::new(&config, &vehicle)?;
        let (np, nc, nx) = (config.np, config.nc, config.nx());
        let nu_total = nc * NU;
        let n = nu_total + np;

        let kq = prediction.phi.transpose() * &prediction.qtilde * 2.0;
        let two_h = &prediction.hessian * 2.0;
        let chol = two_h
            .clone()
            .cholesky()
            .ok_or(ControlError::NotPositiveDefinite { what: "MPC reduced Hessian Phi^T Qtilde Phi + Rbar" })?;

        // P: upper triangle of blkdiag(2H, 2 sigma I)
        let mut p_colptr = vec![0usize];
        let mut p_rowval = Vec::new();
        let mut p_nzval = Vec::new();
        for j in 0..n {
            if j < nu_total {
                for i in 0..=j {
                    p_rowval.push(i);
                    p_nzval.push(two_h[(i, j)]);
                }
            } else {
                p_rowval.push(j);
                p_nzval.push(2.0 * config.slack_weight);
            }
            p_colptr.push(p_rowval.len());
        }
        let p_csc = CscData { m: n, n, colptr: p_colptr, rowval: p_rowval, nzval: p_nzval };

        // A
        let hover = vehicle.hover_thrust_n();
        let u_min = Vector3::new(-config.tilt_max_rad, -config.tilt_max_rad, config.thrust_min_n - hover);
        let u_max = Vector3::new(config.tilt_max_rad, config.tilt_max_rad, config.thrust_max_n - hover);
        let mut entries = Vec::new();
        let mut row = 0;
        let constant = |row, col, v| Entry { row, col, a_const: v, a_cos: 0.0, a_sin: 0.0 };
        for i in 0..nc {
            for ch in 0..NU {
                for j in 0..=i {
                    entries.push(constant(row, j * NU + ch, 1.0));
                    entries.push(constant(row + 1, j * NU + ch, -1.0));
                }
                row += 2;
            }
        }
        for i in 0..nc {
            for ch in 0..NU {
                entries.push(constant(row, i * NU + ch, 1.0));
                entries.push(constant(row + 1, i * NU + ch, -1.0));
                row += 2;
            }
        }
        let soft_start = row;
        let mut soft_rows = Vec::new();
        for k in 0..np {
            for a in 0..3 {
                for sign in [1.0, -1.0] {
                    soft_rows.push(SoftRow { state: 3 + a, step: k, sign, bound: config.v_max_mps[a] });
                }
            }
            if let Some(g) = &config.geofence {
                for a in 0..3 {
                    soft_rows.push(SoftRow { state: a, step: k, sign: 1.0, bound: g.max_m[a] });
                    soft_rows.push(SoftRow { state: a, step: k, sign: -1.0, bound: -g.min_m[a] });
                }
            }
        }
        let phi = &prediction.phi;
        for sr in &soft_rows {
            let base = sr.step * nx;
            let s = sr.state;
            for j in 0..nu_total {
                let (a_const, a_cos, a_sin, present) = match s {
                    0 | 3 => {
                        let (px, py) = (phi[(base + s, j)], phi[(base + s + 1, j)]);
                        (0.0, sr.sign * px, -sr.sign * py, px != 0.0 || py != 0.0)
                    }
                    1 | 4 => {
                        let (px, py) = (phi[(base + s - 1, j)], phi[(base + s, j)]);
                        (0.0, sr.sign * py, sr.sign * px, px != 0.0 || py != 0.0)
                    }
                    _ => {
                        let pz = phi[(base + s, j)];
                        (sr.sign * pz, 0.0, 0.0, pz != 0.0)
                    }
                };
                if present {
                    entries.push(Entry { row, col: j, a_const, a_cos, a_sin });
                }
            }
            entries.push(constant(row, nu_total + sr.step, -1.0));
            row += 1;
        }
        for k in 0..np {
            entries.push(constant(row, nu_total + k, -1.0));
            row += 1;
        }
        let m = row;
        let asm = assemble(n, entries);
        let mut a_hard = DMatrix::zeros(soft_start, nu_total);
        for j in 0..nu_total {
            for k in asm.colptr[j]..asm.colptr[j + 1] {
                if asm.rowval[k] < soft_start {
                    a_hard[(asm.rowval[k], j)] = asm.a_const[k];
                }
            }
        }
        // the soft rows' U parts, dense, for the active-set tier
        let nsoft = soft_rows.len();
        let mut a_soft = [DMatrix::zeros(nsoft, nu_total), DMatrix::zeros(nsoft, nu_total), DMatrix::zeros(nsoft, nu_total)];
        for j in 0..nu_total {
            for k in asm.colptr[j]..asm.colptr[j + 1] {
                let r = asm.rowval[k];
                if (soft_start..soft_start + nsoft).contains(&r) {
                    a_soft[0][(r - soft_start, j)] = asm.a_const[k];
                    a_soft[1][(r - soft_start, j)] = asm.a_cos[k];
                    a_soft[2][(r - soft_start, j)] = asm.a_sin[k];
                }
            }
        }
        let dual = DualData::new(DualSetup {
            nc,
            np,
            nu: NU,
            soft_start,
            soft_per_step: nsoft / np,
            a_hard: &a_hard,
            a_soft: [&a_soft[0], &a_soft[1], &a_soft[2]],
            soft_step: soft_rows.iter().map(|r| r.step).collect(),
            l_u: chol.l(),
            two_h,
            sigma: config.slack_weight,
            rho: config.slack_weight_linear,
        });
        let a_nz = yaw_zero_values(&asm.a_const, &asm.a_cos);

        let solver = SolverSlot::new(&config, &p_csc, m, &asm.colptr, &asm.rowval, &a_nz)?;

        Ok(Self {
            config,
            vehicle,
            prediction,
            n,
            m,
            nu_total,
            kq,
            chol,
            p_csc,
            a_colptr: asm.colptr,
            a_rowval: asm.rowval,
            a_const: asm.a_const,
            a_cos: asm.a_cos,
            a_sin: asm.a_sin,
            soft_rows,
            soft_start,
            u_min,
            u_max,
            a_hard,
            dual,
            solver: Mutex::new(solver),
        })
    }

    /// The configuration this part was built for.
    #[must_use]
    pub fn config(&self) -> &MpcConfig {
        &self.config
    }

    /// The vehicle data this part was built for.
    #[must_use]
    pub fn vehicle(&self) -> &VehicleModel {
        &self.vehicle
    }

    /// Stacked prediction and weights (yaw-aligned frame).
    #[must_use]
    pub fn prediction(&self) -> &Prediction {
        &self.prediction
    }

    /// Number of QP variables `n = 3 Nc + Np` and constraint rows `m`.
    #[must_use]
    pub fn qp_size(&self) -> (usize, usize) {
        (self.n, self.m)
    }
}

impl Mpc {
    /// Write the step's QP data into the workspace: the initial state, disturbance and
    /// reference rotated into the yaw-aligned frame, the prediction with `U = 0` (`c`, and
    /// `c_world` in the world frame), the linear cost `q`, the right-hand side `b`, and `A`'s
    /// values at this yaw (rewritten only when the yaw changed).
    pub(super) fn update_qp(
        &mut self,
        x0: &Vector6<f64>,
        attitude: Option<&Vector2<f64>>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) {
        let (np, nx, nut) = (self.shared.config.np, self.shared.prediction.nx, self.shared.nu_total);
        let (s, c) = yaw.sin_cos();
        self.last_yaw = yaw;
        // initial state and disturbance in the yaw-aligned frame (rotate by -yaw)
        for pair in [0, 3] {
            self.x0_yaw[pair] = c * x0[pair] + s * x0[pair + 1];
            self.x0_yaw[pair + 1] = -s * x0[pair] + c * x0[pair + 1];
            self.x0_yaw[pair + 2] = x0[pair + 2];
        }
        let att = attitude.copied().unwrap_or(self.attitude_est);
        if nx == 8 {
            self.x0_yaw[6] = att[0];
            self.x0_yaw[7] = att[1];
        }
        self.d_yaw[0] = c * d_hat[0] + s * d_hat[1];
        self.d_yaw[1] = -s * d_hat[0] + c * d_hat[1];
        self.d_yaw[2] = d_hat[2];
        for i in 0..NU {
            self.u_prev_vec[i] = self.u_prev[i];
        }
        // c = Psi x0 + O u_prev + Gamma_held d_hat   (prediction with U = 0)
        let pr = &self.shared.prediction;
        self.c.gemv(1.0, &pr.psi, &self.x0_yaw, 0.0);
        self.c.gemv(1.0, &pr.offset_u, &self.u_prev_vec, 1.0);
        self.c.gemv(1.0, &pr.gamma_held, &self.d_yaw, 1.0);
        // E_0 = c - X_ref (yaw frame) and the world-frame constant c_world = S c
        for (k, r) in reference.iter().enumerate().take(np) {
            let o = k * nx;
            for pair in [0, 3] {
                let rx = c * r[pair] + s * r[pair + 1];
                let ry = -s * r[pair] + c * r[pair + 1];
                self.e0[o + pair] = self.c[o + pair] - rx;
                self.e0[o + pair + 1] = self.c[o + pair + 1] - ry;
                self.e0[o + pair + 2] = self.c[o + pair + 2] - r[pair + 2];
                let (cx, cy) = (self.c[o + pair], self.c[o + pair + 1]);
                self.c_world[o + pair] = c * cx - s * cy;
                self.c_world[o + pair + 1] = s * cx + c * cy;
                self.c_world[o + pair + 2] = self.c[o + pair + 2];
            }
            for i in 6..nx {
                self.e0[o + i] = self.c[o + i];
                self.c_world[o + i] = self.c[o + i];
            }
        }
        self.qu.gemv(1.0, &self.shared.kq, &self.e0, 0.0);
        for i in 0..nut {
            self.q[i] = self.qu[i];
        }
        for i in nut..self.shared.n {
            self.q[i] = self.shared.config.slack_weight_linear;
        }
        self.fill_b();
        if yaw != self.a_yaw {
            for (((v, a0), ac), as_) in self.a_nz.iter_mut().zip(&self.shared.a_const).zip(&self.shared.a_cos).zip(&self.shared.a_sin) {
                *v = a0 + c * ac + s * as_;
            }
            self.a_yaw = yaw;
        }
    }

    fn fill_b(&mut self) {
        let nc = self.shared.config.nc;
        let mut row = 0;
        for _ in 0..nc {
            for ch in 0..NU {
                self.b[row] = self.shared.u_max[ch] - self.u_prev[ch];
                self.b[row + 1] = self.u_prev[ch] - self.shared.u_min[ch];
                row += 2;
            }
        }
        for _ in 0..nc {
            for ch in 0..NU {
                self.b[row] = self.shared.config.du_max[ch];
                self.b[row + 1] = self.shared.config.du_max[ch];
                row += 2;
            }
        }
        debug_assert_eq!(row, self.shared.soft_start);
        let nx = self.shared.prediction.nx;
        for (i, sr) in self.shared.soft_rows.iter().enumerate() {
            self.b[self.shared.soft_start + i] = sr.bound - sr.sign * self.c_world[sr.step * nx + sr.state];
        }
        let eps_start = self.shared.soft_start + self.shared.soft_rows.len();
        for v in &mut self.b[eps_start..] {
            *v = 0.0;
        }
    }

    /// The QP of the last step, as given (or as it would be given) to Clarabel. Allocates.
    #[must_use]
    pub fn qp_data(&self) -> QpData {
        QpData {
            n: self.shared.n,
            m: self.shared.m,
            p: self.shared.p_csc.clone(),
            q: self.q.clone(),
            a: CscData {
                m: self.shared.m,
                n: self.shared.n,
                colptr: self.shared.a_colptr.clone(),
                rowval: self.shared.a_rowval.clone(),
                nzval: self.a_nz.clone(),
            },
            b: self.b.clone(),
            nonnegative_cone: self.shared.m,
        }
    }

    /// The yaw-independent structure of the QP (constant `P`, `A = a_const + cos a_cos + sin a_sin`).
    /// Allocates.
    #[must_use]
    pub fn qp_structure(&self) -> QpStructure {
        QpStructure {
            n: self.shared.n,
            m: self.shared.m,
            p: self.shared.p_csc.clone(),
            a_colptr: self.shared.a_colptr.clone(),
            a_rowval: self.shared.a_rowval.clone(),
            a_const: self.shared.a_const.clone(),
            a_cos: self.shared.a_cos.clone(),
            a_sin: self.shared.a_sin.clone(),
            nonnegative_cone: self.shared.m,
        }
    }

    /// The per-step vectors of the last QP and its solution, borrowed from the workspace.
    #[must_use]
    pub fn qp_vectors(&self) -> QpVectors<'_> {
        QpVectors { yaw: self.last_yaw, q: &self.q, b: &self.b, z: &self.z }
    }
}
