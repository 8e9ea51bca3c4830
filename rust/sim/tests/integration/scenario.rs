//! Scenario tests: built-ins parse and build worlds; bad files give errors naming the field.

use quadgain_sim::path::PathSpec;
use quadgain_sim::{QuadParams, Scenario, ScenarioError, World};

fn minimal_data() -> &'static str {
    r#"{
  "name": "t",
  "path": {"kind": "hover", "position": [0.0, 0.0, 1.0], "duration_s": 5.0},
  "disturbance": {"preset": "ventilation", "intensity_scale": 0.5},
  "sensors": {"position_std_m": 0.01}
}"#
}

fn parse_error(text: &str) -> (String, String, String) {
    match Scenario::from_json_str(text, "bad.json") {
        Err(ScenarioError::Parse { source_name, field, message, .. }) => (source_name, field, message),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn every_builtin_parses_and_builds_a_world() {
    assert_eq!(Scenario::builtin_names().len(), 10, "ten built-in scenarios (urban_canyon_v1 and aqb_circle since issue 20)");
    for name in Scenario::builtin_names() {
        let s = Scenario::builtin(name).unwrap_or_else(|e| panic!("builtin {name}: {e}"));
        assert_eq!(s.name, *name, "scenario name matches its key");
        let cfg = s.world_config().unwrap_or_else(|e| panic!("{name} world config: {e}"));
        let mut world = World::new(s.params(&QuadParams::default()), cfg, s.seed).unwrap_or_else(|e| panic!("{name} world: {e}"));
        let h = world.params().hover_rotor_speed();
        for _ in 0..100 {
            world.step(&quadgain_sim::nalgebra::Vector4::repeat(h));
        }
        assert!(world.true_state().is_finite(), "{name}: finite state after 100 steps");
        let text = s.to_json_string().expect("serialise");
        assert_eq!(Scenario::from_json_str(&text, name).expect("round trip"), s, "{name} JSON round trip");
    }
    for seq in ["MH_01_easy", "V1_01_easy", "V1_02_medium", "V2_02_medium", "V2_03_difficult"] {
        let s = Scenario::builtin(seq).expect("euroc builtin");
        assert_eq!(s.path, PathSpec::Euroc { sequence: seq.to_owned() }, "{seq} flies its own sequence");
        assert!(!s.disturbance_config().expect("config").components.is_empty(), "{seq} is disturbed");
    }
    let canyon = Scenario::builtin("urban_canyon").expect("canyon");
    assert!(canyon.geofence.is_some(), "urban canyon has a geofence");
}

#[test]
fn preset_plus_overrides_resolve() {
    let s = Scenario::from_json_str(minimal_data(), "min.json").expect("minimal scenario");
    let cfg = s.disturbance_config().expect("resolve");
    assert_eq!(cfg.scale, 0.5, "intensity scale applied");
    assert_eq!(cfg.components.len(), 3, "ventilation preset components");
    assert_eq!(s.seed, 0, "default seed");
    let with_extra = minimal_data().replace(
        r#""intensity_scale": 0.5"#,
        r#""intensity_scale": 0.5, "components": [{"constant": {"velocity_mps": [1.0, 0.0, 0.0]}}]"#,
    );
    let s = Scenario::from_json_str(&with_extra, "extra.json").expect("extra component");
    assert_eq!(s.disturbance_config().expect("resolve").components.len(), 4, "extra component appended");
}

#[test]
fn unknown_field_names_file_and_field() {
    let text = minimal_data().replace(r#""name": "t","#, r#""name": "t", "colour": "red","#);
    let (src, field, msg) = parse_error(&text);
    assert_eq!(src, "bad.json", "source named");
    assert!(msg.contains("colour"), "message names the unknown field: {msg}");
    assert_eq!(field, "colour", "field path");

    let text = minimal_data().replace(r#""position_std_m": 0.01"#, r#""position_std_m": 0.01, "gps": 1"#);
    let (_, field, msg) = parse_error(&text);
    assert!(msg.contains("gps"), "message names the nested unknown field: {msg}");
    assert_eq!(field, "sensors.gps", "nested field path");
}

#[test]
fn wrong_type_names_the_field() {
    let text = minimal_data().replace(r#""position_std_m": 0.01"#, r#""position_std_m": "small""#);
    let (_, field, msg) = parse_error(&text);
    assert_eq!(field, "sensors.position_std_m", "field of the type error ({msg})");
    let err = Scenario::from_json_str(&text, "bad.json").expect_err("type error").to_string();
    assert!(err.contains("bad.json") && err.contains("sensors.position_std_m"), "display names file and field: {err}");

    let text = minimal_data().replace(
        r#""intensity_scale": 0.5"#,
        r#""components": [{"constant": {"velocity_mps": [1, 0, 0]}}, {"dryden": {"sigma_mps": "x", "length_scale_m": [1, 1, 1], "airspeed_mps": 1}}]"#,
    );
    let (_, field, msg) = parse_error(&text);
    assert_eq!(field, "disturbance.components[1].dryden.sigma_mps", "deep field path ({msg})");

    let text = minimal_data().replace(r#""duration_s": 5.0"#, r#""duration_s": "long""#);
    let (_, field, msg) = parse_error(&text);
    assert!(field.starts_with("path"), "error inside the path names `path`: {field} ({msg})");

    let (_, field, msg) = parse_error(r#"{"name": "t"}"#);
    assert!(msg.contains("missing field `path`"), "missing field named: {msg} at {field}");
}

#[test]
fn invalid_values_name_the_field() {
    let text = minimal_data().replace(r#""position_std_m": 0.01"#, r#""position_std_m": -0.01"#);
    let err = Scenario::from_json_str(&text, "neg.json").expect_err("negative noise").to_string();
    assert!(err.contains("neg.json") && err.contains("sensors.position_std_m"), "names file and field: {err}");

    let text = minimal_data().replace(r#""preset": "ventilation""#, r#""preset": "hurricane""#);
    let err = Scenario::from_json_str(&text, "p.json").expect_err("unknown preset").to_string();
    assert!(err.contains("hurricane") && err.contains("door_drafts"), "lists presets: {err}");

    let text = minimal_data().replace(r#""name": "t","#, r#""name": "t", "geofence": {"min": [0, 0, 0], "max": [1, -1, 1]},"#);
    let err = Scenario::from_json_str(&text, "g.json").expect_err("bad geofence").to_string();
    assert!(err.contains("geofence.max[1]"), "names the geofence corner: {err}");

    let text = minimal_data().replace(r#""name": "t","#, r#""name": "t", "perturbation": {"mass_scale": -1},"#);
    let err = Scenario::from_json_str(&text, "m.json").expect_err("negative mass scale").to_string();
    assert!(err.contains("perturbation.mass_scale"), "names the field: {err}");
}

#[test]
fn unknown_builtin_lists_valid_names() {
    let err = Scenario::builtin("V9_99_impossible").expect_err("unknown").to_string();
    for name in Scenario::builtin_names() {
        assert!(err.contains(name), "`{err}` lists `{name}`");
    }
}

#[test]
fn files_are_read_and_errors_name_them() {
    let dir = std::env::temp_dir().join(format!("quadgain-scenario-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let good = dir.join("good.json");
    std::fs::write(&good, minimal_data()).expect("write");
    assert_eq!(Scenario::from_file(&good).expect("good file").name, "t", "file parsed");
    let bad = dir.join("typo.json");
    std::fs::write(&bad, minimal_data().replace("\"sensors\"", "\"sensor\"")).expect("write");
    let err = Scenario::from_file(&bad).expect_err("typo").to_string();
    assert!(err.contains("typo.json") && err.contains("sensor"), "names file and field: {err}");
    let missing = dir.join("missing.json");
    let err = Scenario::from_file(&missing).expect_err("missing");
    assert!(matches!(err, ScenarioError::Io { .. }) && err.to_string().contains("missing.json"), "io error: {err}");
    std::fs::remove_dir_all(&dir).expect("cleanup");
}

#[test]
fn garbage_does_not_panic() {
    for text in ["", "{", "[]", "null", "{\"name\": 1}", "\u{0}", "{\"path\": {\"kind\": \"warp\"}}"] {
        assert!(Scenario::from_json_str(text, "g.json").is_err(), "garbage {text:?} rejected");
    }
}
