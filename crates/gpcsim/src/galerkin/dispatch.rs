//! Which compiled variant of the online kernels runs, chosen once in the offline phase.
//!
//! ```text
//! Portable   baseline x86-64 (or any target): multiply and add unfused
//! Avx2Fma    the right-hand side compiled for AVX2+FMA, state products in 256-bit FMAs
//! Avx512     as Avx2Fma, state products in 512-bit FMAs (AVX-512F)
//! ```
//!
//! [`Galerkin::new`](super::Galerkin::new) takes [`KernelPath::detect`], the widest path the
//! CPU runs; [`Galerkin::with_kernel_path`](super::Galerkin::with_kernel_path) picks another
//! (e.g. the portable one, to check it), refusing one the CPU lacks. The online step then reads
//! the choice instead of testing CPU features on every call. The paths differ only in the
//! state products' rounding (a fused multiply-add rounds once, and the AVX2+FMA kernels sum a
//! class's entries in pairs that share a basis index, in another order): every path agrees
//! with the others to rounding, and [`Galerkin::predict_many`](super::Galerkin::predict_many) is bit for
//! bit [`Galerkin::predict`](super::Galerkin::predict) on the same path.
//!
//! ## Reference
//! Intel, *Intel 64 and IA-32 Architectures Optimization Reference Manual*, 2023, ch. 2 and 18
//! (the FMA units, AVX-512).

/// A compiled variant of the online kernels, chosen once in the offline phase.
///
/// ```text
/// Portable   baseline code of the target: multiply and add unfused
/// Avx2Fma    the right-hand side compiled for AVX2+FMA, state products in 256-bit FMAs
/// Avx512     as Avx2Fma, state products in 512-bit FMAs (AVX-512F)
/// ```
///
/// [`Galerkin::new`](super::Galerkin::new) takes [`KernelPath::detect`];
/// [`Galerkin::with_kernel_path`](super::Galerkin::with_kernel_path) picks another. The paths
/// differ only in the state products' rounding (a fused multiply-add rounds once; AVX2+FMA
/// also sums in another order), and
/// [`Galerkin::predict_many`](super::Galerkin::predict_many) is bit for bit
/// [`Galerkin::predict`](super::Galerkin::predict) on the same path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[non_exhaustive]
pub enum KernelPath {
    /// Baseline code for any CPU of the target: multiply and add unfused.
    Portable,
    /// AVX2 with FMA (x86-64).
    Avx2Fma,
    /// AVX-512F state products, the rest as [`KernelPath::Avx2Fma`] (x86-64).
    Avx512,
}

impl KernelPath {
    /// Every path, narrowest first.
    pub const ALL: [KernelPath; 3] = [Self::Portable, Self::Avx2Fma, Self::Avx512];

    /// The widest path this CPU runs.
    ///
    /// ```
    /// use gpcsim::galerkin::KernelPath;
    /// assert!(KernelPath::detect().is_supported());
    /// assert!(KernelPath::Portable.is_supported());
    /// ```
    pub fn detect() -> Self {
        [Self::Avx512, Self::Avx2Fma]
            .into_iter()
            .find(|p| p.is_supported())
            .unwrap_or(Self::Portable)
    }

    /// Whether this CPU runs the path.
    pub fn is_supported(self) -> bool {
        match self {
            Self::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2Fma => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => {
                Self::Avx2Fma.is_supported() && std::arch::is_x86_feature_detected!("avx512f")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Whether the right-hand side runs as code compiled for AVX2+FMA.
    #[inline(always)]
    pub(super) fn has_avx2_fma(self) -> bool {
        matches!(self, Self::Avx2Fma | Self::Avx512)
    }

    /// The path's name, as `gpcsim bench` prints it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Avx2Fma => "AVX2+FMA",
            Self::Avx512 => "AVX-512F",
        }
    }
}

impl std::fmt::Display for KernelPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
