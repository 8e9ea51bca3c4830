//! # quadgain-nn
//!
//! Pure-Rust inference of the Table-2 gain-scheduling Transformer (Zhou et al., Sci.
//! Rep. 2026, Eqs. 9-12, 16), at any size, exported by `training/export.py`
//! (`quadgain-export`, and `quadgain-make-regulator`'s install): safetensors weights (exact
//! f32) plus a JSON manifest. The shipped regulator is that layout at `d = 32`, `FFN 128`,
//! distilled from a Table-2 network (issue 22, training/README.md). A leaf crate: it depends
//! on no other quadgain crate.
//!
//! ## The forward pass
//!
//! Input: a window `X` of `W` feature vectors (`W x F`, `F = 20`, oldest step first).
//! With `d` = `d_model`, `H` heads of `d_k = d / H`, LayerNorm
//! `LN(v) = (v - mean(v)) / sqrt(var(v) + eps) * gamma + beta` (biased variance,
//! `eps = 1e-5`) and linear layers `Lin(v) = v W^T + b` (PyTorch layout):
//!
//! ```text
//! X_n   = (X - mean) / std                         feature-wise, manifest `normalization`
//! H_0   = Lin_embed(X_n) + P                       P: learned positions, W x d
//! for l = 1..L:                                    pre-norm (norm_first = true):
//!     A      = LN1(H)                                  post-norm: A = H
//!     [Q|K|V] = Lin_qkv(A)                         W x 3d; head h: columns h d_k .. (h+1) d_k
//!     C_h    = softmax(Q_h K_h^T / sqrt(d_k)) V_h  row softmax with max subtraction
//!     H      = H + Lin_out([C_1 .. C_H])               post-norm: H = LN1(H + ...)
//!     H      = H + Lin_fc2(act(Lin_fc1(LN2(H))))       post-norm: H = LN2(H + FFN(H))
//! z     = LN_final(H[W-1])                         pre-norm only; post-norm: z = H[W-1]
//! alpha = clamp(tanh(Lin_head(z)), lo, hi)         12 values in [-1, 1]
//! ```
//!
//! `lo` and `hi` are the manifest's optional `output_bounds` (per output, within `[-1, 1]`,
//! `lo <= hi`; absent: `[-1, 1]`, which leaves the tanh bit for bit). They are the export's
//! own deployment box: the shipped regulator holds its roll and pitch `Kp` factors at `>= 0`
//! (issue 19, training/README.md). PyTorch's `GainTransformer` does not apply them: parity
//! with PyTorch is for exports without bounds, or after the same clamp.
//!
//! `act` is ReLU or the exact (erf) GELU. Only the last token's representation is used,
//! so the last layer computes `K` and `V` for all `W` tokens but the query, attention,
//! output projection and FFN for the last token only (about 3.6 MFLOP in total for the
//! Table-2 network at `W = 16`).
//!
//! ## Numerics and speed
//!
//! f32 throughout, like PyTorch: LayerNorm with biased variance in two f32 SIMD passes;
//! attention scores multiplied by `1 / sqrt(d_k)` (exact for `d_k = 16`) before a softmax
//! with max subtraction, whose exponentials use a vectorised Cephes `expf` (about 1 ulp);
//! GELU, when selected, uses an erf with absolute error below 1.2e-7. Parity with PyTorch
//! is about 1.5e-6 max abs on alpha, checked to `1e-5` on the committed fixtures
//! (`tests/integration/basic_parity.rs`).
//!
//! Weights are stored transposed (`in x out`) at load. The matrix products use a
//! register-blocked kernel (4 rows x 3 SIMD vectors of output for token blocks, 1 row x 8
//! vectors for the last-token products, FMA) written against [`pulp`]'s safe `Simd`
//! trait and dispatched at run time to AVX2+FMA where the CPU has it (scalar fallback
//! otherwise): the binary stays portable (no `target-cpu=native`) and the crate has no
//! `unsafe`. `matrixmultiply::sgemm` was not used: it is an `unsafe fn` and allocates
//! its packing buffers on every call. Measured on the 2-core AMD EPYC (Zen 4, shared)
//! development machine, batch 1, W = 16, one thread: p50 about 52-75 us depending on
//! the load of the machine, against about 400 us for PyTorch
//! (`python benchmarks/run.py nn`).
//!
//! ## Use
//!
//! ```no_run
//! use quadgain_nn::{Transformer, Workspace};
//! # fn main() -> Result<(), quadgain_nn::NnError> {
//! let model = Transformer::load("model.safetensors".as_ref(), "model.json".as_ref())?;
//! let mut ws = Workspace::new(&model); // once
//! let window = vec![0.0f32; model.window_len()]; // W * 20, oldest first
//! let mut alpha = [0.0f32; 12];
//! model.forward(&mut ws, &window, &mut alpha)?; // allocates nothing
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
// The docs are maths prose: LayerNorm, PyTorch, d_k are names, not code items.
#![allow(clippy::doc_markdown)]

mod checksum;
mod error;
mod forward;
mod kernels;
mod manifest;
mod model;
mod paths;

pub use error::NnError;
pub use manifest::{
    Activation, Architecture, Manifest, OutputBounds, FORMAT_NAME, FORMAT_VERSION, MAX_MANIFEST_BYTES, MAX_PARAMETERS,
    MAX_WEIGHTS_BYTES, MAX_WORKSPACE_VALUES, MIN_NORMALIZATION_STD, OUTPUTS, OUTPUT_NAMES,
};
pub use forward::{BatchWorkspace, Workspace};
pub use model::{SimdLevel, Transformer};
pub use checksum::sha256_hex;
pub use paths::export_paths;
