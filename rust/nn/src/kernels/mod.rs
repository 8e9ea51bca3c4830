//! Inner loops: the register-blocked SIMD matrix product ([`gemm`]), the attention of one
//! window ([`attention`]) and the row-wise operations ([`rowwise`]).
//!
//! Every function is `#[inline(always)]` so that, called inside
//! [`pulp::Arch::dispatch`], it is compiled for the instruction set detected at run time
//! (AVX2 + FMA on x86-64 where present, a scalar fallback otherwise), except [`gemm`] and
//! [`attend`] themselves: each is compiled once per SIMD level and enters its own SIMD context
//! through [`pulp::Simd::vectorize`] (inlined at every call site, they made the crate take five
//! minutes to compile). No `unsafe` here: pulp's safe `Simd` trait does the dispatch.

pub(crate) mod attention;
pub(crate) mod gemm;
pub(crate) mod rowwise;

pub(crate) use attention::{attend, attend_general, Attention};
pub(crate) use gemm::{gemm, strips, Gemm, Pack, STRIP};
pub(crate) use rowwise::{gelu, layer_norm, layer_norm_inplace};
