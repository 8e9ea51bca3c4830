//! The `quadgain` binary refuses bad input by name (issue 11): exit status 2 with a message
//! naming the file, field, line or flag; outputs are checked before flying and written
//! atomically; a closed stdout pipe is not an error.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{assert_refused, quadgain, run_in, stderr, temp};

fn run(args: &[&str]) -> Output {
    run_in(&std::env::temp_dir(), args)
}

/// A 4 s straight line at 0.1 m/s, 50 Hz, in quadgain CSV.
fn line_csv(dir: &Path, name: &str) -> PathBuf {
    let mut text = String::from("t_s,x,y,z,qw,qx,qy,qz\n");
    for k in 0..=200 {
        let t = f64::from(k) * 0.02;
        let _ = writeln!(text, "{t:.2},{:.4},0,1,1,0,0,0", 0.1 * t);
    }
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write path file");
    p
}

fn json_of(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "run failed: {}", stderr(o));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

#[test]
fn huge_durations_are_refused_at_once() {
    let dir = temp("dur");
    std::fs::write(dir.join("long.json"), r#"{"name": "x", "path": {"kind": "euroc", "sequence": "V1_02_medium"}, "duration_s": 1e9}"#)
        .expect("write");
    std::fs::write(dir.join("hover.json"), r#"{"name": "x", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 1e9}}"#)
        .expect("write");
    let start = Instant::now();
    assert_refused(&run_in(&dir, &["fly", "--scenario-file", "long.json"]), &["long.json", "`duration_s`", "3600"]);
    assert_refused(&run_in(&dir, &["fly", "--scenario-file", "hover.json"]), &["hover.json", "`path.duration_s`", "MAX_DURATION_S"]);
    assert_refused(&run(&["fly", "--scenario", "hover", "--duration", "1e9"]), &["--duration", "3600"]);
    assert!(start.elapsed() < Duration::from_secs(20), "refused before flying: {:?}", start.elapsed());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn path_info_of_an_unbounded_file_hits_the_size_limit() {
    let start = Instant::now();
    assert_refused(&run(&["path", "info", "--file", "/dev/zero"]), &["/dev/zero", "67108864-byte limit"]);
    assert!(start.elapsed() < Duration::from_secs(30), "bounded read");
}

#[test]
fn path_info_with_the_wrong_format_does_not_quote_the_header_as_expected() {
    let dir = temp("fmt");
    let file = line_csv(&dir, "line.csv");
    let o = run(&["path", "info", "--format", "tum", "--file", file.to_str().expect("utf-8")]);
    assert_refused(&o, &["line.csv:1:", "not a TUM header", "it looks like quadgain CSV"]);
    assert!(!stderr(&o).contains("expected `t_s,x,y,z"), "{}", stderr(&o));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_user_path_is_flown_to_its_end_and_named() {
    let dir = temp("userpath");
    line_csv(&dir, "line.csv");
    // the scenario's duration_s (2 s) is for its own path, not the user's 4 s line
    std::fs::write(dir.join("short.json"), r#"{"name": "short", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 10}, "duration_s": 2}"#)
        .expect("write");
    let base = ["fly", "--scenario-file", "short.json", "--path-file", "line.csv", "--controller", "cascade-pid", "--json"];
    let row = json_of(&run_in(&dir, &base));
    assert!((row["flown_s"].as_f64().expect("flown_s") - 4.0).abs() < 0.06, "whole path flown: {row}");
    assert_eq!(row["path_file"], "line.csv", "the row names the path file");
    let mut explicit = base.to_vec();
    explicit.extend(["--duration", "3"]);
    let row = json_of(&run_in(&dir, &explicit));
    assert!((row["flown_s"].as_f64().expect("flown_s") - 3.0).abs() < 0.06, "explicit duration: {row}");
    let row = json_of(&run_in(&dir, &["fly", "--scenario", "hover", "--controller", "cascade-pid", "--duration", "0.5", "--json"]));
    assert!(row["path_file"].is_null(), "no path file: {row}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_relative_path_in_a_scenario_file_is_found_from_any_cwd() {
    let dir = temp("relpath");
    std::fs::create_dir_all(dir.join("sc")).expect("sub");
    line_csv(&dir.join("sc"), "line.csv");
    std::fs::write(dir.join("sc/s.json"), r#"{"name": "rel", "path": {"kind": "file", "path": "line.csv"}, "path_options": {"trim": false}}"#)
        .expect("write");
    let row = json_of(&run_in(&dir, &["fly", "--scenario-file", "sc/s.json", "--controller", "cascade-pid", "--json"]));
    assert_eq!(row["path_file"], "sc/line.csv", "resolved against the scenario's folder: {row}");
    std::fs::write(dir.join("sc/bad.json"), r#"{"name": "b", "path": {"kind": "file", "path": "line.csv"}, "path_options": {"smoothing_s": 99}}"#)
        .expect("write");
    assert_refused(&run_in(&dir, &["fly", "--scenario-file", "sc/bad.json"]), &["sc/bad.json", "`path_options.smoothing_s`"]);
    std::fs::remove_dir_all(dir).ok();
}

fn regulator_fixture(dir: &Path) {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../nn/tests/fixtures");
    for f in ["model.json", "model.safetensors"] {
        std::fs::copy(fixtures.join(f), dir.join(f)).expect("copy fixture");
    }
}

#[test]
fn regulator_folder_is_accepted_and_its_errors_name_the_file() {
    let dir = temp("reg");
    regulator_fixture(&dir);
    let d = dir.to_str().expect("utf-8");
    let row = json_of(&run(&["fly", "--scenario", "hover", "--controller", "hybrid", "--regulator", d, "--duration", "0.5", "--json"]));
    // rows name the export they flew (the shipped regulator's rows say `shipped`)
    assert!(row["regulator"].as_str().is_some_and(|r| r.ends_with("model.json")), "{row}");
    let weights = dir.join("model.safetensors");
    let mut bytes = std::fs::read(&weights).expect("read");
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&weights, bytes).expect("write");
    let o = run(&["fly", "--scenario", "hover", "--controller", "hybrid", "--regulator", d, "--duration", "0.5"]);
    assert_refused(&o, &["model.safetensors", "sha256"]);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bench_nn_flies_the_shipped_regulator_without_a_flag() {
    let o = run(&["bench", "nn", "--iterations", "20", "--scenario", "hover"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("bench nn prints JSON");
    assert_eq!(v["regulator"], "shipped", "{v}");
    assert_eq!(v["iterations"], 20, "{v}");
    assert!(v["rust_p50_us"].as_f64().is_some_and(|t| t > 0.0), "{v}");
    assert!(v["control_steps"].as_u64().is_some_and(|n| n > 0), "{v}");
}

#[test]
fn bench_and_compare_refuse_meaningless_counts() {
    assert_refused(&run(&["bench", "loop", "--controllers", "hybrid,nope"]), &["nope"]);
    assert_refused(&run(&["bench", "loop", "--repeats", "0"]), &["--repeats"]);
    assert_refused(&run(&["bench", "nn", "--regulator", "x", "--iterations", "0"]), &["--iterations"]);
    assert_refused(&run(&["compare", "--seeds", "0"]), &["--seeds"]);
    assert_refused(&run(&["compare", "--threads", "0"]), &["--threads"]);
    assert_refused(&run(&["evaluate", "--threads", "0"]), &["--threads"]);
    assert_refused(&run(&["evaluate", "--intensity", "101"]), &["--intensity"]);
    assert_refused(&run(&["compare", "--seeds", "18446744073709551615"]), &["--seeds"]);
}

#[test]
fn scenario_and_scenario_file_conflict() {
    let o = run(&["fly", "--scenario", "hover", "--scenario-file", "x.json"]);
    assert_refused(&o, &["--scenario", "--scenario-file", "cannot be used with"]);
}

#[test]
fn a_closed_stdout_pipe_exits_zero_quietly() {
    let mut child = quadgain()
        .args(["fly", "--scenario", "hover", "--controller", "cascade-pid", "--duration", "0.5", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // close the read end before anything is written: every write then fails with EPIPE
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(0), "broken pipe: stderr {}", stderr(&o));
    assert!(o.stderr.is_empty(), "quiet: {}", stderr(&o));
}

#[test]
fn outputs_are_checked_before_flying_and_never_overwrite_inputs() {
    let dir = temp("out");
    let victim = line_csv(&dir, "victim.csv");
    let before = std::fs::read(&victim).expect("read");
    let o = run_in(&dir, &["fly", "--path-file", "victim.csv", "--log", "victim.csv"]);
    assert_refused(&o, &["refusing to write victim.csv", "input"]);
    assert_eq!(std::fs::read(&victim).expect("read"), before, "the input is untouched");
    // through another name of the same file
    let o = run_in(&dir, &["fly", "--path-file", "victim.csv", "--log", "./victim.csv"]);
    assert_refused(&o, &["refusing to write"]);
    // a missing folder fails at once, before the (long, in a debug build) V1_02 flight
    let start = Instant::now();
    assert_refused(&run_in(&dir, &["fly", "--scenario", "V1_02_medium", "--log", "missing/log.csv"]), &["missing", "does not exist"]);
    assert_refused(&run_in(&dir, &["tune", "--out", "missing/gains.json"]), &["missing", "does not exist"]);
    assert_refused(&run_in(&dir, &["tune", "--out", "."]), &["is a folder"]);
    assert!(start.elapsed() < Duration::from_secs(10), "before any work: {:?}", start.elapsed());
    // a good log is complete, and no temporary file is left beside it
    let o = run_in(&dir, &["fly", "--scenario", "hover", "--controller", "cascade-pid", "--duration", "0.5", "--log", "log.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = std::fs::read_to_string(dir.join("log.csv")).expect("log written");
    assert!(log.lines().count() > 5 && log.starts_with("t,p_x,p_y,p_z,"), "{}", &log[..log.len().min(200)]);
    let mut names: Vec<String> =
        std::fs::read_dir(&dir).expect("list").map(|e| e.expect("entry").file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["log.csv", "victim.csv"], "no temporary files left");
    std::fs::remove_dir_all(dir).ok();
}
