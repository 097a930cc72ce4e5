//! The polynomial vector field of the polynomial and LTI plant forms: terms `coefficient *
//! monomial` over `v = (x, u, w)`, compiled once into the right-hand side and its Jacobian
//! (with a fast path for the common low-degree terms).

use nalgebra::DMatrix;

/// One term `coefficient * prod_j v_j^exponents[j]` of the equation of state `row`, where
/// `v = (x_1, .., x_n, u_1, .., u_m, w_1, .., w_p)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// Index of the state whose derivative this term adds to.
    pub row: usize,
    /// The coefficient (unit: the state's unit per second over the monomial's unit).
    pub coefficient: f64,
    /// Exponents over `(x_1, .., x_n, u_1, .., u_m, w_1, .., w_p)`: length `n + m + p`.
    pub exponents: Vec<u32>,
    /// The coefficient's name in the source (`a17`), if any.
    pub label: Option<String>,
}

/// The largest power a term may raise a variable to. Polynomial plant models use small powers
/// (the presets at most 1); a temperature in kelvin (~300) to the 32nd is already ~1e79, so a
/// larger power overflows `f64` for ordinary values. The limit also keeps every power exact
/// as the `i32` that [`f64::powi`] takes.
pub const MAX_POWER: u32 = 32;

/// `x^p` by the square-and-multiply of `f64::powi` (compiler-builtins' `__powidf2`), the same
/// products in the same order and so the same bits, inlined: `powi` with an exponent known
/// only at run time is a library call, and at 10^5 transitions the calls were most of the
/// lifting of a polynomial Koopman dictionary; the plants' small powers were multiplied out
/// for the same reason.
#[inline]
pub(crate) fn power(mut x: f64, mut p: u32) -> f64 {
    let mut result = 1.0;
    loop {
        if p & 1 == 1 {
            result *= x;
        }
        p >>= 1;
        if p == 0 {
            return result;
        }
        x *= x;
    }
}

/// A monomial in sparse form: `(variable index, power)` pairs with nonzero powers.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Monomial {
    factors: Vec<(usize, u32)>,
}

impl Monomial {
    /// The monomial `prod_j v_j^exponents[j]` (zero exponents are dropped).
    pub(crate) fn from_exponents(exponents: &[u32]) -> Self {
        Monomial {
            factors: exponents
                .iter()
                .enumerate()
                .filter(|(_, p)| **p > 0)
                .map(|(j, p)| (j, *p))
                .collect(),
        }
    }

    /// The value at `v`; a variable missing from `v` counts as zero (never happens for
    /// monomials built by [`Plant`], whose indices are checked at load time).
    pub(crate) fn eval(&self, v: &[f64]) -> f64 {
        self.factors.iter().fold(1.0, |acc, &(j, p)| {
            acc * power(v.get(j).copied().unwrap_or(0.0), p)
        })
    }

    /// The value at `v = (x, u, w)` given as three slices; an index beyond them counts as
    /// zero (never happens for monomials built by [`Plant`]).
    pub(crate) fn eval_split(&self, x: &[f64], u: &[f64], w: &[f64]) -> f64 {
        let (n, m) = (x.len(), u.len());
        self.factors.iter().fold(1.0, |acc, &(j, p)| {
            let value = match j.checked_sub(n) {
                None => x.get(j),
                Some(k) if k < m => u.get(k),
                Some(k) => w.get(k - m),
            };
            acc * power(value.copied().unwrap_or(0.0), p)
        })
    }

    /// The partial derivative with respect to variable `var`: `(factor, monomial)`.
    fn derivative(&self, var: usize) -> Option<(f64, Monomial)> {
        let &(_, p) = self.factors.iter().find(|(j, _)| *j == var)?;
        let factors = self
            .factors
            .iter()
            .filter_map(|&(j, q)| {
                if j != var {
                    Some((j, q))
                } else if q > 1 {
                    Some((j, q - 1))
                } else {
                    None
                }
            })
            .collect();
        Some((f64::from(p), Monomial { factors }))
    }
}

/// A term ready to evaluate: destination row, (derivative) column, coefficient, monomial.
#[derive(Clone, Debug, PartialEq)]
struct CompiledTerm {
    row: usize,
    col: usize,
    coefficient: f64,
    monomial: Monomial,
}

/// Size of the stack table of powers used by the fast right-hand side: entry 0 is 1, then
/// `v_j^p` for every variable `j` of `(x, u, w)` and `p = 1..=max_power`. 64 entries hold
/// 21 variables to the cube (63 to the first power); larger plants take the general path.
const POWER_TABLE: usize = 64;
/// Factors per term in the fast right-hand side (unused slots point at the entry 1). Two
/// cover every term of the warm-water model (`x3^2 x4` is the table entries `x3^2` and
/// `x4`); a plant with a term of more distinct variables takes the general path.
const FAST_FACTORS: usize = 2;

/// A term of the fast right-hand side: row, coefficient and `FAST_FACTORS` indices into the
/// table of powers.
#[derive(Clone, Debug, PartialEq)]
struct FastTerm {
    row: usize,
    coefficient: f64,
    factors: [usize; FAST_FACTORS],
}

/// The right-hand side as products of table entries: the integrator's hot path (about three
/// quarters of the CPU time of a fit went into the general evaluation).
#[derive(Clone, Debug, PartialEq)]
struct Fast {
    max_power: u32,
    terms: Vec<FastTerm>,
}

impl Fast {
    fn new(vars: usize, terms: &[CompiledTerm]) -> Option<Fast> {
        let max_power = terms
            .iter()
            .flat_map(|t| t.monomial.factors.iter().map(|(_, p)| *p))
            .max()
            .unwrap_or(1)
            .max(1);
        if 1 + vars * (max_power as usize) > POWER_TABLE {
            return None;
        }
        let mut sorted: Vec<&CompiledTerm> = terms.iter().collect();
        // By row, so that `rhs` accumulates each row in a register.
        sorted.sort_by_key(|t| t.row);
        let fast = sorted
            .into_iter()
            .map(|t| {
                if t.monomial.factors.len() > FAST_FACTORS {
                    return None;
                }
                let mut factors = [0usize; FAST_FACTORS];
                for (slot, &(j, p)) in factors.iter_mut().zip(&t.monomial.factors) {
                    *slot = 1 + j * (max_power as usize) + (p as usize - 1);
                }
                Some(FastTerm {
                    row: t.row,
                    coefficient: t.coefficient,
                    factors,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Fast {
            max_power,
            terms: fast,
        })
    }

    fn rhs(&self, x: &[f64], u: &[f64], w: &[f64], out: &mut [f64]) {
        let mut table = [1.0_f64; POWER_TABLE];
        let mut slots = table.iter_mut().skip(1);
        for v in x.iter().chain(u).chain(w).copied() {
            let mut power = v;
            for _ in 0..self.max_power {
                if let Some(slot) = slots.next() {
                    *slot = power;
                }
                power *= v;
            }
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        // INVARIANT: terms are sorted by row (see `new`).
        let mut row = usize::MAX;
        let mut acc = 0.0;
        for t in &self.terms {
            if t.row != row {
                if let Some(o) = out.get_mut(row) {
                    *o = acc;
                }
                row = t.row;
                acc = 0.0;
            }
            acc += t.factors.iter().fold(t.coefficient, |a, &k| {
                a * table.get(k).copied().unwrap_or(1.0)
            });
        }
        if let Some(o) = out.get_mut(row) {
            *o = acc;
        }
    }
}

/// The vector field and its Jacobians in evaluation-ready form.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Compiled {
    n: usize,
    /// Number of variables `n + m + p` (the length of every exponent vector).
    vars: usize,
    rhs: Vec<CompiledTerm>,
    /// The fast form of `rhs`, when the plant is small enough.
    fast: Option<Fast>,
    /// Terms of df/dv_j for every variable j of `(x, u, w)`, column = j.
    /// (The number of inputs and disturbances is not needed here: the evaluation takes
    /// `u` and `w` as slices and indexes `v` through them.)
    jac: Vec<CompiledTerm>,
}

impl Compiled {
    /// Compiles the `n`-state vector field given by `terms` and its Jacobians. The number of
    /// variables is the length of the terms' exponent vectors (equal for all of them, as
    /// [`Plant::new`] checks); a plant without terms has no Jacobian entries either.
    pub(crate) fn new(n: usize, terms: &[Term]) -> Self {
        let vars = terms.iter().map(|t| t.exponents.len()).max().unwrap_or(n);
        let rhs: Vec<CompiledTerm> = terms
            .iter()
            .map(|t| CompiledTerm {
                row: t.row,
                col: 0,
                coefficient: t.coefficient,
                monomial: Monomial::from_exponents(&t.exponents),
            })
            .collect();
        let jac = rhs
            .iter()
            .flat_map(|t| {
                (0..vars).filter_map(move |j| {
                    t.monomial.derivative(j).map(|(p, m)| CompiledTerm {
                        row: t.row,
                        col: j,
                        coefficient: t.coefficient * p,
                        monomial: m,
                    })
                })
            })
            .collect();
        let fast = Fast::new(vars, &rhs);
        Compiled {
            n,
            vars,
            rhs,
            fast,
            jac,
        }
    }

    /// `out = f(x, u, w)` without packing (the integrator's hot path).
    pub(crate) fn rhs_split(&self, x: &[f64], u: &[f64], w: &[f64], out: &mut [f64]) {
        if let Some(fast) = &self.fast {
            if x.len() == self.n && x.len() + u.len() + w.len() == self.vars {
                fast.rhs(x, u, w, out);
                return;
            }
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        for t in &self.rhs {
            if let Some(o) = out.get_mut(t.row) {
                *o += t.coefficient * t.monomial.eval_split(x, u, w);
            }
        }
    }

    /// The state Jacobian df/dx in row-major order (`n * n` entries) into `out`.
    pub(crate) fn jacobian_x_row_major(&self, x: &[f64], u: &[f64], w: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for t in self.jac.iter().filter(|t| t.col < self.n) {
            if let Some(o) = out.get_mut(t.row * self.n + t.col) {
                *o += t.coefficient * t.monomial.eval_split(x, u, w);
            }
        }
    }

    /// Gershgorin bound on the spectral radius of df/dx: `max_i sum_j |df_i/dx_j|` (1/s).
    pub(crate) fn spectral_bound(&self, x: &[f64], u: &[f64], w: &[f64]) -> f64 {
        let mut rows = vec![0.0_f64; self.n];
        let mut jac = vec![0.0_f64; self.n * self.n];
        self.jacobian_x_row_major(x, u, w, &mut jac);
        for (k, v) in jac.iter().enumerate() {
            if let Some(r) = rows.get_mut(k / self.n.max(1)) {
                *r += v.abs();
            }
        }
        rows.into_iter().fold(0.0, f64::max)
    }

    /// The full Jacobian df/d(x, u, w): an `n x v.len()` matrix.
    pub(crate) fn jacobian_full(&self, v: &[f64]) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.n, v.len());
        for t in &self.jac {
            if let Some(o) = m.get_mut((t.row, t.col)) {
                *o += t.coefficient * t.monomial.eval(v);
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]

    use super::super::Plant;
    use super::super::model::Field;
    use super::{Compiled, MAX_POWER, power};

    #[test]
    fn the_inlined_power_is_powi_bit_for_bit() {
        // Temperatures, small and negative values, and awkward mantissas.
        let values: [f64; 13] = [
            0.0, -0.0, 1.0, -1.0, 0.1, -2.5, 3.0, 10.0, 23.456_789, 40.0, -17.25, 1e-3, 7e5,
        ];
        for &x in &values {
            for p in 0..=MAX_POWER {
                let exact = x.powi(i32::try_from(p).unwrap_or(i32::MAX));
                assert_eq!(power(x, p).to_bits(), exact.to_bits(), "{x}^{p}");
            }
        }
    }

    #[test]
    fn fast_rhs_equals_general_rhs() {
        for name in ["reconstructed", "table-a", "calibrated"] {
            let p = Plant::preset(name).unwrap();
            let Field::Polynomial(compiled) = &p.field else {
                panic!("{name} is polynomial");
            };
            assert!(compiled.fast.is_some());
            let x = [12.0, 17.5, 33.0, 21.0, 39.5, 10.5];
            let (mut fast, mut general) = ([0.0; 6], [0.0; 6]);
            compiled.rhs_split(&x, &[23.0], &[11.0], &mut fast);
            let general_only = Compiled {
                fast: None,
                ..compiled.clone()
            };
            general_only.rhs_split(&x, &[23.0], &[11.0], &mut general);
            for (a, b) in fast.iter().zip(&general) {
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                    "{name}: {a} vs {b}"
                );
            }
        }
    }
}
