//! `stlc mpc`: arguments → [`crate::experiment::Experiment`] (the simulated loop over the
//! controller core) → closed loop, reports and figures.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::spec_file::{LoadedSpec, load_spec, parse_lint_allow, parse_param_override};
use super::{CliError, Exit};
use crate::check::CheckOptions;
use crate::diag::{self, Diagnostics};
use crate::experiment::explain::explain_first_infeasible;
use crate::experiment::output::OutputDir;
use crate::experiment::setup::{self, PredictorChoice};
use crate::experiment::summary::summarize;
use crate::experiment::{
    self, CostKind, Experiment, ExperimentConfig, ExperimentError, InfeasibilityPolicy, MpcOutcome,
    SolverBackend, figures, report,
};
use crate::plant::Plant;
use crate::span::Source;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use miette::GraphicalTheme;

/// Arguments of `stlc mpc`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file (e.g. `specs/warm_water.stl`).
    pub spec: PathBuf,
    /// Initial state, in the states' units: one value for every component, or a
    /// comma-separated list; required with `--model`, the paper's 15 degC otherwise
    /// (`--x0 15` or `--x0 15,16,15,15,15,15`; negative values need no `--`). One argument,
    /// so that `--x0 25 SPEC` does not take the spec's path as a second value.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 1,
        allow_hyphen_values = true,
        value_parser = parse_finite
    )]
    pub x0: Option<Vec<f64>>,
    /// Also run the linearized-model MPC (L-MPC) and draw Figs. 4-5.
    #[arg(long)]
    pub compare_linear: bool,
    /// Output directory (default `out/<spec-name>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the per-step timing distribution.
    #[arg(long)]
    pub timing: bool,
    /// Do not write figures (trace and summary are still written).
    #[arg(long)]
    pub no_plots: bool,
    /// Write every step's mixed-integer QP in dense form to `steps.jsonl` in the output
    /// directory, one step a line with stlc's objective and times, for other solvers
    /// (`scripts/peers.sh`). Open-ended runs (`--duration`) only.
    #[arg(long)]
    pub emit_steps: bool,
    /// Explain the first infeasible step at the spec: the requirement and predicate that
    /// cannot be met, the miss, and a computed fix (the earliest feasible time param, or the
    /// margin needed; a minimal infeasible set of requirements).
    #[arg(long)]
    pub explain: bool,
    /// `json`: print the explanation as `stlc check --format json` prints diagnostics
    /// (`{"diagnostics": [...]}`), instead of the human summary (implies `--explain`).
    #[arg(long, value_enum, default_value_t = super::check::Format::Human)]
    pub format: super::check::Format,
    /// Settings shared with `stlc sweep`.
    #[command(flatten)]
    pub run: Box<RunArgs>,
    /// An open-ended run over named signals (`--duration`, `--model`, `--forecast`, ...).
    #[command(flatten)]
    pub signals: super::mpc_signals::SignalArgs,
}

/// The experiment options shared by `stlc mpc` and `stlc sweep`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A predictor file from `stlc fit` (Koopman or the linearized baseline); without it the
    /// default Koopman predictor is fitted in-process.
    #[arg(long)]
    pub predictor: Option<PathBuf>,
    /// The plant: a preset name (`reconstructed`, `table-a`, `calibrated`) or a plant file.
    #[arg(long)]
    pub plant: Option<String>,
    /// Override a spec parameter, e.g. `--param t_start=300` (in the param's declared unit).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Allow a lint for this run: `--allow strict_inequality` (repeatable; `stlc explain` lists
    /// the lints). A declaration allows one with a `// stlc: allow(...)` comment.
    #[arg(long = "allow", value_name = "LINT", value_parser = parse_lint_allow)]
    pub allow: Vec<&'static str>,
    /// An experiment config (TOML); flags override its values.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Time limit of one MILP solve, seconds.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Relative MIP gap: HiGHS stops at it, and branch and bound prunes at the larger of it and
    /// the exact cost's tolerance.
    #[arg(long)]
    pub mip_gap: Option<f64>,
    /// What to do on an infeasible step.
    #[arg(long, value_enum)]
    pub policy: Option<InfeasibilityPolicy>,
    /// Tighten every output predicate by this margin (output unit, e.g. `0.05`), or `auto`:
    /// each predicted sample by the predictor's validated error quantile at its depth (95 %
    /// of the absolute output errors on `stlc fit`'s held-out trajectories).
    #[arg(long, value_name = "X|auto", value_parser = parse_margin)]
    pub margin: Option<Margin>,
    /// Grow the tightening with the prediction depth: output predicates at predicted sample
    /// k + i are tightened by `margin + X * i` (output unit per sample, e.g. `0.005`).
    #[arg(long, value_name = "X")]
    pub margin_growth: Option<f64>,
    /// The cost: the exact quadratic J or its l1 form.
    #[arg(long, value_enum)]
    pub cost: Option<CostKind>,
    /// What solves the step problems: branch and bound over Clarabel relaxations, or HiGHS
    /// MILPs (the exact cost by outer approximation).
    #[arg(long, value_enum)]
    pub backend: Option<SolverBackend>,
    /// A per-step deadline in seconds (e.g. `0.05`): a step that runs out applies branch and
    /// bound's incumbent, else the previous plan shifted (if the monitor passes it), else the
    /// safe input; the trace's `status` says which.
    #[arg(long, value_name = "SECONDS", value_parser = parse_finite, conflicts_with = "relaxation_budget")]
    pub deadline: Option<f64>,
    /// A deterministic per-step deadline: at most N convex relaxations per step (same
    /// fallbacks as `--deadline`, the same on every machine).
    #[arg(long, value_name = "N")]
    pub relaxation_budget: Option<usize>,
    /// Seed each step's branch and bound with the previous plan's binaries.
    #[arg(long)]
    pub warm_start: bool,
    /// Nodes branch and bound may explore per solve before HiGHS decides.
    #[arg(long, value_name = "N")]
    pub max_nodes: Option<usize>,
    /// What solves branch and bound's QP relaxations: `dual-active-set` (the default: dense,
    /// each node from its parent's working set; Clarabel for large steps) or `clarabel`
    /// (interior point, every node from scratch).
    #[arg(long, value_enum)]
    pub relaxations: Option<crate::milp::QpSolver>,
    /// Which fractional binary a node branches on: `most-fractional` or `earliest-sample`.
    #[arg(long, value_enum)]
    pub branching: Option<crate::milp::Branching>,
}

impl RunArgs {
    /// The experiment config: the file (or the paper's defaults) with the flags applied.
    pub fn config(&self) -> Result<ExperimentConfig, CliError> {
        let mut c = match &self.config {
            Some(p) => ExperimentConfig::load(p).map_err(|e| experiment_error(e, None))?,
            None => ExperimentConfig::default(),
        };
        if let Some(p) = &self.predictor {
            c.predictor.file = Some(p.display().to_string());
        }
        if let Some(p) = &self.plant {
            c.plant.name = Some(p.clone());
        }
        if let Some(v) = self.time_limit {
            c.solver.time_limit_s = v;
        }
        if let Some(v) = self.mip_gap {
            c.solver.mip_gap = v;
        }
        if let Some(v) = self.policy {
            c.mpc.settings.policy = v;
        }
        match self.margin {
            Some(Margin::Value(v)) => c.mpc.settings.margin = v,
            Some(Margin::Auto) => c.mpc.margin_auto = true,
            None => {}
        }
        if let Some(v) = self.margin_growth {
            c.mpc.settings.margin_growth = v;
        }
        if let Some(v) = self.cost {
            c.mpc.settings.cost.kind = v;
        }
        if let Some(v) = self.backend {
            c.solver.backend = v;
        }
        if let Some(v) = self.deadline {
            c.mpc.settings.deadline = Some(experiment::config::Deadline::Seconds(v));
        }
        if self.warm_start {
            c.solver.warm_start = true;
        }
        if let Some(v) = self.max_nodes {
            c.solver.max_nodes = v;
        }
        if let Some(v) = self.relaxations {
            c.solver.relaxations = v;
        }
        if let Some(v) = self.branching {
            c.solver.branching = v;
        }
        if let Some(v) = self.relaxation_budget {
            c.mpc.settings.deadline = Some(experiment::config::Deadline::Relaxations(v));
        }
        c.validate().map_err(|e| experiment_error(e, None))?;
        Ok(c)
    }
}

/// The value of `--margin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Margin {
    /// A constant margin in the output's unit.
    Value(f64),
    /// The predictor's error quantiles by depth.
    Auto,
}

fn parse_margin(text: &str) -> Result<Margin, String> {
    if text.trim() == "auto" {
        Ok(Margin::Auto)
    } else {
        parse_finite(text).map(Margin::Value)
    }
}

/// A finite number (`nan` and `inf` are refused here, before they reach a solver's rows).
pub(crate) fn parse_finite(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{text}` is not a finite number")),
        Err(_) => Err(format!("`{text}` is not a number")),
    }
}

impl Args {
    /// The experiment config with every flag applied.
    pub fn config(&self) -> Result<ExperimentConfig, CliError> {
        let mut c = self.run.config()?;
        if let Some(x0) = &self.x0 {
            c.plant.x0 = Some(match x0.as_slice() {
                [v] => experiment::config::InitialState::Uniform(*v),
                v => experiment::config::InitialState::PerComponent(v.to_vec()),
            });
        }
        Ok(c)
    }
}

/// The CLI error of an experiment error: exit code 2 for files that cannot be read or written
/// (and an unknown plant name), 1 for content that is read and rejected; the spec's text is
/// attached when given (binding diagnostics point into it).
/// Finishes `output` (removes what an earlier run into `dir` wrote and this one did not) and
/// says in `text` what it removed, if anything.
pub(crate) fn finish_output(
    output: crate::experiment::output::OutputDir,
    dir: &std::path::Path,
    text: &mut String,
) -> Result<(), CliError> {
    let removed = output.finish().map_err(|e| experiment_error(e, None))?;
    if !removed.is_empty() {
        let _ = writeln!(
            text,
            "removed from an earlier run into {}: {}",
            dir.display(),
            removed.join(", ")
        );
    }
    Ok(())
}

pub(crate) fn experiment_error(err: ExperimentError, source: Option<&Source>) -> CliError {
    let io = err.is_io();
    let report = match source {
        Some(s) => crate::diag::report(err, s),
        None => miette::Report::new(err),
    };
    if io {
        CliError::usage(report)
    } else {
        CliError::input(report)
    }
}

/// Parses the `--param` overrides into check options.
pub(crate) fn check_options(
    params: &[String],
    allow: &[&'static str],
) -> Result<CheckOptions, CliError> {
    let params = params
        .iter()
        .map(|p| parse_param_override(p).map_err(|m| CliError::usage(miette::miette!("{m}"))))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(CheckOptions {
        params,
        allow: allow.to_vec(),
        end_s: None,
    })
}

/// The default output directory: `out/<spec file stem>/`.
pub(crate) fn default_out(spec: &Path) -> PathBuf {
    let stem = spec
        .file_stem()
        .map_or_else(|| "spec".to_owned(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(stem)
}

fn io(path: &Path, source: std::io::Error) -> CliError {
    CliError::usage(ExperimentError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// A progress bar over a run's samples on stderr. indicatif draws nothing when stderr is not a
/// terminal (a pipe, CI, the tests), and the bar appears only after a second, so the paper's
/// 20-step loop stays quiet while a long run (a day at one second) shows how far it is. Once
/// shown it ticks on its own, so that one long step (a spec of a thousand disjuncts) still
/// shows the time going by and the solve limit that bounds it.
pub(crate) struct Progress {
    bar: ProgressBar,
}

/// How long a run goes before its progress bar appears.
const PROGRESS_AFTER: std::time::Duration = std::time::Duration::from_secs(1);
/// How often a shown bar redraws while a step is running.
const PROGRESS_TICK: std::time::Duration = std::time::Duration::from_millis(250);

impl Progress {
    /// A bar over `periods` periods (`periods + 1` samples, the last a measurement), whose
    /// MILP solves stop at `time_limit_s` each.
    pub(crate) fn new(periods: u32, label: &str, time_limit_s: f64) -> Self {
        let samples = u64::from(periods) + 1;
        let bar = ProgressBar::with_draw_target(Some(samples), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} samples, {elapsed} so far, {eta} left; {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(label.to_owned());
        bar.set_message(format!(
            "each MILP solve stops at {time_limit_s} s (--time-limit)"
        ));
        let reveal = bar.clone();
        // Detached: it sleeps once, and does nothing if the run finished meanwhile.
        std::thread::spawn(move || {
            std::thread::sleep(PROGRESS_AFTER);
            if !reveal.is_finished() {
                reveal.set_draw_target(ProgressDrawTarget::stderr());
                reveal.enable_steady_tick(PROGRESS_TICK);
            }
        });
        Progress { bar }
    }
}

impl experiment::Observer for Progress {
    fn observe(&mut self, _record: &experiment::StepRecord) {
        self.bar.inc(1);
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

/// One controller's run: its experiment, outcome and summary.
struct Run {
    exp: Experiment,
    outcome: MpcOutcome,
    summary: report::Summary,
}

fn run_one(
    loaded: &LoadedSpec,
    plant: &Plant,
    config: &ExperimentConfig,
    choice: &PredictorChoice,
    spec_label: &str,
) -> Result<Run, CliError> {
    let (predictor, label) = setup::predictor_for(choice, plant, config, loaded.spec.period_s)
        .map_err(|e| experiment_error(e, None))?;
    let mut config = config.clone();
    setup::resolve_margin(&mut config, &predictor).map_err(|e| experiment_error(e, None))?;
    let exp = Experiment::new(&loaded.spec, plant.clone(), predictor, config.clone())
        .map_err(|e| experiment_error(e, Some(&loaded.source)))?;
    let x0 = config
        .plant
        .x0_or_paper()
        .resolve_for(plant)
        .map_err(|e| experiment_error(e, None))?;
    let outcome = exp
        .run_observed(
            &x0,
            &mut Progress::new(exp.end_sample(), spec_label, config.solver.time_limit_s),
        )
        .map_err(|e| experiment_error(e, None))?;
    let summary =
        summarize(&exp, &outcome, spec_label, &label).map_err(|e| experiment_error(e, None))?;
    Ok(Run {
        exp,
        outcome,
        summary,
    })
}

/// Runs `stlc mpc`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    if args.signals.duration.is_some() {
        return super::mpc_signals::run(args, out);
    }
    if args.emit_steps {
        // The paper's experiment has its own runner, which records no step problems.
        return Err(CliError::usage(miette::miette!(
            code = "stlc::mpc::emit_steps_need_duration",
            help = "run the loop with `--duration`",
            "`--emit-steps` applies to the open-ended runs of `stlc mpc --duration`"
        )));
    }
    let config = args.config()?;
    if config.mpc.references.is_some() {
        // The paper's experiment tracks its constant reference; a schedule would be ignored.
        return Err(CliError::usage(miette::miette!(
            code = "stlc::mpc::references_need_duration",
            help = "run the loop with `--duration` (and `--track` terms for the scheduled outputs), or drop `mpc.references`",
            "`mpc.references` applies to the open-ended runs of `stlc mpc --duration`"
        )));
    }
    let loaded = load_spec(
        &args.spec,
        &check_options(&args.run.params, &args.run.allow)?,
    )?;
    let plant = setup::load_plant(&config).map_err(|e| experiment_error(e, None))?;
    let spec_label = args.spec.display().to_string();
    let k = run_one(
        &loaded,
        &plant,
        &config,
        &PredictorChoice::Configured,
        &spec_label,
    )?;
    let l = if args.compare_linear {
        Some(run_one(
            &loaded,
            &plant,
            &config,
            &PredictorChoice::Linearized,
            &spec_label,
        )?)
    } else {
        None
    };
    // Only now, with results to write: a failed run leaves no directory behind.
    let dir = args.out.clone().unwrap_or_else(|| default_out(&args.spec));
    let mut output = OutputDir::create(&dir).map_err(|e| experiment_error(e, None))?;
    let mut write = |run: &Run, suffix: &str| -> Result<(), CliError> {
        report::write_trace_csv(
            &output.file(&format!("trace{suffix}.csv")),
            &run.outcome.trace,
        )
        .map_err(|e| experiment_error(e, None))?;
        report::write_summary_json(&output.file(&format!("summary{suffix}.json")), &run.summary)
            .map_err(|e| experiment_error(e, None))
    };
    write(&k, "")?;
    if let Some(l) = &l {
        write(l, "_linear")?;
    }
    let label = if config.predictor.file.is_some() {
        "MPC"
    } else {
        "K-MPC"
    };
    let explain = args.explain || args.format == super::check::Format::Json;
    let explanation = if explain {
        let opts = check_options(&args.run.params, &args.run.allow)?;
        explain_first_infeasible(&k.exp, &k.outcome, &loaded.source, &opts)
            .map_err(|e| experiment_error(e, Some(&loaded.source)))?
    } else {
        None
    };
    let mut diags = Diagnostics::new();
    if let Some(e) = explanation {
        diags.error(e);
    }
    if args.format == super::check::Format::Json {
        // The JSON report is the diagnostics alone; the files written are the same.
        output.finish().map_err(|e| experiment_error(e, None))?;
        let doc = serde_json::json!({ "diagnostics": diags.to_json(&loaded.source) });
        let text = serde_json::to_string_pretty(&doc)
            .map_err(|e| CliError::usage(miette::miette!("cannot serialise the report: {e}")))?;
        out.write_all(format!("{text}\n").as_bytes())
            .map_err(|e| io(Path::new("<stdout>"), e))?;
        return Ok(if k.summary.all_satisfied() {
            Exit::Success
        } else {
            Exit::Failure
        });
    }
    let mut text = report::render_summary(&k.summary, label);
    if explain {
        text.push_str(&diags.render_with(
            &loaded.source,
            &diag::cli_handler(GraphicalTheme::unicode_nocolor()),
        ));
    }
    if args.timing {
        text.push_str(&report::render_timing(&k.summary.timing));
    }
    let state_labels: Vec<String> = plant
        .states()
        .iter()
        .map(|s| {
            if s.description.is_empty() {
                s.name.clone()
            } else {
                format!("{} ({})", s.name, s.description)
            }
        })
        .collect();
    let state_unit = match plant.states() {
        [first, rest @ ..] if rest.iter().all(|s| s.unit == first.unit) => first.unit.clone(),
        _ => String::new(),
    };
    let figure_context = crate::plot::FigureContext::from_spec(
        &loaded.spec,
        &format!("the `{}` plant", plant.name()),
        Some(
            k.exp
                .controller()
                .settings()
                .cost
                .outputs
                .first()
                .map_or(experiment::config::PAPER_REFERENCE, |o| o.reference),
        ),
        state_labels,
        &state_unit,
    );
    let mut figures = Vec::new();
    if !args.no_plots
        && let Some(ctx) = &figure_context
    {
        figures.extend(
            figures::write_closed_loop_figures(&dir, &k.outcome.trace, ctx)
                .map_err(CliError::usage)?,
        );
    }
    let all_ok = k.summary.all_satisfied();
    if let Some(l) = &l {
        text.push_str(&report::render_summary(&l.summary, "L-MPC"));
        if args.timing {
            text.push_str(&report::render_timing(&l.summary.timing));
        }
        if !args.no_plots
            && let Some(ctx) = &figure_context
        {
            figures.extend(
                figures::write_comparison_figures(&dir, &k.outcome.trace, &l.outcome.trace, ctx)
                    .map_err(CliError::usage)?,
            );
        }
        // The comparison is information: the exit status is the primary controller's.
    }
    output.record(&figures);
    finish_output(output, &dir, &mut text)?;
    let _ = writeln!(
        text,
        "wrote {} (trace, summary{})",
        dir.display(),
        if figures.is_empty() { "" } else { ", figures" }
    );
    out.write_all(text.as_bytes())
        .map_err(|e| io(Path::new("<stdout>"), e))?;
    Ok(if all_ok { Exit::Success } else { Exit::Failure })
}
