//! Extended dynamic mode decomposition: [`Transitions`] + [`Dictionary`] → [`Predictor`]
//! (`[A, b_u, b_d] = X'_lift pinv([X_lift; u; w])`, `C = X pinv(X_lift)`, paper eq. 11),
//! with an SVD pseudo-inverse whose rank tolerance and conditioning are reported.

use nalgebra::{DMatrix, DVector, SVD};

use super::data::Transitions;
use super::dictionary::Dictionary;
use super::error::{KoopmanError, Regression};
use super::predictor::{
    Conditioning, FitInfo, PlantSignature, Predictor, PredictorKind, PredictorParts,
};
use crate::plant::Plant;

/// Convergence threshold handed to nalgebra's SVD iterations (machine precision: the SVD
/// itself should be as accurate as it can be; the rank decision is [`rank_tolerance`]'s).
const SVD_EPS: f64 = f64::EPSILON;
/// Iteration cap of the SVD (0 = until convergence; the Golub–Kahan iteration converges for
/// every finite matrix, and a cap would only turn a slow case into a failure).
const SVD_MAX_ITER: usize = 0;

/// The rank tolerance on singular values: `max(rows, cols) * eps * sigma_max`, the default of
/// MATLAB's `pinv` and NumPy's `matrix_rank`: singular values below it are rounding noise.
pub fn rank_tolerance(rows: usize, cols: usize, sigma_max: f64) -> f64 {
    (rows.max(cols) as f64) * f64::EPSILON * sigma_max
}

/// The least-squares solution `G` of `G Z ≈ Y` for `Z` given by its transpose `zt`
/// (`samples x m`) and `Y` by its transpose `yt` (`samples x p`), through the SVD of the
/// column-scaled `zt`.
///
/// Each row of `Z` is scaled to unit RMS before the SVD and the scaling is undone after:
/// the least-squares solution of a full-rank problem does not change, but monomials of
/// degree 3 in temperatures of 10..40 degC are 10^4 times larger than the linear ones, and
/// the scaling removes that factor from the condition number the solve sees.
pub(crate) fn solve_least_squares(
    zt: DMatrix<f64>,
    yt: &DMatrix<f64>,
    matrix: Regression,
) -> Result<(DMatrix<f64>, Conditioning), KoopmanError> {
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
        });
    }
    let raw_sv = SVD::try_new(zt.clone(), false, false, SVD_EPS, SVD_MAX_ITER)
        .ok_or(KoopmanError::Svd { matrix })?
        .singular_values;
    let mut scaled = zt;
    for (mut col, s) in scaled.column_iter_mut().zip(&scales) {
        col /= *s;
    }
    let svd = SVD::try_new(scaled, true, true, SVD_EPS, SVD_MAX_ITER)
        .ok_or(KoopmanError::Svd { matrix })?;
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
    if rank < m {
        return Err(KoopmanError::RankDeficient {
            matrix,
            rank,
            expected: m,
            tolerance,
        });
    }
    let (Some(u), Some(v_t)) = (&svd.u, &svd.v_t) else {
        return Err(KoopmanError::Svd { matrix });
    };
    // zt = U S V^T, so pinv(zt) = V S^-1 U^T and G^T = pinv(zt) Y^T.
    let uty = u.tr_mul(yt); // m x p
    let mut s_inv_uty = uty;
    for (mut row, s) in s_inv_uty.row_iter_mut().zip(sv.iter()) {
        row /= *s;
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

/// Fits an EDMD predictor of `plant`'s transitions `data` over `dictionary` (period
/// `period_s`). The returned predictor has no validation yet (see
/// [`super::validate::validate`]).
pub fn fit_edmd(
    plant: &Plant,
    dictionary: &Dictionary,
    data: &Transitions,
    period_s: f64,
) -> Result<Predictor, KoopmanError> {
    let n = plant.dim();
    let big_n = dictionary.len();
    let k = data.len();
    let x_lift = lifted_rows(dictionary, &data.x0)?; // K x N
    let x_lift_next = lifted_rows(dictionary, &data.x1)?; // K x N

    // [X_lift; u; w]^T
    let mut zt = DMatrix::zeros(k, big_n + 2);
    zt.columns_mut(0, big_n).copy_from(&x_lift);
    zt.column_mut(big_n)
        .copy_from(&DVector::from_column_slice(&data.u));
    zt.column_mut(big_n + 1)
        .copy_from(&DVector::from_column_slice(&data.w));
    let (g, dynamics) = solve_least_squares(zt.clone(), &x_lift_next, Regression::Dynamics)?;
    let a = g.columns(0, big_n).into_owned();
    let b_u = g.column(big_n).into_owned();
    let b_d = g.column(big_n + 1).into_owned();

    let x = state_rows(&data.x0, n);
    let (c, output) = solve_least_squares(x_lift.clone(), &x, Regression::Output)?;

    let lifted_residual = &x_lift_next - &zt * g.transpose();
    let state_residual = &x - &x_lift * c.transpose();
    let w_first = data.w.first().copied().unwrap_or(0.0);
    let constant_disturbance = data.w.iter().all(|w| *w == w_first);

    let signature = PlantSignature::of(plant);
    Predictor::from_parts(
        PredictorParts {
            kind: PredictorKind::Edmd,
            period_s,
            signature,
            observables: dictionary.clone(),
            a,
            b_u,
            b_d,
            c,
            offset: None,
            fit: FitInfo {
                plant: plant.name().to_owned(),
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
            },
        },
        "<fit>",
    )
}
