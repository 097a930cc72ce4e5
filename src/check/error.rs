//! The errors of the `check` pass (AST → HIR).

use miette::Diagnostic;
use thiserror::Error;

use crate::span::Span;

/// `spec s = always[0 s, end] (temp > 3);` with no `temp` declared.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("unknown name `{name}`")]
#[diagnostic(code(stlc::check::unknown_name))]
pub struct UnknownName {
    /// The name.
    pub name: String,
    /// Where it is used.
    #[label("not declared")]
    pub at: Span,
    /// "did you mean" or how to declare it.
    #[help]
    pub help: String,
}

/// `input u : kW; output u : degC;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("`{name}` is declared twice")]
#[diagnostic(
    code(stlc::check::duplicate_declaration),
    help("rename one of them; signals, params, consts, lets and specs share one namespace")
)]
pub struct DuplicateDeclaration {
    /// The name.
    pub name: String,
    /// The second declaration.
    #[label(primary, "declared again here")]
    pub at: Span,
    /// The first declaration.
    #[label("first declared here")]
    pub first: Span,
}

/// A file without `period 60 s;` (an empty file, for instance).
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("the spec has no `period` declaration")]
#[diagnostic(
    code(stlc::check::missing_period),
    help("declare the controller's sampling period first, e.g. `period 60 s;`")
)]
pub struct MissingPeriod {
    /// The start of the file.
    #[label("expected `period` in this file")]
    pub at: Span,
}

/// `period 60 s; period 30 s;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("`period` is declared twice")]
#[diagnostic(
    code(stlc::check::duplicate_period),
    help("keep one `period` declaration")
)]
pub struct DuplicatePeriod {
    /// The second one.
    #[label(primary, "declared again here")]
    pub at: Span,
    /// The first one.
    #[label("first declared here")]
    pub first: Span,
}

/// `period 0 s;` or `period 5 kW;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("the period must be a positive time, found {found}")]
#[diagnostic(
    code(stlc::check::invalid_period),
    help("write a positive time with a unit, e.g. `period 60 s;`")
)]
pub struct InvalidPeriod {
    /// What was found, e.g. "`0 s`" or "power".
    pub found: String,
    /// The period's value.
    #[label("not a positive time")]
    pub at: Span,
}

/// `spec s = u + 1;` (a real expression where a formula is needed)
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("expected a formula, found a real expression")]
#[diagnostic(code(stlc::check::expected_formula))]
pub struct ExpectedFormula {
    /// The expression.
    #[label("this is a number, not true or false")]
    pub at: Span,
    /// How to turn it into a formula.
    #[help]
    pub help: String,
}

/// `spec s = always[0 s, end] ((u > 1) + 2 > 0);` (a formula where a number is needed)
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("expected a real expression, found a formula")]
#[diagnostic(code(stlc::check::expected_real))]
pub struct ExpectedReal {
    /// The formula.
    #[label("this is true or false, not a number")]
    pub at: Span,
    /// How to fix it.
    #[help]
    pub help: String,
}

/// `input u : kw;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("unknown unit `{unit}`")]
#[diagnostic(code(stlc::check::unknown_unit))]
pub struct UnknownUnit {
    /// The symbol as written.
    pub unit: String,
    /// Where.
    #[label("not a known unit")]
    pub at: Span,
    /// "did you mean" and the list of units.
    #[help]
    pub help: String,
}

/// `unit h = 60 min;` (a known unit), `unit v = c m;` (a name in the value), `unit z = 0 m;`.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("{problem}")]
#[diagnostic(code(stlc::check::bad_unit_declaration))]
pub struct BadUnitDeclaration {
    /// What is wrong.
    pub problem: String,
    /// Where.
    #[label("here")]
    pub at: Span,
    /// How to write it.
    #[help]
    pub help: String,
}

/// `spec s = always[0 s, end] (u > 40 degC);` with `input u : kW;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("{context} {left} and {right}")]
#[diagnostic(code(stlc::check::unit_mismatch))]
pub struct UnitMismatch {
    /// "cannot compare", "cannot add" or "cannot use".
    pub context: String,
    /// Dimension of the left side.
    pub left: String,
    /// Dimension of the right side.
    pub right: String,
    /// Left operand.
    #[label("{left}")]
    pub left_at: Span,
    /// Right operand.
    #[label("{right}")]
    pub right_at: Span,
    /// How to fix it.
    #[help]
    pub help: String,
}

/// `spec s = always[0 s, end] (y >= 313 K);` with `output y : degC;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("cannot mix absolute temperatures in °C and K")]
#[diagnostic(
    code(stlc::check::temperature_scale),
    help(
        "write both sides on one scale: T[K] = T[°C] + 273.15 (stlc does not convert absolute temperatures)"
    )
)]
pub struct TemperatureScale {
    /// The side in one scale.
    #[label("{left}")]
    pub left_at: Span,
    /// Its scale.
    pub left: String,
    /// The side in the other scale.
    #[label("{right}")]
    pub right_at: Span,
    /// Its scale.
    pub right: String,
}

/// `spec s = always[0 s, end] (u * y > 3);`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("{what} of two signal expressions is not linear")]
#[diagnostic(
    code(stlc::check::nonlinear),
    help(
        "the MILP compiler needs predicates that are affine in the signals: multiply or divide signals only by constants"
    )
)]
pub struct Nonlinear {
    /// "product" or "quotient".
    pub what: String,
    /// Left operand.
    #[label("depends on a signal")]
    pub left_at: Span,
    /// Right operand.
    #[label("also depends on a signal")]
    pub right_at: Span,
}

/// `const c = 1 / 0;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("division by zero")]
#[diagnostic(
    code(stlc::check::division_by_zero),
    help("divide by a non-zero constant")
)]
pub struct DivisionByZero {
    /// The divisor.
    #[label("this is zero")]
    pub at: Span,
}

/// `const c = 1e300 * 1e300;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("the value of this expression is not a finite number")]
#[diagnostic(
    code(stlc::check::non_finite),
    help("use smaller numbers; values must stay finite 64-bit floats")
)]
pub struct NonFinite {
    /// The expression.
    #[label("overflows")]
    pub at: Span,
}

/// `param p = u;` or `always[0 s, u]` (a signal where a constant is needed)
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("{what} must be a constant, but it depends on signal `{signal}`")]
#[diagnostic(
    code(stlc::check::not_constant),
    help("use numbers, `param`s and `const`s here")
)]
pub struct NotConstant {
    /// "a param value", "an interval bound", ...
    pub what: String,
    /// A signal it depends on.
    pub signal: String,
    /// The expression.
    #[label("depends on a signal")]
    pub at: Span,
}

/// `always[0, 10] (y > 1)`: a bound without a time unit.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("interval bound `{text}` has no time unit")]
#[diagnostic(code(stlc::check::bound_without_unit))]
pub struct BoundWithoutUnit {
    /// The bound as written.
    pub text: String,
    /// The bound.
    #[label("seconds? samples?")]
    pub at: Span,
    /// The fix.
    #[help]
    pub help: String,
}

/// `always[-60 s, 60 s] (y > 1)`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("interval bound is negative ({value} s)")]
#[diagnostic(
    code(stlc::check::negative_bound),
    help(
        "bounds are offsets from the current sample and must be >= 0; use a past operator (`historically`, `once`, `since`) to look back"
    )
)]
pub struct NegativeBound {
    /// The value in seconds.
    pub value: f64,
    /// The bound.
    #[label("negative")]
    pub at: Span,
}

/// `always[120 s, 60 s] (y > 1)`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("interval `[{lo}, {hi}]` is empty: its lower bound is after its upper bound")]
#[diagnostic(
    code(stlc::check::reversed_interval),
    help("swap the bounds: `[a, b]` needs `a <= b`")
)]
pub struct ReversedInterval {
    /// Lower bound as written.
    pub lo: String,
    /// Upper bound as written.
    pub hi: String,
    /// The interval.
    #[label("empty interval")]
    pub at: Span,
}

/// `always[end, end] (y > 1)`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("`end` can only be the upper bound of an interval")]
#[diagnostic(
    code(stlc::check::end_lower_bound),
    help(
        "`end` is the last sample of the run; to constrain only the final samples, evaluate at the end with a past operator, e.g. `historically[0 s, 60 s]` inside `always[0 s, end]`"
    )
)]
pub struct EndAsLowerBound {
    /// The `end`.
    #[label("lower bound")]
    pub at: Span,
}

/// `always[0 s, 90 s] (y > 1)` with `period 60 s;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("interval bound `{text}` is not a multiple of the period `{period}`")]
#[diagnostic(code(stlc::check::not_multiple_of_period))]
pub struct NotMultipleOfPeriod {
    /// The bound as written.
    pub text: String,
    /// The period as written.
    pub period: String,
    /// The bound.
    #[label("{samples} samples")]
    pub at: Span,
    /// The bound divided by the period.
    pub samples: String,
    /// The nearest multiples.
    #[help]
    pub help: String,
}

/// `always[0 s, 1e12 h] (y > 1)` (more samples than fit 32 bits)
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("interval bound is {samples} samples, more than the {max} supported")]
#[diagnostic(
    code(stlc::check::interval_too_long),
    help("use a shorter interval or a longer period")
)]
pub struct IntervalTooLong {
    /// Bound in samples.
    pub samples: f64,
    /// The limit.
    pub max: u32,
    /// The bound.
    #[label("too many samples")]
    pub at: Span,
}

/// `output y : degC in [100, 0];`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("range of `{name}` is empty: {lo} > {hi}")]
#[diagnostic(
    code(stlc::check::empty_range),
    help("write the range as `in [lo, hi]` with `lo <= hi`")
)]
pub struct EmptyRange {
    /// The signal.
    pub name: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// The range.
    #[label("empty")]
    pub at: Span,
}

/// `let a = b; let b = a;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("`{name}` is defined in terms of itself")]
#[diagnostic(
    code(stlc::check::cyclic_definition),
    help("definitions cannot be recursive; break the cycle {cycle}")
)]
pub struct CyclicDefinition {
    /// The name.
    pub name: String,
    /// The cycle, e.g. "`a` -> `b` -> `a`".
    pub cycle: String,
    /// Where the cycle closes.
    #[label("refers back to `{name}`")]
    pub at: Span,
}

/// `spec a = true; spec b = a;`
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("`{name}` is a spec and cannot be referred to")]
#[diagnostic(
    code(stlc::check::spec_reference),
    help("declare the formula with `let {name}_f = ...;` and use it in both places")
)]
pub struct SpecReference {
    /// The spec's name.
    pub name: String,
    /// The reference.
    #[label("refers to a spec")]
    pub at: Span,
    /// The spec.
    #[label("declared here")]
    pub decl: Span,
}

/// `--param t_strat=10` (an override for a param that does not exist)
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("`--param {name}`: {problem}")]
#[diagnostic(code(stlc::check::unknown_param))]
pub struct UnknownParam {
    /// The overridden name.
    pub name: String,
    /// "no such param" or "`c` is a const, not a param".
    pub problem: String,
    /// The declaration, when the name is declared but not a param.
    #[label("declared here")]
    pub decl: Option<Span>,
    /// "did you mean" or the list of params.
    #[help]
    pub help: String,
}

/// `always[0 s, 5 kW] (y > 1)`: a bound that is not a time.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("interval bound must be a time, found {found}")]
#[diagnostic(
    code(stlc::check::bound_not_time),
    help("write the bound in `ms`, `s`, `min` or `h`")
)]
pub struct BoundNotTime {
    /// What it is.
    pub found: String,
    /// The bound.
    #[label("not a time")]
    pub at: Span,
}
