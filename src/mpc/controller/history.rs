//! The state a run carries from sample to sample: measurements and applied inputs →
//! [`History`] (what the spec's past and the current sample are judged on), and the hosted
//! monitor fed from it ([`Hosted`]). `Mpc::plan` reads the history and hands it back one sample
//! longer, as argmin's `IterState` is carried through its solver.

use nalgebra::DVector;

use crate::hir::SignalId;
use crate::monitor::{self, Online};
use crate::mpc::binding::{Binding, Measure};
use crate::mpc::decision::Measurement;
use crate::mpc::error::MpcError;

use super::Mpc;

/// What happened at the samples before the next one.
#[derive(Clone, Debug, Default)]
pub(super) struct History {
    /// The next sample `plan` expects.
    pub(super) next: u32,
    /// Per spec input: applied values at samples `0..next` (one short while a sample with
    /// no plan waits for [`Mpc::set_applied`]).
    pub(super) applied: Vec<Vec<f64>>,
    /// Per predicted binding: measured values at samples `0..next`.
    pub(super) measured: Vec<Vec<f64>>,
    /// Per spec disturbance: realised (first forecast) values at samples `0..next`.
    pub(super) disturbances: Vec<Vec<f64>>,
    /// The last measured state, for outputs with feedthrough (their value needs the input).
    pub(super) last_state: Option<DVector<f64>>,
    /// The measured states of the last samples, oldest first, as many as a delay-embedded
    /// predictor reads (none for any other model; `past.rs`).
    pub(super) past_states: Vec<Vec<f64>>,
}

impl History {
    /// The history before sample 0 of a run over `binding`'s signals.
    pub(super) fn new(binding: &Binding) -> Self {
        History {
            next: 0,
            applied: vec![Vec::new(); binding.inputs.len()],
            measured: vec![Vec::new(); binding.predicted.len()],
            disturbances: vec![Vec::new(); binding.disturbances.len()],
            last_state: None,
            past_states: Vec::new(),
        }
    }

    /// Each spec input's value applied at sample `k - 1` (None at sample 0, or when it was
    /// not applied): what the first planned move of a rate term or limit is measured from.
    pub(super) fn previous_inputs(&self, k: u32) -> Vec<Option<f64>> {
        let before = k.checked_sub(1).map(|b| b as usize);
        self.applied
            .iter()
            .map(|a| before.and_then(|b| a.get(b).copied()))
            .collect()
    }

    /// How many samples are complete: their applied input is known (and they are before the
    /// next sample).
    fn complete(&self) -> usize {
        let next = self.next as usize;
        self.applied
            .iter()
            .map(Vec::len)
            .min()
            .unwrap_or(next)
            .min(next)
    }

    /// The recorded value of spec signal `id` at sample `k`, whatever its role.
    fn value(&self, binding: &Binding, id: SignalId, k: usize) -> Option<f64> {
        let inputs = binding.inputs.iter().map(|b| b.signal).zip(&self.applied);
        let predicted = binding.predicted.iter().map(|b| b.signal);
        let disturbances = binding.disturbances.iter().map(|d| d.signal);
        inputs
            .chain(predicted.zip(&self.measured))
            .chain(disturbances.zip(&self.disturbances))
            .find(|(s, _)| *s == id)
            .and_then(|(_, values)| values.get(k).copied())
    }

    /// Appends the measured signals of the measurement `m` (lifted state `z0`; those without
    /// feedthrough, the others need the applied input, [`History::record_feedthrough`]) and
    /// the realised disturbances; keeps the last `delay_depth` measured states.
    pub(super) fn record_measurement(
        &mut self,
        binding: &Binding,
        m: &Measurement,
        z0: &DVector<f64>,
        delay_depth: Option<usize>,
    ) {
        for (b, h) in binding.predicted.iter().zip(self.measured.iter_mut()) {
            match &b.measure {
                Measure::Raw(weights) => {
                    h.push(weights.iter().zip(&m.state).map(|(w, v)| w * v).sum())
                }
                Measure::Model { c, g } => h.push(c.dot(z0) + g),
                Measure::Feedthrough => {}
            }
        }
        for (d, h) in binding
            .disturbances
            .iter()
            .zip(self.disturbances.iter_mut())
        {
            h.push(
                m.forecast
                    .get(d.model)
                    .and_then(|f| f.first())
                    .copied()
                    .unwrap_or(f64::NAN),
            );
        }
        self.last_state = Some(z0.clone());
        if let Some(depth) = delay_depth {
            self.past_states.push(m.state.clone());
            let excess = self.past_states.len().saturating_sub(depth);
            self.past_states.drain(..excess);
        }
    }

    /// Appends the measured value of every output with feedthrough at the last sample, now
    /// that its input is known.
    pub(super) fn record_feedthrough(&mut self, binding: &Binding) {
        let Some(z) = self.last_state.clone() else {
            return;
        };
        let last = self.next.saturating_sub(1) as usize;
        let applied: Vec<f64> = self
            .applied
            .iter()
            .map(|a| a.get(last).copied().unwrap_or(f64::NAN))
            .collect();
        for (b, h) in binding.predicted.iter().zip(self.measured.iter_mut()) {
            if matches!(b.measure, Measure::Feedthrough) {
                let v = b.row.c.dot(&z)
                    + b.row
                        .d
                        .iter()
                        .zip(&applied)
                        .map(|(d, u)| d * u)
                        .sum::<f64>()
                    + b.row.g;
                h.truncate(last);
                h.push(v);
            }
        }
    }

    /// Appends the input applied at the last sample (one value per spec input) and the
    /// feedthrough outputs it makes measurable.
    pub(super) fn push_applied(
        &mut self,
        binding: &Binding,
        inputs: impl IntoIterator<Item = f64>,
    ) {
        for (h, v) in self.applied.iter_mut().zip(inputs) {
            h.push(v);
        }
        self.record_feedthrough(binding);
    }

    /// Replaces the input recorded at the last sample by `inputs` (see [`Mpc::set_applied`]).
    pub(super) fn set_applied(
        &mut self,
        binding: &Binding,
        inputs: &[f64],
    ) -> Result<(), MpcError> {
        let Some(last) = self.next.checked_sub(1) else {
            return Err(MpcError::SampleOrder {
                expected: 0,
                found: 0,
            });
        };
        if inputs.len() != binding.inputs.len() {
            return Err(MpcError::Length {
                what: "applied inputs",
                expected: binding.inputs.len(),
                found: inputs.len(),
            });
        }
        if let Some(i) = inputs.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "applied input",
                index: i,
            });
        }
        for (h, &u) in self.applied.iter_mut().zip(inputs) {
            h.truncate(last as usize);
            h.push(u);
        }
        self.record_feedthrough(binding);
        Ok(())
    }
}

/// The hosted monitor of [`crate::MpcSettings::monitor`] and how many samples it was given.
#[derive(Clone, Debug)]
pub(super) struct Hosted {
    online: Online,
    pushed: u32,
}

impl Hosted {
    /// A monitor that has seen nothing.
    pub(super) fn new(online: Online) -> Self {
        Hosted { online, pushed: 0 }
    }

    /// The requirements of its verdicts, by position.
    pub(super) fn requirements(&self) -> &[String] {
        self.online.requirements()
    }

    /// Pushes every sample of `history` that is complete (its applied input known) and not
    /// pushed yet; returns the verdicts decided.
    pub(super) fn push_completed(
        &mut self,
        history: &History,
        binding: &Binding,
    ) -> Result<Vec<monitor::Decided>, MpcError> {
        let mut decided = Vec::new();
        let complete = history.complete();
        while (self.pushed as usize) < complete {
            let k = self.pushed as usize;
            self.online
                .push_by(|id| history.value(binding, id, k), &mut decided)
                .map_err(|source| MpcError::Monitor { source })?;
            self.pushed += 1;
        }
        Ok(decided)
    }

    /// Ends the trace: every verdict not decided yet (none before any sample). The next
    /// sample starts a new trace.
    pub(super) fn finish(&mut self) -> Result<Vec<monitor::Decided>, MpcError> {
        if self.pushed == 0 {
            return Ok(Vec::new());
        }
        let decided = self
            .online
            .finish()
            .map_err(|source| MpcError::Monitor { source })?;
        self.pushed = 0;
        Ok(decided)
    }

    /// Forgets the trace.
    pub(super) fn restart(&mut self) {
        // Closing the trace restarts the monitor; its pending verdicts belong to the run
        // being forgotten.
        if self.pushed > 0 {
            let _ = self.online.finish();
        }
        self.pushed = 0;
    }
}

impl Mpc {
    /// Pushes the complete samples to the hosted monitor, if there is one.
    pub(super) fn push_completed(&mut self) -> Result<Vec<monitor::Decided>, MpcError> {
        match &mut self.online {
            Some(hosted) => hosted.push_completed(&self.history, &self.binding),
            None => Ok(Vec::new()),
        }
    }

    /// Records the measurement `m` (lifted `z0`) of the next sample in the history.
    pub(super) fn record_measurement(&mut self, m: &Measurement, z0: &DVector<f64>) {
        let depth = self.delay_depth();
        self.history.record_measurement(&self.binding, m, z0, depth);
    }

    /// How many samples back a delay-embedded predictor reads; `None` for any other model.
    fn delay_depth(&self) -> Option<usize> {
        self.model
            .lifting()
            .and_then(|l| l.dictionary.delays.as_ref())
            .map(|d| d.depth)
    }

    /// Each spec input's value applied at sample `k - 1` ([`History::previous_inputs`]).
    pub(crate) fn previous_inputs(&self, k: u32) -> Vec<Option<f64>> {
        self.history.previous_inputs(k)
    }

    /// Ends the hosted monitor's trace (see [`crate::MpcSettings::monitor`]): pushes the last
    /// complete sample and returns every verdict not decided yet, with the offline monitor's
    /// end-of-trace semantics ([`monitor::Decided::truncated`] on those whose windows the end
    /// cut, which did not see every sample they read). The next sample starts a new trace. Empty without the setting
    /// or before any sample.
    pub fn finish_monitor(&mut self) -> Result<Vec<monitor::Decided>, MpcError> {
        let mut decided = self.push_completed()?;
        if let Some(hosted) = &mut self.online {
            decided.extend(hosted.finish()?);
        }
        Ok(decided)
    }

    /// Takes the run's last measurement, at sample `k`, and ends the run. `k` is the sample
    /// after the last planned one: `end / h` for a run with an end, which [`Mpc::plan`]
    /// refuses as past the end, so that without this call the hosted monitor never sees the
    /// last sample the spec judges. The sample's input is what the last plan planned for it
    /// with an end (the closed loop records the same), the last applied input held without
    /// one. The hosted monitor then closes its trace as [`Mpc::finish_monitor`] does, and the
    /// returned verdicts are every one not decided yet; the controller starts a new run, as
    /// after [`Mpc::reset`]. Only the first value of each forecast row is read (the realised
    /// disturbance). At sample 0 nothing was planned: the run is reset and no verdict returned.
    ///
    /// Errors: `k` is not the next sample, the last sample had no plan and no
    /// [`Mpc::set_applied`], or the state or the forecast's first values are of the wrong
    /// length or not finite.
    pub fn finish_run(
        &mut self,
        k: u32,
        measurement: &Measurement,
    ) -> Result<Vec<monitor::Decided>, MpcError> {
        let Some(last) = self.check_final_measurement(k, measurement)? else {
            self.reset();
            return Ok(Vec::new());
        };
        let z0 = self.lift(&measurement.state)?;
        // planned_inputs has one row per input, one column per sample from the planned one.
        let planned: Option<Vec<f64>> = match &self.last_plan {
            Some((sample, rows)) if *sample == last && self.end.is_some() => {
                rows.iter().map(|row| row.get(1).copied()).collect()
            }
            _ => None,
        };
        let held: Vec<f64> = self
            .history
            .applied
            .iter()
            .map(|a| a.last().copied().unwrap_or(f64::NAN))
            .collect();
        let input = planned.unwrap_or(held);
        self.record_measurement(measurement, &z0);
        self.history.next = k + 1;
        self.history.push_applied(&self.binding, input);
        let decided = self.finish_monitor();
        self.reset();
        decided
    }

    /// Says what was applied at the last planned sample, when it was not the decision's
    /// input (a sample without a plan, a fallback, saturation): the history the spec judges
    /// is what the plant got.
    pub fn set_applied(&mut self, inputs: &[f64]) -> Result<(), MpcError> {
        self.history.set_applied(&self.binding, inputs)
    }
}
