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
pub(crate) use super::polynomial::Compiled;
pub use super::polynomial::{MAX_POWER, Term};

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
/// with [`Plant::step_signals`] (every input and disturbance as a slice).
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
            if let Some(help) = crate::units::file_unit_problem(&v.unit) {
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

    /// The inputs `u_1, .., u_m`, in order.
    pub fn inputs(&self) -> &[Variable] {
        &self.inputs
    }

    /// The disturbances `w_1, .., w_p`, in order.
    pub fn disturbances(&self) -> &[Variable] {
        &self.disturbances
    }

    /// The output maps, in order.
    pub fn outputs(&self) -> &[Output] {
        &self.outputs
    }

    /// Whether some output depends on the inputs directly (`D != 0`); then
    /// [`Plant::outputs_of_state`] is only the state part and [`Plant::outputs_of`] needs `u`.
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

    /// The state part `c_i . x` of every output, in order: the outputs themselves for a plant
    /// without feedthrough ([`Plant::has_feedthrough`]), where no input is needed.
    pub fn outputs_of_state(&self, x: &[f64]) -> Vec<f64> {
        self.outputs.iter().map(|o| o.of_state(x)).collect()
    }

    /// Every output `y_i = c_i . x + d_i . u` at a state and input.
    pub fn outputs_of(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        self.outputs
            .iter()
            .map(|o| o.of_state(x) + o.of_inputs(u))
            .collect()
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

    /// `f(x, u, w)`, the time derivative of the state (state units per second), for any
    /// number of inputs and disturbances.
    pub fn rhs_signals(&self, x: &[f64], u: &[f64], w: &[f64]) -> Result<Vec<f64>, PlantError> {
        self.pack_signals(x, u, w)?;
        let mut out = vec![0.0; self.dim()];
        match &self.field {
            Field::Polynomial(c) => c.rhs_split(x, u, w, &mut out),
            Field::Expr(e) => e.rhs(x, u, w, &mut out).map_err(|f| e.error(f, None))?,
        }
        Ok(out)
    }

    /// The Jacobians of `f` with respect to `x`, `u` and `w` at one point, for any number of
    /// inputs and disturbances (exact: the derivatives of the polynomial terms, or of the
    /// expressions by automatic differentiation).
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
