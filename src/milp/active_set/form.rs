//! The least-distance form of a [`DenseQp`](super::DenseQp): with `H + eps I = L L'`, a row
//! `a_i` becomes its image `M_i' = L^{-1} a_i` (an [`Image`], computed the first time the row
//! enters a working set), a proximal centre `x_c` becomes the offsets `d = b + A u` of the
//! rows' right-hand sides, and the working set's multipliers map back to a point
//! `x = L^{-T} v - u`. Also the products `A x` over the rows' nonzeros.

use nalgebra::DVector;

use super::ActiveSet;
use super::factor::{Member, Side, Working};

/// One row's image in the least-distance form: `M_i' = L^{-1} a_i` scaled to unit norm, its
/// norm before the scaling, and its squared norm after it (one up to rounding).
#[derive(Clone, Debug)]
pub(super) struct Image {
    /// `L^{-1} a_i / |L^{-1} a_i|`. The scaling makes the Gram matrix's diagonal one: rows on
    /// binaries are `1/sqrt(eps)` longer than the others, and unscaled their Gram matrix
    /// loses most of its digits to that ratio alone.
    pub(super) unit: DVector<f64>,
    /// `|L^{-1} a_i|`.
    pub(super) norm: f64,
    /// `|unit|^2`.
    pub(super) sq: f64,
}

impl ActiveSet {
    /// The image of row `row` (see [`Image`]), computed on first use; `None` for a row out of
    /// range.
    pub(super) fn image(&self, row: usize) -> Option<&Image> {
        let cell = self.images.get(row)?;
        if let Some(image) = cell.get() {
            return Some(image);
        }
        let image = self.compute_image(row)?;
        Some(cell.get_or_init(|| image))
    }

    /// `L^{-1} a_row` by forward substitution from the row's first nonzero column: the
    /// entries above it are zero, exactly as a substitution over all of `L` leaves them (it
    /// only adds zero multiples there), so a simple bound on column `j` costs `(n - j)^2 / 2`
    /// instead of `n^2 / 2` and its image is the same to the bit.
    fn compute_image(&self, row: usize) -> Option<Image> {
        let n = self.num_columns();
        let terms = self.sparse.get(row)?;
        let mut b = DVector::zeros(n);
        for &(j, a) in terms {
            if let Some(slot) = b.get_mut(j) {
                *slot = a;
            }
        }
        let first = terms.first().map_or(n, |&(j, _)| j).min(n);
        let mut tail = b.rows_range_mut(first..);
        if !self
            .l
            .view_range(first.., first..)
            .solve_lower_triangular_mut(&mut tail)
        {
            return None;
        }
        let nrm = b.norm();
        let norm = if nrm > 0.0 {
            b /= nrm;
            nrm
        } else {
            1.0
        };
        let sq = b.norm_squared();
        Some(Image { unit: b, norm, sq })
    }

    /// The norm of row `row`'s image before its scaling to unit length.
    pub(super) fn image_norm(&self, row: usize) -> f64 {
        self.image(row).map_or(1.0, |i| i.norm)
    }

    /// `a_row . x` over the row's nonzero coefficients.
    pub(super) fn row_dot(&self, row: usize, x: &DVector<f64>) -> f64 {
        self.sparse.get(row).map_or(0.0, |terms| {
            terms.iter().fold(0.0, |acc, &(j, a)| {
                acc + a * x.get(j).copied().unwrap_or(0.0)
            })
        })
    }

    /// `A x` by rows over their nonzero coefficients.
    pub(super) fn rows_times(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(
            self.sparse.len(),
            (0..self.sparse.len()).map(|r| self.row_dot(r, x)),
        )
    }

    /// `A u` with `u = (H + eps I)^{-1} (f - eps x_c)`: the offsets of the least-distance
    /// problem's right-hand sides (`d = b + A u`), with `u` itself last.
    pub(super) fn offsets(&self, x_c: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
        let f = &self.qp.linear - x_c * self.eps;
        let u = self.chol.solve(&f);
        (self.rows_times(&u), u)
    }

    /// The right-hand side `d_c` of constraint `c`, in the scaled row's units.
    pub(super) fn offset(&self, d: &(DVector<f64>, DVector<f64>), c: Member) -> f64 {
        let au = d.0.get(c.row).copied().unwrap_or(0.0);
        let scale = self.image_norm(c.row);
        let raw = match c.side {
            Side::Upper | Side::Equal => self.qp.hi.get(c.row).copied().unwrap_or(0.0) + au,
            Side::Lower => -self.qp.lo.get(c.row).copied().unwrap_or(0.0) - au,
        };
        raw / scale
    }

    /// `x = L^{-T} v - u` with `v = -sum_j lambda_j s_j M_j`: the primal point of the working
    /// set's multipliers, for the proximal centre whose offsets are `d`.
    pub(super) fn primal(&self, ws: &Working, d: &(DVector<f64>, DVector<f64>)) -> DVector<f64> {
        let v = self.v_of(ws);
        let u = &d.1;
        self.lift(&v) - u
    }

    /// `L^{-T} v`: the least-distance point `v` in the original variables, less `u`.
    pub(super) fn lift(&self, v: &DVector<f64>) -> DVector<f64> {
        self.lt
            .solve_upper_triangular(v)
            .unwrap_or_else(|| v.clone())
    }

    /// `v = -sum_j lambda_j s_j M_j`: the least-distance point of the working set's
    /// multipliers.
    pub(super) fn v_of(&self, ws: &Working) -> DVector<f64> {
        let mut v = DVector::zeros(self.num_columns());
        for (c, &l) in ws.members.iter().zip(&ws.lambda) {
            if l != 0.0
                && let Some(image) = self.image(c.row)
            {
                v.axpy(-l * c.side.sign(), &image.unit, 1.0);
            }
        }
        v
    }
}
