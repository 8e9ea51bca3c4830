//! Pieces shared by the flying subcommands: scenario, controller and regulator selection.
use std::path::PathBuf;

use clap::Args;

use quadgain_control::regulators::RegulatorSource;
use quadgain_control::ControllerKind;
use quadgain_sim::limits::MAX_DURATION_S;
use quadgain_sim::path::PathSpec;
use quadgain_sim::{Perturbation, Scenario};

use crate::error::CliError;

/// Most `--threads`.
pub const MAX_THREADS: u64 = 256;

/// The input flags `compare` and `evaluate` share (flattened into both): which controllers fly,
/// on which scenario file and trajectory, under which disturbance factor and perturbation, with
/// which regulator, on how many threads.
#[derive(Debug, Args)]
pub struct FlightInputArgs {
    /// controller names (comma list) or `all` (every controller kind)
    #[arg(long, default_value = "all")]
    pub controllers: String,
    /// a scenario JSON file instead of the built-in scenarios (`compare`: replaces --scenarios;
    /// `evaluate`: for the scenario table, the sweep and the Monte Carlo)
    #[arg(long)]
    pub scenario_file: Option<PathBuf>,
    /// fly this trajectory file (quadgain CSV, EuRoC ASL or TUM) instead of the scenarios' path,
    /// to its end (`evaluate`: in the scenario table, the sweep and the Monte Carlo)
    #[arg(long)]
    pub path_file: Option<PathBuf>,
    /// factor on the disturbance intensity_scale, in [0, 100] (`compare`: of every scenario;
    /// `evaluate`: of the scenario table and the Monte Carlo)
    #[arg(long, value_name = "X", value_parser = parse_intensity)]
    pub intensity: Option<f64>,
    /// parameter perturbation, `mass=1.2,inertia=0.9,kf=1,km=1` or JSON (`compare`: of every
    /// scenario; `evaluate`: of the scenario table and the sweep)
    #[arg(long, value_name = "P", value_parser = parse_perturbation)]
    pub perturbation: Option<Perturbation>,
    /// exported regulator for the adaptive controllers (default: the shipped one,
    /// tuned/regulator.*, embedded in the binary): an export folder, its manifest .json,
    /// its .safetensors or their stem
    #[arg(long)]
    pub regulator: Option<PathBuf>,
    /// worker threads, 1 to 256 (default: one per core)
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=MAX_THREADS))]
    pub threads: Option<u64>,
}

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

/// Parses a `--perturbation` value: `mass=1.2,inertia=0.9,kf=1.1,km=1` (the long names
/// `mass_scale`, `inertia_scale`, `kf_scale`, `km_scale` work too; factors left out stay 1)
/// or a JSON object of those long names.
///
/// # Errors
/// A message clap prints with the flag's name, naming the bad key or factor.
pub fn parse_perturbation(text: &str) -> Result<Perturbation, String> {
    let p: Perturbation = if text.trim_start().starts_with('{') {
        serde_json::from_str(text).map_err(|e| format!("{e}"))?
    } else {
        let mut p = Perturbation::default();
        let mut seen: [Option<&str>; 4] = [None; 4];
        if text.trim().is_empty() {
            return Err("empty: write KEY=FACTOR items separated by commas (keys mass, inertia, kf, km)".into());
        }
        for (i, item) in text.split(',').map(str::trim).enumerate() {
            if item.is_empty() {
                return Err(format!("item {i} is empty (a doubled or trailing comma?): write KEY=FACTOR items separated by commas"));
            }
            let (key, value) = item.split_once('=').ok_or_else(|| format!("`{item}`: write KEY=FACTOR (keys mass, inertia, kf, km)"))?;
            let v: f64 = value.trim().parse().map_err(|e| format!("`{item}`: {e}"))?;
            let key = key.trim();
            let (slot, field) = match key {
                "mass" | "mass_scale" => (0, &mut p.mass_scale),
                "inertia" | "inertia_scale" => (1, &mut p.inertia_scale),
                "kf" | "kf_scale" => (2, &mut p.kf_scale),
                "km" | "km_scale" => (3, &mut p.km_scale),
                other => return Err(format!("unknown key `{other}`: use mass, inertia, kf, km")),
            };
            if let Some(first) = seen[slot] {
                return Err(format!("`{key}` repeats `{first}`: give each factor once"));
            }
            seen[slot] = Some(key);
            *field = v;
        }
        p
    };
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

/// Parses an `--intensity` value: a factor on the scenarios' `intensity_scale` in `[0, 100]`.
///
/// # Errors
/// A message clap prints with the flag's name.
pub fn parse_intensity(text: &str) -> Result<f64, String> {
    let x: f64 = text.parse().map_err(|e| format!("{e}"))?;
    if x.is_finite() && (0.0..=quadgain_env::study::MAX_INTENSITY).contains(&x) {
        Ok(x)
    } else {
        Err("must be a finite factor in [0, 100]".into())
    }
}

/// Parses a `--sweep` value: a comma list of intensity factors (`0,1,2,4,6,8`), each in `[0, 100]`.
///
/// # Errors
/// A message clap prints with the flag's name, naming the bad item.
pub fn parse_sweep(text: &str) -> Result<SweepList, String> {
    let xs: Vec<f64> = text
        .split(',')
        .map(str::trim)
        .enumerate()
        .map(|(i, s)| parse_intensity(s).map_err(|e| format!("item {i} (`{s}`): {e}")))
        .collect::<Result<_, _>>()?;
    if xs.is_empty() {
        return Err("give at least one intensity".into());
    }
    Ok(SweepList(xs))
}

/// A `--sweep` list of intensity factors (a newtype, so clap takes one comma list).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepList(pub Vec<f64>);

#[cfg(test)]
mod tests {
    use super::parse_perturbation;
    use proptest::prelude::*;

    const KEYS: [(&str, &str); 4] = [("mass", "mass_scale"), ("inertia", "inertia_scale"), ("kf", "kf_scale"), ("km", "km_scale")];

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// A `KEY=FACTOR` list is accepted exactly when no factor is given twice (under
        /// either name), no item is empty and every factor is valid; then each factor is the
        /// one given and the others stay 1.
        #[test]
        fn perturbation_lists_are_accepted_exactly_when_unambiguous(
            items in prop::collection::vec((0..4usize, any::<bool>(), 0.6f64..1.4), 0..6),
            empty_at in prop::option::of(0..7usize),
            spaces in any::<bool>(),
        ) {
            let mut parts: Vec<String> = items
                .iter()
                .map(|(k, long, v)| format!("{}={v}", if *long { KEYS[*k].1 } else { KEYS[*k].0 }))
                .collect();
            if let Some(i) = empty_at {
                parts.insert(i.min(parts.len()), String::new());
            }
            let text = parts.join(if spaces { " , " } else { "," });
            let mut slots: Vec<usize> = items.iter().map(|(k, _, _)| *k).collect();
            slots.sort_unstable();
            let duplicate = slots.windows(2).any(|w| w[0] == w[1]);
            let valid = !duplicate && empty_at.is_none() && !items.is_empty();
            match parse_perturbation(&text) {
                Ok(p) => {
                    prop_assert!(valid, "accepted `{text}`");
                    let got = [p.mass_scale, p.inertia_scale, p.kf_scale, p.km_scale];
                    for (k, g) in got.iter().enumerate() {
                        let want = items.iter().find(|(i, _, _)| *i == k).map_or(1.0, |(_, _, v)| *v);
                        prop_assert!((g - want).abs() < 1e-12, "`{text}`: factor {k} = {g}, want {want}");
                    }
                }
                Err(m) => prop_assert!(!valid, "refused `{text}`: {m}"),
            }
        }

        /// No text panics the parser, and every refusal says something.
        #[test]
        fn arbitrary_perturbation_text_never_panics(text in "[ -~]{0,40}") {
            if let Err(m) = parse_perturbation(&text) {
                prop_assert!(!m.is_empty());
            }
        }
    }

    #[test]
    fn the_issue_forms_are_refused() {
        for text in ["", " ", "mass=1.1,mass=1.2", "mass=1.1,mass_scale=1.2", "mass=1.1,", ",mass=1.1", "mass=1.1,,kf=1"] {
            assert!(parse_perturbation(text).is_err(), "`{text}` accepted");
        }
        assert!(parse_perturbation(r#"{"mass_scale": 1.1, "mass_scale": 1.2}"#).is_err(), "duplicate JSON key accepted");
    }
}
