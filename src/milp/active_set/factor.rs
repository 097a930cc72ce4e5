//! The working set's factorisation: the `LDL'` factor of the Gram matrix `M_W M_W'` of a
//! [`Working`] set, extended by one constraint ([`ActiveSet::add`]) and repaired after a drop
//! ([`ActiveSet::remove`]) without refactoring.

use super::{ActiveSet, DEPENDENCE_TOL, SINGULAR_TOL};

/// Which side of a row a working-set constraint is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Side {
    /// `a'x <= hi`.
    Upper,
    /// `a'x >= lo`, held as `-a'x <= -lo`.
    Lower,
    /// `a'x = hi`: a free multiplier, never dropped.
    Equal,
}

impl Side {
    pub(super) fn sign(self) -> f64 {
        match self {
            Side::Upper | Side::Equal => 1.0,
            Side::Lower => -1.0,
        }
    }
}

/// One constraint of the working set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Member {
    pub(super) row: usize,
    pub(super) side: Side,
}

/// The working set with its multipliers and the `LDL'` factor of its Gram matrix
/// `G_jk = s_j s_k M_j . M_k` (unit lower `l`, row `j` holding `j` entries; diagonal `dd`).
#[derive(Clone, Debug, Default)]
pub(super) struct Working {
    pub(super) members: Vec<Member>,
    pub(super) lambda: Vec<f64>,
    pub(super) l: Vec<Vec<f64>>,
    pub(super) dd: Vec<f64>,
}

/// Adding a constraint found it dependent on the working set: `s_c M_c = sum_j z_j s_j M_j`.
pub(super) struct Dependent {
    pub(super) z: Vec<f64>,
}

impl ActiveSet {
    /// `s_a s_b M_a . M_b`.
    fn gram(&self, a: Member, b: Member) -> f64 {
        match (self.image(a.row), self.image(b.row)) {
            (Some(ia), Some(ib)) => a.side.sign() * b.side.sign() * ia.unit.dot(&ib.unit),
            _ => 0.0,
        }
    }

    /// Extends the factor by constraint `c` (its multiplier is the caller's to push), or
    /// reports it dependent on the working set.
    pub(super) fn add(&self, ws: &mut Working, c: Member) -> Result<(), Dependent> {
        let g: Vec<f64> = ws.members.iter().map(|&mj| self.gram(mj, c)).collect();
        let y = forward(&ws.l, &g);
        let row: Vec<f64> = y.iter().zip(&ws.dd).map(|(yj, dj)| yj / dj).collect();
        let own = self.image(c.row).map_or(0.0, |i| i.sq);
        let pivot = own - row.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        // `n` independent rows span the space: any further row depends on them, whatever
        // rounding makes of its pivot.
        let full = ws.members.len() >= self.num_columns();
        if full || pivot <= SINGULAR_TOL * own.max(f64::MIN_POSITIVE) {
            let z = backward(&ws.l, &row);
            // A small pivot is not yet a dependence: a big-M row `u - M b` beside the bound
            // row of a fixed binary `b` is nearly parallel to it in the scaled rows (the
            // binary's part is `M / sqrt(eps)` long, the input's about 1), so its pivot is
            // about `eps / M^2`, near `SINGULAR_TOL`, although the rows are independent. The
            // combination is checked in the original rows; only a real one counts.
            if full || pivot <= 0.0 || self.depends(ws, c, &z) {
                return Err(Dependent { z });
            }
        }
        ws.members.push(c);
        ws.l.push(row);
        ws.dd.push(pivot);
        Ok(())
    }

    /// Whether `s_c M_c = sum_j z_j s_j M_j` holds in the original rows (`M_i = L^{-1} a_i /
    /// |L^{-1} a_i|`, so the relation is `s_c a_c / |L^{-1} a_c| = sum z_j s_j a_j / |L^{-1}
    /// a_j|`) to [`DEPENDENCE_TOL`] of the terms' size.
    fn depends(&self, ws: &Working, c: Member, z: &[f64]) -> bool {
        let scale = |m: Member| self.image_norm(m.row);
        let mut residual = self.qp.rows.row(c.row).transpose() * (c.side.sign() / scale(c));
        let mut size = self.norms.get(c.row).copied().unwrap_or(1.0) / scale(c);
        for (&m, &zj) in ws.members.iter().zip(z) {
            let w = zj * m.side.sign() / scale(m);
            residual.axpy(-w, &self.qp.rows.row(m.row).transpose(), 1.0);
            size += w.abs() * self.norms.get(m.row).copied().unwrap_or(1.0);
        }
        residual.amax() <= DEPENDENCE_TOL * size
    }

    /// Drops working-set entry `j`: the factor of the remaining Gram matrix by a rank-one
    /// update of the trailing block (Gill, Golub, Murray and Saunders, method C1).
    pub(super) fn remove(ws: &mut Working, j: usize) {
        let k = ws.members.len();
        if j >= k {
            return;
        }
        let mut w: Vec<f64> = (j + 1..k)
            .map(|i| ws.l.get(i).and_then(|r| r.get(j)).copied().unwrap_or(0.0))
            .collect();
        let mut alpha = ws.dd.get(j).copied().unwrap_or(0.0);
        for row in ws.l.iter_mut().skip(j + 1) {
            row.remove(j);
        }
        ws.l.remove(j);
        ws.dd.remove(j);
        ws.members.remove(j);
        ws.lambda.remove(j);
        let r = w.len();
        for t in 0..r {
            let i = j + t;
            let p = w.get(t).copied().unwrap_or(0.0);
            let Some(di) = ws.dd.get_mut(i) else { break };
            let dn = *di + alpha * p * p;
            let beta = p * alpha / dn;
            alpha = *di * alpha / dn;
            *di = dn;
            for s in t + 1..r {
                let q = j + s;
                let Some(lqi) = ws.l.get_mut(q).and_then(|row| row.get_mut(i)) else {
                    continue;
                };
                if let Some(ws_s) = w.get_mut(s) {
                    *ws_s -= p * *lqi;
                    *lqi += beta * *ws_s;
                }
            }
        }
    }
}

/// Solves `L y = b` for the unit lower-triangular `L` (row `i` holds its `i` entries).
pub(super) fn forward(l: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let mut y: Vec<f64> = Vec::with_capacity(b.len());
    for (row, &bi) in l.iter().zip(b) {
        let s: f64 = row.iter().zip(&y).map(|(a, yj)| a * yj).sum();
        y.push(bi - s);
    }
    y
}

/// Solves `L' x = y` for the unit lower-triangular `L` of [`forward`].
pub(super) fn backward(l: &[Vec<f64>], y: &[f64]) -> Vec<f64> {
    let mut x = y.to_vec();
    for i in (0..x.len()).rev() {
        let xi = x.get(i).copied().unwrap_or(0.0);
        if let Some(row) = l.get(i) {
            for (j, &lij) in row.iter().enumerate() {
                if let Some(xj) = x.get_mut(j) {
                    *xj -= lij * xi;
                }
            }
        }
    }
    x
}
