//! The channelled urban-canyon wind with building wakes, side-street jets and the canyon vortex.
//!
//! **Urban canyon** (street axis through `origin` along unit `d`, lateral unit `n = (-d_y, d_x)`,
//! along/lateral coordinates `(a, y)`, height `h` above ground, walls at `|y| = W`, rooftops
//! at `H`): below the rooftops the wind is channelled along the street,
//! `u = U (h/H)^alpha max(0, 1 - (|y|/W)^4)`, above them `u = U`. Each building wake (an
//! obstacle of width `D` at `(a_k, y_k)`) acts for `s = a - a_k > 0` with envelope
//! `g = exp(-s/L_k) exp(-((y - y_k)/b)^2)`, `b = D/2 + 0.1 s`: it multiplies `u` by
//! `1 - delta g` (velocity deficit) and adds a lateral Karman-street oscillation
//! `A g sin(2 pi f (t - s/U))` along `n`, shedding frequency `f = St U / D`.
//!
//! **Side-street jets** (issue 20's calibration): a side street of width `w` crossing the
//! canyon at `a_j` lets the cross wind into it as a jet along `-s_j n` (it enters through the
//! wall at `y = s_j W`, `s_j = +-1`), below the rooftops only:
//! `v_n = -s_j c_j U (h/H)^alpha exp(-((a - a_j)/(w/2))^2) P_j(t)`,
//! `P_j(t) = sin^2(pi t / T_j + phi_j)`: the jet pulses with period `T_j` between calm and its
//! peak `c_j U` as the ambient wind veers; the phase `phi_j` is drawn uniformly in `[0, pi)`
//! from the component's stream at reset (a seed sets the timing; [`super::Disturbances::reseed`]
//! keeps it, as it keeps the thermals' phases).
//!
//! **Canyon vortex and downwash** (issue 20's calibration): the ambient wind veers about the
//! street axis, so it has a cross-street part `U_c(t) = c U cos(2 pi t / T_v + phi_v)` (along
//! `n`; the direction swings by `+-atan c`). A street with `H / (2W) >= 0.65` is in Oke's
//! (1988) skimming-flow regime: the cross wind skims over the roofs and drives one
//! recirculating vortex in the canyon's cross-section (Hotchkiss & Harlow 1973). With
//! `eta = (y + W) / (2W)` and `zeta = h / H` in `[0, 1]`, the single-cell, divergence-free form
//!
//! `v_n = -k U_c (2W / H) sin(pi eta) cos(pi zeta)`, `v_z = k U_c cos(pi eta) sin(pi zeta)`
//!
//! has no flow through the walls or the ground, follows the cross wind at roof level, returns
//! against it at street level, and descends along the wall the cross wind blows toward
//! (`y = +W` for `U_c > 0`: the downwash on the downstream building's windward face) with
//! peak `k |U_c|` at mid height; it rises along the other wall. `phi_v` is drawn uniformly in
//! `[0, 2 pi)` from the component's stream after the jets' phases.

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{finite, finite_all, non_negative, positive, SimError};

/// The urban canyon's magnitudes as fixed ratios of its rooftop wind `U` (m/s), the one
/// physical parameter of the `urban_canyon` presets (`docs/MODEL.md`, "Urban canyon
/// calibration", gives the sources):
///
/// - turbulence `sigma = (0.2, 0.2, 0.1) U` (MIL-F-8785C low-altitude `sigma_u / sigma_w = 2`;
///   `sigma_u / U = 0.2` is v1's value, our choice, at the mild end of urban canopy turbulence,
///   Roth 2000, QJRMS 126, 941-990), Dryden airspeed `V = U` (frozen turbulence: `T = L / U`);
/// - Karman-street lateral amplitude of each wake `0.375 U`;
/// - random gusts of `0.25 U` to `0.625 U` above the mean (a peak gust factor up to 1.6, within
///   the 1.5-2 of built-up terrain, Wieringa 1973, Boundary-Layer Meteorol. 3, 424-441);
/// - disturbance torque std `0.015 (U / 4)^2` N m (aerodynamic moments grow with the dynamic
///   pressure).
///
/// At `U = 4` m/s these are the canyon before issue 20 (`urban_canyon_v1`) exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanyonScaling {
    /// rooftop wind `U`, m/s
    pub rooftop_wind_mps: f64,
}

impl CanyonScaling {
    /// Dryden `sigma_u / U`, `sigma_v / U`, `sigma_w / U`.
    pub const TURBULENCE_RATIO: [f64; 3] = [0.2, 0.2, 0.1];
    /// Wake lateral amplitude / `U`.
    pub const WAKE_LATERAL_RATIO: f64 = 0.375;
    /// Smallest and largest random gust amplitude / `U`.
    pub const GUST_RATIO: [f64; 2] = [0.25, 0.625];
    /// Torque noise std at `U = 4` m/s, N m (scaled by `(U / 4)^2`).
    pub const TORQUE_STD_AT_4_NM: f64 = 0.015;

    /// The ratios at rooftop wind `u`, m/s.
    #[must_use]
    pub fn new(u: f64) -> Self {
        Self { rooftop_wind_mps: u }
    }

    /// Dryden `sigma` per axis, m/s.
    #[must_use]
    pub fn turbulence_sigma_mps(&self) -> [f64; 3] {
        Self::TURBULENCE_RATIO.map(|r| r * self.rooftop_wind_mps)
    }

    /// Lateral amplitude of each wake's Karman street, m/s.
    #[must_use]
    pub fn wake_lateral_mps(&self) -> f64 {
        Self::WAKE_LATERAL_RATIO * self.rooftop_wind_mps
    }

    /// Random gust amplitude range, m/s.
    #[must_use]
    pub fn gust_amplitude_mps(&self) -> [f64; 2] {
        Self::GUST_RATIO.map(|r| r * self.rooftop_wind_mps)
    }

    /// Disturbance torque std (roll and pitch; yaw is half of it), N m.
    #[must_use]
    pub fn torque_std_nm(&self) -> f64 {
        let q = self.rooftop_wind_mps / 4.0;
        Self::TORQUE_STD_AT_4_NM * q * q
    }
}

/// A building wake in the canyon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wake {
    /// along-street position of the obstacle, m
    pub along_m: f64,
    /// lateral position of the obstacle, m
    pub lateral_m: f64,
    /// obstacle width `D`, m
    pub diameter_m: f64,
    /// velocity deficit `delta` at the obstacle, dimensionless in `[0, 1]`
    pub deficit: f64,
    /// Strouhal number `St`, dimensionless (about 0.2 for bluff bodies)
    #[serde(default = "default_strouhal")]
    pub strouhal: f64,
    /// amplitude `A` of the lateral oscillation, m/s
    pub lateral_amplitude_mps: f64,
    /// e-folding decay length `L_k` of the wake, m
    pub decay_length_m: f64,
}

fn default_strouhal() -> f64 {
    0.2
}

/// Channelled wind in a street canyon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanyonConfig {
    /// a point on the street centreline `(x, y)`, m
    pub origin_m: [f64; 2],
    /// street direction (the wind blows along it; normalised internally), dimensionless
    pub direction: [f64; 2],
    /// distance from the centreline to each wall `W`, m
    pub half_width_m: f64,
    /// rooftop height `H` above the ground, m
    pub building_height_m: f64,
    /// world z of the ground, m
    #[serde(default)]
    pub ground_z_m: f64,
    /// channelled wind speed at rooftop height `U`, m/s
    pub speed_mps: f64,
    /// height exponent `alpha`, dimensionless
    #[serde(default = "default_canyon_exponent")]
    pub height_exponent: f64,
    /// building wakes
    #[serde(default)]
    pub wakes: Vec<Wake>,
    /// side streets whose cross-street jets enter the canyon (none in `urban_canyon_v1`)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub side_streets: Vec<SideStreet>,
    /// the skimming-flow vortex driven by the veering cross wind (none in `urban_canyon_v1`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vortex: Option<CanyonVortex>,
}

/// The canyon vortex: the cross-street part of the ambient wind and the recirculation it
/// drives below the rooftops (see the module's equations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanyonVortex {
    /// peak cross-street wind over the rooftop wind, `c`, dimensionless
    pub cross_ratio: f64,
    /// peak downwash at the wall over the cross-street wind, `k`, dimensionless
    pub downwash_ratio: f64,
    /// period `T_v` of the veer, s
    pub period_s: f64,
}

/// A side street crossing the canyon, with its pulsing cross-street jet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideStreet {
    /// along-street position `a_j` of the side street's centreline, m
    pub along_m: f64,
    /// width `w` of the side street, m
    pub width_m: f64,
    /// peak jet speed over the rooftop wind, `c_j`, dimensionless
    pub speed_ratio: f64,
    /// the wall the jet enters through, `s_j`: `+1` (at `y = +W`, blowing toward `-n`) or `-1`
    pub from_side: f64,
    /// pulsation period `T_j`, s
    pub period_s: f64,
}

fn default_canyon_exponent() -> f64 {
    0.3
}

impl CanyonConfig {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        finite_all("origin_m", &self.origin_m)?;
        finite_all("direction", &self.direction)?;
        if Vector2::from(self.direction).norm() < 1e-9 {
            return Err(SimError::invalid("direction[0]", self.direction[0], "part of a non-zero direction vector"));
        }
        positive("half_width_m", self.half_width_m)?;
        positive("building_height_m", self.building_height_m)?;
        finite("ground_z_m", self.ground_z_m)?;
        non_negative("speed_mps", self.speed_mps)?;
        non_negative("height_exponent", self.height_exponent)?;
        for (k, w) in self.wakes.iter().enumerate() {
            let at = |n: &str| format!("wakes[{k}].{n}");
            finite(&at("along_m"), w.along_m)?;
            finite(&at("lateral_m"), w.lateral_m)?;
            positive(&at("diameter_m"), w.diameter_m)?;
            if !(w.deficit.is_finite() && (0.0..=1.0).contains(&w.deficit)) {
                return Err(SimError::invalid(at("deficit"), w.deficit, "in [0, 1]"));
            }
            positive(&at("strouhal"), w.strouhal)?;
            finite(&at("lateral_amplitude_mps"), w.lateral_amplitude_mps)?;
            positive(&at("decay_length_m"), w.decay_length_m)?;
        }
        for (k, j) in self.side_streets.iter().enumerate() {
            let at = |n: &str| format!("side_streets[{k}].{n}");
            finite(&at("along_m"), j.along_m)?;
            positive(&at("width_m"), j.width_m)?;
            non_negative(&at("speed_ratio"), j.speed_ratio)?;
            if j.from_side != 1.0 && j.from_side != -1.0 {
                return Err(SimError::invalid(at("from_side"), j.from_side, "+1 or -1"));
            }
            positive(&at("period_s"), j.period_s)?;
        }
        if let Some(v) = &self.vortex {
            non_negative("vortex.cross_ratio", v.cross_ratio)?;
            non_negative("vortex.downwash_ratio", v.downwash_ratio)?;
            positive("vortex.period_s", v.period_s)?;
        }
        Ok(())
    }

    /// Canyon wind at time `t` (s) and position `p` (m), m/s, with every side-street jet and
    /// the vortex's veer at phase 0 ([`Canyon::sample`] uses the drawn phases).
    #[must_use]
    pub fn sample(&self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        self.sample_with_phases(t, p, &[], 0.0)
    }

    /// The cross-street wind `U_c(t)` driving the vortex at veer phase `phi_v`, m/s (0 without
    /// a vortex).
    #[must_use]
    pub fn cross_wind_mps(&self, t: f64, phi_v: f64) -> f64 {
        self.vortex.map_or(0.0, |v| v.cross_ratio * self.speed_mps * (std::f64::consts::TAU * t / v.period_s + phi_v).cos())
    }

    /// Canyon wind at time `t` (s) and position `p` (m), m/s, with the side-street jets at
    /// phases `phases` (one per side street; missing ones are 0) and the veer at `phi_v`.
    #[must_use]
    pub fn sample_with_phases(&self, t: f64, p: &Vector3<f64>, phases: &[f64], phi_v: f64) -> Vector3<f64> {
        let d = Vector2::from(self.direction).normalize();
        let n = Vector2::new(-d.y, d.x);
        let rel = Vector2::new(p.x - self.origin_m[0], p.y - self.origin_m[1]);
        let a = rel.dot(&d);
        let y = rel.dot(&n);
        let h = p.z - self.ground_z_m;
        let big_h = self.building_height_m;
        let mut u = if h <= 0.0 {
            0.0
        } else if h < big_h {
            let q = (y.abs() / self.half_width_m).min(1.0);
            self.speed_mps * (h / big_h).powf(self.height_exponent) * (1.0 - q.powi(4))
        } else {
            self.speed_mps
        };
        let mut lateral = 0.0;
        if h > 0.0 && h < big_h {
            let profile = self.speed_mps * (h / big_h).powf(self.height_exponent);
            for (k, j) in self.side_streets.iter().enumerate() {
                let phi = phases.get(k).copied().unwrap_or(0.0);
                let da = (a - j.along_m) / (0.5 * j.width_m);
                let pulse = (std::f64::consts::PI * t / j.period_s + phi).sin().powi(2);
                lateral -= j.from_side * j.speed_ratio * profile * (-da * da).exp() * pulse;
            }
            for w in &self.wakes {
                let s = a - w.along_m;
                if s <= 0.0 {
                    continue;
                }
                let b = 0.5 * w.diameter_m + 0.1 * s;
                let dy = (y - w.lateral_m) / b;
                let g = (-s / w.decay_length_m).exp() * (-dy * dy).exp();
                u *= 1.0 - w.deficit * g;
                let f = w.strouhal * self.speed_mps / w.diameter_m;
                let delay = if self.speed_mps > 0.0 { s / self.speed_mps } else { 0.0 };
                lateral += w.lateral_amplitude_mps * g * (std::f64::consts::TAU * f * (t - delay)).sin();
            }
        }
        let mut vertical = 0.0;
        if let Some(v) = &self.vortex {
            if h > 0.0 && h < big_h && y.abs() < self.half_width_m {
                let uc = self.cross_wind_mps(t, phi_v);
                let eta = (y + self.half_width_m) / (2.0 * self.half_width_m);
                let zeta = h / big_h;
                let pi = std::f64::consts::PI;
                lateral -= v.downwash_ratio * uc * (2.0 * self.half_width_m / big_h) * (pi * eta).sin() * (pi * zeta).cos();
                vertical = v.downwash_ratio * uc * (pi * eta).cos() * (pi * zeta).sin();
            }
        }
        let w = d * u + n * lateral;
        Vector3::new(w.x, w.y, vertical)
    }
}

/// Runtime canyon: the configuration, the side-street jets' phases and the vortex's veer phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Canyon {
    config: CanyonConfig,
    phases: Vec<f64>,
    veer_phase: f64,
}

impl Canyon {
    /// The canyon of `config`: jet phases drawn uniformly in `[0, pi)` from `rng`, then the
    /// veer phase in `[0, 2 pi)` when there is a vortex (a canyon without either draws
    /// nothing).
    ///
    /// # Errors
    /// As [`CanyonConfig::validate`].
    pub fn new(config: CanyonConfig, mut rng: ChaCha8Rng) -> Result<Self, SimError> {
        config.validate()?;
        let phases = config.side_streets.iter().map(|_| std::f64::consts::PI * rng.random::<f64>()).collect();
        let veer_phase = if config.vortex.is_some() { std::f64::consts::TAU * rng.random::<f64>() } else { 0.0 };
        Ok(Self { config, phases, veer_phase })
    }

    /// The vortex's veer phase `phi_v`, rad (0 without a vortex).
    #[must_use]
    pub fn veer_phase(&self) -> f64 {
        self.veer_phase
    }

    /// The jets' phases, rad.
    #[must_use]
    pub fn phases(&self) -> &[f64] {
        &self.phases
    }

    /// Wind at time `t` (s) and position `p` (m), m/s.
    #[must_use]
    pub fn sample(&self, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
        self.config.sample_with_phases(t, p, &self.phases, self.veer_phase)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    const U: f64 = 8.0;

    /// The canyon of the presets (walls at y = +-5 m, rooftops at 20 m) with neither wakes, jets
    /// nor vortex.
    fn street() -> CanyonConfig {
        CanyonConfig {
            origin_m: [0.0, 0.0],
            direction: [1.0, 0.0],
            half_width_m: 5.0,
            building_height_m: 20.0,
            ground_z_m: 0.0,
            speed_mps: U,
            height_exponent: 0.3,
            wakes: vec![],
            side_streets: vec![],
            vortex: None,
        }
    }

    fn vortex() -> CanyonVortex {
        CanyonVortex { cross_ratio: 0.5, downwash_ratio: 0.3, period_s: 40.0 }
    }

    #[test]
    fn scaling_at_4_mps_is_v1_and_grows_with_the_wind() {
        let v1 = CanyonScaling::new(4.0);
        assert_eq!(v1.turbulence_sigma_mps(), [0.8, 0.8, 0.4]);
        assert_eq!(v1.wake_lateral_mps(), 1.5);
        assert_eq!(v1.gust_amplitude_mps(), [1.0, 2.5]);
        assert_eq!(v1.torque_std_nm(), 0.015);
        let k = CanyonScaling::new(U);
        assert_eq!(k.turbulence_sigma_mps(), [1.6, 1.6, 0.8], "velocities linear in U");
        assert!((k.torque_std_nm() - 0.06).abs() < 1e-15, "torque quadratic in U: {}", k.torque_std_nm());
    }

    #[test]
    fn side_street_jet_blows_away_from_its_wall_and_only_below_the_roofs() {
        let jet = SideStreet { along_m: 0.0, width_m: 4.0, speed_ratio: 1.0, from_side: 1.0, period_s: 20.0 };
        let c = CanyonConfig { side_streets: vec![jet], ..street() };
        let profile = U * 0.5f64.powf(0.3);
        // P(t) = sin^2(pi t / T): calm at t = 0, peak at t = T / 2
        let calm = c.sample(0.0, &Vector3::new(0.0, 0.0, 10.0));
        assert!(calm.y.abs() < 1e-12, "calm at phase 0: {calm:?}");
        let peak = c.sample(10.0, &Vector3::new(0.0, 0.0, 10.0));
        assert!((peak.y + profile).abs() < 1e-9, "from y = +W toward -y at c U (h/H)^alpha: {peak:?}");
        // Gaussian across the side street's width: e^-1 at a = w / 2
        let edge = c.sample(10.0, &Vector3::new(2.0, 0.0, 10.0));
        assert!((edge.y / peak.y - (-1.0f64).exp()).abs() < 1e-9, "{edge:?}");
        let other = CanyonConfig { side_streets: vec![SideStreet { from_side: -1.0, ..jet }], ..street() };
        assert!(other.sample(10.0, &Vector3::new(0.0, 0.0, 10.0)).y > 0.0, "from y = -W toward +y");
        assert!(c.sample(10.0, &Vector3::new(0.0, 0.0, 25.0)).y.abs() < 1e-12, "no jet above the roofs");
    }

    #[test]
    fn vortex_downwash_at_the_downwind_wall_follows_the_cross_wind_at_the_roof() {
        let c = CanyonConfig { vortex: Some(vortex()), ..street() };
        let v = vortex();
        // t = 0, phase 0: U_c = c U > 0, toward +y
        let uc = c.cross_wind_mps(0.0, 0.0);
        assert!((uc - v.cross_ratio * U).abs() < 1e-12);
        let near = 5.0 - 1e-6;
        let down = c.sample(0.0, &Vector3::new(0.0, near, 10.0));
        let up = c.sample(0.0, &Vector3::new(0.0, -near, 10.0));
        assert!((down.z + v.downwash_ratio * uc).abs() < 1e-6, "downwash k U_c at y = +W, mid height: {down:?}");
        assert!((up.z - v.downwash_ratio * uc).abs() < 1e-6, "upwash at y = -W: {up:?}");
        let roof = c.sample(0.0, &Vector3::new(0.0, 0.0, 20.0 - 1e-6));
        let street_level = c.sample(0.0, &Vector3::new(0.0, 0.0, 1e-6));
        let peak_n = v.downwash_ratio * uc * (2.0 * 5.0 / 20.0);
        assert!((roof.y - peak_n).abs() < 1e-6, "with the cross wind at the roof: {roof:?}");
        assert!((street_level.y + peak_n).abs() < 1e-6, "against it at street level: {street_level:?}");
        // half a veer period later the cross wind and the vortex reverse
        assert!(c.sample(20.0, &Vector3::new(0.0, near, 10.0)).z > 0.0);
        assert_eq!(c.sample(0.0, &Vector3::new(0.0, 0.0, 25.0)).z, 0.0, "no vortex above the roofs");
    }

    #[test]
    fn canyon_without_wakes_is_divergence_free() {
        let jet = SideStreet { along_m: 1.0, width_m: 4.0, speed_ratio: 1.0, from_side: 1.0, period_s: 17.0 };
        let c = CanyonConfig { vortex: Some(vortex()), side_streets: vec![jet], ..street() };
        let e = 1e-5;
        for &(x, y, z, t) in &[(0.0, 1.0, 10.0, 3.0), (2.0, -3.0, 4.0, 11.0), (-1.0, 4.0, 17.0, 29.0)] {
            let f = |dx: f64, dy: f64, dz: f64| c.sample(t, &Vector3::new(x + dx, y + dy, z + dz));
            let div = (f(e, 0.0, 0.0).x - f(-e, 0.0, 0.0).x + f(0.0, e, 0.0).y - f(0.0, -e, 0.0).y + f(0.0, 0.0, e).z
                - f(0.0, 0.0, -e).z)
                / (2.0 * e);
            assert!(div.abs() < 1e-5, "div at ({x}, {y}, {z}): {div}");
        }
    }

    #[test]
    fn phases_are_drawn_per_seed_and_v1_draws_nothing() {
        let jets = vec![
            SideStreet { along_m: -4.0, width_m: 4.0, speed_ratio: 1.0, from_side: 1.0, period_s: 17.0 },
            SideStreet { along_m: 4.0, width_m: 4.0, speed_ratio: 1.0, from_side: -1.0, period_s: 23.0 },
        ];
        let c = CanyonConfig { vortex: Some(vortex()), side_streets: jets, ..street() };
        let make = |seed| Canyon::new(c.clone(), ChaCha8Rng::seed_from_u64(seed)).expect("valid");
        let (a, b, other) = (make(3), make(3), make(4));
        assert_eq!(a, b, "same seed, same phases");
        assert_ne!(a.phases(), other.phases());
        assert!(a.phases().iter().all(|p| (0.0..std::f64::consts::PI).contains(p)));
        assert!((0.0..std::f64::consts::TAU).contains(&a.veer_phase()));
        let p = Vector3::new(1.0, 2.0, 10.0);
        assert_eq!(a.sample(5.0, &p), b.sample(5.0, &p));
        let v1 = Canyon::new(street(), ChaCha8Rng::seed_from_u64(3)).expect("valid");
        assert!(v1.phases().is_empty() && v1.veer_phase() == 0.0);
        assert_eq!(v1.sample(5.0, &p), street().sample(5.0, &p));
    }

    #[test]
    fn validation_names_the_field() {
        let bad = CanyonConfig { vortex: Some(CanyonVortex { period_s: 0.0, ..vortex() }), ..street() };
        assert!(matches!(bad.validate(), Err(SimError::InvalidParameter { ref field, .. }) if field == "vortex.period_s"));
        let bad = CanyonConfig { side_streets: vec![SideStreet { along_m: 0.0, width_m: 4.0, speed_ratio: 1.0, from_side: 0.5, period_s: 9.0 }], ..street() };
        assert!(matches!(bad.validate(), Err(SimError::InvalidParameter { ref field, .. }) if field == "side_streets[0].from_side"));
    }
}
