//! Where a run stands and what one outer period did.
use serde::{Deserialize, Serialize};

use crate::mpc::MpcStatus;

/// Why a run ended early.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CrashReason {
    /// a state component became NaN or infinite
    NonFiniteState,
    /// |roll| or |pitch| beyond the limit
    Tilt,
    /// position error beyond the limit
    LostTrack,
    /// below the floor
    Floor,
    /// outside the scenario's geofence
    Geofence,
}

impl CrashReason {
    /// A short human-readable reason.
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            Self::NonFiniteState => "non-finite state",
            Self::Tilt => "roll or pitch beyond the tilt limit",
            Self::LostTrack => "position error beyond the tracking limit",
            Self::Floor => "hit the floor",
            Self::Geofence => "left the geofence",
        }
    }
}

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightStatus {
    /// still flying
    Running,
    /// the whole duration was flown
    Finished,
    /// ended early
    Crashed(CrashReason),
}

/// What one outer period did (the env's `info` and the metrics are built from this).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// time at the end of the period, s
    pub t: f64,
    /// true position at the end of the period, m
    pub p: [f64; 3],
    /// reference position at the end of the period, m
    pub p_ref: [f64; 3],
    /// distance from the reference at the end of the period, m
    pub position_error_m: f64,
    /// the MPC's status this period (`None` for the cascade)
    pub mpc_status: Option<MpcStatus>,
    /// the MPC's wall time this period, us (0 for the cascade)
    pub mpc_solve_time_us: f64,
    /// whether the MPC's command came from its fallback
    pub mpc_fallback: bool,
    /// MPC fallbacks so far in this run (budget exceeded, infeasible, iteration limit,
    /// numerical error); 0 for the cascade
    pub mpc_fallbacks: u64,
    /// the `alpha` applied this period
    pub alpha: [f64; 12],
    /// mean absolute change of the normalised PID outputs between inner steps (chattering)
    pub chattering: f64,
    /// change of the normalised PID outputs over the period (control increment)
    pub control_increment: f64,
    /// status after the period
    pub status: FlightStatus,
}

