//! `stlc simulate`: open-loop runs of a plant → CSV trace `t, x1..xn, y, u, w`.

use std::io::Write;
use std::path::PathBuf;

use miette::Diagnostic;
use thiserror::Error;

mod schedule;

pub use schedule::ScheduleError;
use schedule::{read_named_schedule, read_schedule};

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
    /// warm-water heat pump's rated kW): one value for every input, or each input by name,
    /// `--u v1=3,v2=2` (a plant with several inputs needs every one).
    #[arg(
        long,
        conflicts_with = "inputs",
        allow_negative_numbers = true,
        value_delimiter = ',',
        value_parser = parse_signal_value
    )]
    pub u: Vec<SignalValue>,
    /// Input schedule: CSV with a column `u` (and optionally `w`), one row per period; for a
    /// plant with several inputs or disturbances, a column per input named like it (and
    /// optionally per disturbance), e.g. `t,v1,v2`.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Constant disturbance, in the plant's disturbance unit, where the schedule gives none
    /// (default: the warm-water plant's outside temperature, 10 degC): one value for every
    /// disturbance, or each by name, `--w qd=0`.
    #[arg(
        long,
        default_value = "10",
        allow_negative_numbers = true,
        value_delimiter = ',',
        value_parser = parse_signal_value
    )]
    pub w: Vec<SignalValue>,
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

/// A value of `--u` or `--w`: for every signal, or for the named one (`v1=3`).
#[derive(Clone, Debug, PartialEq)]
pub struct SignalValue {
    /// The signal, or `None` for every one.
    pub name: Option<String>,
    /// Its value, in its unit.
    pub value: f64,
}

fn parse_signal_value(text: &str) -> Result<SignalValue, String> {
    let number = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{text}` is not a finite number nor `NAME=VALUE`"))
    };
    match text.split_once('=') {
        Some((name, value)) if !name.trim().is_empty() => Ok(SignalValue {
            name: Some(name.trim().to_owned()),
            value: number(value)?,
        }),
        Some(_) => Err(format!("`{text}` names no signal")),
        None => Ok(SignalValue {
            name: None,
            value: number(text)?,
        }),
    }
}

/// Why the values of `--u` or `--w` do not fit the plant's signals.
#[derive(Debug, Error, Diagnostic)]
pub enum SignalValueError {
    /// A name that is not one of the plant's inputs (disturbances).
    ///
    /// `stlc simulate --plant plants/quadruple-tank.toml --u v3=1`.
    #[error("`--{flag} {name}=..`: the plant has no {kind} `{name}`")]
    #[diagnostic(code(stlc::simulate::unknown_signal), help("its {kind}s are {known}"))]
    Unknown {
        /// `u` or `w`.
        flag: &'static str,
        /// `input` or `disturbance`.
        kind: &'static str,
        /// The name given.
        name: String,
        /// The plant's, in backticks.
        known: String,
    },
    /// A signal without a value (named values given for others, or several inputs and no
    /// `--u`).
    ///
    /// `stlc simulate --plant plants/quadruple-tank.toml --u v1=3`.
    #[error("`--{flag}` gives no value for the {kind} `{name}`")]
    #[diagnostic(
        code(stlc::simulate::missing_signal),
        help("give every {kind} by name, e.g. `--{flag} {example}`")
    )]
    Missing {
        /// `u` or `w`.
        flag: &'static str,
        /// `input` or `disturbance`.
        kind: &'static str,
        /// The signal without a value.
        name: String,
        /// A spelling that gives every one.
        example: String,
    },
}

/// The value of every signal of `vars` from `--{flag}`'s `given` values (one for all, or by
/// name), or `default` for all when none is given and a default applies.
fn signal_values(
    given: &[SignalValue],
    vars: &[crate::plant::Variable],
    default: Option<f64>,
    (flag, kind): (&'static str, &'static str),
) -> Result<Vec<f64>, SignalValueError> {
    let mut values: Vec<Option<f64>> = vec![default.filter(|_| given.is_empty()); vars.len()];
    for g in given {
        match &g.name {
            None => values.iter_mut().for_each(|v| *v = Some(g.value)),
            Some(name) => {
                let i = vars.iter().position(|v| &v.name == name).ok_or_else(|| {
                    SignalValueError::Unknown {
                        flag,
                        kind,
                        name: name.clone(),
                        known: vars
                            .iter()
                            .map(|v| format!("`{}`", v.name))
                            .collect::<Vec<_>>()
                            .join(", "),
                    }
                })?;
                if let Some(slot) = values.get_mut(i) {
                    *slot = Some(g.value);
                }
            }
        }
    }
    values
        .iter()
        .zip(vars)
        .map(|(v, var)| {
            v.ok_or_else(|| SignalValueError::Missing {
                flag,
                kind,
                name: var.name.clone(),
                example: vars
                    .iter()
                    .map(|v| {
                        let mid = v.range.map_or(0.0, |[lo, hi]| 0.5 * (lo + hi));
                        format!("{}={mid}", v.name)
                    })
                    .collect::<Vec<_>>()
                    .join(","),
            })
        })
        .collect()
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

/// The header of a simulated trace: `t`, the states, the outputs, the inputs and the
/// disturbances by name, then a line break. A state and an output of one name are told apart
/// as `x:NAME` and `y:NAME`, the prefixes `stlc monitor` reads.
fn trace_header(plant: &crate::plant::Plant) -> String {
    let names = |vars: &mut dyn Iterator<Item = &crate::plant::Variable>| {
        vars.map(|v| v.name.as_str()).collect::<Vec<_>>().join(",")
    };
    let shared = |name: &str| {
        plant.states().iter().any(|v| v.name == name)
            && plant.outputs().iter().any(|o| o.variable.name == name)
    };
    let prefixed = |prefix: &str, vars: &mut dyn Iterator<Item = &crate::plant::Variable>| {
        vars.map(|v| {
            if shared(&v.name) {
                format!("{prefix}{}", v.name)
            } else {
                v.name.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(",")
    };
    let header = [
        "t".to_owned(),
        prefixed("x:", &mut plant.states().iter()),
        prefixed("y:", &mut plant.outputs().iter().map(|o| &o.variable)),
        names(&mut plant.inputs().iter()),
        names(&mut plant.disturbances().iter()),
    ];
    let mut text = header
        .iter()
        .filter(|g| !g.is_empty())
        .cloned()
        .collect::<Vec<_>>()
        .join(",");
    text.push('\n');
    text
}

/// `stlc simulate` of a plant with several inputs or disturbances: the trace `t`, every
/// state, every output, every input, every disturbance.
fn run_signals(args: &Args, plant: &crate::plant::Plant, x0: &[f64]) -> Result<String, CliError> {
    let w = signal_values(&args.w, plant.disturbances(), None, ("w", "disturbance"))
        .map_err(CliError::usage)?;
    let schedule = match &args.inputs {
        Some(path) => read_named_schedule(path, plant, &w, args.period)?,
        None => {
            let u = signal_values(&args.u, plant.inputs(), None, ("u", "input"))
                .map_err(CliError::usage)?;
            plant.check_signal_ranges(&u, &w).map_err(CliError::usage)?;
            let steps = steps_of(args.duration, args.period).map_err(CliError::usage)?;
            vec![(u, w); steps]
        }
    };
    let states = plant
        .simulate_signals(x0, &schedule, args.period, &IntegratorOptions::default())
        .map_err(CliError::input)?;
    let mut text = trace_header(plant);
    let join = |v: &[f64], fixed: bool| {
        v.iter()
            .map(|x| {
                if fixed {
                    format!("{x:.6}")
                } else {
                    x.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    for (k, x) in states.iter().enumerate() {
        // The input of row k is the one held from t_k on; the last row repeats the last one.
        let Some((u, w)) = schedule.get(k).or(schedule.last()) else {
            break;
        };
        let groups = [
            (k as f64 * args.period).to_string(),
            join(x, true),
            join(&plant.outputs_of(x, u), true),
            join(u, false),
            join(w, false),
        ];
        text.push_str(
            &groups
                .iter()
                .filter(|g| !g.is_empty())
                .cloned()
                .collect::<Vec<_>>()
                .join(","),
        );
        text.push('\n');
    }
    Ok(text)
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
    // The one-signal route below writes one output per row.
    let one_signal =
        plant.inputs().len() == 1 && plant.disturbances().len() == 1 && plant.outputs().len() == 1;
    if !one_signal {
        let text = run_signals(args, &plant, &x0)?;
        return write_trace(args, &text, out);
    }
    let single = |given: &[SignalValue], vars, flag| {
        signal_values(given, vars, None, flag)
            .map(|v| v.first().copied())
            .map_err(CliError::usage)
    };
    let u = if args.u.is_empty() {
        None
    } else {
        single(&args.u, plant.inputs(), ("u", "input"))?
    };
    let w = single(&args.w, plant.disturbances(), ("w", "disturbance"))?.unwrap_or(DEFAULT_W);
    if let Some(u) = u {
        // Flags out of the plant's ranges are usage errors; a schedule's values are content.
        plant
            .check_signal_ranges(&[u], &[w])
            .map_err(CliError::usage)?;
    }
    let schedule = match &args.inputs {
        Some(path) => read_schedule(path, &plant, w, args.period)?,
        None => {
            let steps = steps_of(args.duration, args.period).map_err(CliError::usage)?;
            vec![(u.unwrap_or(DEFAULT_U), w); steps]
        }
    };
    let traj = plant
        .simulate(&x0, &schedule, args.period, &IntegratorOptions::default())
        .map_err(CliError::input)?;

    let mut text = trace_header(&plant);
    let last = schedule.last().copied().unwrap_or((0.0, w));
    for (k, x) in traj.states.iter().enumerate() {
        // The input of row k is the one held from t_k on; the last row repeats the last one.
        let (u, w) = schedule.get(k).copied().unwrap_or(last);
        let xs: Vec<String> = x.iter().map(|v| format!("{v:.6}")).collect();
        // One output on this route; `y = c . x + d u` with the row's held input, as the
        // multi-signal route writes it.
        let ys: Vec<String> = plant
            .outputs_of(x, &[u])
            .iter()
            .map(|v| format!("{v:.6}"))
            .collect();
        text.push_str(&format!(
            "{},{},{},{u},{w}\n",
            k as f64 * args.period,
            xs.join(","),
            ys.join(",")
        ));
    }
    write_trace(args, &text, out)
}

/// Writes the trace to `--out` or to `out`.
fn write_trace(args: &Args, text: &str, out: &mut dyn Write) -> Result<Exit, CliError> {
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
