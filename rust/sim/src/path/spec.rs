//! Serialisable path descriptions (used by scenario files).
use serde::{Deserialize, Serialize};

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
    /// smoothing time constant applied to recorded positions before differentiation, s
    pub smoothing_s: f64,
}

impl Default for PathOptions {
    fn default() -> Self {
        Self { time_scale: 1.0, trim: true, smoothing_s: 0.25 }
    }
}
