//! Helpers shared by the CLI integration tests: run the built binary, read its stderr, check a
//! refusal, make a fresh temporary folder.
#![allow(dead_code)] // each test module uses its own subset
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `quadgain` binary under test.
pub fn quadgain() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadgain"))
}

/// Runs `quadgain args` in `cwd`.
pub fn run_in(cwd: &Path, args: &[&str]) -> Output {
    quadgain().args(args).current_dir(cwd).output().expect("quadgain runs")
}

/// The run's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit status 2 and a stderr containing every one of `parts`.
pub fn assert_refused(o: &Output, parts: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit status 2 expected; stderr: {err}");
    for p in parts {
        assert!(err.contains(p), "stderr should contain `{p}`: {err}");
    }
}

/// A fresh temporary folder for one test (`tag` unique within the test binary).
pub fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadgain-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
