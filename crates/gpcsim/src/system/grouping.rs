//! The one term-grouping pass shared by stochastic Galerkin and the batch simulator: the
//! polynomial terms of every rate grouped by equation, by input monomial `U` and by state
//! monomial `S`, so that
//!
//! ```text
//! f_e(t, x, u) = Σ_U U(u) · Σ_S κ_{e,U,S}(t) · S(x)      κ_{e,U,S}(t) = Σ_terms c · g(t, k)
//! ```
//!
//! Each consumer then evaluates the sums in its own order; the parts of one `κ` keep the order
//! of the terms in the system, so every consumer rounds a `κ` the same way.

use super::{Monomial, System};
use std::collections::BTreeMap;

/// A term's contribution to `κ`: its coefficient times an optional time function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KappaPart {
    /// The term's constant coefficient `c`.
    pub coefficient: f64,
    /// Index into [`System::time_functions`] of its `g`; `None` for `g ≡ 1`.
    pub time_function: Option<usize>,
}

/// The terms of one equation and one input monomial that share a state monomial.
#[derive(Debug, Clone, PartialEq)]
pub struct StateGroup {
    /// The state monomial `S`.
    pub states: Monomial,
    /// The parts of `κ`, in the order of the terms.
    pub parts: Vec<KappaPart>,
}

/// The terms of one equation that share an input monomial.
#[derive(Debug, Clone, PartialEq)]
pub struct InputGroup {
    /// The input monomial `U` (the constant 1 for terms without inputs).
    pub inputs: Monomial,
    /// Index of `U` in [`GroupedTerms::input_monomials`]; `None` when `U = 1`.
    pub input: Option<usize>,
    /// Its state monomials, in increasing [`Monomial`] order.
    pub members: Vec<StateGroup>,
}

/// Every rate's polynomial terms, grouped.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupedTerms {
    /// The distinct non-constant input monomials, in order of first appearance over the rates.
    pub input_monomials: Vec<Monomial>,
    /// Per equation, its input groups: the one without inputs first, then by
    /// [`InputGroup::input`].
    pub equations: Vec<Vec<InputGroup>>,
}

impl GroupedTerms {
    /// Groups the polynomial terms of `system`'s rates (non-polynomial terms are left out).
    pub fn new(system: &System) -> Self {
        let mut index: BTreeMap<Monomial, usize> = BTreeMap::new();
        let mut input_monomials = Vec::new();
        for rate in &system.rates {
            for term in &rate.terms {
                if !term.inputs.is_one() && !index.contains_key(&term.inputs) {
                    index.insert(term.inputs.clone(), input_monomials.len());
                    input_monomials.push(term.inputs.clone());
                }
            }
        }
        let equations = system
            .rates
            .iter()
            .map(|rate| {
                // None sorts before Some: the no-input group comes first.
                let mut groups: BTreeMap<Option<usize>, BTreeMap<Monomial, Vec<KappaPart>>> =
                    BTreeMap::new();
                for term in &rate.terms {
                    let u = (!term.inputs.is_one()).then(|| index[&term.inputs]);
                    groups
                        .entry(u)
                        .or_default()
                        .entry(term.states.clone())
                        .or_default()
                        .push(KappaPart {
                            coefficient: term.coefficient,
                            time_function: term.time_function,
                        });
                }
                groups
                    .into_iter()
                    .map(|(input, members)| InputGroup {
                        inputs: input.map_or_else(Monomial::one, |u| input_monomials[u].clone()),
                        input,
                        members: members
                            .into_iter()
                            .map(|(states, parts)| StateGroup { states, parts })
                            .collect(),
                    })
                    .collect()
            })
            .collect();
        Self {
            input_monomials,
            equations,
        }
    }
}
