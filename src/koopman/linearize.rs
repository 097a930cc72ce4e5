//! The linearized baseline (the paper's L-MPC model): [`Plant`] + operating point →
//! [`Predictor`] with identity observables, `A = e^{J h}`, `[b_u b_d] = int_0^h e^{J s} ds B`
//! (zero-order hold, from one augmented matrix exponential) and the affine offset that makes
//! the equilibrium a fixed point.

use nalgebra::{DMatrix, DVector};

use super::dictionary::Dictionary;
use super::error::{DataError, KoopmanError, SignalKind};
use super::predictor::{
    FitInfo, OperatingPoint, Predictor, PredictorKind, PredictorParts, Signature,
};
use crate::plant::Plant;

/// Newton iterations on `u` for the operating point with a given steady output.
const OPERATING_POINT_MAX_ITER: usize = 50;
/// Stop when the steady output is this close to the target (output unit, degC): far below
/// any temperature that matters, far above the equilibrium solver's tolerance.
const OPERATING_POINT_TOL: f64 = 1e-9;

/// Periods the plant is held at the nominal inputs before Newton's method is tried again from
/// where it settled, when it fails from the middle of the ranges (multi-signal linearization):
/// a plant whose slowest time constant is up to 100 periods is then within e^-10 of rest.
const EQUILIBRIUM_SETTLE_PERIODS: usize = 1000;

/// The default steady output of the operating point: the paper's reference temperature
/// (the 40 degC of the cost J and of phi1), where the controller regulates.
pub const DEFAULT_OPERATING_OUTPUT: f64 = 40.0;

/// How the nominal input is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Nominal {
    /// A given input.
    Input(f64),
    /// The input whose equilibrium has this steady output.
    Output(f64),
}

/// Finds the operating point: the equilibrium for the nominal input at `w`.
pub fn operating_point(
    plant: &Plant,
    nominal: Nominal,
    w: f64,
    u_guess: f64,
) -> Result<OperatingPoint, KoopmanError> {
    let point = search_operating_point(plant, nominal, w, u_guess)?;
    plant
        .check_signal_ranges(&[point.u], &[point.w])
        .and_then(|()| plant.check_state(&point.x))
        .map_err(|source| KoopmanError::OperatingPointRange {
            choice: point.choice.clone(),
            source,
        })?;
    Ok(point)
}

/// [`operating_point`] before the check of the plant's ranges.
fn search_operating_point(
    plant: &Plant,
    nominal: Nominal,
    w: f64,
    u_guess: f64,
) -> Result<OperatingPoint, KoopmanError> {
    let n = plant.dim();
    let mut guess = vec![w; n];
    match nominal {
        Nominal::Input(u) => {
            let x = plant.equilibrium(u, w, &guess)?;
            // `OperatingPoint::y` is the first output, as `linearize_signals` records it.
            let y = plant
                .outputs_of(&x, &[u])
                .first()
                .copied()
                .unwrap_or(f64::NAN);
            Ok(OperatingPoint {
                x,
                u,
                w,
                y,
                choice: format!("equilibrium for the nominal input u = {u}"),
                inputs: Vec::new(),
                disturbances: Vec::new(),
            })
        }
        Nominal::Output(target) => {
            // A steady output names one output: the search is for a single-output plant.
            let [output] = plant.outputs() else {
                return Err(KoopmanError::OperatingOutputs {
                    outputs: plant.outputs().len(),
                });
            };
            // Newton on g(u) = y*(u) - target with dy*/du = c . dx*/du + d,
            // dx*/du = -J_x^-1 J_u.
            let mut u = u_guess;
            for _ in 0..OPERATING_POINT_MAX_ITER {
                // A failure here means the search left the inputs that have an equilibrium
                // (on `table-a`, whose output is pinned to the ambient, u runs off).
                let x = plant
                    .equilibrium(u, w, &guess)
                    .map_err(|_| KoopmanError::OperatingPoint { target, u })?;
                let y = output.of_state(&x) + output.of_inputs(&[u]);
                if (y - target).abs() < OPERATING_POINT_TOL {
                    return Ok(OperatingPoint {
                        x,
                        u,
                        w,
                        y,
                        choice: format!(
                            "equilibrium whose steady output is {target} (the reference temperature)"
                        ),
                        inputs: Vec::new(),
                        disturbances: Vec::new(),
                    });
                }
                let jac = plant.jacobian_signals(&x, &[u], &[w])?;
                let dx_du = jac
                    .x
                    .lu()
                    .solve(&(-&jac.u))
                    .ok_or(crate::plant::PlantError::SingularJacobian)?;
                let dy_du: f64 = output
                    .coefficients
                    .iter()
                    .zip(dx_du.iter())
                    .map(|(c, d)| c * d)
                    .sum::<f64>()
                    + output.of_inputs(&[1.0]);
                if dy_du == 0.0 || !dy_du.is_finite() {
                    return Err(KoopmanError::OperatingPoint { target, u });
                }
                u -= (y - target) / dy_du;
                guess = x;
            }
            Err(KoopmanError::OperatingPoint { target, u })
        }
    }
}

/// Linearizes `plant` at `op` and discretizes with period `period_s` by zero-order hold.
pub fn linearize(
    plant: &Plant,
    op: &OperatingPoint,
    period_s: f64,
) -> Result<Predictor, KoopmanError> {
    if plant.inputs().len() != 1 || plant.disturbances().len() != 1 {
        return Err(KoopmanError::LinearizeSignals {
            inputs: plant.inputs().len(),
            disturbances: plant.disturbances().len(),
        });
    }
    let n = plant.dim();
    let jac = plant.jacobian_signals(&op.x, &[op.u], &[op.w])?;
    // Zero-order hold of [u, w]: exp([[J, B], [0, 0]] h) = [[e^{Jh}, int_0^h e^{Js} ds B], [0, I]].
    let mut held = DMatrix::zeros(n, 2);
    held.column_mut(0).copy_from(&jac.u);
    held.column_mut(1).copy_from(&jac.w);
    let (a, gamma) = crate::model::zoh(&jac.x, &held, period_s);
    let b_u: DVector<f64> = gamma.column(0).into_owned();
    let b_d: DVector<f64> = gamma.column(1).into_owned();
    let xs = DVector::from_column_slice(&op.x);
    // x+ = x* + A (x - x*) + b_u (u - u*) + b_d (w - w*)
    let offset = &xs - &a * &xs - &b_u * op.u - &b_d * op.w;
    let signature = Signature::from(plant);
    Predictor::from_parts(
        PredictorParts {
            kind: PredictorKind::Linearized,
            period_s,
            signature,
            observables: Dictionary::identity(n),
            a,
            b: DMatrix::from_column_slice(n, 1, b_u.as_slice()),
            e: DMatrix::from_column_slice(n, 1, b_d.as_slice()),
            c: DMatrix::identity(n, n),
            offset: Some(offset),
            fit: FitInfo::linearized(plant, op.clone()),
        },
        "<fit>",
    )
}

/// The linearized baseline of a plant with any number of inputs and disturbances, at the
/// equilibrium for the nominal inputs `u` and disturbances `w` (one value each, in the
/// plant's order): `[B E] = int_0^h e^{J_x s} ds [J_u J_w]` and the affine offset that keeps
/// the equilibrium at rest, as [`linearize`] for one input. The equilibrium is found by
/// Newton's method from the middle of the states' declared ranges (0 where none is declared).
pub fn linearize_signals(
    plant: &Plant,
    u: &[f64],
    w: &[f64],
    period_s: f64,
) -> Result<Predictor, KoopmanError> {
    let (m, p) = (plant.inputs().len(), plant.disturbances().len());
    for (kind, expected, got) in [
        (SignalKind::Input, m, u.len()),
        (SignalKind::Disturbance, p, w.len()),
    ] {
        if got != expected {
            return Err(DataError::SignalLength {
                kind,
                expected,
                got,
            }
            .into());
        }
    }
    let named = |vars: &[crate::plant::Variable], values: &[f64]| {
        vars.iter()
            .zip(values)
            .map(|(v, x)| format!("{} = {x}", v.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let choice = format!(
        "equilibrium for the nominal inputs {}",
        named(plant.inputs(), u)
    );
    let guess: Vec<f64> = plant
        .states()
        .iter()
        .map(|s| s.range.map_or(0.0, |[lo, hi]| 0.5 * (lo + hi)))
        .collect();
    // Newton from the middle of the ranges can leave the domain of a square root (a tank's
    // outflow); a stable plant held at the inputs settles near its equilibrium, a better
    // start.
    let settled = || {
        let mut x = guess.clone();
        for _ in 0..EQUILIBRIUM_SETTLE_PERIODS {
            x = plant.step_signals(&x, u, w, period_s).ok()?.x;
        }
        Some(x)
    };
    let x = super::excite::equilibrium(plant, u, w, &guess)
        .or_else(|| super::excite::equilibrium(plant, u, w, &settled()?));
    let x = x.ok_or_else(|| KoopmanError::NoEquilibrium {
        choice: choice.clone(),
        disturbances: named(plant.disturbances(), w),
    })?;
    plant
        .check_signal_ranges(u, w)
        .and_then(|()| plant.check_state(&x))
        .map_err(|source| KoopmanError::OperatingPointRange {
            choice: choice.clone(),
            source,
        })?;
    let n = plant.dim();
    let jac = plant.jacobian_signals(&x, u, w)?;
    let mut held = DMatrix::zeros(n, m + p);
    held.columns_mut(0, m).copy_from(&jac.inputs);
    held.columns_mut(m, p).copy_from(&jac.disturbances);
    let (a, gamma) = crate::model::zoh(&jac.x, &held, period_s);
    let b = gamma.columns(0, m).into_owned();
    let e = gamma.columns(m, p).into_owned();
    let xs = DVector::from_column_slice(&x);
    let offset =
        &xs - &a * &xs - &b * DVector::from_column_slice(u) - &e * DVector::from_column_slice(w);
    let y = plant.outputs_of(&x, u).first().copied().unwrap_or(f64::NAN);
    let op = OperatingPoint {
        x,
        u: u.first().copied().unwrap_or(0.0),
        w: w.first().copied().unwrap_or(0.0),
        y,
        choice,
        inputs: u.to_vec(),
        disturbances: w.to_vec(),
    };
    Predictor::from_parts(
        PredictorParts {
            kind: PredictorKind::Linearized,
            period_s,
            signature: Signature::from(plant),
            observables: Dictionary::identity(n),
            a,
            b,
            e,
            c: DMatrix::identity(n, n),
            offset: Some(offset),
            fit: FitInfo::linearized(plant, op),
        },
        "<fit>",
    )
}
