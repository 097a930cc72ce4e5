//! The constant bounds a spec puts on single signals, and when they apply (checked HIR →
//! [`Band`]s). Figures draw them, so that what is drawn is what the spec says: `phi1`'s
//! `y >= 40 degC` from 420 s, `phi2`'s off band and on band of the input.
//!
//! A band comes from a predicate on one signal (`y >= 40`), or from a conjunction of such
//! predicates on the same signal (`u >= 21.2 && u <= 26.5`). Its window is the set of sample
//! times at which the spec evaluates it, found by walking the temporal operators from the
//! requirement (evaluated at sample 0) down; a negation flips the bounds it applies to.
//! Predicates on several signals (`y1 - y2 <= 2`) have no band on one signal and are skipped.

use super::{Affine, Bound, CmpOp, Formula, FormulaId, SignalId, Spec};
use crate::span::Span;

/// One bound of a band: the value and whether it is included (`>=`) or not (`>`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// The value, in the signal's declared unit.
    pub value: f64,
    /// Whether the value itself satisfies the predicate.
    pub inclusive: bool,
}

/// How the band's requirement holds over its window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantifier {
    /// At every sample of the window (under `always`, `historically`, or none).
    Every,
    /// At some sample of the window (under `eventually`, `once`, `until`, `since`).
    Some,
}

/// Samples at which a band is evaluated: `from..=to`, `to` possibly the run's `end`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// First sample.
    pub from: u32,
    /// Last sample.
    pub to: Bound,
}

/// A set `lo <= signal <= hi` (either side may be open) that a requirement asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// The requirement it belongs to.
    pub requirement: String,
    /// The signal it bounds.
    pub signal: SignalId,
    /// The lower bound, if any.
    pub lo: Option<Limit>,
    /// The upper bound, if any.
    pub hi: Option<Limit>,
    /// When it applies.
    pub window: Window,
    /// Whether it must hold at every sample of the window, or at one.
    pub quantifier: Quantifier,
    /// Whether the band is one of several alternatives (under an `||`): the signal must be in
    /// one of them, not in each.
    pub alternative: bool,
    /// The predicate or conjunction it comes from.
    pub span: Span,
}

/// What the walk carries down from the requirement to a node.
#[derive(Clone, Copy)]
struct Context {
    window: Window,
    quantifier: Quantifier,
    negated: bool,
    alternative: bool,
}

/// Every band of every requirement, in requirement order, then in formula order.
pub fn bands(spec: &Spec) -> Vec<Band> {
    let mut out = Vec::new();
    for req in &spec.requirements {
        let root = Context {
            window: Window {
                from: 0,
                to: Bound::Samples(0),
            },
            quantifier: Quantifier::Every,
            negated: false,
            alternative: false,
        };
        walk(spec, &req.name, req.formula, root, &mut out);
    }
    out
}

/// The bands on one signal.
pub fn bands_on(spec: &Spec, signal: SignalId) -> Vec<Band> {
    bands(spec)
        .into_iter()
        .filter(|b| b.signal == signal)
        .collect()
}

fn walk(spec: &Spec, requirement: &str, id: FormulaId, ctx: Context, out: &mut Vec<Band>) {
    let node = spec.formula(id);
    // `a || b` is a disjunction; under a negation it is a conjunction, and vice versa.
    let is_disjunction = |conj: bool| conj == ctx.negated;
    match &node.kind {
        Formula::True | Formula::False => {}
        Formula::Predicate(_) => {
            if let Some(band) = band_of(spec, requirement, &[id], ctx, node.span) {
                out.push(band);
            }
        }
        Formula::Not(f) => walk(
            spec,
            requirement,
            *f,
            Context {
                negated: !ctx.negated,
                ..ctx
            },
            out,
        ),
        Formula::And(fs) | Formula::Or(fs) => {
            let conj = matches!(node.kind, Formula::And(_));
            if !is_disjunction(conj)
                && let Some(band) = band_of(spec, requirement, fs, ctx, node.span)
            {
                out.push(band);
                return;
            }
            let alternative = ctx.alternative || is_disjunction(conj);
            for &f in fs {
                walk(spec, requirement, f, Context { alternative, ..ctx }, out);
            }
        }
        Formula::Implies(a, b) => {
            // `a -> b` is `!a || b`: both sides are alternatives.
            let alternative = ctx.alternative || !ctx.negated;
            let lhs = Context {
                negated: !ctx.negated,
                alternative,
                ..ctx
            };
            walk(spec, requirement, *a, lhs, out);
            walk(spec, requirement, *b, Context { alternative, ..ctx }, out);
        }
        // Each side of `<->` holds under both polarities: no band is drawn.
        Formula::Iff(..) => {}
        Formula::Always(i, f)
        | Formula::Eventually(i, f)
        | Formula::Historically(i, f)
        | Formula::Once(i, f) => {
            let (universal, window) = match node.kind {
                Formula::Always(..) => (true, future(ctx.window, i.lo, i.hi)),
                Formula::Eventually(..) => (false, future(ctx.window, i.lo, i.hi)),
                Formula::Historically(..) => (true, past(ctx.window, i.lo, i.hi)),
                _ => (false, past(ctx.window, i.lo, i.hi)),
            };
            // Under a negation, `always` reads as `eventually` and vice versa.
            let quantifier = if universal != ctx.negated {
                ctx.quantifier
            } else {
                Quantifier::Some
            };
            let inner = Context {
                window,
                quantifier,
                ..ctx
            };
            walk(spec, requirement, *f, inner, out);
        }
        Formula::Until(i, a, b) | Formula::Release(i, a, b) => {
            let hold = Context {
                window: future(ctx.window, 0, i.hi),
                quantifier: Quantifier::Some,
                ..ctx
            };
            walk(spec, requirement, *a, hold, out);
            let reach = Context {
                window: future(ctx.window, i.lo, i.hi),
                ..hold
            };
            walk(spec, requirement, *b, reach, out);
        }
        Formula::Since(i, a, b) => {
            let hold = Context {
                window: past(ctx.window, 0, i.hi),
                quantifier: Quantifier::Some,
                ..ctx
            };
            walk(spec, requirement, *a, hold, out);
            let reach = Context {
                window: past(ctx.window, i.lo, i.hi),
                ..hold
            };
            walk(spec, requirement, *b, reach, out);
        }
    }
}

/// The window of `op[lo, hi] f` for a future operator evaluated over `w`.
fn future(w: Window, lo: u32, hi: Bound) -> Window {
    let to = match (w.to, hi) {
        (Bound::Samples(a), Bound::Samples(b)) => Bound::Samples(a.saturating_add(b)),
        _ => Bound::End,
    };
    Window {
        from: w.from.saturating_add(lo),
        to,
    }
}

/// The window of `op[lo, hi] f` for a past operator evaluated over `w`, clipped at sample 0.
fn past(w: Window, lo: u32, hi: Bound) -> Window {
    let from = match hi {
        Bound::Samples(h) => w.from.saturating_sub(h),
        Bound::End => 0,
    };
    let to = match w.to {
        Bound::Samples(t) => Bound::Samples(t.saturating_sub(lo)),
        Bound::End => Bound::End,
    };
    Window { from, to }
}

/// The band of a conjunction of predicates (`ids`) on one signal, or `None` when they are not
/// all predicates on the same single signal.
fn band_of(
    spec: &Spec,
    requirement: &str,
    ids: &[FormulaId],
    ctx: Context,
    span: Span,
) -> Option<Band> {
    let mut signal = None;
    let mut lo: Option<Limit> = None;
    let mut hi: Option<Limit> = None;
    for &id in ids {
        let Formula::Predicate(p) = &spec.formula(id).kind else {
            return None;
        };
        let (s, bound) = single_signal_bound(&p.expr, p.op, ctx.negated)?;
        if signal.is_some_and(|prev| prev != s) {
            return None;
        }
        signal = Some(s);
        match bound {
            SideBound::Lower(l) => lo = Some(tighter(lo, l, f64::max)),
            SideBound::Upper(l) => hi = Some(tighter(hi, l, f64::min)),
            SideBound::Both(l) => {
                lo = Some(tighter(lo, l, f64::max));
                hi = Some(tighter(hi, l, f64::min));
            }
        }
    }
    Some(Band {
        requirement: requirement.to_owned(),
        signal: signal?,
        lo,
        hi,
        window: ctx.window,
        quantifier: ctx.quantifier,
        alternative: ctx.alternative,
        span,
    })
}

/// The tighter of two limits on the same side (`pick` is `max` for lower bounds).
fn tighter(old: Option<Limit>, new: Limit, pick: fn(f64, f64) -> f64) -> Limit {
    match old {
        Some(o) if pick(o.value, new.value) == o.value && o.value != new.value => o,
        Some(o) if o.value == new.value => Limit {
            value: o.value,
            inclusive: o.inclusive && new.inclusive,
        },
        _ => new,
    }
}

/// Which side a predicate bounds its signal on.
enum SideBound {
    Lower(Limit),
    Upper(Limit),
    Both(Limit),
}

/// `c * s + k  op  0` (negated when `negated`) as a bound on `s`, when it has one signal.
fn single_signal_bound(expr: &Affine, op: CmpOp, negated: bool) -> Option<(SignalId, SideBound)> {
    let [(signal, coef)] = expr.terms.as_slice() else {
        return None;
    };
    if *coef == 0.0 || !coef.is_finite() {
        return None;
    }
    let value = -expr.constant / coef;
    // `expr op 0` with `expr = c s + k`: dividing by a negative `c` flips the comparison.
    let (greater, inclusive) = match op {
        CmpOp::Gt => (true, false),
        CmpOp::Ge => (true, true),
        CmpOp::Lt => (false, false),
        CmpOp::Le => (false, true),
        CmpOp::Eq if negated => return None,
        CmpOp::Eq => {
            return Some((
                *signal,
                SideBound::Both(Limit {
                    value,
                    inclusive: true,
                }),
            ));
        }
    };
    let greater = greater == (*coef > 0.0);
    // `!(s >= v)` is `s < v`: the side flips and inclusiveness flips.
    let (greater, inclusive) = if negated {
        (!greater, !inclusive)
    } else {
        (greater, inclusive)
    };
    let limit = Limit { value, inclusive };
    Some((
        *signal,
        if greater {
            SideBound::Lower(limit)
        } else {
            SideBound::Upper(limit)
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::{CheckOptions, check_source};
    use crate::span::Source;

    fn spec(text: &str) -> Spec {
        let checked = check_source(&Source::new("t.stl", text), &CheckOptions::default());
        checked.spec.expect("spec checks")
    }

    #[test]
    fn warm_water_bands() {
        let s = spec(include_str!("../../specs/warm_water.stl"));
        let y = s.signal_by_name("y").unwrap();
        let u = s.signal_by_name("u").unwrap();
        let on_y = bands_on(&s, y);
        assert_eq!(on_y.len(), 1);
        assert_eq!(on_y[0].requirement, "phi1");
        assert_eq!(
            on_y[0].lo,
            Some(Limit {
                value: 40.0,
                inclusive: true
            })
        );
        assert_eq!(on_y[0].hi, None);
        assert_eq!(
            on_y[0].window,
            Window {
                from: 7,
                to: Bound::End
            }
        );
        let on_u = bands_on(&s, u);
        assert_eq!(on_u.len(), 2);
        assert!(
            on_u.iter()
                .all(|b| b.alternative && b.requirement == "phi2")
        );
        let lims: Vec<(f64, f64)> = on_u
            .iter()
            .map(|b| (b.lo.unwrap().value, b.hi.unwrap().value))
            .collect();
        assert_eq!(lims, vec![(0.001, 0.01), (21.2, 26.5)]);
        assert!(!on_u[0].lo.unwrap().inclusive && on_u[1].lo.unwrap().inclusive);
    }

    #[test]
    fn negation_flips_and_windows_compose() {
        let s = spec(
            "period 1 s; output y : degC in [0, 100];\n\
             spec a = always[2 s, 5 s] !(eventually[1 s, 3 s] (2 * y > 80 degC));\n\
             spec b = historically[0 s, 4 s] (y <= 90 degC);",
        );
        let b = bands(&s);
        assert_eq!(b.len(), 2);
        // !(F (y > 40)) = G (y <= 40) over [2+1, 5+3].
        assert_eq!(b[0].hi.unwrap().value, 40.0);
        assert!(b[0].hi.unwrap().inclusive);
        assert_eq!(b[0].lo, None);
        assert_eq!(b[0].quantifier, Quantifier::Every);
        assert_eq!(
            b[0].window,
            Window {
                from: 3,
                to: Bound::Samples(8)
            }
        );
        assert_eq!(
            b[1].window,
            Window {
                from: 0,
                to: Bound::Samples(0)
            }
        );
    }

    #[test]
    fn multi_signal_predicates_have_no_band() {
        let s = spec(
            "period 1 s; output a : degC in [0, 1]; output b : degC in [0, 1];\n\
             spec s = always[0 s, 3 s] (a - b <= 0.5 degC && a >= 0.1 degC);",
        );
        let b = bands(&s);
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].lo.unwrap().value, 0.1);
        assert_eq!(b[0].quantifier, Quantifier::Every);
    }
}
