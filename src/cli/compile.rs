//! `stlc compile SPEC --horizon N`: a spec file → its MILP encoding as a listing, LP or MPS
//! text (stdout or `-o FILE`), with an optional size report. Exit code 0 on success, 1 for
//! errors in the spec or its encoding, 2 for usage and I/O problems.

use std::io::Write;
use std::path::PathBuf;

use miette::Diagnostic;
use thiserror::Error;

use super::spec_file::end_sample;
use super::spec_file::{parse_lint_allow, parse_param_override, spec_error};
use super::{CliError, Exit};
use crate::check::CheckOptions;
use crate::diag::Diagnostics;
use crate::milp::print::{self, Provenance};
use crate::milp::{
    BeyondHorizon, CompileOptions, Compiled, EncodeOptions, Encoding, MilpModel, RobustGoal,
    VarKind, compile,
};

pub use crate::milp::MAX_COMPILE_SAMPLES;

/// `--encoding`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum EncodingArg {
    /// Satisfaction with big-M rows.
    #[default]
    Boolean,
    /// A robustness column `rho`, maximised (or bounded below by `--min-robustness`).
    Robust,
}

/// `--emit`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// Human-readable listing with provenance.
    #[default]
    Listing,
    /// CPLEX LP format.
    Lp,
    /// Free MPS format.
    Mps,
}

/// `--beyond`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum BeyondArg {
    /// Predicates after the horizon are true (unconstrained).
    #[default]
    Optimistic,
    /// Predicates after the horizon are false.
    Strict,
}

/// Arguments of `stlc compile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec file.
    pub spec: PathBuf,
    /// Last sample with signal columns (columns exist for samples `0 ..= N`; at most
    /// 100000, `MAX_COMPILE_SAMPLES`).
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u32).range(..=i64::from(MAX_COMPILE_SAMPLES)))]
    pub horizon: u32,
    /// The encoding.
    #[arg(long, value_enum, default_value_t = EncodingArg::Boolean)]
    pub encoding: EncodingArg,
    /// With `--encoding robust`: require `rho >= R` instead of maximising `rho`.
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub min_robustness: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Emit::Listing)]
    pub emit: Emit,
    /// Write the model to this file instead of stdout.
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Override a param: `--param t_start=300` (value in the param's declared unit).
    #[arg(long = "param", value_name = "NAME=VALUE", value_parser = parse_param_override)]
    pub params: Vec<(String, f64)>,
    /// Allow a lint for this run: `--allow strict_inequality` (repeatable; `stlc explain` lists
    /// the lints). A declaration allows one with a `// stlc: allow(...)` comment.
    #[arg(long = "allow", value_name = "LINT", value_parser = parse_lint_allow)]
    pub allow: Vec<&'static str>,
    /// Length of the run (`end`), e.g. `--end 1200s`; default: the horizon.
    #[arg(long, value_name = "TIME", value_parser = crate::syntax::parse_time_literal)]
    pub end: Option<f64>,
    /// Print a size report (columns, rows, nonzeros per spec, big-M range).
    #[arg(long)]
    pub stats: bool,
    /// What predicates on samples after the horizon (but before `end`) are.
    #[arg(long, value_enum, default_value_t = BeyondArg::Optimistic)]
    pub beyond: BeyondArg,
}

/// `--min-robustness` without `--encoding robust`.
#[derive(Debug, Error, Diagnostic)]
#[error("`--min-robustness` needs `--encoding robust`")]
#[diagnostic(
    code(stlc::cli::min_robustness_needs_robust),
    help("add `--encoding robust`")
)]
struct MinRobustnessNeedsRobust;

/// The output file could not be written.
#[derive(Debug, Error, Diagnostic)]
#[error("cannot write `{path}`: {source}")]
#[diagnostic(
    code(stlc::io::write_failed),
    help("check the path and its permissions")
)]
struct WriteFailed {
    path: String,
    #[source]
    source: std::io::Error,
}

fn write_failed(path: &std::path::Path, source: std::io::Error) -> CliError {
    CliError::usage(WriteFailed {
        path: path.display().to_string(),
        source,
    })
}

/// Runs `stlc compile`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let goal = match (args.encoding, args.min_robustness) {
        (EncodingArg::Boolean, Some(_)) => return Err(CliError::usage(MinRobustnessNeedsRobust)),
        (EncodingArg::Boolean, None) => None,
        (EncodingArg::Robust, None) => Some(RobustGoal::Maximize),
        (EncodingArg::Robust, Some(min)) => Some(RobustGoal::AtLeast(min)),
    };
    let opts = CheckOptions {
        params: args.params.clone(),
        allow: args.allow.clone(),
        end_s: args.end,
    };
    let crate::LoadedSpec {
        source,
        spec,
        warnings,
    } = crate::load_spec(&args.spec, &opts).map_err(spec_error)?;
    warnings.eprint(&source);
    let end = args.end.map(|e| end_sample(e, spec.period_s));
    if let Some(end) = end.filter(|e| *e > MAX_COMPILE_SAMPLES) {
        let help = format!(
            "shorten `--end` (at the spec's period of {} s, at most {} s)",
            crate::text::fmt_num(spec.period_s),
            crate::text::fmt_num(f64::from(MAX_COMPILE_SAMPLES) * spec.period_s)
        );
        return Err(CliError::usage(miette::miette!(
            code = "stlc::compile::end_too_long",
            help = help,
            "`--end` reaches sample {end}, more than the {MAX_COMPILE_SAMPLES} a model may have"
        )));
    }
    let compile_opts = CompileOptions {
        horizon: args.horizon,
        end,
        encode: EncodeOptions {
            encoding: goal.map_or(Encoding::Boolean, Encoding::Robust),
            beyond: match args.beyond {
                BeyondArg::Optimistic => BeyondHorizon::Optimistic,
                BeyondArg::Strict => BeyondHorizon::Strict,
            },
            ..EncodeOptions::default()
        },
    };
    let compiled = compile(&spec, &compile_opts).map_err(|e| {
        // One error with the spec attached (the check passed: no "check failed" summary).
        CliError::input(crate::diag::report(e, &source))
    })?;
    if !compiled.encoded.warnings.is_empty() {
        let mut diags = Diagnostics::new();
        for w in &compiled.encoded.warnings {
            diags.warning(w.clone());
        }
        diags.eprint(&source);
    }
    let encoding = match args.encoding {
        EncodingArg::Boolean => "boolean",
        EncodingArg::Robust => "robust",
    };
    let title = format!(
        "stlc compile {}: horizon {}, end sample {}, encoding {encoding}",
        source.name, args.horizon, compiled.program.end
    );
    let names: Vec<String> = spec.requirements.iter().map(|r| r.name.clone()).collect();
    let text = match args.emit {
        Emit::Listing => print::listing(
            &compiled.model,
            &Provenance {
                source: Some(&source),
                requirements: &names,
                title: &title,
            },
        ),
        Emit::Lp => print::lp(&compiled.model, &title),
        Emit::Mps => print::mps(&compiled.model, &title),
    };
    let io = |e| CliError::usage(miette::miette!("cannot write the output: {e}"));
    match &args.output {
        Some(path) => std::fs::write(path, &text).map_err(|e| write_failed(path, e))?,
        None => out.write_all(text.as_bytes()).map_err(io)?,
    }
    if args.stats {
        let comment = if args.emit == Emit::Mps { "*" } else { "\\" };
        let report = stats(&compiled);
        for line in report.lines() {
            writeln!(out, "{comment} {line}").map_err(io)?;
        }
    }
    Ok(Exit::Success)
}

/// The `--stats` report.
pub fn stats(compiled: &Compiled) -> String {
    let model: &MilpModel = &compiled.model;
    let binaries = model
        .vars()
        .iter()
        .filter(|v| v.kind == VarKind::Binary)
        .count();
    let mut text = format!(
        "size: {} columns ({} continuous, {} binary), {} rows, {} nonzeros\n",
        model.num_vars(),
        model.num_vars() - model.num_integer_vars(),
        binaries,
        model.num_rows(),
        model.num_nonzeros()
    );
    for r in &compiled.encoded.requirements {
        text.push_str(&format!(
            "spec {}: {} rows, {} nonzeros, {} binary, {} continuous auxiliary columns\n",
            r.name, r.rows, r.nonzeros, r.binaries, r.continuous
        ));
    }
    match &compiled.encoded.big_m {
        Some(m) => text.push_str(&format!(
            "big-M: {:.6} ..= {:.6} (largest in `{}`)\n",
            m.min, m.max, m.max_row
        )),
        None => text.push_str("big-M: none\n"),
    }
    text
}
