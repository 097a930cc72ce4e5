//! Specs on one long line (issue 17): diagnostics past column 65 535 used to panic inside
//! miette's renderer, and a thousand of them on a 1 MB line took 20 s. The reports clip the
//! line around each label and keep the true `file:line:col`; `--format json` keeps the exact
//! span. Times are measured by hand with the release binary (see the report of issue 17),
//! never asserted here.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use std::path::PathBuf;
use std::process::Command;

use clap::Parser;
use stlc::cli::{Cli, Exit, run};

/// The declarations, on the same line as the spec.
const HEADER: &str = "period 60 s; input u : kW in [0, 26.5]; output y : degC in [0, 100]; ";

/// `HEADER` and `spec s = always[0 s, end] (a || b || ...)` on one line of at least
/// `min_len` bytes; `edit` may replace atoms (it sees them all).
fn one_line_spec(min_len: usize, edit: impl FnOnce(&mut [String])) -> String {
    let prefix = format!("{HEADER}spec s = always[0 s, end] (");
    let mut atoms = Vec::new();
    let mut len = prefix.len();
    while len < min_len {
        let atom = format!("y >= {} degC", 1 + atoms.len() % 90);
        len += atom.len() + " || ".len();
        atoms.push(atom);
    }
    edit(&mut atoms);
    format!("{prefix}{});\n", atoms.join(" || "))
}

/// A file of the test run's own: `name` under the temp dir, unique per process.
fn write_temp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-long-lines-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn stlc(args: &[&str]) -> (Result<Exit, stlc::cli::CliError>, String) {
    let cli = Cli::try_parse_from(["stlc"].iter().chain(args)).unwrap();
    let mut out = Vec::new();
    let result = run(&cli, &mut out);
    (result, String::from_utf8(out).unwrap())
}

/// The JSON diagnostics of `stlc check --format json`.
fn json_diagnostics(path: &str) -> Vec<serde_json::Value> {
    let (_, out) = stlc(&["check", "--format", "json", path]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    doc["diagnostics"].as_array().unwrap().clone()
}

/// Replaces the temp dir in rendered output.
fn redact(text: &str, path: &std::path::Path) -> String {
    text.replace(&path.display().to_string(), "[FILE]")
}

#[test]
fn unknown_name_at_the_end_of_an_84_kb_line() {
    let mut text = one_line_spec(84 * 1024, |_| ());
    // The last atom refers to an undeclared name.
    let at = text.rfind(')').unwrap();
    text.insert_str(at, " || zz >= 1 degC");
    let offset = text.find("zz").unwrap();
    assert!(
        offset > usize::from(u16::MAX),
        "the label is past column 65 535"
    );
    let path = write_temp("unknown_end.stl", &text);
    let p = path.to_str().unwrap();

    let (result, out) = stlc(&["check", "--color", "never", p]);
    assert_eq!(result.unwrap(), Exit::Failure);
    let out = redact(&out, &path);
    // The true line and column (1-based; the line is ASCII, so bytes = characters).
    assert!(out.contains(&format!("[[FILE]:1:{}]", offset + 1)), "{out}");
    insta::assert_snapshot!("unknown_name_84kb", out);

    let json = json_diagnostics(p);
    assert_eq!(json.len(), 1);
    assert_eq!(json[0]["code"], "stlc::check::unknown_name");
    assert_eq!(json[0]["line"], 1);
    assert_eq!(json[0]["column"], offset + 1);
    assert_eq!(json[0]["span"]["offset"], offset);
    assert_eq!(json[0]["span"]["length"], 2);
}

/// A 1 MB line with a strict inequality (a lint) at its start, middle and end.
fn lint_spec() -> (String, Vec<usize>) {
    let text = one_line_spec(1 << 20, |atoms| {
        let n = atoms.len();
        for i in [0, n / 2, n - 1] {
            atoms[i] = format!("y > {} degC", 1 + i % 90);
        }
    });
    let offsets: Vec<usize> = text.match_indices("y > ").map(|(i, _)| i).collect();
    (text, offsets)
}

#[test]
fn lints_at_the_start_middle_and_end_of_a_1_mb_line() {
    let (text, offsets) = lint_spec();
    assert!(text.len() >= 1 << 20);
    assert_eq!(offsets.len(), 3);
    assert!(offsets[1] > usize::from(u16::MAX));
    let path = write_temp("lint_1mb.stl", &text);
    let p = path.to_str().unwrap();

    let (result, out) = stlc(&["check", "--color", "never", p]);
    assert_eq!(result.unwrap(), Exit::Success);
    let out = redact(&out, &path);
    for offset in &offsets {
        assert!(out.contains(&format!("[[FILE]:1:{}]", offset + 1)), "{out}");
    }
    // Each snippet is about two windows of 40 characters, not the 1 MB line.
    assert!(out.lines().all(|l| l.chars().count() < 160), "{out}");
    insta::assert_snapshot!("lints_1mb", out);

    let json = json_diagnostics(p);
    let found: Vec<(u64, u64, u64)> = json
        .iter()
        .map(|d| {
            assert_eq!(d["code"], "stlc::lint::strict_inequality");
            (
                d["line"].as_u64().unwrap(),
                d["column"].as_u64().unwrap(),
                d["span"]["offset"].as_u64().unwrap(),
            )
        })
        .collect();
    let expected: Vec<(u64, u64, u64)> = offsets
        .iter()
        .map(|&o| (1, o as u64 + 1, o as u64))
        .collect();
    assert_eq!(found, expected);
}

#[test]
fn compile_emit_lp_on_a_1_mb_line_with_lints() {
    let (text, offsets) = lint_spec();
    let path = write_temp("compile_1mb.stl", &text);
    // The binary, so that the warnings printed to stderr before compiling are seen.
    let output = Command::new(env!("CARGO_BIN_EXE_stlc"))
        .args(["compile", "--horizon", "0", "--emit", "lp"])
        .arg(&path)
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let stderr = redact(&String::from_utf8(output.stderr).unwrap(), &path);
    assert!(output.status.success(), "{stderr}");
    assert_eq!(
        stderr
            .matches("strict inequality on continuous signal")
            .count(),
        3
    );
    for offset in &offsets {
        assert!(
            stderr.contains(&format!("[FILE]:1:{}]", offset + 1)),
            "{stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lp = String::from_utf8(output.stdout).unwrap();
    assert!(
        lp.starts_with("\\ stlc compile"),
        "{}",
        &lp[..200.min(lp.len())]
    );
    assert!(lp.contains("Subject To"));
    assert!(lp.trim_end().ends_with("End"));
}

#[test]
fn a_compile_error_at_the_end_of_a_long_line_is_clipped() {
    // `z` has no range: the encoder reports it where it is used, past column 65 535.
    let mut text =
        one_line_spec(100 * 1024, |_| ()).replacen("output y", "output z : degC; output y", 1);
    let at = text.rfind(')').unwrap();
    text.insert_str(at, " || z >= 3 degC");
    let offset = text.rfind("z >= 3").unwrap();
    let path = write_temp("unbounded_end.stl", &text);
    let (result, _) = stlc(&["compile", "--horizon", "0", path.to_str().unwrap()]);
    let err = result.unwrap_err();
    assert_eq!(err.exit_code, 1);
    let mut rendered = String::new();
    stlc::diag::plain_handler()
        .render_report(&mut rendered, err.report.as_ref())
        .unwrap();
    let rendered = redact(&rendered, &path);
    assert!(
        rendered.contains(&format!("[[FILE]:1:{}]", offset + 1)),
        "{rendered}"
    );
    assert!(rendered.contains("…degC || "), "{rendered}");
    // Two windows: the use and the declaration (`z` is declared near the start).
    assert!(rendered.contains("output z : degC"), "{rendered}");
    assert!(
        rendered.lines().all(|l| l.chars().count() < 320),
        "{rendered}"
    );
    insta::assert_snapshot!("unbounded_signal_100kb", rendered);
}
