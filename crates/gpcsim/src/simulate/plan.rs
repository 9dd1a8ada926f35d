//! Compiling a system into passes over the lanes (see the [module docs](super)).

use super::block::{Bounds, Code, lower};
use super::kappa::KappaTable;
use crate::integrate::SolverSettings;
use crate::system::grouping::GroupedTerms;
use crate::system::{Expression, Monomial, NonPolynomialTerm, Problem, TimeFunction, TimeGrid};
use std::collections::{BTreeMap, BTreeSet};

/// Most terms fused into one pass over the lanes: eight, so that a rate of up to eight terms
/// of one kind is one pass (loads of eight rows and the target still fit the registers).
pub const FUSE: usize = 8;

/// A row of lane values a term reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Row {
    /// A state (degree-1 monomial) of the state being differentiated at (x or an RK4 stage).
    State(usize),
    /// Row of the monomial buffer: the table monomials, then one row of ones.
    Mono(usize),
}

/// Where a pass writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Target {
    /// Rate of an equation.
    Rate(usize),
    /// The scratch row of a multi-term input group.
    Tmp,
}

/// One pass over the lanes.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Op {
    /// `mono[dst + i] = a_i * x[var_i]` for the (at most [`FUSE`]) steps `(a_i, var_i)`; every
    /// `a_i` is a state or a monomial row below `dst`.
    Mono {
        dst: usize,
        steps: Vec<(Row, usize)>,
    },
    /// `target (=|+=) Σ κ_i S_i`, left to right.
    Sum {
        target: Target,
        add: bool,
        terms: Vec<(usize, Row)>,
    },
    /// `rate[e] (=|+=) Σ W_i S_i`, left to right, with `W_i = κ_i U_i` precomputed per batch
    /// (single-term input groups with a constant `κ`).
    Weighted {
        equation: usize,
        add: bool,
        terms: Vec<(usize, Row)>,
    },
    /// `rate[e] (=|+=) Σ U_i (κ_i S_i)`, left to right (single-term input groups with a
    /// time-dependent `κ`).
    Scaled {
        equation: usize,
        add: bool,
        terms: Vec<(usize, usize, Row)>,
    },
    /// `rate[e] (=|+=) U * tmp` (multi-term input groups).
    Apply {
        equation: usize,
        add: bool,
        input: usize,
    },
    /// `rate[e] = 0` (no polynomial terms).
    Zero { equation: usize },
}

impl Op {
    /// Adds and multiplies per lane.
    pub(super) fn flops(&self) -> u64 {
        let n = |len: usize| len as u64;
        match self {
            Op::Mono { steps, .. } => n(steps.len()),
            Op::Sum { add, terms, .. } | Op::Weighted { add, terms, .. } => {
                2 * n(terms.len()) - u64::from(!add)
            }
            Op::Scaled { add, terms, .. } => 3 * n(terms.len()) - u64::from(!add),
            Op::Apply { add, .. } => 1 + u64::from(*add),
            Op::Zero { .. } => 0,
        }
    }
}

/// A time-dependent contribution `coefficient * g_m(t)` to `kappa`.
#[derive(Debug, Clone, Copy)]
pub(super) struct TimedCoefficient {
    pub(super) kappa: usize,
    pub(super) coefficient: f64,
    pub(super) time_function: usize,
}

/// Buffer sizes a [`BatchSimulator`] must match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Shape {
    states: usize,
    inputs: usize,
    mono_rows: usize,
    input_monomials: usize,
    weights: usize,
    kappas: usize,
    time_functions: usize,
}

/// A system compiled for batch evaluation; immutable, shared by all threads.
#[derive(Debug, Clone)]
pub struct BatchPlan {
    pub(super) state_names: Vec<String>,
    pub(super) inputs: usize,
    pub(super) grid: TimeGrid,
    pub(super) settings: SolverSettings,
    pub(super) time_functions: Vec<TimeFunction>,
    pub(super) initial: Vec<Expression>,
    /// Distinct state monomials of degree >= 2 (intermediates included).
    pub(super) monomials: usize,
    /// Distinct non-constant input monomials.
    pub(super) input_monomials: Vec<Monomial>,
    /// Sum of the constant coefficients of each kappa.
    pub(super) kappa_const: Vec<f64>,
    pub(super) kappa_timed: Vec<TimedCoefficient>,
    /// `(kappa, input monomial)` of each per-batch weight row `W = κ U`.
    pub(super) weights: Vec<(usize, usize)>,
    pub(super) used_time_functions: Vec<usize>,
    /// The polynomial part of the right-hand side, pass by pass.
    pub(super) program: Vec<Op>,
    /// The same passes as one instruction list for a block of lanes (`simulate/block.rs`).
    pub(super) code: Code,
    /// The rows `code` indexes (checked to hold every index of `code`).
    pub(super) bounds: Bounds,
    /// `(equation, term)`.
    pub(super) nonpolynomial: Vec<(usize, NonPolynomialTerm)>,
    /// The timed κ of every step and stage.
    pub(super) kappa_table: KappaTable,
}

/// `m` with one power of its last variable removed.
fn parent_of(m: &Monomial) -> Monomial {
    let mut p = m.powers().to_vec();
    if let Some(last) = p.last_mut() {
        last.1 -= 1;
    }
    Monomial::from_powers(p)
}

/// Terms of one equation sharing an input monomial (`None`: no inputs): `(kappa, row)`.
type Group = (Option<usize>, Vec<(usize, Row)>);

/// Pending fused single-term input groups (one kind at a time, to keep the order).
#[derive(Default)]
struct Pending {
    scaled: Vec<(usize, usize, Row)>,
    weighted: Vec<(usize, Row)>,
}

impl Pending {
    fn flush(&mut self, e: usize, out_init: &mut bool, program: &mut Vec<Op>) {
        if !self.scaled.is_empty() {
            program.push(Op::Scaled {
                equation: e,
                add: *out_init,
                terms: std::mem::take(&mut self.scaled),
            });
            *out_init = true;
        }
        if !self.weighted.is_empty() {
            program.push(Op::Weighted {
                equation: e,
                add: *out_init,
                terms: std::mem::take(&mut self.weighted),
            });
            *out_init = true;
        }
    }
}

/// Appends the passes of one equation's groups (the no-input group first). `timed[k]`: whether
/// kappa `k` depends on time; `weights` collects the `(kappa, input monomial)` of each
/// precomputed weight row.
fn compile_equation(
    e: usize,
    groups: &[Group],
    timed: &[bool],
    weights: &mut Vec<(usize, usize)>,
    program: &mut Vec<Op>,
) {
    let mut out_init = false;
    let mut pending = Pending::default();
    for (input, entries) in groups {
        match input {
            None => {
                for chunk in entries.chunks(FUSE) {
                    program.push(Op::Sum {
                        target: Target::Rate(e),
                        add: out_init,
                        terms: chunk.to_vec(),
                    });
                    out_init = true;
                }
            }
            Some(u) if entries.len() == 1 => {
                let (kappa, row) = entries[0];
                if timed[kappa] {
                    if !pending.weighted.is_empty() {
                        pending.flush(e, &mut out_init, program);
                    }
                    pending.scaled.push((*u, kappa, row));
                } else {
                    if !pending.scaled.is_empty() {
                        pending.flush(e, &mut out_init, program);
                    }
                    weights.push((kappa, *u));
                    pending.weighted.push((weights.len() - 1, row));
                }
                if pending.scaled.len() == FUSE || pending.weighted.len() == FUSE {
                    pending.flush(e, &mut out_init, program);
                }
            }
            Some(u) => {
                pending.flush(e, &mut out_init, program);
                for (i, chunk) in entries.chunks(FUSE).enumerate() {
                    program.push(Op::Sum {
                        target: Target::Tmp,
                        add: i > 0,
                        terms: chunk.to_vec(),
                    });
                }
                program.push(Op::Apply {
                    equation: e,
                    add: out_init,
                    input: *u,
                });
                out_init = true;
            }
        }
    }
    pending.flush(e, &mut out_init, program);
    if !out_init {
        program.push(Op::Zero { equation: e });
    }
}

impl BatchPlan {
    /// Compiles `problem` for integration with `settings`.
    pub fn new(problem: &Problem, settings: SolverSettings) -> Self {
        let system = problem.system();
        let grouped = GroupedTerms::new(system);

        // Distinct state monomials of degree >= 2, closed under "drop one power of the last
        // variable", so that each is one multiply of a table entry (or a state) by a state.
        let mut table: BTreeSet<Monomial> = BTreeSet::new();
        for rate in &system.rates {
            for term in &rate.terms {
                let mut m = term.states.clone();
                while m.degree() >= 2 && table.insert(m.clone()) {
                    m = parent_of(&m);
                }
            }
        }
        let mut ordered: Vec<Monomial> = table.into_iter().collect();
        ordered.sort_by_key(Monomial::degree);
        let index: BTreeMap<Monomial, usize> = ordered
            .iter()
            .enumerate()
            .map(|(i, m)| (m.clone(), i))
            .collect();
        let ones = ordered.len();
        let row_of = |m: &Monomial| -> Row {
            match m.degree() {
                0 => Row::Mono(ones),
                1 => Row::State(m.powers()[0].0),
                _ => Row::Mono(index[m]),
            }
        };
        // Monomials in passes of up to FUSE whose parents are all computed before the pass.
        let mut program: Vec<Op> = Vec::new();
        for (i, m) in ordered.iter().enumerate() {
            let a = row_of(&parent_of(m));
            let var = m.powers().last().map_or(0, |&(v, _)| v);
            match program.last_mut() {
                Some(Op::Mono { dst, steps })
                    if steps.len() < FUSE && !matches!(a, Row::Mono(p) if p >= *dst) =>
                {
                    steps.push((a, var));
                }
                _ => program.push(Op::Mono {
                    dst: i,
                    steps: vec![(a, var)],
                }),
            }
        }

        // One kappa per (equation, input monomial, state monomial): the constant parts summed
        // in term order, the timed parts added after them, in term order.
        let mut kappa_const = Vec::new();
        let mut kappa_timed = Vec::new();
        let mut timed: Vec<bool> = Vec::new();
        let mut weights: Vec<(usize, usize)> = Vec::new();
        let mut used = vec![false; system.time_functions.len()];
        let mut nonpolynomial = Vec::new();
        for (e, (groups, rate)) in grouped.equations.iter().zip(&system.rates).enumerate() {
            let groups: Vec<Group> = groups
                .iter()
                .map(|g| {
                    let entries = g
                        .members
                        .iter()
                        .map(|member| {
                            let kappa = kappa_const.len();
                            let mut constant = 0.0;
                            let mut is_timed = false;
                            for part in &member.parts {
                                match part.time_function {
                                    None => constant += part.coefficient,
                                    Some(m) => {
                                        used[m] = true;
                                        is_timed = true;
                                        kappa_timed.push(TimedCoefficient {
                                            kappa,
                                            coefficient: part.coefficient,
                                            time_function: m,
                                        });
                                    }
                                }
                            }
                            kappa_const.push(constant);
                            timed.push(is_timed);
                            (kappa, row_of(&member.states))
                        })
                        .collect();
                    (g.input, entries)
                })
                .collect();
            compile_equation(e, &groups, &timed, &mut weights, &mut program);
            for h in &rate.nonpolynomial {
                nonpolynomial.push((e, h.clone()));
            }
        }

        let code = lower(&program, ordered.len(), system.states.len());
        let bounds = Bounds {
            states: system.states.len(),
            scratch_rows: code.scratch_rows(),
            input_monomials: grouped.input_monomials.len(),
            weights: weights.len(),
            kappas: kappa_const.len(),
        };
        let mut plan = Self {
            state_names: system.states.iter().map(|s| s.name.clone()).collect(),
            inputs: system.inputs.len(),
            grid: system.grid,
            settings,
            time_functions: system.time_functions.clone(),
            initial: system.initial.clone(),
            monomials: ordered.len(),
            input_monomials: grouped.input_monomials,
            kappa_const,
            kappa_timed,
            weights,
            used_time_functions: (0..used.len()).filter(|&m| used[m]).collect(),
            code,
            bounds,
            program,
            nonpolynomial,
            kappa_table: KappaTable::default(),
        };
        plan.kappa_table = KappaTable::new(&plan);
        assert!(
            plan.bounds.admits(&plan.code),
            "the compiled right-hand side indexes only its own rows"
        );
        plan
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.state_names.len()
    }
    /// Number of uncertain inputs (values per lane in a batch's input buffer).
    pub fn inputs(&self) -> usize {
        self.inputs
    }
    /// The states' names, in order.
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }
    /// The problem's time grid.
    pub fn grid(&self) -> &TimeGrid {
        &self.grid
    }
    /// The integration settings it was compiled for.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }
    /// Number of recorded steps (observer calls per run).
    pub fn recorded_len(&self) -> usize {
        self.settings.recorded_len(self.grid.steps())
    }
    /// Distinct state monomials of degree ≥ 2 computed per evaluation (intermediates included).
    pub fn state_monomials(&self) -> usize {
        self.monomials
    }
    /// Distinct non-constant input monomials.
    pub fn input_monomials(&self) -> usize {
        self.input_monomials.len()
    }
    /// Passes over the lanes per right-hand-side evaluation (polynomial part).
    pub fn passes(&self) -> usize {
        self.program.len()
    }

    /// Bytes of lane buffers one lane of a batch uses (states, the next states of a fused
    /// Euler step or the stage buffers, input monomials, weights and its inputs): what a batch
    /// of L lanes keeps hot. (The state monomials live in a per-block scratch.)
    pub fn bytes_per_lane(&self) -> usize {
        let stages = self.settings.integrator.stages();
        let stage_rows = if self.fuses_euler() {
            self.states()
        } else {
            stages * self.states() + if stages > 1 { 2 * self.states() } else { 0 }
        };
        let rows = self.states()
            + stage_rows
            + self.input_monomials.len()
            + self.weights.len()
            + self.inputs;
        rows * std::mem::size_of::<f64>()
    }

    /// Whether a step is one fused pass: a one-stage method (forward Euler) and a purely
    /// polynomial right-hand side, so each rate goes from the registers into the next state.
    pub(super) fn fuses_euler(&self) -> bool {
        self.settings.integrator.stages() == 1 && self.nonpolynomial.is_empty()
    }

    pub(super) fn shape(&self) -> Shape {
        Shape {
            states: self.states(),
            inputs: self.inputs,
            mono_rows: self.monomials + 1,
            input_monomials: self.input_monomials.len(),
            weights: self.weights.len(),
            kappas: self.kappa_const.len(),
            time_functions: self.time_functions.len(),
        }
    }

    /// Adds and multiplies per lane in one right-hand-side evaluation: the compiled passes plus
    /// one add per non-polynomial term.
    pub fn flops_per_rhs(&self) -> u64 {
        self.program.iter().map(Op::flops).sum::<u64>() + self.nonpolynomial.len() as u64
    }

    /// Adds and multiplies per lane in one time step: `s F + u n` with `F`
    /// [`BatchPlan::flops_per_rhs`], `n` the number of states and `s`, `u` the integrator's
    /// stages and update operations per entry (Euler `F + 2n`, RK4 `4F + 13n`).
    pub fn flops_per_sample_step(&self) -> u64 {
        self.settings
            .integrator
            .tableau()
            .flops_per_step(self.flops_per_rhs(), self.states() as u64)
    }
}
