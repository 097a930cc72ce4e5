//! Logs of a plant: CSV with a header naming its columns by signal (the states, inputs and
//! disturbances, in any order; optionally `time` and `episode`) → [`Transitions`] between
//! consecutive samples of each episode.
//!
//! Row `k` of an episode holds the state at `t_k` and the inputs and disturbances held over
//! `[t_k, t_k+1)`; the transition `k` is `(x_k, u_k, w_k) → x_k+1`, so the last row's inputs
//! are not used. An `episode` column separates runs (a new episode starts where its value
//! changes); without it the file is one run. With a `time` column, consecutive samples of an
//! episode must be one period apart.

use super::data::{SignalNames, Transitions, csv_header};
use super::error::{DataError, KoopmanError};
use crate::plant::Plant;

/// The optional column of sample times (s).
pub const TIME_COLUMN: &str = "time";
/// The optional column separating episodes.
pub const EPISODE_COLUMN: &str = "episode";
/// Relative tolerance of the time grid: a step between samples counts as one period within
/// this fraction of the period (times written with 6 or more significant digits round
/// below it; a missed sample is off by a whole period).
pub const TIME_GRID_TOLERANCE: f64 = 1e-6;

/// How to read a log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogOptions {
    /// The period the `time` column must follow; `None` takes it from the first two samples
    /// of an episode.
    pub period_s: Option<f64>,
    /// The value of every disturbance the log has no column for; `None` makes a missing
    /// disturbance column an error.
    pub default_w: Option<f64>,
}

/// A log read into transitions.
#[derive(Clone, Debug, PartialEq)]
pub struct Log {
    /// The transitions, episode by episode.
    pub data: Transitions<'static>,
    /// The period of the `time` column (given or found), `None` without one.
    pub period_s: Option<f64>,
}

/// The previous sample of the current episode while a log is read.
#[derive(Default)]
struct Sample {
    /// Its `episode` value (empty without the column).
    label: Vec<u8>,
    /// Its `time` (0 without the column).
    time: f64,
    x: Vec<f64>,
    u: Vec<f64>,
    w: Vec<f64>,
}

/// Whether a header is the single-input transition format of earlier versions
/// (`x1_0,..,u,x1_1,..`), read by [`super::data::read_csv`].
pub fn is_transition_header(header: &[String], plant: &Plant) -> bool {
    // That format has one input and one disturbance column.
    if plant.inputs().len() != 1 || plant.disturbances().len() != 1 {
        return false;
    }
    let old = csv_header(plant);
    header.len() >= old.len() && header.iter().zip(&old).all(|(a, b)| a == b)
}

/// Reads training data from a file of either format: a log with named columns
/// ([`read_log_from`]) or, if its header is [`csv_header`]'s, the transition format of
/// earlier versions (one independent transition per row; `opts.default_w` or `w0` for a
/// missing `w` column).
pub fn read_data(
    path: &std::path::Path,
    plant: &Plant,
    opts: &LogOptions,
) -> Result<Log, KoopmanError> {
    let shown = path.display().to_string();
    let text = std::fs::read(path).map_err(|source| KoopmanError::Io {
        path: shown.clone(),
        source,
    })?;
    read_data_from(text.as_slice(), &shown, plant, opts)
}

/// [`read_data`] from bytes in memory; `origin` names them in errors.
pub fn read_data_from(
    bytes: &[u8],
    origin: &str,
    plant: &Plant,
    opts: &LogOptions,
) -> Result<Log, KoopmanError> {
    let first_line = bytes.split(|b| *b == b'\n').next().unwrap_or_default();
    let header: Vec<String> = String::from_utf8_lossy(first_line)
        .split(',')
        .map(|s| s.trim().to_owned())
        .collect();
    if is_transition_header(&header, plant) {
        let w = opts.default_w.unwrap_or(super::data::PAPER_W0);
        let data = super::data::read_csv_from(bytes, origin, plant, w)?;
        return Ok(Log {
            data,
            period_s: None,
        });
    }
    read_log_from(bytes, origin, &SignalNames::of(plant), opts)
}

/// Reads a log over the signals `names` from `reader`; `origin` names it in errors (every
/// error names the file, the line and the column).
pub fn read_log_from(
    reader: impl std::io::Read,
    origin: &str,
    names: &SignalNames,
    opts: &LogOptions,
) -> Result<Log, KoopmanError> {
    let (mut rdr, header) = super::data::open_csv(reader, origin)?;
    let csv_err = |source| KoopmanError::Csv {
        path: origin.to_owned(),
        source,
    };
    for (i, h) in header.iter().enumerate() {
        if let Some(j) = header.iter().skip(i + 1).position(|o| o == h) {
            return Err(DataError::LogDuplicateColumn {
                path: origin.to_owned(),
                column: h.clone(),
                first: i + 1,
                second: i + j + 2,
            }
            .into());
        }
    }
    let find = |name: &str| header.iter().position(|h| h == name);
    let required: Vec<&String> = names
        .states
        .iter()
        .chain(&names.inputs)
        .chain(&names.disturbances)
        .collect();
    let missing = |column: &str| -> KoopmanError {
        DataError::LogMissingColumn {
            path: origin.to_owned(),
            column: column.to_owned(),
            expected: required
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", "),
        }
        .into()
    };
    let column_of = |name: &String| find(name).ok_or_else(|| missing(name));
    let states = names
        .states
        .iter()
        .map(column_of)
        .collect::<Result<Vec<_>, _>>()?;
    let inputs = names
        .inputs
        .iter()
        .map(column_of)
        .collect::<Result<Vec<_>, _>>()?;
    // A disturbance column may be missing when a default is given.
    let disturbances: Vec<Option<usize>> = names
        .disturbances
        .iter()
        .map(|name| match (find(name), opts.default_w) {
            (Some(c), _) => Ok(Some(c)),
            (None, Some(_)) => Ok(None),
            (None, None) => Err(missing(name)),
        })
        .collect::<Result<_, _>>()?;
    let time = find(TIME_COLUMN);
    let episode_col = find(EPISODE_COLUMN);
    let default_w = opts.default_w.unwrap_or(0.0);

    let mut data = Transitions::new(names.clone());
    let mut period_s = opts.period_s;
    // Two samples' buffers, swapped row by row: reading allocates nothing per row.
    let mut previous: Option<Sample> = None;
    let mut current = Sample::default();
    let mut episode = 0usize;
    let mut record = csv::ByteRecord::new();
    while rdr.read_byte_record(&mut record).map_err(csv_err)? {
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != header.len() {
            return Err(KoopmanError::CsvColumns {
                path: origin.to_owned(),
                line,
                expected: header.len(),
                got: record.len(),
            });
        }
        // The column's name is copied only into an error: a log has millions of cells.
        let number = |c: usize| -> Result<f64, KoopmanError> {
            let column = header.get(c).map_or("", String::as_str);
            super::data::finite_field(record.get(c).unwrap_or_default(), origin, line, column)
        };
        let fill = |out: &mut Vec<f64>, columns: &[usize]| -> Result<(), KoopmanError> {
            out.clear();
            for c in columns {
                out.push(number(*c)?);
            }
            Ok(())
        };
        fill(&mut current.x, &states)?;
        fill(&mut current.u, &inputs)?;
        current.w.clear();
        for c in &disturbances {
            current.w.push(c.map_or(Ok(default_w), number)?);
        }
        current.time = time.map(number).transpose()?.unwrap_or(0.0);
        let label = episode_col
            .and_then(|c| record.get(c))
            .unwrap_or_default()
            .trim_ascii();
        let continues = previous.as_ref().is_some_and(|p| p.label == label);
        if !continues {
            // The label is copied only where an episode starts.
            current.label.clear();
            current.label.extend_from_slice(label);
        }
        match &mut previous {
            Some(p) if continues => {
                std::mem::swap(&mut current.label, &mut p.label);
                if time.is_some() {
                    let (t, t_prev) = (current.time, p.time);
                    let dt = t - t_prev;
                    let h = *period_s.get_or_insert(dt);
                    if !(h > 0.0 && (dt - h).abs() <= TIME_GRID_TOLERANCE * h) {
                        return Err(DataError::LogTimeGrid {
                            path: origin.to_owned(),
                            line,
                            time: t,
                            previous: t_prev,
                            period_s: h,
                        }
                        .into());
                    }
                }
                data.push(&p.x, &p.u, &p.w, &current.x, episode)?;
            }
            Some(_) => episode += 1,
            None => {}
        }
        match &mut previous {
            Some(p) => std::mem::swap(p, &mut current),
            None => previous = Some(std::mem::take(&mut current)),
        }
    }
    Ok(Log {
        data,
        period_s: if time.is_some() {
            period_s
        } else {
            opts.period_s
        },
    })
}

/// Writes transitions as a log: `episode,time,` the states, the inputs and the
/// disturbances, one row per sample (the last sample of each episode repeats its last
/// inputs). Read back by [`read_log_from`].
pub fn write_log(
    out: &mut dyn std::io::Write,
    data: &Transitions,
    period_s: f64,
) -> std::io::Result<()> {
    let n = &data.names;
    let header: Vec<&str> = [EPISODE_COLUMN, TIME_COLUMN]
        .into_iter()
        .chain(n.states.iter().map(String::as_str))
        .chain(n.inputs.iter().map(String::as_str))
        .chain(n.disturbances.iter().map(String::as_str))
        .collect();
    writeln!(out, "{}", header.join(","))?;
    let row = |out: &mut dyn std::io::Write,
               e: usize,
               k: usize,
               x: &[f64],
               u: &[f64],
               w: &[f64]|
     -> std::io::Result<()> {
        let fields: Vec<String> = x
            .iter()
            .chain(u)
            .chain(w)
            .map(|v| format!("{v:e}"))
            .collect();
        writeln!(out, "{e},{:e},{}", k as f64 * period_s, fields.join(","))
    };
    let len = data.len();
    let mut k = 0;
    for i in 0..len {
        let (Some(x0), Some(u), Some(w), Some(x1), Some(&e)) = (
            data.x0.get(i),
            data.u.get(i),
            data.w.get(i),
            data.x1.get(i),
            data.episode.get(i),
        ) else {
            break;
        };
        row(out, e, k, x0, u, w)?;
        k += 1;
        if data.episode.get(i + 1) != Some(&e) {
            row(out, e, k, x1, u, w)?;
            k = 0;
        }
    }
    Ok(())
}
