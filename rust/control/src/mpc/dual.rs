//! The second tier: a warm-started dual active-set method for the MPC's dense QP.
//!
//! # Problem
//! `min 1/2 z^T P z + q^T z  s.t.  A z <= b`, `P = blkdiag(2H, 2 sigma I)` positive definite
//! (the QP of [`crate::mpc`], rows in the same order), `n = 3 Nc + Np` variables.
//!
//! # Method (DAQP-style, Arnstrom, Bemporad and Axehill 2022)
//! With `P = L L^T` (`L = blkdiag(L_U, sqrt(2 sigma) I)`, `L_U` the prefactorised Cholesky
//! factor of `2H`) and the unconstrained optimum `z_u = -P^{-1} q`, the substitution
//! `z = z_u + L^{-T} v` turns the QP into a least-distance problem
//!
//! ```text
//! min 1/2 ||v||^2  s.t.  M v <= d,   M = A L^{-T},  d = b - A z_u
//! ```
//!
//! whose dual on a working set `W` is `G_W lambda = -d_W`, `G_W = M_W M_W^T`, with the primal
//! `v = -M_W^T lambda`. The iteration keeps `lambda >= 0` (dual feasibility):
//! - if the working-set solution `lambda*` is `>= 0`, take it; if then every row holds
//!   (`d - M v >= -tol`) the point is optimal, otherwise the most violated row joins `W`;
//! - otherwise step from `lambda` towards `lambda*` until the first multiplier reaches zero
//!   and drop that row (ratio test; ties go to the most negative `lambda*`, then the lowest
//!   position);
//! - a row that is linearly dependent on `W` (pivot of the Gram factor below
//!   [`PIVOT_REL`] of its norm) is not factorised: with `m_j = M_W^T p`, the multipliers move
//!   along `(-p, 1)`, which leaves `v` unchanged, until a multiplier of `W` reaches zero; that
//!   row is dropped and `j` enters. If no multiplier decreases the QP is infeasible (cannot
//!   happen for this QP: `U = 0`, `eps` large is feasible) and the tier gives up.
//!
//! Rows of `M`: hard rows (input and increment bounds) are constant, `M_hard = A_hard L_U^{-T}`
//! precomputed; soft rows rotate with the yaw like `A` does, so their `U` part is
//! `M_c + cos(psi) M_cos + sin(psi) M_sin` (precomputed) and their slack part is the single
//! entry `-1/sqrt(2 sigma)`; slack-sign rows are `-e_k / sqrt(2 sigma)`. The Cholesky factor of
//! the working set's Gram matrix is kept and updated: a row joins with one forward
//! substitution (`O(|W|^2)`), a dropped row leaves by a rank-one update of the trailing block
//! (`O(|W|^2)`).
//!
//! # Warm start
//! The working set starts from the previous period's final active set, shifted one stage
//! (the row of stage `i` then is the row of stage `i - 1` now; rows of the last stage are also
//! kept where they were), with `lambda = 0` (dual feasible, so the method is correct from any
//! start; a row that is not active any more is dropped by the first ratio test). Without
//! history all slack-sign rows start active (`eps = 0` is the common case).
//!
//! # Guards
//! At most `max_iterations` iterations (anti-cycling guard: ties are broken by a fixed rule, and
//! the cap ends any cycle the rule does not prevent), a wall-clock deadline checked every
//! iteration, and the final point is accepted only after an independent KKT check on the
//! original QP ([`KktResiduals`]): every row within `PRIMAL_TOL`, multipliers `>= 0`, complementarity,
//! and the stationarity residual `P z + q + A^T y` within `STATIONARITY_TOL` relative to the
//! size of its terms. Anything else is a [`Outcome::Failed`] and the step goes to Clarabel.
use std::time::Instant;

use nalgebra::{DMatrix, DVector};

/// A row whose Gram pivot is below this fraction of its squared norm is treated as linearly
/// dependent on the working set.
pub(crate) const PIVOT_REL: f64 = 1e-10;
/// Primal tolerance: a row is violated when `a^T z - b > PRIMAL_TOL (1 + |b|)`.
pub(crate) const PRIMAL_TOL: f64 = 1e-9;
/// Stationarity tolerance, relative to `1 + max(|q|, |P z|, |A^T y|)` (infinity norms).
pub(crate) const STATIONARITY_TOL: f64 = 1e-9;

/// What the tier returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
    /// certified optimum in the workspace's `z`, after this many iterations
    Optimal(u32),
    /// the deadline passed before the method finished
    Deadline,
    /// no certified optimum (iteration cap, numerical trouble, failed KKT check)
    Failed,
}

/// The KKT residuals of the dual active-set tier's last candidate point, on the original QP
/// (see [`Mpc::last_kkt`](super::Mpc::last_kkt)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KktResiduals {
    /// largest `(a^T z - b) / (1 + |b|)` over all rows (<= 0 when every row holds)
    pub primal: f64,
    /// smallest multiplier
    pub dual_min: f64,
    /// largest `|a_r^T z - b_r| / (1 + |b_r|)` over the rows with a positive multiplier
    pub complementarity: f64,
    /// `||P z + q + A^T y||_inf / (1 + max term)`
    pub stationarity: f64,
}

impl KktResiduals {
    /// `true` when the point is certified optimal.
    #[must_use]
    pub fn certified(&self) -> bool {
        self.primal <= PRIMAL_TOL && self.dual_min >= 0.0 && self.complementarity <= PRIMAL_TOL && self.stationarity <= STATIONARITY_TOL
    }
}

/// The constant data of the tier (part of [`super::MpcShared`]).
pub(crate) struct DualData {
    nut: usize,
    np: usize,
    n: usize,
    m: usize,
    soft_start: usize,
    eps_start: usize,
    /// soft rows per prediction step (6 speed rows, 12 with the geofence)
    soft_per_step: usize,
    /// rows of the input block and of the increment block per control step
    hard_per_step: usize,
    nc: usize,
    /// `L_U`, lower triangular, `2H = L_U L_U^T`
    l_u: DMatrix<f64>,
    /// `2H`, for the stationarity check
    two_h: DMatrix<f64>,
    two_sigma: f64,
    rho: f64,
    /// `1 / sqrt(2 sigma)`
    inv_sqrt_2sigma: f64,
    /// `U` parts of the rows of `M`, row-major `nut` wide: hard rows, then the soft rows'
    /// constant, cosine and sine parts
    m_hard: Vec<f64>,
    m_soft_const: Vec<f64>,
    m_soft_cos: Vec<f64>,
    m_soft_sin: Vec<f64>,
    /// prediction step of each soft row (its slack)
    soft_step: Vec<usize>,
}

/// `x <- L^{-1} x` for the leading `n x n` block of the row-major `cap`-wide lower
/// triangular `l`.
pub(crate) fn forward_substitute(l: &[f64], cap: usize, n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l[i * cap + k] * x[k];
        }
        x[i] = s / l[i * cap + i];
    }
}

/// `x <- L^{-T} x` for the leading `n x n` block of the row-major `cap`-wide lower
/// triangular `l`.
pub(crate) fn backward_substitute(l: &[f64], cap: usize, n: usize, x: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= l[k * cap + i] * x[k];
        }
        x[i] = s / l[i * cap + i];
    }
}

/// What [`DualData::new`] needs from the QP assembly.
pub(crate) struct DualSetup<'a> {
    pub nc: usize,
    pub np: usize,
    pub nu: usize,
    pub soft_start: usize,
    pub soft_per_step: usize,
    /// dense hard rows, `soft_start x 3Nc`
    pub a_hard: &'a DMatrix<f64>,
    /// `U` parts of the soft rows as `(const, cos, sin)` dense rows, `soft x 3Nc` each
    pub a_soft: [&'a DMatrix<f64>; 3],
    pub soft_step: Vec<usize>,
    pub l_u: DMatrix<f64>,
    pub two_h: DMatrix<f64>,
    pub sigma: f64,
    pub rho: f64,
}

/// `L^{-1} a` for each row of `rows`, returned row-major.
fn transformed_rows(l_u: &DMatrix<f64>, rows: &DMatrix<f64>) -> Vec<f64> {
    let nut = rows.ncols();
    let mut out = Vec::with_capacity(rows.nrows() * nut);
    let mut col = DVector::zeros(nut);
    for r in 0..rows.nrows() {
        for i in 0..nut {
            col[i] = rows[(r, i)];
        }
        l_u.solve_lower_triangular_mut(&mut col);
        out.extend(col.iter());
    }
    out
}

impl DualData {
    pub(crate) fn new(s: DualSetup<'_>) -> Self {
        let nut = s.nc * s.nu;
        let soft = s.soft_step.len();
        let eps_start = s.soft_start + soft;
        let two_sigma = 2.0 * s.sigma;
        Self {
            nut,
            np: s.np,
            n: nut + s.np,
            m: eps_start + s.np,
            soft_start: s.soft_start,
            eps_start,
            soft_per_step: s.soft_per_step,
            hard_per_step: 2 * s.nu,
            nc: s.nc,
            m_hard: transformed_rows(&s.l_u, s.a_hard),
            m_soft_const: transformed_rows(&s.l_u, s.a_soft[0]),
            m_soft_cos: transformed_rows(&s.l_u, s.a_soft[1]),
            m_soft_sin: transformed_rows(&s.l_u, s.a_soft[2]),
            soft_step: s.soft_step,
            l_u: s.l_u,
            two_h: s.two_h,
            two_sigma,
            rho: s.rho,
            inv_sqrt_2sigma: 1.0 / two_sigma.sqrt(),
        }
    }

    /// Row `r` of `A` one period later: the same constraint one stage earlier (`None` for
    /// stage 0), and whether the row is in the last stage (kept in place as well).
    pub(crate) fn shifted(&self, r: usize) -> (Option<usize>, bool) {
        let block = |start: usize, per: usize, stages: usize| {
            let stage = (r - start) / per;
            ((stage > 0).then(|| r - per), stage + 1 == stages)
        };
        let inc_start = self.nc * self.hard_per_step;
        if r < inc_start {
            block(0, self.hard_per_step, self.nc)
        } else if r < self.soft_start {
            block(inc_start, self.hard_per_step, self.nc)
        } else if r < self.eps_start {
            block(self.soft_start, self.soft_per_step, self.np)
        } else {
            block(self.eps_start, 1, self.np)
        }
    }
}

/// The per-step data the tier reads.
pub(crate) struct Problem<'a> {
    pub q: &'a [f64],
    pub b: &'a [f64],
    pub a_colptr: &'a [usize],
    pub a_rowval: &'a [usize],
    pub a_nz: &'a [f64],
    /// `(cos psi, sin psi)` of the yaw `A` was built for
    pub cos_sin: (f64, f64),
    /// unconstrained optimum of the `U` block, `-(2H)^{-1} q_U`
    pub u_unc: &'a DVector<f64>,
}

/// The tier's workspace (part of [`super::Mpc`]): every buffer is allocated once.
pub(crate) struct DualWorkspace {
    cap: usize,
    /// the working set, in order of entry
    pub(crate) rows: Vec<usize>,
    /// membership of each QP row in `rows`
    in_w: Vec<bool>,
    /// `U` parts of the working rows of `M`, row-major `nut` wide, `cap` rows
    mu: Vec<f64>,
    /// slack entry of each working row (`usize::MAX`: none)
    meps: Vec<usize>,
    /// whether each working row has a `U` part (slack-sign rows have none)
    has_u: Vec<bool>,
    /// Cholesky factor of the Gram matrix `M_W M_W^T` of the working rows, row-major
    /// `cap x cap`, lower triangle
    l: Vec<f64>,
    /// scratch of the rank-one update after a drop
    upd: Vec<f64>,
    lam: Vec<f64>,
    lam_star: Vec<f64>,
    tmp: Vec<f64>,
    /// candidate row: `U` part and Gram column
    cand_u: Vec<f64>,
    cand_g: Vec<f64>,
    d: Vec<f64>,
    slack: Vec<f64>,
    /// the point `z` and scratch vectors
    pub(crate) z: Vec<f64>,
    v_u: DVector<f64>,
    v_e: Vec<f64>,
    pu: DVector<f64>,
    y: Vec<f64>,
    grad: Vec<f64>,
    /// residuals of the last KKT check
    pub(crate) last_kkt: Option<KktResiduals>,
}

impl DualWorkspace {
    pub(crate) fn new(data: &DualData) -> Self {
        let cap = data.n;
        Self {
            cap,
            rows: Vec::with_capacity(cap),
            in_w: vec![false; data.m],
            mu: vec![0.0; cap * data.nut],
            meps: vec![usize::MAX; cap],
            has_u: vec![false; cap],
            l: vec![0.0; cap * cap],
            upd: vec![0.0; cap],
            lam: vec![0.0; cap],
            lam_star: vec![0.0; cap],
            tmp: vec![0.0; cap],
            cand_u: vec![0.0; data.nut],
            cand_g: vec![0.0; cap],
            d: vec![0.0; data.m],
            slack: vec![0.0; data.m],
            z: vec![0.0; data.n],
            v_u: DVector::zeros(data.nut),
            v_e: vec![0.0; data.np],
            pu: DVector::zeros(data.nut),
            y: vec![0.0; data.m],
            grad: vec![0.0; data.n],
            last_kkt: None,
        }
    }

    /// Write the `U` part of row `r` of `M` into `cand_u`; return its slack entry.
    fn load_row(&mut self, data: &DualData, r: usize, (c, s): (f64, f64)) -> usize {
        let nut = data.nut;
        if r < data.soft_start {
            self.cand_u.copy_from_slice(&data.m_hard[r * nut..(r + 1) * nut]);
            usize::MAX
        } else if r < data.eps_start {
            let i = r - data.soft_start;
            let rng = i * nut..(i + 1) * nut;
            for (((o, a0), ac), as_) in
                self.cand_u.iter_mut().zip(&data.m_soft_const[rng.clone()]).zip(&data.m_soft_cos[rng.clone()]).zip(&data.m_soft_sin[rng])
            {
                *o = a0 + c * ac + s * as_;
            }
            data.soft_step[i]
        } else {
            self.cand_u.fill(0.0);
            r - data.eps_start
        }
    }

    /// Gram products of the loaded candidate with the working rows (into `cand_g`) and with
    /// itself (returned).
    fn gram_candidate(&mut self, data: &DualData, eps: usize) -> f64 {
        let nut = data.nut;
        let e2 = data.inv_sqrt_2sigma * data.inv_sqrt_2sigma;
        let cand_has_u = self.cand_u.iter().any(|&a| a != 0.0);
        for k in 0..self.rows.len() {
            let mut acc = if cand_has_u && self.has_u[k] {
                self.mu[k * nut..(k + 1) * nut].iter().zip(&self.cand_u).map(|(a, b)| a * b).sum()
            } else {
                0.0
            };
            if eps != usize::MAX && self.meps[k] == eps {
                acc += e2;
            }
            self.cand_g[k] = acc;
        }
        let own: f64 = if cand_has_u { self.cand_u.iter().map(|a| a * a).sum() } else { 0.0 };
        own + if eps == usize::MAX { 0.0 } else { e2 }
    }

    /// Try to append the loaded candidate `r` (Gram column in `cand_g`, own product `gjj`):
    /// `true` if it was independent and joined. On `false` `tmp` holds `L^{-1} g_j`.
    fn try_append(&mut self, r: usize, eps: usize, gjj: f64, nut: usize) -> bool {
        let (w, cap) = (self.rows.len(), self.cap);
        // forward substitution: l_w = L^{-1} g_j (also when W is full: the exchange needs it)
        let mut norm2 = 0.0;
        for i in 0..w {
            let mut s = self.cand_g[i];
            for k in 0..i {
                s -= self.l[i * cap + k] * self.tmp[k];
            }
            let li = s / self.l[i * cap + i];
            self.tmp[i] = li;
            norm2 += li * li;
        }
        let pivot = gjj - norm2;
        // with `cap = n` independent rows every further row depends on them
        if w == cap || pivot.is_nan() || pivot <= PIVOT_REL * gjj {
            return false;
        }
        self.l[w * cap..w * cap + w].copy_from_slice(&self.tmp[..w]);
        self.l[w * cap + w] = pivot.sqrt();
        self.mu[w * nut..(w + 1) * nut].copy_from_slice(&self.cand_u);
        self.has_u[w] = self.cand_u.iter().any(|&a| a != 0.0);
        self.meps[w] = eps;
        self.lam[w] = 0.0;
        self.rows.push(r);
        self.in_w[r] = true;
        true
    }

    /// Drop the working row at position `k`. The factor of the remaining rows keeps rows
    /// `< k`; the rows below lose column `k`, which comes back as a rank-one update of the
    /// trailing block (`L22' L22'^T = L22 L22^T + l_k l_k^T`, Givens-style, `O(|W|^2)`).
    fn remove(&mut self, k: usize, nut: usize) -> bool {
        let (w, cap) = (self.rows.len(), self.cap);
        let r = self.rows.remove(k);
        self.in_w[r] = false;
        for i in k..w - 1 {
            self.lam[i] = self.lam[i + 1];
            self.meps[i] = self.meps[i + 1];
            self.has_u[i] = self.has_u[i + 1];
            self.mu.copy_within((i + 1) * nut..(i + 2) * nut, i * nut);
        }
        // shift rows k+1.. of L up by one and drop column k (kept in `upd`)
        for i in k + 1..w {
            self.upd[i - k - 1] = self.l[i * cap + k];
            let (dst, src) = ((i - 1) * cap, i * cap);
            self.l.copy_within(src..src + k, dst);
            self.l.copy_within((src + k + 1)..=(src + i), dst + k);
        }
        // rank-one update of the trailing block, rows and columns k..w-1
        for i in k..w - 1 {
            let lii = self.l[i * cap + i];
            let xi = self.upd[i - k];
            let rr = lii.hypot(xi);
            if !(rr.is_finite() && rr > 0.0) {
                return false;
            }
            let (c, s) = (rr / lii, xi / lii);
            self.l[i * cap + i] = rr;
            for j in i + 1..w - 1 {
                let lji = (self.l[j * cap + i] + s * self.upd[j - k]) / c;
                self.upd[j - k] = c * self.upd[j - k] - s * lji;
                self.l[j * cap + i] = lji;
            }
        }
        true
    }

    /// `out = G_W^{-1} rhs` with the factor (forward then backward substitution).
    fn gram_solve(l: &[f64], cap: usize, w: usize, out: &mut [f64]) {
        forward_substitute(l, cap, w, out);
        backward_substitute(l, cap, w, out);
    }

    /// The primal point of the multipliers `lam` on the working set: `z = z_u + L^{-T} v`,
    /// `v = -M_W^T lam`, and the slacks `b - A z` of all rows.
    fn primal(&mut self, data: &DualData, p: &Problem<'_>) {
        let nut = data.nut;
        self.v_u.fill(0.0);
        self.v_e.fill(0.0);
        for (k, &lk) in self.lam[..self.rows.len()].iter().enumerate() {
            for (v, mu) in self.v_u.iter_mut().zip(&self.mu[k * nut..(k + 1) * nut]) {
                *v -= lk * mu;
            }
            if self.meps[k] != usize::MAX {
                self.v_e[self.meps[k]] += lk * data.inv_sqrt_2sigma;
            }
        }
        data.l_u.tr_solve_lower_triangular_mut(&mut self.v_u);
        let eps_unc = -data.rho / data.two_sigma;
        for i in 0..nut {
            self.z[i] = p.u_unc[i] + self.v_u[i];
        }
        for k in 0..data.np {
            self.z[nut + k] = eps_unc + self.v_e[k] * data.inv_sqrt_2sigma;
        }
        super::qp::csc_mul(p.a_colptr, p.a_rowval, p.a_nz, &self.z, &mut self.slack);
        for (s, b) in self.slack.iter_mut().zip(p.b) {
            *s = b - *s;
        }
    }

    /// Run the method from the shifted `warm` set (see the module documentation); on
    /// [`Outcome::Optimal`] the certified point is in `z` and the final active set in `rows`.
    pub(crate) fn solve(
        &mut self,
        data: &DualData,
        p: &Problem<'_>,
        warm: &[usize],
        max_iterations: u32,
        deadline: Option<Instant>,
    ) -> Outcome {
        let (nut, cap) = (data.nut, self.cap);
        self.last_kkt = None;
        for &r in &self.rows {
            self.in_w[r] = false;
        }
        self.rows.clear();
        // d = b - A z_u
        let eps_unc = -data.rho / data.two_sigma;
        for i in 0..nut {
            self.z[i] = p.u_unc[i];
        }
        for k in 0..data.np {
            self.z[nut + k] = eps_unc;
        }
        super::qp::csc_mul(p.a_colptr, p.a_rowval, p.a_nz, &self.z, &mut self.d);
        for (d, b) in self.d.iter_mut().zip(p.b) {
            *d = b - *d;
        }
        // warm start: the shifted previous active set (or all slack-sign rows), independent rows only
        let seed = |this: &mut Self, r: usize| {
            if r < data.m && !this.in_w[r] {
                let eps = this.load_row(data, r, p.cos_sin);
                let gjj = this.gram_candidate(data, eps);
                this.try_append(r, eps, gjj, nut);
            }
        };
        if warm.is_empty() {
            for r in data.eps_start..data.m {
                seed(self, r);
            }
        } else {
            for &r in warm {
                let (shifted, last) = data.shifted(r);
                if let Some(s) = shifted {
                    seed(self, s);
                }
                if last {
                    seed(self, r);
                }
            }
        }

        let mut iterations = 0;
        loop {
            if iterations >= max_iterations {
                return Outcome::Failed;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return Outcome::Deadline;
            }
            iterations += 1;
            let w = self.rows.len();
            for (ls, r) in self.lam_star[..w].iter_mut().zip(&self.rows) {
                *ls = -self.d[*r];
            }
            Self::gram_solve(&self.l, cap, w, &mut self.lam_star);
            if !self.lam_star[..w].iter().all(|v| v.is_finite()) {
                return Outcome::Failed;
            }
            if self.lam_star[..w].iter().all(|&v| v >= 0.0) {
                self.lam[..w].copy_from_slice(&self.lam_star[..w]);
                self.primal(data, p);
                // most violated row outside W (lowest index on ties)
                let mut worst = None;
                let mut worst_v = 0.0;
                for (r, (s, b)) in self.slack.iter().zip(p.b).enumerate() {
                    let v = -s / (1.0 + b.abs());
                    if v > 0.1 * PRIMAL_TOL && v > worst_v && !self.in_w[r] {
                        worst_v = v;
                        worst = Some(r);
                    }
                }
                let Some(j) = worst else {
                    return self.certify(data, p, iterations);
                };
                if !self.add(data, p, j) {
                    return Outcome::Failed;
                }
            } else {
                // ratio test towards lambda*: first multiplier to reach zero leaves
                let mut block = None;
                let mut best = (f64::INFINITY, 0.0);
                for k in 0..w {
                    let (l0, l1) = (self.lam[k], self.lam_star[k]);
                    if l1 < 0.0 {
                        let alpha = l0 / (l0 - l1);
                        if alpha < best.0 || (alpha == best.0 && l1 < best.1) {
                            best = (alpha, l1);
                            block = Some(k);
                        }
                    }
                }
                let Some(k) = block else { return Outcome::Failed };
                let alpha = best.0;
                for i in 0..w {
                    self.lam[i] += alpha * (self.lam_star[i] - self.lam[i]);
                }
                if !self.remove(k, nut) {
                    return Outcome::Failed;
                }
            }
        }
    }

    /// Add violated row `j`; when it depends on the working set, first exchange it for the
    /// blocking row (see the module documentation). `false`: infeasible or numerical trouble.
    fn add(&mut self, data: &DualData, p: &Problem<'_>, j: usize) -> bool {
        let (nut, cap) = (data.nut, self.cap);
        for _ in 0..=cap {
            let eps = self.load_row(data, j, p.cos_sin);
            let gjj = self.gram_candidate(data, eps);
            if self.try_append(j, eps, gjj, nut) {
                return true;
            }
            let w = self.rows.len();
            if w == 0 {
                return false; // a zero row: nothing to do
            }
            // m_j = M_W^T p with p = G^{-1} g_j = L^{-T} (L^{-1} g_j); tmp holds L^{-1} g_j
            backward_substitute(&self.l, cap, w, &mut self.tmp);
            let mut block = None;
            let mut best = f64::INFINITY;
            for k in 0..w {
                if self.tmp[k] > 0.0 {
                    let t = self.lam[k] / self.tmp[k];
                    if t < best {
                        best = t;
                        block = Some(k);
                    }
                }
            }
            let Some(k) = block else { return false };
            for i in 0..w {
                self.lam[i] -= best * self.tmp[i];
            }
            if !self.remove(k, nut) {
                return false;
            }
            // j enters with multiplier `best` once appended (set after the append below)
            let eps = self.load_row(data, j, p.cos_sin);
            let gjj = self.gram_candidate(data, eps);
            if self.try_append(j, eps, gjj, nut) {
                let last = self.rows.len() - 1;
                self.lam[last] = best;
                return true;
            }
        }
        false
    }

    /// KKT check of the point in `z` with multipliers `lam` on `rows`, on the original QP.
    fn certify(&mut self, data: &DualData, p: &Problem<'_>, iterations: u32) -> Outcome {
        let kkt = self.kkt(data, p);
        self.last_kkt = Some(kkt);
        if kkt.certified() {
            Outcome::Optimal(iterations)
        } else {
            Outcome::Failed
        }
    }

    fn kkt(&mut self, data: &DualData, p: &Problem<'_>) -> KktResiduals {
        let (nut, w) = (data.nut, self.rows.len());
        self.y.fill(0.0);
        let mut dual_min = f64::INFINITY;
        for (k, &r) in self.rows.iter().enumerate() {
            self.y[r] = self.lam[k];
            dual_min = dual_min.min(self.lam[k]);
        }
        if w == 0 {
            dual_min = 0.0;
        }
        // slacks b - A z (z is the current point)
        super::qp::csc_mul(p.a_colptr, p.a_rowval, p.a_nz, &self.z, &mut self.slack);
        let (mut primal, mut compl) = (f64::NEG_INFINITY, 0.0_f64);
        for (r, (az, b)) in self.slack.iter().zip(p.b).enumerate() {
            let rel = (az - b) / (1.0 + b.abs());
            primal = primal.max(rel);
            if self.y[r] > 0.0 {
                compl = compl.max(rel.abs());
            }
        }
        // P z + q + A^T y
        for i in 0..nut {
            self.pu[i] = self.z[i];
        }
        self.v_u.gemv(1.0, &data.two_h, &self.pu, 0.0);
        let mut scale = 0.0_f64;
        for i in 0..nut {
            self.grad[i] = self.v_u[i] + p.q[i];
            scale = scale.max(self.v_u[i].abs()).max(p.q[i].abs());
        }
        for k in 0..data.np {
            let pz = data.two_sigma * self.z[nut + k];
            self.grad[nut + k] = pz + p.q[nut + k];
            scale = scale.max(pz.abs()).max(p.q[nut + k].abs());
        }
        for j in 0..data.n {
            let mut acc = 0.0;
            for t in p.a_colptr[j]..p.a_colptr[j + 1] {
                acc += p.a_nz[t] * self.y[p.a_rowval[t]];
            }
            scale = scale.max(acc.abs());
            self.grad[j] += acc;
        }
        let stat = self.grad.iter().fold(0.0_f64, |a, g| a.max(g.abs())) / (1.0 + scale);
        KktResiduals { primal, dual_min, complementarity: compl, stationarity: stat }
    }
}
