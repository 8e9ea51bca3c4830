//! Adaptive PID against its theory: gain mapping bounds (Eqs. 13-15), stability over the alpha
//! box, closed loops on double integrators (integral action, feedforward, anti-windup),
//! derivative filter, validation and snapshot/restore.
use quadgain_control::pid::{
    wrap_angle, AdaptivePid, PidConfig, PidGains, PidInput, KD_SPAN, KI_SPAN, KP_SPAN,
};
use quadgain_control::ControlError;

fn pid_data() -> PidConfig {
    PidConfig::default()
}

#[test]
fn alpha_zero_gives_base_gains_and_unit_alpha_reaches_the_bounds() {
    let cfg = pid_data();
    let mut pid = AdaptivePid::new(cfg).unwrap();
    assert_eq!(
        pid.gains(),
        cfg.base,
        "new(): alpha = 0 must give the base gains"
    );
    pid.set_alpha(&[0.0; 12]).unwrap();
    assert_eq!(
        pid.gains(),
        cfg.base,
        "alpha = 0 must give the base gains exactly"
    );
    let b = cfg.base;
    pid.set_alpha(&[1.0; 12]).unwrap();
    let g = pid.gains();
    for i in 0..4 {
        assert_eq!(
            g.kp[i],
            b.kp[i] * (1.0 + KP_SPAN),
            "alpha = +1: Kp[{i}] upper bound 1.6 Kp0"
        );
        assert_eq!(
            g.ki[i],
            b.ki[i] * (1.0 + KI_SPAN),
            "alpha = +1: Ki[{i}] upper bound 1.7 Ki0"
        );
        assert_eq!(
            g.kd[i],
            b.kd[i] * (1.0 + KD_SPAN),
            "alpha = +1: Kd[{i}] upper bound 1.4 Kd0"
        );
        assert!((g.kp[i] / b.kp[i] - 1.6).abs() < 1e-15, "Kp ratio at +1");
        assert!((g.ki[i] / b.ki[i] - 1.7).abs() < 1e-15, "Ki ratio at +1");
        assert!((g.kd[i] / b.kd[i] - 1.4).abs() < 1e-15, "Kd ratio at +1");
    }
    pid.set_alpha(&[-1.0; 12]).unwrap();
    let g = pid.gains();
    for i in 0..4 {
        assert!(
            (g.kp[i] / b.kp[i] - 0.4).abs() < 1e-15,
            "alpha = -1: Kp[{i}] lower bound 0.4 Kp0"
        );
        assert!(
            (g.ki[i] / b.ki[i] - 0.3).abs() < 1e-15,
            "alpha = -1: Ki[{i}] lower bound 0.3 Ki0"
        );
        assert!(
            (g.kd[i] / b.kd[i] - 0.6).abs() < 1e-15,
            "alpha = -1: Kd[{i}] lower bound 0.6 Kd0"
        );
    }
    // out-of-box values are clipped to the bounds
    pid.set_alpha(&[7.0; 12]).unwrap();
    assert_eq!(
        pid.gains(),
        b.adjusted(&[1.0; 12]).unwrap(),
        "alpha = 7 must clip to alpha = 1"
    );
    assert_eq!(pid.alpha(), &[1.0; 12], "stored alpha is the clipped one");
    // each block only moves its own gain
    let mut a = [0.0; 12];
    a[5] = 0.5;
    let g = b.adjusted(&a).unwrap();
    assert_eq!(
        g.ki[1],
        b.ki[1] * 1.35,
        "alpha[5] scales Ki of pitch by 1 + 0.7 * 0.5"
    );
    assert_eq!(
        (g.kp, g.kd),
        (b.kp, b.kd),
        "alpha[5] leaves Kp and Kd alone"
    );
}

#[test]
fn nan_alpha_is_refused_naming_the_index() {
    let mut pid = AdaptivePid::new(pid_data()).unwrap();
    pid.set_alpha(&[0.3; 12]).unwrap();
    let before = pid.gains();
    let mut a = [0.0; 12];
    a[7] = f64::NAN;
    match pid.set_alpha(&a) {
        Err(ControlError::InvalidParameter { name, .. }) => {
            assert_eq!(name, "alpha[7]", "error must name index 7");
        }
        other => panic!("expected InvalidParameter for NaN alpha, got {other:?}"),
    }
    assert_eq!(
        pid.gains(),
        before,
        "a refused alpha must leave the gains unchanged"
    );
    a[7] = 0.0;
    a[11] = f64::INFINITY;
    assert!(
        matches!(
            PidGains::default().adjusted(&a),
            Err(ControlError::InvalidParameter {
                name: "alpha[11]",
                ..
            })
        ),
        "infinite alpha[11] must be refused by index"
    );
}

#[test]
fn every_corner_of_the_alpha_box_keeps_the_ideal_loop_hurwitz() {
    // unit double integrator under PID: s^3 + Kd s^2 + Kp s + Ki, Routh: Kd Kp > Ki
    let base = PidGains::default();
    for corner in 0u32..(1 << 12) {
        let alpha: [f64; 12] =
            std::array::from_fn(|i| if corner >> i & 1 == 1 { 1.0 } else { -1.0 });
        let g = base.adjusted(&alpha).unwrap();
        for c in 0..4 {
            let margin = g.kd[c] * g.kp[c] - g.ki[c];
            assert!(
                margin > 0.0,
                "corner {corner:#x}, channel {c}: Kd Kp - Ki = {margin} <= 0"
            );
        }
    }
}

/// Roll axis `phi'' = tau / Ixx + d`, integrated exactly for the held torque.
struct RollPlant {
    phi: f64,
    rate: f64,
}

impl RollPlant {
    fn step(&mut self, tau: f64, ixx: f64, d: f64, dt: f64) {
        let acc = tau / ixx + d;
        self.phi += self.rate * dt + 0.5 * acc * dt * dt;
        self.rate += acc * dt;
    }
}

fn roll_input(reference: f64, plant: &RollPlant, d_hat: f64) -> PidInput {
    PidInput {
        attitude_ref: [reference, 0.0, 0.0],
        attitude: [plant.phi, 0.0, 0.0],
        attitude_rate: [plant.rate, 0.0, 0.0],
        d_hat: [d_hat, 0.0, 0.0, 0.0],
        tilt_cos: 1.0,
        ..Default::default()
    }
}

#[test]
fn roll_loop_settles_and_integral_removes_a_constant_disturbance() {
    let cfg = PidConfig {
        kff: [0.0; 4],
        ..pid_data()
    };
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let (dt, d, ixx) = (2e-3, 2.0, cfg.inertia[0]);
    let mut plant = RollPlant {
        phi: 0.0,
        rate: 0.0,
    };
    let mut peak: f64 = 0.0;
    for _ in 0..5000 {
        let u = pid.update(&roll_input(0.2, &plant, 0.0), dt).unwrap();
        plant.step(u.torque[0], ixx, d, dt);
        peak = peak.max(plant.phi);
    }
    let e = 0.2 - plant.phi;
    assert!(
        e.abs() < 1e-4,
        "roll error after 10 s = {e} (integral must remove the offset)"
    );
    let integral = pid.signals()[0].integral;
    let expected = -d / cfg.base.ki[0];
    assert!(
        (integral - expected).abs() < 0.01 * expected.abs(),
        "steady integral {integral} should be -d / Ki = {expected}"
    );
    // the PI zero at -Ki/Kp (about -1.25 rad/s with the certified defaults) and the unknown disturbance both add overshoot
    assert!(
        peak < 0.2 * 1.35,
        "bounded overshoot: peak {peak} rad for a 0.2 rad step"
    );
}

#[test]
fn feedforward_cancels_a_known_disturbance_without_integral() {
    let cfg = PidConfig {
        kff: [1.0, 0.9, 1.1, 0.7],
        ..pid_data()
    };
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let (dt, d, ixx) = (2e-3, 2.0, cfg.inertia[0]);
    let mut plant = RollPlant {
        phi: 0.0,
        rate: 0.0,
    };
    let mut worst: f64 = 0.0;
    for _ in 0..1500 {
        let u = pid.update(&roll_input(0.0, &plant, d), dt).unwrap();
        plant.step(u.torque[0], ixx, d, dt);
        worst = worst.max(plant.phi.abs());
    }
    assert!(
        worst < 1e-12,
        "exact feedforward (Kff = 1, d_hat = d) must leave the attitude at rest: {worst}"
    );
    assert!(
        pid.signals()[0].integral.abs() < 1e-12,
        "no integral needed with exact feedforward"
    );
}

#[test]
fn altitude_channel_corrects_thrust_and_removes_a_vertical_offset() {
    let cfg = pid_data();
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let (m, g, dt) = (cfg.mass, 9.81, 2e-3);
    let (tilt, d) = (0.9, -1.5); // constant tilt, downward gust acceleration
    let t_ref = m * g / tilt; // the MPC's hover thrust for this tilt
    let (mut z, mut vz) = (0.0, 0.0);
    for _ in 0..5000 {
        let input = PidInput {
            z_ref: 1.0,
            vz_ref: 0.0,
            z,
            v_z: vz,
            tilt_cos: tilt,
            d_hat: [0.0; 4],
            ..Default::default()
        };
        let u = pid.update(&input, dt).unwrap();
        let acc = tilt * (t_ref + u.thrust_correction) / m - g + d;
        z += vz * dt + 0.5 * acc * dt * dt;
        vz += acc * dt;
    }
    assert!(
        (z - 1.0).abs() < 1e-3,
        "altitude after 10 s = {z}, reference 1 m"
    );
    let correction = pid.signals()[3].output;
    let expected = -d * m / tilt;
    assert!(
        (correction - expected).abs() < 1e-3 * expected.abs().max(1.0),
        "steady thrust correction {correction} N should be -d m / tilt = {expected} N"
    );
}

#[test]
fn anti_windup_bounds_the_integral_under_saturation() {
    let limit = 0.05; // N m: 3.3 rad/s^2 of authority
    let cfg = PidConfig {
        output_limit: [limit, 1.0, 0.12, 6.0],
        kff: [0.0; 4],
        ..pid_data()
    };
    let (dt, ixx) = (2e-3, cfg.inertia[0]);
    // reference: the same saturated loop without integral (nothing can wind up)
    let pd_cfg = PidConfig {
        base: PidGains {
            ki: [0.0; 4],
            ..cfg.base
        },
        ..cfg
    };
    let mut pd = AdaptivePid::new(pd_cfg).unwrap();
    let mut pd_plant = RollPlant {
        phi: 0.0,
        rate: 0.0,
    };
    let mut pd_peak: f64 = 0.0;
    for _ in 0..10_000 {
        let u = pd.update(&roll_input(1.0, &pd_plant, 0.0), dt).unwrap();
        pd_plant.step(u.torque[0], ixx, 0.0, dt);
        pd_peak = pd_peak.max(pd_plant.phi);
    }
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let mut plant = RollPlant {
        phi: 0.0,
        rate: 0.0,
    };
    let mut prev_integral = 0.0;
    let mut saturated_steps = 0;
    let mut peak: f64 = 0.0;
    for _ in 0..10_000 {
        let u = pid.update(&roll_input(1.0, &plant, 0.0), dt).unwrap();
        let s = pid.signals()[0];
        assert!(
            u.torque[0].abs() <= limit,
            "output {} beyond its limit",
            u.torque[0]
        );
        assert!(
            s.integral.abs() <= cfg.integral_limit[0],
            "integral {} beyond I_max",
            s.integral
        );
        if s.saturated && s.error > 0.0 && u.torque[0] == limit {
            saturated_steps += 1;
            assert!(
                s.integral <= prev_integral,
                "integral grew from {prev_integral} to {} while saturated",
                s.integral
            );
        }
        prev_integral = s.integral;
        plant.step(u.torque[0], ixx, 0.0, dt);
        peak = peak.max(plant.phi);
    }
    assert!(
        saturated_steps > 50,
        "the test must actually saturate ({saturated_steps} steps)"
    );
    assert!(
        (plant.phi - 1.0).abs() < 1e-3,
        "settles on the reference after saturation: {}",
        plant.phi
    );
    // saturated PD overshoots by itself (braking authority); anti-windup must add little to it
    assert!(
        peak <= pd_peak + 0.05,
        "windup: PID peak {peak} vs integral-free peak {pd_peak} under the same saturation"
    );

    // a disturbance beyond the authority: output pinned, integral held within I_max
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let mut plant = RollPlant {
        phi: 0.0,
        rate: 0.0,
    };
    for _ in 0..2000 {
        let u = pid.update(&roll_input(0.0, &plant, 0.0), dt).unwrap();
        plant.step(u.torque[0], ixx, 10.0, dt);
    }
    let s = pid.signals()[0];
    assert_eq!(
        s.output, -limit,
        "output pinned at -u_max against an overwhelming disturbance"
    );
    assert!(
        s.integral.abs() <= cfg.integral_limit[0],
        "integral {} within I_max",
        s.integral
    );
}

#[test]
fn derivative_filter_is_a_first_order_lag_on_the_measurement() {
    let tau = 0.01;
    let cfg = PidConfig {
        derivative_tau: [tau, 0.0, 0.0, 0.0],
        ..pid_data()
    };
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let dt = 1e-3;
    let mut input = PidInput {
        tilt_cos: 1.0,
        ..Default::default()
    };
    pid.update(&input, dt).unwrap();
    input.attitude_rate = [1.0, 1.0, 0.0];
    for n in 1..=30usize {
        pid.update(&input, dt).unwrap();
        let expected = -(1.0 - (-(n as f64) * dt / tau).exp());
        let got = pid.signals()[0].derivative;
        assert!(
            (got - expected).abs() < 1e-12,
            "step {n}: filtered derivative {got} vs lag {expected}"
        );
    }
    assert_eq!(
        pid.signals()[1].derivative,
        -1.0,
        "T_f = 0: unfiltered derivative on measurement"
    );
    // a reference step does not kick the derivative (derivative on measurement)
    input.attitude_ref = [0.5, 0.0, 0.0];
    pid.update(&input, dt).unwrap();
    assert!(
        pid.signals()[0].derivative > -1.0 - 1e-9,
        "reference step must not enter the derivative"
    );
}

#[test]
fn first_step_output_matches_the_law_and_yaw_error_wraps() {
    let cfg = PidConfig {
        derivative_tau: [0.0; 4],
        ..pid_data()
    };
    let mut pid = AdaptivePid::new(cfg).unwrap();
    let dt = 1e-3;
    let input = PidInput {
        attitude_ref: [0.01, -0.02, 3.1],
        attitude: [0.0, 0.0, -3.1],
        attitude_rate: [0.1, 0.0, 0.0],
        d_hat: [0.5, 0.0, 0.0, 0.2],
        z_ref: 1.0,
        z: 0.9,
        tilt_cos: 0.8,
        ..Default::default()
    };
    let u = pid.update(&input, dt).unwrap();
    let g = cfg.base;
    let e0 = 0.01;
    let expected =
        cfg.inertia[0] * (g.kp[0] * e0 + g.ki[0] * e0 * dt + g.kd[0] * -0.1 - cfg.kff[0] * 0.5);
    assert!(
        (u.torque[0] - expected).abs() < 1e-15,
        "roll torque {} vs J (Kp e + Ki e dt + Kd D - Kff d) {expected}",
        u.torque[0]
    );
    let e_yaw = pid.signals()[2].error;
    let wrapped = 6.2 - 2.0 * std::f64::consts::PI;
    assert!(
        (e_yaw - wrapped).abs() < 1e-12,
        "yaw error {e_yaw} must wrap to {wrapped}"
    );
    let ez = 1.0 - 0.9;
    let expected_t = cfg.mass / 0.8 * (g.kp[3] * ez + g.ki[3] * ez * dt - cfg.kff[3] * 0.2);
    assert!(
        (u.thrust_correction - expected_t).abs() < 1e-12,
        "thrust correction {} vs {expected_t}",
        u.thrust_correction
    );
    assert!(
        (wrap_angle(-std::f64::consts::PI) + std::f64::consts::PI).abs() < 1e-15,
        "wrap(-pi) = -pi"
    );
}

#[test]
fn invalid_config_and_inputs_are_named_errors() {
    let cfg = PidConfig {
        base: PidGains {
            kp: [1.0, -1.0, 1.0, 1.0],
            ..Default::default()
        },
        ..pid_data()
    };
    assert!(
        matches!(
            AdaptivePid::new(cfg),
            Err(ControlError::InvalidParameter { name: "kp", .. })
        ),
        "negative kp"
    );
    let cfg = PidConfig {
        min_tilt_cos: 0.0,
        ..pid_data()
    };
    assert!(
        matches!(
            AdaptivePid::new(cfg),
            Err(ControlError::InvalidParameter {
                name: "min_tilt_cos",
                ..
            })
        ),
        "tilt floor"
    );
    let mut pid = AdaptivePid::new(pid_data()).unwrap();
    pid.update(
        &PidInput {
            tilt_cos: 1.0,
            ..Default::default()
        },
        1e-3,
    )
    .unwrap();
    let before = pid.clone();
    let bad = PidInput {
        attitude_rate: [0.0, 0.0, f64::NAN],
        tilt_cos: 1.0,
        ..Default::default()
    };
    assert!(
        matches!(
            pid.update(&bad, 1e-3),
            Err(ControlError::NonFinite {
                name: "attitude_rate",
                index: 2,
                ..
            })
        ),
        "NaN attitude_rate[2] must be named"
    );
    assert!(
        matches!(
            pid.update(&PidInput::default(), -1.0),
            Err(ControlError::InvalidParameter { name: "dt", .. })
        ),
        "dt < 0"
    );
    assert_eq!(pid, before, "refused updates leave the state unchanged");
}

#[test]
fn snapshot_restore_is_bit_identical() {
    let mut a = AdaptivePid::new(pid_data()).unwrap();
    a.set_alpha(&[
        0.2, -0.4, 0.1, 0.0, 0.5, 0.5, -0.5, 0.1, 0.9, -0.9, 0.0, 0.3,
    ])
    .unwrap();
    let mut plant = RollPlant {
        phi: 0.0,
        rate: 0.0,
    };
    for _ in 0..100 {
        let u = a.update(&roll_input(0.3, &plant, 0.1), 2e-3).unwrap();
        plant.step(u.torque[0], 0.015, 0.5, 2e-3);
    }
    let mut b: AdaptivePid = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
    for k in 0..100 {
        let input = roll_input(0.3, &plant, 0.1);
        let ua = a.update(&input, 2e-3).unwrap();
        let ub = b.update(&input, 2e-3).unwrap();
        assert_eq!(
            ua.as_array().map(f64::to_bits),
            ub.as_array().map(f64::to_bits),
            "step {k}: restored PID diverged"
        );
        plant.step(ua.torque[0], 0.015, 0.5, 2e-3);
    }
    a.reset();
    assert_eq!(a.signals()[0].integral, 0.0, "reset zeroes the integral");
}
