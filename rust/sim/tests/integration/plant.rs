//! Plant, mixer and parameter tests: hover, free fall, torque response, RK4 order, errors.

use quadgain_sim::nalgebra::{Vector3, Vector4};
use quadgain_sim::plant::derivative;
use quadgain_sim::{Mixer, Perturbation, Plant, PlantConfig, QuadParams, SimError, State};

fn params_data() -> QuadParams {
    QuadParams::default()
}

fn field_of(e: &SimError) -> String {
    match e {
        SimError::InvalidParameter { field, .. } | SimError::InvalidIndex { field, .. } => field.clone(),
        other => panic!("unexpected error kind: {other}"),
    }
}

#[test]
fn hover_speed_matches_table4() {
    let p = params_data();
    let h = p.hover_rotor_speed();
    assert!((h - 731.5).abs() < 0.5, "hover rotor speed {h} rad/s, expected about 731");
    let tw = p.max_thrust() / p.hover_thrust();
    assert!((tw - 2.69).abs() < 0.02, "thrust-to-weight {tw}, expected about 2.7");
}

#[test]
fn hover_holds_position_within_1mm_for_10s() {
    let p = params_data();
    let mut plant = Plant::new(p, PlantConfig::default()).expect("default plant");
    let start = Vector3::new(0.5, -0.2, 1.0);
    plant.set_state(State::hover(start, 0.3, &p));
    let cmd = Vector4::repeat(p.hover_rotor_speed());
    let zero = Vector3::zeros();
    for _ in 0..10_000 {
        plant.step(&cmd, &zero, &zero);
    }
    let drift = (plant.state().p - start).norm();
    assert!(drift < 1e-3, "hover drift after 10 s: {drift} m (limit 1 mm)");
    assert!((plant.time() - 10.0).abs() < 1e-9, "time after 10000 steps: {}", plant.time());
}

#[test]
fn free_fall_accelerates_at_g() {
    let p = QuadParams { k_d: 0.0, ..params_data() };
    let mut plant = Plant::new(p, PlantConfig::default()).expect("plant");
    let s0 = State { rotor: Vector4::zeros(), ..State::default() };
    plant.set_state(s0);
    let zero3 = Vector3::zeros();
    let off = Vector4::zeros();
    let d = derivative(&p, &s0, &off, &zero3, &zero3);
    assert!((d.v - Vector3::new(0.0, 0.0, -p.gravity)).norm() < 1e-12, "free-fall acceleration {:?}", d.v);
    for _ in 0..1000 {
        plant.step(&off, &zero3, &zero3);
    }
    let s = plant.state();
    assert!((s.v.z + p.gravity).abs() < 1e-9, "vz after 1 s: {} (expected -g)", s.v.z);
    assert!((s.p.z + 0.5 * p.gravity).abs() < 1e-9, "z after 1 s: {} (expected -g/2)", s.p.z);
    assert!(s.p.xy().norm() < 1e-12 && s.omega.norm() < 1e-12, "no horizontal or angular motion");
}

#[test]
fn pure_torque_gives_inverse_inertia_times_torque() {
    let p = params_data();
    let zero3 = Vector3::zeros();
    let s = State { rotor: Vector4::zeros(), ..State::default() };
    let tau = Vector3::new(0.03, -0.02, 0.01);
    let d = derivative(&p, &s, &Vector4::zeros(), &zero3, &tau);
    let expected = Vector3::new(tau.x / p.ixx, tau.y / p.iyy, tau.z / p.izz);
    assert!((d.omega - expected).norm() < 1e-12, "omega' {:?} vs J^-1 tau {:?}", d.omega, expected);

    // the same through the rotors (motor lag off so forces use the command)
    let p0 = QuadParams { motor_tau: 0.0, j_r: 0.0, ..p };
    let mixer = Mixer::new(&p0);
    let speeds = mixer.inverse(p0.hover_thrust(), &tau);
    let (thrust, torque) = mixer.forward(&speeds);
    assert!((thrust - p0.hover_thrust()).abs() < 1e-9, "mixer thrust {thrust}");
    assert!((torque - tau).norm() < 1e-9, "mixer torque {torque:?}");
    let d = derivative(&p0, &State::default(), &speeds, &zero3, &zero3);
    assert!((d.omega - expected).norm() < 1e-9, "rotor-made omega' {:?} vs {:?}", d.omega, expected);
}

#[test]
fn gyroscopic_term_has_documented_sign() {
    let p = QuadParams { motor_tau: 0.0, ..params_data() };
    let w = Vector3::new(0.5, -0.3, 0.0);
    let speeds = Vector4::new(800.0, 700.0, 800.0, 700.0); // Omega_r = 200 rad/s, yaw torque only
    let s = State { omega: w, ..State::default() };
    let d = derivative(&p, &s, &speeds, &Vector3::zeros(), &Vector3::zeros());
    let (_, tau) = Mixer::new(&p).forward(&speeds);
    let hr = p.j_r * 200.0;
    let jw = Vector3::new(p.ixx * w.x, p.iyy * w.y, p.izz * w.z);
    let net = tau - w.cross(&jw) + Vector3::new(w.y * hr, -w.x * hr, 0.0);
    let expected = Vector3::new(net.x / p.ixx, net.y / p.iyy, net.z / p.izz);
    assert!((d.omega - expected).norm() < 1e-9, "omega' {:?} vs {:?}", d.omega, expected);
}

fn maneuver(dt: f64, t_end: f64) -> State {
    let p = params_data();
    let mut plant = Plant::new(p, PlantConfig { dt }).expect("plant");
    plant.set_state(State {
        p: Vector3::new(0.0, 0.0, 1.0),
        v: Vector3::new(1.0, -0.5, 0.2),
        euler: Vector3::new(0.2, -0.1, 0.4),
        omega: Vector3::new(1.0, -0.8, 0.5),
        rotor: Vector4::new(700.0, 760.0, 720.0, 740.0),
    });
    let cmd = Vector4::new(800.0, 650.0, 780.0, 690.0);
    let wind = Vector3::new(2.0, 1.0, -0.5);
    let torque = Vector3::new(0.01, -0.02, 0.005);
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        plant.step(&cmd, &wind, &torque);
    }
    *plant.state()
}

fn distance(a: &State, b: &State) -> f64 {
    a.as_array().iter().zip(b.as_array().iter()).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn rk4_error_shrinks_sixteenfold_when_dt_halves() {
    let t_end = 0.4;
    let reference = maneuver(1e-4, t_end);
    let coarse = maneuver(0.01, t_end);
    let fine = maneuver(0.005, t_end);
    let e1 = distance(&coarse, &reference);
    let e2 = distance(&fine, &reference);
    let ratio = e1 / e2;
    assert!(e1 > 1e-12, "coarse error {e1} must be measurable");
    assert!((12.0..=20.0).contains(&ratio), "RK4 error ratio {ratio} (e(dt)={e1}, e(dt/2)={e2}), expected about 16");
}

#[test]
fn mixer_round_trip_and_saturation_priority() {
    let p = params_data();
    let m = Mixer::new(&p);
    let speeds = Vector4::new(650.0, 720.0, 810.0, 700.0);
    let (f, tau) = m.forward(&speeds);
    let back = m.inverse(f, &tau);
    assert!((back - speeds).norm() < 1e-6, "inverse(forward(x)) = {back:?}, expected {speeds:?}");

    // huge yaw request: roll/pitch and thrust kept, yaw reduced, all in range
    let want = Vector3::new(0.2, -0.1, 5.0);
    let cmd = m.inverse(p.hover_thrust(), &want);
    assert!(cmd.iter().all(|&w| (0.0..=p.omega_max).contains(&w)), "commands in range: {cmd:?}");
    let (f2, tau2) = m.forward(&cmd);
    assert!((f2 - p.hover_thrust()).abs() < 1e-6, "thrust preserved: {f2}");
    assert!((tau2.x - want.x).abs() < 1e-6 && (tau2.y - want.y).abs() < 1e-6, "roll/pitch preserved: {tau2:?}");
    assert!(tau2.z > 0.0 && tau2.z < want.z, "yaw reduced but same sign: {}", tau2.z);

    // thrust beyond the maximum: every rotor at omega_max
    let cmd = m.inverse(10.0 * p.max_thrust(), &Vector3::zeros());
    assert!(cmd.iter().all(|&w| (w - p.omega_max).abs() < 1e-9), "full thrust: {cmd:?}");
    // NaN request does not panic and gives zero
    let cmd = m.inverse(f64::NAN, &Vector3::new(f64::NAN, 0.0, 0.0));
    assert!(cmd.iter().all(|&w| w == 0.0), "NaN request -> rotors off: {cmd:?}");
}

#[test]
fn bad_parameters_name_the_field() {
    let cases: Vec<(QuadParams, &str)> = vec![
        (QuadParams { mass: -1.0, ..params_data() }, "mass"),
        (QuadParams { k_f: f64::NAN, ..params_data() }, "k_f"),
        (QuadParams { izz: 0.0, ..params_data() }, "izz"),
        (QuadParams { motor_tau: -0.1, ..params_data() }, "motor_tau"),
        (QuadParams { omega_max: 300.0, ..params_data() }, "omega_max"),
    ];
    for (params, field) in cases {
        let err = Plant::new(params, PlantConfig::default()).expect_err("bad params must be rejected");
        assert_eq!(field_of(&err), field, "error `{err}` should name `{field}`");
        assert!(err.to_string().contains(field), "message `{err}` names `{field}`");
    }
    for dt in [0.0, -1e-3, f64::NAN, 0.06] {
        let err = Plant::new(params_data(), PlantConfig { dt }).expect_err("bad dt rejected");
        assert_eq!(field_of(&err), "dt", "dt = {dt}: {err}");
    }
    let bad = Perturbation { mass_scale: 0.0, ..Perturbation::default() };
    assert_eq!(field_of(&bad.validate().expect_err("zero scale")), "mass_scale", "perturbation field");
}

#[test]
fn perturbation_scales_the_right_fields() {
    let p = params_data();
    let q = p.perturbed(&Perturbation { mass_scale: 1.25, inertia_scale: 0.75, kf_scale: 1.1, km_scale: 0.9 });
    assert!((q.mass - 1.5).abs() < 1e-12, "mass {}", q.mass);
    assert!((q.ixx - 0.01125).abs() < 1e-12 && (q.izz - 0.021).abs() < 1e-12, "inertia {} {}", q.ixx, q.izz);
    assert!((q.k_f - 6.05e-6).abs() < 1e-15 && (q.k_m - 1.08e-7).abs() < 1e-16, "coefficients");
    assert_eq!(q.arm_length, p.arm_length, "arm unchanged");
    assert_eq!(p.perturbed(&Perturbation::default()), p, "identity perturbation");
}

#[test]
fn nan_command_does_not_panic() {
    let p = params_data();
    let mut plant = Plant::new(p, PlantConfig::default()).expect("plant");
    plant.step(&Vector4::new(f64::NAN, f64::INFINITY, -5.0, 700.0), &Vector3::zeros(), &Vector3::zeros());
    assert!(plant.state().is_finite(), "state finite after NaN/inf/negative commands");
    assert!(plant.state().rotor.iter().all(|&w| (0.0..=p.omega_max).contains(&w)), "rotors in range");
}
