//! Adaptive PID, the lower layer (paper Eq. 8 and the gain mapping Eqs. 13-15).
//!
//! # Law
//!
//! Four channels, in this order: roll, pitch, yaw, thrust. Each channel computes an
//! acceleration-level command in natural units and scales it to a physical output:
//!
//! ```text
//! a_i = Kp_i e_i + Ki_i I_i + Kd_i D_i - Kff_i d_hat_i          (Eq. 8)
//! roll/pitch/yaw:  tau_i = J_ii a_i                               (N m; a_i in rad/s^2)
//! thrust:          dT    = m a_z / max(cos(phi) cos(theta), c_min) (N;  a_z in m/s^2)
//! ```
//!
//! so the gains are those of a unit double integrator (`Kp` in 1/s^2, `Ki` in 1/s^3,
//! `Kd` in 1/s), independent of the vehicle's inertia and mass, and `d_hat` (the
//! [`AttitudeObserver`](crate::smdob::AttitudeObserver)'s estimate in rad/s^2 and m/s^2) is
//! cancelled with the dimensionless feedforward gain `Kff` (Table 3).
//!
//! * **Attitude channels**: `e = wrap(Theta_ref - Theta)` (yaw wrapped to `[-pi, pi)`), with the
//!   reference the MPC's `[phi_ref, theta_ref, psi_ref]`. The derivative acts **on the
//!   measurement**: `D = LPF(-Theta')`, with `Theta'` the measured Euler rates. The MPC updates
//!   its reference in steps at its own (slower) rate; differentiating the error would turn each
//!   step into a torque spike (derivative kick).
//! * **Thrust channel**: a correction added to the MPC's `T_ref`, PID on the **altitude error
//!   against the MPC's prediction**, `e = z_ref - z`, with `D = LPF(vz_ref - v_z)`, where
//!   `z_ref, vz_ref` are the MPC's predicted altitude and vertical velocity at the current time.
//!   This channel closes the fast vertical loop the MPC samples slowly and only corrects what
//!   the MPC's prediction got wrong; the derivative is an error *rate* built from measured and
//!   predicted velocities, so nothing is numerically differentiated. Altitude rather than
//!   vertical velocity is the error so that the integral removes a constant vertical force
//!   offset as a zero *position* error (a velocity-error PI would let altitude drift).
//!   The tilt factor converts vertical acceleration into thrust along the body axis.
//!
//! # Discretisation, derivative filter, anti-windup, limits
//!
//! `I_k = clamp(I_{k-1} + e_k dt, -I_max, I_max)` (backward Euler); the derivative filter is the
//! exact discretisation of a first-order lag of time constant `T_f`:
//! `D_k = D_{k-1} + (1 - e^{-dt / T_f}) (D_raw - D_{k-1})` (`T_f = 0` disables it; the first
//! update starts the filter on its input). The output is clamped to `+-u_max`. Anti-windup is
//! **conditional integration (clamping)**: when the unclamped output exceeds its limit and the
//! error would drive it further out, the integral keeps its previous value. The hard limit
//! `I_max` bounds the integral in every case.
//!
//! # Gain mapping (Eqs. 13-15)
//!
//! With `alpha` clipped to `[-1, 1]^12`:
//! `Kp = Kp0 (1 + 0.6 alpha[0..4])`, `Ki = Ki0 (1 + 0.7 alpha[4..8])`,
//! `Kd = Kd0 (1 + 0.4 alpha[8..12])`, elementwise. So `Kp in [0.4, 1.6] Kp0`,
//! `Ki in [0.3, 1.7] Ki0`, `Kd in [0.6, 1.4] Kd0`. A NaN or infinite `alpha` is refused with
//! an error naming its index.
//!
//! # Default base gains
//!
//! Chosen by pole placement on the unit double integrator, then lowered on roll and pitch
//! until the gain certificate ([`crate::certificate`]) holds 30 deg / 6 dB over the +-25 %
//! effectiveness family with the 25 ms motor lag: roll/pitch `Kp0 = 120`, `Ki0 = 150`,
//! `Kd0 = 16` (the earlier 190 / 400 / 20 from `w = 12 rad/s` left 27 deg at `c = 1.667`);
//! yaw (`w = 6`, `zeta = 0.8`, `w_i = 1.5`) `Kp0 = 50`, `Ki0 = 50`, `Kd0 = 11`; thrust (altitude;
//! `w = 4`, `zeta = 0.8`, `w_i = 1`) `Kp0 = 22`, `Ki0 = 16`, `Kd0 = 7.4`.
//!
//! # Stability of the alpha box
//!
//! "Positive and bounded gains" (the paper's Assumption 3) is not stability, and the ideal
//! `s^3 + Kd s^2 + Kp s + Ki` Routh test that stood here checked a simpler loop than the one that
//! flies. The margin of the sampled loop with motor lag, filters and the observer's feedforward,
//! over the parameter family, is [`crate::certificate`]'s: base gains that miss it are refused
//! (`FlightConfig::check_base_gains`, the gains file's parser, the tuner), and a regulator's
//! `alpha` is projected into the certified box before it is set (`FlightLoop::step`).
//!
//! # Feedforward filter
//!
//! `d_hat` reaches the law through a first-order filter of time constant `T_ff`
//! (`feedforward_tau`, 0 = none): `f_k = f_{k-1} + (1 - e^{-dt / T_ff}) (d_hat_k - f_{k-1})`,
//! started on its input, so `a = ... - Kff f`. See docs/CONTROL.md for why.
//!
//! `update` allocates nothing.
use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::smdob::check_dt;

/// Gain-adjustment span of `Kp` (Eq. 13).
pub const KP_SPAN: f64 = 0.6;
/// Gain-adjustment span of `Ki` (Eq. 14).
pub const KI_SPAN: f64 = 0.7;
/// Gain-adjustment span of `Kd` (Eq. 15).
pub const KD_SPAN: f64 = 0.4;

/// Default feedforward gains `Kff` (roll, pitch, yaw, thrust). Table 3's 0.9 on roll and pitch
/// is set to 0: under effectiveness error that feedforward is positive feedback (the observer
/// reads `(c - 1) u` of the controller's own torque), it cost the certified margin and, in the
/// 1 kHz loop on the weakest vehicle of the family, it doubled the hover's roll-rate ringing
/// with or without a filter, while the nominal disturbance rejection it bought was nil
/// (DRR 0.918 -> 0.917 without it, over the study's flights). Yaw (1.1, filtered) and the
/// vertical channel (0.7, on the hover-thrust-corrected estimate) keep Table 3's gains.
/// docs/CONTROL.md, "Why the rotational feedforward is off".
pub const DEFAULT_KFF: [f64; 4] = [0.0, 0.0, 1.1, 0.7];

/// Default feedforward filter time constants `T_ff`, s (roll, pitch, yaw, thrust): chosen
/// with the gain certificate (docs/CONTROL.md).
pub const DEFAULT_FEEDFORWARD_TAU: [f64; 4] = [0.0, 0.0, 0.3, 0.0];

/// Channel names, in channel order.
pub const CHANNEL_NAMES: [&str; 4] = ["roll", "pitch", "yaw", "thrust"];

/// Names used in errors about `alpha`, by index (`0..4` Kp, `4..8` Ki, `8..12` Kd).
pub const ALPHA_NAMES: [&str; 12] = [
    "alpha[0]",
    "alpha[1]",
    "alpha[2]",
    "alpha[3]",
    "alpha[4]",
    "alpha[5]",
    "alpha[6]",
    "alpha[7]",
    "alpha[8]",
    "alpha[9]",
    "alpha[10]",
    "alpha[11]",
];

/// Refuse a non-finite `alpha` (error naming the index) and return it clipped to `[-1, 1]`.
///
/// # Errors
/// [`ControlError::InvalidParameter`] with `name = "alpha[i]"` for the first NaN/infinite entry.
pub fn clip_alpha(alpha: &[f64; 12]) -> Result<[f64; 12], ControlError> {
    let mut out = [0.0; 12];
    for (i, (&a, o)) in alpha.iter().zip(out.iter_mut()).enumerate() {
        if !a.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: ALPHA_NAMES[i],
                value: a,
                reason: "gain adjustment factor must be finite".into(),
            });
        }
        *o = a.clamp(-1.0, 1.0);
    }
    Ok(out)
}

/// Diagonal PID gains per channel (roll, pitch, yaw, thrust), in the natural units of a unit
/// double integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// proportional gains, 1/s^2 (`> 0`)
    pub kp: [f64; 4],
    /// integral gains, 1/s^3 (`>= 0`)
    pub ki: [f64; 4],
    /// derivative gains, 1/s (`>= 0`)
    pub kd: [f64; 4],
}

impl Default for PidGains {
    /// Pole-placement gains for the Table-4 vehicle (module docs).
    fn default() -> Self {
        Self {
            kp: [120.0, 120.0, 50.0, 22.0],
            ki: [150.0, 150.0, 50.0, 16.0],
            kd: [16.0, 16.0, 11.0, 7.4],
        }
    }
}

fn check_array(
    name: &'static str,
    values: &[f64],
    strictly_positive: bool,
) -> Result<(), ControlError> {
    for &v in values {
        let ok = v.is_finite() && if strictly_positive { v > 0.0 } else { v >= 0.0 };
        if !ok {
            return Err(ControlError::InvalidParameter {
                name,
                value: v,
                reason: if strictly_positive {
                    "must be finite and > 0"
                } else {
                    "must be finite and >= 0"
                }
                .into(),
            });
        }
    }
    Ok(())
}

impl PidGains {
    /// Check the gains; the error names the field.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for `kp <= 0`, `ki < 0`, `kd < 0` or non-finite.
    pub fn validate(&self) -> Result<(), ControlError> {
        check_array("kp", &self.kp, true)?;
        check_array("ki", &self.ki, false)?;
        check_array("kd", &self.kd, false)
    }

    /// Effective gains for an adjustment factor (Eqs. 13-15); `alpha` is clipped to `[-1, 1]`.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the index of a non-finite `alpha`.
    pub fn adjusted(&self, alpha: &[f64; 12]) -> Result<Self, ControlError> {
        let a = clip_alpha(alpha)?;
        Ok(self.adjusted_clipped(&a))
    }

    fn adjusted_clipped(&self, a: &[f64; 12]) -> Self {
        let mut g = *self;
        for i in 0..4 {
            g.kp[i] = self.kp[i] * (1.0 + KP_SPAN * a[i]);
            g.ki[i] = self.ki[i] * (1.0 + KI_SPAN * a[4 + i]);
            g.kd[i] = self.kd[i] * (1.0 + KD_SPAN * a[8 + i]);
        }
        g
    }
}

/// Configuration of the [`AdaptivePid`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidConfig {
    /// base gains `Kp0, Ki0, Kd0` (Table 2's role; values from the module docs)
    pub base: PidGains,
    /// feedforward gains `Kff` on `d_hat`, dimensionless (Table 3: 0.9, 0.9, 1.1, 0.7)
    pub kff: [f64; 4],
    /// principal inertia `[Ixx, Iyy, Izz]` that scales the attitude channels, kg m^2
    pub inertia: [f64; 3],
    /// mass that scales the thrust channel, kg
    pub mass: f64,
    /// derivative filter time constants `T_f`, s (0 disables the filter)
    pub derivative_tau: [f64; 4],
    /// time constants `T_ff` of the first-order filter between the observer's estimate and
    /// its feedforward, s (0: none). The estimate holds part of the controller's own effect
    /// when the plant's effectiveness differs from the model's; filtering keeps that second
    /// loop out of the crossover band (docs/CONTROL.md, the gain certificate)
    pub feedforward_tau: [f64; 4],
    /// integral limits `I_max`: rad s (attitude), m s (thrust)
    pub integral_limit: [f64; 4],
    /// output limits `u_max`: N m (roll, pitch, yaw torque), N (thrust correction)
    pub output_limit: [f64; 4],
    /// floor `c_min` on `cos(phi) cos(theta)` in the thrust channel's tilt compensation
    pub min_tilt_cos: f64,
}

impl Default for PidConfig {
    fn default() -> Self {
        Self {
            base: PidGains::default(),
            kff: DEFAULT_KFF,
            inertia: [0.015, 0.015, 0.028],
            mass: 1.2,
            derivative_tau: [0.005, 0.005, 0.01, 0.02],
            feedforward_tau: DEFAULT_FEEDFORWARD_TAU,
            integral_limit: [0.05, 0.05, 0.1, 0.2],
            output_limit: [1.0, 1.0, 0.12, 6.0],
            min_tilt_cos: 0.5,
        }
    }
}

impl PidConfig {
    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad value.
    pub fn validate(&self) -> Result<(), ControlError> {
        self.base.validate()?;
        check_array("kff", &self.kff, false)?;
        check_array("feedforward_tau", &self.feedforward_tau, false)?;
        check_array("inertia", &self.inertia, true)?;
        check_array("mass", &[self.mass], true)?;
        check_array("derivative_tau", &self.derivative_tau, false)?;
        check_array("integral_limit", &self.integral_limit, true)?;
        check_array("output_limit", &self.output_limit, true)?;
        if !(self.min_tilt_cos > 0.0 && self.min_tilt_cos <= 1.0) {
            return Err(ControlError::InvalidParameter {
                name: "min_tilt_cos",
                value: self.min_tilt_cos,
                reason: "must be in (0, 1]".into(),
            });
        }
        Ok(())
    }
}

/// Inputs of one PID step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PidInput {
    /// MPC attitude reference `[phi_ref, theta_ref, psi_ref]`, rad
    pub attitude_ref: [f64; 3],
    /// measured Z-Y-X Euler angles `[phi, theta, psi]`, rad
    pub attitude: [f64; 3],
    /// measured Euler-angle rates `Theta' = W(Theta) omega`, rad/s
    pub attitude_rate: [f64; 3],
    /// MPC-predicted altitude at the current time, m
    pub z_ref: f64,
    /// MPC-predicted vertical velocity at the current time, m/s
    pub vz_ref: f64,
    /// measured altitude, m
    pub z: f64,
    /// measured vertical velocity, m/s
    pub v_z: f64,
    /// SMDOB estimates `[d_p, d_q, d_r (rad/s^2), d_z (m/s^2)]`
    pub d_hat: [f64; 4],
    /// measured `cos(phi) cos(theta)`
    pub tilt_cos: f64,
}

/// Outputs of one PID step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PidOutput {
    /// body torque `[tau_x, tau_y, tau_z]`, N m
    pub torque: [f64; 3],
    /// correction added to the MPC's `T_ref`, N
    pub thrust_correction: f64,
}

impl PidOutput {
    /// `[tau_x, tau_y, tau_z (N m), dT (N)]`.
    #[must_use]
    pub fn as_array(&self) -> [f64; 4] {
        [
            self.torque[0],
            self.torque[1],
            self.torque[2],
            self.thrust_correction,
        ]
    }
}

/// Internal signals of one channel after the last update (the regulator's features).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ChannelSignals {
    /// error `e`: rad (attitude), m (thrust)
    pub error: f64,
    /// integral `I` of the error: rad s, m s
    pub integral: f64,
    /// filtered error rate `D`: rad/s, m/s
    pub derivative: f64,
    /// disturbance estimate received: rad/s^2, m/s^2
    pub d_hat: f64,
    /// the estimate after the feedforward filter (what `Kff` multiplies): rad/s^2, m/s^2
    #[serde(default)]
    pub feedforward: f64,
    /// applied (clamped) output: N m, N
    pub output: f64,
    /// whether the output was clamped
    pub saturated: bool,
}

/// Four-channel adaptive PID with gains set by `alpha` (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptivePid {
    config: PidConfig,
    alpha: [f64; 12],
    gains: PidGains,
    signals: [ChannelSignals; 4],
    started: bool,
}

/// Wrap an angle to `[-pi, pi)`, rad.
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}

impl AdaptivePid {
    /// Build the controller with `alpha = 0` (base gains) and zero state.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the bad config field.
    pub fn new(config: PidConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            alpha: [0.0; 12],
            gains: config.base,
            signals: [ChannelSignals::default(); 4],
            started: false,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// Set the gain-adjustment factor; it is clipped to `[-1, 1]` and the effective gains are
    /// recomputed (Eqs. 13-15). On error nothing changes.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the index of a NaN/infinite entry.
    pub fn set_alpha(&mut self, alpha: &[f64; 12]) -> Result<(), ControlError> {
        let a = clip_alpha(alpha)?;
        self.alpha = a;
        self.gains = self.config.base.adjusted_clipped(&a);
        Ok(())
    }

    /// The (clipped) adjustment factor in use.
    #[must_use]
    pub fn alpha(&self) -> &[f64; 12] {
        &self.alpha
    }

    /// Current effective gains.
    #[must_use]
    pub fn gains(&self) -> PidGains {
        self.gains
    }

    /// Per-channel internal signals after the last update.
    #[must_use]
    pub fn signals(&self) -> &[ChannelSignals; 4] {
        &self.signals
    }

    /// Zero the integrals, filters and stored outputs (the gains and `alpha` are kept).
    pub fn reset(&mut self) {
        self.signals = [ChannelSignals::default(); 4];
        self.started = false;
    }

    /// One control step of length `dt` (s). On error nothing changes.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] naming a non-finite input field,
    /// [`ControlError::InvalidParameter`] for a bad `dt`.
    pub fn update(&mut self, input: &PidInput, dt: f64) -> Result<PidOutput, ControlError> {
        check_dt(dt)?;
        let fields: [(&'static str, &[f64]); 9] = [
            ("attitude_ref", &input.attitude_ref),
            ("attitude", &input.attitude),
            ("attitude_rate", &input.attitude_rate),
            ("z_ref", std::slice::from_ref(&input.z_ref)),
            ("vz_ref", std::slice::from_ref(&input.vz_ref)),
            ("z", std::slice::from_ref(&input.z)),
            ("v_z", std::slice::from_ref(&input.v_z)),
            ("d_hat", &input.d_hat),
            ("tilt_cos", std::slice::from_ref(&input.tilt_cos)),
        ];
        for (name, values) in fields {
            for (index, &value) in values.iter().enumerate() {
                if !value.is_finite() {
                    return Err(ControlError::NonFinite { name, index, value });
                }
            }
        }
        let c = &self.config;
        let mut error = [0.0; 4];
        let mut d_raw = [0.0; 4];
        for i in 0..3 {
            let e = input.attitude_ref[i] - input.attitude[i];
            error[i] = if i == 2 { wrap_angle(e) } else { e };
            d_raw[i] = -input.attitude_rate[i];
        }
        error[3] = input.z_ref - input.z;
        d_raw[3] = input.vz_ref - input.v_z;
        let tilt = input.tilt_cos.max(c.min_tilt_cos);
        let scale = [c.inertia[0], c.inertia[1], c.inertia[2], c.mass / tilt];
        let g = self.gains;
        let mut out = [0.0; 4];
        for i in 0..4 {
            let sig = &mut self.signals[i];
            let tau = c.derivative_tau[i];
            let derivative = if !self.started || tau == 0.0 {
                d_raw[i]
            } else {
                sig.derivative + (-(-dt / tau).exp_m1()) * (d_raw[i] - sig.derivative)
            };
            let tau_ff = c.feedforward_tau[i];
            let feedforward = if !self.started || tau_ff == 0.0 {
                input.d_hat[i]
            } else {
                sig.feedforward + (-(-dt / tau_ff).exp_m1()) * (input.d_hat[i] - sig.feedforward)
            };
            let limit_i = c.integral_limit[i];
            let command = |integral: f64| {
                scale[i]
                    * (g.kp[i] * error[i] + g.ki[i] * integral + g.kd[i] * derivative
                        - c.kff[i] * feedforward)
            };
            let candidate = (sig.integral + error[i] * dt).clamp(-limit_i, limit_i);
            let u_max = c.output_limit[i];
            let mut unclamped = command(candidate);
            let mut integral = candidate;
            let winding =
                (unclamped > u_max && error[i] > 0.0) || (unclamped < -u_max && error[i] < 0.0);
            if winding {
                integral = sig.integral.clamp(-limit_i, limit_i);
                unclamped = command(integral);
            }
            let u = unclamped.clamp(-u_max, u_max);
            *sig = ChannelSignals {
                error: error[i],
                integral,
                derivative,
                d_hat: input.d_hat[i],
                feedforward,
                output: u,
                saturated: unclamped.abs() > u_max,
            };
            out[i] = u;
        }
        self.started = true;
        Ok(PidOutput {
            torque: [out[0], out[1], out[2]],
            thrust_correction: out[3],
        })
    }
}
