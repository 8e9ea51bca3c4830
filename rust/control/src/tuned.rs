//! The fixed gains each controller flies with, as written by the tuner (`quadgain tune`).
//!
//! `tuned/gains.json` at the repository root is embedded at compile time, so the binary and the
//! Python env fly the same gains with no file at run time. It records the command that wrote it.
//! A controller missing from the file flies the documented defaults
//! ([`PidGains::default`], [`CascadeGains::default`], [`MpcConfig::default`]'s weights).
use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::error::ControlError;
use crate::flight::{CascadeGains, ControllerGains, ControllerKind};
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
    /// [`ControlError::Config`] naming the file and serde's field message, or an unknown
    /// controller name.
    pub fn from_json(text: &str, source: &str) -> Result<Self, ControlError> {
        let t: Self = serde_json::from_str(text).map_err(|e| ControlError::Config(format!("{source}: {e}")))?;
        for (name, g) in &t.controllers {
            ControllerKind::from_name(name).map_err(|e| ControlError::Config(format!("{source}: {e}")))?;
            g.pid.validate().map_err(|e| ControlError::Config(format!("{source}: controllers.{name}: {e}")))?;
            if let Some(c) = &g.cascade {
                c.validate().map_err(|e| ControlError::Config(format!("{source}: controllers.{name}: {e}")))?;
            }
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
    }
}

/// The gains `kind` flies with: its tuned entry; the hybrid (whose regulator adapts around
/// fixed base gains) uses `hybrid-fixed`'s; defaults where the file has no entry.
#[must_use]
pub fn gains(kind: ControllerKind) -> ControllerGains {
    let key = if kind == ControllerKind::Hybrid { ControllerKind::HybridFixed } else { kind };
    embedded().controllers.get(key.name()).copied().unwrap_or_else(|| defaults(kind))
}
