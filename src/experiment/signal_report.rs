//! A finished open-ended run over named signals ([`Experiment`], its [`MpcOutcome`] and
//! verdicts) → what `stlc mpc --duration` prints ([`SignalReport`]), `summary.json`
//! ([`RunSummary`]), `steps.jsonl` and `signals.svg`/`.png`. The CLI only chooses the files.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

#[cfg(feature = "plots")]
use super::output::OutputDir;
use super::run::Experiment;
use super::signals::Simulated;
use super::simulated::SimulatedPlant;
use super::trace::{ClosedLoopTrace, Distribution, distribution};
use super::{ExperimentError, MpcOutcome, SampleVerdict, Termination};
use crate::hir::Spec;

/// What a finished `--duration` run reports: the lines it prints and its `summary.json`.
#[derive(Clone, Debug)]
pub struct SignalReport {
    /// The printed lines, each ending in a newline.
    pub text: String,
    /// The summary (`passed` is the exit status).
    pub summary: RunSummary,
}

/// The text `stlc mpc --duration` prints about a finished run of `spec` (named `spec_label`
/// in the summary), and its `summary.json`.
pub fn report(
    spec_label: &str,
    spec: &Spec,
    experiment: &Experiment,
    outcome: &MpcOutcome,
    verdicts: &[SampleVerdict],
) -> SignalReport {
    let trace = &outcome.trace;
    let simulated = experiment.simulated();
    let plant = simulated.as_dyn();
    let mut text = String::new();
    let applied = trace.applied_steps();
    let ends = experiment.controller().end_sample().is_some();
    let _ = writeln!(
        text,
        "{}: {applied} samples of {} s on {}",
        if ends {
            "run to the spec's end"
        } else {
            "open-ended run"
        },
        trace.period_s,
        match simulated {
            Simulated::Plant(_) => format!("plant `{}`", plant.name()),
            Simulated::Model(_) => simulated.describe(),
        }
    );
    let complete = outcome.termination == Termination::HorizonReached;
    // A requirement judged at no sample (its window is longer than the run) is not known to
    // hold: the run does not pass.
    let all_ok = verdicts.iter().all(|v| v.satisfied && v.samples > 0) && complete;
    if !complete {
        let _ = writeln!(
            text,
            "  stopped at sample {applied}: {}",
            trace.steps.last().map_or("no plan", |s| s.status.label())
        );
    }
    write_verdicts(&mut text, spec, trace, verdicts, ends);
    let (softened, overrun, plan_time) = write_figures(&mut text, plant, trace);
    let summary = RunSummary {
        spec: spec_label.to_owned(),
        plant: simulated.describe(),
        period_s: trace.period_s,
        samples: applied,
        to_end: ends,
        completed: complete,
        passed: all_ok,
        requirements: verdicts.iter().map(RequirementSummary::of).collect(),
        softened_steps: softened,
        overrun_steps: overrun,
        plan_time_s: plan_time,
    };
    SignalReport { text, summary }
}

/// One line per requirement: its verdict on the plant, or why it was not judged.
fn write_verdicts(
    text: &mut String,
    spec: &Spec,
    trace: &ClosedLoopTrace,
    verdicts: &[SampleVerdict],
    ends: bool,
) {
    for v in verdicts {
        if v.samples == 0 {
            let window = horizon(spec, v.name.as_str());
            let _ = writeln!(
                text,
                "  {:<16} not judged: its window ({window} samples) is longer than the run ({} samples)",
                v.name,
                trace.steps.len().saturating_sub(1)
            );
            continue;
        }
        let judged = if ends {
            "over the whole run, robustness".to_owned()
        } else if v.satisfied {
            format!("at all {} samples judged, min robustness", v.samples)
        } else {
            format!(
                "at {} of {} samples judged, min robustness",
                v.violations, v.samples
            )
        };
        let _ = writeln!(
            text,
            "  {:<16} {} {judged} {:+.4}{}",
            v.name,
            if v.satisfied { "satisfied" } else { "VIOLATED" },
            // `+ 0.0` prints a robustness of -0 (a row met exactly, `3 - q1` at `q1 = 3`)
            // as +0: the sign is not a violation.
            v.robustness + 0.0,
            v.first_violation
                .map(|k| format!(" (first violation at sample {k})"))
                .unwrap_or_default()
        );
    }
}

/// The energy of every power input, the softened and overrun steps and the plan times;
/// returns the last three for `summary.json`.
fn write_figures(
    text: &mut String,
    plant: &dyn SimulatedPlant,
    trace: &ClosedLoopTrace,
) -> (Vec<usize>, Vec<usize>, Option<Distribution>) {
    let plant_inputs = plant.inputs();
    for (j, name) in trace.input_names.iter().enumerate() {
        let unit = plant_inputs.get(j).map_or("", |v| v.unit.as_str());
        // The time integral of an input is an energy only for a power.
        if !crate::units::is_power(unit) {
            continue;
        }
        let _ = writeln!(
            text,
            "  energy {name}: {:.3} {unit}h",
            trace.energy_hours(j)
        );
    }
    let softened = trace.softened_steps();
    let _ = writeln!(
        text,
        "  softened steps: {}",
        if softened.is_empty() {
            "none".to_owned()
        } else {
            // The count and the range: a long run can soften hundreds of steps.
            format!(
                "{} (samples {} to {})",
                softened.len(),
                softened.first().copied().unwrap_or_default(),
                softened.last().copied().unwrap_or_default()
            )
        }
    );
    let overrun = trace.overrun_steps();
    if !overrun.is_empty() {
        let _ = writeln!(
            text,
            "  warning: {} steps took longer than the sampling period (samples {} to {})",
            overrun.len(),
            overrun.first().copied().unwrap_or_default(),
            overrun.last().copied().unwrap_or_default()
        );
    }
    let plan_time = distribution(&trace.plan_times());
    if let Some(d) = plan_time {
        let _ = writeln!(
            text,
            "  plan time per step: median {:.3} ms, p95 {:.3} ms, max {:.3} ms",
            d.median * 1e3,
            d.p95 * 1e3,
            d.max * 1e3
        );
    }
    (softened, overrun, plan_time)
}

/// `signals.svg` and `signals.png` in `dir` (recorded in `output`): the run's outputs, inputs
/// and disturbances, with a horizontal line at each of `marks` on the outputs' panel.
#[cfg(feature = "plots")]
pub fn write_signal_figures(
    dir: &Path,
    output: &mut OutputDir,
    trace: &ClosedLoopTrace,
    plant: &dyn SimulatedPlant,
    marks: &[f64],
) -> Result<(), crate::plot::PlotError> {
    let unit = |v: Vec<crate::model::Quantity>| v.first().map_or(String::new(), |q| q.unit.clone());
    let units = (
        unit(plant.outputs()),
        unit(plant.inputs()),
        unit(plant.disturbances()),
    );
    let marks: Vec<(String, f64)> = marks.iter().map(|m| (format!("{m}"), *m)).collect();
    // Recorded before they are drawn: the figure writer names them after this stem.
    output.file("signals.svg");
    output.file("signals.png");
    super::figures::signal_figure(
        dir,
        "signals",
        trace,
        (&units.0, &units.1, &units.2),
        &marks,
    )
    .map(drop)
}

/// `summary.json` of a `--duration` run: what ran, each requirement's verdict on the plant,
/// the softened steps and the plan times (the figures the run prints).
#[derive(Clone, Debug, serde::Serialize)]
pub struct RunSummary {
    /// The spec, as the run names it (its path).
    pub spec: String,
    /// What was simulated ([`super::signals::Simulated::describe`]).
    pub plant: String,
    /// The sampling period, seconds.
    pub period_s: f64,
    /// Samples with an applied input.
    pub samples: usize,
    /// Whether the run went to the spec's `end` (else open-ended, `--duration`).
    pub to_end: bool,
    /// Whether every step had a plan.
    pub completed: bool,
    /// Whether every requirement was judged and held, and the run completed (exit 0).
    pub passed: bool,
    /// Each requirement's verdict, in the spec's order.
    pub requirements: Vec<RequirementSummary>,
    /// The samples whose step was softened.
    pub softened_steps: Vec<usize>,
    /// Samples whose `plan` took longer than the sampling period.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub overrun_steps: Vec<usize>,
    /// The distribution of the plan times, seconds (none without a step).
    pub plan_time_s: Option<Distribution>,
}

/// One requirement in [`RunSummary`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct RequirementSummary {
    /// The requirement's name.
    pub name: String,
    /// The samples it was judged at.
    pub judged_samples: usize,
    /// `satisfied`, `violated` or `not judged` (its window is longer than the run).
    pub verdict: &'static str,
    /// The smallest robustness over the judged samples (absent when none was judged).
    pub robustness: Option<f64>,
    /// The judged samples it failed at.
    pub violated_samples: usize,
    /// The first judged sample it failed at.
    pub first_violation: Option<usize>,
}

impl RequirementSummary {
    /// The summary of one requirement's verdict.
    fn of(v: &SampleVerdict) -> Self {
        RequirementSummary {
            name: v.name.clone(),
            judged_samples: v.samples,
            verdict: match (v.samples, v.satisfied) {
                (0, _) => "not judged",
                (_, true) => "satisfied",
                (_, false) => "violated",
            },
            robustness: (v.samples > 0).then_some(v.robustness + 0.0),
            violated_samples: v.violations,
            first_violation: v.first_violation,
        }
    }
}

/// The samples requirement `name` of `spec` looks ahead (0 for an unknown name).
fn horizon(spec: &Spec, name: &str) -> u64 {
    spec.requirements
        .iter()
        .find(|r| r.name == name)
        .map_or(0, |r| crate::check::horizon(spec, r.formula).future.samples)
}

/// Writes `summary` to `path` as pretty JSON, with a final newline.
pub fn write_summary_json(path: &Path, summary: &RunSummary) -> Result<(), ExperimentError> {
    let shown = || path.display().to_string();
    let json = serde_json::to_string_pretty(summary).map_err(|source| ExperimentError::Json {
        path: shown(),
        source,
    })?;
    std::fs::write(path, json + "\n").map_err(|source| ExperimentError::Io {
        path: shown(),
        source,
    })
}

/// One line of `steps.jsonl`: a step's problem with what stlc made of it.
#[derive(serde::Serialize)]
struct EmittedStep<'a> {
    /// The sample.
    step: usize,
    /// The step's status (`optimal`, `softened`, ...).
    status: &'static str,
    /// stlc's objective of the applied plan (the problem's objective at stlc's solution).
    objective: Option<f64>,
    /// The solver's seconds for the step (all its solves).
    solve_s: f64,
    /// The step's QP relaxations (branch and bound) or MILP solves.
    solves: usize,
    /// The problem.
    problem: &'a crate::milp::dense_relax::DenseMiqp,
}

/// `steps.jsonl` (`--emit-steps`): one line per step that recorded a problem. Infinite row
/// bounds are written as `null` (JSON has no infinity).
pub fn write_steps(path: &Path, trace: &ClosedLoopTrace) -> Result<(), ExperimentError> {
    let io = |source: std::io::Error| ExperimentError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut out = std::io::BufWriter::new(file);
    for s in &trace.steps {
        let Some(problem) = &s.problem else { continue };
        let line = EmittedStep {
            step: s.step,
            status: s.status.label(),
            objective: s.objective,
            solve_s: s.solve_s,
            solves: s.solves,
            problem,
        };
        serde_json::to_writer(&mut out, &line).map_err(|e| io(e.into()))?;
        writeln!(out).map_err(io)?;
    }
    out.flush().map_err(io)
}
