//! Disturbance time series from CSV: text → [`DisturbanceSeries`] → values at any time
//! (linear interpolation) and per-sample forecasts.
//!
//! The file has a header row; the first column is time in seconds (any name), then one column
//! per disturbance by name (extra columns are ignored, so one file can serve several plants).
//! Times must increase strictly; every cell must be a finite number.
//!
//! **Interpolation rule.** Between two rows a value is interpolated linearly in time; at a row
//! it is that row's value exactly. Before the first row or after the last the series is
//! undefined: [`DisturbanceSeries::at`] returns [`SeriesError::OutOfRange`] unless the series
//! was told to hold its end values ([`Extrapolation::Hold`]). A simulated plant holds each
//! sample's value over its period (zero-order hold), and the controller's forecast for sample
//! `k + j` is the same value, so in simulation the forecast is exact.

use std::io::Read;
use std::path::Path;

use super::error::SeriesError;

/// What a series gives outside the time span of its rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Extrapolation {
    /// An error ([`SeriesError::OutOfRange`]): a run longer than its data is a mistake.
    #[default]
    Error,
    /// The first row's values before it, the last row's after it.
    Hold,
}

/// Disturbance values over time, one column per disturbance.
#[derive(Clone, Debug, PartialEq)]
pub struct DisturbanceSeries {
    names: Vec<String>,
    times_s: Vec<f64>,
    /// `rows[r][d]`: disturbance `d` at `times_s[r]`.
    rows: Vec<Vec<f64>>,
    extrapolation: Extrapolation,
}

impl DisturbanceSeries {
    /// Reads the columns `names` (in that order) from a CSV file.
    pub fn load(path: &Path, names: &[&str]) -> Result<DisturbanceSeries, SeriesError> {
        let shown = path.display().to_string();
        // Read whole: a directory opens fine on Unix and fails only on the first read,
        // which must be reported as I/O, not as malformed CSV.
        let text = std::fs::read(path).map_err(|source| SeriesError::Io {
            path: shown.clone(),
            source,
        })?;
        DisturbanceSeries::from_reader(text.as_slice(), &shown, names)
    }

    /// Reads the columns `names` from CSV text; `origin` names the input in messages.
    pub fn from_reader(
        input: impl Read,
        origin: &str,
        names: &[&str],
    ) -> Result<DisturbanceSeries, SeriesError> {
        let csv_error = |source: csv::Error| SeriesError::Csv {
            path: origin.to_owned(),
            line: source.position().map(csv::Position::line),
            source,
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
        let mut columns = Vec::with_capacity(names.len());
        for name in names {
            // The first column is time, whatever its name.
            let found = header.iter().skip(1).position(|h| h == name);
            match found {
                Some(i) => columns.push(i + 1),
                None => {
                    return Err(SeriesError::MissingColumn {
                        path: origin.to_owned(),
                        name: (*name).to_owned(),
                        available: header
                            .iter()
                            .skip(1)
                            .map(|h| format!("`{h}`"))
                            .collect::<Vec<_>>()
                            .join(", "),
                    });
                }
            }
        }
        let mut times_s: Vec<f64> = Vec::new();
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(csv_error)?;
            let line = record.position().map_or(0, csv::Position::line);
            let number = |i: usize| -> Result<f64, SeriesError> {
                let text = record.get(i).unwrap_or("");
                text.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| SeriesError::NotANumber {
                        path: origin.to_owned(),
                        line,
                        column: header.get(i).cloned().unwrap_or_default(),
                        text: text.to_owned(),
                    })
            };
            let t = number(0)?;
            if let Some(&previous) = times_s.last() {
                if t <= previous {
                    return Err(SeriesError::NonMonotoneTime {
                        path: origin.to_owned(),
                        line,
                        time_s: t,
                        previous_s: previous,
                    });
                }
            }
            let row = columns
                .iter()
                .map(|&i| number(i))
                .collect::<Result<Vec<_>, _>>()?;
            times_s.push(t);
            rows.push(row);
        }
        if rows.is_empty() {
            return Err(SeriesError::Empty {
                path: origin.to_owned(),
            });
        }
        Ok(DisturbanceSeries {
            names: names.iter().map(|n| (*n).to_owned()).collect(),
            times_s,
            rows,
            extrapolation: Extrapolation::Error,
        })
    }

    /// Disturbances that never change: each `(name, value)` at every time (one row, held
    /// before and after it). A run with a constant disturbance, like the paper's outside
    /// temperature, is driven by such a series.
    pub fn constant(signals: &[(&str, f64)]) -> DisturbanceSeries {
        DisturbanceSeries {
            names: signals.iter().map(|(n, _)| (*n).to_owned()).collect(),
            times_s: vec![0.0],
            rows: vec![signals.iter().map(|(_, v)| *v).collect()],
            extrapolation: Extrapolation::Hold,
        }
    }

    /// Disturbances given per sample: `columns[d][k]` is `names[d]` at time `k * period_s`
    /// (`period_s > 0`). A column shorter than the longest holds its last value to the end,
    /// and the series holds its end values beyond ([`Extrapolation::Hold`]), as a scenario of
    /// a study gives them; columns beyond `names` are ignored. Errors: a name without a
    /// column ([`SeriesError::MissingColumn`], `origin` naming the data), a column without
    /// values ([`SeriesError::Empty`], named after the disturbance), a value that is not
    /// finite.
    pub fn per_sample(
        names: &[String],
        columns: &[Vec<f64>],
        period_s: f64,
        origin: &str,
    ) -> Result<DisturbanceSeries, SeriesError> {
        if let Some(name) = names.get(columns.len()) {
            return Err(SeriesError::MissingColumn {
                path: origin.to_owned(),
                name: name.clone(),
                available: names
                    .iter()
                    .take(columns.len())
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let columns = columns.get(..names.len()).unwrap_or(columns);
        for (name, column) in names.iter().zip(columns) {
            if column.is_empty() {
                return Err(SeriesError::Empty { path: name.clone() });
            }
            if let Some((sample, &value)) = column.iter().enumerate().find(|(_, v)| !v.is_finite())
            {
                return Err(SeriesError::NonFiniteSample {
                    name: name.clone(),
                    sample,
                    value,
                });
            }
        }
        let len = columns.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let rows = (0..len)
            .map(|k| {
                columns
                    .iter()
                    .map(|c| c.get(k).or(c.last()).copied().unwrap_or(0.0))
                    .collect()
            })
            .collect();
        Ok(DisturbanceSeries {
            names: names.to_vec(),
            times_s: (0..len).map(|k| k as f64 * period_s).collect(),
            rows,
            extrapolation: Extrapolation::Hold,
        })
    }

    /// The same series with another rule outside its time span.
    pub fn with_extrapolation(mut self, extrapolation: Extrapolation) -> DisturbanceSeries {
        self.extrapolation = extrapolation;
        self
    }

    /// The disturbance names, in column order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The column of disturbance `name` in the rows [`DisturbanceSeries::at`] returns.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The time span `[first, last]` of the rows (s).
    pub fn span_s(&self) -> (f64, f64) {
        let first = self.times_s.first().copied().unwrap_or(0.0);
        let last = self.times_s.last().copied().unwrap_or(first);
        (first, last)
    }

    /// Every disturbance at time `t_s` (s), by the interpolation rule of the module.
    pub fn at(&self, t_s: f64) -> Result<Vec<f64>, SeriesError> {
        let (first, last) = self.span_s();
        let out_of_range = || SeriesError::OutOfRange {
            t_s,
            first_s: first,
            last_s: last,
        };
        if !t_s.is_finite() {
            return Err(out_of_range());
        }
        // Index of the first row at or after t.
        let after = self.times_s.partition_point(|&ti| ti < t_s);
        let (Some(t1), Some(r1)) = (self.times_s.get(after), self.rows.get(after)) else {
            return match (self.extrapolation, self.rows.last()) {
                (Extrapolation::Hold, Some(r)) => Ok(r.clone()),
                _ => Err(out_of_range()),
            };
        };
        if *t1 == t_s {
            return Ok(r1.clone());
        }
        let before = after.checked_sub(1);
        let (Some(t0), Some(r0)) = (
            before.and_then(|i| self.times_s.get(i)),
            before.and_then(|i| self.rows.get(i)),
        ) else {
            return match self.extrapolation {
                Extrapolation::Hold => Ok(r1.clone()),
                Extrapolation::Error => Err(out_of_range()),
            };
        };
        let s = (t_s - t0) / (t1 - t0);
        Ok(r0.iter().zip(r1).map(|(a, b)| a + s * (b - a)).collect())
    }

    /// The disturbances at samples `k, k + 1, .., k + count - 1` of period `period_s`
    /// (sample `k` is time `k * period_s`): `count` rows of one value per disturbance.
    pub fn samples(
        &self,
        k: usize,
        count: usize,
        period_s: f64,
    ) -> Result<Vec<Vec<f64>>, SeriesError> {
        (k..k + count)
            .map(|j| self.at(j as f64 * period_s))
            .collect()
    }
}
