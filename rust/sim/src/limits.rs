//! Documented limits on what the simulator accepts, so that no input (a scenario, a path file,
//! a synthetic path) can make it allocate without bound, run for hours or overflow. Every
//! limit is checked **before** the memory it guards is allocated, and exceeding one is a
//! named error that gives the limit (docs/PATHS.md, "Limits").
//!
//! | constant | value | guards |
//! |---|---|---|
//! | [`MAX_DURATION_S`] | 3600 s | a scenario's `duration_s`, and every path as flown (after `time_scale`) |
//! | [`MAX_TRAJECTORY_FILE_BYTES`] | 64 MiB | the bytes read from one trajectory file (a bounded reader: `/dev/zero` stops there) |
//! | [`MAX_TRAJECTORY_SAMPLES`] | 1 000 000 | the sample lines of one trajectory file |
//! | [`MAX_RECORDING_S`] | 86 400 s | the time span of one trajectory file |
//! | [`MAX_COORDINATE_M`] | 10 000 m | every position coordinate (files and synthetic paths), radii and half-widths |
//! | [`MAX_SAMPLE_SPEED_MPS`], [`SAMPLE_JUMP_SLACK_M`] | 50 m/s, 0.5 m | consecutive samples: `|p_i - p_{i-1}| <= 50 (t_i - t_{i-1}) + 0.5` m |
//! | [`MAX_SCENARIO_FILE_BYTES`] | 1 MiB | the bytes read from one scenario file |
//! | [`MAX_INTENSITY_FACTOR`] | 100 | a factor on a scenario's disturbance intensity (the env's `wind_scale`, the CLI's `--intensity`) |
//! | [`MAX_REFERENCE_SPEED_MPS`] | 50 m/s | the reference speed of every path as flown (after `time_scale`) |
//! | [`MAX_KNOTS`](crate::path::MAX_KNOTS) | 2 000 000 | the resampling grid of a recorded path |
//!
//! 3600 s at the 50 ms control period is 72 000 periods, about 30 MB of flight log.
use std::io::Read;

/// Longest run, s: a scenario's `duration_s` and any path's flown duration.
pub const MAX_DURATION_S: f64 = 3600.0;
/// Largest trajectory file read, bytes (64 MiB).
pub const MAX_TRAJECTORY_FILE_BYTES: u64 = 64 << 20;
/// Most sample lines in one trajectory file.
pub const MAX_TRAJECTORY_SAMPLES: usize = 1_000_000;
/// Longest time span of one trajectory file, s (one day).
pub const MAX_RECORDING_S: f64 = 86_400.0;
/// Largest accepted |coordinate|, m (also radii and half-widths of synthetic paths).
pub const MAX_COORDINATE_M: f64 = 10_000.0;
/// Fastest apparent motion between two consecutive samples of a file, m/s.
pub const MAX_SAMPLE_SPEED_MPS: f64 = 50.0;
/// Jump allowed between consecutive samples on top of [`MAX_SAMPLE_SPEED_MPS`] times their
/// spacing (measurement noise at high sample rates), m.
pub const SAMPLE_JUMP_SLACK_M: f64 = 0.5;
/// Largest factor on a scenario's disturbance intensity (the env's `wind_scale`).
pub const MAX_INTENSITY_FACTOR: f64 = 100.0;
/// Fastest reference speed of a path as flown, m/s (after `time_scale`; a quadrotor of this
/// model tops out well below it, so a faster reference is a mistake, not a hard flight).
pub const MAX_REFERENCE_SPEED_MPS: f64 = MAX_SAMPLE_SPEED_MPS;
/// Largest scenario file read, bytes (1 MiB).
pub const MAX_SCENARIO_FILE_BYTES: u64 = 1 << 20;

/// Why [`read_text_bounded`] failed.
#[derive(Debug)]
pub enum BoundedReadError {
    /// Opening or reading failed.
    Io(std::io::Error),
    /// The file holds more than the limit (bytes).
    TooLarge(u64),
    /// The file is not UTF-8 text.
    NotUtf8(std::string::FromUtf8Error),
}

/// Reads at most `limit` bytes of UTF-8 text from `path`: more than that (a huge or unbounded
/// file such as `/dev/zero`) is [`BoundedReadError::TooLarge`] without reading further. A
/// regular file larger than the limit is refused from its metadata before reading.
///
/// # Errors
/// As [`BoundedReadError`].
pub fn read_text_bounded(path: &std::path::Path, limit: u64) -> Result<String, BoundedReadError> {
    let file = std::fs::File::open(path).map_err(BoundedReadError::Io)?;
    if let Ok(meta) = file.metadata() {
        if meta.is_file() && meta.len() > limit {
            return Err(BoundedReadError::TooLarge(limit));
        }
    }
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(BoundedReadError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(BoundedReadError::TooLarge(limit));
    }
    String::from_utf8(bytes).map_err(BoundedReadError::NotUtf8)
}
