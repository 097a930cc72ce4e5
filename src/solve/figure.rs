//! The figure of a solved trajectory: for a spec whose boxes are over two signals, the path
//! in their plane with the boxes (from the predicates: a conjunction of bounds is a region to
//! be inside, a disjunction of bounds one to stay out of); otherwise one time panel per signal
//! with the thresholds of its single-signal predicates.

#[cfg(feature = "plots")]
use std::path::{Path, PathBuf};

use crate::hir::{CmpOp, Formula, FormulaId, Predicate, SignalId, Spec};
#[cfg(feature = "plots")]
use crate::plot::{self, Panel, Planar, PlanarRegion, PlotError};

#[cfg(feature = "plots")]
use super::Trajectory;

/// A box over two signals and whether the spec wants the trajectory inside it.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    /// The two signals, lower id first.
    pub signals: (SignalId, SignalId),
    /// `(lo, hi)` per signal (the declared range where the spec gives no bound).
    pub bounds: [(f64, f64); 2],
    /// Inside (a conjunction) or outside (a disjunction).
    pub inside: bool,
}

/// `s >= t` (`true`) or `s <= t` (`false`) of a single-signal predicate: signal, threshold.
fn bound(p: &Predicate) -> Option<(SignalId, f64, bool)> {
    let [(s, c)] = p.expr.terms.as_slice() else {
        return None;
    };
    let t = -p.expr.constant / c;
    let lower = match p.op {
        CmpOp::Ge | CmpOp::Gt => *c > 0.0,
        CmpOp::Le | CmpOp::Lt => *c < 0.0,
        CmpOp::Eq => return None,
    };
    Some((*s, t, lower))
}

/// The boxes of `spec`: every `&&` or `||` of bounds on exactly two signals.
pub fn regions(spec: &Spec) -> Vec<Region> {
    let mut out = Vec::new();
    for node in &spec.formulas {
        let (children, inside): (&[FormulaId], bool) = match &node.kind {
            Formula::And(fs) => (fs, true),
            Formula::Or(fs) => (fs, false),
            _ => continue,
        };
        let bounds: Option<Vec<_>> = children
            .iter()
            .map(|&f| match &spec.formula(f).kind {
                Formula::Predicate(p) => bound(p),
                _ => None,
            })
            .collect();
        let Some(bounds) = bounds else { continue };
        let mut signals: Vec<SignalId> = bounds.iter().map(|b| b.0).collect();
        signals.sort();
        signals.dedup();
        let [a, b] = signals.as_slice() else { continue };
        let range = |s: SignalId| {
            spec.signal(s)
                .range
                .map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.lo, r.hi))
        };
        let mut boxed = [range(*a), range(*b)];
        for (s, t, lower) in bounds {
            let Some(slot) = boxed.get_mut(usize::from(s == *b)) else {
                continue;
            };
            // Inside: `s >= t` is the lower edge. Outside: `s >= t` leaves the box at its
            // upper edge.
            if lower == inside {
                slot.0 = t;
            } else {
                slot.1 = t;
            }
        }
        out.push(Region {
            signals: (*a, *b),
            bounds: boxed,
            inside,
        });
    }
    out
}

/// Writes `<stem>.svg` and `<stem>.png`: planar when every box of the spec is over the same
/// two signals, time panels otherwise (the `plots` feature).
#[cfg(feature = "plots")]
pub fn write(
    stem: &Path,
    spec: &Spec,
    t: &Trajectory,
    caption: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    let regions = regions(spec);
    let pair = regions.first().map(|r| r.signals);
    if let Some((a, b)) = pair
        && regions.iter().all(|r| r.signals == (a, b))
    {
        let (sa, sb) = (spec.signal(a), spec.signal(b));
        if let (Some(xs), Some(ys)) = (t.signal(&sa.name), t.signal(&sb.name)) {
            let span = |s: &crate::hir::Signal, v: &[f64]| {
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                        (l.min(x), h.max(x))
                    });
                s.range
                    .map_or(lo - 1.0..hi + 1.0, |r| r.lo.min(lo)..r.hi.max(hi))
            };
            let figure = Planar {
                caption: caption.to_owned(),
                axes: (sa.name.clone(), sb.name.clone()),
                x: span(sa, xs),
                y: span(sb, ys),
                path: xs.iter().copied().zip(ys.iter().copied()).collect(),
                regions: regions
                    .iter()
                    .map(|r| PlanarRegion {
                        bounds: {
                            let [(x0, x1), (y0, y1)] = r.bounds;
                            (x0, x1, y0, y1)
                        },
                        inside: r.inside,
                    })
                    .collect(),
            };
            return plot::write_planar(stem, &figure);
        }
    }
    let thresholds = |id: SignalId| -> Vec<(String, f64)> {
        let mut v: Vec<f64> = spec
            .formulas
            .iter()
            .filter_map(|n| match &n.kind {
                Formula::Predicate(p) => bound(p).filter(|b| b.0 == id).map(|b| b.1),
                _ => None,
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.into_iter().map(|x| (format!("{x}"), x)).collect()
    };
    let panels: Vec<Panel> = t
        .signals
        .iter()
        .filter_map(|(name, _, values)| {
            let id = spec.signal_by_name(name)?;
            Some(Panel {
                caption: name.clone(),
                y_desc: spec.signal(id).unit.clone().unwrap_or_default(),
                series: vec![(
                    name.clone(),
                    t.time_s
                        .iter()
                        .copied()
                        .zip(values.iter().copied())
                        .collect(),
                )],
                levels: thresholds(id),
            })
        })
        .collect();
    plot::write_panels(stem, &panels)
}
