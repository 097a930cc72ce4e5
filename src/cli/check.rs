//! `stlc check FILE...`: parse, check and lint spec files (paths → diagnostics on stdout,
//! exit code 0 without errors, 1 with errors, 2 for usage or I/O problems).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use miette::GraphicalTheme;
use serde::Serialize;

use super::spec_file::{ReadFailed, parse_lint_allow, parse_param_override};
use super::{CliError, Exit};
use crate::SpecError;
use crate::check::{CheckOptions, horizons};
use crate::diag::{self, Diagnostics, JsonDiagnostic, Severity};
use crate::hir;
use crate::span::Source;

/// Output format of `stlc check`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Rendered diagnostics (miette).
    #[default]
    Human,
    /// One JSON document: `{"diagnostics": [...]}`.
    Json,
}

/// When to colour the output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Color {
    /// When stdout is a terminal and `NO_COLOR` is unset.
    #[default]
    Auto,
    /// Always.
    Always,
    /// Never.
    Never,
}

/// Arguments of `stlc check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spec files to check.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Treat warnings as errors (exit code 1).
    #[arg(long)]
    pub deny_warnings: bool,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
    /// Also print each spec's horizon, in seconds and samples.
    #[arg(long)]
    pub explain: bool,
    /// Override a param: `--param t_start=300` (value in the param's declared unit).
    #[arg(long = "param", value_name = "NAME=VALUE", value_parser = parse_param_override)]
    pub params: Vec<(String, f64)>,
    /// Allow a lint for this run: `--allow strict_inequality` (repeatable; `stlc explain` lists
    /// the lints). A declaration allows one with a `// stlc: allow(...)` comment.
    #[arg(long = "allow", value_name = "LINT", value_parser = parse_lint_allow)]
    pub allow: Vec<&'static str>,
    /// Length of the run, for the horizon lint (`--end 20min`).
    #[arg(long, value_name = "TIME", value_parser = crate::syntax::parse_time_literal)]
    pub end: Option<f64>,
    /// Colour the human output.
    #[arg(long, value_enum, default_value_t = Color::Auto)]
    pub color: Color,
}

/// One spec's horizon in `--explain`.
#[derive(Debug, Serialize)]
struct SpecInfo {
    file: String,
    name: String,
    /// Future reach: `"end"` involved?
    horizon_end: bool,
    horizon_samples: u64,
    horizon_s: f64,
    history_start: bool,
    history_samples: u64,
    history_s: f64,
}

/// The `--format json` document.
#[derive(Debug, Serialize)]
struct JsonReport {
    diagnostics: Vec<JsonDiagnostic>,
    #[serde(skip_serializing_if = "Option::is_none")]
    specs: Option<Vec<SpecInfo>>,
}

/// Files that could not be read; the others were checked.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("cannot read {count} of {total} files")]
#[diagnostic(code(stlc::io::read_failed))]
struct Unreadable {
    count: usize,
    total: usize,
    #[related]
    errors: Vec<ReadFailed>,
}

/// Runs `stlc check`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let opts = CheckOptions {
        params: args.params.clone(),
        allow: args.allow.clone(),
        end_s: args.end,
    };
    let handler = match args.color {
        Color::Always => diag::cli_handler(GraphicalTheme::unicode()),
        Color::Auto
            if std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none() =>
        {
            diag::cli_handler(GraphicalTheme::unicode())
        }
        _ => diag::cli_handler(GraphicalTheme::unicode_nocolor()),
    };
    let mut json = Vec::new();
    let mut specs = Vec::new();
    let mut failed = false;
    let mut unreadable = Vec::new();
    for path in &args.files {
        // An unreadable file does not stop the others from being checked; it is reported at
        // the end (exit 2), and in the JSON report as a diagnostic.
        let (source, mut diags, spec) = match crate::load_spec(path, &opts) {
            Ok(loaded) => (loaded.source, loaded.warnings, Some(loaded.spec)),
            Err(SpecError::Invalid {
                source_text,
                diagnostics,
            }) => (source_text, diagnostics, None),
            Err(SpecError::Read(e)) => {
                if args.format == Format::Json {
                    json.push(JsonDiagnostic {
                        code: "stlc::io::read_failed".to_owned(),
                        severity: Severity::Error,
                        message: format!("{e}: {}", e.source),
                        help: None,
                        file: path.display().to_string(),
                        line: None,
                        column: None,
                        span: None,
                    });
                }
                unreadable.push(e);
                continue;
            }
        };
        if args.deny_warnings {
            diags.deny_warnings();
        }
        failed |= diags.has_errors();
        match args.format {
            Format::Json => json.extend(diags.to_json(&source)),
            Format::Human => {
                write_out(out, &diags.render_with(&source, &handler))?;
                write_out(out, &summary(&source, &diags, spec.as_ref()))?;
            }
        }
        if args.explain
            && let Some(spec) = &spec
        {
            let infos = explain(&source, spec);
            if args.format == Format::Human {
                for i in &infos {
                    write_out(out, &explain_line(i, spec.period_s, args.end))?;
                }
            }
            specs.extend(infos);
        }
    }
    if args.format == Format::Json {
        let report = JsonReport {
            diagnostics: json,
            specs: args.explain.then_some(specs),
        };
        let text = serde_json::to_string_pretty(&report)
            .map_err(|e| CliError::usage(miette::miette!("cannot serialise the report: {e}")))?;
        write_out(out, &format!("{text}\n"))?;
    }
    if args.files.len() == 1
        && let Some(only) = unreadable.pop()
    {
        return Err(CliError::usage(only));
    }
    if !unreadable.is_empty() {
        return Err(CliError::usage(Unreadable {
            count: unreadable.len(),
            total: args.files.len(),
            errors: unreadable,
        }));
    }
    Ok(if failed { Exit::Failure } else { Exit::Success })
}

fn write_out(out: &mut dyn Write, text: &str) -> Result<(), CliError> {
    out.write_all(text.as_bytes())
        .map_err(|e| CliError::usage(miette::miette!("cannot write the output: {e}")))
}

fn plural(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}

/// `specs/warm_water.stl: ok, 2 specs, 1 warning`.
fn summary(src: &Source, diags: &Diagnostics, spec: Option<&hir::Spec>) -> String {
    let (e, w) = (diags.error_count(), diags.warning_count());
    match spec {
        Some(spec) if e == 0 => format!(
            "{}: ok, {}, {}\n",
            src.name,
            plural(spec.requirements.len(), "spec"),
            plural(w, "warning")
        ),
        _ => format!(
            "{}: {}, {}\n",
            src.name,
            plural(e, "error"),
            plural(w, "warning")
        ),
    }
}

fn explain(src: &Source, spec: &hir::Spec) -> Vec<SpecInfo> {
    let all = horizons(spec);
    spec.requirements
        .iter()
        .map(|r| {
            let h = all.get(r.formula.index()).copied().unwrap_or_default();
            SpecInfo {
                file: src.name.to_string(),
                name: r.name.clone(),
                horizon_end: h.future.end,
                horizon_samples: h.future.samples,
                horizon_s: h.future.samples as f64 * spec.period_s,
                history_start: h.past.end,
                history_samples: h.past.samples,
                history_s: h.past.samples as f64 * spec.period_s,
            }
        })
        .collect()
}

fn explain_line(i: &SpecInfo, period_s: f64, end_s: Option<f64>) -> String {
    use crate::check::{Reach, ShowReach};
    let future = ShowReach {
        reach: Reach {
            end: i.horizon_end,
            samples: i.horizon_samples,
        },
        period_s,
        end_word: "end",
    };
    let mut line = format!("  spec `{}`: horizon {future}", i.name);
    if let Some(end_s) = end_s.filter(|_| i.horizon_end) {
        // With a known run length, `end` is its last sample, counted as `compile` counts it.
        let end_samples = u64::from(super::spec_file::end_sample(end_s, period_s));
        let total = end_samples.saturating_add(i.horizon_samples);
        line.push_str(&format!(
            " = {} s ({total} samples) with `--end`",
            crate::text::fmt_num(total as f64 * period_s)
        ));
    }
    if i.history_start || i.history_samples > 0 {
        let past = ShowReach {
            reach: Reach {
                end: i.history_start,
                samples: i.history_samples,
            },
            period_s,
            end_word: "start",
        };
        line.push_str(&format!(", looks back {past}"));
    }
    line.push('\n');
    line
}
