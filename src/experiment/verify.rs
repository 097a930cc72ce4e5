//! Plant-side verification: a [`ClosedLoopTrace`] → a monitor [`Trace`] of the spec's
//! signals → per-requirement satisfaction and robustness (what the plant did, not what the
//! predictor promised).

use crate::hir::{Role, SignalId, Spec};
use crate::monitor::{self, Trace};

use super::error::ExperimentError;
use super::report::SpecVerdict;
use super::trace::ClosedLoopTrace;

/// The monitor trace of `trace` for the signals of `spec`: inputs from the applied inputs,
/// outputs and states from the measured plant state, disturbances from the forecast.
/// `output_of` maps a plant state to the output.
pub fn monitor_trace(
    spec: &Spec,
    trace: &ClosedLoopTrace,
    output_of: &dyn Fn(&[f64]) -> f64,
) -> Result<Trace, ExperimentError> {
    let last_applied = trace
        .steps
        .iter()
        .rev()
        .map(|s| s.u)
        .find(|u| u.is_finite())
        .unwrap_or(0.0);
    let mut columns: Vec<(SignalId, Vec<f64>)> = Vec::new();
    for (i, s) in spec.signals.iter().enumerate() {
        let id = SignalId(u32::try_from(i).unwrap_or(u32::MAX));
        let values: Vec<f64> = match s.role {
            // The final sample's input is the last plan's; a run too short to have one
            // repeats the last applied input (it is only used by the monitor).
            Role::Input => trace
                .steps
                .iter()
                .map(|st| if st.u.is_finite() { st.u } else { last_applied })
                .collect(),
            Role::Output => trace.steps.iter().map(|st| output_of(&st.x)).collect(),
            Role::Disturbance => trace.steps.iter().map(|st| st.w).collect(),
            Role::State => {
                let Some(j) = trace.state_names.iter().position(|n| *n == s.name) else {
                    continue;
                };
                trace
                    .steps
                    .iter()
                    .map(|st| st.x.get(j).copied().unwrap_or(f64::NAN))
                    .collect()
            }
        };
        columns.push((id, values));
    }
    Trace::new(columns).map_err(|source| ExperimentError::Verify { source })
}

/// Evaluates every requirement of `spec` on the plant trace at sample 0.
pub fn verify(
    spec: &Spec,
    trace: &ClosedLoopTrace,
    output_of: &dyn Fn(&[f64]) -> f64,
) -> Result<Vec<SpecVerdict>, ExperimentError> {
    let t = monitor_trace(spec, trace, output_of)?;
    let verdicts =
        monitor::evaluate(spec, &t).map_err(|source| ExperimentError::Verify { source })?;
    Ok(verdicts
        .into_iter()
        .map(|v| SpecVerdict {
            name: v.name,
            satisfied: v.satisfied,
            robustness: v.robustness,
        })
        .collect())
}
