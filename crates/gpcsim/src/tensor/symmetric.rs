//! The fourth-order build over a symmetric pair of leading slots: half the walk, each entry
//! written once into one exact allocation.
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

impl TensorBuilder<'_> {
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
        SparseTensor {
            order: 4,
            slot_sizes: self.slots.iter().map(|b| b.len()).collect(),
            row_start,
            block_of_row: vec![0; rows],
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
