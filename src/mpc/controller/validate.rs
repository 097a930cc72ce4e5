//! What the controller refuses before it compiles or plans: [`MpcSettings`] out of range, a
//! spec and a model that do not fit each other, a run's end that is not a whole number of
//! periods, and a [`Measurement`] of the wrong shape → an [`MpcError`] naming the setting or
//! the value.

use crate::hir::Spec;
use crate::mpc::binding::Binding;
use crate::mpc::decision::Measurement;
use crate::mpc::error::MpcError;
use crate::mpc::model::PredictionModel;
use crate::mpc::settings::{Deadline, MpcSettings};

use super::{MAX_END_SAMPLES, MAX_HORIZON, Mpc, mentions_end};

/// Relative tolerance for "a whole number of periods" (`end / h`, model period vs spec's).
const PERIOD_MULTIPLE_TOL: f64 = 1e-9;

/// Every setting is in its range.
pub(super) fn check_settings(s: &MpcSettings) -> Result<(), MpcError> {
    let bad = |key: &'static str, reason: &'static str| Err(MpcError::Setting { key, reason });
    if s.horizon == 0 {
        return bad("mpc.horizon", "must be at least 1");
    }
    if s.horizon > MAX_HORIZON {
        return Err(MpcError::TooLarge {
            key: "mpc.horizon",
            given: s.horizon as u64,
            max: MAX_HORIZON as u64,
            what: "samples",
            constant: "MAX_HORIZON",
            hint: "a horizon covers what the controller must foresee, not the whole run",
        });
    }
    if s.end_s.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
        return bad("mpc.end_s", "must be a positive number of seconds");
    }
    let weights_ok = s
        .cost
        .outputs
        .iter()
        .all(|c| c.weight.is_finite() && c.weight >= 0.0 && c.reference.is_finite())
        && s.cost
            .inputs
            .iter()
            .all(|c| c.weight.is_finite() && c.weight >= 0.0);
    if !weights_ok {
        return bad(
            "mpc.q / mpc.r",
            "weights must be finite and non-negative, references finite",
        );
    }
    if !s
        .cost
        .reference_schedules
        .iter()
        .all(|r| !r.values.is_empty() && r.values.iter().all(|v| v.is_finite()))
    {
        return bad(
            "mpc.reference_schedules",
            "each schedule needs at least one value, all finite",
        );
    }
    let tol = s.cost.exact_tolerance.0;
    if !(tol.is_finite() && tol > 0.0) {
        return bad("mpc.exact_tolerance", "must be positive");
    }
    check_margins_and_limits(s)?;
    check_solver(s)
}

/// The margins, the input limits, the rate weights and limits are in their ranges.
fn check_margins_and_limits(s: &MpcSettings) -> Result<(), MpcError> {
    let bad = |key: &'static str, reason: &'static str| Err(MpcError::Setting { key, reason });
    if !(s.margin.is_finite() && s.margin >= 0.0) {
        return bad("mpc.margin", "must be finite and non-negative");
    }
    if !(s.margin_growth.is_finite() && s.margin_growth >= 0.0) {
        return bad("mpc.margin_growth", "must be finite and non-negative");
    }
    if s.margin_per_depth
        .iter()
        .any(|m| !(m.is_finite() && *m >= 0.0))
    {
        return bad("mpc.margin_per_depth", "must be finite and non-negative");
    }
    if s.input_limits
        .iter()
        .any(|l| !(l.lo.is_finite() && l.hi.is_finite() && l.lo <= l.hi))
    {
        return bad("mpc.u_min / mpc.u_max", "need finite bounds with lo <= hi");
    }
    if s.cost
        .rates
        .iter()
        .any(|c| !(c.weight.is_finite() && c.weight >= 0.0))
    {
        return bad("mpc.rates", "rate weights must be finite and non-negative");
    }
    if s.rate_limits
        .iter()
        .any(|l| !(l.max.is_finite() && l.max > 0.0))
    {
        return bad(
            "mpc.rate_limits",
            "a rate limit must be a positive finite move per sample",
        );
    }
    Ok(())
}

/// The solver's limits, the deadline and the safe input are in their ranges.
fn check_solver(s: &MpcSettings) -> Result<(), MpcError> {
    let bad = |key: &'static str, reason: &'static str| Err(MpcError::Setting { key, reason });
    let sv = &s.solver;
    if !(sv.time_limit_s.is_finite() && sv.time_limit_s > 0.0) {
        return bad("solver.time_limit_s", "must be positive");
    }
    if !(sv.mip_gap.is_finite() && sv.mip_gap >= 0.0) {
        return bad("solver.mip_gap", "must be finite and non-negative");
    }
    if sv.max_nodes == 0 {
        return bad("solver.max_nodes", "must be at least 1");
    }
    if let Some(Deadline::Seconds(t)) = s.deadline
        && !(t.is_finite() && t > 0.0)
    {
        return bad("mpc.deadline", "must be a positive number of seconds");
    }
    if s.safe_input
        .as_ref()
        .is_some_and(|u| u.iter().any(|v| !v.is_finite()))
    {
        return bad("mpc.safe_input", "must be finite");
    }
    if s.step_time_budget_s
        .is_some_and(|b| !(b.is_finite() && b >= 0.0))
    {
        return bad(
            "mpc.step_time_budget_s",
            "must be a finite, non-negative number of seconds",
        );
    }
    Ok(())
}

/// The model samples at the spec's period.
pub(super) fn check_period(spec: &Spec, model: &PredictionModel) -> Result<(), MpcError> {
    let period = spec.period_s;
    let model_period = model.linear().period_s();
    if (model_period - period).abs() > PERIOD_MULTIPLE_TOL * period.abs().max(1.0) {
        return Err(MpcError::PeriodMismatch {
            spec_s: period,
            model_s: model_period,
        });
    }
    Ok(())
}

/// The run's last sample `end / h` (`None` when open-ended): a whole number of periods, not
/// too many, and required by a spec that reads `end`.
pub(super) fn end_sample(spec: &Spec, settings: &MpcSettings) -> Result<Option<u32>, MpcError> {
    let period = spec.period_s;
    let Some(end_s) = settings.end_s else {
        if let Some(r) = spec
            .requirements
            .iter()
            .find(|r| mentions_end(spec, r.formula))
        {
            return Err(MpcError::EndRequired {
                requirement: r.name.clone(),
                at: r.span,
            });
        }
        return Ok(None);
    };
    let ratio = end_s / period;
    if (ratio - ratio.round()).abs() > PERIOD_MULTIPLE_TOL * ratio.max(1.0) || ratio < 1.0 {
        return Err(MpcError::EndNotMultiple {
            end_s,
            period_s: period,
        });
    }
    if ratio > f64::from(MAX_END_SAMPLES) {
        return Err(MpcError::TooLarge {
            key: "mpc.end_s",
            given: ratio.min(u64::MAX as f64) as u64,
            max: u64::from(MAX_END_SAMPLES),
            what: "samples",
            constant: "MAX_END_SAMPLES",
            hint: "shorten the run, lengthen the period, or run open-ended \
                   (no end, specs without `end`)",
        });
    }
    Ok(Some(ratio.round() as u32))
}

/// The safe input, if set, has one value per spec input, inside its bounds.
pub(super) fn check_safe_input(settings: &MpcSettings, binding: &Binding) -> Result<(), MpcError> {
    if let Some(u) = &settings.safe_input
        && (u.len() != binding.inputs.len()
            || u.iter()
                .zip(&binding.inputs)
                .any(|(v, b)| *v < b.bounds.0 || *v > b.bounds.1))
    {
        return Err(MpcError::Setting {
            key: "mpc.safe_input",
            reason: "needs one value per spec input, inside its bounds",
        });
    }
    Ok(())
}

impl Mpc {
    /// The measurement of sample `k` fits: `k` is the next sample and before the end, the
    /// last sample's input is known, and the state and every forecast have their lengths and
    /// are finite.
    pub(super) fn check_measurement(&self, k: u32, m: &Measurement) -> Result<(), MpcError> {
        let h = &self.history;
        if k != h.next {
            return Err(MpcError::SampleOrder {
                expected: h.next,
                found: k,
            });
        }
        if let Some(end) = self.end
            && k >= end
        {
            return Err(MpcError::PastEnd { sample: k, end });
        }
        if let Some(last) = k.checked_sub(1)
            && h.applied.iter().any(|a| a.len() < k as usize)
        {
            return Err(MpcError::NoAppliedInput { sample: last });
        }
        self.check_state(m)?;
        let p = self.model.linear().signals().disturbances.len();
        if m.forecast.len() != p {
            return Err(MpcError::Length {
                what: "forecast (disturbances)",
                expected: p,
                found: m.forecast.len(),
            });
        }
        for (d, f) in m.forecast.iter().enumerate() {
            if f.len() != self.dense.horizon() {
                return Err(MpcError::Length {
                    what: "forecast of a disturbance (samples)",
                    expected: self.dense.horizon(),
                    found: f.len(),
                });
            }
            if f.iter().any(|v| !v.is_finite()) {
                return Err(MpcError::NonFinite {
                    what: "forecast of disturbance",
                    index: d,
                });
            }
        }
        Ok(())
    }

    /// The run's last measurement, at sample `k` ([`Mpc::finish_run`]), fits: `k` is the next
    /// sample, the last sample's input is known, the state and the forecasts' first values
    /// have their lengths and are finite. The last planned sample, `None` at sample 0.
    pub(super) fn check_final_measurement(
        &self,
        k: u32,
        measurement: &Measurement,
    ) -> Result<Option<u32>, MpcError> {
        let h = &self.history;
        if k != h.next {
            return Err(MpcError::SampleOrder {
                expected: h.next,
                found: k,
            });
        }
        let Some(last) = k.checked_sub(1) else {
            return Ok(None);
        };
        if h.applied.iter().any(|a| a.len() < k as usize) {
            return Err(MpcError::NoAppliedInput { sample: last });
        }
        self.check_state(measurement)?;
        let p = self.model.linear().signals().disturbances.len();
        if measurement.forecast.len() != p {
            return Err(MpcError::Length {
                what: "forecast (disturbances)",
                expected: p,
                found: measurement.forecast.len(),
            });
        }
        for (d, f) in measurement.forecast.iter().enumerate() {
            if !f.first().is_some_and(|v| v.is_finite()) {
                return Err(MpcError::NonFinite {
                    what: "forecast of disturbance",
                    index: d,
                });
            }
        }
        Ok(Some(last))
    }

    /// The measured state has the model's length and is finite.
    fn check_state(&self, m: &Measurement) -> Result<(), MpcError> {
        let n = self.model.measured_dim();
        if m.state.len() != n {
            return Err(MpcError::Length {
                what: "measured state",
                expected: n,
                found: m.state.len(),
            });
        }
        if let Some(i) = m.state.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "state component",
                index: i,
            });
        }
        Ok(())
    }
}
