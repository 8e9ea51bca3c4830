//! The time-parameterised reference: [`Path`], [`Reference`], [`PathInfo`].
use std::sync::Arc;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::error::PathError;
use super::load::RawTrajectory;
use super::process::process;
use super::spec::PathOptions;
use super::spline::UniformSpline;

/// The reference at one instant. World frame, z up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Reference {
    /// position, m
    pub p: Vector3<f64>,
    /// velocity, m/s
    pub v: Vector3<f64>,
    /// acceleration, m/s²
    pub a: Vector3<f64>,
    /// yaw (heading about world z, from +x towards +y), rad; unwrapped, so it may leave (-pi, pi]
    pub yaw: f64,
    /// yaw rate, rad/s
    pub yaw_rate: f64,
}

impl Reference {
    /// The same pose with zero velocity, acceleration and yaw rate (a held end point).
    #[must_use]
    pub fn held(self) -> Self {
        Self {
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            yaw_rate: 0.0,
            ..self
        }
    }
}

/// Summary of a path **as it will be flown** (after trimming, smoothing and time scaling).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathInfo {
    /// duration of the flown path, s
    pub duration_s: f64,
    /// length of the flown path (polyline through `samples` points), m
    pub path_length_m: f64,
    /// recorded paths: spline knots of the resampled grid; synthetic paths: the number of
    /// uniformly spaced evaluation points the statistics were computed on
    pub samples: usize,
    /// smallest x, y, z reached, m
    pub bbox_min: [f64; 3],
    /// largest x, y, z reached, m
    pub bbox_max: [f64; 3],
    /// largest reference speed |v|, m/s
    pub max_speed_mps: f64,
}

/// A reference path: position, velocity, acceleration, yaw and yaw rate as functions of time.
///
/// Cloning is cheap (a recorded path shares its spline through an `Arc`). [`Path::sample`]
/// is O(1) and allocation-free.
#[derive(Debug, Clone)]
pub struct Path {
    shape: Shape,
    /// playback speed factor: flown time t maps to base time `time_scale * t`
    time_scale: f64,
    /// duration in base (unscaled) time, s
    base_duration: f64,
    start_hold: Reference,
    end_hold: Reference,
    info: PathInfo,
}

/// The unscaled shape.
#[derive(Debug, Clone)]
pub(crate) enum Shape {
    /// spline of [x, y, z, yaw] over base time
    Recorded(Arc<UniformSpline<4>>),
    /// constant position
    Hover { p: Vector3<f64> },
    /// discontinuous step at `t_step`
    Step {
        start: Vector3<f64>,
        end: Vector3<f64>,
        t_step: f64,
    },
    /// horizontal circle, angular rate `omega` (rad/s, sign gives the direction)
    Circle {
        center: Vector3<f64>,
        radius: f64,
        omega: f64,
    },
    /// lemniscate of Gerono, half-width `half_width`, angular rate `omega`
    Lemniscate {
        center: Vector3<f64>,
        half_width: f64,
        omega: f64,
    },
    /// climbing circle
    Helix {
        center: Vector3<f64>,
        radius: f64,
        omega: f64,
        climb: f64,
    },
}

impl Shape {
    /// Unscaled reference at base time `tb` in `[0, base_duration]`.
    fn eval(&self, tb: f64) -> Reference {
        let z = Vector3::zeros();
        match self {
            Shape::Recorded(s) => {
                let (p, v, a) = s.eval(tb);
                Reference {
                    p: Vector3::new(p[0], p[1], p[2]),
                    v: Vector3::new(v[0], v[1], v[2]),
                    a: Vector3::new(a[0], a[1], a[2]),
                    yaw: p[3],
                    yaw_rate: v[3],
                }
            }
            Shape::Hover { p } => Reference {
                p: *p,
                v: z,
                a: z,
                yaw: 0.0,
                yaw_rate: 0.0,
            },
            Shape::Step { start, end, t_step } => {
                let p = if tb < *t_step { *start } else { *end };
                Reference {
                    p,
                    v: z,
                    a: z,
                    yaw: 0.0,
                    yaw_rate: 0.0,
                }
            }
            Shape::Circle {
                center,
                radius,
                omega,
            } => circle(center, *radius, *omega, 0.0, tb),
            Shape::Helix {
                center,
                radius,
                omega,
                climb,
            } => circle(center, *radius, *omega, *climb, tb),
            Shape::Lemniscate {
                center,
                half_width,
                omega,
            } => {
                let (s1, c1) = (omega * tb).sin_cos();
                let (s2, c2) = (2.0 * omega * tb).sin_cos();
                let (aw, w2) = (half_width * omega, omega * omega);
                Reference {
                    p: center + Vector3::new(half_width * s1, 0.5 * half_width * s2, 0.0),
                    v: Vector3::new(aw * c1, aw * c2, 0.0),
                    a: Vector3::new(-half_width * w2 * s1, -2.0 * half_width * w2 * s2, 0.0),
                    yaw: 0.0,
                    yaw_rate: 0.0,
                }
            }
        }
    }
}

fn circle(center: &Vector3<f64>, r: f64, w: f64, climb: f64, tb: f64) -> Reference {
    let (s, c) = (w * tb).sin_cos();
    Reference {
        p: center + Vector3::new(r * c, r * s, climb * tb),
        v: Vector3::new(-r * w * s, r * w * c, climb),
        a: Vector3::new(-r * w * w * c, -r * w * w * s, 0.0),
        yaw: 0.0,
        yaw_rate: 0.0,
    }
}

/// Fewest evaluation points for the statistics of a synthetic path.
const SYNTHETIC_MIN_POINTS: usize = 1001;
/// Evaluation rate for the statistics of a synthetic path, Hz.
const SYNTHETIC_STATS_HZ: f64 = 200.0;

impl Path {
    /// Builds a path from an analytic shape over `[0, base_duration]` base seconds.
    pub(crate) fn from_shape(shape: Shape, base_duration: f64, time_scale: f64) -> Self {
        let points =
            ((base_duration * SYNTHETIC_STATS_HZ).ceil() as usize + 1).max(SYNTHETIC_MIN_POINTS);
        let step = base_duration / (points - 1) as f64;
        let mut stats = Stats::new();
        for k in 0..points {
            let r = shape.eval(k as f64 * step);
            stats.add(&r.p, r.v.norm());
        }
        Self::assemble(shape, base_duration, time_scale, stats.finish(points))
    }

    /// Builds a recorded path: sign fix, resampling, trimming, smoothing and spline fit
    /// (the rules are in the [`crate::path`] docs). `file` names the source in errors.
    ///
    /// ## Errors
    /// [`PathError::InvalidOption`] for bad `opts`; [`PathError::InvalidTrajectory`] when `raw`
    /// is inconsistent (lengths, non-finite values, times not strictly increasing);
    /// [`PathError::TooShort`] when fewer than 4 samples (or 4 grid knots after trimming)
    /// remain; [`PathError::TooLong`] when the grid would exceed [`MAX_KNOTS`](super::MAX_KNOTS).
    pub fn from_trajectory(
        raw: &RawTrajectory,
        opts: &PathOptions,
        file: &str,
    ) -> Result<Self, PathError> {
        opts.validate()?;
        let spline = process(raw, opts, file)?;
        let mut stats = Stats::new();
        let h = spline.step();
        for (k, y) in spline.knots().iter().enumerate() {
            let t = k as f64 * h;
            let speed_at = |t: f64| {
                let (_, v, _) = spline.eval(t);
                Vector3::new(v[0], v[1], v[2]).norm()
            };
            stats.add(&Vector3::new(y[0], y[1], y[2]), speed_at(t));
            if k + 1 < spline.knots().len() {
                stats.speed(speed_at(t + 0.5 * h));
            }
        }
        let samples = spline.knots().len();
        let base_duration = spline.end_time();
        Ok(Self::assemble(
            Shape::Recorded(Arc::new(spline)),
            base_duration,
            opts.time_scale,
            stats.finish(samples),
        ))
    }

    fn assemble(shape: Shape, base_duration: f64, time_scale: f64, base_info: PathInfo) -> Self {
        let start_hold = shape.eval(0.0).held();
        let end_hold = shape.eval(base_duration).held();
        let info = PathInfo {
            duration_s: base_duration / time_scale,
            max_speed_mps: base_info.max_speed_mps * time_scale,
            ..base_info
        };
        Self {
            shape,
            time_scale,
            base_duration,
            start_hold,
            end_hold,
            info,
        }
    }

    /// The reference at flown time `t`, s.
    ///
    /// Inside `[0, duration]` this is the path (velocity scaled by `time_scale`, acceleration
    /// by its square). Before 0 (and for NaN) it is the start pose, after `duration` the end
    /// pose, both with zero velocity, acceleration and yaw rate. O(1), allocation-free.
    #[must_use]
    pub fn sample(&self, t: f64) -> Reference {
        if t.is_nan() || t < 0.0 {
            return self.start_hold;
        }
        if t > self.duration() {
            return self.end_hold;
        }
        let s = self.time_scale;
        let tb = (t * s).min(self.base_duration);
        let r = self.shape.eval(tb);
        Reference {
            v: r.v * s,
            a: r.a * (s * s),
            yaw_rate: r.yaw_rate * s,
            ..r
        }
    }

    /// Duration of the flown path, s (`base duration / time_scale`).
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.info.duration_s
    }

    /// The reference at t = 0 (with the path's own velocity there, which is non-zero e.g. for a
    /// circle; recorded paths start at rest to within the trimming threshold).
    #[must_use]
    pub fn start(&self) -> Reference {
        self.sample(0.0)
    }

    /// The playback speed factor this path was built with, dimensionless.
    #[must_use]
    pub fn time_scale(&self) -> f64 {
        self.time_scale
    }

    /// Summary of the path as flown (computed once at build time).
    #[must_use]
    pub fn info(&self) -> PathInfo {
        self.info
    }
}

/// Accumulates bounding box, polyline length and max speed.
struct Stats {
    min: [f64; 3],
    max: [f64; 3],
    length: f64,
    max_speed: f64,
    prev: Option<Vector3<f64>>,
}

impl Stats {
    fn new() -> Self {
        Self {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
            length: 0.0,
            max_speed: 0.0,
            prev: None,
        }
    }

    fn add(&mut self, p: &Vector3<f64>, speed: f64) {
        for i in 0..3 {
            self.min[i] = self.min[i].min(p[i]);
            self.max[i] = self.max[i].max(p[i]);
        }
        if let Some(q) = self.prev {
            self.length += (p - q).norm();
        }
        self.prev = Some(*p);
        self.speed(speed);
    }

    fn speed(&mut self, s: f64) {
        self.max_speed = self.max_speed.max(s);
    }

    fn finish(self, samples: usize) -> PathInfo {
        PathInfo {
            duration_s: 0.0,
            path_length_m: self.length,
            samples,
            bbox_min: self.min,
            bbox_max: self.max,
            max_speed_mps: self.max_speed,
        }
    }
}
