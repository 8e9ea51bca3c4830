//! The cross-entropy method's two steps, shared by the gain tuner ([`crate::tune`]) and the
//! oracle's per-segment search ([`crate::oracle`]): draw a candidate from `N(mu, diag(sigma^2))`
//! clipped to a box, and refit `mu, sigma` to the elite (with a floor on sigma).
use rand::Rng;
use rand_distr::StandardNormal;

/// One candidate `clamp(mu + sigma z, lo, hi)`, `z ~ N(0, I)` drawn from `rng` in index order.
pub(crate) fn sample<const N: usize>(rng: &mut impl Rng, mu: &[f64; N], sigma: &[f64; N], lo: f64, hi: f64) -> [f64; N] {
    let mut x = [0.0; N];
    for i in 0..N {
        let z: f64 = rng.sample(StandardNormal);
        x[i] = (mu[i] + sigma[i] * z).clamp(lo, hi);
    }
    x
}

/// Refit `mu` and `sigma` to the mean and standard deviation of the elite's candidates,
/// `sigma` floored at `sigma_min`.
pub(crate) fn refit<const N: usize>(elite: &[(f64, [f64; N])], mu: &mut [f64; N], sigma: &mut [f64; N], sigma_min: f64) {
    let n = elite.len() as f64;
    for i in 0..N {
        let m = elite.iter().map(|(_, x)| x[i]).sum::<f64>() / n;
        let v = elite.iter().map(|(_, x)| (x[i] - m).powi(2)).sum::<f64>() / n;
        mu[i] = m;
        sigma[i] = v.sqrt().max(sigma_min);
    }
}
