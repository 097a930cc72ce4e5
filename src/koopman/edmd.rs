//! Extended dynamic mode decomposition with control: [`Transitions`] + [`Dictionary`] →
//! [`Predictor`] (`[A, B, E] = X'_lift pinv([X_lift; U; W])` for any number of inputs and
//! disturbances, `C = X pinv(X_lift)`, paper eq. 11), with an SVD pseudo-inverse (optionally
//! ridge-regularised) whose rank tolerance and conditioning are reported.

use nalgebra::{DMatrix, SVD};

use super::data::Transitions;
use super::delay::History;
use super::dictionary::Dictionary;
use super::error::{DataError, KoopmanError, Regression, SignalKind};
use super::predictor::{
    Conditioning, FitInfo, Predictor, PredictorKind, PredictorParts, Signature,
};

/// Convergence threshold handed to nalgebra's SVD iterations (machine precision: the SVD
/// itself should be as accurate as it can be; the rank decision is [`rank_tolerance`]'s).
const SVD_EPS: f64 = f64::EPSILON;
/// Iteration cap of the SVD (0 = until convergence; the Golub–Kahan iteration converges for
/// every finite matrix, and a cap would only turn a slow case into a failure).
const SVD_MAX_ITER: usize = 0;

/// Up to this many samples the regression takes the SVD of the whole (scaled) regressor;
/// above it, the SVD of the triangle of its QR decomposition, built chunk by chunk
/// ([`triangle_by_chunks`]). The two give the same solution to rounding (test
/// `the_chunked_qr_solves_like_the_direct_svd`), but not the same bits, and every fit
/// published so far (the paper's 10 000 transitions, the case studies, the documented tables)
/// is at or below this size, so their predictor files are unchanged. Above it the tall SVD,
/// its `samples x m` factor `U` and the copy for the raw condition number dominate the cost
/// and memory of a fit (docs/koopman.md, "Beside pykoopman").
pub const DIRECT_SVD_MAX_SAMPLES: usize = 20_000;

/// Rows of the regressor added to the triangle per QR step of [`triangle_by_chunks`]: large
/// against the at most a few hundred unknowns (so the repeated triangle costs a few per cent),
/// small against the samples (so no step holds more than a few MB).
const QR_CHUNK_ROWS: usize = 2048;

/// The triangle `R` (`m x m`) of the QR decomposition of `zt D^-1` (`D` = the column
/// `scales`) and the first `m` rows of `Q^T yt`, by Householder QR of the running triangle
/// stacked on [`QR_CHUNK_ROWS`] new rows at a time: `zt D^-1 = Q R`, so the singular values
/// and right singular vectors of `R` are those of the scaled regressor and
/// `pinv(zt D^-1) yt = pinv(R) (Q^T yt)`. Needs `samples >= m` (checked by the caller).
fn triangle_by_chunks(
    zt: &DMatrix<f64>,
    yt: &DMatrix<f64>,
    scales: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>) {
    let (samples, m) = zt.shape();
    let p = yt.ncols();
    let mut r = DMatrix::zeros(0, m);
    let mut qty = DMatrix::zeros(0, p);
    let mut start = 0;
    while start < samples {
        let rows = QR_CHUNK_ROWS.min(samples - start);
        let top = r.nrows();
        let mut stack = DMatrix::zeros(top + rows, m);
        stack.rows_mut(0, top).copy_from(&r);
        stack.rows_mut(top, rows).copy_from(&zt.rows(start, rows));
        for (mut col, s) in stack.columns_mut(0, m).column_iter_mut().zip(scales) {
            col.rows_mut(top, rows).scale_mut(1.0 / *s);
        }
        let mut rhs = DMatrix::zeros(top + rows, p);
        rhs.rows_mut(0, top).copy_from(&qty);
        rhs.rows_mut(top, rows).copy_from(&yt.rows(start, rows));
        let qr = stack.qr();
        qr.q_tr_mul(&mut rhs);
        r = qr.r();
        let kept = r.nrows();
        qty = rhs.rows(0, kept).into_owned();
        start += rows;
    }
    (r, qty)
}

/// The rank tolerance on singular values: `max(rows, cols) * eps * sigma_max`, the default of
/// MATLAB's `pinv` and NumPy's `matrix_rank`: singular values below it are rounding noise.
pub fn rank_tolerance(rows: usize, cols: usize, sigma_max: f64) -> f64 {
    (rows.max(cols) as f64) * f64::EPSILON * sigma_max
}

/// The least-squares solution `G` of `G Z ≈ Y` for `Z` given by its transpose `zt`
/// (`samples x m`) and `Y` by its transpose `yt` (`samples x p`), through the SVD of the
/// column-scaled `zt`.
///
/// With `ridge = Some(lambda)`, `lambda > 0`, the Tikhonov solution of the scaled problem,
/// `min |Y - G_s Z_s|^2 + lambda K |G_s|^2` (`K` samples, so that `lambda` is relative to the
/// unit mean square of every scaled regressor): each singular value's `1 / s` becomes
/// `s / (s^2 + lambda K)`, and a rank below `m` is no longer an error.
///
/// Each row of `Z` is scaled to unit RMS before the SVD and the scaling is undone after:
/// the least-squares solution of a full-rank problem does not change, but monomials of
/// degree 3 in temperatures of 10..40 degC are 10^4 times larger than the linear ones, and
/// the scaling removes that factor from the condition number the solve sees.
pub(crate) fn solve_least_squares(
    zt: DMatrix<f64>,
    yt: &DMatrix<f64>,
    matrix: Regression,
    ridge: Option<f64>,
    names: &[String],
) -> Result<(DMatrix<f64>, Conditioning), KoopmanError> {
    let direct = zt.nrows() <= DIRECT_SVD_MAX_SAMPLES;
    least_squares(zt, yt, (matrix, ridge, names), direct)
}

/// [`solve_least_squares`] by the direct SVD (`direct`) or the chunked QR.
fn least_squares(
    zt: DMatrix<f64>,
    yt: &DMatrix<f64>,
    (matrix, ridge, names): (Regression, Option<f64>, &[String]),
    direct: bool,
) -> Result<(DMatrix<f64>, Conditioning), KoopmanError> {
    let name = |i: usize| {
        names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("row {}", i + 1))
    };
    let lambda = match ridge {
        Some(l) if !(l.is_finite() && l >= 0.0) => {
            return Err(DataError::BadRidge { lambda: l }.into());
        }
        Some(l) if l > 0.0 => Some(l),
        _ => None,
    };
    let (samples, m) = zt.shape();
    if samples < m {
        return Err(KoopmanError::TooFewSamples {
            got: samples,
            need: m,
        });
    }
    let scales: Vec<f64> = zt
        .column_iter()
        .map(|c| (c.norm_squared() / samples as f64).sqrt())
        .collect();
    if scales.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        // A row that is identically zero (or not finite): rank deficient before any SVD.
        return Err(KoopmanError::RankDeficient {
            matrix,
            rank: scales.iter().filter(|s| s.is_finite() && **s > 0.0).count(),
            expected: m,
            tolerance: 0.0,
            suspect: name(
                scales
                    .iter()
                    .position(|s| !(s.is_finite() && *s > 0.0))
                    .unwrap_or(0),
            ),
        });
    }
    // Either the SVD of the whole scaled regressor, with `U^T Y` from its `U`, or that of the
    // triangle of its QR decomposition, with `U_R^T (Q^T Y)`: the same singular values,
    // right singular vectors and `U^T Y` (see `DIRECT_SVD_MAX_SAMPLES`).
    let (raw_sv, svd, uty) = if direct {
        let raw_sv = SVD::try_new(zt.clone(), false, false, SVD_EPS, SVD_MAX_ITER)
            .ok_or(KoopmanError::Svd { matrix })?
            .singular_values;
        let mut scaled = zt;
        for (mut col, s) in scaled.column_iter_mut().zip(&scales) {
            col /= *s;
        }
        let svd = SVD::try_new(scaled, true, true, SVD_EPS, SVD_MAX_ITER)
            .ok_or(KoopmanError::Svd { matrix })?;
        let uty = svd.u.as_ref().map(|u| u.tr_mul(yt));
        (raw_sv, svd, uty)
    } else {
        let (r, qty) = triangle_by_chunks(&zt, yt, &scales);
        drop(zt);
        // zt = Q R D: the raw singular values are those of R D.
        let mut raw = r.clone();
        for (mut col, s) in raw.column_iter_mut().zip(&scales) {
            col *= *s;
        }
        let raw_sv = SVD::try_new(raw, false, false, SVD_EPS, SVD_MAX_ITER)
            .ok_or(KoopmanError::Svd { matrix })?
            .singular_values;
        let svd = SVD::try_new(r, true, true, SVD_EPS, SVD_MAX_ITER)
            .ok_or(KoopmanError::Svd { matrix })?;
        let uty = svd.u.as_ref().map(|u| u.tr_mul(&qty));
        (raw_sv, svd, uty)
    };
    let sv = &svd.singular_values;
    let sigma_max = sv.max();
    let sigma_min = sv.min();
    let tolerance = rank_tolerance(samples, m, sigma_max);
    let rank = sv.iter().filter(|s| **s > tolerance).count();
    let conditioning = Conditioning {
        rows: m,
        rank,
        rank_tolerance: tolerance,
        sigma_max,
        sigma_min,
        condition_scaled: sigma_max / sigma_min,
        condition_raw: raw_sv.max() / raw_sv.min(),
    };
    if rank < m && lambda.is_none() {
        // The right singular vector of the smallest singular value: its largest entry is the
        // row the data determine least.
        let weakest = sv.imin();
        let suspect = svd
            .v_t
            .as_ref()
            .map(|v| v.row(weakest).iamax_full().1)
            .map_or_else(|| name(0), name);
        return Err(KoopmanError::RankDeficient {
            matrix,
            rank,
            expected: m,
            tolerance,
            suspect,
        });
    }
    let (Some(uty), Some(v_t)) = (uty, &svd.v_t) else {
        return Err(KoopmanError::Svd { matrix });
    };
    // zt = U S V^T, so pinv(zt) = V S^-1 U^T and G^T = pinv(zt) Y^T; uty is U^T Y^T (m x p).
    let mut s_inv_uty = uty;
    match lambda {
        None => {
            for (mut row, s) in s_inv_uty.row_iter_mut().zip(sv.iter()) {
                row /= *s;
            }
        }
        Some(l) => {
            let shift = l * samples as f64;
            for (mut row, s) in s_inv_uty.row_iter_mut().zip(sv.iter()) {
                row *= *s / (s * s + shift);
            }
        }
    }
    let gt_scaled = v_t.tr_mul(&s_inv_uty); // m x p
    let mut gt = gt_scaled;
    for (mut row, s) in gt.row_iter_mut().zip(&scales) {
        row /= *s;
    }
    Ok((gt.transpose(), conditioning))
}

/// `samples x N` matrix of lifted states (rows = samples).
fn lifted_rows(dictionary: &Dictionary, states: &[Vec<f64>]) -> Result<DMatrix<f64>, KoopmanError> {
    let big_n = dictionary.len();
    let mut m = DMatrix::zeros(states.len(), big_n);
    for (mut row, x) in m.row_iter_mut().zip(states) {
        let z = dictionary.lift(x)?;
        row.copy_from(&z.transpose());
    }
    Ok(m)
}

/// The lifted rows (before and after) of the transitions that have `depth` predecessors in
/// their episode, whose states and inputs are the delayed observables, and those transitions.
/// (The first `depth` transitions of every episode have no such past and are left out.)
fn delayed_rows(
    dictionary: &Dictionary,
    depth: usize,
    data: &Transitions,
) -> Result<(DMatrix<f64>, DMatrix<f64>, Transitions), KoopmanError> {
    let mut kept = Transitions::new(data.names.clone());
    let (mut z0, mut z1) = (Vec::new(), Vec::new());
    let mut start = 0;
    for k in 0..data.len() {
        let (Some(x0), Some(u), Some(w), Some(x1), Some(&e)) = (
            data.x0.get(k),
            data.u.get(k),
            data.w.get(k),
            data.x1.get(k),
            data.episode.get(k),
        ) else {
            break;
        };
        if k > 0 && data.episode.get(k - 1) != Some(&e) {
            start = k;
        }
        if k - start < depth {
            continue;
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
        z0.push(dictionary.lift_with_history(x0, before)?);
        z1.push(dictionary.lift_with_history(x1, after)?);
        kept.push(x0.clone(), u.clone(), w.clone(), x1.clone(), e);
    }
    let big_n = dictionary.len();
    let rows = |z: &[nalgebra::DVector<f64>]| {
        DMatrix::from_row_iterator(z.len(), big_n, z.iter().flat_map(|v| v.iter().copied()))
    };
    Ok((rows(&z0), rows(&z1), kept))
}

fn state_rows(states: &[Vec<f64>], n: usize) -> DMatrix<f64> {
    DMatrix::from_row_iterator(
        states.len(),
        n,
        states.iter().flat_map(|x| x.iter().copied()),
    )
}

fn rms(m: &DMatrix<f64>) -> f64 {
    (m.norm_squared() / (m.len().max(1) as f64)).sqrt()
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
/// `solve_least_squares`; the output regression `C` stays plain least squares, since the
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
    let n = signature.states.len();
    let (m, p) = (signature.inputs.len(), signature.disturbances.len());
    let big_n = dictionary.len();
    let kept;
    let (x_lift, x_lift_next, data) = match &dictionary.delays {
        // K x N each.
        None => (
            lifted_rows(dictionary, &data.x0)?,
            lifted_rows(dictionary, &data.x1)?,
            data,
        ),
        Some(d) => {
            let (z0, z1, t) = delayed_rows(dictionary, d.depth, data)?;
            kept = t;
            (z0, z1, &kept)
        }
    };
    let k = data.len();

    // [X_lift; U; W]^T, columns in that order (for the paper's one input and one disturbance
    // the regressor of eq. 11, entry for entry).
    let mut zt = DMatrix::zeros(k, big_n + m + p);
    zt.columns_mut(0, big_n).copy_from(&x_lift);
    for (i, (u, w)) in data.u.iter().zip(&data.w).enumerate() {
        for (j, v) in u.iter().chain(w).enumerate() {
            if let Some(slot) = zt.get_mut((i, big_n + j)) {
                *slot = *v;
            }
        }
    }
    let state_names: Vec<String> = signature.states.iter().map(|q| q.name.clone()).collect();
    let observable_names = dictionary.names(&state_names);
    let row_names: Vec<String> = observable_names
        .iter()
        .cloned()
        .chain(signature.inputs.iter().map(|q| q.name.clone()))
        .chain(signature.disturbances.iter().map(|q| q.name.clone()))
        .collect();
    let (g, dynamics) = solve_least_squares(
        zt.clone(),
        &x_lift_next,
        Regression::Dynamics,
        ridge,
        &row_names,
    )?;
    let a = g.columns(0, big_n).into_owned();
    let b = g.columns(big_n, m).into_owned();
    let e = g.columns(big_n + m, p).into_owned();

    let x = state_rows(&data.x0, n);
    let (c, output) = solve_least_squares(
        x_lift.clone(),
        &x,
        Regression::Output,
        None,
        &observable_names,
    )?;

    let lifted_residual = &x_lift_next - &zt * g.transpose();
    let state_residual = &x - &x_lift * c.transpose();
    let constant_disturbance = match data.w.first() {
        Some(first) => p > 0 && data.w.iter().all(|w| w == first),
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
                samples: k,
                dynamics: Some(dynamics),
                output: Some(output),
                lifted_residual_rms: Some(rms(&lifted_residual)),
                state_residual_rms: Some(rms(&state_residual)),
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

    use super::{QR_CHUNK_ROWS, Regression, least_squares};
    use crate::koopman::KoopmanError;

    /// A regressor with columns of very different sizes (1, x, x^2, x^3, w, w x of x and w in
    /// [10, 40], as the warm-water monomials) and outputs that are a known map of it plus a little noise.
    fn problem(samples: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut seed = 0.25_f64;
        let mut next = || {
            seed = (seed * 9301.0 + 0.2113).fract();
            seed
        };
        let mut zt = DMatrix::zeros(samples, 6);
        for mut row in zt.row_iter_mut() {
            let (x, w) = (10.0 + 30.0 * next(), 10.0 + 30.0 * next());
            row.copy_from_slice(&[1.0, x, x * x, x * x * x, w, w * x]);
        }
        let g = DMatrix::from_fn(3, 6, |i, j| ((i + 2 * j) as f64).sin());
        let noise = DMatrix::from_fn(samples, 3, |_, _| 1e-3 * (next() - 0.5));
        let yt = &zt * g.transpose() + noise;
        (zt, yt)
    }

    #[test]
    fn the_chunked_qr_solves_like_the_direct_svd() {
        // Several chunks and a partial last one.
        let samples = 2 * QR_CHUNK_ROWS + 77;
        let (zt, yt) = problem(samples);
        let names: Vec<String> = (0..6).map(|i| format!("z{i}")).collect();
        for ridge in [None, Some(1e-6)] {
            let fit = |direct| {
                least_squares(
                    zt.clone(),
                    &yt,
                    (Regression::Dynamics, ridge, &names),
                    direct,
                )
                .unwrap()
            };
            let ((g_svd, c_svd), (g_qr, c_qr)) = (fit(true), fit(false));
            let error = (&g_qr - &g_svd).norm() / g_svd.norm();
            assert!(
                error < 1e-10,
                "relative difference {error:e} (ridge {ridge:?})"
            );
            assert_eq!(c_qr.rank, c_svd.rank);
            for (a, b) in [
                (c_qr.condition_scaled, c_svd.condition_scaled),
                (c_qr.condition_raw, c_svd.condition_raw),
                (c_qr.sigma_max, c_svd.sigma_max),
            ] {
                assert!((a - b).abs() <= 1e-8 * b, "{a} against {b}");
            }
        }
    }

    #[test]
    fn the_chunked_qr_reports_a_rank_deficiency_like_the_direct_svd() {
        let (mut zt, yt) = problem(QR_CHUNK_ROWS + 5);
        // Column 5 a combination of columns 1 and 2.
        let combination = zt.column(1) * 2.0 - zt.column(2) * 0.5;
        zt.column_mut(5).copy_from(&combination);
        let names: Vec<String> = (0..6).map(|i| format!("z{i}")).collect();
        for direct in [true, false] {
            let e = least_squares(
                zt.clone(),
                &yt,
                (Regression::Dynamics, None, &names),
                direct,
            )
            .unwrap_err();
            assert!(
                matches!(
                    e,
                    KoopmanError::RankDeficient {
                        rank: 5,
                        expected: 6,
                        ..
                    }
                ),
                "{e:?}"
            );
        }
    }
}
