//! Sparse QP assembly for Clarabel and its export format.
//!
//! The constraint matrix is stored in compressed sparse column form with a fixed pattern;
//! every entry is `a_const + cos(psi) a_cos + sin(psi) a_sin`, so a yaw change rewrites the
//! values without touching the pattern (Clarabel's `update_A`).
use serde::{Deserialize, Serialize};

/// A sparse matrix in compressed sparse column form (0-based), as Clarabel and `SciPy` take it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CscData {
    /// number of rows
    pub m: usize,
    /// number of columns
    pub n: usize,
    /// column pointers, length `n + 1`
    pub colptr: Vec<usize>,
    /// row index of each stored entry
    pub rowval: Vec<usize>,
    /// value of each stored entry (explicit zeros are part of the pattern)
    pub nzval: Vec<f64>,
}

/// One QP as Clarabel sees it: `min 1/2 z^T P z + q^T z  s.t.  A z + s = b, s in R^m_+`.
///
/// `P` is upper triangular; the single cone is the nonnegative orthant of dimension
/// `nonnegative_cone` (= `m`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpData {
    /// number of decision variables (`3 Nc` increments then `Np` slacks)
    pub n: usize,
    /// number of constraint rows
    pub m: usize,
    /// quadratic cost, upper triangle
    pub p: CscData,
    /// linear cost
    pub q: Vec<f64>,
    /// constraint matrix
    pub a: CscData,
    /// constraint right-hand side
    pub b: Vec<f64>,
    /// size of the nonnegative cone (all rows)
    pub nonnegative_cone: usize,
}

/// The yaw-independent structure of the QP: `P` and the decomposition
/// `A(psi).nzval = a_const + cos(psi) a_cos + sin(psi) a_sin` over a fixed pattern.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpStructure {
    /// number of decision variables
    pub n: usize,
    /// number of constraint rows
    pub m: usize,
    /// quadratic cost, upper triangle (constant)
    pub p: CscData,
    /// column pointers of `A`
    pub a_colptr: Vec<usize>,
    /// row indices of `A`
    pub a_rowval: Vec<usize>,
    /// yaw-independent part of the values of `A`
    pub a_const: Vec<f64>,
    /// coefficient of `cos(psi)` in the values of `A`
    pub a_cos: Vec<f64>,
    /// coefficient of `sin(psi)` in the values of `A`
    pub a_sin: Vec<f64>,
    /// size of the nonnegative cone (all rows)
    pub nonnegative_cone: usize,
}

/// `1/2 z^T P z` for `P` stored as its upper triangle.
fn half_quadratic_upper(p: &CscData, z: &[f64]) -> f64 {
    let mut quad = 0.0;
    for (j, zj) in z.iter().enumerate().take(p.n) {
        for k in p.colptr[j]..p.colptr[j + 1] {
            let i = p.rowval[k];
            let w = if i == j { 0.5 } else { 1.0 };
            quad += w * p.nzval[k] * z[i] * zj;
        }
    }
    quad
}

impl QpData {
    /// The objective `1/2 z^T P z + q^T z` at `z`.
    #[must_use]
    pub fn objective(&self, z: &[f64]) -> f64 {
        half_quadratic_upper(&self.p, z) + self.q.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
    }
}

impl QpStructure {
    /// The objective `1/2 z^T P z + q^T z` at `z` for the linear cost `q` of one step.
    #[must_use]
    pub fn objective(&self, q: &[f64], z: &[f64]) -> f64 {
        half_quadratic_upper(&self.p, z) + q.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
    }
}

/// One entry of the constraint matrix under assembly.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Entry {
    pub row: usize,
    pub col: usize,
    pub a_const: f64,
    pub a_cos: f64,
    pub a_sin: f64,
}

/// Compressed form of a list of entries (duplicates are not allowed).
pub(crate) struct Assembled {
    pub colptr: Vec<usize>,
    pub rowval: Vec<usize>,
    pub a_const: Vec<f64>,
    pub a_cos: Vec<f64>,
    pub a_sin: Vec<f64>,
}

pub(crate) fn assemble(n: usize, mut entries: Vec<Entry>) -> Assembled {
    entries.sort_by_key(|e| (e.col, e.row));
    let mut colptr = vec![0; n + 1];
    for e in &entries {
        colptr[e.col + 1] += 1;
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    Assembled {
        colptr,
        rowval: entries.iter().map(|e| e.row).collect(),
        a_const: entries.iter().map(|e| e.a_const).collect(),
        a_cos: entries.iter().map(|e| e.a_cos).collect(),
        a_sin: entries.iter().map(|e| e.a_sin).collect(),
    }
}

/// `y = A z` for a CSC matrix (overwrites `y`).
pub(crate) fn csc_mul(colptr: &[usize], rowval: &[usize], nzval: &[f64], z: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    for (j, zj) in z.iter().enumerate() {
        for k in colptr[j]..colptr[j + 1] {
            y[rowval[k]] += nzval[k] * zj;
        }
    }
}
