//! The network, its workspaces and the forward passes.

// The forward pass is inlined into pulp's dispatch so it is compiled per SIMD level.
#![allow(clippy::inline_always)]

use std::path::Path;

use pulp::{Simd, WithSimd};
use safetensors::{Dtype, SafeTensors};

use crate::kernels::{gelu, gemm, layer_norm, layer_norm_inplace, relu, softmax_scaled, Gemm};
use crate::manifest::{Activation, Architecture, Manifest, MAX_MANIFEST_BYTES, MAX_WEIGHTS_BYTES, OUTPUTS};
use crate::paths::manifest_in_dir;
use crate::{sha256_hex, NnError};

/// A linear layer stored transposed: `wt` is `(in, out)` row-major so that the inner
/// loop runs over contiguous output columns.
#[derive(Debug, Clone)]
struct Linear {
    wt: Vec<f32>,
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
        Self { wt, b, n_in, n_out }
    }

    /// Gemm descriptor for `m` rows of `a` (row stride `lda`) through output columns
    /// `cols.0 .. cols.0 + cols.1`.
    fn gemm<'a>(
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
        }
    }

    fn all(&self) -> (usize, usize) {
        (0, self.n_out)
    }
}

#[derive(Debug, Clone)]
struct Norm {
    g: Vec<f32>,
    b: Vec<f32>,
}

#[derive(Debug, Clone)]
struct Layer {
    norm1: Norm,
    qkv: Linear,
    out: Linear,
    norm2: Norm,
    fc1: Linear,
    fc2: Linear,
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
    embed: Linear,
    pos: Vec<f32>,
    layers: Vec<Layer>,
    final_norm: Option<Norm>,
    head: Linear,
    simd: pulp::Arch,
    inv_scale: f32,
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
    /// folder `training/export.py --out DIR` writes (its `model.json`, or its only `.json`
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

/// Preallocated scratch memory for [`Transformer::forward`] (one window).
///
/// Create it once with [`Workspace::new`] and pass it by `&mut` to every call: the
/// forward pass only writes into these buffers and never grows them, so it performs no
/// heap allocation (the tests check that the buffers' capacities and addresses are
/// unchanged by a call). A workspace belongs to the model it was made for.
#[derive(Debug, Clone)]
pub struct Workspace(Buffers);

impl Workspace {
    /// Scratch memory for `model`, one window at a time.
    ///
    /// ```no_run
    /// # fn f(model: &quadgain_nn::Transformer) -> Result<(), quadgain_nn::NnError> {
    /// let mut ws = quadgain_nn::Workspace::new(model);
    /// let mut alpha = [0.0f32; 12];
    /// model.forward(&mut ws, &vec![0.0; model.window_len()], &mut alpha)?;
    /// # Ok(()) }
    /// ```
    #[must_use]
    pub fn new(model: &Transformer) -> Self {
        Self(Buffers::new(model.architecture(), 1))
    }

    /// Number of `f32` values held (the workspace's memory footprint / 4 bytes).
    #[must_use]
    pub fn footprint(&self) -> usize {
        self.0.footprint()
    }
}

/// Preallocated scratch memory for [`Transformer::forward_batch`], for up to `capacity`
/// windows per chunk (larger batches are processed chunk by chunk). Like [`Workspace`],
/// it is never grown by a forward pass.
#[derive(Debug, Clone)]
pub struct BatchWorkspace(Buffers);

impl BatchWorkspace {
    /// Scratch memory for `model`, `capacity` windows per chunk (at least 1).
    ///
    /// ```no_run
    /// # fn f(model: &quadgain_nn::Transformer) -> Result<(), quadgain_nn::NnError> {
    /// let mut ws = quadgain_nn::BatchWorkspace::new(model, 64);
    /// let windows = vec![0.0; 64 * model.window_len()];
    /// let mut alpha = vec![0.0f32; 64 * 12];
    /// model.forward_batch(&mut ws, &windows, &mut alpha)?;
    /// # Ok(()) }
    /// ```
    #[must_use]
    pub fn new(model: &Transformer, capacity: usize) -> Self {
        Self(Buffers::new(model.architecture(), capacity.max(1)))
    }

    /// Windows per chunk.
    #[must_use]
    pub fn capacity(&self) -> usize {
        self.0.cap
    }

    /// Number of `f32` values held.
    #[must_use]
    pub fn footprint(&self) -> usize {
        self.0.footprint()
    }
}

#[derive(Debug, Clone)]
struct Buffers {
    cap: usize,
    dims: [usize; 5],
    /// normalised input, `cap * W * F`
    x: Vec<f32>,
    /// residual stream, `cap * W * d`
    h: Vec<f32>,
    /// LayerNorm output, `cap * W * d`
    a: Vec<f32>,
    /// fused Q|K|V, `cap * W * 3d`
    qkv: Vec<f32>,
    /// K of one window transposed, `d * W`
    kt: Vec<f32>,
    /// attention weights of one head, `W * W`
    scores: Vec<f32>,
    /// attention context, `cap * W * d`
    ctx: Vec<f32>,
    /// FFN hidden, `cap * W * ffn`
    ff: Vec<f32>,
    /// last-token residual, `cap * d`
    lh: Vec<f32>,
    /// last-token LayerNorm output, `cap * d`
    la: Vec<f32>,
    /// last-token query, `cap * d`
    lq: Vec<f32>,
    /// last-token context, `cap * d`
    lctx: Vec<f32>,
    /// last-token FFN hidden, `cap * ffn`
    lff: Vec<f32>,
    /// head pre-activation, `cap * 12`
    lout: Vec<f32>,
}

impl Buffers {
    fn dims_of(a: &Architecture) -> [usize; 5] {
        [a.window, a.features, a.d_model, a.ffn, a.heads]
    }

    fn new(a: &Architecture, cap: usize) -> Self {
        let (w, d) = (a.window, a.d_model);
        let z = |n: usize| vec![0.0f32; n];
        Self {
            cap,
            dims: Self::dims_of(a),
            x: z(cap * w * a.features),
            h: z(cap * w * d),
            a: z(cap * w * d),
            qkv: z(cap * w * 3 * d),
            kt: z(d * w),
            scores: z(w * w),
            ctx: z(cap * w * d),
            ff: z(cap * w * a.ffn),
            lh: z(cap * d),
            la: z(cap * d),
            lq: z(cap * d),
            lctx: z(cap * d),
            lff: z(cap * a.ffn),
            lout: z(cap * OUTPUTS),
        }
    }

    fn all(&self) -> [&Vec<f32>; 14] {
        [
            &self.x,
            &self.h,
            &self.a,
            &self.qkv,
            &self.kt,
            &self.scores,
            &self.ctx,
            &self.ff,
            &self.lh,
            &self.la,
            &self.lq,
            &self.lctx,
            &self.lff,
            &self.lout,
        ]
    }

    fn footprint(&self) -> usize {
        self.all().iter().map(|v| v.capacity()).sum()
    }

    fn check(&self, model: &Transformer) -> Result<(), NnError> {
        let want = Self::dims_of(model.architecture());
        if self.dims == want {
            Ok(())
        } else {
            let show = |d: [usize; 5]| {
                format!(
                    "W={} features={} d_model={} ffn={} heads={}",
                    d[0], d[1], d[2], d[3], d[4]
                )
            };
            Err(NnError::WorkspaceMismatch {
                workspace: show(self.dims),
                model: show(want),
            })
        }
    }
}

/// One chunk of `nb` windows through the network, compiled per SIMD level.
struct Forward<'a> {
    model: &'a Transformer,
    buf: &'a mut Buffers,
    windows: &'a [f32],
    out: &'a mut [f32],
    nb: usize,
}

impl WithSimd for Forward<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let Forward {
            model,
            buf,
            windows,
            out,
            nb,
        } = self;
        let a = model.architecture();
        let (w, f, d, dk) = (a.window, a.features, a.d_model, a.d_k);
        let rows = nb * w;
        let eps = a.layer_norm_eps;
        let Buffers {
            x,
            h,
            a: an,
            qkv,
            kt,
            scores,
            ctx,
            ff,
            lh,
            la,
            lq,
            lctx,
            lff,
            lout,
            ..
        } = buf;
        let mean = &model.manifest.mean;
        let std = &model.manifest.std;
        // 1. input normalisation and embedding + positions
        for (xr, wr) in x[..rows * f]
            .chunks_exact_mut(f)
            .zip(windows.chunks_exact(f))
        {
            for j in 0..f {
                xr[j] = (wr[j] - mean[j]) / std[j];
            }
        }
        gemm(
            simd,
            &model.embed.gemm(x, f, rows, model.embed.all(), d, false),
            h,
        );
        for hw in h[..rows * d].chunks_exact_mut(w * d) {
            for (hv, pv) in hw.iter_mut().zip(&model.pos) {
                *hv += pv;
            }
        }
        let act = |v: &mut [f32]| match a.activation {
            Activation::Relu => relu(v),
            Activation::Gelu => gelu(v),
        };
        let (last, full) = model
            .layers
            .split_last()
            .expect("an architecture has at least one layer");
        // 2. all but the last encoder layer, every token
        for l in full {
            let src: &[f32] = if a.norm_first {
                layer_norm(simd, &h[..rows * d], &l.norm1.g, &l.norm1.b, eps, an);
                an
            } else {
                h
            };
            gemm(
                simd,
                &l.qkv.gemm(src, d, rows, l.qkv.all(), 3 * d, false),
                qkv,
            );
            for win in 0..nb {
                let q = &qkv[win * w * 3 * d..(win + 1) * w * 3 * d];
                transpose_k(q, kt, w, d);
                for head in 0..a.heads {
                    let c0 = head * dk;
                    let s = Gemm {
                        a: &q[c0..],
                        lda: 3 * d,
                        b: &kt[c0 * w..],
                        ldb: w,
                        bias: None,
                        m: w,
                        k: dk,
                        n: w,
                        ldc: w,
                        accumulate: false,
                    };
                    gemm(simd, &s, scores);
                    for row in scores.chunks_exact_mut(w) {
                        softmax_scaled(simd, row, model.inv_scale);
                    }
                    let o = Gemm {
                        a: scores,
                        lda: w,
                        b: &q[2 * d + c0..],
                        ldb: 3 * d,
                        bias: None,
                        m: w,
                        k: w,
                        n: dk,
                        ldc: d,
                        accumulate: false,
                    };
                    gemm(simd, &o, &mut ctx[win * w * d + c0..]);
                }
            }
            gemm(simd, &l.out.gemm(ctx, d, rows, l.out.all(), d, true), h);
            if a.norm_first {
                layer_norm(simd, &h[..rows * d], &l.norm2.g, &l.norm2.b, eps, an);
                gemm(
                    simd,
                    &l.fc1.gemm(an, d, rows, l.fc1.all(), a.ffn, false),
                    ff,
                );
            } else {
                layer_norm_inplace(simd, &mut h[..rows * d], &l.norm1.g, &l.norm1.b, eps);
                gemm(simd, &l.fc1.gemm(h, d, rows, l.fc1.all(), a.ffn, false), ff);
            }
            act(&mut ff[..rows * a.ffn]);
            gemm(simd, &l.fc2.gemm(ff, a.ffn, rows, l.fc2.all(), d, true), h);
            if !a.norm_first {
                layer_norm_inplace(simd, &mut h[..rows * d], &l.norm2.g, &l.norm2.b, eps);
            }
        }
        // 3. last layer: K and V for every token, the rest for the last token only
        let l = last;
        let src: &[f32] = if a.norm_first {
            layer_norm(simd, &h[..rows * d], &l.norm1.g, &l.norm1.b, eps, an);
            an
        } else {
            h
        };
        gemm(
            simd,
            &l.qkv.gemm(src, d, rows, (d, 2 * d), 3 * d, false),
            &mut qkv[d..],
        );
        gemm(
            simd,
            &l.qkv.gemm(&src[(w - 1) * d..], w * d, nb, (0, d), d, false),
            lq,
        );
        for win in 0..nb {
            let q = &qkv[win * w * 3 * d..(win + 1) * w * 3 * d];
            transpose_k(q, kt, w, d);
            for head in 0..a.heads {
                let c0 = head * dk;
                let row = &mut scores[..w];
                let s = Gemm {
                    a: &lq[win * d + c0..],
                    lda: d,
                    b: &kt[c0 * w..],
                    ldb: w,
                    bias: None,
                    m: 1,
                    k: dk,
                    n: w,
                    ldc: w,
                    accumulate: false,
                };
                gemm(simd, &s, row);
                softmax_scaled(simd, row, model.inv_scale);
                let o = Gemm {
                    a: row,
                    lda: w,
                    b: &q[2 * d + c0..],
                    ldb: 3 * d,
                    bias: None,
                    m: 1,
                    k: w,
                    n: dk,
                    ldc: d,
                    accumulate: false,
                };
                gemm(simd, &o, &mut lctx[win * d + c0..]);
            }
            lh[win * d..(win + 1) * d]
                .copy_from_slice(&h[(win * w + w - 1) * d..(win * w + w) * d]);
        }
        let lh = &mut lh[..nb * d];
        gemm(simd, &l.out.gemm(lctx, d, nb, l.out.all(), d, true), lh);
        if a.norm_first {
            layer_norm(simd, lh, &l.norm2.g, &l.norm2.b, eps, la);
            gemm(simd, &l.fc1.gemm(la, d, nb, l.fc1.all(), a.ffn, false), lff);
        } else {
            layer_norm_inplace(simd, lh, &l.norm1.g, &l.norm1.b, eps);
            gemm(simd, &l.fc1.gemm(lh, d, nb, l.fc1.all(), a.ffn, false), lff);
        }
        act(&mut lff[..nb * a.ffn]);
        gemm(simd, &l.fc2.gemm(lff, a.ffn, nb, l.fc2.all(), d, true), lh);
        // 4. final LayerNorm (pre-norm) or the last layer's norm2 (post-norm), head, tanh
        let z: &[f32] = if let Some(n) = &model.final_norm {
            layer_norm(simd, lh, &n.g, &n.b, eps, la);
            la
        } else {
            layer_norm_inplace(simd, lh, &l.norm2.g, &l.norm2.b, eps);
            lh
        };
        gemm(
            simd,
            &model.head.gemm(z, d, nb, model.head.all(), OUTPUTS, false),
            lout,
        );
        for (o, v) in out.iter_mut().zip(&lout[..nb * OUTPUTS]) {
            *o = v.tanh();
        }
    }
}

/// `kt[c * w + j] = K[j, c]` for one window's fused `qkv` rows (`K` at columns `d..2d`).
#[inline(always)]
fn transpose_k(qkv: &[f32], kt: &mut [f32], w: usize, d: usize) {
    for (j, row) in qkv.chunks_exact(3 * d).take(w).enumerate() {
        for (c, &v) in row[d..2 * d].iter().enumerate() {
            kt[c * w + j] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Buffers, Transformer, Workspace};

    fn ptrs(b: &Buffers) -> Vec<(usize, usize)> {
        b.all()
            .iter()
            .map(|v| (v.as_ptr() as usize, v.capacity()))
            .collect()
    }

    /// Allocation check without a counting allocator (`unsafe` is forbidden in the
    /// workspace): every scratch buffer keeps its address and capacity across calls,
    /// and the forward pass holds no other growable storage.
    #[test]
    fn forward_reuses_workspace_buffers() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
        let model = Transformer::load(&dir.join("model.safetensors"), &dir.join("model.json"))
            .expect("fixture loads");
        let mut ws = Workspace::new(&model);
        let before = ptrs(&ws.0);
        let window: Vec<f32> = (0..model.window_len())
            .map(|i| (i as f32 * 0.1).sin())
            .collect();
        let mut out = [0.0f32; 12];
        for _ in 0..3 {
            model.forward(&mut ws, &window, &mut out).expect("forward");
        }
        assert_eq!(before, ptrs(&ws.0), "a workspace buffer was reallocated");
        assert!(
            out.iter().all(|v| v.is_finite() && v.abs() < 1.0),
            "alpha = {out:?}"
        );
    }
}
