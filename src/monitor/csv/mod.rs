//! Trace text → samples: a CSV file (a header row, time in seconds in the first column, one
//! column per signal by name, extra columns ignored) or JSON lines (`{"time": 0, "y": 41}`
//! per line), rows uniformly spaced at the spec's period.
//!
//! [`TraceReader`] streams the rows one at a time without allocating per row: a common row
//! is parsed where it stands in the input's buffer, anything else through one reused line
//! buffer, cells split in place and parsed from bytes; `stlc monitor --follow` feeds them to
//! the [`Online`](super::Online) monitor. For the offline monitor, [`read_csv_bytes`] parses a
//! whole trace in memory (a file mapped by [`read_csv_file`]) on every core into a [`Trace`],
//! with the same rows and the same first error.

use std::io::{BufRead, Read};

use rayon::prelude::*;

use crate::hir::{SignalId, Spec};

use super::error::{
    CsvRead, DuplicateColumn, EmptyTrace, LineTooLong, MissingColumn, MonitorError, NonUniformTime,
    ReadTrace, UnsortedTime,
};
use super::trace::Trace;

mod blocks;
mod rows;

use rows::{RowEnd, parse_csv_row, parse_json_row, parse_plain_row, split_cells};

/// Largest accepted distance of a time stamp from its grid point `t0 + k * period`, as a
/// fraction of the period. Time stamps written with four or more significant digits per
/// period pass; a missing or duplicated row (off by a whole period) or a wrong `period`
/// (the error grows with every row) is caught.
pub const TIME_TOLERANCE: f64 = 1e-3;

/// Longest accepted line of a trace, in bytes. A row of a few hundred signals in full
/// precision takes a few kilobytes; a megabyte without a line break is not a trace (a
/// binary file, `/dev/zero`), and the bound keeps the reader's memory bounded on any input.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Bytes asked of the input per read by [`read_csv`]: a good share of a megabyte per system
/// call, and a check for an overlong line after each.
const READ_CHUNK_BYTES: usize = 256 * 1024;

/// A trace read from CSV, with its time column.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvTrace {
    /// The signals.
    pub trace: Trace,
    /// The first column, in seconds, one entry per sample.
    pub times: Vec<f64>,
}

/// Reads the columns of `signals` (named as in `spec`) from CSV text (or JSON lines). `path`
/// names the input in messages. Sample 0 is the first row, whatever its time.
///
/// The input is read whole into memory, then parsed as [`read_csv_bytes`] does; reading
/// stops at a line longer than [`MAX_LINE_BYTES`], so an input without line breaks
/// (`/dev/zero`) is an error, not an unbounded allocation. A file on disk is read faster by
/// [`read_csv_file`], which maps it.
///
/// Errors, with line and column: malformed CSV, a missing or duplicated column, a cell that
/// is not a finite number, times that do not increase or are off the period grid by more
/// than [`TIME_TOLERANCE`], a line longer than [`MAX_LINE_BYTES`], no rows at all, and the
/// input failing to be read.
pub fn read_csv(
    mut input: impl Read,
    path: &str,
    spec: &Spec,
    signals: &[SignalId],
) -> Result<CsvTrace, MonitorError> {
    let mut bytes = Vec::new();
    // Bytes since the last line break: past the line limit, the rest need not be read.
    let mut line_so_far = 0;
    while line_so_far <= MAX_LINE_BYTES {
        let before = bytes.len();
        let read = (&mut input)
            .take(READ_CHUNK_BYTES as u64)
            .read_to_end(&mut bytes)
            .map_err(|source| ReadTrace {
                path: path.to_owned(),
                source,
            })?;
        if read == 0 {
            break;
        }
        let fresh = bytes.get(before..).unwrap_or_default();
        line_so_far = match fresh.iter().rposition(|&b| b == b'\n') {
            Some(last) => fresh.len() - last - 1,
            None => line_so_far + fresh.len(),
        };
    }
    read_csv_bytes(&bytes, path, spec, signals)
}

/// [`read_csv`] of a file, mapped into memory rather than copied: the kernel's cached pages
/// are parsed where they are. A file that cannot be mapped, or that the kernel reports empty
/// (files in `/proc` do, whatever they hold), is read as [`read_csv`] reads.
///
/// The file must not be truncated while it is read (a concurrent writer that appends is
/// harmless: the map ends at the length the file had when it was opened). `stlc monitor
/// --follow` is the way to read a file that is still being written.
///
/// Errors: as [`read_csv`].
pub fn read_csv_file(
    file: &std::fs::File,
    path: &str,
    spec: &Spec,
    signals: &[SignalId],
) -> Result<CsvTrace, MonitorError> {
    // SAFETY: the map is read-only and private; its bytes change under it only if another
    // process writes the file in place, and reading a truncated page raises SIGBUS. Both are
    // outside what a trace file on disk is used for, and the documented contract above (the
    // same one ripgrep makes for its mapped reads).
    match unsafe { memmap2::MmapOptions::new().populate().map(file) } {
        Ok(map) if !map.is_empty() => read_csv_bytes(&map, path, spec, signals),
        _ => read_csv(file, path, spec, signals),
    }
}

/// [`read_csv`] of text already in memory: the header read by [`TraceReader`], the rows of a
/// CSV trace parsed on every core (`blocks.rs`), those of JSON lines one by one.
///
/// Errors: as [`read_csv`].
pub fn read_csv_bytes(
    bytes: &[u8],
    path: &str,
    spec: &Spec,
    signals: &[SignalId],
) -> Result<CsvTrace, MonitorError> {
    let mut reader = TraceReader::new(bytes, path, spec, signals)?;
    // The layout is cloned once so that the rows can be read through `&mut reader`.
    let layout = reader.layout.clone();
    let (times, values) = match &layout {
        Layout::Csv(columns) => reader.rest_in_parallel(columns)?,
        Layout::Jsonl { .. } => {
            let mut times: Vec<f64> = Vec::new();
            let mut values: Vec<Vec<f64>> = vec![Vec::new(); signals.len()];
            let mut row = vec![0.0; signals.len()];
            while let Some(time) = reader.next_row(&mut row)? {
                times.push(time);
                for (column, &v) in values.iter_mut().zip(&row) {
                    column.push(v);
                }
            }
            (times, values)
        }
    };
    if times.is_empty() {
        return Err(EmptyTrace.into());
    }
    let trace = Trace::with_len(times.len(), signals.iter().copied().zip(values))?;
    Ok(CsvTrace { trace, times })
}

/// How the rows are written.
#[derive(Clone, Debug)]
enum Layout {
    /// CSV, by its header.
    Csv(Columns),
    /// JSON lines: the key of each signal, in row order.
    Jsonl { names: Vec<String> },
}

/// The columns of a CSV trace: `slots[f]` is the position in the row of the signal in field
/// `f` (`None` for fields not read), `width` the number of fields of the header.
#[derive(Clone, Debug)]
struct Columns {
    time_name: String,
    slots: Vec<Option<usize>>,
    names: Vec<String>,
    width: usize,
}

/// A streaming reader of trace rows. The layout is taken from the first non-empty line:
/// a JSON object starts JSON lines, anything else is a CSV header.
#[derive(Debug)]
pub struct TraceReader<R> {
    input: R,
    path: String,
    line: Vec<u8>,
    line_no: u64,
    layout: Layout,
    /// The first JSON line, read to detect the layout and not yet returned.
    pending: bool,
    period: f64,
    first_time: Option<f64>,
    previous: f64,
    rows: u64,
}

impl<R: BufRead> TraceReader<R> {
    /// Reads the header (or the first JSON line) and finds the columns of `signals`.
    ///
    /// Errors: an empty input, a header without columns, a missing or duplicated column.
    pub fn new(
        input: R,
        path: &str,
        spec: &Spec,
        signals: &[SignalId],
    ) -> Result<TraceReader<R>, MonitorError> {
        let names: Vec<String> = signals
            .iter()
            .map(|id| spec.signals.get(id.index()).map_or("", |s| s.name.as_str()))
            .map(str::to_owned)
            .collect();
        let mut reader = TraceReader {
            input,
            path: path.to_owned(),
            line: Vec::new(),
            line_no: 0,
            layout: Layout::Jsonl {
                names: names.clone(),
            },
            pending: false,
            period: spec.period_s,
            first_time: None,
            previous: f64::NEG_INFINITY,
            rows: 0,
        };
        if !reader.next_line()? {
            return Err(reader.malformed("the file is empty"));
        }
        if reader.line.first() == Some(&b'{') {
            reader.pending = true;
            return Ok(reader);
        }
        let header = std::str::from_utf8(&reader.line)
            .map_err(|_| reader.malformed("the header row is not UTF-8 text"))?;
        let header: Vec<String> = split_cells(header.as_bytes())
            .map(|cell| String::from_utf8_lossy(cell).into_owned())
            .collect();
        let time_name = match header.first() {
            Some(name) if !name.is_empty() || header.len() > 1 => name.clone(),
            _ => return Err(reader.malformed("the header row is empty")),
        };
        let mut slots = vec![None; header.len()];
        for (position, name) in names.iter().enumerate() {
            // stlc's own traces prefix a name by its role where the plant uses it for a state
            // and an output (`x:t1`, `y:t1`); without a bare column the output is read, as
            // the closed loop judges it, then the state.
            let column = [name.clone(), format!("y:{name}"), format!("x:{name}")]
                .into_iter()
                .find(|c| header.iter().skip(1).any(|h| h == c))
                .unwrap_or_else(|| name.clone());
            let mut found = header
                .iter()
                .enumerate()
                .skip(1)
                .filter(|(_, h)| **h == column)
                .map(|(f, _)| f);
            let Some(field) = found.next() else {
                return Err(MissingColumn {
                    path: path.to_owned(),
                    name: name.clone(),
                    help: missing_column_help(spec, name, &header),
                }
                .into());
            };
            if let Some(second) = found.next() {
                return Err(DuplicateColumn {
                    path: path.to_owned(),
                    name: name.clone(),
                    first: field + 1,
                    second: second + 1,
                }
                .into());
            }
            if let Some(slot) = slots.get_mut(field) {
                *slot = Some(position);
            }
        }
        reader.layout = Layout::Csv(Columns {
            time_name,
            width: header.len(),
            slots,
            names,
        });
        Ok(reader)
    }

    /// Reads the next row into `values` (one per signal, in the order given to
    /// [`TraceReader::new`]) and returns its time, or `None` at the end of the input.
    ///
    /// Errors: as [`read_csv`], for this row.
    pub fn next_row(&mut self, values: &mut [f64]) -> Result<Option<f64>, MonitorError> {
        if let (false, Layout::Csv(Columns { slots, width, .. })) = (self.pending, &self.layout) {
            // Most rows are read in place from the input's buffer, without a copy into
            // `self.line`; anything unusual takes the line path below, which reads and
            // reports it.
            let buffer = self.input.fill_buf().map_err(|source| ReadTrace {
                path: self.path.clone(),
                source,
            })?;
            if let Some((time, used)) =
                parse_plain_row(buffer, RowEnd::LineBreak, slots, *width, values)
            {
                self.input.consume(used);
                self.line_no += 1;
                self.check_time(time)?;
                return Ok(Some(time));
            }
        }
        if !std::mem::take(&mut self.pending) && !self.next_line()? {
            return Ok(None);
        }
        let time = match &self.layout {
            Layout::Csv(columns) => {
                parse_csv_row(&self.line, &self.path, self.line_no, columns, values)?
            }
            Layout::Jsonl { names } => {
                parse_json_row(&self.line, &self.path, self.line_no, names, values)?
            }
        };
        self.check_time(time)?;
        Ok(Some(time))
    }

    /// The time of the first row, once read.
    pub fn first_time(&self) -> Option<f64> {
        self.first_time
    }

    /// The next non-empty line into `self.line`, without its line break; `false` at the end.
    fn next_line(&mut self) -> Result<bool, MonitorError> {
        loop {
            self.line.clear();
            let read = (&mut self.input)
                .take(MAX_LINE_BYTES as u64 + 1)
                .read_until(b'\n', &mut self.line)
                .map_err(|source| ReadTrace {
                    path: self.path.clone(),
                    source,
                })?;
            if read == 0 {
                return Ok(false);
            }
            self.line_no += 1;
            if self.line.last() == Some(&b'\n') {
                self.line.pop();
            } else if self.line.len() > MAX_LINE_BYTES {
                return Err(LineTooLong {
                    path: self.path.clone(),
                    line: self.line_no,
                    limit: MAX_LINE_BYTES,
                }
                .into());
            }
            if self.line.last() == Some(&b'\r') {
                self.line.pop();
            }
            if !self.line.iter().all(u8::is_ascii_whitespace) {
                return Ok(true);
            }
        }
    }

    fn check_time(&mut self, time: f64) -> Result<(), MonitorError> {
        if let Some(first) = self.first_time {
            if let Some(fault) = time_fault(first, self.previous, self.rows, time, self.period) {
                return Err(self.time_error(fault, self.line_no, time, self.previous));
            }
        } else {
            self.first_time = Some(time);
        }
        self.previous = time;
        self.rows += 1;
        Ok(())
    }

    /// The error of `fault` at `time` on `line`, after a row at `previous`.
    fn time_error(&self, fault: TimeFault, line: u64, time: f64, previous: f64) -> MonitorError {
        let period = self.period;
        match fault {
            TimeFault::Unsorted => UnsortedTime {
                path: self.path.clone(),
                line,
                time,
                previous,
            }
            .into(),
            TimeFault::OffGrid { expected } => NonUniformTime {
                path: self.path.clone(),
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
            .into(),
        }
    }

    fn malformed(&self, message: &str) -> MonitorError {
        CsvRead {
            path: self.path.clone(),
            message: message.to_owned(),
        }
        .into()
    }
}

impl TraceReader<&[u8]> {
    /// The remaining rows of a CSV trace in memory, parsed on every core ([`blocks`]), and
    /// the time grid checked on every core afterwards. The same rows and the same first
    /// error as [`TraceReader::next_row`] until the end.
    fn rest_in_parallel(
        &mut self,
        columns: &Columns,
    ) -> Result<(Vec<f64>, Vec<Vec<f64>>), MonitorError> {
        // Line numbers of the rows count from the header's.
        let header_line = self.line_no;
        let (rows, bad) = blocks::read_rows(std::mem::take(&mut self.input), columns);
        // The rows before a bad line are checked first: the first error in the file is the
        // one reported, as the streaming reader does.
        let times = &rows.times;
        if let Some(&first) = times.first() {
            let period = self.period;
            // Row `r >= 1`'s fault, with its time and the time before.
            let fault_at = |r: usize| {
                let (&previous, &time) = (times.get(r - 1)?, times.get(r)?);
                time_fault(first, previous, r as u64, time, period).map(|f| (f, time, previous))
            };
            // Rows 1.. in runs, each scanned in order by one task: the first run with a fault
            // holds the first fault.
            let runs = times.len().div_ceil(TIME_CHECK_ROWS_PER_TASK);
            let fault = (0..runs).into_par_iter().find_map_first(|run| {
                let start = (run * TIME_CHECK_ROWS_PER_TASK).max(1);
                let end = ((run + 1) * TIME_CHECK_ROWS_PER_TASK).min(times.len());
                (start..end).find_map(|r| fault_at(r).map(|f| (r, f)))
            });
            if let Some((r, (fault, time, previous))) = fault {
                let line = header_line + rows.line_of(r) + 1;
                return Err(self.time_error(fault, line, time, previous));
            }
        }
        if let Some(blocks::BadLine { offset, text }) = bad {
            let line = header_line + offset + 1;
            if text.len() > MAX_LINE_BYTES {
                return Err(LineTooLong {
                    path: self.path.clone(),
                    line,
                    limit: MAX_LINE_BYTES,
                }
                .into());
            }
            let mut values = vec![0.0; columns.names.len()];
            return Err(parse_csv_row(&text, &self.path, line, columns, &mut values)
                .err()
                .unwrap_or_else(|| self.malformed("a row could not be read twice alike")));
        }
        Ok((rows.times, rows.columns))
    }
}

/// Rows of time stamps checked by one task of the parallel check: enough that handing the
/// task to a core costs little beside it (a few nanoseconds a row).
const TIME_CHECK_ROWS_PER_TASK: usize = 1 << 16;

/// Why a row's time is wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
enum TimeFault {
    /// Not after the row before.
    Unsorted,
    /// Farther than [`TIME_TOLERANCE`] periods from its grid point, `expected`.
    OffGrid { expected: f64 },
}

/// What is wrong with `time`, the time of row `row` (from 0), after a row at `previous`, on
/// the grid that starts at `first` with `period`; `None` if it is right.
fn time_fault(first: f64, previous: f64, row: u64, time: f64, period: f64) -> Option<TimeFault> {
    if time <= previous {
        return Some(TimeFault::Unsorted);
    }
    // u64 -> f64 is exact below 2^53 rows.
    let expected = first + row as f64 * period;
    ((time - expected).abs() > TIME_TOLERANCE * period).then_some(TimeFault::OffGrid { expected })
}

fn missing_column_help(spec: &Spec, name: &str, header: &[String]) -> String {
    let signals: Vec<&String> = header.iter().skip(1).collect();
    // A column named after another declared signal is that signal, not a typo of this one.
    let unclaimed = signals
        .iter()
        .map(|h| h.as_str())
        .filter(|h| spec.signal_by_name(h).is_none());
    let closest = crate::text::closest(name, unclaimed);
    let list = signals
        .iter()
        .map(|h| format!("`{}`", crate::diag::printable(h)))
        .collect::<Vec<_>>()
        .join(", ");
    let present = if list.is_empty() {
        "the file has only the time column".to_owned()
    } else {
        format!("the signal columns are {list}")
    };
    match closest {
        Some(h) => format!("did you mean `{}`? {present}", crate::diag::printable(h)),
        None => format!("add a column `{name}`; {present}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The rows of `text` read one at a time by the streaming reader (what `--follow` does),
    /// or its error message.
    fn streamed(text: &[u8], spec: &Spec, signals: &[SignalId]) -> Result<CsvTrace, String> {
        let mut reader =
            TraceReader::new(text, "t.csv", spec, signals).map_err(|e| e.to_string())?;
        let mut times = Vec::new();
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); signals.len()];
        let mut row = vec![0.0; signals.len()];
        while let Some(time) = reader.next_row(&mut row).map_err(|e| e.to_string())? {
            times.push(time);
            for (column, &v) in values.iter_mut().zip(&row) {
                column.push(v);
            }
        }
        if times.is_empty() {
            return Err(MonitorError::from(EmptyTrace).to_string());
        }
        let trace = Trace::with_len(times.len(), signals.iter().copied().zip(values))
            .map_err(|e| e.to_string())?;
        Ok(CsvTrace { trace, times })
    }

    /// One line of a trace over `time,x,note,y`: mostly plain rows, sometimes blank lines,
    /// spaces, quotes, CRLF, a bad cell or a time off the grid.
    fn line(k: usize) -> impl Strategy<Value = String> {
        let t = k as f64;
        prop_oneof![
            8 => (-1e3..1e3f64, -1e3..1e3f64).prop_map(move |(x, y)| format!("{t},{x},a,{y}\n")),
            1 => Just("\n".to_owned()),
            1 => Just("  \r\n".to_owned()),
            1 => (-1e3..1e3f64).prop_map(move |x| format!(" {t} , \"{x}\" ,\"b,c\", 2\r\n")),
            1 => Just(format!("{t},oops,a,1\n")),
            1 => Just(format!("{},1,a,1\n", t + 0.5)),
            1 => Just(format!("{t},1,a\n")),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn the_block_reader_reads_what_the_streaming_reader_reads(
            lines in (1usize..60).prop_flat_map(|n| {
                (0..n).map(line).collect::<Vec<_>>()
            }),
            final_break in any::<bool>(),
        ) {
            let spec = crate::check_str(
                "t.stl",
                "period 1 s;\noutput x;\noutput y;\nspec p = x >= 0;\n",
                &crate::CheckOptions::default(),
            )
            .unwrap_or_else(|e| panic!("{e:?}"));
            let signals = [SignalId(0), SignalId(1)];
            let mut text = String::from("time,x,note,y\n");
            // Rows count from 0 whatever the line: number the plain rows by their row.
            text.extend(lines);
            if !final_break && text.ends_with('\n') {
                text.pop();
            }
            let blocks = read_csv(text.as_bytes(), "t.csv", &spec, &signals)
                .map_err(|e| e.to_string());
            let stream = streamed(text.as_bytes(), &spec, &signals);
            prop_assert_eq!(blocks, stream);
        }
    }

    #[test]
    fn across_blocks_the_block_reader_reads_what_the_streaming_reader_reads() {
        let spec = crate::check_str(
            "t.stl",
            "period 1 s;\noutput x;\nspec p = x >= 0;\n",
            &crate::CheckOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{e:?}"));
        let signals = [SignalId(0)];
        // About 9 MB: three blocks, with blank lines and CRLF rows scattered through them.
        let mut text = String::from("time,x\n");
        for k in 0..600_000u32 {
            match k % 9973 {
                0 => text.push_str(&format!("\n{k},{}\r\n", f64::from(k) * 0.125)),
                1 => text.push_str(&format!("{k}, {}\n", -f64::from(k))),
                _ => text.push_str(&format!("{k},{}\n", f64::from(k).sin())),
            }
        }
        let stream = streamed(text.as_bytes(), &spec, &signals);
        let blocks = read_csv(text.as_bytes(), "t.csv", &spec, &signals).map_err(|e| e.to_string());
        assert_eq!(blocks.as_ref().map(|t| t.times.len()), Ok(600_000));
        assert_eq!(blocks, stream);
        // A row off the grid in the last block is reported at its line.
        text.push_str("600000.5,1\n");
        let stream = streamed(text.as_bytes(), &spec, &signals);
        let blocks = read_csv(text.as_bytes(), "t.csv", &spec, &signals).map_err(|e| e.to_string());
        assert!(
            stream.as_ref().is_err_and(|e| e.contains("line 600063")),
            "{stream:?}"
        );
        assert_eq!(blocks, stream);
    }
}
