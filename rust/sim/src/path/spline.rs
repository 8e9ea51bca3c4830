//! Natural cubic splines on a uniform grid.
//!
//! Knots `t_i = i h`, `i = 0..n-1`, values `y_i`. On `[t_i, t_{i+1}]`, with `u = (t - t_i)/h`,
//!
//! ```text
//! y(t)   = (1-u) y_i + u y_{i+1} + h²/6 [((1-u)³ - (1-u)) M_i + (u³ - u) M_{i+1}]
//! y'(t)  = (y_{i+1} - y_i)/h + h/6 [(1 - 3(1-u)²) M_i + (3u² - 1) M_{i+1}]
//! y''(t) = (1-u) M_i + u M_{i+1}
//! ```
//!
//! The second derivatives `M_i` solve the tridiagonal system
//! `M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i+1} - 2 y_i + y_{i-1}) / h²` with the natural end
//! conditions `M_0 = M_{n-1} = 0`, so `y`, `y'`, `y''` are continuous (C2). Evaluation finds
//! the interval by one division (O(1)) and allocates nothing.

/// A vector-valued (`D` channels) natural cubic spline on a uniform grid starting at t = 0.
#[derive(Debug, Clone)]
pub(crate) struct UniformSpline<const D: usize> {
    /// knot spacing, s
    h: f64,
    /// knot values
    y: Vec<[f64; D]>,
    /// second derivatives at the knots
    m: Vec<[f64; D]>,
}

impl<const D: usize> UniformSpline<D> {
    /// Fits the spline; needs `y.len() >= 2` and `h > 0` (checked by the caller).
    pub(crate) fn new(h: f64, y: Vec<[f64; D]>) -> Self {
        let n = y.len();
        let mut m = vec![[0.0; D]; n];
        if n >= 3 {
            // Thomas algorithm on the interior unknowns M_1..M_{n-2}; the matrix is
            // tridiag(1, 4, 1), strictly diagonally dominant, so no pivoting is needed.
            let k = n - 2;
            let mut c = vec![0.0; k];
            let mut d = vec![[0.0; D]; k];
            let s = 6.0 / (h * h);
            for j in 0..k {
                let i = j + 1;
                let denom = if j == 0 { 4.0 } else { 4.0 - c[j - 1] };
                c[j] = 1.0 / denom;
                for ch in 0..D {
                    let rhs = s * (y[i + 1][ch] - 2.0 * y[i][ch] + y[i - 1][ch]);
                    let prev = if j == 0 { 0.0 } else { d[j - 1][ch] };
                    d[j][ch] = (rhs - prev) / denom;
                }
            }
            for j in (0..k).rev() {
                for ch in 0..D {
                    let next = if j + 1 < k { m[j + 2][ch] } else { 0.0 };
                    m[j + 1][ch] = d[j][ch] - c[j] * next;
                }
            }
        }
        Self { h, y, m }
    }

    /// Knot spacing, s.
    pub(crate) fn step(&self) -> f64 {
        self.h
    }

    /// Knot values.
    pub(crate) fn knots(&self) -> &[[f64; D]] {
        &self.y
    }

    /// Time of the last knot, s.
    pub(crate) fn end_time(&self) -> f64 {
        (self.y.len() - 1) as f64 * self.h
    }

    /// Value, first and second derivative at `t` (clamped into `[0, end_time]`).
    pub(crate) fn eval(&self, t: f64) -> ([f64; D], [f64; D], [f64; D]) {
        let n = self.y.len();
        let s = (t / self.h).clamp(0.0, (n - 1) as f64);
        let i = (s.floor() as usize).min(n - 2);
        let u = s - i as f64;
        let w = 1.0 - u;
        let h = self.h;
        let (y0, y1, m0, m1) = (&self.y[i], &self.y[i + 1], &self.m[i], &self.m[i + 1]);
        let mut val = [0.0; D];
        let mut der = [0.0; D];
        let mut acc = [0.0; D];
        let c0 = h * h / 6.0 * (w * w * w - w);
        let c1 = h * h / 6.0 * (u * u * u - u);
        let d0 = h / 6.0 * (1.0 - 3.0 * w * w);
        let d1 = h / 6.0 * (3.0 * u * u - 1.0);
        for ch in 0..D {
            val[ch] = w * y0[ch] + u * y1[ch] + c0 * m0[ch] + c1 * m1[ch];
            der[ch] = (y1[ch] - y0[ch]) / h + d0 * m0[ch] + d1 * m1[ch];
            acc[ch] = w * m0[ch] + u * m1[ch];
        }
        (val, der, acc)
    }
}
