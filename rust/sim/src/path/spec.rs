//! Serialisable path descriptions (used by scenario files) and [`PathSpec::build`].
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::builtin::builtin_trajectory;
use super::error::PathError;
use super::load::load_trajectory;
use super::reference::{Path, Shape};
use crate::limits::{MAX_COORDINATE_M, MAX_DURATION_S, MAX_REFERENCE_SPEED_MPS, MAX_SAMPLE_SPEED_MPS};

/// Which layout a trajectory file is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryFormat {
    /// quadgain's CSV: header `t_s,x,y,z,qw,qx,qy,qz` (seconds, metres, Hamilton scalar-first)
    QuadgainCsv,
    /// EuRoC ASL `state_groundtruth_estimate0/data.csv` (ns timestamps, `p_RS_R`, `q_RS` w-first, ...)
    EurocAsl,
    /// TUM: `timestamp tx ty tz qx qy qz qw`, space separated, seconds, scalar-last
    Tum,
}

impl std::fmt::Display for TrajectoryFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::QuadgainCsv => "quadgain CSV",
            Self::EurocAsl => "EuRoC ASL",
            Self::Tum => "TUM",
        })
    }
}

/// Which body axis of a recorded attitude gives the vehicle heading (yaw is the azimuth of its
/// horizontal projection).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadingAxis {
    /// the body z axis: right for EuRoC, whose body frame is the VI-sensor IMU frame with z
    /// pointing forward (15-25 degrees below horizontal) and x roughly up
    #[default]
    BodyZ,
    /// the body x axis: right for conventional FLU / FRD vehicle body frames
    BodyX,
}

/// What to fly. Positions in the world frame (z up), metres; times in seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathSpec {
    /// One of the five EuRoC MAV sequences shipped with quadgain, by name (e.g. `V1_02_medium`).
    Euroc {
        /// sequence name
        sequence: String,
    },
    /// A trajectory file on disk.
    File {
        /// file path
        path: String,
        /// layout; detected from the header when absent
        #[serde(default)]
        format: Option<TrajectoryFormat>,
    },
    /// Hold one position.
    Hover {
        /// position to hold, m
        position: [f64; 3],
        /// duration, s
        duration_s: f64,
    },
    /// A position step from `start` to `end` at `step_time_s` (for rise and settling time).
    Step {
        /// position before the step, m
        start: [f64; 3],
        /// position after the step, m
        end: [f64; 3],
        /// time of the step, s
        step_time_s: f64,
        /// duration, s
        duration_s: f64,
    },
    /// A horizontal circle flown at constant speed, starting at `center + (radius, 0, 0)`.
    Circle {
        /// centre, m
        center: [f64; 3],
        /// radius, m
        radius_m: f64,
        /// tangential speed, m/s
        speed_mps: f64,
        /// duration, s
        duration_s: f64,
    },
    /// A horizontal figure-eight (lemniscate of Gerono) of half-width `half_width_m`.
    Lemniscate {
        /// centre, m
        center: [f64; 3],
        /// half-width along x, m (the y half-width is half of it)
        half_width_m: f64,
        /// period of one figure-eight, s
        period_s: f64,
        /// duration, s
        duration_s: f64,
    },
    /// A climbing circle.
    Helix {
        /// centre of the bottom circle, m
        center: [f64; 3],
        /// radius, m
        radius_m: f64,
        /// tangential speed, m/s
        speed_mps: f64,
        /// vertical speed, m/s
        climb_mps: f64,
        /// duration, s
        duration_s: f64,
    },
}

/// How a recorded trajectory is turned into a reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathOptions {
    /// playback speed factor: 2.0 flies the path twice as fast (duration halves), dimensionless
    pub time_scale: f64,
    /// trim the resting / hand-carried segments at the start and end of recorded paths
    pub trim: bool,
    /// smoothing time constant of recorded positions and headings before differentiation, s:
    /// the half-width `w` of the equivalent centred moving average (±w), implemented as a
    /// zero-phase Gaussian of the same variance, σ = w/√3; 0 disables smoothing
    pub smoothing_s: f64,
    /// body axis whose horizontal projection defines the yaw of recorded paths
    pub heading_axis: HeadingAxis,
}

/// Largest accepted [`PathOptions::smoothing_s`], s.
pub const MAX_SMOOTHING_S: f64 = 10.0;

impl Default for PathOptions {
    fn default() -> Self {
        Self {
            time_scale: 1.0,
            trim: true,
            smoothing_s: 0.25,
            heading_axis: HeadingAxis::BodyZ,
        }
    }
}

impl PathOptions {
    /// Checks the ranges: `time_scale` finite and > 0; `smoothing_s` finite, in `[0, 10]` s.
    ///
    /// ## Errors
    /// [`PathError::InvalidOption`] naming the field.
    pub fn validate(&self) -> Result<(), PathError> {
        if !(self.time_scale.is_finite() && self.time_scale > 0.0) {
            return Err(PathError::InvalidOption {
                field: "time_scale",
                value: self.time_scale,
                reason: "must be finite and > 0",
            });
        }
        if !(self.smoothing_s.is_finite() && (0.0..=MAX_SMOOTHING_S).contains(&self.smoothing_s)) {
            return Err(PathError::InvalidOption {
                field: "smoothing_s",
                value: self.smoothing_s,
                reason: "must be finite and within [0, 10] s",
            });
        }
        Ok(())
    }
}

impl PathSpec {
    /// Checks the options and, for synthetic paths, every parameter, without reading any
    /// file: coordinates finite and within [`MAX_COORDINATE_M`], radii and half-widths
    /// positive and within it, speeds finite and within [`MAX_SAMPLE_SPEED_MPS`] (and within
    /// [`MAX_REFERENCE_SPEED_MPS`] as flown, after `time_scale`), and the
    /// flown duration `duration_s / time_scale` positive and at most [`MAX_DURATION_S`].
    /// [`PathSpec::build`] runs it first; scenario validation runs it so that a scenario
    /// file's error names the file.
    ///
    /// ## Errors
    /// [`PathError::InvalidOption`] or [`PathError::InvalidSpec`] naming the field.
    pub fn validate(&self, opts: &PathOptions) -> Result<(), PathError> {
        opts.validate()?;
        let s = opts.time_scale;
        match self {
            PathSpec::Euroc { .. } | PathSpec::File { .. } => Ok(()),
            PathSpec::Hover {
                position,
                duration_s,
            } => {
                point("hover", "position", position)?;
                duration("hover", *duration_s, s)
            }
            PathSpec::Step {
                start,
                end,
                step_time_s,
                duration_s,
            } => {
                let kind = "step";
                point(kind, "start", start)?;
                point(kind, "end", end)?;
                duration(kind, *duration_s, s)?;
                if step_time_s.is_finite() && (0.0..=*duration_s).contains(step_time_s) {
                    Ok(())
                } else {
                    Err(invalid(
                        kind,
                        "step_time_s",
                        *step_time_s,
                        "must be finite and within [0, duration_s]",
                    ))
                }
            }
            PathSpec::Circle {
                center,
                radius_m,
                speed_mps,
                duration_s,
            } => {
                let kind = "circle";
                point(kind, "center", center)?;
                length(kind, "radius_m", *radius_m)?;
                speed(kind, "speed_mps", *speed_mps)?;
                flown_speed(kind, "speed_mps", speed_mps.abs(), s)?;
                duration(kind, *duration_s, s)
            }
            PathSpec::Lemniscate {
                center,
                half_width_m,
                period_s,
                duration_s,
            } => {
                let kind = "lemniscate";
                point(kind, "center", center)?;
                length(kind, "half_width_m", *half_width_m)?;
                positive(kind, "period_s", *period_s)?;
                // v = a w (cos wt, cos 2wt): fastest, sqrt(2) a w, at the crossing
                flown_speed(kind, "period_s", std::f64::consts::SQRT_2 * half_width_m * std::f64::consts::TAU / period_s, s)?;
                duration(kind, *duration_s, s)
            }
            PathSpec::Helix {
                center,
                radius_m,
                speed_mps,
                climb_mps,
                duration_s,
            } => {
                let kind = "helix";
                point(kind, "center", center)?;
                length(kind, "radius_m", *radius_m)?;
                speed(kind, "speed_mps", *speed_mps)?;
                speed(kind, "climb_mps", *climb_mps)?;
                flown_speed(kind, "speed_mps", speed_mps.hypot(*climb_mps), s)?;
                duration(kind, *duration_s, s)
            }
        }
    }

    /// Builds the time-parameterised reference.
    ///
    /// Recorded paths (`Euroc`, `File`) go through sign fixing, resampling, trimming (when
    /// `opts.trim`), smoothing and a C2 spline fit; synthetic paths are analytic. All are then
    /// time-scaled by `opts.time_scale` (`trim`, `smoothing_s` and `heading_axis` only affect
    /// recorded paths). No path lasts more than [`MAX_DURATION_S`] as flown.
    ///
    /// ## Errors
    /// Those of [`PathSpec::validate`], [`PathError::UnknownSequence`], the loader errors of
    /// [`load_trajectory`](super::load_trajectory), [`PathError::TooShort`] and
    /// [`PathError::FlownTooLong`], [`PathError::FlownTooFast`] (a reference faster than
    /// [`MAX_REFERENCE_SPEED_MPS`] as flown, e.g. after a huge `time_scale`).
    pub fn build(&self, opts: &PathOptions) -> Result<Path, PathError> {
        let path = self.build_unchecked(opts)?;
        let v = path.info().max_speed_mps;
        if !(v.is_finite() && v <= MAX_REFERENCE_SPEED_MPS) {
            return Err(PathError::FlownTooFast { speed_mps: v, time_scale: opts.time_scale, limit_mps: MAX_REFERENCE_SPEED_MPS });
        }
        Ok(path)
    }

    fn build_unchecked(&self, opts: &PathOptions) -> Result<Path, PathError> {
        self.validate(opts)?;
        let s = opts.time_scale;
        let v3 = |p: &[f64; 3]| Vector3::new(p[0], p[1], p[2]);
        let recorded = |raw: &super::RawTrajectory, file: &str| {
            let path = Path::from_trajectory(raw, opts, file)?;
            if path.duration() > MAX_DURATION_S {
                return Err(PathError::FlownTooLong {
                    file: file.to_owned(),
                    duration_s: path.duration(),
                    time_scale: s,
                    limit_s: MAX_DURATION_S,
                });
            }
            Ok(path)
        };
        match self {
            PathSpec::Euroc { sequence } => {
                let raw = builtin_trajectory(sequence)?;
                recorded(&raw, &format!("builtin:{sequence}.csv"))
            }
            PathSpec::File { path, format } => {
                let raw = load_trajectory(std::path::Path::new(path), *format)?;
                recorded(&raw, path)
            }
            PathSpec::Hover {
                position,
                duration_s,
            } => Ok(Path::from_shape(
                Shape::Hover { p: v3(position) },
                *duration_s,
                s,
            )),
            PathSpec::Step {
                start,
                end,
                step_time_s,
                duration_s,
            } => Ok(Path::from_shape(
                Shape::Step {
                    start: v3(start),
                    end: v3(end),
                    t_step: *step_time_s,
                },
                *duration_s,
                s,
            )),
            PathSpec::Circle {
                center,
                radius_m,
                speed_mps,
                duration_s,
            } => Ok(Path::from_shape(
                Shape::Circle {
                    center: v3(center),
                    radius: *radius_m,
                    omega: speed_mps / radius_m,
                },
                *duration_s,
                s,
            )),
            PathSpec::Lemniscate {
                center,
                half_width_m,
                period_s,
                duration_s,
            } => Ok(Path::from_shape(
                Shape::Lemniscate {
                    center: v3(center),
                    half_width: *half_width_m,
                    omega: std::f64::consts::TAU / period_s,
                },
                *duration_s,
                s,
            )),
            PathSpec::Helix {
                center,
                radius_m,
                speed_mps,
                climb_mps,
                duration_s,
            } => {
                let shape = Shape::Helix {
                    center: v3(center),
                    radius: *radius_m,
                    omega: speed_mps / radius_m,
                    climb: *climb_mps,
                };
                Ok(Path::from_shape(shape, *duration_s, s))
            }
        }
    }
}

fn invalid(kind: &'static str, field: &'static str, value: f64, reason: &'static str) -> PathError {
    PathError::InvalidSpec {
        kind,
        field,
        value,
        reason,
    }
}

fn positive(kind: &'static str, field: &'static str, v: f64) -> Result<(), PathError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(kind, field, v, "must be finite and > 0"))
    }
}

/// A radius or half-width: positive and at most [`MAX_COORDINATE_M`].
fn length(kind: &'static str, field: &'static str, v: f64) -> Result<(), PathError> {
    if v.is_finite() && v > 0.0 && v <= MAX_COORDINATE_M {
        Ok(())
    } else {
        Err(invalid(kind, field, v, "must be finite, > 0 and at most 10000 m (MAX_COORDINATE_M)"))
    }
}

fn speed(kind: &'static str, field: &'static str, v: f64) -> Result<(), PathError> {
    if v.is_finite() && v.abs() <= MAX_SAMPLE_SPEED_MPS {
        Ok(())
    } else {
        Err(invalid(kind, field, v, "must be finite with |v| at most 50 m/s (MAX_SAMPLE_SPEED_MPS)"))
    }
}

/// A synthetic path's fastest reference speed `v` (base time), at most
/// [`MAX_REFERENCE_SPEED_MPS`] once flown at `time_scale`.
fn flown_speed(kind: &'static str, field: &'static str, v: f64, time_scale: f64) -> Result<(), PathError> {
    if (v * time_scale).is_finite() && v * time_scale <= MAX_REFERENCE_SPEED_MPS {
        Ok(())
    } else {
        Err(invalid(
            kind,
            field,
            v * time_scale,
            "gives a reference faster than 50 m/s as flown, i.e. times time_scale (MAX_REFERENCE_SPEED_MPS)",
        ))
    }
}

/// The base duration `v`: positive, and at most [`MAX_DURATION_S`] once flown at `time_scale`.
fn duration(kind: &'static str, v: f64, time_scale: f64) -> Result<(), PathError> {
    if v.is_finite() && v > 0.0 && v / time_scale <= MAX_DURATION_S {
        Ok(())
    } else {
        Err(invalid(
            kind,
            "duration_s",
            v,
            "must be finite, > 0 and at most 3600 s as flown, i.e. duration_s / time_scale (MAX_DURATION_S)",
        ))
    }
}

fn point(kind: &'static str, field: &'static str, p: &[f64; 3]) -> Result<(), PathError> {
    match p.iter().find(|x| !(x.is_finite() && x.abs() <= MAX_COORDINATE_M)) {
        Some(&bad) => Err(invalid(
            kind,
            field,
            bad,
            "every coordinate must be finite and within ±10000 m (MAX_COORDINATE_M)",
        )),
        None => Ok(()),
    }
}
