//! From study rows to Markdown tables and JSON, with the paper's figures beside ours.
//!
//! Every aggregate over flights is a **median** (success counts and rates aside); RMSE over a
//! part includes crashed flights' RMSE up to the crash only where said. The paper's numbers
//! (its `AirSim` setup, so we compare ratios, not metres) are in brackets: RMSE 8.42 m cascade
//! PID, 5.87 m MPC + fixed PID, 3.92 m hybrid; settling 3.15 s -> 2.47 s, rise 1.92 s ->
//! 1.42 s (MPC + fixed PID -> hybrid); DRR 0.92, +17.3 % over MPC + fixed PID; without the
//! Transformer +49 % RMSE; without the SMDOB +207 % attitude oscillation; urban canyon 98.5 %
//! success; stable within +-25 % parameter perturbation.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io;
use std::path::Path as FsPath;

use quadgain_control::log::FlightLog;

use super::analysis::{self, SWEEP_LIMIT_PCT};
use crate::output::{OutputError, OutputFolder};

use super::fly::StudyRow;
use super::Part;

/// z of a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval (95 %) of `k` successes in `n` trials, as `(low, high)`; `(0, 1)` for
/// `n = 0`.
#[must_use]
pub fn wilson_interval(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Linear-interpolated quantile `q` in `[0, 1]` of `v` (NaN when empty).
pub(crate) fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let pos = q * (s.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    s[lo] + (s[hi] - s[lo]) * (pos - lo as f64)
}

fn median(v: &[f64]) -> f64 {
    quantile(v, 0.5)
}

fn fmt(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

/// The RMSE distribution cells of the Monte Carlo and AQB tables: p5, p25, median, p75, p95
/// and max (m, 3 decimals), joined as table cells.
fn rmse_quantile_cells(v: &[f64]) -> String {
    [0.05, 0.25, 0.5, 0.75, 0.95, 1.0].map(|q| fmt(quantile(v, q), 3)).join(" | ")
}

fn ratio(a: f64, b: f64) -> String {
    if a.is_finite() && b.is_finite() && b != 0.0 {
        format!("{:.2}", a / b)
    } else {
        "-".into()
    }
}

/// A function that writes one part's tables.
type Section = fn(&Rows<'_>) -> String;

/// The tables of one study, by file name (`euroc.md`, ...), in report order.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// `(file name, Markdown)` pairs
    pub tables: Vec<(String, String)>,
}

struct Rows<'a> {
    rows: &'a [StudyRow],
    controllers: Vec<String>,
}

impl<'a> Rows<'a> {
    fn new(rows: &'a [StudyRow]) -> Self {
        let mut controllers: Vec<String> = Vec::new();
        for r in rows {
            if !controllers.contains(&r.eval.controller) {
                controllers.push(r.eval.controller.clone());
            }
        }
        Self { rows, controllers }
    }

    fn of(&self, part: Part, controller: &str) -> Vec<&'a StudyRow> {
        self.rows.iter().filter(|r| r.part == part && r.eval.controller == controller).collect()
    }

    fn has(&self, part: Part) -> bool {
        self.rows.iter().any(|r| r.part == part)
    }

    fn has_controller(&self, c: &str) -> bool {
        self.controllers.iter().any(|x| x == c)
    }

    /// the reference of the ablation ratios: `hybrid` when flown, else `hybrid-fixed`
    fn ablation_reference(&self) -> &'static str {
        if self.has_controller("hybrid") {
            "hybrid"
        } else {
            "hybrid-fixed"
        }
    }
}

fn med(rows: &[&StudyRow], g: impl Fn(&StudyRow) -> Option<f64>) -> f64 {
    median(&rows.iter().filter_map(|r| g(r)).collect::<Vec<_>>())
}

fn successes(rows: &[&StudyRow]) -> (u64, u64) {
    (rows.iter().filter(|r| r.eval.success).count() as u64, rows.len() as u64)
}

fn success_cell(rows: &[&StudyRow]) -> String {
    let (k, n) = successes(rows);
    let (lo, hi) = wilson_interval(k, n);
    format!("{k}/{n} ({:.1} %, {:.1}-{:.1})", 100.0 * k as f64 / n.max(1) as f64, 100.0 * lo, 100.0 * hi)
}

fn paper_rmse_ratio(c: &str) -> &'static str {
    match c {
        "cascade-pid" => " [1.43]",
        "mpc-pid" => " [1.00]",
        "hybrid" => " [0.67]",
        _ => "",
    }
}

fn euroc(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let scenarios: Vec<String> = {
        let mut v: Vec<String> = Vec::new();
        for r in t.rows.iter().filter(|r| r.part == Part::Euroc) {
            if !v.contains(&r.eval.scenario) {
                v.push(r.eval.scenario.clone());
            }
        }
        v
    };
    let _ = writeln!(s, "## Scenario table (part 1)\n");
    let _ = writeln!(s, "Medians over seeds per scenario; DRR from the calm twin (same seed, disturbances off).\n");
    let _ = writeln!(s, "| scenario | controller | success | RMSE [m] | RMSE [% path] | max err [m] | att. osc. [rad/s] | chattering [N m/s] | DRR |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for sc in &scenarios {
        for c in &t.controllers {
            let rs: Vec<&StudyRow> = t.of(Part::Euroc, c).into_iter().filter(|r| &r.eval.scenario == sc).collect();
            if rs.is_empty() {
                continue;
            }
            let (k, n) = successes(&rs);
            let _ = writeln!(
                s,
                "| {sc} | {c} | {k}/{n} | {} | {} | {} | {} | {} | {} |",
                fmt(med(&rs, |r| Some(r.eval.rmse_m)), 3),
                fmt(med(&rs, |r| r.eval.rmse_pct_path), 2),
                fmt(med(&rs, |r| Some(r.eval.max_err_m)), 3),
                fmt(med(&rs, |r| Some(r.eval.attitude_osc)), 3),
                fmt(med(&rs, |r| Some(r.eval.chattering)), 3),
                fmt(med(&rs, |r| r.eval.drr), 3),
            );
        }
    }
    let _ = writeln!(s, "\nOver all scenarios and seeds (medians; the paper's ratio in brackets):\n");
    let _ = writeln!(s, "| controller | success | RMSE [m] | RMSE / mpc-pid | RMSE [% path] |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    let base = med(&t.of(Part::Euroc, "mpc-pid"), |r| Some(r.eval.rmse_m));
    for c in &t.controllers {
        let rs = t.of(Part::Euroc, c);
        if rs.is_empty() {
            continue;
        }
        let (k, n) = successes(&rs);
        let m = med(&rs, |r| Some(r.eval.rmse_m));
        let _ = writeln!(s, "| {c} | {k}/{n} | {} | {}{} | {} |", fmt(m, 3), ratio(m, base), paper_rmse_ratio(c), fmt(med(&rs, |r| r.eval.rmse_pct_path), 2));
    }
    s
}

fn intensities(t: &Rows<'_>) -> Vec<f64> {
    let mut xs: Vec<f64> = t.rows.iter().filter(|r| r.part == Part::Sweep).filter_map(|r| r.intensity).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    xs
}

fn sweep(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let xs = intensities(t);
    let scenario = t.rows.iter().find(|r| r.part == Part::Sweep).map(|r| r.eval.scenario.clone()).unwrap_or_default();
    let _ = writeln!(s, "## Disturbance-intensity sweep (part 2)\n");
    let _ = writeln!(s, "`{scenario}` with its `intensity_scale` multiplied by x. Cells: successes/flights (success rate), median RMSE [m] of the successful flights (`-`: none succeeded).\n");
    let _ = write!(s, "| x |");
    for c in &t.controllers {
        let _ = write!(s, " {c} |");
    }
    let _ = write!(s, "\n|---|");
    for _ in &t.controllers {
        let _ = write!(s, "---|");
    }
    s.push('\n');
    for x in &xs {
        let _ = write!(s, "| {x} |");
        for c in &t.controllers {
            let rs: Vec<&StudyRow> = t.of(Part::Sweep, c).into_iter().filter(|r| r.intensity == Some(*x)).collect();
            let (k, n) = successes(&rs);
            let ok: Vec<&StudyRow> = rs.iter().copied().filter(|r| r.eval.success).collect();
            let _ = write!(s, " {k}/{n} ({}), {} |", pct(k, n), fmt(med(&ok, |r| Some(r.eval.rmse_m)), 3));
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "\n**Limit** = the largest x such that every sweep point up to and including x has at least {SWEEP_LIMIT_PCT} % success (`-`: not even the first point). Beside it, the largest x with at least {SWEEP_LIMIT_PCT} % success whatever the points below it did, and the older figure, the largest x up to which *every* flight succeeded.\n"
    );
    let _ = writeln!(s, "| controller | limit, >= {SWEEP_LIMIT_PCT} % up to x [x] | largest x with >= {SWEEP_LIMIT_PCT} % [x] | every flight up to x [x] |");
    let _ = writeln!(s, "|---|---|---|---|");
    for c in &t.controllers {
        let l = analysis::sweep_limits(&analysis::sweep_points(t.rows, c));
        let _ = writeln!(s, "| {c} | {} | {} | {} |", fmt_opt(l.limit), fmt_opt(l.largest_holding), fmt_opt(l.all_flights));
    }
    s.push_str(&paired_section(t, Part::Sweep, "intensity and seed"));
    s
}

/// `" a | b |"`: table cells, each followed by its bar.
fn cells<T: std::fmt::Display>(items: impl Iterator<Item = T>) -> String {
    items.fold(String::new(), |mut s, x| {
        let _ = write!(s, " {x} |");
        s
    })
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), |x| format!("{x}"))
}

fn fmt_p(p: f64) -> String {
    if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

fn pct(k: u64, n: u64) -> String {
    if n == 0 {
        "-".into()
    } else {
        format!("{:.1} %", 100.0 * k as f64 / n as f64)
    }
}

/// The controller every paired comparison is made against: alpha = 0.
const PAIR_REFERENCE: &str = "hybrid-fixed";
/// The learned controller whose paired failures are listed one by one.
const PAIR_LEARNED: &str = "hybrid";
/// Most paired failures listed by key in the Markdown (rows.json holds them all).
const MAX_LISTED: usize = 100;

fn list_failures(v: &[analysis::PairedFailure]) -> String {
    if v.is_empty() {
        return "none".into();
    }
    let mut items: Vec<String> = v
        .iter()
        .take(MAX_LISTED)
        .map(|f| {
            let key = match (f.draw, f.intensity) {
                (Some(d), _) => format!("d{d}"),
                (None, Some(x)) => format!("{} (x{x})", f.id.rsplit('/').next().unwrap_or("")),
                (None, None) => f.id.clone(),
            };
            let why = f.crash.map_or("failed", |c| analysis::CRASH_REASONS.iter().find(|(r, _)| *r == c).map_or("failed", |(_, n)| n));
            format!("{key} ({}, {why})", f.scenario)
        })
        .collect();
    if v.len() > MAX_LISTED {
        items.push(format!("... and {} more (rows.json)", v.len() - MAX_LISTED));
    }
    items.join(", ")
}

/// Paired outcomes of every controller against [`PAIR_REFERENCE`] over `part`, then the
/// learned hybrid's failures where alpha = 0 flew (and the reverse) one by one.
fn paired_section(t: &Rows<'_>, part: Part, what: &str) -> String {
    let mut s = String::new();
    if !t.has_controller(PAIR_REFERENCE) {
        return s;
    }
    let _ = writeln!(s, "\nPaired against `{PAIR_REFERENCE}` (alpha = 0): each flight of a controller is matched with `{PAIR_REFERENCE}`'s flight of the same {what}.\n");
    let _ = writeln!(s, "| controller | pairs | failed where {PAIR_REFERENCE} flew | flew where {PAIR_REFERENCE} failed | both failed | McNemar p |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for c in t.controllers.iter().filter(|c| c.as_str() != PAIR_REFERENCE) {
        let p = analysis::paired_comparison(t.rows, part, c, PAIR_REFERENCE);
        if p.pairs == 0 {
            continue;
        }
        let _ = writeln!(s, "| {c} | {} | {} | {} | {} | {} |", p.pairs, p.a_failed_b_flew.len(), p.b_failed_a_flew.len(), p.both_failed, fmt_p(p.mcnemar_p()));
    }
    let _ = writeln!(s, "\nMcNemar p: the exact two-sided test on the two discordant columns; a small p says the controller fails more (or less) often than alpha = 0 on these draws, a large one that the two fail on different draws about equally often. Near a controller's limit a change of alpha as small as +-0.01 already flips some outcomes both ways (benchmarks/RESULTS.md, issue 19).");
    if t.has_controller(PAIR_LEARNED) {
        let p = analysis::paired_comparison(t.rows, part, PAIR_LEARNED, PAIR_REFERENCE);
        let _ = writeln!(s, "\n`{PAIR_LEARNED}` failed where `{PAIR_REFERENCE}` flew ({}): {}\n", p.a_failed_b_flew.len(), list_failures(&p.a_failed_b_flew));
        let _ = writeln!(s, "`{PAIR_REFERENCE}` failed where `{PAIR_LEARNED}` flew ({}): {}", p.b_failed_a_flew.len(), list_failures(&p.b_failed_a_flew));
    }
    s
}

/// The limit of the summary: see [`analysis::SweepLimits::limit`].
fn sweep_limit(t: &Rows<'_>, c: &str) -> Option<f64> {
    analysis::sweep_limits(&analysis::sweep_points(t.rows, c)).limit
}

fn monte_carlo(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let mc: Vec<&StudyRow> = t.rows.iter().filter(|r| r.part == Part::MonteCarlo).collect();
    let mut scenarios: Vec<String> = Vec::new();
    for r in &mc {
        if !scenarios.contains(&r.eval.scenario) {
            scenarios.push(r.eval.scenario.clone());
        }
    }
    let draws = {
        let mut d: Vec<u64> = mc.iter().filter_map(|r| r.draw).collect();
        d.sort_unstable();
        d.dedup();
        d.len()
    };
    let _ = writeln!(s, "## Parameter Monte Carlo (part 3)\n");
    let _ = writeln!(
        s,
        "{draws} draws; draw d flies scenario d mod {} of {} (each to the end of its path unless the spec caps `monte_carlo.duration_s`), with mass, inertia, k_f and k_m each scaled by its own factor, uniform in the spec's range (`spec.json`); every controller flies the same draws. Success with its Wilson 95 % interval; RMSE quantiles over all flights [m]. Paper: stable within +-25 %.\n",
        scenarios.len(),
        scenarios.iter().map(|x| format!("`{x}`")).collect::<Vec<_>>().join(", "),
    );
    let _ = writeln!(s, "| controller | success (rate, Wilson 95 %) | RMSE p5 | p25 | median | p75 | p95 | max |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    let controllers: Vec<&String> = t.controllers.iter().filter(|c| !t.of(Part::MonteCarlo, c).is_empty()).collect();
    for c in &controllers {
        let rs = t.of(Part::MonteCarlo, c);
        let v: Vec<f64> = rs.iter().map(|r| r.eval.rmse_m).collect();
        let _ = writeln!(s, "| {c} | {} | {} |", success_cell(&rs), rmse_quantile_cells(&v));
    }
    // per scenario
    let _ = writeln!(s, "\nSuccess per scenario (successes/flights):\n");
    let _ = writeln!(s, "| controller |{}", cells(scenarios.iter()));
    let _ = writeln!(s, "|---|{}", "---|".repeat(scenarios.len()));
    for c in &controllers {
        let rs = t.of(Part::MonteCarlo, c);
        let _ = write!(s, "| {c} |");
        for sc in &scenarios {
            let of: Vec<&StudyRow> = rs.iter().copied().filter(|r| &r.eval.scenario == sc).collect();
            let (k, n) = successes(&of);
            let _ = write!(s, " {k}/{n} |");
        }
        s.push('\n');
    }
    // by crash reason
    let _ = writeln!(s, "\nFailures by crash reason:\n");
    let _ = writeln!(s, "| controller | failures |{}", cells(analysis::CRASH_REASONS.iter().map(|(_, n)| n)));
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(analysis::CRASH_REASONS.len()));
    for c in &controllers {
        let rs = t.of(Part::MonteCarlo, c);
        let failed: Vec<&StudyRow> = rs.iter().copied().filter(|r| !r.eval.success).collect();
        let _ = write!(s, "| {c} | {} |", failed.len());
        for (reason, _) in analysis::CRASH_REASONS {
            let _ = write!(s, " {} |", failed.iter().filter(|r| r.eval.crash == Some(reason)).count());
        }
        s.push('\n');
    }
    // by region
    for (title, get) in [
        ("torque effectiveness c = k_f / J", (|r: &StudyRow| r.torque_effectiveness) as fn(&StudyRow) -> Option<f64>),
        ("thrust effectiveness k_f / m", |r: &StudyRow| r.thrust_effectiveness),
    ] {
        let _ = writeln!(s, "\nFailures by {title} (factors relative to the model's; bins [lo, hi)). Cells: failures/flights of the draws in the bin.\n");
        let _ = writeln!(s, "| controller |{}", cells((0..analysis::EFFECTIVENESS_BINS).map(analysis::effectiveness_bin_label)));
        let _ = writeln!(s, "|---|{}", "---|".repeat(analysis::EFFECTIVENESS_BINS));
        for c in &controllers {
            let mut bins = [(0u64, 0u64); analysis::EFFECTIVENESS_BINS];
            for r in t.of(Part::MonteCarlo, c) {
                let Some(x) = get(r) else { continue };
                let b = &mut bins[analysis::effectiveness_bin(x)];
                b.1 += 1;
                b.0 += u64::from(!r.eval.success);
            }
            let _ = writeln!(s, "| {c} |{}", cells(bins.iter().map(|(f, n)| format!("{f}/{n}"))));
        }
    }
    // oscillation
    let _ = writeln!(s, "\nAttitude oscillation of the successful flights (a limit cycle that does not crash shows here):\n");
    let _ = writeln!(s, "| controller | successes | max [rad/s] | p95 [rad/s] | above {:.1} rad/s |", analysis::OSCILLATION_LIMIT_RAD_S);
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in &controllers {
        let o = analysis::oscillation_summary(&t.of(Part::MonteCarlo, c));
        let _ = writeln!(s, "| {c} | {} | {} | {} | {} |", o.flights, fmt(o.max, 3), fmt(o.p95, 3), o.above_limit);
    }
    s.push_str(&paired_section(t, Part::MonteCarlo, "draw"));
    s
}

fn urban(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let scenario = t.rows.iter().find(|r| r.part == Part::UrbanCanyon).map(|r| r.eval.scenario.clone()).unwrap_or_default();
    let _ = writeln!(s, "## Urban canyon (part 4)\n");
    let _ = writeln!(s, "`{scenario}` (`urban_canyon` is issue 20's calibration, `urban_canyon_v1` the canyon before it: docs/MODEL.md). Success = no crash and no geofence breach. Paper: 98.5 % for the hybrid.\n");
    let _ = writeln!(s, "| controller | success (rate, Wilson 95 %) | median RMSE [m] | paper |");
    let _ = writeln!(s, "|---|---|---|---|");
    for c in &t.controllers {
        let rs = t.of(Part::UrbanCanyon, c);
        if rs.is_empty() {
            continue;
        }
        let paper = if c == "hybrid" { "98.5 %" } else { "-" };
        let _ = writeln!(s, "| {c} | {} | {} | {paper} |", success_cell(&rs), fmt(med(&rs, |r| Some(r.eval.rmse_m)), 3));
    }
    s.push_str(&paired_section(t, Part::UrbanCanyon, "seed"));
    s
}

fn step(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Position step (part 5)\n");
    let _ = writeln!(s, "Rise 10-90 %, settling into the 5 % band, medians over seeds; ratios against mpc-pid (paper, hybrid vs MPC + fixed PID: rise 1.42/1.92 = 0.74, settling 2.47/3.15 = 0.78).\n");
    let _ = writeln!(s, "| controller | rise [s] | settling [s] | overshoot [%] | rise / mpc-pid | settling / mpc-pid |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    let base = t.of(Part::Step, "mpc-pid");
    let (br, bs) = (med(&base, |r| r.eval.rise_time_s), med(&base, |r| r.eval.settling_time_s));
    for c in &t.controllers {
        let rs = t.of(Part::Step, c);
        if rs.is_empty() {
            continue;
        }
        let (rise, settle) = (med(&rs, |r| r.eval.rise_time_s), med(&rs, |r| r.eval.settling_time_s));
        let (pr, ps) = if c == "hybrid" { (" [0.74]", " [0.78]") } else if c == "mpc-pid" { (" [1.00]", " [1.00]") } else { ("", "") };
        let _ = writeln!(
            s,
            "| {c} | {} | {} | {} | {}{pr} | {}{ps} |",
            fmt(rise, 2),
            fmt(settle, 2),
            fmt(med(&rs, |r| r.eval.overshoot_pct), 1),
            ratio(rise, br),
            ratio(settle, bs),
        );
    }
    s
}

fn metrics(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let reference = t.ablation_reference();
    let _ = writeln!(s, "## DRR, attitude oscillation, chattering and the ablations (part 6)\n");
    let _ = writeln!(s, "From the scenario table's flights (medians over scenarios and seeds).\n");
    let _ = writeln!(s, "| controller | DRR | DRR / mpc-pid | att. osc. [rad/s] | chattering [N m/s] |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    let base = med(&t.of(Part::Euroc, "mpc-pid"), |r| r.eval.drr);
    for c in &t.controllers {
        let rs = t.of(Part::Euroc, c);
        if rs.is_empty() {
            continue;
        }
        let drr = med(&rs, |r| r.eval.drr);
        let paper = if c == "hybrid" { " [0.92]" } else { "" };
        let paper_ratio = if c == "hybrid" { " [1.17]" } else { "" };
        let _ = writeln!(
            s,
            "| {c} | {}{paper} | {}{paper_ratio} | {} | {} |",
            fmt(drr, 3),
            ratio(drr, base),
            fmt(med(&rs, |r| Some(r.eval.attitude_osc)), 3),
            fmt(med(&rs, |r| Some(r.eval.chattering)), 3),
        );
    }
    let ref_rows = t.of(Part::Euroc, reference);
    let (ref_rmse, ref_osc) = (med(&ref_rows, |r| Some(r.eval.rmse_m)), med(&ref_rows, |r| Some(r.eval.attitude_osc)));
    let _ = writeln!(s, "\nAblations against `{reference}`{}:\n", if reference == "hybrid" { "" } else { " (no regulator was given: `hybrid` did not fly and the ablations fly alpha = 0, so they are compared with the fixed-gain hybrid)" });
    let _ = writeln!(s, "| ablation | RMSE / {reference} | att. osc. / {reference} | paper |");
    let _ = writeln!(s, "|---|---|---|---|");
    for (c, paper) in [
        ("hybrid-fixed", "no Transformer: RMSE x1.49"),
        ("hybrid-no-smdob", "no SMDOB: att. osc. x3.07"),
        ("hybrid-no-hinf", "no H-infinity: not given"),
    ] {
        if c == reference {
            continue;
        }
        let rs = t.of(Part::Euroc, c);
        if rs.is_empty() {
            continue;
        }
        let _ = writeln!(
            s,
            "| {c} | {} | {} | {paper} |",
            ratio(med(&rs, |r| Some(r.eval.rmse_m)), ref_rmse),
            ratio(med(&rs, |r| Some(r.eval.attitude_osc)), ref_osc),
        );
    }
    s
}

fn aqb(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let rows: Vec<&StudyRow> = t.rows.iter().filter(|r| r.part == Part::Aqb).collect();
    let draws = {
        let mut d: Vec<u64> = rows.iter().filter_map(|r| r.draw).collect();
        d.sort_unstable();
        d.dedup();
        d.len()
    };
    let scenario = rows.first().map(|r| r.eval.scenario.clone()).unwrap_or_default();
    let _ = writeln!(s, "## AdaptiveQuadBench randomisation (part 7)\n");
    let _ = writeln!(
        s,
        "{draws} draws on `{scenario}`, each with its own mass, inertia, k_f, k_m factors, rotor efficiencies, payload and mean wind with Dryden turbulence (by default AdaptiveQuadBench's preset: factors in 1 +- 10 %, each rotor's efficiency in 1 +- 30 %, a payload of 0-50 % of the mass, 0-3 m/s in a random direction; `spec.json` gives the ranges flown, rows.json each draw, docs/MODEL.md how they map onto our plant); every controller flies the same draws. Success with its Wilson 95 % interval; RMSE quantiles over all flights [m].\n"
    );
    let _ = writeln!(s, "| controller | success (rate, Wilson 95 %) | RMSE p5 | p25 | median | p75 | p95 | max |{}", cells(analysis::CRASH_REASONS.iter().map(|(_, n)| n)));
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|{}", "---|".repeat(analysis::CRASH_REASONS.len()));
    for c in &t.controllers {
        let rs = t.of(Part::Aqb, c);
        if rs.is_empty() {
            continue;
        }
        let v: Vec<f64> = rs.iter().map(|r| r.eval.rmse_m).collect();
        let failed: Vec<&&StudyRow> = rs.iter().filter(|r| !r.eval.success).collect();
        let _ = writeln!(
            s,
            "| {c} | {} | {} |{}",
            success_cell(&rs),
            rmse_quantile_cells(&v),
            cells(analysis::CRASH_REASONS.iter().map(|(reason, _)| failed.iter().filter(|r| r.eval.crash == Some(*reason)).count())),
        );
    }
    s.push_str(&paired_section(t, Part::Aqb, "draw"));
    s
}

/// The ramp result of controller `c` (see [`super::ramp::ramp_to_failure`]).
fn ramp_result(t: &Rows<'_>, c: &str) -> super::ramp::RampResult {
    super::ramp::ramp_to_failure(&analysis::points(t.rows, Part::Ramp, c))
}

/// `"(a, b]"`, `"< a"` or `"> b"`.
fn ramp_cell(r: super::ramp::RampResult) -> String {
    match (r.holds_to, r.fails_at) {
        (Some(a), Some(b)) => format!("({a}, {b}]"),
        (None, Some(b)) => format!("< {b}"),
        (Some(a), None) => format!("> {a}"),
        (None, None) => "-".into(),
    }
}

fn ramp(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let scenario = t.rows.iter().find(|r| r.part == Part::Ramp).map(|r| r.eval.scenario.clone()).unwrap_or_default();
    let _ = writeln!(s, "## Ramp to failure (part 8)\n");
    let _ = writeln!(
        s,
        "`{scenario}` with its `intensity_scale` multiplied by x, as in the sweep; per controller a bisection over x, every point flown with the same seeds. A point holds when at least {SWEEP_LIMIT_PCT} % of its flights succeed (the sweep's test). **Ramp to failure** `(a, b]`: every point flown up to a holds, b (the next point flown) does not, so success drops below {SWEEP_LIMIT_PCT} % between them; `> a`: the bracket's top holds; `< b`: its bottom fails.\n"
    );
    let _ = writeln!(s, "| controller | ramp to failure [x] | resolution [x] | seeds per point | points flown (x: successes/flights) |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for c in &t.controllers {
        let points = analysis::points(t.rows, Part::Ramp, c);
        if points.is_empty() {
            continue;
        }
        let r = super::ramp::ramp_to_failure(&points);
        let seeds = points.iter().map(|p| p.flights).max().unwrap_or(0);
        let list: Vec<String> = points.iter().map(|p| format!("{}: {}/{}", p.intensity, p.successes, p.flights)).collect();
        let _ = writeln!(s, "| {c} | {} | {} | {seeds} | {} |", ramp_cell(r), r.width().map_or_else(|| "-".into(), |w| format!("{w}")), list.join(", "));
    }
    s.push_str(&paired_section(t, Part::Ramp, "intensity and seed (only the points both bisections flew)"));
    s
}

fn summary(t: &Rows<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Summary\n");
    let _ = writeln!(s, "Medians; the paper's figure in brackets where it gives one. RMSE: the scenario table; sweep limit: the largest intensity factor x such that every sweep point up to x has at least {SWEEP_LIMIT_PCT} % success (sweep.md gives the older all-flights figure too); Monte Carlo: success rate with its Wilson 95 % interval; urban canyon and AQB: success rates; ramp to failure: the interval of x in which success drops below {SWEEP_LIMIT_PCT} % (ramp.md); step: settling time.\n");
    let _ = writeln!(s, "| controller | RMSE [m] | RMSE / mpc-pid | sweep limit, >= {SWEEP_LIMIT_PCT} % [x] | ramp to failure [x] | Monte Carlo success (Wilson 95 %) | urban canyon success | AQB success | settling [s] | DRR |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let base = med(&t.of(Part::Euroc, "mpc-pid"), |r| Some(r.eval.rmse_m));
    let rate = |rs: &[&StudyRow]| {
        let (k, n) = successes(rs);
        if n == 0 {
            "-".to_string()
        } else {
            format!("{:.1} %", 100.0 * k as f64 / n as f64)
        }
    };
    let mc_rate = |rs: &[&StudyRow]| {
        let (k, n) = successes(rs);
        if n == 0 {
            "-".to_string()
        } else {
            let (lo, hi) = wilson_interval(k, n);
            format!("{:.1} % ({:.1}-{:.1})", 100.0 * k as f64 / n as f64, 100.0 * lo, 100.0 * hi)
        }
    };
    for c in &t.controllers {
        let eu = t.of(Part::Euroc, c);
        let m = med(&eu, |r| Some(r.eval.rmse_m));
        let urban_paper = if c == "hybrid" { " [98.5 %]" } else { "" };
        let settle_paper = match c.as_str() {
            "hybrid" => " [2.47]",
            "mpc-pid" => " [3.15]",
            _ => "",
        };
        let drr_paper = if c == "hybrid" { " [0.92]" } else { "" };
        let mc_paper = if c == "hybrid" { " [stable]" } else { "" };
        let _ = writeln!(
            s,
            "| {c} | {} | {}{} | {} | {} | {}{mc_paper} | {}{urban_paper} | {} | {}{settle_paper} | {}{drr_paper} |",
            fmt(m, 3),
            ratio(m, base),
            paper_rmse_ratio(c),
            sweep_limit(t, c).map_or_else(|| "-".into(), |x| format!("{x:.1}")),
            ramp_cell(ramp_result(t, c)),
            mc_rate(&t.of(Part::MonteCarlo, c)),
            rate(&t.of(Part::UrbanCanyon, c)),
            rate(&t.of(Part::Aqb, c)),
            fmt(med(&t.of(Part::Step, c), |r| r.eval.settling_time_s), 2),
            fmt(med(&eu, |r| r.eval.drr), 3),
        );
    }
    s
}

impl Report {
    /// The tables of `rows` (parts without rows are left out; `summary.md` always).
    #[must_use]
    pub fn from_rows(rows: &[StudyRow]) -> Self {
        let t = Rows::new(rows);
        let mut tables = vec![("summary.md".to_string(), summary(&t))];
        let parts: [(Part, &str, Section); 5] = [
            (Part::Euroc, "euroc.md", euroc),
            (Part::Sweep, "sweep.md", sweep),
            (Part::MonteCarlo, "monte_carlo.md", monte_carlo),
            (Part::UrbanCanyon, "urban_canyon.md", urban),
            (Part::Step, "step.md", step),
        ];
        for (part, name, f) in parts {
            if t.has(part) {
                tables.push((name.to_string(), f(&t)));
            }
        }
        if t.has(Part::Euroc) {
            tables.push(("metrics.md".to_string(), metrics(&t)));
        }
        let later: [(Part, &str, Section); 2] = [(Part::Aqb, "aqb.md", aqb), (Part::Ramp, "ramp.md", ramp)];
        for (part, name, f) in later {
            if t.has(part) {
                tables.push((name.to_string(), f(&t)));
            }
        }
        Self { tables }
    }

    /// Every table, one after the other.
    #[must_use]
    pub fn markdown(&self) -> String {
        self.tables.iter().map(|(_, m)| m.as_str()).collect::<Vec<_>>().join("\n")
    }
}

/// A trace's file name: the id with `/` as `__` (ids hold only names, digits and `.`).
#[must_use]
pub fn trace_file_name(id: &str) -> String {
    format!("{}.csv", id.replace('/', "__"))
}

/// Every table file a report can hold (`summary.md`, one per part, `metrics.md`,
/// `report.md`), whether or not a given report writes it.
pub const TABLE_FILES: [&str; 10] = [
    "summary.md",
    "euroc.md",
    "sweep.md",
    "monte_carlo.md",
    "urban_canyon.md",
    "step.md",
    "metrics.md",
    "aqb.md",
    "ramp.md",
    "report.md",
];

/// Write `rows.json`, every table (`*.md`, `report.md` with all of them) and the traces
/// (`traces/<id>.csv`, `FlightLog` CSV columns, plus `traces/index.json` mapping each file to
/// its job id, part, scenario and controller) into the locked folder `out`. Each file is
/// written atomically and none replaces an input of `out` (see [`crate::output`]); tables of
/// parts this report does not have and traces it does not list, left by an earlier run, are
/// removed, so that the folder holds one consistent set.
///
/// # Errors
/// A file cannot be written (the error names it).
pub fn write_report(rows: &[StudyRow], traces: &[(String, FlightLog)], out: &OutputFolder) -> Result<Report, OutputError> {
    let report = Report::from_rows(rows);
    let json = |path: &str, e: serde_json::Error| OutputError::Io { path: out.path().join(path), source: io::Error::other(e) };
    out.write("rows.json", serde_json::to_string_pretty(rows).map_err(|e| json("rows.json", e))?.as_bytes())?;
    for (name, md) in &report.tables {
        out.write(name, md.as_bytes())?;
    }
    out.write("report.md", report.markdown().as_bytes())?;
    for stale in TABLE_FILES {
        if stale != "report.md" && !report.tables.iter().any(|(n, _)| n == stale) {
            out.remove_stale(stale)?;
        }
    }
    let dir = out.path().join("traces");
    let written: Vec<String> = traces.iter().map(|(id, _)| trace_file_name(id)).collect();
    if !traces.is_empty() {
        out.subfolder("traces")?;
        let mut index = Vec::new();
        for ((id, log), file) in traces.iter().zip(&written) {
            out.file(FsPath::new("traces").join(file))?.commit(|mut w| log.write_csv(&mut w))?;
            let row = rows.iter().find(|r| &r.id == id);
            let mut entry = BTreeMap::new();
            entry.insert("file", file.clone());
            entry.insert("id", id.clone());
            if let Some(r) = row {
                entry.insert("part", r.part.name().to_string());
                entry.insert("scenario", r.eval.scenario.clone());
                entry.insert("controller", r.eval.controller.clone());
            }
            index.push(entry);
        }
        let text = serde_json::to_string_pretty(&index).map_err(|e| json("traces/index.json", e))?;
        out.write(FsPath::new("traces").join("index.json"), text.as_bytes())?;
    }
    // traces of an earlier run into this folder (the study writes only `*.csv` and
    // `index.json` there)
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for e in entries.filter_map(Result::ok) {
            let name = e.file_name().to_string_lossy().into_owned();
            // the study's own names are lower case (`trace_file_name`)
            #[allow(clippy::case_sensitive_file_extension_comparisons)]
            let stale_csv = name.ends_with(".csv") && !written.contains(&name);
            if stale_csv || (traces.is_empty() && name == "index.json") {
                out.remove_stale(FsPath::new("traces").join(&name))?;
            }
        }
    }
    Ok(report)
}
