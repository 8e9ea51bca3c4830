//! The fixed gains each controller flies with, as written by the tuner (`quadgain tune`).
//!
//! `tuned/gains.json` at the repository root is embedded at compile time, so the binary and the
//! Python env fly the same gains with no file at run time. It records the command that wrote it.
//! A controller missing from the file flies the documented defaults
//! ([`PidGains::default`], [`CascadeGains::default`], [`MpcConfig::default`]'s weights,
//! [`Se3Gains::default`], [`IndiGains::default`], [`L1Config::default`]).
use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::flight::{CascadeGains, ControllerGains, ControllerKind, FlightConfig};
use crate::geometric::Se3Gains;
use crate::indi::IndiGains;
use crate::l1::L1Config;
use crate::mpc::MpcConfig;
use crate::pid::PidGains;

/// The embedded file.
pub const TUNED_JSON: &str = include_str!("../../../tuned/gains.json");

/// Contents of `tuned/gains.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TunedGains {
    /// the command that wrote the file
    pub command: String,
    /// tuner settings and results, for the record
    pub report: serde_json::Value,
    /// gains by controller name (`cascade-pid`, ...)
    pub controllers: BTreeMap<String, ControllerGains>,
}

impl TunedGains {
    /// Parse a gains file (`source` names it in errors).
    ///
    /// # Errors
    /// [`ControlError::GainsJson`] naming the file and serde's field message, or
    /// [`ControlError::GainsEntry`] naming the file and the controller (unknown name, invalid
    /// gains).
    pub fn from_json(text: &str, source: &str) -> Result<Self, ControlError> {
        let t: Self = serde_json::from_str(text).map_err(|e| ControlError::GainsJson { file: source.to_string(), source: e })?;
        for (name, g) in &t.controllers {
            let entry = |e: ControlError| ControlError::GainsEntry { file: source.to_string(), controller: name.clone(), source: Box::new(e) };
            let kind = ControllerKind::from_name(name).map_err(entry)?;
            g.pid.validate().map_err(entry)?;
            // the gain certificate of the loop these gains fly in (docs/CONTROL.md)
            let mut config = FlightConfig::default();
            config.apply_gains(g);
            config.check_base_gains(kind).map_err(entry)?;
            if let Some(c) = &g.cascade {
                c.validate().map_err(entry)?;
            }
            if let Some(s) = &g.se3 {
                s.validate().map_err(entry)?;
            }
            config.validate().map_err(entry)?;
        }
        Ok(t)
    }
}

/// The embedded tuned gains (parsed once).
///
/// # Panics
/// Never at run time: the embedded file is parsed by this crate's tests.
#[must_use]
pub fn embedded() -> &'static TunedGains {
    static CELL: OnceLock<TunedGains> = OnceLock::new();
    CELL.get_or_init(|| TunedGains::from_json(TUNED_JSON, "tuned/gains.json").expect("embedded tuned/gains.json is checked by tests"))
}

/// Default gains of a controller (before tuning).
#[must_use]
pub fn defaults(kind: ControllerKind) -> ControllerGains {
    let m = MpcConfig::default();
    ControllerGains {
        pid: PidGains::default(),
        cascade: (kind == ControllerKind::CascadePid).then(CascadeGains::default),
        mpc_weights: kind.uses_mpc().then_some([m.q_pos_xy, m.q_pos_z, m.q_vel_xy, m.q_vel_z]),
        se3: matches!(kind, ControllerKind::Se3 | ControllerKind::L1Se3).then(Se3Gains::default),
        indi: (kind == ControllerKind::Indi).then(IndiGains::default),
        l1: (kind == ControllerKind::L1Se3).then(L1Config::default),
    }
}

/// The gains `kind` flies with: its tuned entry; the hybrid (whose regulator adapts around
/// fixed base gains) uses `hybrid-fixed`'s; defaults where the file has no entry.
#[must_use]
pub fn gains(kind: ControllerKind) -> ControllerGains {
    let key = if kind == ControllerKind::Hybrid { ControllerKind::HybridFixed } else { kind };
    embedded().controllers.get(key.name()).copied().unwrap_or_else(|| defaults(kind))
}

/// The loop configuration `kind` is evaluated with (its tuned gains, the default window and
/// rates): `config_with(kind, DEFAULT_WINDOW, 20)`.
#[must_use]
pub fn config_for(kind: ControllerKind) -> FlightConfig {
    let d = FlightConfig::default();
    config_with(kind, d.window, d.outer_hz)
}

/// The one builder of a loop configuration: `kind`'s tuned gains, observation window `window`
/// (periods) and MPC + regulator rate `outer_hz` (the MPC's period follows it). The CLI's
/// flights ([`config_for`]) and the learning environment (`quadgain_env::EnvConfig`) both call
/// it, so a flight of the binary and an env episode with the same seed fly the same loop.
#[must_use]
pub fn config_with(kind: ControllerKind, window: usize, outer_hz: u32) -> FlightConfig {
    let mut c = FlightConfig::default();
    c.apply_gains(&gains(kind));
    c.window = window;
    c.outer_hz = outer_hz;
    c.mpc.dt_s = 1.0 / f64::from(outer_hz.max(1));
    c
}
