//! `stlc serve SPEC --model M --config plant.toml`: the controller against an OPC UA server
//! ([`crate::serve`]), one cycle per period, a trace row per cycle, the run's timing printed at
//! the end. The controller's settings are those of `stlc mpc --duration` with a user's model
//! (`--mpc-config`, `--horizon`, `--track`, `--effort`), with the loop's deadline.
//!
//! SIGINT (Ctrl-C) and SIGTERM stop the run after its current cycle ([`crate::serve::Stop`]):
//! the safe input is written, the trace and the session closed, and the exit code is 128 +
//! the signal's number (130, 143); a second signal exits at once with that code.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::mpc::{check_options, experiment_error};
use super::mpc_signals::{parse_effort, parse_track};
use super::spec_file::{eprint_controller_warnings, load_spec, parse_lint_allow};
use super::{CliError, Exit};
use crate::experiment::config::ExperimentConfig;
use crate::koopman::Predictor;
use crate::model::LinearModel;
use crate::mpc::{Mpc, PredictionModel};
use crate::serve::{self, ServeConfig, ServeError, ServeOptions, Stop, StopCause};

/// The options of `stlc serve`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file.
    pub spec: PathBuf,
    /// The controller's model: a linear model (schema `stlc.model`) or a predictor file from
    /// `stlc fit`.
    #[arg(long)]
    pub model: PathBuf,
    /// The serve config (TOML, docs/deploy.md): endpoint, security, timing, faults, nodes.
    #[arg(long)]
    pub config: PathBuf,
    /// An experiment config for the controller's settings (`[mpc]`, `[solver]`), as
    /// `stlc mpc --config` reads it.
    #[arg(long)]
    pub mpc_config: Option<PathBuf>,
    /// Prediction horizon in samples (default: the experiment config's).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// A tracking term `NAME=REFERENCE[:WEIGHT]`; replaces the config's output cost.
    #[arg(long = "track", value_name = "NAME=REF[:W]")]
    pub track: Vec<String>,
    /// An effort term `NAME=WEIGHT`; replaces the config's input cost.
    #[arg(long = "effort", value_name = "NAME=W")]
    pub effort: Vec<String>,
    /// Periods to run (default: until the process is stopped; SIGINT or SIGTERM stops it
    /// after the current cycle, writes the safe input and exits 130 or 143).
    #[arg(long)]
    pub periods: Option<u64>,
    /// The trace file (default `out/<spec-name>/serve.csv`).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Accept security mode `None` (no signature, no encryption, no authentication).
    #[arg(long)]
    pub insecure: bool,
    /// Override a spec parameter, e.g. `--param t_start=300`.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Allow a lint for this run (repeatable).
    #[arg(long = "allow", value_name = "LINT", value_parser = parse_lint_allow)]
    pub allow: Vec<&'static str>,
}

fn serve_error(e: ServeError) -> CliError {
    if e.is_io() {
        CliError::usage(e)
    } else {
        CliError::input(e)
    }
}

/// Whether `path` holds a linear model (`schema = "stlc.model"`) rather than a predictor.
fn is_model_file(path: &Path, text: &str) -> bool {
    #[derive(serde::Deserialize)]
    struct Probe {
        schema: Option<String>,
    }
    let probe: Option<Probe> = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        serde_json::from_str(text).ok()
    } else {
        toml::from_str(text).ok()
    };
    probe.and_then(|p| p.schema).as_deref() == Some(crate::model::MODEL_SCHEMA)
}

fn load_model(path: &Path) -> Result<PredictionModel, CliError> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    if is_model_file(path, &text) {
        LinearModel::load(path).map(Into::into).map_err(|e| {
            if e.is_io() {
                CliError::usage(e)
            } else {
                CliError::input(e)
            }
        })
    } else {
        Predictor::load(path)
            .map(Into::into)
            .map_err(|e| experiment_error(e.into(), None))
    }
}

/// Runs `stlc serve`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let config = ServeConfig::load(&args.config).map_err(serve_error)?;
    let config_path = args.config.display().to_string();
    if config.security.mode == serve::config::SecurityMode::None {
        if !args.insecure {
            return Err(serve_error(ServeError::Insecure { path: config_path }));
        }
        eprintln!(
            "warning: security mode `None`: the session is neither signed nor encrypted, and the server does not know who writes the plant's inputs"
        );
    }
    let loaded = load_spec(&args.spec, &check_options(&args.params, &args.allow)?)?;
    let spec = &loaded.spec;
    let experiment = match &args.mpc_config {
        Some(p) => ExperimentConfig::load(p).map_err(|e| experiment_error(e, None))?,
        None => ExperimentConfig::default(),
    };
    let mut settings = experiment.user_model_settings(spec);
    if let Some(h) = args.horizon {
        settings.horizon = h;
    }
    if !args.track.is_empty() {
        settings.cost.outputs = args
            .track
            .iter()
            .map(|t| parse_track(t))
            .collect::<Result<_, CliError>>()?;
    }
    if !args.effort.is_empty() {
        settings.cost.inputs = args
            .effort
            .iter()
            .map(|t| parse_effort(t))
            .collect::<Result<_, CliError>>()?;
    }
    let settings = serve::loop_settings(&config, spec.period_s, settings);
    let model = load_model(&args.model)?;
    let mut mpc = Mpc::new(spec, model, settings).map_err(|e| {
        CliError::input(crate::diag::report(
            ServeError::Mpc { source: e },
            &loaded.source,
        ))
    })?;
    eprint_controller_warnings(&mpc, &loaded.source);
    let trace = args
        .trace
        .clone()
        .unwrap_or_else(|| super::mpc::default_out(&args.spec).join("serve.csv"));
    if let Some(dir) = trace.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| {
            serve_error(ServeError::Trace {
                path: trace.display().to_string(),
                source,
            })
        })?;
    }
    let stop = Stop::new();
    listen_for_signals(&stop).map_err(serve_error)?;
    let options = ServeOptions {
        periods: args.periods,
        trace: trace.clone(),
        insecure: args.insecure,
        stop,
    };
    let outcome = run_transport(&mut mpc, &config, &config_path, &options)?;
    let ms = |q: f64, v: &[f64]| serve::quantile(v, q).map_or(f64::NAN, |x| x * 1e3);
    let met = outcome.cycles - outcome.late;
    let _ = writeln!(
        out,
        "{} cycles of {} s (spec period {} s) to `{}`: {} faults, {} refused writes, {met} of {} met their period",
        outcome.cycles,
        config.period_s(spec.period_s),
        spec.period_s,
        trace.display(),
        outcome.faults,
        outcome.refused,
        outcome.cycles,
    );
    let _ = writeln!(
        out,
        "  start lag behind the grid: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; cycle time p50 {:.3} ms, max {:.3} ms",
        ms(0.5, &outcome.lags_s),
        ms(0.99, &outcome.lags_s),
        ms(1.0, &outcome.lags_s),
        ms(0.5, &outcome.cycle_s),
        ms(1.0, &outcome.cycle_s),
    );
    if let Some(stopped) = &outcome.stopped {
        let safe = match &stopped.safe_input {
            None => "not written (`[stop] write_safe = false`)".to_owned(),
            Some(serve::WriteOutcome::Written) => "written".to_owned(),
            Some(serve::WriteOutcome::NotSent) => "not sent (no connection)".to_owned(),
            Some(w) => w.to_string(),
        };
        let _ = writeln!(
            out,
            "  stopped by {} after {} cycles; safe input {safe}; trace and session closed",
            stopped.cause.label(),
            stopped.cycles,
        );
        if let Some(n) = stopped.cause.signal_number() {
            return Ok(Exit::Stopped { code: 128 + n });
        }
    }
    Ok(if outcome.faults == 0 && outcome.refused == 0 {
        Exit::Success
    } else {
        Exit::Failure
    })
}

/// Listens for SIGINT and SIGTERM (Ctrl-C elsewhere than on Unix) on a thread of its own,
/// on a small tokio runtime (the OPC UA client's runtime crate): the first signal asks `stop`
/// (the loop ends after its current cycle), a second exits at once with 128 + its number
/// (every finished cycle is in the trace: rows are flushed as they are written). The
/// handlers are installed before this returns, so no signal is lost to the default action.
fn listen_for_signals(stop: &Stop) -> Result<(), ServeError> {
    let fail = |what: &str, e: std::io::Error| ServeError::Signals {
        message: format!("{what}: {e}"),
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| fail("cannot start its runtime", e))?;
    #[cfg(unix)]
    let (mut interrupt, mut terminate) = {
        use tokio::signal::unix::{SignalKind, signal};
        let _entered = runtime.enter();
        (
            signal(SignalKind::interrupt()).map_err(|e| fail("SIGINT", e))?,
            signal(SignalKind::terminate()).map_err(|e| fail("SIGTERM", e))?,
        )
    };
    let stop = stop.clone();
    std::thread::Builder::new()
        .name("stlc-serve-signals".into())
        .spawn(move || {
            runtime.block_on(async move {
                loop {
                    #[cfg(unix)]
                    let cause = tokio::select! {
                        _ = interrupt.recv() => StopCause::Interrupt,
                        _ = terminate.recv() => StopCause::Terminate,
                    };
                    #[cfg(not(unix))]
                    let cause = match tokio::signal::ctrl_c().await {
                        Ok(()) => StopCause::Interrupt,
                        Err(_) => return,
                    };
                    let code = 128 + cause.signal_number().unwrap_or(2);
                    if stop.requested().is_some() {
                        eprintln!("stlc serve: {} again: exiting now", cause.label());
                        std::process::exit(i32::from(code));
                    }
                    eprintln!(
                        "stlc serve: {}: stopping after the current cycle (again to exit now)",
                        cause.label()
                    );
                    stop.request(cause);
                }
            });
        })
        .map_err(|e| fail("cannot start its thread", e))?;
    Ok(())
}

fn run_transport(
    mpc: &mut Mpc,
    config: &ServeConfig,
    config_path: &str,
    options: &ServeOptions,
) -> Result<serve::ServeOutcome, CliError> {
    let mut transport = serve::opcua::OpcUaTransport::new(config).map_err(serve_error)?;
    serve::serve(mpc, config, config_path, &mut transport, options, &mut ()).map_err(serve_error)
}
