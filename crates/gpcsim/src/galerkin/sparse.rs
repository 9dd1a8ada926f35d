//! The one storage of the offline phase's sparse tensors: the rows of a tensor that the online
//! phase reads, each a run of `(index, value)` entries in one flat array (compressed rows).
//!
//! A multiplier matrix `A_U[i, γ]` is rows of column indices; a chained product
//! `⟨Φ_i Φ_j Φ_k⟩` restricted to rows `i` is rows of `(j, k)` pairs; the fused block of state
//! products is one for its diagonal entries `(j, j)` and one for its upper entries `(j < k)`,
//! over the same rows.

/// Compressed rows of a sparse tensor: row `rows[r]` holds `index[row_start[r]..row_start[r+1]]`
/// with the matching `values`.
#[derive(Debug, Clone, Default)]
pub(super) struct SparseRows<I> {
    /// Which tensor row each stored row is.
    pub(super) rows: Vec<u32>,
    /// Start of each row's entries, plus the end.
    pub(super) row_start: Vec<u32>,
    /// The entries' remaining indices.
    pub(super) index: Vec<I>,
    /// The entries' values.
    pub(super) values: Vec<f64>,
}

impl<I: Copy> SparseRows<I> {
    /// No rows yet.
    pub(super) fn new() -> Self {
        Self {
            rows: Vec::new(),
            row_start: vec![0],
            index: Vec::new(),
            values: Vec::new(),
        }
    }
    /// Appends tensor row `row` with `entries`.
    pub(super) fn push_row(&mut self, row: u32, entries: impl IntoIterator<Item = (I, f64)>) {
        for (i, v) in entries {
            self.index.push(i);
            self.values.push(v);
        }
        self.rows.push(row);
        self.row_start.push(self.values.len() as u32);
    }
    /// Closes the current row (entries pushed with [`SparseRows::push_entry`]) as tensor row `row`.
    pub(super) fn end_row(&mut self, row: u32) {
        self.rows.push(row);
        self.row_start.push(self.values.len() as u32);
    }
    /// Adds an entry to the row being built.
    pub(super) fn push_entry(&mut self, index: I, value: f64) {
        self.index.push(index);
        self.values.push(value);
    }
    /// Stored entries.
    pub(super) fn nnz(&self) -> usize {
        self.values.len()
    }
    /// The entry range of stored row `r`.
    #[inline(always)]
    pub(super) fn range(&self, r: usize) -> std::ops::Range<usize> {
        self.row_start[r] as usize..self.row_start[r + 1] as usize
    }
}
