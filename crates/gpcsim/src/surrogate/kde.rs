//! Gaussian kernel density estimate of sampled outputs, for the PDF figure and the quantiles'
//! standard errors.
//!
//! ```text
//! f̂(x) = 1/(N h) Σ_i φ((x − y_i)/h),    φ(u) = e^(−u²/2)/√(2π)
//! h = 0.9 · min(σ̂, IQR/1.34) · N^(−1/5)         (Silverman's rule of thumb)
//! ```
//!
//! with σ̂ the sample standard deviation and IQR the interquartile range (σ̂ alone when the IQR
//! is 0). The rule is near-optimal for normal-like densities and over-smooths multimodal ones.
//! Kernels are cut at 8h (their tail beyond is e⁻³² ≈ 10⁻¹⁴ of the peak). [`density`] puts
//! f̂ on [`GRID_POINTS`] equally spaced points from min − 3h to max + 3h, which hold all but
//! about 10⁻³ of the estimate's mass. A constant sample has no density: bandwidth 0, one grid
//! point, pdf 0.
//!
//! ```
//! use gpcsim::surrogate::kde::{density, silverman_bandwidth};
//! let y: Vec<f64> = (0..1000).map(|i| ((i as f64 + 0.5) / 1000.0) * 2.0 - 1.0).collect(); // ~U(−1, 1)
//! let mut sorted = y.clone();
//! sorted.sort_by(f64::total_cmp);
//! let d = density(&sorted);
//! assert!((d.bandwidth - silverman_bandwidth(&sorted)).abs() < 1e-15);
//! let dx = d.x[1] - d.x[0];
//! let mass: f64 = d.pdf.iter().sum::<f64>() * dx;
//! assert!((mass - 1.0).abs() < 1e-3);
//! ```
//!
//! ## Reference
//! B. W. Silverman, *Density Estimation for Statistics and Data Analysis*, Chapman & Hall 1986,
//! eq. (3.31).

use super::quantile::empirical_quantile;
use super::stats::Density;

/// Points of the grid [`density`] evaluates f̂ on.
pub const GRID_POINTS: usize = 256;

/// Kernels are cut beyond this many bandwidths: φ(8) / φ(0) = e⁻³² ≈ 1.3 · 10⁻¹⁴.
const CUTOFF: f64 = 8.0;

/// Silverman's bandwidth `0.9 · min(σ̂, IQR/1.34) · N^(−1/5)` of a sorted sample (0 when the
/// sample is constant or has fewer than two values).
pub fn silverman_bandwidth(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n < 2 {
        return 0.0;
    }
    let mean = sorted.iter().sum::<f64>() / n as f64;
    let var = sorted.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let sd = var.sqrt();
    let iqr = empirical_quantile(sorted, 0.75) - empirical_quantile(sorted, 0.25);
    let spread = if iqr > 0.0 { sd.min(iqr / 1.34) } else { sd };
    0.9 * spread * (n as f64).powf(-0.2)
}

/// f̂ at `x` for a sorted sample and bandwidth `h > 0`.
pub fn density_at(sorted: &[f64], h: f64, x: f64) -> f64 {
    if h <= 0.0 || sorted.is_empty() {
        return 0.0;
    }
    let start = sorted.partition_point(|&y| y < x - CUTOFF * h);
    let end = sorted.partition_point(|&y| y <= x + CUTOFF * h);
    let sum: f64 = sorted[start..end]
        .iter()
        .map(|&y| {
            let u = (x - y) / h;
            (-0.5 * u * u).exp()
        })
        .sum();
    sum / (sorted.len() as f64 * h * (2.0 * std::f64::consts::PI).sqrt())
}

/// f̂ on [`GRID_POINTS`] points from min − 3h to max + 3h of a sorted sample, with Silverman's
/// bandwidth (see the [module documentation](self)).
pub fn density(sorted: &[f64]) -> Density {
    let h = silverman_bandwidth(sorted);
    let (Some(&lo), Some(&hi)) = (sorted.first(), sorted.last()) else {
        return Density {
            x: Vec::new(),
            pdf: Vec::new(),
            bandwidth: 0.0,
        };
    };
    if !(h > 0.0 && h.is_finite()) {
        return Density {
            x: vec![lo],
            pdf: vec![0.0],
            bandwidth: 0.0,
        };
    }
    let (a, b) = (lo - 3.0 * h, hi + 3.0 * h);
    let step = (b - a) / (GRID_POINTS - 1) as f64;
    let x: Vec<f64> = (0..GRID_POINTS).map(|k| a + step * k as f64).collect();
    let pdf = x.iter().map(|&t| density_at(sorted, h, t)).collect();
    Density {
        x,
        pdf,
        bandwidth: h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::Distribution as _;

    #[test]
    fn normal_sample_density_is_close_to_the_normal_pdf() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut y: Vec<f64> = (0..20_000)
            .map(|_| rand_distr::StandardNormal.sample(&mut rng))
            .collect();
        y.sort_by(f64::total_cmp);
        let d = density(&y);
        let dx = d.x[1] - d.x[0];
        let mass: f64 = d.pdf.iter().sum::<f64>() * dx;
        assert!((mass - 1.0).abs() < 1e-3, "{mass}");
        // Bias h²/2 · f''(0) = h²/2 · 0.399 plus noise ~ √(f/(2√π N h)) ≈ 0.004.
        let f0 = density_at(&y, d.bandwidth, 0.0);
        assert!((f0 - 0.398_942).abs() < 0.02, "{f0}");
    }

    #[test]
    fn constant_sample_has_no_density() {
        let d = density(&[2.0; 10]);
        assert_eq!(
            (d.bandwidth, d.x.as_slice(), d.pdf.as_slice()),
            (0.0, &[2.0][..], &[0.0][..])
        );
    }
}
