//! Packs: a few lanes held in one register, the unit of the block kernel (`simulate/block.rs`).
//!
//! A pack is `LANES` values with elementwise IEEE add and multiply (never fused: Rust does not
//! contract `a*b + c`), loads and stores of consecutive values, and a finiteness flag. It is
//! a plain array `[T; N]`, so the same code serves every instruction set and the
//! operation-counting tests: compiled inside a kernel built for AVX-512 (`dispatch.rs`), an
//! `[f64; 8]` is one register and each of its loops one instruction; `[f64; 4]` is one AVX2
//! register, `[f64; 2]` one SSE2 register. Every lane sees the same IEEE operations, so every
//! pack gives the same bits.
//!
//! Non-finiteness: with `a` the bits of `|v|` as an unsigned integer, `v` is ±∞ or NaN exactly
//! when `a ≥` the bits of `+∞` (`2⁶³ − 2⁵²`); the flags keep the largest `a` (an AND and an
//! unsigned maximum per register). AVX2, which has no unsigned 64-bit maximum, flags with
//! `v − v` instead: `+0` where `v` is finite, NaN where it is ±∞ or NaN, summed into the
//! flags, which turn NaN once any value was (a subtraction and an addition per register).

use crate::integrate::Real;

/// Bits of `|v|`.
pub(super) const ABS: u64 = !(1 << 63);
/// The bits of `+∞`: those of `|v|` reach it exactly when `v` is ±∞ or NaN.
pub(super) const INF: u64 = 0x7ff0_0000_0000_0000;

/// `LANES` values in registers.
pub(super) trait Pack<T: Real>: Copy {
    /// Values per pack.
    const LANES: usize;
    /// The accumulated finiteness of the values flagged so far.
    type Flags: Copy;
    /// The first `LANES` values of `s` (which must hold that many).
    fn load(s: &[T]) -> Self;
    /// Into the first `LANES` values of `s`.
    fn store(self, s: &mut [T]);
    /// `v` in every lane.
    fn splat(v: T) -> Self;
    /// Lane by lane `self + o`.
    fn add(self, o: Self) -> Self;
    /// Lane by lane `self · o`.
    fn mul(self, o: Self) -> Self;
    /// Nothing flagged yet.
    fn no_flags() -> Self::Flags;
    /// `flags` with this pack's values added.
    fn flag(self, flags: Self::Flags) -> Self::Flags;
    /// Whether any flagged value was non-finite.
    fn any(flags: Self::Flags) -> bool;
}

impl<T: Real, const N: usize> Pack<T> for [T; N] {
    const LANES: usize = N;
    type Flags = u64;
    #[inline(always)]
    fn load(s: &[T]) -> Self {
        let s = &s[..N];
        let mut v = [s[0]; N];
        for (v, &s) in v.iter_mut().zip(s) {
            *v = s;
        }
        v
    }
    #[inline(always)]
    fn store(self, s: &mut [T]) {
        s[..N].copy_from_slice(&self);
    }
    #[inline(always)]
    fn splat(v: T) -> Self {
        [v; N]
    }
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        for (a, b) in self.iter_mut().zip(o) {
            *a = *a + b;
        }
        self
    }
    #[inline(always)]
    fn mul(mut self, o: Self) -> Self {
        for (a, b) in self.iter_mut().zip(o) {
            *a = *a * b;
        }
        self
    }
    #[inline(always)]
    fn no_flags() -> u64 {
        0
    }
    #[inline(always)]
    fn flag(self, mut flags: u64) -> u64 {
        for v in self {
            flags = flags.max(v.to_f64().to_bits() & ABS);
        }
        flags
    }
    #[inline(always)]
    fn any(flags: u64) -> bool {
        flags >= INF
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flags_catch_exactly_inf_and_nan() {
        for v in crate::simulate::tests::EDGE_VALUES {
            let flags = [1.0, v].flag(<[f64; 2]>::no_flags());
            assert_eq!(<[f64; 2]>::any(flags), !v.is_finite(), "{v}");
            let flags = [2.0].flag(flags);
            assert_eq!(<[f64; 1]>::any(flags), !v.is_finite(), "{v} then 2");
        }
    }
}
