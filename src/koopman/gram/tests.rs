//! The normal-equations route's tests: the inner products, the corrected solution and the
//! residuals against the direct factorisations.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use nalgebra::DMatrix;

use super::{Chunk, Gram, NormalEquations, Residuals, add_transposed_product};
use crate::koopman::Regression;
use crate::koopman::regression::solve_least_squares;
use crate::koopman::regression::tests::problem;

#[test]
fn the_inner_products_are_the_transposed_product() {
    // Odd and even column counts, chunks shorter than a vector, between whole pairs of
    // vectors and longer, with and without the mirrored block.
    for (rows, p, q, lower) in [
        (3, 1, 1, 0),
        (13, 5, 3, 3),
        (37, 19, 10, 10),
        (256, 4, 7, 0),
        // matrixmultiply's product (`GEMM_MIN_COLUMNS`): every entry formed.
        (40, 33, 17, 17),
        // As many columns, in the chunks of two to five rows that can end a block: nalgebra's
        // product of these (its own loops below its threshold) wrote past the end of `out`.
        (2, 34, 18, 18),
        (3, 34, 18, 18),
        (5, 20, 16, 0),
        (6, 34, 18, 18),
    ] {
        let inner = !super::uses_gemm(p, q, rows);
        let a: Vec<f64> = (0..rows * p)
            .map(|i| ((i * 7919) % 113) as f64 / 17.0 - 3.0)
            .collect();
        let b: Vec<f64> = if lower > 0 {
            a[..rows * q].to_vec()
        } else {
            (0..rows * q)
                .map(|i| ((i * 104729) % 97) as f64 / 13.0 - 2.5)
                .collect()
        };
        let (am, bm) = (
            DMatrix::from_column_slice(rows, p, &a),
            DMatrix::from_column_slice(rows, q, &b),
        );
        let expected = am.transpose() * &bm;
        let mut out = DMatrix::from_element(p, q, 1.0);
        add_transposed_product(&mut out, &a, &b, rows, lower);
        for i in 0..p {
            for j in 0..q {
                let want = expected[(i, j)] + 1.0;
                let scale = am.column(i).norm() * bm.column(j).norm() + 1.0;
                let formed = (out[(i, j)] - want).abs() <= 1e-14 * scale;
                // Above the diagonal of the mirrored block an entry is formed (in a tile
                // that crosses the diagonal) or left as it was; the tiles wholly above
                // it are not formed.
                let skipped = inner && i < lower && j > i && out[(i, j)] == 1.0;
                assert!(
                    formed || skipped,
                    "({i}, {j}) of {rows} x {p} x {q}: {} against {want}",
                    out[(i, j)]
                );
                let tile_above =
                    j / super::TILE_B * super::TILE_B > (i / super::TILE_A + 1) * super::TILE_A - 1;
                if inner && i < lower && tile_above {
                    assert!(skipped, "({i}, {j}) of {rows} x {p} x {q} formed");
                }
            }
        }
    }
}

/// The Gram of `zt, yt` by chunks of `rows`, column-major as the fit lifts them, merged
/// in order.
pub(crate) fn gram(zt: &DMatrix<f64>, yt: &DMatrix<f64>, rows: usize) -> Gram {
    let (m, t) = (zt.ncols(), yt.ncols());
    let mut whole = Gram::empty(m, t);
    let mut start = 0;
    while start < zt.nrows() {
        let take = rows.min(zt.nrows() - start);
        let mut values = zt.rows(start, take).into_owned().as_slice().to_vec();
        values.extend_from_slice(yt.rows(start, take).into_owned().as_slice());
        let mut part = Gram::empty(m, t);
        part.absorb(Chunk {
            values: &values,
            rows: take,
            regressors: m,
        });
        whole.merge(&part);
        start += take;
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
        let first = normal.solve(g.products(6, 0..3));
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

#[test]
fn the_products_give_the_residual_the_data_give() {
    // `problem`'s residual is 1e-3 against targets of 1e4: far below the share the
    // products may give. Targets with a residual of a tenth of their size instead.
    let (zt, yt) = problem(4000);
    let rms = yt.norm() / (yt.len() as f64).sqrt();
    let yt = &yt
        + DMatrix::from_fn(yt.nrows(), 3, |i, j| {
            0.1 * rms * ((i * 31 + j * 17) as f64).sin()
        });
    let names: Vec<String> = (0..6).map(|i| format!("z{i}")).collect();
    let g = gram(&zt, &yt, 300);
    let setup = (Regression::Dynamics, None, names.as_slice());
    let normal = NormalEquations::factor(&g, 6, setup).unwrap().unwrap();
    let gt = normal.solve(g.products(6, 0..3));
    let direct = (&yt - &zt * &gt).norm_squared();
    let from_products = g.residual_sq(&gt, 0..3).unwrap();
    assert!(
        (from_products - direct).abs() <= 1e-9 * direct,
        "{from_products} against {direct}"
    );
    // Residuals chunk by chunk from the data, with `Z E^T`, under another solution (at
    // the least-squares one `Z E^T` would be rounding noise).
    let w = &gt * 0.99;
    let mut residuals = Residuals::empty(6, 3);
    let mut start = 0;
    while start < zt.nrows() {
        let take = 300.min(zt.nrows() - start);
        let (z, mut y) = (
            zt.rows(start, take).into_owned(),
            yt.rows(start, take).into_owned(),
        );
        let mut part = Residuals::empty(6, 3);
        part.absorb(z.as_slice(), y.as_mut_slice(), take, &w, true);
        residuals.merge(&part);
        start += take;
    }
    let e = &yt - &zt * &w;
    let sq: f64 = residuals.column_sq.iter().sum();
    let want = e.norm_squared();
    assert!((sq - want).abs() <= 1e-12 * want, "{sq} against {want}");
    let ze = zt.tr_mul(&e);
    assert!((&residuals.ze - &ze).norm() <= 1e-12 * ze.norm());
    // An exact fit: the cancellation would leave only noise, so the products decline.
    let exact = &zt * &gt;
    let g = gram(&zt, &exact, 300);
    assert!(g.residual_sq(&gt, 0..3).is_none());
}
