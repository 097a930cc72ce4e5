//! [`Expr`] → [`Program`]: a flat tape of operations over resolved variable indices (no name
//! is looked up when it runs), evaluated with a domain check at every operation, and with
//! forward-mode automatic differentiation (one gradient over `(x, u, w)` per slot) for the
//! Jacobians.
//!
//! Derivative conventions where a function is not differentiable (docs/plant.md): a zero
//! inner derivative gives a zero outer one even where the outer factor is infinite (so
//! `sqrt(max(h, 0))` has the derivative 0 for `h <= 0`), `abs` has the derivative 0 at 0,
//! and `min`/`max` at a tie take the derivative of their second argument.

use super::Resolved;
use super::ast::{Expr, ExprKind, Func, MulOp, Sign};
use crate::span::Span;

/// A one-argument function of the tape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Unary {
    Sqrt,
    Exp,
    Log,
    Sin,
    Cos,
    Tanh,
    Abs,
}

impl Unary {
    /// The function's name, for messages.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Unary::Sqrt => "sqrt",
            Unary::Exp => "exp",
            Unary::Log => "log",
            Unary::Sin => "sin",
            Unary::Cos => "cos",
            Unary::Tanh => "tanh",
            Unary::Abs => "abs",
        }
    }
}

/// One operation; operands are the slots of earlier operations (slot `k` holds the value of
/// operation `k`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Op {
    /// A number (a literal, a constant, or arithmetic of those folded at load time).
    Const(f64),
    /// Variable `j` of `(x_1..x_n, u_1..u_m, w_1..w_p)`.
    Var(u32),
    /// `-a`.
    Neg(u32),
    /// `a + b`.
    Add(u32, u32),
    /// `a - b`.
    Sub(u32, u32),
    /// `a * b`.
    Mul(u32, u32),
    /// `a / b`.
    Div(u32, u32),
    /// `a ^ n` for an integer constant `n`.
    Powi(u32, i32),
    /// `a ^ b`.
    Pow(u32, u32),
    /// `f(a)`.
    Call(Unary, u32),
    /// `min(a, b)`.
    Min(u32, u32),
    /// `max(a, b)`.
    Max(u32, u32),
}

/// Why an evaluation left the domain of the expression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum FaultKind {
    /// `sqrt` of a negative number.
    SqrtNegative,
    /// `log` of a number that is not positive.
    LogNonPositive,
    /// A division by zero (also `0 ^ -1`).
    DivisionByZero,
    /// A negative number to a power that is not an integer.
    NegativeBase,
    /// A result that is not a finite number (an overflow of `exp`, a product).
    NonFinite,
    /// A derivative that is not finite (`sqrt` at 0).
    NonFiniteDerivative,
    /// A variable that is not finite (a state the integrator drove to infinity or NaN).
    NonFiniteVariable,
}

/// Where and why one evaluation failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Fault {
    /// The failing operation.
    pub(crate) op: usize,
    /// Why.
    pub(crate) kind: FaultKind,
    /// The operand that is out of the domain (the divisor's dividend for a division, the
    /// base for a power, the result for a non-finite value).
    pub(crate) value: f64,
}

/// The compiled form of one expression: operations with the span each came from. The
/// value is the last slot.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Program {
    ops: Vec<Op>,
    spans: Vec<Span>,
}

/// The largest integer power compiled to repeated multiplication ([`f64::powi`]) rather than
/// [`f64::powf`]: any integer power of a negative base is defined, and `powi` is exact for
/// small powers.
const MAX_INTEGER_POWER: f64 = 1024.0;

/// Slots evaluated on the stack; a longer program takes a heap buffer.
const STACK_SLOTS: usize = 128;

/// A compile-time error: a name that is not declared.
#[derive(Debug, PartialEq)]
pub(crate) struct UnknownName {
    pub(crate) name: String,
    pub(crate) at: Span,
}

/// The value of an expression made of numbers and constants only, if it is one (and its
/// value is finite).
pub(crate) fn constant_value(e: &Expr, resolve: &dyn Fn(&str) -> Option<Resolved>) -> Option<f64> {
    let program = compile(e, resolve).ok()?;
    match program.ops.last() {
        Some(Op::Const(v)) => Some(*v),
        _ => None,
    }
}

/// Compiles `e`; names are resolved by `resolve`.
pub(crate) fn compile(
    e: &Expr,
    resolve: &dyn Fn(&str) -> Option<Resolved>,
) -> Result<Program, UnknownName> {
    let mut p = Program {
        ops: Vec::new(),
        spans: Vec::new(),
    };
    emit(&mut p, e, resolve)?;
    Ok(p)
}

/// The slot index of an operation, as the tape stores it (programs stay far below 2^32
/// operations: every operation comes from a character of the plant file, and a file of
/// 4 GiB is not read).
fn slot(k: usize) -> u32 {
    u32::try_from(k).unwrap_or(u32::MAX)
}

fn push(p: &mut Program, op: Op, span: Span) -> u32 {
    // Fold operations on constants, unless the folded value leaves the domain (then the
    // operation stays, and its evaluation reports the fault with the time and the state).
    let folded = if operands(op)
        .iter()
        .all(|&a| matches!(p.ops.get(a as usize), Some(Op::Const(_))))
        && !matches!(op, Op::Const(_) | Op::Var(_))
    {
        let value = |a: u32| match p.ops.get(a as usize) {
            Some(Op::Const(v)) => *v,
            _ => f64::NAN,
        };
        apply(op, value).ok()
    } else {
        None
    };
    let op = folded.map_or(op, Op::Const);
    p.ops.push(op);
    p.spans.push(span);
    slot(p.ops.len() - 1)
}

fn operands(op: Op) -> Vec<u32> {
    match op {
        Op::Const(_) | Op::Var(_) => vec![],
        Op::Neg(a) | Op::Powi(a, _) | Op::Call(_, a) => vec![a],
        Op::Add(a, b)
        | Op::Sub(a, b)
        | Op::Mul(a, b)
        | Op::Div(a, b)
        | Op::Pow(a, b)
        | Op::Min(a, b)
        | Op::Max(a, b) => vec![a, b],
    }
}

fn emit(
    p: &mut Program,
    e: &Expr,
    resolve: &dyn Fn(&str) -> Option<Resolved>,
) -> Result<u32, UnknownName> {
    let span = e.span;
    Ok(match &e.kind {
        ExprKind::Number(v) => push(p, Op::Const(*v), span),
        ExprKind::Name(name) => match resolve(name) {
            Some(Resolved::Variable { index, .. }) => push(p, Op::Var(slot(index)), span),
            Some(Resolved::Constant { value, .. }) => push(p, Op::Const(value), span),
            None => {
                return Err(UnknownName {
                    name: name.clone(),
                    at: span,
                });
            }
        },
        ExprKind::Neg(inner) => {
            let a = emit(p, inner, resolve)?;
            push(p, Op::Neg(a), span)
        }
        ExprKind::Sum(terms) => {
            let mut acc: Option<u32> = None;
            for (sign, _, term) in terms {
                let t = emit(p, term, resolve)?;
                let here = Span {
                    start: e.span.start.min(term.span.start),
                    end: term.span.end,
                };
                acc = Some(match (acc, sign) {
                    (None, Sign::Plus) => t,
                    (None, Sign::Minus) => push(p, Op::Neg(t), here),
                    (Some(a), Sign::Plus) => push(p, Op::Add(a, t), here),
                    (Some(a), Sign::Minus) => push(p, Op::Sub(a, t), here),
                });
            }
            acc.unwrap_or_else(|| push(p, Op::Const(0.0), span))
        }
        ExprKind::Product(factors) => {
            let mut acc: Option<u32> = None;
            for (op, factor) in factors {
                let f = emit(p, factor, resolve)?;
                let here = Span {
                    start: e.span.start,
                    end: factor.span.end,
                };
                acc = Some(match (acc, op) {
                    (None, MulOp::Times) => f,
                    (None, MulOp::Divide) => {
                        let one = push(p, Op::Const(1.0), factor.span);
                        push(p, Op::Div(one, f), here)
                    }
                    (Some(a), MulOp::Times) => push(p, Op::Mul(a, f), here),
                    (Some(a), MulOp::Divide) => push(p, Op::Div(a, f), here),
                });
            }
            acc.unwrap_or_else(|| push(p, Op::Const(1.0), span))
        }
        ExprKind::Pow(base, exponent) => power(p, span, base, exponent, resolve)?,
        ExprKind::Call(func, args) => {
            let unary = match func {
                Func::Sqrt => Some(Unary::Sqrt),
                Func::Exp => Some(Unary::Exp),
                Func::Log => Some(Unary::Log),
                Func::Sin => Some(Unary::Sin),
                Func::Cos => Some(Unary::Cos),
                Func::Tanh => Some(Unary::Tanh),
                Func::Abs => Some(Unary::Abs),
                Func::Min | Func::Max | Func::Pow => None,
            };
            match (unary, func, args.as_slice()) {
                (Some(f), _, [a]) => {
                    let a = emit(p, a, resolve)?;
                    push(p, Op::Call(f, a), span)
                }
                (None, Func::Pow, [base, exponent]) => power(p, span, base, exponent, resolve)?,
                (None, Func::Min, [a, b]) => {
                    let (a, b) = (emit(p, a, resolve)?, emit(p, b, resolve)?);
                    push(p, Op::Min(a, b), span)
                }
                (None, Func::Max, [a, b]) => {
                    let (a, b) = (emit(p, a, resolve)?, emit(p, b, resolve)?);
                    push(p, Op::Max(a, b), span)
                }
                // The parser checks every call's arity.
                _ => push(p, Op::Const(f64::NAN), span),
            }
        }
    })
}

fn power(
    p: &mut Program,
    span: Span,
    base: &Expr,
    exponent: &Expr,
    resolve: &dyn Fn(&str) -> Option<Resolved>,
) -> Result<u32, UnknownName> {
    let a = emit(p, base, resolve)?;
    let b = emit(p, exponent, resolve)?;
    if let Some(Op::Const(n)) = p.ops.get(b as usize).copied()
        && n.fract() == 0.0
        && n.abs() <= MAX_INTEGER_POWER
    {
        // INVARIANT: |n| <= 1024, an integer, so the conversion is exact.
        return Ok(push(p, Op::Powi(a, n as i32), span));
    }
    Ok(push(p, Op::Pow(a, b), span))
}

/// The value of one operation from its operands' values, or why it has none.
fn apply(op: Op, value: impl Fn(u32) -> f64) -> Result<f64, (FaultKind, f64)> {
    let v = match op {
        Op::Const(c) => c,
        // Variables are read by the caller.
        Op::Var(_) => f64::NAN,
        Op::Neg(a) => -value(a),
        Op::Add(a, b) => value(a) + value(b),
        Op::Sub(a, b) => value(a) - value(b),
        Op::Mul(a, b) => value(a) * value(b),
        Op::Div(a, b) => {
            let (x, y) = (value(a), value(b));
            if y == 0.0 {
                return Err((FaultKind::DivisionByZero, x));
            }
            x / y
        }
        Op::Powi(a, n) => {
            let x = value(a);
            if x == 0.0 && n < 0 {
                return Err((FaultKind::DivisionByZero, x));
            }
            x.powi(n)
        }
        Op::Pow(a, b) => {
            let (x, y) = (value(a), value(b));
            if x < 0.0 && y.fract() != 0.0 {
                return Err((FaultKind::NegativeBase, x));
            }
            if x == 0.0 && y < 0.0 {
                return Err((FaultKind::DivisionByZero, x));
            }
            x.powf(y)
        }
        Op::Call(f, a) => {
            let x = value(a);
            match f {
                Unary::Sqrt if x < 0.0 => return Err((FaultKind::SqrtNegative, x)),
                Unary::Sqrt => x.sqrt(),
                Unary::Log if x <= 0.0 => return Err((FaultKind::LogNonPositive, x)),
                Unary::Log => x.ln(),
                Unary::Exp => x.exp(),
                Unary::Sin => x.sin(),
                Unary::Cos => x.cos(),
                Unary::Tanh => x.tanh(),
                Unary::Abs => x.abs(),
            }
        }
        Op::Min(a, b) => value(a).min(value(b)),
        Op::Max(a, b) => value(a).max(value(b)),
    };
    if v.is_finite() {
        Ok(v)
    } else {
        Err((FaultKind::NonFinite, v))
    }
}

/// `factor * g`, with a zero `g` giving zero whatever `factor` is (the convention for an
/// infinite outer derivative of a constant inner function).
fn chain(factor: f64, g: f64) -> f64 {
    if g == 0.0 { 0.0 } else { factor * g }
}

/// The variables `(x, u, w)` as three slices, read by index.
#[derive(Clone, Copy)]
pub(crate) struct Point<'a> {
    pub(crate) x: &'a [f64],
    pub(crate) u: &'a [f64],
    pub(crate) w: &'a [f64],
}

impl Point<'_> {
    fn get(&self, j: u32) -> f64 {
        let j = j as usize;
        let (n, m) = (self.x.len(), self.u.len());
        let v = match j.checked_sub(n) {
            None => self.x.get(j),
            Some(k) if k < m => self.u.get(k),
            Some(k) => self.w.get(k - m),
        };
        // INVARIANT: indices come from the plant's declarations, which size the slices.
        v.copied().unwrap_or(f64::NAN)
    }

    /// The number of variables.
    pub(crate) fn len(&self) -> usize {
        self.x.len() + self.u.len() + self.w.len()
    }
}

impl Program {
    /// The span of operation `op` in the plant file.
    pub(crate) fn span(&self, op: usize) -> Span {
        self.spans.get(op).copied().unwrap_or_default()
    }

    /// The operation `op`.
    pub(crate) fn op(&self, op: usize) -> Option<Op> {
        self.ops.get(op).copied()
    }

    /// The value at `at`.
    pub(crate) fn eval(&self, at: Point<'_>) -> Result<f64, Fault> {
        let mut stack = [0.0_f64; STACK_SLOTS];
        let mut heap = Vec::new();
        let slots: &mut [f64] = if self.ops.len() <= STACK_SLOTS {
            &mut stack
        } else {
            heap.resize(self.ops.len(), 0.0);
            &mut heap
        };
        let mut last = 0.0;
        for (k, op) in self.ops.iter().enumerate() {
            let v = match op {
                Op::Var(j) => {
                    let v = at.get(*j);
                    if !v.is_finite() {
                        return Err(Fault {
                            op: k,
                            kind: FaultKind::NonFiniteVariable,
                            value: v,
                        });
                    }
                    v
                }
                op => {
                    let value = |a: u32| slots.get(a as usize).copied().unwrap_or(f64::NAN);
                    apply(*op, value).map_err(|(kind, value)| Fault { op: k, kind, value })?
                }
            };
            if let Some(s) = slots.get_mut(k) {
                *s = v;
            }
            last = v;
        }
        Ok(last)
    }

    /// The value at `at` and its gradient over `(x, u, w)` (written to `grad`, whose length
    /// is the number of variables).
    pub(crate) fn eval_gradient(&self, at: Point<'_>, grad: &mut [f64]) -> Result<f64, Fault> {
        let nv = grad.len();
        let mut values = vec![0.0_f64; self.ops.len()];
        let mut grads = vec![0.0_f64; self.ops.len() * nv];
        for (k, op) in self.ops.iter().enumerate() {
            let v = match op {
                Op::Var(j) => {
                    let v = at.get(*j);
                    if !v.is_finite() {
                        return Err(Fault {
                            op: k,
                            kind: FaultKind::NonFiniteVariable,
                            value: v,
                        });
                    }
                    v
                }
                op => {
                    let value = |a: u32| values.get(a as usize).copied().unwrap_or(f64::NAN);
                    apply(*op, value).map_err(|(kind, value)| Fault { op: k, kind, value })?
                }
            };
            if let Some(s) = values.get_mut(k) {
                *s = v;
            }
            let (done, rest) = grads.split_at_mut(k * nv);
            let g = rest.get_mut(..nv).unwrap_or_default();
            let val = |a: u32| values.get(a as usize).copied().unwrap_or(f64::NAN);
            let gr = |a: u32, i: usize| done.get(a as usize * nv + i).copied().unwrap_or(0.0);
            for (i, gi) in g.iter_mut().enumerate() {
                *gi = match *op {
                    Op::Const(_) => 0.0,
                    Op::Var(j) => f64::from(u8::from(j as usize == i)),
                    Op::Neg(a) => -gr(a, i),
                    Op::Add(a, b) => gr(a, i) + gr(b, i),
                    Op::Sub(a, b) => gr(a, i) - gr(b, i),
                    Op::Mul(a, b) => chain(val(a), gr(b, i)) + chain(val(b), gr(a, i)),
                    Op::Div(a, b) => {
                        let y = val(b);
                        chain(1.0 / y, gr(a, i)) - chain(v / y, gr(b, i))
                    }
                    Op::Powi(a, n) => {
                        let x = val(a);
                        let d = if n == 0 {
                            0.0
                        } else {
                            f64::from(n) * x.powi(n - 1)
                        };
                        chain(d, gr(a, i))
                    }
                    Op::Pow(a, b) => {
                        let (x, y) = (val(a), val(b));
                        chain(y * x.powf(y - 1.0), gr(a, i)) + chain(v * x.ln(), gr(b, i))
                    }
                    Op::Call(f, a) => {
                        let x = val(a);
                        let d = match f {
                            Unary::Sqrt => 0.5 / v,
                            Unary::Exp => v,
                            Unary::Log => 1.0 / x,
                            Unary::Sin => x.cos(),
                            Unary::Cos => -x.sin(),
                            Unary::Tanh => 1.0 - v * v,
                            Unary::Abs => {
                                if x > 0.0 {
                                    1.0
                                } else if x < 0.0 {
                                    -1.0
                                } else {
                                    0.0
                                }
                            }
                        };
                        chain(d, gr(a, i))
                    }
                    Op::Min(a, b) => {
                        if val(a) < val(b) {
                            gr(a, i)
                        } else {
                            gr(b, i)
                        }
                    }
                    Op::Max(a, b) => {
                        if val(a) > val(b) {
                            gr(a, i)
                        } else {
                            gr(b, i)
                        }
                    }
                };
            }
            if let Some(bad) = g.iter().find(|d| !d.is_finite()) {
                return Err(Fault {
                    op: k,
                    kind: FaultKind::NonFiniteDerivative,
                    value: *bad,
                });
            }
        }
        let last = self.ops.len().saturating_sub(1);
        if let Some(root) = grads.get(last * nv..(last + 1) * nv) {
            grad.copy_from_slice(root);
        }
        Ok(values.last().copied().unwrap_or(0.0))
    }

    /// The weights and the offset of the program as an affine function of `nv` variables,
    /// or the first operation that makes it not affine.
    pub(crate) fn linear(&self, nv: usize) -> Result<(Vec<f64>, f64), usize> {
        let mut forms: Vec<(Vec<f64>, f64)> = Vec::with_capacity(self.ops.len());
        for (k, op) in self.ops.iter().enumerate() {
            let get = |a: u32| forms.get(a as usize);
            let constant = |a: u32| {
                get(a)
                    .filter(|(w, _)| w.iter().all(|v| *v == 0.0))
                    .map(|(_, c)| *c)
            };
            let combine = |a: u32, b: u32, s: f64| -> Option<(Vec<f64>, f64)> {
                let ((wa, ca), (wb, cb)) = (get(a)?, get(b)?);
                Some((
                    wa.iter().zip(wb).map(|(x, y)| x + s * y).collect(),
                    ca + s * cb,
                ))
            };
            let scale = |a: u32, s: f64| -> Option<(Vec<f64>, f64)> {
                let (w, c) = get(a)?;
                Some((w.iter().map(|v| v * s).collect(), c * s))
            };
            let form = match *op {
                Op::Const(c) => Some((vec![0.0; nv], c)),
                Op::Var(j) => {
                    let mut w = vec![0.0; nv];
                    if let Some(e) = w.get_mut(j as usize) {
                        *e = 1.0;
                    }
                    Some((w, 0.0))
                }
                Op::Neg(a) => scale(a, -1.0),
                Op::Add(a, b) => combine(a, b, 1.0),
                Op::Sub(a, b) => combine(a, b, -1.0),
                Op::Mul(a, b) => match (constant(a), constant(b)) {
                    (Some(c), _) => scale(b, c),
                    (None, Some(c)) => scale(a, c),
                    (None, None) => None,
                },
                Op::Div(a, b) => constant(b)
                    .filter(|c| *c != 0.0)
                    .and_then(|c| scale(a, 1.0 / c)),
                Op::Powi(a, 1) => scale(a, 1.0),
                // Every other operation of a non-constant is not affine (operations on
                // constants were folded when the program was compiled).
                _ => None,
            };
            forms.push(form.ok_or(k)?);
        }
        forms.pop().ok_or(0)
    }
}
