//! The two value domains the evaluator runs in: quantitative robustness (`f64` with `min`,
//! `max`, `-`) and Boolean satisfaction (`bool` with `&&`, `||`, `!`). One generic evaluator
//! serves both, so the two semantics cannot drift apart.

use crate::hir::CmpOp;

/// How `p <-> q` is scored. The Boolean meaning (`sat(p) == sat(q)`) is the same for both.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum IffSemantics {
    /// RTAMT's `-|p - q|`: never positive, so a satisfied equivalence (`p = 1, q = 2`, both
    /// true) can get a negative robustness. The default, because RTAMT users expect it.
    #[default]
    Rtamt,
    /// `min(max(-p, q), max(p, -q))`, i.e. `(p -> q) && (q -> p)`: positive exactly when the
    /// equivalence holds robustly, so its sign agrees with satisfaction like every other
    /// operator.
    Sound,
}

/// A lattice with negation in which formulas are evaluated.
pub(crate) trait Domain: Copy + PartialEq + std::fmt::Debug {
    /// Identity of [`Domain::meet`]: the value of an empty `always` (`+inf` / `true`).
    const TOP: Self;
    /// Identity of [`Domain::join`]: the value of an empty `eventually` (`-inf` / `false`).
    const BOTTOM: Self;
    /// Conjunction: `min` / `&&`.
    fn meet(self, other: Self) -> Self;
    /// Disjunction: `max` / `||`.
    fn join(self, other: Self) -> Self;
    /// Negation: `-` / `!`.
    fn neg(self) -> Self;
    /// The value of `expr op 0` for `expr = lhs - rhs`.
    fn predicate(expr: f64, op: CmpOp) -> Self;
    /// The value of `p <-> q`.
    fn iff(self, other: Self, mode: IffSemantics) -> Self;
}

impl Domain for f64 {
    const TOP: f64 = f64::INFINITY;
    const BOTTOM: f64 = f64::NEG_INFINITY;

    // INVARIANT: no NaN reaches the evaluator (traces are finite, predicates are checked, iff
    // avoids `inf - inf`), so a plain comparison is `min`; it compiles to one `minsd`/`minpd`
    // where `f64::min` would add NaN handling to the hot loops.
    #[inline(always)]
    fn meet(self, other: f64) -> f64 {
        if other < self { other } else { self }
    }

    #[inline(always)]
    fn join(self, other: f64) -> f64 {
        if other > self { other } else { self }
    }

    #[inline(always)]
    fn neg(self) -> f64 {
        -self
    }

    #[inline(always)]
    fn predicate(expr: f64, op: CmpOp) -> f64 {
        match op {
            CmpOp::Ge | CmpOp::Gt => expr,
            CmpOp::Le | CmpOp::Lt => -expr,
            CmpOp::Eq => -expr.abs(),
        }
    }

    #[inline]
    fn iff(self, other: f64, mode: IffSemantics) -> f64 {
        match mode {
            // `p == q` first: `inf - inf` would be NaN; equal values are a perfect match.
            IffSemantics::Rtamt if self == other => 0.0,
            IffSemantics::Rtamt => -(self - other).abs(),
            IffSemantics::Sound => self.neg().join(other).meet(self.join(other.neg())),
        }
    }
}

impl Domain for bool {
    const TOP: bool = true;
    const BOTTOM: bool = false;

    #[inline(always)]
    fn meet(self, other: bool) -> bool {
        self & other
    }

    #[inline(always)]
    fn join(self, other: bool) -> bool {
        self | other
    }

    #[inline(always)]
    fn neg(self) -> bool {
        !self
    }

    #[inline(always)]
    fn predicate(expr: f64, op: CmpOp) -> bool {
        match op {
            CmpOp::Ge => expr >= 0.0,
            CmpOp::Gt => expr > 0.0,
            CmpOp::Le => expr <= 0.0,
            CmpOp::Lt => expr < 0.0,
            CmpOp::Eq => expr == 0.0,
        }
    }

    #[inline]
    fn iff(self, other: bool, _mode: IffSemantics) -> bool {
        self == other
    }
}
