//! A numerical blow-up ends the episode as the documented non-finite-state crash everywhere:
//! the env, the batch and the evaluation (it used to raise a configuration error from `step`).
use std::sync::Arc;

use quadgain_control::flight::{ControllerKind, CrashReason, FlightStatus};
use quadgain_control::regulator::{Regulator, ZeroRegulator};
use quadgain_control::ControlError;
use quadgain_env::eval::{calm_twin, evaluate};
use quadgain_env::{AutoReset, BatchEnv, BatchOutput, Env, EnvConfig, ResetOptions};
use quadgain_sim::{Perturbation, Scenario};

fn blow_up() -> ResetOptions {
    ResetOptions { wind_scale: Some(1e6), ..ResetOptions::default() }
}

#[test]
fn the_env_terminates_with_a_crash_instead_of_raising() {
    let mut env = Env::new(EnvConfig::default(), 1).unwrap();
    env.reset(1, &blow_up()).unwrap();
    let mut steps = 0;
    loop {
        let tr = env.step(&[0.0; 12]).expect("a blow-up is an episode end, not an error");
        steps += 1;
        if tr.terminated {
            assert!(matches!(tr.info.status, FlightStatus::Crashed(_)), "{:?}", tr.info.status);
            break;
        }
        assert!(steps < 50, "no crash under a 1e6 wind");
    }
    // a tiny mass diverges too
    let tiny = Perturbation { mass_scale: 1e-9, ..Perturbation::default() };
    match env.reset(2, &ResetOptions { perturbation: Some(tiny), ..ResetOptions::default() }) {
        Ok(()) => {
            let tr = env.step(&[0.0; 12]).expect("no error from step");
            assert!(tr.terminated || !tr.info.position_error_m.is_nan());
        }
        // or the perturbation is refused up front, by name
        Err(e) => assert!(e.to_string().contains("mass"), "{e}"),
    }
}

#[test]
fn the_batch_ends_diverging_episodes_without_raising() {
    let mut batch = BatchEnv::new(&EnvConfig::default(), 2, 1, 5).unwrap();
    let n = batch.observation_len();
    let mut obs = vec![0.0f32; 2 * n];
    batch.reset(None, None, &ResetOptions::default(), &mut obs).unwrap();
    // every env flies the blow-up: no error escapes, each crashes and is auto-reset
    batch.reset(Some(&[Some(1), Some(2)]), None, &blow_up(), &mut obs).unwrap();
    let (mut r, mut te, mut tr) = (vec![0.0; 2], vec![false; 2], vec![false; 2]);
    let mut infos = vec![None; 2];
    let mut ended = [false; 2];
    for _ in 0..60 {
        batch
            .step(
                &[0.0; 24],
                AutoReset::SameStep,
                BatchOutput { obs: &mut obs, rewards: &mut r, terminated: &mut te, truncated: &mut tr, infos: &mut infos },
            )
            .expect("the batch does not raise on a diverging env");
        for i in 0..2 {
            ended[i] |= te[i];
        }
    }
    assert!(ended.iter().all(|&e| e), "both diverging envs crashed and were reset");
    assert!(obs.iter().all(|v| v.is_finite()), "observations after the auto-reset are finite");
}

#[test]
fn a_flight_that_ends_in_its_first_period_is_a_failed_row() {
    let mut sc = Scenario::builtin("V2_03_difficult").unwrap();
    sc.disturbance.intensity_scale = 1e6;
    let path = Arc::new(sc.path.build(&sc.path_options).unwrap());
    let factory = || -> Result<Box<dyn Regulator>, ControlError> { Ok(Box::new(ZeroRegulator)) };
    for kind in [ControllerKind::CascadePid, ControllerKind::HybridFixed] {
        let (row, _) = evaluate(&sc, Arc::clone(&path), kind, 1, &factory).expect("a row, not an error");
        assert!(!row.success, "{kind}");
        assert!(row.crash_reason.is_some(), "{kind}: the reason is named");
        let _ = CrashReason::NonFiniteState.describe();
        let json = serde_json::to_string(&row).unwrap();
        assert!(json.contains("\"success\":false"), "{json}");
    }
}

#[test]
fn the_calm_twin_switches_every_disturbance_off() {
    let sc: Scenario = Scenario::from_json_str(
        r#"{"name": "x", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 2},
            "disturbance": {"preset": "thermal_convection", "intensity_scale": 2.0},
            "faults": {"motors": [{"motor": 2, "efficiency": 0.8, "start_s": 1}]}}"#,
        "test",
    )
    .unwrap();
    let calm = calm_twin(&sc);
    assert_eq!(calm.disturbance.intensity_scale, 0.0);
    assert!(calm.faults.motors.is_empty(), "motor faults removed");
    assert_eq!(calm.sensors, sc.sensors, "sensor noise stays (same draws)");
    assert_eq!(calm.perturbation, sc.perturbation);
}
