//! `stlc monitor`: a spec file and a CSV trace → a verdict per requirement (satisfaction and
//! robustness at sample 0) as a table or JSON, and optionally every sample as CSV (`--full`).
//! With `--follow`, samples stream in (standard input, or a file being appended to) and each
//! requirement's value at each sample is printed as soon as it is decided.
//!
//! Exit codes: 0 when every selected requirement holds, 1 when one is violated or an input
//! is wrong (spec, trace), 2 for usage and I/O problems.

mod files;
mod follow;
mod report;

use std::io::Write;
use std::path::PathBuf;

use miette::Diagnostic;
use thiserror::Error;

use files::{open_trace, refuse_overwrite};
use follow::{follow, write_final_jsonl};
use report::{write_full, write_json, write_text};

use super::spec_file::{load_spec, parse_lint_allow, parse_param_override};
use super::{CliError, Exit};
use crate::check::CheckOptions;
use crate::diag::Diagnostics;
use crate::hir::Spec;
use crate::monitor::{
    self, EndOutsideTrace, IffSemantics, MonitorError, MonitorOptions, TIME_TOLERANCE,
    UnknownRequirement,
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
    for short in monitor::short_traces(spec, selected, len) {
        warnings.warning(short);
    }
    if !warnings.is_empty() {
        warnings.eprint(&loaded.source);
    }
}
