//! The large-data route of the EDMD regressions: the normal equations `Z Z^T G^T = Z Y^T`,
//! accumulated chunk by chunk as matrix products (BLAS-3, through nalgebra's `gemm`) and
//! solved through the eigendecomposition of the column-scaled Gram matrix, with one
//! correction from a second pass over the data when their error bound calls for it. The
//! residuals come from the products too (with `|Y|^2`) unless they are too small against
//! their targets for that ([`PRODUCT_RESIDUAL_MIN_SHARE`]); then the second pass computes
//! them from the data. A fit whose error bound and residuals need no second pass reads its
//! data once.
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

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, Dyn, SVD, SymmetricEigen};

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

/// The rows of this many samples make one chunk of the normal-equations route: lifted into
/// one reused column-major buffer per thread (for the 50 thin-plate observables of
/// docs/koopman.md, 103 columns of 256 values, 211 kB, inside a core's 512 kB L2 cache) and
/// multiplied out while they are there. Also below the size at which matrixmultiply would
/// split one product over its own threads, were its `threading` feature ever enabled, on top
/// of the fit's (the chunks are already the parallel unit).
pub const GRAM_CHUNK_ROWS: usize = 256;

/// Samples per block of the normal-equations route: a block is one task of the thread pool,
/// its chunks accumulated in order into the block's own products, and the blocks' products
/// are merged in sample order. Both sizes are constants, so the sums are formed in one fixed
/// order: the same bits on any number of threads. 16 chunks: the 25 blocks of 10^5 samples
/// share two cores to within a block, and 10^6 samples keep 245 blocks' products
/// (10 MB for 50 observables) until the merge.
pub const GRAM_BLOCK_ROWS: usize = 16 * GRAM_CHUNK_ROWS;

/// The squared residual `|Y - G Z|^2` computed from the products alone (`|Y|^2 - 2 <G^T, Z
/// Y^T> + <G^T, M G^T>`, [`Gram::residual_sq`]) is used when it is at least this share of
/// `|Y|^2`. Its rounding error is a few `eps |Y|^2` per regressor (about `m eps |Y|^2`), so
/// at this share it is below `1e-9` of the residual's square for 50 regressors, and the RMS
/// it reports is good to half that. Below the share (a near-exact fit: the cancellation
/// would leave noise) the residual is computed from the data, in a second pass.
pub const PRODUCT_RESIDUAL_MIN_SHARE: f64 = 1e-5;

/// A chunk of lifted samples as the normal-equations route holds it: column-major, `rows`
/// values per column, the `regressors` columns `Z^T` (`[z0, u, w]`) first and then the target
/// columns `Y^T` (`[z1]`, and the states `x0` where the output regression is fitted).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk<'a> {
    /// Column after column.
    pub values: &'a [f64],
    /// Samples (values per column).
    pub rows: usize,
    /// Leading columns that are regressors.
    pub regressors: usize,
}

/// `columns` columns of `rows` values (`rows x columns`, column-major, no copy).
fn by_sample(values: &[f64], rows: usize) -> DMatrixView<'_, f64> {
    DMatrixView::from_slice(values, rows, values.len() / rows.max(1))
}

/// The number of columns of `B` from which [`add_transposed_product`] hands the product to
/// matrixmultiply's kernel (nalgebra's `gemm`): with many columns its tiles are full and its
/// packing is shared by many entries, and it beats the inner products (the 51 x 50 blocks of
/// a `tps:48` fit on given centres: 82 ms a fit with it, 93-108 ms without, criterion, one
/// idle run each); below it the inner products win (the 9 monomials' 19 x 10: see there).
/// Between the two measured sizes, not tuned.
const GEMM_MIN_COLUMNS: usize = 16;

/// nalgebra's own product (0.35) takes a matrix with a dimension of at most this many
/// through its column loops instead of matrixmultiply; see [`uses_gemm`].
const NALGEBRA_SMALL_DIM: usize = 5;

/// Whether [`add_transposed_product`] of `p x q` entries over `rows` samples goes to
/// nalgebra's `gemm`: many columns on both sides ([`GEMM_MIN_COLUMNS`]), and more than
/// [`NALGEBRA_SMALL_DIM`] samples. Below that nalgebra 0.35 multiplies column by column
/// (`axcpy`), and for a view whose rows are not contiguous, such as [`by_signal`]'s, it walks
/// the view's whole span instead of its rows and writes past the end of the column: a heap
/// overflow on the chunks of 2-5 samples that can end a block (found by valgrind on a
/// 3-sample fit of the paper's 16 observables; test
/// `the_inner_products_are_the_transposed_product`). The inner products take those.
pub(super) fn uses_gemm(p: usize, q: usize, rows: usize) -> bool {
    q >= GEMM_MIN_COLUMNS && p >= GEMM_MIN_COLUMNS && rows > NALGEBRA_SMALL_DIM
}

/// The same columns transposed (`columns x rows`, strides, no copy).
fn by_signal(values: &[f64], rows: usize) -> DMatrixView<'_, f64, Dyn, Dyn> {
    DMatrixView::from_slice_with_strides_generic(
        values,
        Dyn(values.len() / rows.max(1)),
        Dyn(rows),
        Dyn(rows),
        Dyn(1),
    )
}

/// `out += A^T B` for column-major `a` (`rows x p`) and `b` (`rows x q`), `out` `p x q`, as
/// inner products of the contiguous columns, [`TILE_A`] of `a` by [`TILE_B`] of `b` at a time
/// (each vector loaded serves two or four entries, [`DotsTile`]), or by matrixmultiply from
/// [`GEMM_MIN_COLUMNS`] on. Where `a`'s first `lower` columns are `b`'s, that block is
/// symmetric: the inner products leave the tiles above its diagonal unformed, and the caller
/// mirrors the lower triangle ([`Gram::zz`]).
///
/// Why not a general matrix product: the chunk's long dimension is the summed one, and
/// contiguous, so the products are inner products of columns. matrixmultiply's kernel needs
/// both factors packed into tiles across the columns first (a transpose of every chunk), and
/// pads a 19 x 10 product to its 8 x 4 tiles; the packing and the padding were most of a
/// 9-monomial fit's products (perf, docs/koopman.md, "Inner products"). Every entry is summed
/// in one fixed order on a given CPU: the same bits on any number of threads.
fn add_transposed_product(out: &mut DMatrix<f64>, a: &[f64], b: &[f64], rows: usize, lower: usize) {
    fn column(values: &[f64], rows: usize, i: usize) -> &[f64] {
        values.get(i * rows..(i + 1) * rows).unwrap_or_default()
    }
    let (p, q) = (out.nrows(), out.ncols());
    if uses_gemm(p, q, rows) {
        out.gemm(1.0, &by_signal(a, rows), &by_sample(b, rows), 1.0);
        return;
    }
    let arch = pulp::Arch::new();
    for i0 in (0..p).step_by(TILE_A) {
        // Columns past the last are the last again, their duplicate entries not written.
        let is: [usize; TILE_A] = std::array::from_fn(|d| (i0 + d).min(p - 1));
        let i_last = is[TILE_A - 1];
        let a = is.map(|i| column(a, rows, i));
        for j0 in (0..q).step_by(TILE_B) {
            if i0 < lower && j0 > i_last {
                break;
            }
            let js: [usize; TILE_B] = std::array::from_fn(|d| (j0 + d).min(q - 1));
            let b = js.map(|j| column(b, rows, j));
            let sums = arch.dispatch(DotsTile { a, b });
            let mut previous_i = None;
            for (&i, row) in is.iter().zip(&sums) {
                if previous_i == Some(i) {
                    break;
                }
                previous_i = Some(i);
                let mut previous_j = None;
                for (&j, &sum) in js.iter().zip(row) {
                    if previous_j == Some(j) {
                        break;
                    }
                    previous_j = Some(j);
                    if let Some(entry) = out.get_mut((i, j)) {
                        *entry += sum;
                    }
                }
            }
        }
    }
}

/// Columns of `A` in a tile of [`add_transposed_product`]'s inner products.
const TILE_A: usize = 4;
/// Columns of `B` in a tile: `TILE_A x TILE_B` sums in registers, each vector loaded serving
/// `TILE_B` or `TILE_A` of them.
const TILE_B: usize = 2;

/// `[[a_i . b_j]]` of `TILE_A` columns `a` by `TILE_B` columns `b`, all of one length, in
/// the widest vectors the CPU has (pulp dispatches: AVX2 with FMA, else one lane): one vector
/// sum per entry over the whole vectors (the tile's sums hide the latency of the fused
/// multiply-adds), then the remaining rows one by one.
struct DotsTile<'a> {
    a: [&'a [f64]; TILE_A],
    b: [&'a [f64]; TILE_B],
}

impl pulp::WithSimd for DotsTile<'_> {
    type Output = [[f64; TILE_B]; TILE_A];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        let [x0, x1, x2, x3] = self.a.map(|c| S::as_simd_f64s(c).0);
        let [y0, y1] = self.b.map(|c| S::as_simd_f64s(c).0);
        let zero = simd.splat_f64s(0.0);
        let mut sums = [[zero; TILE_B]; TILE_A];
        // Zipped, so that the loop has no index to check.
        let columns = x0
            .iter()
            .zip(x1)
            .zip(x2.iter().zip(x3))
            .zip(y0.iter().zip(y1));
        let vectors = columns.len();
        for (((&u0, &u1), (&u2, &u3)), (&v0, &v1)) in columns {
            for (row, u) in sums.iter_mut().zip([u0, u1, u2, u3]) {
                let [s0, s1] = row;
                *s0 = simd.mul_add_e_f64s(u, v0, *s0);
                *s1 = simd.mul_add_e_f64s(u, v1, *s1);
            }
        }
        let lanes = std::mem::size_of::<S::f64s>() / std::mem::size_of::<f64>();
        let done = vectors * lanes;
        let rest =
            |x: &[f64], y: &[f64]| -> f64 { x.iter().zip(y).skip(done).map(|(u, v)| u * v).sum() };
        let mut totals = [[0.0; TILE_B]; TILE_A];
        for ((row, row_sums), a) in totals.iter_mut().zip(&sums).zip(self.a) {
            for ((total, &sum), b) in row.iter_mut().zip(row_sums).zip(self.b) {
                *total = simd.reduce_sum_f64s(sum) + rest(a, b);
            }
        }
        totals
    }
}

/// `a . b` in the widest vectors the CPU has (two vector sums, then the
/// remaining values).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    pulp::Arch::new().dispatch(Dot { a, b })
}

/// [`dot`]'s kernel.
struct Dot<'a> {
    a: &'a [f64],
    b: &'a [f64],
}

impl pulp::WithSimd for Dot<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
        let (x, _) = S::as_simd_f64s(self.a);
        let (y, _) = S::as_simd_f64s(self.b);
        let zero = simd.splat_f64s(0.0);
        let (mut lo, mut hi) = (zero, zero);
        let (x, y) = (x.chunks_exact(2), y.chunks_exact(2));
        let paired = x.len() * 2;
        for (x, y) in x.zip(y) {
            if let (&[u, u_], &[v, v_]) = (x, y) {
                lo = simd.mul_add_e_f64s(u, v, lo);
                hi = simd.mul_add_e_f64s(u_, v_, hi);
            }
        }
        let lanes = std::mem::size_of::<S::f64s>() / std::mem::size_of::<f64>();
        let rest: f64 = self
            .a
            .iter()
            .zip(self.b)
            .skip(paired * lanes)
            .map(|(u, v)| u * v)
            .sum();
        simd.reduce_sum_f64s(simd.add_f64s(lo, hi)) + rest
    }
}

/// `Z Z^T`, `Z Y^T` and each target's `|Y_j|^2` over the samples seen (`Z`: `m` regressors,
/// `Y`: `t` targets, one column per sample), built by [`Gram::absorb`] on chunks and
/// [`Gram::merge`] in sample order (a fixed order of floating-point sums: the same bits on
/// any number of threads).
#[derive(Clone, Debug)]
pub(crate) struct Gram {
    /// `[Z; Y] Z^T` (`(m + t) x m`): `Z Z^T` on top, `Y Z^T` below (this orientation pads
    /// the 8 x 4 kernel of matrixmultiply least for few regressors).
    products: DMatrix<f64>,
    /// `|Y_j|^2` per target.
    target_sq: Vec<f64>,
    /// Regressors.
    m: usize,
    /// Samples seen.
    samples: usize,
}

impl Gram {
    /// The products of no samples, for `m` regressors and `t` targets.
    pub(crate) fn empty(m: usize, t: usize) -> Gram {
        Gram {
            products: DMatrix::zeros(m + t, m),
            target_sq: vec![0.0; t],
            m,
            samples: 0,
        }
    }

    /// Adds the samples of `chunk` (of this Gram's `m` regressors and `t` targets): one
    /// product `[Z; Y] Z^T`, which for a few regressors fills the kernel's tiles far better
    /// than `Z Z^T` and `Y Z^T` apart.
    pub(crate) fn absorb(&mut self, chunk: Chunk<'_>) {
        let (rows, m) = (chunk.rows, self.m);
        debug_assert_eq!(chunk.regressors, m, "a chunk of another fit");
        let (z, targets) = chunk.values.split_at((rows * m).min(chunk.values.len()));
        add_transposed_product(&mut self.products, chunk.values, z, rows, m);
        for (sq, column) in self
            .target_sq
            .iter_mut()
            .zip(targets.chunks_exact(rows.max(1)))
        {
            // Four interleaved sums: one running sum of 256 squares was a chain of
            // dependent additions, 8 % of a monomial fit's time (perf).
            *sq += dot(column, column);
        }
        self.samples += rows;
    }

    /// Adds the samples `other` was built from.
    pub(crate) fn merge(&mut self, other: &Gram) {
        self.products += &other.products;
        for (a, b) in self.target_sq.iter_mut().zip(&other.target_sq) {
            *a += b;
        }
        self.samples += other.samples;
    }

    /// Samples seen.
    pub(crate) fn samples(&self) -> usize {
        self.samples
    }

    /// The leading `columns x columns` block of `Z Z^T` (formed below its diagonal only,
    /// [`add_transposed_product`], and mirrored here).
    fn zz(&self, columns: usize) -> DMatrix<f64> {
        let mut zz = self.products.view((0, 0), (columns, columns)).into_owned();
        zz.fill_upper_triangle_with_lower_triangle();
        zz
    }

    /// The block of `Z Y^T` of the first `rows` regressors and the targets `columns`.
    pub(crate) fn products(&self, rows: usize, columns: Range<usize>) -> DMatrix<f64> {
        self.products
            .view((self.m + columns.start, 0), (columns.len(), rows))
            .transpose()
    }

    /// `|Y - G Z|^2` over the targets `columns` for the solution `gt` (`G^T`, on the first
    /// `gt.nrows()` regressors), from the products alone: `|Y|^2 - 2 <G^T, Z Y^T> + <G^T, M
    /// G^T>`, an identity for any `G`. `None` where cancellation could leave less than the
    /// accuracy [`PRODUCT_RESIDUAL_MIN_SHARE`] stands for: the caller computes it from the data.
    pub(crate) fn residual_sq(&self, gt: &DMatrix<f64>, columns: Range<usize>) -> Option<f64> {
        let rows = gt.nrows();
        let y_sq: f64 = self.target_sq.get(columns.clone())?.iter().sum();
        let zy = self.products(rows, columns);
        let m = self.zz(rows);
        let sq = y_sq - 2.0 * gt.dot(&zy) + gt.dot(&(&m * gt));
        (sq >= PRODUCT_RESIDUAL_MIN_SHARE * y_sq && sq.is_finite()).then_some(sq)
    }
}

/// The residuals `E = Y - W Z` of every target under solutions `W` (`t x m`, a regression on
/// fewer regressors padded with zeros), from the data, as the corrections need them: `Z E^T`
/// (`m x t`, when asked for) and each target's `|E_j|^2`, over the samples seen.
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

    /// Adds the residuals of a chunk (column-major as [`Chunk`]: the regressors `z`, the
    /// targets `y`, `rows` values a column) under `wt` (`W^T`, `m x t`). The targets are
    /// overwritten by their residuals; `Z E^T` is formed only `with_products`.
    pub(crate) fn absorb(
        &mut self,
        z: &[f64],
        y: &mut [f64],
        rows: usize,
        wt: &DMatrix<f64>,
        with_products: bool,
    ) {
        let t = y.len() / rows.max(1);
        // (`E` is `rows x t`: nalgebra's loop over the columns of `Z` is contiguous here.)
        DMatrixViewMut::from_slice(y, rows, t).gemm(-1.0, &by_sample(z, rows), wt, 1.0);
        for (sq, column) in self.column_sq.iter_mut().zip(y.chunks_exact(rows.max(1))) {
            *sq += dot(column, column);
        }
        if with_products {
            add_transposed_product(&mut self.ze, z, y, rows, 0);
        }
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
        let m = gram.zz(columns);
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
mod tests;
