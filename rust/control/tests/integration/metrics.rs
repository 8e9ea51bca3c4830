//! Metrics on synthetic signals with known answers, DRR limits, CSV output.
use quadgain_control::log::{FlightLog, FlightRecord, MpcStepStatus};
use quadgain_control::metrics::{
    disturbance_rejection_ratio, high_pass_rms, step_metrics, Metrics, MetricsConfig, RunOutcome,
    StepSpec,
};
use quadgain_control::ControlError;

const DT: f64 = 0.01;

/// `n` records at 100 Hz along x at 1 m/s, with position error `err` and disturbance `a_d`.
fn log_data(n: usize, err: [f64; 3], a_d: [f64; 3]) -> FlightLog {
    let mut log = FlightLog::for_duration(n as f64 * DT, DT).unwrap();
    for k in 0..n {
        let t = k as f64 * DT;
        let p_ref = [t, 0.0, 1.0];
        log.push(FlightRecord {
            t,
            p_ref,
            p: [p_ref[0] + err[0], p_ref[1] + err[1], p_ref[2] + err[2]],
            disturbance_accel: a_d,
            ..Default::default()
        });
    }
    log
}

fn second_order(zeta: f64, wn: f64, t: f64) -> f64 {
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    1.0 - (-zeta * wn * t).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t + zeta.acos()).sin()
}

fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let flo = f(lo);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) > 0.0) == (flo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn rmse_of_a_constant_error_and_path_percentage() {
    let log = log_data(1001, [0.3, -0.4, 0.0], [0.0; 3]);
    let m = Metrics::compute(
        &log,
        &RunOutcome::default(),
        &MetricsConfig::default(),
        None,
    )
    .unwrap();
    assert!(
        (m.position_rmse_m - 0.5).abs() < 1e-12,
        "RMSE of a constant 0.5 m error = {}",
        m.position_rmse_m
    );
    assert!(
        (m.max_position_error_m - 0.5).abs() < 1e-12,
        "max error = {}",
        m.max_position_error_m
    );
    assert!(
        (m.path_length_m - 10.0).abs() < 1e-9,
        "path length of 10 s at 1 m/s = {}",
        m.path_length_m
    );
    let pct = m.position_rmse_pct_path.unwrap();
    assert!(
        (pct - 5.0).abs() < 1e-9,
        "RMSE 0.5 m over 10 m = 5 %, got {pct}"
    );
    assert!(
        (m.duration_s - 10.0).abs() < 1e-9,
        "duration {}",
        m.duration_s
    );
    assert!(m.success && !m.crashed, "no crash reported: success");
    assert!(
        m.mpc_solve_time.is_none() && m.drr.is_none(),
        "no solves, no calm twin"
    );
    let crash = Metrics::compute(
        &log,
        &RunOutcome {
            crashed: true,
            geofence_breach: false,
        },
        &MetricsConfig::default(),
        None,
    )
    .unwrap();
    assert!(!crash.success, "a crash is not a success");
}

#[test]
fn step_metrics_of_an_analytic_second_order_response() {
    let (zeta, wn) = (0.5, 2.0);
    let dt = 1e-3;
    let t: Vec<f64> = (0..15_000usize).map(|k| k as f64 * dt).collect();
    let (from, to, t_step) = (1.0, 3.0, 1.0);
    let y: Vec<f64> = t
        .iter()
        .map(|&tk| {
            if tk < t_step {
                from
            } else {
                from + (to - from) * second_order(zeta, wn, tk - t_step)
            }
        })
        .collect();
    let s = step_metrics(&t, &y, t_step, from, to).unwrap();
    // references from the continuous response
    let t10 = bisect(|x| second_order(zeta, wn, x) - 0.1, 0.0, 1.0);
    let t90 = bisect(|x| second_order(zeta, wn, x) - 0.9, 0.0, 1.5);
    let rise = s.rise_time_s.unwrap();
    assert!(
        (rise - (t90 - t10)).abs() < 1e-4,
        "rise time {rise} vs analytic {}",
        t90 - t10
    );
    let os = 100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
    assert!(
        (s.overshoot_pct - os).abs() < 1e-3,
        "overshoot {} % vs analytic {os} %",
        s.overshoot_pct
    );
    // settling: last exit from the 5 % band of the continuous response (fine scan, then bisection)
    let fine = 1e-5;
    let mut last_out = 0.0;
    let mut x = 0.0;
    while x < 10.0 {
        if (second_order(zeta, wn, x) - 1.0).abs() > 0.05 {
            last_out = x;
        }
        x += fine;
    }
    let sign = if second_order(zeta, wn, last_out) > 1.0 {
        1.0
    } else {
        -1.0
    };
    let t_settle = bisect(
        |x| second_order(zeta, wn, x) - 1.0 - sign * 0.05,
        last_out,
        last_out + fine,
    );
    let settle = s.settling_time_s.unwrap();
    assert!(
        (settle - t_settle).abs() < 1e-4,
        "settling time {settle} vs analytic {t_settle}"
    );
    let envelope = -(0.05 * (1.0 - zeta * zeta).sqrt()).ln() / (zeta * wn);
    assert!(
        settle <= envelope,
        "settling {settle} must be within the envelope bound {envelope}"
    );

    // through a flight log on the z axis
    let mut log = FlightLog::with_capacity(t.len());
    for (&tk, &yk) in t.iter().zip(&y) {
        log.push(FlightRecord {
            t: tk,
            p: [0.0, 0.0, yk],
            p_ref: [0.0, 0.0, if tk < t_step { from } else { to }],
            ..Default::default()
        });
    }
    let cfg = MetricsConfig {
        step: Some(StepSpec {
            axis: 2,
            t_step,
            from,
            to,
        }),
        ..Default::default()
    };
    let m = Metrics::compute(&log, &RunOutcome::default(), &cfg, None).unwrap();
    assert_eq!(
        m.step.unwrap(),
        s,
        "Metrics::compute uses the same step definition"
    );

    // a response that never settles and never rises
    let flat = vec![from; t.len()];
    let none = step_metrics(&t, &flat, t_step, from, to).unwrap();
    assert_eq!(
        (none.rise_time_s, none.settling_time_s),
        (None, None),
        "no rise, no settling for a flat signal"
    );
}

#[test]
fn drr_is_one_for_identical_errors_zero_for_huge_ones_and_exact_between() {
    let a_d = [0.6, 0.8, 0.0]; // |a_d| = 1 m/s^2, D_ref = 1 m at omega_ref = 1 rad/s
    let calm = log_data(500, [0.05, -0.02, 0.01], [0.0; 3]);
    let same = log_data(500, [0.05, -0.02, 0.01], a_d);
    let drr = disturbance_rejection_ratio(&same, &calm, 1.0)
        .unwrap()
        .unwrap();
    assert_eq!(
        drr, 1.0,
        "DRR = 1 when the disturbed run tracks exactly like its calm twin"
    );
    let huge = log_data(500, [50.0, 0.0, 0.0], a_d);
    assert_eq!(
        disturbance_rejection_ratio(&huge, &calm, 1.0)
            .unwrap()
            .unwrap(),
        0.0,
        "DRR = 0 for a huge difference"
    );
    let tenth = log_data(500, [0.05, -0.02, 0.11], a_d);
    let d = disturbance_rejection_ratio(&tenth, &calm, 1.0)
        .unwrap()
        .unwrap();
    assert!(
        (d - 0.9).abs() < 1e-12,
        "0.1 m of extra error against D_ref = 1 m gives DRR = 0.9, got {d}"
    );
    let d2 = disturbance_rejection_ratio(&tenth, &calm, 2.0)
        .unwrap()
        .unwrap();
    assert!(
        (d2 - 0.6).abs() < 1e-12,
        "omega_ref = 2: D_ref = 0.25 m, DRR = 0.6, got {d2}"
    );
    assert_eq!(
        disturbance_rejection_ratio(&calm, &calm, 1.0).unwrap(),
        None,
        "no disturbance: DRR undefined"
    );
    // crashed (shorter) disturbed run: common prefix
    let short = log_data(200, [0.05, -0.02, 0.11], a_d);
    let d3 = disturbance_rejection_ratio(&short, &calm, 1.0)
        .unwrap()
        .unwrap();
    assert!(
        (d3 - 0.9).abs() < 1e-12,
        "common prefix of a shorter run, got {d3}"
    );
    let m = Metrics::compute(
        &tenth,
        &RunOutcome::default(),
        &MetricsConfig { drr_omega_ref: 1.0, ..MetricsConfig::default() },
        Some(&calm),
    )
    .unwrap();
    assert_eq!(
        m.drr,
        Some(d),
        "Metrics::compute with the calm twin reports the same DRR"
    );
    // mis-paired runs are refused
    let mut shifted = FlightLog::with_capacity(500);
    for r in calm.records() {
        shifted.push(FlightRecord {
            t: r.t + 0.005,
            ..*r
        });
    }
    assert!(
        matches!(
            disturbance_rejection_ratio(&tenth, &shifted, 1.0),
            Err(ControlError::InvalidParameter { name: "calm.t", .. })
        ),
        "calm twin with different times"
    );
}

#[test]
fn attitude_oscillation_is_the_high_pass_rms_of_body_rates() {
    let dt = 1e-3;
    let n = 20_000;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let (amp, f, fc) = (0.4, 10.0, 1.0);
    let w: Vec<[f64; 3]> = t
        .iter()
        .map(|&tk| [amp * (2.0 * std::f64::consts::PI * f * tk).sin(), 0.3, -0.2])
        .collect();
    let rms = high_pass_rms(&t, &w, fc).unwrap();
    let expected = amp / 2f64.sqrt() * f / (f * f + fc * fc).sqrt();
    assert!(
        (rms - expected).abs() < 0.01 * expected,
        "10 Hz sine through a 1 Hz high-pass: {rms} vs {expected}"
    );
    let slow: Vec<[f64; 3]> = t
        .iter()
        .map(|&tk| {
            [
                0.5 * (2.0 * std::f64::consts::PI * 0.05 * tk).sin(),
                0.0,
                0.0,
            ]
        })
        .collect();
    let rms_slow = high_pass_rms(&t, &slow, fc).unwrap();
    let expected_slow = 0.5 / 2f64.sqrt() * 0.05 / (0.05f64 * 0.05 + fc * fc).sqrt();
    assert!(
        (rms_slow - expected_slow).abs() < 0.05 * expected_slow,
        "0.05 Hz path motion attenuated 20x: {rms_slow} vs {expected_slow}"
    );
    let constant = vec![[1.0, -2.0, 0.5]; n];
    assert_eq!(
        high_pass_rms(&t, &constant, fc).unwrap(),
        0.0,
        "constant rates are no oscillation"
    );
}

#[test]
fn chattering_solve_time_statistics_and_csv() {
    let mut log = FlightLog::with_capacity(101);
    for k in 0..=100usize {
        let toggle = if k % 2 == 0 { 0.1 } else { -0.1 };
        log.push(FlightRecord {
            t: k as f64 * DT,
            u_ref: [toggle, 0.0, 0.0, 12.0 + 0.01 * k as f64],
            rotor: [700.0 + toggle * 10.0; 4],
            mpc_status: if k == 0 {
                MpcStepStatus::NotRun
            } else {
                MpcStepStatus::Solved
            },
            mpc_solve_time: (k > 0).then_some(k as f64 * 1e-3),
            ..Default::default()
        });
    }
    let m = Metrics::compute(
        &log,
        &RunOutcome::default(),
        &MetricsConfig::default(),
        None,
    )
    .unwrap();
    assert!(
        (m.chattering_u_ref[0] - 20.0).abs() < 1e-9,
        "100 jumps of 0.2 rad in 1 s = 20 rad/s, got {}",
        m.chattering_u_ref[0]
    );
    assert!(
        (m.chattering_u_ref[3] - 1.0).abs() < 1e-9,
        "thrust ramp 1 N/s, got {}",
        m.chattering_u_ref[3]
    );
    assert_eq!(
        m.chattering_u_ref[1], 0.0,
        "constant pitch command does not chatter"
    );
    assert!(
        (m.chattering_rotor - 200.0).abs() < 1e-9,
        "rotor TV 100 * 2 rad/s in 1 s, got {}",
        m.chattering_rotor
    );
    let s = m.mpc_solve_time.unwrap();
    assert_eq!(s.count, 100, "100 solves");
    assert!(
        (s.p50_s - 0.050).abs() < 1e-12 && (s.p99_s - 0.099).abs() < 1e-12,
        "p50 {} p99 {}",
        s.p50_s,
        s.p99_s
    );
    assert!((s.max_s - 0.100).abs() < 1e-12, "max {}", s.max_s);

    let mut buf = Vec::new();
    log.write_csv(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 102, "header plus 101 rows");
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(header.len(), 52, "column count of the documented layout");
    assert_eq!(header[0], "t", "first column");
    assert_eq!(*header.last().unwrap(), "mpc_solve_time", "last column");
    for (i, line) in lines.iter().enumerate().skip(1) {
        assert_eq!(
            line.split(',').count(),
            header.len(),
            "row {i} has as many cells as the header"
        );
    }
    assert!(
        lines[1].ends_with(",not_run,"),
        "missing solve time is an empty cell: {}",
        lines[1]
    );
    let row = lines[2].split(',').collect::<Vec<_>>();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(
        row[col("u_ref_phi")].parse::<f64>().unwrap(),
        -0.1,
        "u_ref_phi of record 1"
    );
    assert_eq!(
        row[col("mpc_solve_time")].parse::<f64>().unwrap(),
        1e-3,
        "solve time of record 1"
    );
}

#[test]
fn bad_logs_are_named_errors() {
    let empty = FlightLog::default();
    assert!(
        matches!(
            Metrics::compute(
                &empty,
                &RunOutcome::default(),
                &MetricsConfig::default(),
                None
            ),
            Err(ControlError::InsufficientData {
                needed: 1,
                got: 0,
                ..
            })
        ),
        "empty log"
    );
    let mut log = log_data(10, [0.0; 3], [0.0; 3]);
    let mut r = log.records()[5];
    r.p[1] = f64::NAN;
    r.t = 0.1;
    log.push(r);
    assert!(
        matches!(
            Metrics::compute(
                &log,
                &RunOutcome::default(),
                &MetricsConfig::default(),
                None
            ),
            Err(ControlError::NonFinite {
                name: "p",
                index: 10,
                ..
            })
        ),
        "NaN position in record 10 must be named"
    );
    let log = log_data(10, [0.0; 3], [0.0; 3]);
    let cfg = MetricsConfig {
        step: Some(StepSpec {
            axis: 3,
            t_step: 0.0,
            from: 0.0,
            to: 1.0,
        }),
        ..Default::default()
    };
    assert!(
        matches!(
            Metrics::compute(&log, &RunOutcome::default(), &cfg, None),
            Err(ControlError::InvalidParameter {
                name: "step.axis",
                ..
            })
        ),
        "axis 3"
    );
    assert!(
        matches!(
            FlightLog::for_duration(-1.0, 0.01),
            Err(ControlError::InvalidParameter {
                name: "duration",
                ..
            })
        ),
        "negative duration"
    );
}
