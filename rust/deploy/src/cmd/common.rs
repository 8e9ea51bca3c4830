//! Pieces shared by the flying subcommands: scenario, controller and regulator selection.
use std::path::PathBuf;
use std::sync::Arc;

use quadgain_control::learned::LearnedRegulator;
use quadgain_control::regulator::{Regulator, ZeroRegulator};
use quadgain_control::{ControlError, ControllerKind};
use quadgain_nn::{export_paths, Transformer};
use quadgain_sim::path::PathSpec;
use quadgain_sim::Scenario;

use crate::error::CliError;

/// A scenario by built-in name or file, optionally with its path replaced by a trajectory file.
///
/// # Errors
/// Unknown name, unreadable or invalid file.
pub fn scenario(name: Option<&str>, file: Option<&PathBuf>, path_file: Option<&PathBuf>) -> Result<Scenario, CliError> {
    let mut s = match (name, file) {
        (_, Some(f)) => Scenario::from_file(f)?,
        (Some(n), None) => Scenario::builtin(n)?,
        (None, None) => return Err(CliError::Usage("name a scenario with --scenario NAME or --scenario-file FILE".into())),
    };
    if let Some(p) = path_file {
        s.path = PathSpec::File { path: p.display().to_string(), format: None };
    }
    Ok(s)
}

/// Controller names, with `all` expanded.
///
/// # Errors
/// An unknown name (listing the valid ones).
pub fn controllers(list: &str) -> Result<Vec<ControllerKind>, CliError> {
    if list == "all" {
        return Ok(ControllerKind::ALL.to_vec());
    }
    list.split(',').map(|n| ControllerKind::from_name(n.trim()).map_err(CliError::from)).collect()
}

/// A loaded regulator network, shared by the runs that fly it.
#[derive(Clone)]
pub struct RegulatorSource {
    net: Option<Arc<Transformer>>,
}

impl RegulatorSource {
    /// Load `--regulator FILE` (the `.json` manifest or the `.safetensors` file of an export).
    ///
    /// # Errors
    /// A missing file or an invalid export (naming the tensor or field).
    pub fn load(file: Option<&PathBuf>) -> Result<Self, CliError> {
        let net = match file {
            None => None,
            Some(f) => {
                let (weights, manifest) = export_paths(f);
                Some(Arc::new(Transformer::load(&weights, &manifest)?))
            }
        };
        Ok(Self { net })
    }

    /// Whether a network was given.
    #[must_use]
    pub fn is_some(&self) -> bool {
        self.net.is_some()
    }

    /// A fresh regulator for one run of `kind`: none (`alpha = 0`) for the fixed-gain
    /// controllers; the network for the adaptive ones. Without a network the ablations
    /// (`hybrid-no-smdob`, `hybrid-no-hinf`) fly `alpha = 0` (their rows say so), and `hybrid`
    /// itself is refused, since it would be `hybrid-fixed` under another name.
    ///
    /// # Errors
    /// `hybrid` without a network.
    pub fn make(&self, kind: ControllerKind) -> Result<Box<dyn Regulator>, ControlError> {
        match (&self.net, kind) {
            (_, k) if !k.adapts_gains() => Ok(Box::new(ZeroRegulator)),
            (Some(net), _) => Ok(Box::new(LearnedRegulator::new(Arc::clone(net))?)),
            (None, ControllerKind::Hybrid) => Err(ControlError::MissingRegulator { controller: ControllerKind::Hybrid.name() }),
            (None, _) => Ok(Box::new(ZeroRegulator)),
        }
    }
}
