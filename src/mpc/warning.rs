//! Warnings of the controller: of [`super::Mpc::new`] (checked spec + settings → what the
//! controller cannot promise, [`MpcWarning`]), a requirement whose window reaches past the
//! prediction horizon, and one that a run with an end judges at its first sample alone;
//! of [`super::Mpc::plan`] (a step's wall time → [`StepOverrun`]), a step that took longer
//! than the sampling period; of a step's exact cost (Kelley's loop out of cut rounds →
//! [`CostNotConverged`]), a plan applied as an incumbent.
//!
//! Samples beyond the horizon are unknown to a step's MILP, and the encoder takes them as
//! satisfied ([`crate::milp::BeyondHorizon::Optimistic`]). A requirement that looks further
//! ahead than the horizon can then be planned as met at every step while the plant never meets
//! it: `eventually[0 s, 60 s] always[0 s, 30 s] (h2 >= 15)` with a 5 s period needs 18 samples,
//! and a 10-sample plan can always put the dwell just past its end. Such a run is not wrong
//! by the encoder's rules, but "optimal" at every step says nothing about the requirement, so
//! the user is told where and by how much.

use miette::Diagnostic;
use thiserror::Error;

use crate::check::horizon;
use crate::hir::Spec;
use crate::span::Span;

/// A requirement that looks further ahead than the prediction horizon.
///
/// `spec reach = eventually[0 s, 60 s] (h2 >= 15 cm);` at `period 5 s` with a horizon of 10
/// samples (50 s): the requirement needs 12.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error(
    "requirement `{requirement}` looks {needed} samples ahead ({needed_s} s), but the prediction \
     horizon is {horizon} samples ({horizon_s} s)"
)]
#[diagnostic(
    code(stlc::mpc::short_horizon),
    severity(Warning),
    help(
        "samples past the horizon count as satisfied until they come within it, so a plan can \
         be `optimal` on a future it cannot keep; use a horizon of at least {needed} samples \
         (`--horizon {needed}`)"
    )
)]
pub struct ShortHorizon {
    /// The requirement's name.
    pub requirement: String,
    /// The samples its window reaches ahead of the sample it is judged at.
    pub needed: u64,
    /// The same in seconds.
    pub needed_s: f64,
    /// The prediction horizon, samples.
    pub horizon: usize,
    /// The same in seconds.
    pub horizon_s: f64,
    /// The requirement's declaration.
    #[label("looks {needed} samples ahead")]
    pub at: Span,
}

/// The requirements of `spec` whose bounded windows reach further than `horizon` samples.
/// The reach through `end` is not counted: a run with an end re-plans towards it, and the
/// part of the window after the horizon comes into view as the run advances.
pub fn short_horizons(spec: &Spec, horizon_samples: usize) -> Vec<ShortHorizon> {
    spec.requirements
        .iter()
        .filter_map(|r| {
            let needed = horizon(spec, r.formula).future.samples;
            (needed > horizon_samples as u64).then(|| ShortHorizon {
                requirement: r.name.clone(),
                needed,
                needed_s: needed as f64 * spec.period_s,
                horizon: horizon_samples,
                horizon_s: horizon_samples as f64 * spec.period_s,
                at: r.span,
            })
        })
        .collect()
}

/// A requirement that does not mention `end`, in a run with an end time: the run judges it
/// once, at sample 0 (docs/model.md, "Open-ended runs"), so it constrains only the samples
/// its window reads from there. The same spec run open-ended holds it at every sample, and
/// a bare `q1 + q2 <= 5 kW` that the user meant for the whole run binds the first sample alone.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error(
    "requirement `{requirement}` does not mention `end`: a run with an end time judges it once, \
     at sample 0, so it constrains samples 0 to {reads} only"
)]
#[diagnostic(
    code(stlc::mpc::judged_at_start),
    severity(Warning),
    help(
        "to hold it over the whole run, write `always[0 s, end] (...)`; to hold it at every \
         sample without an end, run without one (open-ended)"
    )
)]
pub struct JudgedAtStart {
    /// The requirement's name.
    pub requirement: String,
    /// The last sample its window reads, from sample 0.
    pub reads: u64,
    /// The requirement's declaration.
    #[label("judged at sample 0 only")]
    pub at: Span,
}

/// The requirements of `spec` that a run with an end (`end_s` given) judges at sample 0
/// alone: those that do not mention `end`. None for an open-ended run.
pub fn judged_at_start(spec: &Spec, end_s: Option<f64>) -> Vec<JudgedAtStart> {
    if end_s.is_none() {
        return Vec::new();
    }
    spec.requirements
        .iter()
        .filter(|r| !crate::mpc::mentions_end(spec, r.formula))
        .map(|r| JudgedAtStart {
            requirement: r.name.clone(),
            reads: horizon(spec, r.formula).future.samples,
            at: r.span,
        })
        .collect()
}

/// What a controller cannot promise for its spec and settings ([`super::Mpc::warnings`]).
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
pub enum MpcWarning {
    /// A requirement that looks further ahead than the prediction horizon.
    #[error(transparent)]
    #[diagnostic(transparent)]
    ShortHorizon(ShortHorizon),
    /// A requirement that a run with an end judges at sample 0 alone.
    #[error(transparent)]
    #[diagnostic(transparent)]
    JudgedAtStart(JudgedAtStart),
}

/// A step whose [`super::Mpc::plan`] took longer than the sampling period (or the
/// [`super::MpcSettings::step_time_budget_s`] when one is set): on a real plant its input
/// arrives after the sample it was planned for.
///
/// The two-zone day (`docs/case-two-zones.md`) with `period 600 s` never triggers it; a
/// branch and bound that needs 2000 relaxations at a 5 s period does.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq, serde::Serialize)]
#[error(
    "step {sample} took {elapsed_ms:.1} ms to plan, longer than its budget of {budget_ms:.1} ms",
    elapsed_ms = elapsed_s * 1e3,
    budget_ms = budget_s * 1e3
)]
#[diagnostic(
    code(stlc::mpc::step_overrun),
    severity(Warning),
    help(
        "the input was applied late; set a deadline (`--deadline`) so that every step returns \
         in time, or a smaller horizon"
    )
)]
pub struct StepOverrun {
    /// The sample whose plan was late.
    pub sample: u32,
    /// Wall-clock seconds the `plan` call took.
    pub elapsed_s: f64,
    /// What it was allowed: the sampling period, or the configured step time budget.
    pub budget_s: f64,
}

/// The warning of sample `sample` when its plan took `elapsed_s` seconds against a budget of
/// `budget_s` seconds, `None` when it was in time. A pure function, so that the rule is
/// tested apart from the clock.
pub fn step_overrun(sample: u32, elapsed_s: f64, budget_s: f64) -> Option<StepOverrun> {
    // A NaN on either side is no evidence of lateness.
    (elapsed_s > budget_s).then_some(StepOverrun {
        sample,
        elapsed_s,
        budget_s,
    })
}

/// A step whose exact (quadratic) cost was solved by Kelley's cutting planes on HiGHS and
/// whose loop ran out of cut rounds ([`crate::milp::kelley::MAX_ROUNDS`]) before the true cost
/// came within the tolerance of the MILP's lower bound. Its last plan meets every row of the
/// step's MILP (the spec, the bounds), so it is applied as an incumbent
/// ([`super::StepStatus::Incumbent`] with this gap) rather than failing the step.
///
/// Seen on random models and specs where branch and bound gave a step to HiGHS: the loop
/// ended 2e-6 from a 1e-6 tolerance after 50 rounds.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq, serde::Serialize)]
#[error(
    "the exact cost of step {sample} did not converge after {rounds} cut rounds; its plan is an \
     incumbent {gap:e} (relative) above the proven lower bound"
)]
#[diagnostic(
    code(stlc::mpc::cost_not_converged),
    severity(Warning),
    help(
        "the plan meets the spec but may cost more than the optimum; raise the exact-cost \
         tolerance (`mpc.exact_tolerance`), or use branch and bound (`--backend branch-and-bound`)"
    )
)]
pub struct CostNotConverged {
    /// The sample whose plan is unconverged.
    pub sample: u32,
    /// Cut rounds run.
    pub rounds: usize,
    /// Relative gap `(J - lower bound) / max(1, |J|)` of the plan.
    pub gap: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_late_only_when_it_took_longer_than_its_budget() {
        assert_eq!(step_overrun(3, 0.5, 1.0), None);
        assert_eq!(
            step_overrun(3, 1.0, 1.0),
            None,
            "exactly the period is in time"
        );
        let late = step_overrun(3, 1.5, 1.0).unwrap();
        assert_eq!(late.sample, 3);
        assert_eq!(
            late.to_string(),
            "step 3 took 1500.0 ms to plan, longer than its budget of 1000.0 ms"
        );
        assert_eq!(step_overrun(3, f64::NAN, 1.0), None);
    }
}
