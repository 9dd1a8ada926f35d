//! Surrogates: a PCE with named inputs and outputs that can be saved, read back, evaluated,
//! sampled and queried for statistics.
//!
//! A [`Surrogate`] of K outputs over d independent inputs x = (x₁, …, x_d) is
//!
//! ```text
//! y_o(x) = Σ_α c_{o,α} Φ_α(ξ(x)),     ξ_j = (x_j − shift_j) / scale_j
//! ```
//!
//! with Φ_α the orthonormal products of each input's Askey family ([`crate::basis`]) and ξ_j the
//! standard variable of input j ([`Distribution::to_standard`]).
//!
//! **Dependent or transformed inputs.** A surrogate may carry an [`InputMap`] x = T(ξ) (a
//! Gaussian copula over some inputs, Hermite germs; [`Surrogate::with_input_map`]). Its PCE is
//! then over the independent germ ξ: [`Surrogate::evaluate_many`] takes x, maps it back by
//! ξ = T⁻¹(x) ([`InputMap::inverse`]) and evaluates; sampling ([`Surrogate::sample`], hence
//! quantiles and exceedances) draws the germ; Sobol' indices from the coefficients are the
//! germ's ([`InputMap::germ_notes`] says which input each germ variable belongs to). With
//! independent native germs ([`Surrogate::new`]) all this is the affine map above.
//!
//! It is written as
//! `surrogate.json`, a versioned JSON document described in `docs/surrogate-format.md`
//! ([`FORMAT_VERSION`]); [`Surrogate::from_json`] reads it strictly: an unknown version or kind,
//! unknown fields, distribution parameters that the validated constructors refuse, a family that
//! does not match its distribution, a repeated multi-index, coefficient arrays of the wrong
//! length and non-finite numbers are errors naming the file and the field.
//!
//! ```
//! use gpcsim::basis::Basis;
//! use gpcsim::distribution::{Normal, Uniform};
//! use gpcsim::pce::Pce;
//! use gpcsim::surrogate::{ErrorMeasures, NamedInput, Surrogate, SurrogateSource};
//! use std::sync::Arc;
//! let inputs = vec![
//!     NamedInput::new("a", Normal::new(1.0, 0.5).unwrap()),
//!     NamedInput::new("b", Uniform::new(0.0, 2.0).unwrap()),
//! ];
//! // y = 3 + 2 ξ_a + ξ_b: mean 3, variance 5
//! let basis = Arc::new(Basis::total_degree(2, 1).unwrap());
//! let families = inputs.iter().map(|i| i.distribution.family()).collect();
//! let pce = Pce::new(basis, families, 1, vec![3.0, 2.0, 1.0]).unwrap();
//! let s = Surrogate::new(inputs, vec!["y".into()], pce, SurrogateSource::Ols,
//!                        ErrorMeasures::default(), 10).unwrap();
//! // At a = 1.5 (ξ_a = 1) and b = 2 (ξ_b = 1, φ₁ = √3 ξ for Legendre).
//! let y = s.evaluate_many(&[1.5, 2.0]).unwrap();
//! assert!((y[0] - (3.0 + 2.0 + 3f64.sqrt())).abs() < 1e-14);
//! let back = Surrogate::from_json(&s.to_json(), "memory").unwrap();
//! assert_eq!(back.pce().all_coefficients(), s.pce().all_coefficients());
//! // A point outside the uniform input's support is refused.
//! assert!(s.evaluate_many(&[1.0, 2.5]).is_err());
//! ```
//!
//! ## Reference
//! B. Sudret, *Global sensitivity analysis using polynomial chaos expansions*, Reliab. Eng. Syst.
//! Saf. 93 (2008) 964–979; D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton
//! 2010, ch. 5.

pub mod condition;
mod json;
pub mod kde;
pub mod quantile;
pub mod stats;
pub mod trajectory;

pub use condition::{Condition, ConditionError, Relation};
pub use stats::{
    Density, Moments, OutputStatistics, Probability, Quantile, StatsRequest, SurrogateStatistics,
    statistics,
};
pub use trajectory::{Bands, TrajectorySurrogate};

use crate::basis::BasisError;
use crate::distribution::{Distribution, DistributionError};
use crate::input_map::{InputMap, InputMapError};
use crate::pce::{BasisEvaluator, Pce};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// The newest version of the `surrogate.json` format: 2 adds the optional `germ` key of an
/// input and the `correlation` table. Files whose inputs are independent on their own families
/// are still written as version 1 (older readers read them); readers take versions
/// [`OLDEST_FORMAT_VERSION`] to this.
pub const FORMAT_VERSION: u32 = 2;

/// The oldest version of the format read.
pub const OLDEST_FORMAT_VERSION: u32 = 1;

/// Points per parallel chunk of [`Surrogate::evaluate_many`]; fixed so results do not depend on
/// the number of threads (each point is evaluated alone anyway).
const EVAL_CHUNK: usize = 1024;

/// An uncertain input with its name.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedInput {
    /// The name, as in the model or inputs file and CSV headers.
    pub name: String,
    /// Its distribution.
    pub distribution: Distribution,
}

impl NamedInput {
    /// An input called `name` with `distribution`.
    pub fn new(name: impl Into<String>, distribution: impl Into<Distribution>) -> Self {
        Self {
            name: name.into(),
            distribution: distribution.into(),
        }
    }
}

/// How the coefficients were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurrogateSource {
    /// Pseudo-spectral projection on a quadrature design.
    Projection,
    /// Ordinary least squares.
    Ols,
    /// Least-angle regression with hybrid OLS (sparse).
    Lars,
    /// Intrusive stochastic Galerkin.
    Galerkin,
    /// Non-intrusive collocation (projection on a Gauss or Smolyak rule).
    Collocation,
}

impl SurrogateSource {
    /// Lower-case name, as in the JSON: `projection`, `ols`, `lars`, `galerkin`, `collocation`.
    pub fn name(self) -> &'static str {
        match self {
            SurrogateSource::Projection => "projection",
            SurrogateSource::Ols => "ols",
            SurrogateSource::Lars => "lars",
            SurrogateSource::Galerkin => "galerkin",
            SurrogateSource::Collocation => "collocation",
        }
    }
}

/// How far to trust a surrogate, one entry per output where known.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ErrorMeasures {
    /// Relative leave-one-out error (mean squared LOO residual / variance of y), regression only.
    pub loo_error: Option<Vec<f64>>,
    /// Q² = 1 − relative LOO error, regression only.
    pub q2: Option<Vec<f64>>,
    /// An estimate of the truncation or discretisation error (e.g. the ODE methods' error
    /// estimate), in the output's units.
    pub error_estimate: Option<Vec<f64>>,
}

/// Why a surrogate was refused, or could not be read, written or evaluated.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SurrogateError {
    /// An error in a file or text, prefixed with where it came from.
    #[error("{origin}: {source}")]
    In {
        /// The file name (or another label) given to [`Surrogate::from_json`].
        origin: String,
        /// What is wrong.
        source: Box<SurrogateError>,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The text is not JSON of the expected shape.
    #[error("line {line}, column {column}: {message}")]
    Json {
        /// Line of the error (1-based).
        line: usize,
        /// Column of the error (1-based).
        column: usize,
        /// The parser's description.
        message: String,
    },
    /// The document's `format_version` is not between [`OLDEST_FORMAT_VERSION`] and
    /// [`FORMAT_VERSION`].
    #[error(
        "format_version {found} is not supported (this gpcsim reads versions 1 to {supported})"
    )]
    UnsupportedVersion {
        /// The version in the file.
        found: u64,
        /// [`FORMAT_VERSION`].
        supported: u32,
    },
    /// The document's `kind` is not the one expected.
    #[error("kind is \"{found}\", expected \"{expected}\"")]
    WrongKind {
        /// The kind in the file.
        found: String,
        /// `surrogate` or `trajectory`.
        expected: &'static str,
    },
    /// An input's distribution name is unknown.
    #[error(
        "input {input}: unknown distribution \"{name}\" (expected normal, uniform, gamma or beta)"
    )]
    UnknownDistribution {
        /// The input's name.
        input: String,
        /// The name given.
        name: String,
    },
    /// A distribution lacks a parameter.
    #[error("input {input}: a {distribution} distribution needs the parameter {parameter}")]
    MissingParameter {
        /// The input's name.
        input: String,
        /// The distribution's name.
        distribution: String,
        /// The missing parameter.
        parameter: &'static str,
    },
    /// A distribution has a parameter it does not take.
    #[error("input {input}: a {distribution} distribution takes no parameter {parameter}")]
    UnexpectedParameter {
        /// The input's name.
        input: String,
        /// The distribution's name.
        distribution: String,
        /// The parameter given.
        parameter: &'static str,
    },
    /// A distribution's parameters are refused by its validated constructor.
    #[error("input {input}: {source}")]
    Distribution {
        /// The input's name.
        input: String,
        /// The constructor's error.
        source: DistributionError,
    },
    /// The family written for an input is not its distribution's family.
    #[error(
        "input {input}: family \"{found}\" does not match its distribution (expected \"{expected}\")"
    )]
    FamilyMismatch {
        /// The input's name.
        input: String,
        /// The family written (or given in the PCE).
        found: String,
        /// The family of the distribution.
        expected: String,
    },
    /// A key of a newer format version in an older document.
    #[error("{key} needs format_version {needs}, the document says {found}")]
    NeedsVersion {
        /// The key (`germ`, `correlation`).
        key: &'static str,
        /// The version that introduced it.
        needs: u32,
        /// The document's version.
        found: u64,
    },
    /// A key has a value outside its choices (`germ`, a correlation `kind`).
    #[error("{field} is \"{value}\", expected {expected}")]
    UnknownValue {
        /// The field, e.g. `input x: germ`.
        field: String,
        /// The value given.
        value: String,
        /// The choices.
        expected: &'static str,
    },
    /// The input map (correlation, germs) is refused.
    #[error(transparent)]
    InputMap(#[from] InputMapError),
    /// The input map is not over the surrogate's inputs.
    #[error("the input map is over other inputs than the surrogate's")]
    MapInputs,
    /// The basis is refused (a multi-index of the wrong length, a duplicate, too high a degree).
    #[error("basis: {0}")]
    Basis(#[from] BasisError),
    /// The basis lacks the constant term (the mean).
    #[error("basis: the constant term (all zeros) is missing")]
    MissingConstant,
    /// The number of inputs differs from the dimension of the PCE.
    #[error("{inputs} inputs given for a PCE of {dims} dimensions")]
    InputCount {
        /// Inputs given.
        inputs: usize,
        /// Dimensions of the basis.
        dims: usize,
    },
    /// The number of output names differs from the PCE's outputs.
    #[error("{names} output names given for a PCE of {outputs} outputs")]
    OutputCount {
        /// Names given.
        names: usize,
        /// Outputs of the PCE.
        outputs: usize,
    },
    /// Two inputs, outputs or states have the same name, or a name is empty.
    #[error("{what} name \"{name}\" is empty or repeated")]
    BadName {
        /// `input`, `output` or `state`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// An output's coefficient array has the wrong length.
    #[error("output {output}: {got} coefficients for a basis of {expected} terms")]
    CoefficientCount {
        /// The output (or `state at step r`).
        output: String,
        /// Coefficients given.
        got: usize,
        /// Terms in the basis.
        expected: usize,
    },
    /// A coefficient is NaN or infinite (`null` in JSON).
    #[error("output {output}: coefficient {index} is not a finite number")]
    NonFiniteCoefficient {
        /// The output (or `state at step r`).
        output: String,
        /// Position of the coefficient in the basis.
        index: usize,
    },
    /// An error measure has the wrong number of entries or a non-finite one.
    #[error("error measure {measure}: {got} values for {expected} outputs, or one is not finite")]
    ErrorMeasure {
        /// `loo_error`, `q2` or `error_estimate`.
        measure: &'static str,
        /// Entries given.
        got: usize,
        /// Outputs.
        expected: usize,
    },
    /// The number of values is not a multiple of the number of inputs.
    #[error("{values} values do not make whole points of {dims} inputs")]
    PointShape {
        /// Values given.
        values: usize,
        /// Inputs per point.
        dims: usize,
    },
    /// A coordinate is NaN or infinite, or outside its input's support.
    #[error("point {point}, input {input}: {value} is outside the support [{low}, {high}]")]
    OutsideSupport {
        /// Index of the point (0-based).
        point: usize,
        /// The input's name.
        input: String,
        /// The value given.
        value: f64,
        /// Lower end of the support.
        low: f64,
        /// Upper end of the support.
        high: f64,
    },
    /// A condition or a statistic names an output the surrogate does not have.
    #[error("unknown output \"{name}\" (the outputs are {available})")]
    UnknownOutput {
        /// The name asked for.
        name: String,
        /// The outputs, comma-separated.
        available: String,
    },
    /// A requested quantile probability is outside (0, 1).
    #[error("quantile probability {p} must lie strictly between 0 and 1")]
    QuantileProbability {
        /// The probability given.
        p: f64,
    },
    /// Sample-based statistics were asked for with fewer than [`stats::MIN_SAMPLES`] samples.
    #[error("statistics need at least {min} surrogate samples, got {got}")]
    TooFewSamples {
        /// Samples asked for.
        got: usize,
        /// [`stats::MIN_SAMPLES`].
        min: usize,
    },
    /// A trajectory has an inconsistent shape (times, states and coefficients disagree).
    #[error("trajectory: {0}")]
    TrajectoryShape(&'static str),
}

impl SurrogateError {
    /// This error, prefixed with `origin` (a file name).
    pub fn within(self, origin: &str) -> Self {
        SurrogateError::In {
            origin: origin.to_string(),
            source: Box::new(self),
        }
    }
}

/// The support `[low, high]` of a distribution in physical units (±∞ where unbounded).
pub fn physical_support(d: &Distribution) -> (f64, f64) {
    d.support()
}

/// One named input per PCE dimension, the names non-empty and distinct.
pub(crate) fn check_inputs(inputs: &[NamedInput], dims: usize) -> Result<(), SurrogateError> {
    if inputs.len() != dims {
        return Err(SurrogateError::InputCount {
            inputs: inputs.len(),
            dims,
        });
    }
    check_names("input", inputs.iter().map(|i| &i.name))
}

pub(crate) fn check_names<'a>(
    what: &'static str,
    names: impl IntoIterator<Item = &'a String>,
) -> Result<(), SurrogateError> {
    let mut seen = std::collections::HashSet::new();
    for name in names {
        if name.trim().is_empty() || !seen.insert(name.as_str()) {
            return Err(SurrogateError::BadName {
                what,
                name: name.clone(),
            });
        }
    }
    Ok(())
}

/// The independent map of `inputs` (each on its own family).
pub(crate) fn independent_map(inputs: &[NamedInput]) -> InputMap {
    InputMap::independent(&system_inputs(inputs))
}

/// `inputs` as the system's inputs, which [`InputMap::new`] takes.
pub(crate) fn system_inputs(inputs: &[NamedInput]) -> Vec<crate::system::Input> {
    // `clone`, not a copy: distributions built from data need not stay `Copy`.
    #[allow(clippy::clone_on_copy)]
    inputs
        .iter()
        .map(|i| crate::system::Input {
            name: i.name.clone(),
            distribution: i.distribution.clone(),
        })
        .collect()
}

/// The named inputs of `map`.
pub(crate) fn map_inputs(map: &InputMap) -> Vec<NamedInput> {
    #[allow(clippy::clone_on_copy)]
    map.names()
        .iter()
        .zip(map.distributions())
        .map(|(n, d)| NamedInput::new(n.clone(), d.clone()))
        .collect()
}

/// Checks the PCE's families against the germ families of `map` (the inputs' own for native
/// germs, Hermite otherwise).
pub(crate) fn check_families(
    map: &InputMap,
    pce_families: &[crate::family::Family],
) -> Result<(), SurrogateError> {
    for ((name, expected), family) in map
        .names()
        .iter()
        .zip(map.germ_families())
        .zip(pce_families)
    {
        if expected != *family {
            return Err(SurrogateError::FamilyMismatch {
                input: name.clone(),
                found: json::family_text(*family),
                expected: json::family_text(expected),
            });
        }
    }
    Ok(())
}

/// Germ points ξ = T⁻¹(x) of `points` (N × d physical), checking the count, finiteness and the
/// support of every coordinate.
pub(crate) fn standardize(
    map: &InputMap,
    inputs: &[NamedInput],
    points: &[f64],
) -> Result<Vec<f64>, SurrogateError> {
    let xi = standardize_native(inputs, points)?;
    if map.is_native() {
        return Ok(xi);
    }
    let d = inputs.len();
    let mut germ = Vec::with_capacity(points.len());
    for (i, (point, native)) in points.chunks(d).zip(xi.chunks(d)).enumerate() {
        let back = map.inverse(point).map_err(|e| match e {
            InputMapError::OutsideSupport {
                input,
                value,
                low,
                high,
            } => SurrogateError::OutsideSupport {
                point: i,
                input,
                value,
                low,
                high,
            },
            e => e.into(),
        })?;
        // Native coordinates as the independent path gives them (clamped to the family).
        for (j, v) in back.into_iter().enumerate() {
            germ.push(match map.germs()[j] {
                crate::input_map::Germ::Native => native[j],
                _ => v,
            });
        }
    }
    Ok(germ)
}

/// Standard variables of `points` on each input's own family, checking the count, finiteness
/// and the support of every coordinate.
fn standardize_native(inputs: &[NamedInput], points: &[f64]) -> Result<Vec<f64>, SurrogateError> {
    let d = inputs.len();
    if d == 0 || !points.len().is_multiple_of(d) {
        return Err(SurrogateError::PointShape {
            values: points.len(),
            dims: d,
        });
    }
    let mut xi = Vec::with_capacity(points.len());
    for (k, &x) in points.iter().enumerate() {
        let input = &inputs[k % d];
        let (low, high) = physical_support(&input.distribution);
        if !(x.is_finite() && x >= low && x <= high) {
            return Err(SurrogateError::OutsideSupport {
                point: k / d,
                input: input.name.clone(),
                value: x,
                low,
                high,
            });
        }
        // Clamp: x = high maps to 1 + ε by rounding.
        let (lo, hi) = input.distribution.family().support();
        xi.push(input.distribution.to_standard(x).clamp(lo, hi));
    }
    Ok(xi)
}

/// N i.i.d. draws of the inputs (N × d physical), one seeded Xoshiro256++ stream drawn in point
/// order: the same seed gives the same points on any thread count.
pub(crate) fn draw_inputs(inputs: &[NamedInput], n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut x = Vec::with_capacity(n * inputs.len());
    for _ in 0..n {
        for input in inputs {
            x.push(input.distribution.sample(&mut rng));
        }
    }
    x
}

/// N germ points (N × d), one seeded Xoshiro256++ stream drawn in point order. For independent
/// native germs these are the standard variables of [`draw_inputs`] (the draws every earlier
/// version made); otherwise each germ variable is drawn by [`InputMap::sample_germ`].
pub(crate) fn draw_germ(map: &InputMap, inputs: &[NamedInput], n: usize, seed: u64) -> Vec<f64> {
    let d = inputs.len();
    if map.is_native() {
        let mut xi = draw_inputs(inputs, n, seed);
        for (k, x) in xi.iter_mut().enumerate() {
            *x = inputs[k % d].distribution.to_standard(*x);
        }
        return xi;
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut xi = vec![0.0; n * d];
    for point in xi.chunks_mut(d) {
        map.sample_germ_point(&mut rng, point);
    }
    xi
}

/// `Φ_α(ξ_i)` of every point (N × M, row-major), in parallel over fixed chunks.
pub(crate) fn basis_matrix(pce: &Pce, xi: &[f64]) -> Vec<f64> {
    let d = pce.basis().dims();
    let m = pce.basis().len();
    let n = xi.len() / d;
    let mut phi = vec![0.0; n * m];
    phi.par_chunks_mut(EVAL_CHUNK * m)
        .zip(xi.par_chunks(EVAL_CHUNK * d))
        .for_each(|(rows, points)| {
            let evaluator = BasisEvaluator::new(pce.basis(), pce.families());
            let mut scratch = evaluator.scratch();
            for (row, point) in rows.chunks_mut(m).zip(points.chunks(d)) {
                evaluator.eval_into(point, &mut scratch, row);
            }
        });
    phi
}

/// `Y = Φ Cᵀ`: N × K values from the N × M basis matrix and the K × M coefficients.
pub(crate) fn apply(phi: &[f64], m: usize, coefficients: &[f64], outputs: usize) -> Vec<f64> {
    let n = phi.len() / m.max(1);
    let mut y = vec![0.0; n * outputs];
    y.par_chunks_mut(EVAL_CHUNK * outputs)
        .zip(phi.par_chunks(EVAL_CHUNK * m))
        .for_each(|(ys, rows)| {
            for (yrow, row) in ys.chunks_mut(outputs).zip(rows.chunks(m)) {
                for (o, yo) in yrow.iter_mut().enumerate() {
                    let c = &coefficients[o * m..(o + 1) * m];
                    *yo = c.iter().zip(row).map(|(a, b)| a * b).sum();
                }
            }
        });
    y
}

/// A PCE with named inputs (their distributions) and outputs, how it was obtained and how far
/// to trust it. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct Surrogate {
    inputs: Vec<NamedInput>,
    map: InputMap,
    outputs: Vec<String>,
    pce: Pce,
    source: SurrogateSource,
    errors: ErrorMeasures,
    evaluations: usize,
}

impl Surrogate {
    /// A surrogate of `pce` (one basis dimension per input, one output per name), checked.
    ///
    /// # Errors
    ///
    /// [`SurrogateError::InputCount`], [`SurrogateError::OutputCount`],
    /// [`SurrogateError::BadName`] (empty or repeated names), [`SurrogateError::FamilyMismatch`]
    /// (a PCE family that is not the input's), [`SurrogateError::MissingConstant`],
    /// [`SurrogateError::NonFiniteCoefficient`], [`SurrogateError::ErrorMeasure`].
    pub fn new(
        inputs: Vec<NamedInput>,
        outputs: Vec<String>,
        pce: Pce,
        source: SurrogateSource,
        errors: ErrorMeasures,
        evaluations: usize,
    ) -> Result<Self, SurrogateError> {
        check_inputs(&inputs, pce.basis().dims())?;
        Self::with_input_map(
            independent_map(&inputs),
            outputs,
            pce,
            source,
            errors,
            evaluations,
        )
    }

    /// A surrogate of `pce` over the germ of `map` (one basis dimension per input, the PCE's
    /// families the map's [germ families](InputMap::germ_families)), one output per name.
    ///
    /// # Errors
    ///
    /// As [`Surrogate::new`]; [`SurrogateError::FamilyMismatch`] for a PCE family that is not
    /// the germ's.
    pub fn with_input_map(
        map: InputMap,
        outputs: Vec<String>,
        pce: Pce,
        source: SurrogateSource,
        errors: ErrorMeasures,
        evaluations: usize,
    ) -> Result<Self, SurrogateError> {
        let inputs = map_inputs(&map);
        let dims = pce.basis().dims();
        if inputs.len() != dims {
            return Err(SurrogateError::InputCount {
                inputs: inputs.len(),
                dims,
            });
        }
        if outputs.len() != pce.outputs() {
            return Err(SurrogateError::OutputCount {
                names: outputs.len(),
                outputs: pce.outputs(),
            });
        }
        check_names("input", inputs.iter().map(|i| &i.name))?;
        check_names("output", &outputs)?;
        check_families(&map, pce.families())?;
        if pce.basis().multi_index(0).iter().any(|&a| a != 0) {
            return Err(SurrogateError::MissingConstant);
        }
        for (o, name) in outputs.iter().enumerate() {
            if let Some(index) = pce.coefficients(o).iter().position(|c| !c.is_finite()) {
                return Err(SurrogateError::NonFiniteCoefficient {
                    output: name.clone(),
                    index,
                });
            }
        }
        for (measure, values) in [
            ("loo_error", &errors.loo_error),
            ("q2", &errors.q2),
            ("error_estimate", &errors.error_estimate),
        ] {
            if let Some(v) = values
                && (v.len() != outputs.len() || v.iter().any(|x| !x.is_finite()))
            {
                return Err(SurrogateError::ErrorMeasure {
                    measure,
                    got: v.len(),
                    expected: outputs.len(),
                });
            }
        }
        Ok(Self {
            inputs,
            map,
            outputs,
            pce,
            source,
            errors,
            evaluations,
        })
    }

    /// The inputs, in basis-dimension order.
    pub fn inputs(&self) -> &[NamedInput] {
        &self.inputs
    }
    /// How the inputs are reached from the germ the PCE is over.
    pub fn input_map(&self) -> &InputMap {
        &self.map
    }
    /// The output names, in PCE output order.
    pub fn outputs(&self) -> &[String] {
        &self.outputs
    }
    /// The expansion (over the germ: the inputs' standard variables when independent).
    pub fn pce(&self) -> &Pce {
        &self.pce
    }
    /// How the coefficients were obtained.
    pub fn source(&self) -> SurrogateSource {
        self.source
    }
    /// The error measures.
    pub fn errors(&self) -> &ErrorMeasures {
        &self.errors
    }
    /// Model evaluations spent on the fit (0 where not meaningful, e.g. Galerkin).
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }
    /// Position of the output called `name`.
    ///
    /// # Errors
    ///
    /// [`SurrogateError::UnknownOutput`], listing the outputs.
    pub fn output_index(&self, name: &str) -> Result<usize, SurrogateError> {
        self.outputs
            .iter()
            .position(|o| o == name)
            .ok_or_else(|| SurrogateError::UnknownOutput {
                name: name.to_string(),
                available: self.outputs.join(", "),
            })
    }

    /// The `surrogate.json` text (see `docs/surrogate-format.md`); numbers are written in their
    /// shortest round-trip form, so [`Surrogate::from_json`] gives the same coefficients bit for
    /// bit.
    pub fn to_json(&self) -> String {
        json::write_surrogate(self)
    }

    /// Reads a `surrogate.json` text strictly (see the [module documentation](self));
    /// `origin` (a file name) prefixes every error.
    ///
    /// # Errors
    ///
    /// [`SurrogateError::In`] wrapping what is wrong: [`SurrogateError::Json`],
    /// [`SurrogateError::UnsupportedVersion`], [`SurrogateError::WrongKind`], the distribution,
    /// basis and coefficient errors, and those of [`Surrogate::new`].
    pub fn from_json(text: &str, origin: &str) -> Result<Self, SurrogateError> {
        json::read_surrogate(text).map_err(|e| e.within(origin))
    }

    /// Writes [`Surrogate::to_json`] to `path` through a temporary name in the same folder and
    /// a rename, so that a reader never sees half a file.
    ///
    /// # Errors
    ///
    /// [`SurrogateError::Io`].
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), SurrogateError> {
        write_atomically(path.as_ref(), &self.to_json())
    }

    /// Reads a surrogate written by [`Surrogate::save`].
    ///
    /// # Errors
    ///
    /// [`SurrogateError::Io`], and those of [`Surrogate::from_json`] prefixed with the path.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SurrogateError> {
        let path = path.as_ref();
        let text = read_text(path)?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// Every output at N points given row-major in physical units (N × d): N × K values.
    ///
    /// # Errors
    ///
    /// [`SurrogateError::PointShape`] unless the values make whole points;
    /// [`SurrogateError::OutsideSupport`] for a non-finite coordinate or one outside its
    /// input's support (e.g. beyond a uniform input's bounds, or negative for a gamma input).
    pub fn evaluate_many(&self, points: &[f64]) -> Result<Vec<f64>, SurrogateError> {
        let xi = standardize(&self.map, &self.inputs, points)?;
        Ok(self.evaluate_standard(&xi))
    }

    /// Every output at N points of the standard variables ξ (N × d, unchecked): N × K values.
    /// Works through fixed chunks of points, so memory stays O(chunk × M) beyond the result.
    pub fn evaluate_standard(&self, xi: &[f64]) -> Vec<f64> {
        let d = self.inputs.len();
        let k = self.pce.outputs();
        let m = self.pce.basis().len();
        let n = xi.len() / d;
        let mut y = vec![0.0; n * k];
        y.par_chunks_mut(EVAL_CHUNK * k)
            .zip(xi.par_chunks(EVAL_CHUNK * d))
            .for_each(|(ys, points)| {
                let phi = basis_matrix(&self.pce, points);
                ys.copy_from_slice(&apply(&phi, m, self.pce.all_coefficients(), k));
            });
        y
    }

    /// N i.i.d. draws of the inputs (N × d physical), from one Xoshiro256++ stream seeded with
    /// `seed`, drawn in point order (germ points mapped by T for dependent inputs).
    pub fn sample_inputs(&self, n: usize, seed: u64) -> Vec<f64> {
        if self.map.is_native() {
            return draw_inputs(&self.inputs, n, seed);
        }
        let xi = self.sample_germ(n, seed);
        xi.chunks(self.inputs.len())
            .flat_map(|g| self.map.map(g))
            .collect()
    }

    /// N i.i.d. germ points (N × d), the ξ behind [`Surrogate::sample_inputs`].
    pub fn sample_germ(&self, n: usize, seed: u64) -> Vec<f64> {
        draw_germ(&self.map, &self.inputs, n, seed)
    }

    /// The outputs at N i.i.d. germ draws ([`Surrogate::sample_germ`]): N × K values; the
    /// same seed gives the same numbers on any thread count.
    pub fn sample(&self, n: usize, seed: u64) -> Vec<f64> {
        self.evaluate_standard(&self.sample_germ(n, seed))
    }
}

pub(crate) fn read_text(path: &Path) -> Result<String, SurrogateError> {
    std::fs::read_to_string(path).map_err(|source| SurrogateError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `text` to a temporary sibling of `path`, then renames it into place.
pub(crate) fn write_atomically(path: &Path, text: &str) -> Result<(), SurrogateError> {
    let io = |source| SurrogateError::Io {
        path: path.to_path_buf(),
        source,
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temporary = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&temporary, text).map_err(io)?;
    std::fs::rename(&temporary, path).map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        io(e)
    })
}
