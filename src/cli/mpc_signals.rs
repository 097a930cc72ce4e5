//! `stlc mpc --duration TIME`: flags → the config's [`crate::MpcSettings`] and
//! [`SignalOptions`] → the library's [`Experiment::open_ended`] (an open-ended run over named
//! signals, any number of inputs, outputs and disturbances, on the same [`Experiment`] and
//! closed loop as `stlc mpc`'s) and its report ([`signal_report`]: the verdicts at every
//! sample, `summary.json`, the figure) → the files and lines the library made.

use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;

use super::mpc::{Args, Progress, check_options, default_out, experiment_error};
use super::simulate::parse_seconds;
use super::spec_file::{eprint_controller_warnings, load_spec};
use super::{CliError, Exit};
use crate::experiment::output::OutputDir;
use crate::experiment::report::write_signals_csv;
use crate::experiment::signal_report::{self, SignalReport};
use crate::experiment::{Experiment, ExperimentError, SignalOptions, config::ExperimentConfig};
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
    let mut config: ExperimentConfig = args.config()?;
    let loaded = load_spec(
        &args.spec,
        &check_options(&args.run.params, &args.run.allow)?,
    )?;
    let spec = &loaded.spec;
    // A partial last period would silently shorten the run: refused, as `simulate` does.
    let samples = super::simulate::steps_of(duration_s, spec.period_s).map_err(CliError::usage)?;
    // INVARIANT: `steps_of` caps the count at a million periods.
    let samples = u32::try_from(samples).unwrap_or(u32::MAX);
    apply_flags(&mut config, args)?;
    let opts = SignalOptions {
        duration_s,
        samples,
        model: s.model.clone(),
        forecast: s.forecast.clone(),
    };
    // The controller's errors point into the spec.
    let error = |e: ExperimentError| {
        let source = matches!(e, ExperimentError::Mpc(_)).then_some(&loaded.source);
        experiment_error(e, source)
    };
    let experiment = Experiment::open_ended(spec, &config, &opts).map_err(error)?;
    eprint_controller_warnings(experiment.controller(), &loaded.source);
    let label = args.spec.display().to_string();
    let outcome = experiment
        .run_observed(
            experiment.x0().unwrap_or_default(),
            &mut Progress::new(samples, &label, config.solver.time_limit_s),
        )
        .map_err(|e| experiment_error(e, Some(&loaded.source)))?;
    let trace = &outcome.trace;
    let verdicts = experiment
        .verify(trace)
        .map_err(|e| experiment_error(e, None))?;

    let dir = args.out.clone().unwrap_or_else(|| default_out(&args.spec));
    let mut output = OutputDir::create(&dir).map_err(|e| experiment_error(e, None))?;
    let file_error = |e| experiment_error(e, None);
    write_signals_csv(&output.file("signals.csv"), trace).map_err(file_error)?;
    if args.emit_steps {
        signal_report::write_steps(&output.file("steps.jsonl"), trace).map_err(file_error)?;
    }
    let SignalReport { mut text, summary } =
        signal_report::report(&label, spec, &experiment, &outcome, &verdicts);
    signal_report::write_summary_json(&output.file("summary.json"), &summary)
        .map_err(file_error)?;
    if !args.no_plots {
        let plant = experiment.simulated().as_dyn();
        signal_report::write_signal_figures(&dir, &mut output, trace, plant, &s.marks)
            .map_err(CliError::usage)?;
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
    out.write_all(text.as_bytes()).map_err(|source| {
        CliError::usage(ExperimentError::Io {
            path: "<stdout>".to_owned(),
            source,
        })
    })?;
    Ok(if summary.passed {
        Exit::Success
    } else {
        Exit::Failure
    })
}

/// The flags of an open-ended run in the config's `[mpc]` table and `[solver]`, in the
/// core's per-signal form: each replaces what the file gives for its term, shorthand or
/// not (`--track` the output terms, `q` and `reference`; `--effort` the input terms and `r`).
fn apply_flags(config: &mut ExperimentConfig, args: &Args) -> Result<(), CliError> {
    let s = &args.signals;
    let mpc = &mut config.mpc;
    if let Some(h) = s.horizon {
        mpc.settings.horizon = h;
    }
    if !s.track.is_empty() {
        mpc.settings.cost.outputs = s
            .track
            .iter()
            .map(|t| parse_track(t))
            .collect::<Result<_, _>>()?;
        mpc.q = None;
        mpc.reference = None;
    }
    if !s.effort.is_empty() {
        mpc.settings.cost.inputs = s
            .effort
            .iter()
            .map(|t| parse_effort(t))
            .collect::<Result<_, _>>()?;
        mpc.r = None;
    }
    if let Some(path) = &s.references {
        mpc.references = Some(path.display().to_string());
    }
    if !s.rate.is_empty() {
        mpc.settings.cost.rates = s
            .rate
            .iter()
            .map(|t| parse_pair(t, "--rate").map(|(input, weight)| InputCost { input, weight }))
            .collect::<Result<_, _>>()?;
    }
    if !s.max_move.is_empty() {
        mpc.settings.rate_limits = s
            .max_move
            .iter()
            .map(|t| parse_pair(t, "--max-move").map(|(input, max)| RateLimit { input, max }))
            .collect::<Result<_, _>>()?;
    }
    config.solver.record_problems = args.emit_steps;
    Ok(())
}
