//! Zero-order-hold integration of a [`Plant`] over one sampling period: `(x, u, w, dt)` →
//! [`PlantStep`] (end state and the minimum and maximum of every output over the period).
//!
//! Two integrators of the `differential-equations` crate, chosen per step by a stiffness
//! test ([`Method::Auto`]):
//!
//! - explicit: Dormand and Prince's DOP853 (order 8, adaptive, dense output of order 7), for
//!   steps on which the plant is only mildly stiff: the reconstructed warm-water plant has
//!   eigenvalues down to about -3.9 1/s, so a 60 s step needs about 50 stability-limited
//!   steps, which is cheaper than any implicit method of the crate;
//! - implicit: Kværnø's ESDIRK 5(4) with 7 stages (`kvaerno745`: L-stable, stiffly
//!   accurate, cubic Hermite dense output), with the exact Jacobian of the polynomial
//!   terms, for stiff steps such as the printed coefficient set (`table-a`, eigenvalues near
//!   -3000 1/s, where an explicit method would need some 10^5 steps per period).
//!
//! The crate's RADAU5 was tried first and rejected: on this plant its error did not
//! decrease with the tolerance (docs/plant.md has the measurements).

use differential_equations::error::Error as DeError;
use differential_equations::interpolate::Interpolation;
use differential_equations::linalg::{Matrix, MatrixStorage};
use differential_equations::methods::{DiagonallyImplicitRungeKutta, ExplicitRungeKutta};
use differential_equations::ode::{ODE, OrdinaryNumericalMethod, solve_ode};
use differential_equations::prelude::{ControlFlag, Solout, Solution};

use std::cell::Cell;

use super::error::{IntegratorFailure, PlantError};
use super::expr::EvalFault;
use super::model::{Field, Output, Plant};

/// Default relative tolerance of the integrator. Chosen so that the 1200 s open-loop run
/// stays within a relative error of 1e-8 of a reference at [`REFERENCE_RTOL`] (checked by
/// the test `integrator_meets_accuracy_on_1200_s_run`) at the lowest cost (measured in
/// `benches/plant.rs` and docs/plant.md).
pub const DEFAULT_RTOL: f64 = 1e-9;
/// Default absolute tolerance (state units, degC for the presets): temperatures are of
/// order 10..50, so this is the relative tolerance in absolute terms.
pub const DEFAULT_ATOL: f64 = 1e-9;
/// Tolerance of the reference solutions the default tolerance is checked against: 100 times
/// tighter than the default. Tighter is not reachable on `table-a`: its rows cancel terms of
/// order 3000 1/s x 10 degC, so the rounding error of `f` alone (about 3e-12 degC/s) exceeds
/// a 1e-12 error budget on steps longer than a second and the step size collapses.
pub const REFERENCE_RTOL: f64 = 1e-11;
/// The largest number of states the integrator is instantiated for (the integrator works
/// on fixed-size arrays; the warm-water plant has 6).
pub const MAX_STATES: usize = 12;

/// Step rejections allowed per integration. The crate counts rejections cumulatively over
/// the whole integration (its reset after an accepted step never fires, as of 0.7.0), so its
/// default of 10 turns a handful of ordinary rejections in the fast transient of `table-a`
/// into a spurious "stiffness" failure; the step count bound still limits the work.
const MAX_REJECTIONS: usize = 100_000;

/// The real stability boundary of DOP853 (its stability region reaches about -6 on the
/// negative real axis; Hairer, Norsett and Wanner, Solving ODEs I, Fig. II.10.8).
const EXPLICIT_STABILITY_BOUNDARY: f64 = 6.0;
/// [`Method::Auto`] uses the explicit method when a period needs at most this many
/// stability-limited explicit steps. At 12 evaluations per DOP853 step against roughly 50
/// (7 stages with Newton iterations) per ESDIRK step, the explicit method wins while its
/// step count stays within a few times the implicit one's (30 to 120 steps per period at the
/// default tolerance on the warm-water plant).
pub const STIFFNESS_STEP_LIMIT: f64 = 400.0;

/// Which integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Per step: explicit unless the Gershgorin bound `rho` of the state Jacobian at the
    /// start of the step makes `rho * dt / 6` (stability-limited DOP853 steps) exceed
    /// [`STIFFNESS_STEP_LIMIT`]; an explicit step that detects stiffness is redone implicitly.
    Auto,
    /// Always DOP853.
    Explicit,
    /// Always ESDIRK 5(4).
    Implicit,
}

/// Integrator settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegratorOptions {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (state units).
    pub atol: f64,
    /// Which integrator.
    pub method: Method,
}

impl Default for IntegratorOptions {
    fn default() -> Self {
        IntegratorOptions {
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
            method: Method::Auto,
        }
    }
}

impl IntegratorOptions {
    /// The tight settings of reference solutions.
    pub fn reference() -> Self {
        IntegratorOptions {
            rtol: REFERENCE_RTOL,
            atol: REFERENCE_RTOL,
            method: Method::Auto,
        }
    }
}

/// The result of one zero-order-hold step.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantStep {
    /// The state at the end of the step.
    pub x: Vec<f64>,
    /// The minimum of every output over the step, both ends included, in the plant's output
    /// order.
    pub outputs_min: Vec<f64>,
    /// The maximum of every output over the step.
    pub outputs_max: Vec<f64>,
}

/// An expression plant's evaluation outside its domain, and the time (s from the start of
/// the step) at which it was asked for.
type TimedFault = (EvalFault, f64);

/// The vector field with `u` and `w` held.
struct Held<'a> {
    field: &'a Field,
    u: &'a [f64],
    w: &'a [f64],
    /// The latest evaluation of an expression plant outside its domain at a trial point of
    /// the method (a stage, a Newton iterate). The method sees NaN there, which rejects the
    /// step (its error norm is NaN) and retries with a smaller one; if the integration
    /// fails, this fault is the error (the latest is the one nearest to where the method
    /// gave up, except that a state made NaN by that NaN does not replace its cause). A
    /// fault at an accepted point is reported at once (see [`OutputRange`]).
    fault: Cell<Option<TimedFault>>,
}

impl Held<'_> {
    fn record(&self, fault: EvalFault, t: f64) {
        // A state made NaN by an earlier fault's NaN is its consequence: keep the cause.
        if !(fault.is_non_finite_state() && self.fault.get().is_some()) {
            self.fault.set(Some((fault, t)));
        }
    }

    /// `f` at an accepted point, or the fault there.
    fn derivative<const N: usize>(&self, t: f64, y: &[f64; N]) -> Result<[f64; N], TimedFault> {
        let mut dydt = [0.0; N];
        match self.field {
            Field::Polynomial(c) => c.rhs_split(y, self.u, self.w, &mut dydt),
            Field::Expr(e) => e.rhs(y, self.u, self.w, &mut dydt).map_err(|f| (f, t))?,
        }
        Ok(dydt)
    }
}

impl<const N: usize> ODE<f64, [f64; N]> for Held<'_> {
    fn diff(&self, t: f64, y: &[f64; N], dydt: &mut [f64; N]) {
        match self.field {
            Field::Polynomial(c) => c.rhs_split(y, self.u, self.w, dydt),
            Field::Expr(e) => {
                if let Err(fault) = e.rhs(y, self.u, self.w, dydt) {
                    self.record(fault, t);
                    dydt.fill(f64::NAN);
                }
            }
        }
    }

    fn jacobian(&self, t: f64, y: &[f64; N], j: &mut Matrix<f64>) {
        if !matches!(j.storage, MatrixStorage::Full) || j.data.len() != N * N {
            *j = Matrix::zeros(N, N);
        }
        // Dense storage is row-major.
        match self.field {
            Field::Polynomial(c) => c.jacobian_x_row_major(y, self.u, self.w, &mut j.data),
            Field::Expr(e) => {
                if let Err(fault) = e.jacobian_x_row_major(y, self.u, self.w, &mut j.data) {
                    self.record(fault, t);
                    j.data.fill(f64::NAN);
                }
            }
        }
    }
}

/// Tracks the minimum and maximum of every output over the accepted steps: on each step,
/// the exact extrema of the cubic Hermite interpolant of the output through both ends
/// (values and slopes `c . f(x)`; the feedthrough `d . u` is constant over a held step),
/// which is the dense output of ESDIRK and within the integration error of DOP853's.
struct OutputRange<'a, const N: usize> {
    outputs: &'a [Output],
    /// `d . u` per output, held over the step.
    offsets: Vec<f64>,
    field: &'a Held<'a>,
    min: Vec<f64>,
    max: Vec<f64>,
    /// Outputs and their slopes at the end of the previous accepted step.
    last: Option<(Vec<f64>, Vec<f64>)>,
    /// An accepted point outside an expression plant's domain: the integration stops there.
    fault: Option<TimedFault>,
}

impl<const N: usize> OutputRange<'_, N> {
    fn values(&self, x: &[f64]) -> Vec<f64> {
        self.outputs
            .iter()
            .zip(&self.offsets)
            .map(|(o, d)| o.of_state(x) + d)
            .collect()
    }

    fn slopes(&self, t: f64, x: &[f64; N]) -> Result<Vec<f64>, TimedFault> {
        let dx = self.field.derivative(t, x)?;
        Ok(self.outputs.iter().map(|o| o.of_state(&dx)).collect())
    }
}

/// Minimum over `s in [0, 1]` of the cubic Hermite polynomial with values `y0, y1` and
/// slopes `d0, d1` (per unit `s`).
fn hermite_min(y0: f64, d0: f64, y1: f64, d1: f64) -> f64 {
    // p(s) = y0 + d0 s + a s^2 + b s^3
    let a = 3.0 * (y1 - y0) - 2.0 * d0 - d1;
    let b = 2.0 * (y0 - y1) + d0 + d1;
    let p = |s: f64| y0 + s * (d0 + s * (a + s * b));
    // p'(s) = d0 + 2 a s + 3 b s^2 = 0
    let mut min = y0.min(y1);
    let mut consider = |s: f64| {
        if s > 0.0 && s < 1.0 {
            min = min.min(p(s));
        }
    };
    if b.abs() > f64::EPSILON * (a.abs() + d0.abs()) {
        let disc = a * a - 3.0 * b * d0;
        if disc >= 0.0 {
            let r = disc.sqrt();
            consider((-a + r) / (3.0 * b));
            consider((-a - r) / (3.0 * b));
        }
    } else if a != 0.0 {
        consider(-d0 / (2.0 * a));
    }
    min
}

impl<const N: usize> Solout<f64, [f64; N]> for OutputRange<'_, N> {
    fn solout<I>(
        &mut self,
        t_curr: f64,
        t_prev: f64,
        y_curr: &[f64; N],
        _y_prev: &[f64; N],
        _interpolator: &mut I,
        _solution: &mut Solution<f64, [f64; N]>,
    ) -> ControlFlag<f64, [f64; N]>
    where
        I: Interpolation<f64, [f64; N]> + ?Sized,
    {
        let y = self.values(y_curr);
        let d = match self.slopes(t_curr, y_curr) {
            Ok(d) => d,
            Err(fault) => {
                self.fault = Some(fault);
                return ControlFlag::Terminate;
            }
        };
        let h = t_curr - t_prev;
        match &self.last {
            Some((y0, d0)) if h > 0.0 => {
                for (i, (min, max)) in self.min.iter_mut().zip(&mut self.max).enumerate() {
                    let at = |v: &[f64]| v.get(i).copied().unwrap_or(0.0);
                    let (a0, s0, a1, s1) = (at(y0), at(d0) * h, at(&y), at(&d) * h);
                    *min = min.min(hermite_min(a0, s0, a1, s1));
                    // The maximum of p is minus the minimum of -p.
                    *max = max.max(-hermite_min(-a0, -s0, -a1, -s1));
                }
            }
            _ => {
                for ((min, max), v) in self.min.iter_mut().zip(&mut self.max).zip(&y) {
                    *min = min.min(*v);
                    *max = max.max(*v);
                }
            }
        }
        self.last = Some((y, d));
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
    u: &[f64],
    w: &[f64],
    dt_s: f64,
    opts: &IntegratorOptions,
) -> Result<PlantStep, PlantError> {
    let y0: [f64; N] = x.try_into().map_err(|_| PlantError::StateLength {
        expected: plant.dim(),
        got: x.len(),
    })?;
    let field = Held {
        field: &plant.field,
        u,
        w,
        fault: Cell::new(None),
    };
    let explicit = match opts.method {
        Method::Explicit => true,
        Method::Implicit => false,
        Method::Auto => {
            let rho = match &plant.field {
                Field::Polynomial(c) => c.spectral_bound(x, u, w),
                // A Jacobian that is not finite at the start (`sqrt(h)` at `h = 0`) cannot
                // judge stiffness, and the implicit method could not use it: explicit.
                Field::Expr(e) => e.spectral_bound(x, u, w).unwrap_or(0.0),
            };
            rho * dt_s / EXPLICIT_STABILITY_BOUNDARY <= STIFFNESS_STEP_LIMIT
        }
    };
    if explicit {
        let method = ExplicitRungeKutta::dop853().rtol(opts.rtol).atol(opts.atol);
        match run(method, plant, &field, &y0, dt_s) {
            Err(PlantError::Integrator {
                reason: IntegratorFailure::Stiffness,
                ..
            }) if opts.method == Method::Auto => {}
            other => return other,
        }
    }
    let method = DiagonallyImplicitRungeKutta::kvaerno745()
        .rtol(opts.rtol)
        .atol(opts.atol)
        .max_rejects(MAX_REJECTIONS);
    run(method, plant, &field, &y0, dt_s)
}

/// Integrates `field` over `[0, dt_s]` from `y0` with `method`, tracking the output minimum.
fn run<const N: usize, M>(
    mut method: M,
    plant: &Plant,
    field: &Held<'_>,
    y0: &[f64; N],
    dt_s: f64,
) -> Result<PlantStep, PlantError>
where
    M: OrdinaryNumericalMethod<f64, [f64; N]> + Interpolation<f64, [f64; N]>,
{
    let outputs = plant.outputs();
    let mut tracker = OutputRange::<N> {
        outputs,
        offsets: outputs.iter().map(|o| o.of_inputs(field.u)).collect(),
        field,
        min: vec![f64::INFINITY; outputs.len()],
        max: vec![f64::NEG_INFINITY; outputs.len()],
        last: None,
        fault: None,
    };
    let solved = solve_ode(&mut method, field, 0.0, dt_s, y0, &mut tracker);
    if let Field::Expr(e) = field.field {
        // A fault at an accepted point, or at trial points when the method gave up (or
        // accepted a NaN step: a state made NaN there is the trial fault's consequence).
        let trial = field.fault.get();
        let fault = match tracker.fault {
            Some(accepted) if accepted.0.is_non_finite_state() => trial.or(Some(accepted)),
            Some(accepted) => Some(accepted),
            None => {
                let failed = solved.is_err() || method.y().iter().any(|v| !v.is_finite());
                trial.filter(|_| failed)
            }
        };
        if let Some((fault, t)) = fault {
            return Err(e.error(fault, Some(t)));
        }
    }
    solved.map_err(|e| failure(&e))?;
    let end = method.y();
    let extrema_finite = tracker
        .min
        .iter()
        .chain(&tracker.max)
        .all(|v| v.is_finite());
    if end.iter().any(|v| !v.is_finite()) || !extrema_finite {
        return Err(PlantError::Diverged);
    }
    Ok(PlantStep {
        x: end.to_vec(),
        outputs_min: tracker.min,
        outputs_max: tracker.max,
    })
}

impl Plant {
    /// One zero-order-hold period of length `dt_s` seconds with every input `u` and every
    /// disturbance `w` held (in the plant's order), at the default tolerances.
    pub fn step_signals(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        dt_s: f64,
    ) -> Result<PlantStep, PlantError> {
        self.step_signals_with(x, u, w, dt_s, &IntegratorOptions::default())
    }

    /// [`Plant::step_signals`] with explicit integrator settings.
    pub fn step_signals_with(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        dt_s: f64,
        opts: &IntegratorOptions,
    ) -> Result<PlantStep, PlantError> {
        self.pack_signals(x, u, w)?;
        self.check_signal_ranges(u, w)?;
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
        self.pack_signals(x0, &[0.0], &[0.0])?;
        let mut states = Vec::with_capacity(inputs.len() + 1);
        let mut outputs_min = Vec::with_capacity(inputs.len());
        let mut x = x0.to_vec();
        states.push(x.clone());
        for (k, &(u, w)) in inputs.iter().enumerate() {
            let s = self
                .step_signals_with(&x, &[u], &[w], dt_s, opts)
                .map_err(|e| e.delayed(k as f64 * dt_s))?;
            x = s.x;
            outputs_min.push(s.outputs_min);
            states.push(x.clone());
        }
        Ok(Trajectory {
            dt_s,
            states,
            inputs: inputs.to_vec(),
            outputs_min,
        })
    }
}

impl Plant {
    /// Simulates `schedule.len()` periods of `dt_s` seconds from `x0` for any number of
    /// inputs and disturbances, holding each `(u, w)` of `schedule` over its period; returns
    /// the states at the sampling instants (one more than the periods). A domain error of an
    /// expression plant names the time from the start of the run.
    pub fn simulate_signals(
        &self,
        x0: &[f64],
        schedule: &[(Vec<f64>, Vec<f64>)],
        dt_s: f64,
        opts: &IntegratorOptions,
    ) -> Result<Vec<Vec<f64>>, PlantError> {
        let mut states = Vec::with_capacity(schedule.len() + 1);
        let mut x = x0.to_vec();
        states.push(x.clone());
        for (k, (u, w)) in schedule.iter().enumerate() {
            x = self
                .step_signals_with(&x, u, w, dt_s, opts)
                .map_err(|e| e.delayed(k as f64 * dt_s))?
                .x;
            states.push(x.clone());
        }
        Ok(states)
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
    /// The minimum of every output over each period (one list per period, in the plant's
    /// output order).
    pub outputs_min: Vec<Vec<f64>>,
}
