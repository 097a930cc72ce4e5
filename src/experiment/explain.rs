//! A run's first infeasible step → an [`InfeasibleStep`] diagnostic with a computed help line:
//! the earliest value of a time param (`t_start`) at which that step becomes feasible
//! (bisection), or else the margin the best plan misses by; and, for a spec with several
//! requirements, a minimal set of them that is infeasible together (deletion filter).
//!
//! Every question "is step `s` feasible with this spec?" is answered by replaying the run:
//! a fresh controller (policy `stop`, no deadline) is given the measured states and the
//! applied inputs of samples `0 .. s` (so its history is the run's, whatever it would have
//! planned) and solves step `s`.

use crate::check::{CheckOptions, check_source};
use crate::hir::Spec;
use crate::mpc::{InfeasibilityPolicy, InfeasibleStep, Mpc, StepStatus};
use crate::span::Source;

use super::closed_loop::MpcOutcome;
use super::error::ExperimentError;
use super::run::Experiment;

/// The canonical unit symbol of a param that moves a window: seconds.
const TIME_UNIT: &str = "s";

/// The diagnostic of the first infeasible (or softened) step of `outcome`, `None` if every
/// step was feasible. `source` and `opts` are the spec's text and the check options it was
/// checked with (params are re-checked with other values for the help line).
pub fn explain_first_infeasible(
    exp: &Experiment,
    outcome: &MpcOutcome,
    source: &Source,
    opts: &CheckOptions,
) -> Result<Option<InfeasibleStep>, ExperimentError> {
    let Some(record) = outcome.trace.steps.iter().find(|s| {
        matches!(
            s.status,
            StepStatus::Softened { .. } | StepStatus::Infeasible
        )
    }) else {
        return Ok(None);
    };
    let step = u32::try_from(record.step).unwrap_or(u32::MAX);
    let infeasibility = record
        .infeasibility
        .clone()
        .unwrap_or_else(crate::mpc::Infeasibility::unknown);
    let replay = Replay { exp, outcome, step };
    let mut help = Vec::new();
    if let Some(h) = earliest_param(&replay, exp.spec(), source, opts)? {
        help.push(h);
    }
    if help.is_empty()
        && let Some(v) = infeasibility.violation
    {
        let unit = infeasibility.unit.as_deref().unwrap_or("");
        help.push(format!(
            "the best plan misses by {v:.2e} {unit}: relaxing the threshold by that much, or \
             starting from a state that is closer, makes the step feasible"
        ));
    }
    let spec = exp.spec();
    if spec.requirements.len() > 1 {
        let minimal = deletion_filter(&replay, spec)?;
        if !minimal.is_empty() && minimal.len() < spec.requirements.len() {
            help.push(format!(
                "{} alone {} infeasible at this step (a minimal infeasible set of requirements)",
                minimal
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                if minimal.len() == 1 { "is" } else { "are" }
            ));
        }
    }
    let help = (!help.is_empty()).then(|| help.join("; "));
    Ok(Some(infeasibility.diagnostic(step, spec.period_s, help)))
}

/// A replay of the first `step` samples of a run.
struct Replay<'a> {
    exp: &'a Experiment,
    outcome: &'a MpcOutcome,
    step: u32,
}

impl Replay<'_> {
    /// Whether step `self.step` is feasible for `spec` with the run's history.
    fn feasible(&self, spec: &Spec) -> Result<bool, ExperimentError> {
        let mut settings = self.exp.controller().settings().clone();
        settings.policy = InfeasibilityPolicy::Stop;
        settings.deadline = None;
        let mut mpc = Mpc::new(spec, self.exp.controller().model().clone(), settings)?;
        for record in self.outcome.trace.steps.iter().take(self.step as usize + 1) {
            let k = u32::try_from(record.step).unwrap_or(u32::MAX);
            let d = mpc.plan(k, &self.exp.measurement(k, &record.x)?)?;
            if k == self.step {
                return Ok(d.status == StepStatus::Optimal);
            }
            mpc.set_applied(&self.exp.controller_inputs(record))?;
        }
        Ok(false)
    }
}

/// The earliest value (a whole number of periods, up to the run's end) of a time param at
/// which the step is feasible, as a help line; `None` if no time param makes it feasible.
fn earliest_param(
    replay: &Replay<'_>,
    spec: &Spec,
    source: &Source,
    opts: &CheckOptions,
) -> Result<Option<String>, ExperimentError> {
    let h = spec.period_s;
    let Some(end) = replay.exp.controller().end_sample() else {
        return Ok(None);
    };
    for param in spec
        .params
        .iter()
        .filter(|p| p.unit.as_deref() == Some(TIME_UNIT))
    {
        let with = |sample: u32| -> Option<Spec> {
            let mut o = opts.clone();
            o.params.retain(|(n, _)| n != &param.name);
            o.params.push((param.name.clone(), f64::from(sample) * h));
            check_source(source, &o).spec
        };
        let current = (param.value / h).floor() as u32;
        // INVARIANT of the bisection: `lo` infeasible, `hi` feasible.
        let (mut lo, mut hi) = (current, end);
        let Some(at_end) = with(hi) else { continue };
        if hi <= lo || !replay.feasible(&at_end)? {
            continue;
        }
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            let ok = match with(mid) {
                Some(s) => replay.feasible(&s)?,
                None => false,
            };
            if ok {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let value = f64::from(hi) * h;
        return Ok(Some(format!(
            "the earliest `{name}` at which step {step} is feasible is {value} s \
             (`--param {name}={value}`)",
            name = param.name,
            step = replay.step,
        )));
    }
    Ok(None)
}

/// A minimal set of requirements that is infeasible together at the step (names, in the
/// spec's order): remove each in turn and keep it removed while the rest stays infeasible.
fn deletion_filter(replay: &Replay<'_>, spec: &Spec) -> Result<Vec<String>, ExperimentError> {
    let mut kept: Vec<usize> = (0..spec.requirements.len()).collect();
    let subset = |keep: &[usize]| {
        let mut s = spec.clone();
        s.requirements = keep
            .iter()
            .filter_map(|&i| spec.requirements.get(i).cloned())
            .collect();
        s
    };
    let mut i = 0;
    while i < kept.len() {
        let mut without = kept.clone();
        without.remove(i);
        if !without.is_empty() && !replay.feasible(&subset(&without))? {
            kept = without;
        } else {
            i += 1;
        }
    }
    Ok(kept
        .iter()
        .filter_map(|&i| spec.requirements.get(i).map(|r| r.name.clone()))
        .collect())
}
