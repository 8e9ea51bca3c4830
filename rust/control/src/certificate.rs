//! Gain-box certificate for the loop that flies: phase and gain margins of every PID channel,
//! over the +-25 % family of control effectiveness, at every vertex of the certified alpha box.
//!
//! # The model it covers
//!
//! One channel of the lower layer (roll, pitch, yaw or the altitude channel), linearised about
//! hover, **sampled exactly** at the inner rate `T_s = 1 / inner_hz`:
//!
//! ```text
//! motor lag        m' = (u - m) / tau_m            (rotor speed lag; small-signal force lag)
//! rigid body       w' = c m                        (w: body rate, or vertical velocity)
//!                  y' = w                          (y: Euler angle, or altitude)
//! zero-order hold  u held over [t_k, t_k + T_s], applied `delay_steps` samples late
//! PID (as coded)   I_k = I_{k-1} + e_k T_s,  e = -y
//!                  D_k = D_{k-1} + beta (-w_k - D_{k-1}),  beta = 1 - exp(-T_s / T_f)
//! SMDOB (linear)   delta_k = (w_k - w_{k-1}) / T_s - (m_{k-1} + m_k) / 2
//!                  s_k = rho s_{k-1} + (1 - rho) delta_k / a1,  a1 = Lambda + K / Phi,  rho = exp(-a1 T_s)
//!                  v_k = delta_k - (s_k - s_{k-1}) / T_s
//!                  d_k = d_{k-1} + gamma (v_k - d_{k-1}),  gamma = 1 - exp(-wc T_s)
//! feedforward      f_k = f_{k-1} + gamma_ff (d_k - f_{k-1}),  gamma_ff = 1 - exp(-T_s / T_ff)
//! law              u_k = Kp e_k + Ki I_k + Kd D_k - Kff f_k
//! ```
//!
//! `u` and `m` are in the PID's natural unit (acceleration: the PID scales it by the *nominal*
//! inertia or mass, the mixer by the nominal `k_f`, `k_m`), so the plant's true effectiveness
//! enters as the single factor `c`:
//! `c = (k_f / k_f0) / (J / J0)` for roll and pitch, `(k_m / k_m0) / (Izz / Izz0)` for yaw,
//! `(k_f / k_f0) / (m / m0)` for the altitude channel. With every parameter in `1 +- r`
//! (`r = 0.25`), `c` spans `[(1 - r) / (1 + r), (1 + r) / (1 - r)] = [0.6, 1.667]`.
//!
//! The altitude channel's observer models the thrust as the acting one over the hover-thrust
//! estimate `eta` (`hover.rs`), so its `delta ~ (c - 1 / eta) m`: that channel is checked at
//! `1 / eta = 1` (the estimate's start) and `1 / eta = c` (converged) for every `c`. This
//! assumes the estimate lies between its start and the truth; an estimate pushed past the
//! truth (a sustained vertical gust read as a mass change) is not covered.
//!
//! The observer's estimate reads part of the controller's own effect as disturbance,
//! `delta ~ (c - 1) m`, so its feedforward closes a second loop whose sign depends on `c`:
//! the open loop broken at the plant input is affine in `c`, not a pure gain, and the
//! certificate therefore grids `c` rather than reading a gain margin off the nominal loop.
//!
//! # The test
//!
//! Broken at the plant input (where `c` acts), the loop transfer is a scalar rational function
//! `L_c(z)` evaluated in closed form on the unit circle (plant: exact ZOH discretisation;
//! filters: their exact difference equations). For one set of gains and one `c`:
//!
//! 1. **stability**: the spectral radius of the closed loop's state matrix (plant, motor,
//!    integral, derivative filter, observer, feedforward filter and delay line: 10 + `delay_steps`
//!    states) is below 1. This is exact for the sampled linear model.
//! 2. **phase margin**: at every crossing of `|L_c| = 1` (log-spaced sweep of 600 frequencies
//!    from 0.01 rad/s to Nyquist, crossing located by log-linear interpolation), the distance of
//!    `arg L_c` to -180 deg.
//! 3. **gain margin**: at every crossing of the negative real axis (`x = L_c < 0`), the factor
//!    by which the loop gain may rise (`1 / |x|`, for `|x| < 1`) or fall (`|x|`, for `|x| > 1`)
//!    before that crossing reaches -1. The loop is conditionally stable (the integral and the
//!    double integrator give -270 deg at low frequency), so both directions count.
//!
//! A gain set passes at `c` when it is stable with `PM >= phase_margin_deg` and both gain
//! margins `>= gain_margin_db`; it passes the family when it passes at every point of a
//! geometric grid of `effectiveness_points` values of `c` spanning the family (end points and
//! `c = 1` included). The test is exact at the grid points for the sampled linear model and
//! sampled between them (the loop is affine in `c`, so the margins vary smoothly; the default
//! 13-point grid steps `c` by 8.9 %).
//!
//! # The certified box
//!
//! The regulator's action `alpha` scales the gains (Eqs. 13-15). A channel's box is the product
//! of three intervals `[lo, hi]` (Kp, Ki, Kd factors) containing 0. [`certify`] starts from the
//! paper's box `[-1, 1]^3` and, while some vertex fails the family, moves the one bound whose
//! step of 0.05 towards 0 most improves the worst vertex's normalised slack. The result is the
//! certified box: every one of its 8 vertices and its centre (`alpha = 0`) passes the family.
//! A box that holds its vertices need not hold every interior point (margins are not convex
//! in the gains); the vertices are what the issue asks for and what is checked. Base gains whose
//! centre fails are refused ([`ControlError::GainMargin`]).
//!
//! # What it leaves out
//!
//! Actuator saturation (the rotor speed limits, the PID's output clamp and the observer's
//! `d_max`), the sliding-mode observer outside its boundary layer (there its injection gain is
//! lower: the feedforward loop is weaker than modelled), the coupling between channels
//! (gyroscopic and Euler-rate terms vanish at hover), the MPC above the channel (it changes the
//! reference at 20 Hz; it is not inside this loop), time variation of `alpha` (a certificate
//! for frozen gains; the regulator holds `alpha` for a 50 ms outer period), and the slow
//! adaptation loop of the hover-thrust estimate (its `eta` is frozen here; it moves every 50 ms).
//! The sweep stops at 0.999 of Nyquist and starts at 0.01 rad/s: a crossing outside that band
//! (none for these plants) is not seen. The box search runs on the first non-zero `alpha` of a
//! loop (then cached per process), so that step takes up to seconds for a new configuration.
use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Mutex, OnceLock};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::pid::{PidConfig, PidGains, CHANNEL_NAMES, KD_SPAN, KI_SPAN, KP_SPAN};
use crate::smdob::AttitudeObserverConfig;

/// Number of frequencies of the sweep.
pub const FREQUENCIES: usize = 600;
/// Lowest frequency of the sweep, rad/s.
pub const W_MIN: f64 = 0.01;
/// Step of the box search, in units of `alpha`.
pub const BOX_STEP: f64 = 0.05;

/// What the certificate requires and over which family (serialised in the flight config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CertificateConfig {
    /// required phase margin at every vertex and every `c`, deg
    pub phase_margin_deg: f64,
    /// required gain margin (rise and fall) at every vertex and every `c`, dB
    pub gain_margin_db: f64,
    /// half-width `r` of every parameter's range `1 +- r` (mass, inertia, `k_f`, `k_m`)
    pub parameter_range: f64,
    /// points of the geometric grid over the effectiveness family (odd: includes `c = 1`)
    pub effectiveness_points: usize,
    /// motor time constant of the certified loop, s (the nominal vehicle's `motor_tau`)
    pub motor_tau_s: f64,
    /// inner-loop samples between a measurement and the command it produces acting (0 here:
    /// the loop reads the measurement and holds the command over the same inner step)
    pub delay_steps: usize,
}

impl Default for CertificateConfig {
    fn default() -> Self {
        Self {
            phase_margin_deg: 30.0,
            gain_margin_db: 6.0,
            parameter_range: 0.25,
            effectiveness_points: 13,
            motor_tau_s: 0.025,
            delay_steps: 0,
        }
    }
}

impl CertificateConfig {
    /// Check every field; the error names it.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a bad value.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |name: &'static str, value: f64, reason: &str| ControlError::InvalidParameter { name, value, reason: reason.into() };
        if !(self.phase_margin_deg.is_finite() && (0.0..90.0).contains(&self.phase_margin_deg)) {
            return Err(bad("certificate.phase_margin_deg", self.phase_margin_deg, "must be in [0, 90)"));
        }
        if !(self.gain_margin_db.is_finite() && (0.0..=40.0).contains(&self.gain_margin_db)) {
            return Err(bad("certificate.gain_margin_db", self.gain_margin_db, "must be in [0, 40]"));
        }
        if !(self.parameter_range.is_finite() && (0.0..0.9).contains(&self.parameter_range)) {
            return Err(bad("certificate.parameter_range", self.parameter_range, "must be in [0, 0.9)"));
        }
        if !(1..=101).contains(&self.effectiveness_points) || self.effectiveness_points.is_multiple_of(2) {
            return Err(bad("certificate.effectiveness_points", self.effectiveness_points as f64, "must be odd, in 1..=101"));
        }
        if !(self.motor_tau_s.is_finite() && (0.0..=1.0).contains(&self.motor_tau_s)) {
            return Err(bad("certificate.motor_tau_s", self.motor_tau_s, "must be in [0, 1] s"));
        }
        if self.delay_steps > 20 {
            return Err(bad("certificate.delay_steps", self.delay_steps as f64, "must be at most 20"));
        }
        Ok(())
    }

    /// The effectiveness family `[c_min, c_max]`.
    #[must_use]
    pub fn effectiveness_range(&self) -> (f64, f64) {
        let r = self.parameter_range;
        ((1.0 - r) / (1.0 + r), (1.0 + r) / (1.0 - r))
    }

    /// The grid of `c` values checked (geometric, end points and 1 included).
    #[must_use]
    pub fn effectiveness_grid(&self) -> Vec<f64> {
        let (lo, hi) = self.effectiveness_range();
        let n = self.effectiveness_points;
        if n == 1 || hi <= lo {
            return vec![1.0];
        }
        (0..n).map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64)).collect()
    }
}

/// The sampled linear model of one channel (module docs), without its gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChannelModel {
    /// sample time `T_s`, s
    pub dt: f64,
    /// motor time constant `tau_m`, s (0: no lag)
    pub motor_tau: f64,
    /// derivative filter time constant `T_f`, s (0: none)
    pub derivative_tau: f64,
    /// feedforward gain `Kff` (0: no observer feedforward)
    pub kff: f64,
    /// feedforward filter time constant `T_ff`, s (0: none)
    pub feedforward_tau: f64,
    /// observer's linear injection slope `a1 = Lambda + K / Phi`, 1/s
    pub observer_a1: f64,
    /// observer's estimate filter `wc`, rad/s
    pub observer_wc: f64,
    /// samples of delay between measurement and actuation
    pub delay_steps: usize,
    /// whether the observer's model of the input's effect (`b` in `delta = w' - b m`) follows
    /// an online estimate of the effectiveness: the altitude channel's observer divides the
    /// thrust by the hover-thrust estimate `eta`, so `b = 1 / eta`. Then every `c` is checked at
    /// `b = 1` (estimate at its start) and `b = c` (converged); `false`: `b = 1` only
    pub observer_tracks_effectiveness: bool,
}

/// Margins of one gain set at one effectiveness `c`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// closed loop asymptotically stable
    pub stable: bool,
    /// smallest phase margin over the gain crossovers, deg (180 with no crossover)
    pub phase_margin_deg: f64,
    /// factor, in dB, by which the loop gain may rise before instability (+inf: none)
    pub gain_margin_up_db: f64,
    /// factor, in dB, by which the loop gain may fall before instability (+inf: none)
    pub gain_margin_down_db: f64,
    /// the crossover frequency of the smallest phase margin, rad/s (0: none)
    pub crossover_radps: f64,
    /// the effectiveness `c` these margins are for
    pub effectiveness: f64,
}

impl Margins {
    /// The smaller of the two gain margins, dB.
    #[must_use]
    pub fn gain_margin_db(&self) -> f64 {
        self.gain_margin_up_db.min(self.gain_margin_down_db)
    }

    /// Normalised slack against `spec` (negative: fails; `-inf`: unstable).
    #[must_use]
    pub fn slack(&self, spec: &CertificateConfig) -> f64 {
        if !self.stable {
            return f64::NEG_INFINITY;
        }
        let pm = (self.phase_margin_deg - spec.phase_margin_deg) / spec.phase_margin_deg.max(1.0);
        let gm = (self.gain_margin_db() - spec.gain_margin_db) / spec.gain_margin_db.max(1.0);
        pm.min(gm)
    }

    /// Whether these margins meet `spec`.
    #[must_use]
    pub fn passes(&self, spec: &CertificateConfig) -> bool {
        self.stable && self.phase_margin_deg >= spec.phase_margin_deg && self.gain_margin_db() >= spec.gain_margin_db
    }
}

#[derive(Clone, Copy)]
struct Cx {
    re: f64,
    im: f64,
}

impl Cx {
    const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn r(re: f64) -> Self {
        Self { re, im: 0.0 }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    fn scale(self, k: f64) -> Self {
        Self::new(self.re * k, self.im * k)
    }
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    fn arg(self) -> f64 {
        self.im.atan2(self.re)
    }
}

/// Exact ZOH discretisation of `m' = (u - m) / tau`, `w' = c m`, `y' = w` over `dt`:
/// `[m, w, y]_{k+1} = Ad [m, w, y]_k + Bd u_k`.
fn plant_zoh(dt: f64, tau: f64, c: f64) -> ([[f64; 3]; 3], [f64; 3]) {
    if tau <= 0.0 {
        // the force follows the command at once: m_k = u_{k-1} (a one-sample state)
        return ([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, dt, 1.0]], [1.0, c * dt, c * dt * dt / 2.0]);
    }
    let a = 1.0 / tau;
    let e = (-a * dt).exp();
    let q1 = -(-a * dt).exp_m1() / a; // (1 - e) / a
    let q2 = dt / a - q1 / a; // T/a - (1 - e)/a^2
    (
        [[e, 0.0, 0.0], [c * q1, 1.0, 0.0], [c * q2, dt, 1.0]],
        [1.0 - e, c * (dt - q1), c * (dt * dt / 2.0 - q2)],
    )
}

/// `1 - exp(-dt / tau)` (1 for `tau = 0`: no filter).
fn lag_gain(dt: f64, tau: f64) -> f64 {
    if tau <= 0.0 {
        1.0
    } else {
        -(-dt / tau).exp_m1()
    }
}

impl ChannelModel {
    /// The model of PID channel `i` (0 roll, 1 pitch, 2 yaw, 3 thrust) of a configuration.
    #[must_use]
    pub fn for_channel(input: &CertificateInput<'_>, i: usize) -> Self {
        let (pid, observer, cert) = (input.pid, input.observer, input.certificate);
        let observer_tracks_effectiveness = i == 3 && input.hover_estimate;
        Self {
            dt: 1.0 / f64::from(input.inner_hz),
            motor_tau: cert.motor_tau_s,
            derivative_tau: pid.derivative_tau[i],
            kff: pid.kff[i] * input.feedforward_scale,
            feedforward_tau: pid.feedforward_tau[i],
            observer_a1: observer.lambda[i] + observer.k[i] / observer.phi,
            observer_wc: observer.wc,
            delay_steps: cert.delay_steps,
            observer_tracks_effectiveness,
        }
    }

    /// The loop transfer `L_c(z)` broken at the plant input, at `z = exp(j w dt)`.
    fn loop_at(&self, g: (f64, f64, f64), b: f64, w: f64, pd: &([[f64; 3]; 3], [f64; 3])) -> Cx {
        let (kp, ki, kd) = g;
        let t = self.dt;
        let (ad, bd) = pd;
        let z = Cx::new((w * t).cos(), (w * t).sin());
        let zi = Cx::new((w * t).cos(), -(w * t).sin());
        let one = Cx::r(1.0);
        // (zI - Ad) X = Bd, Ad lower triangular with this structure
        let pm = Cx::r(bd[0]).div(z.sub(Cx::r(ad[0][0])));
        let pw = Cx::r(ad[1][0]).mul(pm).add(Cx::r(bd[1])).div(z.sub(one));
        let py = Cx::r(ad[2][0]).mul(pm).add(Cx::r(ad[2][1]).mul(pw)).add(Cx::r(bd[2])).div(z.sub(one));
        let e = py.scale(-1.0);
        let integral = e.scale(t).div(one.sub(zi));
        let beta = lag_gain(t, self.derivative_tau);
        let d = pw.scale(-beta).div(one.sub(zi.scale(1.0 - beta)));
        let mut u = e.scale(kp).add(integral.scale(ki)).add(d.scale(kd));
        if self.kff != 0.0 {
            let delta = one.sub(zi).scale(1.0 / t).mul(pw).sub(one.add(zi).scale(0.5 * b).mul(pm));
            let rho = (-self.observer_a1 * t).exp();
            let s = delta.scale((1.0 - rho) / self.observer_a1).div(one.sub(zi.scale(rho)));
            let v = delta.sub(one.sub(zi).scale(1.0 / t).mul(s));
            let gamma = -(-self.observer_wc * t).exp_m1();
            let dh = v.scale(gamma).div(one.sub(zi.scale(1.0 - gamma)));
            let gf = lag_gain(t, self.feedforward_tau);
            let ff = dh.scale(gf).div(one.sub(zi.scale(1.0 - gf)));
            u = u.sub(ff.scale(self.kff));
        }
        let mut l = u.scale(-1.0);
        for _ in 0..self.delay_steps {
            l = l.mul(zi);
        }
        l
    }

    /// The closed loop's state matrix (module docs), for the exact stability test.
    fn closed_loop(&self, g: (f64, f64, f64), b: f64, pd: &([[f64; 3]; 3], [f64; 3])) -> DMatrix<f64> {
        let (kp, ki, kd) = g;
        let t = self.dt;
        let (ad, bd) = pd;
        // X = [m, w, y, w_prev, m_prev, s_prev, d_prev, I_prev, D_prev, f_prev, u_{k-1}, .., u_{k-delay}]
        let n = 10 + self.delay_steps;
        let basis = |i: usize| {
            let mut v = vec![0.0; n];
            v[i] = 1.0;
            v
        };
        let lin = |terms: &[(f64, &Vec<f64>)]| {
            let mut v = vec![0.0; n];
            for (k, x) in terms {
                for (a, b) in v.iter_mut().zip(x.iter()) {
                    *a += k * b;
                }
            }
            v
        };
        let (m, w, y, wp, mp, sp, dp, ip, dd, fp) =
            (basis(0), basis(1), basis(2), basis(3), basis(4), basis(5), basis(6), basis(7), basis(8), basis(9));
        let a1 = self.observer_a1;
        let rho = (-a1 * t).exp();
        let gamma = -(-self.observer_wc * t).exp_m1();
        let beta = lag_gain(t, self.derivative_tau);
        let gf = lag_gain(t, self.feedforward_tau);
        let delta = lin(&[(1.0 / t, &w), (-1.0 / t, &wp), (-0.5 * b, &mp), (-0.5 * b, &m)]);
        let s = lin(&[(rho, &sp), ((1.0 - rho) / a1, &delta)]);
        let v = lin(&[(1.0, &delta), (-1.0 / t, &s), (1.0 / t, &sp)]);
        let dh = lin(&[(1.0 - gamma, &dp), (gamma, &v)]);
        let ff = lin(&[(1.0 - gf, &fp), (gf, &dh)]);
        // with Ki = 0 the integral does not feed back: its state (eigenvalue 1, neither
        // reachable from nor seen by the loop) is dropped, so a PD channel is judged on its loop
        let i_new = if ki == 0.0 { vec![0.0; n] } else { lin(&[(1.0, &ip), (-t, &y)]) };
        let d_new = lin(&[(1.0 - beta, &dd), (-beta, &w)]);
        let u = lin(&[(-kp, &y), (ki, &i_new), (kd, &d_new), (-self.kff, &ff)]);
        let applied = if self.delay_steps == 0 { u.clone() } else { basis(10 + self.delay_steps - 1) };
        let mut a = DMatrix::<f64>::zeros(n, n);
        for r in 0..3 {
            for col in 0..n {
                let plant = if col < 3 { ad[r][col] } else { 0.0 };
                a[(r, col)] = plant + bd[r] * applied[col];
            }
        }
        let rows: [&Vec<f64>; 7] = [&w, &m, &s, &dh, &i_new, &d_new, &ff];
        for (k, row) in rows.iter().enumerate() {
            for col in 0..n {
                a[(3 + k, col)] = row[col];
            }
        }
        for k in 0..self.delay_steps {
            let src = if k == 0 { &u } else { &basis(10 + k - 1) };
            for col in 0..n {
                a[(10 + k, col)] = src[col];
            }
        }
        a
    }

    /// Margins of gains `(Kp, Ki, Kd)` at effectiveness `c` with the observer's model `b = 1`.
    #[must_use]
    pub fn margins(&self, kp: f64, ki: f64, kd: f64, c: f64) -> Margins {
        self.margins_with(kp, ki, kd, c, 1.0)
    }

    /// Margins of gains `(Kp, Ki, Kd)` at effectiveness `c` and observer model `b` (module docs).
    #[must_use]
    pub fn margins_with(&self, kp: f64, ki: f64, kd: f64, c: f64, b: f64) -> Margins {
        let g = (kp, ki, kd);
        let pd = plant_zoh(self.dt, self.motor_tau, c);
        let a = self.closed_loop(g, b, &pd);
        // bounded Schur iterations: a decomposition that does not converge is "not stable"
        // (never a hang inside a control step)
        let radius = nalgebra::linalg::Schur::try_new(a, f64::EPSILON, 10_000)
            .map_or(f64::INFINITY, |schur| schur.complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max));
        let stable = radius.is_finite() && radius < 1.0 - 1e-9;
        let nyquist = std::f64::consts::PI / self.dt;
        let w_max = 0.999 * nyquist;
        let ratio = (w_max / W_MIN).ln() / (FREQUENCIES - 1) as f64;
        let mut pm = 180.0_f64;
        let mut wc_at = 0.0;
        let mut up = f64::INFINITY;
        let mut down = f64::INFINITY;
        let mut prev: Option<(f64, Cx)> = None;
        for k in 0..FREQUENCIES {
            let w = W_MIN * (ratio * k as f64).exp();
            let l = self.loop_at(g, b, w, &pd);
            if let Some((w0, l0)) = prev {
                let (m0, m1) = (l0.abs().ln(), l.abs().ln());
                if m0 * m1 <= 0.0 && m0 != m1 {
                    // |L| = 1 between the two: interpolate the phase (unwrapped across the step)
                    let f = m0 / (m0 - m1);
                    let p0 = l0.arg();
                    let mut dp = l.arg() - p0;
                    if dp > std::f64::consts::PI {
                        dp -= 2.0 * std::f64::consts::PI;
                    } else if dp < -std::f64::consts::PI {
                        dp += 2.0 * std::f64::consts::PI;
                    }
                    let p = p0 + f * dp;
                    let dist = 180.0 - crate::pid::wrap_angle(p).abs().to_degrees();
                    if dist < pm {
                        pm = dist;
                        wc_at = w0 + f * (w - w0);
                    }
                }
                if l0.im * l.im <= 0.0 && (l0.im != l.im) {
                    let f = l0.im / (l0.im - l.im);
                    let x = l0.re + f * (l.re - l0.re);
                    if x < 0.0 {
                        let mag = -x;
                        if mag < 1.0 {
                            up = up.min(-20.0 * mag.log10());
                        } else {
                            down = down.min(20.0 * mag.log10());
                        }
                    }
                }
            }
            prev = Some((w, l));
        }
        Margins { stable, phase_margin_deg: pm, gain_margin_up_db: up, gain_margin_down_db: down, crossover_radps: wc_at, effectiveness: c }
    }

    /// The worst margins of gains over the effectiveness grid: the point of least slack.
    #[must_use]
    pub fn family_margins(&self, kp: f64, ki: f64, kd: f64, spec: &CertificateConfig) -> Margins {
        let mut worst: Option<Margins> = None;
        for c in spec.effectiveness_grid() {
            let both = [1.0, c];
            let gains = if self.observer_tracks_effectiveness && self.kff != 0.0 { &both[..] } else { &both[..1] };
            for &b in gains {
                let m = self.margins_with(kp, ki, kd, c, b);
                if worst.is_none_or(|w| m.slack(spec) < w.slack(spec)) {
                    worst = Some(m);
                }
            }
        }
        worst.unwrap_or_else(|| self.margins(kp, ki, kd, 1.0))
    }
}

/// The certified box of one channel and its worst vertex.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChannelCertificate {
    /// `[lo, hi]` of the Kp, Ki and Kd factors `alpha` (each within `[-1, 1]`, containing 0)
    pub alpha_bounds: [[f64; 2]; 3],
    /// margins of the base gains (`alpha = 0`), worst over the family
    pub base: Margins,
    /// margins of the worst vertex of the certified box, worst over the family
    pub worst_vertex: Margins,
    /// that vertex's `(Kp, Ki, Kd)` factors `alpha`
    pub worst_alpha: [f64; 3],
    /// the worst vertex of the paper's full box `[-1, 1]^3`, worst over the family
    pub paper_box_worst: Margins,
}

/// The certificate of a configuration: one box per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainCertificate {
    /// the requirement and family it was made for
    pub config: CertificateConfig,
    /// roll, pitch, yaw, thrust
    pub channels: [ChannelCertificate; 4],
}

impl GainCertificate {
    /// Lower bounds of `alpha` (Kp factors 0..4, Ki 4..8, Kd 8..12).
    #[must_use]
    pub fn alpha_lo(&self) -> [f64; 12] {
        std::array::from_fn(|j| self.channels[j % 4].alpha_bounds[j / 4][0])
    }

    /// Upper bounds of `alpha`.
    #[must_use]
    pub fn alpha_hi(&self) -> [f64; 12] {
        std::array::from_fn(|j| self.channels[j % 4].alpha_bounds[j / 4][1])
    }

    /// Project `alpha` (already finite and within `[-1, 1]`) into the certified box.
    #[must_use]
    pub fn project(&self, alpha: &[f64; 12]) -> [f64; 12] {
        std::array::from_fn(|j| {
            let [lo, hi] = self.channels[j % 4].alpha_bounds[j / 4];
            alpha[j].clamp(lo, hi)
        })
    }
}

/// `(Kp, Ki, Kd)` of one channel at factors `a` (Eqs. 13-15).
fn scaled(base: (f64, f64, f64), a: [f64; 3]) -> (f64, f64, f64) {
    (base.0 * (1.0 + KP_SPAN * a[0]), base.1 * (1.0 + KI_SPAN * a[1]), base.2 * (1.0 + KD_SPAN * a[2]))
}

fn vertex_gains(base: (f64, f64, f64), b: &[[f64; 2]; 3], v: usize) -> ((f64, f64, f64), [f64; 3]) {
    let a = [b[0][v & 1], b[1][(v >> 1) & 1], b[2][(v >> 2) & 1]];
    (scaled(base, a), a)
}

type VertexCache = HashMap<[u64; 3], Margins>;

fn worst_vertex(model: &ChannelModel, base: (f64, f64, f64), b: &[[f64; 2]; 3], spec: &CertificateConfig, cache: &mut VertexCache) -> (Margins, [f64; 3]) {
    let mut worst: Option<(Margins, [f64; 3])> = None;
    for v in 0..8 {
        let (g, a) = vertex_gains(base, b, v);
        let key = a.map(f64::to_bits);
        let m = *cache.entry(key).or_insert_with(|| model.family_margins(g.0, g.1, g.2, spec));
        if worst.is_none_or(|w| m.slack(spec) < w.0.slack(spec)) {
            worst = Some((m, a));
        }
    }
    worst.unwrap_or_else(|| (model.family_margins(base.0, base.1, base.2, spec), [0.0; 3]))
}

/// Certify one channel: its base gains over the family, then the largest box found by the
/// greedy shrink of the module docs.
///
/// # Errors
/// [`ControlError::GainMargin`] if the base gains fail the family.
pub fn certify_channel(model: &ChannelModel, base: (f64, f64, f64), spec: &CertificateConfig, channel: usize) -> Result<ChannelCertificate, ControlError> {
    let base_m = model.family_margins(base.0, base.1, base.2, spec);
    if !base_m.passes(spec) {
        return Err(base_failure(&base_m, spec, channel));
    }
    let full = [[-1.0, 1.0]; 3];
    let mut cache = VertexCache::new();
    let (paper_worst, _) = worst_vertex(model, base, &full, spec, &mut cache);
    let mut b = full;
    let (mut worst, mut worst_a) = (paper_worst, [0.0; 3]);
    if paper_worst.passes(spec) {
        let (m, a) = worst_vertex(model, base, &b, spec, &mut cache);
        worst = m;
        worst_a = a;
    } else {
        loop {
            let mut best: Option<([[f64; 2]; 3], Margins, [f64; 3])> = None;
            for p in 0..3 {
                for side in 0..2 {
                    let cur = b[p][side];
                    if cur == 0.0 {
                        continue;
                    }
                    let mut cand = b;
                    cand[p][side] = if side == 0 { (cur + BOX_STEP).min(0.0) } else { (cur - BOX_STEP).max(0.0) };
                    let (m, a) = worst_vertex(model, base, &cand, spec, &mut cache);
                    if best.as_ref().is_none_or(|(_, bm, _)| m.slack(spec) > bm.slack(spec)) {
                        best = Some((cand, m, a));
                    }
                }
            }
            let Some((cand, m, a)) = best else { break };
            b = cand;
            worst = m;
            worst_a = a;
            if m.passes(spec) {
                break;
            }
        }
        // every bound at 0 is the base gains, which pass
        if !worst.passes(spec) {
            b = [[0.0, 0.0]; 3];
            worst = base_m;
            worst_a = [0.0; 3];
        }
    }
    for bound in b.iter_mut().flatten() {
        // the search walks in steps of 0.05: keep the printed bounds exact
        *bound = (*bound / BOX_STEP).round() * BOX_STEP;
    }
    Ok(ChannelCertificate { alpha_bounds: b, base: base_m, worst_vertex: worst, worst_alpha: worst_a, paper_box_worst: paper_worst })
}

/// The inputs a certificate depends on (the cache's key is their bit pattern).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CertificateInput<'a> {
    /// PID configuration (base gains, filters, feedforward)
    pub pid: &'a PidConfig,
    /// the attitude observer (its linear regime)
    pub observer: &'a AttitudeObserverConfig,
    /// factor on the feedforward gains `Kff` (0: no observer feedforward; the loop's
    /// `observer_scale` for controllers with the SMDOB)
    pub feedforward_scale: f64,
    /// whether the altitude channel's observer uses the hover-thrust estimate
    pub hover_estimate: bool,
    /// inner-loop rate, Hz
    pub inner_hz: u32,
    /// requirement and family
    pub certificate: &'a CertificateConfig,
}

impl CertificateInput<'_> {
    fn key(&self) -> Vec<u64> {
        let p = self.pid;
        let o = self.observer;
        let c = self.certificate;
        let mut k: Vec<u64> = Vec::with_capacity(64);
        for arr in [&p.base.kp, &p.base.ki, &p.base.kd, &p.kff, &p.derivative_tau, &p.feedforward_tau, &o.lambda, &o.k] {
            k.extend(arr.iter().map(|x| x.to_bits()));
        }
        k.extend([o.phi, o.wc, c.phase_margin_deg, c.gain_margin_db, c.parameter_range, c.motor_tau_s, self.feedforward_scale].map(f64::to_bits));
        k.extend([u64::from(self.hover_estimate), u64::from(self.inner_hz), c.effectiveness_points as u64, c.delay_steps as u64]);
        k
    }
}

/// Check only the base gains (`alpha = 0`) of every channel over the family: the condition
/// for a loop that never adapts its gains, and cheap (no box search). Cached.
///
/// # Errors
/// [`ControlError::GainMargin`] naming the first channel whose base gains fail, or a bad
/// [`CertificateConfig`].
pub fn check_base(input: &CertificateInput<'_>) -> Result<(), ControlError> {
    static CACHE: OnceLock<Mutex<HashSet<Vec<u64>>>> = OnceLock::new();
    input.certificate.validate()?;
    input.pid.base.validate()?;
    let key = input.key();
    let cache = CACHE.get_or_init(|| Mutex::new(HashSet::new()));
    if cache.lock().map_err(|_| ControlError::CertificateCache)?.contains(&key) {
        return Ok(());
    }
    for i in 0..4 {
        let model = ChannelModel::for_channel(input, i);
        let g = input.pid.base;
        let m = model.family_margins(g.kp[i], g.ki[i], g.kd[i], input.certificate);
        if !m.passes(input.certificate) {
            return Err(base_failure(&m, input.certificate, i));
        }
    }
    let mut guard = cache.lock().map_err(|_| ControlError::CertificateCache)?;
    if guard.len() > 65536 {
        guard.clear();
    }
    guard.insert(key);
    Ok(())
}

fn base_failure(m: &Margins, spec: &CertificateConfig, channel: usize) -> ControlError {
    ControlError::GainMargin {
        channel: CHANNEL_NAMES[channel],
        stable: m.stable,
        phase_margin_deg: m.phase_margin_deg,
        gain_margin_db: m.gain_margin_db(),
        effectiveness: m.effectiveness,
        required_phase_deg: spec.phase_margin_deg,
        required_gain_db: spec.gain_margin_db,
    }
}

/// Certify every channel of a configuration (cached: a configuration is certified once per
/// process, whatever the number of loops built on it).
///
/// # Errors
/// [`ControlError::GainMargin`] naming the first channel whose base gains fail, or a bad
/// [`CertificateConfig`].
pub fn certify(input: &CertificateInput<'_>) -> Result<Arc<GainCertificate>, ControlError> {
    static CACHE: OnceLock<Mutex<HashMap<Vec<u64>, Arc<GainCertificate>>>> = OnceLock::new();
    input.certificate.validate()?;
    input.pid.base.validate()?;
    let key = input.key();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(c) = cache.lock().map_err(|_| ControlError::CertificateCache)?.get(&key) {
        return Ok(Arc::clone(c));
    }
    let certify_one = |i: usize| {
        let model = ChannelModel::for_channel(input, i);
        let g = input.pid.base;
        certify_channel(&model, (g.kp[i], g.ki[i], g.kd[i]), input.certificate, i)
    };
    let channels = [certify_one(0)?, certify_one(1)?, certify_one(2)?, certify_one(3)?];
    let cert = Arc::new(GainCertificate { config: *input.certificate, channels });
    let mut guard = cache.lock().map_err(|_| ControlError::CertificateCache)?;
    if guard.len() > 4096 {
        guard.clear();
    }
    guard.insert(key, Arc::clone(&cert));
    Ok(cert)
}

/// The effective gains of channel `i` at factors `alpha` (Kp, Ki, Kd), for reports.
#[must_use]
pub fn channel_gains(base: &PidGains, i: usize, a: [f64; 3]) -> (f64, f64, f64) {
    scaled((base.kp[i], base.ki[i], base.kd[i]), a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(kff: f64) -> ChannelModel {
        ChannelModel {
            dt: 0.002,
            motor_tau: 0.025,
            derivative_tau: 0.005,
            kff,
            feedforward_tau: 0.0,
            observer_a1: 4.2 + 1.5 / 0.05,
            observer_wc: 15.0,
            delay_steps: 0,
            observer_tracks_effectiveness: false,
        }
    }

    /// The scalar loop transfer equals `-C (zI - A)^-1 B` of the state-space model.
    #[test]
    fn scalar_loop_matches_state_space() {
        for &(kff, delay) in &[(0.0, 0usize), (0.9, 0), (0.9, 2)] {
            let mut m = model(kff);
            m.delay_steps = delay;
            m.feedforward_tau = 0.2;
            let g = (150.0, 200.0, 18.0);
            let c = 0.7;
            let pd = plant_zoh(m.dt, m.motor_tau, c);
            let a = m.closed_loop(g, 1.0, &pd);
            // open loop: A_ol = A_cl - B C, with B the plant's input column and C the law's row
            let n = a.nrows();
            let mut b = DMatrix::<f64>::zeros(n, 1);
            let input_row = if delay == 0 { 0 } else { 10 };
            // recover the law's row: with delay the first buffer row is u; without, A = A_ol + Bd u
            let (ad, bd) = pd;
            let mut u_row = vec![0.0; n];
            if delay == 0 {
                for col in 0..n {
                    let plant = if col < 3 { ad[0][col] } else { 0.0 };
                    u_row[col] = (a[(0, col)] - plant) / bd[0];
                }
                for r in 0..3 {
                    b[(r, 0)] = bd[r];
                }
            } else {
                for col in 0..n {
                    u_row[col] = a[(input_row, col)];
                }
                b[(input_row, 0)] = 1.0;
            }
            let mut a_ol = a.clone();
            for r in 0..n {
                for col in 0..n {
                    a_ol[(r, col)] -= b[(r, 0)] * u_row[col];
                }
            }
            for &w in &[0.3, 3.0, 30.0, 300.0] {
                let zr = (w * m.dt).cos();
                let zim = (w * m.dt).sin();
                // solve (zI - A_ol) x = b in complex arithmetic via the real 2n system
                let mut big = DMatrix::<f64>::zeros(2 * n, 2 * n);
                for r in 0..n {
                    for col in 0..n {
                        let v = -a_ol[(r, col)] + if r == col { zr } else { 0.0 };
                        big[(r, col)] = v;
                        big[(n + r, n + col)] = v;
                    }
                    big[(r, n + r)] = -zim;
                    big[(n + r, r)] = zim;
                }
                let mut rhs = DMatrix::<f64>::zeros(2 * n, 1);
                for r in 0..n {
                    rhs[(r, 0)] = b[(r, 0)];
                }
                let x = big.lu().solve(&rhs).expect("regular");
                let (mut re, mut im) = (0.0, 0.0);
                for col in 0..n {
                    re -= u_row[col] * x[(col, 0)];
                    im -= u_row[col] * x[(n + col, 0)];
                }
                let l = m.loop_at(g, 1.0, w, &pd);
                assert!((l.re - re).abs() < 1e-6 * (1.0 + re.abs()) && (l.im - im).abs() < 1e-6 * (1.0 + im.abs()), "kff {kff} delay {delay} w {w}: scalar {} {} state space {re} {im}", l.re, l.im);
            }
        }
    }

    /// The figures of the robustness issue's analysis: hybrid-fixed's old tuned roll gains
    /// leave about 14-16 deg of phase margin, the old defaults about 30; the observer's
    /// feedforward at c = 0.6 takes the tuned gains to about 2 deg.
    #[test]
    fn reproduces_the_published_margins() {
        let m0 = model(0.0);
        let tuned = m0.margins(343.0, 468.0, 18.9, 1.0);
        assert!(tuned.stable && (13.0..17.0).contains(&tuned.phase_margin_deg), "{tuned:?}");
        let defaults = m0.margins(190.0, 400.0, 20.0, 1.0);
        assert!((29.0..33.0).contains(&defaults.phase_margin_deg), "{defaults:?}");
        let ff = model(0.9).margins(343.0, 468.0, 18.9, 0.6);
        assert!(ff.stable && ff.phase_margin_deg < 4.0, "{ff:?}");
    }

    /// A PD channel (`Ki = 0`, which the gains allow) is judged on its loop: the dropped
    /// integral state does not make it "unstable".
    #[test]
    fn a_pd_channel_is_certified_on_its_loop() {
        let m = model(0.0).margins(120.0, 0.0, 16.0, 1.0);
        assert!(m.stable && m.phase_margin_deg > 30.0, "{m:?}");
    }

    /// Raising the loop gain by the computed upper gain margin makes the loop unstable.
    #[test]
    fn gain_margin_is_where_stability_is_lost() {
        let m = model(0.0);
        let base = m.margins(190.0, 400.0, 20.0, 1.0);
        let k = 10f64.powf(base.gain_margin_up_db / 20.0);
        assert!(m.margins(190.0, 400.0, 20.0, 0.98 * k).stable);
        assert!(!m.margins(190.0, 400.0, 20.0, 1.02 * k).stable);
        let kd = 10f64.powf(-base.gain_margin_down_db / 20.0);
        assert!(m.margins(190.0, 400.0, 20.0, 1.02 * kd).stable);
        assert!(!m.margins(190.0, 400.0, 20.0, 0.98 * kd).stable);
    }
}
