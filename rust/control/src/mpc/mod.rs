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
//! # Files
//! Split along the solve: `status.rs` (what a step reports), `assemble.rs` (the QP:
//! its constant structure in [`MpcShared::new`], its per-step vectors), `fast_path.rs` (tier 1
//! and its working set), `dual.rs` (tier 2, the dual active set), `fallback.rs` (tier 3,
//! Clarabel, and the fallback policy); this file holds the types, the public API and the tier
//! order of one step.
//!
//! # Fast path (tier 1)
//! The unconstrained optimum `U* = -(2H)^{-1} q_U`, `eps = 0` is computed with the
//! prefactorised Cholesky factor. If `A z* <= b` holds row by row it satisfies the KKT
//! conditions of the QP (the slack rows are the only active ones and their multipliers are
//! `rho >= 0`), so it is the QP's optimum and Clarabel is not called ([`MpcStatus::FastPath`]).
//!
//! If it violates only hard rows (input or increment bounds), the fast path's own working set
//! follows (a short primal active-set sequence, distinct from tier 2's dual active set): add the most violated hard row to the working set `W`, solve the
//! equality-constrained problem `U = U* - (2H)^{-1} A_W^T lambda`,
//! `(A_W (2H)^{-1} A_W^T) lambda = A_W U* - b_W` with the same factor, and repeat (at most
//! [`MpcConfig::active_set_max`] rows, the config's name for this working set's cap). The result is returned, again as `FastPath`, only when
//! it is certified optimal by the KKT conditions: stationarity holds by construction, every row
//! holds (`A z <= b`, soft rows with `eps = 0`) and `lambda >= 0`. Otherwise (a negative
//! multiplier, a violated soft row, a singular working set, or too many rows) the step goes to
//! Clarabel. [`Mpc::last_working_set`] tells how many rows were held active.
//!
//! # Tier 2: warm-started dual active set
//! When the fast path cannot certify the step, the dual active-set method of `dual.rs`
//! (DAQP-style, on the least-distance form `min 1/2 ||v||^2 s.t. A L^{-T} v <= b - A z_u`
//! with the same Cholesky factor) starts from the previous period's active set, shifted one
//! stage, and returns [`MpcStatus::DualActiveSet`] only after an independent KKT check of the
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
//! Measured with a counting allocator (`tests/alloc/mpc_api.rs`): 0 allocations per fast-path or
//! dual active-set step;
//! 1 short-lived block (about 400 bytes, freed within the call) per Clarabel step, made by
//! Clarabel 0.11's own timer bookkeeping (`InnerTimer::reset` drops and rebuilds a nested timer
//! map on every `solve()`), which cannot be switched off from outside.
mod assemble;
pub mod config;
mod dual;
mod fallback;
mod fast_path;
pub mod model;
pub mod prediction;
pub mod qp;
mod status;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

pub use assemble::QpVectors;
pub use config::{AttitudeModel, Geofence, MpcConfig, VehicleModel};
pub use dual::KktResiduals;
pub use model::{continuous_model, discrete_model, discretize_zoh, rotation_zyx, translational_acceleration, LinearModel};
pub use prediction::Prediction;
pub use qp::{CscData, QpData, QpStructure};
pub use status::{MpcCounters, MpcSolution, MpcStatus};

use crate::error::ControlError;
use assemble::{yaw_zero_values, SoftRow};
use dual::{DualData, DualWorkspace, Outcome, Problem};
use fallback::SolverSlot;
use model::NU;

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
    /// rows active at the last solution (QP row indices), the next step's warm start;
    /// serialized as `active_set`
    #[serde(default, rename = "active_set")]
    warm_rows: Vec<usize>,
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
/// (`tests/alloc/mpc_api.rs` checks this bit for bit).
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
    /// constant data of the dual active-set tier
    dual: DualData,
    solver: Mutex<SolverSlot>,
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
    /// working set of the fast path (its own primal active set of hard rows)
    w_rows: Vec<usize>,
    /// `(2H)^{-1} a_j` for each working row, columns
    hinv_awt: DMatrix<f64>,
    /// `A_W (2H)^{-1} A_W^T`, row-major `active_set_max^2`, and its Cholesky factor
    s_mat: Vec<f64>,
    s_chol: Vec<f64>,
    lambda: Vec<f64>,
    col_tmp: DVector<f64>,
    /// rows the fast path held active in the last step
    working_set_len: usize,
    /// workspace of the dual active-set tier
    dual: DualWorkspace,
    counters: MpcCounters,
    // state
    u_prev: Vector3<f64>,
    attitude_est: Vector2<f64>,
    plan: MpcPlan,
    /// rows active at the last solution (warm start of the dual active-set tier)
    warm_rows: Vec<usize>,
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
            working_set_len: 0,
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
    /// not reach a candidate in the last step). A step with [`MpcStatus::DualActiveSet`] had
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
        MpcMemory { u_prev: self.u_prev, attitude_est: self.attitude_est, plan: self.plan.clone(), warm_rows: self.warm_rows.clone() }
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
        self.warm_rows.extend(memory.warm_rows.iter().copied().filter(|&r| r < self.shared.m));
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
        self.update_qp(x0, attitude, yaw, reference, d_hat);
        let np = self.shared.config.np;
        let (s, c) = yaw.sin_cos();

        // tier 1, fast path: unconstrained optimum, accepted if it satisfies every row
        self.working_set_len = 0;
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
            if self.certify_working_set(max_rows) {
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
                        return self.accept(start, MpcStatus::DualActiveSet, iterations);
                    }
                    Outcome::Deadline => return self.fail(start, MpcStatus::BudgetExceeded, 0),
                    Outcome::Failed => {}
                }
            }
        }

        // tier 3: Clarabel, then the fallback
        self.clarabel_tier(start, deadline)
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

fn elapsed_us(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e6
}
