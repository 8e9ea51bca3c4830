//! Geometric tracking controller on SE(3) (Lee, Leok & `McClamroch`, CDC 2010), the baseline
//! users compare against first (`RotorPy` ships it as `SE3Control`).
//!
//! # Law
//!
//! World frame `z` up, `e3 = (0, 0, 1)`; `R` body -> world; `W` the body rates; the reference
//! gives `p_d, v_d, a_d` (acceleration fed forward), the yaw `psi_d` and its rate. The gains are
//! normalised by the nominal mass `m` and inertia `J` (as `RotorPy`'s are), so Lee's gains are
//! `k_x^Lee = m K_x`, `k_R^Lee = J K_R`, and the same numbers fly any vehicle size:
//!
//! ```text
//! e_x = p - p_d,   e_v = v - v_d
//! I_k = clamp(I_{k-1} + e_x dt, -i_max, i_max)   per component, only while |e_x| <= i_band
//! F   = m ( -K_x e_x - K_v e_v - k_i I + g e3 + a_d )          desired force, world, N
//! f   = F . R e3                                               collective thrust, N
//! b3d = F / |F|,   c1d = (cos psi_d, sin psi_d, 0)
//! b2d = (b3d x c1d) / |b3d x c1d|,   b1d = b2d x b3d,   R_d = [b1d b2d b3d]
//! e_R = 1/2 vee(R_d^T R - R^T R_d)                             attitude error
//! e_W = W - R^T R_d W_d,   W_d = (0, 0, psi_d')                rate error
//! M   = J ( -K_R e_R - K_W e_W ) + W x J W                     body moments, N m
//! ```
//!
//! with `K_x = diag(kx_xy, kx_xy, kx_z)`, `K_v = diag(kv_xy, kv_xy, kv_z)`,
//! `K_R = diag(kr_rp, kr_rp, kr_yaw)`, `K_W = diag(kw_rp, kw_rp, kw_yaw)`. `vee` maps a skew
//! matrix to its vector (`vee(S) = (S_32, S_13, S_21)`). `(f, M)` go through the stack's mixer
//! ([`quadgain_sim::Mixer::inverse`]) and its saturation policy (roll/pitch > thrust > yaw).
//!
//! **Feed-forward terms kept and dropped.** Kept: `m a_d`, `m g e3`, the yaw rate in `W_d`, and
//! the gyroscopic `W x J W`. Dropped, as `RotorPy` does: Lee's `-J (hat(W) R^T R_d W_d - R^T R_d
//! W_d')` and the part of `W_d` due to the rotation of `b3d` (it needs the jerk and snap of the
//! reference, which the paths do not provide). The rotors' gyroscopic torque and the drag
//! `k_d v` are not modelled (the integral removes a steady drag force). There is no disturbance
//! observer.
//!
//! **Integral term** (not in Lee 2010; the form of Goodarzi, Lee & Leok 2013 on position): the
//! position error is integrated by backward Euler, each component clamped to `+-i_max`, and it
//! enters `F` as `-m k_i I`. **Anti-windup: conditional integration.** A component integrates
//! only while its error is within `+-i_band` (m); outside it the integral is held. A large
//! error (a position step, a lost reference) is the PD part's to remove: integrating it winds
//! the integral up to its clamp (a 3 m step reaches `i_max = 2 m s` within a second), and the
//! unwinding through the slow integral poles then takes seconds. `i_band = inf` is the clamp
//! alone (the law before the anti-windup). It removes steady forces the law does not model (drag, a mass
//! mismatch, a steady wind), as the PID baselines' integrators do. `k_i = 0` gives Lee's law.
//! The ideal translational loop per axis is `s^3 + k_v s^2 + k_x s + k_i`, Hurwitz iff
//! `k_v k_x > k_i` (Routh); [`Se3Gains::validate`] asks for that with the margin
//! [`ROUTH_MARGIN`].
//!
//! **Degenerate geometry.** When `|F|` is (nearly) zero (a commanded free fall) `b3d` is taken as
//! the current body axis `R e3`; when `b3d` is (nearly) parallel to `c1d` (a 90 degree tilt
//! toward the heading) `b1d` is taken from the current body axis `R e1`. Both are reported in
//! [`Se3Output::degenerate`]; neither is an error, since it happens in flight.
//!
//! `update` allocates nothing.
use nalgebra::{Matrix3, Vector3};
use quadgain_sim::path::Reference;
use quadgain_sim::{QuadParams, State};
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

/// Smallest accepted worst-axis ratio `k_v k_x / k_i` of the translational loop.
pub const ROUTH_MARGIN: f64 = 1.25;

/// Below this norm (relative to `m g`) the desired force has no direction.
const DEGENERATE_FORCE: f64 = 1e-6;
/// Below this norm `b3d x c1d` has no direction.
const DEGENERATE_HEADING: f64 = 1e-6;

/// Gains of the SE(3) controller, normalised by mass and inertia (module docs).
///
/// Defaults: `RotorPy`'s `SE3Control` gains (`kp_pos = (6.5, 6.5, 15)`, `kd_pos = (4, 4, 9)`,
/// `kp_att = 544`, `kd_att = 46.64`), which `RotorPy` multiplies by the vehicle's mass and
/// inertia as here, so they carry over to our 1.2 kg vehicle unchanged. Roll/pitch then have
/// `w = 23.3 rad/s`, `zeta = 1.0`; with our 25 ms motor lag the ideal loop
/// `tau_m s^3 + s^2 + k_w s + k_r` keeps a Routh ratio `k_w / (tau_m k_r) = 3.4`. Yaw: our yaw
/// torque authority (`k_m / k_f` = 0.022 m) is weak, so `K_R = 544` would saturate the mixer's
/// yaw share at a few degrees of error; the yaw gains are the PID baseline's yaw poles
/// (`w = 6 rad/s`, `zeta = 0.8`: `kr_yaw = 36`, `kw_yaw = 9.6`). `ki = 2 1/s^3` is the
/// cascade's default integral gain (a slow pole near 0.3 rad/s), `i_max = 2 m s` its clamp.
/// `i_band = 0.5 m`: the conditional integration's band, above the tracking errors of the
/// `EuRoC` flights (centimetres) and of the tuner's training flights after their start, below
/// a position step's (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Se3Gains {
    /// horizontal position gain, 1/s^2
    pub kx_xy: f64,
    /// vertical position gain, 1/s^2
    pub kx_z: f64,
    /// horizontal velocity gain, 1/s
    pub kv_xy: f64,
    /// vertical velocity gain, 1/s
    pub kv_z: f64,
    /// roll/pitch attitude gain, 1/s^2
    pub kr_rp: f64,
    /// roll/pitch rate gain, 1/s
    pub kw_rp: f64,
    /// yaw attitude gain, 1/s^2
    pub kr_yaw: f64,
    /// yaw rate gain, 1/s
    pub kw_yaw: f64,
    /// position-integral gain (0 = Lee's law), 1/s^3
    pub ki: f64,
    /// clamp of each component of the position integral, m s
    pub i_max: f64,
    /// anti-windup: a component of the position error integrates only while its magnitude is
    /// at most this (conditional integration; `inf` = always), m
    pub i_band: f64,
}

impl Default for Se3Gains {
    fn default() -> Self {
        Self {
            kx_xy: 6.5,
            kx_z: 15.0,
            kv_xy: 4.0,
            kv_z: 9.0,
            kr_rp: 544.0,
            kw_rp: 46.64,
            kr_yaw: 36.0,
            kw_yaw: 9.6,
            ki: 2.0,
            i_max: 2.0,
            i_band: 0.5,
        }
    }
}

impl Se3Gains {
    /// Check every gain is finite and positive (`ki`, `i_max` non-negative, `i_band` positive,
    /// possibly infinite) and the
    /// translational loop with the integral is stable with margin:
    /// `k_v k_x >= ROUTH_MARGIN k_i` for the horizontal and the vertical axis.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the field (`se3.kx_xy`, ...).
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, v, strict) in [
            ("se3.kx_xy", self.kx_xy, true),
            ("se3.kx_z", self.kx_z, true),
            ("se3.kv_xy", self.kv_xy, true),
            ("se3.kv_z", self.kv_z, true),
            ("se3.kr_rp", self.kr_rp, true),
            ("se3.kw_rp", self.kw_rp, true),
            ("se3.kr_yaw", self.kr_yaw, true),
            ("se3.kw_yaw", self.kw_yaw, true),
            ("se3.ki", self.ki, false),
            ("se3.i_max", self.i_max, false),
        ] {
            if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
                return Err(ControlError::InvalidParameter {
                    name,
                    value: v,
                    reason: if strict { "must be positive and finite".into() } else { "must be non-negative and finite".into() },
                });
            }
        }
        if self.i_band.is_nan() || self.i_band <= 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "se3.i_band",
                value: self.i_band,
                reason: "must be positive (inf: integrate at any error)".into(),
            });
        }
        for (name, kx, kv) in [("se3.ki", self.kx_xy, self.kv_xy), ("se3.ki", self.kx_z, self.kv_z)] {
            if kv * kx < ROUTH_MARGIN * self.ki {
                return Err(ControlError::InvalidParameter {
                    name,
                    value: self.ki,
                    reason: format!(
                        "the translational loop s^3 + kv s^2 + kx s + ki needs kv kx >= {ROUTH_MARGIN} ki \
                         (kx = {kx}, kv = {kv}: ki <= {:.4})",
                        kv * kx / ROUTH_MARGIN
                    ),
                });
            }
        }
        Ok(())
    }
}

/// One step's command and internal signals.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Se3Output {
    /// collective thrust `f = F . R e3`, N (may be negative; the mixer clips it)
    pub thrust: f64,
    /// body moments `M`, N m
    pub moment: [f64; 3],
    /// desired force `F`, world frame, N
    pub force: [f64; 3],
    /// desired attitude `R_d` as roll, pitch, yaw (Z-Y-X), rad
    pub attitude_ref: [f64; 3],
    /// attitude error `e_R` (dimensionless; `sin` of the angle for a single-axis error)
    pub e_r: [f64; 3],
    /// rate error `e_W`, rad/s
    pub e_w: [f64; 3],
    /// whether a fallback direction was used (module docs, "Degenerate geometry")
    pub degenerate: bool,
}

/// The SE(3) controller for one nominal vehicle (gains, mass, inertia) and its integral state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Se3Controller {
    gains: Se3Gains,
    mass: f64,
    gravity: f64,
    inertia: [f64; 3],
    integral: [f64; 3],
    last: Se3Output,
}

/// `vee` of a skew-symmetric matrix: `(S_32, S_13, S_21)`.
#[must_use]
pub fn vee(s: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

/// The attitude error `e_R = 1/2 vee(R_d^T R - R^T R_d)`.
#[must_use]
pub fn attitude_error(r: &Matrix3<f64>, r_d: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * vee(&(r_d.transpose() * r - r.transpose() * r_d))
}

/// The desired attitude `R_d = [b1d b2d b3d]` for a desired force `force` (world, N) and yaw
/// `yaw` (rad), with the fallbacks of the module docs taken from the current attitude `r`;
/// the flag says whether one was used. `weight` (`m g`, N) sets the scale of "zero force".
#[must_use]
pub fn desired_attitude(force: &Vector3<f64>, yaw: f64, r: &Matrix3<f64>, weight: f64) -> (Matrix3<f64>, bool) {
    let mut degenerate = false;
    let norm = force.norm();
    let b3d = if norm > DEGENERATE_FORCE * weight {
        force / norm
    } else {
        degenerate = true;
        r.column(2).into_owned()
    };
    let c1d = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let cross = b3d.cross(&c1d);
    let b2d = if cross.norm() > DEGENERATE_HEADING {
        cross.normalize()
    } else {
        degenerate = true;
        let c = b3d.cross(&r.column(0));
        if c.norm() > DEGENERATE_HEADING { c.normalize() } else { r.column(1).into_owned() }
    };
    let b1d = b2d.cross(&b3d);
    (Matrix3::from_columns(&[b1d, b2d, b3d]), degenerate)
}

impl Se3Controller {
    /// A controller for the nominal vehicle `nominal` (mass, inertia, gravity) with `gains`.
    ///
    /// # Errors
    /// [`Se3Gains::validate`]'s.
    pub fn new(gains: Se3Gains, nominal: &QuadParams) -> Result<Self, ControlError> {
        gains.validate()?;
        Ok(Self {
            gains,
            mass: nominal.mass,
            gravity: nominal.gravity,
            inertia: [nominal.ixx, nominal.iyy, nominal.izz],
            integral: [0.0; 3],
            last: Se3Output::default(),
        })
    }

    /// The gains flown.
    #[must_use]
    pub fn gains(&self) -> &Se3Gains {
        &self.gains
    }

    /// The position-error integral `I`, m s.
    #[must_use]
    pub fn integral(&self) -> [f64; 3] {
        self.integral
    }

    /// The last step's output (zero before the first).
    #[must_use]
    pub fn last(&self) -> &Se3Output {
        &self.last
    }

    /// Forget the integral and the last output.
    pub fn reset(&mut self) {
        self.integral = [0.0; 3];
        self.last = Se3Output::default();
    }

    /// One step of the law (module docs) from the measurement `y` (its `p, v, euler, omega`)
    /// and the reference `r` over a period of `dt` s.
    ///
    /// # Errors
    /// [`ControlError::NonFiniteInput`] naming the measurement or the reference when either
    /// holds a NaN or an infinity (the integral is left unchanged), or
    /// [`ControlError::InvalidParameter`] for `dt` not positive and finite.
    pub fn update(&mut self, y: &State, r: &Reference, dt: f64) -> Result<Se3Output, ControlError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::InvalidParameter { name: "dt", value: dt, reason: "must be positive and finite".into() });
        }
        if !y.p.iter().chain(y.v.iter()).chain(y.euler.iter()).chain(y.omega.iter()).all(|v| v.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "se3 measurement (p, v, euler, omega)" });
        }
        if !(r.p.iter().chain(r.v.iter()).chain(r.a.iter()).all(|v| v.is_finite()) && r.yaw.is_finite() && r.yaw_rate.is_finite()) {
            return Err(ControlError::NonFiniteInput { what: "se3 reference (p, v, a, yaw, yaw_rate)" });
        }
        let g = &self.gains;
        let e_x = y.p - r.p;
        let e_v = y.v - r.v;
        for i in 0..3 {
            if e_x[i].abs() <= g.i_band {
                self.integral[i] = (self.integral[i] + e_x[i] * dt).clamp(-g.i_max, g.i_max);
            }
        }
        let kx = Vector3::new(g.kx_xy, g.kx_xy, g.kx_z);
        let kv = Vector3::new(g.kv_xy, g.kv_xy, g.kv_z);
        let integral = Vector3::from(self.integral);
        let acc = -kx.component_mul(&e_x) - kv.component_mul(&e_v) - g.ki * integral + Vector3::new(0.0, 0.0, self.gravity) + r.a;
        let force = self.mass * acc;
        let rot = y.rotation();
        let thrust = force.dot(&rot.column(2));
        let (r_d, degenerate) = desired_attitude(&force, r.yaw, &rot, self.mass * self.gravity);
        let e_r = attitude_error(&rot, &r_d);
        let w_d = Vector3::new(0.0, 0.0, r.yaw_rate);
        let e_w = y.omega - rot.transpose() * r_d * w_d;
        let kr = Vector3::new(g.kr_rp, g.kr_rp, g.kr_yaw);
        let kw = Vector3::new(g.kw_rp, g.kw_rp, g.kw_yaw);
        let j = Vector3::from(self.inertia);
        let jw = j.component_mul(&y.omega);
        let moment = j.component_mul(&(-kr.component_mul(&e_r) - kw.component_mul(&e_w))) + y.omega.cross(&jw);
        let (roll, pitch, yaw) = nalgebra::Rotation3::from_matrix_unchecked(r_d).euler_angles();
        self.last = Se3Output {
            thrust,
            moment: moment.into(),
            force: force.into(),
            attitude_ref: [roll, pitch, yaw],
            e_r: e_r.into(),
            e_w: e_w.into(),
            degenerate,
        };
        Ok(self.last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector4};

    fn hover_state(yaw: f64) -> State {
        State::hover(Vector3::new(0.5, -0.2, 1.5), yaw, &QuadParams::default())
    }

    fn reference_at(s: &State, yaw: f64) -> Reference {
        Reference { p: s.p, v: Vector3::zeros(), a: Vector3::zeros(), yaw, yaw_rate: 0.0 }
    }

    fn controller() -> Se3Controller {
        Se3Controller::new(Se3Gains::default(), &QuadParams::default()).unwrap()
    }

    #[test]
    fn hover_on_the_reference_gives_weight_and_no_moment() {
        let q = QuadParams::default();
        for yaw in [0.0, 0.7, -2.5] {
            let s = hover_state(yaw);
            let mut c = controller();
            let out = c.update(&s, &reference_at(&s, yaw), 0.002).unwrap();
            assert!((out.thrust - q.mass * q.gravity).abs() < 1e-12, "yaw {yaw}: f = {}", out.thrust);
            for (i, m) in out.moment.iter().enumerate() {
                assert!(m.abs() < 1e-12, "yaw {yaw}: M[{i}] = {m}");
            }
            assert!(!out.degenerate);
            assert!((out.attitude_ref[2] - yaw).abs() < 1e-12 && out.attitude_ref[0].abs() < 1e-12);
            // the mixer gives four equal hover speeds for it
            let rotors: Vector4<f64> = quadgain_sim::Mixer::new(&q).inverse(out.thrust, &Vector3::from(out.moment));
            for w in rotors.iter() {
                assert!((w - q.hover_rotor_speed()).abs() < 1e-9, "{rotors:?}");
            }
        }
    }

    #[test]
    fn attitude_error_is_zero_on_the_desired_attitude() {
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1).into_inner();
        assert!(attitude_error(&r, &r).norm() < 1e-15);
    }

    #[test]
    fn attitude_error_of_a_single_axis_rotation_is_its_sine() {
        // R = R_d exp(theta hat(a)): R_d^T R - R^T R_d = 2 sin(theta) hat(a), so e_R = sin(theta) a
        let r_d = Rotation3::from_euler_angles(0.1, 0.2, -0.4).into_inner();
        for (axis, theta) in [(Vector3::x_axis(), 0.05), (Vector3::y_axis(), -0.02), (Vector3::z_axis(), 0.3)] {
            let r = r_d * Rotation3::from_axis_angle(&axis, theta).into_inner();
            let e = attitude_error(&r, &r_d);
            let want = axis.into_inner() * theta.sin();
            assert!((e - want).norm() < 1e-14, "axis {axis:?}, theta {theta}: e_R = {e:?}, want {want:?}");
        }
    }

    #[test]
    fn a_yaw_reference_to_the_left_gives_a_positive_yaw_moment() {
        // yaw is measured from +x towards +y (about +z up): psi_d > psi must push +z
        let s = hover_state(0.0);
        let mut c = controller();
        let out = c.update(&s, &reference_at(&s, 0.2), 0.002).unwrap();
        assert!(out.moment[2] > 0.0, "M_z = {}", out.moment[2]);
        assert!((out.e_r[2] + 0.2f64.sin()).abs() < 1e-12, "e_R,z = {}", out.e_r[2]);
        assert!(out.moment[0].abs() < 1e-12 && out.moment[1].abs() < 1e-12);
        let out = c.update(&s, &reference_at(&s, -0.2), 0.002).unwrap();
        assert!(out.moment[2] < 0.0);
        // a positive yaw moment spins the clockwise rotors 1 and 3 faster (mixer.rs)
        let rotors = quadgain_sim::Mixer::new(&QuadParams::default()).inverse(out.thrust, &Vector3::new(0.0, 0.0, 0.05));
        assert!(rotors[0] > rotors[1] && rotors[2] > rotors[3]);
    }

    #[test]
    fn a_position_error_tilts_towards_the_reference() {
        // reference 1 m ahead in +x: the desired force leans forward, pitch_d > 0 (nose down
        // in FLU tilts the thrust towards +x), so the moment about y is positive
        let s = hover_state(0.0);
        let mut r = reference_at(&s, 0.0);
        r.p.x += 1.0;
        let out = controller().update(&s, &r, 0.002).unwrap();
        assert!(out.force[0] > 0.0 && out.attitude_ref[1] > 0.0 && out.moment[1] > 0.0, "{out:?}");
        assert!(out.attitude_ref[0].abs() < 1e-12 && out.moment[0].abs() < 1e-12);
    }

    #[test]
    fn the_reference_acceleration_is_fed_forward() {
        let q = QuadParams::default();
        let s = hover_state(0.0);
        let mut r = reference_at(&s, 0.0);
        r.a = Vector3::new(0.0, 0.0, 1.5);
        let out = controller().update(&s, &r, 0.002).unwrap();
        assert!((out.thrust - q.mass * (q.gravity + 1.5)).abs() < 1e-12);
    }

    #[test]
    fn the_integral_is_clamped_and_reset() {
        let s = hover_state(0.0);
        let mut r = reference_at(&s, 0.0);
        r.p.z -= 0.5;
        let mut c = controller();
        for _ in 0..10_000 {
            c.update(&s, &r, 0.002).unwrap();
        }
        assert_eq!(c.integral(), [0.0, 0.0, 2.0]);
        c.reset();
        assert_eq!(c.integral(), [0.0; 3]);
    }

    #[test]
    fn the_integral_holds_outside_its_band() {
        // conditional integration: a 1 m error (outside i_band = 0.5 m) leaves the integral
        // alone; within the band it integrates; i_band = inf integrates at any error
        let s = hover_state(0.0);
        let mut r = reference_at(&s, 0.0);
        r.p.x -= 1.0;
        r.p.z += 0.2;
        let mut c = controller();
        for _ in 0..100 {
            c.update(&s, &r, 0.002).unwrap();
        }
        let i = c.integral();
        assert_eq!(i[0], 0.0, "x error 1 m is outside the band");
        assert!((i[2] + 0.2 * 0.2).abs() < 1e-12, "z error -0.2 m integrates: {i:?}");
        let mut c = Se3Controller::new(Se3Gains { i_band: f64::INFINITY, ..Se3Gains::default() }, &QuadParams::default()).unwrap();
        for _ in 0..100 {
            c.update(&s, &r, 0.002).unwrap();
        }
        assert!((c.integral()[0] - 0.2).abs() < 1e-12, "{:?}", c.integral());
    }

    #[test]
    fn zero_force_falls_back_to_the_body_axis() {
        let q = QuadParams::default();
        let s = hover_state(0.0);
        let mut r = reference_at(&s, 0.0);
        r.a = Vector3::new(0.0, 0.0, -q.gravity);
        let out = controller().update(&s, &r, 0.002).unwrap();
        assert!(out.degenerate && out.thrust.abs() < 1e-12 && out.moment.iter().all(|m| m.abs() < 1e-12), "{out:?}");
    }

    #[test]
    fn bad_input_is_refused_by_name() {
        let s = hover_state(0.0);
        let mut c = controller();
        let mut bad = s;
        bad.v.y = f64::NAN;
        let e = c.update(&bad, &reference_at(&s, 0.0), 0.002).unwrap_err();
        assert!(e.to_string().contains("se3 measurement"), "{e}");
        let mut r = reference_at(&s, 0.0);
        r.yaw = f64::INFINITY;
        assert!(c.update(&s, &r, 0.002).unwrap_err().to_string().contains("se3 reference"));
        assert!(matches!(c.update(&s, &reference_at(&s, 0.0), 0.0), Err(ControlError::InvalidParameter { name: "dt", .. })));
        assert_eq!(c.integral(), [0.0; 3]);
    }

    #[test]
    fn gains_are_validated_by_field() {
        Se3Gains::default().validate().unwrap();
        let e = Se3Gains { kr_rp: 0.0, ..Se3Gains::default() }.validate().unwrap_err();
        assert!(matches!(e, ControlError::InvalidParameter { name: "se3.kr_rp", .. }), "{e}");
        let e = Se3Gains { kw_yaw: f64::NAN, ..Se3Gains::default() }.validate().unwrap_err();
        assert!(matches!(e, ControlError::InvalidParameter { name: "se3.kw_yaw", .. }), "{e}");
        Se3Gains { ki: 0.0, ..Se3Gains::default() }.validate().expect("ki = 0 is Lee's law");
        Se3Gains { i_band: f64::INFINITY, ..Se3Gains::default() }.validate().expect("no band: the clamp alone");
        for bad in [0.0, -1.0, f64::NAN] {
            let e = Se3Gains { i_band: bad, ..Se3Gains::default() }.validate().unwrap_err();
            assert!(matches!(e, ControlError::InvalidParameter { name: "se3.i_band", .. }), "{e}");
        }
        // 4 * 6.5 / 1.25 = 20.8 is the largest horizontal ki
        let e = Se3Gains { ki: 21.0, ..Se3Gains::default() }.validate().unwrap_err();
        assert!(matches!(e, ControlError::InvalidParameter { name: "se3.ki", .. }) && e.to_string().contains("kv kx"), "{e}");
    }
}
