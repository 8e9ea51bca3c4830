//! The error type of the path module.
use super::spec::TrajectoryFormat;

/// Why a trajectory could not be loaded or a path could not be built.
///
/// Every variant that comes from a file names the file (`file`, as given by the caller or
/// `builtin:<SEQUENCE>.csv` for a shipped sequence) and the 1-based `line`; field-level
/// problems also give the 1-based `column` (field index in the line) and the column name.
/// The `Display` form starts with `file:line:` (or `file:line:column:`), like a compiler.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PathError {
    /// The file could not be read.
    #[error("{file}: cannot read the file: {source}")]
    Io {
        /// file name as given
        file: String,
        /// the underlying I/O error
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_TRAJECTORY_FILE_BYTES`](crate::limits::MAX_TRAJECTORY_FILE_BYTES)
    /// (read with a bounded reader, so an unbounded file such as `/dev/zero` stops there).
    #[error("{file}: larger than the {limit_bytes}-byte limit for trajectory files (MAX_TRAJECTORY_FILE_BYTES)")]
    FileTooLarge {
        /// file name as given
        file: String,
        /// the limit, bytes
        limit_bytes: u64,
    },
    /// The file is not UTF-8 text.
    #[error("{file}: not a text file (invalid UTF-8 at byte {offset})")]
    NotText {
        /// file name as given
        file: String,
        /// offset of the first invalid byte
        offset: usize,
    },
    /// The file has more sample lines than [`MAX_TRAJECTORY_SAMPLES`](crate::limits::MAX_TRAJECTORY_SAMPLES).
    #[error("{file}:{line}: more than {limit} samples (MAX_TRAJECTORY_SAMPLES)")]
    TooManySamples {
        /// file name
        file: String,
        /// line of the first sample over the limit, 1-based
        line: usize,
        /// the limit
        limit: usize,
    },
    /// The format was given explicitly but the first line is not a header (or sample) of it.
    #[error(
        "{file}:{line}: the first line `{header}` is not a {format} header or sample \
         (a {format} file starts with {expected}){hint}"
    )]
    HeaderMismatch {
        /// file name
        file: String,
        /// line number of the header, 1-based
        line: usize,
        /// the format that was asked for
        format: TrajectoryFormat,
        /// the line as found
        header: String,
        /// what that format's first line looks like
        expected: &'static str,
        /// `"; it looks like <format>: ..."` when another format matches, else empty
        hint: String,
    },
    /// An EuRoC ASL timestamp is not an integer number of nanoseconds.
    #[error(
        "{file}:{line}:{column}: field `{field}`: `{text}` is not an integer number of nanoseconds \
         (EuRoC ASL timestamps are integer ns; decimal seconds belong in a TUM or quadgain CSV file)"
    )]
    TimestampNotNanoseconds {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// field index in the line, 1-based
        column: usize,
        /// column name (canonical)
        field: String,
        /// the text found
        text: String,
    },
    /// A timestamp does not fit the 64-bit nanosecond range (about ±292 years).
    #[error("{file}:{line}:{column}: field `{field}`: timestamp `{text}` is out of range (|t| < 9.2e18 ns, 64-bit nanoseconds)")]
    TimestampOutOfRange {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// field index in the line, 1-based
        column: usize,
        /// column name (canonical)
        field: String,
        /// the text found
        text: String,
    },
    /// A sample lies more than [`MAX_RECORDING_S`](crate::limits::MAX_RECORDING_S) after the first.
    #[error("{file}:{line}: timestamp {t_s:.3} s after the first sample: recordings may span at most {limit_s} s (MAX_RECORDING_S)")]
    RecordingTooLong {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// time since the first sample, s
        t_s: f64,
        /// the limit, s
        limit_s: f64,
    },
    /// A position coordinate exceeds [`MAX_COORDINATE_M`](crate::limits::MAX_COORDINATE_M).
    #[error("{file}:{line}:{column}: field `{field}`: |{value}| m exceeds the {limit_m} m coordinate limit (MAX_COORDINATE_M)")]
    CoordinateOutOfRange {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// field index in the line, 1-based
        column: usize,
        /// column name (canonical)
        field: String,
        /// the value, m
        value: f64,
        /// the limit, m
        limit_m: f64,
    },
    /// Two consecutive samples are further apart than the vehicle could move (an outlier).
    #[error(
        "{file}:{line}: position jumps {distance_m:.3} m in {dt_s:.6} s from line {previous_line}: \
         more than {limit_m:.3} m allowed (MAX_SAMPLE_SPEED_MPS * dt + SAMPLE_JUMP_SLACK_M)"
    )]
    PositionJump {
        /// file name
        file: String,
        /// line number of the second sample, 1-based
        line: usize,
        /// line number of the previous sample, 1-based
        previous_line: usize,
        /// distance between the two positions, m
        distance_m: f64,
        /// time between them, s
        dt_s: f64,
        /// the largest jump allowed for that spacing, m
        limit_m: f64,
    },
    /// A recorded path as flown (after trimming and `time_scale`) lasts longer than
    /// [`MAX_DURATION_S`](crate::limits::MAX_DURATION_S).
    #[error("{file}: the path lasts {duration_s:.3} s as flown (time scale {time_scale}), more than the {limit_s} s limit (MAX_DURATION_S)")]
    FlownTooLong {
        /// source name
        file: String,
        /// flown duration, s
        duration_s: f64,
        /// the time scale applied
        time_scale: f64,
        /// the limit, s
        limit_s: f64,
    },
    /// The reference as flown (after `time_scale`) is faster than
    /// [`MAX_REFERENCE_SPEED_MPS`](crate::limits::MAX_REFERENCE_SPEED_MPS).
    #[error("the path's reference reaches {speed_mps:.3} m/s as flown (time scale {time_scale}), more than the {limit_mps} m/s limit (MAX_REFERENCE_SPEED_MPS)")]
    FlownTooFast {
        /// the fastest reference speed as flown, m/s
        speed_mps: f64,
        /// the time scale applied
        time_scale: f64,
        /// the limit, m/s
        limit_mps: f64,
    },
    /// The file holds nothing but blank lines.
    #[error("{file}:{line}: empty file: no header and no samples")]
    Empty {
        /// file name
        file: String,
        /// line number where data were expected (1 for a zero-byte file), 1-based
        line: usize,
    },
    /// The file has a header but no sample lines.
    #[error("{file}:{line}: the file has a header but no samples")]
    HeaderOnly {
        /// file name
        file: String,
        /// line number of the header, 1-based
        line: usize,
    },
    /// The first line is not a header of any known layout (and the format was not given).
    #[error(
        "{file}:{line}: unknown header `{header}`: expected `t_s,x,y,z,qw,qx,qy,qz` (quadgain CSV), \
         `#timestamp [ns],p_RS_R_x [m],...` (EuRoC ASL) or `# timestamp tx ty tz qx qy qz qw` (TUM); \
         or pass the format explicitly"
    )]
    UnknownHeader {
        /// file name
        file: String,
        /// line number of the header, 1-based
        line: usize,
        /// the header line as found
        header: String,
    },
    /// The header lacks a column the format needs.
    #[error("{file}:{line}: missing column `{column}` in the {format} header `{header}`")]
    MissingColumn {
        /// file name
        file: String,
        /// line number of the header, 1-based
        line: usize,
        /// the column that is missing (canonical name, e.g. `q_RS_z`)
        column: String,
        /// the layout the header was read as
        format: TrajectoryFormat,
        /// the header line as found
        header: String,
    },
    /// A sample line has fewer fields than the header (or the layout) has.
    #[error("{file}:{line}: truncated line: {found} fields, expected {expected}")]
    Truncated {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// number of fields on the line
        found: usize,
        /// number of fields expected
        expected: usize,
    },
    /// A field is not a number.
    #[error("{file}:{line}:{column}: field `{field}`: cannot parse `{text}` as a number")]
    BadNumber {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// field index in the line, 1-based
        column: usize,
        /// column name (canonical)
        field: String,
        /// the text found
        text: String,
    },
    /// A field is NaN or infinite.
    #[error("{file}:{line}:{column}: field `{field}`: value `{text}` is not finite")]
    NonFinite {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// field index in the line, 1-based
        column: usize,
        /// column name (canonical)
        field: String,
        /// the text found
        text: String,
    },
    /// Two consecutive samples carry the same timestamp.
    #[error("{file}:{line}: duplicate timestamp {t_s:.9} s (the same as on line {previous_line})")]
    DuplicateTimestamp {
        /// file name
        file: String,
        /// line number of the second sample, 1-based
        line: usize,
        /// line number of the earlier sample, 1-based
        previous_line: usize,
        /// the timestamp, s since the first sample of the file
        t_s: f64,
    },
    /// A timestamp is earlier than the one before it.
    #[error(
        "{file}:{line}: timestamp goes backwards: {t_s:.9} s after {previous_t_s:.9} s on line {previous_line} \
         (times are s since the first sample)"
    )]
    NonMonotonic {
        /// file name
        file: String,
        /// line number of the offending sample, 1-based
        line: usize,
        /// line number of the previous sample, 1-based
        previous_line: usize,
        /// the offending timestamp, s since the first sample
        t_s: f64,
        /// the previous timestamp, s since the first sample
        previous_t_s: f64,
    },
    /// A quaternion is far from unit norm (more than 5%).
    #[error("{file}:{line}: quaternion norm {norm:.6} is not close to 1 (allowed 0.95 ... 1.05)")]
    BadQuaternion {
        /// file name
        file: String,
        /// line number, 1-based
        line: usize,
        /// the norm found, dimensionless
        norm: f64,
    },
    /// Too few samples or too short a time span to build a path (possibly after trimming).
    #[error(
        "{file}: {samples} samples over {duration_s:.3} s: too short to build a path ({reason})"
    )]
    TooShort {
        /// file name (or source description)
        file: String,
        /// number of samples available
        samples: usize,
        /// time span available, s
        duration_s: f64,
        /// what was required
        reason: &'static str,
    },
    /// A trajectory given in memory is inconsistent (lengths differ, times not finite or not
    /// strictly increasing, positions not finite).
    #[error("{file}: sample {index}: {reason}")]
    InvalidTrajectory {
        /// source name
        file: String,
        /// 0-based sample index where the problem is
        index: usize,
        /// what is wrong
        reason: &'static str,
    },
    /// The recording spans too long a time for the resampling grid.
    #[error("{file}: {duration_s:.3} s at a {step_s} s grid needs {knots} knots, more than the {limit} allowed")]
    TooLong {
        /// source name
        file: String,
        /// time span, s
        duration_s: f64,
        /// grid step, s
        step_s: f64,
        /// knots the grid would need
        knots: f64,
        /// largest number of knots allowed
        limit: usize,
    },
    /// No shipped sequence has this name.
    #[error("unknown EuRoC sequence `{name}`; shipped sequences: {known}")]
    UnknownSequence {
        /// the name asked for
        name: String,
        /// the shipped names, comma separated
        known: String,
    },
    /// A synthetic path parameter is out of range.
    #[error("{kind} path: field `{field}` = {value}: {reason}")]
    InvalidSpec {
        /// the path kind (`hover`, `step`, `circle`, `lemniscate`, `helix`)
        kind: &'static str,
        /// the offending field
        field: &'static str,
        /// its value
        value: f64,
        /// the rule it breaks
        reason: &'static str,
    },
    /// A [`PathOptions`](super::PathOptions) field is out of range.
    #[error("path options: field `{field}` = {value}: {reason}")]
    InvalidOption {
        /// the offending field
        field: &'static str,
        /// its value
        value: f64,
        /// the rule it breaks
        reason: &'static str,
    },
}
