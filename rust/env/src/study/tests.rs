//! Unit tests of the spec expansion, the Monte Carlo draws and scenario assignment, the
//! report's analysis (regions, pairs, the sweep limit) and a tiny end-to-end study.
use std::collections::HashSet;

use quadgain_control::flight::CrashReason;

use super::analysis::{self, PairedComparison, SweepPoint};
use super::*;

fn tiny() -> StudySpec {
    StudySpec {
        controllers: vec!["cascade-pid".into(), "mpc-pid".into()],
        euroc: EurocSpec { scenarios: vec!["MH_01_easy".into(), "V1_01_easy".into()], seeds: 2 },
        sweep: SweepSpec { intensities: vec![0.0, 4.0], seeds: 1, ..SweepSpec::default() },
        monte_carlo: MonteCarloSpec { flights: 5, ..MonteCarloSpec::default() },
        urban_canyon: SeedsSpec { scenario: "urban_canyon".into(), seeds: 3 },
        step: SeedsSpec { scenario: "step".into(), seeds: 1 },
        aqb: AqbSpec { flights: 2, ..AqbSpec::default() },
        ..StudySpec::default()
    }
}

fn spec_json(text: &str) -> Result<StudySpec, StudyError> {
    StudySpec::from_json_str(text, "spec.json")
}

#[test]
fn plan_counts_and_unique_ids() {
    let jobs = tiny().plan().expect("plan");
    // 2 controllers x (2 scenarios x 2 seeds + 2 intensities x 1 + 5 draws + 3 + 1 + 2 AQB draws);
    // the ramp is adaptive and not planned
    assert_eq!(jobs.len(), 2 * (4 + 2 + 5 + 3 + 1 + 2), "job count");
    let ids: HashSet<&str> = jobs.iter().map(|j| j.id.as_str()).collect();
    assert_eq!(ids.len(), jobs.len(), "ids are unique");
    for (part, n) in [(Part::Euroc, 8), (Part::Sweep, 4), (Part::MonteCarlo, 10), (Part::UrbanCanyon, 6), (Part::Step, 2), (Part::Aqb, 4), (Part::Ramp, 0)] {
        assert_eq!(jobs.iter().filter(|j| j.part == part).count(), n, "jobs of {part:?}");
    }
    assert_eq!(jobs[0].id, "euroc/MH_01_easy/cascade-pid/s0");
    assert!(jobs.iter().any(|j| j.id == "sweep/V2_03_difficult/x4/mpc-pid/s0"), "sweep id");
    // draw 4 of the five EuRoC scenarios flies the fifth
    assert!(jobs.iter().any(|j| j.id == "monte_carlo/V2_03_difficult/d4/cascade-pid"), "monte carlo id");
    assert!(jobs.iter().any(|j| j.id == "aqb/aqb_circle/d1/mpc-pid"), "aqb id");
    // traces: per controller, the last euroc scenario and the step
    assert_eq!(jobs.iter().filter(|j| j.trace).count(), 4, "traced jobs");
}

#[test]
fn plan_is_deterministic_and_serialisable() {
    let a = tiny().plan().expect("plan");
    let b = tiny().plan().expect("plan");
    assert_eq!(a, b, "same spec, same jobs");
    let text = serde_json::to_string(&a[3]).expect("serialise");
    let back: FlightJob = serde_json::from_str(&text).expect("deserialise");
    assert_eq!(back, a[3], "a job round-trips through JSON");
}

#[test]
fn sweep_scales_intensity() {
    let jobs = tiny().plan().expect("plan");
    let base = Scenario::builtin("V2_03_difficult").expect("builtin").disturbance.intensity_scale;
    for j in jobs.iter().filter(|j| j.part == Part::Sweep) {
        let x = j.intensity.expect("sweep coordinate");
        assert!((j.scenario.disturbance.intensity_scale - base * x).abs() < 1e-12, "{}", j.id);
    }
}

#[test]
fn monte_carlo_draws_within_range_and_paired() {
    let spec = StudySpec { monte_carlo: MonteCarloSpec { flights: 300, ..MonteCarloSpec::default() }, ..tiny() };
    let jobs = spec.plan().expect("plan");
    let mc: Vec<&FlightJob> = jobs.iter().filter(|j| j.part == Part::MonteCarlo).collect();
    assert_eq!(mc.len(), 600);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for j in &mc {
        let p = j.perturbation.expect("drawn factors");
        assert_eq!(j.scenario.perturbation, p, "the scenario flies the drawn factors");
        for f in [p.mass_scale, p.inertia_scale, p.kf_scale, p.km_scale] {
            assert!((0.75..=1.25).contains(&f), "factor {f} of {} within +-25 %", j.id);
            lo = lo.min(f);
            hi = hi.max(f);
        }
    }
    // 1200 uniform draws on [0.75, 1.25] reach within 0.01 of both ends
    assert!(lo < 0.76 && hi > 1.24, "draws span the range: {lo}..{hi}");
    // every controller flies the same draw d
    for d in 0..300 {
        let ps: Vec<_> = mc.iter().filter(|j| j.draw == Some(d)).map(|j| j.perturbation).collect();
        assert_eq!(ps.len(), 2);
        assert_eq!(ps[0], ps[1], "draw {d} is paired");
    }
    // a draw depends only on (seed, index)
    assert_eq!(monte_carlo_factors(2500, 7, 0.25), mc.iter().find(|j| j.draw == Some(7)).and_then(|j| j.perturbation).expect("draw 7"));
}

#[test]
fn wilson_interval_known_values() {
    // Wilson score interval, z = 1.96: 8/10 -> (0.4902, 0.9433) (the textbook example), 197/200 -> (0.9568, 0.9949)
    let (lo, hi) = wilson_interval(8, 10);
    assert!((lo - 0.490_162).abs() < 1e-5 && (hi - 0.943_318).abs() < 1e-5, "8/10: {lo} {hi}");
    let (lo, hi) = wilson_interval(197, 200);
    assert!((lo - 0.956_834).abs() < 1e-5 && (hi - 0.994_886).abs() < 1e-5, "197/200: {lo} {hi}");
    let (lo, hi) = wilson_interval(0, 10);
    assert!(lo.abs() < 1e-12 && (hi - 0.277_533).abs() < 1e-5, "0/10: {lo} {hi}");
}

#[test]
fn empty_controllers_mean_every_kind() {
    let kinds = StudySpec::default().controller_kinds().expect("kinds");
    assert_eq!(kinds, quadgain_control::ControllerKind::ALL.to_vec());
}

#[test]
fn bad_specs_name_the_field() {
    let e = StudySpec::from_json_str(r#"{"sweep": {"intensitys": [1]}}"#, "spec.json").expect_err("unknown field");
    assert!(e.to_string().contains("intensitys") && e.to_string().contains("spec.json"), "{e}");
    let spec = StudySpec { sweep: SweepSpec { intensities: vec![1.0, -2.0], ..SweepSpec::default() }, ..tiny() };
    let e = spec.plan().expect_err("negative intensity");
    assert!(e.to_string().contains("sweep.intensities[1]"), "{e}");
    let spec = StudySpec { euroc: EurocSpec { scenarios: vec!["nope".into()], seeds: 1 }, ..tiny() };
    let e = spec.plan().expect_err("unknown scenario");
    assert!(e.to_string().contains("euroc.scenarios[0]") && e.to_string().contains("nope"), "{e}");
    let spec = StudySpec { controllers: vec!["pid".into()], ..tiny() };
    assert!(spec.plan().expect_err("unknown controller").to_string().contains("cascade-pid"));
    let spec = StudySpec { monte_carlo: MonteCarloSpec { range: 1.5, ..MonteCarloSpec::default() }, ..tiny() };
    assert!(spec.plan().expect_err("range").to_string().contains("monte_carlo.range"));
}

#[test]
fn quick_is_smaller_than_default() {
    let q = StudySpec::quick().plan().expect("quick").len();
    let d = StudySpec::default().plan().expect("default").len();
    assert!(q < d, "quick {q} < default {d}");
}

#[test]
fn monte_carlo_draw_d_flies_scenario_d_mod_n_at_full_length() {
    let spec = StudySpec { monte_carlo: MonteCarloSpec { flights: 12, ..MonteCarloSpec::default() }, ..tiny() };
    let jobs = spec.plan().expect("plan");
    let mc: Vec<&FlightJob> = jobs.iter().filter(|j| j.part == Part::MonteCarlo).collect();
    assert_eq!(mc.len(), 24, "12 draws x 2 controllers");
    for j in &mc {
        let d = j.draw.expect("draw");
        let base = Scenario::builtin(EUROC[(d % 5) as usize]).expect("builtin");
        assert_eq!(j.scenario.name, base.name, "draw {d} flies EUROC[{d} mod 5]");
        assert_eq!(j.scenario.duration_s, None, "{}: no cap, the whole path", j.id);
        assert_eq!(j.scenario.path, base.path, "{}: the scenario's own path", j.id);
        assert_eq!(j.seed, base.seed + d, "{}: flight seed = scenario seed + draw", j.id);
    }
    // 1000 draws: 200 per scenario
    let full = StudySpec { controllers: vec!["se3".into()], ..StudySpec::full() }.plan().expect("full");
    for name in EUROC {
        let n = full.iter().filter(|j| j.part == Part::MonteCarlo && j.scenario.name == name).count();
        assert_eq!(n, 200, "{name}");
    }
}

#[test]
fn monte_carlo_cap_and_older_single_scenario_form() {
    let spec = spec_json(r#"{"monte_carlo": {"scenario": "V1_02_medium", "flights": 3, "duration_s": 10.0}}"#).expect("older form");
    assert_eq!(spec.monte_carlo.scenario_names().expect("names"), vec!["V1_02_medium".to_string()]);
    let spec = StudySpec { controllers: vec!["se3".into()], ..spec };
    let jobs = spec.plan().expect("plan");
    let mc: Vec<&FlightJob> = jobs.iter().filter(|j| j.part == Part::MonteCarlo).collect();
    assert_eq!(mc.len(), 3);
    assert!(mc.iter().all(|j| j.scenario.name == "V1_02_medium" && j.scenario.duration_s == Some(10.0)), "every draw on the one scenario, capped");
    // the list form, two entries, alternate
    let spec = spec_json(r#"{"controllers": ["se3"], "monte_carlo": {"scenarios": ["V1_01_easy", "step"], "flights": 4}}"#).expect("list form");
    let names: Vec<String> = spec.plan().expect("plan").into_iter().filter(|j| j.part == Part::MonteCarlo).map(|j| j.scenario.name).collect();
    assert_eq!(names, ["V1_01_easy", "step", "V1_01_easy", "step"]);
}

#[test]
fn spec_json_round_trips_and_defaults_fly_the_five_scenarios() {
    for spec in [StudySpec::default(), StudySpec::quick(), StudySpec::full()] {
        let text = serde_json::to_string(&spec).expect("serialise");
        assert_eq!(spec_json(&text).expect("parse back"), spec, "{text}");
    }
    let spec = spec_json(r#"{"monte_carlo": {"flights": 7}}"#).expect("partial");
    assert_eq!(spec.monte_carlo.scenario_names().expect("names"), EUROC.map(String::from).to_vec());
    assert_eq!((spec.monte_carlo.flights, spec.monte_carlo.duration_s, spec.monte_carlo.range), (7, None, 0.25));
    assert_eq!(StudySpec::default().monte_carlo.flights, DEFAULT_MONTE_CARLO_DRAWS);
    let full = StudySpec::full();
    assert!(full.monte_carlo.flights >= 1000 && full.sweep.seeds >= 20, "issue 18's full preset");
}

#[test]
fn monte_carlo_refusals_name_the_field() {
    let cases: [(&str, &[&str]); 6] = [
        (r#"{"monte_carlo": {"scenarios": ["V1_01_easy"], "scenario": "V1_02_medium"}}"#, &["monte_carlo.scenarios", "monte_carlo.scenario", "both"]),
        (r#"{"monte_carlo": {"scenarios": []}}"#, &["monte_carlo.scenarios", "at least one"]),
        (r#"{"monte_carlo": {"duration_s": -1}}"#, &["monte_carlo.duration_s", "-1"]),
        (r#"{"monte_carlo": {"duration_s": 7200}}"#, &["monte_carlo.duration_s", "7200"]),
        (r#"{"monte_carlo": {"scenarios": ["V1_01_easy", "nope"]}}"#, &["monte_carlo.scenarios[1]", "nope"]),
        (r#"{"monte_carlo": {"flights": 20000}}"#, &["monte_carlo.flights", "20000"]),
    ];
    for (text, parts) in cases {
        let e = spec_json(text).expect("parses").plan().expect_err(text);
        for p in parts {
            assert!(e.to_string().contains(p), "{text}: `{e}` should name `{p}`");
        }
    }
    let e = spec_json(r#"{"monte_carlo": {"scenarios": ["V1_01_easy"], "scenario": "x"}}"#).expect("parses").validate().expect_err("conflict");
    assert!(matches!(e, StudyError::Conflict { fields: ("monte_carlo.scenarios", "monte_carlo.scenario") }), "{e:?}");
    let e = spec_json(r#"{"monte_carlo": {"scenarioz": ["V1_01_easy"]}}"#).expect_err("unknown field");
    assert!(matches!(e, StudyError::Json { .. }) && e.to_string().contains("scenarioz"), "{e}");
    let e = spec_json(r#"{"monte_carlo": {"duration_s": "long"}}"#).expect_err("wrong type");
    assert!(e.to_string().contains("spec.json"), "{e}");
}

#[test]
fn effectiveness_bins_are_half_open_at_the_edges() {
    let cases = [(0.6, 0), (0.799_999, 0), (0.8, 1), (0.85, 1), (0.9, 2), (1.0, 2), (1.099_999, 2), (1.1, 3), (1.249_999, 3), (1.25, 4), (1.67, 4)];
    for (x, bin) in cases {
        assert_eq!(analysis::effectiveness_bin(x), bin, "c = {x}");
    }
    let labels: Vec<String> = (0..analysis::EFFECTIVENESS_BINS).map(analysis::effectiveness_bin_label).collect();
    assert_eq!(labels, ["< 0.8", "0.8-0.9", "0.9-1.1", "1.1-1.25", ">= 1.25"]);
    let p = Perturbation { mass_scale: 1.2, inertia_scale: 1.25, kf_scale: 0.75, km_scale: 1.0 };
    assert!((analysis::torque_effectiveness(&p) - 0.6).abs() < 1e-12, "k_f / J");
    assert!((analysis::thrust_effectiveness(&p) - 0.625).abs() < 1e-12, "k_f / m");
}

/// A synthetic row: `controller` on Monte Carlo draw `draw` (or sweep point `x`, seed `seed`).
/// A synthetic row (for the analysis tests here and in `tests_parts`).
pub(super) fn row(part: Part, controller: &str, draw: Option<u64>, x: Option<f64>, seed: u64, success: bool) -> StudyRow {
    let crash = (!success).then_some(CrashReason::Tilt);
    let p = draw.map(|d| monte_carlo_factors(2500, d, 0.25));
    StudyRow {
        id: format!("{}/S/{controller}/{seed}-{draw:?}-{x:?}", part.name()),
        part,
        intensity: x,
        perturbation: p,
        draw,
        aqb: None,
        torque_effectiveness: p.as_ref().map(analysis::torque_effectiveness),
        thrust_effectiveness: p.as_ref().map(analysis::thrust_effectiveness),
        eval: crate::eval::EvalRow {
            scenario: "S".into(),
            controller: controller.into(),
            seed,
            regulator: "zero".into(),
            success,
            crash_reason: crash.map(|c| c.describe().to_string()),
            crash,
            flown_s: 1.0,
            rmse_m: 0.1,
            rmse_pct_path: None,
            max_err_m: 0.2,
            attitude_osc: if success { 0.1 * seed as f64 } else { f64::NAN },
            chattering: 0.0,
            drr: None,
            rise_time_s: None,
            settling_time_s: None,
            overshoot_pct: None,
            mpc_p50_us: None,
            mpc_p99_us: None,
            mpc_max_us: None,
            mpc_fallbacks: 0,
            mpc_time_budget_us: None,
            mpc_counters: None,
        },
    }
}

#[test]
fn paired_comparison_matches_draws_not_positions() {
    // outcomes per draw 0..6: a = hybrid, b = hybrid-fixed
    let a = [true, false, true, false, true, true];
    let b = [true, true, false, false, true, false];
    let mut rows = Vec::new();
    // b's rows first and in reverse, so that pairing by position would be wrong
    for d in (0..6u64).rev() {
        rows.push(row(Part::MonteCarlo, "hybrid-fixed", Some(d), None, 100 + d, b[d as usize]));
    }
    for d in 0..6u64 {
        rows.push(row(Part::MonteCarlo, "hybrid", Some(d), None, 100 + d, a[d as usize]));
    }
    rows.push(row(Part::MonteCarlo, "hybrid", Some(9), None, 109, false)); // no partner
    rows.push(row(Part::Sweep, "hybrid", None, Some(1.0), 100, false)); // another part
    let p: PairedComparison = analysis::paired_comparison(&rows, Part::MonteCarlo, "hybrid", "hybrid-fixed");
    assert_eq!((p.pairs, p.both_flew, p.both_failed), (6, 2, 1));
    assert_eq!(p.a_failed_b_flew.iter().map(|f| f.draw).collect::<Vec<_>>(), [Some(1)], "hybrid failed, alpha = 0 flew");
    assert_eq!(p.b_failed_a_flew.iter().map(|f| f.draw).collect::<Vec<_>>(), [Some(2), Some(5)], "alpha = 0 failed, hybrid flew");
    assert_eq!(p.a_failed_b_flew[0].crash, Some(CrashReason::Tilt));
    // the sweep pairs by intensity and seed
    let sweep = vec![
        row(Part::Sweep, "hybrid", None, Some(2.0), 7, false),
        row(Part::Sweep, "hybrid-fixed", None, Some(2.0), 7, true),
        row(Part::Sweep, "hybrid-fixed", None, Some(2.0), 8, false),
        row(Part::Sweep, "hybrid", None, Some(3.0), 8, true),
    ];
    let p = analysis::paired_comparison(&sweep, Part::Sweep, "hybrid", "hybrid-fixed");
    assert_eq!(p.pairs, 1, "only (x2, seed 7) is flown by both");
    assert_eq!(p.a_failed_b_flew.len(), 1);
}

#[test]
fn sweep_limit_is_the_last_point_of_an_unbroken_95_percent_run() {
    let pt = |x: f64, k: u64, n: u64| SweepPoint { intensity: x, successes: k, flights: n };
    // 19/20 is exactly 95 % (holds), 18/19 is 94.7 % (does not)
    assert!(pt(0.0, 19, 20).holds(95) && !pt(0.0, 18, 19).holds(95) && !pt(0.0, 0, 0).holds(95));
    let table = [pt(3.0, 20, 20), pt(0.0, 20, 20), pt(1.0, 19, 20), pt(2.0, 18, 20), pt(4.0, 5, 20)];
    let l = analysis::sweep_limits(&table);
    assert_eq!(l.limit, Some(1.0), "2x breaks the run");
    assert_eq!(l.largest_holding, Some(3.0), "3x holds again");
    assert_eq!(l.all_flights, Some(0.0), "the older every-flight figure");
    let l = analysis::sweep_limits(&[pt(0.0, 18, 20), pt(1.0, 20, 20)]);
    assert_eq!((l.limit, l.largest_holding, l.all_flights), (None, Some(1.0), None));
    // from rows: sweep points per intensity
    let rows: Vec<StudyRow> = (0..20u64)
        .flat_map(|s| [row(Part::Sweep, "c", None, Some(0.0), s, true), row(Part::Sweep, "c", None, Some(5.0), s, s != 3)])
        .collect();
    let points = analysis::sweep_points(&rows, "c");
    assert_eq!(points, [pt(0.0, 20, 20), pt(5.0, 19, 20)]);
    assert_eq!(analysis::sweep_limits(&points).limit, Some(5.0));
}

#[test]
fn oscillation_summary_counts_successes_above_the_limit() {
    // seeds 0..=20: attitude_osc = 0.1 seed for the successes; seed 15 fails
    let rows: Vec<StudyRow> = (0..=20u64).map(|s| row(Part::MonteCarlo, "c", Some(s), None, s, s != 15)).collect();
    let refs: Vec<&StudyRow> = rows.iter().collect();
    let o = analysis::oscillation_summary(&refs);
    assert_eq!(o.flights, 20);
    assert!((o.max - 2.0).abs() < 1e-12, "max {}", o.max);
    assert_eq!(o.above_limit, 9, "1.1 ..= 2.0 without 1.5");
    assert!(o.p95 > 1.8 && o.p95 < 2.0, "p95 {}", o.p95);
}

#[test]
fn report_tables_carry_the_new_monte_carlo_and_sweep_figures() {
    let mut rows = Vec::new();
    for d in 0..4u64 {
        rows.push(row(Part::MonteCarlo, "hybrid-fixed", Some(d), None, d, d != 2));
        rows.push(row(Part::MonteCarlo, "hybrid", Some(d), None, d, d != 1));
    }
    for s in 0..20u64 {
        rows.push(row(Part::Sweep, "hybrid-fixed", None, Some(1.0), s, true));
        rows.push(row(Part::Sweep, "hybrid", None, Some(1.0), s, s != 0));
    }
    let report = Report::from_rows(&rows);
    let table = |name: &str| report.tables.iter().find(|(n, _)| n == name).map(|(_, m)| m.clone()).expect(name);
    let mc = table("monte_carlo.md");
    assert!(mc.contains("| controller | failures | tilt | floor | lost track | non-finite | geofence |"), "{mc}");
    assert!(mc.contains("| hybrid | 1 | 1 | 0 | 0 | 0 | 0 |"), "{mc}");
    assert!(mc.contains("| controller | < 0.8 | 0.8-0.9 | 0.9-1.1 | 1.1-1.25 | >= 1.25 |"), "{mc}");
    assert!(mc.contains("`hybrid` failed where `hybrid-fixed` flew (1): d1 (S, tilt)"), "{mc}");
    assert!(mc.contains("`hybrid-fixed` failed where `hybrid` flew (1): d2 (S, tilt)"), "{mc}");
    assert!(mc.contains("| hybrid | 4 | 1 | 1 | 0 |"), "paired table: {mc}");
    let sweep = table("sweep.md");
    assert!(sweep.contains("19/20 (95.0 %)"), "{sweep}");
    assert!(sweep.contains("| hybrid | 1 | 1 | - |"), "limit 1 (95 %), every-flight figure none: {sweep}");
    let summary = table("summary.md");
    assert!(summary.contains("sweep limit, >= 95 % [x]") && summary.contains("75.0 % ("), "{summary}");
}

/// Rows without the wall-clock fields (MPC solve times), which differ between runs.
fn comparable(rows: &[StudyRow]) -> Vec<StudyRow> {
    rows.iter()
        .cloned()
        .map(|mut r| {
            r.eval.mpc_p50_us = None;
            r.eval.mpc_p99_us = None;
            r.eval.mpc_max_us = None;
            r
        })
        .collect()
}

#[test]
fn tiny_study_end_to_end_is_identical_on_one_and_two_threads() {
    let spec = spec_json(
        r#"{"controllers": ["cascade-pid", "hybrid-fixed"], "euroc": {"seeds": 0},
            "sweep": {"intensities": [0, 3], "seeds": 1},
            "monte_carlo": {"scenarios": ["V1_01_easy", "V2_03_difficult", "MH_01_easy"], "flights": 4, "duration_s": 1.5},
            "urban_canyon": {"scenario": "urban_canyon", "seeds": 0}, "step": {"scenario": "step", "seeds": 0},
            "aqb": {"flights": 0}, "ramp": {"seeds": 0}}"#,
    )
    .expect("spec");
    let mut spec = spec;
    spec.sweep.scenario = "step".into(); // 10 s: a short sweep
    let jobs = spec.plan().expect("plan");
    assert_eq!(jobs.len(), 2 * (2 + 4));
    let regulators = |_k: quadgain_control::ControllerKind| -> Result<Box<dyn quadgain_control::regulator::Regulator>, quadgain_control::ControlError> {
        Ok(Box::new(quadgain_control::regulator::ZeroRegulator))
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        pool.install(|| fly_jobs(&jobs, &regulators, &|| {})).expect("fly").0
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(comparable(&one), comparable(&two), "rows do not depend on the thread count");
    let mc: Vec<&StudyRow> = one.iter().filter(|r| r.part == Part::MonteCarlo).collect();
    assert_eq!(mc.iter().map(|r| r.eval.scenario.as_str()).collect::<Vec<_>>(), ["V1_01_easy", "V1_01_easy", "V2_03_difficult", "V2_03_difficult", "MH_01_easy", "MH_01_easy", "V1_01_easy", "V1_01_easy"]);
    for r in &mc {
        let p = r.perturbation.expect("factors");
        assert_eq!(r.torque_effectiveness, Some(p.kf_scale / p.inertia_scale), "{}", r.id);
        assert_eq!(r.thrust_effectiveness, Some(p.kf_scale / p.mass_scale), "{}", r.id);
        assert!(r.eval.flown_s <= 1.5 + 1e-9, "{}: capped at 1.5 s, flew {}", r.id, r.eval.flown_s);
        assert_eq!(r.eval.success, r.eval.crash.is_none(), "{}: a failure names its reason", r.id);
    }
    let report = Report::from_rows(&one);
    let names: Vec<&str> = report.tables.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["summary.md", "sweep.md", "monte_carlo.md"]);
    let mc_md = &report.tables[2].1;
    assert!(mc_md.contains("| controller | V1_01_easy | V2_03_difficult | MH_01_easy |"), "{mc_md}");
    assert!(mc_md.contains("| cascade-pid | 4 |"), "paired against hybrid-fixed over 4 draws: {mc_md}");
}

#[test]
fn mcnemar_p_is_the_exact_binomial_tail_on_the_discordant_pairs() {
    use analysis::binomial_two_sided_p as p;
    assert_eq!(p(0, 0), 1.0, "no discordant pair: nothing to test");
    assert_eq!(p(1, 0), 1.0, "2 P[X <= 0] = 1 for one pair");
    assert!((p(0, 10) - 2.0 / 1024.0).abs() < 1e-15, "all ten one way: 2 / 2^10");
    assert_eq!(p(22, 14), p(14, 22), "two-sided");
    // P[X <= 14], X ~ Bin(36, 1/2) = 0.121_498... (sum of C(36, j) / 2^36, j = 0..=14)
    let exact: f64 = (0..=14u64).map(|j| (0..j).fold(1.0_f64, |c, i| c * (36 - i) as f64 / (i + 1) as f64)).sum::<f64>() / 2f64.powi(36);
    assert!((p(22, 14) - 2.0 * exact).abs() < 1e-12, "{} vs {}", p(22, 14), 2.0 * exact);
    // large counts stay finite and agree with the continuity-corrected normal tail (z = 2.985)
    let big = p(500, 600);
    assert!(big.is_finite() && (big - 0.002_84).abs() < 3e-4, "{big}");
    assert!(p(5000, 5000) > 0.99 && p(5000, 5000) <= 1.0);
    let mut c = PairedComparison::default();
    assert_eq!(c.mcnemar_p(), 1.0);
    c.pairs = 3;
    c.b_failed_a_flew = vec![analysis::PairedFailure { id: "x".into(), draw: None, intensity: None, scenario: "s".into(), crash: None }; 3];
    assert!((c.mcnemar_p() - 0.25).abs() < 1e-15, "0 against 3: 2 / 8");
}
