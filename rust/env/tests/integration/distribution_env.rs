//! The env drawing its episodes from a split of the training distribution: each episode is
//! exactly the distribution's episode of the drawn index (the one `label.py` / `evaluate.py`
//! fly), the splits stay apart, and conflicting settings are refused by name.
use quadgain_env::{DistributionSpec, Env, EnvConfig, EnvDistribution, EnvError, ResetOptions, Split};

fn config(split: Split) -> EnvConfig {
    EnvConfig {
        scenarios: Vec::new(),
        max_episode_steps: Some(3),
        distribution: Some(EnvDistribution { spec: DistributionSpec::default(), split }),
        ..EnvConfig::default()
    }
}

#[test]
fn every_episode_is_the_distribution_episode_of_its_index() {
    let spec = DistributionSpec::default();
    for split in [Split::Train, Split::Test] {
        let mut env = Env::new(config(split), 7).expect("env");
        let mut seen = Vec::new();
        for k in 0..4 {
            env.reset_seeded(if k == 0 { Some(11) } else { None }, &ResetOptions::default()).expect("reset");
            let index = env.distribution_episode().expect("a distribution episode");
            let expected = spec.episode(split, index).expect("episode");
            assert_eq!(env.scenario(), &expected.scenario, "{split:?} episode {index}");
            let names: Vec<String> = spec.split(split).paths.iter().map(|p| p.name()).collect();
            assert!(names.iter().any(|n| expected.scenario.name.contains(n.as_str())), "{} not in {names:?}", expected.scenario.name);
            for _ in 0..3 {
                env.step(&[0.0; 12]).expect("step");
            }
            seen.push(index);
        }
        // the same seed draws the same episodes
        let mut again = Env::new(config(split), 7).expect("env");
        again.reset_seeded(Some(11), &ResetOptions::default()).expect("reset");
        assert_eq!(again.distribution_episode(), Some(seen[0]));
        assert_eq!(again.scenario(), &spec.episode(split, seen[0]).expect("episode").scenario);
    }
}

#[test]
fn a_distribution_excludes_the_settings_it_draws() {
    for (field, cfg) in [
        ("perturbation", EnvConfig { perturbation: 0.25, ..config(Split::Train) }),
        ("wind_scale", EnvConfig { wind_scale: [0.5, 4.0], ..config(Split::Train) }),
    ] {
        let err = Env::new(cfg, 0).err().expect("refused");
        assert!(matches!(err, EnvError::Distribution(_)), "{err}");
        assert!(err.to_string().contains(&format!("{field}: the distribution draws")), "{err}");
    }
    let text = r#"{"scenarios": [], "distribution": {"split": "bogus"}}"#;
    let err = EnvConfig::from_json(text).err().expect("unknown split");
    assert!(err.to_string().contains("bogus"), "{err}");
}

#[test]
fn scenarios_beside_a_distribution_are_refused_naming_both() {
    let text = r#"{"scenarios": ["V1_02_medium"], "distribution": {"split": "train"}}"#;
    let both = EnvConfig::from_json(text).expect("parses");
    let err = Env::new(both, 0).err().expect("refused");
    assert!(matches!(err, EnvError::Conflicting { first: "scenarios", second: "distribution", .. }), "{err:?}");
    assert!(err.to_string().contains("scenarios and distribution are both given"), "{err}");
    // the struct form: the default scenario list beside a distribution is refused too
    let default_scenarios = EnvConfig { distribution: config(Split::Train).distribution, ..EnvConfig::default() };
    let err = default_scenarios.validate().expect_err("refused");
    assert!(matches!(err, EnvError::Conflicting { first: "scenarios", second: "distribution", .. }), "{err:?}");
    // a document without `scenarios` names none: the distribution alone is accepted
    let alone = EnvConfig::from_json(r#"{"distribution": {"split": "train"}, "max_episode_steps": 3}"#).expect("parses");
    assert!(alone.scenarios.is_empty(), "{:?}", alone.scenarios);
    let mut env = Env::new(alone, 7).expect("env");
    assert!(env.distribution_episode().is_some());
    env.step(&[0.0; 12]).expect("step");
    // and an empty list beside it, as the Python constructors send
    EnvConfig::from_json(r#"{"scenarios": [], "distribution": {"split": "train"}}"#).expect("parses").validate().expect("valid");
}
