//! The closed loop's own correctness (issue: "make the closed loop right before anything learns
//! on it"). Each test failed on the loop before its fix:
//! * the observers omitted the vehicle's drag, which the MPC also models: in still air the
//!   translational estimate held `-k_d v / m` (0.6 m/s^2 at 3 m/s) and the MPC counted drag twice;
//! * the vertical disturbance was compensated by the MPC (translational `d_z`) and by the PID's
//!   thrust feedforward (attitude bank's `d_z`): 1.7 times;
//! * the observers were fed the commanded thrust and torques, so the 25 ms motor lag leaked in;
//! * the shipped gains had unstable corners of the alpha box;
//! * attitude oscillation and chattering were computed from 20 Hz records.
use quadgain_control::flight::{ControllerKind, FlightLoop, FlightStatus};
use quadgain_control::log::FlightLog;
use quadgain_control::metrics::high_pass_rms;
use quadgain_control::pid::{PidGains, ALPHA_BOX_MARGIN, KD_SPAN, KI_SPAN, KP_SPAN};
use quadgain_control::regulator::ZeroRegulator;
use quadgain_control::{config_for, tuned, ControlError};
use quadgain_sim::Scenario;

fn scenario(json: &str) -> Scenario {
    Scenario::from_json_str(json, "test scenario").unwrap()
}

fn fly(sc: &Scenario, kind: ControllerKind, seed: u64) -> (FlightLoop, FlightLog) {
    let mut f = FlightLoop::new(sc, kind, config_for(kind), seed).unwrap();
    let mut log = FlightLog::with_capacity(f.periods() as usize);
    f.run(&mut ZeroRegulator, Some(&mut log)).unwrap();
    (f, log)
}

/// A 3 m/s circle in still air with noise-free sensors: nothing for the observers to estimate.
const STILL_AIR_3MPS: &str = r#"{"name": "still_circle", "path": {"kind": "circle", "center": [0, 0, 1.5],
    "radius_m": 6.0, "speed_mps": 3.0, "duration_s": 12}, "disturbance": {"preset": "calm"},
    "sensors": {"position_std_m": 0, "velocity_std_mps": 0, "attitude_std_rad": 0, "rate_std_radps": 0}}"#;

#[test]
fn in_still_air_the_observers_estimate_no_disturbance_at_3_mps() {
    let sc = scenario(STILL_AIR_3MPS);
    let (f, log) = fly(&sc, ControllerKind::HybridFixed, 1);
    assert_eq!(f.status(), FlightStatus::Finished);
    let mut worst_tr: f64 = 0.0;
    let mut worst_z: f64 = 0.0;
    let mut speed: f64 = 0.0;
    // after the first 2 s (the start at full speed from rest is a real transient)
    for r in log.records().iter().filter(|r| r.t > 2.0) {
        let d = r.d_hat_translational;
        worst_tr = worst_tr.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
        worst_z = worst_z.max(r.d_hat[3].abs());
        speed = speed.max((r.v[0] * r.v[0] + r.v[1] * r.v[1]).sqrt());
    }
    assert!(speed > 2.8, "flew at {speed} m/s");
    assert!(worst_tr < 0.02, "translational estimate {worst_tr} m/s^2 in still air at 3 m/s (drag is the MPC's)");
    assert!(worst_z < 0.02, "vertical estimate {worst_z} m/s^2 in still air");
}

/// Hover with a constant 4 m/s downdraft from t = 0: a vertical force step of
/// `k_d * 4 / m = 0.83 m/s^2` on a vehicle at rest.
const DOWNDRAFT: &str = r#"{"name": "downdraft", "path": {"kind": "hover", "position": [0, 0, 1.5], "duration_s": 8},
    "disturbance": {"components": [{"constant": {"velocity_mps": [0, 0, -4.0]}}]},
    "sensors": {"position_std_m": 0, "velocity_std_mps": 0, "attitude_std_rad": 0, "rate_std_radps": 0}}"#;

#[test]
fn a_vertical_force_step_is_compensated_once_without_overshoot() {
    let sc = scenario(DOWNDRAFT);
    let (_, log) = fly(&sc, ControllerKind::HybridFixed, 1);
    let z_err: Vec<f64> = log.records().iter().map(|r| r.p[2] - r.p_ref[2]).collect();
    // the downdraft pushes the vehicle down first
    let sag = z_err.iter().copied().fold(0.0_f64, f64::min);
    assert!(sag < -1e-3, "the disturbance is felt: {sag}");
    // over-compensation (1.7x) drives it up past the reference; compensated once it is not
    let rise = z_err.iter().copied().fold(0.0_f64, f64::max);
    assert!(rise < 0.25 * sag.abs(), "overshoot above the reference {rise} m after a sag of {sag} m");
    // and the vertical estimate converges to the force (Kff_z = 0.7 of it is fed forward)
    let last = log.records().last().unwrap();
    assert!((last.d_hat[3] - (-0.25 * 4.0 / 1.2)).abs() < 0.05, "d_z estimate {}", last.d_hat[3]);
    // the MPC is not handed the vertical estimate
    assert!(last.d_hat_translational[2] < -0.5, "the translational bank still sees it: {}", last.d_hat_translational[2]);
}

#[test]
fn the_mpc_is_handed_the_horizontal_estimate_only() {
    let sc = scenario(DOWNDRAFT);
    let kind = ControllerKind::HybridFixed;
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), 1).unwrap();
    for _ in 0..40 {
        f.step(&[0.0; 12]).unwrap();
    }
    let input = f.mpc_input().unwrap();
    assert_eq!(input.d_hat.z, 0.0, "vertical disturbance goes to the PID's thrust feedforward only");
}

#[test]
fn every_corner_of_the_alpha_box_of_the_shipped_gains_is_stable() {
    let t = tuned::embedded();
    assert!(!t.controllers.is_empty());
    for (name, g) in &t.controllers {
        g.pid.check_alpha_box().unwrap_or_else(|e| panic!("{name}: {e}"));
        // every corner, not only the analytic worst one: Routh for s^3 + Kd s^2 + Kp s + Ki
        for corner in 0..8 {
            let s = |bit: usize, span: f64| if corner & (1 << bit) == 0 { 1.0 - span } else { 1.0 + span };
            for c in 0..4 {
                let (kp, ki, kd) = (g.pid.kp[c] * s(0, KP_SPAN), g.pid.ki[c] * s(1, KI_SPAN), g.pid.kd[c] * s(2, KD_SPAN));
                assert!(kd * kp > ALPHA_BOX_MARGIN * ki - 1e-9, "{name} channel {c} corner {corner}: Kd Kp = {} <= Ki = {ki}", kd * kp);
            }
        }
    }
    // the defaults too
    PidGains::default().check_alpha_box().unwrap();
}

#[test]
fn gains_with_an_unstable_corner_are_refused_by_name() {
    // the worst corner of these thrust gains: 0.24 * 7.4 * 22 / (1.7 * 40) = 0.57 < 1.25
    let mut g = PidGains::default();
    g.ki[3] = 40.0;
    match g.check_alpha_box() {
        Err(ControlError::UnstableGainBox { channel, ratio, .. }) => {
            assert_eq!(channel, "thrust");
            assert!(ratio < 1.0);
        }
        other => panic!("expected UnstableGainBox, got {other:?}"),
    }
    let kind = ControllerKind::HybridFixed;
    let mut c = config_for(kind);
    c.pid.base = g;
    let e = FlightLoop::new(&Scenario::builtin("hover").unwrap(), kind, c, 1).err().expect("refused");
    assert!(e.to_string().contains("thrust channel"), "{e}");
    // and in a gains file
    let text = format!(
        r#"{{"command": "test", "report": {{}}, "controllers": {{"hybrid-fixed": {{"pid": {}}}}}}}"#,
        serde_json::to_string(&g).unwrap()
    );
    let e = tuned::TunedGains::from_json(&text, "my_gains.json").unwrap_err();
    assert!(e.to_string().contains("my_gains.json") && e.to_string().contains("hybrid-fixed"), "{e}");
}

#[test]
fn attitude_oscillation_and_chattering_are_those_of_the_500_hz_trace() {
    let sc = Scenario::builtin("V2_03_difficult").unwrap();
    let kind = ControllerKind::HybridFixed;
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), sc.seed).unwrap();
    f.record_inner_trace(true);
    let mut log = FlightLog::with_capacity(200);
    for _ in 0..200 {
        let info = f.step(&[0.0; 12]).unwrap();
        log.push(f.record(&info));
    }
    let trace = f.inner_trace();
    assert_eq!(trace.len(), 200 * 25, "one sample per inner step (500 Hz / 20 Hz = 25 per period)");
    let t: Vec<f64> = trace.iter().map(|s| s.t).collect();
    let w: Vec<[f64; 3]> = trace.iter().map(|s| s.omega).collect();
    let expected = high_pass_rms(&t, &w, 1.0).unwrap();
    let m = f.metrics(&log, None).unwrap();
    assert!((m.attitude_oscillation_rad_s - expected).abs() <= 1e-12 * expected.max(1.0), "{} vs {expected}", m.attitude_oscillation_rad_s);
    let duration = t[t.len() - 1] - t[0];
    for c in 0..4 {
        let tv: f64 = trace.windows(2).map(|p| (p[1].pid[c] - p[0].pid[c]).abs()).sum();
        let rate = tv / duration;
        assert!((m.chattering_pid[c] - rate).abs() <= 1e-9 * rate.max(1.0), "channel {c}: {} vs {rate}", m.chattering_pid[c]);
    }
    // the 20 Hz records alias: their figure is not the inner-rate one
    let t20: Vec<f64> = log.records().iter().map(|r| r.t).collect();
    let w20: Vec<[f64; 3]> = log.records().iter().map(|r| r.omega).collect();
    let aliased = high_pass_rms(&t20, &w20, 1.0).unwrap();
    assert!((aliased - expected).abs() > 1e-6, "20 Hz {aliased} vs 500 Hz {expected}");
}

#[test]
fn a_numerical_blow_up_is_a_non_finite_crash_not_an_error() {
    let mut sc = Scenario::builtin("V2_03_difficult").unwrap();
    sc.disturbance.intensity_scale = 1e6;
    let kind = ControllerKind::HybridFixed;
    let mut f = FlightLoop::new(&sc, kind, config_for(kind), 1).unwrap();
    let mut log = FlightLog::with_capacity(10);
    let outcome = f.run(&mut ZeroRegulator, Some(&mut log)).unwrap();
    assert!(outcome.crashed, "{:?}", f.status());
    assert!(matches!(f.status(), FlightStatus::Crashed(_)), "{:?}", f.status());
    // a run that ended in its first period still has metrics (success false)
    let m = f.metrics(&log, None).unwrap();
    assert!(!m.success);
    assert!(m.position_rmse_m.is_nan() || m.position_rmse_m >= 0.0);
}
