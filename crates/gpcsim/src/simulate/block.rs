//! The right-hand side of a block of lanes, each instruction decoded once per block and run
//! over the block's register tiles.
//!
//! The passes of `plan.rs` ([`Op`]) describe the right-hand side as loops over all lanes of
//! a batch, each loading its rows and storing its target. Run that way, every rate and every
//! scratch row makes a round trip through memory per pass, and each pass pays a loop's start and
//! end per step. The plan therefore also lowers its passes into one instruction list
//! ([`Instr`], [`Code`]), which the kernel runs on a block of `W` = 64 lanes at a time:
//!
//! ```text
//! Sum    r (=|+=) κ₀S₀ + κ₁S₁ + …       →  Sum: acc (=|+=) κ₀S₀; acc = acc + κ₁S₁; …
//! Scaled r (=|+=) U₀(κ₀S₀) + …          →  Scaled: acc = acc + U₀(κ₀S₀); …
//! Weighted r (=|+=) W₀S₀ + …            →  Weighted: acc = acc + W₀S₀; …
//! Sum tmp; Apply r (=|+=) U·tmp         →  InnerSum: tmp = κ₀S₀; …;  Apply: acc = acc + U·tmp
//! (end of equation e)                   →  Store e: rate row e = acc (or, forward Euler,
//!                                           x_next row e = x + Δt·acc, flagged for finiteness)
//! ```
//!
//! A run of terms of one sum is one instruction, its terms a slice of [`Code::terms`]. Every row
//! a term reads is a row of the block's scratch (the state monomials, a row of ones, a copy of
//! the block's states made when the block starts, the inner sum `tmp` and the sum `acc`), so
//! that its address is its row times `W`. An instruction runs over the block's *tiles* (the
//! lanes a few registers hold: 16 with AVX2, 64 with AVX-512), keeping a tile's sum in
//! registers over all terms of its run and storing it into the scratch row `acc` between
//! instructions: the instruction is decoded once per 64 lanes, not once per register tile
//! (with AVX2, 16 lanes per decoding spent more time decoding than computing).
//!
//! Each instruction is the pass's operation on its terms, in the pass's order, so a lane sees
//! the same IEEE operations as in the passes (the same bits, and the same FLOP count); the
//! scratch is a few kilobytes and stays in L1.
//!
//! ## Reference
//! The kernel is a register-blocked interpreter: the blocking of loop nests for the register
//! file and the cache, as in K. Goto, R. van de Geijn, *Anatomy of high-performance matrix
//! multiplication*, ACM TOMS 34(3) (2008), applied to the lanes of a batch.

use super::pack::Pack;
use super::plan::{Op, Row, Target};
use crate::integrate::Real;

/// One operation of the right-hand side on every lane of a block. Every row a term reads is
/// a row of the block's scratch (see [`Code`]), so that its address is one multiply by the
/// block width from the scratch's start, the same for every block and batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Instr {
    /// `scratch[dst] = scratch[a] · scratch[var]`.
    Mono { dst: u32, a: u32, var: u32 },
    /// `acc (=|+=) κ₀S₀; acc = acc + κ₁S₁; …` over `terms[start..end]` (at least one).
    Sum { add: bool, start: u32, end: u32 },
    /// `tmp (=|+=) κ₀S₀; tmp = tmp + κ₁S₁; …` over `terms[start..end]` (at least one), with
    /// `tmp` the scratch row [`Code::tmp_row`].
    InnerSum { add: bool, start: u32, end: u32 },
    /// `acc (=|+=) W S` (`W` a per-batch weight row).
    Weighted { add: bool, weight: u32, s: u32 },
    /// `acc (=|+=) U (κ S)`.
    Scaled {
        add: bool,
        input: u32,
        kappa: u32,
        s: u32,
    },
    /// `acc (=|+=) U · tmp`.
    Apply { add: bool, input: u32 },
    /// `acc = 0`.
    Zero,
    /// The polynomial rate of `equation` is `acc`.
    Store { equation: u32 },
}

/// A term `κ S` of a run: the index of its κ and its scratch row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Term {
    pub(super) kappa: u32,
    pub(super) row: u32,
}

/// The lowered right-hand side: its instructions and the terms its sums run over.
///
/// A block's scratch holds, in rows of the block's width, the state monomials of the table
/// (`0..monomials`), a row of ones (`monomials`) and a copy of the block's states
/// (`monomials + 1 + s`, made when the block starts), so that a term's source is one row
/// index whatever its kind.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Code {
    pub(super) instrs: Vec<Instr>,
    pub(super) terms: Vec<Term>,
    /// Scratch row of state 0; states follow.
    pub(super) state_rows: u32,
    /// States copied into the scratch per block.
    pub(super) states: u32,
    /// Scratch row of the inner sum of a multi-term input group (after the states).
    pub(super) tmp_row: u32,
    /// Scratch row of the sum of the equation being computed (after `tmp_row`).
    pub(super) acc_row: u32,
}

impl Code {
    /// Rows of a block's scratch: up to and including [`Code::acc_row`].
    pub(super) fn scratch_rows(&self) -> usize {
        self.acc_row as usize + 1
    }
}

/// The passes of `program` as one instruction list (see the module docs), for a table of
/// `monomials` state monomials and `states` states.
pub(super) fn lower(program: &[Op], monomials: usize, states: usize) -> Code {
    let state_rows = monomials + 1;
    let row = |r: Row| -> u32 {
        match r {
            Row::State(s) => (state_rows + s) as u32,
            Row::Mono(m) => m as u32,
        }
    };
    let mut code = Code {
        state_rows: state_rows as u32,
        states: states as u32,
        tmp_row: (state_rows + states) as u32,
        acc_row: (state_rows + states + 1) as u32,
        ..Code::default()
    };
    let mut open: Option<usize> = None;
    // Stores the previous equation's rate before the first instruction of `e` writes `acc`.
    let mut begin = |e: usize, code: &mut Vec<Instr>| {
        if open != Some(e)
            && let Some(done) = open.replace(e)
        {
            code.push(Instr::Store {
                equation: done as u32,
            });
        }
    };
    // A pass adding to the run just before it (the same sum continued) extends that run.
    let run = |add: bool, terms: &[(usize, Row)], code: &mut Code, inner: bool| {
        if terms.is_empty() {
            return;
        }
        let start = code.terms.len() as u32;
        code.terms.extend(terms.iter().map(|&(kappa, s)| Term {
            kappa: kappa as u32,
            row: row(s),
        }));
        let new_end = code.terms.len() as u32;
        match code.instrs.last_mut() {
            Some(Instr::Sum { end, .. }) if add && !inner && *end == start => *end = new_end,
            Some(Instr::InnerSum { end, .. }) if add && inner && *end == start => *end = new_end,
            _ => code.instrs.push(if inner {
                Instr::InnerSum {
                    add,
                    start,
                    end: new_end,
                }
            } else {
                Instr::Sum {
                    add,
                    start,
                    end: new_end,
                }
            }),
        }
    };
    for (n, op) in program.iter().enumerate() {
        match op {
            Op::Mono { dst, steps } => {
                for (i, &(a, var)) in steps.iter().enumerate() {
                    code.instrs.push(Instr::Mono {
                        dst: (dst + i) as u32,
                        a: row(a),
                        var: row(Row::State(var)),
                    });
                }
            }
            Op::Sum {
                target: Target::Rate(e),
                add,
                terms,
            } => {
                begin(*e, &mut code.instrs);
                run(*add, terms, &mut code, false);
            }
            Op::Sum {
                target: Target::Tmp,
                add,
                terms,
            } => {
                // The previous equation's rate is stored before its successor's inner sum, so
                // that only `acc` lives from one instruction to the next.
                if let Some(&Op::Apply { equation, .. }) = program[n..]
                    .iter()
                    .find(|op| matches!(op, Op::Apply { .. }))
                {
                    begin(equation, &mut code.instrs);
                }
                run(*add, terms, &mut code, true);
            }
            Op::Weighted {
                equation,
                add,
                terms,
            } => {
                begin(*equation, &mut code.instrs);
                for (i, &(weight, s)) in terms.iter().enumerate() {
                    code.instrs.push(Instr::Weighted {
                        add: *add || i > 0,
                        weight: weight as u32,
                        s: row(s),
                    });
                }
            }
            Op::Scaled {
                equation,
                add,
                terms,
            } => {
                begin(*equation, &mut code.instrs);
                for (i, &(input, kappa, s)) in terms.iter().enumerate() {
                    code.instrs.push(Instr::Scaled {
                        add: *add || i > 0,
                        input: input as u32,
                        kappa: kappa as u32,
                        s: row(s),
                    });
                }
            }
            Op::Apply {
                equation,
                add,
                input,
            } => {
                begin(*equation, &mut code.instrs);
                code.instrs.push(Instr::Apply {
                    add: *add,
                    input: *input as u32,
                });
            }
            Op::Zero { equation } => {
                begin(*equation, &mut code.instrs);
                code.instrs.push(Instr::Zero);
            }
        }
    }
    if let Some(done) = open {
        code.instrs.push(Instr::Store {
            equation: done as u32,
        });
    }
    code
}

/// How many rows of each kind a plan's instructions index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Bounds {
    /// States (and rates).
    pub(super) states: usize,
    /// Scratch rows of a block: the monomials, the row of ones and the states.
    pub(super) scratch_rows: usize,
    /// Input monomial rows.
    pub(super) input_monomials: usize,
    /// Weight rows.
    pub(super) weights: usize,
    /// Entries of κ.
    pub(super) kappas: usize,
}

impl Bounds {
    /// Whether every index of `code` is within these bounds.
    pub(super) fn admits(&self, code: &Code) -> bool {
        let row = |r: u32| (r as usize) < self.scratch_rows;
        let kappa = |k: u32| (k as usize) < self.kappas;
        let terms = |start: u32, end: u32| {
            start < end
                && code
                    .terms
                    .get(start as usize..end as usize)
                    .is_some_and(|t| t.iter().all(|t| kappa(t.kappa) && row(t.row)))
        };
        code.states as usize == self.states
            && (code.state_rows + code.states) as usize <= self.scratch_rows
            && row(code.tmp_row)
            && row(code.acc_row)
            && code.instrs.iter().all(|ins| match *ins {
                Instr::Mono { dst, a, var } => row(dst) && row(a) && row(var),
                Instr::Sum { start, end, .. } | Instr::InnerSum { start, end, .. } => {
                    terms(start, end)
                }
                Instr::Weighted { weight, s, .. } => (weight as usize) < self.weights && row(s),
                Instr::Scaled {
                    input, kappa: k, s, ..
                } => (input as usize) < self.input_monomials && kappa(k) && row(s),
                Instr::Apply { input, .. } => (input as usize) < self.input_monomials,
                Instr::Zero => true,
                Instr::Store { equation } => (equation as usize) < self.states,
            })
    }

    /// Whether the buffers of a block of `width` lanes from `base` hold these bounds.
    pub(super) fn holds<T>(
        &self,
        rows: &Rows<'_, T>,
        base: usize,
        width: usize,
        scratch: &[T],
        sink: &Sink<'_, T>,
    ) -> bool {
        let lanes = rows.lanes;
        let out = match sink {
            Sink::Rates(out) => out.len(),
            Sink::Euler { next, .. } => next.len(),
        };
        base + width <= lanes
            && rows.x.len() >= self.states * lanes
            && out >= self.states * lanes
            && rows.u.len() >= self.input_monomials * lanes
            && rows.w.len() >= self.weights * lanes
            && rows.kappa.len() >= self.kappas
            && scratch.len() >= self.scratch_rows * width
    }
}

/// The rows a block reads: states `x`, input monomials `u` and weights `w` in rows of `lanes`
/// values, and the κ of the stage; `bounds` those of the plan's instructions.
pub(super) struct Rows<'a, T> {
    pub(super) bounds: &'a Bounds,
    pub(super) x: &'a [T],
    pub(super) u: &'a [T],
    pub(super) w: &'a [T],
    pub(super) lanes: usize,
    pub(super) kappa: &'a [f64],
}

/// Where the rates of a block go.
pub(super) enum Sink<'a, T> {
    /// Into the rate rows (rows of `lanes`).
    Rates(&'a mut [T]),
    /// Forward Euler: `next = x + scale · rate` (rows of `lanes`), each value flagged for
    /// finiteness.
    Euler { next: &'a mut [T], scale: T },
}

/// Runs `code` on a block of [`Runner::WIDTH`] lanes.
pub(super) trait Runner<T: Real> {
    /// Lanes per block.
    const WIDTH: usize;
    /// Runs `code` on the lanes of `rows` from `base`, with `mono` the block's monomial rows
    /// (rows of `WIDTH`, the last one all ones), storing each equation's rate into `sink`;
    /// returns whether an Euler sink received a non-finite value.
    fn run(
        code: &Code,
        rows: &Rows<'_, T>,
        base: usize,
        mono: &mut [T],
        sink: &mut Sink<'_, T>,
    ) -> bool;
}

/// `$body` for `$j` = 0, 1, …, `$n − 1` as a loop (a generic count).
macro_rules! looped {
    ($n:expr, $j:ident => $body:block) => {
        for $j in 0..$n $body
    };
}

/// `$body` for `$j` = 0, 1, 2, 3 written out: constant indices keep a block's packs in
/// registers (an indexed loop can leave the arrays on the stack).
#[cfg(target_arch = "x86_64")]
macro_rules! unrolled4 {
    ($n:expr, $j:ident => $body:block) => {{
        {
            let $j = 0usize;
            $body
        }
        {
            let $j = 1usize;
            $body
        }
        {
            let $j = 2usize;
            $body
        }
        {
            let $j = 3usize;
            $body
        }
    }};
}

/// [`unrolled4`] for 0 to 7.
#[cfg(target_arch = "x86_64")]
macro_rules! unrolled8 {
    ($n:expr, $j:ident => $body:block) => {{
        unrolled4!($n, $j => $body);
        {
            let $j = 4usize;
            $body
        }
        {
            let $j = 5usize;
            $body
        }
        {
            let $j = 6usize;
            $body
        }
        {
            let $j = 7usize;
            $body
        }
    }};
}

/// The body of a block runner, written once for every pack type: `$V` the pack (one register),
/// `$L` its lanes, `$NV` packs per tile (the registers an instruction works in) and `$each` how
/// to repeat over them, `$NT` tiles per block, then its operations (load, store, splat, add,
/// mul, no flags, flag, any) and the runner's arguments.
///
/// Each instruction runs over the block's tiles one after the other, holding a tile's sum in
/// registers over all terms of its run; between instructions the sum lives in the scratch row
/// [`Code::acc_row`]. So one decoding of an instruction serves the whole block, while the
/// registers hold one tile.
macro_rules! run_block {
    ($T:ty, $V:ty, $L:expr, $NV:expr, $NT:expr, $each:ident, $load:expr, $store:expr,
     $splat:expr, $add:expr, $mul:expr, $no_flags:expr, $flag:expr, $any:expr,
     $code:expr, $rows:expr, $base:expr, $mono:expr, $sink:expr) => {{
        let (rows, base, mono, sink) = ($rows, $base, $mono, $sink);
        let tile = $NV * $L;
        let width = $NT * tile;
        let lanes = rows.lanes;
        // What makes the unchecked accesses below sound: every index of `code` is within
        // `rows.bounds` (checked when the plan was built), and the buffers hold that much.
        assert!(rows.bounds.holds(rows, base, width, &*mono, sink));
        let zero = $splat(<$T as Real>::from_f64(0.0));
        let mut flags = $no_flags;
        // A tile's packs of a row from `at`, and into one.
        macro_rules! ld {
            ($v:expr, $at:expr) => {{
                let at = $at;
                // SAFETY: within the extent checked on entry (`rows.bounds`, see `Bounds`).
                let s = unsafe { $v.get_unchecked(at..at + tile) };
                let mut o = [zero; $NV];
                $each!($NV, j => {
                    o[j] = $load(&s[j * $L..]);
                });
                o
            }};
        }
        macro_rules! st {
            ($p:expr, $out:expr, $at:expr) => {{
                let (p, at) = ($p, $at);
                // SAFETY: as in `ld`.
                let s = unsafe { $out.get_unchecked_mut(at..at + tile) };
                $each!($NV, j => {
                    $store(p[j], &mut s[j * $L..]);
                });
            }};
        }
        macro_rules! accumulate {
            ($acc:ident, $add_:expr, |$i:ident| $t:expr) => {
                if $add_ {
                    $each!($NV, $i => {
                        $acc[$i] = $add($acc[$i], $t);
                    });
                } else {
                    $each!($NV, $i => {
                        $acc[$i] = $t;
                    });
                }
            };
        }
        macro_rules! kappa {
            ($k:expr) => {
                // SAFETY: within `rows.bounds` (see `ld`).
                $splat(<$T as Real>::from_f64(*unsafe { rows.kappa.get_unchecked($k as usize) }))
            };
        }
        let acc_row = $code.acc_row as usize * width;
        // Tile `$o` of the sum in scratch row `$row`: `(=|+=) κ₀S₀; + κ₁S₁; …`.
        macro_rules! sum {
            ($row:expr, $add_:expr, $start:expr, $end:expr) => {{
                // SAFETY: within `rows.bounds` (see `ld`); runs are never empty.
                let terms = unsafe { $code.terms.get_unchecked($start as usize..$end as usize) };
                let (first, rest) = terms.split_first().expect("a run has a term");
                for o in (0..width).step_by(tile) {
                    let mut acc = if $add_ { ld!(mono, $row + o) } else { [zero; $NV] };
                    let (k, s) = (kappa!(first.kappa), ld!(mono, first.row as usize * width + o));
                    accumulate!(acc, $add_, |j| $mul(k, s[j]));
                    for t in rest {
                        let (k, s) = (kappa!(t.kappa), ld!(mono, t.row as usize * width + o));
                        accumulate!(acc, true, |j| $mul(k, s[j]));
                    }
                    st!(acc, mono, $row + o);
                }
            }};
        }
        // The block's states into their scratch rows.
        for s in 0..$code.states as usize {
            for o in (0..width).step_by(tile) {
                let v = ld!(rows.x, s * lanes + base + o);
                st!(v, mono, ($code.state_rows as usize + s) * width + o);
            }
        }
        for ins in &$code.instrs {
            match *ins {
                Instr::Mono { dst, a, var } => {
                    for o in (0..width).step_by(tile) {
                        let (a, v) = (ld!(mono, a as usize * width + o), ld!(mono, var as usize * width + o));
                        let mut m = a;
                        $each!($NV, j => {
                            m[j] = $mul(a[j], v[j]);
                        });
                        st!(m, mono, dst as usize * width + o);
                    }
                }
                Instr::Sum { add, start, end } => sum!(acc_row, add, start, end),
                Instr::InnerSum { add, start, end } => {
                    sum!($code.tmp_row as usize * width, add, start, end)
                }
                Instr::Weighted { add, weight, s } => {
                    for o in (0..width).step_by(tile) {
                        let mut acc = if add { ld!(mono, acc_row + o) } else { [zero; $NV] };
                        let w = ld!(rows.w, weight as usize * lanes + base + o);
                        let s = ld!(mono, s as usize * width + o);
                        accumulate!(acc, add, |j| $mul(w[j], s[j]));
                        st!(acc, mono, acc_row + o);
                    }
                }
                Instr::Scaled {
                    add,
                    input,
                    kappa,
                    s,
                } => {
                    let k = kappa!(kappa);
                    for o in (0..width).step_by(tile) {
                        let mut acc = if add { ld!(mono, acc_row + o) } else { [zero; $NV] };
                        let u = ld!(rows.u, input as usize * lanes + base + o);
                        let s = ld!(mono, s as usize * width + o);
                        accumulate!(acc, add, |j| $mul(u[j], $mul(k, s[j])));
                        st!(acc, mono, acc_row + o);
                    }
                }
                Instr::Apply { add, input } => {
                    for o in (0..width).step_by(tile) {
                        let mut acc = if add { ld!(mono, acc_row + o) } else { [zero; $NV] };
                        let u = ld!(rows.u, input as usize * lanes + base + o);
                        let inner = ld!(mono, $code.tmp_row as usize * width + o);
                        accumulate!(acc, add, |j| $mul(u[j], inner[j]));
                        st!(acc, mono, acc_row + o);
                    }
                }
                Instr::Zero => {
                    for o in (0..width).step_by(tile) {
                        st!([zero; $NV], mono, acc_row + o);
                    }
                }
                Instr::Store { equation } => {
                    let at = equation as usize * lanes + base;
                    match sink {
                        Sink::Rates(out) => {
                            for o in (0..width).step_by(tile) {
                                st!(ld!(mono, acc_row + o), out, at + o);
                            }
                        }
                        Sink::Euler { next, scale } => {
                            let h = $splat(*scale);
                            for o in (0..width).step_by(tile) {
                                let (x, acc) = (ld!(rows.x, at + o), ld!(mono, acc_row + o));
                                let mut v = x;
                                $each!($NV, j => {
                                    v[j] = $add(x[j], $mul(h, acc[j]));
                                    flags = $flag(v[j], flags);
                                });
                                st!(v, next, at + o);
                            }
                        }
                    }
                }
            }
        }
        $any(flags)
    }};
}

/// Blocks of `NV` packs `P` in plain Rust: the portable path, the last lanes of a batch
/// (`P = [T; 1]`), and the operation-counting tests.
pub(super) struct Packs<P, const NV: usize, const NT: usize = 1>(std::marker::PhantomData<P>);

impl<T: Real, P: Pack<T>, const NV: usize, const NT: usize> Runner<T> for Packs<P, NV, NT> {
    const WIDTH: usize = NT * NV * P::LANES;
    #[inline(always)]
    fn run(
        code: &Code,
        rows: &Rows<'_, T>,
        base: usize,
        mono: &mut [T],
        sink: &mut Sink<'_, T>,
    ) -> bool {
        run_block!(
            T,
            P,
            P::LANES,
            NV,
            NT,
            looped,
            P::load,
            P::store,
            P::splat,
            P::add,
            P::mul,
            P::no_flags(),
            |v: P, f| v.flag(f),
            P::any,
            code,
            rows,
            base,
            mono,
            sink
        )
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use x86::{Avx2Blocks, Avx512Blocks};

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The runners of the x86-64 SIMD paths: the block body compiled inside a function with
    //! the instruction set enabled, so that the intrinsics are inlined into it (called from a
    //! generic helper without the feature, they stay out-of-line calls).
    use super::{Code, Instr, Rows, Runner, Sink};
    use crate::integrate::Real;
    use crate::simulate::pack::{ABS, INF};
    use std::arch::x86_64::*;

    /// Tiles of four packs of four doubles (AVX2), four tiles (64 lanes) per block.
    pub(in crate::simulate) struct Avx2Blocks;

    /// One tile of eight packs of eight doubles (AVX-512F): 64 lanes per block.
    pub(in crate::simulate) struct Avx512Blocks;

    #[target_feature(enable = "avx2")]
    fn run_avx2(
        code: &Code,
        rows: &Rows<'_, f64>,
        base: usize,
        mono: &mut [f64],
        sink: &mut Sink<'_, f64>,
    ) -> bool {
        run_block!(
            f64,
            __m256d,
            4,
            4,
            4,
            unrolled4,
            // SAFETY (loads and stores): the slices hold at least 4 values.
            |s: &[f64]| unsafe { _mm256_loadu_pd(s[..4].as_ptr()) },
            |v: __m256d, s: &mut [f64]| unsafe { _mm256_storeu_pd(s[..4].as_mut_ptr(), v) },
            |v: f64| _mm256_set1_pd(v),
            |a, b| _mm256_add_pd(a, b),
            |a, b| _mm256_mul_pd(a, b),
            _mm256_setzero_pd(),
            // v − v is +0 where v is finite and NaN where it is ±∞ or NaN; the flags' sum is
            // NaN once any was.
            |v: __m256d, f: __m256d| _mm256_add_pd(f, _mm256_sub_pd(v, v)),
            |f: __m256d| _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_UNORD_Q>(f, f)) != 0,
            code,
            rows,
            base,
            mono,
            sink
        )
    }

    #[target_feature(enable = "avx512f")]
    fn run_avx512(
        code: &Code,
        rows: &Rows<'_, f64>,
        base: usize,
        mono: &mut [f64],
        sink: &mut Sink<'_, f64>,
    ) -> bool {
        run_block!(
            f64,
            __m512d,
            8,
            8,
            1,
            unrolled8,
            // SAFETY (loads and stores): the slices hold at least 8 values.
            |s: &[f64]| unsafe { _mm512_loadu_pd(s[..8].as_ptr()) },
            |v: __m512d, s: &mut [f64]| unsafe { _mm512_storeu_pd(s[..8].as_mut_ptr(), v) },
            |v: f64| _mm512_set1_pd(v),
            |a, b| _mm512_add_pd(a, b),
            |a, b| _mm512_mul_pd(a, b),
            _mm512_setzero_si512(),
            |v: __m512d, f: __m512i| {
                let a = _mm512_and_si512(_mm512_castpd_si512(v), _mm512_set1_epi64(ABS as i64));
                _mm512_max_epu64(f, a)
            },
            |f: __m512i| { _mm512_cmpge_epu64_mask(f, _mm512_set1_epi64(INF as i64)) != 0 },
            code,
            rows,
            base,
            mono,
            sink
        )
    }

    impl Runner<f64> for Avx2Blocks {
        const WIDTH: usize = 64;
        #[inline(always)]
        fn run(
            code: &Code,
            rows: &Rows<'_, f64>,
            base: usize,
            mono: &mut [f64],
            sink: &mut Sink<'_, f64>,
        ) -> bool {
            // SAFETY: this runner is used only by `integrate_avx2`, which runs only where AVX2
            // was detected.
            unsafe { run_avx2(code, rows, base, mono, sink) }
        }
    }

    impl Runner<f64> for Avx512Blocks {
        const WIDTH: usize = 64;
        #[inline(always)]
        fn run(
            code: &Code,
            rows: &Rows<'_, f64>,
            base: usize,
            mono: &mut [f64],
            sink: &mut Sink<'_, f64>,
        ) -> bool {
            // SAFETY: used only by `integrate_avx512`, which runs only where AVX-512F was
            // detected.
            unsafe { run_avx512(code, rows, base, mono, sink) }
        }
    }
}
