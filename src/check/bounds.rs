//! Interval bounds (AST interval → [`hir::Interval`] in samples): a time with a unit, not
//! negative, a whole number of periods, `end` only as the upper bound, lower before upper.

use super::Checker;
use super::error::{
    BoundNotTime, BoundWithoutUnit, EndAsLowerBound, IntervalTooLong, NegativeBound,
    NotMultipleOfPeriod, ReversedInterval,
};
use crate::diag::Suggestion;
use crate::hir::{self, Bound};
use crate::syntax::ast::{self, BoundExpr, DeclKind};
use crate::text::fmt_num;
use crate::units::Dim;

/// Relative tolerance when checking that a bound is a whole number of periods: bounds
/// written in another unit than the period (`1 min` with `period 60 s`, `0.1 s` with
/// `period 100 ms`) carry float rounding of a few ulps.
const PERIOD_MULTIPLE_TOLERANCE: f64 = 1e-9;

impl Checker<'_> {
    /// The interval in samples, or `None` after reporting why it has none.
    pub(super) fn interval(&mut self, iv: &ast::Interval) -> Option<hir::Interval> {
        let lo = self.bound(&iv.lo, true);
        let hi = self.bound(&iv.hi, false);
        let (Some(Bound::Samples(lo)), Some(hi)) = (lo, hi) else {
            return None;
        };
        if let Bound::Samples(h) = hi
            && lo > h
        {
            self.diags.error(ReversedInterval {
                lo: self.src(iv.lo.span()).to_owned(),
                hi: self.src(iv.hi.span()).to_owned(),
                at: iv.span,
            });
            return None;
        }
        Some(hir::Interval { lo, hi })
    }

    /// One bound in samples (`end` as [`Bound::End`]), or `None` after reporting why.
    fn bound(&mut self, b: &BoundExpr, is_lo: bool) -> Option<Bound> {
        let e = match b {
            BoundExpr::End(at) => {
                if is_lo {
                    self.diags.error(EndAsLowerBound { at: *at });
                    return None;
                }
                return Some(Bound::End);
            }
            BoundExpr::Expr(e) => e,
        };
        let v = self.constant(e, "an interval bound")?;
        let text = self.src(e.span);
        if v.bare && v.constant == 0.0 {
            return Some(Bound::Samples(0));
        }
        let period = self.period_s;
        if v.bare {
            let help = match period {
                Some(h) => format!(
                    "write a time, e.g. `{text} s`; {text} samples of the period would be `{} s`",
                    fmt_num(v.constant * h)
                ),
                None => format!("write a time, e.g. `{text} s`"),
            };
            // The two readings of the help line: seconds, or samples converted to seconds.
            let mut fixes = vec![Suggestion {
                span: e.span,
                replacement: format!("{text} s"),
            }];
            if let Some(h) = period {
                fixes.push(Suggestion {
                    span: e.span,
                    replacement: format!("{} s", fmt_num(v.constant * h)),
                });
            }
            self.diags.error_suggesting(
                BoundWithoutUnit {
                    text: text.to_owned(),
                    at: e.span,
                    help,
                },
                fixes,
            );
            return None;
        }
        if v.dim != Dim::TIME {
            self.diags.error(BoundNotTime {
                found: v.describe(),
                at: e.span,
            });
            return None;
        }
        if v.constant < 0.0 {
            self.diags.error(NegativeBound {
                value: v.constant,
                at: e.span,
            });
            return None;
        }
        let h = period?;
        let samples = v.constant / h;
        let k = samples.round();
        if (samples - k).abs() > PERIOD_MULTIPLE_TOLERANCE * samples.abs().max(1.0) {
            let f = v.factor();
            let sym = v.unit.as_ref().map_or("s", |u| &*u.symbol);
            let (lo, hi) = (samples.floor(), samples.ceil());
            let written = |n: f64| format!("{} {sym}", fmt_num(n * h / f));
            let show = |n: f64| {
                let word = if n == 1.0 { "sample" } else { "samples" };
                format!("`{}` ({} {word})", written(n), fmt_num(n))
            };
            let period_text = self
                .period_decl
                .and_then(|p| self.decls.get(p))
                .and_then(|d| match &d.kind {
                    DeclKind::Period(e) => Some(self.src(e.span)),
                    _ => None,
                })
                .unwrap_or("");
            let fixes = [lo, hi]
                .map(|n| Suggestion {
                    span: e.span,
                    replacement: written(n),
                })
                .into();
            self.diags.error_suggesting(
                NotMultipleOfPeriod {
                    text: text.to_owned(),
                    period: period_text.to_owned(),
                    samples: fmt_num(samples),
                    at: e.span,
                    help: format!("the nearest multiples are {} and {}", show(lo), show(hi)),
                },
                fixes,
            );
            return None;
        }
        match u32::try_from(k as i64) {
            Ok(n) if k <= f64::from(u32::MAX) => Some(Bound::Samples(n)),
            _ => {
                self.diags.error(IntervalTooLong {
                    samples: k,
                    max: u32::MAX,
                    at: e.span,
                });
                None
            }
        }
    }
}
