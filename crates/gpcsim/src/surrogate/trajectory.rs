//! ODE results as surrogates: the PCE of every state at every recorded step, saved as the
//! `kind: "trajectory"` variant of the surrogate format, with quantile bands and exceedance
//! probabilities over time.
//!
//! A trajectory surrogate holds, for recorded times t₀ < t₁ < … and states s,
//!
//! ```text
//! x_s(t_r, ξ) = Σ_α c_{r,s,α} Φ_α(ξ)
//! ```
//!
//! over one basis. [`TrajectorySurrogate::bands`] draws N i.i.d. germs ξ⁽ⁱ⁾ once (the inputs by
//! [`crate::distribution::Distribution::sample`] from one seeded stream, mapped to ξ), evaluates
//! the basis once per sample (the N × M matrix Φ), and at each recorded step forms the N × S
//! values `Φ C_rᵀ`; quantiles (by selection, [`super::quantile::quantiles_unsorted`]) and
//! exceedance fractions with their standard errors follow as in [`super::quantile`]. The cost
//! is N·M·d for Φ and N·M·S per step (blocked matrix products of 16 steps), nothing is sorted, and steps run in parallel with
//! results independent of the thread count. The same samples serve every step, so the bands
//! are smooth in time and their errors correlated across steps.
//!
//! ```
//! use gpcsim::basis::Basis;
//! use gpcsim::distribution::Uniform;
//! use gpcsim::pce::PceTrajectory;
//! use gpcsim::surrogate::{NamedInput, StatsRequest, SurrogateSource, TrajectorySurrogate};
//! use std::sync::Arc;
//! let input = NamedInput::new("k", Uniform::new(0.0, 2.0).unwrap());
//! let basis = Arc::new(Basis::total_degree(1, 1).unwrap());
//! let mut pce = PceTrajectory::with_capacity(basis, vec![input.distribution.family()], 1, 2);
//! pce.push(0.0, &[1.0, 0.0]);          // y = 1
//! pce.push(1.0, &[2.0, 3f64.sqrt()]);  // y = 2 + 3 ξ ~ U(−1, 5)
//! let t = TrajectorySurrogate::new(vec![input], vec!["y".into()], pce,
//!                                  SurrogateSource::Galerkin, None, 0).unwrap();
//! let back = TrajectorySurrogate::from_json(&t.to_json(), "pce.json").unwrap();
//! assert_eq!(back.trajectory().coefficients, t.trajectory().coefficients);
//! let request = StatsRequest { quantiles: vec![0.5], conditions: vec!["y > 4".parse().unwrap()],
//!                              samples: 10_000, seed: 1 };
//! let bands = t.bands(&request).unwrap();
//! assert_eq!(bands.quantile(0, 0, 0).value, 1.0);
//! let p = bands.exceedance(1, 0);
//! assert!((p.value - 1.0 / 6.0).abs() < 3.0 * p.standard_error);
//! ```
//!
//! ## Reference
//! D. Xiu, *Numerical Methods for Stochastic Computations*, Princeton 2010, ch. 6–7.

use super::condition::Condition;
use super::json::{self, CorrelationDoc, InputDoc};
use super::stats::{Probability, Quantile, StatsRequest, check_request};
use super::{
    NamedInput, Surrogate, SurrogateError, SurrogateSource, basis_matrix, check_families,
    check_inputs, check_names, draw_germ, independent_map, map_inputs, quantile,
};
use crate::input_map::InputMap;
use crate::pce::PceTrajectory;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Recorded steps per blocked product `Φ C_blockᵀ` in [`TrajectorySurrogate::bands`]: large
/// enough for an efficient matrix product, small enough (N × 16 S values) to stay in memory.
const STEP_BLOCK: usize = 16;

/// The PCE trajectory of an ODE solution with named inputs and states (see the
/// [module documentation](self)).
#[derive(Debug, Clone)]
pub struct TrajectorySurrogate {
    inputs: Vec<NamedInput>,
    map: InputMap,
    states: Vec<String>,
    trajectory: PceTrajectory,
    source: SurrogateSource,
    error_estimate: Option<Vec<f64>>,
    evaluations: usize,
}

/// Quantiles and exceedance probabilities of every state at every recorded step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bands {
    /// Recorded times.
    pub times: Vec<f64>,
    /// State names.
    pub states: Vec<String>,
    /// The quantile probabilities.
    pub probabilities: Vec<f64>,
    /// Quantiles, `[step][state][probability]` flattened.
    pub quantiles: Vec<Quantile>,
    /// The exceedance events.
    pub conditions: Vec<Condition>,
    /// Probabilities, `[step][condition]` flattened.
    pub exceedances: Vec<Probability>,
    /// Samples per step.
    pub samples: usize,
    /// Their seed.
    pub seed: u64,
}

impl Bands {
    /// Quantile `q` (index into [`Bands::probabilities`]) of state `s` at step `r`.
    ///
    /// # Panics
    ///
    /// If an index is out of range.
    pub fn quantile(&self, r: usize, s: usize, q: usize) -> &Quantile {
        let (ns, nq) = (self.states.len(), self.probabilities.len());
        assert!(s < ns && q < nq, "state {s} or quantile {q} out of range");
        &self.quantiles[(r * ns + s) * nq + q]
    }
    /// Probability of condition `c` at step `r`.
    ///
    /// # Panics
    ///
    /// If an index is out of range.
    pub fn exceedance(&self, r: usize, c: usize) -> &Probability {
        assert!(c < self.conditions.len(), "condition {c} out of range");
        &self.exceedances[r * self.conditions.len() + c]
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateDoc {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    error_estimate: Option<f64>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StepDoc {
    t: f64,
    coefficients: Vec<Vec<Option<f64>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrajectoryDoc {
    #[allow(dead_code)] // checked by the header pass
    format_version: u64,
    #[allow(dead_code)]
    kind: String,
    source: SurrogateSource,
    evaluations: usize,
    inputs: Vec<InputDoc>,
    #[serde(default)]
    correlation: Option<CorrelationDoc>,
    basis: Vec<Vec<u16>>,
    states: Vec<StateDoc>,
    steps: Vec<StepDoc>,
}

impl TrajectorySurrogate {
    /// A trajectory surrogate of `trajectory`, one input per basis dimension and one name per
    /// state; `error_estimate`, where given, has one entry per state (the largest estimated
    /// error of the mean or standard deviation over the steps, in the state's units).
    ///
    /// # Errors
    ///
    /// [`SurrogateError::InputCount`], [`SurrogateError::OutputCount`] (state names),
    /// [`SurrogateError::BadName`], [`SurrogateError::FamilyMismatch`],
    /// [`SurrogateError::MissingConstant`], [`SurrogateError::TrajectoryShape`] (coefficients
    /// or times that do not fit), [`SurrogateError::NonFiniteCoefficient`],
    /// [`SurrogateError::ErrorMeasure`].
    pub fn new(
        inputs: Vec<NamedInput>,
        states: Vec<String>,
        trajectory: PceTrajectory,
        source: SurrogateSource,
        error_estimate: Option<Vec<f64>>,
        evaluations: usize,
    ) -> Result<Self, SurrogateError> {
        check_inputs(&inputs, trajectory.basis.dims())?;
        Self::with_input_map(
            independent_map(&inputs),
            states,
            trajectory,
            source,
            error_estimate,
            evaluations,
        )
    }

    /// A trajectory surrogate over the germ of `map` (a PCE whose families are the map's
    /// [germ families](InputMap::germ_families)); see [`TrajectorySurrogate::new`].
    ///
    /// # Errors
    ///
    /// As [`TrajectorySurrogate::new`].
    pub fn with_input_map(
        map: InputMap,
        states: Vec<String>,
        trajectory: PceTrajectory,
        source: SurrogateSource,
        error_estimate: Option<Vec<f64>>,
        evaluations: usize,
    ) -> Result<Self, SurrogateError> {
        let inputs = map_inputs(&map);
        let dims = trajectory.basis.dims();
        if inputs.len() != dims || trajectory.families.len() != dims {
            return Err(SurrogateError::InputCount {
                inputs: inputs.len(),
                dims,
            });
        }
        if states.len() != trajectory.states {
            return Err(SurrogateError::OutputCount {
                names: states.len(),
                outputs: trajectory.states,
            });
        }
        check_names("input", inputs.iter().map(|i| &i.name))?;
        check_names("state", &states)?;
        check_families(&map, &trajectory.families)?;
        if trajectory.basis.multi_index(0).iter().any(|&a| a != 0) {
            return Err(SurrogateError::MissingConstant);
        }
        let m = trajectory.basis.len();
        if trajectory.coefficients.len() != trajectory.len() * trajectory.states * m {
            return Err(SurrogateError::TrajectoryShape(
                "the coefficients are not times × states × terms",
            ));
        }
        if trajectory.is_empty() {
            return Err(SurrogateError::TrajectoryShape("no recorded step"));
        }
        if trajectory.times.iter().any(|t| !t.is_finite())
            || trajectory.times.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(SurrogateError::TrajectoryShape(
                "the times are not finite and increasing",
            ));
        }
        if let Some(k) = trajectory.coefficients.iter().position(|c| !c.is_finite()) {
            let (r, s) = (k / (trajectory.states * m), (k / m) % trajectory.states);
            return Err(SurrogateError::NonFiniteCoefficient {
                output: format!("{} at step {r}", states[s]),
                index: k % m,
            });
        }
        if let Some(e) = &error_estimate
            && (e.len() != states.len() || e.iter().any(|x| !x.is_finite()))
        {
            return Err(SurrogateError::ErrorMeasure {
                measure: "error_estimate",
                got: e.len(),
                expected: states.len(),
            });
        }
        Ok(Self {
            inputs,
            map,
            states,
            trajectory,
            source,
            error_estimate,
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
    /// The state names.
    pub fn states(&self) -> &[String] {
        &self.states
    }
    /// The coefficients at every recorded step.
    pub fn trajectory(&self) -> &PceTrajectory {
        &self.trajectory
    }
    /// How the coefficients were obtained.
    pub fn source(&self) -> SurrogateSource {
        self.source
    }
    /// Per state, the estimated error, where the method has one.
    pub fn error_estimate(&self) -> Option<&[f64]> {
        self.error_estimate.as_deref()
    }
    /// Model evaluations spent (collocation nodes; 0 for Galerkin).
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// The surrogate of all states at recorded step `r` (one output per state).
    ///
    /// # Panics
    ///
    /// If `r >= self.trajectory().len()`.
    pub fn at(&self, r: usize) -> Surrogate {
        Surrogate::with_input_map(
            self.map.clone(),
            self.states.clone(),
            self.trajectory.at(r),
            self.source,
            super::ErrorMeasures {
                error_estimate: self.error_estimate.clone(),
                ..Default::default()
            },
            self.evaluations,
        )
        .expect("the parts were checked by TrajectorySurrogate::new")
    }

    /// The `pce.json` text of the `trajectory` kind (see `docs/surrogate-format.md`).
    pub fn to_json(&self) -> String {
        let mut fields = json::write_head(
            "trajectory",
            self.source,
            self.evaluations,
            &self.map,
            &self.inputs,
            &self.trajectory.basis,
        );
        let states = self.states.iter().enumerate().map(|(s, name)| StateDoc {
            name: name.clone(),
            error_estimate: self.error_estimate.as_ref().map(|e| e[s]),
        });
        fields.push(format!("\"states\": {}", json::lines(states, 2)));
        let t = &self.trajectory;
        let steps = (0..t.len()).map(|r| StepDoc {
            t: t.times[r],
            coefficients: (0..t.states)
                .map(|s| t.coefficients(r, s).iter().map(|&c| Some(c)).collect())
                .collect(),
        });
        fields.push(format!("\"steps\": {}", json::lines(steps, 2)));
        json::object(&fields)
    }

    /// Reads a `trajectory` document strictly; `origin` prefixes every error.
    ///
    /// # Errors
    ///
    /// As [`Surrogate::from_json`], and those of [`TrajectorySurrogate::new`].
    pub fn from_json(text: &str, origin: &str) -> Result<Self, SurrogateError> {
        read(text).map_err(|e| e.within(origin))
    }

    /// Writes [`TrajectorySurrogate::to_json`] to `path` through a temporary name and a rename.
    ///
    /// # Errors
    ///
    /// [`SurrogateError::Io`].
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), SurrogateError> {
        super::write_atomically(path.as_ref(), &self.to_json())
    }

    /// Reads a file written by [`TrajectorySurrogate::save`].
    ///
    /// # Errors
    ///
    /// [`SurrogateError::Io`], and those of [`TrajectorySurrogate::from_json`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SurrogateError> {
        let path = path.as_ref();
        let text = super::read_text(path)?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// Quantiles of every state and the probabilities of `request.conditions` (on state names)
    /// at every recorded step, from `request.samples` surrogate samples (see the
    /// [module documentation](self)).
    ///
    /// # Errors
    ///
    /// [`SurrogateError::QuantileProbability`], [`SurrogateError::UnknownOutput`] (a condition
    /// on an unknown state), [`SurrogateError::TooFewSamples`].
    pub fn bands(&self, request: &StatsRequest) -> Result<Bands, SurrogateError> {
        check_request(&self.states, request)?;
        let n = request.samples;
        let t = &self.trajectory;
        let m = t.basis.len();
        let xi = draw_germ(&self.map, &self.inputs, n, request.seed);
        let pce = t.at(0);
        // Φ (N × M) once, column-major for the blocked products below.
        let phi = nalgebra::DMatrix::from_row_slice(n, m, &basis_matrix(&pce, &xi));
        drop(xi);
        let condition_states: Vec<usize> = request
            .conditions
            .iter()
            .map(|c| {
                self.states
                    .iter()
                    .position(|s| *s == c.output)
                    .expect("checked")
            })
            .collect();
        let states = t.states;
        let blocks: Vec<usize> = (0..t.len()).step_by(STEP_BLOCK).collect();
        let per_block: Vec<Vec<(Vec<Quantile>, Vec<Probability>)>> = blocks
            .into_par_iter()
            .map(|first| {
                let steps = STEP_BLOCK.min(t.len() - first);
                // The block's coefficients, (step, state)-major, are column-major M × (steps·S):
                // one product gives every state at every step of the block, column by column.
                let c = nalgebra::DMatrix::from_column_slice(
                    m,
                    steps * states,
                    &t.coefficients[first * states * m..(first + steps) * states * m],
                );
                let mut y = &phi * c;
                (0..steps)
                    .map(|b| {
                        let mut quantiles = Vec::with_capacity(states * request.quantiles.len());
                        let mut exceedances = vec![None; request.conditions.len()];
                        for s in 0..states {
                            let mut column = y.column_mut(b * states + s);
                            let values = column.as_mut_slice();
                            for (k, cond) in request.conditions.iter().enumerate() {
                                if condition_states[k] == s {
                                    exceedances[k] =
                                        Some(quantile::exceedance(values.iter().copied(), cond));
                                }
                            }
                            if !request.quantiles.is_empty() {
                                quantiles.extend(quantile::quantiles_unsorted(
                                    values,
                                    &request.quantiles,
                                ));
                            }
                        }
                        let exceedances = exceedances
                            .into_iter()
                            .map(|p| p.expect("every condition names a state"))
                            .collect();
                        (quantiles, exceedances)
                    })
                    .collect()
            })
            .collect();
        let per_step = per_block.into_iter().flatten();
        let (quantiles, exceedances): (Vec<_>, Vec<_>) = per_step.unzip();
        Ok(Bands {
            times: t.times.clone(),
            states: self.states.clone(),
            probabilities: request.quantiles.clone(),
            quantiles: quantiles.into_iter().flatten().collect(),
            conditions: request.conditions.clone(),
            exceedances: exceedances.into_iter().flatten().collect(),
            samples: n,
            seed: request.seed,
        })
    }
}

fn read(text: &str) -> Result<TrajectorySurrogate, SurrogateError> {
    let version = json::check_header(text, "trajectory")?;
    let doc: TrajectoryDoc = json::parse(text)?;
    let (inputs, map) = json::read_inputs(&doc.inputs, doc.correlation.as_ref(), version)?;
    if inputs.is_empty() {
        return Err(SurrogateError::InputCount { inputs: 0, dims: 0 });
    }
    let (basis, positions) = json::read_basis(inputs.len(), &doc.basis)?;
    let m = basis.len();
    let states = doc.states.len();
    let mut trajectory =
        PceTrajectory::with_capacity(basis, map.germ_families(), states, doc.steps.len());
    let mut row = vec![0.0; states * m];
    for (r, step) in doc.steps.iter().enumerate() {
        if step.coefficients.len() != states {
            return Err(SurrogateError::TrajectoryShape(
                "a step does not have one coefficient list per state",
            ));
        }
        for (s, c) in step.coefficients.iter().enumerate() {
            json::read_coefficients(
                || format!("{} at step {r}", doc.states[s].name),
                c,
                &positions,
                &mut row[s * m..(s + 1) * m],
            )?;
        }
        trajectory.push(step.t, &row);
    }
    let estimates: Vec<Option<f64>> = doc.states.iter().map(|s| s.error_estimate).collect();
    let error_estimate = if estimates.iter().all(Option::is_none) {
        None
    } else if estimates.iter().all(Option::is_some) {
        Some(estimates.into_iter().flatten().collect())
    } else {
        return Err(SurrogateError::ErrorMeasure {
            measure: "error_estimate",
            got: estimates.iter().filter(|e| e.is_some()).count(),
            expected: states,
        });
    };
    let names = doc.states.into_iter().map(|s| s.name).collect();
    TrajectorySurrogate::with_input_map(
        map,
        names,
        trajectory,
        doc.source,
        error_estimate,
        doc.evaluations,
    )
}
