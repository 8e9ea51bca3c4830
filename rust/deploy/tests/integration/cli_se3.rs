//! The `quadgain` binary accepts the geometric SE(3) baseline (`se3`) wherever it takes a
//! controller, and a partial tune (`--controllers se3`) keeps the gains file's other entries.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadgain")).args(args).current_dir(std::env::temp_dir()).output().expect("quadgain runs")
}

fn ok_json(o: &Output) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadgain-se3-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn fly_step_and_compare_accept_se3() {
    let row = ok_json(&run(&["fly", "--scenario", "hover", "--controller", "se3", "--duration", "3", "--json"]));
    assert_eq!(row["controller"], "se3");
    assert_eq!(row["success"], true);
    assert_eq!(row["regulator"], "zero", "se3 adapts nothing");
    assert!(row["mpc_counters"].is_null(), "se3 flies no MPC");
    let step = ok_json(&run(&["step", "--controller", "se3", "--json"]));
    assert_eq!(step["controller"], "se3");
    assert_eq!(step["success"], true);
    assert!(step["rise_time_s"].as_f64().is_some_and(|t| t > 0.0), "{step}");
    let rows = ok_json(&run(&["compare", "--scenarios", "hover", "--controllers", "se3,cascade-pid", "--seeds", "1", "--json"]));
    let names: Vec<&str> = rows.as_array().unwrap().iter().map(|r| r["controller"].as_str().unwrap()).collect();
    assert_eq!(names, ["se3", "cascade-pid"]);
}

#[test]
fn all_includes_se3() {
    let rows = ok_json(&run(&["compare", "--scenarios", "hover", "--controllers", "all", "--seeds", "1", "--json"]));
    assert!(rows.as_array().unwrap().iter().any(|r| r["controller"] == "se3"), "{rows}");
}

fn tune(out: &Path, controllers: &str, iterations: &str) -> Output {
    let out = out.to_str().unwrap();
    run(&["tune", "--controllers", controllers, "--iterations", iterations, "--population", "2", "--elite", "1", "--out", out])
}

#[test]
fn a_partial_tune_keeps_the_other_entries_and_refuses_another_budget() {
    let dir = temp("tune");
    let file = dir.join("gains.json");
    let o = tune(&file, "cascade-pid", "1");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let before: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let o = tune(&file, "se3", "1");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let after: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(after["controllers"]["cascade-pid"], before["controllers"]["cascade-pid"]);
    assert_eq!(after["report"]["controllers"]["cascade-pid"], before["report"]["controllers"]["cascade-pid"]);
    assert_eq!(after["command"], before["command"], "the command that wrote the rest stays");
    assert!(after["controllers"]["se3"]["se3"]["kr_rp"].as_f64().is_some(), "{after}");
    assert!(after["controllers"]["se3"].get("pid").is_none(), "se3 has no PID gains");
    assert!(after["report"]["controllers"]["se3"]["command"].as_str().unwrap().contains("--controllers se3"));
    // another budget would make the file's entries incomparable: refused, file untouched
    let text = std::fs::read_to_string(&file).unwrap();
    let o = tune(&file, "se3", "2");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("gains.json") && err.contains("same budget"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), text);
    let _ = std::fs::remove_dir_all(&dir);
}
