//! The documented limits of `quadgain_sim::limits` (issue 11): durations, file sizes,
//! timestamps, coordinates and jumps are refused by name, with the file and line, before
//! anything large is allocated or long is computed.
use std::time::Instant;

use quadgain_sim::limits::{MAX_COORDINATE_M, MAX_DURATION_S, MAX_TRAJECTORY_FILE_BYTES};
use quadgain_sim::path::{load_trajectory, parse_trajectory, PathError, PathOptions, PathSpec, TrajectoryFormat};
use quadgain_sim::{Scenario, ScenarioError, SimError};

const CSV: &str = "t_s,x,y,z,qw,qx,qy,qz";
const ASL: &str = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []";

fn scenario_err(json: &str) -> ScenarioError {
    Scenario::from_json_str(json, "s.json").expect_err("invalid scenario")
}

fn invalid_field(e: &ScenarioError) -> String {
    match e {
        ScenarioError::Invalid { source: SimError::InvalidParameter { field, .. }, source_name } => {
            assert_eq!(source_name, "s.json", "names the source");
            field.clone()
        }
        other => panic!("expected an invalid parameter, got {other:?}"),
    }
}

#[test]
fn huge_scenario_duration_is_refused_quickly() {
    let start = Instant::now();
    let e = scenario_err(r#"{"name": "x", "path": {"kind": "euroc", "sequence": "V1_02_medium"}, "duration_s": 1e9}"#);
    assert_eq!(invalid_field(&e), "duration_s");
    assert!(e.to_string().contains("3600"), "names the limit: {e}");
    // the hover path of the issue: 1e9 s of hover
    let e = scenario_err(r#"{"name": "x", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 1e9}}"#);
    assert_eq!(invalid_field(&e), "path.duration_s");
    // a tiny time scale stretches a short path past the limit
    let e = scenario_err(
        r#"{"name": "x", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 10}, "path_options": {"time_scale": 1e-6}}"#,
    );
    assert_eq!(invalid_field(&e), "path.duration_s");
    assert!(start.elapsed().as_secs_f64() < 1.0, "refused before any work");
    // the limit itself is accepted
    let ok = format!(r#"{{"name": "x", "path": {{"kind": "hover", "position": [0, 0, 1], "duration_s": {MAX_DURATION_S}}}, "duration_s": {MAX_DURATION_S}}}"#);
    Scenario::from_json_str(&ok, "ok.json").expect("the limit is inclusive");
}

#[test]
fn a_recorded_path_slowed_past_the_limit_is_refused() {
    let opts = PathOptions { time_scale: 0.01, ..PathOptions::default() };
    let e = PathSpec::Euroc { sequence: "V1_02_medium".into() }.build(&opts).expect_err("8000 s as flown");
    assert!(matches!(e, PathError::FlownTooLong { limit_s, .. } if limit_s == MAX_DURATION_S), "{e:?}");
    assert!(e.to_string().starts_with("builtin:V1_02_medium.csv: the path lasts"), "{e}");
}

#[test]
fn synthetic_paths_are_bounded() {
    let opts = PathOptions::default();
    let e = PathSpec::Hover { position: [0.0, 0.0, 1.0], duration_s: 1e9 }.build(&opts).expect_err("too long");
    assert!(matches!(e, PathError::InvalidSpec { field: "duration_s", .. }), "{e:?}");
    let e = PathSpec::Hover { position: [1e300, 0.0, 1.0], duration_s: 1.0 }.build(&opts).expect_err("far away");
    assert!(matches!(e, PathError::InvalidSpec { field: "position", .. }), "{e:?}");
    let e = PathSpec::Circle { center: [0.0; 3], radius_m: 2.0 * MAX_COORDINATE_M, speed_mps: 1.0, duration_s: 1.0 }
        .build(&opts)
        .expect_err("huge radius");
    assert!(matches!(e, PathError::InvalidSpec { field: "radius_m", .. }), "{e:?}");
    let e = PathSpec::Helix { center: [0.0; 3], radius_m: 1.0, speed_mps: 1.0, climb_mps: 1e6, duration_s: 1.0 }
        .build(&opts)
        .expect_err("climb");
    assert!(matches!(e, PathError::InvalidSpec { field: "climb_mps", .. }), "{e:?}");
}

#[test]
fn scenario_errors_name_the_file_and_the_field() {
    let e = scenario_err(r#"{"name": "x", "path": {"kind": "euroc", "sequence": "V1_02_medium"}, "path_options": {"smoothing_s": 20}}"#);
    assert_eq!(invalid_field(&e), "path_options.smoothing_s");
    assert!(e.to_string().starts_with("s.json: "), "{e}");
}

#[test]
fn relative_path_in_a_scenario_file_resolves_against_its_folder() {
    let dir = std::env::temp_dir().join(format!("quadgain-sim-rel-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).expect("temp dir");
    let traj: String = std::iter::once(CSV.to_string())
        .chain((0..50).map(|k| format!("{},{},0,1,1,0,0,0", f64::from(k) * 0.02, f64::from(k) * 0.01)))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("sub/track.csv"), traj).expect("write trajectory");
    let file = dir.join("sub/scenario.json");
    std::fs::write(&file, r#"{"name": "rel", "path": {"kind": "file", "path": "track.csv"}, "path_options": {"trim": false}}"#)
        .expect("write scenario");
    let s = Scenario::from_file(&file).expect("scenario loads");
    let PathSpec::File { path, .. } = &s.path else { panic!("file path") };
    assert_eq!(std::path::Path::new(path), dir.join("sub/track.csv"), "resolved against the scenario's folder");
    s.path.build(&s.path_options).expect("the trajectory is found whatever the cwd");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unbounded_and_oversized_files_hit_the_size_limit() {
    let start = Instant::now();
    let e = load_trajectory("/dev/zero".as_ref(), None).expect_err("unbounded");
    assert!(matches!(e, PathError::FileTooLarge { limit_bytes, .. } if limit_bytes == MAX_TRAJECTORY_FILE_BYTES), "{e:?}");
    assert!(e.to_string().starts_with("/dev/zero: larger than"), "{e}");
    assert!(start.elapsed().as_secs_f64() < 30.0, "bounded read");
    let e = Scenario::from_file("/dev/zero").expect_err("unbounded scenario");
    assert!(matches!(e, ScenarioError::TooLarge { .. }), "{e:?}");
}

#[test]
fn asl_decimal_seconds_and_huge_timestamps_are_named() {
    let text = format!("{ASL}\n1403636579.763555,0,0,0,1,0,0,0\n1403636579.768555,0,0,0,1,0,0,0\n");
    let e = parse_trajectory(&text, "sec.csv", None).expect_err("seconds in ASL");
    assert!(matches!(e, PathError::TimestampNotNanoseconds { line: 2, column: 1, .. }), "{e:?}");
    assert!(!e.to_string().contains("duplicate"), "{e}");
    let text = format!("{ASL}\n1e300,0,0,0,1,0,0,0\n2e300,0,0,0,1,0,0,0\n");
    let e = parse_trajectory(&text, "exp.csv", None).expect_err("1e300 in ASL");
    assert!(matches!(e, PathError::TimestampNotNanoseconds { line: 2, .. }), "{e:?}");
    // nanosecond overflow: more than i64 ns, named with its line
    let text = format!("{ASL}\n0,0,0,0,1,0,0,0\n99999999999999999999,0,0,0,1,0,0,0\n");
    let e = parse_trajectory(&text, "ovf.csv", None).expect_err("overflow");
    assert!(matches!(e, PathError::TimestampOutOfRange { line: 3, .. }), "{e:?}");
    assert!(e.to_string().starts_with("ovf.csv:3:1:"), "{e}");
    let text = format!("{CSV}\n0,0,0,0,1,0,0,0\n1e300,0,0,0,1,0,0,0\n");
    let e = parse_trajectory(&text, "big.csv", None).expect_err("1e300 s");
    assert!(matches!(e, PathError::TimestampOutOfRange { line: 3, .. }), "{e:?}");
    // an integer with a zero fraction is still integer nanoseconds
    let text = format!("{ASL}\n100.0,0,0,0,1,0,0,0\n5000100,0,0,0,1,0,0,0\n");
    parse_trajectory(&text, "zero_frac.csv", None).expect("integer ns with .0");
}

#[test]
fn explicit_format_mismatch_does_not_quote_the_rejected_header_as_expected() {
    let text = format!("{CSV}\n0,0,0,0,1,0,0,0\n");
    let e = parse_trajectory(&text, "q.csv", Some(TrajectoryFormat::Tum)).expect_err("CSV read as TUM");
    let PathError::HeaderMismatch { line: 1, format: TrajectoryFormat::Tum, .. } = &e else { panic!("{e:?}") };
    let msg = e.to_string();
    let expected_part = msg.split("starts with").nth(1).expect("says what TUM looks like");
    assert!(!expected_part.split(';').next().unwrap_or("").contains("t_s,x,y,z"), "{msg}");
    assert!(msg.contains("it looks like quadgain CSV"), "{msg}");
}

#[test]
fn absurd_coordinates_and_outlier_jumps_are_refused() {
    let text = format!("{CSV}\n0,0,0,0,1,0,0,0\n0.02,1e300,0,0,1,0,0,0\n");
    let e = parse_trajectory(&text, "far.csv", None).expect_err("1e300 m");
    assert!(matches!(&e, PathError::CoordinateOutOfRange { line: 3, column: 2, field, .. } if field == "x"), "{e:?}");
    assert!(e.to_string().contains("10000 m"), "names the limit: {e}");
    let mut lines = vec![CSV.to_string()];
    for k in 0..20 {
        let x = if k == 10 { 5000.0 } else { 0.01 * f64::from(k) };
        lines.push(format!("{},{x},0,1,1,0,0,0", f64::from(k) * 0.02));
    }
    let e = parse_trajectory(&lines.join("\n"), "outlier.csv", None).expect_err("single outlier");
    assert!(matches!(e, PathError::PositionJump { line: 12, previous_line: 11, .. }), "{e:?}");
    assert!(e.to_string().starts_with("outlier.csv:12:"), "{e}");
}
