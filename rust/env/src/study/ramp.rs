//! The **ramp to failure**: per controller, the disturbance intensity at which success over
//! `ramp.seeds` seeds (20 by default) drops below [`SWEEP_LIMIT_PCT`] %, found by bisection.
//!
//! The ramp flies `ramp.scenario` (the sweep's `V2_03_difficult` by default) with its
//! `intensity_scale` multiplied by `x`, exactly as the sweep does, and uses the sweep's test of
//! a point ([`SweepPoint::holds`]: `100 k >= 95 n`, so 19 of 20). Per controller:
//!
//! 1. fly `x = low` and `x = high`. If `low` does not hold, the ramp is below `low`; if `high`
//!    holds, it is above `high`; either ends that controller's ramp.
//! 2. otherwise bisect `ramp.steps` times: fly the bracket's midpoint and keep the half whose
//!    ends hold and fail.
//!
//! Success then drops below 95 % in `(holds_to, fails_at]`, an interval of width
//! `(high - low) / 2^steps` (the **resolution**: 0.5x for the default `[4, 12]` and 4 steps).
//! Every controller's round is flown together (one parallel batch per round: the two ends, then
//! one per bisection step), so the ramp costs `steps + 1` batches. The report reads the ramp back from the rows alone
//! ([`ramp_to_failure`]: the sweep's contiguous limit over the ramp's points, and the first
//! point above it), so it needs no state beside `rows.json`.
//!
//! Assumption: success falls with intensity (bisection finds *a* crossing; were success not
//! monotone, the reported interval is still a point that holds with every flown point below
//! it holding, next to one that fails).
use serde::{Deserialize, Serialize};

use super::analysis::{self, SweepPoint, SWEEP_LIMIT_PCT};
use super::fly::{fly_jobs, StudyRegulators, StudyRow};
use super::{FlightJob, Part, StudyError, StudySpec};
use crate::error::EnvError;

/// Bisection steps of the `--full` preset (resolution 0.125x over the default bracket).
pub const FULL_RAMP_STEPS: u32 = 6;
/// Most bisection steps (`ramp.steps`).
pub const MAX_RAMP_STEPS: u32 = 12;

/// The ramp to failure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RampSpec {
    /// built-in scenario name or scenario JSON file (the path override applies, as in the sweep)
    pub scenario: String,
    /// seeds per point (run `i` uses the scenario's seed + `i`); 0 skips the part
    pub seeds: u64,
    /// the bracket's low end, a factor on `intensity_scale`
    pub low: f64,
    /// the bracket's high end, `> low`, at most 100
    pub high: f64,
    /// bisection steps, at most [`MAX_RAMP_STEPS`]: resolution `(high - low) / 2^steps`
    pub steps: u32,
    /// flight length cap, s, in `(0, 3600]` (`None`: the whole path)
    pub duration_s: Option<f64>,
}

impl Default for RampSpec {
    fn default() -> Self {
        Self { scenario: "V2_03_difficult".into(), seeds: 20, low: 4.0, high: 12.0, steps: 4, duration_s: None }
    }
}

impl RampSpec {
    /// The width of the final bracket, `(high - low) / 2^steps`.
    #[must_use]
    pub fn resolution(&self) -> f64 {
        (self.high - self.low) / f64::from(1u32 << self.steps.min(MAX_RAMP_STEPS))
    }

    /// Check every value (names the field).
    ///
    /// # Errors
    /// [`StudyError::Invalid`].
    pub fn validate(&self) -> Result<(), StudyError> {
        let max = super::MAX_INTENSITY;
        if !(self.low.is_finite() && (0.0..=max).contains(&self.low)) {
            return Err(StudyError::invalid("ramp.low", &self.low, "finite, in [0, 100]"));
        }
        if !(self.high.is_finite() && self.high > self.low && self.high <= max) {
            return Err(StudyError::invalid("ramp.high", &self.high, "finite, above ramp.low, at most 100"));
        }
        if self.steps > MAX_RAMP_STEPS {
            return Err(StudyError::invalid("ramp.steps", &self.steps, "at most 12 (MAX_RAMP_STEPS)"));
        }
        if let Some(t) = self.duration_s {
            if !(t.is_finite() && t > 0.0 && t <= super::MAX_DURATION_S) {
                return Err(StudyError::invalid("ramp.duration_s", &t, "finite, in (0, 3600], or null (the whole path)"));
            }
        }
        Ok(())
    }

    /// Most flights the ramp can take: controllers x (2 + steps) x seeds.
    #[must_use]
    pub fn max_flights(&self, controllers: usize) -> u64 {
        if self.seeds == 0 {
            return 0;
        }
        controllers as u64 * (2 + u64::from(self.steps)) * self.seeds
    }
}

/// Where one controller's success drops below [`SWEEP_LIMIT_PCT`] %.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RampResult {
    /// the largest intensity flown such that it and every point flown below it hold (`None`:
    /// not even the lowest point holds)
    pub holds_to: Option<f64>,
    /// the lowest intensity flown above `holds_to` (the first one that fails; `None`: every
    /// point flown holds)
    pub fails_at: Option<f64>,
}

impl RampResult {
    /// `fails_at - holds_to` when both are known.
    #[must_use]
    pub fn width(&self) -> Option<f64> {
        Some(self.fails_at? - self.holds_to?)
    }
}

/// The ramp result of points flown at any intensities (any order): the sweep's contiguous
/// limit ([`analysis::sweep_limits`]) and the first point above it.
#[must_use]
pub fn ramp_to_failure(points: &[SweepPoint]) -> RampResult {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.intensity.total_cmp(&b.intensity));
    let holds_to = analysis::sweep_limits(&p).limit;
    let fails_at = match holds_to {
        Some(x) => p.iter().find(|q| q.intensity > x).map(|q| q.intensity),
        None => p.first().map(|q| q.intensity),
    };
    RampResult { holds_to, fails_at }
}

/// The intensities a controller's ramp flies next, given the points flown so far (empty: its
/// ramp is done): both ends first, then one midpoint per round. Pure: [`fly_ramp`] calls it
/// once per controller per round.
#[must_use]
pub fn next_intensities(spec: &RampSpec, points: &[SweepPoint]) -> Vec<f64> {
    let at = |x: f64| points.iter().find(|q| q.intensity.to_bits() == x.to_bits());
    let (Some(lo), Some(hi)) = (at(spec.low), at(spec.high)) else {
        return [spec.low, spec.high].into_iter().filter(|&x| at(x).is_none()).collect();
    };
    if !lo.holds(SWEEP_LIMIT_PCT) || hi.holds(SWEEP_LIMIT_PCT) {
        return Vec::new();
    }
    // the bisection's own points: the ends plus one midpoint per step
    if points.len() >= 2 + spec.steps as usize {
        return Vec::new();
    }
    match ramp_to_failure(points) {
        RampResult { holds_to: Some(a), fails_at: Some(b) } => vec![0.5 * (a + b)],
        _ => Vec::new(),
    }
}

impl StudySpec {
    /// The ramp's jobs for `controller` at intensity `x` (one per seed), ids
    /// `ramp/<scenario>/x<x>/<controller>/s<i>`.
    ///
    /// # Errors
    /// An unloadable scenario or one the intensity makes invalid.
    pub fn ramp_jobs(&self, controller: quadgain_control::ControllerKind, x: f64) -> Result<Vec<FlightJob>, StudyError> {
        let mut base = self.user_scenario("ramp.scenario", &self.ramp.scenario)?;
        if let Some(p) = self.overrides.perturbation {
            base.perturbation = p;
        }
        if self.ramp.duration_s.is_some() {
            base.duration_s = self.ramp.duration_s;
        }
        let mut s = base.clone();
        s.disturbance.intensity_scale = base.disturbance.intensity_scale * x;
        s.validate().map_err(|source| StudyError::Override { field: format!("ramp (x{x})"), source })?;
        Ok((0..self.ramp.seeds)
            .map(|i| FlightJob {
                id: format!("ramp/{}/x{x}/{}/s{i}", s.name, controller.name()),
                part: Part::Ramp,
                controller: controller.name().into(),
                seed: s.seed.wrapping_add(i),
                scenario: s.clone(),
                intensity: Some(x),
                perturbation: None,
                draw: None,
                aqb: None,
                calm_twin: false,
                trace: false,
            })
            .collect())
    }
}

/// Why the ramp could not be flown.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RampError {
    /// the spec (scenario, intensity)
    #[error(transparent)]
    Spec(#[from] StudyError),
    /// a flight
    #[error(transparent)]
    Flight(#[from] EnvError),
}

/// Fly the ramp of every controller of `spec` (rounds of [`next_intensities`], each round one
/// parallel batch on the current rayon pool) and return its rows, in round, controller, seed
/// order. `progress` is called once per flight.
///
/// # Errors
/// The spec's or the first flight's error.
pub fn fly_ramp(spec: &StudySpec, regulators: StudyRegulators<'_>, progress: &(dyn Fn() + Sync)) -> Result<Vec<StudyRow>, RampError> {
    spec.validate()?;
    let kinds = spec.controller_kinds()?;
    let mut rows: Vec<StudyRow> = Vec::new();
    if spec.ramp.seeds == 0 {
        return Ok(rows);
    }
    // at most 1 + steps rounds; the bound guards against a loop that would not end
    for _ in 0..=spec.ramp.steps {
        let mut jobs = Vec::new();
        for &k in &kinds {
            let points = analysis::points(&rows, Part::Ramp, k.name());
            for x in next_intensities(&spec.ramp, &points) {
                jobs.extend(spec.ramp_jobs(k, x)?);
            }
        }
        if jobs.is_empty() {
            break;
        }
        let (new, _) = fly_jobs(&jobs, regulators, progress)?;
        rows.extend(new);
    }
    Ok(rows)
}
