//! The plant as data: a vector field `dx/dt = f(x, u, w)` given by polynomial terms
//! (coefficient times a monomial over the states, the inputs and the disturbances) or by
//! compiled expressions (`form = "expr"`, `expr/`), with the names and units of every
//! quantity and linear output maps `y_i = c_i . x + d_i . u`.
//!
//! Variables are ordered `v = (x_1, .., x_n, u_1, .., u_m, w_1, .., w_p)`; the paper's
//! presets have `m = p = 1`, which is the order `(x, u, w)` they were written in.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};

use super::error::PlantError;
use super::expr::ExprField;

/// A named physical quantity: a state, an input, a disturbance or an output.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Name used in files and traces (`x5`, `u`).
    pub name: String,
    /// Unit (`degC`, `kW`).
    pub unit: String,
    /// What it is, for people.
    pub description: String,
    /// The values the quantity can physically take, `[lo, hi]` in its unit (a heat pump's
    /// power from off to rated, water temperatures below boiling), or `None` when the file
    /// declares none. Inputs and disturbances out of it are refused at every step, a state
    /// out of it by [`Plant::check_state`]: the equations mean nothing there.
    pub range: Option<[f64; 2]>,
}

/// Slack, relative to the width of a declared range (or to 1 for a point range), within which
/// a value still counts as inside it: a solver's input sits on its bound only up to its own
/// feasibility tolerance (about 1e-9 of the bound's scale).
pub const RANGE_TOLERANCE: f64 = 1e-6;

/// Whether `value` lies in `range`, within [`RANGE_TOLERANCE`].
fn in_range(value: f64, [lo, hi]: [f64; 2]) -> bool {
    let slack = RANGE_TOLERANCE * (hi - lo).max(1.0);
    value >= lo - slack && value <= hi + slack
}

/// One output map `y = sum_i coefficients[i] * x_i + sum_j feedthrough[j] * u_j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// The output as a quantity.
    pub variable: Variable,
    /// One weight per state.
    pub coefficients: Vec<f64>,
    /// One weight per input (the `D` row of an LTI plant); empty when the output does not
    /// depend on the inputs directly (every polynomial preset).
    pub feedthrough: Vec<f64>,
}

impl Output {
    /// `c . x`, the part of the output carried by the state.
    pub(crate) fn of_state(&self, x: &[f64]) -> f64 {
        self.coefficients.iter().zip(x).map(|(c, xi)| c * xi).sum()
    }

    /// `d . u`, the part carried by the inputs directly (0 without feedthrough).
    pub(crate) fn of_inputs(&self, u: &[f64]) -> f64 {
        self.feedthrough.iter().zip(u).map(|(d, uj)| d * uj).sum()
    }
}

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

/// The vector field of a plant.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Field {
    /// Polynomial terms (the polynomial and LTI forms).
    Polynomial(Compiled),
    /// Compiled expressions (`form = "expr"`).
    Expr(Arc<ExprField>),
}

/// A plant: states, inputs, disturbances, outputs and the vector field.
///
/// Build one with [`Plant::preset`], [`Plant::load`] or [`Plant::from_toml_str`] (a
/// polynomial, an LTI or an expression plant file, docs/plant.md), or [`Plant::with_signals`]; integrate it
/// with [`Plant::step`] (one input and one disturbance) or [`Plant::step_signals`] (any
/// number).
#[derive(Clone, Debug, PartialEq)]
pub struct Plant {
    pub(crate) name: String,
    pub(crate) description: String,
    pub(crate) states: Vec<Variable>,
    // INVARIANT: `inputs` and `outputs` are not empty (checked by `Plant::with_signals`), so
    // the single-signal accessors always have a first element. A plant may have no
    // disturbance.
    pub(crate) inputs: Vec<Variable>,
    pub(crate) disturbances: Vec<Variable>,
    pub(crate) outputs: Vec<Output>,
    /// The polynomial terms; empty for an expression plant.
    pub(crate) terms: Vec<Term>,
    pub(crate) field: Field,
}

/// The Jacobians of `f` at one point.
#[derive(Clone, Debug, PartialEq)]
pub struct Jacobian {
    /// df/dx, `n x n`.
    pub x: DMatrix<f64>,
    /// df/du for the first input, length `n`.
    pub u: DVector<f64>,
    /// df/dw for the first disturbance, length `n` (zeros for a plant without one).
    pub w: DVector<f64>,
    /// df/du for every input, `n x m` (column `j` is input `j`).
    pub inputs: DMatrix<f64>,
    /// df/dw for every disturbance, `n x p`.
    pub disturbances: DMatrix<f64>,
}

/// The first element of a list the constructor checked to be non-empty.
fn first<T>(items: &[T]) -> &T {
    #[cfg_attr(
        not(test),
        expect(
            clippy::indexing_slicing,
            reason = "INVARIANT: `Plant::with_signals` rejects empty input and output lists"
        )
    )]
    &items[0]
}

impl Plant {
    /// Builds a single-input, single-disturbance, single-output plant from its parts (the
    /// paper's form); see [`Plant::with_signals`].
    pub fn new(
        name: String,
        description: String,
        states: Vec<Variable>,
        input: Variable,
        disturbance: Variable,
        output: Output,
        terms: Vec<Term>,
    ) -> Result<Plant, PlantError> {
        Plant::with_signals(
            name,
            description,
            states,
            vec![input],
            vec![disturbance],
            vec![output],
            terms,
        )
    }

    /// Builds a plant from its parts: `terms` must refer to rows `< states.len()` and have
    /// exponent vectors of length `n + m + p` (states, inputs, disturbances); every output
    /// has one weight per state and no or one feedthrough weight per input (checked). At
    /// least one input, one disturbance and one output are required.
    pub fn with_signals(
        name: String,
        description: String,
        states: Vec<Variable>,
        inputs: Vec<Variable>,
        disturbances: Vec<Variable>,
        outputs: Vec<Output>,
        terms: Vec<Term>,
    ) -> Result<Plant, PlantError> {
        let n = states.len();
        if n == 0 {
            return Err(PlantError::NoStates);
        }
        for (list, what) in [(inputs.is_empty(), "input"), (outputs.is_empty(), "output")] {
            if list {
                return Err(PlantError::NoSignal { what });
            }
        }
        let kinds = states
            .iter()
            .map(|v| ("state", v))
            .chain(inputs.iter().map(|v| ("input", v)))
            .chain(disturbances.iter().map(|v| ("disturbance", v)))
            .chain(outputs.iter().map(|o| ("output", &o.variable)));
        for (kind, v) in kinds {
            if let Some(help) = crate::check::units::file_unit_problem(&v.unit) {
                return Err(PlantError::UnknownUnit {
                    kind,
                    name: v.name.clone(),
                    unit: v.unit.clone(),
                    help,
                });
            }
        }
        for v in states.iter().chain(&inputs).chain(&disturbances) {
            if let Some([lo, hi]) = v.range
                && !(lo.is_finite() && hi.is_finite() && lo <= hi)
            {
                return Err(PlantError::BadRange {
                    name: v.name.clone(),
                    lo,
                    hi,
                });
            }
        }
        let vars = n + inputs.len() + disturbances.len();
        for output in &outputs {
            if output.coefficients.len() != n {
                return Err(PlantError::StateLength {
                    expected: n,
                    got: output.coefficients.len(),
                });
            }
            if !output.feedthrough.is_empty() && output.feedthrough.len() != inputs.len() {
                return Err(PlantError::InputLength {
                    what: "feedthrough weights",
                    expected: inputs.len(),
                    got: output.feedthrough.len(),
                });
            }
        }
        for t in &terms {
            if t.row >= n || t.exponents.len() != vars {
                return Err(PlantError::StateLength {
                    expected: vars,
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
        let field = Field::Polynomial(Compiled::new(n, &terms));
        Ok(Plant {
            name,
            description,
            states,
            inputs,
            disturbances,
            outputs,
            terms,
            field,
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

    /// The input `u` of a single-input plant (the first input otherwise).
    pub fn input(&self) -> &Variable {
        first(&self.inputs)
    }

    /// The inputs `u_1, .., u_m`, in order.
    pub fn inputs(&self) -> &[Variable] {
        &self.inputs
    }

    /// The disturbance `w` of a single-disturbance plant (the first one otherwise), if the
    /// plant has one.
    pub fn disturbance(&self) -> Option<&Variable> {
        self.disturbances.first()
    }

    /// The disturbances `w_1, .., w_p`, in order.
    pub fn disturbances(&self) -> &[Variable] {
        &self.disturbances
    }

    /// The output map of a single-output plant (the first output otherwise).
    pub fn output(&self) -> &Output {
        first(&self.outputs)
    }

    /// The output maps, in order.
    pub fn outputs(&self) -> &[Output] {
        &self.outputs
    }

    /// Whether some output depends on the inputs directly (`D != 0`); then
    /// [`Plant::output_of`] is only the state part and [`Plant::outputs_of`] needs `u`.
    pub fn has_feedthrough(&self) -> bool {
        self.outputs
            .iter()
            .any(|o| o.feedthrough.iter().any(|d| *d != 0.0))
    }

    /// The terms of the vector field: empty for an expression plant (`form = "expr"`), whose
    /// field is not polynomial.
    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    /// The (first) output `y = c . x` of a state: exact for plants without feedthrough.
    pub fn output_of(&self, x: &[f64]) -> f64 {
        self.output().of_state(x)
    }

    /// Every output `y_i = c_i . x + d_i . u` at a state and input.
    pub fn outputs_of(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        self.outputs
            .iter()
            .map(|o| o.of_state(x) + o.of_inputs(u))
            .collect()
    }

    /// Checks a state, input and disturbance and packs them into `v = (x, u, w)`.
    pub(crate) fn pack(&self, x: &[f64], u: f64, w: f64) -> Result<Vec<f64>, PlantError> {
        self.pack_signals(x, &[u], &[w])
    }

    /// Checks a state, inputs and disturbances (lengths, finiteness) and packs them into
    /// `v = (x, u, w)`.
    pub(crate) fn pack_signals(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
    ) -> Result<Vec<f64>, PlantError> {
        if x.len() != self.dim() {
            return Err(PlantError::StateLength {
                expected: self.dim(),
                got: x.len(),
            });
        }
        if u.len() != self.inputs.len() {
            return Err(PlantError::InputLength {
                what: "inputs",
                expected: self.inputs.len(),
                got: u.len(),
            });
        }
        if w.len() != self.disturbances.len() {
            return Err(PlantError::InputLength {
                what: "disturbances",
                expected: self.disturbances.len(),
                got: w.len(),
            });
        }
        let names = self
            .states
            .iter()
            .chain(&self.inputs)
            .chain(&self.disturbances)
            .map(|s| s.name.as_str());
        let mut v = Vec::with_capacity(x.len() + u.len() + w.len());
        for (value, name) in x.iter().chain(u).chain(w).copied().zip(names) {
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

    /// Checks inputs and disturbances against their declared ranges (see
    /// [`Variable::range`]).
    pub(crate) fn check_signal_ranges(&self, u: &[f64], w: &[f64]) -> Result<(), PlantError> {
        let inputs = self.inputs.iter().zip(u).map(|(v, x)| ("input", v, *x));
        let disturbances = self
            .disturbances
            .iter()
            .zip(w)
            .map(|(v, x)| ("disturbance", v, *x));
        out_of_range(inputs.chain(disturbances))
    }

    /// Checks a state (an initial state, a measured one) against the states' declared
    /// ranges: a plant started at 1e6 degC is not a warm-water supply.
    ///
    /// Errors: [`PlantError::OutOfRange`] naming the first state outside its range,
    /// [`PlantError::StateLength`] for a wrong length.
    pub fn check_state(&self, x: &[f64]) -> Result<(), PlantError> {
        if x.len() != self.dim() {
            return Err(PlantError::StateLength {
                expected: self.dim(),
                got: x.len(),
            });
        }
        out_of_range(self.states.iter().zip(x).map(|(v, x)| ("state", v, *x)))
    }

    /// `f(x, u, w)`, the time derivative of the state (state units per second).
    pub fn rhs(&self, x: &[f64], u: f64, w: f64) -> Result<Vec<f64>, PlantError> {
        self.rhs_signals(x, &[u], &[w])
    }

    /// `f(x, u, w)` for any number of inputs and disturbances.
    pub fn rhs_signals(&self, x: &[f64], u: &[f64], w: &[f64]) -> Result<Vec<f64>, PlantError> {
        self.pack_signals(x, u, w)?;
        let mut out = vec![0.0; self.dim()];
        match &self.field {
            Field::Polynomial(c) => c.rhs_split(x, u, w, &mut out),
            Field::Expr(e) => e.rhs(x, u, w, &mut out).map_err(|f| e.error(f, None))?,
        }
        Ok(out)
    }

    /// The Jacobians of `f` with respect to `x`, `u` and `w` at one point (exact: the
    /// derivatives of the polynomial terms, or of the expressions by automatic
    /// differentiation).
    pub fn jacobian(&self, x: &[f64], u: f64, w: f64) -> Result<Jacobian, PlantError> {
        self.jacobian_signals(x, &[u], &[w])
    }

    /// [`Plant::jacobian`] for any number of inputs and disturbances.
    pub fn jacobian_signals(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
    ) -> Result<Jacobian, PlantError> {
        let v = self.pack_signals(x, u, w)?;
        let (n, m) = (self.dim(), u.len());
        let full = match &self.field {
            Field::Polynomial(c) => c.jacobian_full(&v),
            Field::Expr(e) => e.jacobian_full(x, u, w).map_err(|f| e.error(f, None))?,
        };
        Ok(Jacobian {
            x: full.columns(0, n).into_owned(),
            u: full.column(n).into_owned(),
            w: if w.is_empty() {
                DVector::zeros(n)
            } else {
                full.column(n + m).into_owned()
            },
            inputs: full.columns(n, m).into_owned(),
            disturbances: full.columns(n + m, w.len()).into_owned(),
        })
    }
}

/// The first `(kind, variable, value)` whose value lies outside the variable's range.
fn out_of_range<'a>(
    values: impl Iterator<Item = (&'static str, &'a Variable, f64)>,
) -> Result<(), PlantError> {
    for (kind, variable, value) in values {
        if let Some(range) = variable.range
            && !in_range(value, range)
        {
            return Err(PlantError::OutOfRange {
                kind,
                name: variable.name.clone(),
                value,
                unit: variable.unit.clone(),
                lo: range[0],
                hi: range[1],
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
