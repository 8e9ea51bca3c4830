//! Time-varying gusts: discrete 1-cosine gusts, door/window draft fronts and intermittent
//! fan jets.
//!
//! **1-cosine gust** with onset `t0`, duration `d` and amplitude vector `A` (m/s):
//! `v(t) = A/2 (1 - cos(2 pi (t - t0)/d))` for `t0 <= t <= t0 + d`, zero otherwise
//! (the full-wavelength form: rises to `A` at mid-gust and returns to zero). Gusts are either
//! scheduled, or random: onsets form a Poisson process of rate `rate_hz` (exponential gaps),
//! each gust with magnitude and duration uniform in the given ranges, a uniform horizontal
//! heading and a vertical part uniform in `+-vertical_fraction` of the magnitude. At most
//! [`MAX_ACTIVE_GUSTS`] random gusts overlap; an onset that finds no free slot is dropped.
//!
//! **Draft front** (an opening at `origin`, blowing along the horizontal unit vector `d`):
//! the door opens at `open_s` for `open_duration_s`, optionally every `repeat_period_s`. With
//! `tau` the time since the (latest) opening, the head of the front is at along-distance
//! `s_h = c tau` and, after closing, the tail at `s_t = c (tau - open_duration_s)` (front speed
//! `c`). At a point with along-distance `a = (p - origin) . d` and perpendicular distance
//! `r` (horizontal and vertical) from the draft axis, for `s_t < a <= s_h`:
//! `v = U f((s_h - a)/rise) f((a - s_t)/rise) exp(-a/decay) exp(-(r/half_width)^2) d`, with the
//! 1-cosine ramp `f(x) = (1 - cos(pi min(x, 1)))/2` (`f = 1` for the tail factor while open).
//!
//! **Fan jet** at `position` blowing along unit `d`: a round turbulent jet whose half-width
//! grows linearly, `b(a) = r0 + k a`, whose centreline speed conserves momentum flux,
//! `U_c(a) = U0 r0 / b(a)`, with a Gaussian cross-section:
//! `v = level(t) U_c(a) exp(-(r/b)^2) d` for `a >= 0`. The fan switches on and off after
//! exponentially distributed durations (means `mean_on_s`, `mean_off_s`); `level` follows the
//! switch with a first-order spool-up (time constant `spool_s`, exact discretisation).

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{finite, finite_all, non_negative, positive, SimError};

/// Largest number of overlapping random gusts.
pub const MAX_ACTIVE_GUSTS: usize = 4;

/// `(1 - cos(2 pi x))/2` on `[0, 1]`, zero outside.
fn one_cosine_pulse(x: f64) -> f64 {
    if (0.0..=1.0).contains(&x) {
        0.5 * (1.0 - (std::f64::consts::TAU * x).cos())
    } else {
        0.0
    }
}

/// `(1 - cos(pi min(x,1)))/2` for `x >= 0`, zero for `x < 0`.
fn one_cosine_ramp(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else {
        0.5 * (1.0 - (std::f64::consts::PI * x.min(1.0)).cos())
    }
}

/// One scheduled 1-cosine gust.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledGust {
    /// onset time, s
    pub onset_s: f64,
    /// duration, s
    pub duration_s: f64,
    /// peak velocity (world frame), m/s
    pub amplitude_mps: [f64; 3],
}

/// Random 1-cosine gusts (Poisson onsets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomGusts {
    /// mean onset rate, 1/s
    pub rate_hz: f64,
    /// range `[min, max]` of the horizontal peak magnitude, m/s
    pub amplitude_mps: [f64; 2],
    /// range `[min, max]` of the duration, s
    pub duration_s: [f64; 2],
    /// vertical peak as a fraction of the magnitude, drawn uniformly in `+-` this, dimensionless
    #[serde(default)]
    pub vertical_fraction: f64,
    /// no onset before this time, s
    #[serde(default)]
    pub start_s: f64,
}

/// 1-cosine gusts: a schedule and/or random onsets.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GustConfig {
    /// scheduled gusts
    pub schedule: Vec<ScheduledGust>,
    /// random gusts (none when absent)
    pub random: Option<RandomGusts>,
}

fn range(field: &str, r: [f64; 2], strictly_positive: bool) -> Result<(), SimError> {
    if strictly_positive {
        positive(&format!("{field}[0]"), r[0])?;
    } else {
        non_negative(&format!("{field}[0]"), r[0])?;
    }
    if !(r[1].is_finite() && r[1] >= r[0]) {
        return Err(SimError::invalid(format!("{field}[1]"), r[1], "finite and >= the lower bound"));
    }
    Ok(())
}

impl GustConfig {
    /// Checks every gust.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field (e.g. `schedule[1].duration_s`).
    pub fn validate(&self) -> Result<(), SimError> {
        for (k, g) in self.schedule.iter().enumerate() {
            finite(&format!("schedule[{k}].onset_s"), g.onset_s)?;
            positive(&format!("schedule[{k}].duration_s"), g.duration_s)?;
            finite_all(&format!("schedule[{k}].amplitude_mps"), &g.amplitude_mps)?;
        }
        if let Some(r) = &self.random {
            positive("random.rate_hz", r.rate_hz)?;
            range("random.amplitude_mps", r.amplitude_mps, false)?;
            range("random.duration_s", r.duration_s, true)?;
            non_negative("random.vertical_fraction", r.vertical_fraction)?;
            non_negative("random.start_s", r.start_s)?;
        }
        Ok(())
    }
}

/// A realised random gust.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct ActiveGust {
    onset: f64,
    duration: f64,
    amplitude: [f64; 3],
}

/// Runtime 1-cosine gusts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gusts {
    config: GustConfig,
    active: [Option<ActiveGust>; MAX_ACTIVE_GUSTS],
    next_onset: f64,
    rng: ChaCha8Rng,
}

impl Gusts {
    /// Replace the random stream at time `t` (s): active gusts are kept, the next random
    /// onset is redrawn from `t` (the exponential inter-arrival time is memoryless, so the
    /// process keeps its law) and later gusts come from `rng`.
    pub fn reseed(&mut self, mut rng: ChaCha8Rng, t: f64) {
        if let Some(r) = self.config.random {
            self.next_onset = t.max(r.start_s) + exponential(&mut rng, r.rate_hz);
        }
        self.rng = rng;
    }

    /// Forget the scheduled gusts that have not begun before time `t` (s): a scheduled gust
    /// with `onset_s >= t` is removed; one under way and every realised random gust stay (the
    /// next random onset is the stream's, see [`Gusts::reseed`]).
    pub fn forget_scheduled_after(&mut self, t: f64) {
        self.config.schedule.retain(|g| g.onset_s < t);
    }

    /// Gusts for `config`, random onsets from `rng`.
    ///
    /// # Errors
    /// As [`GustConfig::validate`].
    pub fn new(config: GustConfig, rng: ChaCha8Rng) -> Result<Self, SimError> {
        config.validate()?;
        let mut g = Self { config, active: [None; MAX_ACTIVE_GUSTS], next_onset: f64::INFINITY, rng };
        if let Some(r) = g.config.random {
            g.next_onset = r.start_s + exponential(&mut g.rng, r.rate_hz);
        }
        Ok(g)
    }

    /// Gust velocity (world frame) at time `t` (s), m/s. Spawns random gusts whose onset has
    /// passed; call with non-decreasing `t`.
    pub fn sample(&mut self, t: f64) -> Vector3<f64> {
        if let Some(r) = self.config.random {
            while t >= self.next_onset {
                let onset = self.next_onset;
                let u: [f64; 4] = [self.rng.random(), self.rng.random(), self.rng.random(), self.rng.random()];
                let mag = r.amplitude_mps[0] + u[0] * (r.amplitude_mps[1] - r.amplitude_mps[0]);
                let duration = r.duration_s[0] + u[1] * (r.duration_s[1] - r.duration_s[0]);
                let heading = std::f64::consts::TAU * u[2];
                let vertical = (2.0 * u[3] - 1.0) * r.vertical_fraction * mag;
                let gust = ActiveGust {
                    onset,
                    duration,
                    amplitude: [mag * heading.cos(), mag * heading.sin(), vertical],
                };
                if let Some(slot) = self.active.iter_mut().find(|s| match s {
                    None => true,
                    Some(g) => onset > g.onset + g.duration,
                }) {
                    *slot = Some(gust);
                }
                self.next_onset = onset + exponential(&mut self.rng, r.rate_hz);
            }
        }
        let mut v = Vector3::zeros();
        for g in &self.config.schedule {
            v += Vector3::from(g.amplitude_mps) * one_cosine_pulse((t - g.onset_s) / g.duration_s);
        }
        for g in self.active.iter().flatten() {
            v += Vector3::from(g.amplitude) * one_cosine_pulse((t - g.onset) / g.duration);
        }
        v
    }
}

/// Exponential draw with rate `rate` (1/s), s.
fn exponential(rng: &mut ChaCha8Rng, rate: f64) -> f64 {
    let u: f64 = rng.random();
    -(-u).ln_1p() / rate
}

/// One door or window draft.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DraftFront {
    /// centre of the opening, m (world)
    pub origin_m: [f64; 3],
    /// horizontal blowing direction (normalised internally), dimensionless
    pub direction: [f64; 2],
    /// draft speed at the opening, m/s
    pub peak_speed_mps: f64,
    /// propagation speed of the front, m/s
    pub front_speed_mps: f64,
    /// distance over which the front ramps up (1-cosine), m
    pub rise_m: f64,
    /// e-folding decay distance along the draft, m
    pub decay_length_m: f64,
    /// Gaussian half-width of the draft across its axis, m
    pub half_width_m: f64,
    /// first opening time, s
    pub open_s: f64,
    /// how long the opening stays open, s
    pub open_duration_s: f64,
    /// period of repeated openings, s (`None`: once); must exceed `open_duration_s`
    #[serde(default)]
    pub repeat_period_s: Option<f64>,
}

/// Draft fronts from doors and windows.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DraftConfig {
    /// the openings
    pub fronts: Vec<DraftFront>,
}

fn unit2(field: &str, d: [f64; 2]) -> Result<Vector2<f64>, SimError> {
    finite_all(field, &d)?;
    let v = Vector2::from(d);
    let n = v.norm();
    if n > 1e-9 {
        Ok(v / n)
    } else {
        Err(SimError::invalid(format!("{field}[0]"), d[0], "part of a non-zero direction vector"))
    }
}

impl DraftConfig {
    /// Checks every front.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field (e.g. `fronts[0].rise_m`).
    pub fn validate(&self) -> Result<(), SimError> {
        for (k, f) in self.fronts.iter().enumerate() {
            let at = |n: &str| format!("fronts[{k}].{n}");
            finite_all(&at("origin_m"), &f.origin_m)?;
            unit2(&at("direction"), f.direction)?;
            finite(&at("peak_speed_mps"), f.peak_speed_mps)?;
            positive(&at("front_speed_mps"), f.front_speed_mps)?;
            positive(&at("rise_m"), f.rise_m)?;
            positive(&at("decay_length_m"), f.decay_length_m)?;
            positive(&at("half_width_m"), f.half_width_m)?;
            finite(&at("open_s"), f.open_s)?;
            positive(&at("open_duration_s"), f.open_duration_s)?;
            if let Some(p) = f.repeat_period_s {
                if !(p.is_finite() && p > f.open_duration_s) {
                    return Err(SimError::invalid(at("repeat_period_s"), p, "finite and > open_duration_s"));
                }
            }
        }
        Ok(())
    }

    /// Forget the openings that have not begun before time `t` (s): a front whose first
    /// opening is at or after `t` is removed; a repeating front keeps only its latest opening
    /// that began before `t` (as a single opening, so its front and tail run on and no later
    /// opening follows). The draft now under way stays exactly as it is.
    pub fn forget_openings_after(&mut self, t: f64) {
        self.fronts.retain(|f| f.open_s < t);
        for f in &mut self.fronts {
            if let Some(period) = f.repeat_period_s.take() {
                let mut start = f.open_s + ((t - f.open_s) / period).floor() * period;
                if start >= t {
                    start -= period;
                }
                f.open_s = start.max(f.open_s);
            }
        }
    }

    /// Draft velocity (world frame) at time `t` (s) and position `p` (m), m/s.
    #[must_use]
    pub fn sample(&self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        let mut out = Vector3::zeros();
        for f in &self.fronts {
            let mut tau = t - f.open_s;
            if tau < 0.0 {
                continue;
            }
            if let Some(period) = f.repeat_period_s {
                tau %= period;
            }
            let Ok(d) = unit2("direction", f.direction) else { continue };
            let rel = p - Vector3::from(f.origin_m);
            let a = rel.x * d.x + rel.y * d.y;
            let s_head = f.front_speed_mps * tau;
            if a < 0.0 || a > s_head {
                continue;
            }
            let tail = if tau > f.open_duration_s {
                let s_tail = f.front_speed_mps * (tau - f.open_duration_s);
                if a <= s_tail {
                    continue;
                }
                one_cosine_ramp((a - s_tail) / f.rise_m)
            } else {
                1.0
            };
            let lateral = -rel.x * d.y + rel.y * d.x;
            let r2 = lateral * lateral + rel.z * rel.z;
            let amp = f.peak_speed_mps
                * one_cosine_ramp((s_head - a) / f.rise_m)
                * tail
                * (-a / f.decay_length_m).exp()
                * (-r2 / (f.half_width_m * f.half_width_m)).exp();
            out += Vector3::new(d.x, d.y, 0.0) * amp;
        }
        out
    }
}

/// An intermittent fan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FanConfig {
    /// fan outlet centre, m (world)
    pub position_m: [f64; 3],
    /// blowing direction (normalised internally), dimensionless
    pub direction: [f64; 3],
    /// outlet speed, m/s
    pub exit_speed_mps: f64,
    /// outlet radius `r0`, m
    pub exit_radius_m: f64,
    /// jet half-width growth `k` per metre downstream, dimensionless (about 0.1 for round jets)
    pub spread_rate: f64,
    /// mean on-duration, s
    pub mean_on_s: f64,
    /// mean off-duration, s
    pub mean_off_s: f64,
    /// spool-up/-down time constant, s
    pub spool_s: f64,
    /// whether the fan is on at t = 0
    #[serde(default)]
    pub start_on: bool,
}

impl FanConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        finite_all("position_m", &self.position_m)?;
        finite_all("direction", &self.direction)?;
        if Vector3::from(self.direction).norm() < 1e-9 {
            return Err(SimError::invalid("direction[0]", self.direction[0], "part of a non-zero direction vector"));
        }
        non_negative("exit_speed_mps", self.exit_speed_mps)?;
        positive("exit_radius_m", self.exit_radius_m)?;
        non_negative("spread_rate", self.spread_rate)?;
        positive("mean_on_s", self.mean_on_s)?;
        positive("mean_off_s", self.mean_off_s)?;
        positive("spool_s", self.spool_s)
    }
}

/// Runtime fan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fan {
    config: FanConfig,
    direction: Vector3<f64>,
    on: bool,
    next_toggle: f64,
    level: f64,
    spool_gain: f64,
    rng: ChaCha8Rng,
}

impl Fan {
    /// Replace the random stream at time `t` (s): the switch state and spool level are kept,
    /// the next switching time is redrawn from `t` (memoryless) and later ones come from `rng`.
    pub fn reseed(&mut self, mut rng: ChaCha8Rng, t: f64) {
        let mean = if self.on { self.config.mean_on_s } else { self.config.mean_off_s };
        self.next_toggle = t + exponential(&mut rng, 1.0 / mean);
        self.rng = rng;
    }

    /// A fan for `config` at step `dt` (s); switching times from `rng`.
    ///
    /// # Errors
    /// As [`FanConfig::validate`].
    pub fn new(config: FanConfig, dt: f64, rng: ChaCha8Rng) -> Result<Self, SimError> {
        config.validate()?;
        positive("dt", dt)?;
        let mut fan = Self {
            direction: Vector3::from(config.direction).normalize(),
            on: config.start_on,
            next_toggle: 0.0,
            level: if config.start_on { 1.0 } else { 0.0 },
            spool_gain: -(-dt / config.spool_s).exp_m1(),
            config,
            rng,
        };
        let mean = if fan.on { fan.config.mean_on_s } else { fan.config.mean_off_s };
        fan.next_toggle = exponential(&mut fan.rng, 1.0 / mean);
        Ok(fan)
    }

    /// Jet velocity (world frame) at time `t` (s) and position `p` (m), m/s; advances the
    /// switch and spool by one step.
    pub fn sample(&mut self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        while t >= self.next_toggle {
            self.on = !self.on;
            let mean = if self.on { self.config.mean_on_s } else { self.config.mean_off_s };
            self.next_toggle += exponential(&mut self.rng, 1.0 / mean);
        }
        let target = if self.on { 1.0 } else { 0.0 };
        self.level += (target - self.level) * self.spool_gain;
        let rel = p - Vector3::from(self.config.position_m);
        let a = rel.dot(&self.direction);
        if a < 0.0 {
            return Vector3::zeros();
        }
        let r2 = (rel - self.direction * a).norm_squared();
        let c = &self.config;
        let b = c.exit_radius_m + c.spread_rate * a;
        let uc = c.exit_speed_mps * c.exit_radius_m / b;
        self.direction * (self.level * uc * (-r2 / (b * b)).exp())
    }

    /// Whether the fan is switched on.
    #[must_use]
    pub fn is_on(&self) -> bool {
        self.on
    }
}
