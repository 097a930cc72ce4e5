//! The sparse (banded) prediction of an open-loop plan: a column per model state and sample
//! and the dynamics `x_{t+1} = A x_t + B u_t + E w_t + f` as one row per state and sample
//! (stlpy's form), instead of each predicted signal being the dense expression over every
//! earlier input ([`super::DensePredictor`]).
//!
//! Both describe the same affine set, so the LP relaxations are equal; HiGHS' presolve and
//! bound propagation do much better over the banded rows (`docs/benchmarks.md`: 3-20x fewer
//! nodes on stlpy's scenarios). The closed loop keeps the dense form: its MILPs are small and
//! its state may be a Koopman lift with many more states than predicted signals.

use nalgebra::{DMatrix, DVector};

use crate::hir::{SignalId, Spec};
use crate::milp::model::{LinExpr, MilpModel, Origin, VarId};
use crate::model::LinearModel;

use super::binding::PredictedBinding;

/// How the open-loop problem states the dynamics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// State columns per sample with banded dynamics rows (stlpy's form).
    #[default]
    Sparse,
    /// Every predicted signal as the dense affine expression in the inputs (the MPC's form).
    Dense,
}

/// The predicted signals of a sparse plan.
pub(crate) struct SparsePrediction {
    /// Per predicted binding: its expressions at offsets `1 ..= Np`.
    pub exprs: Vec<Vec<LinExpr>>,
    /// Per predicted binding: whether its expressions are state columns already bounded by
    /// the signal's declared range (nothing left for `bound_prediction` to do).
    pub bounded: Vec<bool>,
}

/// The state index a predictor row reads alone (`y = x_i`: unit `c`, no feedthrough, no
/// offset), if any.
fn direct_state(p: &PredictedBinding) -> Option<usize> {
    if p.row.g != 0.0 || p.row.d.iter().any(|&d| d != 0.0) {
        return None;
    }
    let mut nonzero = p.row.c.iter().enumerate().filter(|(_, c)| **c != 0.0);
    match (nonzero.next(), nonzero.next()) {
        (Some((i, &1.0)), None) => Some(i),
        _ => None,
    }
}

/// The box each state can reach at offsets `1 ..= np` from `z0` with inputs in their bounds
/// (exact per state for a linear model: centre plus `sum_m |A^m B| r_u`), as `[lo, hi]` per
/// offset and state. It bounds the state columns that have no declared range, so that
/// big-M constants over them stay finite, as they are over the dense expressions, and
/// tightens the declared range of the others near the initial state (smaller big-M there:
/// on stlpy's NarrowPassage and SteppingStones, 1.4-1.6x less HiGHS time, docs/benchmarks.md).
fn reachable_box(
    linear: &LinearModel,
    inputs: &[(usize, (f64, f64))],
    z0: &DVector<f64>,
    w: &[Vec<f64>],
    np: usize,
) -> Vec<Vec<(f64, f64)>> {
    let m = linear.matrices();
    let n = z0.len();
    let b = DMatrix::from_fn(n, inputs.len(), |i, j| {
        inputs
            .get(j)
            .and_then(|&(col, _)| m.b.get((i, col)).copied())
            .unwrap_or(0.0)
    });
    // An unbounded input (no declared range) leaves every state it reaches unbounded.
    let (centre_u, radius_u): (Vec<f64>, Vec<f64>) = inputs
        .iter()
        .map(|&(_, (l, h))| {
            if l.is_finite() && h.is_finite() {
                (0.5 * (l + h), 0.5 * (h - l))
            } else {
                (0.0, f64::INFINITY)
            }
        })
        .unzip();
    let centre_u = DVector::from_vec(centre_u);
    let mut centre = z0.clone();
    let mut radius: DVector<f64> = DVector::zeros(n);
    // A^t B for t = 0, 1, ...
    let mut power = b.clone();
    let mut out = Vec::with_capacity(np);
    for t in 0..np {
        let wt = DVector::from_iterator(
            m.e.ncols(),
            (0..m.e.ncols()).map(|d| w.get(d).and_then(|s| s.get(t)).copied().unwrap_or(0.0)),
        );
        centre = &m.a * &centre + &b * &centre_u + &m.e * wt + &m.f;
        for (i, r) in radius.iter_mut().enumerate() {
            for (j, ru) in radius_u.iter().enumerate() {
                // Skipping zero coefficients keeps `0 * inf` out of the sum.
                let p = power.get((i, j)).copied().unwrap_or(0.0).abs();
                if p != 0.0 {
                    *r += p * ru;
                }
            }
        }
        power = &m.a * &power;
        out.push(
            centre
                .iter()
                .zip(radius.iter())
                .map(|(c, r)| (c - r, c + r))
                .collect(),
        );
    }
    out
}

/// Adds the state columns `x_{i, k+1 ..= k+Np}` and the dynamics rows of the open-loop plan
/// from `z0` at sample `k` to `model`, and returns the predicted signals over them.
///
/// A state that a predicted signal reads alone (`state px`, `output y = x_3`) gets that
/// signal's name and, when it declares one, its range as the column's bounds (stlpy's state
/// bounds) intersected with the reachable box; every other state column is bounded by the
/// reachable box. `inputs` are the
/// model's input columns and bounds in the order of `u_cols`; `w` the disturbance forecast.
/// `u_cols` has `np` columns per input, or `np + 1` when the plan also decides the input at
/// its last sample (read there by the feedthrough and the spec, moving no state).
#[allow(clippy::too_many_arguments)]
pub(crate) fn expressions(
    model: &mut MilpModel,
    spec: &Spec,
    linear: &LinearModel,
    predicted: &[PredictedBinding],
    inputs: &[(usize, (f64, f64))],
    z0: &DVector<f64>,
    u_cols: &[Vec<VarId>],
    w: &[Vec<f64>],
    k: u32,
    np: usize,
) -> SparsePrediction {
    let last_input = u_cols.first().map_or(0, Vec::len).saturating_sub(1);
    let m = linear.matrices();
    let n = z0.len();
    let states = &linear.signals().states;
    // The predicted binding that names each state column, if any.
    let mut owner: Vec<Option<usize>> = vec![None; n];
    for (index, p) in predicted.iter().enumerate() {
        if let Some(i) = direct_state(p)
            && let Some(slot) = owner.get_mut(i)
            && slot.is_none()
        {
            *slot = Some(index);
        }
    }
    let reach = reachable_box(linear, inputs, z0, w, np);
    let sample_of = |t: usize| k + u32::try_from(t).unwrap_or(u32::MAX - k);
    // x[t - 1][i]: state i at offset t = 1 ..= np.
    let mut x: Vec<Vec<VarId>> = Vec::with_capacity(np);
    for (t, boxes) in (1..=np).zip(&reach) {
        let sample = sample_of(t);
        let cols = (0..n)
            .map(|i| {
                let (lo, hi) = boxes
                    .get(i)
                    .copied()
                    .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
                match owner
                    .get(i)
                    .copied()
                    .flatten()
                    .and_then(|b| predicted.get(b))
                {
                    Some(p) => {
                        let signal = spec.signal(p.signal);
                        // The declared range, tightened by the reachable box where they meet (where
                        // they do not, the dynamics rows make the problem infeasible).
                        let (lo, hi) = signal.range.map_or((lo, hi), |r| {
                            if lo.max(r.lo) <= hi.min(r.hi) {
                                (lo.max(r.lo), hi.min(r.hi))
                            } else {
                                (r.lo, r.hi)
                            }
                        });
                        let origin = Origin {
                            span: signal.span,
                            sample: Some(sample),
                            ..Origin::default()
                        };
                        let id: SignalId = p.signal;
                        model.add_signal_var(
                            format!("{}_{sample}", signal.name),
                            (id, sample),
                            lo,
                            hi,
                            origin,
                        )
                    }
                    None => {
                        let name = states
                            .get(i)
                            .map_or_else(|| format!("x{i}"), |q| q.name.clone());
                        model.add_var(
                            format!("x.{name}_{sample}"),
                            crate::milp::VarKind::Continuous,
                            lo,
                            hi,
                            Origin {
                                sample: Some(sample),
                                ..Origin::default()
                            },
                        )
                    }
                }
            })
            .collect();
        x.push(cols);
    }
    // Dynamics: x_{t+1} - A x_t - B u_t = E w_t + f, x_0 = z0 folded into the constant.
    for t in 0..np {
        let Some(next) = x.get(t) else { break };
        for i in 0..n {
            let mut row = LinExpr::new();
            if let Some(&c) = next.get(i) {
                row.add_term(c, 1.0);
            }
            let mut rhs = m.f.get(i).copied().unwrap_or(0.0);
            for j in 0..n {
                let a = m.a.get((i, j)).copied().unwrap_or(0.0);
                if a == 0.0 {
                    continue;
                }
                match t
                    .checked_sub(1)
                    .and_then(|p| x.get(p))
                    .and_then(|cols| cols.get(j))
                {
                    Some(&c) => row.add_term(c, -a),
                    None => rhs += a * z0.get(j).copied().unwrap_or(0.0),
                }
            }
            for (cols, &(col, _)) in u_cols.iter().zip(inputs) {
                let b = m.b.get((i, col)).copied().unwrap_or(0.0);
                if b != 0.0
                    && let Some(&u) = cols.get(t)
                {
                    row.add_term(u, -b);
                }
            }
            for (d, series) in w.iter().enumerate() {
                let e = m.e.get((i, d)).copied().unwrap_or(0.0);
                rhs += e * series.get(t).copied().unwrap_or(0.0);
            }
            let name = states
                .get(i)
                .map_or_else(|| format!("x{i}"), |q| q.name.clone());
            let origin = Origin {
                sample: Some(sample_of(t + 1)),
                ..Origin::default()
            };
            model.add_row(
                format!("dyn.{name}_{}", sample_of(t + 1)),
                rhs,
                row,
                rhs,
                origin,
            );
        }
    }
    let mut exprs = Vec::with_capacity(predicted.len());
    let mut bounded = Vec::with_capacity(predicted.len());
    for (index, p) in predicted.iter().enumerate() {
        let own = direct_state(p).filter(|&i| owner.get(i).copied().flatten() == Some(index));
        let e = (1..=np)
            .map(|t| {
                let cols = x.get(t - 1);
                match (own, cols) {
                    (Some(i), Some(cols)) => cols
                        .get(i)
                        .map_or_else(LinExpr::new, |&c| LinExpr::term(c, 1.0)),
                    _ => {
                        let mut e = LinExpr::constant(p.row.g);
                        if let Some(cols) = cols {
                            for (&c, &coef) in cols.iter().zip(p.row.c.iter()) {
                                if coef != 0.0 {
                                    e.add_term(c, coef);
                                }
                            }
                        }
                        // Feedthrough at offset Np uses the input decided there, or the last
                        // planned one (held), as in the dense prediction.
                        let offset = t.min(last_input);
                        for (us, &d) in u_cols.iter().zip(&p.row.d) {
                            if d != 0.0
                                && let Some(&u) = us.get(offset)
                            {
                                e.add_term(u, d);
                            }
                        }
                        e
                    }
                }
            })
            .collect();
        exprs.push(e);
        bounded.push(own.is_some() && spec.signal(p.signal).range.is_some());
    }
    SparsePrediction { exprs, bounded }
}
