//! The large-data route of the EDMD regressions: the normal equations `Z Z^T G^T = Z Y^T`,
//! accumulated chunk by chunk as matrix products (BLAS-3, through nalgebra's `gemm`) and
//! solved through the eigendecomposition of the column-scaled Gram matrix, with one
//! correction from a second pass over the data when their error bound calls for it.
//!
//! The normal equations square the condition number: their solution's relative error is
//! about `kappa_s^2 eps` (`kappa_s` the scaled regressor's condition number). A correction
//! step (Björck's corrected semi-normal equations: the residual `E = Y - G Z` computed from
//! the data, then `dG` from `Z E^T`) multiplies that error by about `kappa_s^2 eps` again, so
//! for `kappa_s` up to [`GRAM_MAX_CONDITION`] the corrected solution is as accurate as the
//! orthogonal factorisations of `regression.rs`. Above it, or when a regressor is (nearly)
//! dependent, the fit takes the Householder triangles of `regression.rs` instead, which also
//! name the weakest regressor of a rank-deficient problem; nothing about the answer depends on
//! which route found it beyond rounding.
//!
//! Why not the triangles always: a chunk's Householder QR is a column-at-a-time (BLAS-2)
//! sweep over `[Z; Y]`, four times the flops of the two products here and at a fraction of
//! their speed; at 10^5 transitions it was most of a fit (docs/koopman.md, "Large data").

use std::ops::Range;

use nalgebra::{DMatrix, DMatrixView, SVD, SymmetricEigen};

use super::error::KoopmanError;
use super::predictor::Conditioning;
use super::regression::{Setup, prepare, rank_tolerance};

/// The largest scaled condition number the normal-equations route accepts. With it the
/// uncorrected solution's error is about `1e10 eps ~ 2e-6` and one correction brings it to
/// `(2e-6)^2 + kappa_s eps ~ 1e-11`, the accuracy of the Householder route; above it the fit
/// takes that route (`regression.rs`).
pub const GRAM_MAX_CONDITION: f64 = 1e5;

/// Below this error bound (`kappa_s^2 eps`) of the normal equations the correction pass is
/// skipped: it could change the solution only below the direct SVD's own rounding on these
/// problems (`kappa_s eps`, about 1e-14 to 1e-12). `kappa_s` up to about 67: the monomials
/// and Gaussian bases of the case studies; thin-plate splines are typically above.
pub const CORRECTION_THRESHOLD: f64 = 1e-12;

/// `Z Z^T` and `Z Y^T` over the samples seen (`Z`: `m` regressors, `Y`: `t` targets, one
/// column per sample), built by [`Gram::absorb`] on chunks and [`Gram::merge`] in sample
/// order (a fixed order of floating-point sums: the same bits on any number of threads).
#[derive(Clone, Debug)]
pub(crate) struct Gram {
    /// `Z Z^T` (`m x m`).
    zz: DMatrix<f64>,
    /// `Z Y^T` (`m x t`).
    zy: DMatrix<f64>,
    /// Samples seen.
    samples: usize,
}

/// A chunk of samples in the layout the fit lifts into: row-major, one row per sample.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rows<'a> {
    /// `rows x width` values, row after row.
    pub values: &'a [f64],
    /// Values per row.
    pub width: usize,
}

impl<'a> Rows<'a> {
    fn count(&self) -> usize {
        self.values.len() / self.width.max(1)
    }

    /// The chunk as a `rows x width` matrix (strides, no copy).
    fn by_sample(&self) -> DMatrixView<'a, f64, nalgebra::Dyn, nalgebra::Dyn> {
        DMatrixView::from_slice_with_strides_generic(
            self.values,
            nalgebra::Dyn(self.count()),
            nalgebra::Dyn(self.width),
            nalgebra::Dyn(self.width),
            nalgebra::Dyn(1),
        )
    }

    /// The chunk as a `width x rows` matrix, one column per sample (no copy).
    fn by_signal(&self) -> DMatrixView<'a, f64, nalgebra::Dyn, nalgebra::Dyn> {
        DMatrixView::from_slice_with_strides_generic(
            self.values,
            nalgebra::Dyn(self.width),
            nalgebra::Dyn(self.count()),
            nalgebra::Dyn(1),
            nalgebra::Dyn(self.width),
        )
    }
}

impl Gram {
    /// The products of no samples, for `m` regressors and `t` targets.
    pub(crate) fn empty(m: usize, t: usize) -> Gram {
        Gram {
            zz: DMatrix::zeros(m, m),
            zy: DMatrix::zeros(m, t),
            samples: 0,
        }
    }

    /// Adds the samples `z` (regressors) and `y` (their targets).
    pub(crate) fn absorb(&mut self, z: Rows<'_>, y: Rows<'_>) {
        let zs = z.by_signal();
        self.zz.gemm(1.0, &zs, &z.by_sample(), 1.0);
        self.zy.gemm(1.0, &zs, &y.by_sample(), 1.0);
        self.samples += z.count();
    }

    /// Adds the samples `other` was built from.
    pub(crate) fn merge(&mut self, other: &Gram) {
        self.zz += &other.zz;
        self.zy += &other.zy;
        self.samples += other.samples;
    }

    /// Samples seen.
    pub(crate) fn samples(&self) -> usize {
        self.samples
    }

    /// The block of `Z Y^T` of the first `rows` regressors and the targets `columns`.
    pub(crate) fn products(&self, rows: usize, columns: Range<usize>) -> DMatrix<f64> {
        self.zy
            .view((0, columns.start), (rows, columns.len()))
            .into_owned()
    }
}

/// The residuals `E = Y - W Z` of every target under first solutions `W` (`t x m`, a
/// regression on fewer regressors padded with zeros), as the corrections need them: `Z E^T`
/// (`m x t`) and each target's `|E_j|^2`, over the samples seen.
#[derive(Clone, Debug)]
pub(crate) struct Residuals {
    /// `Z E^T`.
    pub ze: DMatrix<f64>,
    /// `|E_j|^2` per target.
    pub column_sq: Vec<f64>,
}

impl Residuals {
    /// The residuals of no samples.
    pub(crate) fn empty(m: usize, t: usize) -> Residuals {
        Residuals {
            ze: DMatrix::zeros(m, t),
            column_sq: vec![0.0; t],
        }
    }

    /// The residuals of the samples `z`, `y` under `w`.
    pub(crate) fn of(z: &Rows<'_>, y: &Rows<'_>, w: &DMatrix<f64>) -> Residuals {
        // `E^T` (`t x rows`, one column per sample: the row-major layout of the rows, copied
        // as one slice), then `E^T -= W Z^T` and `Z E^T` through strided views of it.
        let samples = y.count();
        let mut e = DMatrix::from_column_slice(y.width, samples, y.values);
        e.gemm(-1.0, w, &z.by_signal(), 1.0);
        let by_sample = Rows {
            values: e.as_slice(),
            width: y.width,
        };
        let mut ze = DMatrix::zeros(z.width, y.width);
        ze.gemm(1.0, &z.by_signal(), &by_sample.by_sample(), 0.0);
        let mut column_sq = vec![0.0; y.width];
        for sample in e.column_iter() {
            for (sq, v) in column_sq.iter_mut().zip(sample.iter()) {
                *sq += v * v;
            }
        }
        Residuals { ze, column_sq }
    }

    /// Adds the residuals of the samples of `other`.
    pub(crate) fn merge(&mut self, other: &Residuals) {
        self.ze += &other.ze;
        for (a, b) in self.column_sq.iter_mut().zip(&other.column_sq) {
            *a += b;
        }
    }
}

/// The normal equations of the regression on the first `columns` regressors of a [`Gram`],
/// factored: `(M_s + shift I)^-1 = V diag(inverse) V^T` of the scaled `M_s = D^-1 M D^-1`.
#[derive(Clone, Debug)]
pub(crate) struct NormalEquations {
    /// Eigenvectors of `M_s`.
    vectors: DMatrix<f64>,
    /// `1 / (lambda_i + shift)` per eigenvalue.
    inverse: Vec<f64>,
    /// Column scales `D` (RMS of each regressor).
    scales: Vec<f64>,
    /// The ridge's `lambda K` (0 without ridge).
    shift: f64,
    /// The leading block `M` of `Z Z^T` (for the residual after a correction).
    m: DMatrix<f64>,
    /// The same conditioning report as the other routes.
    pub conditioning: Conditioning,
}

impl NormalEquations {
    /// Factors the regression on the first `columns` regressors of `gram`, after the checks of
    /// every route (a bad ridge, too few samples, a zero column: errors). `None` when the
    /// scaled regressor's condition number exceeds [`GRAM_MAX_CONDITION`] (or it is
    /// numerically singular): the caller takes the Householder route.
    pub(crate) fn factor(
        gram: &Gram,
        columns: usize,
        setup: Setup<'_>,
    ) -> Result<Option<NormalEquations>, KoopmanError> {
        let samples = gram.samples;
        let m = gram.zz.view((0, 0), (columns, columns)).into_owned();
        let (lambda, scales) = prepare(samples, m.diagonal().iter().copied(), setup)?;
        let mut scaled = m.clone();
        for (mut col, s) in scaled.column_iter_mut().zip(&scales) {
            col /= *s;
        }
        for (mut row, s) in scaled.row_iter_mut().zip(&scales) {
            row /= *s;
        }
        let Some(cholesky) = scaled.clone().cholesky() else {
            return Ok(None);
        };
        let eigen = SymmetricEigen::new(scaled);
        let (lo, hi) = eigen
            .eigenvalues
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        if !(lo > 0.0 && hi.is_finite()) {
            return Ok(None);
        }
        let (sigma_min, sigma_max) = (lo.sqrt(), hi.sqrt());
        let condition_scaled = sigma_max / sigma_min;
        if condition_scaled > GRAM_MAX_CONDITION {
            return Ok(None);
        }
        // The raw singular values: those of the triangle `R D` (`Z^T = Q R D`), with `R` the
        // Cholesky factor of `M_s` (better conditioned than the eigenvalues of `M` itself).
        let mut r_raw = cholesky.l().transpose();
        for (mut col, s) in r_raw.column_iter_mut().zip(&scales) {
            col *= *s;
        }
        let raw = SVD::try_new(r_raw, false, false, f64::EPSILON, 0)
            .map(|svd| svd.singular_values)
            .ok_or(KoopmanError::Svd { matrix: setup.0 })?;
        let shift = lambda.map_or(0.0, |l| l * samples as f64);
        let inverse = eigen
            .eigenvalues
            .iter()
            .map(|v| 1.0 / (v + shift))
            .collect();
        Ok(Some(NormalEquations {
            vectors: eigen.eigenvectors,
            inverse,
            scales,
            shift,
            m,
            conditioning: Conditioning {
                rows: columns,
                rank: columns,
                rank_tolerance: rank_tolerance(samples, columns, sigma_max),
                sigma_max,
                sigma_min,
                condition_scaled,
                condition_raw: raw.max() / raw.min(),
            },
        }))
    }

    /// Whether the normal equations' error bound (`kappa_s^2 eps`) calls for the correction
    /// pass ([`CORRECTION_THRESHOLD`]).
    pub(crate) fn needs_correction(&self) -> bool {
        self.conditioning.condition_scaled.powi(2) * f64::EPSILON > CORRECTION_THRESHOLD
    }

    /// `D^-1 (M_s + shift)^-1 b_s` for the scaled right-hand side `b_s` (`columns x p`).
    fn solve_scaled(&self, mut rhs: DMatrix<f64>) -> DMatrix<f64> {
        rhs = self.vectors.tr_mul(&rhs);
        for (mut row, inv) in rhs.row_iter_mut().zip(&self.inverse) {
            row *= *inv;
        }
        let mut x = &self.vectors * rhs;
        for (mut row, s) in x.row_iter_mut().zip(&self.scales) {
            row /= *s;
        }
        x
    }

    /// `D^-1 b`, rows scaled.
    fn scale_down(&self, mut b: DMatrix<f64>) -> DMatrix<f64> {
        for (mut row, s) in b.row_iter_mut().zip(&self.scales) {
            row /= *s;
        }
        b
    }

    /// `G^T` (`columns x p`) from `Z Y^T` (`columns x p`): the solution of the normal
    /// equations, scaled and (with a ridge) shifted as the other routes.
    pub(crate) fn solve(&self, zy: DMatrix<f64>) -> DMatrix<f64> {
        self.solve_scaled(self.scale_down(zy))
    }

    /// The corrected `G^T` and the squared residual `|Y - G Z|^2` from the first solution
    /// `gt`, `Z E^T` and `|E|^2` of its residual `E = Y - G Z` (computed from the data):
    /// `dG^T` solves the normal equations with the right-hand side `Z E^T - shift G^T`
    /// (scaled), and `|E - dG Z|^2 = |E|^2 - 2 <dG^T, Z E^T> + <dG^T, M dG^T>`.
    pub(crate) fn correct(
        &self,
        gt: &DMatrix<f64>,
        ze: DMatrix<f64>,
        e_sq: f64,
    ) -> (DMatrix<f64>, f64) {
        let mut rhs = self.scale_down(ze.clone());
        if self.shift > 0.0 {
            // shift * G_s^T, G_s^T = D G^T.
            for ((mut row, g), s) in rhs.row_iter_mut().zip(gt.row_iter()).zip(&self.scales) {
                row -= g * (self.shift * s);
            }
        }
        let dgt = self.solve_scaled(rhs);
        let residual_sq = e_sq - 2.0 * dgt.dot(&ze) + dgt.dot(&(&self.m * &dgt));
        (gt + dgt, residual_sq.max(0.0))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::indexing_slicing)]

    use nalgebra::DMatrix;

    use super::{Gram, NormalEquations, Rows};
    use crate::koopman::Regression;
    use crate::koopman::regression::solve_least_squares;
    use crate::koopman::regression::tests::problem;

    fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
        m.transpose().as_slice().to_vec()
    }

    /// The Gram of `zt, yt` by chunks of `rows`, merged in order.
    fn gram(zt: &DMatrix<f64>, yt: &DMatrix<f64>, rows: usize) -> Gram {
        let (z, y) = (row_major(zt), row_major(yt));
        let (m, t) = (zt.ncols(), yt.ncols());
        let mut whole = Gram::empty(m, t);
        for (zc, yc) in z.chunks(rows * m).zip(y.chunks(rows * t)) {
            let mut part = Gram::empty(m, t);
            part.absorb(
                Rows {
                    values: zc,
                    width: m,
                },
                Rows {
                    values: yc,
                    width: t,
                },
            );
            whole.merge(&part);
        }
        whole
    }

    #[test]
    fn the_corrected_normal_equations_solve_like_the_direct_svd() {
        let (zt, yt) = problem(5000);
        let names: Vec<String> = (0..6).map(|i| format!("z{i}")).collect();
        let g = gram(&zt, &yt, 777);
        assert_eq!(g.samples(), 5000);
        for ridge in [None, Some(1e-6)] {
            let setup = (Regression::Dynamics, ridge, names.as_slice());
            let (g_svd, c_svd) = solve_least_squares(zt.clone(), &yt, setup).unwrap();
            let normal = NormalEquations::factor(&g, 6, setup).unwrap().unwrap();
            assert!(normal.needs_correction(), "{:?}", normal.conditioning);
            let first = normal.solve(g.zy.clone());
            let e = &yt - &zt * &first;
            let ze = zt.tr_mul(&e);
            let (gt, residual_sq) = normal.correct(&first, ze, e.norm_squared());
            let error = (gt.transpose() - &g_svd).norm() / g_svd.norm();
            assert!(error < 1e-10, "relative difference {error:e} ({ridge:?})");
            let c = &normal.conditioning;
            assert_eq!(c.rank, c_svd.rank);
            for (a, b) in [
                (c.condition_scaled, c_svd.condition_scaled),
                (c.sigma_max, c_svd.sigma_max),
                (c.condition_raw, c_svd.condition_raw),
            ] {
                assert!((a - b).abs() <= 1e-6 * b, "{a} against {b}");
            }
            let direct = (&yt - &zt * g_svd.transpose()).norm_squared();
            assert!((residual_sq - direct).abs() <= 1e-8 * direct);
        }
    }

    #[test]
    fn a_dependent_regressor_sends_the_fit_to_the_householder_route() {
        let (mut zt, yt) = problem(3000);
        let combination = zt.column(1) * 2.0 - zt.column(2) * 0.5;
        zt.column_mut(5).copy_from(&combination);
        let names: Vec<String> = (0..6).map(|i| format!("z{i}")).collect();
        let setup = (Regression::Dynamics, None, names.as_slice());
        let g = gram(&zt, &yt, 1000);
        assert!(NormalEquations::factor(&g, 6, setup).unwrap().is_none());
        // The well-conditioned leading block still factors.
        assert!(NormalEquations::factor(&g, 2, setup).unwrap().is_some());
    }
}
