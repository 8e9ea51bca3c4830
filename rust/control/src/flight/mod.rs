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
//! T, tau = Mixer(Omega_measured)         what the rotors produce (they lag their commands)
//! d_att  = AttitudeObserver(omega, Theta, v_z; tau, T acting)    (SMDOB, 4 channels)
//! d_tr   = TranslationalObserver(v, Theta; T acting)             (MPC's D_hat)
//! tau,dT = AdaptivePid(Theta_ref - Theta, z_mpc - z, ..., Kff d_att; gains(alpha))
//! Omega  = Mixer^-1(T_ref + dT, tau)           clipped to [0, Omega_max]
//! ```
//!
//! # The SE(3) baseline (`se3`)
//!
//! [`ControllerKind::Se3`] replaces the upper layer and the PID by the geometric law of
//! [`crate::geometric`], run whole at the inner rate (500 Hz): every inner step reads the
//! measurement and the reference at that instant and computes the thrust and moments, which the
//! mixer turns into rotor commands. The outer period only paces the log and the crash rules.
//! It has no observer; the PID and the observers are not stepped, so the regulator's features
//! stay zero (the controller adapts nothing). Its "PID outputs" (log, chattering, inner stats)
//! are the commanded moments and the thrust's deviation from the nominal weight,
//! `[M_x, M_y, M_z (N m), f - m g (N)]`, the quantities the PID's `[tau, dT]` stand for.
//!
//! # The full-rate adaptive baselines (`indi`, `l1-se3`)
//!
//! [`ControllerKind::Indi`] ([`crate::indi`]) and [`ControllerKind::L1Se3`] (the SE(3) law of
//! [`crate::geometric`] with the augmentation of [`crate::l1`]) plug in as `se3` does: the
//! whole law at the inner rate, no MPC, PID or observer, the same "PID outputs" convention
//! (their commanded moments and `f - m g`). Both are fed the thrust and torques that act (the
//! nominal mixer on the measured rotor speeds), as the observers are (`full_rate.rs`).
//!
//! # Where each disturbance estimate is compensated (exactly once)
//!
//! Both observers model what the MPC's prediction models (gravity, thrust, the vehicle's own
//! linear drag `-k_d v / m`), so their estimates hold only what it does not (wind force,
//! parameter mismatch, faults). The observers are fed the thrust and torques that *act*
//! (the mixer applied to the measured rotor speeds, as ESC telemetry gives them), not the
//! commands, so the motor lag does not leak into the estimates.
//!
//! | estimate | compensated by | how |
//! |---|---|---|
//! | translational `d_x, d_y` | MPC | held over the horizon in the prediction |
//! | vertical `d_z` (attitude bank's 4th channel) | PID thrust channel | `- Kff_z d_z` at 500 Hz |
//! | rotational `d_p, d_q, d_r` | PID torque channels | `- Kff_i d_i` at 500 Hz |
//!
//! The MPC is handed `[d_x, d_y, 0]`: the vertical disturbance is cancelled at the inner rate,
//! so the MPC's altitude plan (the thrust channel's reference) is the disturbance-free one.
//! Handing it the translational bank's `d_z` as well compensated the vertical disturbance
//! `1 + Kff_z = 1.7` times. The translational bank's `d_z` is still computed and logged.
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
mod config;
mod full_rate;
mod period;
mod status;

use std::sync::Arc;

use nalgebra::{Vector2, Vector3, Vector4, Vector6};
use quadgain_sim::path::{Path, Reference};
use quadgain_sim::{Geofence, Mixer, QuadParams, Scenario, State, World, WorldConfig};
use serde::{Deserialize, Serialize};

pub use cascade::{CascadeGains, CascadeOuter};
pub use config::{ControllerGains, ControllerKind, FlightConfig, SafetyLimits};
pub use crate::metrics::{InnerRateStats, InnerSample};
pub use status::{CrashReason, FlightStatus, StepInfo};

use crate::certificate::GainCertificate;
use crate::error::ControlError;
use crate::features::FeatureWindow;
use crate::hover::HoverThrustEstimator;
use crate::geometric::Se3Controller;
use crate::indi::IndiController;
use crate::l1::L1Augmentation;
use crate::log::{FlightLog, FlightRecord};
use crate::metrics::{Metrics, MetricsConfig, RunOutcome, StepSpec};
use crate::mpc::{Mpc, MpcConfig, MpcMemory, MpcShared, MpcStatus, VehicleModel};
use crate::pid::AdaptivePid;
use crate::regulator::Regulator;
use crate::smdob::{AttitudeObserver, TranslationalObserver};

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
    /// the geometric law (integral, last output); stepped by `se3` only
    se3: Se3Controller,
    /// the INDI law (filters, last output); stepped by `indi` only
    #[serde(default)]
    indi: IndiController,
    /// the L1 augmentation (predictor, estimates, filters); stepped by `l1-se3` only
    #[serde(default)]
    l1: L1Augmentation,
    features: FeatureWindow,
    mpc: Option<MpcMemory>,
    /// `[phi_ref, theta_ref, psi_ref (rad), T_ref (N)]` of the current period
    u_ref: [f64; 4],
    /// MPC-predicted `[z, v_z]` at the start and end of the current period
    z_plan: [[f64; 2]; 2],
    /// rotor speed commands held over the last inner step, rad/s
    rotor_cmd: [f64; 4],
    /// `[T (N), tau_x, tau_y, tau_z (N m)]` produced by the rotor speeds measured at the last
    /// inner step (`None` before the first): the start of the observers' trapezoid
    acting: Option<[f64; 4]>,
    pid_out_norm: [f64; 4],
    alpha: [f64; 12],
    period: u64,
    status: FlightStatus,
    /// attitude oscillation and chattering, accumulated at the inner rate
    stats: InnerRateStats,
    /// online hover-thrust ratio (PID-based controllers)
    #[serde(default)]
    hover: HoverThrustEstimator,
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
    /// every inner step's sample, when asked for (diagnostics and tests; not snapshotted)
    inner_trace: Option<Vec<InnerSample>>,
    /// inputs of the last MPC step (cleared by `reset` and `restore`)
    mpc_input: Option<MpcInputState>,
    /// the PID's certified gain box, searched at the first non-zero `alpha` of a controller
    /// that adapts its gains (a zero `alpha` needs no box: the base gains are checked at
    /// construction); every `alpha` is projected into it
    certificate: std::sync::OnceLock<Arc<GainCertificate>>,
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
        let path = scenario.path.build(&scenario.path_options)?;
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
    /// As [`new`](Self::new), the source's error, or [`ControlError::SharedMpcMismatch`] if the source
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
        // the box (for the projection) where gains adapt; the base gains' margin everywhere
        config.check_base_gains(kind)?;
        let mut world = World::new(setup.params, setup.world_config.clone(), seed)?;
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
                return Err(ControlError::SharedMpcMismatch);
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
            se3: Se3Controller::new(config.se3, &setup.nominal)?,
            indi: IndiController::new(config.indi, &setup.nominal, f64::from(config.inner_hz))?,
            l1: L1Augmentation::new(config.l1, &setup.nominal)?,
            features: FeatureWindow::new(config.window)?,
            mpc: None,
            u_ref: [0.0, 0.0, start.yaw, hover],
            z_plan: [[start.p.z, 0.0]; 2],
            rotor_cmd: mixer.inverse(hover, &Vector3::zeros()).into(),
            acting: None,
            pid_out_norm: [0.0; 4],
            alpha: [0.0; 12],
            period: 0,
            status: FlightStatus::Running,
            stats: InnerRateStats::new(MetricsConfig::default().hp_cutoff_hz),
            hover: HoverThrustEstimator::new(config.hover_thrust),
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
            inner_trace: None,
            certificate: std::sync::OnceLock::new(),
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
        self.s.se3.reset();
        self.s.indi.reset();
        self.s.l1.reset();
        self.s.hover.reset();
        self.s.features.clear();
        if let Some(m) = self.mpc.as_mut() {
            m.reset();
        }
        self.s.mpc = None;
        self.mpc_input = None;
        let hover = self.setup.nominal.hover_thrust();
        self.s.u_ref = [0.0, 0.0, start.yaw, hover];
        self.s.z_plan = [[start.p.z, 0.0]; 2];
        self.s.rotor_cmd = self.mixer.inverse(hover, &Vector3::zeros()).into();
        self.s.acting = None;
        self.s.pid_out_norm = [0.0; 4];
        self.s.alpha = [0.0; 12];
        self.s.period = 0;
        self.s.status = FlightStatus::Running;
        self.s.stats.clear();
        if let Some(t) = self.inner_trace.as_mut() {
            t.clear();
        }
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

    /// The lower layer (its effective gains and internal signals); not stepped by `se3`.
    #[must_use]
    pub fn pid(&self) -> &AdaptivePid {
        &self.s.pid
    }

    /// The certified gain box the regulator's `alpha` is projected into (`None` for
    /// controllers that do not adapt their gains: their base gains' margin is checked at
    /// construction; [`FlightConfig::gain_certificate`] gives their box). Searched on first
    /// use and cached per configuration.
    ///
    /// # Errors
    /// As [`FlightConfig::gain_certificate`] (cannot fail once the loop is built).
    pub fn gain_certificate(&self) -> Result<Option<&Arc<GainCertificate>>, ControlError> {
        if !self.kind.adapts_gains() {
            return Ok(None);
        }
        if let Some(c) = self.certificate.get() {
            return Ok(Some(c));
        }
        if let Some(c) = self.config.gain_certificate(self.kind)? {
            let _ = self.certificate.set(c);
        }
        Ok(self.certificate.get())
    }

    /// The online hover-thrust estimate (`hover.rs`; `eta = 1` when disabled or for `se3`).
    #[must_use]
    pub fn hover_thrust(&self) -> &HoverThrustEstimator {
        &self.s.hover
    }

    /// The geometric SE(3) law's state (integral, last output); stepped by `se3` only.
    #[must_use]
    pub fn se3(&self) -> &Se3Controller {
        &self.s.se3
    }

    /// The INDI law's state (filters, last output); stepped by `indi` only.
    #[must_use]
    pub fn indi(&self) -> &IndiController {
        &self.s.indi
    }

    /// The L1 augmentation's state (estimates, last output); stepped by `l1-se3` only (whose
    /// baseline law is [`se3`](Self::se3)).
    #[must_use]
    pub fn l1(&self) -> &L1Augmentation {
        &self.s.l1
    }

    /// The lower layer's outputs of the last inner step, `[tau_x, tau_y, tau_z (N m), dT (N)]`:
    /// the PID's torques and thrust correction, or for the full-rate baselines (`se3`, `indi`,
    /// `l1-se3`) their commanded moments and `f - m g` (module docs). What the log's `pid`
    /// column, the chattering and the inner stats are made of.
    #[must_use]
    pub fn lower_outputs(&self) -> [f64; 4] {
        if self.kind.uses_pid() {
            let pid = self.s.pid.signals();
            [pid[0].output, pid[1].output, pid[2].output, pid[3].output]
        } else {
            self.full_rate_outputs()
        }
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
    /// [`ControlError::SnapshotMpcMismatch`] or [`ControlError::SnapshotWindow`] if the snapshot does not fit this loop (MPC presence, window).
    pub fn restore(&mut self, snapshot: &FlightSnapshot) -> Result<(), ControlError> {
        if snapshot.mpc.is_some() != self.mpc.is_some() {
            return Err(ControlError::SnapshotMpcMismatch { snapshot_has_mpc: snapshot.mpc.is_some() });
        }
        if snapshot.features.window() != self.config.window {
            return Err(ControlError::SnapshotWindow { snapshot: snapshot.features.window(), loop_window: self.config.window });
        }
        if let (Some(m), Some(mem)) = (self.mpc.as_mut(), snapshot.mpc.as_ref()) {
            m.restore_memory(mem)?;
        }
        self.s = snapshot.clone();
        // the estimator's settings are the loop's, whatever the snapshot carried
        self.s.hover.set_config(self.config.hover_thrust);
        self.s.mpc = None;
        self.mpc_input = None;
        Ok(())
    }

    /// Replace the world's sensor-noise and disturbance random streams by those of `seed`
    /// (every state kept, [`World::reseed_streams`]): a restored or forked loop reseeded this
    /// way continues from the same present into another noise future. Deterministic in `seed`.
    pub fn reseed_streams(&mut self, seed: u64) {
        self.s.world.reseed_streams(seed);
    }

    /// Forget every scheduled event of the world that has not begun by now (motor faults,
    /// scheduled gusts, door/window openings; [`World::forget_scheduled_events`]): with
    /// [`FlightLoop::reseed_streams`] a restored loop then flies a future that knows the present
    /// but not when a scheduled event will strike. Only the oracle's futures call it.
    pub fn forget_scheduled_events(&mut self) {
        self.s.world.forget_scheduled_events();
    }

    /// One log record of the current instant (true state, references, commands).
    #[must_use]
    pub fn record(&self, info: &StepInfo) -> FlightRecord {
        let x = self.s.world.true_state();
        FlightRecord {
            t: info.t,
            p: x.p.into(),
            p_ref: info.p_ref,
            v: x.v.into(),
            euler: x.euler.into(),
            omega: x.omega.into(),
            u_ref: self.s.u_ref,
            pid: self.lower_outputs(),
            rotor: self.s.rotor_cmd,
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
        let mut m = Metrics::compute(log, &self.outcome(), &self.metrics_config(), calm)?;
        m.use_inner_rate(&self.s.stats);
        Ok(m)
    }

    /// Figures accumulated at the inner rate so far (attitude oscillation, chattering).
    #[must_use]
    pub fn inner_stats(&self) -> &InnerRateStats {
        &self.s.stats
    }

    /// Record every inner step's sample from now on (`true`; a diagnostic: 500 rows per
    /// second) or stop and drop the trace (`false`). The trace is not part of snapshots.
    pub fn record_inner_trace(&mut self, on: bool) {
        self.inner_trace = on.then(Vec::new);
    }

    /// The inner-step samples recorded since [`record_inner_trace`](Self::record_inner_trace)
    /// (empty when not recording).
    #[must_use]
    pub fn inner_trace(&self) -> &[InnerSample] {
        self.inner_trace.as_deref().unwrap_or(&[])
    }
}

impl Setup {
    fn new(scenario: &Scenario, path: Arc<Path>, nominal: QuadParams, limits: &SafetyLimits) -> Result<Self, ControlError> {
        scenario.validate()?;
        let world_config = scenario.world_config()?;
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

/// Whether every component of a (measured) state is finite.
fn state_is_finite(x: &State) -> bool {
    x.p.iter().chain(x.v.iter()).chain(x.euler.iter()).chain(x.omega.iter()).chain(x.rotor.iter()).all(|v| v.is_finite())
}
