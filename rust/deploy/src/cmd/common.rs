//! Pieces shared by the flying subcommands: scenario, controller and regulator selection.
use std::path::PathBuf;

use quadgain_control::regulators::RegulatorSource;
use quadgain_control::ControllerKind;
use quadgain_sim::limits::MAX_DURATION_S;
use quadgain_sim::path::PathSpec;
use quadgain_sim::Scenario;

use crate::error::CliError;

/// A scenario by built-in name or file (clap makes the two conflict), optionally with its
/// path replaced by a trajectory file, and its run length set by `duration_s`.
///
/// A user path (`path_file`) is flown to its end: the scenario's own `duration_s` (meant for
/// its own path) is dropped unless `duration_s` is given explicitly.
///
/// # Errors
/// Unknown name, unreadable or invalid file.
pub fn scenario(
    name: Option<&str>,
    file: Option<&PathBuf>,
    path_file: Option<&PathBuf>,
    duration_s: Option<f64>,
) -> Result<Scenario, CliError> {
    let mut s = match (name, file) {
        (_, Some(f)) => Scenario::from_file(f)?,
        (Some(n), None) => Scenario::builtin(n)?,
        (None, None) => return Err(CliError::NoScenario),
    };
    if let Some(p) = path_file {
        s.path = PathSpec::File { path: p.display().to_string(), format: None };
        s.duration_s = None;
    }
    if duration_s.is_some() {
        s.duration_s = duration_s;
    }
    Ok(s)
}

/// The trajectory file a scenario flies, if its path is one (`--path-file` or `"kind": "file"`).
#[must_use]
pub fn path_file(scenario: &Scenario) -> Option<&str> {
    match &scenario.path {
        PathSpec::File { path, .. } => Some(path),
        _ => None,
    }
}

/// Parses a `--duration` value: a flight length in `(0, MAX_DURATION_S]` seconds.
///
/// # Errors
/// A message clap prints with the flag's name.
pub fn parse_duration(text: &str) -> Result<f64, String> {
    let d: f64 = text.parse().map_err(|e| format!("{e}"))?;
    if d.is_finite() && d > 0.0 && d <= MAX_DURATION_S {
        Ok(d)
    } else {
        Err(format!("must be a number of seconds in (0, {MAX_DURATION_S}] (MAX_DURATION_S)"))
    }
}

/// Controller names, with `all` expanded.
///
/// # Errors
/// An unknown name (listing the valid ones).
pub fn controllers(list: &str) -> Result<Vec<ControllerKind>, CliError> {
    if list == "all" {
        return Ok(ControllerKind::ALL.to_vec());
    }
    list.split(',').map(|n| ControllerKind::from_name(n.trim()).map_err(CliError::from)).collect()
}

/// The regulator of the adaptive controllers: `--regulator FILE` if given, else the shipped one
/// (embedded in the binary; see `quadgain_control::regulators`).
///
/// # Errors
/// A missing file or an invalid export (naming the file and the tensor or field).
pub fn regulators(file: Option<&PathBuf>) -> Result<RegulatorSource, CliError> {
    Ok(RegulatorSource::load(file.map(PathBuf::as_path))?)
}
