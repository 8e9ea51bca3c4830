//! `Regulator`: the pure-Rust Transformer (`quadgain_nn`) behind a Python callable, so a trained
//! regulator runs in the env (or anywhere) without torch.
use std::path::PathBuf;

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use quadgain_control::regulators;
use quadgain_nn::{BatchWorkspace, Transformer, Workspace, OUTPUTS};

use crate::errors::{raise, IntoPy};

/// Windows per chunk of the batched forward pass (the batch workspace's capacity).
const BATCH_CAPACITY: usize = 64;

/// A loaded export of `training/export.py`, evaluated by the Rust forward pass.
#[pyclass(name = "Regulator", module = "quadgain._core")]
pub struct PyRegulator {
    net: Transformer,
    ws: Workspace,
    batch_ws: BatchWorkspace,
    input: Vec<f32>,
    out: Vec<f32>,
    /// `None` for the shipped (embedded) regulator
    weights: Option<PathBuf>,
    /// `None` for the shipped (embedded) regulator
    manifest: Option<PathBuf>,
}

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")),
    }
}

// PyO3 extracts arguments by value (`PathBuf`).
#[allow(clippy::needless_pass_by_value)]
#[pymethods]
impl PyRegulator {
    /// Load the export named by `path`: the folder `quadgain-export --out DIR` writes, its
    /// `.json` manifest, its `.safetensors` weights or their stem (the weights file is the one
    /// the manifest's `weights_file` names). `None`: the shipped regulator embedded in the
    /// extension (`tuned/regulator.*`, the `quadgain` binary's default for `hybrid`).
    #[new]
    #[pyo3(signature = (path=None))]
    fn new(py: Python<'_>, path: Option<PathBuf>) -> PyResult<Self> {
        let (net, weights, manifest) = match path {
            Some(path) => {
                let (net, w, m) = py.allow_threads(|| Transformer::load_export_with_paths(&path)).py_err(py)?;
                (net, Some(w), Some(m))
            }
            None => {
                let net = Transformer::from_bytes(regulators::SHIPPED_WEIGHTS, regulators::SHIPPED_MANIFEST).py_err(py)?;
                (net, None, None)
            }
        };
        let ws = Workspace::new(&net);
        let batch_ws = BatchWorkspace::new(&net, BATCH_CAPACITY);
        Ok(Self { ws, batch_ws, input: Vec::new(), out: Vec::new(), weights, manifest, net })
    }

    /// `alpha` for `obs`: `(W, F)` float32 -> `(12,)` float64, or `(N, W, F)` -> `(N, 12)`.
    fn __call__<'py>(&mut self, py: Python<'py>, obs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (w, f) = (self.net.architecture().window, self.net.architecture().features);
        let Ok(array) = obs.downcast::<PyArrayDyn<f32>>() else {
            let described = match obs.getattr("dtype").and_then(|d| d.str()) {
                Ok(dtype) => {
                    let shape = obs.getattr("shape").and_then(|s| s.str()).map_or_else(|_| "?".into(), |s| s.to_string());
                    format!("obs has dtype {dtype} and shape {shape}")
                }
                Err(_) => format!("obs is a {}, not a numpy array", obs.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())),
            };
            return Err(raise(py, "RegulatorError", format!("{described}; expected a float32 array of shape ({w}, {f}) or (N, {w}, {f})")));
        };
        let shape = array.shape().to_vec();
        let batch = match shape.as_slice() {
            [sw, sf] if *sw == w && *sf == f => None,
            [n, sw, sf] if *n > 0 && *sw == w && *sf == f => Some(*n),
            _ => {
                return Err(raise(
                    py,
                    "RegulatorError",
                    format!("obs has shape {}; the regulator takes ({w}, {f}) or (N, {w}, {f}) with N >= 1", shape_str(&shape)),
                ))
            }
        };
        let readonly = array.try_readonly().map_err(|e| raise(py, "RegulatorError", format!("obs cannot be read: {e}")))?;
        self.input.clear();
        // C order is the layout the network reads; any other (Fortran order, strided views)
        // is copied in logical order.
        match readonly.as_slice() {
            Ok(s) if readonly.is_c_contiguous() => self.input.extend_from_slice(s),
            _ => self.input.extend(readonly.as_array().iter().copied()),
        }
        drop(readonly);
        let n = batch.unwrap_or(1);
        self.out.resize(n * OUTPUTS, 0.0);
        let Self { net, ws, batch_ws, input, out, .. } = self;
        if batch.is_some() {
            py.allow_threads(|| net.forward_batch(batch_ws, input, out)).py_err(py)?;
        } else {
            let mut alpha = [0.0f32; OUTPUTS];
            net.forward(ws, input, &mut alpha).py_err(py)?;
            out.copy_from_slice(&alpha);
        }
        let alpha: Vec<f64> = self.out.iter().map(|&a| f64::from(a)).collect();
        let alpha = PyArray1::from_vec(py, alpha);
        Ok(match batch {
            None => alpha.into_any(),
            Some(n) => alpha.reshape([n, OUTPUTS])?.into_any(),
        })
    }

    /// Observation window W the network was exported for.
    #[getter]
    fn window(&self) -> usize {
        self.net.architecture().window
    }

    /// Features per step F (20).
    #[getter]
    fn features(&self) -> usize {
        self.net.architecture().features
    }

    /// Names of the 12 outputs, in order (`kp_roll`, ...).
    #[getter]
    fn output_names(&self) -> Vec<String> {
        self.net.manifest().output_names.clone()
    }

    /// The weights file loaded (`None`: the shipped regulator, embedded).
    #[getter]
    fn weights_path(&self) -> Option<PathBuf> {
        self.weights.clone()
    }

    /// The manifest file loaded (`None`: the shipped regulator, embedded).
    #[getter]
    fn manifest_path(&self) -> Option<PathBuf> {
        self.manifest.clone()
    }

    /// Whether this is the shipped (embedded) regulator.
    #[getter]
    fn shipped(&self) -> bool {
        self.manifest.is_none()
    }

    /// The shipped regulator's manifest (JSON text, with its `provenance`: the command, seeds,
    /// budget and evaluation that made it); `None` for a regulator loaded from a file.
    #[getter]
    fn shipped_manifest(&self) -> Option<&'static str> {
        self.manifest.is_none().then_some(regulators::SHIPPED_MANIFEST)
    }

    fn __repr__(&self) -> String {
        match &self.manifest {
            Some(m) => format!("Regulator(manifest={:?}, window={})", m.display().to_string(), self.window()),
            None => format!("Regulator(shipped, window={})", self.window()),
        }
    }
}
