//! Multi-head attention of one window: scores, scaled softmax and context.
//!
//! [`attend`] keeps a block of query rows' scores, probabilities and context in registers
//! (where `W` and `d_k` are 1, 2 or 4 SIMD vectors); [`attend_general`] is the same
//! arithmetic through the matrix product and a row softmax, for every other shape (and the
//! scalar fallback). Both compute each score as `sum_p q[p] k[p]` (`p` ascending), scale it
//! by `1 / sqrt(d_k)`, subtract the row maximum, sum the exponentials in SIMD lanes, multiply
//! by the inverse of the sum, and form each context value as `sum_j prob[j] v[j]` (`j`
//! ascending): the same bits either way.

// Inlining into the dispatched closure is what compiles these loops for AVX2/FMA.
#![allow(clippy::inline_always)]

use pulp::Simd;

use super::gemm::{gemm, Gemm, Pack};
use super::rowwise::{exp_nonpositive, softmax_scaled};

/// The operands of one window's attention.
pub(crate) struct Attention<'a> {
    /// the window's fused `Q|K|V` rows (`w` rows of stride `3 d`): V is read from here
    pub qkv: &'a [f32],
    /// K transposed, `d x w` (`kt[c * w + j] = K[j, c]`)
    pub kt: &'a [f32],
    /// the query rows, head `h` at columns `h d_k ..`, row stride `ldq`
    pub q: &'a [f32],
    pub ldq: usize,
    /// query rows
    pub rows: usize,
    pub w: usize,
    pub d: usize,
    pub dk: usize,
    pub heads: usize,
    pub inv_scale: f32,
}

/// Largest score row held on the stack: 4 vectors of at most 16 lanes.
const MAX_ROW: usize = 64;

/// Context rows into `out[r * ldo + h d_k ..]` with everything in registers; `false` (and
/// nothing written) where `W` or `d_k` is not 1, 2 or 4 whole SIMD vectors.
///
/// Like [`gemm`], compiled once per SIMD level and entered through [`Simd::vectorize`]
/// rather than inlined at each call site (its nine shapes times two row blocks are the
/// crate's next-largest body); the same operations in the same order.
#[inline(never)]
pub(crate) fn attend<S: Simd>(simd: S, at: &Attention<'_>, out: &mut [f32], ldo: usize) -> bool {
    struct Op<'t, 'a, 'o>(&'t Attention<'a>, &'o mut [f32], usize);
    impl pulp::WithSimd for Op<'_, '_, '_> {
        type Output = bool;
        #[inline(always)]
        fn with_simd<T: Simd>(self, simd: T) -> bool {
            attend_in(simd, self.0, self.1, self.2)
        }
    }
    simd.vectorize(Op(at, out, ldo))
}

/// The body of [`attend`], inlined into its SIMD context.
#[inline(always)]
fn attend_in<S: Simd>(simd: S, at: &Attention<'_>, out: &mut [f32], ldo: usize) -> bool {
    let l = S::F32_LANES;
    if at.w % l != 0 || at.dk % l != 0 || at.w > MAX_ROW {
        return false;
    }
    match (at.w / l, at.dk / l) {
        (1, 1) => heads::<S, 1, 1>(simd, at, out, ldo),
        (1, 2) => heads::<S, 1, 2>(simd, at, out, ldo),
        (1, 4) => heads::<S, 1, 4>(simd, at, out, ldo),
        (2, 1) => heads::<S, 2, 1>(simd, at, out, ldo),
        (2, 2) => heads::<S, 2, 2>(simd, at, out, ldo),
        (2, 4) => heads::<S, 2, 4>(simd, at, out, ldo),
        (4, 1) => heads::<S, 4, 1>(simd, at, out, ldo),
        (4, 2) => heads::<S, 4, 2>(simd, at, out, ldo),
        (4, 4) => heads::<S, 4, 4>(simd, at, out, ldo),
        _ => return false,
    }
    true
}

/// Every head, query rows in blocks of 4 then singly; `NW` vectors per score row, `ND`
/// per head.
#[inline(always)]
fn heads<S: Simd, const NW: usize, const ND: usize>(simd: S, at: &Attention<'_>, out: &mut [f32], ldo: usize) {
    for head in 0..at.heads {
        let mut r = 0;
        while r + 4 <= at.rows {
            rows::<S, 4, NW, ND>(simd, at, head, r, out, ldo);
            r += 4;
        }
        while r < at.rows {
            rows::<S, 1, NW, ND>(simd, at, head, r, out, ldo);
            r += 1;
        }
    }
}

/// Query rows `r0 .. r0 + R` of one head.
#[inline(always)]
fn rows<S: Simd, const R: usize, const NW: usize, const ND: usize>(
    simd: S,
    at: &Attention<'_>,
    head: usize,
    r0: usize,
    out: &mut [f32],
    ldo: usize,
) {
    let (lanes, w, dk) = (S::F32_LANES, at.w, at.dk);
    let c0 = head * dk;
    let zero = simd.splat_f32s(0.0);
    let mut q: [&[f32]; R] = [&[]; R];
    for (r, q_r) in q.iter_mut().enumerate() {
        *q_r = &at.q[(r0 + r) * at.ldq + c0..][..dk];
    }
    // scores: q K^T
    let mut s = [[zero; NW]; R];
    for p in 0..dk {
        let (kv, _) = S::as_simd_f32s(&at.kt[(c0 + p) * w..][..NW * lanes]);
        for r in 0..R {
            let a = simd.splat_f32s(q[r][p]);
            for v in 0..NW {
                s[r][v] = simd.mul_add_e_f32s(a, kv[v], s[r][v]);
            }
        }
    }
    // softmax of the scaled scores
    let scale = simd.splat_f32s(at.inv_scale);
    let mut probs = [[0.0f32; MAX_ROW]; R];
    for (s_r, p_r) in s.iter_mut().zip(probs.iter_mut()) {
        for v in s_r.iter_mut() {
            *v = simd.mul_f32s(*v, scale);
        }
        let mut m = s_r[0];
        for &v in &s_r[1..] {
            m = simd.max_f32s(m, v);
        }
        let m = simd.splat_f32s(simd.reduce_max_f32s(m));
        let mut acc = zero;
        for v in s_r.iter_mut() {
            *v = exp_nonpositive(simd, simd.sub_f32s(*v, m));
            acc = simd.add_f32s(acc, *v);
        }
        let inv = simd.splat_f32s(1.0 / simd.reduce_sum_f32s(acc));
        let (pv, _) = S::as_mut_simd_f32s(&mut p_r[..NW * lanes]);
        for (p, &v) in pv.iter_mut().zip(s_r.iter()) {
            *p = simd.mul_f32s(v, inv);
        }
    }
    // context: probs V
    let mut o = [[zero; ND]; R];
    for j in 0..w {
        let (vv, _) = S::as_simd_f32s(&at.qkv[j * 3 * at.d + 2 * at.d + c0..][..ND * lanes]);
        for r in 0..R {
            let a = simd.splat_f32s(probs[r][j]);
            for u in 0..ND {
                o[r][u] = simd.mul_add_e_f32s(a, vv[u], o[r][u]);
            }
        }
    }
    for (r, o_r) in o.iter().enumerate() {
        let (ov, _) = S::as_mut_simd_f32s(&mut out[(r0 + r) * ldo + c0..][..ND * lanes]);
        ov.copy_from_slice(o_r);
    }
}

/// [`attend`] for any shape: per head, the scores through [`gemm`] into `scores`
/// (`rows x w`), [`softmax_scaled`] row by row, the context through [`gemm`].
#[inline(always)]
pub(crate) fn attend_general<S: Simd>(
    simd: S,
    at: &Attention<'_>,
    pack: &mut Pack,
    scores: &mut [f32],
    out: &mut [f32],
    ldo: usize,
) {
    let (w, d, dk) = (at.w, at.d, at.dk);
    for head in 0..at.heads {
        let c0 = head * dk;
        let scores = &mut scores[..at.rows * w];
        let s = Gemm {
            a: &at.q[c0..],
            lda: at.ldq,
            b: &at.kt[c0 * w..],
            ldb: w,
            bias: None,
            m: at.rows,
            k: dk,
            n: w,
            ldc: w,
            accumulate: false,
            relu: false,
            skip_zeros: false,
            strips: None,
        };
        gemm(simd, &s, pack, scores);
        for row in scores.chunks_exact_mut(w) {
            softmax_scaled(simd, row, at.inv_scale);
        }
        let o = Gemm {
            a: scores,
            lda: w,
            b: &at.qkv[2 * d + c0..],
            ldb: 3 * d,
            bias: None,
            m: at.rows,
            k: w,
            n: dk,
            ldc: ldo,
            accumulate: false,
            relu: false,
            skip_zeros: false,
            strips: None,
        };
        gemm(simd, &o, pack, &mut out[c0..]);
    }
}

#[cfg(test)]
mod tests {
    use super::{attend, attend_general, Attention, Pack};

    struct Both<'a> {
        at: &'a Attention<'a>,
        fast: &'a mut [f32],
        general: &'a mut [f32],
    }

    impl pulp::WithSimd for Both<'_> {
        type Output = bool;
        fn with_simd<S: pulp::Simd>(self, simd: S) -> bool {
            let at = self.at;
            let mut pack = Pack::new(at.rows, at.w.max(at.dk));
            let mut scores = vec![0.0f32; at.rows * at.w];
            attend_general(simd, at, &mut pack, &mut scores, self.general, at.d);
            attend(simd, at, self.fast, at.d)
        }
    }

    /// The register-resident attention gives the general path's bits, for every shape it
    /// takes, on all rows and on a single query row.
    #[test]
    fn register_attention_equals_the_general_path() {
        let mut taken = 0;
        for (w, dk, heads) in [(16, 16, 4), (8, 8, 2), (16, 32, 2), (32, 8, 3), (12, 4, 2)] {
            let d = dk * heads;
            let qkv: Vec<f32> = (0..w * 3 * d).map(|i| (i as f32 * 0.131).sin() * 2.0).collect();
            let mut kt = vec![0.0f32; d * w];
            for j in 0..w {
                for c in 0..d {
                    kt[c * w + j] = qkv[j * 3 * d + d + c];
                }
            }
            for rows in [w, 1] {
                let q = &qkv[(w - rows) * 3 * d..];
                let at = Attention { qkv: &qkv, kt: &kt, q, ldq: 3 * d, rows, w, d, dk, heads, inv_scale: 1.0 / (dk as f32).sqrt() };
                let (mut fast, mut general) = (vec![0.0f32; rows * d], vec![0.0f32; rows * d]);
                if pulp::Arch::new().dispatch(Both { at: &at, fast: &mut fast, general: &mut general }) {
                    taken += 1;
                    assert!(fast == general, "W {w}, d_k {dk}, {rows} rows");
                }
                assert!(general.iter().all(|v| v.is_finite()) && general.iter().any(|v| *v != 0.0));
            }
        }
        if !pulp::Arch::new().dispatch(ScalarLanes) {
            assert!(taken >= 8, "the register path took only {taken} shapes");
        }
    }

    struct ScalarLanes;

    impl pulp::WithSimd for ScalarLanes {
        type Output = bool;
        fn with_simd<S: pulp::Simd>(self, _: S) -> bool {
            S::F32_LANES == 1
        }
    }
}
