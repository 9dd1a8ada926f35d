//! Families of non-Askey measures: recurrence tables computed once and interned.
//!
//! An input whose law has no Askey family (lognormal, truncated normal, Weibull, triangular,
//! empirical) gets the orthogonal polynomials of its own measure (*arbitrary polynomial chaos*,
//! aPC): the recurrence (αₖ, βₖ) of its standardised variable z = (x − mean)/std, computed by
//! [`lanczos`](super::stieltjes::lanczos) on a high-accuracy discretisation (see
//! [`crate::distribution`]) and checked against the discretised Stieltjes procedure.
//!
//! [`Family`](super::Family) is `Copy` and compared everywhere by value, so a custom family is a
//! [`CustomId`]: a reference to a table in an append-only, process-wide registry. Tables are
//! *interned* by a key holding the distribution's exact parameters (their bits), so that equal
//! inputs share one family — equal families are what the tensor, basis and Galerkin code compare
//! to reuse rules and tables — and each table is computed once per process. Tables are never
//! removed (a table lives as long as any family might refer to it); their number is bounded by
//! the number of distinct distributions a process builds.
//!
//! ```
//! use gpcsim::family::{custom::CustomId, Family};
//! // A two-point measure, standardised: z = ±1 with weights 1/2.
//! let two_points = || Ok((vec![-1.0, 1.0], vec![0.5, 0.5]));
//! let id = CustomId::intern("doc".into(), "two points".into(), (-1.0, 1.0), 10, two_points)
//!     .unwrap();
//! // Two points give two terms (β₁ needs both), so rules of at most one point.
//! let f = Family::Custom(id);
//! assert_eq!(f.max_points(), Some(1));
//! assert!((f.beta(1) - 1.0).abs() < 1e-15);
//! ```
//!
//! ## Reference
//! S. Oladyshkin, W. Nowak, *Data-driven uncertainty quantification using the arbitrary
//! polynomial chaos expansion*, Reliab. Eng. Syst. Saf. 106 (2012) 179–190; W. Gautschi,
//! *Orthogonal Polynomials: Computation and Approximation*, Oxford 2004, §2.2.

use super::{FamilyError, stieltjes};
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// Most recurrence terms a custom table holds: the largest Gauss rule of a custom family has
/// `MAX_TABLE_TERMS − 1` points, its largest polynomial degree is `MAX_TABLE_TERMS − 1`.
pub const MAX_TABLE_TERMS: usize = 101;

/// Lanczos and Stieltjes must agree to this (relative to βₖ, and to √βₖ for αₖ) on every
/// term kept: two independent computations of the same numbers, each good to ~10⁻¹³.
const STIELTJES_AGREEMENT: f64 = 1e-9;

/// A computed recurrence table of one measure.
#[derive(Debug)]
pub struct CustomTable {
    id: u32,
    label: String,
    support: (f64, f64),
    alpha: Vec<f64>,
    beta: Vec<f64>,
}

/// A handle to an interned recurrence table; `Copy`, compared by identity (equal parameters
/// give the same table, see the [module documentation](self)).
#[derive(Clone, Copy)]
pub struct CustomId(&'static CustomTable);

impl PartialEq for CustomId {
    fn eq(&self, other: &Self) -> bool {
        self.0.id == other.0.id
    }
}

impl std::fmt::Debug for CustomId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CustomId({}: {})", self.0.id, self.0.label)
    }
}

type Registry = Mutex<HashMap<String, &'static CustomTable>>;

fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| Mutex::new(HashMap::new()))
}

impl CustomId {
    /// The table for `key`, computing it on first use from the discrete measure that
    /// `discretise` returns (nodes in the standardised variable, weights ≥ 0): `terms` terms
    /// (rules of up to `terms − 1` points), fewer if the measure has fewer points, at most
    /// [`MAX_TABLE_TERMS`]. `label` describes the measure, `support` is its support in the
    /// standardised variable.
    ///
    /// # Errors
    ///
    /// The error of `discretise`, [`FamilyError::DiscreteMeasure`] for a measure of fewer than
    /// two points, and [`FamilyError::RecurrenceDisagrees`] when Lanczos and Stieltjes disagree.
    pub fn intern(
        key: String,
        label: String,
        support: (f64, f64),
        terms: usize,
        discretise: impl FnOnce() -> Result<(Vec<f64>, Vec<f64>), FamilyError>,
    ) -> Result<Self, FamilyError> {
        // Held while building, so a table is computed once even when threads race for it.
        let mut map = registry().lock().unwrap_or_else(|e| e.into_inner());
        if let Some(&table) = map.get(&key) {
            return Ok(Self(table));
        }
        let (nodes, weights) = discretise()?;
        let positive = weights.iter().filter(|&&w| w > 0.0).count();
        let terms = positive.min(terms).min(MAX_TABLE_TERMS);
        if terms < 2 {
            return Err(FamilyError::DiscreteMeasure {
                nodes: nodes.len(),
                positive,
                terms: 2,
            });
        }
        let rec = stieltjes::lanczos(&nodes, &weights, terms)?;
        let check = stieltjes::stieltjes(&nodes, &weights, terms)?;
        for k in 0..terms {
            let scale = rec.beta[k.max(1)].sqrt();
            let da = (rec.alpha[k] - check.alpha[k]).abs() / scale;
            let db = (rec.beta[k] - check.beta[k]).abs() / rec.beta[k];
            if !(da <= STIELTJES_AGREEMENT && db <= STIELTJES_AGREEMENT) {
                return Err(FamilyError::RecurrenceDisagrees {
                    term: k,
                    difference: da.max(db),
                });
            }
        }
        let table: &'static CustomTable = Box::leak(Box::new(CustomTable {
            id: u32::try_from(map.len()).unwrap_or(u32::MAX),
            label,
            support,
            alpha: rec.alpha,
            beta: rec.beta,
        }));
        map.insert(key, table);
        Ok(Self(table))
    }

    /// αₖ, or NaN beyond the table (see [`CustomId::len`]).
    pub fn alpha(&self, k: usize) -> f64 {
        self.0.alpha.get(k).copied().unwrap_or(f64::NAN)
    }
    /// βₖ (β₀ = 1), or NaN beyond the table.
    pub fn beta(&self, k: usize) -> f64 {
        self.0.beta.get(k).copied().unwrap_or(f64::NAN)
    }
    /// Number of recurrence terms held: rules of up to `len() − 1` points and polynomials of
    /// degree up to `len() − 1`.
    pub fn len(&self) -> usize {
        self.0.alpha.len()
    }
    /// Never true: a table holds at least two terms.
    pub fn is_empty(&self) -> bool {
        self.0.alpha.is_empty()
    }
    /// The measure, as given to [`CustomId::intern`].
    pub fn label(&self) -> &str {
        &self.0.label
    }
    /// The support of the standardised variable.
    pub fn support(&self) -> (f64, f64) {
        self.0.support
    }
}
