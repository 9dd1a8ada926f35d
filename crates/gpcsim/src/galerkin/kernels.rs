//! The online kernels: one evaluation of the coefficient right-hand side, touching only the
//! nonzeros (see the [module docs](super)).

use super::offline::*;
use super::*;
use crate::system::grouping::KappaPart;

impl Galerkin {
    pub(super) fn rhs_counted<C: FlopCounter>(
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
            quadratic_products(block, x, m, &mut ws.interleaved, &mut ws.products, counter);
        }
        for chain in &self.chains {
            chain_product(chain, x, m, &mut ws.products, counter);
        }
        dx.fill(0.0);
        for group in &self.groups {
            let out = &mut dx[group.equation * m..(group.equation + 1) * m];
            // U = 1: the inner sum goes straight into the output.
            let Some(a) = &group.multiplier else {
                for member in &group.members {
                    let kappa = kappa(&member.kappa, &ws.time_values, counter);
                    add_scaled(out, member.source, kappa, x, m, &ws.products, counter);
                }
                continue;
            };
            let inner = &mut ws.inner[..group.inner_len];
            inner.fill(0.0);
            for member in &group.members {
                let kappa = kappa(&member.kappa, &ws.time_values, counter);
                add_scaled(inner, member.source, kappa, x, m, &ws.products, counter);
            }
            for (i, o) in out.iter_mut().enumerate() {
                let range = a.range(i);
                let n = range.len() as u64;
                let mut acc = 0.0;
                for (c, v) in a.index[range.clone()].iter().zip(&a.values[range]) {
                    acc += v * inner[*c as usize];
                }
                *o += acc;
                counter.add(2 * n + 1);
            }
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

#[inline]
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

#[inline]
fn add_scaled<C: FlopCounter>(
    out: &mut [f64],
    source: Source,
    kappa: f64,
    x: &[f64],
    m: usize,
    products: &[Vec<f64>],
    counter: &mut C,
) {
    match source {
        Source::One => {
            out[0] += kappa;
            counter.add(1);
        }
        Source::State(s) => {
            for (o, v) in out.iter_mut().zip(&x[s * m..(s + 1) * m]) {
                *o += kappa * v;
            }
            counter.add(2 * m as u64);
        }
        Source::Product(slot) => {
            let p = &products[slot];
            let n = out.len().min(p.len());
            for (o, v) in out[..n].iter_mut().zip(&p[..n]) {
                *o += kappa * v;
            }
            counter.add(2 * n as u64);
        }
    }
}

/// All state products of the block in one pass over the symmetric tensor.
fn quadratic_products<C: FlopCounter>(
    block: &QuadraticBlock,
    x: &[f64],
    m: usize,
    interleaved: &mut [f64],
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    const MAX_FUSED: usize = 4;
    let ns = block.involved.len();
    assert_eq!(
        interleaved.len(),
        ns * m,
        "interleaved buffer sized for the block"
    );
    for (a, &state) in block.involved.iter().enumerate() {
        for (j, v) in x[state * m..(state + 1) * m].iter().enumerate() {
            interleaved[j * ns + a] = *v;
        }
    }
    let xi = &*interleaved;
    // Squares and cross products have different kernels; both kinds are fused in one pass.
    let (mut sq, mut cr) = (block.squares.as_slice(), block.crosses.as_slice());
    while !sq.is_empty() || !cr.is_empty() {
        let (s_now, s_rest) = sq.split_at(sq.len().min(MAX_FUSED));
        let (c_now, c_rest) = cr.split_at(cr.len().min(MAX_FUSED));
        sq = s_rest;
        cr = c_rest;
        dispatch_fused(block, s_now, c_now, xi, products, counter);
    }
}

/// Calls the kernel specialised for the number of squares and of cross products.
fn dispatch_fused<C: FlopCounter>(
    block: &QuadraticBlock,
    squares: &[(usize, usize, usize)],
    crosses: &[(usize, usize, usize)],
    xi: &[f64],
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    macro_rules! arms {
        ($(($s:literal, $c:literal)),*) => {
            match (squares.len(), crosses.len()) {
                $(($s, $c) => fused_rows::<$s, $c, C>(block, squares, crosses, xi, products, counter),)*
                _ => unreachable!("chunks are at most MAX_FUSED long"),
            }
        };
    }
    arms!(
        (0, 1),
        (0, 2),
        (0, 3),
        (0, 4),
        (1, 0),
        (1, 1),
        (1, 2),
        (1, 3),
        (1, 4),
        (2, 0),
        (2, 1),
        (2, 2),
        (2, 3),
        (2, 4),
        (3, 0),
        (3, 1),
        (3, 2),
        (3, 3),
        (3, 4),
        (4, 0),
        (4, 1),
        (4, 2),
        (4, 3),
        (4, 4)
    )
}

// Index loops over the const-sized accumulators are what lets them unroll into registers.
#[allow(clippy::needless_range_loop)]
/// `S` squares and `X` cross products at once, so that the accumulators stay in registers and
/// the loops over products unroll.
fn fused_rows<const S: usize, const X: usize, C: FlopCounter>(
    block: &QuadraticBlock,
    squares: &[(usize, usize, usize)],
    crosses: &[(usize, usize, usize)],
    xi: &[f64],
    products: &mut [Vec<f64>],
    counter: &mut C,
) {
    // Squares are of local states 0, 1, .. in order (see the block's construction): square p
    // reads lane (chunk offset + p), contiguous, so the loop over p vectorises.
    let s0 = squares.first().map_or(0, |s| s.1);
    debug_assert!(squares.iter().enumerate().all(|(p, s)| s.1 == s0 + p));
    let ca: [usize; X] = std::array::from_fn(|p| crosses[p].1);
    let cb: [usize; X] = std::array::from_fn(|p| crosses[p].2);
    for (r, &row) in block.diag.rows.iter().enumerate() {
        let mut sd = [0.0f64; S];
        let mut so = [0.0f64; S];
        let mut cd = [0.0f64; X];
        let mut co = [0.0f64; X];
        let diag = block.diag.range(r);
        let off = block.off.range(r);
        let (nd, no) = (diag.len() as u64, off.len() as u64);
        for (&j, &v) in block.diag.index[diag.clone()]
            .iter()
            .zip(&block.diag.values[diag])
        {
            let j = j as usize;
            // SAFETY: offsets are j*ns with j < M and every local state index < ns (checked
            // when the block was built), and `xi` holds M*ns entries.
            unsafe {
                for p in 0..S {
                    let xa = *xi.get_unchecked(j + s0 + p);
                    sd[p] += v * xa * xa;
                }
                for p in 0..X {
                    cd[p] += v * xi.get_unchecked(j + ca[p]) * xi.get_unchecked(j + cb[p]);
                }
            }
        }
        for (&(j, k), &v) in block.off.index[off.clone()]
            .iter()
            .zip(&block.off.values[off])
        {
            let (j, k) = (j as usize, k as usize);
            // SAFETY: as above. (j,k) stands for (k,j) too: squares double at the end.
            unsafe {
                for p in 0..S {
                    so[p] += v * xi.get_unchecked(j + s0 + p) * xi.get_unchecked(k + s0 + p);
                }
                for p in 0..X {
                    co[p] += v
                        * (xi.get_unchecked(j + ca[p]) * xi.get_unchecked(k + cb[p])
                            + xi.get_unchecked(k + ca[p]) * xi.get_unchecked(j + cb[p]));
                }
            }
        }
        counter.add(S as u64 * (3 * nd + 3 * no + 2) + X as u64 * (3 * nd + 5 * no + 1));
        for p in 0..S {
            products[squares[p].0][row as usize] = sd[p] + 2.0 * so[p];
        }
        for p in 0..X {
            products[crosses[p].0][row as usize] = cd[p] + co[p];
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
