//! The learned regulator: a Transformer of `quadgain-nn` (the Table-2 layout at any size; the
//! shipped one is a 32-wide student distilled from a Table-2 network) behind the [`Regulator`]
//! interface, so the Rust binary, the Gymnasium env and the batch all fly it without Python.
//!
//! Each control period the feature window (oldest first, `W x 20`) is copied into a
//! preallocated buffer and run through the network's allocation-free forward pass; the 12 f32
//! outputs (already in `[-1, 1]` by the final tanh, and within the manifest's `output_bounds`,
//! which the forward pass applies) become `alpha`.
use std::sync::Arc;

use quadgain_nn::{Transformer, Workspace};

use crate::error::ControlError;
use crate::features::{FeatureWindow, FEATURES_PER_STEP};
use crate::regulator::Regulator;

/// A Transformer network supplying `alpha`.
pub struct LearnedRegulator {
    net: Arc<Transformer>,
    ws: Workspace,
    window: Vec<f32>,
    out: [f32; 12],
}

impl LearnedRegulator {
    /// Wrap a loaded network (shared between regulators; each has its own workspace).
    ///
    /// # Errors
    /// [`ControlError::RegulatorFeatures`] if the network's input is not `W x 20`.
    pub fn new(net: Arc<Transformer>) -> Result<Self, ControlError> {
        if net.architecture().features != FEATURES_PER_STEP {
            return Err(ControlError::RegulatorFeatures { network: net.architecture().features, features: FEATURES_PER_STEP });
        }
        let ws = Workspace::new(&net);
        let n = net.architecture().window * FEATURES_PER_STEP;
        Ok(Self { net, ws, window: vec![0.0; n], out: [0.0; 12] })
    }

    /// The window length W the network was exported with.
    #[must_use]
    pub fn window_len(&self) -> usize {
        self.net.architecture().window
    }
}

impl Regulator for LearnedRegulator {
    fn name(&self) -> &'static str {
        "transformer"
    }

    fn reset(&mut self) {}

    fn alpha(&mut self, window: &FeatureWindow, out: &mut [f64; 12]) -> Result<(), ControlError> {
        if window.window() != self.net.architecture().window {
            return Err(ControlError::RegulatorWindow { loop_window: window.window(), network: self.net.architecture().window });
        }
        window.as_slice_ordered(&mut self.window)?;
        self.net.forward(&mut self.ws, &self.window, &mut self.out)?;
        for (o, &a) in out.iter_mut().zip(self.out.iter()) {
            *o = f64::from(a);
        }
        Ok(())
    }
}
