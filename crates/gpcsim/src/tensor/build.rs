//! The build: rows enumerated in parallel, in blocks of consecutive rows, each block written
//! once, straight into the allocation the tensor keeps.
//!
//! Rows differ greatly in size (the constant term's row of a fourth-order tensor holds every
//! `⟨Φⱼ Φₖ Φₗ⟩ ≠ 0`, a top-degree row far fewer), so the rows are cut into many more blocks than
//! threads and rayon balances them by work stealing. A block's two vectors grow while it is
//! enumerated (reserved at the size of the thread's previous block, trimmed at the end; a large
//! allocation is grown and trimmed by remapping, not copying): no per-row buffers and no
//! second copy into final arrays, so each entry's 8 bytes of value and 4 per index are written
//! once, and fresh memory is touched once.
//!
//! A fourth-order tensor whose slots 0 and 1 hold the same basis takes the path of
//! `symmetric.rs` instead (half the walk, one exact allocation), as does a third-order one
//! over total-degree slots whose slots 0 and 1 hold the same basis.

use super::TensorBuilder;
use super::storage::{RowBlock, SparseTensor};
use super::walk::{RowScratch, Sink};
use rayon::prelude::*;

/// Most blocks of a build: enough for work stealing to even out rows of very different sizes
/// on the threads of any machine we run on, few enough that the per-block cost is nothing.
/// Fixed, so that the storage does not depend on the thread count (the entries never do).
const MAX_BLOCKS: usize = 256;
/// Least index combinations a block visits (rows × the other slots' sizes): small tensors (the
/// Galerkin offline phase builds several with M ≈ 70) get a few blocks, not one per row, whose
/// allocations and tasks would cost more than the rows.
const MIN_BLOCK_COMBINATIONS: usize = 1 << 16;

impl TensorBuilder<'_> {
    /// Builds the tensor (blocks of rows in parallel), whatever its size; see
    /// [`TensorBuilder::build_with_limit`].
    pub fn build(&self) -> SparseTensor {
        if self.symmetric_leading_pair() {
            return self.build_symmetric4();
        }
        if self.symmetric_leading_pair3() {
            return self.build_symmetric3();
        }
        let order = self.slots.len();
        let dims = self.slots[0].dims();
        let rows = self.slots[0].len();
        let k = order - 1;
        let per_row: usize = self.slots[1..]
            .iter()
            .map(|b| b.len())
            .fold(1usize, usize::saturating_mul)
            .max(1);
        let per_block = rows
            .div_ceil(MAX_BLOCKS)
            .max(MIN_BLOCK_COMBINATIONS.div_ceil(per_row))
            .clamp(1, rows.max(1));
        let block_count = rows.div_ceil(per_block);
        let built: Vec<(Vec<usize>, RowBlock)> = (0..block_count)
            .into_par_iter()
            .with_max_len(1)
            .map_init(
                || (RowScratch::new(order, dims), 0usize),
                |(scratch, hint), b| {
                    let range = b * per_block..((b + 1) * per_block).min(rows);
                    let mut others = Vec::with_capacity(*hint * k);
                    let mut values = Vec::with_capacity(*hint);
                    let mut lens = Vec::with_capacity(range.len());
                    for i in range {
                        let before = values.len();
                        let mut sink = BlockSink {
                            others: &mut others,
                            values: &mut values,
                        };
                        self.visit_row(i, scratch, &mut sink);
                        lens.push(values.len() - before);
                    }
                    *hint = values.len();
                    others.shrink_to_fit();
                    values.shrink_to_fit();
                    let block = RowBlock {
                        first_entry: 0,
                        others,
                        values,
                    };
                    (lens, block)
                },
            )
            .collect();
        let mut row_start = Vec::with_capacity(rows + 1);
        row_start.push(0);
        let mut block_of_row = Vec::with_capacity(rows);
        let mut blocks = Vec::with_capacity(built.len());
        let mut end = 0;
        for (b, (lens, mut block)) in built.into_iter().enumerate() {
            block.first_entry = end;
            for len in lens {
                end += len;
                row_start.push(end);
                block_of_row.push(b as u32);
            }
            blocks.push(block);
        }
        SparseTensor {
            order,
            slot_sizes: self.slots.iter().map(|b| b.len()).collect(),
            row_start,
            block_of_row,
            blocks,
        }
    }
}

/// Appends one entry's indices; the usual orders get fixed-size copies, not a `memcpy` call.
#[inline]
fn push_indices(out: &mut Vec<u32>, idx: &[u32]) {
    match *idx {
        [a] => out.push(a),
        [a, b] => out.extend_from_slice(&[a, b]),
        [a, b, c] => out.extend_from_slice(&[a, b, c]),
        _ => out.extend_from_slice(idx),
    }
}

/// A block's two vectors as the sink of its rows' entries.
struct BlockSink<'b> {
    others: &'b mut Vec<u32>,
    values: &'b mut Vec<f64>,
}

impl Sink for BlockSink<'_> {
    #[inline(always)]
    fn entry(&mut self, others: &[u32], value: f64) {
        push_indices(self.others, others);
        self.values.push(value);
    }
}
