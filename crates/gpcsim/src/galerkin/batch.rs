//! Several scenarios predicted at once, in SIMD lanes: on board, candidate manoeuvres or
//! state estimates (each its own coefficient state) are advanced over the same horizon by one
//! pass over the offline phase's tensors.
//!
//! ```text
//! storage: X[((g·S + e·M + i)·L + l)] = coefficient i of state e of scenario g·L + l,
//!          S = states × M, L = Batch::LANES scenarios per lane group.
//! ```
//!
//! Every lane executes, in the same order, the operations the one-scenario kernel executes for
//! that scenario (the state products' factors scaled to the monic basis, their fused
//! multiply-adds class by class with the same four accumulators per half, the inner sums, the
//! multiplier rows, the integrator's updates), so each lane's
//! prediction is bit for bit the one of [`Galerkin::predict`] on the same CPU and dispatch path.
//! What is shared across the lanes is what the scenarios share: every tensor entry and its
//! index are loaded once per group of `L` scenarios instead of once per scenario, and the
//! multiplier rows read `L` contiguous values per index instead of gathering one. Scenarios
//! differ in their coefficient states only; the inputs' distributions and the model's
//! constants are compiled into the tensors (another driver input is another [`Galerkin`]).
//!
//! ## Reference
//! S. Williams, A. Waterman, D. Patterson, "Roofline: an insightful visual performance model
//! for multicore architectures", Commun. ACM 52(4), 2009 (raising arithmetic intensity by
//! reusing each loaded operand).

use super::offline::{QuadraticBlock, Source};
use super::sparse::{ClassedRows, PairedRows};
use super::*;
use crate::integrate::Stages;

/// Several coefficient states advanced together by [`Galerkin::predict_many`]; from
/// [`Galerkin::batch`]. Scenario `s`'s coefficients are read with [`Batch::get`] and set with
/// [`Batch::set`].
///
/// ```text
/// storage: X[((g·S + e·M + i)·L + l)] = coefficient i of state e of scenario g·L + l,
///          S = states × M, L = Batch::LANES scenarios per lane group.
/// ```
///
/// Every lane executes, in the same order, the operations the one-scenario kernel executes for
/// its scenario, so each lane's prediction is bit for bit the one of [`Galerkin::predict`] on
/// the same CPU and dispatch path; each tensor entry and index is loaded once per lane group.
/// Scenarios differ in their coefficient states only: the inputs' distributions and the
/// model's constants are compiled into the tensors (another driver input is another
/// [`Galerkin`]).
#[derive(Debug, Clone)]
pub struct Batch {
    scenarios: usize,
    /// One scenario's coefficients: states × M.
    len: usize,
    /// `groups × len × LANES` values from `offset` (64-byte aligned), see the module docs.
    x: Vec<f64>,
    offset: usize,
    stages: Stages<f64>,
    eval: BatchEvaluation,
}

/// The buffers of one batched right-hand side (every per-row buffer `LANES` wide).
#[derive(Debug, Clone)]
struct BatchEvaluation {
    products: Vec<Vec<f64>>,
    inner: Vec<f64>,
    time_values: Vec<f64>,
    /// One scenario's state and rates, for the non-polynomial projection.
    lane_x: Vec<f64>,
    lane_dx: Vec<f64>,
    single: Evaluation,
    /// Room for a 64-byte aligned copy of a group's state.
    aligned: Vec<f64>,
}

const L: usize = Batch::LANES;

impl Batch {
    /// Scenarios per lane group: the doubles of one AVX-512 register.
    pub const LANES: usize = 8;

    /// Number of scenarios.
    pub fn scenarios(&self) -> usize {
        self.scenarios
    }

    fn check(&self, scenario: usize, buffer: usize) -> Result<(), GalerkinError> {
        if scenario >= self.scenarios {
            return Err(GalerkinError::ScenarioOutOfRange {
                scenario,
                scenarios: self.scenarios,
            });
        }
        if buffer != self.len {
            return Err(GalerkinError::BufferLength {
                what: "scenario state",
                got: buffer,
                expected: self.len,
            });
        }
        Ok(())
    }

    /// Sets scenario `scenario`'s coefficients (states × M values, as for
    /// [`Galerkin::predict`]).
    ///
    /// # Errors
    ///
    /// [`GalerkinError::ScenarioOutOfRange`] or [`GalerkinError::BufferLength`].
    pub fn set(&mut self, scenario: usize, x: &[f64]) -> Result<(), GalerkinError> {
        self.check(scenario, x.len())?;
        let (g, l) = (scenario / L, scenario % L);
        let base = self.offset + g * self.len * L;
        let group = &mut self.x[base..base + self.len * L];
        for (i, v) in x.iter().enumerate() {
            group[i * L + l] = *v;
        }
        Ok(())
    }

    /// Copies scenario `scenario`'s coefficients into `out` (states × M values).
    ///
    /// # Errors
    ///
    /// [`GalerkinError::ScenarioOutOfRange`] or [`GalerkinError::BufferLength`].
    pub fn get(&self, scenario: usize, out: &mut [f64]) -> Result<(), GalerkinError> {
        self.check(scenario, out.len())?;
        let (g, l) = (scenario / L, scenario % L);
        let base = self.offset + g * self.len * L;
        let group = &self.x[base..base + self.len * L];
        for (i, o) in out.iter_mut().enumerate() {
            *o = group[i * L + l];
        }
        Ok(())
    }

    /// Fills the unused lanes of the last group with a copy of its first scenario, so that
    /// they compute something finite exactly when a real scenario does.
    fn pad(&mut self) {
        let g = (self.scenarios - 1) / L;
        let used = self.scenarios - g * L;
        let base = self.offset + g * self.len * L;
        let group = &mut self.x[base..base + self.len * L];
        for rec in group.chunks_exact_mut(L) {
            let first = rec[0];
            rec[used..].fill(first);
        }
    }
}

impl Galerkin {
    /// `scenarios` coefficient states to advance together with [`Galerkin::predict_many`],
    /// each set to the initial coefficients.
    ///
    /// # Errors
    ///
    /// [`GalerkinError::EmptyBatch`] if `scenarios` is 0.
    pub fn batch(&self, scenarios: usize) -> Result<Batch, GalerkinError> {
        if scenarios == 0 {
            return Err(GalerkinError::EmptyBatch);
        }
        let len = self.state_len();
        let groups = scenarios.div_ceil(L);
        let max_inner = self.groups.iter().map(|g| g.inner_len).max().unwrap_or(0);
        let mut x = vec![0.0; groups * len * L + 8];
        let offset = x.as_ptr().align_offset(64).min(8);
        for group in x[offset..offset + groups * len * L].chunks_exact_mut(len * L) {
            for (rec, v) in group.chunks_exact_mut(L).zip(&self.initial) {
                rec.fill(*v);
            }
        }
        Ok(Batch {
            scenarios,
            len,
            x,
            offset,
            stages: Stages::new(self.settings.integrator.tableau(), len * L),
            eval: BatchEvaluation {
                products: self
                    .product_lens
                    .iter()
                    .map(|&n| vec![0.0; n * L])
                    .collect(),
                inner: vec![0.0; max_inner.max(self.m) * L],
                time_values: vec![0.0; self.system.time_functions.len()],
                lane_x: vec![0.0; len],
                lane_dx: vec![0.0; len],
                single: self.workspace().eval,
                aligned: vec![0.0; len * L + 8],
            },
        })
    }

    /// [`Galerkin::predict`] for every scenario of `batch` at once: from step `start`,
    /// `horizon` steps, in place. Each scenario ends bit for bit where [`Galerkin::predict`]
    /// would take it on this CPU (see [`Batch`]). Allocates nothing.
    ///
    /// ```
    /// use gpcsim::{galerkin::Galerkin, integrate::SolverSettings, test_models};
    /// let gpc = Galerkin::new(&test_models::truck(), 2, SolverSettings::default()).unwrap();
    /// let mut batch = gpc.batch(3).unwrap();
    /// let mut faster = gpc.initial().to_vec();
    /// faster[0] *= 1.1; // a second candidate: engine 10 % faster
    /// batch.set(1, &faster).unwrap();
    /// gpc.predict_many(0, 100, &mut batch).unwrap();
    /// // The same as one at a time, bit for bit.
    /// let mut ws = gpc.workspace();
    /// let (mut alone, mut lane) = (faster.clone(), vec![0.0; faster.len()]);
    /// gpc.predict(0, 100, &mut alone, &mut ws, None).unwrap();
    /// batch.get(1, &mut lane).unwrap();
    /// assert_eq!(alone, lane);
    /// ```
    ///
    /// # Errors
    ///
    /// [`GalerkinError::BufferLength`] if `batch` was made by a Galerkin of another size;
    /// [`GalerkinError::HorizonPastEnd`] if `start + horizon` is past the grid's last step;
    /// [`GalerkinError::ScenarioDiverged`] if a coefficient of a scenario becomes non-finite
    /// (the batch then holds that step; the lowest such scenario is named).
    pub fn predict_many(
        &self,
        start: usize,
        horizon: usize,
        batch: &mut Batch,
    ) -> Result<(), GalerkinError> {
        if batch.len != self.state_len() {
            return Err(GalerkinError::BufferLength {
                what: "batch scenario state",
                got: batch.len,
                expected: self.state_len(),
            });
        }
        let last = self.system.grid.steps();
        if start + horizon > last {
            return Err(GalerkinError::HorizonPastEnd {
                start,
                horizon,
                last,
            });
        }
        if let Some(block) = &self.quadratic {
            // The state-product kernels write rows unchecked: every row inside its product.
            let fits = block.chunks.iter().flatten().all(|&(slot, _, _)| {
                let n = batch.eval.products[slot].len();
                block
                    .tensor
                    .entries
                    .rows
                    .iter()
                    .all(|&r| (r as usize + 1) * L <= n)
            });
            assert!(fits, "state-product rows outside their product buffers");
        }
        batch.pad();
        let groups = batch.scenarios.div_ceil(L);
        let Batch {
            len,
            x,
            offset,
            stages,
            eval,
            ..
        } = batch;
        let x = &mut x[*offset..*offset + groups * *len * L];
        let grid = &self.system.grid;
        for k in start..start + horizon {
            let mut diverged = false;
            for group in x.chunks_exact_mut(*len * L) {
                diverged |= explicit_step(
                    self.settings.integrator.tableau(),
                    grid.time(k),
                    grid.dt(),
                    group,
                    stages,
                    |_, t, y, out| self.rhs_batch(t, k, y, eval, out),
                );
            }
            if diverged {
                return self.check_finite_batch(k + 1, batch);
            }
        }
        Ok(())
    }

    /// The lowest scenario with a non-finite coefficient after step `k`, as an error.
    fn check_finite_batch(&self, k: usize, batch: &Batch) -> Result<(), GalerkinError> {
        let mut lane = vec![0.0; batch.len];
        for s in 0..batch.scenarios {
            batch.get(s, &mut lane)?;
            if let Err(GalerkinError::Diverged(source)) = self.check_finite(k, &lane) {
                return Err(GalerkinError::ScenarioDiverged {
                    scenario: s,
                    source,
                });
            }
        }
        Ok(())
    }

    /// One batched right-hand side over a group of `LANES` scenarios; compiled for
    /// AVX2+FMA where the kernel path has it, like the one-scenario kernel.
    fn rhs_batch(&self, t: f64, step: usize, x: &[f64], ws: &mut BatchEvaluation, dx: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.path.has_avx2_fma() {
            // SAFETY: the path is only ever one the CPU supports.
            unsafe { self.rhs_batch_avx2(t, step, x, ws, dx) };
            return;
        }
        self.rhs_batch_body(t, step, x, ws, dx);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn rhs_batch_avx2(
        &self,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut BatchEvaluation,
        dx: &mut [f64],
    ) {
        self.rhs_batch_body(t, step, x, ws, dx);
    }

    /// The operations of `rhs_body`, lane by lane (see the module docs).
    #[inline(always)]
    fn rhs_batch_body(
        &self,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut BatchEvaluation,
        dx: &mut [f64],
    ) {
        let m = self.m;
        for (v, f) in ws.time_values.iter_mut().zip(&self.system.time_functions) {
            *v = f.eval(t, step);
        }
        if let Some(block) = &self.quadratic {
            // The factors in the monic basis (the bits the one-scenario records hold), in a
            // 64-byte aligned copy for whole-cache-line loads.
            let off = ws.aligned.as_ptr().align_offset(64).min(8);
            let scaled = &mut ws.aligned[off..off + x.len()];
            for (coefficients, to) in x.chunks_exact(m * L).zip(scaled.chunks_exact_mut(m * L)) {
                for ((rec, out), &s) in coefficients
                    .chunks_exact(L)
                    .zip(to.chunks_exact_mut(L))
                    .zip(&block.scale)
                {
                    for (o, v) in out.iter_mut().zip(rec) {
                        *o = v * s;
                    }
                }
            }
            let x = &*scaled;
            let kernel = batch_kernel(self.path);
            for &(slot, a, b) in block.chunks.iter().flatten() {
                let xa = &x[a * m * L..(a + 1) * m * L];
                let xb = &x[b * m * L..(b + 1) * m * L];
                let dst = &mut ws.products[slot];
                // SAFETY: every entry's j, k < M (built offline), so each L-wide read lies in
                // xa / xb (M records of L); every row r has (r + 1) L <= dst.len() (checked by
                // `predict_many`); the kernel's path is supported by this CPU.
                unsafe {
                    match (self.path, &block.paired) {
                        #[cfg(target_arch = "x86_64")]
                        (KernelPath::Avx2Fma, Some(paired)) => {
                            batch_paired_avx2(paired, xa, xb, dst)
                        }
                        _ => kernel(&block.tensor, xa, xb, dst),
                    }
                }
            }
        }
        for chain in &self.chains {
            chain_product_batch(chain, x, m, &mut ws.products);
        }
        dx.fill(0.0);
        for group in &self.groups {
            let out = &mut dx[group.equation * m * L..(group.equation + 1) * m * L];
            if group.multiplier.is_none() {
                for member in &group.members {
                    let kappa = kappa(&member.kappa, &ws.time_values);
                    add_scaled_batch(out, member.source, kappa, x, m, &ws.products);
                }
                continue;
            }
            if let Some(col) = &group.one_column {
                let mut k0 = 0.0;
                for member in &group.members {
                    k0 += kappa(&member.kappa, &ws.time_values);
                }
                for (o, c) in out.chunks_exact_mut(L).zip(col) {
                    for o in o {
                        *o += c * k0;
                    }
                }
                continue;
            }
            let inner = &mut ws.inner[..group.inner_len * L];
            inner.fill(0.0);
            for member in &group.members {
                let kappa = kappa(&member.kappa, &ws.time_values);
                add_scaled_batch(inner, member.source, kappa, x, m, &ws.products);
            }
            let ell = group.ell.as_ref().expect("padded with the multiplier");
            let w = ell.width;
            assert!(ell.index.len() == w * m && out.len() == m * L);
            for (i, o) in out.chunks_exact_mut(L).enumerate() {
                let mut acc = [0.0; L];
                for n in i * w..(i + 1) * w {
                    let v = ell.values[n];
                    let c = ell.index[n] as usize;
                    let col = &inner[c * L..(c + 1) * L];
                    for (a, y) in acc.iter_mut().zip(col) {
                        *a += v * y;
                    }
                }
                for (o, a) in o.iter_mut().zip(acc) {
                    *o += a;
                }
            }
        }
        if let Some(p) = &self.projection {
            // Per scenario: the projection's node loop reads whole states.
            for l in 0..L {
                for (v, rec) in ws.lane_x.iter_mut().zip(x.chunks_exact(L)) {
                    *v = rec[l];
                }
                for (v, rec) in ws.lane_dx.iter_mut().zip(dx.chunks_exact(L)) {
                    *v = rec[l];
                }
                self.project_nonpolynomial(p, t, step, &ws.lane_x, &mut ws.single, &mut ws.lane_dx);
                for (v, rec) in ws.lane_dx.iter().zip(dx.chunks_exact_mut(L)) {
                    rec[l] = *v;
                }
            }
        }
    }
}

/// `κ(t)` of a member, summed as the one-scenario kernel sums it.
#[inline(always)]
fn kappa(parts: &[crate::system::grouping::KappaPart], time_values: &[f64]) -> f64 {
    let mut k = 0.0;
    for p in parts {
        k += match p.time_function {
            Some(f) => p.coefficient * time_values[f],
            None => p.coefficient,
        };
    }
    k
}

/// `out += κ · source`, lane by lane, over the rows the one-scenario kernel adds.
#[inline(always)]
fn add_scaled_batch(
    out: &mut [f64],
    source: Source,
    kappa: f64,
    x: &[f64],
    m: usize,
    products: &[Vec<f64>],
) {
    match source {
        Source::One => {
            for o in &mut out[..L] {
                *o += kappa;
            }
        }
        Source::State(s) => {
            for (o, v) in out.iter_mut().zip(&x[s * m * L..(s + 1) * m * L]) {
                *o += kappa * v;
            }
        }
        Source::Product(slot) => {
            let p = &products[slot];
            let n = out.len().min(p.len());
            for (o, v) in out[..n].iter_mut().zip(&p[..n]) {
                *o += kappa * v;
            }
        }
    }
}

/// The chained product `left · state`, lane by lane, in the one-scenario order.
fn chain_product_batch(chain: &ChainProduct, x: &[f64], m: usize, products: &mut [Vec<f64>]) {
    let xs = &x[chain.state * m * L..(chain.state + 1) * m * L];
    let mut out = std::mem::take(&mut products[chain.slot]);
    {
        let left = &products[chain.left];
        for (r, &row) in chain.entries.rows.iter().enumerate() {
            let range = chain.entries.range(r);
            let mut acc = [0.0; L];
            for (&(j, k), &v) in chain.entries.index[range.clone()]
                .iter()
                .zip(&chain.entries.values[range])
            {
                let (lj, xk) = (
                    &left[j as usize * L..(j as usize + 1) * L],
                    &xs[k as usize * L..(k as usize + 1) * L],
                );
                for ((a, l), s) in acc.iter_mut().zip(lj).zip(xk) {
                    *a += v * l * s;
                }
            }
            out[row as usize * L..(row as usize + 1) * L].copy_from_slice(&acc);
        }
    }
    products[chain.slot] = out;
}

/// A state product `a · b` over the block's rows for `LANES` scenarios.
type BatchKernel = unsafe fn(&ClassedRows, &[f64], &[f64], &mut [f64]);

/// The kernel matching the one-scenario path's arithmetic: fused multiply-adds where that
/// path has them (AVX-512F, or AVX2+FMA), unfused otherwise.
fn batch_kernel(path: KernelPath) -> BatchKernel {
    match path {
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => batch_rows_avx512,
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2Fma => batch_rows_avx2,
        _ => batch_rows_portable,
    }
}

/// Basis indices `(j, k)` of a packed entry (record offsets `16 j` and `16 k + 8`).
#[inline(always)]
fn entry_jk(w: u64) -> (usize, usize) {
    const R: u32 = QuadraticBlock::RECORD as u32;
    ((w as u32 / R) as usize, ((w >> 32) as u32 / R) as usize)
}

/// Portable: per lane, `lo` sums `a_j b_k` and `hi` sums `b_j a_k` (factors scaled to the
/// monic basis), unfused, in the one-scenario kernels' order: per class four accumulators by
/// entry position, weighted once; the rest in four more, weighted per entry; the row's factor;
/// the halves added last.
///
/// # Safety
/// Every entry's `j, k < M` with `xa`, `xb` of `M × LANES` values; every row `r` has
/// `(r + 1) LANES <= out.len()`.
unsafe fn batch_rows_portable(c: &ClassedRows, xa: &[f64], xb: &[f64], out: &mut [f64]) {
    let e = &c.entries;
    for r in 0..e.rows.len() {
        let mut acc = [[0.0f64; L]; 2];
        let mut start = e.row_start[r] as usize;
        for q in c.classes(r) {
            let end = c.class_end[q] as usize;
            let mut t = [[[0.0f64; L]; 4]; 2];
            for (n, &w) in e.index[start..end].iter().enumerate() {
                let (j, k) = entry_jk(w);
                for l in 0..L {
                    t[0][n % 4][l] += xa[j * L + l] * xb[k * L + l];
                    t[1][n % 4][l] += xb[j * L + l] * xa[k * L + l];
                }
            }
            let w = c.class_weight[q];
            for (acc, t) in acc.iter_mut().zip(&t) {
                for l in 0..L {
                    acc[l] += w * ((t[0][l] + t[1][l]) + (t[2][l] + t[3][l]));
                }
            }
            start = end;
        }
        let end = e.row_start[r + 1] as usize;
        let mut t = [[[0.0f64; L]; 4]; 2];
        for (n, (&w, &v)) in e.index[start..end]
            .iter()
            .zip(&e.values[start..end])
            .enumerate()
        {
            let (j, k) = entry_jk(w);
            for l in 0..L {
                t[0][n % 4][l] += v * (xa[j * L + l] * xb[k * L + l]);
                t[1][n % 4][l] += v * (xb[j * L + l] * xa[k * L + l]);
            }
        }
        let f = c.row_scale[r];
        let row = e.rows[r] as usize;
        for l in 0..L {
            let [lo, hi] = [0, 1]
                .map(|h| f * (acc[h][l] + ((t[h][0][l] + t[h][1][l]) + (t[h][2][l] + t[h][3][l]))));
            out[row * L + l] = lo + hi;
        }
    }
}

/// AVX-512F: one register per accumulator holds the group's eight scenarios.
///
/// # Safety
/// As [`batch_rows_portable`], and the CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn batch_rows_avx512(c: &ClassedRows, xa: &[f64], xb: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    const { assert!(L == 8) };
    let e = &c.entries;
    let (pa, pb) = (xa.as_ptr(), xb.as_ptr());
    let idx = e.index.as_ptr();
    let val = e.values.as_ptr();
    for r in 0..e.rows.len() {
        let z = _mm512_setzero_pd();
        let (mut acc_l, mut acc_h) = (z, z);
        let mut s = e.row_start[r] as usize;
        // SAFETY (whole block): see the function's contract.
        unsafe {
            macro_rules! class_entry {
                ($lo:ident, $hi:ident, $n:expr) => {{
                    let (j, k) = entry_jk(*idx.add($n));
                    $lo = _mm512_fmadd_pd(
                        _mm512_loadu_pd(pa.add(j * L)),
                        _mm512_loadu_pd(pb.add(k * L)),
                        $lo,
                    );
                    $hi = _mm512_fmadd_pd(
                        _mm512_loadu_pd(pb.add(j * L)),
                        _mm512_loadu_pd(pa.add(k * L)),
                        $hi,
                    );
                }};
            }
            for q in c.classes(r) {
                let end = *c.class_end.get_unchecked(q) as usize;
                let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
                let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
                let mut n = s;
                while n + 4 <= end {
                    class_entry!(l0, h0, n);
                    class_entry!(l1, h1, n + 1);
                    class_entry!(l2, h2, n + 2);
                    class_entry!(l3, h3, n + 3);
                    n += 4;
                }
                if n < end {
                    class_entry!(l0, h0, n);
                }
                if n + 1 < end {
                    class_entry!(l1, h1, n + 1);
                }
                if n + 2 < end {
                    class_entry!(l2, h2, n + 2);
                }
                let w = _mm512_set1_pd(*c.class_weight.get_unchecked(q));
                let lo = _mm512_add_pd(_mm512_add_pd(l0, l1), _mm512_add_pd(l2, l3));
                let hi = _mm512_add_pd(_mm512_add_pd(h0, h1), _mm512_add_pd(h2, h3));
                acc_l = _mm512_fmadd_pd(w, lo, acc_l);
                acc_h = _mm512_fmadd_pd(w, hi, acc_h);
                s = end;
            }
            let end = e.row_start[r + 1] as usize;
            let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
            let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
            macro_rules! entry {
                ($lo:ident, $hi:ident, $n:expr) => {{
                    let (j, k) = entry_jk(*idx.add($n));
                    let v = _mm512_set1_pd(*val.add($n));
                    let tl = _mm512_mul_pd(
                        _mm512_loadu_pd(pa.add(j * L)),
                        _mm512_loadu_pd(pb.add(k * L)),
                    );
                    let th = _mm512_mul_pd(
                        _mm512_loadu_pd(pb.add(j * L)),
                        _mm512_loadu_pd(pa.add(k * L)),
                    );
                    $lo = _mm512_fmadd_pd(v, tl, $lo);
                    $hi = _mm512_fmadd_pd(v, th, $hi);
                }};
            }
            let mut n = s;
            while n + 4 <= end {
                entry!(l0, h0, n);
                entry!(l1, h1, n + 1);
                entry!(l2, h2, n + 2);
                entry!(l3, h3, n + 3);
                n += 4;
            }
            if n < end {
                entry!(l0, h0, n);
            }
            if n + 1 < end {
                entry!(l1, h1, n + 1);
            }
            if n + 2 < end {
                entry!(l2, h2, n + 2);
            }
            let f = _mm512_set1_pd(*c.row_scale.get_unchecked(r));
            let lo = _mm512_add_pd(_mm512_add_pd(l0, l1), _mm512_add_pd(l2, l3));
            let hi = _mm512_add_pd(_mm512_add_pd(h0, h1), _mm512_add_pd(h2, h3));
            let lo = _mm512_mul_pd(f, _mm512_add_pd(acc_l, lo));
            let hi = _mm512_mul_pd(f, _mm512_add_pd(acc_h, hi));
            let row = e.rows[r] as usize;
            _mm512_storeu_pd(out.as_mut_ptr().add(row * L), _mm512_add_pd(lo, hi));
        }
    }
}

/// AVX2+FMA: the group's eight scenarios as two halves of four, one after the other.
///
/// # Safety
/// As [`batch_rows_portable`], and the CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn batch_rows_avx2(c: &ClassedRows, xa: &[f64], xb: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    let e = &c.entries;
    let idx = e.index.as_ptr();
    let val = e.values.as_ptr();
    for half in [0, 4] {
        // SAFETY: `half + 4 <= L`, so every read below stays in the lane group.
        let (pa, pb) = unsafe { (xa.as_ptr().add(half), xb.as_ptr().add(half)) };
        for r in 0..e.rows.len() {
            let z = _mm256_setzero_pd();
            let (mut acc_l, mut acc_h) = (z, z);
            let mut s = e.row_start[r] as usize;
            // SAFETY (whole block): see the function's contract.
            unsafe {
                macro_rules! class_entry {
                    ($lo:ident, $hi:ident, $n:expr) => {{
                        let (j, k) = entry_jk(*idx.add($n));
                        $lo = _mm256_fmadd_pd(
                            _mm256_loadu_pd(pa.add(j * L)),
                            _mm256_loadu_pd(pb.add(k * L)),
                            $lo,
                        );
                        $hi = _mm256_fmadd_pd(
                            _mm256_loadu_pd(pb.add(j * L)),
                            _mm256_loadu_pd(pa.add(k * L)),
                            $hi,
                        );
                    }};
                }
                for q in c.classes(r) {
                    let end = *c.class_end.get_unchecked(q) as usize;
                    let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
                    let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
                    let mut n = s;
                    while n + 4 <= end {
                        class_entry!(l0, h0, n);
                        class_entry!(l1, h1, n + 1);
                        class_entry!(l2, h2, n + 2);
                        class_entry!(l3, h3, n + 3);
                        n += 4;
                    }
                    if n < end {
                        class_entry!(l0, h0, n);
                    }
                    if n + 1 < end {
                        class_entry!(l1, h1, n + 1);
                    }
                    if n + 2 < end {
                        class_entry!(l2, h2, n + 2);
                    }
                    let w = _mm256_set1_pd(*c.class_weight.get_unchecked(q));
                    let lo = _mm256_add_pd(_mm256_add_pd(l0, l1), _mm256_add_pd(l2, l3));
                    let hi = _mm256_add_pd(_mm256_add_pd(h0, h1), _mm256_add_pd(h2, h3));
                    acc_l = _mm256_fmadd_pd(w, lo, acc_l);
                    acc_h = _mm256_fmadd_pd(w, hi, acc_h);
                    s = end;
                }
                let end = e.row_start[r + 1] as usize;
                let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
                let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
                macro_rules! entry {
                    ($lo:ident, $hi:ident, $n:expr) => {{
                        let (j, k) = entry_jk(*idx.add($n));
                        let v = _mm256_set1_pd(*val.add($n));
                        let tl = _mm256_mul_pd(
                            _mm256_loadu_pd(pa.add(j * L)),
                            _mm256_loadu_pd(pb.add(k * L)),
                        );
                        let th = _mm256_mul_pd(
                            _mm256_loadu_pd(pb.add(j * L)),
                            _mm256_loadu_pd(pa.add(k * L)),
                        );
                        $lo = _mm256_fmadd_pd(v, tl, $lo);
                        $hi = _mm256_fmadd_pd(v, th, $hi);
                    }};
                }
                let mut n = s;
                while n + 4 <= end {
                    entry!(l0, h0, n);
                    entry!(l1, h1, n + 1);
                    entry!(l2, h2, n + 2);
                    entry!(l3, h3, n + 3);
                    n += 4;
                }
                if n < end {
                    entry!(l0, h0, n);
                }
                if n + 1 < end {
                    entry!(l1, h1, n + 1);
                }
                if n + 2 < end {
                    entry!(l2, h2, n + 2);
                }
                let f = _mm256_set1_pd(*c.row_scale.get_unchecked(r));
                let lo = _mm256_add_pd(_mm256_add_pd(l0, l1), _mm256_add_pd(l2, l3));
                let hi = _mm256_add_pd(_mm256_add_pd(h0, h1), _mm256_add_pd(h2, h3));
                let lo = _mm256_mul_pd(f, _mm256_add_pd(acc_l, lo));
                let hi = _mm256_mul_pd(f, _mm256_add_pd(acc_h, hi));
                let row = e.rows[r] as usize;
                _mm256_storeu_pd(out.as_mut_ptr().add(row * L + half), _mm256_add_pd(lo, hi));
            }
        }
    }
}

/// AVX2+FMA on the [`PairedRows`] layout: the fused multiply-adds of
/// [`rows_paired_avx2`](super::kernels::rows_paired_avx2), accumulator by accumulator in its
/// order, for the group's eight scenarios as two halves of four.
///
/// # Safety
/// As [`batch_rows_portable`] (every basis index of `c` `< M`), and the CPU must have AVX2 and
/// FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn batch_paired_avx2(c: &PairedRows, xa: &[f64], xb: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    macro_rules! at {
        ($w:expr, $b:expr) => {
            (($w >> (8 * $b)) & 0xff) as usize * L
        };
    }
    for half in [0, 4] {
        // SAFETY: `half + 4 <= L`, so every read below stays in the lane group.
        let (pa, pb) = unsafe { (xa.as_ptr().add(half), xb.as_ptr().add(half)) };
        let mut word = c.words.as_ptr();
        let mut rest = c.rest_values.as_ptr();
        let mut q = 0;
        let z = _mm256_setzero_pd();
        // SAFETY (whole block): the layout's counts match its words; see the contract.
        unsafe {
            macro_rules! single {
                ($lo:ident, $hi:ident, $w:expr, $e:expr) => {{
                    let (j, k) = (at!($w, 2 * $e), at!($w, 2 * $e + 1));
                    $lo = _mm256_fmadd_pd(
                        _mm256_loadu_pd(pa.add(j)),
                        _mm256_loadu_pd(pb.add(k)),
                        $lo,
                    );
                    $hi = _mm256_fmadd_pd(
                        _mm256_loadu_pd(pb.add(j)),
                        _mm256_loadu_pd(pa.add(k)),
                        $hi,
                    );
                }};
            }
            macro_rules! pair {
                ($l0:ident, $h0:ident, $l1:ident, $h1:ident, $w:expr, $t:expr) => {{
                    let j = at!($w, 3 * $t);
                    let (jl, jh) = (_mm256_loadu_pd(pa.add(j)), _mm256_loadu_pd(pb.add(j)));
                    let (k1, k2) = (at!($w, 3 * $t + 1), at!($w, 3 * $t + 2));
                    $l0 = _mm256_fmadd_pd(jl, _mm256_loadu_pd(pb.add(k1)), $l0);
                    $h0 = _mm256_fmadd_pd(jh, _mm256_loadu_pd(pa.add(k1)), $h0);
                    $l1 = _mm256_fmadd_pd(jl, _mm256_loadu_pd(pb.add(k2)), $l1);
                    $h1 = _mm256_fmadd_pd(jh, _mm256_loadu_pd(pa.add(k2)), $h1);
                }};
            }
            macro_rules! weighted {
                ($lo:ident, $hi:ident, $w:expr, $e:expr) => {{
                    let (j, k) = (at!($w, 2 * $e), at!($w, 2 * $e + 1));
                    let v = _mm256_set1_pd(*rest);
                    rest = rest.add(1);
                    let tl = _mm256_mul_pd(_mm256_loadu_pd(pa.add(j)), _mm256_loadu_pd(pb.add(k)));
                    let th = _mm256_mul_pd(_mm256_loadu_pd(pb.add(j)), _mm256_loadu_pd(pa.add(k)));
                    $lo = _mm256_fmadd_pd(v, tl, $lo);
                    $hi = _mm256_fmadd_pd(v, th, $hi);
                }};
            }
            for r in 0..c.rows.len() {
                let (classes, rest_len) = *c.row_len.get_unchecked(r);
                let (mut acc_l, mut acc_h) = (z, z);
                for _ in 0..classes {
                    let (pairs, singles) = *c.class_len.get_unchecked(q);
                    let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
                    let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
                    for _ in 0..pairs / 2 {
                        let w = *word;
                        word = word.add(1);
                        pair!(l0, h0, l1, h1, w, 0);
                        pair!(l2, h2, l3, h3, w, 1);
                    }
                    if pairs % 2 == 1 {
                        let w = *word;
                        word = word.add(1);
                        pair!(l0, h0, l1, h1, w, 0);
                    }
                    four_per_word!(single, singles, word, [l0 h0] [l1 h1] [l2 h2] [l3 h3]);
                    let w = _mm256_set1_pd(*c.class_weight.get_unchecked(q));
                    let lo = _mm256_add_pd(_mm256_add_pd(l0, l1), _mm256_add_pd(l2, l3));
                    let hi = _mm256_add_pd(_mm256_add_pd(h0, h1), _mm256_add_pd(h2, h3));
                    acc_l = _mm256_fmadd_pd(w, lo, acc_l);
                    acc_h = _mm256_fmadd_pd(w, hi, acc_h);
                    q += 1;
                }
                let (mut l0, mut l1, mut l2, mut l3) = (z, z, z, z);
                let (mut h0, mut h1, mut h2, mut h3) = (z, z, z, z);
                four_per_word!(weighted, rest_len, word, [l0 h0] [l1 h1] [l2 h2] [l3 h3]);
                let f = _mm256_set1_pd(*c.row_scale.get_unchecked(r));
                let lo = _mm256_add_pd(_mm256_add_pd(l0, l1), _mm256_add_pd(l2, l3));
                let hi = _mm256_add_pd(_mm256_add_pd(h0, h1), _mm256_add_pd(h2, h3));
                let lo = _mm256_mul_pd(f, _mm256_add_pd(acc_l, lo));
                let hi = _mm256_mul_pd(f, _mm256_add_pd(acc_h, hi));
                let row = *c.rows.get_unchecked(r) as usize;
                _mm256_storeu_pd(out.as_mut_ptr().add(row * L + half), _mm256_add_pd(lo, hi));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::Integrator;
    use crate::test_models;

    /// Scenarios: the initial state and deterministic perturbations of it (every coefficient
    /// scaled by its own factor within ±5 %).
    fn scenarios(g: &Galerkin, count: usize) -> Vec<Vec<f64>> {
        (0..count)
            .map(|s| {
                g.initial()
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v * (1.0 + 0.05 * (((s * 31 + i * 7) % 11) as f64 / 5.0 - 1.0)))
                    .collect()
            })
            .collect()
    }

    /// Every lane equals the one-scenario prediction bit for bit, on every kernel path this
    /// CPU runs.
    fn lanes_equal_single(
        problem: &Problem,
        degree: usize,
        settings: SolverSettings,
        count: usize,
        steps: usize,
    ) {
        let detected = Galerkin::new(problem, degree, settings).unwrap();
        for path in KernelPath::ALL.into_iter().filter(|p| p.is_supported()) {
            let g = detected.clone().with_kernel_path(path).unwrap();
            lanes_equal_single_on(problem, &g, count, steps);
        }
    }

    fn lanes_equal_single_on(problem: &Problem, g: &Galerkin, count: usize, steps: usize) {
        let g = g.clone();
        let starts = scenarios(&g, count);
        let mut batch = g.batch(count).unwrap();
        for (s, x) in starts.iter().enumerate() {
            batch.set(s, x).unwrap();
        }
        g.predict_many(0, steps, &mut batch).unwrap();
        let mut ws = g.workspace();
        let mut lane = vec![0.0; g.state_len()];
        for (s, x0) in starts.iter().enumerate() {
            let mut x = x0.clone();
            g.predict(0, steps, &mut x, &mut ws, None).unwrap();
            batch.get(s, &mut lane).unwrap();
            let same = x.iter().zip(&lane).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(
                same,
                "{} ({:?}): scenario {s} of {count} differs",
                problem.system().name,
                g.kernel_path()
            );
        }
    }

    /// Each batched state-product kernel computes, in every lane, the bits of the
    /// one-scenario kernel of the same dispatch path (portable with portable, AVX2 with AVX2,
    /// AVX-512 with AVX-512), on random rows with diagonal and short rows.
    #[test]
    fn batched_product_kernels_match_their_single_paths() {
        use super::super::kernels::{self, RowsKernel};
        let m = 37usize;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // Rows with classes (shared weights), a rest of their own weights, diagonal entries
        // and short rows; each with its factor.
        let mut tensor = ClassedRows::new();
        for r in 0..23u32 {
            let mut row = Vec::new();
            for n in 0..(r as usize * 5 % 41) {
                let j = (n * 7 + r as usize) % m;
                let k = if n % 5 == 0 {
                    j
                } else {
                    (n * 11 + 3 * r as usize) % m
                };
                let w = if n % 3 == 0 { rnd() } else { 0.25 };
                row.push(((16 * j as u64) | (16 * k as u64 + 8) << 32, w));
            }
            tensor.push_row(r, 1.0 + rnd(), row);
        }
        let (classed, rest) = tensor.split();
        assert!(
            classed > 100 && rest > 50,
            "{classed} in classes, {rest} not"
        );
        let entries = &tensor.entries;
        let xa: Vec<f64> = (0..m * L).map(|_| rnd()).collect();
        let xb: Vec<f64> = (0..m * L).map(|_| rnd()).collect();
        // The records' factors (the batch kernels read factors scaled already).
        let scale: Vec<f64> = (0..m).map(|_| 1.5 + rnd()).collect();
        let scaled = |x: &[f64]| -> Vec<f64> {
            x.iter()
                .enumerate()
                .map(|(i, v)| v * scale[i / L])
                .collect()
        };
        let (sa, sb) = (scaled(&xa), scaled(&xb));
        let mut pairs: Vec<(RowsKernel, BatchKernel)> =
            vec![(kernels::rows_portable, batch_rows_portable)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                pairs.push((kernels::rows_avx2, batch_rows_avx2));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                pairs.push((kernels::rows_avx512, batch_rows_avx512));
            }
        }
        let rows = entries.rows.len();
        // Lane l's one-scenario records.
        let records = |l: usize| {
            let x: Vec<f64> = (0..m)
                .map(|i| xa[i * L + l])
                .chain((0..m).map(|i| xb[i * L + l]))
                .collect();
            let mut y = vec![0.0; m * QuadraticBlock::RECORD];
            kernels::fill_records(&[(0, 0, 1)], &x, m, &scale, &mut y);
            y
        };
        // The paired layout on AVX2: its batched kernel against its one-scenario one.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            let paired = PairedRows::new(&tensor).expect("indices < 256");
            let mut out = vec![0.0; rows * L];
            // SAFETY: j, k < m; rows 0..23 fit `out`; the features were detected.
            unsafe { batch_paired_avx2(&paired, &sa, &sb, &mut out) };
            for l in 0..L {
                let y = records(l);
                let mut sums = vec![vec![0.0; rows]; 4];
                let dst: [*mut f64; 4] = std::array::from_fn(|q| sums[q].as_mut_ptr());
                // SAFETY: basis indices < m; rows 0..23 fit; the features were detected.
                unsafe { kernels::rows_paired_avx2(&paired, &y, dst) };
                for r in 0..rows {
                    assert_eq!(
                        sums[0][r].to_bits(),
                        out[r * L + l].to_bits(),
                        "paired: row {r} lane {l}"
                    );
                }
            }
        }
        for (single, batched) in pairs {
            let mut out = vec![0.0; rows * L];
            // SAFETY: j, k < m; rows 0..23 fit `out`; the features were detected.
            unsafe { batched(&tensor, &sa, &sb, &mut out) };
            for l in 0..L {
                let y = records(l);
                // SAFETY: offsets 16 j, 16 k + 8 with j, k < m.
                let sums = unsafe { kernels::row_sums(single, &tensor, &y) };
                for r in 0..rows {
                    assert_eq!(
                        sums[r * 4].to_bits(),
                        out[r * L + l].to_bits(),
                        "row {r} lane {l}"
                    );
                }
            }
        }
    }

    #[test]
    fn truck_lanes_are_single_predictions() {
        // 11 scenarios: a full group and a padded one.
        lanes_equal_single(&test_models::truck(), 4, SolverSettings::default(), 11, 300);
    }

    #[test]
    fn cubic_and_input_products_under_rk4() {
        // Chained (cubic) state products, products of inputs, a time function; RK4's stages.
        let problem = Problem::new(test_models::truck_shaped(60)).unwrap();
        let rk4 = SolverSettings::new(Integrator::Rk4);
        lanes_equal_single(&problem, 3, rk4, 5, 60);
    }

    #[test]
    fn nonpolynomial_projection_lanes() {
        // The pseudo-spectral part runs per scenario, in the same order.
        use crate::distribution::Uniform;
        use crate::system::{Expression, Input, NonPolynomialTerm, TimeGrid};
        use test_models::{poly, states, term};
        // dy/dt = −k y + 0.1 exp(−y), k ~ U(0.5, 1.5).
        let problem = Problem::new(System {
            name: "decay-exp".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: Uniform::new(0.5, 1.5).unwrap().into(),
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![Expression {
                terms: vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])],
                nonpolynomial: vec![NonPolynomialTerm::new(
                    "0.1*exp(-y)",
                    vec![],
                    vec![0],
                    |_, _, _, x| 0.1 * (-x[0]).exp(),
                )],
            }],
            grid: TimeGrid::new(1.0, 0.01).unwrap(),
        })
        .unwrap();
        assert!(
            !Galerkin::new(&problem, 3, SolverSettings::default())
                .unwrap()
                .is_exact()
        );
        lanes_equal_single(&problem, 3, SolverSettings::default(), 3, 100);
    }

    #[test]
    fn errors_name_the_problem() {
        let g = Galerkin::new(&test_models::decay_uniform(), 2, SolverSettings::default()).unwrap();
        assert_eq!(g.batch(0).unwrap_err(), GalerkinError::EmptyBatch);
        let mut b = g.batch(2).unwrap();
        assert!(matches!(
            b.set(2, g.initial()),
            Err(GalerkinError::ScenarioOutOfRange {
                scenario: 2,
                scenarios: 2
            })
        ));
        assert!(matches!(
            b.set(0, &[1.0]),
            Err(GalerkinError::BufferLength { got: 1, .. })
        ));
        let last = g.system().grid.steps();
        assert!(matches!(
            g.predict_many(1, last, &mut b),
            Err(GalerkinError::HorizonPastEnd { .. })
        ));
    }

    #[test]
    fn a_diverging_scenario_is_named() {
        let g = Galerkin::new(&test_models::decay_uniform(), 2, SolverSettings::default()).unwrap();
        let mut b = g.batch(10).unwrap();
        let mut bad = g.initial().to_vec();
        bad[1] = f64::INFINITY;
        b.set(9, &bad).unwrap();
        match g.predict_many(0, 3, &mut b) {
            Err(GalerkinError::ScenarioDiverged { scenario, source }) => {
                assert_eq!(scenario, 9);
                assert_eq!(source.step, 1);
            }
            other => panic!("{other:?}"),
        }
    }
}
