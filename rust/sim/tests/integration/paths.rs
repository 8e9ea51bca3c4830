//! Reference paths: shipped data, loaders, processing, splines, synthetic shapes, time scaling.
use quadgain_sim::nalgebra::{UnitQuaternion, Vector3};
use quadgain_sim::path::{
    builtin_sequences, builtin_trajectory, load_trajectory, make_sign_continuous, parse_trajectory,
    Path, PathOptions, PathSpec, RawTrajectory, TrajectoryFormat,
};

fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn assert_close(actual: f64, expected: f64, tol: f64, what: &str) {
    assert!(
        (actual - expected).abs() <= tol,
        "{what}: got {actual}, expected {expected} (tolerance {tol}, error {})",
        (actual - expected).abs()
    );
}

fn assert_vec_close(actual: &Vector3<f64>, expected: &Vector3<f64>, tol: f64, what: &str) {
    let err = (actual - expected).norm();
    assert!(
        err <= tol,
        "{what}: got {actual:?}, expected {expected:?} (tolerance {tol}, error {err})"
    );
}

/// SOURCES.md statistics table: (sequence, duration s, path length m).
fn sources_table() -> [(&'static str, f64, f64); 5] {
    [
        ("MH_01_easy", 181.905, 80.63),
        ("V1_01_easy", 143.555, 58.59),
        ("V1_02_medium", 83.505, 75.89),
        ("V2_02_medium", 115.450, 83.23),
        ("V2_03_difficult", 114.845, 86.13),
    ]
}

fn v1_02() -> Path {
    PathSpec::Euroc {
        sequence: "V1_02_medium".into(),
    }
    .build(&PathOptions::default())
    .expect("V1_02_medium builds")
}

#[test]
fn shipped_sequences_match_sources_table() {
    let names: Vec<&str> = sources_table().iter().map(|r| r.0).collect();
    assert_eq!(
        builtin_sequences(),
        names.as_slice(),
        "shipped sequence list"
    );
    for (name, duration, length) in sources_table() {
        let raw = builtin_trajectory(name).expect("shipped sequence parses");
        assert_close(
            raw.duration(),
            duration,
            0.01 * duration,
            &format!("{name} raw duration, s"),
        );
        assert_close(
            raw.path_length(),
            length,
            0.01 * length,
            &format!("{name} raw path length, m"),
        );
        assert_close(raw.t[0], 0.0, 0.0, &format!("{name} first time"));
        assert!(
            raw.len() > 4000,
            "{name}: {} samples, expected a 50 Hz file",
            raw.len()
        );
    }
}

#[test]
fn every_shipped_sequence_builds_into_a_sensible_path() {
    for (name, duration, length) in sources_table() {
        let path = PathSpec::Euroc {
            sequence: name.into(),
        }
        .build(&PathOptions::default())
        .expect("builds");
        let info = path.info();
        assert!(
            info.duration_s > 0.5 * duration && info.duration_s <= duration,
            "{name} flown duration {}",
            info.duration_s
        );
        assert!(
            info.path_length_m > 0.8 * length && info.path_length_m < length,
            "{name} flown length {}",
            info.path_length_m
        );
        assert!(
            info.max_speed_mps < 2.5,
            "{name} max speed {}",
            info.max_speed_mps
        );
        assert!(
            path.start().v.norm() < 0.1,
            "{name} start speed {}",
            path.start().v.norm()
        );
    }
}

#[test]
fn default_smoothing_reproduces_the_sources_quarter_second_speeds() {
    // SOURCES.md "vmax (±0.25 s)": smoothing_s = 0.25 is the ±0.25 s moving-average equivalent
    let table = [
        ("MH_01_easy", 1.94),
        ("V1_01_easy", 1.03),
        ("V1_02_medium", 1.96),
        ("V2_02_medium", 1.92),
        ("V2_03_difficult", 2.05),
    ];
    for (name, vmax) in table {
        let path = PathSpec::Euroc {
            sequence: name.into(),
        }
        .build(&PathOptions::default())
        .expect("builds");
        assert_close(
            path.info().max_speed_mps,
            vmax,
            0.03 * vmax,
            &format!("{name} max speed vs SOURCES vmax ±0.25 s, m/s"),
        );
    }
}

#[test]
fn asl_and_tum_fixtures_parse_to_the_same_path() {
    let asl = load_trajectory(&fixture("v1_02_segment_asl.csv"), None)
        .expect("ASL fixture (auto-detected)");
    let tum = load_trajectory(&fixture("v1_02_segment_tum.txt"), None)
        .expect("TUM fixture (auto-detected)");
    let asl_explicit = load_trajectory(
        &fixture("v1_02_segment_asl.csv"),
        Some(TrajectoryFormat::EurocAsl),
    )
    .expect("ASL explicit");
    let tum_explicit = load_trajectory(
        &fixture("v1_02_segment_tum.txt"),
        Some(TrajectoryFormat::Tum),
    )
    .expect("TUM explicit");
    assert_eq!(asl, asl_explicit, "ASL: detected vs explicit format");
    assert_eq!(tum, tum_explicit, "TUM: detected vs explicit format");
    assert_eq!(asl.len(), 300, "ASL fixture rows");
    assert_eq!(tum.len(), asl.len(), "row counts");
    for i in 0..asl.len() {
        assert_close(tum.t[i], asl.t[i], 10e-6, &format!("time of row {i}, s"));
        assert_vec_close(&tum.p[i], &asl.p[i], 1e-12, &format!("position of row {i}"));
        let dot = tum.q[i].coords.dot(&asl.q[i].coords).abs();
        assert_close(dot, 1.0, 1e-12, &format!("|q_tum . q_asl| of row {i}"));
    }
    assert_close(
        asl.duration(),
        299.0 * 0.005,
        1e-9,
        "ASL fixture duration, s",
    );
}

#[test]
fn sign_continuity_fix_removes_flips_and_keeps_rotations() {
    let mut asl = load_trajectory(&fixture("v1_02_segment_asl.csv"), None).expect("ASL fixture");
    let before = asl.clone();
    let flips_in_file = asl
        .q
        .windows(2)
        .filter(|w| w[0].coords.dot(&w[1].coords) < 0.0)
        .count();
    assert_eq!(
        flips_in_file, 2,
        "sign flips in the fixture segment (rows 1552, 1642 of V1_02)"
    );
    let changed = asl.make_quaternions_continuous();
    assert!(changed > 0, "some samples re-signed");
    for (i, w) in asl.q.windows(2).enumerate() {
        assert!(
            w[0].coords.dot(&w[1].coords) > 0.99,
            "consecutive quaternions {i}, {} in one hemisphere",
            i + 1
        );
    }
    for (i, (a, b)) in asl.q.iter().zip(&before.q).enumerate() {
        assert_close(
            a.angle_to(b),
            0.0,
            1e-7,
            &format!("rotation of sample {i} unchanged, rad"),
        );
    }

    // synthetic: a slow yaw rotation with every third sample negated
    let mut q: Vec<UnitQuaternion<f64>> = (0..30)
        .map(|k| {
            let r = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.05 * f64::from(k));
            if k % 3 == 1 {
                UnitQuaternion::new_unchecked(-r.into_inner())
            } else {
                r
            }
        })
        .collect();
    let n = make_sign_continuous(&mut q);
    assert_eq!(n, 10, "negated samples fixed");
    assert!(q.iter().all(|x| x.w > 0.0), "all back to w > 0");
}

#[test]
fn recorded_spline_derivatives_match_finite_differences() {
    let path = v1_02();
    let d = 1e-3;
    let mut t = 0.37;
    while t < path.duration() - 0.01 {
        let r = path.sample(t);
        let (rm, rp) = (path.sample(t - d), path.sample(t + d));
        assert_vec_close(
            &r.v,
            &((rp.p - rm.p) / (2.0 * d)),
            1e-4,
            &format!("v vs dp/dt at t = {t:.3} s"),
        );
        assert_vec_close(
            &r.a,
            &((rp.v - rm.v) / (2.0 * d)),
            2e-2,
            &format!("a vs dv/dt at t = {t:.3} s"),
        );
        assert_close(
            r.yaw_rate,
            (rp.yaw - rm.yaw) / (2.0 * d),
            1e-4,
            &format!("yaw rate vs dyaw/dt at t = {t:.3} s"),
        );
        t += 0.731;
    }
    // C2 at a knot (knots are 20 ms apart in the 50 Hz data)
    let knot = 40.0 * 0.02;
    let (l, r) = (path.sample(knot - 1e-9), path.sample(knot + 1e-9));
    assert_vec_close(&l.p, &r.p, 1e-8, "p continuous at a knot");
    assert_vec_close(&l.v, &r.v, 1e-6, "v continuous at a knot");
    assert_vec_close(&l.a, &r.a, 1e-5, "a continuous at a knot");
}

#[test]
fn built_v1_02_info_is_sensible() {
    let raw = builtin_trajectory("V1_02_medium").expect("raw");
    let path = v1_02();
    let info = path.info();
    // smoothing removes the small fast wiggles and trimming the resting jitter: ~2% shorter
    assert_close(
        info.path_length_m,
        raw.path_length(),
        0.03 * raw.path_length(),
        "flown vs raw length, m",
    );
    assert!(
        info.max_speed_mps > 1.5 && info.max_speed_mps < 2.5,
        "max speed {} m/s",
        info.max_speed_mps
    );
    // the 3.4 s pre-take-off rest is trimmed down to a 0.5 s margin
    assert_close(
        info.duration_s,
        raw.duration() - 2.9,
        0.3,
        "flown duration, s",
    );
    assert_eq!(
        info.samples,
        (info.duration_s / 0.02).round() as usize + 1,
        "50 Hz knots"
    );
    // SOURCES.md ranges: x -2.29..1.93, y -1.89..3.28, z 0.97..2.18 (smoothing shrinks them)
    let (lo, hi) = ([-2.29, -1.89, 0.97], [1.93, 3.28, 2.18]);
    for i in 0..3 {
        assert!(
            info.bbox_min[i] >= lo[i] - 0.02 && info.bbox_min[i] < lo[i] + 0.15,
            "bbox_min[{i}] = {}",
            info.bbox_min[i]
        );
        assert!(
            info.bbox_max[i] <= hi[i] + 0.02 && info.bbox_max[i] > hi[i] - 0.15,
            "bbox_max[{i}] = {}",
            info.bbox_max[i]
        );
    }
    let start = path.start();
    assert!(
        start.v.norm() < 0.02,
        "flown path starts at rest: |v| = {}",
        start.v.norm()
    );
    assert_vec_close(&start.p, &raw.p[0], 0.01, "start is the resting position");
    // EuRoC IMU z axis points forward: at rest the yaw is that axis' azimuth
    let z_axis = raw.q[0] * Vector3::z();
    assert_close(
        start.yaw,
        z_axis.y.atan2(z_axis.x),
        0.02,
        "start yaw from the IMU z axis, rad",
    );
}

#[test]
fn trimming_removes_the_hand_carried_start_of_mh_01() {
    let trimmed = PathSpec::Euroc {
        sequence: "MH_01_easy".into(),
    }
    .build(&PathOptions::default())
    .expect("MH_01");
    let untrimmed = PathSpec::Euroc {
        sequence: "MH_01_easy".into(),
    }
    .build(&PathOptions {
        trim: false,
        ..PathOptions::default()
    })
    .expect("MH_01 untrimmed");
    assert_close(untrimmed.duration(), 181.9, 0.03, "untrimmed duration, s");
    // rest from 18.9 to 43.5 s: the flight starts ~0.5 s before its end
    assert_close(trimmed.duration(), 181.9 - 43.0, 0.5, "trimmed duration, s");
    assert!(trimmed.start().v.norm() < 0.02, "starts at rest");
    assert_close(
        trimmed.start().p.z,
        0.57,
        0.02,
        "starts on the take-off spot, z m",
    );
}

#[test]
fn holds_end_points_outside_the_path() {
    let path = v1_02();
    let end = path.sample(path.duration());
    for (t, held, what) in [
        (-1.0, path.sample(0.0), "before start"),
        (f64::NAN, path.sample(0.0), "NaN time"),
        (path.duration() + 5.0, end, "after end"),
    ] {
        let r = path.sample(t);
        assert_vec_close(&r.p, &held.p, 0.0, &format!("{what}: position held"));
        assert_close(r.yaw, held.yaw, 0.0, &format!("{what}: yaw held"));
        assert_vec_close(
            &r.v,
            &Vector3::zeros(),
            0.0,
            &format!("{what}: zero velocity"),
        );
        assert_vec_close(
            &r.a,
            &Vector3::zeros(),
            0.0,
            &format!("{what}: zero acceleration"),
        );
        assert_close(r.yaw_rate, 0.0, 0.0, &format!("{what}: zero yaw rate"));
    }
}

fn synthetic_specs() -> Vec<(&'static str, PathSpec)> {
    vec![
        (
            "circle",
            PathSpec::Circle {
                center: [1.0, -2.0, 1.5],
                radius_m: 2.0,
                speed_mps: 1.5,
                duration_s: 20.0,
            },
        ),
        (
            "lemniscate",
            PathSpec::Lemniscate {
                center: [0.0, 0.0, 2.0],
                half_width_m: 3.0,
                period_s: 12.0,
                duration_s: 24.0,
            },
        ),
        (
            "helix",
            PathSpec::Helix {
                center: [0.0, 1.0, 1.0],
                radius_m: 1.5,
                speed_mps: -1.2,
                climb_mps: 0.2,
                duration_s: 15.0,
            },
        ),
    ]
}

#[test]
fn synthetic_derivatives_match_finite_differences() {
    let d = 1e-4;
    for (name, spec) in synthetic_specs() {
        let path = spec
            .build(&PathOptions::default())
            .expect("synthetic builds");
        let mut t = 0.05;
        while t < path.duration() - 0.05 {
            let (r, rm, rp) = (path.sample(t), path.sample(t - d), path.sample(t + d));
            assert_vec_close(
                &r.v,
                &((rp.p - rm.p) / (2.0 * d)),
                1e-6,
                &format!("{name}: v vs dp/dt at {t:.2} s"),
            );
            assert_vec_close(
                &r.a,
                &((rp.v - rm.v) / (2.0 * d)),
                1e-6,
                &format!("{name}: a vs dv/dt at {t:.2} s"),
            );
            assert_close(r.yaw, 0.0, 0.0, &format!("{name}: constant yaw"));
            t += 0.377;
        }
    }
}

#[test]
fn synthetic_shapes_have_their_geometry() {
    let circle = synthetic_specs()[0]
        .1
        .build(&PathOptions::default())
        .expect("circle");
    let c = Vector3::new(1.0, -2.0, 1.5);
    assert_vec_close(
        &circle.start().p,
        &Vector3::new(3.0, -2.0, 1.5),
        1e-12,
        "circle starts at c + (r, 0, 0)",
    );
    for k in 0..50 {
        let r = circle.sample(0.4 * f64::from(k));
        assert_close((r.p - c).norm(), 2.0, 1e-12, "circle radius, m");
        assert_close(r.v.norm(), 1.5, 1e-12, "circle speed, m/s");
        assert_close(
            r.a.norm(),
            1.5 * 1.5 / 2.0,
            1e-12,
            "centripetal acceleration, m/s^2",
        );
    }
    let info = circle.info();
    assert_close(
        info.path_length_m,
        1.5 * 20.0,
        1e-3,
        "circle length = speed x duration, m",
    );
    assert_close(info.max_speed_mps, 1.5, 1e-12, "circle max speed, m/s");
    let lem = synthetic_specs()[1]
        .1
        .build(&PathOptions::default())
        .expect("lemniscate");
    let li = lem.info();
    assert_close(
        li.bbox_max[0] - li.bbox_min[0],
        6.0,
        1e-3,
        "lemniscate x extent = 2 half-width, m",
    );
    assert_close(
        li.bbox_max[1] - li.bbox_min[1],
        3.0,
        1e-3,
        "lemniscate y extent = half-width, m",
    );
    assert_vec_close(
        &lem.start().p,
        &Vector3::new(0.0, 0.0, 2.0),
        1e-12,
        "lemniscate starts at the centre",
    );
    let helix = synthetic_specs()[2]
        .1
        .build(&PathOptions::default())
        .expect("helix");
    assert_close(
        helix.info().bbox_max[2] - helix.info().bbox_min[2],
        0.2 * 15.0,
        1e-9,
        "helix climb, m",
    );
    assert_close(
        helix.info().max_speed_mps,
        (1.2_f64.powi(2) + 0.04).sqrt(),
        1e-12,
        "helix speed, m/s",
    );
}

#[test]
fn step_is_a_true_discontinuity() {
    let spec = PathSpec::Step {
        start: [0.0, 0.0, 1.0],
        end: [1.0, 0.0, 2.0],
        step_time_s: 2.0,
        duration_s: 10.0,
    };
    let path = spec.build(&PathOptions::default()).expect("step");
    let before = path.sample(2.0 - 1e-9);
    let after = path.sample(2.0);
    assert_vec_close(
        &before.p,
        &Vector3::new(0.0, 0.0, 1.0),
        0.0,
        "before the step",
    );
    assert_vec_close(
        &after.p,
        &Vector3::new(1.0, 0.0, 2.0),
        0.0,
        "at and after the step",
    );
    for r in [before, after, path.sample(5.0)] {
        assert_vec_close(&r.v, &Vector3::zeros(), 0.0, "step velocity is zero");
        assert_vec_close(&r.a, &Vector3::zeros(), 0.0, "step acceleration is zero");
    }
    let info = path.info();
    assert_close(
        info.path_length_m,
        2.0_f64.sqrt(),
        1e-12,
        "step length = |end - start|, m",
    );
    assert_close(info.max_speed_mps, 0.0, 0.0, "step max reference speed");
    let hover = PathSpec::Hover {
        position: [1.0, 2.0, 3.0],
        duration_s: 5.0,
    }
    .build(&PathOptions::default())
    .expect("hover");
    assert_close(hover.info().path_length_m, 0.0, 0.0, "hover length");
    assert_vec_close(
        &hover.sample(2.5).p,
        &Vector3::new(1.0, 2.0, 3.0),
        0.0,
        "hover position",
    );
}

#[test]
fn time_scale_two_halves_duration_and_doubles_speeds() {
    let fast = PathOptions {
        time_scale: 2.0,
        ..PathOptions::default()
    };
    let mut cases: Vec<(String, PathSpec)> = synthetic_specs()
        .into_iter()
        .map(|(n, s)| (n.to_owned(), s))
        .collect();
    cases.push((
        "V1_02_medium".into(),
        PathSpec::Euroc {
            sequence: "V1_02_medium".into(),
        },
    ));
    for (name, spec) in cases {
        let base = spec.build(&PathOptions::default()).expect("base");
        let scaled = spec.build(&fast).expect("scaled");
        let (bi, si) = (base.info(), scaled.info());
        assert_close(
            si.duration_s,
            bi.duration_s / 2.0,
            1e-12,
            &format!("{name}: duration halves, s"),
        );
        assert_close(
            si.max_speed_mps,
            2.0 * bi.max_speed_mps,
            1e-12,
            &format!("{name}: max speed doubles, m/s"),
        );
        assert_close(
            si.path_length_m,
            bi.path_length_m,
            1e-12,
            &format!("{name}: length unchanged, m"),
        );
        for k in 1..20 {
            let t = si.duration_s * f64::from(k) / 20.0;
            let (b, s) = (base.sample(2.0 * t), scaled.sample(t));
            assert_vec_close(
                &s.p,
                &b.p,
                1e-12,
                &format!("{name}: same position at t = {t:.2} s"),
            );
            assert_vec_close(
                &s.v,
                &(2.0 * b.v),
                1e-12,
                &format!("{name}: velocity x2 at t = {t:.2} s"),
            );
            assert_vec_close(
                &s.a,
                &(4.0 * b.a),
                1e-11,
                &format!("{name}: acceleration x4 at t = {t:.2} s"),
            );
            assert_close(
                s.yaw_rate,
                2.0 * b.yaw_rate,
                1e-12,
                &format!("{name}: yaw rate x2 at t = {t:.2} s"),
            );
        }
    }
}

#[test]
fn smoothing_reduces_peak_acceleration_and_zero_disables_it() {
    let spec = PathSpec::Euroc {
        sequence: "V1_02_medium".into(),
    };
    // peak |a| and total variation of a (sum of |a(t+dt) - a(t)|), m/s^2
    let acc_stats = |path: &Path| {
        let (mut peak, mut tv) = (0.0_f64, 0.0);
        let mut prev = path.sample(0.0).a;
        let mut t = 0.0;
        while t < path.duration() {
            let a = path.sample(t).a;
            peak = peak.max(a.norm());
            tv += (a - prev).norm();
            prev = a;
            t += 0.005;
        }
        (peak, tv)
    };
    let smooth = spec
        .build(&PathOptions::default())
        .expect("default smoothing");
    let raw = spec
        .build(&PathOptions {
            smoothing_s: 0.0,
            ..PathOptions::default()
        })
        .expect("no smoothing");
    let ((peak_s, tv_s), (peak_r, tv_r)) = (acc_stats(&smooth), acc_stats(&raw));
    assert!(
        tv_s < 0.3 * tv_r,
        "total variation of a: smoothed {tv_s} vs unsmoothed {tv_r} m/s^2"
    );
    assert!(
        peak_s < 0.8 * peak_r,
        "peak |a|: smoothed {peak_s} vs unsmoothed {peak_r} m/s^2"
    );
    assert!(
        peak_s < 10.0,
        "smoothed peak |a| {peak_s} m/s^2 is within a quadrotor's reach"
    );
    // without smoothing or trimming the spline interpolates the 50 Hz samples
    let plain = spec
        .build(&PathOptions {
            smoothing_s: 0.0,
            trim: false,
            ..PathOptions::default()
        })
        .expect("no smoothing, no trimming");
    let traj = builtin_trajectory("V1_02_medium").expect("raw");
    for k in [0, 1000, 2345, traj.len() - 2] {
        assert_vec_close(
            &plain.sample(traj.t[k]).p,
            &traj.p[k],
            1e-9,
            &format!("unsmoothed spline through sample {k}"),
        );
    }
}

#[test]
fn path_spec_json_builds_and_file_spec_reads_fixtures() {
    let spec: PathSpec =
        serde_json::from_str(r#"{"kind": "circle", "center": [0, 0, 1], "radius_m": 1, "speed_mps": 1, "duration_s": 6.3}"#)
            .expect("circle JSON");
    assert_close(
        spec.build(&PathOptions::default())
            .expect("builds")
            .duration(),
        6.3,
        1e-12,
        "circle duration, s",
    );
    let opts: PathOptions =
        serde_json::from_str(r#"{"time_scale": 0.5}"#).expect("partial options JSON");
    assert_close(opts.smoothing_s, 0.25, 0.0, "default smoothing_s");
    let file = PathSpec::File {
        path: fixture("v1_02_segment_tum.txt").display().to_string(),
        format: None,
    };
    let path = file
        .build(&PathOptions {
            trim: false,
            ..PathOptions::default()
        })
        .expect("fixture path");
    assert_close(path.duration(), 1.495, 0.005, "fixture path duration, s");
}

#[test]
fn parse_tolerates_layout_variations() {
    // columns reordered, extra columns, CRLF, blank and comment lines, BOM
    let text = "\u{feff}x,y,z,t_s,qx,qy,qz,qw,extra\r\n1,2,3,0.0,0,0,0,1,9\r\n\r\n# note\r\n1.5,2,3,0.5,0,0,0,1,9\r\n";
    let traj = parse_trajectory(text, "reordered.csv", None).expect("reordered quadgain CSV");
    assert_eq!(traj.len(), 2, "two samples");
    assert_close(traj.t[1], 0.5, 1e-15, "second time, s");
    assert_vec_close(
        &traj.p[1],
        &Vector3::new(1.5, 2.0, 3.0),
        0.0,
        "second position",
    );
    // header-less TUM
    let tum = parse_trajectory(
        "10.0 1 2 3 0 0 0 1\n10.25 1 2 3 0 0 0 1\n",
        "plain.tum",
        None,
    )
    .expect("header-less TUM");
    assert_close(tum.t[1], 0.25, 1e-15, "header-less TUM time, s");
    // ASL without unit suffixes, with spaces
    let asl = "#timestamp, p_RS_R_x, p_RS_R_y, p_RS_R_z, q_RS_w, q_RS_x, q_RS_y, q_RS_z\n100, 0, 0, 0, 1, 0, 0, 0\n5000100, 0.5, 0, 0, 1, 0, 0, 0\n";
    let a = parse_trajectory(asl, "bare.csv", None).expect("ASL without units");
    assert_close(a.t[1], 0.005, 1e-15, "ASL ns -> s");
    let r = RawTrajectory {
        t: vec![0.0, 1.0],
        p: vec![Vector3::zeros(), Vector3::new(3.0, 4.0, 0.0)],
        q: vec![UnitQuaternion::identity(); 2],
    };
    assert_close(r.path_length(), 5.0, 1e-15, "RawTrajectory::path_length, m");
    assert_close(r.duration(), 1.0, 0.0, "RawTrajectory::duration, s");
}
