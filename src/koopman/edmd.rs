//! Extended dynamic mode decomposition with control: [`Transitions`] + [`Dictionary`] →
//! [`Predictor`] (`[A, B, E] = X'_lift pinv([X_lift; U; W])` for any number of inputs and
//! disturbances, `C = X pinv(X_lift)`, paper eq. 11), by least squares: the whole lifted matrices up to
//! [`DIRECT_SVD_MAX_SAMPLES`] transitions, above it
//! lifted and reduced chunk by chunk in parallel, never held whole.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::data::Transitions;
use super::delay::History;
use super::dictionary::Dictionary;
use super::error::{DataError, KoopmanError, Regression, SignalKind};
use super::predictor::{
    Conditioning, FitInfo, Predictor, PredictorKind, PredictorParts, Signature,
};
use super::regression::{
    DIRECT_SVD_MAX_SAMPLES, QR_CHUNK_ROWS, Setup, Triangle, solve_least_squares, solve_triangle,
};

/// The transitions the regression uses: all of them without delays; with a delay of `depth`,
/// those with `depth` predecessors in their episode (the first `depth` of every episode have
/// no such past and are left out).
fn usable_transitions(depth: usize, data: &Transitions) -> Vec<usize> {
    let mut start = 0;
    let mut usable = Vec::with_capacity(data.len());
    for (k, e) in data.episode.iter().enumerate() {
        if k > 0 && data.episode.get(k - 1) != Some(e) {
            start = k;
        }
        if k - start >= depth {
            usable.push(k);
        }
    }
    usable
}

/// The lifted states before and after transition `k` (which has `depth` predecessors in its
/// episode when the dictionary has delays: [`usable_transitions`]).
fn lift_transition(
    dictionary: &Dictionary,
    depth: usize,
    data: &Transitions,
    k: usize,
) -> Result<(DVector<f64>, DVector<f64>), KoopmanError> {
    let (Some(x0), Some(x1)) = (data.x0.get(k), data.x1.get(k)) else {
        return Err(KoopmanError::StateLength {
            expected: data.names.states.len(),
            got: 0,
        });
    };
    if dictionary.delays.is_none() {
        return Ok((dictionary.lift(x0)?, dictionary.lift(x1)?));
    }
    // Entry j is j periods before transition k: x1's past starts at x0[k], x0's at x0[k-1].
    let past_x: Vec<Vec<f64>> = (0..=depth)
        .filter_map(|j| data.x0.get(k - j).cloned())
        .collect();
    let past_u: Vec<Vec<f64>> = (0..=depth)
        .filter_map(|j| data.u.get(k - j).cloned())
        .collect();
    let before = History {
        states: past_x.get(1..).unwrap_or_default(),
        inputs: past_u.get(1..).unwrap_or_default(),
    };
    let after = History {
        states: &past_x,
        inputs: &past_u,
    };
    Ok((
        dictionary.lift_with_history(x0, before)?,
        dictionary.lift_with_history(x1, after)?,
    ))
}

/// The sizes of a fit: observables, inputs, disturbances and measured states.
#[derive(Clone, Copy)]
struct Sizes {
    observables: usize,
    inputs: usize,
    disturbances: usize,
    states: usize,
}

impl Sizes {
    /// Columns of the dynamics regressor `[X_lift; U; W]^T`.
    fn regressors(&self) -> usize {
        self.observables + self.inputs + self.disturbances
    }
}

/// The regressor rows `[z0, u, w]` (`[X_lift; U; W]^T`, columns in that order: for the
/// paper's one input and one disturbance the regressor of eq. 11, entry for entry) and the
/// target rows `[z1, x0]` (`[X'_lift; X]^T`) of `transitions`, one row each.
fn lifted_rows(
    lift: &impl Fn(usize) -> Result<(DVector<f64>, DVector<f64>), KoopmanError>,
    data: &Transitions,
    transitions: &[usize],
    sizes: Sizes,
) -> Result<(DMatrix<f64>, DMatrix<f64>), KoopmanError> {
    let mut zt = DMatrix::zeros(transitions.len(), sizes.regressors());
    let mut targets = DMatrix::zeros(transitions.len(), sizes.observables + sizes.states);
    for ((mut regressor, mut target), &k) in zt
        .row_iter_mut()
        .zip(targets.row_iter_mut())
        .zip(transitions)
    {
        let (z0, z1) = lift(k)?;
        let inputs = data.u.get(k).into_iter().flatten();
        let disturbances = data.w.get(k).into_iter().flatten();
        for (slot, v) in regressor
            .iter_mut()
            .zip(z0.iter().chain(inputs).chain(disturbances))
        {
            *slot = *v;
        }
        let state = data.x0.get(k).into_iter().flatten();
        for (slot, v) in target.iter_mut().zip(z1.iter().chain(state)) {
            *slot = *v;
        }
    }
    Ok((zt, targets))
}

/// What the two regressions of a fit give: `G = [A, B, E]`, `C`, their conditioning and the
/// RMS of their residuals.
struct Regressions {
    g: DMatrix<f64>,
    dynamics: Conditioning,
    c: DMatrix<f64>,
    output: Conditioning,
    lifted_residual_rms: f64,
    state_residual_rms: f64,
}

fn rms(m: &DMatrix<f64>) -> f64 {
    (m.norm_squared() / (m.len().max(1) as f64)).sqrt()
}

/// Both regressions over the whole lifted matrices (see
/// [`DIRECT_SVD_MAX_SAMPLES`]).
fn regress_directly(
    lift: impl Fn(usize) -> Result<(DVector<f64>, DVector<f64>), KoopmanError>,
    data: &Transitions,
    usable: &[usize],
    sizes: Sizes,
    (dynamics_setup, output_setup): (Setup<'_>, Setup<'_>),
) -> Result<Regressions, KoopmanError> {
    let (big_n, n) = (sizes.observables, sizes.states);
    let (zt, targets) = lifted_rows(&lift, data, usable, sizes)?;
    let x_lift_next = targets.columns(0, big_n).into_owned();
    let x = targets.columns(big_n, n).into_owned();
    drop(targets);
    let (g, dynamics) = solve_least_squares(zt.clone(), &x_lift_next, dynamics_setup)?;
    let x_lift = zt.columns(0, big_n).into_owned();
    let (c, output) = solve_least_squares(x_lift.clone(), &x, output_setup)?;
    let lifted_residual = &x_lift_next - &zt * g.transpose();
    let state_residual = &x - &x_lift * c.transpose();
    Ok(Regressions {
        g,
        dynamics,
        c,
        output,
        lifted_residual_rms: rms(&lifted_residual),
        state_residual_rms: rms(&state_residual),
    })
}

/// Both regressions from one [`Triangle`] of `[X_lift; U; W]^T` with the targets
/// `[X'_lift; X]^T`, lifted and reduced [`QR_CHUNK_ROWS`] transitions at a time in parallel
/// and merged in sample order (the same bits on any number of threads).
fn regress_by_chunks(
    lift: impl Fn(usize) -> Result<(DVector<f64>, DVector<f64>), KoopmanError> + Sync,
    data: &Transitions,
    usable: &[usize],
    sizes: Sizes,
    (dynamics_setup, output_setup): (Setup<'_>, Setup<'_>),
) -> Result<Regressions, KoopmanError> {
    let (samples, big_n, n, m) = (
        usable.len(),
        sizes.observables,
        sizes.states,
        sizes.regressors(),
    );
    let triangles = usable
        .par_chunks(QR_CHUNK_ROWS)
        .map(|chunk| {
            let (zt, targets) = lifted_rows(&lift, data, chunk, sizes)?;
            let mut triangle = Triangle::empty(m, big_n + n);
            triangle.absorb(zt.as_view(), targets.as_view());
            Ok(triangle)
        })
        .collect::<Result<Vec<Triangle>, KoopmanError>>()?;
    let mut whole = Triangle::empty(m, big_n + n);
    for t in &triangles {
        whole.merge(t);
    }
    drop(triangles);
    let (g, dynamics, lifted_sq) = solve_triangle(&whole, m, 0..big_n, dynamics_setup)?;
    let (c, output, state_sq) = solve_triangle(&whole, big_n, big_n..big_n + n, output_setup)?;
    let mean_sqrt = |sq: f64, columns: usize| (sq / (samples * columns).max(1) as f64).sqrt();
    Ok(Regressions {
        g,
        dynamics,
        c,
        output,
        lifted_residual_rms: mean_sqrt(lifted_sq, big_n),
        state_residual_rms: mean_sqrt(state_sq, n),
    })
}

/// Fits an EDMD predictor of the transitions `data` over `dictionary` (period `period_s`),
/// for the signals of `signature` (a [`crate::plant::Plant`] converts: `fit_edmd(&plant,
/// ..)`). The returned predictor has no validation yet (see [`super::validate::validate`]).
pub fn fit_edmd(
    signature: impl Into<Signature>,
    dictionary: &Dictionary,
    data: &Transitions,
    period_s: f64,
) -> Result<Predictor, KoopmanError> {
    fit_edmd_with(signature, dictionary, data, period_s, None)
}

/// [`fit_edmd`] with an optional ridge parameter for the dynamics regression (see
/// [`DIRECT_SVD_MAX_SAMPLES`] for the routes; the output regression `C` stays plain least squares, since the
/// states are usually observables and `C` then selects them exactly).
pub fn fit_edmd_with(
    signature: impl Into<Signature>,
    dictionary: &Dictionary,
    data: &Transitions,
    period_s: f64,
    ridge: Option<f64>,
) -> Result<Predictor, KoopmanError> {
    let signature: Signature = signature.into();
    check_signals(&signature, data)?;
    // Radial basis centres not yet chosen are placed on the training states.
    let dictionary = &dictionary.placed(&data.x0)?;
    let sizes = Sizes {
        observables: dictionary.len(),
        inputs: signature.inputs.len(),
        disturbances: signature.disturbances.len(),
        states: signature.states.len(),
    };
    let depth = dictionary.delays.as_ref().map_or(0, |d| d.depth);
    let usable = usable_transitions(depth, data);
    let state_names: Vec<String> = signature.states.iter().map(|q| q.name.clone()).collect();
    let observable_names = dictionary.names(&state_names);
    let row_names: Vec<String> = observable_names
        .iter()
        .cloned()
        .chain(signature.inputs.iter().map(|q| q.name.clone()))
        .chain(signature.disturbances.iter().map(|q| q.name.clone()))
        .collect();
    let setups = (
        (Regression::Dynamics, ridge, row_names.as_slice()),
        (Regression::Output, None, observable_names.as_slice()),
    );
    let lift = |k| lift_transition(dictionary, depth, data, k);
    let regressions = if usable.len() <= DIRECT_SVD_MAX_SAMPLES {
        regress_directly(lift, data, &usable, sizes, setups)?
    } else {
        regress_by_chunks(lift, data, &usable, sizes, setups)?
    };
    let Regressions {
        g,
        dynamics,
        c,
        output,
        lifted_residual_rms,
        state_residual_rms,
    } = regressions;
    let (big_n, m, p) = (sizes.observables, sizes.inputs, sizes.disturbances);
    let a = g.columns(0, big_n).into_owned();
    let b = g.columns(big_n, m).into_owned();
    let e = g.columns(big_n + m, p).into_owned();
    let mut disturbances = usable.iter().filter_map(|&k| data.w.get(k));
    let constant_disturbance = match disturbances.next() {
        Some(first) => p > 0 && disturbances.all(|w| w == first),
        None => false,
    };

    Predictor::from_parts(
        PredictorParts {
            kind: PredictorKind::Edmd,
            period_s,
            observables: dictionary.clone(),
            a,
            b,
            e,
            c,
            offset: None,
            fit: FitInfo {
                plant: signature.name.clone(),
                sampling: None,
                data_file: None,
                samples: usable.len(),
                dynamics: Some(dynamics),
                output: Some(output),
                lifted_residual_rms: Some(lifted_residual_rms),
                state_residual_rms: Some(state_residual_rms),
                constant_disturbance,
                operating_point: None,
                validation: None,
                excitation: None,
                ridge,
                training_episodes: None,
            },
            signature,
        },
        "<fit>",
    )
}

/// The data are over the signature's signals, with one value per signal everywhere.
fn check_signals(signature: &Signature, data: &Transitions) -> Result<(), KoopmanError> {
    let want = signature.names();
    for (kind, expected, got) in [
        (SignalKind::State, &want.states, &data.names.states),
        (SignalKind::Input, &want.inputs, &data.names.inputs),
        (
            SignalKind::Disturbance,
            &want.disturbances,
            &data.names.disturbances,
        ),
    ] {
        if expected != got {
            return Err(DataError::DataSignals {
                kind,
                expected: expected.join(","),
                got: got.join(","),
            }
            .into());
        }
    }
    data.check_shape()
}
