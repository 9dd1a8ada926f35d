//! The builder: validation, the one-dimensional factor tables, the pair lists of orders ≥ 4,
//! size and work estimates, and the limit checks.

use super::walk::RowScratch;
use super::{SparseTensor, TensorError, TensorEstimate, TensorLimits};
use crate::basis::{Basis, Count};
use crate::family::Family;
use crate::quadrature::GaussRule;
use rayon::prelude::*;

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
    pub(super) families: Vec<Family>,
    pub(super) slots: Vec<&'a Basis>,
    /// Per distinct family: the 1-D table of `⟨∏ₛ φ_{aₛ}⟩`, indexed by `strides`.
    pub(super) tables: Vec<Vec<f64>>,
    /// For each dimension, its family's table in `tables`.
    pub(super) table_of: Vec<usize>,
    pub(super) strides: Vec<usize>,
    pub(super) max_degree: Vec<usize>,
    pub(super) symmetric: Vec<bool>,
    /// Order >= 4: per table and prefix (degrees of slots `0..order-2`), the nonzero
    /// `(k, l, value)` of the last two slots, so those are enumerated directly.
    pub(super) pair_lists: Option<Vec<Vec<PairList>>>,
    /// For a total-degree last slot: `run_shares[s·(n+1) + x]` is the rank share of the
    /// dimensions `0..x` at degree 0 when the later dimensions hold degree `s`,
    /// `Σ_{d<x} C(s−1+n−d−1, n−d−1)` (zero for s = 0), so that a walk can skip them.
    pub(super) run_shares: Option<Vec<usize>>,
    /// Order 3 over total-degree slots 1 and 2 with `⟨φ₀ φ₀ φ₀⟩` exactly 1.0 in every family:
    /// rows are walked over their nonzero dimensions only (`visit_row3`).
    pub(super) sparse_rows: bool,
}

/// Nonzero 1-D factors for the last two slots given the others' degrees.
#[derive(Debug, Clone, Default)]
pub(super) struct PairList {
    /// The nonzero pairs, sorted by k, then l.
    pub(super) entries: Vec<(u16, u16, f64)>,
    /// Entries with `k` are `k_start[k]..k_start[k + 1]` (`pk + 2` starts).
    pub(super) k_start: Vec<u32>,
    /// `within[a (pl + 1) + b]`: the entries with `k <= a` and `l <= b`.
    pub(super) within: Vec<u32>,
    /// The largest degrees `pk`, `pl` of the two slots.
    pub(super) top: (usize, usize),
    pub(super) min_k: usize,
    pub(super) min_l: usize,
}

impl PairList {
    /// The entries with `k <= room_k` and `l <= room_l`.
    #[inline(always)]
    pub(super) fn count_within(&self, room_k: usize, room_l: usize) -> usize {
        let (pk, pl) = self.top;
        self.within[room_k.min(pk) * (pl + 1) + room_l.min(pl)] as usize
    }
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

    /// [`TensorError::OrderTooLow`] below 2 slots, [`TensorError::OrderTooHigh`] above
    /// [`TensorBuilder::MAX_ORDER`].
    fn check_order(order: usize) -> Result<(), TensorError> {
        if order < 2 {
            return Err(TensorError::OrderTooLow { order });
        }
        if order > Self::MAX_ORDER {
            return Err(TensorError::OrderTooHigh {
                order,
                max: Self::MAX_ORDER,
            });
        }
        Ok(())
    }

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
        Self::check_order(order)?;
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
        Self::check_order(order)?;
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
        let sparse_rows = order == 3
            && slots[1].ranking().is_some()
            && slots[2].ranking().is_some()
            && tables.iter().all(|t| t[0] == 1.0);
        Ok(Self {
            families: families.to_vec(),
            slots: slots.to_vec(),
            tables,
            table_of,
            strides,
            max_degree,
            symmetric: families.iter().map(Family::is_symmetric).collect(),
            pair_lists: None,
            run_shares: run_shares(slots[order - 1]),
            sparse_rows,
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
                            k_start: Vec::with_capacity(pk + 2),
                            within: vec![0; (pk + 1) * (pl + 1)],
                            top: (pk, pl),
                            min_k: usize::MAX,
                            min_l: usize::MAX,
                        };
                        for k in 0..=pk {
                            list.k_start.push(list.entries.len() as u32);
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
                        list.k_start.push(list.entries.len() as u32);
                        for &(k, l, _) in &list.entries {
                            for a in k as usize..=pk {
                                for b in l as usize..=pl {
                                    list.within[a * (pl + 1) + b] += 1;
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
                        self.visit_row(i, scratch, &mut |_: &[u32], _: f64| count += 1);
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
            self.visit_prefix(&prefix, &mut scratch, &mut |_: &[u32], _: f64| count += 1);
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
    /// 4 per index of slots `1..m`, plus 12 bytes per output row (its start and block; saturating at
    /// `u64::MAX`).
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
            bytes: nnz * per + 12.0 * self.slots[0].len() as f64,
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
}

/// [`TensorBuilder::run_shares`] of `basis`, `None` unless it has ranking tables.
fn run_shares(basis: &Basis) -> Option<Vec<usize>> {
    let (compositions, _) = basis.ranking()?;
    let dims = basis.dims();
    let runs = dims + 1;
    let mut shares = vec![0; (basis.degree() + 1) * runs];
    for s in 1..=basis.degree() {
        for x in 0..dims {
            // Dimension x's share, as in the index of a multi-index: none for the last one.
            let share = if x + 1 < dims {
                compositions[s - 1][dims - x - 1]
            } else {
                0
            };
            shares[s * runs + x + 1] = shares[s * runs + x] + share;
        }
    }
    Some(shares)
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
