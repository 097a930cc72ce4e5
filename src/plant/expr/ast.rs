//! The parsed expression of one right-hand side: `grammar/expr.pest` → [`Expr`], a tree
//! whose every node keeps its byte span in the plant file. Sums and products are n-ary, so a
//! long sum is a wide node, not a deep one.

use crate::span::Span;

/// A function the expression language knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Func {
    /// `sqrt(x)`, defined for `x >= 0`.
    Sqrt,
    /// `exp(x)`.
    Exp,
    /// `log(x)`, the natural logarithm, defined for `x > 0`.
    Log,
    /// `sin(x)`, `x` in radians.
    Sin,
    /// `cos(x)`.
    Cos,
    /// `tanh(x)`.
    Tanh,
    /// `abs(x)`.
    Abs,
    /// `min(a, b)`.
    Min,
    /// `max(a, b)`.
    Max,
    /// `pow(a, b)`, the same as `a ^ b`.
    Pow,
}

impl Func {
    /// Every function, in the order the documentation lists them.
    pub(crate) const ALL: [Func; 10] = [
        Func::Sqrt,
        Func::Exp,
        Func::Log,
        Func::Sin,
        Func::Cos,
        Func::Tanh,
        Func::Abs,
        Func::Min,
        Func::Max,
        Func::Pow,
    ];

    /// The name it is called by.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Func::Sqrt => "sqrt",
            Func::Exp => "exp",
            Func::Log => "log",
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tanh => "tanh",
            Func::Abs => "abs",
            Func::Min => "min",
            Func::Max => "max",
            Func::Pow => "pow",
        }
    }

    /// The function called `name`, if any.
    pub(crate) fn from_name(name: &str) -> Option<Func> {
        Func::ALL.into_iter().find(|f| f.name() == name)
    }

    /// How many arguments it takes.
    pub(crate) fn arity(self) -> usize {
        match self {
            Func::Min | Func::Max | Func::Pow => 2,
            _ => 1,
        }
    }
}

/// `+` or `-` before a term of a sum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Sign {
    /// `+` (and the first term).
    Plus,
    /// `-`.
    Minus,
}

/// `*` or `/` before a factor of a product.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MulOp {
    /// `*` (and the first factor).
    Times,
    /// `/`.
    Divide,
}

/// One node with its span in the plant file.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Expr {
    /// What it is.
    pub(crate) kind: ExprKind,
    /// Where it is written (bytes of the plant file).
    pub(crate) span: Span,
}

/// The kinds of node.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum ExprKind {
    /// A literal number.
    Number(f64),
    /// A name: a state, an input, a disturbance or a constant (resolved later).
    Name(String),
    /// `-e`.
    Neg(Box<Expr>),
    /// `a + b - c`: the first term has [`Sign::Plus`]; the span of each operator is kept
    /// for unit errors.
    Sum(Vec<(Sign, Span, Expr)>),
    /// `a * b / c`: the first factor has [`MulOp::Times`].
    Product(Vec<(MulOp, Expr)>),
    /// `a ^ b`.
    Pow(Box<Expr>, Box<Expr>),
    /// `f(args)`, arity checked by the parser.
    Call(Func, Vec<Expr>),
}
