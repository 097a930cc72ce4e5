//! The plant as data: a polynomial vector field `dx/dt = f(x, u, w)` given by terms
//! (coefficient times a monomial over the states, the input and the disturbance), with the
//! names and units of every quantity and a linear output map `y = c . x`.

use nalgebra::{DMatrix, DVector};

use super::error::PlantError;

/// A named physical quantity: a state, the input, the disturbance or the output.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Name used in files and traces (`x5`, `u`).
    pub name: String,
    /// Unit (`degC`, `kW`).
    pub unit: String,
    /// What it is, for people.
    pub description: String,
}

/// The output map `y = sum_i coefficients[i] * x_i`.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// The output as a quantity.
    pub variable: Variable,
    /// One weight per state.
    pub coefficients: Vec<f64>,
}

/// One term `coefficient * prod_j v_j^exponents[j]` of the equation of state `row`, where
/// `v = (x_1, .., x_n, u, w)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// Index of the state whose derivative this term adds to.
    pub row: usize,
    /// The coefficient (unit: the state's unit per second over the monomial's unit).
    pub coefficient: f64,
    /// Exponents over `(x_1, .., x_n, u, w)`: length `n + 2`.
    pub exponents: Vec<u32>,
    /// The coefficient's name in the source (`a17`), if any.
    pub label: Option<String>,
}

/// The largest power a term may raise a variable to. Polynomial plant models use small powers
/// (the presets at most 1); a temperature in kelvin (~300) to the 32nd is already ~1e79, so a
/// larger power overflows `f64` for ordinary values. The limit also keeps every power exact
/// as the `i32` that [`f64::powi`] takes.
pub const MAX_POWER: u32 = 32;

/// `x^p`, with the small powers of polynomial models multiplied out (`powi` is a call).
fn power(x: f64, p: u32) -> f64 {
    match p {
        0 => 1.0,
        1 => x,
        2 => x * x,
        3 => x * x * x,
        // INVARIANT: `Plant::new` rejects powers above `MAX_POWER`, so `p` fits in an `i32`.
        _ => x.powi(i32::try_from(p).unwrap_or(i32::MAX)),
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

    /// The value at `v = (x, u, w)` given as the state slice and the two scalars; an index
    /// beyond them counts as zero (never happens for monomials built by [`Plant`]).
    pub(crate) fn eval_split(&self, x: &[f64], u: f64, w: f64) -> f64 {
        let n = x.len();
        self.factors.iter().fold(1.0, |acc, &(j, p)| {
            let value = match j.checked_sub(n) {
                None => x.get(j).copied().unwrap_or(0.0),
                Some(0) => u,
                Some(1) => w,
                Some(_) => 0.0,
            };
            acc * power(value, p)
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
/// 21 variables to the cube; larger plants take the general path.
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
    fn new(n: usize, terms: &[CompiledTerm]) -> Option<Fast> {
        let max_power = terms
            .iter()
            .flat_map(|t| t.monomial.factors.iter().map(|(_, p)| *p))
            .max()
            .unwrap_or(1)
            .max(1);
        if 1 + (n + 2) * (max_power as usize) > POWER_TABLE {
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

    fn rhs(&self, x: &[f64], u: f64, w: f64, out: &mut [f64]) {
        let mut table = [1.0_f64; POWER_TABLE];
        let mut slots = table.iter_mut().skip(1);
        for v in x.iter().copied().chain([u, w]) {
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
    rhs: Vec<CompiledTerm>,
    /// The fast form of `rhs`, when the plant is small enough.
    fast: Option<Fast>,
    /// Terms of df/dv_j for every variable j of `(x, u, w)`, column = j.
    jac: Vec<CompiledTerm>,
}

impl Compiled {
    /// Compiles the `n`-state vector field given by `terms` and its Jacobians.
    pub(crate) fn new(n: usize, terms: &[Term]) -> Self {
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
                (0..n + 2).filter_map(move |j| {
                    t.monomial.derivative(j).map(|(p, m)| CompiledTerm {
                        row: t.row,
                        col: j,
                        coefficient: t.coefficient * p,
                        monomial: m,
                    })
                })
            })
            .collect();
        let fast = Fast::new(n, &rhs);
        Compiled { n, rhs, fast, jac }
    }

    /// `out = f(x, u, w)` without packing (the integrator's hot path).
    pub(crate) fn rhs_split(&self, x: &[f64], u: f64, w: f64, out: &mut [f64]) {
        if let Some(fast) = &self.fast {
            if x.len() == self.n {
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
    pub(crate) fn jacobian_x_row_major(&self, x: &[f64], u: f64, w: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for t in self.jac.iter().filter(|t| t.col < self.n) {
            if let Some(o) = out.get_mut(t.row * self.n + t.col) {
                *o += t.coefficient * t.monomial.eval_split(x, u, w);
            }
        }
    }

    /// Gershgorin bound on the spectral radius of df/dx: `max_i sum_j |df_i/dx_j|` (1/s).
    pub(crate) fn spectral_bound(&self, x: &[f64], u: f64, w: f64) -> f64 {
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

    /// The full Jacobian df/d(x, u, w): an `n x (n + 2)` matrix.
    pub(crate) fn jacobian_full(&self, v: &[f64]) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(self.n, self.n + 2);
        for t in &self.jac {
            if let Some(o) = m.get_mut((t.row, t.col)) {
                *o += t.coefficient * t.monomial.eval(v);
            }
        }
        m
    }
}

/// A plant: states, input, disturbance, output and the polynomial vector field.
///
/// Build one with [`Plant::preset`], [`Plant::load`] or [`Plant::from_toml_str`]; integrate
/// it with [`Plant::step`].
#[derive(Clone, Debug, PartialEq)]
pub struct Plant {
    pub(crate) name: String,
    pub(crate) description: String,
    pub(crate) states: Vec<Variable>,
    pub(crate) input: Variable,
    pub(crate) disturbance: Variable,
    pub(crate) output: Output,
    pub(crate) terms: Vec<Term>,
    pub(crate) compiled: Compiled,
}

/// The Jacobians of `f` at one point.
#[derive(Clone, Debug, PartialEq)]
pub struct Jacobian {
    /// df/dx, `n x n`.
    pub x: DMatrix<f64>,
    /// df/du, length `n`.
    pub u: DVector<f64>,
    /// df/dw, length `n`.
    pub w: DVector<f64>,
}

impl Plant {
    /// Builds a plant from its parts; `terms` must refer to rows `< states.len()` and have
    /// exponent vectors of length `states.len() + 2` (checked).
    pub fn new(
        name: String,
        description: String,
        states: Vec<Variable>,
        input: Variable,
        disturbance: Variable,
        output: Output,
        terms: Vec<Term>,
    ) -> Result<Plant, PlantError> {
        let n = states.len();
        if n == 0 {
            return Err(PlantError::NoStates);
        }
        if output.coefficients.len() != n {
            return Err(PlantError::StateLength {
                expected: n,
                got: output.coefficients.len(),
            });
        }
        for t in &terms {
            if t.row >= n || t.exponents.len() != n + 2 {
                return Err(PlantError::StateLength {
                    expected: n + 2,
                    got: t.exponents.len(),
                });
            }
            if let Some(&power) = t.exponents.iter().find(|&&p| p > MAX_POWER) {
                return Err(PlantError::PowerTooLarge {
                    power,
                    max: MAX_POWER,
                    equation: states
                        .get(t.row)
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                });
            }
            if !t.coefficient.is_finite() {
                return Err(PlantError::NonFiniteCoefficient {
                    label: t.label.clone().unwrap_or_default(),
                    equation: states
                        .get(t.row)
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                });
            }
        }
        let compiled = Compiled::new(n, &terms);
        Ok(Plant {
            name,
            description,
            states,
            input,
            disturbance,
            output,
            terms,
            compiled,
        })
    }

    /// The plant's name (`reconstructed`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// One line saying what the plant is.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Number of states.
    pub fn dim(&self) -> usize {
        self.states.len()
    }

    /// The states, in order.
    pub fn states(&self) -> &[Variable] {
        &self.states
    }

    /// The (scalar) input `u`.
    pub fn input(&self) -> &Variable {
        &self.input
    }

    /// The (scalar) disturbance `w`.
    pub fn disturbance(&self) -> &Variable {
        &self.disturbance
    }

    /// The output map.
    pub fn output(&self) -> &Output {
        &self.output
    }

    /// The terms of the vector field.
    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    /// The output `y = c . x` of a state.
    pub fn output_of(&self, x: &[f64]) -> f64 {
        self.output
            .coefficients
            .iter()
            .zip(x)
            .map(|(c, xi)| c * xi)
            .sum()
    }

    /// Checks a state, input and disturbance and packs them into `v = (x, u, w)`.
    pub(crate) fn pack(&self, x: &[f64], u: f64, w: f64) -> Result<Vec<f64>, PlantError> {
        if x.len() != self.dim() {
            return Err(PlantError::StateLength {
                expected: self.dim(),
                got: x.len(),
            });
        }
        let names = self
            .states
            .iter()
            .map(|s| s.name.as_str())
            .chain([self.input.name.as_str(), self.disturbance.name.as_str()]);
        let mut v = Vec::with_capacity(self.dim() + 2);
        for (value, name) in x.iter().copied().chain([u, w]).zip(names) {
            if !value.is_finite() {
                return Err(PlantError::NonFiniteInput {
                    what: format!("`{name}`"),
                    value,
                });
            }
            v.push(value);
        }
        Ok(v)
    }

    /// `f(x, u, w)`, the time derivative of the state (state units per second).
    pub fn rhs(&self, x: &[f64], u: f64, w: f64) -> Result<Vec<f64>, PlantError> {
        self.pack(x, u, w)?;
        let mut out = vec![0.0; self.dim()];
        self.compiled.rhs_split(x, u, w, &mut out);
        Ok(out)
    }

    /// The Jacobians of `f` with respect to `x`, `u` and `w` at one point (exact: the
    /// derivatives of the polynomial terms).
    pub fn jacobian(&self, x: &[f64], u: f64, w: f64) -> Result<Jacobian, PlantError> {
        let v = self.pack(x, u, w)?;
        let n = self.dim();
        let full = self.compiled.jacobian_full(&v);
        Ok(Jacobian {
            x: full.columns(0, n).into_owned(),
            u: full.column(n).into_owned(),
            w: full.column(n + 1).into_owned(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_rhs_equals_general_rhs() {
        for name in ["reconstructed", "table-a", "calibrated"] {
            let p = Plant::preset(name).unwrap();
            assert!(p.compiled.fast.is_some());
            let x = [12.0, 17.5, 33.0, 21.0, 39.5, 10.5];
            let (mut fast, mut general) = ([0.0; 6], [0.0; 6]);
            p.compiled.rhs_split(&x, 23.0, 11.0, &mut fast);
            let general_only = Compiled {
                fast: None,
                ..p.compiled.clone()
            };
            general_only.rhs_split(&x, 23.0, 11.0, &mut general);
            for (a, b) in fast.iter().zip(&general) {
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                    "{name}: {a} vs {b}"
                );
            }
        }
    }
}
