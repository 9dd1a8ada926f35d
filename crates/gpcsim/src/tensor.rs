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

use crate::basis::Basis;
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
    /// [`TensorBuilder::build_with_limit`]: the estimated size is above the limit.
    #[error(
        "tensor would take about {bytes} bytes ({nnz} nonzeros estimated), above the limit of {limit} bytes"
    )]
    TooLarge {
        /// Estimated number of nonzeros.
        nnz: u64,
        /// Estimated size in bytes.
        bytes: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// The one-dimensional Gauss rule could not be built.
    #[error(transparent)]
    Quadrature(#[from] crate::quadrature::QuadratureError),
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
    /// Per dimension: the 1-D table of `⟨∏ₛ φ_{aₛ}⟩`, indexed by `strides`.
    tables: Vec<Vec<f64>>,
    strides: Vec<usize>,
    max_degree: Vec<usize>,
    symmetric: Vec<bool>,
    /// Order >= 4: per dimension and prefix (degrees of slots `0..order-2`), the nonzero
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

    /// A builder for the order-`slots.len()` tensor; `families[d]` is the family of dimension
    /// `d` and `slots[s]` the basis of slot `s` (slot 0 is the output).
    ///
    /// # Errors
    ///
    /// * [`TensorError::OrderTooLow`] for fewer than two slots;
    /// * [`TensorError::FamilyCount`] unless there is one family per dimension of `slots[0]`;
    /// * [`TensorError::DimensionMismatch`] if the slots' bases differ in dimension;
    /// * [`TensorError::Quadrature`] if a one-dimensional Gauss rule fails.
    pub fn new(families: &[Family], slots: &[&'a Basis]) -> Result<Self, TensorError> {
        let order = slots.len();
        if order < 2 {
            return Err(TensorError::OrderTooLow { order });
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
        let max_degree: Vec<usize> = slots.iter().map(|b| b.degree()).collect();
        let mut strides = vec![1usize; order];
        for s in (0..order - 1).rev() {
            strides[s] = strides[s + 1] * (max_degree[s + 1] + 1);
        }
        let table_len = strides[0] * (max_degree[0] + 1);
        let total_degree: usize = max_degree.iter().sum();
        let mut tables = Vec::with_capacity(dims);
        for &family in families {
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
            let mut degrees = vec![0usize; order];
            for (flat, entry) in table.iter_mut().enumerate() {
                let mut rest = flat;
                for s in 0..order {
                    degrees[s] = rest / strides[s];
                    rest %= strides[s];
                }
                if !one_d_structurally_nonzero(&degrees, family.is_symmetric()) {
                    continue;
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
            }
            tables.push(table);
        }
        Ok(Self {
            families: families.to_vec(),
            slots: slots.to_vec(),
            tables,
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

    /// An estimate of the number of nonzeros: exact counts of up to 16 evenly spaced output
    /// rows, scaled to all rows.
    pub fn estimate_nnz(&self) -> u64 {
        let rows = self.slots[0].len();
        let sample = rows.min(16);
        let counted: u64 = (0..sample)
            .into_par_iter()
            .map_init(
                || RowScratch::new(self.slots.len(), self.slots[0].dims()),
                |scratch, s| {
                    let i = s * rows / sample;
                    let mut count = 0u64;
                    self.visit_row(i, scratch, &mut |_, _| count += 1);
                    count
                },
            )
            .sum();
        (counted as f64 * rows as f64 / sample as f64).round() as u64
    }

    /// Estimated `(nonzeros, bytes)` of the built tensor: per nonzero 8 bytes for the value and
    /// 4 per index of slots `1..m`, plus 8 bytes per output row.
    pub fn estimate_bytes(&self) -> (u64, u64) {
        let nnz = self.estimate_nnz();
        let per = 8 + 4 * (self.slots.len() as u64 - 1);
        (nnz, nnz * per + 8 * self.slots[0].len() as u64)
    }

    /// Builds the tensor if its estimated size ([`TensorBuilder::estimate_bytes`]) is within
    /// `limit` bytes.
    ///
    /// # Errors
    ///
    /// [`TensorError::TooLarge`] if the estimate is above `limit`.
    pub fn build_with_limit(&self, limit: u64) -> Result<SparseTensor, TensorError> {
        let (nnz, bytes) = self.estimate_bytes();
        if bytes > limit {
            return Err(TensorError::TooLarge { nnz, bytes, limit });
        }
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
        for (d, per_prefix) in lists.iter().enumerate().take(dims) {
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
        for &(kd, ld, v) in &lists[d][self.prefix[d]].entries {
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
            let v = self.tables[d][self.base[d] + kd * self.stride_last];
            // Exact-zero test for families whose structure rules are not sharp.
            if v != 0.0 {
                self.k[d] = kd as u16;
                self.visit(d, suffix + kd, partial * v, rank, emit);
            }
            kd += self.step[d];
        }
    }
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
