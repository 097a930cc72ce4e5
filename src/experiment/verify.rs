//! Plant-side verification: a [`ClosedLoopTrace`] → a monitor [`Trace`] of the spec's signals
//! (by name) → per-requirement satisfaction and robustness ([`SampleVerdict`]: what the plant
//! did, not what the predictor promised).

use crate::check::horizon;
use crate::hir::{Role, SignalId, Spec};
use crate::monitor::{self, MonitorOptions, Trace};

use super::error::ExperimentError;
use super::trace::ClosedLoopTrace;

/// The verdict of one requirement on a plant trace.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleVerdict {
    /// The requirement's name.
    pub name: String,
    /// Samples at which it was judged: sample 0, or (open-ended) those whose future window
    /// fits in the trace.
    pub samples: usize,
    /// Whether it held at every one of them.
    pub satisfied: bool,
    /// How many of them it failed at.
    pub violations: usize,
    /// The smallest robustness over them.
    pub robustness: f64,
    /// The first sample where it failed, if any.
    pub first_violation: Option<usize>,
}

/// The monitor trace of `trace` for the signals of `spec`, by name: inputs from the applied
/// inputs, outputs and states from the plant (an output or state the plant names both ways is
/// read as its output), disturbances from what the plant saw.
///
/// The final sample's input is the last plan's for it; a sample without one (a run too short
/// to have a plan for it, a step without a plan) repeats the last input before it, or 0
/// before any (the plant never feels it: only the monitor reads it).
pub fn monitor_trace(spec: &Spec, trace: &ClosedLoopTrace) -> Result<Trace, ExperimentError> {
    let at = |v: &[f64], j: usize| v.get(j).copied().unwrap_or(f64::NAN);
    let mut columns: Vec<(SignalId, Vec<f64>)> = Vec::new();
    for (id, s) in spec.signal_ids() {
        let values: Option<Vec<f64>> = match s.role {
            Role::Input => trace.input_index(&s.name).map(|j| {
                let mut last = 0.0;
                trace
                    .steps
                    .iter()
                    .map(|st| {
                        let u = at(&st.u, j);
                        if u.is_finite() {
                            last = u;
                        }
                        last
                    })
                    .collect()
            }),
            Role::Output | Role::State => trace
                .output_index(&s.name)
                .map(|j| trace.steps.iter().map(|st| at(&st.y, j)).collect())
                .or_else(|| {
                    trace
                        .state_index(&s.name)
                        .map(|j| trace.steps.iter().map(|st| at(&st.x, j)).collect())
                }),
            Role::Disturbance => trace
                .disturbance_index(&s.name)
                .map(|j| trace.steps.iter().map(|st| at(&st.w, j)).collect()),
        };
        if let Some(values) = values {
            columns.push((id, values));
        }
    }
    Trace::with_len(trace.steps.len(), columns).map_err(|source| ExperimentError::Verify { source })
}

/// Every requirement of `spec` on the plant trace, in source order, read as the controller
/// enforces it: with an end time (`at_every_sample = false`) at sample 0; open-ended, at every
/// sample `k` whose future window `k + horizon` lies within the trace (past windows are
/// truncated at sample 0, as the language defines; a requirement that mentions `end` at
/// sample 0 only).
pub fn verify(
    spec: &Spec,
    trace: &ClosedLoopTrace,
    at_every_sample: bool,
) -> Result<Vec<SampleVerdict>, ExperimentError> {
    let len = trace.steps.len();
    let monitor_trace = monitor_trace(spec, trace)?;
    let order = monitor::in_source_order(spec);
    let full = monitor::evaluate_full(spec, &order, &monitor_trace, &MonitorOptions::default())
        .map_err(|source| ExperimentError::Verify { source })?;
    Ok(full
        .into_iter()
        .zip(order)
        .map(|(v, i)| {
            let judged = match spec.requirements.get(i) {
                Some(r) if at_every_sample => {
                    let future = horizon(spec, r.formula).future;
                    let reach = usize::try_from(future.samples).unwrap_or(usize::MAX);
                    if future.end {
                        1
                    } else {
                        len.saturating_sub(reach)
                    }
                }
                _ => 1,
            };
            let rob = v.robustness.iter().take(judged);
            SampleVerdict {
                name: v.name.clone(),
                samples: judged.min(len),
                satisfied: v.satisfied.iter().take(judged).all(|s| *s),
                violations: v.satisfied.iter().take(judged).filter(|s| !**s).count(),
                robustness: rob.copied().fold(f64::INFINITY, f64::min),
                first_violation: v.satisfied.iter().take(judged).position(|s| !*s),
            }
        })
        .collect())
}
