//! A finished run → its [`Summary`]: plant-side verdicts (monitor), termination, energy,
//! infeasible steps and timing.

use crate::hir::Formula;

use super::closed_loop::{MpcOutcome, Termination};
use super::error::ExperimentError;
use super::report::{FallbackStep, SpecVerdict, Summary, TerminationReport, timing_of};
use super::run::Experiment;
use super::trace::ClosedLoopTrace;
use super::verify::verify;
use crate::mpc::StepStatus;

/// Summarises `outcome` of `exp`. The plant verdicts are computed only for a complete run
/// (a run stopped early has no trace up to `end`; every verdict is then "not satisfied" with
/// robustness `-inf`).
pub fn summarize(
    exp: &Experiment,
    outcome: &MpcOutcome,
    spec_label: &str,
    predictor_label: &str,
) -> Result<Summary, ExperimentError> {
    let trace = &outcome.trace;
    let plant_verdicts = match outcome.termination {
        Termination::HorizonReached => verify(exp.spec(), trace, false)?
            .into_iter()
            .map(|v| SpecVerdict {
                name: v.name,
                satisfied: v.satisfied,
                robustness: v.robustness,
            })
            .collect(),
        _ => exp
            .spec()
            .requirements
            .iter()
            .map(|r| SpecVerdict {
                name: r.name.clone(),
                satisfied: false,
                robustness: f64::NEG_INFINITY,
            })
            .collect(),
    };
    let termination = match &outcome.termination {
        Termination::HorizonReached => TerminationReport::HorizonReached,
        Termination::Infeasible { step, explanation } => TerminationReport::Infeasible {
            step: *step,
            explanation: explanation.describe(exp.spec().period_s),
        },
        Termination::SolverLimit { step, limit } => TerminationReport::SolverLimit {
            step: *step,
            limit: limit.map(|l| l.to_string()),
        },
    };
    let infeasible_steps = trace.infeasible_steps();
    let fallback_steps = trace
        .steps
        .iter()
        .filter(|s| s.status.is_fallback())
        .map(|s| FallbackStep {
            step: s.step,
            applied: s.status.label(),
            gap: match s.status {
                StepStatus::Incumbent { gap } => Some(gap),
                _ => None,
            },
            predicted_robustness: s.predicted_robustness,
        })
        .collect();
    let (y, u) = reported_signals(exp.spec(), trace);
    let first = first_constrained_sample(exp);
    let from_first = |k0: usize| trace.steps.iter().filter(move |s| s.step >= k0);
    let y_min_constrained = first.and_then(|k0| {
        from_first(k0)
            .map(|s| s.y.get(y).copied().unwrap_or(f64::NAN))
            .reduce(f64::min)
    });
    // The sampled check cannot see a dip inside a period; the integrator's minimum over the
    // periods that start at or after the first constrained sample can.
    let y_min_between_constrained = first.and_then(|k0| {
        from_first(k0)
            .filter_map(|s| s.y_min_between.as_ref()?.get(y).copied())
            .reduce(f64::min)
    });
    let params = exp
        .spec()
        .params
        .iter()
        .map(|p| super::report::ParamReport {
            name: p.name.clone(),
            value: p.value,
            unit: p.unit.clone(),
            overridden: p.overridden,
        })
        .collect();
    Ok(Summary {
        params,
        spec: spec_label.to_owned(),
        predictor: predictor_label.to_owned(),
        settings: exp.config().clone(),
        termination,
        plant_verdicts,
        y_min_between: trace.y_min_between(y),
        y_min_constrained,
        y_min_between_constrained,
        energy: trace.energy_hours(u),
        infeasible_steps,
        fallback_steps,
        overrun_steps: trace.overrun_steps(),
        timing: timing_of(trace, outcome.elapsed_s),
    })
}

/// The output and the input the summary reports (energy, minima): the spec's first output and
/// first input, found in the trace by name (the first of the plant's when the spec's is not
/// the plant's own signal). For the paper: `y` and `u`.
pub fn reported_signals(spec: &crate::hir::Spec, trace: &ClosedLoopTrace) -> (usize, usize) {
    let first = |role: crate::hir::Role| spec.signals.iter().find(|s| s.role == role);
    let output = first(crate::hir::Role::Output)
        .and_then(|s| trace.output_index(&s.name))
        .unwrap_or(0);
    let input = first(crate::hir::Role::Input)
        .and_then(|s| trace.input_index(&s.name))
        .unwrap_or(0);
    (output, input)
}

/// The first sample of the first top-level `always[a, ..]` over an output predicate (for the
/// warm-water spec: `t_start / h`), used for "min y where constrained"; `None` if there is no
/// such requirement.
pub fn first_constrained_sample(exp: &Experiment) -> Option<usize> {
    let spec = exp.spec();
    let (output, _) = spec
        .signal_ids()
        .find(|(_, s)| s.role == crate::hir::Role::Output)?;
    spec.requirements.iter().find_map(|r| {
        let Formula::Always(iv, body) = &spec.formula(r.formula).kind else {
            return None;
        };
        let Formula::Predicate(p) = &spec.formula(*body).kind else {
            return None;
        };
        let on_output = p.expr.terms.iter().any(|(s, _)| *s == output);
        on_output.then_some(iv.lo as usize)
    })
}
