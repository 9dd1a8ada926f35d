//! The expression language of model files: lexer, parser and a direct evaluator.
//!
//! # Grammar (EBNF)
//!
//! ```text
//! expression = sum ;
//! sum        = product , { ( "+" | "-" ) , product } ;          (* left-associative *)
//! product    = unary , { ( "*" | "/" ) , unary } ;              (* left-associative *)
//! unary      = "-" , unary | power ;
//! power      = primary , [ "^" , unary ] ;                      (* right-associative *)
//! primary    = number | call | name | "(" , sum , ")" ;
//! call       = function , "(" , [ sum , { "," , sum } ] , ")" ;
//! function   = "exp" | "log" | "sqrt" | "sin" | "cos" | "tanh" | "abs"
//!            | "min" | "max" | "step" | "round" ;
//! name       = letter , { letter | digit | "_" } ;              (* letter includes "_" *)
//! number     = digits , [ "." , [ digits ] ] , [ exponent ]
//!            | "." , digits , [ exponent ] ;
//! exponent   = ( "e" | "E" ) , [ "+" | "-" ] , digits ;
//! ```
//!
//! Consequences, as in mathematics: `-2^2` is `-(2^2) = -4`, `2^3^2` is `2^(3^2) = 512`,
//! `a-b-c` is `(a-b)-c`, and `2^-1` is `0.5`. `step(x)` is 1 for `x >= 0` and 0 otherwise (also
//! 0 for NaN); `round(x)` is the nearest integer, halves away from zero (`round(2.5) = 3`,
//! `round(-2.5) = -3`, as [`f64::round`]); `min` and `max` take two arguments, every other
//! function one. There is no implicit multiplication (`2x` is an error) and no unary plus.
//!
//! Names are resolved by whoever evaluates the tree. In model files, [`RESERVED_NAMES`] are
//! predefined: `t` the time, `k_step` the index $k$ of the step being taken ($t_k = k\,\Delta t$;
//! the same at every Runge–Kutta stage of a step, while `t` moves with the stages) and `dt` the
//! time step $\Delta t$ of `[time]`; no constant, input, let or state may take these names or a
//! function's name.
//!
//! Columns in errors are 1-based and count characters (not bytes) from the start of the text.
//! The parser never panics and never recurses without bound: a tree deeper than [`MAX_DEPTH`]
//! (nested parentheses, chains of operators or of unary minus) is refused with
//! [`ExprErrorKind::TooDeep`].

use std::fmt;

/// Largest depth of a parsed tree (and of the parser's recursion).
pub const MAX_DEPTH: usize = 256;

/// The names predefined in model files: the time `t`, the step index `k_step` and the time step
/// `dt` (see the module documentation).
pub const RESERVED_NAMES: [&str; 3] = ["t", "k_step", "dt"];

/// The function names, space-separated, for messages.
fn function_names() -> String {
    Function::ALL.map(Function::name).join(" ")
}

/// A built-in function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum Function {
    /// `exp(x)`.
    Exp,
    /// `log(x)`, the natural logarithm.
    Log,
    /// `sqrt(x)`.
    Sqrt,
    /// `sin(x)`.
    Sin,
    /// `cos(x)`.
    Cos,
    /// `tanh(x)`.
    Tanh,
    /// `abs(x)`.
    Abs,
    /// `min(x, y)`.
    Min,
    /// `max(x, y)`.
    Max,
    /// `step(x)`: 1 for `x >= 0`, else 0 (also for NaN).
    Step,
    /// `round(x)`: the nearest integer, halves away from zero ([`f64::round`]).
    Round,
}

impl Function {
    /// Every function, in the order of the grammar.
    pub const ALL: [Function; 11] = [
        Function::Exp,
        Function::Log,
        Function::Sqrt,
        Function::Sin,
        Function::Cos,
        Function::Tanh,
        Function::Abs,
        Function::Min,
        Function::Max,
        Function::Step,
        Function::Round,
    ];

    /// The function of that name, if any.
    pub fn from_name(name: &str) -> Option<Function> {
        Function::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The name in the grammar.
    pub fn name(self) -> &'static str {
        match self {
            Function::Exp => "exp",
            Function::Log => "log",
            Function::Sqrt => "sqrt",
            Function::Sin => "sin",
            Function::Cos => "cos",
            Function::Tanh => "tanh",
            Function::Abs => "abs",
            Function::Min => "min",
            Function::Max => "max",
            Function::Step => "step",
            Function::Round => "round",
        }
    }

    /// Number of arguments.
    pub fn arity(self) -> usize {
        match self {
            Function::Min | Function::Max => 2,
            _ => 1,
        }
    }

    /// Value at `args`; missing arguments count as NaN (callers pass [`Function::arity`] values).
    pub fn apply(self, args: &[f64]) -> f64 {
        let x = args.first().copied().unwrap_or(f64::NAN);
        let y = args.get(1).copied().unwrap_or(f64::NAN);
        match self {
            Function::Exp => x.exp(),
            Function::Log => x.ln(),
            Function::Sqrt => x.sqrt(),
            Function::Sin => x.sin(),
            Function::Cos => x.cos(),
            Function::Tanh => x.tanh(),
            Function::Abs => x.abs(),
            Function::Min => x.min(y),
            Function::Max => x.max(y),
            Function::Step => {
                if x >= 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Function::Round => x.round(),
        }
    }
}

impl fmt::Display for Function {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A binary operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    /// `+`.
    Add,
    /// `-`.
    Sub,
    /// `*`.
    Mul,
    /// `/`.
    Div,
    /// `^`.
    Pow,
}

impl BinaryOp {
    /// The operator's character.
    pub fn symbol(self) -> char {
        match self {
            BinaryOp::Add => '+',
            BinaryOp::Sub => '-',
            BinaryOp::Mul => '*',
            BinaryOp::Div => '/',
            BinaryOp::Pow => '^',
        }
    }

    /// `a op b`; a power with an integer exponent uses repeated multiplication (`powi`).
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinaryOp::Add => a + b,
            BinaryOp::Sub => a - b,
            BinaryOp::Mul => a * b,
            BinaryOp::Div => a / b,
            BinaryOp::Pow => power(a, b),
        }
    }
}

/// `a^b`: `powi` when `b` is an integer in `i32` range, else `powf`.
pub fn power(a: f64, b: f64) -> f64 {
    match integer_exponent(b) {
        Some(n) => a.powi(n),
        None => a.powf(b),
    }
}

/// `b` as an `i32` when it is an integer in range.
pub fn integer_exponent(b: f64) -> Option<i32> {
    if b.fract() == 0.0 && b.abs() <= f64::from(i32::MAX) {
        Some(b as i32)
    } else {
        None
    }
}

/// A parsed expression. Columns are 1-based character positions in the source text.
#[derive(Debug, Clone, PartialEq)]
pub enum Ast {
    /// A number.
    Number(f64),
    /// A name.
    Name {
        /// The name.
        name: String,
        /// Where it starts.
        column: usize,
    },
    /// Unary minus; `column` is that of the `-`.
    Neg {
        /// What is negated.
        operand: Box<Ast>,
        /// Where the `-` is.
        column: usize,
    },
    /// `column` is that of the operator.
    Binary {
        /// The operator.
        op: BinaryOp,
        /// Left operand.
        lhs: Box<Ast>,
        /// Right operand.
        rhs: Box<Ast>,
        /// Where the operator is.
        column: usize,
    },
    /// `column` is that of the function name.
    Call {
        /// The function.
        function: Function,
        /// Its arguments, [`Function::arity`] of them.
        args: Vec<Ast>,
        /// Where the function name starts.
        column: usize,
    },
}

impl Ast {
    /// Value, with `lookup` giving the value of each name.
    pub fn eval(&self, lookup: &dyn Fn(&str) -> Option<f64>) -> Result<f64, ExprError> {
        Ok(match self {
            Ast::Number(v) => *v,
            Ast::Name { name, column } => lookup(name).ok_or_else(|| ExprError {
                kind: ExprErrorKind::UnknownName { name: name.clone() },
                column: *column,
            })?,
            Ast::Neg { operand, .. } => -operand.eval(lookup)?,
            Ast::Binary { op, lhs, rhs, .. } => op.apply(lhs.eval(lookup)?, rhs.eval(lookup)?),
            Ast::Call { function, args, .. } => {
                let mut values = [f64::NAN; 2];
                for (slot, arg) in values.iter_mut().zip(args) {
                    *slot = arg.eval(lookup)?;
                }
                function.apply(&values[..args.len().min(2)])
            }
        })
    }

    /// Every name used, with its column, in order of appearance (repeats included).
    pub fn names(&self) -> Vec<(&str, usize)> {
        let mut out = Vec::new();
        self.collect_names(&mut out);
        out
    }

    fn collect_names<'a>(&'a self, out: &mut Vec<(&'a str, usize)>) {
        match self {
            Ast::Number(_) => {}
            Ast::Name { name, column } => out.push((name, *column)),
            Ast::Neg { operand, .. } => operand.collect_names(out),
            Ast::Binary { lhs, rhs, .. } => {
                lhs.collect_names(out);
                rhs.collect_names(out);
            }
            Ast::Call { args, .. } => args.iter().for_each(|a| a.collect_names(out)),
        }
    }
}

/// What is wrong with an expression's text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExprErrorKind {
    /// Nothing but white space.
    #[error("empty expression")]
    Empty,
    /// A character that no token starts with.
    #[error("unexpected character '{character}'")]
    UnexpectedCharacter {
        /// The character.
        character: char,
    },
    /// A number that does not parse (`1.2.3`).
    #[error("malformed number \"{text}\"")]
    MalformedNumber {
        /// Its text.
        text: String,
    },
    /// A number beyond `f64` (`1e999`).
    #[error("number \"{text}\" is out of range")]
    NumberOutOfRange {
        /// Its text.
        text: String,
    },
    /// A token where another was expected.
    #[error("unexpected {found}, expected {expected}")]
    UnexpectedToken {
        /// The token found, described.
        found: String,
        /// What could stand there.
        expected: &'static str,
    },
    /// The text ends where more was expected.
    #[error("unexpected end of expression, expected {expected}")]
    UnexpectedEnd {
        /// What could stand there.
        expected: &'static str,
    },
    /// A `(` never closed (the column is the `(`).
    #[error("unbalanced parentheses: this '(' is never closed")]
    UnclosedParenthesis,
    /// A `)` never opened.
    #[error("unbalanced parentheses: this ')' has no matching '('")]
    UnmatchedParenthesis,
    /// More text after a complete expression (`2x`, `a b`).
    #[error("trailing input: {found} after a complete expression")]
    TrailingInput {
        /// The first extra token, described.
        found: String,
    },
    /// A call of a name that is not a function.
    #[error("unknown function \"{name}\" (functions: {})", function_names())]
    UnknownFunction {
        /// The name.
        name: String,
    },
    /// A function called with the wrong number of arguments.
    #[error("function {function} takes {expected} argument(s), got {found}")]
    WrongArgumentCount {
        /// The function.
        function: Function,
        /// Its arity.
        expected: usize,
        /// Arguments given.
        found: usize,
    },
    /// A function name without `(`.
    #[error("function {function} needs its arguments in parentheses")]
    FunctionWithoutArguments {
        /// The function.
        function: Function,
    },
    /// Nesting beyond [`MAX_DEPTH`].
    #[error("expression nested deeper than {limit} levels")]
    TooDeep {
        /// The limit.
        limit: usize,
    },
    /// A name the evaluator does not know ([`Ast::eval`], [`evaluate`]).
    #[error("unknown name \"{name}\"")]
    UnknownName {
        /// The name.
        name: String,
    },
}

/// An error in an expression, at a 1-based character column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{kind} at column {column}")]
pub struct ExprError {
    /// What is wrong.
    pub kind: ExprErrorKind,
    /// 1-based column, in characters.
    pub column: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Number(f64),
    Ident(String),
    Op(char),
    LParen,
    RParen,
    Comma,
    End,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Number(v) => format!("number {v}"),
            Tok::Ident(name) => format!("name \"{name}\""),
            Tok::Op(c) => format!("'{c}'"),
            Tok::LParen => "'('".to_string(),
            Tok::RParen => "')'".to_string(),
            Tok::Comma => "','".to_string(),
            Tok::End => "end of expression".to_string(),
        }
    }
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    column: usize,
}

fn lex(text: &str) -> Result<Vec<Token>, ExprError> {
    let chars: Vec<char> = text.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    let err = |kind, i: usize| ExprError {
        kind,
        column: i + 1,
    };
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        let tok = if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit))
        {
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
            if chars.get(i) == Some(&'.') {
                i += 1;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if matches!(chars.get(i), Some('e' | 'E')) {
                let digits_at = if matches!(chars.get(i + 1), Some('+' | '-')) {
                    i + 2
                } else {
                    i + 1
                };
                if chars.get(digits_at).is_some_and(char::is_ascii_digit) {
                    i = digits_at;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            if matches!(chars.get(i), Some('.')) {
                // "1.2.3": swallow the rest of the run for the message.
                while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '.') {
                    i += 1;
                }
                let text: String = chars[start..i].iter().collect();
                return Err(err(ExprErrorKind::MalformedNumber { text }, start));
            }
            let text: String = chars[start..i].iter().collect();
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Tok::Number(v),
                Ok(_) => return Err(err(ExprErrorKind::NumberOutOfRange { text }, start)),
                Err(_) => return Err(err(ExprErrorKind::MalformedNumber { text }, start)),
            }
        } else if c.is_ascii_alphabetic() || c == '_' {
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            Tok::Ident(chars[start..i].iter().collect())
        } else {
            i += 1;
            match c {
                '+' | '-' | '*' | '/' | '^' => Tok::Op(c),
                '(' => Tok::LParen,
                ')' => Tok::RParen,
                ',' => Tok::Comma,
                _ => {
                    return Err(err(
                        ExprErrorKind::UnexpectedCharacter { character: c },
                        start,
                    ));
                }
            }
        };
        tokens.push(Token {
            tok,
            column: start + 1,
        });
    }
    tokens.push(Token {
        tok: Tok::End,
        column: chars.len() + 1,
    });
    Ok(tokens)
}

/// A subtree with its depth.
struct Parsed {
    ast: Ast,
    depth: usize,
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    recursion: usize,
    /// Parentheses opened and not yet closed.
    open_parens: usize,
}

const OPERAND: &str = "a number, a name or '('";

impl Parser {
    fn peek(&self) -> &Token {
        // `lex` always ends the list with `End`, and `advance` never moves past it.
        &self.tokens[self.pos.min(self.tokens.len() - 1)]
    }

    fn advance(&mut self) -> Token {
        let t = self.peek().clone();
        if self.pos + 1 < self.tokens.len() {
            self.pos += 1;
        }
        t
    }

    fn node(ast: Ast, depth: usize, column: usize) -> Result<Parsed, ExprError> {
        if depth > MAX_DEPTH {
            return Err(ExprError {
                kind: ExprErrorKind::TooDeep { limit: MAX_DEPTH },
                column,
            });
        }
        Ok(Parsed { ast, depth })
    }

    fn binary(op: BinaryOp, lhs: Parsed, rhs: Parsed, column: usize) -> Result<Parsed, ExprError> {
        let depth = 1 + lhs.depth.max(rhs.depth);
        Self::node(
            Ast::Binary {
                op,
                lhs: Box::new(lhs.ast),
                rhs: Box::new(rhs.ast),
                column,
            },
            depth,
            column,
        )
    }

    fn sum(&mut self) -> Result<Parsed, ExprError> {
        let mut lhs = self.product()?;
        loop {
            let op = match self.peek().tok {
                Tok::Op('+') => BinaryOp::Add,
                Tok::Op('-') => BinaryOp::Sub,
                _ => return Ok(lhs),
            };
            let column = self.advance().column;
            let rhs = self.product()?;
            lhs = Self::binary(op, lhs, rhs, column)?;
        }
    }

    fn product(&mut self) -> Result<Parsed, ExprError> {
        let mut lhs = self.unary()?;
        loop {
            let op = match self.peek().tok {
                Tok::Op('*') => BinaryOp::Mul,
                Tok::Op('/') => BinaryOp::Div,
                _ => return Ok(lhs),
            };
            let column = self.advance().column;
            let rhs = self.unary()?;
            lhs = Self::binary(op, lhs, rhs, column)?;
        }
    }

    fn unary(&mut self) -> Result<Parsed, ExprError> {
        self.recursion += 1;
        if self.recursion > MAX_DEPTH {
            return Err(ExprError {
                kind: ExprErrorKind::TooDeep { limit: MAX_DEPTH },
                column: self.peek().column,
            });
        }
        let result = if self.peek().tok == Tok::Op('-') {
            let column = self.advance().column;
            self.unary().and_then(|operand| {
                Self::node(
                    Ast::Neg {
                        operand: Box::new(operand.ast),
                        column,
                    },
                    operand.depth + 1,
                    column,
                )
            })
        } else {
            self.power()
        };
        self.recursion -= 1;
        result
    }

    fn power(&mut self) -> Result<Parsed, ExprError> {
        let base = self.primary()?;
        if self.peek().tok != Tok::Op('^') {
            return Ok(base);
        }
        let column = self.advance().column;
        let exponent = self.unary()?;
        Self::binary(BinaryOp::Pow, base, exponent, column)
    }

    /// Expects the `)` closing the `(` at `open`.
    fn close(&mut self, open: usize, expected: &'static str) -> Result<(), ExprError> {
        let t = self.advance();
        match t.tok {
            Tok::RParen => {
                self.open_parens = self.open_parens.saturating_sub(1);
                Ok(())
            }
            Tok::End => Err(ExprError {
                kind: ExprErrorKind::UnclosedParenthesis,
                column: open,
            }),
            other => Err(ExprError {
                kind: ExprErrorKind::UnexpectedToken {
                    found: other.describe(),
                    expected,
                },
                column: t.column,
            }),
        }
    }

    fn primary(&mut self) -> Result<Parsed, ExprError> {
        let t = self.advance();
        match t.tok {
            Tok::Number(v) => Ok(Parsed {
                ast: Ast::Number(v),
                depth: 1,
            }),
            Tok::Ident(name) => {
                let function = Function::from_name(&name);
                if self.peek().tok == Tok::LParen {
                    let Some(function) = function else {
                        return Err(ExprError {
                            kind: ExprErrorKind::UnknownFunction { name },
                            column: t.column,
                        });
                    };
                    let open = self.advance().column;
                    let mut args = Vec::new();
                    let mut depth = 0;
                    if self.peek().tok == Tok::RParen {
                        self.advance();
                    } else {
                        self.open_parens += 1;
                        loop {
                            let arg = self.sum()?;
                            depth = depth.max(arg.depth);
                            args.push(arg.ast);
                            if self.peek().tok == Tok::Comma {
                                self.advance();
                                continue;
                            }
                            self.close(open, "',' or ')'")?;
                            break;
                        }
                    }
                    if args.len() != function.arity() {
                        return Err(ExprError {
                            kind: ExprErrorKind::WrongArgumentCount {
                                function,
                                expected: function.arity(),
                                found: args.len(),
                            },
                            column: t.column,
                        });
                    }
                    Self::node(
                        Ast::Call {
                            function,
                            args,
                            column: t.column,
                        },
                        depth + 1,
                        t.column,
                    )
                } else if let Some(function) = function {
                    Err(ExprError {
                        kind: ExprErrorKind::FunctionWithoutArguments { function },
                        column: t.column,
                    })
                } else {
                    Ok(Parsed {
                        ast: Ast::Name {
                            name,
                            column: t.column,
                        },
                        depth: 1,
                    })
                }
            }
            Tok::LParen => {
                self.open_parens += 1;
                let inner = self.sum()?;
                self.close(t.column, "')'")?;
                Ok(inner)
            }
            Tok::End => Err(ExprError {
                kind: ExprErrorKind::UnexpectedEnd { expected: OPERAND },
                column: t.column,
            }),
            Tok::RParen if self.open_parens == 0 => Err(ExprError {
                kind: ExprErrorKind::UnmatchedParenthesis,
                column: t.column,
            }),
            other => Err(ExprError {
                kind: ExprErrorKind::UnexpectedToken {
                    found: other.describe(),
                    expected: OPERAND,
                },
                column: t.column,
            }),
        }
    }
}

/// Parses an expression (see the module documentation for the grammar).
///
/// ```
/// use gpcsim_model::expr::parse;
/// let ast = parse("-2^2 + 2^3^2").unwrap();
/// assert_eq!(ast.eval(&|_| None).unwrap(), 508.0);
/// ```
pub fn parse(text: &str) -> Result<Ast, ExprError> {
    let tokens = lex(text)?;
    if tokens.len() == 1 {
        return Err(ExprError {
            kind: ExprErrorKind::Empty,
            column: 1,
        });
    }
    let mut parser = Parser {
        tokens,
        pos: 0,
        recursion: 0,
        open_parens: 0,
    };
    let parsed = parser.sum()?;
    let t = parser.peek().clone();
    match t.tok {
        Tok::End => Ok(parsed.ast),
        Tok::RParen => Err(ExprError {
            kind: ExprErrorKind::UnmatchedParenthesis,
            column: t.column,
        }),
        other => Err(ExprError {
            kind: ExprErrorKind::TrailingInput {
                found: other.describe(),
            },
            column: t.column,
        }),
    }
}

/// Parses and evaluates `text` with the given variables.
///
/// ```
/// use gpcsim_model::expr::evaluate;
/// assert_eq!(evaluate("max(x, 2) * step(0)", &[("x", 1.0)]).unwrap(), 2.0);
/// ```
pub fn evaluate(text: &str, variables: &[(&str, f64)]) -> Result<f64, ExprError> {
    parse(text)?.eval(&|name| variables.iter().find(|(n, _)| *n == name).map(|&(_, v)| v))
}

/// Whether `name` is a valid name (`[A-Za-z_][A-Za-z0-9_]*`).
pub fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
