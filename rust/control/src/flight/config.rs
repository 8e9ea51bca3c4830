//! The loop's configuration: the controllers compared, the rates and layers' settings, the
//! crash rules and the fixed gains each controller flies with.
use quadgain_sim::QuadParams;
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::certificate::{certify, check_base, CertificateConfig, CertificateInput, GainCertificate};
use crate::error::ControlError;
use crate::features::DEFAULT_WINDOW;
use crate::mpc::MpcConfig;
use crate::pid::{PidConfig, PidGains};
use crate::smdob::{AttitudeObserverConfig, TranslationalObserverConfig};

use super::CascadeGains;
use crate::geometric::Se3Gains;
use crate::indi::IndiGains;
use crate::l1::L1Config;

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
    /// ablation: the hybrid without the SMDOB (no feedforward, no MPC disturbance estimate);
    /// it flies `alpha = 0`: the regulator was trained on the observer's estimates among its
    /// inputs, and holding them at zero would fly a network outside its training data
    HybridNoSmdob,
    /// ablation: the hybrid with the nominal MPC (gamma -> infinity)
    HybridNoHinf,
    /// baseline: geometric tracking control on SE(3) (Lee et al. 2010, `RotorPy`'s `SE3Control`)
    /// at the inner rate; no MPC, no PID, no observer
    Se3,
    /// baseline: incremental nonlinear dynamic inversion (Smeur et al. 2016; Tal & Karaman
    /// 2021, `indi.rs`) at the inner rate, on measured rotor speeds; no MPC, no PID
    Indi,
    /// baseline: the SE(3) law with L1-adaptive augmentation (`L1Quad`, Wu et al. 2023,
    /// `l1.rs`) at the inner rate; no MPC, no PID
    L1Se3,
}

impl ControllerKind {
    /// Every controller, in the order of the comparison table.
    pub const ALL: [ControllerKind; 9] = [
        Self::CascadePid,
        Self::MpcPid,
        Self::HybridFixed,
        Self::Hybrid,
        Self::HybridNoSmdob,
        Self::HybridNoHinf,
        Self::Se3,
        Self::Indi,
        Self::L1Se3,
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
            Self::Se3 => "se3",
            Self::Indi => "indi",
            Self::L1Se3 => "l1-se3",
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
        !matches!(self, Self::CascadePid | Self::Se3 | Self::Indi | Self::L1Se3)
    }

    /// Whether the lower layer is the adaptive PID (every controller but the full-rate
    /// baselines `se3`, `indi` and `l1-se3`, whose laws compute the thrust and moments
    /// themselves at the inner rate).
    #[must_use]
    pub fn uses_pid(self) -> bool {
        !matches!(self, Self::Se3 | Self::Indi | Self::L1Se3)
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
        matches!(self, Self::Hybrid | Self::HybridNoHinf)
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
    /// gains of the geometric SE(3) baseline (`se3`, and `l1-se3`'s baseline law)
    pub se3: Se3Gains,
    /// gains and filters of the INDI baseline (`indi` only)
    pub indi: IndiGains,
    /// the L1 augmentation of `l1-se3`
    pub l1: L1Config,
    /// SMDOB for the PID channels
    pub attitude_observer: AttitudeObserverConfig,
    /// SMDOB for the MPC's translational disturbance
    pub translational_observer: TranslationalObserverConfig,
    /// crash rules
    pub limits: SafetyLimits,
    /// factor on both SMDOB estimates where they are used (PID feedforward, MPC disturbance
    /// prediction), for controllers with the observer; 1 = the paper's full compensation
    pub observer_scale: f64,
    /// the margin the PID's gain box must hold over the parameter family (`certificate.rs`)
    pub certificate: CertificateConfig,
    /// online hover-thrust estimate (`hover.rs`): scales the upper layer's thrust for the
    /// vehicle's true mass and thrust coefficient (PID-based controllers)
    pub hover_thrust: crate::hover::HoverThrustConfig,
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
        let attitude_observer = AttitudeObserverConfig { drag: nominal.k_d, ..attitude_observer };
        let translational_observer = TranslationalObserverConfig {
            mass: nominal.mass,
            gravity: nominal.gravity,
            drag: nominal.k_d,
            ..TranslationalObserverConfig::default()
        };
        let mpc = MpcConfig { thrust_max_n: 0.9 * nominal.max_thrust(), ..MpcConfig::default() };
        Self {
            physics_hz: 1000,
            inner_hz: 500,
            outer_hz: 20,
            window: DEFAULT_WINDOW,
            mpc,
            pid,
            cascade: CascadeGains::default(),
            se3: Se3Gains::default(),
            indi: IndiGains::default(),
            l1: L1Config::default(),
            attitude_observer,
            translational_observer,
            limits: SafetyLimits::default(),
            observer_scale: 1.0,
            certificate: CertificateConfig { motor_tau_s: nominal.motor_tau, ..CertificateConfig::default() },
            hover_thrust: crate::hover::HoverThrustConfig::default(),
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
        self.se3.validate()?;
        self.indi.validate(f64::from(self.inner_hz))?;
        self.l1.validate()?;
        self.attitude_observer.validate()?;
        self.translational_observer.validate()?;
        self.certificate.validate()?;
        self.hover_thrust.validate()?;
        Ok(())
    }

    /// The gain certificate of `kind` flying this configuration (`None` for the full-rate
    /// baselines `se3`, `indi`, `l1-se3`, which have no PID): its margins over the parameter family and the certified alpha box
    /// (`certificate.rs`). Cached per configuration.
    ///
    /// # Errors
    /// [`ControlError::GainMargin`] if the base gains miss the margin somewhere in the family.
    pub fn gain_certificate(&self, kind: ControllerKind) -> Result<Option<Arc<GainCertificate>>, ControlError> {
        if !kind.uses_pid() {
            return Ok(None);
        }
        certify(&self.certificate_input(kind)).map(Some)
    }

    /// Check only that `kind`'s base gains (`alpha = 0`) hold the certified margin over the
    /// family (what a loop that never adapts its gains needs; no box search).
    ///
    /// # Errors
    /// [`ControlError::GainMargin`] if the base gains miss the margin somewhere in the family.
    pub fn check_base_gains(&self, kind: ControllerKind) -> Result<(), ControlError> {
        if !kind.uses_pid() {
            return Ok(());
        }
        check_base(&self.certificate_input(kind))
    }

    fn certificate_input(&self, kind: ControllerKind) -> CertificateInput<'_> {
        CertificateInput {
            pid: &self.pid,
            observer: &self.attitude_observer,
            feedforward_scale: if kind.uses_smdob() { self.observer_scale } else { 0.0 },
            hover_estimate: self.hover_thrust.enabled,
            inner_hz: self.inner_hz,
            certificate: &self.certificate,
        }
    }

    /// Apply tuned gains (see `tune`): the PID base gains and the controller's outer settings
    /// (cascade loop, MPC weights or SE(3) gains, where the entry has them).
    pub fn apply_gains(&mut self, gains: &ControllerGains) {
        self.pid.base = gains.pid;
        if let Some(c) = gains.cascade {
            self.cascade = c;
        }
        if let Some(s) = gains.se3 {
            self.se3 = s;
        }
        if let Some(i) = gains.indi {
            self.indi = i;
        }
        if let Some(l) = gains.l1 {
            self.l1 = l;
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
    /// PID base gains `Kp0, Ki0, Kd0` (roll, pitch, yaw, thrust); absent in the file = the
    /// defaults, and not written when equal to them (`se3` has no PID, so its entry has none)
    #[serde(default, skip_serializing_if = "is_default_pid")]
    pub pid: PidGains,
    /// cascade outer position loop (cascade-pid only)
    #[serde(default)]
    pub cascade: Option<CascadeGains>,
    /// MPC tracking weights `[q_pos_xy, q_pos_z, q_vel_xy, q_vel_z]` (MPC controllers only)
    #[serde(default)]
    pub mpc_weights: Option<[f64; 4]>,
    /// gains of the geometric SE(3) law (`se3`, and `l1-se3`'s baseline; not written when
    /// absent, so the other entries of a gains file keep their form)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se3: Option<Se3Gains>,
    /// gains and filters of the INDI law (`indi` only; not written when absent)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub indi: Option<IndiGains>,
    /// settings of the L1 augmentation (`l1-se3` only; not written when absent)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l1: Option<L1Config>,
}


/// Whether PID gains are the defaults (then the gains file leaves them out).
fn is_default_pid(g: &PidGains) -> bool {
    *g == PidGains::default()
}
