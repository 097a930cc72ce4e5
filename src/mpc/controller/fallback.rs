//! What a step applies when its deadline comes without a solved plan: the previous plan
//! shifted by one sample, if the monitor finds that it meets the spec on its predicted
//! trajectory, else the safe input ([`crate::MpcSettings::safe_input`]); both scored as every
//! plan is ([`Mpc::evaluate`]).

use crate::hir::Role;
use crate::ir::NodeKind;
use crate::milp::SolveStatus;
use crate::monitor;

use super::Mpc;
use super::decide::{Evaluation, StepView};
use crate::mpc::decision::{Decision, Infeasibility, SolveStats, StepStatus};

/// The safe input is chosen among at most this many constant candidates (the product of the
/// per-input candidates); beyond it each input keeps only its declared bounds.
const MAX_SAFE_CANDIDATES: usize = 4096;

impl Mpc {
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
    fn safe_plan(&self, step: &StepView<'_>) -> (Vec<Vec<f64>>, Evaluation) {
        let np = self.dense.horizon();
        let hold = |u: &[f64]| u.iter().map(|&v| vec![v; np]).collect::<Vec<_>>();
        if let Some(u) = &self.settings.safe_input {
            let plan = hold(u);
            let eval = self.evaluate(step, &plan);
            return (plan, eval);
        }
        let mut best: Option<(Vec<Vec<f64>>, Evaluation)> = None;
        for u in self.safe_candidates() {
            let plan = hold(&u);
            let eval = self.evaluate(step, &plan);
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
            let eval = self.evaluate(step, &plan);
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

    /// The decision of a step whose deadline came without a solved plan (`limit`: the limit
    /// the solver stopped at, if known).
    pub(super) fn fallback(
        &self,
        step: &StepView<'_>,
        infeasibility: Option<Infeasibility>,
        stats: SolveStats,
        limit: Option<SolveStatus>,
    ) -> Decision {
        let shifted = self.shifted_plan(step.k).and_then(|plan| {
            let eval = self.evaluate(step, &plan);
            eval.all_ok.then_some((plan, eval))
        });
        let (status, (plan, eval)) = match shifted {
            Some(p) => (StepStatus::ShiftedPlan, p),
            None => (StepStatus::SafeInput, self.safe_plan(step)),
        };
        Decision {
            sample: step.k,
            status,
            objective: None,
            infeasibility,
            stats,
            limit,
            input_names: self.input_names(),
            planned_inputs: plan,
            predicted: eval.predicted,
            predicted_robustness: eval.robustness,
            verdicts: Vec::new(),
            overrun: None,
            cost_not_converged: None,
            problem: None,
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
