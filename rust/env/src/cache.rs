//! Process-wide caches shared by every env of every batch: built paths and the immutable part
//! of the MPC. Both are keyed by the exact serialised inputs (floats round-trip), so a cached
//! value is only ever used for the inputs it was built from. Entries live as long as the
//! process.
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use quadgain_control::mpc::{MpcConfig, MpcShared, VehicleModel};
use quadgain_control::ControlError;
use quadgain_sim::path::Path;
use quadgain_sim::Scenario;

use crate::error::EnvError;

/// The built path of `scenario`: every env flying the same path and path options holds one
/// `Arc` of it, so 1024 envs cost one path's memory.
///
/// # Errors
/// The path cannot be built (the error names the file or field), or the cache is poisoned.
pub fn path(scenario: &Scenario) -> Result<Arc<Path>, EnvError> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<Path>>>> = OnceLock::new();
    let key = serde_json::to_string(&(&scenario.path, &scenario.path_options)).map_err(|source| EnvError::Json { what: "path cache key", source })?;
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(p) = cache.lock().map_err(|_| EnvError::CachePoisoned("path"))?.get(&key) {
        return Ok(Arc::clone(p));
    }
    let p = Arc::new(scenario.path.build(&scenario.path_options)?);
    cache.lock().map_err(|_| EnvError::CachePoisoned("path"))?.insert(key, Arc::clone(&p));
    Ok(p)
}

/// The immutable part of the MPC (prediction, factorised QP, Clarabel solver; about 0.9 MB)
/// for `config` and `vehicle`: every env whose loop flies the same MPC configuration and
/// nominal vehicle holds one `Arc` of it, so a batch builds it once and re-creating a loop on
/// a scenario change reuses it. The signature is the loop's MPC source
/// (`FlightLoop::with_shared_mpc`).
///
/// # Errors
/// The MPC cannot be built ([`ControlError`]: inadmissible gamma, solver setup).
pub fn mpc(config: &MpcConfig, vehicle: &VehicleModel) -> Result<Arc<MpcShared>, ControlError> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<MpcShared>>>> = OnceLock::new();
    // serialising these plain structs cannot fail; if it ever did, build without caching
    let Ok(key) = serde_json::to_string(&(config, vehicle)) else {
        return Ok(Arc::new(MpcShared::new(config.clone(), *vehicle)?));
    };
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    // held while building, so concurrent resets of a batch build one part, not several; a
    // poisoned lock only means another thread panicked: the map itself is still consistent
    let mut cache = cache.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(m) = cache.get(&key) {
        return Ok(Arc::clone(m));
    }
    let m = Arc::new(MpcShared::new(config.clone(), *vehicle)?);
    cache.insert(key, Arc::clone(&m));
    Ok(m)
}
