//! The closed loop's own correctness (issue: "make the closed loop right before anything learns
//! on it"). Each test failed on the loop before its fix:
//! * the observers omitted the vehicle's drag, which the MPC also models: in still air the
//!   translational estimate held `-k_d v / m` (0.6 m/s^2 at 3 m/s) and the MPC counted drag twice;
//! * the vertical disturbance was compensated by the MPC (translational `d_z`) and by the PID's
//!   thrust feedforward (attitude bank's `d_z`): 1.7 times;
//! * the observers were fed the commanded thrust and torques, so the 25 ms motor lag leaked in;
//! * the shipped gains had unstable corners of the alpha box;
//! * attitude oscillation and chattering were computed from 20 Hz records.
use quadgain_control::certificate::{channel_gains, GainCertificate};
use quadgain_control::flight::{ControllerKind, FlightConfig, FlightLoop, FlightStatus};
use quadgain_control::log::FlightLog;
use quadgain_control::metrics::high_pass_rms;
use quadgain_control::pid::{PidGains, KD_SPAN, KI_SPAN, KP_SPAN};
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
/// `k_d * 4 / m = 0.83 m/s^2` on a vehicle at rest. The observer's vertical estimate catches it
/// first and the hover-thrust estimate takes it over (it is constant): compensated once.
const DOWNDRAFT: &str = r#"{"name": "downdraft", "path": {"kind": "hover", "position": [0, 0, 1.5], "duration_s": 8},
    "disturbance": {"components": [{"constant": {"velocity_mps": [0, 0, -4.0]}}]},
    "sensors": {"position_std_m": 0, "velocity_std_mps": 0, "attitude_std_rad": 0, "rate_std_radps": 0}}"#;

#[test]
fn a_vertical_force_step_is_compensated_once_without_overshoot() {
    let sc = scenario(DOWNDRAFT);
    let (f, log) = fly(&sc, ControllerKind::HybridFixed, 1);
    let z_err: Vec<f64> = log.records().iter().map(|r| r.p[2] - r.p_ref[2]).collect();
    // the downdraft pushes the vehicle down first
    let sag = z_err.iter().copied().fold(0.0_f64, f64::min);
    assert!(sag < -1e-3, "the disturbance is felt: {sag}");
    // over-compensation (1.7x) drives it up past the reference; compensated once it is not
    let rise = z_err.iter().copied().fold(0.0_f64, f64::max);
    assert!(rise < 0.25 * sag.abs(), "overshoot above the reference {rise} m after a sag of {sag} m");
    // a constant force is the hover-thrust estimate's: it converges to (m g + k_d 4) / (m g),
    // and the observers, which model the thrust over that estimate, are left with nothing
    let eta = 1.0 + 0.25 * 4.0 / (1.2 * 9.81);
    assert!((f.hover_thrust().eta() - eta).abs() < 0.01, "eta {} (expected {eta})", f.hover_thrust().eta());
    let last = log.records().last().unwrap();
    assert!(last.d_hat[3].abs() < 0.05, "d_z estimate {}", last.d_hat[3]);
    assert!(last.d_hat_translational[2].abs() < 0.1, "translational d_z {}", last.d_hat_translational[2]);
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
fn the_shipped_gains_and_the_defaults_hold_the_certified_margin() {
    let t = tuned::embedded();
    for (name, g) in &t.controllers {
        let kind = ControllerKind::from_name(name).unwrap();
        let mut c = FlightConfig::default();
        c.apply_gains(g);
        let Some(cert) = c.gain_certificate(kind).unwrap_or_else(|e| panic!("{name}: {e}")) else { continue };
        for (ch, cc) in cert.channels.iter().enumerate() {
            assert!(cc.base.passes(&cert.config) && cc.worst_vertex.passes(&cert.config), "{name} channel {ch}: {cc:?}");
            for b in cc.alpha_bounds {
                assert!(b[0] <= 0.0 && b[1] >= 0.0 && b[0] >= -1.0 && b[1] <= 1.0, "{name} channel {ch}: {b:?}");
            }
        }
    }
    for kind in [ControllerKind::HybridFixed, ControllerKind::MpcPid] {
        assert!(FlightConfig::default().gain_certificate(kind).unwrap().is_some());
    }
}

/// The old check (Routh on `s^3 + Kd s^2 + Kp s + Ki` with a 1.25 margin at the corner
/// Kp x0.4, Kd x0.6, Ki x1.7) accepted the gains hybrid-fixed flew until the certificate:
/// 343 / 468 / 18.85 on roll and pitch. The certificate refuses them by name, in the loop, in a
/// gains file and in the tuner's scoring, since at the family's edge their phase margin is 14 deg.
#[test]
fn gains_that_the_old_routh_check_accepted_are_refused() {
    let mut g = PidGains::default();
    g.kp[0] = 343.3;
    g.kp[1] = 343.3;
    g.ki[0] = 468.0;
    g.ki[1] = 468.0;
    g.kd[0] = 18.85;
    g.kd[1] = 18.85;
    for c in 0..2 {
        let ratio = g.kd[c] * (1.0 - KD_SPAN) * g.kp[c] * (1.0 - KP_SPAN) / (g.ki[c] * (1.0 + KI_SPAN));
        assert!(ratio > 1.25, "the old check accepted them: ratio {ratio}");
    }
    let kind = ControllerKind::HybridFixed;
    let mut c = config_for(kind);
    c.pid.base = g;
    match c.gain_certificate(kind) {
        Err(ControlError::GainMargin { channel, stable, phase_margin_deg, .. }) => {
            assert_eq!(channel, "roll");
            assert!(stable && phase_margin_deg < 20.0, "{phase_margin_deg}");
        }
        other => panic!("expected GainMargin, got {other:?}"),
    }
    let e = FlightLoop::new(&Scenario::builtin("hover").unwrap(), kind, c, 1).err().expect("refused");
    assert!(e.to_string().contains("roll channel"), "{e}");
    let text = format!(
        r#"{{"command": "test", "report": {{}}, "controllers": {{"hybrid-fixed": {{"pid": {}}}}}}}"#,
        serde_json::to_string(&g).unwrap()
    );
    let e = tuned::TunedGains::from_json(&text, "my_gains.json").unwrap_err();
    assert!(e.to_string().contains("my_gains.json") && e.to_string().contains("hybrid-fixed"), "{e}");
}

/// Roll-rate oscillation (RMS of the 500 Hz body rate after the first 2 s) of an 8 s hover of
/// hybrid-fixed flying gains `g` at `alpha = 0`, on the vehicle scaled by `[mass, inertia, k_f, k_m]`.
/// The loop's own certificate is relaxed to "stable at the nominal vehicle" so that the gains
/// under test fly as given.
fn hover_oscillation(g: PidGains, factors: [f64; 4]) -> (bool, f64) {
    let kind = ControllerKind::HybridFixed;
    let mut sc = Scenario::builtin("hover").unwrap();
    sc.perturbation = quadgain_sim::Perturbation { mass_scale: factors[0], inertia_scale: factors[1], kf_scale: factors[2], km_scale: factors[3] };
    sc.duration_s = Some(8.0);
    let mut c = config_for(kind);
    c.pid.base = g;
    c.certificate.parameter_range = 0.0;
    c.certificate.phase_margin_deg = 0.0;
    c.certificate.gain_margin_db = 0.0;
    let mut f = FlightLoop::new(&sc, kind, c, 3).unwrap();
    f.record_inner_trace(true);
    while f.status() == FlightStatus::Running {
        f.step(&[0.0; 12]).unwrap();
    }
    let crashed = matches!(f.status(), FlightStatus::Crashed(_));
    let tr: Vec<f64> = f.inner_trace().iter().filter(|s| s.t > 2.0).map(|s| s.omega[0]).collect();
    let rms = (tr.iter().map(|w| w * w).sum::<f64>() / tr.len().max(1) as f64).sqrt();
    (crashed, rms)
}

fn vertex(base: &PidGains, cert: &GainCertificate, pick: impl Fn(usize) -> [f64; 3]) -> PidGains {
    let mut g = *base;
    for ch in 0..cert.channels.len() {
        let (kp, ki, kd) = channel_gains(base, ch, pick(ch));
        g.kp[ch] = kp;
        g.ki[ch] = ki;
        g.kd[ch] = kd;
    }
    g
}

/// The certificate against the simulation of the loop that flies: at the worst vertex of the
/// certified box, on the weakest and the strongest vehicle of the family (control effectiveness
/// 0.6 and 1.667 in every channel), the nonlinear 1 kHz loop hovers without a limit cycle
/// (roll-rate RMS under the issue's 1.0 rad/s);
/// the corner of the paper's box that the certificate cut away (roll and pitch Kp x1.6,
/// Ki x1.7, Kd x0.6) on the strong vehicle rings or diverges.
#[test]
fn the_worst_certified_vertex_flies_and_the_cut_vertex_does_not() {
    let kind = ControllerKind::HybridFixed;
    let base = config_for(kind).pid.base;
    let cert = config_for(kind).gain_certificate(kind).unwrap().unwrap();
    let weak = [1.25, 1.25, 0.75, 0.75];
    let strong = [0.75, 0.75, 1.25, 1.25];
    let (_, nominal_rms) = hover_oscillation(base, [1.0; 4]);
    let worst = vertex(&base, &cert, |ch| cert.channels[ch].worst_alpha);
    for factors in [weak, strong] {
        let (crashed, rms) = hover_oscillation(worst, factors);
        // the issue's limit-cycle line: 1.0 rad/s (the weak vehicle rings at about 0.2-0.4 rad/s,
        // 1.3 Hz: the MPC's position loop over the slowed attitude loop, outside the model)
        assert!(!crashed && rms < 1.0, "certified vertex on {factors:?}: crashed {crashed}, roll-rate rms {rms} (nominal {nominal_rms})");
    }
    assert!(cert.alpha_hi()[0] < 1.0 && cert.alpha_lo()[8] > -1.0, "the certificate cut this vertex");
    let cut = vertex(&base, &cert, |ch| if ch < 2 { [1.0, 1.0, -1.0] } else { [0.0; 3] });
    let (crashed, rms) = hover_oscillation(cut, strong);
    assert!(crashed || rms > 3.0 * nominal_rms.max(0.005), "the cut vertex on the strong vehicle: crashed {crashed}, rms {rms} (nominal {nominal_rms})");
}

/// Every alpha a regulator asks for is projected into the certified box before it flies.
#[test]
fn regulator_outputs_are_projected_into_the_certified_box() {
    let kind = ControllerKind::Hybrid;
    let mut f = FlightLoop::new(&Scenario::builtin("hover").unwrap(), kind, config_for(kind), 1).unwrap();
    let cert = f.gain_certificate().unwrap().unwrap().clone();
    let info = f.step(&[1.0; 12]).unwrap();
    assert_eq!(info.alpha, cert.alpha_hi());
    let info = f.step(&[-1.0; 12]).unwrap();
    assert_eq!(info.alpha, cert.alpha_lo());
    assert_eq!(*f.pid().alpha(), cert.alpha_lo());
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
