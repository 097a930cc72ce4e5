//! The checked specification (HIR): the output of `check`, the input of the monitor and of
//! the MILP lowering.
//!
//! Everything here is resolved and concrete: names are ids into arenas, `param`s and `const`s
//! are substituted (after command-line overrides), `let`s are inlined, units are converted, and
//! time intervals are counted in samples of the spec's period. The only symbolic quantity left
//! is `end`, the last sample of a run, which is known only to whoever runs the spec.
//!
//! Negation, implication and equivalence are kept as written: the monitor evaluates them
//! directly, and the MILP lowering pushes negation to the predicates itself.

use crate::span::Span;
/// The comparison and the signal roles are the language's own words, defined where they are
/// parsed (`syntax::ast`) and kept by the HIR as they are.
pub use crate::syntax::ast::{CmpOp, Role};

pub mod bands;

/// Index of a signal in [`Spec::signals`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SignalId(pub u32);

/// Index of a formula node in [`Spec::formulas`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FormulaId(pub u32);

impl SignalId {
    /// The id as an index into [`Spec::signals`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl FormulaId {
    /// The id as an index into [`Spec::formulas`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A checked specification file.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// Sampling period `h` in seconds (`period 60 s;`).
    pub period_s: f64,
    /// Declared signals, indexed by [`SignalId`].
    pub signals: Vec<Signal>,
    /// Parameters with the value used for this check (declared default or override).
    pub params: Vec<Param>,
    /// Formula arena, indexed by [`FormulaId`]. Children always precede their parents.
    pub formulas: Vec<FormulaNode>,
    /// The `spec NAME = formula;` declarations, in source order.
    pub requirements: Vec<Requirement>,
}

/// A declared signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    /// Name as written.
    pub name: String,
    /// Role for the controller.
    pub role: Role,
    /// Canonical unit symbol (`"kW"`, `"degC"`, `"s"`), or `None` when dimensionless/unstated.
    /// Every value of this signal in a trace, and every coefficient of it in an [`Affine`], is
    /// in this unit.
    pub unit: Option<String>,
    /// Declared range `in [lo, hi]`, in the signal's unit.
    pub range: Option<Range>,
    /// The declaration.
    pub span: Span,
}

/// A closed range `[lo, hi]` with `lo <= hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// A parameter and the value it has in this check.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Name as written.
    pub name: String,
    /// Value in `unit`.
    pub value: f64,
    /// Canonical unit symbol of the value, if any.
    pub unit: Option<String>,
    /// Whether the value came from an override rather than the declaration.
    pub overridden: bool,
    /// The declaration.
    pub span: Span,
}

/// A named requirement, `spec phi1 = ...;`.
#[derive(Clone, Debug, PartialEq)]
pub struct Requirement {
    /// Name as written.
    pub name: String,
    /// Root formula, evaluated at sample 0.
    pub formula: FormulaId,
    /// The whole declaration.
    pub span: Span,
}

/// A formula node with the source it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct FormulaNode {
    /// The operator and its operands.
    pub kind: Formula,
    /// Source of the node; for an inlined `let`, the span of the `let` body.
    pub span: Span,
}

/// A formula of the checked spec.
#[derive(Clone, Debug, PartialEq)]
pub enum Formula {
    /// `true`.
    True,
    /// `false`.
    False,
    /// A linear predicate.
    Predicate(Predicate),
    /// `!phi`.
    Not(FormulaId),
    /// `phi && psi && ...` (n-ary, at least two operands).
    And(Vec<FormulaId>),
    /// `phi || psi || ...` (n-ary, at least two operands).
    Or(Vec<FormulaId>),
    /// `phi -> psi`.
    Implies(FormulaId, FormulaId),
    /// `phi <-> psi`.
    Iff(FormulaId, FormulaId),
    /// `always[a, b] phi`.
    Always(Interval, FormulaId),
    /// `eventually[a, b] phi`.
    Eventually(Interval, FormulaId),
    /// `phi until[a, b] psi`.
    Until(Interval, FormulaId, FormulaId),
    /// `phi release[a, b] psi`.
    Release(Interval, FormulaId, FormulaId),
    /// `historically[a, b] phi` (past).
    Historically(Interval, FormulaId),
    /// `once[a, b] phi` (past).
    Once(Interval, FormulaId),
    /// `phi since[a, b] psi` (past).
    Since(Interval, FormulaId, FormulaId),
}

/// A time interval in samples, relative to the sample where the operator is evaluated.
/// For future operators at sample `i` it covers `i + lo ..= i + hi`; for past operators
/// `i - hi ..= i - lo`. Windows are truncated at the ends of the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Interval {
    /// First offset, in samples.
    pub lo: u32,
    /// Last offset.
    pub hi: Bound,
}

/// Upper end of an [`Interval`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// A finite offset in samples (`>= lo`).
    Samples(u32),
    /// `end`: up to the last sample of the run (for past operators: back to sample 0).
    End,
}

/// `expr op 0`, where `expr` is `lhs - rhs` of the comparison as written, in the unit of the
/// comparison (the unit of its left side after conversion). Robustness is `expr` for `>=`/`>`,
/// `-expr` for `<=`/`<` and `-|expr|` for `==`.
#[derive(Clone, Debug, PartialEq)]
pub struct Predicate {
    /// `lhs - rhs`.
    pub expr: Affine,
    /// The comparison.
    pub op: CmpOp,
}

/// An affine expression `sum(coef * signal) + constant` over signals at one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Affine {
    /// Terms sorted by signal id, one per signal, no zero coefficients.
    pub terms: Vec<(SignalId, f64)>,
    /// Constant term.
    pub constant: f64,
}

impl Spec {
    /// The node behind an id.
    ///
    /// # Panics
    /// Never for ids taken from this spec; an id from another spec is a programming error.
    pub fn formula(&self, id: FormulaId) -> &FormulaNode {
        #[expect(
            clippy::indexing_slicing,
            reason = "ids are only created by `check` for this arena"
        )]
        &self.formulas[id.index()]
    }

    /// The signal behind an id.
    pub fn signal(&self, id: SignalId) -> &Signal {
        #[expect(
            clippy::indexing_slicing,
            reason = "ids are only created by `check` for this arena"
        )]
        &self.signals[id.index()]
    }

    /// The declared signals with their ids, in declaration order: a consumer walks the
    /// signals through this instead of minting a [`SignalId`] from a position.
    pub fn signal_ids(&self) -> impl Iterator<Item = (SignalId, &Signal)> + '_ {
        // INVARIANT: `check` gives every signal an id below `u32::MAX`, so the zip stops at
        // the end of `signals`, never at the end of the range.
        (0..=u32::MAX).map(SignalId).zip(&self.signals)
    }

    /// The signal with this name, if declared.
    pub fn signal_by_name(&self, name: &str) -> Option<SignalId> {
        self.signal_ids()
            .find(|(_, s)| s.name == name)
            .map(|(id, _)| id)
    }

    /// The requirement with this name, if declared.
    pub fn requirement(&self, name: &str) -> Option<&Requirement> {
        self.requirements.iter().find(|r| r.name == name)
    }
}
