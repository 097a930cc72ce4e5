//! [`CycleRecord`]s → the trace file, one row per cycle, flushed as it is written (a run that
//! is stopped loses no cycle). The columns are those of `stlc mpc --duration`'s
//! `signals.csv` that `stlc monitor` reads (`t`, the signals by name, `status`, `plan_ms`),
//! then the loop's own: `predicted_robustness`, `fault`, `write`, `lag_ms`, `cycle_ms`,
//! `late`, `wall_s`.

use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::ServeError;
use super::bind::Bound;
use super::cycle::CycleRecord;

/// An open trace file.
pub(crate) struct TraceWriter {
    path: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
}

/// CSV cell text: quoted when it holds a comma, a quote or a line break.
fn cell(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}

/// A number, empty when not finite (nothing was read).
fn number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

impl TraceWriter {
    /// Creates `path` and writes the header for `bound`'s signals. A state named like an
    /// input or disturbance is written `x:NAME` (the monitor reads the bare name first, then
    /// `y:`, then `x:`).
    pub(crate) fn create(path: &Path, bound: &Bound) -> Result<TraceWriter, ServeError> {
        let error = |source| ServeError::Trace {
            path: path.display().to_string(),
            source,
        };
        let file = std::fs::File::create(path).map_err(error)?;
        let mut w = TraceWriter {
            path: path.to_owned(),
            file: std::io::BufWriter::new(file),
        };
        let others: Vec<&str> = bound
            .inputs
            .iter()
            .map(|i| i.name.as_str())
            .chain(bound.disturbances.iter().map(|d| d.name.as_str()))
            .collect();
        let mut header = String::from("t");
        for s in &bound.states {
            if others.contains(&s.name.as_str()) {
                let _ = write!(header, ",{}", cell(&format!("x:{}", s.name)));
            } else {
                let _ = write!(header, ",{}", cell(&s.name));
            }
        }
        for name in others {
            let _ = write!(header, ",{}", cell(name));
        }
        header.push_str(
            ",status,plan_ms,predicted_robustness,fault,write,lag_ms,cycle_ms,late,wall_s\n",
        );
        w.write(header.as_bytes())?;
        Ok(w)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), ServeError> {
        let path = &self.path;
        self.file
            .write_all(bytes)
            .and_then(|()| self.file.flush())
            .map_err(|source| ServeError::Trace {
                path: path.display().to_string(),
                source,
            })
    }

    /// Flushes the file to the disk and closes it (the end of a run, stopped or not).
    pub(crate) fn close(mut self) -> Result<(), ServeError> {
        let path = self.path.display().to_string();
        self.file
            .flush()
            .and_then(|()| self.file.get_ref().sync_all())
            .map_err(|source| ServeError::Trace { path, source })
    }

    /// Appends and flushes the row of `record`; its time is `cycle * spec_period_s`.
    pub(crate) fn append(
        &mut self,
        record: &CycleRecord,
        spec_period_s: f64,
    ) -> Result<(), ServeError> {
        // Cycle counts stay far below 2^53: the conversion is exact.
        let t = record.cycle as f64 * spec_period_s;
        let mut row = format!("{t}");
        for v in record
            .states
            .iter()
            .chain(&record.inputs)
            .chain(&record.disturbances)
        {
            let _ = write!(row, ",{}", number(*v));
        }
        let fault = record
            .fault
            .as_ref()
            .map(ToString::to_string)
            .unwrap_or_default();
        let _ = writeln!(
            row,
            ",{},{:.4},{},{},{},{:.4},{:.4},{},{:.6}",
            cell(&record.status),
            record.plan_s * 1e3,
            record.predicted_robustness.map(number).unwrap_or_default(),
            cell(&fault),
            cell(&record.write.to_string()),
            record.lag_s * 1e3,
            record.cycle_s * 1e3,
            u8::from(record.late),
            record.wall_s,
        );
        self.write(row.as_bytes())
    }
}
