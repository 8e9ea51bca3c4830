//! What one MPC step reports: the tier that produced the command or the reason for a fallback
//! ([`MpcStatus`]), the result ([`MpcSolution`]) and the per-instance counts by outcome
//! ([`MpcCounters`]).
use clarabel::solver::SolverStatus;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[cfg(doc)]
use super::{Mpc, MpcConfig};

/// Outcome of one MPC step: which tier produced the command, or why a fallback was used.
///
/// The one status vocabulary of the MPC, the flight log ([`crate::log::MpcStepStatus`] is this
/// type) and the bindings ([`MpcStatus::as_str`]). The tiers, cheapest first: [`FastPath`],
/// [`DualActiveSet`], Clarabel ([`Solved`], [`AlmostSolved`]); the fallbacks: [`BudgetExceeded`],
/// [`Infeasible`], [`MaxIterations`], [`NumericalError`].
///
/// [`FastPath`]: MpcStatus::FastPath
/// [`DualActiveSet`]: MpcStatus::DualActiveSet
/// [`Solved`]: MpcStatus::Solved
/// [`AlmostSolved`]: MpcStatus::AlmostSolved
/// [`BudgetExceeded`]: MpcStatus::BudgetExceeded
/// [`Infeasible`]: MpcStatus::Infeasible
/// [`MaxIterations`]: MpcStatus::MaxIterations
/// [`NumericalError`]: MpcStatus::NumericalError
///
/// Serialized names are stable: serde writes the variant names, except `DualActiveSet`, which
/// is written and read as `"ActiveSet"`; [`MpcStatus::as_str`] gives `"active_set"` for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum MpcStatus {
    /// No MPC solve in this control period (the MPC runs at a lower rate and its plan is
    /// held); used by the flight log, never returned by [`Mpc::solve`].
    #[default]
    NotRun,
    /// Tier 1: the optimum was found without an iterative solver: the unconstrained optimum
    /// satisfied every constraint, or the optimum on a small working set of input/increment
    /// bounds was certified by the KKT conditions ([`Mpc::last_working_set`] tells its size).
    FastPath,
    /// Tier 2: the warm-started dual active-set method found the optimum and it passed the
    /// KKT check ([`Mpc::last_kkt`]). Serialized as `"ActiveSet"`, [`as_str`](Self::as_str)
    /// `"active_set"`.
    #[serde(rename = "ActiveSet")]
    DualActiveSet,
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
        matches!(self, Self::Solved | Self::AlmostSolved | Self::FastPath | Self::DualActiveSet)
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
            Self::DualActiveSet => "active_set",
            Self::Solved => "solved",
            Self::AlmostSolved => "almost_solved",
            Self::BudgetExceeded => "budget_exceeded",
            Self::Infeasible => "infeasible",
            Self::MaxIterations => "max_iterations",
            Self::NumericalError => "numerical_error",
        }
    }

    pub(super) fn from_clarabel(status: SolverStatus) -> Self {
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
    /// steps solved by the dual active-set tier ([`MpcStatus::DualActiveSet`]); serialized as
    /// `active_set`
    #[serde(rename = "active_set")]
    pub dual_active_set: u64,
    /// steps solved by Clarabel ([`MpcStatus::Solved`], [`MpcStatus::AlmostSolved`])
    pub clarabel: u64,
    /// fallbacks because the time budget ran out ([`MpcStatus::BudgetExceeded`])
    pub budget_fallbacks: u64,
    /// other fallbacks: infeasible, iteration limit, numerical error, bad input
    pub failure_fallbacks: u64,
}

impl MpcCounters {
    pub(super) fn record(&mut self, status: MpcStatus) {
        self.solves += 1;
        match status {
            MpcStatus::FastPath => self.fast_path += 1,
            MpcStatus::DualActiveSet => self.dual_active_set += 1,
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
    /// ([`MpcStatus::DualActiveSet`]) or Clarabel iterations; 0 on the fast path
    pub iterations: u32,
    /// `true` when `u` comes from the fallback policy, not from this step's QP
    pub fallback: bool,
}
