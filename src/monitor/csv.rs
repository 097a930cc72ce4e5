//! CSV text → [`Trace`]: a header row, time (seconds) in the first column, one column per
//! signal by name (extra columns ignored), rows uniformly spaced at the spec's period.

use std::io::Read;

use crate::hir::{SignalId, Spec};

use super::error::{
    BadValue, CsvRead, EmptyTrace, MissingColumn, MonitorError, NonUniformTime, UnsortedTime,
};
use super::trace::Trace;

/// Largest accepted distance of a time stamp from its grid point `t0 + k * period`, as a
/// fraction of the period. Time stamps written with four or more significant digits per
/// period pass; a missing or duplicated row (off by a whole period) or a wrong `period`
/// (the error grows with every row) is caught.
pub const TIME_TOLERANCE: f64 = 1e-3;

/// A trace read from CSV, with its time column.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvTrace {
    /// The signals.
    pub trace: Trace,
    /// The first column, in seconds, one entry per sample.
    pub times: Vec<f64>,
}

/// Reads the columns of `signals` (named as in `spec`) from CSV text. `path` names the
/// input in messages. Sample 0 is the first row, whatever its time.
///
/// Errors, with line and column: malformed CSV, a missing column, a cell that is not a
/// finite number, times that do not increase or are off the period grid by more than
/// [`TIME_TOLERANCE`], no rows at all.
pub fn read_csv(
    input: impl Read,
    path: &str,
    spec: &Spec,
    signals: &[SignalId],
) -> Result<CsvTrace, MonitorError> {
    let csv_error = |e: csv::Error| CsvRead {
        path: path.to_owned(),
        message: e.to_string().to_lowercase(),
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(input);
    let header: Vec<String> = reader
        .headers()
        .map_err(csv_error)?
        .iter()
        .map(str::to_owned)
        .collect();
    let time_name = match header.first() {
        Some(name) if !name.is_empty() || header.len() > 1 => name.clone(),
        _ => {
            return Err(CsvRead {
                path: path.to_owned(),
                message: "the header row is empty".to_owned(),
            }
            .into());
        }
    };
    let mut columns: Vec<(SignalId, usize, &str)> = Vec::with_capacity(signals.len());
    for &id in signals {
        let name = spec.signals.get(id.index()).map_or("", |s| s.name.as_str());
        let position = header.iter().skip(1).position(|h| h == name).map(|p| p + 1);
        match position {
            Some(index) => columns.push((id, index, name)),
            None => {
                return Err(MissingColumn {
                    path: path.to_owned(),
                    name: name.to_owned(),
                    help: missing_column_help(spec, name, &header),
                }
                .into());
            }
        }
    }

    let period = spec.period_s;
    let mut times: Vec<f64> = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
    let mut record = csv::ByteRecord::new();
    while reader.read_byte_record(&mut record).map_err(csv_error)? {
        let line = record.position().map_or(0, csv::Position::line);
        let bad = |column: &str, index: usize| BadValue {
            path: path.to_owned(),
            line,
            column: column.to_owned(),
            text: String::from_utf8_lossy(record.get(index).unwrap_or_default()).into_owned(),
        };
        let time = record
            .get(0)
            .and_then(parse_finite)
            .ok_or_else(|| bad(&time_name, 0))?;
        if let (Some(&first), Some(&previous)) = (times.first(), times.last()) {
            if time <= previous {
                return Err(UnsortedTime {
                    path: path.to_owned(),
                    line,
                    time,
                    previous,
                }
                .into());
            }
            // usize -> f64 is exact for any trace that fits in memory (< 2^53 rows).
            let expected = first + times.len() as f64 * period;
            if (time - expected).abs() > TIME_TOLERANCE * period {
                return Err(NonUniformTime {
                    path: path.to_owned(),
                    line,
                    time,
                    expected,
                    period,
                    help: format!(
                        "rows must be {period} s apart (within {} s), starting at the first row; \
                         resample the trace or fix the spec's `period`",
                        TIME_TOLERANCE * period
                    ),
                }
                .into());
            }
        }
        times.push(time);
        for (&(_, index, name), column) in columns.iter().zip(values.iter_mut()) {
            let value = record
                .get(index)
                .and_then(parse_finite)
                .ok_or_else(|| bad(name, index))?;
            column.push(value);
        }
    }
    if times.is_empty() {
        return Err(EmptyTrace.into());
    }
    let trace = Trace::with_len(
        times.len(),
        columns.iter().map(|&(id, _, _)| id).zip(values),
    )?;
    Ok(CsvTrace { trace, times })
}

fn parse_finite(cell: &[u8]) -> Option<f64> {
    std::str::from_utf8(cell)
        .ok()?
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

fn missing_column_help(spec: &Spec, name: &str, header: &[String]) -> String {
    let signals: Vec<&String> = header.iter().skip(1).collect();
    // A column named after another declared signal is that signal, not a typo of this one.
    let unclaimed = signals
        .iter()
        .map(|h| h.as_str())
        .filter(|h| spec.signal_by_name(h).is_none());
    let closest = crate::check::suggest::closest(name, unclaimed);
    let list = signals
        .iter()
        .map(|h| format!("`{h}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let present = if list.is_empty() {
        "the file has only the time column".to_owned()
    } else {
        format!("the signal columns are {list}")
    };
    match closest {
        Some(h) => format!("did you mean `{h}`? {present}"),
        None => format!("add a column `{name}`; {present}"),
    }
}
