//! The multi-rate closed loop: plant, MPC, observer, adaptive PID and regulator together.
//!
//! # Rates
//!
//! ```text
//! physics (RK4)          physics_hz   (default 1000 Hz)
//! PID + SMDOB + mixer    inner_hz     (default  500 Hz)   physics_hz % inner_hz == 0
//! MPC + regulator        outer_hz     (default   20 Hz)   inner_hz  % outer_hz == 0
//! ```
//!
//! One call of [`FlightLoop::step`] advances one *outer period* (`1 / outer_hz` s): it reads the
//! (noisy) measurement, solves the MPC (or runs the cascade's position loop), applies the
//! period's gain-adjustment factor `alpha`, then runs `inner_hz / outer_hz` PID/observer steps,
//! each holding its rotor command over `physics_hz / inner_hz` physics steps. At the end of the
//! period the 20 features of Eq. 9 are pushed into the regulator's window.
//!
//! # Signal flow of one inner step (hybrid controllers)
//!
//! ```text
//! y      = measure()                                    noisy p, v, Theta, omega
//! d_att  = AttitudeObserver(omega, Theta, v_z; tau_prev, T_prev)       (SMDOB, 4 channels)
//! d_tr   = TranslationalObserver(v, Theta; T_prev)                      (MPC's D_hat)
//! tau,dT = AdaptivePid(Theta_ref - Theta, z_mpc - z, ..., Kff d_att; gains(alpha))
//! Omega  = Mixer^-1(T_ref + dT, tau)           clipped to [0, Omega_max]
//! ```
//!
//! The controller is designed on the **nominal** vehicle parameters; the plant flies the
//! scenario's perturbed ones, so parameter perturbation is a real model mismatch.
//!
//! # Ending
//!
//! A run ends when the reference path's duration (or the scenario's `duration_s`) is flown
//! ([`FlightStatus::Finished`]), or early on a crash ([`CrashReason`]): a non-finite state,
//! roll or pitch beyond `max_tilt_rad`, a position error beyond `max_error_m`, the vehicle below
//! the floor (`floor_margin_m` under the lowest reference point), or a geofence breach.
//!
//! # Snapshots
//!
//! [`FlightLoop::snapshot`] captures every piece of state that influences the future (world with
//! its random streams, observers, PID, feature window, MPC memory, counters) as a serde value;
//! [`FlightLoop::restore`] continues bit-identically. The reference path and configuration are
//! immutable and not part of it.
mod cascade;

use std::sync::Arc;

use nalgebra::{Vector2, Vector3, Vector4, Vector6};
use quadgain_sim::path::{Path, Reference};
use quadgain_sim::state::euler_rate_matrix;
use quadgain_sim::{Geofence, Mixer, QuadParams, Scenario, State, World, WorldConfig};
use serde::{Deserialize, Serialize};

pub use cascade::{CascadeGains, CascadeOuter};

use crate::error::ControlError;
use crate::features::{step_features, FeatureWindow, DEFAULT_WINDOW};
use crate::log::{FlightLog, FlightRecord};
use crate::metrics::{Metrics, MetricsConfig, RunOutcome, StepSpec};
use crate::mpc::{Mpc, MpcConfig, MpcMemory, MpcShared, MpcStatus, VehicleModel};
use crate::pid::{AdaptivePid, PidConfig, PidGains, PidInput};
use crate::regulator::Regulator;
use crate::smdob::{AttitudeObserver, AttitudeObserverConfig, AttitudeObserverInput, TranslationalObserver, TranslationalObserverConfig};

/// The controllers compared in the paper (section 10 of DESIGN) and their ablations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// outer position PID + inner attitude/altitude PID; no MPC, no observer
    CascadePid,
    /// nominal MPC (no H-infinity term) + fixed-gain PID; no observer
    MpcPid,
    /// H-infinity MPC + SMDOB feedforward + PID at `alpha = 0`
    HybridFixed,
    /// H-infinity MPC + SMDOB + PID whose gains a regulator adapts (the paper's controller)
    Hybrid,
    /// ablation: the hybrid without the SMDOB (no feedforward, no MPC disturbance estimate)
    HybridNoSmdob,
    /// ablation: the hybrid with the nominal MPC (gamma -> infinity)
    HybridNoHinf,
}

impl ControllerKind {
    /// Every controller, in the order of the comparison table.
    pub const ALL: [ControllerKind; 6] = [
        Self::CascadePid,
        Self::MpcPid,
        Self::HybridFixed,
        Self::Hybrid,
        Self::HybridNoSmdob,
        Self::HybridNoHinf,
    ];

    /// The command-line / JSON name (`cascade-pid`, `mpc-pid`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::CascadePid => "cascade-pid",
            Self::MpcPid => "mpc-pid",
            Self::HybridFixed => "hybrid-fixed",
            Self::Hybrid => "hybrid",
            Self::HybridNoSmdob => "hybrid-no-smdob",
            Self::HybridNoHinf => "hybrid-no-hinf",
        }
    }

    /// Parse a name; an unknown one gives an error listing the valid names.
    ///
    /// # Errors
    /// [`ControlError::UnknownName`].
    pub fn from_name(name: &str) -> Result<Self, ControlError> {
        Self::ALL.iter().copied().find(|k| k.name() == name).ok_or_else(|| ControlError::UnknownName {
            what: "controller",
            name: name.to_string(),
            valid: Self::ALL.iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
        })
    }

    /// Whether an MPC is the upper layer.
    #[must_use]
    pub fn uses_mpc(self) -> bool {
        !matches!(self, Self::CascadePid)
    }

    /// Whether the SMDOB estimates are fed forward (PID) and predicted (MPC).
    #[must_use]
    pub fn uses_smdob(self) -> bool {
        matches!(self, Self::HybridFixed | Self::Hybrid | Self::HybridNoHinf)
    }

    /// Whether the MPC carries the H-infinity min-max term.
    #[must_use]
    pub fn uses_hinf(self) -> bool {
        matches!(self, Self::HybridFixed | Self::Hybrid | Self::HybridNoSmdob)
    }

    /// Whether the PID gains follow the regulator's `alpha` (else `alpha = 0`).
    #[must_use]
    pub fn adapts_gains(self) -> bool {
        matches!(self, Self::Hybrid | Self::HybridNoSmdob | Self::HybridNoHinf)
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// When a run counts as crashed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyLimits {
    /// largest |roll| or |pitch| before the run counts as a crash (loss of control), rad
    pub max_tilt_rad: f64,
    /// largest distance from the reference before the run counts as lost, m
    pub max_error_m: f64,
    /// the floor lies this far below the lowest reference point; going under it is a crash, m
    pub floor_margin_m: f64,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        Self { max_tilt_rad: 80f64.to_radians(), max_error_m: 5.0, floor_margin_m: 1.0 }
    }
}

/// Configuration of the closed loop (rates, layers' settings, safety limits).
///
/// Vehicle-dependent fields of the layers (mass, inertia) are filled from the nominal
/// parameters by [`FlightConfig::for_vehicle`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlightConfig {
    /// physics rate, Hz
    pub physics_hz: u32,
    /// PID + observer rate, Hz (divides `physics_hz`)
    pub inner_hz: u32,
    /// MPC + regulator rate, Hz (divides `inner_hz`); the MPC's `dt_s` is `1 / outer_hz`
    pub outer_hz: u32,
    /// regulator window length W, steps of the outer loop
    pub window: usize,
    /// upper layer
    pub mpc: MpcConfig,
    /// lower layer (base gains, feedforward, limits)
    pub pid: PidConfig,
    /// outer position loop of the cascade-PID baseline
    pub cascade: CascadeGains,
    /// SMDOB for the PID channels
    pub attitude_observer: AttitudeObserverConfig,
    /// SMDOB for the MPC's translational disturbance
    pub translational_observer: TranslationalObserverConfig,
    /// crash rules
    pub limits: SafetyLimits,
    /// factor on both SMDOB estimates where they are used (PID feedforward, MPC disturbance
    /// prediction), for controllers with the observer; 1 = the paper's full compensation
    pub observer_scale: f64,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self::for_vehicle(&QuadParams::default())
    }
}

impl FlightConfig {
    /// Defaults with the vehicle-dependent fields taken from `nominal`.
    #[must_use]
    pub fn for_vehicle(nominal: &QuadParams) -> Self {
        let inertia = [nominal.ixx, nominal.iyy, nominal.izz];
        let mut pid = PidConfig { inertia, mass: nominal.mass, ..PidConfig::default() };
        pid.output_limit[3] = pid.output_limit[3].max(0.5 * nominal.hover_thrust());
        let attitude_observer =
            AttitudeObserverConfig { inertia, mass: nominal.mass, gravity: nominal.gravity, ..AttitudeObserverConfig::default() };
        let translational_observer =
            TranslationalObserverConfig { mass: nominal.mass, gravity: nominal.gravity, ..TranslationalObserverConfig::default() };
        let mpc = MpcConfig { thrust_max_n: 0.9 * nominal.max_thrust(), ..MpcConfig::default() };
        Self {
            physics_hz: 1000,
            inner_hz: 500,
            outer_hz: 20,
            window: DEFAULT_WINDOW,
            mpc,
            pid,
            cascade: CascadeGains::default(),
            attitude_observer,
            translational_observer,
            limits: SafetyLimits::default(),
            observer_scale: 1.0,
        }
    }

    /// Check the rates divide evenly and agree with the MPC's period.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |name: &'static str, value: f64, reason: String| Err(ControlError::InvalidParameter { name, value, reason });
        if self.outer_hz == 0 || self.inner_hz == 0 || self.physics_hz == 0 {
            return bad("outer_hz", f64::from(self.outer_hz), "rates must be positive".into());
        }
        if self.physics_hz % self.inner_hz != 0 {
            return bad(
                "inner_hz",
                f64::from(self.inner_hz),
                format!("must divide physics_hz = {} evenly", self.physics_hz),
            );
        }
        if self.inner_hz % self.outer_hz != 0 {
            return bad("outer_hz", f64::from(self.outer_hz), format!("must divide inner_hz = {} evenly", self.inner_hz));
        }
        let period = 1.0 / f64::from(self.outer_hz);
        if (self.mpc.dt_s - period).abs() > 1e-12 {
            return bad("mpc.dt_s", self.mpc.dt_s, format!("must equal 1 / outer_hz = {period} s"));
        }
        if !(self.observer_scale.is_finite() && self.observer_scale >= 0.0) {
            return bad("observer_scale", self.observer_scale, "must be finite and >= 0".into());
        }
        if self.window == 0 {
            return bad("window", 0.0, "must be at least 1".into());
        }
        for (name, v) in [
            ("limits.max_tilt_rad", self.limits.max_tilt_rad),
            ("limits.max_error_m", self.limits.max_error_m),
            ("limits.floor_margin_m", self.limits.floor_margin_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, v, "must be positive and finite".into());
            }
        }
        self.mpc.validate()?;
        self.pid.validate()?;
        self.cascade.validate()?;
        self.attitude_observer.validate()?;
        self.translational_observer.validate()?;
        Ok(())
    }

    /// Apply tuned gains (see `tune`): the PID base gains and the controller's outer settings.
    pub fn apply_gains(&mut self, gains: &ControllerGains) {
        self.pid.base = gains.pid;
        if let Some(c) = gains.cascade {
            self.cascade = c;
        }
        if let Some(m) = gains.mpc_weights {
            self.mpc.q_pos_xy = m[0];
            self.mpc.q_pos_z = m[1];
            self.mpc.q_vel_xy = m[2];
            self.mpc.q_vel_z = m[3];
        }
    }
}

/// The fixed gains one controller flies with (what the tuner writes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerGains {
    /// PID base gains `Kp0, Ki0, Kd0` (roll, pitch, yaw, thrust)
    pub pid: PidGains,
    /// cascade outer position loop (cascade-pid only)
    #[serde(default)]
    pub cascade: Option<CascadeGains>,
    /// MPC tracking weights `[q_pos_xy, q_pos_z, q_vel_xy, q_vel_z]` (MPC controllers only)
    #[serde(default)]
    pub mpc_weights: Option<[f64; 4]>,
}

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
    /// the `alpha` applied this period
    pub alpha: [f64; 12],
    /// mean absolute change of the normalised PID outputs between inner steps (chattering)
    pub chattering: f64,
    /// change of the normalised PID outputs over the period (control increment)
    pub control_increment: f64,
    /// status after the period
    pub status: FlightStatus,
}

/// The inputs the loop gave the MPC in its last MPC step (see [`FlightLoop::mpc_input`]).
///
/// With the MPC's memory from before that step ([`Mpc::memory`]), they re-pose its QP exactly:
/// a fresh [`Mpc`] of the same configuration given that memory by [`Mpc::restore_memory`] and
/// these inputs by [`Mpc::solve_with_attitude`] builds the same `q`, `b` and `A(yaw)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcInput<'a> {
    /// measured `[p m, v m/s]`, world frame
    pub x0: Vector6<f64>,
    /// measured `[roll, pitch]`, rad
    pub attitude: Vector2<f64>,
    /// measured yaw, rad
    pub yaw: f64,
    /// reference rows `[p_ref, v_ref]` for steps `k+1 ..= k+Np`
    pub reference: &'a [Vector6<f64>],
    /// disturbance estimate handed to the MPC (zero without the SMDOB), m/s^2
    pub d_hat: Vector3<f64>,
}

/// The copyable part of [`MpcInput`] (the reference rows live in `FlightLoop::reference_rows`).
#[derive(Debug, Clone, Copy)]
struct MpcInputState {
    x0: Vector6<f64>,
    attitude: Vector2<f64>,
    yaw: f64,
    d_hat: Vector3<f64>,
}

/// The immutable part of a loop shared by its copies (path, geofence, nominal parameters).
#[derive(Debug)]
struct Setup {
    path: Arc<Path>,
    params: QuadParams,
    world_config: WorldConfig,
    geofence: Option<Geofence>,
    floor_z: f64,
    duration: f64,
    nominal: QuadParams,
    step_spec: Option<StepSpec>,
    scenario_name: String,
}

/// Everything that evolves during a run (serialised by snapshots).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightSnapshot {
    world: World,
    pid: AdaptivePid,
    attitude_observer: AttitudeObserver,
    translational_observer: TranslationalObserver,
    cascade: CascadeOuter,
    features: FeatureWindow,
    mpc: Option<MpcMemory>,
    /// `[phi_ref, theta_ref, psi_ref (rad), T_ref (N)]` of the current period
    u_ref: [f64; 4],
    /// MPC-predicted `[z, v_z]` at the start and end of the current period
    z_plan: [[f64; 2]; 2],
    torque: [f64; 3],
    thrust: f64,
    pid_out_norm: [f64; 4],
    alpha: [f64; 12],
    period: u64,
    status: FlightStatus,
}

/// Where a loop takes the immutable part of its MPC from ([`FlightLoop::with_shared_mpc`]):
/// called with the loop's final MPC configuration and nominal vehicle, it returns a part built
/// for exactly these (from a cache, or freshly built).
pub type MpcSource<'a> = dyn Fn(&MpcConfig, &VehicleModel) -> Result<Arc<MpcShared>, ControlError> + 'a;

/// Normalisation of the PID outputs for chattering and increments: `[N m, N m, N m, N]`.
const PID_OUTPUT_SCALE: [f64; 4] = [0.2, 0.2, 0.05, 5.0];

/// The closed loop for one vehicle flying one scenario with one controller.
pub struct FlightLoop {
    kind: ControllerKind,
    config: FlightConfig,
    setup: Arc<Setup>,
    mixer: Mixer,
    mpc: Option<Mpc>,
    inner_per_outer: usize,
    physics_per_inner: usize,
    reference_rows: Vec<Vector6<f64>>,
    /// inputs of the last MPC step (cleared by `reset` and `restore`)
    mpc_input: Option<MpcInputState>,
    s: FlightSnapshot,
}

impl FlightLoop {
    /// Build the loop for `scenario` flown by `kind`, with master `seed`.
    ///
    /// The vehicle starts at rest on the path's start point, level, with the path's yaw and
    /// the rotors at hover speed.
    ///
    /// # Errors
    /// Configuration problems of any layer, of the scenario or its path, as [`ControlError`].
    pub fn new(scenario: &Scenario, kind: ControllerKind, config: FlightConfig, seed: u64) -> Result<Self, ControlError> {
        let path = scenario.path.build(&scenario.path_options).map_err(|e| ControlError::Scenario(e.to_string()))?;
        Self::with_path(scenario, Arc::new(path), kind, config, seed)
    }

    /// As [`new`](Self::new) with the path already built (and shared: loops of a batch, or
    /// episodes of an env that re-randomise the scenario, reuse one path).
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_path(scenario: &Scenario, path: Arc<Path>, kind: ControllerKind, config: FlightConfig, seed: u64) -> Result<Self, ControlError> {
        Self::with_shared_mpc(scenario, path, kind, config, seed, &build_mpc)
    }

    /// As [`with_path`](Self::with_path), taking the MPC's immutable part from `mpc_source`
    /// instead of building it: the loop calls it (only for controllers that fly an MPC) with the
    /// final MPC configuration (H-infinity switch and the scenario's geofence applied) and the
    /// nominal vehicle, and builds its [`Mpc`] on the returned [`MpcShared`] with
    /// [`Mpc::from_shared`]. A process-wide cache keyed by both lets many loops share one
    /// prediction, factorised QP and Clarabel solver (the vector env does this); the flight is
    /// exactly the one [`with_path`](Self::with_path) would fly.
    ///
    /// # Errors
    /// As [`new`](Self::new), the source's error, or [`ControlError::Config`] if the source
    /// returns a part built for another configuration or vehicle.
    pub fn with_shared_mpc(
        scenario: &Scenario,
        path: Arc<Path>,
        kind: ControllerKind,
        config: FlightConfig,
        seed: u64,
        mpc_source: &MpcSource<'_>,
    ) -> Result<Self, ControlError> {
        let setup = Setup::new(scenario, path, QuadParams::default(), &config.limits)?;
        Self::from_setup(Arc::new(setup), kind, config, seed, mpc_source)
    }

    /// A new loop flying the same scenario and path (shared, not copied) with another
    /// controller, configuration or seed; used by batches. When its MPC configuration equals
    /// this loop's, the MPC's immutable part is shared too ([`Mpc::fork`]).
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn fork(&self, kind: ControllerKind, config: FlightConfig, seed: u64) -> Result<Self, ControlError> {
        let reuse = |c: &MpcConfig, v: &VehicleModel| match self.mpc.as_ref() {
            Some(m) if m.config() == c && m.vehicle() == v => Ok(Arc::clone(m.shared())),
            _ => build_mpc(c, v),
        };
        Self::from_setup(Arc::clone(&self.setup), kind, config, seed, &reuse)
    }

    fn from_setup(
        setup: Arc<Setup>,
        kind: ControllerKind,
        mut config: FlightConfig,
        seed: u64,
        mpc_source: &MpcSource<'_>,
    ) -> Result<Self, ControlError> {
        config.mpc.hinf_enabled = kind.uses_hinf();
        if let Some(g) = &setup.geofence {
            config.mpc.geofence = Some(crate::mpc::Geofence { min_m: g.min, max_m: g.max });
        }
        config.validate()?;
        let mut world = World::new(setup.params, setup.world_config.clone(), seed).map_err(|e| ControlError::Scenario(e.to_string()))?;
        world.reset(&start_state(&setup.path.start(), &setup.params), seed);
        let mixer = Mixer::new(&setup.nominal);
        let vehicle = VehicleModel {
            mass_kg: setup.nominal.mass,
            gravity_mps2: setup.nominal.gravity,
            drag_n_s_per_m: setup.nominal.k_d,
        };
        let mpc = if kind.uses_mpc() {
            let shared = mpc_source(&config.mpc, &vehicle)?;
            if shared.config() != &config.mpc || shared.vehicle() != &vehicle {
                return Err(ControlError::Config("the shared MPC part was built for another MPC configuration or vehicle".into()));
            }
            Some(Mpc::from_shared(shared))
        } else {
            None
        };
        let inner_per_outer = (config.inner_hz / config.outer_hz) as usize;
        let physics_per_inner = (config.physics_hz / config.inner_hz) as usize;
        if (world.dt() * f64::from(config.physics_hz) - 1.0).abs() > 1e-9 {
            return Err(ControlError::InvalidParameter {
                name: "physics_hz",
                value: f64::from(config.physics_hz),
                reason: format!("must equal 1 / plant.dt = {} Hz", 1.0 / world.dt()),
            });
        }
        let start = setup.path.start();
        let hover = setup.nominal.hover_thrust();
        let s = FlightSnapshot {
            world,
            pid: AdaptivePid::new(config.pid)?,
            attitude_observer: AttitudeObserver::new(config.attitude_observer)?,
            translational_observer: TranslationalObserver::new(config.translational_observer)?,
            cascade: CascadeOuter::default(),
            features: FeatureWindow::new(config.window)?,
            mpc: None,
            u_ref: [0.0, 0.0, start.yaw, hover],
            z_plan: [[start.p.z, 0.0]; 2],
            torque: [0.0; 3],
            thrust: hover,
            pid_out_norm: [0.0; 4],
            alpha: [0.0; 12],
            period: 0,
            status: FlightStatus::Running,
        };
        let np = config.mpc.np;
        Ok(Self {
            kind,
            config,
            setup,
            mixer,
            mpc,
            inner_per_outer,
            physics_per_inner,
            reference_rows: vec![Vector6::zeros(); np],
            mpc_input: None,
            s,
        })
    }

    /// Start again from the path's start with a new master seed (same scenario and controller).
    ///
    /// # Errors
    /// Only if the layers' configurations became invalid (they cannot through this API).
    pub fn reset(&mut self, seed: u64) -> Result<(), ControlError> {
        let params = *self.s.world.params();
        let start = self.setup.path.start();
        self.s.world.reset(&start_state(&start, &params), seed);
        self.s.pid = AdaptivePid::new(self.config.pid)?;
        self.s.attitude_observer = AttitudeObserver::new(self.config.attitude_observer)?;
        self.s.translational_observer = TranslationalObserver::new(self.config.translational_observer)?;
        self.s.cascade = CascadeOuter::default();
        self.s.features.clear();
        if let Some(m) = self.mpc.as_mut() {
            m.reset();
        }
        self.s.mpc = None;
        self.mpc_input = None;
        let hover = self.setup.nominal.hover_thrust();
        self.s.u_ref = [0.0, 0.0, start.yaw, hover];
        self.s.z_plan = [[start.p.z, 0.0]; 2];
        self.s.torque = [0.0; 3];
        self.s.thrust = hover;
        self.s.pid_out_norm = [0.0; 4];
        self.s.alpha = [0.0; 12];
        self.s.period = 0;
        self.s.status = FlightStatus::Running;
        Ok(())
    }

    /// The controller flown.
    #[must_use]
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// The loop's configuration.
    #[must_use]
    pub fn config(&self) -> &FlightConfig {
        &self.config
    }

    /// The loop's MPC (`None` for controllers without one), read-only: after a
    /// [`step`](Self::step), [`Mpc::qp_vectors`] and [`Mpc::qp_data`] give the QP that step
    /// posed and its solution; [`Mpc::memory`] taken before a step is what that step started from.
    #[must_use]
    pub fn mpc(&self) -> Option<&Mpc> {
        self.mpc.as_ref()
    }

    /// The inputs given to the MPC in the last step (`None` before the first step, after
    /// [`reset`](Self::reset) or [`restore`](Self::restore), and for controllers without an MPC).
    #[must_use]
    pub fn mpc_input(&self) -> Option<MpcInput<'_>> {
        self.mpc_input.map(|m| MpcInput {
            x0: m.x0,
            attitude: m.attitude,
            yaw: m.yaw,
            reference: &self.reference_rows,
            d_hat: m.d_hat,
        })
    }

    /// The reference path.
    #[must_use]
    pub fn path(&self) -> &Arc<Path> {
        &self.setup.path
    }

    /// The scenario's name.
    #[must_use]
    pub fn scenario_name(&self) -> &str {
        &self.setup.scenario_name
    }

    /// The simulated world (true state, disturbances).
    #[must_use]
    pub fn world(&self) -> &World {
        &self.s.world
    }

    /// The regulator's input window (Eq. 9 features of the last W outer periods).
    #[must_use]
    pub fn features(&self) -> &FeatureWindow {
        &self.s.features
    }

    /// The lower layer (its effective gains and internal signals).
    #[must_use]
    pub fn pid(&self) -> &AdaptivePid {
        &self.s.pid
    }

    /// Where the run stands.
    #[must_use]
    pub fn status(&self) -> FlightStatus {
        self.s.status
    }

    /// Time flown, s.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.s.world.time()
    }

    /// Length of the run, s.
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.setup.duration
    }

    /// Number of outer periods in a full run.
    #[must_use]
    pub fn periods(&self) -> u64 {
        (self.setup.duration * f64::from(self.config.outer_hz) - 1e-9).ceil() as u64
    }

    /// Outer periods flown so far.
    #[must_use]
    pub fn period(&self) -> u64 {
        self.s.period
    }

    /// The disturbance-free position-step description, when the scenario's path is a step.
    #[must_use]
    pub fn step_spec(&self) -> Option<StepSpec> {
        self.setup.step_spec
    }

    /// Capture the evolving state (see the module docs).
    #[must_use]
    pub fn snapshot(&self) -> FlightSnapshot {
        let mut s = self.s.clone();
        s.mpc = self.mpc.as_ref().map(Mpc::memory);
        s
    }

    /// Continue from a snapshot taken from a loop of the same scenario, controller and config.
    ///
    /// # Errors
    /// [`ControlError::Snapshot`] if the snapshot does not fit this loop (MPC presence, window).
    pub fn restore(&mut self, snapshot: &FlightSnapshot) -> Result<(), ControlError> {
        if snapshot.mpc.is_some() != self.mpc.is_some() {
            return Err(ControlError::Snapshot("snapshot and loop differ in whether an MPC is flown".into()));
        }
        if snapshot.features.window() != self.config.window {
            return Err(ControlError::Snapshot(format!(
                "snapshot window {} differs from the loop's {}",
                snapshot.features.window(),
                self.config.window
            )));
        }
        if let (Some(m), Some(mem)) = (self.mpc.as_mut(), snapshot.mpc.as_ref()) {
            m.restore_memory(mem)?;
        }
        self.s = snapshot.clone();
        self.s.mpc = None;
        self.mpc_input = None;
        Ok(())
    }

    /// Advance one outer period with the gain-adjustment factor `alpha` (ignored, i.e. zero,
    /// for controllers that do not adapt their gains).
    ///
    /// # Errors
    /// A non-finite `alpha` (naming its index), or a step after the run ended.
    pub fn step(&mut self, alpha: &[f64; 12]) -> Result<StepInfo, ControlError> {
        if self.s.status != FlightStatus::Running {
            return Err(ControlError::Finished);
        }
        let applied = if self.kind.adapts_gains() { *alpha } else { [0.0; 12] };
        self.s.pid.set_alpha(&applied)?;
        self.s.alpha = *self.s.pid.alpha();

        let outer_dt = 1.0 / f64::from(self.config.outer_hz);
        let inner_dt = 1.0 / f64::from(self.config.inner_hz);
        let t0 = self.s.world.time();
        let y0 = self.s.world.measure();
        let r0 = self.setup.path.sample(t0);
        let (mpc_status, solve_us, fallback) = self.upper_layer(t0, &y0, &r0, outer_dt);

        let mut chatter = 0.0;
        let out_start = self.s.pid_out_norm;
        for i in 0..self.inner_per_outer {
            let y = if i == 0 { y0 } else { self.s.world.measure() };
            let frac = i as f64 / self.inner_per_outer as f64;
            let t = t0 + i as f64 * inner_dt;
            self.inner_step(&y, t, frac, inner_dt)?;
            let mut change = 0.0;
            let out = self.s.pid.signals();
            for c in 0..4 {
                let n = out[c].output / PID_OUTPUT_SCALE[c];
                change += (n - self.s.pid_out_norm[c]).abs();
                self.s.pid_out_norm[c] = n;
            }
            if i > 0 || self.s.period > 0 {
                chatter += change / 4.0;
            }
        }
        let increment = (0..4).map(|c| (self.s.pid_out_norm[c] - out_start[c]).abs()).sum::<f64>() / 4.0;
        self.s.features.push(&step_features(&self.s.pid))?;
        self.s.period += 1;

        let t = self.s.world.time();
        let truth = *self.s.world.true_state();
        let r = self.setup.path.sample(t);
        let err = (truth.p - r.p).norm();
        self.s.status = self.judge(&truth, err);
        Ok(StepInfo {
            t,
            p: truth.p.into(),
            p_ref: r.p.into(),
            position_error_m: err,
            mpc_status,
            mpc_solve_time_us: solve_us,
            mpc_fallback: fallback,
            alpha: self.s.alpha,
            chattering: chatter / self.inner_per_outer as f64,
            control_increment: increment,
            status: self.s.status,
        })
    }

    /// MPC (or cascade position loop) at the start of a period: sets `u_ref` and `z_plan`.
    fn upper_layer(&mut self, t0: f64, y: &State, r0: &Reference, dt: f64) -> (Option<MpcStatus>, f64, bool) {
        let yaw_ref = r0.yaw;
        if let Some(mpc) = self.mpc.as_mut() {
            for (k, row) in self.reference_rows.iter_mut().enumerate() {
                let rk = self.setup.path.sample(t0 + (k + 1) as f64 * dt);
                *row = Vector6::new(rk.p.x, rk.p.y, rk.p.z, rk.v.x, rk.v.y, rk.v.z);
            }
            let x0 = Vector6::new(y.p.x, y.p.y, y.p.z, y.v.x, y.v.y, y.v.z);
            let d_hat = if self.kind.uses_smdob() {
                Vector3::from(self.s.translational_observer.estimate()) * self.config.observer_scale
            } else {
                Vector3::zeros()
            };
            let att = Vector2::new(y.euler.x, y.euler.y);
            let sol = mpc.solve_with_attitude(&x0, &att, y.euler.z, &self.reference_rows, &d_hat);
            self.mpc_input = Some(MpcInputState { x0, attitude: att, yaw: y.euler.z, d_hat });
            self.s.u_ref = [sol.u.x, sol.u.y, yaw_ref, sol.u.z];
            let plan = mpc.plan();
            let next = plan.states.first().copied().unwrap_or(x0);
            self.s.z_plan = [[y.p.z, y.v.z], [next[2], next[5]]];
            (Some(sol.status), sol.solve_time_us, sol.fallback)
        } else {
            let (phi, theta, thrust) =
                self.s.cascade.update(&self.config.cascade, y, r0, &self.setup.nominal, self.config.mpc.tilt_max_rad, dt);
            self.s.u_ref = [phi, theta, yaw_ref, thrust];
            // the cascade's thrust channel holds the reference altitude directly
            let r1 = self.setup.path.sample(t0 + dt);
            self.s.z_plan = [[r0.p.z, r0.v.z], [r1.p.z, r1.v.z]];
            (None, 0.0, false)
        }
    }

    /// One PID + observer step followed by `physics_per_inner` physics steps.
    fn inner_step(&mut self, y: &State, _t: f64, frac: f64, dt: f64) -> Result<(), ControlError> {
        let euler = [y.euler.x, y.euler.y, y.euler.z];
        let omega = [y.omega.x, y.omega.y, y.omega.z];
        let j_r = self.setup.nominal.j_r;
        let omega_r = y.rotor[0] - y.rotor[1] + y.rotor[2] - y.rotor[3];
        let d_att = if self.kind.uses_smdob() {
            let input = AttitudeObserverInput {
                omega,
                euler,
                v_z: y.v.z,
                torque: self.s.torque,
                thrust: self.s.thrust,
                rotor_momentum: -j_r * omega_r,
            };
            let d = self.s.attitude_observer.update(&input, dt)?;
            self.s.translational_observer.update(&[y.v.x, y.v.y, y.v.z], &euler, self.s.thrust, dt)?;
            d.map(|x| x * self.config.observer_scale)
        } else {
            [0.0; 4]
        };
        let rate = euler_rate_matrix(&y.euler) * y.omega;
        let [z0, vz0] = self.s.z_plan[0];
        let [z1, vz1] = self.s.z_plan[1];
        let input = PidInput {
            attitude_ref: [self.s.u_ref[0], self.s.u_ref[1], self.s.u_ref[2]],
            attitude: euler,
            attitude_rate: [rate.x, rate.y, rate.z],
            z_ref: z0 + frac * (z1 - z0),
            vz_ref: vz0 + frac * (vz1 - vz0),
            z: y.p.z,
            v_z: y.v.z,
            d_hat: d_att,
            tilt_cos: euler[0].cos() * euler[1].cos(),
        };
        let out = self.s.pid.update(&input, dt)?;
        let thrust_cmd = (self.s.u_ref[3] + out.thrust_correction).max(0.0);
        let cmd: Vector4<f64> = self.mixer.inverse(thrust_cmd, &Vector3::from(out.torque));
        let (thrust, torque) = self.mixer.forward(&cmd);
        self.s.thrust = thrust;
        self.s.torque = torque.into();
        for _ in 0..self.physics_per_inner {
            self.s.world.step(&cmd);
        }
        Ok(())
    }

    fn judge(&self, x: &State, err: f64) -> FlightStatus {
        let finite = x.p.iter().chain(x.v.iter()).chain(x.euler.iter()).chain(x.omega.iter()).all(|v| v.is_finite());
        let lim = &self.config.limits;
        let crash = if !finite || !err.is_finite() {
            Some(CrashReason::NonFiniteState)
        } else if x.euler.x.abs() > lim.max_tilt_rad || x.euler.y.abs() > lim.max_tilt_rad {
            Some(CrashReason::Tilt)
        } else if err > lim.max_error_m {
            Some(CrashReason::LostTrack)
        } else if x.p.z < self.setup.floor_z {
            Some(CrashReason::Floor)
        } else if self.setup.geofence.as_ref().is_some_and(|g| !g.contains(&x.p)) {
            Some(CrashReason::Geofence)
        } else {
            None
        };
        match crash {
            Some(c) => FlightStatus::Crashed(c),
            None if self.s.period >= self.periods() => FlightStatus::Finished,
            None => FlightStatus::Running,
        }
    }

    /// One log record of the current instant (true state, references, commands).
    #[must_use]
    pub fn record(&self, info: &StepInfo) -> FlightRecord {
        let x = self.s.world.true_state();
        let cmd = self.mixer.inverse(self.s.thrust, &Vector3::from(self.s.torque));
        let pid = self.s.pid.signals();
        FlightRecord {
            t: info.t,
            p: x.p.into(),
            p_ref: info.p_ref,
            v: x.v.into(),
            euler: x.euler.into(),
            omega: x.omega.into(),
            u_ref: self.s.u_ref,
            pid: [pid[0].output, pid[1].output, pid[2].output, pid[3].output],
            rotor: cmd.into(),
            alpha: self.s.alpha,
            d_hat: self.s.attitude_observer.estimate(),
            d_hat_translational: self.s.translational_observer.estimate(),
            disturbance_accel: self.s.world.disturbance_accel().into(),
            mpc_status: info.mpc_status.unwrap_or(MpcStatus::NotRun),
            mpc_solve_time: info.mpc_status.map(|_| info.mpc_solve_time_us * 1e-6),
        }
    }

    /// Fly to the end with `regulator` supplying `alpha` each period, logging each period.
    ///
    /// # Errors
    /// A regulator error, or an invalid `alpha` from it.
    pub fn run(&mut self, regulator: &mut dyn Regulator, mut log: Option<&mut FlightLog>) -> Result<RunOutcome, ControlError> {
        regulator.reset();
        let mut alpha = [0.0; 12];
        if let Some(log) = log.as_deref_mut() {
            log.clear();
        }
        while self.s.status == FlightStatus::Running {
            if self.kind.adapts_gains() {
                regulator.alpha(&self.s.features, &mut alpha)?;
            }
            let info = self.step(&alpha)?;
            if let Some(log) = log.as_deref_mut() {
                log.push(self.record(&info));
            }
        }
        Ok(self.outcome())
    }

    /// The run's outcome so far (crash and geofence flags).
    #[must_use]
    pub fn outcome(&self) -> RunOutcome {
        RunOutcome {
            crashed: matches!(self.s.status, FlightStatus::Crashed(r) if r != CrashReason::Geofence),
            geofence_breach: matches!(self.s.status, FlightStatus::Crashed(CrashReason::Geofence)),
        }
    }

    /// The metrics configuration matching this scenario (the step's axis and times).
    #[must_use]
    pub fn metrics_config(&self) -> MetricsConfig {
        MetricsConfig { step: self.setup.step_spec, ..MetricsConfig::default() }
    }

    /// Metrics of a finished run from its log (and the calm twin's log for the DRR).
    ///
    /// # Errors
    /// Too short a log.
    pub fn metrics(&self, log: &FlightLog, calm: Option<&FlightLog>) -> Result<Metrics, ControlError> {
        Metrics::compute(log, &self.outcome(), &self.metrics_config(), calm)
    }
}

impl Setup {
    fn new(scenario: &Scenario, path: Arc<Path>, nominal: QuadParams, limits: &SafetyLimits) -> Result<Self, ControlError> {
        scenario.validate().map_err(|e| ControlError::Scenario(e.to_string()))?;
        let world_config = scenario.world_config().map_err(|e| ControlError::Scenario(e.to_string()))?;
        let info = path.info();
        let duration = scenario.duration_s.unwrap_or(path.duration());
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "duration_s",
                value: duration,
                reason: "must be positive and finite".into(),
            });
        }
        let step_spec = match &scenario.path {
            quadgain_sim::path::PathSpec::Step { start, end, step_time_s, .. } => {
                let axis = (0..3)
                    .max_by(|&a, &b| (end[a] - start[a]).abs().total_cmp(&(end[b] - start[b]).abs()))
                    .unwrap_or(0);
                Some(StepSpec { axis, t_step: *step_time_s, from: start[axis], to: end[axis] })
            }
            _ => None,
        };
        Ok(Self {
            floor_z: info.bbox_min[2] - limits.floor_margin_m,
            geofence: scenario.geofence,
            duration,
            params: scenario.params(&nominal),
            world_config,
            path,
            nominal,
            step_spec,
            scenario_name: scenario.name.clone(),
        })
    }
}

/// The MPC source of loops that share nothing: build the immutable part afresh.
fn build_mpc(config: &MpcConfig, vehicle: &VehicleModel) -> Result<Arc<MpcShared>, ControlError> {
    MpcShared::new(config.clone(), *vehicle).map(Arc::new)
}

/// At rest on the reference's start, level, with its yaw, rotors at hover speed.
fn start_state(r: &Reference, params: &QuadParams) -> State {
    State {
        p: r.p,
        v: Vector3::zeros(),
        euler: Vector3::new(0.0, 0.0, r.yaw),
        omega: Vector3::zeros(),
        rotor: Vector4::repeat(params.hover_rotor_speed()),
    }
}
