//! Expression plants (`form = "expr"`, docs/plant.md): plant-file text → a [`Plant`] whose
//! right-hand sides are expressions over the states, inputs, disturbances and named
//! constants, compiled to tapes ([`ExprField`]) that the integrator evaluates with a domain
//! check at every operation and differentiates by forward-mode automatic differentiation.
//!
//! Passes: `parse` (text → [`ast::Expr`] with file spans), `tape::compile` (names resolved
//! → [`tape::Program`]), `units` (the dimension check), `file` (the TOML schema and the
//! assembly of the plant).
//!
//! [`Plant`]: crate::plant::Plant

mod ast;
mod error;
mod file;
mod parse;
mod tape;
mod units;

use std::sync::Arc;

use miette::NamedSource;
use nalgebra::DMatrix;

pub use error::{DomainFault, ExprError};
pub use parse::MAX_NESTING;
pub use units::SCALE_TOLERANCE;

pub(crate) use file::build as from_file;

use super::error::PlantError;
use crate::span::Span;
use tape::{Fault, FaultKind, Op, Point, Program};
use units::Quantity;

/// Where an expression string sits in the plant file: at a known offset when the TOML
/// string holds the expression verbatim (no escapes), else only as the whole string.
pub(crate) struct Placement<'a> {
    origin: &'a str,
    file: &'a str,
    at: Location,
}

enum Location {
    /// The file offset of the expression's first byte.
    Exact(usize),
    /// The span of the whole TOML string (quotes included).
    Whole(Span),
}

impl<'a> Placement<'a> {
    /// The placement of `value`, the content of the TOML string at `string` (the bytes of
    /// the string as written, delimiters included) in `file`.
    pub(crate) fn new(
        origin: &'a str,
        file: &'a str,
        value: &str,
        string: std::ops::Range<usize>,
    ) -> Self {
        let whole = Span::new(string.start, string.end);
        let raw = file.get(string.clone()).unwrap_or_default();
        let exact = ["\"\"\"", "'''", "\"", "'"].iter().find_map(|delim| {
            let inner = raw.strip_prefix(delim)?.strip_suffix(delim)?;
            let lead = if delim.len() == 3 {
                // A newline right after a multi-line string's opening is not part of it.
                let body = inner
                    .strip_prefix("\r\n")
                    .or_else(|| inner.strip_prefix('\n'))
                    .unwrap_or(inner);
                inner.len() - body.len()
            } else {
                0
            };
            let body = inner.get(lead..)?;
            (body == value).then_some(string.start + delim.len() + lead)
        });
        Placement {
            origin,
            file,
            at: exact.map_or(Location::Whole(whole), Location::Exact),
        }
    }

    /// The file span of bytes `start..end` of the expression.
    pub(crate) fn span(&self, start: usize, end: usize) -> Span {
        match self.at {
            Location::Exact(base) => Span::new(base + start, base + end),
            Location::Whole(span) => span,
        }
    }

    /// The plant file, for a diagnostic.
    pub(crate) fn source(&self) -> NamedSource<String> {
        NamedSource::new(self.origin, self.file.to_owned())
    }
}

/// What a name in an expression stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Resolved {
    /// Variable `index` of `(x, u, w)`, in `unit`.
    Variable {
        /// Its index.
        index: usize,
        /// Its declared unit.
        unit: Quantity,
    },
    /// A named constant.
    Constant {
        /// Its value.
        value: f64,
        /// Its unit, or `None` for a plain number.
        unit: Option<Quantity>,
    },
}

/// An evaluation that left the domain: which equation (state index) and the fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct EvalFault {
    /// The state whose equation failed.
    pub(crate) equation: usize,
    /// Where and why.
    fault: Fault,
}

impl EvalFault {
    /// Whether the fault is a state that is not finite: at a trial point of the
    /// integrator, the consequence of an earlier fault's NaN rather than a cause.
    pub(crate) fn is_non_finite_state(&self) -> bool {
        self.fault.kind == FaultKind::NonFiniteVariable
    }
}

/// The vector field of an expression plant: one compiled program per state, and the file
/// the expressions came from (domain errors point into it).
#[derive(Clone, PartialEq)]
pub(crate) struct ExprField {
    equations: Vec<Program>,
    states: Vec<String>,
    origin: String,
    text: Arc<str>,
}

impl std::fmt::Debug for ExprField {
    // Without the file's text: a plant's Debug output stays readable.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExprField")
            .field("equations", &self.equations)
            .field("states", &self.states)
            .field("origin", &self.origin)
            .finish_non_exhaustive()
    }
}

impl ExprField {
    /// `out = f(x, u, w)`, or the first equation that leaves its domain.
    pub(crate) fn rhs(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalFault> {
        let at = Point { x, u, w };
        for (equation, (program, o)) in self.equations.iter().zip(out.iter_mut()).enumerate() {
            *o = program
                .eval(at)
                .map_err(|fault| EvalFault { equation, fault })?;
        }
        Ok(())
    }

    /// The Jacobian `df/d(x, u, w)`, `n x (n + m + p)`.
    pub(crate) fn jacobian_full(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
    ) -> Result<DMatrix<f64>, EvalFault> {
        let at = Point { x, u, w };
        let nv = at.len();
        let mut m = DMatrix::zeros(self.equations.len(), nv);
        let mut grad = vec![0.0; nv];
        for (equation, program) in self.equations.iter().enumerate() {
            program
                .eval_gradient(at, &mut grad)
                .map_err(|fault| EvalFault { equation, fault })?;
            for (j, g) in grad.iter().enumerate() {
                if let Some(entry) = m.get_mut((equation, j)) {
                    *entry = *g;
                }
            }
        }
        Ok(m)
    }

    /// The state Jacobian `df/dx` in row-major order (`n * n` entries) into `out`.
    pub(crate) fn jacobian_x_row_major(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalFault> {
        let n = x.len();
        let at = Point { x, u, w };
        let mut grad = vec![0.0; at.len()];
        for (equation, (program, row)) in self
            .equations
            .iter()
            .zip(out.chunks_mut(n.max(1)))
            .enumerate()
        {
            program
                .eval_gradient(at, &mut grad)
                .map_err(|fault| EvalFault { equation, fault })?;
            row.copy_from_slice(grad.get(..n).unwrap_or_default());
        }
        Ok(())
    }

    /// Gershgorin bound on the spectral radius of `df/dx` (1/s).
    pub(crate) fn spectral_bound(&self, x: &[f64], u: &[f64], w: &[f64]) -> Result<f64, EvalFault> {
        let n = x.len();
        let mut jac = vec![0.0; n * n];
        self.jacobian_x_row_major(x, u, w, &mut jac)?;
        Ok(jac
            .chunks(n.max(1))
            .map(|row| row.iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max))
    }

    /// The typed error of a fault; `t_s` is the time of the evaluation when the caller
    /// knows it.
    pub(crate) fn error(&self, fault: EvalFault, t_s: Option<f64>) -> PlantError {
        let program = self.equations.get(fault.equation);
        let op = program.and_then(|p| p.op(fault.fault.op));
        let at = program.map_or_else(Span::default, |p| p.span(fault.fault.op));
        let value = fault.fault.value;
        let operation = op.map_or("?", operation_name);
        let reason = match fault.fault.kind {
            FaultKind::SqrtNegative => DomainFault::SqrtNegative { value },
            FaultKind::LogNonPositive => DomainFault::LogNonPositive { value },
            FaultKind::DivisionByZero => DomainFault::DivisionByZero,
            FaultKind::NegativeBase => DomainFault::NegativeBase { value },
            FaultKind::NonFinite => DomainFault::NonFinite { operation, value },
            FaultKind::NonFiniteDerivative => DomainFault::NonFiniteDerivative { operation },
            FaultKind::NonFiniteVariable => DomainFault::NonFiniteState {
                name: match op {
                    Some(Op::Var(j)) => self.states.get(j as usize).cloned(),
                    _ => None,
                }
                .unwrap_or_default(),
                value,
            },
        };
        PlantError::Expr(ExprError::Domain {
            reason,
            state: self.states.get(fault.equation).cloned().unwrap_or_default(),
            t_s,
            src: NamedSource::new(&self.origin, self.text.to_string()),
            at: at.into(),
        })
    }
}

/// How an operation is named in a domain error.
fn operation_name(op: Op) -> &'static str {
    match op {
        Op::Const(_) => "a constant",
        Op::Var(_) => "a variable",
        Op::Neg(_) => "-",
        Op::Add(..) => "+",
        Op::Sub(..) => "-",
        Op::Mul(..) => "*",
        Op::Div(..) => "/",
        Op::Powi(..) | Op::Pow(..) => "^",
        Op::Call(f, _) => f.name(),
        Op::Min(..) => "min",
        Op::Max(..) => "max",
    }
}

#[cfg(test)]
mod tests;
