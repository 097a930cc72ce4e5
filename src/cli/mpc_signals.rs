//! `stlc mpc --duration TIME`: flags → [`SignalOptions`] → the library's [`SignalExperiment`]
//! (an open-ended run over named signals, any number of inputs, outputs and disturbances, on
//! the same closed loop as `stlc mpc`'s) → `signals.csv`, figure, and the monitor's verdict at
//! every sample.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::mpc::{Args, Progress, check_options, default_out, experiment_error};
use super::simulate::parse_seconds;
use super::spec_file::{eprint_controller_warnings, load_spec};
use super::{CliError, Exit};
use crate::experiment::figures::signal_figure;
use crate::experiment::report::write_signals_csv;
use crate::experiment::signals::Simulated;
use crate::experiment::trace::distribution;
use crate::experiment::{
    ExperimentError, MpcOutcome, SampleVerdict, SignalExperiment, SignalOptions, Termination,
    config::ExperimentConfig, verify,
};
use crate::mpc::settings::{InputCost, OutputCost, RateLimit};

/// The options of an open-ended run over named signals (`stlc mpc --duration`).
#[derive(Debug, Default, clap::Args)]
pub struct SignalArgs {
    /// Run open-ended (no `end`) for this long (`24 h`, `86400`), with the forecast from
    /// `--forecast`; the spec must not mention `end`.
    #[arg(long, value_parser = parse_seconds, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// The controller's linear model (schema `stlc.model`, docs/model.md); without it the
    /// configured predictor (`--predictor`, or the in-process Koopman fit).
    #[arg(long, requires = "duration")]
    pub model: Option<PathBuf>,
    /// Disturbance series (CSV: time in seconds, then one column per disturbance by name),
    /// for the plant and the controller's forecast.
    #[arg(long, requires = "duration")]
    pub forecast: Option<PathBuf>,
    /// Prediction horizon in samples (default: the config's).
    #[arg(long, requires = "duration")]
    pub horizon: Option<usize>,
    /// A tracking term `NAME=REFERENCE[:WEIGHT]` (weight 1 by default); replaces the
    /// config's output cost. Repeatable.
    #[arg(long = "track", value_name = "NAME=REF[:W]", requires = "duration")]
    pub track: Vec<String>,
    /// An effort term `NAME=WEIGHT`; replaces the config's input cost. Repeatable.
    #[arg(long = "effort", value_name = "NAME=W", requires = "duration")]
    pub effort: Vec<String>,
    /// Time-varying references (do-mpc's `tvp` for setpoints): a CSV with the time in
    /// seconds, then one column per tracked output (a `--track` term) by name; the tracking
    /// term of sample `k` compares with the file's value at `k * period` (interpolated
    /// linearly between rows, the last row held after the end).
    #[arg(long, value_name = "FILE", requires = "duration")]
    pub references: Option<PathBuf>,
    /// A rate penalty `NAME=WEIGHT` on the input's moves (do-mpc's `rterm`:
    /// `weight * (u(k) - u(k-1))^2`); replaces the config's `rates`. Repeatable.
    #[arg(long = "rate", value_name = "NAME=W", requires = "duration")]
    pub rate: Vec<String>,
    /// A rate limit `NAME=MAX`: the input moves at most MAX (its unit) per sample; replaces
    /// the config's `max_moves`. Repeatable.
    #[arg(long = "max-move", value_name = "NAME=MAX", requires = "duration")]
    pub max_move: Vec<String>,
    /// A horizontal line `VALUE` on the outputs' panel (limits, thresholds). Repeatable.
    #[arg(
        long = "mark",
        value_name = "VALUE",
        allow_negative_numbers = true,
        requires = "duration"
    )]
    pub marks: Vec<f64>,
}

fn parse_number(text: &str, what: &str) -> Result<f64, CliError> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| {
            CliError::usage(miette::miette!(
                code = "stlc::cli::bad_term",
                help = "`--track NAME=REF[:W]` (e.g. `--track h2=16:1`), `--effort NAME=W`, `--rate NAME=W`, `--max-move NAME=MAX`",
                "`{text}` is not a finite number for {what}"
            ))
        })
}

fn split_pair<'a>(text: &'a str, flag: &str) -> Result<(&'a str, &'a str), CliError> {
    text.split_once('=').ok_or_else(|| {
        CliError::usage(miette::miette!(
            code = "stlc::cli::bad_term",
            help = format!("write `{flag} NAME=VALUE`"),
            "`{text}` is not of the form NAME=VALUE"
        ))
    })
}

/// A `--track NAME=REFERENCE[:WEIGHT]` (weight 1 by default), as `stlc mpc` and `stlc solve`
/// take it.
pub(crate) fn parse_track(text: &str) -> Result<OutputCost, CliError> {
    let (name, value) = split_pair(text, "--track")?;
    let (reference, weight) = match value.split_once(':') {
        Some((r, w)) => (
            parse_number(r, "a reference")?,
            parse_number(w, "a weight")?,
        ),
        None => (parse_number(value, "a reference")?, 1.0),
    };
    Ok(OutputCost {
        signal: name.to_owned(),
        weight,
        reference,
    })
}

/// An `--effort NAME=WEIGHT`, as `stlc mpc` and `stlc solve` take it.
pub(crate) fn parse_effort(text: &str) -> Result<InputCost, CliError> {
    let (input, weight) = parse_pair(text, "--effort")?;
    Ok(InputCost { input, weight })
}

/// A `NAME=NUMBER` of `flag` (`--effort`, `--rate`, `--max-move`).
fn parse_pair(text: &str, flag: &str) -> Result<(String, f64), CliError> {
    let (name, value) = split_pair(text, flag)?;
    Ok((name.to_owned(), parse_number(value, "a weight or a bound")?))
}

/// Runs an open-ended `stlc mpc --duration` run.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let s = &args.signals;
    let Some(duration_s) = s.duration else {
        return Err(CliError::usage(miette::miette!("`--duration` is required")));
    };
    let config: ExperimentConfig = args.config()?;
    let loaded = load_spec(
        &args.spec,
        &check_options(&args.run.params, &args.run.allow)?,
    )?;
    let spec = &loaded.spec;
    // A partial last period would silently shorten the run: refused, as `simulate` does.
    let samples = super::simulate::steps_of(duration_s, spec.period_s).map_err(CliError::usage)?;
    // INVARIANT: `steps_of` caps the count at a million periods.
    let samples = u32::try_from(samples).unwrap_or(u32::MAX);
    let opts = options(args, duration_s, samples)?;
    // The controller's errors point into the spec.
    let error = |e: ExperimentError| {
        let source = matches!(e, ExperimentError::Mpc(_)).then_some(&loaded.source);
        experiment_error(e, source)
    };
    let mut experiment = SignalExperiment::new(spec, &config, &opts).map_err(error)?;
    eprint_controller_warnings(experiment.controller(), &loaded.source);
    let label = args.spec.display().to_string();
    let outcome = experiment
        .run_observed(&mut Progress::new(
            samples,
            &label,
            config.solver.time_limit_s,
        ))
        .map_err(|e| experiment_error(e, Some(&loaded.source)))?;
    let trace = &outcome.trace;
    let ends = experiment.controller().end_sample().is_some();
    let verdicts = verify(spec, trace, !ends).map_err(|e| experiment_error(e, None))?;

    let dir = args.out.clone().unwrap_or_else(|| default_out(&args.spec));
    let mut output = crate::experiment::output::OutputDir::create(&dir)
        .map_err(|e| experiment_error(e, None))?;
    write_signals_csv(&output.file("signals.csv"), trace).map_err(|e| experiment_error(e, None))?;
    if args.emit_steps {
        write_steps(&output.file("steps.jsonl"), trace).map_err(|e| experiment_error(e, None))?;
    }
    let (mut text, summary) = report(args, spec, &experiment, &outcome, &verdicts);
    let all_ok = summary.passed;
    let plant = experiment.simulated().as_dyn();
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| CliError::usage(miette::miette!("cannot write the summary: {e}")))?;
    let summary_path = output.file("summary.json");
    std::fs::write(&summary_path, json + "\n").map_err(|e| io_error(&summary_path, e))?;
    if !args.no_plots {
        draw(&dir, &mut output, trace, plant, &s.marks)?;
    }
    super::mpc::finish_output(output, &dir, &mut text)?;
    let _ = writeln!(
        text,
        "wrote {} (signals.csv, summary.json{})",
        dir.display(),
        if args.no_plots {
            ""
        } else {
            ", signals.svg, signals.png"
        }
    );
    out.write_all(text.as_bytes())
        .map_err(|e| io_error(Path::new("<stdout>"), e))?;
    Ok(if all_ok { Exit::Success } else { Exit::Failure })
}

/// The run's options from its flags; the samples are counted by the caller.
fn options(args: &Args, duration_s: f64, samples: u32) -> Result<SignalOptions, CliError> {
    let s = &args.signals;
    Ok(SignalOptions {
        duration_s,
        samples,
        model: s.model.clone(),
        forecast: s.forecast.clone(),
        horizon: s.horizon,
        track: s
            .track
            .iter()
            .map(|t| parse_track(t))
            .collect::<Result<_, _>>()?,
        effort: s
            .effort
            .iter()
            .map(|t| parse_effort(t))
            .collect::<Result<_, _>>()?,
        references: s.references.clone(),
        rates: s
            .rate
            .iter()
            .map(|t| parse_pair(t, "--rate").map(|(input, weight)| InputCost { input, weight }))
            .collect::<Result<_, _>>()?,
        max_moves: s
            .max_move
            .iter()
            .map(|t| parse_pair(t, "--max-move").map(|(input, max)| RateLimit { input, max }))
            .collect::<Result<_, _>>()?,
        record_problems: args.emit_steps,
    })
}

/// The text `stlc mpc --duration` prints about a finished run, and its `summary.json`.
fn report(
    args: &Args,
    spec: &crate::hir::Spec,
    experiment: &SignalExperiment,
    outcome: &MpcOutcome,
    verdicts: &[SampleVerdict],
) -> (String, RunSummary) {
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
        spec: args.spec.display().to_string(),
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
    (text, summary)
}

/// One line per requirement: its verdict on the plant, or why it was not judged.
fn write_verdicts(
    text: &mut String,
    spec: &crate::hir::Spec,
    trace: &crate::experiment::ClosedLoopTrace,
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
    plant: &dyn crate::experiment::SimulatedPlant,
    trace: &crate::experiment::ClosedLoopTrace,
) -> (
    Vec<usize>,
    Vec<usize>,
    Option<crate::experiment::trace::Distribution>,
) {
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

/// `signals.svg` and `signals.png`: the run's outputs, inputs and disturbances, with the
/// `--mark` lines on the outputs' panel.
fn draw(
    dir: &Path,
    output: &mut crate::experiment::output::OutputDir,
    trace: &crate::experiment::ClosedLoopTrace,
    plant: &dyn crate::experiment::SimulatedPlant,
    marks: &[f64],
) -> Result<(), CliError> {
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
    signal_figure(
        dir,
        "signals",
        trace,
        (&units.0, &units.1, &units.2),
        &marks,
    )
    .map(drop)
    .map_err(CliError::usage)
}

/// `summary.json` of a `--duration` run: what ran, each requirement's verdict on the plant,
/// the softened steps and the plan times (the figures the run prints).
#[derive(serde::Serialize)]
struct RunSummary {
    spec: String,
    plant: String,
    period_s: f64,
    /// Samples with an applied input.
    samples: usize,
    /// Whether the run went to the spec's `end` (else open-ended, `--duration`).
    to_end: bool,
    /// Whether every step had a plan.
    completed: bool,
    /// Whether every requirement was judged and held, and the run completed (exit 0).
    passed: bool,
    requirements: Vec<RequirementSummary>,
    softened_steps: Vec<usize>,
    /// Samples whose `plan` took longer than the sampling period.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    overrun_steps: Vec<usize>,
    plan_time_s: Option<crate::experiment::trace::Distribution>,
}

/// One requirement in [`RunSummary`].
#[derive(serde::Serialize)]
struct RequirementSummary {
    name: String,
    judged_samples: usize,
    /// `satisfied`, `violated` or `not judged` (its window is longer than the run).
    verdict: &'static str,
    /// The smallest robustness over the judged samples (absent when none was judged).
    robustness: Option<f64>,
    /// The judged samples it failed at.
    violated_samples: usize,
    first_violation: Option<usize>,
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
fn horizon(spec: &crate::hir::Spec, name: &str) -> u64 {
    spec.requirements
        .iter()
        .find(|r| r.name == name)
        .map_or(0, |r| crate::check::horizon(spec, r.formula).future.samples)
}

fn io_error(path: &Path, source: std::io::Error) -> CliError {
    CliError::usage(ExperimentError::Io {
        path: path.display().to_string(),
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
fn write_steps(
    path: &std::path::Path,
    trace: &crate::experiment::ClosedLoopTrace,
) -> Result<(), ExperimentError> {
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
