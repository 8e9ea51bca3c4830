//! The env's snapshot schema: everything that evolves in an env, with the format version and
//! the configuration's fingerprint, and its JSON form (checked key by key on the way in).
use quadgain_control::flight::FlightSnapshot;
use quadgain_sim::Scenario;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{EnvError, SnapshotError};

#[cfg(doc)]
use super::{Env, EnvConfig};

/// Everything that evolves in an env (serialised by [`Env::snapshot`]), stamped with the format
/// version and the fingerprint of the configuration it belongs to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSnapshot {
    pub(super) version: u32,
    pub(super) config_fingerprint: u64,
    pub(super) scenario: Scenario,
    /// the distribution episode being flown ([`EnvConfig::distribution`])
    #[serde(default)]
    pub(super) distribution_episode: Option<u64>,
    pub(super) flight: FlightSnapshot,
    pub(super) rng: ChaCha8Rng,
    pub(super) episodes: ChaCha8Rng,
    pub(super) episode_seed: u64,
    pub(super) steps: u64,
    pub(super) done: bool,
}

impl EnvSnapshot {
    /// The snapshot format this build writes and reads.
    pub const VERSION: u32 = 1;

    /// Serialise to JSON bytes (what the Python `snapshot()` returns).
    ///
    /// # Errors
    /// [`SnapshotError::Malformed`] if the state cannot be written as JSON.
    pub fn to_json(&self) -> Result<Vec<u8>, EnvError> {
        serde_json::to_vec(self).map_err(|source| SnapshotError::Malformed { at: String::new(), source }.into())
    }

    /// Parse JSON bytes: the format version is checked first, then every key (an unknown key
    /// or a wrong type is named). Whether it fits an env is checked by [`Env::restore`].
    ///
    /// # Errors
    /// [`SnapshotError::Version`] or [`SnapshotError::Malformed`].
    pub fn from_json(bytes: &[u8]) -> Result<Self, EnvError> {
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|source| SnapshotError::Malformed { at: String::new(), source })?;
        let version = value.get("version");
        if version.and_then(serde_json::Value::as_u64) != Some(u64::from(Self::VERSION)) {
            let found = version.map_or_else(|| "none".to_owned(), ToString::to_string);
            return Err(SnapshotError::Version { found, expected: Self::VERSION }.into());
        }
        serde_json::from_value(value.clone()).map_err(|source| {
            let at = Self::field_at_fault(&value).map_or_else(String::new, |f| format!(" (field `{f}`)"));
            SnapshotError::Malformed { at, source }.into()
        })
    }

    /// The first top-level field whose value does not parse as its type (serde's own message
    /// for a value error names no field).
    fn field_at_fault(value: &serde_json::Value) -> Option<&'static str> {
        fn bad<T: serde::de::DeserializeOwned>(v: Option<&serde_json::Value>) -> bool {
            v.is_some_and(|v| serde_json::from_value::<T>(v.clone()).is_err())
        }
        let v = |k| value.get(k);
        [
            ("config_fingerprint", bad::<u64>(v("config_fingerprint"))),
            ("scenario", bad::<Scenario>(v("scenario"))),
            ("flight", bad::<FlightSnapshot>(v("flight"))),
            ("rng", bad::<ChaCha8Rng>(v("rng"))),
            ("episodes", bad::<ChaCha8Rng>(v("episodes"))),
            ("episode_seed", bad::<u64>(v("episode_seed"))),
            ("steps", bad::<u64>(v("steps"))),
            ("done", bad::<bool>(v("done"))),
        ]
        .into_iter()
        .find_map(|(name, is_bad)| is_bad.then_some(name))
    }

    /// The fingerprint of the configuration the snapshot was taken under.
    #[must_use]
    pub fn config_fingerprint(&self) -> u64 {
        self.config_fingerprint
    }

    /// Steps taken in the snapshot's episode.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Whether the snapshot's episode had ended.
    #[must_use]
    pub fn is_done(&self) -> bool {
        self.done
    }
}
