//! The one error type of the monitor: invalid traces, traces that do not fit the spec, and
//! CSV files that cannot be read as a trace; and the warning of a trace too short for a
//! requirement ([`ShortTrace`]). Codes are `stlc::monitor::*`.

use miette::Diagnostic;
use thiserror::Error;

use crate::hir::SignalId;
use crate::span::Span;

/// Everything that can go wrong when building a trace or monitoring a spec over it.
#[derive(Debug, Error, Diagnostic)]
pub enum MonitorError {
    /// See [`EmptyTrace`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    EmptyTrace(#[from] EmptyTrace),
    /// See [`LengthMismatch`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    LengthMismatch(#[from] LengthMismatch),
    /// See [`NonFiniteSample`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    NonFiniteSample(#[from] NonFiniteSample),
    /// See [`DuplicateSignal`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    DuplicateSignal(#[from] DuplicateSignal),
    /// See [`MissingSignal`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    MissingSignal(#[from] MissingSignal),
    /// See [`UnknownFormula`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnknownFormula(#[from] UnknownFormula),
    /// See [`PredicateOverflow`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    PredicateOverflow(#[from] PredicateOverflow),
    /// See [`UnknownRequirement`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnknownRequirement(#[from] UnknownRequirement),
    /// See [`CsvRead`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    CsvRead(#[from] CsvRead),
    /// See [`MissingColumn`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    MissingColumn(#[from] MissingColumn),
    /// See [`BadValue`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    BadValue(#[from] BadValue),
    /// See [`UnsortedTime`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnsortedTime(#[from] UnsortedTime),
    /// See [`NonUniformTime`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    NonUniformTime(#[from] NonUniformTime),
    /// See [`EndOutsideTrace`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    EndOutsideTrace(#[from] EndOutsideTrace),
    /// See [`SampleWidth`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    SampleWidth(#[from] SampleWidth),
    /// See [`DuplicateColumn`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    DuplicateColumn(#[from] DuplicateColumn),
    /// See [`LineTooLong`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    LineTooLong(#[from] LineTooLong),
    /// See [`BadJsonLine`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    BadJsonLine(#[from] BadJsonLine),
    /// See [`ReadTrace`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    ReadTrace(#[from] ReadTrace),
    /// See [`PeriodMismatch`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    PeriodMismatch(#[from] PeriodMismatch),
}

/// A trace sampled every 30 s given to a spec with `period 60 s;`.
#[derive(Debug, Error, Diagnostic)]
#[error("the trace is sampled every {trace_s} s but the spec's period is {spec_s} s")]
#[diagnostic(
    code(stlc::monitor::period_mismatch),
    help("resample the trace to the spec's period, or change the spec's `period`")
)]
pub struct PeriodMismatch {
    /// The trace's sampling period, seconds.
    pub trace_s: f64,
    /// The spec's period, seconds.
    pub spec_s: f64,
}

/// `online.push(&[1.0])` on a monitor whose [`Online::signals`](super::Online::signals) are
/// `x` and `y`.
#[derive(Debug, Error, Diagnostic)]
#[error("a sample has {found} values but the monitor reads {expected} signals")]
#[diagnostic(
    code(stlc::monitor::sample_width),
    help("give one value per signal of the monitor's `signals`, in that order")
)]
pub struct SampleWidth {
    /// Number of signals the monitor reads.
    pub expected: usize,
    /// Number of values given.
    pub found: usize,
}

/// The header `time,y,u,y` for a spec that reads `y`.
#[derive(Debug, Error, Diagnostic)]
#[error("the trace `{path}` has two columns `{name}` (columns {first} and {second})")]
#[diagnostic(
    code(stlc::monitor::duplicate_column),
    help("rename or drop one of them; which one holds `{name}` would be a guess")
)]
pub struct DuplicateColumn {
    /// The file.
    pub path: String,
    /// The repeated column name.
    pub name: String,
    /// Position of its first occurrence (1 = the first column).
    pub first: usize,
    /// Position of the repetition.
    pub second: usize,
}

/// A "line" of a megabyte without a line break: `--trace` naming a binary file, or
/// `/dev/zero` piped into `--follow`.
#[derive(Debug, Error, Diagnostic)]
#[error("line {line} of `{path}` is longer than {limit} bytes")]
#[diagnostic(
    code(stlc::monitor::line_too_long),
    help(
        "a trace is text with one sample per line; check that the input is a CSV or JSON-lines trace"
    )
)]
pub struct LineTooLong {
    /// The file.
    pub path: String,
    /// Line in the file.
    pub line: u64,
    /// The limit, [`MAX_LINE_BYTES`](super::MAX_LINE_BYTES).
    pub limit: usize,
}

/// A JSON line that is not an object: `{"time": 0, "y": 1` (cut short), or `[0, 1]`.
#[derive(Debug, Error, Diagnostic)]
#[error("line {line} of `{path}` is not a JSON object")]
#[diagnostic(
    code(stlc::monitor::bad_json_line),
    help(
        "each line must be an object such as `{{\"time\": 60, \"y\": 41.5}}`, with `time` in seconds and one number per signal"
    )
)]
pub struct BadJsonLine {
    /// The file.
    pub path: String,
    /// Line in the file.
    pub line: u64,
    /// What the JSON parser reported.
    #[source]
    pub source: serde_json::Error,
}

/// A read error in the middle of a trace (a disk error, a closed pipe).
#[derive(Debug, Error, Diagnostic)]
#[error("cannot read the trace `{path}`")]
#[diagnostic(
    code(stlc::monitor::read),
    help("check that the file or pipe is still readable")
)]
pub struct ReadTrace {
    /// The file.
    pub path: String,
    /// The I/O error.
    #[source]
    pub source: std::io::Error,
}

/// A trace without samples: `Trace::new(vec![])`, or a CSV file with a header and no rows.
#[derive(Debug, Error, Diagnostic)]
#[error("the trace has no samples")]
#[diagnostic(
    code(stlc::monitor::empty_trace),
    help("a trace needs at least one sample (one CSV row after the header)")
)]
pub struct EmptyTrace;

/// `Trace::new(vec![(x, vec![1.0, 2.0]), (y, vec![1.0])])`.
#[derive(Debug, Error, Diagnostic)]
#[error("signal #{} has {found} samples but the trace has {expected}", signal.0)]
#[diagnostic(
    code(stlc::monitor::length_mismatch),
    help("every signal of a trace must have one value per sample")
)]
pub struct LengthMismatch {
    /// The signal whose length differs.
    pub signal: SignalId,
    /// Length of the trace (of the first signal).
    pub expected: usize,
    /// Length of this signal.
    pub found: usize,
}

/// `Trace::new(vec![(x, vec![1.0, f64::NAN])])`.
#[derive(Debug, Error, Diagnostic)]
#[error("signal #{} has the non-finite value `{value}` at sample {sample}", signal.0)]
#[diagnostic(
    code(stlc::monitor::non_finite_sample),
    help("traces hold finite measurements; drop or repair the sample")
)]
pub struct NonFiniteSample {
    /// The signal.
    pub signal: SignalId,
    /// Sample index.
    pub sample: usize,
    /// The value (NaN or an infinity).
    pub value: f64,
}

/// `Trace::new(vec![(x, a), (x, b)])`.
#[derive(Debug, Error, Diagnostic)]
#[error("signal #{} is given twice", signal.0)]
#[diagnostic(code(stlc::monitor::duplicate_signal), help("give each signal once"))]
pub struct DuplicateSignal {
    /// The repeated signal.
    pub signal: SignalId,
}

/// `always (y >= 40)` monitored over a trace that has only `u`.
#[derive(Debug, Error, Diagnostic)]
#[error("the trace has no values for signal `{name}`")]
#[diagnostic(
    code(stlc::monitor::missing_signal),
    help("add `{name}` to the trace (a CSV column named `{name}`)")
)]
pub struct MissingSignal {
    /// Name of the signal.
    pub name: String,
    /// The predicate that reads it.
    #[label("read here")]
    pub at: Span,
}

/// A [`FormulaId`](crate::hir::FormulaId) that is not in the spec (a programming error: an
/// id from another spec).
#[derive(Debug, Error, Diagnostic)]
#[error("formula #{id} is not in this spec (it has {count} formulas)")]
#[diagnostic(
    code(stlc::monitor::unknown_formula),
    help("use ids taken from the spec being monitored")
)]
pub struct UnknownFormula {
    /// The id.
    pub id: u32,
    /// Number of formulas in the spec.
    pub count: usize,
}

/// `1e300 * x - 1e300 * y >= 0` with `x = y = 1e10`: the predicate is `inf - inf`.
#[derive(Debug, Error, Diagnostic)]
#[error("the predicate is not a number at sample {sample} (the values overflow `f64`)")]
#[diagnostic(
    code(stlc::monitor::predicate_overflow),
    help("scale the signals or the coefficients so that the predicate stays below 1e308")
)]
pub struct PredicateOverflow {
    /// First sample where the predicate is NaN.
    pub sample: usize,
    /// The predicate.
    #[label("evaluates to NaN")]
    pub at: Span,
}

/// `stlc monitor spec.stl --spec phi3` when the file declares `phi1` and `phi2`.
#[derive(Debug, Error, Diagnostic)]
#[error("the spec file declares no requirement `{name}`")]
#[diagnostic(code(stlc::monitor::unknown_spec), help("{help}"))]
pub struct UnknownRequirement {
    /// The name asked for.
    pub name: String,
    /// A suggestion and the declared names.
    pub help: String,
}

/// A CSV file that cannot be read: I/O error, invalid UTF-8, rows of different lengths.
#[derive(Debug, Error, Diagnostic)]
#[error("cannot read the trace `{path}`: {message}")]
#[diagnostic(
    code(stlc::monitor::csv),
    help(
        "the trace is a CSV file with a header row, time in the first column, one column per signal"
    )
)]
pub struct CsvRead {
    /// The file.
    pub path: String,
    /// What the CSV reader reported.
    pub message: String,
}

/// `y` is used by the spec but the CSV header is `time,u,w`.
#[derive(Debug, Error, Diagnostic)]
#[error("the trace `{path}` has no column `{name}`")]
#[diagnostic(code(stlc::monitor::missing_column), help("{help}"))]
pub struct MissingColumn {
    /// The file.
    pub path: String,
    /// The signal with no column.
    pub name: String,
    /// A suggestion and the columns present.
    pub help: String,
}

/// A cell that is not a finite number: `abc`, `NaN`, `inf`, or empty.
#[derive(Debug, Error, Diagnostic)]
#[error(
    "{} in column `{column}` at line {line} of `{path}` is not a finite number",
    shown(text)
)]
#[diagnostic(
    code(stlc::monitor::bad_value),
    help("every cell must be a finite decimal number such as `41.5` or `-2e-3`")
)]
pub struct BadValue {
    /// The file.
    pub path: String,
    /// Line in the file (the header is line 1).
    pub line: u64,
    /// Column name from the header.
    pub column: String,
    /// The cell as written.
    pub text: String,
}

/// Times `0, 60, 60` or `0, 120, 60`.
#[derive(Debug, Error, Diagnostic)]
#[error("time `{time}` at line {line} of `{path}` does not come after `{previous}`")]
#[diagnostic(
    code(stlc::monitor::unsorted_time),
    help("sort the rows by time and remove duplicated rows")
)]
pub struct UnsortedTime {
    /// The file.
    pub path: String,
    /// Line in the file.
    pub line: u64,
    /// Time at that line, in seconds.
    pub time: f64,
    /// Time on the previous row.
    pub previous: f64,
}

/// Times `0, 60, 180` with `period 60 s;` (a missing row), or `0, 30, 60`.
#[derive(Debug, Error, Diagnostic)]
#[error(
    "time `{time}` at line {line} of `{path}` is off the sampling grid: expected {expected} s (period {period} s)"
)]
#[diagnostic(code(stlc::monitor::non_uniform_time), help("{help}"))]
pub struct NonUniformTime {
    /// The file.
    pub path: String,
    /// Line in the file.
    pub line: u64,
    /// Time at that line, in seconds.
    pub time: f64,
    /// `t0 + k * period`.
    pub expected: f64,
    /// The spec's period in seconds.
    pub period: f64,
    /// How to fix it, with the tolerance.
    pub help: String,
}

/// `--end 3600 s` for a trace that covers 0 s to 1200 s.
#[derive(Debug, Error, Diagnostic)]
#[error("the end `{end} s` is outside the trace, which covers {first} s to {last} s")]
#[diagnostic(
    code(stlc::monitor::end_outside_trace),
    help("give an end between the first and the last time of the trace")
)]
pub struct EndOutsideTrace {
    /// The requested end, in seconds.
    pub end: f64,
    /// First time of the trace.
    pub first: f64,
    /// Last time of the trace.
    pub last: f64,
}

/// A cell as quoted in a message.
fn shown(text: &str) -> String {
    if text.is_empty() {
        "the empty cell".to_owned()
    } else {
        format!("`{text}`")
    }
}

/// A requirement judged on a trace not longer than its horizon ([`super::horizon`]), such as
/// `always[0 s, 600 s] (y >= 40)` over a trace of 3 samples at `period 60 s`: its verdict is
/// the truncated windows' ([`super::short_traces`]). A warning; the verdict stands.
#[derive(Debug, Error, Diagnostic)]
#[error("requirement `{name}` looks {horizon} samples ahead but the trace has only {len} samples")]
#[diagnostic(
    code(stlc::monitor::short_trace),
    severity(Warning),
    help(
        "windows are cut at the end of the trace (empty `always` windows hold); give a longer trace for a meaningful verdict"
    )
)]
pub struct ShortTrace {
    /// The requirement.
    pub name: String,
    /// Its declaration.
    #[label("judged on a truncated trace")]
    pub at: Span,
    /// Its horizon in samples.
    pub horizon: u64,
    /// Trace length.
    pub len: usize,
}
