//! Turning a recorded trajectory into a smooth, C2 reference (see the module docs of
//! [`crate::path`] for the rules and their constants).
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::error::PathError;
use super::load::{make_sign_continuous, RawTrajectory};
use super::spec::{HeadingAxis, PathOptions};
use super::spline::UniformSpline;

/// Smallest resampling grid step, s (200 Hz).
pub const GRID_MIN_S: f64 = 0.005;
/// Largest resampling grid step, s (20 Hz).
pub const GRID_MAX_S: f64 = 0.05;
/// Standard deviation of the Gaussian used only to detect rest (independent of `smoothing_s`), s.
pub const TRIM_SMOOTHING_S: f64 = 0.25;
/// Smoothed speed below which the vehicle counts as at rest, m/s.
pub const REST_SPEED_MPS: f64 = 0.05;
/// Shortest rest interval that is trimmed, s.
pub const REST_MIN_S: f64 = 1.0;
/// Part of the rest kept before take-off and after landing, s.
pub const TRIM_MARGIN_S: f64 = 0.5;
/// A start rest must end within this fraction of the recording (an end rest must begin after
/// `1 -` this fraction), dimensionless.
pub const TRIM_SEARCH_FRACTION: f64 = 0.4;
/// Gaussian kernels are truncated at this many standard deviations.
const KERNEL_SIGMAS: f64 = 4.0;
/// Fewest grid knots a built path may have.
const MIN_KNOTS: usize = 4;
/// Most grid knots a built path may have (2.8 h at 200 Hz, 28 h at 20 Hz).
pub const MAX_KNOTS: usize = 2_000_000;

/// What the processing produced: the spline of `[x, y, z, yaw]` over flown time.
pub(crate) fn process(
    raw: &RawTrajectory,
    opts: &PathOptions,
    file: &str,
) -> Result<UniformSpline<4>, PathError> {
    let n = raw.len();
    validate(raw, file)?;
    let duration = raw.duration();
    if n < MIN_KNOTS || duration <= 0.0 {
        return Err(PathError::TooShort {
            file: file.to_owned(),
            samples: n,
            duration_s: duration,
            reason: "need at least 4 samples spanning a positive time",
        });
    }
    let t0 = raw.t[0];

    // 1. sign-continuous quaternions, so that component-wise interpolation is meaningful
    let mut q = raw.q.clone();
    make_sign_continuous(&mut q);

    // 2. uniform grid at the median sample spacing (clamped)
    let mut dts: Vec<f64> = raw.t.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(f64::total_cmp);
    // rounded to 1 us so that a 50 Hz file gives exactly h = 0.02 s (not 0.020000000000000018)
    let h = ((dts[dts.len() / 2] * 1e6).round() * 1e-6).clamp(GRID_MIN_S, GRID_MAX_S);
    let knots_f = (duration / h + 1e-9).floor() + 1.0;
    if knots_f > MAX_KNOTS as f64 {
        return Err(PathError::TooLong {
            file: file.to_owned(),
            duration_s: duration,
            step_s: h,
            knots: knots_f,
            limit: MAX_KNOTS,
        });
    }
    let knots = knots_f as usize;
    let mut px = Vec::with_capacity(knots);
    let mut py = Vec::with_capacity(knots);
    let mut pz = Vec::with_capacity(knots);
    let mut hx = Vec::with_capacity(knots);
    let mut hy = Vec::with_capacity(knots);
    let axis = match opts.heading_axis {
        HeadingAxis::BodyZ => Vector3::z(),
        HeadingAxis::BodyX => Vector3::x(),
    };
    let mut j = 0;
    for k in 0..knots {
        let t = t0 + k as f64 * h;
        while j + 2 < n && raw.t[j + 1] <= t {
            j += 1;
        }
        let span = raw.t[j + 1] - raw.t[j];
        let u = ((t - raw.t[j]) / span).clamp(0.0, 1.0);
        let p = raw.p[j].lerp(&raw.p[j + 1], u);
        let qc = q[j].coords.lerp(&q[j + 1].coords, u);
        let qi = UnitQuaternion::new_normalize(Quaternion::from(qc));
        let a = qi * axis;
        px.push(p.x);
        py.push(p.y);
        pz.push(p.z);
        hx.push(a.x);
        hy.push(a.y);
    }

    // 3. trim the rest / hand-carried segments
    let (k0, k1) = if opts.trim {
        trim_window(&px, &py, &pz, h)
    } else {
        (0, knots - 1)
    };
    if k1 < k0 + MIN_KNOTS - 1 {
        return Err(PathError::TooShort {
            file: file.to_owned(),
            samples: k1.saturating_sub(k0) + 1,
            duration_s: k1.saturating_sub(k0) as f64 * h,
            reason: "fewer than 4 grid knots remain after trimming",
        });
    }

    // 4. zero-phase Gaussian smoothing of the whole recording, then cut; smoothing_s is the
    //    half-width of the equivalent moving-average window (same variance: w²/3)
    let sigma = opts.smoothing_s / 3.0_f64.sqrt();
    let [px, py, pz, hx, hy] = [px, py, pz, hx, hy].map(|x| gaussian_smooth(&x, h, sigma));

    // 5. yaw of the smoothed heading vector, unwrapped
    let mut y = Vec::with_capacity(k1 - k0 + 1);
    let mut prev_yaw = 0.0_f64;
    for k in k0..=k1 {
        let raw_yaw = hy[k].atan2(hx[k]);
        let yaw = if k == k0 {
            raw_yaw
        } else {
            let d = raw_yaw - prev_yaw;
            prev_yaw + (d - std::f64::consts::TAU * (d / std::f64::consts::TAU).round())
        };
        prev_yaw = yaw;
        y.push([px[k], py[k], pz[k], yaw]);
    }
    Ok(UniformSpline::new(h, y))
}

/// Checks a trajectory built in memory (the loaders already guarantee all of this).
fn validate(raw: &RawTrajectory, file: &str) -> Result<(), PathError> {
    let bad = |index, reason| {
        Err(PathError::InvalidTrajectory {
            file: file.to_owned(),
            index,
            reason,
        })
    };
    let n = raw.t.len();
    if raw.p.len() != n || raw.q.len() != n {
        return bad(
            n.min(raw.p.len()).min(raw.q.len()),
            "t, p and q must have the same length",
        );
    }
    for i in 0..n {
        if !raw.t[i].is_finite() {
            return bad(i, "time is not finite");
        }
        if i > 0 && raw.t[i] <= raw.t[i - 1] {
            return bad(i, "times must increase strictly");
        }
        if !raw.p[i].iter().all(|x| x.is_finite()) {
            return bad(i, "position is not finite");
        }
        if !raw.q[i].coords.iter().all(|x| x.is_finite()) {
            return bad(i, "quaternion is not finite");
        }
    }
    Ok(())
}

/// The grid window `[k0, k1]` kept by trimming (see [`crate::path`] for the rule).
fn trim_window(px: &[f64], py: &[f64], pz: &[f64], h: f64) -> (usize, usize) {
    let n = px.len();
    let [sx, sy, sz] = [px, py, pz].map(|x| gaussian_smooth(x, h, TRIM_SMOOTHING_S));
    let speed = |k: usize| {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let dt = (b - a) as f64 * h;
        Vector3::new(sx[b] - sx[a], sy[b] - sy[a], sz[b] - sz[a]).norm() / dt
    };
    // rest intervals [first, last] (knot indices) lasting at least REST_MIN_S
    let mut rests: Vec<(usize, usize)> = Vec::new();
    let mut start: Option<usize> = None;
    for k in 0..=n {
        let resting = k < n && speed(k) < REST_SPEED_MPS;
        match (resting, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                if (k - 1 - s) as f64 * h >= REST_MIN_S - 1e-9 {
                    rests.push((s, k - 1));
                }
                start = None;
            }
            _ => {}
        }
    }
    let total = (n - 1) as f64 * h;
    let margin = (TRIM_MARGIN_S / h).round() as usize;
    let k0 = rests
        .iter()
        .rfind(|r| r.1 as f64 * h <= TRIM_SEARCH_FRACTION * total)
        .map_or(0, |r| r.1.saturating_sub(margin).max(r.0));
    let k1 = rests
        .iter()
        .find(|r| r.0 as f64 * h >= (1.0 - TRIM_SEARCH_FRACTION) * total)
        .map_or(n - 1, |r| (r.0 + margin).min(r.1));
    if k1 > k0 {
        (k0, k1)
    } else {
        (0, n - 1)
    }
}

/// Zero-phase Gaussian filter of standard deviation `sigma` (s) on samples `h` apart, kernel
/// truncated at 4 sigma and normalised; the ends are extended by odd reflection
/// (`x[-k] = 2 x[0] - x[k]`), which keeps straight-line motion at the ends unbiased.
pub(crate) fn gaussian_smooth(x: &[f64], h: f64, sigma: f64) -> Vec<f64> {
    let n = x.len();
    if sigma.is_nan() || sigma <= 0.0 || n < 2 {
        return x.to_vec();
    }
    let r = ((KERNEL_SIGMAS * sigma / h).ceil() as usize).max(1);
    let mut w: Vec<f64> = (0..=r)
        .map(|j| (-0.5 * (j as f64 * h / sigma).powi(2)).exp())
        .collect();
    let total: f64 = w[0] + 2.0 * w[1..].iter().sum::<f64>();
    for v in &mut w {
        *v /= total;
    }
    let last = n - 1;
    let left = |i: usize, j: usize| {
        if j <= i {
            x[i - j]
        } else {
            2.0 * x[0] - x[(j - i).min(last)]
        }
    };
    let right = |i: usize, j: usize| {
        if i + j <= last {
            x[i + j]
        } else {
            2.0 * x[last] - x[last - (i + j - last).min(last)]
        }
    };
    (0..n)
        .map(|i| {
            let mut s = w[0] * x[i];
            for (j, wj) in w.iter().enumerate().skip(1) {
                s += wj * (left(i, j) + right(i, j));
            }
            s
        })
        .collect()
}
