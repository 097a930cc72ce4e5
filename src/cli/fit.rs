//! `stlc fit`: a plant (and optionally a data file) → a predictor file (EDMD or the
//! linearized baseline), with the fit diagnostics and validation printed.

use std::io::Write;
use std::path::PathBuf;

use super::{CliError, Exit};
use crate::koopman::{
    self, DEFAULT_OPERATING_OUTPUT, DataSource, Dictionary, FitOptions, Nominal, PAPER_PERIOD_S,
    PAPER_SAMPLES, PAPER_W0, Predictor, Sampling, VALIDATION_SEED_OFFSET,
};
use crate::plant::DEFAULT_PRESET;

/// Arguments of `stlc fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A preset (`reconstructed`, `table-a`) or a plant file (TOML).
    #[arg(long, default_value = DEFAULT_PRESET)]
    pub plant: String,
    /// Transitions to fit instead of generated data: CSV with header
    /// `x1_0..x6_0,u,x1_1..x6_1[,w]`.
    #[arg(long, conflicts_with = "linearize")]
    pub data: Option<PathBuf>,
    /// Number of generated transitions.
    #[arg(long, default_value_t = PAPER_SAMPLES)]
    pub samples: usize,
    /// Seed of the generated data (the validation uses a seed derived from it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Observables: `paper` (the 16 of eq. 9), `degree:N` (all monomials up to degree N) or
    /// a file with one monomial per line.
    #[arg(long, default_value = "paper")]
    pub dictionary: String,
    /// Build the linearized baseline (Jacobian at an equilibrium, ZOH) instead of EDMD.
    #[arg(long)]
    pub linearize: bool,
    /// With `--linearize`: the nominal input (kW); default: the input whose equilibrium
    /// output is `--y-nominal`.
    #[arg(long, requires = "linearize", conflicts_with = "y_nominal")]
    pub u_nominal: Option<f64>,
    /// With `--linearize`: the steady output of the operating point (degC).
    #[arg(long, requires = "linearize")]
    pub y_nominal: Option<f64>,
    /// The ambient temperature of the data and the operating point (degC).
    #[arg(long, default_value_t = PAPER_W0)]
    pub w0: f64,
    /// Skip the held-out validation.
    #[arg(long)]
    pub no_validate: bool,
    /// Where to write the predictor (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

fn report(out: &mut dyn Write, p: &Predictor, path: &std::path::Path) -> std::io::Result<()> {
    writeln!(
        out,
        "{} predictor of `{}`: {} observables, period {} s -> {}",
        match p.kind {
            koopman::PredictorKind::Edmd => "EDMD",
            koopman::PredictorKind::Linearized => "linearized",
        },
        p.fit.plant,
        p.dim(),
        p.period_s(),
        path.display()
    )?;
    if let Some(op) = &p.fit.operating_point {
        writeln!(
            out,
            "operating point: u = {:.6}, w = {}, y = {:.6} ({})",
            op.u, op.w, op.y, op.choice
        )?;
    }
    for (name, c) in [
        ("[X_lift; u; w]", &p.fit.dynamics),
        ("X_lift", &p.fit.output),
    ] {
        if let Some(c) = c {
            writeln!(
                out,
                "{name}: rank {}/{} (tolerance {:.3e}), condition {:.3e} row-scaled, {:.3e} raw",
                c.rank, c.rows, c.rank_tolerance, c.condition_scaled, c.condition_raw
            )?;
        }
    }
    if let Some(r) = p.fit.state_residual_rms {
        writeln!(out, "state reconstruction residual (rms): {r:.3e}")?;
    }
    if p.fit.constant_disturbance {
        writeln!(
            out,
            "note: the disturbance is constant in the data, so b_d w acts as a bias fitted at that value"
        )?;
    }
    if let Some(v) = &p.fit.validation {
        writeln!(
            out,
            "validation ({} held-out trajectories of {} periods): output error 1 step rms {:.4} max {:.4}; {} steps rms {:.4} max {:.4} ({})",
            v.trajectories,
            v.steps,
            v.one_step_rms,
            v.one_step_max,
            v.horizon,
            v.horizon_rms,
            v.horizon_max,
            p.output_map().unit
        )?;
    }
    Ok(())
}

/// Runs `stlc fit`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let plant = super::load_plant(&args.plant)?;
    let mut sampling = Sampling::paper(args.samples, args.seed);
    sampling.w0 = args.w0;
    let validation = (!args.no_validate).then(|| {
        (
            sampling.clone(),
            args.seed.wrapping_add(VALIDATION_SEED_OFFSET),
        )
    });
    let predictor = if args.linearize {
        let nominal = match args.u_nominal {
            Some(u) => Nominal::Input(u),
            None => Nominal::Output(args.y_nominal.unwrap_or(DEFAULT_OPERATING_OUTPUT)),
        };
        koopman::fit_linearized(&plant, nominal, args.w0, PAPER_PERIOD_S, validation)
            .map_err(CliError::input)?
    } else {
        let names: Vec<String> = plant.states().iter().map(|s| s.name.clone()).collect();
        let dictionary =
            Dictionary::from_spec(&args.dictionary, &names).map_err(CliError::input)?;
        let data = match &args.data {
            Some(path) => DataSource::Given {
                data: koopman::read_csv_from(
                    super::spec_file::open_regular_file(path)?,
                    &path.display().to_string(),
                    &plant,
                    args.w0,
                )
                .map_err(CliError::input)?,
                file: path.display().to_string(),
            },
            None => DataSource::Generate(sampling),
        };
        koopman::fit(
            &plant,
            &FitOptions {
                dictionary,
                data,
                validation,
            },
        )
        .map_err(CliError::input)?
    };
    predictor.save(&args.out).map_err(CliError::usage)?;
    report(out, &predictor, &args.out)
        .map_err(|e| CliError::usage(miette::miette!("cannot write the report: {e}")))?;
    Ok(Exit::Success)
}
