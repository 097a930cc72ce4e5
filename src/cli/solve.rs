//! `stlc solve SPEC --model MODEL --x0 ... [--horizon T]`: trajectory synthesis for a linear
//! model ([`crate::solve`]). Prints a summary; with `--out DIR` writes `trajectory.csv`,
//! `solution.json` and `trajectory.svg`; with `--emit lp|mps` prints the whole problem
//! instead of solving it. Exit code 0 when a trajectory is found and the monitor confirms it,
//! 1 for an infeasible problem, a solver limit or bad content, 2 for usage and I/O problems.

use std::io::Write;
use std::path::{Path, PathBuf};

use miette::Diagnostic;
use thiserror::Error;

use super::compile::Emit;
use super::mpc::check_options;
use super::spec_file::{LoadedSpec, load_spec};
use super::{CliError, Exit};
use crate::milp::print;
use crate::model::LinearModel;
use crate::mpc::{CostKind, CostSettings, Formulation, OpenLoopObjective};
use crate::solve::output::{SolutionReport, trajectory_csv};
use crate::solve::{self, Solution, SolveSettings, StartMethod};

/// `--cost`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CostArg {
    /// Sum of weighted squares, solved exactly (branch and bound over Clarabel QPs).
    Quadratic,
    /// Sum of weighted absolute values (a MILP).
    L1,
}

/// Arguments of `stlc solve`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file.
    pub spec: PathBuf,
    /// The linear model file (TOML or JSON, schema `stlc.model`).
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// The initial state, one value per model state, comma separated (`--x0 -2,3,0,0`:
    /// negative values need no `--`).
    #[arg(
        long,
        value_name = "X",
        value_delimiter = ',',
        num_args = 1,
        allow_hyphen_values = true,
        required = true,
        value_parser = super::mpc::parse_finite
    )]
    pub x0: Vec<f64>,
    /// Samples after the initial one (inputs `0 .. T-1`, trajectory `0 ..= T`, `end` = T);
    /// default: the spec's horizon (the furthest sample its requirements read).
    #[arg(long, value_name = "T")]
    pub horizon: Option<usize>,
    /// Minimise a cost subject to the spec instead of maximising robustness.
    #[arg(long, value_enum, conflicts_with = "soft")]
    pub cost: Option<CostArg>,
    /// Maximise robustness without requiring it to be non-negative: when the spec cannot
    /// hold, the least-violating trajectory (stlpy's `hard_constraint=False`); the exit code
    /// is then 1 with the trajectory still written.
    #[arg(long)]
    pub soft: bool,
    /// A cost weight `NAME=W` (an input, output or state; `NAME=W@REF` for a reference);
    /// repeatable. Default with `--cost`: weight 1 on every input.
    #[arg(long = "weight", value_name = "NAME=W[@REF]", requires = "cost")]
    pub weights: Vec<String>,
    /// A tracking term `NAME=REF[:W]` (weight 1 by default), as `stlc mpc --track` takes it;
    /// repeatable.
    #[arg(
        long = "track",
        value_name = "NAME=REF[:W]",
        allow_hyphen_values = true,
        requires = "cost"
    )]
    pub track: Vec<String>,
    /// An effort term `NAME=W`, as `stlc mpc --effort` takes it; repeatable.
    #[arg(long = "effort", value_name = "NAME=W", requires = "cost")]
    pub effort: Vec<String>,
    /// Override a spec parameter, e.g. `--param T=30` (in the param's declared unit).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Directory for `trajectory.csv`, `solution.json` and `trajectory.svg`.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the whole problem (dynamics, bounds, spec, objective) instead of solving it.
    #[arg(long, value_enum)]
    pub emit: Option<Emit>,
    /// Solver time limit, seconds.
    #[arg(long, value_name = "S", default_value_t = 600.0)]
    pub time_limit: f64,
    /// Relative MIP gap.
    #[arg(long, value_name = "GAP", default_value_t = solve::DEFAULT_MIP_GAP)]
    pub mip_gap: f64,
    /// How the dynamics are stated: state columns with one row per state and sample
    /// (`sparse`, stlpy's form), or every predicted signal as a dense expression in the inputs
    /// (`dense`, the MPC's form). Same optimum; `docs/benchmarks.md` compares them.
    #[arg(long, value_enum, default_value_t = Formulation::Sparse)]
    pub formulation: Formulation,
    /// How to look for a MIP start (robustness objective): `smooth` (gradient ascent on a
    /// smooth robustness, then the MILP with the inputs fixed, then with the binaries fixed)
    /// or `none`. A failed search solves without a start; `docs/benchmarks.md` measures it.
    #[arg(long, value_enum, default_value_t = StartMethod::Smooth)]
    pub start: StartMethod,
    /// HiGHS's random seed (default: HiGHS's): the branch and bound is chaotic, so
    /// benchmarks compare over seeds.
    #[arg(long, value_name = "N")]
    pub seed: Option<i32>,
}

/// `--soft` found the least-violating trajectory, and it violates the spec.
#[derive(Debug, Error, Diagnostic)]
#[error(
    "no trajectory satisfies the spec; the least-violating one misses `{requirement}` by {miss}"
)]
#[diagnostic(
    code(stlc::solve::violated),
    help(
        "the trajectory is written anyway (`--out`); a longer horizon, another initial state or wider ranges may make the spec feasible"
    )
)]
pub struct LeastViolation {
    /// The first violated requirement.
    pub requirement: String,
    /// By how much (minus its robustness).
    pub miss: f64,
    /// Its declaration.
    #[label("violated")]
    pub at: crate::span::Span,
}

/// A `--weight` that is not `NAME=W` or `NAME=W@REF`.
#[derive(Debug, Error, Diagnostic)]
#[error("`--weight {given}` is not `NAME=W` or `NAME=W@REF`")]
#[diagnostic(
    code(stlc::solve::bad_weight),
    help(
        "e.g. `--weight ax=1` or `--weight px=10@5` (weight 10 towards 5); `--track px=5:10` and `--effort ax=1` say the same in `stlc mpc`'s syntax"
    )
)]
pub struct BadWeight {
    /// The argument.
    pub given: String,
}

fn parse_weight(arg: &str) -> Option<(String, f64, Option<f64>)> {
    let (name, value) = arg.split_once('=')?;
    let (w, reference) = match value.split_once('@') {
        Some((w, r)) => (w, Some(r.trim().parse().ok()?)),
        None => (value, None),
    };
    Some((name.trim().to_owned(), w.trim().parse().ok()?, reference))
}

/// The cost of `--cost` and `--weight` over the spec's signals.
fn cost_settings(
    args: &Args,
    loaded: &LoadedSpec,
    kind: CostArg,
) -> Result<CostSettings, CliError> {
    let mut weights = Vec::new();
    for arg in &args.weights {
        let Some((signal, weight, reference)) = parse_weight(arg) else {
            return Err(CliError::usage(BadWeight { given: arg.clone() }));
        };
        weights.push(solve::Weight {
            signal,
            weight,
            reference,
        });
    }
    // `--track` and `--effort` are `stlc mpc`'s syntax for the same terms.
    for arg in &args.track {
        let t = super::mpc_signals::parse_track(arg)?;
        weights.push(solve::Weight {
            signal: t.signal,
            weight: t.weight,
            reference: Some(t.reference),
        });
    }
    for arg in &args.effort {
        let e = super::mpc_signals::parse_effort(arg)?;
        weights.push(solve::Weight {
            signal: e.input,
            weight: e.weight,
            reference: None,
        });
    }
    Ok(solve::weighted_cost(
        &loaded.spec,
        cost_kind(kind),
        // The exact quadratic is optimal to the same relative tolerance as the MIP gap.
        crate::mpc::Tolerance(args.mip_gap),
        &weights,
    ))
}

fn cost_kind(kind: CostArg) -> CostKind {
    match kind {
        CostArg::Quadratic => CostKind::Exact,
        CostArg::L1 => CostKind::L1,
    }
}

fn io(path: &Path, source: std::io::Error) -> CliError {
    CliError::usage(miette::Report::new(
        crate::experiment::ExperimentError::Io {
            path: path.display().to_string(),
            source,
        },
    ))
}

fn load_model(path: &Path) -> Result<LinearModel, CliError> {
    LinearModel::load(path).map_err(|e| {
        if e.is_io() {
            CliError::usage(e)
        } else {
            CliError::input(e)
        }
    })
}

/// Runs `stlc solve`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let loaded = load_spec(&args.spec, &check_options(&args.params, &[])?)?;
    let spec = &loaded.spec;
    let model = load_model(&args.model)?;
    let horizon = solve::resolve_horizon(spec, args.horizon).map_err(CliError::usage)?;
    let (objective, cost, label) = match args.cost {
        None if args.soft => (
            OpenLoopObjective::LeastViolation,
            CostSettings::default(),
            "least violation",
        ),
        None => (
            OpenLoopObjective::Robustness,
            CostSettings::default(),
            "robustness",
        ),
        Some(kind) => (
            OpenLoopObjective::Cost {
                min_robustness: solve::COST_MIN_ROBUSTNESS,
            },
            cost_settings(args, &loaded, kind)?,
            match kind {
                CostArg::Quadratic => "quadratic",
                CostArg::L1 => "l1",
            },
        ),
    };
    let defaults = SolveSettings::default();
    let settings = SolveSettings {
        horizon,
        objective,
        cost,
        disturbances: vec![0.0; model.signals().disturbances.len()],
        solver: crate::mpc::SolverSettings {
            time_limit_s: args.time_limit,
            mip_gap: args.mip_gap,
            backend: solve::backend_for(args.cost.map(cost_kind)),
            ..defaults.solver
        },
        formulation: args.formulation,
        start: args.start,
        seed: args.seed,
    };
    let core = |e: solve::SolveError| CliError::input(crate::diag::report(e, &loaded.source));
    let problem = solve::compile(spec, model, &args.x0, &settings).map_err(core)?;
    if let Some(emit) = args.emit {
        let title = args.spec.display().to_string();
        let model = problem.open_loop().model();
        let text = match emit {
            Emit::Lp => print::lp(model, &title),
            Emit::Mps => print::mps(model, &title),
            Emit::Listing => {
                let requirements: Vec<String> =
                    spec.requirements.iter().map(|r| r.name.clone()).collect();
                print::listing(
                    model,
                    &print::Provenance {
                        source: Some(&loaded.source),
                        requirements: &requirements,
                        title: &title,
                    },
                )
            }
        };
        out.write_all(text.as_bytes())
            .map_err(|e| io(Path::new("<stdout>"), e))?;
        return Ok(Exit::Success);
    }
    let solution = solve::solve_problem(problem).map_err(core)?;
    write_summary(out, &solution, horizon).map_err(|e| io(Path::new("<stdout>"), e))?;
    if let Some(dir) = &args.out {
        write_files(dir, args, spec, &solution, label, horizon)?;
    }
    solution
        .check(spec, &settings)
        .map_err(|e| CliError::input(crate::diag::report(e, &loaded.source)))?;
    if let Some(v) = solution.verdicts.iter().find(|v| !v.satisfied) {
        return Err(CliError::input(crate::diag::report(
            LeastViolation {
                requirement: v.name.clone(),
                miss: -v.robustness,
                at: spec
                    .requirements
                    .iter()
                    .find(|r| r.name == v.name)
                    .map(|r| r.span)
                    .unwrap_or_default(),
            },
            &loaded.source,
        )));
    }
    Ok(Exit::Success)
}

fn write_summary(out: &mut dyn Write, s: &Solution, horizon: usize) -> std::io::Result<()> {
    let st = &s.stats;
    writeln!(out, "status: {} (horizon {horizon})", s.status.label())?;
    if s.rho == Some(f64::INFINITY) {
        writeln!(
            out,
            "rho: +inf (every requirement holds vacuously: its window is empty)"
        )?;
    } else if let Some(rho) = s.rho {
        writeln!(out, "rho: {rho:.6}")?;
    } else if let Some(obj) = s.objective {
        writeln!(out, "objective: {obj:.6}")?;
    }
    for v in &s.verdicts {
        writeln!(
            out,
            "monitor: {} {} (robustness {:.6})",
            v.name,
            if v.satisfied { "satisfied" } else { "violated" },
            v.robustness
        )?;
    }
    writeln!(
        out,
        "size: {} binaries ({} in the standard encoding), {} columns, {} rows, {} nonzeros",
        st.binaries, st.predicate_samples, st.columns, st.rows, st.nonzeros
    )?;
    if let Some(start) = &s.start {
        match &start.outcome {
            Ok(found) => writeln!(out, "start: rho {:.6} in {:.3} s", found.rho, start.seconds)?,
            Err(why) => writeln!(out, "start: none ({why}) in {:.3} s", start.seconds)?,
        }
    }
    writeln!(
        out,
        "time: build {:.3} s, solve {:.3} s",
        st.build_s, st.solve_s
    )
}

fn write_files(
    dir: &Path,
    args: &Args,
    spec: &crate::hir::Spec,
    solution: &Solution,
    label: &str,
    horizon: usize,
) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let report = SolutionReport::new(
        solution,
        args.spec.display().to_string(),
        args.model.display().to_string(),
        label.to_owned(),
        horizon,
    );
    let json = serde_json::to_string_pretty(&report).unwrap_or_default();
    let path = dir.join("solution.json");
    std::fs::write(&path, json + "\n").map_err(|e| io(&path, e))?;
    if let Some(t) = &solution.trajectory {
        let path = dir.join("trajectory.csv");
        std::fs::write(&path, trajectory_csv(t)).map_err(|e| io(&path, e))?;
        let caption = format!(
            "{}: T = {horizon}, rho = {:.3}",
            args.spec.display(),
            solution.rho.or(solution.objective).unwrap_or(f64::NAN)
        );
        crate::solve::figure::write(&dir.join("trajectory"), spec, t, &caption)
            .map_err(CliError::usage)?;
    }
    Ok(())
}
