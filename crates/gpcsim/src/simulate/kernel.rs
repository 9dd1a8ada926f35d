//! The batch kernel: buffers, the compiled right-hand side over the lanes, and the time loop.

use super::plan::{BatchPlan, Op, Row, Target};
use crate::integrate::{Real, Stages, explicit_step};

/// All buffers of a batch of up to `capacity` lanes; rows of `lanes` values.
#[derive(Debug, Clone)]
pub(super) struct Buffers<T> {
    pub(super) x: Vec<T>,
    /// The integrator's stage buffers.
    stages: Stages<T>,
    /// Input monomials `U_u`.
    u: Vec<T>,
    /// Weight rows `W = κ U`.
    w: Vec<T>,
    /// Table monomials, then a row of ones.
    mono: Vec<T>,
    tmp: Vec<T>,
    /// Kappas at each stage time `t_k + cᵢ Δt`.
    kappa: Vec<Vec<f64>>,
    tf: Vec<f64>,
    np_inputs: Vec<f64>,
    np_states: Vec<f64>,
}

impl<T: Real> Buffers<T> {
    pub(super) fn new(plan: &BatchPlan, capacity: usize) -> Self {
        let z = T::from_f64(0.0);
        let n = plan.states() * capacity;
        let tableau = plan.settings.integrator.tableau();
        let kappas = plan.kappa_const.len();
        Self {
            x: vec![z; n],
            stages: Stages::new(tableau, n),
            u: vec![z; plan.input_monomials.len() * capacity],
            w: vec![z; plan.weights.len() * capacity],
            mono: vec![z; (plan.monomials + 1) * capacity],
            tmp: vec![z; capacity],
            kappa: (0..tableau.stages()).map(|_| vec![0.0; kappas]).collect(),
            tf: vec![0.0; plan.time_functions.len()],
            np_inputs: vec![0.0; plan.inputs],
            np_states: vec![0.0; plan.states()],
        }
    }

    /// Initial states, input monomials and the row of ones of `lanes` lanes.
    pub(super) fn load(&mut self, plan: &BatchPlan, inputs: &[f64], lanes: usize) {
        for l in 0..lanes {
            for (j, v) in self.np_inputs.iter_mut().enumerate() {
                *v = inputs[j * lanes + l];
            }
            for (s, e) in plan.initial.iter().enumerate() {
                let v = e.eval(&plan.time_functions, 0.0, 0, &self.np_inputs, &[]);
                self.x[s * lanes + l] = T::from_f64(v);
            }
            for (i, m) in plan.input_monomials.iter().enumerate() {
                self.u[i * lanes + l] = T::from_f64(m.eval(&self.np_inputs));
            }
            for (i, &(kappa, u)) in plan.weights.iter().enumerate() {
                let v = plan.kappa_const[kappa] * plan.input_monomials[u].eval(&self.np_inputs);
                self.w[i * lanes + l] = T::from_f64(v);
            }
        }
        let ones = plan.monomials * lanes;
        self.mono[ones..ones + lanes].fill(T::from_f64(1.0));
    }

    /// The kappas at the stage times of step `k`.
    pub(super) fn kappas(&mut self, plan: &BatchPlan, k: usize) {
        let t = plan.grid.time(k);
        let dt = plan.grid.dt();
        let tableau = plan.settings.integrator.tableau();
        for (kappa, &c) in self.kappa.iter_mut().zip(tableau.c) {
            let tt = t + c * dt;
            for &m in &plan.used_time_functions {
                self.tf[m] = plan.time_functions[m].eval(tt, k);
            }
            kappa.copy_from_slice(&plan.kappa_const);
            for tc in &plan.kappa_timed {
                kappa[tc.kappa] += tc.coefficient * self.tf[tc.time_function];
            }
        }
    }
}

#[inline(always)]
fn row<T>(v: &[T], r: usize, lanes: usize) -> &[T] {
    &v[r * lanes..(r + 1) * lanes]
}

#[inline(always)]
fn row_mut<T>(v: &mut [T], r: usize, lanes: usize) -> &mut [T] {
    &mut v[r * lanes..(r + 1) * lanes]
}

#[inline(always)]
fn src<'a, T>(r: Row, x: &'a [T], mono: &'a [T], lanes: usize) -> &'a [T] {
    match r {
        Row::State(s) => row(x, s, lanes),
        Row::Mono(m) => row(mono, m, lanes),
    }
}

/// Rows `i < N` of `d` (`N` rows of equal length) `= a_i * v_i`.
#[inline(always)]
fn mono_n<T: Real, const N: usize>(d: &mut [T], a: [&[T]; N], v: [&[T]; N]) {
    let len = d.len() / N;
    let a = a.map(|r| &r[..len]);
    let v = v.map(|r| &r[..len]);
    let mut rows = d.chunks_exact_mut(len);
    let mut out: [&mut [T]; N] = std::array::from_fn(|_| rows.next().unwrap_or_default());
    for r in out.iter_mut() {
        *r = &mut std::mem::take(r)[..len];
    }
    for l in 0..len {
        for i in 0..N {
            out[i][l] = a[i][l] * v[i][l];
        }
    }
}

/// `t (=|+=) Σ_{i<N} k_i s_i`, left to right.
#[inline(always)]
fn sum_n<T: Real, const N: usize>(t: &mut [T], add: bool, k: [T; N], s: [&[T]; N]) {
    let len = t.len();
    let s = s.map(|r| &r[..len]);
    if add {
        for l in 0..len {
            let mut v = t[l];
            for i in 0..N {
                v = v + k[i] * s[i][l];
            }
            t[l] = v;
        }
    } else {
        for l in 0..len {
            let mut v = k[0] * s[0][l];
            for i in 1..N {
                v = v + k[i] * s[i][l];
            }
            t[l] = v;
        }
    }
}

/// `t (=|+=) Σ_{i<N} w_i s_i`, left to right.
#[inline(always)]
fn wsum_n<T: Real, const N: usize>(t: &mut [T], add: bool, w: [&[T]; N], s: [&[T]; N]) {
    let len = t.len();
    let s = s.map(|r| &r[..len]);
    let w = w.map(|r| &r[..len]);
    if add {
        for l in 0..len {
            let mut v = t[l];
            for i in 0..N {
                v = v + w[i][l] * s[i][l];
            }
            t[l] = v;
        }
    } else {
        for l in 0..len {
            let mut v = w[0][l] * s[0][l];
            for i in 1..N {
                v = v + w[i][l] * s[i][l];
            }
            t[l] = v;
        }
    }
}

/// `t (=|+=) Σ_{i<N} u_i (k_i s_i)`, left to right.
#[inline(always)]
fn scaled_n<T: Real, const N: usize>(
    t: &mut [T],
    add: bool,
    u: [&[T]; N],
    k: [T; N],
    s: [&[T]; N],
) {
    let len = t.len();
    let s = s.map(|r| &r[..len]);
    let u = u.map(|r| &r[..len]);
    if add {
        for l in 0..len {
            let mut v = t[l];
            for i in 0..N {
                v = v + u[i][l] * (k[i] * s[i][l]);
            }
            t[l] = v;
        }
    } else {
        for l in 0..len {
            let mut v = u[0][l] * (k[0] * s[0][l]);
            for i in 1..N {
                v = v + u[i][l] * (k[i] * s[i][l]);
            }
            t[l] = v;
        }
    }
}

/// The polynomial part of `f(t, x)` of every lane into `out`, then the non-polynomial terms.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rhs<T: Real>(
    plan: &BatchPlan,
    lanes: usize,
    t: f64,
    k: usize,
    kappa: &[f64],
    x: &[T],
    inputs: &[f64],
    b: &mut Kernel<'_, T>,
    out: &mut [T],
) {
    let kv = |i: usize| T::from_f64(kappa[i]);
    for op in &plan.program {
        match op {
            Op::Mono { dst, steps } => {
                let (done, rest) = b.mono.split_at_mut(dst * lanes);
                let d = &mut rest[..steps.len() * lanes];
                let a = |i: usize| match steps[i].0 {
                    Row::State(s) => row(x, s, lanes),
                    Row::Mono(m) => row(done, m, lanes),
                };
                let v = |i: usize| row(x, steps[i].1, lanes);
                match steps.len() {
                    1 => mono_n::<T, 1>(d, [a(0)], [v(0)]),
                    2 => mono_n::<T, 2>(d, [a(0), a(1)], [v(0), v(1)]),
                    3 => mono_n::<T, 3>(d, [a(0), a(1), a(2)], [v(0), v(1), v(2)]),
                    _ => mono_n::<T, 4>(d, [a(0), a(1), a(2), a(3)], [v(0), v(1), v(2), v(3)]),
                }
            }
            Op::Sum { target, add, terms } => {
                let mono = &*b.mono;
                let t = match *target {
                    Target::Rate(e) => row_mut(out, e, lanes),
                    Target::Tmp => &mut b.tmp[..lanes],
                };
                let ks = |n: usize| terms[n].0;
                let ss = |n: usize| src(terms[n].1, x, mono, lanes);
                match terms.len() {
                    1 => sum_n::<T, 1>(t, *add, [kv(ks(0))], [ss(0)]),
                    2 => sum_n::<T, 2>(t, *add, [kv(ks(0)), kv(ks(1))], [ss(0), ss(1)]),
                    3 => sum_n::<T, 3>(
                        t,
                        *add,
                        [kv(ks(0)), kv(ks(1)), kv(ks(2))],
                        [ss(0), ss(1), ss(2)],
                    ),
                    _ => sum_n::<T, 4>(
                        t,
                        *add,
                        [kv(ks(0)), kv(ks(1)), kv(ks(2)), kv(ks(3))],
                        [ss(0), ss(1), ss(2), ss(3)],
                    ),
                }
            }
            Op::Weighted {
                equation,
                add,
                terms,
            } => {
                let mono = &*b.mono;
                let t = row_mut(out, *equation, lanes);
                let ws = |n: usize| row(b.w, terms[n].0, lanes);
                let ss = |n: usize| src(terms[n].1, x, mono, lanes);
                match terms.len() {
                    1 => wsum_n::<T, 1>(t, *add, [ws(0)], [ss(0)]),
                    2 => wsum_n::<T, 2>(t, *add, [ws(0), ws(1)], [ss(0), ss(1)]),
                    3 => wsum_n::<T, 3>(t, *add, [ws(0), ws(1), ws(2)], [ss(0), ss(1), ss(2)]),
                    _ => wsum_n::<T, 4>(
                        t,
                        *add,
                        [ws(0), ws(1), ws(2), ws(3)],
                        [ss(0), ss(1), ss(2), ss(3)],
                    ),
                }
            }
            Op::Scaled {
                equation,
                add,
                terms,
            } => {
                let mono = &*b.mono;
                let t = row_mut(out, *equation, lanes);
                let us = |n: usize| row(b.u, terms[n].0, lanes);
                let ks = |n: usize| kv(terms[n].1);
                let ss = |n: usize| src(terms[n].2, x, mono, lanes);
                match terms.len() {
                    1 => scaled_n::<T, 1>(t, *add, [us(0)], [ks(0)], [ss(0)]),
                    2 => scaled_n::<T, 2>(t, *add, [us(0), us(1)], [ks(0), ks(1)], [ss(0), ss(1)]),
                    3 => scaled_n::<T, 3>(
                        t,
                        *add,
                        [us(0), us(1), us(2)],
                        [ks(0), ks(1), ks(2)],
                        [ss(0), ss(1), ss(2)],
                    ),
                    _ => scaled_n::<T, 4>(
                        t,
                        *add,
                        [us(0), us(1), us(2), us(3)],
                        [ks(0), ks(1), ks(2), ks(3)],
                        [ss(0), ss(1), ss(2), ss(3)],
                    ),
                }
            }
            Op::Apply {
                equation,
                add,
                input,
            } => {
                let t = row_mut(out, *equation, lanes);
                let u = row(b.u, *input, lanes);
                let tmp = &b.tmp[..lanes];
                if *add {
                    for ((o, &u), &v) in t.iter_mut().zip(u).zip(tmp) {
                        *o = *o + u * v;
                    }
                } else {
                    for ((o, &u), &v) in t.iter_mut().zip(u).zip(tmp) {
                        *o = u * v;
                    }
                }
            }
            Op::Zero { equation } => row_mut(out, *equation, lanes).fill(T::from_f64(0.0)),
        }
    }
    if !plan.nonpolynomial.is_empty() {
        for l in 0..lanes {
            for (j, v) in b.np_inputs.iter_mut().enumerate() {
                *v = inputs[j * lanes + l];
            }
            for (s, v) in b.np_states.iter_mut().enumerate() {
                *v = x[s * lanes + l].to_f64();
            }
            for (e, h) in &plan.nonpolynomial {
                let r = &mut out[e * lanes + l];
                *r = *r + T::from_f64(h.eval(t, k, b.np_inputs, b.np_states));
            }
        }
    }
}

/// The buffers [`rhs`] works in, borrowed apart from the state and rate buffers.
struct Kernel<'a, T> {
    u: &'a [T],
    w: &'a [T],
    mono: &'a mut [T],
    tmp: &'a mut [T],
    np_inputs: &'a mut [f64],
    np_states: &'a mut [f64],
}

/// One time step from `t_k` of `lanes` lanes, in place in `b.x`; the kappas of step `k` must be
/// in `b.kappa`. Returns whether any new state is non-finite.
#[inline(always)]
pub(super) fn step<T: Real>(
    plan: &BatchPlan,
    lanes: usize,
    k: usize,
    b: &mut Buffers<T>,
    inputs: &[f64],
) -> bool {
    let len = plan.states() * lanes;
    let Buffers {
        x,
        stages,
        u,
        w,
        mono,
        tmp,
        kappa,
        np_inputs,
        np_states,
        ..
    } = b;
    let mut kern = Kernel {
        u: &u[..],
        w: &w[..],
        mono: &mut mono[..],
        tmp: &mut tmp[..],
        np_inputs: &mut np_inputs[..],
        np_states: &mut np_states[..],
    };
    explicit_step(
        plan.settings.integrator.tableau(),
        plan.grid.time(k),
        plan.grid.dt(),
        &mut x[..len],
        stages,
        // Inlined so that the right-hand side is compiled with the dispatching caller's target
        // features (AVX2): as a separate closure it ran in baseline SSE2.
        #[inline(always)]
        |stage, t, y, out| rhs(plan, lanes, t, k, &kappa[stage], y, inputs, &mut kern, out),
    )
}

/// Steps `1..=steps`, observing recorded ones; `Err(k)` at the first step with a non-finite state.
#[inline(always)]
fn integrate(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    let len = plan.states() * lanes;
    let steps = plan.grid.steps();
    for k in 0..steps {
        b.kappas(plan, k);
        if step(plan, lanes, k, b, inputs) {
            return Err(k + 1);
        }
        if plan.settings.is_recorded(k + 1, steps) {
            observer(k + 1, plan.grid.time(k + 1), &b.x[..len]);
        }
    }
    Ok(())
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn integrate_avx2(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    integrate(plan, lanes, b, inputs, observer)
}

/// [`integrate`] compiled for AVX2 where the CPU has it: the same IEEE operations in the same
/// order (no FMA contraction), so results are bit-identical to the baseline build.
pub(super) fn integrate_dispatch(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { integrate_avx2(plan, lanes, b, inputs, observer) };
    }
    integrate(plan, lanes, b, inputs, observer)
}
