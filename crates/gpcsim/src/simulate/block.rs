//! The right-hand side of a block of lanes, evaluated with its partial sums in registers.
//!
//! The passes of `plan.rs` ([`Op`]) describe the right-hand side as loops over all lanes of
//! a batch, each loading its rows and storing its target. Run that way, every rate and every
//! scratch row makes a round trip through memory per pass, and each pass pays a loop's start and
//! end per step. The plan therefore also lowers its passes into one straight instruction list
//! ([`Instr`]) over an accumulator `acc` and a scratch sum `inner`, which the kernel runs on a
//! block of `W` lanes at a time (`W` = a few registers: 64 lanes with AVX-512), so that
//!
//! ```text
//! Sum    r (=|+=) κ₀S₀ + κ₁S₁ + …       →  Term: acc = κ₀S₀; acc = acc + κ₁S₁; …
//! Scaled r (=|+=) U₀(κ₀S₀) + …          →  Scaled: acc = acc + U₀(κ₀S₀); …
//! Weighted r (=|+=) W₀S₀ + …            →  Weighted: acc = acc + W₀S₀; …
//! Sum tmp; Apply r (=|+=) U·tmp         →  Inner: inner = κ₀S₀; …;  Apply: acc = acc + U·inner
//! (end of equation e)                   →  Store e: rate row e = acc (or, forward Euler,
//!                                           x_next row e = x + Δt·acc, flagged for finiteness)
//! ```
//!
//! Each instruction is the pass's operation on one term, in the pass's order, so a lane sees
//! the same IEEE operations as in the passes (the same bits, and the same FLOP count); only
//! the state monomials of the block go through a small scratch buffer that stays in L1.
//!
//! ## Reference
//! The kernel is a register-blocked interpreter: the blocking of loop nests for the register
//! file and the cache, as in K. Goto, R. van de Geijn, *Anatomy of high-performance matrix
//! multiplication*, ACM TOMS 34(3) (2008), applied to the lanes of a batch.

use super::pack::Pack;
use super::plan::{Op, Row, Target};
use crate::integrate::Real;

/// One operation of the right-hand side on every lane of a block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Instr {
    /// `mono[dst] = a · x[var]`.
    Mono { dst: usize, a: Row, var: usize },
    /// `acc (=|+=) κ S`.
    Term { add: bool, kappa: usize, s: Row },
    /// `acc (=|+=) W S` (`W` a per-batch weight row).
    Weighted { add: bool, weight: usize, s: Row },
    /// `acc (=|+=) U (κ S)`.
    Scaled {
        add: bool,
        input: usize,
        kappa: usize,
        s: Row,
    },
    /// `inner (=|+=) κ S`.
    Inner { add: bool, kappa: usize, s: Row },
    /// `acc (=|+=) U · inner`.
    Apply { add: bool, input: usize },
    /// `acc = 0`.
    Zero,
    /// The polynomial rate of `equation` is `acc`.
    Store { equation: usize },
}

/// The passes of `program` as one instruction list (see the module docs).
pub(super) fn lower(program: &[Op]) -> Vec<Instr> {
    let mut code = Vec::new();
    let mut open: Option<usize> = None;
    // Stores the previous equation's rate before the first instruction of `e` writes `acc`.
    let mut begin = |e: usize, code: &mut Vec<Instr>| {
        if open != Some(e)
            && let Some(done) = open.replace(e)
        {
            code.push(Instr::Store { equation: done });
        }
    };
    for op in program {
        match op {
            Op::Mono { dst, steps } => {
                for (i, &(a, var)) in steps.iter().enumerate() {
                    code.push(Instr::Mono {
                        dst: dst + i,
                        a,
                        var,
                    });
                }
            }
            Op::Sum {
                target: Target::Rate(e),
                add,
                terms,
            } => {
                begin(*e, &mut code);
                for (i, &(kappa, s)) in terms.iter().enumerate() {
                    code.push(Instr::Term {
                        add: *add || i > 0,
                        kappa,
                        s,
                    });
                }
            }
            Op::Sum {
                target: Target::Tmp,
                add,
                terms,
            } => {
                for (i, &(kappa, s)) in terms.iter().enumerate() {
                    code.push(Instr::Inner {
                        add: *add || i > 0,
                        kappa,
                        s,
                    });
                }
            }
            Op::Weighted {
                equation,
                add,
                terms,
            } => {
                begin(*equation, &mut code);
                for (i, &(weight, s)) in terms.iter().enumerate() {
                    code.push(Instr::Weighted {
                        add: *add || i > 0,
                        weight,
                        s,
                    });
                }
            }
            Op::Scaled {
                equation,
                add,
                terms,
            } => {
                begin(*equation, &mut code);
                for (i, &(input, kappa, s)) in terms.iter().enumerate() {
                    code.push(Instr::Scaled {
                        add: *add || i > 0,
                        input,
                        kappa,
                        s,
                    });
                }
            }
            Op::Apply {
                equation,
                add,
                input,
            } => {
                begin(*equation, &mut code);
                code.push(Instr::Apply {
                    add: *add,
                    input: *input,
                });
            }
            Op::Zero { equation } => {
                begin(*equation, &mut code);
                code.push(Instr::Zero);
            }
        }
    }
    if let Some(done) = open {
        code.push(Instr::Store { equation: done });
    }
    code
}

/// How many rows of each kind a plan's instructions index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Bounds {
    /// States (and rates).
    pub(super) states: usize,
    /// Monomial rows of a block, the row of ones included.
    pub(super) mono_rows: usize,
    /// Input monomial rows.
    pub(super) input_monomials: usize,
    /// Weight rows.
    pub(super) weights: usize,
    /// Entries of κ.
    pub(super) kappas: usize,
}

impl Bounds {
    /// Whether every index of `code` is within these bounds.
    pub(super) fn admits(&self, code: &[Instr]) -> bool {
        let row = |r: Row| match r {
            Row::State(s) => s < self.states,
            Row::Mono(m) => m < self.mono_rows,
        };
        code.iter().all(|ins| match *ins {
            Instr::Mono { dst, a, var } => dst < self.mono_rows && row(a) && var < self.states,
            Instr::Term { kappa, s, .. } | Instr::Inner { kappa, s, .. } => {
                kappa < self.kappas && row(s)
            }
            Instr::Weighted { weight, s, .. } => weight < self.weights && row(s),
            Instr::Scaled {
                input, kappa, s, ..
            } => input < self.input_monomials && kappa < self.kappas && row(s),
            Instr::Apply { input, .. } => input < self.input_monomials,
            Instr::Zero => true,
            Instr::Store { equation } => equation < self.states,
        })
    }

    /// Whether the buffers of a block of `width` lanes from `base` hold these bounds.
    pub(super) fn holds<T>(
        &self,
        rows: &Rows<'_, T>,
        base: usize,
        width: usize,
        mono: &[T],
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
            && mono.len() >= self.mono_rows * width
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
        code: &[Instr],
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
/// `$L` its lanes, `$NV` packs per block and `$each` how to repeat over them, then its
/// operations (load, store, splat, add, mul, no flags, flag, any) and the runner's arguments.
macro_rules! run_block {
    ($T:ty, $V:ty, $L:expr, $NV:expr, $each:ident, $load:expr, $store:expr, $splat:expr,
     $add:expr, $mul:expr, $no_flags:expr, $flag:expr, $any:expr,
     $code:expr, $rows:expr, $base:expr, $mono:expr, $sink:expr) => {{
        let (rows, base, mono, sink) = ($rows, $base, $mono, $sink);
        let width = $NV * $L;
        let lanes = rows.lanes;
        // What makes the unchecked accesses below sound: every index of `code` is within
        // `rows.bounds` (checked when the plan was built), and the buffers hold that much.
        assert!(rows.bounds.holds(rows, base, width, &*mono, sink));
        let zero = $splat(<$T as Real>::from_f64(0.0));
        let mut acc = [zero; $NV];
        let mut inner = [zero; $NV];
        let mut flags = $no_flags;
        // The block's packs of a row from `at`, and into one.
        macro_rules! ld {
            ($v:expr, $at:expr) => {{
                let at = $at;
                // SAFETY: within the extent checked on entry (`rows.bounds`, see `Bounds`).
                let s = unsafe { $v.get_unchecked(at..at + width) };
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
                let s = unsafe { $out.get_unchecked_mut(at..at + width) };
                $each!($NV, j => {
                    $store(p[j], &mut s[j * $L..]);
                });
            }};
        }
        macro_rules! src {
            ($s:expr) => {
                match $s {
                    Row::State(s) => ld!(rows.x, s * lanes + base),
                    Row::Mono(m) => ld!(mono, m * width),
                }
            };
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
        for ins in $code {
            match *ins {
                Instr::Mono { dst, a, var } => {
                    let (a, v) = (src!(a), ld!(rows.x, var * lanes + base));
                    let mut m = a;
                    $each!($NV, j => {
                        m[j] = $mul(a[j], v[j]);
                    });
                    st!(m, mono, dst * width);
                }
                Instr::Term { add, kappa, s } => {
                    let (k, s) = ($splat(<$T as Real>::from_f64(*unsafe { rows.kappa.get_unchecked(kappa) })), src!(s));
                    accumulate!(acc, add, |j| $mul(k, s[j]));
                }
                Instr::Weighted { add, weight, s } => {
                    let (w, s) = (ld!(rows.w, weight * lanes + base), src!(s));
                    accumulate!(acc, add, |j| $mul(w[j], s[j]));
                }
                Instr::Scaled {
                    add,
                    input,
                    kappa,
                    s,
                } => {
                    let u = ld!(rows.u, input * lanes + base);
                    let (k, s) = ($splat(<$T as Real>::from_f64(*unsafe { rows.kappa.get_unchecked(kappa) })), src!(s));
                    accumulate!(acc, add, |j| $mul(u[j], $mul(k, s[j])));
                }
                Instr::Inner { add, kappa, s } => {
                    let (k, s) = ($splat(<$T as Real>::from_f64(*unsafe { rows.kappa.get_unchecked(kappa) })), src!(s));
                    accumulate!(inner, add, |j| $mul(k, s[j]));
                }
                Instr::Apply { add, input } => {
                    let u = ld!(rows.u, input * lanes + base);
                    accumulate!(acc, add, |j| $mul(u[j], inner[j]));
                }
                Instr::Zero => acc = [zero; $NV],
                Instr::Store { equation } => {
                    let at = equation * lanes + base;
                    match sink {
                        Sink::Rates(out) => st!(acc, out, at),
                        Sink::Euler { next, scale } => {
                            let (x, h) = (ld!(rows.x, at), $splat(*scale));
                            let mut v = x;
                            $each!($NV, j => {
                                v[j] = $add(x[j], $mul(h, acc[j]));
                                flags = $flag(v[j], flags);
                            });
                            st!(v, next, at);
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
pub(super) struct Packs<P, const NV: usize>(std::marker::PhantomData<P>);

impl<T: Real, P: Pack<T>, const NV: usize> Runner<T> for Packs<P, NV> {
    const WIDTH: usize = NV * P::LANES;
    #[inline(always)]
    fn run(
        code: &[Instr],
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
    use super::{Instr, Row, Rows, Runner, Sink};
    use crate::integrate::Real;
    use crate::simulate::pack::{ABS, INF, LIFT};
    use std::arch::x86_64::*;

    /// Four packs of four doubles (AVX2): 16 lanes per block.
    pub(in crate::simulate) struct Avx2Blocks;

    /// Eight packs of eight doubles (AVX-512F): 64 lanes per block (the accumulator and the
    /// inner sum take 16 of the 32 registers).
    pub(in crate::simulate) struct Avx512Blocks;

    #[target_feature(enable = "avx2")]
    fn run_avx2(
        code: &[Instr],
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
            unrolled4,
            // SAFETY (loads and stores): the slices hold at least 4 values.
            |s: &[f64]| unsafe { _mm256_loadu_pd(s[..4].as_ptr()) },
            |v: __m256d, s: &mut [f64]| unsafe { _mm256_storeu_pd(s[..4].as_mut_ptr(), v) },
            |v: f64| _mm256_set1_pd(v),
            |a, b| _mm256_add_pd(a, b),
            |a, b| _mm256_mul_pd(a, b),
            _mm256_setzero_si256(),
            |v: __m256d, f: __m256i| {
                let a = _mm256_and_si256(_mm256_castpd_si256(v), _mm256_set1_epi64x(ABS as i64));
                _mm256_or_si256(f, _mm256_add_epi64(a, _mm256_set1_epi64x(LIFT as i64)))
            },
            |f: __m256i| _mm256_movemask_pd(_mm256_castsi256_pd(f)) != 0,
            code,
            rows,
            base,
            mono,
            sink
        )
    }

    #[target_feature(enable = "avx512f")]
    fn run_avx512(
        code: &[Instr],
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
        const WIDTH: usize = 16;
        #[inline(always)]
        fn run(
            code: &[Instr],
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
            code: &[Instr],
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
