//! Linear models as data: matrices, names and units → [`LinearModel`], the one linear model
//! type of stlc (the MPC's predictor, the Koopman predictor's lifted dynamics, the linearized
//! baseline, a user's own state-space model).
//!
//! `x+ = A x + B u + E w + f`, `y = C x + D u + g`, sampled every `period_s` seconds. A model
//! file (TOML or JSON, schema `stlc.model` version 1, documented in `docs/model.md`) is read
//! by [`LinearModel::load`]; a continuous-time model is sampled by zero-order hold ([`zoh`]).

mod error;
mod file;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

pub use error::{FileSyntaxError, ModelError};
pub(crate) use file::continuous_parts;
pub use file::{MODEL_SCHEMA, MODEL_VERSION};

/// The largest magnitude of a matrix or offset entry. A finite entry near `f64::MAX` (1e308)
/// overflows the condensed prediction (`A^k` over a horizon) to infinity inside the solver;
/// 1e15 leaves that margin while being far beyond any physical coefficient in SI-scaled
/// units.
pub const MAX_ENTRY_MAGNITUDE: f64 = 1e15;

/// A named quantity with a unit (an input, state, output or disturbance of a model).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Quantity {
    /// Name (`u`).
    pub name: String,
    /// Unit (`kW`); empty for a dimensionless quantity.
    pub unit: String,
}

impl Quantity {
    /// A quantity `name` in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Quantity {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// The names and units of a model's vectors, in matrix order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ModelSignals {
    /// One per column of `B` and `D`.
    pub inputs: Vec<Quantity>,
    /// One per row of `A`.
    pub states: Vec<Quantity>,
    /// One per row of `C`.
    pub outputs: Vec<Quantity>,
    /// One per column of `E`.
    pub disturbances: Vec<Quantity>,
}

/// The matrices of a model. Missing parts of a file are zero: `E` without disturbances,
/// `f`, `D`, `g`.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrices {
    /// `n x n`.
    pub a: DMatrix<f64>,
    /// `n x m`.
    pub b: DMatrix<f64>,
    /// `n x p`.
    pub e: DMatrix<f64>,
    /// `n`.
    pub f: DVector<f64>,
    /// `q x n`.
    pub c: DMatrix<f64>,
    /// `q x m`.
    pub d: DMatrix<f64>,
    /// `q`.
    pub g: DVector<f64>,
}

/// A discrete-time linear (affine) model `x+ = A x + B u + E w + f`, `y = C x + D u + g`.
///
/// INVARIANT: the shapes agree with the signal lists and every entry is finite
/// ([`LinearModel::new`] checks both).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearModel {
    period_s: f64,
    signals: ModelSignals,
    m: Matrices,
}

/// Where a model came from, for error messages (`<memory>` for one built in code).
pub(crate) const IN_MEMORY: &str = "<memory>";

impl LinearModel {
    /// A discrete-time model with sampling period `period_s`; checks shapes and finiteness.
    pub fn new(period_s: f64, signals: ModelSignals, m: Matrices) -> Result<Self, ModelError> {
        file::validate(IN_MEMORY, period_s, &signals, &m)?;
        Ok(LinearModel {
            period_s,
            signals,
            m,
        })
    }

    /// The continuous-time model `x' = A x + B u + E w + f`, `y = C x + D u + g` sampled
    /// every `period_s` seconds with the inputs and disturbances held (zero-order hold).
    pub fn from_continuous(
        period_s: f64,
        signals: ModelSignals,
        m: Matrices,
    ) -> Result<Self, ModelError> {
        file::validate(IN_MEMORY, period_s, &signals, &m)?;
        let discrete = sample_zoh(IN_MEMORY, period_s, m)?;
        LinearModel::new(period_s, signals, discrete)
    }

    /// Reads a model file: TOML, or JSON for a `.json` path (see `docs/model.md`).
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Self, ModelError> {
        file::load(path.as_ref())
    }

    /// Parses model TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ModelError> {
        file::from_toml(text, origin)
    }

    /// Parses model JSON text; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, ModelError> {
        file::from_json(text, origin)
    }

    /// The sampling period, seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Names and units.
    pub fn signals(&self) -> &ModelSignals {
        &self.signals
    }

    /// The matrices.
    pub fn matrices(&self) -> &Matrices {
        &self.m
    }

    /// Number of states `n`.
    pub fn state_dim(&self) -> usize {
        self.m.a.nrows()
    }

    /// One step `A x + B u + E w + f`.
    pub fn step(&self, x: &DVector<f64>, u: &DVector<f64>, w: &DVector<f64>) -> DVector<f64> {
        &self.m.a * x + &self.m.b * u + &self.m.e * w + &self.m.f
    }

    /// The outputs `C x + D u + g`.
    pub fn output(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.m.c * x + &self.m.d * u + &self.m.g
    }
}

/// Samples `x' = A x + B v` with `v` held over `period_s`: `(e^{A h}, int_0^h e^{A s} ds B)`,
/// from one augmented matrix exponential `exp([[A, B], [0, 0]] h)` (nalgebra's Padé
/// approximation with scaling and squaring).
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, period_s: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let k = b.ncols();
    let mut aug = DMatrix::zeros(n + k, n + k);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * period_s));
    for j in 0..k {
        aug.view_mut((0, n + j), (n, 1))
            .copy_from(&(b.column(j) * period_s));
    }
    let e = aug.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, k)).into_owned(),
    )
}

/// The zero-order-hold discretization of continuous matrices (`f` is a held input of 1).
fn sample_zoh(origin: &str, period_s: f64, m: Matrices) -> Result<Matrices, ModelError> {
    let n = m.a.nrows();
    let (mi, pi) = (m.b.ncols(), m.e.ncols());
    let mut held = DMatrix::zeros(n, mi + pi + 1);
    held.view_mut((0, 0), (n, mi)).copy_from(&m.b);
    held.view_mut((0, mi), (n, pi)).copy_from(&m.e);
    held.column_mut(mi + pi).copy_from(&m.f);
    let (a, gamma) = zoh(&m.a, &held, period_s);
    if a.iter().chain(gamma.iter()).any(|v| !v.is_finite()) {
        return Err(ModelError::Discretization {
            path: origin.to_owned(),
            period_s,
        });
    }
    Ok(Matrices {
        a,
        b: gamma.columns(0, mi).into_owned(),
        e: gamma.columns(mi, pi).into_owned(),
        f: gamma.column(mi + pi).into_owned(),
        ..m
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scalar integrator `x' = u` held for h gives `x+ = x + h u`; `x' = -x + u` gives
    /// `e^{-h}` and `1 - e^{-h}`.
    #[test]
    fn zoh_of_scalar_systems() {
        let (a, b) = zoh(
            &DMatrix::from_element(1, 1, 0.0),
            &DMatrix::from_element(1, 1, 1.0),
            2.0,
        );
        assert!((a[(0, 0)] - 1.0).abs() < 1e-12 && (b[(0, 0)] - 2.0).abs() < 1e-12);
        let (a, b) = zoh(
            &DMatrix::from_element(1, 1, -1.0),
            &DMatrix::from_element(1, 1, 1.0),
            0.5,
        );
        assert!((a[(0, 0)] - (-0.5f64).exp()).abs() < 1e-12);
        assert!((b[(0, 0)] - (1.0 - (-0.5f64).exp())).abs() < 1e-12);
    }
}
