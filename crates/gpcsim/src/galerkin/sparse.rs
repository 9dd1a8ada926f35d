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

/// Rows of the symmetric state-product tensor in the form the online kernels read: per row, the
/// entries whose weights agree (to [`ClassedRows::SAME_WEIGHT`]) in runs of at least
/// [`ClassedRows::MIN_CLASS`] form *classes*, summed unweighted and weighted once; the *rest*
/// is weighted entry by entry; the row's sum is multiplied by the row's factor:
///
/// ```text
/// S_r = σ_r ( Σ_classes w_c Σ_{n ∈ c} t_n  +  Σ_{n ∈ rest} v_n t_n )
/// ```
///
/// With the records scaled to the monic basis (see [`QuadraticBlock`](super::offline::QuadraticBlock)),
/// the weights of a Hermite tensor are the reciprocals of a few integers, so that nearly every
/// entry falls in a class and its value load and multiply disappear.
#[derive(Debug, Clone)]
pub(super) struct ClassedRows {
    /// Per row: the entries of each class, class after class, then the rest. A class entry
    /// stores its class's weight.
    pub(super) entries: SparseRows<u64>,
    /// Row `r`'s classes are `class_start[r]..class_start[r + 1]` (plus the end).
    pub(super) class_start: Vec<u32>,
    /// Where each class's entries end; a class starts where the one before it in its row
    /// ends, the first at the row's start.
    pub(super) class_end: Vec<u32>,
    /// The shared weight of each class.
    pub(super) class_weight: Vec<f64>,
    /// The factor `σ_r` of each row.
    pub(super) row_scale: Vec<f64>,
}

impl ClassedRows {
    /// The fewest entries of a class: its loop's setup and exit (three adds, an FMA, a
    /// branch) cost about what four entries' value loads and multiplies do (degree-4 truck:
    /// 8 entries per class would leave 670 of 3,465 entries weighted one by one, 4 leaves 17).
    pub(super) const MIN_CLASS: usize = 4;
    /// Weights this close (relative) share one class weight, the class's median: eight ulps,
    /// the order of the rounding the tensor's own entries carry (the degree-4 Hermite tensor's
    /// scaled entries are within 3 ulps of the exact reciprocals).
    pub(super) const SAME_WEIGHT: f64 = 8.0 * f64::EPSILON;

    /// No rows yet.
    pub(super) fn new() -> Self {
        Self {
            entries: SparseRows::new(),
            class_start: vec![0],
            class_end: Vec::new(),
            class_weight: Vec::new(),
            row_scale: Vec::new(),
        }
    }

    /// Appends tensor row `row` with factor `scale` and its entries `(index, weight)`.
    pub(super) fn push_row(&mut self, row: u32, scale: f64, mut entries: Vec<(u64, f64)>) {
        entries.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut rest = Vec::new();
        let mut n = 0;
        while n < entries.len() {
            let first = entries[n].1;
            let mut end = n + 1;
            while end < entries.len()
                && (entries[end].1 - first).abs() <= Self::SAME_WEIGHT * first.abs()
            {
                end += 1;
            }
            if end - n >= Self::MIN_CLASS {
                let weight = entries[(n + end) / 2].1;
                for &(index, _) in &entries[n..end] {
                    self.entries.push_entry(index, weight);
                }
                self.class_end.push(self.entries.nnz() as u32);
                self.class_weight.push(weight);
            } else {
                rest.extend_from_slice(&entries[n..end]);
            }
            n = end;
        }
        for (index, v) in rest {
            self.entries.push_entry(index, v);
        }
        self.entries.end_row(row);
        self.class_start.push(self.class_weight.len() as u32);
        self.row_scale.push(scale);
    }

    /// The classes of stored row `r`.
    #[inline(always)]
    pub(super) fn classes(&self, r: usize) -> std::ops::Range<usize> {
        self.class_start[r] as usize..self.class_start[r + 1] as usize
    }

    /// Where stored row `r`'s rest begins.
    #[inline(always)]
    pub(super) fn rest_start(&self, r: usize) -> usize {
        let c = self.classes(r);
        if c.is_empty() {
            self.entries.row_start[r] as usize
        } else {
            self.class_end[c.end - 1] as usize
        }
    }

    /// Entries in classes and in the rest, over every row.
    pub(super) fn split(&self) -> (usize, usize) {
        let rest: usize = (0..self.entries.rows.len())
            .map(|r| self.entries.row_start[r + 1] as usize - self.rest_start(r))
            .sum();
        (self.entries.nnz() - rest, rest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Weights within eight ulps share one class and its median weight; runs shorter than
    /// `MIN_CLASS` and outliers stay in the rest with their own weights.
    #[test]
    fn classes_share_weights_within_eight_ulps() {
        let third = 1.0 / 3.0;
        let near = third * (1.0 + 4.0 * f64::EPSILON);
        let far = third * (1.0 + 40.0 * f64::EPSILON);
        let mut entries: Vec<(u64, f64)> = (0..5).map(|n| (n, 0.5)).collect();
        entries.extend((5..8).map(|n| (n, 0.25)));
        entries.extend([(8, third), (9, third), (10, near), (11, third), (12, far)]);
        let mut c = ClassedRows::new();
        c.push_row(7, 2.0, entries);
        assert_eq!(c.entries.rows, [7]);
        assert_eq!(c.row_scale, [2.0]);
        assert_eq!(c.classes(0), 0..2);
        // Ascending weight: the 1/3 class (4 entries, median 1/3) before the 1/2 class (5).
        assert_eq!(c.class_weight, [third, 0.5]);
        assert_eq!(c.class_end, [4, 9]);
        assert_eq!(c.rest_start(0), 9);
        assert_eq!(c.split(), (9, 4));
        let rest: Vec<f64> = c.entries.values[9..].to_vec();
        assert_eq!(rest, [0.25, 0.25, 0.25, far]);
        // Every class entry stores its class's weight; every entry is kept once.
        assert!(c.entries.values[..4].iter().all(|&v| v == third));
        let mut index = c.entries.index.clone();
        index.sort();
        assert_eq!(index, (0..13).collect::<Vec<u64>>());
    }
}
