//! `stlc mpc --duration TIME`: an open-ended run over named signals (any number of inputs,
//! outputs and disturbances) → the simulated closed loop ([`run_closed_loop`], the same loop as
//! `stlc mpc`'s) → `signals.csv`, figure, and the monitor's verdict at every sample.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::mpc::{Args, Progress, check_options, default_out, experiment_error};
use super::simulate::parse_seconds;
use super::spec_file::{eprint_controller_warnings, load_spec};
use super::{CliError, Exit};
use crate::experiment::figures::signal_figure;
use crate::experiment::report::write_signals_csv;
use crate::experiment::setup::{self, PredictorChoice};
use crate::experiment::trace::distribution;
use crate::experiment::{
    ExperimentError, SimulatedPlant, Termination, config::ExperimentConfig, run_closed_loop, verify,
};
use crate::model::LinearModel;
use crate::mpc::settings::{InputCost, OutputCost, RateLimit, ReferenceSchedule};
use crate::mpc::{Mpc, PredictionModel};
use crate::plant::{DisturbanceSeries, Extrapolation};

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

/// What the run simulates: a plant file (or preset), or the user's model itself, stepped
/// exactly.
enum Simulated {
    Plant(crate::plant::Plant),
    Model(LinearModel),
}

impl Simulated {
    fn as_dyn(&self) -> &dyn SimulatedPlant {
        match self {
            Simulated::Plant(p) => p,
            Simulated::Model(m) => m,
        }
    }
}

/// A model file, an I/O failure as usage (exit 2) and bad content as input (exit 1).
fn load_model(path: &Path) -> Result<LinearModel, CliError> {
    LinearModel::load(path).map_err(|e| {
        if e.is_io() {
            CliError::usage(e)
        } else {
            CliError::input(e)
        }
    })
}

/// Whether `path` is a readable linear model file (`schema = "stlc.model"`, TOML or JSON)
/// rather than a plant file or preset name.
fn is_model_file(path: &Path) -> bool {
    #[derive(serde::Deserialize)]
    struct Probe {
        schema: Option<String>,
    }
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    let probe: Option<Probe> = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        serde_json::from_str(&text).ok()
    } else {
        toml::from_str(&text).ok()
    };
    probe.and_then(|p| p.schema).as_deref() == Some(crate::model::MODEL_SCHEMA)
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

/// The reference schedules of `--references`: every column after the time names a tracked
/// output; each is sampled at every sample of the run and of the last plan's horizon.
fn reference_schedules(
    path: &std::path::Path,
    settings: &crate::mpc::MpcSettings,
    period_s: f64,
    duration_s: f64,
) -> Result<Vec<ReferenceSchedule>, CliError> {
    let shown = path.display().to_string();
    let text = crate::diag::read_text(path).map_err(|e| CliError::usage(miette::Report::new(e)))?;
    let header = text.lines().next().unwrap_or_default();
    let names: Vec<&str> = header.split(',').skip(1).map(str::trim).collect();
    if names.is_empty() {
        // A file of times alone would change no reference: refused rather than ignored.
        return Err(CliError::usage(miette::miette!(
            code = "stlc::mpc::reference_without_track",
            help = "after the time, give one column per tracked output (`time,t1`)",
            "`{shown}` has no reference column"
        )));
    }
    if let Some(stray) = names
        .iter()
        .find(|n| !settings.cost.outputs.iter().any(|o| o.signal == **n))
    {
        return Err(CliError::usage(miette::miette!(
            code = "stlc::mpc::reference_without_track",
            help = format!(
                "give `{stray}` a tracking term (`--track {stray}=REF[:W]`), or drop its column"
            ),
            "`{shown}` has a reference column `{stray}`, which is not a tracked output"
        )));
    }
    let series = DisturbanceSeries::from_reader(text.as_bytes(), &shown, &names)
        .map_err(|e| experiment_error(ExperimentError::Series(e), None))?
        .with_extrapolation(Extrapolation::Hold);
    // Samples 0 ..= the run's last, plus a horizon beyond it for the last plans.
    let periods = super::simulate::steps_of(duration_s, period_s).map_err(CliError::usage)?;
    let count = periods + settings.horizon + 1;
    let mut values = vec![Vec::with_capacity(count); names.len()];
    for k in 0..count {
        let row = series
            .at(k as f64 * period_s)
            .map_err(|e| experiment_error(ExperimentError::Series(e), None))?;
        for (column, v) in values.iter_mut().zip(row) {
            column.push(v);
        }
    }
    Ok(names
        .iter()
        .zip(values)
        .map(|(name, values)| ReferenceSchedule {
            signal: (*name).to_owned(),
            values,
        })
        .collect())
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
    // With a user's model and no plant, the model itself is the plant, stepped exactly.
    let user_model = s.model.as_deref().map(load_model).transpose()?;
    let load_plant = || setup::load_plant(&config).map_err(|e| experiment_error(e, None));
    // A model file given as `--plant` is simulated as that model, exactly (one schema: a model
    // file is a valid plant).
    let plant_model = match config.plant.name.as_deref() {
        Some(name) if is_model_file(Path::new(name)) => Some(load_model(Path::new(name))?),
        _ => None,
    };
    let (model, simulated): (PredictionModel, Simulated) = match (user_model, plant_model) {
        (Some(m), Some(p)) => (m.into(), Simulated::Model(p)),
        (None, Some(p)) => (p.clone().into(), Simulated::Model(p)),
        (Some(m), None) if config.plant.name.is_none() => (m.clone().into(), Simulated::Model(m)),
        (Some(m), None) => (m.into(), Simulated::Plant(load_plant()?)),
        (None, None) => {
            let plant = load_plant()?;
            let predictor =
                setup::predictor_for(&PredictorChoice::Configured, &plant, &config, spec.period_s)
                    .map_err(|e| experiment_error(e, None))?
                    .0;
            (predictor.into(), Simulated::Plant(plant))
        }
    };
    let plant = simulated.as_dyn();
    // The paper's cost and input bounds belong to the paper's plant: any other plant or a
    // user's model gets the spec's declared ranges and only the cost it is given.
    let paper_setup = s.model.is_none()
        && config
            .plant
            .name
            .as_deref()
            .is_none_or(|name| crate::plant::Plant::preset_names().any(|p| p == name));
    let mut settings = if !paper_setup {
        config.user_model_settings(spec)
    } else {
        let mut paper = config.mpc_settings(spec);
        paper.end_s = None;
        paper
    };
    // A spec that mentions `end` runs to the end of the duration.
    if spec
        .requirements
        .iter()
        .any(|r| crate::mpc::mentions_end(spec, r.formula))
    {
        settings.end_s = Some(duration_s);
    }
    if let Some(h) = s.horizon {
        settings.horizon = h;
    }
    if !s.track.is_empty() {
        settings.cost.outputs = s
            .track
            .iter()
            .map(|t| parse_track(t))
            .collect::<Result<_, CliError>>()?;
    }
    if !s.effort.is_empty() {
        settings.cost.inputs = s
            .effort
            .iter()
            .map(|t| parse_effort(t))
            .collect::<Result<_, CliError>>()?;
    }
    let references = s
        .references
        .clone()
        .or_else(|| config.mpc.references.as_ref().map(PathBuf::from));
    if let Some(path) = &references {
        settings.cost.reference_schedules =
            reference_schedules(path, &settings, spec.period_s, duration_s)?;
    }
    if !s.rate.is_empty() {
        settings.cost.rates = s
            .rate
            .iter()
            .map(|t| parse_pair(t, "--rate"))
            .map(|t| t.map(|(input, weight)| InputCost { input, weight }))
            .collect::<Result<_, CliError>>()?;
    }
    if !s.max_move.is_empty() {
        settings.rate_limits = s
            .max_move
            .iter()
            .map(|t| parse_pair(t, "--max-move"))
            .map(|t| t.map(|(input, max)| RateLimit { input, max }))
            .collect::<Result<_, CliError>>()?;
    }
    settings.solver.record_problems = args.emit_steps;
    let mut mpc = Mpc::new(spec, model, settings)
        .map_err(|e| experiment_error(ExperimentError::Mpc(e), Some(&loaded.source)))?;
    eprint_controller_warnings(&mpc, &loaded.source);

    let mut names: Vec<String> = mpc.disturbance_names();
    for d in plant.disturbances() {
        if !names.contains(&d.name) {
            names.push(d.name.clone());
        }
    }
    let series = match &s.forecast {
        Some(forecast) => {
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            DisturbanceSeries::load(forecast, &refs)
                .map_err(|e| experiment_error(ExperimentError::Series(e), None))?
        }
        // Nothing to forecast: no disturbance anywhere.
        None if names.is_empty() => DisturbanceSeries::constant(&[]),
        None => {
            return Err(CliError::usage(miette::miette!(
                code = "stlc::mpc::no_forecast",
                help = format!(
                    "give `{}` as a CSV with `--forecast FILE` (time in seconds, then a column per disturbance)",
                    names.join("`, `")
                ),
                "the run needs a forecast of its disturbances"
            )));
        }
    };
    let x0 = match (&config.plant.x0, &s.model) {
        (Some(x0), _) => x0.resolve(plant.states().len()),
        (None, None) => config.plant.x0_or_paper().resolve(plant.states().len()),
        (None, Some(_)) => {
            return Err(CliError::usage(miette::miette!(
                code = "stlc::mpc::no_initial_state",
                help = format!(
                    "give it with `--x0`, one value per state ({}) or one for all",
                    plant
                        .states()
                        .iter()
                        .map(|q| format!("`{}`", q.name))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                "a run of a user's model needs an initial state"
            )));
        }
    }
    .map_err(|e| experiment_error(e, None))?;
    plant
        .check_state(&x0)
        .map_err(|e| experiment_error(e, None))?;
    // A partial last period would silently shorten the run: refused, as `simulate` does.
    let samples = super::simulate::steps_of(duration_s, spec.period_s).map_err(CliError::usage)?;
    // INVARIANT: `steps_of` caps the count at a million periods.
    let samples = u32::try_from(samples).unwrap_or(u32::MAX);
    let label = args.spec.display().to_string();
    let outcome = run_closed_loop(
        &mut mpc,
        plant,
        &x0,
        &series,
        samples,
        &mut Progress::new(samples, &label, config.solver.time_limit_s),
    )
    .map_err(|e| experiment_error(e, Some(&loaded.source)))?;
    let trace = &outcome.trace;
    let verdicts =
        verify(spec, trace, mpc.end_sample().is_none()).map_err(|e| experiment_error(e, None))?;

    let dir = args.out.clone().unwrap_or_else(|| default_out(&args.spec));
    let mut output = crate::experiment::output::OutputDir::create(&dir)
        .map_err(|e| experiment_error(e, None))?;
    write_signals_csv(&output.file("signals.csv"), trace).map_err(|e| experiment_error(e, None))?;
    if args.emit_steps {
        write_steps(&output.file("steps.jsonl"), trace).map_err(|e| experiment_error(e, None))?;
    }
    let mut text = String::new();
    let applied = trace.applied_steps();
    let ends = mpc.end_sample().is_some();
    let _ = writeln!(
        text,
        "{}: {applied} samples of {} s on {}",
        if ends {
            "run to the spec's end"
        } else {
            "open-ended run"
        },
        trace.period_s,
        if matches!(simulated, Simulated::Plant(_)) {
            format!("plant `{}`", plant.name())
        } else {
            "the model itself (simulated exactly)".to_owned()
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
    for v in &verdicts {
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
        } else {
            format!("at all {} samples judged, min robustness", v.samples)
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
    let summary = RunSummary {
        spec: args.spec.display().to_string(),
        plant: if matches!(simulated, Simulated::Plant(_)) {
            plant.name().to_owned()
        } else {
            "the model itself (simulated exactly)".to_owned()
        },
        period_s: trace.period_s,
        samples: applied,
        to_end: ends,
        completed: complete,
        passed: all_ok,
        requirements: verdicts
            .iter()
            .map(|v| RequirementSummary {
                name: v.name.clone(),
                judged_samples: v.samples,
                verdict: match (v.samples, v.satisfied) {
                    (0, _) => "not judged",
                    (_, true) => "satisfied",
                    (_, false) => "violated",
                },
                robustness: (v.samples > 0).then_some(v.robustness + 0.0),
                first_violation: v.first_violation,
            })
            .collect(),
        softened_steps: softened.clone(),
        overrun_steps: overrun,
        plan_time_s: plan_time,
    };
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| CliError::usage(miette::miette!("cannot write the summary: {e}")))?;
    let summary_path = output.file("summary.json");
    std::fs::write(&summary_path, json + "\n").map_err(|e| io_error(&summary_path, e))?;
    if !args.no_plots {
        let unit =
            |v: Vec<crate::model::Quantity>| v.first().map_or(String::new(), |q| q.unit.clone());
        let units = (
            unit(plant.outputs()),
            unit(plant.inputs()),
            unit(plant.disturbances()),
        );
        let marks: Vec<(String, f64)> = s.marks.iter().map(|m| (format!("{m}"), *m)).collect();
        // Recorded before they are drawn: the figure writer names them after this stem.
        output.file("signals.svg");
        output.file("signals.png");
        signal_figure(
            &dir,
            "signals",
            trace,
            (&units.0, &units.1, &units.2),
            &marks,
        )
        .map_err(CliError::usage)?;
    }
    let removed = output.finish().map_err(|e| experiment_error(e, None))?;
    if !removed.is_empty() {
        let _ = writeln!(
            text,
            "removed from an earlier run into {}: {}",
            dir.display(),
            removed.join(", ")
        );
    }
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
    first_violation: Option<usize>,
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
    /// The problem.
    problem: &'a crate::milp::dense_relax::StepProblem,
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
            problem,
        };
        serde_json::to_writer(&mut out, &line).map_err(|e| io(e.into()))?;
        writeln!(out).map_err(io)?;
    }
    out.flush().map_err(io)
}
