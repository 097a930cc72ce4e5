//! The derivations of the `reconstructed` and `calibrated` coefficient sets from the printed
//! one: [`Plant`] → [`Plant`] with the ambient losses scaled and the diagonals rebalanced
//! ([`Plant::rebalanced`]), an equation balanced by an ambient term
//! ([`Plant::with_balancing_ambient`]) and equations scaled ([`Plant::with_scaled_equations`]).

use super::error::PlantError;
use super::model::{Compiled, Field, Plant, Term};

/// The ambient scale that maps `table-a` onto `reconstructed` ([`Plant::rebalanced`]): inside
/// the range 10^-6.8..0 where the paper's conclusions hold, a choice rather than a
/// measurement (docs/plant.md).
pub const RECONSTRUCTED_AMBIENT_SCALE: f64 = 1e-8;

/// The factor on every coefficient of the three tank equations of `calibrated` (a tank heat
/// capacity 1 / 0.45 = 2.22 times the printed one). Fitted to the paper's Table 2: with it the
/// first-step feasibility of all 42 cells agrees with the paper (docs/plant.md gives the range
/// of factors that do, and why that agreement is not independent evidence).
pub const CALIBRATED_TANK_FACTOR: f64 = 0.45;

/// The states whose equations [`CALIBRATED_TANK_FACTOR`] scales: the three tank layers.
pub const TANK_STATES: [&str; 3] = ["x3", "x4", "x5"];

/// The heat-pump state, whose printed equation has no ambient term.
pub const HEAT_PUMP_STATE: &str = "x1";

/// The label of the heat pump's ambient term: the first one after Table A1's a1..a42.
pub const HEAT_PUMP_AMBIENT_LABEL: &str = "a43";

/// True when the exponent vector is the single variable `var` to the first power.
fn is_linear_in(exponents: &[u32], var: usize) -> bool {
    exponents
        .iter()
        .enumerate()
        .all(|(j, p)| if j == var { *p == 1 } else { *p == 0 })
}

impl Plant {
    /// The index of the state named `name`, or the error that lists the states.
    fn state_index(&self, name: &str, context: &str) -> Result<usize, PlantError> {
        self.states
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| PlantError::UnknownVariable {
                name: name.to_owned(),
                equation: context.to_owned(),
                known: self
                    .states
                    .iter()
                    .map(|s| format!("`{}`", s.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The same plant with other terms (recompiled). An expression plant has no terms, and
    /// keeps its field.
    fn with_terms(&self, terms: Vec<Term>) -> Plant {
        let mut out = self.clone();
        if matches!(out.field, Field::Polynomial(_)) {
            out.field = Field::Polynomial(Compiled::new(self.dim(), &terms));
        }
        out.terms = terms;
        out
    }

    /// Scales every ambient-loss term (a term linear in the disturbance `w` alone) by
    /// `ambient_scale`, then sets the diagonal term of each such row (the term linear in that
    /// row's own state) to minus the sum of the row's other linear terms in the states and
    /// `w`. Rows without an ambient-loss term are unchanged.
    ///
    /// With `ambient_scale = 1e-8` ([`RECONSTRUCTED_AMBIENT_SCALE`]) this maps `table-a` onto
    /// `reconstructed`: the printed diagonals are, to two significant figures, exactly these
    /// sums (docs/plant.md), so the rows keep the structure "heat flows in from neighbours
    /// and out by the same amount" while the losses to the ambient become small.
    pub fn rebalanced(&self, ambient_scale: f64) -> Plant {
        let n = self.dim();
        let w_index = n + 1;
        let mut terms = self.terms.clone();
        for row in 0..n {
            let has_ambient = terms
                .iter()
                .any(|t| t.row == row && is_linear_in(&t.exponents, w_index));
            if !has_ambient {
                continue;
            }
            for t in terms.iter_mut() {
                if t.row == row && is_linear_in(&t.exponents, w_index) {
                    t.coefficient *= ambient_scale;
                }
            }
            // Linear in one state (other than the row's own) or in w: the flows into the row.
            let inflow: f64 = terms
                .iter()
                .filter(|t| {
                    t.row == row
                        && !is_linear_in(&t.exponents, row)
                        && ((0..n).any(|j| is_linear_in(&t.exponents, j))
                            || is_linear_in(&t.exponents, w_index))
                })
                .map(|t| t.coefficient)
                .sum();
            for t in terms.iter_mut() {
                if t.row == row && is_linear_in(&t.exponents, row) {
                    t.coefficient = -inflow;
                }
            }
        }
        self.with_terms(terms)
    }

    /// Gives the equation of `state` the ambient term `a w` that balances it: `a` is minus the
    /// sum of the row's terms linear in one state (its diagonal included), so that with the
    /// input and the nonlinear terms at zero, `x = w` in every component is the row's rest
    /// state. An existing ambient term is replaced (so a balanced row is unchanged); a new one
    /// is appended after the row's last term with the label `label`.
    ///
    /// For the heat pump of the warm-water model ([`HEAT_PUMP_STATE`],
    /// [`HEAT_PUMP_AMBIENT_LABEL`]) this adds `a43 w` with `a43 = -(a1 + a2)`, the term the
    /// printed equation lacks while the five others have theirs (docs/plant.md).
    pub fn with_balancing_ambient(&self, state: &str, label: &str) -> Result<Plant, PlantError> {
        let n = self.dim();
        let w_index = n + 1;
        let row = self.state_index(state, "ambient balance")?;
        let coefficient = -self
            .terms
            .iter()
            .filter(|t| t.row == row && (0..n).any(|j| is_linear_in(&t.exponents, j)))
            .map(|t| t.coefficient)
            .sum::<f64>();
        let mut terms = self.terms.clone();
        let existing = terms
            .iter_mut()
            .find(|t| t.row == row && is_linear_in(&t.exponents, w_index));
        match existing {
            Some(t) => t.coefficient = coefficient,
            None => {
                let mut exponents = vec![0u32; n + 2];
                if let Some(e) = exponents.get_mut(w_index) {
                    *e = 1;
                }
                let at = terms
                    .iter()
                    .rposition(|t| t.row == row)
                    .map_or(terms.len(), |i| i + 1);
                terms.insert(
                    at,
                    Term {
                        row,
                        coefficient,
                        exponents,
                        label: Some(label.to_owned()),
                    },
                );
            }
        }
        Ok(self.with_terms(terms))
    }

    /// Multiplies every coefficient of the equations of `states` by `factor`: for an energy
    /// balance `C dT/dt = sum of heat flows`, the same flows into a heat capacity `C / factor`.
    /// A balanced row stays balanced.
    pub fn with_scaled_equations(&self, states: &[&str], factor: f64) -> Result<Plant, PlantError> {
        let rows = states
            .iter()
            .map(|s| self.state_index(s, "scaled equations"))
            .collect::<Result<Vec<_>, _>>()?;
        let mut terms = self.terms.clone();
        for t in terms.iter_mut().filter(|t| rows.contains(&t.row)) {
            t.coefficient *= factor;
        }
        Ok(self.with_terms(terms))
    }

    /// The `calibrated` coefficient set from the printed one (`table-a`): [`Plant::rebalanced`]
    /// by [`RECONSTRUCTED_AMBIENT_SCALE`] (that is `reconstructed`), the heat pump balanced by
    /// its ambient term `a43 w` ([`Plant::with_balancing_ambient`]), then every coefficient of
    /// the tank equations ([`TANK_STATES`]) times `tank_factor` ([`CALIBRATED_TANK_FACTOR`] for
    /// the preset). Fails only on a plant without the warm-water model's state names.
    pub fn calibrated(&self, tank_factor: f64) -> Result<Plant, PlantError> {
        self.rebalanced(RECONSTRUCTED_AMBIENT_SCALE)
            .with_balancing_ambient(HEAT_PUMP_STATE, HEAT_PUMP_AMBIENT_LABEL)?
            .with_scaled_equations(&TANK_STATES, tank_factor)
    }
}
