//! Values of expressions while checking: real affine forms with a dimension, and formulas.
//!
//! A [`Real`] is kept in base units (s, W, m, °C, K): a signal `u : kW` enters as the term
//! `1000 · u`, so that sums and comparisons across scales need no further conversion. The
//! HIR is built by dividing by the unit of the comparison.

use crate::hir::{FormulaId, SignalId};
use crate::units::{Dim, Resolved};

/// The value of a checked expression.
#[derive(Clone, Debug)]
pub(crate) enum Value {
    /// A real-valued expression.
    Real(Real),
    /// A boolean formula (a node of the HIR arena).
    Formula(FormulaId),
    /// The expression had an error, already reported.
    Poison,
}

/// `Σ coef·signal + constant` in base units.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Real {
    /// Coefficients (base unit per unit of the signal); sorted by signal, merged and
    /// without zeros after [`Real::normalize`].
    pub terms: Vec<(SignalId, f64)>,
    /// Constant, in base units.
    pub constant: f64,
    /// Dimension.
    pub dim: Dim,
    /// The unit to display and compare in (the first unit met), if any.
    pub unit: Option<Resolved>,
    /// A number written without unit (or built only from such numbers): it takes the unit
    /// of whatever it is added to or compared with.
    pub bare: bool,
}

impl Real {
    /// A plain number without unit.
    pub fn bare(value: f64) -> Self {
        Real {
            terms: Vec::new(),
            constant: value,
            dim: Dim::NONE,
            unit: None,
            bare: true,
        }
    }

    /// Whether no signal occurs.
    pub fn is_constant(&self) -> bool {
        self.terms.is_empty()
    }

    /// Scale of the display unit (1 for base or no unit).
    pub fn factor(&self) -> f64 {
        self.unit.as_ref().map_or(1.0, |u| u.factor)
    }

    /// Gives a bare number the dimension and unit of `other` (its digits are read in
    /// `other`'s unit).
    pub fn adopt(&mut self, other: &Real) {
        if self.bare && !other.bare {
            let f = other.factor();
            self.constant *= f;
            for (_, c) in &mut self.terms {
                *c *= f;
            }
            self.dim = other.dim;
            self.unit = other.unit.clone();
            self.bare = false;
        }
    }

    /// `self * k` for a dimensionless constant `k`.
    pub fn scale(mut self, k: f64) -> Self {
        self.constant *= k;
        for (_, c) in &mut self.terms {
            *c *= k;
        }
        self.terms.retain(|(_, c)| *c != 0.0);
        self
    }

    /// `self + sign · other` (same dimension assumed). The terms are left unsorted, so
    /// that a long sum costs linear time; call [`Real::normalize`] before reading them.
    pub fn add(mut self, other: &Real, sign: f64) -> Self {
        self.constant += sign * other.constant;
        self.terms
            .extend(other.terms.iter().map(|&(s, c)| (s, sign * c)));
        if self.unit.is_none() {
            self.unit = other.unit.clone();
        }
        self.bare = self.bare && other.bare;
        self
    }

    /// Sorts the terms by signal, merges duplicates and drops zero coefficients.
    pub fn normalize(&mut self) {
        self.terms.sort_by_key(|(s, _)| *s);
        // In place: each run of one signal is summed in order into its first term.
        self.terms.dedup_by(|(s, c), (first, acc)| {
            let same = *s == *first;
            if same {
                *acc += *c;
            }
            same
        });
        self.terms.retain(|(_, c)| *c != 0.0);
    }

    /// Whether every number in it is finite.
    pub fn is_finite(&self) -> bool {
        self.constant.is_finite() && self.terms.iter().all(|(_, c)| c.is_finite())
    }

    /// How the value is described in unit errors: "power (`kW`)".
    pub fn describe(&self) -> String {
        match &self.unit {
            Some(u) => format!("{} (`{}`)", self.dim, u.symbol),
            None if self.dim.is_none() && self.bare => "a number without unit".to_owned(),
            None if self.dim.is_none() => "a dimensionless value".to_owned(),
            None => self.dim.to_string(),
        }
    }
}
