//! Printers: [`MilpModel`] → deterministic text: a human-readable listing with provenance,
//! CPLEX LP and free MPS.
//!
//! All three iterate columns and rows in id order and terms in column order, so the output is
//! a function of the model alone. The LP and MPS writers print every number exactly (shortest
//! round-trip form); the listing rounds to [`LISTING_DIGITS`] significant digits so that
//! snapshots do not depend on the last bits of a float.
//!
//! LP has no ranged rows; a row `lo <= e <= hi` with `lo < hi` both finite is written as two
//! rows `<name>.lo` and `<name>.hi`. Rows without finite bounds are omitted from LP and MPS.

use std::fmt::Write as _;

use crate::diag::LineIndex;
use crate::span::Source;

use super::model::{LinExpr, MilpModel, Origin, Row, Sense, Var, VarKind};

/// Significant digits of the numbers in a listing.
pub const LISTING_DIGITS: usize = 10;

/// Number of terms per line in LP rows (LP readers limit line lengths).
const TERMS_PER_LINE: usize = 8;

/// What the listing needs to name provenance: the source text and the requirement names.
#[derive(Clone, Copy, Debug, Default)]
pub struct Provenance<'a> {
    /// The spec's text, for line numbers and subformula excerpts.
    pub source: Option<&'a Source>,
    /// Requirement names, indexed like [`Origin::requirement`].
    pub requirements: &'a [String],
    /// A header line (spec file, horizon, encoding), printed as a comment.
    pub title: &'a str,
}

/// A number rounded to [`LISTING_DIGITS`] significant digits, in shortest form.
fn listing_num(v: f64) -> String {
    if !v.is_finite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let rounded: f64 = format!("{v:.prec$e}", prec = LISTING_DIGITS - 1)
        .parse()
        .unwrap_or(v);
    // `-0` and `0` print alike.
    let rounded = if rounded == 0.0 { 0.0 } else { rounded };
    format!("{rounded}")
}

/// A number in exact shortest round-trip form, for LP and MPS.
fn exact_num(v: f64) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    format!("{v}")
}

fn expr_text(model: &MilpModel, expr: &LinExpr, num: fn(f64) -> String, wrap: bool) -> String {
    let mut out = String::new();
    for (i, (var, coef)) in expr.terms().enumerate() {
        let name = model.var(var).map_or("?", |v| v.name.as_str());
        let sign = if coef < 0.0 { "-" } else { "+" };
        if wrap && i > 0 && i % TERMS_PER_LINE == 0 {
            out.push_str("\n   ");
        }
        // A unit coefficient is left out, as LP files usually write it.
        let magnitude = coef.abs();
        let coef_text = if magnitude == 1.0 {
            String::new()
        } else {
            format!("{} ", num(magnitude))
        };
        match (i, sign) {
            (0, "+") => {
                let _ = write!(out, "{coef_text}{name}");
            }
            (0, _) => {
                let _ = write!(out, "-{coef_text}{name}");
            }
            _ => {
                let _ = write!(out, " {sign} {coef_text}{name}");
            }
        }
    }
    if out.is_empty() {
        out.push('0');
    }
    out
}

fn row_relation(row: &Row, num: fn(f64) -> String) -> String {
    match (row.lo.is_finite(), row.hi.is_finite()) {
        (true, true) if row.lo == row.hi => format!("= {}", num(row.lo)),
        (true, true) => format!("in [{}, {}]", num(row.lo), num(row.hi)),
        (true, false) => format!(">= {}", num(row.lo)),
        (false, true) => format!("<= {}", num(row.hi)),
        (false, false) => "free".to_owned(),
    }
}

fn kind_name(kind: VarKind) -> &'static str {
    match kind {
        VarKind::Continuous => "continuous",
        VarKind::Binary => "binary",
        VarKind::Integer => "integer",
    }
}

/// The source text of a span on one line, shortened to [`EXCERPT_CHARS`]. Reads only as much
/// of the span as it shows: the span of a large disjunction covers most of the file, and every
/// one of its rows is listed.
fn excerpt(source: &Source, origin: &Origin) -> Option<String> {
    let text = source
        .text
        .get(origin.span.start as usize..origin.span.end as usize)?;
    let mut one_line = String::new();
    let mut truncated = false;
    for word in text.split_whitespace() {
        if !one_line.is_empty() {
            one_line.push(' ');
        }
        one_line.push_str(word);
        if one_line.chars().count() > EXCERPT_CHARS {
            truncated = true;
            break;
        }
    }
    if one_line.is_empty() {
        return None;
    }
    if truncated {
        let cut: String = one_line.chars().take(EXCERPT_CHARS - 3).collect();
        Some(format!("{cut}..."))
    } else {
        Some(one_line)
    }
}

/// Longest source excerpt in a listing's provenance, characters.
const EXCERPT_CHARS: usize = 60;

fn provenance_text(
    p: &Provenance<'_>,
    lines: Option<&LineIndex>,
    origin: &Origin,
    signal_column: bool,
) -> String {
    let mut parts: Vec<String> = Vec::new();
    if let Some(name) = origin
        .requirement
        .and_then(|r| p.requirements.get(r as usize))
    {
        parts.push(format!("spec {name}"));
    }
    if let Some(src) = p.source {
        if origin.span != crate::span::Span::default() {
            let what = if signal_column {
                "signal"
            } else {
                "subformula"
            };
            let line = lines.map_or(1, |l| l.line(origin.span.start as usize));
            match excerpt(src, origin) {
                Some(text) => parts.push(format!("{what} `{text}` (line {line})")),
                None => parts.push(format!("line {line}")),
            }
        }
    }
    if let Some(k) = origin.sample {
        parts.push(format!("sample {k}"));
    }
    parts.join(", ")
}

fn bounds_text(v: &Var) -> String {
    format!("[{}, {}]", listing_num(v.lo), listing_num(v.hi))
}

/// The human-readable listing: sizes, columns, rows with provenance, objective.
pub fn listing(model: &MilpModel, p: &Provenance<'_>) -> String {
    let lines = p.source.map(|src| LineIndex::new(&src.text));
    let mut out = String::new();
    if !p.title.is_empty() {
        let _ = writeln!(out, "\\ {}", p.title);
    }
    let binaries = model
        .vars()
        .iter()
        .filter(|v| v.kind == VarKind::Binary)
        .count();
    let _ = writeln!(
        out,
        "\\ {} columns ({} continuous, {} binary, {} integer), {} rows, {} nonzeros",
        model.num_vars(),
        model.num_vars() - model.num_integer_vars(),
        binaries,
        model.num_integer_vars() - binaries,
        model.num_rows(),
        model.num_nonzeros()
    );
    let sense = match model.sense() {
        Sense::Minimize => "minimize",
        Sense::Maximize => "maximize",
    };
    let _ = writeln!(
        out,
        "\nobjective: {sense} {}",
        objective_text(model, listing_num)
    );
    let _ = writeln!(out, "\ncolumns:");
    let width = model.vars().iter().map(|v| v.name.len()).max().unwrap_or(0);
    for v in model.vars() {
        let prov = provenance_text(p, lines.as_ref(), &v.origin, v.signal.is_some());
        let _ = write!(
            out,
            "  {:width$}  {:10}  {}",
            v.name,
            kind_name(v.kind),
            bounds_text(v)
        );
        if !prov.is_empty() {
            let _ = write!(out, "  \\ {prov}");
        }
        out.push('\n');
    }
    let _ = writeln!(out, "\nrows:");
    for r in model.rows() {
        let _ = writeln!(
            out,
            "  {}: {} {}",
            r.name,
            expr_text(model, &r.expr, listing_num, false),
            row_relation(r, listing_num)
        );
        let prov = provenance_text(p, lines.as_ref(), &r.origin, false);
        if !prov.is_empty() {
            let _ = writeln!(out, "      \\ {prov}");
        }
    }
    out
}

fn objective_text(model: &MilpModel, num: fn(f64) -> String) -> String {
    let obj = model.objective();
    let mut text = if obj.is_constant() {
        String::new()
    } else {
        expr_text(model, obj, num, false)
    };
    let c = obj.constant_term();
    if c != 0.0 || text.is_empty() {
        if text.is_empty() {
            text = num(c);
        } else {
            let sign = if c < 0.0 { "-" } else { "+" };
            let _ = write!(text, " {sign} {}", num(c.abs()));
        }
    }
    text
}

/// The model in CPLEX LP format (as read by HiGHS, Gurobi and CPLEX).
pub fn lp(model: &MilpModel, title: &str) -> String {
    let mut out = String::new();
    if !title.is_empty() {
        let _ = writeln!(out, "\\ {title}");
    }
    out.push_str(match model.sense() {
        Sense::Minimize => "Minimize\n",
        Sense::Maximize => "Maximize\n",
    });
    let obj = model.objective();
    let mut obj_text = if obj.is_constant() {
        // An objective needs a term: a zero coefficient on the first column.
        model
            .vars()
            .first()
            .map_or_else(String::new, |v| format!("0 {}", v.name))
    } else {
        expr_text(model, obj, exact_num, true)
    };
    let c = obj.constant_term();
    if c != 0.0 {
        let sign = if c < 0.0 { "-" } else { "+" };
        let _ = write!(obj_text, " {sign} {}", exact_num(c.abs()));
    }
    let _ = writeln!(out, " obj: {obj_text}");
    out.push_str("Subject To\n");
    for r in model.rows() {
        let e = expr_text(model, &r.expr, exact_num, true);
        match (r.lo.is_finite(), r.hi.is_finite()) {
            (true, true) if r.lo == r.hi => {
                let _ = writeln!(out, " {}: {e} = {}", r.name, exact_num(r.lo));
            }
            (true, true) => {
                let _ = writeln!(out, " {}.lo: {e} >= {}", r.name, exact_num(r.lo));
                let _ = writeln!(out, " {}.hi: {e} <= {}", r.name, exact_num(r.hi));
            }
            (true, false) => {
                let _ = writeln!(out, " {}: {e} >= {}", r.name, exact_num(r.lo));
            }
            (false, true) => {
                let _ = writeln!(out, " {}: {e} <= {}", r.name, exact_num(r.hi));
            }
            (false, false) => {}
        }
    }
    out.push_str("Bounds\n");
    for v in model.vars() {
        let name = &v.name;
        match (v.lo.is_finite(), v.hi.is_finite()) {
            (true, true) if v.lo == v.hi => {
                let _ = writeln!(out, " {name} = {}", exact_num(v.lo));
            }
            (true, true) => {
                let _ = writeln!(out, " {} <= {name} <= {}", exact_num(v.lo), exact_num(v.hi));
            }
            (true, false) => {
                let _ = writeln!(out, " {name} >= {}", exact_num(v.lo));
            }
            (false, true) => {
                let _ = writeln!(out, " -inf <= {name} <= {}", exact_num(v.hi));
            }
            (false, false) => {
                let _ = writeln!(out, " {name} free");
            }
        }
    }
    let section = |out: &mut String, title: &str, kind: VarKind| {
        let names: Vec<&str> = model
            .vars()
            .iter()
            .filter(|v| v.kind == kind)
            .map(|v| v.name.as_str())
            .collect();
        if !names.is_empty() {
            let _ = writeln!(out, "{title}");
            for chunk in names.chunks(TERMS_PER_LINE) {
                let _ = writeln!(out, " {}", chunk.join(" "));
            }
        }
    };
    section(&mut out, "Binaries", VarKind::Binary);
    section(&mut out, "Generals", VarKind::Integer);
    out.push_str("End\n");
    out
}

/// The model in free MPS format.
pub fn mps(model: &MilpModel, title: &str) -> String {
    const OBJ: &str = "obj";
    let mut out = String::new();
    if !title.is_empty() {
        let _ = writeln!(out, "* {title}");
    }
    out.push_str("NAME stlc\n");
    if model.sense() == Sense::Maximize {
        out.push_str("OBJSENSE\n    MAX\n");
    }
    out.push_str("ROWS\n");
    let _ = writeln!(out, " N {OBJ}");
    // Rows written, with their MPS type; rows without finite bounds are left out.
    let written: Vec<(&Row, char)> = model
        .rows()
        .iter()
        .filter_map(|r| {
            let t = match (r.lo.is_finite(), r.hi.is_finite()) {
                (true, true) if r.lo == r.hi => 'E',
                (true, _) => 'G',
                (false, true) => 'L',
                (false, false) => return None,
            };
            Some((r, t))
        })
        .collect();
    for (r, t) in &written {
        let _ = writeln!(out, " {t} {}", r.name);
    }
    out.push_str("COLUMNS\n");
    // Column-major entries: transpose the written rows.
    let mut entries: Vec<Vec<(&str, f64)>> = vec![Vec::new(); model.num_vars()];
    for (r, _) in &written {
        for (var, coef) in r.expr.terms() {
            if let Some(col) = entries.get_mut(var.index()) {
                col.push((r.name.as_str(), coef));
            }
        }
    }
    let mut in_integers = false;
    for (index, (v, col)) in model.vars().iter().zip(&entries).enumerate() {
        let integer = v.kind != VarKind::Continuous;
        if integer != in_integers {
            let marker = if integer { "INTORG" } else { "INTEND" };
            let _ = writeln!(out, "    MARKER 'MARKER' '{marker}'");
            in_integers = integer;
        }
        let cost = u32::try_from(index)
            .map(|i| model.objective().coef(super::model::VarId(i)))
            .unwrap_or(0.0);
        if cost != 0.0 || col.is_empty() {
            let _ = writeln!(out, "    {} {OBJ} {}", v.name, exact_num(cost));
        }
        for (row, coef) in col {
            let _ = writeln!(out, "    {} {row} {}", v.name, exact_num(*coef));
        }
    }
    if in_integers {
        out.push_str("    MARKER 'MARKER' 'INTEND'\n");
    }
    out.push_str("RHS\n");
    let c = model.objective().constant_term();
    if c != 0.0 {
        // The objective row's right-hand side is the negated objective offset.
        let _ = writeln!(out, "    RHS {OBJ} {}", exact_num(-c));
    }
    for (r, t) in &written {
        let rhs = if *t == 'L' { r.hi } else { r.lo };
        if rhs != 0.0 {
            let _ = writeln!(out, "    RHS {} {}", r.name, exact_num(rhs));
        }
    }
    let ranged: Vec<&&Row> = written
        .iter()
        .filter(|(r, t)| *t == 'G' && r.hi.is_finite())
        .map(|(r, _)| r)
        .collect();
    if !ranged.is_empty() {
        out.push_str("RANGES\n");
        for r in ranged {
            let _ = writeln!(out, "    RNG {} {}", r.name, exact_num(r.hi - r.lo));
        }
    }
    out.push_str("BOUNDS\n");
    for v in model.vars() {
        let n = &v.name;
        if v.kind == VarKind::Binary && v.lo == 0.0 && v.hi == 1.0 {
            let _ = writeln!(out, " BV BND {n}");
            continue;
        }
        match (v.lo.is_finite(), v.hi.is_finite()) {
            (true, true) if v.lo == v.hi => {
                let _ = writeln!(out, " FX BND {n} {}", exact_num(v.lo));
            }
            (false, false) => {
                let _ = writeln!(out, " FR BND {n}");
            }
            (lo_finite, hi_finite) => {
                if lo_finite {
                    let _ = writeln!(out, " LO BND {n} {}", exact_num(v.lo));
                } else {
                    let _ = writeln!(out, " MI BND {n}");
                }
                if hi_finite {
                    let _ = writeln!(out, " UP BND {n} {}", exact_num(v.hi));
                } else if v.kind != VarKind::Continuous {
                    // Some readers give integer columns an upper bound of 1 by default.
                    let _ = writeln!(out, " PL BND {n}");
                }
            }
        }
    }
    out.push_str("ENDATA\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listing_numbers_are_rounded_and_stable() {
        assert_eq!(listing_num(26.5 - 0.001 + 1e-15), "26.499");
        assert_eq!(listing_num(-0.0), "0");
        assert_eq!(listing_num(1e-4), "0.0001");
        assert_eq!(listing_num(f64::NEG_INFINITY), "-inf");
        assert_eq!(exact_num(0.1 + 0.2), "0.30000000000000004");
    }
}
