//! Reproducible parallel Monte Carlo (and randomised quasi-Monte Carlo) with streaming moments.
//!
//! N input vectors `u⁽ⁱ⁾` are drawn from the inputs' distributions, each is integrated with
//! the [batch simulator](crate::simulate), and the sample mean and the sample standard deviation
//! (with N − 1) of every state at every recorded time are returned, with the standard error of
//! the mean σ̂/√N.
//!
//! ```
//! use gpcsim::{montecarlo::MonteCarlo, test_models};
//!
//! // dy/dt = −k y, y(0) = 1, k ~ U(0, 1): E[y(1)] ≈ 1 − 1/e.
//! let problem = test_models::decay_uniform();
//! let result = MonteCarlo::new(1_000, 42).unwrap().run(&problem, &mut |_, _| {}).unwrap();
//! let last = result.stats.len() - 1;
//! let (mean, se) = (result.stats.mean(last, 0), result.standard_error(last, 0));
//! assert!((mean - (1.0 - (-1.0f64).exp())).abs() < 5.0 * se, "{mean} ± {se}");
//! // The same seed gives the same bits, whatever the number of threads.
//! let again = MonteCarlo::new(1_000, 42).unwrap().run(&problem, &mut |_, _| {}).unwrap();
//! assert_eq!(again.stats, result.stats);
//! ```
//!
//! ## Reproducibility
//! Samples are split by index into fixed chunks of `chunk` samples; chunk c holds samples
//! `c·chunk …` and draws its inputs from its own stream: a `Xoshiro256PlusPlus` seeded with
//! `seed`, then jumped c times by 2¹²⁸ (`jump_ce(c, 128)`, i.e. `jump()` c times), so streams
//! never overlap. A chunk's samples run in one batch (small chunks side by side, up to four
//! per batch, to amortise the per-step costs: lanes are independent, so this changes no bit),
//! and each chunk reduces its trajectories to per-(time, state) count, mean and centred sum of
//! squares M₂ (two passes over the chunk's lanes, in an order every SIMD path keeps). Chunks
//! are processed in waves of [`WAVE`] chunks in parallel with rayon, and merged
//! *in chunk order* with Chan's formula
//!
//! ```text
//! n  = n_a + n_b
//! δ  = x̄_b − x̄_a
//! x̄  = x̄_a + δ · n_b / n
//! M₂ = M₂_a + M₂_b + δ² · n_a n_b / n
//! ```
//!
//! so the result is bit-identical for any number of threads, and memory is
//! O(WAVE × recorded steps × states) whatever N. The result does depend on `chunk` (it defines
//! the streams).
//!
//! ## Quasi-Monte Carlo
//! [`Sampling::Qmc`] uses Owen-scrambled Sobol' points (Burley 2020, `sobol_burley`), one
//! dimension per input (at most [`QMC_MAX_DIMENSIONS`]), mapped through each input's inverse CDF.
//! `sobol_burley` returns `f32` multiples of 2⁻²³ in `[0, 1)`; each is moved to the middle of
//! its cell, `p = v + 2⁻²⁴ ∈ [2⁻²⁴, 1 − 2⁻²⁴]`, which keeps p inside the open interval (finite
//! quantiles); the quantisation is far below Monte Carlo resolution. The sequence has at most
//! 2¹⁶ points per seed, so sample i uses point `i mod 2¹⁶` of the sequence scrambled with a seed
//! derived from `seed` and `⌊i / 2¹⁶⌋`: independent randomised replicates of 2¹⁶ points each.
//! Use N a power of two (or a multiple of 2¹⁶) for the best balance.
//!
//! ## References
//! T. F. Chan, G. H. Golub, R. J. LeVeque, *Updating formulae and a pairwise algorithm for
//! computing sample variances*, COMPSTAT 1982; D. Blackman, S. Vigna, *Scrambled linear
//! pseudorandom number generators*, ACM TOMS 47 (2021); B. Burley, *Practical hash-based Owen
//! scrambling*, JCGT 9(4) (2020); A. B. Owen, *Monte Carlo theory, methods and examples*, ch. 17.

use crate::distribution::DistributionError;
use crate::integrate::{Diverged, Run, SolverSettings};
use crate::simulate::dispatch::Isa;
use crate::simulate::{BatchPlan, BatchSimulator, SimulateError};
use crate::stats::Statistics;
use crate::system::{Problem, System};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use std::time::Instant;

/// Chunks processed (in parallel) per wave; fixed so that results do not depend on threads.
pub const WAVE: usize = 64;

/// Lane-buffer bytes one batch of side-by-side chunks may use. Measured on the truck with the
/// pass-by-pass kernel (184 bytes per lane) on a 48 KiB L1: 256 lanes (47 KB) ran 11 % faster
/// per sample-step than 128 (the per-step costs of the passes amortised over twice the lanes),
/// 512 (94 KB) 18 % slower. The block kernel has no per-pass cost and 136 bytes per lane (the
/// monomials live in a per-block scratch): 128 to 512 lanes all ran within 3 % (2.57–2.65 ns
/// CPU per sample-step); the truck gets three chunks (384 lanes, 52 KB).
const BATCH_BYTES: usize = 64 << 10;

/// Most chunks one batch simulates side by side.
const MAX_CHUNKS_PER_BATCH: usize = 4;

/// Sobol' dimensions available: one per input.
pub const QMC_MAX_DIMENSIONS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// Points per scrambled Sobol' sequence.
const QMC_BLOCK_BITS: u32 = 16;

/// How input vectors are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// Pseudo-random draws (Xoshiro256++ streams).
    #[default]
    Random,
    /// Owen-scrambled Sobol' points through the inverse CDFs.
    Qmc,
}

impl Sampling {
    /// The lowercase name used in model files and reports, as serialised (`random`, `qmc`).
    pub fn name(&self) -> &'static str {
        match self {
            Sampling::Random => "random",
            Sampling::Qmc => "qmc",
        }
    }
}

/// Why a Monte Carlo run was refused or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MonteCarloError {
    /// Fewer than 2 samples (no standard deviation).
    #[error("Monte Carlo needs at least 2 samples, got {samples}")]
    TooFewSamples {
        /// Samples asked for.
        samples: u64,
    },
    /// A chunk of 0 samples.
    #[error("chunk size must be at least 1 sample, got {chunk}")]
    ZeroChunk {
        /// Chunk size asked for.
        chunk: usize,
    },
    /// The simulator refused a batch.
    #[error(transparent)]
    Simulate(SimulateError),
    /// A sample's simulation diverged.
    #[error(transparent)]
    Diverged(#[from] Diverged),
    /// More inputs than Sobol' dimensions.
    #[error(
        "quasi-Monte Carlo supports at most {max} inputs (one Sobol' dimension each), the system has {inputs}"
    )]
    TooManyQmcDimensions {
        /// Inputs of the problem.
        inputs: usize,
        /// Sobol' dimensions available.
        max: usize,
    },
    /// An input's inverse CDF failed at a QMC point.
    #[error("inverse CDF of input {input} failed: {source}")]
    InverseCdf {
        /// The input's name.
        input: String,
        /// Why.
        source: DistributionError,
    },
}

/// A Monte Carlo configuration; build with [`MonteCarlo::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonteCarlo {
    samples: u64,
    seed: u64,
    sampling: Sampling,
    chunk: usize,
    settings: SolverSettings,
    checks: crate::method::Checks,
}

/// What a run returns.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloResult {
    /// Sample mean and sample standard deviation (with N − 1) of every state at every recorded
    /// time.
    pub stats: Statistics,
    /// Number of samples N.
    pub samples: u64,
    /// The seed of the streams.
    pub seed: u64,
    /// How the inputs were drawn.
    pub sampling: Sampling,
    /// Samples per chunk (it defines the streams).
    pub chunk: usize,
    /// Wall time of the whole run, in seconds.
    pub wall_seconds: f64,
    /// Adds and multiplies per sample per time step ([`BatchPlan::flops_per_sample_step`]).
    pub flops_per_sample_step: u64,
    /// `flops_per_sample_step * samples`: the whole ensemble's operations per time step.
    pub flops_per_step: u64,
}

impl MonteCarloResult {
    /// Standard error of the mean of state `s` at recorded time `r`: σ̂/√N, in the state's unit.
    pub fn standard_error(&self, r: usize, s: usize) -> f64 {
        self.stats.std(r, s) / (self.samples as f64).sqrt()
    }
    /// Standard errors of every entry, laid out like [`Statistics::std`].
    pub fn standard_errors(&self) -> Vec<f64> {
        let root = (self.samples as f64).sqrt();
        self.stats.std.iter().map(|s| s / root).collect()
    }
}

/// Count, mean and centred sum of squares of each (recorded time, state).
#[derive(Debug, Clone)]
struct Moments {
    count: u64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Moments {
    fn empty(entries: usize) -> Self {
        Self {
            count: 0,
            mean: vec![0.0; entries],
            m2: vec![0.0; entries],
        }
    }

    /// Chan et al.'s pairwise update with `other` (samples after this one's).
    fn merge(&mut self, other: &Moments) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            self.count = other.count;
            self.mean.copy_from_slice(&other.mean);
            self.m2.copy_from_slice(&other.m2);
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let fb = nb / n;
        let cross = na * fb;
        for ((ma, m2a), (&mb, &m2b)) in self
            .mean
            .iter_mut()
            .zip(self.m2.iter_mut())
            .zip(other.mean.iter().zip(&other.m2))
        {
            let delta = mb - *ma;
            *ma += delta * fb;
            *m2a += m2b + delta * delta * cross;
        }
        self.count += other.count;
    }
}

/// The summation order shared by [`sums_scalar`] and its SIMD twins: value j of the first
/// `16 ⌊n/16⌋` goes to accumulator `j mod 16`; the accumulators are combined as
/// `t_i = (a_i + a_{i+4}) + (a_{i+8} + a_{i+12})`, then `(t_0 + t_2) + (t_1 + t_3)`; the last
/// `n mod 16` values are added in order. Returns `Σ (x − c)²` with `c` given, or `Σ x` with
/// `c = None`.
#[inline(always)]
fn sums_scalar(xs: &[f64], c: Option<f64>) -> f64 {
    let mut a = [0.0f64; 16];
    let chunks = xs.chunks_exact(16);
    let rest = chunks.remainder();
    let term = |v: f64| match c {
        None => v,
        Some(c) => (v - c) * (v - c),
    };
    for ch in chunks {
        for i in 0..16 {
            a[i] += term(ch[i]);
        }
    }
    let t: [f64; 4] = std::array::from_fn(|i| (a[i] + a[i + 4]) + (a[i + 8] + a[i + 12]));
    let mut s = (t[0] + t[2]) + (t[1] + t[3]);
    for &v in rest {
        s += term(v);
    }
    s
}

/// [`sums_scalar`] of `R` rows of equal length at once, with four AVX2 accumulators of four
/// lanes per row: the same operations in the same order per row, hence bit-identical results.
/// The rows are interleaved so that the additions of one row's chains overlap the others'
/// (one row alone waits on the add latency).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sums_avx2<const R: usize>(rows: [&[f64]; R], c: Option<[f64; R]>) -> [f64; R] {
    use std::arch::x86_64::*;
    let len = rows[0].len();
    let full = len - len % 16;
    // Plain loops, not `array::map`/`from_fn`: their closures would be called out of line,
    // passing registers through memory.
    let mut rows = rows;
    for r in &mut rows {
        *r = &r[..len];
    }
    let load = |r: &[f64], j: usize| -> __m256d {
        let v = &r[j..j + 4];
        // SAFETY: `v` holds 4 values.
        unsafe { _mm256_loadu_pd(v.as_ptr()) }
    };
    let mut acc = [[_mm256_setzero_pd(); 4]; R];
    match c {
        None => {
            for j in (0..full).step_by(16) {
                for (a, row) in acc.iter_mut().zip(&rows) {
                    for (k, a) in a.iter_mut().enumerate() {
                        *a = _mm256_add_pd(*a, load(row, j + 4 * k));
                    }
                }
            }
        }
        Some(c) => {
            let mut cv = [_mm256_setzero_pd(); R];
            for (v, &c) in cv.iter_mut().zip(&c) {
                *v = _mm256_set1_pd(c);
            }
            for j in (0..full).step_by(16) {
                for ((a, row), &cv) in acc.iter_mut().zip(&rows).zip(&cv) {
                    for (k, a) in a.iter_mut().enumerate() {
                        let d = _mm256_sub_pd(load(row, j + 4 * k), cv);
                        *a = _mm256_add_pd(*a, _mm256_mul_pd(d, d));
                    }
                }
            }
        }
    }
    let mut out = [0.0; R];
    for (r, o) in out.iter_mut().enumerate() {
        let a = &acc[r];
        // Lane i of t: (a_i + a_{i+4}) + (a_{i+8} + a_{i+12}).
        let t = _mm256_add_pd(_mm256_add_pd(a[0], a[1]), _mm256_add_pd(a[2], a[3]));
        // A `match`, not `Option::map`: its closure would be another out-of-line call.
        #[allow(clippy::manual_map)]
        let centre = match c {
            None => None,
            Some(c) => Some(c[r]),
        };
        *o = finish(t, &rows[r][full..], centre);
    }
    out
}

/// [`sums_avx2`] with two AVX-512 accumulators of eight lanes per row (bit-identical too).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn sums_avx512<const R: usize>(rows: [&[f64]; R], c: Option<[f64; R]>) -> [f64; R] {
    use std::arch::x86_64::*;
    let len = rows[0].len();
    let full = len - len % 16;
    let mut rows = rows;
    for r in &mut rows {
        *r = &r[..len];
    }
    let load = |r: &[f64], j: usize| -> __m512d {
        let v = &r[j..j + 8];
        // SAFETY: `v` holds 8 values.
        unsafe { _mm512_loadu_pd(v.as_ptr()) }
    };
    let mut acc = [[_mm512_setzero_pd(); 2]; R];
    match c {
        None => {
            for j in (0..full).step_by(16) {
                for (a, row) in acc.iter_mut().zip(&rows) {
                    for (k, a) in a.iter_mut().enumerate() {
                        *a = _mm512_add_pd(*a, load(row, j + 8 * k));
                    }
                }
            }
        }
        Some(c) => {
            let mut cv = [_mm512_setzero_pd(); R];
            for (v, &c) in cv.iter_mut().zip(&c) {
                *v = _mm512_set1_pd(c);
            }
            for j in (0..full).step_by(16) {
                for ((a, row), &cv) in acc.iter_mut().zip(&rows).zip(&cv) {
                    for (k, a) in a.iter_mut().enumerate() {
                        let d = _mm512_sub_pd(load(row, j + 8 * k), cv);
                        *a = _mm512_add_pd(*a, _mm512_mul_pd(d, d));
                    }
                }
            }
        }
    }
    let mut out = [0.0; R];
    for (r, o) in out.iter_mut().enumerate() {
        let [lo, hi] = acc[r];
        // a_i + a_{i+4} (lo) and a_{i+8} + a_{i+12} (hi), for i < 4.
        let p = _mm256_add_pd(_mm512_castpd512_pd256(lo), _mm512_extractf64x4_pd::<1>(lo));
        let q = _mm256_add_pd(_mm512_castpd512_pd256(hi), _mm512_extractf64x4_pd::<1>(hi));
        // A `match`, not `Option::map`: its closure would be another out-of-line call.
        #[allow(clippy::manual_map)]
        let centre = match c {
            None => None,
            Some(c) => Some(c[r]),
        };
        *o = finish(_mm256_add_pd(p, q), &rows[r][full..], centre);
    }
    out
}

/// `(t_0 + t_2) + (t_1 + t_3)`, then the `rest` added in order: the end of the shared order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn finish(t: std::arch::x86_64::__m256d, rest: &[f64], c: Option<f64>) -> f64 {
    use std::arch::x86_64::*;
    let pair = _mm_add_pd(_mm256_castpd256_pd128(t), _mm256_extractf128_pd::<1>(t));
    let mut s = _mm_cvtsd_f64(pair) + _mm_cvtsd_f64(_mm_unpackhi_pd(pair, pair));
    for &v in rest {
        s += match c {
            None => v,
            Some(c) => (v - c) * (v - c),
        };
    }
    s
}

/// Mean and centred sum of squares `M₂ = Σ (x − x̄)²` of `lanes` values of each row of `x`
/// (row r: `x[r·stride + offset ..][..lanes]`, one per entry of `mean`; two passes), `R` rows at
/// a time through `sums` (the rest one by one through `one`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn record_rows<const R: usize>(
    x: &[f64],
    stride: usize,
    offset: usize,
    lanes: usize,
    mean: &mut [f64],
    m2: &mut [f64],
    sums: impl Fn([&[f64]; R], Option<[f64; R]>) -> [f64; R],
    one: impl Fn(&[f64], Option<f64>) -> f64,
) {
    let row = |r: usize| &x[r * stride + offset..r * stride + offset + lanes];
    let done = mean.len() / R * R;
    for (g, (m, q)) in mean
        .chunks_exact_mut(R)
        .zip(m2.chunks_exact_mut(R))
        .enumerate()
    {
        let mut rows: [&[f64]; R] = [&[]; R];
        for (i, r) in rows.iter_mut().enumerate() {
            *r = row(g * R + i);
        }
        let mut mu = sums(rows, None);
        for v in &mut mu {
            *v /= lanes as f64;
        }
        m.copy_from_slice(&mu);
        q.copy_from_slice(&sums(rows, Some(mu)));
    }
    for (r, (m, q)) in mean[done..].iter_mut().zip(&mut m2[done..]).enumerate() {
        let row = row(done + r);
        let mu = one(row, None) / lanes as f64;
        *m = mu;
        *q = one(row, Some(mu));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn record_rows_avx2(x: &[f64], at: Lanes, mean: &mut [f64], m2: &mut [f64]) {
    // Two rows at a time: 8 accumulators and their loads fill the 16 registers.
    record_rows::<2>(
        x,
        at.stride,
        at.offset,
        at.lanes,
        mean,
        m2,
        |r, c| sums_avx2(r, c),
        |r, c| sums_avx2([r], c.map(|c| [c]))[0],
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn record_rows_avx512(x: &[f64], at: Lanes, mean: &mut [f64], m2: &mut [f64]) {
    // Four rows at a time: 8 accumulators of 32 registers, enough chains to hide the latency.
    record_rows::<4>(
        x,
        at.stride,
        at.offset,
        at.lanes,
        mean,
        m2,
        |r, c| sums_avx512(r, c),
        |r, c| sums_avx512([r], c.map(|c| [c]))[0],
    )
}

/// Where a chunk's lanes sit in the rows of a batch: `lanes` values from `offset` in rows of
/// `stride`.
#[derive(Debug, Clone, Copy)]
struct Lanes {
    stride: usize,
    offset: usize,
    lanes: usize,
}

/// [`record_rows`] in `isa` (one the CPU supports); every path gives the same bits.
fn record_on(isa: Isa, x: &[f64], at: Lanes, mean: &mut [f64], m2: &mut [f64]) {
    match isa {
        Isa::Portable => record_rows::<1>(
            x,
            at.stride,
            at.offset,
            at.lanes,
            mean,
            m2,
            |r, c| [sums_scalar(r[0], c.map(|c| c[0]))],
            sums_scalar,
        ),
        // SAFETY: `isa` is only ever a path the CPU was detected to support.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { record_rows_avx2(x, at, mean, m2) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { record_rows_avx512(x, at, mean, m2) },
    }
}

/// [`record_on`] with the widest path of this CPU.
#[cfg(test)]
fn record(x: &[f64], lanes: usize, mean: &mut [f64], m2: &mut [f64]) {
    let at = Lanes {
        stride: lanes,
        offset: 0,
        lanes,
    };
    record_on(Isa::detected(), x, at, mean, m2)
}

/// SplitMix64 finaliser, to derive seeds.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The scrambling seed of Sobol' block `block` (samples `block * 2^16 ..`).
fn qmc_seed(seed: u64, block: u64) -> u32 {
    (mix64(mix64(seed) ^ block) >> 32) as u32
}

/// The random stream of chunk `c`: `seed`, then `c` jumps of 2¹²⁸ (what a run hands chunk
/// `c`; a run obtains them by successive [`Xoshiro256PlusPlus::jump`]s, which is cheaper).
///
/// ```
/// use gpcsim::montecarlo::chunk_stream;
/// let mut jumped = chunk_stream(7, 0);
/// jumped.jump();
/// jumped.jump();
/// assert_eq!(chunk_stream(7, 2), jumped);
/// ```
pub fn chunk_stream(seed: u64, c: u64) -> Xoshiro256PlusPlus {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    if c > 0 {
        rng.jump_ce(c, 128);
    }
    rng
}

/// Per-thread state of a run.
struct Worker {
    sim: BatchSimulator,
    inputs: Vec<f64>,
}

impl MonteCarlo {
    /// Samples per chunk unless set: one batch of the simulator (fits in L1 for small systems).
    pub const DEFAULT_CHUNK: usize = 128;

    /// `samples` (at least 2) pseudo-random samples from `seed`, in chunks of
    /// [`MonteCarlo::DEFAULT_CHUNK`], forward Euler, every step recorded.
    ///
    /// # Errors
    ///
    /// [`MonteCarloError::TooFewSamples`] if `samples < 2`.
    pub fn new(samples: u64, seed: u64) -> Result<Self, MonteCarloError> {
        if samples < 2 {
            return Err(MonteCarloError::TooFewSamples { samples });
        }
        Ok(Self {
            samples,
            seed,
            sampling: Sampling::Random,
            chunk: Self::DEFAULT_CHUNK,
            settings: SolverSettings::default(),
            checks: crate::method::Checks::default(),
        })
    }
    /// The same configuration with `checks` (the tolerance its standard errors are judged
    /// against).
    pub fn with_checks(mut self, checks: crate::method::Checks) -> Self {
        self.checks = checks;
        self
    }
    /// The checks.
    pub fn checks(&self) -> &crate::method::Checks {
        &self.checks
    }
    /// The same configuration integrating with `settings`.
    pub fn with_settings(mut self, settings: SolverSettings) -> Self {
        self.settings = settings;
        self
    }
    /// How each sample is integrated.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }
    /// The same configuration drawing its inputs by `sampling`.
    pub fn with_sampling(mut self, sampling: Sampling) -> Self {
        self.sampling = sampling;
        self
    }
    /// Samples per chunk (at least 1); it defines the random streams, hence the result.
    ///
    /// # Errors
    ///
    /// [`MonteCarloError::ZeroChunk`] if `chunk` is 0.
    pub fn with_chunk(mut self, chunk: usize) -> Result<Self, MonteCarloError> {
        if chunk == 0 {
            return Err(MonteCarloError::ZeroChunk { chunk });
        }
        self.chunk = chunk;
        Ok(self)
    }
    /// Number of samples N.
    pub fn samples(&self) -> u64 {
        self.samples
    }
    /// The seed of the streams.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// How the inputs are drawn.
    pub fn sampling(&self) -> Sampling {
        self.sampling
    }
    /// Samples per chunk.
    pub fn chunk(&self) -> usize {
        self.chunk
    }

    /// Runs all samples of `problem`; `progress(done, total)` is called (from the calling
    /// thread) after every wave. See the module for an example.
    ///
    /// # Errors
    ///
    /// [`MonteCarloError::TooManyQmcDimensions`] for QMC over more than
    /// [`QMC_MAX_DIMENSIONS`] inputs; [`MonteCarloError::InverseCdf`] if an inverse CDF fails
    /// at a QMC point; [`MonteCarloError::Diverged`] if a sample's simulation becomes non-finite
    /// (with the sample's index and input values in [`Run::Sample`]);
    /// [`MonteCarloError::Simulate`] if the simulator refuses a batch.
    pub fn run(
        &self,
        problem: &Problem,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<MonteCarloResult, MonteCarloError> {
        self.run_grouped(problem, progress, None)
    }

    /// [`MonteCarlo::run`] with `group` chunks per batch (default
    /// [`MonteCarlo::chunks_per_batch`]); the result does not depend on it.
    fn run_grouped(
        &self,
        problem: &Problem,
        progress: &mut dyn FnMut(u64, u64),
        group: Option<usize>,
    ) -> Result<MonteCarloResult, MonteCarloError> {
        let start = Instant::now();
        let plan = BatchPlan::new(problem, self.settings);
        let group = group.unwrap_or_else(|| self.chunks_per_batch(&plan)).max(1);
        if self.sampling == Sampling::Qmc && plan.inputs() > QMC_MAX_DIMENSIONS {
            return Err(MonteCarloError::TooManyQmcDimensions {
                inputs: plan.inputs(),
                max: QMC_MAX_DIMENSIONS,
            });
        }
        let n = plan.states();
        let recorded = plan.recorded_len();
        let chunk = self.chunk as u64;
        let chunks = self.samples.div_ceil(chunk);
        let mut total = Moments::empty(recorded * n);
        // The stream of chunk c is the seed's generator jumped c times: hand them out in order.
        let mut cursor = Xoshiro256PlusPlus::seed_from_u64(self.seed);
        let mut wave_start = 0u64;
        while wave_start < chunks {
            let wave_end = (wave_start + WAVE as u64).min(chunks);
            let streams: Vec<(u64, Xoshiro256PlusPlus)> = (wave_start..wave_end)
                .map(|c| {
                    let stream = cursor.clone();
                    cursor.jump();
                    (c, stream)
                })
                .collect();
            let results: Vec<Vec<Result<Moments, MonteCarloError>>> = streams
                .par_chunks(group)
                .map_init(
                    || Worker {
                        sim: BatchSimulator::new(&plan, self.chunk * group),
                        inputs: vec![0.0; plan.inputs() * self.chunk * group],
                    },
                    |w, chunks| self.run_group(problem, &plan, chunks, w),
                )
                .collect();
            for r in results.into_iter().flatten() {
                total.merge(&r?);
            }
            progress((wave_end * chunk).min(self.samples), self.samples);
            wave_start = wave_end;
        }

        let mut stats = Statistics::with_capacity(n, recorded);
        let denom = (total.count - 1) as f64;
        let mut std = vec![0.0; n];
        let grid = plan.grid();
        for (r, k) in self
            .settings
            .recorded_steps(grid.steps())
            .into_iter()
            .enumerate()
        {
            for (s, v) in std.iter_mut().enumerate() {
                *v = (total.m2[r * n + s] / denom).sqrt();
            }
            stats.push(grid.time(k), &total.mean[r * n..(r + 1) * n], &std);
        }
        let flops_per_sample_step = plan.flops_per_sample_step();
        Ok(MonteCarloResult {
            stats,
            samples: self.samples,
            seed: self.seed,
            sampling: self.sampling,
            chunk: self.chunk,
            wall_seconds: start.elapsed().as_secs_f64(),
            flops_per_sample_step,
            flops_per_step: flops_per_sample_step.saturating_mul(self.samples),
        })
    }

    /// Draws chunk `c`'s inputs (`inputs[j*lanes + l]`).
    fn draw(
        &self,
        system: &System,
        c: u64,
        mut rng: Xoshiro256PlusPlus,
        at: Lanes,
        inputs: &mut [f64],
    ) -> Result<(), MonteCarloError> {
        let (lanes, stride, offset) = (at.lanes, at.stride, at.offset);
        let dists = &system.inputs;
        match self.sampling {
            Sampling::Random => {
                for l in 0..lanes {
                    for (j, input) in dists.iter().enumerate() {
                        inputs[j * stride + offset + l] = input.distribution.sample(&mut rng);
                    }
                }
            }
            Sampling::Qmc => {
                let first = c * self.chunk as u64;
                for l in 0..lanes {
                    let i = first + l as u64;
                    let seed = qmc_seed(self.seed, i >> QMC_BLOCK_BITS);
                    let index = (i & ((1 << QMC_BLOCK_BITS) - 1)) as u32;
                    for (j, input) in dists.iter().enumerate() {
                        let v = f64::from(sobol_burley::sample(index, j as u32, seed));
                        // Middle of the 2^-23 cell: inside (0, 1).
                        let p = v + f64::powi(2.0, -24);
                        inputs[j * stride + offset + l] = input
                            .distribution
                            .inverse_cdf(p)
                            .map_err(|source| MonteCarloError::InverseCdf {
                                input: input.name.clone(),
                                source,
                            })?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Draws chunk `c`'s inputs through the problem's input map: the germ first (standard
    /// normal for Hermite germs), then x = T(ξ). Per sample, germ variables are drawn in input
    /// order from the chunk's stream, so the numbers do not depend on the thread count.
    fn draw_mapped(
        &self,
        problem: &Problem,
        c: u64,
        mut rng: Xoshiro256PlusPlus,
        at: Lanes,
        inputs: &mut [f64],
    ) -> Result<(), MonteCarloError> {
        let (lanes, stride, offset) = (at.lanes, at.stride, at.offset);
        let map = problem.input_map();
        let dims = map.len();
        let mut xi = vec![0.0; dims];
        let mut x = vec![0.0; dims];
        for l in 0..lanes {
            match self.sampling {
                Sampling::Random => {
                    for (j, v) in xi.iter_mut().enumerate() {
                        *v = map.sample_germ(j, &mut rng);
                    }
                }
                Sampling::Qmc => {
                    let i = c * self.chunk as u64 + l as u64;
                    let seed = qmc_seed(self.seed, i >> QMC_BLOCK_BITS);
                    let index = (i & ((1 << QMC_BLOCK_BITS) - 1)) as u32;
                    for (j, v) in xi.iter_mut().enumerate() {
                        let u = f64::from(sobol_burley::sample(index, j as u32, seed));
                        // Middle of the 2^-23 cell: inside (0, 1).
                        *v = map
                            .germ_quantile(j, u + f64::powi(2.0, -24))
                            .map_err(|source| MonteCarloError::InverseCdf {
                                input: problem.inputs[j].name.clone(),
                                source,
                            })?;
                    }
                }
            }
            map.map_into(&xi, &mut x);
            for (j, &v) in x.iter().enumerate() {
                inputs[j * stride + offset + l] = v;
            }
        }
        Ok(())
    }

    /// Lanes of chunk `c` (the last may be partial).
    fn lanes_of(&self, c: u64) -> usize {
        let first = c * self.chunk as u64;
        (self.samples - first).min(self.chunk as u64) as usize
    }

    /// How many chunks one batch simulates side by side: as many as fit [`BATCH_BYTES`] of
    /// lane buffers, 1 to [`MAX_CHUNKS_PER_BATCH`].
    fn chunks_per_batch(&self, plan: &BatchPlan) -> usize {
        let per_chunk = (plan.bytes_per_lane() * self.chunk).max(1);
        (BATCH_BYTES / per_chunk).clamp(1, MAX_CHUNKS_PER_BATCH)
    }

    /// Simulates the consecutive chunks of `group` side by side in one batch and reduces each
    /// to its own moments. Lanes are independent, so each chunk's moments are those of running
    /// it alone. On any error the chunks are rerun one at a time, so that the error is the one
    /// of the first failing chunk, as when each runs alone.
    fn run_group(
        &self,
        problem: &Problem,
        plan: &BatchPlan,
        group: &[(u64, Xoshiro256PlusPlus)],
        w: &mut Worker,
    ) -> Vec<Result<Moments, MonteCarloError>> {
        match self.try_group(problem, plan, group, w) {
            Ok(moments) => moments.into_iter().map(Ok).collect(),
            Err(e) if group.len() == 1 => vec![Err(e)],
            Err(_) => group
                .iter()
                .map(|one| {
                    let mut alone = self.try_group(problem, plan, std::slice::from_ref(one), w)?;
                    Ok(alone.remove(0))
                })
                .collect(),
        }
    }

    /// [`MonteCarlo::run_group`] without the rerun: the first error of the batch.
    fn try_group(
        &self,
        problem: &Problem,
        plan: &BatchPlan,
        group: &[(u64, Xoshiro256PlusPlus)],
        w: &mut Worker,
    ) -> Result<Vec<Moments>, MonteCarloError> {
        let sizes: Vec<usize> = group.iter().map(|&(c, _)| self.lanes_of(c)).collect();
        let lanes: usize = sizes.iter().sum();
        let inputs = &mut w.inputs[..plan.inputs() * lanes];
        let system = problem.system();
        let mut places = Vec::with_capacity(group.len());
        let mut offset = 0;
        for ((c, stream), &size) in group.iter().zip(&sizes) {
            let at = Lanes {
                stride: lanes,
                offset,
                lanes: size,
            };
            if problem.input_map().is_native() {
                self.draw(system, *c, stream.clone(), at, inputs)?;
            } else {
                self.draw_mapped(problem, *c, stream.clone(), at, inputs)?;
            }
            places.push(at);
            offset += size;
        }
        let n = plan.states();
        let mut moments: Vec<Moments> = sizes
            .iter()
            .map(|&size| Moments {
                count: size as u64,
                ..Moments::empty(plan.recorded_len() * n)
            })
            .collect();
        let mut r = 0;
        let isa = Isa::detected();
        let result = w.sim.run(plan, inputs, lanes, &mut |_, _, x| {
            for (chunk, &at) in moments.iter_mut().zip(&places) {
                let mean = &mut chunk.mean[r * n..(r + 1) * n];
                let m2 = &mut chunk.m2[r * n..(r + 1) * n];
                record_on(isa, x, at, mean, m2);
            }
            r += 1;
        });
        match result {
            Ok(()) => Ok(moments),
            Err(SimulateError::Diverged(d)) => {
                let (lane, inputs) = crate::simulate::diverged_lane(&d, system, inputs, lanes);
                // Consecutive chunks hold consecutive samples.
                let first = group[0].0 * self.chunk as u64;
                Err(d
                    .in_run(Run::Sample {
                        sample: first + lane as u64,
                        inputs,
                    })
                    .into())
            }
            Err(e) => Err(MonteCarloError::Simulate(e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::{Distribution, Normal, Uniform};
    use crate::family::Family;
    use crate::quadrature::GaussRule;
    use crate::system::{Input, TimeGrid};
    use crate::test_models::{poly, states, term};
    use crate::tolerance::MC_STANDARD_ERRORS;

    fn problem(system: &System) -> Problem {
        Problem::new(system.clone()).unwrap()
    }

    /// Records every 100th step.
    fn every_100() -> SolverSettings {
        SolverSettings::default().with_record_every(100).unwrap()
    }

    /// dy/dt = -k y, y(0) = 1, on `[0, 1]` with Euler dt = 1e-3, recorded every 100 steps.
    fn decay(k: Distribution) -> System {
        System {
            name: "decay".into(),
            states: states(&["y"]),
            inputs: vec![Input {
                name: "k".into(),
                distribution: k,
            }],
            time_functions: vec![],
            initial: vec![poly(vec![term(1.0, None, &[], &[])])],
            rates: vec![poly(vec![term(-1.0, None, &[(0, 1)], &[(0, 1)])])],
            grid: TimeGrid::new(1.0, 1e-3).unwrap(),
        }
    }

    /// `E[(1 − k dt)^p]` for k ~ N(1, 0.1) by 600-point Gauss–Hermite: exact for p ≤ 1199 (the
    /// means), and converged to rounding for the second moments (p ≤ 2000; the integrand is
    /// close to `e^(−p k dt)`, entire).
    fn euler_moment(p: i32) -> f64 {
        let rule = GaussRule::new(Family::Hermite, 600).unwrap();
        rule.integrate(|xi| (1.0 - (1.0 + 0.1 * xi) * 1e-3).powi(p))
    }

    fn normal_k() -> Distribution {
        Normal::new(1.0, 0.1).unwrap().into()
    }

    #[test]
    fn mean_and_variance_match_the_exact_euler_solution() {
        let system = decay(normal_k());
        let mc = MonteCarlo::new(100_000, 42).unwrap();
        let res = mc
            .with_settings(every_100())
            .run(&problem(&system), &mut |_, _| {})
            .unwrap();
        assert_eq!(res.stats.len(), 11);
        assert_eq!(res.flops_per_sample_step, 3); // W*y with W = -k, + the Euler update
        assert_eq!(res.flops_per_step, 300_000);
        for r in 0..res.stats.len() {
            let steps = (r * 100) as i32;
            let mean = euler_moment(steps);
            let var = euler_moment(2 * steps) - mean * mean;
            let se = res.standard_error(r, 0);
            // At t = 0 every sample is 1: se = 0, and the rule's weights sum to 1 within 1e-15.
            assert!(
                (res.stats.mean(r, 0) - mean).abs() <= MC_STANDARD_ERRORS * se + 1e-14,
                "r {r}: {} vs {mean} (se {se})",
                res.stats.mean(r, 0)
            );
            if r == 0 {
                assert_eq!(res.stats.std(r, 0), 0.0);
            } else {
                let v = res.stats.std(r, 0).powi(2);
                assert!((v / var - 1.0).abs() < 0.03, "r {r}: var {v} vs {var}");
            }
        }
        assert_eq!(res.standard_errors()[10], res.standard_error(10, 0));
    }

    #[test]
    fn qmc_is_more_accurate_than_random_sampling() {
        let system = decay(normal_k());
        let exact = euler_moment(1000);
        let n = 4096;
        let random = MonteCarlo::new(n, 7)
            .unwrap()
            .with_settings(every_100())
            .run(&problem(&system), &mut |_, _| {})
            .unwrap();
        let qmc = MonteCarlo::new(n, 7)
            .unwrap()
            .with_sampling(Sampling::Qmc)
            .with_settings(every_100())
            .run(&problem(&system), &mut |_, _| {})
            .unwrap();
        let last = random.stats.len() - 1;
        let e_random = (random.stats.mean(last, 0) - exact).abs();
        let e_qmc = (qmc.stats.mean(last, 0) - exact).abs();
        let se = random.standard_error(last, 0);
        assert!(e_random < MC_STANDARD_ERRORS * se);
        assert!(e_qmc < 0.05 * se, "qmc error {e_qmc}, random se {se}");
        // Root-mean-square errors over 8 seeds each.
        let rmse = |sampling: Sampling| {
            let sq: f64 = (0..8)
                .map(|seed| {
                    let r = MonteCarlo::new(n, 100 + seed)
                        .unwrap()
                        .with_sampling(sampling)
                        .with_settings(every_100())
                        .run(&problem(&system), &mut |_, _| {})
                        .unwrap();
                    (r.stats.mean(last, 0) - exact).powi(2)
                })
                .sum();
            (sq / 8.0).sqrt()
        };
        let (r_random, r_qmc) = (rmse(Sampling::Random), rmse(Sampling::Qmc));
        assert!(
            r_qmc < 0.05 * r_random,
            "rmse qmc {r_qmc}, random {r_random}"
        );
        // Uniform inputs through the inverse CDF, beyond one Sobol' block of 2^16 points.
        let system = decay(Uniform::new(0.5, 1.5).unwrap().into());
        let qmc = MonteCarlo::new(70_000, 3)
            .unwrap()
            .with_sampling(Sampling::Qmc)
            .with_settings(every_100())
            .run(&problem(&system), &mut |_, _| {})
            .unwrap();
        let rule = GaussRule::new(Family::Legendre, 600).unwrap();
        let exact = rule.integrate(|xi| (1.0 - (1.0 + 0.5 * xi) * 1e-3).powi(1000));
        let se = qmc.standard_error(last, 0);
        assert!((qmc.stats.mean(last, 0) - exact).abs() < 0.05 * se);
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let system = decay(normal_k());
        for sampling in [Sampling::Random, Sampling::Qmc] {
            // 188 chunks of 16: three waves, a partial last chunk.
            let mc = MonteCarlo::new(3000, 11)
                .unwrap()
                .with_chunk(16)
                .unwrap()
                .with_sampling(sampling);
            let run = |threads: usize| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| {
                        mc.with_settings(every_100())
                            .run(&problem(&system), &mut |_, _| {})
                            .unwrap()
                    })
            };
            let one = run(1);
            let two = run(2);
            for (a, b) in one.stats.mean.iter().zip(&two.stats.mean) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
            for (a, b) in one.stats.std.iter().zip(&two.stats.std) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
            let other = MonteCarlo::new(3000, 12)
                .unwrap()
                .with_chunk(16)
                .unwrap()
                .with_sampling(sampling)
                .with_settings(every_100())
                .run(&problem(&system), &mut |_, _| {})
                .unwrap();
            assert_ne!(other.stats.mean, one.stats.mean);
        }
    }

    #[test]
    fn chunks_side_by_side_give_the_bits_of_chunks_alone() {
        let system = decay(normal_k());
        for sampling in [Sampling::Random, Sampling::Qmc] {
            // 63 chunks of 16, the last of 8: groups of 2 and 3 leave partial groups.
            let mc = MonteCarlo::new(1000, 5)
                .unwrap()
                .with_chunk(16)
                .unwrap()
                .with_sampling(sampling)
                .with_settings(every_100());
            let run = |group| {
                mc.run_grouped(&problem(&system), &mut |_, _| {}, Some(group))
                    .unwrap()
                    .stats
            };
            let alone = run(1);
            for group in [2, 3, 4] {
                let grouped = run(group);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&grouped.mean), bits(&alone.mean), "{group}");
                assert_eq!(bits(&grouped.std), bits(&alone.std), "{group}");
            }
        }
        // dy/dt = a y^2 from y = 1 diverges at t = 1/a: with a from 0.5 to 1.5, the samples of
        // larger a diverge first, in whichever chunk; grouped or not, the error is the first
        // failing chunk's.
        let mut blow = decay(Uniform::new(0.5, 1.5).unwrap().into());
        blow.rates = vec![poly(vec![term(1.0, None, &[(0, 1)], &[(0, 2)])])];
        blow.grid = TimeGrid::new(2.5, 1e-3).unwrap();
        let mc = MonteCarlo::new(64, 3)
            .unwrap()
            .with_chunk(8)
            .unwrap()
            .with_settings(every_100());
        let err = |group| {
            mc.run_grouped(&problem(&blow), &mut |_, _| {}, Some(group))
                .unwrap_err()
        };
        let alone = err(1);
        assert!(matches!(alone, MonteCarloError::Diverged(_)));
        for group in [2, 3, 4] {
            assert_eq!(err(group), alone, "{group}");
        }
    }

    #[test]
    fn chunk_streams_are_jumps() {
        // What run() hands out: successive jumps of one cursor.
        let mut cursor = Xoshiro256PlusPlus::seed_from_u64(5);
        for c in 0..4 {
            assert_eq!(chunk_stream(5, c), cursor);
            cursor.jump();
        }
        let mut a = chunk_stream(5, 3);
        let mut b = Xoshiro256PlusPlus::seed_from_u64(5);
        for _ in 0..3 {
            b.jump();
        }
        assert_eq!(a, b);
        use rand::Rng;
        assert_eq!(a.next_u64(), b.next_u64());
    }

    #[test]
    fn moments_merge_like_a_single_pass() {
        let xs: Vec<f64> = (0..37)
            .map(|i| (i as f64 * 0.37).sin() * 3.0 + 10.0)
            .collect();
        let mut total = Moments::empty(1);
        for part in xs.chunks(5) {
            let (mut mean, mut m2) = ([0.0], [0.0]);
            record(part, part.len(), &mut mean, &mut m2);
            let m = Moments {
                count: part.len() as u64,
                mean: mean.to_vec(),
                m2: m2.to_vec(),
            };
            total.merge(&m);
        }
        let mean = xs.iter().sum::<f64>() / 37.0;
        let m2: f64 = xs.iter().map(|x| (x - mean).powi(2)).sum();
        assert_eq!(total.count, 37);
        assert!((total.mean[0] - mean).abs() < 1e-13);
        assert!((total.m2[0] / m2 - 1.0).abs() < 1e-12);
        // Two rows at once; a constant row has M2 = 0 exactly.
        let mut rows = xs.clone();
        rows.extend(std::iter::repeat_n(2.5, 37));
        let (mut means, mut m2s) = ([0.0; 2], [0.0; 2]);
        record(&rows, 37, &mut means, &mut m2s);
        assert!((means[0] - mean).abs() < 1e-13 && (m2s[0] / m2 - 1.0).abs() < 1e-12);
        assert_eq!((means[1], m2s[1]), (2.5, 0.0));
    }

    #[test]
    fn simd_and_scalar_sums_agree_bit_for_bit() {
        for len in 1..=100 {
            let v: Vec<f64> = (0..len)
                .map(|i| (i as f64 * 0.77).sin() * 1e3 + 0.1)
                .collect();
            let exact: f64 = v.iter().sum();
            let s = sums_scalar(&v, None);
            assert!(
                (s - exact).abs() < 1e-10 * exact.abs().max(1.0),
                "len {len}"
            );
            #[cfg(target_arch = "x86_64")]
            for c in [None, Some(0.3)] {
                let scalar = sums_scalar(&v, c).to_bits();
                let w: Vec<f64> = v.iter().map(|x| x * 0.5 - 7.0).collect();
                let scalar_w = sums_scalar(&w, c.map(|c| c + 1.0)).to_bits();
                let pair = c.map(|c| [c, c + 1.0]);
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: AVX2 checked just above.
                    let [one] = unsafe { sums_avx2([&v], c.map(|c| [c])) };
                    assert_eq!(one.to_bits(), scalar, "len {len}");
                    // SAFETY: as above.
                    let [a, b] = unsafe { sums_avx2([&v, &w], pair) };
                    assert_eq!((a.to_bits(), b.to_bits()), (scalar, scalar_w), "len {len}");
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: AVX-512F checked just above.
                    let [one] = unsafe { sums_avx512([&v], c.map(|c| [c])) };
                    assert_eq!(one.to_bits(), scalar, "len {len}");
                    // SAFETY: as above.
                    let [a, b] = unsafe { sums_avx512([&v, &w], pair) };
                    assert_eq!((a.to_bits(), b.to_bits()), (scalar, scalar_w), "len {len}");
                }
            }
        }
    }

    fn whole(lanes: usize) -> Lanes {
        Lanes {
            stride: lanes,
            offset: 0,
            lanes,
        }
    }

    #[test]
    fn every_dispatch_path_records_the_same_bits() {
        // Row counts around the groups of 2 (AVX2) and 4 (AVX-512), lane counts around the
        // 16 accumulators, and the default chunk.
        for rows in 1..=9 {
            for lanes in [1, 2, 15, 16, 17, 33, 128] {
                let x: Vec<f64> = (0..rows * lanes)
                    .map(|i| (i as f64 * 0.61).cos() * 50.0 + i as f64)
                    .collect();
                let reference = {
                    let (mut m, mut q) = (vec![0.0; rows], vec![0.0; rows]);
                    record_on(Isa::Portable, &x, whole(lanes), &mut m, &mut q);
                    (m, q)
                };
                for (r, row) in x.chunks_exact(lanes).enumerate() {
                    let mean = row.iter().sum::<f64>() / lanes as f64;
                    let m2: f64 = row.iter().map(|v| (v - mean).powi(2)).sum();
                    assert!((reference.0[r] - mean).abs() <= 1e-13 * mean.abs());
                    assert!((reference.1[r] - m2).abs() <= 1e-12 * m2.max(1e-300));
                }
                // The same rows as the middle lanes of a wider batch (5 lanes before, 3 after).
                let stride = lanes + 8;
                let mut wide = vec![f64::NAN; rows * stride];
                for (w, r) in wide.chunks_exact_mut(stride).zip(x.chunks_exact(lanes)) {
                    w[5..5 + lanes].copy_from_slice(r);
                }
                let inner = Lanes {
                    stride,
                    offset: 5,
                    lanes,
                };
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                for isa in Isa::available() {
                    for (x, at) in [(&x, whole(lanes)), (&wide, inner)] {
                        let (mut m, mut q) = (vec![0.0; rows], vec![0.0; rows]);
                        record_on(isa, x, at, &mut m, &mut q);
                        assert_eq!(
                            bits(&m),
                            bits(&reference.0),
                            "{isa:?} {rows}x{lanes} {at:?}"
                        );
                        assert_eq!(
                            bits(&q),
                            bits(&reference.1),
                            "{isa:?} {rows}x{lanes} {at:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn invalid_configurations_and_divergence_are_errors() {
        assert_eq!(
            MonteCarlo::new(1, 0),
            Err(MonteCarloError::TooFewSamples { samples: 1 })
        );
        assert_eq!(
            MonteCarlo::new(10, 0).unwrap().with_chunk(0),
            Err(MonteCarloError::ZeroChunk { chunk: 0 })
        );
        let mut wide = decay(normal_k());
        let extra = wide.inputs[0].clone();
        wide.inputs = vec![extra; QMC_MAX_DIMENSIONS + 1];
        let err = MonteCarlo::new(10, 0)
            .unwrap()
            .with_sampling(Sampling::Qmc)
            .with_settings(every_100())
            .run(&problem(&wide), &mut |_, _| {})
            .unwrap_err();
        assert!(matches!(
            err,
            MonteCarloError::TooManyQmcDimensions { inputs: 257, .. }
        ));
        // dy/dt = a y^2 from y = 1 blows up at t = 1/a < 2.
        let mut blow = decay(Uniform::new(0.9, 1.1).unwrap().into());
        blow.rates = vec![poly(vec![term(1.0, None, &[(0, 1)], &[(0, 2)])])];
        blow.grid = TimeGrid::new(2.0, 1e-3).unwrap();
        let err = MonteCarlo::new(300, 1)
            .unwrap()
            .with_settings(every_100())
            .run(&problem(&blow), &mut |_, _| {})
            .unwrap_err();
        match &err {
            MonteCarloError::Diverged(Diverged {
                run: Run::Sample { sample, inputs },
                step,
                state,
                ..
            }) => {
                assert_eq!(state, "y");
                assert!(*sample < 300);
                assert!(*step > 800 && *step < 1200, "{step}");
                assert!(inputs[0].1 > 0.9 && inputs[0].1 < 1.1);
            }
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().contains("state y"));
    }

    #[test]
    fn progress_reaches_the_total() {
        let system = decay(normal_k());
        let mut seen = Vec::new();
        MonteCarlo::new(1000, 1)
            .unwrap()
            .with_chunk(8)
            .unwrap()
            .run(&problem(&system), &mut |done, total| {
                seen.push((done, total))
            })
            .unwrap();
        assert_eq!(seen, vec![(512, 1000), (1000, 1000)]);
    }

    /// `cargo test --release -p gpcsim --lib record_speed -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn record_speed() {
        let lanes = 128;
        let x: Vec<f64> = (0..4 * lanes).map(|i| (i as f64 * 0.1).sin()).collect();
        let (mut m, mut q) = ([0.0; 4], [0.0; 4]);
        let reps = 200_000;
        let start = std::time::Instant::now();
        let mut sink = 0.0;
        for _ in 0..reps {
            record(std::hint::black_box(&x), lanes, &mut m, &mut q);
            sink += m[0] + q[3];
        }
        let ns = start.elapsed().as_secs_f64() * 1e9 / (reps * lanes) as f64;
        println!("record: {ns:.3} ns per lane (4 states) ({sink})");
    }

    /// `cargo test --release -p gpcsim --lib montecarlo_speed -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn montecarlo_speed() {
        let system = crate::test_models::truck_shaped(2400);
        // GPCSIM_MC_SAMPLES=1000000 for the full-size run.
        let n = std::env::var("GPCSIM_MC_SAMPLES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(200_000);
        let res = MonteCarlo::new(n, 1)
            .unwrap()
            .run(&problem(&system), &mut |_, _| {})
            .unwrap();
        let per = res.wall_seconds * 1e9 / (n as f64 * 2400.0);
        println!(
            "{n} samples x 2400 steps on {} threads: {:.2} s, {per:.2} ns wall per sample-step, \
             {:.1} s projected for 1e6 samples",
            rayon::current_num_threads(),
            res.wall_seconds,
            res.wall_seconds * 1e6 / n as f64
        );
    }
}
