//! Where the adaptive controllers' regulator comes from: the **shipped** network (embedded in
//! the binary, like the tuned gains) or an export a user names.
//!
//! `tuned/regulator.json` and `tuned/regulator.safetensors` at the repository root are the
//! regulator `make regulator` trains (its manifest's `provenance` records the command, seeds,
//! budget and results); they are embedded at compile time with `include_str!` /
//! `include_bytes!`, so `quadgain fly --controller hybrid` and `quadgain.load_regulator()` fly
//! it with no file at run time. `--regulator FILE` (or `load_regulator(path)`) replaces it.
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use quadgain_nn::{NnError, Transformer};

use crate::error::ControlError;
use crate::flight::ControllerKind;
use crate::learned::LearnedRegulator;
use crate::regulator::{Regulator, ZeroRegulator};

/// The shipped regulator's manifest (embedded).
pub const SHIPPED_MANIFEST: &str = include_str!("../../../tuned/regulator.json");
/// The shipped regulator's weights (embedded).
pub const SHIPPED_WEIGHTS: &[u8] = include_bytes!("../../../tuned/regulator.safetensors");
/// The name the shipped regulator goes by in rows and logs.
pub const SHIPPED_NAME: &str = "shipped";

/// The shipped network, parsed and checked once per process.
///
/// # Errors
/// [`ControlError::Network`] if the embedded files do not form a valid export (this crate's
/// tests load it, so a build that passes them never fails here).
pub fn shipped() -> Result<Arc<Transformer>, ControlError> {
    static CELL: OnceLock<Result<Arc<Transformer>, String>> = OnceLock::new();
    let parsed = CELL.get_or_init(|| {
        Transformer::from_bytes(SHIPPED_WEIGHTS, SHIPPED_MANIFEST).map(Arc::new).map_err(|e| e.to_string())
    });
    match parsed {
        Ok(net) => Ok(Arc::clone(net)),
        // Re-parse for a typed error (NnError is not Clone); reached only by a corrupt build.
        Err(_) => Transformer::from_bytes(SHIPPED_WEIGHTS, SHIPPED_MANIFEST)
            .map(Arc::new)
            .map_err(|e| ControlError::Network(NnError::InFile { path: PathBuf::from("tuned/regulator.safetensors (embedded)"), source: Box::new(e) })),
    }
}

/// Where a [`RegulatorSource`]'s network came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RegulatorOrigin {
    /// No network: every controller flies `alpha = 0`, and `hybrid` is refused.
    None,
    /// The embedded network of `tuned/regulator.*`.
    Shipped,
    /// An export read from this file (the manifest).
    File(PathBuf),
}

/// The network the adaptive controllers fly, shared by every run that flies it.
#[derive(Clone)]
pub struct RegulatorSource {
    net: Option<Arc<Transformer>>,
    origin: RegulatorOrigin,
    /// the files read: `[manifest, weights]` of a [`Self::file`] export, else none
    files: Vec<PathBuf>,
}

impl std::fmt::Debug for RegulatorSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RegulatorSource").field("origin", &self.origin).finish_non_exhaustive()
    }
}

impl RegulatorSource {
    /// No network: the fixed gains everywhere (`hybrid` is refused by [`Self::make`]).
    #[must_use]
    pub fn none() -> Self {
        Self { net: None, origin: RegulatorOrigin::None, files: Vec::new() }
    }

    /// The shipped (embedded) regulator.
    ///
    /// # Errors
    /// See [`shipped`].
    pub fn shipped() -> Result<Self, ControlError> {
        Ok(Self { net: Some(shipped()?), origin: RegulatorOrigin::Shipped, files: Vec::new() })
    }

    /// An export: the folder `quadgain-export --out DIR` writes, its `.json` manifest, its
    /// `.safetensors` file or their stem ([`Transformer::load_export`]).
    ///
    /// # Errors
    /// A missing file or an invalid export (naming the file and the tensor or field).
    pub fn file(path: &Path) -> Result<Self, ControlError> {
        let (net, weights, manifest) = Transformer::load_export_with_paths(path)?;
        let files = vec![manifest.clone(), weights];
        Ok(Self { net: Some(Arc::new(net)), origin: RegulatorOrigin::File(manifest), files })
    }

    /// `file` if given, else the shipped regulator (the CLI's `--regulator`).
    ///
    /// # Errors
    /// See [`Self::file`] and [`Self::shipped`].
    pub fn load(file: Option<&Path>) -> Result<Self, ControlError> {
        match file {
            Some(f) => Self::file(f),
            None => Self::shipped(),
        }
    }

    /// The files this source was read from (the manifest and the weights of an export; none
    /// for the shipped or no network): the inputs no output may replace.
    #[must_use]
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Where the network came from.
    #[must_use]
    pub fn origin(&self) -> &RegulatorOrigin {
        &self.origin
    }

    /// The network, if there is one.
    #[must_use]
    pub fn network(&self) -> Option<&Arc<Transformer>> {
        self.net.as_ref()
    }

    /// What the rows of a run of `kind` call its regulator: `zero` for the fixed-gain
    /// controllers and for a source without a network, `shipped`, or the manifest's path.
    #[must_use]
    pub fn label(&self, kind: ControllerKind) -> String {
        match (&self.origin, kind.adapts_gains()) {
            (_, false) | (RegulatorOrigin::None, _) => "zero".to_string(),
            (RegulatorOrigin::Shipped, true) => SHIPPED_NAME.to_string(),
            (RegulatorOrigin::File(p), true) => p.display().to_string(),
        }
    }

    /// A fresh regulator for one run of `kind`: none (`alpha = 0`) for the fixed-gain
    /// controllers; the network for the adaptive ones (the ablations `hybrid-no-smdob` and
    /// `hybrid-no-hinf` fly the same network as `hybrid`). Without a network the ablations fly
    /// `alpha = 0` and `hybrid` itself is refused, since it would be `hybrid-fixed` under
    /// another name.
    ///
    /// # Errors
    /// `hybrid` without a network; a network whose feature count is not the loop's.
    pub fn make(&self, kind: ControllerKind) -> Result<Box<dyn Regulator>, ControlError> {
        match (&self.net, kind) {
            (_, k) if !k.adapts_gains() => Ok(Box::new(ZeroRegulator)),
            (Some(net), _) => Ok(Box::new(LearnedRegulator::new(Arc::clone(net))?)),
            (None, ControllerKind::Hybrid) => Err(ControlError::MissingRegulator { controller: ControllerKind::Hybrid.name() }),
            (None, _) => Ok(Box::new(ZeroRegulator)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_regulator_loads_and_flies_every_adaptive_controller() {
        let src = RegulatorSource::shipped().expect("the embedded export is valid");
        assert_eq!(src.origin(), &RegulatorOrigin::Shipped);
        let net = src.network().expect("a network");
        assert_eq!(net.architecture().features, crate::FEATURES_PER_STEP);
        assert_eq!(net.architecture().outputs, 12);
        for kind in ControllerKind::ALL {
            let reg = src.make(kind).expect("every controller gets a regulator");
            assert_eq!(reg.name() == "zero", !kind.adapts_gains(), "{}", kind.name());
            assert_eq!(src.label(kind) == SHIPPED_NAME, kind.adapts_gains());
        }
        let manifest: serde_json::Value = serde_json::from_str(SHIPPED_MANIFEST).expect("json");
        let prov = manifest.get("provenance").expect("the shipped manifest records its provenance");
        for key in ["command", "git_rev", "seeds", "budget"] {
            assert!(prov.get(key).is_some(), "provenance.{key} missing");
        }
    }

    #[test]
    fn without_a_network_hybrid_is_refused_and_the_ablations_fly_zero() {
        let src = RegulatorSource::none();
        assert!(matches!(src.make(ControllerKind::Hybrid), Err(ControlError::MissingRegulator { .. })));
        assert_eq!(src.make(ControllerKind::HybridNoSmdob).expect("ablation").name(), "zero");
        assert_eq!(src.label(ControllerKind::Hybrid), "zero");
    }

    #[test]
    fn a_missing_export_file_is_named() {
        let err = RegulatorSource::file(Path::new("no/such/export.json")).expect_err("missing");
        assert!(err.to_string().contains("no/such/export"), "{err}");
    }
}
