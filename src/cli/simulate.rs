//! `stlc simulate`: open-loop runs of a plant → CSV trace `t, x1..xn, y, u, w`.

use std::io::Write;
use std::path::{Path, PathBuf};

use miette::Diagnostic;
use thiserror::Error;

use super::spec_file::WriteFailed;
use super::{CliError, Exit};
use crate::plant::{DEFAULT_PRESET, IntegratorOptions};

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
    /// A preset (`reconstructed`, `table-a`, `calibrated`) or a plant file (TOML).
    #[arg(long, default_value = DEFAULT_PRESET)]
    pub plant: String,
    /// Initial state, in the states' units: one value for every state, or one per state,
    /// comma-separated (default: the warm-water plant's 15 degC).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "15",
        num_args = 1,
        allow_hyphen_values = true,
        value_parser = super::mpc::parse_finite
    )]
    pub x0: Vec<f64>,
    /// Constant input, in the plant's input unit, held over the whole run (default: 26.5, the
    /// warm-water heat pump's rated kW).
    #[arg(long, conflicts_with = "inputs", allow_negative_numbers = true)]
    pub u: Option<f64>,
    /// Input schedule: CSV with a column `u` (and optionally `w`), one row per period.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Constant disturbance, in the plant's disturbance unit, where the schedule gives none
    /// (default: the warm-water plant's outside temperature, 10 degC).
    #[arg(long, default_value_t = DEFAULT_W, allow_negative_numbers = true)]
    pub w: f64,
    /// Sampling period, a time with its unit (`60 s`, `1 min`).
    #[arg(long, default_value = "60 s", value_parser = parse_seconds, allow_hyphen_values = true)]
    pub period: f64,
    /// Duration of the run, a time with its unit and a whole number of periods (`1200 s`,
    /// `20 min`); with `--inputs`, the schedule's length decides.
    #[arg(long, default_value = "1200 s", value_parser = parse_seconds, allow_hyphen_values = true, conflicts_with = "inputs")]
    pub duration: f64,
    /// Write the trace here instead of standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Parses a positive duration: a time literal of the spec language (`1200 s`, `20 min`,
/// `1.5 h`, see [`crate::syntax::parse_time_literal`]). Like every time flag (`--end` of check,
/// compile and monitor), a bare number is refused: elsewhere bare numbers count samples.
pub fn parse_seconds(text: &str) -> Result<f64, String> {
    // A negative time (`-5 s`) is a time, but not a duration: say so rather than "not a time".
    if let Some(magnitude) = text.trim().strip_prefix('-')
        && crate::syntax::parse_time_literal(magnitude).is_ok()
    {
        return Err(format!("`{text}` is negative; a duration must be positive"));
    }
    let seconds = crate::syntax::parse_time_literal(text).map_err(|e| e.to_string())?;
    if seconds.is_finite() && seconds > 0.0 {
        Ok(seconds)
    } else {
        Err(format!("`{text}` is not a positive duration"))
    }
}

/// Relative tolerance within which a duration is a whole number of periods, and a schedule's
/// `t` column matches `k * period` (time literals such as `20 min` divide `60 s` up to
/// rounding).
const PERIOD_TOLERANCE: f64 = 1e-9;

/// Why an input schedule (`--inputs`) is refused. An unreadable file is
/// [`super::spec_file::ReadFailed`] (exit 2).
#[derive(Debug, Error, Diagnostic)]
pub enum ScheduleError {
    /// The CSV is malformed (ragged rows, invalid UTF-8).
    #[error("`{path}` is not a valid CSV schedule")]
    #[diagnostic(code(stlc::simulate::schedule_csv))]
    Csv {
        /// The schedule file.
        path: String,
        /// The CSV reader's error (with its line).
        #[source]
        source: csv::Error,
    },
    /// A header without `u`.
    #[error("input schedule `{path}` has no column `u`")]
    #[diagnostic(
        code(stlc::simulate::schedule_no_u),
        help("the schedule needs a column `u`, and may have the columns `w` and `t`")
    )]
    NoInputColumn {
        /// The schedule file.
        path: String,
    },
    /// A column other than `t`, `u` and `w`, or one of them twice.
    #[error("input schedule `{path}` has {what} column `{column}`")]
    #[diagnostic(
        code(stlc::simulate::schedule_column),
        help("a schedule has the columns `u` and optionally `w` and `t`, each once")
    )]
    BadColumn {
        /// The schedule file.
        path: String,
        /// `an unknown` or `a duplicated`.
        what: &'static str,
        /// The column.
        column: String,
    },
    /// A field that is not a finite number.
    #[error("line {line} of `{path}`: `{text}` is not a finite number for `{column}`")]
    #[diagnostic(code(stlc::simulate::schedule_value))]
    NotANumber {
        /// The schedule file.
        path: String,
        /// 1-based line.
        line: u64,
        /// The column.
        column: &'static str,
        /// The field as written.
        text: String,
    },
    /// A `t` value off the period grid: rows are held one period each, from `t = 0`.
    #[error(
        "line {line} of `{path}`: `t = {t}` is not {expected} (row {row} at a period of {period} s)"
    )]
    #[diagnostic(
        code(stlc::simulate::schedule_time),
        help("rows are held one `--period` each from `t = 0`; fix the `t` column or `--period`")
    )]
    TimeOffGrid {
        /// The schedule file.
        path: String,
        /// 1-based line.
        line: u64,
        /// The row's `t`.
        t: f64,
        /// The `t` the row holds.
        expected: f64,
        /// 0-based row.
        row: usize,
        /// `--period` in seconds.
        period: f64,
    },
    /// No rows.
    #[error("input schedule `{path}` has no rows")]
    #[diagnostic(code(stlc::simulate::schedule_empty))]
    Empty {
        /// The schedule file.
        path: String,
    },
    /// More rows than a run may have.
    #[error("input schedule `{path}` has more than {max} rows")]
    #[diagnostic(
        code(stlc::simulate::too_many_steps),
        help("split the run; a run holds its schedule and trace in memory")
    )]
    TooLong {
        /// The schedule file.
        path: String,
        /// The most periods a run may have.
        max: f64,
    },
}

/// Why the run's length is refused.
#[derive(Debug, Error, Diagnostic)]
pub enum DurationError {
    /// Shorter than one period.
    #[error("the duration {duration} s is shorter than one period ({period} s)")]
    #[diagnostic(code(stlc::simulate::duration_too_short))]
    TooShort {
        /// `--duration`, s.
        duration: f64,
        /// `--period`, s.
        period: f64,
    },
    /// Not a whole number of periods: the run would silently be longer or shorter.
    #[error("the duration {duration} s is not a whole number of periods of {period} s")]
    #[diagnostic(
        code(stlc::simulate::duration_not_whole),
        help("use `--duration {below} s` or `--duration {above} s`")
    )]
    NotWhole {
        /// `--duration`, s.
        duration: f64,
        /// `--period`, s.
        period: f64,
        /// The whole-period duration below.
        below: f64,
        /// The whole-period duration above.
        above: f64,
    },
    /// More periods than a run may have.
    #[error(
        "the duration {duration} s is {steps} periods of {period} s, more than the {max} a run may have"
    )]
    #[diagnostic(
        code(stlc::simulate::too_many_steps),
        help("shorten `--duration` or lengthen `--period`")
    )]
    TooLong {
        /// `--duration`, s.
        duration: f64,
        /// `--period`, s.
        period: f64,
        /// Periods asked for.
        steps: f64,
        /// The most periods a run may have.
        max: f64,
    },
}

/// The number of periods in `duration` (seconds).
pub(crate) fn steps_of(duration: f64, period: f64) -> Result<usize, DurationError> {
    let steps = duration / period;
    let nearest = steps.round();
    if nearest < 1.0 {
        return Err(DurationError::TooShort { duration, period });
    }
    if nearest > MAX_SIMULATION_STEPS {
        return Err(DurationError::TooLong {
            duration,
            period,
            steps: nearest,
            max: MAX_SIMULATION_STEPS,
        });
    }
    if (steps - nearest).abs() > PERIOD_TOLERANCE * nearest {
        return Err(DurationError::NotWhole {
            duration,
            period,
            below: steps.floor().max(1.0) * period,
            above: steps.ceil() * period,
        });
    }
    // INVARIANT: 1 <= nearest <= MAX_SIMULATION_STEPS, so the cast is exact.
    Ok(nearest as usize)
}

/// Reads an input schedule: a header with `u` and optionally `w` and `t`, one row per period.
fn read_schedule(path: &Path, default_w: f64, period: f64) -> Result<Vec<(f64, f64)>, CliError> {
    let shown = path.display().to_string();
    let file = super::spec_file::open_regular_file(path)?;
    let csv_err = |source| {
        CliError::input(ScheduleError::Csv {
            path: shown.clone(),
            source,
        })
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(std::io::BufReader::new(file));
    let header = rdr.headers().map_err(csv_err)?.clone();
    let (mut t_col, mut u_col, mut w_col) = (None, None, None);
    for (i, h) in header.iter().enumerate() {
        let slot = match h {
            "t" => &mut t_col,
            "u" => &mut u_col,
            "w" => &mut w_col,
            other => {
                return Err(CliError::input(ScheduleError::BadColumn {
                    path: shown,
                    what: "an unknown",
                    column: other.to_owned(),
                }));
            }
        };
        if slot.replace(i).is_some() {
            return Err(CliError::input(ScheduleError::BadColumn {
                path: shown,
                what: "a duplicated",
                column: h.to_owned(),
            }));
        }
    }
    let u_col = u_col.ok_or_else(|| {
        CliError::input(ScheduleError::NoInputColumn {
            path: shown.clone(),
        })
    })?;
    let mut schedule = Vec::new();
    for record in rdr.records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |i: usize, column: &'static str| -> Result<f64, CliError> {
            let text = record.get(i).unwrap_or("");
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    CliError::input(ScheduleError::NotANumber {
                        path: shown.clone(),
                        line,
                        column,
                        text: text.to_owned(),
                    })
                })
        };
        let row = schedule.len();
        if let Some(i) = t_col {
            let t = field(i, "t")?;
            let expected = row as f64 * period;
            if (t - expected).abs() > PERIOD_TOLERANCE * expected.abs().max(period) {
                return Err(CliError::input(ScheduleError::TimeOffGrid {
                    path: shown,
                    line,
                    t,
                    expected,
                    row,
                    period,
                }));
            }
        }
        let u = field(u_col, "u")?;
        let w = match w_col {
            Some(i) => field(i, "w")?,
            None => default_w,
        };
        if row as f64 >= MAX_SIMULATION_STEPS {
            return Err(CliError::input(ScheduleError::TooLong {
                path: shown,
                max: MAX_SIMULATION_STEPS,
            }));
        }
        schedule.push((u, w));
    }
    if schedule.is_empty() {
        return Err(CliError::input(ScheduleError::Empty { path: shown }));
    }
    Ok(schedule)
}

/// Runs `stlc simulate`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let plant = super::load_plant(&args.plant)?;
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
    plant.check_state(&x0).map_err(CliError::usage)?;
    if let Some(u) = args.u {
        // Flags out of the plant's ranges are usage errors; a schedule's values are content.
        plant
            .check_signal_ranges(&[u], &[args.w])
            .map_err(CliError::usage)?;
    }
    let schedule = match &args.inputs {
        Some(path) => read_schedule(path, args.w, args.period)?,
        None => {
            let steps = steps_of(args.duration, args.period).map_err(CliError::usage)?;
            vec![(args.u.unwrap_or(DEFAULT_U), args.w); steps]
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
        plant.disturbance().map_or("w", |d| d.name.as_str())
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
        Some(path) => std::fs::write(path, text).map_err(|source| {
            CliError::usage(WriteFailed {
                path: path.display().to_string(),
                source,
            })
        })?,
        None => out.write_all(text.as_bytes()).map_err(|source| {
            CliError::usage(WriteFailed {
                path: "standard output".to_owned(),
                source,
            })
        })?,
    }
    Ok(Exit::Success)
}
