//! From parsed expressions to the engine's [`Expression`]s.
//!
//! Two stages:
//!
//! 1. [`build`] resolves names in an [`Ast`] against a [`Scope`] into a [`Node`]: constants (and
//!    `dt`) become numbers, inputs and states become indices, lets become shared references to
//!    their own compiled nodes. Constant subexpressions are folded here, and every check that has a column
//!    happens here (names allowed in the context, exponents, division by zero, size limits).
//! 2. [`Expander`] multiplies a node out into a [`Sum`] of products
//!    `coefficient × time factor × input monomial × state monomial × opaque factors`, and
//!    [`Assembler`] turns each product into a [`Term`] (no opaque factor) or a
//!    [`NonPolynomialTerm`] (with one), sharing identical time factors as one [`TimeFunction`].
//!    Time factors are functions of the stage time `t` and the step index `k_step`; both are
//!    passed through to the engine's closures, `(t, k)` and `(t, k, inputs, states)`.

use crate::error::{Context, ExpressionProblem, NameRole};
use crate::expr::{Ast, BinaryOp, Function, integer_exponent};
use gpcsim::system::{Expression, Monomial, NonPolynomialTerm, Term, TimeFunction};
use std::collections::btree_map::Entry;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::sync::Arc;

/// Largest positive integer exponent of an uncertain quantity (it is multiplied out).
pub const MAX_UNCERTAIN_EXPONENT: u32 = 100;
/// Largest number of products in one expanded expression.
pub const MAX_TERMS: usize = 10_000;
/// Largest number of products formed by one multiplication before merging.
const MAX_PAIRS: usize = 1_000_000;
/// Largest number of products formed while multiplying out a whole model (bounds the time a
/// hostile file can take).
pub const MAX_TOTAL_PAIRS: u64 = 2_000_000;
/// Largest total degree of an input or state monomial, and power of an opaque factor.
pub const MAX_DEGREE: u32 = 1_000;
/// Largest absolute power of one factor of a time function.
const MAX_TIME_POWER: i32 = 1_000_000;
/// Largest depth of a compiled expression with its lets substituted (bounds recursion when it
/// is evaluated).
pub const MAX_INLINED_DEPTH: usize = 2_048;
/// Largest number of nodes visited in one evaluation of a compiled expression with its lets
/// substituted (bounds the work of one evaluation).
pub const MAX_INLINED_SIZE: u64 = 100_000;

/// An error with the 1-based column it refers to.
pub type Located = (usize, ExpressionProblem);

/// An input or a state.
#[derive(Debug, Clone)]
pub struct Var {
    pub index: usize,
    pub name: Arc<str>,
}

/// A compiled let.
#[derive(Debug)]
pub struct LetDef {
    pub index: usize,
    pub name: Arc<str>,
    pub node: Node,
    depth: usize,
    size: u64,
    flags: Flags,
}

/// What a node depends on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Flags {
    /// On an input or a state.
    pub uncertain: bool,
    /// On `t` or `k_step`.
    pub timed: bool,
}

impl Flags {
    fn or(self, other: Flags) -> Flags {
        Flags {
            uncertain: self.uncertain || other.uncertain,
            timed: self.timed || other.timed,
        }
    }
}

/// An arithmetic operator other than `^`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    Add,
    Sub,
    Mul,
    Div,
}

impl Op {
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Op::Add => a + b,
            Op::Sub => a - b,
            Op::Mul => a * b,
            Op::Div => a / b,
        }
    }
    fn symbol(self) -> &'static str {
        match self {
            Op::Add => " + ",
            Op::Sub => " - ",
            Op::Mul => "*",
            Op::Div => "/",
        }
    }
}

/// A resolved expression.
#[derive(Debug, Clone)]
pub enum Node {
    Const(f64),
    /// `t`, the stage time.
    Time,
    /// `k_step`, the index of the step being taken.
    StepIndex,
    Input(Var),
    State(Var),
    /// A let, referred to at `column`.
    Let {
        def: Arc<LetDef>,
        column: usize,
    },
    Neg(Box<Node>),
    /// `column` is that of the operator (for errors found when multiplying out).
    Binary {
        op: Op,
        lhs: Box<Node>,
        rhs: Box<Node>,
        column: usize,
    },
    /// `base^exponent` with a constant integer exponent.
    PowInt {
        base: Box<Node>,
        exponent: i32,
        column: usize,
    },
    /// `base^exponent` otherwise; `base` is deterministic.
    PowReal {
        base: Box<Node>,
        exponent: Box<Node>,
    },
    Call {
        function: Function,
        args: Vec<Node>,
    },
}

const PREC_SUM: u8 = 1;
const PREC_PRODUCT: u8 = 2;
const PREC_NEG: u8 = 3;
const PREC_POW: u8 = 4;
const PREC_ATOM: u8 = 5;

/// A number, on one line, that parses back to the same `f64`.
pub fn format_number(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-4 || x.abs() >= 1e16) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl Node {
    /// Value at stage time `t` of step `k` with input values `inputs` and state values `states`.
    pub fn eval(&self, t: f64, k: usize, inputs: &[f64], states: &[f64]) -> f64 {
        match self {
            Node::Const(c) => *c,
            Node::Time => t,
            Node::StepIndex => k as f64,
            Node::Input(v) => inputs[v.index],
            Node::State(v) => states[v.index],
            Node::Let { def, .. } => def.node.eval(t, k, inputs, states),
            Node::Neg(a) => -a.eval(t, k, inputs, states),
            Node::Binary { op, lhs, rhs, .. } => op.apply(
                lhs.eval(t, k, inputs, states),
                rhs.eval(t, k, inputs, states),
            ),
            Node::PowInt { base, exponent, .. } => base.eval(t, k, inputs, states).powi(*exponent),
            Node::PowReal { base, exponent } => base
                .eval(t, k, inputs, states)
                .powf(exponent.eval(t, k, inputs, states)),
            Node::Call { function, args } => {
                let mut values = [f64::NAN; 2];
                for (slot, arg) in values.iter_mut().zip(args) {
                    *slot = arg.eval(t, k, inputs, states);
                }
                function.apply(&values[..args.len().min(2)])
            }
        }
    }

    /// What the node depends on.
    pub fn flags(&self) -> Flags {
        match self {
            Node::Const(_) => Flags::default(),
            Node::Time | Node::StepIndex => Flags {
                uncertain: false,
                timed: true,
            },
            Node::Input(_) | Node::State(_) => Flags {
                uncertain: true,
                timed: false,
            },
            Node::Let { def, .. } => def.flags,
            Node::Neg(a) | Node::PowInt { base: a, .. } => a.flags(),
            Node::Binary { lhs, rhs, .. }
            | Node::PowReal {
                base: lhs,
                exponent: rhs,
            } => lhs.flags().or(rhs.flags()),
            Node::Call { args, .. } => args
                .iter()
                .fold(Flags::default(), |acc, a| acc.or(a.flags())),
        }
    }

    /// Adds the inputs and states it depends on.
    fn dependencies(&self, inputs: &mut BTreeSet<usize>, states: &mut BTreeSet<usize>) {
        match self {
            Node::Const(_) | Node::Time | Node::StepIndex => {}
            Node::Input(v) => {
                inputs.insert(v.index);
            }
            Node::State(v) => {
                states.insert(v.index);
            }
            Node::Let { def, .. } => def.node.dependencies(inputs, states),
            Node::Neg(a) | Node::PowInt { base: a, .. } => a.dependencies(inputs, states),
            Node::Binary { lhs, rhs, .. }
            | Node::PowReal {
                base: lhs,
                exponent: rhs,
            } => {
                lhs.dependencies(inputs, states);
                rhs.dependencies(inputs, states);
            }
            Node::Call { args, .. } => args.iter().for_each(|a| a.dependencies(inputs, states)),
        }
    }

    fn precedence(&self) -> u8 {
        match self {
            Node::Const(c) if c.is_sign_negative() => PREC_NEG,
            Node::Const(_)
            | Node::Time
            | Node::StepIndex
            | Node::Input(_)
            | Node::State(_)
            | Node::Let { .. }
            | Node::Call { .. } => PREC_ATOM,
            Node::Neg(_) => PREC_NEG,
            Node::Binary {
                op: Op::Add | Op::Sub,
                ..
            } => PREC_SUM,
            Node::Binary { .. } => PREC_PRODUCT,
            Node::PowInt { .. } | Node::PowReal { .. } => PREC_POW,
        }
    }

    /// The expression in the model language, with minimal parentheses; lets appear by name.
    /// Distinct nodes print differently, so the text serves as a key.
    pub fn text(&self) -> String {
        let mut out = String::new();
        self.write(&mut out);
        out
    }

    fn write_operand(&self, out: &mut String, parenthesize: bool) {
        if parenthesize {
            out.push('(');
            self.write(out);
            out.push(')');
        } else {
            self.write(out);
        }
    }

    fn write(&self, out: &mut String) {
        match self {
            Node::Const(c) => out.push_str(&format_number(*c)),
            Node::Time => out.push('t'),
            Node::StepIndex => out.push_str("k_step"),
            Node::Input(v) | Node::State(v) => out.push_str(&v.name),
            Node::Let { def, .. } => out.push_str(&def.name),
            Node::Neg(a) => {
                out.push('-');
                a.write_operand(out, a.precedence() <= PREC_NEG);
            }
            Node::Binary { op, lhs, rhs, .. } => {
                let p = self.precedence();
                lhs.write_operand(out, lhs.precedence() < p);
                out.push_str(op.symbol());
                rhs.write_operand(out, rhs.precedence() <= p.max(PREC_NEG));
            }
            Node::PowInt { base, exponent, .. } => {
                base.write_operand(out, base.precedence() <= PREC_POW);
                if *exponent < 0 {
                    let _ = write!(out, "^({exponent})");
                } else {
                    let _ = write!(out, "^{exponent}");
                }
            }
            Node::PowReal { base, exponent } => {
                base.write_operand(out, base.precedence() <= PREC_POW);
                out.push('^');
                exponent.write_operand(out, exponent.precedence() < PREC_ATOM);
            }
            Node::Call { function, args } => {
                out.push_str(function.name());
                out.push('(');
                for (i, a) in args.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    a.write(out);
                }
                out.push(')');
            }
        }
    }
}

/// A defined name.
#[derive(Debug, Clone, Copy)]
pub struct Symbol {
    pub role: NameRole,
    pub index: usize,
}

/// The names an expression may use.
pub struct Scope<'a> {
    pub symbols: &'a HashMap<String, Symbol>,
    /// Values of the constants defined so far.
    pub constants: &'a [f64],
    pub inputs: &'a [Arc<str>],
    pub states: &'a [Arc<str>],
    /// Compiled lets (`None` while not yet compiled).
    pub lets: &'a [Option<Arc<LetDef>>],
    /// The time step, once the time grid is known (it is, wherever `dt` is allowed).
    pub dt: Option<f64>,
    pub context: Context,
}

/// A node with its depth and size (lets substituted).
struct Built {
    node: Node,
    depth: usize,
    size: u64,
}

fn leaf(node: Node) -> Built {
    Built {
        node,
        depth: 1,
        size: 1,
    }
}

impl Scope<'_> {
    fn resolve(&self, name: &str, column: usize) -> Result<Built, ExpressionProblem> {
        let not_allowed = |role| ExpressionProblem::NotAllowed {
            name: name.to_string(),
            role,
            context: self.context,
        };
        let unknown = || ExpressionProblem::UnknownName {
            name: name.to_string(),
        };
        match name {
            "t" | "k_step" => {
                let (role, node) = if name == "t" {
                    (NameRole::Time, Node::Time)
                } else {
                    (NameRole::StepIndex, Node::StepIndex)
                };
                return if self.context == Context::Rate {
                    Ok(leaf(node))
                } else {
                    Err(not_allowed(role))
                };
            }
            "dt" => {
                return match (self.context, self.dt) {
                    (Context::Initial | Context::Rate, Some(dt)) => Ok(leaf(Node::Const(dt))),
                    _ => Err(not_allowed(NameRole::TimeStep)),
                };
            }
            _ => {}
        }
        let symbol = *self.symbols.get(name).ok_or_else(unknown)?;
        let allowed = match symbol.role {
            NameRole::Constant => true,
            NameRole::Input => matches!(self.context, Context::Initial | Context::Rate),
            _ => self.context == Context::Rate,
        };
        if !allowed {
            return Err(not_allowed(symbol.role));
        }
        let var = |names: &[Arc<str>]| {
            names.get(symbol.index).map(|n| Var {
                index: symbol.index,
                name: n.clone(),
            })
        };
        match symbol.role {
            NameRole::Constant => match self.constants.get(symbol.index) {
                Some(&v) => Ok(leaf(Node::Const(v))),
                None => Err(ExpressionProblem::UsedBeforeDefinition {
                    name: name.to_string(),
                }),
            },
            NameRole::Input => var(self.inputs)
                .map(|v| leaf(Node::Input(v)))
                .ok_or_else(unknown),
            NameRole::State => var(self.states)
                .map(|v| leaf(Node::State(v)))
                .ok_or_else(unknown),
            NameRole::Let => match self.lets.get(symbol.index).and_then(Option::as_ref) {
                Some(def) => Ok(match def.node {
                    Node::Const(c) => leaf(Node::Const(c)),
                    _ => Built {
                        node: Node::Let {
                            def: def.clone(),
                            column,
                        },
                        depth: def.depth,
                        size: def.size,
                    },
                }),
                None => Err(unknown()),
            },
            // Predefined names are resolved above and never in the symbol table.
            _ => Err(unknown()),
        }
    }
}

fn checked(node: Node, depth: usize, size: u64, column: usize) -> Result<Built, Located> {
    if depth > MAX_INLINED_DEPTH {
        return Err((
            column,
            ExpressionProblem::TooLarge {
                what: "depth",
                limit: MAX_INLINED_DEPTH as u64,
            },
        ));
    }
    if size > MAX_INLINED_SIZE {
        return Err((
            column,
            ExpressionProblem::TooLarge {
                what: "number of operations",
                limit: MAX_INLINED_SIZE,
            },
        ));
    }
    Ok(Built { node, depth, size })
}

fn folded(value: f64, column: usize) -> Result<Built, Located> {
    if value.is_finite() {
        Ok(leaf(Node::Const(value)))
    } else {
        Err((column, ExpressionProblem::NotFinite { value }))
    }
}

/// Resolves and folds `ast` in `scope`.
pub fn build(ast: &Ast, scope: &Scope) -> Result<Node, Located> {
    build_inner(ast, scope).map(|b| b.node)
}

/// Compiles a let's expression into its [`LetDef`] (node, depth, size, dependencies).
pub fn define_let(
    index: usize,
    name: Arc<str>,
    ast: &Ast,
    scope: &Scope,
) -> Result<LetDef, Located> {
    let built = build_inner(ast, scope)?;
    Ok(LetDef {
        index,
        name,
        flags: built.node.flags(),
        node: built.node,
        depth: built.depth,
        size: built.size,
    })
}

fn build_inner(ast: &Ast, scope: &Scope) -> Result<Built, Located> {
    match ast {
        Ast::Number(v) => folded(*v, 1),
        Ast::Name { name, column } => scope.resolve(name, *column).map_err(|p| (*column, p)),
        Ast::Neg { operand, column } => {
            let a = build_inner(operand, scope)?;
            match a.node {
                Node::Const(c) => folded(-c, *column),
                node => checked(
                    Node::Neg(Box::new(node)),
                    a.depth + 1,
                    a.size.saturating_add(1),
                    *column,
                ),
            }
        }
        Ast::Binary {
            op,
            lhs,
            rhs,
            column,
        } => {
            let column = *column;
            let l = build_inner(lhs, scope)?;
            let r = build_inner(rhs, scope)?;
            let depth = 1 + l.depth.max(r.depth);
            let size = l.size.saturating_add(r.size).saturating_add(1);
            let op = match op {
                BinaryOp::Add => Op::Add,
                BinaryOp::Sub => Op::Sub,
                BinaryOp::Mul => Op::Mul,
                BinaryOp::Div => Op::Div,
                BinaryOp::Pow => return power(l, r, depth, size, column),
            };
            if op == Op::Div && matches!(r.node, Node::Const(c) if c == 0.0) {
                return Err((column, ExpressionProblem::DivisionByZero));
            }
            match (&l.node, &r.node) {
                (Node::Const(a), Node::Const(b)) => folded(op.apply(*a, *b), column),
                _ => checked(
                    Node::Binary {
                        op,
                        lhs: Box::new(l.node),
                        rhs: Box::new(r.node),
                        column,
                    },
                    depth,
                    size,
                    column,
                ),
            }
        }
        Ast::Call {
            function,
            args,
            column,
        } => {
            let built = args
                .iter()
                .map(|a| build_inner(a, scope))
                .collect::<Result<Vec<_>, _>>()?;
            let depth = 1 + built.iter().map(|b| b.depth).max().unwrap_or(0);
            let size = built.iter().fold(1u64, |s, b| s.saturating_add(b.size));
            let constants: Option<Vec<f64>> = built
                .iter()
                .map(|b| match b.node {
                    Node::Const(c) => Some(c),
                    _ => None,
                })
                .collect();
            match constants {
                Some(values) => folded(function.apply(&values), *column),
                None => checked(
                    Node::Call {
                        function: *function,
                        args: built.into_iter().map(|b| b.node).collect(),
                    },
                    depth,
                    size,
                    *column,
                ),
            }
        }
    }
}

fn power(
    base: Built,
    exponent: Built,
    depth: usize,
    size: u64,
    column: usize,
) -> Result<Built, Located> {
    let uncertain = base.node.flags().uncertain;
    match exponent.node {
        Node::Const(n) => {
            if let Node::Const(b) = base.node {
                return folded(crate::expr::power(b, n), column);
            }
            match integer_exponent(n) {
                Some(k) => {
                    if uncertain && k > MAX_UNCERTAIN_EXPONENT as i32 {
                        return Err((
                            column,
                            ExpressionProblem::ExponentTooLarge {
                                exponent: n,
                                limit: MAX_UNCERTAIN_EXPONENT,
                            },
                        ));
                    }
                    checked(
                        Node::PowInt {
                            base: Box::new(base.node),
                            exponent: k,
                            column,
                        },
                        depth,
                        size,
                        column,
                    )
                }
                None if uncertain && n.fract() == 0.0 => Err((
                    column,
                    ExpressionProblem::ExponentTooLarge {
                        exponent: n,
                        limit: MAX_UNCERTAIN_EXPONENT,
                    },
                )),
                None if uncertain => Err((
                    column,
                    ExpressionProblem::NonIntegerExponent { exponent: Some(n) },
                )),
                None => checked(
                    Node::PowReal {
                        base: Box::new(base.node),
                        exponent: Box::new(Node::Const(n)),
                    },
                    depth,
                    size,
                    column,
                ),
            }
        }
        _ if uncertain => Err((
            column,
            ExpressionProblem::NonIntegerExponent { exponent: None },
        )),
        node => checked(
            Node::PowReal {
                base: Box::new(base.node),
                exponent: Box::new(node),
            },
            depth,
            size,
            column,
        ),
    }
}

/// Identifies a product of a [`Sum`]: its monomials, time factors and opaque factors.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Key {
    pub states: Monomial,
    pub inputs: Monomial,
    /// `(atom, power)`, sorted: deterministic factors of `t` and `k_step` (see [`Interner`]).
    pub time: Vec<(usize, i32)>,
    /// `(opaque factor, power)`, sorted: non-polynomial factors of inputs and states.
    pub opaque: Vec<(usize, u32)>,
}

fn merge_powers<P: Copy + Default + PartialEq>(
    a: &[(usize, P)],
    b: &[(usize, P)],
    add: impl Fn(P, P) -> Option<P>,
) -> Option<Vec<(usize, P)>> {
    let mut map: BTreeMap<usize, P> = a.iter().copied().collect();
    for &(id, p) in b {
        let entry = map.entry(id).or_default();
        *entry = add(*entry, p)?;
    }
    Some(
        map.into_iter()
            .filter(|&(_, p)| p != P::default())
            .collect(),
    )
}

impl Key {
    fn times(&self, other: &Key, column: usize) -> Result<Key, Located> {
        let degree_error = || {
            (
                column,
                ExpressionProblem::DegreeTooHigh { limit: MAX_DEGREE },
            )
        };
        let monomial = |a: &Monomial, b: &Monomial| {
            if u64::from(a.degree()) + u64::from(b.degree()) > u64::from(MAX_DEGREE) {
                Err(degree_error())
            } else {
                Ok(a.times(b))
            }
        };
        let time = merge_powers(&self.time, &other.time, |a: i32, b: i32| {
            a.checked_add(b).filter(|s| s.abs() <= MAX_TIME_POWER)
        })
        .ok_or((
            column,
            ExpressionProblem::ExponentTooLarge {
                exponent: f64::from(MAX_TIME_POWER) + 1.0,
                limit: MAX_TIME_POWER as u32,
            },
        ))?;
        let opaque = merge_powers(&self.opaque, &other.opaque, |a: u32, b: u32| {
            a.checked_add(b).filter(|&s| s <= MAX_DEGREE)
        })
        .ok_or_else(degree_error)?;
        Ok(Key {
            states: monomial(&self.states, &other.states)?,
            inputs: monomial(&self.inputs, &other.inputs)?,
            time,
            opaque,
        })
    }
}

/// A sum of products, like terms merged, no zero coefficients.
#[derive(Debug, Clone, Default)]
pub struct Sum(pub BTreeMap<Key, f64>);

impl Sum {
    fn constant(c: f64) -> Sum {
        Sum::single(c, Key::default())
    }

    fn single(c: f64, key: Key) -> Sum {
        let mut s = Sum::default();
        s.add_term(key, c);
        s
    }

    fn add_term(&mut self, key: Key, c: f64) {
        if c == 0.0 {
            return;
        }
        match self.0.entry(key) {
            Entry::Vacant(e) => {
                e.insert(c);
            }
            Entry::Occupied(mut e) => {
                *e.get_mut() += c;
                if *e.get() == 0.0 {
                    e.remove();
                }
            }
        }
    }

    fn add(mut self, other: Sum, sign: f64, column: usize) -> Result<Sum, Located> {
        for (key, c) in other.0 {
            self.add_term(key, sign * c);
        }
        self.check(column)
    }

    fn check(self, column: usize) -> Result<Sum, Located> {
        if self.0.len() > MAX_TERMS {
            return Err((column, ExpressionProblem::TooManyTerms { limit: MAX_TERMS }));
        }
        if let Some(&value) = self.0.values().find(|v| !v.is_finite()) {
            return Err((column, ExpressionProblem::NotFinite { value }));
        }
        Ok(self)
    }

    /// The product; `work` counts the products formed, against [`MAX_TOTAL_PAIRS`].
    fn mul(&self, other: &Sum, column: usize, work: &mut u64) -> Result<Sum, Located> {
        let pairs = self.0.len().saturating_mul(other.0.len());
        if pairs > MAX_PAIRS {
            return Err((column, ExpressionProblem::TooManyTerms { limit: MAX_TERMS }));
        }
        *work = work.saturating_add(pairs as u64);
        if *work > MAX_TOTAL_PAIRS {
            return Err((
                column,
                ExpressionProblem::TooLarge {
                    what: "products formed while multiplying out the model",
                    limit: MAX_TOTAL_PAIRS,
                },
            ));
        }
        let mut out = Sum::default();
        for (ka, ca) in &self.0 {
            for (kb, cb) in &other.0 {
                out.add_term(ka.times(kb, column)?, ca * cb);
            }
            if out.0.len() > MAX_TERMS {
                return Err((column, ExpressionProblem::TooManyTerms { limit: MAX_TERMS }));
            }
        }
        out.check(column)
    }

    fn pow(&self, n: u32, column: usize, work: &mut u64) -> Result<Sum, Located> {
        let mut out = Sum::constant(1.0);
        for _ in 0..n {
            out = out.mul(self, column, work)?;
        }
        Ok(out)
    }
}

/// Deterministic factors of `t` and `k_step` ("atoms") and non-polynomial factors ("opaque"),
/// each stored once under its text.
#[derive(Default)]
pub struct Interner {
    atoms: Factors,
    opaque: Factors,
    /// Products formed so far (see [`MAX_TOTAL_PAIRS`]).
    work: u64,
}

#[derive(Default)]
struct Factors {
    nodes: Vec<Arc<Node>>,
    texts: Vec<String>,
    index: HashMap<String, usize>,
}

impl Factors {
    fn intern(&mut self, node: &Node) -> usize {
        let text = node.text();
        if let Some(&i) = self.index.get(&text) {
            return i;
        }
        let i = self.nodes.len();
        self.nodes.push(Arc::new(node.clone()));
        self.texts.push(text.clone());
        self.index.insert(text, i);
        i
    }

    /// `text^power`, parenthesized where needed.
    fn factor_text(&self, id: usize, power: i64, out: &mut String) {
        let node = &self.nodes[id];
        let text = &self.texts[id];
        let p = node.precedence();
        if power == 1 {
            if p < PREC_PRODUCT || p == PREC_NEG {
                let _ = write!(out, "({text})");
            } else {
                out.push_str(text);
            }
        } else {
            if p <= PREC_POW {
                let _ = write!(out, "({text})");
            } else {
                out.push_str(text);
            }
            if power < 0 {
                let _ = write!(out, "^({power})");
            } else {
                let _ = write!(out, "^{power}");
            }
        }
    }
}

/// A deterministic factor `coefficient × Π atom^power`.
struct DetFactor {
    coefficient: f64,
    time: Vec<(usize, i32)>,
}

/// Multiplies nodes out into [`Sum`]s.
pub struct Expander<'a> {
    pub interner: &'a mut Interner,
    /// The expansion of each let (`None` while not yet expanded).
    pub let_sums: &'a [Option<Sum>],
}

fn time_power_error(column: usize) -> Located {
    (
        column,
        ExpressionProblem::ExponentTooLarge {
            exponent: f64::from(MAX_TIME_POWER) + 1.0,
            limit: MAX_TIME_POWER.unsigned_abs(),
        },
    )
}

impl Expander<'_> {
    /// The expansion of `node`. Errors carry the column of the operator where they arise; the
    /// expansions of lets are made before (their errors name the let).
    pub fn expand(&mut self, node: &Node) -> Result<Sum, Located> {
        let flags = node.flags();
        if !flags.uncertain {
            if !flags.timed {
                // Deterministic nodes without `t` and `k_step` were folded to constants when
                // built.
                return Sum::constant(node.eval(0.0, 0, &[], &[])).check(1);
            }
            let factor = self.det_factor(node)?;
            return Ok(Sum::single(
                factor.coefficient,
                Key {
                    time: factor.time,
                    ..Key::default()
                },
            ));
        }
        match node {
            Node::Input(v) => Ok(Sum::single(
                1.0,
                Key {
                    inputs: Monomial::var(v.index),
                    ..Key::default()
                },
            )),
            Node::State(v) => Ok(Sum::single(
                1.0,
                Key {
                    states: Monomial::var(v.index),
                    ..Key::default()
                },
            )),
            Node::Let { def, column } => {
                match self.let_sums.get(def.index).and_then(Option::as_ref) {
                    Some(sum) => Ok(sum.clone()),
                    None => Err((
                        *column,
                        ExpressionProblem::UnknownName {
                            name: def.name.to_string(),
                        },
                    )),
                }
            }
            Node::Neg(a) => {
                let mut sum = self.expand(a)?;
                sum.0.values_mut().for_each(|c| *c = -*c);
                Ok(sum)
            }
            Node::Binary {
                op,
                lhs,
                rhs,
                column,
            } => {
                let column = *column;
                let l = self.expand(lhs)?;
                match op {
                    Op::Add => l.add(self.expand(rhs)?, 1.0, column),
                    Op::Sub => l.add(self.expand(rhs)?, -1.0, column),
                    Op::Mul => {
                        let r = self.expand(rhs)?;
                        l.mul(&r, column, &mut self.interner.work)
                    }
                    Op::Div if rhs.flags().uncertain => {
                        let reciprocal = self.opaque(&Node::Binary {
                            op: Op::Div,
                            lhs: Box::new(Node::Const(1.0)),
                            rhs: rhs.clone(),
                            column,
                        });
                        l.mul(&reciprocal, column, &mut self.interner.work)
                    }
                    Op::Div => {
                        let d = self.det_factor(rhs)?;
                        if d.coefficient == 0.0 {
                            return Err((column, ExpressionProblem::DivisionByZero));
                        }
                        let reciprocal = Sum::single(
                            1.0 / d.coefficient,
                            Key {
                                time: d.time.iter().map(|&(a, p)| (a, -p)).collect(),
                                ..Key::default()
                            },
                        );
                        l.mul(&reciprocal, column, &mut self.interner.work)
                    }
                }
            }
            Node::PowInt {
                base,
                exponent,
                column,
            } if *exponent >= 0 => match u32::try_from(*exponent) {
                Ok(n) if n <= MAX_UNCERTAIN_EXPONENT => {
                    self.expand(base)?.pow(n, *column, &mut self.interner.work)
                }
                _ => Err((
                    *column,
                    ExpressionProblem::ExponentTooLarge {
                        exponent: f64::from(*exponent),
                        limit: MAX_UNCERTAIN_EXPONENT,
                    },
                )),
            },
            Node::PowInt { .. } | Node::PowReal { .. } | Node::Call { .. } => Ok(self.opaque(node)),
            // Deterministic, handled above; answer anyway rather than panic.
            Node::Const(_) | Node::Time | Node::StepIndex => {
                Sum::constant(node.eval(0.0, 0, &[], &[])).check(1)
            }
        }
    }

    fn opaque(&mut self, node: &Node) -> Sum {
        let id = self.interner.opaque.intern(node);
        Sum::single(
            1.0,
            Key {
                opaque: vec![(id, 1)],
                ..Key::default()
            },
        )
    }

    /// `coefficient × Π atom^power` for a deterministic node: products, quotients and integer
    /// powers are taken apart, anything else that depends on `t` or `k_step` is an atom.
    fn det_factor(&mut self, node: &Node) -> Result<DetFactor, Located> {
        let (factor, column) = match node {
            Node::Const(c) => (
                DetFactor {
                    coefficient: *c,
                    time: Vec::new(),
                },
                1,
            ),
            Node::Let { def, column } => {
                // Errors inside the let's own text are reported where it is used.
                let f = self.det_factor(&def.node).map_err(|(_, p)| (*column, p))?;
                (f, *column)
            }
            Node::Neg(a) => {
                let mut f = self.det_factor(a)?;
                f.coefficient = -f.coefficient;
                (f, 1)
            }
            Node::Binary {
                op: op @ (Op::Mul | Op::Div),
                lhs,
                rhs,
                column,
            } => {
                let a = self.det_factor(lhs)?;
                let b = self.det_factor(rhs)?;
                let (cb, tb): (f64, Vec<(usize, i32)>) = if *op == Op::Div {
                    if b.coefficient == 0.0 {
                        return Err((*column, ExpressionProblem::DivisionByZero));
                    }
                    (
                        1.0 / b.coefficient,
                        b.time.iter().map(|&(id, p)| (id, -p)).collect(),
                    )
                } else {
                    (b.coefficient, b.time)
                };
                let time = merge_powers(&a.time, &tb, |x: i32, y: i32| {
                    x.checked_add(y).filter(|s| s.abs() <= MAX_TIME_POWER)
                })
                .ok_or_else(|| time_power_error(*column))?;
                (
                    DetFactor {
                        coefficient: a.coefficient * cb,
                        time,
                    },
                    *column,
                )
            }
            Node::PowInt {
                base,
                exponent,
                column,
            } if exponent.abs() <= 1_000 => {
                let b = self.det_factor(base)?;
                if b.coefficient == 0.0 && *exponent < 0 {
                    return Err((*column, ExpressionProblem::DivisionByZero));
                }
                let mut time = Vec::with_capacity(b.time.len());
                for &(id, p) in &b.time {
                    let q = p
                        .checked_mul(*exponent)
                        .filter(|q| q.abs() <= MAX_TIME_POWER)
                        .ok_or_else(|| time_power_error(*column))?;
                    if q != 0 {
                        time.push((id, q));
                    }
                }
                (
                    DetFactor {
                        coefficient: b.coefficient.powi(*exponent),
                        time,
                    },
                    *column,
                )
            }
            _ => (
                DetFactor {
                    coefficient: 1.0,
                    time: vec![(self.interner.atoms.intern(node), 1)],
                },
                1,
            ),
        };
        if !factor.coefficient.is_finite() {
            return Err((
                column,
                ExpressionProblem::NotFinite {
                    value: factor.coefficient,
                },
            ));
        }
        Ok(factor)
    }
}

/// Turns [`Sum`]s into [`Expression`]s, sharing time functions.
pub struct Assembler {
    pub interner: Interner,
    pub time_functions: Vec<TimeFunction>,
    time_function_index: HashMap<Vec<(usize, i32)>, usize>,
    pub input_names: Vec<Arc<str>>,
    pub state_names: Vec<Arc<str>>,
}

fn monomial_text(m: &Monomial, names: &[Arc<str>], out: &mut Vec<String>) {
    for &(v, p) in m.powers() {
        let name = names.get(v).map_or("?", |n| n);
        if p == 1 {
            out.push(name.to_string());
        } else {
            out.push(format!("{name}^{p}"));
        }
    }
}

impl Assembler {
    pub fn new(input_names: Vec<Arc<str>>, state_names: Vec<Arc<str>>) -> Self {
        Self {
            interner: Interner::default(),
            time_functions: Vec::new(),
            time_function_index: HashMap::new(),
            input_names,
            state_names,
        }
    }

    fn time_text(&self, time: &[(usize, i32)]) -> Vec<String> {
        time.iter()
            .map(|&(id, p)| {
                let mut s = String::new();
                self.interner.atoms.factor_text(id, i64::from(p), &mut s);
                s
            })
            .collect()
    }

    fn time_nodes(&self, time: &[(usize, i32)]) -> Vec<(Arc<Node>, i32)> {
        time.iter()
            .map(|&(id, p)| (self.interner.atoms.nodes[id].clone(), p))
            .collect()
    }

    fn time_function(&mut self, time: &[(usize, i32)]) -> usize {
        if let Some(&i) = self.time_function_index.get(time) {
            return i;
        }
        let description = self.time_text(time).join("*");
        let factors = self.time_nodes(time);
        let i = self.time_functions.len();
        self.time_functions
            .push(TimeFunction::new(description, move |t, step| {
                factors.iter().fold(1.0, |acc, (node, p)| {
                    acc * node.eval(t, step, &[], &[]).powi(*p)
                })
            }));
        self.time_function_index.insert(time.to_vec(), i);
        i
    }

    /// The [`Expression`] of a sum.
    pub fn expression(&mut self, sum: &Sum) -> Expression {
        let mut out = Expression::default();
        for (key, &coefficient) in &sum.0 {
            if key.opaque.is_empty() {
                let time_function = (!key.time.is_empty()).then(|| self.time_function(&key.time));
                out.terms.push(Term {
                    coefficient,
                    time_function,
                    inputs: key.inputs.clone(),
                    states: key.states.clone(),
                });
            } else {
                out.nonpolynomial.push(self.nonpolynomial(key, coefficient));
            }
        }
        out
    }

    fn nonpolynomial(&self, key: &Key, coefficient: f64) -> NonPolynomialTerm {
        let mut parts = Vec::new();
        if coefficient != 1.0 {
            parts.push(format_number(coefficient));
        }
        parts.extend(self.time_text(&key.time));
        monomial_text(&key.inputs, &self.input_names, &mut parts);
        monomial_text(&key.states, &self.state_names, &mut parts);
        let mut inputs: BTreeSet<usize> = key.inputs.powers().iter().map(|&(v, _)| v).collect();
        let mut states: BTreeSet<usize> = key.states.powers().iter().map(|&(v, _)| v).collect();
        let mut opaque = Vec::new();
        for &(id, p) in &key.opaque {
            let mut s = String::new();
            self.interner.opaque.factor_text(id, i64::from(p), &mut s);
            parts.push(s);
            let node = self.interner.opaque.nodes[id].clone();
            node.dependencies(&mut inputs, &mut states);
            opaque.push((node, i32::try_from(p).unwrap_or(i32::MAX)));
        }
        let time = self.time_nodes(&key.time);
        let input_monomial = key.inputs.clone();
        let state_monomial = key.states.clone();
        NonPolynomialTerm::new(
            parts.join("*"),
            inputs.into_iter().collect(),
            states.into_iter().collect(),
            move |t, step, u, x| {
                let mut v = coefficient * input_monomial.eval(u) * state_monomial.eval(x);
                for (node, p) in &time {
                    v *= node.eval(t, step, u, x).powi(*p);
                }
                for (node, p) in &opaque {
                    v *= node.eval(t, step, u, x).powi(*p);
                }
                v
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse;
    use proptest::prelude::*;

    struct Names {
        symbols: HashMap<String, Symbol>,
        inputs: Vec<Arc<str>>,
        states: Vec<Arc<str>>,
    }

    fn names() -> Names {
        let mut symbols = HashMap::new();
        symbols.insert(
            "k".to_string(),
            Symbol {
                role: NameRole::Input,
                index: 0,
            },
        );
        symbols.insert(
            "y".to_string(),
            Symbol {
                role: NameRole::State,
                index: 0,
            },
        );
        symbols.insert(
            "c".to_string(),
            Symbol {
                role: NameRole::Constant,
                index: 0,
            },
        );
        Names {
            symbols,
            inputs: vec![Arc::from("k")],
            states: vec![Arc::from("y")],
        }
    }

    fn compile(text: &str, n: &Names) -> Result<Node, String> {
        let scope = Scope {
            symbols: &n.symbols,
            constants: &[-0.75],
            inputs: &n.inputs,
            states: &n.states,
            lets: &[],
            dt: Some(0.25),
            context: Context::Rate,
        };
        let ast = parse(text).map_err(|e| e.to_string())?;
        build(&ast, &scope).map_err(|(c, p)| format!("{p} at {c}"))
    }

    fn expression() -> impl Strategy<Value = String> {
        let leaf = prop_oneof![
            Just("y".to_string()),
            Just("k".to_string()),
            Just("t".to_string()),
            Just("k_step".to_string()),
            Just("dt".to_string()),
            Just("c".to_string()),
            (0u32..20).prop_map(|n| format!("{}", f64::from(n) / 8.0)),
        ];
        leaf.prop_recursive(5, 32, 2, |inner| {
            prop_oneof![
                (inner.clone(), inner.clone(), 0usize..4).prop_map(|(a, b, op)| {
                    let op = ["+", "-", "*", "/"][op];
                    format!("{a} {op} {b}")
                }),
                (inner.clone(), inner.clone(), 0usize..4).prop_map(|(a, b, op)| {
                    let op = ["+", "-", "*", "/"][op];
                    format!("({a}) {op} ({b})")
                }),
                (inner.clone(), -3i32..4).prop_map(|(a, n)| format!("({a})^{n}")),
                (inner.clone(), -3i32..4).prop_map(|(a, n)| format!("{a}^{n}")),
                inner.clone().prop_map(|a| format!("t^({a})")),
                inner.clone().prop_map(|a| format!("-{a}")),
                inner.clone().prop_map(|a| format!("-({a})")),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("max({a}, sin({b}))")),
                inner.prop_map(|a| format!("round({a})")),
            ]
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The text of a node parses back to a node with the same text and the same value:
        /// texts identify atoms and opaque factors, so this must hold.
        #[test]
        fn node_text_round_trips(text in expression(), y in -2.0f64..2.0, k in -2.0f64..2.0, t in 0.0f64..2.0, step in 0usize..10) {
            let n = names();
            let Ok(node) = compile(&text, &n) else { return Ok(()) };
            let printed = node.text();
            let again = compile(&printed, &n).map_err(|e| TestCaseError::fail(format!("{printed}: {e}")))?;
            prop_assert_eq!(&again.text(), &printed);
            let (a, b) = (node.eval(t, step, &[k], &[y]), again.eval(t, step, &[k], &[y]));
            prop_assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()), "{} -> {}: {} vs {}", text, printed, a, b);
        }
    }

    #[test]
    fn printing_uses_minimal_parentheses() {
        let n = names();
        for (text, printed) in [
            ("y - (k - t)", "y - (k - t)"),
            ("(y - k) - t", "y - k - t"),
            ("-(y*k)", "-(y*k)"),
            ("-y^2", "-y^2"),
            ("(-y)^2", "(-y)^2"),
            ("y^2^3", "y^8"),
            ("t^2^k", "t^(2^k)"),
            ("(t^2)^k", "(t^2)^k"),
            ("y*(-k)", "y*(-k)"),
            ("c*t", "-0.75*t"),
            ("t - c", "t - (-0.75)"),
            ("1e-7*t + 1e20", "1e-7*t + 1e20"),
            ("y^-2", "y^(-2)"),
            ("k_step - round(2/dt)", "k_step - 8"),
            ("round(t)*k_step^2", "round(t)*k_step^2"),
        ] {
            assert_eq!(compile(text, &n).unwrap().text(), printed, "{text}");
        }
    }
}
