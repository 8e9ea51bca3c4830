//! What the report computes from the rows, as plain functions with their own tests: the
//! effectiveness regions of a Monte Carlo draw, the paired per-draw comparison of two
//! controllers, the sweep's success limits and the oscillation of the successful flights.
//!
//! **Regions.** A draw scales mass `m`, inertia `J`, rotor thrust coefficient `k_f` and drag
//! coefficient `k_m` by factors. The loops see two ratios of them (DESIGN.md section 12):
//! the *torque effectiveness* `c = k_f / J` (the attitude channels' plant gain relative to the
//! model's) and the *thrust effectiveness* `k_f / m` (the thrust channel's). Both are binned at
//! [`EFFECTIVENESS_EDGES`], half-open intervals `[lo, hi)`.
//!
//! **Pairs.** Every controller flies the same draw (and, in the sweep, the same intensity and
//! seed). Two rows are a pair when their [`PairKey`]s are equal; the comparison lists the keys
//! where one controller failed and the other flew.
use std::collections::BTreeMap;

use quadgain_control::flight::CrashReason;
use quadgain_sim::Perturbation;
use serde::{Deserialize, Serialize};

use super::fly::StudyRow;
use super::Part;

/// Bin edges of both effectiveness ratios: bins `< 0.8`, `0.8-0.9`, `0.9-1.1`, `1.1-1.25`,
/// `>= 1.25` (each `[lo, hi)`). The +-25 % family spans `0.6 ..= 1.67`.
pub const EFFECTIVENESS_EDGES: [f64; 4] = [0.8, 0.9, 1.1, 1.25];

/// Number of effectiveness bins (`EFFECTIVENESS_EDGES.len() + 1`).
pub const EFFECTIVENESS_BINS: usize = EFFECTIVENESS_EDGES.len() + 1;

/// The sweep limit's success threshold, in percent (a point holds when `100 k >= 95 n`).
pub const SWEEP_LIMIT_PCT: u64 = 95;

/// Attitude oscillation above which a successful flight is counted as oscillating, rad/s.
pub const OSCILLATION_LIMIT_RAD_S: f64 = 1.0;

/// The crash reasons in report order, with their column names.
pub const CRASH_REASONS: [(CrashReason, &str); 5] = [
    (CrashReason::Tilt, "tilt"),
    (CrashReason::Floor, "floor"),
    (CrashReason::LostTrack, "lost track"),
    (CrashReason::NonFiniteState, "non-finite"),
    (CrashReason::Geofence, "geofence"),
];

/// Torque effectiveness `k_f / J` of a draw (relative to the model's).
#[must_use]
pub fn torque_effectiveness(p: &Perturbation) -> f64 {
    p.kf_scale / p.inertia_scale
}

/// Thrust effectiveness `k_f / m` of a draw (relative to the model's).
#[must_use]
pub fn thrust_effectiveness(p: &Perturbation) -> f64 {
    p.kf_scale / p.mass_scale
}

/// The bin of an effectiveness ratio `x` (0 ..= 4, see [`EFFECTIVENESS_EDGES`]); a NaN falls
/// in the last bin (it cannot come from validated factors).
#[must_use]
pub fn effectiveness_bin(x: f64) -> usize {
    EFFECTIVENESS_EDGES.iter().position(|&e| x < e).unwrap_or(EFFECTIVENESS_EDGES.len())
}

/// The label of bin `i` (`< 0.8`, `0.8-0.9`, ..., `>= 1.25`).
#[must_use]
pub fn effectiveness_bin_label(i: usize) -> String {
    let e = EFFECTIVENESS_EDGES;
    match i {
        0 => format!("< {}", e[0]),
        i if i >= e.len() => format!(">= {}", e[e.len() - 1]),
        i => format!("{}-{}", e[i - 1], e[i]),
    }
}

/// What makes two rows of different controllers the same flight: scenario, sweep intensity
/// (as bits), Monte Carlo draw and seed.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PairKey {
    /// the part
    pub part: Part,
    /// the scenario flown
    pub scenario: String,
    /// the sweep intensity's bits (`None` outside the sweep)
    pub intensity_bits: Option<u64>,
    /// the Monte Carlo draw (`None` outside the Monte Carlo)
    pub draw: Option<u64>,
    /// the flight's master seed
    pub seed: u64,
}

impl PairKey {
    /// The key of `row`.
    #[must_use]
    pub fn of(row: &StudyRow) -> Self {
        Self {
            part: row.part,
            scenario: row.eval.scenario.clone(),
            intensity_bits: row.intensity.map(f64::to_bits),
            draw: row.draw,
            seed: row.eval.seed,
        }
    }

    /// A short label: `d17 (V1_02_medium)` in the Monte Carlo, `x6 s3 (V2_03_difficult)` in the
    /// sweep (seed given as the master seed).
    #[must_use]
    pub fn label(&self) -> String {
        match (self.draw, self.intensity_bits) {
            (Some(d), _) => format!("d{d} ({})", self.scenario),
            (None, Some(x)) => format!("x{} seed {} ({})", f64::from_bits(x), self.seed, self.scenario),
            (None, None) => format!("seed {} ({})", self.seed, self.scenario),
        }
    }
}

/// One flight of a pair where exactly one controller failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedFailure {
    /// the row id of the failing flight
    pub id: String,
    /// the Monte Carlo draw, if any
    pub draw: Option<u64>,
    /// the sweep intensity, if any
    pub intensity: Option<f64>,
    /// the scenario
    pub scenario: String,
    /// why the failing flight ended
    pub crash: Option<CrashReason>,
}

/// The paired comparison of controllers `a` and `b` over one part.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PairedComparison {
    /// flights flown by both
    pub pairs: usize,
    /// both flew
    pub both_flew: usize,
    /// both failed
    pub both_failed: usize,
    /// `a` failed where `b` flew (in key order)
    pub a_failed_b_flew: Vec<PairedFailure>,
    /// `b` failed where `a` flew (in key order)
    pub b_failed_a_flew: Vec<PairedFailure>,
}

impl PairedComparison {
    /// Exact two-sided McNemar test of "`a` and `b` fail equally often" on the discordant pairs:
    /// with `n = ` [`a_failed_b_flew`](Self::a_failed_b_flew)` + `[`b_failed_a_flew`](Self::b_failed_a_flew)
    /// and `k` the smaller of the two, `p = min(1, 2 P[X <= k])` for `X ~ Binomial(n, 1/2)`
    /// (1 when no pair is discordant). A small `p` says the difference in failures is more than
    /// chance would give on these draws; a large one says the two controllers fail on different
    /// draws without failing more often (a reshuffle, not a loss).
    #[must_use]
    pub fn mcnemar_p(&self) -> f64 {
        binomial_two_sided_p(self.a_failed_b_flew.len() as u64, self.b_failed_a_flew.len() as u64)
    }
}

/// `min(1, 2 P[X <= min(b, c)])` for `X ~ Binomial(b + c, 1/2)`, summed term by term in log
/// space, so any count is exact to rounding. Written here rather than taken from `statrs`:
/// statrs 0.18 depends on rand 0.8, a second `rand` beside the workspace's in every build
/// (issue 22 counts build minutes), for this one sum.
#[must_use]
pub fn binomial_two_sided_p(b: u64, c: u64) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let k = b.min(c);
    // ln C(n, j) by the recurrence C(n, j + 1) = C(n, j) (n - j) / (j + 1)
    let half_n = n as f64 * std::f64::consts::LN_2;
    let mut ln_c = 0.0_f64;
    let mut tail = 0.0_f64;
    for j in 0..=k {
        if j > 0 {
            ln_c += ((n - j + 1) as f64).ln() - (j as f64).ln();
        }
        tail += (ln_c - half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

fn paired_failure(r: &StudyRow) -> PairedFailure {
    PairedFailure {
        id: r.id.clone(),
        draw: r.draw,
        intensity: r.intensity,
        scenario: r.eval.scenario.clone(),
        crash: r.eval.crash,
    }
}

/// Pair the rows of `part` flown by `a` and by `b` (by [`PairKey`]) and compare their
/// outcomes. Rows without a partner are left out (`pairs` counts the matched ones); a key
/// flown twice by one controller keeps its last row.
#[must_use]
pub fn paired_comparison(rows: &[StudyRow], part: Part, a: &str, b: &str) -> PairedComparison {
    let mut by_key: BTreeMap<PairKey, (Option<&StudyRow>, Option<&StudyRow>)> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.part == part) {
        if r.eval.controller == a {
            by_key.entry(PairKey::of(r)).or_default().0 = Some(r);
        } else if r.eval.controller == b {
            by_key.entry(PairKey::of(r)).or_default().1 = Some(r);
        }
    }
    let mut out = PairedComparison::default();
    for (ra, rb) in by_key.values() {
        let (Some(ra), Some(rb)) = (ra, rb) else { continue };
        out.pairs += 1;
        match (ra.eval.success, rb.eval.success) {
            (true, true) => out.both_flew += 1,
            (false, false) => out.both_failed += 1,
            (false, true) => out.a_failed_b_flew.push(paired_failure(ra)),
            (true, false) => out.b_failed_a_flew.push(paired_failure(rb)),
        }
    }
    out
}

/// Successes and flights at one sweep intensity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// the intensity factor
    pub intensity: f64,
    /// successful flights
    pub successes: u64,
    /// flights
    pub flights: u64,
}

impl SweepPoint {
    /// At least `pct` % of the point's flights succeeded (exact, in integers; `false` when it has none).
    #[must_use]
    pub fn holds(&self, pct: u64) -> bool {
        self.flights > 0 && 100 * self.successes >= pct * self.flights
    }
}

/// The sweep's limits of one controller (each `None` when not even the first point holds).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SweepLimits {
    /// **the limit**: the largest intensity `x` such that every point up to and including `x`
    /// has at least [`SWEEP_LIMIT_PCT`] % success
    pub limit: Option<f64>,
    /// the largest intensity with at least [`SWEEP_LIMIT_PCT`] % success, whatever the points
    /// below it did (equals `limit` when success falls monotonically)
    pub largest_holding: Option<f64>,
    /// the older figure: the largest `x` up to which every flight succeeded
    pub all_flights: Option<f64>,
}

/// The limits of `points` (any order; sorted by intensity here).
#[must_use]
pub fn sweep_limits(points: &[SweepPoint]) -> SweepLimits {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.intensity.total_cmp(&b.intensity));
    let contiguous = |pct: u64| p.iter().take_while(|q| q.holds(pct)).last().map(|q| q.intensity);
    SweepLimits {
        limit: contiguous(SWEEP_LIMIT_PCT),
        largest_holding: p.iter().rfind(|q| q.holds(SWEEP_LIMIT_PCT)).map(|q| q.intensity),
        all_flights: contiguous(100),
    }
}

/// The sweep points of controller `c` (sorted by intensity).
#[must_use]
pub fn sweep_points(rows: &[StudyRow], c: &str) -> Vec<SweepPoint> {
    points(rows, Part::Sweep, c)
}

/// The points of controller `c` in an intensity part (`Part::Sweep` or `Part::Ramp`; rows
/// without an intensity are skipped), sorted by intensity.
#[must_use]
pub fn points(rows: &[StudyRow], part: Part, c: &str) -> Vec<SweepPoint> {
    let mut by_x: BTreeMap<u64, SweepPoint> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.part == part && r.eval.controller == c) {
        let Some(x) = r.intensity else { continue };
        let p = by_x.entry(x.to_bits()).or_insert(SweepPoint { intensity: x, successes: 0, flights: 0 });
        p.flights += 1;
        p.successes += u64::from(r.eval.success);
    }
    let mut v: Vec<SweepPoint> = by_x.into_values().collect();
    v.sort_by(|a, b| a.intensity.total_cmp(&b.intensity));
    v
}

/// Attitude oscillation over the successful flights of one controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscillationSummary {
    /// successful flights
    pub flights: usize,
    /// largest attitude oscillation, rad/s (NaN when none)
    pub max: f64,
    /// 95th percentile (linear interpolation), rad/s (NaN when none)
    pub p95: f64,
    /// successful flights above [`OSCILLATION_LIMIT_RAD_S`]
    pub above_limit: usize,
}

/// The oscillation summary of the successful rows among `rows`.
#[must_use]
pub fn oscillation_summary(rows: &[&StudyRow]) -> OscillationSummary {
    let v: Vec<f64> = rows.iter().filter(|r| r.eval.success).map(|r| r.eval.attitude_osc).collect();
    OscillationSummary {
        flights: v.len(),
        max: super::report::quantile(&v, 1.0),
        p95: super::report::quantile(&v, 0.95),
        above_limit: v.iter().filter(|&&x| x > OSCILLATION_LIMIT_RAD_S).count(),
    }
}
