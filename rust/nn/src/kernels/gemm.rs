//! The register-blocked SIMD matrix product: on weights packed in column strips at load (the
//! fast path, where the SIMD level has [`STRIP`] lanes), reading the left operand in place or,
//! to leave out exact zeros, packed per row block; otherwise on the row-major `B`.
//!
//! Every output keeps the order of operations of a plain loop: `acc = 0`, then
//! `acc = a[i, p] * b[p, j] + acc` for `p` ascending (fused where the SIMD level has FMA),
//! then `+ bias[j]`, then `+ c[i, j]` when accumulating, then `max(., 0)` for a fused ReLU.
//! Tiling, packing and skipping therefore change no rounding: a product left out is one
//! whose left factor is an exact zero, and `0 * b + acc` is `acc` (up to the sign of a zero
//! `acc`) for the finite weights the loader admits.

// Inlining into the dispatched closure is what compiles these loops for AVX2/FMA.
#![allow(clippy::inline_always)]

use pulp::Simd;

/// `C[i, j] (+)= bias[j] + sum_p A[i, p] B[p, j]` for `i < m`, `j < n`, optionally
/// followed by a ReLU.
///
/// Matrices are row-major slices with leading dimensions (row strides) `lda`, `ldb`,
/// `ldc`; `b` and `bias` already start at the first output column. With `accumulate`
/// the previous contents of `C` are added (used for residual connections).
pub(crate) struct Gemm<'a> {
    pub a: &'a [f32],
    pub lda: usize,
    pub b: &'a [f32],
    pub ldb: usize,
    pub bias: Option<&'a [f32]>,
    pub m: usize,
    pub k: usize,
    pub n: usize,
    pub ldc: usize,
    pub accumulate: bool,
    /// `C = max(C, 0)` after the sum (a fused ReLU)
    pub relu: bool,
    /// leave out the `p` at which every row of a row block has `A[i, p] == 0`
    pub skip_zeros: bool,
    /// the same `B` in strips of [`STRIP`] columns from its first column (see [`strips`]):
    /// strip `s` holds `B[p, STRIP s ..][..STRIP]` for `p = 0 .. k`, one after the other
    pub strips: Option<&'a [f32]>,
}

/// Columns per strip of packed weights: the f32 lanes of AVX2.
pub(crate) const STRIP: usize = 8;

/// `B` (`k x n`, row-major) in strips of [`STRIP`] columns: the whole strips only (the last
/// `n % STRIP` columns are read from `B` itself).
pub(crate) fn strips(b: &[f32], k: usize, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(k * (n / STRIP) * STRIP);
    for s in 0..n / STRIP {
        for p in 0..k {
            out.extend_from_slice(&b[p * n + s * STRIP..][..STRIP]);
        }
    }
    out
}

/// Rows per register tile.
pub(crate) const MR: usize = 4;

/// Scratch memory of [`gemm`]: the left operand repacked in row blocks (`MR` rows, then
/// single rows), each block's entries `p`-major (`rows` values per entry) with the `p` of
/// each entry, so a tile reads its `A` values contiguously and can leave out zero columns.
#[derive(Debug, Clone)]
pub(crate) struct Pack {
    vals: Vec<f32>,
    idx: Vec<u32>,
    lens: Vec<u32>,
    max_k: usize,
}

impl Pack {
    /// Scratch for products of up to `max_rows` rows and `max_k` inner dimension.
    pub(crate) fn new(max_rows: usize, max_k: usize) -> Self {
        let blocks = Self::max_blocks(max_rows);
        Self { vals: vec![0.0; max_rows * max_k], idx: vec![0; blocks * max_k], lens: vec![0; blocks], max_k }
    }

    /// Values held (`f32` and `u32`), for the workspace footprint.
    pub(crate) fn footprint(&self) -> usize {
        self.vals.capacity() + self.idx.capacity() + self.lens.capacity()
    }

    /// Blocks of an `m`-row operand.
    #[inline(always)]
    fn blocks(m: usize) -> usize {
        m / MR + m % MR
    }

    /// The most blocks of any operand of at most `max_rows` rows (`m / MR + m % MR` is not
    /// monotonic in `m`).
    fn max_blocks(max_rows: usize) -> usize {
        max_rows.min(max_rows / MR + MR - 1)
    }

    /// Capacities and addresses, for the no-reallocation test.
    #[cfg(test)]
    pub(crate) fn storage(&self) -> [(usize, usize); 3] {
        [
            (self.vals.as_ptr() as usize, self.vals.capacity()),
            (self.idx.as_ptr() as usize, self.idx.capacity()),
            (self.lens.as_ptr() as usize, self.lens.capacity()),
        ]
    }

    /// First row and row count of block `b` of an `m`-row operand.
    #[inline(always)]
    fn block_rows(m: usize, b: usize) -> (usize, usize) {
        let full = m / MR;
        if b < full {
            (b * MR, MR)
        } else {
            (full * MR + (b - full), 1)
        }
    }

    /// Packs `g.a`; returns the number of blocks.
    #[inline(always)]
    fn fill(&mut self, g: &Gemm<'_>) -> usize {
        debug_assert!(g.k <= self.max_k && g.m * g.k <= self.vals.len() && Self::blocks(g.m) <= self.lens.len());
        let blocks = Self::blocks(g.m);
        for b in 0..blocks {
            let (row, rows) = Self::block_rows(g.m, b);
            let idx = &mut self.idx[b * g.k..][..g.k];
            let vals = &mut self.vals[row * g.k..][..rows * g.k];
            let n = if rows == MR {
                let mut a: [&[f32]; MR] = [&[]; MR];
                for (r, a_r) in a.iter_mut().enumerate() {
                    *a_r = &g.a[(row + r) * g.lda..][..g.k];
                }
                let mut n = 0;
                for p in 0..g.k {
                    let q = [a[0][p], a[1][p], a[2][p], a[3][p]];
                    vals[n * MR..][..MR].copy_from_slice(&q);
                    idx[n] = p as u32;
                    n += usize::from(!g.skip_zeros || q.iter().any(|&v| v != 0.0));
                }
                n
            } else {
                let a = &g.a[row * g.lda..][..g.k];
                let mut n = 0;
                for (p, &v) in a.iter().enumerate() {
                    vals[n] = v;
                    idx[n] = p as u32;
                    n += usize::from(!g.skip_zeros || v != 0.0);
                }
                n
            };
            self.lens[b] = n as u32;
        }
        blocks
    }

    /// Block `b`: its first row, its packed values and their `p`.
    #[inline(always)]
    fn block(&self, g: &Gemm<'_>, b: usize) -> (usize, usize, &[f32], &[u32]) {
        let (row, rows) = Self::block_rows(g.m, b);
        let len = self.lens[b] as usize;
        (row, rows, &self.vals[row * g.k..][..len * rows], &self.idx[b * g.k..][..len])
    }
}

/// `C = op(A B + bias)` as described on [`Gemm`]; `pack` must hold `m` rows of `k`.
///
/// Compiled once per SIMD level rather than inlined at each of the forward pass's call sites:
/// the body ([`gemm_in`]) is entered through [`Simd::vectorize`], which compiles it for `S`'s
/// instruction set on its own. Inlined everywhere, the forward pass's fourteen products (times
/// about forty register tiles each, times two SIMD levels) made one function that took LLVM
/// five minutes to compile; the call costs nothing measurable (benchmarks/RESULTS.md, issue 22).
/// Inlining changes no rounding: the same operations in the same order either way.
#[inline(never)]
pub(crate) fn gemm<S: Simd>(simd: S, g: &Gemm<'_>, pack: &mut Pack, c: &mut [f32]) {
    struct Op<'g, 'a, 'p, 'c>(&'g Gemm<'a>, &'p mut Pack, &'c mut [f32]);
    impl pulp::WithSimd for Op<'_, '_, '_, '_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<T: Simd>(self, simd: T) {
            gemm_in(simd, self.0, self.1, self.2);
        }
    }
    simd.vectorize(Op(g, pack, c));
}

/// The body of [`gemm`], inlined into its SIMD context.
#[inline(always)]
fn gemm_in<S: Simd>(simd: S, g: &Gemm<'_>, pack: &mut Pack, c: &mut [f32]) {
    let mut j = 0;
    match g.strips {
        Some(strips) if S::F32_LANES == STRIP => {
            let blocks = if g.skip_zeros { pack.fill(g) } else { 0 };
            let pack = &*pack;
            if g.m >= MR {
                j = strip_tiles::<S, 3>(simd, g, strips, pack, blocks, c, j);
            } else {
                j = strip_tiles::<S, 8>(simd, g, strips, pack, blocks, c, j);
                j = strip_tiles::<S, 4>(simd, g, strips, pack, blocks, c, j);
            }
            j = strip_tiles::<S, 2>(simd, g, strips, pack, blocks, c, j);
            j = strip_tiles::<S, 1>(simd, g, strips, pack, blocks, c, j);
        }
        _ => {
            let blocks = pack.fill(g);
            let pack = &*pack;
            if g.m >= MR {
                j = column_tiles::<S, 3>(simd, g, pack, blocks, c, j);
            } else {
                // Few rows: wide tiles give enough independent FMA chains to hide latency.
                j = column_tiles::<S, 8>(simd, g, pack, blocks, c, j);
                j = column_tiles::<S, 4>(simd, g, pack, blocks, c, j);
            }
            j = column_tiles::<S, 2>(simd, g, pack, blocks, c, j);
            j = column_tiles::<S, 1>(simd, g, pack, blocks, c, j);
        }
    }
    if j < g.n {
        scalar_columns(g, c, j);
    }
}

/// [`column_tiles`] on the strips: `A` read in place, or packed where zeros are left out.
#[inline(always)]
fn strip_tiles<S: Simd, const NR: usize>(
    simd: S,
    g: &Gemm<'_>,
    strips: &[f32],
    pack: &Pack,
    blocks: usize,
    c: &mut [f32],
    mut j: usize,
) -> usize {
    let w = NR * STRIP;
    while j + w <= g.n {
        // (plain loops, not `array::from_fn`, which is not always inlined into the SIMD
        // context: its vectors then go through the stack)
        let mut panel: [&[S::f32s]; NR] = [&[]; NR];
        for (v, strip) in panel.iter_mut().enumerate() {
            *strip = &S::as_simd_f32s(&strips[(j / STRIP + v) * g.k * STRIP..][..g.k * STRIP]).0[..g.k];
        }
        if g.skip_zeros {
            for b in 0..blocks {
                let (row, rows, vals, idx) = pack.block(g, b);
                if rows == MR {
                    sparse_strip_tile::<S, MR, NR>(simd, g, &panel, vals, idx, c, row, j);
                } else {
                    sparse_strip_tile::<S, 1, NR>(simd, g, &panel, vals, idx, c, row, j);
                }
            }
        } else {
            let mut i = 0;
            while i + MR <= g.m {
                strip_tile::<S, MR, NR>(simd, g, &panel, c, i, j);
                i += MR;
            }
            while i < g.m {
                strip_tile::<S, 1, NR>(simd, g, &panel, c, i, j);
                i += 1;
            }
        }
        j += w;
    }
    j
}

/// One `R x (NR * STRIP)` block of `C` from `R` rows of `A` read in place.
#[inline(always)]
fn strip_tile<S: Simd, const R: usize, const NR: usize>(
    simd: S,
    g: &Gemm<'_>,
    panel: &[&[S::f32s]; NR],
    c: &mut [f32],
    i0: usize,
    j0: usize,
) {
    let zero = simd.splat_f32s(0.0);
    let mut acc = [[zero; NR]; R];
    let mut rows: [&[f32]; R] = [&[]; R];
    for (r, row) in rows.iter_mut().enumerate() {
        *row = &g.a[(i0 + r) * g.lda..][..g.k];
    }
    for p in 0..g.k {
        for r in 0..R {
            let av = simd.splat_f32s(rows[r][p]);
            for v in 0..NR {
                acc[r][v] = simd.mul_add_e_f32s(av, panel[v][p], acc[r][v]);
            }
        }
    }
    store::<S, R, NR>(simd, g, &acc, c, i0, j0);
}

/// One `R x (NR * STRIP)` block of `C` from a packed row block (zeros left out).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sparse_strip_tile<S: Simd, const R: usize, const NR: usize>(
    simd: S,
    g: &Gemm<'_>,
    panel: &[&[S::f32s]; NR],
    vals: &[f32],
    idx: &[u32],
    c: &mut [f32],
    i0: usize,
    j0: usize,
) {
    let zero = simd.splat_f32s(0.0);
    let mut acc = [[zero; NR]; R];
    for (q, &p) in vals.chunks_exact(R).zip(idx) {
        let p = p as usize;
        let mut bv = [zero; NR];
        for v in 0..NR {
            bv[v] = panel[v][p];
        }
        for r in 0..R {
            let av = simd.splat_f32s(q[r]);
            for v in 0..NR {
                acc[r][v] = simd.mul_add_e_f32s(av, bv[v], acc[r][v]);
            }
        }
    }
    store::<S, R, NR>(simd, g, &acc, c, i0, j0);
}

/// Tiles of `NR` vectors from column `j` while they fit; returns the next column.
#[inline(always)]
fn column_tiles<S: Simd, const NR: usize>(
    simd: S,
    g: &Gemm<'_>,
    pack: &Pack,
    blocks: usize,
    c: &mut [f32],
    mut j: usize,
) -> usize {
    let w = NR * S::F32_LANES;
    while j + w <= g.n {
        for b in 0..blocks {
            let (row, rows, vals, idx) = pack.block(g, b);
            if rows == MR {
                tile::<S, MR, NR>(simd, g, vals, idx, c, row, j);
            } else {
                tile::<S, 1, NR>(simd, g, vals, idx, c, row, j);
            }
        }
        j += w;
    }
    j
}

/// One `R x (NR * lanes)` block of `C`, kept in registers over the packed entries.
#[inline(always)]
fn tile<S: Simd, const R: usize, const NR: usize>(
    simd: S,
    g: &Gemm<'_>,
    vals: &[f32],
    idx: &[u32],
    c: &mut [f32],
    i0: usize,
    j0: usize,
) {
    let w = NR * S::F32_LANES;
    let zero = simd.splat_f32s(0.0);
    let mut acc = [[zero; NR]; R];
    for (q, &p) in vals.chunks_exact(R).zip(idx) {
        let (bv, _) = S::as_simd_f32s(&g.b[p as usize * g.ldb + j0..][..w]);
        for r in 0..R {
            let av = simd.splat_f32s(q[r]);
            for v in 0..NR {
                acc[r][v] = simd.mul_add_e_f32s(av, bv[v], acc[r][v]);
            }
        }
    }
    store::<S, R, NR>(simd, g, &acc, c, i0, j0);
}

/// `C[i0 + r, j0 ..] = op(acc[r] + bias (+ C))` for a tile's accumulators.
#[inline(always)]
fn store<S: Simd, const R: usize, const NR: usize>(
    simd: S,
    g: &Gemm<'_>,
    acc: &[[S::f32s; NR]; R],
    c: &mut [f32],
    i0: usize,
    j0: usize,
) {
    let w = NR * S::F32_LANES;
    let zero = simd.splat_f32s(0.0);
    let bias = g.bias.map(|b| S::as_simd_f32s(&b[j0..][..w]).0);
    for (r, acc_r) in acc.iter().enumerate() {
        let (cv, _) = S::as_mut_simd_f32s(&mut c[(i0 + r) * g.ldc + j0..][..w]);
        for v in 0..NR {
            let mut x = acc_r[v];
            if let Some(b) = bias {
                x = simd.add_f32s(x, b[v]);
            }
            if g.accumulate {
                x = simd.add_f32s(x, cv[v]);
            }
            if g.relu {
                x = simd.max_f32s(x, zero);
            }
            cv[v] = x;
        }
    }
}

/// Columns past the last whole SIMD vector, from the unpacked `A` (no skipping: the same
/// sums).
#[inline(always)]
fn scalar_columns(g: &Gemm<'_>, c: &mut [f32], j0: usize) {
    for i in 0..g.m {
        let a = &g.a[i * g.lda..][..g.k];
        for j in j0..g.n {
            let mut s = 0.0f32;
            for (p, ap) in a.iter().enumerate() {
                s += ap * g.b[p * g.ldb + j];
            }
            if let Some(b) = g.bias {
                s += b[j];
            }
            let cij = &mut c[i * g.ldc + j];
            let x = if g.accumulate { *cij + s } else { s };
            *cij = if g.relu { x.max(0.0) } else { x };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{gemm, Gemm, Pack};

    struct Op<'a>(&'a Gemm<'a>, &'a mut Pack, &'a mut [f32]);

    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        fn with_simd<S: pulp::Simd>(self, simd: S) {
            gemm(simd, self.0, self.1, self.2);
        }
    }

    fn run(arch: pulp::Arch, g: &Gemm<'_>, c: &mut [f32]) {
        let mut pack = Pack::new(g.m, g.k);
        arch.dispatch(Op(g, &mut pack, c));
    }

    /// `(m, k, n)` shapes: odd sizes, the tail rows and columns, few rows.
    const SHAPES: [(usize, usize, usize); 4] = [(7, 5, 29), (16, 64, 64), (2, 9, 70), (1, 256, 64)];

    fn operands(m: usize, k: usize, n: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        // A with whole zero columns in some row blocks and scattered zeros (a ReLU output)
        let a = (0..m * k)
            .map(|i| {
                let (r, p) = (i / k, i % k);
                let v = (i as f32 * 0.37).sin();
                if p % 3 == 0 || (p % 5 == 1 && r < 4) || v < -0.5 {
                    0.0
                } else {
                    v
                }
            })
            .collect();
        let b = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let bias = (0..n).map(|i| i as f32 * 0.01 - 0.2).collect();
        (a, b, bias)
    }

    #[test]
    fn gemm_matches_naive_on_odd_sizes() {
        for (m, k, n) in SHAPES {
            let (a, b, bias) = operands(m, k, n);
            for relu in [false, true] {
                let mut c = vec![1.0f32; m * n];
                let g = Gemm { a: &a, lda: k, b: &b, ldb: n, bias: Some(&bias), m, k, n, ldc: n, accumulate: true, relu, skip_zeros: false, strips: None };
                run(pulp::Arch::new(), &g, &mut c);
                for i in 0..m {
                    for j in 0..n {
                        let mut want: f32 = 1.0 + bias[j] + (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum::<f32>();
                        if relu {
                            want = want.max(0.0);
                        }
                        assert!((c[i * n + j] - want).abs() < 1e-4, "{m}x{k}x{n}: c[{i},{j}] = {} vs {want}", c[i * n + j]);
                    }
                }
            }
        }
    }

    /// Leaving out zero products changes no bit, on the SIMD level and the scalar one.
    #[test]
    fn skipping_zeros_is_exact() {
        for arch in [pulp::Arch::new(), pulp::Arch::Scalar] {
            for (m, k, n) in SHAPES {
                let (a, b, bias) = operands(m, k, n);
                let c0: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.7).sin()).collect();
                let mut out = [c0.clone(), c0];
                for (skip, c) in [false, true].into_iter().zip(out.iter_mut()) {
                    let g = Gemm { a: &a, lda: k, b: &b, ldb: n, bias: Some(&bias), m, k, n, ldc: n, accumulate: true, relu: false, skip_zeros: skip, strips: None };
                    run(arch, &g, c);
                }
                assert!(out[0].iter().zip(&out[1]).all(|(x, y)| x == y), "{m}x{k}x{n} on {arch:?}");
            }
        }
    }
}
