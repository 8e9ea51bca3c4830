//! The gain tuner's set is its own (disjoint from every split of the regulator's distribution
//! and from the study's seeds), and its objective's effort term is the study's chattering.
use quadgain_control::flight::ControllerKind;
use quadgain_control::log::{FlightLog, FlightRecord};
use quadgain_control::metrics::{Metrics, MetricsConfig, RunOutcome};
use quadgain_control::tuned;
use quadgain_env::distribution::{DistributionSpec, PathEntry};
use quadgain_env::eval::torque_chattering;
use quadgain_env::tune::{self, FlightTerms, ScoreTerms};
use quadgain_env::EnvError;
use quadgain_sim::Scenario;

#[test]
fn tuning_scenarios_are_not_evaluation_scenarios() {
    let set = tune::tuning_scenarios().unwrap();
    assert_eq!(set.len(), tune::tuning_paths().len());
    for s in &set {
        assert!(!Scenario::builtin_names().contains(&s.name.as_str()), "{} is an evaluation scenario", s.name);
        assert!(s.name.starts_with("tune_"), "{}", s.name);
        assert_eq!(s.duration_s, Some(tune::TUNING_DURATION_S));
        s.path.build(&s.path_options).unwrap();
    }
    for seed in tune::TUNING_SEEDS {
        for name in Scenario::builtin_names() {
            let sc = Scenario::builtin(name).unwrap();
            let span = quadgain_env::study::MAX_SEEDS_PER_PART;
            assert!(!(sc.seed..sc.seed + span).contains(&seed), "tuning seed {seed} overlaps {name}'s evaluation seeds");
        }
    }
}

/// Every tuning path against every path of every split, every tuning seed against every
/// split's seed range (the default distribution, which labelling, imitation and the reported
/// figures fly).
#[test]
fn the_tuning_set_is_disjoint_from_train_validation_and_test() {
    let spec = DistributionSpec::default();
    tune::check_disjoint(&spec).unwrap();
    for (name, split) in [("train", &spec.train), ("validation", &spec.validation), ("test", &spec.test)] {
        for t in tune::tuning_paths() {
            assert!(!split.paths.contains(&t.path), "{} is a {name} path", t.path.name());
            assert!(!matches!(t.path, PathEntry::Euroc { .. }), "the tuning set flies synthetic paths only");
        }
        for seed in tune::TUNING_SEEDS {
            assert!(!(split.seeds[0]..split.seeds[1]).contains(&seed), "seed {seed} in {name}.seeds");
        }
    }
    // the check bites: a split that takes a tuning path or a tuning seed is named
    let mut spec = DistributionSpec::default();
    spec.validation.paths.push(tune::tuning_paths()[0].path.clone());
    assert!(matches!(tune::check_disjoint(&spec), Err(EnvError::TuningSet(m)) if m.contains("validation path")));
    let mut spec = DistributionSpec::default();
    spec.test.seeds = [700_000, 700_010];
    assert!(matches!(tune::check_disjoint(&spec), Err(EnvError::TuningSet(m)) if m.contains("test.seeds")));
}

/// `n` records at 100 Hz with a constant 2 cm position error and roll torque toggling by
/// `amp` N m every record.
fn synthetic_flight(amp: f64) -> Metrics {
    let dt = 0.01;
    let mut log = FlightLog::with_capacity(201);
    for k in 0..=200usize {
        let t = k as f64 * dt;
        let toggle = if k % 2 == 0 { amp } else { -amp };
        log.push(FlightRecord { t, p_ref: [t, 0.0, 1.0], p: [t + 0.02, 0.0, 1.0], pid: [toggle, 0.0, 0.0, 0.0], ..Default::default() });
    }
    Metrics::compute(&log, &RunOutcome::default(), &MetricsConfig::default(), None).unwrap()
}

#[test]
fn more_chattering_scores_worse_and_the_term_is_the_studys_chattering() {
    let smooth = synthetic_flight(0.0);
    let rough = synthetic_flight(0.01);
    // 200 jumps of 0.02 N m in 2 s on one of three axes: 2 N m/s / 3
    assert!((torque_chattering(&rough) - 2.0 / 3.0).abs() < 1e-9, "{}", torque_chattering(&rough));
    let (a, b) = (FlightTerms::of(&smooth), FlightTerms::of(&rough));
    assert!((a.rmse_m - 0.02).abs() < 1e-12 && (b.rmse_m - 0.02).abs() < 1e-12);
    assert_eq!(a.chattering, 0.0);
    assert!((b.chattering - torque_chattering(&rough) / tune::CHATTERING_REF_NMS).abs() < 1e-12);
    let w = tune::SHIPPED_EFFORT_WEIGHT;
    assert!(w > 0.0);
    assert!(b.score(w) > a.score(w), "more chattering, higher score");
    assert!((b.score(w) - a.score(w) - w * b.chattering).abs() < 1e-12, "the effort term is w_e C / C_ref");
    assert_eq!(b.score(0.0), a.score(0.0), "w_e = 0 is the tracking-only score");
    // a crash dominates; a refused candidate scores 20 per flight as before
    let crashed = FlightTerms { crashed: true, ..a };
    assert!((crashed.score(w) - a.score(w) - 10.0).abs() < 1e-12);
    assert_eq!(FlightTerms::refused().score(w), 20.0);
    // the mean over flights is the mean of the flights' scores
    let m = ScoreTerms::mean(&[a, b, crashed]);
    let direct = (a.score(w) + b.score(w) + crashed.score(w)) / 3.0;
    assert!((m.score(w) - direct).abs() < 1e-12);
}

/// `C_ref` is what its doc says: `mpc-pid` at its default gains, the mean chattering over the
/// six nominal-vehicle tuning flights. Tolerance 1 % (the closed-loop fixture's: a closed loop
/// carries other CPUs' last-bit differences along).
#[test]
fn chattering_reference_is_mpc_pid_at_its_defaults() {
    let kind = ControllerKind::MpcPid;
    let set = tune::tuning_scenarios().unwrap();
    let nominal = set.len() * tune::TUNING_SEEDS.len();
    let terms = tune::flight_terms(kind, &tuned::defaults(kind), &set).unwrap();
    let c = terms[..nominal].iter().map(|t| t.chattering * tune::CHATTERING_REF_NMS).sum::<f64>() / nominal as f64;
    assert!((c / tune::CHATTERING_REF_NMS - 1.0).abs() < 0.01, "measured C_ref = {c} N m/s, pinned {}", tune::CHATTERING_REF_NMS);
}

/// The shipped gains were tuned against the shipped objective on this tuning set, and the
/// committed Pareto sweep's rule picked that weight.
#[test]
fn the_shipped_gains_and_the_sweep_record_the_shipped_objective() {
    let report = &tuned::embedded().report;
    let objective = &report["objective"];
    assert_eq!(objective["effort_weight"].as_f64(), Some(tune::SHIPPED_EFFORT_WEIGHT), "{objective}");
    assert_eq!(report["budget"]["effort_weight"].as_f64(), Some(tune::SHIPPED_EFFORT_WEIGHT));
    assert_eq!(objective["chattering_ref_nms"].as_f64(), Some(tune::CHATTERING_REF_NMS));
    let set = serde_json::to_value(quadgain_env::pareto::TuningSetInfo::current().unwrap()).unwrap();
    assert_eq!(objective["tuning_set"], set, "tuned on the current tuning set");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tuned/pareto.json")).unwrap();
    let sweep: quadgain_env::pareto::ParetoFile = serde_json::from_str(&text).unwrap();
    assert_eq!(sweep.schema, quadgain_env::pareto::PARETO_SCHEMA);
    assert_eq!(sweep.rule.chosen_effort_weight, Some(tune::SHIPPED_EFFORT_WEIGHT), "the rule picked the shipped weight");
    assert_eq!(sweep.rule, quadgain_env::pareto::rule(&sweep.fronts), "the recorded rule is the rule applied to the fronts");
    assert_eq!(serde_json::to_value(&sweep.tuning_set).unwrap(), set);
    assert_eq!(sweep.fronts.iter().map(|f| f.controller.as_str()).collect::<Vec<_>>(), ControllerKind::ALL.map(ControllerKind::name));
}
