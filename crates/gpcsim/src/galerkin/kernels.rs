//! The online kernels: one evaluation of the coefficient right-hand side, touching only the
//! nonzeros (see the [module docs](super)).

use super::offline::*;
use super::sparse::{ClassedRows, PairedRows};
use super::*;
use crate::system::grouping::KappaPart;

impl Galerkin {
    /// One right-hand side; the whole evaluation is compiled twice, for AVX2+FMA (where the
    /// kernel path, resolved offline, has it) and for the baseline target. Rust never contracts
    /// a multiply and an add, so both execute the same operations.
    pub(super) fn rhs_counted<C: FlopCounter>(
        &self,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut Evaluation,
        dx: &mut [f64],
        counter: &mut C,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.path.has_avx2_fma() {
            // SAFETY: the path is only ever one the CPU supports (`KernelPath::is_supported`).
            unsafe { self.rhs_avx2(t, step, x, ws, dx, counter) };
            return;
        }
        self.rhs_body(t, step, x, ws, dx, counter);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn rhs_avx2<C: FlopCounter>(
        &self,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut Evaluation,
        dx: &mut [f64],
        counter: &mut C,
    ) {
        self.rhs_body(t, step, x, ws, dx, counter);
    }

    #[inline(always)]
    fn rhs_body<C: FlopCounter>(
        &self,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut Evaluation,
        dx: &mut [f64],
        counter: &mut C,
    ) {
        let m = self.m;
        for (v, f) in ws.time_values.iter_mut().zip(&self.system.time_functions) {
            *v = f.eval(t, step);
        }
        if let Some(block) = &self.quadratic {
            quadratic_products(self.path, block, x, m, ws, counter);
        }
        for chain in &self.chains {
            chain_product(chain, x, m, &mut ws.products, counter);
        }
        dx.fill(0.0);
        for group in &self.groups {
            let out = &mut dx[group.equation * m..(group.equation + 1) * m];
            // U = 1: the inner sum goes straight into the output.
            let Some(a) = &group.multiplier else {
                add_members(
                    out,
                    &group.members,
                    &ws.time_values,
                    x,
                    m,
                    &ws.products,
                    counter,
                );
                continue;
            };
            if let Some(col) = &group.one_column {
                // Every member is the constant 1: inner = κ e₀, so A·inner = κ A[:, 0].
                let mut k0 = 0.0;
                for member in &group.members {
                    k0 += kappa(&member.kappa, &ws.time_values, counter);
                    counter.add(1);
                }
                for (o, c) in out.iter_mut().zip(col) {
                    *o += c * k0;
                }
                counter.add(2 * out.len() as u64);
                continue;
            }
            let inner = &mut ws.inner[..group.inner_len];
            inner.fill(0.0);
            add_members(
                inner,
                &group.members,
                &ws.time_values,
                x,
                m,
                &ws.products,
                counter,
            );
            let ell = group.ell.as_ref().expect("padded with the multiplier");
            let w = ell.width;
            assert!(a.rows.len() == out.len() && ell.index.len() == w * out.len());
            let (idx, vals) = (&ell.index[..], &ell.values[..]);
            // SAFETY: index.len() = values.len() = w * out.len() (asserted) and every column
            // index is < inner_len (the multiplier's columns are B_q; padding is 0).
            unsafe {
                match w {
                    1 => ell_rows::<1>(out, idx, vals, inner),
                    2 => ell_rows::<2>(out, idx, vals, inner),
                    3 => ell_rows::<3>(out, idx, vals, inner),
                    4 => ell_rows::<4>(out, idx, vals, inner),
                    _ => ell_rows_any(w, out, idx, vals, inner),
                }
            }
            counter.add((2 * w as u64 + 1) * out.len() as u64);
        }
        if let Some(p) = &self.projection {
            self.project_nonpolynomial(p, t, step, x, ws, dx);
        }
    }

    pub(super) fn project_nonpolynomial(
        &self,
        p: &Projection,
        t: f64,
        step: usize,
        x: &[f64],
        ws: &mut Evaluation,
        dx: &mut [f64],
    ) {
        let m = self.m;
        let dims = p.rule.dims;
        for q in 0..p.rule.len() {
            let phi = &p.phi[q * m..(q + 1) * m];
            for s in 0..self.states {
                ws.node_states[s] = x[s * m..(s + 1) * m]
                    .iter()
                    .zip(phi)
                    .map(|(a, b)| a * b)
                    .sum();
            }
            ws.node_inputs
                .copy_from_slice(&p.inputs[q * dims..(q + 1) * dims]);
            for (e, rate) in self.system.rates.iter().enumerate() {
                if rate.nonpolynomial.is_empty() {
                    continue;
                }
                let v: f64 = rate
                    .nonpolynomial
                    .iter()
                    .map(|h| h.eval(t, step, &ws.node_inputs, &ws.node_states))
                    .sum();
                let w = p.rule.weights[q] * v;
                for (o, b) in dx[e * m..(e + 1) * m].iter_mut().zip(phi) {
                    *o += w * b;
                }
            }
        }
    }
}

/// `out[i] += Σ_{n<W} values[iW+n] inner[index[iW+n]]`, the sum left to right.
///
/// # Safety
/// `index` and `values` hold `W * out.len()` entries; every index is `< inner.len()`.
#[inline(always)]
unsafe fn ell_rows<const W: usize>(out: &mut [f64], index: &[u32], values: &[f64], inner: &[f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for n in i * W..(i + 1) * W {
            // SAFETY: see the function's contract.
            unsafe {
                acc +=
                    values.get_unchecked(n) * inner.get_unchecked(*index.get_unchecked(n) as usize);
            }
        }
        *o += acc;
    }
}

/// [`ell_rows`] for any width.
///
/// # Safety
/// As [`ell_rows`] with `W = w`.
#[inline(always)]
unsafe fn ell_rows_any(w: usize, out: &mut [f64], index: &[u32], values: &[f64], inner: &[f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for n in i * w..(i + 1) * w {
            // SAFETY: see the function's contract.
            unsafe {
                acc +=
                    values.get_unchecked(n) * inner.get_unchecked(*index.get_unchecked(n) as usize);
            }
        }
        *o += acc;
    }
}

#[inline(always)]
fn kappa<C: FlopCounter>(parts: &[KappaPart], time_values: &[f64], counter: &mut C) -> f64 {
    let mut k = 0.0;
    for p in parts {
        k += match p.time_function {
            Some(f) => {
                counter.add(2);
                p.coefficient * time_values[f]
            }
            None => {
                counter.add(1);
                p.coefficient
            }
        };
    }
    k
}

/// `out += Σ κ_s · source_s` over a group's members: for every element, the members' terms
/// are added one at a time in member order (the order of one pass per member, so the result
/// is that of such passes bit for bit, as the batched kernel computes it), but up to four
/// consecutive members of one length share a pass, loading and storing `out` once.
#[inline(always)]
fn add_members<C: FlopCounter>(
    out: &mut [f64],
    members: &[Member],
    time_values: &[f64],
    x: &[f64],
    m: usize,
    products: &[Vec<f64>],
    counter: &mut C,
) {
    const MAX: usize = 4;
    // The part of a member's expansion that is added: `None` for the constant 1.
    let out_len = out.len();
    let terms = |member: &Member| -> Option<&[f64]> {
        match member.source {
            Source::One => None,
            Source::State(s) => Some(&x[s * m..s * m + m.min(out_len)]),
            Source::Product(slot) => {
                let p = &products[slot];
                Some(&p[..out_len.min(p.len())])
            }
        }
    };
    let mut n = 0;
    while n < members.len() {
        let Some(first) = terms(&members[n]) else {
            out[0] += kappa(&members[n].kappa, time_values, counter);
            counter.add(1);
            n += 1;
            continue;
        };
        let len = first.len();
        let mut run: [(&[f64], f64); MAX] = [(&[], 0.0); MAX];
        let mut r = 0;
        while r < MAX && n < members.len() {
            match terms(&members[n]) {
                Some(t) if t.len() == len => {
                    run[r] = (t, kappa(&members[n].kappa, time_values, counter));
                    r += 1;
                    n += 1;
                }
                _ => break,
            }
        }
        counter.add(2 * (r * len) as u64);
        let out = &mut out[..len];
        let [(s0, k0), (s1, k1), (s2, k2), (s3, k3)] = run;
        match r {
            1 => {
                for (o, a) in out.iter_mut().zip(s0) {
                    *o += k0 * a;
                }
            }
            2 => {
                for ((o, a), b) in out.iter_mut().zip(s0).zip(s1) {
                    *o = *o + k0 * a + k1 * b;
                }
            }
            3 => {
                for (((o, a), b), c) in out.iter_mut().zip(s0).zip(s1).zip(s2) {
                    *o = *o + k0 * a + k1 * b + k2 * c;
                }
            }
            _ => {
                for ((((o, a), b), c), d) in out.iter_mut().zip(s0).zip(s1).zip(s2).zip(s3) {
                    *o = *o + k0 * a + k1 * b + k2 * c + k3 * d;
                }
            }
        }
    }
}

/// All state products of the block: per chunk of up to `LANES` products, one pass over the
/// symmetric tensor's rows (see [`QuadraticBlock`] for the record layout), in the widest SIMD
/// the kernel path has (AVX-512F, AVX2+FMA, or portable code), all executing the same
/// operations; the products land in `ws.products`.
#[inline(always)]
fn quadratic_products<C: FlopCounter>(
    path: KernelPath,
    block: &QuadraticBlock,
    x: &[f64],
    m: usize,
    ws: &mut Evaluation,
    counter: &mut C,
) {
    let Evaluation {
        interleaved,
        scratch: sums,
        products,
        ..
    } = ws;
    const L: usize = QuadraticBlock::LANES;
    const R: usize = QuadraticBlock::RECORD;
    assert!(interleaved.len() >= m * R + 8);
    assert!(block.scale.len() == m);
    const { assert!(R == 16 && L == 4, "the kernels' record layout") };
    let align = interleaved.as_ptr().align_offset(64).min(8);
    let y = &mut interleaved[align..align + m * R];
    let kernel = rows_kernel(path);
    for chunk in &block.chunks {
        let p = chunk.len();
        #[cfg(target_arch = "x86_64")]
        if p == L && path.has_avx2_fma() {
            let row = |s: usize| &x[s * m..(s + 1) * m];
            let a: [&[f64]; 4] = std::array::from_fn(|l| row(chunk[l].1));
            let b: [&[f64]; 4] = std::array::from_fn(|l| row(chunk[l].2));
            // SAFETY: the path (supported by this CPU) has AVX2; the rows hold M values and
            // `y` M records.
            unsafe { fill_records_avx2(a, b, &block.scale, y) };
        } else {
            fill_records(chunk, x, m, &block.scale, y);
        }
        #[cfg(not(target_arch = "x86_64"))]
        fill_records(chunk, x, m, &block.scale, y);
        // Lane l's row sums go straight into product l's slot; the lanes past the chunk's
        // products into the scratch row.
        assert!(sums.len() > block.max_row);
        let mut dst = [sums.as_mut_ptr(); L];
        for (d, &(slot, _, _)) in dst.iter_mut().zip(chunk) {
            let p = &mut products[slot];
            assert!(p.len() > block.max_row);
            *d = p.as_mut_ptr();
        }
        // SAFETY: every stored offset is 16 j or 16 k + 8 with j, k < M (built offline), so
        // each 8-double read lies inside `y` (M records of 16), as every basis index of the
        // paired rows is; every row is <= max_row, inside each destination (asserted), and
        // the destinations are distinct slots and the scratch; the kernel's path is
        // supported by this CPU.
        unsafe {
            match (path, &block.paired) {
                #[cfg(target_arch = "x86_64")]
                (KernelPath::Avx2Fma, Some(paired)) => rows_paired_avx2(paired, y, dst),
                _ => kernel(&block.tensor, y, dst),
            }
        }
        counter.add(p as u64 * block.flops_per_product);
    }
}

/// The two record offsets of a packed entry.
#[inline(always)]
fn unpack(w: u64) -> (usize, usize) {
    (w as u32 as usize, (w >> 32) as usize)
}

/// One chunk's records (see [`QuadraticBlock`]): the factors multiplied by `scale`, unused
/// lanes zero.
#[inline(always)]
pub(super) fn fill_records(
    chunk: &[(usize, usize, usize)],
    x: &[f64],
    m: usize,
    scale: &[f64],
    y: &mut [f64],
) {
    const L: usize = QuadraticBlock::LANES;
    const R: usize = QuadraticBlock::RECORD;
    let p = chunk.len();
    for (l, &(_, a, b)) in chunk.iter().enumerate() {
        let (xa, xb) = (&x[a * m..(a + 1) * m], &x[b * m..(b + 1) * m]);
        for (((rec, &va), &vb), &s) in y.chunks_exact_mut(R).zip(xa).zip(xb).zip(scale) {
            let (va, vb) = (va * s, vb * s);
            rec[l] = va;
            rec[L + l] = vb;
            rec[2 * L + l] = vb;
            rec[3 * L + l] = va;
        }
    }
    if p < L {
        for rec in y.chunks_exact_mut(R) {
            for q in 0..4 {
                rec[q * L + p..(q + 1) * L].fill(0.0);
            }
        }
    }
}

/// [`fill_records`] for a full chunk with AVX2: four basis indices at a time, a 4×4 transpose
/// of the factors' rows into the records' lanes, each record multiplied by its `scale`.
///
/// # Safety
/// The CPU must have AVX2; each row and `scale` hold M values and `y` M records.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fill_records_avx2(a: [&[f64]; 4], b: [&[f64]; 4], scale: &[f64], y: &mut [f64]) {
    use std::arch::x86_64::*;
    const R: usize = QuadraticBlock::RECORD;
    let m = y.len() / R;
    assert!(a.iter().chain(&b).all(|r| r.len() == m) && scale.len() == m);
    #[inline]
    #[target_feature(enable = "avx2")]
    fn transpose(r: [__m256d; 4]) -> [__m256d; 4] {
        let t0 = _mm256_unpacklo_pd(r[0], r[1]);
        let t1 = _mm256_unpackhi_pd(r[0], r[1]);
        let t2 = _mm256_unpacklo_pd(r[2], r[3]);
        let t3 = _mm256_unpackhi_pd(r[2], r[3]);
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }
    let yp = y.as_mut_ptr();
    let mut j = 0;
    // SAFETY (whole block): j + 4 <= m for the loads, records j..j+4 < m for the stores.
    unsafe {
        while j + 4 <= m {
            let ra = transpose(a.map(|r| _mm256_loadu_pd(r.as_ptr().add(j))));
            let rb = transpose(b.map(|r| _mm256_loadu_pd(r.as_ptr().add(j))));
            for q in 0..4 {
                let s = _mm256_set1_pd(*scale.get_unchecked(j + q));
                let (ra, rb) = (_mm256_mul_pd(ra[q], s), _mm256_mul_pd(rb[q], s));
                let rec = yp.add((j + q) * R);
                _mm256_storeu_pd(rec, ra);
                _mm256_storeu_pd(rec.add(4), rb);
                _mm256_storeu_pd(rec.add(8), rb);
                _mm256_storeu_pd(rec.add(12), ra);
            }
            j += 4;
        }
        while j < m {
            let rec = yp.add(j * R);
            let s = scale[j];
            for l in 0..4 {
                let (va, vb) = (a[l][j] * s, b[l][j] * s);
                *rec.add(l) = va;
                *rec.add(4 + l) = vb;
                *rec.add(8 + l) = vb;
                *rec.add(12 + l) = va;
            }
            j += 1;
        }
    }
}

pub(super) type RowsKernel = unsafe fn(&ClassedRows, &[f64], [*mut f64; 4]);

/// The state-product kernel of `path`.
fn rows_kernel(path: KernelPath) -> RowsKernel {
    match path {
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => rows_avx512,
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2Fma => rows_avx2,
        _ => rows_portable,
    }
}

/// Portable kernel: the same operations as the SIMD ones (per class four accumulators of 8
/// lanes, weighted once; the rest in four more, weighted per entry; the row's factor last),
/// multiply and add unfused.
///
/// # Safety
/// The entries' offsets must address 8 doubles inside `y`; `dst[l]` is valid for writes at
/// every stored row index (lane `l` of row `i` is written at `dst[l] + i`), and no two
/// destinations overlap.
pub(super) unsafe fn rows_portable(c: &ClassedRows, y: &[f64], dst: [*mut f64; 4]) {
    let e = &c.entries;
    for r in 0..e.rows.len() {
        let mut acc = [0.0f64; 8];
        let mut start = e.row_start[r] as usize;
        for q in c.classes(r) {
            let end = c.class_end[q] as usize;
            let mut t = [[0.0f64; 8]; 4];
            for (n, &w) in e.index[start..end].iter().enumerate() {
                let (j, k) = unpack(w);
                let (a, b) = (&y[j..j + 8], &y[k..k + 8]);
                let t = &mut t[n % 4];
                for l in 0..8 {
                    t[l] += a[l] * b[l];
                }
            }
            let w = c.class_weight[q];
            for l in 0..8 {
                acc[l] += w * ((t[0][l] + t[1][l]) + (t[2][l] + t[3][l]));
            }
            start = end;
        }
        let end = e.row_start[r + 1] as usize;
        let mut t = [[0.0f64; 8]; 4];
        for (n, (&w, &v)) in e.index[start..end]
            .iter()
            .zip(&e.values[start..end])
            .enumerate()
        {
            let (j, k) = unpack(w);
            let (a, b) = (&y[j..j + 8], &y[k..k + 8]);
            let t = &mut t[n % 4];
            for l in 0..8 {
                t[l] += v * (a[l] * b[l]);
            }
        }
        let s = c.row_scale[r];
        let total: [f64; 8] =
            std::array::from_fn(|l| s * (acc[l] + ((t[0][l] + t[1][l]) + (t[2][l] + t[3][l]))));
        let row = e.rows[r] as usize;
        for (l, d) in dst.iter().enumerate() {
            // SAFETY: see the function's contract.
            unsafe { *d.add(row) = total[l] + total[l + 4] };
        }
    }
}

/// AVX2+FMA kernel: each 8-lane half as two registers.
///
/// # Safety
/// As [`rows_portable`], and the CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn rows_avx2(c: &ClassedRows, y: &[f64], dst: [*mut f64; 4]) {
    use std::arch::x86_64::*;
    let e = &c.entries;
    let yp = y.as_ptr();
    let idx = e.index.as_ptr();
    let val = e.values.as_ptr();
    for r in 0..e.rows.len() {
        let z = _mm256_setzero_pd();
        let (mut acc_l, mut acc_h) = (z, z);
        let mut s = e.row_start[r] as usize;
        // SAFETY (whole block): offsets and ranges checked offline, see the caller.
        unsafe {
            macro_rules! class_entry {
                ($lo:ident, $hi:ident, $n:expr) => {{
                    let (j, k) = unpack(*idx.add($n));
                    $lo = _mm256_fmadd_pd(
                        _mm256_loadu_pd(yp.add(j)),
                        _mm256_loadu_pd(yp.add(k)),
                        $lo,
                    );
                    $hi = _mm256_fmadd_pd(
                        _mm256_loadu_pd(yp.add(j + 4)),
                        _mm256_loadu_pd(yp.add(k + 4)),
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
                    let (j, k) = unpack(*idx.add($n));
                    let v = _mm256_set1_pd(*val.add($n));
                    let tl = _mm256_mul_pd(_mm256_loadu_pd(yp.add(j)), _mm256_loadu_pd(yp.add(k)));
                    let th = _mm256_mul_pd(
                        _mm256_loadu_pd(yp.add(j + 4)),
                        _mm256_loadu_pd(yp.add(k + 4)),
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
            store_lanes(
                _mm256_add_pd(lo, hi),
                dst,
                *e.rows.get_unchecked(r) as usize,
            );
        }
    }
}

/// AVX2+FMA kernel of the [`PairedRows`] layout: a pair loads its shared half `Y[j][0..8]`
/// once for both entries; per class, its pairs (two to a word) and its singles (four to a
/// word) go into four accumulators per record half as the layout prescribes, are summed
/// `(t₀ + t₁) + (t₂ + t₃)` and weighted once; the rest as in [`rows_avx2`]; the row's factor
/// last. The same fused multiply-adds as [`rows_avx2`] (one per entry and half), in another
/// order.
///
/// # Safety
/// Every basis index of `c` is `< M` with `y` of `M` records; `dst` as for [`rows_portable`];
/// the CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn rows_paired_avx2(c: &PairedRows, y: &[f64], dst: [*mut f64; 4]) {
    use std::arch::x86_64::*;
    const R: usize = QuadraticBlock::RECORD;
    let yp = y.as_ptr();
    let mut word = c.words.as_ptr();
    let mut rest = c.rest_values.as_ptr();
    let mut q = 0;
    let z = _mm256_setzero_pd();
    // Record offset of byte `b` of word `w`.
    macro_rules! at {
        ($w:expr, $b:expr) => {
            (($w >> (8 * $b)) & 0xff) as usize * R
        };
    }
    // SAFETY (whole block): the words, classes and rest values are read as the layout built
    // them (every count matches its words); basis indices < M, see the contract.
    unsafe {
        macro_rules! single {
            ($lo:ident, $hi:ident, $w:expr, $e:expr) => {{
                let j = yp.add(at!($w, 2 * $e));
                let k = yp.add(at!($w, 2 * $e + 1) + 8);
                $lo = _mm256_fmadd_pd(_mm256_loadu_pd(j), _mm256_loadu_pd(k), $lo);
                $hi = _mm256_fmadd_pd(_mm256_loadu_pd(j.add(4)), _mm256_loadu_pd(k.add(4)), $hi);
            }};
        }
        macro_rules! pair {
            ($l0:ident, $h0:ident, $l1:ident, $h1:ident, $w:expr, $t:expr) => {{
                let j = yp.add(at!($w, 3 * $t));
                let (jl, jh) = (_mm256_loadu_pd(j), _mm256_loadu_pd(j.add(4)));
                let k1 = yp.add(at!($w, 3 * $t + 1) + 8);
                let k2 = yp.add(at!($w, 3 * $t + 2) + 8);
                $l0 = _mm256_fmadd_pd(jl, _mm256_loadu_pd(k1), $l0);
                $h0 = _mm256_fmadd_pd(jh, _mm256_loadu_pd(k1.add(4)), $h0);
                $l1 = _mm256_fmadd_pd(jl, _mm256_loadu_pd(k2), $l1);
                $h1 = _mm256_fmadd_pd(jh, _mm256_loadu_pd(k2.add(4)), $h1);
            }};
        }
        macro_rules! weighted {
            ($lo:ident, $hi:ident, $w:expr, $e:expr) => {{
                let j = yp.add(at!($w, 2 * $e));
                let k = yp.add(at!($w, 2 * $e + 1) + 8);
                let v = _mm256_set1_pd(*rest);
                rest = rest.add(1);
                let tl = _mm256_mul_pd(_mm256_loadu_pd(j), _mm256_loadu_pd(k));
                let th = _mm256_mul_pd(_mm256_loadu_pd(j.add(4)), _mm256_loadu_pd(k.add(4)));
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
            store_lanes(
                _mm256_add_pd(lo, hi),
                dst,
                *c.rows.get_unchecked(r) as usize,
            );
        }
    }
}

/// Lane `l` of `sums` to `dst[l] + row`.
///
/// # Safety
/// As the kernels' `dst`; the CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx")]
unsafe fn store_lanes(sums: std::arch::x86_64::__m256d, dst: [*mut f64; 4], row: usize) {
    use std::arch::x86_64::*;
    let (lo, hi) = (
        _mm256_castpd256_pd128(sums),
        _mm256_extractf128_pd::<1>(sums),
    );
    // SAFETY: see the function's contract.
    unsafe {
        _mm_storel_pd(dst[0].add(row), lo);
        _mm_storeh_pd(dst[1].add(row), lo);
        _mm_storel_pd(dst[2].add(row), hi);
        _mm_storeh_pd(dst[3].add(row), hi);
    }
}

/// AVX-512F kernel: one record half per register.
///
/// # Safety
/// As [`rows_portable`], and the CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn rows_avx512(c: &ClassedRows, y: &[f64], dst: [*mut f64; 4]) {
    use std::arch::x86_64::*;
    let e = &c.entries;
    let yp = y.as_ptr();
    let idx = e.index.as_ptr();
    let val = e.values.as_ptr();
    for r in 0..e.rows.len() {
        let z = _mm512_setzero_pd();
        let mut acc = z;
        let mut s = e.row_start[r] as usize;
        // SAFETY (whole block): offsets and ranges checked offline, see the caller.
        unsafe {
            macro_rules! class_entry {
                ($t:ident, $n:expr) => {{
                    let (j, k) = unpack(*idx.add($n));
                    $t =
                        _mm512_fmadd_pd(_mm512_loadu_pd(yp.add(j)), _mm512_loadu_pd(yp.add(k)), $t);
                }};
            }
            for q in c.classes(r) {
                let end = *c.class_end.get_unchecked(q) as usize;
                let (mut t0, mut t1, mut t2, mut t3) = (z, z, z, z);
                let mut n = s;
                while n + 4 <= end {
                    class_entry!(t0, n);
                    class_entry!(t1, n + 1);
                    class_entry!(t2, n + 2);
                    class_entry!(t3, n + 3);
                    n += 4;
                }
                if n < end {
                    class_entry!(t0, n);
                }
                if n + 1 < end {
                    class_entry!(t1, n + 1);
                }
                if n + 2 < end {
                    class_entry!(t2, n + 2);
                }
                let t = _mm512_add_pd(_mm512_add_pd(t0, t1), _mm512_add_pd(t2, t3));
                acc = _mm512_fmadd_pd(_mm512_set1_pd(*c.class_weight.get_unchecked(q)), t, acc);
                s = end;
            }
            let end = e.row_start[r + 1] as usize;
            let (mut a0, mut a1, mut a2, mut a3) = (z, z, z, z);
            macro_rules! entry {
                ($acc:ident, $n:expr) => {{
                    let (j, k) = unpack(*idx.add($n));
                    let v = _mm512_set1_pd(*val.add($n));
                    let t = _mm512_mul_pd(_mm512_loadu_pd(yp.add(j)), _mm512_loadu_pd(yp.add(k)));
                    $acc = _mm512_fmadd_pd(v, t, $acc);
                }};
            }
            let mut n = s;
            while n + 4 <= end {
                entry!(a0, n);
                entry!(a1, n + 1);
                entry!(a2, n + 2);
                entry!(a3, n + 3);
                n += 4;
            }
            if n < end {
                entry!(a0, n);
            }
            if n + 1 < end {
                entry!(a1, n + 1);
            }
            if n + 2 < end {
                entry!(a2, n + 2);
            }
            let rest = _mm512_add_pd(_mm512_add_pd(a0, a1), _mm512_add_pd(a2, a3));
            let f = _mm512_set1_pd(*c.row_scale.get_unchecked(r));
            let total = _mm512_mul_pd(f, _mm512_add_pd(acc, rest));
            let lo = _mm512_castpd512_pd256(total);
            let hi = _mm512_extractf64x4_pd::<1>(total);
            store_lanes(
                _mm256_add_pd(lo, hi),
                dst,
                *e.rows.get_unchecked(r) as usize,
            );
        }
    }
}

fn chain_product<C: FlopCounter>(
    chain: &ChainProduct,
    x: &[f64],
    m: usize,
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    let xs = &x[chain.state * m..(chain.state + 1) * m];
    let mut out = std::mem::take(&mut products[chain.slot]);
    {
        let left = &products[chain.left];
        for (r, &row) in chain.entries.rows.iter().enumerate() {
            let range = chain.entries.range(r);
            let n = range.len() as u64;
            let mut acc = 0.0;
            for (&(j, k), &v) in chain.entries.index[range.clone()]
                .iter()
                .zip(&chain.entries.values[range])
            {
                acc += v * left[j as usize] * xs[k as usize];
            }
            out[row as usize] = acc;
            counter.add(3 * n);
        }
    }
    products[chain.slot] = out;
}

/// `kernel`'s row sums as 4 per stored row (lane after lane), for tests.
///
/// # Safety
/// The entries' offsets must address 8 doubles inside `y`; the CPU runs `kernel`.
#[cfg(test)]
pub(super) unsafe fn row_sums(kernel: RowsKernel, c: &ClassedRows, y: &[f64]) -> Vec<f64> {
    let len = c
        .entries
        .rows
        .iter()
        .map(|&r| r as usize + 1)
        .max()
        .unwrap_or(0);
    let mut out = vec![vec![0.0; len]; 4];
    let dst: [*mut f64; 4] = std::array::from_fn(|l| out[l].as_mut_ptr());
    // SAFETY: every row is < len; the four buffers are distinct.
    unsafe { kernel(c, y, dst) };
    c.entries
        .rows
        .iter()
        .flat_map(|&r| (0..4).map(move |l| (r, l)))
        .map(|(r, l)| out[l][r as usize])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two kernel paths' predictions agree to this, relative to the largest coefficient of
    /// the state: they differ only where a multiply-add is fused and, on AVX2+FMA, in the order
    /// a class's entries are summed (half an ulp of one term per state-product entry and step,
    /// in sums of thousands of terms that mostly cancel), so a few thousand ε (10⁻¹²) bounds
    /// 300 steps of a stable system (measured with the fusing alone: 5 · 10⁻²²).
    const PATHS_AGREE: f64 = 1e-12;

    /// Every kernel path this CPU runs predicts the truck (degree 4: the fused state-product
    /// block, padded multipliers, one-column groups) and a model with chained products, input
    /// products and RK4 to rounding of the portable path; unsupported paths are refused.
    #[test]
    fn every_kernel_path_predicts_what_the_portable_one_does() {
        use crate::integrate::Integrator;
        let cases = [
            (
                crate::test_models::truck(),
                4,
                SolverSettings::default(),
                300,
            ),
            (
                Problem::new(crate::test_models::truck_shaped(60)).unwrap(),
                3,
                SolverSettings::new(Integrator::Rk4),
                60,
            ),
        ];
        for (problem, degree, settings, steps) in cases {
            let detected = Galerkin::new(&problem, degree, settings).unwrap();
            assert!(detected.kernel_path().is_supported());
            let portable = detected
                .clone()
                .with_kernel_path(KernelPath::Portable)
                .unwrap();
            let mut reference = portable.initial().to_vec();
            portable
                .predict(0, steps, &mut reference, &mut portable.workspace(), None)
                .unwrap();
            let scale = reference.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for path in KernelPath::ALL {
                let Ok(g) = detected.clone().with_kernel_path(path) else {
                    assert!(!path.is_supported());
                    assert_eq!(
                        detected.clone().with_kernel_path(path).unwrap_err(),
                        GalerkinError::UnsupportedKernelPath { path }
                    );
                    continue;
                };
                assert_eq!(g.kernel_path(), path);
                let mut x = g.initial().to_vec();
                g.predict(0, steps, &mut x, &mut g.workspace(), None)
                    .unwrap();
                let worst = x
                    .iter()
                    .zip(&reference)
                    .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
                assert!(
                    worst <= PATHS_AGREE * scale,
                    "{}, {path:?}: differs by {worst:e} of {scale:e}",
                    problem.system().name
                );
                // The same operations on every path: the counted FLOPs do not depend on it.
                assert_eq!(g.flops_per_rhs(), portable.flops_per_rhs());
            }
        }
    }

    /// Every dispatch path of the quadratic rows computes the same sums (to rounding: the SIMD
    /// paths fuse the multiply-add), on rows with classes (weights repeated, some a few ulps
    /// apart), a rest and a factor.
    #[test]
    fn quadratic_row_kernels_agree() {
        let m = 37usize;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let y: Vec<f64> = (0..m * QuadraticBlock::RECORD).map(|_| rnd()).collect();
        let mut tensor = ClassedRows::new();
        let shared = [0.5, 0.25, 1.0 / 6.0];
        for r in 0..23u32 {
            let mut row = Vec::new();
            for n in 0..(r as usize * 5 % 41) {
                let j = ((n * 7 + r as usize) % m) as u64 * 16;
                let k = ((n * 11 + 3 * r as usize) % m) as u64 * 16 + 8;
                // Mostly shared weights (one ulp apart every third time), some of their own.
                let w = match n % 4 {
                    3 => rnd(),
                    i => shared[i % 3] * if n % 3 == 0 { 1.0 + f64::EPSILON } else { 1.0 },
                };
                row.push((j | k << 32, w));
            }
            tensor.push_row(r, 1.0 + rnd(), row);
        }
        let (classed, rest) = tensor.split();
        assert!(
            classed > 100 && rest > 50,
            "{classed} in classes, {rest} not"
        );
        let entries = &tensor.entries;
        let rows = entries.rows.len();
        // SAFETY: offsets are 16 j and 16 k + 8 with j, k < m.
        let reference = unsafe { row_sums(rows_portable, &tensor, &y) };
        // Straight from the definition: every entry weighted by its stored value.
        for r in 0..rows {
            for l in 0..4 {
                let mut s = 0.0;
                for n in entries.range(r) {
                    let (j, k) = unpack(entries.index[n]);
                    let v = entries.values[n];
                    s += v * (y[j + l] * y[k + l] + y[j + 4 + l] * y[k + 4 + l]);
                }
                let s = tensor.row_scale[r] * s;
                assert!((s - reference[r * 4 + l]).abs() < 1e-13, "row {r} lane {l}");
            }
        }
        #[cfg(target_arch = "x86_64")]
        {
            let mut paths: Vec<RowsKernel> = Vec::new();
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                paths.push(rows_avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(rows_avx512);
            }
            for kernel in paths {
                // SAFETY: as above; the features were detected.
                let out = unsafe { row_sums(kernel, &tensor, &y) };
                for (a, b) in out.iter().zip(&reference) {
                    assert!((a - b).abs() < 1e-13, "{a} vs {b}");
                }
            }
            // The paired layout (the same rows as pairs and singles) on AVX2: it takes an entry
            // (j, k) as (k, j) where that pairs it, which needs records of the form
            // [a | b | b | a] (as `fill_records` writes them).
            let records: Vec<f64> = y
                .chunks_exact(QuadraticBlock::RECORD)
                .flat_map(|r| [&r[..4], &r[4..8], &r[4..8], &r[..4]].concat())
                .collect();
            // SAFETY: offsets are 16 j and 16 k + 8 with j, k < m.
            let reference = unsafe { row_sums(rows_portable, &tensor, &records) };
            let paired = PairedRows::new(&tensor).expect("indices < 256");
            assert!(paired.class_len.iter().any(|&(p, _)| p % 2 == 1));
            assert!(paired.class_len.iter().any(|&(p, _)| p >= 2));
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                let len = rows;
                let mut out = vec![vec![0.0; len]; 4];
                let dst: [*mut f64; 4] = std::array::from_fn(|l| out[l].as_mut_ptr());
                // SAFETY: basis indices < m; rows 0..23 fit; the features were detected.
                unsafe { rows_paired_avx2(&paired, &records, dst) };
                for r in 0..rows {
                    for l in 0..4 {
                        let (a, b) = (out[l][r], reference[r * 4 + l]);
                        assert!((a - b).abs() < 1e-13, "row {r} lane {l}: {a} vs {b}");
                    }
                }
            }
        }
    }
}
