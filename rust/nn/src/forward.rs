//! The workspaces and the forward pass of one chunk of windows.

// The forward pass is inlined into pulp's dispatch so it is compiled per SIMD level.
#![allow(clippy::inline_always)]

use pulp::{Simd, WithSimd};

use crate::kernels::{attend, attend_general, gelu, gemm, layer_norm, layer_norm_inplace, Attention, Pack};
use crate::manifest::{Activation, Architecture, OUTPUTS};
use crate::model::{Layer, Transformer};
use crate::NnError;

/// Preallocated scratch memory for [`Transformer::forward`] (one window).
///
/// Create it once with [`Workspace::new`] and pass it by `&mut` to every call: the
/// forward pass only writes into these buffers and never grows them, so it performs no
/// heap allocation (the tests check that the buffers' capacities and addresses are
/// unchanged by a call). A workspace belongs to the model it was made for.
///
/// It also keeps the last window and its rows' embeddings (`Lin_embed` of the normalised
/// features, before the positions are added): when the next window is that one moved by a
/// row, as a flight's is, only the new row is embedded. A row's embedding depends on that
/// row alone, so the result is bit for bit the one of a fresh workspace.
#[derive(Debug, Clone)]
pub struct Workspace(pub(crate) Buffers);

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
        Self(Buffers::new(model.architecture(), 1, true))
    }

    /// Number of `f32` (and `u32` index) values held: the workspace's memory footprint / 4
    /// bytes.
    #[must_use]
    pub fn footprint(&self) -> usize {
        self.0.footprint()
    }
}

/// Preallocated scratch memory for [`Transformer::forward_batch`], for up to `capacity`
/// windows per chunk (larger batches are processed chunk by chunk). Like [`Workspace`],
/// it is never grown by a forward pass.
#[derive(Debug, Clone)]
pub struct BatchWorkspace(pub(crate) Buffers);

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
        Self(Buffers::new(model.architecture(), capacity.max(1), false))
    }

    /// Windows per chunk.
    #[must_use]
    pub fn capacity(&self) -> usize {
        self.0.cap
    }

    /// Number of `f32` (and `u32` index) values held.
    #[must_use]
    pub fn footprint(&self) -> usize {
        self.0.footprint()
    }
}

/// The last window seen and its rows' embeddings (one-window workspaces only).
#[derive(Debug, Clone)]
struct EmbedCache {
    /// [`Transformer::id`] of the model that embedded them
    model: u64,
    /// raw features of the last window, `W * F`
    window: Vec<f32>,
    /// `Lin_embed` of each of its normalised rows, `W * d`
    rows: Vec<f32>,
    /// whether `window` and `rows` hold a window
    valid: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct Buffers {
    pub(crate) cap: usize,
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
    /// attention weights of one head (general path), `W * W`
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
    /// the matrix product's packed left operand
    pack: Pack,
    /// one-window workspaces: the last window's embeddings
    cache: Option<EmbedCache>,
}

impl Buffers {
    fn dims_of(a: &Architecture) -> [usize; 5] {
        [a.window, a.features, a.d_model, a.ffn, a.heads]
    }

    fn new(a: &Architecture, cap: usize, cache: bool) -> Self {
        let (w, d) = (a.window, a.d_model);
        let z = |n: usize| vec![0.0f32; n];
        // the products' row counts are at most `cap * W`, their inner dimensions F, d, ffn
        // (and W, d_k in the general attention)
        let k = a.features.max(a.d_model).max(a.ffn).max(a.window);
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
            pack: Pack::new(cap * w, k),
            cache: cache.then(|| EmbedCache { model: 0, window: z(w * a.features), rows: z(w * d), valid: false }),
        }
    }

    fn all(&self) -> Vec<&Vec<f32>> {
        let mut v = vec![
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
        ];
        if let Some(c) = &self.cache {
            v.extend([&c.window, &c.rows]);
        }
        v
    }

    fn footprint(&self) -> usize {
        self.all().iter().map(|v| v.capacity()).sum::<usize>() + self.pack.footprint()
    }

    pub(crate) fn check(&self, model: &Transformer) -> Result<(), NnError> {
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
pub(crate) struct Forward<'a> {
    pub(crate) model: &'a Transformer,
    pub(crate) buf: &'a mut Buffers,
    pub(crate) windows: &'a [f32],
    pub(crate) out: &'a mut [f32],
    pub(crate) nb: usize,
}

/// Equal bit patterns (so `-0.0` and `0.0` differ, as they may in the embedding).
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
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
        let (w, d) = (a.window, a.d_model);
        let rows = nb * w;
        let eps = a.layer_norm_eps;
        // 1. input normalisation and embedding + positions
        embed(simd, model, buf, windows, nb);
        let (last, full) = model
            .layers
            .split_last()
            .expect("an architecture has at least one layer");
        // 2. all but the last encoder layer, every token
        for l in full {
            let b = &mut *buf;
            let src: &[f32] = if a.norm_first {
                layer_norm(simd, &b.h[..rows * d], &l.norm1.g, &l.norm1.b, eps, &mut b.a);
                &b.a
            } else {
                &b.h
            };
            gemm(simd, &l.qkv.gemm(src, d, rows, l.qkv.all(), 3 * d, false), &mut b.pack, &mut b.qkv);
            for win in 0..nb {
                let q = &b.qkv[win * w * 3 * d..(win + 1) * w * 3 * d];
                attention(simd, model, q, q, 3 * d, w, &mut b.kt, &mut b.pack, &mut b.scores, &mut b.ctx[win * w * d..]);
            }
            gemm(simd, &l.out.gemm(&b.ctx, d, rows, l.out.all(), d, true), &mut b.pack, &mut b.h);
            if a.norm_first {
                layer_norm(simd, &b.h[..rows * d], &l.norm2.g, &l.norm2.b, eps, &mut b.a);
                ffn(simd, model, l, &b.a, rows, &mut b.pack, &mut b.ff, &mut b.h);
            } else {
                layer_norm_inplace(simd, &mut b.h[..rows * d], &l.norm1.g, &l.norm1.b, eps);
                b.a[..rows * d].copy_from_slice(&b.h[..rows * d]);
                ffn(simd, model, l, &b.a, rows, &mut b.pack, &mut b.ff, &mut b.h);
                layer_norm_inplace(simd, &mut b.h[..rows * d], &l.norm2.g, &l.norm2.b, eps);
            }
        }
        // 3. last layer: K and V for every token, the rest for the last token only
        let l = last;
        let b = &mut *buf;
        let src: &[f32] = if a.norm_first {
            layer_norm(simd, &b.h[..rows * d], &l.norm1.g, &l.norm1.b, eps, &mut b.a);
            &b.a
        } else {
            &b.h
        };
        gemm(simd, &l.qkv.gemm(src, d, rows, (d, 2 * d), 3 * d, false), &mut b.pack, &mut b.qkv[d..]);
        gemm(simd, &l.qkv.gemm(&src[(w - 1) * d..], w * d, nb, (0, d), d, false), &mut b.pack, &mut b.lq);
        for win in 0..nb {
            let q = &b.qkv[win * w * 3 * d..(win + 1) * w * 3 * d];
            attention(simd, model, q, &b.lq[win * d..], d, 1, &mut b.kt, &mut b.pack, &mut b.scores, &mut b.lctx[win * d..]);
            b.lh[win * d..(win + 1) * d].copy_from_slice(&b.h[(win * w + w - 1) * d..(win * w + w) * d]);
        }
        let lh = &mut b.lh[..nb * d];
        gemm(simd, &l.out.gemm(&b.lctx, d, nb, l.out.all(), d, true), &mut b.pack, lh);
        if a.norm_first {
            layer_norm(simd, lh, &l.norm2.g, &l.norm2.b, eps, &mut b.la);
        } else {
            layer_norm_inplace(simd, lh, &l.norm1.g, &l.norm1.b, eps);
            b.la[..nb * d].copy_from_slice(lh);
        }
        ffn(simd, model, l, &b.la, nb, &mut b.pack, &mut b.lff, lh);
        // 4. final LayerNorm (pre-norm) or the last layer's norm2 (post-norm), head, tanh
        let z: &[f32] = if let Some(n) = &model.final_norm {
            layer_norm(simd, lh, &n.g, &n.b, eps, &mut b.la);
            &b.la
        } else {
            layer_norm_inplace(simd, lh, &l.norm2.g, &l.norm2.b, eps);
            lh
        };
        gemm(simd, &model.head.gemm(z, d, nb, model.head.all(), OUTPUTS, false), &mut b.pack, &mut b.lout);
        // the export's output bounds ([-1, 1] unless the manifest sets them: then a no-op on
        // the tanh, bit for bit)
        let bounds = &model.manifest().output_bounds;
        for (o, v) in out.chunks_exact_mut(OUTPUTS).zip(b.lout[..nb * OUTPUTS].chunks_exact(OUTPUTS)) {
            for j in 0..OUTPUTS {
                o[j] = v[j].tanh().clamp(bounds.lo[j], bounds.hi[j]);
            }
        }
    }
}

/// `h = Lin_embed((X - mean) / std) + P` for the chunk's windows. A one-window workspace
/// embeds only the rows its cache does not hold (see [`Workspace`]).
#[inline(always)]
fn embed<S: Simd>(simd: S, model: &Transformer, buf: &mut Buffers, windows: &[f32], nb: usize) {
    let a = model.architecture();
    let (w, f, d) = (a.window, a.features, a.d_model);
    let (mean, std) = (&model.manifest().mean, &model.manifest().std);
    let normalise = |x: &mut [f32], rows: &[f32]| {
        for (xr, wr) in x.chunks_exact_mut(f).zip(rows.chunks_exact(f)) {
            for j in 0..f {
                xr[j] = (wr[j] - mean[j]) / std[j];
            }
        }
    };
    let Buffers { x, h, pack, cache, .. } = buf;
    let lin = &model.embed;
    match cache {
        Some(c) if nb == 1 => {
            let valid = c.valid && c.model == model.id;
            let moved = valid && same_bits(&windows[..(w - 1) * f], &c.window[f..]);
            if !(valid && same_bits(windows, &c.window)) {
                // the rows to embed: the newest one, or all
                let first = if moved { w - 1 } else { 0 };
                if moved {
                    c.rows.copy_within(d.., 0);
                }
                normalise(&mut x[..(w - first) * f], &windows[first * f..]);
                gemm(simd, &lin.gemm(&x[..], f, w - first, lin.all(), d, false), pack, &mut c.rows[first * d..]);
                c.window.copy_from_slice(windows);
                c.model = model.id;
                c.valid = true;
            }
            for ((hv, ev), pv) in h[..w * d].iter_mut().zip(&c.rows).zip(&model.pos) {
                *hv = ev + pv;
            }
        }
        _ => {
            let rows = nb * w;
            normalise(&mut x[..rows * f], windows);
            gemm(simd, &lin.gemm(&x[..], f, rows, lin.all(), d, false), pack, h);
            for hw in h[..rows * d].chunks_exact_mut(w * d) {
                for (hv, pv) in hw.iter_mut().zip(&model.pos) {
                    *hv += pv;
                }
            }
        }
    }
}

/// Attention of one window (`qkv`: its fused rows) for `rows` query rows (`q`, stride
/// `ldq`) into `out` (stride `d`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn attention<S: Simd>(
    simd: S,
    model: &Transformer,
    qkv: &[f32],
    q: &[f32],
    ldq: usize,
    rows: usize,
    kt: &mut [f32],
    pack: &mut Pack,
    scores: &mut [f32],
    out: &mut [f32],
) {
    let a = model.architecture();
    let (w, d) = (a.window, a.d_model);
    transpose_k(qkv, kt, w, d);
    let at = Attention { qkv, kt, q, ldq, rows, w, d, dk: a.d_k, heads: a.heads, inv_scale: model.inv_scale };
    if !attend(simd, &at, out, d) {
        attend_general(simd, &at, pack, scores, out, d);
    }
}

/// `h += Lin_fc2(act(Lin_fc1(src)))` for `rows` rows; the ReLU is fused into `fc1`'s
/// product, and `fc2` leaves out the hidden units that are zero in a whole row block.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn ffn<S: Simd>(simd: S, model: &Transformer, l: &Layer, src: &[f32], rows: usize, pack: &mut Pack, ff: &mut [f32], h: &mut [f32]) {
    let a = model.architecture();
    let (d, n) = (a.d_model, a.ffn);
    let relu = a.activation == Activation::Relu;
    let mut fc1 = l.fc1.gemm(src, d, rows, l.fc1.all(), n, false);
    fc1.relu = relu;
    gemm(simd, &fc1, pack, ff);
    if !relu {
        gelu(&mut ff[..rows * n]);
    }
    let mut fc2 = l.fc2.gemm(ff, n, rows, l.fc2.all(), d, true);
    fc2.skip_zeros = relu;
    gemm(simd, &fc2, pack, h);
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
        let mut v: Vec<(usize, usize)> = b.all().iter().map(|v| (v.as_ptr() as usize, v.capacity())).collect();
        v.extend(b.pack.storage());
        v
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
        let f = model.architecture().features;
        let rows: Vec<f32> = (0..model.window_len() + 3 * f).map(|i| (i as f32 * 0.1).sin()).collect();
        let mut out = [0.0f32; 12];
        // a fresh window, the same again, then windows moved by a row (the embedding cache)
        for start in [0, 0, 1, 2, 3] {
            let window = &rows[start * f..start * f + model.window_len()];
            model.forward(&mut ws, window, &mut out).expect("forward");
        }
        assert_eq!(before, ptrs(&ws.0), "a workspace buffer was reallocated");
        assert!(
            out.iter().all(|v| v.is_finite() && v.abs() < 1.0),
            "alpha = {out:?}"
        );
    }
}
