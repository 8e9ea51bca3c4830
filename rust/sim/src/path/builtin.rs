//! The five EuRoC MAV ground-truth sequences shipped inside the crate.
//!
//! The files are `data/euroc/<SEQUENCE>.csv` at the repository root (quadgain CSV, 50 Hz:
//! every 4th row of the 200 Hz originals plus the last row; see `data/euroc/README.md` for
//! the attribution and terms), embedded with `include_str!` so the binary needs no data files.
use super::error::PathError;
use super::load::{parse_trajectory, RawTrajectory};
use super::spec::TrajectoryFormat;

macro_rules! sequence {
    ($name:literal) => {
        (
            $name,
            include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../data/euroc/",
                $name,
                ".csv"
            )),
        )
    };
}

const SEQUENCES: [(&str, &str); 5] = [
    sequence!("MH_01_easy"),
    sequence!("V1_01_easy"),
    sequence!("V1_02_medium"),
    sequence!("V2_02_medium"),
    sequence!("V2_03_difficult"),
];

const NAMES: [&str; 5] = [
    SEQUENCES[0].0,
    SEQUENCES[1].0,
    SEQUENCES[2].0,
    SEQUENCES[3].0,
    SEQUENCES[4].0,
];

/// Names of the shipped EuRoC sequences, in the order of the paper's Table 5.
///
/// ```
/// assert!(quadgain_sim::path::builtin_sequences().contains(&"V2_03_difficult"));
/// ```
#[must_use]
pub fn builtin_sequences() -> &'static [&'static str] {
    &NAMES
}

/// The embedded CSV text of a shipped sequence (name matched case-insensitively).
#[must_use]
pub fn builtin_csv(name: &str) -> Option<&'static str> {
    SEQUENCES
        .iter()
        .find(|(n, _)| n.eq_ignore_ascii_case(name))
        .map(|(_, text)| *text)
}

/// The canonical name of a shipped sequence (name matched case-insensitively).
#[must_use]
pub fn builtin_name(name: &str) -> Option<&'static str> {
    NAMES.iter().copied().find(|n| n.eq_ignore_ascii_case(name))
}

/// Parses a shipped sequence; errors name it `builtin:<SEQUENCE>.csv`.
///
/// ## Errors
/// [`PathError::UnknownSequence`] if no shipped sequence has this name.
pub fn builtin_trajectory(name: &str) -> Result<RawTrajectory, PathError> {
    let canonical = builtin_name(name).ok_or_else(|| PathError::UnknownSequence {
        name: name.to_owned(),
        known: NAMES.join(", "),
    })?;
    let text = builtin_csv(canonical).unwrap_or_default();
    parse_trajectory(
        text,
        &format!("builtin:{canonical}.csv"),
        Some(TrajectoryFormat::QuadgainCsv),
    )
}
