//! Storage of a built tensor: rows of (indices of slots 1..m, value), in blocks of consecutive
//! rows, each block one allocation of indices and one of values, written once by the task
//! that enumerated it (see `build.rs`), or, for a fourth-order tensor whose slots 0 and 1 hold
//! the same basis, one block of exact size that all tasks write in place (`symmetric.rs`).

/// A sparse tensor of order m = [`SparseTensor::order`], stored by output index (slot 0).
///
/// The entry at `(i, j₁, …, j_{m−1})` is `⟨Φ_i Φ_{j₁} ⋯ Φ_{j_{m−1}}⟩`, with `i` a term of the
/// basis of slot 0 and `j_s` one of slot s. Only structural nonzeros are stored: per output row,
/// the other slots' indices and the value. Built by [`TensorBuilder`](super::TensorBuilder).
#[derive(Debug, Clone)]
pub struct SparseTensor {
    pub(super) order: usize,
    pub(super) slot_sizes: Vec<usize>,
    /// Row `i` holds entries `row_start[i]..row_start[i+1]` (counted over all blocks).
    pub(super) row_start: Vec<usize>,
    /// The block that holds each row.
    pub(super) block_of_row: Vec<u32>,
    pub(super) blocks: Vec<RowBlock>,
}

/// Consecutive rows built by one task.
#[derive(Debug, Clone)]
pub(super) struct RowBlock {
    /// Global position of the block's first entry (`row_start` of its first row).
    pub(super) first_entry: usize,
    /// For each entry the indices of slots `1..order`, `order - 1` per entry.
    pub(super) others: Vec<u32>,
    pub(super) values: Vec<f64>,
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
        self.row_start.last().copied().unwrap_or(0)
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
        let block = &self.blocks[self.block_of_row[i] as usize];
        let range =
            self.row_start[i] - block.first_entry..self.row_start[i + 1] - block.first_entry;
        block.others[range.start * k..range.end * k]
            .chunks_exact(k)
            .zip(&block.values[range])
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
    /// Approximate heap size in bytes: 8 per value, 4 per index, 12 per row (its start and
    /// block), and the block headers.
    pub fn bytes(&self) -> usize {
        let entries: usize = self
            .blocks
            .iter()
            .map(|b| b.values.len() * 8 + b.others.len() * 4)
            .sum();
        entries
            + self.row_start.len() * 8
            + self.block_of_row.len() * 4
            + self.blocks.len() * std::mem::size_of::<RowBlock>()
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
