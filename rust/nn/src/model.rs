//! The network: loading, validation and the forward-pass entry points.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use safetensors::{Dtype, SafeTensors};

use crate::forward::{BatchWorkspace, Forward, Workspace};
use crate::kernels::{strips, Gemm, STRIP};
use crate::manifest::{Architecture, Manifest, MAX_MANIFEST_BYTES, MAX_WEIGHTS_BYTES, OUTPUTS};
use crate::paths::manifest_in_dir;
use crate::{sha256_hex, NnError};

/// A linear layer stored transposed: `wt` is `(in, out)` row-major so that the inner
/// loop runs over contiguous output columns, and again in column strips
/// ([`strips`](crate::kernels::strips)) so that each tile reads its weights in order.
#[derive(Debug, Clone)]
pub(crate) struct Linear {
    wt: Vec<f32>,
    strips: Vec<f32>,
    b: Vec<f32>,
    n_in: usize,
    n_out: usize,
}

impl Linear {
    /// From PyTorch's `(out, in)` weight and `(out,)` bias.
    fn new(w: &[f32], b: Vec<f32>, n_out: usize, n_in: usize) -> Self {
        let mut wt = vec![0.0f32; n_in * n_out];
        for o in 0..n_out {
            for i in 0..n_in {
                wt[i * n_out + o] = w[o * n_in + i];
            }
        }
        let strips = strips(&wt, n_in, n_out);
        Self { wt, strips, b, n_in, n_out }
    }

    /// Gemm descriptor for `m` rows of `a` (row stride `lda`) through output columns
    /// `cols.0 .. cols.0 + cols.1`.
    pub(crate) fn gemm<'a>(
        &'a self,
        a: &'a [f32],
        lda: usize,
        m: usize,
        cols: (usize, usize),
        ldc: usize,
        accumulate: bool,
    ) -> Gemm<'a> {
        Gemm {
            a,
            lda,
            b: &self.wt[cols.0..],
            ldb: self.n_out,
            bias: Some(&self.b[cols.0..]),
            m,
            k: self.n_in,
            n: cols.1,
            ldc,
            accumulate,
            relu: false,
            skip_zeros: false,
            // a product through a strip boundary reads the strips from there
            strips: (cols.0 % STRIP == 0).then(|| &self.strips[cols.0 * self.n_in..]),
        }
    }

    pub(crate) fn all(&self) -> (usize, usize) {
        (0, self.n_out)
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Norm {
    pub(crate) g: Vec<f32>,
    pub(crate) b: Vec<f32>,
}

#[derive(Debug, Clone)]
pub(crate) struct Layer {
    pub(crate) norm1: Norm,
    pub(crate) qkv: Linear,
    pub(crate) out: Linear,
    pub(crate) norm2: Norm,
    pub(crate) fc1: Linear,
    pub(crate) fc2: Linear,
}

/// Source of [`Transformer::id`].
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

fn next_id() -> u64 {
    NEXT_ID.fetch_add(1, Ordering::Relaxed)
}

/// The instruction set of the forward pass, as [`pulp`] detected it at load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdLevel {
    /// x86-64 with AVX2 and FMA (pulp's `V3`): 8 f32 lanes, fused multiply-adds.
    Avx2Fma,
    /// The portable fallback: one lane, multiply then add.
    Scalar,
    /// Another SIMD level of pulp (e.g. NEON on aarch64).
    Other,
}

/// The gain-scheduling Transformer, loaded from an export of `training/export.py`.
///
/// Immutable after loading; share it freely (`&Transformer` is `Sync`). Each caller
/// needs its own [`Workspace`] (or [`BatchWorkspace`]).
#[derive(Debug, Clone)]
pub struct Transformer {
    manifest: Manifest,
    pub(crate) embed: Linear,
    pub(crate) pos: Vec<f32>,
    pub(crate) layers: Vec<Layer>,
    pub(crate) final_norm: Option<Norm>,
    pub(crate) head: Linear,
    simd: pulp::Arch,
    pub(crate) inv_scale: f32,
    /// Identifies these weights and this SIMD level within the process (clones share it):
    /// a workspace's embedding cache is valid for this model only.
    pub(crate) id: u64,
}

/// Raw tensors of a safetensors file, validated against an architecture.
struct Tensors<'a> {
    st: SafeTensors<'a>,
}

impl Tensors<'_> {
    fn take(&self, name: &str) -> Vec<f32> {
        // Presence, dtype, shape and finiteness were checked in `validate`.
        self.st
            .tensor(name)
            .map(|t| {
                t.data()
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect()
            })
            .unwrap_or_default()
    }

    fn validate(&self, arch: &Architecture) -> Result<(), NnError> {
        let location = "weights file";
        let specs = arch.tensor_specs();
        let mut names = self.st.names();
        names.sort();
        for name in names {
            if !specs.iter().any(|(n, _)| n == name) {
                return Err(NnError::ExtraTensor {
                    name: name.clone(),
                    location,
                });
            }
        }
        for (name, shape) in &specs {
            let t = self.st.tensor(name).map_err(|_| NnError::MissingTensor {
                name: name.clone(),
                location,
            })?;
            if t.dtype() != Dtype::F32 {
                return Err(NnError::DtypeMismatch {
                    name: name.clone(),
                    location,
                    actual: format!("{:?}", t.dtype()),
                });
            }
            if t.shape() != shape.as_slice() {
                return Err(NnError::ShapeMismatch {
                    name: name.clone(),
                    location,
                    expected: shape.clone(),
                    actual: t.shape().to_vec(),
                });
            }
            for (index, c) in t.data().chunks_exact(4).enumerate() {
                let value = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                if !value.is_finite() {
                    return Err(NnError::NonFiniteWeight {
                        name: name.clone(),
                        index,
                        value,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Reads at most `limit` bytes of `path` (a bounded reader: an unbounded file stops there).
fn read(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, NnError> {
    use std::io::Read;
    let io = |source| NnError::Io {
        path: path.to_path_buf(),
        source,
    };
    let too_large = || NnError::FileTooLarge {
        path: path.to_path_buf(),
        what,
        limit_bytes: limit,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    if file.metadata().is_ok_and(|m| m.is_file() && m.len() > limit) {
        return Err(too_large());
    }
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
}

fn in_file(path: &Path) -> impl Fn(NnError) -> NnError + '_ {
    move |e| match e {
        // these already name their file
        e @ (NnError::Io { .. } | NnError::FileTooLarge { .. } | NnError::InFile { .. }) => e,
        e => NnError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        },
    }
}

impl Transformer {
    /// Load an exported model from its safetensors file and JSON manifest. Each error names
    /// the file it is about: manifest errors the manifest, tensor, structure and checksum
    /// errors the weights file. Each file is read with a bounded reader
    /// ([`MAX_MANIFEST_BYTES`](crate::MAX_MANIFEST_BYTES),
    /// [`MAX_WEIGHTS_BYTES`](crate::MAX_WEIGHTS_BYTES)).
    ///
    /// # Errors
    /// [`NnError::Io`] or [`NnError::FileTooLarge`] if a file cannot be read, otherwise the
    /// errors of [`Transformer::from_bytes`] wrapped in [`NnError::InFile`].
    pub fn load(weights: &Path, manifest: &Path) -> Result<Self, NnError> {
        let text = read(manifest, MAX_MANIFEST_BYTES, "manifests")?;
        let text = String::from_utf8(text)
            .map_err(|e| NnError::ManifestJson {
                message: e.to_string(),
            })
            .map_err(in_file(manifest))?;
        let parsed = Manifest::parse(&text).map_err(in_file(manifest))?;
        let bytes = read(weights, MAX_WEIGHTS_BYTES, "weights files")?;
        Self::from_parts(&bytes, parsed).map_err(in_file(weights))
    }

    /// Load an export from the path a user gives (`--regulator`, `load_regulator`): the
    /// folder `quadgain-export --out DIR` writes (its `model.json`, or its only `.json`
    /// manifest), the manifest `.json`, the `.safetensors` file or their common stem (see
    /// [`export_paths`](crate::export_paths)). The weights file is the one the manifest's
    /// `weights_file` names, in the manifest's folder; a `.safetensors` path given directly
    /// must be that file.
    ///
    /// ```no_run
    /// let model = quadgain_nn::Transformer::load_export("runs/".as_ref())?;
    /// # Ok::<(), quadgain_nn::NnError>(())
    /// ```
    ///
    /// # Errors
    /// [`NnError::NotAnExport`] for a folder without exactly one manifest or a weights file
    /// the manifest does not name; otherwise as [`Transformer::load`].
    pub fn load_export(path: &Path) -> Result<Self, NnError> {
        Ok(Self::load_export_with_paths(path)?.0)
    }

    /// As [`load_export`](Self::load_export), also returning the `(weights, manifest)` files
    /// that were read.
    ///
    /// # Errors
    /// As [`load_export`](Self::load_export).
    pub fn load_export_with_paths(path: &Path) -> Result<(Self, std::path::PathBuf, std::path::PathBuf), NnError> {
        let (given_weights, manifest) = if path.is_dir() {
            (None, manifest_in_dir(path)?)
        } else {
            let (w, m) = crate::export_paths(path);
            let given = (path.extension().and_then(|e| e.to_str()) == Some("safetensors")).then_some(w);
            (given, m)
        };
        let text = read(&manifest, MAX_MANIFEST_BYTES, "manifests")?;
        let text = String::from_utf8(text)
            .map_err(|e| NnError::ManifestJson {
                message: e.to_string(),
            })
            .map_err(in_file(&manifest))?;
        let parsed = Manifest::parse(&text).map_err(in_file(&manifest))?;
        let weights = manifest
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .join(&parsed.weights_file);
        if let Some(given) = given_weights {
            if given.file_name() != weights.file_name() {
                return Err(NnError::NotAnExport {
                    path: given,
                    reason: format!(
                        "its manifest {} names the weights file {:?}, not this one",
                        manifest.display(),
                        parsed.weights_file
                    ),
                });
            }
        }
        let bytes = read(&weights, MAX_WEIGHTS_BYTES, "weights files")?;
        let model = Self::from_parts(&bytes, parsed).map_err(in_file(&weights))?;
        Ok((model, weights, manifest))
    }

    /// Build a model from in-memory weights and manifest (e.g. `include_bytes!` /
    /// `include_str!` in a deployment binary).
    ///
    /// Validation, in order: the manifest ([`Manifest::parse`]: format, version,
    /// architecture, normalisation, outputs, tensor list); the safetensors structure
    /// (truncation, bad header); every tensor against the architecture (missing, extra,
    /// dtype, shape, non-finite values); finally the SHA-256 of `weights` against the
    /// manifest's `sha256`.
    ///
    /// # Errors
    /// An [`NnError`] naming the manifest field or tensor at fault.
    pub fn from_bytes(weights: &[u8], manifest: &str) -> Result<Self, NnError> {
        Self::from_parts(weights, Manifest::parse(manifest)?)
    }

    /// [`Transformer::from_bytes`] with the manifest already parsed.
    fn from_parts(weights: &[u8], manifest: Manifest) -> Result<Self, NnError> {
        let st = SafeTensors::deserialize(weights).map_err(|e| NnError::Safetensors {
            len: weights.len(),
            message: e.to_string(),
        })?;
        let t = Tensors { st };
        let a = manifest.architecture.clone();
        t.validate(&a)?;
        let actual = sha256_hex(weights);
        if actual != manifest.sha256 {
            return Err(NnError::ChecksumMismatch {
                expected: manifest.sha256.clone(),
                actual,
            });
        }
        let d = a.d_model;
        let lin = |p: &str, n_out: usize, n_in: usize| {
            Linear::new(
                &t.take(&format!("{p}.weight")),
                t.take(&format!("{p}.bias")),
                n_out,
                n_in,
            )
        };
        let norm = |p: &str| Norm {
            g: t.take(&format!("{p}.weight")),
            b: t.take(&format!("{p}.bias")),
        };
        let layers = (0..a.layers)
            .map(|i| Layer {
                norm1: norm(&format!("layers.{i}.norm1")),
                qkv: lin(&format!("layers.{i}.attn.qkv"), 3 * d, d),
                out: lin(&format!("layers.{i}.attn.out"), d, d),
                norm2: norm(&format!("layers.{i}.norm2")),
                fc1: lin(&format!("layers.{i}.ffn.fc1"), a.ffn, d),
                fc2: lin(&format!("layers.{i}.ffn.fc2"), d, a.ffn),
            })
            .collect();
        Ok(Self {
            embed: lin("embed", d, a.features),
            pos: t.take("pos_embed"),
            layers,
            final_norm: a.norm_first.then(|| norm("final_norm")),
            head: lin("head", OUTPUTS, d),
            simd: pulp::Arch::new(),
            // PyTorch divides by math.sqrt(d_k); multiplying by its inverse is exact for
            // d_k = 4^n (Table 2: 16) and within an ulp otherwise.
            inv_scale: (1.0 / (a.d_k as f64).sqrt()) as f32,
            id: next_id(),
            manifest,
        })
    }

    /// The instruction set the forward passes run on (detected once, at load).
    #[must_use]
    pub fn simd_level(&self) -> SimdLevel {
        match self.simd {
            pulp::Arch::Scalar => SimdLevel::Scalar,
            #[cfg(target_arch = "x86_64")]
            pulp::Arch::V3(_) => SimdLevel::Avx2Fma,
            #[allow(unreachable_patterns)] // pulp's other levels (NEON, wasm) where compiled in
            _ => SimdLevel::Other,
        }
    }

    /// Run the portable scalar kernels from now on, even where the CPU has AVX2+FMA: for
    /// tests and comparisons of the fallback (its multiply-adds round twice, so its alpha
    /// differs from the SIMD path's in the last bits, within the parity bound).
    pub fn force_scalar(&mut self) {
        self.simd = pulp::Arch::Scalar;
        self.id = next_id();
    }

    /// The network's hyper-parameters.
    #[must_use]
    pub fn architecture(&self) -> &Architecture {
        &self.manifest.architecture
    }

    /// The validated manifest (normalisation, output names, tensor list, checksum).
    #[must_use]
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Values per input window: `window * features`.
    #[must_use]
    pub fn window_len(&self) -> usize {
        let a = self.architecture();
        a.window * a.features
    }

    fn check_input(&self, x: &[f32]) -> Result<(), NnError> {
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            let f = self.architecture().features;
            let within = index % self.window_len();
            return Err(NnError::NonFiniteInput {
                index,
                step: within / f,
                feature: within % f,
                value: x[index],
            });
        }
        Ok(())
    }

    /// Alpha for one window; allocates nothing.
    ///
    /// `window` is `W * features` values, row-major, oldest step first.
    ///
    /// # Errors
    /// [`NnError::BufferLength`] for a wrong-sized window, [`NnError::NonFiniteInput`] for
    /// NaN/inf input, [`NnError::WorkspaceMismatch`] for a workspace of another model.
    pub fn forward(
        &self,
        ws: &mut Workspace,
        window: &[f32],
        out: &mut [f32; OUTPUTS],
    ) -> Result<(), NnError> {
        ws.0.check(self)?;
        if window.len() != self.window_len() {
            return Err(NnError::BufferLength {
                buffer: "window",
                expected: self.window_len(),
                actual: window.len(),
            });
        }
        self.check_input(window)?;
        self.simd.dispatch(Forward {
            model: self,
            buf: &mut ws.0,
            windows: window,
            out,
            nb: 1,
        });
        Ok(())
    }

    /// Alpha for `B` windows (`windows.len() == B * W * features`, `out.len() == B * 12`);
    /// allocates nothing. Windows are processed in chunks of the workspace's capacity,
    /// with the token-wise layers run on all tokens of a chunk at once.
    ///
    /// # Errors
    /// As [`Transformer::forward`]; `windows` must be a non-empty multiple of the window
    /// length and `out` must match it.
    pub fn forward_batch(
        &self,
        ws: &mut BatchWorkspace,
        windows: &[f32],
        out: &mut [f32],
    ) -> Result<(), NnError> {
        ws.0.check(self)?;
        let wl = self.window_len();
        if windows.is_empty() || windows.len() % wl != 0 {
            return Err(NnError::BufferLength {
                buffer: "windows",
                expected: wl * windows.len().div_ceil(wl).max(1),
                actual: windows.len(),
            });
        }
        let b = windows.len() / wl;
        if out.len() != b * OUTPUTS {
            return Err(NnError::BufferLength {
                buffer: "out",
                expected: b * OUTPUTS,
                actual: out.len(),
            });
        }
        self.check_input(windows)?;
        let cap = ws.0.cap;
        for (win, o) in windows.chunks(cap * wl).zip(out.chunks_mut(cap * OUTPUTS)) {
            let nb = win.len() / wl;
            self.simd.dispatch(Forward {
                model: self,
                buf: &mut ws.0,
                windows: win,
                out: o,
                nb,
            });
        }
        Ok(())
    }
}
