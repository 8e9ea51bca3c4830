//! L1-adaptive augmentation of the geometric SE(3) law: controller `l1-se3`.
//!
//! Reference: Z. Wu, S. Cheng, P. Zhao, A. Gahlawat, K. A. Ackerman, A. Lakshmanan, C. Yang,
//! J. Yu, N. Hovakimyan, "`L1Quad`: L1 adaptive augmentation of geometric control for agile
//! quadrotors with performance guarantees", arXiv:2302.07208, 2023. `AdaptiveQuadBench`
//! (github Dz298/AdaptiveQuadBench, `controller/geometric_control_l1.py`) was read as a
//! reference implementation.
//!
//! # Law
//!
//! The baseline is this stack's SE(3) law ([`crate::geometric`], with its integral and
//! anti-windup) giving `u_b = (f_b, M_b)`. `L1Quad` writes the translational and rotational
//! dynamics with the uncertainty split into a *matched* part `sigma_m` (4: along the thrust and
//! the three moments, what the inputs can cancel) and an *unmatched* part `sigma_um` (2: body
//! x and y forces). Per inner step `T` (500 Hz), with the **nominal** `m`, `J` and `R_k`,
//! `b_i = R e_i`:
//!
//! ```text
//! state predictor (forward Euler from step k-1, inputs held over the step)
//! v^_k = v^ + T ( -g e3 + (b3 (f_u + s_m0) + b1 s_um0 + b2 s_um1) / m + A_v (v^ - v) )
//! W^_k = W^ + T ( J^-1 (-W x J W + tau_u + s_m123) + A_W (W^ - W) )
//!
//! piecewise-constant adaptation (step k)
//! mu    = A e^{A T} / (e^{A T} - 1) (x^_k - x_k)             per predictor, A = A_v or A_W
//! s_m0  = -m b3 . mu_v,   s_um = -m (b1, b2) . mu_v,   s_m123 = -J mu_W
//!
//! low-pass filter and command
//! u_ad  = -C(s) s_m,   C = w_f / (s + w_f) on f,  (w_M / (s + w_M))^2 on M   (exact discretisation)
//! u     = u_b + u_ad
//! ```
//!
//! The estimate makes the predictor's next step match the measured one; `C` sets how much of
//! it, over which band, is cancelled. Only the matched part is cancelled (as in `L1Quad`);
//! `sigma_um` is estimated and reported.
//!
//! **Where this differs from `L1Quad`, and why.** The predictor's input `(f_u, tau_u)` is the
//! thrust and torques that *act* (the nominal mixer on the measured rotor speeds, averaged over
//! the step: the trapezoid the observers use), not the commanded `u_b + u_ad`. `L1Quad`'s vehicle
//! has no rotor lag in its model; ours lags its commands by 25 ms, and with commanded inputs the
//! lag itself would be the largest "uncertainty" the adaptation cancels. With the acting input
//! `sigma` holds what the model does not (wind, drag, mass / inertia / `k_f` mismatch, a weak
//! rotor), and a control effectiveness `c` times the model's makes the loop
//! `u = u_b - C (c - 1) A u`, stable for `|c - 1| < 1` (`|C| <= 1`, `|A| <= 1`): the +-25 %
//! family has `c` in `[0.6, 1.67]`.
//!
//! **Guards.** Non-finite inputs are [`ControlError::NonFiniteInput`] (the loop treats them as
//! divergence). A non-finite estimate (finite but huge inputs) restarts the predictor from the
//! measurement with zero estimates and filters; [`L1Output::reset`] and
//! [`L1Augmentation::resets`] report it, and that step flies the baseline alone.
//!
//! `update` allocates nothing.
use nalgebra::Vector3;
use quadgain_sim::{QuadParams, State};
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// Settings of the L1 augmentation (module docs).
///
/// Defaults: `A_v = A_W = -1 1/s` (a Hurwitz predictor; with the piecewise-constant law and
/// `T = 2 ms` the adaptation's speed is set by `T`, not `A`: `mu ~ -(x^ - x) / T`), as
/// `AdaptiveQuadBench`. `cutoff_thrust = 10 rad/s` and `cutoff_moment = 20 rad/s` (two
/// cascaded first-order filters) are our choice: below the SE(3) attitude loop (23 rad/s) and
/// the motor (40 rad/s), and the estimate, a differentiated measurement, passes the velocity
/// and gyro noise at about `w_f m sigma_v` = 0.12 N and `w_M J sigma_W` = 0.002 N m rms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct L1Config {
    /// Hurwitz gain of the velocity predictor `A_v`, 1/s (negative)
    pub a_s_v: f64,
    /// Hurwitz gain of the body-rate predictor `A_W`, 1/s (negative)
    pub a_s_omega: f64,
    /// cutoff `w_f` of the thrust channel's low-pass, rad/s
    pub cutoff_thrust_radps: f64,
    /// cutoff `w_M` of each of the moment channels' two low-passes, rad/s
    pub cutoff_moment_radps: f64,
}

impl Default for L1Config {
    fn default() -> Self {
        Self { a_s_v: -1.0, a_s_omega: -1.0, cutoff_thrust_radps: 10.0, cutoff_moment_radps: 20.0 }
    }
}

impl L1Config {
    /// Check the predictor gains are negative and the cutoffs positive, all finite.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the field (`l1.a_s_v`, ...).
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, v) in [("l1.a_s_v", self.a_s_v), ("l1.a_s_omega", self.a_s_omega)] {
            if !(v.is_finite() && v < 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be negative and finite (a Hurwitz predictor)".into() });
            }
        }
        for (name, v) in [("l1.cutoff_thrust_radps", self.cutoff_thrust_radps), ("l1.cutoff_moment_radps", self.cutoff_moment_radps)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter { name, value: v, reason: "must be positive and finite".into() });
            }
        }
        Ok(())
    }
}

/// One step's augmented command and estimates.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct L1Output {
    /// collective thrust `f_b + u_ad,0`, N
    pub thrust: f64,
    /// body moments `M_b + u_ad,1..3`, N m
    pub moment: [f64; 3],
    /// the augmentation `u_ad = [thrust (N), moments (N m)]`
    pub u_ad: [f64; 4],
    /// matched uncertainty estimate `sigma_m = [thrust (N), moments (N m)]`
    pub sigma_matched: [f64; 4],
    /// unmatched uncertainty estimate `sigma_um`, body x and y forces, N
    pub sigma_unmatched: [f64; 2],
    /// whether the predictor restarted this step (a non-finite estimate; module docs)
    pub reset: bool,
}

/// The predictor, estimates and filters between steps (`None` in [`L1Augmentation`] before
/// the first step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct L1Memory {
    v_hat: [f64; 3],
    omega_hat: [f64; 3],
    v: [f64; 3],
    omega: [f64; 3],
    /// `R e1, R e2, R e3` at the last step
    axes: [[f64; 3]; 3],
    /// `[f, tau]` acting at the last step
    acting: [f64; 4],
    sigma_m: [f64; 4],
    sigma_um: [f64; 2],
    /// first low-pass of every matched channel, then the moments' second
    lpf1: [f64; 4],
    lpf2: [f64; 3],
}

/// The L1 augmentation for one nominal vehicle: settings, predictor and filter state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct L1Augmentation {
    config: L1Config,
    mass: f64,
    gravity: f64,
    inertia: [f64; 3],
    memory: Option<L1Memory>,
    resets: u64,
    last: L1Output,
}

impl Default for L1Augmentation {
    /// The default settings for the default vehicle.
    fn default() -> Self {
        Self::new(L1Config::default(), &QuadParams::default()).expect("the default settings are valid")
    }
}

impl L1Augmentation {
    /// An augmentation for the nominal vehicle `nominal` (mass, inertia, gravity).
    ///
    /// # Errors
    /// [`L1Config::validate`]'s.
    pub fn new(config: L1Config, nominal: &QuadParams) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            mass: nominal.mass,
            gravity: nominal.gravity,
            inertia: [nominal.ixx, nominal.iyy, nominal.izz],
            memory: None,
            resets: 0,
            last: L1Output::default(),
        })
    }

    /// The settings flown.
    #[must_use]
    pub fn config(&self) -> &L1Config {
        &self.config
    }

    /// The last step's output (zero before the first).
    #[must_use]
    pub fn last(&self) -> &L1Output {
        &self.last
    }

    /// How many times the predictor restarted on a non-finite estimate since the last reset.
    #[must_use]
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Forget the predictor, the estimates and the filters.
    pub fn reset(&mut self) {
        self.memory = None;
        self.resets = 0;
        self.last = L1Output::default();
    }

    /// One step (module docs): the measurement `y` (its `v, euler, omega`), what the rotors
    /// produce now `acting = [f (N), tau (N m)]` (nominal mixer on the measured rotor speeds),
    /// the baseline's thrust `f_b` (N) and moments `m_b` (N m), over a period of `dt` s.
    ///
    /// # Errors
    /// [`ControlError::NonFiniteInput`] naming the input holding a NaN or an infinity (the
    /// state is left unchanged), or [`ControlError::InvalidParameter`] for `dt` not positive
    /// and finite.
    pub fn update(&mut self, y: &State, acting: &[f64; 4], f_b: f64, m_b: &[f64; 3], dt: f64) -> Result<L1Output, ControlError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::InvalidParameter { name: "dt", value: dt, reason: "must be positive and finite".into() });
        }
        if !y.v.iter().chain(y.euler.iter()).chain(y.omega.iter()).all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "l1 measurement (v, euler, omega)" });
        }
        if !acting.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "l1 rotor telemetry (thrust, torques)" });
        }
        if !(f_b.is_finite() && m_b.iter().all(|v| v.is_finite())) {
            return Err(ControlError::NonFiniteInput { what: "l1 baseline command (thrust, moments)" });
        }
        let rot = y.rotation();
        let axes = [0, 1, 2].map(|i| -> [f64; 3] { rot.column(i).into_owned().into() });
        let fresh = L1Memory {
            v_hat: y.v.into(),
            omega_hat: y.omega.into(),
            v: y.v.into(),
            omega: y.omega.into(),
            axes,
            acting: *acting,
            sigma_m: [0.0; 4],
            sigma_um: [0.0; 2],
            lpf1: [0.0; 4],
            lpf2: [0.0; 3],
        };
        let mut reset = false;
        let next = match self.memory {
            None => fresh,
            Some(m) => {
                let n = self.step(&m, y, acting, axes, dt);
                if memory_is_finite(&n) {
                    n
                } else {
                    reset = true;
                    self.resets += 1;
                    fresh
                }
            }
        };
        self.memory = Some(next);
        let u_ad = [-next.lpf1[0], -next.lpf2[0], -next.lpf2[1], -next.lpf2[2]];
        self.last = L1Output {
            thrust: f_b + u_ad[0],
            moment: [m_b[0] + u_ad[1], m_b[1] + u_ad[2], m_b[2] + u_ad[3]],
            u_ad,
            sigma_matched: next.sigma_m,
            sigma_unmatched: next.sigma_um,
            reset,
        };
        Ok(self.last)
    }

    /// Predictor, adaptation and filters from the memory `m` of step k-1 to step k.
    fn step(&self, m: &L1Memory, y: &State, acting: &[f64; 4], axes: [[f64; 3]; 3], dt: f64) -> L1Memory {
        let c = &self.config;
        let mass = self.mass;
        let j = Vector3::from(self.inertia);
        let [b1, b2, b3] = m.axes.map(Vector3::from);
        // inputs over the step just ended: the trapezoid of what acted at its two ends
        let u = [0, 1, 2, 3].map(|i| 0.5 * (m.acting[i] + acting[i]));
        let v_prev = Vector3::from(m.v);
        let w_prev = Vector3::from(m.omega);
        let v_hat = Vector3::from(m.v_hat);
        let w_hat = Vector3::from(m.omega_hat);
        let force = b3 * (u[0] + m.sigma_m[0]) + b1 * m.sigma_um[0] + b2 * m.sigma_um[1];
        let v_dot = Vector3::new(0.0, 0.0, -self.gravity) + force / mass + c.a_s_v * (v_hat - v_prev);
        let torque = Vector3::new(u[1] + m.sigma_m[1], u[2] + m.sigma_m[2], u[3] + m.sigma_m[3]);
        let w_dot = (torque - w_prev.cross(&j.component_mul(&w_prev))).component_div(&j) + c.a_s_omega * (w_hat - w_prev);
        let v_hat = v_hat + dt * v_dot;
        let w_hat = w_hat + dt * w_dot;
        let phi = |a: f64| {
            let e = (a * dt).exp();
            a * e / (e - 1.0)
        };
        let mu_v = phi(c.a_s_v) * (v_hat - y.v);
        let mu_w = phi(c.a_s_omega) * (w_hat - y.omega);
        let [n1, n2, n3] = axes.map(Vector3::from);
        let sm = -j.component_mul(&mu_w);
        let sigma_m = [-mass * n3.dot(&mu_v), sm.x, sm.y, sm.z];
        let sigma_um = [-mass * n1.dot(&mu_v), -mass * n2.dot(&mu_v)];
        let kf = (-c.cutoff_thrust_radps * dt).exp();
        let km = (-c.cutoff_moment_radps * dt).exp();
        let mut lpf1 = m.lpf1;
        lpf1[0] = kf * lpf1[0] + (1.0 - kf) * sigma_m[0];
        for i in 1..4 {
            lpf1[i] = km * lpf1[i] + (1.0 - km) * sigma_m[i];
        }
        let mut lpf2 = m.lpf2;
        for i in 0..3 {
            lpf2[i] = km * lpf2[i] + (1.0 - km) * lpf1[i + 1];
        }
        L1Memory {
            v_hat: v_hat.into(),
            omega_hat: w_hat.into(),
            v: y.v.into(),
            omega: y.omega.into(),
            axes,
            acting: *acting,
            sigma_m,
            sigma_um,
            lpf1,
            lpf2,
        }
    }
}

fn memory_is_finite(m: &L1Memory) -> bool {
    m.v_hat
        .iter()
        .chain(m.omega_hat.iter())
        .chain(m.sigma_m.iter())
        .chain(m.sigma_um.iter())
        .chain(m.lpf1.iter())
        .chain(m.lpf2.iter())
        .all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;
    use quadgain_sim::Mixer;

    const DT: f64 = 0.002;

    fn hover() -> State {
        State::hover(Vector3::new(0.0, 0.0, 1.0), 0.3, &QuadParams::default())
    }

    fn acting(s: &State) -> [f64; 4] {
        let (f, tau) = Mixer::new(&QuadParams::default()).forward(&s.rotor);
        [f, tau.x, tau.y, tau.z]
    }

    #[test]
    fn hover_of_the_nominal_vehicle_estimates_nothing() {
        let q = QuadParams::default();
        let s = hover();
        let mut l1 = L1Augmentation::default();
        for _ in 0..200 {
            let out = l1.update(&s, &acting(&s), q.mass * q.gravity, &[0.0; 3], DT).unwrap();
            assert!(out.u_ad.iter().chain(out.sigma_matched.iter()).all(|v| v.abs() < 1e-9), "{out:?}");
            assert!((out.thrust - q.mass * q.gravity).abs() < 1e-9 && !out.reset);
            let rotors: Vector4<f64> = Mixer::new(&q).inverse(out.thrust, &Vector3::from(out.moment));
            assert!(rotors.iter().all(|w| (w - q.hover_rotor_speed()).abs() < 1e-6), "{rotors:?}");
        }
    }

    #[test]
    fn a_missing_lift_is_estimated_and_added() {
        // the vehicle sinks at 1 m/s^2 although its rotors make m g: a matched thrust
        // uncertainty of -m (N) along b3; the augmentation adds about m once filtered
        let q = QuadParams::default();
        let mut s = hover();
        let mut l1 = L1Augmentation::default();
        let mut out = L1Output::default();
        for _ in 0..2000 {
            s.v.z -= 1.0 * DT;
            out = l1.update(&s, &acting(&s), q.mass * q.gravity, &[0.0; 3], DT).unwrap();
        }
        // the piecewise-constant law converges in a step to e^{A T} sigma with the exact
        // predictor; the forward-Euler one here to (1 + A T / 2) / (1 - A T / 2) sigma: 0.998
        assert!((out.sigma_matched[0] + q.mass).abs() < 0.005 * q.mass, "{out:?}");
        assert!((out.u_ad[0] - q.mass).abs() < 0.005 * q.mass && out.thrust > q.mass * q.gravity, "{out:?}");
        assert!(out.sigma_unmatched.iter().all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn an_unmodelled_roll_torque_is_opposed() {
        // the body accelerates about +x at 0.5 rad/s^2 with no torque acting: the estimate is
        // +J_xx 0.5 N m, and the augmentation pushes the other way
        let q = QuadParams::default();
        let mut s = hover();
        let mut l1 = L1Augmentation::default();
        let mut out = L1Output::default();
        for _ in 0..1500 {
            s.omega.x += 0.5 * DT;
            out = l1.update(&s, &acting(&s), q.mass * q.gravity, &[0.0; 3], DT).unwrap();
        }
        // the gyroscopic term is zero about x while W = (W_x, 0, 0)
        assert!((out.sigma_matched[1] - q.ixx * 0.5).abs() < 0.005 * q.ixx * 0.5, "{out:?}");
        assert!(out.u_ad[1] < 0.0 && (out.u_ad[1] + q.ixx * 0.5).abs() < 0.005 * q.ixx * 0.5 && out.moment[0] < 0.0, "{out:?}");
    }

    #[test]
    fn non_finite_estimates_restart_the_predictor() {
        let q = QuadParams::default();
        let s = hover();
        let mut l1 = L1Augmentation::default();
        l1.update(&s, &acting(&s), q.mass * q.gravity, &[0.0; 3], DT).unwrap();
        let mut huge = s;
        huge.v.z = 1e308;
        let out = l1.update(&huge, &acting(&s), q.mass * q.gravity, &[0.0; 3], DT).unwrap();
        assert!(out.reset && l1.resets() == 1 && out.u_ad == [0.0; 4], "{out:?}");
        l1.reset();
        assert_eq!(l1.resets(), 0);
        assert_eq!(l1.last(), &L1Output::default());
    }

    #[test]
    fn bad_input_and_settings_are_refused_by_name() {
        let s = hover();
        let mut l1 = L1Augmentation::default();
        let mut bad = s;
        bad.omega.z = f64::NAN;
        assert!(l1.update(&bad, &acting(&s), 10.0, &[0.0; 3], DT).unwrap_err().to_string().contains("l1 measurement"));
        assert!(l1.update(&s, &[0.0, f64::NAN, 0.0, 0.0], 10.0, &[0.0; 3], DT).unwrap_err().to_string().contains("l1 rotor telemetry"));
        assert!(l1.update(&s, &acting(&s), f64::INFINITY, &[0.0; 3], DT).unwrap_err().to_string().contains("l1 baseline"));
        assert!(matches!(l1.update(&s, &acting(&s), 10.0, &[0.0; 3], 0.0), Err(ControlError::InvalidParameter { name: "dt", .. })));
        L1Config::default().validate().unwrap();
        for (cfg, name) in [
            (L1Config { a_s_v: 0.0, ..L1Config::default() }, "l1.a_s_v"),
            (L1Config { a_s_omega: 2.0, ..L1Config::default() }, "l1.a_s_omega"),
            (L1Config { cutoff_thrust_radps: 0.0, ..L1Config::default() }, "l1.cutoff_thrust_radps"),
            (L1Config { cutoff_moment_radps: f64::NAN, ..L1Config::default() }, "l1.cutoff_moment_radps"),
        ] {
            let e = cfg.validate().unwrap_err();
            assert!(matches!(e, ControlError::InvalidParameter { name: n, .. } if n == name), "{e}");
        }
    }
}
