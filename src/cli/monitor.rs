//! `stlc monitor`: a spec file and a CSV trace → a verdict per requirement (satisfaction and
//! robustness at sample 0) as a table or JSON, and optionally every sample as CSV (`--full`).
//!
//! Exit codes: 0 when every selected requirement holds, 1 when one is violated or an input
//! is wrong (spec, trace), 2 for usage and I/O problems.

use std::io::Write;
use std::path::PathBuf;

use miette::Diagnostic;
use serde::Serialize;
use thiserror::Error;

use super::spec_file::{load_spec, parse_lint_allow, parse_param_override};
use super::{CliError, Exit};
use crate::check::CheckOptions;
use crate::diag::Diagnostics;
use crate::hir::Spec;
use crate::monitor::{
    self, EndOutsideTrace, FullVerdict, IffSemantics, MonitorError, MonitorOptions, TIME_TOLERANCE,
    UnknownRequirement,
};

/// Arguments of `stlc monitor`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file (`.stl`).
    #[arg(value_name = "SPEC")]
    pub spec_file: PathBuf,
    /// The trace: CSV with a header row, time in seconds in the first column, one column per
    /// signal (by declared name, in the signal's unit).
    #[arg(long, value_name = "TRACE.csv")]
    pub trace: PathBuf,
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

/// Runs `stlc monitor`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let loaded = load_spec(
        &args.spec_file,
        &CheckOptions {
            params: args.params.clone(),
            allow: args.allow.clone(),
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

    let path = args.trace.display().to_string();
    let file = std::fs::File::open(&args.trace).map_err(|source| {
        CliError::usage(Io {
            path: path.clone(),
            action: "read",
            source,
        })
    })?;
    let csv = monitor::read_csv(std::io::BufReader::new(file), &path, spec, &signals)
        .map_err(CliError::input)?;
    let mut trace = csv.trace;
    let mut times = csv.times;
    if let Some(end) = args.end {
        let len = end_len(end, spec.period_s, &times).map_err(CliError::input)?;
        trace = trace.truncated(len).map_err(CliError::input)?;
        times.truncate(len);
    }

    let mut warnings = Diagnostics::new();
    for (&i, &root) in selected.iter().zip(&roots) {
        let horizon = monitor::horizon(spec, root);
        if let Some(req) = spec
            .requirements
            .get(i)
            .filter(|_| horizon >= trace.len() as u64)
        {
            warnings.warning(ShortTrace {
                name: req.name.clone(),
                at: req.span,
                horizon,
                len: trace.len(),
            });
        }
    }
    if !warnings.is_empty() {
        warnings.eprint(&loaded.source);
    }

    let opts = MonitorOptions {
        iff: match args.iff {
            Iff::Rtamt => IffSemantics::Rtamt,
            Iff::Sound => IffSemantics::Sound,
        },
    };
    let verdicts = monitor::evaluate_full(spec, &selected, &trace, &opts).map_err(|e| {
        // Predicate errors point into the spec file.
        let source = miette::NamedSource::new(&*loaded.source.name, loaded.source.text.to_string());
        CliError::input(miette::Report::new(e).with_source_code(source))
    })?;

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
    let closest = crate::check::suggest::closest(name, names.iter().copied());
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
