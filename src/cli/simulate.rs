//! `stlc simulate`: open-loop runs of a plant → CSV trace `t, x1..xn, y, u, w`.

use std::io::Write;
use std::path::PathBuf;

use super::{CliError, Exit};
use crate::plant::{DEFAULT_PRESET, IntegratorOptions, Plant};

/// The rated heat-pump power (kW).
const DEFAULT_U: f64 = 26.5;
/// The paper's ambient temperature (degC).
const DEFAULT_W: f64 = 10.0;
/// The most periods an open-loop run may have (about 694 days at the paper's 60 s). The
/// schedule and the trace are held in memory, so a duration far beyond this would end in an
/// allocation failure (an abort, not an error) rather than a result.
const MAX_SIMULATION_STEPS: f64 = 1_000_000.0;

/// Arguments of `stlc simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A preset (`reconstructed`, `table-a`) or a plant file (TOML).
    #[arg(long, default_value = DEFAULT_PRESET)]
    pub plant: String,
    /// Initial state (degC): one temperature for every state, or one per state,
    /// comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "15",
        allow_negative_numbers = true
    )]
    pub x0: Vec<f64>,
    /// Constant input (kW), held over the whole run (default: the rated 26.5 kW).
    #[arg(long, conflicts_with = "inputs")]
    pub u: Option<f64>,
    /// Input schedule: CSV with a column `u` (and optionally `w`), one row per period.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Constant disturbance (ambient temperature, degC) where the schedule gives none.
    #[arg(long, default_value_t = DEFAULT_W)]
    pub w: f64,
    /// Sampling period (`60 s`, `1 min`, or plain seconds).
    #[arg(long, default_value = "60 s", value_parser = parse_seconds)]
    pub period: f64,
    /// Duration of the run (`1200 s`, `20 min`, or plain seconds); with `--inputs`, the
    /// schedule's length decides.
    #[arg(long, default_value = "1200 s", value_parser = parse_seconds)]
    pub duration: f64,
    /// Write the trace here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Parses a duration: a time literal of the spec language (`1200 s`, `20 min`, `1.5 h`, see
/// [`crate::syntax::parse_time_literal`]) or a plain number of seconds; it must be positive.
pub fn parse_seconds(text: &str) -> Result<f64, String> {
    let seconds = match text.trim().parse::<f64>() {
        Ok(v) => v,
        Err(_) => crate::syntax::parse_time_literal(text).map_err(|e| e.to_string())?,
    };
    if seconds.is_finite() && seconds > 0.0 {
        Ok(seconds)
    } else {
        Err(format!("`{text}` is not a positive duration"))
    }
}

/// Reads an input schedule: header with `u` and optionally `w`, one row per period.
fn read_schedule(path: &PathBuf, default_w: f64) -> Result<Vec<(f64, f64)>, CliError> {
    let shown = path.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| CliError::usage(miette::miette!("cannot read `{shown}`: {e}")))?;
    let header = rdr
        .headers()
        .map_err(|e| CliError::input(miette::miette!("cannot read `{shown}`: {e}")))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let u_col = col("u").ok_or_else(|| {
        CliError::input(miette::miette!(
            help = "the schedule needs a column `u` (and may have a column `w`)",
            "input schedule `{shown}` has no column `u`"
        ))
    })?;
    let w_col = col("w");
    let mut schedule = Vec::new();
    for record in rdr.records() {
        let record =
            record.map_err(|e| CliError::input(miette::miette!("cannot read `{shown}`: {e}")))?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |i: usize, name: &str| -> Result<f64, CliError> {
            let text = record.get(i).unwrap_or("");
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    CliError::input(miette::miette!(
                        "line {line} of `{shown}`: `{text}` is not a finite number for `{name}`"
                    ))
                })
        };
        let u = field(u_col, "u")?;
        let w = match w_col {
            Some(i) => field(i, "w")?,
            None => default_w,
        };
        schedule.push((u, w));
    }
    if schedule.is_empty() {
        return Err(CliError::input(miette::miette!(
            "input schedule `{shown}` has no rows"
        )));
    }
    Ok(schedule)
}

/// Runs `stlc simulate`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let plant = Plant::load(&args.plant).map_err(|e| {
        let io = e.is_io();
        CliError::classified(e, io)
    })?;
    let n = plant.dim();
    let x0: Vec<f64> = match args.x0.as_slice() {
        [t] => vec![*t; n],
        xs if xs.len() == n => xs.to_vec(),
        xs => {
            return Err(CliError::usage(miette::miette!(
                help = format!("give one temperature for all states or {n} comma-separated values"),
                "`--x0` has {} values, the plant has {n} states",
                xs.len()
            )));
        }
    };
    let schedule = match &args.inputs {
        Some(path) => read_schedule(path, args.w)?,
        None => {
            let steps = (args.duration / args.period).round();
            if steps < 1.0 {
                return Err(CliError::usage(miette::miette!(
                    "the duration {} s is shorter than one period ({} s)",
                    args.duration,
                    args.period
                )));
            }
            if steps > MAX_SIMULATION_STEPS {
                return Err(CliError::usage(miette::miette!(
                    code = "stlc::simulate::too_many_steps",
                    help = "shorten `--duration` or lengthen `--period`",
                    "the duration {} s is {steps} periods of {} s, more than the {MAX_SIMULATION_STEPS} a run may have",
                    args.duration,
                    args.period
                )));
            }
            // INVARIANT: 1 <= steps <= MAX_SIMULATION_STEPS, so the cast is exact.
            vec![(args.u.unwrap_or(DEFAULT_U), args.w); steps as usize]
        }
    };
    let traj = plant
        .simulate(&x0, &schedule, args.period, &IntegratorOptions::default())
        .map_err(CliError::input)?;

    let mut text = String::new();
    let names: Vec<&str> = plant.states().iter().map(|s| s.name.as_str()).collect();
    text.push_str(&format!(
        "t,{},{},{},{}\n",
        names.join(","),
        plant.output().variable.name,
        plant.input().name,
        plant.disturbance().name
    ));
    let last = schedule.last().copied().unwrap_or((0.0, args.w));
    for (k, x) in traj.states.iter().enumerate() {
        // The input of row k is the one held from t_k on; the last row repeats the last one.
        let (u, w) = schedule.get(k).copied().unwrap_or(last);
        let xs: Vec<String> = x.iter().map(|v| format!("{v:.6}")).collect();
        text.push_str(&format!(
            "{},{},{:.6},{u},{w}\n",
            k as f64 * args.period,
            xs.join(","),
            plant.output_of(x)
        ));
    }
    match &args.out {
        Some(path) => std::fs::write(path, text).map_err(|e| {
            CliError::usage(miette::miette!("cannot write `{}`: {e}", path.display()))
        })?,
        None => out
            .write_all(text.as_bytes())
            .map_err(|e| CliError::usage(miette::miette!("cannot write the trace: {e}")))?,
    }
    Ok(Exit::Success)
}
