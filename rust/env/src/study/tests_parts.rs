//! Unit tests of the `AdaptiveQuadBench` part (its draws: ranges, seeding, what the flight sees)
//! and of the ramp to failure (the bisection on synthetic success curves, its report, and a
//! short flown ramp).
use super::analysis::SweepPoint;
use super::ramp::{next_intensities, ramp_to_failure, RampResult};
use super::tests::row;
use super::*;

#[test]
fn aqb_draws_stay_in_their_ranges_and_repeat_per_seed() {
    let spec = AqbSpec::default();
    let mut seen_low_efficiency = false;
    for d in 0..500 {
        let a = AqbDraw::draw(&spec, d);
        assert_eq!(a, AqbDraw::draw(&spec, d), "draw {d} repeats");
        let m = a.model;
        for f in [m.mass_scale, m.inertia_scale, m.kf_scale, m.km_scale] {
            assert!((0.9..=1.1).contains(&f), "draw {d}: model factor {f}");
        }
        for e in a.rotor_efficiency {
            assert!((0.7..=1.3).contains(&e), "draw {d}: efficiency {e}");
            seen_low_efficiency |= e < 0.75;
        }
        assert!((0.0..=0.5).contains(&a.payload_ratio), "draw {d}: payload {}", a.payload_ratio);
        assert!(a.wind_speed_mps() <= 3.0 + 1e-12, "draw {d}: wind {:?}", a.wind_mps);
    }
    assert!(seen_low_efficiency, "500 draws reach the bottom of +-30 %");
    assert_ne!(AqbDraw::draw(&spec, 0), AqbDraw::draw(&spec, 1), "draws differ");
    let other = AqbSpec { seed: spec.seed + 1000, ..spec.clone() };
    assert_ne!(AqbDraw::draw(&spec, 0), AqbDraw::draw(&other, 0), "the seed keys the draws");
    // spread over the ranges: the mean payload of 500 uniform draws in [0, 0.5] is near 0.25
    let mean = (0..500).map(|d| AqbDraw::draw(&spec, d).payload_ratio).sum::<f64>() / 500.0;
    assert!((mean - 0.25).abs() < 0.03, "mean payload {mean}");
}

#[test]
fn aqb_draw_maps_onto_plant_faults_and_wind() {
    let a = AqbDraw::draw(&AqbSpec::default(), 7);
    let base = Scenario::builtin("aqb_circle").expect("builtin");
    let s = a.apply(&base);
    s.validate().expect("the drawn scenario is valid");
    let e = a.max_efficiency();
    let p = s.perturbation;
    assert_eq!(p.mass_scale, a.model.mass_scale * (1.0 + a.payload_ratio), "payload adds mass");
    assert_eq!(p.kf_scale, a.model.kf_scale * e);
    assert_eq!(p.km_scale, a.model.km_scale * e);
    assert_eq!(p.inertia_scale, a.model.inertia_scale);
    // each rotor: e_max * (e_j / e_max) = e_j
    assert_eq!(s.faults.motors.len(), 4);
    for (j, f) in s.faults.motors.iter().enumerate() {
        assert_eq!(f.motor, j + 1);
        assert!((e * f.efficiency - a.rotor_efficiency[j]).abs() < 1e-12 && f.efficiency <= 1.0 && f.start_s == 0.0);
    }
    let cfg = s.disturbance.resolve().expect("resolves");
    let speed = a.wind_speed_mps();
    let text = serde_json::to_string(&cfg).expect("json");
    assert!(text.contains(&format!("{}", a.wind_mps[0])), "the mean wind: {text}");
    assert!(matches!(&cfg.components[1], quadgain_sim::wind::DisturbanceComponent::Dryden(d) if (d.sigma_mps[0] - 0.2 * speed).abs() < 1e-12 && (d.sigma_mps[2] - 0.1 * speed).abs() < 1e-12));
    assert_eq!((s.path.clone(), s.sensors, s.seed), (base.path.clone(), base.sensors, base.seed), "path, sensors and seed kept");
}

#[test]
fn aqb_jobs_pair_the_draw_across_controllers_and_refusals_name_the_field() {
    let spec = StudySpec {
        controllers: vec!["cascade-pid".into(), "se3".into()],
        euroc: EurocSpec { seeds: 0, ..EurocSpec::default() },
        sweep: SweepSpec { seeds: 0, ..SweepSpec::default() },
        monte_carlo: MonteCarloSpec { flights: 0, ..MonteCarloSpec::default() },
        urban_canyon: SeedsSpec { scenario: "urban_canyon".into(), seeds: 0 },
        step: SeedsSpec { scenario: "step".into(), seeds: 0 },
        aqb: AqbSpec { flights: 3, ..AqbSpec::default() },
        ..StudySpec::default()
    };
    let jobs = spec.plan().expect("plan");
    assert_eq!(jobs.len(), 6);
    for d in 0..3 {
        let of: Vec<&FlightJob> = jobs.iter().filter(|j| j.draw == Some(d)).collect();
        assert_eq!(of.len(), 2);
        assert_eq!(of[0].scenario, of[1].scenario, "draw {d}: both controllers fly the same vehicle and wind");
        assert_eq!(of[0].aqb, Some(AqbDraw::draw(&spec.aqb, d)));
    }
    for (json, field) in [
        (r#"{"aqb": {"rotor_efficiency_range": 1.0}}"#, "aqb.rotor_efficiency_range"),
        (r#"{"aqb": {"payload_max": -0.1}}"#, "aqb.payload_max"),
        (r#"{"aqb": {"wind_max_mps": 31}}"#, "aqb.wind_max_mps"),
        (r#"{"ramp": {"low": 5, "high": 5}}"#, "ramp.high"),
        (r#"{"ramp": {"steps": 13}}"#, "ramp.steps"),
    ] {
        let err = StudySpec::from_json_str(json, "spec.json").expect("parses").validate().expect_err(json);
        assert!(err.to_string().contains(field), "{json}: {err}");
    }
}

fn point(x: f64, successes: u64) -> SweepPoint {
    SweepPoint { intensity: x, successes, flights: 20 }
}

/// Drive the bisection on a synthetic success curve (successes of 20 at x) to its end.
fn bisect(spec: &RampSpec, curve: impl Fn(f64) -> u64) -> Vec<SweepPoint> {
    let mut points = Vec::new();
    for _ in 0..=spec.steps {
        let next = next_intensities(spec, &points);
        if next.is_empty() {
            break;
        }
        points.extend(next.into_iter().map(|x| point(x, curve(x))));
    }
    assert!(next_intensities(spec, &points).is_empty(), "the ramp ends within 1 + steps rounds");
    points
}

#[test]
fn ramp_bisects_a_synthetic_success_curve_to_its_resolution() {
    let spec = RampSpec::default();
    assert_eq!((spec.low, spec.high, spec.steps, spec.seeds), (4.0, 12.0, 4, 20));
    assert_eq!(spec.resolution(), 0.5);
    // success 20/20 below x = 6.3, then 19/20 up to 6.4 (still >= 95 %), then 18/20 (90 %)
    let curve = |x: f64| if x < 6.3 { 20 } else if x < 6.4 { 19 } else { 18 };
    let points = bisect(&spec, curve);
    let xs: Vec<f64> = points.iter().map(|p| p.intensity).collect();
    assert_eq!(xs, [4.0, 12.0, 8.0, 6.0, 7.0, 6.5], "ends, then midpoints");
    let r = ramp_to_failure(&points);
    assert_eq!(r, RampResult { holds_to: Some(6.0), fails_at: Some(6.5) });
    assert_eq!(r.width(), Some(spec.resolution()));
    // 19/20 holds (95 %), 18/20 does not: the crossing at 6.4 lies in the bracket
    let fine = RampSpec { steps: 8, ..spec.clone() };
    let r = ramp_to_failure(&bisect(&fine, curve));
    let (a, b) = (r.holds_to.expect("holds"), r.fails_at.expect("fails"));
    assert!(a < 6.4 && 6.4 <= b && (b - a - fine.resolution()).abs() < 1e-12, "({a}, {b}]");
    // ends: a controller failing at the bottom, one holding at the top
    let low_fails = bisect(&spec, |_| 10);
    assert_eq!(low_fails.len(), 2);
    assert_eq!(ramp_to_failure(&low_fails), RampResult { holds_to: None, fails_at: Some(4.0) });
    let top_holds = bisect(&spec, |_| 20);
    assert_eq!(ramp_to_failure(&top_holds), RampResult { holds_to: Some(12.0), fails_at: None });
}

#[test]
fn ramp_result_reads_the_sweep_grid_too_and_reports_the_interval() {
    // the coarse sweep grid: contiguous run up to 6, then 7 fails, 8 holds again
    let grid = [point(0.0, 20), point(6.0, 19), point(7.0, 15), point(8.0, 20)];
    assert_eq!(ramp_to_failure(&grid), RampResult { holds_to: Some(6.0), fails_at: Some(7.0) });
    let mut rows = Vec::new();
    for (x, k) in [(4.0, 20u64), (12.0, 0), (8.0, 5), (6.0, 19), (7.0, 18), (6.5, 19)] {
        for s in 0..20u64 {
            rows.push(row(Part::Ramp, "se3", None, Some(x), s, s < k));
        }
    }
    let report = Report::from_rows(&rows);
    let md = report.tables.iter().find(|(n, _)| n == "ramp.md").map(|(_, m)| m.clone()).expect("ramp.md");
    assert!(md.contains("| se3 | (6.5, 7] | 0.5 | 20 | 4: 20/20, 6: 19/20, 6.5: 19/20, 7: 18/20, 8: 5/20, 12: 0/20 |"), "{md}");
    let summary = &report.tables[0].1;
    assert!(summary.contains("ramp to failure [x]") && summary.contains("(6.5, 7]"), "{summary}");
}

#[test]
fn flown_ramp_stops_at_a_holding_top_and_repeats() {
    // the step scenario is calm, so every intensity holds: two points, then done
    let spec = StudySpec::from_json_str(
        r#"{"controllers": ["cascade-pid"], "ramp": {"scenario": "step", "seeds": 2, "steps": 3, "duration_s": 2.0}}"#,
        "spec.json",
    )
    .expect("spec");
    let regulators = |_k: quadgain_control::ControllerKind| -> Result<Box<dyn quadgain_control::regulator::Regulator>, quadgain_control::ControlError> {
        Ok(Box::new(quadgain_control::regulator::ZeroRegulator))
    };
    let rows = fly_ramp(&spec, &regulators, &|| {}).expect("fly");
    assert_eq!(rows.len(), 4, "2 ends x 2 seeds");
    assert_eq!(rows[0].id, "ramp/step/x4/cascade-pid/s0");
    assert!(rows.iter().all(|r| r.part == Part::Ramp && r.eval.flown_s <= 2.0 + 1e-9));
    let again = fly_ramp(&spec, &regulators, &|| {}).expect("fly");
    let strip = |v: &[StudyRow]| v.iter().map(|r| (r.id.clone(), r.eval.rmse_m.to_bits(), r.eval.success)).collect::<Vec<_>>();
    assert_eq!(strip(&rows), strip(&again), "deterministic");
    assert_eq!(ramp_to_failure(&analysis::points(&rows, Part::Ramp, "cascade-pid")).fails_at, None);
}
