//! The softened problem of an infeasible step (minimise the largest violation of the output
//! predicates, then the cost) and the explanation of what cannot be met.

use std::collections::HashSet;

use nalgebra::DVector;

use crate::ir::{self, NodeKind, Program};
use crate::milp::{self, LinExpr};

use super::Mpc;
use super::decide::SOFTEN_SLACK_TOL;
use super::step_problem::StepProblem;
use crate::mpc::decision::{Infeasibility, Measurement};
use crate::mpc::error::MpcError;
use crate::mpc::step::{Plan, StepSolution};

impl Mpc {
    /// The softened problem of step `k`: minimise the largest violation of the output
    /// predicates on predicted samples (phase 1), then, if `plan` is set, the cost with that
    /// violation allowed (phase 2). Returns what could not be met, phase 2's plan with the
    /// softened problem it solves (if computed and solved), and the solver calls of both
    /// phases.
    #[expect(
        clippy::type_complexity,
        reason = "the three results are named at the one caller, `decide_infeasible`"
    )]
    pub(super) fn soften(
        &mut self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        plan: bool,
    ) -> Result<(Infeasibility, Option<(StepProblem, Plan)>, usize), MpcError> {
        let mut problem = self.build(k, z0, m, &self.soft_program, self.soft_pseudo)?;
        let Some((_, future)) = problem.slack else {
            return Ok((Infeasibility::unknown(), None, 0));
        };
        let model = &mut problem.model;
        model.set_objective(milp::Sense::Minimize, LinExpr::term(future, 1.0));
        let (values, phase1_solves) = self.solve_linear(model, k)?;
        self.budget = self.budget.after(phase1_solves);
        let Some((values, v)) = values.and_then(|x| Some((x.clone(), *x.get(future.index())?)))
        else {
            return Ok((Infeasibility::unknown(), None, phase1_solves));
        };
        let explanation = self.explain(k, &values, &problem.signals, v);
        if !plan {
            return Ok((explanation, None, phase1_solves));
        }
        let model = &mut problem.model;
        let hi = model.var(future).map_or(v, |var| var.hi);
        model.set_bounds(future, 0.0, (v + SOFTEN_SLACK_TOL).min(hi).max(v));
        model.set_objective(milp::Sense::Minimize, LinExpr::new());
        let solution = self.solve_step(&mut problem, k)?;
        let solves = solution.solves() + phase1_solves;
        Ok(match solution {
            StepSolution::Solved(p) => (explanation, Some((problem, p)), solves),
            StepSolution::Infeasible { .. } | StepSolution::Limit { .. } => {
                (explanation, None, solves)
            }
        })
    }

    /// Which requirement and sample the best softened plan misses: the first predicted
    /// sample, among those where a requirement needs one of its predicates on a single
    /// predicted signal, at which the plan leaves that predicate (tightened by the margin at
    /// that depth) below its threshold.
    fn explain(
        &self,
        k: u32,
        values: &[f64],
        signals: &[(Option<LinExpr>, Vec<LinExpr>)],
        violation: f64,
    ) -> Infeasibility {
        let predicted: Vec<Vec<f64>> = signals
            .iter()
            .map(|(_, exprs)| {
                exprs
                    .iter()
                    .map(|e| e.eval(values).unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        let end = self.end.unwrap_or(k + self.horizon_samples());
        // A miss smaller than half the violation is rounding, not the reason.
        let threshold = -SOFTEN_SLACK_TOL.max(0.5 * violation);
        let mut first: Option<(u32, Vec<String>, Located)> = None;
        for root in &self.program.requirements {
            let (lo0, hi0) = if self.end.is_some() { (0, 0) } else { (k, k) };
            for (node, lo, hi) in preds_under(&self.program, root.node, (lo0, hi0), end) {
                let Some(NodeKind::Pred(p)) = self.program.node(node).map(|n| &n.kind) else {
                    continue;
                };
                let mut declared = p.terms.iter().filter(|(s, _)| !self.program.is_pseudo(*s));
                let (Some(&(signal, coef)), None) = (declared.next(), declared.next()) else {
                    continue;
                };
                let Some(series) = self
                    .binding
                    .predicted
                    .iter()
                    .position(|b| b.signal == signal)
                    .and_then(|i| predicted.get(i))
                else {
                    continue;
                };
                let miss = series.iter().zip(k + 1..).find(|(y, sample)| {
                    (lo..=hi).contains(sample)
                        && coef * **y + p.constant - self.tightening_at(sample - k) < threshold
                });
                let Some((_, sample)) = miss else { continue };
                let located = Located {
                    requirement: root.span,
                    predicate: self.program.node(node).map(|n| n.span),
                    unit: self.spec.signal(signal).unit.clone(),
                };
                match &mut first {
                    Some((s, names, _)) if *s == sample => {
                        if !names.contains(&root.name) {
                            names.push(root.name.clone());
                        }
                    }
                    Some((s, _, _)) if *s < sample => {}
                    _ => first = Some((sample, vec![root.name.clone()], located)),
                }
            }
        }
        let (sample, requirements, located) = match first {
            Some((s, names, at)) => (Some(s), names, Some(at)),
            None => (None, Vec::new(), None),
        };
        Infeasibility {
            violation: Some(violation),
            requirements,
            sample,
            requirement_span: located.as_ref().map(|l| l.requirement),
            predicate_span: located.as_ref().and_then(|l| l.predicate),
            unit: located.and_then(|l| l.unit),
        }
    }
}

/// Where in the spec the first miss is: the requirement, the predicate, its signal's unit.
struct Located {
    requirement: crate::span::Span,
    predicate: Option<crate::span::Span>,
    unit: Option<String>,
}

/// The predicate nodes reachable from `root` (evaluated at samples `at`), each with a range
/// of absolute samples that covers every sample where the root may need it (windows shifted
/// forwards for future operators, backwards for past ones, clamped to `0 ..= end`).
fn preds_under(
    program: &Program,
    root: ir::NodeId,
    at: (u32, u32),
    end: u32,
) -> Vec<(ir::NodeId, u32, u32)> {
    let mut out = Vec::new();
    let mut stack = vec![(root, at.0, at.1)];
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
