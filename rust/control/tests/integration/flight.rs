//! The closed loop: every controller flies every EuRoC scenario; rates, names, seeds, snapshots.
use std::sync::Arc;

use quadgain_control::flight::{ControllerKind, FlightConfig, FlightLoop, FlightStatus};
use quadgain_control::learned::LearnedRegulator;
use quadgain_control::regulator::{Regulator, ZeroRegulator};
use quadgain_control::{config_for, tuned, ControlError};
use quadgain_nn::Transformer;
use quadgain_sim::Scenario;

const EUROC: [&str; 5] = ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"];

fn fixture_net() -> Arc<Transformer> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../nn/tests/fixtures");
    let w = std::path::Path::new(dir).join("model.safetensors");
    let m = std::path::Path::new(dir).join("model.json");
    Arc::new(Transformer::load(&w, &m).expect("the committed nn fixture loads"))
}

fn regulator_for(kind: ControllerKind) -> Box<dyn Regulator> {
    if kind.adapts_gains() {
        Box::new(LearnedRegulator::new(fixture_net()).expect("fixture net fits the loop"))
    } else {
        Box::new(ZeroRegulator)
    }
}

#[test]
fn every_controller_flies_every_euroc_scenario_to_the_end() {
    for name in EUROC {
        let sc = Scenario::builtin(name).unwrap();
        let path = Arc::new(sc.path.build(&sc.path_options).unwrap());
        for kind in ControllerKind::ALL {
            let mut f = FlightLoop::with_path(&sc, Arc::clone(&path), kind, config_for(kind), sc.seed).unwrap();
            let mut reg = regulator_for(kind);
            let outcome = f.run(reg.as_mut(), None).unwrap();
            assert_eq!(f.status(), FlightStatus::Finished, "{name} / {kind}: ended {:?} at t = {:.2} s", f.status(), f.time());
            assert!(!outcome.crashed && !outcome.geofence_breach, "{name} / {kind}");
            assert!((f.time() - f.duration()).abs() <= 0.05 + 1e-9, "{name} / {kind}: flew {} of {} s", f.time(), f.duration());
        }
    }
}

#[test]
fn unknown_controller_lists_the_valid_names() {
    let e = ControllerKind::from_name("pid-only").unwrap_err().to_string();
    for k in ControllerKind::ALL {
        assert!(e.contains(k.name()), "`{e}` should list {}", k.name());
    }
    assert!(e.contains("pid-only"));
}

#[test]
fn rates_must_divide_evenly() {
    let sc = Scenario::builtin("hover").unwrap();
    let mut c = FlightConfig::default();
    c.inner_hz = 300;
    let e = FlightLoop::new(&sc, ControllerKind::HybridFixed, c, 1).err().unwrap();
    assert!(matches!(e, ControlError::InvalidParameter { name: "inner_hz", .. }), "{e}");
    let mut c = FlightConfig::default();
    c.outer_hz = 30;
    let e = FlightLoop::new(&sc, ControllerKind::HybridFixed, c, 1).err().unwrap();
    assert!(matches!(e, ControlError::InvalidParameter { name: "outer_hz", .. }), "{e}");
    let mut c = FlightConfig::default();
    c.outer_hz = 50;
    let e = FlightLoop::new(&sc, ControllerKind::HybridFixed, c.clone(), 1).err().unwrap();
    assert!(matches!(e, ControlError::InvalidParameter { name: "mpc.dt_s", .. }), "{e}");
    c.mpc.dt_s = 0.02;
    FlightLoop::new(&sc, ControllerKind::HybridFixed, c, 1).expect("50 Hz outer loop with a 20 ms MPC period is valid");
}

fn positions(kind: ControllerKind, seed: u64, periods: usize) -> Vec<[f64; 3]> {
    let sc = Scenario::builtin("V2_03_difficult").unwrap();
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), seed).unwrap();
    (0..periods).map(|_| f.step(&[0.2; 12]).unwrap().p).collect()
}

#[test]
fn same_seed_is_bit_identical_and_seeds_differ() {
    for kind in [ControllerKind::CascadePid, ControllerKind::Hybrid] {
        let a = positions(kind, 5, 60);
        assert_eq!(a, positions(kind, 5, 60), "{kind}: same seed");
        assert_ne!(a, positions(kind, 6, 60), "{kind}: different seeds");
    }
}

#[test]
fn snapshot_restore_continues_bit_identically() {
    let sc = Scenario::builtin("V1_02_medium").unwrap();
    let kind = ControllerKind::Hybrid;
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), 3).unwrap();
    let mut alpha = [0.0; 12];
    for k in 0..40 {
        alpha[k % 12] = 0.5 - (k as f64) / 40.0;
        f.step(&alpha).unwrap();
    }
    let snap = f.snapshot();
    let json = serde_json::to_string(&snap).unwrap();
    let first: Vec<_> = (0..60).map(|_| f.step(&alpha).unwrap().p).collect();
    let mut g = FlightLoop::new(&sc, kind, config_for(kind), 99).unwrap();
    g.restore(&serde_json::from_str(&json).unwrap()).unwrap();
    let second: Vec<_> = (0..60).map(|_| g.step(&alpha).unwrap().p).collect();
    assert_eq!(first, second);
    let cascade = FlightLoop::new(&sc, ControllerKind::CascadePid, config_for(ControllerKind::CascadePid), 3).unwrap();
    let e = g.restore(&cascade.snapshot()).unwrap_err();
    assert!(matches!(e, ControlError::SnapshotWindow { .. } | ControlError::SnapshotMpcMismatch { .. }), "{e}");
}

#[test]
fn disabling_the_observer_changes_nothing_else() {
    // identical configuration apart from the kind's observer flag ...
    // the two kinds differ in the observer flag only (each flies its own tuned gains in a
    // comparison; here both fly hybrid-fixed's configuration)
    let (k1, k2) = (ControllerKind::HybridFixed, ControllerKind::HybridNoSmdob);
    assert!(k1.uses_smdob() && !k2.uses_smdob());
    assert_eq!((k1.uses_mpc(), k1.uses_hinf()), (k2.uses_mpc(), k2.uses_hinf()));
    let a = config_for(k1);
    // ... and the observer acts only through its estimates: with them scaled to zero, the
    // hybrid flies bit-identically to the hybrid without an observer
    let sc = Scenario::builtin("V2_03_difficult").unwrap();
    let path = Arc::new(sc.path.build(&sc.path_options).unwrap());
    let fly = |kind: ControllerKind, config: FlightConfig| {
        let mut f = FlightLoop::with_path(&sc, Arc::clone(&path), kind, config, 4).unwrap();
        (0..300).map(|_| f.step(&[0.0; 12]).unwrap().p).collect::<Vec<_>>()
    };
    let mut zeroed = a.clone();
    zeroed.observer_scale = 0.0;
    assert_eq!(fly(ControllerKind::HybridFixed, zeroed), fly(ControllerKind::HybridNoSmdob, a.clone()));
    assert_ne!(fly(ControllerKind::HybridFixed, a.clone()), fly(ControllerKind::HybridNoSmdob, a), "the observer matters");
}

#[test]
fn the_embedded_gains_file_parses() {
    let t = tuned::embedded();
    for name in t.controllers.keys() {
        ControllerKind::from_name(name).unwrap();
    }
    let _ = tuned::gains(ControllerKind::Hybrid);
}

#[test]
fn the_gains_file_round_trips_byte_for_byte() {
    // `quadgain tune --controllers X` re-reads the file and rewrites it with X's entry replaced:
    // the other entries keep their bytes only if parse + write is the identity on the file
    let t = tuned::TunedGains::from_json(tuned::TUNED_JSON, "tuned/gains.json").unwrap();
    assert_eq!(serde_json::to_string_pretty(&t).unwrap() + "\n", tuned::TUNED_JSON);
}

#[test]
fn a_crash_is_a_status_with_a_reason() {
    let sc = Scenario::builtin("hover").unwrap();
    let mut c = config_for(ControllerKind::CascadePid);
    // absurd attitude gains would destabilise the inner loop: the certificate refuses them
    let mut absurd = c.clone();
    absurd.pid.base.kp = [1.0e5, 1.0e5, 50.0, 22.0];
    absurd.pid.base.kd = [0.1, 0.1, 11.0, 7.4];
    assert!(matches!(
        FlightLoop::new(&sc, ControllerKind::CascadePid, absurd, 1).err(),
        Some(ControlError::GainMargin { stable: false, .. })
    ));
    // a tilt limit no flight can keep: the first noisy attitude is a crash
    c.limits.max_tilt_rad = 1e-9;
    let mut f = FlightLoop::new(&sc, ControllerKind::CascadePid, c, 1).unwrap();
    let outcome = f.run(&mut ZeroRegulator, None).unwrap();
    assert!(outcome.crashed, "{:?}", f.status());
    assert!(matches!(f.status(), FlightStatus::Crashed(_)));
    assert!(matches!(f.step(&[0.0; 12]), Err(ControlError::Finished)));
}

#[test]
fn mpc_accessors_re_pose_the_flights_qps_exactly() {
    use quadgain_control::mpc::Mpc;
    let sc = Scenario::builtin("V1_02_medium").unwrap();
    let kind = ControllerKind::HybridFixed;
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), sc.seed).unwrap();
    assert!(f.mpc_input().is_none(), "no MPC step yet");
    let mpc = f.mpc().expect("hybrid-fixed flies an MPC");
    let mut fresh = Mpc::new(mpc.config().clone(), *mpc.vehicle()).unwrap();
    for k in 0..60 {
        let memory = f.mpc().unwrap().memory();
        f.step(&[0.0; 12]).unwrap();
        let input = f.mpc_input().expect("an MPC step was taken");
        fresh.restore_memory(&memory).unwrap();
        let sol = fresh.solve_with_attitude(&input.x0, &input.attitude, input.yaw, input.reference, &input.d_hat);
        let (flown, replayed) = (f.mpc().unwrap().qp_vectors(), fresh.qp_vectors());
        assert_eq!((flown.yaw, flown.q, flown.b), (replayed.yaw, replayed.q, replayed.b), "step {k}: same QP");
        assert_eq!(flown.z, replayed.z, "step {k}: same solution ({:?})", sol.status);
        assert_eq!(f.mpc().unwrap().previous_input(), sol.u, "step {k}: same command");
    }
    f.reset(sc.seed).unwrap();
    assert!(f.mpc_input().is_none(), "reset forgets the last MPC input");
    let cascade = FlightLoop::new(&sc, ControllerKind::CascadePid, config_for(ControllerKind::CascadePid), sc.seed).unwrap();
    assert!(cascade.mpc().is_none() && cascade.mpc_input().is_none(), "the cascade flies no MPC");
}

#[test]
fn loops_sharing_one_mpc_fly_exactly_like_independent_loops() {
    use quadgain_control::mpc::{MpcConfig, MpcShared, MpcStatus, VehicleModel};
    use std::sync::Mutex;
    let sc = Scenario::builtin("V2_03_difficult").unwrap();
    let path = Arc::new(sc.path.build(&sc.path_options).unwrap());
    let kind = ControllerKind::Hybrid;
    let mut config = config_for(kind);
    // every MPC step through the one shared Clarabel solver, the loops' yaws differing
    config.mpc.force_clarabel = true;
    let mut clarabel = 0;
    // a source that builds once and hands the same part out afterwards
    let built: Mutex<Option<Arc<MpcShared>>> = Mutex::new(None);
    let builds = Mutex::new(0);
    let source = |c: &MpcConfig, v: &VehicleModel| {
        let mut slot = built.lock().unwrap();
        if slot.is_none() {
            *builds.lock().unwrap() += 1;
            *slot = Some(Arc::new(MpcShared::new(c.clone(), *v)?));
        }
        Ok(Arc::clone(slot.as_ref().unwrap()))
    };
    let mut shared = vec![
        FlightLoop::with_shared_mpc(&sc, Arc::clone(&path), kind, config.clone(), 11, &source).unwrap(),
        FlightLoop::with_shared_mpc(&sc, Arc::clone(&path), kind, config.clone(), 12, &source).unwrap(),
    ];
    shared.push(shared[0].fork(kind, config.clone(), 13).unwrap());
    assert_eq!(*builds.lock().unwrap(), 1, "one MPC part built for three loops");
    let mut independent: Vec<_> =
        [11, 12, 13].iter().map(|&s| FlightLoop::with_path(&sc, Arc::clone(&path), kind, config.clone(), s).unwrap()).collect();
    let mut alpha = [0.0; 12];
    for k in 0..200 {
        alpha[k % 12] = 0.6 - (k as f64) / 200.0;
        for (a, b) in independent.iter_mut().zip(shared.iter_mut()) {
            let (ia, ib) = (a.step(&alpha).unwrap(), b.step(&alpha).unwrap());
            clarabel += usize::from(ia.mpc_status != Some(MpcStatus::FastPath));
            assert_eq!(
                (ia.t, ia.p, ia.p_ref, ia.position_error_m, ia.mpc_status, ia.mpc_fallback, ia.chattering, ia.control_increment),
                (ib.t, ib.p, ib.p_ref, ib.position_error_m, ib.mpc_status, ib.mpc_fallback, ib.chattering, ib.control_increment),
                "period {k}"
            );
            assert_eq!(ia.status, ib.status, "period {k}");
        }
    }
    assert_eq!(clarabel, 600, "every period solved by Clarabel");
    for (a, b) in independent.iter().zip(&shared) {
        assert_eq!(a.snapshot(), b.snapshot(), "whole state after 200 periods");
    }
    // a source handing out a part of another configuration is refused
    let other = Arc::new(MpcShared::new(MpcConfig { np: 10, nc: 4, ..config.mpc.clone() }, VehicleModel::default()).unwrap());
    let wrong = |_: &MpcConfig, _: &VehicleModel| Ok(Arc::clone(&other));
    let e = FlightLoop::with_shared_mpc(&sc, path, kind, config, 1, &wrong).err().unwrap();
    assert!(matches!(e, ControlError::SharedMpcMismatch), "{e}");
}
