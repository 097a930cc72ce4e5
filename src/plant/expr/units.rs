//! Units of expression plants: unit text (`cm^3/s`) → [`Quantity`] over the project's one
//! unit table (`crate::units`), and the dimension check of an [`Expr`] → the
//! quantity of its value.
//!
//! A unit is a product of powers of the table's symbols (`cm^3/s`, `cm/s^2`, `1/s`, `1` for
//! a pure number). A quantity is a dimension (exponents of the table's base units) and a
//! scale (`cm` is 0.01 of `m`): `h1 + h2` needs equal dimensions *and* equal scales, since
//! the expression is evaluated in the declared units and adds `cm` to `m` without converting.

use super::ast::{Expr, ExprKind, Func, MulOp, Sign};
use super::error::ExprError;
use super::{Placement, Resolved};
use crate::span::Span;
use crate::units::{self as table, Dim};

pub use crate::units::SCALE_TOLERANCE;
pub(crate) use crate::units::UnitFault;

/// A dimension and the value of one unit in the base units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Quantity {
    /// The exponents of the base dimensions.
    pub(crate) dim: Dim,
    /// The value of one unit in the base units of its dimension.
    pub(crate) scale: f64,
}

impl Quantity {
    /// A pure number.
    pub(crate) const ONE: Quantity = Quantity {
        dim: Dim::NONE,
        scale: 1.0,
    };

    /// The quantity of a product.
    pub(crate) fn mul(self, other: Quantity) -> Quantity {
        Quantity {
            dim: self.dim.mul(other.dim),
            scale: self.scale * other.scale,
        }
    }

    /// The quantity of a quotient.
    pub(crate) fn div(self, other: Quantity) -> Quantity {
        Quantity {
            dim: self.dim.div(other.dim),
            scale: self.scale / other.scale,
        }
    }

    /// The quantity to the power `p`, if every exponent stays an integer of the table's
    /// range.
    fn pow(self, p: f64) -> Option<Quantity> {
        let d = self.dim;
        let scaled = |e: i8| -> Option<i8> {
            let v = f64::from(e) * p;
            let r = v.round();
            ((v - r).abs() < SCALE_TOLERANCE && r.abs() <= f64::from(i8::MAX)).then_some(r as i8)
        };
        Some(Quantity {
            dim: Dim {
                time: scaled(d.time)?,
                power: scaled(d.power)?,
                length: scaled(d.length)?,
                celsius: scaled(d.celsius)?,
                kelvin: scaled(d.kelvin)?,
                current: scaled(d.current)?,
            },
            scale: self.scale.powf(p),
        })
    }

    fn is_one(self) -> bool {
        self.dim.is_none() && same_scale(self.scale, 1.0)
    }

    fn same(self, other: Quantity) -> bool {
        self.dim == other.dim && same_scale(self.scale, other.scale)
    }
}

fn same_scale(a: f64, b: f64) -> bool {
    (a - b).abs() <= SCALE_TOLERANCE * a.abs().max(b.abs())
}

/// A quantity as a message shows it: as a unit of the table to a power, per second or
/// second squared, when one matches (`cm`, `cm^3/s`, `cm/s^2`, `1/s`), else in base units
/// with the scale (`1e-6 m^3·s^-1`); `1` for a pure number.
pub(crate) fn describe(q: Quantity) -> String {
    if q.is_one() {
        return "1 (a pure number)".to_owned();
    }
    let second = Quantity {
        dim: Dim::TIME,
        scale: 1.0,
    };
    for per in 0..=2_i8 {
        let divisor = second.pow(f64::from(per)).unwrap_or(Quantity::ONE);
        let per_text = match per {
            0 => String::new(),
            1 => "/s".to_owned(),
            _ => format!("/s^{per}"),
        };
        if per > 0 && Quantity::ONE.div(divisor).same(q) {
            return format!("1{per_text}");
        }
        for power in 1..=3_i8 {
            for unit in table::UNITS {
                // Rates read best as `/s` (`m/s`, `1/s`), not as `mps` or `Hz`.
                if (per > 0 && unit.dim == Dim::TIME) || unit.dim.time < 0 {
                    continue;
                }
                let base = Quantity {
                    dim: unit.dim,
                    scale: unit.factor,
                };
                let Some(candidate) = base.pow(f64::from(power)) else {
                    continue;
                };
                if candidate.div(divisor).same(q) {
                    let power_text = if power == 1 {
                        String::new()
                    } else {
                        format!("^{power}")
                    };
                    return format!("{}{power_text}{per_text}", unit.symbol);
                }
            }
        }
    }
    let parts = [
        ("m", q.dim.length),
        ("W", q.dim.power),
        ("degC", q.dim.celsius),
        ("K", q.dim.kelvin),
        ("A", q.dim.current),
        ("s", q.dim.time),
    ];
    let base: Vec<String> = parts
        .iter()
        .filter(|(_, e)| *e != 0)
        .map(|(s, e)| {
            if *e == 1 {
                (*s).to_owned()
            } else {
                format!("{s}^{e}")
            }
        })
        .collect();
    let base = base.join("·");
    match (base.is_empty(), same_scale(q.scale, 1.0)) {
        (true, _) => format!("{} (a pure number)", show_scale(q.scale)),
        (false, true) => base,
        (false, false) => format!("{} {base}", show_scale(q.scale)),
    }
}

/// A scale to 10 significant digits in exponent form (`1e-6`, `2.54e-2`): scales are
/// products of powers of ten, and their last bits of rounding mean nothing to a reader.
fn show_scale(scale: f64) -> String {
    let text = format!("{scale:.9e}");
    match text.split_once('e') {
        Some((mantissa, exponent)) => {
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{mantissa}e{exponent}")
        }
        None => text,
    }
}

/// Reads unit text with the table's units (`cm^3/s`, `1/s`; see
/// [`crate::units::resolve`]).
pub(crate) fn parse_unit(text: &str) -> Result<Quantity, UnitFault> {
    table::resolve_known(text).map(|u| Quantity {
        dim: u.dim,
        scale: u.factor,
    })
}

/// The quantity of an expression's value: a [`Quantity`], or `Free` for a number written
/// without a unit (a literal, a constant without `unit`, or arithmetic of those), which
/// takes whatever unit its context needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Checked {
    /// Unit-less numbers only.
    Free,
    /// A quantity with a declared unit.
    Unit(Quantity),
}

/// The dimension check of one expression.
pub(crate) struct UnitCheck<'a> {
    pub(crate) placement: &'a Placement<'a>,
    pub(crate) resolve: &'a dyn Fn(&str) -> Option<Resolved>,
}

impl UnitCheck<'_> {
    /// The quantity of `e`'s value, or the first inconsistency.
    pub(crate) fn check(&self, e: &Expr) -> Result<Checked, ExprError> {
        match &e.kind {
            ExprKind::Number(_) => Ok(Checked::Free),
            ExprKind::Name(name) => match (self.resolve)(name) {
                Some(
                    Resolved::Variable { unit, .. }
                    | Resolved::Constant {
                        unit: Some(unit), ..
                    },
                ) => Ok(Checked::Unit(unit)),
                Some(Resolved::Constant { unit: None, .. }) => Ok(Checked::Free),
                // Names are resolved before units are checked.
                None => Ok(Checked::Free),
            },
            ExprKind::Neg(inner) => self.check(inner),
            ExprKind::Sum(terms) => {
                let mut acc: Option<(Checked, Span)> = None;
                for (sign, _, term) in terms {
                    let q = self.check(term)?;
                    acc = Some(match acc {
                        None => (q, term.span),
                        Some((left, left_at)) => {
                            let op = match sign {
                                Sign::Plus => "+",
                                Sign::Minus => "-",
                            };
                            let q = self.same(op, left, left_at, q, term.span)?;
                            (q, left_at.merge(term.span))
                        }
                    });
                }
                Ok(acc.map_or(Checked::Free, |(q, _)| q))
            }
            ExprKind::Product(factors) => {
                let mut acc = Checked::Free;
                for (op, factor) in factors {
                    let q = self.check(factor)?;
                    acc = match (acc, q, op) {
                        (a, Checked::Free, _) => a,
                        (Checked::Free, Checked::Unit(b), MulOp::Times) => Checked::Unit(b),
                        (Checked::Free, Checked::Unit(b), MulOp::Divide) => {
                            Checked::Unit(Quantity::ONE.div(b))
                        }
                        (Checked::Unit(a), Checked::Unit(b), MulOp::Times) => {
                            Checked::Unit(a.mul(b))
                        }
                        (Checked::Unit(a), Checked::Unit(b), MulOp::Divide) => {
                            Checked::Unit(a.div(b))
                        }
                    };
                }
                Ok(acc)
            }
            ExprKind::Pow(base, exponent) => self.power(e, base, exponent),
            ExprKind::Call(func, args) => match (func, args.as_slice()) {
                (Func::Pow, [base, exponent]) => self.power(e, base, exponent),
                (Func::Min | Func::Max, [a, b]) => {
                    let (qa, qb) = (self.check(a)?, self.check(b)?);
                    self.same(func.name(), qa, a.span, qb, b.span)
                }
                (Func::Abs, [a]) => self.check(a),
                (Func::Sqrt, [a]) => match self.check(a)? {
                    Checked::Free => Ok(Checked::Free),
                    Checked::Unit(q) => {
                        q.pow(0.5)
                            .map(Checked::Unit)
                            .ok_or_else(|| ExprError::FractionalUnit {
                                function: "sqrt",
                                found: describe(q),
                                src: self.placement.source(),
                                at: a.span.into(),
                            })
                    }
                },
                (Func::Exp | Func::Log | Func::Sin | Func::Cos | Func::Tanh, [a]) => {
                    self.pure(func.name(), a)?;
                    Ok(Checked::Unit(Quantity::ONE))
                }
                // The parser checks every call's arity.
                _ => Ok(Checked::Free),
            },
        }
    }

    /// `a ^ b`: `b` a pure number; a constant when `a` has a dimension.
    fn power(&self, whole: &Expr, base: &Expr, exponent: &Expr) -> Result<Checked, ExprError> {
        let b = self.check(base)?;
        let pure_exponent = self.pure("^", exponent)?;
        let Checked::Unit(q) = b else {
            return Ok(if pure_exponent {
                Checked::Free
            } else {
                Checked::Unit(Quantity::ONE)
            });
        };
        if q.is_one() {
            return Ok(Checked::Unit(Quantity::ONE));
        }
        let Some(p) = super::tape::constant_value(exponent, self.resolve) else {
            return Err(ExprError::VariableExponent {
                found: describe(q),
                src: self.placement.source(),
                at: exponent.span.into(),
            });
        };
        q.pow(p)
            .map(Checked::Unit)
            .ok_or_else(|| ExprError::FractionalUnit {
                function: "^",
                found: describe(q),
                src: self.placement.source(),
                at: whole.span.into(),
            })
    }

    /// Checks that `e` is a pure number; true when it is a free (unit-less) one.
    fn pure(&self, function: &'static str, e: &Expr) -> Result<bool, ExprError> {
        match self.check(e)? {
            Checked::Free => Ok(true),
            Checked::Unit(q) if q.is_one() => Ok(false),
            Checked::Unit(q) => Err(ExprError::NotDimensionless {
                function,
                found: describe(q),
                src: self.placement.source(),
                at: e.span.into(),
            }),
        }
    }

    /// The common quantity of two operands of `+`, `-`, `min` or `max`.
    fn same(
        &self,
        op: &'static str,
        left: Checked,
        left_at: Span,
        right: Checked,
        right_at: Span,
    ) -> Result<Checked, ExprError> {
        match (left, right) {
            (Checked::Free, q) | (q, Checked::Free) => Ok(q),
            (Checked::Unit(a), Checked::Unit(b)) if a.same(b) => Ok(Checked::Unit(a)),
            (Checked::Unit(a), Checked::Unit(b)) => Err(ExprError::UnitMismatch {
                op,
                left: describe(a),
                right: describe(b),
                src: self.placement.source(),
                left_at: left_at.into(),
                right_at: right_at.into(),
            }),
        }
    }
}

/// Whether a checked value is `expected` (a free value fits anything).
pub(crate) fn fits(found: Checked, expected: Quantity) -> bool {
    match found {
        Checked::Free => true,
        Checked::Unit(q) => q.same(expected),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compound_units_are_products_of_table_units() {
        let flow = parse_unit("cm^3/s").unwrap();
        assert_eq!(flow.dim.length, 3);
        assert_eq!(flow.dim.time, -1);
        assert!(same_scale(flow.scale, 1e-6));
        let g = parse_unit("cm/s^2").unwrap();
        assert_eq!((g.dim.length, g.dim.time), (1, -2));
        assert_eq!(parse_unit("1").unwrap(), Quantity::ONE);
        assert_eq!(parse_unit("1/s").unwrap().dim.time, -1);
        assert!(parse_unit("kW*h").unwrap().same(parse_unit("kWh").unwrap()));
        assert!(parse_unit("cm^3 / s").unwrap().same(flow));
    }

    #[test]
    fn unknown_and_malformed_units_are_refused() {
        assert_eq!(
            parse_unit("furlong"),
            Err(UnitFault::Unknown {
                symbol: "furlong".into(),
                suggestion: None
            })
        );
        assert!(matches!(
            parse_unit("cn"),
            Err(UnitFault::Unknown {
                suggestion: Some(_),
                ..
            })
        ));
        for bad in ["", "cm^", "/s", "cm^x", "cm//s"] {
            assert_eq!(parse_unit(bad), Err(UnitFault::Malformed), "{bad}");
        }
    }

    #[test]
    fn descriptions_use_the_table_where_they_can() {
        for unit in [
            "cm", "m", "cm^3/s", "cm/s^2", "1/s", "kW", "degC/s", "mm^2", "m/s",
        ] {
            assert_eq!(describe(parse_unit(unit).unwrap()), unit);
        }
        assert_eq!(describe(parse_unit("cm^4/s").unwrap()), "1e-8 m^4·s^-1");
        // A pure number scaled by 1e-2 has a symbol in the table.
        assert_eq!(describe(parse_unit("cm/m").unwrap()), "percent");
        assert_eq!(
            describe(parse_unit("mm/cm").unwrap()),
            "1e-1 (a pure number)"
        );
        assert_eq!(describe(Quantity::ONE), "1 (a pure number)");
    }
}
