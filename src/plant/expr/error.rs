//! The errors of expression plants (`form = "expr"`): reading the expressions (syntax,
//! names, units, output maps) and evaluating them outside their domain. Each is a
//! [`PlantError`](crate::plant::PlantError) (`PlantError::Expr`) with a code of the plant
//! pass and a label in the plant file.

use miette::{Diagnostic, NamedSource, SourceSpan};
use thiserror::Error;

/// Everything that can go wrong with the expressions of an expression plant.
#[derive(Debug, Error, Diagnostic)]
pub enum ExprError {
    /// `der = "(q1 - a1 * sqrt(2*g*h1) / A1"` (a parenthesis not closed).
    #[error("invalid expression: {message}, found {found}")]
    #[diagnostic(
        code(stlc::plant::expr_syntax),
        help(
            "an expression has numbers, names, `+ - * / ^`, parentheses and the calls `sqrt exp log sin cos tanh abs min max pow` (docs/plant.md)"
        )
    )]
    Syntax {
        /// What the parser expected.
        message: String,
        /// What it found (a character or the end of the expression).
        found: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// Where.
        #[label("here")]
        at: SourceSpan,
    },

    /// An expression nested more than [`crate::plant::MAX_NESTING`] levels deep.
    #[error("the expression is nested more than {max} levels deep")]
    #[diagnostic(
        code(stlc::plant::expr_too_deep),
        help("split it with named constants, or write it with fewer parentheses")
    )]
    TooDeep {
        /// The limit.
        max: usize,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The level past the limit.
        #[label("too deep here")]
        at: SourceSpan,
    },

    /// `sqr(h1)`.
    #[error("unknown function `{name}`")]
    #[diagnostic(code(stlc::plant::unknown_function))]
    UnknownFunction {
        /// The name called.
        name: String,
        /// "did you mean" or the list of functions.
        #[help]
        help: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The name.
        #[label("not a function")]
        at: SourceSpan,
    },

    /// `max(h1)`.
    #[error("`{function}` takes {expected} argument(s), {got} given")]
    #[diagnostic(code(stlc::plant::arity))]
    Arity {
        /// The function.
        function: &'static str,
        /// The arguments it takes.
        expected: usize,
        /// The arguments given.
        got: usize,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The call.
        #[label("this call")]
        at: SourceSpan,
    },

    /// `der = "-k * h3"` where neither `h3` nor `k` is declared.
    #[error("unknown name `{name}` in {context}")]
    #[diagnostic(code(stlc::plant::unknown_name))]
    UnknownName {
        /// The name.
        name: String,
        /// Where it is used (`the equation of `h1``, `output `y``).
        context: String,
        /// "did you mean" or the names an expression can use.
        #[help]
        help: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The name.
        #[label("not declared")]
        at: SourceSpan,
    },

    /// `unit = "furlong/s"` on a signal or a constant of an expression plant, or a unit
    /// that is not a product of powers (`cm^`).
    #[error("unknown unit `{unit}`{}", if written == unit { String::new() } else { format!(" in `{written}`") })]
    #[diagnostic(code(stlc::plant::unknown_unit))]
    UnknownUnit {
        /// The unknown symbol, or the whole text when it is malformed.
        unit: String,
        /// The unit as written.
        written: String,
        /// "did you mean" or how units are written.
        #[help]
        help: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The unit.
        #[label("not a known unit")]
        at: SourceSpan,
    },

    /// `[constants]` with `k = nan` or `"a b" = 1`.
    #[error("constant `{name}` {reason}")]
    #[diagnostic(code(stlc::plant::bad_constant))]
    BadConstant {
        /// The constant.
        name: String,
        /// What is wrong.
        reason: &'static str,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The constant's value.
        #[label("here")]
        at: SourceSpan,
    },

    /// `h1 + q1` with `h1` in `cm` and `q1` in `cm^3/s`; also `cm + m` (the same dimension
    /// at different scales: expressions are evaluated in the declared units, unconverted).
    #[error("the operands of `{op}` have different units: {left} and {right}")]
    #[diagnostic(
        code(stlc::plant::unit_mismatch),
        help(
            "`+`, `-`, `min` and `max` need operands in the same unit; multiply by a constant with a unit to convert"
        )
    )]
    UnitMismatch {
        /// `+`, `-`, `min` or `max`.
        op: &'static str,
        /// The left operand's unit, in base units.
        left: String,
        /// The right operand's unit.
        right: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The left operand.
        #[label("{left}")]
        left_at: SourceSpan,
        /// The right operand.
        #[label("{right}")]
        right_at: SourceSpan,
    },

    /// `exp(h1)` with `h1` in `cm`.
    #[error("the argument of `{function}` must be a pure number, found {found}")]
    #[diagnostic(
        code(stlc::plant::not_dimensionless),
        help(
            "`exp`, `log`, `sin`, `cos`, `tanh` and exponents take pure numbers: divide by a constant in the same unit"
        )
    )]
    NotDimensionless {
        /// The function (`^` for an exponent).
        function: &'static str,
        /// The argument's unit.
        found: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The argument.
        #[label("not a pure number")]
        at: SourceSpan,
    },

    /// `sqrt(h1)` with `h1` in `cm`: the result would be in `cm^(1/2)`.
    #[error("`{function}` of {found} has no unit with integer powers")]
    #[diagnostic(
        code(stlc::plant::fractional_unit),
        help(
            "units have integer powers; write the physics so that the root is of a square (`sqrt(2*g*h)` is in cm/s)"
        )
    )]
    FractionalUnit {
        /// `sqrt` or `^`.
        function: &'static str,
        /// The operand's unit.
        found: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The operand.
        #[label("here")]
        at: SourceSpan,
    },

    /// `h1 ^ q1`: a quantity with a unit to a power that is not a constant.
    #[error("a quantity in {found} is raised to a power that is not a constant")]
    #[diagnostic(
        code(stlc::plant::variable_exponent),
        help("the unit of the result would change with the exponent; use a constant exponent")
    )]
    VariableExponent {
        /// The base's unit.
        found: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The exponent.
        #[label("not a constant")]
        at: SourceSpan,
    },

    /// `der = "q1 / A1"` with `q1` in `cm^3/s` and `A1` in `cm` (the result in `cm^2/s`
    /// where `h1` in `cm` needs `cm/s`), or an output in the wrong unit.
    #[error("{what} is in {found}, expected {expected}")]
    #[diagnostic(
        code(stlc::plant::equation_unit),
        help(
            "`der` is the state's time derivative, in its unit per second; an output is in its declared unit"
        )
    )]
    EquationUnit {
        /// `der` of `h1`, output `y`.
        what: String,
        /// The unit found, in base units.
        found: String,
        /// The unit expected.
        expected: String,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The expression.
        #[label("this expression")]
        at: SourceSpan,
    },

    /// `expr = "sqrt(h1)"` for an output: outputs are linear maps of the states.
    #[error("the expression of output `{output}` {reason}")]
    #[diagnostic(
        code(stlc::plant::output_not_linear),
        help(
            "an output is a linear combination of the states (and inputs), like `h2` or `0.5 * (h1 + h2)`: the controller's predictors use it as a matrix row; model a nonlinear measurement as a state"
        )
    )]
    OutputNotLinear {
        /// The output.
        output: String,
        /// What is not linear.
        reason: &'static str,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The part that is not linear.
        #[label("here")]
        at: SourceSpan,
    },

    /// `sqrt(h1)` evaluated at `h1 < 0`, `log(0)`, a division by zero, an overflow.
    #[error("{reason} in the equation of `{state}`{}", at_time(*.t_s))]
    #[diagnostic(
        code(stlc::plant::domain),
        help(
            "the expression is outside its domain here; keep it inside, e.g. `sqrt(max(h, 0))` for a level that may reach 0, or declare input ranges that keep the states where the equations hold"
        )
    )]
    Domain {
        /// Why.
        reason: DomainFault,
        /// The state whose equation it is.
        state: String,
        /// The time (s): from the start of the run in [`crate::plant::Plant::simulate`]
        /// and [`crate::plant::Plant::simulate_signals`], from the start of the step in
        /// [`crate::plant::Plant::step_signals`]; `None` for a single evaluation
        /// ([`crate::plant::Plant::rhs_signals`], [`crate::plant::Plant::jacobian_signals`]).
        t_s: Option<f64>,
        /// The plant file.
        #[source_code]
        src: NamedSource<String>,
        /// The operation that failed.
        #[label("evaluated here")]
        at: SourceSpan,
    },
}

fn at_time(t_s: Option<f64>) -> String {
    t_s.map(|t| format!(" at t = {t} s")).unwrap_or_default()
}

/// Why an expression has no value (or no derivative) at a point.
#[derive(Clone, Debug, PartialEq)]
pub enum DomainFault {
    /// `sqrt` of a negative number.
    SqrtNegative {
        /// The argument.
        value: f64,
    },
    /// `log` of zero or a negative number.
    LogNonPositive {
        /// The argument.
        value: f64,
    },
    /// A division by zero (also zero to a negative power).
    DivisionByZero,
    /// A negative number to a power that is not an integer.
    NegativeBase {
        /// The base.
        value: f64,
    },
    /// A value that is not a finite number (an overflow, a state that became infinite).
    NonFinite {
        /// The operation (`exp`, `*`).
        operation: &'static str,
        /// Its value.
        value: f64,
    },
    /// A derivative that is not finite (`sqrt` at 0), needed by the implicit integrator.
    NonFiniteDerivative {
        /// The operation.
        operation: &'static str,
    },
    /// A state that is not finite where the expression reads it (the integration diverged).
    NonFiniteState {
        /// The state.
        name: String,
        /// Its value.
        value: f64,
    },
}

impl std::fmt::Display for DomainFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DomainFault::SqrtNegative { value } => {
                write!(f, "`sqrt` of a negative number ({value})")
            }
            DomainFault::LogNonPositive { value } => {
                write!(f, "`log` of a number that is not positive ({value})")
            }
            DomainFault::DivisionByZero => f.write_str("a division by zero"),
            DomainFault::NegativeBase { value } => {
                write!(
                    f,
                    "a negative number ({value}) to a power that is not an integer"
                )
            }
            DomainFault::NonFinite { operation, value } => {
                write!(f, "`{operation}` gives {value}, not a finite number")
            }
            DomainFault::NonFiniteDerivative { operation } => {
                write!(f, "the derivative of `{operation}` is not finite")
            }
            DomainFault::NonFiniteState { name, value } => {
                write!(f, "state `{name}` is not finite ({value})")
            }
        }
    }
}

impl ExprError {
    /// The same error with its time moved by `offset_s` (a step's time made a run's).
    pub(crate) fn delayed(self, offset_s: f64) -> Self {
        match self {
            ExprError::Domain {
                reason,
                state,
                t_s,
                src,
                at,
            } => ExprError::Domain {
                reason,
                state,
                t_s: t_s.map(|t| t + offset_s),
                src,
                at,
            },
            other => other,
        }
    }
}
