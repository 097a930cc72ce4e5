//! The reports of `stlc monitor`: the verdicts as a table or JSON, and every sample as CSV
//! (`--full`).

use std::io::Write;

use serde::Serialize;

use super::Io;
use crate::cli::CliError;
use crate::monitor::FullVerdict;

/// A number for people: 6 decimals at most, trailing zeros dropped; `inf`/`-inf`.
pub(super) fn human(v: f64) -> String {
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
pub(super) fn exact(v: f64) -> String {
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

pub(super) fn write_text(out: &mut dyn Write, verdicts: &[FullVerdict]) -> std::io::Result<()> {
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
pub(super) enum JsonNumber {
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

pub(super) fn write_json(out: &mut dyn Write, verdicts: &[FullVerdict]) -> std::io::Result<()> {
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

pub(super) fn write_full(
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
