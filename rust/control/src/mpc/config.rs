//! Configuration of the robust MPC and the vehicle data its prediction model needs.
//!
//! Every field carries its unit. [`MpcConfig::validate`] checks each field on its own and
//! names the offending one; [`MpcConfig::validate_with`] also checks the fields that only
//! make sense against a vehicle (the thrust bounds must bracket the hover thrust).
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// Vehicle data used by the translational prediction model.
///
/// The closed loop fills it from the nominal vehicle (`QuadParams`); the defaults are that
/// vehicle's: the paper's Table 4 (m = 1.2 kg, g = 9.81 m/s^2) and the plant's linear drag
/// `k_d = 0.25 N s/m` (our choice, the paper gives none; `QuadParams::default().k_d`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleModel {
    /// vehicle mass, kg (> 0)
    pub mass_kg: f64,
    /// gravitational acceleration, m/s^2 (> 0)
    pub gravity_mps2: f64,
    /// linear translational drag coefficient `k_d`, N s/m (>= 0): drag force `-k_d v`
    pub drag_n_s_per_m: f64,
}

impl Default for VehicleModel {
    fn default() -> Self {
        Self { mass_kg: 1.2, gravity_mps2: 9.81, drag_n_s_per_m: 0.25 }
    }
}

impl VehicleModel {
    /// Hover thrust `m g`, N.
    #[must_use]
    pub fn hover_thrust_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// Check every field; the error names the field.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a non-finite or out-of-range field.
    pub fn validate(&self) -> Result<(), ControlError> {
        positive("vehicle.mass_kg", self.mass_kg)?;
        positive("vehicle.gravity_mps2", self.gravity_mps2)?;
        nonnegative("vehicle.drag_n_s_per_m", self.drag_n_s_per_m)?;
        Ok(())
    }
}

/// How the prediction model represents the inner attitude loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AttitudeModel {
    /// The attitude follows `phi_ref`, `theta_ref` instantly: state `x = [p, v]` (6).
    Instant,
    /// First-order lag `phi' = (phi_ref - phi) / tau_att`, same for theta:
    /// state `x = [p, v, phi, theta]` (8). The default: it tracks better when the inner
    /// loop has a lag (see `docs/MPC.md`, "Choice of the attitude model").
    FirstOrder,
}

/// An axis-aligned box the position must stay in (soft, through the slack), world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geofence {
    /// lower corner `[x, y, z]`, m
    pub min_m: [f64; 3],
    /// upper corner `[x, y, z]`, m
    pub max_m: [f64; 3],
}

/// Settings of the H-infinity robust MPC (paper Eqs. 1-7, Table 1).
///
/// Weights are per stage and isotropic in the horizontal plane (one weight for x and y):
/// this makes the QP Hessian independent of yaw, so it is factorised once (see the module
/// documentation of [`crate::mpc`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcConfig {
    /// MPC sample period, s (default 0.05 = 20 Hz)
    pub dt_s: f64,
    /// prediction horizon `Np`, steps (Table 1: 20)
    pub np: usize,
    /// control horizon `Nc`, steps (Table 1: 8), `1 <= Nc <= Np`
    pub nc: usize,
    /// representation of the inner attitude loop in the prediction model
    pub attitude_model: AttitudeModel,
    /// time constant of the first-order attitude model, s (used with `FirstOrder`)
    pub tau_att_s: f64,
    /// position error weight, x and y, 1/m^2
    pub q_pos_xy: f64,
    /// position error weight, z, 1/m^2
    pub q_pos_z: f64,
    /// velocity error weight, x and y, s^2/m^2
    pub q_vel_xy: f64,
    /// velocity error weight, z, s^2/m^2
    pub q_vel_z: f64,
    /// weight on the predicted roll and pitch (attitude model `FirstOrder` only), 1/rad^2
    pub q_att: f64,
    /// increment weights `[dphi_ref 1/rad^2, dtheta_ref 1/rad^2, dT_ref 1/N^2]` (Rbar diagonal)
    pub r_du: [f64; 3],
    /// H-infinity attenuation level `gamma` (paper: 1.5), dimensionless in the scaled units
    pub gamma: f64,
    /// `false` drops the H-infinity term: the nominal MPC with `Qtilde = Qbar`
    pub hinf_enabled: bool,
    /// disturbance unit `d_nom`, m/s^2: the H-infinity term measures `D - D_hat` in units of
    /// `d_nom` (scaled channel `Gamma_s = d_nom Gamma`); see `docs/MPC.md`
    pub disturbance_unit_mps2: f64,
    /// tilt bound on `|phi_ref|` and `|theta_ref|`, rad (Eq. 5)
    pub tilt_max_rad: f64,
    /// lower thrust bound, N (Eq. 5)
    pub thrust_min_n: f64,
    /// upper thrust bound, N (Eq. 5)
    pub thrust_max_n: f64,
    /// increment bounds per MPC step `[rad, rad, N]` (Eq. 6)
    pub du_max: [f64; 3],
    /// soft speed limits `|v_x|, |v_y|, |v_z|`, m/s, world frame (Eq. 7)
    pub v_max_mps: [f64; 3],
    /// optional soft geofence box on the position, world frame (Eq. 7)
    pub geofence: Option<Geofence>,
    /// quadratic slack weight `sigma` (> 0), per (m/s)^2 or m^2 of violation
    pub slack_weight: f64,
    /// linear slack weight `rho` (>= 0): with `rho` large enough the soft constraints are exact
    pub slack_weight_linear: f64,
    /// `true` always calls Clarabel, skipping the fast path and the active-set tier, without a
    /// time budget: reference solutions for tests and benchmarks
    pub force_clarabel: bool,
    /// most input/increment rows the active-set fast path may hold active before it hands the
    /// step to Clarabel (0 disables that path; at most 16)
    pub active_set_max: usize,
    /// iteration cap of the warm-started dual active-set tier (its anti-cycling guard; each
    /// iteration adds or drops one row); 0 disables the tier
    pub active_set_iterations: u32,
    /// hard wall-time budget of one MPC step, microseconds (`None`, the default: unlimited;
    /// real-time use: [`MpcConfig::REAL_TIME_BUDGET_US`] = 500). A step that would exceed it
    /// returns the shifted previous plan with status `BudgetExceeded` instead of a late
    /// answer: the active-set tier checks the deadline every iteration and Clarabel gets what
    /// is left as its `time_limit` (not with `force_clarabel`). Off by default because a budget
    /// makes a step's outcome depend on wall time whenever it is exceeded (a preempted step on
    /// a loaded machine becomes a fallback), which would break the simulator's bit-for-bit
    /// reproducibility (seeded rollouts, snapshots, binary-vs-env parity); counted in
    /// `MpcCounters::budget_fallbacks`
    pub time_budget_us: Option<f64>,
    /// Clarabel iteration limit
    pub max_iterations: u32,
    /// Clarabel absolute and relative duality-gap tolerance (`tol_gap_abs`, `tol_gap_rel`)
    pub tol_gap: f64,
    /// Clarabel feasibility tolerance (`tol_feas`)
    pub tol_feas: f64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.05,
            np: 20,
            nc: 8,
            attitude_model: AttitudeModel::FirstOrder,
            tau_att_s: 0.1,
            q_pos_xy: 10.0,
            q_pos_z: 20.0,
            q_vel_xy: 1.0,
            q_vel_z: 2.0,
            q_att: 0.0,
            r_du: [20.0, 20.0, 0.05],
            gamma: 1.5,
            hinf_enabled: true,
            disturbance_unit_mps2: 0.6,
            tilt_max_rad: 0.35,
            thrust_min_n: 2.0,
            thrust_max_n: 30.0,
            du_max: [0.1, 0.1, 3.0],
            v_max_mps: [3.0, 3.0, 2.0],
            geofence: None,
            slack_weight: 1.0e4,
            slack_weight_linear: 1.0e3,
            force_clarabel: false,
            active_set_max: 16,
            active_set_iterations: 500,
            time_budget_us: None,
            max_iterations: 100,
            tol_gap: 1.0e-8,
            tol_feas: 1.0e-8,
        }
    }
}

impl MpcConfig {
    /// The time budget for real-time use, microseconds: half of the 1 ms compute target for a
    /// whole control period (regulator, MPC, PID, observers); 2-8x the active-set tier's
    /// maxima measured without preemption on the hard flights (60-230 us, `docs/MPC.md`); below
    /// Clarabel's typical 1-2 ms, so that Clarabel only answers steps it can finish in time.
    pub const REAL_TIME_BUDGET_US: f64 = 500.0;

    /// Number of states of the prediction model (6 or 8).
    #[must_use]
    pub fn nx(&self) -> usize {
        match self.attitude_model {
            AttitudeModel::Instant => 6,
            AttitudeModel::FirstOrder => 8,
        }
    }

    /// Check every field on its own; the error names the field.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ControlError> {
        positive("dt_s", self.dt_s)?;
        if self.np == 0 || self.np > 500 {
            return Err(invalid("np", self.np as f64, "must be in 1..=500"));
        }
        if self.nc == 0 || self.nc > self.np {
            return Err(invalid("nc", self.nc as f64, format!("must be in 1..=np (np = {})", self.np)));
        }
        positive("tau_att_s", self.tau_att_s)?;
        nonnegative("q_pos_xy", self.q_pos_xy)?;
        nonnegative("q_pos_z", self.q_pos_z)?;
        nonnegative("q_vel_xy", self.q_vel_xy)?;
        nonnegative("q_vel_z", self.q_vel_z)?;
        nonnegative("q_att", self.q_att)?;
        for (name, r) in ["r_du[0]", "r_du[1]", "r_du[2]"].into_iter().zip(self.r_du) {
            positive(name, r)?;
        }
        positive("gamma", self.gamma)?;
        positive("disturbance_unit_mps2", self.disturbance_unit_mps2)?;
        positive("tilt_max_rad", self.tilt_max_rad)?;
        if self.tilt_max_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(invalid("tilt_max_rad", self.tilt_max_rad, "must be below pi/2"));
        }
        nonnegative("thrust_min_n", self.thrust_min_n)?;
        positive("thrust_max_n", self.thrust_max_n)?;
        if self.thrust_max_n <= self.thrust_min_n {
            return Err(invalid(
                "thrust_max_n",
                self.thrust_max_n,
                format!("must exceed thrust_min_n = {}", self.thrust_min_n),
            ));
        }
        for (name, d) in ["du_max[0]", "du_max[1]", "du_max[2]"].into_iter().zip(self.du_max) {
            positive(name, d)?;
        }
        for (name, v) in ["v_max_mps[0]", "v_max_mps[1]", "v_max_mps[2]"].into_iter().zip(self.v_max_mps) {
            positive(name, v)?;
        }
        if let Some(g) = &self.geofence {
            for i in 0..3 {
                finite(GEOFENCE_MIN[i], g.min_m[i])?;
                finite(GEOFENCE_MAX[i], g.max_m[i])?;
                if g.max_m[i] <= g.min_m[i] {
                    return Err(invalid(
                        GEOFENCE_MAX[i],
                        g.max_m[i],
                        format!("must exceed geofence.min_m[{i}] = {}", g.min_m[i]),
                    ));
                }
            }
        }
        positive("slack_weight", self.slack_weight)?;
        nonnegative("slack_weight_linear", self.slack_weight_linear)?;
        if self.active_set_max > 16 {
            return Err(invalid("active_set_max", self.active_set_max as f64, "must be in 0..=16"));
        }
        if let Some(budget) = self.time_budget_us {
            positive("time_budget_us", budget)?;
        }
        if self.max_iterations == 0 {
            return Err(invalid("max_iterations", 0.0, "must be at least 1"));
        }
        positive("tol_gap", self.tol_gap)?;
        positive("tol_feas", self.tol_feas)?;
        Ok(())
    }

    /// [`validate`](Self::validate) plus the checks against a vehicle: both configs valid and
    /// `thrust_min_n < m g < thrust_max_n` (hover must be an admissible input).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the first bad field.
    pub fn validate_with(&self, vehicle: &VehicleModel) -> Result<(), ControlError> {
        self.validate()?;
        vehicle.validate()?;
        let hover = vehicle.hover_thrust_n();
        if self.thrust_min_n >= hover {
            return Err(invalid(
                "thrust_min_n",
                self.thrust_min_n,
                format!("must be below the hover thrust m g = {hover} N"),
            ));
        }
        if self.thrust_max_n <= hover {
            return Err(invalid(
                "thrust_max_n",
                self.thrust_max_n,
                format!("must exceed the hover thrust m g = {hover} N"),
            ));
        }
        Ok(())
    }
}

const GEOFENCE_MIN: [&str; 3] = ["geofence.min_m[0]", "geofence.min_m[1]", "geofence.min_m[2]"];
const GEOFENCE_MAX: [&str; 3] = ["geofence.max_m[0]", "geofence.max_m[1]", "geofence.max_m[2]"];

fn invalid(name: &'static str, value: f64, reason: impl Into<String>) -> ControlError {
    ControlError::InvalidParameter { name, value, reason: reason.into() }
}

fn finite(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(name, value, "must be finite"))
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, value, "must be finite and > 0"))
    }
}

fn nonnegative(name: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(name, value, "must be finite and >= 0"))
    }
}
