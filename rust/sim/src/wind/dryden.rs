//! Dryden turbulence (MIL-F-8785C form filters) and Gauss-Markov torque noise, both
//! discretised exactly.
//!
//! With airspeed `V` and scale lengths `L_u, L_v, L_w`, correlation times `T_i = L_i / V`:
//!
//! ```text
//! H_u(s) = sigma_u sqrt(2 T_u / pi) / (1 + T_u s)
//! H_v(s) = sigma_v sqrt(T_v / pi) (1 + sqrt(3) T_v s) / (1 + T_v s)^2      (same for w)
//! ```
//!
//! driven by unit white noise; each has stationary variance `sigma_i^2`. Autocorrelations:
//! `R_u(tau) = sigma_u^2 exp(-tau/T_u)`, `R_v(tau) = sigma_v^2 (1 - tau/(2 T_v)) exp(-tau/T_v)`.
//!
//! **Exact discretisation.** `u` is a first-order Gauss-Markov process:
//! `u[k+1] = a u[k] + sigma_u sqrt(1 - a^2) n[k]`, `a = exp(-dt/T_u)`, `n ~ N(0,1)`.
//! `v` (and `w`) is realised as `x' = A x + B xi`, `y = c (x1 + sqrt(3) T x2)` with
//! `A = [[0, 1], [-1/T^2, -2/T]]`, `B = [0, 1]^T`, `c = sigma / T^(3/2)` (stationary covariance
//! `P = diag(T^3/4, T/4)`, so `Var y = sigma^2`). The transition is
//! `A_d = exp(A dt) = exp(-dt/T) [[1 + dt/T, dt], [-dt/T^2, 1 - dt/T]]` and the discrete noise
//! covariance `Q_d = int_0^dt e^{As} B B^T e^{A^T s} ds` is evaluated in closed form with
//! `I_n = int_0^dt s^n e^{-2s/T} ds`:
//! `Q11 = I2`, `Q12 = I1 - I2/T`, `Q22 = I0 - 2 I1/T + I2/T^2`;
//! `x[k+1] = A_d x[k] + chol(Q_d) n[k]`. The states start from the stationary distribution,
//! so the sampled sequence has the exact stationary variance and autocorrelation at any `dt`.
//! The three components are applied along the world x, y, z axes (the vehicle flies slowly
//! indoors; `V` is a fixed reference airspeed, not the instantaneous one).
//!
//! Torque noise: each body axis is a first-order Gauss-Markov process with standard
//! deviation `std_nm` (N m) and correlation time `correlation_s`, discretised as `u` above.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::{non_negative, positive, SimError};

/// Dryden turbulence intensities and scales.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrydenConfig {
    /// standard deviations `(sigma_u, sigma_v, sigma_w)` along world x, y, z, m/s
    pub sigma_mps: [f64; 3],
    /// scale lengths `(L_u, L_v, L_w)`, m
    pub length_scale_m: [f64; 3],
    /// reference airspeed `V` setting the correlation times `T_i = L_i / V`, m/s
    pub airspeed_mps: f64,
}

impl DrydenConfig {
    /// Checks intensities (>= 0), scales (> 0) and airspeed (> 0).
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        for i in 0..3 {
            non_negative(&format!("sigma_mps[{i}]"), self.sigma_mps[i])?;
            positive(&format!("length_scale_m[{i}]"), self.length_scale_m[i])?;
        }
        positive("airspeed_mps", self.airspeed_mps)
    }

    /// Correlation times `T_i = L_i / V`, s.
    #[must_use]
    pub fn correlation_times(&self) -> [f64; 3] {
        self.length_scale_m.map(|l| l / self.airspeed_mps)
    }
}

/// Exactly discretised first-order Gauss-Markov process.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct GaussMarkov {
    a: f64,
    b: f64,
    sigma: f64,
    x: f64,
}

impl GaussMarkov {
    pub(crate) fn new(sigma: f64, tau: f64, dt: f64) -> Self {
        let a = (-dt / tau).exp();
        // sqrt(1 - a^2) via expm1 for accuracy at dt << tau
        let b = sigma * (-(-2.0 * dt / tau).exp_m1()).sqrt();
        Self { a, b, sigma, x: 0.0 }
    }

    pub(crate) fn init(&mut self, rng: &mut ChaCha8Rng) {
        let n: f64 = rng.sample(StandardNormal);
        self.x = self.sigma * n;
    }

    pub(crate) fn value(&self) -> f64 {
        self.x
    }

    pub(crate) fn advance(&mut self, rng: &mut ChaCha8Rng) {
        let n: f64 = rng.sample(StandardNormal);
        self.x = self.a * self.x + self.b * n;
    }
}

/// `1 - exp(-x) sum_{k<=n} x^k/k!` (regularised lower incomplete gamma), accurate for small x.
fn gamma_tail(n: u32, x: f64) -> f64 {
    if x < 1.0 {
        let mut term = 1.0;
        for k in 1..=n + 1 {
            term *= x / f64::from(k);
        }
        let mut sum: f64 = 0.0;
        let mut k = n + 1;
        while term > 1e-18 * sum.max(f64::MIN_POSITIVE) && k < n + 60 {
            sum += term;
            k += 1;
            term *= x / f64::from(k);
        }
        (-x).exp() * sum
    } else {
        let mut term = 1.0;
        let mut sum = 1.0;
        for k in 1..=n {
            term *= x / f64::from(k);
            sum += term;
        }
        1.0 - (-x).exp() * sum
    }
}

/// Exactly discretised second-order Dryden (v or w) filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Dryden2 {
    ad: [[f64; 2]; 2],
    l: [[f64; 2]; 2],
    p_sqrt: [f64; 2],
    c: f64,
    sqrt3_t: f64,
    x: [f64; 2],
}

impl Dryden2 {
    pub(crate) fn new(sigma: f64, t: f64, dt: f64) -> Self {
        let e = (-dt / t).exp();
        let r = dt / t;
        let ad = [[e * (1.0 + r), e * dt], [-e * r / t, e * (1.0 - r)]];
        let beta = 2.0 / t;
        let x = beta * dt;
        let i0 = gamma_tail(0, x) / beta;
        let i1 = gamma_tail(1, x) / (beta * beta);
        let i2 = 2.0 * gamma_tail(2, x) / (beta * beta * beta);
        let q11 = i2;
        let q12 = i1 - i2 / t;
        let q22 = i0 - 2.0 * i1 / t + i2 / (t * t);
        let l11 = q11.max(0.0).sqrt();
        let l21 = if l11 > 0.0 { q12 / l11 } else { 0.0 };
        let l22 = (q22 - l21 * l21).max(0.0).sqrt();
        Self {
            ad,
            l: [[l11, 0.0], [l21, l22]],
            p_sqrt: [(t * t * t / 4.0).sqrt(), (t / 4.0).sqrt()],
            c: sigma / t.powf(1.5),
            sqrt3_t: 3f64.sqrt() * t,
            x: [0.0; 2],
        }
    }

    pub(crate) fn init(&mut self, rng: &mut ChaCha8Rng) {
        let n0: f64 = rng.sample(StandardNormal);
        let n1: f64 = rng.sample(StandardNormal);
        self.x = [self.p_sqrt[0] * n0, self.p_sqrt[1] * n1];
    }

    pub(crate) fn value(&self) -> f64 {
        self.c * (self.x[0] + self.sqrt3_t * self.x[1])
    }

    pub(crate) fn advance(&mut self, rng: &mut ChaCha8Rng) {
        let n0: f64 = rng.sample(StandardNormal);
        let n1: f64 = rng.sample(StandardNormal);
        let [x0, x1] = self.x;
        self.x = [
            self.ad[0][0] * x0 + self.ad[0][1] * x1 + self.l[0][0] * n0,
            self.ad[1][0] * x0 + self.ad[1][1] * x1 + self.l[1][0] * n0 + self.l[1][1] * n1,
        ];
    }
}

/// Runtime Dryden turbulence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dryden {
    config: DrydenConfig,
    u: GaussMarkov,
    v: Dryden2,
    w: Dryden2,
    rng: ChaCha8Rng,
}

impl Dryden {
    /// Replace the random stream (the filter states are kept): later draws come from `rng`.
    pub fn reseed(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Filters for `config` at step `dt` (s), states drawn from the stationary distribution.
    ///
    /// # Errors
    /// As [`DrydenConfig::validate`].
    pub fn new(config: DrydenConfig, dt: f64, rng: ChaCha8Rng) -> Result<Self, SimError> {
        config.validate()?;
        positive("dt", dt)?;
        let t = config.correlation_times();
        let s = config.sigma_mps;
        let mut d = Self {
            config,
            u: GaussMarkov::new(s[0], t[0], dt),
            v: Dryden2::new(s[1], t[1], dt),
            w: Dryden2::new(s[2], t[2], dt),
            rng,
        };
        d.u.init(&mut d.rng);
        d.v.init(&mut d.rng);
        d.w.init(&mut d.rng);
        Ok(d)
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &DrydenConfig {
        &self.config
    }

    /// Current turbulence velocity (world frame), m/s.
    #[must_use]
    pub fn value(&self) -> Vector3<f64> {
        Vector3::new(self.u.value(), self.v.value(), self.w.value())
    }

    /// Advance one step `dt`.
    pub fn advance(&mut self) {
        self.u.advance(&mut self.rng);
        self.v.advance(&mut self.rng);
        self.w.advance(&mut self.rng);
    }
}

/// Gauss-Markov torque noise settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueNoiseConfig {
    /// standard deviation per body axis (x, y, z), N m
    pub std_nm: [f64; 3],
    /// correlation time, s
    pub correlation_s: f64,
}

impl TorqueNoiseConfig {
    /// Checks `std_nm >= 0` and `correlation_s > 0`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        for i in 0..3 {
            non_negative(&format!("std_nm[{i}]"), self.std_nm[i])?;
        }
        positive("correlation_s", self.correlation_s)
    }
}

/// Runtime torque noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TorqueNoise {
    axes: [GaussMarkov; 3],
    rng: ChaCha8Rng,
}

impl TorqueNoise {
    /// Replace the random stream (the filter states are kept): later draws come from `rng`.
    pub fn reseed(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Processes for `config` at step `dt` (s), started stationary.
    ///
    /// # Errors
    /// As [`TorqueNoiseConfig::validate`].
    pub fn new(config: TorqueNoiseConfig, dt: f64, rng: ChaCha8Rng) -> Result<Self, SimError> {
        config.validate()?;
        positive("dt", dt)?;
        let mut n = Self {
            axes: config.std_nm.map(|s| GaussMarkov::new(s, config.correlation_s, dt)),
            rng,
        };
        for a in &mut n.axes {
            a.init(&mut n.rng);
        }
        Ok(n)
    }

    /// Current torque (body frame), N m.
    #[must_use]
    pub fn value(&self) -> Vector3<f64> {
        Vector3::new(self.axes[0].value(), self.axes[1].value(), self.axes[2].value())
    }

    /// Advance one step `dt`.
    pub fn advance(&mut self) {
        for a in &mut self.axes {
            a.advance(&mut self.rng);
        }
    }
}
