//! `stlc mpc`: arguments → [`crate::mpc::Experiment`] → closed loop, reports and figures.

use std::io::Write;
use std::path::PathBuf;

use super::{CliError, Exit};
use crate::mpc::{self, CostKind, ExperimentConfig, InfeasibilityPolicy};

/// Arguments of `stlc mpc`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file (e.g. `specs/warm_water.stl`).
    pub spec: PathBuf,
    /// Initial state: one temperature for every component, or a comma-separated list.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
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
    /// Settings shared with `stlc sweep`.
    #[command(flatten)]
    pub run: Box<RunArgs>,
}

/// The experiment options shared by `stlc mpc` and `stlc sweep`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A predictor file from `stlc fit` (Koopman or the linearized baseline); without it the
    /// default Koopman predictor is fitted in-process.
    #[arg(long)]
    pub predictor: Option<PathBuf>,
    /// The plant: a preset name (`reconstructed`, `table-a`) or a plant file.
    #[arg(long)]
    pub plant: Option<String>,
    /// Override a spec parameter, e.g. `--param t_start=300` (in the param's declared unit).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// An experiment config (TOML); flags override its values.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Time limit of one MILP solve, seconds.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Relative MIP gap of HiGHS.
    #[arg(long)]
    pub mip_gap: Option<f64>,
    /// What to do on an infeasible step.
    #[arg(long, value_enum)]
    pub policy: Option<InfeasibilityPolicy>,
    /// Tighten every output predicate by this margin (output unit, e.g. `0.05`).
    #[arg(long)]
    pub margin: Option<f64>,
    /// The cost: the exact quadratic J (outer approximation) or its l1 form.
    #[arg(long, value_enum)]
    pub cost: Option<CostKind>,
}

impl RunArgs {
    /// The experiment config: the file (or the paper's defaults) with the flags applied.
    pub fn config(&self) -> Result<ExperimentConfig, CliError> {
        let mut c = match &self.config {
            Some(p) => ExperimentConfig::load(p).map_err(CliError::input)?,
            None => ExperimentConfig::default(),
        };
        if let Some(p) = &self.predictor {
            c.predictor.file = Some(p.display().to_string());
        }
        if let Some(p) = &self.plant {
            c.plant.name.clone_from(p);
        }
        if let Some(v) = self.time_limit {
            c.solver.time_limit_s = v;
        }
        if let Some(v) = self.mip_gap {
            c.solver.mip_gap = v;
        }
        if let Some(v) = self.policy {
            c.mpc.policy = v;
        }
        if let Some(v) = self.margin {
            c.mpc.margin = v;
        }
        if let Some(v) = self.cost {
            c.mpc.cost = v;
        }
        c.validate().map_err(CliError::input)?;
        Ok(c)
    }
}

impl Args {
    /// The experiment config with every flag applied.
    pub fn config(&self) -> Result<ExperimentConfig, CliError> {
        let mut c = self.run.config()?;
        if let Some(x0) = &self.x0 {
            c.plant.x0 = match x0.as_slice() {
                [v] => mpc::config::InitialState::Uniform(*v),
                v => mpc::config::InitialState::PerComponent(v.to_vec()),
            };
        }
        Ok(c)
    }
}

/// Runs `stlc mpc`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let _ = (args, out);
    Err(super::not_yet("mpc"))
}
