//! Trajectory file loaders: quadgain CSV, EuRoC ASL and TUM.
//!
//! All three give a [`RawTrajectory`]: times in seconds **since the first sample of the file**,
//! positions in metres, and Hamilton unit quaternions rotating body/IMU-frame vectors into the
//! world frame. Quaternions are normalised (norms within 5% of 1 are accepted) but keep the
//! sign they have in the file; [`RawTrajectory::make_quaternions_continuous`] fixes the sign.
//!
//! Timestamps are parsed exactly as integer nanoseconds (decimal seconds are split at the
//! point, so a TUM stamp like `1403715532.407140` loses nothing to `f64` rounding); the
//! monotonicity and duplicate checks are made on those integers.
use std::collections::HashMap;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::error::PathError;
use super::spec::TrajectoryFormat;
use crate::limits::{
    read_text_bounded, BoundedReadError, MAX_COORDINATE_M, MAX_RECORDING_S, MAX_SAMPLE_SPEED_MPS,
    MAX_TRAJECTORY_FILE_BYTES, MAX_TRAJECTORY_SAMPLES, SAMPLE_JUMP_SLACK_M,
};

/// A trajectory exactly as recorded in a file (no smoothing, trimming or sign fixing).
#[derive(Debug, Clone, PartialEq)]
pub struct RawTrajectory {
    /// sample times, s since the first sample (so `t[0] == 0`), strictly increasing
    pub t: Vec<f64>,
    /// positions in the world frame, m
    pub p: Vec<Vector3<f64>>,
    /// attitudes: Hamilton unit quaternions rotating body/IMU vectors into the world frame
    pub q: Vec<UnitQuaternion<f64>>,
}

impl RawTrajectory {
    /// Number of samples.
    #[must_use]
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Time from the first to the last sample, s (0 for fewer than two samples).
    #[must_use]
    pub fn duration(&self) -> f64 {
        match (self.t.first(), self.t.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Sum of the distances between consecutive positions, m.
    #[must_use]
    pub fn path_length(&self) -> f64 {
        self.p.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// Makes the quaternion sign continuous: `q[i]` is replaced by `-q[i]` (the same rotation)
    /// whenever `q[i-1] · q[i] < 0`, walking forwards from the first sample, so consecutive
    /// quaternions are always in the same hemisphere and can be interpolated or differentiated.
    /// Returns the number of samples whose sign was changed.
    pub fn make_quaternions_continuous(&mut self) -> usize {
        make_sign_continuous(&mut self.q)
    }
}

/// Makes a quaternion sequence sign-continuous in place (see
/// [`RawTrajectory::make_quaternions_continuous`]); returns the number of samples negated.
pub fn make_sign_continuous(q: &mut [UnitQuaternion<f64>]) -> usize {
    let mut flips = 0;
    for i in 1..q.len() {
        if q[i - 1].coords.dot(&q[i].coords) < 0.0 {
            q[i] = UnitQuaternion::new_unchecked(-q[i].into_inner());
            flips += 1;
        }
    }
    flips
}

/// Reads and parses a trajectory file; the format is detected from the header when `None`.
///
/// At most [`MAX_TRAJECTORY_FILE_BYTES`] are read (a bounded reader: an unbounded file such
/// as `/dev/zero` stops there).
///
/// ## Errors
/// [`PathError::Io`] if the file cannot be read, [`PathError::FileTooLarge`],
/// [`PathError::NotText`], otherwise those of [`parse_trajectory`], naming `file` as given.
pub fn load_trajectory(
    file: &std::path::Path,
    format: Option<TrajectoryFormat>,
) -> Result<RawTrajectory, PathError> {
    let name = file.display().to_string();
    let text = read_text_bounded(file, MAX_TRAJECTORY_FILE_BYTES).map_err(|e| match e {
        BoundedReadError::Io(source) => PathError::Io {
            file: name.clone(),
            source,
        },
        BoundedReadError::TooLarge(limit_bytes) => PathError::FileTooLarge {
            file: name.clone(),
            limit_bytes,
        },
        BoundedReadError::NotUtf8(e) => PathError::NotText {
            file: name.clone(),
            offset: e.utf8_error().valid_up_to(),
        },
    })?;
    parse_trajectory(&text, &name, format)
}

/// Parses trajectory text; `source_name` is used in error messages.
///
/// Format detection (when `format` is `None`), from the first non-blank line:
/// - comma-separated names (a leading `#`, spaces and `[unit]` / `(unit)` suffixes are ignored,
///   case-insensitive) containing a `p_RS_R_*` or `q_RS_*` column: EuRoC ASL;
/// - comma-separated names containing `t_s`, or `qw` and `x`: quadgain CSV;
/// - a `#` comment whose first whitespace-separated word starts with `timestamp`: TUM;
/// - eight whitespace-separated numbers (a header-less TUM file): TUM;
/// - anything else: [`PathError::UnknownHeader`].
///
/// Columns are found by name, so their order and extra columns do not matter. When the format
/// is given and the first line holds numbers, the standard column order of that format is
/// assumed. Blank lines and `#` comment lines after the header are skipped.
///
/// ```
/// use quadgain_sim::path::{parse_trajectory, PathError};
///
/// let tum = "# timestamp tx ty tz qx qy qz qw\n\
///            100.0 0 0 1 0 0 0 1\n\
///            100.5 1 0 1 0 0 0 1\n";
/// let traj = parse_trajectory(tum, "demo.tum", None).unwrap();
/// assert_eq!(traj.t, vec![0.0, 0.5]);
/// assert_eq!(traj.path_length(), 1.0);
///
/// let bad = "t_s,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0,1,0,0,1,0,0,0\n";
/// let err = parse_trajectory(bad, "bad.csv", None).unwrap_err();
/// assert!(matches!(err, PathError::DuplicateTimestamp { line: 3, .. }));
/// assert!(err.to_string().starts_with("bad.csv:3:"));
/// ```
///
/// ## Errors
/// [`PathError::Empty`], [`PathError::HeaderOnly`], [`PathError::UnknownHeader`],
/// [`PathError::MissingColumn`], [`PathError::Truncated`], [`PathError::BadNumber`],
/// [`PathError::NonFinite`], [`PathError::DuplicateTimestamp`], [`PathError::NonMonotonic`],
/// [`PathError::BadQuaternion`], [`PathError::HeaderMismatch`] (format given, first line of
/// another layout), [`PathError::TimestampNotNanoseconds`], [`PathError::TimestampOutOfRange`],
/// and the limits of [`crate::limits`]: [`PathError::TooManySamples`],
/// [`PathError::RecordingTooLong`], [`PathError::CoordinateOutOfRange`],
/// [`PathError::PositionJump`]; each names `source_name` and the line.
pub fn parse_trajectory(
    text: &str,
    source_name: &str,
    format: Option<TrajectoryFormat>,
) -> Result<RawTrajectory, PathError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let file = source_name;

    // First non-blank line: the header (or the first sample of a header-less file).
    let mut last_line = 0;
    let (header_no, header) = loop {
        match lines.next() {
            Some((n, l)) if l.trim().is_empty() => last_line = n,
            Some(x) => break x,
            None => {
                return Err(PathError::Empty {
                    file: file.to_owned(),
                    line: last_line.max(1),
                })
            }
        }
    };
    let layout = Layout::from_first_line(header, header_no, file, format)?;

    let mut ns: Vec<i128> = Vec::new();
    let mut line_of: Vec<usize> = Vec::new();
    let mut p: Vec<Vector3<f64>> = Vec::new();
    let mut q = Vec::new();
    let first_data = if layout.header_is_data {
        Some((header_no, header))
    } else {
        None
    };
    let mut fields: Vec<&str> = Vec::with_capacity(24);
    for (n, l) in first_data.into_iter().chain(lines) {
        let trimmed = l.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        fields.clear();
        if layout.comma {
            fields.extend(trimmed.split(',').map(str::trim));
        } else {
            fields.extend(trimmed.split_whitespace());
        }
        if fields.len() < layout.expected_fields {
            return Err(PathError::Truncated {
                file: file.to_owned(),
                line: n,
                found: fields.len(),
                expected: layout.expected_fields,
            });
        }
        if ns.len() == MAX_TRAJECTORY_SAMPLES {
            return Err(PathError::TooManySamples {
                file: file.to_owned(),
                line: n,
                limit: MAX_TRAJECTORY_SAMPLES,
            });
        }
        let col = |k: usize| -> (usize, &str) { (layout.cols[k], fields[layout.cols[k]]) };
        let (tc, ttext) = col(0);
        let stamp = parse_time_ns(ttext, layout.time_in_ns)
            .map_err(|kind| field_error(kind, file, n, tc, layout.names[0], ttext))?;
        let mut vals = [0.0_f64; 7];
        for (k, v) in vals.iter_mut().enumerate() {
            let (c, s) = col(k + 1);
            *v = parse_f64(s)
                .map_err(|kind| field_error(kind, file, n, c, layout.names[k + 1], s))?;
            if k < 3 && v.abs() > MAX_COORDINATE_M {
                return Err(PathError::CoordinateOutOfRange {
                    file: file.to_owned(),
                    line: n,
                    column: c + 1,
                    field: layout.names[k + 1].to_owned(),
                    value: *v,
                    limit_m: MAX_COORDINATE_M,
                });
            }
        }
        if let Some(&first) = ns.first() {
            let since = (stamp - first) as f64 * 1e-9;
            if since > MAX_RECORDING_S {
                return Err(PathError::RecordingTooLong {
                    file: file.to_owned(),
                    line: n,
                    t_s: since,
                    limit_s: MAX_RECORDING_S,
                });
            }
        }
        if let (Some(&prev), Some(&prev_line), Some(prev_p)) = (ns.last(), line_of.last(), p.last())
        {
            let t_s = stamp.saturating_sub(ns[0]) as f64 * 1e-9;
            if stamp == prev {
                return Err(PathError::DuplicateTimestamp {
                    file: file.to_owned(),
                    line: n,
                    previous_line: prev_line,
                    t_s,
                });
            }
            if stamp < prev {
                return Err(PathError::NonMonotonic {
                    file: file.to_owned(),
                    line: n,
                    previous_line: prev_line,
                    t_s,
                    previous_t_s: prev.saturating_sub(ns[0]) as f64 * 1e-9,
                });
            }
            let dt_s = (stamp - prev) as f64 * 1e-9;
            let distance_m = (Vector3::<f64>::new(vals[0], vals[1], vals[2]) - prev_p).norm();
            let limit_m = MAX_SAMPLE_SPEED_MPS * dt_s + SAMPLE_JUMP_SLACK_M;
            if distance_m > limit_m {
                return Err(PathError::PositionJump {
                    file: file.to_owned(),
                    line: n,
                    previous_line: prev_line,
                    distance_m,
                    dt_s,
                    limit_m,
                });
            }
        }
        // vals: x, y, z, then the quaternion in file order mapped to w, x, y, z
        let quat = Quaternion::new(vals[3], vals[4], vals[5], vals[6]);
        let norm = quat.norm();
        if !(0.95..=1.05).contains(&norm) {
            return Err(PathError::BadQuaternion {
                file: file.to_owned(),
                line: n,
                norm,
            });
        }
        ns.push(stamp);
        line_of.push(n);
        p.push(Vector3::new(vals[0], vals[1], vals[2]));
        q.push(UnitQuaternion::new_normalize(quat));
    }
    if ns.is_empty() {
        return Err(PathError::HeaderOnly {
            file: file.to_owned(),
            line: header_no,
        });
    }
    let t = ns
        .iter()
        .map(|&s| s.saturating_sub(ns[0]) as f64 * 1e-9)
        .collect();
    Ok(RawTrajectory { t, p, q })
}

/// Where the eight needed values sit in a line.
struct Layout {
    /// comma separated (else whitespace)
    comma: bool,
    /// timestamps are integer nanoseconds (else decimal seconds)
    time_in_ns: bool,
    /// field indices of t, px, py, pz, qw, qx, qy, qz (0-based)
    cols: [usize; 8],
    /// canonical names of those columns, for messages
    names: [&'static str; 8],
    /// lines must have at least this many fields
    expected_fields: usize,
    /// the first line is a sample, not a header
    header_is_data: bool,
}

const QUADGAIN_NAMES: [&str; 8] = ["t_s", "x", "y", "z", "qw", "qx", "qy", "qz"];
const ASL_NAMES: [&str; 8] = [
    "timestamp",
    "p_RS_R_x",
    "p_RS_R_y",
    "p_RS_R_z",
    "q_RS_w",
    "q_RS_x",
    "q_RS_y",
    "q_RS_z",
];
/// TUM names in our canonical order (t, p, w, x, y, z); the file order is t p x y z w.
const TUM_NAMES: [&str; 8] = ["timestamp", "tx", "ty", "tz", "qw", "qx", "qy", "qz"];
const TUM_STANDARD_COLS: [usize; 8] = [0, 1, 2, 3, 7, 4, 5, 6];
const ASL_FIELDS: usize = 17;

/// Header name normalisation: strip `#`, a trailing `[unit]` or `(unit)`, spaces; lower-case.
fn normalize(name: &str) -> String {
    let mut s = name.trim().trim_start_matches('#').trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if s.ends_with(close) {
            if let Some(i) = s.rfind(open) {
                s = s[..i].trim_end();
            }
        }
    }
    s.to_ascii_lowercase()
}

fn looks_numeric(fields: &[&str]) -> bool {
    !fields.is_empty() && fields.iter().all(|f| f.parse::<f64>().is_ok())
}

impl Layout {
    fn from_first_line(
        line: &str,
        line_no: usize,
        file: &str,
        format: Option<TrajectoryFormat>,
    ) -> Result<Self, PathError> {
        let trimmed = line.trim();
        let body = trimmed.trim_start_matches('#').trim();
        let comma_fields: Vec<&str> = body.split(',').map(str::trim).collect();
        let ws_fields: Vec<&str> = body.split_whitespace().collect();
        let unknown = || PathError::UnknownHeader {
            file: file.to_owned(),
            line: line_no,
            header: line.to_owned(),
        };

        let comma_names: Vec<String> = comma_fields.iter().map(|f| normalize(f)).collect();
        let is_comment = trimmed.starts_with('#');
        let tum_header = is_comment
            && !body.contains(',')
            && ws_fields
                .first()
                .is_some_and(|w| normalize(w).starts_with("timestamp"));
        let numeric_comma = !is_comment && comma_fields.len() > 1 && looks_numeric(&comma_fields);
        let numeric_ws = !is_comment && !body.contains(',') && looks_numeric(&ws_fields);

        let auto_detect = || {
            if body.contains(',')
                && comma_names
                    .iter()
                    .any(|n| n.starts_with("p_rs_r") || n.starts_with("q_rs"))
            {
                Some(TrajectoryFormat::EurocAsl)
            } else if body.contains(',')
                && !numeric_comma
                && (comma_names.iter().any(|n| n == "t_s")
                    || (comma_names.iter().any(|n| n == "qw")
                        && comma_names.iter().any(|n| n == "x")))
            {
                Some(TrajectoryFormat::QuadgainCsv)
            } else if tum_header || (numeric_ws && ws_fields.len() == 8) {
                Some(TrajectoryFormat::Tum)
            } else {
                None
            }
        };
        // the format was given but the line is not of it: say what it should look like and,
        // when another layout matches, which (never quote another layout's header as "expected")
        let mismatch = |asked: TrajectoryFormat| PathError::HeaderMismatch {
            file: file.to_owned(),
            line: line_no,
            format: asked,
            header: line.to_owned(),
            expected: match asked {
                TrajectoryFormat::Tum => {
                    "`# timestamp tx ty tz qx qy qz qw` or 8 space-separated numbers"
                }
                TrajectoryFormat::EurocAsl => {
                    "a comma-separated header such as `#timestamp [ns],p_RS_R_x [m],...`"
                }
                TrajectoryFormat::QuadgainCsv => "the comma-separated header `t_s,x,y,z,qw,qx,qy,qz`",
            },
            hint: match auto_detect() {
                Some(other) if other != asked => {
                    format!("; it looks like {other}: give that format, or none to detect it")
                }
                _ => String::new(),
            },
        };
        let detected = match format {
            Some(f) => f,
            None => auto_detect().ok_or_else(unknown)?,
        };

        match detected {
            TrajectoryFormat::Tum => {
                if numeric_ws {
                    return Ok(Self::standard(
                        false,
                        false,
                        TUM_STANDARD_COLS,
                        TUM_NAMES,
                        8,
                        true,
                    ));
                }
                if !tum_header {
                    // a free-form comment line: standard TUM column order
                    if is_comment {
                        return Ok(Self::standard(
                            false,
                            false,
                            TUM_STANDARD_COLS,
                            TUM_NAMES,
                            8,
                            false,
                        ));
                    }
                    return Err(mismatch(detected));
                }
                let names: Vec<String> = ws_fields.iter().map(|f| normalize(f)).collect();
                let aliases: [&[&str]; 8] = [
                    &["timestamp", "time", "t"],
                    &["tx", "x"],
                    &["ty", "y"],
                    &["tz", "z"],
                    &["qw"],
                    &["qx"],
                    &["qy"],
                    &["qz"],
                ];
                let cols = find_columns(
                    &names,
                    &aliases,
                    &TUM_NAMES,
                    TrajectoryFormat::Tum,
                    file,
                    line_no,
                    line,
                )?;
                Ok(Self::standard(
                    false,
                    false,
                    cols,
                    TUM_NAMES,
                    names.len(),
                    false,
                ))
            }
            TrajectoryFormat::EurocAsl | TrajectoryFormat::QuadgainCsv => {
                let asl = detected == TrajectoryFormat::EurocAsl;
                let names = if asl { ASL_NAMES } else { QUADGAIN_NAMES };
                if numeric_comma {
                    let cols = [0, 1, 2, 3, 4, 5, 6, 7];
                    let expected = if asl {
                        ASL_FIELDS.min(comma_fields.len()).max(8)
                    } else {
                        8
                    };
                    return Ok(Self::standard(true, asl, cols, names, expected, true));
                }
                if !body.contains(',') {
                    return Err(mismatch(detected));
                }
                let lower: Vec<String> = names.iter().map(|n| n.to_ascii_lowercase()).collect();
                let aliases_owned: Vec<Vec<&str>> = lower
                    .iter()
                    .enumerate()
                    .map(|(k, n)| {
                        if k == 0 {
                            vec![n.as_str(), "t_s", "timestamp", "time", "t"]
                        } else {
                            vec![n.as_str()]
                        }
                    })
                    .collect();
                let aliases: Vec<&[&str]> = aliases_owned.iter().map(Vec::as_slice).collect();
                let cols = find_columns(
                    &comma_names,
                    &aliases,
                    &names,
                    detected,
                    file,
                    line_no,
                    line,
                )?;
                Ok(Self::standard(
                    true,
                    asl,
                    cols,
                    names,
                    comma_fields.len(),
                    false,
                ))
            }
        }
    }

    fn standard(
        comma: bool,
        time_in_ns: bool,
        cols: [usize; 8],
        names: [&'static str; 8],
        expected_fields: usize,
        header_is_data: bool,
    ) -> Self {
        let needed = cols.iter().max().map_or(0, |m| m + 1);
        Self {
            comma,
            time_in_ns,
            cols,
            names,
            expected_fields: expected_fields.max(needed),
            header_is_data,
        }
    }
}

fn find_columns(
    names: &[String],
    aliases: &[&[&str]],
    canonical: &[&'static str; 8],
    format: TrajectoryFormat,
    file: &str,
    line_no: usize,
    header: &str,
) -> Result<[usize; 8], PathError> {
    let index: HashMap<&str, usize> = names
        .iter()
        .enumerate()
        .rev()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    let mut cols = [0usize; 8];
    for (k, al) in aliases.iter().enumerate() {
        cols[k] = al
            .iter()
            .find_map(|a| index.get(a).copied())
            .ok_or_else(|| PathError::MissingColumn {
                file: file.to_owned(),
                line: line_no,
                column: canonical[k].to_owned(),
                format,
                header: header.to_owned(),
            })?;
    }
    Ok(cols)
}

/// Why a field failed to parse.
#[derive(Clone, Copy)]
enum FieldFault {
    Unparsable,
    NotFinite,
    /// an ASL timestamp with a fraction or exponent
    NotNanoseconds,
    /// a timestamp outside the 64-bit nanosecond range
    OutOfRange,
}

fn field_error(
    kind: FieldFault,
    file: &str,
    line: usize,
    col0: usize,
    field: &str,
    text: &str,
) -> PathError {
    let (file, field, text, column) =
        (file.to_owned(), field.to_owned(), text.to_owned(), col0 + 1);
    match kind {
        FieldFault::Unparsable => PathError::BadNumber {
            file,
            line,
            column,
            field,
            text,
        },
        FieldFault::NotFinite => PathError::NonFinite {
            file,
            line,
            column,
            field,
            text,
        },
        FieldFault::NotNanoseconds => PathError::TimestampNotNanoseconds {
            file,
            line,
            column,
            field,
            text,
        },
        FieldFault::OutOfRange => PathError::TimestampOutOfRange {
            file,
            line,
            column,
            field,
            text,
        },
    }
}

fn parse_f64(s: &str) -> Result<f64, FieldFault> {
    let v: f64 = s.parse().map_err(|_| FieldFault::Unparsable)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldFault::NotFinite)
    }
}

/// Parses a timestamp into integer nanoseconds: integer ns when `in_ns` (EuRoC ASL: a
/// fraction or exponent is [`FieldFault::NotNanoseconds`]), else decimal seconds. Plain
/// decimals are parsed exactly (digits after the 9th decimal are rounded); other forms
/// (exponents) go through `f64`. The result must fit an `i64` (about ±292 years), else
/// [`FieldFault::OutOfRange`].
fn parse_time_ns(s: &str, in_ns: bool) -> Result<i128, FieldFault> {
    let range = |v: i128| {
        if i64::try_from(v).is_ok() {
            Ok(v)
        } else {
            Err(FieldFault::OutOfRange)
        }
    };
    let (neg, digits) = match s.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (int_part, frac_part) = digits.split_once('.').unwrap_or((digits, ""));
    let plain = !(int_part.is_empty() && frac_part.is_empty())
        && int_part.bytes().all(|b| b.is_ascii_digit())
        && frac_part.bytes().all(|b| b.is_ascii_digit());
    if in_ns {
        if !plain {
            // not a decimal number at all: unparsable, NaN/inf, or an exponent form
            parse_f64(s)?;
            return Err(FieldFault::NotNanoseconds);
        }
        if frac_part.bytes().any(|b| b != b'0') {
            return Err(FieldFault::NotNanoseconds);
        }
        if int_part.len() > 20 {
            return Err(FieldFault::OutOfRange);
        }
        let v: i128 = int_part.parse().map_err(|_| FieldFault::Unparsable)?;
        return range(if neg { -v } else { v });
    }
    if plain {
        if int_part.len() > 20 {
            return Err(FieldFault::OutOfRange);
        }
        let whole: i128 = if int_part.is_empty() {
            0
        } else {
            int_part.parse().map_err(|_| FieldFault::Unparsable)?
        };
        let mut frac: i128 = 0;
        for (k, b) in frac_part.bytes().enumerate() {
            let d = i128::from(b - b'0');
            if k < 9 {
                frac = frac * 10 + d;
            } else if k == 9 && d >= 5 {
                frac += 1;
            }
        }
        let kept = frac_part.len().min(9) as u32;
        let frac_ns = if frac_part.len() > 9 {
            frac
        } else {
            frac * 10_i128.pow(9 - kept)
        };
        let total = whole * 1_000_000_000 + frac_ns;
        return range(if neg { -total } else { total });
    }
    let v = parse_f64(s)? * 1e9;
    if v.abs() >= 9.2e18 {
        return Err(FieldFault::OutOfRange);
    }
    Ok(v.round() as i128)
}
