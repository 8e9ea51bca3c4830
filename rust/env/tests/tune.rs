//! The tuner's scenarios and seeds are never the evaluation's.
use quadgain_env::tune;
use quadgain_sim::Scenario;

#[test]
fn training_scenarios_are_not_evaluation_scenarios() {
    let train = tune::training_scenarios().unwrap();
    for s in &train {
        assert!(!Scenario::builtin_names().contains(&s.name.as_str()), "{} is an evaluation scenario", s.name);
        s.path.build(&s.path_options).unwrap();
    }
    for seed in tune::TRAINING_SEEDS {
        for name in Scenario::builtin_names() {
            let sc = Scenario::builtin(name).unwrap();
            assert!(!(sc.seed..sc.seed + 20).contains(&seed), "training seed {seed} overlaps {name}'s evaluation seeds");
        }
    }
}

