//! The softened problem of an infeasible step (minimise the largest violation of the output
//! predicates, then the cost) and the explanation of what cannot be met.

use std::collections::HashSet;

use crate::hir::SignalId;
use crate::ir::{self, NodeKind, Program};
use crate::milp::{self, LinExpr};

use super::{Controller, Infeasibility, SOFTEN_SLACK_TOL, Softened, StepModel};
use crate::mpc::error::MpcError;
use crate::mpc::step::PlanOutcome;

impl Controller<'_> {
    /// The softened problem of step `k`: minimise the largest violation of the output
    /// predicates on predicted samples (phase 1), then, if `plan` is set, the cost with that
    /// violation allowed (phase 2). Returns what could not be met, the plan and the solves.
    pub(super) fn soften(&mut self, k: u32, plan: bool) -> Result<(Softened, usize), MpcError> {
        let exp = self.exp;
        let StepModel {
            mut model,
            u_cols,
            outputs,
            slack,
        } = self.build(k, &exp.soft_program, exp.soft_pseudo)?;
        let unknown = Softened {
            plan: None,
            explanation: Infeasibility::unknown(),
        };
        let Some((_, future)) = slack else {
            return Ok((unknown, 0));
        };
        model.set_objective(milp::Sense::Minimize, LinExpr::term(future, 1.0));
        let (values, phase1_solves) = self.solve_linear(&model, k)?;
        let Some((values, v)) = values.and_then(|x| Some((x.clone(), *x.get(future.index())?)))
        else {
            return Ok((unknown, phase1_solves));
        };
        let explanation = self.explain(k, &values, &outputs, v);
        if !plan {
            return Ok((
                Softened {
                    plan: None,
                    explanation,
                },
                phase1_solves,
            ));
        }
        let hi = model.var(future).map_or(v, |var| var.hi);
        model.set_bounds(future, 0.0, (v + SOFTEN_SLACK_TOL).min(hi).max(v));
        model.set_objective(milp::Sense::Minimize, LinExpr::new());
        let outcome = self.plan(&mut model, &outputs, &u_cols, k)?;
        Ok(match outcome {
            PlanOutcome::Solved(p) => {
                let solves = p.solves + phase1_solves;
                (
                    Softened {
                        plan: Some((p, u_cols)),
                        explanation,
                    },
                    solves,
                )
            }
            PlanOutcome::Infeasible { solves } | PlanOutcome::Limit { solves } => (
                Softened {
                    plan: None,
                    explanation,
                },
                solves + phase1_solves,
            ),
        })
    }

    /// Which requirement and sample the best softened plan misses: the first predicted
    /// sample, among those where a requirement needs one of its output predicates, at which
    /// the plan leaves that predicate (tightened by the margin at that depth) below its threshold.
    fn explain(
        &self,
        k: u32,
        values: &[f64],
        outputs: &[LinExpr],
        violation: f64,
    ) -> Infeasibility {
        let exp = self.exp;
        let Some(output) = exp
            .binding
            .predicted
            .iter()
            .find(|p| p.is_output)
            .map(|p| p.signal)
        else {
            return Infeasibility::unknown();
        };
        let predicted: Vec<f64> = outputs
            .iter()
            .map(|e| e.eval(values).unwrap_or(f64::NAN))
            .collect();
        // A miss smaller than half the violation is rounding, not the reason.
        let threshold = -SOFTEN_SLACK_TOL.max(0.5 * violation);
        let mut first: Option<(u32, Vec<String>)> = None;
        for root in &exp.program.requirements {
            for (node, lo, hi) in preds_under(&exp.program, root.node, exp.end) {
                let Some(NodeKind::Pred(p)) = exp.program.node(node).map(|n| &n.kind) else {
                    continue;
                };
                let Some(coef) = p.terms.iter().find(|(s, _)| *s == output).map(|(_, c)| *c) else {
                    continue;
                };
                if p.terms
                    .iter()
                    .any(|(s, _)| *s != output && !is_pseudo(&exp.program, *s))
                {
                    continue;
                }
                let miss = predicted.iter().zip(k + 1..).find(|(y, sample)| {
                    (lo..=hi).contains(sample)
                        && coef * **y + p.constant - exp.tightening_at(sample - k) < threshold
                });
                let Some((_, sample)) = miss else { continue };
                match &mut first {
                    Some((s, names)) if *s == sample => {
                        if !names.contains(&root.name) {
                            names.push(root.name.clone());
                        }
                    }
                    Some((s, _)) if *s < sample => {}
                    _ => first = Some((sample, vec![root.name.clone()])),
                }
            }
        }
        Infeasibility {
            violation: Some(violation),
            requirements: first.as_ref().map(|(_, n)| n.clone()).unwrap_or_default(),
            sample: first.map(|(s, _)| s),
        }
    }
}

fn is_pseudo(program: &Program, s: SignalId) -> bool {
    program
        .signal(s)
        .is_some_and(|sig| sig.name.starts_with("__"))
}

/// The predicate nodes reachable from `root` (evaluated at sample 0), each with a range of
/// absolute samples that covers every sample where the root may need it (windows shifted
/// forwards for future operators, backwards for past ones, clamped to `0 ..= end`).
fn preds_under(program: &Program, root: ir::NodeId, end: u32) -> Vec<(ir::NodeId, u32, u32)> {
    let mut out = Vec::new();
    let mut stack = vec![(root, 0u32, 0u32)];
    let mut seen = HashSet::new();
    while let Some((id, lo, hi)) = stack.pop() {
        if !seen.insert((id, lo, hi)) {
            continue;
        }
        let Some(node) = program.node(id) else {
            continue;
        };
        let fwd = |w: &ir::Window| {
            (
                lo.saturating_add(w.lo).min(end),
                hi.saturating_add(w.hi).min(end),
            )
        };
        let back = |w: &ir::Window| (lo.saturating_sub(w.hi), hi.saturating_sub(w.lo));
        match &node.kind {
            NodeKind::Pred(_) => out.push((id, lo, hi)),
            NodeKind::True | NodeKind::False => {}
            NodeKind::And(c) | NodeKind::Or(c) => stack.extend(c.iter().map(|&c| (c, lo, hi))),
            NodeKind::Always(w, a) | NodeKind::Eventually(w, a) => {
                let (l, h) = fwd(w);
                stack.push((*a, l, h));
            }
            NodeKind::Historically(w, a) | NodeKind::Once(w, a) => {
                let (l, h) = back(w);
                stack.push((*a, l, h));
            }
            NodeKind::Until(w, a, b) | NodeKind::Release(w, a, b) => {
                let (_, h) = fwd(w);
                stack.push((*a, lo, h));
                stack.push((*b, lo, h));
            }
            NodeKind::Since(w, a, b) | NodeKind::Trigger(w, a, b) => {
                let (l, _) = back(w);
                stack.push((*a, l, hi));
                stack.push((*b, l, hi));
            }
        }
    }
    out.sort_by_key(|&(id, lo, _)| (id, lo));
    out
}
