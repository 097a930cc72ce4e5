//! Horizons of checked formulas (HIR → how far each formula looks ahead and back).
//!
//! A formula evaluated at sample `i` depends on samples `i - past ..= i + future`. With
//! `end` bounds the reach is symbolic: "up to `end` plus k samples".

#[cfg(feature = "cli")]
use std::fmt;

use crate::hir::{Bound, Formula, FormulaId, Interval, Spec};

/// How far a formula reaches in one direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reach {
    /// Whether it reaches the end of the run (future) or its start (past) through an `end`.
    pub end: bool,
    /// Further samples beyond that (or the whole reach, when `end` is false).
    pub samples: u64,
}

impl Reach {
    fn max(self, other: Reach) -> Reach {
        match (self.end, other.end) {
            (true, false) => self,
            (false, true) => other,
            _ => Reach {
                end: self.end,
                samples: self.samples.max(other.samples),
            },
        }
    }

    fn widen(self, iv: Interval) -> Reach {
        match iv.hi {
            Bound::Samples(b) => Reach {
                end: self.end,
                samples: self.samples.saturating_add(u64::from(b)),
            },
            Bound::End => Reach {
                end: true,
                samples: self.samples,
            },
        }
    }
}

/// The reach of a formula in both directions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Horizon {
    /// Samples after the evaluation sample it depends on.
    pub future: Reach,
    /// Samples before it.
    pub past: Reach,
}

/// The horizon of `formula` in `spec` (for many formulas, [`horizons`] is linear).
pub fn horizon(spec: &Spec, formula: FormulaId) -> Horizon {
    horizons_upto(spec, formula.index() + 1)
        .get(formula.index())
        .copied()
        .unwrap_or_default()
}

/// The horizon of every formula node, indexed by [`FormulaId`].
pub fn horizons(spec: &Spec) -> Vec<Horizon> {
    horizons_upto(spec, spec.formulas.len())
}

fn horizons_upto(spec: &Spec, n: usize) -> Vec<Horizon> {
    // INVARIANT: children precede parents in the arena, so one forward pass suffices.
    let mut h: Vec<Horizon> = Vec::with_capacity(n);
    for node in spec.formulas.iter().take(n) {
        let get = |id: FormulaId| h.get(id.index()).copied().unwrap_or_default();
        let both = |a: FormulaId, b: FormulaId| {
            let (x, y) = (get(a), get(b));
            Horizon {
                future: x.future.max(y.future),
                past: x.past.max(y.past),
            }
        };
        let this = match &node.kind {
            Formula::True | Formula::False | Formula::Predicate(_) => Horizon::default(),
            Formula::Not(a) => get(*a),
            Formula::And(xs) | Formula::Or(xs) => xs.iter().fold(Horizon::default(), |acc, x| {
                let y = get(*x);
                Horizon {
                    future: acc.future.max(y.future),
                    past: acc.past.max(y.past),
                }
            }),
            Formula::Implies(a, b) | Formula::Iff(a, b) => both(*a, *b),
            Formula::Always(iv, a) | Formula::Eventually(iv, a) => {
                let x = get(*a);
                Horizon {
                    future: x.future.widen(*iv),
                    past: x.past,
                }
            }
            Formula::Until(iv, a, b) | Formula::Release(iv, a, b) => {
                let x = both(*a, *b);
                Horizon {
                    future: x.future.widen(*iv),
                    past: x.past,
                }
            }
            Formula::Historically(iv, a) | Formula::Once(iv, a) => {
                let x = get(*a);
                Horizon {
                    future: x.future,
                    past: x.past.widen(*iv),
                }
            }
            Formula::Since(iv, a, b) => {
                let x = both(*a, *b);
                Horizon {
                    future: x.future,
                    past: x.past.widen(*iv),
                }
            }
        };
        h.push(this);
    }
    h
}

/// Formats a reach with the period: `end + 600 s (end + 10 samples)` (for `stlc check`).
#[cfg(feature = "cli")]
pub(crate) struct ShowReach {
    /// The reach.
    pub reach: Reach,
    /// The period in seconds.
    pub period_s: f64,
    /// What `end` means in this direction ("end" or "start").
    pub end_word: &'static str,
}

#[cfg(feature = "cli")]
impl fmt::Display for ShowReach {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let secs = crate::text::fmt_num(self.reach.samples as f64 * self.period_s);
        match (self.reach.end, self.reach.samples) {
            (true, 0) => write!(f, "{}", self.end_word),
            (true, n) => write!(f, "{w} + {secs} s ({w} + {n} samples)", w = self.end_word),
            (false, n) => write!(f, "{secs} s ({n} samples)"),
        }
    }
}
