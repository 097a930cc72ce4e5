//! `stlc monitor` end to end: spec file + CSV trace → table, JSON, `--full` CSV, exit codes,
//! and one diagnostic code per kind of bad input. Most tests call `cli::monitor::run`
//! directly; a few run the binary and snapshot what a user sees.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};

use clap::Parser;
use stlc::cli::{Cli, Command, Exit, monitor};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/monitor")
        .join(name)
}

fn args(extra: &[&str]) -> monitor::Args {
    args_for("simple.stl", extra)
}

fn args_for(spec: &str, extra: &[&str]) -> monitor::Args {
    let spec = fixture(spec);
    let mut argv: Vec<String> = vec!["stlc".into(), "monitor".into(), spec.display().to_string()];
    argv.extend(extra.iter().map(|s| (*s).to_owned()));
    match Cli::try_parse_from(argv).unwrap().command {
        Command::Monitor(a) => a,
        _ => unreachable!(),
    }
}

fn trace_args(csv: &str, extra: &[&str]) -> monitor::Args {
    let trace = fixture(csv).display().to_string();
    let mut all = vec!["--trace", trace.as_str()];
    all.extend_from_slice(extra);
    args(&all)
}

fn run(csv: &str, extra: &[&str]) -> (Exit, String) {
    let mut out = Vec::new();
    let exit = monitor::run(&trace_args(csv, extra), &mut out).unwrap();
    (exit, String::from_utf8(out).unwrap())
}

/// The diagnostic code and message of a failing run.
fn fail(csv: &str, extra: &[&str]) -> (String, String, u8) {
    let err = monitor::run(&trace_args(csv, extra), &mut Vec::new()).unwrap_err();
    let code = err.report.code().map(|c| c.to_string()).unwrap_or_default();
    (code, err.report.to_string(), err.exit_code)
}

#[test]
fn text_table() {
    let (exit, out) = run("simple.csv", &[]);
    assert_eq!(exit, Exit::Success);
    assert_eq!(
        out,
        "spec   satisfied  robustness\n\
         safe   yes        0.5\n\
         reach  yes        0\n\
         later  yes        inf\n"
    );
}

#[test]
fn json_report_with_infinities_as_strings() {
    let (_, out) = run("simple.csv", &["--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v,
        serde_json::json!({"specs": [
            {"name": "safe", "satisfied": true, "robustness": 0.5},
            {"name": "reach", "satisfied": true, "robustness": 0.0},
            {"name": "later", "satisfied": true, "robustness": "inf"},
        ]})
    );
}

#[test]
fn one_spec_param_override_and_violation_exit() {
    let (exit, out) = run("simple.csv", &["--spec", "safe", "--param", "lo=2.5"]);
    assert_eq!(exit, Exit::Failure);
    assert_eq!(out, "spec  satisfied  robustness\nsafe  no         -1\n");
}

#[test]
fn end_truncates_the_run() {
    // Up to 2 s: x = 3, 1.5, 2; `x <= 0` is never met.
    let (exit, out) = run("long.csv", &["--spec", "reach", "--end", "2 s"]);
    assert_eq!(exit, Exit::Failure);
    assert_eq!(
        out,
        "spec   satisfied  robustness\nreach  no         -1.5\n"
    );
    let (code, msg, _) = fail("long.csv", &["--end", "10 s"]);
    assert_eq!(code, "stlc::monitor::end_outside_trace");
    assert_eq!(
        msg,
        "the end `10 s` is outside the trace, which covers 0 s to 5 s"
    );
}

#[test]
fn full_output_has_every_sample() {
    let dir = std::env::temp_dir().join(format!("stlc-monitor-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("full.csv");
    let out_str = out_path.display().to_string();
    run(
        "long.csv",
        &["--spec", "safe", "--spec", "reach", "--full", &out_str],
    );
    let text = std::fs::read_to_string(&out_path).unwrap();
    assert_eq!(
        text,
        "time,safe.robustness,safe.satisfied,reach.robustness,reach.satisfied\n\
         0,0.5,true,1,true\n\
         1,-1,false,1,true\n\
         2,-2,false,1,true\n\
         3,-2,false,1,true\n\
         4,-2,false,1,true\n\
         5,3,true,-4,false\n"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn uniform_time_within_tolerance_and_any_start() {
    let (exit, _) = run("jitter.csv", &["--spec", "safe"]);
    assert_eq!(exit, Exit::Success);
}

#[test]
fn bad_inputs_have_codes_lines_and_columns() {
    let cases = [
        (
            "missing_column.csv",
            "stlc::monitor::missing_column",
            "has no column `x`",
        ),
        (
            "nan.csv",
            "stlc::monitor::bad_value",
            "`NaN` in column `x` at line 3",
        ),
        (
            "inf.csv",
            "stlc::monitor::bad_value",
            "`inf` in column `x` at line 3",
        ),
        (
            "non_numeric.csv",
            "stlc::monitor::bad_value",
            "`abc` in column `x` at line 3",
        ),
        (
            "empty_cell.csv",
            "stlc::monitor::bad_value",
            "the empty cell in column `x` at line 3",
        ),
        (
            "unsorted.csv",
            "stlc::monitor::unsorted_time",
            "time `0` at line 4",
        ),
        (
            "gap.csv",
            "stlc::monitor::non_uniform_time",
            "time `3` at line 4",
        ),
        (
            "empty.csv",
            "stlc::monitor::empty_trace",
            "the trace has no samples",
        ),
        ("ragged.csv", "stlc::monitor::csv", "cannot read the trace"),
    ];
    for (csv, code, needle) in cases {
        let (got, msg, exit) = fail(csv, &[]);
        assert_eq!(got, code, "{csv}: {msg}");
        assert!(msg.contains(needle), "{csv}: `{msg}` lacks `{needle}`");
        assert_eq!(exit, 1, "{csv}");
    }
}

#[test]
fn unknown_spec_name_suggests_the_closest() {
    let (code, msg, exit) = fail("simple.csv", &["--spec", "reahc"]);
    assert_eq!(code, "stlc::monitor::unknown_spec");
    assert_eq!(msg, "the spec file declares no requirement `reahc`");
    assert_eq!(exit, 1);
    let err = monitor::run(
        &trace_args("simple.csv", &["--spec", "reahc"]),
        &mut Vec::new(),
    )
    .unwrap_err();
    let help = err.report.help().map(|h| h.to_string()).unwrap_or_default();
    assert_eq!(
        help,
        "did you mean `reach`? the declared specs are `safe`, `reach`, `later`"
    );
}

#[test]
fn missing_trace_file_is_a_usage_error() {
    let (code, _, exit) = fail("does_not_exist.csv", &[]);
    assert_eq!(code, "stlc::monitor::io");
    assert_eq!(exit, 2);
}

#[test]
fn iff_scoring_option() {
    let trace = fixture("simple.csv").display().to_string();
    let run_iff = |extra: &[&str]| {
        let mut all = vec!["--trace", trace.as_str()];
        all.extend_from_slice(extra);
        let mut out = Vec::new();
        let exit = monitor::run(&args_for("iff.stl", &all), &mut out).unwrap();
        (exit, String::from_utf8(out).unwrap())
    };
    // x = 3: both sides hold (robustness 2 and 1); RTAMT scores -|2 - 1|.
    let (exit, out) = run_iff(&[]);
    assert_eq!(exit, Exit::Success);
    assert_eq!(out, "spec  satisfied  robustness\nsame  yes        -1\n");
    let (_, out) = run_iff(&["--iff", "sound"]);
    assert_eq!(out, "spec  satisfied  robustness\nsame  yes        1\n");
}

#[test]
fn unwritable_full_output_is_an_io_error() {
    let bad = fixture("no_such_dir/full.csv").display().to_string();
    let (code, msg, exit) = fail("simple.csv", &["--full", &bad]);
    assert_eq!(code, "stlc::monitor::io");
    assert!(msg.starts_with("cannot write `"), "{msg}");
    assert_eq!(exit, 2);
}

mod binary {
    use super::fixture;
    use insta_cmd::{assert_cmd_snapshot, get_cargo_bin};
    use std::process::Command;

    fn stlc() -> Command {
        let mut c = Command::new(get_cargo_bin("stlc"));
        c.current_dir(fixture(""));
        c.env("NO_COLOR", "1");
        c
    }

    #[test]
    fn table_and_short_trace_warning() {
        assert_cmd_snapshot!(stlc().args(["monitor", "simple.stl", "--trace", "simple.csv"]));
    }

    #[test]
    fn json() {
        assert_cmd_snapshot!(stlc().args([
            "monitor",
            "simple.stl",
            "--trace",
            "simple.csv",
            "--format",
            "json",
            "--spec",
            "later"
        ]));
    }

    #[test]
    fn non_uniform_time() {
        assert_cmd_snapshot!(stlc().args(["monitor", "simple.stl", "--trace", "gap.csv"]));
    }
}
