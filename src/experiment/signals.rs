//! The closed loop over named signals, for any plant and model: a controller ([`Mpc`]), a
//! simulated [`Plant`] with several inputs, outputs and disturbances, and a
//! [`DisturbanceSeries`] → [`run_signals`] → [`SignalTrace`] (every signal by name at every
//! sample) → [`verify_signals`] (the monitor on the plant trace) and [`signal_figure`].
//!
//! The loop is the user's loop with a simulator in it, as `examples/embed.rs` writes it:
//! measure the plant state, forecast the disturbances from the series, [`Mpc::plan`], apply
//! the first input by zero-order hold, step the plant. A step without a plan ends the run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::check::horizon;
use crate::hir::{Role, SignalId, Spec};
use crate::monitor::{self, MonitorOptions, Trace};
use crate::mpc::{Measurement, Mpc, StepStatus};
use crate::plant::{DisturbanceSeries, Plant};

use super::error::ExperimentError;
use super::plot::{self, Panel, PlotError};

/// A closed-loop run over named signals. Sample `k` is time `k * period_s`; states, outputs
/// and disturbances have `K + 1` samples, inputs (held over each period) `K`.
#[derive(Clone, Debug, PartialEq)]
pub struct SignalTrace {
    /// The sampling period (s).
    pub period_s: f64,
    /// The plant's input names, in the order of every row of `inputs`.
    pub input_names: Vec<String>,
    /// The plant's output names.
    pub output_names: Vec<String>,
    /// The plant's state names.
    pub state_names: Vec<String>,
    /// The plant's disturbance names.
    pub disturbance_names: Vec<String>,
    /// The applied inputs, one row per period.
    pub inputs: Vec<Vec<f64>>,
    /// The plant's outputs at every sample (with the input of that sample for feedthrough;
    /// the last sample uses the last applied input).
    pub outputs: Vec<Vec<f64>>,
    /// The plant's states at every sample.
    pub states: Vec<Vec<f64>>,
    /// The disturbances the plant saw at every sample (held over the period).
    pub disturbances: Vec<Vec<f64>>,
    /// The minimum and maximum of every output between samples `k` and `k + 1`.
    pub outputs_between: Vec<(Vec<f64>, Vec<f64>)>,
    /// How each step's problem ended.
    pub status: Vec<StepStatus>,
    /// Wall time of each `plan` call (s).
    pub plan_s: Vec<f64>,
}

impl SignalTrace {
    /// The sample times (s).
    pub fn times(&self) -> Vec<f64> {
        (0..self.states.len())
            .map(|k| k as f64 * self.period_s)
            .collect()
    }

    /// The energy of input `j` over the run: `sum u_k * period` (input unit times hours).
    pub fn energy_hours(&self, j: usize) -> f64 {
        self.inputs
            .iter()
            .filter_map(|u| u.get(j))
            .map(|u| u * self.period_s / 3600.0)
            .sum()
    }

    /// The steps that were softened.
    pub fn softened_steps(&self) -> Vec<usize> {
        self.status
            .iter()
            .enumerate()
            .filter(|(_, s)| matches!(s, StepStatus::Softened { .. }))
            .map(|(k, _)| k)
            .collect()
    }
}

/// Where `names` sit in `available` (by name), or the signal that is missing.
fn positions(
    role: &'static str,
    names: &[String],
    available: &[&str],
) -> Result<Vec<usize>, ExperimentError> {
    names
        .iter()
        .map(|n| {
            available
                .iter()
                .position(|a| a == n)
                .ok_or_else(|| ExperimentError::SignalMismatch {
                    role,
                    name: n.clone(),
                    plant: available
                        .iter()
                        .map(|a| format!("`{a}`"))
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        })
        .collect()
}

/// Runs `samples` periods of the closed loop from `x0` (or fewer, if a step has no plan):
/// `mpc` plans every sample with the forecast taken from `series` over its horizon, `plant`
/// is stepped with the plan's first input and the series' disturbances at the sample.
///
/// `mpc` must be fresh or continue where it stopped (its next sample is the first `k`).
/// Inputs and disturbances are matched by name between controller, plant and series.
pub fn run_signals(
    mpc: &mut Mpc,
    plant: &Plant,
    x0: &[f64],
    series: &DisturbanceSeries,
    samples: u32,
) -> Result<SignalTrace, ExperimentError> {
    super::closed_loop::check_states_match(mpc.model(), plant)?;
    if x0.len() != plant.dim() {
        return Err(ExperimentError::InitialStateLength {
            expected: plant.dim(),
            found: x0.len(),
        });
    }
    let names = |v: &[crate::plant::Variable]| v.iter().map(|q| q.name.clone()).collect();
    let input_names: Vec<String> = names(plant.inputs());
    let disturbance_names: Vec<String> = names(plant.disturbances());
    let plant_inputs: Vec<&str> = input_names.iter().map(String::as_str).collect();
    // Controller input j goes to plant input plan_to_plant[j].
    let plan_to_plant = positions("input", &mpc.input_names(), &plant_inputs)?;
    let series_names: Vec<&str> = series.names().iter().map(String::as_str).collect();
    let plant_from_series = positions("disturbance", &disturbance_names, &series_names)?;
    let mpc_from_series = positions("disturbance", &mpc.disturbance_names(), &series_names)?;

    let h = mpc.spec().period_s;
    let horizon = mpc.settings().horizon;
    let first = mpc.next_sample();
    let mut trace = SignalTrace {
        period_s: h,
        input_names,
        output_names: plant
            .outputs()
            .iter()
            .map(|o| o.variable.name.clone())
            .collect(),
        state_names: plant.states().iter().map(|s| s.name.clone()).collect(),
        disturbance_names,
        inputs: Vec::new(),
        outputs: Vec::new(),
        states: Vec::new(),
        disturbances: Vec::new(),
        outputs_between: Vec::new(),
        status: Vec::new(),
        plan_s: Vec::new(),
    };
    let pick = |row: &[f64], cols: &[usize]| -> Vec<f64> {
        cols.iter()
            .map(|&c| row.get(c).copied().unwrap_or(f64::NAN))
            .collect()
    };
    let mut x = x0.to_vec();
    for i in 0..samples {
        let k = first + i;
        let window = series.samples(k as usize, horizon, h)?;
        let forecast = (0..mpc_from_series.len())
            .map(|d| {
                window
                    .iter()
                    .map(|row| {
                        pick(row, &mpc_from_series)
                            .get(d)
                            .copied()
                            .unwrap_or(f64::NAN)
                    })
                    .collect()
            })
            .collect();
        let started = Instant::now();
        let decision = mpc.plan(
            k,
            &Measurement {
                state: x.clone(),
                forecast,
            },
        )?;
        let plan_s = started.elapsed().as_secs_f64();
        let Some(planned) = decision.inputs() else {
            trace.status.push(decision.status);
            trace.plan_s.push(plan_s);
            break;
        };
        let mut u = vec![0.0; plan_to_plant.len()];
        for (j, &p) in plan_to_plant.iter().enumerate() {
            if let (Some(slot), Some(v)) = (u.get_mut(p), planned.get(j)) {
                *slot = *v;
            }
        }
        let w = pick(&series.at(f64::from(k) * h)?, &plant_from_series);
        let moved = plant
            .step_signals(&x, &u, &w, h)
            .map_err(|source| ExperimentError::Plant {
                step: k as usize,
                source: Box::new(source),
            })?;
        trace.outputs.push(plant.outputs_of(&x, &u));
        trace.states.push(std::mem::replace(&mut x, moved.x));
        trace.disturbances.push(w);
        trace.inputs.push(u);
        trace
            .outputs_between
            .push((moved.outputs_min, moved.outputs_max));
        trace.status.push(decision.status);
        trace.plan_s.push(plan_s);
    }
    let last_u = trace
        .inputs
        .last()
        .cloned()
        .unwrap_or_else(|| vec![0.0; plan_to_plant.len()]);
    let k_end = first + u32::try_from(trace.inputs.len()).unwrap_or(u32::MAX);
    trace.outputs.push(plant.outputs_of(&x, &last_u));
    trace.states.push(x);
    trace
        .disturbances
        .push(pick(&series.at(f64::from(k_end) * h)?, &plant_from_series));
    Ok(trace)
}

/// The verdict of one requirement on a plant trace of an open-ended run.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleVerdict {
    /// The requirement's name.
    pub name: String,
    /// Samples at which it was judged: those whose future window fits in the trace.
    pub samples: usize,
    /// Whether it held at every one of them.
    pub satisfied: bool,
    /// The smallest robustness over them.
    pub robustness: f64,
    /// The first sample where it failed, if any.
    pub first_violation: Option<usize>,
}

/// The monitor on the plant trace, read as the controller enforces the spec. Open-ended
/// (`at_every_sample`): every requirement at every sample `k` whose future window
/// `k + horizon` lies within the trace (past windows are truncated at sample 0, as the
/// language defines); with an end time, at sample 0 only.
///
/// Inputs are the applied inputs (the last sample repeats the last one), outputs and states
/// the plant's, disturbances what the plant saw.
pub fn verify_signals(
    spec: &Spec,
    trace: &SignalTrace,
    at_every_sample: bool,
) -> Result<Vec<SampleVerdict>, ExperimentError> {
    let len = trace.states.len();
    let column = |rows: &[Vec<f64>], j: usize| -> Vec<f64> {
        (0..len)
            .map(|k| {
                rows.get(k)
                    .or_else(|| rows.last())
                    .and_then(|r| r.get(j))
                    .copied()
                    .unwrap_or(f64::NAN)
            })
            .collect()
    };
    let mut columns: Vec<(SignalId, Vec<f64>)> = Vec::new();
    for (i, s) in spec.signals.iter().enumerate() {
        let id = SignalId(u32::try_from(i).unwrap_or(u32::MAX));
        let find = |names: &[String]| names.iter().position(|n| *n == s.name);
        let values = match s.role {
            Role::Input => find(&trace.input_names).map(|j| column(&trace.inputs, j)),
            Role::Output | Role::State => find(&trace.output_names)
                .map(|j| column(&trace.outputs, j))
                .or_else(|| find(&trace.state_names).map(|j| column(&trace.states, j))),
            Role::Disturbance => {
                find(&trace.disturbance_names).map(|j| column(&trace.disturbances, j))
            }
        };
        if let Some(values) = values {
            columns.push((id, values));
        }
    }
    let monitor_trace =
        Trace::with_len(len, columns).map_err(|source| ExperimentError::Verify { source })?;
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
                robustness: rob.copied().fold(f64::INFINITY, f64::min),
                first_violation: v.satisfied.iter().take(judged).position(|s| !*s),
            }
        })
        .collect())
}

/// The figure of a run: outputs (with `levels`, e.g. comfort limits), inputs (held) and
/// disturbances, stacked, written to `<dir>/<stem>.svg` and `.png`.
pub fn signal_figure(
    dir: &Path,
    stem: &str,
    trace: &SignalTrace,
    units: (&str, &str, &str),
    levels: &[(String, f64)],
) -> Result<Vec<PathBuf>, PlotError> {
    let t = trace.times();
    let lines = |names: &[String], rows: &[Vec<f64>]| -> Vec<(String, Vec<(f64, f64)>)> {
        names
            .iter()
            .enumerate()
            .map(|(j, n)| {
                let pts = t
                    .iter()
                    .zip(rows)
                    .filter_map(|(t, r)| r.get(j).map(|v| (*t, *v)))
                    .collect();
                (n.clone(), pts)
            })
            .collect()
    };
    let held: Vec<(String, Vec<(f64, f64)>)> = trace
        .input_names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let v: Vec<f64> = trace
                .inputs
                .iter()
                .map(|u| u.get(j).copied().unwrap_or(f64::NAN))
                .collect();
            (n.clone(), plot::held(&t, &v, trace.period_s))
        })
        .collect();
    let panels = [
        Panel {
            caption: "outputs".to_owned(),
            y_desc: format!("[{}]", units.0),
            series: lines(&trace.output_names, &trace.outputs),
            levels: levels.to_vec(),
        },
        Panel {
            caption: "inputs (held over each period)".to_owned(),
            y_desc: format!("[{}]", units.1),
            series: held,
            levels: Vec::new(),
        },
        Panel {
            caption: "disturbances".to_owned(),
            y_desc: format!("[{}]", units.2),
            series: lines(&trace.disturbance_names, &trace.disturbances),
            levels: Vec::new(),
        },
    ];
    plot::write_panels(&dir.join(stem), &panels)
}
