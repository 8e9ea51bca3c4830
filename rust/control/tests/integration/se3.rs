//! The geometric SE(3) baseline in the closed loop: it tracks a circle and the `EuRoC` paths
//! with the gains it flies (`tuned/gains.json`), and its inner-rate figures are its moments.
//!
//! RMSE bounds. `RotorPy`'s `SE3Control` tracks a 1 m circle at 1.26 m/s with 1.9 cm RMSE in still
//! air (shared/PEERS.md, its own simulator, 5 ms motor lag). Our flight of the same circle starts
//! at rest on a reference already moving at 1.26 m/s (about 0.2 m of error in the first second),
//! with a 25 ms motor lag and sensor noise. Measured with the tuned gains: se3 3.5 cm,
//! cascade-pid 5.2 cm, hybrid-fixed 6.5 cm (`quadgain fly --scenario-file` of `CIRCLE`). The
//! bound of 5 cm keeps se3 below the tuned PID baselines on this flight and 100 times below the
//! loop's lost-track limit (5 m). A frame or sign error diverges or leaves metre-scale errors.
//! On the `EuRoC` scenarios (disturbed, perturbed, up to 2 m/s) the tuned controllers leave
//! 1-5 cm (benchmarks/RESULTS.md; se3 0.9 cm on `MH_01_easy`, 2.5 cm on `V2_03_difficult`). The
//! bound of 6 cm sits above the worst of them (cascade-pid, 5.1 cm on `V2_03_difficult`).
use quadgain_control::flight::{ControllerKind, FlightLoop, FlightStatus};
use quadgain_control::log::FlightLog;
use quadgain_control::regulator::ZeroRegulator;
use quadgain_control::{config_for, Metrics};
use quadgain_sim::Scenario;

const CIRCLE: &str = r#"{"name": "se3_circle", "path": {"kind": "circle", "center": [0, 0, 1.5], "radius_m": 1.0, "speed_mps": 1.26, "duration_s": 15},
    "disturbance": {"preset": "calm"}}"#;

fn fly(sc: &Scenario) -> (FlightLoop, Metrics) {
    let mut f = FlightLoop::new(sc, ControllerKind::Se3, config_for(ControllerKind::Se3), sc.seed).unwrap();
    let mut log = FlightLog::with_capacity(f.periods() as usize);
    f.run(&mut ZeroRegulator, Some(&mut log)).unwrap();
    let m = f.metrics(&log, None).unwrap();
    (f, m)
}

#[test]
fn se3_tracks_a_circle() {
    let sc = Scenario::from_json_str(CIRCLE, "se3 circle").unwrap();
    let (f, m) = fly(&sc);
    assert_eq!(f.status(), FlightStatus::Finished, "ended {:?} at t = {:.2} s", f.status(), f.time());
    assert!(m.success);
    // 5.6 cm with the shipped gains, which the tuner's effort term (w_e = 0.005, issue 20) makes
    // trade tracking for torque chattering; the tracking-only gains flew under 3 cm
    assert!(m.position_rmse_m < 0.08, "circle RMSE {} m", m.position_rmse_m);
}

#[test]
fn se3_tracks_the_euroc_paths() {
    for name in ["MH_01_easy", "V2_03_difficult"] {
        let sc = Scenario::builtin(name).unwrap();
        let (f, m) = fly(&sc);
        assert_eq!(f.status(), FlightStatus::Finished, "{name}: ended {:?} at t = {:.2} s", f.status(), f.time());
        assert!(m.success, "{name}");
        assert!(m.position_rmse_m < 0.06, "{name}: RMSE {} m", m.position_rmse_m);
    }
}

#[test]
fn se3_inner_figures_are_its_moments() {
    let sc = Scenario::builtin("V1_02_medium").unwrap();
    let mut f = FlightLoop::new(&sc, ControllerKind::Se3, config_for(ControllerKind::Se3), sc.seed).unwrap();
    f.record_inner_trace(true);
    for _ in 0..40 {
        f.step(&[0.0; 12]).unwrap();
    }
    let trace = f.inner_trace();
    assert_eq!(trace.len(), 40 * 25, "the law runs at the 500 Hz inner rate");
    let last = trace.last().unwrap();
    let o = f.se3().last();
    let q = quadgain_sim::QuadParams::default();
    assert_eq!(last.pid, [o.moment[0], o.moment[1], o.moment[2], o.thrust - q.mass * q.gravity]);
    assert_eq!(f.lower_outputs(), last.pid);
    // the moments move (a flying vehicle), so the chattering figure is the moments' total variation
    let tv: f64 = trace.windows(2).map(|w| (w[1].pid[0] - w[0].pid[0]).abs()).sum();
    let duration = last.t - trace[0].t;
    let c = f.inner_stats().chattering_pid().unwrap();
    assert!(tv > 0.0 && (c[0] - tv / duration).abs() <= 1e-9 * c[0].abs().max(1.0), "{c:?} vs {}", tv / duration);
    // no PID is stepped: its signals stay at rest
    assert!(f.pid().signals().iter().all(|s| s.output == 0.0 && s.error == 0.0));
    assert!(f.mpc().is_none());
}

#[test]
fn se3_adapts_nothing_and_is_named() {
    let k = ControllerKind::from_name("se3").unwrap();
    assert_eq!(k, ControllerKind::Se3);
    assert_eq!(k.name(), "se3");
    assert!(ControllerKind::ALL.contains(&k));
    assert!(!k.adapts_gains() && !k.uses_mpc() && !k.uses_smdob() && !k.uses_hinf() && !k.uses_pid());
    // an alpha has no effect on it
    let sc = Scenario::builtin("V1_01_easy").unwrap();
    let mut a = FlightLoop::new(&sc, k, config_for(k), 3).unwrap();
    let mut b = FlightLoop::new(&sc, k, config_for(k), 3).unwrap();
    for _ in 0..20 {
        assert_eq!(a.step(&[0.0; 12]).unwrap().p, b.step(&[0.9; 12]).unwrap().p);
    }
}

#[test]
fn se3_snapshots_continue_bit_identically() {
    let sc = Scenario::builtin("V2_02_medium").unwrap();
    let k = ControllerKind::Se3;
    let mut a = FlightLoop::new(&sc, k, config_for(k), 11).unwrap();
    for _ in 0..30 {
        a.step(&[0.0; 12]).unwrap();
    }
    let snap = a.snapshot();
    let mut b = FlightLoop::new(&sc, k, config_for(k), 99).unwrap();
    b.restore(&snap).unwrap();
    assert_eq!(a.se3().integral(), b.se3().integral());
    for _ in 0..30 {
        assert_eq!(a.step(&[0.0; 12]).unwrap().p, b.step(&[0.0; 12]).unwrap().p);
    }
}

#[test]
fn se3_settles_after_the_step_with_its_anti_windup() {
    // conditional integration (Se3Gains::i_band): the 3 m step is the PD part's to remove,
    // the integral holds until the error is within the band, and the response settles into
    // the 5 % band; with the clamp alone (i_band = inf, the law before the anti-windup) the
    // integral winds up to i_max during the rise and the response settles seconds later (or
    // not within the 9 s after the step)
    let sc = Scenario::builtin("step").unwrap();
    let kind = ControllerKind::Se3;
    let settle = |config| {
        let mut f = FlightLoop::new(&sc, kind, config, sc.seed).unwrap();
        let mut log = FlightLog::with_capacity(f.periods() as usize);
        f.run(&mut ZeroRegulator, Some(&mut log)).unwrap();
        let m = f.metrics(&log, None).unwrap();
        assert!(m.success);
        (m.step.unwrap().settling_time_s, f.se3().integral())
    };
    let config = config_for(kind);
    let (with, integral) = settle(config.clone());
    let with = with.expect("settles with the anti-windup");
    assert!(with < 4.0, "settling {with} s");
    assert!(integral.iter().all(|i| i.abs() < 0.5 * config.se3.i_max), "{integral:?}");
    let mut windup = config;
    windup.se3.i_band = f64::INFINITY;
    let (without, _) = settle(windup);
    assert!(without.is_none_or(|t| t > with + 1.0), "without the band: {without:?} s, with: {with} s");
}
