//! Nothing is lost (issue 21): no output replaces an input (by path, symbolic or hard link),
//! every write is atomic (a full disk or Ctrl-C leaves the old file and no temporary file),
//! `evaluate --out` is locked and holds one consistent set, nothing that is not a regular file
//! is replaced, and every size-bearing input is bounded. One test per class; each fails on the
//! code before the fix.
#![cfg(unix)]
use std::fmt::Write as _;
use std::io::Read as _;
use std::os::unix::fs::MetadataExt as _;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

use crate::common::{assert_refused, quadgain, run_in, stderr, temp};

fn regulator_fixture(dir: &Path) {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../nn/tests/fixtures");
    for f in ["model.json", "model.safetensors"] {
        std::fs::copy(fixtures.join(f), dir.join(f)).expect("copy fixture");
    }
}

/// Names in `dir` that look like temporary files of an atomic write.
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

/// The smallest study: one cascade-PID step flight.
const STEP_SPEC: &str = r#"{"controllers": ["cascade-pid"], "euroc": {"seeds": 0}, "sweep": {"seeds": 0},
  "monte_carlo": {"flights": 0}, "urban_canyon": {"scenario": "urban_canyon", "seeds": 0},
  "step": {"scenario": "step", "seeds": 1},
  "aqb": {"flights": 0}, "ramp": {"seeds": 0}}"#;

#[test]
fn an_output_never_replaces_a_file_the_command_reads() {
    let dir = temp("inputs");
    regulator_fixture(&dir);
    std::fs::hard_link(dir.join("model.json"), dir.join("hard.json")).expect("hard link");
    std::os::unix::fs::symlink(dir.join("model.safetensors"), dir.join("soft.bin")).expect("symlink");
    let manifest = std::fs::read(dir.join("model.json")).expect("read");
    let weights = std::fs::read(dir.join("model.safetensors")).expect("read");
    // every pairing of the regulator's names (folder, manifest, weights, stem) with each of its files
    for regulator in [".", "model.json", "model.safetensors", "model"] {
        for log in ["model.json", "model.safetensors", "hard.json", "soft.bin", "./model.json"] {
            let o = run_in(&dir, &["fly", "--scenario", "hover", "--controller", "hybrid", "--duration", "0.2", "--regulator", regulator, "--log", log]);
            assert_refused(&o, &["refusing to write", "it is the input"]);
        }
    }
    assert_eq!(std::fs::read(dir.join("model.json")).expect("read"), manifest, "manifest untouched");
    assert_eq!(std::fs::read(dir.join("model.safetensors")).expect("read"), weights, "weights untouched");
    // evaluate: the spec, and a scenario file the spec names, are inputs of the output folder
    let d = dir.join("study");
    std::fs::create_dir_all(&d).expect("mkdir");
    std::fs::write(d.join("spec.json"), STEP_SPEC).expect("write spec");
    let o = run_in(&dir, &["evaluate", "--spec", "study/spec.json", "--out", "study"]);
    assert_refused(&o, &["refusing to write", "spec.json", "it is the input"]);
    assert_eq!(std::fs::read_to_string(d.join("spec.json")).expect("read"), STEP_SPEC, "the user's spec is untouched");
    std::fs::write(d.join("rows.json"), r#"{"name": "x", "path": {"kind": "hover", "position": [0, 0, 1], "duration_s": 1}}"#)
        .expect("write scenario");
    std::fs::write(
        dir.join("spec2.json"),
        r#"{"controllers": ["cascade-pid"], "euroc": {"scenarios": ["study/rows.json"], "seeds": 1}, "sweep": {"seeds": 0},
  "monte_carlo": {"flights": 0}, "urban_canyon": {"scenario": "urban_canyon", "seeds": 0},
  "step": {"scenario": "step", "seeds": 0},
  "aqb": {"flights": 0}, "ramp": {"seeds": 0}}"#,
    )
    .expect("write spec");
    let o = run_in(&dir, &["evaluate", "--spec", "spec2.json", "--out", "study"]);
    assert_refused(&o, &["refusing to write", "rows.json"]);
    std::fs::remove_dir_all(dir).ok();
}

/// Run `quadgain args` in `cwd` under a 1 KiB file-size limit with SIGXFSZ ignored, so a
/// write past it fails with EFBIG as on a full disk.
fn run_with_small_disk(cwd: &Path, args: &[&str]) -> Output {
    let bin = env!("CARGO_BIN_EXE_quadgain");
    let mut script = format!("trap '' XFSZ; ulimit -f 1; exec '{bin}'");
    for a in args {
        let _ = write!(script, " '{a}'");
    }
    Command::new("bash").arg("-c").arg(script).current_dir(cwd).output().expect("bash runs")
}

#[test]
fn a_failed_write_leaves_the_previous_output_whole() {
    let dir = temp("fulldisk");
    // four step flights: rows.json is several KiB
    std::fs::write(dir.join("spec.json"), STEP_SPEC.replace(r#""step": {"scenario": "step", "seeds": 1}"#, r#""step": {"scenario": "step", "seeds": 4}"#)).expect("write spec");
    let o = run_in(&dir, &["evaluate", "--spec", "spec.json", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = std::fs::read(dir.join("out/rows.json")).expect("rows written");
    assert!(rows.len() > 1024, "the rows are larger than the limit of this test ({} bytes)", rows.len());
    let o = run_with_small_disk(&dir, &["evaluate", "--spec", "spec.json", "--out", "out"]);
    assert_refused(&o, &["rows.json"]);
    assert_eq!(std::fs::read(dir.join("out/rows.json")).expect("rows still there"), rows, "the good rows.json is whole");
    assert!(temporaries(&dir.join("out")).is_empty(), "no temporary file left: {:?}", temporaries(&dir.join("out")));
    // the run did not finish: no spec claims the folder's set
    assert!(!dir.join("out/spec.json").exists(), "spec.json marks only a complete set");
    std::fs::remove_dir_all(dir).ok();
}

/// Waits (polling, at most about two minutes) until `ready()`; false if it never was.
fn wait_for(mut ready: impl FnMut() -> bool) -> bool {
    for _ in 0..1200 {
        if ready() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    false
}

fn interrupt(child: &Child) {
    let st = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill runs");
    assert!(st.success(), "kill -INT");
}

#[test]
fn ctrl_c_leaves_no_temporary_file_and_the_old_output() {
    let dir = temp("sigint");
    std::fs::write(dir.join("log.csv"), "old log\n").expect("write");
    // a long flight (V1_02, about a minute of simulated time in a test build)
    let mut child = quadgain()
        .args(["fly", "--scenario", "V1_02_medium", "--controller", "mpc-pid", "--log", "log.csv"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    assert!(wait_for(|| !temporaries(&dir).is_empty()), "the log's temporary file appears");
    interrupt(&child);
    let status = child.wait().expect("wait");
    let mut err = String::new();
    child.stderr.take().expect("stderr").read_to_string(&mut err).expect("read stderr");
    assert_eq!(status.code(), Some(130), "exit 130 after SIGINT: {err}");
    assert!(temporaries(&dir).is_empty(), "temporary file removed: {:?}", temporaries(&dir));
    assert_eq!(std::fs::read_to_string(dir.join("log.csv")).expect("read"), "old log\n", "the old log is as it was");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_busy_output_folder_is_refused_by_name_and_a_rerun_is_one_consistent_set() {
    let dir = temp("busy");
    std::fs::write(dir.join("spec.json"), STEP_SPEC).expect("write spec");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    // another writer holds the folder
    let lock = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(out.join(".quadgain.lock")).expect("open lock");
    lock.try_lock().expect("this test takes the lock");
    let o = run_in(&dir, &["evaluate", "--spec", "spec.json", "--out", "out"]);
    assert_refused(&o, &["out", "busy"]);
    assert!(!out.join("rows.json").exists(), "nothing written into a busy folder");
    drop(lock);
    // leftovers of another run: its spec and a table of a part this run does not fly
    std::fs::write(out.join("spec.json"), "{\"other\": \"run\"}").expect("write");
    std::fs::write(out.join("sweep.md"), "stale").expect("write");
    let o = run_in(&dir, &["evaluate", "--spec", "spec.json", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let spec: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("spec.json")).expect("spec")).expect("JSON");
    assert_eq!(spec["step"]["seeds"], 1, "spec.json is this run's: {spec}");
    assert!(!out.join("sweep.md").exists(), "the other run's table is gone");
    let rows: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("rows.json")).expect("rows")).expect("JSON");
    assert_eq!(rows.as_array().map(Vec::len), Some(1), "this run's one flight");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_log_onto_a_link_fifo_or_device_never_replaces_it() {
    let dir = temp("nodes");
    // a symbolic link to a regular file is written through; the link stays a link
    std::fs::write(dir.join("real.csv"), "old").expect("write");
    std::os::unix::fs::symlink("real.csv", dir.join("link.csv")).expect("symlink");
    let o = run_in(&dir, &["fly", "--scenario", "hover", "--controller", "cascade-pid", "--duration", "0.2", "--log", "link.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(dir.join("link.csv")).expect("meta").file_type().is_symlink(), "still a link");
    assert!(std::fs::read_to_string(dir.join("real.csv")).expect("read").starts_with("t,"), "the log went through the link");
    // a FIFO is refused by name (and stays a FIFO)
    let st = Command::new("mkfifo").arg(dir.join("pipe")).status().expect("mkfifo runs");
    assert!(st.success());
    let ino = std::fs::symlink_metadata(dir.join("pipe")).expect("meta").ino();
    let o = run_in(&dir, &["fly", "--scenario", "hover", "--controller", "cascade-pid", "--duration", "0.2", "--log", "pipe"]);
    assert_refused(&o, &["refusing to write pipe", "a FIFO"]);
    assert_eq!(std::fs::symlink_metadata(dir.join("pipe")).expect("meta").ino(), ino, "the FIFO is the same node");
    // a link to a FIFO, and a dangling link, are refused too
    std::os::unix::fs::symlink("pipe", dir.join("to-pipe")).expect("symlink");
    std::os::unix::fs::symlink("nowhere", dir.join("dangling")).expect("symlink");
    for (log, kind) in [("to-pipe", "a FIFO"), ("dangling", "a dangling symbolic link")] {
        let o = run_in(&dir, &["fly", "--scenario", "hover", "--controller", "cascade-pid", "--duration", "0.2", "--log", log]);
        assert_refused(&o, &[log, kind]);
        assert!(std::fs::symlink_metadata(dir.join(log)).expect("meta").file_type().is_symlink(), "{log} stays a link");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn every_size_bearing_input_is_bounded() {
    let dir = temp("bounded");
    assert_refused(&run_in(&dir, &["evaluate", "--spec", "/dev/zero", "--out", "out"]), &["/dev/zero", "MAX_SPEC_FILE_BYTES"]);
    assert_refused(&run_in(&dir, &["tune", "--population", "1000000000", "--out", "g.json"]), &["--population", "2..=1000"]);
    assert_refused(&run_in(&dir, &["tune", "--population", "10000000", "--out", "g.json"]), &["--population"]);
    assert_refused(&run_in(&dir, &["tune", "--iterations", "1000000000", "--out", "g.json"]), &["--iterations", "1..=1000"]);
    assert_refused(&run_in(&dir, &["tune", "--elite", "0", "--out", "g.json"]), &["--elite"]);
    assert_refused(&run_in(&dir, &["bench", "nn", "--regulator", "x", "--repeats", "1000000000"]), &["--repeats"]);
    // a gains file to extend is read bounded too (before any tuning)
    std::fs::write(dir.join("big.json"), vec![b' '; (1 << 20) + 1]).expect("write");
    let o = run_in(&dir, &["tune", "--controllers", "se3", "--iterations", "1", "--population", "2", "--elite", "1", "--out", "big.json"]);
    assert_refused(&o, &["big.json", "MAX_GAINS_FILE_BYTES"]);
    assert!(temporaries(&dir).is_empty(), "no temporary file left: {:?}", temporaries(&dir));
    std::fs::remove_dir_all(dir).ok();
}
