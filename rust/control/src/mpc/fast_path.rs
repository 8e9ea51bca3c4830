//! Tier 1, the fast path: the unconstrained optimum, or the optimum on a small working set of
//! hard rows (input and increment bounds), each accepted only when the KKT conditions certify it
//! (the derivation is in the [module documentation](super#fast-path)).
//!
//! The working set is a short primal active-set sequence of its own (rows only join, at most
//! [`MpcConfig::active_set_max`] of them), distinct from tier 2's warm-started dual active set
//! ([`super::dual`]).
use super::dual;
use super::qp::csc_mul;
use super::Mpc;

#[cfg(doc)]
use super::MpcConfig;

impl Mpc {
    /// Rows held active by the active-set fast path in the last step (0: the unconstrained
    /// optimum was feasible, or the step did not end on the fast path).
    #[must_use]
    pub fn last_working_set(&self) -> usize {
        self.working_set_len
    }

    /// Starting from the unconstrained optimum in `u_fast`, try to certify the QP optimum on a
    /// small working set of at most `max_rows` hard rows (see the module documentation). On
    /// success `z` holds it.
    pub(super) fn certify_working_set(&mut self, max_rows: usize) -> bool {
        let nut = self.shared.nu_total;
        self.w_rows.clear();
        loop {
            // candidate z = [U; 0]
            for i in 0..nut {
                self.z[i] = self.u_fast[i];
            }
            for i in nut..self.shared.n {
                self.z[i] = 0.0;
            }
            {
                let (w, k) = (self.w_rows.len(), &mut self.col_tmp);
                k.copy_from(&self.u_fast);
                for j in 0..w {
                    for i in 0..nut {
                        k[i] -= self.hinv_awt[(i, j)] * self.lambda[j];
                    }
                }
                for i in 0..nut {
                    self.z[i] = k[i];
                }
            }
            if !self.z.iter().all(|v| v.is_finite()) {
                return false;
            }
            csc_mul(&self.shared.a_colptr, &self.shared.a_rowval, &self.a_nz, &self.z, &mut self.az);
            let mut worst = None;
            let mut worst_violation = 0.0;
            for (r, (ax, bi)) in self.az.iter().zip(&self.b).enumerate() {
                let violation = ax - bi;
                if violation > 0.0 {
                    if r >= self.shared.soft_start {
                        return false; // a soft row (or slack sign) would need eps > 0: Clarabel
                    }
                    if self.w_rows.contains(&r) {
                        continue; // held with equality; round-off only
                    }
                    if violation > worst_violation {
                        worst_violation = violation;
                        worst = Some(r);
                    }
                }
            }
            let Some(r) = worst else {
                if self.lambda[..self.w_rows.len()].iter().all(|&l| l >= 0.0) {
                    self.working_set_len = self.w_rows.len();
                    return true;
                }
                return false;
            };
            let w = self.w_rows.len();
            if w >= max_rows {
                return false;
            }
            // append row r: column (2H)^{-1} a_r
            for i in 0..nut {
                self.col_tmp[i] = self.shared.a_hard[(r, i)];
            }
            self.shared.chol.solve_mut(&mut self.col_tmp);
            for i in 0..nut {
                self.hinv_awt[(i, w)] = self.col_tmp[i];
            }
            self.w_rows.push(r);
            let wn = w + 1;
            let cap = self.shared.config.active_set_max;
            for a in 0..wn {
                for b in 0..wn {
                    let ra = self.w_rows[a];
                    let mut acc = 0.0;
                    for i in 0..nut {
                        acc += self.shared.a_hard[(ra, i)] * self.hinv_awt[(i, b)];
                    }
                    self.s_mat[a * cap + b] = acc;
                }
            }
            // rhs = A_W U* - b_W
            for a in 0..wn {
                let ra = self.w_rows[a];
                let mut acc = -self.b[ra];
                for i in 0..nut {
                    acc += self.shared.a_hard[(ra, i)] * self.u_fast[i];
                }
                self.lambda[a] = acc;
            }
            if !small_cholesky_solve(&self.s_mat, &mut self.s_chol, cap, wn, &mut self.lambda) {
                return false;
            }
        }
    }
}

/// Solve `S x = rhs` in place for the leading `n x n` block of the row-major `cap x cap`
/// matrix `s` (symmetric positive definite) with a dense Cholesky factor written to `l`.
/// Returns `false` if a pivot is not safely positive.
fn small_cholesky_solve(s: &[f64], l: &mut [f64], cap: usize, n: usize, rhs: &mut [f64]) -> bool {
    for i in 0..n {
        for j in 0..=i {
            let mut sum = s[i * cap + j];
            for k in 0..j {
                sum -= l[i * cap + k] * l[j * cap + k];
            }
            if i == j {
                let floor = 1e-12 * s[i * cap + i].abs().max(1e-300);
                if sum.is_nan() || sum <= floor {
                    return false;
                }
                l[i * cap + i] = sum.sqrt();
            } else {
                l[i * cap + j] = sum / l[j * cap + j];
            }
        }
    }
    dual::forward_substitute(l, cap, n, rhs);
    dual::backward_substitute(l, cap, n, rhs);
    rhs[..n].iter().all(|v| v.is_finite())
}
