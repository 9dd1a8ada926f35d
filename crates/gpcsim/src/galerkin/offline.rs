//! The offline phase: bases, exact input PCEs, the sparse tensors restricted to the rows that
//! are read, and the compiled groups of terms (see the [module docs](super)).

use super::sparse::{ClassedRows, PairedRows, SparseRows};
use super::*;
use crate::input_map::InputMap;
use crate::system::grouping::{GroupedTerms, KappaPart};

/// Where a state monomial's expansion lives during an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Source {
    /// The constant 1: the unit vector `e₀`.
    One,
    /// A state's own coefficients (degree `p`).
    State(usize),
    /// A computed product, slot in the workspace.
    Product(usize),
}

/// One state monomial of a group: where its expansion is, and the parts of its `κ(t)`.
#[derive(Debug, Clone)]
pub(super) struct Member {
    pub(super) source: Source,
    pub(super) kappa: Vec<KappaPart>,
}

/// Terms of one equation sharing one input monomial `U`.
#[derive(Debug, Clone)]
pub(super) struct Group {
    pub(super) equation: usize,
    /// The multiplier `A_U[i, γ]`, rows over `B_p`, columns over `B_q`; `None` when `U = 1`.
    pub(super) multiplier: Option<SparseRows<u32>>,
    /// Length of the inner sum (size of `B_{q_U}`).
    pub(super) inner_len: usize,
    /// The multiplier as padded rows of one width (padding: column 0, value 0), so that the
    /// online loop has a fixed trip count.
    pub(super) ell: Option<Ell>,
    /// When every member is the constant 1 (the inner sum is `κ e₀`): the multiplier's column 0.
    pub(super) one_column: Option<Vec<f64>>,
    pub(super) members: Vec<Member>,
}

/// A sparse matrix of rows `0..rows` padded to one width.
#[derive(Debug, Clone)]
pub(super) struct Ell {
    pub(super) width: usize,
    /// `width` column indices per row.
    pub(super) index: Vec<u32>,
    /// `width` values per row.
    pub(super) values: Vec<f64>,
}

impl Ell {
    /// The padded form of `a` (rows `0..n` in order).
    pub(super) fn from_rows(a: &SparseRows<u32>) -> Self {
        let width = (0..a.rows.len())
            .map(|r| a.range(r).len())
            .max()
            .unwrap_or(0);
        let mut index = Vec::with_capacity(width * a.rows.len());
        let mut values = Vec::with_capacity(width * a.rows.len());
        for r in 0..a.rows.len() {
            debug_assert_eq!(a.rows[r] as usize, r);
            let range = a.range(r);
            index.extend_from_slice(&a.index[range.clone()]);
            values.extend_from_slice(&a.values[range.clone()]);
            for _ in range.len()..width {
                index.push(0);
                values.push(0.0);
            }
        }
        Self {
            width,
            index,
            values,
        }
    }
}

/// All products of two states, fused into one pass over a symmetric third-order tensor.
///
/// The products are processed in chunks of up to [`QuadraticBlock::LANES`] (a, b) pairs. Per
/// chunk, the coefficients are laid out per basis index `j` as one 16-double record
/// `Y[j] = [a_j(4) | b_j(4) | b_j(4) | a_j(4)]` (lane `p` of each quarter is product `p`'s
/// factor), so that an entry `(j, k)` of a row reads two 64-byte halves, `Y[j][0..8]` and
/// `Y[k][8..16]`, whose lane-wise product is `[a_j b_k | b_j a_k]`: the two halves summed give
/// `a_j b_k + a_k b_j`, the symmetric pair `(j,k), (k,j)` of every product at once (the
/// swapped half is stored rather than shuffled per entry: measured faster). A diagonal entry `(j, j)` is stored with half its
/// value (exact), so that it takes the same form.
///
/// The records hold the coefficients in the *monic* basis, `σ_j a_j` with `σ_j = ‖π_j‖` the
/// norm of the monic polynomial `π_j = σ_j Φ_j`, and a row `i` is computed in that basis and
/// multiplied back by `σ_i`:
///
/// ```text
/// ⟨Φ_i Φ_j Φ_k⟩ = σ_i σ_j σ_k w_ijk,   w_ijk = ⟨π_i π_j π_k⟩ / (‖π_i‖² ‖π_j‖² ‖π_k‖²)
/// ```
///
/// For Hermite `w_ijk = 1 / Π_d (s_d − i_d)! (s_d − j_d)! (s_d − k_d)!` with `2 s_d = i_d + j_d + k_d`
/// (the linearization coefficients): a few integers' reciprocals (7 values in the degree-4
/// truck's 3,465 entries), so that nearly every entry of a row falls in one of about three
/// classes of one weight ([`ClassedRows`]) and needs neither its own value nor a multiply.
///
/// ## Reference
/// R. Askey, *Orthogonal Polynomials and Special Functions*, SIAM 1975, lecture 5
/// (linearization of products of Hermite polynomials).
#[derive(Debug, Clone)]
pub(super) struct QuadraticBlock {
    /// The rows read: entries `(j, k)` with `j <= k`, stored as the double offsets
    /// `16 j | (16 k + 8) << 32` into the chunk's records (one load for both), weights
    /// `w_ijk` (diagonal ones halved), in classes; each row's factor `σ_i`.
    pub(super) tensor: ClassedRows,
    /// The same rows as pairs and singles ([`PairedRows`]), for the AVX2+FMA kernels; `None`
    /// when a basis index exceeds a byte (they then read `tensor`).
    pub(super) paired: Option<PairedRows>,
    /// `σ_j` of every basis index `j < M`, that the records are multiplied by.
    pub(super) scale: Vec<f64>,
    /// Each chunk's products: (product slot, state a, state b), at most `LANES` of them.
    pub(super) chunks: Vec<Vec<(usize, usize, usize)>>,
    /// Length of every product slot of the block (the size of the rows' basis).
    pub(super) product_len: usize,
    /// The largest row index stored (`< product_len`).
    pub(super) max_row: usize,
    /// Floating-point operations of one chunk's pass per product it holds.
    pub(super) flops_per_product: u64,
}

impl QuadraticBlock {
    /// Products per chunk: the lanes of one AVX2 register of doubles.
    pub(super) const LANES: usize = 4;
    /// Doubles per basis index in a chunk's records.
    pub(super) const RECORD: usize = 4 * Self::LANES;
}

/// A product `left * state` for monomials of degree >= 3.
#[derive(Debug, Clone)]
pub(super) struct ChainProduct {
    pub(super) slot: usize,
    pub(super) left: usize,
    pub(super) state: usize,
    /// `⟨Φ_i Φ_j Φ_k⟩` on the rows `i` read, entries `(j, k)`.
    pub(super) entries: SparseRows<(u32, u32)>,
}

/// Pseudo-spectral projection of non-polynomial terms.
#[derive(Debug, Clone)]
pub(super) struct Projection {
    pub(super) rule: TensorRule,
    /// `Φ_i(ξ_q)`, node-major.
    pub(super) phi: Vec<f64>,
    /// Input values at each node, node-major.
    pub(super) inputs: Vec<f64>,
}

impl Galerkin {
    /// The offline phase for degree `degree`, integrating with `settings`: the bases, the exact
    /// PCEs of the input monomials, the sparse tensors (only the rows the online phase reads)
    /// and, for non-polynomial terms, the projection rule.
    ///
    /// # Errors
    ///
    /// [`GalerkinError::NoInputs`] if the problem has no uncertain inputs;
    /// [`GalerkinError::Basis`] if a basis cannot be built; [`GalerkinError::Tensor`] if a
    /// tensor cannot be built or would exceed [`Galerkin::TENSOR_BYTE_LIMIT`];
    /// [`GalerkinError::ProjectionRuleTooLarge`] if the projection rule would exceed
    /// [`Galerkin::PROJECTION_LIMIT`]; [`GalerkinError::Quadrature`] if it cannot be built.
    pub fn new(
        problem: &Problem,
        degree: usize,
        settings: SolverSettings,
    ) -> Result<Self, GalerkinError> {
        let started = Instant::now();
        let system = problem.system();
        let n = system.inputs.len();
        if n == 0 {
            return Err(GalerkinError::NoInputs);
        }
        let input_map = problem.input_map();
        // The germ's families: each input's own, or Hermite where it is transformed.
        let families: Vec<Family> = input_map.germ_families();
        let basis = Arc::new(Basis::total_degree(n, degree)?);
        let m = basis.len();
        let states = system.states.len();
        let mut bases: BTreeMap<usize, Basis> = BTreeMap::new();
        let mut basis_of = |q: usize| -> Result<Basis, GalerkinError> {
            if let Some(b) = bases.get(&q) {
                return Ok(b.clone());
            }
            let b = Basis::total_degree(n, q)?;
            bases.insert(q, b.clone());
            Ok(b)
        };
        let mut tensors = Vec::new();

        // Input monomials as exact PCEs.
        let mut input_pces: BTreeMap<Monomial, (usize, Vec<f64>)> = BTreeMap::new();
        let mut ensure_input = |u: &Monomial,
                                input_pces: &mut BTreeMap<Monomial, (usize, Vec<f64>)>|
         -> Result<(), GalerkinError> {
            if input_pces.contains_key(u) {
                return Ok(());
            }
            let pce = input_monomial_pce(input_map, &families, u, degree, &mut basis_of)?;
            input_pces.insert(u.clone(), pce);
            Ok(())
        };

        // The shared grouping, keyed for this phase: equation -> input monomial -> state
        // monomial -> kappa parts (groups in input-monomial order).
        type Grouped = BTreeMap<(usize, Monomial), BTreeMap<Monomial, Vec<KappaPart>>>;
        let mut grouped: Grouped = BTreeMap::new();
        for (e, groups) in GroupedTerms::new(system).equations.into_iter().enumerate() {
            for g in groups {
                ensure_input(&g.inputs, &mut input_pces)?;
                let members = g.members.into_iter().map(|m| (m.states, m.parts)).collect();
                grouped.insert((e, g.inputs), members);
            }
        }

        // Rows each state monomial must provide: union over the groups that use it.
        let mut needed: BTreeMap<Monomial, (usize, BTreeSet<u32>)> = BTreeMap::new();
        // (equation, U) -> (multiplier A_U, length of its inner sum).
        type Multipliers = BTreeMap<(usize, Monomial), (Option<SparseRows<u32>>, usize)>;
        let mut multipliers: Multipliers = BTreeMap::new();
        for ((e, u), members) in &grouped {
            let max_state_degree = members
                .keys()
                .map(|s| s.degree() as usize)
                .max()
                .unwrap_or(0);
            let delta = u.degree() as usize;
            let q = (degree + delta).min(degree * max_state_degree.max(1));
            let (multiplier, inner_len, cols) = if u.is_one() {
                (None, m, (0..m as u32).collect::<BTreeSet<u32>>())
            } else {
                let (du, w) = &input_pces[u];
                let bq = basis_of(q)?;
                let bu = basis_of(*du)?;
                let csr = multiplier_matrix(&families, &basis, &bu, &bq, w)?;
                tensors.push(TensorReport {
                    name: format!("<Phi_i Phi_j Phi_k>, i<={degree}, j<={du}, k<={q} (multiplier of equation {e})"),
                    nonzeros: csr.nnz(),
                });
                let cols: BTreeSet<u32> = csr.index.iter().copied().collect();
                (Some(csr), bq.len(), cols)
            };
            for s in members.keys() {
                if s.degree() >= 2 {
                    let entry = needed.entry(s.clone()).or_insert((0, BTreeSet::new()));
                    entry.0 = entry.0.max(q);
                    entry.1.extend(cols.iter().copied());
                }
            }
            multipliers.insert((*e, u.clone()), (multiplier, inner_len));
        }

        // Chains: monomials of degree >= 3 are (monomial without its last factor) * last state.
        // Process by decreasing degree so that needs propagate to sub-monomials.
        let mut product_slots: BTreeMap<Monomial, usize> = BTreeMap::new();
        let mut product_lens: Vec<usize> = Vec::new();
        let mut chains: Vec<ChainProduct> = Vec::new();
        let mut chain_lefts: Vec<Monomial> = Vec::new();
        while let Some((mono, _)) = needed
            .iter()
            .filter(|(k, _)| k.degree() >= 3 && !product_slots.contains_key(*k))
            .max_by_key(|(k, _)| k.degree())
            .map(|(k, v)| (k.clone(), v.clone()))
        {
            let (q_out, rows) = needed[&mono].clone();
            let factors = mono.factors();
            let last = *factors.last().expect("degree >= 3");
            let left = Monomial::from_powers(factors[..factors.len() - 1].iter().map(|&v| (v, 1)));
            let q_left = (q_out + degree).min(degree * left.degree() as usize);
            let b_out = basis_of(q_out)?;
            let b_left = basis_of(q_left)?;
            let t = TensorBuilder::new(&families, &[&b_out, &b_left, &basis])?
                .build_with_limits(Self::tensor_limits())?;
            tensors.push(TensorReport {
                name: format!(
                    "<Phi_i Phi_j Phi_k>, i<={q_out}, j<={q_left}, k<={degree} (chained product)"
                ),
                nonzeros: t.nnz(),
            });
            let mut entries = SparseRows::new();
            let mut left_rows = BTreeSet::new();
            for &r in &rows {
                for (idx, v) in t.row(r as usize) {
                    entries.push_entry((idx[0], idx[1]), v);
                    left_rows.insert(idx[0]);
                }
                entries.end_row(r);
            }
            let slot = product_lens.len();
            product_lens.push(b_out.len());
            product_slots.insert(mono.clone(), slot);
            let entry = needed.entry(left.clone()).or_insert((0, BTreeSet::new()));
            entry.0 = entry.0.max(q_left);
            entry.1.extend(left_rows);
            chains.push(ChainProduct {
                slot,
                left: usize::MAX, // resolved once every product has a slot
                state: last,
                entries,
            });
            chain_lefts.push(left);
        }

        // Quadratic monomials: one fused block.
        let quad: Vec<(Monomial, usize, BTreeSet<u32>)> = needed
            .iter()
            .filter(|(k, _)| k.degree() == 2)
            .map(|(k, (q, rows))| (k.clone(), *q, rows.clone()))
            .collect();
        let quadratic = if quad.is_empty() {
            None
        } else {
            let q_max = quad.iter().map(|x| x.1).max().unwrap_or(degree);
            let rows: BTreeSet<u32> = quad.iter().flat_map(|x| x.2.iter().copied()).collect();
            let b_out = basis_of(q_max)?;
            let t = TensorBuilder::new(&families, &[&b_out, &basis, &basis])?
                .build_with_limits(Self::tensor_limits())?;
            let scale = monic_scales(&families, &b_out);
            let mut tensor = ClassedRows::new();
            let pack = |j: u32, k: u32| j as u64 | (k as u64) << 32;
            let record = QuadraticBlock::RECORD as u64;
            assert!(
                (m as u64) * record < u32::MAX as u64,
                "record offsets fit u32"
            );
            let rec = record as u32;
            let mut used = 0usize;
            for &r in &rows {
                let mut row = Vec::new();
                let si = scale[r as usize];
                for (idx, v) in t.row(r as usize) {
                    let (j, k) = (idx[0], idx[1]);
                    used += 1;
                    let w = v / (si * scale[j as usize] * scale[k as usize]);
                    if j == k {
                        // Halving is exact: the record form counts the diagonal twice.
                        row.push((pack(j * rec, k * rec + rec / 2), 0.5 * w));
                    } else if j < k {
                        row.push((pack(j * rec, k * rec + rec / 2), w));
                    }
                }
                tensor.push_row(r, si, row);
            }
            tensors.push(TensorReport {
                name: format!(
                    "<Phi_i Phi_j Phi_k>, i<={q_max} ({} rows used), j,k<={degree} (state products)",
                    rows.len()
                ),
                nonzeros: used,
            });
            let mut lanes = Vec::new();
            for (mono, _, _) in &quad {
                let f = mono.factors();
                let slot = product_lens.len();
                product_lens.push(b_out.len());
                product_slots.insert(mono.clone(), slot);
                lanes.push((slot, f[0], f[1]));
            }
            let max_row = tensor.entries.rows.iter().copied().max().unwrap_or(0) as usize;
            assert!(max_row < b_out.len(), "rows of the output basis");
            // Per product (two lanes of each record half): 2 per basis index to scale its
            // factors; 4 per class entry (an FMA); 10 per class (3 adds and an FMA); 6 per
            // rest entry (a mul and an FMA); per row 11 (3 adds for the rest, 1 to add it, 1
            // mul by the row's factor, 1 to add the halves).
            let (classed, rest) = tensor.split();
            let flops_per_product = 2 * m as u64
                + 4 * classed as u64
                + 10 * tensor.class_weight.len() as u64
                + 6 * rest as u64
                + 11 * tensor.entries.rows.len() as u64;
            let block = QuadraticBlock {
                product_len: b_out.len(),
                max_row,
                flops_per_product,
                scale: scale[..m].to_vec(),
                paired: PairedRows::new(&tensor),
                tensor,
                chunks: lanes
                    .chunks(QuadraticBlock::LANES)
                    .map(<[_]>::to_vec)
                    .collect(),
            };
            Some(block)
        };
        // Resolve chain left operands (all are products of degree >= 2 by now).
        for (chain, left) in chains.iter_mut().zip(&chain_lefts) {
            chain.left = product_slots[left];
        }
        // Chains are evaluated in increasing degree order.
        chains.reverse();

        let source_of = |s: &Monomial| -> Source {
            match s.degree() {
                0 => Source::One,
                1 => Source::State(s.powers()[0].0),
                _ => Source::Product(product_slots[s]),
            }
        };
        let mut groups = Vec::new();
        for ((e, u), members) in grouped {
            let (multiplier, inner_len) = multipliers
                .remove(&(e, u.clone()))
                .expect("multiplier built for every group");
            let members: Vec<Member> = members
                .into_iter()
                .map(|(s, kappa)| Member {
                    source: source_of(&s),
                    kappa,
                })
                .collect();
            let ell = multiplier.as_ref().map(Ell::from_rows);
            let one_column = match &multiplier {
                Some(a) if members.iter().all(|m| m.source == Source::One) => {
                    let mut col = vec![0.0; a.rows.len()];
                    for (r, c) in col.iter_mut().enumerate() {
                        let range = a.range(r);
                        for (&j, &v) in a.index[range.clone()].iter().zip(&a.values[range]) {
                            if j == 0 {
                                *c = v;
                            }
                        }
                    }
                    Some(col)
                }
                _ => None,
            };
            groups.push(Group {
                equation: e,
                multiplier,
                inner_len,
                ell,
                one_column,
                members,
            });
        }

        let projection = if system.is_polynomial() {
            None
        } else {
            Some(projection_rule(input_map, &families, &basis, degree)?)
        };
        let mut me = Self {
            system: system.clone(),
            input_map: input_map.clone(),
            settings,
            degree,
            basis,
            families,
            states,
            m,
            product_lens,
            quadratic,
            chains,
            groups,
            projection,
            initial: Vec::new(),
            tensors,
            offline_seconds: 0.0,
            path: KernelPath::detect(),
        };
        me.initial = me.initial_coefficients(&input_pces)?;
        me.offline_seconds = started.elapsed().as_secs_f64();
        Ok(me)
    }

    fn initial_coefficients(
        &self,
        input_pces: &BTreeMap<Monomial, (usize, Vec<f64>)>,
    ) -> Result<Vec<f64>, GalerkinError> {
        let m = self.m;
        let mut x0 = vec![0.0; self.states * m];
        let mut extra = BTreeMap::new();
        for (s, e) in self.system.initial.iter().enumerate() {
            for term in &e.terms {
                let pce = match input_pces.get(&term.inputs) {
                    Some(p) => p.clone(),
                    None => {
                        if !extra.contains_key(&term.inputs) {
                            let mut basis_of = |q: usize| {
                                Basis::total_degree(self.families.len(), q)
                                    .map_err(GalerkinError::from)
                            };
                            let p = input_monomial_pce(
                                &self.input_map,
                                &self.families,
                                &term.inputs,
                                self.degree,
                                &mut basis_of,
                            )?;
                            extra.insert(term.inputs.clone(), p);
                        }
                        extra[&term.inputs].clone()
                    }
                };
                let g = term
                    .time_function
                    .map_or(1.0, |f| self.system.time_functions[f].eval(0.0, 0));
                for (i, w) in pce.1.iter().take(m).enumerate() {
                    x0[s * m + i] += term.coefficient * g * w;
                }
            }
            if !e.nonpolynomial.is_empty() {
                let p = self
                    .projection
                    .as_ref()
                    .expect("projection rule exists for non-polynomial systems");
                let dims = self.families.len();
                for q in 0..p.rule.len() {
                    let u = &p.inputs[q * dims..(q + 1) * dims];
                    let v: f64 = e.nonpolynomial.iter().map(|h| h.eval(0.0, 0, u, &[])).sum();
                    let w = p.rule.weights[q] * v;
                    for i in 0..m {
                        x0[s * m + i] += w * p.phi[q * m + i];
                    }
                }
            }
        }
        Ok(x0)
    }
}

/// `σ_i = Π_d ‖π_{α_d}‖` of every term of `basis`: the norms of the monic polynomials, that
/// take an orthonormal coefficient to the monic basis's ([`QuadraticBlock`]). All 1 where some
/// norm is too large or small for the scaled weights to stay normal doubles (very high
/// degrees): the kernels then read the orthonormal weights themselves.
fn monic_scales(families: &[Family], basis: &Basis) -> Vec<f64> {
    // Factors within 10^±90: a weight divided by three of them stays far from overflow and
    // from subnormals.
    const RANGE: f64 = 1e90;
    let scale: Vec<f64> = (0..basis.len())
        .map(|i| {
            basis
                .multi_index(i)
                .iter()
                .zip(families)
                .map(|(&a, f)| f.monic_norm_squared(a as usize).sqrt())
                .product()
        })
        .collect();
    if scale
        .iter()
        .all(|s: &f64| s.is_finite() && (1.0 / RANGE..=RANGE).contains(s))
    {
        scale
    } else {
        vec![1.0; basis.len()]
    }
}

/// PCE of an input monomial `Π_j u_j^(a_j)`: exact over the basis of its degree when every
/// factor is affine in the germ; otherwise the projection of `U(T(ξ))` onto the degree-`degree`
/// basis by a tensor Gauss rule ([`transformed_monomial_pce`]).
fn input_monomial_pce(
    map: &InputMap,
    families: &[Family],
    u: &Monomial,
    degree: usize,
    basis_of: &mut impl FnMut(usize) -> Result<Basis, GalerkinError>,
) -> Result<(usize, Vec<f64>), GalerkinError> {
    let factors = u.factors();
    if !factors.iter().all(|&j| map.is_linear_in(j)) {
        let basis = basis_of(degree)?;
        return transformed_monomial_pce(map, families, u, &basis, degree);
    }
    let n = families.len();
    let mut degree = 0usize;
    let mut coefficients = vec![1.0];
    let b1 = basis_of(1)?;
    for j in factors {
        // x_j = shift + Σ_k s_k ξ_k with ξ_k = c0_k + c1_k φ₁(ξ_k) (φ₁ orthonormal).
        let (shift, slopes) = map.linear(j).expect("checked affine");
        let mut linear = vec![0.0; n + 1];
        linear[0] = shift;
        for (k, &s) in slopes.iter().enumerate() {
            if s != 0.0 {
                let (c0, c1) = families[k].xi_coefficients();
                linear[0] += s * c0;
                linear[1 + k] = s * c1;
            }
        }
        let b_in = basis_of(degree)?;
        let b_out = basis_of(degree + 1)?;
        let t = TensorBuilder::new(families, &[&b_out, &b_in, &b1])?.build();
        let mut next = vec![0.0; b_out.len()];
        t.contract3_into(&coefficients, &linear, &mut next);
        coefficients = next;
        degree += 1;
    }
    Ok((degree, coefficients))
}

/// `⟨U(T(ξ)) Φ_i⟩` for every `Φ_i` of `basis` (degree `degree`), by a tensor Gauss rule of the
/// germ with `2(p + deg U) + 1` points per dimension (or `p + deg U + 1` when that is too
/// large). `U(T(ξ))` is not a polynomial, so this is approximate: the rule's aliasing error
/// decays as fast as the transform is smooth.
fn transformed_monomial_pce(
    map: &InputMap,
    families: &[Family],
    u: &Monomial,
    basis: &Basis,
    degree: usize,
) -> Result<(usize, Vec<f64>), GalerkinError> {
    let dims = families.len() as u32;
    let d = degree + u.degree() as usize;
    let fine = 2 * d + 1;
    let per_dim = if (fine as u128).pow(dims) <= Galerkin::PROJECTION_PREFERRED as u128 {
        fine
    } else {
        d + 1
    };
    let points: u128 = (per_dim as u128).pow(dims);
    if points > Galerkin::PROJECTION_LIMIT as u128 {
        return Err(GalerkinError::ProjectionRuleTooLarge {
            points,
            limit: Galerkin::PROJECTION_LIMIT,
        });
    }
    let rule = TensorRule::isotropic(families, per_dim)?;
    let m = basis.len();
    let evaluator = BasisEvaluator::new(basis, families);
    let mut scratch = evaluator.scratch();
    let mut phi = vec![0.0; m];
    let mut x = vec![0.0; families.len()];
    let mut out = vec![0.0; m];
    for q in 0..rule.len() {
        let xi = rule.node(q);
        evaluator.eval_into(xi, &mut scratch, &mut phi);
        map.map_into(xi, &mut x);
        let w = rule.weights[q] * u.eval(&x);
        for (o, p) in out.iter_mut().zip(&phi) {
            *o += w * p;
        }
    }
    Ok((degree, out))
}

/// `A[i, γ] = Σ_j w_j ⟨Φ_i Φ_j Φ_γ⟩`, rows over `B_p`, columns over `B_q`.
fn multiplier_matrix(
    families: &[Family],
    bp: &Basis,
    bu: &Basis,
    bq: &Basis,
    w: &[f64],
) -> Result<SparseRows<u32>, GalerkinError> {
    let t =
        TensorBuilder::new(families, &[bp, bu, bq])?.build_with_limits(Galerkin::tensor_limits())?;
    let mut out = SparseRows::new();
    for i in 0..bp.len() {
        let mut row: BTreeMap<u32, f64> = BTreeMap::new();
        for (idx, v) in t.row(i) {
            let wj = w[idx[0] as usize];
            // An exactly zero coefficient of U (e.g. a zero mean) contributes exactly nothing.
            if wj != 0.0 {
                *row.entry(idx[1]).or_insert(0.0) += wj * v;
            }
        }
        out.push_row(i as u32, row);
    }
    Ok(out)
}

fn projection_rule(
    map: &InputMap,
    families: &[Family],
    basis: &Basis,
    degree: usize,
) -> Result<Projection, GalerkinError> {
    // 2p+1 points per input integrate h * Phi_i exactly when h is a polynomial of degree 3p+1,
    // which keeps aliasing small; p+1 (exact to degree p+1 for h) when that rule is too large.
    let dims = families.len() as u32;
    let per_dim = if (2 * degree as u128 + 1).pow(dims) <= Galerkin::PROJECTION_PREFERRED as u128 {
        2 * degree + 1
    } else {
        degree + 1
    };
    let points: u128 = (per_dim as u128).pow(dims);
    if points > Galerkin::PROJECTION_LIMIT as u128 {
        return Err(GalerkinError::ProjectionRuleTooLarge {
            points,
            limit: Galerkin::PROJECTION_LIMIT,
        });
    }
    let rule = TensorRule::isotropic(families, per_dim)?;
    let m = basis.len();
    let evaluator = BasisEvaluator::new(basis, families);
    let mut scratch = evaluator.scratch();
    let mut phi = vec![0.0; rule.len() * m];
    let mut inputs = vec![0.0; rule.len() * families.len()];
    for q in 0..rule.len() {
        let xi = rule.node(q);
        evaluator.eval_into(xi, &mut scratch, &mut phi[q * m..(q + 1) * m]);
        map.map_into(
            xi,
            &mut inputs[q * families.len()..(q + 1) * families.len()],
        );
    }
    Ok(Projection { rule, phi, inputs })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The truck's state-product weights in the monic basis are the Hermite linearization
    /// coefficients `1 / Π_d (s−i)!(s−j)!(s−k)!` (halved on the diagonal), to the classes'
    /// tolerance, and nearly all of them fall in classes.
    #[test]
    fn hermite_weights_are_the_linearization_coefficients() {
        let g = Galerkin::new(&crate::test_models::truck(), 4, SolverSettings::default()).unwrap();
        assert!(g.families.iter().all(|f| *f == Family::Hermite));
        let block = g.quadratic.as_ref().unwrap();
        let out = Basis::total_degree(4, 5).unwrap();
        let fact = |n: i64| (1..=n).product::<i64>() as f64;
        let t = &block.tensor;
        let rec = QuadraticBlock::RECORD;
        for r in 0..t.entries.rows.len() {
            let i = out.multi_index(t.entries.rows[r] as usize);
            for n in t.entries.range(r) {
                let w = t.entries.index[n];
                let (j, k) = ((w as u32) as usize / rec, (w >> 32) as usize / rec);
                let (a, b) = (out.multi_index(j), out.multi_index(k));
                let mut denominator = 1.0;
                for d in 0..4 {
                    let (x, y, z) = (i[d] as i64, a[d] as i64, b[d] as i64);
                    let s = (x + y + z) / 2;
                    assert!((x + y + z) % 2 == 0 && s >= x && s >= y && s >= z);
                    denominator *= fact(s - x) * fact(s - y) * fact(s - z);
                }
                let exact = if j == k { 0.5 } else { 1.0 } / denominator;
                let v = t.entries.values[n];
                assert!(
                    (v - exact).abs() <= ClassedRows::SAME_WEIGHT * exact,
                    "row {r}: {v} against {exact}"
                );
            }
        }
        let (classed, rest) = t.split();
        assert_eq!(classed + rest, 3465);
        assert!(classed >= 3400, "{classed} of 3465 in classes");
    }
}
