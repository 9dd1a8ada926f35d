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

/// [`ClassedRows`] as the AVX2 kernels read them: every class's entries decomposed into *pairs*
/// `(j; k₁, k₂)`, two entries sharing the basis index `j`, and *singles* `(j, k)`, so that a
/// pair loads the half `Y[j][0..8]` of its shared record once for both entries (6 record loads
/// for 2 entries instead of 8), with the indices as bytes, several to one 8-byte load.
///
/// An entry `(j, k)` may be taken as `(k, j)`: in records of the form `[a | b | b | a]` (as
/// the kernels fill them) its record form `Y[j][0..8] ⊙ Y[k][8..16]` is `[a_j b_k | b_j a_k]`,
/// that of `(k, j)` the same two products in the other halves, and the kernels add the
/// halves. Within a class the entries are the edges of a graph on the basis
/// indices; every connected graph with an even number of edges splits into paths of two
/// edges (A. Kotzig, 1957), found here by one depth-first search per component, so a class
/// leaves one single per component of odd size (degree-4 truck: 930 pairs and 1,588 singles
/// of its 3,448 class entries; its rows are near-matchings, most components one edge).
///
/// The words, per row: for each class, `⌈pairs / 2⌉` words of two pairs (bytes `3t..3t+3`:
/// `j, k₁, k₂` of pair `t`), then `⌈singles / 4⌉` words of four singles (bytes `2e, 2e+1`:
/// `j, k` of single `e`); then `⌈rest / 4⌉` words of four rest entries, their weights in
/// `rest_values`. Unused bytes are 0. The accumulators (four per record half, as in
/// [`ClassedRows`]' kernels) take pair `t` of a word in `2t` and `2t + 1`, a lone last pair
/// in 0 and 1, single `e` of a word in `e`: the kernels that read this layout (one-scenario
/// and batched) execute the same fused multiply-adds per accumulator in the same order.
#[derive(Debug, Clone)]
pub(super) struct PairedRows {
    /// Which tensor row each stored row is (as in the [`ClassedRows`] it was made from).
    pub(super) rows: Vec<u32>,
    /// Per row: its classes and its rest entries.
    pub(super) row_len: Vec<(u32, u32)>,
    /// The factor `σ_r` of each row.
    pub(super) row_scale: Vec<f64>,
    /// Per class, row after row: its pairs and its singles.
    pub(super) class_len: Vec<(u32, u32)>,
    /// The shared weight of each class.
    pub(super) class_weight: Vec<f64>,
    /// The basis indices, eight bytes to a word (see above).
    pub(super) words: Vec<u64>,
    /// The weights of the rest entries, in order.
    pub(super) rest_values: Vec<f64>,
}

impl PairedRows {
    /// `classed`'s rows, whose entries store the record offsets `16 j | (16 k + 8) << 32`, as
    /// pairs and singles; `None` where a basis index does not fit a byte (`M > 256`).
    pub(super) fn new(classed: &ClassedRows) -> Option<Self> {
        let e = &classed.entries;
        let jk = |w: u64| -> Option<(u8, u8)> {
            let (j, k) = (w as u32, (w >> 32) as u32);
            debug_assert!(j % 16 == 0 && k % 16 == 8);
            Some((u8::try_from(j / 16).ok()?, u8::try_from(k / 16).ok()?))
        };
        let mut out = Self {
            rows: e.rows.clone(),
            row_len: Vec::with_capacity(e.rows.len()),
            row_scale: classed.row_scale.clone(),
            class_len: Vec::with_capacity(classed.class_weight.len()),
            class_weight: classed.class_weight.clone(),
            words: Vec::new(),
            rest_values: Vec::new(),
        };
        let mut split = PairSplit::default();
        for r in 0..e.rows.len() {
            let mut start = e.row_start[r] as usize;
            for q in classed.classes(r) {
                let end = classed.class_end[q] as usize;
                split.edges.clear();
                for &w in &e.index[start..end] {
                    split.edges.push(jk(w)?);
                }
                split.run();
                for two in split.pairs.chunks(2) {
                    out.words.push(pack(two.iter().flatten().copied()));
                }
                for four in split.singles.chunks(4) {
                    out.words.push(pack(four.iter().flatten().copied()));
                }
                out.class_len
                    .push((split.pairs.len() as u32, split.singles.len() as u32));
                start = end;
            }
            let end = e.row_start[r + 1] as usize;
            for four in e.index[start..end].chunks(4) {
                let mut bytes = [0; 8];
                for (b, &w) in bytes.chunks_exact_mut(2).zip(four) {
                    (b[0], b[1]) = jk(w)?;
                }
                out.words.push(pack(bytes));
            }
            out.rest_values.extend_from_slice(&e.values[start..end]);
            out.row_len
                .push((classed.classes(r).len() as u32, (end - start) as u32));
        }
        Some(out)
    }
}

/// Up to eight bytes as one word, the first in the lowest byte.
fn pack(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes
        .into_iter()
        .enumerate()
        .fold(0, |w, (n, b)| w | (b as u64) << (8 * n))
}

/// The decomposition of one class's entries (the edges of a graph on the basis indices, a
/// diagonal entry a loop) into pairs `[j, k₁, k₂]`, two edges at `j`, and singles `[j, k]`:
/// a depth-first search pairs, at each vertex after its subtrees, the edges left there, and a
/// last odd one with the edge to its parent, so that only the root of a component of odd
/// size keeps a single (the most pairs there can be), in time linear in the edges. Its
/// buffers are reused class after class.
#[derive(Debug, Default)]
struct PairSplit {
    /// The class's entries (set by the caller).
    edges: Vec<(u8, u8)>,
    /// Each basis index's vertex number in this class (`u16::MAX` where absent; 256 long).
    local: Vec<u16>,
    /// The basis index of each vertex.
    vertices: Vec<u8>,
    /// The edges at vertex `v` (a loop once), in edge order: `incident[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    incident: Vec<u32>,
    taken: Vec<bool>,
    visited: Vec<bool>,
    pairs: Vec<[u8; 3]>,
    singles: Vec<[u8; 2]>,
}

impl PairSplit {
    /// Splits `self.edges`.
    fn run(&mut self) {
        self.local.resize(256, u16::MAX);
        self.vertices.clear();
        for &(j, k) in &self.edges {
            for v in [j, k] {
                if self.local[v as usize] == u16::MAX {
                    self.local[v as usize] = self.vertices.len() as u16;
                    self.vertices.push(v);
                }
            }
        }
        let n = self.vertices.len();
        self.start.clear();
        self.start.resize(n + 2, 0);
        for &(j, k) in &self.edges {
            self.start[self.local[j as usize] as usize + 2] += 1;
            if k != j {
                self.start[self.local[k as usize] as usize + 2] += 1;
            }
        }
        for v in 2..n + 2 {
            self.start[v] += self.start[v - 1];
        }
        // start[v + 1] is where vertex v's edges go; it ends at their end.
        self.incident.clear();
        self.incident.resize(self.start[n + 1] as usize, 0);
        for (e, &(j, k)) in self.edges.iter().enumerate() {
            let ends = [j, k];
            for &v in &ends[..if j == k { 1 } else { 2 }] {
                let at = &mut self.start[self.local[v as usize] as usize + 1];
                self.incident[*at as usize] = e as u32;
                *at += 1;
            }
        }
        self.taken.clear();
        self.taken.resize(self.edges.len(), false);
        self.visited.clear();
        self.visited.resize(n, false);
        self.pairs.clear();
        self.singles.clear();
        for e in 0..self.edges.len() {
            if !self.taken[e] {
                // Both ends are unvisited: a visited vertex has taken all its edges.
                self.visit(self.local[self.edges[e].0 as usize], None);
            }
        }
        for &v in &self.vertices {
            self.local[v as usize] = u16::MAX;
        }
    }

    /// Visits vertex `v` (reached through edge `parent`): takes and pairs its untaken edges;
    /// returns whether the parent edge was used here.
    fn visit(&mut self, v: u16, parent: Option<usize>) -> bool {
        self.visited[v as usize] = true;
        let b = self.vertices[v as usize];
        let other = |e: (u8, u8)| if e.0 == b { e.1 } else { e.0 };
        let mut open: Option<usize> = None;
        for t in self.start[v as usize] as usize..self.start[v as usize + 1] as usize {
            let n = self.incident[t] as usize;
            if self.taken[n] {
                continue;
            }
            self.taken[n] = true;
            let u = other(self.edges[n]);
            let lu = self.local[u as usize];
            // A tree edge stays here unless the child used it; a loop or an edge back to a
            // visited vertex stays here.
            let stays = u == b || self.visited[lu as usize] || !self.visit(lu, Some(n));
            if stays {
                match open.take() {
                    Some(m) => self.pairs.push([b, other(self.edges[m]), u]),
                    None => open = Some(n),
                }
            }
        }
        match (open, parent) {
            (Some(m), Some(p)) => {
                self.pairs
                    .push([b, other(self.edges[m]), other(self.edges[p])]);
                true
            }
            (Some(m), None) => {
                let (j, k) = self.edges[m];
                self.singles.push([j, k]);
                false
            }
            (None, _) => false,
        }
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

    /// The pairs and singles of a class are its entries, each once (a pair's two at its
    /// shared index, in either orientation), with one single per connected component of odd
    /// size and none other (the most pairs possible); the words decode to them.
    #[test]
    fn pairs_cover_each_class_entry_once() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = |n: u64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state % n
        };
        let mut split = PairSplit::default();
        for case in 0..200 {
            // Sparse graphs (mostly single edges, as the Hermite rows), denser ones, loops.
            let vertices = 3 + rnd(if case % 2 == 0 { 60 } else { 8 });
            let mut edges: Vec<(u8, u8)> = Vec::new();
            for _ in 0..rnd(30) {
                let (a, b) = (rnd(vertices) as u8, rnd(vertices) as u8);
                let e = (a.min(b), a.max(b));
                if !edges.contains(&e) {
                    edges.push(e);
                }
            }
            split.edges.clone_from(&edges);
            split.run();
            let mut got: Vec<(u8, u8)> = split
                .pairs
                .iter()
                .flat_map(|&[v, a, b]| [(v, a), (v, b)])
                .chain(split.singles.iter().map(|&[j, k]| (j, k)))
                .map(|(a, b)| (a.min(b), a.max(b)))
                .collect();
            got.sort();
            let mut want = edges.clone();
            want.sort();
            assert_eq!(got, want, "case {case}");
            // Components of odd size, by union-find.
            let mut root: Vec<usize> = (0..256).collect();
            fn find(root: &mut [usize], x: usize) -> usize {
                let mut x = x;
                while root[x] != x {
                    x = root[x];
                }
                x
            }
            for &(a, b) in &edges {
                let (ra, rb) = (find(&mut root, a as usize), find(&mut root, b as usize));
                root[ra] = rb;
            }
            let mut size = vec![0usize; 256];
            for &(a, _) in &edges {
                size[find(&mut root, a as usize)] += 1;
            }
            let odd = size.iter().filter(|&&n| n % 2 == 1).count();
            assert_eq!(split.singles.len(), odd, "case {case}");
        }
        // The words of a row: two classes (pairs and singles) and a rest.
        let off = |j: u64, k: u64| (16 * j) | ((16 * k + 8) << 32);
        let mut c = ClassedRows::new();
        let mut row: Vec<(u64, f64)> = [(1, 2), (2, 3), (3, 4), (0, 5), (6, 6)]
            .map(|(j, k)| (off(j, k), 0.5))
            .to_vec();
        row.push((off(7, 8), 0.25));
        row.extend([(7, 9), (9, 10), (11, 12), (13, 14)].map(|(j, k)| (off(j, k), 1.0)));
        c.push_row(3, 2.0, row);
        let p = PairedRows::new(&c).unwrap();
        assert_eq!(p.rows, [3]);
        assert_eq!(p.row_len, [(2, 1)]);
        // Weight 0.5: 1-2-3-4 is one pair and a single, 0-5 and the loop 6-6 singles; 1.0:
        // 7-9-10 a pair, 11-12 and 13-14 singles.
        assert_eq!(p.class_weight, [0.5, 1.0]);
        assert_eq!(p.class_len, [(1, 3), (1, 2)]);
        assert_eq!(p.rest_values, [0.25]);
        assert_eq!(p.words.len(), 2 + 2 + 1);
        assert_eq!(p.words[4], 7 | 8 << 8);
        let bytes = |w: u64, n: usize| (0..n).map(|b| (w >> (8 * b)) as u8).collect::<Vec<_>>();
        let pair = bytes(p.words[0], 3);
        assert!(pair[1] != pair[2] && [pair[0], pair[1], pair[2]].contains(&2));
        assert_eq!(p.words[0] >> 24, 0, "unused bytes are 0");
        // Indices past a byte are refused.
        let mut big = ClassedRows::new();
        big.push_row(0, 1.0, vec![(off(1, 300), 1.0)]);
        assert!(PairedRows::new(&big).is_none());
    }
}
