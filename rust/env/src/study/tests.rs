//! Unit tests of the spec expansion, the Monte Carlo draws and the Wilson interval.
use std::collections::HashSet;

use super::*;

fn tiny() -> StudySpec {
    StudySpec {
        controllers: vec!["cascade-pid".into(), "mpc-pid".into()],
        euroc: EurocSpec { scenarios: vec!["MH_01_easy".into(), "V1_01_easy".into()], seeds: 2 },
        sweep: SweepSpec { intensities: vec![0.0, 4.0], seeds: 1, ..SweepSpec::default() },
        monte_carlo: MonteCarloSpec { flights: 5, ..MonteCarloSpec::default() },
        urban_canyon: SeedsSpec { scenario: "urban_canyon".into(), seeds: 3 },
        step: SeedsSpec { scenario: "step".into(), seeds: 1 },
        ..StudySpec::default()
    }
}

#[test]
fn plan_counts_and_unique_ids() {
    let jobs = tiny().plan().expect("plan");
    // 2 controllers x (2 scenarios x 2 seeds + 2 intensities x 1 + 5 draws + 3 + 1)
    assert_eq!(jobs.len(), 2 * (4 + 2 + 5 + 3 + 1), "job count");
    let ids: HashSet<&str> = jobs.iter().map(|j| j.id.as_str()).collect();
    assert_eq!(ids.len(), jobs.len(), "ids are unique");
    for (part, n) in [(Part::Euroc, 8), (Part::Sweep, 4), (Part::MonteCarlo, 10), (Part::UrbanCanyon, 6), (Part::Step, 2)] {
        assert_eq!(jobs.iter().filter(|j| j.part == part).count(), n, "jobs of {part:?}");
    }
    assert_eq!(jobs[0].id, "euroc/MH_01_easy/cascade-pid/s0");
    assert!(jobs.iter().any(|j| j.id == "sweep/V2_03_difficult/x4/mpc-pid/s0"), "sweep id");
    assert!(jobs.iter().any(|j| j.id == "monte_carlo/V1_02_medium/d4/cascade-pid"), "monte carlo id");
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
