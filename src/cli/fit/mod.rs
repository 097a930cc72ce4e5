//! `stlc fit`: a plant (and optionally a data file) → a predictor file (EDMD or the
//! linearized baseline), with the fit diagnostics and validation printed.

use std::io::{Read, Write};
use std::path::PathBuf;

mod report;

use report::{Phase, Timings, report, report_ridge};

use super::{CliError, Exit};
use crate::koopman::{
    self, DEFAULT_EPISODE_LENGTH, DEFAULT_EPISODES, DEFAULT_HOLD, DEFAULT_HOLDOUT,
    DEFAULT_OPERATING_OUTPUT, DataSource, DesignOptions, Dictionary, EpisodeDesign, Excitation,
    FitOptions, LogOptions, Nominal, PAPER_PERIOD_S, PAPER_SAMPLES, PAPER_W0, Predictor, Sampling,
    VALIDATION_SEED_OFFSET,
};
use crate::plant::DEFAULT_PRESET;

/// The dictionary of a plant that is not the paper's when `--dictionary` is not given:
/// every monomial up to degree 2 (the states and their products).
pub const DEFAULT_DICTIONARY: &str = "degree:2";
/// The excitation of a plant that is not the paper's when `--excitation` is not given:
/// random levels held a few periods cover both the range and the slow modes.
pub const DEFAULT_EXCITATION: Excitation = Excitation::Steps;

/// `--excitation`: the paper's independent draws, or a design over the declared ranges.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExcitationArg {
    /// [`Sampling::paper`].
    Paper,
    /// Episodes of this design.
    Design(Excitation),
}

fn parse_excitation(text: &str) -> Result<ExcitationArg, String> {
    if text == "paper" {
        return Ok(ExcitationArg::Paper);
    }
    text.parse().map(ExcitationArg::Design)
}

/// `--range NAME=LO,HI`.
fn parse_range(text: &str) -> Result<(String, [f64; 2]), String> {
    let bad = || format!("`{text}` is not `NAME=LO,HI` with numbers LO <= HI");
    let (name, range) = text.split_once('=').ok_or_else(bad)?;
    let (lo, hi) = range.split_once(',').ok_or_else(bad)?;
    let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) || name.trim().is_empty() {
        return Err(bad());
    }
    Ok((name.trim().to_owned(), [lo, hi]))
}

/// `--ridge`: a value, or `auto` (chosen by validation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RidgeArg {
    /// This parameter.
    Value(f64),
    /// The candidate with the smallest validation error ([`koopman::RIDGE_CANDIDATES`]).
    Auto,
}

fn parse_ridge(text: &str) -> Result<RidgeArg, String> {
    if text == "auto" {
        return Ok(RidgeArg::Auto);
    }
    text.parse()
        .map(RidgeArg::Value)
        .map_err(|_| format!("`{text}` is not a number nor `auto`"))
}

impl Args {
    /// The fixed ridge parameter (none for `auto`, which chooses its own).
    fn ridge_value(&self) -> Option<f64> {
        match self.ridge {
            Some(RidgeArg::Value(v)) => Some(v),
            Some(RidgeArg::Auto) | None => None,
        }
    }
}

/// `--u-nominal`: one number (a plant with one input), or every input by name.
#[derive(Clone, Debug, PartialEq)]
pub enum InputNominal {
    /// `--u-nominal 24`.
    One(f64),
    /// `--u-nominal v1=3,v2=3`, in the order given.
    Named(Vec<(String, f64)>),
}

fn parse_u_nominal(text: &str) -> Result<InputNominal, String> {
    if let Ok(u) = text.trim().parse::<f64>() {
        return Ok(InputNominal::One(u));
    }
    let bad = || format!("`{text}` is not a number nor `NAME=VALUE,..` with numbers");
    text.split(',')
        .map(|pair| {
            let (name, value) = pair.split_once('=').ok_or_else(bad)?;
            let value: f64 = value.trim().parse().map_err(|_| bad())?;
            (!name.trim().is_empty())
                .then(|| (name.trim().to_owned(), value))
                .ok_or_else(bad)
        })
        .collect::<Result<Vec<_>, _>>()
        .map(InputNominal::Named)
}

/// `--holdout`: a share in (0, 1).
fn parse_share(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v > 0.0 && v < 1.0 => Ok(v),
        _ => Err(format!(
            "`{text}` is not a share between 0 and 1 (exclusive)"
        )),
    }
}

/// Arguments of `stlc fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A preset (`reconstructed`, `table-a`, `calibrated`) or a plant file (TOML).
    #[arg(long, default_value = DEFAULT_PRESET)]
    pub plant: String,
    /// Data to fit instead of generated data: a log (CSV with one column per state, input and
    /// disturbance, named like the plant's, and optional `time` and `episode` columns), or
    /// the older transition CSV `x1_0,..,u,x1_1,..[,w]`.
    #[arg(long, conflicts_with = "linearize")]
    pub data: Option<PathBuf>,
    /// How to excite the plant: `paper` (the paper's independent draws; the default for the
    /// warm-water presets), or episodes over the declared ranges: `uniform`, `prbs`, `steps`
    /// (the default for other plants) or `multisine`.
    #[arg(long, value_parser = parse_excitation)]
    pub excitation: Option<ExcitationArg>,
    /// Number of generated transitions (`--excitation paper`).
    #[arg(long, default_value_t = PAPER_SAMPLES)]
    pub samples: usize,
    /// Number of generated episodes (designed excitation).
    #[arg(long, default_value_t = DEFAULT_EPISODES)]
    pub episodes: usize,
    /// Transitions per generated episode.
    #[arg(long, default_value_t = DEFAULT_EPISODE_LENGTH)]
    pub episode_length: usize,
    /// Periods a `prbs` or `steps` level is held.
    #[arg(long, default_value_t = DEFAULT_HOLD)]
    pub hold: usize,
    /// The range a signal (state, input or disturbance) is drawn in, `NAME=LO,HI`, instead of
    /// the plant file's `range` (repeatable).
    #[arg(long = "range", value_parser = parse_range, allow_negative_numbers = true)]
    pub ranges: Vec<(String, [f64; 2])>,
    /// Seed of the generated data (the validation uses a seed derived from it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The sampling period of the predictor, a time with its unit (`60 s`, `10 min`); it must
    /// be the spec's period to control with it. Default: the log's `time` step with `--data`,
    /// else 60 s (the paper's).
    #[arg(long, value_parser = super::simulate::parse_seconds)]
    pub period: Option<f64>,
    /// Observables: `paper` (the 16 of the paper's eq. 9; the default for the warm-water
    /// presets), `degree:N` (every monomial up to degree N; `degree:2` is the default for
    /// other plants) or a file with one monomial per line; each optionally followed by
    /// `+tps:K` or `+gauss:K`, K radial basis functions (thin-plate spline or Gaussian) with
    /// centres by k-means++ on the training states (`tps:K` alone: the states and K), and/or
    /// `+delay:D` (every state and input 1..D periods back) or `+delay:D:a,b` (the named ones;
    /// the controller keeps the past such a predictor lifts with).
    #[arg(long)]
    pub dictionary: Option<String>,
    /// Ridge (Tikhonov) parameter of the dynamics regression, relative to the scaled
    /// regressors (0: plain least squares), or `auto`: the one of 0 and 1e-12 .. 1e-2 (by
    /// decades) with the smallest validation error.
    #[arg(long, value_parser = parse_ridge)]
    pub ridge: Option<RidgeArg>,
    /// The share of episodes held out for validation (episode data and logs).
    #[arg(long, default_value_t = DEFAULT_HOLDOUT, value_parser = parse_share)]
    pub holdout: f64,
    /// Build the linearized baseline (Jacobian at an equilibrium, ZOH) instead of EDMD.
    #[arg(long)]
    pub linearize: bool,
    /// With `--linearize`: the nominal input, in the input's unit; default: the input whose
    /// equilibrium output is `--y-nominal`. A plant with several inputs needs every one by
    /// name, `--u-nominal v1=3,v2=3` (its disturbances at `--w0`, default 0 within their
    /// ranges).
    #[arg(
        long,
        requires = "linearize",
        conflicts_with = "y_nominal",
        allow_negative_numbers = true,
        value_parser = parse_u_nominal
    )]
    pub u_nominal: Option<InputNominal>,
    /// With `--linearize`: the steady output of the operating point, in the output's unit
    /// (default 40, the paper's reference temperature).
    #[arg(long, requires = "linearize", allow_negative_numbers = true)]
    pub y_nominal: Option<f64>,
    /// Every disturbance held at this value (the paper's sampling and the operating point:
    /// default 10, the paper's ambient temperature; designed episodes: default a value per
    /// episode drawn in the declared range).
    #[arg(long, allow_negative_numbers = true)]
    pub w0: Option<f64>,
    /// Fit from a log of these signals alone (states or outputs of the plant, comma-separated,
    /// e.g. `--measured y`), not of the whole state: the predictor's measured signals are
    /// these, lifted with the dictionary over them (`degree:1+delay:3`: output-only K-MPC).
    /// Needs `--data`, whose columns are these signals, the inputs and optionally the
    /// disturbances (one the log does not record is unmeasured and left out).
    #[arg(long, value_delimiter = ',', conflicts_with = "linearize")]
    pub measured: Vec<String>,
    /// Skip the validation.
    #[arg(long)]
    pub no_validate: bool,
    /// Radial basis centres instead of k-means: a CSV file with a header naming each fitted
    /// state once and one row per centre of the dictionary's `tps:K` or `gauss:K`, in the
    /// states' units.
    #[arg(long, value_name = "FILE")]
    pub centres: Option<PathBuf>,
    /// Print how long reading (or generating) the data, fitting (validation included) and
    /// writing took, on stderr.
    #[arg(long)]
    pub timings: bool,
    /// Where to write the predictor (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

/// The bytes of the data file at `path`, and its name as shown in errors.
fn read_bytes(path: &std::path::Path) -> Result<(Vec<u8>, String), CliError> {
    let mut bytes = Vec::new();
    super::spec_file::open_regular_file(path)?
        .read_to_end(&mut bytes)
        .map_err(|source| {
            CliError::usage(koopman::KoopmanError::Io {
                path: path.display().to_string(),
                source,
            })
        })?;
    Ok((bytes, path.display().to_string()))
}

/// `stlc fit --measured ..`: a predictor over the measured signals of a log, fitted and
/// validated on its held-out episodes.
fn fit_measured(
    args: &Args,
    plant: &crate::plant::Plant,
    timings: &mut Timings,
) -> Result<(Predictor, Vec<koopman::RidgeTrial>), CliError> {
    let Some(path) = &args.data else {
        return Err(CliError::input(koopman::KoopmanError::from(
            koopman::DataError::MeasuredNeedsData,
        )));
    };
    let (bytes, shown) = read_bytes(path)?;
    let first_line = bytes.split(|b| *b == b'\n').next().unwrap_or_default();
    let columns: Vec<String> = String::from_utf8_lossy(first_line)
        .split(',')
        .map(|s| s.trim().to_owned())
        .collect();
    let signature =
        koopman::measured_signature(plant, &args.measured, &columns).map_err(CliError::input)?;
    let names = signature.names();
    let spec = args.dictionary.as_deref().unwrap_or(DEFAULT_DICTIONARY);
    let mut dictionary = Dictionary::from_spec_signals(spec, &names.states, &names.inputs)
        .map_err(CliError::input)?;
    configure_rbf(args, &mut dictionary, &names.states)?;
    let log = koopman::read_log_from(
        bytes.as_slice(),
        &shown,
        &names,
        &LogOptions {
            period_s: args.period,
            default_w: None,
        },
    )
    .map_err(CliError::input)?;
    let holdout =
        (!args.no_validate && log.data.episodes() < log.data.len()).then_some(args.holdout);
    timings.lap(Phase::Data);
    let data = DataSource::Given {
        data: log.data,
        file: shown,
        period_s: log.period_s.or(args.period).unwrap_or(PAPER_PERIOD_S),
    };
    let opts = FitOptions {
        dictionary,
        data,
        validation: None,
        holdout,
        ridge: args.ridge_value(),
    };
    if args.ridge == Some(RidgeArg::Auto) {
        let (p, trials) =
            koopman::fit_measured_choosing_ridge(&signature, &opts, &koopman::RIDGE_CANDIDATES)
                .map_err(CliError::input)?;
        return Ok((p, trials));
    }
    koopman::fit_measured(signature, &opts)
        .map(|p| (p, Vec::new()))
        .map_err(CliError::input)
}

/// The radial basis part of `dictionary` as the arguments ask: placed on the data with the
/// seed `--seed`, or around the centres of `--centres` (over the fitted `states`).
fn configure_rbf(
    args: &Args,
    dictionary: &mut Dictionary,
    states: &[String],
) -> Result<(), CliError> {
    let Some(path) = &args.centres else {
        if let Some(rbf) = &mut dictionary.rbf {
            rbf.seed = args.seed;
        }
        return Ok(());
    };
    let shown = path.display().to_string();
    let Some(rbf) = &mut dictionary.rbf else {
        return Err(CliError::input(koopman::KoopmanError::from(
            koopman::DataError::CentresWithoutRbf { path: shown },
        )));
    };
    let centres = koopman::read_centres(path, states).map_err(|e| {
        if e.is_io() {
            CliError::usage(e)
        } else {
            CliError::input(e)
        }
    })?;
    if centres.len() != rbf.count {
        return Err(CliError::input(koopman::KoopmanError::from(
            koopman::DataError::CentresCount {
                path: shown,
                got: centres.len(),
                want: rbf.count,
            },
        )));
    }
    *rbf = koopman::Rbf::around(rbf.kind, centres);
    Ok(())
}

/// The nominal inputs `--u-nominal` gives, in the plant's order: one number for a plant with
/// one input, else every input by name, once.
fn nominal_inputs(given: &InputNominal, plant: &crate::plant::Plant) -> Result<Vec<f64>, CliError> {
    let inputs = plant.inputs();
    let error = |shown: String| {
        CliError::input(koopman::KoopmanError::NominalInputs {
            given: shown,
            expected: inputs
                .iter()
                .map(|v| format!("`{}`", v.name))
                .collect::<Vec<_>>()
                .join(", "),
            example: inputs
                .iter()
                .map(|v| {
                    let mid = v.range.map_or(0.0, |[lo, hi]| 0.5 * (lo + hi));
                    format!("{}={mid}", v.name)
                })
                .collect::<Vec<_>>()
                .join(","),
        })
    };
    match given {
        InputNominal::One(u) if inputs.len() == 1 => Ok(vec![*u]),
        InputNominal::One(u) => Err(error(u.to_string())),
        InputNominal::Named(pairs) => {
            let shown = pairs
                .iter()
                .map(|(n, v)| format!("{n}={v}"))
                .collect::<Vec<_>>()
                .join(",");
            let unique = pairs
                .iter()
                .enumerate()
                .all(|(i, (n, _))| pairs.iter().skip(i + 1).all(|(o, _)| o != n));
            if pairs.len() != inputs.len() || !unique {
                return Err(error(shown));
            }
            inputs
                .iter()
                .map(|v| {
                    pairs
                        .iter()
                        .find(|(n, _)| *n == v.name)
                        .map(|(_, value)| *value)
                        .ok_or_else(|| error(shown.clone()))
                })
                .collect()
        }
    }
}

/// `stlc fit --linearize` for a plant with several inputs or disturbances: at the
/// equilibrium for `--u-nominal` (every input by name), each disturbance at `--w0` or else
/// at 0 within its declared range. Not validated (the paper's held-out draws are for the
/// paper's plant).
fn linearize_signals(args: &Args, plant: &crate::plant::Plant) -> Result<Predictor, CliError> {
    let Some(given) = &args.u_nominal else {
        return Err(CliError::input(koopman::KoopmanError::LinearizeSignals {
            inputs: plant.inputs().len(),
            disturbances: plant.disturbances().len(),
        }));
    };
    let u = nominal_inputs(given, plant)?;
    let w: Vec<f64> = plant
        .disturbances()
        .iter()
        .map(|d| {
            let w = args.w0.unwrap_or(0.0);
            d.range.map_or(w, |[lo, hi]| {
                if args.w0.is_some() {
                    w
                } else {
                    w.clamp(lo, hi)
                }
            })
        })
        .collect();
    koopman::linearize_signals(plant, &u, &w, args.period.unwrap_or(PAPER_PERIOD_S))
        .map_err(CliError::input)
}

/// The training data `args` ask for.
fn data_source(
    args: &Args,
    plant: &crate::plant::Plant,
    paper: bool,
    period_s: f64,
) -> Result<DataSource, CliError> {
    if let Some(path) = &args.data {
        let (bytes, shown) = read_bytes(path)?;
        let log = koopman::read_data_from(
            &bytes,
            &shown,
            plant,
            &LogOptions {
                period_s: args.period,
                default_w: args.w0.or(paper.then_some(PAPER_W0)),
            },
        )
        .map_err(CliError::input)?;
        return Ok(DataSource::Given {
            data: log.data,
            file: shown,
            period_s: log.period_s.unwrap_or(period_s),
        });
    }
    let excitation = match args.excitation {
        Some(ExcitationArg::Paper) => None,
        Some(ExcitationArg::Design(e)) => Some(e),
        None if paper => None,
        None => Some(DEFAULT_EXCITATION),
    };
    Ok(match excitation {
        None => {
            let mut sampling = Sampling::paper(args.samples, args.seed);
            sampling.w0 = args.w0.unwrap_or(PAPER_W0);
            sampling.period_s = period_s;
            DataSource::Generate(sampling)
        }
        Some(excitation) => {
            let mut opts = DesignOptions::new(excitation, args.seed, period_s);
            opts.episodes = args.episodes;
            opts.length = args.episode_length;
            opts.hold = args.hold;
            opts.ranges.clone_from(&args.ranges);
            opts.constant_disturbance = args.w0;
            DataSource::Episodes(EpisodeDesign::for_plant(plant, &opts).map_err(CliError::input)?)
        }
    })
}

/// Runs `stlc fit`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let mut timings = Timings::start();
    // The fit's passes run on rayon's global pool, whose threads start on its first use:
    // started here, they come up while the data are read rather than inside the fit's first
    // pass.
    rayon::spawn(|| {});
    let plant = super::load_plant(&args.plant)?;
    let paper = koopman::is_paper_plant(&plant);
    let period_s = args.period.unwrap_or(PAPER_PERIOD_S);
    let w0 = args.w0.unwrap_or(PAPER_W0);
    let paper_validation = |samples: usize| {
        let mut sampling = Sampling::paper(samples, args.seed);
        sampling.w0 = w0;
        sampling.period_s = period_s;
        (!args.no_validate).then(|| (sampling, args.seed.wrapping_add(VALIDATION_SEED_OFFSET)))
    };
    let single = plant.inputs().len() == 1 && plant.disturbances().len() == 1;
    let (predictor, trials) = if args.linearize && !single {
        (linearize_signals(args, &plant)?, Vec::new())
    } else if args.linearize {
        let nominal = match &args.u_nominal {
            Some(InputNominal::One(u)) => Nominal::Input(*u),
            Some(named @ InputNominal::Named(_)) => Nominal::Input(
                nominal_inputs(named, &plant)?
                    .first()
                    .copied()
                    .unwrap_or(0.0),
            ),
            None => Nominal::Output(args.y_nominal.unwrap_or(DEFAULT_OPERATING_OUTPUT)),
        };
        let p = koopman::fit_linearized(
            &plant,
            nominal,
            w0,
            period_s,
            paper_validation(args.samples),
        )
        .map_err(CliError::input)?;
        (p, Vec::new())
    } else if !args.measured.is_empty() {
        fit_measured(args, &plant, &mut timings)?
    } else {
        let names: Vec<String> = plant.states().iter().map(|s| s.name.clone()).collect();
        let spec =
            args.dictionary
                .as_deref()
                .unwrap_or(if paper { "paper" } else { DEFAULT_DICTIONARY });
        let inputs: Vec<String> = plant.inputs().iter().map(|s| s.name.clone()).collect();
        let mut dictionary =
            Dictionary::from_spec_signals(spec, &names, &inputs).map_err(CliError::input)?;
        configure_rbf(args, &mut dictionary, &names)?;
        let data = data_source(args, &plant, paper, period_s)?;
        timings.lap(Phase::Data);
        // Episodes (designed or logged) are validated on held-out episodes; the paper's
        // independent draws (and transition files) on the paper's held-out trajectories.
        let by_episode = match &data {
            DataSource::Episodes(_) => true,
            DataSource::Given { data, .. } => data.episodes() < data.len(),
            DataSource::Generate(_) => false,
        };
        let (validation, holdout) = match (args.no_validate, by_episode) {
            (true, _) => (None, None),
            (false, true) => (None, Some(args.holdout)),
            (false, false) if paper => (paper_validation(args.samples), None),
            (false, false) => (None, None),
        };
        let opts = FitOptions {
            dictionary,
            data,
            validation,
            holdout,
            ridge: args.ridge_value(),
        };
        if args.ridge == Some(RidgeArg::Auto) {
            koopman::fit_choosing_ridge(&plant, &opts, &koopman::RIDGE_CANDIDATES)
                .map_err(CliError::input)?
        } else {
            (
                koopman::fit(&plant, &opts).map_err(CliError::input)?,
                Vec::new(),
            )
        }
    };
    timings.lap(Phase::Fit);
    predictor.save(&args.out).map_err(CliError::usage)?;
    timings.lap(Phase::Write);
    if args.timings {
        eprintln!("{}", timings.report());
    }
    report(out, &predictor, &args.out)
        .and_then(|()| {
            if trials.is_empty() {
                Ok(())
            } else {
                report_ridge(out, &trials)
            }
        })
        .map_err(|e| CliError::usage(miette::miette!("cannot write the report: {e}")))?;
    Ok(Exit::Success)
}
