//! Tier 3 and the fallback policy: Clarabel (its settings, its setup on the assembled QP, the
//! shared solver behind its lock, the solve on the step's data) and, when no tier gives a usable
//! solution, the next input of the last good plan or hover (see the
//! [module documentation](super#fallback-policy)).
use std::sync::MutexGuard;
use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use nalgebra::Vector3;

use super::qp::CscData;
use super::{elapsed_us, Mpc, MpcConfig, MpcShared, MpcSolution, MpcStatus};
use crate::error::{ControlError, SolverSetupError};

/// The shared Clarabel solver and the yaw its constraint matrix holds.
pub(super) struct SolverSlot {
    pub(super) solver: DefaultSolver<f64>,
    /// yaw whose `A(psi)` values the solver holds (NaN: unknown, rewrite before use)
    pub(super) a_yaw: f64,
}

impl SolverSlot {
    /// Clarabel set up on the assembled QP: `P`, and `A` (`m` rows, pattern `a_colptr`,
    /// `a_rowval`) with its values `a_nz` at yaw 0, one nonnegative cone; presolve off (a
    /// presolved problem refuses updates), zero dropping off.
    ///
    /// # Errors
    /// [`ControlError::SolverSetup`] if Clarabel refuses the settings or the data, or would
    /// refuse data updates.
    pub(super) fn new(
        config: &MpcConfig,
        p_csc: &CscData,
        m: usize,
        a_colptr: &[usize],
        a_rowval: &[usize],
        a_nz: &[f64],
    ) -> Result<Self, ControlError> {
        let n = p_csc.n;
        let settings = solver_settings(config)?;
        let p_mat = CscMatrix::new(n, n, p_csc.colptr.clone(), p_csc.rowval.clone(), p_csc.nzval.clone());
        let a_mat = CscMatrix::new(m, n, a_colptr.to_vec(), a_rowval.to_vec(), a_nz.to_vec());
        let q0 = vec![0.0; n];
        let b0 = vec![1.0; m];
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let mut solver = DefaultSolver::new(&p_mat, &q0, &a_mat, &b0, &cones, settings)
            .map_err(|e| ControlError::SolverSetup(e.into()))?;
        if !solver.is_data_update_allowed() {
            return Err(ControlError::SolverSetup(SolverSetupError::UpdatesRefused));
        }
        // Setup equilibrates A by successive in-place scalings, an update scales the raw values
        // once by the final factors: the two differ in the last bits. Pass A through the update
        // path now, so the solver's A is always the update path's function of its values and a
        // solve depends only on (q, b, A values), never on whether A was rewritten before.
        solver.update_A(&a_mat.nzval).map_err(|e| ControlError::SolverSetup(e.into()))?;
        Ok(Self { solver, a_yaw: 0.0 })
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

impl MpcShared {
    /// The solver, locked. A lock poisoned by a panic inside an earlier solve is taken over:
    /// its `A` is marked unknown (rewritten before the next solve; `q` and `b` always are).
    pub(super) fn lock_solver(&self) -> MutexGuard<'_, SolverSlot> {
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
    /// Tier 3: Clarabel on the step's data (`q`, `b` and, when the shared solver last held
    /// another yaw, `A`), under the shared solver's lock, with what is left of the budget
    /// (`deadline`) as its time limit. A usable solution is accepted, anything else falls back.
    pub(super) fn clarabel_tier(&mut self, start: Instant, deadline: Option<Instant>) -> MpcSolution {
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

    pub(super) fn fail(&mut self, start: Instant, status: MpcStatus, iterations: u32) -> MpcSolution {
        let u = self.fallback_input();
        self.counters.record(status);
        MpcSolution { status, u, solve_time_us: elapsed_us(start), iterations, fallback: true }
    }

    /// The fallback command (shifted plan, else hover), clipped to the input bounds; applied.
    pub(super) fn fallback_input(&mut self) -> Vector3<f64> {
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
}
