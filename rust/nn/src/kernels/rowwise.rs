//! The row-wise operations: LayerNorm, the scaled softmax and its exponential, GELU.

// Inlining into the dispatched closure is what compiles these loops for AVX2/FMA.
#![allow(clippy::inline_always)]

use pulp::Simd;

/// Row-wise LayerNorm of `x` (rows of length `gamma.len()`) into `out`.
#[inline(always)]
pub(crate) fn layer_norm<S: Simd>(
    simd: S,
    x: &[f32],
    gamma: &[f32],
    beta: &[f32],
    eps: f32,
    out: &mut [f32],
) {
    let d = gamma.len();
    for (row, orow) in x.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
        orow.copy_from_slice(row);
        normalise(simd, orow, gamma, beta, eps);
    }
}

/// Row-wise LayerNorm in place.
#[inline(always)]
pub(crate) fn layer_norm_inplace<S: Simd>(
    simd: S,
    x: &mut [f32],
    gamma: &[f32],
    beta: &[f32],
    eps: f32,
) {
    let d = gamma.len();
    for row in x.chunks_exact_mut(d) {
        normalise(simd, row, gamma, beta, eps);
    }
}

/// `row = (row - mean) * rstd * gamma + beta`, rounded after each operation (no fused
/// multiply-add), in SIMD lanes.
#[inline(always)]
fn normalise<S: Simd>(simd: S, row: &mut [f32], gamma: &[f32], beta: &[f32], eps: f32) {
    let (mean, rstd) = moments(simd, row, eps);
    let (m, s) = (simd.splat_f32s(mean), simd.splat_f32s(rstd));
    let (gh, gt) = S::as_simd_f32s(gamma);
    let (bh, bt) = S::as_simd_f32s(beta);
    let (head, tail) = S::as_mut_simd_f32s(row);
    for ((v, &g), &b) in head.iter_mut().zip(gh).zip(bh) {
        *v = simd.add_f32s(simd.mul_f32s(simd.mul_f32s(simd.sub_f32s(*v, m), s), g), b);
    }
    for ((v, &g), &b) in tail.iter_mut().zip(gt).zip(bt) {
        *v = (*v - mean) * rstd * g + b;
    }
}

/// Mean and `1 / sqrt(var + eps)` (biased variance, two passes) of a row, in f32 SIMD
/// lanes like PyTorch's CPU kernel.
#[inline(always)]
fn moments<S: Simd>(simd: S, row: &[f32], eps: f32) -> (f32, f32) {
    let n = row.len() as f32;
    let (head, tail) = S::as_simd_f32s(row);
    let mut acc = simd.splat_f32s(0.0);
    for &v in head {
        acc = simd.add_f32s(acc, v);
    }
    let mean = (simd.reduce_sum_f32s(acc) + tail.iter().sum::<f32>()) / n;
    let m = simd.splat_f32s(mean);
    let mut acc = simd.splat_f32s(0.0);
    for &v in head {
        let dv = simd.sub_f32s(v, m);
        acc = simd.mul_add_e_f32s(dv, dv, acc);
    }
    let var =
        (simd.reduce_sum_f32s(acc) + tail.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>()) / n;
    (mean, 1.0 / (var + eps).sqrt())
}

/// `row = softmax(row * inv_scale)` with max subtraction (`inv_scale = 1 / sqrt(d_k)`,
/// exact for the power-of-four `d_k` of Table 2), the exponentials in SIMD lanes.
#[inline(always)]
pub(crate) fn softmax_scaled<S: Simd>(simd: S, row: &mut [f32], inv_scale: f32) {
    let mut max = f32::NEG_INFINITY;
    for v in row.iter_mut() {
        *v *= inv_scale;
        max = max.max(*v);
    }
    let m = simd.splat_f32s(max);
    let (head, tail) = S::as_mut_simd_f32s(row);
    let mut acc = simd.splat_f32s(0.0);
    for v in head.iter_mut() {
        *v = exp_nonpositive(simd, simd.sub_f32s(*v, m));
        acc = simd.add_f32s(acc, *v);
    }
    let mut sum = simd.reduce_sum_f32s(acc);
    for v in tail.iter_mut() {
        *v = (*v - max).exp();
        sum += *v;
    }
    let inv = 1.0 / sum;
    for v in row.iter_mut() {
        *v *= inv;
    }
}

/// `exp(x)` for `x <= 0` (inputs below -87 are clamped: `exp(-87) ~ 1.6e-38`), about
/// 1 ulp: Cephes' `expf` (range reduction by `n = round(x log2 e)` with a two-part
/// `ln 2`, a degree-6 polynomial, then scaling by `2^n` built in the exponent bits).
#[inline(always)]
pub(crate) fn exp_nonpositive<S: Simd>(simd: S, x: S::f32s) -> S::f32s {
    let x = simd.max_f32s(x, simd.splat_f32s(-87.0));
    // Adding 1.5 * 2^23 rounds to an integer and leaves it in the low mantissa bits.
    let magic = simd.splat_f32s(12_582_912.0);
    let t = simd.mul_add_e_f32s(x, simd.splat_f32s(std::f32::consts::LOG2_E), magic);
    let n = simd.sub_f32s(t, magic);
    let r = simd.mul_add_e_f32s(n, simd.splat_f32s(-0.693_359_4), x);
    let r = simd.mul_add_e_f32s(n, simd.splat_f32s(2.121_944_4e-4), r);
    let mut p = simd.splat_f32s(1.987_569_1e-4);
    for c in [
        1.398_199_9e-3,
        8.333_452e-3,
        4.166_579_6e-2,
        1.666_666_5e-1,
        0.5, // Cephes 5.0000001201e-1 rounds to 0.5 in f32
    ] {
        p = simd.mul_add_e_f32s(p, r, simd.splat_f32s(c));
    }
    let p = simd.mul_add_e_f32s(
        p,
        simd.mul_f32s(r, r),
        simd.add_f32s(r, simd.splat_f32s(1.0)),
    );
    // bits(t) = 0x4B40_0000 + n, so (bits(t) - 0x4B40_0000 + 127) << 23 = bits(2^n).
    let bits = simd.sub_u32s(
        simd.transmute_u32s_f32s(t),
        simd.splat_u32s(0x4B40_0000 - 127),
    );
    let scale = simd.transmute_f32s_u32s(simd.mul_u32s(bits, simd.splat_u32s(1 << 23)));
    simd.mul_f32s(p, scale)
}

/// In-place exact GELU `x/2 (1 + erf(x / sqrt 2))`.
#[inline(always)]
pub(crate) fn gelu(x: &mut [f32]) {
    for v in x {
        let z = f64::from(*v);
        *v = (0.5 * z * (1.0 + erf(z * std::f64::consts::FRAC_1_SQRT_2))) as f32;
    }
}

/// `erf(x)` with absolute error below 1.2e-7 (the Chebyshev-fitted `erfc` of Numerical
/// Recipes, 2nd ed., section 6.2), evaluated in f64.
#[must_use]
pub(crate) fn erf(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 {
        1.0 - erfc
    } else {
        erfc - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::erf;

    struct Exp<'a>(&'a [f32], &'a mut [f32]);

    impl pulp::WithSimd for Exp<'_> {
        type Output = ();
        fn with_simd<S: pulp::Simd>(self, simd: S) {
            for (x, y) in self.0.iter().zip(self.1.iter_mut()) {
                let v = super::exp_nonpositive(simd, simd.splat_f32s(*x));
                let mut out = [0.0f32; 16];
                simd.partial_store_f32s(&mut out, v);
                *y = out[0];
            }
        }
    }

    #[test]
    fn simd_exp_is_accurate() {
        let xs: Vec<f32> = (0..20_000).map(|i| -87.0 * i as f32 / 20_000.0).collect();
        let mut ys = vec![0.0f32; xs.len()];
        pulp::Arch::new().dispatch(Exp(&xs, &mut ys));
        for (x, y) in xs.iter().zip(&ys) {
            let want = f64::from(*x).exp();
            let rel = ((f64::from(*y) - want) / want).abs();
            assert!(rel < 3e-7, "exp({x}) = {y} vs {want} (rel {rel:e})");
        }
    }

    #[test]
    fn erf_reference_values() {
        // Values from a 50-digit evaluation, rounded.
        for (x, want) in [
            (0.0, 0.0),
            (0.1, 0.112_462_916_018_284_9),
            (0.5, 0.520_499_877_813_046_5),
            (1.0, 0.842_700_792_949_714_9),
            (2.0, 0.995_322_265_018_952_7),
            (-1.5, -0.966_105_146_475_310_7),
            (4.0, 0.999_999_984_582_742_1),
        ] {
            assert!(
                (erf(x) - want).abs() < 1.3e-7,
                "erf({x}) = {} vs {want}",
                erf(x)
            );
        }
    }
}
