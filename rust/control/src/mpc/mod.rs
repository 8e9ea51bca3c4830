//! Upper layer: H-infinity robust MPC (paper Eqs. 1-7, Table 1): a certified fast path, a
//! warm-started dual active-set tier and Clarabel, under a time budget.
//!
//! # Prediction model
//! The DTLPV translational model of [`model`]: state `x = [p, v]` (m, m/s, world frame),
//! optionally `[p, v, phi, theta]` with a first-order attitude lag ([`AttitudeModel`]),
//! input `u = [phi_ref rad, theta_ref rad, T_ref - m g  N]`, disturbance `d` (translational
//! acceleration, m/s^2), scheduled by the yaw `psi` (frozen over the horizon) and discretised
//! exactly (zero-order hold) at the MPC period `dt_s`.
//!
//! # The QP
//! Stacked prediction (Eq. 4), in the yaw-aligned frame:
//! `X = Psi x + Phi U + O u_prev + Gamma D`, `U = [du(k) .. du(k+Nc-1)]`,
//! `D = D_hat + d_nom Delta` with `D_hat` the observer's estimate held over the horizon and
//! `Delta` the deviation in units of `d_nom` ([`MpcConfig::disturbance_unit_mps2`]).
//! Cost (Eq. 1), min over `U, eps`, max over `Delta`:
//!
//! ```text
//! J = ||X - X_ref||^2_Qbar + ||U||^2_Rbar - gamma^2 ||Delta||^2 + sigma ||eps||^2 + rho 1^T eps
//! ```
//!
//! With `E = Psi x + Phi U + O u_prev + Gamma D_hat - X_ref` and `Gamma_s = d_nom Gamma`, the
//! inner maximum is attained at `Delta* = (gamma^2 I - Gamma_s^T Qbar Gamma_s)^{-1} Gamma_s^T Qbar E`
//! and equals `E^T Qtilde E` with
//! `Qtilde = Qbar + Qbar Gamma_s (gamma^2 I - Gamma_s^T Qbar Gamma_s)^{-1} Gamma_s^T Qbar`,
//! valid (concave in `Delta`) iff `gamma > gamma_min = sqrt(lambda_max(Gamma_s^T Qbar Gamma_s))`;
//! [`Mpc::new`] ([`MpcShared::new`]) refuses other values with [`ControlError::InadmissibleGamma`].
//! The decision vector is `z = [U (3 Nc); eps (Np)]` and Clarabel solves
//!
//! ```text
//! minimise   1/2 z^T P z + q^T z,   P = blkdiag(2 H, 2 sigma I),  H = Phi^T Qtilde Phi + Rbar,
//!                                   q = [2 Phi^T Qtilde E_0; rho 1],  E_0 = E(U = 0)
//! subject to A z + s = b,  s in R^m_+  (one nonnegative cone), rows in this order:
//!   input bounds (Eq. 5)      u_min - u_prev <= L_i U <= u_max - u_prev,      i < Nc   (2 * 3 Nc rows)
//!   increment bounds (Eq. 6)  -du_max <= du_i <= du_max,                       i < Nc   (2 * 3 Nc rows)
//!   speed limits (Eq. 7)      -v_max - eps_k <= v_world(k) <= v_max + eps_k,   k <= Np  (6 Np rows)
//!   geofence (Eq. 7, option)  p_min - eps_k <= p_world(k) <= p_max + eps_k,    k <= Np  (6 Np rows)
//!   slack sign                eps_k >= 0                                                 (Np rows)
//! ```
//!
//! with `u_min = [-tilt, -tilt, T_min - m g]`, `u_max = [tilt, tilt, T_max - m g]` and one slack per
//! prediction step shared by that step's state constraints.
//!
//! # Yaw invariance and what is updated
//! The model satisfies `A(psi) = S A(0) S^T`, `B(psi) = S B(0)`, with `S` rotating the x-y
//! pairs of `p` and `v`. Because the weights are isotropic in x-y ([`MpcConfig`] has one
//! weight for both), `Qtilde(psi) = S Qtilde(0) S^T` and the Hessian `H` does not depend on yaw:
//! it is assembled and Cholesky-factorised once. Per step only `q` and `b` change, and `A`'s
//! values in the speed and geofence rows (world-frame rows are rotations of yaw-frame rows);
//! `A`'s pattern is fixed (entries that vanish at some yaw are stored as explicit zeros).
//! Clarabel is given the new data with `update_q`, `update_b`, `update_A`. Its presolve is
//! disabled (a presolved problem refuses updates) and zero dropping is off; equilibration
//! stays on: Clarabel's update path reapplies the scaling computed at setup.
//!
//! # Fast path
//! The unconstrained optimum `U* = -(2H)^{-1} q_U`, `eps = 0` is computed with the
//! prefactorised Cholesky factor. If `A z* <= b` holds row by row it satisfies the KKT
//! conditions of the QP (the slack rows are the only active ones and their multipliers are
//! `rho >= 0`), so it is the QP's optimum and Clarabel is not called ([`MpcStatus::FastPath`]).
//!
//! If it violates only hard rows (input or increment bounds), a short primal active-set
//! sequence follows: add the most violated hard row to the working set `W`, solve the
//! equality-constrained problem `U = U* - (2H)^{-1} A_W^T lambda`,
//! `(A_W (2H)^{-1} A_W^T) lambda = A_W U* - b_W` with the same factor, and repeat (at most
//! [`MpcConfig::active_set_max`] rows). The result is returned, again as `FastPath`, only when
//! it is certified optimal by the KKT conditions: stationarity holds by construction, every row
//! holds (`A z <= b`, soft rows with `eps = 0`) and `lambda >= 0`. Otherwise (a negative
//! multiplier, a violated soft row, a singular working set, or too many rows) the step goes to
//! Clarabel. [`Mpc::last_active_set`] tells how many rows were held active.
//!
//! # Tier 2: warm-started dual active set
//! When the fast path cannot certify the step, the dual active-set method of `active_set.rs`
//! (DAQP-style, on the least-distance form `min 1/2 ||v||^2 s.t. A L^{-T} v <= b - A z_u`
//! with the same Cholesky factor) starts from the previous period's active set, shifted one
//! stage, and returns [`MpcStatus::ActiveSet`] only after an independent KKT check of the
//! point on the original QP ([`Mpc::last_kkt`]). It allocates nothing. An iteration cap
//! ([`MpcConfig::active_set_iterations`]) guards against cycling; then Clarabel solves the step.
//! After a step with active constraints the fast path only tries the unconstrained optimum.
//!
//! # Time budget
//! [`MpcConfig::time_budget_us`] (off by default for reproducibility; [`MpcConfig::REAL_TIME_BUDGET_US`]
//! for real-time use) bounds a step: tier 2 checks the deadline every iteration and
//! Clarabel gets the rest as its `time_limit`; a step past it applies the shifted previous
//! plan with [`MpcStatus::BudgetExceeded`]. [`Mpc::counters`] counts the steps per tier and
//! the fallbacks.
//!
//! # Fallback policy
//! When Clarabel does not return a usable solution (infeasible, iteration limit, numerical
//! error, non-finite result), the budget runs out or the input is not finite, [`Mpc::solve`] applies the next input
//! of the last good plan (shifted by one step per failure, clipped to the bounds); when that
//! plan is exhausted or absent it commands hover (`phi = theta = 0`, `T = m g`). The solution
//! then has `fallback = true` and the status says why. It never panics and never returns NaN.
//!
//! # Sharing
//! Everything that depends only on the [`MpcConfig`] and [`VehicleModel`] (prediction, Hessian
//! factor, cost map, QP structure, bounds, the Clarabel solver) lives in an [`MpcShared`] held
//! through an `Arc`; an [`Mpc`] adds only its workspace and memory (a few kilobytes instead of
//! about a megabyte). [`Mpc::fork`] and [`Mpc::from_shared`] build more instances on one shared
//! part, e.g. one per env of a vector env. The solver sits behind a mutex taken only on the
//! steps that reach Clarabel; since Clarabel restarts from its default point on every solve and
//! each step rewrites `q`, `b` and (when the solver last held another yaw) `A`, an instance's
//! results do not depend on what other instances solved before.
//!
//! # Allocation
//! An `Mpc` owns every buffer its solve loop needs (the workspace is created once in
//! [`Mpc::new`] or [`Mpc::from_shared`], like optimization-engine's `PANOCCache`): after construction [`Mpc::solve`]
//! allocates nothing on the fast path and nothing in its own code on the Clarabel path, whose
//! data updates (`update_q`, `update_b`, `update_A`) copy into the solver built at setup.
//! Measured with a counting allocator (`tests/mpc_api.rs`): 0 allocations per fast-path or
//! active-set step;
//! 1 short-lived block (about 400 bytes, freed within the call) per Clarabel step, made by
//! Clarabel 0.11's own timer bookkeeping (`InnerTimer::reset` drops and rebuilds a nested timer
//! map on every `solve()`), which cannot be switched off from outside.
mod active_set;
pub mod config;
pub mod model;
pub mod prediction;
pub mod qp;

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

pub use config::{AttitudeModel, Geofence, MpcConfig, VehicleModel};
pub use model::{continuous_model, discrete_model, discretize_zoh, rotation_zyx, translational_acceleration, LinearModel};
pub use prediction::Prediction;
pub use active_set::KktResiduals;
pub use qp::{CscData, QpData, QpStructure};

use crate::error::ControlError;
use active_set::{DualData, DualSetup, DualWorkspace, Outcome, Problem};
use model::NU;
use qp::{assemble, csc_mul, Entry};

/// Outcome of one MPC step: which tier produced the command, or why a fallback was used.
///
/// The one status vocabulary of the MPC, the flight log ([`crate::log::MpcStepStatus`] is this
/// type) and the bindings ([`MpcStatus::as_str`]). The tiers, cheapest first: [`FastPath`],
/// [`ActiveSet`], Clarabel ([`Solved`], [`AlmostSolved`]); the fallbacks: [`BudgetExceeded`],
/// [`Infeasible`], [`MaxIterations`], [`NumericalError`].
///
/// [`FastPath`]: MpcStatus::FastPath
/// [`ActiveSet`]: MpcStatus::ActiveSet
/// [`Solved`]: MpcStatus::Solved
/// [`AlmostSolved`]: MpcStatus::AlmostSolved
/// [`BudgetExceeded`]: MpcStatus::BudgetExceeded
/// [`Infeasible`]: MpcStatus::Infeasible
/// [`MaxIterations`]: MpcStatus::MaxIterations
/// [`NumericalError`]: MpcStatus::NumericalError
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum MpcStatus {
    /// No MPC solve in this control period (the MPC runs at a lower rate and its plan is
    /// held); used by the flight log, never returned by [`Mpc::solve`].
    #[default]
    NotRun,
    /// Tier 1: the optimum was found without an iterative solver: the unconstrained optimum
    /// satisfied every constraint, or a small active set of input/increment bounds was
    /// certified optimal by the KKT conditions ([`Mpc::last_active_set`] tells which).
    FastPath,
    /// Tier 2: the warm-started dual active-set method found the optimum and it passed the
    /// KKT check ([`Mpc::last_kkt`]).
    ActiveSet,
    /// Tier 3: Clarabel converged to full accuracy.
    Solved,
    /// Tier 3: Clarabel converged to reduced accuracy; the solution is used.
    AlmostSolved,
    /// Fallback: the step's time budget ([`MpcConfig::time_budget_us`]) ran out before a tier
    /// finished; the shifted previous plan (else hover) is applied.
    BudgetExceeded,
    /// Fallback: Clarabel found the problem (primal or dual) infeasible.
    Infeasible,
    /// Fallback: Clarabel hit its iteration limit.
    MaxIterations,
    /// Fallback: non-finite input, non-finite result or a numerical failure inside Clarabel.
    NumericalError,
}

impl MpcStatus {
    /// `true` for the outcomes whose input is the QP's (approximate) optimum.
    #[must_use]
    pub fn is_ok(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved | Self::FastPath | Self::ActiveSet)
    }

    /// `true` when the command came from the fallback policy (shifted plan or hover).
    #[must_use]
    pub fn is_fallback(self) -> bool {
        matches!(self, Self::BudgetExceeded | Self::Infeasible | Self::MaxIterations | Self::NumericalError)
    }

    /// `true` when Clarabel reported infeasibility.
    #[must_use]
    pub fn is_infeasible(self) -> bool {
        matches!(self, Self::Infeasible)
    }

    /// Name used in CSV logs, JSON reports and the Python env's info.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::NotRun => "not_run",
            Self::FastPath => "fast_path",
            Self::ActiveSet => "active_set",
            Self::Solved => "solved",
            Self::AlmostSolved => "almost_solved",
            Self::BudgetExceeded => "budget_exceeded",
            Self::Infeasible => "infeasible",
            Self::MaxIterations => "max_iterations",
            Self::NumericalError => "numerical_error",
        }
    }

    fn from_clarabel(status: SolverStatus) -> Self {
        match status {
            SolverStatus::Solved => Self::Solved,
            SolverStatus::AlmostSolved => Self::AlmostSolved,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => Self::Infeasible,
            SolverStatus::MaxIterations => Self::MaxIterations,
            SolverStatus::MaxTime => Self::BudgetExceeded,
            _ => Self::NumericalError,
        }
    }
}

/// Per-instance counts of MPC steps by outcome (see [`Mpc::counters`]); zeroed by
/// [`Mpc::reset`] and [`Mpc::reset_counters`], so after a flight they are that flight's.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MpcCounters {
    /// steps solved ([`Mpc::solve`] and its variants, bad input included)
    pub solves: u64,
    /// steps solved by the fast path ([`MpcStatus::FastPath`])
    pub fast_path: u64,
    /// steps solved by the active-set tier ([`MpcStatus::ActiveSet`])
    pub active_set: u64,
    /// steps solved by Clarabel ([`MpcStatus::Solved`], [`MpcStatus::AlmostSolved`])
    pub clarabel: u64,
    /// fallbacks because the time budget ran out ([`MpcStatus::BudgetExceeded`])
    pub budget_fallbacks: u64,
    /// other fallbacks: infeasible, iteration limit, numerical error, bad input
    pub failure_fallbacks: u64,
}

impl MpcCounters {
    fn record(&mut self, status: MpcStatus) {
        self.solves += 1;
        match status {
            MpcStatus::FastPath => self.fast_path += 1,
            MpcStatus::ActiveSet => self.active_set += 1,
            MpcStatus::Solved | MpcStatus::AlmostSolved => self.clarabel += 1,
            MpcStatus::BudgetExceeded => self.budget_fallbacks += 1,
            MpcStatus::Infeasible | MpcStatus::MaxIterations | MpcStatus::NumericalError | MpcStatus::NotRun => {
                self.failure_fallbacks += 1;
            }
        }
    }
}

/// The result of [`Mpc::solve`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MpcSolution {
    /// outcome of the step
    pub status: MpcStatus,
    /// command to apply: `[phi_ref rad, theta_ref rad, thrust N]` (absolute thrust)
    pub u: Vector3<f64>,
    /// wall time of the whole step (setup of q, b, fast path and/or Clarabel), microseconds
    pub solve_time_us: f64,
    /// iterations of the tier that produced the solution: active-set iterations
    /// ([`MpcStatus::ActiveSet`]) or Clarabel iterations; 0 on the fast path
    pub iterations: u32,
    /// `true` when `u` comes from the fallback policy, not from this step's QP
    pub fallback: bool,
}

/// The last successful plan, world frame (see [`Mpc::plan`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpcPlan {
    /// planned inputs `u(k+i)`, `i = 0..Np`: `[phi_ref rad, theta_ref rad, thrust N]`
    pub inputs: Vec<Vector3<f64>>,
    /// predicted states `x(k+i)`, `i = 1..=Np`, under `D_hat`: `[p m, v m/s]`
    pub states: Vec<Vector6<f64>>,
    /// predicted roll and pitch `x(k+i)`, `i = 1..=Np`, rad (`FirstOrder`); the planned
    /// references with the `Instant` model
    pub attitude: Vec<Vector2<f64>>,
    /// `false` until a solve succeeds, and after the plan is exhausted by fallbacks
    pub valid: bool,
    /// steps since the plan was computed (fallbacks shift it)
    pub age: usize,
}

/// What an [`Mpc`] carries from one step to the next (see [`Mpc::memory`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpcMemory {
    /// previous applied input (deviation from hover): `[phi rad, theta rad, T - m g N]`
    u_prev: Vector3<f64>,
    /// internal roll/pitch estimate (first-order attitude model), rad
    attitude_est: Vector2<f64>,
    /// the last plan
    plan: MpcPlan,
    /// rows active at the last solution (QP row indices), the next step's warm start
    #[serde(default)]
    active_set: Vec<usize>,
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

/// The part of an MPC that depends only on its [`MpcConfig`] and [`VehicleModel`]: the
/// stacked prediction and weights, the prefactorised Hessian, the cost map `2 Phi^T Qtilde`,
/// the constant QP structure (`P`, the pattern and yaw decomposition of `A`, the dense hard
/// rows, the bounds) and one Clarabel solver behind a [`Mutex`].
///
/// Built once ([`MpcShared::new`]) and shared through an [`Arc`] by any number of [`Mpc`]s
/// ([`Mpc::from_shared`], [`Mpc::fork`]), each of which holds only its own workspace and
/// memory. The solver is locked only on the steps that reach Clarabel (the fast paths do not
/// touch it); the lock also holds the yaw the solver's `A` was last built for, so an `Mpc`
/// rewrites `A` whenever the previous user left it at another yaw. Clarabel's result depends
/// only on the data it is given: it starts every solve from its default initial point (no warm
/// start), the equilibration computed at setup is reapplied to every update (`A` too is passed
/// through the update path once at setup, so its scaled values never depend on whether it was
/// rewritten), and `q` and `b` are rewritten on every call, so sharing changes no result
/// (`tests/mpc_api.rs` checks this bit for bit).
pub struct MpcShared {
    config: MpcConfig,
    vehicle: VehicleModel,
    prediction: Prediction,
    n: usize,
    m: usize,
    nu_total: usize,
    /// `2 Phi^T Qtilde`: maps `E_0` (yaw frame) to `q_U`
    kq: DMatrix<f64>,
    chol: Cholesky<f64, Dyn>,
    p_csc: CscData,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    a_const: Vec<f64>,
    a_cos: Vec<f64>,
    a_sin: Vec<f64>,
    soft_rows: Vec<SoftRow>,
    soft_start: usize,
    u_min: Vector3<f64>,
    u_max: Vector3<f64>,
    /// dense hard rows (input and increment bounds), `soft_start x 3Nc`
    a_hard: DMatrix<f64>,
    /// constant data of the active-set tier
    dual: DualData,
    solver: Mutex<SolverSlot>,
}

/// The shared Clarabel solver and the yaw its constraint matrix holds.
struct SolverSlot {
    solver: DefaultSolver<f64>,
    /// yaw whose `A(psi)` values the solver holds (NaN: unknown, rewrite before use)
    a_yaw: f64,
}

/// H-infinity robust MPC on Clarabel.
///
/// An instance holds an [`Arc`] of the immutable [`MpcShared`] part (prediction, factorised
/// Hessian, QP structure, Clarabel solver) and its own workspace and memory (previous input,
/// attitude estimate, plan), all allocated when it is created ([`Mpc::new`],
/// [`Mpc::from_shared`], [`Mpc::fork`]); [`Mpc::solve`] then reuses them (no allocation in this
/// crate's code, see the module documentation). Instances sharing one part give exactly the
/// results of independent ones.
pub struct Mpc {
    shared: Arc<MpcShared>,
    /// values of `A` at yaw `a_yaw`
    a_nz: Vec<f64>,
    a_yaw: f64,
    // workspace
    x0_yaw: DVector<f64>,
    d_yaw: DVector<f64>,
    u_prev_vec: DVector<f64>,
    c: DVector<f64>,
    c_world: DVector<f64>,
    e0: DVector<f64>,
    qu: DVector<f64>,
    u_fast: DVector<f64>,
    x_pred: DVector<f64>,
    du: DVector<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    z: Vec<f64>,
    az: Vec<f64>,
    last_yaw: f64,
    /// working set of the active-set fast path
    w_rows: Vec<usize>,
    /// `(2H)^{-1} a_j` for each working row, columns
    hinv_awt: DMatrix<f64>,
    /// `A_W (2H)^{-1} A_W^T`, row-major `active_set_max^2`, and its Cholesky factor
    s_mat: Vec<f64>,
    s_chol: Vec<f64>,
    lambda: Vec<f64>,
    col_tmp: DVector<f64>,
    active_rows: usize,
    /// workspace of the active-set tier
    dual: DualWorkspace,
    counters: MpcCounters,
    // state
    u_prev: Vector3<f64>,
    attitude_est: Vector2<f64>,
    plan: MpcPlan,
    /// rows active at the last solution (warm start of the active-set tier)
    warm_rows: Vec<usize>,
}

#[derive(Debug, Clone, Copy)]
struct SoftRow {
    /// state index within a stage (0..6)
    state: usize,
    step: usize,
    sign: f64,
    bound: f64,
}

/// `A`'s values at yaw 0 (`a_const + a_cos`), the values Clarabel is set up with.
fn yaw_zero_values(a_const: &[f64], a_cos: &[f64]) -> Vec<f64> {
    a_const.iter().zip(a_cos).map(|(a0, ac)| a0 + ac).collect()
}

impl std::fmt::Debug for MpcShared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcShared")
            .field("config", &self.config)
            .field("vehicle", &self.vehicle)
            .field("n", &self.n)
            .field("m", &self.m)
            .field("gamma_min", &self.prediction.gamma_min)
            .finish_non_exhaustive()
    }
}

impl std::fmt::Debug for Mpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mpc")
            .field("config", &self.shared.config)
            .field("vehicle", &self.shared.vehicle)
            .field("n", &self.shared.n)
            .field("m", &self.shared.m)
            .field("gamma_min", &self.shared.prediction.gamma_min)
            .finish_non_exhaustive()
    }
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

        let settings = solver_settings(&config)?;
        let p_mat = CscMatrix::new(n, n, p_csc.colptr.clone(), p_csc.rowval.clone(), p_csc.nzval.clone());
        let a_mat = CscMatrix::new(m, n, asm.colptr.clone(), asm.rowval.clone(), a_nz.clone());
        let q0 = vec![0.0; n];
        let b0 = vec![1.0; m];
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let mut solver = DefaultSolver::new(&p_mat, &q0, &a_mat, &b0, &cones, settings)
            .map_err(|e| ControlError::SolverSetup(e.into()))?;
        if !solver.is_data_update_allowed() {
            return Err(ControlError::SolverSetup(crate::error::SolverSetupError::UpdatesRefused));
        }
        // Setup equilibrates A by successive in-place scalings, an update scales the raw values
        // once by the final factors: the two differ in the last bits. Pass A through the update
        // path now, so the solver's A is always the update path's function of its values and a
        // solve depends only on (q, b, A values), never on whether A was rewritten before.
        solver.update_A(&a_nz).map_err(|e| ControlError::SolverSetup(e.into()))?;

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
            solver: Mutex::new(SolverSlot { solver, a_yaw: 0.0 }),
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

    /// The solver, locked. A lock poisoned by a panic inside an earlier solve is taken over:
    /// its `A` is marked unknown (rewritten before the next solve; `q` and `b` always are).
    fn lock_solver(&self) -> MutexGuard<'_, SolverSlot> {
        match self.solver.lock() {
            Ok(guard) => guard,
            Err(poisoned) => {
                let mut guard = poisoned.into_inner();
                guard.a_yaw = f64::NAN;
                self.solver.clear_poison();
                guard
            }
        }
    }
}

impl Mpc {
    /// Build the shared part ([`MpcShared::new`]) and an instance on it, in the initial state.
    ///
    /// # Errors
    /// As [`MpcShared::new`].
    pub fn new(config: MpcConfig, vehicle: VehicleModel) -> Result<Self, ControlError> {
        Ok(Self::from_shared(Arc::new(MpcShared::new(config, vehicle)?)))
    }

    /// An instance on an existing shared part, in the initial state (hover input, no plan).
    /// Allocates only the instance's workspace (a few kilobytes).
    #[must_use]
    pub fn from_shared(shared: Arc<MpcShared>) -> Self {
        let sh = &*shared;
        let (np, nx, nu_total, n, m) = (sh.config.np, sh.prediction.nx, sh.nu_total, sh.n, sh.m);
        let asm = sh.config.active_set_max;
        let hover = sh.vehicle.hover_thrust_n();
        let plan = MpcPlan {
            inputs: vec![Vector3::new(0.0, 0.0, hover); np],
            states: vec![Vector6::zeros(); np],
            attitude: vec![Vector2::zeros(); np],
            valid: false,
            age: 0,
        };
        Self {
            a_nz: yaw_zero_values(&sh.a_const, &sh.a_cos),
            a_yaw: 0.0,
            x0_yaw: DVector::zeros(nx),
            d_yaw: DVector::zeros(3),
            u_prev_vec: DVector::zeros(3),
            c: DVector::zeros(np * nx),
            c_world: DVector::zeros(np * nx),
            e0: DVector::zeros(np * nx),
            qu: DVector::zeros(nu_total),
            u_fast: DVector::zeros(nu_total),
            x_pred: DVector::zeros(np * nx),
            du: DVector::zeros(nu_total),
            q: vec![0.0; n],
            b: vec![0.0; m],
            z: vec![0.0; n],
            az: vec![0.0; m],
            last_yaw: 0.0,
            w_rows: Vec::with_capacity(asm),
            hinv_awt: DMatrix::zeros(nu_total, asm),
            s_mat: vec![0.0; asm * asm],
            s_chol: vec![0.0; asm * asm],
            lambda: vec![0.0; asm],
            col_tmp: DVector::zeros(nu_total),
            active_rows: 0,
            dual: DualWorkspace::new(&sh.dual),
            counters: MpcCounters::default(),
            u_prev: Vector3::zeros(),
            attitude_est: Vector2::zeros(),
            plan,
            warm_rows: Vec::with_capacity(m),
            shared,
        }
    }

    /// A new instance in the initial state sharing this one's immutable part (prediction,
    /// factorised QP, Clarabel solver): what `Mpc::new` with the same configuration and vehicle
    /// would give, without building anything.
    #[must_use]
    pub fn fork(&self) -> Self {
        Self::from_shared(Arc::clone(&self.shared))
    }

    /// The immutable part, for building more instances on it ([`Mpc::from_shared`]).
    #[must_use]
    pub fn shared(&self) -> &Arc<MpcShared> {
        &self.shared
    }

    /// One receding-horizon step from the state `x0 = [p m, v m/s]` (world frame) at yaw `yaw`
    /// (rad), tracking `reference` (`Np` rows `[p_ref, v_ref]` for steps `k+1..k+Np`) under the
    /// observer's translational disturbance estimate `d_hat` (m/s^2, world frame).
    ///
    /// With the `FirstOrder` attitude model the initial roll and pitch are the model's own
    /// one-step prediction from the previous step (zero after [`reset`](Self::reset)); pass
    /// measured values with [`solve_with_attitude`](Self::solve_with_attitude).
    ///
    /// Never fails: bad input (wrong `reference` length, a non-finite value) gives the fallback
    /// command with status [`MpcStatus::NumericalError`]; [`try_solve`](Self::try_solve) returns
    /// the reason instead.
    pub fn solve(
        &mut self,
        x0: &Vector6<f64>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> MpcSolution {
        self.solve_or_fallback(x0, None, yaw, reference, d_hat)
    }

    /// [`solve`](Self::solve) with the measured roll and pitch `attitude = [phi, theta]` (rad)
    /// as the initial attitude state (ignored by the `Instant` attitude model).
    pub fn solve_with_attitude(
        &mut self,
        x0: &Vector6<f64>,
        attitude: &Vector2<f64>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> MpcSolution {
        self.solve_or_fallback(x0, Some(attitude), yaw, reference, d_hat)
    }

    /// [`solve`](Self::solve) that reports bad input as an error (and changes no state then).
    ///
    /// # Errors
    /// [`ControlError::DimensionMismatch`] if `reference.len() != Np`,
    /// [`ControlError::NonFiniteInput`] naming the argument holding a NaN or infinity.
    pub fn try_solve(
        &mut self,
        x0: &Vector6<f64>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> Result<MpcSolution, ControlError> {
        self.try_solve_with_attitude(x0, None, yaw, reference, d_hat)
    }

    /// [`solve_with_attitude`](Self::solve_with_attitude) that reports bad input as an error;
    /// `attitude = None` uses the internal estimate as [`solve`](Self::solve) does.
    ///
    /// # Errors
    /// As [`try_solve`](Self::try_solve).
    pub fn try_solve_with_attitude(
        &mut self,
        x0: &Vector6<f64>,
        attitude: Option<&Vector2<f64>>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> Result<MpcSolution, ControlError> {
        let start = Instant::now();
        self.check_input(x0, attitude, yaw, reference, d_hat)?;
        Ok(self.step(start, x0, attitude, yaw, reference, d_hat))
    }

    /// Forget the previous input (back to hover), the attitude estimate and the plan.
    pub fn reset(&mut self) {
        self.u_prev = Vector3::zeros();
        self.attitude_est = Vector2::zeros();
        self.plan.valid = false;
        self.plan.age = 0;
        let hover = self.shared.vehicle.hover_thrust_n();
        self.plan.inputs.iter_mut().for_each(|u| *u = Vector3::new(0.0, 0.0, hover));
        self.plan.states.iter_mut().for_each(|x| *x = Vector6::zeros());
        self.plan.attitude.iter_mut().for_each(|a| *a = Vector2::zeros());
        self.warm_rows.clear();
        self.counters = MpcCounters::default();
    }

    /// Counts of this instance's steps by outcome since construction or the last
    /// [`reset`](Self::reset) / [`reset_counters`](Self::reset_counters): one flight's counts
    /// when the instance is reset per flight. Not part of [`memory`](Self::memory).
    #[must_use]
    pub fn counters(&self) -> MpcCounters {
        self.counters
    }

    /// Zero the [`counters`](Self::counters) (nothing else changes).
    pub fn reset_counters(&mut self) {
        self.counters = MpcCounters::default();
    }

    /// KKT residuals of the active-set tier's last candidate point (`None` when the tier did
    /// not reach a candidate in the last step). A step with [`MpcStatus::ActiveSet`] had
    /// [`KktResiduals::certified`] residuals.
    #[must_use]
    pub fn last_kkt(&self) -> Option<KktResiduals> {
        self.dual.last_kkt
    }

    /// The state that carries over between steps (previous input, attitude estimate, plan),
    /// for snapshots: a fresh `Mpc` of the same configuration given this memory by
    /// [`restore_memory`](Self::restore_memory) continues exactly as this one.
    #[must_use]
    pub fn memory(&self) -> MpcMemory {
        MpcMemory { u_prev: self.u_prev, attitude_est: self.attitude_est, plan: self.plan.clone(), active_set: self.warm_rows.clone() }
    }

    /// Continue from [`memory`](Self::memory) taken from an `Mpc` of the same configuration.
    ///
    /// # Errors
    /// [`ControlError::DimensionMismatch`] if the plan's horizon differs from this `Mpc`'s.
    pub fn restore_memory(&mut self, memory: &MpcMemory) -> Result<(), ControlError> {
        for (what, expected, got) in [
            ("memory.plan.inputs", self.plan.inputs.len(), memory.plan.inputs.len()),
            ("memory.plan.states", self.plan.states.len(), memory.plan.states.len()),
            ("memory.plan.attitude", self.plan.attitude.len(), memory.plan.attitude.len()),
        ] {
            if got != expected {
                return Err(ControlError::DimensionMismatch { what, expected, got });
            }
        }
        self.u_prev = memory.u_prev;
        self.attitude_est = memory.attitude_est;
        self.plan.clone_from(&memory.plan);
        self.warm_rows.clear();
        self.warm_rows.extend(memory.active_set.iter().copied().filter(|&r| r < self.shared.m));
        Ok(())
    }

    /// The last successful plan: predicted inputs and states over the horizon, world frame.
    #[must_use]
    pub fn plan(&self) -> &MpcPlan {
        &self.plan
    }

    /// The configuration in use.
    #[must_use]
    pub fn config(&self) -> &MpcConfig {
        &self.shared.config
    }

    /// The vehicle data in use.
    #[must_use]
    pub fn vehicle(&self) -> &VehicleModel {
        &self.shared.vehicle
    }

    /// Stacked prediction and weights (yaw-aligned frame).
    #[must_use]
    pub fn prediction(&self) -> &Prediction {
        &self.shared.prediction
    }

    /// Smallest admissible H-infinity gamma for this configuration (scaled units).
    #[must_use]
    pub fn gamma_min(&self) -> f64 {
        self.shared.prediction.gamma_min
    }

    /// The input applied at the previous step, `[phi_ref rad, theta_ref rad, thrust N]`.
    #[must_use]
    pub fn previous_input(&self) -> Vector3<f64> {
        self.u_prev + Vector3::new(0.0, 0.0, self.shared.vehicle.hover_thrust_n())
    }

    /// Number of QP variables `n = 3 Nc + Np` and constraint rows `m`.
    #[must_use]
    pub fn qp_size(&self) -> (usize, usize) {
        (self.shared.n, self.shared.m)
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

    fn check_input(
        &self,
        x0: &Vector6<f64>,
        attitude: Option<&Vector2<f64>>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> Result<(), ControlError> {
        if reference.len() != self.shared.config.np {
            return Err(ControlError::DimensionMismatch {
                what: "reference (rows p_ref, v_ref for steps k+1..k+Np)",
                expected: self.shared.config.np,
                got: reference.len(),
            });
        }
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "x0" });
        }
        if attitude.is_some_and(|a| !a.iter().all(|v| v.is_finite())) {
            return Err(ControlError::NonFiniteInput { what: "attitude" });
        }
        if !yaw.is_finite() {
            return Err(ControlError::NonFiniteInput { what: "yaw" });
        }
        if !reference.iter().all(|r| r.iter().all(|v| v.is_finite())) {
            return Err(ControlError::NonFiniteInput { what: "reference" });
        }
        if !d_hat.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "d_hat" });
        }
        Ok(())
    }

    fn solve_or_fallback(
        &mut self,
        x0: &Vector6<f64>,
        attitude: Option<&Vector2<f64>>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> MpcSolution {
        let start = Instant::now();
        if self.check_input(x0, attitude, yaw, reference, d_hat).is_err() {
            let u = self.fallback_input();
            self.counters.record(MpcStatus::NumericalError);
            return MpcSolution {
                status: MpcStatus::NumericalError,
                u,
                solve_time_us: elapsed_us(start),
                iterations: 0,
                fallback: true,
            };
        }
        self.step(start, x0, attitude, yaw, reference, d_hat)
    }

    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        start: Instant,
        x0: &Vector6<f64>,
        attitude: Option<&Vector2<f64>>,
        yaw: f64,
        reference: &[Vector6<f64>],
        d_hat: &Vector3<f64>,
    ) -> MpcSolution {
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

        // tier 1, fast path: unconstrained optimum, accepted if it satisfies every row
        self.active_rows = 0;
        self.dual.last_kkt = None;
        let (force_clarabel, max_iterations) = (self.shared.config.force_clarabel, self.shared.config.active_set_iterations);
        // `force_clarabel` asks for Clarabel's answer (reference solutions): no budget
        let deadline = (!force_clarabel).then_some(self.shared.config.time_budget_us).flatten().map(|us| start + Duration::from_secs_f64(us * 1e-6));
        if !force_clarabel {
            self.u_fast.copy_from(&self.qu);
            self.u_fast.neg_mut();
            self.shared.chol.solve_mut(&mut self.u_fast);
            // when constraints were active at the last solution, tier 2 (warm-started from
            // them) is cheaper than the fast path's cold hard-row loop (measured on the
            // intensity-8 flights, docs/MPC.md): only the unconstrained check is tried first.
            // The warm set is part of the memory, so replays take the same branch.
            let eps_start = self.shared.m - np;
            let constrained_before = self.warm_rows.iter().any(|&r| r < eps_start)
                || (!self.warm_rows.is_empty() && self.warm_rows.iter().filter(|&&r| r >= eps_start).count() < np);
            let max_rows = if constrained_before && max_iterations > 0 { 0 } else { self.shared.config.active_set_max };
            if self.active_set(max_rows) {
                self.warm_rows.clear();
                self.warm_rows.extend_from_slice(&self.w_rows);
                self.warm_rows.extend(self.shared.m - np..self.shared.m);
                return self.accept(start, MpcStatus::FastPath, 0);
            }
            // tier 2: warm-started dual active set, certified by the KKT check
            if max_iterations > 0 {
                let problem = Problem {
                    q: &self.q,
                    b: &self.b,
                    a_colptr: &self.shared.a_colptr,
                    a_rowval: &self.shared.a_rowval,
                    a_nz: &self.a_nz,
                    cos_sin: (c, s),
                    u_unc: &self.u_fast,
                };
                match self.dual.solve(&self.shared.dual, &problem, &self.warm_rows, max_iterations, deadline) {
                    Outcome::Optimal(iterations) => {
                        self.z.copy_from_slice(&self.dual.z);
                        self.warm_rows.clear();
                        self.warm_rows.extend_from_slice(&self.dual.rows);
                        return self.accept(start, MpcStatus::ActiveSet, iterations);
                    }
                    Outcome::Deadline => return self.fail(start, MpcStatus::BudgetExceeded, 0),
                    Outcome::Failed => {}
                }
            }
        }

        // tier 3: Clarabel on the updated data, under the shared solver's lock, with what is
        // left of the budget as its time limit
        let remaining_s = deadline.map(|d| d.saturating_duration_since(Instant::now()).as_secs_f64());
        if remaining_s.is_some_and(|r| r <= 0.0) {
            return self.fail(start, MpcStatus::BudgetExceeded, 0);
        }
        let (status, iterations) = {
            let mut slot = self.shared.lock_solver();
            let slot = &mut *slot;
            let mut updated = slot.solver.update_q(&self.q).and_then(|()| slot.solver.update_b(&self.b));
            if updated.is_ok() && slot.a_yaw != self.a_yaw {
                // whatever the outcome, A no longer holds the values of `slot.a_yaw`
                slot.a_yaw = f64::NAN;
                updated = slot.solver.update_A(&self.a_nz);
                if updated.is_ok() {
                    slot.a_yaw = self.a_yaw;
                }
            }
            let limited = match remaining_s {
                // Clarabel checks `time_limit` (seconds, from the start of `solve()`) after each
                // iteration; the settings clone copies two short strings (clarabel-0.11.1
                // `DefaultSettings::direct_solve_method`, `chordal_decomposition_merge_method`)
                Some(limit) => {
                    let mut settings = slot.solver.settings().clone();
                    settings.time_limit = limit;
                    slot.solver.update_settings(settings).is_ok()
                }
                None => true,
            };
            if updated.is_err() || !limited {
                (MpcStatus::NumericalError, None)
            } else {
                slot.solver.solve();
                let status = MpcStatus::from_clarabel(slot.solver.solution.status);
                let iterations = slot.solver.solution.iterations;
                let x = &slot.solver.solution.x;
                if status.is_ok() && x.len() == self.shared.n && x.iter().all(|v| v.is_finite()) {
                    self.z.copy_from_slice(x);
                    // warm start of the next step: rows with a positive multiplier
                    let zdual = &slot.solver.solution.z;
                    self.warm_rows.clear();
                    let scale = zdual.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
                    self.warm_rows.extend(zdual.iter().enumerate().filter(|(_, &y)| y > 1e-6 * scale.max(1.0)).map(|(r, _)| r));
                    (status, Some(iterations))
                } else {
                    (if status.is_ok() { MpcStatus::NumericalError } else { status }, Some(iterations))
                }
            }
        };
        match iterations {
            None => self.fail(start, status, 0),
            Some(it) if status.is_ok() => self.accept(start, status, it),
            Some(it) => self.fail(start, status, it),
        }
    }

    /// Rows held active by the active-set fast path in the last step (0: the unconstrained
    /// optimum was feasible, or the step did not end on the fast path).
    #[must_use]
    pub fn last_active_set(&self) -> usize {
        self.active_rows
    }

    /// Starting from the unconstrained optimum in `u_fast`, try to certify the QP optimum on a
    /// small working set of at most `max_rows` hard rows (see the module documentation). On
    /// success `z` holds it.
    fn active_set(&mut self, max_rows: usize) -> bool {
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
                    self.active_rows = self.w_rows.len();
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

    /// Use `self.z` as the step's solution: apply the first increment, store the plan.
    fn accept(&mut self, start: Instant, status: MpcStatus, iterations: u32) -> MpcSolution {
        let (np, nc, nx, nut) = (self.shared.config.np, self.shared.config.nc, self.shared.prediction.nx, self.shared.nu_total);
        let hover = self.shared.vehicle.hover_thrust_n();
        for i in 0..nut {
            self.du[i] = self.z[i];
        }
        self.x_pred.copy_from(&self.c);
        self.x_pred.gemv(1.0, &self.shared.prediction.phi, &self.du, 1.0);
        let a = self.last_yaw;
        let (s, c) = a.sin_cos();
        let mut u = self.u_prev;
        for i in 0..np {
            if i < nc {
                for ch in 0..NU {
                    u[ch] += self.du[i * NU + ch];
                }
            }
            self.plan.inputs[i] = u + Vector3::new(0.0, 0.0, hover);
            let o = i * nx;
            let xp = &self.x_pred;
            self.plan.states[i] = Vector6::new(
                c * xp[o] - s * xp[o + 1],
                s * xp[o] + c * xp[o + 1],
                xp[o + 2],
                c * xp[o + 3] - s * xp[o + 4],
                s * xp[o + 3] + c * xp[o + 4],
                xp[o + 5],
            );
            self.plan.attitude[i] = if nx == 8 { Vector2::new(xp[o + 6], xp[o + 7]) } else { Vector2::new(u[0], u[1]) };
        }
        self.plan.valid = true;
        self.plan.age = 0;
        let u_abs = self.plan.inputs[0];
        self.apply(u_abs);
        self.counters.record(status);
        MpcSolution { status, u: u_abs, solve_time_us: elapsed_us(start), iterations, fallback: false }
    }

    fn fail(&mut self, start: Instant, status: MpcStatus, iterations: u32) -> MpcSolution {
        let u = self.fallback_input();
        self.counters.record(status);
        MpcSolution { status, u, solve_time_us: elapsed_us(start), iterations, fallback: true }
    }

    /// The fallback command (shifted plan, else hover), clipped to the input bounds; applied.
    fn fallback_input(&mut self) -> Vector3<f64> {
        let hover = self.shared.vehicle.hover_thrust_n();
        let mut u = Vector3::new(0.0, 0.0, hover);
        if self.plan.valid && self.plan.age + 1 < self.shared.config.np {
            self.plan.age += 1;
            u = self.plan.inputs[self.plan.age];
        } else {
            self.plan.valid = false;
        }
        let off = Vector3::new(0.0, 0.0, hover);
        let clipped = (u - off).zip_zip_map(&self.shared.u_min, &self.shared.u_max, f64::clamp) + off;
        self.apply(clipped);
        clipped
    }

    /// Record the applied absolute input: previous input and the attitude estimate.
    fn apply(&mut self, u_abs: Vector3<f64>) {
        let hover = self.shared.vehicle.hover_thrust_n();
        let att_now = self.attitude_est;
        self.u_prev = u_abs - Vector3::new(0.0, 0.0, hover);
        if self.shared.prediction.nx == 8 {
            let model = &self.shared.prediction.model;
            let (a, b) = (model.a[(6, 6)], model.b[(6, 0)]);
            let x_att = if self.x0_yaw.len() == 8 { Vector2::new(self.x0_yaw[6], self.x0_yaw[7]) } else { att_now };
            self.attitude_est = x_att * a + Vector2::new(self.u_prev[0], self.u_prev[1]) * b;
        } else {
            self.attitude_est = Vector2::new(self.u_prev[0], self.u_prev[1]);
        }
    }
}

fn solver_settings(config: &MpcConfig) -> Result<DefaultSettings<f64>, ControlError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(config.max_iterations)
        .tol_gap_abs(config.tol_gap)
        .tol_gap_rel(config.tol_gap)
        .tol_feas(config.tol_feas)
        .build()
        .map_err(|e| ControlError::SolverSetup(e.into()))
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
    active_set::forward_substitute(l, cap, n, rhs);
    active_set::backward_substitute(l, cap, n, rhs);
    rhs[..n].iter().all(|v| v.is_finite())
}

fn elapsed_us(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e6
}
