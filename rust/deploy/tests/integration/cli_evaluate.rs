//! `quadgain evaluate`: the presets are exclusive, a bad Monte Carlo spec is refused by field
//! name before anything flies, and a tiny study writes the new Monte Carlo and sweep figures
//! to its tables and rows.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn quadgain() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadgain"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh temporary folder for one test.
fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadgain-cli-evaluate-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn evaluate(dir: &Path, spec: &str, extra: &[&str]) -> Output {
    let file = dir.join("spec.json");
    std::fs::write(&file, spec).expect("write spec");
    let out = dir.join("out");
    let mut args: Vec<String> = vec!["evaluate".into(), "--spec".into(), file.display().to_string(), "--out".into(), out.display().to_string()];
    args.extend(extra.iter().map(ToString::to_string));
    quadgain().args(&args).output().expect("quadgain runs")
}

#[test]
fn quick_and_full_are_exclusive() {
    let o = quadgain().args(["evaluate", "--quick", "--full", "--out", "/nonexistent/never"]).output().expect("runs");
    assert_eq!(o.status.code(), Some(2), "clap refuses: {}", stderr(&o));
    assert!(stderr(&o).contains("--full"), "{}", stderr(&o));
}

#[test]
fn bad_monte_carlo_specs_are_refused_by_field() {
    let dir = temp("refused");
    for (spec, parts) in [
        (r#"{"monte_carlo": {"scenario": "V1_02_medium", "scenarios": ["V1_01_easy"]}}"#, &["monte_carlo.scenarios", "monte_carlo.scenario"][..]),
        (r#"{"monte_carlo": {"duration_s": 0}}"#, &["monte_carlo.duration_s"][..]),
        (r#"{"monte_carlo": {"scenarios": ["nope"]}}"#, &["monte_carlo.scenarios[0]", "nope"][..]),
        (r#"{"monte_carlo": {"draws": 10}}"#, &["draws", "spec.json"][..]),
    ] {
        let o = evaluate(&dir, spec, &[]);
        assert_eq!(o.status.code(), Some(2), "{spec}: exit 2 expected; stderr: {}", stderr(&o));
        for p in parts {
            assert!(stderr(&o).contains(p), "{spec}: stderr should name `{p}`: {}", stderr(&o));
        }
        assert!(!dir.join("out").join("rows.json").exists(), "{spec}: nothing flown");
    }
}

#[test]
fn tiny_study_reports_regions_pairs_and_the_sweep_limit() {
    let dir = temp("tiny");
    let spec = r#"{"controllers": ["hybrid-fixed", "se3"], "euroc": {"seeds": 0},
        "sweep": {"scenario": "step", "intensities": [0, 2], "seeds": 2},
        "monte_carlo": {"scenarios": ["V1_01_easy", "V2_02_medium"], "flights": 4, "duration_s": 2.0},
        "urban_canyon": {"scenario": "urban_canyon", "seeds": 0}, "step": {"scenario": "step", "seeds": 0},
  "aqb": {"flights": 0}, "ramp": {"seeds": 0}}"#;
    let o = evaluate(&dir, spec, &["--threads", "2"]);
    assert!(o.status.success(), "evaluate failed: {}", stderr(&o));
    let out = dir.join("out");
    let rows: Vec<serde_json::Value> = serde_json::from_str(&std::fs::read_to_string(out.join("rows.json")).expect("rows.json")).expect("JSON");
    assert_eq!(rows.len(), 2 * (2 * 2 + 4));
    let mc: Vec<&serde_json::Value> = rows.iter().filter(|r| r["part"] == "monte_carlo").collect();
    assert_eq!(mc.len(), 8);
    for r in &mc {
        let d = r["draw"].as_u64().expect("draw");
        assert_eq!(r["scenario"], if d % 2 == 0 { "V1_01_easy" } else { "V2_02_medium" }, "draw {d}");
        let p = &r["perturbation"];
        let c = p["kf_scale"].as_f64().expect("kf") / p["inertia_scale"].as_f64().expect("inertia");
        assert!((r["torque_effectiveness"].as_f64().expect("torque_effectiveness") - c).abs() < 1e-12);
        assert!(r["thrust_effectiveness"].is_f64());
        assert_eq!(r["success"].as_bool(), Some(r["crash"].is_null()), "crash is named exactly when a flight fails");
    }
    let md = std::fs::read_to_string(out.join("monte_carlo.md")).expect("monte_carlo.md");
    for part in ["Failures by crash reason", "| controller | < 0.8 | 0.8-0.9 | 0.9-1.1 | 1.1-1.25 | >= 1.25 |", "Attitude oscillation of the successful flights", "| se3 | 4 |", "| controller | V1_01_easy | V2_02_medium |"] {
        assert!(md.contains(part), "monte_carlo.md should contain `{part}`:\n{md}");
    }
    let sweep = std::fs::read_to_string(out.join("sweep.md")).expect("sweep.md");
    assert!(sweep.contains("**Limit** = the largest x such that every sweep point up to and including x has at least 95 % success"), "{sweep}");
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    assert!(summary.contains("| controller | RMSE [m] | RMSE / mpc-pid | sweep limit, >= 95 % [x] | ramp to failure [x] | Monte Carlo success (Wilson 95 %) |"), "{summary}");
    let spec_flown: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("spec.json")).expect("spec.json")).expect("JSON");
    assert_eq!(spec_flown["monte_carlo"]["scenarios"], serde_json::json!(["V1_01_easy", "V2_02_medium"]));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compare_and_evaluate_declare_the_same_input_flags() {
    let flags = ["--controllers", "--scenario-file", "--path-file", "--intensity", "--perturbation", "--regulator", "--threads"];
    for cmd in ["compare", "evaluate"] {
        let o = quadgain().args([cmd, "--help"]).output().expect("quadgain runs");
        assert!(o.status.success(), "{}", stderr(&o));
        let help = String::from_utf8_lossy(&o.stdout);
        for flag in flags {
            assert!(help.contains(flag), "`{cmd} --help` lacks {flag}: {help}");
        }
    }
}
