//! `stlc sweep`: arguments → the feasibility grid (the paper's Table 2) → `table2.csv`,
//! `table2.json` and the tables beside the paper's.

use crate::experiment::output::OutputDir;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::mpc::{RunArgs, check_options, default_out, experiment_error};
use super::spec_file::load_spec;
use super::{CliError, Exit};
use crate::check::CheckOptions;
use crate::experiment::config::InitialState;
use crate::experiment::setup::{self, PredictorChoice};
use crate::experiment::sweep::run_sweep;
use crate::experiment::table::{self, Criterion, PAPER_T_START, PAPER_X0, SweepCell};
use crate::experiment::{Experiment, ExperimentError, InfeasibilityPolicy};

/// Arguments of `stlc sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file (e.g. `specs/warm_water.stl`).
    pub spec: PathBuf,
    /// Output directory (default `out/<spec-name>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also sweep the linearized-model MPC (L-MPC).
    #[arg(long)]
    pub compare_linear: bool,
    /// Initial temperatures (every component), comma-separated (`--x0-grid -5,10`: negative
    /// values need no `--`) [default: the paper's 5,10,15,20,25,30,35].
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 1,
        allow_hyphen_values = true,
        value_parser = super::mpc::parse_finite,
        default_values_t = PAPER_X0.to_vec(),
        hide_default_value = true
    )]
    pub x0_grid: Vec<f64>,
    /// The swept parameter of the spec.
    #[arg(long, default_value = "t_start")]
    pub grid_param: String,
    /// Values of the swept parameter (in its declared unit), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = PAPER_T_START.to_vec())]
    pub grid_values: Vec<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Settings shared with `stlc mpc` (the policy is always `soften` here).
    #[command(flatten)]
    pub run: Box<RunArgs>,
}

/// `table2.json`: the cells and the agreement with the paper.
#[derive(Serialize)]
struct TableFile<'a> {
    controller: &'a str,
    predictor: &'a str,
    parameter: &'a str,
    cells: &'a [SweepCell],
    agreement: Vec<Agreement>,
    total_s: f64,
}

#[derive(Serialize)]
struct Agreement {
    criterion: &'static str,
    agree: usize,
    of: usize,
}

fn io(path: &Path, source: std::io::Error) -> CliError {
    CliError::usage(ExperimentError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn csv_error(path: &Path, source: csv::Error) -> CliError {
    CliError::usage(ExperimentError::Csv {
        path: path.display().to_string(),
        source,
    })
}

fn write_tables(
    dir: &mut OutputDir,
    suffix: &str,
    controller: &str,
    predictor: &str,
    parameter: &str,
    cells: &[SweepCell],
    total_s: f64,
) -> Result<(), CliError> {
    let csv_path = dir.file(&format!("table2{suffix}.csv"));
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| csv_error(&csv_path, e))?;
    w.write_record([
        "x0",
        parameter,
        "k0_feasible",
        "loop_feasible",
        "plant_satisfied",
    ])
    .map_err(|e| csv_error(&csv_path, e))?;
    for c in cells {
        w.write_record([
            c.x0.to_string(),
            c.param.to_string(),
            u8::from(c.k0_feasible).to_string(),
            u8::from(c.loop_feasible).to_string(),
            u8::from(c.plant_satisfied).to_string(),
        ])
        .map_err(|e| csv_error(&csv_path, e))?;
    }
    w.flush().map_err(|e| io(&csv_path, e))?;
    let agreement = [
        Criterion::K0Feasible,
        Criterion::LoopFeasible,
        Criterion::PlantSatisfied,
    ]
    .into_iter()
    .map(|c| {
        let (agree, of) = table::agreement(cells, c);
        Agreement {
            criterion: c.name(),
            agree,
            of,
        }
    })
    .collect();
    let json_path = dir.file(&format!("table2{suffix}.json"));
    let text = serde_json::to_string_pretty(&TableFile {
        controller,
        predictor,
        parameter,
        cells,
        agreement,
        total_s,
    })
    .map_err(|source| {
        CliError::usage(ExperimentError::Json {
            path: json_path.display().to_string(),
            source,
        })
    })?;
    std::fs::write(&json_path, text + "\n").map_err(|e| io(&json_path, e))
}

/// Compiles one experiment per parameter value.
fn experiments(
    args: &Args,
    choice: &PredictorChoice,
) -> Result<(Vec<(f64, Experiment)>, String), CliError> {
    let mut config = args.run.config()?;
    config.mpc.settings.policy = InfeasibilityPolicy::Soften;
    let base = check_options(&args.run.params, &args.run.allow)?;
    let plant = setup::load_plant(&config).map_err(|e| experiment_error(e, None))?;
    let first = load_spec(&args.spec, &base)?;
    if !first.spec.params.iter().any(|p| p.name == args.grid_param) {
        return Err(CliError::input(miette::miette!(
            help = format!(
                "declare it with `param {} = ...;` or pick another with `--grid-param`",
                args.grid_param
            ),
            "the spec has no parameter `{}`",
            args.grid_param
        )));
    }
    let (predictor, label) = setup::predictor_for(choice, &plant, &config, first.spec.period_s)
        .map_err(|e| experiment_error(e, None))?;
    let mut config = config.clone();
    setup::resolve_margin(&mut config, &predictor).map_err(|e| experiment_error(e, None))?;
    let mut out = Vec::new();
    for &v in &args.grid_values {
        let mut params = base.params.clone();
        params.retain(|(n, _)| *n != args.grid_param);
        params.push((args.grid_param.clone(), v));
        let loaded = load_spec(
            &args.spec,
            &CheckOptions {
                params,
                allow: base.allow.clone(),
                end_s: None,
            },
        )?;
        let exp = Experiment::new(&loaded.spec, plant.clone(), &predictor, config.clone())
            .map_err(|e| experiment_error(e, Some(&loaded.source)))?;
        out.push((v, exp));
    }
    Ok((out, label))
}

/// Runs `stlc sweep`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let dir = args.out.clone().unwrap_or_else(|| default_out(&args.spec));
    // Created at the first table: a sweep that fails first leaves no directory behind.
    let mut output: Option<OutputDir> = None;
    let mut controllers = vec![("K-MPC", PredictorChoice::Configured, "")];
    if args.compare_linear {
        controllers.push(("L-MPC", PredictorChoice::Linearized, "_linear"));
    }
    let started = Instant::now();
    let mut text = String::new();
    for (name, choice, suffix) in &controllers {
        let t0 = Instant::now();
        let (exps, label) = experiments(args, choice)?;
        // Each grid value is checked as `stlc mpc --x0` checks it: inside the plant's ranges.
        // INVARIANT: a sweep's experiments simulate a plant (`Experiment::new`).
        for plant in exps.iter().filter_map(|(_, exp)| exp.plant()) {
            for &x0 in &args.x0_grid {
                InitialState::Uniform(x0)
                    .resolve_for(plant)
                    .map_err(|e| experiment_error(e, None))?;
            }
        }
        let n = exps.len() * args.x0_grid.len();
        let bar = if args.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(u64::try_from(n).unwrap_or(u64::MAX))
        };
        if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} cells") {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(*name);
        let cells = run_sweep(&exps, &args.x0_grid, &|| bar.inc(1))
            .map_err(|e| experiment_error(e, None))?;
        bar.finish_and_clear();
        let total_s = t0.elapsed().as_secs_f64();
        let output = match &mut output {
            Some(output) => output,
            None => output.insert(OutputDir::create(&dir).map_err(|e| experiment_error(e, None))?),
        };
        write_tables(
            output,
            suffix,
            name,
            &label,
            &args.grid_param,
            &cells,
            total_s,
        )?;
        text.push_str(&format!("{name}: {label}\n"));
        for c in [
            Criterion::K0Feasible,
            Criterion::LoopFeasible,
            Criterion::PlantSatisfied,
        ] {
            text.push_str(&table::render_side_by_side(
                &cells,
                c,
                &args.grid_param,
                name,
            ));
            text.push('\n');
        }
        text.push_str(&format!("{name}: {n} cells in {:.2} s\n\n", total_s));
    }
    if let Some(output) = output {
        super::mpc::finish_output(output, &dir, &mut text)?;
    }
    text.push_str(&format!(
        "sweep total {:.2} s; wrote {}\n",
        started.elapsed().as_secs_f64(),
        dir.display()
    ));
    out.write_all(text.as_bytes())
        .map_err(|e| io(Path::new("<stdout>"), e))?;
    Ok(Exit::Success)
}
