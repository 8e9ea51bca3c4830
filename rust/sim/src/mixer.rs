//! X-layout rotor mixer (paper Eq. 20) and its saturating inverse.
//!
//! Rotor numbering, seen from above with body x forward and y left (FLU), `d = l / sqrt(2)`:
//!
//! ```text
//!        front (+x)
//!   2 (CCW)     1 (CW)        rotor 1 at (+d, -d)   spins clockwise (angular velocity -z_B)
//!        \     /              rotor 2 at (+d, +d)   spins counter-clockwise (+z_B)
//!         \   /               rotor 3 at (-d, +d)   spins clockwise
//!         /   \               rotor 4 at (-d, -d)   spins counter-clockwise
//!        /     \
//!   3 (CW)      4 (CCW)
//! ```
//!
//! Each rotor makes thrust `f_i = e_i k_f Omega_i^2` along `+z_B` and, by reaction, a yaw
//! torque `+-e_i k_m Omega_i^2` (clockwise rotors push the body counter-clockwise, `+z_B`),
//! with `e_i` the efficiency (1 when healthy, see [`crate::faults`]). With `a_i = e_i Omega_i^2`:
//!
//! ```text
//! F     = k_f (a1 + a2 + a3 + a4)
//! tau_x = k_f d (-a1 + a2 + a3 - a4)
//! tau_y = k_f d (-a1 - a2 + a3 + a4)
//! tau_z = k_m ( a1 - a2 + a3 - a4)
//! ```
//!
//! which is Eq. 20's sign pattern for yaw (`Omega1^2 - Omega2^2 + Omega3^2 - Omega4^2`).
//!
//! **Inverse and saturation policy.** [`Mixer::inverse`] solves the four equations for `a_i`
//! and then keeps every `a_i` in `[0, omega_max^2]` with the priority
//! roll/pitch torque > collective thrust > yaw torque:
//! 1. the roll/pitch part is scaled down only if its spread alone exceeds `omega_max^2`;
//! 2. the collective part is shifted (up or down) just enough for roll/pitch to fit;
//! 3. the yaw part is scaled by the largest factor in `[0, 1]` that still fits;
//!
//! and finally `Omega_i = sqrt(a_i)`, clipped to `[0, omega_max]`.

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::params::QuadParams;

/// Mixer for one parameter set (coefficients precomputed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mixer {
    /// thrust coefficient, N/(rad/s)^2
    k_f: f64,
    /// drag-torque coefficient, N m/(rad/s)^2
    k_m: f64,
    /// `l / sqrt(2)`, m
    d: f64,
    /// maximum rotor speed, rad/s
    omega_max: f64,
}

/// Roll-torque sign of each rotor.
const SX: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];
/// Pitch-torque sign of each rotor.
const SY: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];
/// Yaw-torque sign of each rotor (+1 = clockwise rotor).
const SZ: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Spin direction of each rotor about `+z_B`: `+1` counter-clockwise, `-1` clockwise
/// (rotor angular momentum `J_r s_i Omega_i z_B`).
pub const SPIN: [f64; 4] = [-1.0, 1.0, -1.0, 1.0];

impl Mixer {
    /// A mixer for `params` (uses `k_f`, `k_m`, `arm_length`, `omega_max`).
    #[must_use]
    pub fn new(params: &QuadParams) -> Self {
        Self {
            k_f: params.k_f,
            k_m: params.k_m,
            d: params.arm_length / std::f64::consts::SQRT_2,
            omega_max: params.omega_max,
        }
    }

    /// Total thrust (N, along `+z_B`) and body torque (N m) from rotor speeds (rad/s),
    /// healthy rotors.
    #[must_use]
    pub fn forward(&self, rotor_speeds: &Vector4<f64>) -> (f64, Vector3<f64>) {
        self.forward_with_efficiency(rotor_speeds, &Vector4::repeat(1.0))
    }

    /// As [`Mixer::forward`] with per-rotor efficiency `e_i` (dimensionless, 1 = healthy)
    /// scaling thrust and reaction torque.
    #[must_use]
    pub fn forward_with_efficiency(
        &self,
        rotor_speeds: &Vector4<f64>,
        efficiency: &Vector4<f64>,
    ) -> (f64, Vector3<f64>) {
        let mut sum = 0.0;
        let mut tx = 0.0;
        let mut ty = 0.0;
        let mut tz = 0.0;
        for i in 0..4 {
            let a = efficiency[i] * rotor_speeds[i] * rotor_speeds[i];
            sum += a;
            tx += SX[i] * a;
            ty += SY[i] * a;
            tz += SZ[i] * a;
        }
        (self.k_f * sum, Vector3::new(self.k_f * self.d * tx, self.k_f * self.d * ty, self.k_m * tz))
    }

    /// Rotor speed commands (rad/s, each in `[0, omega_max]`) that realise thrust `thrust`
    /// (N) and body torque `torque` (N m), saturating by the policy in the module docs.
    /// Non-finite inputs are treated as 0.
    #[must_use]
    pub fn inverse(&self, thrust: f64, torque: &Vector3<f64>) -> Vector4<f64> {
        let clean = |x: f64| if x.is_finite() { x } else { 0.0 };
        let a_max = self.omega_max * self.omega_max;
        let base = clean(thrust) / (4.0 * self.k_f);
        let cx = clean(torque.x) / (4.0 * self.k_f * self.d);
        let cy = clean(torque.y) / (4.0 * self.k_f * self.d);
        let cz = clean(torque.z) / (4.0 * self.k_m);
        let mut rp = [0.0; 4];
        let mut yaw = [0.0; 4];
        for i in 0..4 {
            rp[i] = SX[i] * cx + SY[i] * cy;
            yaw[i] = SZ[i] * cz;
        }
        // 1. roll/pitch spread must fit in [0, a_max]
        let (lo, hi) = min_max(&rp);
        let spread = hi - lo;
        if spread > a_max {
            let s = a_max / spread;
            for r in &mut rp {
                *r *= s;
            }
        }
        let (lo, hi) = min_max(&rp);
        // 2. shift the collective so that base + rp fits
        let base = base.clamp(-lo, (a_max - hi).max(-lo));
        // 3. largest yaw fraction that fits
        let mut s_yaw: f64 = 1.0;
        for i in 0..4 {
            let a = base + rp[i];
            if yaw[i] > 0.0 {
                s_yaw = s_yaw.min(((a_max - a) / yaw[i]).max(0.0));
            } else if yaw[i] < 0.0 {
                s_yaw = s_yaw.min((a / -yaw[i]).max(0.0));
            }
        }
        let mut out = Vector4::zeros();
        for i in 0..4 {
            let a = (base + rp[i] + s_yaw * yaw[i]).clamp(0.0, a_max);
            out[i] = a.sqrt().min(self.omega_max);
        }
        out
    }

    /// Maximum rotor speed, rad/s.
    #[must_use]
    pub fn omega_max(&self) -> f64 {
        self.omega_max
    }
}

fn min_max(x: &[f64; 4]) -> (f64, f64) {
    x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)))
}
