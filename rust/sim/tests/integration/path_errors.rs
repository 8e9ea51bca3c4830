//! Bad trajectory input and bad path parameters: each gives a typed error naming the file and
//! the line (and field where it applies), never a panic.
use quadgain_sim::path::{
    load_trajectory, parse_trajectory, PathError, PathOptions, PathSpec, TrajectoryFormat,
};

const HEADER: &str = "t_s,x,y,z,qw,qx,qy,qz";
const ASL_HEADER: &str = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []";

fn err(text: &str, name: &str) -> PathError {
    match parse_trajectory(text, name, None) {
        Ok(t) => panic!("{name}: expected an error, parsed {} samples", t.len()),
        Err(e) => e,
    }
}

/// The message starts with `file:line:`.
fn assert_names(e: &PathError, file: &str, line: usize) {
    let msg = e.to_string();
    let prefix = format!("{file}:{line}:");
    assert!(
        msg.starts_with(&prefix),
        "message `{msg}` should start with `{prefix}`"
    );
}

#[test]
fn missing_column() {
    let text = "t_s,x,y,z,qw,qx,qy\n0,0,0,0,1,0,0\n";
    let e = err(text, "missing.csv");
    assert!(
        matches!(&e, PathError::MissingColumn { file, line: 1, column, format: TrajectoryFormat::QuadgainCsv, .. }
            if file == "missing.csv" && column == "qz"),
        "quadgain CSV missing qz: {e:?}"
    );
    assert_names(&e, "missing.csv", 1);
    let asl = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []\n0,0,0,1,0,0,0\n";
    let e = err(asl, "asl.csv");
    assert!(
        matches!(&e, PathError::MissingColumn { line: 1, column, format: TrajectoryFormat::EurocAsl, .. } if column == "p_RS_R_z"),
        "ASL missing p_RS_R_z: {e:?}"
    );
    let tum = "# timestamp tx ty tz qx qy qz\n0 0 0 0 0 0 0\n";
    let e = err(tum, "t.tum");
    assert!(
        matches!(&e, PathError::MissingColumn { column, format: TrajectoryFormat::Tum, .. } if column == "qw"),
        "TUM missing qw: {e:?}"
    );
}

#[test]
fn non_monotonic_timestamp() {
    let text = format!("{HEADER}\n0.0,0,0,0,1,0,0,0\n0.2,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n");
    let e = err(&text, "backwards.csv");
    assert!(
        matches!(&e, PathError::NonMonotonic { line: 4, previous_line: 3, t_s, previous_t_s, .. }
            if (t_s - 0.1).abs() < 1e-12 && (previous_t_s - 0.2).abs() < 1e-12),
        "backwards time: {e:?}"
    );
    assert_names(&e, "backwards.csv", 4);
    // ASL nanoseconds compared as integers
    let asl = format!(
        "{ASL_HEADER}\n1403715524907143168,0,0,0,1,0,0,0\n1403715524907143167,0,0,0,1,0,0,0\n"
    );
    assert!(
        matches!(
            err(&asl, "asl.csv"),
            PathError::NonMonotonic { line: 3, .. }
        ),
        "1 ns backwards is caught"
    );
}

#[test]
fn duplicate_timestamp() {
    let text =
        format!("{HEADER}\n0.000,0,0,0,1,0,0,0\n0.005,0,0,0,1,0,0,0\n\n0.005000,1,0,0,1,0,0,0\n");
    let e = err(&text, "dup.csv");
    assert!(
        matches!(
            &e,
            PathError::DuplicateTimestamp {
                line: 5,
                previous_line: 3,
                ..
            }
        ),
        "duplicate: {e:?}"
    );
    assert_names(&e, "dup.csv", 5);
    let tum = "# timestamp tx ty tz qx qy qz qw\n1403715532.407140 0 0 0 0 0 0 1\n1403715532.40714 0 0 0 0 0 0 1\n";
    assert!(
        matches!(
            err(tum, "dup.tum"),
            PathError::DuplicateTimestamp { line: 3, .. }
        ),
        "TUM duplicate, different spelling"
    );
}

#[test]
fn nan_value() {
    let text = format!("{HEADER}\n0.0,0,0,0,1,0,0,0\n0.1,0,NaN,0,1,0,0,0\n");
    let e = err(&text, "nan.csv");
    assert!(
        matches!(&e, PathError::NonFinite { line: 3, column: 3, field, text, .. } if field == "y" && text == "NaN"),
        "NaN: {e:?}"
    );
    assert_names(&e, "nan.csv", 3);
    assert!(
        e.to_string().starts_with("nan.csv:3:3:"),
        "column in message: {e}"
    );
    let inf = format!("{HEADER}\n0.0,0,0,0,1,0,0,0\ninf,0,0,0,1,0,0,0\n");
    assert!(
        matches!(
            err(&inf, "inf.csv"),
            PathError::NonFinite {
                line: 3,
                column: 1,
                ..
            }
        ),
        "infinite time"
    );
}

#[test]
fn truncated_line() {
    let text = format!("{HEADER}\n0.0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0\n");
    let e = err(&text, "short.csv");
    assert!(
        matches!(
            &e,
            PathError::Truncated {
                line: 3,
                found: 6,
                expected: 8,
                ..
            }
        ),
        "truncated: {e:?}"
    );
    assert_names(&e, "short.csv", 3);
    // an ASL line cut inside the velocity columns is truncated too
    let asl = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/v1_02_segment_asl.csv"
    ))
    .expect("fixture");
    let mut lines: Vec<String> = asl.lines().take(6).map(str::to_owned).collect();
    let cut: Vec<&str> = lines[5].split(',').take(10).collect();
    lines[5] = cut.join(",");
    let e = err(&lines.join("\n"), "cut.csv");
    assert!(
        matches!(
            &e,
            PathError::Truncated {
                line: 6,
                found: 10,
                expected: 17,
                ..
            }
        ),
        "ASL cut: {e:?}"
    );
}

#[test]
fn empty_file() {
    let e = err("", "empty.csv");
    assert!(
        matches!(&e, PathError::Empty { line: 1, .. }),
        "zero bytes: {e:?}"
    );
    assert_names(&e, "empty.csv", 1);
    let e = err("\n\n  \n", "blank.csv");
    assert!(
        matches!(&e, PathError::Empty { line: 3, .. }),
        "blank lines: {e:?}"
    );
    let e = err(&format!("{HEADER}\n\n"), "header_only.csv");
    assert!(
        matches!(&e, PathError::HeaderOnly { line: 1, .. }),
        "header only: {e:?}"
    );
    assert_names(&e, "header_only.csv", 1);
}

#[test]
fn unknown_header_and_unparsable_number() {
    let e = err("time,a,b,c\n0,1,2,3\n", "weird.csv");
    assert!(
        matches!(&e, PathError::UnknownHeader { line: 1, .. }),
        "unknown header: {e:?}"
    );
    assert_names(&e, "weird.csv", 1);
    let text = format!("{HEADER}\n0.0,0,0,0,1,0,0,0\n0.1,0,0,1.2.3,1,0,0,0\n");
    let e = err(&text, "num.csv");
    assert!(
        matches!(&e, PathError::BadNumber { line: 3, column: 4, field, .. } if field == "z"),
        "bad number: {e:?}"
    );
    assert_names(&e, "num.csv", 3);
    let text = format!("{HEADER}\n0.0,0,0,0,2,0,0,0\n");
    assert!(
        matches!(
            err(&text, "q.csv"),
            PathError::BadQuaternion { line: 2, .. }
        ),
        "quaternion of norm 2"
    );
}

#[test]
fn unreadable_file_and_bad_specs() {
    let missing = std::path::Path::new("/nonexistent/quadgain/traj.csv");
    let e = load_trajectory(missing, None).expect_err("missing file");
    assert!(
        matches!(&e, PathError::Io { file, .. } if file == "/nonexistent/quadgain/traj.csv"),
        "io: {e:?}"
    );
    let e = PathSpec::Euroc {
        sequence: "V9_99".into(),
    }
    .build(&PathOptions::default())
    .expect_err("unknown");
    assert!(
        matches!(&e, PathError::UnknownSequence { name, known } if name == "V9_99" && known.contains("V1_02_medium")),
        "{e:?}"
    );
    let e = PathSpec::Circle {
        center: [0.0; 3],
        radius_m: -1.0,
        speed_mps: 1.0,
        duration_s: 5.0,
    }
    .build(&PathOptions::default())
    .expect_err("negative radius");
    assert!(
        matches!(
            e,
            PathError::InvalidSpec {
                kind: "circle",
                field: "radius_m",
                ..
            }
        ),
        "{e:?}"
    );
    let e = PathSpec::Step {
        start: [0.0; 3],
        end: [1.0, 0.0, 0.0],
        step_time_s: 11.0,
        duration_s: 10.0,
    }
    .build(&PathOptions::default())
    .expect_err("step after the end");
    assert!(
        matches!(
            e,
            PathError::InvalidSpec {
                kind: "step",
                field: "step_time_s",
                ..
            }
        ),
        "{e:?}"
    );
    let e = PathSpec::Hover {
        position: [0.0, f64::NAN, 1.0],
        duration_s: 1.0,
    }
    .build(&PathOptions::default())
    .expect_err("NaN");
    assert!(
        matches!(
            e,
            PathError::InvalidSpec {
                field: "position",
                ..
            }
        ),
        "{e:?}"
    );
    for (opts, field) in [
        (
            PathOptions {
                time_scale: 0.0,
                ..PathOptions::default()
            },
            "time_scale",
        ),
        (
            PathOptions {
                time_scale: f64::NAN,
                ..PathOptions::default()
            },
            "time_scale",
        ),
        (
            PathOptions {
                smoothing_s: -0.1,
                ..PathOptions::default()
            },
            "smoothing_s",
        ),
    ] {
        let e = PathSpec::Hover {
            position: [0.0; 3],
            duration_s: 1.0,
        }
        .build(&opts)
        .expect_err("bad option");
        assert!(
            matches!(e, PathError::InvalidOption { field: f, .. } if f == field),
            "{field}: {e:?}"
        );
    }
    let two = format!("{HEADER}\n0.0,0,0,0,1,0,0,0\n0.1,0,0,0,1,0,0,0\n");
    let raw = parse_trajectory(&two, "two.csv", None).expect("two samples parse");
    let e = quadgain_sim::path::Path::from_trajectory(&raw, &PathOptions::default(), "two.csv")
        .expect_err("too short");
    assert!(
        matches!(&e, PathError::TooShort { samples: 2, .. }),
        "{e:?}"
    );
    assert!(e.to_string().starts_with("two.csv:"), "names the file: {e}");
}

#[test]
fn inconsistent_in_memory_trajectories_and_huge_spans() {
    use quadgain_sim::nalgebra::{UnitQuaternion, Vector3};
    use quadgain_sim::path::{Path, RawTrajectory};
    let ok = |t: Vec<f64>| RawTrajectory {
        p: vec![Vector3::zeros(); t.len()],
        q: vec![UnitQuaternion::identity(); t.len()],
        t,
    };
    let opts = PathOptions::default();
    let e = Path::from_trajectory(&ok(vec![0.0, 1.0, 1.0, 2.0]), &opts, "mem")
        .expect_err("repeated time");
    assert!(
        matches!(e, PathError::InvalidTrajectory { index: 2, .. }),
        "{e:?}"
    );
    let mut short_q = ok(vec![0.0, 1.0, 2.0, 3.0]);
    short_q.q.pop();
    let e = Path::from_trajectory(&short_q, &opts, "mem").expect_err("length mismatch");
    assert!(
        matches!(e, PathError::InvalidTrajectory { index: 3, .. }),
        "{e:?}"
    );
    // ns timestamps read as seconds: a span of 1e9 s is refused at the line, not allocated
    let text = "# timestamp tx ty tz qx qy qz qw\n0 0 0 0 0 0 0 1\n0.005 0 0 0 0 0 0 1\n0.01 0 0 0 0 0 0 1\n1000000000 0 0 0 0 0 0 1\n";
    let e = parse_trajectory(text, "huge.tum", None).expect_err("span over MAX_RECORDING_S");
    assert!(matches!(e, PathError::RecordingTooLong { line: 5, .. }), "{e:?}");
    assert!(e.to_string().starts_with("huge.tum:5:"), "{e}");
    // extreme timestamps are out of range, not overflowed or saturated into duplicates
    let text = "# timestamp tx ty tz qx qy qz qw\n-1e300 0 0 0 0 0 0 1\n1e300 0 0 0 0 0 0 1\n";
    let e = parse_trajectory(text, "extreme.tum", None).expect_err("out of range");
    assert!(matches!(e, PathError::TimestampOutOfRange { line: 2, column: 1, .. }), "{e:?}");
    // the grid limit still guards in-memory trajectories: 1e9 s at 0.5 s spacing
    let mut t: Vec<f64> = (0..4).map(|k| f64::from(k) * 0.005).collect();
    t.push(1e9);
    let e = Path::from_trajectory(&ok(t), &opts, "mem").expect_err("too long");
    assert!(matches!(e, PathError::TooLong { .. }), "{e:?}");
}
