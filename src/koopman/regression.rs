//! The least-squares solves of EDMD: `G` with `G Z ≈ Y`, through an SVD of the column-scaled
//! regressor (optionally ridge-regularised), with its rank and conditioning reported.
//!
//! Two routes give the same solution to rounding:
//! - [`solve_least_squares`]: the SVD of the whole regressor, held as one matrix. The paper's
//!   own fit (its 16 observables, [`super::Dictionary::paper`], 10 000 transitions) takes
//!   this route up to [`DIRECT_SVD_MAX_SAMPLES`] samples, so its predictor file keeps the bits
//!   it was published with (see [`takes_direct_svd`]).
//! - [`Triangle`] and [`solve_triangle`]: the regressor is never held. Its rows arrive in
//!   chunks (lifted in parallel, one chunk at a time per thread), each chunk is reduced to the
//!   triangle `R` of its QR decomposition and the matching rows of `Q^T Y`, and the triangles
//!   are merged in sample order. The SVD is then of the `m x m` triangle. One triangle serves
//!   both regressions of a fit: the output regression's regressors are the leading columns of
//!   the dynamics regression's, and the triangle of leading columns is the leading block.
//!   Every other fit takes this route or the normal equations of `gram.rs`, which come first.

use std::ops::Range;

use nalgebra::{DMatrix, DMatrixView, SVD};

use super::error::{DataError, KoopmanError, Regression};
use super::predictor::Conditioning;

/// Convergence threshold handed to nalgebra's SVD iterations (machine precision: the SVD
/// itself should be as accurate as it can be; the rank decision is [`rank_tolerance`]'s).
const SVD_EPS: f64 = f64::EPSILON;
/// Iteration cap of the SVD (0 = until convergence; the Golub–Kahan iteration converges for
/// every finite matrix, and a cap would only turn a slow case into a failure).
const SVD_MAX_ITER: usize = 0;

/// Up to this many samples the paper's fit takes the SVD of the whole (scaled) regressor
/// (`solve_least_squares`); above it, the streamed routes. Above it the tall SVD, its
/// `samples x m` factor `U` and the lifted matrices themselves dominate the cost and memory of
/// a fit (docs/koopman.md, "Beside pykoopman").
pub const DIRECT_SVD_MAX_SAMPLES: usize = 20_000;

/// Whether a fit of `samples` transitions over `dictionary` takes the direct SVD: only the
/// paper's dictionary, at most [`DIRECT_SVD_MAX_SAMPLES`] samples. That is the fit the
/// paper's results (the regression anchors) were computed from, and the direct route keeps
/// its predictor file byte-identical. The streamed routes give the same solution to rounding
/// (`A` within 3.3e-13 relative on the documented fits) and are faster: 14 times at 10^4
/// samples, 0.61 against 8.42 ms (docs/koopman.md, "Small fits"), since a tall SVD with `U` formed sweeps the
/// whole lifted matrix a column at a time, where the normal equations form one `m x m`
/// product with a BLAS-3 kernel.
pub fn takes_direct_svd(dictionary: &super::Dictionary, samples: usize) -> bool {
    samples <= DIRECT_SVD_MAX_SAMPLES && dictionary.is_paper()
}

/// Samples per chunk of the triangle route: each chunk is lifted and reduced to a triangle on
/// its own (one task of the thread pool). Large against the at most a few hundred unknowns (so
/// merging the triangles costs a few per cent), small enough that a chunk's lifted rows stay
/// in a core's cache for the QR.
pub const QR_CHUNK_ROWS: usize = 1024;

/// The rank tolerance on singular values: `max(rows, cols) * eps * sigma_max`, the default of
/// MATLAB's `pinv` and NumPy's `matrix_rank`: singular values below it are rounding noise.
pub fn rank_tolerance(rows: usize, cols: usize, sigma_max: f64) -> f64 {
    (rows.max(cols) as f64) * f64::EPSILON * sigma_max
}

/// What a solve needs besides the numbers: which regression it is (for errors), the ridge
/// parameter, and the names of the regressors (for the rank-deficiency error).
pub(crate) type Setup<'a> = (Regression, Option<f64>, &'a [String]);

/// The ridge parameter and the column scales of a regression with `samples` rows whose
/// columns have squared norms `column_sq`, after the checks every route makes: a valid
/// ridge, at least as many samples as unknowns, and no column identically zero.
pub(crate) fn prepare(
    samples: usize,
    column_sq: impl Iterator<Item = f64>,
    (matrix, ridge, names): Setup<'_>,
) -> Result<(Option<f64>, Vec<f64>), KoopmanError> {
    let lambda = match ridge {
        Some(l) if !(l.is_finite() && l >= 0.0) => {
            return Err(DataError::BadRidge { lambda: l }.into());
        }
        Some(l) if l > 0.0 => Some(l),
        _ => None,
    };
    let scales: Vec<f64> = column_sq.map(|s| (s / samples as f64).sqrt()).collect();
    let m = scales.len();
    if samples < m {
        return Err(KoopmanError::TooFewSamples {
            got: samples,
            need: m,
        });
    }
    // A column that is identically zero or overflows: no SVD could use it, and the fix is
    // that row's, not a direction's.
    if let Some(at) = scales.iter().position(|s| !s.is_finite()) {
        return Err(KoopmanError::RowOverflow {
            matrix,
            row: name(names, at),
        });
    }
    if let Some(zero) = scales.iter().position(|s| *s == 0.0) {
        return Err(KoopmanError::ZeroRow {
            matrix,
            row: name(names, zero),
        });
    }
    Ok((lambda, scales))
}

fn name(names: &[String], i: usize) -> String {
    names
        .get(i)
        .cloned()
        .unwrap_or_else(|| format!("row {}", i + 1))
}

/// The SVD of the scaled regressor (or of its triangle), with what the solution needs.
struct Factored {
    /// The SVD of the column-scaled regressor.
    svd: SVD<f64, nalgebra::Dyn, nalgebra::Dyn>,
    /// The singular values of the unscaled one (for the raw condition number).
    raw_singular_values: nalgebra::DVector<f64>,
    /// `U^T Y^T` (`m x p`).
    uty: DMatrix<f64>,
}

/// `G` from the factored regressor: `G^T = D^-1 V S^+ U^T Y^T`, with `S^+` the inverse or the
/// ridge's `s / (s^2 + lambda K)`; and the conditioning. A rank below `m` without ridge is
/// an error naming the regressor the data determine least.
fn finish(
    factored: Factored,
    samples: usize,
    (lambda, scales): (Option<f64>, &[f64]),
    (matrix, _, names): Setup<'_>,
) -> Result<(DMatrix<f64>, Conditioning), KoopmanError> {
    let Factored {
        svd,
        raw_singular_values: raw_sv,
        uty,
    } = factored;
    let m = scales.len();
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
        // regressor the data determine least.
        let weakest = sv.imin();
        let suspect = svd
            .v_t
            .as_ref()
            .map(|v| v.row(weakest).iamax_full().1)
            .map_or_else(|| name(names, 0), |i| name(names, i));
        return Err(KoopmanError::RankDeficient {
            matrix,
            rank,
            expected: m,
            tolerance,
            suspect,
        });
    }
    let Some(v_t) = &svd.v_t else {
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
    let mut gt = v_t.tr_mul(&s_inv_uty); // m x p
    for (mut row, s) in gt.row_iter_mut().zip(scales) {
        row /= *s;
    }
    Ok((gt.transpose(), conditioning))
}

fn svd(
    m: DMatrix<f64>,
    vectors: bool,
    matrix: Regression,
) -> Result<SVD<f64, nalgebra::Dyn, nalgebra::Dyn>, KoopmanError> {
    SVD::try_new(m, vectors, vectors, SVD_EPS, SVD_MAX_ITER).ok_or(KoopmanError::Svd { matrix })
}

/// The SVDs of `regressor` (rows = samples, or its triangle) unscaled and with its columns
/// divided by `scales`, and `U^T targets`.
fn factor(
    regressor: DMatrix<f64>,
    scales: &[f64],
    targets: DMatrixView<'_, f64>,
    matrix: Regression,
) -> Result<Factored, KoopmanError> {
    let raw_singular_values = svd(regressor.clone(), false, matrix)?.singular_values;
    let mut scaled = regressor;
    for (mut col, s) in scaled.column_iter_mut().zip(scales) {
        col /= *s;
    }
    let svd = svd(scaled, true, matrix)?;
    let Some(uty) = svd.u.as_ref().map(|u| u.tr_mul(&targets)) else {
        return Err(KoopmanError::Svd { matrix });
    };
    Ok(Factored {
        svd,
        raw_singular_values,
        uty,
    })
}

/// The least-squares solution `G` of `G Z ≈ Y` for `Z` given by its transpose `zt`
/// (`samples x m`) and `Y` by its transpose `yt` (`samples x p`), through the SVD of the
/// column-scaled `zt`.
///
/// With a ridge `lambda > 0`, the Tikhonov solution of the scaled problem,
/// `min |Y - G_s Z_s|^2 + lambda K |G_s|^2` (`K` samples, so that `lambda` is relative to the
/// unit mean square of every scaled regressor): each singular value's `1 / s` becomes
/// `s / (s^2 + lambda K)`, and a rank below `m` is no longer an error.
///
/// Each column of `zt` is scaled to unit RMS before the SVD and the scaling is undone after:
/// the least-squares solution of a full-rank problem does not change, but monomials of
/// degree 3 in temperatures of 10..40 degC are 10^4 times larger than the linear ones, and
/// the scaling removes that factor from the condition number the solve sees.
pub(crate) fn solve_least_squares(
    zt: DMatrix<f64>,
    yt: &DMatrix<f64>,
    setup: Setup<'_>,
) -> Result<(DMatrix<f64>, Conditioning), KoopmanError> {
    let matrix = setup.0;
    let samples = zt.nrows();
    let (lambda, scales) = prepare(samples, zt.column_iter().map(|c| c.norm_squared()), setup)?;
    let factored = factor(zt, &scales, yt.as_view(), matrix)?;
    finish(factored, samples, (lambda, &scales), setup)
}

/// A regression's rows reduced to a triangle: `Z^T = Q R` over the rows seen so far, with
/// `Q^T Y^T` and the squared norms the solve and the residuals need. Built by
/// [`Triangle::absorb`] on chunks of rows and [`Triangle::merge`] of triangles of consecutive
/// chunks; Householder QR, unscaled (column scaling commutes with it: the triangle of
/// `Z^T D^-1` is `R D^-1`, which [`solve_triangle`] forms with the scales of all samples).
#[derive(Clone, Debug)]
pub(crate) struct Triangle {
    /// `R`: `min(samples, m) x m`, upper triangular.
    r: DMatrix<f64>,
    /// The first rows of `Q^T Y^T`, as many as `r` has (`.. x p`).
    qty: DMatrix<f64>,
    /// Per target column: the squared norm of its part orthogonal to every regressor (the
    /// rows of `Q^T Y^T` beyond `r`'s, folded away).
    perp_sq: Vec<f64>,
    /// Per regressor column: its squared norm (for the scales).
    column_sq: Vec<f64>,
    /// Rows seen.
    samples: usize,
}

impl Triangle {
    /// The triangle of no rows, for `m` regressors and `p` targets.
    pub(crate) fn empty(m: usize, p: usize) -> Triangle {
        Triangle {
            r: DMatrix::zeros(0, m),
            qty: DMatrix::zeros(0, p),
            perp_sq: vec![0.0; p],
            column_sq: vec![0.0; m],
            samples: 0,
        }
    }

    /// Adds the rows `zt` (regressors) and `yt` (their targets).
    pub(crate) fn absorb(&mut self, zt: DMatrixView<'_, f64>, yt: DMatrixView<'_, f64>) {
        for (sq, col) in self.column_sq.iter_mut().zip(zt.column_iter()) {
            *sq += col.norm_squared();
        }
        self.samples += zt.nrows();
        self.fold(zt, yt);
    }

    /// Adds the rows `other` was built from (which come after this one's, in sample order).
    pub(crate) fn merge(&mut self, other: &Triangle) {
        for (a, b) in self.column_sq.iter_mut().zip(&other.column_sq) {
            *a += b;
        }
        for (a, b) in self.perp_sq.iter_mut().zip(&other.perp_sq) {
            *a += b;
        }
        self.samples += other.samples;
        self.fold(other.r.as_view(), other.qty.as_view());
    }

    /// The triangle of `[R; rows]` and the matching `Q^T [Q^T Y; targets]`; what falls below
    /// the new triangle is orthogonal to every regressor and goes into `perp_sq`.
    fn fold(&mut self, rows: DMatrixView<'_, f64>, targets: DMatrixView<'_, f64>) {
        let (top, m, p) = (self.r.nrows(), self.r.ncols(), self.qty.ncols());
        let added = rows.nrows();
        let mut stack = DMatrix::zeros(top + added, m);
        stack.rows_mut(0, top).copy_from(&self.r);
        stack.rows_mut(top, added).copy_from(&rows);
        let mut rhs = DMatrix::zeros(top + added, p);
        rhs.rows_mut(0, top).copy_from(&self.qty);
        rhs.rows_mut(top, added).copy_from(&targets);
        let qr = stack.qr();
        qr.q_tr_mul(&mut rhs);
        self.r = qr.r();
        let kept = self.r.nrows();
        let below = rhs.rows(kept, rhs.nrows() - kept);
        for (sq, col) in self.perp_sq.iter_mut().zip(below.column_iter()) {
            *sq += col.norm_squared();
        }
        self.qty = rhs.rows(0, kept).into_owned();
    }
}

/// The least-squares solution `G` of the regression of the target columns `targets` of
/// `triangle` on its first `columns` regressors (the same solution, scaling, ridge and
/// conditioning as [`solve_least_squares`] on those columns), and the squared norm of its
/// residual `|Y - G Z|^2` over all samples.
pub(crate) fn solve_triangle(
    triangle: &Triangle,
    columns: usize,
    targets: Range<usize>,
    setup: Setup<'_>,
) -> Result<(DMatrix<f64>, Conditioning, f64), KoopmanError> {
    let matrix = setup.0;
    let samples = triangle.samples;
    let column_sq = triangle.column_sq.iter().take(columns).copied();
    let (lambda, scales) = prepare(samples, column_sq, setup)?;
    // samples >= columns (checked), so the triangle has at least `columns` rows; the leading
    // block of a QR decomposition is the QR decomposition of the leading columns.
    let r = triangle.r.view((0, 0), (columns, columns)).into_owned();
    let qty = triangle
        .qty
        .view((0, targets.start), (columns, targets.len()));
    let factored = factor(r.clone(), &scales, qty, matrix)?;
    let (g, conditioning) = finish(factored, samples, (lambda, &scales), setup)?;
    // Y^T = Q [qty; rest]: the residual is the misfit within the leading columns' span, the
    // part in the other regressors' span and the part orthogonal to all of them.
    let misfit = (qty - &r * g.transpose()).norm_squared();
    let beyond = triangle.r.nrows() - columns;
    let others = triangle
        .qty
        .view((columns, targets.start), (beyond, targets.len()))
        .norm_squared();
    let perpendicular: f64 = triangle
        .perp_sq
        .get(targets)
        .map_or(0.0, |p| p.iter().sum());
    Ok((g, conditioning, misfit + others + perpendicular))
}

#[cfg(test)]
pub(crate) mod tests {
    #![allow(clippy::unwrap_used, clippy::indexing_slicing)]

    use nalgebra::DMatrix;

    use super::{QR_CHUNK_ROWS, Triangle, solve_least_squares, solve_triangle};
    use crate::koopman::{KoopmanError, Regression};

    /// A regressor with columns of very different sizes (1, x, x^2, x^3, w, w x of x and w in
    /// [10, 40], as the warm-water monomials) and targets that are a known map of it plus a
    /// little noise.
    pub(crate) fn problem(samples: usize) -> (DMatrix<f64>, DMatrix<f64>) {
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

    /// The triangle of `zt, yt` by chunks of `rows`, absorbed into per-chunk triangles and
    /// merged in order (as the fit does).
    fn triangle(zt: &DMatrix<f64>, yt: &DMatrix<f64>, rows: usize) -> Triangle {
        let mut whole = Triangle::empty(zt.ncols(), yt.ncols());
        let mut start = 0;
        while start < zt.nrows() {
            let take = rows.min(zt.nrows() - start);
            let mut chunk = Triangle::empty(zt.ncols(), yt.ncols());
            chunk.absorb(zt.rows(start, take), yt.rows(start, take));
            whole.merge(&chunk);
            start += take;
        }
        whole
    }

    fn names() -> Vec<String> {
        (0..6).map(|i| format!("z{i}")).collect()
    }

    fn close(a: f64, b: f64, relative: f64) {
        assert!((a - b).abs() <= relative * b.abs(), "{a} against {b}");
    }

    #[test]
    fn the_triangle_solves_like_the_direct_svd() {
        // Several chunks and a partial last one.
        let (zt, yt) = problem(2 * QR_CHUNK_ROWS + 77);
        let names = names();
        let tri = triangle(&zt, &yt, QR_CHUNK_ROWS);
        assert_eq!(tri.samples, zt.nrows());
        for ridge in [None, Some(1e-6)] {
            let setup = (Regression::Dynamics, ridge, names.as_slice());
            let (g_svd, c_svd) = solve_least_squares(zt.clone(), &yt, setup).unwrap();
            let (g_qr, c_qr, residual_sq) = solve_triangle(&tri, 6, 0..3, setup).unwrap();
            let error = (&g_qr - &g_svd).norm() / g_svd.norm();
            assert!(error < 1e-10, "relative difference {error:e} ({ridge:?})");
            assert_eq!(c_qr.rank, c_svd.rank);
            close(c_qr.condition_scaled, c_svd.condition_scaled, 1e-8);
            close(c_qr.condition_raw, c_svd.condition_raw, 1e-8);
            close(c_qr.sigma_max, c_svd.sigma_max, 1e-8);
            let direct_residual = (&yt - &zt * g_svd.transpose()).norm_squared();
            close(residual_sq, direct_residual, 1e-8);
        }
    }

    #[test]
    fn a_leading_block_of_the_triangle_is_the_regression_on_those_columns() {
        let (zt, yt) = problem(3 * QR_CHUNK_ROWS + 5);
        let names = names();
        // Targets: the three of the problem, then the fourth regressor's column itself.
        let mut targets = DMatrix::zeros(zt.nrows(), 4);
        targets.columns_mut(0, 3).copy_from(&yt);
        targets.column_mut(3).copy_from(&zt.column(3));
        let tri = triangle(&zt, &targets, QR_CHUNK_ROWS);
        let leading = zt.columns(0, 3).into_owned();
        let target = targets.columns(1, 3).into_owned();
        let setup = (Regression::Output, None, names.as_slice());
        let (g_svd, _) = solve_least_squares(leading.clone(), &target, setup).unwrap();
        let (g_qr, _, residual_sq) = solve_triangle(&tri, 3, 1..4, setup).unwrap();
        let error = (&g_qr - &g_svd).norm() / g_svd.norm();
        assert!(error < 1e-10, "relative difference {error:e}");
        let direct_residual = (&target - &leading * g_svd.transpose()).norm_squared();
        close(residual_sq, direct_residual, 1e-8);
    }

    #[test]
    fn the_triangle_reports_a_rank_deficiency_like_the_direct_svd() {
        let (mut zt, yt) = problem(QR_CHUNK_ROWS + 5);
        // Column 5 a combination of columns 1 and 2.
        let combination = zt.column(1) * 2.0 - zt.column(2) * 0.5;
        zt.column_mut(5).copy_from(&combination);
        let names = names();
        let setup = (Regression::Dynamics, None, names.as_slice());
        let deficient = |e: KoopmanError| {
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
        };
        deficient(solve_least_squares(zt.clone(), &yt, setup).unwrap_err());
        let tri = triangle(&zt, &yt, 300);
        deficient(solve_triangle(&tri, 6, 0..3, setup).unwrap_err());
    }
}
