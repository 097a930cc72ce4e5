//! `stlc monitor`: a spec file and a CSV trace → a verdict per requirement (satisfaction and
//! robustness at sample 0) as a table or JSON, and optionally every sample as CSV (`--full`).
//! With `--follow`, samples stream in (standard input, or a file being appended to) and each
//! requirement's value at each sample is printed as soon as it is decided.
//!
//! Exit codes: 0 when every selected requirement holds, 1 when one is violated or an input
//! is wrong (spec, trace), 2 for usage and I/O problems.

use std::io::{BufRead, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use miette::Diagnostic;
use serde::Serialize;
use thiserror::Error;

use super::spec_file::{load_spec, parse_lint_allow, parse_param_override};
use super::{CliError, Exit};
use crate::check::CheckOptions;
use crate::diag::Diagnostics;
use crate::hir::Spec;
use crate::monitor::{
    self, Decided, EndOutsideTrace, FullVerdict, IffSemantics, MonitorError, MonitorOptions,
    Online, TIME_TOLERANCE, TraceReader, UnknownRequirement,
};

/// Arguments of `stlc monitor`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file (`.stl`).
    #[arg(value_name = "SPEC")]
    pub spec_file: PathBuf,
    /// The trace: CSV with a header row, time in seconds in the first column, one column per
    /// signal (by declared name, in the signal's unit), or JSON lines. A regular file; with
    /// `--follow` and no `--trace`, standard input.
    #[arg(long, value_name = "TRACE.csv", required_unless_present = "follow")]
    pub trace: Option<PathBuf>,
    /// Stream: read samples as they arrive (standard input, or `--trace` as it is appended
    /// to, like `tail -f`) and print each requirement's value at each sample once decided;
    /// at the end of the input, the rest and the final verdicts.
    #[arg(long, conflicts_with_all = ["full", "end"])]
    pub follow: bool,
    /// With `--follow --trace FILE`: end the input when the file has not grown for this long
    /// (e.g. `5 s`); default: follow until interrupted.
    #[arg(long, value_name = "TIME", requires = "trace", requires = "follow",
          value_parser = crate::syntax::parse_time_literal)]
    pub idle: Option<f64>,
    /// Evaluate only this requirement (repeat for several); default: all, in file order.
    #[arg(long = "spec", value_name = "NAME")]
    pub only: Vec<String>,
    /// Override a parameter, `NAME=VALUE` in the parameter's declared unit.
    #[arg(long = "param", value_name = "NAME=VALUE", value_parser = parse_param_override)]
    pub params: Vec<(String, f64)>,
    /// Allow a lint for this run: `--allow strict_inequality` (repeatable; `stlc explain` lists
    /// the lints). A declaration allows one with a `// stlc: allow(...)` comment.
    #[arg(long = "allow", value_name = "LINT", value_parser = parse_lint_allow)]
    pub allow: Vec<&'static str>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Also write time, robustness and satisfaction at every sample to this CSV file.
    #[arg(long, value_name = "OUT.csv")]
    pub full: Option<PathBuf>,
    /// End the run at this time after the first row (e.g. `1200 s`); later rows are ignored,
    /// and `end` in the spec is this sample.
    #[arg(long, value_name = "TIME", value_parser = crate::syntax::parse_time_literal)]
    pub end: Option<f64>,
    /// How `<->` is scored: `rtamt` (`-|p - q|`, the default) or `sound`
    /// (`(p -> q) && (q -> p)`); see docs/semantics.md.
    #[arg(long, value_enum, default_value_t = Iff::Rtamt)]
    pub iff: Iff,
}

/// Output format of `stlc monitor`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// A small table.
    Text,
    /// `{"specs": [{"name": "phi1", "satisfied": true, "robustness": 0.42}]}`.
    Json,
    /// One JSON object per line: a verdict per requirement, or with `--follow` one per
    /// decided sample (`{"spec": "phi1", "sample": 7, "time": 420, ...}`).
    Jsonl,
}

/// Scoring of `<->` on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Iff {
    /// RTAMT's `-|p - q|`.
    Rtamt,
    /// `(p -> q) && (q -> p)`.
    Sound,
}

/// `always[0 s, 600 s] (y >= 40)` over a trace of 3 samples at `period 60 s`.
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
    pub at: crate::span::Span,
    /// Its horizon in samples.
    pub horizon: u64,
    /// Trace length.
    pub len: usize,
}

/// A trace that cannot be opened, or an output that cannot be written.
#[derive(Debug, Error, Diagnostic)]
#[error("cannot {action} `{path}`: {source}")]
#[diagnostic(code(stlc::monitor::io), help("check the path and its permissions"))]
pub struct Io {
    /// The file.
    pub path: String,
    /// `read` or `write`.
    pub action: &'static str,
    /// The I/O error.
    #[source]
    pub source: std::io::Error,
}

/// `--trace /dev/zero`, `--trace` naming a FIFO or a directory.
#[derive(Debug, Error, Diagnostic)]
#[error("the trace `{path}` is {kind}, not a regular file")]
#[diagnostic(
    code(stlc::monitor::not_regular_file),
    help(
        "give a CSV file; to monitor a pipe or a device, feed it on standard input: `... | stlc monitor SPEC --follow`"
    )
)]
pub struct NotRegularFile {
    /// The path given.
    pub path: String,
    /// What it is: `a character device`, `a FIFO`, ...
    pub kind: &'static str,
}

/// `--full trace.csv --trace trace.csv`, or `--full` naming the spec file (also through a
/// symbolic or hard link).
#[derive(Debug, Error, Diagnostic)]
#[error("`--full {full}` would overwrite the {role} `{input}`")]
#[diagnostic(
    code(stlc::monitor::full_overwrites_input),
    help("write the per-sample results to another file, e.g. `--full out.csv`")
)]
pub struct FullOverwritesInput {
    /// The `--full` path.
    pub full: String,
    /// The input it names.
    pub input: String,
    /// `trace` or `spec`.
    pub role: &'static str,
}

/// Runs `stlc monitor`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let loaded = load_spec(
        &args.spec_file,
        &CheckOptions {
            params: args.params.clone(),
            allow: args.allow.clone(),
            end_s: None,
        },
    )?;
    let spec = &loaded.spec;
    let selected = select(spec, &args.only).map_err(|e| CliError::input(MonitorError::from(e)))?;
    let roots: Vec<_> = selected
        .iter()
        .filter_map(|&i| spec.requirements.get(i))
        .map(|r| r.formula)
        .collect();
    let signals = monitor::signals_used(spec, &roots);
    let opts = MonitorOptions {
        iff: match args.iff {
            Iff::Rtamt => IffSemantics::Rtamt,
            Iff::Sound => IffSemantics::Sound,
        },
    };
    if args.follow {
        return follow(args, &loaded, &selected, &opts, out);
    }

    let Some(trace_path) = &args.trace else {
        return Err(CliError::usage(NotRegularFile {
            path: "standard input".to_owned(),
            kind: "not a file",
        }));
    };
    if let Some(full) = &args.full {
        refuse_overwrite(full, trace_path, "trace")?;
        refuse_overwrite(full, &args.spec_file, "spec")?;
    }
    let path = trace_path.display().to_string();
    let file = open_trace(trace_path)?;
    let csv = monitor::read_csv_file(&file, &path, spec, &signals).map_err(CliError::input)?;
    let mut trace = csv.trace;
    let mut times = csv.times;
    if let Some(end) = args.end {
        let len = end_len(end, spec.period_s, &times).map_err(CliError::input)?;
        trace = trace.truncated(len).map_err(CliError::input)?;
        times.truncate(len);
    }

    short_trace_warnings(spec, &selected, trace.len() as u64, &loaded);

    // Predicate errors point into the spec file.
    let verdicts = monitor::evaluate_full(spec, &selected, &trace, &opts)
        .map_err(|e| predicate_error(e, &loaded))?;

    let io = |source| {
        CliError::usage(Io {
            path: "standard output".to_owned(),
            action: "write",
            source,
        })
    };
    match args.format {
        Format::Text => write_text(out, &verdicts).map_err(io)?,
        Format::Json => write_json(out, &verdicts).map_err(io)?,
        Format::Jsonl => {
            for v in &verdicts {
                write_final_jsonl(
                    out,
                    &v.name,
                    v.satisfied.first().copied().unwrap_or(false),
                    v.robustness.first().copied().unwrap_or(f64::NEG_INFINITY),
                )
                .map_err(io)?;
            }
        }
    }
    if let Some(full) = &args.full {
        write_full(full, &times, &verdicts)?;
    }
    let all_hold = verdicts
        .iter()
        .all(|v| v.satisfied.first().copied().unwrap_or(false));
    Ok(if all_hold {
        Exit::Success
    } else {
        Exit::Failure
    })
}

/// Positions in `spec.requirements` of the names asked for (all when none).
fn select(spec: &Spec, only: &[String]) -> Result<Vec<usize>, UnknownRequirement> {
    if only.is_empty() {
        return Ok(monitor::in_source_order(spec));
    }
    only.iter()
        .map(|name| {
            spec.requirements
                .iter()
                .position(|r| &r.name == name)
                .ok_or_else(|| UnknownRequirement {
                    name: name.clone(),
                    help: unknown_requirement_help(spec, name),
                })
        })
        .collect()
}

fn unknown_requirement_help(spec: &Spec, name: &str) -> String {
    let names: Vec<&str> = monitor::in_source_order(spec)
        .into_iter()
        .filter_map(|i| spec.requirements.get(i))
        .map(|r| r.name.as_str())
        .collect();
    if names.is_empty() {
        return "the file declares no `spec NAME = ...;`".to_owned();
    }
    let list = names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let closest = crate::text::closest(name, names.iter().copied());
    match closest {
        Some(n) => format!("did you mean `{n}`? the declared specs are {list}"),
        None => format!("the declared specs are {list}"),
    }
}

/// Number of samples of a run that ends `end` seconds after the first row.
fn end_len(end: f64, period: f64, times: &[f64]) -> Result<usize, MonitorError> {
    let first = times.first().copied().unwrap_or(0.0);
    let last = times.last().copied().unwrap_or(first);
    let outside = || EndOutsideTrace {
        end,
        first: 0.0,
        last: last - first,
    };
    // A run ending between two samples ends at the earlier one; `end` is finite and >= 0
    // (a time literal), so `k` is a whole number >= 0.
    let k = (end / period + TIME_TOLERANCE).floor();
    if !k.is_finite() || k < 0.0 || k > times.len() as f64 - 1.0 {
        return Err(outside().into());
    }
    // k is a whole number in [0, n - 1], so the conversion is exact.
    let k = k as usize;
    Ok(k + 1)
}

/// A number for people: 6 decimals at most, trailing zeros dropped; `inf`/`-inf`.
fn human(v: f64) -> String {
    if v == f64::INFINITY {
        return "inf".to_owned();
    }
    if v == f64::NEG_INFINITY {
        return "-inf".to_owned();
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

/// A number for files: shortest round-trip form; `inf`/`-inf`; `-0` printed as `0`.
fn exact(v: f64) -> String {
    if v == 0.0 {
        "0".to_owned()
    } else if v == f64::INFINITY {
        "inf".to_owned()
    } else if v == f64::NEG_INFINITY {
        "-inf".to_owned()
    } else {
        format!("{v}")
    }
}

fn write_text(out: &mut dyn Write, verdicts: &[FullVerdict]) -> std::io::Result<()> {
    let rows: Vec<(&str, &str, String)> = verdicts
        .iter()
        .map(|v| {
            let sat = if v.satisfied.first().copied().unwrap_or(false) {
                "yes"
            } else {
                "no"
            };
            let rob = human(v.robustness.first().copied().unwrap_or(f64::NEG_INFINITY));
            (v.name.as_str(), sat, rob)
        })
        .collect();
    let width = rows
        .iter()
        .map(|r| r.0.chars().count())
        .chain(std::iter::once("spec".len()))
        .max()
        .unwrap_or(4);
    writeln!(out, "{:<width$}  satisfied  robustness", "spec")?;
    for (name, sat, rob) in rows {
        writeln!(out, "{name:<width$}  {sat:<9}  {rob}")?;
    }
    Ok(())
}

#[derive(Serialize)]
struct JsonReport<'a> {
    specs: Vec<JsonVerdict<'a>>,
}

#[derive(Serialize)]
struct JsonVerdict<'a> {
    name: &'a str,
    satisfied: bool,
    robustness: JsonNumber,
}

/// A robustness value in JSON: a number, or `"inf"` / `"-inf"` (JSON has no infinities).
#[derive(Serialize)]
#[serde(untagged)]
enum JsonNumber {
    Finite(f64),
    Infinite(&'static str),
}

impl From<f64> for JsonNumber {
    fn from(v: f64) -> Self {
        if v == f64::INFINITY {
            JsonNumber::Infinite("inf")
        } else if v == f64::NEG_INFINITY {
            JsonNumber::Infinite("-inf")
        } else {
            // `-0.0` (e.g. `-(x - 0)` at `x = 0`) prints as `-0.0`; it is the same robustness.
            JsonNumber::Finite(if v == 0.0 { 0.0 } else { v })
        }
    }
}

fn write_json(out: &mut dyn Write, verdicts: &[FullVerdict]) -> std::io::Result<()> {
    let report = JsonReport {
        specs: verdicts
            .iter()
            .map(|v| JsonVerdict {
                name: &v.name,
                satisfied: v.satisfied.first().copied().unwrap_or(false),
                robustness: v
                    .robustness
                    .first()
                    .copied()
                    .unwrap_or(f64::NEG_INFINITY)
                    .into(),
            })
            .collect(),
    };
    serde_json::to_writer_pretty(&mut *out, &report)?;
    writeln!(out)
}

fn write_full(
    path: &std::path::Path,
    times: &[f64],
    verdicts: &[FullVerdict],
) -> Result<(), CliError> {
    let io = |e: csv::Error| {
        CliError::usage(Io {
            path: path.display().to_string(),
            action: "write",
            source: e.into(),
        })
    };
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    let mut header = vec!["time".to_owned()];
    for v in verdicts {
        header.push(format!("{}.robustness", v.name));
        header.push(format!("{}.satisfied", v.name));
    }
    w.write_record(&header).map_err(io)?;
    let mut row: Vec<String> = Vec::with_capacity(header.len());
    for (k, &t) in times.iter().enumerate() {
        row.clear();
        row.push(exact(t));
        for v in verdicts {
            row.push(exact(
                v.robustness.get(k).copied().unwrap_or(f64::NEG_INFINITY),
            ));
            row.push(v.satisfied.get(k).copied().unwrap_or(false).to_string());
        }
        w.write_record(&row).map_err(io)?;
    }
    w.flush().map_err(|e| io(e.into()))?;
    Ok(())
}

/// Opens a trace file, refusing anything but a regular file: a device such as `/dev/zero`
/// never ends, and opening a FIFO blocks until a writer comes.
fn open_trace(path: &Path) -> Result<std::fs::File, CliError> {
    let io = |source| {
        CliError::usage(Io {
            path: path.display().to_string(),
            action: "read",
            source,
        })
    };
    // `metadata` follows symbolic links and, unlike `open`, does not block on a FIFO.
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(CliError::usage(NotRegularFile {
            path: path.display().to_string(),
            kind: file_kind(&meta.file_type()),
        }));
    }
    std::fs::File::open(path).map_err(io)
}

fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "not a file"
    }
}

/// Fails when the `--full` output is the same file as `input` (by path after resolving
/// links, or by device and inode for hard links).
fn refuse_overwrite(full: &Path, input: &Path, role: &'static str) -> Result<(), CliError> {
    let same = match (std::fs::metadata(full), std::fs::metadata(input)) {
        (Ok(a), Ok(b)) => same_file(&a, &b) || canonical_eq(full, input),
        // A `--full` file that does not exist yet cannot be an existing input.
        _ => false,
    };
    if same {
        return Err(CliError::usage(FullOverwritesInput {
            full: full.display().to_string(),
            input: input.display().to_string(),
            role,
        }));
    }
    Ok(())
}

fn canonical_eq(a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(a), Ok(b)) if a == b)
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// How often a followed file is polled for new data. Samples of a plant come every second
/// or slower; a tenth of a second keeps the delay small at no measurable cost.
const POLL_INTERVAL: Duration = Duration::from_millis(100);

/// A file read like `tail -f`: at its end, wait for more data until `idle` has passed
/// without any (forever when `idle` is `None`), and only then report the end.
struct Tail {
    file: std::fs::File,
    idle: Option<Duration>,
}

impl Read for Tail {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let start = Instant::now();
        loop {
            let n = self.file.read(buf)?;
            if n > 0 || buf.is_empty() {
                return Ok(n);
            }
            if self.idle.is_some_and(|idle| start.elapsed() >= idle) {
                return Ok(0);
            }
            std::thread::sleep(POLL_INTERVAL);
        }
    }
}

/// `stlc monitor --follow`: samples in as they arrive, one line per decided value out.
fn follow(
    args: &Args,
    loaded: &super::spec_file::LoadedSpec,
    selected: &[usize],
    opts: &MonitorOptions,
    out: &mut dyn Write,
) -> Result<Exit, CliError> {
    let spec = &loaded.spec;
    let mut online = Online::new(spec, selected, opts).map_err(CliError::input)?;
    let (input, path): (Box<dyn BufRead>, String) = match &args.trace {
        Some(p) => {
            let file = open_trace(p)?;
            let idle = args.idle.map(Duration::from_secs_f64);
            (
                Box::new(std::io::BufReader::new(Tail { file, idle })),
                p.display().to_string(),
            )
        }
        None => (
            Box::new(std::io::stdin().lock()),
            "standard input".to_owned(),
        ),
    };
    let signals = online.signals().to_vec();
    let mut reader = TraceReader::new(input, &path, spec, &signals).map_err(CliError::input)?;
    let io = |source| {
        CliError::usage(Io {
            path: "standard output".to_owned(),
            action: "write",
            source,
        })
    };
    let mut row = vec![0.0; signals.len()];
    let mut decided: Vec<Decided> = Vec::new();
    let mut first: Vec<Option<Decided>> = vec![None; online.requirements().len()];
    let mut printer = Printer {
        format: args.format,
        period: spec.period_s,
        t0: 0.0,
    };
    while reader
        .next_row(&mut row)
        .map_err(CliError::input)?
        .is_some()
    {
        printer.t0 = reader.first_time().unwrap_or(0.0);
        decided.clear();
        online
            .push_into(&row, &mut decided)
            .map_err(|e| predicate_error(e, loaded))?;
        printer
            .decided(out, &online, &decided, &mut first)
            .map_err(io)?;
    }
    let len = online.samples();
    let rest = online.finish().map_err(CliError::input)?;
    printer
        .decided(out, &online, &rest, &mut first)
        .map_err(io)?;

    short_trace_warnings(spec, selected, len, loaded);
    let mut all_hold = true;
    for (name, verdict) in online.requirements().iter().zip(&first) {
        let (satisfied, robustness) =
            verdict.map_or((false, f64::NEG_INFINITY), |d| (d.satisfied, d.robustness));
        all_hold &= satisfied;
        printer.last(out, name, satisfied, robustness).map_err(io)?;
    }
    Ok(if all_hold {
        Exit::Success
    } else {
        Exit::Failure
    })
}

fn predicate_error(e: MonitorError, loaded: &super::spec_file::LoadedSpec) -> CliError {
    CliError::input(crate::diag::report(e, &loaded.source))
}

fn short_trace_warnings(
    spec: &Spec,
    selected: &[usize],
    len: u64,
    loaded: &super::spec_file::LoadedSpec,
) {
    let mut warnings = Diagnostics::new();
    for req in selected.iter().filter_map(|&i| spec.requirements.get(i)) {
        let horizon = monitor::horizon(spec, req.formula);
        if horizon >= len {
            warnings.warning(ShortTrace {
                name: req.name.clone(),
                at: req.span,
                horizon,
                len: usize::try_from(len).unwrap_or(usize::MAX),
            });
        }
    }
    if !warnings.is_empty() {
        warnings.eprint(&loaded.source);
    }
}

/// Writes `--follow` lines, each flushed at once so that a pipeline sees it.
struct Printer {
    format: Format,
    period: f64,
    /// Time of the first row.
    t0: f64,
}

#[derive(Serialize)]
struct JsonDecided<'a> {
    spec: &'a str,
    sample: u64,
    time: f64,
    satisfied: bool,
    robustness: JsonNumber,
}

#[derive(Serialize)]
struct JsonFinal<'a> {
    spec: &'a str,
    #[serde(rename = "final")]
    last: bool,
    satisfied: bool,
    robustness: JsonNumber,
}

impl Printer {
    fn decided(
        &self,
        out: &mut dyn Write,
        online: &Online,
        decided: &[Decided],
        first: &mut [Option<Decided>],
    ) -> std::io::Result<()> {
        for d in decided {
            if let Some(slot @ None) = first.get_mut(d.requirement) {
                *slot = Some(*d);
            }
            let name = online
                .requirements()
                .get(d.requirement)
                .map_or("", String::as_str);
            // u64 -> f64 is exact below 2^53 samples.
            let time = self.t0 + d.sample as f64 * self.period;
            match self.format {
                Format::Text => writeln!(
                    out,
                    "{name} t={} {} {}",
                    exact(time),
                    holds(d.satisfied),
                    human(d.robustness)
                )?,
                Format::Json | Format::Jsonl => {
                    serde_json::to_writer(
                        &mut *out,
                        &JsonDecided {
                            spec: name,
                            sample: d.sample,
                            time,
                            satisfied: d.satisfied,
                            robustness: d.robustness.into(),
                        },
                    )?;
                    writeln!(out)?;
                }
            }
            out.flush()?;
        }
        Ok(())
    }

    fn last(
        &self,
        out: &mut dyn Write,
        name: &str,
        satisfied: bool,
        robustness: f64,
    ) -> std::io::Result<()> {
        match self.format {
            Format::Text => writeln!(
                out,
                "{name} final {} {}",
                holds(satisfied),
                human(robustness)
            )?,
            Format::Json | Format::Jsonl => write_final_jsonl(out, name, satisfied, robustness)?,
        }
        out.flush()
    }
}

fn holds(satisfied: bool) -> &'static str {
    if satisfied { "holds" } else { "fails" }
}

fn write_final_jsonl(
    out: &mut dyn Write,
    name: &str,
    satisfied: bool,
    robustness: f64,
) -> std::io::Result<()> {
    serde_json::to_writer(
        &mut *out,
        &JsonFinal {
            spec: name,
            last: true,
            satisfied,
            robustness: robustness.into(),
        },
    )?;
    writeln!(out)
}
