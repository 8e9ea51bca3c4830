//! Property-based checks of the trajectory loaders (quadgain CSV, `EuRoC` ASL, TUM) and the
//! scenario JSON parser (issue 11): for any generated input the result is a typed error or a
//! finite result inside the documented limits of `quadgain_sim::limits`; never a panic. The
//! inputs are small, so every case is quick; case counts keep the file at a few seconds in
//! the CI's dev profile.
use proptest::prelude::*;
use quadgain_sim::limits::{MAX_COORDINATE_M, MAX_DURATION_S, MAX_RECORDING_S};
use quadgain_sim::path::{parse_trajectory, Path, PathOptions, RawTrajectory, TrajectoryFormat};
use quadgain_sim::Scenario;
use serde_json::Value;

const HEADERS: [&str; 5] = [
    "t_s,x,y,z,qw,qx,qy,qz",
    "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []",
    "# timestamp tx ty tz qx qy qz qw",
    "# a comment",
    "",
];

/// Field texts: ordinary numbers, and the ones that broke loaders before.
fn field() -> impl Strategy<Value = String> {
    prop_oneof![
        (-50.0..50.0f64).prop_map(|x| format!("{x}")),
        (0u64..2_000_000_000_000).prop_map(|n| n.to_string()),
        Just("1e300".to_string()),
        Just("-1e300".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("99999999999999999999999".to_string()),
        Just("1403636579.763555".to_string()),
        Just("0".to_string()),
        Just("1".to_string()),
        Just(String::new()),
        "[ -~]{0,6}",
    ]
}

/// Text shaped like a trajectory file: a header, then lines of fields.
fn trajectory_text() -> impl Strategy<Value = String> {
    (
        prop::sample::select(HEADERS.to_vec()),
        prop::collection::vec((prop::collection::vec(field(), 0..10), any::<bool>()), 0..12),
    )
        .prop_map(|(header, lines)| {
            let mut text = format!("{header}\n");
            for (fields, comma) in lines {
                text.push_str(&fields.join(if comma { "," } else { " " }));
                text.push('\n');
            }
            text
        })
}

/// One sample of a well-formed file: time step (1-50 ms), position step, attitude.
fn sample_step() -> impl Strategy<Value = (u64, [f64; 3], [f64; 4])> {
    (1_000_000u64..50_000_000, prop::array::uniform3(-0.02..0.02f64), prop::array::uniform4(-1.0..1.0f64))
}

/// A well-formed file of one layout, with possibly one field replaced by a [`field`] text.
/// Returns the text, the layout and whether it was corrupted.
fn plausible_file() -> impl Strategy<Value = (String, TrajectoryFormat, bool)> {
    (
        0usize..3,
        prop::collection::vec(sample_step(), 1..40),
        prop::option::of((any::<prop::sample::Index>(), 0usize..8, field())),
    )
        .prop_map(|(layout, steps, corruption)| {
            let format = [TrajectoryFormat::QuadgainCsv, TrajectoryFormat::EurocAsl, TrajectoryFormat::Tum][layout];
            let mut t_ns: u64 = 1_403_715_532_407_143_168;
            let mut p = [1.0, 2.0, 1.5];
            let mut rows: Vec<Vec<String>> = Vec::new();
            for (dt, dp, q) in steps {
                t_ns += dt;
                for k in 0..3 {
                    p[k] += dp[k];
                }
                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-3);
                let q = if n < 0.1 { [1.0, 0.0, 0.0, 0.0] } else { q.map(|x| x / n) };
                let t = match format {
                    TrajectoryFormat::EurocAsl => t_ns.to_string(),
                    _ => format!("{}.{:09}", t_ns / 1_000_000_000, t_ns % 1_000_000_000),
                };
                let mut row = vec![t];
                row.extend(p.iter().map(|x| format!("{x:.6}")));
                let quat = match format {
                    TrajectoryFormat::Tum => [q[1], q[2], q[3], q[0]],
                    _ => q,
                };
                row.extend(quat.iter().map(|x| format!("{x:.6}")));
                rows.push(row);
            }
            let corrupted = corruption.is_some();
            if let Some((line, col, text)) = corruption {
                let i = line.index(rows.len());
                rows[i][col] = text;
            }
            let (header, sep) = match format {
                TrajectoryFormat::QuadgainCsv => (HEADERS[0], ","),
                TrajectoryFormat::EurocAsl => (HEADERS[1], ","),
                TrajectoryFormat::Tum => (HEADERS[2], " "),
            };
            let body: Vec<String> = rows.iter().map(|r| r.join(sep)).collect();
            (format!("{header}\n{}\n", body.join("\n")), format, corrupted)
        })
}

fn format_choice() -> impl Strategy<Value = Option<TrajectoryFormat>> {
    prop::sample::select(vec![None, Some(TrajectoryFormat::QuadgainCsv), Some(TrajectoryFormat::EurocAsl), Some(TrajectoryFormat::Tum)])
}

/// The documented guarantees of a parsed trajectory.
fn check_raw(raw: &RawTrajectory) -> Result<(), TestCaseError> {
    prop_assert!(!raw.is_empty());
    prop_assert_eq!(raw.t.len(), raw.p.len());
    prop_assert_eq!(raw.t.len(), raw.q.len());
    prop_assert_eq!(raw.t[0], 0.0);
    prop_assert!(raw.t.windows(2).all(|w| w[1] > w[0]), "strictly increasing times");
    prop_assert!(raw.duration() <= MAX_RECORDING_S);
    for p in &raw.p {
        prop_assert!(p.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORDINATE_M));
    }
    for q in &raw.q {
        prop_assert!((q.norm() - 1.0).abs() < 1e-9);
    }
    Ok(())
}

/// Build a path from a parsed trajectory (spans up to 600 s, to keep the cases quick; longer
/// ones are bounded by `MAX_KNOTS`, tested in `limits.rs`).
fn check_build(raw: &RawTrajectory) -> Result<(), TestCaseError> {
    if raw.duration() > 600.0 {
        return Ok(());
    }
    for trim in [true, false] {
        let opts = PathOptions { trim, ..PathOptions::default() };
        if let Ok(path) = Path::from_trajectory(raw, &opts, "gen") {
            let info = path.info();
            prop_assert!(info.duration_s.is_finite() && info.duration_s <= MAX_DURATION_S);
            prop_assert!(info.path_length_m.is_finite() && info.max_speed_mps.is_finite());
            let r = path.sample(0.5 * info.duration_s);
            prop_assert!(r.p.iter().chain(r.v.iter()).chain(r.a.iter()).all(|x| x.is_finite()));
        }
    }
    Ok(())
}

/// Every leaf of a JSON value, as JSON pointers.
fn leaves(v: &Value, at: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| leaves(x, &format!("{at}/{k}"), out)),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| leaves(x, &format!("{at}/{i}"), out)),
        _ => out.push(at.to_string()),
    }
}

fn json_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        (-1e3..1e3f64).prop_map(Value::from),
        Just(Value::from(1e300)),
        Just(Value::from(-1.0)),
        Just(Value::from(0)),
        Just(Value::from(1e9)),
        Just(Value::from(u64::MAX)),
        "[a-z_]{0,8}".prop_map(Value::from),
        Just(serde_json::json!([1e300, 0, 0])),
        Just(serde_json::json!({"kind": "hover", "position": [0, 0, 1], "duration_s": 1e9})),
        Just(serde_json::json!({"kind": "file", "path": "/dev/zero"})),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn generated_trajectory_text_parses_to_a_checked_result_or_an_error(
        text in trajectory_text(),
        format in format_choice(),
    ) {
        if let Ok(raw) = parse_trajectory(&text, "gen.txt", format) {
            check_raw(&raw)?;
            check_build(&raw)?;
        }
    }

    /// Well-formed files always parse (detected or given); one corrupted field gives a typed
    /// error or a checked result.
    #[test]
    fn plausible_files_parse_and_corrupted_ones_are_checked((text, format, corrupted) in plausible_file(), given in any::<bool>()) {
        let result = parse_trajectory(&text, "plausible.txt", given.then_some(format));
        match result {
            Ok(raw) => {
                check_raw(&raw)?;
                check_build(&raw)?;
            }
            Err(e) => prop_assert!(corrupted, "a well-formed {} file was refused: {}\n{}", format, e, text),
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_loader(bytes in prop::collection::vec(any::<u8>(), 0..300), format in format_choice()) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(raw) = parse_trajectory(&text, "bytes.bin", format) {
            check_raw(&raw)?;
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// A built-in scenario with one leaf replaced: a typed error, or a valid scenario whose
    /// synthetic path builds within the limits.
    #[test]
    fn mutated_scenarios_are_valid_or_refused(
        which in 0..Scenario::builtin_names().len(),
        pick in any::<prop::sample::Index>(),
        replacement in json_value(),
    ) {
        let name = Scenario::builtin_names()[which];
        let s = Scenario::builtin(name).expect("built-in");
        let mut v = serde_json::to_value(&s).expect("serialises");
        let mut ptrs = Vec::new();
        leaves(&v, "", &mut ptrs);
        let ptr = pick.get(&ptrs);
        if let Some(slot) = v.pointer_mut(ptr) {
            *slot = replacement;
        }
        if let Ok(s) = Scenario::from_json_str(&v.to_string(), "mutated.json") {
            prop_assert!(s.validate().is_ok());
            prop_assert!(s.duration_s.map_or(true, |d| d > 0.0 && d <= MAX_DURATION_S));
            let synthetic = !matches!(s.path, quadgain_sim::path::PathSpec::Euroc { .. } | quadgain_sim::path::PathSpec::File { .. });
            if synthetic {
                let path = s.path.build(&s.path_options).expect("a validated synthetic path builds");
                prop_assert!(path.duration() > 0.0 && path.duration() <= MAX_DURATION_S);
            }
        }
    }

    #[test]
    fn arbitrary_text_never_panics_the_scenario_parser(text in "[ -~\\n]{0,200}") {
        let _ = Scenario::from_json_str(&text, "text.json");
    }
}
