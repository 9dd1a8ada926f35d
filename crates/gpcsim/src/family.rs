//! Orthogonal polynomial families, each defined by its three-term recurrence.
//!
//! A family is the monic recurrence of its probability measure $\mu$,
//! $$\pi_{k+1}(x) = (x - \alpha_k)\,\pi_k(x) - \beta_k\,\pi_{k-1}(x),\qquad \pi_0 = 1,\ \pi_{-1} = 0,$$
//! with $\beta_0 = \mu(\mathbb R) = 1$. The orthonormal polynomials $\varphi_k = \pi_k/\|\pi_k\|$
//! follow from it without any monomial coefficient:
//! $$\sqrt{\beta_{k+1}}\,\varphi_{k+1}(x) = (x - \alpha_k)\,\varphi_k(x) - \sqrt{\beta_k}\,\varphi_{k-1}(x),$$
//! and $\|\pi_k\|^2 = \beta_0\beta_1\cdots\beta_k$.
//!
//! | family | measure | $\alpha_k$ | $\beta_k$ ($k \ge 1$) |
//! |---|---|---|---|
//! | Hermite (probabilists') | $N(0,1)$ | $0$ | $k$ |
//! | Legendre | $U(-1,1)$ | $0$ | $k^2/(4k^2-1)$ |
//! | Laguerre$(\alpha)$ | Gamma$(\alpha+1, 1)$ | $2k+\alpha+1$ | $k(k+\alpha)$ |
//! | Jacobi$(a,b)$ | $\propto(1-x)^a(1+x)^b$ on $[-1,1]$ | $\frac{b^2-a^2}{(2k+a+b)(2k+a+b+2)}$ | $\frac{4k(k+a)(k+b)(k+a+b)}{(2k+a+b)^2(2k+a+b+1)(2k+a+b-1)}$ |
//!
//! A family is *symmetric* when every $\alpha_k$ is zero: then $\varphi_k(-x) = (-1)^k\varphi_k(x)$,
//! which gives the parity rule used to exclude zeros of Galerkin tensors by structure.
//!
//! ## Reference
//! W. Gautschi, *Orthogonal Polynomials: Computation and Approximation*, Oxford 2004, Table 1.1.

/// An Askey family of orthogonal polynomials over its probability measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Family {
    /// Probabilists' Hermite $He_k$, orthogonal for $N(0, 1)$.
    Hermite,
    /// Legendre $P_k$, orthogonal for $U(-1, 1)$.
    Legendre,
    /// Generalized Laguerre $L^{(\alpha)}_k$, orthogonal for Gamma$(\alpha+1, 1)$; $\alpha > -1$.
    Laguerre { alpha: f64 },
    /// Jacobi $P^{(a,b)}_k$, orthogonal for the weight $(1-x)^a(1+x)^b$ on $[-1,1]$; $a, b > -1$.
    Jacobi { a: f64, b: f64 },
}

/// Why a family's parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FamilyError {
    #[error("Laguerre alpha must be finite and > -1, got {alpha}")]
    LaguerreAlpha { alpha: f64 },
    #[error("Jacobi parameters must be finite and > -1, got a = {a}, b = {b}")]
    JacobiParameters { a: f64, b: f64 },
}

/// Monic recurrence coefficients $\alpha_0..\alpha_{n-1}$ and $\beta_0..\beta_{n-1}$.
#[derive(Debug, Clone, PartialEq)]
pub struct Recurrence {
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
}

impl Family {
    /// A generalized Laguerre family, validated.
    pub fn laguerre(alpha: f64) -> Result<Self, FamilyError> {
        if alpha.is_finite() && alpha > -1.0 {
            Ok(Family::Laguerre { alpha })
        } else {
            Err(FamilyError::LaguerreAlpha { alpha })
        }
    }

    /// A Jacobi family, validated.
    pub fn jacobi(a: f64, b: f64) -> Result<Self, FamilyError> {
        if a.is_finite() && b.is_finite() && a > -1.0 && b > -1.0 {
            Ok(Family::Jacobi { a, b })
        } else {
            Err(FamilyError::JacobiParameters { a, b })
        }
    }

    /// Lower-case name, as used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Family::Hermite => "hermite",
            Family::Legendre => "legendre",
            Family::Laguerre { .. } => "laguerre",
            Family::Jacobi { .. } => "jacobi",
        }
    }

    /// Recurrence coefficient $\alpha_k$.
    pub fn alpha(&self, k: usize) -> f64 {
        let kf = k as f64;
        match *self {
            Family::Hermite | Family::Legendre => 0.0,
            Family::Laguerre { alpha } => 2.0 * kf + alpha + 1.0,
            Family::Jacobi { a, b } => {
                if k == 0 {
                    (b - a) / (a + b + 2.0)
                } else {
                    let s = 2.0 * kf + a + b;
                    (b * b - a * a) / (s * (s + 2.0))
                }
            }
        }
    }

    /// Recurrence coefficient $\beta_k$; $\beta_0 = 1$ (probability measure).
    pub fn beta(&self, k: usize) -> f64 {
        if k == 0 {
            return 1.0;
        }
        let kf = k as f64;
        match *self {
            Family::Hermite => kf,
            Family::Legendre => kf * kf / (4.0 * kf * kf - 1.0),
            Family::Laguerre { alpha } => kf * (kf + alpha),
            Family::Jacobi { a, b } => {
                if k == 1 {
                    // The general formula has (a+b+1)/(a+b+1), which is 0/0 at a+b = -1.
                    4.0 * (1.0 + a) * (1.0 + b) / ((2.0 + a + b).powi(2) * (3.0 + a + b))
                } else {
                    let s = 2.0 * kf + a + b;
                    4.0 * kf * (kf + a) * (kf + b) * (kf + a + b) / (s * s * (s + 1.0) * (s - 1.0))
                }
            }
        }
    }

    /// The first `n` recurrence coefficients.
    pub fn recurrence(&self, n: usize) -> Recurrence {
        Recurrence {
            alpha: (0..n).map(|k| self.alpha(k)).collect(),
            beta: (0..n).map(|k| self.beta(k)).collect(),
        }
    }

    /// True when all $\alpha_k = 0$, so that $\varphi_k$ has the parity of $k$.
    pub fn is_symmetric(&self) -> bool {
        match *self {
            Family::Hermite | Family::Legendre => true,
            Family::Laguerre { .. } => false,
            Family::Jacobi { a, b } => a == b,
        }
    }

    /// The support of the measure.
    pub fn support(&self) -> (f64, f64) {
        match self {
            Family::Hermite => (f64::NEG_INFINITY, f64::INFINITY),
            Family::Legendre | Family::Jacobi { .. } => (-1.0, 1.0),
            Family::Laguerre { .. } => (0.0, f64::INFINITY),
        }
    }

    /// A description of the probability measure, for help texts and reports.
    pub fn measure(&self) -> String {
        match self {
            Family::Hermite => "N(0, 1)".to_string(),
            Family::Legendre => "U(-1, 1)".to_string(),
            Family::Laguerre { alpha } => format!("Gamma({}, 1)", alpha + 1.0),
            Family::Jacobi { a, b } => format!("(1-x)^{a} (1+x)^{b} on [-1, 1], normalized"),
        }
    }

    /// Orthonormal polynomials $\varphi_0(x), \dots, \varphi_p(x)$ into `out[0..=p]`, by the recurrence.
    ///
    /// ```
    /// use gpcsim::family::Family;
    /// let mut v = [0.0; 3];
    /// Family::Hermite.orthonormal_into(2.0, &mut v);
    /// // He_2(x) = x^2 - 1, norm sqrt(2)
    /// assert!((v[2] - 3.0 / 2f64.sqrt()).abs() < 1e-15);
    /// ```
    pub fn orthonormal_into(&self, x: f64, out: &mut [f64]) {
        if out.is_empty() {
            return;
        }
        out[0] = 1.0;
        if out.len() == 1 {
            return;
        }
        let mut sqrt_beta_prev = 0.0; // sqrt(beta_0) multiplies phi_{-1} = 0
        let mut prev = 0.0;
        for k in 0..out.len() - 1 {
            let sqrt_beta_next = self.beta(k + 1).sqrt();
            let next = ((x - self.alpha(k)) * out[k] - sqrt_beta_prev * prev) / sqrt_beta_next;
            prev = out[k];
            out[k + 1] = next;
            sqrt_beta_prev = sqrt_beta_next;
        }
    }

    /// Allocating form of [`Family::orthonormal_into`] for degrees `0..=p`.
    pub fn orthonormal(&self, x: f64, p: usize) -> Vec<f64> {
        let mut out = vec![0.0; p + 1];
        self.orthonormal_into(x, &mut out);
        out
    }

    /// $\|\pi_k\|^2 = \prod_{j \le k}\beta_j$, the squared norm of the monic polynomial of degree $k$.
    pub fn monic_norm_squared(&self, k: usize) -> f64 {
        (0..=k).map(|j| self.beta(j)).product()
    }

    /// Coefficients $(c_0, c_1)$ of the standard variable $\xi = c_0\varphi_0 + c_1\varphi_1$.
    pub fn xi_coefficients(&self) -> (f64, f64) {
        (self.alpha(0), self.beta(1).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monic polynomial $\pi_k$ by its recurrence, to compare with closed forms.
    fn monic(f: Family, k: usize, x: f64) -> f64 {
        let (mut p0, mut p1) = (0.0, 1.0);
        for j in 0..k {
            let p2 = (x - f.alpha(j)) * p1 - if j == 0 { 0.0 } else { f.beta(j) * p0 };
            p0 = p1;
            p1 = p2;
        }
        p1
    }

    #[test]
    fn hermite_and_legendre_match_closed_forms() {
        for x in [-1.3, -0.2, 0.0, 0.7, 2.1] {
            let v = Family::Hermite.orthonormal(x, 4);
            let he4 = x.powi(4) - 6.0 * x * x + 3.0;
            assert!((v[4] - he4 / 24f64.sqrt()).abs() < 1e-13);
            let v = Family::Legendre.orthonormal(x, 3);
            let p3 = 0.5 * (5.0 * x.powi(3) - 3.0 * x);
            assert!((v[3] - p3 * 7f64.sqrt()).abs() < 1e-13);
        }
    }

    #[test]
    fn laguerre_matches_closed_form() {
        // L_2^(a)(x) = ((x^2 - 2(a+2)x + (a+1)(a+2)) / 2, monic form x^2 - 2(a+2)x + (a+1)(a+2).
        let a = 0.5;
        let f = Family::laguerre(a).unwrap();
        for x in [0.1, 1.0, 3.5] {
            let m = x * x - 2.0 * (a + 2.0) * x + (a + 1.0) * (a + 2.0);
            assert!((monic(f, 2, x) - m).abs() < 1e-13);
        }
    }

    #[test]
    fn jacobi_reduces_to_legendre() {
        let j = Family::jacobi(0.0, 0.0).unwrap();
        for k in 0..6 {
            assert!((j.alpha(k) - Family::Legendre.alpha(k)).abs() < 1e-15);
            assert!((j.beta(k) - Family::Legendre.beta(k)).abs() < 1e-15);
        }
        // a + b = -1 is regular thanks to the k = 1 special case.
        let j = Family::jacobi(-0.5, -0.5).unwrap();
        assert!(j.beta(1).is_finite() && j.beta(1) > 0.0);
        assert!((j.beta(1) - 0.5).abs() < 1e-15); // Chebyshev first kind: beta_1 = 1/2
    }

    #[test]
    fn invalid_parameters_are_refused() {
        assert!(Family::laguerre(-1.0).is_err());
        assert!(Family::jacobi(0.0, -2.0).is_err());
        assert!(Family::jacobi(f64::NAN, 0.0).is_err());
    }
}
