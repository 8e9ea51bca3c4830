//! Snapshots: exact continuation, and refusal (named) of any snapshot that does not belong to
//! the env it is restored into; the one seeding rule shared by the env and the batch.
use proptest::prelude::*;
use quadgain_control::ControllerKind;
use quadgain_env::{AutoReset, BatchEnv, BatchOutput, Env, EnvConfig, EnvError, EnvSnapshot, ResetOptions, SnapshotError};

fn step_config() -> EnvConfig {
    EnvConfig { scenarios: vec!["step".into()], max_episode_steps: Some(100), ..EnvConfig::default() }
}

fn action(k: usize) -> [f64; 12] {
    std::array::from_fn(|i| ((k * 12 + i) as f64 * 0.37).sin())
}

/// `(reward, terminated, truncated, observation)` of `n` steps from `start`.
fn run(env: &mut Env, start: usize, n: usize) -> Vec<(f64, bool, bool, Vec<f32>)> {
    let mut obs = vec![0.0; env.observation_len()];
    (start..start + n)
        .map(|k| {
            let tr = env.step(&action(k)).unwrap();
            env.write_observation(&mut obs).unwrap();
            (tr.reward, tr.terminated, tr.truncated, obs.clone())
        })
        .collect()
}

fn snapshot_value(env: &Env) -> serde_json::Value {
    serde_json::from_slice(&env.snapshot().to_json().unwrap()).unwrap()
}

fn restore_value(env: &mut Env, v: &serde_json::Value) -> Result<(), EnvError> {
    let snap = EnvSnapshot::from_json(&serde_json::to_vec(v).unwrap())?;
    env.restore(&snap)
}

#[test]
fn snapshot_bytes_continue_bit_identically_in_another_env() {
    let mut a = Env::new(step_config(), 5).unwrap();
    run(&mut a, 0, 20);
    let bytes = a.snapshot().to_json().unwrap();
    let first = run(&mut a, 20, 30);
    let mut b = Env::new(step_config(), 99).unwrap();
    b.restore(&EnvSnapshot::from_json(&bytes).unwrap()).unwrap();
    assert_eq!(run(&mut b, 20, 30), first, "restored env diverges");
}

#[test]
fn snapshot_of_another_config_is_refused_by_name() {
    let hybrid = Env::new(step_config(), 1).unwrap();
    let snap = hybrid.snapshot();
    for other in [
        EnvConfig { controller: ControllerKind::HybridNoHinf, ..step_config() },
        EnvConfig { scenarios: vec!["V1_02_medium".into()], ..step_config() },
        EnvConfig { max_episode_steps: Some(99), ..step_config() },
        EnvConfig { window: 8, ..step_config() },
        EnvConfig { wind_scale: [1.0, 1.5], ..step_config() },
    ] {
        let mut env = Env::new(other, 1).unwrap();
        let err = env.restore(&snap).unwrap_err();
        assert!(matches!(err, EnvError::Snapshot(SnapshotError::ConfigMismatch { .. })), "{err}");
        assert!(err.to_string().contains("another env configuration"), "{err}");
    }
}

#[test]
fn fingerprint_is_stable_and_covers_every_field() {
    let base = step_config();
    assert_eq!(base.fingerprint(), step_config().fingerprint());
    assert_eq!(base.fingerprint(), EnvConfig::from_json(&serde_json::to_string(&base).unwrap()).unwrap().fingerprint());
    let mut reward = base.reward;
    reward.crash_penalty = 5.0;
    let variants = [
        EnvConfig { outer_hz: 25, ..base.clone() },
        EnvConfig { perturbation: 0.1, ..base.clone() },
        EnvConfig { reward, ..base.clone() },
        EnvConfig { max_episode_steps: None, ..base.clone() },
        EnvConfig { controller: ControllerKind::HybridNoHinf, ..base.clone() },
    ];
    for v in &variants {
        assert_ne!(v.fingerprint(), base.fingerprint(), "{v:?}");
    }
}

#[test]
fn version_unknown_keys_and_counters_are_refused() {
    let mut env = Env::new(step_config(), 2).unwrap();
    run(&mut env, 0, 3);
    let good = snapshot_value(&env);

    let mut v = good.clone();
    v["version"] = 2.into();
    let err = restore_value(&mut env, &v).unwrap_err();
    assert!(matches!(err, EnvError::Snapshot(SnapshotError::Version { .. })), "{err}");
    v.as_object_mut().unwrap().remove("version");
    assert!(restore_value(&mut env, &v).unwrap_err().to_string().contains("version none"));

    let mut v = good.clone();
    v["bogus"] = 1.into();
    let err = restore_value(&mut env, &v).unwrap_err();
    assert!(err.to_string().contains("bogus"), "{err}");

    for steps in [10_000_000_000_000_000_000_u64, 101] {
        let mut v = good.clone();
        v["steps"] = steps.into();
        let err = restore_value(&mut env, &v).unwrap_err();
        assert!(matches!(err, EnvError::Snapshot(SnapshotError::Steps { .. })), "{err}");
        assert!(err.to_string().contains("limit of 100"), "{err}");
    }
    let mut v = good.clone();
    v["steps"] = 7.into();
    let err = restore_value(&mut env, &v).unwrap_err();
    assert!(err.to_string().contains("disagrees with the flight's 3 periods"), "{err}");
    assert!(env.is_done(), "an env left inconsistent must refuse to step");
    restore_value(&mut env, &good).unwrap();
    assert!(!env.is_done());
}

#[test]
fn batch_env_i_flies_as_a_single_env_seeded_s_plus_i() {
    let config = EnvConfig { max_episode_steps: Some(5), ..step_config() };
    let n = 3;
    let mut batch = BatchEnv::new(&config, n, 1, 40).unwrap();
    let mut singles: Vec<Env> = (0..n).map(|i| Env::new(config.clone(), 40 + i as u64).unwrap()).collect();
    let ol = batch.observation_len();
    let (mut obs, mut rewards, mut term, mut trunc, mut infos) =
        (vec![0.0; n * ol], vec![0.0; n], vec![false; n], vec![false; n], vec![None; n]);
    let mut single_obs = vec![0.0; ol];
    // 13 steps of 5-step episodes: three same-step auto-resets, each from the env's stream
    for k in 0..13 {
        let actions: Vec<f64> = (0..n).flat_map(|_| action(k)).collect();
        let out = BatchOutput { obs: &mut obs, rewards: &mut rewards, terminated: &mut term, truncated: &mut trunc, infos: &mut infos };
        batch.step(&actions, AutoReset::SameStep, out).unwrap();
        for (i, env) in singles.iter_mut().enumerate() {
            let tr = env.step(&action(k)).unwrap();
            if tr.truncated {
                env.reset_seeded(None, &ResetOptions::default()).unwrap();
            }
            env.write_observation(&mut single_obs).unwrap();
            assert_eq!(rewards[i], tr.reward, "env {i} step {k}");
            assert_eq!(&obs[i * ol..(i + 1) * ol], single_obs.as_slice(), "env {i} step {k}");
            assert_eq!(batch.env(i).unwrap().episode_seed(), env.episode_seed());
        }
    }
}

#[test]
fn batch_limits_are_checked_before_building() {
    let err = BatchEnv::new(&step_config(), 100_000, 1, 0).err().unwrap();
    assert!(matches!(err, EnvError::Limit { name: "num_envs", limit: 4096, .. }), "{err}");
    let err = BatchEnv::new(&step_config(), 1, 10_000, 0).err().unwrap();
    assert!(matches!(err, EnvError::Limit { name: "num_threads", limit: 256, .. }), "{err}");
    let wide = EnvConfig { window: 4096, ..step_config() };
    let err = BatchEnv::new(&wide, 4096, 1, 0).err().unwrap();
    assert!(err.to_string().contains("observation floats"), "{err}");
}

#[test]
fn scenario_plant_dt_is_named() {
    let mut scenario = quadgain_sim::Scenario::builtin("step").unwrap();
    scenario.plant.dt = 0.05;
    let config = EnvConfig { scenarios: vec![], scenario_json: Some(scenario), ..EnvConfig::default() };
    let err = Env::new(config, 0).err().unwrap().to_string();
    assert!(err.contains("scenario_json.plant.dt") && err.contains("0.001"), "{err}");
    assert!(!err.starts_with("physics_hz"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Arbitrary bytes never panic the snapshot parser.
    #[test]
    fn arbitrary_bytes_parse_or_fail_by_name(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        if let Err(e) = EnvSnapshot::from_json(&bytes) {
            prop_assert!(matches!(e, EnvError::Snapshot(_)), "{e}");
        }
    }
}

/// A real snapshot with one top-level field replaced by an arbitrary JSON value (or removed):
/// parsing and restoring either succeed or give a named error, never a panic.
#[test]
fn mutated_snapshots_restore_or_fail_by_name() {
    let mut env = Env::new(step_config(), 3).unwrap();
    run(&mut env, 0, 4);
    let good = snapshot_value(&env);
    // the runner takes a `Fn`: the env is borrowed mutably inside it
    let env = std::cell::RefCell::new(env);
    let keys: Vec<String> = good.as_object().unwrap().keys().cloned().collect();
    let value = prop_oneof![
        Just(serde_json::Value::Null),
        any::<bool>().prop_map(serde_json::Value::from),
        any::<u64>().prop_map(serde_json::Value::from),
        any::<i64>().prop_map(serde_json::Value::from),
        any::<f64>().prop_map(serde_json::Value::from),
        ".{0,12}".prop_map(serde_json::Value::from),
        proptest::collection::vec(any::<u32>(), 0..4).prop_map(serde_json::Value::from),
    ];
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig { cases: 128, ..ProptestConfig::default() });
    runner
        .run(&(0..keys.len(), proptest::option::of(value)), |(k, v)| {
            let mut s = good.clone();
            match v {
                Some(v) => s[&keys[k]] = v,
                None => {
                    s.as_object_mut().unwrap().remove(&keys[k]);
                }
            }
            if let Err(e) = restore_value(&mut env.borrow_mut(), &s) {
                prop_assert!(!e.to_string().is_empty());
            }
            // whatever happened, the good snapshot still restores
            restore_value(&mut env.borrow_mut(), &good).map_err(|e| TestCaseError::fail(e.to_string()))?;
            Ok(())
        })
        .unwrap();
}
