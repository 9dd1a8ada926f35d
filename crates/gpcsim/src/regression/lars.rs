//! Hybrid least-angle regression (LARS) with corrected leave-one-out selection.
//!
//! The constant term is always in. The other candidate columns are taken orthogonal to it and
//! normalised, `x_j = P⊥ψ_j / ‖P⊥ψ_j‖`, and the response centred, `r = P⊥y`. LARS (Efron et al.
//! 2004) moves along the equiangular direction of the active set A: with correlations
//! `c_j = x_jᵀ r`, `C = max |c_j|`, signs `s_A`, `G_A = X_AᵀX_A`,
//!
//! ```text
//! A_A = (s_Aᵀ G_A⁻¹ s_A)^(−1/2),   u = A_A X_A G_A⁻¹ s_A,   a_j = x_jᵀ u,
//! γ = min⁺_{j ∉ A} { (C − c_j)/(A_A − a_j), (C + c_j)/(A_A + a_j) },
//! c ← c − γ a,   C ← C − γ A_A,
//! ```
//!
//! and the minimising j enters A. The active columns `[1, ψ_A]` are kept as a growing QR
//! (see [`super::qr`]); since `P⊥ψ_A = Q' R'` (Q, R without the constant's row and column),
//! `G_A = D⁻¹R'ᵀR'D⁻¹` with `D = diag ‖P⊥ψ_j‖`, and
//!
//! ```text
//! v = R'⁻ᵀ D s_A,   A_A = 1/‖v‖,   u = A_A Q' v,
//! ```
//!
//! which costs O(k²) + O(N·k) per step from `R⁻¹`, plus O(N·M) for the new correlations.
//! **Hybrid**: after each step the same QR gives the least-squares fit on `[1, ψ_A]`, its
//! residual and hat diagonal in O(N), so its corrected LOO error (see [`super::loo`]); the active
//! set of the smallest corrected error is kept (Blatman & Sudret 2011). The path stops early
//! when the error has risen above [`MAX_ERROR_FACTOR`] times its minimum (as OpenTURNS'
//! `LeastSquaresMetaModelSelection` does), when the fit is exact, at P = N − 1 terms, or when no
//! candidate is left. Columns dependent on the active ones (to [`super::RANK_TOLERANCE`])
//! are dropped from the candidates.
//!
//! ## Reference
//! * B. Efron, T. Hastie, I. Johnstone, R. Tibshirani, *Least angle regression*, Ann. Statist.
//!   32 (2004) 407–499, §2 (the LARS step, eqs. 2.4–2.13).
//! * G. Blatman, B. Sudret, *Adaptive sparse polynomial chaos expansion based on least angle
//!   regression*, J. Comput. Phys. 230 (2011) 2345–2367, §4–5 (hybrid LARS, corrected LOO).

use super::loo;
use super::qr::{IncrementalQr, Residual, dot};
use super::{CANCELLATION, EXACT_FIT, MAX_ERROR_FACTOR, RANK_TOLERANCE, STEP_FLOOR};
use super::{OutputFit, SelectedTerms};

/// Hybrid LARS of one output on the columns of `psi` (N×M column-major, the (weighted) design
/// matrix of the candidate basis, column 0 the constant); `y` is the (weighted) response,
/// `weights` the least-squares weights of mean 1 (for the variance of y), `raw_y` the response
/// as given.
pub fn select(
    psi: &[f64],
    samples: usize,
    y: &[f64],
    raw_y: &[f64],
    weights: Option<&[f64]>,
) -> SelectedTerms {
    let n = samples;
    let m = psi.len() / n;
    let col = |j: usize| &psi[j * n..(j + 1) * n];
    let variance = loo::sample_variance(raw_y, weights);

    let mut qr = IncrementalQr::new(n);
    let mut fit = Residual::new(y);
    let q0 = qr
        .push(col(0))
        .expect("the constant column has positive weights")
        .to_vec();
    fit.absorb(&q0);
    let centred_norm = dot(&fit.r, &fit.r).sqrt();
    let mut active: Vec<usize> = vec![0];
    let mut is_active = vec![false; m];
    let first = loo::loo_errors(&fit.r, qr.hat(), variance, 1, qr.rinv_frobenius2());
    let mut best = (1usize, first);

    // Norms of the candidates orthogonal to the constant, and their correlations with r.
    let mut norm = vec![0.0; m];
    let mut candidate = vec![false; m];
    let mut c = vec![0.0; m];
    for j in 1..m {
        let a = col(j);
        let p = dot(&q0, a);
        let full = dot(a, a);
        let orth2 = (full - p * p).max(0.0);
        // Re-measure the orthogonal part directly when cancellation makes the difference unsafe.
        let orth = if orth2 > CANCELLATION * full {
            orth2.sqrt()
        } else {
            a.iter()
                .zip(&q0)
                .map(|(ai, qi)| (ai - p * qi).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        if orth > RANK_TOLERANCE * full.sqrt() {
            norm[j] = orth;
            candidate[j] = true;
            c[j] = dot(a, &fit.r) / orth;
        }
    }
    let mut big_c = (1..m)
        .filter(|&j| candidate[j])
        .map(|j| c[j].abs())
        .fold(0.0, f64::max);
    let start_c = big_c;
    // A centred response of zero (a constant output) needs no term beyond the constant.
    let mut entering = (1..m)
        .filter(|&j| candidate[j] && start_c > 0.0)
        .max_by(|&a, &b| c[a].abs().total_cmp(&c[b].abs()));

    let mut u = vec![0.0; n];
    let mut a_all = vec![0.0; m];
    while let Some(j) = entering.take() {
        candidate[j] = false;
        if let Ok(q) = qr.push(col(j)) {
            let q = q.to_vec();
            fit.absorb(&q);
            active.push(j);
            is_active[j] = true;
            let p = active.len();
            let e = loo::loo_errors(&fit.r, qr.hat(), variance, p, qr.rinv_frobenius2());
            if e.corrected < best.1.corrected {
                best = (p, e);
            }
            let exact = dot(&fit.r, &fit.r).sqrt() <= EXACT_FIT * centred_norm;
            let risen = e.corrected > MAX_ERROR_FACTOR * best.1.corrected;
            if exact || risen || p + 1 >= n {
                break;
            }
        }
        if big_c <= EXACT_FIT * start_c {
            break;
        }
        // Equiangular direction of the active set (without the constant): v = R'⁻ᵀ D s.
        let k = active.len() - 1;
        let b: Vec<f64> = active[1..]
            .iter()
            .map(|&a| norm[a] * c[a].signum())
            .collect();
        let mut v = vec![0.0; k];
        for (jj, vj) in v.iter_mut().enumerate() {
            // Column jj+1 of R⁻¹ restricted to rows 1..: the lower-right block of R⁻¹ is R'⁻¹.
            let rc = qr.rinv_column(jj + 1);
            *vj = (0..=jj).map(|ii| rc[ii + 1] * b[ii]).sum();
        }
        let aa = 1.0 / dot(&v, &v).sqrt();
        u.iter_mut().for_each(|x| *x = 0.0);
        for (jj, vj) in v.iter().enumerate() {
            super::qr::axpy(aa * vj, qr.q(jj + 1), &mut u);
        }
        // The step to the next entering candidate.
        let mut gamma = f64::INFINITY;
        for l in 1..m {
            if candidate[l] || is_active[l] {
                a_all[l] = dot(col(l), &u) / norm[l];
            }
            if !candidate[l] {
                continue;
            }
            for g in [
                (big_c - c[l]) / (aa - a_all[l]),
                (big_c + c[l]) / (aa + a_all[l]),
            ] {
                if g > STEP_FLOOR * big_c / aa && g < gamma {
                    gamma = g;
                    entering = Some(l);
                }
            }
        }
        if entering.is_none() {
            break;
        }
        for l in 1..m {
            c[l] -= gamma * a_all[l];
        }
        big_c -= gamma * aa;
    }

    let (p, errors) = best;
    let terms = active[..p].to_vec();
    SelectedTerms {
        coefficients: qr.solve(&fit.z[..p]),
        fit: OutputFit::new(errors, p),
        condition_number: qr.condition_number(p),
        terms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With orthogonal columns (an 8×8 Sylvester–Hadamard matrix, column 0 constant) the LARS
    /// path enters the terms in decreasing order of |coefficient| (Efron et al. 2004, §2: the
    /// equiangular step reaches the next correlation exactly then), and the hybrid fit stops
    /// at the exact support.
    #[test]
    fn orthogonal_columns_enter_by_decreasing_coefficient() {
        let n = 8;
        let h = |i: usize, j: usize| {
            if (i & j).count_ones().is_multiple_of(2) {
                1.0
            } else {
                -1.0
            }
        };
        let psi: Vec<f64> = (0..n).flat_map(|j| (0..n).map(move |i| h(i, j))).collect();
        let beta = [(0, 3.0), (3, 2.0), (5, -1.5), (1, 0.5), (6, 0.1)];
        let y: Vec<f64> = (0..n)
            .map(|i| beta.iter().map(|&(j, b)| b * h(i, j)).sum())
            .collect();
        let s = select(&psi, n, &y, &y, None);
        assert_eq!(s.terms, [0, 3, 5, 1, 6]);
        for (c, (_, b)) in s.coefficients.iter().zip(beta) {
            assert!((c - b).abs() < 1e-14, "{c} vs {b}");
        }
        assert!(s.fit.loo_error < 1e-28, "{:?}", s.fit);
        assert!((s.condition_number - 1.0).abs() < 1e-14);
    }
}
