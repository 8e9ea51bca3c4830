//! SMDOB against its theory: convergence time predicted by the gains, saturation, banks on
//! rigid-body models, validation, snapshot/restore.
use quadgain_control::smdob::{
    thrust_direction, AttitudeObserver, AttitudeObserverConfig, AttitudeObserverInput,
    SmdobChannel, SmdobChannelConfig, TranslationalObserver, TranslationalObserverConfig,
};
use quadgain_control::ControlError;

/// Simulate `y' = u(t) + d` with `u = 0.5 sin(3 t)` (integrated exactly) and return the
/// estimate trace. The drift handed to the observer is the exact step mean of `u`.
fn run_integrator(config: SmdobChannelConfig, d: f64, dt: f64, duration: f64) -> Vec<(f64, f64)> {
    let mut obs = SmdobChannel::new(config).expect("valid config");
    let u_int = |t: f64| -0.5 / 3.0 * (3.0 * t).cos(); // antiderivative of u
    let mut y = 0.3;
    obs.update(y, 0.0, dt).expect("first update");
    let steps = (duration / dt).round() as usize;
    let mut trace = Vec::with_capacity(steps);
    for k in 0..steps {
        let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
        let du = u_int(t1) - u_int(t0);
        y += du + d * dt;
        let d_hat = obs.update(y, du / dt, dt).expect("update");
        trace.push((t1, d_hat));
    }
    trace
}

/// First time after which `|d_hat - d| <= tol |d|` for the rest of the trace.
fn settle_time(trace: &[(f64, f64)], d: f64, tol: f64) -> f64 {
    let last_out = trace
        .iter()
        .rposition(|&(_, h)| (h - d).abs() > tol * d.abs());
    match last_out {
        None => 0.0,
        Some(k) => trace[(k + 1).min(trace.len() - 1)].0,
    }
}

fn check_convergence(label: &str, config: SmdobChannelConfig, d: f64, dt: f64) {
    let tol = 0.05;
    let obs = SmdobChannel::new(config).unwrap();
    let predicted = obs.predicted_convergence_time(d, tol).unwrap();
    let trace = run_integrator(config, d, dt, predicted * 3.0 + 4.0);
    let simulated = settle_time(&trace, d, tol);
    let slack = 2.0 * dt + 0.01 * predicted;
    assert!(
        simulated <= predicted + slack,
        "{label}: converged at {simulated:.4} s, later than the predicted {predicted:.4} s (+{slack:.4})"
    );
    assert!(
        simulated >= predicted - slack,
        "{label}: converged at {simulated:.4} s, much earlier than predicted {predicted:.4} s: theory not tight"
    );
    let final_err = (trace.last().unwrap().1 - d).abs();
    assert!(
        final_err < 1e-6,
        "{label}: final estimate error {final_err:e} should vanish for constant d"
    );
}

#[test]
fn converges_within_predicted_time_inside_boundary_layer() {
    let c = SmdobChannelConfig::default();
    assert!(
        1.0 < c.layer_edge(),
        "d = 1 must lie inside the layer (edge {})",
        c.layer_edge()
    );
    let t = SmdobChannel::new(c)
        .unwrap()
        .predicted_convergence_time(1.0, 0.05)
        .unwrap();
    // closed form with poles 34.2 and 15 rad/s: 0.238 s (module docs)
    assert!(
        (t - 0.238).abs() < 0.005,
        "predicted 5% time inside the layer = {t}"
    );
    check_convergence("roll, d = 1.0, dt = 1 ms", c, 1.0, 1e-3);
    check_convergence("roll, d = -1.2, dt = 1 ms", c, -1.2, 1e-3);
}

#[test]
fn converges_within_predicted_time_outside_boundary_layer() {
    let c = SmdobChannelConfig::default();
    let t = SmdobChannel::new(c)
        .unwrap()
        .predicted_convergence_time(2.5, 0.05)
        .unwrap();
    // reaching phase at the slow rate Lambda = 4.2 rad/s: 0.552 s (module docs)
    assert!(
        (t - 0.552).abs() < 0.005,
        "predicted 5% time outside the layer = {t}"
    );
    check_convergence("roll, d = 2.5, dt = 1 ms", c, 2.5, 1e-3);
    check_convergence("roll, d = -2.9, dt = 1 ms", c, -2.9, 1e-3);
    let yaw = SmdobChannelConfig {
        lambda: 5.0,
        k: 2.0,
        d_max: 4.0,
        ..c
    };
    check_convergence("yaw, d = 3.5, dt = 2 ms", yaw, 3.5, 2e-3);
    let vz = SmdobChannelConfig {
        lambda: 3.8,
        k: 1.2,
        d_max: 2.5,
        ..c
    };
    check_convergence("vertical, d = -2.0, dt = 4 ms", vz, -2.0, 4e-3);
}

#[test]
fn exact_discretisation_holds_at_control_rate_and_beyond_euler_limit() {
    let c = SmdobChannelConfig::default();
    // 100 Hz control rate: still within the continuous-time prediction
    check_convergence("roll, d = 2.0, dt = 10 ms", c, 2.0, 1e-2);
    // dt = 0.1 s: a1 dt = 3.42 > 2, where forward Euler of the sliding variable diverges
    let trace = run_integrator(c, 1.5, 0.1, 10.0);
    let max = trace.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    assert!(
        max <= 1.5 + 1e-9,
        "dt = 0.1 s: estimate overshoots to {max}"
    );
    let err = (trace.last().unwrap().1 - 1.5).abs();
    assert!(err < 1e-9, "dt = 0.1 s: final error {err:e}");
}

#[test]
fn estimate_saturates_at_d_max() {
    let c = SmdobChannelConfig::default();
    let trace = run_integrator(c, 5.0, 1e-3, 5.0);
    let max = trace.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    assert!(max <= c.d_max, "estimate {max} exceeded d_max {}", c.d_max);
    assert_eq!(
        trace.last().unwrap().1,
        c.d_max,
        "estimate of d = 5 must rest at d_max = 3"
    );
    let neg = run_integrator(c, -5.0, 1e-3, 5.0);
    assert_eq!(
        neg.last().unwrap().1,
        -c.d_max,
        "estimate of d = -5 must rest at -d_max"
    );
    let obs = SmdobChannel::new(c).unwrap();
    assert_eq!(
        obs.predicted_convergence_time(5.0, 0.05).unwrap(),
        f64::INFINITY,
        "unreachable within 5%"
    );
    // the injection itself still sees the true disturbance (saturation is on the estimate only)
    let mut o = SmdobChannel::new(c).unwrap();
    let mut y = 0.0;
    o.update(y, 0.0, 1e-3).unwrap();
    for _ in 0..5000 {
        y += 5.0 * 1e-3;
        o.update(y, 0.0, 1e-3).unwrap();
    }
    assert!(
        (o.injection() - 5.0).abs() < 1e-6,
        "injection {} should equal d = 5",
        o.injection()
    );
}

#[test]
fn invalid_config_and_inputs_are_named_errors() {
    let bad = SmdobChannelConfig {
        lambda: -1.0,
        ..Default::default()
    };
    assert!(
        matches!(
            SmdobChannel::new(bad),
            Err(ControlError::InvalidParameter { name: "lambda", .. })
        ),
        "negative lambda must be refused by name"
    );
    let bad = SmdobChannelConfig {
        phi: 0.0,
        ..Default::default()
    };
    assert!(
        matches!(
            SmdobChannel::new(bad),
            Err(ControlError::InvalidParameter { name: "phi", .. })
        ),
        "phi = 0"
    );
    let mut o = SmdobChannel::new(SmdobChannelConfig::default()).unwrap();
    o.update(0.0, 0.0, 1e-3).unwrap();
    let before = o.clone();
    assert!(
        matches!(
            o.update(f64::NAN, 0.0, 1e-3),
            Err(ControlError::NonFinite { name: "y", .. })
        ),
        "NaN y"
    );
    assert!(
        matches!(
            o.update(0.0, f64::INFINITY, 1e-3),
            Err(ControlError::NonFinite { name: "drift", .. })
        ),
        "inf drift"
    );
    assert!(
        matches!(
            o.update(0.0, 0.0, 0.0),
            Err(ControlError::InvalidParameter { name: "dt", .. })
        ),
        "dt = 0"
    );
    assert_eq!(o, before, "a refused update must leave the state unchanged");
    let cfg = AttitudeObserverConfig {
        inertia: [0.015, 0.0, 0.028],
        ..Default::default()
    };
    assert!(
        matches!(
            AttitudeObserver::new(cfg),
            Err(ControlError::InvalidParameter {
                name: "inertia",
                ..
            })
        ),
        "zero inertia"
    );
    let mut bank = AttitudeObserver::new(AttitudeObserverConfig::default()).unwrap();
    let input = AttitudeObserverInput {
        omega: [0.0, f64::NAN, 0.0],
        ..Default::default()
    };
    assert!(
        matches!(
            bank.update(&input, 1e-3),
            Err(ControlError::NonFinite {
                name: "omega",
                index: 1,
                ..
            })
        ),
        "NaN omega[1] must be named"
    );
}

/// Rigid body `J w' = -w x J w + tau + J d_w`, Z-Y-X Euler kinematics, vertical
/// `v_z' = -g + c(phi)c(theta) T / m - (k_d / m) v_z + d_z` (the vehicle's own drag is part of
/// the model, not of the disturbance), RK4 at 1 kHz; the bank runs at 1 kHz too.
#[test]
fn attitude_bank_estimates_disturbances_of_a_tumbling_rigid_body() {
    let cfg = AttitudeObserverConfig::default();
    let [ixx, iyy, izz] = cfg.inertia;
    let (m, g, kd) = (cfg.mass, cfg.gravity, cfg.drag);
    let d_true = [0.8, -1.2, 0.5, 0.9]; // rad/s^2 x3, m/s^2
    let mut bank = AttitudeObserver::new(cfg).unwrap();
    // state: [p, q, r, phi, theta, psi, v_z]
    let deriv = |x: &[f64; 7], tau: &[f64; 3], thrust: f64| -> [f64; 7] {
        let (p, q, r) = (x[0], x[1], x[2]);
        let (sf, cf) = x[3].sin_cos();
        let (tt, ct) = (x[4].tan(), x[4].cos());
        [
            ((iyy - izz) * q * r + tau[0]) / ixx + d_true[0],
            ((izz - ixx) * p * r + tau[1]) / iyy + d_true[1],
            ((ixx - iyy) * p * q + tau[2]) / izz + d_true[2],
            p + (q * sf + r * cf) * tt,
            q * cf - r * sf,
            (q * sf + r * cf) / ct,
            -g + cf * ct * thrust / m - kd / m * x[6] + d_true[3],
        ]
    };
    let dt = 1e-3;
    let mut x = [0.5, -0.3, 1.0, 0.05, -0.04, 0.0, 0.0];
    let meas = |x: &[f64; 7], tau: [f64; 3], thrust: f64| AttitudeObserverInput {
        omega: [x[0], x[1], x[2]],
        euler: [x[3], x[4], x[5]],
        v_z: x[6],
        torque: tau,
        thrust,
        rotor_momentum: 0.0,
    };
    bank.update(&meas(&x, [0.0; 3], 0.0), dt).unwrap();
    let mut worst_late = [0.0f64; 4];
    for k in 0..4000usize {
        let t = k as f64 * dt;
        // feedback keeps the body near level while it spins; torque held over the step
        let tau = [
            -0.01 * x[3] - 0.004 * x[0] + 0.003 * (5.0 * t).sin(),
            -0.01 * x[4] - 0.004 * x[1],
            -0.002 * (x[2] - 1.0),
        ];
        let thrust = m * g * 1.05 - 1.0 * x[6];
        let k1 = deriv(&x, &tau, thrust);
        let add = |a: &[f64; 7], b: &[f64; 7], h: f64| {
            std::array::from_fn::<f64, 7, _>(|i| a[i] + h * b[i])
        };
        let k2 = deriv(&add(&x, &k1, dt / 2.0), &tau, thrust);
        let k3 = deriv(&add(&x, &k2, dt / 2.0), &tau, thrust);
        let k4 = deriv(&add(&x, &k3, dt), &tau, thrust);
        x = std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        let est = bank.update(&meas(&x, tau, thrust), dt).unwrap();
        if t > 2.0 {
            for i in 0..4 {
                worst_late[i] = worst_late[i].max((est[i] - d_true[i]).abs());
            }
        }
    }
    for i in 0..4 {
        assert!(
            worst_late[i] < 0.02 * d_true[i].abs(),
            "channel {i}: |d_hat - d| up to {} after 2 s (d = {})",
            worst_late[i],
            d_true[i]
        );
    }
}

#[test]
fn translational_bank_estimates_world_acceleration_disturbance() {
    let cfg = TranslationalObserverConfig::default();
    let a_d = [1.5, -2.5, 0.7];
    let mut bank = TranslationalObserver::new(cfg).unwrap();
    let dt = 0.02; // MPC rate
    let mut v = [0.0; 3];
    let mut est = [0.0; 3];
    for k in 0..300usize {
        let t = k as f64 * dt;
        let euler = [0.1 * (0.5 * t).sin(), -0.08, 0.3 * t];
        let thrust = cfg.mass * cfg.gravity * 1.02;
        if k == 0 {
            bank.update(&v, &euler, thrust, dt).unwrap();
        }
        // integrate the plant finely with the attitude interpolated linearly over the step
        let next = [0.1 * (0.5 * (t + dt)).sin(), -0.08, 0.3 * (t + dt)];
        let sub = 200usize;
        for j in 0..sub {
            let s = (j as f64 + 0.5) / sub as f64;
            let e: [f64; 3] = std::array::from_fn(|i| euler[i] + s * (next[i] - euler[i]));
            let dir = thrust_direction(&e);
            for i in 0..3 {
                let grav = if i == 2 { cfg.gravity } else { 0.0 };
                // the vehicle's own drag is modelled by the bank (and by the MPC)
                v[i] += dt / sub as f64 * (-grav + dir[i] * thrust / cfg.mass - cfg.drag / cfg.mass * v[i] + a_d[i]);
            }
        }
        est = bank.update(&v, &next, thrust, dt).unwrap();
    }
    for i in 0..3 {
        assert!(
            (est[i] - a_d[i]).abs() < 0.01,
            "axis {i}: estimate {} vs true {}",
            est[i],
            a_d[i]
        );
    }
}

#[test]
fn snapshot_restore_is_bit_identical() {
    let mut a = AttitudeObserver::new(AttitudeObserverConfig::default()).unwrap();
    let mut input = AttitudeObserverInput {
        thrust: 12.0,
        ..Default::default()
    };
    for k in 0..50usize {
        input.omega = [0.01 * k as f64, -0.02, 0.003 * k as f64];
        input.v_z = 0.01 * k as f64;
        a.update(&input, 2e-3).unwrap();
    }
    let json = serde_json::to_string(&a).unwrap();
    let mut b: AttitudeObserver = serde_json::from_str(&json).unwrap();
    for k in 50..100usize {
        input.omega = [0.01 * k as f64, -0.02, 0.003 * k as f64];
        let ea = a.update(&input, 2e-3).unwrap();
        let eb = b.update(&input, 2e-3).unwrap();
        assert_eq!(
            ea.map(f64::to_bits),
            eb.map(f64::to_bits),
            "step {k}: restored observer diverged"
        );
    }
}
