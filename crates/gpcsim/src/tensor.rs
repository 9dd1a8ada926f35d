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
//! ## Reference
//! O. P. Le Maître, O. M. Knio, *Spectral Methods for Uncertainty Quantification*, Springer 2010,
//! §5.2 (Galerkin tensors and their sparsity).

use crate::basis::{Basis, Count, approx_f64, format_bytes};
use crate::family::Family;
use crate::quadrature::GaussRule;
use rayon::prelude::*;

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

/// A sparse tensor of order m = [`SparseTensor::order`], stored by output index (slot 0).
///
/// The entry at `(i, j₁, …, j_{m−1})` is `⟨Φ_i Φ_{j₁} ⋯ Φ_{j_{m−1}}⟩`, with `i` a term of the
/// basis of slot 0 and `j_s` one of slot s. Only structural nonzeros are stored: per output row,
/// the other slots' indices and the value. Built by [`TensorBuilder`].
#[derive(Debug, Clone)]
pub struct SparseTensor {
    order: usize,
    slot_sizes: Vec<usize>,
    /// Row `i` holds entries `row_start[i]..row_start[i+1]`.
    row_start: Vec<usize>,
    /// For each entry the indices of slots `1..order`, `order - 1` per entry.
    others: Vec<u32>,
    values: Vec<f64>,
}

impl SparseTensor {
    /// The order m: the number of slots.
    pub fn order(&self) -> usize {
        self.order
    }
    /// Basis size of each slot.
    pub fn slot_sizes(&self) -> &[usize] {
        &self.slot_sizes
    }
    /// Number of stored (ordered) nonzeros.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }
    /// Number of output rows: the size of the basis of slot 0.
    pub fn rows(&self) -> usize {
        self.row_start.len() - 1
    }
    /// Entries of output row `i`: the indices of slots `1..m` (`m − 1` of them) and the value.
    ///
    /// # Panics
    ///
    /// If `i >= self.rows()`.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (&[u32], f64)> + '_ {
        let k = self.order - 1;
        let range = self.row_start[i]..self.row_start[i + 1];
        self.others[range.start * k..range.end * k]
            .chunks_exact(k)
            .zip(&self.values[range])
            .map(|(idx, &v)| (idx, v))
    }
    /// Number of nonzeros in row `i`.
    pub fn row_nnz(&self, i: usize) -> usize {
        self.row_start[i + 1] - self.row_start[i]
    }
    /// The entry at `(i, others...)`, zero if structurally zero; `others` holds the `m − 1`
    /// indices of slots `1..m`. A linear search through row `i`.
    ///
    /// # Panics
    ///
    /// If `i >= self.rows()`.
    pub fn get(&self, i: usize, others: &[u32]) -> f64 {
        self.row(i)
            .find(|(idx, _)| *idx == others)
            .map_or(0.0, |(_, v)| v)
    }
    /// Approximate heap size in bytes.
    pub fn bytes(&self) -> usize {
        self.values.len() * 8 + self.others.len() * 4 + self.row_start.len() * 8
    }
    /// Third-order contraction `y_i = Σ_{j,k} T_{ijk} a_j b_k` (allocation-free): the Galerkin
    /// projection of the product of the expansions `a` (slot 1) and `b` (slot 2) onto the
    /// basis of slot 0. Writes `y[..rows()]`; a shorter `y` gets only its first rows.
    ///
    /// # Panics
    ///
    /// If the tensor is not of order 3, or if `a` or `b` is shorter than the basis of its slot.
    ///
    /// ```
    /// use gpcsim::{basis::Basis, family::Family, tensor::TensorBuilder};
    /// let b = Basis::total_degree(1, 2).unwrap(); // 1, ξ, (ξ² − 1)/√2
    /// let t = TensorBuilder::new(&[Family::Hermite], &[&b, &b, &b]).unwrap().build();
    /// let xi = [0.0, 1.0, 0.0];
    /// let mut y = [0.0; 3];
    /// t.contract3_into(&xi, &xi, &mut y);
    /// // ξ · ξ = 1 + √2 Φ₂
    /// assert!((y[0] - 1.0).abs() < 1e-13 && y[1] == 0.0 && (y[2] - 2f64.sqrt()).abs() < 1e-13);
    /// ```
    pub fn contract3_into(&self, a: &[f64], b: &[f64], y: &mut [f64]) {
        assert_eq!(self.order, 3, "contract3_into needs a third-order tensor");
        for (i, yi) in y.iter_mut().enumerate().take(self.rows()) {
            let mut acc = 0.0;
            for (idx, v) in self.row(i) {
                acc += v * a[idx[0] as usize] * b[idx[1] as usize];
            }
            *yi = acc;
        }
    }
}

/// Builds [`SparseTensor`]s over one family per dimension and one basis per slot.
///
/// [`TensorBuilder::new`] computes, per dimension, the one-dimensional factors `⟨∏ₛ φ_{aₛ}⟩`
/// by Gauss quadrature; [`TensorBuilder::build`] then enumerates the structural nonzeros of
/// every output row, rows in parallel (rayon).
///
/// ```
/// use gpcsim::{basis::Basis, family::Family, tensor::TensorBuilder};
/// let b = Basis::total_degree(1, 2).unwrap(); // Φ₀ = 1, Φ₁ = ξ, Φ₂ = (ξ² − 1)/√2
/// let t = TensorBuilder::new(&[Family::Hermite], &[&b, &b, &b]).unwrap().build();
/// // ⟨Φ₂ Φ₁ Φ₁⟩ = E[(ξ² − 1) ξ²] / √2 = (3 − 1)/√2 = √2
/// assert!((t.get(2, &[1, 1]) - 2f64.sqrt()).abs() < 1e-13);
/// // Odd total degree: a structural zero, not stored.
/// assert_eq!(t.get(1, &[1, 1]), 0.0);
/// assert_eq!(t.nnz(), 11);
/// ```
#[derive(Debug, Clone)]
pub struct TensorBuilder<'a> {
    families: Vec<Family>,
    slots: Vec<&'a Basis>,
    /// Per distinct family: the 1-D table of `⟨∏ₛ φ_{aₛ}⟩`, indexed by `strides`.
    tables: Vec<Vec<f64>>,
    /// For each dimension, its family's table in `tables`.
    table_of: Vec<usize>,
    strides: Vec<usize>,
    max_degree: Vec<usize>,
    symmetric: Vec<bool>,
    /// Order >= 4: per table and prefix (degrees of slots `0..order-2`), the nonzero
    /// `(k, l, value)` of the last two slots, so those are enumerated directly.
    pair_lists: Option<Vec<Vec<PairList>>>,
}

/// Nonzero 1-D factors for the last two slots given the others' degrees.
#[derive(Debug, Clone, Default)]
struct PairList {
    entries: Vec<(u16, u16, f64)>,
    min_k: usize,
    min_l: usize,
}

impl<'a> TensorBuilder<'a> {
    /// Default memory limit for a built tensor, for [`TensorBuilder::build_with_limit`]: 4 GiB.
    pub const DEFAULT_BYTE_LIMIT: u64 = 4 << 30;
    /// Largest order (number of slots): 8. The 1-D factor tables hold `(p+1)^m` entries and the
    /// nonzeros grow as `M^(m−1)`, so higher orders are out of reach for any useful basis; the
    /// Galerkin method needs order 3 only.
    pub const MAX_ORDER: usize = 8;
    /// Most entries of the 1-D factor tables (over all distinct families): 2²⁴, 128 MiB.
    pub const MAX_TABLE_ENTRIES: u64 = 1 << 24;
    /// Most multiplications computing the 1-D factor tables (entries × Gauss points × order):
    /// 2³¹, about a second on two cores.
    pub const MAX_TABLE_WORK: f64 = (1u64 << 31) as f64;

    /// Checks, before anything is computed, that the 1-D factor tables of a tensor whose slots
    /// have largest degrees `degrees` over `distinct_families` families fit
    /// [`TensorBuilder::MAX_TABLE_ENTRIES`] and [`TensorBuilder::MAX_TABLE_WORK`].
    ///
    /// # Errors
    ///
    /// [`TensorError::OrderTooLow`], [`TensorError::OrderTooHigh`] or
    /// [`TensorError::TablesTooLarge`].
    ///
    /// ```
    /// use gpcsim::tensor::{TensorBuilder, TensorError};
    /// assert!(TensorBuilder::check_tables(&[5, 5, 5, 5], 1).is_ok());
    /// // Order 4 of degree 200: 201⁴ ≈ 1.6·10⁹ entries (12 GiB), refused before allocating.
    /// assert!(matches!(
    ///     TensorBuilder::check_tables(&[200; 4], 1),
    ///     Err(TensorError::TablesTooLarge { .. })
    /// ));
    /// ```
    pub fn check_tables(degrees: &[usize], distinct_families: usize) -> Result<(), TensorError> {
        let order = degrees.len();
        if order < 2 {
            return Err(TensorError::OrderTooLow { order });
        }
        if order > Self::MAX_ORDER {
            return Err(TensorError::OrderTooHigh {
                order,
                max: Self::MAX_ORDER,
            });
        }
        let entries = degrees.iter().fold(Count::new(1), |acc, &p| {
            acc.times(Count::new(p as u128 + 1))
        });
        let total: u128 = degrees.iter().map(|&p| p as u128).sum();
        let points = GaussRule::points_for_degree(total.min(usize::MAX as u128) as usize);
        let families = distinct_families.max(1);
        let all = entries.times(Count::new(families as u128));
        if all.exceeds(Self::MAX_TABLE_ENTRIES as u128)
            || all.to_f64() * points as f64 * order as f64 > Self::MAX_TABLE_WORK
        {
            return Err(TensorError::TablesTooLarge {
                order,
                entries,
                points,
                families,
            });
        }
        Ok(())
    }

    /// Index combinations the build visits before the last slot (the last two from order 4 on,
    /// which are walked together), times the dimension: the part of the build's work that does
    /// not depend on the nonzeros. `slot_sizes` are the bases' sizes, as floats so that the
    /// product cannot overflow.
    ///
    /// ```
    /// use gpcsim::tensor::TensorBuilder;
    /// assert_eq!(TensorBuilder::enumeration_work(4, &[70.0; 3]), 70.0 * 70.0 * 4.0);
    /// assert_eq!(TensorBuilder::enumeration_work(4, &[35.0; 8]), 35f64.powi(6) * 4.0);
    /// ```
    pub fn enumeration_work(dims: usize, slot_sizes: &[f64]) -> f64 {
        let loops = match slot_sizes.len() {
            0 => 0,
            1 | 2 => 1,
            3 => 2,
            m => m - 2,
        };
        slot_sizes[..loops].iter().product::<f64>() * dims as f64
    }

    /// A builder for the order-`slots.len()` tensor; `families[d]` is the family of dimension
    /// `d` and `slots[s]` the basis of slot `s` (slot 0 is the output).
    ///
    /// # Errors
    ///
    /// * [`TensorError::OrderTooLow`] for fewer than two slots, [`TensorError::OrderTooHigh`]
    ///   for more than [`TensorBuilder::MAX_ORDER`];
    /// * [`TensorError::FamilyCount`] unless there is one family per dimension of `slots[0]`;
    /// * [`TensorError::DimensionMismatch`] if the slots' bases differ in dimension;
    /// * [`TensorError::TablesTooLarge`] if the 1-D factor tables are above the limits of
    ///   [`TensorBuilder::check_tables`] (checked before they are allocated);
    /// * [`TensorError::Quadrature`] if a one-dimensional Gauss rule fails.
    pub fn new(families: &[Family], slots: &[&'a Basis]) -> Result<Self, TensorError> {
        let order = slots.len();
        if order < 2 {
            return Err(TensorError::OrderTooLow { order });
        }
        if order > Self::MAX_ORDER {
            return Err(TensorError::OrderTooHigh {
                order,
                max: Self::MAX_ORDER,
            });
        }
        let dims = slots[0].dims();
        if families.len() != dims {
            return Err(TensorError::FamilyCount {
                families: families.len(),
                dims,
            });
        }
        for (s, b) in slots.iter().enumerate() {
            if b.dims() != dims {
                return Err(TensorError::DimensionMismatch {
                    slot: s,
                    got: b.dims(),
                    expected: dims,
                });
            }
        }
        // One table per distinct family: dimensions of the same family share it.
        let mut distinct: Vec<Family> = Vec::new();
        let table_of: Vec<usize> = families
            .iter()
            .map(|f| match distinct.iter().position(|g| g == f) {
                Some(t) => t,
                None => {
                    distinct.push(*f);
                    distinct.len() - 1
                }
            })
            .collect();
        let max_degree: Vec<usize> = slots.iter().map(|b| b.degree()).collect();
        Self::check_tables(&max_degree, distinct.len())?;
        let mut strides = vec![1usize; order];
        for s in (0..order - 1).rev() {
            strides[s] = strides[s + 1] * (max_degree[s + 1] + 1);
        }
        let table_len = strides[0] * (max_degree[0] + 1);
        let total_degree: usize = max_degree.iter().sum();
        let mut tables = Vec::with_capacity(distinct.len());
        for &family in &distinct {
            let rule = GaussRule::new(family, GaussRule::points_for_degree(total_degree))?;
            let mut table = vec![0.0; table_len];
            let values: Vec<Vec<Vec<f64>>> = rule
                .nodes
                .iter()
                .map(|&x| {
                    max_degree
                        .iter()
                        .map(|&p| family.orthonormal(x, p))
                        .collect()
                })
                .collect();
            // Entries in parallel: each is its own Gauss sum, summed in the same order.
            table.par_iter_mut().enumerate().for_each(|(flat, entry)| {
                let mut degrees = [0usize; Self::MAX_ORDER];
                let degrees = &mut degrees[..order];
                let mut rest = flat;
                for s in 0..order {
                    degrees[s] = rest / strides[s];
                    rest %= strides[s];
                }
                if !one_d_structurally_nonzero(degrees, family.is_symmetric()) {
                    return;
                }
                *entry = values
                    .iter()
                    .zip(&rule.weights)
                    .map(|(phi, w)| {
                        w * degrees
                            .iter()
                            .enumerate()
                            .map(|(s, &a)| phi[s][a])
                            .product::<f64>()
                    })
                    .sum();
            });
            tables.push(table);
        }
        Ok(Self {
            families: families.to_vec(),
            slots: slots.to_vec(),
            tables,
            table_of,
            strides,
            max_degree,
            symmetric: families.iter().map(Family::is_symmetric).collect(),
            pair_lists: None,
        }
        .with_pair_lists())
    }

    fn with_pair_lists(mut self) -> Self {
        let order = self.slots.len();
        if order < 4 {
            return self;
        }
        let block = self.strides[order - 3];
        let (pk, pl) = (self.max_degree[order - 2], self.max_degree[order - 1]);
        let lists = self
            .tables
            .iter()
            .map(|table| {
                (0..table.len() / block)
                    .map(|prefix| {
                        let base = prefix * block;
                        let mut list = PairList {
                            entries: Vec::new(),
                            min_k: usize::MAX,
                            min_l: usize::MAX,
                        };
                        for k in 0..=pk {
                            for l in 0..=pl {
                                let v = table[base + k * self.strides[order - 2] + l];
                                // Structural zeros were never computed; exact zeros are dropped too.
                                if v != 0.0 {
                                    list.entries.push((k as u16, l as u16, v));
                                    list.min_k = list.min_k.min(k);
                                    list.min_l = list.min_l.min(l);
                                }
                            }
                        }
                        list
                    })
                    .collect()
            })
            .collect();
        self.pair_lists = Some(lists);
        self
    }

    /// The family of each dimension.
    pub fn families(&self) -> &[Family] {
        &self.families
    }

    /// An estimate of the number of nonzeros, at a bounded cost.
    ///
    /// Orders 2 and 3: exact counts of up to 16 evenly spaced output rows, scaled to all rows.
    /// From order 4 on: exact counts of the last slot's completions of up to 4096 pseudo-random
    /// (fixed seed) index combinations of the other slots, scaled to all combinations; sampling
    /// stops early once 2²² entries have been visited (after at least 64 combinations), so that
    /// the estimate never takes long however large the tensor.
    pub fn estimate_nnz_f64(&self) -> f64 {
        let order = self.slots.len();
        let dims = self.slots[0].dims();
        if order <= 3 {
            let rows = self.slots[0].len();
            let sample = rows.min(16);
            let counted: u64 = (0..sample)
                .into_par_iter()
                .map_init(
                    || RowScratch::new(order, dims),
                    |scratch, s| {
                        let i = s * rows / sample;
                        let mut count = 0u64;
                        self.visit_row(i, scratch, &mut |_, _| count += 1);
                        count
                    },
                )
                .sum();
            return counted as f64 * rows as f64 / sample as f64;
        }
        const SAMPLES: usize = 4096;
        const MIN_SAMPLES: usize = 64;
        const BUDGET: u64 = 1 << 22;
        let prefix_slots = order - 1;
        let combinations: f64 = self.slots[..prefix_slots]
            .iter()
            .map(|b| b.len() as f64)
            .product();
        let mut scratch = RowScratch::new(order, dims);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut prefix = vec![0usize; prefix_slots];
        let (mut total, mut taken) = (0u64, 0usize);
        while taken < SAMPLES && (taken < MIN_SAMPLES || total < BUDGET) {
            for (s, p) in prefix.iter_mut().enumerate() {
                state = splitmix64(state);
                // Multiply-shift: uniform enough in 0..len for len < 2^32.
                *p = (((state >> 32) * self.slots[s].len() as u64) >> 32) as usize;
            }
            let mut count = 0u64;
            self.visit_prefix(&prefix, &mut scratch, &mut |_, _| count += 1);
            total += count;
            taken += 1;
        }
        total as f64 * combinations / taken as f64
    }

    /// [`TensorBuilder::estimate_nnz_f64`], rounded (saturating at `u64::MAX`).
    pub fn estimate_nnz(&self) -> u64 {
        self.estimate_nnz_f64().round() as u64
    }

    /// Estimated `(nonzeros, bytes)` of the built tensor: per nonzero 8 bytes for the value and
    /// 4 per index of slots `1..m`, plus 8 bytes per output row (saturating at `u64::MAX`).
    pub fn estimate_bytes(&self) -> (u64, u64) {
        let e = self.estimate();
        (e.nnz.round() as u64, e.bytes.round() as u64)
    }

    /// The estimate of [`TensorBuilder::estimate_nnz_f64`] with the bytes it takes (as in
    /// [`TensorBuilder::estimate_bytes`]) and the build's enumeration work.
    pub fn estimate(&self) -> TensorEstimate {
        let nnz = self.estimate_nnz_f64();
        let per = 8.0 + 4.0 * (self.slots.len() as f64 - 1.0);
        let sizes: Vec<f64> = self.slots.iter().map(|b| b.len() as f64).collect();
        TensorEstimate {
            nnz,
            bytes: nnz * per + 8.0 * self.slots[0].len() as f64,
            work: Self::enumeration_work(self.slots[0].dims(), &sizes) + nnz,
        }
    }

    /// Builds the tensor if its estimated size ([`TensorBuilder::estimate_bytes`]) is within
    /// `limit` bytes.
    ///
    /// # Errors
    ///
    /// [`TensorError::TooLarge`] if the estimate is above `limit`.
    pub fn build_with_limit(&self, limit: u64) -> Result<SparseTensor, TensorError> {
        self.build_with_limits(TensorLimits {
            bytes: limit as f64,
            work: f64::INFINITY,
        })
    }

    /// Builds the tensor if its enumeration work ([`TensorBuilder::enumeration_work`], checked
    /// first, before anything is estimated) and its estimate ([`TensorBuilder::estimate`]) are
    /// within `limits`.
    ///
    /// # Errors
    ///
    /// [`TensorError::TooSlow`] or [`TensorError::TooLarge`].
    pub fn build_with_limits(&self, limits: TensorLimits) -> Result<SparseTensor, TensorError> {
        let sizes: Vec<f64> = self.slots.iter().map(|b| b.len() as f64).collect();
        let work = Self::enumeration_work(self.slots[0].dims(), &sizes);
        if work > limits.work {
            return Err(TensorError::TooSlow {
                work,
                limit: limits.work,
            });
        }
        self.estimate().check(limits)?;
        Ok(self.build())
    }

    /// Builds the tensor (rows in parallel), whatever its size; see
    /// [`TensorBuilder::build_with_limit`].
    pub fn build(&self) -> SparseTensor {
        let order = self.slots.len();
        let dims = self.slots[0].dims();
        // Each row is enumerated into a per-thread buffer, then copied once at its exact size.
        let rows: Vec<(Vec<u32>, Vec<f64>)> = (0..self.slots[0].len())
            .into_par_iter()
            .map_init(
                || (RowScratch::new(order, dims), Vec::new(), Vec::new()),
                |(scratch, others, values), i| {
                    others.clear();
                    values.clear();
                    self.visit_row(i, scratch, &mut |idx, v| {
                        others.extend_from_slice(idx);
                        values.push(v);
                    });
                    let sized =
                        |v: &mut Vec<u32>| std::mem::replace(v, Vec::with_capacity(v.len()));
                    let sized_f =
                        |v: &mut Vec<f64>| std::mem::replace(v, Vec::with_capacity(v.len()));
                    (sized(others), sized_f(values))
                },
            )
            .collect();
        let mut row_start = Vec::with_capacity(rows.len() + 1);
        row_start.push(0);
        for r in &rows {
            row_start.push(row_start.last().copied().unwrap_or(0) + r.1.len());
        }
        let nnz = row_start.last().copied().unwrap_or(0);
        let k = order - 1;
        let mut others = vec![0u32; nnz * k];
        let mut values = vec![0.0; nnz];
        // Parallel copy into disjoint pieces of the final arrays.
        let mut other_pieces = Vec::with_capacity(rows.len());
        let mut value_pieces = Vec::with_capacity(rows.len());
        let (mut o_rest, mut v_rest) = (others.as_mut_slice(), values.as_mut_slice());
        for r in &rows {
            let (o, o_tail) = o_rest.split_at_mut(r.0.len());
            let (v, v_tail) = v_rest.split_at_mut(r.1.len());
            other_pieces.push(o);
            value_pieces.push(v);
            o_rest = o_tail;
            v_rest = v_tail;
        }
        rows.par_iter()
            .zip(other_pieces.into_par_iter().zip(value_pieces))
            .for_each(|(r, (o, v))| {
                o.copy_from_slice(&r.0);
                v.copy_from_slice(&r.1);
            });
        SparseTensor {
            order,
            slot_sizes: self.slots.iter().map(|b| b.len()).collect(),
            row_start,
            others,
            values,
        }
    }

    /// Calls `f(others, value)` for every structural nonzero of output row `i`, in order of the
    /// other slots' indices as enumerated (slot 1 ascending, then the later slots).
    fn visit_row(&self, i: usize, scratch: &mut RowScratch, f: &mut impl FnMut(&[u32], f64)) {
        let dims = scratch.dims;
        let alpha = self.slots[0].multi_index(i);
        for (d, &a) in alpha.iter().enumerate().take(dims) {
            let v = a as usize;
            scratch.sums[d] = v;
            scratch.maxs[d] = v;
            scratch.flats[d] = v * self.strides[0];
        }
        self.visit_middle(1, scratch, f);
    }

    /// Calls `f` for every nonzero whose indices of slots `0..m−1` are `prefix`: the last
    /// slot's completions only (the box walk, whatever the order).
    fn visit_prefix(
        &self,
        prefix: &[usize],
        scratch: &mut RowScratch,
        f: &mut impl FnMut(&[u32], f64),
    ) {
        let dims = scratch.dims;
        for (slot, &j) in prefix.iter().enumerate() {
            let alpha = self.slots[slot].multi_index(j);
            let here = slot * dims;
            for (d, &a) in alpha.iter().enumerate() {
                let v = a as usize;
                let (sum, max, flat) = if slot == 0 {
                    (v, v, 0)
                } else {
                    let prev = here - dims;
                    (
                        scratch.sums[prev + d] + v,
                        scratch.maxs[prev + d].max(v),
                        scratch.flats[prev + d],
                    )
                };
                scratch.sums[here + d] = sum;
                scratch.maxs[here + d] = max;
                scratch.flats[here + d] = flat + v * self.strides[slot];
            }
            if slot > 0 {
                scratch.idx[slot - 1] = j as u32;
            }
        }
        self.visit_last(scratch, f);
    }

    fn visit_middle(&self, slot: usize, scratch: &mut RowScratch, f: &mut impl FnMut(&[u32], f64)) {
        let last = self.slots.len() - 1;
        if slot == last {
            self.visit_last(scratch, f);
            return;
        }
        if slot + 1 == last && self.pair_lists.is_some() {
            self.visit_pair(scratch, f);
            return;
        }
        let dims = scratch.dims;
        let (prev, here) = ((slot - 1) * dims, slot * dims);
        let basis = self.slots[slot];
        let cap = self.max_degree[last];
        for j in 0..basis.len() {
            let alpha = basis.multi_index(j);
            let mut bound = 0usize;
            for (d, &a) in alpha.iter().enumerate().take(dims) {
                let v = a as usize;
                let sum = scratch.sums[prev + d] + v;
                let max = scratch.maxs[prev + d].max(v);
                scratch.sums[here + d] = sum;
                scratch.maxs[here + d] = max;
                scratch.flats[here + d] = scratch.flats[prev + d] + v * self.strides[slot];
                bound += (2 * max).saturating_sub(sum);
            }
            // Only the last slot is left to close the triangle: its degree is at least `bound`.
            if slot + 1 == last && bound > cap {
                continue;
            }
            scratch.idx[slot - 1] = j as u32;
            self.visit_middle(slot + 1, scratch, f);
        }
    }

    fn visit_last(&self, scratch: &mut RowScratch, f: &mut impl FnMut(&[u32], f64)) {
        let last = self.slots.len() - 1;
        let dims = scratch.dims;
        let level = (last - 1) * dims;
        let cap = self.max_degree[last];
        let mut min_total = 0;
        for d in 0..dims {
            let sum = scratch.sums[level + d];
            let max = scratch.maxs[level + d];
            let mut lo = (2 * max).saturating_sub(sum);
            let hi = sum.min(cap);
            scratch.step[d] = 1;
            if self.symmetric[d] {
                scratch.step[d] = 2;
                if (lo + sum) % 2 == 1 {
                    lo += 1;
                }
            }
            if lo > hi {
                return;
            }
            scratch.lo[d] = lo;
            scratch.hi[d] = hi;
            min_total += lo;
        }
        if min_total > cap {
            return;
        }
        // Dimensions are walked from the last to the first: rest_min[d] bounds dims 0..d.
        scratch.rest_min[0] = 0;
        for d in 0..dims {
            scratch.rest_min[d + 1] = scratch.rest_min[d] + scratch.lo[d];
        }
        let RowScratch {
            flats,
            lo,
            hi,
            step,
            rest_min,
            k,
            idx,
            ..
        } = scratch;
        let mut walk = BoxWalk {
            tables: &self.tables,
            table_of: &self.table_of,
            stride_last: self.strides[last],
            base: &flats[level..level + dims],
            lo,
            hi,
            step,
            rest_min,
            cap,
            basis: self.slots[last],
            ranking: self.slots[last].ranking(),
            k,
        };
        walk.visit(dims, 0, 1.0, 0, &mut |position, value| {
            idx[last - 1] = position as u32;
            f(idx, value);
        });
    }
}

impl TensorBuilder<'_> {
    /// Enumerates the last two slots together from the per-dimension pair lists.
    fn visit_pair(&self, scratch: &mut RowScratch, f: &mut impl FnMut(&[u32], f64)) {
        let lists = self
            .pair_lists
            .as_ref()
            .expect("pair lists exist for order >= 4");
        let order = self.slots.len();
        let dims = scratch.dims;
        let level = (order - 3) * dims;
        let block = self.strides[order - 3];
        let (cap_k, cap_l) = (self.max_degree[order - 2], self.max_degree[order - 1]);
        scratch.rest_min[0] = 0;
        scratch.rest_min_l[0] = 0;
        for d in 0..dims {
            let per_prefix = &lists[self.table_of[d]];
            let prefix = scratch.flats[level + d] / block;
            let list = &per_prefix[prefix];
            if list.entries.is_empty() {
                return;
            }
            scratch.prefix[d] = prefix;
            scratch.rest_min[d + 1] = scratch.rest_min[d] + list.min_k;
            scratch.rest_min_l[d + 1] = scratch.rest_min_l[d] + list.min_l;
        }
        if scratch.rest_min[dims] > cap_k || scratch.rest_min_l[dims] > cap_l {
            return;
        }
        let RowScratch {
            prefix,
            rest_min,
            rest_min_l,
            k,
            l,
            idx,
            ..
        } = scratch;
        let mut walk = PairWalk {
            lists,
            table_of: &self.table_of,
            prefix,
            rest_min_k: rest_min,
            rest_min_l,
            cap_k,
            cap_l,
            basis_k: self.slots[order - 2],
            basis_l: self.slots[order - 1],
            ranking_k: self.slots[order - 2].ranking(),
            ranking_l: self.slots[order - 1].ranking(),
            k,
            l,
        };
        walk.visit(dims, (0, 0), 1.0, (0, 0), &mut |rk, rl, value| {
            idx[order - 3] = rk as u32;
            idx[order - 2] = rl as u32;
            f(idx, value);
        });
    }
}

/// Depth-first walk over the per-dimension pair lists of the last two slots, from the last
/// dimension to the first, with both ranks accumulated on the way.
struct PairWalk<'t> {
    lists: &'t [Vec<PairList>],
    table_of: &'t [usize],
    prefix: &'t [usize],
    rest_min_k: &'t [usize],
    rest_min_l: &'t [usize],
    cap_k: usize,
    cap_l: usize,
    basis_k: &'t Basis,
    basis_l: &'t Basis,
    ranking_k: Option<(&'t [Vec<usize>], &'t [usize])>,
    ranking_l: Option<(&'t [Vec<usize>], &'t [usize])>,
    k: &'t mut [u16],
    l: &'t mut [u16],
}

fn rank_share(
    ranking: Option<(&[Vec<usize>], &[usize])>,
    d: usize,
    dims: usize,
    suffix: usize,
) -> usize {
    match ranking {
        Some((compositions, _)) if d + 1 < dims && suffix > 0 => {
            compositions[suffix - 1][dims - d - 1]
        }
        _ => 0,
    }
}

fn finish_rank(
    ranking: Option<(&[Vec<usize>], &[usize])>,
    basis: &Basis,
    alpha: &[u16],
    suffix: usize,
    rank: usize,
) -> Option<usize> {
    match ranking {
        Some((_, degree_start)) => Some(degree_start[suffix] + rank),
        None => basis.index_of(alpha),
    }
}

impl PairWalk<'_> {
    fn visit(
        &mut self,
        d: usize,
        suffix: (usize, usize),
        partial: f64,
        rank: (usize, usize),
        emit: &mut impl FnMut(usize, usize, f64),
    ) {
        let dims = self.k.len();
        if d == 0 {
            let rk = finish_rank(self.ranking_k, self.basis_k, self.k, suffix.0, rank.0);
            let rl = finish_rank(self.ranking_l, self.basis_l, self.l, suffix.1, rank.1);
            if let (Some(rk), Some(rl)) = (rk, rl) {
                emit(rk, rl, partial);
            }
            return;
        }
        let d = d - 1;
        let rank = (
            rank.0 + rank_share(self.ranking_k, d, dims, suffix.0),
            rank.1 + rank_share(self.ranking_l, d, dims, suffix.1),
        );
        let (room_k, room_l) = (
            self.cap_k - suffix.0 - self.rest_min_k[d],
            self.cap_l - suffix.1 - self.rest_min_l[d],
        );
        let lists = self.lists;
        for &(kd, ld, v) in &lists[self.table_of[d]][self.prefix[d]].entries {
            let (kd_u, ld_u) = (kd as usize, ld as usize);
            if kd_u > room_k {
                break; // entries are sorted by k
            }
            if ld_u > room_l {
                continue;
            }
            self.k[d] = kd;
            self.l[d] = ld;
            self.visit(
                d,
                (suffix.0 + kd_u, suffix.1 + ld_u),
                partial * v,
                rank,
                emit,
            );
        }
    }
}

/// Reusable buffers for enumerating one output row (no allocation per entry).
struct RowScratch {
    dims: usize,
    /// Per slot level and dimension: running sum, max and flat 1-D table offset of the degrees.
    sums: Vec<usize>,
    maxs: Vec<usize>,
    flats: Vec<usize>,
    idx: Vec<u32>,
    lo: Vec<usize>,
    hi: Vec<usize>,
    step: Vec<usize>,
    rest_min: Vec<usize>,
    rest_min_l: Vec<usize>,
    prefix: Vec<usize>,
    k: Vec<u16>,
    l: Vec<u16>,
}

impl RowScratch {
    fn new(order: usize, dims: usize) -> Self {
        Self {
            dims,
            sums: vec![0; order * dims],
            maxs: vec![0; order * dims],
            flats: vec![0; order * dims],
            idx: vec![0; order - 1],
            lo: vec![0; dims],
            hi: vec![0; dims],
            step: vec![1; dims],
            rest_min: vec![0; dims + 1],
            rest_min_l: vec![0; dims + 1],
            prefix: vec![0; dims],
            k: vec![0; dims],
            l: vec![0; dims],
        }
    }
}

/// Depth-first walk over the last slot's box of admissible degrees, dimension by dimension.
struct BoxWalk<'t> {
    tables: &'t [Vec<f64>],
    table_of: &'t [usize],
    stride_last: usize,
    base: &'t [usize],
    lo: &'t [usize],
    hi: &'t [usize],
    step: &'t [usize],
    rest_min: &'t [usize],
    cap: usize,
    basis: &'t Basis,
    /// Total-degree ranking tables: the index is accumulated while walking.
    ranking: Option<(&'t [Vec<usize>], &'t [usize])>,
    k: &'t mut [u16],
}

impl BoxWalk<'_> {
    /// Chooses `k[d-1]`, then the lower dimensions; `suffix` is the degree of dims `d..`.
    fn visit(
        &mut self,
        d: usize,
        suffix: usize,
        partial: f64,
        rank: usize,
        emit: &mut impl FnMut(usize, f64),
    ) {
        let dims = self.k.len();
        if d == 0 {
            match self.ranking {
                Some((_, degree_start)) => emit(degree_start[suffix] + rank, partial),
                None => {
                    if let Some(position) = self.basis.index_of(self.k) {
                        emit(position, partial);
                    }
                }
            }
            return;
        }
        let d = d - 1;
        // This dimension's share of the rank depends only on the degree of the later ones.
        let rank = match self.ranking {
            Some((compositions, _)) if d + 1 < dims && suffix > 0 => {
                rank + compositions[suffix - 1][dims - d - 1]
            }
            _ => rank,
        };
        let mut kd = self.lo[d];
        while kd <= self.hi[d] && suffix + kd + self.rest_min[d] <= self.cap {
            let v = self.tables[self.table_of[d]][self.base[d] + kd * self.stride_last];
            // Exact-zero test for families whose structure rules are not sharp.
            if v != 0.0 {
                self.k[d] = kd as u16;
                self.visit(d, suffix + kd, partial * v, rank, emit);
            }
            kd += self.step[d];
        }
    }
}

/// One step of SplitMix64 (Steele, Lea & Flood 2014): a fixed, portable pseudo-random sequence.
fn splitmix64(state: u64) -> u64 {
    let mut z = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The 1-D structural rule: 2 · max ≤ Σ and, for symmetric families, Σ even.
fn one_d_structurally_nonzero(degrees: &[usize], symmetric: bool) -> bool {
    let sum: usize = degrees.iter().sum();
    let max = degrees.iter().copied().max().unwrap_or(0);
    2 * max <= sum && (!symmetric || sum.is_multiple_of(2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::TensorRule;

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
