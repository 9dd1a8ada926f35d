//! The batch kernel: buffers, the compiled right-hand side over blocks of lanes, and the time
//! loop.

use super::aligned::LaneBuf;
#[cfg(target_arch = "x86_64")]
use super::block::{Avx2Blocks, Avx512Blocks};
use super::block::{Packs, Rows, Runner, Sink};
use super::dispatch::Isa;
use super::kappa::stage_kappas;
use super::plan::BatchPlan;
use crate::integrate::{Real, Stages, explicit_step};

/// All buffers of a batch of up to `capacity` lanes; rows of `lanes` values.
#[derive(Debug, Clone)]
pub(super) struct Buffers<T: Copy> {
    pub(super) x: LaneBuf<T>,
    /// The states after a fused Euler step (empty unless the plan [fuses](BatchPlan::fuses_euler)).
    x_next: LaneBuf<T>,
    /// The integrator's stage buffers.
    stages: Stages<T>,
    /// Input monomials `U_u`.
    u: LaneBuf<T>,
    /// Weight rows `W = κ U`.
    w: LaneBuf<T>,
    /// The state monomials of one block, rows of [`MAX_BLOCK`] (or fewer) lanes, then a row of
    /// ones.
    block: LaneBuf<T>,
    /// The same for one lane.
    lane: Vec<T>,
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
        let fused = plan.fuses_euler();
        let rows = plan.bounds.scratch_rows;
        let one = T::from_f64(1.0);
        // Scratch rows of up to MAX_BLOCK lanes; the row of ones of a block of width W is at
        // monomials·W, so fill everything from the smallest such start with ones (the rows
        // after it are written by every block before they are read).
        let mut block = LaneBuf::new(z, rows * MAX_BLOCK);
        block[plan.monomials..].fill(one);
        let mut lane = vec![z; rows];
        lane[plan.monomials] = one;
        Self {
            x: LaneBuf::new(z, n),
            x_next: LaneBuf::new(z, if fused { n } else { 0 }),
            stages: Stages::new(tableau, if fused { 0 } else { n }),
            u: LaneBuf::new(z, plan.input_monomials.len() * capacity),
            w: LaneBuf::new(z, plan.weights.len() * capacity),
            block,
            lane,
            kappa: vec![plan.kappa_const.clone(); tableau.stages()],
            tf: vec![0.0; plan.time_functions.len()],
            np_inputs: vec![0.0; plan.inputs],
            np_states: vec![0.0; plan.states()],
        }
    }

    /// Initial states, input monomials and weights of `lanes` lanes.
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
    }

    /// The kappas at the stage times of step `k`: the timed ones from the plan's table (the
    /// constant ones were set by [`Buffers::new`]), or all of them evaluated where the grid was
    /// too long to tabulate.
    pub(super) fn kappas(&mut self, plan: &BatchPlan, k: usize) {
        let table = &plan.kappa_table;
        if table.timed.is_empty() {
            return;
        }
        if table.is_tabulated() {
            table.fill(k, &mut self.kappa);
        } else {
            stage_kappas(plan, k, &mut self.tf, &mut self.kappa);
        }
    }
}

/// Widest block of lanes a kernel runs at once (AVX-512: eight packs of eight).
pub(super) const MAX_BLOCK: usize = 64;

/// The polynomial part of `f(t, x)` of every lane into `sink`: blocks of `R::WIDTH` lanes, the
/// last one ending at the last lane (overlapping the one before: its lanes are computed again,
/// to the same values, since lanes are independent and every sink writes apart from what the
/// block reads); batches narrower than a block lane by lane. Returns whether an Euler sink
/// received a non-finite value.
#[inline(always)]
fn blocks<T: Real, R: Runner<T>>(
    plan: &BatchPlan,
    rows: &Rows<'_, T>,
    scratch: &mut Scratch<'_, T>,
    sink: &mut Sink<'_, T>,
) -> bool {
    let lanes = rows.lanes;
    let mut bad = false;
    if lanes < R::WIDTH {
        for base in 0..lanes {
            bad |= Packs::<[T; 1], 1>::run(&plan.code, rows, base, scratch.lane, sink);
        }
        return bad;
    }
    let last = lanes - R::WIDTH;
    for base in (0..last).step_by(R::WIDTH).chain(std::iter::once(last)) {
        bad |= R::run(&plan.code, rows, base, scratch.block, sink);
    }
    bad
}

/// The right-hand side of every lane into `out`: the polynomial part block by block, then the
/// non-polynomial terms lane by lane.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rhs<T: Real, R: Runner<T>>(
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
    let rows = Rows {
        bounds: &plan.bounds,
        x,
        u: b.u,
        w: b.w,
        lanes,
        kappa,
    };
    blocks::<T, R>(plan, &rows, &mut b.scratch, &mut Sink::Rates(out));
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

/// The block scratch: the state monomials of one block (rows of its width), and of one lane.
struct Scratch<'a, T> {
    block: &'a mut [T],
    lane: &'a mut [T],
}

/// The buffers [`rhs`] works in, borrowed apart from the state and rate buffers.
struct Kernel<'a, T> {
    u: &'a [T],
    w: &'a [T],
    scratch: Scratch<'a, T>,
    np_inputs: &'a mut [f64],
    np_states: &'a mut [f64],
}

/// One forward-Euler step (any one-stage tableau) without non-polynomial terms, fused: each
/// rate goes from the registers straight into `x_next = x + (Δt/D)·rate`, flagged for
/// finiteness there, and `x_next` becomes `x`. The same operations as [`explicit_step`]'s
/// `f` then `axpy_check`, without storing and reloading the rates.
#[inline(always)]
fn euler_step<T: Real, R: Runner<T>>(plan: &BatchPlan, lanes: usize, b: &mut Buffers<T>) -> bool {
    let tableau = plan.settings.integrator.tableau();
    let scale = T::from_f64(plan.grid.dt() / tableau.b_denominator);
    let Buffers {
        x,
        x_next,
        u,
        w,
        block,
        lane,
        kappa,
        ..
    } = b;
    let rows = Rows {
        bounds: &plan.bounds,
        x: &x[..],
        u: &u[..],
        w: &w[..],
        lanes,
        kappa: &kappa[0],
    };
    let mut scratch = Scratch {
        block: &mut block[..],
        lane: &mut lane[..],
    };
    let mut sink = Sink::Euler {
        next: &mut x_next[..],
        scale,
    };
    let bad = blocks::<T, R>(plan, &rows, &mut scratch, &mut sink);
    std::mem::swap(x, x_next);
    bad
}

/// One time step from `t_k` of `lanes` lanes, in place in `b.x`; the kappas of step `k` must be
/// in `b.kappa`. Returns whether any new state is non-finite.
#[inline(always)]
pub(super) fn step<T: Real, R: Runner<T>>(
    plan: &BatchPlan,
    lanes: usize,
    k: usize,
    b: &mut Buffers<T>,
    inputs: &[f64],
) -> bool {
    if plan.fuses_euler() {
        return euler_step::<T, R>(plan, lanes, b);
    }
    let len = plan.states() * lanes;
    let Buffers {
        x,
        stages,
        u,
        w,
        block,
        lane,
        kappa,
        np_inputs,
        np_states,
        ..
    } = b;
    let mut kern = Kernel {
        u: &u[..],
        w: &w[..],
        scratch: Scratch {
            block: &mut block[..],
            lane: &mut lane[..],
        },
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
        |stage, t, y, out| rhs::<T, R>(plan, lanes, t, k, &kappa[stage], y, inputs, &mut kern, out),
    )
}

/// Steps `1..=steps`, observing recorded ones; `Err(k)` at the first step with a non-finite state.
#[inline(always)]
fn integrate<R: Runner<f64>>(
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
        if step::<f64, R>(plan, lanes, k, b, inputs) {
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
    integrate::<Avx2Blocks>(plan, lanes, b, inputs, observer)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn integrate_avx512(
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    integrate::<Avx512Blocks>(plan, lanes, b, inputs, observer)
}

/// [`integrate`] compiled for `isa`, which the CPU must support ([`Isa::detected`] or one of
/// `Isa::available`): the same IEEE operations in the same order (no FMA contraction), so
/// every path gives the same bits.
pub(super) fn integrate_on(
    isa: Isa,
    plan: &BatchPlan,
    lanes: usize,
    b: &mut Buffers<f64>,
    inputs: &[f64],
    observer: &mut impl FnMut(usize, f64, &[f64]),
) -> Result<(), usize> {
    match isa {
        // Pairs of doubles: what SSE2 holds in a register.
        Isa::Portable => integrate::<Packs<[f64; 2], 4, 8>>(plan, lanes, b, inputs, observer),
        // SAFETY: `isa` is only ever a path the CPU was detected to support.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { integrate_avx2(plan, lanes, b, inputs, observer) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { integrate_avx512(plan, lanes, b, inputs, observer) },
    }
}
