//! The Pareto sweep of the gain tuner's effort weight (issue 20, "Is the comparison fair?").
//!
//! For each controller and each effort weight `w_e` of a list, the controller is tuned by
//! [`crate::tune::tune`] (the same CEM, budget and seed as the shipped gains, only `w_e`
//! differs) on the **tuning set**; its best gains are then flown on the **evaluation part**,
//! the study's nominal `EuRoC` flights (`study::EurocSpec::default()`: the five scenarios x 3
//! seeds, `seed + i`, full length, no perturbation, no calm twin), as the study flies the
//! controller: `hybrid` on `hybrid-fixed`'s gains and, with `hybrid-no-hinf`, with the shipped
//! regulator; every other controller at alpha = 0 (the tuner always flies alpha = 0). Each
//! point of a controller's front is `(RMSE, chattering)` there (medians over the 15 flights, as
//! the study's tables). The **shipped point** of a controller is its point at the shipped
//! weight: `tuned/gains.json` is tuned with the same budget, seed and that weight, so its
//! gains are that point's (a test checks that the two files agree).
//!
//! # The rule that picks the shipped `w_e` (tuning set only)
//!
//! For one controller, let `(R_j, C_j)` be the tuning-set mean RMSE and mean normalised
//! chattering of its point `j` (`tune::ScoreTerms`) and `r_j, c_j` the same normalised to
//! `[0, 1]` over its points (`r = (R - R_min) / (R_max - R_min)`, likewise `c`). Its **knee**
//! is the point minimising `r_j + c_j` (ties: the smaller `w_e`): for a front whose extremes
//! are `(0, 1)` and `(1, 0)`, the point farthest below the chord joining them (Das 1999's
//! normal-boundary knee; Satopaa et al. 2011's Kneedle in two objectives). A controller whose
//! RMSE or chattering does not move over the sweep, or whose every point lies at an extreme
//! (no point strictly below the chord, `r_j + c_j >= 1`), has no knee. The shipped `w_e` is the
//! **lower median** of the knees' `w_e` over the controllers that have one, so it is one of
//! the swept weights. Only tuning-set figures enter the rule; the evaluation part is drawn,
//! never used to choose.
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use quadgain_control::flight::{ControllerGains, ControllerKind};
use quadgain_sim::Scenario;

use crate::error::EnvError;
use crate::eval::{evaluate_config, EvalRow, RegulatorFactory};
use crate::study::EurocSpec;
use crate::tune::{self, ScoreTerms, TuneConfig, DIM};

/// Version of the Pareto file's schema (`training/figures.py` checks it).
pub const PARETO_SCHEMA: u32 = 1;

/// A set of evaluation flights, summarised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// median position RMSE over the flights, m (the study's tables report medians)
    pub rmse_m_median: f64,
    /// mean position RMSE, m
    pub rmse_m_mean: f64,
    /// median chattering (`EvalRow::chattering`), N m/s
    pub chattering_median: f64,
    /// mean chattering, N m/s
    pub chattering_mean: f64,
    /// successful flights
    pub successes: usize,
    /// flights
    pub flights: usize,
}

impl EvalSummary {
    /// Medians and means of `rows`.
    #[must_use]
    pub fn of(rows: &[EvalRow]) -> Self {
        let rmse: Vec<f64> = rows.iter().map(|r| r.rmse_m).collect();
        let chat: Vec<f64> = rows.iter().map(|r| r.chattering).collect();
        Self {
            rmse_m_median: median(&rmse),
            rmse_m_mean: mean(&rmse),
            chattering_median: median(&chat),
            chattering_mean: mean(&chat),
            successes: rows.iter().filter(|r| r.success).count(),
            flights: rows.len(),
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// One point of a controller's front.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// the effort weight it was tuned with
    pub effort_weight: f64,
    /// the objective at that weight on the tuning set
    pub tuning_score: f64,
    /// the best candidate's terms on the tuning set
    pub tuning: ScoreTerms,
    /// its gains on the evaluation part (alpha = 0)
    pub evaluation: EvalSummary,
    /// its log-multipliers
    pub theta: [f64; DIM],
}

/// A controller's sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Front {
    /// the controller as the study flies it
    pub controller: String,
    /// whose tuned gains it flies (`hybrid` flies `hybrid-fixed`'s)
    pub gains_of: String,
    /// what supplies alpha on the evaluation part (`zero`, or the shipped regulator's label
    /// for `hybrid` and `hybrid-no-hinf`, as in the study); the tuner always flies alpha = 0
    pub regulator: String,
    /// one point per effort weight, in the sweep's order
    pub points: Vec<SweepPoint>,
    /// `w_e` of the knee of the tuning-set front (module docs); `None` if the sweep moved
    /// neither figure
    pub knee_effort_weight: Option<f64>,
}

/// The rule's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    /// the rule, in words
    pub description: String,
    /// the knees' weights, one per controller that has one
    pub knees: Vec<f64>,
    /// the lower median of `knees` (`None` if no controller has a knee)
    pub chosen_effort_weight: Option<f64>,
}

/// The Pareto file (`tuned/pareto.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoFile {
    /// [`PARETO_SCHEMA`]
    pub schema: u32,
    /// the command that wrote it
    pub command: String,
    /// CEM budget of every point (its `effort_weight` field is that of the shipped gains)
    pub budget: TuneConfig,
    /// `C_ref`, N m/s: the tuning-set chattering is reported as `C / C_ref`
    pub chattering_ref_nms: f64,
    /// the tuning set's scenarios and seeds
    pub tuning_set: TuningSetInfo,
    /// the evaluation part's scenarios and seeds per scenario
    pub evaluation: EurocSpec,
    /// the swept weights
    pub effort_weights: Vec<f64>,
    /// the rule that picks the shipped weight, applied to this sweep
    pub rule: Rule,
    /// the fronts, one per controller of the study; the shipped point of each is its point at
    /// `rule.chosen_effort_weight` (`tuned/gains.json` is tuned with that weight, checked by a
    /// test)
    pub fronts: Vec<Front>,
}

/// What the tuning set is (for the record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuningSetInfo {
    /// scenario names
    pub scenarios: Vec<String>,
    /// seeds
    pub seeds: Vec<u64>,
    /// edge vehicles `[mass, inertia, k_f, k_m]` flown with the first seed
    pub edge_vehicles: Vec<[f64; 4]>,
}

impl TuningSetInfo {
    /// The tuner's set.
    ///
    /// # Errors
    /// Only if its definitions were broken.
    pub fn current() -> Result<Self, EnvError> {
        Ok(Self {
            scenarios: tune::tuning_scenarios()?.into_iter().map(|s| s.name).collect(),
            seeds: tune::TUNING_SEEDS.to_vec(),
            edge_vehicles: tune::EDGE_VEHICLES.to_vec(),
        })
    }
}

/// The knee of a front given as `(w_e, R, C)` (module docs); `None` when `R` or `C` does not
/// move over the points.
#[must_use]
pub fn knee(points: &[(f64, f64, f64)]) -> Option<f64> {
    let range = |f: fn(&(f64, f64, f64)) -> f64| {
        let lo = points.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        (lo, hi - lo)
    };
    let (r0, dr) = range(|p| p.1);
    let (c0, dc) = range(|p| p.2);
    if !(dr > 0.0 && dc > 0.0 && dr.is_finite() && dc.is_finite()) {
        return None;
    }
    let mut best: Option<(f64, f64)> = None;
    for &(w, r, c) in points {
        let d = (r - r0) / dr + (c - c0) / dc;
        match best {
            Some((bd, bw)) if d > bd || (d == bd && w >= bw) => {}
            _ => best = Some((d, w)),
        }
    }
    // a knee lies strictly below the chord: a front of two clusters (every point at an
    // extreme, sum 1) has none
    best.filter(|b| b.0 < 1.0 - KNEE_TOLERANCE).map(|b| b.1)
}

/// How far below the chord (in the normalised sum) a point must lie to be a knee.
pub const KNEE_TOLERANCE: f64 = 1e-9;

/// The lower median of `v` (`None` when empty).
#[must_use]
pub fn lower_median(v: &[f64]) -> Option<f64> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    (!s.is_empty()).then(|| s[(s.len() - 1) / 2])
}

/// The rule applied to `fronts` (one knee per tuned gain set: `hybrid`, which flies
/// `hybrid-fixed`'s gains, does not count twice).
#[must_use]
pub fn rule(fronts: &[Front]) -> Rule {
    let knees: Vec<f64> = fronts.iter().filter(|f| f.gains_of == f.controller).filter_map(|f| f.knee_effort_weight).collect();
    Rule {
        description: "per controller, the knee of its tuning-set front (the swept point minimising RMSE + chattering, \
                      each normalised to [0, 1] over its points); shipped w_e = the lower median of the knees"
            .into(),
        chosen_effort_weight: lower_median(&knees),
        knees,
    }
}

/// Fly `kind` with `gains` (or its tuned gains when `None`) on the evaluation part.
///
/// # Errors
/// A scenario that cannot be built, loop or regulator errors.
pub fn evaluate_part(
    part: &EurocSpec,
    kind: ControllerKind,
    gains: Option<&ControllerGains>,
    regulators: RegulatorFactory<'_>,
) -> Result<Vec<EvalRow>, EnvError> {
    let mut config = quadgain_control::config_for(kind);
    if let Some(g) = gains {
        config.apply_gains(g);
    }
    let mut jobs: Vec<(Scenario, u64)> = Vec::new();
    for name in &part.scenarios {
        let sc = Scenario::builtin(name)?;
        for i in 0..part.seeds {
            jobs.push((sc.clone(), sc.seed.wrapping_add(i)));
        }
    }
    jobs.par_iter()
        .map(|(sc, seed)| -> Result<EvalRow, EnvError> {
            let path = Arc::new(sc.path.build(&sc.path_options)?);
            Ok(evaluate_config(sc, path, kind, &config, *seed, regulators, false)?.0)
        })
        .collect()
}

/// One tuned point: the tuning run at `w` and its best gains.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// the effort weight
    pub effort_weight: f64,
    /// the tuner's result
    pub result: tune::TuneResult,
}

/// Tune `kind` (a tuned entry: not `hybrid`) at each of `weights` with `budget` (its
/// `effort_weight` replaced by each weight).
///
/// # Errors
/// Tuning errors.
pub fn tune_weights(kind: ControllerKind, weights: &[f64], budget: &TuneConfig) -> Result<Vec<Tuned>, EnvError> {
    weights
        .iter()
        .map(|&w| Ok(Tuned { effort_weight: w, result: tune::tune(kind, &TuneConfig { effort_weight: w, ..*budget })? }))
        .collect()
}

/// The front of `kind` as the study flies it (`regulators` gives its alpha source, labelled
/// `regulator`), from the tuned points of the gain set it flies (`tuned`, tuned for
/// `gains_of`).
///
/// # Errors
/// Evaluation errors.
pub fn front(
    kind: ControllerKind,
    gains_of: ControllerKind,
    tuned: &[Tuned],
    part: &EurocSpec,
    regulators: RegulatorFactory<'_>,
    regulator: &str,
) -> Result<Front, EnvError> {
    let mut points = Vec::with_capacity(tuned.len());
    for t in tuned {
        let rows = evaluate_part(part, kind, Some(&t.result.gains), regulators)?;
        points.push(SweepPoint {
            effort_weight: t.effort_weight,
            tuning_score: t.result.best_score,
            tuning: t.result.best_terms,
            evaluation: EvalSummary::of(&rows),
            theta: t.result.theta,
        });
    }
    let tuple: Vec<(f64, f64, f64)> = points.iter().map(|p| (p.effort_weight, p.tuning.rmse_m, p.tuning.chattering)).collect();
    Ok(Front {
        controller: kind.name().to_string(),
        gains_of: gains_of.name().to_string(),
        regulator: regulator.to_string(),
        knee_effort_weight: knee(&tuple),
        points,
    })
}

/// Check an effort-weight list: non-empty, finite, `>= 0`, strictly increasing.
///
/// # Errors
/// [`EnvError::TuneBudget`].
pub fn check_weights(weights: &[f64]) -> Result<(), EnvError> {
    if weights.is_empty() || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) || weights.windows(2).any(|p| p[0] >= p[1]) {
        return Err(EnvError::TuneBudget("effort weights must be a non-empty, strictly increasing list of finite values >= 0"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_knee_is_the_point_farthest_below_the_chord() {
        // a convex front: (w, R, C)
        let pts = [(0.0, 0.030, 10.0), (0.01, 0.031, 4.0), (0.02, 0.034, 2.0), (0.04, 0.045, 1.5)];
        // normalised (r, c): (0, 1), (0.067, 0.294), (0.267, 0.059), (1, 0): sums 1, 0.361, 0.325, 1
        assert_eq!(knee(&pts), Some(0.02));
        // a flat front has no knee, nor one of two clusters (every point at an extreme)
        assert_eq!(knee(&[(0.0, 0.03, 1.0), (0.01, 0.03, 1.0)]), None);
        assert_eq!(knee(&[(0.0, 0.030, 2.0), (0.01, 0.031, 1.0), (0.02, 0.031, 1.0)]), None);
        // scale-free: multiplying either figure does not move it
        let scaled: Vec<_> = pts.iter().map(|&(w, r, c)| (w, 100.0 * r, 0.01 * c)).collect();
        assert_eq!(knee(&scaled), Some(0.02));
    }

    #[test]
    fn lower_median_is_a_member() {
        assert_eq!(lower_median(&[0.04, 0.01, 0.02, 0.005]), Some(0.01));
        assert_eq!(lower_median(&[0.02]), Some(0.02));
        assert_eq!(lower_median(&[]), None);
        assert!(check_weights(&[0.0, 0.01]).is_ok());
        assert!(check_weights(&[0.01, 0.01]).is_err());
        assert!(check_weights(&[-0.1]).is_err());
        assert!(check_weights(&[]).is_err());
    }
}
