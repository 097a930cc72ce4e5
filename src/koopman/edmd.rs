//! Extended dynamic mode decomposition with control: [`Transitions`] + [`Dictionary`] →
//! [`Predictor`] (`[A, B, E] = X'_lift pinv([X_lift; U; W])` for any number of inputs and
//! disturbances, `C = X pinv(X_lift)`, paper eq. 11), by least squares: the lifted matrices
//! lifted and reduced chunk by chunk in parallel, never held whole (the normal equations of
//! `gram.rs` in one or two passes, or the Householder triangles of `regression.rs`); the
//! paper's own fit over the whole lifted matrices ([`takes_direct_svd`]).

use std::cell::RefCell;

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::data::Transitions;
use super::dictionary::Dictionary;
use super::error::{DataError, KoopmanError, Regression, SignalKind};
use super::gram::{GRAM_BLOCK_ROWS, GRAM_CHUNK_ROWS, Gram, NormalEquations, Residuals};
use super::lifted::{LiftedColumns, Lifter, Sizes, usable_transitions};
use super::predictor::{
    Conditioning, FitInfo, Predictor, PredictorKind, PredictorParts, Signature,
};
use super::regression::{
    QR_CHUNK_ROWS, Setup, Triangle, solve_least_squares, solve_triangle, takes_direct_svd,
};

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

/// `sqrt(sq / (samples * columns))`: the RMS of a residual from its squared norm.
fn mean_sqrt(sq: f64, samples: usize, columns: usize) -> f64 {
    (sq / (samples * columns).max(1) as f64).sqrt()
}

/// Both regressions over the whole lifted matrices (see [`takes_direct_svd`]).
fn regress_directly(
    lifter: &Lifter<'_>,
    usable: &[usize],
    (dynamics_setup, output_setup): (Setup<'_>, Setup<'_>),
) -> Result<Regressions, KoopmanError> {
    let (big_n, n) = (lifter.sizes.observables, lifter.sizes.states);
    let (zt, targets) = lifter.rows(usable)?.matrices(lifter.sizes);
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

/// The most memory the lifted regressors of a fit by the normal equations may take to be
/// kept from its first pass for its second (256 MiB: 10^5 transitions of the 50 thin-plate
/// observables of docs/koopman.md take 41 MB); above it the second pass lifts them again.
const LIFTED_CACHE_BYTES: usize = 256 << 20;

/// The lifted regressors of one block's chunks, kept from the first pass for the second (the
/// targets are rebuilt from them: all but a few of the successors are the next sample's
/// lifted state).
type KeptBlock = Vec<Vec<f64>>;

thread_local! {
    /// Each thread's lifting buffer, for every chunk of every fit it works on. One buffer per
    /// rayon task (`map_init`) was a fresh allocation per task, and the allocator's fresh
    /// memory comes in transparent huge pages: each first touch cleared 2 MB, several
    /// milliseconds of the 9-monomial fit of 10^5 samples (perf, docs/koopman.md).
    static BUFFER: RefCell<LiftedColumns> = RefCell::new(LiftedColumns::default());
}

/// The first pass of the normal-equations route: the products of every block
/// ([`GRAM_BLOCK_ROWS`] samples, one task each, its [`GRAM_CHUNK_ROWS`]-sample chunks lifted
/// into the thread's reused buffer), merged in sample order; and, `keep`ing, every chunk's
/// lifted regressor columns.
fn gram_pass(
    lifter: &Lifter<'_>,
    usable: &[usize],
    (with_states, targets): (bool, usize),
    keep: bool,
) -> Result<(Gram, Vec<KeptBlock>), KoopmanError> {
    let m = lifter.sizes.regressors();
    let blocks = usable
        .par_chunks(GRAM_BLOCK_ROWS)
        .map(|block| {
            BUFFER.with_borrow_mut(|buffer| {
                let mut gram = Gram::empty(m, targets);
                let mut kept = KeptBlock::new();
                for chunk in block.chunks(GRAM_CHUNK_ROWS) {
                    lifter.columns_into(chunk, with_states, buffer)?;
                    gram.absorb(buffer.chunk(m));
                    if keep {
                        kept.push(
                            buffer
                                .values
                                .get(..chunk.len() * m)
                                .unwrap_or_default()
                                .to_vec(),
                        );
                    }
                }
                Ok((gram, kept))
            })
        })
        .collect::<Result<Vec<(Gram, KeptBlock)>, KoopmanError>>()?;
    let mut gram = Gram::empty(m, targets);
    let mut kept = Vec::with_capacity(blocks.len());
    for (g, k) in blocks {
        gram.merge(&g);
        kept.push(k);
    }
    Ok((gram, kept))
}

/// The second pass: the residuals under `wt` (`W^T`) from the data, on the chunks kept from
/// the first pass or lifted again, with `Z E^T` `with_products`.
fn residual_pass(
    lifter: &Lifter<'_>,
    usable: &[usize],
    (with_states, kept): (bool, Vec<KeptBlock>),
    wt: &DMatrix<f64>,
    with_products: bool,
) -> Result<Residuals, KoopmanError> {
    let (m, t) = (wt.nrows(), wt.ncols());
    let mut kept = kept;
    kept.resize_with(usable.len().div_ceil(GRAM_BLOCK_ROWS), KeptBlock::new);
    let blocks = usable
        .par_chunks(GRAM_BLOCK_ROWS)
        .zip(kept.into_par_iter())
        .map(|(block, kept)| {
            BUFFER.with_borrow_mut(|buffer| {
                let mut residuals = Residuals::empty(m, t);
                let mut kept = kept.into_iter();
                for chunk in block.chunks(GRAM_CHUNK_ROWS) {
                    let rows = chunk.len();
                    match kept.next() {
                        Some(z) => {
                            lifter.targets_of(chunk, with_states, &z, buffer)?;
                            let y = buffer.values.get_mut(m * rows..).unwrap_or_default();
                            residuals.absorb(&z, y, rows, wt, with_products);
                        }
                        None => {
                            lifter.columns_into(chunk, with_states, buffer)?;
                            let split = (m * rows).min(buffer.values.len());
                            let (z, y) = buffer.values.split_at_mut(split);
                            residuals.absorb(z, y, rows, wt, with_products);
                        }
                    }
                }
                Ok(residuals)
            })
        })
        .collect::<Result<Vec<Residuals>, KoopmanError>>()?;
    let mut residuals = Residuals::empty(m, t);
    for r in &blocks {
        residuals.merge(r);
    }
    Ok(residuals)
}

/// Both regressions by the normal equations (`gram.rs`): one pass lifts the data and forms
/// the products, in parallel and merged in sample order (the same bits on any number of
/// threads). A second pass over the data (on the regressors kept from the first or lifted
/// again) follows only where the products
/// cannot give the answer: a correction the conditioning calls for, or a residual so small
/// against its targets that computing it from the products would cancel
/// ([`super::gram::PRODUCT_RESIDUAL_MIN_SHARE`]). Where every state is an observable
/// ([`Dictionary::state_observables`]) the output regression is exact: `C` selects them, with
/// a zero residual, and the states are not among the targets. `None` when either regression
/// is too ill-conditioned for the normal equations ([`super::gram::GRAM_MAX_CONDITION`]).
fn regress_by_normal_equations(
    lifter: &Lifter<'_>,
    usable: &[usize],
    (dynamics_setup, output_setup): (Setup<'_>, Setup<'_>),
) -> Result<Option<Regressions>, KoopmanError> {
    let sizes = lifter.sizes;
    let (big_n, n, m) = (sizes.observables, sizes.states, sizes.regressors());
    let selection = lifter.state_observables.as_deref();
    let with_states = selection.is_none();
    let t = if with_states { big_n + n } else { big_n };
    // The lifted regressors are kept for a second pass where lifting is dear: a thin-plate
    // value costs a logarithm (lifting 10^5 samples of 48 of them again, even a column at a
    // time, took as long as faulting in the memory that keeping them takes: seven
    // interleaved runs, docs/koopman.md). Monomials are a few products a sample (and seldom
    // need the second pass): they are lifted again.
    let keep =
        lifter.expensive && usable.len() * m * std::mem::size_of::<f64>() <= LIFTED_CACHE_BYTES;
    let (gram, kept) = gram_pass(lifter, usable, (with_states, t), keep)?;
    let Some(dynamics) = NormalEquations::factor(&gram, m, dynamics_setup)? else {
        return Ok(None);
    };
    // The output regression's conditioning is reported either way, and refused as the
    // others are; the states being observables makes its solution exact, not its problem
    // well-posed.
    let Some(output) = NormalEquations::factor(&gram, big_n, output_setup)? else {
        return Ok(None);
    };
    let gt = dynamics.solve(gram.products(m, 0..big_n));
    let mut lifted_sq = gram.residual_sq(&gt, 0..big_n);
    let (ct, mut state_sq) = match selection {
        Some(columns) => {
            let mut ct = DMatrix::zeros(big_n, n);
            for (state, &c) in columns.iter().enumerate() {
                if let Some(entry) = ct.get_mut((c, state)) {
                    *entry = 1.0;
                }
            }
            (ct, Some(0.0))
        }
        None => {
            let ct = output.solve(gram.products(big_n, big_n..t));
            let sq = gram.residual_sq(&ct, big_n..t);
            (ct, sq)
        }
    };
    let correct_output = with_states && output.needs_correction();
    let second_pass =
        dynamics.needs_correction() || correct_output || lifted_sq.is_none() || state_sq.is_none();
    let (gt, ct) = if second_pass {
        // Each target's residual under both first solutions, `W = [G; C 0]` (`t x m`) at
        // once, and `Z E^T` for the corrections.
        let mut wt = DMatrix::zeros(m, t);
        wt.view_mut((0, 0), (m, big_n)).copy_from(&gt);
        if with_states {
            wt.view_mut((0, big_n), (big_n, n)).copy_from(&ct);
        }
        let with_products = dynamics.needs_correction() || correct_output;
        let residual = residual_pass(lifter, usable, (with_states, kept), &wt, with_products)?;
        let squared = |columns: std::ops::Range<usize>| -> f64 {
            residual
                .column_sq
                .get(columns)
                .map_or(0.0, |c| c.iter().sum())
        };
        let ze = |rows: usize, columns: std::ops::Range<usize>| {
            residual
                .ze
                .view((0, columns.start), (rows, columns.len()))
                .into_owned()
        };
        let (gt, sq) = if dynamics.needs_correction() {
            dynamics.correct(&gt, ze(m, 0..big_n), squared(0..big_n))
        } else {
            (gt, squared(0..big_n))
        };
        lifted_sq = Some(sq);
        let ct = if with_states {
            let (ct, sq) = if correct_output {
                output.correct(&ct, ze(big_n, big_n..t), squared(big_n..t))
            } else {
                (ct, squared(big_n..t))
            };
            state_sq = Some(sq);
            ct
        } else {
            ct
        };
        (gt, ct)
    } else {
        (gt, ct)
    };
    let samples = gram.samples();
    Ok(Some(Regressions {
        g: gt.transpose(),
        dynamics: dynamics.conditioning,
        c: ct.transpose(),
        output: output.conditioning,
        lifted_residual_rms: mean_sqrt(lifted_sq.unwrap_or(0.0), samples, big_n),
        state_residual_rms: mean_sqrt(state_sq.unwrap_or(0.0), samples, n),
    }))
}

/// Both regressions from one [`Triangle`] of `[X_lift; U; W]^T` with the targets
/// `[X'_lift; X]^T`, lifted and reduced [`QR_CHUNK_ROWS`] transitions at a time in parallel
/// and merged in sample order (the same bits on any number of threads).
fn regress_by_triangles(
    lifter: &Lifter<'_>,
    usable: &[usize],
    (dynamics_setup, output_setup): (Setup<'_>, Setup<'_>),
) -> Result<Regressions, KoopmanError> {
    let sizes = lifter.sizes;
    let (samples, big_n, n, m) = (
        usable.len(),
        sizes.observables,
        sizes.states,
        sizes.regressors(),
    );
    let triangles = usable
        .par_chunks(QR_CHUNK_ROWS)
        .map(|chunk| {
            let (zt, targets) = lifter.rows(chunk)?.matrices(sizes);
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
    Ok(Regressions {
        g,
        dynamics,
        c,
        output,
        lifted_residual_rms: mean_sqrt(lifted_sq, samples, big_n),
        state_residual_rms: mean_sqrt(state_sq, samples, n),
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
/// [`takes_direct_svd`] for the routes; the output regression `C` stays plain least squares, since the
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
    let lifter = Lifter::new(dictionary, data, sizes);
    let regressions = if takes_direct_svd(dictionary, usable.len()) {
        regress_directly(&lifter, &usable, setups)?
    } else {
        match regress_by_normal_equations(&lifter, &usable, setups)? {
            Some(regressions) => regressions,
            None => regress_by_triangles(&lifter, &usable, setups)?,
        }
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::indexing_slicing)]

    use nalgebra::DMatrix;

    use super::{Regressions, regress_by_normal_equations, regress_by_triangles};
    use crate::koopman::data::{SignalNames, Transitions};
    use crate::koopman::delay::History;
    use crate::koopman::lifted::{LiftedColumns, Lifter, Sizes, usable_transitions};
    use crate::koopman::{Dictionary, Regression};

    /// Episodes of a forced Van der Pol-like map (explicit Euler, so no integrator is
    /// needed), two states, two inputs, one disturbance, each sample continuing the last.
    fn episodes(count: usize, length: usize) -> Transitions<'static> {
        let names = SignalNames {
            states: vec!["p".into(), "v".into()],
            inputs: vec!["f".into(), "g".into()],
            disturbances: vec!["d".into()],
        };
        let mut data = Transitions::new(names);
        let mut seed = 0.375_f64;
        let mut next = || {
            seed = (seed * 9301.0 + 0.2113).fract();
            seed
        };
        for episode in 0..count {
            let mut x = vec![4.0 * next() - 2.0, 6.0 * next() - 3.0];
            for _ in 0..length {
                let (f, g, d) = (4.0 * next() - 2.0, next(), 0.5 * next());
                let h = 0.1;
                let x1 = vec![
                    x[0] + h * x[1],
                    x[1] + h * ((1.0 - x[0] * x[0]) * x[1] - x[0] + f + 0.5 * g * x[0] + d),
                ];
                data.push(&x, [f, g], [d], &x1, episode).unwrap();
                x = x1;
            }
        }
        data
    }

    fn dictionary(spec: &str, data: &Transitions) -> Dictionary {
        let d =
            Dictionary::from_spec_signals(spec, &data.names.states, &data.names.inputs).unwrap();
        d.placed(&data.x0).unwrap()
    }

    fn sizes(d: &Dictionary) -> Sizes {
        Sizes {
            observables: d.len(),
            inputs: 2,
            disturbances: 1,
            states: 2,
        }
    }

    fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    #[test]
    fn the_lifted_rows_are_each_transitions_own_lifting() {
        // With delays and radial basis functions: the copy of the next row's lifted state
        // must be what lifting the transition's end gives, past included.
        let data = episodes(5, 40);
        for spec in [
            "degree:2+tps:6",
            "degree:1+delay:3",
            "degree:3+gauss:4+delay:2:p",
        ] {
            let d = dictionary(spec, &data);
            let depth = d.delays.as_ref().map_or(0, |x| x.depth);
            let usable = usable_transitions(depth, &data);
            let lifter = Lifter::new(&d, &data, sizes(&d));
            let (zt, targets) = lifter.rows(&usable).unwrap().matrices(lifter.sizes);
            for (row, &k) in usable.iter().enumerate() {
                let past_x: Vec<Vec<f64>> = (0..=depth)
                    .map(|j| data.x0.get(k - j).unwrap().to_vec())
                    .collect();
                let past_u: Vec<Vec<f64>> = (0..=depth)
                    .map(|j| data.u.get(k - j).unwrap().to_vec())
                    .collect();
                let (z0, z1) = if depth == 0 {
                    (
                        d.lift(data.x0.get(k).unwrap()).unwrap(),
                        d.lift(data.x1.get(k).unwrap()).unwrap(),
                    )
                } else {
                    let before = History {
                        states: &past_x[1..],
                        inputs: &past_u[1..],
                    };
                    let after = History {
                        states: &past_x,
                        inputs: &past_u,
                    };
                    (
                        d.lift_with_history(data.x0.get(k).unwrap(), before)
                            .unwrap(),
                        d.lift_with_history(data.x1.get(k).unwrap(), after).unwrap(),
                    )
                };
                for i in 0..d.len() {
                    assert_eq!(zt[(row, i)].to_bits(), z0[i].to_bits(), "{spec} z0 {k} {i}");
                    assert_eq!(
                        targets[(row, i)].to_bits(),
                        z1[i].to_bits(),
                        "{spec} z1 {k} {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_lifted_columns_are_the_lifted_rows() {
        // Column by column (monomials and radial functions through `lift_columns`, delays a
        // row at a time), in chunks that cut episodes, with and without the states: the same
        // bits as the rows, and the targets rebuilt from kept regressors the same again. The
        // one-transition episodes take the column-wise lifting of every successor.
        let logged = episodes(7, 50);
        let independent = episodes(300, 1);
        // Within an episode, successors that are not the next row's state (a log given as
        // transitions with episode numbers that do not hold): each is lifted itself.
        let mut glitched = episodes(7, 50);
        for (k, x1) in glitched.x1.iter_mut().enumerate() {
            if k % 23 == 5 {
                x1[0] += 1e-3;
            }
        }
        for (data, spec) in [
            (&glitched, "degree:3"),
            (&logged, "degree:3"),
            (&logged, "degree:2+tps:6"),
            (&logged, "degree:1+delay:3"),
            (&logged, "degree:3+gauss:4+delay:2:p"),
            (&independent, "degree:3"),
            (&independent, "degree:2+tps:6"),
            (&independent, "degree:2+gauss:4"),
        ] {
            let d = dictionary(spec, data);
            let depth = d.delays.as_ref().map_or(0, |x| x.depth);
            let usable = usable_transitions(depth, data);
            assert!(usable.len() >= 200, "{spec}: {} usable", usable.len());
            let lifter = Lifter::new(&d, data, sizes(&d));
            let (zt, targets) = lifter.rows(&usable).unwrap().matrices(lifter.sizes);
            let (m, big_n) = (lifter.sizes.regressors(), lifter.sizes.observables);
            for with_states in [false, true] {
                let t = big_n + if with_states { 2 } else { 0 };
                let mut columns = LiftedColumns::default();
                let mut again = LiftedColumns::default();
                let mut row = 0;
                for chunk in usable.chunks(37) {
                    lifter
                        .columns_into(chunk, with_states, &mut columns)
                        .unwrap();
                    let rows = chunk.len();
                    let z = columns.values[..m * rows].to_vec();
                    lifter
                        .targets_of(chunk, with_states, &z, &mut again)
                        .unwrap();
                    for r in 0..rows {
                        for c in 0..m {
                            let v = columns.values[c * rows + r];
                            assert_eq!(v.to_bits(), zt[(row + r, c)].to_bits(), "{spec} z {r} {c}");
                        }
                        for c in 0..t {
                            let v = columns.values[(m + c) * rows + r];
                            let w = again.values[(m + c) * rows + r];
                            let want = targets[(row + r, c)];
                            assert_eq!(v.to_bits(), want.to_bits(), "{spec} y {r} {c}");
                            assert_eq!(w.to_bits(), want.to_bits(), "{spec} kept {r} {c}");
                        }
                    }
                    row += rows;
                }
            }
        }
    }

    #[test]
    fn the_normal_equations_give_the_householder_triangles_regressions() {
        let data = episodes(60, 400);
        let names: Vec<String> = (0..60).map(|i| format!("r{i}")).collect();
        for (spec, ridge, corrected) in [
            // Five regressors: the products by dot products, not matrixmultiply's kernel.
            ("degree:1", None, false),
            ("degree:3", None, false),
            ("degree:2+tps:12", None, true),
            ("degree:2+tps:12", Some(1e-7), true),
        ] {
            let d = dictionary(spec, &data);
            let usable = usable_transitions(0, &data);
            let lifter = Lifter::new(&d, &data, sizes(&d));
            let setups = (
                (Regression::Dynamics, ridge, names.as_slice()),
                (Regression::Output, None, names.as_slice()),
            );
            let normal: Regressions = regress_by_normal_equations(&lifter, &usable, setups)
                .unwrap()
                .unwrap();
            let householder = regress_by_triangles(&lifter, &usable, setups).unwrap();
            let needs = normal.dynamics.condition_scaled.powi(2) * f64::EPSILON
                > super::super::gram::CORRECTION_THRESHOLD;
            assert_eq!(needs, corrected, "{spec}: {:?}", normal.dynamics);
            for (a, b, what) in [
                (&normal.g, &householder.g, "G"),
                (&normal.c, &householder.c, "C"),
            ] {
                let e = relative(a, b);
                assert!(e < 1e-10, "{spec} {ridge:?}: {what} differs by {e:e}");
            }
            for (a, b) in [
                (
                    normal.dynamics.condition_scaled,
                    householder.dynamics.condition_scaled,
                ),
                (
                    normal.dynamics.condition_raw,
                    householder.dynamics.condition_raw,
                ),
                (normal.output.sigma_min, householder.output.sigma_min),
                (normal.lifted_residual_rms, householder.lifted_residual_rms),
            ] {
                assert!((a - b).abs() <= 1e-6 * b, "{spec}: {a} against {b}");
            }
            // The states are observables: both reconstruct them to rounding.
            assert!(
                normal.state_residual_rms < 1e-12,
                "{}",
                normal.state_residual_rms
            );
        }
    }
}
