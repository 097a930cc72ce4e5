//! `OnlineMonitor`: samples pushed one at a time from Python (`update(t, {name: value})`,
//! RTAMT's online interface) → the library's streaming [`Online`] monitor → the verdicts
//! decided so far, each the offline monitor's value at its sample.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use stlc::hir;
use stlc::monitor::{MonitorOptions, Online, TIME_TOLERANCE};

use crate::args::{error, finite};
use crate::mpc::{Decided, decided};
use crate::trace::{missing, non_finite};
use crate::{MonitorError, to_py};

/// A streaming monitor of every requirement of a spec (`Spec.online()`). `update(t,
/// values)` takes one sample at time `t` (seconds, on the spec's period grid from the first
/// sample's time) with a value per signal the requirements read, and returns the verdicts
/// that sample decided: a requirement's value at sample `i` is decided once the samples its
/// windows read have arrived (at once for past-only formulas). `finish()` ends the trace and
/// decides the rest with the offline monitor's semantics at the end of a trace; together the
/// verdicts equal `Spec.monitor` of the whole trace at every sample.
#[pyclass(module = "stlc")]
pub(crate) struct OnlineMonitor {
    online: Online,
    period: f64,
    /// The first sample's time and the last one's, in the current trace.
    times: Option<(f64, f64)>,
    row: Vec<f64>,
}

impl OnlineMonitor {
    pub(crate) fn new(py: Python<'_>, spec: &hir::Spec) -> PyResult<Self> {
        let online = Online::all(spec, &MonitorOptions::default())
            .map_err(|e| to_py::<MonitorError, _>(py, e, None))?;
        Ok(OnlineMonitor {
            row: vec![0.0; online.signals().len()],
            online,
            period: spec.period_s,
            times: None,
        })
    }

    /// The time of the next sample must be on the grid (`t0 + k * period`).
    fn check_time(&self, py: Python<'_>, t: f64) -> PyResult<()> {
        let Some((t0, last)) = self.times else {
            return Ok(());
        };
        if t <= last {
            return Err(error::<MonitorError>(
                py,
                "stlc::monitor::unsorted_time",
                format!("time {t} s does not come after the last sample's {last} s"),
                "update once per sample, in time order",
            ));
        }
        let k = self.online.samples() as f64;
        let expected = t0 + k * self.period;
        let tol = TIME_TOLERANCE * self.period;
        if (t - expected).abs() > tol {
            return Err(error::<MonitorError>(
                py,
                "stlc::monitor::non_uniform_time",
                format!(
                    "time {t} s is off the sampling grid: sample {k} is at {expected} s \
                     (period {} s from {t0} s)",
                    self.period
                ),
                format!(
                    "update every {} s (within {tol} s), without skipping a sample",
                    self.period
                ),
            ));
        }
        Ok(())
    }
}

#[pymethods]
impl OnlineMonitor {
    /// Takes the sample at time `t` (seconds): `values` maps each signal the requirements
    /// read to its value (other keys are ignored). Returns the `Decided` verdicts this
    /// sample decided, by requirement and then by sample. Nothing changes when it raises.
    fn update(
        &mut self,
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        values: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<Decided>> {
        let t = finite::<MonitorError>("t", t, "stlc::monitor::non_uniform_time")?;
        self.check_time(py, t)?;
        let keys: Vec<String> = match values.downcast::<PyDict>() {
            Ok(d) => d.keys().iter().map(|k| k.to_string()).collect(),
            Err(_) if values.hasattr("keys")? => values
                .call_method0("keys")?
                .try_iter()?
                .map(|k| k.map(|k| k.to_string()))
                .collect::<PyResult<_>>()?,
            Err(_) => {
                return Err(error::<MonitorError>(
                    py,
                    "stlc::monitor::trace_type",
                    "`values` is not a mapping of signal names to values".to_owned(),
                    format!(
                        "give a dict, e.g. `{{\"{}\": 1.0}}`",
                        self.online
                            .signal_names()
                            .first()
                            .map_or("y", String::as_str)
                    ),
                ));
            }
        };
        let sample = usize::try_from(self.online.samples()).unwrap_or(usize::MAX);
        for (slot, name) in self.row.iter_mut().zip(self.online.signal_names()) {
            if !keys.iter().any(|k| k == name) {
                return Err(missing(py, name, "the spec", &keys));
            }
            let value = finite::<MonitorError>(
                name,
                &values.get_item(name)?,
                "stlc::monitor::non_finite_sample",
            )
            .map_err(|_| {
                let v = values
                    .get_item(name)
                    .and_then(|v| v.extract::<f64>())
                    .unwrap_or(f64::NAN);
                non_finite(py, name, sample, v, Some(t))
            })?;
            *slot = value;
        }
        let pushed = self
            .online
            .push(&self.row)
            .map_err(|e| to_py::<MonitorError, _>(py, e, None))?;
        let t0 = self.times.map_or(t, |(t0, _)| t0);
        self.times = Some((t0, t));
        Ok(decided(&pushed, self.online.requirements()))
    }

    /// Ends the trace: the verdicts not decided yet (windows cut at the last sample, as the
    /// offline monitor does). The monitor then starts a new trace. Raises
    /// `stlc::monitor::empty_trace` before any sample.
    fn finish(&mut self, py: Python<'_>) -> PyResult<Vec<Decided>> {
        let rest = self
            .online
            .finish()
            .map_err(|e| to_py::<MonitorError, _>(py, e, None))?;
        self.times = None;
        Ok(decided(&rest, self.online.requirements()))
    }

    /// The requirements, in source order (`Decided.index` is a position in this list).
    #[getter]
    fn requirements(&self) -> Vec<String> {
        self.online.requirements().to_vec()
    }

    /// The signals each `update` must give.
    #[getter]
    fn signals(&self) -> Vec<String> {
        self.online.signal_names().to_vec()
    }

    /// Samples taken since the start of the current trace.
    #[getter]
    fn samples(&self) -> u64 {
        self.online.samples()
    }

    /// How many samples after sample `i` the value of requirement `requirement` (a name) at
    /// `i` is decided: 0 for past-only formulas, None when it waits for `finish` (a future
    /// operator bounded by `end`).
    fn delay(&self, py: Python<'_>, requirement: &str) -> PyResult<Option<u64>> {
        let names = self.online.requirements();
        match names.iter().position(|n| n == requirement) {
            Some(i) => Ok(self.online.delay(i)),
            None => Err(error::<MonitorError>(
                py,
                "stlc::monitor::unknown_requirement",
                format!("the spec has no requirement `{requirement}`"),
                format!("its requirements are {}", names.join(", ")),
            )),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "OnlineMonitor(requirements={:?}, signals={:?}, samples={})",
            self.online.requirements(),
            self.online.signal_names(),
            self.online.samples()
        )
    }
}
