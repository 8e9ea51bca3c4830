//! Reference paths: what the vehicle is asked to fly.
//!
//! A [`PathSpec`] is the serialisable description (a shipped EuRoC sequence, a trajectory
//! file, or a synthetic shape); building it gives a time-parameterised reference.

mod spec;

pub use spec::{PathOptions, PathSpec, TrajectoryFormat};
