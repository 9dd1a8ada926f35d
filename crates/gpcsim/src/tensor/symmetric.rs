//! The builds over a symmetric pair of leading slots (orders 3 and 4): half the walk.
//!
//! When slots 0 and 1 hold the same basis, the row `i`'s entries with slot-1 term `j`,
//!
//! ```text
//! E(i, j) = [ (k, l, ⟨Φᵢ Φⱼ Φₖ Φₗ⟩) ]   in walk order,
//! ```
//!
//! equal `E(j, i)` entry for entry and bit for bit: the walk of `(i, j)` reads the pair lists of
//! the 1-D prefixes `(iᵈ, jᵈ)`, and a 1-D factor `Σ_q w_q ((φ_a φ_b) φ_c) φ_d` does not change
//! when `a` and `b` swap (a product of two doubles is commutative). So only the segments
//! `j ≥ i` are walked: first to count them (sizes `|E(i, j)| = |E(j, i)|` give every row's
//! exact place in one allocation, which is advised to huge pages), then to write each entry
//! both into row `i` (as `(j, k, l)`) and, for `j > i`, into row `j` (as `(i, k, l)`). The rows
//! and their order are those of [`TensorBuilder::build`]'s general path (checked against the
//! previous algorithm in the tests).
//!
//! Order 3 over total-degree slots ([`TensorBuilder::visit_row3`]) takes the same symmetry
//! (`E(i, j)` = the entries `(k, ⟨Φᵢ Φⱼ Φₖ⟩)`, a 1-D factor `Σ_q w_q (φ_a φ_b) φ_c`) without
//! a counting walk: each row `i` walks its segments `j ≥ i` once into a buffer of its own,
//! which also gives every row's size; then row `j` is assembled from the mirrors `E(i, j)`,
//! `i < j` (ascending `i`, each entry `(j, k)` of row `i` written as `(i, k)`), followed by its
//! own segments. A segment's entries are copied rather than walked twice.

use super::TensorBuilder;
use super::storage::{RowBlock, SparseTensor};
use super::walk::{RowScratch, Sink};
use crate::basis::Basis;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Counts a segment's entries.
struct Count(usize);

impl Sink for Count {
    const COUNT_ONLY: bool = true;
    #[inline(always)]
    fn entry(&mut self, _: &[u32], _: f64) {
        self.0 += 1;
    }
    #[inline(always)]
    fn count(&mut self, n: usize) {
        self.0 += n;
    }
}

/// The place of one segment in the allocation: three indices and a value per entry.
type Place<'a> = (&'a mut [MaybeUninit<u32>], &'a mut [MaybeUninit<f64>]);

/// Writes a segment `E(i, j)` into row `i` and its mirror `E(j, i)` into row `j`.
struct Mirrored<'a> {
    /// The slot-1 index of the mirror's entries (`i`).
    row: u32,
    here: Place<'a>,
    mirror: Option<Place<'a>>,
    written: usize,
}

impl Sink for Mirrored<'_> {
    #[inline(always)]
    fn entry(&mut self, others: &[u32], value: f64) {
        let e = self.written;
        let (o, v) = &mut self.here;
        for (slot, &x) in o[3 * e..3 * e + 3].iter_mut().zip(others) {
            slot.write(x);
        }
        v[e].write(value);
        if let Some((o, v)) = &mut self.mirror {
            o[3 * e].write(self.row);
            o[3 * e + 1].write(others[1]);
            o[3 * e + 2].write(others[2]);
            v[e].write(value);
        }
        self.written += 1;
    }
}

/// Whether two bases hold the same terms in the same order.
fn same_terms(a: &Basis, b: &Basis) -> bool {
    std::ptr::eq(a, b)
        || (a.dims() == b.dims()
            && a.len() == b.len()
            && (0..a.len()).all(|i| a.multi_index(i) == b.multi_index(i)))
}

/// Row `i`'s segments `E(i, j)`, `j ≥ i`, in walk order: their entries `(j, k)` and values,
/// and where each segment starts.
#[derive(Default)]
struct UpperRow {
    others: Vec<u32>,
    values: Vec<f64>,
    /// `(j, first entry)` of each segment.
    segments: Vec<(u32, u32)>,
}

impl Sink for UpperRow {
    #[inline(always)]
    fn entry(&mut self, others: &[u32], value: f64) {
        self.others.extend_from_slice(&[others[0], others[1]]);
        self.values.push(value);
    }
    #[inline(always)]
    fn segment(&mut self, j: u32) {
        self.segments.push((j, self.values.len() as u32));
    }
}

impl UpperRow {
    /// The entry range of segment `s`.
    fn range(&self, s: usize) -> std::ops::Range<usize> {
        let start = self.segments[s].1 as usize;
        let end = self
            .segments
            .get(s + 1)
            .map_or(self.values.len(), |&(_, e)| e as usize);
        start..end
    }
}

impl TensorBuilder<'_> {
    /// Whether [`TensorBuilder::build_symmetric3`] applies: order 3 walked over total-degree
    /// slots 1 and 2 ([`TensorBuilder::sparse_rows`]) with the same basis in slots 0 and 1.
    pub(super) fn symmetric_leading_pair3(&self) -> bool {
        self.slots.len() == 3
            && self.sparse_rows
            && self.max_degree[0] == self.max_degree[1]
            && same_terms(self.slots[0], self.slots[1])
    }

    /// The build of a third-order tensor whose slots 0 and 1 hold the same basis (see the
    /// module docs); the caller checks [`TensorBuilder::symmetric_leading_pair3`].
    pub(super) fn build_symmetric3(&self) -> SparseTensor {
        let rows = self.slots[0].len();
        let dims = self.slots[0].dims();
        let upper: Vec<UpperRow> = (0..rows)
            .into_par_iter()
            .with_max_len(1)
            .map_init(
                || (RowScratch::new(3, dims), 0, 0),
                |(scratch, entries, segments), i| {
                    // Reserved at the size of the thread's previous row.
                    let mut row = UpperRow {
                        others: Vec::with_capacity(2 * *entries),
                        values: Vec::with_capacity(*entries),
                        segments: Vec::with_capacity(*segments),
                    };
                    self.visit_row3(i, i as u32, scratch, &mut row);
                    (*entries, *segments) = (row.values.len(), row.segments.len());
                    row
                },
            )
            .collect();
        // Row j's mirrors, (i, segment of row i) for i < j in ascending i, as compressed rows:
        // counted, then placed.
        let mut lens: Vec<usize> = upper.iter().map(|u| u.values.len()).collect();
        let mut mirror_start = vec![0u32; rows + 1];
        for (i, u) in upper.iter().enumerate() {
            for (s, &(j, _)) in u.segments.iter().enumerate() {
                let j = j as usize;
                if j > i {
                    mirror_start[j + 1] += 1;
                    lens[j] += u.range(s).len();
                }
            }
        }
        for j in 0..rows {
            mirror_start[j + 1] += mirror_start[j];
        }
        let mut mirrors = vec![(0u32, 0u32); mirror_start[rows] as usize];
        let mut cursor = mirror_start.clone();
        for (i, u) in upper.iter().enumerate() {
            for (s, &(j, _)) in u.segments.iter().enumerate() {
                let j = j as usize;
                if j > i {
                    mirrors[cursor[j] as usize] = (i as u32, s as u32);
                    cursor[j] += 1;
                }
            }
        }
        let mut row_start = Vec::with_capacity(rows + 1);
        row_start.push(0);
        for (i, len) in lens.iter().enumerate() {
            row_start.push(row_start[i] + len);
        }
        let nnz = row_start[rows];
        let mut others: Vec<u32> = Vec::with_capacity(2 * nnz);
        let mut values: Vec<f64> = Vec::with_capacity(nnz);
        {
            let mut other_rest = advise_huge_pages(&mut others.spare_capacity_mut()[..2 * nnz]);
            let mut value_rest = advise_huge_pages(&mut values.spare_capacity_mut()[..nnz]);
            let mut places: Vec<Place<'_>> = Vec::with_capacity(rows);
            for &len in &lens {
                let (o, o_rest) = std::mem::take(&mut other_rest).split_at_mut(2 * len);
                let (v, v_rest) = std::mem::take(&mut value_rest).split_at_mut(len);
                other_rest = o_rest;
                value_rest = v_rest;
                places.push((o, v));
            }
            places
                .into_par_iter()
                .enumerate()
                .with_max_len(1)
                .for_each(|(j, (o, v))| {
                    let mut e = 0;
                    let mine = mirror_start[j] as usize..mirror_start[j + 1] as usize;
                    for &(i, s) in &mirrors[mine] {
                        let from = &upper[i as usize];
                        for n in from.range(s as usize) {
                            o[2 * e].write(i);
                            o[2 * e + 1].write(from.others[2 * n + 1]);
                            v[e].write(from.values[n]);
                            e += 1;
                        }
                    }
                    let own = &upper[j];
                    for (slot, &x) in o[2 * e..].iter_mut().zip(&own.others) {
                        slot.write(x);
                    }
                    for (slot, &x) in v[e..].iter_mut().zip(&own.values) {
                        slot.write(x);
                    }
                    // Every place is written whole: its size was summed from these very parts.
                    assert_eq!(e + own.values.len(), v.len(), "row {j}");
                });
        }
        // SAFETY: the rows' places tile the first 2 nnz indices and nnz values, and each row
        // wrote its whole place (asserted above).
        unsafe {
            others.set_len(2 * nnz);
            values.set_len(nnz);
        }
        self.one_block(row_start, others, values)
    }

    /// Whether [`TensorBuilder::build_symmetric4`] applies: order 4 (walked by pair lists) with
    /// the same basis in slots 0 and 1.
    pub(super) fn symmetric_leading_pair(&self) -> bool {
        self.slots.len() == 4
            && self.pair_lists.is_some()
            && self.max_degree[0] == self.max_degree[1]
            && same_terms(self.slots[0], self.slots[1])
    }

    /// The build of a fourth-order tensor whose slots 0 and 1 hold the same basis (see the
    /// module docs); the caller checks [`TensorBuilder::symmetric_leading_pair`].
    pub(super) fn build_symmetric4(&self) -> SparseTensor {
        let rows = self.slots[0].len();
        let dims = self.slots[0].dims();
        // |E(i, j)| for j >= i, row i's entry j - i.
        let upper: Vec<Vec<usize>> = (0..rows)
            .into_par_iter()
            .with_max_len(1)
            .map_init(
                || RowScratch::new(4, dims),
                |scratch, i| {
                    (i..rows)
                        .map(|j| {
                            let mut count = Count(0);
                            self.visit_segment4(i, j, scratch, &mut count);
                            count.0
                        })
                        .collect()
                },
            )
            .collect();
        let size = |i: usize, j: usize| {
            if j >= i {
                upper[i][j - i]
            } else {
                upper[j][i - j]
            }
        };
        let mut row_start = Vec::with_capacity(rows + 1);
        row_start.push(0);
        for i in 0..rows {
            let len: usize = (0..rows).map(|j| size(i, j)).sum();
            row_start.push(row_start[i] + len);
        }
        let nnz = row_start[rows];
        let mut others: Vec<u32> = Vec::with_capacity(3 * nnz);
        let mut values: Vec<f64> = Vec::with_capacity(nnz);
        {
            let mut other_rest = advise_huge_pages(&mut others.spare_capacity_mut()[..3 * nnz]);
            let mut value_rest = advise_huge_pages(&mut values.spare_capacity_mut()[..nnz]);
            // Every segment's place, row by row, j ascending.
            let mut places: Vec<Option<Place<'_>>> = Vec::with_capacity(rows * rows);
            for i in 0..rows {
                for j in 0..rows {
                    let n = size(i, j);
                    let (o, o_rest) = std::mem::take(&mut other_rest).split_at_mut(3 * n);
                    let (v, v_rest) = std::mem::take(&mut value_rest).split_at_mut(n);
                    other_rest = o_rest;
                    value_rest = v_rest;
                    places.push(Some((o, v)));
                }
            }
            // Row i's task: its segments j >= i, each with the mirror in row j.
            let mut tasks: Vec<Vec<(usize, Mirrored<'_>)>> =
                (0..rows).map(|_| Vec::new()).collect();
            for (i, task) in tasks.iter_mut().enumerate() {
                for j in i..rows {
                    let here = places[i * rows + j].take().expect("each place taken once");
                    let mirror = (j > i)
                        .then(|| places[j * rows + i].take().expect("each place taken once"));
                    task.push((
                        j,
                        Mirrored {
                            row: i as u32,
                            here,
                            mirror,
                            written: 0,
                        },
                    ));
                }
            }
            tasks
                .into_par_iter()
                .enumerate()
                .with_max_len(1)
                .for_each_init(
                    || RowScratch::new(4, dims),
                    |scratch, (i, task)| {
                        for (j, mut sink) in task {
                            self.visit_segment4(i, j, scratch, &mut sink);
                            // The walk is deterministic: it writes what it counted.
                            assert_eq!(sink.written, sink.here.1.len(), "segment ({i}, {j})");
                        }
                    },
                );
        }
        // SAFETY: the places of all segments tile the first 3 nnz indices and nnz values, and
        // every segment wrote its whole place (asserted above), its mirror likewise (same
        // count, same walk).
        unsafe {
            others.set_len(3 * nnz);
            values.set_len(nnz);
        }
        self.one_block(row_start, others, values)
    }
}

impl TensorBuilder<'_> {
    /// The tensor of this builder's slots held in one block: rows `row_start`, entries
    /// `others` (the other slots' indices) and `values`.
    fn one_block(&self, row_start: Vec<usize>, others: Vec<u32>, values: Vec<f64>) -> SparseTensor {
        SparseTensor {
            order: self.slots.len(),
            slot_sizes: self.slots.iter().map(|b| b.len()).collect(),
            block_of_row: vec![0; row_start.len() - 1],
            row_start,
            blocks: vec![RowBlock {
                first_entry: 0,
                others,
                values,
            }],
        }
    }
}

/// Advises the kernel to back the 2 MiB-aligned part of `buf` with huge pages before it is first
/// written: a large tensor is fresh memory, and faulting it in 4 KiB pages costs more than
/// enumerating it. Advice only (no effect where THP is off or unsupported); returns `buf`.
fn advise_huge_pages<T>(buf: &mut [MaybeUninit<T>]) -> &mut [MaybeUninit<T>] {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = buf.as_mut_ptr() as usize;
        let end = start + std::mem::size_of_val(buf);
        let first = start.next_multiple_of(HUGE);
        let last = end / HUGE * HUGE;
        if last > first {
            // SAFETY: [first, last) lies inside `buf`'s allocation, which this process owns;
            // MADV_HUGEPAGE changes no contents, only how untouched pages are backed.
            unsafe {
                libc::madvise(
                    first as *mut libc::c_void,
                    last - first,
                    libc::MADV_HUGEPAGE,
                );
            }
        }
    }
    buf
}
