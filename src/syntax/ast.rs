//! The untyped syntax tree (`syntax` output, `check` input): one node per construct as
//! written, every node with its [`Span`].
//!
//! Names and units are stored as spans into the source text, not as owned strings: the tree
//! is built for files of tens of megabytes, and `check` reads the text once through
//! [`crate::span::Source`]. Sums, products, `&&` and `||` are n-ary so that long chains
//! do not become deep trees.

use crate::span::Span;

/// A parsed file: its declarations in source order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct File {
    /// The declarations.
    pub decls: Vec<Decl>,
}

/// One declaration, `...;`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    /// What is declared.
    pub kind: DeclKind,
    /// From the keyword to the `;`.
    pub span: Span,
}

/// The declarations of the language.
#[derive(Clone, Debug, PartialEq)]
pub enum DeclKind {
    /// `period 60 s;`
    Period(Expr),
    /// `input u : kW in [0, 26.5];`
    Signal {
        /// `input`, `output`, `state` or `disturbance`.
        role: Role,
        /// The signal's name.
        name: Ident,
        /// `: kW`.
        unit: Option<UnitName>,
        /// `in [lo, hi]`.
        range: Option<(Expr, Expr)>,
    },
    /// `param t_start = 420 s;` (`overridable: true`) or `const c = 3;`.
    Value {
        /// `param` (true) or `const` (false).
        overridable: bool,
        /// The name.
        name: Ident,
        /// `: s` annotation.
        unit: Option<UnitName>,
        /// The value.
        value: Expr,
    },
    /// `let on = u >= 21.2 kW;`
    Let {
        /// The name.
        name: Ident,
        /// The body (a formula or a real expression).
        body: Expr,
    },
    /// `spec phi1 = always[0 s, end] (y >= 40 degC);`
    Spec {
        /// The name.
        name: Ident,
        /// The formula.
        body: Expr,
    },
    /// `unit rpm = 0.10471975512 rad/s;`: a unit of the spec's own, a constant quantity of
    /// known units. Units have their own namespace: `rpm` may also name a signal.
    Unit {
        /// The new unit's symbol.
        name: UnitName,
        /// One of it, in known units.
        value: Expr,
    },
}

/// A name as written (the text is `source[span]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ident {
    /// Where the name is.
    pub span: Span,
}

/// A unit symbol as written (`kW`, `°C`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UnitName {
    /// Where the symbol is.
    pub span: Span,
}

/// An expression or formula node.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// The construct.
    pub kind: ExprKind,
    /// The whole node.
    pub span: Span,
}

/// Arithmetic operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArithOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
}

/// Unary temporal operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Temporal1 {
    /// `always`
    Always,
    /// `eventually`
    Eventually,
    /// `historically`
    Historically,
    /// `once`
    Once,
}

/// Binary temporal operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Temporal2 {
    /// `until`
    Until,
    /// `release`
    Release,
    /// `since`
    Since,
}

impl Temporal1 {
    /// The keyword as the grammar spells it (the formatter and the language server print it).
    pub fn keyword(self) -> &'static str {
        match self {
            Temporal1::Always => "always",
            Temporal1::Eventually => "eventually",
            Temporal1::Historically => "historically",
            Temporal1::Once => "once",
        }
    }
}

impl Temporal2 {
    /// The keyword as the grammar spells it.
    pub fn keyword(self) -> &'static str {
        match self {
            Temporal2::Until => "until",
            Temporal2::Release => "release",
            Temporal2::Since => "since",
        }
    }
}

/// The constructs.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// `40 degC`, `0.5`.
    Number {
        /// The value (finite: the builder rejects overflow).
        value: f64,
        /// The digits as written (for the formatter).
        digits: Span,
        /// The unit, if written.
        unit: Option<UnitName>,
    },
    /// `true` / `false`.
    Bool(bool),
    /// A name: a signal, param, const or let.
    Name(Ident),
    /// `( e )`, kept so that the formatter prints what was written.
    Paren(Box<Expr>),
    /// `-e`.
    Neg(Box<Expr>),
    /// `a op b op c ...` for operators of one precedence level (`+ -` or `* /`).
    Arith {
        /// The first operand.
        first: Box<Expr>,
        /// The following operators and operands.
        rest: Vec<(ArithOp, Expr)>,
    },
    /// `lhs op rhs`.
    Compare {
        /// Left side.
        lhs: Box<Expr>,
        /// The comparison.
        op: CmpOp,
        /// The operator as written (`<=`), for a quick fix that changes it.
        op_at: Span,
        /// Right side.
        rhs: Box<Expr>,
    },
    /// `!e`.
    Not(Box<Expr>),
    /// `a && b && ...` (at least two).
    And(Vec<Expr>),
    /// `a || b || ...` (at least two).
    Or(Vec<Expr>),
    /// `a -> b`.
    Implies(Box<Expr>, Box<Expr>),
    /// `a <-> b`.
    Iff(Box<Expr>, Box<Expr>),
    /// `always[a, b] e` and the other unary temporal operators.
    Temporal1 {
        /// Which operator.
        op: Temporal1,
        /// Its interval.
        interval: Box<Interval>,
        /// Its operand.
        body: Box<Expr>,
    },
    /// `a until[a, b] b` and the other binary temporal operators.
    Temporal2 {
        /// Which operator.
        op: Temporal2,
        /// Its interval.
        interval: Box<Interval>,
        /// Left operand.
        lhs: Box<Expr>,
        /// Right operand.
        rhs: Box<Expr>,
    },
}

/// `[lo, hi]` of a temporal operator.
#[derive(Clone, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: BoundExpr,
    /// Upper bound.
    pub hi: BoundExpr,
    /// From `[` to `]`.
    pub span: Span,
}

/// A bound of an [`Interval`].
#[derive(Clone, Debug, PartialEq)]
pub enum BoundExpr {
    /// `end`.
    End(Span),
    /// A time expression.
    Expr(Expr),
}

impl BoundExpr {
    /// Where the bound is.
    pub fn span(&self) -> Span {
        match self {
            BoundExpr::End(span) => *span,
            BoundExpr::Expr(e) => e.span,
        }
    }
}

impl Decl {
    /// The declared name, if the declaration has one.
    pub fn name(&self) -> Option<Ident> {
        match &self.kind {
            DeclKind::Period(_) | DeclKind::Unit { .. } => None,
            DeclKind::Signal { name, .. }
            | DeclKind::Value { name, .. }
            | DeclKind::Let { name, .. }
            | DeclKind::Spec { name, .. } => Some(*name),
        }
    }
}

/// The role a signal plays for a controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// A decision variable of the controller (`input u : kW`).
    Input,
    /// A measured output of the plant (`output y : degC`).
    Output,
    /// An internal state of the plant (`state x3 : degC`).
    State,
    /// An exogenous signal with a known forecast (`disturbance w : degC`).
    Disturbance,
}

/// A comparison operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmpOp {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
}
