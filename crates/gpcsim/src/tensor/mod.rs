//! Sparse Galerkin tensors `⟨Φ_{i₁} Φ_{i₂} ⋯ Φ_{iₘ}⟩` of any order m, e.g. ⟨Φᵢ Φⱼ Φₖ⟩ for
//! m = 3, where ⟨·⟩ is the expectation under the joint probability measure of the inputs.
//!
//! For a tensor-product orthonormal basis the expectation factorizes over dimensions,
//!
//! ```text
//! ⟨ ∏_{s=1..m} Φ_{α⁽ˢ⁾} ⟩  =  ∏_{d=1..n} ⟨ ∏_{s=1..m} φ⁽ᵈ⁾_{α⁽ˢ⁾_d} ⟩_d ,
//! ```
//!
//! so every entry is a product of one-dimensional integrals. Those are computed once per
//! dimension by a Gauss rule of ⌊(P₁ + … + Pₘ)/2⌋ + 1 points, which is exact for the integrand's
//! degree P₁ + … + Pₘ (Pₛ the largest degree of slot s).
//!
//! **Zeros are decided by structure.** A one-dimensional factor with degrees a₁, …, aₘ vanishes
//! unless 2 maxₛ aₛ ≤ Σₛ aₛ (the product of the others has degree Σ − aₛ, and `φ_{aₛ}` is
//! orthogonal to every lower degree), and, for a symmetric family (αₖ ≡ 0), unless Σₛ aₛ is
//! even (parity). For Hermite, Legendre and Laguerre the linearization coefficients have no
//! cancellation, so these rules are exact; for the others a factor that evaluates to exactly
//! `0.0` is also excluded. No magnitude threshold is used.
//!
//! Slot 0 is the *output* index; entries are stored by output row with only the nonzeros.
//! Each slot has its own basis, so the output can range over a larger basis than the inputs
//! (e.g. degree p + 1 for exact projections of triple products).
//!
//! **The build** (`build.rs`, `walk.rs`) enumerates each row's nonzeros depth-first, the last
//! slot (or the last two, from order 4 on) dimension by dimension from the last to the first,
//! multiplying the 1-D factors in that order, and writes them once, in blocks of rows built in
//! parallel, into the storage the tensor keeps (`storage.rs`). For order 3 over total-degree
//! bases a row a visits only the slot-1 terms b with Σ_d |a_d − b_d| ≤ p (the last slot's
//! degree in dimension d is at least |a_d − b_d|), and only the dimensions where a or b is
//! nonzero. The entries, their order and their bits do not depend on the thread count.
//!
//! ## Reference
//! O. P. Le Maître, O. M. Knio, *Spectral Methods for Uncertainty Quantification*, Springer 2010,
//! §5.2 (Galerkin tensors and their sparsity).

mod build;
mod builder;
#[cfg(test)]
mod reference;
mod storage;
mod symmetric;
mod walk;

pub use builder::TensorBuilder;
pub use storage::SparseTensor;

use crate::basis::{Count, approx_f64, format_bytes};

/// Why a tensor could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TensorError {
    /// Fewer than two slots were given.
    #[error("a Galerkin tensor needs order >= 2, got {order}")]
    OrderTooLow {
        /// Number of slots given.
        order: usize,
    },
    /// The number of families differs from the dimension of the bases.
    #[error("{families} families given for bases of {dims} dimensions")]
    FamilyCount {
        /// Number of families given.
        families: usize,
        /// Dimension of the basis of slot 0.
        dims: usize,
    },
    /// A slot's basis has another dimension than the basis of slot 0.
    #[error("slot {slot} has a basis of {got} dimensions, expected {expected}")]
    DimensionMismatch {
        /// The slot.
        slot: usize,
        /// Dimension of its basis.
        got: usize,
        /// Dimension of the basis of slot 0.
        expected: usize,
    },
    /// More slots than [`TensorBuilder::MAX_ORDER`].
    #[error(
        "a Galerkin tensor of order {order} is above the maximum order {max}: its 1-D factor tables hold (p+1)^order entries and its nonzeros grow as M^(order-1), and Galerkin needs only order 3 (products of more factors are chained through third-order tensors)"
    )]
    OrderTooHigh {
        /// Number of slots given.
        order: usize,
        /// The maximum, [`TensorBuilder::MAX_ORDER`].
        max: usize,
    },
    /// The one-dimensional factor tables would be too large or too slow to compute.
    #[error("{}", tables_message(*.order, .entries, *.points, *.families))]
    TablesTooLarge {
        /// The tensor's order.
        order: usize,
        /// Entries of one table: the product over slots of (largest degree + 1).
        entries: Count,
        /// Gauss points of the rule that computes each entry.
        points: usize,
        /// Number of distinct families, one table each.
        families: usize,
    },
    /// [`TensorBuilder::build_with_limits`]: the estimated size is above the limit.
    #[error(
        "the tensor would take about {} ({} nonzeros estimated), above the limit of {}",
        format_bytes(*.bytes),
        approx_f64(*.nnz),
        format_bytes(*.limit)
    )]
    TooLarge {
        /// Estimated number of nonzeros.
        nnz: f64,
        /// Estimated size in bytes.
        bytes: f64,
        /// The limit in bytes.
        limit: f64,
    },
    /// [`TensorBuilder::build_with_limits`]: enumerating the nonzeros would take too long.
    #[error(
        "building the tensor would take {} enumeration steps, above the limit of {}",
        approx_f64(*.work),
        approx_f64(*.limit)
    )]
    TooSlow {
        /// Estimated steps: index combinations visited times dimensions, plus nonzeros.
        work: f64,
        /// The limit.
        limit: f64,
    },
    /// The one-dimensional Gauss rule could not be built.
    #[error(transparent)]
    Quadrature(#[from] crate::quadrature::QuadratureError),
}

fn tables_message(order: usize, entries: &Count, points: usize, families: usize) -> String {
    let bytes = entries.to_f64() * 8.0 * families as f64;
    let per = if families == 1 {
        String::new()
    } else {
        format!(" for each of {families} families")
    };
    if entries.exceeds(TensorBuilder::MAX_TABLE_ENTRIES as u128)
        || bytes > TensorBuilder::MAX_TABLE_ENTRIES as f64 * 8.0
    {
        format!(
            "the 1-D factors of this order-{order} tensor fill a table of {entries} entries{per} ({}), above the limit of {} entries",
            format_bytes(bytes),
            TensorBuilder::MAX_TABLE_ENTRIES
        )
    } else {
        let work = entries.to_f64() * points as f64 * order as f64 * families as f64;
        format!(
            "the 1-D factor table of this order-{order} tensor ({entries} entries{per}, {points} Gauss points each) takes {} multiplications, above the limit of {}",
            approx_f64(work),
            approx_f64(TensorBuilder::MAX_TABLE_WORK)
        )
    }
}

/// Limits on a tensor build, for [`TensorBuilder::build_with_limits`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensorLimits {
    /// Largest estimated size in bytes.
    pub bytes: f64,
    /// Largest estimated enumeration work ([`TensorEstimate::work`]).
    pub work: f64,
}

impl TensorLimits {
    /// The default: 4 GiB ([`TensorBuilder::DEFAULT_BYTE_LIMIT`]) and 10⁹ enumeration steps
    /// (a few seconds).
    pub const DEFAULT: TensorLimits = TensorLimits {
        bytes: TensorBuilder::DEFAULT_BYTE_LIMIT as f64,
        work: 1e9,
    };
    /// What a forced build may still take: 64 GiB and 10¹¹ steps (minutes); beyond, a build
    /// would not finish or not fit.
    pub const FORCED: TensorLimits = TensorLimits {
        bytes: (64u64 << 30) as f64,
        work: 1e11,
    };
}

/// An estimate of a tensor's size and build work, from [`TensorBuilder::estimate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensorEstimate {
    /// Estimated number of nonzeros.
    pub nnz: f64,
    /// Estimated size in bytes (see [`TensorBuilder::estimate_bytes`]).
    pub bytes: f64,
    /// Estimated enumeration work: [`TensorBuilder::enumeration_work`] plus the nonzeros.
    pub work: f64,
}

impl TensorEstimate {
    /// Checks the estimate against `limits`, bytes first.
    ///
    /// # Errors
    ///
    /// [`TensorError::TooLarge`] or [`TensorError::TooSlow`].
    pub fn check(&self, limits: TensorLimits) -> Result<(), TensorError> {
        if self.bytes > limits.bytes {
            return Err(TensorError::TooLarge {
                nnz: self.nnz,
                bytes: self.bytes,
                limit: limits.bytes,
            });
        }
        if self.work > limits.work {
            return Err(TensorError::TooSlow {
                work: self.work,
                limit: limits.work,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::Basis;
    use crate::family::Family;
    use crate::quadrature::{GaussRule, TensorRule};

    fn triple(families: &[Family], p: usize) -> (Basis, SparseTensor) {
        let b = Basis::total_degree(families.len(), p).unwrap();
        let t = TensorBuilder::new(families, &[&b, &b, &b]).unwrap().build();
        (b, t)
    }

    #[test]
    fn hermite_nonzero_counts_match_the_oracle() {
        let h = [Family::Hermite; 4];
        assert_eq!(triple(&h, 4).1.nnz(), 4980);
        assert_eq!(triple(&h, 5).1.nnz(), 19668);
    }

    /// Every entry (zero or not) against brute-force tensor Gauss quadrature.
    fn check_against_quadrature(families: &[Family], degrees: &[usize]) {
        let bases: Vec<Basis> = degrees
            .iter()
            .map(|&p| Basis::total_degree(families.len(), p).unwrap())
            .collect();
        let refs: Vec<&Basis> = bases.iter().collect();
        let t = TensorBuilder::new(families, &refs).unwrap().build();
        let total: usize = degrees.iter().sum();
        let rule = TensorRule::isotropic(families, GaussRule::points_for_degree(total)).unwrap();
        // Values of every basis function at every node.
        let pmax = *degrees.iter().max().unwrap();
        let big = Basis::total_degree(families.len(), pmax).unwrap();
        let phi: Vec<Vec<f64>> = (0..rule.len())
            .map(|q| {
                let x = rule.node(q);
                let uni: Vec<Vec<f64>> = families
                    .iter()
                    .zip(x)
                    .map(|(f, &xd)| f.orthonormal(xd, pmax))
                    .collect();
                big.iter()
                    .map(|a| {
                        a.iter()
                            .enumerate()
                            .map(|(d, &k)| uni[d][k as usize])
                            .product()
                    })
                    .collect()
            })
            .collect();
        let order = degrees.len();
        let mut counter = vec![0usize; order];
        let mut dense_nonzeros = 0usize;
        loop {
            let exact: f64 = (0..rule.len())
                .map(|q| rule.weights[q] * counter.iter().map(|&c| phi[q][c]).product::<f64>())
                .sum();
            let others: Vec<u32> = counter[1..].iter().map(|&c| c as u32).collect();
            let stored = t.get(counter[0], &others);
            assert!(
                (stored - exact).abs() < crate::tolerance::PROJECTION_ROUNDING,
                "{counter:?}: stored {stored}, quadrature {exact}"
            );
            if stored != 0.0 {
                dense_nonzeros += 1;
            } else {
                // Structural zero: the brute-force value must be rounding noise.
                assert!(exact.abs() < crate::tolerance::PROJECTION_ROUNDING);
            }
            let mut s = order;
            loop {
                if s == 0 {
                    assert_eq!(dense_nonzeros, t.nnz());
                    return;
                }
                s -= 1;
                counter[s] += 1;
                if counter[s] < bases[s].len() {
                    break;
                }
                counter[s] = 0;
            }
        }
    }

    /// The build against the previous algorithm, kept in `reference.rs`: the same entries in
    /// the same order within each row, and bit-identical values.
    fn assert_same_as_reference(families: &[Family], slots: &[&Basis]) {
        let builder = TensorBuilder::new(families, slots).unwrap();
        let t = builder.build();
        let reference = builder.build_reference();
        let k = slots.len() - 1;
        assert_eq!(t.rows(), reference.len());
        let mut nnz = 0;
        for (i, (others, values)) in reference.iter().enumerate() {
            assert_eq!(t.row_nnz(i), values.len(), "row {i}");
            assert_eq!(t.row(i).count(), values.len(), "row {i}");
            for (e, (idx, v)) in t.row(i).enumerate() {
                assert_eq!(idx, &others[e * k..(e + 1) * k], "row {i}, entry {e}");
                assert_eq!(v.to_bits(), values[e].to_bits(), "row {i}, entry {e}: {v}");
            }
            nnz += values.len();
        }
        assert_eq!(t.nnz(), nnz);
        assert!(nnz > 0);
    }

    #[test]
    fn build_matches_the_previous_algorithm_bit_for_bit() {
        let (h, leg) = (Family::Hermite, Family::Legendre);
        let lag = Family::laguerre(0.5).unwrap();
        let jac = Family::jacobi(1.0, 0.5).unwrap();
        // The bench's tensors: order 3, n = 10, p = 4 (M = 1001); order 4, n = 4, p = 5.
        let b = Basis::total_degree(10, 4).unwrap();
        assert_same_as_reference(&[h; 10], &[&b, &b, &b]);
        // ... which is walked over each row's nonzero dimensions only: ⟨φ₀³⟩ is exactly 1.0.
        assert!(
            TensorBuilder::new(&[h; 10], &[&b, &b, &b])
                .unwrap()
                .sparse_rows
        );
        let b = Basis::total_degree(4, 5).unwrap();
        assert_same_as_reference(&[h; 4], &[&b, &b, &b, &b]);
        // Galerkin's shapes: the output of degree p + 1 over inputs of degree p, chained
        // products, a larger middle or last slot; mixed and non-symmetric families.
        let p = Basis::total_degree(3, 3).unwrap();
        let q = Basis::total_degree(3, 4).unwrap();
        assert_same_as_reference(&[h, leg, lag], &[&q, &p, &p]);
        assert_same_as_reference(&[jac, h, leg], &[&p, &q, &p]);
        assert_same_as_reference(&[jac, h, leg], &[&p, &p, &q]);
        assert_same_as_reference(&[h; 3], &[&p, &p, &q]);
        assert_same_as_reference(&[h; 3], &[&q, &q, &p]);
        assert_same_as_reference(&[lag, lag, jac], &[&p, &p, &q, &p]);
        assert_same_as_reference(&[h, lag, leg], &[&q, &p, &p, &q]);
        // Orders 2 and 5; one dimension.
        let one = Basis::total_degree(1, 6).unwrap();
        assert_same_as_reference(&[jac], &[&one, &one]);
        assert_same_as_reference(&[lag], &[&one, &one, &one]);
        assert_same_as_reference(&[h, lag, leg], &[&p, &q]);
        let small = Basis::total_degree(2, 2).unwrap();
        assert_same_as_reference(&[h, lag], &[&small; 5]);
        // A custom (aPC) family, whose zeros are partly decided by exact zero values.
        let skewed = crate::distribution::Distribution::from(
            crate::distribution::LogNormal::new(0.0, 0.5).unwrap(),
        )
        .family();
        let b = Basis::total_degree(2, 3).unwrap();
        assert_same_as_reference(&[skewed, h], &[&b, &b, &b]);
        assert_same_as_reference(&[h, skewed], &[&b, &b, &b, &b]);
        // Bases without ranking tables (hyperbolic): looked up, not ranked, in any slot.
        let hyp = Basis::hyperbolic(3, 5, 0.5).unwrap();
        assert_same_as_reference(&[h, leg, jac], &[&hyp, &hyp, &hyp]);
        assert_same_as_reference(&[h, leg, jac], &[&p, &hyp, &p]);
        assert_same_as_reference(&[h, leg, jac], &[&p, &p, &hyp]);
        assert_same_as_reference(&[h, leg, jac], &[&hyp, &p, &hyp, &p]);
        assert_same_as_reference(&[h, leg, jac], &[&p, &p, &p, &hyp]);
        assert_same_as_reference(&[h, leg, jac], &[&hyp, &hyp, &p, &q]);
        // Which of these took the fourth-order path that walks half the rows (slots 0 and 1
        // alike) and which the general one.
        let symmetric =
            |f: &[Family], s: &[&Basis]| TensorBuilder::new(f, s).unwrap().symmetric_leading_pair();
        let b4 = Basis::total_degree(4, 5).unwrap();
        assert!(symmetric(&[h; 4], &[&b4, &b4, &b4, &b4]));
        assert!(symmetric(&[lag, lag, jac], &[&p, &p, &q, &p]));
        assert!(symmetric(&[h, leg, jac], &[&hyp, &hyp, &p, &q]));
        assert!(!symmetric(&[h, lag, leg], &[&q, &p, &p, &q]));
        assert!(!symmetric(&[h, leg, jac], &[&hyp, &p, &hyp, &p]));
        assert!(!symmetric(&[h, leg, jac], &[&p, &p, &q]));
        // ... and which the third-order one (total-degree slots, slots 0 and 1 alike).
        let symmetric3 = |f: &[Family], s: &[&Basis]| {
            TensorBuilder::new(f, s).unwrap().symmetric_leading_pair3()
        };
        let b10 = Basis::total_degree(10, 4).unwrap();
        assert!(symmetric3(&[h; 10], &[&b10, &b10, &b10]));
        assert!(symmetric3(&[h; 3], &[&p, &p, &q]));
        assert!(symmetric3(&[h; 3], &[&q, &q, &p]));
        assert!(!symmetric3(&[h; 3], &[&q, &p, &p]));
        assert!(!symmetric3(&[h, leg, jac], &[&hyp, &hyp, &hyp]));
        assert!(!symmetric3(&[h; 4], &[&b4, &b4, &b4, &b4]));
    }

    #[test]
    fn build_is_the_same_on_any_thread_count() {
        let b = Basis::total_degree(3, 4).unwrap();
        // The symmetric fourth- and third-order paths.
        for slots in [vec![&b; 4], vec![&b; 3]] {
            let builder = TensorBuilder::new(&[Family::Hermite; 3], &slots).unwrap();
            let on = |threads| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| builder.build())
            };
            let (one, three) = (on(1), on(3));
            assert_eq!(one.nnz(), three.nnz());
            for i in 0..b.len() {
                assert!(
                    one.row(i)
                        .zip(three.row(i))
                        .all(|((a, x), (b, y))| a == b && x.to_bits() == y.to_bits()),
                    "row {i}"
                );
            }
        }
    }

    #[test]
    fn third_order_entries_match_quadrature_for_mixed_families() {
        let fams = [
            Family::Hermite,
            Family::Legendre,
            Family::laguerre(0.5).unwrap(),
        ];
        check_against_quadrature(&fams, &[3, 2, 2]);
        check_against_quadrature(
            &[Family::jacobi(1.0, 0.5).unwrap(), Family::Hermite],
            &[4, 3, 3],
        );
    }

    #[test]
    fn fourth_order_entries_match_quadrature() {
        check_against_quadrature(&[Family::Hermite, Family::Legendre], &[3, 2, 2, 1]);
        check_against_quadrature(
            &[Family::laguerre(0.0).unwrap(), Family::Hermite],
            &[2, 2, 2, 2],
        );
    }

    #[test]
    fn second_order_is_the_identity() {
        let fams = [Family::Hermite, Family::laguerre(1.0).unwrap()];
        let b = Basis::total_degree(2, 3).unwrap();
        let t = TensorBuilder::new(&fams, &[&b, &b]).unwrap().build();
        assert_eq!(t.nnz(), b.len());
        for i in 0..b.len() {
            assert!((t.get(i, &[i as u32]) - 1.0).abs() < 1e-13);
        }
    }

    #[test]
    fn estimate_is_close_and_limit_refuses() {
        let b = Basis::total_degree(4, 4).unwrap();
        let builder = TensorBuilder::new(&[Family::Hermite; 4], &[&b, &b, &b]).unwrap();
        let est = builder.estimate_nnz() as f64;
        assert!((est / 4980.0 - 1.0).abs() < 0.5, "estimate {est}");
        assert!(matches!(
            builder.build_with_limit(1000),
            Err(TensorError::TooLarge { .. })
        ));
    }

    #[test]
    fn sampled_estimates_of_higher_orders_are_close() {
        // Order 4, n = 4, p = 4 (the bench's p = 5 has 4,001,740 nonzeros; p = 4 keeps the test
        // quick): against the exact count.
        let b = Basis::total_degree(4, 4).unwrap();
        let builder = TensorBuilder::new(&[Family::Hermite; 4], &[&b, &b, &b, &b]).unwrap();
        let exact = builder.build().nnz() as f64;
        let est = builder.estimate_nnz_f64();
        assert!(
            (est / exact - 1.0).abs() < 0.15,
            "estimate {est}, exact {exact}"
        );
        // Mixed families share no table; the estimate still sees the structure.
        let fams = [Family::Hermite, Family::laguerre(0.5).unwrap()];
        let b = Basis::total_degree(2, 3).unwrap();
        let builder = TensorBuilder::new(&fams, &[&b, &b, &b, &b, &b]).unwrap();
        let exact = builder.build().nnz() as f64;
        let est = builder.estimate_nnz_f64();
        assert!(
            (est / exact - 1.0).abs() < 0.15,
            "estimate {est}, exact {exact}"
        );
    }

    #[test]
    fn oversized_requests_are_refused_before_any_long_loop() {
        let t = std::time::Instant::now();
        let b = Basis::total_degree(2, 3).unwrap();
        let slots = vec![&b; 1000];
        let err = TensorBuilder::new(&[Family::Hermite; 2], &slots).unwrap_err();
        assert_eq!(
            err,
            TensorError::OrderTooHigh {
                order: 1000,
                max: TensorBuilder::MAX_ORDER
            }
        );
        // Degree 200, order 4: 201^4 table entries (12 GiB) are refused, not allocated.
        let b = Basis::total_degree(1, 200).unwrap();
        let err = TensorBuilder::new(&[Family::Hermite], &[&b, &b, &b, &b]).unwrap_err();
        assert!(matches!(err, TensorError::TablesTooLarge { .. }), "{err}");
        assert!(
            err.to_string().contains("1632240801 entries (12.2 GiB)"),
            "{err}"
        );
        // Order 8 over 35 terms: about 7e9 enumeration steps, refused by the work limit.
        let b = Basis::total_degree(4, 3).unwrap();
        let builder = TensorBuilder::new(&[Family::Hermite; 4], &[&b; 8]).unwrap();
        let err = builder
            .build_with_limits(TensorLimits::DEFAULT)
            .unwrap_err();
        assert!(matches!(err, TensorError::TooSlow { .. }), "{err}");
        // Its estimate is quick and far above what even a forced build may take.
        let e = builder.estimate();
        assert!(e.check(TensorLimits::FORCED).is_err(), "{e:?}");
        assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
    }

    #[test]
    fn mismatched_inputs_are_refused() {
        let b = Basis::total_degree(2, 2).unwrap();
        let c = Basis::total_degree(3, 2).unwrap();
        assert!(matches!(
            TensorBuilder::new(&[Family::Hermite], &[&b, &b, &b]),
            Err(TensorError::FamilyCount { .. })
        ));
        assert!(matches!(
            TensorBuilder::new(&[Family::Hermite; 2], &[&b, &c, &b]),
            Err(TensorError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            TensorBuilder::new(&[Family::Hermite; 2], &[&b]),
            Err(TensorError::OrderTooLow { .. })
        ));
    }
}
