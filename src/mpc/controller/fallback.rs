//! What a step applies when its deadline comes without a solved plan: the previous plan
//! shifted by one sample, if the monitor finds that it meets the spec on its predicted
//! trajectory, else the safe input ([`crate::MpcSettings::safe_input`]). Also the monitor's
//! score of any plan ([`Mpc::evaluate_inputs`]), which every [`Decision`] reports.

use nalgebra::DVector;

use crate::hir::Role;
use crate::ir::NodeKind;
use crate::milp::MilpModel;
use crate::monitor::{self, MonitorOptions, Trace};

use super::Mpc;
use crate::mpc::binding::Measure;
use crate::mpc::decision::{Decision, Infeasibility, Measurement, PredictedSignal};
use crate::mpc::decision::{SolveStats, StepStatus};

/// A requirement on predicted outputs counts as met when the monitor's robustness is at least
/// minus this (output unit): the solvers meet rows to their primal feasibility tolerance
/// (1e-7 for HiGHS, 1e-8 for Clarabel), so a plan that holds an output predicate at its
/// threshold may read slightly below it. Requirements on inputs alone are judged exactly.
pub(crate) const PREDICTED_CHECK_TOL: f64 = 1e-6;

/// The safe input is chosen among at most this many constant candidates (the product of the
/// per-input candidates); beyond it each input keeps only its declared bounds.
const MAX_SAFE_CANDIDATES: usize = 4096;

/// The monitor's reading of a plan: its predicted signals and the spec's robustness on the
/// trajectory (history, then the plan).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Evaluation {
    /// Every predicted spec signal at `k ..= k + Np`.
    pub predicted: Vec<PredictedSignal>,
    /// The smallest robustness over the requirements, `None` if the monitor could not read
    /// the trajectory.
    pub robustness: Option<f64>,
    /// Every requirement that reads only inputs holds (exactly).
    pub inputs_ok: bool,
    /// Every requirement holds (those on predicted signals to [`PREDICTED_CHECK_TOL`]).
    pub all_ok: bool,
}

impl Mpc {
    /// The monitor's reading of the inputs `inputs` (per spec input, the values at samples
    /// `k .. k + Np - 1`) at step `k` from the lifted state `z0`.
    pub(crate) fn evaluate_inputs(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        inputs: &[Vec<f64>],
    ) -> Evaluation {
        let mut model = MilpModel::new();
        let u_cols = self.add_plan_columns(&mut model, k, false);
        let mut values = vec![0.0; model.num_vars()];
        for (cols, plan) in u_cols.iter().zip(inputs) {
            for (c, &v) in cols.iter().zip(plan) {
                if let Some(slot) = values.get_mut(c.index()) {
                    *slot = v;
                }
            }
        }
        let exprs = self.dense.expressions(z0, &u_cols, &m.forecast);
        let kk = k as usize;
        let predicted: Vec<PredictedSignal> = self
            .binding
            .predicted
            .iter()
            .zip(&self.history.measured)
            .zip(&exprs)
            .map(|((b, history), future)| {
                let now = match b.measure {
                    Measure::Feedthrough => self
                        .dense
                        .current(b.index, z0, &u_cols)
                        .eval(&values)
                        .unwrap_or(f64::NAN),
                    _ => history.get(kk).copied().unwrap_or(f64::NAN),
                };
                let mut v = Vec::with_capacity(self.dense.horizon() + 1);
                v.push(now);
                v.extend(future.iter().map(|e| e.eval(&values).unwrap_or(f64::NAN)));
                PredictedSignal {
                    name: self.spec.signal(b.signal).name.clone(),
                    values: v,
                }
            })
            .collect();
        let (robustness, inputs_ok, all_ok) = self.score(k, inputs, &predicted, m);
        Evaluation {
            predicted,
            robustness,
            inputs_ok,
            all_ok,
        }
    }

    /// The spec on the trajectory of samples `0 .. min(k + Np, end + 1)`: the history up to
    /// `k - 1`, then the plan's inputs, the predicted signals and the forecast.
    fn score(
        &self,
        k: u32,
        inputs: &[Vec<f64>],
        predicted: &[PredictedSignal],
        m: &Measurement,
    ) -> (Option<f64>, bool, bool) {
        let np = self.dense.horizon();
        let kk = k as usize;
        let len = self.end.map_or(kk + np, |e| (kk + np).min(e as usize + 1));
        let past = |h: &[f64]| h.get(..kk).map(<[f64]>::to_vec).unwrap_or_default();
        let series = |history: &[f64], future: &[f64]| {
            let mut v = past(history);
            v.extend_from_slice(future);
            v.truncate(len);
            v
        };
        let mut signals = Vec::new();
        for ((b, history), plan) in self
            .binding
            .inputs
            .iter()
            .zip(&self.history.applied)
            .zip(inputs)
        {
            signals.push((b.signal, series(history, plan)));
        }
        for ((b, history), p) in self
            .binding
            .predicted
            .iter()
            .zip(&self.history.measured)
            .zip(predicted)
        {
            signals.push((b.signal, series(history, &p.values)));
        }
        for (d, history) in self
            .binding
            .disturbances
            .iter()
            .zip(&self.history.disturbances)
        {
            let forecast = m.forecast.get(d.model).map_or(&[][..], Vec::as_slice);
            signals.push((d.signal, series(history, forecast)));
        }
        let Ok(trace) = Trace::with_len(len, signals) else {
            return (None, false, false);
        };
        let all: Vec<usize> = (0..self.spec.requirements.len()).collect();
        let Ok(verdicts) =
            monitor::evaluate_full(&self.spec, &all, &trace, &MonitorOptions::default())
        else {
            return (None, false, false);
        };
        // Open-ended: every requirement is judged at the current sample (as the MILP is).
        let root = if self.end.is_some() { 0 } else { kk };
        let (mut worst, mut inputs_ok, mut all_ok) = (f64::INFINITY, true, true);
        for (v, &input_only) in verdicts.iter().zip(&self.input_only) {
            let rho = v.robustness.get(root).copied().unwrap_or(f64::NEG_INFINITY);
            let sat = v.satisfied.get(root).copied().unwrap_or(false);
            worst = worst.min(rho);
            if input_only {
                inputs_ok &= sat;
                all_ok &= sat;
            } else {
                all_ok &= sat || rho >= -PREDICTED_CHECK_TOL;
            }
        }
        (Some(worst), inputs_ok, all_ok)
    }

    /// The previous plan shifted by one sample (its last input held), if the previous sample
    /// had one.
    fn shifted_plan(&self, k: u32) -> Option<Vec<Vec<f64>>> {
        let (at, plan) = self.last_plan.as_ref()?;
        let shift = k.checked_sub(*at).filter(|&s| s >= 1)? as usize;
        let np = self.dense.horizon();
        plan.iter()
            .map(|p| {
                let last = *p.last()?;
                let mut v: Vec<f64> = p.iter().skip(shift).copied().collect();
                v.resize(np, last);
                Some(v)
            })
            .collect()
    }

    /// The safe input and its evaluation (see [`crate::MpcSettings::safe_input`]).
    fn safe_plan(&self, k: u32, z0: &DVector<f64>, m: &Measurement) -> (Vec<Vec<f64>>, Evaluation) {
        let np = self.dense.horizon();
        let hold = |u: &[f64]| u.iter().map(|&v| vec![v; np]).collect::<Vec<_>>();
        if let Some(u) = &self.settings.safe_input {
            let plan = hold(u);
            let eval = self.evaluate_inputs(k, z0, m, &plan);
            return (plan, eval);
        }
        let mut best: Option<(Vec<Vec<f64>>, Evaluation)> = None;
        for u in self.safe_candidates() {
            let plan = hold(&u);
            let eval = self.evaluate_inputs(k, z0, m, &plan);
            let key = |e: &Evaluation| {
                (
                    e.inputs_ok,
                    e.all_ok,
                    e.robustness.unwrap_or(f64::NEG_INFINITY),
                )
            };
            let better = best.as_ref().is_none_or(|(_, b)| {
                let (a, b) = (key(&eval), key(b));
                (a.0, a.1)
                    .cmp(&(b.0, b.1))
                    .then(a.2.total_cmp(&b.2))
                    .is_gt()
            });
            if better {
                best = Some((plan, eval));
            }
        }
        best.unwrap_or_else(|| {
            let plan = Vec::new();
            let eval = self.evaluate_inputs(k, z0, m, &plan);
            (plan, eval)
        })
    }

    /// The constant inputs the safe input is chosen from: per input its bounds, the
    /// thresholds of every predicate on it alone, and the midpoints between consecutive ones
    /// (inside an open band such as `0.001 < u < 0.01`); the product over the inputs.
    fn safe_candidates(&self) -> Vec<Vec<f64>> {
        let per_input: Vec<Vec<f64>> = self
            .binding
            .inputs
            .iter()
            .map(|b| {
                let (lo, hi) = b.bounds;
                let mut points = vec![lo, hi];
                for n in &self.program.nodes {
                    if let NodeKind::Pred(p) = &n.kind
                        && let [(s, a)] = p.terms.as_slice()
                        && *s == b.signal
                        && *a != 0.0
                    {
                        let t = -p.constant / a;
                        if t.is_finite() && t >= lo && t <= hi {
                            points.push(t);
                        }
                    }
                }
                points.sort_by(f64::total_cmp);
                points.dedup();
                let mids: Vec<f64> = points
                    .windows(2)
                    .filter_map(|w| match w {
                        [a, b] => Some(0.5 * (a + b)),
                        _ => None,
                    })
                    .collect();
                points.extend(mids);
                points.sort_by(f64::total_cmp);
                points
            })
            .collect();
        let count = per_input
            .iter()
            .map(Vec::len)
            .try_fold(1usize, usize::checked_mul);
        let per_input = if count.is_some_and(|c| c <= MAX_SAFE_CANDIDATES) {
            per_input
        } else {
            self.binding
                .inputs
                .iter()
                .map(|b| vec![b.bounds.0, b.bounds.1])
                .collect()
        };
        let mut out: Vec<Vec<f64>> = vec![Vec::new()];
        for points in &per_input {
            out = out
                .iter()
                .flat_map(|prefix| {
                    points.iter().map(move |&p| {
                        let mut v = prefix.clone();
                        v.push(p);
                        v
                    })
                })
                .collect();
        }
        out
    }

    /// The decision of a step whose deadline came without a solved plan.
    pub(super) fn fallback(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        infeasibility: Option<Infeasibility>,
        stats: SolveStats,
    ) -> Decision {
        let shifted = self.shifted_plan(k).and_then(|plan| {
            let eval = self.evaluate_inputs(k, z0, m, &plan);
            eval.all_ok.then_some((plan, eval))
        });
        let (status, (plan, eval)) = match shifted {
            Some(p) => (StepStatus::ShiftedPlan, p),
            None => (StepStatus::SafeInput, self.safe_plan(k, z0, m)),
        };
        Decision {
            sample: k,
            status,
            objective: None,
            infeasibility,
            stats,
            input_names: self.input_names(),
            planned_inputs: plan,
            predicted: eval.predicted,
            predicted_robustness: eval.robustness,
            verdicts: Vec::new(),
        }
    }
}

/// Per requirement of `spec`: whether it reads only inputs.
pub(crate) fn input_only(spec: &crate::hir::Spec) -> Vec<bool> {
    spec.requirements
        .iter()
        .map(|r| {
            monitor::signals_used(spec, &[r.formula])
                .iter()
                .all(|&s| spec.signal(s).role == Role::Input)
        })
        .collect()
}
