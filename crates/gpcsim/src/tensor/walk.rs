//! The enumeration of a row's structural nonzeros, shared by the build and the estimates.
//!
//! Slots 1..m−2 are looped over in index order (for order 3 over a total-degree basis only the
//! terms within reach of the row, see [`near_terms`]); the last slot (orders 2 and 3) is a
//! depth-first walk over its box of admissible degrees, the last two (order ≥ 4) a walk over
//! per-dimension pair lists. Both walks go from the last dimension to the first, multiply the
//! 1-D factors in that order starting from 1.0, and accumulate the ranks of total-degree bases
//! on the way, so that the deepest level emits entries without a lookup.

use super::TensorBuilder;
use super::builder::PairList;
use crate::basis::Basis;

impl TensorBuilder<'_> {
    /// Calls `f(others, value)` for every structural nonzero of output row `i`, in order of the
    /// other slots' indices as enumerated (slot 1 ascending, then the later slots).
    pub(super) fn visit_row(&self, i: usize, scratch: &mut RowScratch, f: &mut impl Sink) {
        if self.sparse_rows {
            self.visit_row3(i, 0, scratch, f);
            return;
        }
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

    /// Order 4 (pair lists): the entries of row `i` whose slot-1 index is `j`, as
    /// [`TensorBuilder::visit_row`] calls them.
    pub(super) fn visit_segment4(
        &self,
        i: usize,
        j: usize,
        scratch: &mut RowScratch,
        f: &mut impl Sink,
    ) {
        self.load_prefix(&[i, j], scratch);
        self.visit_pair(scratch, f);
    }

    /// [`TensorBuilder::visit_row`] of order 3 over total-degree slots 1 and 2 when
    /// `⟨φ₀ φ₀ φ₀⟩` is exactly 1.0 in every family ([`TensorBuilder::sparse_rows`]): for each
    /// slot-1 term j within reach ([`near_terms`]), the last slot is walked over the dimensions
    /// where row i's or term j's degree is nonzero only. Elsewhere its degree is forced to 0
    /// with the factor 1.0, so the entries, their order and their values are those of the
    /// dense walk; a row costs its nonzero dimensions, not all n, per term j.
    ///
    /// Only the slot-1 terms `j ≥ min_j` are walked; [`Sink::segment`] is told of each before
    /// its entries.
    pub(super) fn visit_row3(
        &self,
        i: usize,
        min_j: u32,
        scratch: &mut RowScratch,
        f: &mut impl Sink,
    ) {
        let dims = scratch.dims;
        let (Some((compositions, degree_start)), Some(run_shares)) =
            (self.slots[2].ranking(), self.run_shares.as_deref())
        else {
            return; // `sparse_rows` is only set with both
        };
        for (d, &a) in self.slots[0].multi_index(i).iter().enumerate() {
            scratch.sums[d] = a as usize;
        }
        let basis = self.slots[1];
        let cap = self.max_degree[2];
        // Terms j ≥ min_j have at least its degree (the basis is graded).
        let min_degree = basis
            .multi_index(min_j as usize)
            .iter()
            .map(|&d| d as usize)
            .sum();
        let near = scratch.near_in_order(basis, cap, min_degree);
        let (s0, s1) = (self.strides[0], self.strides[1]);
        let mut row_mask = 0u64;
        for d in 0..dims.min(64) {
            if scratch.sums[d] > 0 {
                row_mask |= 1 << d;
            }
        }
        let first = near.partition_point(|&(j, _)| j < min_j);
        for &(j, mask) in &near[first..] {
            f.segment(j);
            let beta = basis.multi_index(j as usize);
            scratch.active.clear();
            let push = |d: usize, active: &mut Vec<ActiveDim>| {
                let (a, b) = (scratch.sums[d], beta[d] as usize);
                if a + b == 0 {
                    return;
                }
                // |a − b| has the parity of a + b, so the parity rule moves no bound, and it
                // is at most the reach `cap`.
                active.push(ActiveDim {
                    d,
                    lo: a.abs_diff(b),
                    hi: (a + b).min(cap),
                    step: if self.symmetric[d] { 2 } else { 1 },
                    base: a * s0 + b * s1,
                    rest: 0,
                });
            };
            if dims <= 64 {
                // The nonzero dimensions of the row and the term, highest first.
                let mut support = row_mask | mask;
                while support != 0 {
                    let d = 63 - support.leading_zeros() as usize;
                    support &= !(1 << d);
                    push(d, &mut scratch.active);
                }
            } else {
                for d in (0..dims).rev() {
                    push(d, &mut scratch.active);
                }
            }
            let mut rest = 0;
            for a in scratch.active.iter_mut().rev() {
                a.rest = rest;
                rest += a.lo;
            }
            if rest > cap {
                continue; // not reached: `near_terms` keeps Σ|a − b| ≤ cap
            }
            let RowScratch { idx, active, .. } = scratch;
            idx[0] = j;
            let walk = ActiveWalk {
                tables: &self.tables,
                table_of: &self.table_of,
                stride_last: self.strides[2],
                dims,
                cap,
                compositions,
                degree_start,
                run_shares,
                active,
            };
            walk.run(&mut |position, value| {
                idx[1] = position as u32;
                f.entry(idx, value);
            });
        }
        scratch.near = near;
    }

    /// Calls `f` for every nonzero whose indices of slots `0..m−1` are `prefix`: the last
    /// slot's completions only (the box walk, whatever the order).
    pub(super) fn visit_prefix(
        &self,
        prefix: &[usize],
        scratch: &mut RowScratch,
        f: &mut impl Sink,
    ) {
        self.load_prefix(prefix, scratch);
        self.visit_last(scratch, f);
    }

    /// Sets the scratch levels of slots `0..prefix.len()` (running sums, maxima, flat table
    /// offsets, indices) to the terms `prefix`, as the walks from row to last slot do.
    fn load_prefix(&self, prefix: &[usize], scratch: &mut RowScratch) {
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
    }

    fn visit_middle(&self, slot: usize, scratch: &mut RowScratch, f: &mut impl Sink) {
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
        if slot == 1 && slot + 1 == last && basis.ranking().is_some() {
            // Order 3 over a total-degree basis: the terms j whose triangle the last slot can
            // close (Σ_d |a_d − b_d| ≤ cap) are exactly those the loop below keeps; find them
            // directly instead of testing all of them.
            let near = scratch.near_in_order(basis, cap, 0);
            for &(j, _) in &near {
                let alpha = basis.multi_index(j as usize);
                for (d, &a) in alpha.iter().enumerate().take(dims) {
                    let v = a as usize;
                    scratch.sums[here + d] = scratch.sums[prev + d] + v;
                    scratch.maxs[here + d] = scratch.maxs[prev + d].max(v);
                    scratch.flats[here + d] = scratch.flats[prev + d] + v * self.strides[slot];
                }
                scratch.idx[0] = j;
                self.visit_last(scratch, f);
            }
            scratch.near = near;
            return;
        }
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

    fn visit_last(&self, scratch: &mut RowScratch, f: &mut impl Sink) {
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
        if let (Some((compositions, degree_start)), Some(run_shares)) =
            (self.slots[last].ranking(), self.run_shares.as_deref())
        {
            // Only the dimensions with a choice or a factor other than exactly 1.0 are walked:
            // a dimension whose degree is forced to 0 with the factor 1.0 changes neither the
            // value (x · 1.0 = x exactly) nor the order of the entries, only the rank, which
            // `run_shares` adds.
            scratch.active.clear();
            for d in (0..dims).rev() {
                let base = scratch.flats[level + d];
                if scratch.hi[d] == 0 && self.tables[self.table_of[d]][base] == 1.0 {
                    continue;
                }
                scratch.active.push(ActiveDim {
                    d,
                    lo: scratch.lo[d],
                    hi: scratch.hi[d],
                    step: scratch.step[d],
                    base,
                    rest: scratch.rest_min[d],
                });
            }
            let RowScratch { idx, active, .. } = scratch;
            let walk = ActiveWalk {
                tables: &self.tables,
                table_of: &self.table_of,
                stride_last: self.strides[last],
                dims,
                cap,
                compositions,
                degree_start,
                run_shares,
                active,
            };
            walk.run(&mut |position, value| {
                idx[last - 1] = position as u32;
                f.entry(idx, value);
            });
            return;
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
            f.entry(idx, value);
        });
    }

    /// Enumerates the last two slots together from the per-dimension pair lists.
    fn visit_pair(&self, scratch: &mut RowScratch, f: &mut impl Sink) {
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
        // The memo slot of the pair (dimension 1's list, dimension 0's list) among all lists.
        let lists_total: usize = lists.iter().map(Vec::len).sum();
        let list_id = |d: usize| {
            let t = self.table_of[d];
            lists[..t].iter().map(Vec::len).sum::<usize>() + scratch.prefix[d]
        };
        let count_slot = if dims >= 2 {
            list_id(1) * lists_total + list_id(0)
        } else {
            0
        };
        if scratch.counts.len() < lists_total * lists_total {
            scratch.counts.resize(lists_total * lists_total, None);
        }
        let RowScratch {
            prefix,
            rest_min,
            rest_min_l,
            k,
            l,
            idx,
            counts,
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
            counts,
            count_slot,
        };
        if order == 4 {
            // The entry's indices in a local array, not written into `idx` and read back (a
            // wide read of just-written narrow stores cannot be forwarded and stalls).
            let mut emit = Order4 { j: idx[0], sink: f };
            walk.visit(dims, (0, 0), 1.0, (0, 0), &mut emit);
            return;
        }
        walk.visit(dims, (0, 0), 1.0, (0, 0), &mut |rk, rl, value| {
            idx[order - 3] = rk as u32;
            idx[order - 2] = rl as u32;
            f.entry(idx, value);
        });
    }
}

/// Where a row's entries go: `entry(others, value)` one at a time, or, for a sink that only
/// counts them, `count(n)` for entries the walk does not enumerate.
pub(super) trait Sink {
    /// Whether the sink only counts entries (then [`Sink::count`] may replace their calls).
    const COUNT_ONLY: bool = false;
    /// One entry: the indices of slots `1..m` and the value.
    fn entry(&mut self, others: &[u32], value: f64);
    /// `n` entries not enumerated one by one (only called where [`Sink::COUNT_ONLY`]).
    #[inline(always)]
    fn count(&mut self, n: usize) {
        debug_assert_eq!(n, 0, "entries skipped by a sink that stores them");
    }
    /// The entries that follow (up to the next call) have slot-1 index `j` (order 3 over
    /// total-degree slots only; see [`TensorBuilder::visit_row3`]).
    #[inline(always)]
    fn segment(&mut self, _j: u32) {}
}

impl<F: FnMut(&[u32], f64)> Sink for F {
    #[inline(always)]
    fn entry(&mut self, others: &[u32], value: f64) {
        self(others, value)
    }
}

/// What a [`PairWalk`] emits: pairs of ranks (k, l) with their value, or (counting) how many.
trait PairEmit {
    /// As [`Sink::COUNT_ONLY`].
    const COUNT_ONLY: bool = false;
    fn pair(&mut self, rk: usize, rl: usize, value: f64);
    #[inline(always)]
    fn count(&mut self, _n: usize) {}
}

impl<F: FnMut(usize, usize, f64)> PairEmit for F {
    #[inline(always)]
    fn pair(&mut self, rk: usize, rl: usize, value: f64) {
        self(rk, rl, value)
    }
}

/// The entries `(j, k, l)` of a fourth-order row for slot-1 term `j`.
struct Order4<'s, S> {
    j: u32,
    sink: &'s mut S,
}

impl<S: Sink> PairEmit for Order4<'_, S> {
    const COUNT_ONLY: bool = S::COUNT_ONLY;
    #[inline(always)]
    fn count(&mut self, n: usize) {
        self.sink.count(n);
    }
    #[inline(always)]
    fn pair(&mut self, rk: usize, rl: usize, value: f64) {
        self.sink.entry(&[self.j, rk as u32, rl as u32], value);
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
    /// Counting walks: the memo of [`PairWalk::level1_count`], and this walk's index into it.
    counts: &'t mut Vec<Option<Box<[u32]>>>,
    count_slot: usize,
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

/// The pairs `(k, l, value)` of a pair list (sorted by k) with `k <= room_k` and `l <= room_l`.
#[inline(always)]
fn pairs_within(
    entries: &[(u16, u16, f64)],
    (room_k, room_l): (usize, usize),
) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
    entries
        .iter()
        .map(|&(k, l, v)| (k as usize, l as usize, v))
        .take_while(move |&(k, _, _)| k <= room_k)
        .filter(move |&(_, l, _)| l <= room_l)
}

/// The rank share of dimension 0 of a total-degree basis ([`rank_share`] with `d = 0`).
#[inline(always)]
fn share_ranked(compositions: &[Vec<usize>], dims: usize, suffix: usize) -> usize {
    if dims > 1 && suffix > 0 {
        compositions[suffix - 1][dims - 1]
    } else {
        0
    }
}

/// The deepest level of a [`PairWalk`] over total-degree bases: dimension 0's pairs within the
/// rooms left, by groups of equal k (so that a pair past the room of l ends its group).
struct Leaf<'t> {
    start_k: &'t [usize],
    start_l: &'t [usize],
    room: (usize, usize),
}

impl Leaf<'_> {
    #[inline(always)]
    fn emit<E: PairEmit>(
        &self,
        list: &PairList,
        suffix: (usize, usize),
        partial: f64,
        rank: (usize, usize),
        emit: &mut E,
    ) {
        let (room_k, room_l) = self.room;
        if E::COUNT_ONLY {
            emit.count(list.count_within(room_k, room_l));
            return;
        }
        let groups = &list.k_start;
        let top = room_k.min(groups.len() - 2);
        for kd in list.min_k..=top {
            let rk = self.start_k[suffix.0 + kd] + rank.0;
            let group = &list.entries[groups[kd] as usize..groups[kd + 1] as usize];
            // A group is sorted by l: its pairs within the room of l come first.
            let n = group
                .iter()
                .take_while(|&&(_, ld, _)| ld as usize <= room_l)
                .count();
            for &(_, ld, v) in &group[..n] {
                emit.pair(
                    rk,
                    self.start_l[suffix.1 + ld as usize] + rank.1,
                    partial * v,
                );
            }
        }
    }
}

/// The ranking tables of the last two slots (both total-degree).
struct Ranked<'t> {
    compositions: (&'t [Vec<usize>], &'t [Vec<usize>]),
    start: (&'t [usize], &'t [usize]),
}

impl PairWalk<'_> {
    /// Dimension 1's pairs of `list` within `room`, each with the deepest level, in one loop.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn level1<E: PairEmit>(
        &mut self,
        ranked: &Ranked<'_>,
        list: &PairList,
        suffix: (usize, usize),
        partial: f64,
        rank: (usize, usize),
        (room_k, room_l): (usize, usize),
        emit: &mut E,
    ) {
        if E::COUNT_ONLY {
            let n = self.level1_count(list, (self.cap_k - suffix.0, self.cap_l - suffix.1));
            emit.count(n);
            return;
        }
        let dims = self.k.len();
        let deepest = &self.lists[self.table_of[0]][self.prefix[0]];
        for (kd, ld, v) in pairs_within(&list.entries, (room_k, room_l)) {
            let suffix = (suffix.0 + kd, suffix.1 + ld);
            let rank = (
                rank.0 + share_ranked(ranked.compositions.0, dims, suffix.0),
                rank.1 + share_ranked(ranked.compositions.1, dims, suffix.1),
            );
            let leaf = Leaf {
                start_k: ranked.start.0,
                start_l: ranked.start.1,
                room: (self.cap_k - suffix.0, self.cap_l - suffix.1),
            };
            leaf.emit(deepest, suffix, partial * v, rank, emit);
        }
    }

    /// The entries of dimensions 1 and 0 with `k₁ + k₀ <= a` and `l₁ + l₀ <= b`, from a memo of
    /// the pair of lists (for every `a <= cap_k`, `b <= cap_l`, computed on first use):
    ///
    /// ```text
    /// N(a, b) = Σ_{(k₁, l₁) ∈ list₁, k₁ <= a, l₁ <= b} within₀(a − k₁, b − l₁)
    /// ```
    ///
    /// which is what [`PairWalk::level1`] counts: the pairs it skips for the room of
    /// dimension 0's least degrees have `within₀ = 0`.
    #[inline(always)]
    fn level1_count(&mut self, list: &PairList, (a, b): (usize, usize)) -> usize {
        let (cap_k, cap_l) = (self.cap_k, self.cap_l);
        let deepest = &self.lists[self.table_of[0]][self.prefix[0]];
        let table = self.counts[self.count_slot].get_or_insert_with(|| {
            let mut table = vec![0u32; (cap_k + 1) * (cap_l + 1)];
            for (x, row) in table.chunks_exact_mut(cap_l + 1).enumerate() {
                for (y, n) in row.iter_mut().enumerate() {
                    *n = list
                        .entries
                        .iter()
                        .take_while(|&&(k1, _, _)| k1 as usize <= x)
                        .filter(|&&(_, l1, _)| l1 as usize <= y)
                        .map(|&(k1, l1, _)| {
                            deepest.count_within(x - k1 as usize, y - l1 as usize) as u32
                        })
                        .sum();
                }
            }
            table.into_boxed_slice()
        });
        table[a * (cap_l + 1) + b] as usize
    }
}

impl PairWalk<'_> {
    fn visit(
        &mut self,
        d: usize,
        suffix: (usize, usize),
        partial: f64,
        rank: (usize, usize),
        emit: &mut impl PairEmit,
    ) {
        let dims = self.k.len();
        if d == 0 {
            let rk = finish_rank(self.ranking_k, self.basis_k, self.k, suffix.0, rank.0);
            let rl = finish_rank(self.ranking_l, self.basis_l, self.l, suffix.1, rank.1);
            if let (Some(rk), Some(rl)) = (rk, rl) {
                emit.pair(rk, rl, partial);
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
        let list = &lists[self.table_of[d]][self.prefix[d]];
        let entries = &list.entries;
        if let (Some((compositions_k, start_k)), Some((compositions_l, start_l))) =
            (self.ranking_k, self.ranking_l)
        {
            if d == 0 {
                // The deepest level: both ranks are complete, so emit without descending.
                let leaf = Leaf {
                    start_k,
                    start_l,
                    room: (room_k, room_l),
                };
                leaf.emit(list, suffix, partial, rank, emit);
                return;
            }
            let ranked = Ranked {
                compositions: (compositions_k, compositions_l),
                start: (start_k, start_l),
            };
            if d == 1 {
                self.level1(&ranked, list, suffix, partial, rank, (room_k, room_l), emit);
                return;
            }
            if d == 2 {
                // Dimensions 2, 1 and the deepest level in loops (no call per node): most of a
                // row's nodes are here.
                let below = &lists[self.table_of[1]][self.prefix[1]];
                for (kd, ld, v) in pairs_within(entries, (room_k, room_l)) {
                    let suffix = (suffix.0 + kd, suffix.1 + ld);
                    let rank = (
                        rank.0 + rank_share(self.ranking_k, 1, dims, suffix.0),
                        rank.1 + rank_share(self.ranking_l, 1, dims, suffix.1),
                    );
                    let room = (
                        self.cap_k - suffix.0 - self.rest_min_k[1],
                        self.cap_l - suffix.1 - self.rest_min_l[1],
                    );
                    self.level1(&ranked, below, suffix, partial * v, rank, room, emit);
                }
                return;
            }
        }
        for &(kd, ld, v) in entries {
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
pub(super) struct RowScratch {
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
    /// Order 3: the slot-1 terms near the row with their supports ([`near_terms`]), and the
    /// prefix sums of the row's degrees.
    near: Vec<(u32, u64)>,
    a_prefix: Vec<usize>,
    /// The dimensions the last slot's walk visits, last first ([`ActiveWalk`]).
    active: Vec<ActiveDim>,
    /// [`sort_by_term`]'s bitset over the slot-1 terms and each marked term's support.
    seen: Vec<u64>,
    support_of: Vec<u64>,
    /// [`PairWalk::level1_count`]'s memo, per pair of pair lists.
    counts: Vec<Option<Box<[u32]>>>,
}

impl RowScratch {
    /// The terms of `basis` within reach `cap` of the row's degrees (level 0 of `sums`), in
    /// basis order ([`near_terms`], [`sort_by_term`]); taken from `near`, to be put back.
    fn near_in_order(&mut self, basis: &Basis, cap: usize, min_degree: usize) -> Vec<(u32, u64)> {
        let mut near = std::mem::take(&mut self.near);
        near.clear();
        near_terms(
            &self.sums[..self.dims],
            basis,
            cap,
            min_degree,
            &mut near,
            &mut self.a_prefix,
        );
        sort_by_term(&mut near, basis.len(), &mut self.seen, &mut self.support_of);
        near
    }

    pub(super) fn new(order: usize, dims: usize) -> Self {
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
            near: Vec::new(),
            a_prefix: vec![0; dims + 1],
            active: Vec::with_capacity(dims),
            seen: Vec::new(),
            support_of: Vec::new(),
            counts: Vec::new(),
        }
    }
}

/// Puts the near terms `(j, support)` in ascending `j`, the order of the dense walk. A term list
/// of a few hundred out of a basis of about a thousand is marked in a bitset over the basis and
/// read back in order (linear), cheaper than a comparison sort; a list that is sparse in a large
/// basis is sorted.
fn sort_by_term(
    near: &mut [(u32, u64)],
    terms: usize,
    seen: &mut Vec<u64>,
    support_of: &mut Vec<u64>,
) {
    let words = terms.div_ceil(64);
    if near.len() < words {
        near.sort_unstable_by_key(|&(j, _)| j);
        return;
    }
    if seen.len() < words {
        seen.resize(words, 0);
        support_of.resize(words * 64, 0);
    }
    for &(j, support) in near.iter() {
        seen[j as usize / 64] |= 1 << (j % 64);
        support_of[j as usize] = support;
    }
    let mut out = near.iter_mut();
    for (w, word) in seen[..words].iter_mut().enumerate() {
        let mut bits = std::mem::take(word);
        while bits != 0 {
            let j = w * 64 + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let slot = out.next().expect("one slot per marked term");
            *slot = (j as u32, support_of[j]);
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
        let table = &self.tables[self.table_of[d]];
        let (base, stride, step) = (self.base[d], self.stride_last, self.step[d]);
        // `suffix + kd + rest_min[d] <= cap`, as a bound on kd.
        if self.cap < self.rest_min[d] + suffix {
            return;
        }
        let top = self.hi[d].min(self.cap - self.rest_min[d] - suffix);
        let mut kd = self.lo[d];
        if let (0, Some((_, degree_start))) = (d, self.ranking) {
            // The deepest level: the rank is complete, so emit without descending further.
            while kd <= top {
                let v = table[base + kd * stride];
                // Exact-zero test for families whose structure rules are not sharp.
                if v != 0.0 {
                    emit(degree_start[suffix + kd] + rank, partial * v);
                }
                kd += step;
            }
            return;
        }
        while kd <= top {
            let v = table[base + kd * stride];
            if v != 0.0 {
                self.k[d] = kd as u16;
                self.visit(d, suffix + kd, partial * v, rank, emit);
            }
            kd += step;
        }
    }
}

/// One dimension the last slot's walk visits: its degree range `lo..=hi` by `step`, its 1-D
/// table offset, and `rest`, the least degree of the dimensions below it.
#[derive(Debug, Clone, Copy)]
pub(super) struct ActiveDim {
    d: usize,
    lo: usize,
    hi: usize,
    step: usize,
    base: usize,
    rest: usize,
}

/// The box walk of a total-degree last slot over its active dimensions only (`active`, last
/// first): the same entries in the same order with the same products as [`BoxWalk`], which
/// also visits the dimensions whose degree is forced to 0 with a factor of exactly 1.0.
struct ActiveWalk<'t> {
    tables: &'t [Vec<f64>],
    table_of: &'t [usize],
    stride_last: usize,
    dims: usize,
    cap: usize,
    compositions: &'t [Vec<usize>],
    degree_start: &'t [usize],
    /// [`TensorBuilder::run_shares`] of the last slot's basis.
    run_shares: &'t [usize],
    active: &'t [ActiveDim],
}

impl ActiveWalk<'_> {
    fn run(&self, emit: &mut impl FnMut(usize, f64)) {
        if self.active.is_empty() {
            // Every degree forced to 0 with the factor 1.0: the one entry 1.0 at term 0.
            emit(self.degree_start[0], 1.0);
        } else {
            self.visit(0, 0, 1.0, 0, emit);
        }
    }

    /// Chooses the degree of dimension `active[t]`; `suffix` is the degree of the later dims.
    fn visit(
        &self,
        t: usize,
        suffix: usize,
        partial: f64,
        rank: usize,
        emit: &mut impl FnMut(usize, f64),
    ) {
        let dims = self.dims;
        let a = self.active[t];
        let d = a.d;
        // The skipped dimensions between this one and the next active one, `next..d`.
        let next = self.active.get(t + 1).map_or(0, |n| n.d + 1);
        let rank = if d + 1 < dims && suffix > 0 {
            rank + self.compositions[suffix - 1][dims - d - 1]
        } else {
            rank
        };
        if self.cap < a.rest + suffix {
            return;
        }
        let top = a.hi.min(self.cap - a.rest - suffix);
        let table = &self.tables[self.table_of[d]];
        let runs = dims + 1;
        let leaf = t + 1 == self.active.len();
        let mut kd = a.lo;
        while kd <= top {
            let v = table[a.base + kd * self.stride_last];
            // Exact-zero test for families whose structure rules are not sharp.
            if v != 0.0 {
                let below = suffix + kd;
                let row = &self.run_shares[below * runs..(below + 1) * runs];
                let rank = rank + row[d] - row[next];
                if leaf {
                    emit(self.degree_start[below] + rank, partial * v);
                } else {
                    self.visit(t + 1, below, partial * v, rank, emit);
                }
            }
            kd += a.step;
        }
    }
}

/// Pushes onto `out` the index of every term `b` of the total-degree basis `basis` within
/// `reach` of `a` in the 1-norm, `Σ_d |a_d − b_d| ≤ reach`, with the set of its nonzero
/// dimensions as a bit mask (dimensions below 64 only): the slot-1 terms of an order-3 row `a`
/// whose triangle inequalities a last slot of degree ≤ `reach` can close (its degree in
/// dimension d is at least |a_d − b_d|). Unordered; `a_prefix` is scratch of `a.len() + 1`.
/// The walk goes from the last dimension to the first, so that each index is accumulated on
/// the way as in [`Basis::index_of`].
fn near_terms(
    a: &[usize],
    basis: &Basis,
    reach: usize,
    min_degree: usize,
    out: &mut Vec<(u32, u64)>,
    a_prefix: &mut [usize],
) {
    let Some((compositions, degree_start)) = basis.ranking() else {
        return; // only called for total-degree bases
    };
    let dims = a.len();
    a_prefix[0] = 0;
    for d in 0..dims {
        a_prefix[d + 1] = a_prefix[d] + a[d];
    }
    let near = Near {
        a,
        a_prefix,
        degree: basis.degree(),
        min_degree,
        compositions,
        degree_start,
    };
    if a_prefix[dims].saturating_sub(near.degree) <= reach {
        near.visit(dims, 0, reach, 0, 0, out);
    }
}

struct Near<'t> {
    a: &'t [usize],
    a_prefix: &'t [usize],
    degree: usize,
    /// Terms of lower total degree are not listed.
    min_degree: usize,
    compositions: &'t [Vec<usize>],
    degree_start: &'t [usize],
}

impl Near<'_> {
    /// Chooses `b[d-1]`, then the lower dimensions; `suffix` is the degree of dims `d..`,
    /// `reach` what is left of the 1-norm budget, `rank` and `mask` the index and support
    /// accumulated so far.
    fn visit(
        &self,
        d: usize,
        suffix: usize,
        reach: usize,
        rank: usize,
        mask: u64,
        out: &mut Vec<(u32, u64)>,
    ) {
        let dims = self.a.len();
        if d == 0 {
            if suffix >= self.min_degree {
                out.push(((self.degree_start[suffix] + rank) as u32, mask));
            }
            return;
        }
        let d = d - 1;
        let rank = if d + 1 < dims && suffix > 0 {
            rank + self.compositions[suffix - 1][dims - d - 1]
        } else {
            rank
        };
        let (a, left) = (self.a[d], self.degree - suffix);
        for bd in a.saturating_sub(reach)..=(a + reach).min(left) {
            let reach = reach - a.abs_diff(bd);
            // The lower dims hold degree at most `left - bd`: any of a's degree there above
            // that is distance that must still be spent.
            if self.a_prefix[d].saturating_sub(left - bd) > reach {
                continue;
            }
            // Nor can they hold more than a's degree there plus the reach left.
            if suffix + bd + (left - bd).min(self.a_prefix[d] + reach) < self.min_degree {
                continue;
            }
            let bit = if bd > 0 && d < 64 { 1u64 << d } else { 0 };
            self.visit(d, suffix + bd, reach, rank, mask | bit, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::sort_by_term;

    /// Both paths (bitset for lists dense in the basis, comparison sort for sparse ones) give the
    /// order of a plain sort, with each term's support kept, and leave the bitset cleared.
    #[test]
    fn sort_by_term_orders_like_a_sort() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (mut seen, mut support_of) = (Vec::new(), Vec::new());
        for (terms, count) in [(1001, 300), (1001, 5), (64, 64), (130, 3), (200_000, 40)] {
            let mut pool: Vec<u32> = (0..terms as u32).collect();
            for i in 0..count {
                let k = i + (next() as usize) % (terms - i);
                pool.swap(i, k);
            }
            let mut near: Vec<(u32, u64)> = pool[..count].iter().map(|&j| (j, next())).collect();
            let mut want = near.clone();
            want.sort_unstable_by_key(|&(j, _)| j);
            sort_by_term(&mut near, terms, &mut seen, &mut support_of);
            assert_eq!(near, want, "{terms} terms, {count} near");
            assert!(seen.iter().all(|&w| w == 0));
        }
    }
}
