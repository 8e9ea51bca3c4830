//! Incremental nonlinear dynamic inversion (INDI), the adaptive-control baseline of flight in
//! wind and under model mismatch: controller `indi`.
//!
//! References: E. J. J. Smeur, Q. P. Chu, G. C. H. E. de Croon, "Adaptive incremental nonlinear
//! dynamic inversion for attitude control of micro air vehicles", JGCD 39(3), 2016 (the inner
//! law, the synchronising filter); E. Tal, S. Karaman, "Accurate tracking of aggressive
//! quadrotor trajectories using incremental nonlinear dynamic inversion and differential
//! flatness", IEEE TCST 29(3), 2021 (the structure: an incremental law on the linear
//! acceleration whose thrust vector gives the attitude reference, on top of an incremental law
//! on the angular acceleration). `AdaptiveQuadBench` (github Dz298/AdaptiveQuadBench,
//! `controller/indi_adaptive_controller.py`) was read as a reference.
//!
//! # Structure (Tal & Karaman's, with the geometric attitude reference of [`crate::geometric`])
//!
//! World frame `z` up, `R` body -> world, `W` the body rates. `m`, `J` are the **nominal**
//! mass and inertia (the plant flies perturbed ones). The loop hands the controller the thrust
//! and torques the rotors produce now, `(f_m, tau_m)` = the nominal mixer applied to the
//! measured rotor speeds (ESC telemetry), as it hands them to the observers. `H` is a
//! second-order Butterworth low-pass; the same `H` filters a loop's measured derivative and its
//! actuator feedback (Smeur's synchronisation: the increment then compares signals of equal
//! delay).
//!
//! ```text
//! translational INDI                           (H_t: cutoff accel_filter_hz)
//! s     = (f_m / m) R e3                        specific thrust produced, world, m/s^2
//! a_f   = d/dt H_t[v],   s_f = H_t[s]           filtered acceleration and specific thrust
//! a_c   = a_d - K_x e_x - K_v e_v               commanded acceleration (e_x = p - p_d, ...)
//! T_c   = s_f + (a_c - a_f)                     commanded specific thrust vector
//! f     = m T_c . R e3,   R_d = R_d(T_c, psi_d) (geometric::desired_attitude)
//!
//! rotational INDI                              (H_r: cutoff filter_hz)
//! e_R, e_W                                      as geometric (W_d = (0, 0, psi_d'))
//! nu    = -K_R e_R - K_W e_W                    commanded angular acceleration, rad/s^2
//! W'_f  = d/dt H_r[W],   tau_f = H_r[tau_m]
//! M     = tau_f + J (nu - W'_f)                 body moments, N m
//! ```
//!
//! `(f, M)` go through the stack's mixer and its saturation (`[0, Omega_max]`, roll/pitch >
//! thrust > yaw), as `se3`'s. `d/dt` is the backward difference of the filtered signal.
//!
//! **Why it is adaptive.** With `J W' = tau + d` (everything the model does not hold in `d`:
//! wind torques, inertia and `k_f` mismatch, a weak rotor) and exact filters, `J W'_f - tau_f =
//! H[d]`, so `M = J nu - H[d]`: the increment subtracts the filtered disturbance without a model
//! of it. With the actuator lag `A(s)` and a control effectiveness `c` times the model's, the
//! loop from `nu` is `W' = A (nu - H d / J) + d / J` at `c = 1`, and the feedback through
//! `(1 - c) A H` is stable for every `c` in `(0, 2)` (`|A H| <= 1`): the +-25 % family has
//! `c` in `[0.6, 1.67]`. The same holds for the translational increment, whose "actuator" is
//! the attitude loop: `T_c - s_f = a_c - a_f` removes steady forces (drag, wind, a mass or `k_f`
//! mismatch) with no integrator.
//!
//! **What is left out.** Tal & Karaman feed the reference jerk and snap forward into `W_d` and
//! `nu` (differential flatness); the paths give neither, so (as `se3` does) those terms are
//! dropped. Smeur's online estimation of the control effectiveness (the "adaptive" of the 2016
//! title) is not included: the effectiveness is the nominal mixer's, fixed (the mismatch is the
//! point of the comparison).
//!
//! **Guards.** A NaN or infinite measurement, reference or rotor telemetry is
//! [`ControlError::NonFiniteInput`] (the loop treats it as divergence, as for `se3`). A
//! non-finite *estimate* (a filter state overflowing on finite but huge inputs) is not an
//! error: the filters restart from the current measurement, the step flies without increments,
//! and [`IndiOutput::reset`] and [`IndiController::resets`] report it.
//!
//! `update` allocates nothing.
use nalgebra::Vector3;
use quadgain_sim::path::Reference;
use quadgain_sim::{QuadParams, State};
use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::geometric::{attitude_error, desired_attitude};

/// Gains and filters of the INDI controller (module docs); the gains are accelerations per
/// error, so they carry over to any vehicle size.
///
/// Defaults: the outer and attitude gains are `se3`'s defaults (`RotorPy`'s `SE3Control`, the
/// PID's yaw poles; `geometric::Se3Gains`), so the two start the tuner from the same loop
/// shapes. `filter_hz = 20 Hz` on the gyro and the rotor torques: above the attitude loop's
/// 23 rad/s (3.7 Hz) by a factor 5, and the differentiated gyro noise it lets through (white
/// 0.005 rad/s at 500 Hz) is about 0.1 rad/s^2 rms. `accel_filter_hz = 5 Hz` on the velocity
/// and the specific thrust: above the position loop's 2-4 rad/s, and the differentiated velocity
/// noise (white 0.01 m/s) is about 0.03 m/s^2 rms there (30 Hz would give 0.4 m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IndiGains {
    /// horizontal position gain, 1/s^2
    pub kx_xy: f64,
    /// vertical position gain, 1/s^2
    pub kx_z: f64,
    /// horizontal velocity gain, 1/s
    pub kv_xy: f64,
    /// vertical velocity gain, 1/s
    pub kv_z: f64,
    /// roll/pitch attitude gain, 1/s^2
    pub kr_rp: f64,
    /// roll/pitch rate gain, 1/s
    pub kw_rp: f64,
    /// yaw attitude gain, 1/s^2
    pub kr_yaw: f64,
    /// yaw rate gain, 1/s
    pub kw_yaw: f64,
    /// cutoff of the rotational loop's filter `H_r` (gyro and rotor torques), Hz
    pub filter_hz: f64,
    /// cutoff of the translational loop's filter `H_t` (velocity and specific thrust), Hz
    pub accel_filter_hz: f64,
}

impl Default for IndiGains {
    fn default() -> Self {
        Self {
            kx_xy: 6.5,
            kx_z: 15.0,
            kv_xy: 4.0,
            kv_z: 9.0,
            kr_rp: 544.0,
            kw_rp: 46.64,
            kr_yaw: 36.0,
            kw_yaw: 9.6,
            filter_hz: 20.0,
            accel_filter_hz: 5.0,
        }
    }
}

/// Largest filter cutoff as a fraction of the controller's rate (the bilinear transform's
/// prewarping diverges at the Nyquist frequency, half the rate).
pub const MAX_CUTOFF_FRACTION: f64 = 0.4;

impl IndiGains {
    /// Check every gain and cutoff is positive and finite, and each cutoff is below
    /// [`MAX_CUTOFF_FRACTION`] times `rate_hz`, the rate the controller runs at.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the field (`indi.kx_xy`, ...).
    pub fn validate(&self, rate_hz: f64) -> Result<(), ControlError> {
        for (name, v) in [
            ("indi.kx_xy", self.kx_xy),
            ("indi.kx_z", self.kx_z),
            ("indi.kv_xy", self.kv_xy),
            ("indi.kv_z", self.kv_z),
            ("indi.kr_rp", self.kr_rp),
            ("indi.kw_rp", self.kw_rp),
            ("indi.kr_yaw", self.kr_yaw),
            ("indi.kw_yaw", self.kw_yaw),
            ("indi.filter_hz", self.filter_hz),
            ("indi.accel_filter_hz", self.accel_filter_hz),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be positive and finite".into() });
            }
        }
        for (name, v) in [("indi.filter_hz", self.filter_hz), ("indi.accel_filter_hz", self.accel_filter_hz)] {
            if v > MAX_CUTOFF_FRACTION * rate_hz {
                return Err(ControlError::InvalidParameter {
                    name,
                    value: v,
                    reason: format!("must be at most {MAX_CUTOFF_FRACTION} x the controller's rate ({rate_hz} Hz)"),
                });
            }
        }
        Ok(())
    }
}

/// A second-order Butterworth low-pass (bilinear transform with prewarping, unit DC gain),
/// direct form II transposed, on three channels at once.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LowPass2 {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    s1: [f64; 3],
    s2: [f64; 3],
}

impl LowPass2 {
    /// A filter with cutoff `cutoff_hz` at sample rate `rate_hz` (cutoff below half the rate).
    #[must_use]
    pub fn new(cutoff_hz: f64, rate_hz: f64) -> Self {
        let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
        let sqrt2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + sqrt2 * k + k * k);
        let b0 = k * k * norm;
        Self { b0, b1: 2.0 * b0, b2: b0, a1: 2.0 * (k * k - 1.0) * norm, a2: (1.0 - sqrt2 * k + k * k) * norm, s1: [0.0; 3], s2: [0.0; 3] }
    }

    /// Put the filter at rest on the constant input `x` (its output is then `x`).
    pub fn settle(&mut self, x: &Vector3<f64>) {
        for i in 0..3 {
            self.s1[i] = (1.0 - self.b0) * x[i];
            self.s2[i] = (self.b2 - self.a2) * x[i];
        }
    }

    /// One sample in, one out.
    pub fn step(&mut self, x: &Vector3<f64>) -> Vector3<f64> {
        let mut y = Vector3::zeros();
        for i in 0..3 {
            y[i] = self.b0 * x[i] + self.s1[i];
            self.s1[i] = self.b1 * x[i] - self.a1 * y[i] + self.s2[i];
            self.s2[i] = self.b2 * x[i] - self.a2 * y[i];
        }
        y
    }

    fn is_finite(&self) -> bool {
        self.s1.iter().chain(self.s2.iter()).all(|v| v.is_finite())
    }
}

/// One step's command and internal signals.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct IndiOutput {
    /// collective thrust `f = m T_c . R e3`, N (may be negative; the mixer clips it)
    pub thrust: f64,
    /// body moments `M`, N m
    pub moment: [f64; 3],
    /// commanded specific thrust vector `T_c`, world frame, m/s^2
    pub specific_thrust: [f64; 3],
    /// desired attitude `R_d` as roll, pitch, yaw (Z-Y-X), rad
    pub attitude_ref: [f64; 3],
    /// attitude error `e_R`
    pub e_r: [f64; 3],
    /// rate error `e_W`, rad/s
    pub e_w: [f64; 3],
    /// commanded angular acceleration `nu`, rad/s^2
    pub angular_accel_cmd: [f64; 3],
    /// filtered angular acceleration `W'_f`, rad/s^2
    pub angular_accel: [f64; 3],
    /// filtered linear acceleration `a_f`, world frame, m/s^2
    pub accel: [f64; 3],
    /// whether a fallback direction of the desired attitude was used (`geometric`)
    pub degenerate: bool,
    /// whether the filters restarted this step (a non-finite estimate; module docs)
    pub reset: bool,
}

/// The INDI controller for one nominal vehicle: gains, the four filters and their last outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndiController {
    gains: IndiGains,
    mass: f64,
    gravity: f64,
    inertia: [f64; 3],
    dt: f64,
    /// `H_r` on the body rates and on the rotor torques
    rate_filter: LowPass2,
    torque_filter: LowPass2,
    /// `H_t` on the velocity and on the specific thrust
    velocity_filter: LowPass2,
    thrust_filter: LowPass2,
    /// last filtered body rates and velocity (`None` before the first step)
    previous: Option<[[f64; 3]; 2]>,
    resets: u64,
    last: IndiOutput,
}

impl Default for IndiController {
    /// The default gains for the default vehicle at 500 Hz.
    fn default() -> Self {
        Self::new(IndiGains::default(), &QuadParams::default(), 500.0).expect("the default gains are valid at 500 Hz")
    }
}

impl IndiController {
    /// A controller for the nominal vehicle `nominal` (mass, inertia, gravity) with `gains`,
    /// run at `rate_hz` (the loop's inner rate).
    ///
    /// # Errors
    /// [`IndiGains::validate`]'s, or [`ControlError::InvalidParameter`] for a rate that is not
    /// positive and finite.
    pub fn new(gains: IndiGains, nominal: &QuadParams, rate_hz: f64) -> Result<Self, ControlError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(ControlError::InvalidParameter { name: "indi rate_hz", value: rate_hz, reason: "must be positive and finite".into() });
        }
        gains.validate(rate_hz)?;
        let rot = LowPass2::new(gains.filter_hz, rate_hz);
        let tr = LowPass2::new(gains.accel_filter_hz, rate_hz);
        Ok(Self {
            gains,
            mass: nominal.mass,
            gravity: nominal.gravity,
            inertia: [nominal.ixx, nominal.iyy, nominal.izz],
            dt: 1.0 / rate_hz,
            rate_filter: rot,
            torque_filter: rot,
            velocity_filter: tr,
            thrust_filter: tr,
            previous: None,
            resets: 0,
            last: IndiOutput::default(),
        })
    }

    /// The gains flown.
    #[must_use]
    pub fn gains(&self) -> &IndiGains {
        &self.gains
    }

    /// The last step's output (zero before the first).
    #[must_use]
    pub fn last(&self) -> &IndiOutput {
        &self.last
    }

    /// How many times the filters restarted on a non-finite estimate since the last reset.
    #[must_use]
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Forget the filters' history and the last output.
    pub fn reset(&mut self) {
        self.previous = None;
        self.resets = 0;
        self.last = IndiOutput::default();
    }

    fn settle(&mut self, omega: &Vector3<f64>, torque: &Vector3<f64>, v: &Vector3<f64>, spec: &Vector3<f64>) {
        self.rate_filter.settle(omega);
        self.torque_filter.settle(torque);
        self.velocity_filter.settle(v);
        self.thrust_filter.settle(spec);
        self.previous = Some([(*omega).into(), (*v).into()]);
    }

    /// One step of the law (module docs) from the measurement `y` (its `p, v, euler, omega`),
    /// the thrust and torques the rotors produce now `acting = [f (N), tau_x, tau_y, tau_z (N m)]`
    /// (nominal mixer on the measured rotor speeds) and the reference `r`; `dt` must be the
    /// period the controller was built for.
    ///
    /// # Errors
    /// [`ControlError::NonFiniteInput`] naming the measurement, the telemetry or the reference
    /// when one holds a NaN or an infinity (the state is left unchanged), or
    /// [`ControlError::InvalidParameter`] for a `dt` other than the controller's period.
    pub fn update(&mut self, y: &State, acting: &[f64; 4], r: &Reference, dt: f64) -> Result<IndiOutput, ControlError> {
        if !(dt.is_finite() && (dt - self.dt).abs() <= 1e-9 * self.dt) {
            return Err(ControlError::InvalidParameter { name: "dt", value: dt, reason: format!("must be the controller's period, {} s", self.dt) });
        }
        if !y.p.iter().chain(y.v.iter()).chain(y.euler.iter()).chain(y.omega.iter()).all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "indi measurement (p, v, euler, omega)" });
        }
        if !acting.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "indi rotor telemetry (thrust, torques)" });
        }
        if !(r.p.iter().chain(r.v.iter()).chain(r.a.iter()).all(|v| v.is_finite()) && r.yaw.is_finite() && r.yaw_rate.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "indi reference (p, v, a, yaw, yaw_rate)" });
        }
        let g = self.gains;
        let rot = y.rotation();
        let torque = Vector3::new(acting[1], acting[2], acting[3]);
        let spec = rot.column(2) * (acting[0] / self.mass);
        if self.previous.is_none() {
            self.settle(&y.omega, &torque, &y.v, &spec);
        }
        let [w_prev, v_prev] = self.previous.unwrap_or([[0.0; 3]; 2]);
        let omega_f = self.rate_filter.step(&y.omega);
        let mut tau_f = self.torque_filter.step(&torque);
        let v_f = self.velocity_filter.step(&y.v);
        let mut s_f = self.thrust_filter.step(&spec);
        let mut alpha_f = (omega_f - Vector3::from(w_prev)) / dt;
        let mut a_f = (v_f - Vector3::from(v_prev)) / dt;
        let finite = [&alpha_f, &a_f, &tau_f, &s_f].iter().all(|x| x.iter().all(|v| v.is_finite()))
            && [&self.rate_filter, &self.torque_filter, &self.velocity_filter, &self.thrust_filter].iter().all(|f| f.is_finite());
        if finite {
            self.previous = Some([omega_f.into(), v_f.into()]);
        } else {
            // restart from the present: no increment this step
            self.settle(&y.omega, &torque, &y.v, &spec);
            self.resets += 1;
            alpha_f = Vector3::zeros();
            a_f = Vector3::zeros();
            tau_f = torque;
            s_f = spec;
        }
        let kx = Vector3::new(g.kx_xy, g.kx_xy, g.kx_z);
        let kv = Vector3::new(g.kv_xy, g.kv_xy, g.kv_z);
        let a_c = r.a - kx.component_mul(&(y.p - r.p)) - kv.component_mul(&(y.v - r.v));
        let t_c = s_f + (a_c - a_f);
        let force = self.mass * t_c;
        let thrust = force.dot(&rot.column(2));
        let (r_d, degenerate) = desired_attitude(&force, r.yaw, &rot, self.mass * self.gravity);
        let e_r = attitude_error(&rot, &r_d);
        let e_w = y.omega - rot.transpose() * r_d * Vector3::new(0.0, 0.0, r.yaw_rate);
        let kr = Vector3::new(g.kr_rp, g.kr_rp, g.kr_yaw);
        let kw = Vector3::new(g.kw_rp, g.kw_rp, g.kw_yaw);
        let nu = -kr.component_mul(&e_r) - kw.component_mul(&e_w);
        let moment = tau_f + Vector3::from(self.inertia).component_mul(&(nu - alpha_f));
        let (roll, pitch, yaw) = nalgebra::Rotation3::from_matrix_unchecked(r_d).euler_angles();
        self.last = IndiOutput {
            thrust,
            moment: moment.into(),
            specific_thrust: t_c.into(),
            attitude_ref: [roll, pitch, yaw],
            e_r: e_r.into(),
            e_w: e_w.into(),
            angular_accel_cmd: nu.into(),
            angular_accel: alpha_f.into(),
            accel: a_f.into(),
            degenerate,
            reset: !finite,
        };
        Ok(self.last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;
    use quadgain_sim::Mixer;

    const DT: f64 = 0.002;

    fn hover_state(yaw: f64) -> State {
        State::hover(Vector3::new(0.5, -0.2, 1.5), yaw, &QuadParams::default())
    }

    fn reference_at(s: &State, yaw: f64) -> Reference {
        Reference { p: s.p, v: Vector3::zeros(), a: Vector3::zeros(), yaw, yaw_rate: 0.0 }
    }

    fn acting(s: &State) -> [f64; 4] {
        let (f, tau) = Mixer::new(&QuadParams::default()).forward(&s.rotor);
        [f, tau.x, tau.y, tau.z]
    }

    fn controller() -> IndiController {
        IndiController::new(IndiGains::default(), &QuadParams::default(), 500.0).unwrap()
    }

    #[test]
    fn hover_on_the_reference_gives_hover_rotor_speeds() {
        let q = QuadParams::default();
        for yaw in [0.0, 0.7, -2.5] {
            let s = hover_state(yaw);
            let mut c = controller();
            for _ in 0..50 {
                let out = c.update(&s, &acting(&s), &reference_at(&s, yaw), DT).unwrap();
                assert!((out.thrust - q.mass * q.gravity).abs() < 1e-9, "yaw {yaw}: f = {}", out.thrust);
                assert!(out.moment.iter().all(|m| m.abs() < 1e-12), "yaw {yaw}: M = {:?}", out.moment);
                assert!(out.angular_accel.iter().chain(out.accel.iter()).all(|a| a.abs() < 1e-12));
                assert!(!out.degenerate && !out.reset);
                let rotors: Vector4<f64> = Mixer::new(&q).inverse(out.thrust, &Vector3::from(out.moment));
                for w in rotors.iter() {
                    assert!((w - q.hover_rotor_speed()).abs() < 1e-6, "{rotors:?}");
                }
            }
        }
    }

    #[test]
    fn an_attitude_error_gives_a_restoring_moment() {
        // level hover, then suddenly rolled right (+phi about +x): the filtered thrust vector,
        // hence R_d, is still (nearly) level, so e_R,x ~ +0.1 and the moment about x is
        // negative. (A tilt held with no acceleration is a balanced disturbance, which the
        // translational increment keeps: R_d follows the filtered thrust vector.)
        let s = hover_state(0.0);
        let r = reference_at(&s, 0.0);
        let mut c = controller();
        for _ in 0..50 {
            c.update(&s, &acting(&s), &r, DT).unwrap();
        }
        let mut rolled = s;
        rolled.euler.x = 0.1;
        let out = c.update(&rolled, &acting(&rolled), &r, DT).unwrap();
        assert!(out.e_r[0] > 0.09 && out.angular_accel_cmd[0] < 0.0 && out.moment[0] < 0.0, "{out:?}");
        assert!(out.moment[1].abs() < 1e-12 && out.moment[2].abs() < 1e-12, "{out:?}");
        // a yaw reference to the left (+z) gives a positive yaw moment
        let s = hover_state(0.0);
        let mut c = controller();
        let out = c.update(&s, &acting(&s), &reference_at(&s, 0.2), DT).unwrap();
        assert!(out.moment[2] > 0.0 && out.moment[0].abs() < 1e-12 && out.moment[1].abs() < 1e-12, "{out:?}");
    }

    #[test]
    fn a_position_error_tilts_towards_the_reference() {
        // reference 1 m ahead in +x: the commanded thrust leans forward, pitch_d > 0, M_y > 0;
        // 1 m above: more thrust, no moment
        let q = QuadParams::default();
        let s = hover_state(0.0);
        let mut r = reference_at(&s, 0.0);
        r.p.x += 1.0;
        let out = controller().update(&s, &acting(&s), &r, DT).unwrap();
        assert!(out.specific_thrust[0] > 0.0 && out.attitude_ref[1] > 0.0 && out.moment[1] > 0.0, "{out:?}");
        assert!(out.attitude_ref[0].abs() < 1e-12 && out.moment[0].abs() < 1e-12);
        let mut r = reference_at(&s, 0.0);
        r.p.z += 1.0;
        let out = controller().update(&s, &acting(&s), &r, DT).unwrap();
        assert!((out.thrust - q.mass * (q.gravity + IndiGains::default().kx_z)).abs() < 1e-9, "{out:?}");
    }

    #[test]
    fn the_increment_subtracts_the_measured_angular_acceleration() {
        // body rate ramping at 0.02 rad/s^2 about x with the rotor torques unchanged: something
        // unmodelled pushes; once the filter has settled on the ramp W'_f = 2 and the law
        // asks for J (nu - W'_f) on top of tau_f, i.e. it takes the push off
        let q = QuadParams::default();
        let mut c = controller();
        let mut s = hover_state(0.0);
        let r = reference_at(&s, 0.0);
        let mut out = IndiOutput::default();
        for k in 0..400 {
            s.omega.x = 0.02 * f64::from(k) * DT;
            out = c.update(&s, &acting(&s), &r, DT).unwrap();
        }
        assert!((out.angular_accel[0] - 0.02).abs() < 1e-9, "{:?}", out.angular_accel);
        let want = q.ixx * (out.angular_accel_cmd[0] - out.angular_accel[0]);
        assert!((out.moment[0] - want).abs() < 1e-12 && out.moment[0] < -q.ixx * 0.02 * 0.99, "{out:?}");
    }

    #[test]
    fn the_increment_holds_a_torque_the_rotors_already_make() {
        // the rotors make a roll torque and the vehicle does not accelerate (something cancels
        // it): with no error the law keeps that torque (the disturbance is still there)
        let mut c = controller();
        let s = hover_state(0.0);
        let mut a = acting(&s);
        a[1] = 0.03;
        let out = c.update(&s, &a, &reference_at(&s, 0.0), DT).unwrap();
        assert!((out.moment[0] - 0.03).abs() < 1e-12, "{out:?}");
    }

    #[test]
    fn the_filter_has_unit_dc_gain_and_3_db_at_its_cutoff() {
        let mut f = LowPass2::new(20.0, 500.0);
        f.settle(&Vector3::new(1.0, -2.0, 0.5));
        let y = f.step(&Vector3::new(1.0, -2.0, 0.5));
        assert!((y - Vector3::new(1.0, -2.0, 0.5)).norm() < 1e-12, "{y:?}");
        // a 20 Hz sine comes out at 1/sqrt(2) of its amplitude (the bilinear map is prewarped)
        let mut f = LowPass2::new(20.0, 500.0);
        let mut peak: f64 = 0.0;
        for k in 0..5000 {
            let x = (2.0 * std::f64::consts::PI * 20.0 * f64::from(k) / 500.0).sin();
            let y = f.step(&Vector3::new(x, 0.0, 0.0));
            if k > 4000 {
                peak = peak.max(y.x.abs());
            }
        }
        assert!((peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01, "gain at cutoff {peak}");
    }

    #[test]
    fn non_finite_estimates_restart_the_filters() {
        let mut c = controller();
        let s = hover_state(0.0);
        let r = reference_at(&s, 0.0);
        c.update(&s, &acting(&s), &r, DT).unwrap();
        // a finite but huge body rate overflows the differentiated gyro
        let mut huge = s;
        huge.omega.x = 1e308;
        let out = c.update(&huge, &acting(&s), &r, DT).unwrap();
        assert!(out.reset && c.resets() == 1 && out.angular_accel == [0.0; 3], "{out:?}");
        // back to sane measurements the filters restart once more and fly on finitely
        for _ in 0..3 {
            c.update(&s, &acting(&s), &r, DT).unwrap();
        }
        let out = *c.last();
        assert!(!out.reset && out.thrust.is_finite() && out.moment.iter().all(|m| m.is_finite()), "{out:?}");
        assert!(c.resets() >= 1);
        c.reset();
        assert_eq!(c.resets(), 0);
    }

    #[test]
    fn bad_input_is_refused_by_name() {
        let s = hover_state(0.0);
        let r = reference_at(&s, 0.0);
        let mut c = controller();
        let mut bad = s;
        bad.omega.y = f64::NAN;
        assert!(c.update(&bad, &acting(&s), &r, DT).unwrap_err().to_string().contains("indi measurement"));
        assert!(c.update(&s, &[f64::NAN, 0.0, 0.0, 0.0], &r, DT).unwrap_err().to_string().contains("indi rotor telemetry"));
        let mut rb = r;
        rb.a.x = f64::INFINITY;
        assert!(c.update(&s, &acting(&s), &rb, DT).unwrap_err().to_string().contains("indi reference"));
        assert!(matches!(c.update(&s, &acting(&s), &r, 0.01), Err(ControlError::InvalidParameter { name: "dt", .. })));
        assert_eq!(c.last(), &IndiOutput::default());
    }

    #[test]
    fn gains_are_validated_by_field() {
        IndiGains::default().validate(500.0).unwrap();
        let e = IndiGains { kw_rp: 0.0, ..IndiGains::default() }.validate(500.0).unwrap_err();
        assert!(matches!(e, ControlError::InvalidParameter { name: "indi.kw_rp", .. }), "{e}");
        let e = IndiGains { accel_filter_hz: f64::NAN, ..IndiGains::default() }.validate(500.0).unwrap_err();
        assert!(matches!(e, ControlError::InvalidParameter { name: "indi.accel_filter_hz", .. }), "{e}");
        let e = IndiGains { filter_hz: 250.0, ..IndiGains::default() }.validate(500.0).unwrap_err();
        assert!(matches!(e, ControlError::InvalidParameter { name: "indi.filter_hz", .. }) && e.to_string().contains("rate"), "{e}");
        assert!(IndiController::new(IndiGains::default(), &QuadParams::default(), 0.0).is_err());
    }
}
