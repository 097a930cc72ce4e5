//! The input schedules of `stlc simulate` (`--inputs FILE`): a CSV of one row per period,
//! the paper's `u`/`w` columns or one column per named input and disturbance, checked against
//! the plant's declared ranges and the period.

use std::path::Path;

use miette::Diagnostic;
use thiserror::Error;

use super::{MAX_SIMULATION_STEPS, PERIOD_TOLERANCE};
use crate::cli::CliError;

/// Why an input schedule (`--inputs`) is refused. An unreadable file is
/// [`crate::cli::spec_file::ReadFailed`] (exit 2).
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
    /// A row whose input or disturbance lies outside the plant's declared range.
    #[error("line {line} of `{path}`: a value outside the plant's range")]
    #[diagnostic(code(stlc::simulate::schedule_range))]
    OutOfRange {
        /// The schedule file.
        path: String,
        /// 1-based line.
        line: u64,
        /// Which value, and the range.
        #[source]
        #[diagnostic_source]
        source: crate::plant::PlantError,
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
        column: String,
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
    /// A named schedule (a plant with several inputs or disturbances) with a column that is
    /// not `t`, an input or a disturbance, or one of them twice.
    #[error("input schedule `{path}` has {what} column `{column}`")]
    #[diagnostic(
        code(stlc::simulate::schedule_column),
        help(
            "this plant's schedule has a column per input ({expected}), optionally per disturbance, and `t`, each once"
        )
    )]
    NamedColumn {
        /// The schedule file.
        path: String,
        /// `an unknown` or `a duplicated`.
        what: &'static str,
        /// The column.
        column: String,
        /// The inputs, in backticks.
        expected: String,
    },
    /// A named schedule without an input's column.
    #[error("input schedule `{path}` has no column `{column}`")]
    #[diagnostic(
        code(stlc::simulate::schedule_no_u),
        help(
            "this plant's schedule has a column per input ({expected}), optionally per disturbance, and `t`"
        )
    )]
    NoNamedInput {
        /// The schedule file.
        path: String,
        /// The input without a column.
        column: String,
        /// The inputs, in backticks.
        expected: String,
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

/// Reads an input schedule: a header with `u` and optionally `w` and `t`, one row per period.
pub(super) fn read_schedule(
    path: &Path,
    plant: &crate::plant::Plant,
    default_w: f64,
    period: f64,
) -> Result<Vec<(f64, f64)>, CliError> {
    let shown = path.display().to_string();
    let file = crate::cli::spec_file::open_regular_file(path)?;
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
                        column: column.to_owned(),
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
        plant
            .check_signal_ranges(&[u], &[w])
            .map_err(|e| out_of_range(&shown, line, e))?;
        schedule.push((u, w));
    }
    if schedule.is_empty() {
        return Err(CliError::input(ScheduleError::Empty { path: shown }));
    }
    Ok(schedule)
}

/// A schedule row's value outside the plant's range, at its file and line.
fn out_of_range(path: &str, line: u64, source: crate::plant::PlantError) -> CliError {
    CliError::input(ScheduleError::OutOfRange {
        path: path.to_owned(),
        line,
        source,
    })
}

/// One row of a named schedule: the inputs, then the disturbances, held over a period.
type SignalRow = (Vec<f64>, Vec<f64>);

/// Reads the schedule of a plant with several inputs or disturbances: a column per input,
/// named like it, optionally per disturbance (else `default_w`) and `t`, one row per period.
pub(super) fn read_named_schedule(
    path: &Path,
    plant: &crate::plant::Plant,
    default_w: &[f64],
    period: f64,
) -> Result<Vec<SignalRow>, CliError> {
    let shown = path.display().to_string();
    let file = crate::cli::spec_file::open_regular_file(path)?;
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
    let expected = plant
        .inputs()
        .iter()
        .map(|v| format!("`{}`", v.name))
        .collect::<Vec<_>>()
        .join(", ");
    let (inputs, disturbances) = (plant.inputs(), plant.disturbances());
    let mut t_col = None;
    let mut u_cols: Vec<Option<usize>> = vec![None; inputs.len()];
    let mut w_cols: Vec<Option<usize>> = vec![None; disturbances.len()];
    for (i, h) in header.iter().enumerate() {
        let slot = if h == "t" {
            Some(&mut t_col)
        } else if let Some(j) = inputs.iter().position(|v| v.name == h) {
            u_cols.get_mut(j)
        } else if let Some(j) = disturbances.iter().position(|v| v.name == h) {
            w_cols.get_mut(j)
        } else {
            None
        };
        let bad = |what| {
            CliError::input(ScheduleError::NamedColumn {
                path: shown.clone(),
                what,
                column: h.to_owned(),
                expected: expected.clone(),
            })
        };
        let Some(slot) = slot else {
            return Err(bad("an unknown"));
        };
        if slot.replace(i).is_some() {
            return Err(bad("a duplicated"));
        }
    }
    let u_cols: Vec<usize> = u_cols
        .iter()
        .zip(inputs)
        .map(|(c, v)| {
            c.ok_or_else(|| {
                CliError::input(ScheduleError::NoNamedInput {
                    path: shown.clone(),
                    column: v.name.clone(),
                    expected: expected.clone(),
                })
            })
        })
        .collect::<Result<_, _>>()?;
    let mut schedule = Vec::new();
    for record in rdr.records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |i: usize| -> Result<f64, CliError> {
            let text = record.get(i).unwrap_or("");
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    CliError::input(ScheduleError::NotANumber {
                        path: shown.clone(),
                        line,
                        column: header.get(i).unwrap_or_default().to_owned(),
                        text: text.to_owned(),
                    })
                })
        };
        let row = schedule.len();
        if let Some(i) = t_col {
            let t = field(i)?;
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
        if row as f64 >= MAX_SIMULATION_STEPS {
            return Err(CliError::input(ScheduleError::TooLong {
                path: shown,
                max: MAX_SIMULATION_STEPS,
            }));
        }
        let u = u_cols
            .iter()
            .map(|&c| field(c))
            .collect::<Result<Vec<_>, _>>()?;
        let w = w_cols
            .iter()
            .zip(default_w)
            .map(|(c, d)| c.map_or(Ok(*d), field))
            .collect::<Result<Vec<_>, _>>()?;
        plant
            .check_signal_ranges(&u, &w)
            .map_err(|e| out_of_range(&shown, line, e))?;
        schedule.push((u, w));
    }
    if schedule.is_empty() {
        return Err(CliError::input(ScheduleError::Empty { path: shown }));
    }
    Ok(schedule)
}
