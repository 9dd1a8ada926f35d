//! A thin QR factorisation `A = Q R` grown one column at a time, with `R⁻¹` and the hat
//! diagonal kept up to date, so that least squares on a growing set of columns costs O(N·k)
//! per added column instead of a fresh O(N·k²) factorisation.
//!
//! A new column a is orthogonalised against Q by classical Gram–Schmidt applied twice (CGS2):
//!
//! ```text
//! t = Qᵀa,  v = a − Q t;   t' = Qᵀv,  v ← v − Q t';   ρ = ‖v‖,  q = v/ρ,
//! R ← [R  t+t'; 0  ρ],   R⁻¹ ← [R⁻¹  −R⁻¹(t+t')/ρ; 0  1/ρ],   h_i ← h_i + q_i².
//! ```
//!
//! Two passes keep Q orthonormal to working precision whenever the columns are numerically
//! independent (Giraud et al. 2005). A column with `ρ ≤` [`RANK_TOLERANCE`]` · ‖a‖` is refused as
//! dependent on the earlier ones.
//!
//! ## Reference
//! L. Giraud, J. Langou, M. Rozložník, J. van den Eshof, *Rounding error analysis of the
//! classical Gram–Schmidt orthogonalization process*, Numer. Math. 101 (2005) 87–100.

use super::RANK_TOLERANCE;

/// The new column is (numerically) a combination of the columns already in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dependent;

/// A growing thin QR factorisation of an N-row matrix (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub struct IncrementalQr {
    rows: usize,
    q: Vec<f64>,
    r: Vec<Vec<f64>>,
    rinv: Vec<Vec<f64>>,
    hat: Vec<f64>,
    rinv_frobenius2: f64,
    scratch: Vec<f64>,
}

impl IncrementalQr {
    /// An empty factorisation of N-row columns.
    pub fn new(rows: usize) -> Self {
        Self {
            rows,
            q: Vec::new(),
            r: Vec::new(),
            rinv: Vec::new(),
            hat: vec![0.0; rows],
            rinv_frobenius2: 0.0,
            scratch: vec![0.0; rows],
        }
    }

    /// Number of columns k.
    pub fn len(&self) -> usize {
        self.r.len()
    }
    /// Whether no column has been added.
    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }
    /// Column j of Q.
    pub fn q(&self, j: usize) -> &[f64] {
        &self.q[j * self.rows..(j + 1) * self.rows]
    }
    /// `R⁻¹[i][j]` for i ≤ j (column j of the upper-triangular inverse, rows 0..=j).
    pub fn rinv_column(&self, j: usize) -> &[f64] {
        &self.rinv[j]
    }
    /// Diagonal of the hat matrix `Q Qᵀ`, `h_i = Σ_j Q_ij²`.
    pub fn hat(&self) -> &[f64] {
        &self.hat
    }
    /// `‖R⁻¹‖_F²` of the first `k` columns, which is `tr((AᵀA)⁻¹)` of those columns.
    pub fn rinv_frobenius2(&self) -> f64 {
        self.rinv_frobenius2
    }

    /// Appends a column; returns column k of Q.
    ///
    /// # Errors
    ///
    /// [`Dependent`] if the column is (numerically) in the span of the earlier ones; the
    /// factorisation is then unchanged.
    ///
    /// # Panics
    ///
    /// If `column.len()` differs from the number of rows.
    pub fn push(&mut self, column: &[f64]) -> Result<&[f64], Dependent> {
        assert_eq!(column.len(), self.rows, "column length");
        let k = self.len();
        let norm = dot(column, column).sqrt();
        let v = &mut self.scratch;
        v.copy_from_slice(column);
        let mut t = vec![0.0; k + 1];
        for _pass in 0..2 {
            let dots: Vec<f64> = (0..k)
                .map(|j| dot(&self.q[j * self.rows..(j + 1) * self.rows], v))
                .collect();
            for (j, d) in dots.iter().enumerate() {
                axpy(-d, &self.q[j * self.rows..(j + 1) * self.rows], v);
                t[j] += d;
            }
        }
        let rho = dot(v, v).sqrt();
        if rho <= RANK_TOLERANCE * norm || !rho.is_finite() {
            return Err(Dependent);
        }
        t[k] = rho;
        // New column of R⁻¹: −R⁻¹ t[..k] / ρ, then 1/ρ.
        let mut x = vec![0.0; k + 1];
        for (j, col) in self.rinv.iter().enumerate() {
            for (i, rij) in col.iter().enumerate() {
                x[i] -= rij * t[j];
            }
        }
        for xi in &mut x[..k] {
            *xi /= rho;
        }
        x[k] = 1.0 / rho;
        self.rinv_frobenius2 += dot(&x, &x);
        self.rinv.push(x);
        self.r.push(t);
        let inv = 1.0 / rho;
        self.q.extend(v.iter().map(|vi| vi * inv));
        let q = &self.q[k * self.rows..];
        for (h, qi) in self.hat.iter_mut().zip(q) {
            *h += qi * qi;
        }
        Ok(q)
    }

    /// `R⁻¹ z` over the first `z.len()` columns (the least-squares coefficients when `z` holds
    /// `Qᵀy`): the leading block of `R⁻¹` is the inverse of the leading block of R.
    pub fn solve(&self, z: &[f64]) -> Vec<f64> {
        let mut c = vec![0.0; z.len()];
        for (j, zj) in z.iter().enumerate() {
            for (i, rij) in self.rinv[j].iter().enumerate() {
                c[i] += rij * zj;
            }
        }
        c
    }

    /// 2-norm condition number `σ_max(R)/σ_min(R)` of the first `k` columns (the leading k×k
    /// block of R is the R of those columns).
    pub fn condition_number(&self, k: usize) -> f64 {
        if k == 0 {
            return 1.0;
        }
        let r = nalgebra::DMatrix::from_fn(k, k, |i, j| if i <= j { self.r[j][i] } else { 0.0 });
        let s = r.singular_values();
        let max = s.iter().copied().fold(0.0, f64::max);
        let min = s.iter().copied().fold(f64::INFINITY, f64::min);
        max / min
    }
}

/// `Σ a_i b_i`.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `y ← y + α x`.
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// The residual `y − Q Qᵀ y` and the coordinates `z = Qᵀy` of one right-hand side, updated as
/// columns of Q arrive (modified Gram–Schmidt on y).
#[derive(Debug, Clone)]
pub struct Residual {
    /// The residual.
    pub r: Vec<f64>,
    /// `Qᵀ y`, one entry per column absorbed.
    pub z: Vec<f64>,
}

impl Residual {
    /// The residual of `y` before any column.
    pub fn new(y: &[f64]) -> Self {
        Self {
            r: y.to_vec(),
            z: Vec::new(),
        }
    }
    /// Removes the component along the new orthonormal column `q`.
    pub fn absorb(&mut self, q: &[f64]) {
        let z = dot(q, &self.r);
        axpy(-z, q, &mut self.r);
        self.z.push(z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_direct_solve_and_hat_trace_is_rank() {
        // A 5×3 matrix with known least-squares solution of y = A c exactly.
        let cols = [
            vec![1.0, 1.0, 1.0, 1.0, 1.0],
            vec![-2.0, -1.0, 0.0, 1.0, 2.0],
            vec![4.0, 1.0, 0.0, 1.0, 4.0],
        ];
        let c_true = [0.5, -1.5, 2.0];
        let y: Vec<f64> = (0..5)
            .map(|i| (0..3).map(|j| cols[j][i] * c_true[j]).sum())
            .collect();
        let mut qr = IncrementalQr::new(5);
        let mut res = Residual::new(&y);
        for c in &cols {
            let q = qr.push(c).unwrap().to_vec();
            res.absorb(&q);
        }
        let c = qr.solve(&res.z);
        for (a, b) in c.iter().zip(c_true) {
            assert!((a - b).abs() < 1e-14, "{a} {b}");
        }
        assert!((qr.hat().iter().sum::<f64>() - 3.0).abs() < 1e-14);
        // tr((AᵀA)⁻¹): AᵀA = diag-ish [[5,0,10],[0,10,0],[10,0,34]].
        let det = 5.0 * 34.0 - 100.0;
        let trace = 34.0 / det + 0.1 + 5.0 / det;
        assert!((qr.rinv_frobenius2() - trace).abs() < 1e-14);
        assert!(qr.push(&[2.0, 0.0, -1.0, 0.0, 2.0]).is_ok());
        // A combination of the first two columns is refused and leaves Q unchanged.
        let combo: Vec<f64> = (0..5).map(|i| cols[0][i] - 3.0 * cols[1][i]).collect();
        assert_eq!(qr.push(&combo).unwrap_err(), Dependent);
        assert_eq!(qr.len(), 4);
    }
}
