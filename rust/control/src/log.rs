//! Flight log: one record per control step, preallocated, written as CSV.
//!
//! The closed loop pushes one [`FlightRecord`] per control period; [`crate::metrics`] computes
//! every figure of merit from the log. Create the log with
//! [`FlightLog::for_duration`] (or [`FlightLog::with_capacity`]) so that `push` never
//! reallocates during a flight.
//!
//! CSV layout ([`FlightLog::write_csv`]): one header line, then one line per record, columns in
//! [`FlightLog::csv_header`] order; floats in Rust's shortest round-trip form, a missing MPC
//! solve time as an empty cell, the MPC status as its name.
use std::io::{self, Write};

use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// What the MPC did in a control period: the MPC's own status ([`MpcStatus`](crate::mpc::MpcStatus), the one status
/// vocabulary; [`NotRun`](crate::mpc::MpcStatus::NotRun) in periods without a solve), under the log's name.
pub use crate::mpc::MpcStatus as MpcStepStatus;

/// One control step of a flight.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FlightRecord {
    /// time, s
    pub t: f64,
    /// position (world, z up), m
    pub p: [f64; 3],
    /// reference position, m
    pub p_ref: [f64; 3],
    /// velocity (world), m/s
    pub v: [f64; 3],
    /// Z-Y-X Euler angles `[phi, theta, psi]`, rad
    pub euler: [f64; 3],
    /// body rates `[p, q, r]`, rad/s
    pub omega: [f64; 3],
    /// MPC command `[phi_ref, theta_ref, psi_ref (rad), T_ref (N)]`
    pub u_ref: [f64; 4],
    /// PID outputs `[tau_x, tau_y, tau_z (N m), dT (N)]`
    pub pid: [f64; 4],
    /// rotor speed commands, rad/s
    pub rotor: [f64; 4],
    /// gain-adjustment factor in use
    pub alpha: [f64; 12],
    /// attitude-bank SMDOB estimate `[d_p, d_q, d_r (rad/s^2), d_z (m/s^2)]`
    pub d_hat: [f64; 4],
    /// translational SMDOB estimate, m/s^2 (world)
    pub d_hat_translational: [f64; 3],
    /// true disturbance acceleration (the part absent from the calm twin run), m/s^2 (world)
    pub disturbance_accel: [f64; 3],
    /// MPC status in this period
    pub mpc_status: MpcStepStatus,
    /// MPC solve time when it ran, s
    pub mpc_solve_time: Option<f64>,
}

/// Column groups of the CSV: name prefix and width.
const COLUMNS: [(&str, &[&str]); 14] = [
    ("t", &[""]),
    ("p", &["x", "y", "z"]),
    ("p_ref", &["x", "y", "z"]),
    ("v", &["x", "y", "z"]),
    ("euler", &["phi", "theta", "psi"]),
    ("omega", &["p", "q", "r"]),
    ("u_ref", &["phi", "theta", "psi", "thrust"]),
    ("pid", &["tau_x", "tau_y", "tau_z", "thrust"]),
    ("rotor", &["1", "2", "3", "4"]),
    (
        "alpha",
        &["0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "10", "11"],
    ),
    ("d_hat", &["p", "q", "r", "z"]),
    ("d_hat_tr", &["x", "y", "z"]),
    ("a_dist", &["x", "y", "z"]),
    ("mpc", &["status", "solve_time"]),
];

/// Per-control-step records of one flight.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FlightLog {
    records: Vec<FlightRecord>,
}

impl FlightLog {
    /// A log holding `records` (in time order).
    #[must_use]
    pub fn from_records(records: Vec<FlightRecord>) -> Self {
        Self { records }
    }

    /// An empty log with room for `steps` records.
    #[must_use]
    pub fn with_capacity(steps: usize) -> Self {
        Self {
            records: Vec::with_capacity(steps),
        }
    }

    /// An empty log with room for a flight of `duration` s at control period `dt` s
    /// (`ceil(duration / dt) + 1` records).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a non-finite or negative `duration`, or a bad `dt`.
    pub fn for_duration(duration: f64, dt: f64) -> Result<Self, ControlError> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "duration",
                value: duration,
                reason: "must be finite and >= 0 s".into(),
            });
        }
        crate::smdob::check_dt(dt)?;
        let steps = (duration / dt).ceil();
        if steps > 1e8 {
            return Err(ControlError::InvalidParameter {
                name: "duration",
                value: duration,
                reason: "more than 1e8 control steps".into(),
            });
        }
        Ok(Self::with_capacity(steps as usize + 1))
    }

    /// Append a record (no allocation while within the preallocated capacity).
    pub fn push(&mut self, record: FlightRecord) {
        self.records.push(record);
    }

    /// The records, in time order.
    #[must_use]
    pub fn records(&self) -> &[FlightRecord] {
        &self.records
    }

    /// Number of records.
    #[must_use]
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether the log is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// Remove every record, keeping the capacity.
    pub fn clear(&mut self) {
        self.records.clear();
    }

    /// Column names of the CSV, comma-separated (no newline).
    #[must_use]
    pub fn csv_header() -> String {
        let mut names = Vec::new();
        for (prefix, suffixes) in COLUMNS {
            for s in suffixes {
                if s.is_empty() {
                    names.push(prefix.to_string());
                } else {
                    names.push(format!("{prefix}_{s}"));
                }
            }
        }
        names.join(",")
    }

    /// Write the header and every record as CSV.
    ///
    /// # Errors
    /// Any I/O error of `out`.
    pub fn write_csv<W: Write>(&self, out: &mut W) -> io::Result<()> {
        writeln!(out, "{}", Self::csv_header())?;
        for r in &self.records {
            write!(out, "{}", r.t)?;
            let groups: [&[f64]; 12] = [
                &r.p,
                &r.p_ref,
                &r.v,
                &r.euler,
                &r.omega,
                &r.u_ref,
                &r.pid,
                &r.rotor,
                &r.alpha,
                &r.d_hat,
                &r.d_hat_translational,
                &r.disturbance_accel,
            ];
            for g in groups {
                for x in g {
                    write!(out, ",{x}")?;
                }
            }
            write!(out, ",{}", r.mpc_status.as_str())?;
            match r.mpc_solve_time {
                Some(s) => writeln!(out, ",{s}")?,
                None => writeln!(out, ",")?,
            }
        }
        Ok(())
    }
}
