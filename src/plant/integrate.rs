//! Zero-order-hold integration of a [`Plant`] over one sampling period: `(x, u, w, dt)` →
//! [`PlantStep`] (end state and the minimum of the output over the period).
//!
//! The integrator is Kværnø's ESDIRK 5(4) with 7 stages (`kvaerno745` of the
//! `differential-equations` crate): implicit, L-stable, stiffly accurate, adaptive, with a
//! cubic Hermite dense output. The printed coefficient set has eigenvalues near -3000 1/s
//! and the reconstructed one near -3.9 1/s against a 60 s period, so the problem is stiff on
//! the scale of a period and an explicit method would be limited by stability, not
//! accuracy. The Jacobian handed to the Newton iterations is the exact derivative of the
//! polynomial terms. (The crate's RADAU5 was tried first and rejected: its error did not
//! decrease with the tolerance on this plant; docs/plant.md has the measurements.)

use differential_equations::error::Error as DeError;
use differential_equations::interpolate::Interpolation;
use differential_equations::linalg::{Matrix, MatrixStorage};
use differential_equations::methods::DiagonallyImplicitRungeKutta;
use differential_equations::ode::{ODE, solve_ode};
use differential_equations::prelude::{ControlFlag, Solout, Solution};

use super::error::{IntegratorFailure, PlantError};
use super::model::{Compiled, Plant};

/// Default relative tolerance of the integrator. Chosen so that the 1200 s open-loop run
/// stays within a relative error of 1e-8 of a reference at [`REFERENCE_RTOL`] (checked by
/// the test `integrator_meets_accuracy_on_1200_s_run`), at a cost well under 0.5 ms per
/// 60 s step (measured in `benches/plant.rs`).
pub const DEFAULT_RTOL: f64 = 1e-9;
/// Default absolute tolerance (state units, degC for the presets): temperatures are of
/// order 10..50, so this is the relative tolerance in absolute terms.
pub const DEFAULT_ATOL: f64 = 1e-9;
/// Tolerance of the reference solutions the default tolerance is checked against: 100 times
/// tighter than the default. Tighter is not reachable on `table-a`: its rows cancel terms of
/// order 3000 1/s x 10 degC, so the rounding error of `f` alone (about 3e-12 degC/s) exceeds
/// a 1e-12 error budget on steps longer than a second and the step size collapses.
pub const REFERENCE_RTOL: f64 = 1e-11;
/// Points at which the dense output is sampled inside every accepted integrator step to
/// find the minimum of the output (besides both ends of the step). The dense output of
/// the method is a cubic Hermite polynomial; 8 interior samples bound the error of the minimum far below the
/// integration tolerance for the smooth trajectories of thermal plants.
pub const DENSE_OUTPUT_SAMPLES: usize = 8;
/// The largest number of states the integrator is instantiated for (the integrator works
/// on fixed-size arrays; the warm-water plant has 6).
pub const MAX_STATES: usize = 12;

/// Step rejections allowed per integration. The crate counts rejections cumulatively over
/// the whole integration (its reset after an accepted step never fires, as of 0.7.0), so its
/// default of 10 turns a handful of ordinary rejections in the fast transient of `table-a`
/// into a spurious "stiffness" failure; the step count bound still limits the work.
const MAX_REJECTIONS: usize = 100_000;

/// Integrator settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegratorOptions {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (state units).
    pub atol: f64,
}

impl Default for IntegratorOptions {
    fn default() -> Self {
        IntegratorOptions {
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
        }
    }
}

impl IntegratorOptions {
    /// The tight settings of reference solutions.
    pub fn reference() -> Self {
        IntegratorOptions {
            rtol: REFERENCE_RTOL,
            atol: REFERENCE_RTOL,
        }
    }
}

/// The result of one zero-order-hold step.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantStep {
    /// The state at the end of the step.
    pub x: Vec<f64>,
    /// The minimum of the output over the step, both ends included.
    pub output_min: f64,
}

/// The vector field with `u` and `w` held.
struct Held<'a> {
    compiled: &'a Compiled,
    u: f64,
    w: f64,
}

impl<const N: usize> ODE<f64, [f64; N]> for Held<'_> {
    fn diff(&self, _t: f64, y: &[f64; N], dydt: &mut [f64; N]) {
        self.compiled.rhs_split(y, self.u, self.w, dydt);
    }

    fn jacobian(&self, _t: f64, y: &[f64; N], j: &mut Matrix<f64>) {
        if !matches!(j.storage, MatrixStorage::Full) || j.data.len() != N * N {
            *j = Matrix::zeros(N, N);
        }
        // Dense storage is row-major.
        self.compiled
            .jacobian_x_row_major(y, self.u, self.w, &mut j.data);
    }
}

/// Tracks the minimum of the output over the accepted steps via the dense output.
struct OutputMin<'a> {
    weights: &'a [f64],
    min: f64,
    dense_failed: bool,
}

impl OutputMin<'_> {
    fn record(&mut self, x: &[f64]) {
        let y: f64 = self.weights.iter().zip(x).map(|(c, xi)| c * xi).sum();
        self.min = self.min.min(y);
    }
}

impl<const N: usize> Solout<f64, [f64; N]> for OutputMin<'_> {
    fn solout<I>(
        &mut self,
        t_curr: f64,
        t_prev: f64,
        y_curr: &[f64; N],
        _y_prev: &[f64; N],
        interpolator: &mut I,
        _solution: &mut Solution<f64, [f64; N]>,
    ) -> ControlFlag<f64, [f64; N]>
    where
        I: Interpolation<f64, [f64; N]> + ?Sized,
    {
        self.record(y_curr);
        let h = t_curr - t_prev;
        if h > 0.0 {
            for k in 1..DENSE_OUTPUT_SAMPLES + 1 {
                let t = t_prev + h * (k as f64) / ((DENSE_OUTPUT_SAMPLES + 1) as f64);
                match interpolator.interpolate(t) {
                    Ok(y) => self.record(&y),
                    Err(_) => self.dense_failed = true,
                }
            }
        }
        ControlFlag::Continue
    }
}

fn failure<const N: usize>(e: &DeError<f64, [f64; N]>) -> PlantError {
    let (t_s, reason) = match e {
        DeError::StepSize { t, .. } => (*t, IntegratorFailure::StepSize),
        DeError::MaxSteps { t, .. } => (*t, IntegratorFailure::MaxSteps),
        DeError::Stiffness { t, .. } => (*t, IntegratorFailure::Stiffness),
        DeError::LinearAlgebra { t, .. } => (*t, IntegratorFailure::LinearAlgebra),
        DeError::OutOfBounds { t_interp, .. } => (*t_interp, IntegratorFailure::DenseOutput),
        _ => (0.0, IntegratorFailure::Configuration),
    };
    PlantError::Integrator { t_s, reason }
}

fn step_n<const N: usize>(
    plant: &Plant,
    x: &[f64],
    u: f64,
    w: f64,
    dt_s: f64,
    opts: &IntegratorOptions,
) -> Result<PlantStep, PlantError> {
    let y0: [f64; N] = x.try_into().map_err(|_| PlantError::StateLength {
        expected: plant.dim(),
        got: x.len(),
    })?;
    let field = Held {
        compiled: &plant.compiled,
        u,
        w,
    };
    let mut method = DiagonallyImplicitRungeKutta::kvaerno745()
        .rtol(opts.rtol)
        .atol(opts.atol)
        .max_rejects(MAX_REJECTIONS);
    let mut tracker = OutputMin {
        weights: &plant.output.coefficients,
        min: f64::INFINITY,
        dense_failed: false,
    };
    solve_ode(&mut method, &field, 0.0, dt_s, &y0, &mut tracker).map_err(|e| failure(&e))?;
    if tracker.dense_failed {
        return Err(PlantError::Integrator {
            t_s: dt_s,
            reason: IntegratorFailure::DenseOutput,
        });
    }
    let end = differential_equations::ode::OrdinaryNumericalMethod::y(&method);
    if end.iter().any(|v| !v.is_finite()) || !tracker.min.is_finite() {
        return Err(PlantError::Diverged);
    }
    Ok(PlantStep {
        x: end.to_vec(),
        output_min: tracker.min,
    })
}

impl Plant {
    /// Integrates one period of length `dt_s` seconds with `u` and `w` held constant (zero-order
    /// hold), at the default tolerances.
    pub fn step(&self, x: &[f64], u: f64, w: f64, dt_s: f64) -> Result<PlantStep, PlantError> {
        self.step_with(x, u, w, dt_s, &IntegratorOptions::default())
    }

    /// [`Plant::step`] with explicit integrator settings.
    pub fn step_with(
        &self,
        x: &[f64],
        u: f64,
        w: f64,
        dt_s: f64,
        opts: &IntegratorOptions,
    ) -> Result<PlantStep, PlantError> {
        self.pack(x, u, w)?;
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(PlantError::BadStep { dt_s });
        }
        match self.dim() {
            1 => step_n::<1>(self, x, u, w, dt_s, opts),
            2 => step_n::<2>(self, x, u, w, dt_s, opts),
            3 => step_n::<3>(self, x, u, w, dt_s, opts),
            4 => step_n::<4>(self, x, u, w, dt_s, opts),
            5 => step_n::<5>(self, x, u, w, dt_s, opts),
            6 => step_n::<6>(self, x, u, w, dt_s, opts),
            7 => step_n::<7>(self, x, u, w, dt_s, opts),
            8 => step_n::<8>(self, x, u, w, dt_s, opts),
            9 => step_n::<9>(self, x, u, w, dt_s, opts),
            10 => step_n::<10>(self, x, u, w, dt_s, opts),
            11 => step_n::<11>(self, x, u, w, dt_s, opts),
            12 => step_n::<12>(self, x, u, w, dt_s, opts),
            n => Err(PlantError::TooManyStates { n, max: MAX_STATES }),
        }
    }

    /// Simulates `inputs.len()` periods of `dt_s` seconds from `x0`, holding each `(u, w)` of
    /// `inputs` over its period.
    pub fn simulate(
        &self,
        x0: &[f64],
        inputs: &[(f64, f64)],
        dt_s: f64,
        opts: &IntegratorOptions,
    ) -> Result<Trajectory, PlantError> {
        self.pack(x0, 0.0, 0.0)?;
        let mut states = Vec::with_capacity(inputs.len() + 1);
        let mut output_min = Vec::with_capacity(inputs.len());
        let mut x = x0.to_vec();
        states.push(x.clone());
        for &(u, w) in inputs {
            let s = self.step_with(&x, u, w, dt_s, opts)?;
            x = s.x;
            output_min.push(s.output_min);
            states.push(x.clone());
        }
        Ok(Trajectory {
            dt_s,
            states,
            inputs: inputs.to_vec(),
            output_min,
        })
    }
}

/// A sampled open-loop trajectory: `states[k]` at time `k * dt_s`, `inputs[k]` held on
/// `[k dt, (k+1) dt)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The period (s).
    pub dt_s: f64,
    /// The states at the sampling instants: one more than `inputs`.
    pub states: Vec<Vec<f64>>,
    /// `(u, w)` per period.
    pub inputs: Vec<(f64, f64)>,
    /// The minimum of the output over each period.
    pub output_min: Vec<f64>,
}
