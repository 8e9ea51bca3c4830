//! Reference paths: what the vehicle is asked to fly.
//!
//! A [`PathSpec`] is the serialisable description (a shipped EuRoC sequence, a trajectory
//! file, or a synthetic shape); [`PathSpec::build`] turns it into a [`Path`], whose
//! [`Path::sample`] gives the [`Reference`] `p, v, a, yaw, yaw_rate` at any time in O(1)
//! without allocating. `docs/PATHS.md` has the same material with the frames in more detail.
//!
//! ```
//! use quadgain_sim::path::{PathOptions, PathSpec};
//!
//! let spec = PathSpec::Euroc { sequence: "V1_02_medium".into() };
//! let path = spec.build(&PathOptions::default()).unwrap();
//! let r = path.sample(10.0); // p [m], v [m/s], a [m/s²], yaw [rad], yaw_rate [rad/s]
//! assert!(r.v.norm() < 2.5);
//! assert!((path.info().duration_s - path.duration()).abs() < 1e-12);
//! // outside [0, duration] the end points are held at rest
//! assert_eq!(path.sample(1e6).v.norm(), 0.0);
//! ```
//!
//! # Frames and units
//!
//! World frame: z up, metres, seconds, radians. For EuRoC this is the ground-truth frame R
//! (Vicon / Leica), whose origin is arbitrary. Recorded attitudes are Hamilton unit
//! quaternions `q` rotating body vectors into the world (`q_RS` for EuRoC, S = IMU frame).
//! Our CSV writes them scalar first (`qw,qx,qy,qz`), TUM scalar last.
//!
//! # Recorded paths (EuRoC, files)
//!
//! 1. **Loading** ([`parse_trajectory`]): times become seconds since the first sample.
//! 2. **Sign continuity**: `q_i <- -q_i` whenever `q_{i-1} . q_i < 0`
//!    ([`RawTrajectory::make_quaternions_continuous`]).
//! 3. **Resampling** onto a uniform grid `t_k = k h`, `h` = median sample spacing clamped to
//!    `[0.005, 0.05]` s: positions by linear interpolation, quaternions by normalised linear
//!    interpolation (valid because of step 2).
//! 4. **Heading vector**: `h_k` = horizontal (x, y) part of `R(q_k) e`, with `e` the body z
//!    axis by default ([`HeadingAxis::BodyZ`]: the EuRoC IMU z axis points forward, its x axis
//!    roughly up) or the body x axis.
//! 5. **Trimming** (when [`PathOptions::trim`]): speed `|p(t+h) - p(t-h)| / 2h` of the positions
//!    smoothed with a Gaussian of 0.25 s (fixed, independent of `smoothing_s`). A *rest* is a
//!    run of knots with speed < 0.05 m/s lasting at least 1 s. The flown part starts 0.5 s
//!    before the end of the last rest that ends within the first 40% of the recording (the
//!    hand-carried start and the pre-take-off rest of the MH sequences, the pre-take-off rest of
//!    V1/V2), and ends 0.5 s after the start of the first rest that starts in the last 40%
//!    (the post-landing rest). Without such a rest nothing is cut at that end. Sequences that
//!    end still moving (up to 0.37 m/s, see SOURCES.md) therefore end with a velocity step
//!    to the held end point.
//! 6. **Smoothing**: a zero-phase Gaussian filter `x̃_k = Σ_j w_j x_{k+j}`,
//!    `w_j ∝ exp(-(j h)² / 2σ²)`, `|j h| ≤ 4σ`, with `σ = w / √3` where
//!    `w` = [`PathOptions::smoothing_s`]: the Gaussian has the variance of a centred moving
//!    average over `±w` (so the default 0.25 s matches the "±0.25 s" speeds of SOURCES.md),
//!    applied to positions
//!    and to the heading vector over the whole recording before cutting, so the cut ends
//!    have no edge effect; the recording's own ends use odd reflection
//!    (`x_{-j} = 2 x_0 - x_j`). Its frequency response is `exp(-(2π f σ)²/2)`: -3 dB at
//!    `f ≈ 0.187/σ` (1.3 Hz for the default `w` = 0.25 s).
//! 7. **Yaw** `ψ_k = atan2(h̃_y, h̃_x)`, unwrapped (consecutive jumps taken modulo 2π).
//! 8. **Spline**: a natural cubic spline through `(x, y, z, ψ)` at the cut knots, time
//!    shifted so the flown path starts at t = 0. `p`, `v = ṗ`, `a = p̈` and `ψ`, `ψ̇` are the
//!    spline and its derivatives, continuous (C2).
//!
//! # Synthetic paths (analytic, yaw held at 0)
//!
//! Yaw is constant (0 rad) on every synthetic path: the quadrotor is holonomic in the
//! horizontal plane, and a fixed heading keeps the yaw-scheduled MPC model constant and
//! separates translational tracking from yaw tracking. With `c` the centre, `r` the radius,
//! `V` the speed, `ω = V / r`:
//!
//! - hover: `p = c`, `v = a = 0`;
//! - step: `p = p_start` for `t < t_s`, `p = p_end` for `t >= t_s`, `v = a = 0` always: a true
//!   discontinuity, as rise and settling time need (its `max_speed_mps` is 0, its length
//!   `|p_end - p_start|`);
//! - circle: `p = c + r (cos ωt, sin ωt, 0)`, `v = rω (-sin ωt, cos ωt, 0)`,
//!   `a = -rω² (cos ωt, sin ωt, 0)`;
//! - helix: the circle plus `z = c_z + V_z t`, `v_z = V_z`;
//! - lemniscate of Gerono with half-width `A`, period `T`, `Ω = 2π/T`:
//!   `p = c + (A sin Ωt, (A/2) sin 2Ωt, 0)`, `v = (AΩ cos Ωt, AΩ cos 2Ωt, 0)`,
//!   `a = (-AΩ² sin Ωt, -2AΩ² sin 2Ωt, 0)`; it starts at the centre.
//!
//! # Time scaling and the ends
//!
//! With `s` = [`PathOptions::time_scale`] and base path `p_b`: `p(t) = p_b(s t)`,
//! `v = s v_b`, `a = s² a_b`, `ψ̇ = s ψ̇_b`; the duration is `T_b / s`. Outside `[0, T]`
//! the end points are held with zero `v`, `a` and `ψ̇`.

// "EuRoC", "MH_01" and the like are dataset names, not code identifiers.
#![allow(clippy::doc_markdown)]

mod builtin;
mod error;
mod load;
mod process;
mod reference;
mod spec;
mod spline;

pub use builtin::{builtin_csv, builtin_name, builtin_sequences, builtin_trajectory};
pub use error::PathError;
pub use load::{load_trajectory, make_sign_continuous, parse_trajectory, RawTrajectory};
pub use process::{
    GRID_MAX_S, GRID_MIN_S, MAX_KNOTS, REST_MIN_S, REST_SPEED_MPS, TRIM_MARGIN_S,
    TRIM_SEARCH_FRACTION, TRIM_SMOOTHING_S,
};
pub use reference::{Path, PathInfo, Reference};
pub use spec::{HeadingAxis, PathOptions, PathSpec, TrajectoryFormat, MAX_SMOOTHING_S};
